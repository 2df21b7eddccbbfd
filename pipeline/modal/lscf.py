"""Poles of an FRF set over model orders (the stabilization diagram) by the least-squares
complex-frequency estimator, and the automatic selection of the physical ones.

LSCF (Guillaume et al. 2003): every FRF is a ratio N_o(z) / D(z) of polynomials in
z = exp(j omega dt), dt = 1 / (2 x 1.05 f_max) (the band's top line at 0.95 pi, short of
z = -1, where a pole and its conjugate coincide), with real coefficients and one denominator common to
the set. Linearised (D H_o - N_o = 0, each FRF weighted by its median noise), the numerators are
eliminated in closed form, which leaves the reduced normal equations M a = 0 for the denominator
(a_n = 1). The sums over lines are Toeplitz in z^(k - j), so one pass over the lines serves
every order up to the highest; the roots of D are the poles, lambda = ln(z) / dt.

Selection: a pole is stable at order n where a pole of order n - 2 lies within 1 % in frequency,
10 % in damping and MAC >= 0.98 in its shape (the residues of the numerators; STABLE_FREQ,
STABLE_ZETA, STABLE_MAC). Stable poles are
clustered across orders (hierarchical, single linkage, distance |df| / f + |dzeta| / zeta / 10
+ (1 - MAC), cut at 0.05; Magalhães et al. 2009, Neu et al. 2017); a cluster holding poles of at
least 40 % of the orders (CLUSTER_SHARE) is a physical mode, and its member nearest the cluster's median starts the
global fit.

References
----------
P. Guillaume, P. Verboven, S. Vanlanduit, H. Van der Auweraer, B. Peeters, "A poly-reference
implementation of the least-squares complex frequency-domain estimator", IMAC XXI, 2003.
F. Magalhães, Á. Cunha, E. Caetano, "Online automatic identification of the modal parameters of
a long span arch bridge", Mech. Syst. Signal Process. 23 (2009) 316-329.
E. Neu et al., "Fully automated operational modal analysis using multi-stage clustering", Mech.
Syst. Signal Process. 84 (2017) 308-323.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.errors import InputError
from pipeline.modal.frfset import FRFSet
from pipeline.modal.shapes import mac, mac_matrix

#: Stability tolerances between consecutive orders: frequency, damping (relative), shape MAC.
STABLE_FREQ, STABLE_ZETA, STABLE_MAC = 0.01, 0.10, 0.98
#: Poles with a damping ratio outside (0, MAX_ZETA) are not physical candidates.
MAX_ZETA = 0.2
#: Clustering cut and the share of the orders a cluster must hold poles of.
CLUSTER_CUT, CLUSTER_SHARE = 0.05, 0.4
#: The ridge added to the lines' Gram matrix R and to the reduced normal matrix, in units of
#: their rounding (:func:`poles`).
RIDGE = 10.0


@dataclass(frozen=True)
class Pole:
    """One pole of one model order: frequency (Hz), damping ratio, its stability code (``o`` new,
    ``f`` frequency, ``d`` frequency and damping, ``s`` also the shape) and its LSCF shape."""

    order: int
    fn_hz: float
    zeta: float
    code: str
    shape: np.ndarray

    @property
    def lam(self) -> complex:
        wn = 2 * np.pi * self.fn_hz
        return complex(-self.zeta * wn, wn * np.sqrt(1 - self.zeta ** 2))


@dataclass(frozen=True)
class Cluster:
    """The stable poles of one physical mode across orders, and the one that starts the fit."""

    fn_hz: float
    zeta: float
    n_poles: int
    orders: tuple[int, ...]
    start: Pole


def _toeplitz_sums(fs: FRFSet, n_max: int, dt: float):
    """Re sum_f z^m (r), Re sum_f g_o z^m (s) and Re sum_o sum_f |g_o|^2 z^m (t) for
    m = -n..n, the FRFs weighted by their median noise (only the real parts enter the normal
    equations): with z^m = cos(m w dt) + j sin(m w dt), Re(g z^(+-m)) = Re g cos -+ Im g sin,
    two real matrix products over the lines for all m."""
    theta = np.outer(2 * np.pi * fs.freq_hz * dt, np.arange(n_max + 1))   # (n_f, n + 1)
    cos, sin = np.cos(theta), np.sin(theta)
    weight = 1.0 / _row_medians(fs.sigma) ** 2                 # (n_frf,)

    def both_signs(c: np.ndarray, d: np.ndarray) -> np.ndarray:  # m = -n..-1 from +m
        return np.concatenate([(c + d)[..., :0:-1], c - d], axis=-1)

    r = both_signs(cos.sum(axis=0), 0.0)
    s = both_signs(fs.g.real @ cos, fs.g.imag @ sin) * weight[:, None]
    t = both_signs((np.abs(fs.g) ** 2 * weight[:, None]).sum(axis=0) @ cos, 0.0)
    return r, s, t, weight


def _row_medians(x: np.ndarray) -> np.ndarray:
    """``np.median(x, axis=1)``, from a sort of the rows (numpy's vectorised sort is faster than
    the selection ``np.median`` runs, on rows of thousands of lines)."""
    n = x.shape[1]
    srt = np.sort(x, axis=1)
    return srt[:, n // 2] if n % 2 else (srt[:, n // 2 - 1] + srt[:, n // 2]) / 2


def toeplitz(c: np.ndarray, n: int, n_max: int) -> np.ndarray:
    """The (n+1) x (n+1) Toeplitz block [c(k - j)] of sums over m = -n_max..n_max.

    Parameters
    ----------
    c : ndarray, shape (..., 2 n_max + 1)
        The sums, m = -n_max..n_max along the last axis.
    n : int
        The block's order (n <= n_max).
    n_max : int
        The highest order the sums hold.

    Returns
    -------
    ndarray, shape (..., n + 1, n + 1)
        Element [j, k] is c(k - j).
    """
    j = np.arange(n + 1)
    return c[..., (j[None, :] - j[:, None]) + n_max]


def poles(fs: FRFSet, n_max: int) -> list[list[Pole]]:
    """The poles in the set's band at every even order 2..`n_max` (one list per order).

    Every order's normal equations are the leading blocks of the highest order's, so one
    Cholesky factor R = L L^T of the highest order's serves all (the leading block of L is the
    factor of the leading block of R), as does one triangular solve Y_o = L^-1 S_o: the reduced
    matrix of order n, sum_o T_o - S_o^T R^-1 S_o / w_o, is the leading block of
    sum_o T_o - sum_(i <= n) y_i^T y_i / w_o (y_i the rows of Y_o), a running sum over the
    rows. R and the reduced matrix get a ridge just above the rounding of their sums
    (:data:`RIDGE`); orders beyond a leading block of R that is still not numerically positive
    definite are left out.

    Parameters
    ----------
    fs : FRFSet
        The set.
    n_max : int
        Highest (even) model order.

    Returns
    -------
    list of list of Pole
        Per order, every pole in the band with 0 < zeta < MAX_ZETA (Hz, zeta, its shape over
        the FRFs) and its stability code against the order before; the stable ones are
        chosen by :func:`select`.
    """
    from scipy.linalg import lapack, solve_triangular

    f_hi = float(fs.freq_hz[-1])
    dt = 1.0 / (2.0 * f_hi * 1.05)  # the top line at 0.95 pi: its poles apart from their conjugates
    r, s, t, weight = _toeplitz_sums(fs, n_max, dt)
    R = toeplitz(r, n_max, n_max)
    S = -toeplitz(s, n_max, n_max)                               # (n_frf, n+1, n+1)
    T = toeplitz(t, n_max, n_max)
    # R's entries are sums of n_f terms of unit modulus, exact to about sqrt(n_f) eps of its
    # diagonal; its eigenvalues below that (a band covering a short arc of the unit circle, at
    # high orders) are rounding, which an LU solve meets as noise and a Cholesky factor as a
    # lost definiteness: a ridge RIDGE x size x sqrt(n_f) eps x diagonal, above the rounding,
    # keeps R factorable and leaves every resolved direction as it was
    size = n_max + 1
    ridge = RIDGE * size * np.sqrt(fs.freq_hz.size) * np.finfo(float).eps * float(R[0, 0])
    L, info = lapack.dpotrf(R + ridge * np.eye(size), lower=1, clean=1)
    usable = size if info == 0 else info - 1                   # leading blocks L holds
    n_frf = S.shape[0]
    Y = np.zeros_like(S)                                       # (n_frf, rows, cols)
    if usable:
        rhs = np.transpose(S[:, :usable], (1, 0, 2)).reshape(usable, n_frf * size)
        Y[:, :usable] = np.transpose(solve_triangular(
            L[:usable, :usable], rhs, lower=True, check_finite=False
        ).reshape(usable, n_frf, size), (1, 0, 2))
    # the rows' products y_i^T y_i / w_o summed over the FRFs, then run over the rows
    Yw = np.transpose(Y / np.sqrt(weight)[:, None, None], (1, 0, 2))    # (rows, n_frf, cols)
    run = np.cumsum(np.transpose(Yw, (0, 2, 1)) @ Yw, axis=0)          # (rows, cols, cols)
    denominators = _denominators(T, run, n_max, usable)
    # Y_o a of every FRF and order in one product over Y's rows (each a padded with zeros to
    # the highest order's columns): (n_frf x rows, cols) @ (cols, orders)
    padded = np.zeros((size, len(denominators)))
    for k, (n, a) in enumerate(denominators):
        padded[:n + 1, k] = a
    y_a = (Y.reshape(n_frf * size, size) @ padded).reshape(n_frf, size, -1)
    out: list[list[Pole]] = []
    before = None                                              # the order before's poles
    for k, (n, a) in enumerate(denominators):
        z = _roots(a)
        lam = np.log(z.astype(complex)) / dt
        # numerators beta_o = -R^-1 S_o a = -L^-T (Y_o a)
        beta = -solve_triangular(L[:n + 1, :n + 1], y_a[:, :n + 1, k].T, lower=True,
                                 trans="T", check_finite=False).T      # (n_frf, n+1)
        poles_n, before = _order_poles(n, z, lam, beta, (float(fs.freq_hz[0]), f_hi), before)
        out.append(poles_n)
    return out


def _denominators(T, run, n_max: int, usable: int) -> list:
    """(order, denominator coefficients with a_n = 1) of every even order the reduced normal
    equations M a = 0 solve, M = T less the numerators' share (its leading block)."""
    denominators = []
    for n in range(2, min(n_max, usable - 1) + 1, 2):
        M = T[:n + 1, :n + 1] - run[n, :n + 1, :n + 1]
        # M is T less the numerators' share, which cancels most of it, so M carries the
        # rounding of T (whose diagonal is t_0): the same ridge, just above that rounding, keeps
        # a short arc's nearly singular M solvable
        m_ridge = RIDGE * (n + 1) * np.finfo(float).eps * float(T[0, 0])
        try:
            a = np.append(np.linalg.solve(M[:n, :n] + m_ridge * np.eye(n), -M[:n, n]), 1.0)
        except np.linalg.LinAlgError:
            continue
        denominators.append((n, a))
    return denominators


def _order_poles(n: int, z, lam, beta, band_hz, before):
    """The poles of order `n` in the band with 0 < zeta < MAX_ZETA, each with its shape (the
    numerators at its z) and its stability code against the order `before`: (poles, this
    order's (fn, zeta, shapes) for the next)."""
    keep, fn, zeta = in_band(lam, band_hz)
    shapes = beta @ (z[keep, None] ** np.arange(n + 1)).T    # N_o(z_p), up to scale
    return coded(n, fn, zeta, shapes, before)


def in_band(lam: np.ndarray, band_hz) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which of the poles lie in the band with 0 < zeta < MAX_ZETA and positive imaginary part.

    Parameters
    ----------
    lam : ndarray of complex
        Poles, rad/s.
    band_hz : (float, float)
        The band, Hz.

    Returns
    -------
    keep : ndarray of int
        Their indices.
    fn_hz, zeta : ndarray
        Their frequencies (Hz) and damping ratios.
    """
    wn = np.abs(lam)
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = -lam.real / wn
    fn = wn / (2 * np.pi)
    keep = np.flatnonzero((lam.imag > 0) & (wn != 0) & (zeta > 0) & (zeta < MAX_ZETA) &
                          (band_hz[0] <= fn) & (fn <= band_hz[1]))
    return keep, fn[keep], zeta[keep]


def coded(n: int, fn: np.ndarray, zeta: np.ndarray, shapes: np.ndarray, before):
    """The poles of one order with their stability codes against the order before.

    Parameters
    ----------
    n : int
        The order (its label in the diagram).
    fn, zeta : ndarray
        The poles' frequencies (Hz) and damping ratios.
    shapes : ndarray of complex, shape (n_frf, n_poles)
        Their shapes over the FRFs.
    before : tuple or None
        The order before's (fn, zeta, shapes); None for the first.

    Returns
    -------
    poles : list of Pole
        The order's poles.
    this : tuple
        This order's (fn, zeta, shapes), for the next.
    """
    codes = _stability(fn, zeta, shapes, before)
    return ([Pole(n, float(fn[i]), float(zeta[i]), codes[i], shapes[:, i])
             for i in range(fn.size)], (fn, zeta, shapes))


def _roots(a: np.ndarray) -> np.ndarray:
    """The roots of the monic polynomial sum_k a_k z^k (`a` ascending, a_n = 1): the
    eigenvalues of its companion matrix, as ``np.roots(a[::-1])`` computes them (the same
    LAPACK call, without its checks; a zero constant term, whose root ``np.roots`` takes out,
    goes to it)."""
    from scipy.linalg import lapack

    if a[0] == 0:
        return np.roots(a[::-1])
    n = a.size - 1
    companion = np.diag(np.ones(n - 1), -1)
    companion[0, :] = -a[-2::-1]
    wr, wi, _, _, info = lapack.dgeev(companion, compute_vl=0, compute_vr=0, overwrite_a=1)
    if info != 0:
        return np.roots(a[::-1])
    return wr + 1j * wi


def _stability(fn: np.ndarray, zeta: np.ndarray, shapes: np.ndarray,
               before: tuple[np.ndarray, np.ndarray, np.ndarray] | None) -> list[str]:
    """The stability codes of one order's poles (frequencies `fn`, damping ratios `zeta`,
    shapes the columns of `shapes`) against the nearest in frequency of the order `before`
    (its fn, zeta and shapes; None for the first order, whose poles are all new)."""
    if before is None or before[0].size == 0:
        return ["o"] * fn.size
    f_before, z_before, s_before = before
    order = np.argsort(f_before, kind="stable")
    f_sorted = f_before[order]
    # the nearest of the sorted frequencies (a tie, which distinct poles do not make, goes to
    # the lower)
    k = np.searchsorted(f_sorted, fn)
    lo, hi = np.clip(k - 1, 0, f_sorted.size - 1), np.clip(k, 0, f_sorted.size - 1)
    near = np.where(np.abs(f_sorted[hi] - fn) < np.abs(f_sorted[lo] - fn), hi, lo)
    q = order[near]
    freq_ok = np.abs(f_before[q] - fn) <= STABLE_FREQ * fn
    damp_ok = freq_ok & (np.abs(z_before[q] - zeta) <= STABLE_ZETA * zeta)
    codes = np.where(damp_ok, "d", np.where(freq_ok, "f", "o")).tolist()
    for i in np.flatnonzero(damp_ok):
        if mac(s_before[:, q[i]], shapes[:, i]) >= STABLE_MAC:
            codes[i] = "s"
    return codes


def _resolved_only(stable: list, resolved_hz) -> tuple[list, str]:
    """The stable poles inside `resolved_hz` (all where it is None), and what was left out."""
    if resolved_hz is None:
        return stable, ""
    outside = [p for p in stable if not resolved_hz[0] <= p.fn_hz <= resolved_hz[1]]
    inside = [p for p in stable if resolved_hz[0] <= p.fn_hz <= resolved_hz[1]]
    if not outside:
        return inside, ""
    lo, hi = min(p.fn_hz for p in outside), max(p.fn_hz for p in outside)
    at = f"{lo:.5g} Hz" if f"{lo:.5g}" == f"{hi:.5g}" else f"{lo:.5g}..{hi:.5g} Hz"
    return inside, (f"; {len(outside)} stable pole(s) at {at} left out: within {EDGE_LINES} "
                    "lines of the band's ends, where the lines do not resolve a mode")


def _clusters(stable: list) -> list:
    """The stable poles clustered across orders (single linkage on |df| / f + |dzeta| / zeta /
    10 + (1 - MAC), cut at CLUSTER_CUT), the clusters with poles at the most orders first; each
    starts from its member nearest its median."""
    from scipy.cluster.hierarchy import fcluster, linkage

    if len(stable) == 1:
        groups = np.array([1])
    else:
        fn = np.array([p.fn_hz for p in stable])
        zeta = np.array([p.zeta for p in stable])
        i, j = np.triu_indices(len(stable), 1)                 # scipy's condensed order
        d = (np.abs(fn[i] - fn[j]) / np.maximum(fn[i], fn[j]) +
             0.1 * np.abs(zeta[i] - zeta[j]) / np.maximum(zeta[i], zeta[j]) +
             (1 - mac_matrix([p.shape for p in stable])[i, j]))
        groups = fcluster(linkage(d, method="single"), CLUSTER_CUT, criterion="distance")
    clusters = []
    for g in np.unique(groups):
        members = [p for p, k in zip(stable, groups) if k == g]
        orders = tuple(sorted({p.order for p in members}))
        fn = float(np.median([p.fn_hz for p in members]))
        zeta = float(np.median([p.zeta for p in members]))
        start = min(members, key=lambda p: abs(p.fn_hz - fn) / fn + abs(p.zeta - zeta) / zeta)
        clusters.append(Cluster(fn, zeta, len(members), orders, start))
    clusters.sort(key=lambda c: -len(c.orders))
    return clusters


def select(diagram: list[list[Pole]], n_modes: int | None = None,
           resolved_hz: tuple[float, float] | None = None
           ) -> tuple[list[Cluster], str, list[Cluster]]:
    """The physical modes of a stabilization diagram (lowest frequency first), the evidence in
    one sentence, and the other clusters (most poles first: candidates the global fit may add).

    With `n_modes`, the `n_modes` clusters with the most poles; without, every cluster holding
    poles of at least :data:`CLUSTER_SHARE` of the orders, or where none does, the one with the
    most if it has :data:`FALLBACK_ORDERS` (the global fit's likelihood-ratio test then takes
    the others). Stable poles outside `resolved_hz`
    are no mode's: a pole at the band's first or last lines has its peak and one flank outside
    the lines (a free-free test's rigid-body mode below the first line looks like one), and
    the evidence says they were left out.

    Parameters
    ----------
    diagram : list of list of Pole
        The stabilization diagram (:func:`poles`).
    n_modes : int, optional
        The number of modes.
    resolved_hz : (float, float), optional
        The frequencies the lines resolve, Hz (:func:`resolved`).

    Returns
    -------
    chosen : list of Cluster
        The modes.
    evidence : str
        Why.
    others : list of Cluster
        The other clusters.

    Raises
    ------
    InputError
        Where no (or fewer than `n_modes`) clusters of stable poles exist.
    """
    stable = [p for order in diagram for p in order if p.code == "s"]
    n_orders = len(diagram)
    stable, edge = _resolved_only(stable, resolved_hz)
    if not stable:
        raise InputError(f"no pole is stable in frequency, damping and shape over the "
                         f"{n_orders} model orders: the band holds no mode the set resolves")
    clusters = _clusters(stable)
    if n_modes is None:
        chosen = [c for c in clusters if len(c.orders) >= CLUSTER_SHARE * n_orders]
        rule = f"clusters with stable poles at >= {CLUSTER_SHARE:.0%} of the {n_orders} orders"
        if not chosen and len(clusters[0].orders) >= FALLBACK_ORDERS:
            # a close pair splits the orders between its two columns (7 and 6 of 20 for one
            # 0.67 % apart at MPC 0.3-0.5): the steadiest column starts the global fit, whose
            # likelihood-ratio test then decides on the others
            chosen = clusters[:1]
            rule = (f"no cluster with stable poles at >= {CLUSTER_SHARE:.0%} of the {n_orders} "
                    f"orders: the one with the most ({len(chosen[0].orders)}) starts the fit")
    else:
        chosen = clusters[:n_modes]
        rule = f"the {n_modes} clusters with the most stable poles (--modes)"
    if not chosen or (n_modes is not None and len(chosen) < n_modes):
        raise InputError(f"{len(chosen)} cluster(s) of stable poles found, "
                         f"{n_modes or 'at least one'} needed ({len(clusters)} in all, at "
                         + ", ".join(f"{c.fn_hz:.5g} Hz ({len(c.orders)} orders)"
                                     for c in clusters[:6]) + ")")
    chosen.sort(key=lambda c: c.fn_hz)
    others = [c for c in clusters if c not in chosen]
    evidence = (f"{rule}; " +
                ", ".join(f"{c.fn_hz:.5g} Hz at {len(c.orders)}/{n_orders}" for c in chosen) +
                ("; left out: " + ", ".join(f"{c.fn_hz:.5g} Hz at {len(c.orders)}/{n_orders}"
                                             for c in others[:5]) if others else "") + edge)
    return chosen, evidence, others


#: Orders a column needs at least to start the global fit where none holds CLUSTER_SHARE of them
#: (:func:`select`).
FALLBACK_ORDERS = 5
#: Default relative tolerance within which a hand-picked frequency names a column of the diagram.
PICK_TOLERANCE = 0.01


@dataclass(frozen=True)
class Picks:
    """The analyst's choice on top of the automatic one: the columns near `keep_hz` kept, those
    near `drop_hz` left out, each within `tolerance` of its frequency (relative).

    Parameters
    ----------
    keep_hz : tuple of float
        Frequencies whose column is a mode, Hz.
    drop_hz : tuple of float
        Frequencies whose column is not, Hz.
    tolerance : float
        Relative distance within which a frequency names a column.
    """

    keep_hz: tuple[float, ...] = ()
    drop_hz: tuple[float, ...] = ()
    tolerance: float = PICK_TOLERANCE

    def __post_init__(self):
        if not 0.0 < self.tolerance < 0.5:
            raise InputError(f"pick tolerance {self.tolerance:g} must lie between 0 and 0.5 "
                             "(a share of the frequency)")
        for f in self.keep_hz + self.drop_hz:
            if not f > 0:
                raise InputError(f"a kept or dropped frequency of {f:g} Hz must be positive")
        both = [k for k in self.keep_hz if self.dropped(k)]
        if both:
            raise InputError(f"{both[0]:g} Hz is both kept and dropped")

    @classmethod
    def given(cls, keep_hz=(), drop_hz=(), tolerance: float | None = None) -> "Picks | None":
        """The choice the command line or a manifest states, or None where it keeps and drops
        nothing (a tolerance alone is checked, and changes nothing).

        Parameters
        ----------
        keep_hz, drop_hz : sequence of float
            Frequencies kept and dropped, Hz.
        tolerance : float, optional
            Relative tolerance (:data:`PICK_TOLERANCE` where not given).

        Returns
        -------
        Picks or None
        """
        picks = cls(tuple(keep_hz), tuple(drop_hz),
                    PICK_TOLERANCE if tolerance is None else tolerance)
        return picks if picks.keep_hz or picks.drop_hz else None

    def dropped(self, fn_hz: float) -> bool:
        """Whether `fn_hz` lies within the tolerance of a dropped frequency.

        Parameters
        ----------
        fn_hz : float
            A frequency, Hz.

        Returns
        -------
        bool
        """
        return any(abs(fn_hz - d) <= self.tolerance * d for d in self.drop_hz)

    def kept(self, fn_hz: float) -> bool:
        """Whether `fn_hz` lies within the tolerance of a kept frequency.

        Parameters
        ----------
        fn_hz : float
            A frequency, Hz.

        Returns
        -------
        bool
        """
        return any(abs(fn_hz - k) <= self.tolerance * k for k in self.keep_hz)

    def to_dict(self) -> dict:
        """The choice as ``modal --json`` records it.

        Returns
        -------
        dict
            ``{"keep_hz", "drop_hz", "tolerance"}``.
        """
        return {"keep_hz": list(self.keep_hz), "drop_hz": list(self.drop_hz),
                "tolerance": self.tolerance}


def _column(diagram: list[list[Pole]], f_hz: float, tolerance: float,
            zeta: float) -> tuple[Cluster, str]:
    """The column of the diagram at `f_hz`: a cluster of its poles within `tolerance` stable in
    frequency at least (codes f, d, s), started from the member nearest their median; else its
    pole nearest `f_hz` there; else a pole at `f_hz` damped `zeta` (the global fit refines it).
    With how it was found."""
    near = [p for order in diagram for p in order if abs(p.fn_hz - f_hz) <= tolerance * f_hz]
    held = [p for p in near if p.code != "o"]
    if held:
        fn = float(np.median([p.fn_hz for p in held]))
        z = float(np.median([p.zeta for p in held]))
        start = min(held, key=lambda p: abs(p.fn_hz - fn) / fn + abs(p.zeta - z) / z)
        return (Cluster(fn, z, len(held), tuple(sorted({p.order for p in held})), start),
                f"stable in frequency at {len({p.order for p in held})}/{len(diagram)} orders")
    if near:
        start = min(near, key=lambda p: abs(p.fn_hz - f_hz))
        return (Cluster(start.fn_hz, start.zeta, 1, (), start),
                f"from the diagram's pole at order {start.order}, stable at no order")
    return (Cluster(f_hz, zeta, 0, (), Pole(0, f_hz, zeta, "o", np.zeros(0))),
            "no pole of the diagram near it: started there, damped as the modes chosen")


def picked(diagram: list[list[Pole]], chosen: list[Cluster], others: list[Cluster],
           picks: Picks) -> tuple[list[Cluster], list[Cluster], str]:
    """The automatic choice with the analyst's on top: every chosen or other cluster near a
    dropped frequency left out; for a kept one, the chosen cluster there, else the nearest
    other, else the diagram's poles there (:func:`_column`).

    Parameters
    ----------
    diagram : list of list of Pole
        The stabilization diagram.
    chosen, others : list of Cluster
        :func:`select`'s choice and the clusters it left out.
    picks : Picks
        The analyst's choice.

    Returns
    -------
    chosen, others : list of Cluster
        The modes (lowest first) and the rest.
    note : str
        What the choice did, for the evidence.

    Raises
    ------
    InputError
        Where no mode is left.
    """
    n_orders = len(diagram)
    dropped = [c for c in chosen + others if picks.dropped(c.fn_hz)]
    chosen = [c for c in chosen if c not in dropped]
    others = [c for c in others if c not in dropped]
    kept = []
    zeta = float(np.median([c.zeta for c in chosen + others])) if chosen + others else 0.01
    for f in picks.keep_hz:
        tol = picks.tolerance * f
        here = [c for c in chosen if abs(c.fn_hz - f) <= tol]
        near = sorted((c for c in others if abs(c.fn_hz - f) <= tol),
                      key=lambda c: abs(c.fn_hz - f))
        if here or near:
            column = (here or near)[0]
            how = (f"stable at {len(column.orders)}/{n_orders} orders" +
                   (", chosen anyway" if here else ""))
        else:
            column, how = _column(diagram, f, picks.tolerance, zeta)
        if not here:
            others = [c for c in others if c is not column]
            chosen.append(column)
        kept.append(f"{column.fn_hz:.5g} Hz (for {f:g}; {how})")
    if not chosen:
        raise InputError("every mode of the band is dropped")
    chosen.sort(key=lambda c: c.fn_hz)
    note = "; ".join(
        ([f"kept by hand: {', '.join(kept)}"] if kept else []) +
        ([f"dropped by hand: {', '.join(f'{c.fn_hz:.5g} Hz' for c in dropped)}"
          if dropped else f"dropped by hand: nothing near {', '.join(f'{d:g}' for d in picks.drop_hz)} Hz"]
         if picks.drop_hz else []))
    return chosen, others, note


#: A pole within this many lines of the band's first or last line is not a mode the lines
#: resolve (:func:`select`).
EDGE_LINES = 2


def resolved(freq_hz: np.ndarray) -> tuple[float, float]:
    """The frequencies at which lines `freq_hz` resolve a mode: EDGE_LINES lines inside either
    end.

    Parameters
    ----------
    freq_hz : ndarray
        The lines, Hz (increasing).

    Returns
    -------
    (float, float)
        Lowest and highest resolved frequency, Hz.
    """
    return float(freq_hz[EDGE_LINES]), float(freq_hz[-1 - EDGE_LINES])
