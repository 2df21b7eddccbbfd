"""The geometry of a modal test from a UFF file: nodes (datasets 15 and 2411) in the global
Cartesian system, the lines between them (82 trace lines, 2412 element edges), each node's
displacement coordinate system (18, 2420), lengths in metres where the file states its units
(164). Or from a table of node coordinates (CSV: ``node,x,y,z``), with lines named apart
(:func:`with_lines`), for a test kept without a UFF geometry.

Node coordinates and measured directions may be given in local coordinate systems (Simcenter
Testlab writes one per node, rotated). Both are turned into global coordinates here, so a
direction ``+X`` at a node whose system points the other way becomes ``-X`` globally; a node
or a trace line that names a system or a node the file does not define is refused by name, as
is a cylindrical or spherical system (not supported).
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.io.columns import column_key, name_and_unit
from pipeline.io.delimited import split_table
from pipeline.records import Geometry
from pipeline.units import scale_to_si

#: The suffixes of the files read for a geometry (the UFF reader's).
SUFFIXES = (".uff", ".unv")
#: The suffixes of node tables (:func:`read_table`).
TABLE_SUFFIXES = (".csv", ".txt", ".tsv")
#: The header :func:`read_table` expects.
TABLE_HEADER = "node,x,y,z (a unit in brackets or as a suffix: x [mm], x_m)"
NODES = (15, 2411)
#: The datasets this module reads.
TYPES = (15, 18, 82, 164, 2411, 2412, 2420)
#: Linear 2-node elements (rods, beams) and linear shells (triangles, quadrilaterals) of 2412,
#: by FE descriptor; their edges are drawn. Other elements (solids, parabolic) are not.
_LINES = {11, 21, 22, 23, 24}
_SHELLS = {41, 44, 51, 54, 61, 64, 71, 74, 81, 84, 91, 94}


def _sets(path: Path) -> list[dict]:
    import pyuff

    try:
        uff = pyuff.UFF(str(path))
        types = [int(t) for t in uff.get_set_types()]
        return [uff.read_sets(i) for i, t in enumerate(types) if t in TYPES]
    except Exception as err:  # pyuff raises bare Exception for any defect of the file
        raise InputError(f"its geometry cannot be parsed as UFF ({err})", path) from None


def _frame_18(d: dict, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Origin and axes (columns) of system `i` of a dataset 18, in its reference system: the
    x axis through `x_point`, the z axis in the plane of `xz_point`."""
    o = np.asarray(d["ref_o"][i], dtype=float)
    ex = np.asarray(d["x_point"][i], dtype=float) - o
    v = np.asarray(d["xz_point"][i], dtype=float) - o
    ez = v - (v @ ex) / (ex @ ex) * ex
    if not (np.linalg.norm(ex) > 0 and np.linalg.norm(ez) > 0):
        raise InputError(f"coordinate system {int(d['cs_num'][i])}: its three points do not "
                         "define axes")
    ex, ez = ex / np.linalg.norm(ex), ez / np.linalg.norm(ez)
    return o, np.column_stack([ex, np.cross(ez, ex), ez])


def _systems(sets: list[dict]) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Every coordinate system of the file as global (origin, axes)."""
    local: dict[int, tuple[int, int, np.ndarray, np.ndarray]] = {}  # cs -> ref, type, o, axes
    for d in sets:
        if d["type"] == 18:
            for i, cs in enumerate(d["cs_num"]):
                o, axes = _frame_18(d, i)
                local[int(cs)] = (int(d["ref_cs_num"][i]), int(d["cs_type"][i]), o, axes)
        elif d["type"] == 2420:
            for cs, kind, m in zip(d["CS_sys_labels"], d["CS_types"], d["CS_matrices"]):
                m = np.asarray(m, dtype=float)  # rows: the local x, y, z axes, then the origin
                local[int(cs)] = (0, int(kind), m[3], m[:3].T)
    out: dict[int, tuple[np.ndarray, np.ndarray]] = {0: (np.zeros(3), np.eye(3))}

    def resolve(cs: int, seen: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        if cs in out:
            return out[cs]
        if cs not in local:
            raise InputError(f"coordinate system {cs} is used but the file does not define it")
        ref, kind, o, axes = local[cs]
        if kind != 0:
            raise InputError(f"coordinate system {cs} is {('cylindrical', 'spherical')[kind - 1] if kind in (1, 2) else f'of type {kind}'}; "
                             "only Cartesian systems are supported")
        if ref in seen:
            raise InputError(f"coordinate system {cs} is defined through itself")
        ro, raxes = resolve(ref, seen + (cs,))
        out[cs] = (ro + raxes @ o, raxes @ axes)
        return out[cs]

    for cs in local:
        resolve(cs, ())
    return out


def _edges(sets: list[dict], known: set[int]) -> list[tuple[int, int]]:
    edges: list[tuple[int, int]] = []
    for d in sets:
        if d["type"] == 82:
            nodes = [int(n) for n in np.asarray(d["nodes"], dtype=float)[: int(d["n_nodes"])]]
            for a, b in zip(nodes, nodes[1:]):
                if a and b:
                    edges.append((a, b))
            where = f"trace line {d['trace_num']}"
            used = [n for n in nodes if n]
        elif d["type"] == 2412:
            used = []
            for key, elements in d.items():
                if not isinstance(key, int):
                    continue
                for e in elements:
                    nodes = [int(n) for n in e["nodes_nums"]]
                    used += nodes
                    if key in _LINES:
                        edges.append((nodes[0], nodes[1]))
                    elif key in _SHELLS:
                        edges += list(zip(nodes, nodes[1:] + nodes[:1]))
            where = "an element"
        else:
            continue
        missing = sorted(set(used) - known)
        if missing:
            raise InputError(f"{where} names node(s) {', '.join(map(str, missing[:5]))}, which "
                             "the file does not define")
    return list(dict.fromkeys((min(a, b), max(a, b)) for a, b in edges if a != b))


def read(path: str | Path) -> Geometry | None:
    """The geometry of the UFF file `path`, or None where it holds no nodes.

    Parameters
    ----------
    path : str or Path
        A UFF file.

    Returns
    -------
    Geometry or None
        Nodes in global Cartesian coordinates (metres where the file has a units dataset 164:
        its coordinates divided by the length factor, as the UFF definition says), each
        node's displacement system, and the lines of its trace lines and linear elements.

    Raises
    ------
    InputError
        A node defined twice at different places, a system or node named but not defined, a
        cylindrical or spherical system, trace lines or elements without nodes.

    Examples
    --------
    >>> from pipeline.io import geometry
    >>> g = geometry.read("tests/data/real/pyuff/TestLab_161_164_18_15_82.uff")
    >>> print(g.nodes.size, g.length_unit, len(g.lines), g.direction(1, 1).round(6) + 0.0)
    36 m 30 [-1.  0.  0.]
    """
    path = Path(path)
    sets = _sets(path)
    nodes = [d for d in sets if d["type"] in NODES]
    if not nodes:
        if any(d["type"] in (82, 2412) for d in sets):
            raise InputError("has trace lines or elements but no nodes (dataset 15 or 2411)",
                             path)
        return None
    try:
        systems = _systems(sets)
        units = [d for d in sets if d["type"] == 164]
        factor = float(units[0]["length"]) if units else 1.0
        if not factor > 0:
            raise InputError(f"its units dataset 164 gives a length factor of {factor}")
        position: dict[int, np.ndarray] = {}
        frame: dict[int, np.ndarray] = {}
        for d in nodes:
            for n, dcs, pcs, x, y, z in zip(d["node_nums"], d["def_cs"], d["disp_cs"], d["x"],
                                            d["y"], d["z"]):
                n = int(n)
                if int(dcs) not in systems or int(pcs) not in systems:
                    cs = int(dcs) if int(dcs) not in systems else int(pcs)
                    raise InputError(f"node {n} uses coordinate system {cs}, which the file "
                                     "does not define")
                o, axes = systems[int(dcs)]
                p = (o + axes @ np.array([x, y, z], dtype=float)) / factor
                if n in position and not np.allclose(position[n], p, rtol=1e-9, atol=1e-12):
                    raise InputError(f"node {n} is defined twice, at different places")
                position[n], frame[n] = p, systems[int(pcs)][1]
        lines = _edges(sets, set(position))
    except InputError as err:
        raise err.with_file(path) from None
    order = sorted(position)
    return Geometry(nodes=np.array(order), xyz=np.array([position[n] for n in order]),
                    length_unit="m" if units else "file units",
                    frames=np.array([frame[n] for n in order]), lines=tuple(lines),
                    source=str(path))


def merge(geometries: list[Geometry]) -> Geometry:
    """One geometry of several files' (a test system may export the geometry and each FRF
    file with the nodes it measured): their nodes and lines together.

    Parameters
    ----------
    geometries : list of Geometry
        The files' geometries.

    Returns
    -------
    Geometry
        Their union.

    Raises
    ------
    InputError
        Two files that place one node differently, or give it different axes, or state their
        units differently.
    """
    if len(geometries) == 1:
        return geometries[0]
    units = {g.length_unit for g in geometries}
    if len(units) > 1:
        raise InputError("the files' geometries state their units differently ("
                         + ", ".join(f"{g.source}: {g.length_unit}" for g in geometries) + ")")
    position: dict[int, tuple[np.ndarray, np.ndarray, str]] = {}
    for g in geometries:
        for n, p, f in zip(g.nodes, g.xyz, g.frames):
            n = int(n)
            if n in position and not (np.allclose(position[n][0], p, rtol=1e-9, atol=1e-12)
                                      and np.allclose(position[n][1], f, atol=1e-9)):
                raise InputError(f"node {n} is placed differently by {position[n][2]} and "
                                 f"{g.source}")
            position.setdefault(n, (p, f, g.source))
    order = sorted(position)
    lines = tuple(dict.fromkeys(line for g in geometries for line in g.lines))
    return Geometry(nodes=np.array(order), xyz=np.array([position[n][0] for n in order]),
                    length_unit=units.pop(), frames=np.array([position[n][1] for n in order]),
                    lines=lines, source="; ".join(g.source for g in geometries))


def datasets(geometry: Geometry) -> list[dict]:
    """pyuff dataset dictionaries for `geometry`, as test systems export it: units (164, SI
    where its length unit is metres), the nodes' displacement systems (2420) where any is
    rotated, the nodes (2411, global positions) and one trace line (82) per chain of lines.

    Parameters
    ----------
    geometry : Geometry
        The geometry.

    Returns
    -------
    list of dict
        pyuff datasets 164, (2420), 2411 and 82.
    """
    import pyuff

    out = []
    if geometry.length_unit == "m":
        out.append(pyuff.prepare_164(units_code=1, units_description="SI", temp_mode=1,
                                     length=1.0, force=1.0, temp=1.0, temp_offset=273.15))
    systems: list[np.ndarray] = []
    disp = []
    for frame in geometry.frames:
        if np.allclose(frame, np.eye(3)):
            disp.append(0)
            continue
        k = next((i for i, s in enumerate(systems) if np.allclose(s, frame)), None)
        if k is None:
            systems.append(frame)
            k = len(systems) - 1
        disp.append(k + 1)
    if systems:
        out.append(pyuff.prepare_2420(
            Part_UID=1, Part_Name="pipeline", CS_sys_labels=list(range(1, len(systems) + 1)),
            CS_types=[0] * len(systems), CS_colors=[8] * len(systems),
            CS_names=[f"node system {i + 1}" for i in range(len(systems))],
            CS_matrices=[np.vstack([s.T, np.zeros(3)]) for s in systems]))
    n = geometry.nodes.size
    out.append(pyuff.prepare_2411(node_nums=np.asarray(geometry.nodes, dtype=int),
                                  def_cs=np.zeros(n, dtype=int), disp_cs=np.asarray(disp, dtype=int),
                                  color=np.full(n, 8, dtype=int),
                                  x=geometry.xyz[:, 0], y=geometry.xyz[:, 1],
                                  z=geometry.xyz[:, 2]))
    for k, chain in enumerate(_chains(geometry.lines), start=1):
        out.append(pyuff.prepare_82(trace_num=k, n_nodes=len(chain), color=8, id=f"line {k}",
                                    nodes=np.asarray(chain, dtype=int)))
    return out


def _chains(lines: tuple[tuple[int, int], ...]) -> list[list[int]]:
    """The lines as chains of nodes (a chain goes on while the next line starts where the last
    ended), so that each trace line draws a path."""
    chains: list[list[int]] = []
    for a, b in lines:
        if chains and chains[-1][-1] == a:
            chains[-1].append(b)
        else:
            chains.append([a, b])
    return chains


def load(path: str | Path) -> Geometry:
    """The geometry of a file given as a geometry (``--geometry``, a manifest's ``geometry``):
    a UFF file's nodes and lines (:func:`read`) or a table of nodes (:func:`read_table`).

    Parameters
    ----------
    path : str or Path
        A UFF file or a node table.

    Returns
    -------
    Geometry
        Its geometry.

    Raises
    ------
    InputError
        A file of another kind, a UFF file without nodes, or what the reader refuses.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in TABLE_SUFFIXES:
        return read_table(path)
    if suffix not in SUFFIXES:
        raise InputError("a geometry is read from a UFF file (.uff, .unv: nodes 15/2411, trace "
                         "lines 82) or a node table (.csv, .txt: " + TABLE_HEADER + ")", path)
    found = read(path)
    if found is None:
        raise InputError("holds no nodes (UFF dataset 15 or 2411) for a geometry", path)
    return found


def _coordinate(cell: str) -> tuple[str, str | None] | None:
    """A node table's header cell as a coordinate and its unit (``x [mm]``, ``y_m``, ``Z``)."""
    name, unit = name_and_unit(cell)
    m = re.fullmatch(r"([xyz])(?:_(m|mm|um|in))?", column_key(name))
    if m is None:
        return None
    return m.group(1), unit or m.group(2)


def read_table(path: str | Path) -> Geometry:
    """The nodes of a table with a header ``node,x,y,z`` (``y`` and ``z`` may be left out, 0;
    any delimiter the CSV reader takes; one unit for every coordinate, in brackets or as a
    suffix, else the file's units), in the global Cartesian system, without lines.

    Parameters
    ----------
    path : str or Path
        The table.

    Returns
    -------
    Geometry
        Its nodes (metres where the header gives a length unit).

    Raises
    ------
    InputError
        No node or x column, two coordinates in different units, a unit not of length, a
        node number that is not a positive integer or is given twice.
    """
    path = Path(path)
    try:
        _, header, body = split_table(path, expected=TABLE_HEADER)
        keys = [column_key(name_and_unit(c)[0]) for c in header]
        coords = {c[0]: (j, c[1]) for j, c in enumerate(map(_coordinate, header)) if c}
        if "node" not in keys or "x" not in coords:
            raise InputError(f"its header {','.join(header)!r} lacks node and x; expected "
                             + TABLE_HEADER)
        units = {u for _, u in coords.values()}
        if len(units) > 1:
            raise InputError("its coordinates are in different units ("
                             + ", ".join(f"{k}: {u or 'none'}" for k, (_, u) in coords.items()) + ")")
        unit = units.pop()
        scale = scale_to_si(unit, "displacement") if unit else 1.0
        table = body.numbers(header)
        nodes = table[:, keys.index("node")]
        if not np.all((nodes >= 1) & (nodes == np.round(nodes))):
            bad = nodes[~((nodes >= 1) & (nodes == np.round(nodes)))][0]
            raise InputError(f"node {bad:g} is not a positive integer")
        nodes = nodes.astype(int)
        values, counts = np.unique(nodes, return_counts=True)
        if np.any(counts > 1):
            raise InputError(f"node {values[counts > 1][0]} is given twice")
    except InputError as err:
        raise err.with_file(path) from None
    xyz = np.zeros((nodes.size, 3))
    for axis, (j, _) in coords.items():
        xyz[:, "xyz".index(axis)] = table[:, j] * scale
    order = np.argsort(nodes)
    return Geometry(nodes=nodes[order], xyz=xyz[order], length_unit="m" if unit else "file units",
                    frames=np.broadcast_to(np.eye(3), (nodes.size, 3, 3)), lines=(),
                    source=str(path))


def with_lines(geometry: Geometry, chains) -> Geometry:
    """`geometry` with lines along each chain of nodes (as UFF 82 trace lines draw them: a 0
    lifts the pen), added to its own.

    Parameters
    ----------
    geometry : Geometry
        The nodes.
    chains : sequence of sequence of int
        Node numbers, each chain drawn from node to node.

    Returns
    -------
    Geometry
        The geometry with the lines.

    Raises
    ------
    InputError
        A chain of fewer than two nodes or one naming a node the geometry lacks.
    """
    lines = list(geometry.lines)
    for k, chain in enumerate(chains, start=1):
        chain = [int(n) for n in chain]
        if sum(1 for n in chain if n) < 2:
            raise InputError(f"trace line {k} ({'-'.join(map(str, chain))}) joins fewer than "
                             "two nodes")
        missing = sorted({n for n in chain if n and geometry.index(n) is None})
        if missing:
            raise InputError(f"trace line {k} names node(s) {', '.join(map(str, missing[:5]))}, "
                             f"which the geometry ({geometry.source}) does not define")
        lines += [(min(a, b), max(a, b)) for a, b in zip(chain, chain[1:]) if a and b and a != b]
    return replace(geometry, lines=tuple(dict.fromkeys(lines)))
