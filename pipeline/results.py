"""A campaign's results as one table a user loads in one line (``reports/results.csv``).

One row per recording, mode and method: every modal estimate (fn and zeta with their 95 %
intervals) of every recording the campaign reduced, the other methods of a compared recording
(real part, half power, the decay's cross-checks) beside its own, and one row for each
recording whose result is not modal (k31, the coupling, an actuator voltage, the FE deck, the
closed-loop simulation) with its headline quantity. A refused recording keeps its row, with the
reason. Each row names the raw file it came from and that file's SHA-256, so a row can be traced
to the bytes it was reduced from::

    from pipeline import load_results
    results = load_results("reports/results.csv")
    results.pivot_table(index=["experiment", "mode"], columns="condition", values="zeta")

Built with pandas from the stage results (JSON) under the build folder; the numbers are the
stages' own, written with 9 significant digits.
"""

from __future__ import annotations

import json
import os
from itertools import islice
from pathlib import Path

from pipeline.errors import InputError

#: The columns of results.csv, in order. ``verdict`` is ``ok``, ``flagged`` (a flag the user
#: must weigh: lack of fit, resolution, disagreeing methods) or ``refused``; ``remarks`` holds the
#: flags, notes and the refusal's reason (not ``flags``, which a pandas frame has already).
COLUMNS = ("experiment", "recording", "condition", "role", "kind", "method", "mode", "verdict",
           "fn_hz", "fn_ci95_lo_hz", "fn_ci95_hi_hz", "zeta", "zeta_ci95_lo", "zeta_ci95_hi",
           "quantity", "value", "value_ci95_lo", "value_ci95_hi", "unit", "band_lo_hz",
           "band_hi_hz", "detail", "remarks", "noise_model", "source", "source_sha256")
#: The columns of the results that are not modal: only in a campaign that has such a result.
SCALAR_COLUMNS = ("quantity", "value", "value_ci95_lo", "value_ci95_hi", "unit")
#: The dtype of each column as :func:`load` reads it (``mode`` an integer with missing values;
#: the rest text, or float where not listed).
_TEXT = ("experiment", "recording", "condition", "role", "kind", "method", "verdict",
         "quantity", "unit", "detail", "remarks", "noise_model", "source", "source_sha256")

#: Headline quantity of the results that are not modal: method -> (quantity, key, interval key,
#: unit); the unit ``None`` takes the result's own ``unit``.
SCALARS = {"k31": ("k31", "k31", "k31_ci95", "1"),
           "coupling": ("coupling_db", "coupling_db", "coupling_db_ci95", "dB re 1 V/V"),
           "peak-to-peak": ("v_pp", "v_pp", "v_pp_ci95", None)}


def _pair(values) -> tuple[float | None, float | None]:
    return (values[0], values[1]) if values else (None, None)


def _flags(*parts) -> str:
    out = []
    for p in parts:
        if isinstance(p, str):
            p = [p]
        out += [str(x) for x in (p or ()) if x]
    return "; ".join(dict.fromkeys(out))


def _modal(base: dict, mode: int, m: dict, method: str, remarks: str, flagged: bool) -> dict:
    fn_lo, fn_hi = _pair(m.get("fn_ci95_hz"))
    z_lo, z_hi = _pair(m.get("zeta_ci95"))
    return dict(base, method=method, mode=mode, fn_hz=m.get("fn_hz"), fn_ci95_lo_hz=fn_lo,
                fn_ci95_hi_hz=fn_hi, zeta=m.get("zeta"), zeta_ci95_lo=z_lo, zeta_ci95_hi=z_hi,
                remarks=remarks, verdict="flagged" if flagged else "ok")


def _rejected(result: dict) -> list[str] | None:
    """The peaks a result rejected, as text: ``40.65 Hz (3.2 dB): why``."""
    rejected = result.get("rejected")
    if not isinstance(rejected, list):
        return None
    return [f"rejected {r['peak_hz']:.6g} Hz ({r['prominence_db']:.3g} dB): {r['reason']}"
            for r in rejected]


def recording_rows(base: dict, result: dict, compared: dict | None = None) -> list[dict]:
    """The rows of one recording's stage `result` (and its methods comparison `compared`).

    Parameters
    ----------
    base : dict
        The columns every row of the recording shares (key, experiment, file, hash).
    result : dict
        The stage's JSON object.
    compared : dict, optional
        Its ``pipeline compare`` object.

    Returns
    -------
    list of dict
        One row per mode and method.
    """
    method = result.get("method", "")
    band = result.get("band_hz") or (None, None)
    base = dict(base, band_lo_hz=band[0], band_hi_hz=band[1],
                noise_model=result.get("noise_model", ""))
    rows = []
    flagged = bool(result.get("flags") or result.get("misfit"))
    top = _flags(result.get("flags"), result.get("misfit"), result.get("notes"), result.get("note"),
                 _rejected(result))
    if isinstance(result.get("modes"), list) and result["modes"] and \
            isinstance(result["modes"][0], dict) and "zeta" in result["modes"][0]:
        for k, m in enumerate(result["modes"], start=1):
            row = _modal(base, k, m, method, _flags(m.get("flag"), top, m.get("note")),
                         flagged or bool(m.get("flag")))
            rows.append(dict(row, detail=m.get("method", "")))  # e.g. the modes' own fit band
        for k, mode in enumerate((compared or {}).get("modes", ()), start=1):
            for e in mode.get("estimates", ())[1:]:  # the first is the recording's own method
                agrees = e.get("agrees")
                rows.append(_modal(dict(base, noise_model=""), k, e, e["method"], _flags(
                    None if agrees is None else ("agrees with " if agrees else "DISAGREES with ")
                    + mode["estimates"][0]["method"], e.get("note")), agrees is False))
    elif method in SCALARS:
        quantity, key, ci_key, unit = SCALARS[method]
        lo, hi = _pair(result.get(ci_key))
        rows.append(dict(base, method=method, quantity=quantity, value=result.get(key),
                         value_ci95_lo=lo, value_ci95_hi=hi, unit=unit or result.get("unit", ""),
                         remarks=top, verdict="flagged" if flagged else "ok"))
    else:
        rows.append(dict(base, method=method, remarks=top,
                         verdict="flagged" if flagged else "ok"))
    return rows


def columns(manifest) -> tuple[str, ...]:
    """The columns of `manifest`'s results.csv: :data:`COLUMNS`, without
    :data:`SCALAR_COLUMNS` where no recording's method gives a result that is not modal.

    Parameters
    ----------
    manifest : Manifest
        The campaign.

    Returns
    -------
    tuple of str
        The columns, in order.
    """
    if any(rec.method in SCALARS for exp in manifest.experiments for rec in exp.recordings):
        return COLUMNS
    return tuple(c for c in COLUMNS if c not in SCALAR_COLUMNS)


def campaign_rows(manifest, build: Path, sha256, refusals: dict[str, str],
                  reference_kinds=("parameters", "listing"), each=None):
    """Rows for every recording of `manifest` reduced under `build`; `sha256(path)` hashes a raw
    file, `refusals` maps a refused recording's key to its reason; recordings of
    `reference_kinds` are read as they are by the tables and have no result of their own.

    Parameters
    ----------
    manifest : Manifest
        The campaign.
    build : Path
        The build folder.
    sha256 : callable
        ``sha256(path) -> str`` of a raw file.
    refusals : dict of str to str
        Refused recordings' reasons by key.
    reference_kinds : tuple of str
        Recording kinds without results.
    each : callable, optional
        ``each(rec, result, rows)``, called with every recording that has a result, its result
        and its rows as they are read (the generic report chooses its figures from them in the
        same pass).

    Yields
    ------
    dict
        The rows, in manifest order (a recording without a result has none; a refused one
        its reason), read one recording at a time (a campaign of 10^5 is never held whole).
    """
    for exp in manifest.experiments:
        for rec in exp.recordings:
            if rec.kind in reference_kinds:
                continue
            base = {"experiment": exp.id, "recording": rec.key, "condition": rec.condition,
                    "role": rec.role or "", "kind": rec.kind, "method": rec.method,
                    "source": rec.path, "source_sha256": sha256(rec.path)}
            if rec.key in refusals:
                yield dict(base, verdict="refused", remarks=refusals[rec.key])
                continue
            stored = stored_result(build, rec.key)
            if stored is None:
                continue
            result, compared = stored
            rows = recording_rows(base, result, compared)
            if each is not None:
                each(rec, result, rows)
            yield from rows


def stored_result(build: str | Path, key: str) -> tuple[dict, dict | None] | None:
    """Recording `key`'s stage result under the build folder `build` and its damping-methods
    comparison, where it has them (paths as strings: no Path, which interns its parts, per
    recording of a campaign).

    Parameters
    ----------
    build : str or Path
        The build folder.
    key : str
        The recording's key.

    Returns
    -------
    (dict, dict or None) or None
        Its result and comparison (None where it has none); None where it has no result.
    """
    top = str(build)
    path = os.path.join(top, f"{key}.json")
    if not os.path.exists(path):
        return None
    methods = os.path.join(top, f"{key}.methods.json")
    return read_result(path), (read_result(methods) if os.path.exists(methods) else None)


def read_result(path: str | Path) -> dict:
    """A stage's JSON result.

    Parameters
    ----------
    path : str or Path
        The result file.

    Returns
    -------
    dict
        The result.

    Raises
    ------
    InputError
        The file cannot be read or is not JSON (naming it).
    """
    try:
        with open(path, encoding="utf-8") as f:
            return json.loads(f.read())
    except (OSError, ValueError) as err:
        raise InputError(f"cannot read the stage result ({err})", path) from None


#: Rows formatted at a time by :func:`write_csv`: a chunk's rows, frame and text are what the
#: file costs in memory (at 500 rows about 5 MB of the client's peak, at 2000 about 10 MB).
CSV_CHUNK = 500


def write_csv(path: Path, rows, columns: tuple[str, ...] = COLUMNS) -> None:
    """Write `rows` to `path` atomically as :func:`to_csv` formats them, CSV_CHUNK rows at a
    time (the file of a campaign of 10^5 recordings without its rows or their text in memory).

    Parameters
    ----------
    path : Path
        The file.
    rows : iterable of dict
        The rows (:func:`campaign_rows`).
    columns : tuple of str
        The columns (:func:`columns`).
    """
    from pipeline.io.atomic import atomic_path

    rows = iter(rows)
    with atomic_path(path) as tmp, tmp.open("w", encoding="utf-8", newline="") as out:
        out.write(to_csv(list(islice(rows, CSV_CHUNK)), columns))  # the header, rows or not
        while chunk := list(islice(rows, CSV_CHUNK)):
            out.write(to_csv(chunk, columns).split("\n", 1)[1])


def to_csv(rows: list[dict], columns: tuple[str, ...] = COLUMNS) -> str:
    """The CSV text of `rows` (pandas; 9 significant digits).

    Parameters
    ----------
    rows : list of dict
        The rows.
    columns : tuple of str
        The columns, in order (:data:`COLUMNS` or :func:`columns`).

    Returns
    -------
    str
        The CSV text.
    """
    import pandas as pd

    frame = pd.DataFrame.from_records(rows, columns=list(columns))
    frame["mode"] = frame["mode"].astype("Int64")
    return frame.to_csv(index=False, float_format="%.9g", lineterminator="\n")


def load(path: str | Path):
    """A campaign's results.csv as a pandas DataFrame with its columns' types: ``mode`` an
    integer (``<NA>`` on rows without one: a refusal, a result that is not modal), text columns
    as strings (empty where blank), the numbers as floats (NaN where blank).

    Parameters
    ----------
    path : str or Path
        The file (``reports/results.csv``).

    Returns
    -------
    pandas.DataFrame
        One row per recording, mode and method.

    Raises
    ------
    InputError
        The file cannot be read, or is not a results.csv.

    Examples
    --------
    >>> from pipeline import load_results
    >>> results = load_results("reports/results.csv")
    >>> results["mode"].dtype, sorted(set(results["verdict"]))
    (Int64Dtype(), ['flagged', 'ok'])
    """
    import pandas as pd

    try:
        head = pd.read_csv(path, nrows=0).columns
        missing = [c for c in COLUMNS if c not in SCALAR_COLUMNS and c not in head]
        if missing:
            raise InputError(f"is not a campaign's results.csv (no column {missing[0]!r})", path)
        text = {c: "string" for c in _TEXT if c in head}
        frame = pd.read_csv(path, dtype={**text, "mode": "Int64"}, keep_default_na=False,
                            na_values={c: [""] for c in head if c not in text})
    except (OSError, ValueError) as err:
        if isinstance(err, InputError):
            raise
        raise InputError(f"cannot read the results ({err})", path) from None
    return frame
