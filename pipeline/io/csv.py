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

import re
from pathlib import Path

import numpy as np

from pipeline.errors import InputError, listed
from pipeline.io import Entry
from pipeline.io.columns import column_key, column_role, frequency_scale, name_and_unit
from pipeline.io.delimited import Body, split_table
from pipeline.records import Channel, FRFRecord, TimeRecord
from pipeline.records.channel import direction_code
from pipeline.units import UNSPECIFIED, quantity_of_unit, ratio_of_unit, scale_to_si

#: Column-name unit suffixes of time channels, longest first when matched.
UNIT_SUFFIXES = {
    "m_s2": "m/s^2", "mm_s2": "mm/s^2", "g": "g", "m_s": "m/s", "mm_s": "mm/s", "m": "m",
    "mm": "mm", "um": "um", "N": "N", "V": "V", "mV": "mV", "rad": "rad", "1": "1", "Pa": "Pa",
    "A": "A",
}
_SI_SUFFIX = {"m/s^2": "m_s2", "m/s": "m_s", "m": "m", "N": "N", "V": "V", "rad": "rad", "1": "1",
              "Pa": "Pa", "A": "A", "m/m": "1"}

def read(path: Path, data: bytes | None = None, numbers: np.ndarray | None = None,
         ) -> list[Entry]:
    """The datasets of a text table: one FRF, or one time record per value column.

    `data`, where given, are the file's bytes already in memory (`path` then only names it).

    Parameters
    ----------
    path : Path
        The file.
    data : bytes, optional
        Its bytes, where already in memory.
    numbers : ndarray, shape (rows, columns), optional
        The numbers of `data`'s body where the caller wrote it from them (:func:`canonical`):
        taken as they are instead of parsed.

    Returns
    -------
    list of Entry
        The FRF, or the time records, calibrated to SI.

    Raises
    ------
    InputError
        A table these rules cannot read, naming the line or column.
    """
    settings, header, rows = split_table(path, data)
    if numbers is not None:
        rows.known(numbers)
    first = header[0]
    first_name, first_unit = name_and_unit(first)
    first_key = column_key(first_name)
    unit = (first_unit or "").strip()
    is_time = first_key in ("time_s", "time", "t", "t_s") or unit.lower() in ("s", "ms", "sec")
    is_freq = (column_role(first) == "freq" and first_key != "x_value") or \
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
        role = column_role(column)
        if role is None or role in ("freq", "time"):
            raise InputError(f"FRF column {column!r} is none of re, im, mag, mag_db, phase, "
                             f"coherence or a complex column (columns: {listed(header, ',')})")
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
        raise InputError(f"FRF columns are {listed(header, ',')}; expected the frequency and one of: "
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
            unit = name_and_unit(header[roles[role]])[1]
            if unit:
                labels.append((f"column {header[roles[role]]!r}", unit))
    if labels:
        where, label = labels[0]
        (qn, fn), (qd, fd) = ratio_of_unit(label)
        return qn, qd, fn / fd, where
    return UNSPECIFIED, UNSPECIFIED, 1.0, "none stated"


def _frf(path: Path, settings: dict[str, str], header: list[str], rows: Body) -> Entry:
    if len(header) < 2:
        raise InputError(f"FRF has only the column {header[0]!r}")
    roles = _frf_roles(header)
    resp_q, ref_q, scale, where = _frf_units(settings, header, roles)
    complex_cols = (roles["complex"],) if "complex" in roles else ()
    data = rows.numbers(header, complex_cols)
    with np.errstate(over="ignore", invalid="ignore"):  # a non-finite result is refused below
        return _frf_record(path, settings, header, rows, roles, data, resp_q, ref_q, scale, where)


def _frf_record(path, settings, header, rows, roles, data, resp_q, ref_q, scale, where) -> Entry:
    f = data[:, 0].real * frequency_scale(header[0])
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
        response=Channel(settings.get("response", resp_q), resp_q, *_point(settings, "response")),
        reference=Channel(settings.get("reference", ref_q), ref_q,
                          *_point(settings, "reference")),
        coherence=data[:, roles["coherence"]].real if "coherence" in roles else None,
        n_averages=n_avg, source=str(path), dataset=1, settings=settings)
    return Entry(1, "frf", f"CSV FRF {record.form} ({record.unit}), {record.freq_hz.size} lines",
                 record)


def _point(settings: dict[str, str], side: str) -> tuple[int | None, int | None]:
    """The node and direction of an FRF's `side` ("response" or "reference") from its
    ``# response_node: 3`` and ``# response_direction: +Z`` lines (a roving test's CSV set);
    ``# node`` and ``# direction`` name the response's."""
    keys = (f"{side}_node", f"{side}_direction") + (("node", "direction") if side == "response"
                                                    else ())
    node = settings.get(keys[0], settings.get(keys[2]) if len(keys) > 2 else None)
    direction = settings.get(keys[1], settings.get(keys[3]) if len(keys) > 2 else None)
    if node is not None:
        try:
            node = int(node)
        except ValueError:
            raise InputError(f"'# {keys[0]}: {node}' is not a whole number") from None
    return node, None if direction is None else direction_code(direction)


def _column_point(settings: dict[str, str], channel: str,
                  only: bool) -> tuple[int | None, int | None]:
    """The node and direction of a time column `channel` from ``# <channel>_node: 3`` and
    ``# <channel>_direction: +Z`` lines (a multi-channel record's points; the channel as
    written or as a key, ``acc 1`` or ``acc_1``); in a one-channel file also ``# node``."""
    for side in dict.fromkeys((channel.strip().lower(), column_key(channel))):
        if f"{side}_node" in settings or f"{side}_direction" in settings:
            return _point(settings, side)
    return _point(settings, "response") if only else (None, None)


def _points_name_columns(settings: dict[str, str], channels: list[str]) -> None:
    """Refuse a ``# <name>_node`` or ``_direction`` line whose name is no column's."""
    known = {"response", "reference"} | {c.strip().lower() for c in channels} | \
        {column_key(c) for c in channels}
    for key in settings:
        side, _, what = key.rpartition("_")
        if side and what in ("node", "direction") and side not in known:
            raise InputError(f"'# {key}' names no column (the channels are "
                             f"{listed(channels, ', ')})")


def _unit_of_column(name: str) -> tuple[str, str | None]:
    """A time column's channel name and unit label (``None``: the column states none)."""
    base, unit = name_and_unit(name)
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


def _time(path: Path, settings: dict[str, str], header: list[str], rows: Body) -> list[Entry]:
    if len(header) < 2:
        raise InputError("time file has no value column after the time column")
    if len(set(header)) != len(header):
        raise InputError(f"duplicated column names in {listed(header, ',')}")
    data = rows.numbers(header)
    t_unit = (name_and_unit(header[0])[1] or ("ms" if column_key(header[0]) == "time_ms" else "s"))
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
        # (the printing must resolve the step: rounding to 5 % of it or finer). The residuals
        # about the fitted line are the rounding (at most q/2) less the line's own error, which
        # the rounding's scatter (q/sqrt(12)) gives it: at the record's ends sqrt(4/n) of that,
        # taken 4 times (a 1,024 Hz time column printed to 6 decimals reached q/2 + 3e-4 q)
        line = 4.0 * q / np.sqrt(12.0) * np.sqrt(4.0 / t.size)
        if not (0 < q <= 0.05 * slope and
                np.max(np.abs(resid)) <= 0.5 * q + line + 1e-12 * abs(t).max()):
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
    _points_name_columns(settings, [_unit_of_column(name)[0] for name in header[1:]])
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
        point = _column_point(settings, channel, len(header) == 2)
        if len(header) == 2 and settings.get("channel"):
            channel = settings["channel"]  # the name as the canonical file states it
        record = TimeRecord(t0_s=float(t[0]), dt_s=float(dt), values=values,
                            channel=Channel(channel, q, *point), source=str(path),
                            dataset=j, settings=rec_settings)
        entries.append(Entry(j, "time", f"CSV time record {name} ({t.size} samples)", record))
    return entries


#: How an FRF was made, kept in the canonical CSV for the estimators (``pipeline frf`` and the
#: readers write them; :mod:`pipeline.damping.chain` reads them).
CHAIN_SETTINGS = ("measurement", "estimator", "window", "segment_n", "overlap", "trigger", "pretrigger_n", "hits", "refused_hits", "exp_tau_s", "lpm_dof")


def _comments(settings: dict[str, str]) -> str:
    lines = []
    for key, value in settings.items():
        text = " ".join(str(value).split())
        lines.append(f"# {key}: {text}\n")
    return "".join(lines)


def format_record(rec: FRFRecord | TimeRecord) -> str:
    """The canonical CSV of a record (what ``pipeline ingest`` writes).

    Parameters
    ----------
    rec : FRFRecord or TimeRecord
        The record.

    Returns
    -------
    str
        The CSV text.
    """
    return canonical(rec)[0]


def canonical(rec: FRFRecord | TimeRecord) -> tuple[str, np.ndarray]:
    """The canonical CSV of a record and the numbers of its body: each value is written as the
    shortest text that reads back as the same double, so reading the text gives this array
    exactly (the campaign engine passes it to :func:`read` instead of parsing it again).

    Parameters
    ----------
    rec : FRFRecord or TimeRecord
        The record.

    Returns
    -------
    text : str
        The CSV text.
    numbers : ndarray, shape (lines, columns)
        Its body's numbers.
    """
    head, columns = _frf_parts(rec) if isinstance(rec, FRFRecord) else _time_parts(rec)
    numbers = np.column_stack([np.asarray(c, dtype=float) for c in columns])
    return head + _rows(numbers) + "\n", numbers


def format_frf(rec: FRFRecord) -> str:
    """The canonical CSV text of an FRF (SI units, exact round trip through :func:`read`).

    Parameters
    ----------
    rec : FRFRecord
        The FRF.

    Returns
    -------
    str
        ``freq_hz,re,im[,coherence]`` after its comment settings.
    """
    return canonical(rec)[0]


def _frf_parts(rec: FRFRecord) -> tuple[str, list]:
    """An FRF's canonical comment lines and header line, and its columns."""
    settings = {"kind": "frf", "form": rec.form, "response": rec.response.name,
                "response_unit": rec.response.unit, "reference": rec.reference.name,
                "reference_unit": rec.reference.unit}
    if rec.form == UNSPECIFIED:  # read back as unspecified: no unit lines
        del settings["response_unit"], settings["reference_unit"]
        settings["units"] = "not stated"
    for side, ch in (("response", rec.response), ("reference", rec.reference)):
        if ch.node is not None:
            settings[f"{side}_node"] = str(ch.node)
        if ch.direction is not None:
            settings[f"{side}_direction"] = str(ch.direction)
    if rec.n_averages is not None:
        settings["averages"] = str(rec.n_averages)
    settings["source"] = rec.origin
    if rec.dataset is not None:
        settings["source_dataset"] = str(rec.dataset)
    for key in ("date", "id1", "form_assumed") + CHAIN_SETTINGS:
        if key in rec.settings:
            settings[key] = rec.settings[key]
    cols = "freq_hz,re,im" + (",coherence" if rec.coherence is not None else "")
    columns = [rec.freq_hz, np.real(rec.h), np.imag(rec.h)] + \
        ([rec.coherence] if rec.coherence is not None else [])
    return _comments(settings) + cols + "\n", columns


def format_time(rec: TimeRecord) -> str:
    """The canonical CSV text of one time record (SI units; the sample times are t0 + k dt).

    Parameters
    ----------
    rec : TimeRecord
        The record.

    Returns
    -------
    str
        ``time_s,<channel>_<unit>`` after its comment settings.
    """
    return canonical(rec)[0]


def _time_parts(rec: TimeRecord) -> tuple[str, list]:
    """A time record's canonical comment lines and header line, and its columns."""
    name = "_".join(re.sub(r"[^0-9A-Za-z]+", " ", rec.channel.name.replace("+", "p")
                           .replace("-", "m")).split())
    column = f"{name or 'value'}_{_SI_SUFFIX.get(rec.unit, '1')}" \
        if rec.channel.quantity != UNSPECIFIED else f"{name or 'value'} [unspecified]"
    settings = {"kind": "time", "channel": rec.channel.name, "unit": rec.unit,
                "dt_s": repr(rec.dt_s), "source": rec.origin}
    if rec.channel.node is not None:
        settings["node"] = str(rec.channel.node)
    if rec.channel.direction is not None:
        settings["direction"] = str(rec.channel.direction)
    if rec.dataset is not None:
        settings["source_dataset"] = str(rec.dataset)
    if "date" in rec.settings:
        settings["date"] = rec.settings["date"]
    return _comments(settings) + f"time_s,{column}\n", [rec.time_s, rec.values]


def _rows(numbers: np.ndarray) -> str:
    """The CSV lines of the (lines, columns) array `numbers`, each value as the shortest text
    that reads back as the same double (``repr``): the canonical CSV's exact round trip."""
    cells = map(repr, numbers.ravel().tolist())
    return "\n".join(map(",".join, zip(*[cells] * numbers.shape[1])))
