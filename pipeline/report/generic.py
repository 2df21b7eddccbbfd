"""The report of a campaign other than the thesis's: its results (``results.csv``), figures and
refusals. A campaign of a few recordings is shown recording by recording; a larger one (a
monitoring campaign of 10^5 recordings) as a summary per method and mode, its trend, the flagged
results and the refusals, each list bounded, with ``results.csv`` holding every row."""

from __future__ import annotations

import csv
import re
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.manifest import Manifest
from pipeline.report.figures import RECORDING_FIGURES, TREND_FIGURE, _figure_name

#: Past this many rows of ``results.csv`` the report summarises rather than lists them, and a
#: list it shows (flagged results, refusals, sources) stops at this many with the count of the
#: rest.
RESULT_ROWS = 200

_RESULT_HEAD = ["recording", "condition", "method", "mode", "f_n (Hz) [95 %]", "zeta [95 %]",
                "value [95 %]", "verdict", "remarks"]
#: The head of the table of verdicts, one row per recording, that opens a small campaign's report.
_VERDICT_HEAD = ["recording", "file", "method", "f_n (Hz) [95 %]", "zeta [95 %]", "verdict"]
#: A flag's code at the start of a remark (``LACK OF FIT:``, ``RESOLUTION:``), or a
#: disagreement: what the verdicts table names of a flagged recording.
_CODE = re.compile(r"(?:^|; )([A-Z][A-Z0-9 -]*[A-Z])(?::| with)")


def _number(row: dict, value: str, lo: str, hi: str) -> str:
    """A value with its interval (6 significant digits, more where the bounds need them)."""
    if not row.get(value):
        return ""
    if not row.get(lo):
        return f"{float(row[value]):.6g}"
    from pipeline.tables.render import with_interval

    return with_interval(float(row[value]), float(row[lo]), float(row[hi]))


def figure_lines(name: str, caption: str) -> list[str]:
    """The Markdown of the report's figure `name` (its SVG beside the report) with `caption`.

    Parameters
    ----------
    name : str
        The figure's file name without ``.svg``.
    caption : str
        Its caption.

    Returns
    -------
    list of str
        The lines.
    """
    return [f"![{caption}](figures/{name}.svg)", "", f"*{caption}*", ""]


def _result_line(row: dict, values: bool = True) -> list[str]:
    value = _number(row, "value", "value_ci95_lo", "value_ci95_hi")
    return [row["recording"], row["condition"], row["method"], row["mode"],
            _number(row, "fn_hz", "fn_ci95_lo_hz", "fn_ci95_hi_hz"),
            _number(row, "zeta", "zeta_ci95_lo", "zeta_ci95_hi")] + (
        [value + (" " + row["unit"] if value and row.get("unit") else "")] if values else []) + [
        row["verdict"], row["remarks"]]


def _result_table(rows: list[dict], pipe_table, table) -> list[str]:
    """The Markdown table of result `rows`, its value column only where a row has a value."""
    values = any(r.get("value") for r in rows)
    head = _RESULT_HEAD if values else [h for h in _RESULT_HEAD if h != "value [95 %]"]
    return pipe_table(table([_result_line(r, values) for r in rows], head))


def _verdicts(rows: list[dict], folder: Path) -> list[list[str]]:
    """One line per recording of `rows` (in their order): its file (relative to the campaign
    `folder` where it lies inside), method, each mode's f_n and zeta of its own method, and its
    verdict, the worst of its rows' (refused, flagged, ok), with the refusal's reason or the
    flags' codes."""
    by_key: dict[str, list[dict]] = {}
    for r in rows:
        by_key.setdefault(r["recording"], []).append(r)
    lines = []
    for key, mine in by_key.items():
        own = [r for r in mine if r["method"] == mine[0]["method"]]
        verdict = next((v for v in ("refused", "flagged") if any(r["verdict"] == v for r in mine)),
                       "ok")
        if verdict == "refused":
            verdict += f": {mine[0]['remarks']}"
        elif verdict == "flagged":
            codes = [c for r in mine if r["verdict"] == "flagged"
                     for c in _CODE.findall(r["remarks"])]
            verdict += f" ({', '.join(dict.fromkeys(codes))})" if codes else ""
        source = Path(mine[0]["source"])
        shown = source.relative_to(folder) if source.is_relative_to(folder) else source
        lines.append([key, f"`{shown.as_posix()}`", mine[0]["method"],
                      "; ".join(filter(None, (_number(r, "fn_hz", "fn_ci95_lo_hz", "fn_ci95_hi_hz")
                                              for r in own))),
                      "; ".join(filter(None, (_number(r, "zeta", "zeta_ci95_lo", "zeta_ci95_hi")
                                              for r in own))), verdict])
    return lines


@dataclass
class Results:
    """What the generic report shows of ``results.csv``, read in one pass (:func:`read_results`):
    every row of a campaign of at most RESULT_ROWS, and of any campaign the summary per method
    and mode, the first RESULT_ROWS flagged and refused rows and how many there are."""

    n_rows: int = 0
    rows: list[dict] | None = field(default_factory=list)  # None past RESULT_ROWS rows
    flagged: list[dict] = field(default_factory=list)
    n_flagged: int = 0
    refused: list[dict] = field(default_factory=list)
    n_refused: int = 0
    groups: dict = field(default_factory=dict)  # (method, mode) -> [rows, f_n's, zetas, flagged]

    @property
    def large(self) -> bool:
        """Whether the report summarises (past RESULT_ROWS rows)."""
        return self.rows is None


def read_results(path: Path) -> Results:
    """The generic report's view of the campaign's ``results.csv`` at `path`, one row at a time.

    Parameters
    ----------
    path : Path
        The file.

    Returns
    -------
    Results
        Its rows (a small campaign's), summary, flagged and refused rows.

    Raises
    ------
    InputError
        The file cannot be read.
    """
    out = Results()
    try:
        with open(path, encoding="utf-8", newline="") as f:
            for row in csv.DictReader(f):
                out.n_rows += 1
                if out.rows is not None:
                    out.rows.append(row)
                    if len(out.rows) > RESULT_ROWS:
                        out.rows = None
                if row["verdict"] == "refused":
                    out.n_refused += 1
                    if len(out.refused) < RESULT_ROWS:
                        out.refused.append(row)
                    continue
                group = out.groups.setdefault((row["method"], row["mode"]),
                                              [0, array("d"), array("d"), 0])
                group[0] += 1
                for column, key in ((group[1], "fn_hz"), (group[2], "zeta")):
                    if row[key]:
                        column.append(float(row[key]))
                if row["verdict"] == "flagged":
                    group[3] += 1
                    out.n_flagged += 1
                    if len(out.flagged) < RESULT_ROWS:
                        out.flagged.append(row)
    except OSError as err:
        raise InputError(f"cannot read the campaign's results ({err})", path) from None
    return out


def monitoring_lines(tracked: list, drawn: dict, pipe_table, table) -> list[str]:
    """The monitoring section: each tracked mode's band of normal variation and its alarms,
    the trend figure, and what the bands do not correct for.

    Parameters
    ----------
    tracked : list of TrackedMode
        :func:`pipeline.report.figures.monitored`.
    drawn : dict
        Figure name -> caption.
    pipe_table, table
        The renderers (:mod:`pipeline.tables.render`).

    Returns
    -------
    list of str
    """
    from pipeline.modal.tracking import BAND_P, training

    n = 1 + max((p.index for t in tracked for p in t.points), default=0)
    rows = []
    for k, t in enumerate(tracked, start=1):
        first = f" (first: `{t.alarms[0][0]}`, {t.alarms[0][1]})" if t.alarms else ""
        slopes = "; ".join(f"{v:+.3g} Hz per unit of {c}" for c, v in
                           zip(t.covariates, t.fn_slopes))
        rows.append([str(k), f"{t.reference_fn_hz:.5g}", f"{len(t.points)}",
                     f"{t.fn_band_hz[0]:.5g} .. {t.fn_band_hz[1]:.5g}"
                     + (f" (at the mean; {slopes})" if slopes else ""),
                     f"{t.zeta_band[0]:.4g} .. {t.zeta_band[1]:.4g}",
                     f"{len(t.alarms)}{first}"])
    names = tracked[0].covariates if tracked else ()
    environment = (
        "The bands are regressed on the recordings' covariates (" + ", ".join(names) + "): "
        "each recording's band is the training period's prediction at its own covariates, and "
        "f_n's slopes on them are in the table." if names else
        "No covariate (temperature, traffic) is regressed out, the manifest stating none: the "
        "bands hold the environment's variation over the training period, and a change of the "
        "environment beyond it alarms as a change of the structure would.")
    md = ['<a id="monitoring"></a>', "", "## Monitoring", "",
          f"The modes of the first ambient recording tracked over all of them (paired by MAC "
          f"and frequency). The band of normal variation is the prediction interval of the "
          f"first {training(n)} recordings (the training period) at {1 - BAND_P:.1%}; an alarm "
          f"is a recording whose own 95 % interval lies wholly outside it. {environment}", ""]
    md += pipe_table(table(rows, ["mode", "reference f_n (Hz)", "recordings", "f_n band (Hz)",
                                  "zeta band", "alarms"])) + [""]
    if "monitoring" in drawn:
        md += figure_lines("monitoring", drawn["monitoring"])
    return md


def generic_markdown(m: Manifest, results: Results, figures: list,
                     tracked: list | None = None) -> list[str]:
    """The body of a generic campaign's report (Markdown lines).

    Up to RESULT_ROWS result rows: per experiment its results and its recordings' figures, then
    the refused recordings. Past that: the summary of each method and mode (count, median and
    range of f_n and zeta), the campaign's trend and the figures drawn (at most
    RECORDING_FIGURES, the flagged recordings first), the flagged results and the refusals.

    Parameters
    ----------
    m : Manifest
        The campaign.
    results : Results
        Its ``results.csv`` (:func:`read_results`).
    figures : list of tuple
        (name, caption, SVG, note) of each figure drawn.
    tracked : list of TrackedMode, optional
        A monitoring campaign's tracked modes (its section).

    Returns
    -------
    list of str
        The lines.
    """
    # here, not at the top: the workers import the report to draw figures, and pandas (the
    # renderer's) is the client's alone
    from pipeline.tables.render import pipe_table, table

    drawn = {name: caption for name, caption, _, _ in figures}
    large = results.large
    md = ["Every recording of the campaign with its result (95 % intervals where the method gives "
          "one) and its figure, drawn from the same data, and the recordings refused with the "
          "reason. `results.csv` beside this report holds the same numbers, one row per "
          "recording, mode and method." if not large else
          f"A campaign of {results.n_rows} result rows: the summary of each method and mode, the "
          f"trend over the recordings, the figures of at most {RECORDING_FIGURES} recordings "
          "(the flagged ones first), the flagged results and the refused recordings. "
          "`results.csv` beside this report holds every row, one per recording, mode and "
          "method; `pipeline <stage> FILE ... --plot OUT.svg` draws any recording's figure.",
          "", "## Contents", ""]
    if large:
        md += ["- [Summary](#summary)", "- [Figures](#figures)", "- [Flagged results](#flagged)"]
    else:
        md += ["- [Verdicts](#verdicts)"]
        md += [f"- [{exp.title}](#exp_{_figure_name(exp.id)})" for exp in m.experiments]
    md += ["- [Monitoring](#monitoring)"] * bool(tracked)
    md += ["- [Refused recordings](#refused)", "- [Provenance](#provenance)", ""]
    if tracked:
        md += monitoring_lines(tracked, drawn, pipe_table, table)
    if large:
        md += _summary(results, pipe_table, table, drawn)
    else:
        md += ['<a id="verdicts"></a>', "", "## Verdicts", "",
               "One row per recording: its own method's f_n and zeta (each mode's, with the 95 % "
               "interval), and whether the result stands (ok), carries a flag to weigh (the "
               "flags' names; the remarks below say more), or was refused (with the reason).", ""]
        md += pipe_table(table(_verdicts(results.rows, Path(m.path).parent), _VERDICT_HEAD))
        md += [""]
        if TREND_FIGURE in drawn:  # more recordings than figures of single ones
            md += figure_lines(TREND_FIGURE, drawn[TREND_FIGURE])
        for exp in m.experiments:
            md += [f'<a id="exp_{_figure_name(exp.id)}"></a>', "", f"## {exp.title}", "",
                   f"Experiment `{exp.id}`" + (f", section {exp.section}" if exp.section else "")
                   + ".", ""]
            md += _result_table([row for row in results.rows if row["experiment"] == exp.id],
                                pipe_table, table) + [""]
            for rec in exp.recordings:
                name = _figure_name(rec.key)
                if name in drawn:
                    md += figure_lines(name, drawn[name])
    md += ['<a id="refused"></a>', "", "## Refused recordings", ""]
    md += [f"- `{r['recording']}` (`{r['source']}`): {r['remarks']}"
           for r in results.refused] or ["None: every recording was reduced."]
    more = results.n_refused - len(results.refused)
    md += [f"- ... and {more} more refused recordings: `results.csv` lists them."] * (more > 0)
    return md + [""]


def _median_range(values: array) -> tuple[float, float, float]:
    """The median (as :func:`statistics.median`: the mean of the middle two of an even count),
    least and greatest of `values` (``array("d")``, not empty), from one partitioned copy of 8
    bytes a value (sorting them as Python floats took 32 bytes a value, 3 MB at 10^5 rows).
    """
    n = len(values)
    i = n // 2
    part = np.partition(np.frombuffer(values, dtype=np.float64), sorted({0, i - (n % 2 == 0), i,
                                                                         n - 1}))
    median = part[i] if n % 2 else (part[i - 1] + part[i]) / 2
    return float(median), float(part[0]), float(part[n - 1])


def _summary(results: Results, pipe_table, table, drawn: dict) -> list[str]:
    """A large campaign's summary, figures and flagged results (Markdown lines)."""
    lines = []
    for (method, mode), (n, fn, zeta, flagged) in sorted(results.groups.items()):
        line = [method, mode, str(n)]
        for v in (fn, zeta):
            if v:
                median, lo, hi = _median_range(v)
                line += [f"{median:.6g}", f"{lo:.6g} .. {hi:.6g}"]
            else:
                line += ["", ""]
        lines.append(line + [str(flagged)])
    md = ['<a id="summary"></a>', "", "## Summary", ""]
    md += pipe_table(table(lines, ["method", "mode", "rows", "f_n median (Hz)", "f_n range (Hz)",
                                   "zeta median", "zeta range", "flagged"])) + [""]
    md += ['<a id="figures"></a>', "", "## Figures", ""]
    for name, caption in ([(TREND_FIGURE, drawn[TREND_FIGURE])] if TREND_FIGURE in drawn
                          else []) + [(n, c) for n, c in drawn.items() if n != TREND_FIGURE]:
        md += figure_lines(name, caption)
    md += ['<a id="flagged"></a>', "", "## Flagged results", ""]
    if results.flagged:
        md += _result_table(results.flagged, pipe_table, table)
        more = results.n_flagged - len(results.flagged)
        md += ["", f"... and {more} more flagged rows: `results.csv` lists them."] * (more > 0)
    else:
        md += ["None: no result carries a flag."]
    return md + [""]


def generic_sources(m: Manifest, results: Results) -> list[str]:
    """The recordings a generic report names in its provenance: every one, or past
    RESULT_ROWS rows the first of them and where the others are listed.

    Parameters
    ----------
    m : Manifest
        The campaign.
    results : Results
        Its ``results.csv`` (:func:`read_results`).

    Returns
    -------
    list of str
        Markdown list items' text.
    """
    # the first RESULT_ROWS + 1 and a count: a list of every name would hold a string per
    # recording (10^5 of them) for a list that shows 200
    sources, n = [], 0
    for e in m.experiments:
        for r in e.recordings:
            n += 1
            if not results.large or len(sources) <= RESULT_ROWS:
                sources.append(f"`{r.path}`")
    if not results.large or n <= RESULT_ROWS:
        return sources
    return sources[:RESULT_ROWS] + [f"... and {n - RESULT_ROWS} more: the `source` and "
                                    "`source_sha256` columns of `results.csv`"]
