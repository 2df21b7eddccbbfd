"""Readers, one per file format, picked by a registry.

Each format module exposes ``read(path) -> list[Entry]``: every dataset in the file, in file
order, either as a record (:class:`~pipeline.records.FRFRecord`,
:class:`~pipeline.records.TimeRecord`) or as a description of a dataset the pipeline does not
reduce. :func:`read_frf` and :func:`read_time` pick the dataset a stage needs: the one named by
``dataset`` (from 1, in file order), or the only one of the right kind; otherwise the error lists
what the file holds. Calibration to SI happens in the readers.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from pipeline.errors import InputError, listed
from pipeline.records import FRFRecord, TimeRecord

#: Largest file a reader will open, bytes. Analyzer exports of a campaign are far smaller.
MAX_FILE_BYTES = 256 * 1024 * 1024


@dataclass(frozen=True)
class Entry:
    """One dataset of a file.

    Parameters
    ----------
    index : int
        Position in the file, from 1.
    kind : str
        ``"frf"``, ``"time"``, ``"coherence"``, ``"other"`` or ``"unreadable"`` (a dataset of a
        kind the pipeline reduces, but defective: `error` says why; the file's other datasets
        stay readable).
    description : str
        What the dataset is, for listings and errors.
    record : FRFRecord or TimeRecord or None
        The record, for the kinds a stage can use.
    """

    index: int
    kind: str
    description: str
    record: FRFRecord | TimeRecord | None = None
    error: str = ""
    wanted: str = ""


def check_file(path: Path, limit: int) -> None:
    """Refuse a missing or empty file, or one larger than `limit` bytes.

    Parameters
    ----------
    path : Path
        The file.
    limit : int
        Largest size, bytes.

    Raises
    ------
    InputError
        Naming what is wrong.
    """
    if path.is_dir():
        raise InputError("is a directory, not a recording file", path)
    if not path.is_file():
        raise InputError("no such file", path)
    size = path.stat().st_size
    if size == 0:
        raise InputError("file is empty", path)
    check_size(path, size, limit)


def check_size(path, size: int, limit: int = MAX_FILE_BYTES) -> None:
    """Refuse a file of `size` bytes larger than `limit` (before it is read or hashed).

    Parameters
    ----------
    path : str or Path
        The file (named in the refusal).
    size : int
        Its size, bytes.
    limit : int
        Largest size, bytes.

    Raises
    ------
    InputError
        Naming the size and the limit.
    """
    if size > limit:
        raise InputError(f"file is {size} bytes, more than the {limit}-byte limit", path)


def _readers() -> dict[str, tuple[str, Callable[[Path], list[Entry]]]]:
    from pipeline.io import csv as csv_format
    from pipeline.io import lvm as lvm_format
    from pipeline.io import mat as mat_format
    from pipeline.io import uff as uff_format

    text = "text table (freq,re,im | mag,phase [,coherence], or time,<channels>)"
    return {
        ".uff": ("Universal File Format 58/58b", uff_format.read),
        ".unv": ("Universal File Format 58/58b", uff_format.read),
        ".csv": (text, csv_format.read),
        ".txt": (text, csv_format.read),
        ".tsv": (text, csv_format.read),
        ".lvm": ("LabVIEW measurement text", lvm_format.read),
        ".mat": ("MATLAB 5/7 MAT-file (Dewesoft and generic FRF/time exports)", mat_format.read),
    }


def readable_suffixes() -> list[str]:
    """The suffixes a reader is registered for.

    Returns
    -------
    list of str
        ``[".uff", ".unv", ".csv", ...]``, in the registry's order.
    """
    return list(_readers())


def known_formats() -> str:
    """A one-line list of the readable suffixes.

    Returns
    -------
    str
        ``".uff (Universal File Format 58/58b), ..."``.
    """
    return ", ".join(f"{suffix} ({name})" for suffix, (name, _) in _readers().items())


def read_entries(path: str | Path) -> list[Entry]:
    """Every dataset in `path`, by the reader registered for its suffix.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    list of Entry
        Every dataset: FRFs, time records and those listed but not reduced.

    Raises
    ------
    InputError
        Unknown format, missing, empty or oversized file, or any defect the reader finds.
    """
    path = Path(path)
    readers = _readers()
    suffix = path.suffix.lower()
    if path.is_dir():
        raise InputError("is a directory, not a recording file", path)
    if suffix not in readers:
        raise InputError(f"unknown file format {suffix or '(no suffix)'!r}; readable: {known_formats()}",
                         path)
    check_file(path, MAX_FILE_BYTES)
    try:
        return readers[suffix][1](path)
    except InputError as err:
        raise err.with_file(path) from None


def _listing(entries: list[Entry]) -> str:
    return listed((f"{e.index}: {e.description}" + (f" (unreadable: {e.error})" if e.error else "")
                   for e in entries), "; ")


def _pick(path: str | Path, kind: str, dataset: int | None) -> FRFRecord | TimeRecord:
    return _select(read_entries(path), path, kind, dataset)


_NOUNS = {"frf": "FRF", "time": "time record"}


def _select(entries: list[Entry], path: str | Path, kind: str,
            dataset: int | None) -> FRFRecord | TimeRecord:
    noun = _NOUNS[kind]
    if dataset is not None:
        if not 1 <= dataset <= len(entries):
            raise InputError(f"--dataset {dataset} does not exist; the file holds {len(entries)} "
                             f"dataset(s): {_listing(entries)}", path)
        entry = entries[dataset - 1]
        if entry.kind == "unreadable" and entry.wanted == kind:
            raise InputError(f"dataset {dataset}: {entry.error}", path)
        if entry.kind != kind:
            raise InputError(f"dataset {dataset} is {entry.description}, not a {noun}", path)
        return entry.record
    matches = [e for e in entries if e.kind == kind]
    if len(matches) == 1:
        return matches[0].record
    if not matches:
        broken = [e for e in entries if e.kind == "unreadable" and e.wanted == kind]
        if len(broken) == 1:
            raise InputError(f"dataset {broken[0].index}: {broken[0].error}", path)
        other = {"frf": "time", "time": "frf"}[kind]
        if any(e.kind == other for e in entries):
            several = kind == "frf" and sum(e.kind == "time" for e in entries) > 1
            hint = ("; several response records without a force are an ambient test: "
                    "pipeline oma FILE, and force and response records make FRFs: pipeline frf"
                    if several else "")
            raise InputError(f"holds no {noun}, only {_NOUNS[other]}s (read it as one{hint}); "
                             f"it holds: {_listing(entries)}", path)
        raise InputError(f"holds no {noun}; it holds: {_listing(entries)}", path)
    raise InputError(f"holds {len(matches)} {noun}s; choose one with --dataset K: {_listing(entries)}",
                     path)


def select(entries: list[Entry], path: str | Path, kind: str,
           dataset: int | None) -> FRFRecord | TimeRecord:
    """The record of `kind` among a file's `entries` (:func:`read_entries`), as
    :func:`read_record` picks it: a file read once gives each of its datasets.

    Parameters
    ----------
    entries : list of Entry
        The file's datasets.
    path : str or Path
        The file (named in refusals).
    kind : {"frf", "time"}
        What to take.
    dataset : int or None
        Its position, from 1 (None: the one dataset of `kind`).

    Returns
    -------
    FRFRecord or TimeRecord
        The record.

    Raises
    ------
    InputError
        No such dataset, or one of another kind.
    """
    return _select(entries, path, kind, dataset)


def read_frf(path: str | Path, dataset: int | None = None, *,
             form: str | None = None) -> FRFRecord:
    """Read one FRF (with its coherence where the file has one), SI units.

    Parameters
    ----------
    path : str or Path
        A ``.uff``/``.unv`` or ``.csv`` file.
    dataset : int, optional
        Position of the dataset in the file, from 1; needed when the file holds several FRFs.
    form : {"receptance", "mobility", "accelerance", "ratio"}, optional
        What the FRF relates, for a file that does not say (a CSV without units: its values
        are taken as SI); a file that states another form is refused.

    Returns
    -------
    FRFRecord
        The FRF, calibrated to SI.

    Examples
    --------
    >>> from pipeline import read_frf
    >>> frf = read_frf("raw/5.1/mode1_uncontrolled.uff")
    >>> frf.form, frf.freq_hz.size, frf.n_averages
    ('accelerance', 451, 10)
    """
    rec = _pick(path, "frf", dataset)
    return rec if form is None else rec.with_form(form)


def read_time(path: str | Path, dataset: int | None = None) -> TimeRecord:
    """Read one time record, SI units (see :func:`read_frf` for `dataset`).

    Parameters
    ----------
    path : str or Path
        A ``.uff``/``.unv`` or ``.csv`` file.
    dataset : int, optional
        Position of the dataset in the file, from 1.

    Returns
    -------
    TimeRecord
        The record, calibrated to SI.

    Examples
    --------
    >>> from pipeline import read_time
    >>> rec = read_time("raw/5.2/mode1_uncontrolled_decay.uff")
    >>> rec.channel.quantity, rec.values.size, rec.dt_s
    ('voltage', 7680, 0.0078125)
    """
    return _pick(path, "time", dataset)


def read_record(path: str | Path, kind: str | None,
                dataset: int | None = None) -> FRFRecord | TimeRecord:
    """Read one record of `kind` (``"frf"`` or ``"time"``).

    Parameters
    ----------
    path : str or Path
        The file.
    kind : {"frf", "time"} or None
        What to read; ``None``: what the file holds, where it holds FRFs or time records but
        not both (or the `dataset` named).
    dataset : int, optional
        Position of the dataset in the file, from 1.

    Returns
    -------
    FRFRecord or TimeRecord
        The record.

    Examples
    --------
    >>> from pipeline import read_record
    >>> read_record("raw/5.2/mode1_uncontrolled_decay.uff", "time").values.size
    7680
    """
    if kind not in ("frf", "time", None):
        raise InputError(f"{kind=} is not a record kind; use 'frf' or 'time'")
    if kind is not None:
        return _pick(path, kind, dataset)
    entries = read_entries(path)
    if dataset is not None and 1 <= dataset <= len(entries):
        kind = entries[dataset - 1].wanted or entries[dataset - 1].kind
    else:
        held = {e.wanted or e.kind for e in entries} & set(_NOUNS)
        if len(held) > 1:
            raise InputError("holds FRFs and time records; choose one with --kind or --dataset K: "
                             f"{_listing(entries)}", path)
        kind = held.pop() if held else "frf"
    return _select(entries, path, kind if kind in _NOUNS else "frf", dataset)


def read_canonical(path: str | Path, text: str, kind: str, numbers=None,
                   ) -> FRFRecord | TimeRecord:
    """The record of canonical CSV `text` (what ``pipeline ingest`` writes to `path`), read from
    memory as if from the file: the campaign engine reduces what a stage would read back.

    Parameters
    ----------
    path : str or Path
        The file the text stands for (named in the record and errors).
    text : str
        Canonical CSV text.
    kind : {"frf", "time"}
        What it holds.
    numbers : ndarray, shape (lines, columns), optional
        The numbers `text` was written from (:func:`pipeline.io.csv.canonical`): the same array
        its body reads back as, so taken instead of parsed.

    Returns
    -------
    FRFRecord or TimeRecord
        The record.
    """
    from pipeline.io import csv as csv_format

    try:
        entries = csv_format.read(Path(path), text.encode("utf-8"), numbers)
    except InputError as err:
        raise err.with_file(path) from None
    return _select(entries, path, kind, None)
