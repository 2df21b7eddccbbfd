"""Thesis tables assembled from stage results, in long form (CSV) and the thesis layout.

Every table follows one convention: a long-form CSV with one row per printed cell and the columns
of :data:`COLUMNS` (``value`` is reduced from the recordings, ``printed`` is the thesis's number,
``from_printed`` recomputes the cell from other printed cells where the thesis derived it), plus
Markdown and LaTeX (booktabs) renderings in the thesis's row/column layout: each builder returns
its rows and a :class:`pipeline.tables.render.Layout` of their display text, which the one
renderer (:mod:`pipeline.tables.render`) typesets.
"""

from __future__ import annotations

import csv
import io
import json
from importlib import resources
from pathlib import Path
from typing import Sequence

from pipeline.errors import InputError
from pipeline.io.atomic import write_texts
from pipeline.manifest import Manifest

COLUMNS = ["cell_id", "value", "unit", "ci95_lo", "ci95_hi", "printed", "from_printed", "method",
           "source", "note"]


def printed_cells(table: str) -> dict[str, dict[str, str]]:
    """The thesis's printed cells of `table` (``"5-1"``), by ``cell_id``.

    Parameters
    ----------
    table : str
        The table's number (``"5-1"``).

    Returns
    -------
    dict of str to dict
        The reference's rows (cell_id, printed value, unit, ...) by ``cell_id``.
    """
    name = f"table_{table.replace('-', '_')}.csv"
    text = resources.files("pipeline.tables").joinpath("thesis", name).read_text(encoding="utf-8")
    return {row["cell_id"]: row for row in csv.DictReader(io.StringIO(text))}


def text_values() -> dict[str, dict[str, str]]:
    """Values the thesis's text states outside its tables (``thesis/text_values.csv``), by
    ``cell_id``.

    Returns
    -------
    dict of str to dict
        The reference's rows by ``cell_id``.
    """
    text = resources.files("pipeline.tables").joinpath("thesis", "text_values.csv").read_text(
        encoding="utf-8")
    return {row["cell_id"]: row for row in csv.DictReader(io.StringIO(text))}


def load_results(paths: list[str]) -> dict[str, dict]:
    """Stage results (JSON) by recording key; each must carry the key it was reduced for.

    Parameters
    ----------
    paths : list of str
        Stage result files (JSON).

    Returns
    -------
    dict of str to dict
        Each result, with its file as ``"_path"``, by its ``recording`` key.

    Raises
    ------
    InputError
        A file that is no JSON result, or one without its recording key.
    """
    out = {}
    for path in paths:
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise InputError(f"not a readable JSON result ({err})", path) from None
        if not isinstance(data, dict) or not isinstance(data.get("recording"), str):
            raise InputError("result has no 'recording' key: reduce it with --manifest and "
                             "--recording", path)
        data["_path"] = path
        out[data["recording"]] = data
    return out


def fmt(x: float | None, spec: str = ".6g") -> str:
    """Deterministic text of a number for CSV cells ('' for None).

    Parameters
    ----------
    x : float or None
        The number.
    spec : str
        Its format spec.

    Returns
    -------
    str
        The text.
    """
    return "" if x is None else format(float(x), spec)


def agreement(value: float, lo: float | None, hi: float | None, printed: str) -> str:
    """How the reduced value compares with the printed one: at its printed precision, then the
    interval (a rounded printed value can sit outside a narrow interval and still agree).

    Parameters
    ----------
    value : float
        The reduced value.
    lo, hi : float or None
        Its 95 % interval.
    printed : str
        The thesis's printed value.

    Returns
    -------
    str
        The comparison in words (the table's ``agreement`` column).
    """
    p = float(printed)
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    half_unit = 0.5 * 10.0 ** -decimals
    inside = lo is not None and lo <= p <= hi
    if abs(value - p) <= half_unit * (1 + 1e-9):
        return "agrees with the printed value to its printed precision"
    where = "inside" if inside else "outside"
    return (f"differs from the printed value by {value - p:+.4g} ({(value - p) / p:+.2%}); "
            f"printed value {where} the 95 % interval")


def to_csv(rows: list[dict], columns: Sequence[str] = COLUMNS) -> str:
    """Long-form CSV text of `rows`, a cell a row ('' where a row lacks a column).

    Parameters
    ----------
    rows : list of dict
        One dict per row, keys of `columns` (the tables' cells by default).
    columns : sequence of str
        The columns, in order (the benchmarks' rows have their own).

    Returns
    -------
    str
        The CSV text.
    """
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: row.get(k, "") for k in columns})
    return buf.getvalue()


def build_table(table: str, manifest: Manifest, result_paths: list[str], outbase: str) -> None:
    """Build `table` from the results and write ``outbase`` + ``.csv``, ``.md``, ``.tex``.

    Parameters
    ----------
    table : str
        The table's name (``"table_5_3"``).
    manifest : Manifest
        The campaign.
    result_paths : list of str
        The stage results it reads.
    outbase : str
        Output path without suffix.

    Raises
    ------
    InputError
        A missing or defective result (nothing is written then).
    """
    from pipeline.tables import methods, table_4, table_5_1, table_5_2, table_5_3, table_6_1
    from pipeline.tables import table_4_3, table_4_4, table_4_5, table_6_2, table_6_3

    builders = {"4-1": table_4.build_4_1, "4-2": table_4.build_4_2, "4-3": table_4_3.build, "4-4": table_4_4.build,
                "4-5": table_4_5.build, "5-1": table_5_1.build, "5-2": table_5_2.build, "5-3": table_5_3.build,
                "6-1": table_6_1.build, "6-2": table_6_2.build, "6-3": table_6_3.build,
                "methods": methods.build}
    if table not in builders:
        raise InputError(f"unknown table {table!r}; tables: {', '.join(builders)}")
    from pipeline.tables import render

    rows, layout = builders[table](manifest, load_results(result_paths))
    write_texts({f"{outbase}.csv": to_csv(rows), f"{outbase}.md": render.markdown(layout),
                 f"{outbase}.tex": render.latex(layout)})
