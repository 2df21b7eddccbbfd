"""The campaign manifest (``raw/experiments.toml``): what was recorded, and how to reduce it.

Written by the experimenter, never by a stage. Each ``[[experiment]]`` has an ``id`` (as in the
thesis reference's ``experiments.json``; a simple name, since it names the experiment's folder in
the build: letters, digits and ``_ . + -`` after the first), a thesis ``section``, a ``title``, the ``mode`` it
studies, the ``tables`` it feeds, ``parameters`` (each ``{value = ..., source = "..."}``) and its
``[[experiment.recording]]`` entries: ``condition`` (``uncontrolled`` or ``controlled``),
``kind`` (``frf`` or ``time`` for recordings, ``frf-set`` for a file of many FRFs of one test,
reduced by the method ``modal``; ``ambient`` for a file of response time records of one
output-only test, reduced by the method ``oma``; ``time-frf`` for force and response time records, with their
``input`` and ``output`` channels and an optional ``frf`` table of the estimation's settings,
made into an FRF as ``pipeline frf`` makes it; ``deck`` for a finite-element model and
``listing`` for published reference results and ``parameters`` for a TOML file of component
parameters, all with the condition ``model``), ``role``
(defaults to the kind; ``actuator`` for the actuator voltage; a ``coupling`` film recording is
paired with the ``accelerometer`` recording of its experiment and condition), ``modes`` (modes in the band, for ``fit``), optional ``form`` (``receptance``, ``mobility``,
``accelerance`` or ``ratio``, for an FRF whose file states no units), ``file`` (relative to the campaign
folder), optional ``dataset``, the reduction ``method`` and, for recordings, its ``band_hz``.

Every recording is addressed by its key ``<experiment id>/<condition>.<role>``, which is also its
path below the build folder. Paths are resolved inside the campaign folder: ``..`` escapes,
absolute paths and links out of the folder are refused.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from pipeline.errors import InputError
from pipeline.io.toml import read_toml
from pipeline.manifest.check import _EXPERIMENT, checked
from pipeline.manifest.model import (MEASURED, METHODS, MODAL_KINDS, Experiment, Manifest,
                                     Recording)

__all__ = ["MEASURED", "METHODS", "MODAL_KINDS", "Experiment", "Manifest", "Recording", "checked",
           "load", "load_experiment"]


def load(path: str | Path) -> Manifest:
    """Read and check a manifest; every recording it names must exist inside its folder.

    A campaign of 10^5 recordings is a manifest of tens of megabytes, whose parsed form takes
    several times the memory of the objects made from it: the file is read a line at a time and
    cut at its ``[[experiment]]`` headers (as :func:`load_experiment` does), and each block is
    parsed and checked on its own, so that only one experiment's text and parsed tables exist at
    a time (and past :data:`pipeline.manifest.store.IN_MEMORY` experiments, the checked ones are
    kept on disk: :mod:`pipeline.manifest.store`). Wherever a
    cut might not be exact (multi-line strings, a block that does not parse on its own or holds
    more than its experiment), the whole file is parsed, which also gives TOML errors their
    line numbers.

    Parameters
    ----------
    path : str or Path
        The manifest (``experiments.toml``).

    Returns
    -------
    Manifest
        The checked campaign.

    Raises
    ------
    InputError
        A TOML error, a missing key or file, a bad value (named).
    """
    path = Path(path)
    pieces = _pieces(path)
    try:
        header = tomllib.loads(next(pieces)) if path.is_file() else None
    except (tomllib.TOMLDecodeError, _Uncut, OSError, UnicodeDecodeError, RecursionError):
        header = None
    if header is None or "experiment" in header or "campaign" not in header:
        pieces.close()
        return checked(read_toml(path, "manifest"), path)

    def experiments():
        n = 0
        for piece in pieces:
            block = tomllib.loads(piece)
            exps = block.get("experiment")
            if set(block) != {"experiment"} or not isinstance(exps, list) or len(exps) != 1:
                raise _Uncut
            n += 1
            yield exps[0]
        if n == 0:
            raise _Uncut  # no [[experiment]] header: the whole file says what is wrong

    try:
        return checked(header, path, experiments())
    except (tomllib.TOMLDecodeError, _Uncut, OSError, UnicodeDecodeError, RecursionError):
        return checked(read_toml(path, "manifest"), path)
    finally:
        pieces.close()


def _pieces(path: Path):
    """The text of a manifest before its first ``[[experiment]]`` header, then each experiment's
    block, read a line at a time (never the whole file at once); raises :class:`_Uncut` at a
    multi-line string (where a cut at the headers might not be exact)."""
    with open(path, encoding="utf-8") as f:
        piece: list[str] = []
        for line in f:
            if '"""' in line or "'''" in line:
                raise _Uncut
            if line.lstrip(" \t").startswith("[[") and _EXPERIMENT.match(line.rstrip("\n")):
                yield "".join(piece)
                piece = [line]
            else:
                piece.append(line)
        yield "".join(piece)


class _Uncut(Exception):
    """A manifest block that does not stand on its own: parse the whole file instead."""


_TABLE = re.compile(r"^[ \t]*\[", re.M)


def _blocks(text: str | None) -> list[tuple[int, int]] | None:
    """The (begin, end) offsets of the ``[[experiment]]`` blocks of a manifest's text, or None
    where a cut at their headers might not be exact (no such header, a multi-line string)."""
    if not text or '"""' in text or "\'\'\'" in text:
        return None
    starts = [m.start() for m in _EXPERIMENT.finditer(text)]
    return list(zip(starts, starts[1:] + [len(text)])) if starts else None


def load_experiment(path: str | Path, exp_id: str) -> Manifest:
    """The manifest with only the experiment `exp_id`, read without parsing the others.

    A stage needs one recording; reading and checking a campaign of N experiments for each of
    its N stages would cost O(N^2). The text is cut at the ``[[experiment]]`` headers, and the
    campaign header and the one block whose first table holds ``id = "<exp_id>"`` are parsed and
    checked as a manifest of their own. Wherever a cut might not be exact (a multi-line string,
    an id not found exactly once, a block that does not parse or check on its own), the whole
    manifest is read with :func:`load`, which also gives its errors. The campaign engine
    (``pipeline reduce``, what make runs) reads and checks the whole manifest once.

    Parameters
    ----------
    path : str or Path
        The manifest.
    exp_id : str
        The experiment's id.

    Returns
    -------
    Manifest
        A manifest of that experiment only.

    Raises
    ------
    InputError
        As :func:`load`.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return load(path)
    blocks = _blocks(text)
    if blocks is None or not re.fullmatch(r"[\w.+-]+", exp_id):
        return load(path)
    id_line = re.compile(rf"^[ \t]*id[ \t]*=[ \t]*([\"']){re.escape(exp_id)}\1[ \t]*(?:#.*)?$",
                         re.M)
    hits = list(id_line.finditer(text))
    if len(hits) != 1 or hits[0].start() < blocks[0][0]:
        return load(path)
    begin, end = next(b for b in reversed(blocks) if b[0] <= hits[0].start())
    first_sub = _TABLE.search(text, text.index("\n", begin) + 1 if "\n" in text[begin:end] else end,
                              end)
    if first_sub is not None and first_sub.start() < hits[0].start():
        return load(path)  # the id line belongs to a sub-table, not to the experiment
    try:
        return checked(tomllib.loads(text[:blocks[0][0]] + text[begin:end]), path)
    except (tomllib.TOMLDecodeError, InputError, RecursionError):
        return load(path)
