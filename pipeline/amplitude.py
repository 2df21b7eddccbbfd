"""Peak-to-peak amplitude of a swept-sine time record (the actuator voltage of Table 5-1).

The record is band-passed to the sweep band (zero-phase Butterworth), its amplitude envelope
taken from the analytic signal (Hilbert transform), and the peak-to-peak value reported as twice
the largest envelope value. The envelope does not depend on where the samples fall on the wave,
so a few samples per cycle suffice; out-of-band noise is removed before the maximum is taken.

The envelope is smoothed by a quadratic Savitzky-Golay filter over ``smooth_s`` (1 s), which
preserves the height of a peak wider than its span and removes most of the upward bias that a
maximum over many noisy envelope samples would have. The 95 % interval is +-1.96 times twice the
in-band noise, estimated from the residual of the band-pass assuming white noise: conservative,
since the smoothing lowers the noise of the envelope further.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter

from pipeline.errors import InputError
from pipeline.filters import analytic_envelope, zero_phase_bandpass
from pipeline.records import TimeRecord, plain

#: Periods of the pass band's low edge discarded at each end (filter and Hilbert end effects).
EDGE_PERIODS = 5.0
#: Span of the envelope smoothing, s (see :func:`peak_to_peak`).
SMOOTH_S = 1.0
#: The pass band is the sweep band widened by these factors, so that its edges sit off the sweep.
WIDEN = (0.8, 1.25)


@dataclass(frozen=True)
class AmplitudeResult:
    """Peak-to-peak value in the record's unit, its interval, and where the maximum was."""

    v_pp: float
    v_pp_ci95: tuple[float, float]
    t_max_s: float
    band_hz: tuple[float, float]
    pass_hz: tuple[float, float]
    unit: str
    method: str

    def to_dict(self) -> dict:
        """The result as ``pipeline voltage`` writes it (JSON-ready; the record's unit, s, Hz);
        ``detail`` says how the peak was found.

        Returns
        -------
        dict
            ``{"v_pp", "v_pp_ci95", "unit", "t_max_s", "band_hz", "detail"}``.
        """
        out = {k: plain(getattr(self, k)) for k in ("v_pp", "v_pp_ci95", "unit", "t_max_s",
                                                    "band_hz")}
        return out | {"detail": self.method}


def peak_to_peak(rec: TimeRecord, band_hz: tuple[float, float], *,
                 smooth_s: float = SMOOTH_S) -> AmplitudeResult:
    """Peak-to-peak amplitude of the swept sine in `rec` over the sweep band `band_hz`.

    Parameters
    ----------
    rec : TimeRecord
        The recorded channel.
    band_hz : (float, float)
        The sweep band, Hz.
    smooth_s : float
        Span of the quadratic Savitzky-Golay smoothing of the envelope, s; must be shorter than
        the time the amplitude takes to rise through its peak (seconds for a slow sweep through
        a damped mode), which it then leaves unbiased.

    Returns
    -------
    AmplitudeResult
        v_pp with its 95 % interval, the time of the maximum.

    Raises
    ------
    InputError
        If the band is beyond the Nyquist frequency or the record is shorter than a few periods.
    """
    src = rec.source or None
    lo, hi = float(band_hz[0]), float(band_hz[1])
    nyquist = 0.5 * rec.fs_hz
    if not 0 < lo < hi:
        raise InputError(f"band_hz=({lo:g}, {hi:g}) is not an increasing pair of positive frequencies",
                         src)
    if hi >= nyquist:
        raise InputError(f"band_hz=({lo:g}, {hi:g}) reaches the Nyquist frequency {nyquist:.6g} Hz of the "
                         "record", src)
    p_lo, p_hi = lo * WIDEN[0], min(hi * WIDEN[1], 0.95 * nyquist)
    # the band-pass's and the Hilbert transform's end effects: EDGE_PERIODS periods of the low
    # edge, and three of the bandwidth's inverse (a narrow band rings for about Q periods)
    edge = int(np.ceil(max(EDGE_PERIODS / p_lo, 3.0 / (p_hi - p_lo)) * rec.fs_hz))
    need = 2 * edge + int(np.ceil(2.0 / lo * rec.fs_hz))  # two trimmed ends and two periods
    if rec.values.size < need:
        raise InputError(f"{rec.values.size} samples are too few for a signal at {lo:g} Hz "
                         f"(at least {need})", src)
    x = rec.values - np.mean(rec.values)
    y, _ = zero_phase_bandpass(x, (p_lo, p_hi), rec.fs_hz, src)
    env = analytic_envelope(y)[edge:-edge]
    span = int(round(smooth_s * rec.fs_hz)) | 1
    if span >= 5:
        if span > env.size:
            raise InputError(f"{smooth_s=} s is longer than the record", src)
        env = savgol_filter(env, span, 2)
    k = int(np.argmax(env))
    if env[k] == 0:
        raise InputError("the record holds no signal in the sweep band", src)
    resid = x - y
    out_band = nyquist - (p_hi - p_lo)
    sigma_in = float(np.std(resid) * np.sqrt((p_hi - p_lo) / out_band)) if out_band > 0 else 0.0
    v_pp = 2.0 * float(env[k])
    half = 1.96 * 2.0 * sigma_in
    return AmplitudeResult(
        v_pp=v_pp, v_pp_ci95=(v_pp - half, v_pp + half), t_max_s=float(rec.time_s[edge + k]),
        band_hz=(lo, hi), pass_hz=(float(p_lo), float(p_hi)), unit=rec.unit,
        method=f"twice the maximum Hilbert envelope (Savitzky-Golay {smooth_s:g} s) after a "
               f"zero-phase 4th-order Butterworth band-pass {p_lo:.4g}-{p_hi:.4g} Hz")
