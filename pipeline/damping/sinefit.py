"""The maximum-likelihood decaying sinusoid of a free decay's raw samples
(:func:`decaying_sinusoid_fit`, ``--method sine-fit``): amplitude, damping, frequency, phase and
offset fitted to the samples from the onset, with 95 % intervals from the Gauss-Newton
covariance widened for the residuals' serial correlation; where the decay follows a forced
response, the switch-off itself is fitted (the response before and after, with the same mode).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import hilbert

from pipeline.damping.decay import MIN_CYCLES, DecayResult, log_decrement
from pipeline.damping.isolation import isolate
from pipeline.errors import InputError
from pipeline.inference import ar1_inflation, gauss_newton_covariance, lag_one, t95, white_limit
from pipeline.damping.lines import parabolic_vertex
from pipeline.records import TimeRecord, fields_dict


@dataclass(frozen=True)
class SineFitResult:
    """Outcome of :func:`decaying_sinusoid_fit` (Hz, s; 95 % intervals)."""

    zeta: float
    zeta_ci95: tuple[float, float]
    fn_hz: float
    fn_ci95_hz: tuple[float, float]
    amplitude: float
    phase_rad: float
    offset: float
    noise_rms: float
    n_samples: int
    start_s: float
    #: where the fit starts: "given" (`onset_s`), or :func:`onset_kind`'s "switch-off",
    #: "release" or "decaying"
    onset: str = "given"
    #: what the user must know: residuals that are not white noise (the interval widened)
    flags: tuple[str, ...] = ()
    #: frequencies of the other decaying components fitted beside the mode, Hz
    other_components_hz: tuple[float, ...] = ()

    def to_dict(self) -> dict:
        """Every field, JSON-ready.

        Returns
        -------
        dict
            Every field by name, JSON-ready (Hz, s; tuples as lists).
        """
        return fields_dict(self)


def _sine_start(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Starting (fd_hz, sigma_1_s) from the zero-padded spectrum's peak and the log envelope."""
    n = y.size
    dt = float(t[1] - t[0])
    nfft = 1 << int(np.ceil(np.log2(8 * n)))
    spec = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(n), nfft))
    spec[0] = 0.0
    k = int(np.argmax(spec))
    if 0 < k < spec.size - 1:  # parabolic interpolation of the log peak
        k = k + float(parabolic_vertex(*np.log(spec[k - 1:k + 2] + 1e-300))[0])
    fd = float(k / (nfft * dt))
    env = np.abs(hilbert(y - y.mean()))
    top = env > 0.2 * env.max()
    stop = int(np.flatnonzero(top)[-1]) + 1 if top.any() else n
    seg = slice(0, max(stop, 8))
    slope = np.polyfit(t[seg], np.log(np.maximum(env[seg], 1e-300)), 1)[0]
    return fd, max(-float(slope), 1e-6 * 2 * np.pi * fd)


def onset_kind(rec: TimeRecord, found: DecayResult) -> str:
    """How the free decay that :func:`log_decrement` found begins.

    Compared over the mode's band, cycle by cycle: ``"switch-off"`` where three cycles before
    the onset hold a steady response (forcing switched off: the envelope falls over them by
    less than half the decrement's rate), ``"release"`` where the record is at rest before it
    (under a quarter of the first cycle's amplitude: a pre-trigger before a hammer blow or a
    pluck), and ``"decaying"`` otherwise (the record starts within the decay, the onset the
    search found is the band-pass's start-up).

    Parameters
    ----------
    rec : TimeRecord
        The record.
    found : DecayResult
        Its log decrement.

    Returns
    -------
    str
        ``"switch-off"``, ``"release"`` or ``"decaying"``.
    """
    iso = isolate(rec, found.band_hz)
    per = iso.smooth_n
    k_on = int(round((found.onset_s - rec.t0_s) / rec.dt_s))

    def amp(a: int) -> float:  # the band's largest value over the cycle from sample a
        return float(np.max(np.abs(iso.y[a:a + per])))

    after = amp(k_on)
    before = [amp(k_on - (j + 1) * per) for j in range(1, 4) if k_on - (j + 1) * per >= 0]
    if before and max(before) < 0.25 * after:
        return "release"
    if len(before) == 3 and np.log(before[2] / max(before[0], 1e-300)) < found.delta:
        return "switch-off"
    return "decaying"


def decaying_sinusoid_fit(rec: TimeRecord, *, onset_s: float | str | None = None,
                          decrement: DecayResult | None = None) -> SineFitResult:
    """Maximum-likelihood fit of a free decay in white noise: y = a e^{-zeta omega_n t}
    cos(omega_d t + phi) + c, omega_d = omega_n sqrt(1 - zeta^2), by nonlinear least squares on
    the raw samples from `onset_s` (default: the record's start).

    With ``onset_s="auto"`` the onset that :func:`log_decrement` finds is told apart
    (:func:`onset_kind`): after a forced steady state (Section 5.2's first mode) the whole
    record is fitted to :func:`pipeline.crlb.switch_off_decay`, the forced sinusoid until a
    switch-off time that is fitted too, then the free decay from the displacement and velocity
    reached there; after rest (a pre-trigger) the free decay is fitted from the release; a
    record that decays from its start is fitted from its first sample.
    `decrement` may pass the record's :func:`log_decrement` result when it is at hand.

    This is the exact model of :func:`pipeline.crlb.decay_bound`; with white noise the fit is
    efficient. Intervals: Student t on the covariance (J^T J)^-1 s^2 with the residual variance
    s^2. A record holding other modes should be band-passed first (as :func:`log_decrement`
    does); the band-pass colours the noise, and the interval then no longer holds.

    Parameters
    ----------
    rec : TimeRecord
        The free decay (raw samples).
    onset_s : float or "auto", optional
        Where the fit starts, s; ``"auto"`` for a forced record's switch-off.
    decrement : DecayResult, optional
        The record's :func:`log_decrement`, where at hand.

    Returns
    -------
    SineFitResult
        zeta and fn (Hz) with 95 % intervals, amplitude, phase, offset, noise.

    Raises
    ------
    InputError
        If fewer than three cycles follow the onset, or the fit does not converge to a decay.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline import Channel, TimeRecord, decaying_sinusoid_fit
    >>> t = np.arange(2000) / 100
    >>> y = np.exp(-0.02 * 2 * np.pi * 2 * t) * np.cos(2 * np.pi * 2 * np.sqrt(1 - 0.02 ** 2) * t)
    >>> res = decaying_sinusoid_fit(TimeRecord(0.0, 0.01, y, Channel("y", "displacement")))
    >>> print(f"{res.fn_hz:.3f} Hz, zeta {res.zeta:.4f}")
    2.000 Hz, zeta 0.0200
    """
    src = rec.source or None
    t_all = rec.t0_s + rec.dt_s * np.arange(rec.values.size)
    if onset_s == "auto":
        found = decrement if decrement is not None else log_decrement(rec)
        kind = onset_kind(rec, found)
        if kind == "switch-off":
            return replace(_switch_off_fit(rec, t_all, found), onset=kind)
        onset_s = found.onset_s if kind == "release" else None
        return replace(decaying_sinusoid_fit(rec, onset_s=onset_s), onset=kind)
    start = 0 if onset_s is None else int(np.searchsorted(t_all, onset_s))
    y = np.asarray(rec.values[start:], dtype=float)
    t = t_all[start:] - t_all[start]
    if y.size < 16:
        raise InputError(f"only {y.size} samples follow the onset {onset_s:.6g} s", src)
    fd0, s0 = _sine_start(t, y)
    if fd0 * t[-1] < MIN_CYCLES:
        raise InputError(f"the record holds {fd0 * t[-1]:.1f} cycles after the onset; at least "
                         f"{MIN_CYCLES} are needed", src)
    sol = _free_fit(t, y, rec.dt_s, src)
    se, q95, s2, flags = _errors(sol, src)
    c, a, zeta, fn, phi = (float(v) for v in sol.x[:5])
    others = tuple(float(f) for f in sol.x[1:].reshape(-1, 4)[1:, 2])
    return SineFitResult(zeta=zeta, zeta_ci95=(zeta - q95 * se[2], zeta + q95 * se[2]),
                         fn_hz=fn, fn_ci95_hz=(fn - q95 * se[3], fn + q95 * se[3]), amplitude=a,
                         phase_rad=phi, offset=c, noise_rms=float(np.sqrt(s2)),
                         n_samples=int(y.size), start_s=float(t_all[start]), flags=flags,
                         other_components_hz=others)


#: Most decaying components beside the mode that the free-decay fit adds (other modes ringing,
#: a sensor's drift): one at a time while the residuals are not white and each removes at
#: least a fifth of the residual sum of squares.
MAX_COMPONENTS = 4


def _sum_of_decays(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """c + sum_j a_j exp(-zeta_j omega_j t) cos(omega_j sqrt(1 - zeta_j^2) t + phi_j) for
    x = [c, a_1, zeta_1, fn_1, phi_1, a_2, ...] (fn in Hz)."""
    y = np.full(t.size, float(x[0]))
    for a, z, fn, phi in x[1:].reshape(-1, 4):
        wn = 2 * np.pi * fn
        y = y + a * np.exp(-z * wn * t) * np.cos(wn * np.sqrt(1 - z * z) * t + phi)
    return y


def _component(t: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(a, zeta, fn, phi) of the strongest decaying sinusoid in `r`: the zero-padded spectrum's
    peak, the log envelope's slope, then amplitude and phase by linear least squares."""
    fd, s = _sine_start(t, r)
    wn = np.hypot(2 * np.pi * fd, s)
    e = np.exp(-s * t)
    basis = np.stack([e * np.cos(2 * np.pi * fd * t), e * np.sin(2 * np.pi * fd * t),
                      np.ones_like(t)], axis=1)
    (p, q, _), *_ = np.linalg.lstsq(basis, r, rcond=None)
    return np.array([np.hypot(p, q), s / wn, wn / (2 * np.pi), np.arctan2(-q, p)])


def _free_fit(t: np.ndarray, y: np.ndarray, dt: float, src):
    """The least-squares fit of the mode, an offset and up to :data:`MAX_COMPONENTS` other
    decaying components (see there); the mode is the first component. Refuses a fit that does
    not converge to a decay."""
    def solve(x0):
        k = (x0.size - 1) // 4
        lo = np.concatenate([[-np.inf], np.tile([0.0, 1e-8, 0.0, -np.inf], k)])
        hi = np.concatenate([[np.inf], np.tile([np.inf, 0.9, 0.5 / dt, np.inf], k)])
        return least_squares(lambda x: _sum_of_decays(t, x) - y,
                             np.clip(x0, lo + 1e-12, hi - 1e-12), bounds=(lo, hi),
                             x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=500)

    first = _component(t, y)
    c0 = float(np.mean(y - _sum_of_decays(t, np.concatenate([[0.0], first]))))
    sol = solve(np.concatenate([[c0], first]))
    if not sol.success or sol.x[2] >= 0.9 - 1e-6:
        raise InputError("the decaying-sinusoid fit did not converge to a decay", src)
    for _ in range(MAX_COMPONENTS):
        if lag_one(sol.fun) <= white_limit(sol.fun.size):
            break
        trial = solve(np.concatenate([sol.x, _component(t, -sol.fun)]))
        if not trial.success or trial.cost > 0.8 * sol.cost or trial.x[2] >= 0.9 - 1e-6:
            break
        sol = trial
    return sol


def _errors(sol, src) -> tuple[np.ndarray, float, float, tuple[str, ...]]:
    """Standard errors of a least-squares fit to samples, the Student-t factor, the residual
    variance, and the flags: the Gauss-Newton errors, widened by sqrt((1 + rho) / (1 - rho))
    for the residuals' lag-1 correlation rho (a record holding other modes, a drift or
    coloured noise beside the mode; :func:`~pipeline.inference.ar1_inflation`), and flagged
    where rho exceeds what white residuals show. Refuses residuals correlated to rho = 1."""
    dof = sol.fun.size - sol.x.size
    s2 = float(sol.fun @ sol.fun / dof)
    se = np.sqrt(np.clip(np.diag(gauss_newton_covariance(sol.jac, s2)), 0, None))
    rho = lag_one(sol.fun)
    if rho <= white_limit(sol.fun.size):
        return se, t95(dof), s2, ()
    widen = ar1_inflation(rho)
    if not np.isfinite(widen):
        raise InputError("the decaying sinusoid's residuals are fully correlated (lag-1 "
                         f"{rho:.3f}): the record is not one mode in noise", src)
    return se * widen, t95(dof), s2, (
        f"CORRELATED RESIDUALS: lag-1 correlation {rho:.3f} over {sol.fun.size} samples (the "
        f"record holds more than one mode in white noise: other modes, a drift or coloured "
        f"noise); the interval is widened {widen:.3g} times for it; band-pass the mode or use "
        "the log decrement",)


def _switch_off_fit(rec: TimeRecord, t_all: np.ndarray, found: DecayResult) -> SineFitResult:
    """:func:`decaying_sinusoid_fit` of a forced-then-free record (see there)."""
    from pipeline.crlb import switch_off_decay

    src = rec.source or None
    t = t_all - t_all[0]
    y = np.asarray(rec.values, dtype=float)
    t_on = found.onset_s - t_all[0]
    fd = found.fd_hz
    before = t < t_on - 1.0 / fd
    wf = 2 * np.pi * fd
    basis = np.stack([np.cos(wf * t[before]), np.sin(wf * t[before]), np.ones(before.sum())], 1)
    (b0, c0, off0), *_ = np.linalg.lstsq(basis, y[before], rcond=None)
    x0 = np.array([b0, c0, fd, t_on, found.zeta, found.fn_hz, off0])
    amp = float(np.hypot(b0, c0))
    lo = np.array([-np.inf, -np.inf, 0.5 * fd, t[1], 1e-8, 0.5 * fd, -np.inf])
    hi = np.array([np.inf, np.inf, 2.0 * fd, t[-1] - 3.0 / fd, 0.9, 2.0 * fd, np.inf])
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)

    def resid(x):
        return switch_off_decay(t, x) - y

    sol = least_squares(resid, x0, jac="3-point", bounds=(lo, hi), x_scale=np.array(
        [amp, amp, fd * 1e-3, 0.1 / fd, max(found.zeta, 1e-4) * 0.1, fd * 1e-3, amp]),
        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=500)
    if not sol.success:
        raise InputError("the forced-then-free decay fit did not converge", src)
    se, q95, s2, flags = _errors(sol, src)
    b, c_, _, t_off, zeta, fn, off = (float(v) for v in sol.x)
    return SineFitResult(zeta=zeta, zeta_ci95=(zeta - q95 * se[4], zeta + q95 * se[4]),
                         fn_hz=fn, fn_ci95_hz=(fn - q95 * se[5], fn + q95 * se[5]),
                         amplitude=float(np.hypot(b, c_)), phase_rad=float(np.arctan2(-c_, b)),
                         offset=off, noise_rms=float(np.sqrt(s2)), n_samples=int(y.size),
                         start_s=float(t_all[0] + t_off), flags=flags)
