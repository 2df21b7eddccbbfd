"""Table 6-1 of the thesis: modal frequency estimates, NASTRAN against experiment (Section 6.1).

Per mode 1-10: NASTRAN's frequency from its printed real-eigenvalue listing (Appendix A, misprints
corrected), this pipeline's own FE frequency from the same deck (new cells ``T6-1/fe/modeK``),
the experimental frequency and the error |f_NASTRAN - f_exp| / f_exp. The experimental
frequencies are Table 5-3's, reduced from the Y-structure recordings; for a campaign without
them the table says so and emits no number. The error recomputed from the printed frequencies
stands beside the printed error, so the thesis's own inconsistencies show (mode 4 prints 9.79 %
for 6.53 %).
"""

from __future__ import annotations

import math

from pipeline.errors import InputError
from pipeline.io.listing import read_eigenvalues
from pipeline.manifest import Manifest
from pipeline.tables import agreement, fmt, printed_cells
from pipeline.tables.render import Layout, table

TITLE = "Table 6-1. Modal Frequency Estimates"
N_MODES = 10
EXPERIMENT_PENDING = ("not reduced: the Y-structure recordings (Section 5.2, Table 5-3) are not in "
                      "this campaign")



#: relative rounding of the FE's frequencies in float64 (see :func:`_against_listing`)
FE_ROUNDING = 1e-6


def _against_listing(f_fe: float, lm) -> str:
    """The FE's frequency against the listing's, to the precision either can claim.

    The listing prints 7 digits (half a unit of the last is 0.5-5e-7 of the value), and the FE's
    own rounding is about 1e-7 (its stiffness has a condition number of about 1e11, and CPUs of
    other kinds round differently there): a difference below 1e-6 or below half a unit of the
    listing's last digit is reported as agreement, not as a number.
    """
    rel = f_fe / lm.cycles_hz - 1
    mantissa = lm.printed["cycles"].strip().lower().split("e")[0].lstrip("+-")
    digits = sum(c.isdigit() for c in mantissa.lstrip("0."))
    half_unit = 0.5 * 10 ** (math.floor(math.log10(abs(lm.cycles_hz))) - digits + 1) / abs(
        lm.cycles_hz)
    if abs(rel) <= max(half_unit, FE_ROUNDING):
        return (f"|FE / NASTRAN - 1| < {max(half_unit, FE_ROUNDING):.0e}: agrees to the "
                f"listing's {digits} printed digits and the FE's rounding")
    return f"FE / NASTRAN - 1 = {rel:+.1e}"


def _truncates(value: float, printed: str) -> bool:
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    scale = 10 ** decimals
    return int(value * scale) / scale == float(printed) and round(value, decimals) != float(printed)


def build(manifest: Manifest, results: dict[str, dict]) -> tuple[list[dict], Layout]:
    """Rows of the long-form CSV and the printed layout of Table 6-1.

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
    fe, listed, listing, experiment = _inputs(manifest, results)
    printed = printed_cells("6-1")
    rows: list[dict] = []
    view: dict[int, dict] = {}
    for k in range(1, N_MODES + 1):
        lm = listed[k]
        p = printed[f"T6-1/nastran/mode{k}"]["value_printed"]
        rows.append(_nastran_row(k, lm, p, str(listing.path)))
        f_fe = fe["modes"][k - 1]["freq_hz"]
        rows.append({"cell_id": f"T6-1/fe/mode{k}", "value": fmt(f_fe), "unit": "Hz",
                     "method": f"this pipeline's planar frame FE of the deck, {fe['mass']} mass",
                     "source": fe["source"],
                     "note": f"{_against_listing(f_fe, lm)} (new cell; the thesis prints "
                             "NASTRAN only)"})
        pe = printed[f"T6-1/experiment/mode{k}"]["value_printed"]
        perr = printed[f"T6-1/error/mode{k}"]["value_printed"]
        measured = pe not in ("-", "")
        f_exp = experiment[k]["fn_hz"] if (measured and experiment and k in experiment) else None
        e_note = ("not measured (a dash in the thesis)" if not measured else
                  EXPERIMENT_PENDING if f_exp is None else agreement(f_exp, None, None, pe))
        rows.append({"cell_id": f"T6-1/experiment/mode{k}", "value": fmt(f_exp),
                     "unit": "Hz" if measured else "", "printed": pe,
                     "method": "Table 5-3 omega_n (reduced)" if measured else "",
                     "source": experiment[k]["_source"] if f_exp is not None else "",
                     "note": e_note})
        error_row, error, from_printed = _error_row(k, lm, p, pe, perr, f_exp)
        rows.append(error_row)
        view[k] = {"nastran": lm.cycles_hz, "fe": f_fe, "p_n": p, "p_e": pe, "p_err": perr,
                   "err_fp": from_printed, "exp": f_exp, "err": error}
    return rows, _layout(view, rows)


def _inputs(manifest: Manifest, results: dict[str, dict]):
    """The FE result, the listing's modes by number, the listing's recording and Table 5-3's
    uncontrolled estimates by mode (None where the table has no measured inputs)."""
    inputs = manifest.table_inputs("6-1")
    decks = [r for r in inputs if r.kind == "deck"]
    listings = [r for r in inputs if r.kind == "listing"]
    if len(decks) != 1 or len(listings) != 1:
        raise InputError("Table 6-1 needs one FE deck and one NASTRAN eigenvalue listing in its "
                         f"experiments; the manifest gives {len(decks)} and {len(listings)}",
                         manifest.path)
    deck, listing = decks[0], listings[0]
    experiment = None
    if [r for r in inputs if r.kind in ("frf", "time")]:
        from pipeline.tables.table_5_3 import mode_estimates

        experiment = {k: v["uncontrolled"] for k, v in mode_estimates(manifest, results).items()}
    if deck.key not in results:
        raise InputError(f"Table 6-1 needs the result of {deck.key!r}; not given", manifest.path)
    fe = results[deck.key]
    if len(fe["modes"]) < N_MODES:
        raise InputError(f"Table 6-1 needs {N_MODES} FE modes; {fe['_path']} has "
                         f"{len(fe['modes'])}", fe["_path"])
    listed = {m.mode: m for m in read_eigenvalues(listing.path)}
    missing = [k for k in range(1, N_MODES + 1) if k not in listed]
    if missing:
        raise InputError(f"the listing has no mode(s) {missing}", listing.path)
    return fe, listed, listing, experiment


def _nastran_row(k: int, lm, p: str, listing_src: str) -> dict:
    """The NASTRAN cell of mode `k`: the listing's CYCLES against the printed `p`."""
    note = agreement(lm.cycles_hz, None, None, p)
    if _truncates(lm.cycles_hz, p):
        note = f"the thesis truncated {lm.cycles_hz:.6g} Hz to {p} (other modes are rounded)"
    if lm.corrected == "cycles":
        note += (f"; the listing's CYCLES misprint {lm.printed['cycles']} is corrected to "
                 f"{lm.cycles_hz:.7g} Hz (sqrt of its eigenvalue / 2 pi)")
    return {"cell_id": f"T6-1/nastran/mode{k}", "value": fmt(lm.cycles_hz), "unit": "Hz",
            "printed": p, "from_printed": fmt((lm.eigenvalue ** 0.5) / (2 * 3.141592653589793)),
            "method": "NASTRAN real-eigenvalue listing (Appendix A), CYCLES column; "
                      "from_printed: sqrt(EIGENVALUE) / 2 pi",
            "source": listing_src, "note": note}


def _error_row(k: int, lm, p: str, pe: str, perr: str, f_exp):
    """The error cell of mode `k` (NASTRAN against the reduced frequency `f_exp`), checked
    against the printed frequencies: (row, error %, the error the printed values give)."""
    from_printed = None
    error = None if f_exp is None else abs(lm.cycles_hz - f_exp) / f_exp * 100
    err_note = "not measured (a dash in the thesis)"
    measured = pe not in ("-", "")
    if measured:
        from_printed = abs(float(p) - float(pe)) / float(pe) * 100
        err_note = (EXPERIMENT_PENDING if error is None else
                    f"from NASTRAN's listing and the reduced frequency: {error:.2f} %")
        decimals = len(perr.split(".")[1])
        if round(from_printed, decimals) != float(perr):
            err_note = (f"thesis inconsistency: the printed frequencies give "
                        f"{from_printed:.2f} %, not {perr} %" +
                        (" (0.58 % follows from the text's 9.09 Hz)" if k == 3 else "") +
                        f"; {err_note}")
    return ({"cell_id": f"T6-1/error/mode{k}", "value": fmt(error),
             "unit": "%" if measured else "", "printed": perr, "from_printed": fmt(from_printed),
             "method": "|f_NASTRAN - f_exp| / f_exp x 100" if measured else "",
             "source": "", "note": err_note}, error, from_printed)


def _layout(view: dict, rows: list[dict]) -> Layout:
    lines = []
    for k, v in view.items():
        e_val = "—" if v["exp"] is None else f"{v['exp']:.4f}"
        r_val = "—" if v["err"] is None else f"{v['err']:.2f}"
        exp = f"{e_val} ({v['p_e']})" if v["p_e"] != "-" else "—"
        err = (f"{r_val} ({v['p_err']}; {v['err_fp']:.2f} from the printed frequencies)"
               if v["err_fp"] is not None else "—")
        lines.append([str(k), f"{v['nastran']:.4f} ({v['p_n']})", f"{v['fe']:.4f}", exp, err])
    notes = [f"- `{r['cell_id']}`: {r['note']}" for r in rows if "inconsistency" in r["note"]
             or "misprint" in r["note"] or "truncated" in r["note"]]
    if any(v["exp"] is None and v["p_e"] != "-" for v in view.values()):
        notes.append(f"- experiment: {EXPERIMENT_PENDING}.")
    head = ["mode", "NASTRAN (Hz)", "this FE (Hz)", "experiment (Hz)", "error (%)"]
    return Layout(TITLE, table(lines, head), "6-1", align="rcccc",
                  intro="NASTRAN from its printed listing, this pipeline's FE of the same deck, "
                        "and the experiment; the thesis's printed value in parentheses. The error "
                        "is |NASTRAN − experiment| / experiment; — where the thesis has a dash or "
                        "the recordings are not reduced yet.",
                  notes=("Notes:\n\n" + "\n".join(notes),))
