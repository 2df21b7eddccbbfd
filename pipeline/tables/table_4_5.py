"""Table 4-5 (new): the modal frequencies the Chapter 4 text reports, found from the data.

Each printed frequency (lines 700, 750, 794) is matched to the nearest resonance found in the
experiment's accelerometer-over-drive recordings (:mod:`pipeline.peaks`); resonances the text does
not name are listed after them. The printed frequencies are stated to the analyzer's line
spacing, so agreement is judged in lines.
"""

from __future__ import annotations

from pipeline.errors import InputError
from pipeline.manifest import Manifest
from pipeline.tables import fmt, tex_escape

TITLE = "Table 4-5 (new). Modal frequencies of the Chapter 4 beams, found from the data"
#: The text's frequencies, with their thesis lines.
REPORTED = {
    "4.1-uniform-sensor": (["2.2", "33.75"], "line 700"),
    "4.2-linear-sensor": (["17.81", "67.5", "115.3"], "line 750"),
    "4.3-pvf2-actuator-crosscoupling": (["11.25", "55", "94.22"],
                                        "line 794 (mode 2 'approximately 55 Hz')"),
}


def build(manifest: Manifest, results: dict[str, dict]):
    rows, md_rows, tex_rows = [], [], []
    for exp in manifest.experiments:
        if "4-5" not in exp.tables:
            continue
        found = []
        for rec in exp.recordings:
            if rec.method != "modes":
                continue
            if rec.key not in results:
                raise InputError(f"Table 4-5 needs the result of {rec.key!r}", manifest.path)
            r = results[rec.key]
            found += [(m, r["line_spacing_hz"], r["source"]) for m in r["modes"]]
        found.sort(key=lambda t: t[0]["fn_hz"])
        printed, where = REPORTED.get(exp.id, ([], "the text names none for this run"))
        used: set[int] = set()
        order = []
        for p in printed:
            cands = [i for i in range(len(found)) if i not in used]
            if not cands:
                order.append((p, None))
                continue
            best = min(cands, key=lambda i: abs(found[i][0]["fn_hz"] - float(p)))
            used.add(best)
            order.append((p, best))
        order += [("", i) for i in range(len(found)) if i not in used]
        for n, (p, i) in enumerate(order, start=1):
            cid = f"T4-5/{exp.id}/mode{n}/fn_hz"
            if i is None:
                rows.append({"cell_id": cid, "value": "", "unit": "Hz", "printed": p,
                             "method": "no resonance found", "source": "", "note": where})
                md_rows.append(f"| {exp.id} | {n} | - | {p} | - |")
                tex_rows.append(" & ".join(tex_escape(c) for c in (exp.id, str(n), "-", p, "-"))
                                + r" \\")
                continue
            m, df, src = found[i]
            lines = f"{(m['fn_hz'] - float(p)) / df:+.2f} lines" if p else "not named in the text"
            rows.append({"cell_id": cid, "value": fmt(m["fn_hz"]), "unit": "Hz",
                         "ci95_lo": fmt(m["fn_ci95_hz"][0]), "ci95_hi": fmt(m["fn_ci95_hz"][1]),
                         "printed": p, "method": m["method"], "source": src,
                         "note": f"{lines} (line spacing {df:g} Hz); {where}" if p else lines})
            cells = [exp.id, str(n), f"{m['fn_hz']:.3f} [{m['fn_ci95_hz'][0]:.3f}, "
                     f"{m['fn_ci95_hz'][1]:.3f}]", p or "-", lines]
            md_rows.append("| " + " | ".join(cells) + " |")
            tex_rows.append(" & ".join(tex_escape(c) for c in cells) + r" \\")
    head = ["experiment", "mode", "found (Hz) [95 %]", "printed (Hz)", "difference"]
    md = [TITLE, "", "| " + " | ".join(head) + " |", "|---" * len(head) + "|"] + md_rows
    tex = [r"\begin{table}[htbp]", r"\centering", rf"\caption{{{tex_escape(TITLE)}}}",
           r"\label{tab:4-5}", r"\begin{tabular}{lrccl}", r"\toprule",
           " & ".join(tex_escape(h) for h in head) + r" \\", r"\midrule"] + tex_rows + \
          [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return rows, "\n".join(md) + "\n", "\n".join(tex) + "\n"
