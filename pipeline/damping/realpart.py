"""Damping from the two extrema of the real part of an FRF, Eq. (5-1) of the thesis.

For a single mode,

.. math::  \\zeta = \\frac12\\,\\frac{(\\omega_b/\\omega_a)^2 - 1}{(\\omega_b/\\omega_a)^2 + 1},
           \\qquad \\omega_a < \\omega_b,                                         \\qquad (5\\text{-}1)

where :math:`\\omega_a, \\omega_b` are the frequencies of the extrema of Re H around the mode.

What it gives, by FRF form (SDOF, viscous damping):

* **receptance** (displacement/force): Re H peaks at :math:`\\omega_n\\sqrt{1\\mp2\\zeta}`, so
  (5-1) is exact, and :math:`\\omega_n^2 = (\\omega_a^2+\\omega_b^2)/2`.
* **accelerance** (acceleration/force): Re H peaks at :math:`\\omega_n/\\sqrt{1\\pm2\\zeta}`; the
  ratio :math:`(\\omega_b/\\omega_a)^2 = (1+2\\zeta)/(1-2\\zeta)` is the same, so (5-1) is exact
  here too, while :math:`\\omega_n^2 = 2\\omega_a^2\\omega_b^2/(\\omega_a^2+\\omega_b^2)`.
* **mobility** (velocity/force): Re H has a single maximum at :math:`\\omega_n` and no pair of
  extrema, so (5-1) cannot be applied as it stands. The method divides the mobility by
  :math:`j\\omega` (exactly a receptance) and proceeds; the result says so.
* **a ratio** such as V/V (film sensor over coil drive): (5-1) is exact only if the ratio is a
  real constant times a receptance or accelerance over the band. It is treated as
  receptance-like. A phase rotation (the film buffer's :math:`R_bC_f` high-pass, a charge
  amplifier) mixes Im H into Re H and biases :math:`\\zeta`; correct the phase first.

Other modes add a slowly varying residual to Re H, which moves the extrema; the error grows as
the modes crowd together. The thesis's values came from unrounded extrema (see the reference
README on Table 5-1).

Location of the extrema: a local model of the mode,
:math:`H(u) = g\\,u^p / ((u - z)(u + z^*)) + r_0 + r_1 (u - 1)` with
:math:`u = \\omega/\\omega_c` (p = 0 receptance-like, 2 accelerance; a pole z, a complex gain g
for a sensor's phase or sign, and a complex residual and slope for the other modes), is fitted
to every line of the band by weighted least squares, each line weighted by the inverse of its
noise. The extrema of its real part are the real roots of a polynomial (the numerator of its
derivative), not a grid search; the model is exact for a lone mode. A band whose lines the
model does not follow (residuals correlated from line to line beyond 4 standard errors of
white noise) is refitted with a curved residual :math:`r_2 (u - 1)^2`, and refused where that
does not follow them either (another mode in the band, a frequency-dependent phase), as is a
band holding two resonances of :math:`|H|`.

Confidence interval: the model's parameters are resampled from their Gaussian distribution
about the fit (covariance from the Jacobian, scaled by the reduced chi-square where the noise
level is estimated, and where it exceeds one), each replicate's extrema followed by Newton's
method from the fitted ones, and Eq. (5-1) applied to each; the interval is the 2.5-97.5
percentile range. Each line's noise is :math:`|H|\\,\\varepsilon` per component, with
:math:`\\varepsilon = \\sqrt{1-\\gamma^2}/(|\\gamma|\\sqrt{2 n_d})` the normalised random
error of an H1 estimate with coherence :math:`\\gamma^2` and :math:`n_d` averages (Bendat &
Piersol, *Random Data*, 4th ed., Eq. 9.90), with :math:`n_d - 1` in place of :math:`n_d`
because the coherence is itself estimated from those averages, pooled over 9 neighbouring
lines. With coherence but no stated number of averages, the coherence shapes the noise and the
lines' scatter scales it; without coherence the noise is taken from the scatter of the lines
(median absolute second difference). In ``make bench`` (200 seeded draws per case, lone modes,
a close pair and a low-SNR mode) it answers on every draw, with RMS 1.0-1.5 sqrt(CRLB) and
coverage 92-98 %.

A mode leaking in from outside the band tilts Re H and moves its extrema: Eq. (5-1) then reads
the damping of the whole Re H, not the mode's. The extrema of the mode's own term (the fitted
residual, slope and curvature removed) are found for the fit and every resampled model; where
the two readings differ beyond the noise (3 standard deviations of their difference, and half
the interval), the result is flagged (``LEAK`` in its note, with both readings) and its interval
spans both and the mode's own reading by the size of the correction either side, for the error
of the share's straight-line model. Where they lie more than ten half-intervals apart the
estimate is refused (9 % low in the benchmark's leak case, on every draw): the modal fit of the
band with its neighbour is then the remedy. A weaker tilt, below what the resampled models
resolve, can still bias the reading by about its interval's half-width.

References
----------
J. E. Bailey, *Distributed Parameter Active Vibration Control of Smart Structures*, S.M. thesis,
MIT, 1988, Section 5.1 and Eq. (5-1).
D. J. Ewins, *Modal Testing*, 2nd ed., Section 4.3 (real and imaginary parts of an SDOF FRF).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.errors import InputError
from pipeline.damping.chain import correlated_lines
from pipeline.damping.lines import growing_noise, half_power_bounds, line_noise, noise_known
from pipeline.damping.localmodel import (N_PARAMS, fit_local, resonances, stationary,
                                         stationary_near, whiteness)
from pipeline.inference import WHITENESS_Z, gauss_newton_covariance, hac_covariance
from pipeline.records import FRFRecord, plain

@dataclass(frozen=True)
class RealPartResult:
    """Outcome of :func:`real_part_damping` for one mode.

    All frequencies in Hz; intervals are 95 % (2.5-97.5 percentiles of the parametric Monte
    Carlo).
    """

    fn_hz: float
    zeta: float
    zeta_ci95: tuple[float, float]
    fn_ci95_hz: tuple[float, float]
    f_a_hz: float
    f_a_ci95_hz: tuple[float, float]
    f_b_hz: float
    f_b_ci95_hz: tuple[float, float]
    band_hz: tuple[float, float]
    n_lines: int
    form: str
    ci_method: str
    n_boot: int
    note: str = ""
    #: seed of the parametric Monte Carlo
    seed: int = 0

    def to_dict(self) -> dict:
        """The result as ``pipeline damping`` writes it: one mode, the band and the interval's
        method (JSON-ready; frequencies in Hz).

        Returns
        -------
        dict
            ``{"modes": [{"fn_hz", "zeta", ... intervals}], "band_hz", "form", "n_lines",
            "ci_method", "n_boot", "seed", "note"}``.
        """
        mode = {k: plain(getattr(self, k)) for k in (
            "fn_hz", "zeta", "zeta_ci95", "f_a_hz", "f_b_hz", "fn_ci95_hz", "f_a_ci95_hz",
            "f_b_ci95_hz")}
        return {"modes": [mode]} | {k: plain(getattr(self, k)) for k in (
            "band_hz", "form", "n_lines", "ci_method", "n_boot", "seed", "note")}


def zeta_from_extrema(f_a_hz, f_b_hz):
    """Eq. (5-1): damping ratio from the extrema frequencies of Re H (arrays broadcast).

    Parameters
    ----------
    f_a_hz, f_b_hz : float or ndarray
        Frequencies of the lower and upper extremum, Hz.

    Returns
    -------
    float or ndarray
        zeta.
    """
    r2 = (np.asarray(f_b_hz, dtype=float) / np.asarray(f_a_hz, dtype=float)) ** 2
    return 0.5 * (r2 - 1.0) / (r2 + 1.0)


def fn_from_extrema(f_a_hz, f_b_hz, order: int):
    """Natural frequency from the extrema: receptance-like (order 0) or accelerance (order 2).

    Parameters
    ----------
    f_a_hz, f_b_hz : float or ndarray
        Frequencies of the extrema, Hz.
    order : int
        0 receptance-like, 2 accelerance.

    Returns
    -------
    float or ndarray
        f_n, Hz.
    """
    a2 = np.asarray(f_a_hz, dtype=float) ** 2
    b2 = np.asarray(f_b_hz, dtype=float) ** 2
    if order == 2:
        return np.sqrt(2.0 * a2 * b2 / (a2 + b2))
    return np.sqrt(0.5 * (a2 + b2))


def _ci(x) -> tuple[float, float]:
    lo_, hi_ = np.percentile(x, [2.5, 97.5])
    return (float(lo_), float(hi_))


#: The mode's own extrema (the fitted residual, slope and curvature removed) differ from those of
#: the whole Re H by more than LEAK_Z standard deviations of the difference over the resampled
#: models and by more than LEAK_HALF of the interval's half-width: the other modes' share tilts
#: the reading (see :func:`real_part_damping`).
LEAK_Z = 3.0
LEAK_HALF = 0.5
#: ... and where they lie more than LEAK_REFUSE half-widths apart, the estimate is refused: the
#: mode's own extrema rest on the fitted share's straight-line model, whose error grows with the
#: share (in the benchmark's leak case it leaves them about 7 % of the shift off, beyond the noise
#: once the shift exceeds about ten half-widths).
LEAK_REFUSE = 10.0
#: Relative difference of two extrema readings below which they are the same (sqrt of the
#: float64 epsilon: the accuracy of a root search's stationary point).
ROUNDOFF = float(np.finfo(float).eps) ** 0.5


def _extrema_hz(thetas, order, start, u_lo, u_hi, wc):
    """The lower and upper extremum (Hz) of Re(model) for every row of `thetas`, followed from
    `start` (:func:`stationary_near`), and the mask of the rows where both were found in order."""
    u_mx, u_mn = stationary_near(thetas, order, start, u_lo, u_hi)
    fa_s = np.minimum(u_mx, u_mn) * wc / (2 * np.pi)
    fb_s = np.maximum(u_mx, u_mn) * wc / (2 * np.pi)
    return fa_s, fb_s, np.isfinite(fa_s) & np.isfinite(fb_s) & (fa_s < fb_s)


def _own_extrema(theta, draws, order, u_lo, u_hi, wc):
    """Eq. (5-1) on the extrema of the mode's own term ``g u^p / D`` (the residuals removed),
    for the fit and its resampled models: (zeta, zetas, fn, fns, mask of the draws kept), or
    None where that term has no pair of extrema in the band."""
    bare = theta.copy()
    bare[4:] = 0.0
    found = stationary(bare, order, u_lo, u_hi)
    if found is None:
        return None
    f_a, f_b = sorted(x * wc / (2 * np.pi) for x in found)
    bare_draws = draws.copy()
    bare_draws[:, 4:] = 0.0
    fa_s, fb_s, keep = _extrema_hz(bare_draws, order, found, u_lo, u_hi, wc)
    zs = np.full(draws.shape[0], np.nan)
    fns = np.full(draws.shape[0], np.nan)
    zs[keep] = zeta_from_extrema(fa_s[keep], fb_s[keep])
    fns[keep] = fn_from_extrema(fa_s[keep], fb_s[keep], order)
    return (float(zeta_from_extrema(f_a, f_b)), zs, float(fn_from_extrema(f_a, f_b, order)), fns,
            keep)


def _fitted(u, h, sigma, floor: float, order: int, zeta0: float, scatter: bool):
    """:func:`fit_local` with the line noise `sigma`; where it comes from the lines' scatter
    (`scatter`) and the residuals grow with |H| (:func:`growing_noise`), fitted again with the
    noise they show. Returns theta, jac, chi2, fun, the noise used and how it was found (None
    where it is `sigma`)."""
    theta, jac, chi2, fun = fit_local(u, h, 1.0 / sigma, order, zeta0)
    grown = (growing_noise(np.abs(h), (fun[:u.size] + 1j * fun[u.size:]) * sigma) if scatter
             else None)
    if grown is None:
        return theta, jac, chi2, fun, sigma, None
    sigma = np.maximum(grown[0], floor)
    return (*fit_local(u, h, 1.0 / sigma, order, zeta0), sigma, grown[1])


def _receptance_like(sub: FRFRecord, w: np.ndarray) -> tuple[np.ndarray, int, str]:
    """The band's H as the real part reads it (a mobility divided by j omega; a ratio taken as
    receptance-like), its motion order (0 or 2) and what was done."""
    h = np.asarray(sub.h)
    if sub.motion_order == 1:
        return h / (1j * w), 0, ("mobility divided by j*omega (a receptance) before locating "
                                 "the extrema")
    if sub.motion_order is None:
        return h, 0, f"ratio FRF ({sub.form}) treated as receptance-like"
    return h, sub.motion_order, ""


def _lone_peak(f, h, lo: float, hi: float, src) -> int:
    """The line of the band's one resonance of |H|, refused where it holds several or none
    inside it."""
    peaks = resonances(np.abs(h))
    if len(peaks) > 1:
        near = ", ".join(f"{f[k]:.5g}" for k in peaks)
        raise InputError(
            f"band {lo:g}..{hi:g} Hz holds {len(peaks)} resonances of |H| (near {near} Hz); Eq. (5-1) "
            "needs the extrema of Re H around one mode: narrow the band to one of them", src)
    # a broad mode in a band cut close to its extrema stands less than 6 dB above the edges:
    # then the largest |H| is the resonance, provided it is not at an edge
    k_pk = peaks[0] if peaks else int(np.argmax(np.abs(h)))
    if not 2 <= k_pk <= f.size - 3:
        raise InputError(f"band {lo:g}..{hi:g} Hz holds no resonance of |H| inside it (|H| is largest "
                         f"at {f[k_pk]:.6g} Hz, its edge): it holds no clean mode, or cuts one off; "
                         "widen or re-centre it on the mode", src)
    return k_pk


def _local_model(frf, u, h, sigma, floor, order, zeta0, scatter, band, src):
    """The lone mode on a straight residual fitted to the lines, or on a curved one where the
    straight one leaves them correlated: (theta, jac, chi2, fun, how the noise grew or None,
    the straight model's extrema where the curved one was taken or None, the note that a curved
    residual was needed or "")."""
    lo, hi = band
    theta, jac, chi2, fun, sigma, grown = _fitted(u, h, sigma, floor, order, zeta0, scatter)
    # Eq. (5-1) assumes one mode: lines that the lone mode on a smooth residual does not follow
    # leave residuals correlated from line to line beyond what their noise allows
    lag = correlated_lines(frf)
    z_white = whiteness(fun, lag)
    if z_white <= WHITENESS_Z:
        return theta, jac, chi2, fun, grown, None, ""
    # the structure may be the other modes' curvature across the band: a curved residual
    theta2, jac2, chi22, fun2 = fit_local(u, h, 1.0 / sigma, order, zeta0, curvature=True)
    if whiteness(fun2, lag) > WHITENESS_Z:
        raise InputError(
            f"the lines of band {lo:.6g}..{hi:.6g} Hz do not follow one mode on a smooth "
            f"residual (their residuals are correlated from line to line, {z_white:.0f} "
            f"standard errors beyond white noise, {whiteness(fun2, lag):.0f} with a curved "
            "residual): Eq. (5-1)'s lone-mode assumption fails here (another mode, a "
            "frequency-dependent phase); narrow the band, or use the modal fit", src)
    straight = stationary(theta, order, float(u[0]), float(u[-1]))
    return theta2, jac2, chi22, fun2, grown, straight, ("the other modes' share needed a "
                                                         "curved residual")


def _extrema_around(theta, order, u, wc, f, k_pk, min_lines_between, band, src):
    """The local model's extrema of Re H (as u and in Hz, sorted), refused where there is no
    pair inside the band, the resonance is not between them or too few lines are."""
    lo, hi = band
    found = stationary(theta, order, float(u[0]), float(u[-1]))
    if found is None:
        raise InputError(f"the local model of the mode in band {lo:.6g}..{hi:.6g} Hz has no pair of "
                         "extrema of Re H inside the band; widen or re-centre it on the mode", src)
    u_max, u_min = found
    f_a, f_b = sorted((u_max * wc / (2 * np.pi), u_min * wc / (2 * np.pi)))
    f_pk = float(f[k_pk])
    if not (f_a <= f_pk * (1 + 1e-9) and f_pk <= f_b * (1 + 1e-9)):
        raise InputError(f"no resonance between the extrema of Re H ({f_a:.6g}..{f_b:.6g} Hz): "
                         f"|H| peaks at {f_pk:.6g} Hz; the band holds no clean mode", src)
    between = int(np.count_nonzero((f > f_a) & (f < f_b)))
    if between < min_lines_between:
        raise InputError(
            f"only {between} line(s) between the extrema of Re H at {f_a:.6g} and {f_b:.6g} Hz "
            f"(at least {min_lines_between}): the frequency resolution does not resolve the mode",
            src)
    return u_max, u_min, f_a, f_b


def _covariance(frf, jac, fun, chi2: float, grown, band, src) -> np.ndarray:
    """The local model's covariance: Gauss-Newton, scaled by the reduced chi-square (where the
    noise is stated, only where it exceeds one); where the noise grows with |H| its level comes
    from the residuals, which the resonance's lines (high leverage) draw in: the sandwich with
    their leverage removed."""
    scale = max(chi2, 1.0) if noise_known(frf) else chi2
    try:
        return (gauss_newton_covariance(jac, scale) if grown is None else
                hac_covariance(jac, fun, 1, leverage=True))
    except np.linalg.LinAlgError:
        raise InputError(f"the local model of the mode in band {band[0]:.6g}..{band[1]:.6g} Hz is "
                         "not identifiable from these lines", src) from None


def _resampled(theta, cov, n_boot: int, seed: int) -> np.ndarray:
    """`n_boot` parameter vectors drawn about `theta` from the normal of covariance `cov` (a
    parametric Monte Carlo), factored on the correlations (well scaled)."""
    rng = np.random.default_rng(seed)
    sd = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    corr = cov / np.outer(sd, sd)
    vals, vecs = np.linalg.eigh(0.5 * (corr + corr.T))
    root = (vecs * np.sqrt(np.clip(vals, 0, None))) * sd[:, None]
    return theta[None, :] + rng.standard_normal((n_boot, theta.size)) @ root.T


def _same_with_a_straight_residual(straight, zs, zeta: float, wc: float, band, src) -> None:
    """With a curved residual the mode's own curvature and the other modes' trade against each
    other: the straight residual's estimate must lie inside the curved one's interval."""
    if straight is None:
        return
    z_straight = float(zeta_from_extrema(*sorted(x * wc / (2 * np.pi) for x in straight)))
    z_lo, z_hi = np.percentile(zs, [2.5, 97.5])
    if not z_lo <= z_straight <= z_hi:
        raise InputError(
            f"the extrema of Re H in band {band[0]:.6g}..{band[1]:.6g} Hz depend on how the other "
            f"modes' share is modelled (zeta {z_straight:.4g} with a straight residual, "
            f"{zeta:.4g} [{z_lo:.4g}, {z_hi:.4g}] with a curved one): Eq. (5-1)'s lone-mode "
            "assumption fails here; widen the band, or use the modal fit", src)


def _leak_widened(theta, draws, order, u, wc, zs, ok, values, cis, n_boot: int, band, src):
    """The other modes' share: Eq. (5-1) reads the extrema of the whole Re H; where the fitted
    residual and slope move them beyond the noise (a mode leaking in from outside the band),
    the reading is not the mode's damping: the intervals widened to the mode's own extrema (the
    fitted share removed, a model error the noise interval does not hold) and a LEAK note, or a
    refusal where they lie more than LEAK_REFUSE half-intervals apart. Returns (zeta_ci, fn_ci,
    note)."""
    (zeta, fn), (zeta_ci, fn_ci) = values, cis
    lo, hi = band
    own = _own_extrema(theta, draws, order, float(u[0]), float(u[-1]), wc)
    if own is None:
        return zeta_ci, fn_ci, ""
    zeta_own, zs_own, fn_own, fns_own, keep = own
    diff = zs[keep[ok]] - zs_own[ok & keep]
    half = 0.5 * (zeta_ci[1] - zeta_ci[0])
    shift = abs(zeta - zeta_own)
    # extrema found by a root search agree to about sqrt(eps): a smaller shift is no evidence
    # (noise-free lines give a zero interval, and every shift would count)
    if not (diff.size >= 0.9 * n_boot and shift > LEAK_Z * float(np.std(diff))
            and shift > LEAK_HALF * half and shift > ROUNDOFF * zeta):
        return zeta_ci, fn_ci, ""
    if shift > LEAK_REFUSE * half:
        raise InputError(
            f"the other modes' share tilts Re H across band {lo:.6g}..{hi:.6g} Hz (a mode "
            f"leaking in from outside it): Eq. (5-1) on the extrema of Re H reads zeta "
            f"{zeta:.4g}, on the mode's own extrema (the fitted residual and slope "
            f"removed) {zeta_own:.4g}, {shift / half:.0f} times the noise's half-interval "
            "apart: the lone-mode assumption fails; fit the band with its neighbour (the "
            "modal fit)", src)
    own_ci, own_fn_ci = _ci(zs_own[keep]), _ci(fns_own[keep])
    # the mode's own reading rests on the fitted share's model: its error is taken as up to the
    # correction itself
    f_shift = abs(fn - fn_own)
    zeta_ci = (min(zeta_ci[0], own_ci[0], zeta_own - shift),
               max(zeta_ci[1], own_ci[1], zeta_own + shift))
    fn_ci = (min(fn_ci[0], own_fn_ci[0], fn_own - f_shift),
             max(fn_ci[1], own_fn_ci[1], fn_own + f_shift))
    return zeta_ci, fn_ci, (
        f"LEAK: the other modes' share tilts Re H across the band (a mode leaking in "
        f"from outside it): Eq. (5-1) on the extrema of Re H reads zeta {zeta:.4g}, on "
        f"the mode's own extrema (the fitted residual and slope removed) {zeta_own:.4g} "
        f"(fn {fn:.5g} and {fn_own:.5g} Hz); the interval spans both and the mode's own "
        f"reading by the correction either side (model error). Fit "
        "the band with its neighbour (the modal fit) for the mode's damping")


def _line_sigma(sub: FRFRecord, w, h):
    """Each line's noise in the unit the real part reads (a mobility's divided by omega), with
    its floor of 1e-9 of the largest |H|, how it was found and that floor."""
    sigma, how = line_noise(sub)
    if sub.motion_order == 1:
        sigma = sigma / w  # noise of H / (j omega)
    floor = 1e-9 * float(np.max(np.abs(h)))
    return np.maximum(sigma, floor), how, floor


def _replicated_extrema(draws, order, start, u, wc, n_boot: int, band, src):
    """The extrema (Hz) of each resampled model and which replicates kept both; refused where
    more than 5 % lose them (the noise hides the extrema)."""
    fa, fb, ok = _extrema_hz(draws, order, start, float(u[0]), float(u[-1]), wc)
    failed = int((~ok).sum())
    if failed > 0.05 * n_boot:
        raise InputError(
            f"the extrema of Re H in band {band[0]:g}..{band[1]:g} Hz are not resolved above the "
            f"noise: {failed} of {n_boot} resampled models lose them", src)
    return fa, fb, ok


def _held(values, estimate: float) -> tuple[float, float]:
    """The 95 % interval of the replicates `values`, holding `estimate` at least to the accuracy
    of the root search (noise-free lines give the resampled models all alike)."""
    lo, hi = _ci(values)
    return (min(lo, estimate * (1 - ROUNDOFF)), max(hi, estimate * (1 + ROUNDOFF)))


def real_part_damping(frf: FRFRecord, band_hz: tuple[float, float], *, n_boot: int = 2000,
                      seed: int = 0, min_lines_between: int = 2) -> RealPartResult:
    """Damping ratio of the mode in `band_hz` from the extrema of Re H, Eq. (5-1).

    Parameters
    ----------
    frf : FRFRecord
        Receptance, accelerance, mobility (divided by j omega first) or a ratio FRF.
    band_hz : (float, float)
        Analysis band, Hz; must hold the mode and both extrema of Re H with lines to spare.
    n_boot : int
        Replicates of the interval's parametric Monte Carlo (the local model's parameters drawn
        from their fitted normal distribution, each replicate's extrema found again).
    seed : int
        Its seed (``numpy.random.default_rng``).
    min_lines_between : int
        Fewest lines strictly between the two extrema.

    Returns
    -------
    RealPartResult

    Raises
    ------
    InputError
        If the band lies outside the data, holds no clean pair of extrema around a resonance,
        has too few lines between them, or the noise hides them.

    Examples
    --------
    >>> from pipeline import read_frf, real_part_damping
    >>> res = real_part_damping(read_frf("raw/5.1/mode1_uncontrolled.uff"), (4.85, 5.12))
    >>> print(f"{res.zeta:.4f}")
    0.0070
    """
    src = frf.source or None
    lo, hi = (float(band_hz[0]), float(band_hz[1]))
    if n_boot < 100:
        raise InputError(f"{n_boot=} is too few bootstrap replicates for a 95 % interval (>= 100)")
    frf.require_form("the real-part method")
    sub, dc_note = frf.band(lo, hi).without_dc()
    f, w = sub.freq_hz, 2 * np.pi * sub.freq_hz
    h, order, form_note = _receptance_like(sub, w)
    if f.size < N_PARAMS + 4:
        raise InputError(f"band {lo:g}..{hi:g} Hz holds {f.size} lines; the local model of the mode "
                         f"needs at least {N_PARAMS + 4}", src)
    k_pk = _lone_peak(f, h, lo, hi, src)
    sigma, how, floor = _line_sigma(sub, w, h)
    wc = float(w[k_pk])
    u = w / wc
    k_lo, k_hi = half_power_bounds(np.abs(h), k_pk)
    zeta0 = float(np.clip((f[k_hi] - f[k_lo]) / (2 * f[k_pk]), 1e-5, 0.3))
    theta, jac, chi2, fun, grown, straight, curved = _local_model(
        frf, u, h, sigma, floor, order, zeta0, sub.coherence is None, (lo, hi), src)
    u_max, u_min, f_a, f_b = _extrema_around(theta, order, u, wc, f, k_pk, min_lines_between,
                                             (lo, hi), src)
    zeta = float(zeta_from_extrema(f_a, f_b))
    fn = float(fn_from_extrema(f_a, f_b, order))
    # interval: parameters resampled about the fitted model (Gaussian, the fit's covariance;
    # scaled by the reduced chi-square where the noise level is estimated, and where a misfit
    # makes it exceed one), each replicate's extrema found as roots again
    draws = _resampled(theta, _covariance(frf, jac, fun, chi2, grown, (lo, hi), src), n_boot,
                       seed)
    fa_draws, fb_draws, ok = _replicated_extrema(draws, order, (u_max, u_min), u, wc, n_boot,
                                                 (lo, hi), src)
    zs = zeta_from_extrema(fa_draws[ok], fb_draws[ok])
    _same_with_a_straight_residual(straight, zs, zeta, wc, (lo, hi), src)
    zeta_ci, fn_ci = _held(zs, zeta), _held(fn_from_extrema(fa_draws[ok], fb_draws[ok], order), fn)
    zeta_ci, fn_ci, leak = _leak_widened(theta, draws, order, u, wc, zs, ok, (zeta, fn),
                                         (zeta_ci, fn_ci), n_boot, (lo, hi), src)
    note = "; ".join(filter(None, [dc_note, form_note, curved, leak]))
    how = (f"{grown or how}; local model (one viscous mode times a complex constant, plus a complex "
           f"residual and slope) fitted to the band's {f.size} lines, reduced chi2 "
           f"{chi2:.3g}; its parameters resampled {n_boot} times")
    return RealPartResult(
        fn_hz=fn, zeta=zeta, zeta_ci95=zeta_ci, fn_ci95_hz=fn_ci, f_a_hz=f_a,
        f_a_ci95_hz=_ci(fa_draws[ok]), f_b_hz=f_b, f_b_ci95_hz=_ci(fb_draws[ok]), band_hz=(lo, hi),
        n_lines=int(f.size), form=sub.form, ci_method=how, n_boot=n_boot, note=note, seed=seed)
