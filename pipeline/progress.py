"""Progress of a batch: a bar on a terminal, silence anywhere else (CI logs, pipes, files).

The bar goes to standard error and is redrawn in place with a carriage return; it is cleared when
the batch ends, so that a finished run leaves only its results. It is drawn only when the stream
is a terminal and neither ``CI`` nor ``PIPELINE_NO_PROGRESS`` is set in the environment (CI
services set ``CI``), and never for fewer than ``min_items`` items.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from typing import TextIO, TypeVar

T = TypeVar("T")
WIDTH = 30


def enabled(stream: TextIO) -> bool:
    """Whether a bar would be drawn on `stream`."""
    if os.environ.get("CI") or os.environ.get("PIPELINE_NO_PROGRESS"):
        return False
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def progress(items: Iterable[T], *, label: str, total: int | None = None,
             stream: TextIO | None = None, min_items: int = 2) -> Iterator[T]:
    """Yield `items`, drawing ``label [#####.....] k/n`` on `stream` (stderr) as they go."""
    stream = sys.stderr if stream is None else stream
    if total is None:
        items = list(items)
        total = len(items)
    if total < min_items or not enabled(stream):
        yield from items
        return
    try:
        for k, item in enumerate(items):
            filled = WIDTH * k // total
            stream.write(f"\r{label} [{'#' * filled}{'.' * (WIDTH - filled)}] {k}/{total}")
            stream.flush()
            yield item
        stream.write(f"\r{label} [{'#' * WIDTH}] {total}/{total}")
    finally:
        stream.write("\r" + " " * (len(label) + WIDTH + 2 * len(str(total)) + 5) + "\r")
        stream.flush()
