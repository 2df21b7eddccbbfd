"""Radiative cross-coupling between PVF2 actuator and sensor films (Section 4.3).

With the actuator film driven at V, the buffered sensor film carries the structural signal and a
pickup of the actuator voltage itself. Both FRFs against the drive are measured; the
accelerometer's is free of the pickup, so the sensor model of Chapter 4 turns it into the
structural part of the film's, up to the scale k31^2:

.. math:: \\frac{V_f}{V} = k_{31}^2 K(\\omega) \\frac{V_a}{V} + c\\,P(\\omega), \\qquad
          K = \\left.\\frac{V_f}{V_a}\\right|_{k_{31}=1} = \\frac{1}{\\text{Eq. (4-3) or (4-6)}},
          \\quad P = \\frac{R_b C_f s}{R_b C_f s + 1}

with a complex coupling constant c through the buffer's high-pass (a capacitive path is flat
above the buffer corner). k31^2 (real) and c (complex) follow by weighted linear least squares
over the band's lines, each weighted by the inverse H1 variance of V_f/V from its coherence and
averages; 95 % intervals from the covariance scaled by the reduced chi-square (the radiative
pickup wanders between averages, so the lines' scatter, not the analyzer's noise alone, sets
them).

From the fit: the structural-to-coupled ratio per line, :math:`|k_{31}^2 K V_a/V| / |c P|`, and
the bands where it exceeds 0 dB; the film channel's non-coherent output (noise floor) at the drive
level, :math:`|H| V \\sqrt{(1-\\gamma^2)/\\gamma^2}`; the autospectra of both channels
(:math:`|H| V / \\gamma`, Fig. 4-10); and the minima of tip motion (local minima of
:math:`|V_a/V|`, at least 10 dB deep).

References
----------
J. E. Bailey, S.M. thesis, MIT, 1988, Section 4.3, Figs. 4-6 to 4-10; J. S. Bendat and A. G.
Piersol, *Random Data*, 4th ed., Sections 9.1-9.2 (H1 errors, non-coherent output).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.errors import InputError
from pipeline.inference import t_quantile
from pipeline.records import FRFRecord, plain
from pipeline.sensor import ratio_model

#: A tip-motion minimum must lie this far (dB) below the neighbouring maxima.
MINIMUM_DEPTH_DB = 10.0
#: Bands of structural dominance narrower than this many lines are not listed.
MIN_BAND_LINES = 3


@dataclass(frozen=True)
class CouplingResult:
    """Outcome of :func:`cross_coupling`; arrays on the band's lines."""

    freq_hz: np.ndarray
    coupling: complex
    coupling_db: float
    coupling_db_ci95: tuple[float, float]
    coupling_phase_deg: float
    k31: float
    k31_ci95: tuple[float, float]
    structural_to_coupled_db: np.ndarray
    dominant_bands_hz: tuple[tuple[float, float], ...]
    noise_floor_v: np.ndarray
    film_spectrum_v: np.ndarray
    accel_spectrum_v: np.ndarray
    tip_minima_hz: tuple[float, ...]
    chi2_reduced: float
    n_lines: int
    drive_v_rms: float

    def to_dict(self) -> dict:
        """The result as ``pipeline coupling`` writes it: the coupling and the k31 beside it,
        the bands and minima, and the line arrays under ``lines`` (JSON-ready; dB, deg, Hz,
        V).

        Returns
        -------
        dict
            The scalar results and ``lines`` (the arrays on the band's lines).
        """
        out = {k: plain(getattr(self, k)) for k in (
            "drive_v_rms", "coupling_db", "coupling_db_ci95", "coupling_phase_deg", "k31",
            "k31_ci95", "dominant_bands_hz", "tip_minima_hz", "chi2_reduced", "n_lines")}
        out["noise_floor_median_v"] = float(np.median(self.noise_floor_v))
        out["lines"] = {k: plain(getattr(self, k)) for k in (
            "freq_hz", "structural_to_coupled_db", "noise_floor_v", "film_spectrum_v",
            "accel_spectrum_v")}
        return out


def _check_pair(film: FRFRecord, accel: FRFRecord, band_hz):
    src = film.source or None
    ff, fa = film.freq_hz, accel.freq_hz
    if ff.size != fa.size or not np.allclose(ff, fa, rtol=1e-9, atol=1e-9):
        raise InputError(f"the film and accelerometer FRFs are not on the same lines ({ff.size} "
                         f"lines {ff[0]:g}..{ff[-1]:g} Hz and {fa.size} lines {fa[0]:g}.."
                         f"{fa[-1]:g} Hz)", src)
    lo, hi = band_hz
    if lo >= hi or hi < ff[0] or lo > ff[-1]:
        raise InputError(f"{band_hz=} lies outside the data {ff[0]:g}..{ff[-1]:g} Hz", src)
    f, a = film.band(lo, hi), accel.band(lo, hi)
    if f.freq_hz.size < 10:
        raise InputError(f"{band_hz=} holds {f.freq_hz.size} lines; at least 10 are needed", src)
    return f, a


def _bands(f: np.ndarray, above: np.ndarray) -> tuple[tuple[float, float], ...]:
    out, start = [], None
    for i, flag in enumerate(above):
        if flag and start is None:
            start = i
        if start is not None and (not flag or i == above.size - 1):
            stop = i if flag else i - 1
            if stop - start + 1 >= MIN_BAND_LINES:
                out.append((float(f[start]), float(f[stop])))
            start = None
    return tuple(out)


def _separated(f, hf, ha, w, params: dict):
    """The weighted least-squares separation Vf/V = k31^2 K Va/V + c P, its real unknowns
    alpha = k31^2, Re c and Im c (complex equations split into real rows): (K Va/V, P, the
    unknowns, their covariance scaled by the reduced chi-square, that chi-square, its degrees
    of freedom)."""
    s = 2j * np.pi * f
    k = 1.0 / ratio_model(f, params, 1.0)
    p = params["R_b"] * params["C_f"] * s / (params["R_b"] * params["C_f"] * s + 1)
    struct = k * ha
    cols = np.stack([struct, p, 1j * p], axis=1) * w[:, None]
    a = np.concatenate([cols.real, cols.imag])
    b = np.concatenate([(hf * w).real, (hf * w).imag])
    x, *_ = np.linalg.lstsq(a, b, rcond=None)
    resid = b - a @ x
    dof = b.size - 3
    chi2 = float(resid @ resid / dof)
    return struct, p, x, np.linalg.inv(a.T @ a) * chi2, chi2, dof


def _magnitude_interval_db(c: complex, cov_c, q: float) -> tuple[float, float]:
    """The 95 % interval of 20 log10 |c|, by the delta method on (Re c, Im c) (its lower end
    held at 1e-3 |c|)."""
    mag = abs(c)
    grad = np.array([c.real, c.imag]) / mag if mag > 0 else np.zeros(2)
    se_mag = float(np.sqrt(grad @ cov_c @ grad))
    lo_mag = max(mag - q * se_mag, mag * 1e-3)
    return (float(20 * np.log10(lo_mag)), float(20 * np.log10(mag + q * se_mag)))


def cross_coupling(film: FRFRecord, accel: FRFRecord, params: dict, *, drive_v_rms: float,
                   band_hz: tuple[float, float] | None = None) -> CouplingResult:
    """Separate structural and radiative parts of a film sensor's FRF against the actuator.

    Parameters
    ----------
    film, accel : FRFRecord
        V_f / V and V_a / V, H1 estimates against the actuator voltage, with coherence.
    params : dict
        Sensor parameters (:func:`pipeline.sensor.load_params`).
    drive_v_rms : float
        Actuator drive, V RMS (200 V in Section 4.3), for the noise floor and the spectra.
    band_hz : (float, float), optional
        Lines to use; all by default.

    Returns
    -------
    CouplingResult
        The coupling (dB re 1 V/V, deg) with its 95 % interval, k31 beside it, the bands where
        the structural signal dominates, and the spectra.

    Raises
    ------
    InputError
        If the two FRFs are not on the same lines, the film FRF has no coherence, or the drive
        level is not positive.

    Examples
    --------
    >>> from pipeline import cross_coupling, load_params, read_frf
    >>> film = read_frf("raw/4/actuator_drive.uff", 3)  # Vf / V
    >>> accel = read_frf("raw/4/actuator_drive.uff", 1)  # Va / V
    >>> res = cross_coupling(film, accel, load_params("raw/4/linear_sensor.toml"),
    ...                      drive_v_rms=200.0, band_hz=(7.0, 120.0))
    >>> print(f"{res.coupling_db:.0f} dB re 1 V/V, k31 = {100 * res.k31:.2f} %")
    -118 dB re 1 V/V, k31 = 6.00 %
    """
    src = film.source or None
    if not drive_v_rms > 0:
        raise InputError(f"{drive_v_rms=} must be a positive RMS voltage", src)
    band = band_hz or (float(film.freq_hz[0]), float(film.freq_hz[-1]))
    fr, ac = _check_pair(film, accel, band)
    if fr.coherence is None or ac.coherence is None:
        raise InputError("the film and accelerometer FRFs need their coherence", src)
    f = fr.freq_hz
    hf, ha = np.asarray(fr.h), np.asarray(ac.h)
    g2 = np.clip(fr.coherence, 1e-6, 1 - 1e-9)
    n_avg = fr.n_averages or 1
    var = np.abs(hf) ** 2 * (1 - g2) / (2 * n_avg * g2)  # H1 variance (Bendat & Piersol 9.90)
    w = 1.0 / np.sqrt(var + 1e-30 * np.max(np.abs(hf)) ** 2)
    struct, p, x, cov, chi2, dof = _separated(f, hf, ha, w, params)
    q = float(t_quantile(0.975, dof))
    alpha, c = float(x[0]), complex(x[1], x[2])
    if not alpha > 0:
        raise InputError(f"the structural scale k31^2 = {alpha:.3g} is not positive: the film "
                         "signal does not follow the accelerometer anywhere in the band", src)
    se_alpha = float(np.sqrt(cov[0, 0]))
    k31 = float(np.sqrt(alpha))
    k31_ci = (float(np.sqrt(max(alpha - q * se_alpha, 0.0))), float(np.sqrt(alpha + q * se_alpha)))
    mag = abs(c)
    ci_db = _magnitude_interval_db(c, cov[1:, 1:], q)
    scr = 20 * np.log10(np.abs(alpha * struct) / np.maximum(np.abs(c * p), 1e-300))
    accel_db = 20 * np.log10(np.abs(ha))
    from scipy.signal import find_peaks  # lazily: scipy.signal's import is heavy

    peaks, _ = find_peaks(-accel_db, prominence=MINIMUM_DEPTH_DB)
    return CouplingResult(
        freq_hz=f, coupling=c, coupling_db=float(20 * np.log10(mag)), coupling_db_ci95=ci_db,
        coupling_phase_deg=float(np.angle(c, deg=True)), k31=k31, k31_ci95=k31_ci,
        structural_to_coupled_db=scr, dominant_bands_hz=_bands(f, scr > 0.0),
        noise_floor_v=np.abs(hf) * drive_v_rms * np.sqrt((1 - g2) / g2),
        film_spectrum_v=np.abs(hf) * drive_v_rms / np.sqrt(g2),
        accel_spectrum_v=np.abs(ha) * drive_v_rms / np.sqrt(np.clip(ac.coherence, 1e-6, 1.0)),
        tip_minima_hz=tuple(float(v) for v in f[peaks]), chi2_reduced=chi2, n_lines=int(f.size),
        drive_v_rms=float(drive_v_rms))
