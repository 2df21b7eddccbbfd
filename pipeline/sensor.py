"""Distributed PVF2 sensor and actuator constants of Chapter 2 (Eqs. 2-2, 2-9, 2-13).

All inputs and outputs in SI units.

References
----------
J. E. Bailey, S.M. thesis, MIT, 1988, Section 2.1; equations re-typed in
``shared/reference/equations.md`` with the implementation notes used here.
"""

from __future__ import annotations

import numpy as np

from pipeline.errors import InputError


def _positive(**values: float) -> None:
    for name, v in values.items():
        if not (v > 0):
            raise InputError(f"{name}={v} must be positive")


def neutral_axis_m(e_b_pa: float, h_b_m: float, e_f_pa: float, h_f_m: float) -> float:
    """First term of Eq. (2-2): the height of the composite neutral axis above the beam's face.

    .. math:: \\frac{E_b h_b^2 + E_f h_f^2 + 2E_f h_b h_f}{2 (E_b h_b + E_f h_f)}

    This is the D the printed Tables 4-1, 4-2 and 5-2 use (190.64 um for h_b = 0.381 mm); their Q0
    values need it.

    Parameters
    ----------
    e_b_pa, e_f_pa : float
        Young's moduli of beam and film, Pa.
    h_b_m, h_f_m : float
        Their thicknesses, m.

    Returns
    -------
    float
        The height, m.
    """
    _positive(e_b_pa=e_b_pa, h_b_m=h_b_m, e_f_pa=e_f_pa, h_f_m=h_f_m)
    return (e_b_pa * h_b_m ** 2 + e_f_pa * h_f_m ** 2 + 2 * e_f_pa * h_b_m * h_f_m) / (
        2 * (e_b_pa * h_b_m + e_f_pa * h_f_m))


def sensor_distance_m(e_b_pa: float, h_b_m: float, e_f_pa: float, h_f_m: float) -> float:
    """Eq. (2-2) in full: the first term plus h_f / 2 (204.64 um for h_b = 0.381 mm).

    Parameters
    ----------
    e_b_pa, e_f_pa : float
        Young's moduli of beam and film, Pa.
    h_b_m, h_f_m : float
        Their thicknesses, m.

    Returns
    -------
    float
        D, m.
    """
    return neutral_axis_m(e_b_pa, h_b_m, e_f_pa, h_f_m) + h_f_m / 2


def charge_constant_c(b0_m: float, k31: float, d_m: float, g31_m2_c: float) -> float:
    """Eq. (2-9): Q0 = b0 k31^2 D / g31, C.

    Parameters
    ----------
    b0_m : float
        Film width, m.
    k31 : float
        Electromechanical coupling.
    d_m : float
        Distance D of Eq. (2-2), m.
    g31_m2_c : float
        Piezoelectric constant g31, m^2/C.

    Returns
    -------
    float
        Q0, C.
    """
    _positive(b0_m=b0_m, k31=k31, d_m=d_m, g31_m2_c=g31_m2_c)
    return b0_m * k31 ** 2 * d_m / g31_m2_c


def moment_constant_n_m_v(d31_m_v: float, e_b_pa: float, h_b_m: float, e_f_pa: float,
                          h_f_m: float, b0_m: float, lever: str = "hb+hf") -> float:
    """Magnitude of the actuator moment constant m of Eq. (2-13), N m/V.

    .. math:: |m| = d_{31} (h_b + h_f) \\frac{E_b E_f h_b b_0}{2 (E_b h_b + E_f h_f)}

    ``lever="hb"`` replaces (h_b + h_f) by h_b: the reading that gives Section 6.2's
    1.11e-7 N m/V (the equation as printed gives 1.194e-7 with Table 5-2).

    Parameters
    ----------
    d31_m_v : float
        Piezoelectric constant d31, m/V.
    e_b_pa, e_f_pa : float
        Young's moduli, Pa.
    h_b_m, h_f_m : float
        Thicknesses, m.
    b0_m : float
        Film width, m.
    lever : {"hb+hf", "hb"}
        The lever arm (see above).

    Returns
    -------
    float
        |m|, N m/V.
    """
    _positive(d31_m_v=d31_m_v, e_b_pa=e_b_pa, h_b_m=h_b_m, e_f_pa=e_f_pa, h_f_m=h_f_m, b0_m=b0_m)
    if lever not in ("hb+hf", "hb"):
        raise InputError(f"{lever=} is not 'hb+hf' or 'hb'")
    arm = h_b_m + h_f_m if lever == "hb+hf" else h_b_m
    return d31_m_v * arm * e_b_pa * e_f_pa * h_b_m * b0_m / (2 * (e_b_pa * h_b_m + e_f_pa * h_f_m))


#: Keys of a sensor parameter file (PARAMS.toml), SI units: the sensor-model inputs.
PARAM_KEYS = ("E_b", "E_f", "h_b", "h_f", "b_0", "L", "C_f", "R_b", "G_a", "g31", "k31_nominal")


def load_params(path) -> dict:
    """A sensor parameter file: ``sensor`` ("uniform" or "linear") and :data:`PARAM_KEYS` (SI,
    positive), each a number or ``{value = ..., source = "..."}``; optional ``rho_b``, ``rho_f``
    and ``R_f``.

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Returns
    -------
    dict
        ``sensor`` and the parameters, SI floats.

    Raises
    ------
    InputError
        Naming the missing or non-physical key.

    Examples
    --------
    >>> from pipeline import load_params
    >>> load_params("raw/4/uniform_sensor.toml")["sensor"]
    'uniform'
    """
    from pipeline.io.toml import read_toml

    data = read_toml(path, "parameter file")
    sensor = data.get("sensor")
    if sensor not in ("uniform", "linear"):
        raise InputError(f"sensor = {sensor!r} must be 'uniform' or 'linear'", path)
    out: dict = {"sensor": sensor}
    for key in PARAM_KEYS + ("rho_b", "rho_f", "R_f"):
        entry = data.get(key)
        if entry is None:
            if key in PARAM_KEYS:
                raise InputError(f"missing key {key!r}", path)
            continue
        value = entry.get("value") if isinstance(entry, dict) else entry
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not value > 0:
            raise InputError(f"{key} = {value!r} must be a positive number (SI units)", path)
        out[key] = float(value)
    if out["k31_nominal"] >= 1:
        raise InputError(f"k31_nominal = {out['k31_nominal']} must be a fraction below 1 "
                         "(0.12 for 12 %)", path)
    return out


def charge_constant_for(params: dict, k31: float) -> float:
    """Q0 of Eq. (2-9) for coupling `k31`, with the first-term D of Eq. (2-2) as the printed
    tables use it.

    Parameters
    ----------
    params : dict
        Sensor parameters (:func:`load_params`).
    k31 : float
        Electromechanical coupling.

    Returns
    -------
    float
        Q0, C.
    """
    d = neutral_axis_m(params["E_b"], params["h_b"], params["E_f"], params["h_f"])
    return charge_constant_c(params["b_0"], k31, d, params["g31"])


def ratio_model(freq_hz, params: dict, k31: float):
    """Accelerometer over film sensor, Va / Vf, of Eq. (4-3) (uniform film, angular tip
    accelerometer, G_a in V/(rad/s^2)) or Eq. (4-6) (linearly varying film, linear tip
    accelerometer, G_a in V/(m/s^2), times L); complex, through the buffer's R_b C_f.

    .. math:: \\frac{V_a}{V_f} = -\\frac{G_a s}{Q_0}\\,\\frac{R_b C_f s + 1}{R_b}
              \\quad (\\times L \\text{ for Eq. 4-6})

    Parameters
    ----------
    freq_hz : array_like
        Lines, Hz.
    params : dict
        Sensor parameters (:func:`load_params`).
    k31 : float
        Electromechanical coupling.

    Returns
    -------
    ndarray of complex
        Va / Vf, V/V.
    """
    s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
    q0 = charge_constant_for(params, k31)
    h = -params["G_a"] * s / q0 * (params["R_b"] * params["C_f"] * s + 1) / params["R_b"]
    return h * params["L"] if params["sensor"] == "linear" else h
