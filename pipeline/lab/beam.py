"""Euler-Bernoulli cantilever with a tip mass: mode shapes for the lab's modal models.

Clamped at x = 0, a point mass M (no rotary inertia) at x = L. With lambda = beta L and mass ratio
mu = M / (rho A L) the frequency equation is

    1 + cos(lambda) cosh(lambda) + mu lambda (cos(lambda) sinh(lambda) - sin(lambda) cosh(lambda)) = 0,

and the shapes phi(x) = cosh(beta x) - cos(beta x) - s (sinh(beta x) - sin(beta x)) with
s = (cosh lambda + cos lambda) / (sinh lambda + sin lambda) (zero tip moment). Shapes are scaled to
unit modal mass, int rho A phi^2 dx + M phi(L)^2 = 1 kg.

References
----------
L. Meirovitch, *Fundamentals of Vibrations*, Section 8.6 (beam with a tip mass).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import quad
from scipy.optimize import brentq


def eigenvalues(mu: float, n_modes: int) -> np.ndarray:
    """The first `n_modes` roots lambda = beta L of the frequency equation, for mass ratio `mu`."""
    def g(lam):
        return 1 + np.cos(lam) * np.cosh(lam) + mu * lam * (
            np.cos(lam) * np.sinh(lam) - np.sin(lam) * np.cosh(lam))

    roots = []
    grid = np.linspace(0.05, np.pi * (n_modes + 1), 4000 * (n_modes + 1))
    values = g(grid)
    for i in np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:])):
        roots.append(brentq(g, grid[i], grid[i + 1], xtol=1e-14))
        if len(roots) == n_modes:
            break
    return np.asarray(roots)


def mode_shapes(mu: float, n_modes: int, mass_per_length_kg_m: float, length_m: float,
                tip_mass_kg: float):
    """Mass-normalised mode shape functions phi_r(x/L), 1/sqrt(kg), and their lambdas."""
    lams = eigenvalues(mu, n_modes)
    shapes = []
    for lam in lams:
        s = (np.cosh(lam) + np.cos(lam)) / (np.sinh(lam) + np.sin(lam))

        def raw(xi, lam=lam, s=s):
            z = lam * np.asarray(xi)
            return np.cosh(z) - np.cos(z) - s * (np.sinh(z) - np.sin(z))

        mass = mass_per_length_kg_m * length_m * quad(lambda xi: raw(xi) ** 2, 0, 1, limit=200)[0] \
            + tip_mass_kg * raw(1.0) ** 2
        scale = 1.0 / np.sqrt(mass)
        shapes.append(lambda xi, raw=raw, scale=scale: scale * raw(xi))
    return lams, shapes
