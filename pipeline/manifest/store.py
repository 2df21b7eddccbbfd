"""A large campaign's experiments, kept in an anonymous temporary file rather than in memory.

A monitoring campaign's manifest names 10^5 to 10^6 recordings; its checked objects would take
about a kilobyte each of the engine's memory for the whole run. Past :data:`IN_MEMORY`
experiments, :class:`Builder` writes each checked experiment to a temporary file (removed
when the manifest is no longer used, or with the process) and keeps only where each ends:
iterating reads them back a chunk at a time, so that the engine's memory stays flat in the
number of recordings.

The file holds :mod:`marshal` data of the experiments' fields (plain strings, numbers, tuples
and the parameters' tables), written and read by this process only: it is created unlinked, so
no other program reaches it. A manifest whose parameters marshal cannot hold (a TOML date) is
kept in memory.
"""

from __future__ import annotations

import marshal
import os
import tempfile
from array import array
from collections.abc import Iterator, Sequence
from dataclasses import fields

from pipeline.manifest.model import Experiment, Recording

#: Experiments kept in memory (a tuple); a manifest of more goes to a temporary file.
IN_MEMORY = 512
#: Bytes read back at a time while iterating: small (below glibc's initial mmap threshold), since
#: a buffer of 1 MiB, freed and taken again for every chunk of every pass, was measured to leave
#: the engine's heap ~2 MiB larger per 3 x 10^4 experiments.
CHUNK_BYTES = 1 << 16


class Builder:
    """Collects checked experiments one at a time (:meth:`add`); :meth:`done` gives them as a
    tuple, or, past :data:`IN_MEMORY` of them, as a :class:`Spilled` sequence on disk."""

    def __init__(self) -> None:
        self._held: list[Experiment] = []
        self._spilled: Spilled | None = None
        self._kept = False  # an experiment marshal cannot hold was seen: all stay in memory

    def add(self, exp: Experiment) -> None:
        """Add the next experiment.

        Parameters
        ----------
        exp : Experiment
            The checked experiment.
        """
        if self._spilled is not None:
            try:
                self._spilled._add(exp)
                return
            except ValueError:  # marshal cannot hold it: the whole manifest stays in memory
                self._held, self._spilled, self._kept = list(self._spilled), None, True
        self._held.append(exp)
        if not self._kept and len(self._held) > IN_MEMORY:
            spilled = Spilled()
            try:
                for e in self._held:
                    spilled._add(e)
            except ValueError:
                self._kept = True
                return
            self._spilled, self._held = spilled, []

    def done(self) -> Sequence[Experiment]:
        """The experiments added, in order.

        Returns
        -------
        sequence of Experiment
            A tuple or a :class:`Spilled` (read-only sequences, equal where their items are).
        """
        if self._spilled is None:
            return tuple(self._held)
        self._spilled._file.flush()
        return self._spilled


class Spilled(Sequence):
    """A read-only sequence of experiments written to an anonymous temporary file (see the
    module); each iteration and index reads them back, so that none is held between uses."""

    __hash__ = None  # as a tuple of experiments (their parameters are dicts)

    def __init__(self) -> None:
        self._file = tempfile.TemporaryFile(prefix="pipeline-manifest-")
        self._ends = array("q")  # where each experiment's data end in the file

    def _add(self, exp: Experiment) -> None:
        data = _encode(exp)
        self._file.write(data)
        self._ends.append((self._ends[-1] if self._ends else 0) + len(data))

    def __len__(self) -> int:
        return len(self._ends)

    def _span(self, i: int) -> tuple[int, int]:
        return (self._ends[i - 1] if i else 0), self._ends[i]

    def __getitem__(self, index):
        if isinstance(index, slice):
            return tuple(self[i] for i in range(*index.indices(len(self))))
        i = range(len(self))[index]  # negative indices, IndexError
        lo, hi = self._span(i)
        self._file.flush()
        return _decode(os.pread(self._file.fileno(), hi - lo, lo))

    def __iter__(self) -> Iterator[Experiment]:
        # os.pread: iterations side by side (nested loops, threads) each keep their own place
        self._file.flush()
        fd, n, i = self._file.fileno(), len(self), 0
        while i < n:
            lo = self._span(i)[0]
            j = i + 1
            while j < n and self._ends[j] - lo <= CHUNK_BYTES:
                j += 1
            data = memoryview(os.pread(fd, self._ends[j - 1] - lo, lo))
            for k in range(i, j):
                a, b = self._span(k)
                yield _decode(data[a - lo:b - lo])
            i = j

    def __eq__(self, other) -> bool:
        if not isinstance(other, (tuple, Spilled)):
            return NotImplemented
        return len(self) == len(other) and all(a == b for a, b in zip(self, other))

    def __reduce__(self):  # sent to another process as the tuple it stands for
        return tuple, (tuple(self),)

    def __repr__(self) -> str:
        return f"<{len(self)} experiments in {self._file.name!r}>"


#: The fields written, in order (an experiment's without its recordings, then each recording's).
_HEAD = tuple(f.name for f in fields(Experiment) if f.name != "recordings")
_RECORDING = tuple(f.name for f in fields(Recording))


def _encode(exp: Experiment) -> bytes:
    """The marshal data of `exp` (ValueError where its parameters hold what marshal cannot)."""
    recordings = tuple(tuple(getattr(r, name) for name in _RECORDING) for r in exp.recordings)
    return marshal.dumps((tuple(getattr(exp, name) for name in _HEAD), recordings))


def _decode(data) -> Experiment:
    head, recordings = marshal.loads(data)
    return Experiment(*head, recordings=tuple(Recording(*r) for r in recordings))
