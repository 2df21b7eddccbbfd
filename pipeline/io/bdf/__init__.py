"""NASTRAN bulk-data decks (``.bdf``, ``.dat``, ``.nas``): the cards of a planar frame model.

Formats: small field (8-character fields), large field (a ``*`` after the card name, 16-character
fields, continuation lines starting with ``*``) and free field (comma separated), with explicit
(``+name``/``*name``) and implicit (blank first field) continuation lines. ``$`` starts a
comment. An executive and case-control section before ``BEGIN BULK`` is skipped except for the
``SPC = n`` and ``METHOD = n`` selections; ``ENDDATA`` ends the deck.

Cards read: GRID, CBAR, BAROR, PBAR, MAT1, CONM2, CORD2R, RBAR, SPC1, EIGR, PARAM. Any other card,
a card that names a missing one (a CBAR whose PBAR does not exist), a duplicated id, or a field
that is not of its type is an :class:`~pipeline.errors.InputError` naming the line and the card.

References
----------
MSC Nastran Quick Reference Guide, "Bulk Data Entries" (field layouts of the cards above).
"""

from __future__ import annotations

from pathlib import Path

from pipeline.errors import InputError
from pipeline.io import check_file
from pipeline.io.bdf.cards import CARDS, SUPPORTED, Tables
from pipeline.io.bdf.lines import cards_of
from pipeline.io.bdf.model import (Bar, BarProperty, Card, CoordSystem, Deck, EigenMethod, Grid,
                                   Material, PointMass, RigidBar, SpcSet)

__all__ = ["Bar", "BarProperty", "Card", "CoordSystem", "Deck", "EigenMethod", "Grid", "Material",
           "PointMass", "RigidBar", "SpcSet", "SUPPORTED", "cards_of", "read"]

#: Largest deck read, bytes.
MAX_DECK_BYTES = 64 * 1024 * 1024


def read(path: str | Path) -> Deck:
    """Read and cross-check a bulk-data deck.

    Parameters
    ----------
    path : str or Path
        The deck (``.bdf``, ``.dat``).

    Returns
    -------
    Deck
        Grids, bars, properties, materials, coordinate systems and case control, SI as the deck
        states them.

    Raises
    ------
    InputError
        For an unreadable file, an unsupported card, a malformed field, a duplicated id or a
        dangling reference, naming the line and the card.

    Examples
    --------
    >>> from pipeline import read_deck
    >>> deck = read_deck("raw/fe/yframe.bdf")
    >>> len(deck.grids), len(deck.bars)
    (33, 32)
    """
    path = Path(path)
    check_file(path, MAX_DECK_BYTES)
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        text = path.read_bytes().decode("latin-1")
    if "\x00" in text:
        raise InputError("not a text file (NUL bytes)", path)
    cards, case = cards_of(text, path)
    if not cards:
        raise InputError("holds no bulk-data cards", path)

    t = Tables(path=path)
    for c in cards:
        parse = CARDS.get(c.name)
        if parse is None:
            raise InputError(f"{c.where()}: card {c.name} is not supported (supported: "
                             f"{', '.join(SUPPORTED)})", path)
        parse(c, t, path)

    deck = Deck(str(path), t.grids, t.bars, t.props, t.mats, t.masses, t.coords, t.rbars,
                tuple(t.spcs), t.eigrs, t.params, t.orientation, t.default_pid, case)
    _check_references(deck, path)
    return deck


def _check_references(d: Deck, path: Path) -> None:
    def missing(line: int, what: str, kind: str, ref: int) -> InputError:
        return InputError(f"line {line}: {what} names {kind} {ref}, which the deck does not "
                          "define", path)

    for c in d.coords.values():
        if c.rid != 0 and c.rid not in d.coords:
            raise missing(c.line, f"CORD2R {c.id}", "coordinate system", c.rid)
    for g in d.grids.values():
        if g.cp != 0 and g.cp not in d.coords:
            raise missing(g.line, f"GRID {g.id}", "coordinate system (CP)", g.cp)
        if g.cd not in (0, -1):
            raise InputError(f"line {g.line}: GRID {g.id}: displacement coordinate system CD = "
                             f"{g.cd} is not supported (basic only)", path)
    for b in d.bars.values():
        pid = b.pid if b.pid != -1 else (d.bar_default_pid if d.bar_default_pid else b.id)
        if pid not in d.properties:
            raise missing(b.line, f"CBAR {b.id}", "PBAR", pid)
        for g in (b.ga, b.gb):
            if g not in d.grids:
                raise missing(b.line, f"CBAR {b.id}", "GRID", g)
        if b.ga == b.gb:
            raise InputError(f"line {b.line}: CBAR {b.id} connects grid {b.ga} to itself", path)
        if b.v is None and d.bar_orientation is None:
            raise InputError(f"line {b.line}: CBAR {b.id} has no orientation vector and the deck "
                             "has no BAROR", path)
    for p in d.properties.values():
        if p.mid not in d.materials:
            raise missing(p.line, f"PBAR {p.id}", "MAT1", p.mid)
    for m in d.masses.values():
        if m.grid not in d.grids:
            raise missing(m.line, f"CONM2 {m.id}", "GRID", m.grid)
    for r in d.rigid_bars.values():
        for g in (r.ga, r.gb):
            if g not in d.grids:
                raise missing(r.line, f"RBAR {r.id}", "GRID", g)
    for s in d.spcs:
        for g in s.grids:
            if g not in d.grids:
                raise missing(s.line, f"SPC1 {s.sid}", "GRID", g)
    if "SPC" in d.case_control and int(d.case_control["SPC"]) not in {s.sid for s in d.spcs}:
        raise InputError(f"case control SPC = {d.case_control['SPC']} names no SPC1 set", path)
    if "METHOD" in d.case_control and int(d.case_control["METHOD"]) not in d.eigrs:
        raise InputError(f"case control METHOD = {d.case_control['METHOD']} names no EIGR", path)
