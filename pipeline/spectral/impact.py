"""Impact testing: hits found by a trigger on the force, one segment per hit, force and
exponential windows, per-hit spectra averaged.

A hit starts where the force first reaches ``trigger`` times the record's largest force; its
segment begins ``pretrigger_n`` samples earlier. Each channel loses the mean of its pre-trigger
samples (a sensor's DC). The force window keeps the pulse (until the force stays below the
trigger level, plus as long again) and zeroes the rest; the exponential window
``exp(-t / tau)`` from the segment's start is applied to both channels, so that it moves every
pole by exactly -1/tau in its real part and leaves the residues as they were: the added damping
ratio is ``1 / (omega_n tau)`` (Eq. 7.3 of Ewins, *Modal Testing*, 2nd ed., Section 3.10),
which the estimators remove (:func:`pipeline.spectral.exponential_correction`).

A hit is left out, with its reason, where the force rises above the trigger level again after
the force window (a double hit), where a channel stays at its largest value for 3 samples or
more (clipped: an overload), or where its segment runs past the record's end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.errors import InputError
from pipeline.spectral.welch import Spectra

#: Samples of a hit at its channel's largest |value| that make the hit clipped (an unclipped
#: record reaches its largest value once).
CLIP_RUN = 3


@dataclass(frozen=True)
class Hit:
    """One hit of the hammer.

    Parameters
    ----------
    t_s : float
        Time the force reached the trigger level, s.
    peak : float
        Largest |force| in the hit's force window, SI.
    refused : str
        Why the hit is left out of the average ("" where it is used).
    """

    t_s: float
    peak: float
    refused: str = ""

    def to_dict(self) -> dict:
        """The hit as a JSON-ready dict.

        Returns
        -------
        dict
            ``t_s``, ``peak`` and ``refused``.
        """
        return {"t_s": self.t_s, "peak": self.peak, "refused": self.refused}


def trigger_indices(force: np.ndarray, trigger: float, min_gap_n: int) -> np.ndarray:
    """Samples where |force| first reaches `trigger` x its largest value, at least `min_gap_n`
    samples after the previous one.

    Parameters
    ----------
    force : ndarray, shape (n,)
        The force samples.
    trigger : float
        The level, a fraction of max |force| in (0, 1).
    min_gap_n : int
        Samples after a trigger in which no new trigger starts.

    Returns
    -------
    ndarray of int
        The trigger samples.
    """
    above = np.abs(force) >= trigger * np.max(np.abs(force))
    rising = np.flatnonzero(above & ~np.concatenate([[False], above[:-1]]))
    out: list[int] = []
    for i in rising:
        if not out or i - out[-1] >= min_gap_n:
            out.append(int(i))
    return np.asarray(out, dtype=int)


def _clipped(seg: np.ndarray, full: float) -> bool:
    return int(np.count_nonzero(np.abs(seg) >= full * (1 - 1e-12))) >= CLIP_RUN


def _pulse_end(f: np.ndarray, start: int, level: float) -> int:
    below = np.flatnonzero(np.abs(f[start:]) < level)
    return start + (int(below[0]) if below.size else f.size - start)


def _hit(x, y, names, i0, *, segment_n, pre_n, trigger, full, fs_hz):
    """One hit's verdict, and its windowed force and response segments where it is used."""
    s = i0 - pre_n
    if s < 0 or s + segment_n > x.size:
        part = "start" if s < 0 else "end"
        return Hit(i0 / fs_hz, float(np.max(np.abs(x[max(s, 0):i0 + 1]))),
                   f"its segment runs past the record's {part}"), None
    f = x[s:s + segment_n] - np.mean(x[s:i0]) if pre_n else x[s:s + segment_n].copy()
    r = y[:, s:s + segment_n] - (np.mean(y[:, s:i0], axis=1, keepdims=True) if pre_n else 0.0)
    end = _pulse_end(f, pre_n, trigger * np.max(np.abs(f)))
    width = 2 * end - pre_n
    peak = float(np.max(np.abs(f[:width])))
    hit = Hit(i0 / fs_hz, peak)
    for name, seg, fs in zip(names, np.concatenate([x[None, s:s + segment_n],
                                                    y[:, s:s + segment_n]]), full):
        if _clipped(seg, fs):
            return Hit(hit.t_s, peak, f"overload: {name} is clipped"), None
    if width < segment_n and np.any(np.abs(f[width:]) >= trigger * peak):
        later = width + int(np.flatnonzero(np.abs(f[width:]) >= trigger * peak)[0])
        return Hit(hit.t_s, peak, f"double hit ({(later - pre_n) / fs_hz * 1e3:.3g} ms after "
                                  "the first)"), None
    f[min(width, segment_n):] = 0.0  # the force window
    return hit, (f, r)


def impact_spectra(x: np.ndarray, y: np.ndarray, names: list[str], *, fs_hz: float,
                   segment_n: int, pretrigger_n: int, trigger: float,
                   exp_tau_s: float | None) -> tuple[Spectra | None, list[Hit]]:
    """Averaged spectra over the usable hits of an impact record.

    Parameters
    ----------
    x : ndarray, shape (n,)
        The force.
    y : ndarray, shape (c, n)
        The responses.
    names : list of str
        The channels' names, force first (named in a clipped hit's reason).
    fs_hz : float
        Sampling rate, Hz.
    segment_n, pretrigger_n : int
        Samples per hit, and before its trigger.
    trigger : float
        Trigger level, a fraction of the largest |force|.
    exp_tau_s : float or None
        The exponential window's time constant, s (None: no exponential window).

    Returns
    -------
    spectra : Spectra or None
        Unscaled averaged spectra; None where no hit is usable.
    hits : list of Hit
        Every hit, used or refused.
    """
    full = [float(np.max(np.abs(v))) for v in np.concatenate([x[None], y])]
    hits, used = [], []
    for i0 in trigger_indices(x, trigger, segment_n - pretrigger_n):
        hit, segs = _hit(x, y, names, int(i0), segment_n=segment_n, pre_n=pretrigger_n,
                         trigger=trigger, full=full, fs_hz=fs_hz)
        hits.append(hit)
        if segs is not None:
            used.append(segs)
    if not used:
        return None, hits
    w = (np.ones(segment_n) if exp_tau_s is None else
         np.exp(-np.arange(segment_n) / (fs_hz * exp_tau_s)))
    fx = np.fft.rfft(np.stack([f for f, _ in used]) * w, axis=-1)
    fy = np.fft.rfft(np.stack([r for _, r in used]) * w, axis=-1)
    sp = Spectra(freq_hz=np.fft.rfftfreq(segment_n, 1.0 / fs_hz),
                 gxx=np.mean(np.abs(fx) ** 2, axis=0), gyy=np.mean(np.abs(fy) ** 2, axis=0),
                 gxy=np.mean(np.conj(fx)[:, None, :] * fy, axis=0), n_averages=len(used))
    return sp, hits


def default_segment(x: np.ndarray, trigger: float, pretrigger_n: int) -> int:
    """The longest segment the hits allow: the shortest span from one hit's pre-trigger to the
    next hit's, or to the record's end. Spans under a quarter of the median span (a double hit's
    second pulse) do not count.

    Parameters
    ----------
    x : ndarray, shape (n,)
        The force.
    trigger : float
        Trigger level, a fraction of the largest |force|.
    pretrigger_n : int
        Samples before a trigger.

    Returns
    -------
    int
        Samples.

    Raises
    ------
    InputError
        Where the force has no hit.
    """
    starts = trigger_indices(x, trigger, 1)
    if not starts.size:
        raise InputError("the force has no hit above the trigger level")
    spans = np.diff(np.concatenate([starts, [x.size + pretrigger_n]]))
    return int(spans[spans >= 0.25 * np.median(spans)].min())
