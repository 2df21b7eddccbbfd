"""The local model of one mode that the real-part method (:mod:`pipeline.damping.realpart`)
fits to a band, and the extrema of its real part.

.. math::  H(u) = \\frac{g\\,u^p}{(u - z)(u + z^*)} + r_0 + r_1 (u - 1) \\;[+ r_2 (u - 1)^2],
           \\qquad u = \\omega / \\omega_c

with the pole z, a complex gain g (a sensor's phase or sign), and a complex residual, slope (and
curvature) for the other modes' share; p = 0 for a receptance-like FRF, 2 for an accelerance.
The extrema of Re H are the real roots of the numerator of its derivative, a polynomial in u.
"""

from __future__ import annotations

import numpy as np

# Residuals of a model that holds stay white: their lag-1 sum stays within WHITENESS_Z standard
# errors of zero (see :func:`whiteness`; the test level WHITENESS_Z of :mod:`pipeline.inference`).


def whiteness(fun: np.ndarray, lag: int = 1) -> float:
    """How far the lag-`lag` sum of weighted residuals (real parts, then imaginary) lies above
    zero, in its standard errors under the stated noise: Re sum r_k* r_(k+lag) / sqrt(2 (n - lag)).
    A windowed estimate's lines are tested as many lines apart as its errors are correlated
    (:func:`pipeline.damping.chain.correlated_lines`).

    Residuals far below the noise (a model error smaller than the noise, or noise-free data)
    are no evidence against the model; correlated residuals at the noise's level are.

    Parameters
    ----------
    fun : ndarray, shape (2n,)
        Weighted residuals, real parts then imaginary.
    lag : int
        Lines apart.

    Returns
    -------
    float
        The lag sum in standard errors (compare with ``WHITENESS_Z``).
    """
    n = fun.size // 2
    r = fun[:n] + 1j * fun[n:]
    return float(np.real(np.vdot(r[:-lag], r[lag:])) / np.sqrt(2.0 * max(n - lag, 1)))


#: A second peak of |H| counts as a resonance where it stands this many dB above the lower of its
#: two neighbouring valleys and within RESONANCE_RANGE_DB of the band's largest value.
RESONANCE_PROMINENCE_DB = 6.0
RESONANCE_RANGE_DB = 30.0


def resonances(mag: np.ndarray) -> list[int]:
    """Line indices of the peaks of |H| that are resonances: prominent (6 dB) and within 30 dB
    of the band's largest value (noise ripples are neither), smoothed over three lines so that a
    single noisy line is no peak.

    Parameters
    ----------
    mag : ndarray, shape (n,)
        |H| on the band's lines.

    Returns
    -------
    list of int
        The resonances' line indices.
    """
    from scipy.signal import find_peaks  # lazily: scipy.signal's import is heavy

    db = 20 * np.log10(np.maximum(mag, 1e-300))
    if db.size >= 5:
        db = np.convolve(np.pad(db, 1, mode="edge"), np.ones(3) / 3, mode="valid")
    idx, _ = find_peaks(db, prominence=RESONANCE_PROMINENCE_DB,
                        height=float(db.max()) - RESONANCE_RANGE_DB)
    return [int(i) for i in idx]


#: Real parameters of the local model: the pole z, the complex gain g, a complex residual r0 and
#: slope r1 (the other modes' slowly varying share of the band); 10 with a curvature r2.
N_PARAMS = 8


def _split(theta: np.ndarray) -> tuple[complex, complex, complex, complex, complex]:
    r2 = complex(theta[8], theta[9]) if theta.size > 8 else 0j
    return (complex(theta[0], theta[1]), complex(theta[2], theta[3]),
            complex(theta[4], theta[5]), complex(theta[6], theta[7]), r2)


def _denominator(u: np.ndarray, z: complex) -> np.ndarray:
    return (u - z) * (u + np.conj(z))


def _model(u: np.ndarray, theta: np.ndarray, order: int) -> np.ndarray:
    """g u^p / ((u - z)(u + z*)) + r0 + r1 (u - 1), u = omega / omega_c.

    One viscous mode (poles z and -z*, z = sqrt(1 - zeta^2) + j zeta in units of omega_n /
    omega_c) times any complex constant g (a sensor's phase, a sign), on a complex straight line;
    p = 0 for a receptance-like FRF, 2 for an accelerance. Exact for a lone mode."""
    z, g, r0, r1, r2 = _split(theta)
    return g * u ** order / _denominator(u, z) + r0 + r1 * (u - 1) + r2 * (u - 1) ** 2


def _jacobian(u: np.ndarray, theta: np.ndarray, order: int) -> np.ndarray:
    z, g, _, _, _ = _split(theta)
    d = _denominator(u, z)
    m = u ** order / d
    dd_dx = np.full(u.shape, -2.0 * z.real, dtype=complex)
    dd_dy = -2j * u - 2.0 * z.imag
    one = np.ones_like(u, dtype=complex)
    cols = [-g * m / d * dd_dx, -g * m / d * dd_dy, m, 1j * m, one, 1j * one, (u - 1) + 0j,
            1j * (u - 1)]
    if theta.size > 8:
        cols += [(u - 1) ** 2 + 0j, 1j * (u - 1) ** 2]
    return np.stack(cols, axis=1)


def stationary(theta: np.ndarray, order: int, u_lo: float, u_hi: float
                ) -> tuple[float, float] | None:
    """u of the maximum and of the minimum of Re(model) inside (u_lo, u_hi), or None.

    With D = a + j b (a = u^2 - |z|^2, b = -2 Im(z) u), Re(g u^p / D) = u^p n / P with
    n = Re(g) a + Im(g) b and P = a^2 + b^2, so the stationary points of Re(model) are the real
    roots of the polynomial (u^p n)' P - u^p n P' + Re(r1) P^2: found as roots, not by a search.

    Parameters
    ----------
    theta : ndarray, shape (8,) or (10,)
        The local model's parameters.
    order : int
        p: 0 receptance-like, 2 accelerance.
    u_lo, u_hi : float
        The band, in u.

    Returns
    -------
    (float, float) or None
        u of the maximum and of the minimum.
    """
    from numpy.polynomial import polynomial as poly

    z, g, _, r1, r2 = _split(theta)
    a = np.array([-abs(z) ** 2, 0.0, 1.0])
    b = np.array([0.0, -2.0 * z.imag])
    n = poly.polyadd(g.real * a, g.imag * b)
    up = np.zeros(order + 1)
    up[order] = 1.0
    P = poly.polyadd(poly.polymul(a, a), poly.polymul(b, b))
    num = poly.polymul(up, n)
    top = poly.polysub(poly.polymul(poly.polyder(num), P), poly.polymul(num, poly.polyder(P)))
    # the residual's slope r1 + 2 r2 (u - 1), times P^2
    top = poly.polyadd(top, poly.polymul([r1.real - 2 * r2.real, 2 * r2.real],
                                         poly.polymul(P, P)))
    top = np.trim_zeros(top, "b")
    if top.size < 2:
        return None
    roots = poly.polyroots(top)
    real = roots[np.abs(roots.imag) <= 1e-7 * np.maximum(1.0, np.abs(roots))].real
    real = real[(real > u_lo) & (real < u_hi)]
    if real.size < 2:
        return None
    val = (real ** order * poly.polyval(real, n) / poly.polyval(real, P) + r1.real * (real - 1)
           + r2.real * (real - 1) ** 2)
    i_max, i_min = int(np.argmax(val)), int(np.argmin(val))
    if i_max == i_min:
        return None
    return float(real[i_max]), float(real[i_min])


def _slope(thetas: np.ndarray, order: int, u: np.ndarray) -> np.ndarray:
    """d Re(model) / du at `u` for each row of `thetas` (vectorised; shapes broadcast)."""
    x, y, gr, gi, r1r = (thetas[:, k] for k in (0, 1, 2, 3, 6))
    r2r = thetas[:, 8] if thetas.shape[1] > 8 else 0.0
    z2 = x ** 2 + y ** 2
    a, da = u ** 2 - z2, 2 * u
    b, db = -2 * y * u, -2 * y
    n, dn = gr * a + gi * b, gr * da + gi * db
    big, dbig = u ** order * n, order * u ** max(order - 1, 0) * n + u ** order * dn
    p, dp = a ** 2 + b ** 2, 2 * (a * da + b * db)
    return (dbig * p - big * dp) / p ** 2 + r1r + 2 * r2r * (u - 1)


def stationary_near(thetas: np.ndarray, order: int, start: tuple[float, float],
                     u_lo: float, u_hi: float) -> tuple[np.ndarray, np.ndarray]:
    """The maximum and the minimum of Re(model) for every row of `thetas`, by Newton's method
    from the point estimate's (`start`); NaN where a replicate's extremum leaves the band or
    turns into the other kind.

    Parameters
    ----------
    thetas : ndarray, shape (m, 8) or (m, 10)
        Resampled parameters.
    order : int
        p.
    start : (float, float)
        u of the point estimate's maximum and minimum.
    u_lo, u_hi : float
        The band, in u.

    Returns
    -------
    u_max, u_min : ndarray, shape (m,)
        NaN where not found.
    """
    out = []
    for u0, kind in ((start[0], -1.0), (start[1], 1.0)):  # maximum: R'' < 0
        u = np.full(thetas.shape[0], u0)
        for _ in range(8):
            h = 1e-6 * np.maximum(np.abs(u), 1e-3)
            d1 = _slope(thetas, order, u)
            d2 = (_slope(thetas, order, u + h) - _slope(thetas, order, u - h)) / (2 * h)
            with np.errstate(all="ignore"):
                u = u - d1 / d2
        h = 1e-6 * np.maximum(np.abs(u), 1e-3)
        d2 = (_slope(thetas, order, u + h) - _slope(thetas, order, u - h)) / (2 * h)
        ok = np.isfinite(u) & (u > u_lo) & (u < u_hi) & (np.sign(d2) == kind)
        out.append(np.where(ok, u, np.nan))
    return out[0], out[1]


def _linear_part(u, h, weight, z, order, curvature=False):
    """g, r0, r1 (and r2) for a fixed pole z (weighted linear least squares)."""
    m = u ** order / _denominator(u, z)
    terms = [m, np.ones_like(m), (u - 1) + 0j] + ([(u - 1) ** 2 + 0j] if curvature else [])
    cols = np.stack(terms, axis=1) * weight[:, None]
    big = np.block([[cols.real, -cols.imag], [cols.imag, cols.real]])
    rhs = np.concatenate([(h * weight).real, (h * weight).imag])
    sol, *_ = np.linalg.lstsq(big, rhs, rcond=None)
    k = len(terms)
    return sol[:k] + 1j * sol[k:]


def fit_local(u: np.ndarray, h: np.ndarray, weight: np.ndarray, order: int, zeta0: float,
               curvature: bool = False) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """Weighted least-squares fit of :func:`_model` from a pole at the peak with damping
    `zeta0`; returns theta, the weighted Jacobian, the reduced chi-square and the weighted
    residuals (real parts, then imaginary).

    Parameters
    ----------
    u : ndarray, shape (n,)
        omega / omega_c of the lines.
    h : ndarray of complex, shape (n,)
        The FRF.
    weight : ndarray, shape (n,)
        Inverse line noise.
    order : int
        p.
    zeta0 : float
        Starting damping ratio.
    curvature : bool
        With the curved residual r2.

    Returns
    -------
    theta : ndarray
        The parameters.
    jac : ndarray
        The weighted Jacobian.
    chi2 : float
        The reduced chi-square.
    resid : ndarray
        The weighted residuals (real parts, then imaginary).
    """
    from scipy.optimize import least_squares

    z0 = complex(np.sqrt(max(1 - zeta0 ** 2, 1e-6)), zeta0)
    lin = _linear_part(u, h, weight, z0, order, curvature)
    theta0 = np.concatenate([[z0.real, z0.imag], np.column_stack([lin.real, lin.imag]).ravel()])

    def resid(theta):
        e = (_model(u, theta, order) - h) * weight
        return np.concatenate([e.real, e.imag])

    def jac(theta):
        j = _jacobian(u, theta, order) * weight[:, None]
        return np.vstack([j.real, j.imag])

    with np.errstate(all="ignore"):
        sol = least_squares(resid, theta0, jac=jac, method="lm", x_scale="jac", xtol=1e-15,
                            ftol=1e-15, gtol=1e-15, max_nfev=500)
    theta = sol.x
    # polish: Gauss-Newton steps on column-scaled Jacobians (LM stops when its own scaled step
    # is small, which can leave the pole a fraction of its standard error from the minimum)
    for _ in range(3):
        j, r = jac(theta), resid(theta)
        norms = np.linalg.norm(j, axis=0)
        norms[norms == 0] = 1.0
        step, *_ = np.linalg.lstsq(j / norms, -r, rcond=None)
        trial = theta + step / norms
        if not np.all(np.isfinite(trial)) or resid(trial) @ resid(trial) > r @ r:
            break
        theta = trial
    dof = 2 * u.size - theta.size
    fun = resid(theta)
    return theta, jac(theta), float(fun @ fun / dof), fun
