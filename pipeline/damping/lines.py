"""Helpers on an FRF's lines (and a record's samples) that every estimator shares: each line's
noise, the half-power bounds of a peak, and a peak's vertex between lines or samples.

References
----------
J. S. Bendat and A. G. Piersol, *Random Data*, 4th ed., Eq. 9.90 (random error of an H1
estimate).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.special import digamma

from pipeline.errors import InputError
from pipeline.records import FRFRecord

#: Neighbouring lines over which the coherence-based noise variance is pooled.
POOL_LINES = 9


def noise_known(frf: FRFRecord) -> bool:
    """Whether the FRF states its line noise: a coherence and at least two averages
    (Bendat and Piersol 9.90), so that no level is estimated from the lines' scatter.

    Parameters
    ----------
    frf : FRFRecord
        The lines.

    Returns
    -------
    bool
        True where :func:`line_noise` takes the noise from the coherence and the averages.
    """
    return frf.coherence is not None and frf.n_averages is not None and frf.n_averages >= 2


def line_noise(frf: FRFRecord, follow_leakage: bool = False) -> tuple[np.ndarray, str]:
    """Standard deviation per real component of each line's noise, and how it was obtained.

    Parameters
    ----------
    frf : FRFRecord
        The lines (their coherence and number of averages decide the model).
    follow_leakage : bool
        Pool the coherence's variance as a local quadratic in the logarithm of
        (1 - g2) / g2 (:data:`POOL_LINES` lines) instead of a moving mean. A windowed
        estimate's variance peaks at its resonance, where the window's leakage makes most of
        it: at 2 lines per half-power band the moving mean read the resonance line's 0.58 times
        and lines a few bandwidths off up to 5 times; the quadratic 0.98-1.15. Used by the fit
        where its interval comes from the chain's simulation
        (:func:`pipeline.damping.chain.simulated`), and by the modal fit of a windowed set,
        whose covariance carries the lines' correlation
        (:func:`pipeline.damping.chain.variance_factor`).

    Returns
    -------
    sigma : ndarray, shape (n,)
        In the unit of ``frf.h``.
    how : str
        A sentence for the result's provenance.
    """
    h = frf.h
    if noise_known(frf):
        g2 = np.clip(frf.coherence, 1e-12, 1.0)
        # n_d - 1: the coherence is estimated from the same averages; this makes the per-line
        # variance unbiased (with n_d it is low by (n_d - 1) / n_d, and more through Jensen).
        var = np.abs(h) ** 2 * (1.0 - g2) / (g2 * 2.0 * (frf.n_averages - 1))
        # Each line's variance has only 2 (n_d - 1) degrees of freedom; used as least-squares
        # weights, such noisy variances make the propagated interval optimistic. The noise floor
        # varies slowly across lines, so the variance is pooled over POOL_LINES neighbours.
        if follow_leakage and var.size >= POOL_LINES:
            from scipy.signal import savgol_filter  # SciPy's signal module: only where it runs

            k = frf.n_averages - 1
            log_ratio = savgol_filter(np.log(np.clip(1.0 - g2, 1e-15, None) / g2), POOL_LINES, 2,
                                      mode="interp")
            # exp of a mean of logs is a geometric mean: E log X = log E X + psi(k) - log k for
            # the chi-squared-like (1 - g2) of k degrees of freedom
            var = np.abs(h) ** 2 * np.exp(log_ratio - (digamma(k) - np.log(k))) / (2.0 * k)
            pooled = f"a local quadratic in log((1 - g2) / g2) over {POOL_LINES} lines"
        else:
            var = uniform_filter1d(var, size=min(POOL_LINES, var.size), mode="nearest")
            pooled = f"pooled over {POOL_LINES} lines"
        return np.sqrt(var), (f"parametric bootstrap; line noise from coherence and "
                              f"{frf.n_averages} averages (Bendat & Piersol 9.90, n_d - 1, "
                              f"{pooled})")
    if h.size < 5:
        raise InputError(f"{h.size} lines are too few to estimate the noise from their scatter",
                         frf.source or None)
    d2 = h[:-2] - 2.0 * h[1:-1] + h[2:]
    if frf.coherence is not None:
        # the coherence gives each line's relative noise, |H|^2 (1 - g2) / g2 up to the unstated
        # 1 / (2 n_d); that scale comes from the lines' second differences, robustly: each
        # component of d2_k has variance c (s_{k-1} + 4 s_k + s_{k+1}), and the median of a
        # chi-square with one degree of freedom is 0.4549
        g2 = np.clip(frf.coherence, 1e-12, 1.0)
        shape = np.abs(h) ** 2 * np.maximum(1.0 - g2, 1e-12) / g2
        shape = uniform_filter1d(shape, size=min(POOL_LINES, shape.size), mode="nearest")
        v = shape[:-2] + 4.0 * shape[1:-1] + shape[2:]
        ratios = np.concatenate([d2.real ** 2 / v, d2.imag ** 2 / v])
        c = float(np.median(ratios)) / 0.4549
        return np.sqrt(c * shape), ("parametric bootstrap; line noise shaped by the coherence, "
                                    "scaled by the lines' scatter (the file states no number of "
                                    "averages)")
    mad = np.median(np.abs(np.concatenate([d2.real, d2.imag])))
    sigma = 1.4826 * mad / np.sqrt(6.0)
    missing = ("coherence" if frf.coherence is None else
               "number of averages" if frf.n_averages is None else "more than one average")
    return np.full(h.shape, sigma), (f"parametric bootstrap; line noise from the scatter of the "
                                     f"lines (the file gives no {missing})")


#: Koenker's studentised Breusch-Pagan statistic n R^2 beyond which the residuals' variance
#: grows with |H| (chi-squared, one degree of freedom: 10.83 is its 99.9 % point, so clean
#: equal-variance lines are taken as such in all but one fit in a thousand).
GROWING_NOISE_CHI2 = 10.83


def growing_noise(mag: np.ndarray, resid: np.ndarray) -> tuple[np.ndarray, str] | None:
    """The line noise a fit's residuals show where it grows with |H| (a multiplicative error,
    as a stepped sine's gain error peaks at resonance), or None where they show one variance.

    Koenker's form of the Breusch-Pagan test regresses |r_k|^2 on |H_k|^2; where n R^2 exceeds
    :data:`GROWING_NOISE_CHI2`, the variance a + b |H_k|^2 (a, b >= 0, least squares on
    |r_k|^2) replaces the one variance of every line.

    Parameters
    ----------
    mag : ndarray, shape (n,)
        |H| on the lines.
    resid : ndarray, shape (n,), complex
        The fit's residuals, in the unit of H.

    Returns
    -------
    (sigma, how) or None
        Standard deviation per real component of each line's noise, and a sentence for the
        result's provenance.
    """
    from scipy.optimize import nnls

    u = np.abs(resid) ** 2
    z = mag ** 2
    if u.size < 8 or np.ptp(z) <= 0:
        return None
    design = np.column_stack([np.ones_like(z), z])
    coef, *_ = np.linalg.lstsq(design, u, rcond=None)
    r2 = 1.0 - float(np.sum((u - design @ coef) ** 2) / np.sum((u - u.mean()) ** 2))
    stat = u.size * r2
    if coef[1] <= 0 or stat <= GROWING_NOISE_CHI2:
        return None
    (a, b), _ = nnls(design, u)
    sigma = np.sqrt(np.maximum(a + b * z, 1e-300) / 2.0)
    rel = float(np.sqrt(b))
    return sigma, (f"line noise growing with |H| from the fit's residuals (Breusch-Pagan n R^2 "
                   f"= {stat:.0f} over {u.size} lines: a multiplicative error of "
                   f"{100 * rel:.2g} % beside an additive {np.sqrt(a / 2):.3g}); the file gives "
                   "no coherence")


def half_power_bounds(mag: np.ndarray, k: int) -> tuple[int, int]:
    """Indices of the first lines either side of peak `k` at or below |H_k| / sqrt(2).

    Parameters
    ----------
    mag : ndarray, shape (n,)
        |H| on the lines.
    k : int
        The peak's index.

    Returns
    -------
    lo, hi : int
        The indices (the ends of the lines where |H| stays above).
    """
    half = mag[k] / np.sqrt(2)
    lo = k
    while lo > 0 and mag[lo] > half:
        lo -= 1
    hi = k
    while hi < mag.size - 1 and mag[hi] > half:
        hi += 1
    return lo, hi


def parabolic_vertex(y0, y1, y2):
    """The vertex of the parabola through three equally spaced values around a peak.

    Parameters
    ----------
    y0, y1, y2 : float or ndarray
        The values before, at and after the peak (broadcast together).

    Returns
    -------
    shift : float or ndarray
        The vertex's offset from the middle point, in steps, in [-1, 1]; 0 where the three
        values do not curve down (no peak between them).
    height : float or ndarray
        The parabola's value there.
    """
    denom = y0 - 2 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = np.clip(np.where(denom < 0, 0.5 * (y0 - y2) / denom, 0.0), -1, 1)
    return shift, y1 - 0.25 * (y0 - y2) * shift
