"""Damping from a free decay: logarithmic decrement, with two cross-checks.

A record that starts with forced vibration and then decays (Section 5.2, first mode: the coil is
switched off at resonance) is reduced in five steps:

1. **Isolate the mode**: zero-phase Butterworth band-pass (the given band, or 0.7-1.4 times the
   dominant frequency of the record). Forward-backward filtering multiplies a decaying
   exponential e^{st} by H(s) H(-s), so the decay rate is unchanged away from the record's ends.
2. **Onset**: the free decay begins where the log-envelope turns from level to falling: a
   two-segment (constant, then straight line) least-squares fit over candidate onsets.
3. **Smooth**: Kalman filter and Rauch-Tung-Striebel smoother (:mod:`filterpy`) with a
   damped-oscillator state model [y, dy/dt] at the record's frequency. The model's damping is
   re-estimated from the smoothed peaks and the smoothing repeated until it agrees (so the
   model's guess does not imprint itself); the process noise lets the data dominate.
4. **Peaks**: positive peaks of the smoothed decay, located between samples by a parabola, from
   one period after the onset (and past the band-pass's ringing from the onset's kink, down to
   RING_LEVEL) down to ten times the noise floor. The floor is the white noise in the band:
   the median of the record's spectrum above the band (the record's other modes and the
   mode's leakage are peaks the median passes over). Where the envelope then leaves the peaks'
   line upwards for good (a slower component in the band, such as a sensor's high-pass
   recovering), the decay ends there and steps 2-4 are repeated on the shorter record.
5. **Decrement**: delta is the least-squares slope of ln(peak) against cycle number over all
   usable cycles, zeta = delta / sqrt(4 pi^2 + delta^2); the damped frequency follows from the
   least-squares slope of peak time against cycle number, fn = fd / sqrt(1 - zeta^2). 95 %
   intervals: Student t on the standard errors of the two slopes that the record's white noise,
   propagated through the same band-pass and smoother (linear in the data), gives them; that
   noise is the floor of step 4, or the band's own once the decaying sinusoid is removed from it
   where that is lower (a release's kink raises the floor above the band). The
   peaks' residual scatter (inflated for its serial correlation: the peaks of a smoothed record
   are not independent) is the check: up to MODEL_ERROR times the propagated error it is the
   noise's own scatter, beyond it the residual scatter sets the interval and the result says
   so, and beyond LACK_OF_FIT times the record is refused as not one mode's free decay.
   Where the decay begins inside the record (a release after a pre-trigger, a switch-off),
   the band-pass's ringing from that kink biases the first peaks: the bias is simulated on the
   record's own model (:func:`_onset_bias`), removed, and added to the interval.

Cross-checks reported beside it: a nonlinear least-squares fit of a decaying sinusoid to the
band-passed decay, and the slope of the Hilbert envelope's logarithm.

A record without a decay (noise, or fewer than three cycles above the noise floor) is refused.

References
----------
L. Meirovitch, *Elements of Vibration Analysis*, 2nd ed., Section 2.6 (logarithmic decrement);
H. E. Rauch, F. Tung and C. T. Striebel, AIAA J. 3 (1965) 1445.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import hilbert, sosfiltfilt, sosfreqz
from scipy.stats import chi2

from pipeline.filters import analytic_envelope
from pipeline.damping.isolation import FLOOR_FACTOR, Isolated, decay_start, isolate, peak_samples
from pipeline.damping.smoother import propagated_se, rts_smooth
from pipeline.errors import InputError
from pipeline.inference import ar1_inflation, lag_one, t95
from pipeline.records import TimeRecord, plain

#: The band's own noise replaces the floor above it where it is lower beyond the band's
#: chi-squared scatter at this level.
NOISE_P = 0.01
#: Why the band-passed cross-checks give no 95 % interval (the accuracy benchmark measures it).
NO_INTERVAL = ("none: its errors are correlated over the band-pass's memory, and no interval "
               "of it covered at 95 % (make bench); compare with the decrement by value, or, for a "
               "record of one mode, use the raw samples' decaying-sinusoid fit (method sine-fit)")
#: The Hilbert cross-check fits the envelope where it stands this many noise levels high.
HILBERT_SNR = 30.0
#: Fewest usable cycles.
MIN_CYCLES = 3
#: Samples per period of the band's top at which the decay is smoothed.
SAMPLES_PER_PERIOD = 16
#: Passes of the smoother with the damping it found, until that damping settles.
MAX_ITER = 6
#: Largest ratio of the decrement's residual-based standard error to the one the record's noise
#: explains, for a free decay of one mode.
LACK_OF_FIT = 10.0
#: Largest ratio at which the residual scatter is taken as the record's noise: in 600 seeded
#: single-mode decays of the accuracy benchmark it reached 3.97 (median 0.6-1.6); the larger of
#: the two errors, used before, covered 98-100 %.
MODEL_ERROR = 4.0


@dataclass(frozen=True)
class CrossCheck:
    """A cross-check of the decrement (:func:`log_decrement`): its damping ratio, no interval
    (`interval` says why), and for the decaying sinusoid its damped frequency (Hz), amplitude
    and start time (s)."""

    zeta: float
    zeta_ci95: tuple[float, float] | None = None
    interval: str = NO_INTERVAL
    fd_hz: float | None = None
    amplitude: float | None = None
    start_s: float | None = None

    def to_dict(self) -> dict:
        """The cross-check as the decay's JSON lists it.

        Returns
        -------
        dict
            ``{"zeta", "zeta_ci95", "interval"[, "fd_hz", "amplitude", "start_s"]}``.
        """
        out = {"zeta": self.zeta, "zeta_ci95": None if self.zeta_ci95 is None else
               list(self.zeta_ci95), "interval": self.interval}
        return out | {k: v for k, v in (("fd_hz", self.fd_hz), ("amplitude", self.amplitude),
                                        ("start_s", self.start_s)) if v is not None}


@dataclass(frozen=True)
class DecayResult:
    """Outcome of :func:`log_decrement` (frequencies in Hz, times in s, 95 % intervals)."""

    zeta: float
    zeta_ci95: tuple[float, float]
    delta: float
    fd_hz: float
    fd_ci95_hz: tuple[float, float]
    fn_hz: float
    onset_s: float
    n_cycles: int
    band_hz: tuple[float, float]
    sine_fit: CrossCheck
    hilbert: CrossCheck
    noise_rms: float
    #: what set the intervals: the record's noise propagated, or the residual scatter
    interval_from: str = "the record's white noise propagated through the band-pass and smoother"

    def flags(self) -> list[str]:
        """Every pair of the three estimates (decrement, sine fit, Hilbert envelope) whose 95 %
        intervals do not overlap, in words.

        Returns
        -------
        list of str
            One sentence per disagreeing pair; empty where they agree or the cross-checks have
            no interval.
        """
        named = [("log decrement", self.zeta_ci95)] + [
            (name, c.zeta_ci95) for name, c in (("sine fit", self.sine_fit),
                                                ("hilbert envelope", self.hilbert))
            if c.zeta_ci95 is not None]
        return [f"{a} [{ia[0]:.4g}, {ia[1]:.4g}] and {b} [{ib[0]:.4g}, {ib[1]:.4g}] disagree "
                "beyond their 95 % intervals"
                for i, (a, ia) in enumerate(named) for b, ib in named[i + 1:]
                if ia[1] < ib[0] or ib[1] < ia[0]]

    def _checked(self, check: CrossCheck) -> dict:
        out = check.to_dict()
        if check.zeta_ci95 is not None and (check.zeta_ci95[1] < self.zeta_ci95[0]
                                            or check.zeta_ci95[0] > self.zeta_ci95[1]):
            out["flag"] = "disagrees with the log decrement beyond both 95 % intervals"
        return out

    def to_dict(self) -> dict:
        """The result as ``pipeline damping --method log-decrement`` writes it: the mode, the
        cross-checks (flagged where they disagree), the noise and what set the interval
        (JSON-ready; Hz, s).

        Returns
        -------
        dict
            ``{"modes", "band_hz", "cross_checks", "noise_rms", "noise_model"[, "flags"]}``.
        """
        fn_ci = [f / (1 - self.zeta ** 2) ** 0.5 for f in self.fd_ci95_hz]
        mode = {k: plain(getattr(self, k)) for k in ("fn_hz", "zeta", "zeta_ci95")}
        mode |= {"fn_ci95_hz": plain(fn_ci)} | {k: plain(getattr(self, k)) for k in (
            "fd_hz", "fd_ci95_hz", "delta", "n_cycles", "onset_s")}
        out = {"modes": [mode], "band_hz": plain(self.band_hz),
               "cross_checks": {"sine_fit": self._checked(self.sine_fit),
                                "hilbert_envelope": self._checked(self.hilbert)},
               "noise_rms": self.noise_rms,
               "noise_model": (f"decrement: {self.interval_from}; cross-checks: no interval "
                               "(their errors are correlated over the band-pass's memory)")}
        flags = self.flags()
        return out | {"flags": flags} if flags else out


def _line(x: np.ndarray, y: np.ndarray, serial: bool = False,
          weights: np.ndarray | None = None) -> tuple[float, float, float]:
    """Slope, intercept and slope standard error of a (weighted) least-squares line.

    With `serial`, the standard error is inflated by sqrt((1 + rho) / (1 - rho)) for the lag-1
    autocorrelation rho of the (weighted) residuals (peaks of a smoothed decay are not
    independent).
    """
    sw = np.ones_like(x) if weights is None else np.sqrt(weights)
    a = np.column_stack([x, np.ones_like(x)]) * sw[:, None]
    yw = y * sw
    coef, *_ = np.linalg.lstsq(a, yw, rcond=None)
    dof = x.size - 2
    resid = yw - a @ coef
    s2 = float(resid @ resid / dof) if dof > 0 else 0.0
    cov = s2 * np.linalg.inv(a.T @ a)
    se = float(np.sqrt(cov[0, 0]))
    if serial and resid.size > 3 and resid @ resid > 0:
        se *= ar1_inflation(max(lag_one(resid), 0.0), cap=0.95)
    return float(coef[0]), float(coef[1]), se


def _zeta(delta):
    return delta / np.sqrt(4 * np.pi ** 2 + delta ** 2)


@dataclass(frozen=True, eq=False)
class _Peaks:
    """The smoothed decay's peaks (:func:`_decay_peaks`) and the decrement's line through them."""

    cycles: np.ndarray       # cycle number of each peak
    t_s: np.ndarray          # peak times
    height: np.ndarray
    pos: np.ndarray          # peak positions in the decimated segment
    delta: float             # the logarithmic decrement per cycle
    se: float                # its standard error from the peaks' scatter
    f_hz: float              # the damped frequency of the model smoothed with
    zeta: float              # and its damping
    step: int                # the decimation of the smoothed segment
    n_seg: int               # its samples
    dt_d: float              # its sample interval
    r_var: float             # the smoother's measurement variance


def _decay_peaks(iso: Isolated, rec: TimeRecord, k_on: int, start: int) -> _Peaks:
    """The decay from `k_on` smoothed with a self-consistent model (Kalman/RTS) and its peaks
    from `start`, until the model's damping and frequency are those the peaks give; refuses
    fewer than MIN_CYCLES cycles and peaks that do not decay."""
    src, fs, dt = rec.source or None, rec.fs_hz, rec.dt_s
    seg = iso.y[k_on:iso.usable_end + 1]
    # frequency of the decay from its zero crossings, then smoothing with a self-consistent model
    zc = np.flatnonzero((seg[:-1] < 0) & (seg[1:] >= 0))
    if zc.size < MIN_CYCLES + 1:
        raise InputError(f"only {max(zc.size - 1, 0)} cycle(s) of decay above the noise floor "
                         f"(at least {MIN_CYCLES})", src)
    f_d0 = (zc.size - 1) / ((zc[-1] - zc[0]) * dt)
    zeta_model = 0.01
    # the band-passed decay holds nothing above the band: smooth it at about 16 samples a period
    step = max(1, int(fs / (SAMPLES_PER_PERIOD * iso.hi)))
    seg_d, dt_d = seg[::step], dt * step
    r_var = max(iso.noise ** 2, 1e-12 * float(np.var(seg)))
    f_model = f_d0
    for _ in range(MAX_ITER):
        # the model's damped frequency is the decay's: its natural frequency fd / sqrt(1 - zeta^2)
        ys = rts_smooth(seg_d, dt_d, f_model / np.sqrt(1 - zeta_model ** 2), zeta_model, r_var)
        pos, height = peak_samples(ys)
        t_pk = k_on * dt + pos * dt_d
        keep = (t_pk >= start * dt) & (height > iso.floor)
        if keep.sum() < MIN_CYCLES:
            raise InputError(f"only {int(keep.sum())} cycle(s) of decay above the noise floor "
                             f"(at least {MIN_CYCLES})", src)
        t_pk, height = t_pk[keep], height[keep]
        cycles = np.round((t_pk - t_pk[0]) * f_d0).astype(int)
        if np.any(np.diff(cycles) <= 0):
            cycles = np.arange(t_pk.size)
        # ln(peak) carries the noise relative to the peak: weights height^2 (inverse variance)
        slope, _, se = _line(cycles.astype(float), np.log(height), serial=True,
                             weights=(height / height[0]) ** 2)
        delta = -slope
        if delta <= 0:
            raise InputError("the peaks do not decay: the record holds no free decay", src)
        f_peaks = 1.0 / _line(cycles.astype(float), t_pk, weights=(height / height[0]) ** 2)[0]
        settled = (abs(_zeta(delta) / zeta_model - 1) < 1e-3 and
                   abs(f_peaks / f_model - 1) < 1e-6)
        zeta_model, f_model = float(_zeta(delta)), float(f_peaks)
        if settled:
            break
    return _Peaks(cycles.astype(float), t_pk, height, pos[keep], float(delta), float(se),
                  f_model, zeta_model, step, seg_d.size, dt_d, r_var)


def _mode_end(iso: Isolated, pk: _Peaks, dt: float, start: int) -> int:
    """Where the band's envelope leaves the mode's decay line upwards for good: past there
    something other than the mode stands above a tenth of it (a slower component such as a
    sensor's high-pass recovering from the switch-off, a neighbouring mode in the band), which
    the white-noise floor does not see. The line is the peaks' (weighted) fit; the envelope must
    exceed it by more than a factor 1 + 1/FLOOR_FACTOR, the floor's own margin."""
    wts = (pk.height / pk.height[0]) ** 2
    slope, icpt, _ = _line(pk.t_s, np.log(pk.height), weights=wts)
    k = np.arange(start, iso.usable_end + 1)
    excess = np.log(np.maximum(iso.env_s[k], 1e-300)) - (icpt + slope * k * dt)
    inside = np.flatnonzero(excess <= np.log1p(1.0 / FLOOR_FACTOR))
    return int(k[inside[-1]]) if inside.size else iso.usable_end


def _onset_bias(iso: Isolated, rec: TimeRecord, pk: _Peaks, k_on: int, start: int) -> float:
    """The decrement's bias from the band-pass's ringing at an onset inside the record: the
    record's own model (the decay found, cos-phased on its first peak, after `k_on`; before it
    the band's steady level there, zero for a release from rest), band-passed and reduced as
    the record was; its decrement less the model's. Skipping the ringing to RING_LEVEL leaves
    -1e-4 to -5e-3 of zeta after a release (noise-free), under the noise in most records but
    not in clean ones. 0 for a record that starts with its decay."""
    per = iso.smooth_n
    if k_on - 4 * per < iso.edge:  # no record before the onset past the band-pass's start-up
        return 0.0
    dt = rec.dt_s
    wd = 2 * np.pi * pk.f_hz
    sig = pk.delta * pk.f_hz
    t = (np.arange(iso.x.size) - k_on) * dt
    t_pk = pk.t_s[0] - k_on * dt
    amp = pk.height[0] * np.exp(sig * t_pk)
    near = float(np.abs(iso.y[k_on - 2 * per:k_on - per]).max()) / amp
    far = float(np.abs(iso.y[k_on - 4 * per:k_on - 3 * per]).max()) / amp
    if far > near * np.exp(pk.delta):  # still the decay before the onset: no kink to model
        envelope = np.exp(-sig * t)
    else:  # steady before the onset (a switch-off), at rest (a release: the ringing's level)
        envelope = np.where(t >= 0, np.exp(-sig * t), near if near >= 0.25 else 0.0)
    model = amp * envelope * np.cos(wd * (t - t_pk))
    m_iso = replace(iso, x=model, y=sosfiltfilt(iso.sos, model))
    m_pk = _decay_peaks(m_iso, rec, k_on, start)
    return float(m_pk.delta - pk.delta)


def _decrement(iso: Isolated, pk: _Peaks, src, ringing: float = 0.0) -> tuple:
    """The decrement's zeta and damped frequency with their 95 % intervals: the larger of the
    peaks' scatter and the record's noise propagated through the band-pass and the smoother
    where the scatter shows more than one component, the noise's otherwise, with the bound
    `ringing` on the onset's bias in delta added in quadrature; refuses a scatter no free decay
    of one mode has, and an envelope that does not fall significantly.
    Returns (zeta, zeta_ci, fd, fd_ci, interval_from)."""
    n = pk.cycles.size
    q = t95(n - 2)
    wts = (pk.height / pk.height[0]) ** 2
    tslope, _, tse = _line(pk.cycles, pk.t_s, serial=True, weights=wts)
    # The smoothed peaks' errors are correlated over several cycles, more than the residuals of
    # ~20 peaks can show: propagate the record's white noise through the same band-pass and
    # smoother (linear in the data) and take the larger of the two standard errors.
    se_n, tse_n = propagated_se(iso.sos, iso.sigma_raw, pk.step, pk.n_seg, pk.dt_d,
                                 pk.f_hz / np.sqrt(1 - pk.zeta ** 2), pk.zeta, pk.r_var,
                                 pk.pos, pk.height, pk.cycles, wts, pk.f_hz)
    se, delta = pk.se, pk.delta
    if se > LACK_OF_FIT * se_n and se > 1e-3 * delta:
        # a free decay's log peaks follow its line to within the record's noise (0.2-3 times
        # the propagated error in seeded decays); a random or forced response, or beating
        # modes, scatter far more (150-220 times in stationary responses to white noise)
        raise InputError(f"the log peaks scatter about the decay line {se / se_n:.0f} times more "
                         "than the record's noise explains: not the free decay of one mode (a "
                         "random or forced response, or beating modes)", src)
    interval_from = DecayResult.interval_from
    if se > MODEL_ERROR * se_n or tse > MODEL_ERROR * tse_n:
        interval_from = (f"the peaks' residual scatter, {max(se / se_n, tse / tse_n):.1f} times "
                         "what the record's noise explains (more than one decaying component)")
        se, tse = max(se, se_n), max(tse, tse_n)
    else:
        se, tse = se_n, tse_n
    if delta - q * se <= 0:
        # never an interval clipped at zero: a record whose envelope does not fall significantly
        # is not a free decay (a stationary operational record, a band without a mode)
        raise InputError(f"the envelope does not decay significantly: delta = {delta:.3g} +- "
                         f"{q * se:.3g} per cycle (95 %) over {n} cycles; not a free decay", src)
    half = float(np.hypot(q * se, ringing))
    zeta_ci = (float(_zeta(delta - half)), float(_zeta(delta + half)))
    fd_ci = (1.0 / (tslope + q * tse), 1.0 / (tslope - q * tse))
    return float(_zeta(delta)), zeta_ci, 1.0 / tslope, fd_ci, interval_from


def _sine_check(iso: Isolated, rec: TimeRecord, start: int, zeta: float,
                fd: float) -> tuple[CrossCheck, float]:
    """Cross-check 1: a decaying sinusoid fitted to the band-passed decay from `start`, and the
    RMS of what it leaves (the band's noise, the mode removed)."""
    dt = rec.dt_s
    t_seg = (np.arange(start, iso.usable_end + 1) - start) * dt
    y_seg = iso.y[start:iso.usable_end + 1]
    sigma0 = zeta * 2 * np.pi * fd
    # starting values from the first cycles (a whole record's transform costs O(n log n) memory)
    head = y_seg[:8 * iso.smooth_n]
    a0 = float(analytic_envelope(head)[:iso.smooth_n].mean())

    def resid_fn(p):
        a, s, wd, phi = p
        return a * np.exp(-s * t_seg) * np.cos(wd * t_seg + phi) - y_seg

    ph0 = float(np.angle(hilbert(head)[0]))
    sol = least_squares(resid_fn, [a0, sigma0, 2 * np.pi * fd, ph0], x_scale="jac")
    a_f, s_f, wd_f, _ = sol.x
    z_f = s_f / np.hypot(s_f, wd_f)
    # No interval: the band-passed record's noise is coloured, its residuals correlated over the
    # filter's memory; the white-noise covariance covered 18 %, inflated by the residuals'
    # correlation time 68-77 % (make bench). The raw-sample fit (decaying_sinusoid_fit) has one.
    return (CrossCheck(float(z_f), fd_hz=float(wd_f / (2 * np.pi)), amplitude=float(a_f),
                       start_s=float(rec.t0_s + start * dt)),
            float(np.sqrt(np.mean(sol.fun ** 2))))


def _band_white_noise(iso: Isolated, residual_rms: float, n_samples: int) -> float:
    """The white noise per raw sample the decrement propagates: the floor above the band
    (:func:`~pipeline.damping.isolation.white_noise`, precise), or the band's own noise once its
    mode is removed where that is lower beyond its chi-squared scatter (at NOISE_P, one-sided).

    The band's residual RMS over `n_samples` is white noise times the zero-phase band-pass's
    mean |H|^4 over 0..fs/2; its variance has 2 B T degrees of freedom (B the filter's
    statistical bandwidth, T the segment), four of them taken by the sinusoid's fit (Bendat and
    Piersol 8.4). The floor above the band is raised by what the band-pass takes out: a
    release's kink inside the record (1.8 times in the chain bench's decay after a
    pre-trigger). More in the band than the floor is not noise but the decay's model error or
    a response that is no free decay, which the peaks' scatter is tested for against the floor."""
    _, h = sosfreqz(iso.sos, worN=2 ** 16)
    g = np.abs(h) ** 4
    dof = max(float(np.sum(g) ** 2 / np.sum(g ** 2)) * n_samples / g.size - 4.0, 1.0)  # 2BT - 4
    band = residual_rms / np.sqrt(float(np.mean(g))) * np.sqrt((dof + 4.0) / dof)
    if (band / max(iso.sigma_raw, 1e-300)) ** 2 * dof < chi2.ppf(NOISE_P, dof):
        return float(band)
    return iso.sigma_raw


def _hilbert_check(iso: Isolated, dt: float, start: int, fd: float) -> CrossCheck:
    """Cross-check 2: the slope of the log Hilbert envelope over the same cycles."""
    # the whole record's envelope (a segment's own would carry end effects), over the cycles that
    # stand HILBERT_SNR noise levels above the floor (the envelope of signal and noise flattens)
    strong = np.flatnonzero(iso.env_s[start:iso.usable_end + 1] >
                            HILBERT_SNR * max(iso.noise, 1e-300))
    stop = start + (int(strong[-1]) if strong.size else 0)
    if stop - start < 3 * iso.smooth_n:
        stop = iso.usable_end
    x_h = (np.arange(start, iso.usable_end + 1) - start)[:stop - start] * dt
    y_h = np.log(np.maximum(iso.env[start:stop], iso.floor))
    hs, _, _ = _line(x_h, y_h)
    z_h = -hs / np.hypot(hs, 2 * np.pi * fd)
    # no interval either: the envelope's errors are correlated over the band-pass's memory (the
    # scatter inflated by their correlation time covered 62-89 %)
    return CrossCheck(float(z_h))


def decay_peaks(rec: TimeRecord, band_hz: tuple[float, float] | None = None):
    """Steps 1 to 4 of the module docstring: the decay isolated, its onset, its smoothed peaks
    (the decay ended where another component takes over), and the onset's bias removed from
    the peaks' decrement.

    Parameters
    ----------
    rec : TimeRecord
        The free decay.
    band_hz : (float, float), optional
        Band of the mode, Hz.

    Returns
    -------
    tuple
        (the isolated record, the onset's sample, the first peak's sample, the peaks, the
        onset's bias in delta).
    """
    iso = isolate(rec, band_hz)
    k_on, start = decay_start(iso, rec.dt_s)
    pk = _decay_peaks(iso, rec, k_on, start)
    end = _mode_end(iso, pk, rec.dt_s, start)
    if end < iso.usable_end:  # the tail holds another component: the decay ends before it
        iso = replace(iso, usable_end=end)
        k_on, start = decay_start(iso, rec.dt_s)
        pk = _decay_peaks(iso, rec, k_on, start)
    bias = _onset_bias(iso, rec, pk, k_on, start)
    return iso, k_on, start, replace(pk, delta=pk.delta - bias), bias


def log_decrement(rec: TimeRecord, band_hz: tuple[float, float] | None = None) -> DecayResult:
    """Damping ratio of a free decay by the logarithmic decrement (see the module docstring):
    the decay isolated in its band (:func:`isolate`), its onset (:func:`decay_start`), the
    peaks of its smoothed envelope (:func:`_decay_peaks`), the decrement with its interval
    (:func:`_decrement`), and two cross-checks without intervals (a decaying sinusoid and the
    Hilbert envelope's slope).

    Parameters
    ----------
    rec : TimeRecord
        The free decay.
    band_hz : (float, float), optional
        Band of the mode, Hz (from the spectrum's peak by default).

    Returns
    -------
    DecayResult
        zeta, delta and fd with 95 % intervals, the onset, cycles and cross-checks.

    Raises
    ------
    InputError
        If the band is outside the record's bandwidth, or the record has no decay with at
        least three cycles above the noise floor.

    Examples
    --------
    >>> from pipeline import read_time, log_decrement
    >>> res = log_decrement(read_time("raw/5.2/mode1_uncontrolled_decay.uff"), (0.9, 2.0))
    >>> print(f"{res.zeta:.4f} over {res.n_cycles} cycles")
    0.0122 over 59 cycles
    """
    iso, k_on, start, pk, bias = decay_peaks(rec, band_hz)
    sine, residual_rms = _sine_check(iso, rec, start, pk.zeta, pk.f_hz)
    # the noise the decrement sees: what the band holds once its mode is removed (the white
    # floor above the band missed the in-band share, and a release's kink raised it 1.8 times)
    sigma = _band_white_noise(iso, residual_rms, iso.usable_end + 1 - start)
    zeta, zeta_ci, fd, fd_ci, interval_from = _decrement(replace(iso, sigma_raw=sigma), pk,
                                                         rec.source or None, abs(bias))
    noise = iso.noise * sigma / iso.sigma_raw if iso.sigma_raw > 0 else iso.noise
    if sigma != iso.sigma_raw and interval_from == DecayResult.interval_from:
        interval_from = (f"the band's own noise once its decaying sinusoid is removed "
                         f"({sigma / iso.sigma_raw:.2g} of the white floor above the band, which "
                         "what the band-pass takes out, such as a release's kink, raises), "
                         "propagated through the band-pass and smoother")
    return DecayResult(zeta=zeta, zeta_ci95=zeta_ci, delta=pk.delta, fd_hz=float(fd),
                       fd_ci95_hz=(float(fd_ci[0]), float(fd_ci[1])),
                       fn_hz=float(fd / np.sqrt(1 - zeta ** 2)),
                       onset_s=float(rec.t0_s + k_on * rec.dt_s), n_cycles=int(pk.cycles.size),
                       band_hz=(iso.lo, iso.hi), sine_fit=sine,
                       hilbert=_hilbert_check(iso, rec.dt_s, start, fd), noise_rms=noise,
                       interval_from=interval_from)
