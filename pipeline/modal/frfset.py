"""An FRF set: the FRFs of one modal test on one frequency grid, checked, with each line's noise.

The models of :mod:`pipeline.modal` are written for a receptance: an accelerance is divided by
(j omega)^2 and a mobility by j omega on reading the set (their noise with them), as the
single-FRF estimators do; a ratio (V/V) is taken as receptance-like.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from pipeline.damping.chain import chain_of
from pipeline.damping.lines import line_noise
from pipeline.io.csv import CHAIN_SETTINGS
from pipeline.errors import InputError
from pipeline.records import Channel, FRFRecord, Geometry


@dataclass(frozen=True)
class FRFSet:
    """The FRFs of one test on common lines, receptance-like.

    Attributes
    ----------
    freq_hz : ndarray, shape (n_f,)
        The lines, Hz (no 0 Hz line).
    g : ndarray of complex, shape (n_frf, n_f)
        Each FRF, receptance-like: the record divided by (j omega)^order, SI.
    sigma : ndarray, shape (n_frf, n_f)
        Standard deviation of each line's noise per real component, in the unit of `g`.
    responses, references : tuple of Channel
        Each FRF's response and reference channel (node and direction where the file gives
        them).
    form : str
        The records' form as read (``"accelerance"``, ``"receptance"``...).
    unit : str
        The records' unit as read (``"m/s^2/N"``...).
    order : int
        The power of j omega divided out (2 accelerance, 1 mobility, 0 otherwise).
    sources : tuple of str
        Each FRF's file and dataset (``"file.uff#3"``).
    noise : tuple of str
        How each FRF's line noise was obtained.
    geometry : Geometry or None
        The test's nodes and lines, where a file of the set has them (UFF 15/2411, 82, 2412).
    settings : mapping of str to str
        How the set's first FRF was made (:data:`pipeline.io.csv.CHAIN_SETTINGS`).
    """

    freq_hz: np.ndarray
    g: np.ndarray
    sigma: np.ndarray
    responses: tuple[Channel, ...]
    references: tuple[Channel, ...]
    form: str
    unit: str
    order: int
    sources: tuple[str, ...]
    noise: tuple[str, ...]
    geometry: Geometry | None = None
    settings: Mapping[str, str] = field(default_factory=dict)

    @property
    def n_frf(self) -> int:
        return int(self.g.shape[0])

    def band(self, lo_hz: float, hi_hz: float) -> "FRFSet":
        """The lines with ``lo_hz <= f <= hi_hz``.

        Parameters
        ----------
        lo_hz, hi_hz : float
            The band, Hz.

        Returns
        -------
        FRFSet
            The set on those lines.

        Raises
        ------
        InputError
            A band with too few lines.
        """
        keep = (self.freq_hz >= lo_hz) & (self.freq_hz <= hi_hz)
        if np.count_nonzero(keep) < 8:
            raise InputError(f"band {lo_hz:g}..{hi_hz:g} Hz holds {np.count_nonzero(keep)} lines "
                             f"of the set ({self.freq_hz[0]:g}..{self.freq_hz[-1]:g} Hz); a "
                             "modal fit needs at least 8")
        idx = np.flatnonzero(keep)
        if idx[-1] - idx[0] + 1 == idx.size:  # a run of lines: views, not copies
            keep = slice(int(idx[0]), int(idx[-1]) + 1)
        return replace(self, freq_hz=self.freq_hz[keep], g=self.g[:, keep],
                       sigma=self.sigma[:, keep])

    def matrix(self) -> np.ndarray:
        """Where each FRF sits in the set's responses x references matrix (each in the order
        it first appears, by node, direction and name).

        Returns
        -------
        ndarray of int, shape (n_responses, n_references)
            The FRF of response i against reference j; -1 where the set does not hold it.
        """
        def key(c):
            return (c.node, c.direction, c.name)

        outs = list(dict.fromkeys(key(c) for c in self.responses))
        refs = list(dict.fromkeys(key(c) for c in self.references))
        at = np.full((len(outs), len(refs)), -1)
        for j, (o, a) in enumerate(zip(self.responses, self.references)):
            at[outs.index(key(o)), refs.index(key(a))] = j
        return at

    def rows(self, rows: slice) -> "FRFSet":
        """Some of the set's FRFs, with their channels, sources and noise.

        Parameters
        ----------
        rows : slice
            The FRFs.

        Returns
        -------
        FRFSet
            The set of those FRFs.
        """
        return replace(self, g=self.g[rows], sigma=self.sigma[rows],
                       responses=self.responses[rows], references=self.references[rows],
                       sources=self.sources[rows], noise=self.noise[rows])


def _where(rec: FRFRecord) -> str:
    return f"{rec.source}#{rec.dataset}" if rec.dataset else rec.source


def frf_set(records: Sequence[FRFRecord], geometry: Geometry | None = None) -> FRFSet:
    """Check `records` against each other and stack them as one set (with the test's
    `geometry`, where known).

    Parameters
    ----------
    records : sequence of FRFRecord
        The FRFs.
    geometry : Geometry, optional
        The test's geometry.

    Returns
    -------
    FRFSet
        The stacked set (lines, FRFs, line noise, channels).

    Raises
    ------
    InputError
        Fewer than two FRFs; lines, form or unit that differ between FRFs; the same response
        and reference twice.
    """
    if len(records) < 2:
        raise InputError(f"a modal analysis of an FRF set needs at least 2 FRFs, got "
                         f"{len(records)}; for one FRF use 'pipeline damping FILE --method fit'")
    first = records[0]
    base, _ = first.without_dc()
    seen: dict[tuple, str] = {}
    g, sigma, noise = [], [], []
    for rec in records:
        where = _where(rec)
        sub, _ = rec.without_dc()
        if sub.form != base.form or sub.unit != base.unit:
            raise InputError(f"mixed units in the set: {where} is {sub.form} ({sub.unit}), "
                             f"{_where(first)} is {base.form} ({base.unit})")
        if sub.freq_hz.shape != base.freq_hz.shape or not np.allclose(
                sub.freq_hz, base.freq_hz, rtol=1e-9, atol=0.0):
            raise InputError(f"different frequency lines in the set: {where} has "
                             f"{sub.freq_hz.size} lines {sub.freq_hz[0]:g}..{sub.freq_hz[-1]:g} "
                             f"Hz, {_where(first)} {base.freq_hz.size} lines "
                             f"{base.freq_hz[0]:g}..{base.freq_hz[-1]:g} Hz")
        key = (rec.response.node, rec.response.direction, rec.response.name,
               rec.reference.node, rec.reference.direction, rec.reference.name)
        if key in seen:
            raise InputError(f"{where} and {seen[key]} are the same response over the same "
                             f"reference ({rec.response.name} / {rec.reference.name}); a CSV "
                             "names its points with '# response_node: 3', '# response_direction: "
                             "+Z' (and reference_) lines")
        seen[key] = where
        # a window on random data: the variance follows the leakage's peak at each resonance
        chain = chain_of(sub)
        s, how = line_noise(sub, follow_leakage=chain is not None and not chain.impact)
        order = sub.motion_order or 0
        jw = (2j * np.pi * sub.freq_hz) ** order
        g.append(sub.h / jw)
        sigma.append(s / np.abs(jw))
        noise.append(how.removeprefix("parametric bootstrap; "))
    return FRFSet(np.asarray(base.freq_hz, dtype=float), np.asarray(g), np.asarray(sigma),
                  tuple(r.response for r in records), tuple(r.reference for r in records),
                  base.form, base.unit, base.motion_order or 0,
                  tuple(_where(r) for r in records), tuple(noise), geometry,
                  {k: base.settings[k] for k in CHAIN_SETTINGS + ("averages",)
                   if k in base.settings})


def read_set(paths: Sequence[str]) -> FRFSet:
    """Every FRF of the files `paths` (UFF, CSV, ...) as one set, in file and dataset order,
    with the test's geometry where a UFF file holds one (:func:`pipeline.io.geometry.read`;
    a file may hold the geometry alone, as test systems export it).

    Parameters
    ----------
    paths : sequence of str
        The files.

    Returns
    -------
    FRFSet
        The set.

    Raises
    ------
    InputError
        A file that holds neither an FRF nor a geometry (naming what it holds), geometries of
        two files that place a node differently, and what :func:`frf_set` refuses.

    Examples
    --------
    >>> from pipeline import read_set
    >>> fs = read_set(["raw/6.3/roving_mode4.uff"])
    >>> print(fs.n_frf, fs.form, fs.responses[0].name)
    12 accelerance ACC3 (node 3, +X)
    """
    from pipeline.io import geometry, read_entries

    records, geometries = [], []
    for path in paths:
        entries = read_entries(path)
        for e in entries:
            if e.kind == "unreadable":
                raise InputError(f"dataset {e.index}: {e.error}", path)
        frfs = [e.record for e in entries if e.kind == "frf"]
        g = geometry.read(path) if Path(path).suffix.lower() in geometry.SUFFIXES else None
        if not frfs and g is None:
            kinds = ", ".join(sorted({e.kind for e in entries})) or "nothing"
            raise InputError(f"holds no FRF and no geometry (it holds: {kinds})", path)
        records += frfs
        geometries += [g] if g is not None else []
    if not records:
        timed = any(e.kind == "time" for p in paths for e in read_entries(p))
        raise InputError(("holds" if len(paths) == 1 else "hold") + " no FRF (a geometry only"
                         + ("; their time records are for pipeline oma, an ambient test without "
                            "a measured force, or pipeline frf, with one)" if timed else ")"),
                         ", ".join(str(p) for p in paths))
    try:
        return frf_set(records, geometry.merge(geometries) if geometries else None)
    except InputError as err:  # the set's refusal names its files
        raise err.with_file(", ".join(str(p) for p in paths)) from None
