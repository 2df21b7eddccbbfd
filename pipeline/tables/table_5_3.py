"""Table 5-3 of the thesis: the Y-structure under rate feedback (Section 5.2).

Per mode 1-4: omega_n and zeta uncontrolled and controlled, reduced by the methods the thesis
used (the logarithmic decrement of the free decays for mode 1; a modal fit of the FRFs for modes
2-4: the mode-2 run for mode 2, the 2-3 run's second mode for mode 3, the mode-4 run), and the
amplitude of each actuator's voltage at resonance (half its peak-to-peak). New cells beside it:
the damping factor zeta_c / zeta_u against the text's rounded factors (lines 924, 965).
"""

from __future__ import annotations


from pipeline.errors import InputError
from pipeline.inference import ratio_interval
from pipeline.manifest import Manifest
from pipeline.tables import agreement, fmt, printed_cells, text_values
from pipeline.tables.render import Layout, grid, with_interval

TITLE = "Table 5-3. Smart Structure Control Analysis Results"

#: mode -> (experiment id, index of the mode among the fitted ones)
SOURCES = {1: ("5.2-ystructure-mode1-free-decay", 0), 2: ("5.2-ystructure-mode2", 0),
           3: ("5.2-ystructure-mode2-3", 1), 4: ("5.2-ystructure-mode4", 0)}


def _result(results: dict, manifest: Manifest, exp_id: str, cond: str, role: str) -> dict:
    key = f"{exp_id}/{cond}.{role}"
    if key not in results:
        raise InputError(f"Table 5-3 needs the result of recording {key!r}; not given",
                         manifest.path)
    return results[key]


def mode_estimates(manifest: Manifest, results: dict) -> dict[int, dict[str, dict]]:
    """The reduced mode of each Table 5-3 column and condition: {mode: {cond: mode dict}}.

    Parameters
    ----------
    manifest : Manifest
        The campaign.
    results : dict of str to dict
        Stage results by recording key.

    Returns
    -------
    dict
        {mode: {condition: mode dict}}, each with its method, source, band, misfit and terms.

    Raises
    ------
    InputError
        A missing result or mode.
    """
    out = {}
    for mode, (exp_id, index) in SOURCES.items():
        role = "decay" if mode == 1 else "frf"
        out[mode] = {}
        for cond in ("uncontrolled", "controlled"):
            r = _result(results, manifest, exp_id, cond, role)
            if index >= len(r["modes"]):
                raise InputError(f"{r['_path']} holds {len(r['modes'])} mode(s); Table 5-3 needs "
                                 f"mode {index + 1} of it", r["_path"])
            out[mode][cond] = dict(r["modes"][index], _method=r["method"], _source=r["source"],
                                   _band=r["band_hz"], _misfit=r.get("misfit", ""),
                                   _terms=r.get("residual_terms", []))
    return out


def build(manifest: Manifest, results: dict[str, dict]) -> tuple[list[dict], Layout]:
    """Rows of the long-form CSV and the printed layout of Table 5-3.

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
    est = mode_estimates(manifest, results)
    printed = printed_cells("5-3")
    rows, view = [], {}
    _estimate_rows(est, printed, rows, view)
    _voltage_rows(manifest, results, printed, rows, view)
    _factor_rows(est, printed, rows, view)
    return rows, _layout(view)


def _method_text(m: dict) -> str:
    """How a mode's estimate was made, for its cells' method column."""
    if m["_method"] == "log-decrement":
        return (f"logarithmic decrement of the free decay ({m['n_cycles']} cycles, "
                f"Kalman/RTS-smoothed peaks), band {m['_band'][0]:g}-{m['_band'][1]:g} Hz")
    leak = ""
    if m["_terms"]:
        side = "above" if m["_terms"][0]["side"] == "upper" else "below"
        leak = (f"; residual terms to order {max(t['power'] for t in m['_terms'])} for the "
                f"mode leaking in from {side}")
    return (f"modal fit of the FRF (modes with residuals{leak}), band {m['_band'][0]:g}-"
            f"{m['_band'][1]:g} Hz")


def _estimate_rows(est: dict, printed: dict, rows: list, view: dict) -> None:
    """omega_n and zeta open and closed loop of each mode (appended to `rows` and `view`)."""
    for mode in range(1, 5):
        u = est[mode]["uncontrolled"]
        cid = f"T5-3/omega_n/mode{mode}"
        p = printed[cid]["value_printed"]
        ci = u.get("fn_ci95_hz")
        rows.append({"cell_id": cid, "value": fmt(u["fn_hz"]), "unit": "Hz",
                     "ci95_lo": fmt(ci[0]) if ci else "", "ci95_hi": fmt(ci[1]) if ci else "",
                     "printed": p, "method": _method_text(u) + " (uncontrolled)",
                     "source": u["_source"], "note": agreement(u["fn_hz"], *(ci or (None, None)), p)})
        view[cid] = (u["fn_hz"], p, ci)
        for cond in ("uncontrolled", "controlled"):
            m = est[mode][cond]
            cid = f"T5-3/zeta_{cond}/mode{mode}"
            p = printed[cid]["value_printed"]
            rows.append({"cell_id": cid, "value": fmt(m["zeta"]), "unit": "1",
                         "ci95_lo": fmt(m["zeta_ci95"][0]), "ci95_hi": fmt(m["zeta_ci95"][1]),
                         "printed": p, "method": _method_text(m), "source": m["_source"],
                         "note": agreement(m["zeta"], *m["zeta_ci95"], p) +
                         (f"; FLAG {m['_misfit']}" if m["_misfit"] else "")})
            view[cid] = (m["zeta"], p, m["zeta_ci95"])


def _voltage_rows(manifest: Manifest, results: dict, printed: dict, rows: list,
                  view: dict) -> None:
    """The actuators' voltage amplitudes of the controlled runs."""
    experiments = {mode: SOURCES[mode][0] for mode in SOURCES}
    experiments[3] = "5.2-ystructure-mode2-3"
    for act in (1, 2, 3):
        for mode in range(1, 5):
            r = _result(results, manifest, experiments[mode], "controlled", f"act{act}")
            amp = 0.5 * r["v_pp"]
            ci = (0.5 * r["v_pp_ci95"][0], 0.5 * r["v_pp_ci95"][1])
            cid = f"T5-3/Vmax_act{act}/mode{mode}"
            p = printed[cid]["value_printed"]
            q = printed[cid]["qualifier"]
            rows.append({"cell_id": cid, "value": fmt(amp), "unit": "V (amplitude)",
                         "ci95_lo": fmt(ci[0]), "ci95_hi": fmt(ci[1]),
                         "printed": f"{q}{p}", "method": "half the peak-to-peak: " + r["detail"],
                         "source": r["source"], "note": agreement(amp, *ci, p)})
            view[cid] = (amp, f"{q}{p}", None)


def _factor_rows(est: dict, printed: dict, rows: list, view: dict) -> None:
    """The control factor zeta controlled / zeta uncontrolled of each mode, against the text's
    rounded factors."""
    # the text's factors: "factor of 2" (mode 1), "28.8" and "29" (mode 2), "7.3", "5"
    text = text_values()
    factors = {m: text[f"T5-3/text_factor/mode{m}"]["value_printed"] for m in range(1, 5)}
    for mode in range(1, 5):
        zu, zc = est[mode]["uncontrolled"], est[mode]["controlled"]
        ratio, r_lo, r_hi = ratio_interval(zc, zu, f"Table 5-3's factor of mode {mode}")
        p_ratio = float(printed[f"T5-3/zeta_controlled/mode{mode}"]["value_printed"]) / float(
            printed[f"T5-3/zeta_uncontrolled/mode{mode}"]["value_printed"])
        rows.append({"cell_id": f"T5-3/factor/mode{mode}", "value": fmt(ratio), "unit": "1",
                     "ci95_lo": fmt(r_lo), "ci95_hi": fmt(r_hi), "printed": factors[mode],
                     "from_printed": fmt(p_ratio),
                     "method": "zeta_controlled / zeta_uncontrolled (new cell; the text rounds it)",
                     "source": f"{zc['_source']}; {zu['_source']}",
                     "note": f"the printed zetas give {p_ratio:.3g}; the text says "
                             f"{factors[mode]}" + (" (and 29, line 951)" if mode == 2 else "")})
        view[f"factor{mode}"] = (ratio, factors[mode])


_LAYOUT = [("omega_n (Hz)", "omega_n", ".4f"), ("zeta (uncontrolled)", "zeta_uncontrolled", ".5f"),
           ("zeta (controlled)", "zeta_controlled", ".5f"), ("V_max, act. 1 (V)", "Vmax_act1", ".1f"),
           ("V_max, act. 2 (V)", "Vmax_act2", ".1f"), ("V_max, act. 3 (V)", "Vmax_act3", ".1f")]
MODES = {1: "First Mode", 2: "Second Mode", 3: "Third Mode", 4: "Fourth Mode"}


def _cell(value: float, printed: str, ci, spec: str) -> str:
    """The value with its 95 % interval where the method gives one, the printed value in
    parentheses."""
    shown = format(value, spec) if ci is None else with_interval(value, *ci, spec)
    return f"{shown} ({printed})"


def _layout(view: dict) -> Layout:
    cells = [(label, MODES[m], _cell(*view[f"T5-3/{key}/mode{m}"], spec))
             for label, key, spec in _LAYOUT for m in MODES]
    cells += [("damping factor ζc/ζu (text)", MODES[m],
               f"{view[f'factor{m}'][0]:.2f} ({view[f'factor{m}'][1]})") for m in MODES]
    return Layout(TITLE, grid(cells, index="parameter"), "5-3",
                  intro="Reduced from the recordings, with 95 % intervals where the method gives "
                        "one; the thesis's printed value in parentheses.")
