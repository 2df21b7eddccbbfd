"""Table 6-3 (new): the roving-accelerometer and ambient modal tests of the Y-structure against
the FE.

Per measured mode (the modal analysis of each FRF set, :mod:`pipeline.modal`, or the output-only
analysis of each ambient test, :mod:`pipeline.modal.oma`): f_n and zeta
with 95 % intervals, its modal phase collinearity, the FE mode it pairs with and the frequency
difference, and the MAC of its shape against each FE mode at the measured points (the FE's
translation along each accelerometer's direction). Modes are paired by the data, with the FE
mode of the largest MAC, not by the nearest frequency; every FE mode of the deck's band stands
as a MAC column, so a mode the test misses or one it finds twice shows.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.manifest import MODAL_KINDS, Manifest
from pipeline.modal.shapes import mac
from pipeline.tables import fmt
from pipeline.tables.render import Layout, table, with_interval

TITLE = ("Table 6-3 (new). Roving-accelerometer and ambient modal tests of the Y-structure "
         "against the FE")
#: FE modes shown as MAC columns.
N_FE = 6


def fe_modes(fe: dict, path: str | Path | None = None
             ) -> tuple[np.ndarray, dict[int, dict[int, tuple[float, float]]]]:
    """The FE frequencies and {mode: {grid: (t1, t2)}} from the deck's result and its shapes
    CSV (beside the result's JSON, or at `path`).

    Parameters
    ----------
    fe : dict
        The ``pipeline fe`` result (with its ``_path``).
    path : str or Path, optional
        The shapes CSV (beside the result by default).

    Returns
    -------
    freq_hz : ndarray, shape (n,)
        FE frequencies, Hz.
    shapes : dict
        {mode: {grid: (t1, t2)}}, m/sqrt(kg).

    Raises
    ------
    InputError
        A missing or defective shapes CSV.
    """
    path = Path(path or fe["_path"].removesuffix(".json") + ".shapes.csv")
    try:
        rows = list(csv.DictReader(path.read_text(encoding="utf-8").splitlines()))
    except OSError as err:
        raise InputError(f"Table 6-3 needs the FE's mode shapes ({err})", path) from None
    shapes: dict[int, dict[int, tuple[float, float]]] = {}
    for r in rows:
        shapes.setdefault(int(r["mode"]), {})[int(r["grid"])] = (float(r["t1"]), float(r["t2"]))
    return np.array([m["freq_hz"] for m in fe["modes"]]), shapes


def fe_at_points(shape: dict[int, tuple[float, float]], points: list[dict]) -> np.ndarray:
    """An FE mode at the measured points: its translation along each point's direction.

    Parameters
    ----------
    shape : dict of int to (float, float)
        One FE mode, {grid: (t1, t2)}.
    points : list of dict
        The measured shape's entries (``node``, ``direction_xyz``).

    Returns
    -------
    ndarray, shape (len(points),)
        The FE translation at each point along its direction.
    """
    out = []
    for p in points:
        if p["node"] not in shape or abs(p["dir"] or 0) not in (1, 2):
            raise InputError(f"Table 6-3: measured point node {p['node']} direction {p['dir']} "
                             "is not a translation of an FE grid")
        sign = -1.0 if p["dir"] < 0 else 1.0
        out.append(sign * shape[p["node"]][abs(p["dir"]) - 1])
    return np.asarray(out)


def mac_against(fe_shapes: dict[int, dict[int, tuple[float, float]]], n_fe: int,
                points: list[dict]) -> list[float]:
    """The MAC of a measured shape (its ``shape`` entries) against each of the first `n_fe` FE
    modes at the measured points; the largest pairs them.

    Parameters
    ----------
    fe_shapes : dict
        {mode: {grid: (t1, t2)}}.
    n_fe : int
        FE modes compared.
    points : list of dict
        The measured shape's entries.

    Returns
    -------
    list of float
        MAC against FE modes 1..n_fe.
    """
    test = measured(points)
    return [mac(test, fe_at_points(fe_shapes[j + 1], points)) for j in range(n_fe)]


def measured(points: list[dict]) -> np.ndarray:
    """A measured shape (its ``shape`` entries of ``pipeline modal --json``) as complex values.

    Parameters
    ----------
    points : list of dict
        ``{"re", "im", ...}`` per point.

    Returns
    -------
    ndarray of complex
        The shape.
    """
    return np.array([p["re"] + 1j * p["im"] for p in points])


def _analysis(res: dict) -> str:
    """How a test's modes were found: an FRF set's modal analysis or an ambient test's SSI."""
    band = f"band {res['band_hz'][0]:g}-{res['band_hz'][1]:g} Hz"
    if res.get("method") == "oma":
        return (f"output-only analysis (SSI-cov) of {res['n_channels']} ambient responses "
                f"({res['duration_s']:g} s, {band}): {res['selection']}")
    return f"modal analysis of the FRF set ({res['n_frf']} FRFs, {band}): {res['selection']}"


def _note(res: dict) -> str:
    """What the analysis flagged (an FRF set's misfit, an ambient test's flags and refusals)."""
    if res.get("method") == "oma":
        return "; ".join(res.get("flags", []) + res.get("refused", []))
    return res["misfit"]


def _mode_cells(k: int, m: dict, res: dict, fe: dict, f_fe, fe_shapes, n_fe: int):
    """Test mode `k` (mode `m` of the test's result `res`) against the FE: its long-form CSV
    rows and its printed line."""
    macs = mac_against(fe_shapes, n_fe, m["shape"])
    pair = int(np.argmax(macs))
    diff = 100 * (m["fn_hz"] / f_fe[pair] - 1)
    base, src = f"T6-3/test{k}", res["source"]
    rows = [
        {"cell_id": f"{base}/fn_hz", "value": fmt(m["fn_hz"]), "unit": "Hz",
         "ci95_lo": fmt(m["fn_ci95_hz"][0]), "ci95_hi": fmt(m["fn_ci95_hz"][1]),
         "method": _analysis(res), "source": src, "note": _note(res)},
        {"cell_id": f"{base}/zeta", "value": fmt(m["zeta"]), "unit": "1",
         "ci95_lo": fmt(m["zeta_ci95"][0]), "ci95_hi": fmt(m["zeta_ci95"][1]),
         "method": "global maximum-likelihood fit of the set"
         if res.get("method") != "oma" else
         f"SSI-cov; interval: {res['interval']}", "source": src, "note": ""},
        {"cell_id": f"{base}/fe_mode", "value": str(pair + 1), "unit": "1",
         "method": "the FE mode of the largest MAC", "source": fe["source"],
         "note": f"MAC {macs[pair]:.4f}; FE {f_fe[pair]:.4f} Hz"},
        {"cell_id": f"{base}/df_percent", "value": fmt(diff), "unit": "%",
         "method": "100 (f_test / f_FE - 1)", "source": f"{src}; {fe['source']}",
         "note": ""}]
    rows += [{"cell_id": f"{base}/mac_fe{j + 1}", "value": fmt(v), "unit": "1",
              "method": "MAC of the measured shape and the FE mode at the measured points",
              "source": f"{src}; {fe['source']}", "note": ""} for j, v in enumerate(macs)]
    line = [str(k), "ambient" if res.get("method") == "oma" else "roving",
            with_interval(m["fn_hz"], *m["fn_ci95_hz"], ".4f"),
            with_interval(m["zeta"], *m["zeta_ci95"], ".5f"), f"{m['mpc']:.3f}",
            f"{pair + 1} ({f_fe[pair]:.4f})", f"{diff:+.2f}"] + [f"{v:.3f}" for v in macs]
    return rows, line


def build(manifest: Manifest, results: dict[str, dict]) -> tuple[list[dict], Layout]:
    """Rows of the long-form CSV and the layout of Table 6-3.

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
        A missing modal or FE result.
    """
    inputs = manifest.table_inputs("6-3")
    decks = [r for r in inputs if r.kind == "deck" and r.method == "fe"]
    sets = [r for r in inputs if r.kind in MODAL_KINDS]
    if len(decks) != 1 or not sets:
        raise InputError("Table 6-3 needs one FE deck and at least one FRF set or ambient test "
                         f"(kind frf-set or ambient) in its experiments; the manifest gives "
                         f"{len(decks)} and {len(sets)}", manifest.path)
    for r in decks + sets:
        if r.key not in results:
            raise InputError(f"Table 6-3 needs the result of {r.key!r}; not given", manifest.path)
    fe = results[decks[0].key]
    f_fe, fe_shapes = fe_modes(fe)
    n_fe = min(N_FE, f_fe.size)
    rows, lines = [], []
    for rec in sets:
        res = results[rec.key]
        for m in res["modes"]:
            cells, line = _mode_cells(len(lines) + 1, m, res, fe, f_fe, fe_shapes, n_fe)
            rows += cells
            lines.append(line)
    head = (["test mode", "test", "f_n (Hz) [95 %]", "ζ [95 %]", "MPC", "FE mode (Hz)",
             "Δf (%)"] + [f"MAC FE {j + 1}" for j in range(n_fe)])
    return rows, Layout(
        TITLE, table(lines, head), "6-3", align="r" + "c" * (len(head) - 1),
        intro="Each measured mode of the roving test (12 grid points, the coil's force as "
              "reference) from the modal analysis of its FRF set, and of the ambient test (8 "
              "accelerometers recorded together, no force measured) from its output-only "
              "analysis (SSI-cov), against this pipeline's FE of the Appendix A deck (Table "
              "6-1), paired by MAC.",
        notes=("The virtual laboratory re-creates both tests from the FE's mode shapes with "
               "Table 5-3's frequencies and damping: a MAC near 1 shows that the analysis "
               "recovers the shapes, and the frequency differences are the lab's frequencies "
               "(the thesis's measured ones) against the FE's. The ambient test's intervals "
               "are wider: 20 minutes of response to unmeasured forces hold less information "
               "than the roving test's averaged H1 over a measured force.",))
