"""Atomic outputs: a stage writes to a temporary file beside the target and renames it into place.

Each file is atomic, not a stage's set of files: a reader of one target sees the old file or the
complete new one, never a partial write, even if the stage is killed; a stage that writes
several (a table's CSV, Markdown and LaTeX: :func:`write_texts`) renames them one after another,
so a stage killed between two renames leaves some new and some old, each whole. A failed write
removes its temporary; a killed one leaves it, and the next write of that target removes it.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator


@contextmanager
def atomic_path(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; rename it onto `target` on success.

    The folder is created if needed. On any exception the temporary file is removed and the
    exception propagates; `target` is untouched. Temporaries of the same target left by a write
    that was killed (no exception handler ran) are removed first.

    Parameters
    ----------
    target : str or path-like
        The file to write.

    Yields
    ------
    Path
        The temporary file to write to.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    # temporaries left by a killed earlier write: found entry by entry, not by a glob, which
    # lists the whole folder (a campaign's build folder holds a folder per experiment: 10^5
    # names, 18 MB, for each file written there)
    prefix = f".{target.name}."
    with os.scandir(target.parent) as entries:
        stale = [e.path for e in entries if e.name.startswith(prefix) and
                 e.name.endswith(".tmp") and len(e.name) >= len(prefix) + 4]
    for path in stale:
        Path(path).unlink(missing_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o644)
        os.replace(tmp_path, target)
    except OSError as err:
        tmp_path.unlink(missing_ok=True)
        if err.filename in (None, str(tmp_path)):  # a full disk names no file: the target
            raise OSError(err.errno, err.strerror or str(err), str(target)) from None
        raise
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def write_text(target: str | os.PathLike[str], text: str) -> None:
    """Write `text` (UTF-8, LF line ends) to `target` atomically.

    Parameters
    ----------
    target : str or path-like
        The file.
    text : str
        Its content.
    """
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8", newline="\n")


def write_texts(texts: dict[str | os.PathLike[str], str]) -> None:
    """Write several files, each atomically, only after all of them were produced in memory (one
    after another: the set is not atomic).

    Parameters
    ----------
    texts : dict of path to str
        Each file's content.
    """
    for target, text in texts.items():
        write_text(target, text)
