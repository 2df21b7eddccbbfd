"""The measurement chain taken out of a damping result: the resolution bias of a windowed
FRF estimate, the correlation of its lines, and an impact test's exponential window.

Where an FRF's settings state its window (``pipeline frf`` writes them; so do analyzers that
export their settings), the estimator is run again on the window-smoothed model of its own
result (:func:`pipeline.damping.chain.smoothed`) until the smoothed model gives back what the
data gave (a fixed point, at most :data:`ITERATIONS` runs): the difference is the resolution
bias, removed from fn and zeta, its interval shifted with it. The correction's own standard
uncertainty, :data:`BIAS_UNCERTAINTY` of the bias removed, is added to the half-widths in
quadrature. Where the settings also give the segment, overlap and averages, the fit is run on
:data:`NOISE_DRAWS` H1 estimates simulated through the chain: their mean's departure is its
noise-induced bias, and their scatter its interval (the leakage's errors are correlated from
line to line in ways no sandwich of the residuals follows). Otherwise the lines' correlation is
the estimators' own business: the fit's covariance is a sandwich over the correlated lines
(:func:`pipeline.inference.hac_covariance`), and both test the lines' whiteness as many lines
apart as the window correlates them (:func:`pipeline.damping.chain.correlated_lines`).
A correction of more than half of zeta is flagged
``RESOLUTION``: the lines are too coarse for the model to be trusted. An exponential window's
damping is removed afterwards (:func:`pipeline.spectral.exponential_correction`).

Where an FRF does not say how it was made (no window, no swept or stepped sine, evenly spaced
lines), the bias a Hann window would make is bounded as ``pipeline modal`` and ``modes`` bound
theirs (:func:`spacing_bound`): the value stays, the interval reaches over the bias on its
side, and the result is flagged ``RESOLUTION`` saying it assumed a Hann window.
"""

from __future__ import annotations

import zlib

import numpy as np

from pipeline.damping.chain import (BIAS_UNCERTAINTY, ITERATIONS, NOISE_DRAWS, NOISE_SEED,
                                    WARM_DECAYS, Z95, Chain, chain_of, kernel, output_noise,
                                    simulated, smoothed)
from pipeline.damping.tfmodel import model_frf
from pipeline.errors import InputError
from pipeline.inference import t95
from pipeline.poles import damped_rad_s
from pipeline.records import Channel, FRFRecord, TimeRecord
from pipeline.spectral import FRFSettings, estimate_frfs, exponential_correction

_ANY = Channel("any", "dimensionless")
#: The Hann kernel's resolution bias of zeta, about HANN_BIAS zeta / L^2 at L lines per
#: half-power band (1.5 fits 9.5 % at 4 lines and 1.5 % at 10, a bound at 2 where it is 28 %).
HANN_BIAS = 1.5
#: A bias bound below this share of the interval's half-width is left out (it moves coverage by
#: less than half a percent).
BOUND_SHARE = 0.1
#: A removed bias above this share of zeta is flagged RESOLUTION.
RESOLUTION_LIMIT = 0.5


def _model(out: dict, method: str, frf: FRFRecord):
    """``model(freq_hz, [(fn, zeta), ...])``: the result's own model with other poles (the fit's
    modes and residual terms; for the real part, one mode of unit residue in the FRF's form)."""
    if method == "fit":
        base, order = out, out["motion_order"]
    else:
        zero = [0.0, 0.0]
        base = {"modes": [{} for _ in out["modes"]], "residual_upper": zero,
                "residual_upper_2": zero, "residual_lower": zero, "omega_scale_rad_s": 1.0}
        order = frf.motion_order or 0

    def model(freq_hz, modes):
        ms = []
        for m, (fn, z) in zip(base["modes"], modes):
            # the real part's mode: 1 / (s^2 + 2 zeta wn s + wn^2), residue -j / (2 wd)
            wd = damped_rad_s(2 * np.pi * fn, z)
            ms.append(dict(m, fn_hz=fn, zeta=z) if method == "fit" else
                      {"fn_hz": fn, "zeta": z, "modal_constant": [0.0, -0.5 / wd]})
        return model_frf(freq_hz, ms, base, order)
    return model


def _smoothed_record(frf: FRFRecord, out: dict, model, theta, chain) -> FRFRecord:
    """The window-smoothed `model` at poles `theta` on the FRF's lines in the result's band (and
    4 lines either side), with the FRF's coherence and averages."""
    df = frf.freq_hz[1] - frf.freq_hz[0]
    near = ((frf.freq_hz >= out["band_hz"][0] - 4 * df) &
            (frf.freq_hz <= out["band_hz"][1] + 4 * df))
    lines = frf.freq_hz[near]
    h = smoothed(lambda f: model(f, theta), lines, chain)
    return FRFRecord(freq_hz=lines, h=h, response=frf.response, reference=frf.reference,
                     coherence=None if frf.coherence is None else frf.coherence[near],
                     n_averages=frf.n_averages)


def _bias(frf, out, method, estimate, chain) -> list[tuple[float, float]]:
    """The resolution bias of fn and zeta per mode, at the fixed point; for the fit, with its
    noise-induced bias on such lines (:func:`_noise_bias`) added."""
    seen = [(m["fn_hz"], m["zeta"]) for m in out["modes"]]
    model = _model(out, method, frf)
    theta = list(seen)
    for _ in range(ITERATIONS):
        got = [(m["fn_hz"], m["zeta"]) for m in
               estimate(_smoothed_record(frf, out, model, theta, chain))["modes"]]
        theta = [(t[0] + s[0] - g[0], t[1] + s[1] - g[1]) for t, s, g in zip(theta, seen, got)]
    bias = [(s[0] - t[0], s[1] - t[1], None, None) for s, t in zip(seen, theta)]
    if method != "fit" or not simulated(frf):
        return bias
    noise = _noise_bias(frf, out, estimate, chain, theta,
                        [(m["fn_hz"], m["zeta"]) for m in
                         estimate(_smoothed_record(frf, out, model, theta, chain))["modes"]])
    return [(b[0] + n[0], b[1] + n[1], n[2], n[3]) for b, n in zip(bias, noise)]


def _simulation(frf, out, chain, theta):
    """``simulate(ratio) -> FRFRecord``: an H1 estimate made through the FRF's chain (its
    segment, overlap, averages and window) from the result's model at poles `theta`, driven by
    white force, with white output noise of `ratio` times the force's power. The record runs WARM_DECAYS decay times of its slowest mode before the
    segments begin, as a measured one does (a circular record, without them, scattered 8 %
    more at 2 lines per half-power band); seeded by the FRF's bytes (deterministic, and not the
    same simulated noise for every recording of a campaign)."""
    seg, n_avg = int(frf.settings["segment_n"]), int(frf.settings["averages"])
    overlap = float(frf.settings["overlap"])
    df = float(frf.freq_hz[1] - frf.freq_hz[0])
    n = (seg - int(round(overlap * seg))) * (n_avg - 1) + seg
    fs = seg * df
    slow = min(z * 2 * np.pi * fn for fn, z in theta)
    warm = int(min(max(np.ceil(WARM_DECAYS / max(slow, 1e-9) * fs), seg), 20 * n))
    f = np.fft.rfftfreq(n + warm, 1 / fs)
    zero = [0.0, 0.0]
    bare = {"modes": out["modes"], "residual_upper": zero, "residual_upper_2": zero,
            "residual_lower": zero, "omega_scale_rad_s": 1.0, "motion_order": out["motion_order"]}
    h = _model(bare, "fit", frf)(np.maximum(f, 1e-9 * df), theta) * (f > 0)
    # over the band (and 6 lines either side) the result's whole model, its residual terms with
    # it: a mode leaking in from outside needs them in the simulated lines as in the measured
    # ones (without them a mode at 1.5 fn left +0.39 % of zeta and 81.5 % coverage); outside,
    # where the residual terms grow without bound, the modes alone
    near = (f >= out["band_hz"][0] - 6 * df) & (f <= out["band_hz"][1] + 6 * df) & (f > 0)
    h[near] = _model(out, "fit", frf)(f[near], theta)
    rng = np.random.default_rng([NOISE_SEED, zlib.crc32(np.ascontiguousarray(frf.h).tobytes())])

    def simulate(ratio: float) -> FRFRecord:
        x = rng.standard_normal(n + warm)
        y = np.fft.irfft(h * np.fft.rfft(x), n + warm) + np.sqrt(ratio) * rng.standard_normal(
            n + warm)
        return estimate_frfs(TimeRecord(0.0, 1 / fs, x[warm:], frf.reference),
                             [TimeRecord(0.0, 1 / fs, y[warm:], frf.response)],
                             FRFSettings(segment_n=seg, overlap=overlap,
                                         window=chain.window)).frfs[0]
    return simulate


def _incoherent(frf: FRFRecord, band_hz) -> np.ndarray:
    """|H|^2 (1 - g2) / g2 on the band's lines: the output's incoherent power over the
    force's."""
    inside = (frf.freq_hz >= band_hz[0]) & (frf.freq_hz <= band_hz[1])
    g2 = np.clip(frf.coherence[inside], 1e-12, 1 - 1e-12)
    return np.abs(frf.h[inside]) ** 2 * (1 - g2) / g2


def _noise_bias(frf, out, estimate, chain, theta, expected) -> list[tuple[float, ...]]:
    """The fit on windowed, averaged lines through its chain (:func:`_simulation`): its
    noise-induced bias, the mean of its results on NOISE_DRAWS simulated H1 estimates less its
    result on their expectation `expected`, and their scatter. The output noise is what the
    FRF's incoherence holds beyond the leakage of two noise-free simulations
    (:func:`output_noise`).

    Returns
    -------
    list of (dfn, dzeta, sd_fn, sd_zeta)
        Per mode: the bias, and the standard deviation of one simulated fit.
    """
    simulate = _simulation(frf, out, chain, theta)
    leak = np.mean([_incoherent(simulate(0.0), out["band_hz"]) for _ in range(2)], axis=0)
    ratio = output_noise(_incoherent(frf, out["band_hz"]), leak)
    got = np.asarray([[(m["fn_hz"], m["zeta"]) for m in estimate(simulate(ratio))["modes"]]
                      for _ in range(NOISE_DRAWS)])
    mean, sd = got.mean(axis=0), got.std(axis=0, ddof=1)
    return [(float(m[0] - e[0]), float(m[1] - e[1]), float(d[0]), float(d[1]))
            for m, e, d in zip(mean, expected, sd)]


def _shift(ci, centre_old, centre_new, bias, sd=None):
    """The interval moved with its centre, with the bias correction's standard uncertainty
    BIAS_UNCERTAINTY x |bias| added to its half-widths in quadrature; where the simulation
    gives the standard deviation `sd` of one simulated estimate, the interval is instead
    Student's t of NOISE_DRAWS simulated estimates about the new centre (one more estimate,
    the measured one, and the mean's own error: sd sqrt(1 + 1 / NOISE_DRAWS)), with the same
    share of the bias."""
    extra = (Z95 * BIAS_UNCERTAINTY * bias) ** 2
    if sd is not None:
        half = float((t95(NOISE_DRAWS - 1) * sd) ** 2 * (1 + 1 / NOISE_DRAWS) + extra) ** 0.5
        return [centre_new - half, centre_new + half]
    lo, hi = ci
    return [centre_new - float((centre_old - lo) ** 2 + extra) ** 0.5,
            centre_new + float((hi - centre_old) ** 2 + extra) ** 0.5]


#: Lines per half-power band below which half power's interval on windowed random-excitation
#: lines does not hold: in the chain bench (Hann, 50 %, 30 averages, 200 draws) it covered 85,
#: 88.5, 90, 94, 97.5 % at 2, 4, 5, 6, 8 lines.
HALF_POWER_MIN_LINES = 6.0


def _half_power_lines(method: str, mode: dict, frf: FRFRecord, chain) -> list[str]:
    """A RESOLUTION flag for half power on windowed lines too coarse for its interval."""
    if method != "half-power" or chain.impact:
        return []
    lines = 2 * mode["zeta"] * mode["fn_hz"] / float(frf.freq_hz[1] - frf.freq_hz[0])
    if lines >= HALF_POWER_MIN_LINES:
        return []
    return [f"RESOLUTION: half power on {lines:.2g} lines per half-power band of a "
            f"{chain.window}-windowed FRF: its interval does not hold below "
            f"{HALF_POWER_MIN_LINES:g} (85-90 % coverage in make bench); use the fit"]


def corrected(frf: FRFRecord, out: dict, method: str, estimate) -> dict:
    """`out` (a ``pipeline damping`` JSON object of `frf`) with the chain taken out, where the
    FRF's settings state one; `out` itself otherwise.

    Parameters
    ----------
    frf : FRFRecord
        The FRF reduced.
    out : dict
        Its result (``modes`` with ``fn_hz``, ``zeta`` and their ``*_ci95``).
    method : {"fit", "real-part", "half-power"}
        The estimator that made `out`.
    estimate : callable
        ``estimate(frf) -> dict``: the same estimator on another FRF (the smoothed model).

    Returns
    -------
    dict
        The corrected result, with ``chain`` saying what was done and ``flags``.
    """
    chain = chain_of(frf)
    if chain is None:
        return spacing_bound(out, frf.settings, frf.freq_hz)
    flags = list(out.get("flags", []))
    try:
        bias = ([(0.0, 0.0, None, None)] * len(out["modes"]) if chain.impact else
                _bias(frf, out, method, estimate, chain))
    except InputError as err:
        flags.append(f"RESOLUTION: the {chain.window} window's resolution bias could not be "
                     f"computed (the estimator refused its smoothed model: {err.message}); "
                     "the result is not corrected")
        return dict(out, flags=flags)
    modes, notes = [], []
    for m, (dfn, dz, sfn, sz) in zip(out["modes"], bias):
        fn, zeta = m["fn_hz"] - dfn, m["zeta"] - dz
        new = dict(m, fn_hz=fn, zeta=zeta,
                   fn_ci95_hz=(None if m.get("fn_ci95_hz") is None else
                               _shift(m["fn_ci95_hz"], m["fn_hz"], fn, dfn, sfn)),
                   zeta_ci95=_shift(m["zeta_ci95"], m["zeta"], zeta, dz, sz))
        if chain.exp_tau_s:
            new = _exponential(new, chain.exp_tau_s)
        if sz is not None and new["zeta_ci95"][0] <= 0:
            raise InputError(f"the damping of the mode near {fn:.4g} Hz is not resolved: its "
                             f"interval through the chain reaches zero (zeta {zeta:.3g} +- "
                             f"{(new['zeta_ci95'][1] - zeta):.3g})", frf.source or None)
        if abs(dz) > RESOLUTION_LIMIT * max(abs(zeta), 1e-12):
            flags.append(f"RESOLUTION: the {chain.window} window's resolution bias of zeta "
                         f"({dz:+.3g}) is more than {RESOLUTION_LIMIT:g} of zeta; finer lines "
                         "are needed")
        notes.append({"fn_bias_hz": dfn, "zeta_bias": dz})
        modes.append(new)
        flags += _half_power_lines(method, new, frf, chain)
    flags += _exponential_flag(frf, chain)
    chain_out = {"window": chain.window, "impact": chain.impact, "exp_tau_s": chain.exp_tau_s,
                 "modes": notes}
    if any(b[3] is not None for b in bias):  # the result's own ci_method described the sandwich
        out = dict(out, ci_method=(f"Student t of the fit over {NOISE_DRAWS} H1 estimates "
                                   "simulated through the chain from the result's model; "
                                   f"{out.get('noise_model', '')}").rstrip("; "))
    return dict(out, modes=modes, chain=chain_out, **({"flags": flags} if flags else {}))


def _stated_without_leakage(frf: FRFRecord) -> bool:
    """The FRF says it was made without a window on random data (a swept or stepped sine, as
    its reader found the measurement mode; the LPM), or its lines are uneven (no FFT's)."""
    return (frf.settings.get("estimator") == "lpm" or "measurement" in frf.settings
            or not np.allclose(np.diff(frf.freq_hz), frf.freq_hz[1] - frf.freq_hz[0],
                               rtol=1e-6, atol=0))


def _exponential_flag(frf: FRFRecord, chain: Chain) -> list[str]:
    """An impact test's exponential window correlates the FRF's errors over about T / tau lines,
    which no interval here models yet (tried: a sandwich over so many of a band's lines
    under-covers): said, where it applies."""
    if not (chain.impact and chain.exp_tau_s):
        return []
    span = 1.0 / (chain.exp_tau_s * float(frf.freq_hz[1] - frf.freq_hz[0]))
    return [f"CORRELATED LINES: the exponential window (tau = {chain.exp_tau_s:.4g} s) "
            f"correlates the FRF's errors over about {span:.2g} lines, which the interval does "
            "not take into account: it may be too narrow"]


def _exponential(m: dict, tau: float) -> dict:
    fn, zeta = exponential_correction(m["fn_hz"], m["zeta"], tau)
    lo = exponential_correction(m["fn_hz"], m["zeta_ci95"][0], tau)[1]
    hi = exponential_correction(m["fn_hz"], m["zeta_ci95"][1], tau)[1]
    dfn = fn - m["fn_hz"]
    ci = m.get("fn_ci95_hz")  # half power gives fn without an interval
    return dict(m, fn_hz=fn, zeta=zeta, zeta_ci95=[lo, hi],
                fn_ci95_hz=None if ci is None else [ci[0] + dfn, ci[1] + dfn])


def _removed_flags(out: dict) -> dict:
    """`out` (whose ``chain`` says what resolution bias was taken out of each mode) flagged
    ``RESOLUTION`` where the bias removed is more than RESOLUTION_LIMIT of zeta."""
    flags = list(out.get("flags", []))
    for m, b in zip(out["modes"], out["chain"]["modes"]):
        if m.get("zeta") is not None and \
                abs(b["zeta_bias"]) > RESOLUTION_LIMIT * max(abs(m["zeta"]), 1e-12):
            flags.append(f"RESOLUTION: the {out['chain']['window']} window's resolution bias of "
                         f"zeta ({b['zeta_bias']:+.3g}) of the mode near {m['fn_hz']:.5g} Hz is "
                         f"more than {RESOLUTION_LIMIT:g} of zeta; finer lines are needed")
    return dict(out, **({"flags": flags} if flags else {}))


def spacing_bound(out: dict, settings, freq_hz) -> dict:
    """`out` (``pipeline modes`` or ``modal`` on FRFs that do not state a window on random
    data, or ``damping`` on an FRF that does not say how it was made) with each mode's
    zeta interval reaching over the resolution bias its lines' window could make, flagged
    ``RESOLUTION``, where that bias is more than :data:`BOUND_SHARE` of the half-width.

    The bias is predicted as HANN_BIAS zeta / L^2 (L lines per half-power band), scaled by the
    window's kernel width against Hann's; a set that states no window and no swept or stepped
    sine is taken as Hann, and the flag says so.

    Parameters
    ----------
    out : dict
        The result (``modes`` with ``fn_hz``, ``zeta``, ``zeta_ci95``).
    settings : mapping of str to str
        How the FRFs were made (``window``, ``measurement``, ``estimator``, ``hits``).
    freq_hz : ndarray
        Their lines.

    Returns
    -------
    dict
        `out`, bounded where it needs to be.
    """
    if "chain" in out:  # taken out already (pipeline modal on a set that states its window)
        return _removed_flags(out)
    probe = FRFRecord(freq_hz=freq_hz, h=np.ones(freq_hz.size), response=_ANY, reference=_ANY,
                      settings=settings)
    chain = chain_of(probe)
    if chain is None and _stated_without_leakage(probe):
        return out
    if chain is not None and chain.impact:
        flags = list(out.get("flags", [])) + _exponential_flag(probe, chain)
        return dict(out, **({"flags": flags} if flags else {}))
    window = chain.window if chain is not None else "hann"
    u, k = kernel(window)
    hu, hk = kernel("hann")
    scale = HANN_BIAS * float(k @ u ** 2) / float(hk @ hu ** 2)
    df = float(np.median(np.diff(freq_hz)))
    modes, flags = [], list(out.get("flags", []))
    for m in out["modes"]:
        ci = m.get("zeta_ci95")
        if not ci or m.get("zeta") is None:
            modes.append(m)
            continue
        lines = 2 * m["zeta"] * m["fn_hz"] / df
        if lines < 1:  # no line inside the half-power band: the lines do not resolve zeta
            modes.append(dict(m, zeta_ci95=[0.0, ci[1]]))
            flags.append(f"RESOLUTION: the mode near {m['fn_hz']:.5g} Hz has {lines:.2g} lines "
                         "per half-power band: the lines do not resolve its zeta, which can lie "
                         "anywhere below the interval's upper end")
            continue
        bias = scale * m["zeta"] / lines ** 2
        if bias <= BOUND_SHARE * (ci[1] - ci[0]) / 2:
            modes.append(m)
            continue
        modes.append(dict(m, zeta_ci95=[ci[0] - bias, ci[1]]))
        said = "its FRFs' " + window if chain is not None else "a Hann (assumed: the files do not say)"
        flags.append(f"RESOLUTION: the mode near {m['fn_hz']:.5g} Hz has {lines:.3g} lines per "
                     f"half-power band; {said} window's resolution bias of zeta may reach "
                     f"{bias:+.3g} ({100 * bias / m['zeta']:+.2g} %), not removed here (pipeline "
                     "damping removes it from FRFs that state their window): the interval "
                     "reaches over it")
    return dict(out, modes=modes, **({"flags": flags} if flags else {}))
