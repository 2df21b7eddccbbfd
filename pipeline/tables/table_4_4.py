"""Table 4-4 (new): radiative cross-coupling of Section 4.3, with and without the decoupling
circuit.

Per run (the manifest parameter ``circuit``: ``none`` or the differential circuit of Fig. 4-7):
the coupling transfer from actuator voltage to sensor voltage (dB re 1 V/V, phase), k31 from the
same separation, the film channel's noise floor (median non-coherent output at the drive level),
the bands where the structural signal dominates the coupled one, the first minimum of tip motion
(printed: 51.6 Hz, line 796) and the structural-to-coupled ratio there and at 66.5 Hz (where
line 796 says the film works again); then the rejection the circuit buys.

The thesis's "-75 dB" (line 796: the circuit cannot reject the radiative noise "when the
signal-to-noise ratio falls below -75 dB") names no reference. With Table 4-2's parameters the
structural film signal never exceeds about -70 dB re the actuator voltage (the mode-1 peak at 1 %
damping), so it cannot be a ratio to the actuator voltage; it is kept beside the circuit's
measured limit and not reproduced.
"""

from __future__ import annotations

import numpy as np

from pipeline.errors import InputError
from pipeline.manifest import Manifest
from pipeline.tables import fmt, text_values
from pipeline.tables.render import Layout, table, with_interval

TITLE = "Table 4-4 (new). Radiative cross-coupling between the PVF2 actuator and sensor films"


def _text(key: str) -> str:
    """A value the Section 4.3 text states for the decoupled run (line 796)."""
    return text_values()[f"T4-4/{key}"]["value_printed"]


def _at(r: dict, f_hz: float) -> float:
    lines = r["lines"]
    i = int(np.argmin(np.abs(np.asarray(lines["freq_hz"]) - f_hz)))
    return float(lines["structural_to_coupled_db"][i])


def _bands(r: dict) -> str:
    return "; ".join(f"{lo:g}-{hi:g}" for lo, hi in r["dominant_bands_hz"]) or "none"


def build(manifest: Manifest, results: dict[str, dict]):
    """Rows of the long-form CSV and the printed layout of Table 4-4.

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
    runs = _runs(manifest, results)
    rows, lines = [], []
    tip_printed, film_hz = _text("tip_minimum_hz"), float(_text("film_works_hz"))
    for exp, circuit, r in runs:
        rows += _run_rows(exp.id, circuit, r, tip_printed, film_hz)
        scr_min = [_at(r, f) for f in r["tip_minima_hz"][:1]]
        line = [exp.id, circuit, with_interval(r["coupling_db"], *r["coupling_db_ci95"], ".1f"),
                f"{r['coupling_phase_deg']:.1f}",
                f"{100 * r['k31']:.2f}", f"{20 * np.log10(r['noise_floor_median_v']):.1f}",
                _bands(r), (f"{r['tip_minima_hz'][0]:g} ({scr_min[0]:+.1f} dB)" if scr_min else "-"),
                f"{_at(r, film_hz):+.1f}"]
        lines.append(line)
    more, tail = _rejection([r for _, c, r in runs if c == "none"],
                            [r for _, c, r in runs if c != "none"])
    rows += more
    head = ["experiment", "circuit", "coupling (dB re 1 V/V) [95 %]", "phase (deg)", "k31 (%)",
            "noise floor (dB re 1 V)", "structural dominates (Hz)", "tip-motion minimum (Hz)",
            "struct./coupled at 66.5 Hz (dB)"]
    return rows, Layout(TITLE, table(lines, head), "4-4", notes=tail, align="llcccclcc")


def _runs(manifest: Manifest, results: dict[str, dict]) -> list:
    """(experiment, circuit, coupling result) of every recording Table 4-4 reduces."""
    runs = []
    for exp in manifest.experiments:
        if "4-4" not in exp.tables:
            continue
        recs = [r for r in exp.recordings if r.method == "coupling"]
        if not recs:
            raise InputError(f"experiment {exp.id!r} feeds Table 4-4 but has no recording with "
                             "the method 'coupling'", manifest.path)
        for rec in recs:
            if rec.key not in results:
                raise InputError(f"Table 4-4 needs the result of {rec.key!r}", manifest.path)
            circuit = exp.parameters.get("circuit", {}).get("value", "none")
            runs.append((exp, circuit, results[rec.key]))
    return runs


def _run_rows(exp_id: str, circuit: str, r: dict, tip_printed: str, film_hz: float) -> list:
    """The long-form rows of one coupling run."""
    base = f"T4-4/{exp_id}"
    src = r["source"]
    scr_min = [_at(r, f) for f in r["tip_minima_hz"][:1]]
    return [
        {"cell_id": f"{base}/coupling_db", "value": fmt(r["coupling_db"]), "unit": "dB re 1 V/V",
         "ci95_lo": fmt(r["coupling_db_ci95"][0]), "ci95_hi": fmt(r["coupling_db_ci95"][1]),
         "method": "weighted least squares: Vf/V = k31^2 K Va/V + c P (buffer high-pass P)",
         "source": src, "note": f"circuit {circuit}; phase {r['coupling_phase_deg']:.1f} deg; "
                                f"reduced chi-square {r['chi2_reduced']:.2f}"},
        {"cell_id": f"{base}/coupling_phase_deg", "value": fmt(r["coupling_phase_deg"]),
         "unit": "deg", "method": "phase of c", "source": src, "note": ""},
        {"cell_id": f"{base}/k31", "value": fmt(100 * r["k31"]), "unit": "%",
         "ci95_lo": fmt(100 * r["k31_ci95"][0]), "ci95_hi": fmt(100 * r["k31_ci95"][1]),
         "method": "structural scale of the same fit", "source": src,
         "note": "every line, the coupled ones included (compare Table 4-3)"},
        {"cell_id": f"{base}/noise_floor_db",
         "value": fmt(20 * np.log10(r["noise_floor_median_v"])), "unit": "dB re 1 V RMS",
         "method": f"median non-coherent film output |H| V sqrt((1-g2)/g2) at "
                   f"V = {r['drive_v_rms']:g} V RMS", "source": src, "note": ""},
        {"cell_id": f"{base}/structural_dominates_hz", "value": _bands(r), "unit": "Hz",
         "method": "lines where |k31^2 K Va/V| > |c P|", "source": src, "note": ""},
        {"cell_id": f"{base}/tip_minimum_hz",
         "value": fmt(r["tip_minima_hz"][0]) if r["tip_minima_hz"] else "",
         "unit": "Hz", "printed": tip_printed if circuit != "none" else "",
         "method": "first local minimum of |Va/V|, at least 10 dB deep",
         "source": r["accelerometer_source"],
         "note": (f"structural-to-coupled ratio there {scr_min[0]:+.1f} dB; all minima: "
                  + ", ".join(f"{v:g}" for v in r["tip_minima_hz"]) + " Hz")
         if scr_min else "no minimum in the band"},
        {"cell_id": f"{base}/structural_to_coupled_66.5_db", "value": fmt(_at(r, film_hz)),
         "unit": "dB", "method": "structural over coupled film signal at the nearest line",
         "source": src, "note": "line 796: at 66.5 Hz the film sensor functions (decoupled)"}]


def _rejection(without: list, with_: list) -> tuple[list, tuple]:
    """The rejection the circuit buys and its limit (rows and the table's note), where the
    table has a run without the circuit and one with it."""
    rows = []
    tail = ()
    if without and with_:
        a, b = without[0], with_[0]
        rej = a["coupling_db"] - b["coupling_db"]
        half = np.hypot(np.diff(a["coupling_db_ci95"])[0], np.diff(b["coupling_db_ci95"])[0]) / 2
        rows += [
            {"cell_id": "T4-4/rejection_db", "value": fmt(rej), "unit": "dB",
             "ci95_lo": fmt(rej - half), "ci95_hi": fmt(rej + half),
             "method": "coupling without the circuit minus coupling with it",
             "source": f"{a['source']}; {b['source']}", "note": ""},
            {"cell_id": "T4-4/circuit_limit_db", "value": fmt(b["coupling_db"]),
             "unit": "dB re the actuator voltage", "printed": "-75",
             "method": "with the circuit, the structural film signal must exceed the residual "
                       "coupling: this level re the actuator voltage",
             "source": b["source"],
             "note": "line 796 names no reference for its -75 dB; under Table 4-2 the structural "
                     "signal never exceeds about -70 dB re the actuator voltage, so the printed "
                     "value is not a ratio to it and is not reproduced"}]
        tail = (f"Rejection bought by the circuit: {rej:.1f} dB (95 % {rej - half:.1f} to "
                f"{rej + half:.1f}). With it the film must exceed {b['coupling_db']:.1f} dB re the "
                "actuator voltage (the thesis's -75 dB, line 796, names no reference).",)
    return rows, tail
