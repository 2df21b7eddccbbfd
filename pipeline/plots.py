"""Figures from the data. Drawing only: each function takes records and results, draws on the
axes it is given (or new ones) and returns the Figure; the report assembles and saves them.

Styling is fixed (one rcParams context, no dates or paths in the output), so that the same
data give the same figure.
"""

from __future__ import annotations

from contextlib import contextmanager

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatter

from pipeline.records import FRFRecord, TimeRecord

STYLE = {"figure.dpi": 100, "savefig.dpi": 150, "font.size": 9, "axes.grid": True,
         "grid.alpha": 0.3, "lines.linewidth": 1.2, "legend.fontsize": 8,
         "figure.figsize": (8.0, 4.2), "svg.hashsalt": "pipeline", "path.simplify": True,
         # titles at the top of their axes: no axes here has labels above it, and placing
         # them automatically measures every tick label once more per draw
         "axes.titley": 1.0}
STYLES = {"uncontrolled": {"color": "C0", "linestyle": "-"},
          "controlled": {"color": "C3", "linestyle": "--"}}


@contextmanager
def style():
    """The report's fixed plotting style."""
    with matplotlib.rc_context(STYLE):
        yield


#: Fixed margins (fractions of the figure) for the figures this module makes: a layout engine
#: (tight or constrained) draws every figure twice to measure it, which doubles the report's
#: drawing time; these hold the labels of the report's figures at its size and font, and the
#: legends to the right of the axes (:func:`_legend`), off the data.
MARGINS = {"left": 0.1, "right": 0.72, "bottom": 0.12, "top": 0.95, "hspace": 0.32}


def _legend(ax, **kwargs) -> None:
    """The legend of `ax` beside it, right of the axes, so that it never covers a curve."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False,
              **kwargs)


_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076"
                                            "\u2077\u2078\u2079")


class _LogLabels(LogFormatter):
    """Tick labels of a log axis as plain text with Unicode superscripts (``10⁻³``,
    ``2×10⁻³``), which ticks Matplotlib's default labels the same way but without TeX-like
    mathtext: its parser is about a fifth of the report's drawing time. Which ticks get a label
    (decades, or the minor ticks of an axis spanning less than one) is Matplotlib's."""

    def _num_to_string(self, x, vmin, vmax):
        exponent = int(np.floor(np.log10(x) + 1e-10))
        coeff = round(x / 10.0 ** exponent)
        power = "10" + str(exponent).translate(_SUPERSCRIPT)
        return power if coeff == 1 else f"{coeff}\u00d7{power}"


def _layout(fig, mine: bool, *, title: bool = False, **margins) -> None:
    """Fixed margins and plain log-axis labels (:class:`_LogLabels`) on a figure made here
    (`mine`); a caller's own figure keeps its layout and labels."""
    if mine:
        fig.subplots_adjust(**(MARGINS | {"top": 0.92 if title else 0.97} | margins))
        _log_labels(fig)


def _log_labels(fig) -> None:
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() == "log":
                axis.set_major_formatter(_LogLabels(10.0))
                axis.set_minor_formatter(_LogLabels(10.0, labelOnlyBase=False))


def _phase_deg(h: np.ndarray) -> np.ndarray:
    """Phase in degrees, unwrapped along the lines (no 360-degree jumps drawn as steps)."""
    return np.degrees(np.unwrap(np.angle(np.asarray(h))))


def _one(ax, figsize=None):
    """The figure of the caller's axes `ax`, or a new figure with one axes; and whether the
    figure is made here (its layout is then this module's)."""
    if ax is not None:
        return ax.figure, ax, False
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(), True


def _axes(axes, n: int, sharex: bool = True):
    if axes is not None:
        return axes[0].figure, axes
    fig = Figure()  # no pyplot: no global figure state, no backend to switch
    ax = fig.subplots(n, 1, sharex=sharex, squeeze=False)
    return fig, list(ax[:, 0])


def bode(frfs: list[tuple[FRFRecord, str]], *, models: dict[str, np.ndarray] | None = None,
         marks: dict[str, tuple[float, ...]] | None = None, axes=None, title: str = ""):
    """Magnitude and phase of FRFs, one line per (record, condition); optional fitted models
    (complex arrays on each record's lines, by condition), drawn with a third panel of the
    residual |H - model|, and marked frequencies (vertical lines: real-part extrema, found
    modes)."""
    fig, panels = _axes(axes, 3 if models else 2)
    ax_m, ax_p = panels[:2]
    for frf, cond in frfs:
        st = STYLES.get(cond, {})
        ax_m.semilogy(frf.freq_hz, np.abs(frf.h), label=f"{cond} (measured)", **st)
        ax_p.plot(frf.freq_hz, _phase_deg(frf.h), **st)
        if models and cond in models:
            ax_m.semilogy(frf.freq_hz, np.abs(models[cond]), color="k", linewidth=0.7,
                          linestyle=":", label=f"{cond} (fitted model)")
            ax_p.plot(frf.freq_hz, _phase_deg(models[cond]), color="k", linewidth=0.7,
                      linestyle=":")
            panels[2].semilogy(frf.freq_hz, np.abs(frf.h - models[cond]), label=cond, **st)
        if marks and cond in marks:
            for f0 in marks[cond]:
                ax_m.axvline(f0, color=st.get("color", "k"), linewidth=0.6, alpha=0.6)
    ax_m.set_ylabel(f"|H| ({frfs[0][0].unit})")
    ax_p.set_ylabel("phase (deg)")
    if models:
        panels[2].set_ylabel(f"|H - model| ({frfs[0][0].unit})")
    panels[-1].set_xlabel("frequency (Hz)")
    _legend(ax_m)
    if title:
        ax_m.set_title(title)
    _layout(fig, axes is None, title=bool(title))
    return fig


def real_part(frf: FRFRecord, extrema: list[tuple[float, float]], *, axes=None,
              title: str = ""):
    """The real part of an FRF (top; a mobility divided by j omega, as the real-part method
    reads it) with the extrema (f_a, f_b) of each mode marked and named in the legend, and |H|
    below.

    Parameters
    ----------
    frf : FRFRecord
        The band the method read.
    extrema : list of (float, float)
        Per mode, the frequencies of the two extrema of Re H (Hz), Eq. (5-1)'s omega_a, omega_b.
    """
    fig, (ax_r, ax_m) = _axes(axes, 2)
    w = 2 * np.pi * frf.freq_hz
    h = frf.h / (1j * w) if frf.motion_order == 1 else frf.h
    ax_r.plot(frf.freq_hz, h.real, color="C0", label="Re H (measured)")
    ax_m.semilogy(frf.freq_hz, np.abs(frf.h), color="C0")
    for k, pair in enumerate(extrema):
        for f0, name, marker in zip(pair, ("f_a", "f_b"), ("v", "^")):
            y = np.interp(f0, frf.freq_hz, h.real)
            ax_r.plot([f0], [y], marker, color=f"C{k + 1}", linestyle="none",
                      label=f"{name} = {f0:.5g} Hz" + (f" (mode {k + 1})" if len(extrema) > 1
                                                       else ""))
            ax_m.axvline(f0, color=f"C{k + 1}", linewidth=0.6, alpha=0.6)
    ax_r.set_ylabel("Re H" + (" / (j omega)" if frf.motion_order == 1 else "") +
                    f" ({frf.unit}{' s' if frf.motion_order == 1 else ''})")
    ax_m.set_ylabel(f"|H| ({frf.unit})")
    ax_m.set_xlabel("frequency (Hz)")
    _legend(ax_r)
    if title:
        ax_r.set_title(title)
    _layout(fig, axes is None, title=bool(title))
    return fig


def decay(recs: list[tuple[TimeRecord, str, dict | None]], *, axes=None, title: str = ""):
    """Free decays (one panel per record), with the fitted envelope A exp(-zeta omega t) and the
    decay's onset marked where a decrement result is given ({"zeta", "fn_hz", "onset_s",
    "amplitude"} and optionally "start_s", where the envelope's amplitude was fitted)."""
    fig, axs = _axes(axes, len(recs))
    for ax, (rec, cond, fit) in zip(axs, recs):
        x = rec.values - np.median(rec.values)
        ax.plot(rec.time_s, x, linewidth=0.6, **STYLES.get(cond, {}), label=cond)
        if fit:
            t = rec.time_s[rec.time_s >= fit.get("start_s", fit["onset_s"])]
            env = fit["amplitude"] * np.exp(-fit["zeta"] * 2 * np.pi * fit["fn_hz"] *
                                           (t - t[0]))
            ax.plot(t, env, "k:", linewidth=0.9, label=f"envelope, zeta = {fit['zeta']:.4f}")
            ax.plot(t, -env, "k:", linewidth=0.9)
            ax.axvline(fit["onset_s"], color="0.4", linewidth=0.8, linestyle="--",
                       label=f"decay onset, t = {fit['onset_s']:.3g} s")
        ax.set_ylabel(f"{rec.channel.name} ({rec.unit})")
        _legend(ax)
    axs[-1].set_xlabel("time (s)")
    if title:
        axs[0].set_title(title)
    _layout(fig, axes is None, title=bool(title))
    return fig


def mode_shape(xy_m: np.ndarray, shape: np.ndarray, edges: list[tuple[int, int]], *, ax=None,
               title: str = ""):
    """A planar mode shape: undeformed frame (grey) and the deformed one (translations scaled to
    a tenth of the structure's size)."""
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
    if title:
        ax.set_title(title)
    _layout(fig, mine, title=bool(title), left=0.2, right=0.97, bottom=0.12)
    return fig


def responses(freq_hz: np.ndarray, curves: dict[str, np.ndarray], *, axes=None, title: str = "",
              ylabel: str = "|film / torque| (V/(N m))"):
    """Magnitude and phase of simulated transfer functions (label -> complex array); `ylabel`
    names the quantity and its unit (the film sensor's volts over the disturbance's N m)."""
    fig, (ax_m, ax_p) = _axes(axes, 2)
    for k, (label, h) in enumerate(curves.items()):
        st = {"color": f"C{3 * k}", "linestyle": "-" if k == 0 else "--"}
        ax_m.loglog(freq_hz, np.abs(h), label=label, **st)
        ax_p.semilogx(freq_hz, _phase_deg(h), **st)
    ax_m.set_ylabel(ylabel)
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (Hz)")
    _legend(ax_m)
    if title:
        ax_m.set_title(title)
    _layout(fig, axes is None, title=bool(title), left=0.13)
    return fig


def gain_sweep(gains: np.ndarray, zeta: np.ndarray, measured: list[float], *, ax=None):
    """Predicted damping of each mode against the controller gain factor (log-log), with the
    measured controlled damping as dotted lines."""
    fig, ax, mine = _one(ax)
    for r in range(zeta.shape[1]):
        ax.loglog(gains, zeta[:, r], color=f"C{r}", label=f"mode {r + 1}")
        ax.axhline(measured[r], color=f"C{r}", linestyle=":", linewidth=0.8)
    ax.set_xlabel("gain / printed gain")
    ax.set_ylabel("predicted damping ratio")
    _legend(ax)
    _layout(fig, mine, bottom=0.12)
    return fig


def ratio(frf: FRFRecord, curves: dict[str, np.ndarray], *, axes=None, title: str = ""):
    """A measured ratio FRF (magnitude in dB, phase, coherence) against model curves."""
    fig, (ax_m, ax_p, ax_c) = _axes(axes, 3)
    ax_m.plot(frf.freq_hz, 20 * np.log10(np.abs(frf.h)), color="C0", label="measured")
    ax_p.plot(frf.freq_hz, _phase_deg(frf.h), color="C0")
    for k, (label, h) in enumerate(curves.items()):
        st = {"color": f"C{k + 1}", "linestyle": "--" if k == 0 else ":"}
        ax_m.plot(frf.freq_hz, 20 * np.log10(np.abs(h)), label=label, **st)
        ax_p.plot(frf.freq_hz, _phase_deg(h), **st)
    if frf.coherence is not None:
        ax_c.plot(frf.freq_hz, frf.coherence, color="0.3")
    ax_m.set_ylabel(f"|Va/Vf| (dB re 1 {frf.unit})")
    ax_p.set_ylabel("phase (deg)")
    ax_c.set_ylabel("coherence")
    ax_c.set_ylim(0, 1.05)
    ax_c.set_xlabel("frequency (Hz)")
    _legend(ax_m)
    if title:
        ax_m.set_title(title)
    _layout(fig, axes is None, title=bool(title))
    return fig


def spectra(freq_hz: np.ndarray, panels: list[tuple[str, dict[str, np.ndarray]]], *, axes=None,
            title: str = ""):
    """Autospectra in dB re 1 V RMS, one panel per channel (as Fig. 4-10: film sensor on top,
    accelerometer below); each panel a dict of label -> RMS volts per line."""
    fig, axs = _axes(axes, len(panels))
    for ax, (ylabel, curves) in zip(np.atleast_1d(axs), panels):
        for k, (label, v) in enumerate(curves.items()):
            ax.plot(freq_hz, 20 * np.log10(np.maximum(np.asarray(v, dtype=float), 1e-300)),
                    color=f"C{k}", linestyle="-" if k == 0 else ":", label=label)
        ax.set_ylabel(ylabel)
        _legend(ax)
    np.atleast_1d(axs)[-1].set_xlabel("frequency (Hz)")
    if title:
        np.atleast_1d(axs)[0].set_title(title)
    _layout(fig, axes is None, title=bool(title))
    return fig


def dominance(freq_hz: np.ndarray, curves: dict[str, np.ndarray], *, ax=None, title: str = ""):
    """Structural over radiatively coupled film signal, dB, per run (0 dB: they are equal)."""
    mine = ax is None
    fig, (ax,) = _axes([ax] if ax is not None else None, 1)
    for k, (label, db) in enumerate(curves.items()):
        ax.plot(freq_hz, db, color=f"C{k}", label=label)
    ax.axhline(0.0, color="0.5", linewidth=0.8)
    ax.set_ylabel("structural / coupled (dB)")
    ax.set_xlabel("frequency (Hz)")
    _legend(ax)
    if title:
        ax.set_title(title)
    _layout(fig, mine, title=bool(title), bottom=0.12)
    return fig


def predicted_vs_measured(modes: list[int], damping: dict[str, list[float]],
                          freq_hz: dict[str, list[float]], *, axes=None, title: str = ""):
    """Per mode, damping ratios (top, log scale) and natural frequencies relative to the first
    series (bottom, %) of several sources: measured, finite elements, simulated closed loop."""
    fig, (ax_z, ax_f) = _axes(axes, 2)
    marks = "os^vD"
    n = max(len(damping), 1)
    for k, (label, z) in enumerate(damping.items()):
        x = np.asarray(modes, dtype=float) + 0.12 * (k - (n - 1) / 2)
        ax_z.semilogy(x, z, marks[k % len(marks)], color=f"C{k}", label=label, linestyle="none")
    ref = None
    for k, (label, f) in enumerate(freq_hz.items()):
        f = np.asarray(f, dtype=float)
        if ref is None:
            ref = f
        x = np.asarray(modes, dtype=float) + 0.12 * (k - (len(freq_hz) - 1) / 2)
        ax_f.plot(x, 100 * (f / ref - 1), marks[k % len(marks)], color=f"C{k}", label=label,
                  linestyle="none")
    ax_z.set_ylabel("damping ratio")
    ax_f.set_ylabel("frequency re measured (%)")
    ax_f.axhline(0.0, color="0.5", linewidth=0.8)
    ax_f.set_xticks(list(modes))
    ax_f.set_xlabel("mode")
    _legend(ax_z)
    _legend(ax_f)
    if title:
        ax_z.set_title(title)
    _layout(fig, axes is None, title=bool(title))
    return fig


def methods(record, result: dict, *, axes=None, title: str = ""):
    """Every damping estimate of one recording (``pipeline compare``'s `result`): the recording
    on top (|H| with each mode's frequency marked, or the decay), below each method's zeta with
    its 95 % interval per mode, in % of the mode's reference estimate (the first: the fit or the
    decrement); a hollow marker: the method gives no interval; a method that does not apply is
    left out."""
    fig, (ax_d, ax_z) = _axes(axes, 2, sharex=False)
    if isinstance(record, TimeRecord):
        ax_d.plot(record.time_s, record.values - np.median(record.values), color="C0",
                  linewidth=0.6)
        ax_d.set_xlabel("time (s)")
        ax_d.set_ylabel(f"{record.channel.name} ({record.unit})")
    else:
        bands = [e["band_hz"] for m in result["modes"] for e in m["estimates"] if e["band_hz"]]
        frf = record.band(min(b[0] for b in bands), max(b[1] for b in bands)) if bands else record
        ax_d.semilogy(frf.freq_hz, np.abs(frf.h), color="C0", label="measured")
        ax_d.set_xlabel("frequency (Hz)")
        ax_d.set_ylabel(f"|H| ({frf.unit})")
    names = list(dict.fromkeys(e["method"] for m in result["modes"] for e in m["estimates"]
                               if e["zeta"] is not None))
    n = len(result["modes"])
    for k, mode in enumerate(result["modes"]):
        color = f"C{k + 1}"
        if not isinstance(record, TimeRecord):
            ax_d.axvline(mode["fn_hz"], color=color, linewidth=0.8, alpha=0.7,
                         label=f"mode {k + 1}: {mode['fn_hz']:.5g} Hz")
        ref = mode["estimates"][0]
        for e in mode["estimates"]:
            if e["zeta"] is None:
                continue
            x = names.index(e["method"]) + 0.15 * (k - (n - 1) / 2)
            y = 100 * (e["zeta"] / ref["zeta"] - 1)
            ci = e["zeta_ci95"]
            if ci is None:
                ax_z.plot([x], [y], "o", mfc="none", color=color)
            else:
                lo, hi = (100 * (c / ref["zeta"] - 1) for c in ci)
                ax_z.errorbar([x], [y], yerr=[[y - lo], [hi - y]], fmt="o", color=color,
                              capsize=3)
        ax_z.plot([], [], "o", color=color,
                  label=f"mode {k + 1}, reference:\n{ref['method']} zeta = {ref['zeta']:.4g}")
    if any(e["zeta"] is not None and e["zeta_ci95"] is None for m in result["modes"]
           for e in m["estimates"]):
        ax_z.plot([], [], "o", mfc="none", color="0.3", label="no interval")
    ax_z.set_xticks(range(len(names)), names)
    ax_z.set_xlim(-0.5, len(names) - 0.5)
    ax_z.axhline(0.0, color="0.5", linewidth=0.8)
    ax_z.set_ylabel("zeta re the reference (%)")
    if not isinstance(record, TimeRecord):
        _legend(ax_d)
    _legend(ax_z)
    if title:
        ax_d.set_title(title)
    _layout(fig, axes is None, title=bool(title), hspace=0.45)
    return fig


def _plane(xyz: np.ndarray) -> tuple[int, int]:
    """The two global axes along which a geometry extends most (its drawing plane)."""
    order = np.argsort(-np.ptp(xyz, axis=0), kind="stable")
    return tuple(sorted(int(i) for i in order[:2]))


def shape_on_geometry(geometry: dict, shape: list[dict], *, ax=None, title: str = "",
                      sign: float = 1.0):
    """A measured mode shape on the test's geometry: the lines at rest (grey), the measured
    points moved along their directions by the shape's real part (scaled to a tenth of the
    structure's size), each with its 95 % interval as a bar along its direction; nodes without
    a measurement stay at rest (open circles).

    Parameters
    ----------
    geometry : dict
        ``result["geometry"]`` of ``pipeline modal --json``: nodes (``node``, ``x``, ``y``,
        ``z``) and ``lines`` (node pairs).
    shape : list of dict
        One mode's ``shape`` entries (``node``, ``re``, ``re_ci95``, ``direction_xyz``).
    sign : float
        +1 or -1: the sign the shape is drawn with (a shape's sign is arbitrary; a caller
        comparing it with another aligns it).
    """
    fig, ax, mine = _one(ax, (4.2, 4.2))
    nodes = [n["node"] for n in geometry["nodes"]]
    at = {n["node"]: np.array([n["x"], n["y"], n["z"]]) for n in geometry["nodes"]}
    xyz = np.array([at[n] for n in nodes])
    i, j = _plane(xyz)
    moved = {n: np.zeros(3) for n in nodes}
    placed = [c for c in shape if c.get("direction_xyz") is not None and c["node"] in at]
    size = float(np.ptp(xyz, axis=0).max()) or 1.0
    peak = max((abs(c["re"]) for c in placed), default=0.0)
    scale = sign * 0.1 * size / (peak if peak > 0 else 1.0)
    for c in placed:
        moved[c["node"]] = moved[c["node"]] + scale * c["re"] * np.asarray(c["direction_xyz"])
    for a, b in geometry["lines"]:
        ax.plot([at[a][i], at[b][i]], [at[a][j], at[b][j]], color="0.75", linewidth=1.0)
        pa, pb = at[a] + moved[a], at[b] + moved[b]
        ax.plot([pa[i], pb[i]], [pa[j], pb[j]], color="C1", linewidth=1.5)
    for c in placed:
        d = np.asarray(c["direction_xyz"])
        lo, hi = (at[c["node"]] + scale * v * d for v in c["re_ci95"])
        ax.plot([lo[i], hi[i]], [lo[j], hi[j]], color="k", linewidth=2.5, solid_capstyle="butt")
    rest = [n for n in nodes if not any(c["node"] == n for c in placed)]
    ax.plot([at[n][i] for n in rest], [at[n][j] for n in rest], "o", color="C1", mfc="w",
            markersize=3.5, linestyle="none")
    unit = geometry.get("length_unit", "m")
    unit = "m" if unit == "m" else "file units"
    ax.set_aspect("equal")
    ax.set_xlabel(f"{'xyz'[i]} ({unit})")
    ax.set_ylabel(f"{'xyz'[j]} ({unit})")
    if title:
        ax.set_title(title)
    _layout(fig, mine, title=bool(title), left=0.2, right=0.97, bottom=0.12)
    return fig


def fe_and_test(xy_m: np.ndarray, fe_shape: np.ndarray, edges: list[tuple[int, int]],
                geometry: dict | None, measured: list[dict] | None, *, sign: float = 1.0,
                title: str = "", measured_title: str = ""):
    """An FE mode shape (left, :func:`mode_shape`) beside the measured one paired with it
    (right, :func:`shape_on_geometry`), where there is one."""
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


def modal(fs, result: dict, *, title: str = ""):
    """A modal analysis of an FRF set: the stabilization diagram over the sum of |H| (top), the
    AutoMAC of the shapes (middle left) and each shape's real part along the responses, with its
    interval (middle right); where the set has a geometry, each mode on it below
    (:func:`shape_on_geometry`).

    Parameters
    ----------
    fs : pipeline.modal.frfset.FRFSet
        The set, in the result's band.
    result : dict
        The result as ``pipeline modal --json`` writes it
        (:meth:`pipeline.modal.analysis.ModalResult.to_dict`).
    """
    geometry = result.get("geometry")
    placed = geometry is not None and any(c.get("direction_xyz") is not None
                                          for m in result["modes"] for c in m["shape"])
    fig = Figure(figsize=(8.0, 9.4 if placed else 6.4))
    grid = fig.add_gridspec(3 if placed else 2, 2,
                            height_ratios=(1.3, 1.0, 1.1) if placed else (1.3, 1.0),
                            left=0.1, right=0.72, bottom=0.06 if placed else 0.09,
                            top=0.95 if title else 0.97, hspace=0.35, wspace=0.35)
    ax_s = fig.add_subplot(grid[0, :])
    ax_h = ax_s.twinx()
    ax_h.semilogy(fs.freq_hz, np.sum(np.abs(fs.g), axis=0), color="0.5", linewidth=0.8)
    ax_h.tick_params(axis="y", which="both", right=False, labelright=False)
    for code, (marker, color, text) in _CODES.items():
        pts = [(p["fn_hz"], p["order"]) for p in result["stabilization"] if p["code"] == code]
        if pts:
            ax_s.plot(*zip(*pts), marker, color=color, markersize=3.5, linestyle="none",
                      mfc="none" if code == "o" else color, label=text)
    for m in result["modes"]:
        ax_s.axvline(m["fn_hz"], color="C3", linewidth=0.8, alpha=0.7)
    ax_s.plot([], [], color="C3", linewidth=0.8, label="selected modes")
    ax_s.plot([], [], color="0.5", linewidth=0.8, label="sum of |H| (log)")
    ax_s.set_xlabel("frequency (Hz)")
    ax_s.set_ylabel("model order")
    ax_s.set_xlim(fs.freq_hz[0], fs.freq_hz[-1])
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
    ax_v.set_xlabel("response node")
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


def k31_curves(freq_hz: np.ndarray, params: dict, k31: float) -> dict[str, np.ndarray]:
    """The sensor model's ratio at the nominal and at the fitted k31 (Eqs. 4-3, 4-6), labelled."""
    from pipeline.sensor import ratio_model

    return {f"model, k31 = {100 * params['k31_nominal']:.0f} % (nominal)":
            ratio_model(freq_hz, params, params["k31_nominal"]),
            f"model, k31 = {100 * k31:.2f} % (fitted)": ratio_model(freq_hz, params, k31)}


def decay_fit(result: dict) -> dict:
    """What :func:`decay` draws of a decrement `result` (its JSON): the first mode's zeta, fn and
    onset, and the envelope's amplitude where the cross-check's sine fit starts."""
    mode, sine = result["modes"][0], result["cross_checks"]["sine_fit"]
    return {"zeta": mode["zeta"], "fn_hz": mode["fn_hz"], "onset_s": mode["onset_s"],
            "start_s": sine["start_s"], "amplitude": sine["amplitude"]}


def stage_figure(record, result: dict, *, params: dict | None = None, title: str = ""):
    """The figure of one stage's `result` on its `record` (``--plot``), drawn as the report draws
    that method's figures: every method's zeta with its interval (compare); an FRF with the
    fitted model and its residual (fit), Re H with the two
    extrema marked (real-part), an FRF with the found modes marked (modes); a free decay with the
    decrement's envelope and its onset; a ratio against the sensor model at the nominal and the
    fitted k31 (k31, with `params`)."""
    method = result.get("method")
    if method == "compare":
        return methods(record, result, title=title)
    if isinstance(record, TimeRecord):
        fit = None
        if method == "log-decrement":
            fit = decay_fit(result)
        return decay([(record, record.channel.name, fit)], title=title)
    if method == "k31":
        return ratio(record, k31_curves(record.freq_hz, params, result["k31"]), title=title)
    band = result.get("band_hz")
    frf = record.band(*band) if band else record
    name = frf.response.name or "H"
    models, marks = None, None
    if method == "fit":
        from pipeline.damping.fit import model_frf

        models = {name: model_frf(frf.freq_hz, result["modes"], result, result["motion_order"])}
    elif method == "real-part":
        return real_part(frf, [(m["f_a_hz"], m["f_b_hz"]) for m in result["modes"]],
                         title=title)
    elif method == "modes":
        marks = {name: tuple(m["fn_hz"] for m in result["modes"])}
    return bode([(frf, name)], models=models, marks=marks, title=title)


#: The formats ``--plot`` writes, by suffix.
PLOT_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}


#: What a figure file may not carry, by format: no software name or date, so that the same data
#: give the same bytes.
METADATA = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None},
            "pdf": {"Creator": None, "CreationDate": None}}


def to_bytes(fig, fmt: str) -> bytes:
    """The file of `fig` in format `fmt` (``"png"`` at the style's 150 dpi, ``"svg"``, ``"pdf"``),
    without dates or software names."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, metadata=METADATA[fmt])
    return buf.getvalue()


def save(fig, path) -> None:
    """Write `fig` to `path` atomically, its format from the suffix (PNG at 150 dpi, SVG, PDF),
    without dates or software names in the file (the same data give the same bytes)."""
    from pathlib import Path

    from pipeline.errors import InputError
    from pipeline.io.atomic import atomic_path

    path = Path(path)
    fmt = PLOT_FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise InputError(f"--plot {path}: give a .png, .svg or .pdf file name")
    with style(), atomic_path(path) as tmp:
        tmp.write_bytes(to_bytes(fig, fmt))
