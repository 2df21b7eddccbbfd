"""Covariance-driven stochastic subspace identification (SSI-cov) of ambient responses, with the
first-order covariance of its modal parameters.

The record (channels by samples, mean removed) is cut into `n_blocks` contiguous blocks; each
block gives the output correlations R_j = E[y(t + j) y(t)^T] at lags j = 1 .. 2i - 1 and their
block Hankel matrix H_k (i block rows and columns, H[a, b] = R_(a + b + 1)); H is their mean.
At model order n, the observability matrix is O = U_n S_n^(1/2) of the SVD of H, the state
matrix A = O_up^+ O_down and the output matrix C the first block row of O (Peeters and De Roeck
1999); each eigenvalue mu of A is a pole lambda = ln(mu) fs and C psi its shape.

The covariance of H is that of a mean of the blocks' Hankel matrices, (1 / (nb (nb - 1)))
sum_k (h_k - h)(h_k - h)^T, and a modal parameter theta = g(H) has the first-order variance
J cov(h) J^T = (1 / (nb (nb - 1))) sum_k (J (h_k - h))^2 (Reynders, Pintelon and De Roeck 2008;
Döhler and Mevel 2013). Each directional derivative J (h_k - h) is taken by a central difference
of the whole estimate (SVD, A, eigenvalues) along H_k - H over the mean's own scatter
(:data:`STEP`), so no sensitivity is written by hand; the intervals are Student t over nb - 1
degrees of freedom.

References
----------
B. Peeters, G. De Roeck, "Reference-based stochastic subspace identification for output-only
modal analysis", Mech. Syst. Signal Process. 13 (1999) 855-878.
E. Reynders, R. Pintelon, G. De Roeck, "Uncertainty bounds on modal parameters obtained from
stochastic subspace identification", Mech. Syst. Signal Process. 22 (2008) 948-969.
M. Döhler, L. Mevel, "Efficient multi-order uncertainty computation for stochastic subspace
identification", Mech. Syst. Signal Process. 38 (2013) 346-366.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.errors import InputError
from pipeline.modal import lscf

#: The step of the central differences along each block's deviation from the mean Hankel
#: matrix, as a share of that deviation; 0 takes 1 / sqrt(nb), the mean's own scatter. At orders
#: past the system's the estimate is not linear over that scale: in a 3-DOF trial at order 24
#: of 6, a step of 0.05 (a tangent) gave intervals twice the scatter, 0.2 (a secant over the
#: mean's scatter) the scatter.
STEP = 0.0
#: A perturbed estimate's pole is the one nearest the nominal; farther than this (relative to
#: |lambda|), the pole is lost under the block's perturbation and its derivative is not taken.
MATCH = 0.05


@dataclass(frozen=True)
class Hankel:
    """The mean block Hankel matrix of the output correlations and each block's."""

    fs_hz: float
    n_channels: int
    block_rows: int
    mean: np.ndarray
    blocks: np.ndarray

    @property
    def n_blocks(self) -> int:
        return self.blocks.shape[0]


@dataclass(frozen=True)
class Estimate:
    """One pole at one model order with its shape (scaled to 1 at its largest component), and
    the first-order covariance of (fn_hz, zeta, Re shape, Im shape) where it was taken."""

    order: int
    lam: complex
    shape: np.ndarray
    cov: np.ndarray | None = None
    #: the mode's share of the correlations over its standard error from block to block
    #: (:func:`presence`)
    presence_t: float = float("inf")

    @property
    def fn_hz(self) -> float:
        return float(abs(self.lam) / (2 * np.pi))

    @property
    def zeta(self) -> float:
        return float(-self.lam.real / abs(self.lam))


def hankel(y: np.ndarray, fs_hz: float, block_rows: int, n_blocks: int) -> Hankel:
    """The block Hankel matrices of the output correlations of `y` (channels by samples).

    Parameters
    ----------
    y : ndarray, shape (l, N)
        The responses; each channel's mean is removed per block.
    fs_hz : float
        Sampling rate, Hz.
    block_rows : int
        i, the block rows (and columns) of the Hankel matrix: lags 1 .. 2i - 1.
    n_blocks : int
        The blocks the record is cut into for the covariance (at least 2).

    Returns
    -------
    Hankel
    """
    n_ch, n = y.shape
    lags, per = 2 * block_rows - 1, n // n_blocks
    blocks = np.empty((n_blocks, n_ch * block_rows, n_ch * block_rows))
    lag_of = np.add.outer(np.arange(block_rows), np.arange(block_rows))  # H[a, b] = R_(a+b+1)
    for k in range(n_blocks):
        yb = y[:, k * per:(k + 1) * per]
        yb = yb - yb.mean(axis=1, keepdims=True)
        r = np.stack([yb[:, j:] @ yb[:, :per - j].T / (per - j) for j in range(1, lags + 1)])
        blocks[k] = r[lag_of].transpose(0, 2, 1, 3).reshape(n_ch * block_rows, -1)
    return Hankel(fs_hz, n_ch, block_rows, blocks.mean(axis=0), blocks)


def _order_poles(u: np.ndarray, s: np.ndarray, n: int, n_ch: int, fs_hz: float):
    """The poles (Im > 0) and output shapes of the model of order `n` from the SVD (u, s)."""
    obs = u[:, :n] * np.sqrt(s[:n])
    a = np.linalg.lstsq(obs[:-n_ch], obs[n_ch:], rcond=None)[0]
    mu, psi = np.linalg.eig(a)
    keep = (mu.imag > 0) & (np.abs(mu) > 0)
    lam = np.log(mu[keep]) * fs_hz
    return lam, obs[:n_ch] @ psi[:, keep]


def diagram(h: Hankel, max_order: int, band_hz: tuple[float, float]) -> list[list[lscf.Pole]]:
    """The stabilization diagram of orders 2, 4, .., `max_order`: each order's poles in
    `band_hz` with 0 < zeta < :data:`pipeline.modal.lscf.MAX_ZETA`, coded against the order
    before as :mod:`pipeline.modal.lscf` codes its own.

    Parameters
    ----------
    h : Hankel
    max_order : int
        Highest model order (even, at most the Hankel matrix's rank).
    band_hz : (float, float)
        The band, Hz.

    Returns
    -------
    list of list of Pole
    """
    u, s, _ = np.linalg.svd(h.mean)
    out, before = [], None
    for n in range(2, max_order + 1, 2):
        lam, phi = _order_poles(u, s, n, h.n_channels, h.fs_hz)
        fn, zeta = np.abs(lam) / (2 * np.pi), -lam.real / np.abs(lam)
        ok = (fn >= band_hz[0]) & (fn <= band_hz[1]) & (zeta > 0) & (zeta < lscf.MAX_ZETA)
        fn, zeta, phi = fn[ok], zeta[ok], phi[:, ok]
        codes = lscf._stability(fn, zeta, phi, before)
        out.append([lscf.Pole(n, float(f), float(z), c, phi[:, i])
                    for i, (f, z, c) in enumerate(zip(fn, zeta, codes))])
        before = (fn, zeta, phi)
    return out


def _theta(lam: complex, shape: np.ndarray, ref: int) -> np.ndarray:
    """(fn_hz, zeta, Re, Im of the shape scaled to 1 at component `ref`)."""
    z = shape / shape[ref]
    return np.concatenate([[abs(lam) / (2 * np.pi), -lam.real / abs(lam)], z.real, z.imag])


def _nearest(u, s, order: int, h: Hankel, lam0: complex):
    lam, phi = _order_poles(u, s, order, h.n_channels, h.fs_hz)
    if lam.size == 0:
        return None
    k = int(np.argmin(np.abs(lam - lam0)))
    if abs(lam[k] - lam0) > MATCH * abs(lam0):
        return None
    return lam[k], phi[:, k]


def presence(h: Hankel, svd, order: int, lam0: complex) -> float:
    """How clearly the pole nearest `lam0` of the model of `order` is in the correlations: its
    rank-two part of the mean Hankel matrix, H_r = 2 Re(O psi_r gamma_r) (gamma_r the row of
    the modal Gamma = psi^-1 S^(1/2) V^T), has unit amplitude along itself by construction; each
    block's deviation from the mean projected on it gives that amplitude's standard error, and
    the result is 1 over it. A pole fitted to the correlations' sampling noise reads about 1
    (0.9 in a 3-DOF trial), a physical mode 10-18.

    Parameters
    ----------
    h : Hankel
    svd : (u, s, vt)
        The SVD of ``h.mean``.
    order : int
        The model order.
    lam0 : complex
        The pole, rad/s.

    Returns
    -------
    float
    """
    u, s, vt = svd
    obs = u[:, :order] * np.sqrt(s[:order])
    gamma = np.sqrt(s[:order])[:, None] * vt[:order]
    a = np.linalg.lstsq(obs[:-h.n_channels], obs[h.n_channels:], rcond=None)[0]
    mu, psi = np.linalg.eig(a)
    r = int(np.argmin(np.abs(np.log(mu) * h.fs_hz - lam0)))
    part = 2 * np.real(np.outer(obs @ psi[:, r], np.linalg.solve(psi, gamma)[r]))
    amp = np.tensordot(h.blocks - h.mean, part, axes=([1, 2], [0, 1])) / np.sum(part ** 2)
    return float(np.sqrt(h.n_blocks) / max(amp.std(ddof=1), 1e-300))


def estimates(h: Hankel, poles: list[lscf.Pole]) -> list[Estimate]:
    """Each pole of `poles` (a pole of the diagram: its order and its lambda) with the
    first-order covariance of its frequency, damping and shape over the blocks.

    Parameters
    ----------
    h : Hankel
    poles : list of Pole
        Poles of :func:`diagram`.

    Returns
    -------
    list of Estimate
        In the order of `poles`; `cov` None where a block's perturbation lost the pole.
    """
    u, s, vt = np.linalg.svd(h.mean)
    nominal = [_nearest(u, s, p.order, h, p.lam) for p in poles]
    refs = [int(np.argmax(np.abs(x[1]))) if x else 0 for x in nominal]
    grads = [[] for _ in poles]
    step = STEP if STEP else 1 / np.sqrt(h.n_blocks)
    for blk in h.blocks:
        d = blk - h.mean
        pair = [np.linalg.svd(h.mean + sign * step * d)[:2] for sign in (1, -1)]
        for i, p in enumerate(poles):
            if grads[i] is None or nominal[i] is None:
                continue
            got = [_nearest(uu, ss, p.order, h, nominal[i][0]) for uu, ss in pair]
            if None in got:
                grads[i] = None
                continue
            grads[i].append((_theta(*got[0], refs[i]) - _theta(*got[1], refs[i])) / (2 * step))
    out = []
    for p, x, r, g in zip(poles, nominal, refs, grads):
        if x is None:
            raise InputError(f"the pole at {p.fn_hz:.5g} Hz is not in the model of order "
                             f"{p.order}")
        cov = None if g is None else np.einsum("ki,kj->ij", g, g) / (h.n_blocks *
                                                                      (h.n_blocks - 1))
        out.append(Estimate(p.order, complex(x[0]), x[1] / x[1][r], cov,
                            presence(h, (u, s, vt), p.order, x[0])))
    return out
