"""The figures' common ground: the fixed style, margins and legends, plain log-axis labels,
new axes or the caller's, and saving a figure without dates or software names."""

from __future__ import annotations

import io
import textwrap
from contextlib import contextmanager
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib import font_manager
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.ticker import LogFormatter

from pipeline.errors import InputError

STYLE = {"figure.dpi": 100, "savefig.dpi": 150, "font.size": 9, "axes.grid": True,
         "grid.alpha": 0.3, "lines.linewidth": 1.2, "legend.fontsize": 8,
         "figure.figsize": (8.0, 4.2), "svg.hashsalt": "pipeline", "path.simplify": True,
         # titles at the top of their axes: no axes here has labels above it, and placing
         # them automatically measures every tick label once more per draw
         "axes.titley": 1.0,
         # an SVG's text as text (the viewer's font), not as glyph outlines: 15 % less drawing
         # time and 30 % smaller files for the report's figures, and the labels searchable
         "svg.fonttype": "none"}
STYLES = {"uncontrolled": {"color": "C0", "linestyle": "-"},
          "controlled": {"color": "C3", "linestyle": "--"}}


@contextmanager
def style():
    """The report's fixed plotting style, in Matplotlib's own fonts (:func:`_own_fonts_first`)."""
    _own_fonts_first()
    with matplotlib.rc_context(STYLE):
        yield


def _own_fonts_first() -> None:
    """Matplotlib's bundled fonts, and before any system copy of the same family. Its font list
    is cached once per machine, in the order a set of file names gave (it varies with the hash
    seed of the process that built the cache), and with the bundled fonts of whichever
    installation built it; Debian's fonts-dejavu (which Chromium brings) numbers its glyphs
    otherwise than the bundled DejaVu, so an SVG's glyph ids, and the report's bytes, depended
    on which process had built the cache. Idempotent."""
    own = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
    manager = font_manager.fontManager
    listed = {str(f.fname) for f in manager.ttflist}
    for path in sorted(own.glob("*.ttf")):
        if str(path) not in listed:
            manager.addfont(str(path))
    fonts = manager.ttflist
    order = sorted(fonts, key=lambda f: not str(f.fname).startswith(str(own)))
    if order != fonts:
        fonts[:] = order
        manager._findfont_cached.cache_clear()


#: Fixed margins (fractions of the figure) for the figures this module makes: a layout engine
#: (tight or constrained) draws every figure twice to measure it, which doubles the report's
#: drawing time; these hold the labels of the report's figures at its size and font, and the
#: legends to the right of the axes (:func:`_legend`), off the data.
MARGINS = {"left": 0.1, "right": 0.72, "bottom": 0.12, "top": 0.95, "hspace": 0.32}


#: The width of a legend's character, in units of its font size: DejaVu Sans's widest lower
#: case letters and digits are 0.6 to 0.64 em (the SVG's text is drawn in the viewer's font).
LEGEND_EM = 0.64


def _legend(ax) -> None:
    """The legend of `ax` beside it, right of the axes, so that it never covers a curve; each
    label wrapped to the width beside the axes, so that none runs off the figure."""
    size_pt = FontProperties(size=matplotlib.rcParams["legend.fontsize"]).get_size_in_points()
    room_pt = (1.0 - MARGINS["right"] - 0.02) * ax.figure.get_figwidth() * 72.0
    chars = max(12, int(room_pt / (LEGEND_EM * size_pt)))
    handles, labels = ax.get_legend_handles_labels()
    ax.legend(handles, [textwrap.fill(label, chars) for label in labels], loc="upper left",
              bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)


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


def _finish(fig, mine: bool, ax, title: str, **margins):
    """`fig` with `title` over `ax` (where given) and :func:`_layout`'s margins: the end of
    every figure function."""
    if title:
        ax.set_title(title)
    _layout(fig, mine, title=bool(title), **margins)
    return fig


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


#: The formats ``--plot`` writes, by suffix.
PLOT_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}


#: What a figure file may not carry, by format: no software name or date, so that the same data
#: give the same bytes.
METADATA = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None},
            "pdf": {"Creator": None, "CreationDate": None}}


def to_bytes(fig, fmt: str) -> bytes:
    """The file of `fig` in format `fmt` (``"png"`` at the style's 150 dpi, ``"svg"``, ``"pdf"``),
    without dates or software names.

    Parameters
    ----------
    fig : Figure
        The figure.
    fmt : {"png", "svg", "pdf"}
        The format.

    Returns
    -------
    bytes
        The file's content.
    """
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, metadata=METADATA[fmt])
    return buf.getvalue()


def save(fig, path) -> None:
    """Write `fig` to `path` atomically, its format from the suffix (PNG at 150 dpi, SVG, PDF),
    without dates or software names in the file (the same data give the same bytes).

    Parameters
    ----------
    fig : Figure
        The figure.
    path : str or Path
        The file.
    """
    from pipeline.io.atomic import atomic_path

    path = Path(path)
    fmt = PLOT_FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise InputError(f"--plot {path}: give a .png, .svg or .pdf file name")
    with style(), atomic_path(path) as tmp:
        tmp.write_bytes(to_bytes(fig, fmt))
