"""What a text table's header cell names: its role (frequency, time, real part, phase in
degrees, coherence, ...), its unit in brackets, and the factor of a kHz frequency column.

Matched liberally, as analyzers and spreadsheets write them (``Frequency [Hz]``,
``Amplitude [dB]``, ``Phase (deg)``, ``gamma2``, ``Re H``); see :mod:`pipeline.io.csv`.
"""

from __future__ import annotations

import re

#: Column roles by header name (lower case, unit removed, spaces and dashes as underscores).
_ROLES = [
    ("freq", re.compile(r"(f|freq|frequency|frequencies|frequenz|fréquence|frecuencia|hz|f_hz|"
                        r"freq_hz|frequency_hz|x_value)")),
    ("time", re.compile(r"(t|time|zeit|temps|tiempo|time_s|t_s|x_value)")),
    # the real and imaginary parts as analyzers and spreadsheets spell them: Real Part,
    # H1_real, Re(H), German Realteil / Imaginärteil
    ("re", re.compile(r"(re|real|real_?part|re_?part|realteil|partie_réelle|parte_real|"
                      r"(h\d?|frf)_?(re|real)|(re|real)_?(h\d?|frf))")),
    ("im", re.compile(r"(im|imag|imaginary|imag_?part|imaginary_?part|im_?part|imaginärteil|"
                      r"imaginaerteil|partie_imaginaire|parte_imaginaria|"
                      r"(h\d?|frf)_?(im|imag|imaginary)|(im|imag|imaginary)_?(h\d?|frf))")),
    ("mag", re.compile(r"(mag|magnitude|amp|ampl|amplitude|betrag|abs|\|h\||h_?mag|modulus|mod)")),
    ("mag_db", re.compile(r"(mag|magnitude|amp|ampl|amplitude|level|h)_?db|db")),
    ("phase", re.compile(r"(phase|ph|arg|angle|h_?phase)")),
    ("phase_deg", re.compile(r"(phase|ph|arg|angle)_?deg")),
    ("phase_rad", re.compile(r"(phase|ph|arg|angle)_?rad")),
    ("coherence", re.compile(r"(coherence|coh|gamma2|gamma_?\^?2|γ²|γ\^2|γ2)")),
    ("complex", re.compile(r"(h|h1|h2|frf|value|complex|h_?complex)")),
]


def name_and_unit(column: str) -> tuple[str, str | None]:
    """A header cell's name and the unit in its brackets (``Frequency [Hz]``, ``a (g)``).

    Parameters
    ----------
    column : str
        A header cell.

    Returns
    -------
    name : str
        The cell without its bracketed unit.
    unit : str or None
        The unit as written, None without brackets.
    """
    m = re.fullmatch(r"\s*(.*?)\s*[\[(](.*)[\])]\s*", column)
    if m and m.group(1) and m.group(2).strip():
        return m.group(1), m.group(2).strip()
    return column.strip(), None


def column_key(name: str) -> str:
    """A column `name` as the roles match it: lower case, blanks and dashes as underscores.

    Parameters
    ----------
    name : str
        A header cell's name (its unit removed).

    Returns
    -------
    str
        The key (``"Phase deg"`` gives ``"phase_deg"``).
    """
    return re.sub(r"[\s\-]+", "_", name.strip().lower())


def column_role(column: str) -> str | None:
    """What a header cell names: ``freq``, ``time``, ``re``, ``im``, ``mag``, ``mag_db``,
    ``phase``, ``phase_deg``, ``phase_rad``, ``coherence`` or ``complex``.

    Parameters
    ----------
    column : str
        A header cell, with or without its unit (``Amplitude [dB]`` is ``mag_db``).

    Returns
    -------
    str or None
        The role, None for a name no role matches (a time record's channel).
    """
    name, unit = name_and_unit(column)
    key = column_key(name)
    if unit is not None:
        u = unit.strip().lower()
        if u == "db":
            key = f"{key}_db" if not key.endswith("db") else key
        elif u in ("deg", "°", "degree", "degrees") and key.startswith(("phase", "ph", "arg",
                                                                         "angle")):
            key = "phase_deg"
        elif u == "rad" and key.startswith(("phase", "ph", "arg", "angle")):
            key = "phase_rad"
    for role, pattern in _ROLES:
        if pattern.fullmatch(key):
            return role
    return None


def frequency_scale(column: str) -> float:
    """The factor to Hz of a frequency column (1e3 for kHz, by unit or name).

    Parameters
    ----------
    column : str
        The frequency column's header cell.

    Returns
    -------
    float
        1.0 or 1e3.
    """
    name, unit = name_and_unit(column)
    if unit is not None and unit.strip().lower() == "khz":
        return 1e3
    if column_key(name) in ("khz", "f_khz", "freq_khz"):
        return 1e3
    return 1.0
