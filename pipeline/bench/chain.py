"""The ``chain`` part: damping estimates on FRFs made as analyzers make them, from time-domain
simulations, through ``pipeline frf`` (its settings in the FRF) and through a third party's H1
(scipy.signal.csd written to a CSV with coherence, which states no window), and the speed of
``pipeline frf`` against scipy.signal.csd called directly.

The structure is simulated in the time domain with a first-order hold (exact poles; an
analyzer samples a band-limited force and the response at the same instants, so no hold lag),
a random force, output noise; an impact case has hammer hits with noise on both channels. The
truth is the continuous system's damping ratio.

Each row's verdict: coverage of the 95 % interval in 95 +/- 3 % over the draws that are not
flagged (where at least a tenth of them are unflagged) with at most 5 % of the draws flagged or
refused on these clean data; or at least 90 % of the draws flagged (a third party's FRF that
does not say how it was made: its bias is bounded and flagged, not removed). ``coverage_all``
is the coverage over every draw, flagged or not.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.signal as ss

from pipeline import stages
from pipeline.errors import InputError
from pipeline.io.csv import read as read_csv
from pipeline.records import Channel, FRFRecord, TimeRecord
from pipeline.spectral import FRFSettings, estimate_frfs

SEED = 20261224
FS_HZ = 256.0
FN_HZ, ZETA = 20.0, 0.02
NOISE = 0.02
PULSE_S = 0.032
OVERSAMPLE = 16
IMPACT_NOISE = 0.01
COLUMNS = ["case", "path", "estimator", "lines_per_band", "draws", "answered", "flagged",
           "refused", "bias_pct", "sd_pct", "ci_sd_pct", "coverage_unflagged", "coverage_all",
           "flag_or_refuse_rate", "verdict", "note"]


@dataclass(frozen=True)
class Case:
    """One row's simulation.

    Parameters
    ----------
    name : str
        The row.
    lines_per_band : float
        Lines per half-power band of the FRF (Welch segments, or the LPM's whole record).
    path : str
        ``pipeline-frf`` or ``scipy-csd`` (an H1 CSV with coherence that states no window).
    estimator : str
        ``h1`` or ``lpm`` (``pipeline frf --estimator``), or ``impact``.
    """

    name: str
    lines_per_band: float
    path: str = "pipeline-frf"
    estimator: str = "h1"


CASES = tuple([Case(f"h1-hann-{n:g}-lines", n) for n in (2, 4, 10, 40)] +
              [Case(f"scipy-csd-{n:g}-lines", n, path="scipy-csd") for n in (2, 10)] +
              [Case("lpm-2-lines-per-h1-band", 2, estimator="lpm"),
               Case("impact-exponential-window", 0, estimator="impact")])


def _system():
    wn = 2 * np.pi * FN_HZ
    b, a, _ = ss.cont2discrete(([1.0, 0, 0], [1.0, 2 * ZETA * wn, wn ** 2]), 1 / FS_HZ,
                               method="foh")
    return b.ravel(), a


def _random(case: Case, seed: int):
    """Force and accelerance response of 30 Hann segments at 50 % overlap."""
    b, a = _system()
    seg = int(round(FS_HZ / (2 * ZETA * FN_HZ / case.lines_per_band)))
    n = seg * 31 // 2
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n + 4096)
    y = ss.lfilter(b, a, x)[4096:]
    x = x[4096:]
    return x, y + NOISE * np.std(y) * rng.standard_normal(n), seg


def _impact(seed: int):
    """Five hits of a 32 ms half-sine, 4 s apart, noise of 1 % of each channel's largest value
    (40 dB, a hammer test's usual range). The structure is
    simulated at OVERSAMPLE x the sampling rate and both channels sampled from it, as an
    analyzer samples a continuous force and response."""
    wn = 2 * np.pi * FN_HZ
    fine = FS_HZ * OVERSAMPLE
    b, a, _ = ss.cont2discrete(([1.0, 0, 0], [1.0, 2 * ZETA * wn, wn ** 2]), 1 / fine,
                               method="foh")
    rng = np.random.default_rng(seed)
    n = int(fine * 21)
    t = np.arange(n) / fine
    x = np.zeros(n)
    for k in range(5):
        t0 = 0.5 + 4 * k + rng.uniform(0, 0.1)
        on = (t >= t0) & (t < t0 + PULSE_S)
        x[on] += rng.uniform(0.8, 1.2) * np.sin(np.pi * (t[on] - t0) / PULSE_S)
    y = ss.lfilter(b.ravel(), a, x)[::OVERSAMPLE]
    x = x[::OVERSAMPLE]
    return (x + IMPACT_NOISE * rng.standard_normal(x.size),
            y + IMPACT_NOISE * np.max(np.abs(y)) * rng.standard_normal(y.size))


def _frf(case: Case, seed: int, tmp) -> FRFRecord:
    if case.estimator == "impact":
        x, y = _impact(seed)
        settings = FRFSettings(impact=True, segment_n=int(4 * FS_HZ), exp_tau_s=0.5)
    else:
        x, y, seg = _random(case, seed)
        settings = (FRFSettings(estimator="lpm") if case.estimator == "lpm" else
                    FRFSettings(segment_n=seg))
    if case.path == "scipy-csd":
        return _scipy_csv(x, y, seg, tmp)
    force = TimeRecord(0.0, 1 / FS_HZ, x, Channel("force", "force"))
    acc = TimeRecord(0.0, 1 / FS_HZ, y, Channel("acc", "acceleration"))
    return estimate_frfs(force, [acc], settings).frfs[0]


def _scipy_csv(x, y, seg, tmp) -> FRFRecord:
    """H1 and coherence as a user computes them with scipy.signal, written to CSV as another
    analyzer exports them (frequency, real, imaginary, coherence; no window stated)."""
    f, pxy = ss.csd(x, y, fs=FS_HZ, nperseg=seg)
    _, pxx = ss.welch(x, fs=FS_HZ, nperseg=seg)
    _, coh = ss.coherence(x, y, fs=FS_HZ, nperseg=seg)
    h = pxy / pxx
    lines = ["# response_unit: m/s^2", "# reference_unit: N", "# averages: 30",
             "freq_hz,re,im,coherence"]
    lines += [f"{a:.17g},{c.real:.17g},{c.imag:.17g},{g:.17g}" for a, c, g in zip(f[1:], h[1:], coh[1:])]
    path = tmp / f"h1_{seg}.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return next(e.record for e in read_csv(path) if e.kind == "frf")


def _draw(args) -> list[tuple]:
    """(estimator, zeta, lo, hi, flagged, refused) of one draw, for fit and real part."""
    import tempfile
    from pathlib import Path

    case, seed = args
    with tempfile.TemporaryDirectory() as tmp:
        frf = _frf(case, seed, Path(tmp))
    bw = 2 * ZETA * FN_HZ
    band = (15.0, 25.0) if case.estimator == "impact" else (FN_HZ - 6 * bw, FN_HZ + 6 * bw)
    out = []
    for method in ("fit", "real-part"):
        try:
            res = stages.damping(frf, file="bench", method=method, band_hz=band, n_boot=500)
        except InputError:
            out.append((method, np.nan, np.nan, np.nan, False, True))
            continue
        m = res["modes"][0]
        flagged = bool(res.get("flags") or res.get("misfit"))
        out.append((method, m["zeta"], *m["zeta_ci95"], flagged, False))
    return out


def _row(case: Case, method: str, draws: list[tuple]) -> dict:
    z = np.array([d[1] for d in draws])
    lo, hi = np.array([d[2] for d in draws]), np.array([d[3] for d in draws])
    flagged, refused = np.array([d[4] for d in draws]), np.array([d[5] for d in draws])
    ok = ~flagged & ~refused
    answered = ~refused
    cover = np.mean((lo[ok] <= ZETA) & (ZETA <= hi[ok])) if ok.any() else np.nan
    bad_rate = float(np.mean(flagged | refused))
    if ok.sum() >= 0.1 * len(draws) and abs(cover - 0.95) <= 0.03 and bad_rate <= 0.05:
        verdict = "PASS"
    elif ok.sum() < 0.1 * len(draws) and bad_rate >= 0.9:
        verdict = "PASS (flagged)"
    else:
        verdict = "FAIL"
    za = z[answered]
    return {"case": case.name, "path": case.path, "estimator": method,
            "lines_per_band": case.lines_per_band or "", "draws": len(draws),
            "answered": int(answered.sum()), "flagged": int(flagged.sum()),
            "refused": int(refused.sum()),
            "bias_pct": f"{100 * (za.mean() / ZETA - 1):.3f}" if za.size else "",
            "sd_pct": f"{100 * za.std() / ZETA:.3f}" if za.size else "",
            "ci_sd_pct": (f"{100 * np.mean((hi - lo)[answered]) / 3.92 / ZETA:.3f}"
                          if za.size else ""),
            "coverage_unflagged": "" if np.isnan(cover) else f"{cover:.3f}",
            "coverage_all": (f"{np.mean((lo <= ZETA) & (ZETA <= hi)):.3f}" if answered.all()
                             else ""),
            "flag_or_refuse_rate": f"{bad_rate:.3f}", "verdict": verdict}


def run(n_draws: int = 200, workers: int = 2, cases=CASES) -> list[dict]:
    """Monte Carlo of every case; rows of :data:`COLUMNS`.

    Parameters
    ----------
    n_draws : int
        Seeded draws per case.
    workers : int
        Processes.
    cases : sequence of Case
        The cases.

    Returns
    -------
    list of dict
        Two rows per case (fit, real part).
    """
    from loky import get_reusable_executor  # its workers die with this process

    rows = []
    seq = np.random.SeedSequence(SEED)
    pool = get_reusable_executor(max_workers=workers)
    for case, child in zip(cases, seq.spawn(len(cases))):
        seeds = [int(s.generate_state(1)[0]) for s in child.spawn(n_draws)]
        draws = list(pool.map(_draw, [(case, s) for s in seeds], chunksize=4))
        for k, method in enumerate(("fit", "real-part")):
            rows.append(_row(case, method, [d[k] for d in draws]))
    return rows


def speed(n_outputs: int = 8, n: int = 2 ** 18, segment_n: int = 2048,
          repeats: int = 5) -> list[dict]:
    """``pipeline frf``'s estimator against scipy.signal.csd called directly for the same set
    (one input, `n_outputs` outputs: welch of the input, then csd and welch per output, as a
    user computes H1 and coherence with scipy), fastest of `repeats` interleaved rounds.

    Parameters
    ----------
    n_outputs, n, segment_n, repeats : int
        Outputs, samples, segment, rounds.

    Returns
    -------
    list of dict
        One row per tool, with ``seconds`` and ``verdict`` (ours at most scipy's).
    """
    rng = np.random.default_rng(SEED)
    x = rng.standard_normal(n)
    ys = rng.standard_normal((n_outputs, n))
    force = TimeRecord(0.0, 1 / FS_HZ, x, Channel("force", "force"))
    resp = [TimeRecord(0.0, 1 / FS_HZ, y, Channel(f"a{k}", "acceleration"))
            for k, y in enumerate(ys)]
    settings = FRFSettings(segment_n=segment_n)

    def ours():
        estimate_frfs(force, resp, settings)

    def theirs():
        _, pxx = ss.welch(x, fs=FS_HZ, nperseg=segment_n)
        for y in ys:
            _, pxy = ss.csd(x, y, fs=FS_HZ, nperseg=segment_n)
            _, pyy = ss.welch(y, fs=FS_HZ, nperseg=segment_n)
            _ = pxy / pxx, np.abs(pxy) ** 2 / (pxx * pyy)

    best = {"pipeline frf (estimate_frfs)": np.inf, "scipy.signal csd + welch": np.inf}
    for _ in range(repeats):
        for name, fn in zip(best, (ours, theirs)):
            t = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t)
    ratio = best["scipy.signal csd + welch"] / best["pipeline frf (estimate_frfs)"]
    return [{"tool": name, "outputs": n_outputs, "samples": n, "segment_n": segment_n,
             "seconds": f"{s:.4f}",
             "verdict": (("PASS" if ratio >= 1 else "FAIL") + f" ({ratio:.2f} x scipy's speed)"
                         if name.startswith("pipeline") else "")}
            for name, s in best.items()]


SPEED_COLUMNS = ["tool", "outputs", "samples", "segment_n", "seconds", "verdict"]
