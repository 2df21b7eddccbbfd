"""Plain CSV recordings, and the canonical CSV that ``pipeline ingest`` writes.

An FRF file has the columns ``freq_hz,re,im[,coherence]`` and names its form in ``# key: value``
comment lines before the header, because a bare ratio of numbers does not say what it is::

    # response: tip accelerometer
    # response_unit: m/s^2
    # reference: coil
    # reference_unit: N
    # averages: 10
    freq_hz,re,im,coherence
    3.75,-0.0123,0.00045,0.998

``response_unit`` and ``reference_unit`` are required (any unit of :mod:`pipeline.units`; values
are calibrated to SI on reading); ``averages``, ``response``, ``reference``, ``source`` and other
keys are optional settings.

A time file has the columns ``time_s,<channel>_<unit>...``, one dataset per value column, the
unit a suffix of the column name (``actuator_V``, ``accel_m_s2``), evenly sampled.
"""

from __future__ import annotations

import codecs
import csv
import io
import math
from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.io import Entry
from pipeline.records import Channel, FRFRecord, TimeRecord
from pipeline.units import quantity_of_unit, scale_to_si

#: Column-name unit suffixes of time channels, longest first when matched.
UNIT_SUFFIXES = {
    "m_s2": "m/s^2", "mm_s2": "mm/s^2", "g": "g", "m_s": "m/s", "mm_s": "mm/s", "m": "m",
    "mm": "mm", "um": "um", "N": "N", "V": "V", "mV": "mV", "rad": "rad", "1": "1",
}
_SI_SUFFIX = {"m/s^2": "m_s2", "m/s": "m_s", "m": "m", "N": "N", "V": "V", "rad": "rad", "1": "1"}
_FRF_COLUMNS = ["freq_hz", "re", "im"]


class _Body:
    """The lines after the header: parsed in one pass by NumPy where that is exact, else row by
    row (blank rows, comment rows, quoted cells, a bad cell; the row-by-row parse names the line).

    NumPy's parser converts a cell as ``float`` does (``PyOS_string_to_double``), without the
    digit separators ``float`` also accepts, so whatever it accepts has the same value, and a
    file it refuses goes to the row-by-row parse, which finds the error or the value. The lines
    stay UTF-8 bytes: NumPy reads them in chunks, so a long record costs little beyond its array.
    """

    def __init__(self, data: bytes, first_record: int):
        self.data, self.first_record = data, first_record
        self._rows: list[tuple[int, list[str]]] | None = None
        self._bulk = False

    def rows(self) -> list[tuple[int, list[str]]]:
        """Numbered data rows (record number, cells), without blank and comment rows."""
        if self._rows is None:
            rows = []
            reader = csv.reader(io.StringIO(self.data.decode("utf-8"), newline=""))
            for lineno, row in enumerate(reader, start=self.first_record):
                if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
                    continue
                rows.append((lineno, row))
            self._rows = rows
        return self._rows

    def _plain(self) -> bool:
        return not any(c in self.data for c in (b'"', b"#", b"\r"))

    def has_rows(self) -> bool:
        if self._plain():
            return bool(self.data.strip(b" \t\n,"))
        return bool(self.rows())

    def lineno(self, i: int) -> int:
        """The record number of data row `i`."""
        return self.first_record + i if self._bulk else self.rows()[i][0]

    def numbers(self, header: list[str]) -> np.ndarray:
        """The data as a (rows, columns) array of finite floats."""
        if self._plain():
            lines = self.data.count(b"\n") + (not self.data.endswith(b"\n"))
            try:
                data = np.loadtxt(io.BytesIO(self.data), delimiter=",", dtype=float, ndmin=2,
                                  comments=None, encoding="utf-8")
            except ValueError:
                data = None
            if data is not None and data.shape == (lines, len(header)) and \
                    np.isfinite(data).all():
                self._bulk = True
                return data
        return _numbers(self.rows(), header)


#: Characters of a file in which its comment lines and header are looked for first (all of it
#: if the header does not end inside them).
PREAMBLE_CHARS = 1 << 16


def _preamble(text: str) -> tuple[dict[str, str], list[str] | None, int, int]:
    """Comment settings, header, the position after the header row and its record number."""
    settings: dict[str, str] = {}
    stream = io.StringIO(text, newline="")
    lineno = 0
    for lineno, row in enumerate(csv.reader(stream), start=1):
        if not row or all(not c.strip() for c in row):
            continue
        if row[0].lstrip().startswith("#"):
            body = ",".join(row).lstrip()[1:]
            if ":" in body:
                key, value = body.split(":", 1)
                settings[key.strip().lower()] = value.strip()
            continue
        return settings, [c.strip() for c in row], stream.tell(), lineno
    return settings, None, stream.tell(), lineno


def _split(path: Path) -> tuple[dict[str, str], list[str], _Body]:
    """Comment settings, header and the data lines."""
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputError(f"not a text file (byte {err.start} is not UTF-8)") from None
    head = text[:PREAMBLE_CHARS]
    settings, header, pos, lineno = _preamble(head)
    # a row is parsed the same in a prefix as in the whole file if it ends inside the prefix
    if len(head) < len(text) and (header is None or pos >= len(head) or head[pos - 1] not in "\r\n"):
        settings, header, pos, lineno = _preamble(text)
    if header is None:
        raise InputError("no header line (expected freq_hz,re,im[,coherence] or time_s,...)")
    bom = len(codecs.BOM_UTF8) if raw.startswith(codecs.BOM_UTF8) else 0
    data = _Body(raw[bom + len(text[:pos].encode("utf-8")):], lineno + 1)
    if not data.has_rows():
        raise InputError("header but no data rows")
    return settings, header, data


def _numbers(rows: list[tuple[int, list[str]]], header: list[str]) -> np.ndarray:
    out = np.empty((len(rows), len(header)))
    for i, (lineno, row) in enumerate(rows):
        if len(row) != len(header):
            raise InputError(f"line {lineno} has {len(row)} fields, the header names {len(header)}")
        for j, cell in enumerate(row):
            try:
                out[i, j] = float(cell)
            except ValueError:
                raise InputError(f"line {lineno}, column {header[j]!r}: {cell.strip()!r} is not a "
                                 "number") from None
            if not math.isfinite(out[i, j]):
                raise InputError(f"line {lineno}, column {header[j]!r}: {cell.strip()} is not finite")
    return out


def read(path: Path) -> list[Entry]:
    """The datasets of a CSV file: one FRF, or one time record per value column."""
    settings, header, rows = _split(path)
    if header[:1] == ["freq_hz"]:
        return [_frf(path, settings, header, rows)]
    if header[:1] == ["time_s"]:
        return _time(path, settings, header, rows)
    raise InputError(f"first column is {header[0]!r}; expected 'freq_hz' (FRF) or 'time_s' (time)")


def _frf(path: Path, settings: dict[str, str], header: list[str], rows: _Body) -> Entry:
    if header[:3] != _FRF_COLUMNS or header[3:] not in ([], ["coherence"]):
        raise InputError(f"FRF columns are {','.join(header)}; expected freq_hz,re,im[,coherence]")
    for key in ("response_unit", "reference_unit"):
        if key not in settings:
            raise InputError(f"no '# {key}: ...' line, so the FRF form is unknown "
                             "(e.g. '# response_unit: m/s^2' and '# reference_unit: N')")
    quantities = []
    scale = 1.0
    for side in ("response", "reference"):
        label = settings[f"{side}_unit"]
        q = quantity_of_unit(label)
        quantities.append(q)
        factor = scale_to_si(label, q)
        scale = scale * factor if side == "response" else scale / factor
    data = rows.numbers(header)
    n_avg = settings.get("averages")
    if n_avg is not None:
        try:
            n_avg = int(n_avg)
        except ValueError:
            raise InputError(f"'# averages: {n_avg}' is not a whole number") from None
    record = FRFRecord(
        freq_hz=data[:, 0], h=(data[:, 1] + 1j * data[:, 2]) * scale,
        response=Channel(settings.get("response", quantities[0]), quantities[0]),
        reference=Channel(settings.get("reference", quantities[1]), quantities[1]),
        coherence=data[:, 3] if len(header) == 4 else None, n_averages=n_avg,
        source=str(path), dataset=1, settings=settings)
    return Entry(1, "frf", f"CSV FRF {record.form} ({record.unit}), {record.freq_hz.size} lines",
                 record)


def _unit_of_column(name: str) -> tuple[str, str]:
    for suffix in sorted(UNIT_SUFFIXES, key=len, reverse=True):
        if name.endswith("_" + suffix) and len(name) > len(suffix) + 1:
            return name[: -len(suffix) - 1], UNIT_SUFFIXES[suffix]
    raise InputError(f"column {name!r} names no unit; end it with one of "
                     f"{', '.join('_' + s for s in UNIT_SUFFIXES)} (e.g. actuator_V)")


def _time(path: Path, settings: dict[str, str], header: list[str], rows: _Body) -> list[Entry]:
    if len(header) < 2:
        raise InputError("time file has no value column after time_s")
    if len(set(header)) != len(header):
        raise InputError(f"duplicated column names in {','.join(header)}")
    data = rows.numbers(header)
    t = data[:, 0]
    if t.size < 2:
        raise InputError("a time record needs at least 2 samples")
    steps = np.diff(t)
    dt = (t[-1] - t[0]) / (t.size - 1)
    if np.any(steps <= 0):
        bad = int(np.flatnonzero(steps <= 0)[0])
        raise InputError(f"time_s is not increasing at line {rows.lineno(bad + 1)}")
    if np.max(np.abs(steps - dt)) > 1e-6 * dt:
        raise InputError(f"time_s is not evenly sampled (steps {steps.min():g}..{steps.max():g} s)")
    stated = settings.get("dt_s")
    if stated is not None:
        try:
            stated_dt = float(stated)
        except ValueError:
            raise InputError(f"'# dt_s: {stated}' is not a number") from None
        if not abs(stated_dt - dt) <= 1e-9 * dt:
            raise InputError(f"'# dt_s: {stated}' disagrees with the time_s column ({dt!r} s)")
        dt = stated_dt
    entries = []
    for j, name in enumerate(header[1:], start=1):
        channel, unit = _unit_of_column(name)
        q = quantity_of_unit(unit)
        record = TimeRecord(t0_s=float(t[0]), dt_s=float(dt), values=data[:, j] * scale_to_si(unit, q),
                            channel=Channel(channel, q), source=str(path),
                            dataset=j, settings=settings)
        entries.append(Entry(j, "time", f"CSV time record {name} ({t.size} samples)", record))
    return entries


def _comments(settings: dict[str, str]) -> str:
    lines = []
    for key, value in settings.items():
        text = " ".join(str(value).split())
        lines.append(f"# {key}: {text}\n")
    return "".join(lines)


def format_frf(rec: FRFRecord) -> str:
    """The canonical CSV text of an FRF (SI units, exact round trip through :func:`read`)."""
    settings = {"kind": "frf", "form": rec.form, "response": rec.response.name,
                "response_unit": rec.response.unit, "reference": rec.reference.name,
                "reference_unit": rec.reference.unit}
    if rec.n_averages is not None:
        settings["averages"] = str(rec.n_averages)
    settings["source"] = rec.origin
    if rec.dataset is not None:
        settings["source_dataset"] = str(rec.dataset)
    for key in ("date", "id1"):
        if key in rec.settings:
            settings[key] = rec.settings[key]
    cols = "freq_hz,re,im" + (",coherence" if rec.coherence is not None else "")
    body = []
    for i in range(rec.freq_hz.size):
        cells = [repr(float(rec.freq_hz[i])), repr(float(rec.h[i].real)), repr(float(rec.h[i].imag))]
        if rec.coherence is not None:
            cells.append(repr(float(rec.coherence[i])))
        body.append(",".join(cells))
    return _comments(settings) + cols + "\n" + "\n".join(body) + "\n"


def format_time(rec: TimeRecord) -> str:
    """The canonical CSV text of one time record (SI units; the sample times are t0 + k dt)."""
    name = "_".join(rec.channel.name.replace(":", " ").replace("+", "p").replace("-", "m").split())
    column = f"{name or 'value'}_{_SI_SUFFIX.get(rec.unit, '1')}"
    settings = {"kind": "time", "channel": rec.channel.name, "unit": rec.unit,
                "dt_s": repr(rec.dt_s), "source": rec.origin}
    if rec.dataset is not None:
        settings["source_dataset"] = str(rec.dataset)
    if "date" in rec.settings:
        settings["date"] = rec.settings["date"]
    t = rec.time_s
    body = "\n".join(f"{float(t[i])!r},{float(rec.values[i])!r}" for i in range(t.size))
    return _comments(settings) + f"time_s,{column}\n" + body + "\n"
