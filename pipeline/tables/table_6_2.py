"""Table 6-2 (new): closed-loop damping predicted by the Section 6.2 simulation against the
measured controlled damping of Table 5-3.

Per mode 1-4: the FE frequency, the open-loop damping (measured, uncontrolled), the predicted
closed-loop damping at the printed gains (Eqs. 5-2, 6-9), at the gain that matches the measured
damping of mode 2 (the mode the experimenters set the gains at, line 924), the measured
controlled damping and the ratio, and the phase of the band-pass at the mode (90 degrees is
ideal rate feedback).
"""

from __future__ import annotations

from pipeline.errors import InputError
from pipeline.manifest import Manifest
from pipeline.tables import fmt
from pipeline.tables.render import Layout, table

TITLE = "Table 6-2 (new). Closed-loop damping: simulation of Section 6.2 against measurement"


def build(manifest: Manifest, results: dict[str, dict]) -> tuple[list[dict], Layout]:
    """Rows of the long-form CSV and the printed layout of Table 6-2.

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
    sims = [r for r in manifest.table_inputs("6-2") if r.method == "simulate"]
    if len(sims) != 1 or sims[0].key not in results:
        raise InputError("Table 6-2 needs the result of one simulation", manifest.path)
    sim = results[sims[0].key]
    g = sim["gain_factor_matched"]
    rows, lines = [], []
    for m in sim["modes"]:
        rows += _mode_rows(m, g, sim["source"])
        lines.append((m["mode"], m, m["zeta_pred_matched"] / m["zeta_measured"]))
    remarks = _remarks(sim, rows)
    values = [[str(k), f"{m['fn_fe_hz']:.4f}", f"{m['zeta_open']:.5f}",
               f"{m['zeta_pred_printed']:.6f}", f"{m['zeta_pred_matched']:.5f}",
               f"{m['zeta_measured']:.5f}", f"{ratio:.3g}", f"{m['bandpass_phase_deg']:.2f}"]
              for k, m, ratio in lines]
    head = ["mode", "f_n FE (Hz)", "ζ open loop", "ζ predicted, printed gains",
            "ζ predicted, matched gain", "ζ measured", "predicted / measured",
            "band-pass phase (deg)"]
    return rows, Layout(TITLE, table(values, head), "6-2", align="rccccccc",
                        intro=f"Closed-loop poles of the FE modes 1-4 under the three component "
                              f"controllers; matched gain = {g:.3g} x printed.",
                        notes=("Remarks checked:\n\n" + "\n".join(f"- {r}" for r in remarks),))


def _mode_rows(m: dict, g: float, src: str) -> list[dict]:
    """The long-form rows of one simulated mode `m` at the matched gain factor `g`."""
    k = m["mode"]
    ratio = m["zeta_pred_matched"] / m["zeta_measured"]
    cells = [
        ("fn_fe", m["fn_fe_hz"], "Hz", "this pipeline's FE (Table 6-1)"),
        ("zeta_open", m["zeta_open"], "1", "measured, uncontrolled (Table 5-3): the open loop"),
        ("zeta_pred_printed", m["zeta_pred_printed"], "1",
         "closed-loop pole at the printed gains (band-pass 100 s/(s+3000)^2, amplifier 100, "
         "m = 1.11e-7 N m/V, 32 V/rad)"),
        ("zeta_pred_matched", m["zeta_pred_matched"], "1",
         f"closed-loop pole at {g:.3g} times the printed gain (matches mode 2's measured "
         "damping)"),
        ("zeta_measured", m["zeta_measured"], "1", "measured, controlled (Table 5-3)"),
        ("ratio", ratio, "1", "predicted (matched gain) / measured"),
        ("bandpass_phase", m["bandpass_phase_deg"], "deg",
         "phase of Eq. (5-2) at the FE frequency; 90 is ideal rate feedback"),
    ]
    # the measured cells name the recordings Table 5-3 reduced them from; the others the
    # deck the simulation solved
    measured = m.get("measured_sources", {})
    sources = {"zeta_open": measured.get("uncontrolled", src),
               "zeta_measured": measured.get("controlled", src)}
    return [{"cell_id": f"T6-2/{name}/mode{k}", "value": fmt(value), "unit": unit,
             "method": method, "source": sources.get(name, src), "note": ""}
            for name, value, unit, method in cells]


def _remarks(sim: dict, rows: list[dict]) -> list[str]:
    """The thesis's remarks on the simulation, checked; the gain factor's row appended to
    `rows` and each remark put in the note of the cell it is about."""
    src = sim["source"]
    g = sim["gain_factor_matched"]
    by = {m["mode"]: m for m in sim["modes"]}
    added = {k: by[k]["zeta_pred_matched"] - by[k]["zeta_open"] for k in by}
    least = min(added, key=added.get)
    rows.append({"cell_id": "T6-2/gain_factor", "value": fmt(g), "unit": "1",
                 "method": "bisection: the gain factor at which the predicted damping of mode 2 "
                           "equals the measured one", "source": src,
                 "note": "the printed gains predict almost no added damping (see "
                         "zeta_pred_printed); the measured damping needs this factor more"})
    remarks = [
        f"mode 1 least controllable (thesis): the matched simulation adds the least damping to "
        f"mode {least} ({added[least]:.2g})" + (" - confirmed" if least == 1 else
                                                 " - not confirmed"),
        f"mode 4 attenuation predicted larger than measured (thesis): predicted "
        f"{by[4]['zeta_pred_matched']:.3g} against {by[4]['zeta_measured']:.3g}" +
        (" - confirmed" if by[4]["zeta_pred_matched"] > by[4]["zeta_measured"] else
         " - not confirmed"),
        f"band-pass phase at mode 4: {by[4]['bandpass_phase_deg']:.2f} deg, a lag of "
        f"{90 - by[4]['bandpass_phase_deg']:.2f} deg from ideal rate feedback (the text says "
        "nearly 15; Eq. 5-2 as printed gives this)",
    ]
    for r in rows:
        if r["cell_id"] == "T6-2/ratio/mode4":
            r["note"] = remarks[1]
        if r["cell_id"] == f"T6-2/zeta_pred_matched/mode{least}":
            r["note"] = remarks[0]
        if r["cell_id"] == "T6-2/bandpass_phase/mode4":
            r["note"] = remarks[2]
    return remarks
