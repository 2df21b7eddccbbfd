"""Table 5-1 of the thesis: component control of the cantilever (Section 5.1).

Rows: omega_a and omega_b (Hz; the extrema of Re H, Eq. 5-1), zeta, the peak-to-peak feedback
voltage, and the damping factor R = zeta_controlled / zeta_uncontrolled; columns: first and
second mode, each uncontrolled and controlled. Every value is reduced from the recordings; the
printed value stands beside it, and where the thesis derived a cell from others (zeta, R) the
value recomputed from its printed inputs is given too, so that misprints show.
"""

from __future__ import annotations


from pipeline.inference import ratio_interval
from pipeline.damping.realpart import zeta_from_extrema
from pipeline.errors import InputError
from pipeline.manifest import Manifest
from pipeline.tables import agreement, fmt, printed_cells
from pipeline.tables.render import Layout, grid, with_interval

TITLE = "Table 5-1. Experimental Results for Component Control Analysis"
COLS = [(1, "uncontrolled"), (1, "controlled"), (2, "uncontrolled"), (2, "controlled")]
MODE_NAMES = {1: "First Mode", 2: "Second Mode"}


def _ratio_ci(zc: dict, zu: dict) -> tuple[float, float, float]:
    """R = zeta_c / zeta_u with a 95 % interval from the two intervals (log-normal, independent)."""
    return ratio_interval(zc, zu, "Table 5-1's damping factor R")


def _results_for(manifest: Manifest, results: dict[str, dict]) -> dict[tuple[int, str, str], dict]:
    found = {}
    for rec in manifest.table_inputs("5-1"):
        if rec.key not in results:
            raise InputError(f"Table 5-1 needs the result of recording {rec.key!r}; not given",
                             manifest.path)
        mode = manifest.experiment(rec.experiment).mode
        found[(mode, rec.condition, rec.role)] = results[rec.key]
    for mode, cond in COLS:
        if (mode, cond, "frf") not in found:
            raise InputError(f"Table 5-1 needs an FRF of mode {mode}, {cond}; the manifest has "
                             "none", manifest.path)
    return found


def build(manifest: Manifest, results: dict[str, dict]) -> tuple[list[dict], Layout]:
    """Rows of the long-form CSV and the printed layout of Table 5-1.

    Parameters
    ----------
    manifest : Manifest
        The campaign.
    results : dict of str to dict
        Stage results by recording key.

    Returns
    -------
    rows : list of dict
        The long-form CSV rows.
    layout : Layout
        The printed table.

    Raises
    ------
    InputError
        A result the table needs that is missing or defective.
    """
    found = _results_for(manifest, results)
    t = _Cells(printed_cells("5-1"))
    _extrema_cells(t, found)
    _zeta_cells(t, found)
    _feedback_cells(t, found, manifest)
    _ratio_cells(t, found)
    return t.rows, _layout(t.cell, t.rows)


class _Cells:
    """The table's long-form rows and each cell's value, interval and printed value, as they
    are added."""

    def __init__(self, printed: dict):
        self.printed, self.rows, self.cell = printed, [], {}

    def pf(self, cell_id: str) -> float:
        """The printed value of `cell_id`."""
        return float(self.printed[cell_id]["value_printed"])

    def add(self, cell_id: str, value: float, unit: str, ci, method: str, source: str,
            from_printed: float | None = None, note: str | None = None) -> None:
        """A cell: its row, with its agreement with the printed value unless `note` says more."""
        p = self.printed[cell_id]["value_printed"]
        lo, hi = (ci if ci is not None else (None, None))
        text = note if note is not None else agreement(value, lo, hi, p)
        self.rows.append({"cell_id": cell_id, "value": fmt(value), "unit": unit,
                          "ci95_lo": fmt(lo), "ci95_hi": fmt(hi), "printed": p,
                          "from_printed": fmt(from_printed), "method": method, "source": source,
                          "note": text})
        self.cell[cell_id] = {"value": value, "ci": ci, "printed": p}


def _extrema_cells(t: _Cells, found: dict) -> None:
    """omega_a and omega_b: the extrema of Re H."""
    for key in ("omega_a", "omega_b"):
        for mode, cond in COLS:
            r = found[(mode, cond, "frf")]
            m = r["modes"][0]
            name = "f_a" if key == "omega_a" else "f_b"
            t.add(f"T5-1/{key}/mode{mode}/{cond}", m[f"{name}_hz"], "Hz", m[f"{name}_ci95_hz"],
                  f"extremum of Re H ({r['form']}, local rational interpolant), band "
                  f"{r['band_hz'][0]:g}-{r['band_hz'][1]:g} Hz", r["source"])


def _zeta_cells(t: _Cells, found: dict) -> None:
    """zeta by Eq. (5-1), checked against Eq. (5-1) on the printed extrema."""
    printed = t.printed
    for mode, cond in COLS:
        r = found[(mode, cond, "frf")]
        m = r["modes"][0]
        cid = f"T5-1/zeta/mode{mode}/{cond}"
        recomputed = float(zeta_from_extrema(t.pf(f"T5-1/omega_a/mode{mode}/{cond}"),
                                             t.pf(f"T5-1/omega_b/mode{mode}/{cond}")))
        note = None
        if round(recomputed, len(printed[cid]["value_printed"].split(".")[1])) != t.pf(cid):
            note = (f"thesis inconsistency: Eq. (5-1) on the printed "
                    f"{printed[f'T5-1/omega_a/mode{mode}/{cond}']['value_printed']}/"
                    f"{printed[f'T5-1/omega_b/mode{mode}/{cond}']['value_printed']} Hz gives "
                    f"{recomputed:.5f}, not {printed[cid]['value_printed']}: the printed zeta "
                    f"comes from unrounded extrema. Reduced here from omega_b = "
                    f"{m['f_b_hz']:.4f} Hz: {m['zeta']:.5f}; "
                    + agreement(m["zeta"], *m["zeta_ci95"], printed[cid]["value_printed"]))
        t.add(cid, m["zeta"], "1", m["zeta_ci95"], f"Eq. (5-1); {r['ci_method']}", r["source"],
              from_printed=recomputed, note=note)


def _feedback_cells(t: _Cells, found: dict, manifest: Manifest) -> None:
    """The controlled runs' actuator voltage (peak-to-peak)."""
    for mode in (1, 2):
        r = found.get((mode, "controlled", "actuator"))
        if r is None:
            raise InputError(f"Table 5-1 needs the actuator voltage of mode {mode}, controlled",
                             manifest.path)
        t.add(f"T5-1/feedback/mode{mode}/controlled", r["v_pp"], "V (peak-to-peak)",
              r["v_pp_ci95"], r["detail"], r["source"])


def _ratio_cells(t: _Cells, found: dict) -> None:
    """R = zeta controlled / zeta uncontrolled, checked against the printed zetas' ratio."""
    for mode in (1, 2):
        zc = found[(mode, "controlled", "frf")]["modes"][0]
        zu = found[(mode, "uncontrolled", "frf")]["modes"][0]
        value, lo, hi = _ratio_ci(zc, zu)
        cid = f"T5-1/R/mode{mode}"
        from_printed = t.pf(f"T5-1/zeta/mode{mode}/controlled") / t.pf(
            f"T5-1/zeta/mode{mode}/uncontrolled")
        note = None
        if round(from_printed, 3) != t.pf(cid):
            note = (f"thesis inconsistency: the printed zetas give R = {from_printed:.3f}, not "
                    f"{t.printed[cid]['value_printed']}, which follows from unrounded zetas. "
                    f"Reduced here: {value:.3f}; " + agreement(value, lo, hi,
                                                                t.printed[cid]["value_printed"]))
        t.add(cid, value, "1", (lo, hi), "zeta_controlled / zeta_uncontrolled; interval from the "
              "two zeta intervals (independent, log-normal)",
              f"{found[(mode, 'controlled', 'frf')]['source']}; "
              f"{found[(mode, 'uncontrolled', 'frf')]['source']}", from_printed=from_printed,
              note=note)


_ROWS = [("omega_a", "ω_a (Hz)", ".4f"), ("omega_b", "ω_b (Hz)", ".4f"), ("zeta", "ζ", ".5f")]


def _layout(cell: dict, rows: list[dict]) -> Layout:
    def text(c: dict, spec: str) -> str:
        return f"{with_interval(c['value'], *c['ci'], spec)} ({c['printed']})"

    cells = [(label, (MODE_NAMES[mode], cond), text(cell[f"T5-1/{key}/mode{mode}/{cond}"], spec))
             for key, label, spec in _ROWS for mode, cond in COLS]
    for mode in (1, 2):
        cells += [("feedback (V peak-to-peak)¹", (MODE_NAMES[mode], "controlled"),
                   text(cell[f"T5-1/feedback/mode{mode}/controlled"], ".1f")),
                  ("d. factor, R¹", (MODE_NAMES[mode], "controlled"),
                   text(cell[f"T5-1/R/mode{mode}"], ".3f"))]
    notes = ["¹ The thesis prints these cells across both columns of the mode."]
    misprints = [r for r in rows if r["note"].startswith("thesis inconsistency")]
    if misprints:
        notes.append("Notes:\n\n" + "\n".join(f"- `{r['cell_id']}`: {r['note']}" for r in misprints))
    return Layout(TITLE, grid(cells, index="parameter",
                              columns=[(MODE_NAMES[m], c) for m, c in COLS]), "5-1",
                  intro="Reduced from the recordings; the thesis's printed value in parentheses, the "
                        "95 % interval in brackets.", notes=tuple(notes))
