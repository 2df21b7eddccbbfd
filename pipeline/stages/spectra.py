"""``pipeline frf``: FRFs with coherence from the time records of one or more files.

Channels are named by their name (a CSV column's name without its unit, a UFF entity name),
by dataset number (``3``, or ``FILE:3`` among several files), or by node and direction
(``12:+Z``, ``12:3``, ``12Z``)."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

from pipeline.errors import InputError, listed
from pipeline.records import TimeRecord
from pipeline.units import UNSPECIFIED

_DIRS = {"X": 1, "Y": 2, "Z": 3, "RX": 4, "RY": 5, "RZ": 6}
_NODE_DIR = re.compile(r"^(\d+)\s*:?\s*([+-]?)\s*(RX|RY|RZ|X|Y|Z|[0-6])$", re.IGNORECASE)


def time_channels(paths: list[str], command: str = "pipeline frf"
                  ) -> list[tuple[str, int, TimeRecord]]:
    """Every readable time record of the files, as (file, dataset, record).

    Parameters
    ----------
    paths : list of str
        The files.
    command : str
        The command that reads them, for the refusal of a file with no time record.

    Returns
    -------
    list of (str, int, TimeRecord)
        In file order.

    Raises
    ------
    InputError
        A file that holds no time record, or that cannot be read.
    """
    from pipeline.io import read_entries

    out = []
    for path in paths:
        entries = read_entries(path)
        found = [(str(path), e.index, e.record) for e in entries if e.kind == "time"]
        broken = [e for e in entries if e.kind == "unreadable" and e.wanted == "time"]
        if not found and broken:  # a time record the reader could not take: why
            raise InputError(f"dataset {broken[0].index}: {broken[0].error}", path)
        if not found:
            held = listed((f"{e.index}: {e.description}" for e in entries), "; ")
            raise InputError(f"holds no time record for {command}; it holds: {held}", path)
        out += found
    return out


def _label(file: str, k: int, rec: TimeRecord, several: bool) -> str:
    where = f"{Path(file).name}:{k}" if several else str(k)
    node = (f" node {rec.channel.node}:{rec.channel.direction}"
            if rec.channel.node is not None else "")
    return f"{where} {rec.channel.name!r}{node}"


def _matches(spec: str, file: str, k: int, rec: TimeRecord) -> bool:
    text = spec.strip()
    if text.isdigit():
        return int(text) == k
    head, _, tail = text.rpartition(":")
    if head and tail.isdigit() and not _NODE_DIR.match(text):
        return int(tail) == k and (head == file or Path(head).name == Path(file).name)
    nd = _NODE_DIR.match(text)
    if nd and rec.channel.node is not None:
        d = nd.group(3).upper()
        code = int(d) if d.isdigit() else _DIRS[d]
        return (int(nd.group(1)) == rec.channel.node and
                (-code if nd.group(2) == "-" else code) == rec.channel.direction)
    name = rec.channel.name.lower()
    return text.lower() in (name, name.split(" (")[0])


def pick(spec: str, channels: list[tuple[str, int, TimeRecord]], what: str) -> TimeRecord:
    """The one channel `spec` names.

    Parameters
    ----------
    spec : str
        A name, a dataset number (``3``, ``FILE:3``) or a node and direction (``12:+Z``).
    channels : list of (str, int, TimeRecord)
        What the files hold (:func:`time_channels`).
    what : str
        ``--input`` or ``--output``, for errors.

    Returns
    -------
    TimeRecord
        The channel.

    Raises
    ------
    InputError
        No channel or several match, listing the channels.
    """
    several = len({f for f, _, _ in channels}) > 1
    if several and spec.strip().isdigit():
        raise InputError(f"{what} {spec}: a dataset number is ambiguous among several files; "
                         "write FILE:K")
    found = [c for c in channels if _matches(spec, *c)]
    if len(found) == 1:
        return found[0][2]
    listing = listed((_label(f, k, r, several) for f, k, r in channels), "; ")
    if not found:
        raise InputError(f"{what} {spec!r} names no channel; the files hold: {listing}")
    raise InputError(f"{what} {spec!r} names {len(found)} channels; be more precise: {listing}")


def segment_n(fs_hz: float, df_hz: float | None, segment_s: float | None) -> int | None:
    """Samples per segment for a line spacing `df_hz` or a segment of `segment_s` seconds.

    Parameters
    ----------
    fs_hz : float
        Sampling rate, Hz.
    df_hz, segment_s : float or None
        At most one of them (None for both: the estimator's default).

    Returns
    -------
    int or None
        The nearest whole number of samples.

    Raises
    ------
    InputError
        A spacing or a length that is not positive.
    """
    for name, value in (("--df", df_hz), ("--segment", segment_s)):
        if value is not None and not (value > 0 and value < float("inf")):
            raise InputError(f"{name} {value:g} must be positive")
    if df_hz is not None:
        return int(round(fs_hz / df_hz))
    return None if segment_s is None else int(round(segment_s * fs_hz))


def frf(paths: list[str], *, input_channel: str, outputs: list[str] | None, settings,
        df_hz: float | None = None, segment_s: float | None = None):
    """The FRFs from channel `input_channel` to each of `outputs` (every other channel where
    None) of the time records in `paths`.

    Parameters
    ----------
    paths : list of str
        Time-record files (UFF 58 time datasets, CSV, .mat, .lvm).
    input_channel : str
        The input (reference) channel, as :func:`pick` reads it.
    outputs : list of str or None
        The output channels.
    settings : FRFSettings
        The estimator and its settings (:class:`pipeline.spectral.FRFSettings`).
    df_hz, segment_s : float, optional
        The line spacing or the segment's length, which set ``settings.segment_n``.

    Returns
    -------
    out : dict
        The JSON object of ``pipeline frf`` (settings, lines, hits; no FRF values).
    est : FRFEstimate
        The FRFs.
    """
    from pipeline.spectral import estimate_frfs

    channels = time_channels(paths)
    force = pick(input_channel, channels, "--input")
    if outputs:
        responses = [pick(s, channels, "--output") for s in outputs]
    else:
        responses = [r for _, _, r in channels if r is not force]
    if any(r is force for r in responses):
        raise InputError("--output names the --input channel itself")
    for r in [force] + responses:
        if r.channel.quantity == UNSPECIFIED:
            raise InputError(f"channel {r.channel.name!r} states no unit, so its FRF's form is "
                             "unknown; name the unit in the file (a CSV column 'force [N]')",
                             r.source or None)
    n = segment_n(force.fs_hz, df_hz, segment_s)
    if n is not None:
        settings = replace(settings, segment_n=n)
    try:
        est = estimate_frfs(force, responses, settings)
    except InputError as err:
        raise err.with_file(force.source or paths[0]) from None
    out = {"file": ", ".join(paths), "input": force.channel.name,
           "outputs": [r.channel.name for r in responses]}
    out.update(est.to_dict())
    return out, est
