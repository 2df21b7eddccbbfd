"""The smoother of the logarithmic decrement (:mod:`pipeline.damping.decay`): a damped
oscillator's state model Kalman-filtered and RTS-smoothed through the band-passed decay
(filterpy), and the record's white noise propagated through band-pass and smoother to the
slopes of the peaks.

References
----------
H. E. Rauch, F. Tung and C. T. Striebel, "Maximum likelihood estimates of linear dynamic
systems", AIAA J. 3 (1965) 1445.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm
from scipy.signal import fftconvolve, sosfiltfilt

def rts_smooth(y: np.ndarray, dt: float, f_hz: float, zeta: float, r_var: float) -> np.ndarray:
    """The displacement of a damped-oscillator state model through a decay, Kalman-filtered and
    Rauch-Tung-Striebel smoothed (filterpy).

    Parameters
    ----------
    y : ndarray, shape (n,)
        The band-passed decay, the record's unit.
    dt : float
        Sample step, s.
    f_hz : float
        The oscillator's frequency, Hz.
    zeta : float
        Its damping ratio.
    r_var : float
        Measurement noise variance, the record's unit squared.

    Returns
    -------
    ndarray, shape (n,)
        The smoothed displacement.
    """
    from filterpy.kalman import KalmanFilter  # lazily: its import costs more than most stages
    w = 2 * np.pi * f_hz
    a = np.array([[0.0, 1.0], [-w ** 2, -2 * zeta * w]])
    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.F = expm(a * dt)
    kf.H = np.array([[1.0, 0.0]])
    kf.R = np.array([[r_var]])
    # process noise on the velocity: lets the amplitude follow the data over about a cycle
    q = r_var * w ** 3 * dt * 1e-2
    kf.Q = np.array([[q * dt ** 2 / 3, q * dt / 2], [q * dt / 2, q]])
    kf.x = np.array([y[0], 0.0])
    kf.P = np.diag([10 * np.var(y) + r_var, 10 * np.var(y) * w ** 2 + r_var])
    means, covs, _, _ = kf.batch_filter(y.reshape(-1, 1))
    xs, _, _, _ = kf.rts_smoother(means, covs)
    return xs[:, 0]


def propagated_se(sos, sigma_raw, step, n_seg, dt_d, fn_model, zeta_model, r_var, pos,
                   height, cycles, wts, fd, covariance=None):
    """Standard errors of the ln(peak) slope and the peak-time slope due to white noise of
    `sigma_raw` on the raw record, propagated to first order through the band-pass and the
    smoother (both linear; the smoother taken as time-invariant, its kernel from one impulse
    through the same filterpy smoother), from the exact covariance of the smoothed noise at
    the peaks.

    Parameters
    ----------
    sos : ndarray
        The band-pass's second-order sections (applied forward and backward).
    sigma_raw : float
        Noise standard deviation on the raw record, its unit.
    step : int
        Decimation from the raw to the smoothed grid.
    n_seg : int
        Samples of the smoothed decay.
    dt_d : float
        Step of the smoothed grid, s.
    fn_model, zeta_model, r_var : float
        The smoother's oscillator (Hz, ratio) and noise variance (:func:`rts_smooth`).
    pos : ndarray of int, shape (k,)
        The peaks' samples on the smoothed grid.
    height : ndarray, shape (k,)
        The peaks' heights.
    cycles : ndarray, shape (k,)
        The peaks' cycle numbers.
    wts : ndarray, shape (k,)
        The weights of the line fits.
    fd : float
        Damped frequency, Hz.
    covariance : (ndarray, ndarray), optional
        :func:`noise_covariance` of these smoother arguments, where the caller has it (the
        bins of one decay share it).

    Returns
    -------
    se_slope : float
        Standard error of the ln(peak) slope per cycle.
    se_period : float
        Standard error of the peak-time slope, s per cycle.
    """
    lag, cov = noise_covariance(sos, sigma_raw, step, n_seg, dt_d, fn_model, zeta_model,
                                r_var) if covariance is None else covariance

    def c_at(d):
        return np.interp(d, lag, cov, left=0.0, right=0.0)

    a = np.column_stack([cycles, np.ones_like(cycles)]) * np.sqrt(wts)[:, None]
    proj = np.linalg.pinv(a)[0] * np.sqrt(wts)  # slope = proj @ values
    d = pos[:, None] - pos[None, :]
    ch = proj / height
    var_s = float(ch @ c_at(d) @ ch)
    # the derivative's covariance, per decimated sample: 2 C(d) - C(d + 1) - C(d - 1)
    cd = 2 * c_at(d) - c_at(d + 1) - c_at(d - 1)
    ct = proj / (height * (2 * np.pi * fd * dt_d) ** 2) * dt_d
    var_t = float(ct @ cd @ ct)
    return float(np.sqrt(max(var_s, 0.0))), float(np.sqrt(max(var_t, 0.0)))


def noise_covariance(sos, sigma_raw, step, n_seg, dt_d, fn_model, zeta_model, r_var):
    """The covariance of the raw record's white noise after the band-pass and the smoother, by
    lag on the smoothed grid (what :func:`propagated_se` evaluates at the peaks).

    Parameters
    ----------
    sos, sigma_raw, step, n_seg, dt_d, fn_model, zeta_model, r_var
        As :func:`propagated_se`.

    Returns
    -------
    lag : ndarray of int
        Lags, samples of the smoothed grid.
    cov : ndarray
        The covariance at each lag, the record's unit squared.
    """
    # the band-pass noise's autocorrelation on the decimated grid
    m = 4096
    while True:
        imp = np.zeros(m)
        imp[m // 2] = 1.0
        b = sosfiltfilt(sos, imp)
        if np.abs(b[:m // 8]).max() < 1e-6 * np.abs(b).max() or m > 2 ** 20:
            break
        m *= 2
    spec = np.fft.rfft(b, 2 * m)
    r_b = np.fft.irfft(np.abs(spec) ** 2, 2 * m)[:m][::step]  # lags 0, step, 2 step, ...
    # the smoother's kernel, from an impulse in the middle of a sequence as long as the decay
    n = max(n_seg, 16)
    imp = np.zeros(n)
    imp[n // 2] = 1.0
    g = rts_smooth(imp, dt_d, fn_model, zeta_model, r_var)
    a_g = np.correlate(g, g, "full") if n < 4096 else fftconvolve(g, g[::-1])  # lags -(n-1)..n-1
    r_full = np.concatenate([r_b[:0:-1], r_b])  # symmetric, centred at index r_b.size - 1
    cov = fftconvolve(a_g, r_full)  # centred at (n - 1) + (r_b.size - 1)
    centre = n - 1 + r_b.size - 1
    return np.arange(cov.size) - centre, sigma_raw ** 2 * cov
