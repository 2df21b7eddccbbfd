"""Mode shapes: the FE's on its frame, a measured one on the test's geometry, the two side by
side, an FRF set's modal analysis (stabilization diagram, AutoMAC, shapes) and one mode
(its shape's parts and complexity)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from pipeline.errors import InputError
from pipeline.plots.animated import projection
from pipeline.plots.base import _finish, _legend, _log_labels, _one
from pipeline.records.channel import direction_label


def mode_shape(xy_m: np.ndarray, shape: np.ndarray, edges: list[tuple[int, int]], *, ax=None,
               title: str = ""):
    """A planar mode shape: undeformed frame (grey) and the deformed one (translations scaled to
    a tenth of the structure's size).

    Parameters
    ----------
    xy_m : ndarray, shape (g, 2)
        Grid positions, m.
    shape : ndarray, shape (g, 3)
        T1, T2, R3 of the mode at each grid.
    edges : list of (int, int)
        Grid index pairs of the elements.
    ax : Axes, optional
        The axes to draw on.
    title : str
        The title.
    sign : float
        +1 or -1: the sign the shape is drawn with.
    imaginary : bool
        Also the shape's imaginary part (dashed), on the same scale: a complex mode's
        quarter period later.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    fig, ax, mine = _one(ax, (4.2, 4.2))
    size = float(np.ptp(xy_m, axis=0).max())
    trans = shape[:, :2]
    scale = 0.1 * size / max(float(np.abs(trans).max()), 1e-300)
    deformed = xy_m + scale * trans
    for a, b in edges:
        ax.plot(*xy_m[[a, b]].T, color="0.7", linewidth=1.0)
        ax.plot(*deformed[[a, b]].T, color="C0", linewidth=1.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return _finish(fig, mine, ax, title, left=0.2, right=0.97, bottom=0.12)


def shape_on_geometry(geometry: dict, shape: list[dict], *, ax=None, title: str = "",
                      sign: float = 1.0, imaginary: bool = False):
    """A measured mode shape on the test's geometry: the lines at rest (grey), the measured
    points moved along their directions by the shape's real part (scaled to a tenth of the
    structure's size), each with its 95 % interval as a bar along its direction; nodes without
    a measurement stay at rest (open circles).

    Parameters
    ----------
    geometry : dict
        The result's ``geometry`` (nodes, lines).
    shape : list of dict
        The mode's ``shape`` points.
    ax : Axes, optional
        The axes to draw on.
    title : str
        The title.
    sign : float
        +1 or -1: the sign the shape is drawn with.
    imaginary : bool
        Also the shape's imaginary part (dashed), on the same scale: a complex mode's
        quarter period later.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    fig, ax, mine = _one(ax, (4.2, 4.2))
    nodes = [n["node"] for n in geometry["nodes"]]
    at = {n["node"]: np.array([n["x"], n["y"], n["z"]]) for n in geometry["nodes"]}
    xyz = np.array([at[n] for n in nodes])
    moved = {n: np.zeros(3) for n in nodes}
    placed = [c for c in shape if c.get("direction_xyz") is not None and c["node"] in at]
    # the structure's plane where it is flat and moves in it; else an axonometric view, so
    # that a plate's out-of-plane mode is not drawn as nothing
    P = projection(xyz, np.array([c["direction_xyz"] for c in placed], float).reshape(-1, 3))
    size = float(np.ptp(xyz, axis=0).max()) or 1.0
    peak = max((abs(complex(c["re"], c["im"] if imaginary else 0.0)) for c in placed),
               default=0.0)
    scale = sign * 0.1 * size / (peak if peak > 0 else 1.0)
    quad = {n: np.zeros(3) for n in nodes}
    for c in placed:
        moved[c["node"]] = moved[c["node"]] + scale * c["re"] * np.asarray(c["direction_xyz"])
        quad[c["node"]] = quad[c["node"]] + scale * c["im"] * np.asarray(c["direction_xyz"])
    for a, b in geometry["lines"]:
        ax.plot(*(np.array([at[a], at[b]]) @ P.T).T, color="0.75", linewidth=1.0)
        ax.plot(*(np.array([at[a] + moved[a], at[b] + moved[b]]) @ P.T).T, color="C1",
                linewidth=1.5)
        if imaginary:
            ax.plot(*(np.array([at[a] + quad[a], at[b] + quad[b]]) @ P.T).T, color="C2",
                    linewidth=1.2, linestyle="--")
    for c in placed:
        d = np.asarray(c["direction_xyz"])
        ends = np.array([at[c["node"]] + scale * v * d for v in c["re_ci95"]]) @ P.T
        ax.plot(*ends.T, color="k", linewidth=2.5, solid_capstyle="butt")
    rest = [n for n in nodes if not any(c["node"] == n for c in placed)]
    if rest:
        ax.plot(*(np.array([at[n] for n in rest]) @ P.T).T, "o", color="C1", mfc="w",
                markersize=3.5, linestyle="none")
    unit = geometry.get("length_unit", "m")
    unit = "m" if unit == "m" else "file units"
    ax.set_aspect("equal")
    axes = [int(np.flatnonzero(row)[0]) for row in P if np.count_nonzero(row) == 1]
    if len(axes) == 2:
        ax.set_xlabel(f"{'xyz'[axes[0]]} ({unit})")
        ax.set_ylabel(f"{'xyz'[axes[1]]} ({unit})")
    else:
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel("axonometric view (out-of-plane components included)")
    return _finish(fig, mine, ax, title, left=0.2, right=0.97, bottom=0.12)


def fe_and_test(xy_m: np.ndarray, fe_shape: np.ndarray, edges: list[tuple[int, int]],
                geometry: dict | None, measured: list[dict] | None, *, sign: float = 1.0,
                title: str = "", measured_title: str = ""):
    """An FE mode shape (left, :func:`mode_shape`) beside the measured one paired with it
    (right, :func:`shape_on_geometry`), where there is one.

    Parameters
    ----------
    xy_m, fe_shape, edges
        The FE mode, as :func:`mode_shape`.
    geometry : dict or None
        The test's geometry (:func:`shape_on_geometry`).
    measured : list of dict or None
        The paired measured shape's entries.
    sign : float
        Sign the measured shape is drawn with.
    title, measured_title : str
        Titles of the two panels.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    if geometry is None or measured is None:
        return mode_shape(xy_m, fe_shape, edges, title=title)
    fig = Figure(figsize=(8.0, 4.2))
    ax_fe, ax_test = fig.subplots(1, 2)
    mode_shape(xy_m, fe_shape, edges, ax=ax_fe, title=title)
    shape_on_geometry(geometry, measured, ax=ax_test, title=measured_title, sign=sign)
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.12, top=0.9, wspace=0.35)
    _log_labels(fig)
    return fig


#: Stabilization codes: marker, colour and legend text.
_CODES = {"o": ("o", "0.7", "new pole"), "f": ("x", "C1", "stable f"),
          "d": ("^", "C2", "stable f, zeta"), "s": ("s", "C0", "stable f, zeta, shape")}


def _hand_picked(ax, result: dict) -> None:
    """The analyst's choice on the diagram (``chosen_by_hand``): each kept frequency a
    triangle at the top, each dropped one a dashed line, in the legend."""
    picks = result.get("chosen_by_hand")
    if not picks:
        return
    if picks["keep_hz"]:
        ax.plot(picks["keep_hz"], [1.0] * len(picks["keep_hz"]), "v", color="C4",
                markersize=6, linestyle="none", transform=ax.get_xaxis_transform(),
                clip_on=False, label="kept by hand")
    for k, f in enumerate(picks["drop_hz"]):
        ax.axvline(f, color="0.3", linewidth=0.9, linestyle="--",
                   label="dropped by hand" if k == 0 else None)


def _indicator(ax, freq_hz: np.ndarray, curves: np.ndarray, labels: tuple[str, str],
               result: dict) -> None:
    """A mode indicator (at most three singular values, `curves` by line) on `ax`, on a log
    axis, the selected modes marked; `labels` are the first curve's legend and the y label."""
    for k, curve in enumerate(curves[:3]):
        ax.semilogy(freq_hz, np.maximum(curve, 1e-300), color=f"{0.2 + 0.25 * k:.2f}",
                    linewidth=0.8, label=labels[0] if k == 0 else f"singular value {k + 1}")
    for m in result["modes"]:
        ax.axvline(m["fn_hz"], color="C3", linewidth=0.8, alpha=0.7)
    ax.set_ylabel(labels[1])
    ax.tick_params(labelbottom=False)
    _legend(ax)


def modal(fs, result: dict, *, title: str = ""):
    """A modal analysis of an FRF set: the stabilization diagram under the set's CMIF (top), the
    AutoMAC of the shapes (middle left) and each shape's real part along the responses, with its
    interval (middle right); where the set has a geometry, each mode on it below
    (:func:`shape_on_geometry`).

    Parameters
    ----------
    fs : FRFSet
        The set, in the result's band.
    result : dict
        ``pipeline modal --json``'s object.
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    from pipeline.modal.shapes import mode_indicator

    label = f"CMIF ({fs.unit})" if fs.unit else "CMIF"
    return _modal_figure(fs.freq_hz, mode_indicator(fs), ("CMIF", label), result, title)


def oma(result: dict, *, title: str = ""):
    """An output-only modal analysis, drawn as :func:`modal` draws an FRF set's, over the
    singular values of the responses' spectral density matrix.

    Parameters
    ----------
    result : dict
        ``pipeline oma --json``'s object (its ``psd``).
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    psd = result["psd"]
    return _modal_figure(np.asarray(psd["freq_hz"]), np.asarray(psd["singular_values"]),
                         ("PSD matrix", f"SV ({psd['unit']})"), result, title)


def _bells(ax, freq_hz: np.ndarray, sv1: np.ndarray, result: dict) -> None:
    """EFDD's panel in place of the diagram: the first singular value (dB) with each mode's
    bell shaded."""
    ax.plot(freq_hz, 10 * np.log10(sv1), color="0.2", linewidth=0.9,
            label="first singular value")
    for k, (lo, hi) in enumerate(result["bells_hz"]):
        ax.axvspan(lo, hi, color=f"C{k % 10}", alpha=0.15, linewidth=0,
                   label=f"bells (MAC >= {result['bell_mac']:g})" if k == 0 else None)
    ax.set_ylabel("SV 1 (dB)")


def _modal_figure(freq_hz: np.ndarray, curves: np.ndarray, labels: tuple[str, str],
                  result: dict, title: str):
    """The figure of :func:`modal` and :func:`oma` over the mode indicator `curves`."""
    geometry = result.get("geometry")
    placed = geometry is not None and any(c.get("direction_xyz") is not None
                                          for m in result["modes"] for c in m["shape"])
    fig = Figure(figsize=(8.0, 9.4 if placed else 6.4))
    grid = fig.add_gridspec(3 if placed else 2, 2,
                            height_ratios=(1.3, 1.0, 1.1) if placed else (1.3, 1.0),
                            left=0.1, right=0.72, bottom=0.06 if placed else 0.09,
                            top=0.95 if title else 0.97, hspace=0.35, wspace=0.35)
    top = grid[0, :].subgridspec(2, 1, height_ratios=(0.55, 1.0), hspace=0.08)
    ax_c = fig.add_subplot(top[0])
    _indicator(ax_c, freq_hz, curves, labels, result)
    ax_s = fig.add_subplot(top[1], sharex=ax_c)
    if "bells_hz" in result:  # EFDD: no diagram; the first singular value and the bells
        _bells(ax_s, freq_hz, curves[0], result)
    for code, (marker, color, text) in _CODES.items():
        pts = [(p["fn_hz"], p["order"]) for p in result["stabilization"] if p["code"] == code]
        if pts:
            ax_s.plot(*zip(*pts), marker, color=color, markersize=3.5, linestyle="none",
                      mfc="none" if code == "o" else color, label=text)
    for m in result["modes"]:
        ax_s.axvline(m["fn_hz"], color="C3", linewidth=0.8, alpha=0.7)
    ax_s.plot([], [], color="C3", linewidth=0.8, label="selected modes")
    _hand_picked(ax_s, result)
    ax_s.set_xlabel("frequency (Hz)")
    if "bells_hz" not in result:
        ax_s.set_ylabel("model order")
    ax_s.set_xlim(freq_hz[0], freq_hz[-1])
    _legend(ax_s)
    ax_m = fig.add_subplot(grid[1, 0])
    mac = np.asarray(result["mac"], dtype=float)
    n = mac.shape[0]
    ax_m.imshow(mac, vmin=0, vmax=1, cmap="Greys", origin="upper")
    for i in range(n):
        for j in range(n):
            ax_m.text(j, i, f"{mac[i, j]:.2f}", ha="center", va="center", fontsize=7,
                      color="w" if mac[i, j] > 0.5 else "k")
    ax_m.set_xticks(range(n), [str(k + 1) for k in range(n)])
    ax_m.set_yticks(range(n), [str(k + 1) for k in range(n)])
    ax_m.set_title("AutoMAC", fontsize=9)
    ax_m.grid(False)
    ax_v = fig.add_subplot(grid[1, 1])
    for k, m in enumerate(result["modes"]):
        x = np.arange(1, len(m["shape"]) + 1)
        re = np.array([c["re"] for c in m["shape"]])
        err = np.array([[c["re"] - c["re_ci95"][0] for c in m["shape"]],
                        [c["re_ci95"][1] - c["re"] for c in m["shape"]]])
        ax_v.errorbar(x, re, yerr=err, color=f"C{k}", marker=".", capsize=2, linewidth=0.9,
                      label=f"mode {k + 1}: {m['fn_hz']:.4g} Hz")
    ax_v.set_xticks(x, [str(c["node"]) if c["node"] is not None else str(i + 1)
                        for i, c in enumerate(result["modes"][0]["shape"])], fontsize=6)
    ax_v.set_xlabel(f"{result.get('shape_over', 'response')} node")
    ax_v.set_ylabel("shape, real part")
    _legend(ax_v)
    if placed:  # each mode on the test's geometry
        row = grid[2, :].subgridspec(1, len(result["modes"]), wspace=0.15)
        for k, m in enumerate(result["modes"]):
            ax = fig.add_subplot(row[0, k])
            shape_on_geometry(geometry, m["shape"], ax=ax, title=f"mode {k + 1}")
            if k:
                ax.set_ylabel("")
                ax.tick_params(labelleft=False)
    _log_labels(fig)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def mode_view(result: dict, k: int, *, title: str = ""):
    """One mode of a modal or output-only analysis: its shape on the test's geometry, real part
    (solid) and imaginary part (dashed), or without a geometry both parts along the points with
    their 95 % intervals (left); its complexity plot, each component a vector in the complex
    plane, with MPC and MPD (right).

    Parameters
    ----------
    result : dict
        ``pipeline modal --json``'s or ``pipeline oma --json``'s object.
    k : int
        The mode, from 1.
    title : str
        The figure's title (default: the mode's fn and zeta with their intervals).

    Returns
    -------
    Figure
        The figure drawn on.
    """
    m = result["modes"][k - 1]
    fig = Figure(figsize=(8.0, 4.0))
    grid = fig.add_gridspec(1, 2, width_ratios=(1.35, 1.0), left=0.09, right=0.97, bottom=0.14,
                            top=0.86, wspace=0.3)
    geometry = result.get("geometry")
    ax = fig.add_subplot(grid[0, 0])
    if geometry is not None and any(c.get("direction_xyz") is not None for c in m["shape"]):
        shape_on_geometry(geometry, m["shape"], ax=ax, imaginary=True)
        ax.plot([], [], color="C1", label="real part")
        ax.plot([], [], color="C2", linestyle="--", label="imaginary part")
        ax.plot([], [], color="k", linewidth=2.5, label="95 % interval (real)")
        ax.legend(loc="best", fontsize=7)
    else:
        _parts(ax, m["shape"], result.get("shape_over", "response"))
    _complexity(fig.add_subplot(grid[0, 1]), m)
    fig.suptitle(title or f"mode {k}: fn {_with_ci(m['fn_hz'], m['fn_ci95_hz'])} Hz, zeta "
                 f"{_with_ci(m['zeta'], m['zeta_ci95'])} (95 %)", fontsize=10)
    return fig


def _with_ci(x: float, ci) -> str:
    """`x` and how far its 95 % interval reaches below and above it (``7.6 (-2.2e-06/+2.2e-06)``)."""
    return f"{x:.5g} (-{x - ci[0]:.2g}/+{ci[1] - x:.2g})"


def _parts(ax, shape: list[dict], over: str) -> None:
    """A shape's real and imaginary parts along its points, with their 95 % intervals."""
    x = np.arange(1, len(shape) + 1)
    for part, dx, color in (("re", -0.12, "C1"), ("im", 0.12, "C2")):
        v = np.array([c[part] for c in shape])
        ci = np.array([c[f"{part}_ci95"] for c in shape])
        ax.errorbar(x + dx, v, yerr=np.abs(ci.T - v), color=color, marker="o", markersize=3,
                    capsize=2, linestyle="none",
                    label="real part" if part == "re" else "imaginary part")
    ax.axhline(0.0, color="0.6", linewidth=0.8)
    ax.set_xticks(x, [_label(c, i) for i, c in enumerate(shape)], fontsize=6)
    ax.set_xlabel(f"{over} point")
    ax.set_ylabel("shape (95 % intervals)")
    ax.legend(loc="best", fontsize=7)


def _label(c: dict, i: int) -> str:
    """A shape point's label: node and direction, else its name, else its position."""
    if c.get("node") is None:
        return c.get("name") or str(i + 1)
    return f"{c['node']}{direction_label(c['dir']) if c.get('dir') else ''}"


#: The complexity plot names the components at least this share of the largest.
LABELLED = 0.25


def _complexity(ax, m: dict) -> None:
    """The complexity plot of mode `m`: each shape component from the origin in the complex
    plane (a real mode's all lie on one line), those of :data:`LABELLED` or more named, the
    unit circle, MPC and MPD."""
    z = np.array([complex(c["re"], c["im"]) for c in m["shape"]])
    z = z / (np.max(np.abs(z)) or 1.0)
    t = np.linspace(0.0, 2 * np.pi, 181)
    ax.plot(np.cos(t), np.sin(t), color="0.8", linewidth=0.8)
    for i, (c, v) in enumerate(zip(m["shape"], z)):
        ax.plot([0.0, v.real], [0.0, v.imag], color=f"C{i % 10}", linewidth=1.2)
        if abs(v) >= LABELLED:
            ax.text(v.real + 0.1 * v.real / abs(v), v.imag + 0.1 * v.imag / abs(v),
                    _label(c, i), fontsize=6, ha="center", va="center")
    ax.set_aspect("equal")
    ax.set_xlim(-1.25, 1.25)
    ax.set_ylim(-1.25, 1.25)
    ax.set_xlabel("real part")
    ax.set_ylabel("imaginary part")
    ax.set_title(f"complexity: MPC {m['mpc']:.3f}, MPD {m['mpd_deg']:.1f} deg", fontsize=9)


def _point(ch) -> str:
    """A channel as a point: node and direction where the file gives them, else its name."""
    if ch.node is None:
        return ch.name
    return f"{ch.node}{direction_label(ch.direction) if ch.direction else ''}"


#: Lines over which :func:`synthesized` takes the residual's RMS (a curve as smooth as the
#: noise's it is drawn against, and a figure a twentieth of the size of every line's).
RESIDUAL_LINES = 9
#: Past this many lines the curves of :func:`synthesized` are rasterized inside the SVG (its
#: axes and labels still vector): twelve FRFs of 2,301 lines made an SVG of 0.8 MB, 0.4 MB so.
RASTER_LINES = 500


def _moving_rms(x: np.ndarray, n: int) -> np.ndarray:
    """The RMS of |x| over `n` lines centred on each (fewer at the ends)."""
    p = np.abs(x) ** 2
    k = np.ones(min(n, p.size))
    return np.sqrt(np.convolve(p, k, mode="same") / np.convolve(np.ones_like(p), k, mode="same"))


def synthesized(fs, result: dict, *, title: str = ""):
    """Every FRF of a set over its modal model: |H| measured and synthesized, the RMS of their
    difference over :data:`RESIDUAL_LINES` lines, and the lines' noise RMS (sigma sqrt 2), one
    panel per FRF. Where the model holds, the difference lies on the noise.

    Parameters
    ----------
    fs : FRFSet
        The set, in the result's band.
    result : dict
        ``pipeline modal --json``'s object (its ``model``).
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure drawn on.

    Raises
    ------
    InputError
        A result without a model of this set's FRFs.
    """
    from pipeline.modal.globalfit import SetModel

    freq_hz = fs.freq_hz
    model = (None if result.get("model") is None else
             SetModel.from_dict(result["model"]).synthesize(freq_hz))
    if model is None or model.shape != fs.g.shape:
        raise InputError("the result holds no model of this set's FRFs (a modal result of "
                         "the same set)")
    jw = (2j * np.pi * freq_hz) ** fs.order
    measured, noise = fs.g * jw, fs.sigma * np.sqrt(2.0) * np.abs(jw)
    n = measured.shape[0]
    cols = min(n, 4)
    rows = -(-n // cols)
    fig = Figure(figsize=(8.0, 1.0 + 1.9 * rows))  # the height's inches, as below
    axs = fig.subplots(rows, cols, sharex=True, squeeze=False)
    dense = {"rasterized": freq_hz.size > RASTER_LINES}
    for k, ax in enumerate(axs.ravel()):
        if k >= n:
            ax.set_visible(False)
            continue
        ax.semilogy(freq_hz, np.abs(measured[k]), color="0.55", linewidth=1.6,
                    label="measured", **dense)
        ax.semilogy(freq_hz, np.abs(model[k]), color="C3", linewidth=0.9, linestyle="--",
                    label="synthesized", **dense)
        ax.semilogy(freq_hz, _moving_rms(measured[k] - model[k], RESIDUAL_LINES), color="C0",
                    linewidth=0.9, label=f"measured - synthesized (RMS over {RESIDUAL_LINES} "
                    "lines)", **dense)
        ax.semilogy(freq_hz, noise[k], color="k", linewidth=0.9, linestyle=":",
                    label="line noise (RMS)", **dense)
        ax.set_title(f"{_point(fs.responses[k])} / {_point(fs.references[k])}", fontsize=8)
        ax.tick_params(labelsize=7)
        if k % cols == 0:
            ax.set_ylabel(f"|H| ({fs.unit})" if fs.unit else "|H|", fontsize=8)
        if k >= n - cols:
            ax.set_xlabel("frequency (Hz)", fontsize=8)
    handles, labels = axs[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, frameon=False, fontsize=8)
    height_in = 1.0 + 1.9 * rows
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.75 / height_in,
                        top=1 - (0.45 if title else 0.2) / height_in, hspace=0.45, wspace=0.3)
    _log_labels(fig)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig
