"""MATLAB MAT-files (level 5, versions 4 to 7.2, read with :func:`scipy.io.loadmat`) of FRFs and
time records, as analyzers and scripts export them.

Two layouts are recognised:

* **Dewesoft** exports: each channel ``Data1_<name>`` with its abscissa ``Data1_X_<name>``; an
  FRF as ``Data1_MT_FRF_H1_<pair>_Ampl`` and ``..._Phase`` (or ``_Real`` / ``_Imag``), its
  coherence ``Data1_MT_Coherence_<pair>`` paired by the channel pair (``2Zplus_1Zplus``). Phases
  are in radians where they stay within 2 pi, else in degrees (noted in the record).
* **Generic** variables: a frequency vector (``f``, ``freq``, ``freq_hz``, ``frequency``) with a
  complex FRF (``H``, ``frf``, ``H1``) or magnitude and phase (``mag``/``amp`` and ``phase``),
  optionally ``coh``/``coherence``; or a time vector (``t``, ``time``) or a sampling rate
  (``fs``) with signals; at the top level, or in structs and struct arrays (``s.Out.Time``
  with ``s.Out.Acc``, ``runs(2).y``), each signal named by its path.

A MAT-file states no units: an FRF's form is *unspecified* unless a string variable
``units``/``unit`` names them (``m/s^2/N``), so the stages whose answer depends on the form ask
for ``--form``; a time record is an unspecified quantity. MATLAB 7.3 files are HDF5 and are
refused with the way out (save with ``-v7``).
"""

from __future__ import annotations

import re
import struct
import zlib
from pathlib import Path

import numpy as np

from pipeline.errors import InputError, listed
from pipeline.io import Entry
from pipeline.records import Channel, FRFRecord, TimeRecord
from pipeline.units import UNSPECIFIED, ratio_of_unit

_FREQ = ("freq_hz", "freq", "frequency", "f", "frequencies")
_TIME = ("time_s", "time", "t")
_COMPLEX = ("h", "h1", "h2", "frf")
_MAG = ("mag", "amp", "ampl", "amplitude", "magnitude")
_PHASE = ("phase", "ph", "phase_rad", "phase_deg")
_COH = ("coh", "coherence", "gamma2")


#: Level-5 data types and their item sizes (8, 10 and 11 are reserved; 14 is an array, 15 a
#: compressed element).
_MI_SIZES = {1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 9: 8, 12: 8, 13: 8, 14: 0, 15: 0,
             16: 1, 17: 2, 18: 4}
#: mxClass -> what its array holds: numeric classes carry a real (and maybe an imaginary) part.
_NUMERIC = {6, 7, 8, 9, 10, 11, 12, 13, 14, 15}
#: Largest decompressed size of one compressed element, bytes (a zip bomb is refused).
MAX_INFLATED = 1 << 30


def _check_level5(data: bytes) -> None:
    """Check the element structure of a level-5 MAT-file before scipy reads it.

    scipy's reader trusts the file: a corrupt element type or size crashes the process (a
    segmentation fault, found by fuzzing) rather than raising. Every tag is checked here: a
    known data type, a size inside its parent, array dimensions whose data fill the element.

    Raises
    ------
    InputError
        Naming the byte offset of the first defect.
    """
    if data[126:128] not in (b"IM", b"MI"):
        raise InputError("cannot be read as a MAT-file (its header has no endian mark 'IM')")
    _Level5("<" if data[126:128] == b"IM" else ">").tags(data, 128, len(data), 0, 0)


class _Level5:
    """The element walk of :func:`_check_level5` in the byte order `end` (``<`` or ``>``)."""

    def __init__(self, end: str):
        self.end = end

    def tags(self, buf: bytes, start: int, stop: int, base: int, depth: int) -> list:
        """(data type, body offset, size) of each element in buf[start:stop], each checked,
        arrays and compressed elements walked into (`base`: the buffer's offset in the file)."""
        out, pos = [], start
        while pos < stop:
            kind, body, size, nxt = self._tag(buf, pos, stop, base)
            out.append((kind, body, size))
            if kind == 14:
                self.matrix(buf, body, body + size, base, depth)
            elif kind == 15:
                if depth > 0:
                    raise InputError(f"MAT-file element at byte {base + pos}: nested compression")
                inner = _inflated(buf[body:body + size], base + pos)
                self.tags(inner, 0, len(inner), base + body, depth + 1)
            pos = nxt
        return out

    def _tag(self, buf: bytes, pos: int, stop: int, base: int) -> tuple[int, int, int, int]:
        """The element tag at `pos`, checked: (data type, body offset, size, next offset)."""
        if stop - pos < 8:
            raise InputError(f"MAT-file element at byte {base + pos} is truncated")
        word, size = struct.unpack(self.end + "II", buf[pos:pos + 8])
        if word >> 16:  # small element: size in the upper half, data in the next 4 bytes
            kind, size, body, nxt = word & 0xFFFF, word >> 16, pos + 4, pos + 8
            if size > 4:
                raise InputError(f"MAT-file element at byte {base + pos}: a small element "
                                 f"of {size} bytes")
        else:
            kind, body = word, pos + 8
            nxt = body + (size if kind == 15 else (size + 7) // 8 * 8)
        if kind not in _MI_SIZES:
            raise InputError(f"MAT-file element at byte {base + pos} has data type {kind}, "
                             "which the format does not define")
        if body + size > stop:
            raise InputError(f"MAT-file element at byte {base + pos} claims {size} bytes, "
                             "beyond its container (truncated or corrupt)")
        if kind not in (14, 15) and size % _MI_SIZES[kind]:
            raise InputError(f"MAT-file element at byte {base + pos}: {size} bytes is no "
                             f"whole number of type-{kind} values")
        return kind, body, size, nxt

    def matrix(self, buf: bytes, start: int, stop: int, base: int, depth: int) -> None:
        """Check an array element: its flags, dimensions, name and data parts."""
        if stop == start:
            return  # an empty array
        sub = self.tags(buf, start, stop, base, depth) if depth < 32 else None
        if sub is None:
            raise InputError("MAT-file arrays nest too deeply")
        if len(sub) < 3 or sub[0][0] != 6 or sub[1][0] != 5:
            raise InputError(f"MAT-file array at byte {base + start} lacks its flags, "
                             "dimensions or name")
        flags = struct.unpack(self.end + "I", buf[sub[0][1]:sub[0][1] + 4])[0]
        dims = np.frombuffer(buf, dtype=self.end + "i4", count=sub[1][2] // 4,
                             offset=sub[1][1])
        if np.any(dims < 0):
            raise InputError(f"MAT-file array at byte {base + start} has negative dimensions")
        cls, complex_ = flags & 0xFF, bool(flags & 0x0800)
        if not 1 <= cls <= 16:
            raise InputError(f"MAT-file array at byte {base + start} has class {cls}, which the "
                             "format does not define")
        if cls in _NUMERIC:
            parts = sub[3:]
            if len(parts) != 1 + complex_:
                raise InputError(f"MAT-file array at byte {base + start} has {len(parts)} data "
                                 f"parts, its flags say {1 + complex_}")
            count = int(np.prod(dims.astype(np.int64)))
            for kind, _, size in parts:
                if kind in (14, 15) or size != count * _MI_SIZES[kind]:
                    raise InputError(f"MAT-file array at byte {base + start}: its data hold "
                                     f"{size} bytes, its dimensions {tuple(dims)} need "
                                     f"{count} values")


def _inflated(body: bytes, at: int) -> bytes:
    """A compressed element's content, at most MAX_INFLATED bytes (`at`: its byte offset)."""
    z = zlib.decompressobj()
    try:
        inner = z.decompress(body, MAX_INFLATED)
    except zlib.error as err:
        raise InputError(f"MAT-file element at byte {at} does not decompress ({err})") from None
    if z.unconsumed_tail:
        raise InputError(f"MAT-file element at byte {at} inflates beyond {MAX_INFLATED} bytes")
    return inner


def _vector(value) -> np.ndarray | None:
    a = np.asarray(value)
    if a.dtype.kind not in "fciu" or a.ndim == 0:
        return None
    a = np.squeeze(a)
    return a if a.ndim == 1 and a.size >= 2 else None


def _phase(ph: np.ndarray, name: str) -> tuple[np.ndarray, str]:
    if name.endswith("deg"):
        return np.deg2rad(ph), "deg (variable name)"
    if name.endswith("rad"):
        return ph, "rad (variable name)"
    if np.max(np.abs(ph)) > 2 * np.pi + 1e-5:
        return np.deg2rad(ph), "deg (the values leave [-2 pi, 2 pi])"
    return ph, "rad (the values stay within 2 pi)"


def read(path: Path) -> list[Entry]:
    """The FRFs and time records of a MAT-file.

    Parameters
    ----------
    path : Path
        The MAT-file.

    Returns
    -------
    list of Entry
        The FRFs and time records, calibrated to SI.

    Raises
    ------
    InputError
        A file that is no readable MAT-file (HDF5, truncated), or whose variables hold neither.
    """
    from scipy.io import loadmat
    from scipy.io.matlab import MatReadError

    raw = path.read_bytes()
    head = raw[:128]
    if b"MATLAB 7.3" in head or head[:8] == b"\x89HDF\r\n\x1a\n":
        raise InputError("a MATLAB 7.3 (HDF5) file, which is not read; save it with "
                         "save(..., '-v7') or export CSV")
    if len(head) < 128:
        raise InputError(f"cannot be read as a MAT-file (truncated: {len(head)} bytes, shorter "
                         "than its 128-byte header)")
    if raw[:4].count(0) == 0:  # level 5 (a level-4 file starts with a zero byte)
        _check_level5(raw)
    try:
        data = loadmat(str(path), squeeze_me=True, struct_as_record=False)
    except (MatReadError, ValueError, TypeError, OSError, NotImplementedError, EOFError,
            IndexError, KeyError, AttributeError, OverflowError, UnicodeDecodeError,
            NameError, struct.error, zlib.error) as err:
        # scipy's reader meets a corrupt file with any of these
        raise InputError(f"cannot be read as a MAT-file ({type(err).__name__}: {err})") from None
    variables = {k: v for k, v in data.items() if not k.startswith("__")}
    units = None
    for key in ("units", "unit", "Units"):
        if isinstance(variables.get(key), str):
            units = variables[key]
    settings = {"mat_header": str(data.get("__header__", b""), "latin-1", "replace")[:116]}
    for key in ("File_name", "Start_time", "Sample_rate"):
        if key in variables and np.asarray(variables[key]).ndim == 0:
            settings[key.lower()] = str(np.asarray(variables[key]).item())
    if any(k.startswith("Data1_") for k in variables):
        entries = _dewesoft(path, variables, settings, units)
    else:
        entries = _nested(path, variables, settings, units)
    if not entries:
        names = listed(sorted(_flat(variables))) or "none"
        raise InputError(f"holds no FRF or time record the pipeline recognises (variables: "
                         f"{names}); see the README on MAT-files")
    return entries


def _frf(path, k, f, h, coh, settings, units, name) -> FRFRecord:
    rq = fq = UNSPECIFIED
    scale = 1.0
    settings = dict(settings, variable=name)
    if units:
        (rq, rf), (fq, ff) = ratio_of_unit(units)
        scale = rf / ff
    else:
        settings["units"] = "not stated: the FRF's form is unspecified"
    with np.errstate(over="ignore", invalid="ignore"):  # non-finite values: refused below
        h = np.asarray(h, dtype=complex) * scale
    return FRFRecord(freq_hz=np.asarray(f, dtype=float), h=h,
                     response=Channel(name, rq), reference=Channel("reference", fq),
                     coherence=None if coh is None else np.asarray(coh, dtype=float),
                     source=str(path), dataset=k, settings=settings)


def _add(entries, kind, desc, build, wanted):
    k = len(entries) + 1
    try:
        entries.append(Entry(k, kind, desc, build(k)))
    except InputError as err:
        entries.append(Entry(k, "unreadable", desc, error=err.message, wanted=wanted))


def _dewesoft(path, variables, settings, units) -> list[Entry]:
    entries: list[Entry] = []
    frf = re.compile(r"Data1_(MT_FRF_\w+?)_(\w+?)_(Ampl|Phase|Real|Imag|Re|Im)$")
    stems: dict[tuple[str, str], dict[str, str]] = {}
    for key in variables:
        m = frf.match(key)
        if m:
            stems.setdefault((m.group(1), m.group(2)), {})[m.group(3)] = key
    used = set()
    for (kind, pair), parts in sorted(stems.items()):
        name = f"{kind}_{pair}"
        coh_key = f"Data1_MT_Coherence_{pair}"
        if {"Ampl", "Phase"} <= parts.keys():
            mag_key, ph_key = parts["Ampl"], parts["Phase"]
        elif ({"Real", "Imag"} <= parts.keys()) or ({"Re", "Im"} <= parts.keys()):
            mag_key, ph_key = parts.get("Real", parts.get("Re")), parts.get("Imag", parts.get("Im"))
        else:
            continue
        used.update(parts.values())

        def build(k, parts=parts, mag_key=mag_key, ph_key=ph_key, name=name, coh_key=coh_key):
            x = _vector(variables.get(mag_key.replace("Data1_", "Data1_X_", 1)))
            a, b = _vector(variables[mag_key]), _vector(variables[ph_key])
            if x is None or a is None or b is None or not (x.size == a.size == b.size):
                raise InputError(f"{mag_key}: the abscissa Data1_X_... and the values do not "
                                 "form vectors of one length")
            local = dict(settings)
            if "Ampl" in parts:
                ph, how = _phase(b.astype(float), "")
                local["phase_unit_assumed"] = how
                h = a.astype(float) * np.exp(1j * ph)
            else:
                h = a.astype(float) + 1j * b.astype(float)
            coh = _vector(variables.get(coh_key))
            if coh is not None:
                cx = _vector(variables.get(coh_key.replace("Data1_", "Data1_X_", 1)))
                if coh.size != x.size or (cx is not None and not np.allclose(cx, x)):
                    raise InputError(f"{coh_key} is on other lines than {mag_key}")
            return _frf(path, k, x, h, coh, local, units, name)

        _add(entries, "frf", f"Dewesoft FRF {name} ({np.size(variables[mag_key])} lines)",
             build, "frf")
    for key, value in sorted(variables.items()):
        if not key.startswith("Data1_") or key.startswith(("Data1_X_", "Data1_time_")) or \
                key in used or key.startswith("Data1_MT_"):
            continue
        t = _vector(variables.get("Data1_time_" + key[6:], variables.get("Data1_X_" + key[6:])))
        y = _vector(value)
        if y is None:
            continue

        def build_t(k, key=key, t=t, y=y):
            return _time_record(path, k, key[6:], y, t, "Data1_time_/Data1_X_ " + key[6:],
                                settings.get("sample_rate"), settings)

        _add(entries, "time", f"Dewesoft channel {key[6:]} ({y.size} samples)", build_t, "time")
    return entries


def _time_record(path: Path, k: int, name: str, y: np.ndarray, t: np.ndarray | None,
                 t_name: str | None, fs, settings: dict) -> TimeRecord:
    """A time record from samples `y` and their time vector `t`, or a sampling rate `fs`."""
    if t is None:
        rate = float(np.asarray(fs, dtype=float)) if fs is not None else float("nan")
        if not (np.isfinite(rate) and rate > 0):
            raise InputError(f"{name}: no time vector and no positive sampling rate")
        dt, t0 = 1.0 / rate, 0.0
    else:
        if t.size != y.size:
            raise InputError(f"{name}: {t.size} times for {y.size} samples")
        steps = np.diff(t.astype(float))
        dt, t0 = float(np.mean(steps)), float(t[0])
        if np.any(steps <= 0) or np.ptp(steps) > 1e-6 * dt:
            raise InputError(f"{t_name}: not evenly sampled")
    return TimeRecord(t0_s=t0, dt_s=dt, values=y.astype(float),
                      channel=Channel(name, UNSPECIFIED), source=str(path), dataset=k,
                      settings=dict(settings, unit="not stated"))


#: Deepest struct nesting searched for signals (``s.Out.Time`` is depth 2).
MAX_DEPTH = 8


def _fields(value) -> dict | None:
    """The fields of a MATLAB struct (scipy's ``mat_struct``), or None for any other value."""
    names = getattr(value, "_fieldnames", None)
    return None if names is None else {n: getattr(value, n) for n in names}


def _namespaces(variables: dict, prefix: str = "", depth: int = 0):
    """(prefix, variables) of the file's top level and of every struct in it, depth first:
    ``s.Out.Time`` and ``s.Out.Acc`` are the variables ``Time`` and ``Acc`` of ``s.Out.``; a
    struct array's elements are ``s(1).``, ``s(2).``, ..."""
    yield prefix, variables
    if depth >= MAX_DEPTH:
        return
    for key, value in variables.items():
        if isinstance(value, np.ndarray) and value.dtype == object and value.ndim == 1:
            for i, item in enumerate(value, start=1):
                if (fields := _fields(item)) is not None:
                    yield from _namespaces(fields, f"{prefix}{key}({i}).", depth + 1)
        elif (fields := _fields(value)) is not None:
            yield from _namespaces(fields, f"{prefix}{key}.", depth + 1)


def _flat(variables: dict) -> list[str]:
    """Every variable's name, a struct's fields as ``s.Out.Acc`` (for a refusal's list)."""
    return [prefix + key for prefix, ns in _namespaces(variables) for key, value in ns.items()
            if _fields(value) is None]


def _nested(path, variables, settings, units) -> list[Entry]:
    """The FRFs and time records of every struct level (the generic layout in each), named by
    their path; where none holds any, the first level's refusal."""
    entries: list[Entry] = []
    refusal = None
    for prefix, ns in _namespaces(variables):
        local = next((ns[k] for k in ("units", "unit", "Units") if isinstance(ns.get(k), str)),
                     units)
        try:
            _generic(path, ns, settings, local, prefix, entries)
        except InputError as err:
            refusal = refusal or InputError(f"{prefix}{err.message}" if prefix else err.message)
    if not entries and refusal is not None:
        raise refusal
    return entries


def _generic(path, variables, settings, units, prefix: str = "",
             entries: list[Entry] | None = None) -> list[Entry]:
    """The generic layout's FRF or time records of one struct level (`prefix` names it),
    appended to `entries` (every level's in one list, numbered in file order)."""
    lower = {k.lower(): k for k in variables}

    def find(names):
        for n in names:
            if n in lower and _vector(variables[lower[n]]) is not None:
                return lower[n]
        return None

    entries = [] if entries is None else entries
    f_key = find(_FREQ)
    if f_key is not None:
        c_key, m_key, p_key, coh_key = find(_COMPLEX), find(_MAG), find(_PHASE), find(_COH)
        if c_key is None and not (m_key and p_key):
            raise InputError(f"has a frequency vector {f_key!r} but no FRF: expected a complex "
                             "H (or frf, H1) or mag and phase")

        def build(k):
            f = _vector(variables[f_key]).astype(float)
            local = dict(settings)
            if c_key is not None:
                h = _vector(variables[c_key]).astype(complex)
            else:
                ph, how = _phase(_vector(variables[p_key]).astype(float), p_key.lower())
                local["phase_unit_assumed"] = how
                h = _vector(variables[m_key]).astype(float) * np.exp(1j * ph)
            coh = _vector(variables[coh_key]) if coh_key else None
            if h.size != f.size or (coh is not None and coh.size != f.size):
                raise InputError(f"{f_key!r} has {f.size} lines, the FRF or coherence another "
                                 "length")
            return _frf(path, k, f, h, coh, local, units, prefix + (c_key or m_key))

        _add(entries, "frf", f"MAT FRF {prefix}{c_key or m_key} over {prefix}{f_key}", build,
             "frf")
        return entries
    t_key = find(_TIME)
    fs = variables.get(lower.get("fs", ""), None)
    for key, value in sorted(variables.items()):
        y = _vector(value)
        if y is None or key == t_key or np.iscomplexobj(y):
            continue
        if t_key is None and fs is None:
            continue

        def build_t(k, key=key, y=y):
            t = _vector(variables[t_key]) if t_key is not None else None
            return _time_record(path, k, prefix + key, y, t, t_key and prefix + t_key, fs,
                                settings)

        _add(entries, "time", f"MAT time record {prefix}{key} ({y.size} samples)", build_t,
             "time")
    return entries
