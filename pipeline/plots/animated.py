"""Mode shapes moving on the test's geometry: one self-contained SVG, animated by SMIL (the
SVG's own declarative animation: no script, no server; browsers play it in an ``<img>`` as in
the page), one panel per mode.

Each measured point moves along its direction by Re((re + j im) exp(j phi)) over one cycle of
phi, so a complex shape is shown as such (its points pass their extremes at their own phases);
nodes without a measurement stay at rest (open circles), every node is marked. A structure
that is flat and moves in its plane is drawn in that plane; otherwise, out-of-plane components
included, in an axonometric view (azimuth -60 deg, elevation 30 deg, as Matplotlib's 3D axes).
"""

from __future__ import annotations

import numpy as np

#: Frames of one cycle, the cycle's duration (s), the largest displacement as a share of the
#: structure's size, and one panel's size (px).
FRAMES, CYCLE_S, AMPLITUDE, PANEL_PX = 24, 2.0, 0.12, 300
#: Panels per row.
PER_ROW = 2


def projection(xyz: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """The view a shape is drawn in: the structure's own plane where it is flat and every
    measured direction lies in it (for a line along an axis: the plane of the line and the
    directions, where they lie in one), else the axonometric view.

    Parameters
    ----------
    xyz : ndarray, shape (n, 3)
        The nodes at rest.
    directions : ndarray, shape (m, 3)
        The measured directions.

    Returns
    -------
    ndarray, shape (2, 3)
        Screen (horizontal, vertical) from global (x, y, z).
    """
    span = np.ptp(xyz, axis=0)
    flat = span < 1e-9 * max(float(span.max()), 1e-300)
    if flat.sum() == 1 and not np.any(np.abs(directions[:, int(np.flatnonzero(flat)[0])])
                                      > 1e-9):
        i, j = (k for k in range(3) if not flat[k])
        return np.eye(3)[[i, j]]
    if flat.sum() == 2:  # a line along axis i: the plane it and the directions lie in
        i = int(np.flatnonzero(~flat)[0])
        still = [k for k in range(3) if flat[k] and not np.any(np.abs(directions[:, k]) > 1e-9)]
        if still:
            j = next(k for k in range(3) if k not in (i, still[0]))
            return np.eye(3)[sorted((i, j))]
    az, el = np.radians(-60.0), np.radians(30.0)
    return np.array([[-np.sin(az), np.cos(az), 0.0],
                     [-np.cos(az) * np.sin(el), -np.sin(az) * np.sin(el), np.cos(el)]])


def _frames(geometry: dict, shape: list[dict]):
    """The nodes (ids), their rest positions (n, 3) and their positions at each frame
    (FRAMES + 1, n, 3; the last is the first again), and which were measured."""
    nodes = [n["node"] for n in geometry["nodes"]]
    index = {n: k for k, n in enumerate(nodes)}
    rest = np.array([[n["x"], n["y"], n["z"]] for n in geometry["nodes"]], dtype=float)
    placed = [c for c in shape if c.get("direction_xyz") is not None and c["node"] in index]
    size = float(np.ptp(rest, axis=0).max()) or 1.0
    peak = max((abs(complex(c["re"], c["im"])) for c in placed), default=0.0)
    scale = AMPLITUDE * size / (peak if peak > 0 else 1.0)
    phase = np.exp(2j * np.pi * np.arange(FRAMES + 1) / FRAMES)
    moved = np.repeat(rest[None], FRAMES + 1, axis=0)
    for c in placed:
        along = scale * np.real(complex(c["re"], c["im"]) * phase)          # (FRAMES + 1,)
        moved[:, index[c["node"]]] += along[:, None] * np.asarray(c["direction_xyz"], float)
    measured = np.zeros(len(nodes), bool)
    measured[[index[c["node"]] for c in placed]] = True
    directions = np.array([c["direction_xyz"] for c in placed], float).reshape(-1, 3)
    return nodes, index, rest, moved, measured, directions


def _values(x: np.ndarray) -> str:
    return ";".join(f"{v:.2f}" for v in x)


def _animate(attr: str, x: np.ndarray) -> str:
    return (f'<animate attributeName="{attr}" values="{_values(x)}" dur="{CYCLE_S:g}s" '
            'repeatCount="indefinite"/>')


def _panel(geometry: dict, mode: dict, x0: float, y0: float) -> list[str]:
    """One mode's panel at (x0, y0): the lines at rest (grey), the moving lines and nodes."""
    nodes, index, rest, moved, measured, directions = _frames(geometry, mode["shape"])
    P = projection(rest, directions)
    uv_rest, uv = rest @ P.T, moved @ P.T                                  # (n, 2), (F, n, 2)
    lo, hi = uv.reshape(-1, 2).min(axis=0), uv.reshape(-1, 2).max(axis=0)
    inner = PANEL_PX - 60
    s = inner / max(float((hi - lo).max()), 1e-300)
    ox = x0 + 30 + (inner - s * (hi[0] - lo[0])) / 2
    oy = y0 + 45 + (inner - s * (hi[1] - lo[1])) / 2

    def px(p):  # projected -> pixels (y down)
        return ox + s * (p[..., 0] - lo[0]), oy + s * (hi[1] - p[..., 1])

    rx, ry = px(uv_rest)
    mx, my = px(uv)
    out = [f'<text x="{x0 + PANEL_PX / 2:.1f}" y="{y0 + 22:.1f}" text-anchor="middle">'
           f'mode at {mode["fn_hz"]:.4g} Hz, zeta {mode["zeta"]:.3g}, MPC '
           f'{mode.get("mpc", float("nan")):.2f}</text>']
    lines = [(index[a], index[b]) for a, b in geometry["lines"] if a in index and b in index]
    for a, b in lines:
        out.append(f'<line x1="{rx[a]:.2f}" y1="{ry[a]:.2f}" x2="{rx[b]:.2f}" y2="{ry[b]:.2f}" '
                   'stroke="#bbb" stroke-width="1"/>')
    for a, b in lines:
        out.append(f'<line x1="{mx[0, a]:.2f}" y1="{my[0, a]:.2f}" x2="{mx[0, b]:.2f}" '
                   f'y2="{my[0, b]:.2f}" stroke="#d62728" stroke-width="2">' +
                   _animate("x1", mx[:, a]) + _animate("y1", my[:, a]) +
                   _animate("x2", mx[:, b]) + _animate("y2", my[:, b]) + "</line>")
    for k, node in enumerate(nodes):
        fill = "#d62728" if measured[k] else "#fff"
        out.append(f'<circle class="node" data-node="{node}" cx="{mx[0, k]:.2f}" '
                   f'cy="{my[0, k]:.2f}" r="3" fill="{fill}" stroke="#d62728">' +
                   (_animate("cx", mx[:, k]) + _animate("cy", my[:, k]) if measured[k] else "")
                   + "</circle>")
    return out


def animated_shapes(geometry: dict, modes: list[dict], *, title: str = "") -> bytes:
    """The modes moving on the geometry, one panel each, as an animated SVG.

    Parameters
    ----------
    geometry : dict
        The test's geometry as a result's JSON holds it (``nodes`` with ``node``, ``x``,
        ``y``, ``z``; ``lines`` as node pairs).
    modes : list of dict
        The modes as ``modal --json`` writes them (``fn_hz``, ``zeta``, ``mpc``, ``shape``
        with ``node``, ``re``, ``im``, ``direction_xyz``).
    title : str
        The figure's title.

    Returns
    -------
    bytes
        The SVG file (UTF-8).
    """
    rows = -(-len(modes) // PER_ROW)
    width, top = PER_ROW * PANEL_PX if len(modes) > 1 else PANEL_PX, 30 if title else 0
    height = top + rows * PANEL_PX
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'viewBox="0 0 {width} {height}" font-family="DejaVu Sans, sans-serif" '
           'font-size="12">', f"<title>{_escape(title or 'mode shapes')}</title>",
           f'<rect width="{width}" height="{height}" fill="#fff"/>']
    if title:
        out.append(f'<text x="{width / 2:.1f}" y="20" text-anchor="middle" font-size="14">'
                   f"{_escape(title)}</text>")
    for k, mode in enumerate(modes):
        out += _panel(geometry, mode, (k % PER_ROW) * PANEL_PX, top + (k // PER_ROW) * PANEL_PX)
    out.append("</svg>")
    return ("\n".join(out) + "\n").encode("utf-8")


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
