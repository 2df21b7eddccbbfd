"""Ambient vibration of a linear structure: the responses of M x'' + C x' + K x = f to random
forces, simulated in the time domain, as an operational modal test records them.

The forces are white (or shaped by a filter) and held over each step of a grid `oversample`
times finer than the recording's; each complex mode of the first-order system is integrated
exactly over a held step (its recursion through ``scipy.signal.lfilter``), and the recorder
keeps every `oversample`-th sample of the output, plus white sensor noise. Damping may be
non-proportional: the modes are then complex.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import eig, eigh
from scipy.signal import lfilter

QUANTITIES = ("displacement", "velocity", "acceleration")


def chain(n_dof: int, *, mass_kg: float = 1.0, stiffness_n_m: float = 4e3,
          zeta: float = 0.02) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A fixed-free chain of `n_dof` equal masses and springs with modal damping `zeta`.

    Parameters
    ----------
    n_dof : int
        The masses.
    mass_kg, stiffness_n_m : float
        Each mass and each spring.
    zeta : float
        Every mode's damping ratio.

    Returns
    -------
    m, c, k : ndarray, shape (n_dof, n_dof)
        Mass (kg), damping (N s/m) and stiffness (N/m) matrices.
    """
    m = np.eye(n_dof) * mass_kg
    k = (np.diag([2 * stiffness_n_m] * (n_dof - 1) + [stiffness_n_m])
         - np.diag([stiffness_n_m] * (n_dof - 1), 1) - np.diag([stiffness_n_m] * (n_dof - 1), -1))
    w2, v = eigh(k, m)
    c = m @ v @ np.diag(2 * zeta * np.sqrt(w2)) @ v.T @ m
    return m, c, k


def _state(m, c, k):
    n = m.shape[0]
    a = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(m, k), -np.linalg.solve(m, c)]])
    b = np.vstack([np.zeros((n, n)), np.linalg.inv(m)])
    return a, b


def modes(m, c, k) -> tuple[np.ndarray, np.ndarray]:
    """The poles (Im > 0, by |lambda|) and the complex displacement shapes of the structure.

    Parameters
    ----------
    m, c, k : ndarray
        Mass, damping and stiffness matrices.

    Returns
    -------
    lam : ndarray of complex, shape (n_dof,)
    shapes : ndarray of complex, shape (n_dof, n_dof)
        Column r is mode r's shape.
    """
    a, _ = _state(m, c, k)
    lam, v = eig(a)
    keep = lam.imag > 0
    lam, v = lam[keep], v[:m.shape[0], keep]
    order = np.argsort(np.abs(lam))
    return lam[order], v[:, order]


def simulate(m, c, k, fs_hz: float, duration_s: float, rng: np.random.Generator, *,
             quantity: str = "acceleration", noise: float = 0.05, oversample: int = 4,
             force_filter: tuple[np.ndarray, np.ndarray] | None = None,
             sources: np.ndarray | None = None,
             outputs: np.ndarray | None = None) -> np.ndarray:
    """The responses at every DOF to random forces.

    Parameters
    ----------
    m, c, k : ndarray
        Mass, damping and stiffness matrices.
    fs_hz, duration_s : float
        The recording's sampling rate and length.
    rng : Generator
        The seeded generator.
    quantity : str
        ``displacement``, ``velocity`` or ``acceleration``.
    noise : float
        Sensor noise, as a share of each channel's RMS.
    oversample : int
        The force's steps per recorded sample.
    force_filter : (b, a), optional
        A filter (at the oversampled rate) that colours the forces.
    sources : ndarray, shape (n_dof, n_sources), optional
        How independent random sources load the DOFs (default: one at each DOF); for a modal
        model (m = I), the mode shapes at the loaded points, transposed.
    outputs : ndarray, shape (n_out, n_dof), optional
        What the sensors read of the DOFs' motion (default: each DOF); for a modal model, the
        mode shapes at the sensors.

    Returns
    -------
    ndarray, shape (n_out, n_samples)
    """
    if quantity not in QUANTITIES:
        raise ValueError(f"{quantity=} is not one of {QUANTITIES}")
    n = m.shape[0]
    a, b = _state(m, c, k)
    lam, v = eig(a)
    n_samples = int(round(duration_s * fs_hz))
    dt = 1.0 / (fs_hz * oversample)
    load = np.eye(n) if sources is None else np.asarray(sources, dtype=float)
    w = rng.standard_normal((load.shape[1], n_samples * oversample))
    if force_filter is not None:
        w = lfilter(*force_filter, w, axis=1)
    f = load @ w
    u = np.linalg.solve(v, b @ f)
    q = np.empty_like(u)
    for j in range(2 * n):  # each mode exactly over a held step of the force
        z = np.exp(lam[j] * dt)
        q[j] = lfilter([0, (z - 1) / lam[j]], [1, -z], u[j])
    x = (v @ q).real
    y = {"displacement": x[:n], "velocity": x[n:],
         "acceleration": (a @ x)[n:] + (b @ f)[n:]}[quantity][:, ::oversample]
    if outputs is not None:
        y = np.asarray(outputs, dtype=float) @ y
    return y + noise * y.std(axis=1, keepdims=True) * rng.standard_normal(y.shape)
