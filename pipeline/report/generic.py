"""The report of a campaign other than the thesis's: its results (``results.csv``), figures and
refusals. A campaign of a few recordings is shown recording by recording; a larger one (a
monitoring campaign of 10^5 recordings) as a summary per method and mode, its trend, the flagged
results and the refusals, each list bounded, with ``results.csv`` holding every row."""

from __future__ import annotations

import statistics

from pipeline.manifest import Manifest
from pipeline.report.figures import RECORDING_FIGURES, TREND_FIGURE, _figure_name

#: Past this many rows of ``results.csv`` the report summarises rather than lists them, and a
#: list it shows (flagged results, refusals, sources) stops at this many with the count of the
#: rest.
RESULT_ROWS = 200

_RESULT_HEAD = ["recording", "condition", "method", "mode", "f_n (Hz) [95 %]", "zeta [95 %]",
                "value [95 %]", "flags"]


def _number(row: dict, value: str, lo: str, hi: str) -> str:
    """A value with its interval (6 significant digits, more where the bounds need them)."""
    if not row[value]:
        return ""
    if not row[lo]:
        return f"{float(row[value]):.6g}"
    from pipeline.tables.render import with_interval

    return with_interval(float(row[value]), float(row[lo]), float(row[hi]))


def _result_line(row: dict) -> list[str]:
    value = _number(row, "value", "value_ci95_lo", "value_ci95_hi")
    return [row["recording"], row["condition"], row["method"], row["mode"],
            _number(row, "fn_hz", "fn_ci95_lo_hz", "fn_ci95_hi_hz"),
            _number(row, "zeta", "zeta_ci95_lo", "zeta_ci95_hi"),
            value + (" " + row["unit"] if value and row["unit"] else ""), row["flags"]]


def _bounded(items: list[str], what: str) -> list[str]:
    """`items`, the first RESULT_ROWS of them and the count of the rest."""
    more = len(items) - RESULT_ROWS
    return items[:RESULT_ROWS] + ([f"- ... and {more} more {what}: `results.csv` lists them."]
                                  if more > 0 else [])


def generic_markdown(m: Manifest, rows: list[dict], figures: list) -> list[str]:
    """The body of a generic campaign's report (Markdown lines).

    Up to RESULT_ROWS result rows: per experiment its results and its recordings' figures, then
    the refused recordings. Past that: the summary of each method and mode (count, median and
    range of f_n and zeta), the campaign's trend and the figures drawn (at most
    RECORDING_FIGURES, the flagged recordings first), the flagged results and the refusals.

    Parameters
    ----------
    m : Manifest
        The campaign.
    rows : list of dict
        The rows of its ``results.csv``, as text.
    figures : list of tuple
        (name, caption, SVG, note) of each figure drawn.

    Returns
    -------
    list of str
        The lines.
    """
    # here, not at the top: the workers import the report to draw figures, and pandas (the
    # renderer's) is the client's alone
    from pipeline.tables.render import pipe_table, table

    drawn = {name: caption for name, caption, _, _ in figures}
    refused = [r for r in rows if r["flags"].startswith("REFUSED")]
    large = len(rows) > RESULT_ROWS
    md = ["Every recording of the campaign with its result (95 % intervals where the method gives "
          "one) and its figure, drawn from the same data, and the recordings refused with the "
          "reason. `results.csv` beside this report holds the same numbers, one row per "
          "recording, mode and method." if not large else
          f"A campaign of {len(rows)} result rows: the summary of each method and mode, the "
          f"trend over the recordings, the figures of at most {RECORDING_FIGURES} recordings "
          "(the flagged ones first), the flagged results and the refused recordings. "
          "`results.csv` beside this report holds every row, one per recording, mode and "
          "method; `pipeline <stage> FILE ... --plot OUT.svg` draws any recording's figure.",
          "", "## Contents", ""]
    if large:
        md += ["- [Summary](#summary)", "- [Figures](#figures)", "- [Flagged results](#flagged)"]
    else:
        md += [f"- [{exp.title}](#exp_{_figure_name(exp.id)})" for exp in m.experiments]
    md += ["- [Refused recordings](#refused)", "- [Provenance](#provenance)", ""]
    if large:
        md += _summary(rows, pipe_table, table, drawn)
    else:
        for exp in m.experiments:
            md += [f'<a id="exp_{_figure_name(exp.id)}"></a>', "", f"## {exp.title}", "",
                   f"Experiment `{exp.id}`" + (f", section {exp.section}" if exp.section else "")
                   + ".", ""]
            lines = [_result_line(row) for row in rows if row["experiment"] == exp.id]
            md += pipe_table(table(lines, _RESULT_HEAD)) + [""]
            for rec in exp.recordings:
                name = _figure_name(rec.key)
                if name in drawn:
                    md += [f"![{drawn[name]}](figures/{name}.svg)", "", f"*{drawn[name]}*", ""]
    md += ['<a id="refused"></a>', "", "## Refused recordings", ""]
    md += (_bounded([f"- `{r['recording']}` (`{r['source']}`): "
                     f"{r['flags'].removeprefix('REFUSED: ')}" for r in refused],
                    "refused recordings")
           or ["None: every recording was reduced."]) + [""]
    return md


def _summary(rows: list[dict], pipe_table, table, drawn: dict) -> list[str]:
    """A large campaign's summary, figures and flagged results (Markdown lines)."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        if not r["flags"].startswith("REFUSED"):
            groups.setdefault((r["method"], r["mode"]), []).append(r)
    lines = []
    for (method, mode), group in sorted(groups.items()):
        line = [method, mode or "", str(len(group))]
        for key in ("fn_hz", "zeta"):
            v = [float(r[key]) for r in group if r[key]]
            line += ([f"{statistics.median(v):.6g}", f"{min(v):.6g} .. {max(v):.6g}"] if v else
                     ["", ""])
        line.append(str(sum(bool(r["flags"]) for r in group)))
        lines.append(line)
    md = ['<a id="summary"></a>', "", "## Summary", ""]
    md += pipe_table(table(lines, ["method", "mode", "rows", "f_n median (Hz)", "f_n range (Hz)",
                                   "zeta median", "zeta range", "flagged"])) + [""]
    md += ['<a id="figures"></a>', "", "## Figures", ""]
    for name, caption in ([(TREND_FIGURE, drawn[TREND_FIGURE])] if TREND_FIGURE in drawn
                          else []) + [(n, c) for n, c in drawn.items() if n != TREND_FIGURE]:
        md += [f"![{caption}](figures/{name}.svg)", "", f"*{caption}*", ""]
    flagged = [_result_line(r) for r in rows
               if r["flags"] and not r["flags"].startswith("REFUSED")]
    md += ['<a id="flagged"></a>', "", "## Flagged results", ""]
    if flagged:
        md += pipe_table(table(flagged[:RESULT_ROWS], _RESULT_HEAD))
        more = len(flagged) - RESULT_ROWS
        md += (["", f"... and {more} more flagged rows: `results.csv` lists them."]
               if more > 0 else [])
    else:
        md += ["None: no result carries a flag."]
    return md + [""]


def generic_sources(m: Manifest, rows: list[dict]) -> list[str]:
    """The recordings a generic report names in its provenance: every one, or past
    RESULT_ROWS rows the first of them and where the others are listed.

    Parameters
    ----------
    m : Manifest
        The campaign.
    rows : list of dict
        The rows of its ``results.csv``.

    Returns
    -------
    list of str
        Markdown list items' text.
    """
    sources = [f"`{r.path}`" for e in m.experiments for r in e.recordings]
    if len(rows) <= RESULT_ROWS or len(sources) <= RESULT_ROWS:
        return sources
    return sources[:RESULT_ROWS] + [f"... and {len(sources) - RESULT_ROWS} more: the `source` and "
                                    "`source_sha256` columns of `results.csv`"]
