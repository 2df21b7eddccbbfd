"""Universal File Format dataset 58 (ASCII) and 58b (binary), read with :mod:`pyuff`.

What is read: function type 4 (frequency response function, complex), 6 (coherence, real,
paired with the FRF of the same response and reference node and direction) and 1 (time
response, real, evenly sampled). Any other dataset or function type is listed, never reduced.

The FRF form follows from the ordinate numerator and denominator *specific data types* of
records 9 and 10: 8 displacement, 11 velocity, 12 acceleration, 9/13 force; a *general* (0/1)
type takes its quantity from the axis units label (``V`` for a film sensor or amplifier). Units
labels are calibrated to SI here; a missing label (``NONE``) on a typed axis means SI, as the
format's default unit system does. Settings are taken from the ID lines: line 3 is the date,
``key=value`` words on lines 2-5 are analyzer settings (``averages=50``), and "swept sine",
"stepped sine" or "sine sweep" anywhere in them is the measurement mode (``measurement``).

pyuff accepts much that is broken (it drops a dataset whose closing ``-1`` is missing and
never checks the point count), so the structure is checked here first.

References
----------
I-DEAS Universal File Datasets, dataset 58 (Function at Nodal DOF), as bundled with pyuff.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pyuff

from pipeline.errors import InputError
from pipeline.io import Entry
from pipeline.records import Channel, FRFRecord, TimeRecord
from pipeline.records.channel import direction_label
from pipeline.units import SI_UNIT, quantity_of_unit, ratio_of_unit, scale_to_si

FUNCTION_TYPES = {
    0: "general", 1: "time response", 2: "auto spectrum", 3: "cross spectrum",
    4: "frequency response function", 5: "transmissibility", 6: "coherence",
    7: "auto correlation", 8: "cross correlation", 9: "power spectral density",
    10: "energy spectral density", 11: "probability density function", 12: "spectrum",
    13: "cumulative frequency distribution", 14: "peaks valley", 15: "stress/cycles",
    16: "strain/cycles", 17: "orbit", 18: "mode indicator function", 19: "force pattern",
    20: "partial power", 21: "partial coherence", 22: "eigenvalue", 23: "eigenvector",
    24: "shock response spectrum", 25: "finite impulse response filter",
    26: "multiple coherence", 27: "order function",
}

#: Specific data type (records 8-11, field 1) -> quantity. 0/1 (unknown/general) use the label.
SPECIFIC_TYPES = {2: "pressure", 3: "strain", 8: "displacement", 9: "force", 11: "velocity",
                  12: "acceleration", 13: "force", 15: "pressure", 17: "time", 18: "frequency",
                  21: "pressure"}

#: UFF dataset types other than 58, by name (listed, never reduced).
DATASET_TYPES = {
    15: "nodes", 18: "coordinate systems", 55: "data at nodes (modal results)",
    82: "trace lines", 151: "header", 164: "units", 1858: "dataset 58 qualifiers",
    2400: "model header", 2411: "nodes (double precision)", 2412: "elements",
    2414: "analysis data at nodes/elements", 2420: "coordinate systems", 2429: "permanent groups",
    2467: "permanent groups",
}


_SETTING = re.compile(r"([A-Za-z_][\w.-]*)=(\S+)")
_SINE = re.compile(r"\b(swept|stepped)[ -]+sine\b|\bsine[ -]+(sweep|dwell)\b", re.IGNORECASE)


def _block_count(data: bytes) -> int:
    """Count the ``    -1`` delimiter lines exactly as pyuff's scanner does; refuse odd counts."""
    tags = 0
    ind = -1
    n = len(data)
    end = 0  # where the last delimiter line ends
    while True:
        ind = data.find(b"    -1", ind + 1)
        if ind == -1:
            break
        after = ind + 6
        if after == n or (after < n and data[after] in (10, 13)) or \
                (ind + 80 < n and data[after:ind + 80] == b" " * 74):
            tags += 1
            end = after
    if tags % 2:
        raise InputError(f"truncated: {tags} dataset delimiter line(s) ('    -1'), so the last "
                         "dataset has no closing delimiter")
    tail = data[end:].lstrip(b"\r\n")  # the delimiter line's own end
    if tags and tail.strip(b" \t\r\n\x1a"):  # (Ctrl-Z: the end-of-file mark DOS-era writers leave)
        raise InputError(f"{len(tail)} bytes after the last dataset's closing delimiter line are "
                         "not blank (trailing garbage: a damaged or concatenated file)")
    return tags // 2


def _label(dset: dict, axis: str) -> str:
    lab = str(dset.get(f"{axis}_axis_units_lab", "NONE")).strip()
    return "" if lab.upper() == "NONE" else lab


def _axis_quantity(dset: dict, axis: str, k: int) -> tuple[str, float, str]:
    """Quantity, factor to SI and the label as written, for one axis of dataset `k`."""
    spec = int(dset.get(f"{axis}_spec_data_type", 0))
    label = _label(dset, axis)
    where = {"abscissa": "abscissa", "ordinate": "ordinate (numerator)",
             "orddenom": "ordinate denominator"}[axis]
    if spec in SPECIFIC_TYPES:
        quantity = SPECIFIC_TYPES[spec]
        if not label:
            return quantity, 1.0, SI_UNIT[quantity]
    elif spec in (0, 1):
        if not label:
            raise InputError(f"dataset {k}: the {where} has neither a specific data type nor a "
                             "units label, so its unit is unknown")
        try:
            quantity = quantity_of_unit(label)
        except InputError as err:
            raise InputError(f"dataset {k}: {where}: {err.message}") from None
    else:
        raise InputError(f"dataset {k}: the {where} specific data type {spec} is not one the "
                         f"pipeline reads (known: 0, 1, {', '.join(map(str, SPECIFIC_TYPES))})")
    try:
        return quantity, scale_to_si(label, quantity), label
    except InputError as err:
        raise InputError(f"dataset {k}: {where}: {err.message}") from None


def _frf_axes(dset: dict, k: int) -> tuple[str, float, str, float]:
    """Numerator and denominator quantities and factors to SI of an FRF's ordinate.

    Many analyzers (and pyuff's own writer) leave the denominator axis empty and write the
    whole unit in the ordinate's label, ``(1/N)*(m/s²)`` or ``m/s^2/N``: where the ordinate is
    of a general type and its label is a ratio, the label gives both.
    """
    spec = int(dset.get("ordinate_spec_data_type", 0))
    den_spec = int(dset.get("orddenom_spec_data_type", 0))
    label = _label(dset, "ordinate")
    if spec in (0, 1) and label and (den_spec in (0, 1) and not _label(dset, "orddenom")):
        try:
            quantity_of_unit(label)
        except InputError as unknown:
            if "/" not in label:
                raise InputError(f"dataset {k}: ordinate (numerator): {unknown.message}") from None
            try:
                (qn, fn), (qd, fd) = ratio_of_unit(label)
            except InputError as err:
                raise InputError(f"dataset {k}: ordinate (numerator): {err.message}") from None
            return qn, fn, qd, fd
    num_q, num_scale, _ = _axis_quantity(dset, "ordinate", k)
    den_q, den_scale, _ = _axis_quantity(dset, "orddenom", k)
    return num_q, num_scale, den_q, den_scale


def _settings(dset: dict) -> dict[str, str]:
    out: dict[str, str] = {}
    for i in range(1, 6):
        text = str(dset.get(f"id{i}", "")).strip()
        if text and text.upper() != "NONE":
            out[f"id{i}"] = text
        if i >= 2:
            out.update({m.group(1).lower(): m.group(2) for m in _SETTING.finditer(text)})
    if "id3" in out:
        out.setdefault("date", out["id3"])
    sweep = _SINE.search(" ".join(out.get(f"id{i}", "") for i in range(1, 6)))
    if sweep:  # an analyzer's measurement mode: a sine on each line, no window on random data
        out.setdefault("measurement", " ".join(sweep.group(0).lower().replace("-", " ").split()))
    return out


def _channel(dset: dict, side: str, quantity: str) -> Channel:
    name = str(dset.get(f"{side}_ent_name", "")).strip()
    node = int(dset.get(f"{side}_node", 0))
    direction = int(dset.get(f"{side}_dir", 0))
    label = name if name and name.upper() != "NONE" else quantity
    where = f"node {node}" + (f", {direction_label(direction)}" if direction else "")
    return Channel(name=f"{label} ({where})", quantity=quantity, node=node, direction=direction)


def _n_averages(settings: dict[str, str], k: int) -> int | None:
    text = settings.get("averages") or settings.get("avg")
    if text is None:
        return None
    try:
        n = int(text)
    except ValueError:
        raise InputError(f"dataset {k}: averages={text!r} in the ID lines is not a whole number") \
            from None
    if n < 1:
        raise InputError(f"dataset {k}: averages={n} in the ID lines must be positive")
    return n


def _check_points(dset: dict, k: int) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(dset.get("x"), dtype=float)
    y = np.asarray(dset.get("data"))
    claimed = int(dset.get("num_pts", -1))
    if claimed < 1:
        raise InputError(f"dataset {k}: header claims {claimed} points")
    if y.size != claimed or x.size != claimed:
        raise InputError(f"dataset {k}: header claims {claimed} points, the file holds {y.size} "
                         "(truncated or miscounted data)")
    # The binary header's byte count is not checked: pyuff itself writes num_pts * 8 there for
    # complex data. The point count above catches truncation in both encodings.
    return x, y


def _describe(dset: dict) -> str:
    func = int(dset.get("func_type", -1))
    name = FUNCTION_TYPES.get(func, "unknown")
    rsp = f"{dset.get('rsp_node', '?')}:{direction_label(dset.get('rsp_dir'))}"
    ref = f"{dset.get('ref_node', '?')}:{direction_label(dset.get('ref_dir'))}"
    return f"UFF 58{'b' if dset.get('binary') else ''} function type {func} ({name}), " \
           f"response {rsp}, reference {ref}"


def read(path: Path) -> list[Entry]:
    """Every dataset of a UFF file, as :class:`~pipeline.io.Entry` items in file order.

    Parameters
    ----------
    path : Path
        The UFF file.

    Returns
    -------
    list of Entry
        FRFs, coherences paired with them, time records, and the datasets listed but not reduced.

    Raises
    ------
    InputError
        A truncated or malformed dataset, naming it.
    """
    data = path.read_bytes()
    n_blocks = _block_count(data)
    if n_blocks == 0:
        raise InputError("no UFF dataset found (no '    -1' delimiter lines): not a UFF file")
    try:
        uff = pyuff.UFF(str(path))
        types = [int(t) for t in uff.get_set_types()]
    except Exception as err:  # pyuff raises bare Exception for any defect of the file
        raise InputError(f"cannot be parsed as UFF ({err})") from None
    if len(types) != n_blocks:
        raise InputError(f"holds {n_blocks} delimited blocks but pyuff finds {len(types)} datasets")

    raw: list[tuple[int, dict | None, str]] = []
    for i, set_type in enumerate(types):
        k = i + 1
        if set_type != 58:
            name = DATASET_TYPES.get(set_type, "not a dataset type the pipeline knows")
            raw.append((k, None, f"UFF dataset type {set_type} ({name}; not read)"))
            continue
        try:
            with np.errstate(all="ignore"):  # non-finite values are refused below, by name
                dset = uff.read_sets(i)
        except Exception as err:  # pyuff's own parse errors are bare Exceptions
            raise InputError(f"dataset {k} (type 58) cannot be parsed: {err}") from None
        if not isinstance(dset, dict) or "func_type" not in dset:
            raise InputError(f"dataset {k} (type 58) has no readable header")
        raw.append((k, dset, _describe(dset)))

    coherences: dict[tuple, np.ndarray] = {}
    coh_freqs: dict[tuple, np.ndarray] = {}
    for k, dset, _ in raw:
        if dset is not None and int(dset["func_type"]) == 6:
            x, y = _check_points(dset, k)
            if np.iscomplexobj(y):
                raise InputError(f"dataset {k}: coherence must be real, the file stores it complex")
            key = (dset["rsp_node"], dset["rsp_dir"], dset["ref_node"], dset["ref_dir"])
            if key in coherences:
                raise InputError(f"dataset {k}: a second coherence for response/reference {key}")
            coherences[key], coh_freqs[key] = y.astype(float), x

    entries: list[Entry] = []
    for k, dset, desc in raw:
        if dset is None:
            entries.append(Entry(k, "other", desc))
            continue
        func = int(dset["func_type"])
        if func in (1, 4):
            # one defective dataset does not block the others: it is listed with its defect
            kind = "frf" if func == 4 else "time"
            try:
                rec = _frf(dset, k, str(path), coherences, coh_freqs) if func == 4 else \
                    _time(dset, k, str(path))
            except InputError as err:
                message = err.message.removeprefix(f"dataset {k}: ")
                entries.append(Entry(k, "unreadable", desc, error=message, wanted=kind))
                continue
            entries.append(Entry(k, kind, desc, rec))
        elif func == 6:
            entries.append(Entry(k, "coherence", desc))
        else:
            entries.append(Entry(k, "other", f"{desc}: not reduced by the pipeline"))
    return entries


def _frf(dset: dict, k: int, source: str, coherences: dict, coh_freqs: dict) -> FRFRecord:
    x, y = _check_points(dset, k)
    if not np.iscomplexobj(y) or int(dset["ord_data_type"]) not in (5, 6):
        raise InputError(f"dataset {k}: an FRF must be complex (ordinate data type 5 or 6), "
                         f"the file has data type {dset['ord_data_type']}")
    xq, xscale, _ = _axis_quantity(dset, "abscissa", k)
    if xq != "frequency":
        raise InputError(f"dataset {k}: an FRF needs a frequency abscissa, the file has {xq}")
    num_q, num_scale, den_q, den_scale = _frf_axes(dset, k)
    key = (dset["rsp_node"], dset["rsp_dir"], dset["ref_node"], dset["ref_dir"])
    coherence = coherences.get(key)
    if coherence is not None:
        if coherence.size != y.size or not np.allclose(coh_freqs[key], x, rtol=1e-9, atol=0):
            raise InputError(f"dataset {k}: its coherence is on other frequency lines than the FRF")
    settings = _settings(dset)
    with np.errstate(all="ignore"):  # non-finite values are refused by the record, by name
        freq_hz, h = x * xscale, y * (num_scale / den_scale)
    try:
        return FRFRecord(
            freq_hz=freq_hz, h=h,
            response=_channel(dset, "rsp", num_q), reference=_channel(dset, "ref", den_q),
            coherence=coherence, n_averages=_n_averages(settings, k), source=source,
            dataset=k, settings=settings)
    except InputError as err:
        raise InputError(f"dataset {k}: {err.message}") from None


def _time(dset: dict, k: int, source: str) -> TimeRecord:
    x, y = _check_points(dset, k)
    if np.iscomplexobj(y):
        raise InputError(f"dataset {k}: a time response must be real, the file stores it complex")
    xq, xscale, _ = _axis_quantity(dset, "abscissa", k)
    if xq != "time":
        raise InputError(f"dataset {k}: a time response needs a time abscissa, the file has {xq}")
    q, scale, _ = _axis_quantity(dset, "ordinate", k)
    with np.errstate(all="ignore"):  # non-finite values are refused by the record, by name
        t, values = x * xscale, y.astype(float) * scale
    if int(dset["abscissa_spacing"]) == 1:
        t0, dt = float(dset["abscissa_min"]) * xscale, float(dset["abscissa_inc"]) * xscale
    else:
        steps = np.diff(t)
        dt = float(np.mean(steps)) if steps.size else 0.0
        if steps.size and (np.any(steps <= 0) or np.ptp(steps) > 1e-6 * abs(dt)):
            raise InputError(f"dataset {k}: the time abscissa is not evenly sampled "
                             f"(steps {steps.min():g}..{steps.max():g} s)")
        t0 = float(t[0])
    try:
        return TimeRecord(t0_s=t0, dt_s=dt, values=values,
                          channel=_channel(dset, "rsp", q), source=source, dataset=k,
                          settings=_settings(dset))
    except InputError as err:
        raise InputError(f"dataset {k}: {err.message}") from None
