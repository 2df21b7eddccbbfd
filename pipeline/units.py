"""Physical quantities and the units the readers accept, with their factors to SI.

Readers calibrate to SI on the way in (:func:`scale_to_si`); everything downstream holds SI values and
the SI unit symbol of :data:`SI_UNIT`.
"""

from __future__ import annotations

from pipeline.errors import InputError

#: The quantities a channel can carry, with the SI unit the pipeline stores.
SI_UNIT: dict[str, str] = {
    "displacement": "m",
    "velocity": "m/s",
    "acceleration": "m/s^2",
    "force": "N",
    "voltage": "V",
    "rotation": "rad",
    "time": "s",
    "frequency": "Hz",
    "dimensionless": "1",
}

_G0 = 9.80665  # standard gravity, m/s^2 (exact by definition)
_INCH = 0.0254  # m (exact)
_LBF = 4.4482216152605  # N (exact by definition of the pound-force)

#: Accepted unit spellings per quantity: label -> factor to the SI unit of that quantity.
_UNITS: dict[str, dict[str, float]] = {
    "displacement": {"m": 1.0, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "μm": 1e-6, "in": _INCH},
    "velocity": {"m/s": 1.0, "mm/s": 1e-3, "in/s": _INCH},
    "acceleration": {
        "m/s^2": 1.0, "m/s2": 1.0, "m/s**2": 1.0, "m/s²": 1.0, "m/sec^2": 1.0,
        "mm/s^2": 1e-3, "mm/s2": 1e-3, "g": _G0, "in/s^2": _INCH, "in/s2": _INCH,
    },
    "force": {"N": 1.0, "kN": 1e3, "lbf": _LBF},
    "voltage": {"V": 1.0, "mV": 1e-3, "uV": 1e-6, "µV": 1e-6, "kV": 1e3},
    "rotation": {"rad": 1.0, "deg": 3.141592653589793 / 180.0},
    "time": {"s": 1.0, "sec": 1.0, "ms": 1e-3},
    "frequency": {"Hz": 1.0},
    "dimensionless": {"1": 1.0, "": 1.0, "NONE": 1.0},
}
# Case matters for SI prefixes of lengths (mm vs Mm is moot here) but not for N, V, Hz.
_CASE_FOLDED = {"force", "voltage", "frequency", "dimensionless"}


def _normalise(label: str) -> str:
    return label.strip().replace(" ", "")


def known_units(quantity: str) -> list[str]:
    """The unit labels accepted for `quantity`, for error messages."""
    return sorted(u for u in _UNITS[quantity] if u)


def _lookup(quantity: str, key: str) -> float | None:
    table = _UNITS[quantity]
    if quantity in _CASE_FOLDED:
        folded = {k.lower(): v for k, v in table.items()}
        return folded.get(key.lower())
    return table.get(key)


def scale_to_si(label: str, quantity: str) -> float:
    """Factor that converts a value in unit `label` of `quantity` to SI.

    Raises
    ------
    InputError
        If `quantity` is unknown or `label` is not a unit of it.
    """
    if quantity not in _UNITS:
        raise InputError(f"unknown quantity {quantity!r}; known: {', '.join(sorted(_UNITS))}")
    factor = _lookup(quantity, _normalise(label))
    if factor is None:
        raise InputError(
            f"unit {label!r} is not a unit of {quantity}; known: {', '.join(known_units(quantity))}"
        )
    return factor


def quantity_of_unit(label: str) -> str:
    """The quantity a unit label belongs to (for files that name units but not quantities).

    Raises
    ------
    InputError
        If the label is unknown or ambiguous.
    """
    key = _normalise(label)
    if key.lower() in ("1", "", "none"):
        return "dimensionless"
    hits = [q for q in _UNITS if q != "dimensionless" and _lookup(q, key) is not None]
    if len(hits) != 1:
        every = sorted({u for q in _UNITS for u in known_units(q)})
        raise InputError(f"unknown unit {label!r}; known: {', '.join(every)}")
    return hits[0]
