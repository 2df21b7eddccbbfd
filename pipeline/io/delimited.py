"""Delimited text tables as analyzers export them: the dialect (delimiter, decimal comma),
the encoding, the comment settings and header before the data, and the data rows as numbers.

:mod:`pipeline.io.columns` says what a header names; :mod:`pipeline.io.csv` builds FRFs and
time records from these pieces.
"""

from __future__ import annotations

import codecs
import csv
import io
import math
import re
from pathlib import Path

import numpy as np

from pipeline.errors import InputError

class Dialect:
    """How a file's rows split: the delimiter (``None``: runs of white space) and whether a
    comma is the decimal mark."""

    def __init__(self, delimiter: str | None, decimal_comma: bool):
        self.delimiter, self.decimal_comma = delimiter, decimal_comma

    @property
    def name(self) -> str:
        """The dialect in words (``"semicolon with decimal commas"``), for settings and errors."""
        return {",": "comma", ";": "semicolon", "\t": "tab", None: "white space"}[self.delimiter] \
            + (" with decimal commas" if self.decimal_comma else "")

    def split(self, line: str) -> list[str]:
        """The cells of one `line` (quotes honoured for a delimiter, none for white space).

        Parameters
        ----------
        line : str
            One line of the file, without its end.

        Returns
        -------
        list of str
            Its cells as written.
        """
        if self.delimiter is None:
            return line.split()
        if self.delimiter == ",":
            return next(csv.reader([line]), [])
        return next(csv.reader([line], delimiter=self.delimiter), [])

    def cell(self, text: str) -> str:
        """A cell's `text` as a number's text: stripped of blanks and quotes, a decimal comma
        made a point.

        Parameters
        ----------
        text : str
            The cell as written.

        Returns
        -------
        str
            The text ``float`` reads.
        """
        text = text.strip().strip('"').strip()
        return text.replace(",", ".") if self.decimal_comma else text


def _detect(header_line: str, data_line: str | None) -> Dialect:
    """The dialect of a header line and the first data row after it."""
    sample = data_line if data_line is not None else header_line
    if "\t" in header_line or (data_line is not None and "\t" in data_line):
        delim = "\t"
    elif ";" in header_line or (data_line is not None and ";" in data_line):
        delim = ";"
    elif "," in header_line:
        delim = ","
    else:
        delim = None
    decimal_comma = delim != "," and bool(re.search(r"\d,\d", sample))
    return Dialect(delim, decimal_comma)


class Body:
    """The lines after the header: parsed in one pass by NumPy where that is exact, else row by
    row (blank rows, comment rows, quoted cells, a bad cell; the row-by-row parse names the line).

    NumPy's parser converts a cell as ``float`` does (``PyOS_string_to_double``), without the
    digit separators ``float`` also accepts, so whatever it accepts has the same value, and a
    file it refuses goes to the row-by-row parse, which finds the error or the value. The lines
    stay bytes: NumPy reads them in chunks, so a long record costs little beyond its array.
    """

    def __init__(self, data: bytes, first_record: int, dialect: Dialect | None = None,
                 encoding: str = "utf-8"):
        self.data, self.first_record = data, first_record
        self.dialect = dialect or Dialect(",", False)
        self.encoding = encoding
        self._rows: list[tuple[int, list[str]]] | None = None
        self._bulk = False
        #: the numbers the lines hold, where the caller formatted them (see :meth:`known`)
        self._known: np.ndarray | None = None

    def known(self, numbers: np.ndarray) -> None:
        """Take `numbers` as what the lines hold, unparsed: the caller formatted the lines from
        them as text that reads back exactly (``repr`` of each double, the canonical CSV), so
        parsing would give the same array. Where the shape disagrees with the lines they are
        parsed after all.

        Parameters
        ----------
        numbers : ndarray, shape (rows, columns)
            Finite doubles, one row per data line.
        """
        self._known = np.ascontiguousarray(numbers, dtype=float)

    def rows(self) -> list[tuple[int, list[str]]]:
        """Numbered data rows (record number, cells), without blank and comment rows.

        Returns
        -------
        list of (int, list of str)
            Record number and cells of each data row.
        """
        if self._rows is None:
            rows = []
            text = self.data.decode(self.encoding)
            d = self.dialect
            if d.delimiter is None:
                lines = ((i, ln.split()) for i, ln in enumerate(text.splitlines(),
                                                                 start=self.first_record))
            else:
                reader = csv.reader(io.StringIO(text, newline=""), delimiter=d.delimiter)
                lines = enumerate(reader, start=self.first_record)
            for lineno, row in lines:
                if not row or all(not c.strip() for c in row) or \
                        row[0].lstrip().startswith(("#", "%")):
                    continue
                rows.append((lineno, row))
            self._rows = rows
        return self._rows

    def _plain(self) -> bool:
        return not any(c in self.data for c in (b'"', b"#", b"%", b"\r"))

    def has_rows(self) -> bool:
        """Whether any data row follows the header.

        Returns
        -------
        bool
            Whether any data row follows the header.
        """
        if self._plain():
            return bool(self.data.strip(b" \t\n,;"))
        return bool(self.rows())

    def lineno(self, i: int) -> int:
        """The record number of data row `i`.

        Parameters
        ----------
        i : int
            A data row's index.

        Returns
        -------
        int
            Its record number in the file.
        """
        return self.first_record + i if self._bulk else self.rows()[i][0]

    def numbers(self, header: list[str], complex_cols: tuple[int, ...] = ()) -> np.ndarray:
        """The data as a (rows, columns) array of finite floats (complex where a column of
        `complex_cols` holds complex numbers).

        Parameters
        ----------
        header : list of str
            The header's cells.
        complex_cols : tuple of int
            Columns of complex numbers.

        Returns
        -------
        ndarray, shape (rows, len(header))
            The data.

        Raises
        ------
        InputError
            A bad cell or row (:func:`parse_rows`).
        """
        if self._known is not None and not complex_cols:
            lines = self.data.count(b"\n") + (not self.data.endswith(b"\n"))
            if self._known.shape == (lines, len(header)) and np.isfinite(self._known).all():
                self._bulk = True
                return self._known
        if self._plain() and not complex_cols:
            data = self.data.replace(b",", b".") if self.dialect.decimal_comma else self.data
            lines = data.count(b"\n") + (not data.endswith(b"\n"))
            try:
                out = np.loadtxt(io.BytesIO(data), delimiter=self.dialect.delimiter, dtype=float,
                                 ndmin=2, comments=None, encoding=self.encoding)
            except ValueError:
                out = None
            if out is not None and out.shape == (lines, len(header)) and np.isfinite(out).all():
                self._bulk = True
                return out
        return parse_rows(self.rows(), header, self.dialect, complex_cols)


#: Characters of a file in which its comment lines and header are looked for first (all of it
#: if the header does not end inside them).
PREAMBLE_CHARS = 1 << 16


#: A line before the header that states a setting, as analyzers' text exports write them
#: uncommented (``Units: Ratio``, ``Title:\thammer test``): a name, a colon, its value.
_PREAMBLE_LINE = re.compile(r"([A-Za-z][A-Za-z0-9 _./()-]*?)\s*:\s*(.*)", re.S)


def _is_number(cell: str) -> bool:
    try:
        float(cell.strip().replace(",", "."))
        return True
    except ValueError:
        return False


def _preamble(text: str) -> tuple[dict[str, str], list[str] | None, int, int, Dialect]:
    """Comment settings, header, the position after the header row, its record number and the
    dialect."""
    settings: dict[str, str] = {}
    stream = io.StringIO(text, newline="")
    lineno = 0
    before = 0
    reader = csv.reader(stream)
    for lineno, row in enumerate(reader, start=1):
        after = stream.tell()
        line = text[before:after]
        before = after
        if not row or all(not c.strip() for c in row) or not line.strip(",;\t \r\n"):
            continue
        if row[0].lstrip().startswith(("#", "%")):
            body = ",".join(row).lstrip()[1:]
            if ":" in body:
                key, value = body.split(":", 1)
                settings[key.strip().lower()] = value.strip().strip(",;\t").strip()
            continue
        said = _PREAMBLE_LINE.fullmatch(line.strip())
        if said is not None:  # an analyzer's uncommented "Units: Ratio" line before the header
            settings[said.group(1).strip().lower()] = said.group(2).strip()
            continue
        line = line.rstrip("\r\n")
        rest = text[after:after + 4096].splitlines()
        nxt = next((ln for ln in rest if ln.strip() and
                    not ln.lstrip().startswith(("#", "%"))), None)
        dialect = _detect(line, nxt)
        header = [c.strip() for c in (row if dialect.delimiter == "," else dialect.split(line))]
        if dialect.delimiter is None and nxt is not None and len(header) != len(nxt.split()):
            # names with spaces: columns apart by two or more spaces
            header = [c.strip() for c in re.split(r"\s{2,}", line.strip())]
        if all(_is_number(c) for c in header if c):
            raise InputError(f"line {lineno} holds numbers where a header line naming the "
                             "columns is expected (e.g. freq_hz,re,im or time_s,value)")
        return settings, header, after, lineno, dialect
    return settings, None, stream.tell(), lineno, Dialect(",", False)


def _decode(raw: bytes) -> tuple[str, str]:
    try:
        return raw.decode("utf-8-sig"), "utf-8"
    except UnicodeDecodeError:
        pass
    if b"\x00" in raw[:4096]:
        raise InputError("not a text file (it holds NUL bytes)")
    try:
        return raw.decode("cp1252"), "cp1252"
    except UnicodeDecodeError:
        return raw.decode("latin-1"), "latin-1"


def split_table(path: Path, raw: bytes | None = None,
                expected: str = "freq_hz,re,im[,coherence] or time_s,...",
                ) -> tuple[dict[str, str], list[str], Body]:
    """Split a text table into its comment settings, header and data lines.

    Parameters
    ----------
    path : Path
        The file (read unless `raw` is given; named in errors).
    raw : bytes, optional
        The file's bytes, where already in memory.
    expected : str, optional
        The header a missing one is told to be (FRF and time tables by default).

    Returns
    -------
    settings : dict of str to str
        ``# key: value`` comments (keys lower case), plus ``encoding`` and ``dialect`` where
        they are not UTF-8 and comma.
    header : list of str
        The header's cells.
    data : Body
        The lines after the header.

    Raises
    ------
    InputError
        No header line, numbers where the header should be, no data rows, or not text.
    """
    raw = path.read_bytes() if raw is None else raw
    text, encoding = _decode(raw)
    head = text[:PREAMBLE_CHARS]
    settings, header, pos, lineno, dialect = _preamble(head)
    # a row is parsed the same in a prefix as in the whole file if it ends inside the prefix
    if len(head) < len(text) and (header is None or pos >= len(head) or head[pos - 1] not in "\r\n"):
        settings, header, pos, lineno, dialect = _preamble(text)
    if header is None:
        raise InputError(f"no header line (expected {expected})")
    bom = len(codecs.BOM_UTF8) if raw.startswith(codecs.BOM_UTF8) else 0
    data = Body(raw[bom + len(text[:pos].encode(encoding)):], lineno + 1, dialect, encoding)
    if not data.has_rows():
        raise InputError("header but no data rows")
    if encoding != "utf-8":
        settings.setdefault("encoding", encoding)
    if dialect.delimiter != "," or dialect.decimal_comma:
        settings.setdefault("dialect", dialect.name)
    return settings, header, data


def parse_rows(rows: list[tuple[int, list[str]]], header: list[str],
               dialect: Dialect | None = None, complex_cols: tuple[int, ...] = ()) -> np.ndarray:
    """Numbered data rows as numbers, row by row, each bad cell named by line and column.

    Parameters
    ----------
    rows : list of (int, list of str)
        Record number and cells of every data row (:meth:`Body.rows`).
    header : list of str
        The header's cells (one per column).
    dialect : Dialect, optional
        How the cells were written (comma-separated with decimal points by default).
    complex_cols : tuple of int
        Columns holding complex numbers (``1+2j``, ``(1+2i)``).

    Returns
    -------
    ndarray, shape (len(rows), len(header))
        Finite floats, complex where `complex_cols` is not empty.

    Raises
    ------
    InputError
        A row with another number of fields than the header, a cell that is no number or not
        finite.
    """
    dialect = dialect or Dialect(",", False)
    out = np.empty((len(rows), len(header)), dtype=complex if complex_cols else float)
    for i, (lineno, row) in enumerate(rows):
        if len(row) != len(header):
            if len(row) > len(header) and all(not c.strip() for c in row[len(header):]):
                row = row[:len(header)]  # trailing delimiters
            else:
                raise InputError(f"line {lineno} has {len(row)} fields, the header names "
                                 f"{len(header)} ({dialect.name} separated)")
        for j, cell in enumerate(row):
            text = dialect.cell(cell) if dialect.delimiter != "," else cell
            try:
                if j in complex_cols:
                    value = complex(text.strip().replace(" ", "").replace("i", "j"))
                    ok = math.isfinite(value.real) and math.isfinite(value.imag)
                else:
                    value = float(text)
                    ok = math.isfinite(value)
            except ValueError:
                raise InputError(f"line {lineno}, column {header[j]!r}: {cell.strip()!r} is not a "
                                 "number") from None
            if not ok:
                raise InputError(f"line {lineno}, column {header[j]!r}: {cell.strip()} is not finite")
            out[i, j] = value
    return out
