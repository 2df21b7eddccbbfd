"""A mode's pole from its natural frequency and damping ratio, and back (viscous damping):
lambda = -zeta omega_n + j omega_d, omega_d = omega_n sqrt(1 - zeta^2), omega_n = |lambda| and
zeta = -Re(lambda) / |lambda|. The one place these are written, for the fits, the bounds and the
chain's corrections alike."""

from __future__ import annotations

import numpy as np


def damped_rad_s(wn_rad_s, zeta):
    """The damped frequency omega_n sqrt(1 - zeta^2), rad/s (arrays broadcast).

    Parameters
    ----------
    wn_rad_s : float or ndarray
        Natural frequency, rad/s.
    zeta : float or ndarray
        Damping ratio, below 1.

    Returns
    -------
    float or ndarray
        omega_d, rad/s.
    """
    return wn_rad_s * np.sqrt(1 - zeta ** 2)


def pole_rad_s(wn_rad_s, zeta):
    """The pole -zeta omega_n + j omega_d of the upper half-plane, rad/s (arrays broadcast).

    Parameters
    ----------
    wn_rad_s : float or ndarray
        Natural frequency, rad/s.
    zeta : float or ndarray
        Damping ratio, below 1.

    Returns
    -------
    complex or ndarray of complex
        lambda, rad/s.
    """
    return -zeta * wn_rad_s + 1j * wn_rad_s * np.sqrt(1 - zeta ** 2)


def natural(lam):
    """The natural frequency |lambda| (rad/s) and damping ratio -Re(lambda) / |lambda| of a
    pole (arrays elementwise).

    Parameters
    ----------
    lam : complex or ndarray of complex
        Poles, rad/s.

    Returns
    -------
    wn_rad_s, zeta : float or ndarray
    """
    wn = np.abs(lam)
    return wn, -np.real(lam) / wn
