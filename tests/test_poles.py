"""A mode's pole from (omega_n, zeta) and back: the closed forms, and a round trip."""

from __future__ import annotations

import numpy as np

from pipeline.poles import damped_rad_s, natural, pole_rad_s


def test_a_pole_and_its_natural_frequency_and_damping_are_one_another():
    wn = 2 * np.pi * np.array([1.38, 7.6, 9.09, 300.0])
    zeta = np.array([0.0, 0.007, 0.05, 0.7])
    lam = pole_rad_s(wn, zeta)
    np.testing.assert_allclose(lam.real, -zeta * wn, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lam.imag, damped_rad_s(wn, zeta), rtol=1e-15)
    np.testing.assert_allclose(np.abs(lam), wn, rtol=1e-15)      # |lambda| = omega_n
    back_wn, back_zeta = natural(lam)
    np.testing.assert_allclose(back_wn, wn, rtol=1e-15)
    np.testing.assert_allclose(back_zeta, zeta, rtol=1e-12, atol=1e-16)
    # a scalar stays a scalar; omega_d of a critically damped mode is zero
    assert np.isscalar(pole_rad_s(10.0, 0.1)) and damped_rad_s(10.0, 1.0) == 0.0
