"""Mode shapes from the global fit's residues, with 95 % intervals.

For one reference, mode r's shape is its residues over the responses, scaled so that the
largest is 1 + 0j (the scaling divides by that residue; its interval propagates through the
ratio by the delta method, with the residues' covariance across FRFs through the shared poles).
With several references (a MIMO test: each response measured against each of them, or a part of
them), mode r's residues A_il form a rank-one matrix psi_i L_l: the shape is psi over every
response, by a weighted rank-one fit of all its residues (each weighted by its variance), with
intervals from the fit repeated over draws of the residues from their joint distribution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.modal.frfset import FRFSet


@dataclass(frozen=True)
class ShapeValue:
    """One component of a mode shape: its channel, the value and 95 % intervals of its parts."""

    node: int | None
    direction: int | None
    name: str
    re: float
    im: float
    re_ci95: tuple[float, float]
    im_ci95: tuple[float, float]
    #: where the set has a geometry with this node: its position and the measured direction as
    #: a global unit vector (a local ``+X`` of a rotated node system may point along -X)
    xyz: tuple[float, float, float] | None = None
    direction_xyz: tuple[float, float, float] | None = None

    def to_dict(self) -> dict:
        """The point as ``pipeline modal --json`` lists it.

        Returns
        -------
        dict
            ``{"node", "dir", "name", "re", "im", intervals, ...}`` as ``pipeline modal --json`` lists a shape's point.
        """
        return {"node": self.node, "dir": self.direction, "name": self.name, "re": self.re,
                "im": self.im, "re_ci95": list(self.re_ci95), "im_ci95": list(self.im_ci95),
                "xyz": None if self.xyz is None else list(self.xyz),
                "direction_xyz": None if self.direction_xyz is None else
                list(self.direction_xyz)}


def _ratio_ci(num: np.ndarray, den: np.ndarray, cov_nn: np.ndarray, cov_dd: np.ndarray,
              cov_nd: np.ndarray, t95: float):
    """a / b of complex residues a (each row of `num`: Re, Im) over b (`den`), with the 2 x 2
    covariances of a, of b and between them (rows of `cov_nn`, `cov_nd`), and the 95 %
    intervals of the ratios' real and imaginary parts (delta method): (z, re_ci, im_ci), each
    of shape (n,) or (n, 2)."""
    a = num[:, 0] + 1j * num[:, 1]
    b = complex(den[0], den[1])
    z = a / b
    # dz = da / b - a db / b^2; as real 2 x 2 blocks on (Re a, Im a) and (Re b, Im b)
    d_a, d_b = 1 / b, -a / b ** 2
    j_a = np.array([[d_a.real, -d_a.imag], [d_a.imag, d_a.real]])            # (2, 2)
    j_b = np.stack([np.stack([d_b.real, -d_b.imag], -1),
                    np.stack([d_b.imag, d_b.real], -1)], -2)                  # (n, 2, 2)
    cross = j_a @ cov_nd @ np.transpose(j_b, (0, 2, 1))
    c = j_a @ cov_nn @ j_a.T + j_b @ cov_dd @ np.transpose(j_b, (0, 2, 1)) + cross + \
        np.transpose(cross, (0, 2, 1))
    se = np.sqrt(np.clip(np.diagonal(c, axis1=1, axis2=2), 0, None))
    half = t95 * se
    return (z, np.stack([z.real - half[:, 0], z.real + half[:, 0]], -1),
            np.stack([z.imag - half[:, 1], z.imag + half[:, 1]], -1))


def shape_value(geometry, ch, z: complex, re_ci, im_ci) -> ShapeValue:
    """One shape component at response channel `ch`, placed on the test's geometry where it has
    the node.

    Parameters
    ----------
    geometry : Geometry or None
        The test's nodes and lines.
    ch : Channel
        The response channel.
    z : complex
        The component.
    re_ci, im_ci : (float, float)
        The 95 % intervals of its real and imaginary parts.

    Returns
    -------
    ShapeValue
    """
    placed = (None if geometry is None or ch.node is None or ch.direction is None else
              geometry.direction(ch.node, ch.direction))
    return ShapeValue(ch.node, ch.direction, ch.name, float(z.real), float(z.imag),
                      (float(re_ci[0]), float(re_ci[1])), (float(im_ci[0]), float(im_ci[1])),
                      None if placed is None else tuple(
                          float(v) for v in geometry.xyz[geometry.index(ch.node)]),
                      None if placed is None else tuple(float(v) for v in placed))


def shape_values(fs: FRFSet, fit, r: int, rows: list[int]) -> tuple[list[ShapeValue], np.ndarray]:
    """Mode r's shape over the FRFs `rows` (one reference), scaled by its largest residue.

    Parameters
    ----------
    fs : FRFSet
        The set (its channels and geometry).
    fit : GlobalFit
        The global fit (:func:`pipeline.modal.globalfit.fit_set`).
    r : int
        The mode's index.
    rows : list of int
        The FRFs of one reference.

    Returns
    -------
    values : list of ShapeValue
        Per response, the shape's value and its intervals.
    vector : ndarray of complex
        The shape.
    """
    res = fit.theta[rows, 2 * r] + 1j * fit.theta[rows, 2 * r + 1]
    k = int(np.argmax(np.abs(res)))
    ref_row = rows[k]
    ir = slice(2 * r, 2 * r + 2)
    rows_a = np.asarray(rows)
    # the residues' covariance across FRFs comes through the shared poles (sens)
    cov_nd = fit.sens[rows_a, ir] @ fit.lam_cov @ fit.sens[ref_row, ir].T     # (n, 2, 2)
    z, re_ci, im_ci = _ratio_ci(fit.theta[rows_a, ir], fit.theta[ref_row, ir],
                                fit.theta_cov[rows_a, ir, ir], fit.theta_cov[ref_row, ir, ir],
                                cov_nd, fit.t95)
    z[k], re_ci[k], im_ci[k] = 1.0, (1.0, 1.0), (0.0, 0.0)   # the reference component, exact
    zl, rl, il = z.tolist(), re_ci.tolist(), im_ci.tolist()   # Python numbers, once
    return [shape_value(fs.geometry, fs.responses[o], zl[i], rl[i], il[i])
            for i, o in enumerate(rows)], z


#: Draws of the residues (their joint normal distribution) that give a shape combined over
#: several references its intervals (seeded: the same set gives the same intervals).
COMBINE_DRAWS, COMBINE_SEED = 400, 20261217


def _rank_one(a: np.ndarray, w: np.ndarray, psi: np.ndarray, iters: int = 50) -> np.ndarray:
    """The responses' factor psi of the weighted rank-one fit a[..., i, l] = psi_i L_l of the
    residues `a` (responses x references, any leading axes), weights `w` (0 where response i
    was not measured against reference l), by alternating least squares from `psi`."""
    for _ in range(iters):
        ref = np.sum(w * np.conj(psi)[..., :, None] * a, axis=-2) / \
            np.sum(w * np.abs(psi[..., :, None]) ** 2, axis=-2)
        psi = np.sum(w * np.conj(ref)[..., None, :] * a, axis=-1) / \
            np.sum(w * np.abs(ref[..., None, :]) ** 2, axis=-1)
    return psi


def _connected(pairs: list[tuple[int, int]], n_resp: int, n_ref: int) -> bool:
    """Whether the measured (response, reference) pairs link every response and reference (a
    rank-one fit scales references against each other only through shared responses)."""
    seen, todo = {("i", 0)}, [("i", 0)]
    while todo:
        kind, k = todo.pop()
        for i, l in pairs:
            for node in ((("l", l),) if kind == "i" and i == k else
                         (("i", i),) if kind == "l" and l == k else ()):
                if node not in seen:
                    seen.add(node)
                    todo.append(node)
    return len(seen) == n_resp + n_ref


def combined_shape(fs: FRFSet, fit, r: int, refs: dict[int, list[int]]
                    ) -> tuple[list[ShapeValue], np.ndarray] | None:
    """Mode r's shape over every response, from its residues against every reference: the
    weighted rank-one fit A_il = psi_i L_l (each residue weighted by its variance), scaled so
    that its largest component is 1 + 0j. Its intervals are the 2.5 and 97.5 percentiles of
    the same fit over :data:`COMBINE_DRAWS` draws of the residues from their joint normal
    distribution (their covariance across FRFs through the shared poles included). None where
    the references share no response to scale them against each other.

    Parameters
    ----------
    fs : FRFSet
        The set (its channels and geometry).
    fit : GlobalFit
        The global fit (:func:`pipeline.modal.globalfit.fit_set`).
    r : int
        The mode's index.
    refs : dict of int to list of int
        The FRFs of each reference.

    Returns
    -------
    (list of ShapeValue, ndarray) or None
        The shape's values over every response and the shape; None where the references
        cannot be scaled against each other.
    """
    keys = list(dict.fromkeys((c.node, c.direction, c.name) for c in fs.responses))
    chans = {(c.node, c.direction, c.name): c for c in fs.responses}
    ref_of = {o: l for l, rows in enumerate(refs.values()) for o in rows}
    rows = sorted(ref_of)
    pairs = [(keys.index((fs.responses[o].node, fs.responses[o].direction,
                          fs.responses[o].name)), ref_of[o]) for o in rows]
    n_i, n_l = len(keys), len(refs)
    if not _connected(pairs, n_i, n_l) or len(pairs) < n_i + n_l:
        return None
    ir = [2 * r, 2 * r + 1]
    est = fit.theta[rows][:, ir]                                        # (n, 2)
    sens = fit.sens[rows][:, ir, :]                                     # (n, 2, 2m)
    cov = np.einsum("oap,pq,kbq->oakb", sens, fit.lam_cov, sens)
    for j, o in enumerate(rows):
        cov[j, :, j, :] = fit.theta_cov[o][np.ix_(ir, ir)]
    cov = cov.reshape(2 * len(rows), 2 * len(rows))
    var = np.array([fit.theta_cov[o][ir[0], ir[0]] + fit.theta_cov[o][ir[1], ir[1]]
                    for o in rows])
    w = np.zeros((n_i, n_l))
    for (i, l), v in zip(pairs, var):
        w[i, l] = 1.0 / v

    def fit_of(values: np.ndarray) -> np.ndarray:               # (..., n) complex residues
        a = np.zeros(values.shape[:-1] + (n_i, n_l), dtype=complex)
        for j, (i, l) in enumerate(pairs):
            a[..., i, l] = values[..., j]
        best = int(np.argmax(np.sum(w * np.abs(a.reshape(-1, n_i, n_l)[0]), axis=0)))
        return _rank_one(a, w, a[..., :, best] + (w[:, best] == 0))

    psi = fit_of(est[:, 0] + 1j * est[:, 1])
    k = int(np.argmax(np.abs(psi)))
    psi = psi / psi[k]
    vals, vecs = np.linalg.eigh((cov + cov.T) / 2)
    root = vecs * np.sqrt(np.clip(vals, 0.0, None))
    rng = np.random.default_rng(COMBINE_SEED)
    draws = est.ravel() + rng.standard_normal((COMBINE_DRAWS, est.size)) @ root.T
    sample = fit_of(draws[:, 0::2] + 1j * draws[:, 1::2])
    sample = sample / sample[:, k:k + 1]
    lo, hi = np.percentile(sample.real, [2.5, 97.5], axis=0)
    ilo, ihi = np.percentile(sample.imag, [2.5, 97.5], axis=0)
    out = [shape_value(fs.geometry, chans[key], psi[i],
                       (lo[i], hi[i]) if i != k else (1.0, 1.0),
                       (ilo[i], ihi[i]) if i != k else (0.0, 0.0)) for i, key in enumerate(keys)]
    return out, psi
