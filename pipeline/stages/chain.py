"""The measurement chain taken out of a damping result: the resolution bias of a windowed
FRF estimate, the correlation of its lines, and an impact test's exponential window.

Where an FRF's settings state its window (``pipeline frf`` writes them; so do analyzers that
export their settings), the estimator is run again on the window-smoothed model of its own
result (:func:`pipeline.damping.chain.smoothed`) until the smoothed model gives back what the
data gave (a fixed point, at most :data:`ITERATIONS` runs): the difference is the resolution
bias, removed from fn and zeta, its interval shifted with it. The correction's own standard
uncertainty, :data:`BIAS_UNCERTAINTY` of the bias removed, is added to the half-widths in
quadrature. The lines' correlation is the estimators' own business: the fit's covariance is a
sandwich over the correlated lines (:func:`pipeline.inference.hac_covariance`), and both test
the lines' whiteness as many lines apart as the window correlates them
(:func:`pipeline.damping.chain.correlated_lines`).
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

from pipeline.damping.chain import Chain, chain_of, kernel, smoothed
from pipeline.damping.tfmodel import model_frf
from pipeline.errors import InputError
from pipeline.poles import damped_rad_s
from pipeline.records import Channel, FRFRecord
from pipeline.spectral import exponential_correction

ITERATIONS = 3
#: Simulated H1 estimates for the fit's noise-induced bias (:func:`_noise_bias`), and their seed.
NOISE_DRAWS = 8
NOISE_SEED = 20261224
_ANY = Channel("any", "dimensionless")
#: The Hann kernel's resolution bias of zeta, about HANN_BIAS zeta / L^2 at L lines per
#: half-power band (1.5 fits 9.5 % at 4 lines and 1.5 % at 10, a bound at 2 where it is 28 %).
HANN_BIAS = 1.5
#: A bias bound below this share of the interval's half-width is left out (it moves coverage by
#: less than half a percent).
BOUND_SHARE = 0.1
#: Standard uncertainty of the bias correction, a share of the bias removed: what the
#: correction left in a time-domain Monte Carlo of Hann / 50 % overlap H1 was 1-18 % of what it
#: removed at 2-40 lines per half-power band (docs/chain.md).
BIAS_UNCERTAINTY = 0.1
Z95 = 1.959964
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
    bias = [(s[0] - t[0], s[1] - t[1], 0.0, 0.0) for s, t in zip(seen, theta)]
    if method != "fit" or not {"segment_n", "overlap", "averages"} <= set(frf.settings):
        return bias
    noise = _noise_bias(frf, out, estimate, chain, theta,
                        [(m["fn_hz"], m["zeta"]) for m in
                         estimate(_smoothed_record(frf, out, model, theta, chain))["modes"]])
    return [(b[0] + n[0], b[1] + n[1], n[2], n[3]) for b, n in zip(bias, noise)]


def _leakage_ratio(model, chain, theta, lines) -> np.ndarray:
    """The incoherent output power over the input's that the window's leakage alone gives each
    line under white excitation: the kernel's variance of the model, K * |H|^2 - |K * H|^2
    (E S_yy - |E S_xy|^2 / E S_xx, with E S_xy = (K * H) S_xx). In the chain bench it is some
    50 times the output noise at 2 lines per half-power band, 14 times at 4 and 2 times at 10;
    the simulation makes it itself, and taken as output noise too it had the noise-induced
    bias 3.9 % of zeta at 2 lines where the fits of 40 draws showed 0.5 %."""
    def whole(q):
        return model(q, theta)
    return (smoothed(lambda q: np.abs(whole(q)) ** 2, lines, chain).real -
            np.abs(smoothed(whole, lines, chain)) ** 2)


def _noise_bias(frf, out, estimate, chain, theta, expected) -> list[tuple[float, float]]:
    """The fit's own bias on windowed, averaged lines: the mean of its results on NOISE_DRAWS
    H1 estimates simulated through the FRF's chain (the result's modes driven by white force
    over a record as long as its segments and overlap need, output noise at the level of its
    coherence less what the leakage makes, :func:`_leakage_ratio`), less its result on their
    expectation, `expected`."""
    from pipeline.records import TimeRecord
    from pipeline.spectral import FRFSettings, estimate_frfs

    seg, n_avg = int(frf.settings["segment_n"]), int(frf.settings["averages"])
    overlap = float(frf.settings["overlap"])
    df = float(frf.freq_hz[1] - frf.freq_hz[0])
    hop = seg - int(round(overlap * seg))
    n = hop * (n_avg - 1) + seg
    fs = seg * df
    zero = [0.0, 0.0]
    bare = {"modes": out["modes"], "residual_upper": zero, "residual_upper_2": zero,
            "residual_lower": zero, "omega_scale_rad_s": 1.0, "motion_order": out["motion_order"]}
    f = np.fft.rfftfreq(n, 1 / fs)
    h = _model(bare, "fit", frf)(np.maximum(f, 1e-9 * df), theta) * (f > 0)
    # over the band (and 6 lines either side) the result's whole model, its residual terms with
    # it: a mode leaking in from outside needs them in the simulated lines as in the measured
    # ones, and more parameters carry more noise-induced bias (without them a mode at 1.5 fn
    # left +0.39 % of zeta and 81.5 % coverage); outside, where the residual terms grow without
    # bound, the modes alone
    near = (f >= out["band_hz"][0] - 6 * df) & (f <= out["band_hz"][1] + 6 * df) & (f > 0)
    model = _model(out, "fit", frf)  # the result's whole model, residual terms with it
    h[near] = model(f[near], theta)
    inside = (frf.freq_hz >= out["band_hz"][0]) & (frf.freq_hz <= out["band_hz"][1])
    g2 = np.clip(frf.coherence[inside], 1e-12, 1 - 1e-12)
    ratio = max(float(np.median(np.abs(frf.h[inside]) ** 2 * (1 - g2) / g2 -
                                _leakage_ratio(model, chain, theta, frf.freq_hz[inside]))),
                0.0)  # output noise / input power
    # seeded by the FRF itself: deterministic, and not the same simulated noise for every
    # recording (one seed for all made the draws' sampling error, about a third of the fit's
    # scatter at 10 lines per half-power band, a bias common to a whole campaign)
    rng = np.random.default_rng([NOISE_SEED, zlib.crc32(np.ascontiguousarray(frf.h).tobytes())])
    got = []
    for _ in range(NOISE_DRAWS):
        x = rng.standard_normal(n)
        y = np.fft.irfft(h * np.fft.rfft(x), n) + np.sqrt(ratio) * rng.standard_normal(n)
        sim = estimate_frfs(TimeRecord(0.0, 1 / fs, x, frf.reference),
                            [TimeRecord(0.0, 1 / fs, y, frf.response)],
                            FRFSettings(segment_n=seg, overlap=overlap,
                                        window=chain.window)).frfs[0]
        got.append([(m["fn_hz"], m["zeta"]) for m in estimate(sim)["modes"]])
    got = np.asarray(got)
    mean, se = got.mean(axis=0), got.std(axis=0, ddof=1) / np.sqrt(NOISE_DRAWS)
    return [(float(m[0] - e[0]), float(m[1] - e[1]), float(u[0]), float(u[1]))
            for m, u, e in zip(mean, se, expected)]


def _shift(ci, centre_old, centre_new, bias, sd=0.0):
    """The interval moved with its centre, with the bias correction's standard uncertainty
    BIAS_UNCERTAINTY x |bias| (and the standard error `sd` of a simulated share of it) added to
    its half-widths in quadrature."""
    lo, hi = ci
    extra = (Z95 * BIAS_UNCERTAINTY * bias) ** 2 + (Z95 * sd) ** 2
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
        bias = ([(0.0, 0.0, 0.0, 0.0)] * len(out["modes"]) if chain.impact else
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


def spacing_bound(out: dict, settings, freq_hz) -> dict:
    """`out` (``pipeline modal`` or ``modes``, which do not take the chain out, or ``damping`` on
    an FRF that does not say how it was made) with each mode's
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
