"""Drawing the report's figures: a figure is described (:class:`_Plot`: the
:mod:`pipeline.plots` function and its arguments), drawn as an SVG (:func:`render`, on the
engine's workers) and kept in a cache below the build folder keyed on what it is drawn from
(:func:`_start`, :class:`Drawing`).

One format only: the Markdown report and the HTML page (which embeds them) show the same
vector files, and drawing is the report's costly part (a PNG beside each SVG, as the report
once had, took 1.6 x the drawing time of the SVG alone: Matplotlib lays out and draws a figure
again for every format)."""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline import plots
from pipeline.digest import code_digest
from pipeline.io.atomic import atomic_path


@dataclass(frozen=True)
class _Plot:
    """A figure to draw: the :mod:`pipeline.plots` function and its arguments. Drawing is the
    report's costly part, so the figures are described first and drawn side by side on the
    engine's workers (:func:`render`)."""

    function: str
    args: tuple
    kwargs: dict

    @classmethod
    def of(cls, function: str, *args, **kwargs) -> "_Plot":
        return cls(function, args, kwargs)


def render(plot: _Plot) -> bytes:
    """The SVG of `plot`, in the report's style (runs in a worker or in this process).

    Parameters
    ----------
    plot : _Plot
        A figure's description.

    Returns
    -------
    bytes
        The SVG file.
    """
    with plots.style():
        drawn = getattr(plots, plot.function)(*plot.args, **plot.kwargs)
        # an animated figure is its SVG already (:func:`pipeline.plots.animated_shapes`)
        return drawn if isinstance(drawn, bytes) else plots.to_bytes(drawn, "svg")


#: Below the build folder: each figure drawn, by the digest of what it is drawn from.
FIGURE_CACHE = ".figures"


def _feed(h, obj) -> None:
    """Feed `obj` (a figure's arguments: arrays, records, results, numbers, text) to the hash
    `h`, type and content; a type it does not know is an error, never a guessed key."""
    if isinstance(obj, np.ndarray):
        h.update(f"A{obj.dtype.str}{obj.shape}".encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(f"D{type(obj).__qualname__}".encode())
        for f in dataclasses.fields(obj):
            _feed(h, f.name)
            _feed(h, getattr(obj, f.name))
    elif isinstance(obj, Mapping):
        h.update(f"M{len(obj)}".encode())
        for k, v in obj.items():
            _feed(h, k)
            _feed(h, v)
    elif isinstance(obj, (list, tuple)):
        h.update(f"L{len(obj)}".encode())
        for v in obj:
            _feed(h, v)
    elif obj is None or isinstance(obj, (str, bool, int, float, complex, np.generic)):
        h.update(f"S{type(obj).__name__}:{obj!r};".encode())
    else:
        raise TypeError(f"a figure argument of type {type(obj).__name__} has no cache key")


@dataclass
class Drawing:
    """Figures being drawn (:func:`_start`); :meth:`files` waits for them. The campaign starts
    the report's before it builds the tables, so that the workers draw while the client builds
    them."""

    keys: list[str]
    cache: Path
    _files: list
    _todo: list[int]
    _drawing: object  # an iterator over the drawn SVGs of the figures at `_todo`

    def files(self) -> list[bytes]:
        """The SVG of every figure, in order, each drawn one kept in the cache; entries no
        figure uses any more are removed from it.

        Returns
        -------
        list of bytes
            The SVG file per figure.
        """
        for i, svg in zip(self._todo, self._drawing):
            self._files[i] = svg
            with atomic_path(self.cache / _cached_name(self.keys[i], svg)) as tmp:
                tmp.write_bytes(svg)
        self._todo = []
        close = getattr(self._drawing, "close", None)
        if close is not None:  # an executor's map ends now, while its executor is alive (a
            close()  # Dask client's, collected after the client closed: "IOLoop is closed")
        if self.cache.is_dir():
            wanted = {_cached_name(k, f) for k, f in zip(self.keys, self._files)}
            for old in self.cache.iterdir():  # (a .png: the cache of a version that drew both)
                if old.suffix in (".png", ".svg") and old.name not in wanted:
                    old.unlink()
        return self._files


def _cached_name(key: str, svg: bytes) -> str:
    """A cached figure's file name: its key and the SHA-256 of its SVG (checked on reading)."""
    return f"{key}.{hashlib.sha256(svg).hexdigest()[:16]}.svg"


def _cached(cache: Path, key: str) -> bytes | None:
    """The SVG cached under `key`, None where there is none or its bytes are not those it was
    written with (garbage in the cache is drawn again, never shown)."""
    for path in cache.glob(f"{key}.*.svg"):
        svg = path.read_bytes()
        if path.name == _cached_name(key, svg):
            return svg
    return None


def _start(described: list[_Plot], cache: Path, executor=None) -> Drawing:
    """Start drawing the figures `described` (on `executor` where given): each is taken from
    `cache` where the same function drew it from the same arguments with the same code (a
    campaign whose one recording changed changes one figure), drawn otherwise."""
    code = code_digest().encode()
    keys = []
    for p in described:
        h = hashlib.sha256(code)
        _feed(h, (p.function, p.args, p.kwargs))
        keys.append(h.hexdigest()[:32])
    files = [_cached(cache, key) for key in keys]
    todo = [i for i, f in enumerate(files) if f is None]
    plots_todo = [described[i] for i in todo]
    drawing = (executor.map(render, plots_todo) if executor is not None and len(todo) > 1 else
               map(render, plots_todo))
    return Drawing(keys, cache, files, todo, drawing)


