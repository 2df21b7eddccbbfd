"""An analyzer channel, the FRF forms by response quantity, and what every record shares:
read-only arrays and settings, and pickling by its constructor's arguments."""

from __future__ import annotations

from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Mapping

import numpy as np

from pipeline.errors import InputError
from pipeline.units import SI_UNIT


#: Quantities that can be the response of a mechanical FRF, by time-derivative order.
MOTION_ORDER = {"displacement": 0, "velocity": 1, "acceleration": 2}

#: FRF forms named after the response over a force reference.
FORCE_FORMS = {"displacement": "receptance", "velocity": "mobility", "acceleration": "accelerance"}

#: The forms a user may state for an FRF whose file does not (``--form``): response and
#: reference quantities. A ratio is dimensionless (a film sensor over a drive voltage, V/V).
STATED_FORMS = {"receptance": ("displacement", "force"), "mobility": ("velocity", "force"),
                "accelerance": ("acceleration", "force"), "ratio": ("dimensionless",
                                                                     "dimensionless")}



@dataclass(frozen=True)
class Channel:
    """One analyzer channel.

    Parameters
    ----------
    name : str
        What the channel measured, e.g. ``"tip accelerometer"``.
    quantity : str
        A key of :data:`pipeline.units.SI_UNIT` (``"acceleration"``, ``"force"``, ``"voltage"``...).
    node, direction : int or None
        UFF node and direction code (1 = +X ... 6 = +Z rotation, 0 = scalar) where known.
    """

    name: str
    quantity: str
    node: int | None = None
    direction: int | None = None

    def __post_init__(self) -> None:
        if self.quantity not in SI_UNIT:
            raise InputError(f"{self.quantity=} is not a known quantity; known: {', '.join(SI_UNIT)}")

    @property
    def unit(self) -> str:
        """SI unit of the channel's values."""
        return SI_UNIT[self.quantity]


#: Direction codes as UFF numbers them (1 = +X ... 6 = +RZ; negative for minus, 0 scalar).
_AXES = {"x": 1, "y": 2, "z": 3, "rx": 4, "ry": 5, "rz": 6}


def direction_label(code) -> str:
    """A UFF direction code as labs write it, the inverse of :func:`direction_code`.

    Parameters
    ----------
    code : int
        1 to 6 for +X to +RZ, negative for minus, 0 for a scalar.

    Returns
    -------
    str
        ``"+X"`` ... ``"-RZ"``, ``"scalar"``; the code as written where it is none of these.

    Examples
    --------
    >>> direction_label(3), direction_label(-4), direction_label(0)
    ('+Z', '-RX', 'scalar')
    """
    names = {v: k.upper() for k, v in _AXES.items()}
    if code == 0:
        return "scalar"
    if isinstance(code, (int, float)) and abs(code) in names:
        return ("-" if code < 0 else "+") + names[abs(int(code))]
    return str(code)


def direction_code(text: str) -> int:
    """The UFF direction code of a direction as labs write it.

    Parameters
    ----------
    text : str
        ``"+Z"``, ``"-y"``, ``"Z+"``, ``"RX"``, ``"3"``, ``"-3"`` or ``"scalar"``.

    Returns
    -------
    int
        1 to 6 for +X to +RZ, negative for minus, 0 for a scalar.

    Raises
    ------
    InputError
        A direction that is none of these, naming it.

    Examples
    --------
    >>> direction_code("+Z"), direction_code("y-"), direction_code("-4")
    (3, -2, -4)
    """
    t = text.strip().lower().replace(" ", "")
    if t in ("0", "scalar", "none"):
        return 0
    sign = -1 if t.startswith("-") or t.endswith("-") else 1
    t = t.strip("+-")
    if t.isdigit() and 1 <= int(t) <= 6:
        return sign * int(t)
    if t in _AXES:
        return sign * _AXES[t]
    raise InputError(f"direction {text!r} is not one of +X, -Y, +Z, +RX ... (or 1 to 6, "
                     "negative for minus)")


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


def _mapping(m: Mapping[str, str] | None) -> Mapping[str, str]:
    return MappingProxyType(dict(m or {}))


def _reduce(record):
    """Pickle a record by its constructor's arguments (a read-only mapping as a plain dict; the
    constructor freezes its copies again), so that records travel to worker processes."""
    values = (getattr(record, f.name) for f in fields(record) if f.init)
    return type(record), tuple(dict(v) if isinstance(v, MappingProxyType) else v for v in values)
