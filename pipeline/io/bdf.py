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

import re
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.errors import InputError

#: Largest deck read, bytes.
MAX_DECK_BYTES = 64 * 1024 * 1024


@dataclass(frozen=True)
class Card:
    """One bulk-data entry: its name, data fields 2, 3, ... (as text) and first line number."""

    name: str
    fields: tuple[str, ...]
    line: int

    def where(self) -> str:
        ident = self.fields[0].strip() if self.fields and self.fields[0].strip() else ""
        return f"line {self.line}: {self.name}{' ' + ident if ident else ''}"


@dataclass(frozen=True)
class Grid:
    id: int
    cp: int
    x: tuple[float, float, float]
    cd: int
    ps: str
    line: int


@dataclass(frozen=True)
class Bar:
    id: int
    pid: int
    ga: int
    gb: int
    v: tuple[float, float, float] | None
    line: int


@dataclass(frozen=True)
class BarProperty:
    id: int
    mid: int
    a_m2: float
    i1_m4: float
    i2_m4: float
    j_m4: float
    nsm_kg_m: float
    line: int


@dataclass(frozen=True)
class Material:
    id: int
    e_pa: float
    g_pa: float | None
    nu: float | None
    rho_kg_m3: float
    line: int


@dataclass(frozen=True)
class PointMass:
    id: int
    grid: int
    cid: int
    m_kg: float
    offset_m: tuple[float, float, float]
    i33_kg_m2: float
    line: int


@dataclass(frozen=True)
class CoordSystem:
    id: int
    rid: int
    a: tuple[float, float, float]
    b: tuple[float, float, float]
    c: tuple[float, float, float]
    line: int


@dataclass(frozen=True)
class RigidBar:
    id: int
    ga: int
    gb: int
    cna: str
    cnb: str
    cma: str
    cmb: str
    line: int


@dataclass(frozen=True)
class SpcSet:
    sid: int
    components: str
    grids: tuple[int, ...]
    line: int


@dataclass(frozen=True)
class EigenMethod:
    sid: int
    method: str
    nd: int | None
    norm: str
    line: int


@dataclass(frozen=True)
class Deck:
    """A parsed, cross-checked bulk-data deck."""

    source: str
    grids: dict[int, Grid]
    bars: dict[int, Bar]
    properties: dict[int, BarProperty]
    materials: dict[int, Material]
    masses: dict[int, PointMass]
    coords: dict[int, CoordSystem]
    rigid_bars: dict[int, RigidBar]
    spcs: tuple[SpcSet, ...]
    eigrs: dict[int, EigenMethod]
    params: dict[str, str]
    bar_orientation: tuple[float, float, float] | None
    bar_default_pid: int | None
    case_control: dict[str, str] = field(default_factory=dict)


# --- lines to cards ------------------------------------------------------------------------------

_REAL = re.compile(r"^([+-]?(\d+\.?\d*|\.\d+))([eEdD]?)([+-]?\d+)?$")


def _fixed(line: str, large: bool) -> tuple[str, list[str], str]:
    """Field 1, the data fields and field 10 of a fixed-format line."""
    line = line.expandtabs(8).ljust(80)[:80]
    if large:
        return line[:8], [line[8 + 16 * i: 24 + 16 * i] for i in range(4)], line[72:80]
    return line[:8], [line[8 * i: 8 * i + 8] for i in range(1, 9)], line[72:80]


def _split_sections(text: str, path: Path) -> tuple[list[tuple[int, str]], dict[str, str]]:
    lines = text.splitlines()
    begin = None
    for i, line in enumerate(lines):
        if re.match(r"^\s*BEGIN\s+(BULK|SUPER)", line.split("$", 1)[0], re.IGNORECASE):
            begin = i
            break
    case: dict[str, str] = {}
    if begin is not None:
        for line in lines[:begin]:
            m = re.match(r"^\s*(SPC|METHOD)\s*=\s*(\d+)\s*$", line.split("$", 1)[0], re.IGNORECASE)
            if m:
                case[m.group(1).upper()] = m.group(2)
    start = 0 if begin is None else begin + 1
    bulk = []
    for i in range(start, len(lines)):
        body = lines[i].rstrip("\r\n")
        if body.lstrip().upper().startswith("ENDDATA"):
            return bulk, case
        bulk.append((i + 1, body))
    return bulk, case


def cards_of(text: str, path: Path) -> tuple[list[Card], dict[str, str]]:
    """The bulk-data cards of a deck's text, continuations joined, with the case control."""
    bulk, case = _split_sections(text, path)
    cards: list[Card] = []
    current: list | None = None  # [name, fields, line, pending continuation label]
    for lineno, raw in bulk:
        content = raw.split("$", 1)[0]
        if not content.strip():
            continue
        if "," in content:
            parts = [p.strip() for p in content.split(",")]
            head, data, cont = parts[0], parts[1:], ""
            width = 4 if (head.endswith("*") or head.startswith("*")) else 8
            if len(data) > width + 1:
                raise InputError(f"line {lineno}: {len(data)} free fields after {head!r}; a line "
                                 f"holds {width} and a continuation marker", path)
            cont = data[width] if len(data) > width else ""
            data = (data[:width] + [""] * width)[:width]
        else:
            first = content[:8].strip()
            large = first.endswith("*") or first.startswith("*")
            head, data, cont = _fixed(content, large)
            head = head.strip()
            cont = cont.strip()
        is_continuation = head == "" or head[0] in "+*"
        if is_continuation:
            if current is None:
                raise InputError(f"line {lineno}: continuation line {head!r} has no parent card",
                                 path)
            label = head.lstrip("+*")
            if current[3] and label and label != current[3].lstrip("+*"):
                raise InputError(f"line {lineno}: continuation {head!r} does not match "
                                 f"{current[3]!r} of {current[0]} at line {current[2]}", path)
            current[1].extend(data)
            current[3] = cont
            continue
        if current is not None:
            cards.append(Card(current[0], tuple(current[1]), current[2]))
        name = head.rstrip("*").upper()
        if not re.fullmatch(r"[A-Z][A-Z0-9]*", name):
            raise InputError(f"line {lineno}: {head!r} is not a bulk-data card name", path)
        current = [name, list(data), lineno, cont]
    if current is not None:
        cards.append(Card(current[0], tuple(current[1]), current[2]))
    return cards, case


# --- fields --------------------------------------------------------------------------------------

def _field(card: Card, k: int) -> str:
    """Field k of the card (2 = first data field), stripped; '' if absent."""
    i = k - 2
    return card.fields[i].strip() if i < len(card.fields) else ""


def _int(card: Card, k: int, name: str, path: Path, default: int | None = None,
         required: bool = True) -> int | None:
    text = _field(card, k)
    if not text:
        if required and default is None:
            raise InputError(f"{card.where()}: field {k} ({name}) is blank", path)
        return default
    if not re.fullmatch(r"[+-]?\d+", text):
        raise InputError(f"{card.where()}: field {k} ({name}) = {text!r} is not an integer", path)
    return int(text)


def _real(card: Card, k: int, name: str, path: Path, default: float | None = None,
          required: bool = True) -> float | None:
    text = _field(card, k)
    if not text:
        if required and default is None:
            raise InputError(f"{card.where()}: field {k} ({name}) is blank", path)
        return default
    m = _REAL.match(text)
    if not m:
        raise InputError(f"{card.where()}: field {k} ({name}) = {text!r} is not a real number",
                         path)
    mantissa, _, marker, exponent = m.groups()
    if exponent is not None and not marker and exponent[0] not in "+-":
        raise InputError(f"{card.where()}: field {k} ({name}) = {text!r} is not a real number",
                         path)
    return float(f"{mantissa}e{exponent}" if exponent else mantissa)  # exact decimal reading


def _components(card: Card, k: int, name: str, path: Path) -> str:
    text = _field(card, k)
    if text and not re.fullmatch(r"[1-6]+", text):
        raise InputError(f"{card.where()}: field {k} ({name}) = {text!r} is not a component "
                         "list (digits 1-6)", path)
    if len(set(text)) != len(text):
        raise InputError(f"{card.where()}: field {k} ({name}) = {text!r} repeats a component",
                         path)
    return text


def _blank_beyond(card: Card, k: int, path: Path, what: str) -> None:
    for j in range(k, len(card.fields) + 2):
        if _field(card, j):
            raise InputError(f"{card.where()}: field {j} = {_field(card, j)!r} ({what}) is not "
                             "supported", path)


SUPPORTED = ("GRID", "CBAR", "BAROR", "PBAR", "MAT1", "CONM2", "CORD2R", "RBAR", "SPC1", "EIGR",
             "PARAM")


def read(path: str | Path) -> Deck:
    """Read and cross-check a bulk-data deck.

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
    from pipeline.io import check_file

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

    grids, bars, props, mats, masses, coords, rbars, eigrs = {}, {}, {}, {}, {}, {}, {}, {}
    spcs, params = [], {}
    orientation, default_pid = None, None

    def unique(table: dict, key: int, card: Card):
        if key in table:
            raise InputError(f"{card.where()}: {card.name} {key} is defined twice (also line "
                             f"{table[key].line})", path)

    for c in cards:
        if c.name == "GRID":
            gid = _int(c, 2, "ID", path)
            unique(grids, gid, c)
            cd = _int(c, 7, "CD", path, 0)
            grids[gid] = Grid(gid, _int(c, 3, "CP", path, 0),
                              (_real(c, 4, "X1", path, 0.0), _real(c, 5, "X2", path, 0.0),
                               _real(c, 6, "X3", path, 0.0)), cd,
                              _components(c, 8, "PS", path), c.line)
            if _field(c, 9) not in ("", "0"):
                raise InputError(f"{c.where()}: superelement id (field 9) is not supported", path)
        elif c.name == "CBAR":
            eid = _int(c, 2, "EID", path)
            unique(bars, eid, c)
            x1 = _field(c, 6)
            if x1 and re.fullmatch(r"[+-]?\d+", x1):
                raise InputError(f"{c.where()}: an orientation grid G0 in field 6 is not "
                                 "supported; give the vector X1, X2, X3", path)
            v = None
            if x1 or _field(c, 7) or _field(c, 8):
                v = (_real(c, 6, "X1", path, 0.0), _real(c, 7, "X2", path, 0.0),
                     _real(c, 8, "X3", path, 0.0))
            _blank_beyond(c, 10, path, "pin flags and offsets")
            bars[eid] = Bar(eid, _int(c, 3, "PID", path, -1), _int(c, 4, "GA", path),
                            _int(c, 5, "GB", path), v, c.line)
        elif c.name == "BAROR":
            if orientation is not None:
                raise InputError(f"{c.where()}: a second BAROR", path)
            default_pid = _int(c, 3, "PID", path, None, required=False)
            if _field(c, 6) and re.fullmatch(r"[+-]?\d+", _field(c, 6)):
                raise InputError(f"{c.where()}: an orientation grid G0 is not supported", path)
            orientation = (_real(c, 6, "X1", path, 0.0), _real(c, 7, "X2", path, 0.0),
                           _real(c, 8, "X3", path, 0.0))
        elif c.name == "PBAR":
            pid = _int(c, 2, "PID", path)
            unique(props, pid, c)
            props[pid] = BarProperty(pid, _int(c, 3, "MID", path), _real(c, 4, "A", path),
                                     _real(c, 5, "I1", path, 0.0), _real(c, 6, "I2", path, 0.0),
                                     _real(c, 7, "J", path, 0.0), _real(c, 8, "NSM", path, 0.0),
                                     c.line)
            p = props[pid]
            if p.a_m2 <= 0 or p.i1_m4 < 0 or p.i2_m4 < 0:
                raise InputError(f"{c.where()}: A must be positive and I1, I2 non-negative", path)
        elif c.name == "MAT1":
            mid = _int(c, 2, "MID", path)
            unique(mats, mid, c)
            e = _real(c, 3, "E", path, None, required=False)
            if e is None or e <= 0:
                raise InputError(f"{c.where()}: Young's modulus E (field 3) must be given and "
                                 "positive", path)
            rho = _real(c, 6, "RHO", path, 0.0)
            if rho < 0:
                raise InputError(f"{c.where()}: density RHO = {rho} is negative", path)
            mats[mid] = Material(mid, e, _real(c, 4, "G", path, None, required=False),
                                 _real(c, 5, "NU", path, None, required=False), rho, c.line)
        elif c.name == "CONM2":
            eid = _int(c, 2, "EID", path)
            unique(masses, eid, c)
            m = _real(c, 5, "M", path, 0.0)
            if m < 0:
                raise InputError(f"{c.where()}: mass M = {m} is negative", path)
            masses[eid] = PointMass(eid, _int(c, 3, "G", path), _int(c, 4, "CID", path, 0), m,
                                    (_real(c, 6, "X1", path, 0.0), _real(c, 7, "X2", path, 0.0),
                                     _real(c, 8, "X3", path, 0.0)),
                                    _real(c, 15, "I33", path, 0.0), c.line)
        elif c.name == "CORD2R":
            cid = _int(c, 2, "CID", path)
            unique(coords, cid, c)
            vals = [_real(c, k, n, path) for k, n in zip(range(4, 10), ("A1", "A2", "A3", "B1",
                                                                        "B2", "B3"))]
            cvals = [_real(c, k, n, path) for k, n in zip(range(10, 13), ("C1", "C2", "C3"))]
            coords[cid] = CoordSystem(cid, _int(c, 3, "RID", path, 0), tuple(vals[:3]),
                                      tuple(vals[3:]), tuple(cvals), c.line)
        elif c.name == "RBAR":
            eid = _int(c, 2, "EID", path)
            unique(rbars, eid, c)
            rbars[eid] = RigidBar(eid, _int(c, 3, "GA", path), _int(c, 4, "GB", path),
                                  _components(c, 5, "CNA", path), _components(c, 6, "CNB", path),
                                  _components(c, 7, "CMA", path), _components(c, 8, "CMB", path),
                                  c.line)
        elif c.name == "SPC1":
            sid = _int(c, 2, "SID", path)
            comps = _components(c, 3, "C", path)
            gids = []
            rest = [f.strip() for f in c.fields[2:]]
            if len(rest) >= 3 and rest[1].upper() == "THRU":
                lo, hi = _int(c, 4, "G1", path), _int(c, 6, "G2", path)
                gids = list(range(lo, hi + 1))
            else:
                gids = [_int(c, k, f"G{k - 3}", path) for k in range(4, len(c.fields) + 2)
                        if _field(c, k)]
            if not comps or not gids:
                raise InputError(f"{c.where()}: needs components and at least one grid", path)
            spcs.append(SpcSet(sid, comps, tuple(gids), c.line))
        elif c.name == "EIGR":
            sid = _int(c, 2, "SID", path)
            unique(eigrs, sid, c)
            eigrs[sid] = EigenMethod(sid, _field(c, 3).upper() or "LAN",
                                     _int(c, 7, "ND", path, None, required=False),
                                     _field(c, 10).upper() or "MASS", c.line)
        elif c.name == "PARAM":
            params[_field(c, 2).upper()] = _field(c, 3)
        else:
            raise InputError(f"{c.where()}: card {c.name} is not supported (supported: "
                             f"{', '.join(SUPPORTED)})", path)

    deck = Deck(str(path), grids, bars, props, mats, masses, coords, rbars, tuple(spcs), eigrs,
                params, orientation, default_pid, case)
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
