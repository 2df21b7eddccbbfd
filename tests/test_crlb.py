"""The Cramér-Rao bounds against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline import crlb


def test_linear_model_bound_is_sigma2_inverse_xtx():
    """y = X theta + n: the bound is exactly sigma^2 (X^T X)^-1 (Kay, Theorem 3.2)."""
    t = np.linspace(0, 2, 50)
    x = np.stack([np.ones_like(t), t, t ** 2], axis=1)
    jac = crlb.jacobian(lambda th: x @ th, np.array([1.0, -2.0, 0.5]))
    np.testing.assert_allclose(crlb.bound(crlb.fisher_real(jac, 0.3)),
                               0.09 * np.linalg.inv(x.T @ x), rtol=1e-8)


def test_complex_linear_model_bound():
    """Complex data, circular noise E|n|^2 = sigma^2: the bound of a complex amplitude's real
    and imaginary parts is sigma^2 / (2 sum |b_k|^2) each."""
    f = np.linspace(4, 6, 80)
    b = 1.0 / (25 - f ** 2 + 0.1j * f)
    jac = crlb.jacobian(lambda th: (th[0] + 1j * th[1]) * b, np.array([1.0, 0.5]))
    cov = crlb.bound(crlb.fisher_complex(jac, 0.01))
    np.testing.assert_allclose(np.diag(cov), 1e-4 / (2 * np.sum(np.abs(b) ** 2)), rtol=1e-8)


def test_undamped_sinusoid_frequency_bound_matches_rife_boorstyn():
    """A real sinusoid of unknown amplitude, frequency and phase in white noise (Kay, Example
    3.14): var(f) >= 12 / ((2 pi)^2 eta N (N^2 - 1)) cycles/sample squared, eta = A^2/(2 sigma^2).
    The decay model at a vanishing damping reaches it (damping known: its row removed)."""
    n, fs, a, sigma = 2000, 100.0, 1.0, 0.1
    t = np.arange(n) / fs
    theta = np.array([a, 1e-9, 7.3, 0.4])
    jac = crlb.jacobian(lambda th: crlb.decaying_sinusoid(t, th, False), theta,
                        np.array([1.0, 1.0, 7.3, 1.0]))
    keep = [0, 2, 3]
    cov = crlb.bound(crlb.fisher_real(jac[:, keep], sigma))
    eta = a ** 2 / (2 * sigma ** 2)
    var_f = 12 / ((2 * np.pi) ** 2 * eta * n * (n ** 2 - 1)) * fs ** 2
    assert cov[1, 1] == pytest.approx(var_f, rel=0.01)


def test_fit_bound_grows_with_the_nuisance_residuals():
    f = np.linspace(45, 51, 300)
    mode = (47.86, 0.014, crlb.modal_constant(47.86, 0.014))
    exact = crlb.frf_fit_bound(f, [mode], 0.01, residuals=False)
    full = crlb.frf_fit_bound(f, [mode], 0.01, residuals=True)
    assert full["zeta_sd"][0] >= exact["zeta_sd"][0]
    assert full["fn_sd_hz"][0] >= exact["fn_sd_hz"][0]
    # the bound scales with the noise
    double = crlb.frf_fit_bound(f, [mode], 0.02, residuals=True)
    assert double["zeta_sd"][0] == pytest.approx(2 * full["zeta_sd"][0], rel=1e-6)
