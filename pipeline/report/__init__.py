"""The report: every table, the figures a reader would look at, the thesis's misprints, and
provenance (``pipeline report MANIFEST BUILD REPORTS``).

Writes ``REPORTS/report.md`` (figures linked from ``REPORTS/figures/``) and a self-contained
``REPORTS/report.html`` (figures embedded). Deterministic: fixed figure style and SVG metadata,
no dates, and provenance by content (package versions, SHA-256 of the inputs and of the
pipeline's sources) rather than by a git revision, which a committed report could never match.
"""

from __future__ import annotations

import base64
import csv
import re
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path

from pipeline.digest import source_digest
from pipeline.io.atomic import atomic_path, write_text
from pipeline.manifest import Manifest
from pipeline.report.drawing import FIGURE_CACHE, Drawing, _Plot, _start, render
from pipeline.report.figures import _is_thesis, draw
from pipeline.report.generic import (figure_lines, generic_markdown, generic_sources,
                                     read_results)
from pipeline.report.html import html_parts, to_html

__all__ = ["TABLES", "FIGURE_CACHE", "Drawing", "build", "cell_sources", "draw", "render",
           "to_html", "_Plot", "_start"]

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

_NEXT_SOURCE = re.compile(r"; (?=[^\s;:\[]+\.(?:uff|unv|csv|toml|bdf|dat|nas)\b)")
_SOURCE = re.compile(r"(?P<file>[^\s:\[]+)(?:\s*\[(?P<section>[^\]]+)\])?"
                     r"(?::\s*(?P<key>\w+)|\s+(?P<key2>\w+):)?")


def cell_sources(source: str) -> list[tuple[str, str | None]]:
    """The (file, parameter or None) pairs of a table cell's `source` text.

    Parameters
    ----------
    source : str
        A cell's ``source`` column.

    Returns
    -------
    list of (str, str or None)
        The files and parameters.
    """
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


def build(m: Manifest, build_dir: Path, reports: Path, executor=None,
          drawn: tuple[list, Drawing, list] | None = None) -> None:
    """Write the report for manifest `m` from the stage results in `build_dir` and the tables
    and ``results.csv`` in `reports`, its figures those `drawn` (started by :func:`draw`), or
    drawn here on `executor` (a :class:`concurrent.futures.Executor`) where given. The thesis's
    campaign gets the thesis's layout; any other campaign a generic report
    (:mod:`pipeline.report.generic`): its results (from ``results.csv``), figures, refusals.

    Parameters
    ----------
    m : Manifest
        The campaign.
    build_dir : Path
        The stage results.
    reports : Path
        The tables and ``results.csv``; the report is written there.
    executor : concurrent.futures.Executor, optional
        Where figures are drawn.
    drawn : (list, Drawing, list), optional
        Figures already started, and the modes tracked (:func:`draw`).

    Raises
    ------
    InputError
        A result or table the report needs that is missing or defective (nothing is written).
    """
    thesis = _is_thesis(m)
    described, drawing, tracked = drawn or draw(m, build_dir, executor)
    figures = [(name, caption, files, note) for (name, caption, _, note), files in
               zip(described, drawing.files())]
    sections, misprints, sources = _table_sections(Path(reports))
    src_digest = source_digest()
    versions = ", ".join(f"{p} {metadata.version(p)}" for p in PACKAGES)
    if not thesis:
        results = read_results(Path(reports) / "results.csv")
        md = [f"# Data reduction: {m.title}", ""] + generic_markdown(
            m, results, figures, tracked)
        sources = generic_sources(m, results)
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
        md += figure_lines(name, caption)
    md += ['<a id="misprints"></a>', "", "## Thesis misprints found", "",
           "Each is reported, not reproduced: the tables carry the recomputed value and the printed "
           "one beside it.", ""] + [f"- {x}" for x in misprints] + [""]
    return md


class _DataURIs(Mapping):
    """Figure path -> its SVG's data URI, encoded when looked up (one at a time)."""

    def __init__(self, svgs: dict[str, bytes]):
        self._svgs = svgs

    def __getitem__(self, path: str) -> str:
        return "data:image/svg+xml;base64," + base64.b64encode(self._svgs[path]).decode()

    def __iter__(self):
        return iter(self._svgs)

    def __len__(self) -> int:
        return len(self._svgs)


def _write(md: list[str], figures, reports) -> None:
    text_md = "\n".join(md) + "\n"
    fig_dir = Path(reports) / "figures"
    for name, _, svg, _ in figures:
        with atomic_path(fig_dir / f"{name}.svg") as tmp:
            tmp.write_bytes(svg)
    # the HTML holds each figure too (the page stays one file), written part by part with
    # each figure encoded as it is reached: the page (about 4 MB with a campaign's trend) is
    # never held whole, nor all of its data URIs; the HTML first, so that a page that cannot
    # be made leaves both files as they were
    with atomic_path(Path(reports) / "report.html") as tmp, \
            tmp.open("w", encoding="utf-8", newline="\n") as out:
        out.writelines(html_parts(text_md, _DataURIs(
            {f"figures/{name}.svg": svg for name, _, svg, _ in figures})))
    write_text(Path(reports) / "report.md", text_md)
    # the report written, the figures it no longer shows go (a recording left the campaign; the
    # PNGs of a version that drew both formats)
    shown = {f"{name}.svg" for name, _, _, _ in figures}
    for old in fig_dir.glob("*"):
        if old.suffix in (".png", ".svg") and old.name not in shown:
            old.unlink()


