"""Planar frame finite elements: normal modes of a NASTRAN bulk-data deck (Section 6.1).

The model lies in the basic X-Y plane, three degrees of freedom per grid (T1, T2, R3). CBARs are
Euler-Bernoulli frame elements: axial EA/L and in-plane bending EI, with the bending inertia
chosen from the orientation vector as NASTRAN does. The element y axis is the part of v normal
to the bar; an in-plane deflection is bending in plane 1 (I1) if that axis lies in the model
plane, in plane 2 (I2) if it is normal to it (v along Z, as in the Y-structure deck).

Mass: NASTRAN's default lumped mass (rho A L / 2 + NSM L / 2 on each end's translations, no
rotary inertia), or the consistent mass (PARAM COUPMASS > 0 or ``mass="consistent"``). CONM2
adds point masses (and I33). RBARs are rigid links, imposed by constraint transformation. PS on
the GRIDs and the SPC1 set chosen in case control (all sets if none is chosen) remove DOFs.
Massless DOFs are condensed statically, which is exact for them. The generalized eigenproblem
K phi = lambda M phi is solved with :func:`scipy.linalg.eigh`; shapes are mass-normalised
(phi^T M phi = 1), so the generalized stiffness equals lambda.

References
----------
MSC Nastran Reference Manual, CBAR element and lumped/coupled mass; R. D. Cook et al.,
*Concepts and Applications of Finite Element Analysis*, 4th ed., Sections 2.4 and 11.3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from pipeline.errors import InputError
from pipeline.io.bdf import CoordSystem, Deck

OUT_OF_PLANE = "345"


@dataclass(frozen=True, eq=False)
class Modes:
    """Normal modes of a deck.

    Attributes
    ----------
    eigenvalue : ndarray, shape (n,)
        lambda = omega^2, rad^2/s^2, ascending.
    freq_hz : ndarray, shape (n,)
        sqrt(lambda) / (2 pi).
    grids : ndarray of int, shape (g,)
        Grid ids, ascending.
    xy_m : ndarray, shape (g, 2)
        Grid positions in basic X, Y, m.
    shapes : ndarray, shape (n, g, 3)
        Mass-normalised T1, T2 (m/sqrt(kg)) and R3 (rad/sqrt(kg)) of every grid and mode.
    mass : str
        ``"lumped"`` or ``"consistent"``.
    """

    eigenvalue: np.ndarray
    freq_hz: np.ndarray
    grids: np.ndarray
    xy_m: np.ndarray
    shapes: np.ndarray
    mass: str

    def to_dict(self) -> dict:
        """The modes as ``pipeline fe`` writes them: the mass matrix, each mode's eigenvalue
        (rad^2/s^2) and frequency (Hz), and the number of grids (the shapes go to a CSV).

        Returns
        -------
        dict
            ``{"mass", "modes": [{"mode", "eigenvalue", "freq_hz"}], "n_grids"}``.
        """
        return {"mass": self.mass,
                "modes": [{"mode": k + 1, "eigenvalue": float(lam), "freq_hz": float(f)}
                          for k, (lam, f) in enumerate(zip(self.eigenvalue, self.freq_hz))],
                "n_grids": int(self.grids.size)}


def _frame(c: CoordSystem, coords: dict, path: str) -> tuple[np.ndarray, np.ndarray]:
    """Origin and rotation (columns: x, y, z in basic) of a CORD2R, resolving RID chains."""
    a, b, cc = (np.asarray(p, dtype=float) for p in (c.a, c.b, c.c))
    if c.rid != 0:
        o_r, r_r = _frame(coords[c.rid], coords, path)
        a, b, cc = (o_r + r_r @ p for p in (a, b, cc))
    z = b - a
    if np.linalg.norm(z) == 0:
        raise InputError(f"line {c.line}: CORD2R {c.id}: points A and B coincide", path)
    z = z / np.linalg.norm(z)
    xz = cc - a
    x = xz - (xz @ z) * z
    if np.linalg.norm(x) < 1e-12 * max(1.0, np.linalg.norm(xz)):
        raise InputError(f"line {c.line}: CORD2R {c.id}: point C lies on the z axis", path)
    x = x / np.linalg.norm(x)
    return a, np.column_stack([x, np.cross(z, x), z])


def grid_positions(deck: Deck) -> dict[int, np.ndarray]:
    """Basic coordinates of every grid.

    Parameters
    ----------
    deck : Deck
        The deck.

    Returns
    -------
    dict of int to ndarray
        Grid id -> (x, y, z), m, in the basic frame.

    Raises
    ------
    InputError
        A grid's coordinate system defined by coincident or collinear points.
    """
    out = {}
    for g in deck.grids.values():
        x = np.asarray(g.x, dtype=float)
        if g.cp != 0:
            origin, rot = _frame(deck.coords[g.cp], deck.coords, deck.source)
            x = origin + rot @ x
        out[g.id] = x
    return out


def _bar_matrices(length: float, ea: float, ei: float, m_line: float, mass: str):
    """Local 6x6 stiffness and mass of a frame element (u1, v1, t1, u2, v2, t2)."""
    L = length
    k = np.zeros((6, 6))
    k[np.ix_([0, 3], [0, 3])] = ea / L * np.array([[1, -1], [-1, 1]])
    kb = ei / L ** 3 * np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                                 [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L * L, -6 * L, 4 * L * L]])
    k[np.ix_([1, 2, 4, 5], [1, 2, 4, 5])] = kb
    m = np.zeros((6, 6))
    total = m_line * L
    if mass == "lumped":
        for i in (0, 1, 3, 4):
            m[i, i] = total / 2
    else:
        m[np.ix_([0, 3], [0, 3])] = total / 6 * np.array([[2, 1], [1, 2]])
        mb = total / 420 * np.array([[156, 22 * L, 54, -13 * L], [22 * L, 4 * L * L, 13 * L, -3 * L * L],
                                     [54, 13 * L, 156, -22 * L], [-13 * L, -3 * L * L, -22 * L, 4 * L * L]])
        m[np.ix_([1, 2, 4, 5], [1, 2, 4, 5])] = mb
    return k, m


def assemble(deck: Deck, mass: str = "lumped"):
    """Global stiffness and mass over (T1, T2, R3) of every grid, with grid order and positions.

    Parameters
    ----------
    deck : Deck
        A planar frame deck.
    mass : {"lumped", "consistent"}
        The mass matrix.

    Returns
    -------
    k : ndarray, shape (3g, 3g)
        Stiffness, N/m and N m/rad.
    m : ndarray, shape (3g, 3g)
        Mass, kg and kg m^2.
    order : list of int
        The grids, in the matrices' order.
    pos : dict of int to ndarray
        Grid positions, m.
    """
    if mass not in ("lumped", "consistent"):
        raise InputError(f"{mass=} is not 'lumped' or 'consistent'")
    path = deck.source
    pos = grid_positions(deck)
    for gid, x in pos.items():
        if abs(x[2]) > 1e-9 * max(1.0, float(np.max(np.abs(x)))):
            raise InputError(f"line {deck.grids[gid].line}: GRID {gid} lies at Z = {x[2]:g}: "
                             "the frame elements are planar (basic X-Y plane)", path)
    order = sorted(deck.grids)
    index = {g: i for i, g in enumerate(order)}
    n = 3 * len(order)
    K = np.zeros((n, n))
    M = np.zeros((n, n))
    for bar in deck.bars.values():
        pid = bar.pid if bar.pid != -1 else (deck.bar_default_pid or bar.id)
        prop = deck.properties[pid]
        mat = deck.materials[prop.mid]
        xa, xb = pos[bar.ga][:2], pos[bar.gb][:2]
        d = xb - xa
        L = float(np.hypot(*d))
        if L == 0:
            raise InputError(f"line {bar.line}: CBAR {bar.id} has zero length", path)
        ex = np.array([d[0] / L, d[1] / L, 0.0])
        v = np.asarray(bar.v if bar.v is not None else deck.bar_orientation, dtype=float)
        vy = v - (v @ ex) * ex
        if np.linalg.norm(vy) < 1e-9 * max(np.linalg.norm(v), 1e-300):
            raise InputError(f"line {bar.line}: CBAR {bar.id}: the orientation vector is "
                             "parallel to the bar", path)
        ey = vy / np.linalg.norm(vy)
        if abs(abs(ey[2]) - 1) < 1e-9:
            inertia = prop.i2_m4  # element y normal to the plane: in-plane bending is plane 2
        elif abs(ey[2]) < 1e-9:
            inertia = prop.i1_m4  # element y in the plane: in-plane bending is plane 1
        else:
            raise InputError(f"line {bar.line}: CBAR {bar.id}: the orientation vector is neither "
                             "in nor normal to the model plane", path)
        m_line = mat.rho_kg_m3 * prop.a_m2 + prop.nsm_kg_m
        k, m = _bar_matrices(L, mat.e_pa * prop.a_m2, mat.e_pa * inertia, m_line, mass)
        c, s = ex[0], ex[1]
        r = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
        t = scipy.linalg.block_diag(r, r)
        dofs = [3 * index[bar.ga] + i for i in range(3)] + [3 * index[bar.gb] + i for i in range(3)]
        K[np.ix_(dofs, dofs)] += t.T @ k @ t
        M[np.ix_(dofs, dofs)] += t.T @ m @ t
    for pm in deck.masses.values():
        if pm.cid not in (0, -1) or any(pm.offset_m):
            raise InputError(f"line {pm.line}: CONM2 {pm.id}: offsets and coordinate systems "
                             "are not supported", path)
        i = 3 * index[pm.grid]
        M[i, i] += pm.m_kg
        M[i + 1, i + 1] += pm.m_kg
        M[i + 2, i + 2] += pm.i33_kg_m2
    return K, M, order, pos


def _transformation(deck: Deck, order: list[int], pos: dict[int, np.ndarray]):
    """T with q_full = T q_free: rigid bars eliminate dependent DOFs, PS/SPC1 remove fixed ones."""
    path = deck.source
    index = {g: i for i, g in enumerate(order)}
    n = 3 * len(order)
    fixed = set()
    chosen = deck.case_control.get("SPC")
    for s in deck.spcs:
        if chosen is None or s.sid == int(chosen):
            for g in s.grids:
                fixed |= {(g, int(c)) for c in s.components}
    for g in deck.grids.values():
        fixed |= {(g.id, int(c)) for c in g.ps}
    for g in order:
        missing = [c for c in OUT_OF_PLANE if (g, int(c)) not in fixed]
        if missing:
            raise InputError(f"line {deck.grids[g].line}: GRID {g}: components "
                             f"{''.join(missing)} (out of plane) are free; the frame elements "
                             "are planar, so constrain 345 (PS or SPC1)", path)
    comp = {0: 1, 1: 2, 2: 6}
    dependent: dict[int, dict[int, float]] = {}
    for rb in deck.rigid_bars.values():
        if set(rb.cna) != set("123456") or rb.cnb or rb.cma or not rb.cmb:
            raise InputError(f"line {rb.line}: RBAR {rb.id}: only CNA = 123456 with dependent "
                             "components CMB at GB is supported", path)
        a, b = index[rb.ga], index[rb.gb]
        dx, dy = pos[rb.gb][:2] - pos[rb.ga][:2]
        rel = {0: {3 * a: 1.0, 3 * a + 2: -dy}, 1: {3 * a + 1: 1.0, 3 * a + 2: dx},
               2: {3 * a + 2: 1.0}}
        for local, c in comp.items():
            if str(c) in rb.cmb:
                dof = 3 * b + local
                if dof in dependent or (rb.gb, c) in fixed:
                    raise InputError(f"line {rb.line}: RBAR {rb.id}: component {c} of grid "
                                     f"{rb.gb} is already dependent or constrained", path)
                dependent[dof] = rel[local]

    def resolve(dof: int, seen: tuple = ()) -> dict[int, float]:
        if dof not in dependent:
            return {dof: 1.0}
        if dof in seen:
            raise InputError("rigid bars form a loop", path)
        out: dict[int, float] = {}
        for d, w in dependent[dof].items():
            for dd, ww in resolve(d, seen + (dof,)).items():
                out[dd] = out.get(dd, 0.0) + w * ww
        return out

    free = [i for i in range(n) if i not in dependent and (order[i // 3], comp[i % 3]) not in fixed]
    col = {d: j for j, d in enumerate(free)}
    T = np.zeros((n, len(free)))
    for i in range(n):
        if (order[i // 3], comp[i % 3]) in fixed and i not in dependent:
            continue
        for d, w in resolve(i).items():
            if d in col:
                T[i, col[d]] += w
            elif (order[d // 3], comp[d % 3]) not in fixed:
                raise InputError("a rigid bar depends on a dependent DOF", path)
    return T


def _condensed(Kr, massless, active, source):
    """Static condensation of the massless DOFs: (G, the DOFs with mass' stiffness), where
    the massless DOFs follow as G times the others."""
    if not massless.size:
        return np.zeros((0, active.size)), 0.5 * (Kr + Kr.T)
    Koo = Kr[np.ix_(massless, massless)]
    Koa = Kr[np.ix_(massless, active)]
    try:
        G = -scipy.linalg.solve(Koo, Koa, assume_a="sym")
    except scipy.linalg.LinAlgError:
        raise InputError("the stiffness of the massless DOFs is singular (a mechanism)",
                         source) from None
    Kaa = Kr[np.ix_(active, active)] + Kr[np.ix_(active, massless)] @ G
    return G, 0.5 * (Kaa + Kaa.T)


def _signed(full, n_grids: int, n_modes: int) -> np.ndarray:
    """The mode shapes (3 DOFs per grid, one column per mode) with a deterministic sign, the
    largest translation of each positive, as (mode, grid, DOF)."""
    trans = full.reshape(n_grids, 3, n_modes)[:, :2, :].reshape(-1, n_modes)
    signs = np.sign(trans[np.argmax(np.abs(trans), axis=0), np.arange(n_modes)])
    return (full * signs).T.reshape(n_modes, n_grids, 3)


def normal_modes(deck: Deck, n_modes: int | None = None, mass: str | None = None) -> Modes:
    """The lowest normal modes of `deck`.

    Parameters
    ----------
    deck : Deck
        A planar frame deck (:func:`pipeline.io.bdf.read`).
    n_modes : int, optional
        How many modes; default the EIGR ND of the case control's METHOD (or 10).
    mass : {"lumped", "consistent"}, optional
        Default lumped, or consistent where the deck sets PARAM COUPMASS > 0.

    Returns
    -------
    Modes
        Eigenvalues (rad^2/s^2), frequencies (Hz) and mass-normalised shapes.

    Raises
    ------
    InputError
        If the model is not planar, has no free DOF, or has fewer modes than asked.

    Examples
    --------
    >>> from pipeline import normal_modes, read_deck
    >>> modes = normal_modes(read_deck("raw/fe/yframe.bdf"))
    >>> print(f"{modes.freq_hz[0]:.3f} Hz")
    1.387 Hz
    """
    if mass is None:
        coup = deck.params.get("COUPMASS", "")
        mass = "consistent" if coup.lstrip("+").isdigit() and int(coup) > 0 else "lumped"
    if n_modes is None:
        method = deck.case_control.get("METHOD")
        eigr = deck.eigrs.get(int(method)) if method else None
        n_modes = (eigr.nd if eigr and eigr.nd else 10)
    if n_modes < 1:
        raise InputError(f"{n_modes=} must be at least 1")
    K, M, order, pos = assemble(deck, mass)
    T = _transformation(deck, order, pos)
    Kr, Mr = T.T @ K @ T, T.T @ M @ T
    if Kr.shape[0] == 0:
        raise InputError("the deck has no free degree of freedom", deck.source)
    massless = np.flatnonzero(np.all(np.abs(Mr) <= 1e-300, axis=1))
    active = np.setdiff1d(np.arange(Kr.shape[0]), massless)
    if active.size < n_modes:
        raise InputError(f"the model has {active.size} DOFs with mass; {n_modes} modes were asked "
                         "for", deck.source)
    G, Kaa = _condensed(Kr, massless, active, deck.source)
    Maa = Mr[np.ix_(active, active)]
    try:
        lam, phi_a = scipy.linalg.eigh(Kaa, Maa, subset_by_index=(0, n_modes - 1))
    except scipy.linalg.LinAlgError:
        raise InputError("the mass matrix is not positive definite on the DOFs with mass",
                         deck.source) from None
    if lam[0] < -1e-8 * max(1.0, abs(lam[-1])):
        raise InputError(f"negative eigenvalue {lam[0]:g}: the model is unstable", deck.source)
    q = np.zeros((Kr.shape[0], n_modes))
    q[active] = phi_a
    if massless.size:
        q[massless] = G @ phi_a
    shapes = _signed(T @ q, len(order), n_modes)
    lam = np.clip(lam, 0.0, None)
    return Modes(eigenvalue=lam, freq_hz=np.sqrt(lam) / (2 * np.pi), grids=np.asarray(order),
                 xy_m=np.array([pos[g][:2] for g in order]), shapes=shapes, mass=mass)


def along(modes: Modes, grids: list[int], s_m: float, component: int) -> np.ndarray:
    """Component `component` (0 T1, 1 T2, 2 R3) of every mode at distance `s_m` along the
    polyline through `grids`, linearly interpolated between them; shape (n_modes,).

    Parameters
    ----------
    modes : Modes
        The modes.
    grids : list of int
        A polyline of grids.
    s_m : float
        Distance along it, m.
    component : int
        0 T1, 1 T2, 2 R3.

    Returns
    -------
    ndarray, shape (n_modes,)
        m/sqrt(kg) or rad/sqrt(kg).
    """
    idx = {g: i for i, g in enumerate(modes.grids)}
    missing = [g for g in grids if g not in idx]
    if missing:
        raise InputError(f"grids {missing} are not in the model")
    pts = np.array([modes.xy_m[idx[g]] for g in grids])
    dist = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    if not 0 <= s_m <= dist[-1]:
        raise InputError(f"{s_m=} m lies outside the beam (0..{dist[-1]:.4g} m)")
    vals = modes.shapes[:, [idx[g] for g in grids], component]
    return np.array([np.interp(s_m, dist, v) for v in vals])

