"""Inference helpers: Student t quantiles without importing scipy.stats (whose import costs more
than most stages), and the Gauss-Newton covariance of a least-squares fit.

``scipy.special.stdtrit`` is the inverse of Student's t distribution function, the same function
``scipy.stats.t.ppf`` evaluates.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np


@lru_cache(maxsize=512)
def t_quantile(p: float, dof: int) -> float:
    """The `p` quantile of Student's t with `dof` degrees of freedom.

    Parameters
    ----------
    p : float
        Probability in (0, 1).
    dof : int
        Degrees of freedom.

    Returns
    -------
    float
        The quantile.
    """
    from scipy.special import stdtrit

    return float(stdtrit(dof, p))


def t95(dof: int) -> float:
    """The factor of a two-sided 95 % Student t interval, the 97.5 % quantile.

    Parameters
    ----------
    dof : int
        Degrees of freedom (taken as at least 1).

    Returns
    -------
    float
        t_0.975(dof).
    """
    return float(t_quantile(0.975, max(dof, 1)))


def lag_one(resid) -> float:
    """Lag-1 autocorrelation of a residual sequence along its lines or samples (real or complex:
    Re <r_k, r_k+1> / |r|^2); 0 for residuals that are all zero. White residuals give about
    N(0, 1/n), so a model that misses structure shows as rho far beyond 1/sqrt(n).

    Parameters
    ----------
    resid : array_like
        Residuals in order (real or complex).

    Returns
    -------
    float
        rho in [-1, 1].
    """
    r = np.asarray(resid)
    power = float(np.vdot(r, r).real)
    return float(np.vdot(r[:-1], r[1:]).real / power) if power > 0 else 0.0


def lag_k(resid, k: int) -> float:
    """Lag-`k` autocorrelation of a residual sequence (:func:`lag_one` at lag `k`).

    Parameters
    ----------
    resid : array_like
        Residuals in order (real or complex).
    k : int
        The lag (>= 1).

    Returns
    -------
    float
        rho in [-1, 1]; 0 where the sequence is shorter than the lag or all zero.
    """
    r = np.asarray(resid)
    power = float(np.vdot(r, r).real)
    return float(np.vdot(r[:-k], r[k:]).real / power) if power > 0 and r.size > k else 0.0


def line_leverage(jac):
    """Each line's leverage in a least-squares fit: the diagonal of the hat matrix
    J (J^T J)^-1 J^T summed over the line's real and imaginary rows (columns scaled to unit
    norm first, as :func:`gauss_newton_covariance` does).

    Parameters
    ----------
    jac : ndarray, shape (2 n, p)
        Jacobian of the whitened residuals, the n lines' real parts then their imaginary parts.

    Returns
    -------
    ndarray, shape (n,)
        The leverages, in [0, 1].
    """
    norms = np.linalg.norm(jac, axis=0)
    js = jac / np.where(norms > 0, norms, 1.0)
    hat = np.einsum("ij,jk,ik->i", js, np.linalg.pinv(js.T @ js), js)
    n = jac.shape[0] // 2
    return hat[:n] + hat[n:]


def hac_covariance(jac, fun, lags: int, leverage: bool = False):
    """The sandwich covariance of a least-squares fit whose residuals on neighbouring lines are
    correlated up to `lags` - 1 lines apart (Newey and West, *Econometrica* 55 (1987) 703, with
    Bartlett weights).

    Parameters
    ----------
    jac : ndarray, shape (2 n, p)
        Jacobian of the whitened residuals, the n lines' real parts then their imaginary parts.
    fun : ndarray, shape (2 n,)
        The whitened residuals, in the same order.
    lags : int
        Lines over which the residuals may be correlated (1: only each line with itself).
    leverage : bool
        Divide each line's residuals by one less its leverage (MacKinnon and White's HC3,
        *J. Econometrics* 29 (1985) 305): the few lines at a resonance that fix its damping
        have high leverage, and the fit draws their residuals in (HC0 covered 91 % at 4 lines
        per half-power band, HC3 95 %).

    Returns
    -------
    ndarray, shape (p, p)
        The covariance, with the small-sample factor 2 n / (2 n - p).
    """
    two_n, p = jac.shape
    n = two_n // 2
    norms = np.linalg.norm(jac, axis=0)
    norms = np.where(norms > 0, norms, 1.0)
    js = jac / norms
    bread = np.linalg.pinv(js.T @ js)
    if leverage:
        fun = fun / np.tile(np.clip(1.0 - line_leverage(jac), 1e-3, None), 2)
    score = js[:n] * fun[:n, None] + js[n:] * fun[n:, None]  # (n, p): each line's share
    meat = score.T @ score
    for lag in range(1, lags):
        cross = score[:-lag].T @ score[lag:]
        meat += (1 - lag / lags) * (cross + cross.T)
    return bread @ meat @ bread / np.outer(norms, norms) * two_n / max(two_n - p, 1)


#: The lag-1 correlation of white residuals over n lines or samples stays below
#: WHITENESS_Z / sqrt(n) (a 4-sigma test: correct models on the recordings of raw/ give
#: |rho| <= 0.04 at n = 400-1200, the one-mode fits of Table 5-3's mode 2, where mode 3 leaks in,
#: 0.50 and 0.71 without the fit's leak terms).
WHITENESS_Z = 4.0


def white_limit(n: int, z: float = WHITENESS_Z) -> float:
    """The largest lag-1 correlation (:func:`lag_one`) that `n` white residuals reach at `z`
    standard errors (1 / sqrt(n) each); beyond it a model misses structure.

    Parameters
    ----------
    n : int
        Number of residuals.
    z : float
        Standard errors.

    Returns
    -------
    float
        z / sqrt(n).
    """
    return z / math.sqrt(n)


def ar1_inflation(rho: float, cap: float | None = None) -> float:
    """sqrt((1 + rho) / (1 - rho)): how much AR(1)-correlated residuals with lag-1 correlation
    `rho` widen the standard error of a mean or a slope; `rho` taken at most `cap` where given
    (infinite at rho >= 1 otherwise).

    Parameters
    ----------
    rho : float
        Lag-1 correlation.
    cap : float, optional
        Largest rho used.

    Returns
    -------
    float
        The factor (>= 1 for rho >= 0).
    """
    rho = min(rho, cap) if cap is not None else rho
    return math.sqrt((1 + rho) / (1 - rho)) if rho < 1 else math.inf


def gauss_newton_covariance(jac, scale: float = 1.0):
    """(J^T J)^-1 times `scale`, inverted after scaling J's columns to unit norm.

    Parameters of very different magnitudes (Hz, a damping ratio, modal constants) make J^T J
    ill-conditioned; a pseudo-inverse of it as it stands truncates its small singular values and
    understates the variances. Column scaling makes the inverse exact to rounding.

    Parameters
    ----------
    jac : ndarray, shape (n, p)
        Jacobian of the weighted residuals.
    scale : float
        Factor (the reduced chi-square).

    Returns
    -------
    ndarray, shape (p, p)
        The covariance.

    Raises
    ------
    numpy.linalg.LinAlgError
        Where the pseudo-inverse fails.
    """
    norms = np.linalg.norm(jac, axis=0)
    norms = np.where(norms > 0, norms, 1.0)
    js = jac / norms
    return np.linalg.pinv(js.T @ js) / np.outer(norms, norms) * scale


def ratio_interval(num: dict, den: dict, what: str = "the damping ratio") -> tuple[float, float,
                                                                                     float]:
    """Ratio of two estimates with a 95 % interval from their 95 % intervals (log-normal,
    independent): ``num["zeta"] / den["zeta"]`` and its bounds.

    Parameters
    ----------
    num, den : dict
        ``{"zeta": value, "zeta_ci95": [lo, hi]}`` as the stage results hold them.
    what : str
        The quantity, named in the refusal.

    Returns
    -------
    ratio : float
        num / den.
    lo, hi : float
        Its 95 % interval.

    Raises
    ------
    InputError
        If an estimate or its interval is not positive (a result the ratio cannot use), naming
        which.
    """
    from pipeline.errors import InputError

    for side, m in (("numerator", num), ("denominator", den)):
        lo, hi = m["zeta_ci95"]
        if not (m["zeta"] > 0 and lo > 0 and hi > lo):
            raise InputError(f"{what}: the {side}'s estimate {m['zeta']!r} with interval "
                             f"[{lo!r}, {hi!r}] is not positive, so no ratio can be formed")
    r = num["zeta"] / den["zeta"]
    s = math.sqrt(sum((math.log(m["zeta_ci95"][1] / m["zeta_ci95"][0]) / (2 * 1.96)) ** 2
                      for m in (num, den)))
    return r, r * math.exp(-1.96 * s), r * math.exp(1.96 * s)
