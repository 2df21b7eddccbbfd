"""The first steps of the logarithmic decrement (:mod:`pipeline.damping.decay`): the mode
isolated by a zero-phase band-pass, its envelope and noise floor, the onset of the decay (the
release of the excitation), and the samples of the peaks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.signal import welch
from scipy.stats import chi2

from pipeline.filters import analytic_envelope, zero_phase_bandpass
from pipeline.damping.lines import parabolic_vertex
from pipeline.errors import InputError
from pipeline.records import TimeRecord

#: Peaks must stand this many noise standard deviations above the floor to be used.
FLOOR_FACTOR = 10.0
#: The peaks used start where the band-pass's ringing from the onset kink has fallen to this.
RING_LEVEL = 3e-3
#: Longest Welch segment of the noise spectrum, samples.
NOISE_SEGMENT = 1024

def peak_samples(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sub-sample positions (in samples) and heights of the positive local maxima of `y`.

    Parameters
    ----------
    y : ndarray, shape (n,)
        A band-passed decay.

    Returns
    -------
    position : ndarray
        Sub-sample positions of the maxima, samples (parabolic interpolation).
    height : ndarray
        Their heights.
    """
    k = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]) & (y[1:-1] > 0)) + 1
    shift, height = parabolic_vertex(y[k - 1], y[k], y[k + 1])
    return k + shift, height


def onset(log_env: np.ndarray, dt: float, step: int) -> int:
    """Index where a level segment turns into a falling straight line (least squares).

    Every `step`-th split k is scored by the squared residuals of a constant before it and of a
    least-squares line after it; the best split with a falling line wins. The sums for all
    splits come from cumulative sums of the (centred) data, so the search costs O(n).

    Parameters
    ----------
    log_env : ndarray, shape (n,)
        Log of the decay's envelope.
    dt : float
        Sample step, s.
    step : int
        Splits tried every `step` samples.

    Returns
    -------
    int
        The split's index.

    Raises
    ------
    InputError
        Where no split has a falling line (the record holds no decay).
    """
    n = log_env.size
    k = np.arange(step, n - 4 * step, step)
    y = log_env - log_env.mean()
    t = (np.arange(n) - 0.5 * (n - 1)) * dt

    def cum(v):
        return np.concatenate([[0.0], np.cumsum(v)])

    s_y, s_yy, s_t, s_tt, s_ty = cum(y), cum(y * y), cum(t), cum(t * t), cum(t * y)
    sse_pre = s_yy[k] - s_y[k] ** 2 / k
    m = n - k  # samples after the split, and their sums
    sy, syy, st, stt, sty = (s[n] - s[k] for s in (s_y, s_yy, s_t, s_tt, s_ty))
    c_ty = sty - st * sy / m
    slope = c_ty / (stt - st ** 2 / m)
    sse = sse_pre + (syy - sy ** 2 / m) - slope * c_ty
    falling = slope < 0
    if not falling.any():
        raise InputError("the record holds no decay (its envelope never falls)")
    return int(k[falling][np.argmin(sse[falling])])


def release(x: np.ndarray, env: np.ndarray, k_on: int, period_n: int) -> int:
    """The onset of a release from rest (a pre-trigger of zeros, a hammer blow).

    Where the band-passed envelope rose from far below (under half) to the decay's start, the
    two-segment split is pulled a cycle or two early by the rise, and the band-pass delays the
    envelope's maximum: the onset is the first raw sample near the split that reaches 30 % of
    the largest raw value there. A decay from a forced steady state (a level envelope before
    the split) keeps the split.

    Parameters
    ----------
    x : ndarray
        The raw record.
    env : ndarray
        The band-passed envelope.
    k_on : int
        The two-segment split (:func:`onset`).
    period_n : int
        Samples per period.

    Returns
    -------
    int
        The onset's index.
    """
    before = env[max(0, k_on - 3 * period_n):max(1, k_on - period_n)]
    lo, hi = max(0, k_on - 3 * period_n), min(env.size, k_on + 2 * period_n + 1)
    if before.size == 0 or hi <= lo:
        return k_on
    if np.median(before) >= 0.5 * float(np.max(env[lo:hi])):
        return k_on
    seg = np.abs(x[lo:hi])
    return lo + int(np.flatnonzero(seg >= 0.3 * seg.max())[0])


def white_noise(x: np.ndarray, fs: float, lo: float, hi: float,
                y: np.ndarray) -> tuple[float, float]:
    """The record's white-noise RMS in the band `lo`..`hi` and per sample.

    The noise density is the median of the Welch spectrum above twice the band's top (Hann,
    50 % overlap, the median of a chi-squared line over its mean removed): the record's other
    modes and the mode's own leakage are peaks a few lines wide, which the median passes over,
    where the RMS of a high-pass counts their ringing as noise (a 30 Hz mode beside a 10 Hz one
    read as 40 times the noise). Where twice the top lies beyond 0.45 fs, the band-pass's
    residual is used instead.

    Parameters
    ----------
    x : ndarray
        The record less its median.
    fs : float
        Sample rate, Hz.
    lo, hi : float
        The mode's band, Hz.
    y : ndarray
        The band-passed record.

    Returns
    -------
    noise : float
        White-noise RMS in the band.
    sigma_raw : float
        White-noise RMS per sample.
    """
    f_hp = 2.0 * hi
    if f_hp >= 0.45 * fs:
        resid = x - y
        noise = float(np.std(resid) * np.sqrt((hi - lo) / max(0.5 * fs - (hi - lo), 1e-12)))
        return noise, noise * float(np.sqrt(0.5 * fs / (hi - lo)))
    nper = int(min(max(x.size // 8, 64), NOISE_SEGMENT))
    freqs, psd = welch(x, fs, nperseg=nper)  # one-sided density, Hann, 50 % overlap
    n_avg = max(1, (x.size - nper) // (nper // 2) + 1)
    dens = float(np.median(psd[freqs >= f_hp])) * 2 * n_avg / chi2.median(2 * n_avg)
    return float(np.sqrt(dens * (hi - lo))), float(np.sqrt(dens * 0.5 * fs))


@dataclass(frozen=True, eq=False)
class Isolated:
    """A record's decay isolated in its band (:func:`isolate`): the band-passed signal, its
    envelope, the noise in the band and where the usable decay lies (sample indices)."""

    x: np.ndarray            # the record less its median
    y: np.ndarray            # band-passed (zero phase)
    sos: np.ndarray          # the band-pass
    lo: float
    hi: float
    noise: float             # white-noise RMS in the band
    sigma_raw: float         # white-noise RMS per sample of the record
    env: np.ndarray          # the band-passed signal's envelope
    env_s: np.ndarray        # smoothed over a period
    smooth_n: int            # samples per period of the band's centre
    edge: int                # the band-pass's start-up transient
    settle: int              # where its ringing from the record's start has fallen to 1e-2
    z_max: float             # the band-pass's slowest pole
    floor: float             # the envelope's noise floor
    usable_end: int          # last sample above the floor


def isolate(rec: TimeRecord, band_hz: tuple[float, float] | None) -> Isolated:
    """The decay of `rec` in `band_hz` (from the spectrum's peak where not given): band-passed,
    its envelope and noise, the part above the noise floor. Refuses a record too short, a band
    outside its bandwidth, and a record with no decay above the noise.

    Parameters
    ----------
    rec : TimeRecord
        The free decay.
    band_hz : (float, float) or None
        Band of the mode, Hz.

    Returns
    -------
    Isolated
        The band-passed decay, its envelope, noise and usable part.

    Raises
    ------
    InputError
        Naming what is missing.
    """
    src = rec.source or None
    fs, dt = rec.fs_hz, rec.dt_s
    if rec.values.size < 64:
        raise InputError(f"the record holds {rec.values.size} samples, too few for a free decay "
                         "(at least 64: several cycles of several samples each)", src)
    x = np.asarray(rec.values) - np.median(rec.values)
    if band_hz is None:
        spec = np.abs(np.fft.rfft(x * np.hanning(x.size)))
        freqs = np.fft.rfftfreq(x.size, dt)
        spec[freqs < 2.0 / (x.size * dt)] = 0  # ignore DC and the record-length bins
        f_peak = float(freqs[int(np.argmax(spec))])
        if f_peak <= 0:
            raise InputError("the record holds no oscillation", src)
        band_hz = (0.7 * f_peak, min(1.4 * f_peak, 0.45 * fs))
    lo, hi = float(band_hz[0]), float(band_hz[1])
    if not 0 < lo < hi < 0.5 * fs:
        raise InputError(f"band_hz=({lo:g}, {hi:g}) must lie inside 0..{0.5 * fs:.6g} Hz (the record's "
                         "Nyquist frequency)", src)
    y, sos = zero_phase_bandpass(x, (lo, hi), fs, src)
    noise, sigma_raw = white_noise(x, fs, lo, hi, y)
    env = analytic_envelope(y)
    period = 1.0 / (0.5 * (lo + hi))
    smooth_n = max(1, int(round(period / dt)))
    env_s = uniform_filter1d(env, smooth_n, mode="nearest")
    edge = int(np.ceil(2.0 / lo / dt))  # the band-pass's start-up transient: two periods of lo
    # its transients ring at its own poles: the peaks used start where the ringing from the
    # record's start has fallen to 1e-2 (a record that starts abruptly, already decaying)
    z_max = float(np.max(np.abs(np.concatenate([np.roots(s[3:]) for s in sos]))))
    settle = max(edge, int(np.ceil(np.log(1e-2) / np.log(z_max))))
    floor = max(FLOOR_FACTOR * noise, 1e-12 * float(env_s.max()))
    if env_s.max() <= floor:
        raise InputError(f"the record holds no decay above the noise floor ({noise:.3g} "
                         f"{rec.unit} RMS in the band)", src)
    k_max = edge + int(np.argmax(env_s[edge:x.size - edge]))
    below = np.flatnonzero(env_s[k_max:] < floor)
    usable_end = min(k_max + int(below[0]) if below.size else x.size - 1, x.size - 1 - edge)
    if usable_end <= edge + 8 * smooth_n:
        raise InputError("the record is too short for a decay of its frequency", src)
    return Isolated(x, y, sos, lo, hi, noise, float(sigma_raw), env, env_s, smooth_n, edge,
                     settle, z_max, floor, usable_end)


def decay_start(iso: Isolated, dt: float) -> tuple[int, int]:
    """The decay's onset (where the envelope starts to fall and the drive let go) and the first
    sample whose peaks are used: a period later, and past the band-pass's ringing.

    Parameters
    ----------
    iso : Isolated
        The isolated decay.
    dt : float
        Sample step, s.

    Returns
    -------
    k_on : int
        The onset's index.
    start : int
        The first sample of the peaks used.
    """
    log_env = np.log(np.maximum(iso.env_s[iso.edge:iso.usable_end + 1], iso.floor))
    k_on = iso.edge + onset(log_env, dt, max(1, iso.smooth_n // 2))
    k_on = release(iso.x, iso.env, k_on, iso.smooth_n)
    # one period after the onset, and past the band-pass's ringing from the switch-off kink
    # (the forced response's frequency and decay rate change there): its slowest pole down to RING_LEVEL
    ring = int(np.ceil(np.log(RING_LEVEL) / np.log(iso.z_max)))
    return k_on, min(max(k_on + max(iso.smooth_n, ring), iso.settle), iso.usable_end)
