"""The report's figures, described from the stage results in the build folder: the thesis's
figures for the thesis's campaign (:func:`_figures`), one per recording for any other
(:func:`_recording_figures`), and an FRF set's modal figure; :func:`draw` describes them and
starts drawing them (:mod:`pipeline.report.drawing`)."""

from __future__ import annotations

import csv
import os
import re
from array import array
from pathlib import Path

import numpy as np

from pipeline import plots
from pipeline.damping.tfmodel import model_frf
from pipeline.io import bdf, read_frf, read_time
from pipeline.manifest import MODAL_KINDS, Manifest
from pipeline.progress import progress
from pipeline.report.drawing import FIGURE_CACHE, Drawing, _Plot, _start
from pipeline.results import read_result as _json, recording_rows, stored_result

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





def _is_thesis(m: Manifest) -> bool:
    """Whether `m` is the thesis's campaign (its experiments name the thesis's tables), which
    gets the thesis's layout; any other campaign gets the generic report."""
    return any(exp.tables for exp in m.experiments)


def draw(m: Manifest, build_dir: Path, executor=None, described: list | None = None,
         ) -> tuple[list, Drawing, list]:
    """The figures of manifest `m`'s report, described from the stage results in `build_dir`
    ((name, caption, plot, data note) each), and their drawing started (:func:`_start`, on
    `executor`, a :class:`concurrent.futures.Executor`, where given).

    Parameters
    ----------
    m : Manifest
        The campaign.
    build_dir : Path
        The stage results.
    executor : concurrent.futures.Executor, optional
        Where figures are drawn.
    described : list of tuple, optional
        The figures, where the caller described them already (a generic campaign's
        :meth:`RecordingFigures.figures`, chosen while its results were read for results.csv).

    Returns
    -------
    described : list of tuple
        (name, caption, plot, data note) per figure.
    drawing : Drawing
        The drawing started.
    tracked : list of TrackedMode
        The monitoring campaign's tracked modes (:func:`monitored`; none for others), which
        the report's Monitoring section lists.

    Raises
    ------
    InputError
        A result a figure needs that is defective.
    """
    if described is None:
        described = (_figures if _is_thesis(m) else _recording_figures)(m, Path(build_dir))
    tracked = monitored(m, Path(build_dir))
    if tracked:
        described = list(described) + [_monitoring_figure(tracked)]
    return described, _start([d[2] for d in described], Path(build_dir) / FIGURE_CACHE,
                             executor), tracked


def _figures(m: Manifest, build: Path) -> list[tuple[str, str, "_Plot", str]]:
    """(name, caption, the plot to draw, data note) of every figure the campaign's data
    support."""
    out = []
    coupled = []
    for exp in progress(m.experiments, label="report: figures"):
        frfs = [r for r in exp.recordings if r.kind == "frf"]
        if exp.id in FIGURES_5_1 and frfs:
            out.append(_figure_5_1(exp, frfs, build))
        if exp.id in FIGURES_5_2 and frfs:
            out.append(_figure_5_2(exp, frfs, build))
        decays = [r for r in exp.recordings if r.method == "log-decrement"]
        if decays and exp.id == FIGURE_5_8:  # the thesis figure, not one per decay
            items = [(read_time(build / f"{r.key}.csv"), r.condition,
                      plots.decay_fit(_json(build / f"{r.key}.json"))) for r in decays]
            fig = _Plot.of("decay", items, title="Fig. 5-8: first-mode free decays, film sensor 1")
            out.append(("fig5_8", "Fig. 5-8: free decays of the first mode (open loop top, "
                        "closed loop bottom) with the envelope of the decrement and the decay's onset", fig, ""))
        for r in (r for r in exp.recordings if r.method == "k31"):
            out.append(_ratio_figure(exp, r, build, len(out)))
        for r in (r for r in exp.recordings if r.method == "coupling"):
            res = _json(build / f"{r.key}.json")
            circuit = exp.parameters.get("circuit", {}).get("value", "none")
            coupled.append((exp.id, circuit, res))
        for r in (r for r in exp.recordings if r.method == "simulate"):
            out += _simulation_figures(_json(build / f"{r.key}.json"))
        for r in (r for r in exp.recordings if r.kind == "deck" and r.method == "fe"):
            out += _shape_figures(m, r, build)
        for r in (r for r in exp.recordings if r.kind == "frf-set"):
            out.append(_set_figure(r, build, "Roving test", " (Table 6-3)"))
            out.append(_synthesized_figure(r, build, "Roving test", " (Table 6-3)"))
            out += _animated_figure(r, build, "Roving test", " (Table 6-3)")
        for r in (r for r in exp.recordings if r.kind == "ambient"):
            out.append(_set_figure(r, build, "Ambient test", " (Table 6-3)"))
            out += _animated_figure(r, build, "Ambient test", " (Table 6-3)")
    return out + (_coupling_figures(coupled) if coupled else [])


def _figure_5_1(exp, frfs, build: Path):
    """Table 5-1's Bode figure: the FRFs with the real-part extrema of Eq. (5-1)."""
    name, cap = FIGURES_5_1[exp.id]
    recs, marks = [], {}
    for r in frfs:
        recs.append((read_frf(build / f"{r.key}.csv").band(*r.band_hz), r.condition))
        res = _json(build / f"{r.key}.json")["modes"][0]
        marks[r.condition] = (res["f_a_hz"], res["f_b_hz"])
    fig = _Plot.of("bode", recs, marks=marks, title=cap)
    return (name, cap + " (uncontrolled solid, controlled dashed; vertical lines: "
            "the real-part extrema of Eq. 5-1)", fig, "")


def _figure_5_2(exp, frfs, build: Path):
    """Section 5.2's Bode figure: the FRFs with the fitted modal model."""
    name, cap = FIGURES_5_2[exp.id]
    recs, models = [], {}
    for r in frfs:
        frf = read_frf(build / f"{r.key}.csv")
        res = _json(build / f"{r.key}.json")
        recs.append((frf, r.condition))
        models[r.condition] = model_frf(frf.freq_hz, res["modes"], res, res["motion_order"])
    fig = _Plot.of("bode", recs, models=models, title=cap)
    return (name, cap + " (uncontrolled solid, controlled dashed; dotted: the "
            "fitted modal model)", fig, "")


def _ratio_figure(exp, r, build: Path, count: int):
    """A k31 recording's ratio against Eq. (4-3)/(4-6) at the nominal and the fitted k31
    (named after its thesis figure, or by the figures' `count` so far)."""
    from pipeline.sensor import load_params

    res = _json(build / f"{r.key}.json")
    params = load_params(res["params"])
    frf = read_frf(build / f"{r.key}.csv")
    name, fig_no = FIGURES_4.get(exp.id, (f"fig_ratio_{count}", "Ratio"))
    curves = plots.k31_curves(frf.freq_hz, params, res["k31"])
    fig = _Plot.of("ratio", frf, curves,
                   title=f"{fig_no}: accelerometer / {params['sensor']} film sensor")
    return (name, f"{fig_no}: the measured ratio Va/Vf with its coherence against "
            "Eq. (4-3)/(4-6) at the nominal and the fitted k31", fig, "")


def _simulation_figures(sim: dict) -> list:
    """Section 6.2's figures: the film sensors' simulated responses, the gain sweep and the
    simulated against the measured."""
    out = []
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
                   np.asarray(sim["sweep"]["zeta"]), [m["zeta_measured"] for m in sim["modes"]])
    out.append(("fig6_sweep", "Predicted closed-loop damping of modes 1-4 against the "
                "controller gain (dotted: measured controlled damping)", fig, ""))
    meas = [mm for mm in sim["modes"] if "fn_measured_hz" in mm]
    fig = _Plot.of(
        "predicted_vs_measured", [mm["mode"] for mm in meas],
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
    return out


def _shape_figures(m: Manifest, r, build: Path) -> list:
    """The FE deck's mode shapes of Figs. 5-7 to 5-13, each beside the roving test's mode that
    Table 6-3 pairs with it where there is one."""
    out = []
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
    return out


def _coupling_figures(coupled: list) -> list:
    """Section 4.3's figures: the structural over the coupled film signal, with and without the
    decoupling circuit, and Fig. 4-10's spectra."""
    out = []
    f = np.asarray(coupled[0][2]["lines"]["freq_hz"])
    curves = {f"{exp_id} (circuit: {circuit})":
              np.asarray(res["lines"]["structural_to_coupled_db"])
              for exp_id, circuit, res in coupled
              if np.array_equal(np.asarray(res["lines"]["freq_hz"]), f)}
    fig = _Plot.of("dominance", f, curves,
                   title="Section 4.3: structural over coupled film signal")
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
def _figure_name(key: str) -> str:
    return "rec_" + re.sub(r"[^A-Za-z0-9_-]+", "_", key)


def _tested_shapes(m: Manifest, build: Path, fe: dict, shapes_csv: Path) -> dict[int, tuple]:
    """{FE mode: (geometry, measured mode, MAC, sign, where)} for each FE mode of
    :data:`SHAPE_FIGURES` that a measured mode of the campaign's FRF sets pairs with (the
    largest MAC, as Table 6-3 pairs them), where the set has a geometry; `sign` aligns the
    measured shape's arbitrary sign with the FE's."""
    from pipeline.tables.table_6_3 import fe_at_points, fe_modes, mac_against, measured

    f_fe, fe_shapes = fe_modes(fe, shapes_csv)
    n_fe = min(len(fe_shapes), max(SHAPE_FIGURES))
    best: dict[int, tuple] = {}
    for rec in (r for e in m.experiments for r in e.recordings if r.kind in MODAL_KINDS):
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
                sign = 1.0 if np.real(np.vdot(fe_k, measured(mode["shape"]))) >= 0 else -1.0
                best[k] = (res["geometry"], mode, macs[k - 1], sign,
                           f"{rec.key}, mode {i + 1}")
    return best


def _set_figure(rec, build: Path, what: str, where: str = "") -> tuple[str, str, "_Plot", str]:
    """The figure of an FRF set's modal analysis (:func:`pipeline.plots.modal`): the
    set's CMIF over its stabilization diagram, the AutoMAC and the shapes, from the set's file
    and its result; of an ambient test's (:func:`pipeline.plots.oma`), from its result."""
    from pipeline.modal.frfset import read_set

    res = _json(build / f"{rec.key}.json")
    band = res["band_hz"]
    if rec.kind == "ambient":
        cap = (f"{what}, {band[0]:g}-{band[1]:g} Hz ({res['n_channels']} responses, "
               f"{res['duration_s']:g} s, no force): the singular values of the responses' "
               f"spectral density matrix over the SSI stabilization diagram, AutoMAC and the "
               f"mode shapes with their 95 % intervals{where}")
        fig = _Plot.of("oma", res, title=f"{what}, {band[0]:g}-{band[1]:g} Hz")
        return _figure_name(rec.key), cap, fig, ""
    cap = (f"{what}, {band[0]:g}-{band[1]:g} Hz ({res['n_frf']} FRFs): complex mode indicator "
           f"function (the singular values of the FRF matrix) over the stabilization diagram, "
           f"AutoMAC and the measured mode shapes with their 95 % intervals{where}")
    fig = _Plot.of("modal", read_set([str(rec.path)]).band(*band), res,
                   title=f"{what}, {band[0]:g}-{band[1]:g} Hz")
    return _figure_name(rec.key), cap, fig, ""


def _synthesized_figure(rec, build: Path, what: str, where: str = "") -> tuple:
    """Every FRF of a set's file over its result's model (:func:`pipeline.plots.synthesized`)."""
    from pipeline.modal.frfset import read_set

    res = _json(build / f"{rec.key}.json")
    band = res["band_hz"]
    cap = (f"{what}, {band[0]:g}-{band[1]:g} Hz{where}: each of the {res['n_frf']} measured "
           "FRFs (grey) under the one modal model fitted to them all (dashed), their "
           "difference and the lines' noise RMS; where the model holds, the difference lies "
           "on the noise")
    fig = _Plot.of("synthesized", read_set([str(rec.path)]).band(*band), res,
                   title=f"{what}, {band[0]:g}-{band[1]:g} Hz: synthesized over measured")
    return _figure_name(rec.key) + "_synthesized", cap, fig, ""


def _animated_figure(rec, build: Path, what: str, where: str = "") -> list:
    """The modes of an FRF set's or an ambient test's result moving on the test's geometry
    (:func:`pipeline.plots.animated_shapes`), where the result has a geometry; else none."""
    res = _json(build / f"{rec.key}.json")
    if res.get("geometry") is None or not res["modes"]:
        return []
    cap = (f"{what}: its modes moving on the test's geometry{where}, each measured point along "
           "its direction with its own phase (a complex shape's points pass their extremes at "
           "different times; the lines at rest in grey; open circles are nodes without a "
           "measurement, at rest); animated in a browser, the first frame (the shapes' real "
           "parts) elsewhere")
    fig = _Plot.of("animated_shapes", res["geometry"], res["modes"],
                   title=f"{what}: mode shapes moving")
    return [(_figure_name(rec.key) + "_moving", cap, fig, "")]


#: The generic report's figures of single recordings: at most this many, the flagged
#: recordings' first (in campaign order), then the others'. A campaign of more gets its trend
#: figure (:func:`_trend_figure`) besides; any recording's figure is drawn by its stage's
#: ``--plot``. One figure per recording of a monitoring campaign of 10^5 would be hours of
#: drawing and gigabytes of report.
RECORDING_FIGURES = 24


def _recording_figures(m: Manifest, build: Path) -> list[tuple[str, str, "_Plot", str]]:
    """The figures of a generic campaign: the figure of each reduced recording's method
    (:func:`pipeline.plots.stage_figure`, from its ingested CSV and its result; an FRF set's
    modal figure), at most :data:`RECORDING_FIGURES` of them, and past that many the campaign's
    trend (:class:`RecordingFigures`, fed one recording at a time: a campaign of 10^5 is read
    through once, not held)."""
    chosen = RecordingFigures(build)
    for exp in m.experiments:
        for rec in exp.recordings:
            stored = stored_result(build, rec.key)
            if stored is not None:
                res, compared = stored
                chosen.offer(rec, res, recording_rows({}, res, compared))
    return chosen.figures()


class RecordingFigures:
    """The generic report's figures chosen as the recordings' results go by, in campaign order:
    each reduced recording's own figure, the flagged recordings' first, at most
    :data:`RECORDING_FIGURES` in all, and past that many the campaign's trend. What it keeps of
    the recordings is the trend's bins (:class:`_Trend`) and the chosen ones.

    Parameters
    ----------
    build : Path
        The build folder (the recordings' ingested CSVs).
    """

    def __init__(self, build: Path):
        self.build = Path(build)
        self.kept: dict[bool, list] = {True: [], False: []}  # flagged or not: (position, rec, res)
        self.series: dict[tuple[str, int], _Trend] = {}  # the trend's, by method and mode
        self.count = 0  # recordings with a result so far

    def wants(self, rec) -> bool:
        """Whether recording `rec` (with a result) has a figure of its own: an FRF or time
        record with its ingested CSV, or an FRF set.

        Parameters
        ----------
        rec : Recording
            The recording.

        Returns
        -------
        bool
            Whether :meth:`offer` takes it.
        """
        return rec.kind in MODAL_KINDS or (rec.kind in ("frf", "time", "time-frf") and
                                         os.path.isfile(f"{self.build}/{rec.key}.csv"))

    def offer(self, rec, res: dict, rows: list[dict]) -> None:
        """Take the next recording with a result, where it has a figure of its own
        (:meth:`wants`): `rec`, its result `res` and its result rows `rows`
        (:func:`pipeline.results.recording_rows`); the others are passed over.

        Parameters
        ----------
        rec : Recording
            The recording.
        res : dict
            Its stage result.
        rows : list of dict
            Its rows.
        """
        if not self.wants(rec):
            return
        position = self.count
        self.count += 1
        for r in rows:
            if r.get("fn_hz") is not None and r.get("zeta") is not None:
                self.series.setdefault((r["method"], r["mode"]), _Trend()).add(position, r)
        if rec.kind not in MODAL_KINDS and res.get("method") == "coupling":
            return  # its figures need the accelerometer's record beside it
        group = self.kept[any(r.get("verdict") == "flagged" for r in rows)]
        if len(group) < RECORDING_FIGURES:
            group.append((position, rec, res))

    def figures(self) -> list[tuple[str, str, "_Plot", str]]:
        """The figures chosen.

        Returns
        -------
        list of tuple
            (name, caption, plot, data note) per figure, the trend first where there is one.
        """
        chosen = sorted((self.kept[True] + self.kept[False])[:RECORDING_FIGURES],
                        key=lambda c: c[0])
        out = [_recording_figure(rec, res, self.build) for _, rec, res in chosen]
        if self.count > RECORDING_FIGURES:
            out.insert(0, _trend_figure(self.series, self.count))
        return out


def _recording_figure(rec, res: dict, build: Path) -> tuple[str, str, "_Plot", str]:
    """The figure of one recording's result `res`."""
    if rec.kind in MODAL_KINDS:
        return _set_figure(rec, build, rec.key)
    params = None
    if res.get("method") == "k31":
        from pipeline.sensor import load_params

        params = load_params(res["params"])
    csv_path = build / f"{rec.key}.csv"
    record = read_frf(csv_path) if rec.kind in ("frf", "time-frf") else read_time(csv_path)
    caption = f"{rec.key}: {res.get('method', rec.method)} of `{rec.file}`"
    return (_figure_name(rec.key), caption,
            _Plot.of("stage_figure", record, res, params=params, title=rec.key), "")


#: The name of a campaign's trend figure.
TREND_FIGURE = "campaign_trend"
#: The trend's bins per series at most: past twice as many recordings, each point of the trend
#: is the mean of a bin of recordings, drawn with their range (the figure and the memory
#: stay bounded however large the campaign).
TREND_BINS = 1000
#: The trend's columns of a result row: value, interval's ends.
TREND_KEYS = (("fn_hz", "fn_ci95_lo_hz", "fn_ci95_hi_hz"), ("zeta", "zeta_ci95_lo", "zeta_ci95_hi"))


def _fmin(a: float, b: float) -> float:
    """``numpy.fmin`` of two floats (the other where one is NaN), without NumPy's cost per call
    (a campaign of 10^5 recordings makes 4 x 10^5 of them)."""
    return a if b != b or a <= b else b


def _fmax(a: float, b: float) -> float:
    """``numpy.fmax`` of two floats (:func:`_fmin`'s counterpart)."""
    return a if b != b or a >= b else b


class _Trend:
    """One series of the trend, binned as it is read: bins of `width` consecutive recordings
    (1 until more than 2 x TREND_BINS, then doubled as often as needed), each with its first
    position, its count and, for f_n and zeta, the sum, least and largest value and the lowest
    and highest interval end."""

    FIELDS = ("position", "count") + tuple(f"{q}_{s}" for q in ("fn", "zeta")
                                           for s in ("sum", "min", "max", "lo", "hi"))

    def __init__(self) -> None:
        self.width = 1
        self.bins = {f: array("d") for f in self.FIELDS}

    def add(self, position: int, row: dict) -> None:
        """Add recording `position`'s result `row` (its f_n and zeta set)."""
        b = self.bins
        values = []
        for keys in TREND_KEYS:
            v, lo, hi = (np.nan if row.get(k) is None else float(row[k]) for k in keys)
            values.append((v, lo, hi))
        if b["position"] and int(b["position"][-1]) // self.width == position // self.width:
            b["count"][-1] += 1
            for q, (v, lo, hi) in zip(("fn", "zeta"), values):
                b[f"{q}_sum"][-1] += v
                b[f"{q}_min"][-1] = min(b[f"{q}_min"][-1], v)
                b[f"{q}_max"][-1] = max(b[f"{q}_max"][-1], v)
                b[f"{q}_lo"][-1] = _fmin(b[f"{q}_lo"][-1], lo)
                b[f"{q}_hi"][-1] = _fmax(b[f"{q}_hi"][-1], hi)
            return
        b["position"].append(position)
        b["count"].append(1)
        for q, (v, lo, hi) in zip(("fn", "zeta"), values):
            for s, x in zip(("sum", "min", "max", "lo", "hi"), (v, v, v, lo, hi)):
                b[f"{q}_{s}"].append(x)
        if len(b["position"]) > 2 * TREND_BINS:
            self._merge()

    def _merge(self) -> None:
        """Double the bins' width: neighbours of the new width are combined."""
        self.width *= 2
        a = {f: np.asarray(v) for f, v in self.bins.items()}
        group = (a["position"].astype(np.int64) // self.width)
        starts = np.flatnonzero(np.r_[True, group[1:] != group[:-1]])
        out = {"position": a["position"][starts], "count": np.add.reduceat(a["count"], starts)}
        for q in ("fn", "zeta"):
            out[f"{q}_sum"] = np.add.reduceat(a[f"{q}_sum"], starts)
            out[f"{q}_min"] = np.minimum.reduceat(a[f"{q}_min"], starts)
            out[f"{q}_max"] = np.maximum.reduceat(a[f"{q}_max"], starts)
            out[f"{q}_lo"] = np.fmin.reduceat(a[f"{q}_lo"], starts)
            out[f"{q}_hi"] = np.fmax.reduceat(a[f"{q}_hi"], starts)
        self.bins = {f: array("d", out[f].tolist()) for f in self.FIELDS}

    def group(self, label: str) -> dict:
        """The series as :func:`pipeline.plots.campaign_trend` draws it."""
        a = {f: np.asarray(v) for f, v in self.bins.items()}
        n = a["count"]
        out = {"label": label, "index": a["position"].astype(int), "width": self.width,
               "n": int(n.sum())}
        for q, key in (("fn", "fn_hz"), ("zeta", "zeta")):
            out[key] = a[f"{q}_sum"] / n
            unit = "_hz" if q == "fn" else ""
            out[f"{q}_lo{unit}"], out[f"{q}_hi{unit}"] = a[f"{q}_lo"], a[f"{q}_hi"]
            out[f"{q}_min{unit}"], out[f"{q}_max{unit}"] = a[f"{q}_min"], a[f"{q}_max"]
        return out


#: Ambient recordings a campaign needs for its monitoring section (tracked modes, bands, alarms).
MONITORING_MIN = 3
MONITORING_FIGURE = "monitoring"


def monitored(m: Manifest, build: Path) -> list:
    """The modes of a monitoring campaign's ambient recordings tracked over them
    (:func:`pipeline.modal.tracking.track`); none for fewer than :data:`MONITORING_MIN`.

    Parameters
    ----------
    m : Manifest
        The campaign.
    build : Path
        The stage results.

    Returns
    -------
    list of TrackedMode
    """
    from pipeline.modal.tracking import track

    recs = [r for e in m.experiments for r in e.recordings if r.kind == "ambient"]
    if len(recs) < MONITORING_MIN:
        return []
    return track([(r.key, _json(build / f"{r.key}.json")) for r in recs
                  if (build / f"{r.key}.json").is_file()])


def _monitoring_figure(tracked: list) -> tuple[str, str, "_Plot", str]:
    """Each tracked mode's f_n and zeta over the ambient recordings, with their intervals and
    the band of normal variation (dotted)."""
    groups = []
    for k, t in enumerate(tracked, start=1):
        pts = t.points
        groups.append({"label": f"mode {k} ({t.reference_fn_hz:.4g} Hz)",
                       "index": np.array([p.index for p in pts], dtype=int),
                       "fn_hz": np.array([p.fn_hz for p in pts]),
                       "fn_lo_hz": np.array([p.fn_ci95_hz[0] for p in pts]),
                       "fn_hi_hz": np.array([p.fn_ci95_hz[1] for p in pts]),
                       "zeta": np.array([p.zeta for p in pts]),
                       "zeta_lo": np.array([p.zeta_ci95[0] for p in pts]),
                       "zeta_hi": np.array([p.zeta_ci95[1] for p in pts]),
                       "fn_band_hz": np.array([p.fn_band_hz for p in pts]).reshape(-1, 2),
                       "zeta_band": np.array([p.zeta_band for p in pts]).reshape(-1, 2)})
    caption = ("Monitoring: each tracked mode's f_n and zeta over the ambient recordings in "
               "campaign order, with their 95 % intervals and the band of normal variation of "
               "the training records (dotted; at each recording's covariates where the "
               "campaign states them)")
    return MONITORING_FIGURE, caption, _Plot.of("campaign_trend", groups), ""


def _trend_figure(series: dict, n: int) -> tuple[str, str, "_Plot", str]:
    """The trend of f_n and zeta over the campaign's `n` recordings: one series per method and
    mode (`series`: its :class:`_Trend` by (method, mode))."""
    groups = [t.group(f"{method}, mode {mode}") for (method, mode), t in sorted(series.items())]
    width = max((g["width"] for g in groups), default=1)
    binned = (f"; past {2 * TREND_BINS} recordings of a series, each point is the mean of a "
              f"bin of up to {width} consecutive ones, the dark band their range and the bars "
              "the range of their intervals" if width > 1 else "")
    caption = (f"The campaign's trend: f_n and zeta of its {n} reduced recordings in campaign "
               "order, with their 95 % intervals, by method and mode" + binned +
               f" (the figures of single recordings below are at most {RECORDING_FIGURES}, the "
               "flagged ones first)")
    return TREND_FIGURE, caption, _Plot.of("campaign_trend", groups), ""
