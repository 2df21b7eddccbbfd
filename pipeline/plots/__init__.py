"""Figures from the data. Drawing only: each function takes records and results, draws on the
axes it is given (or new ones) and returns the Figure; the report assembles and saves them.

Styling is fixed (one rcParams context, no dates or paths in the output), so that the same
data give the same figure.
"""

from __future__ import annotations

from pipeline.plots.animated import animated_shapes
from pipeline.plots.base import (MARGINS, METADATA, PLOT_FORMATS, STYLE, STYLES, save, style,
                                 to_bytes)
from pipeline.plots.frf import (bode, dominance, gain_sweep, methods, predicted_vs_measured,
                                ratio, real_part, responses, spectra)
from pipeline.plots.shapes import (fe_and_test, modal, mode_shape, mode_view, oma,
                                   shape_on_geometry, synthesized)
from pipeline.plots.stage import campaign_trend, decay, decay_fit, k31_curves, stage_figure

__all__ = ["MARGINS", "METADATA", "PLOT_FORMATS", "STYLE", "STYLES", "animated_shapes", "bode", "campaign_trend",
           "decay", "decay_fit", "dominance", "fe_and_test", "gain_sweep", "k31_curves",
           "methods", "modal", "mode_shape", "mode_view", "oma", "predicted_vs_measured", "ratio", "real_part",
           "responses", "save", "shape_on_geometry", "spectra", "stage_figure", "style",
           "synthesized", "to_bytes"]
