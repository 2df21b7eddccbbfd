"""The report: every table, the figures a reader would look at, the thesis's misprints, and
provenance (``pipeline report MANIFEST BUILD REPORTS``).

Writes ``REPORTS/report.md`` (figures linked from ``REPORTS/figures/``) and a self-contained
``REPORTS/report.html`` (figures embedded). Deterministic: fixed figure style and PNG metadata,
no dates, and provenance by content (package versions, SHA-256 of the inputs and of the
pipeline's sources) rather than by a git revision, which a committed report could never match.
"""

from __future__ import annotations

import base64
import csv
import html
import re
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np

from pipeline import plots
from pipeline.damping.fit import model_frf
from pipeline.digest import source_digest
from pipeline.errors import InputError
from pipeline.io import bdf, read_frf, read_time
from pipeline.io.atomic import write_texts, atomic_path
from pipeline.manifest import Manifest
from pipeline.progress import progress

TABLES = [("table_4_1", "Table 4-1: uniform sensor parameters (Section 4.1)"),
          ("table_4_2", "Table 4-2: linearly varying sensor parameters (Section 4.2)"),
          ("table_4_3", "Table 4-3 (new): k31 fitted to the sensor-model experiments"),
          ("table_4_4", "Table 4-4 (new): radiative cross-coupling (Section 4.3)"),
          ("table_4_5", "Table 4-5 (new): Chapter 4 modal frequencies from the data"),
          ("table_5_1", "Table 5-1: component control (Section 5.1)"),
          ("table_5_2", "Table 5-2: smart component parameters (Section 5.2)"),
          ("table_5_3", "Table 5-3: the Y-structure under rate feedback (Section 5.2)"),
          ("table_6_1", "Table 6-1: modal frequency estimates (Section 6.1)"),
          ("table_6_2", "Table 6-2 (new): closed-loop damping, simulated against measured"),
          ("table_6_3", "Table 6-3 (new): roving modal test of the Y-structure against the FE"),
          ("damping_methods", "Every damping method beside every other")]
PACKAGES = ("numpy", "scipy", "matplotlib", "pyuff", "filterpy", "pandas")
FIGURES_5_1 = {"5.1-component-mode1": ("fig5_2", "Fig. 5-2: acceleration / coil, first mode"),
               "5.1-component-mode2": ("fig5_3", "Fig. 5-3: acceleration / coil, second mode")}
FIGURES_5_2 = {"5.2-ystructure-mode2": ("fig5_10", "Fig. 5-10: film sensor 2 / coil, second mode"),
               "5.2-ystructure-mode2-3": ("fig5_12", "Fig. 5-12: film sensor 2 / coil, second "
                                                     "and third modes"),
               "5.2-ystructure-mode4": ("fig5_14", "Fig. 5-14: film sensor 2 / coil, fourth mode")}
#: The thesis figure each Chapter 4 ratio recording re-creates.
FIGURES_4 = {"4.1-uniform-sensor": ("fig4_3", "Fig. 4-3"),
             "4.2-linear-sensor": ("fig4_5", "Fig. 4-5"),
             "4.3-pvf2-actuator-crosscoupling": ("fig4_6", "Fig. 4-6"),
             "4.3-decoupling-circuit": ("fig4_9", "Fig. 4-9")}
#: The experiment whose free decays Fig. 5-8 shows.
FIGURE_5_8 = "5.2-ystructure-mode1-free-decay"
SHAPE_FIGURES = {1: "Fig. 5-7", 2: "Fig. 5-9", 3: "Fig. 5-11", 4: "Fig. 5-13"}




@dataclass(frozen=True)
class _Plot:
    """A figure to draw: the :mod:`pipeline.plots` function and its arguments. Drawing is the
    report's costly part, so the figures are described first and drawn side by side on the
    engine's workers (:func:`render`)."""

    function: str
    args: tuple
    kwargs: dict

    @classmethod
    def of(cls, function: str, *args, **kwargs) -> "_Plot":
        return cls(function, args, kwargs)


def render(plot: _Plot) -> tuple[bytes, bytes]:
    """The PNG (150 dpi) and the SVG of `plot`, in the report's style (runs in a worker or in
    this process)."""
    with plots.style():
        fig = getattr(plots, plot.function)(*plot.args, **plot.kwargs)
        return plots.to_bytes(fig, "png"), plots.to_bytes(fig, "svg")


#: Below the build folder: each figure drawn, by the digest of what it is drawn from.
FIGURE_CACHE = ".figures"


def _feed(h, obj) -> None:
    """Feed `obj` (a figure's arguments: arrays, records, results, numbers, text) to the hash
    `h`, type and content; a type it does not know is an error, never a guessed key."""
    import dataclasses
    from collections.abc import Mapping

    if isinstance(obj, np.ndarray):
        h.update(f"A{obj.dtype.str}{obj.shape}".encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(f"D{type(obj).__qualname__}".encode())
        for f in dataclasses.fields(obj):
            _feed(h, f.name)
            _feed(h, getattr(obj, f.name))
    elif isinstance(obj, Mapping):
        h.update(f"M{len(obj)}".encode())
        for k, v in obj.items():
            _feed(h, k)
            _feed(h, v)
    elif isinstance(obj, (list, tuple)):
        h.update(f"L{len(obj)}".encode())
        for v in obj:
            _feed(h, v)
    elif obj is None or isinstance(obj, (str, bool, int, float, complex, np.generic)):
        h.update(f"S{type(obj).__name__}:{obj!r};".encode())
    else:
        raise TypeError(f"a figure argument of type {type(obj).__name__} has no cache key")


@dataclass
class Drawing:
    """Figures being drawn (:func:`_start`); :meth:`files` waits for them. The campaign starts
    the report's before it builds the tables, so that the workers draw while the client builds
    them."""

    keys: list[str]
    cache: Path
    _files: list
    _todo: list[int]
    _drawing: object  # an iterator over the drawn (PNG, SVG) of the figures at `_todo`

    def files(self) -> list[tuple[bytes, bytes]]:
        """The PNG and SVG of every figure, in order, each drawn one kept in the cache; entries
        no figure uses any more are removed from it."""
        for i, (png, svg) in zip(self._todo, self._drawing):
            self._files[i] = (png, svg)
            for suffix, data in ((".png", png), (".svg", svg)):
                with atomic_path(self.cache / f"{self.keys[i]}{suffix}") as tmp:
                    tmp.write_bytes(data)
        self._todo = []
        if self.cache.is_dir():
            for old in self.cache.iterdir():
                if old.stem not in self.keys and old.suffix in (".png", ".svg"):
                    old.unlink()
        return self._files


def draw(m: Manifest, build_dir: Path, executor=None) -> tuple[list, Drawing]:
    """The figures of manifest `m`'s report, described from the stage results in `build_dir`
    ((name, caption, plot, data note) each), and their drawing started (:func:`_start`, on
    `executor`, a :class:`concurrent.futures.Executor`, where given)."""
    described = (_figures if _is_thesis(m) else _recording_figures)(m, Path(build_dir))
    return described, _start([d[2] for d in described], Path(build_dir) / FIGURE_CACHE,
                             executor)


def _start(described: list[_Plot], cache: Path, executor=None) -> Drawing:
    """Start drawing the figures `described` (on `executor` where given): each is taken from
    `cache` where the same function drew it from the same arguments with the same code (a
    campaign whose one recording changed changes one figure), drawn otherwise."""
    import hashlib

    from pipeline.digest import code_digest

    code = code_digest().encode()
    keys = []
    for p in described:
        h = hashlib.sha256(code)
        _feed(h, (p.function, p.args, p.kwargs))
        keys.append(h.hexdigest()[:32])
    files: list[tuple[bytes, bytes] | None] = []
    for key in keys:
        png, svg = cache / f"{key}.png", cache / f"{key}.svg"
        files.append((png.read_bytes(), svg.read_bytes()) if png.is_file() and svg.is_file()
                     else None)
    todo = [i for i, f in enumerate(files) if f is None]
    plots_todo = [described[i] for i in todo]
    drawing = (executor.map(render, plots_todo) if executor is not None and len(todo) > 1 else
               map(render, plots_todo))
    return Drawing(keys, cache, files, todo, drawing)


def _json(path: Path) -> dict:
    import json

    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise InputError(f"cannot read the stage result ({err})", path) from None


def _figures(m: Manifest, build: Path) -> list[tuple[str, str, "_Plot", str]]:
    """(name, caption, the plot to draw, data note) of every figure the campaign's data
    support."""
    out = []
    coupled = []
    for exp in progress(m.experiments, label="report: figures"):
        frfs = [r for r in exp.recordings if r.kind == "frf"]
        if exp.id in FIGURES_5_1 and frfs:
            name, cap = FIGURES_5_1[exp.id]
            recs, marks = [], {}
            for r in frfs:
                recs.append((read_frf(build / f"{r.key}.csv").band(*r.band_hz), r.condition))
                res = _json(build / f"{r.key}.json")["modes"][0]
                marks[r.condition] = (res["f_a_hz"], res["f_b_hz"])
            fig = _Plot.of("bode", recs, marks=marks, title=cap)
            out.append((name, cap + " (uncontrolled solid, controlled dashed; vertical lines: "
                        "the real-part extrema of Eq. 5-1)", fig, ""))
        if exp.id in FIGURES_5_2 and frfs:
            name, cap = FIGURES_5_2[exp.id]
            recs, models = [], {}
            for r in frfs:
                frf = read_frf(build / f"{r.key}.csv")
                res = _json(build / f"{r.key}.json")
                recs.append((frf, r.condition))
                models[r.condition] = model_frf(frf.freq_hz, res["modes"], res,
                                                res["motion_order"])
            fig = _Plot.of("bode", recs, models=models, title=cap)
            out.append((name, cap + " (uncontrolled solid, controlled dashed; dotted: the "
                        "fitted modal model)", fig, ""))
        decays = [r for r in exp.recordings if r.method == "log-decrement"]
        if decays and exp.id == FIGURE_5_8:  # the thesis figure, not one per decay
            items = [(read_time(build / f"{r.key}.csv"), r.condition,
                      plots.decay_fit(_json(build / f"{r.key}.json"))) for r in decays]
            fig = _Plot.of("decay", items, title="Fig. 5-8: first-mode free decays, film sensor 1")
            out.append(("fig5_8", "Fig. 5-8: free decays of the first mode (open loop top, "
                        "closed loop bottom) with the envelope of the decrement and the decay's onset", fig, ""))
        for r in (r for r in exp.recordings if r.method == "k31"):
            from pipeline.sensor import load_params

            res = _json(build / f"{r.key}.json")
            params = load_params(res["params"])
            frf = read_frf(build / f"{r.key}.csv")
            name, fig_no = FIGURES_4.get(exp.id, (f"fig_ratio_{len(out)}", "Ratio"))
            curves = plots.k31_curves(frf.freq_hz, params, res["k31"])
            fig = _Plot.of("ratio", frf, curves,
                           title=f"{fig_no}: accelerometer / {params['sensor']} film sensor")
            out.append((name, f"{fig_no}: the measured ratio Va/Vf with its coherence against "
                        "Eq. (4-3)/(4-6) at the nominal and the fitted k31", fig, ""))
        for r in (r for r in exp.recordings if r.method == "coupling"):
            res = _json(build / f"{r.key}.json")
            circuit = exp.parameters.get("circuit", {}).get("value", "none")
            coupled.append((exp.id, circuit, res))
        for r in (r for r in exp.recordings if r.method == "simulate"):
            sim = _json(build / f"{r.key}.json")
            f = np.asarray(sim["response"]["freq_hz"])
            for film, names in ((0, "Figs. 6-2 and 6-3: film sensor on beam 1"),
                                (1, "Figs. 6-4 and 6-5: film sensor on beam 2")):
                curves = {label: np.array([complex(*v) for v in sim["response"][key][film]])
                          for key, label in (("open", "open loop"),
                                             ("closed_matched", "closed loop, matched gain"))}
                fig = _Plot.of("responses", f, curves, title=names)
                out.append((f"fig6_film{film + 1}", names + ": simulated response to a "
                            "disturbance torque at the joint (point 3), open loop and closed "
                            f"loop at {sim['gain_factor_matched']:.3g} times the printed gain",
                            fig, ""))
            fig = _Plot.of("gain_sweep", np.asarray(sim["sweep"]["gain_factor"]),
                                   np.asarray(sim["sweep"]["zeta"]),
                                   [m["zeta_measured"] for m in sim["modes"]])
            out.append(("fig6_sweep", "Predicted closed-loop damping of modes 1-4 against the "
                        "controller gain (dotted: measured controlled damping)", fig, ""))
            meas = [mm for mm in sim["modes"] if "fn_measured_hz" in mm]
            fig = _Plot.of("predicted_vs_measured", 
                [mm["mode"] for mm in meas],
                {"measured, open loop": [mm["zeta_open"] for mm in meas],
                 "measured, closed loop": [mm["zeta_measured"] for mm in meas],
                 "simulated, printed gains": [mm["zeta_pred_printed"] for mm in meas],
                 "simulated, matched gain": [mm["zeta_pred_matched"] for mm in meas]},
                {"measured": [mm["fn_measured_hz"] for mm in meas],
                 "FE (Table 6-1)": [mm["fn_fe_hz"] for mm in meas],
                 "simulated closed loop, matched gain":
                 [mm["fn_pred_matched_hz"] for mm in meas]},
                title="Section 6.2: simulated against measured")
            out.append(("fig6_measured", "Section 6.2, simulated against measured: damping "
                        "ratios of each mode (top: measured open and closed loop, simulated "
                        "at the printed gains and at the gain matched to mode "
                        f"{sim['match_mode']}) and natural frequencies relative to the "
                        "measured ones (bottom)", fig, ""))
        decks = [r for r in exp.recordings if r.kind == "deck" and r.method == "fe"]
        for r in decks:
            deck = bdf.read(r.path)
            shapes = build / f"{r.key}.shapes.csv"
            rows = list(csv.DictReader(shapes.read_text().splitlines()))
            grids = sorted({int(row["grid"]) for row in rows})
            index = {g: i for i, g in enumerate(grids)}
            xy = np.zeros((len(grids), 2))
            edges = [(index[b.ga], index[b.gb]) for b in deck.bars.values()]
            edges += [(index[b.ga], index[b.gb]) for b in deck.rigid_bars.values()]
            tested = _tested_shapes(m, build, _json(build / f"{r.key}.json"), shapes)
            for k, fig_name in SHAPE_FIGURES.items():
                shape = np.zeros((len(grids), 3))
                for row in rows:
                    if int(row["mode"]) == k:
                        i = index[int(row["grid"])]
                        xy[i] = (float(row["x_m"]), float(row["y_m"]))
                        shape[i] = (float(row["t1"]), float(row["t2"]), float(row["r3"]))
                cap = (f"{fig_name}: mode {k} of the Y-structure, this pipeline's FE of the "
                       "Appendix A deck")
                if k in tested:
                    geometry, mode, value, sign, where = tested[k]
                    fig = _Plot.of("fe_and_test", xy, shape, edges, geometry, mode["shape"],
                                   sign=sign, title=f"{fig_name}: FE mode {k}",
                                   measured_title=f"measured, {mode['fn_hz']:.4g} Hz")
                    cap += (f" (left), beside the roving test's mode paired with it by MAC "
                            f"({value:.4f}; {where}, Table 6-3) on the test's geometry (right): "
                            "each measured point moved along its direction, with its 95 % "
                            "interval as a black bar; open circles are nodes without a "
                            "measurement, drawn at rest")
                else:
                    fig = _Plot.of("mode_shape", xy, shape, edges, title=f"{fig_name}: mode {k}")
                out.append((f"fig_mode{k}", cap, fig, ""))
        for r in (r for r in exp.recordings if r.kind == "frf-set"):
            out.append(_set_figure(r, build, "Roving test", " (Table 6-3)"))
    if coupled:
        f = np.asarray(coupled[0][2]["lines"]["freq_hz"])
        curves = {f"{exp_id} (circuit: {circuit})":
                  np.asarray(res["lines"]["structural_to_coupled_db"])
                  for exp_id, circuit, res in coupled
                  if np.array_equal(np.asarray(res["lines"]["freq_hz"]), f)}
        fig = _Plot.of("dominance", f, curves, title="Section 4.3: structural over coupled film "
                              "signal")
        out.append(("fig4_coupling", "Section 4.3: the structural film signal over its "
                    "radiatively coupled part, from the separation of Table 4-4, with and "
                    "without the decoupling circuit (above 0 dB the film senses the "
                    "structure)", fig, ""))
        for exp_id, circuit, res in coupled:
            if circuit == "none":
                continue
            lines = res["lines"]
            f = np.asarray(lines["freq_hz"])
            fig = _Plot.of("spectra", f, [
                ("film sensor (dB re 1 V)", {"film sensor": lines["film_spectrum_v"],
                                             "non-coherent part (noise floor)":
                                             lines["noise_floor_v"]}),
                ("accelerometer (dB re 1 V)", {"accelerometer": lines["accel_spectrum_v"]})],
                title="Fig. 4-10: spectra with the decoupling circuit")
            out.append(("fig4_10", "Fig. 4-10: spectra of the film sensor (top) and the "
                        f"accelerometer (bottom) at {res['drive_v_rms']:g} V RMS on the "
                        "actuator, with the decoupling circuit; |H| V / gamma from the "
                        "recorded FRFs and coherences", fig, ""))
    return out


# A table cell's `source`: files separated by "; ", each optionally with the parameter read from
# it ("raw/4/linear_sensor.toml: E_b", "raw/5.2/smart_components.toml [pvf2] k31: <where it is
# printed>"); that description may hold "; " itself, so a new source starts only at a file name.
_NEXT_SOURCE = re.compile(r"; (?=[^\s;:\[]+\.(?:uff|unv|csv|toml|bdf|dat|nas)\b)")
_SOURCE = re.compile(r"(?P<file>[^\s:\[]+)(?:\s*\[(?P<section>[^\]]+)\])?"
                     r"(?::\s*(?P<key>\w+)|\s+(?P<key2>\w+):)?")


def cell_sources(source: str) -> list[tuple[str, str | None]]:
    """The (file, parameter or None) pairs of a table cell's `source` text."""
    found = []
    for piece in _NEXT_SOURCE.split(source.strip()) if source.strip() else []:
        m = _SOURCE.match(piece)
        key = m["key"] or m["key2"]
        found.append((m["file"], f"{m['section']}.{key}" if m["section"] and key else key))
    return found


def _table_sections(reports: Path) -> tuple[list[tuple[str, str, str]], list[str], list[str]]:
    sections, misprints = [], []
    sources: dict[str, set[str]] = {}
    for stem, title in TABLES:
        md, csv_path = reports / "tables" / f"{stem}.md", reports / "tables" / f"{stem}.csv"
        if not md.is_file():
            continue
        sections.append((stem, title, md.read_text(encoding="utf-8")))
        for row in csv.DictReader(csv_path.read_text(encoding="utf-8").splitlines()):
            note = row.get("note", "")
            if any(k in note for k in ("inconsistency", "misprint", "truncated")):
                misprints.append(f"`{row['cell_id']}`: {note}")
            for file, key in cell_sources(row.get("source", "")):
                sources.setdefault(file, set()).update([key] if key else [])
    listed = [f"`{f}`" + (f" ({', '.join(sorted(keys))})" if keys else "")
              for f, keys in sorted(sources.items())]
    return sections, misprints, listed


def _is_thesis(m: Manifest) -> bool:
    """Whether `m` is the thesis's campaign (its experiments name the thesis's tables), which
    gets the thesis's layout; any other campaign gets the generic report."""
    return any(exp.tables for exp in m.experiments)


def _results(reports: Path) -> list[dict]:
    """The rows of ``REPORTS/results.csv`` (:mod:`pipeline.results`), as text."""
    path = Path(reports) / "results.csv"
    try:
        return list(csv.DictReader(path.read_text(encoding="utf-8").splitlines()))
    except OSError as err:
        raise InputError(f"cannot read the campaign's results ({err})", path) from None


def _figure_name(key: str) -> str:
    return "rec_" + re.sub(r"[^A-Za-z0-9_-]+", "_", key)


def _tested_shapes(m: Manifest, build: Path, fe: dict, shapes_csv: Path) -> dict[int, tuple]:
    """{FE mode: (geometry, measured mode, MAC, sign, where)} for each FE mode of
    :data:`SHAPE_FIGURES` that a measured mode of the campaign's FRF sets pairs with (the
    largest MAC, as Table 6-3 pairs them), where the set has a geometry; `sign` aligns the
    measured shape's arbitrary sign with the FE's."""
    from pipeline.tables.table_6_3 import fe_at_points, fe_modes, mac_against

    f_fe, fe_shapes = fe_modes(fe, shapes_csv)
    n_fe = min(len(fe_shapes), max(SHAPE_FIGURES))
    best: dict[int, tuple] = {}
    for rec in (r for e in m.experiments for r in e.recordings if r.kind == "frf-set"):
        path = build / f"{rec.key}.json"
        if not path.is_file():
            continue
        res = _json(path)
        if res.get("geometry") is None:
            continue
        for i, mode in enumerate(res["modes"]):
            macs = mac_against(fe_shapes, n_fe, mode["shape"])
            k = int(np.argmax(macs)) + 1
            if k in SHAPE_FIGURES and (k not in best or macs[k - 1] > best[k][2]):
                fe_k = fe_at_points(fe_shapes[k], mode["shape"])
                test = np.array([p["re"] + 1j * p["im"] for p in mode["shape"]])
                sign = 1.0 if np.real(np.vdot(fe_k, test)) >= 0 else -1.0
                best[k] = (res["geometry"], mode, macs[k - 1], sign,
                           f"{rec.key}, mode {i + 1}")
    return best


def _set_figure(rec, build: Path, what: str, where: str = "") -> tuple[str, str, "_Plot", str]:
    """The figure of an FRF set's modal analysis (:func:`pipeline.plots.modal`): the
    stabilization diagram over the sum of |H|, the AutoMAC and the shapes, from the set's file
    and its result."""
    from pipeline.modal.frfset import read_set

    res = _json(build / f"{rec.key}.json")
    band = res["band_hz"]
    cap = (f"{what}, {band[0]:g}-{band[1]:g} Hz ({res['n_frf']} FRFs): stabilization diagram "
           f"over the sum of |H|, AutoMAC and the measured mode shapes with their 95 % "
           f"intervals{where}")
    fig = _Plot.of("modal", read_set([str(rec.path)]).band(*band), res,
                   title=f"{what}, {band[0]:g}-{band[1]:g} Hz")
    return _figure_name(rec.key), cap, fig, ""


def _recording_figures(m: Manifest, build: Path) -> list[tuple[str, str, "_Plot", str]]:
    """One figure per reduced recording of a generic campaign: the figure of its method
    (:func:`pipeline.plots.stage_figure`), drawn from its ingested CSV and its result."""
    from pipeline.io import read_frf, read_time

    out = []
    for exp in m.experiments:
        for rec in exp.recordings:
            result_path, csv_path = build / f"{rec.key}.json", build / f"{rec.key}.csv"
            if rec.kind == "frf-set" and result_path.is_file():
                out.append(_set_figure(rec, build, rec.key))
                continue
            if rec.kind not in ("frf", "time") or not result_path.is_file() or \
                    not csv_path.is_file():
                continue
            res = _json(result_path)
            params = None
            if res.get("method") == "k31":
                from pipeline.sensor import load_params

                params = load_params(res["params"])
            elif res.get("method") == "coupling":
                continue  # its figures need the accelerometer's record beside it
            record = read_frf(csv_path) if rec.kind == "frf" else read_time(csv_path)
            caption = f"{rec.key}: {res.get('method', rec.method)} of `{rec.file}`"
            out.append((_figure_name(rec.key), caption,
                        _Plot.of("stage_figure", record, res, params=params, title=rec.key), ""))
    return out


def _number(row: dict, value: str, lo: str, hi: str) -> str:
    """A value with its interval (6 significant digits, more where the bounds need them)."""
    if not row[value]:
        return ""
    if not row[lo]:
        return f"{float(row[value]):.6g}"
    from pipeline.tables.render import with_interval

    return with_interval(float(row[value]), float(row[lo]), float(row[hi]))


_RESULT_HEAD = ["recording", "condition", "method", "mode", "f_n (Hz) [95 %]", "zeta [95 %]",
                "value [95 %]", "flags"]


def _generic_markdown(m: Manifest, rows: list[dict], figures: list) -> list[str]:
    """The body of a generic campaign's report: per experiment its results and figures, then
    the refused recordings with their reasons."""
    # here, not at the top: the workers import this module to draw figures, and pandas (the
    # renderer's) is the client's alone
    from pipeline.tables.render import pipe_table, table

    md = ["Every recording of the campaign with its result (95 % intervals where the method gives "
          "one) and its figure, drawn from the same data, and the recordings refused with the "
          "reason. `results.csv` beside this report holds the same numbers, one row per "
          "recording, mode and method.", "", "## Contents", ""]
    md += [f"- [{exp.title}](#exp_{_figure_name(exp.id)})" for exp in m.experiments]
    md += ["- [Refused recordings](#refused)", "- [Provenance](#provenance)", ""]
    drawn = {name: caption for name, caption, _, _ in figures}
    for exp in m.experiments:
        md += [f'<a id="exp_{_figure_name(exp.id)}"></a>', "", f"## {exp.title}", "",
               f"Experiment `{exp.id}`" + (f", section {exp.section}" if exp.section else "") +
               ".", ""]
        lines = []
        for row in (r for r in rows if r["experiment"] == exp.id):
            value = _number(row, "value", "value_ci95_lo", "value_ci95_hi")
            lines.append([row["recording"], row["condition"], row["method"], row["mode"],
                          _number(row, "fn_hz", "fn_ci95_lo_hz", "fn_ci95_hi_hz"),
                          _number(row, "zeta", "zeta_ci95_lo", "zeta_ci95_hi"),
                          value + (" " + row["unit"] if value and row["unit"] else ""),
                          row["flags"]])
        md += pipe_table(table(lines, _RESULT_HEAD)) + [""]
        for rec in exp.recordings:
            name = _figure_name(rec.key)
            if name in drawn:
                md += [f"![{drawn[name]}](figures/{name}.png)", "", f"*{drawn[name]}*", ""]
    refused = [r for r in rows if r["flags"].startswith("REFUSED")]
    md += ['<a id="refused"></a>', "", "## Refused recordings", ""]
    md += ([f"- `{r['recording']}` (`{r['source']}`): {r['flags'].removeprefix('REFUSED: ')}"
            for r in refused] or ["None: every recording was reduced."]) + [""]
    return md


def build(m: Manifest, build_dir: Path, reports: Path, executor=None,
          drawn: tuple[list, Drawing] | None = None) -> None:
    """Write the report for manifest `m` from the stage results in `build_dir` and the tables
    and ``results.csv`` in `reports`, its figures those `drawn` (started by :func:`draw`), or
    drawn here on `executor` (a :class:`concurrent.futures.Executor`) where given. The thesis's
    campaign gets the thesis's layout; any other campaign a generic report: per experiment its
    results (from ``results.csv``) and one figure per recording, and the refusals."""
    thesis = _is_thesis(m)
    described, drawing = drawn or draw(m, build_dir, executor)
    figures = [(name, caption, files, note) for (name, caption, _, note), files in
               zip(described, drawing.files())]
    sections, misprints, sources = _table_sections(Path(reports))
    src_digest = source_digest()
    versions = ", ".join(f"{p} {metadata.version(p)}" for p in PACKAGES)
    if not thesis:
        md = [f"# Data reduction: {m.title}", ""] + _generic_markdown(m, _results(reports),
                                                                       figures)
        sources = [f"`{r.path}`" for e in m.experiments for r in e.recordings]
    else:
        md = _thesis_markdown(m, sections, figures, misprints)
    md += ['<a id="provenance"></a>', "", "## Provenance", "",
           f"- Manifest: `{m.path}`; recordings and references read:"] + \
          [f"  - {s}" for s in sources] + \
          [f"- Packages: {versions}.",
           f"- Pipeline sources (SHA-256 of `pipeline/**/*.py` without the lab and the benchmarks): `{src_digest}`.",
           ("- Methods and parameters of each cell: the `method` column of its table's CSV."
            if thesis else "- Methods of each result: the `method`, `detail` and `noise_model` "
            "columns of `results.csv`."), ""]
    _write(md, figures, reports)


def _thesis_markdown(m: Manifest, sections, figures, misprints) -> list[str]:
    """The thesis's layout: its tables, the figures, the misprints found."""
    md = ["# Data reduction of the re-created thesis experiments", "",
          f"Campaign: {m.title}", "",
          "Each table gives the value reduced from the recordings with its 95 % interval and the "
          "thesis's printed value beside it. The figures are drawn from the same data.", "",
          "The recordings of `raw/` were re-created in a virtual laboratory whose true "
          "parameters are calibrated to the printed values. A reduced value that agrees with the "
          "printed one therefore shows that the estimators recover the laboratory's truth, not "
          "that the thesis was right. That each table follows its recordings, and not the "
          "printed values, is shown by the metamorphic tests (`tests/test_pipeline.py`: Tables "
          "4-3, 4-4, 4-5, 5-1, 5-3, 6-1, 6-2 and 6-3 re-created with other true damping, frequencies, "
          "k31, coupling and voltages, then reduced); that the intervals mean 95 % by the "
          "benchmarks (`make bench`). Tables 4-1, 4-2 and 5-2 are computed from the transcribed "
          "parameter files, and Table 6-1's NASTRAN column is the transcribed listing.", ""]
    md += ["## Contents", ""] + [f"- [{t}](#{s})" for s, t, _ in sections] + \
          ["- [Figures](#figures)", "- [Thesis misprints found](#misprints)",
           "- [Provenance](#provenance)", ""]
    for stem, title, text in sections:
        md += [f'<a id="{stem}"></a>', "", f"## {title}", "", text.strip(), ""]
    md += ['<a id="figures"></a>', "", "## Figures", ""]
    for name, caption, _, _ in figures:
        md += [f"![{caption}](figures/{name}.png)", "", f"*{caption}*", ""]
    md += ['<a id="misprints"></a>', "", "## Thesis misprints found", "",
           "Each is reported, not reproduced: the tables carry the recomputed value and the printed "
           "one beside it.", ""] + [f"- {x}" for x in misprints] + [""]
    return md


def _write(md: list[str], figures, reports) -> None:
    text_md = "\n".join(md) + "\n"
    fig_dir = Path(reports) / "figures"
    for name, _, (png, _svg), _ in figures:
        with atomic_path(fig_dir / f"{name}.png") as tmp:
            tmp.write_bytes(png)
    # the HTML holds each figure as SVG (vector, and the page stays one file); the PNG beside
    # the report is the fallback of a browser without SVG
    embedded = {f"figures/{name}.png": "data:image/svg+xml;base64," +
                base64.b64encode(svg).decode() for name, _, (_png, svg), _ in figures}
    write_texts({Path(reports) / "report.md": text_md,
                 Path(reports) / "report.html": to_html(text_md, embedded)})


def _inline(text: str, images: dict[str, str]) -> str:
    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    out = re.sub(r"\*([^*]+)\*", r"<em>\1</em>", out)
    out = re.sub(r"\[([^\]]+)\]\((#[^)]+)\)", r'<a href="\2">\1</a>', out)
    return out


def to_html(md: str, images: dict[str, str]) -> str:
    """A self-contained HTML page from the report's Markdown subset (headings, paragraphs,
    lists, pipe tables, images, anchors, inline code and emphasis)."""
    body, lines, i = [], md.splitlines(), 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("<a id="):
            body.append(line)
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{_inline(line[level:].strip(), images)}</h{level}>")
        elif line.startswith("!["):
            mm = re.match(r"!\[(.*)\]\((.*)\)", line)
            body.append(f'<figure><picture><source type="image/svg+xml" '
                        f'srcset="{images[mm.group(2)]}"><img src="{html.escape(mm.group(2))}" '
                        f'alt="{html.escape(mm.group(1))}"></picture></figure>')
        elif line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                cells = re.split(r"(?<!\\)\|", lines[i].strip().strip("|"))
                rows.append([c.strip().replace("\\|", "|") for c in cells])
                i += 1
            head, rest = rows[0], [r for r in rows[1:] if not set("".join(r)) <= set("-: ")]
            body.append("<table><thead><tr>" + "".join(f"<th>{_inline(c, images)}</th>"
                                                      for c in head) + "</tr></thead><tbody>")
            body += ["<tr>" + "".join(f"<td>{_inline(c, images)}</td>" for c in r) + "</tr>"
                     for r in rest]
            body.append("</tbody></table>")
            continue
        elif line.lstrip().startswith("- "):
            items = []
            while i < len(lines) and lines[i].lstrip().startswith("- "):
                items.append(f"<li>{_inline(lines[i].lstrip()[2:], images)}</li>")
                i += 1
            body.append("<ul>" + "".join(items) + "</ul>")
            continue
        elif line.strip():
            body.append(f"<p>{_inline(line, images)}</p>")
        i += 1
    style = ("body{font-family:sans-serif;max-width:70em;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;font-size:90%;margin:1em 0}"
             "td,th{border:1px solid #bbb;padding:.25em .5em}th{background:#eee}"
             "img{max-width:100%}code{background:#f4f4f4}")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<title>Data reduction report</title><style>" + style + "</style></head><body>\n" +
            "\n".join(body) + "\n</body></html>\n")
