"""Maximum-likelihood fit of an FRF set: poles shared by every FRF, residues and residual terms
per FRF, each line weighted by its noise.

Model of FRF o (receptance-like, omega in rad/s):

.. math::  g_o(\\omega) = \\sum_r \\frac{A_{or}}{j\\omega - \\lambda_r}
           + \\frac{A_{or}^*}{j\\omega - \\lambda_r^*}
           + R_{0,o} + U_{2,o} (\\omega / \\omega_{max})^2 + R_{2,o} (\\omega_{min} / \\omega)^2

with complex residues A and residual terms R0, U2, R2 (as the single-FRF fit,
:mod:`pipeline.damping.fit`), and where a mode just outside the band leaks in, the single fit's
higher terms of that side, (j omega / omega_max)^p or (omega_min / j omega)^p for p in
:data:`pipeline.damping.fit.LEAK_POWERS` (`terms`; :func:`pipeline.modal.analysis` adds them by
a likelihood-ratio test). Given the poles the model is linear in the residues and residuals,
so they are eliminated (variable projection, Golub & Pereyra 1973, Kaufman's Jacobian) and
Levenberg-Marquardt steps move the 2 x n_modes pole parameters (sigma_r, omega_d,r) only. The
poles' covariance is the inverse of the reduced information sum_o J_o^T J_o (exactly the
Schur complement of the full Gauss-Newton information), scaled by the reduced chi-square; the
residues' covariance adds the poles' share through their sensitivity to the poles. Where the
weighted residuals are correlated from line to line beyond white noise (lag-1 over the set), the
intervals widen by the AR(1) factor and the result says so (model error): the single-FRF fit's
whiteness test (:func:`pipeline.inference.white_limit`). Lines whose window correlates their
errors (the set's settings state it: :func:`pipeline.damping.chain.error_correlation`) are
tested as many lines apart as it correlates them, and the covariances carry the correlation's
variance factor (:func:`pipeline.damping.chain.variance_factor`), as do the likelihood-ratio
tests of :mod:`pipeline.modal.analysis`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from pipeline.damping.chain import error_correlation, variance_factor
from pipeline.damping.tfmodel import residual_term
from pipeline.errors import InputError
from pipeline.inference import ar1_inflation, lag_k, lag_one, t95, white_limit
from pipeline.modal.frfset import FRFSet
from pipeline.modal.lscf import MAX_ZETA, STABLE_FREQ

#: Residual terms per FRF: complex R0, U2, R2.
N_RESIDUAL = 3


@dataclass(frozen=True)
class GlobalFit:
    """Outcome of :func:`fit_set`.

    Attributes
    ----------
    cost : float
        Sum of the squared weighted residuals (chi-square), over `dof` degrees of freedom.
    lam : ndarray of complex, shape (n_modes,)
        Poles, rad/s (negative real part, positive imaginary part).
    lam_cov : ndarray, shape (2 n_modes, 2 n_modes)
        Covariance of (sigma_1, omega_d1, sigma_2, ...), sigma = -Re lambda, (rad/s)^2, with the
        chi-square scale and the lack-of-fit widening (squared) in it.
    theta : ndarray, shape (n_frf, 2 n_modes + 6 + 2 len(terms))
        Per FRF: Re and Im of each residue, then of R0, U2, R2 and the `terms`.
    theta_cov : ndarray, shape (n_frf, 2 n_modes + 6, 2 n_modes + 6)
        Their covariance (noise and poles' share).
    sens : ndarray, shape (n_frf, 2 n_modes + 6, 2 n_modes)
        d theta / d pole parameters (the cross-FRF covariance of residues is
        ``sens[o] @ lam_cov @ sens[k].T``).
    chi2_reduced : float
    lag1 : float
        Mean correlation of the weighted residuals `lag` lines apart.
    inflate : float
        The AR(1) widening of the intervals (1 where the residuals are white).
    misfit : str
        Lack of fit, in words ('' where none).
    t95 : float
        The 97.5 % t quantile at the fit's degrees of freedom.
    iterations : int
    model : ndarray of complex, shape (n_frf, n_f)
        The fitted model on the set's lines.
    gram : ndarray, shape (n_frf, p, p)
        Re(Phi^H W^2 Phi) of each FRF's model columns Phi (unscaled), for
        :func:`added_drop`.
    lag : int
        Lines apart at which the whiteness test looks (1; the window's decorrelation lag).
    variance_factor : float
        The lines' correlation's variance factor in the covariances (1 for independent lines).
    n_outside : int
        The last `n_outside` poles lie beyond the set's lines: modes outside the band whose
        tails the lines hold, in the model and never reported as modes.
    """

    lam: np.ndarray
    lam_cov: np.ndarray
    theta: np.ndarray
    theta_cov: np.ndarray
    sens: np.ndarray
    chi2_reduced: float
    cost: float
    dof: int
    lag1: float
    inflate: float
    misfit: str
    t95: float
    iterations: int
    model: np.ndarray
    #: the higher residual terms fitted beside R0, U2 and R2: (side, power) each
    terms: tuple[tuple[str, int], ...] = ()
    gram: np.ndarray | None = None
    lag: int = 1
    variance_factor: float = 1.0
    n_outside: int = 0


def _term_columns(w: np.ndarray, terms: tuple[tuple[str, int], ...],
                  scales: tuple[float, float] | None = None) -> np.ndarray:
    """The columns of the higher residual terms on lines `w`: each term t (:func:`residual_term`)
    as t and j t (its complex coefficient's real and imaginary parts), shape (n_f, 2 len(terms));
    `scales` (w_max, w_min) are the band's, `w`'s own by default."""
    w_max, w_min = (w.max(), w.min()) if scales is None else scales
    out = np.empty((w.size, 2 * len(terms)), dtype=complex)
    for i, (side, power) in enumerate(terms):
        t = residual_term(1j * w, side, power, w_max, w_min)
        out[:, 2 * i], out[:, 2 * i + 1] = t, 1j * t
    return out


def _basis(w: np.ndarray, lam: np.ndarray, terms: tuple[tuple[str, int], ...] = (),
           scales: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The model's columns on lines `w` (n_f, 2m + 6 + 2 len(terms)) and their derivatives with
    respect to (sigma_r, omega_d,r) for each mode's two columns, shape (m, 2, n_f, 2); the
    residual terms scaled by `scales` (w_max, w_min; `w`'s own by default)."""
    jw = 1j * w[:, None]
    p = 1.0 / (jw - lam[None, :])
    q = 1.0 / (jw - np.conj(lam)[None, :])
    cols = np.empty((w.size, 2 * lam.size + 2 * (N_RESIDUAL + len(terms))), dtype=complex)
    cols[:, 0:2 * lam.size:2] = p + q
    cols[:, 1:2 * lam.size:2] = 1j * (p - q)
    w_max, w_min = (w.max(), w.min()) if scales is None else scales
    u, v = (w / w_max) ** 2, (w_min / w) ** 2
    k = 2 * lam.size
    cols[:, k], cols[:, k + 1] = 1.0, 1j
    cols[:, k + 2], cols[:, k + 3] = u, 1j * u
    cols[:, k + 4], cols[:, k + 5] = v, 1j * v
    cols[:, k + 6:] = _term_columns(w, terms, (w_max, w_min))
    p2, q2 = (p ** 2).T, (q ** 2).T                            # (m, n_f)
    d = np.empty((lam.size, 2, w.size, 2), dtype=complex)
    # d/d sigma: d lambda = -1, d lambda* = -1; d/d omega_d: d lambda = j, d lambda* = -j
    d[:, 0, :, 0] = -(p2 + q2)            # re column, sigma
    d[:, 0, :, 1] = 1j * (p2 - q2)        # re column, omega_d
    d[:, 1, :, 0] = -1j * (p2 - q2)       # im column, sigma
    d[:, 1, :, 1] = -(p2 + q2)            # im column, omega_d
    return cols, d


@dataclass(frozen=True)
class Projection:
    """The linear part of the fit at given poles (:func:`project`), weighted to unit noise.

    Attributes
    ----------
    theta : ndarray, shape (n_frf, p)
        Residues and residual terms (real and imaginary parts), p = 2 n_modes + 6.
    resid : ndarray of complex, shape (n_frf, n_f)
        Weighted residuals (g - model) / sigma.
    jtj, jtr : ndarray, shapes (2 n_modes, 2 n_modes) and (2 n_modes,)
        J^T J and J^T r of Kaufman's Jacobian J of `resid` with respect to (sigma_r,
        omega_d,r), summed over every FRF and line.
    gram : ndarray, shape (n_frf, p, p)
        A^T A of each FRF's weighted (real) basis.
    a_t_dm : ndarray, shape (n_frf, p, 2 n_modes)
        A^T of the weighted model derivative with respect to the pole parameters.
    cols : ndarray of complex, shape (n_f, p)
        The model's columns.
    """

    theta: np.ndarray
    resid: np.ndarray
    jtj: np.ndarray
    jtr: np.ndarray
    gram: np.ndarray
    a_t_dm: np.ndarray
    cols: np.ndarray

    @functools.cached_property
    def cost(self) -> float:
        """The chi-square: the sum of the squared weighted residuals (formed once).

        Returns
        -------
        float
            The chi-square.
        """
        return float(np.vdot(self.resid, self.resid).real)

    def normal(self) -> tuple[np.ndarray, np.ndarray]:
        """J^T J and J^T r of the pole parameters, summed over every FRF and line.

        Returns
        -------
        jtj : ndarray, shape (q, q)
            J^T J of the pole parameters.
        jtr : ndarray, shape (q,)
            J^T r.
        """
        return self.jtj, self.jtr


def _re_cross(w2: np.ndarray, a: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
    """Re(A^H W^2 B) of every FRF, shape (n_frf, p, q): one real matrix product over the lines
    (Re(conj(a) b) = Re a Re b + Im a Im b; the weights are real). Without `b`, A's own Gram
    matrices, from the products of the upper triangle only (they are symmetric). The products
    are formed row by row on the columns laid out as rows, contiguous in the lines."""
    ar, ai = a.real.T.copy(), a.imag.T.copy()                         # (p, n_f)
    p, n_f = ar.shape
    if b is not None:
        br, bi = b.real.T.copy(), b.imag.T.copy()
        q = br.shape[0]
        products = np.multiply(ar[:, None, :], br[None, :, :])
        products += ai[:, None, :] * bi[None, :, :]
        return (w2 @ products.reshape(p * q, n_f).T).reshape(-1, p, q)
    products = np.empty((p * (p + 1) // 2, n_f))
    k = 0
    for r in range(p):                                                # np.triu_indices' order
        rows = products[k:k + p - r]
        np.multiply(ar[r], ar[r:], out=rows)
        rows += ai[r] * ai[r:]
        k += p - r
    i, j = np.triu_indices(p)
    upper = w2 @ products.T
    out = np.empty((w2.shape[0], p, p))
    out[:, i, j] = upper
    out[:, j, i] = upper
    return out


def _re_cross_pairs(w2: np.ndarray, t: np.ndarray, s: np.ndarray | None = None) -> np.ndarray:
    """:func:`_re_cross` of pairs of columns [t, j t] against pairs [s, j s] (each pair a
    complex coefficient's real and imaginary parts, as the residual terms' columns are), from
    the pairs' generators `t` (n_f, k) and `s` (n_f, l; `t` itself where not given): shape
    (n_frf, 2k, 2l). With X + jY = sum_f w2 conj(t) s, the block of a pair of pairs is
    [[X, -Y], [Y, X]], so half of the real products :func:`_re_cross` forms give all of it
    (and of `t` against itself, only the pairs of pairs on and above the diagonal)."""
    k = t.shape[1]
    same = s is None
    s = t if same else s
    n_s = s.shape[1]
    a, b = (np.triu_indices(k) if same else
            (np.repeat(np.arange(k), n_s), np.tile(np.arange(n_s), k)))
    prod = np.conj(t[:, a]) * s[:, b]                                 # (n_f, pairs)
    xy = w2 @ np.concatenate([prod.real, prod.imag], axis=1)          # (n_frf, 2 pairs)
    x, y = xy[:, :a.size], xy[:, a.size:]
    out = np.empty((w2.shape[0], 2 * k, 2 * n_s))
    out[:, 2 * a, 2 * b] = x
    out[:, 2 * a + 1, 2 * b + 1] = x
    out[:, 2 * a, 2 * b + 1] = -y
    out[:, 2 * a + 1, 2 * b] = y
    if same:  # the blocks below the diagonal: the transposes of those above
        out[:, 2 * b, 2 * a] = x
        out[:, 2 * b + 1, 2 * a + 1] = x
        out[:, 2 * b + 1, 2 * a] = -y
        out[:, 2 * b, 2 * a + 1] = y
    return out


def _real_times(theta: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """theta @ cols.T for real `theta` (n, p) and complex `cols` (n_f, p), shape (n, n_f): one
    real product on the columns' (Re, Im) pairs (a complex array viewed as reals), half the
    work of the complex product."""
    return (theta @ np.ascontiguousarray(cols.T).view(float)).view(complex)


def line_weights(fs: FRFSet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The set's line weights W^2 = sigma^-2, W and W^2 g, formed once for every fit of the set.

    Parameters
    ----------
    fs : FRFSet
        The set (its noise `sigma` and FRFs `g`).

    Returns
    -------
    w2, w : ndarray, shape (n_frf, n_f)
        sigma^-2 and sigma^-1.
    w2g : ndarray of complex, shape (n_frf, n_f)
        W^2 g.
    """
    sw = 1.0 / fs.sigma
    w2 = sw * sw
    return w2, sw, w2 * fs.g


#: Condition number of an FRF's column-scaled Gram matrix beyond which :func:`project` solves
#: its residues by least squares on the weighted lines rather than by the normal equations
#: (which keep about 16 - log10(cond) digits). In the modal tests 20 of 309 projections were
#: beyond it, 4 beyond 1e12 (up to 1.7e17: a set's many residual terms and near poles).
GRAM_COND_MAX = 1e8


def _scaled_solve(gram: np.ndarray, norm: np.ndarray, rhs: np.ndarray,
                  ill: np.ndarray) -> np.ndarray:
    """(A^T A)^-1 `rhs` per FRF through the column-scaled Gram matrices `gram` (columns' norms
    `norm`); for the FRFs `ill` (condition above GRAM_COND_MAX) through the pseudo-inverse,
    which keeps to the columns' numerically determined span."""
    scaled = rhs / norm[:, :, None]
    out = np.empty_like(scaled)
    # the others by LU: a singular one among them (two poles the fit ran together) would make
    # the batched solve raise for all
    good = np.setdiff1d(np.arange(gram.shape[0]), ill)
    out[good] = np.linalg.solve(gram[good], scaled[good])
    for f in ill:
        out[f] = np.linalg.pinv(gram[f], rcond=1e-13) @ scaled[f]
    return out / norm[:, :, None]


def _lines_lstsq(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The real least-squares solution of the complex weighted columns `a` against the
    weighted lines `b`, their real and imaginary parts as rows."""
    return np.linalg.lstsq(np.vstack([a.real, a.imag]), np.concatenate([b.real, b.imag]),
                           rcond=None)[0]


def project(fs: FRFSet, lam: np.ndarray, w: np.ndarray,
            terms: tuple[tuple[str, int], ...] = (),
            weights: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> Projection:
    """Residues by weighted least squares given the poles, the weighted residuals and Kaufman's
    Jacobian of them with respect to the pole parameters.

    The real least-squares problem of each FRF (rows: real and imaginary parts of its weighted
    lines) is solved through its normal equations, A^T A = Re(Phi^H W^2 Phi) and
    A^T b = Re(Phi^H W^2 g), each a matrix product over the lines for the whole set, its columns
    scaled to unit norm first; an FRF whose scaled Gram matrix is still ill-conditioned
    (:data:`GRAM_COND_MAX`: nearly collinear columns) is solved by least squares on its
    weighted lines instead. The products the Jacobian needs come from the same matrix product
    (the model's columns and their derivatives side by side).

    Parameters
    ----------
    fs : FRFSet
        The set (weights from its noise).
    lam : ndarray of complex, shape (N,)
        Poles, rad/s.
    w : ndarray, shape (n,)
        Lines, rad/s.
    terms : tuple of (str, int)
        Further residual terms.
    weights : tuple of ndarray, optional
        W^2, W and W^2 g of the set's lines, each (n_frf, n_f), where the caller has them.

    Returns
    -------
    Projection
        Residues, weighted residuals, the Jacobian and the Gram matrices.
    """
    cols, d = _basis(w, lam, terms)
    w2, sw, w2g = line_weights(fs) if weights is None else weights
    m, n, p = lam.size, fs.n_frf, cols.shape[1]
    # d(model)/d(pole parameter (r, a)) = sum_j d[r, j, :, a] theta[2r + j]: every product the
    # normal equations need comes from the 4m columns e_(r, a, j) = d[r, j, :, a], per FRF. Of
    # them only 2m differ: e_(r, sigma, re) = e_(r, omega, im) = -(p^2 + q^2) and
    # e_(r, omega, re) = -e_(r, sigma, im) = j (p^2 - q^2); the products are formed with those
    # (E) and spread onto the 4m by index and sign
    E = np.empty((w.size, 2 * m), dtype=complex)
    E[:, 0::2], E[:, 1::2] = d[:, 0, :, 0].T, d[:, 0, :, 1].T
    idx = (2 * np.arange(m)[:, None] + np.array([0, 1, 1, 0])).ravel()   # e's (r, a, j) order
    sign = np.tile([1.0, -1.0, 1.0, 1.0], m)
    both = np.concatenate([cols, E], axis=1)
    products = _re_cross(w2, both)                                    # Re(both^H W^2 both)
    gram_full = products[:, :p, :p]                                   # A^T A
    c5 = (products[:, :p, p + idx] * sign).reshape(n, p, m, 2, 2)     # Re(Phi^H W^2 e)
    t7 = (products[:, p + idx[:, None], p + idx[None, :]] * np.outer(sign, sign)
          ).reshape(n, m, 2, 2, m, 2, 2)                              # Re(e^H W^2 e)
    # Re(W^2 g conj(both)) as one real product: W^2 g's lines as (Re, Im) pairs (a complex
    # array viewed as reals) against both's rows Re, Im interleaved alike
    both_ri = both.view(float).reshape(w.size, -1, 2).transpose(0, 2, 1).reshape(2 * w.size,
                                                                                -1)
    with_g = np.ascontiguousarray(w2g).view(float) @ both_ri
    atb = with_g[:, :p]                                               # Re(Phi^H W^2 g)
    u = (with_g[:, p + idx] * sign).reshape(n, m, 2, 2)               # Re(e^H W^2 g)
    norm = np.sqrt(np.einsum("fpp->fp", gram_full))                   # unit-norm columns
    gram = gram_full / (norm[:, :, None] * norm[:, None, :])
    eig = np.linalg.eigvalsh(gram)                                    # ascending, per FRF
    ill = np.flatnonzero(eig[:, -1] > GRAM_COND_MAX * np.maximum(eig[:, 0], 0.0))
    theta = _scaled_solve(gram, norm, atb[..., None], ill)[..., 0]
    for f in ill:  # least squares on the weighted lines themselves, whose condition is not squared
        theta[f] = _lines_lstsq(cols * sw[f][:, None], fs.g[f] * sw[f])
    resid = _real_times(theta, cols)                                  # the model, then
    np.subtract(fs.g, resid, out=resid)                               # (g - model) W
    resid *= sw
    th = theta[:, :2 * m].reshape(n, m, 2)                            # (n_frf, m, j)
    # A^T dm = Re(Phi^H W^2 dm) and Re(dm^H W^2 dm), per FRF
    a_t_dm = np.einsum("fpraj,frj->fpra", c5, th).reshape(n, -1, 2 * m)
    dm_dm = np.einsum("frj,frajsbk,fsk->frasb", th, t7, th).reshape(n, 2 * m, 2 * m)
    # J = -P_perp W dm (P_perp projects out each FRF's weighted columns): J^T J is
    # Re(dm^H W^2 dm) - (A^T dm)^T (A^T A)^-1 A^T dm, and J^T r = -Re(dm^H W^2 (g - model))
    # (the residual is orthogonal to the columns)
    coef = _scaled_solve(gram, norm, a_t_dm, ill)                     # (n_frf, p, 2m)
    jtj = np.sum(dm_dm - np.transpose(a_t_dm, (0, 2, 1)) @ coef, axis=0)
    dm_r = u - np.einsum("fpraj,fp->fraj", c5, theta)                 # Re(e^H W^2 (g - model))
    jtr = -np.einsum("frj,fraj->ra", th, dm_r).reshape(2 * m)
    return Projection(theta, resid, jtj, jtr, gram_full, a_t_dm, cols)


def added_drop(fs: FRFSet, lam: np.ndarray, terms: tuple[tuple[str, int], ...],
               candidates: list[tuple[tuple[str, int], ...]],
               model: np.ndarray | None = None, gram: np.ndarray | None = None,
               weights: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> list[float]:
    """The fall of the chi-square that each group of `candidates` residual terms would give if
    added to the model (poles `lam`, residual terms `terms`) with the poles held: per FRF
    b' S^-1 b, b the new columns' products with the weighted residuals, S their Gram matrix
    with the model's columns projected out. What :func:`project` with the terms added gives,
    at the cost of one matrix product of the model's and the new columns over the lines.

    Parameters
    ----------
    fs : FRFSet
        The set.
    lam : ndarray of complex
        Poles, rad/s (held).
    terms : tuple of (str, int)
        The model's residual terms.
    candidates : list of tuple of (str, int)
        Groups of terms to try.
    model : ndarray of complex, shape (n_frf, n_f), optional
        The model's least-squares fit at `lam` (:attr:`GlobalFit.model`), where known.
    gram : ndarray, shape (n_frf, p, p), optional
        The model columns' own products (:attr:`GlobalFit.gram`), where known: only the new
        columns' products are formed.
    weights : tuple of ndarray, optional
        W^2, W and W^2 g of the set's lines (:func:`line_weights`), where the caller has them.

    Returns
    -------
    list of float
        The chi-square drop of each group.
    """
    w = 2 * np.pi * fs.freq_hz
    cols, _ = _basis(w, lam, terms)
    w2, _, w2g = line_weights(fs) if weights is None else weights
    p = cols.shape[1]
    groups = [_term_columns(w, cand) for cand in candidates]
    new = np.concatenate(groups, axis=1)
    if gram is None:
        gram = _re_cross(w2, np.concatenate([cols, new], axis=1))     # (n_frf, p + q, p + q)
    else:  # the model's block is known: the cross and the new block only
        # the residual terms' columns, old and new, are pairs [t, j t]: their products come
        # from half as many real products (:func:`_re_cross_pairs`); the modes' columns are not
        q, k = new.shape[1], 2 * lam.size
        full = np.empty((fs.n_frf, p + q, p + q))
        full[:, :p, :p] = gram
        full[:, :k, p:] = _re_cross(w2, cols[:, :k], new)
        full[:, k:p, p:] = _re_cross_pairs(w2, cols[:, k::2], new[:, ::2])
        full[:, p:, :p] = np.transpose(full[:, :p, p:], (0, 2, 1))
        full[:, p:, p:] = _re_cross_pairs(w2, new[:, ::2])
        gram = full
    norm = np.sqrt(np.einsum("fpp->fp", gram))                        # unit-norm columns
    gram = gram / (norm[:, :, None] * norm[:, None, :])
    g_aa = gram[:, :p, :p]
    if model is None:
        atb = (w2g @ np.conj(cols)).real / norm[:, :p]
        theta = np.linalg.solve(g_aa, atb[..., None])[..., 0] / norm[:, :p]
        model = theta @ cols.T
    # the new columns' products with the weighted residuals, every group at once: of a pair
    # [t, j t], Re(conj(t) r) and Re(conj(j t) r) = Im(conj(t) r)
    half = (w2 * (fs.g - model)) @ np.conj(new[:, ::2])
    b_all = np.stack([half.real, half.imag], axis=-1).reshape(fs.n_frf, -1) / norm[:, p:]
    out, k = [], p
    for b_cols in groups:
        sl = slice(k, k + b_cols.shape[1])
        g_ab, b = gram[:, :p, sl], b_all[:, sl.start - p:sl.stop - p]
        schur = gram[:, sl, sl] - np.transpose(g_ab, (0, 2, 1)) @ np.linalg.solve(g_aa, g_ab)
        out.append(float(np.sum(b * np.linalg.solve(schur, b[..., None])[..., 0])))
        k = sl.stop
    return out


#: Sets of at least 2 x PREFIT_FRFS FRFs start the fit from the poles one step of it on every
#: k-th FRF gives (PREFIT_FRFS of them at least, k = n_frf // PREFIT_FRFS; :func:`_prefit`).
PREFIT_FRFS = 8


def _unit_scale(jj: np.ndarray) -> np.ndarray:
    """The pole parameters' scales that give J^T J a unit diagonal, floored at 1e-8 of the
    largest: a parameter the lines hardly see (a trial pole with no residue left) would
    otherwise overflow the scaled matrix (1 / 1e-300) and fail its least-squares solve."""
    d = np.diag(jj)
    return np.sqrt(np.maximum(d, max(1e-16 * float(d.max()), 1e-300)))


def _step(fit: Projection, lam: np.ndarray, mu: float) -> np.ndarray:
    """The poles one Levenberg-Marquardt step (damping `mu`) from `lam` reaches, given the
    projection `fit` at `lam` (the step in the poles' parameters scaled to unit diagonal)."""
    jj, grad = fit.normal()
    scale = _unit_scale(jj)
    step = -np.linalg.solve(jj / np.outer(scale, scale) + mu * np.eye(lam.size * 2),
                            grad / scale) / scale
    return lam + (-step[0::2] + 1j * step[1::2])                    # sigma = -Re lambda


def _prefit(fs: FRFSet, lam: np.ndarray, w: np.ndarray, terms: tuple[tuple[str, int], ...],
            weights: tuple, mu: float) -> np.ndarray:
    """Starting poles for the fit of the whole set `fs`: one step from `lam` of the fit of every
    k-th of its FRFs (k = n_frf // PREFIT_FRFS). The LSCF's poles start the fit where its
    bias (in damping above all) leaves them, and the first step of the whole set's fit, a
    projection of every FRF, mostly removes that bias, which the subset's step removes for a
    fraction of the cost; the whole set's fit then goes on from there to its own convergence,
    as from any start (the result is its optimum, within its convergence tolerance). A pole
    that the step moves beyond the stabilization diagram's frequency tolerance
    (:data:`pipeline.modal.lscf.STABLE_FREQ`) or to a damping ratio outside (0, MAX_ZETA) (a
    mode the subset hardly sees) keeps its start."""
    rows = slice(None, None, fs.n_frf // PREFIT_FRFS)
    try:
        moved = _step(project(fs.rows(rows), lam, w, terms, tuple(x[rows] for x in weights)),
                      lam, mu)
    except np.linalg.LinAlgError:  # a subset whose columns are singular: the start as given
        return lam
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = -moved.real / np.abs(moved)
    keep = ((np.abs(np.abs(moved) - np.abs(lam)) <= STABLE_FREQ * np.abs(lam)) &
            (moved.imag > 0) & (zeta > 0) & (zeta < MAX_ZETA))
    return np.where(keep, moved, lam)


def _levenberg_marquardt(fs, lam, w, terms, weights, mu: float, max_iter: int):
    """The poles refined by Levenberg-Marquardt steps on the projected cost, until the
    Gauss-Newton step's predicted decrease is far below one unit of the chi-square (the
    residuals are weighted to unit variance) or no step lowers it: (poles, projection, cost,
    iterations)."""
    fit = project(fs, lam, w, terms, weights)
    cost = fit.cost
    it = 0
    for it in range(1, max_iter + 1):
        jj, grad = fit.normal()
        scale = _unit_scale(jj)
        if grad / scale @ np.linalg.lstsq(jj / np.outer(scale, scale), grad / scale,
                                          rcond=None)[0] < 1e-8 * max(cost, 1.0):
            break
        improved = done = False
        for _ in range(12):
            trial = _step(fit, lam, mu)
            if np.any(trial.real >= 0) or np.any(trial.imag <= 0):
                mu *= 10
                continue
            t_fit = project(fs, trial, w, terms, weights)
            if t_fit.cost < cost:
                done = cost - t_fit.cost <= 1e-12 * cost
                lam, fit, cost = trial, t_fit, t_fit.cost
                mu, improved = max(mu / 10, 1e-12), True
                break
            mu *= 10
        if not improved or done:
            break
    return lam, fit, cost, it


def _check_poles(fs, lam, w, n_outside: int = 0) -> None:
    """Refuse a fitted pole outside the band (but the last `n_outside`, which must stay
    beyond it) or damped beyond the diagram's own bound on a physical candidate (MAX_ZETA)."""
    for k, pole in enumerate(lam):
        if (w[0] <= abs(pole) <= w[-1]) == (k >= lam.size - n_outside):
            where = "came into" if k >= lam.size - n_outside else "left"
            raise InputError(f"the fitted pole {abs(pole) / (2 * np.pi):.5g} Hz {where} the band "
                             f"{fs.freq_hz[0]:g}..{fs.freq_hz[-1]:g} Hz: the set does not support "
                             "that mode")
        zeta = -pole.real / abs(pole)
        if zeta >= MAX_ZETA:
            raise InputError(f"the fitted pole at {abs(pole) / (2 * np.pi):.5g} Hz has a "
                             f"damping ratio of {zeta:.3g}, beyond {MAX_ZETA:g}: a pole that "
                             "shapes the background, not a mode the set supports")


def fit_set(fs: FRFSet, lam0: np.ndarray, *, max_iter: int = 60,
            terms: tuple[tuple[str, int], ...] = (),
            weights: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
            n_outside: int = 0) -> GlobalFit:
    """The maximum-likelihood poles, residues and residual terms of the set `fs` from the
    starting poles `lam0` (rad/s; one per mode), with the higher residual terms `terms`
    ((side, power) each) beside R0, U2 and R2.

    Parameters
    ----------
    fs : FRFSet
        The FRF set.
    lam0 : ndarray of complex, shape (N,)
        Starting poles, rad/s.
    max_iter : int
        Most Gauss-Newton iterations.
    terms : tuple of (str, int)
        Higher residual terms beside R0, U2 and R2.
    weights : tuple of ndarray, optional
        W^2, W and W^2 g of the set's lines (:func:`line_weights`), where the caller has them.
    n_outside : int
        The last `n_outside` starting poles are modes beyond the lines (their tails fitted):
        they must stay there.

    Returns
    -------
    GlobalFit
        Poles with covariance, residues, residual terms and their sensitivities.

    Raises
    ------
    InputError
        Where too few lines remain for the parameters, or a pole leaves the band, turns
        unstable or damped beyond :data:`pipeline.modal.lscf.MAX_ZETA` (the start was not a
        mode the set supports).
    """
    w = 2 * np.pi * fs.freq_hz
    lam = np.asarray(lam0, dtype=complex).copy()
    m = lam.size
    n_par = fs.n_frf * (2 * m + 2 * (N_RESIDUAL + len(terms))) + 2 * m
    dof = 2 * fs.g.size - n_par
    if dof < 10:
        raise InputError(f"{fs.freq_hz.size} lines x {fs.n_frf} FRFs are too few for {m} mode(s) "
                         "with residues and residual terms per FRF")
    weights = line_weights(fs) if weights is None else weights
    mu = 1e-3
    if fs.n_frf >= 2 * PREFIT_FRFS:
        lam = _prefit(fs, lam, w, terms, weights, mu)
    lam, fit, cost, it = _levenberg_marquardt(fs, lam, w, terms, weights, mu, max_iter)
    _check_poles(fs, lam, w, n_outside)
    chi2 = cost / dof
    n_f = w.size
    lag, vif = int(error_correlation(fs.settings).size), variance_factor(fs.settings)
    rho = float(np.mean([lag_one(x) if lag == 1 else lag_k(x, lag) for x in fit.resid]))
    inflate, misfit = 1.0, ""
    limit = white_limit(fs.n_frf * n_f)  # the single-FRF fit's whiteness test, over the set
    if rho > limit:
        inflate = ar1_inflation(rho, cap=0.95)
        misfit = (f"lack of fit: the weighted residuals are correlated from line to line (lag-"
                  f"{lag} {rho:.2f} over the set, white noise stays below {limit:.3f}): a mode or "
                  f"structure the model misses; intervals widened x{inflate:.2f}")
    info, _ = fit.normal()
    scale = chi2 * vif * inflate ** 2
    try:
        lam_cov = np.linalg.inv(info) * scale
        ata_inv = np.linalg.inv(fit.gram)                             # (n_frf, p, p)
    except np.linalg.LinAlgError:
        raise InputError("the fitted poles at " + ", ".join(
            f"{f:.5g} Hz" for f in np.abs(lam) / (2 * np.pi)) + " leave the model's columns "
            "dependent (two poles run together): the set does not determine them") from None
    # d theta / d p = -(A^T A)^-1 A^T dm (A weighted, dm the model derivative)
    sens = -ata_inv @ fit.a_t_dm
    theta_cov = ata_inv * scale + sens @ lam_cov @ np.transpose(sens, (0, 2, 1))
    return GlobalFit(lam=lam, lam_cov=lam_cov, theta=fit.theta, theta_cov=theta_cov, sens=sens,
                     chi2_reduced=chi2, cost=cost, dof=int(dof), lag1=rho, inflate=inflate,
                     misfit=misfit, t95=t95(dof), iterations=it,
                     model=_real_times(fit.theta, fit.cols), terms=tuple(terms), gram=fit.gram,
                     lag=lag, variance_factor=vif, n_outside=n_outside)


def natural(lam: complex, cov: np.ndarray) -> tuple[float, float, float, float]:
    """f_n (Hz), zeta and their standard errors from a pole and the 2 x 2 covariance of
    (sigma, omega_d).

    Parameters
    ----------
    lam : complex
        A pole, rad/s.
    cov : ndarray, shape (2, 2)
        Covariance of (sigma, omega_d).

    Returns
    -------
    fn_hz : float
    zeta : float
    se_fn_hz : float
    se_zeta : float
    """
    s, wd = -lam.real, lam.imag
    wn = float(np.hypot(s, wd))
    j_wn = np.array([s / wn, wd / wn])
    j_z = np.array([wd ** 2 / wn ** 3, -s * wd / wn ** 3])
    se_wn = float(np.sqrt(max(j_wn @ cov @ j_wn, 0.0)))
    se_z = float(np.sqrt(max(j_z @ cov @ j_z, 0.0)))
    return wn / (2 * np.pi), s / wn, se_wn / (2 * np.pi), se_z


def model_columns(freq_hz: np.ndarray, lam: np.ndarray, terms: tuple[tuple[str, int], ...],
                  scales: tuple[float, float]) -> np.ndarray:
    """The fit's model columns at any frequencies, its residual terms on the band's scales:
    ``theta @ columns.T`` (real theta of :class:`GlobalFit`) is the model there.

    Parameters
    ----------
    freq_hz : ndarray
        Frequencies, Hz.
    lam : ndarray of complex
        Poles, rad/s.
    terms : tuple of (str, int)
        The higher residual terms.
    scales : (float, float)
        The band's highest and lowest line, rad/s.

    Returns
    -------
    ndarray of complex, shape (freq_hz.size, p)
        The columns.
    """
    return _basis(2 * np.pi * np.asarray(freq_hz, dtype=float), np.asarray(lam), terms, scales)[0]


def model_at(theta: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The model ``theta @ cols.T`` of every FRF on the columns' lines (:func:`model_columns`).

    Parameters
    ----------
    theta : ndarray, shape (n_frf, p)
        Residues and residual terms (:attr:`GlobalFit.theta`).
    cols : ndarray of complex, shape (n_f, p)
        The columns.

    Returns
    -------
    ndarray of complex, shape (n_frf, n_f)
    """
    return _real_times(theta, cols)


@dataclass(frozen=True)
class SetModel:
    """A fitted set's model in a form that can be written and evaluated anywhere: the poles
    (those beyond the band too), the residual terms, the band's scales and each FRF's linear
    parameters (:attr:`GlobalFit.theta`), and the power of j omega of the records' form.

    Attributes
    ----------
    lam : ndarray of complex, shape (n_poles,)
        Poles, rad/s.
    terms : tuple of (str, int)
        The higher residual terms.
    scales_rad_s : (float, float)
        The band's highest and lowest line, rad/s.
    theta : ndarray, shape (n_frf, p)
        Residues and residual terms per FRF.
    order : int
        The records' form: receptance-like model times (j omega)^order.
    """

    lam: np.ndarray
    terms: tuple[tuple[str, int], ...]
    scales_rad_s: tuple[float, float]
    theta: np.ndarray
    order: int

    @classmethod
    def of(cls, fit: GlobalFit, fs: FRFSet) -> "SetModel":
        """The model of `fit` on the set `fs` it was fitted to.

        Parameters
        ----------
        fit : GlobalFit
            The fit.
        fs : FRFSet
            Its set (its lines give the scales, its form the order).

        Returns
        -------
        SetModel
        """
        w = 2 * np.pi * fs.freq_hz
        return cls(np.asarray(fit.lam), tuple(fit.terms), (float(w.max()), float(w.min())),
                   np.asarray(fit.theta), int(fs.order))

    def synthesize(self, freq_hz: np.ndarray) -> np.ndarray:
        """Each FRF's model at `freq_hz` (Hz), in the records' form.

        Parameters
        ----------
        freq_hz : ndarray, shape (n_f,)
            Frequencies, Hz (above 0).

        Returns
        -------
        ndarray of complex, shape (n_frf, n_f)
        """
        f = np.asarray(freq_hz, dtype=float)
        cols = model_columns(f, self.lam, self.terms, self.scales_rad_s)
        return model_at(self.theta, cols) * (2j * np.pi * f) ** self.order

    def to_dict(self) -> dict:
        """The model as ``pipeline modal --json`` writes it.

        Returns
        -------
        dict
            ``poles_rad_s`` ([re, im] each), ``terms``, ``scales_rad_s``, ``theta``, ``order``.
        """
        return {"poles_rad_s": [[float(z.real), float(z.imag)] for z in self.lam],
                "terms": [list(t) for t in self.terms], "scales_rad_s": list(self.scales_rad_s),
                "theta": self.theta.tolist(), "order": self.order}

    @classmethod
    def from_dict(cls, d: dict) -> "SetModel":
        """The model of :meth:`to_dict`'s `d`.

        Parameters
        ----------
        d : dict
            A :meth:`to_dict` object.

        Returns
        -------
        SetModel
        """
        lam = np.array([complex(re, im) for re, im in d["poles_rad_s"]])
        return cls(lam, tuple((str(s), int(p)) for s, p in d["terms"]),
                   (float(d["scales_rad_s"][0]), float(d["scales_rad_s"][1])),
                   np.asarray(d["theta"], dtype=float), int(d["order"]))
