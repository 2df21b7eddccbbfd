"""FRFs with coherence from force and response time records, as analyzers estimate them.

:func:`estimate_frfs` takes one input (reference) record and any number of output records
sampled with it, and returns one :class:`~pipeline.records.FRFRecord` per output. The FRF's
settings say how it was made (``estimator``, ``window``, ``segment_n``, ``overlap``,
``averages``, ``exp_tau_s``...), so that the estimators downstream, and the UFF file written
from it, know the measurement chain:

- ``h1``, ``h2``, ``hv``: Welch segments, windowed and overlapped (:mod:`.welch`), or with
  ``impact=True`` one segment per hammer hit with force and exponential windows (:mod:`.impact`);
- ``lpm``: the local polynomial method on the whole record (:mod:`.lpm`), with no window. Its
  line variance is written as the coherence that gives it through Bendat and Piersol's Eq. 9.90
  with ``averages = dof + 1``, so that every reader of coherence and averages gets it back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from pipeline.errors import InputError
from pipeline.poles import damped_rad_s
from pipeline.records import FRFRecord, TimeRecord
from pipeline.spectral.impact import Hit, default_segment, impact_spectra
from pipeline.spectral.lpm import HALF_N, lpm
from pipeline.spectral.welch import ESTIMATORS, WINDOWS, check_segment, frf_of, welch_spectra

__all__ = ["FRFSettings", "FRFEstimate", "Hit", "estimate_frfs", "exponential_correction"]

#: The LPM's lines: one estimate per local window of its own (2 HALF_N + 1 lines of the record's
#: DFT), so that neighbouring estimates share no data and their errors are independent.
LPM_STEP = 2 * HALF_N + 1

#: Impact windows: the force window with an exponential one on both channels, or none.
IMPACT_WINDOWS = ("force-exponential", "rect")


@dataclass(frozen=True)
class FRFSettings:
    """How to estimate the FRFs.

    Parameters
    ----------
    estimator : {"h1", "h2", "hv", "lpm"}
        The estimator.
    window : {"hann", "flattop", "rect", "force-exponential"}
        The segments' window (``force-exponential`` or ``rect`` for impact tests).
    segment_n : int, optional
        Samples per segment (or hit); by default an eighth of the record as a power of two
        (random), or the shortest span between hits (impact).
    overlap : float
        Fraction of a segment shared by neighbouring segments (random excitation).
    impact : bool
        One segment per hammer hit, found by the trigger.
    trigger : float
        Impact trigger level, a fraction of the largest |force|.
    pretrigger_s : float, optional
        Impact pre-trigger, s; by default 1 % of the segment (at least 4 samples).
    exp_tau_s : float, optional
        The exponential window's time constant, s; by default a quarter of the segment.
    """

    estimator: str = "h1"
    window: str | None = None
    segment_n: int | None = None
    overlap: float = 0.5
    impact: bool = False
    trigger: float = 0.1
    pretrigger_s: float | None = None
    exp_tau_s: float | None = None

    def __post_init__(self) -> None:
        if self.estimator not in ESTIMATORS + ("lpm",):
            raise InputError(f"--estimator {self.estimator} is not one of h1, h2, hv, lpm")
        windows = IMPACT_WINDOWS if self.impact else tuple(WINDOWS)
        window = self.window or windows[0]
        if window not in windows:
            raise InputError(f"--window {window} is not one for {'impact' if self.impact else 'random'}"
                             f" excitation; use {', '.join(windows)}")
        if self.impact and self.estimator == "lpm":
            raise InputError("--estimator lpm takes one record of random excitation, not --impact")
        if not 0 < self.trigger < 1:
            raise InputError(f"--trigger {self.trigger:g} must lie in (0, 1)")
        for name in ("pretrigger_s", "exp_tau_s"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value > 0):
                raise InputError(f"{name}={value} must be positive")
        object.__setattr__(self, "window", window)


@dataclass(frozen=True)
class FRFEstimate:
    """The FRFs of one estimation, and its hits where it was an impact test.

    Parameters
    ----------
    frfs : tuple of FRFRecord
        One per output, in the order given.
    hits : tuple of Hit
        Every hit found (impact), used or refused with its reason.
    settings : dict of str to str
        How the FRFs were made (also in each FRF's settings).
    """

    frfs: tuple[FRFRecord, ...]
    hits: tuple[Hit, ...] = ()
    settings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The estimation as a JSON-ready dict.

        Returns
        -------
        dict
            Settings, the number of FRFs, their lines and spacing, the hits (no FRF values).
        """
        return {"settings": dict(self.settings), "n_frf": len(self.frfs),
                "lines": int(self.frfs[0].freq_hz.size),
                "df_hz": float(self.frfs[0].freq_hz[1] - self.frfs[0].freq_hz[0]),
                "hits": [h.to_dict() for h in self.hits]}


def _check_channels(force: TimeRecord, responses: Sequence[TimeRecord]) -> None:
    if not responses:
        raise InputError("give at least one --output channel")
    for r in responses:
        src = r.source or None
        if r.values.size != force.values.size:
            raise InputError(f"channel {r.channel.name!r} has {r.values.size} samples, the input "
                             f"{force.channel.name!r} {force.values.size}", src)
        if abs(r.dt_s - force.dt_s) > 1e-9 * force.dt_s or \
                abs(r.t0_s - force.t0_s) > 0.5 * force.dt_s:
            raise InputError(f"channel {r.channel.name!r} is not sampled with the input "
                             f"{force.channel.name!r} (dt {r.dt_s:g} s against {force.dt_s:g} s, "
                             f"start {r.t0_s:g} s against {force.t0_s:g} s)", src)


def estimate_frfs(force: TimeRecord, responses: Sequence[TimeRecord],
                  settings: FRFSettings = FRFSettings()) -> FRFEstimate:
    """FRFs from the input record `force` to each of `responses`, with coherence.

    Parameters
    ----------
    force : TimeRecord
        The input (reference) channel: a force, or a drive voltage.
    responses : sequence of TimeRecord
        The outputs, sampled with `force`.
    settings : FRFSettings
        The estimator and its settings.

    Returns
    -------
    FRFEstimate
        One FRF per output, their settings and the hits.

    Raises
    ------
    InputError
        Channels not sampled together, a segment that does not fit, no usable hit.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline import Channel, FRFSettings, TimeRecord, estimate_frfs
    >>> f = np.random.default_rng(0).standard_normal(8192)
    >>> force = TimeRecord(0.0, 1e-3, f, Channel("hammer", "force"))
    >>> tip = TimeRecord(0.0, 1e-3, 2.0 * f, Channel("tip", "acceleration"))
    >>> frf = estimate_frfs(force, [tip], FRFSettings(segment_n=1024)).frfs[0]
    >>> frf.form, frf.n_averages, round(float(frf.h[10].real), 9)
    ('accelerance', 15, 2.0)
    """
    _check_channels(force, responses)
    x = force.values
    y = np.stack([r.values for r in responses])
    fs_hz, src = force.fs_hz, force.source or None
    hits: list[Hit] = []
    words = {"estimator": settings.estimator}
    if settings.estimator == "lpm":
        est = lpm(x, y, fs_hz=fs_hz, step=LPM_STEP)
        freq = est.freq_hz
        h = est.h
        with np.errstate(divide="ignore", invalid="ignore"):
            coh = 1.0 / (1.0 + est.dof * est.var_h / np.abs(h) ** 2)
        n_avg = est.dof + 1
        words.update(window="none", lpm_dof=str(est.dof))
    else:
        sp, hits, words = _spectra(x, y, force, responses, settings, words)
        h, coh = frf_of(sp, settings.estimator)
        freq, h, coh = sp.freq_hz[1:], h[:, 1:], coh[:, 1:]
        n_avg = sp.n_averages
    words["averages"] = str(n_avg)
    bad = ~np.isfinite(h) | ~np.isfinite(coh)
    if bad.any():
        o, k = (int(v[0]) for v in np.nonzero(bad))
        raise InputError(f"the {settings.estimator} estimate of {responses[o].channel.name!r} "
                         f"is not finite at {freq[k]:g} Hz (no input power on that line)", src)
    frfs = tuple(FRFRecord(freq_hz=freq, h=h[o], response=r.channel, reference=force.channel,
                           coherence=coh[o] if n_avg > 1 else None, n_averages=n_avg,
                           source=r.source,
                           settings=dict(words, source=r.origin))
                 for o, r in enumerate(responses))
    return FRFEstimate(frfs=frfs, hits=tuple(hits), settings=words)


def _spectra(x, y, force, responses, settings: FRFSettings, words: dict):
    """The averaged spectra of a Welch or impact estimate, its hits and its settings' words."""
    fs_hz, src = force.fs_hz, force.source or None
    if not settings.impact:
        n = settings.segment_n or 2 ** int(np.floor(np.log2(max(x.size // 8, 8))))
        overlap_n = check_segment(x.size, n, settings.overlap, src)
        sp = welch_spectra(x, y, fs_hz=fs_hz, segment_n=n, overlap_n=overlap_n,
                           window=settings.window)
        words.update(window=settings.window, segment_n=str(n),
                     overlap=f"{overlap_n / n:.6g}")
        return sp, [], words
    pre_guess = 4 if settings.pretrigger_s is None else int(round(settings.pretrigger_s * fs_hz))
    n = settings.segment_n or default_segment(x, settings.trigger, pre_guess)
    pre = (max(4, int(round(0.01 * n))) if settings.pretrigger_s is None else pre_guess)
    check_segment(x.size, n, 0.0, src)
    tau = None
    if settings.window == "force-exponential":
        tau = settings.exp_tau_s or n / fs_hz / 4
    names = [force.channel.name] + [r.channel.name for r in responses]
    sp, hits = impact_spectra(x, y, names, fs_hz=fs_hz, segment_n=n, pretrigger_n=pre,
                              trigger=settings.trigger, exp_tau_s=tau)
    if sp is None:
        reasons = "; ".join(f"{h.t_s:.4g} s: {h.refused}" for h in hits) or "no hit found"
        raise InputError(f"no usable hit ({reasons})", src)
    words.update(window=settings.window, segment_n=str(n), pretrigger_n=str(pre),
                 trigger=f"{settings.trigger:g}", hits=str(sp.n_averages),
                 refused_hits=str(sum(1 for h in hits if h.refused)))
    if tau is not None:
        words["exp_tau_s"] = f"{tau:.9g}"
    return sp, hits, words


def exponential_correction(fn_hz: float, zeta: float, exp_tau_s: float) -> tuple[float, float]:
    """The natural frequency and damping ratio of a pole estimated through an exponential
    window ``exp(-t / tau)``, with the window's damping removed.

    The window moves the pole s = -zeta omega_n + j omega_d to s - 1/tau: omega_d is kept,
    and the real part loses 1/tau (Ewins, *Modal Testing*, Section 3.10).

    Parameters
    ----------
    fn_hz, zeta : float
        The estimated pole.
    exp_tau_s : float
        The window's time constant, s.

    Returns
    -------
    fn_hz, zeta : float
        The structure's pole.
    """
    wn = 2 * np.pi * fn_hz
    sigma = zeta * wn - 1.0 / exp_tau_s
    wd = damped_rad_s(wn, zeta)
    w0 = float(np.hypot(sigma, wd))
    return w0 / (2 * np.pi), float(sigma / w0)
