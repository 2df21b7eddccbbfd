"""Accuracy of the damping estimators against the Cramér-Rao lower bound (Monte Carlo).

Each case is a known structure with its noise model: circular complex Gaussian noise on the FRF
lines (E|n|^2 = sigma^2, sigma a fraction of the peak |H|) or white Gaussian noise on a free
decay. Every draw adds fresh noise from a seeded generator and runs each estimator that applies;
the bias, the RMS error, their ratio to sqrt(CRLB), and how often the estimator's 95 % interval
covers the truth are reported per case, estimator and parameter.

The bound is computed for the parameter model the estimator assumes (column ``crlb_model``):

* ``fit`` -- modes with complex modal constants plus the residuals R0, U2, R2
  (:func:`pipeline.crlb.frf_fit_bound`, ``residuals=True``);
* ``real-part``, ``half-power`` -- they assume a lone viscous mode: the exact modal model without
  residuals over the same lines (``residuals=False``);
* ``log-decrement``, ``sine-fit`` -- the decaying sinusoid with an offset
  (:func:`pipeline.crlb.decay_bound`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline import crlb
from pipeline.bench import montecarlo
from pipeline.damping.decay import log_decrement
from pipeline.damping.sinefit import decaying_sinusoid_fit
from pipeline.damping.fit import fit_modes
from pipeline.damping.halfpower import half_power_damping
from pipeline.damping.realpart import real_part_damping
from pipeline.errors import InputError
from pipeline.records import Channel, FRFRecord, TimeRecord

SEED = 20261213
COLUMNS = ["case", "estimator", "parameter", "mode", "truth", "mean", "bias", "rms", "crlb_sd",
           "rms_over_crlb", "bias_over_crlb", "coverage", "coverage_all_draws", "n_draws",
           "n_failed", "target", "crlb_model"]

#: The real part's targets (issue: real data): it answers on >= 99 % of the draws wherever the
#: fit's sqrt(CRLB) of zeta is below 10 % of zeta, with RMS <= 3 sqrt(CRLB) and coverage
#: 95 +/- 3 % over all draws (a refusal counts as a miss).
REAL_PART_TARGET = {"answered": 0.99, "rms_over_crlb": 3.0, "coverage": (0.92, 0.98)}


@dataclass(frozen=True)
class FRFCase:
    name: str
    form: str                      # "receptance" or "accelerance"
    modes: tuple[tuple[float, float], ...]
    start_hz: float
    step_hz: float
    count: int
    snr: float                     # peak |H| / sigma
    mode_bands: tuple[tuple[float, float], ...] = field(default=())  # real-part/half-power bands
    #: model error: the fit is given only the first `fit_modes` modes over `fit_band_hz` (the
    #: others leak in from outside the band); None fits every mode over every line
    fit_modes: int | None = None
    fit_band_hz: tuple[float, float] | None = None
    #: an analyzer's H1 estimate from this many averages (output noise at peak |H| / snr per
    #: average), with its coherence: the production noise model of line_noise; None draws
    #: white line noise at peak |H| / snr and no coherence
    averages: int | None = None


@dataclass(frozen=True)
class DecayCase:
    """A record as Section 5.2 took them: steady forcing at resonance for ``forced_s``, then the
    drive is switched off and the structure decays freely (displacement and velocity
    continuous). ``snr``: the forced amplitude over the noise's standard deviation."""

    name: str
    fn_hz: float
    zeta: float
    fs_hz: float
    duration_s: float
    snr: float
    forced_s: float = 4.0


CASES = (
    FRFCase("sdof-accelerance-5hz", "accelerance", ((4.97, 0.0070),), 4.6, 0.004, 201, 100.0),
    FRFCase("sdof-receptance-48hz", "receptance", ((47.86, 0.0140),), 45.0, 0.02, 301, 100.0),
    FRFCase("pair-7.60-9.09hz", "receptance", ((7.60, 0.0015), (9.09, 0.0023)), 7.0, 0.0025,
            1201, 100.0, mode_bands=((7.45, 7.75), (8.95, 9.25))),
    FRFCase("low-snr-36.9hz", "receptance", ((36.91, 0.0018),), 35.0, 0.0125, 401, 15.0,
            mode_bands=((36.5, 37.3),)),
    # Table 5-3's mode 2 controlled: one mode fitted over 6.8-8.2 Hz while mode 3 (9.09 Hz)
    # leaks in from above the band
    FRFCase("leak-7.60-with-9.09hz", "receptance", ((7.60, 0.0423), (9.09, 0.0167)), 6.8,
            0.0025, 561, 200.0, mode_bands=((7.2, 8.0),), fit_modes=1, fit_band_hz=(6.8, 8.2)),
    # an H1 estimate of 50 averages with its coherence (the intervals' production noise path)
    FRFCase("h1-50avg-47.86hz", "receptance", ((47.86, 0.0140),), 45.0, 0.02, 301, 15.0,
            averages=50),
    DecayCase("decay-1.38hz-zeta0.0122", 1.38, 0.0122, 50.0, 44.0, 100.0),
    DecayCase("decay-1.38hz-zeta0.034", 1.38, 0.034, 50.0, 24.0, 100.0),
    DecayCase("decay-10hz-zeta0.002", 10.0, 0.002, 200.0, 34.0, 100.0, forced_s=2.0),
)


def _frf_truth(case: FRFCase) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lines, the true FRF in the case's form, and the receptance-like version."""
    f = case.start_hz + case.step_hz * np.arange(case.count)
    w = 2 * np.pi * f
    g = np.zeros(f.size, dtype=complex)
    for fn, zeta in case.modes:
        wn = 2 * np.pi * fn
        g += wn ** 2 / (wn ** 2 - w ** 2 + 2j * zeta * wn * w)
    h = -w ** 2 * g if case.form == "accelerance" else g
    return f, h, g


def _line_sigma(case: FRFCase, h: np.ndarray) -> float:
    """E|noise|^2 = sigma^2 per line: white line noise, or an H1 estimate's from `averages`
    averages of unit complex Gaussian input (E[1 / Sxx] = 1 / (n_d - 1))."""
    sigma = np.abs(h).max() / case.snr
    return sigma / np.sqrt(case.averages - 1) if case.averages else sigma


def frf_bounds(case: FRFCase) -> dict[str, dict]:
    """sqrt(CRLB) of the modal fit on one FRF case, with and without the residual terms.

    Parameters
    ----------
    case : FRFCase
        The case.

    Returns
    -------
    dict
        ``{"fit": ..., "exact": ...}``, each :func:`pipeline.crlb.frf_fit_bound`'s standard
        deviations.
    """
    f, h, _ = _frf_truth(case)
    sigma = _line_sigma(case, h)
    sigma_g = sigma / (2 * np.pi * f) ** 2 if case.form == "accelerance" else sigma
    modes = [(fn, z, crlb.modal_constant(fn, z)) for fn, z in case.modes]
    return {"fit": crlb.frf_fit_bound(f, modes, sigma_g, residuals=True),
            "exact": crlb.frf_fit_bound(f, modes, sigma_g, residuals=False)}


def decay_truth(case: DecayCase) -> tuple[np.ndarray, np.ndarray, dict]:
    """Samples, the noise-free record, and the free part's decaying-sinusoid parameters
    (amplitude, phase at the switch-off, which is the bound's time origin).

    Parameters
    ----------
    case : DecayCase
        The case.

    Returns
    -------
    t : ndarray
        Sample times, s.
    y : ndarray
        The noise-free record.
    free : dict
        ``{"amplitude", "phase", "free"}`` of the free part.
    """
    t = np.arange(int(round(case.duration_s * case.fs_hz))) / case.fs_hz
    wn = 2 * np.pi * case.fn_hz
    sigma, wd = case.zeta * wn, wn * np.sqrt(1 - case.zeta ** 2)
    x0, v0 = np.cos(wn * case.forced_s), -wn * np.sin(wn * case.forced_s)
    b = (v0 + sigma * x0) / wd
    amp, phase = float(np.hypot(x0, b)), float(np.arctan2(-b, x0))
    tau = t - case.forced_s
    y = np.where(tau < 0, np.cos(wn * t),
                 amp * np.exp(-sigma * np.maximum(tau, 0)) * np.cos(wd * tau + phase))
    return t, y, {"amplitude": amp, "phase": phase, "free": tau >= 0}


def _frf_draw(case: FRFCase, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    f, h, _ = _frf_truth(case)
    resp = "acceleration" if case.form == "accelerance" else "displacement"
    if case.averages:
        # the analyzer: n_d blocks of input X and output Y = H X + N, then H1 and coherence
        nd, noise = case.averages, np.abs(h).max() / case.snr
        x = (rng.standard_normal((nd, f.size)) + 1j * rng.standard_normal((nd, f.size))) / np.sqrt(2)
        n = (rng.standard_normal((nd, f.size)) + 1j * rng.standard_normal((nd, f.size))) / np.sqrt(2)
        y = h * x + noise * n
        sxy, sxx = np.sum(y * np.conj(x), axis=0), np.sum(np.abs(x) ** 2, axis=0)
        syy = np.sum(np.abs(y) ** 2, axis=0)
        frf = FRFRecord(f, sxy / sxx, Channel("resp", resp), Channel("force", "force"),
                        coherence=np.abs(sxy) ** 2 / (sxx * syy), n_averages=nd, source="bench")
    else:
        sigma = _line_sigma(case, h)
        noisy = h + sigma * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
        frf = FRFRecord(f, noisy, Channel("resp", resp), Channel("force", "force"), source="bench")
    band = (float(f[0]), float(f[-1]))
    out: dict = {}
    n = case.fit_modes or len(case.modes)
    try:
        res = fit_modes(frf, case.fit_band_hz or band, n)
        out["fit"] = [(m.fn_hz, m.fn_ci95_hz, m.zeta, m.zeta_ci95) for m in res.modes]
    except InputError:
        out["fit"] = None
    bands = case.mode_bands or (band,)
    rp, hp = [], []
    for k, b in enumerate(bands):
        try:
            r = real_part_damping(frf, b, n_boot=400, seed=seed + k)
            rp.append((r.fn_hz, r.fn_ci95_hz, r.zeta, r.zeta_ci95))
        except InputError:
            rp.append(None)
        try:
            r = half_power_damping(frf, b, n_boot=300, seed=seed + k)
            hp.append((r.fn_hz, r.fn_ci95_hz, r.zeta, r.zeta_ci95))
        except InputError:
            hp.append(None)
    out["real-part"], out["half-power"] = rp, hp
    return out


def _decay_draw(case: DecayCase, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    t, y, _ = decay_truth(case)
    noisy = y + rng.standard_normal(t.size) / case.snr
    rec = TimeRecord(t0_s=0.0, dt_s=1 / case.fs_hz, values=noisy,
                     channel=Channel("film", "voltage"), source="bench")
    out: dict = {}
    r = None
    try:
        r = log_decrement(rec)
        scale = 1 / np.sqrt(1 - r.zeta ** 2)  # fd interval -> fn interval (zeta's share is small)
        out["log-decrement"] = [(r.fn_hz, (r.fd_ci95_hz[0] * scale, r.fd_ci95_hz[1] * scale),
                                 r.zeta, r.zeta_ci95)]
        # the decrement's cross-checks (pipeline.compare flags disagreement from their
        # intervals): zeta only
        for name, check in (("sine-bandpassed", r.sine_fit), ("hilbert", r.hilbert)):
            ci = check.zeta_ci95
            out[name] = [(None, None, check.zeta, tuple(ci) if ci is not None else None)]
    except InputError:
        out["log-decrement"] = out["sine-bandpassed"] = out["hilbert"] = [None]
    try:
        r = decaying_sinusoid_fit(rec, onset_s="auto", decrement=r)
        out["sine-fit"] = [(r.fn_hz, r.fn_ci95_hz, r.zeta, r.zeta_ci95)]
    except InputError:
        out["sine-fit"] = [None]
    return out


def _draw(args):
    case, seed = args
    return _frf_draw(case, seed) if isinstance(case, FRFCase) else _decay_draw(case, seed)


def _stats(values: list, truth: float, sd: float, cis: list) -> dict:
    v = np.asarray(values, float)
    err = v - truth
    rms = float(np.sqrt(np.mean(err ** 2)))
    cov = ("" if not cis or any(c is None for c in cis) else
           f"{np.mean([lo <= truth <= hi for lo, hi in cis]):.3f}")
    return {"truth": f"{truth:.6g}", "mean": f"{v.mean():.8g}", "bias": f"{err.mean():.4g}",
            "rms": f"{rms:.4g}", "crlb_sd": f"{sd:.4g}", "rms_over_crlb": f"{rms / sd:.3f}",
            "bias_over_crlb": f"{err.mean() / sd:+.3f}", "coverage": cov}


def _real_part_target(row: dict, rel_bound: float, model_error: bool = False) -> str:
    """PASS/FAIL of :data:`REAL_PART_TARGET` for one real-part zeta row; in a case with model
    error (a mode leaking in, where Eq. (5-1)'s lone-mode assumption fails) the target is
    that no draw gives a silently wrong number: each is refused with the reason or its interval
    covers the truth, on at least the coverage target's lower end of the draws."""
    t = REAL_PART_TARGET
    n, failed = int(row["n_draws"]), int(row["n_failed"])
    if model_error:
        honest = (failed + float(row.get("coverage_all_draws") or 0) * n) / n
        return (("PASS" if honest >= t["coverage"][0] else "FAIL") +
                f" (model error: refused {failed / n:.3f}, refused or covering {honest:.3f})")
    if rel_bound >= 0.1:
        return "n/a (sqrt(CRLB) >= 10 % of zeta)"
    checks = [(n - failed) / n >= t["answered"]]
    if "rms_over_crlb" in row:
        cov = float(row["coverage_all_draws"])
        checks += [float(row["rms_over_crlb"]) <= t["rms_over_crlb"],
                   t["coverage"][0] <= cov <= t["coverage"][1]]
    return ("PASS" if all(checks) else "FAIL") + (
        f" (answered {(n - failed) / n:.3f}, rms {row.get('rms_over_crlb', '-')}, coverage of all "
        f"draws {row.get('coverage_all_draws', '-')})")


def _case_models(case) -> tuple[dict, tuple, dict]:
    """A case's Cramér-Rao bounds, its true (fn, zeta) per mode, and per estimator the bound's
    key and the text of the model the bound assumes."""
    if isinstance(case, FRFCase):
        bounds = frf_bounds(case)
        truths = case.modes
        fit_text = ("modes + residuals R0, U2, R2 (the fit's model)" if not case.fit_modes
                    else "every mode + residuals; the fit is given one mode (model "
                         "error: the other leaks in from above the band)")
        models = {"fit": ("fit", fit_text),
                  "real-part": ("exact", "exact modal model, no residuals (a lone mode)"),
                  "half-power": ("exact", "exact modal model, no residuals (a lone mode)")}
    else:
        t, _, _ = decay_truth(case)
        b = crlb.switch_off_bound(t, np.array([1.0, 0.0, case.fn_hz, case.forced_s,
                                               case.zeta, case.fn_hz, 0.0]),
                                  1 / case.snr)
        bounds = {"decay": {"fn_sd_hz": [b["fn_sd_hz"]], "zeta_sd": [b["zeta_sd"]]}}
        truths = ((case.fn_hz, case.zeta),)
        text = ("forced sinusoid, switch-off time, free decay from the state reached "
                "there, offset; white noise")
        models = {e: ("decay", text) for e in ("log-decrement", "sine-fit",
                                                "sine-bandpassed", "hilbert")}
    return bounds, truths, models


def run(n_draws: int = 200, workers: int = 2, cases=CASES) -> list[dict]:
    """Monte Carlo over every case; rows of :data:`COLUMNS`.

    Parameters
    ----------
    n_draws : int
        Seeded draws per case.
    workers : int
        Processes.
    cases : sequence
        The cases.

    Returns
    -------
    list of dict
        Rows of the part's CSV.
    """
    rows = []
    for case, draws in montecarlo.draws(_draw, cases, n_draws, workers, SEED, chunksize=8):
        bounds, truths, models = _case_models(case)
        for est, (bkey, model_text) in models.items():
            for k, (fn, zeta) in enumerate(truths):
                if est == "fit":
                    if k >= (case.fit_modes or len(truths)):
                        continue  # a leaking mode the fit is not given
                    got = [d["fit"][k] if d["fit"] else None for d in draws]
                else:
                    bands = getattr(case, "mode_bands", ())
                    if bands and k >= len(bands):
                        continue  # no band of its own for the one-mode methods
                    got = [d[est][k] if len(d[est]) > k else None for d in draws]
                ok = [g for g in got if g is not None]
                for par, idx, truth, sd in (
                        ("fn_hz", 0, fn, bounds[bkey]["fn_sd_hz"][k]),
                        ("zeta", 2, zeta, bounds[bkey]["zeta_sd"][k])):
                    if ok and ok[0][idx] is None:
                        continue  # the estimator gives no such parameter
                    row = {"case": case.name, "estimator": est, "parameter": par,
                           "mode": str(k + 1), "n_draws": str(n_draws),
                           "n_failed": str(n_draws - len(ok)), "crlb_model": model_text}
                    if ok:
                        row |= _stats([g[idx] for g in ok], truth, sd,
                                      [g[idx + 1] for g in ok])
                        if all(g[idx + 1] is not None for g in ok):
                            hits = sum(g[idx + 1][0] <= truth <= g[idx + 1][1] for g in ok)
                            row["coverage_all_draws"] = f"{hits / n_draws:.3f}"
                    if est == "real-part" and par == "zeta":
                        row["target"] = _real_part_target(row, sd / zeta,
                                                          bool(case.fit_modes))
                    rows.append(row)
    return rows
