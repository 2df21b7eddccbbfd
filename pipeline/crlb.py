"""Cramér-Rao lower bounds for the damping estimators' parameter models.

Two noise models, as the recordings carry them:

* **FRF lines**: circular complex Gaussian noise, independent between lines, with
  E|n_k|^2 = sigma_k^2 (each real component has variance sigma_k^2 / 2). For a model H(theta)
  with real parameters the Fisher information is

  .. math:: F = \\sum_k \\frac{2}{\\sigma_k^2}\\,\\mathrm{Re}\\left(J_k^H J_k\\right),
            \\qquad J_k = \\partial H_k / \\partial \\theta

* **Free decays**: white Gaussian noise of variance sigma^2 on each sample,
  :math:`F = J^T J / \\sigma^2`.

The bound on any unbiased estimator's covariance is F^-1. Jacobians are taken by central
differences (relative step 1e-6), which is exact to many digits for these smooth models.

The models are those the estimators assume:

* :func:`frf_fit_bound` -- the transfer-function fit of :mod:`pipeline.damping.fit`: N modes with
  complex modal constants (receptance-like), plus the complex residuals R0, U2 and R2 unless
  ``residuals=False`` (the exact SDOF/MDOF model);
* :func:`decay_bound` -- the decaying sinusoid a e^{-zeta omega_n t} cos(omega_d t + phi) (+ an
  offset), which the sine fit assumes and against which the logarithmic decrement is judged.

References
----------
S. M. Kay, *Fundamentals of Statistical Signal Processing: Estimation Theory*, Prentice Hall,
1993, Sections 3.7-3.9 and 15.7 (complex data); D. C. Rife and R. R. Boorstyn, IEEE Trans. Inf.
Theory 20 (1974) 591.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pipeline.errors import InputError
from pipeline.poles import damped_rad_s, pole_rad_s


def jacobian(model: Callable[[np.ndarray], np.ndarray], theta: np.ndarray,
             scale: np.ndarray | None = None) -> np.ndarray:
    """Central-difference Jacobian of `model` at `theta`.

    Parameters
    ----------
    model : callable
        ``model(theta) -> ndarray`` (real or complex), shape (n,).
    theta : ndarray, shape (p,)
        The parameters.
    scale : ndarray, shape (p,), optional
        Step scale per parameter (``|theta|`` by default).

    Returns
    -------
    ndarray, shape (n, p)
        d model / d theta (complex where the model is).
    """
    theta = np.asarray(theta, dtype=float)
    scale = np.maximum(np.abs(theta), 1e-12) if scale is None else np.asarray(scale, float)
    cols = []
    for i in range(theta.size):
        h = 1e-6 * scale[i]
        up, dn = theta.copy(), theta.copy()
        up[i] += h
        dn[i] -= h
        cols.append((model(up) - model(dn)) / (2 * h))
    return np.stack(cols, axis=1)


def fisher_complex(jac: np.ndarray, sigma: np.ndarray | float) -> np.ndarray:
    """Fisher information of real parameters from complex data with circular noise.

    Parameters
    ----------
    jac : ndarray of complex, shape (n, p)
        Jacobian of the complex model.
    sigma : float or ndarray, shape (n,)
        Noise level, E|n_k|^2 = sigma_k^2.

    Returns
    -------
    ndarray, shape (p, p)
        2 Re(J^H diag(1 / sigma^2) J).
    """
    w = 2.0 / np.broadcast_to(np.asarray(sigma, float), (jac.shape[0],)) ** 2
    return np.real(jac.conj().T @ (jac * w[:, None]))


def fisher_real(jac: np.ndarray, sigma: float) -> np.ndarray:
    """Fisher information from real data with white noise.

    Parameters
    ----------
    jac : ndarray, shape (n, p)
        Jacobian of the real model.
    sigma : float
        Noise standard deviation.

    Returns
    -------
    ndarray, shape (p, p)
        J^T J / sigma^2.
    """
    return jac.T @ jac / sigma ** 2


def bound(fisher: np.ndarray) -> np.ndarray:
    """The CRLB covariance, F^-1.

    Inverted after scaling to unit diagonal, so that parameters of very different magnitudes (Hz,
    a damping ratio, modal constants) do not pass for a singular matrix.

    Parameters
    ----------
    fisher : ndarray, shape (p, p)
        Fisher information.

    Returns
    -------
    ndarray, shape (p, p)
        The bound on the covariance of unbiased estimates.

    Raises
    ------
    InputError
        Where the information matrix is singular.
    """
    d = np.sqrt(np.diag(fisher))
    if not np.all(d > 0):
        raise InputError("a parameter carries no information in these data")
    scaled = fisher / np.outer(d, d)
    cond = np.linalg.cond(scaled)
    if not np.isfinite(cond) or cond > 1e13:
        raise InputError(f"the Fisher information is singular (condition {cond:.3g}): the "
                         "parameters are not identifiable from these data")
    return np.linalg.inv(scaled) / np.outer(d, d)


def modal_frf(freq_hz: np.ndarray, theta: np.ndarray, n_modes: int, residuals: bool,
              w_max: float) -> np.ndarray:
    """Receptance-like modal model of :mod:`pipeline.damping.fit` at parameters `theta`.

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Lines, Hz.
    theta : ndarray
        [fn_1..fn_N (Hz), zeta_1..zeta_N, (Re A, Im A) per mode, then Re/Im of R0, R2, U2].
    n_modes : int
        N.
    residuals : bool
        Whether `theta` holds the residuals.
    w_max : float
        Scale of U2, rad/s.

    Returns
    -------
    ndarray of complex, shape (n,)
        The model, m/N for a receptance.
    """
    w = 2 * np.pi * np.asarray(freq_hz, float)
    s = 1j * w
    fn, zeta = theta[:n_modes], theta[n_modes:2 * n_modes]
    c = theta[2 * n_modes:]
    h = np.zeros(w.size, dtype=complex)
    for r in range(n_modes):
        wn = 2 * np.pi * fn[r]
        lam = pole_rad_s(wn, zeta[r])
        a = c[2 * r] + 1j * c[2 * r + 1]
        h += a / (s - lam) + np.conj(a) / (s - np.conj(lam))
    if residuals:
        k = 2 * n_modes
        h += (c[k] + 1j * c[k + 1]) + (c[k + 2] + 1j * c[k + 3]) / s ** 2 + \
            (c[k + 4] + 1j * c[k + 5]) * s ** 2 / w_max ** 2
    return h


def modal_constant(fn_hz: float, zeta: float, k_static: float = 1.0) -> complex:
    """Complex modal constant of a viscous SDOF receptance in pole-residue form.

    The receptance wn^2/k / (wn^2 - w^2 + 2j zeta wn w) is A/(s - lam) + A*/(s - lam*).

    Parameters
    ----------
    fn_hz : float
        Natural frequency, Hz.
    zeta : float
        Damping ratio.
    k_static : float
        Static stiffness, N/m.

    Returns
    -------
    complex
        A, m/(N s).
    """
    wn = 2 * np.pi * fn_hz
    wd = damped_rad_s(wn, zeta)
    return complex(0.0, -wn ** 2 / k_static / (2 * wd))


def frf_fit_bound(freq_hz: np.ndarray, modes: list[tuple[float, float, complex]],
                  sigma: np.ndarray | float, *, residuals: bool = True,
                  residual_values: tuple[complex, complex, complex] = (0j, 0j, 0j)) -> dict:
    """CRLB standard deviations of fn (Hz) and zeta of each mode for receptance-like lines.

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        The lines in the fit band.
    modes : list of (fn_hz, zeta, A)
        True modes with their complex modal constants (:func:`modal_constant`).
    sigma : float or ndarray, shape (n,)
        Noise per line, E|n|^2 = sigma^2, in the receptance-like unit (an accelerance's sigma
        divided by omega^2).
    residuals : bool
        Include R0, R2, U2 as nuisance parameters (the fit's model) or not (the exact model).

    Returns
    -------
    dict
        ``fn_sd_hz`` and ``zeta_sd`` (lists per mode) and ``cov`` (full).
    """
    n = len(modes)
    w_max = 2 * np.pi * float(np.max(freq_hz))
    theta = [m[0] for m in modes] + [m[1] for m in modes]
    for m in modes:
        theta += [m[2].real, m[2].imag]
    if residuals:
        for r in residual_values:
            theta += [r.real, r.imag]
    theta = np.asarray(theta, float)
    amp = max(abs(m[2]) for m in modes)
    scale = np.concatenate([theta[:2 * n], np.full(theta.size - 2 * n, amp)])
    jac = jacobian(lambda th: modal_frf(freq_hz, th, n, residuals, w_max), theta, scale)
    cov = bound(fisher_complex(jac, sigma))
    sd = np.sqrt(np.diag(cov))
    return {"fn_sd_hz": sd[:n].tolist(), "zeta_sd": sd[n:2 * n].tolist(), "cov": cov}


def decaying_sinusoid(t_s: np.ndarray, theta: np.ndarray, offset: bool) -> np.ndarray:
    """A free decay a e^{-zeta omega_n t} cos(omega_d t + phi) (+ c).

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        Times, s.
    theta : ndarray
        [a, zeta, fn_hz, phi (rad)(, c)].
    offset : bool
        Whether `theta` ends with the offset c.

    Returns
    -------
    ndarray, shape (n,)
        The decay, the unit of a.
    """
    a, zeta, fn, phi = theta[:4]
    wn = 2 * np.pi * fn
    y = a * np.exp(-zeta * wn * t_s) * np.cos(wn * np.sqrt(1 - zeta ** 2) * t_s + phi)
    return y + theta[4] if offset else y


def decay_bound(t_s: np.ndarray, amplitude: float, zeta: float, fn_hz: float, phase: float,
                sigma: float, *, offset: bool = True) -> dict:
    """CRLB standard deviations of zeta and fn for a free decay in white noise.

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        Sample times, s.
    amplitude : float
        Initial amplitude, the record's unit.
    zeta : float
        Damping ratio.
    fn_hz : float
        Natural frequency, Hz.
    phase : float
        Initial phase, rad.
    sigma : float
        Noise standard deviation, the record's unit.
    offset : bool
        Whether an offset is estimated too.

    Returns
    -------
    dict
        ``{"zeta_sd", "fn_sd_hz"}`` and the covariance ``"cov"`` of all parameters.
    """
    theta = np.array([amplitude, zeta, fn_hz, phase] + ([0.0] if offset else []), float)
    scale = np.array([abs(amplitude), zeta, fn_hz, 1.0] + ([abs(amplitude)] if offset else []))
    jac = jacobian(lambda th: decaying_sinusoid(t_s, th, offset), theta, scale)
    cov = bound(fisher_real(jac, sigma))
    return {"zeta_sd": float(np.sqrt(cov[1, 1])), "fn_sd_hz": float(np.sqrt(cov[2, 2])),
            "cov": cov}


def switch_off_decay(t_s: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """A record forced at one frequency, then left to decay (Section 5.2's first mode).

    B cos(2 pi f_f t) + C sin(2 pi f_f t) until the switch-off at T, then the free decay of the mode
    (zeta, fn) from the displacement and velocity reached at T, plus an offset c.

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        Times, s.
    theta : ndarray
        [B, C, f_f_hz, T_s, zeta, fn_hz, c].

    Returns
    -------
    ndarray, shape (n,)
        The record, the unit of B.
    """
    b, c_, ff, t_off, zeta, fn, off = theta
    wf = 2 * np.pi * ff
    wn = 2 * np.pi * fn
    sig, wd = zeta * wn, damped_rad_s(wn, zeta)
    x0 = b * np.cos(wf * t_off) + c_ * np.sin(wf * t_off)
    v0 = wf * (-b * np.sin(wf * t_off) + c_ * np.cos(wf * t_off))
    tau = np.maximum(t_s - t_off, 0.0)
    free = np.exp(-sig * tau) * (x0 * np.cos(wd * tau) + (v0 + sig * x0) / wd * np.sin(wd * tau))
    forced = b * np.cos(wf * t_s) + c_ * np.sin(wf * t_s)
    return np.where(t_s < t_off, forced, free) + off


def switch_off_bound(t_s: np.ndarray, theta: np.ndarray, sigma: float) -> dict:
    """CRLB standard deviations of zeta and fn for :func:`switch_off_decay` in white noise.

    The switch-off time is a parameter too.

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        Sample times, s.
    theta : ndarray
        As :func:`switch_off_decay`.
    sigma : float
        Noise standard deviation.

    Returns
    -------
    dict
        ``{"zeta_sd", "fn_sd_hz"}`` and the covariance ``"cov"`` of all parameters.
    """
    theta = np.asarray(theta, float)
    amp = float(np.hypot(theta[0], theta[1]))
    scale = np.array([amp, amp, theta[2], 1.0 / theta[2], theta[4], theta[5], amp])
    jac = jacobian(lambda th: switch_off_decay(t_s, th), theta, scale)
    cov = bound(fisher_real(jac, sigma))
    return {"zeta_sd": float(np.sqrt(cov[4, 4])), "fn_sd_hz": float(np.sqrt(cov[5, 5])),
            "cov": cov}
