"""The campaign engine's state: the digest each result was computed from and the digests of the
outputs it wrote, in a small SQLite file in the build folder, and the content hashes of the input
files. It is a cache: a state file SQLite cannot read is set aside (:attr:`State.set_aside`) and
an empty one started, so that everything is reduced again."""

from __future__ import annotations

import fcntl
import os
import sqlite3
import time
from hashlib import sha256
from pathlib import Path

from pipeline.errors import InputError

_SCHEMA = ("CREATE TABLE IF NOT EXISTS files (path TEXT PRIMARY KEY, size INTEGER, "
           "mtime_ns INTEGER, sha256 TEXT)",
           "CREATE TABLE IF NOT EXISTS results (name TEXT PRIMARY KEY, digest TEXT, refusal TEXT)",
           "CREATE TABLE IF NOT EXISTS outputs (name TEXT, path TEXT, size INTEGER, "
           "mtime_ns INTEGER, sha256 TEXT, PRIMARY KEY (name, path))")


def _open(path: Path) -> sqlite3.Connection:
    """The state database at `path`, its tables made; raises sqlite3.DatabaseError where the
    file is not one SQLite can read whole (a truncated or garbled file)."""
    db = sqlite3.connect(path)
    try:
        db.execute("PRAGMA journal_mode=WAL")
        db.execute("PRAGMA synchronous=NORMAL")
        # a page cache of 256 KiB, not SQLite's 2 MiB: rows are looked up in manifest order
        db.execute("PRAGMA cache_size=-256")
        check = db.execute("PRAGMA quick_check").fetchone()
        if check is None or check[0] != "ok":
            raise sqlite3.DatabaseError(f"integrity check: {check[0] if check else 'no answer'}")
        for statement in _SCHEMA:
            db.execute(statement)
    except sqlite3.DatabaseError:
        db.close()
        raise
    return db


class State:
    """The engine's record of what was computed from what (SQLite, in the build folder).

    Parameters
    ----------
    path : Path
        The state file.

    Attributes
    ----------
    set_aside : str or None
        Where an unreadable state file was moved, and why (the engine says so in one line).
    """

    def __init__(self, path: Path):
        self.path = path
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
        self.set_aside = None
        try:
            self.db = _open(path)
        except sqlite3.DatabaseError as err:
            aside = path.with_name(path.name + ".unreadable")
            os.replace(path, aside)
            for suffix in ("-wal", "-shm"):
                Path(f"{path}{suffix}").unlink(missing_ok=True)
            self.set_aside = (f"{path}: the engine's state could not be read ({err}); set aside "
                              f"as {aside.name}, every result is computed again")
            self.db = self._guarded(_open, path)
        # looked up row by row (primary keys), not held in memory
        self._last_commit = time.monotonic()

    def _guarded(self, call, *args):
        """`call(*args)`, a full disk or a failing state file turned into an error naming it."""
        try:
            return call(*args)
        except sqlite3.Error as err:
            raise InputError(f"cannot write the engine's state ({err})", self.path) from None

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
        self._guarded(self.db.execute, "INSERT OR REPLACE INTO files VALUES (?, ?, ?, ?)",
                      (str(path), st.st_size, st.st_mtime_ns, digest))
        return digest

    def known(self, name: str, digest: str, outputs=()) -> tuple[bool, str | None]:
        """Whether `name` was computed from `digest` and nothing need be done again (it was
        refused, or every output it wrote, `outputs` among them, still holds what it wrote:
        size and modification time first, the SHA-256 where they changed), and the refusal it
        then ended with.

        Parameters
        ----------
        name : str
            A job's name.
        digest : str
            Its digest now.
        outputs : iterable of str
            Output files it must have written.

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
        wrote = self.db.execute("SELECT path, size, mtime_ns, sha256 FROM outputs WHERE name = ?",
                                (name,)).fetchall()
        if not wrote or not set(map(str, outputs)) <= {row[0] for row in wrote}:
            return False, None
        return all(self._unchanged(name, *row) for row in wrote), None

    def _unchanged(self, name: str, path: str, size: int, mtime_ns: int, digest: str) -> bool:
        from pipeline.digest import file_sha256

        try:
            st = os.stat(path)
            if st.st_size == size and st.st_mtime_ns == mtime_ns:
                return True
            if st.st_size != size or file_sha256(path) != digest:
                return False
        except OSError:  # gone, or not readable: written again
            return False
        self._guarded(self.db.execute, "UPDATE outputs SET mtime_ns = ? WHERE name = ? AND "
                      "path = ?", (st.st_mtime_ns, name, path))
        return True

    def done(self, name: str, digest: str, refusal: str | None = None, outputs=()) -> None:
        """Record that `name` was computed from `digest` (and refused, where `refusal` says why)
        and wrote `outputs` (their sizes, modification times and SHA-256 recorded).

        Parameters
        ----------
        name : str
            A job's name.
        digest : str
            Its digest.
        refusal : str, optional
            The refusal's text.
        outputs : iterable of str
            The files it wrote.
        """
        from pipeline.digest import file_sha256

        rows = []
        for path in outputs:
            st = os.stat(path)
            rows.append((name, str(path), st.st_size, st.st_mtime_ns, file_sha256(path)))
        self._guarded(self._record, name, digest, refusal, rows)
        if time.monotonic() - self._last_commit > 0.5:
            self.commit()

    def _record(self, name, digest, refusal, rows) -> None:
        self.db.execute("INSERT OR REPLACE INTO results VALUES (?, ?, ?)", (name, digest, refusal))
        self.db.execute("DELETE FROM outputs WHERE name = ?", (name,))
        self.db.executemany("INSERT INTO outputs VALUES (?, ?, ?, ?, ?)", rows)

    def commit(self) -> None:
        """Commit what was recorded (an error naming the state file where it cannot be)."""
        self._guarded(self.db.commit)
        self._last_commit = time.monotonic()

    def close(self) -> None:
        """Commit and close; the lock goes with it."""
        try:
            self.commit()
        finally:
            self.db.close()
            self._lock.close()


def _digest(*parts: str) -> str:
    h = sha256()
    for part in parts:
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()
