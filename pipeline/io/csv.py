"""Text tables of FRFs and time records (CSV and the dialects analyzers write), and the
canonical CSV that ``pipeline ingest`` writes.

What is read, liberally:

* **Delimiters**: ``,``, ``;`` (then a decimal comma is read as a point), tab, or runs of
  spaces (``.txt`` exports); detected from the header line and the first data row.
* **Encodings**: UTF-8 (with or without BOM), else Windows-1252/Latin-1 (``m/s²`` written by
  an analyzer on Windows).
* **An FRF**: a frequency column (``freq_hz``, ``freq``, ``frequency``, ``f``, ``Frequency
  [Hz]``, ``kHz`` too) and the response as real and imaginary parts (``re``/``im``,
  ``real``/``imag``), magnitude and phase (``mag``/``amplitude``/``abs`` and ``phase``, the
  phase in degrees or radians as its header says, else inferred from its range and noted), a
  magnitude in dB (``mag_db``, ``Amplitude [dB]``: 20 log10 of the ratio) with phase, or one
  column of complex numbers (``(1+2j)``, ``1+2i``); optionally ``coherence`` (``coh``,
  ``gamma2``).
* **Its units**: ``# response_unit:`` and ``# reference_unit:`` comment lines, a ``# unit:``
  line or a unit in the response column's header (``re [m/s^2/N]``, ``Amplitude ((m/s²)/N)``).
  Without any, the FRF's form is *unspecified*: its values are kept as written, and a stage
  whose answer depends on the form asks for it (``--form``).
* **A time record**: a time column (``time_s``, ``time``, ``t``, ``Time [s]``, ``ms``) and one
  dataset per further column, its unit a suffix (``actuator_V``, ``accel_m_s2``) or in
  brackets (``accel [g]``); a column without a unit is an *unspecified* quantity. The time
  column must be evenly sampled to within the precision it is printed with (a 1651.6 Hz record
  printed to 1 µs is even; its step is the least-squares slope of the printed times).

Comment lines start with ``#`` or ``%``; ``# key: value`` comments are settings
(``# averages: 10``, ``# dt_s: ...``).

The canonical form is ``freq_hz,re,im[,coherence]`` after comment lines that say what it is::

    # response: tip accelerometer
    # response_unit: m/s^2
    # reference: coil
    # reference_unit: N
    # averages: 10
    freq_hz,re,im,coherence
    3.75,-0.0123,0.00045,0.998

and ``time_s,<channel>_<unit>`` for a time record.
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
from pipeline.io import Entry
from pipeline.records import Channel, FRFRecord, TimeRecord
from pipeline.units import UNSPECIFIED, quantity_of_unit, ratio_of_unit, scale_to_si

#: Column-name unit suffixes of time channels, longest first when matched.
UNIT_SUFFIXES = {
    "m_s2": "m/s^2", "mm_s2": "mm/s^2", "g": "g", "m_s": "m/s", "mm_s": "mm/s", "m": "m",
    "mm": "mm", "um": "um", "N": "N", "V": "V", "mV": "mV", "rad": "rad", "1": "1", "Pa": "Pa",
    "A": "A",
}
_SI_SUFFIX = {"m/s^2": "m_s2", "m/s": "m_s", "m": "m", "N": "N", "V": "V", "rad": "rad", "1": "1",
              "Pa": "Pa", "A": "A", "m/m": "1"}

#: Column roles by header name (lower case, unit removed, spaces and dashes as underscores).
_ROLES = [
    ("freq", re.compile(r"(f|freq|frequency|frequencies|hz|f_hz|freq_hz|frequency_hz|x_value)")),
    ("time", re.compile(r"(t|time|time_s|t_s|x_value)")),
    ("re", re.compile(r"(re|real|real_part|re_?h|h_?re|frf_?re|re_?frf)")),
    ("im", re.compile(r"(im|imag|imaginary|imag_part|im_?h|h_?im|frf_?im|im_?frf)")),
    ("mag", re.compile(r"(mag|magnitude|amp|ampl|amplitude|abs|\|h\||h_?mag|modulus|mod)")),
    ("mag_db", re.compile(r"(mag|magnitude|amp|ampl|amplitude|level|h)_?db|db")),
    ("phase", re.compile(r"(phase|ph|arg|angle|h_?phase)")),
    ("phase_deg", re.compile(r"(phase|ph|arg|angle)_?deg")),
    ("phase_rad", re.compile(r"(phase|ph|arg|angle)_?rad")),
    ("coherence", re.compile(r"(coherence|coh|gamma2|gamma_?\^?2|γ²|γ\^2|γ2)")),
    ("complex", re.compile(r"(h|h1|h2|frf|value|complex|h_?complex)")),
]


class _Dialect:
    """How a file's rows split: the delimiter (``None``: runs of white space) and whether a
    comma is the decimal mark."""

    def __init__(self, delimiter: str | None, decimal_comma: bool):
        self.delimiter, self.decimal_comma = delimiter, decimal_comma

    @property
    def name(self) -> str:
        return {",": "comma", ";": "semicolon", "\t": "tab", None: "white space"}[self.delimiter] \
            + (" with decimal commas" if self.decimal_comma else "")

    def split(self, line: str) -> list[str]:
        if self.delimiter is None:
            return line.split()
        if self.delimiter == ",":
            return next(csv.reader([line]), [])
        return next(csv.reader([line], delimiter=self.delimiter), [])

    def cell(self, text: str) -> str:
        text = text.strip().strip('"').strip()
        return text.replace(",", ".") if self.decimal_comma else text


def _detect(header_line: str, data_line: str | None) -> _Dialect:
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
    return _Dialect(delim, decimal_comma)


class _Body:
    """The lines after the header: parsed in one pass by NumPy where that is exact, else row by
    row (blank rows, comment rows, quoted cells, a bad cell; the row-by-row parse names the line).

    NumPy's parser converts a cell as ``float`` does (``PyOS_string_to_double``), without the
    digit separators ``float`` also accepts, so whatever it accepts has the same value, and a
    file it refuses goes to the row-by-row parse, which finds the error or the value. The lines
    stay bytes: NumPy reads them in chunks, so a long record costs little beyond its array.
    """

    def __init__(self, data: bytes, first_record: int, dialect: _Dialect | None = None,
                 encoding: str = "utf-8"):
        self.data, self.first_record = data, first_record
        self.dialect = dialect or _Dialect(",", False)
        self.encoding = encoding
        self._rows: list[tuple[int, list[str]]] | None = None
        self._bulk = False

    def rows(self) -> list[tuple[int, list[str]]]:
        """Numbered data rows (record number, cells), without blank and comment rows."""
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
        if self._plain():
            return bool(self.data.strip(b" \t\n,;"))
        return bool(self.rows())

    def lineno(self, i: int) -> int:
        """The record number of data row `i`."""
        return self.first_record + i if self._bulk else self.rows()[i][0]

    def numbers(self, header: list[str], complex_cols: tuple[int, ...] = ()) -> np.ndarray:
        """The data as a (rows, columns) array of finite floats (complex where a column of
        `complex_cols` holds complex numbers)."""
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
        return _numbers(self.rows(), header, self.dialect, complex_cols)


#: Characters of a file in which its comment lines and header are looked for first (all of it
#: if the header does not end inside them).
PREAMBLE_CHARS = 1 << 16


def _is_number(cell: str) -> bool:
    try:
        float(cell.strip().replace(",", "."))
        return True
    except ValueError:
        return False


def _preamble(text: str) -> tuple[dict[str, str], list[str] | None, int, int, _Dialect]:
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
    return settings, None, stream.tell(), lineno, _Dialect(",", False)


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


def _split(path: Path, raw: bytes | None = None) -> tuple[dict[str, str], list[str], _Body]:
    """Comment settings, header and the data lines (of `raw`, else of the file's bytes)."""
    raw = path.read_bytes() if raw is None else raw
    text, encoding = _decode(raw)
    head = text[:PREAMBLE_CHARS]
    settings, header, pos, lineno, dialect = _preamble(head)
    # a row is parsed the same in a prefix as in the whole file if it ends inside the prefix
    if len(head) < len(text) and (header is None or pos >= len(head) or head[pos - 1] not in "\r\n"):
        settings, header, pos, lineno, dialect = _preamble(text)
    if header is None:
        raise InputError("no header line (expected freq_hz,re,im[,coherence] or time_s,...)")
    bom = len(codecs.BOM_UTF8) if raw.startswith(codecs.BOM_UTF8) else 0
    data = _Body(raw[bom + len(text[:pos].encode(encoding)):], lineno + 1, dialect, encoding)
    if not data.has_rows():
        raise InputError("header but no data rows")
    if encoding != "utf-8":
        settings.setdefault("encoding", encoding)
    if dialect.delimiter != "," or dialect.decimal_comma:
        settings.setdefault("dialect", dialect.name)
    return settings, header, data


def _numbers(rows: list[tuple[int, list[str]]], header: list[str],
             dialect: _Dialect | None = None, complex_cols: tuple[int, ...] = ()) -> np.ndarray:
    dialect = dialect or _Dialect(",", False)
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


def _name_and_unit(column: str) -> tuple[str, str | None]:
    """A header cell's name and the unit in its brackets (``Frequency [Hz]``, ``a (g)``)."""
    m = re.fullmatch(r"\s*(.*?)\s*[\[(](.*)[\])]\s*", column)
    if m and m.group(1) and m.group(2).strip():
        return m.group(1), m.group(2).strip()
    return column.strip(), None


def _key(name: str) -> str:
    return re.sub(r"[\s\-]+", "_", name.strip().lower())


def _role(column: str) -> str | None:
    name, unit = _name_and_unit(column)
    key = _key(name)
    if unit is not None:
        u = unit.strip().lower()
        if u == "db":
            key = f"{key}_db" if not key.endswith("db") else key
        elif u in ("deg", "°", "degree", "degrees") and key.startswith(("phase", "ph", "arg",
                                                                         "angle")):
            key = "phase_deg"
        elif u == "rad" and key.startswith(("phase", "ph", "arg", "angle")):
            key = "phase_rad"
    for role, pattern in _ROLES:
        if pattern.fullmatch(key):
            return role
    return None


def _frequency_scale(column: str) -> float:
    name, unit = _name_and_unit(column)
    if unit is not None and unit.strip().lower() == "khz":
        return 1e3
    if _key(name) in ("khz", "f_khz", "freq_khz"):
        return 1e3
    return 1.0


def read(path: Path, data: bytes | None = None) -> list[Entry]:
    """The datasets of a text table: one FRF, or one time record per value column.

    `data`, where given, are the file's bytes already in memory (`path` then only names it).
    """
    settings, header, rows = _split(path, data)
    first = header[0]
    first_name, first_unit = _name_and_unit(first)
    first_key = _key(first_name)
    unit = (first_unit or "").strip()
    is_time = first_key in ("time_s", "time", "t", "t_s") or unit.lower() in ("s", "ms", "sec")
    is_freq = (_role(first) == "freq" and first_key != "x_value") or \
        unit.lower() in ("hz", "khz") or first_key in ("khz", "f_khz", "freq_khz")
    if first_key == "x_value":
        dim = settings.get("x_dimension", "").lower()
        is_time, is_freq = dim == "time", dim == "frequency"
    if is_freq:
        return [_frf(path, settings, header, rows)]
    if is_time:
        return _time(path, settings, header, rows)
    raise InputError(f"first column is {first!r}; expected a frequency (freq_hz, frequency, "
                     "f [Hz]) for an FRF or a time (time_s, time, t [s]) for a time record")


def _frf_roles(header: list[str]) -> dict[str, int]:
    roles: dict[str, int] = {}
    for j, column in enumerate(header[1:], start=1):
        role = _role(column)
        if role is None or role in ("freq", "time"):
            raise InputError(f"FRF column {column!r} is none of re, im, mag, mag_db, phase, "
                             f"coherence or a complex column (columns: {','.join(header)})")
        if role in roles:
            raise InputError(f"FRF columns {header[roles[role]]!r} and {column!r} both hold the "
                             f"{role.replace('_', ' ')}")
        roles[role] = j
    phase = [r for r in ("phase", "phase_deg", "phase_rad") if r in roles]
    mags = [r for r in ("mag", "mag_db") if r in roles]
    has_ri = "re" in roles or "im" in roles
    forms = [has_ri, bool(mags or phase), "complex" in roles]
    if sum(forms) != 1 or (has_ri and not ("re" in roles and "im" in roles)) or \
            (forms[1] and (len(mags) != 1 or len(phase) != 1)):
        raise InputError(f"FRF columns are {','.join(header)}; expected the frequency and one of: "
                         "re,im | mag,phase | mag_db,phase | one complex column, then optionally "
                         "coherence")
    return roles


def _frf_units(settings: dict[str, str], header: list[str], roles: dict[str, int],
               ) -> tuple[str, str, float, str]:
    """Response and reference quantities, the factor to SI and where the units came from."""
    if "response_unit" in settings or "reference_unit" in settings:
        for key in ("response_unit", "reference_unit"):
            if key not in settings:
                raise InputError(f"a '# {'reference_unit' if key == 'response_unit' else 'response_unit'}:"
                                 f" ...' line without '# {key}: ...', so the FRF form is unknown")
        quantities, scale = [], 1.0
        for side in ("response", "reference"):
            label = settings[f"{side}_unit"]
            q = quantity_of_unit(label)
            quantities.append(q)
            factor = scale_to_si(label, q)
            scale = scale * factor if side == "response" else scale / factor
        return quantities[0], quantities[1], scale, "the # response_unit / # reference_unit lines"
    labels = []
    if settings.get("unit"):
        labels.append(("# unit", settings["unit"]))
    for role in ("re", "im", "mag", "complex"):
        if role in roles:
            unit = _name_and_unit(header[roles[role]])[1]
            if unit:
                labels.append((f"column {header[roles[role]]!r}", unit))
    if labels:
        where, label = labels[0]
        (qn, fn), (qd, fd) = ratio_of_unit(label)
        return qn, qd, fn / fd, where
    return UNSPECIFIED, UNSPECIFIED, 1.0, "none stated"


def _frf(path: Path, settings: dict[str, str], header: list[str], rows: _Body) -> Entry:
    if len(header) < 2:
        raise InputError(f"FRF has only the column {header[0]!r}")
    roles = _frf_roles(header)
    resp_q, ref_q, scale, where = _frf_units(settings, header, roles)
    complex_cols = (roles["complex"],) if "complex" in roles else ()
    data = rows.numbers(header, complex_cols)
    with np.errstate(over="ignore", invalid="ignore"):  # a non-finite result is refused below
        return _frf_record(path, settings, header, rows, roles, data, resp_q, ref_q, scale, where)


def _frf_record(path, settings, header, rows, roles, data, resp_q, ref_q, scale, where) -> Entry:
    f = data[:, 0].real * _frequency_scale(header[0])
    if "complex" in roles:
        h = data[:, roles["complex"]]
    elif "re" in roles:
        h = data[:, roles["re"]].real + 1j * data[:, roles["im"]].real
    else:
        mag = data[:, roles.get("mag", roles.get("mag_db"))].real
        if "mag_db" in roles:
            mag = 10.0 ** (mag / 20.0)
        elif np.any(mag < 0):
            bad = int(np.flatnonzero(mag < 0)[0])
            raise InputError(f"line {rows.lineno(bad)}: magnitude {mag[bad]} is negative")
        key = next(r for r in ("phase", "phase_deg", "phase_rad") if r in roles)
        ph = data[:, roles[key]].real
        if key == "phase":  # unit not stated: degrees if it ever leaves [-2 pi, 2 pi]
            deg = bool(np.max(np.abs(ph)) > 2 * np.pi + 1e-6)
            settings = dict(settings, phase_unit_assumed="deg" if deg else
                            "rad (the phase column states no unit and stays within 2 pi)")
            key = "phase_deg" if deg else "phase_rad"
        h = mag * np.exp(1j * (np.deg2rad(ph) if key == "phase_deg" else ph))
    n_avg = settings.get("averages")
    if n_avg is not None:
        try:
            n_avg = int(n_avg)
        except ValueError:
            raise InputError(f"'# averages: {n_avg}' is not a whole number") from None
    if resp_q == UNSPECIFIED:
        settings = dict(settings, units="not stated: the FRF's form is unspecified")
    elif where != "the # response_unit / # reference_unit lines":
        settings = dict(settings, units_from=where)
    record = FRFRecord(
        freq_hz=f, h=h * scale,
        response=Channel(settings.get("response", resp_q), resp_q),
        reference=Channel(settings.get("reference", ref_q), ref_q),
        coherence=data[:, roles["coherence"]].real if "coherence" in roles else None,
        n_averages=n_avg, source=str(path), dataset=1, settings=settings)
    return Entry(1, "frf", f"CSV FRF {record.form} ({record.unit}), {record.freq_hz.size} lines",
                 record)


def _unit_of_column(name: str) -> tuple[str, str | None]:
    """A time column's channel name and unit label (``None``: the column states none)."""
    base, unit = _name_and_unit(name)
    if unit is not None:
        return base, unit
    for suffix in sorted(UNIT_SUFFIXES, key=len, reverse=True):
        if name.endswith("_" + suffix) and len(name) > len(suffix) + 1:
            return name[: -len(suffix) - 1], UNIT_SUFFIXES[suffix]
    return name, None


def _printed_step(t: np.ndarray) -> float:
    """The rounding step of printed times: 10^-d for the fewest decimals d that hold them."""
    scale = max(float(np.max(np.abs(t))), 1e-300)
    for d in range(0, 13):
        q = 10.0 ** -d
        x = t / q
        if np.all(np.abs(x - np.round(x)) <= 1e-6 * max(1.0, scale / q * 1e-9)):
            return q
    return 0.0


def _time(path: Path, settings: dict[str, str], header: list[str], rows: _Body) -> list[Entry]:
    if len(header) < 2:
        raise InputError("time file has no value column after the time column")
    if len(set(header)) != len(header):
        raise InputError(f"duplicated column names in {','.join(header)}")
    data = rows.numbers(header)
    t_unit = (_name_and_unit(header[0])[1] or ("ms" if _key(header[0]) == "time_ms" else "s"))
    with np.errstate(over="ignore"):
        t = data[:, 0] * scale_to_si(t_unit, "time")
    if not np.all(np.isfinite(t)):
        raise InputError(f"{header[0]} holds a time that is not finite")
    if t.size < 2:
        raise InputError("a time record needs at least 2 samples")
    steps = np.diff(t)
    if np.any(steps <= 0):
        bad = int(np.flatnonzero(steps <= 0)[0])
        raise InputError(f"{header[0]} is not increasing at line {rows.lineno(bad + 1)}")
    k = np.arange(t.size, dtype=float)
    dt = (t[-1] - t[0]) / (t.size - 1)
    if np.max(np.abs(steps - dt)) > 1e-6 * dt:
        # printed with fewer digits than its step needs: even within the printing's rounding
        q = _printed_step(data[:, 0]) * scale_to_si(t_unit, "time")
        kc = k - k.mean()
        slope = float(kc @ (t - t.mean()) / (kc @ kc))
        off = float(t.mean() - slope * k.mean())
        resid = t - (off + slope * k)
        # (the printing must resolve the step: rounding to 5 % of it or finer)
        if not (0 < q <= 0.05 * slope and
                np.max(np.abs(resid)) <= 0.5 * q * (1 + 1e-6) + 1e-12 * abs(t).max()):
            raise InputError(f"{header[0]} is not evenly sampled (steps {steps.min():g}.."
                             f"{steps.max():g} s)")
        dt = slope
        settings = dict(settings, dt_from=f"least-squares slope of the time column (printed to "
                        f"{q:g} s, steps {steps.min():g}..{steps.max():g} s)")
        t = off + slope * k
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
        if unit is None or unit.lower() == UNSPECIFIED:
            q, factor = UNSPECIFIED, 1.0
            rec_settings = dict(settings, unit="not stated")
        else:
            q = quantity_of_unit(unit)
            factor = scale_to_si(unit, q)
            rec_settings = settings
        with np.errstate(over="ignore"):  # a non-finite sample is refused by the record
            values = data[:, j] * factor
        if len(header) == 2 and settings.get("channel"):
            channel = settings["channel"]  # the name as the canonical file states it
        record = TimeRecord(t0_s=float(t[0]), dt_s=float(dt), values=values,
                            channel=Channel(channel, q), source=str(path),
                            dataset=j, settings=rec_settings)
        entries.append(Entry(j, "time", f"CSV time record {name} ({t.size} samples)", record))
    return entries


def _comments(settings: dict[str, str]) -> str:
    lines = []
    for key, value in settings.items():
        text = " ".join(str(value).split())
        lines.append(f"# {key}: {text}\n")
    return "".join(lines)


def format_record(rec: FRFRecord | TimeRecord) -> str:
    """The canonical CSV of a record (what ``pipeline ingest`` writes)."""
    return format_frf(rec) if isinstance(rec, FRFRecord) else format_time(rec)


def format_frf(rec: FRFRecord) -> str:
    """The canonical CSV text of an FRF (SI units, exact round trip through :func:`read`)."""
    settings = {"kind": "frf", "form": rec.form, "response": rec.response.name,
                "response_unit": rec.response.unit, "reference": rec.reference.name,
                "reference_unit": rec.reference.unit}
    if rec.form == UNSPECIFIED:  # read back as unspecified: no unit lines
        del settings["response_unit"], settings["reference_unit"]
        settings["units"] = "not stated"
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
    name = "_".join(re.sub(r"[^0-9A-Za-z]+", " ", rec.channel.name.replace("+", "p")
                           .replace("-", "m")).split())
    column = f"{name or 'value'}_{_SI_SUFFIX.get(rec.unit, '1')}" \
        if rec.channel.quantity != UNSPECIFIED else f"{name or 'value'} [unspecified]"
    settings = {"kind": "time", "channel": rec.channel.name, "unit": rec.unit,
                "dt_s": repr(rec.dt_s), "source": rec.origin}
    if rec.dataset is not None:
        settings["source_dataset"] = str(rec.dataset)
    if "date" in rec.settings:
        settings["date"] = rec.settings["date"]
    t = rec.time_s
    body = "\n".join(f"{float(t[i])!r},{float(rec.values[i])!r}" for i in range(t.size))
    return _comments(settings) + f"time_s,{column}\n" + body + "\n"
