"""The campaign engine's state: the digest each result was computed from, in a small SQLite
file in the build folder, and the content hashes of the input files."""

from __future__ import annotations

import fcntl
import os
import sqlite3
import time
from hashlib import sha256
from pathlib import Path

from pipeline.errors import InputError


class State:
    """The engine's record of what was computed from what (SQLite, in the build folder)."""

    def __init__(self, path: Path):
        path.parent.mkdir(parents=True, exist_ok=True)
        # one engine per build folder at a time: a second one would find the state locked and
        # end in a traceback; the lock goes with its process, however that ends
        self._lock = open(path.with_name(path.name + ".lock"), "a")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise InputError("another `pipeline reduce` is working on this build folder; run "
                             "again once it has ended", path.parent) from None
        self.db = sqlite3.connect(path)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        # a page cache of 256 KiB, not SQLite's 2 MiB: rows are looked up in manifest order, so
        # the pages a run reads follow each other (measured: the same speed), and a cache that
        # fills with the campaign would show as 2 MiB of engine memory more at 10^4 recordings
        self.db.execute("PRAGMA cache_size=-256")
        self.db.execute("CREATE TABLE IF NOT EXISTS files (path TEXT PRIMARY KEY, size INTEGER, "
                        "mtime_ns INTEGER, sha256 TEXT)")
        self.db.execute("CREATE TABLE IF NOT EXISTS results (name TEXT PRIMARY KEY, "
                        "digest TEXT, refusal TEXT)")
        # looked up row by row (primary keys), not held in memory: a campaign's state grows
        # with its recordings, the engine's memory should not
        self._last_commit = time.monotonic()

    def file_hash(self, path: str | Path) -> str:
        """SHA-256 of a file, recomputed only where its size or modification time changed.

        Parameters
        ----------
        path : str or Path
            The file.

        Returns
        -------
        str
            Its SHA-256.
        """
        from pipeline.digest import file_sha256

        st = os.stat(path)
        cached = self.db.execute("SELECT size, mtime_ns, sha256 FROM files WHERE path = ?",
                                 (str(path),)).fetchone()
        if cached is not None and cached[0] == st.st_size and cached[1] == st.st_mtime_ns:
            return cached[2]
        digest = file_sha256(path)
        self.db.execute("INSERT OR REPLACE INTO files VALUES (?, ?, ?, ?)",
                        (str(path), st.st_size, st.st_mtime_ns, digest))
        return digest

    def known(self, name: str, digest: str, outputs) -> tuple[bool, str | None]:
        """Whether `name` was computed from `digest` and nothing need be done again (its
        `outputs` all exist, or it was refused), and the refusal it then ended with.

        Parameters
        ----------
        name : str
            A job's name.
        digest : str
            Its digest now.
        outputs : iterable of str
            Its output files.

        Returns
        -------
        done : bool
            Nothing need be done again.
        refusal : str or None
            The refusal it ended with.
        """
        found = self.db.execute("SELECT digest, refusal FROM results WHERE name = ?",
                                (name,)).fetchone()
        if found is None or found[0] != digest:
            return False, None
        if found[1] is not None:
            return True, found[1]
        return all(os.path.isfile(p) for p in outputs), None

    def done(self, name: str, digest: str, refusal: str | None = None) -> None:
        """Record that `name` was computed from `digest` (and refused, where `refusal` says why).

        Parameters
        ----------
        name : str
            A job's name.
        digest : str
            Its digest.
        refusal : str, optional
            The refusal's text.
        """
        self.db.execute("INSERT OR REPLACE INTO results VALUES (?, ?, ?)", (name, digest, refusal))
        if time.monotonic() - self._last_commit > 0.5:
            self.commit()

    def commit(self) -> None:
        self.db.commit()
        self._last_commit = time.monotonic()

    def close(self) -> None:
        self.commit()
        self.db.close()
        self._lock.close()  # and with it the lock


def _digest(*parts: str) -> str:
    h = sha256()
    for part in parts:
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


