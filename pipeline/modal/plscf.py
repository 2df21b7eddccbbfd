"""Poles of a multi-reference FRF set over model orders by the poly-reference least-squares
complex-frequency estimator (pLSCF, the estimator of PolyMAX).

Where every response is measured against every one of n_i >= 2 references, the set is the
matrix H(omega) (responses x references), modelled as a right matrix fraction
H = B(z) A(z)^-1, A(z) = sum_r z^r alpha_r with n_i x n_i real coefficients and alpha_p = I,
B_o(z) = sum_r z^r beta_(o,r) (1 x n_i) per response, z = exp(j omega dt) as in
:mod:`pipeline.modal.lscf` (Guillaume et al. 2003; Peeters et al. 2004). A polynomial order p
has n_i p poles: the roots of det A(z), the eigenvalues of A's block companion matrix. Two modes
closer than the lines resolve in one FRF are told apart where their participations over the
references differ (a rank-two residue matrix), which a common denominator cannot do.

Linearised (B_o - H_o A = 0, each response's row weighted by its median noise after each
reference's column is scaled by its own, which leaves the poles as they are), the numerators are
eliminated in closed form: M = sum_o T_o - S_o^T R^-1 S_o, whose sums over lines are block
Toeplitz in z^(k - j); as in :func:`pipeline.modal.lscf.poles`, one Cholesky factor of the
highest order's R and one running sum serve every order. A pole's shape for the diagram's MAC
is its residue in every FRF, B_o(z_k) v_k times w_k's reference component (v_k, w_k the right
and left null vectors of A(z_k)).

References
----------
P. Guillaume, P. Verboven, S. Vanlanduit, H. Van der Auweraer, B. Peeters, "A poly-reference
implementation of the least-squares complex frequency-domain estimator", IMAC XXI, 2003.
B. Peeters, H. Van der Auweraer, P. Guillaume, J. Leuridan, "The PolyMAX frequency-domain
method: a new standard for modal parameter estimation?", Shock Vib. 11 (2004) 395-409.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack, solve_triangular

from pipeline.modal.frfset import FRFSet
from pipeline.modal.lscf import RIDGE, Pole, coded, in_band, toeplitz

#: References at least, for the poly-reference estimator (one: the common-denominator LSCF).
MIN_REFERENCES = 2


@dataclass(frozen=True)
class Grid:
    """Where each FRF of a set sits in its responses x references matrix.

    Attributes
    ----------
    rows : ndarray of int, shape (n_o, n_i)
        The FRF of response o against reference a.
    transposed : bool
        Whether the matrix's references are the set's responses (a set of more references than
        responses is taken as its transpose).
    """

    rows: np.ndarray
    transposed: bool = False

    @property
    def n_i(self) -> int:
        return int(self.rows.shape[1])


def grid(fs: FRFSet) -> Grid | None:
    """The set as a full responses x references matrix, the smaller dimension as the references
    (the poles are those of H and of its transpose); None where some response lacks some
    reference, a response or reference is measured twice, or fewer than
    :data:`MIN_REFERENCES` references (or responses) take part.

    Parameters
    ----------
    fs : FRFSet
        The set.

    Returns
    -------
    Grid or None
    """
    rows = fs.matrix()
    if min(rows.shape) < MIN_REFERENCES or (rows < 0).any() or rows.size != fs.n_frf:
        return None
    return Grid(rows, False) if rows.shape[1] <= rows.shape[0] else Grid(rows.T, True)


def _sums(fs: FRFSet, g: Grid, p_max: int, dt: float):
    """The block-Toeplitz sums for m = -p_max..p_max: r(m) (n,), s(m) per response and reference
    (n_o, n_i, n) and t(m) per pair of references (n_i, n_i, n), the response rows weighted,
    the reference columns scaled; with the weights and the scales."""
    theta = np.outer(2 * np.pi * fs.freq_hz * dt, np.arange(p_max + 1))
    cos, sin = np.cos(theta), np.sin(theta)
    med = np.median(fs.sigma, axis=1)[g.rows]                          # (n_o, n_i)
    scale = 1.0 / np.median(med, axis=0)                               # each reference's
    weight = 1.0 / np.median(med * scale, axis=1) ** 2                 # each response's
    h = fs.g[g.rows] * scale[None, :, None]                            # (n_o, n_i, n_f)

    def both_signs(c, d):  # Re sum z^m x for m = -n..n from Re x cos and Im x sin
        return np.concatenate([(c + d)[..., :0:-1], c - d], axis=-1)

    r = both_signs(cos.sum(axis=0), 0.0)
    s = both_signs(h.real @ cos, h.imag @ sin) * weight[:, None, None]
    q = np.einsum("o,oaf,obf->abf", weight, np.conj(h), h)              # (n_i, n_i, n_f)
    t = both_signs(q.real @ cos, q.imag @ sin)
    return r, s, t, weight, scale


def _matrix_block(c: np.ndarray, n: int, p_max: int) -> np.ndarray:
    """The block-Toeplitz matrix [c(k - j)] with (j, a) rows and (k, b) columns, j, k = 0..n,
    of sums c (n_a, n_b, 2 p_max + 1) over m: shape ((n+1) n_a, (n+1) n_b)."""
    blocks = toeplitz(c, n, p_max)                                       # (n_a, n_b, n+1, n+1)
    n_a, n_b = c.shape[:2]
    return np.transpose(blocks, (2, 0, 3, 1)).reshape((n + 1) * n_a, (n + 1) * n_b)


def poles(fs: FRFSet, n_max: int, g: Grid | None = None) -> list[list[Pole]]:
    """The poles in the set's band at the poly-reference orders n_i p <= `n_max`, p = 1, 2, ...
    (one list per order, labelled by its pole count n_i p).

    Parameters
    ----------
    fs : FRFSet
        A set whose FRFs form a full matrix (:func:`grid`).
    n_max : int
        Highest model order (poles), as for :func:`pipeline.modal.lscf.poles`.
    g : Grid, optional
        The set's grid (:func:`grid` where not given).

    Returns
    -------
    list of list of Pole
        Per order, every pole in the band with 0 < zeta < MAX_ZETA, with its residues over the
        FRFs as its shape and its stability code against the order before.
    """
    g = g or grid(fs)
    n_i = g.n_i
    p_max = n_max // n_i
    f_hi = float(fs.freq_hz[-1])
    dt = 1.0 / (2.0 * f_hi * 1.05)  # as lscf.poles: the top line at 0.95 pi
    r, s, t, weight, scale = _sums(fs, g, p_max, dt)
    size, n_o = p_max + 1, s.shape[0]
    R = toeplitz(r, p_max, p_max)
    S = -np.stack([_matrix_block(s[o][None], p_max, p_max) for o in range(n_o)])
    T = _matrix_block(t, p_max, p_max)
    ridge = RIDGE * size * np.sqrt(fs.freq_hz.size) * np.finfo(float).eps * float(R[0, 0])
    L, info = lapack.dpotrf(R + ridge * np.eye(size), lower=1, clean=1)
    usable = size if info == 0 else info - 1
    if usable < 2:
        return []
    Y = np.zeros_like(S)                                               # (n_o, size, N)
    rhs = np.transpose(S[:, :usable], (1, 0, 2)).reshape(usable, -1)
    Y[:, :usable] = np.transpose(solve_triangular(
        L[:usable, :usable], rhs, lower=True, check_finite=False
    ).reshape(usable, n_o, -1), (1, 0, 2))
    Yw = np.transpose(Y / np.sqrt(weight)[:, None, None], (1, 0, 2))   # (rows, n_o, N)
    run = np.cumsum(np.transpose(Yw, (0, 2, 1)) @ Yw, axis=0)
    out, before = [], None
    for p in range(1, usable):
        alpha = _denominator(T, run[p], p, n_i)
        if alpha is None:
            continue
        z, shapes = _poles_of(alpha, Y[:, :p + 1, :(p + 1) * n_i], L[:p + 1, :p + 1], g,
                              scale, fs.n_frf)
        keep, fn, zeta = in_band(np.log(z) / dt, (float(fs.freq_hz[0]), f_hi))
        poles_p, before = coded(n_i * p, fn, zeta, shapes[:, keep], before)
        out.append(poles_p)
    return out


def _denominator(T: np.ndarray, run: np.ndarray, p: int, n_i: int) -> np.ndarray | None:
    """alpha ((p+1) n_i, n_i) of order p with alpha_p = I, from the reduced normal equations
    M alpha = 0 (M = T less the numerators' share, its leading block); None where singular."""
    n = (p + 1) * n_i
    M = T[:n, :n] - run[:n, :n]
    m_ridge = RIDGE * n * np.finfo(float).eps * float(np.trace(T[:n_i, :n_i]))
    k = p * n_i
    try:
        low = np.linalg.solve(M[:k, :k] + m_ridge * np.eye(k), -M[:k, k:])
    except np.linalg.LinAlgError:
        return None
    return np.vstack([low, np.eye(n_i)])


def _poles_of(alpha, Y, L, g: Grid, scale, n_frf: int):
    """The roots z of det A(z) (the block companion matrix's eigenvalues) and each one's
    residues over the FRFs, B_o(z) v times w's reference component (v, w: A(z)'s right and
    left null vectors; the references' scaling undone)."""
    n_i = g.n_i
    p = alpha.shape[0] // n_i - 1
    companion = np.zeros((p * n_i, p * n_i))
    companion[:-n_i, n_i:] = np.eye((p - 1) * n_i)
    companion[-n_i:, :] = -alpha[:-n_i].reshape(p, n_i, n_i).transpose(1, 0, 2).reshape(
        n_i, p * n_i)
    z = np.linalg.eigvals(companion).astype(complex)
    powers = z[:, None] ** np.arange(p + 1)                            # (n_z, p+1)
    a_z = np.einsum("zr,rab->zab", powers, alpha.reshape(p + 1, n_i, n_i))
    u, _, vh = np.linalg.svd(a_z)
    v, w = np.conj(vh[:, -1, :]), np.conj(u[:, :, -1])                 # A v = 0, w^T A = 0
    # numerators beta_o = -R^-1 S_o alpha = -L^-T (Y_o alpha), (n_o, p+1, n_i)
    y_alpha = Y @ alpha
    beta = -np.stack([solve_triangular(L, ya, lower=True, trans="T", check_finite=False)
                      for ya in y_alpha])
    psi = np.einsum("zr,orb,zb->oz", powers, beta, v)                  # B_o(z) v
    shapes = np.zeros((n_frf, z.size), dtype=complex)
    for o in range(g.rows.shape[0]):
        for a in range(n_i):
            shapes[g.rows[o, a]] = psi[o] * w[:, a] / scale[a]
    return z, shapes
