"""The ``chain`` part: damping estimates on FRFs made as analyzers make them, from time-domain
simulations, through ``pipeline frf`` (its settings in the FRF) and through a third party's H1
(scipy.signal.csd written to a CSV with coherence, which states no window), and the speed of
``pipeline frf`` against scipy.signal.csd called directly.

The structure is simulated in the time domain with a first-order hold (exact poles; an
analyzer samples a band-limited force and the response at the same instants, so no hold lag),
a random force, output noise; an impact case has hammer hits with noise on both channels. A
stepped sine's lines are the exact FRF times a multiplicative error (no coherence), and the
decays are the analytic free response of two modes sampled, with a DC, noise and a 12-bit
converter. The truth is the continuous system's damping ratio.

Each row's verdict: coverage of the 95 % interval in 95 +/- 3 % over the draws that are not
flagged (where at least a tenth of them are unflagged) with at most 5 % of the draws flagged or
refused on these clean data; or at least 90 % of the draws flagged (a third party's FRF that
does not say how it was made: its bias is bounded and flagged, not removed). ``coverage_all``
is the coverage over every draw, flagged or not.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.signal as ss

from pipeline import stages
from pipeline.bench import montecarlo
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
           "flag_or_refuse_rate", "verdict", "rms_pct", "crlb_sd_pct", "rms_over_crlb",
           "rms_verdict", "note"]
#: RMS error at most this many times sqrt(CRLB) where the chain's bias is modelled, for the
#: estimators that use every line or sample (EFFICIENT); half power and the decrement read a
#: few lines or peaks by design and are reported against the bound without a verdict.
RMS_TARGET = 1.3
EFFICIENT = ("fit", "real-part", "sine-fit")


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
        ``pipeline-frf``, ``scipy-csd`` (an H1 CSV with coherence that states no window),
        ``stepped-sine`` (a CSV of exact lines times a multiplicative error, no coherence),
        ``time`` (a free decay, to the decay estimators), ``modal`` (a set of four FRFs of
        two modes, :func:`windowed_set`, to ``pipeline modal``) or ``modes`` (``pipeline
        frf``'s H1 to ``pipeline modes``).
    estimator : str
        ``h1`` or ``lpm`` (``pipeline frf --estimator``), ``impact``; for ``stepped-sine`` the
        error in percent (``1``, ``2``); for ``time`` ``release`` (after a pre-trigger) or
        ``t0`` (recorded from the release).
    second_mode : float
        A second mode's frequency, Hz (zeta 0.02, outside the band), in the structure (FRF
        cases; 0: none); decays always ring a second mode.
    refs : tuple of int
        ``modal``: the responses the force sits at, one run each (a test of several references
        made with one shaker moved).
    pair : float
        ``modal``: where not 0, the second mode lies this share above the first, damped alike
        (a close pair), instead of :data:`MODAL_MODES`'s 31 Hz.
    """

    name: str
    lines_per_band: float
    path: str = "pipeline-frf"
    estimator: str = "h1"
    second_mode: float = 0.0
    refs: tuple[int, ...] = (0,)
    pair: float = 0.0

    @property
    def modal_modes(self) -> tuple[tuple[float, float], ...]:
        """``modal``: (fn Hz, zeta) of the structure's modes."""
        return ((FN_HZ, ZETA), (FN_HZ * (1 + self.pair), ZETA)) if self.pair else MODAL_MODES

    @property
    def methods(self) -> tuple[str, ...]:
        """The damping estimators the row runs."""
        if self.path == "time":
            return ("log-decrement", "sine-fit")
        if self.path == "modal":
            return tuple(f"modal-mode-{k + 1}" for k in range(len(self.modal_modes)))
        if self.path == "modes":
            return ("modes",)
        return ("fit", "real-part", "half-power")


CASES = tuple([Case(f"h1-hann-{n:g}-lines", n) for n in (2, 4, 10, 40)] +
              [Case(f"h1-hann-10-lines-second-mode-{f:g}hz", 10, second_mode=f)
               for f in (30.0, 40.0)] +
              [Case(f"scipy-csd-{n:g}-lines", n, path="scipy-csd") for n in (2, 10)] +
              [Case("lpm-2-lines-per-h1-band", 2, estimator="lpm"),
               Case("impact-exponential-window", 0, estimator="impact")] +
              [Case(f"stepped-sine-{e}pct-multiplicative-{n:g}-lines", n, path="stepped-sine",
                    estimator=e) for e, n in (("1", 10), ("2", 10), ("1", 4))] +
              [Case(f"decay-{k}-second-mode-dc-12bit", 0, path="time", estimator=k)
               for k in ("release", "t0")] +
              [Case(f"modal-h1-hann-{n:g}-lines-4-responses", n, path="modal")
               for n in (10, 4, 2)] +
              [Case(f"modes-h1-hann-{n:g}-lines", n, path="modes") for n in (10, 4, 2)] +
              # two references (the force at responses 1 and 4, a run each): the
              # poly-reference diagram, and a pair 0.5 % apart (last: the
              # cases' seeds follow their places)
              [Case("modal-2ref-h1-hann-4-lines-4-responses", 4, path="modal", refs=(0, 3)),
               Case("modal-2ref-h1-hann-10-lines-pair-0.5pct", 10, path="modal", refs=(0, 3),
                    pair=0.005)])
#: The second mode of the FRF cases: zeta and its modal constant against the first's.
SECOND = (0.02, 0.7)
#: The decays: sampling rate, pre-trigger and length (s), the second mode ringing (Hz, zeta,
#: amplitude against the first's), DC offset, white noise and a 12-bit converter over +-2.
DECAY_FS_HZ, DECAY_PRE_S, DECAY_S = 1024.0, 0.5, 5.0
DECAY_SECOND = (61.0, 0.01, 0.5)
DECAY_DC, DECAY_NOISE, DECAY_BITS, DECAY_RANGE = 0.3, 1e-3, 12, 4.0
#: The modal cases' structure: (fn Hz, zeta) of its modes, the first the FRF cases' mode, and
#: their shapes at its four responses (the force at the first), reduced by ``pipeline modal``
#: over MODAL_BAND_HZ (its lines per half-power band are the first mode's; the second, 1.16 times
#: as many).
MODAL_MODES = ((FN_HZ, ZETA), (31.0, 0.015))
MODAL_SHAPES = ((0.5, 1.0, 0.8, -0.3), (1.0, -0.4, 0.6, 0.9))
MODAL_BAND_HZ = (14.0, 38.0)


def _system(fn_hz: float = FN_HZ, zeta: float = ZETA):
    wn = 2 * np.pi * fn_hz
    b, a, _ = ss.cont2discrete(([1.0, 0, 0], [1.0, 2 * zeta * wn, wn ** 2]), 1 / FS_HZ,
                               method="foh")
    return b.ravel(), a


def _random(case: Case, seed: int):
    """Force and accelerance response of 30 Hann segments at 50 % overlap."""
    b, a = _system()
    seg = int(round(FS_HZ / (2 * ZETA * FN_HZ / case.lines_per_band)))
    n = seg * 31 // 2
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n + 4096)
    y = ss.lfilter(b, a, x)
    if case.second_mode:  # modes in parallel: the accelerances add
        y = y + SECOND[1] * ss.lfilter(*_system(case.second_mode, SECOND[0]), x)
    y = y[4096:]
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


def _crlb_var(case: Case, rec, band) -> float:
    """The Cramer-Rao bound on the variance of zeta from the data the estimators are given
    (nan where not computed: the impact test, and the third party's path, whose bias is not
    modelled).

    FRF paths: the true mode (and the second one) with the fit's residuals over the band's
    lines, each with the noise its coherence and averages state (Bendat and Piersol 9.90, the
    estimate's own line noise; a stepped sine's known multiplicative error), taken as
    independent (:func:`pipeline.crlb.frf_fit_bound`): a Hann window's correlated lines hold
    less, so the bound is optimistic there. Decays: the decaying sinusoid with an offset in the
    noise and quantisation (:func:`pipeline.crlb.decay_bound`), the second mode left out."""
    from pipeline import crlb
    from pipeline.damping.lines import line_noise

    if case.estimator == "impact" or case.path == "scipy-csd":
        return float("nan")
    if case.path == "time":
        t = np.arange(int(DECAY_S * DECAY_FS_HZ)) / DECAY_FS_HZ
        q = DECAY_RANGE / 2 ** DECAY_BITS
        sigma = float(np.hypot(DECAY_NOISE, q / np.sqrt(12)))
        return crlb.decay_bound(t, 1.0, ZETA, FN_HZ, -np.pi / 2, sigma)["zeta_sd"] ** 2
    sub, _ = rec.band(*band).without_dc()
    f = sub.freq_hz
    w2 = (2 * np.pi * f) ** 2
    if case.path == "stepped-sine":
        wn = 2 * np.pi * FN_HZ
        sigma = float(case.estimator) / 100 * np.abs(
            1.0 / (wn ** 2 - w2 + 2j * ZETA * wn * 2 * np.pi * f))
    else:
        sigma = line_noise(sub)[0] * np.sqrt(2) / w2  # E|n|^2, receptance-like
    shares = [(FN_HZ, ZETA, 1.0)] + ([(case.second_mode, *SECOND)] if case.second_mode else [])
    modes = [(fn, z, a * crlb.modal_constant(fn, z, (2 * np.pi * fn) ** 2))
             for fn, z, a in shares]
    return crlb.frf_fit_bound(f, modes, sigma)["zeta_sd"][0] ** 2


def _stepped_sine_lines(case: Case, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The stepped sine's lines (Hz) and accelerance (see :func:`_stepped_sine`)."""
    rng = np.random.default_rng(seed)
    bw = 2 * ZETA * FN_HZ
    f = np.arange(FN_HZ - 8 * bw, FN_HZ + 8 * bw, bw / case.lines_per_band)
    s = 2j * np.pi * f
    wn = 2 * np.pi * FN_HZ
    h = s ** 2 / (s ** 2 + 2 * ZETA * wn * s + wn ** 2)
    e = float(case.estimator) / 100 * (rng.standard_normal(f.size) +
                                       1j * rng.standard_normal(f.size)) / np.sqrt(2)
    return f, h * (1 + e)


def _stepped_sine(case: Case, seed: int, tmp) -> FRFRecord:
    """Exact accelerance lines at `lines_per_band` over +-8 half-power bands, each times
    1 + e with e complex normal of `estimator` percent RMS (a stepped sine's gain and phase
    error), written to a CSV that states the measurement and no coherence."""
    f, h = _stepped_sine_lines(case, seed)
    lines = ["# response_unit: m/s^2", "# reference_unit: N", "# measurement: stepped sine",
             "freq_hz,re,im"]
    lines += [f"{a:.17g},{c.real:.17g},{c.imag:.17g}" for a, c in zip(f, h)]
    path = tmp / "stepped.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return next(e.record for e in read_csv(path) if e.kind == "frf")


def _decay(case: Case, seed: int) -> TimeRecord:
    """A free decay of the 20 Hz mode (zeta 0.02) released from rest with a random phase of
    the two modes' shares, the second mode ringing, DC, noise and quantisation; after a
    pre-trigger (``release``) or from the release (``t0``). Exact: the analytic response
    sampled."""
    rng = np.random.default_rng(seed)
    pre = DECAY_PRE_S if case.estimator == "release" else 0.0
    t = np.arange(int((pre + DECAY_S) * DECAY_FS_HZ)) / DECAY_FS_HZ - pre
    on = t >= 0
    y = np.zeros(t.size)
    for f, z, a in ((FN_HZ, ZETA, 1.0), DECAY_SECOND):
        wn = 2 * np.pi * f
        y[on] += a * np.exp(-z * wn * t[on]) * np.sin(wn * np.sqrt(1 - z * z) * t[on])
    y = y + DECAY_DC + DECAY_NOISE * rng.standard_normal(t.size)
    q = DECAY_RANGE / 2 ** DECAY_BITS
    return TimeRecord(0.0, 1 / DECAY_FS_HZ, np.round(y / q) * q, Channel("acc", "acceleration"))


def windowed_set(lines_per_band: float, seed: int, ref: int = 0, modes=MODAL_MODES):
    """``pipeline frf``'s H1 of the four responses of `modes` to one random force at response
    `ref`: the modes' accelerances in parallel (shapes :data:`MODAL_SHAPES`), 2 % output noise
    on each response, Hann, 50 % overlap, 30 segments of `lines_per_band` lines per the first
    mode's half-power band.

    Parameters
    ----------
    lines_per_band : float
        Lines per half-power band of the first mode.
    seed : int
        The draw's seed.
    ref : int
        The response the force sits at.
    modes : tuple of (float, float)
        (fn Hz, zeta) of the modes.

    Returns
    -------
    EstimatedFRFs
        The FRFs with their coherence and settings (:func:`pipeline.spectral.estimate_frfs`).
    """
    seg = int(round(FS_HZ / (2 * ZETA * FN_HZ / lines_per_band)))
    n = seg * 31 // 2
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n + 8192)
    q = [ss.lfilter(*_system(fn, z), x)[8192:] for fn, z in modes]
    shapes = np.array(MODAL_SHAPES)
    outs = []
    for o in range(shapes.shape[1]):
        y = sum(shapes[r, ref] * shapes[r, o] * q[r] for r in range(len(modes)))
        y = y + NOISE * np.std(y) * rng.standard_normal(n)
        outs.append(TimeRecord(0.0, 1 / FS_HZ, y, Channel(f"acc{o + 1}", "acceleration", o + 1, 3)))
    force = TimeRecord(0.0, 1 / FS_HZ, x[8192:], Channel("force", "force", ref + 1, 3))
    return estimate_frfs(force, outs, FRFSettings(segment_n=seg))


def _modal_draw(case: Case, seed: int) -> list[tuple]:
    """Each mode of ``pipeline modal`` on :func:`windowed_set` written as ``pipeline frf -o``
    writes it: flagged where the result is (or finds a mode too many or too few), refused
    where the analysis refuses or finds no mode, or two, within 5 % of it."""
    from pipeline.io import uffwrite

    datasets = []
    for k, ref in enumerate(case.refs):  # one run per reference, each its own seed
        est = windowed_set(case.lines_per_band, seed + k * 2 ** 32, ref, case.modal_modes)
        for rec in est.frfs:
            ids = uffwrite.settings_lines(dict(est.settings), f"pipeline frf {rec.response.name}")
            datasets += uffwrite.frf_datasets(rec.freq_hz, rec.h, rec.coherence,
                                              response=rec.response, reference=rec.reference,
                                              settings=ids)
    nan = float("nan")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "set.uff"
        uffwrite.write(path, datasets)
        try:
            out, _, _ = stages.modal([str(path)], band_hz=MODAL_BAND_HZ)
        except InputError:
            return [(m, nan, nan, nan, False, True, nan) for m in case.methods]
    modes = case.modal_modes
    flagged = bool(out.get("flags") or out.get("misfit")) or len(out["modes"]) != len(modes)
    rows = []
    found = sorted(out["modes"], key=lambda m: m["fn_hz"])
    for k, (method, (fn, _)) in enumerate(zip(case.methods, modes)):
        # the right count: in order (a close pair's modes lie within 5 % of both); else the
        # one mode within 5 %
        near = ([found[k]] if len(found) == len(modes) else found)
        near = [m for m in near if abs(m["fn_hz"] / fn - 1) < 0.05]
        rows.append((method, near[0]["zeta"], *near[0]["zeta_ci95"], flagged, False, nan)
                    if len(near) == 1 else (method, nan, nan, nan, False, True, nan))
    return rows


def _frf(case: Case, seed: int, tmp) -> FRFRecord:
    if case.path == "stepped-sine":
        return _stepped_sine(case, seed, tmp)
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
    """(estimator, zeta, lo, hi, flagged, refused, CRLB variance of zeta) of one draw, for
    each of the case's methods."""
    case, seed = args
    if case.path == "modal":
        return _modal_draw(case, seed)
    if case.path == "time":
        rec, band = _decay(case, seed), None
    else:
        with tempfile.TemporaryDirectory() as tmp:
            rec = _frf(case, seed, Path(tmp))
        bw = 2 * ZETA * FN_HZ
        band = (15.0, 25.0) if case.estimator == "impact" else (FN_HZ - 6 * bw, FN_HZ + 6 * bw)
    out = []
    var = _crlb_var(case, rec, band)
    if case.path == "modes":
        return [_modes_draw(rec, band, var)]
    for method in case.methods:
        try:
            res = stages.damping(rec, file="bench", method=method, band_hz=band, n_boot=500)
        except InputError:
            out.append((method, np.nan, np.nan, np.nan, False, True, var))
            continue
        m = res["modes"][0]
        flagged = bool(res.get("flags") or res.get("misfit"))
        out.append((method, m["zeta"], *m["zeta_ci95"], flagged, False, var))
    return out


def _modes_draw(rec: FRFRecord, band, var: float) -> tuple:
    """``pipeline modes`` on the band: the mode near FN_HZ, flagged where the result or the
    mode is, refused where there is none or it has no damping."""
    nan = float("nan")
    try:
        out = stages.modes(rec, file="bench", band_hz=band)
    except InputError:
        return ("modes", nan, nan, nan, False, True, var)
    near = [m for m in out["modes"] if abs(m["fn_hz"] / FN_HZ - 1) < 0.05]
    if len(near) != 1 or near[0].get("zeta") is None:
        return ("modes", nan, nan, nan, False, True, var)
    flagged = bool(out.get("flags")) or bool(near[0].get("flag"))
    return ("modes", near[0]["zeta"], *near[0]["zeta_ci95"], flagged, False, var)


def _row(case: Case, method: str, draws: list[tuple]) -> dict:
    z = np.array([d[1] for d in draws])
    truth = case.modal_modes[int(method[-1]) - 1][1] if method.startswith("modal-mode-") else ZETA
    lo, hi = np.array([d[2] for d in draws]), np.array([d[3] for d in draws])
    flagged, refused = np.array([d[4] for d in draws]), np.array([d[5] for d in draws])
    ok = ~flagged & ~refused
    answered = ~refused
    cover = np.mean((lo[ok] <= truth) & (truth <= hi[ok])) if ok.any() else np.nan
    bad_rate = float(np.mean(flagged | refused))
    # rounded: 196 of 200 is 98.0 %, inside 95 +- 3 %, though 0.98 - 0.95 exceeds 0.03 in binary
    if ok.sum() >= 0.1 * len(draws) and round(abs(cover - 0.95), 9) <= 0.03 and bad_rate <= 0.05:
        verdict = "PASS"
    elif ok.sum() < 0.1 * len(draws) and bad_rate >= 0.9:
        verdict = "PASS (flagged)"
    else:
        verdict = "FAIL"
    za = z[answered]
    var = np.array([d[6] for d in draws])
    rms = float(np.sqrt(np.mean((za - truth) ** 2))) if za.size else np.nan
    crlb_sd = float(np.sqrt(np.nanmean(var))) if np.isfinite(var).any() else np.nan
    ratio = rms / crlb_sd if np.isfinite(crlb_sd) and crlb_sd > 0 else np.nan
    modelled = (case.path != "scipy-csd" and case.estimator != "impact" and
                method in EFFICIENT)
    return {"case": case.name, "path": case.path, "estimator": method,
            "lines_per_band": case.lines_per_band or "", "draws": len(draws),
            "answered": int(answered.sum()), "flagged": int(flagged.sum()),
            "refused": int(refused.sum()),
            "bias_pct": f"{100 * (za.mean() / truth - 1):.3f}" if za.size else "",
            "sd_pct": f"{100 * za.std() / truth:.3f}" if za.size else "",
            "ci_sd_pct": (f"{100 * np.mean((hi - lo)[answered]) / 3.92 / truth:.3f}"
                          if za.size else ""),
            "coverage_unflagged": "" if np.isnan(cover) else f"{cover:.3f}",
            "coverage_all": (f"{np.mean((lo <= truth) & (truth <= hi)):.3f}" if answered.all()
                             else ""),
            "flag_or_refuse_rate": f"{bad_rate:.3f}", "verdict": verdict,
            "rms_pct": "" if np.isnan(rms) else f"{100 * rms / truth:.3f}",
            "crlb_sd_pct": "" if np.isnan(crlb_sd) else f"{100 * crlb_sd / truth:.3f}",
            "rms_over_crlb": "" if np.isnan(ratio) else f"{ratio:.2f}",
            "rms_verdict": ("" if np.isnan(ratio) or not modelled else
                            "PASS" if ratio <= RMS_TARGET else "FAIL")}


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
        One row per case and method (fit, real part, half power; decrement, sine fit).
    """
    rows = []
    for case, draws in montecarlo.draws(_draw, cases, n_draws, workers, SEED):
        for k, method in enumerate(case.methods):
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
