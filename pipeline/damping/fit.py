"""Parametric transfer-function fit: modes with modal constants plus out-of-band residuals.

Model, on a receptance-like FRF G (an accelerance is divided by (j omega)^2, a mobility by
j omega first; a ratio is taken as it is):

.. math::  G(\\omega) = \\sum_{r=1}^{N}\\left(\\frac{A_r}{j\\omega-\\lambda_r}
           + \\frac{A_r^*}{j\\omega-\\lambda_r^*}\\right) + R_0 + U_2\\frac{(j\\omega)^2}
           {\\omega_{max}^2} + \\frac{R_2}{(j\\omega)^2},
           \\qquad \\lambda_r = -\\zeta_r\\omega_r + j\\omega_r\\sqrt{1-\\zeta_r^2}

with complex modal constants :math:`A_r` and complex residuals: :math:`R_0` and :math:`U_2` for
the modes above the band (the first two terms of their series, so that a mode just above the
band, as mode 3 of the Y-structure above the mode-2 band, is followed) and :math:`R_2` for those
below (lower residual). This is the analyzer's
"spring-mass with viscous damper" modal fit the thesis used for Table 5-3 (Zonic 6800), fitted to
every line of the band at once.

Procedure: a rational-fraction-polynomial (Levy) linear least-squares fit gives starting poles
(peak picking with half-power bandwidths if it fails); the constants and residuals follow by
linear least squares for those poles; then all parameters are refined by nonlinear least squares
on the complex FRF, each line weighted by the inverse of its noise (coherence and averages as in
:func:`pipeline.damping.lines.line_noise`). Non-uniform lines are fine.

A mode just outside the band curves the other modes' share beyond what R0, U2 and R2 follow,
and biases a fit that has only them beyond its interval (Table 5-3's mode 2, with mode 3 above
the band). After the fit, a score test asks whether a fourth-order residual term, upper
:math:`(j\\omega/\\omega_{max})^4` or lower :math:`(\\omega_{min}/j\\omega)^4`, lowers the
weighted residuals beyond noise (F-test at :data:`LEAK_P`); where it does, the terms of orders
4, 6 and 8 on that side are added and the fit repeated (one test per term would leave the bias
of the terms it cannot yet see). The result says so in its notes (``LEAK``) and lists the terms
in ``residual_terms``.

Intervals: 95 %, from the Jacobian at the solution, covariance (J^T J)^-1 scaled by the reduced
chi-square of the fit, so that a mis-scaled noise estimate does not mis-state them.

References
----------
D. J. Ewins, *Modal Testing*, 2nd ed., Sections 4.4-4.5 (residual terms) and 4.6 (rational
fraction polynomial); M. H. Richardson and D. L. Formenti, "Parameter estimation from frequency
response measurements using rational fraction polynomials", IMAC 1982.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import fdtri

from pipeline.damping.chain import chain_of, correlated_lines, simulated
from pipeline.damping.lines import growing_noise, line_noise, noise_known
from pipeline.damping.tfmodel import (RFP_MAX_MODES, linear_coefficients, peak_poles,
                                      receptance_like, rfp_poles, score_test, solve,
                                      term_names)
from pipeline.errors import InputError
from pipeline.inference import (ar1_inflation, gauss_newton_covariance, hac_covariance, lag_k,
                                lag_one, t95, white_limit)
from pipeline.records import FRFRecord, fields_dict, plain

#: A fitted mode's peak must exceed this many times the median line noise.
SNR_MIN = 10.0
#: Above PROBE_Z / sqrt(n) the fit is repeated over the band's central 60 %; a shift of more
#: than SHIFT_Z standard errors of the difference is model error, added to the intervals.
PROBE_Z = 2.0
SHIFT_Z = 3.0
#: A mode just outside the band (Table 5-3's mode 3 above the mode-2 band) curves the other
#: modes' share more than R0, U2 and R2 follow. Where an F-test of a fourth-order residual term
#: (upper (j omega / omega_max)^4 or lower (omega_min / j omega)^4, two real parameters; a score
#: test at the solution) rejects "noise" at LEAK_P, the terms of powers LEAK_POWERS on its side
#: are added and the fit is repeated; a lone mode gains them at the rate LEAK_P. In the
#: benchmark's leak case (7.60 Hz fitted over 6.8-8.2 Hz, 9.09 Hz above) three terms give
#: coverage 93-96 % for fn and zeta, two leave fn at 90 %.
LEAK_P = 1e-3
LEAK_POWERS = (4, 6, 8)
#: A fit of the band gives up after MAX_NFEV evaluations, a probe (the central 60 %, one more
#: mode) after PROBE_NFEV: a probe that wanders is no evidence.
MAX_NFEV, PROBE_NFEV = 2000, 300


@dataclass(frozen=True)
class FittedMode:
    """One mode of a fit: natural frequency, damping ratio, modal constant, 95 % intervals."""

    fn_hz: float
    fn_ci95_hz: tuple[float, float]
    zeta: float
    zeta_ci95: tuple[float, float]
    modal_constant: complex


@dataclass(frozen=True)
class FitResult:
    """Outcome of :func:`fit_modes`."""

    modes: tuple[FittedMode, ...]
    residual_upper: complex
    residual_upper_2: complex
    residual_lower: complex
    omega_scale_rad_s: float
    band_hz: tuple[float, float]
    n_lines: int
    form: str
    chi2_reduced: float
    rms_residual: float
    start: str
    noise: str
    notes: tuple[str, ...] = ()
    misfit: str = ""
    residual_lag1: float = 0.0
    #: lowest line of the band, rad/s: the scale of the lower residual terms
    omega_min_rad_s: float = 0.0
    #: residual terms beyond R0, U2 and R2 that the lines wanted (see :data:`LEAK_P`): (side,
    #: power, value), an upper term ``value (j omega / omega_max)^power``, a lower one
    #: ``value (omega_min / j omega)^power``
    residual_terms: tuple[tuple[str, int, complex], ...] = ()
    #: time-derivative order of the FRF's response (0 receptance or ratio, 1 mobility, 2
    #: accelerance): the FRF was divided by (j omega)^order before the fit
    motion_order: int = 0
    #: what the user must know beside the misfit: lines that stand off the model (OUTLIER)
    flags: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """The result as ``pipeline damping --method fit`` writes it (JSON-ready; Hz, rad/s;
        complex values as ``[re, im]``).

        Returns
        -------
        dict
            ``{"modes": [{fn_hz, zeta, intervals, modal_constant}], band, residuals, chi2, notes,
            ...}``.
        """
        out = {"modes": [fields_dict(m) for m in self.modes]}
        out |= {k: plain(getattr(self, k)) for k in (
            "band_hz", "form", "n_lines", "residual_upper", "residual_upper_2", "residual_lower",
            "omega_scale_rad_s", "motion_order", "chi2_reduced", "rms_residual", "start")}
        out["ci_method"] = ("the weighted fit's sandwich covariance, each line's leverage removed "
                            f"(HC3); {self.noise}" if "growing with |H|" in self.noise else
                            f"Jacobian of the weighted fit, scaled by chi2; {self.noise}")
        if self.residual_terms:
            out["omega_min_rad_s"] = self.omega_min_rad_s
            out["residual_terms"] = [{"side": side, "power": power, "value": plain(v)}
                                     for side, power, v in self.residual_terms]
        if self.notes:
            out["note"] = "; ".join(self.notes)
        out["residual_lag1"] = self.residual_lag1
        if self.misfit:
            out["misfit"] = self.misfit
        if self.flags:
            out["flags"] = list(self.flags)
        return out


def _check_inside(sol, nm: int, w: np.ndarray, n_modes: int, band_hz, src) -> None:
    fn = sol.x[:nm]
    if not sol.success or np.any(fn < w[0] / (2 * np.pi)) or np.any(fn > w[-1] / (2 * np.pi)):
        raise InputError(f"the fit of {n_modes} mode(s) in band {band_hz[0]:g}..{band_hz[1]:g} Hz "
                         "did not converge to modes inside the band", src)


def _leak_terms(w, g, weight, sol, terms, band_hz, src, nfev: int):
    """The other modes' share: where an F-test on the lines wants a fourth-order residual term
    (a mode just outside the band curves it beyond R0, U2 and R2), the fit repeated with the
    terms of LEAK_POWERS on that side (a term the test cannot see yet still biases the modes by
    about its threshold, and choosing terms one test at a time biases them more): (solution,
    terms, notes)."""
    nm = (sol.x.size - 6 - 2 * len(terms)) // 4
    cands = [(("upper", 4),), (("lower", 4),)]
    scores = score_test(w, weight, sol, [t[0] for t in cands])
    k = int(np.argmax(scores))
    if scores[k] <= fdtri(2, 2 * w.size - sol.x.size - 2, 1 - LEAK_P):
        return sol, terms, ()
    side = cands[k][0][0]
    try:
        more = tuple((side, p) for p in LEAK_POWERS)
        trial = solve(w, g, weight, np.concatenate([sol.x, np.zeros(2 * len(more))]), nm, more,
                      nfev)
        _check_inside(trial, nm, w, nm, band_hz, src)
    except InputError as err:
        return sol, terms, (f"LEAK: the lines want a residual term {term_names(cands[k])} "
                         f"(F = {scores[k]:.3g}, p < {LEAK_P:g}: the other modes' share curves "
                         "across the band more than R0, U2 and R2 follow), but the fit with it "
                         f"fails ({err.message}); the intervals hold the noise only",)
    return trial, more, (
        "LEAK: the other modes' share curves across the band more than R0, U2 and R2 follow (a "
        f"mode just {'above' if side == 'upper' else 'below'} it leaks in; F = {scores[k]:.3g} "
        f"for {term_names(cands[k])}, p < {LEAK_P:g}): residual terms {term_names(more)} added; "
        "the intervals are those of the model with them",)


def _whiteness(frf: FRFRecord, r: np.ndarray) -> tuple[int, float, str, float]:
    """The lack-of-fit test of the weighted residuals `r` (complex, one per line): (lag, the
    residuals' correlation at it, the misfit text or "", the intervals' widening). A windowed
    estimate's errors are correlated over `lag` - 1 neighbouring lines: the test looks `lag`
    lines apart, where noise is white (and the covariance is a sandwich over them)."""
    lag = correlated_lines(frf)
    rho = lag_one(r) if lag == 1 else lag_k(r, lag)
    rho_max = white_limit(r.size)
    if rho <= rho_max:
        return lag, rho, "", 1.0
    inflate = ar1_inflation(rho, cap=0.95)
    return lag, rho, (f"lack of fit: the weighted residuals are correlated from line to line "
                      f"(lag-{lag} {rho:.2f}; white noise stays below {rho_max:.2f}), so the "
                      f"model misses structure, a mode in or near the band; intervals widened "
                      f"x{inflate:.2f} for the correlation"), inflate


def _band_shift(frf, band_hz, n_modes: int, terms, modes: list, misfit: str, rho: float,
                lag: int = 1):
    """Model error: the same fit over the band's central 60 %, where leaking modes and the
    residuals' series matter less; where it moves a mode beyond noise, its shift is added to
    the intervals: (modes, misfit)."""
    lo_b, hi_b = band_hz
    inner = (lo_b + 0.2 * (hi_b - lo_b), hi_b - 0.2 * (hi_b - lo_b))
    try:
        probe = _fit(frf, inner, n_modes, None, probe=True, terms=terms)
    except InputError as err:
        return modes, misfit + (f"; the model error is not bounded (a fit over the band's "
                                f"central 60 %, {inner[0]:.4g}..{inner[1]:.4g} Hz, fails: "
                                f"{err.message})")
    pairs = list(zip(sorted(modes, key=lambda m: m.fn_hz), probe.modes))

    def significant(a, a_ci, b, b_ci):
        # nested estimates: their difference's variance is about the difference of their
        # variances (floored at a tenth of the full band's)
        va, vb = (((x[1] - x[0]) / 3.92) ** 2 for x in (a_ci, b_ci))
        return abs(a - b) > SHIFT_Z * np.sqrt(max(vb - va, 0.1 * va))

    moved = misfit != "" or any(
        significant(m.zeta, m.zeta_ci95, p.zeta, p.zeta_ci95) or
        significant(m.fn_hz, m.fn_ci95_hz, p.fn_hz, p.fn_ci95_hz) for m, p in pairs)
    if not moved:
        return modes, misfit
    shifted = []
    for m, p in pairs:
        dz, df_ = abs(p.zeta - m.zeta), abs(p.fn_hz - m.fn_hz)
        shifted.append(FittedMode(
            fn_hz=m.fn_hz, fn_ci95_hz=(m.fn_ci95_hz[0] - df_, m.fn_ci95_hz[1] + df_),
            zeta=m.zeta, zeta_ci95=(m.zeta_ci95[0] - dz, m.zeta_ci95[1] + dz),
            modal_constant=m.modal_constant))
    worst = max(abs(p.zeta / m.zeta - 1) for m, p in pairs)
    misfit = (misfit or "lack of fit: the estimate depends on the band beyond its noise "
              f"(weighted residuals' lag-{lag} correlation {rho:.2f})")
    misfit += (f"; a fit over the band's central 60 % ({inner[0]:.4g}..{inner[1]:.4g} Hz) moves "
               f"zeta by up to {100 * worst:.2g} %: the intervals are widened by that shift "
               "(model error)")
    return shifted, misfit


def _one_more_mode(frf, band_hz, n_modes: int, terms) -> str:
    """What one more mode in the band does to a lack of fit (appended to the misfit)."""
    try:
        more = _fit(frf, band_hz, n_modes + 1, None, probe=True, terms=terms)
    except InputError as err:
        return f"; {n_modes + 1} modes in the band do not fit either ({err.message})"
    if more.misfit:
        return f"; {n_modes + 1} modes leave it too: the structure lies outside the band"
    found = ", ".join(f"{m.fn_hz:.4g}" for m in more.modes)
    return f"; --modes {n_modes + 1} fits white residuals (modes at {found} Hz)"


#: A line is an outlier where its squared standardised residual (chi-squared, 2 degrees of
#: freedom, on a correct model) exceeds the level that n lines reach in 1 of 1,000 fits.
OUTLIER_P = 1e-3


def _grown(g: np.ndarray, sol, weight: np.ndarray):
    """The line noise the fit's residuals show where it grows with |H|
    (:func:`~pipeline.damping.lines.growing_noise`), or None."""
    n = g.size
    return growing_noise(np.abs(g), (sol.fun[:n] + 1j * sol.fun[n:]) / weight)


def _outliers(frf: FRFRecord, sub: FRFRecord, fun: np.ndarray,
              chi2: float) -> tuple[str, ...]:
    """An OUTLIER flag naming the lines of `sub` (the band of `frf`) whose weighted residuals
    `fun` stand beyond what their noise allows (Bonferroni over the lines at
    :data:`OUTLIER_P`): a dropped sample, a mains line, a transient in one average. Where the
    noise is stated (coherence and averages; the local polynomial method's few degrees of
    freedom), each line's variance is itself estimated with 2 (averages - 1) degrees of
    freedom, and half the squared standardised residual follows F(2, that), not chi-squared
    (the LPM's lines raised 7.5 % false flags with the chi-squared level); where it comes from
    the scatter, the residuals are scaled by the reduced `chi2`. Not tested on FRFs whose
    settings state a window: their resonance lines carry the resolution bias until the
    chain's correction (a 4.6-sigma line at 2 lines per half-power band)."""
    from scipy.stats import f as f_dist

    if chain_of(frf) is not None:
        return ()
    known = noise_known(sub)
    n = sub.freq_hz.size
    d = (fun[:n] ** 2 + fun[n:] ** 2) / (1.0 if known else max(chi2, 1e-300))
    limit = (2.0 * float(f_dist.isf(OUTLIER_P / n, 2, max(2 * (sub.n_averages - 1), 1)))
             if known else -2.0 * np.log(OUTLIER_P / n))  # else chi-squared(2)'s tail
    bad = np.flatnonzero(d > limit)
    if bad.size == 0:
        return ()
    where = ", ".join(f"{sub.freq_hz[k]:.6g} Hz ({np.sqrt(d[k]):.1f} sigma)" for k in bad[:5])
    more = f" and {bad.size - 5} more" if bad.size > 5 else ""
    return (f"OUTLIER: {bad.size} line(s) stand off the model beyond their noise: {where}{more} "
            f"(expected beyond {np.sqrt(limit):.1f} sigma in 1 of {1 / OUTLIER_P:.0f} fits); "
            "check them, or leave them out of the band",)


def fit_modes(frf: FRFRecord, band_hz: tuple[float, float], n_modes: int = 1, *,
              start_from: FitResult | None = None,
              residual_terms: tuple[tuple[str, int], ...] | None = None) -> FitResult:
    """Fit `n_modes` modes plus residuals to the FRF lines in `band_hz`.

    Parameters
    ----------
    frf : FRFRecord
        Any form; accelerance and mobility are made receptance-like first.
    band_hz : (float, float)
        Fit band, Hz.
    n_modes : int
        Modes inside the band.
    start_from : FitResult, optional
        Start the nonlinear refinement from these modes instead of the rational-fraction
        polynomial (a batch of recordings of one structure: :func:`fit_batch`). The minimum
        reached is the same; only the way there is shorter.
    residual_terms : tuple of (side, power), optional
        The residual terms beyond R0, U2 and R2, as :attr:`FitResult.residual_terms` names
        them (``("upper", 4)``, ...): the same model refitted to other lines, without the
        leak test. By default the leak test adds them where the lines ask.

    Returns
    -------
    FitResult
        Modes sorted by frequency, with 95 % intervals.

    Raises
    ------
    InputError
        If the band holds too few lines or no resonance to fit, or the fit does not converge to
        modes inside the band.

    Examples
    --------
    >>> from pipeline import read_frf, fit_modes
    >>> res = fit_modes(read_frf("raw/5.2/mode2-3_uncontrolled.uff"), (7.0, 10.0), 2)
    >>> [round(m.fn_hz, 2) for m in res.modes]
    [7.6, 9.09]
    """
    if residual_terms is None:
        return _fit(frf, band_hz, n_modes, start_from, probe=False, terms=())
    return _fit(frf, band_hz, n_modes, start_from, probe=False, terms=tuple(residual_terms),
                leak_test=False)


def probe_modes(frf: FRFRecord, band_hz: tuple[float, float], n_modes: int = 1) -> FitResult:
    """A short fit of `n_modes` modes in `band_hz` that fails fast: at most PROBE_NFEV
    evaluations, no leak terms, no test of the model's error (a noise peak's fit fails in a few
    hundred evaluations, not after the full fit's bounded search).

    Parameters
    ----------
    frf : FRFRecord
        Any form, as for :func:`fit_modes`.
    band_hz : (float, float)
        Fit band, Hz.
    n_modes : int
        Modes inside the band.

    Returns
    -------
    FitResult
        The probe's modes (its intervals hold the noise only).

    Raises
    ------
    InputError
        As :func:`fit_modes`.
    """
    return _fit(frf, band_hz, n_modes, None, probe=True, terms=())


def _start(w, g, weight, n_modes: int, start_from: FitResult | None, band_hz, src):
    """The starting poles (rad/s) and how they were found: `start_from`'s modes, the rational
    fraction polynomial's, or the peaks'."""
    if start_from is not None:
        if len(start_from.modes) != n_modes:
            raise InputError(f"start_from holds {len(start_from.modes)} mode(s), not {n_modes}",
                             src)
        poles = [-m.zeta * 2 * np.pi * m.fn_hz + 1j * 2 * np.pi * m.fn_hz *
                 np.sqrt(1 - m.zeta ** 2) for m in start_from.modes]
        return np.asarray(poles), "the first fit of the batch"
    start = "rational fraction polynomial"
    poles = rfp_poles(w, g, weight, n_modes) if n_modes <= RFP_MAX_MODES else None
    if poles is None:
        start = ("peak picking (the rational fraction polynomial found no poles in the band)"
                 if n_modes <= RFP_MAX_MODES else
                 f"peak picking (the rational fraction polynomial's starting poles are lost "
                 f"above {RFP_MAX_MODES} modes)")
        poles = peak_poles(w, g, n_modes)
    if poles is None:
        raise InputError(f"band {band_hz[0]:g}..{band_hz[1]:g} Hz holds fewer than {n_modes} "
                         "resonance(s) to fit", src)
    return np.asarray(poles[:n_modes]), start


def _modes(sol, nm: int, chi2: float, dof: int, lag: int, grown: bool, inflate: float,
           src) -> list[FittedMode]:
    """The fitted modes with their 95 % intervals: the Gauss-Newton covariance scaled by the
    reduced `chi2`, or a sandwich over `lag` correlated lines (and with the leverage removed
    where the noise grows with |H|), widened by `inflate` for a lack of fit."""
    try:
        cov = (gauss_newton_covariance(sol.jac, chi2) if lag == 1 and not grown else
               hac_covariance(sol.jac, sol.fun, lag, leverage=grown))
    except np.linalg.LinAlgError:
        raise InputError("the fit's Jacobian is singular; the parameters are not identifiable",
                         src) from None
    q = t95(dof)
    se = np.sqrt(np.clip(np.diag(cov), 0, None)) * inflate
    fn, zeta, c = sol.x[:nm], sol.x[nm:2 * nm], sol.x[2 * nm:]
    return [FittedMode(fn_hz=float(fn[r]),
                       fn_ci95_hz=(float(fn[r] - q * se[r]), float(fn[r] + q * se[r])),
                       zeta=float(zeta[r]),
                       zeta_ci95=(float(zeta[r] - q * se[nm + r]), float(zeta[r] + q * se[nm + r])),
                       modal_constant=complex(c[2 * r] + 1j * c[2 * r + 1])) for r in range(nm)]


def _above_noise(modes: list[FittedMode], sig: float, band_hz, src) -> None:
    """Refuse a mode that does not stand above the noise `sig`: its peak |A| / (zeta omega)
    against the line noise, and its damping resolved (the interval excludes zero)."""
    for m in modes:
        peak = abs(m.modal_constant) / (m.zeta * 2 * np.pi * m.fn_hz)
        if peak < SNR_MIN * sig or m.zeta_ci95[0] <= 0:
            half = (m.zeta_ci95[1] - m.zeta_ci95[0]) / 2
            raise InputError(f"no resonance above the noise near {m.fn_hz:.4g} Hz in band "
                             f"{band_hz[0]:g}..{band_hz[1]:g} Hz (peak {peak:.3g} against noise "
                             f"{sig:.3g}, zeta {m.zeta:.3g} +- {half:.3g})", src)


def _unresolved(modes: list[FittedMode], df: float) -> tuple[str, ...]:
    """A RESOLUTION note for each mode narrower than the line spacing `df`."""
    return tuple(f"RESOLUTION: the mode near {m.fn_hz:.5g} Hz has a half-power bandwidth of "
                 f"{2 * m.zeta * m.fn_hz:.3g} Hz, narrower than the line spacing {df:.3g} Hz: "
                 "its damping is not resolved by these lines (leakage and the window bias it)"
                 for m in modes if 2 * m.zeta * m.fn_hz < df)


def _fit(frf: FRFRecord, band_hz: tuple[float, float], n_modes: int,
         start_from: FitResult | None, probe: bool, terms: tuple,
         leak_test: bool = True) -> FitResult:
    """:func:`fit_modes` (with `probe`, :func:`probe_modes`), with the residual `terms` of a
    leak found before (and, with `leak_test`, more where the lines ask)."""
    src = frf.source or None
    if n_modes < 1:
        raise InputError(f"{n_modes=} must be at least 1")
    frf.require_form("the modal fit")
    sub, dc_note = frf.band(*band_hz).without_dc()
    notes = (dc_note,) if dc_note else ()
    n_par = 4 * n_modes + 6 + 2 * len(terms)
    if 2 * sub.freq_hz.size < 2 * n_par:
        raise InputError(f"band {band_hz[0]:g}..{band_hz[1]:g} Hz holds {sub.freq_hz.size} lines, too "
                         f"few for {n_modes} mode(s) and residuals", src)
    w, g, order = receptance_like(sub)
    sigma, noise = line_noise(sub, follow_leakage=simulated(sub))
    sigma = sigma / w ** order
    floor = 1e-9 * float(np.max(np.abs(g)))
    weight = 1.0 / np.maximum(sigma, floor)

    poles, start = _start(w, g, weight, n_modes, start_from, band_hz, src)
    fn0 = np.abs(poles) / (2 * np.pi)
    z0 = np.clip(-poles.real / np.abs(poles), 1e-5, 0.5)
    coef0, _ = linear_coefficients(w, g, weight, fn0, z0)
    x0 = np.concatenate([fn0, z0, coef0, np.zeros(2 * len(terms))])
    nm = n_modes
    terms = tuple(terms)
    nfev = PROBE_NFEV if probe else MAX_NFEV
    sol = solve(w, g, weight, x0, nm, terms, nfev)
    _check_inside(sol, nm, w, n_modes, band_hz, src)
    grown = None if sub.coherence is not None or probe else _grown(g, sol, weight)
    if grown is not None:  # the scatter's one variance for every line does not hold
        (sigma, noise), weight = grown, 1.0 / np.maximum(grown[0], floor)
        sol = solve(w, g, weight, sol.x, nm, terms, nfev)
        _check_inside(sol, nm, w, n_modes, band_hz, src)
    if not probe and leak_test:
        sol, terms, leak_note = _leak_terms(w, g, weight, sol, terms, band_hz, src, nfev)
        notes = notes + leak_note
    dof = 2 * w.size - sol.x.size
    chi2 = float(np.sum(sol.fun ** 2) / dof)
    # lack of fit: residuals that the noise model leaves white are uncorrelated from line to line;
    # a missing mode (in the band, or leaking in from outside) leaves them correlated
    r = sol.fun[:w.size] + 1j * sol.fun[w.size:]
    rho = lag_one(r)
    lag, rho_test, misfit, inflate = _whiteness(frf, r)
    modes = _modes(sol, nm, chi2, dof, lag, grown is not None, inflate, src)
    _above_noise(modes, float(np.median(np.maximum(sigma, floor))), band_hz, src)
    notes = notes + _unresolved(modes, float(np.median(np.diff(sub.freq_hz))))
    c = sol.x[2 * nm:]
    if rho_test > PROBE_Z / np.sqrt(w.size) and not probe:
        modes, misfit = _band_shift(frf, band_hz, n_modes, terms, modes, misfit, rho_test, lag)
    if misfit and not probe:
        misfit += _one_more_mode(frf, band_hz, n_modes, terms)
    order_idx = np.argsort([m.fn_hz for m in modes])
    e = (sol.fun[:w.size] + 1j * sol.fun[w.size:]) / weight   # model - lines
    flags = _outliers(frf, sub, sol.fun, chi2)
    return FitResult(
        modes=tuple(modes[i] for i in order_idx), residual_upper=complex(c[2 * nm], c[2 * nm + 1]),
        residual_upper_2=complex(c[2 * nm + 4], c[2 * nm + 5]),
        residual_lower=complex(c[2 * nm + 2], c[2 * nm + 3]), omega_scale_rad_s=float(np.max(w)),
        band_hz=(float(band_hz[0]), float(band_hz[1])), n_lines=int(w.size), form=sub.form,
        chi2_reduced=chi2, rms_residual=float(np.sqrt(np.mean(np.abs(e) ** 2))), start=start,
        noise=noise, notes=notes, misfit=misfit, residual_lag1=rho,
        omega_min_rad_s=float(np.min(w)),
        residual_terms=tuple((side, power, complex(c[2 * nm + 6 + 2 * k], c[2 * nm + 7 + 2 * k]))
                             for k, (side, power) in enumerate(terms)), motion_order=order,
        flags=flags)


def fit_batch(frfs: list[FRFRecord], band_hz: tuple[float, float], n_modes: int = 1
              ) -> list[FitResult]:
    """:func:`fit_modes` over recordings of one structure: the first is fitted from the
    rational-fraction-polynomial start, the others refine from its modes (each fit stays its
    own: its lines, its noise, its intervals).

    Parameters
    ----------
    frfs : list of FRFRecord
        Recordings of one structure, on the same band.
    band_hz : (float, float)
        The fit band, Hz.
    n_modes : int
        Modes in it.

    Returns
    -------
    list of FitResult
        One fit per recording, in order.
    """
    if not frfs:
        return []
    first = fit_modes(frfs[0], band_hz, n_modes)
    return [first] + [fit_modes(f, band_hz, n_modes, start_from=first) for f in frfs[1:]]
