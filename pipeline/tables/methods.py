"""Every damping estimate beside every other (``reports/tables/damping_methods.*``).

One row per experiment, condition, mode and method (the results of ``pipeline compare``): zeta
with its 95 % interval, flagged where the interval does not overlap the reference method's (the
modal fit for FRFs, the logarithmic decrement for free decays). Modes are numbered as in
Table 5-3 (an experiment's first mode, then the next).
"""

from __future__ import annotations

from pipeline.manifest import Manifest
from pipeline.tables import fmt, tex_escape

TITLE = "Damping ratios by every applicable method"
METHODS = ("fit", "real-part", "half-power", "log-decrement", "sine-fit", "hilbert-envelope")


def build(manifest: Manifest, results: dict[str, dict]) -> tuple[list[dict], str, str]:
    """Rows of the long-form CSV, the Markdown and the LaTeX text of the comparison."""
    rows, grid = [], {}
    for exp in manifest.experiments:
        if "methods" not in exp.tables:
            continue
        for rec in exp.recordings:
            if rec.key not in results:
                continue
            for r, mode in enumerate(results[rec.key]["modes"]):
                number = exp.mode + r
                for e in mode["estimates"]:
                    cid = f"methods/{exp.id}/{rec.condition}/mode{number}/{e['method']}"
                    ci = e["zeta_ci95"] or (None, None)
                    ref = mode["estimates"][0]["method"]
                    if e["zeta"] is None:
                        note = e["note"]
                    elif e["method"] == ref:
                        note = f"reference; {e['note']}".rstrip("; ")
                    elif "agrees" not in e:
                        note = e["note"]
                    else:
                        note = (f"agrees with {ref} within the intervals" if e["agrees"] else
                                f"DISAGREES with {ref}: the 95 % intervals do not overlap") + \
                               (f"; {e['note']}" if e["note"] else "")
                    rows.append({"cell_id": cid, "value": fmt(e["zeta"]), "unit": "1",
                                 "ci95_lo": fmt(ci[0]), "ci95_hi": fmt(ci[1]),
                                 "method": f"{e['method']}, band {e['band_hz'][0]:.4g}-"
                                           f"{e['band_hz'][1]:.4g} Hz",
                                 "source": results[rec.key]["source"], "note": note})
                    grid[(exp.id, rec.condition, number, e["method"])] = dict(
                        e, ref_zeta=mode["estimates"][0]["zeta"])
    return rows, _markdown(grid), _latex(grid)


def _cell(e: dict | None, tex: bool = False) -> str:
    if e is None:
        return ""
    if e["zeta"] is None:
        return "n/a"
    flag = ""
    if not e.get("agrees", True):
        # the deviation from the reference: at five decimals both may print alike
        dev = 100.0 * (e["zeta"] / e["ref_zeta"] - 1.0)
        flag = f" (!) {dev:+.2g} %" if tex else f" ⚠ {dev:+.2g} %"
    if e["zeta_ci95"] is None:
        dev = 100.0 * (e["zeta"] / e["ref_zeta"] - 1.0)
        return f"{e['zeta']:.5f} (no interval; {dev:+.2g} %)"
    return f"{e['zeta']:.5f} [{e['zeta_ci95'][0]:.5f}, {e['zeta_ci95'][1]:.5f}]{flag}"


def _keys(grid: dict) -> list[tuple]:
    seen = []
    for exp_id, cond, number, _ in grid:
        if (exp_id, cond, number) not in seen:
            seen.append((exp_id, cond, number))
    return seen


def _markdown(grid: dict) -> str:
    out = [TITLE, "", "zeta [95 % interval]; ⚠ and the deviation from the reference where the "
           "interval does not overlap the reference (the fit for FRFs, the decrement for decays); "
           "n/a where the method cannot be applied "
           "(the CSV says why).", "",
           "| experiment | condition | mode | " + " | ".join(METHODS) + " |",
           "|---|---|---|" + "---|" * len(METHODS)]
    for exp_id, cond, number in _keys(grid):
        cells = [_cell(grid.get((exp_id, cond, number, m))) for m in METHODS]
        out.append(f"| {exp_id} | {cond} | {number} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def _latex(grid: dict) -> str:
    out = [r"\begin{table}[htbp]", r"\centering", rf"\caption{{{TITLE}}}", r"\label{tab:methods}",
           r"\begin{tabular}{lll" + "c" * len(METHODS) + "}", r"\toprule",
           "experiment & condition & mode & " + " & ".join(tex_escape(m) for m in METHODS) +
           r" \\", r"\midrule"]
    for exp_id, cond, number in _keys(grid):
        cells = [tex_escape(_cell(grid.get((exp_id, cond, number, m)), tex=True)) for m in METHODS]
        out.append(f"{tex_escape(exp_id)} & {cond} & {number} & " + " & ".join(cells) + r" \\")
    out += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(out) + "\n"
