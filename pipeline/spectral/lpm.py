"""The local polynomial method (LPM): the FRF, the leakage (transient) term and the noise
variance of every line from one record, with no window.

Around each line k of the record's DFT, on the lines k + r, r in a window of ``2 half_n + 1``
lines, ``Y(k+r) = G(k+r) U(k+r) + T(k+r) + V(k+r)`` with G and T polynomials of degree
``degree`` in r. Least squares give G(k) and T(k); the residuals give the noise variance with
``2 half_n + 1 - 2 (degree + 1)`` degrees of freedom, and the variance of G(k) follows from the
local regression's covariance. The transient T takes the leakage a window would smear over the
lines, so G(k) is unbiased to the polynomial's order.

References
----------
R. Pintelon, J. Schoukens, G. Vandersteen and K. Barbé, "Estimation of nonparametric noise and
FRF models for multivariable systems - Part I: Theory", *Mechanical Systems and Signal
Processing* 24 (2010) 573-595, Section 3 (Eqs. 12-21).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.errors import InputError

#: Polynomial degree of G and T (Pintelon et al. 2010 use 2).
DEGREE = 2
#: Lines either side of the line estimated: 9 lines, 3 complex degrees of freedom for the noise.
HALF_N = 4


@dataclass(frozen=True)
class LPMEstimate:
    """The LPM's lines.

    Parameters
    ----------
    freq_hz : ndarray, shape (m,)
        Lines, Hz (DC left out).
    h : ndarray of complex, shape (c, m)
        G(k) of each output.
    var_h : ndarray, shape (c, m)
        Variance of each line's complex G(k), E|G - G0|^2.
    transient : ndarray of complex, shape (c, m)
        T(k), the leakage term, in the output's DFT units.
    dof : int
        Complex degrees of freedom of each noise variance.
    """

    freq_hz: np.ndarray
    h: np.ndarray
    var_h: np.ndarray
    transient: np.ndarray
    dof: int


def lpm(x: np.ndarray, y: np.ndarray, *, fs_hz: float, degree: int = DEGREE,
        half_n: int = HALF_N, step: int = 1) -> LPMEstimate:
    """The local polynomial estimate of the FRFs from input `x` to outputs `y`.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Input samples.
    y : ndarray, shape (c, n)
        Output samples.
    fs_hz : float
        Sampling rate, Hz.
    degree : int
        Degree of the local polynomials.
    half_n : int
        Lines either side of the estimated line.
    step : int
        Estimate every `step`-th line only (``2 half_n + 1``: each estimate from lines of its
        own, so that the estimates' errors are independent).

    Returns
    -------
    LPMEstimate
        The lines, their variances and the transient.

    Raises
    ------
    InputError
        Too few lines for the local window, or too wide a polynomial for its lines.
    """
    width, p = 2 * half_n + 1, 2 * (degree + 1)
    dof = width - p
    if dof < 1:
        raise InputError(f"the LPM's {width} lines leave no degree of freedom for {p} "
                         f"parameters (degree {degree})")
    u, yy = np.fft.rfft(x), np.fft.rfft(y, axis=-1)
    m = u.size - 1  # lines 1..m (DC left out)
    if m < width:
        raise InputError(f"the record's {m} lines are fewer than the LPM's window ({width})")
    k = np.arange(1 + (half_n if step > 1 else 0), m + 1, step)
    centre = np.clip(k, 1 + half_n, m - half_n)
    j = centre[:, None] + np.arange(-half_n, half_n + 1)[None, :]  # (m, width) lines used
    r = (j - k[:, None]) / half_n
    powers = r[..., None] ** np.arange(degree + 1)  # (m, width, degree + 1)
    design = np.concatenate([u[j][..., None] * powers, powers.astype(complex)], axis=-1)
    q, rr = np.linalg.qr(design)  # (m, width, p), (m, p, p)
    rhs = yy[:, j].transpose(1, 2, 0)  # (m, width, c)
    theta = np.linalg.solve(rr, np.conj(np.swapaxes(q, -1, -2)) @ rhs)  # (m, p, c)
    resid = rhs - design @ theta
    sigma2 = np.sum(np.abs(resid) ** 2, axis=1) / dof  # Eq. (17): (m, c)
    rinv = np.linalg.inv(rr)
    gain = np.sum(np.abs(rinv[:, 0, :]) ** 2, axis=-1)  # [(K^H K)^-1]_00
    return LPMEstimate(freq_hz=k * fs_hz / x.size, h=theta[:, 0, :].T,
                       var_h=(sigma2 * gain[:, None]).T,
                       transient=theta[:, degree + 1, :].T, dof=dof)
