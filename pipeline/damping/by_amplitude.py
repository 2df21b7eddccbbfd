"""Damping against amplitude from a free decay: the decrement over bins of the envelope.

A joint, a polymer or an air-damped beam damps more at large amplitude than at small: its free
decay's log peaks bend rather than follow one line, and the decrement over the whole decay
reads as "more than one decaying component". Here the smoothed peaks of the decrement
(:func:`pipeline.damping.decay.decay_peaks`) are split into bins of equal span in log amplitude,
from the first peak down to the noise floor, and each bin's decrement is the (weighted)
least-squares slope of ln(peak) against cycle number over its peaks, as the whole decay's is.
Its 95 % interval: Student t on the larger of the bin's residual scatter (inflated for its serial
correlation) and the record's white noise propagated through the band-pass and the smoother.

The trend is the weighted least-squares line of the bins' zeta against ln(amplitude), weighted
by their inverse variances: a slope whose 95 % interval excludes zero is amplitude-dependent
damping; otherwise the bins agree with one zeta within their intervals. Neighbouring bins share
the smoother's memory at their common edge (a few peaks), which the line's interval neglects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.damping.decay import MIN_CYCLES, _line, _zeta, decay_peaks
from pipeline.damping.smoother import noise_covariance, propagated_se
from pipeline.errors import InputError
from pipeline.inference import t95
from pipeline.records import TimeRecord, fields_dict, plain

#: Fewest peaks in a bin (its decrement and the scatter's serial correlation need them).
MIN_BIN_PEAKS = 3 * MIN_CYCLES
#: Bins at most (fewer where the peaks do not fill them).
MAX_BINS = 6


@dataclass(frozen=True)
class AmplitudeBin:
    """One bin of the decay: its amplitude span and centre (geometric mean of its peaks, the
    record's unit), zeta with its 95 % interval, and its peaks."""

    amplitude: float
    amplitude_span: tuple[float, float]
    zeta: float
    zeta_ci95: tuple[float, float]
    n_peaks: int

    def to_dict(self) -> dict:
        """JSON-ready.

        Returns
        -------
        dict
            Every field.
        """
        return fields_dict(self)


@dataclass(frozen=True)
class AmplitudeDamping:
    """zeta over the amplitude of a free decay (:func:`damping_by_amplitude`)."""

    bins: tuple[AmplitudeBin, ...]
    #: d zeta / d ln(amplitude), and its 95 % interval
    slope: float
    slope_ci95: tuple[float, float]
    unit: str
    fd_hz: float

    @property
    def varies(self) -> bool:
        """Whether zeta changes with amplitude beyond the intervals (the slope's excludes 0)."""
        return self.slope_ci95[0] > 0 or self.slope_ci95[1] < 0

    def reading(self) -> str:
        """The result in one sentence, as the user acts on it.

        Returns
        -------
        str
            How zeta changes from the largest to the smallest amplitude, or that it does not.
        """
        hi, lo = self.bins[0], self.bins[-1]
        unit = "" if self.unit in ("", "1") else f" {self.unit}"  # "1": the file states none
        span = (f"zeta {hi.zeta:.4g} [{hi.zeta_ci95[0]:.4g}, {hi.zeta_ci95[1]:.4g}] at "
                f"{hi.amplitude:.3g}{unit} to {lo.zeta:.4g} [{lo.zeta_ci95[0]:.4g}, "
                f"{lo.zeta_ci95[1]:.4g}] at {lo.amplitude:.3g}{unit}")
        if not self.varies:
            return f"damping does not change with amplitude beyond its intervals: {span}"
        change = (lo.zeta / hi.zeta - 1) * 100
        return (f"amplitude-dependent damping: {span} ({change:+.0f} % as the decay falls "
                f"{hi.amplitude / lo.amplitude:.3g}-fold; d zeta / d ln A = {self.slope:.3g} "
                f"[{self.slope_ci95[0]:.3g}, {self.slope_ci95[1]:.3g}]); one zeta does not "
                "describe this decay, quote zeta at an amplitude")

    def to_dict(self) -> dict:
        """JSON-ready: the bins, the trend, and the reading.

        Returns
        -------
        dict
            ``{"bins", "slope_per_ln_amplitude", "slope_ci95", "varies", "reading", "unit"}``.
        """
        return {"bins": [b.to_dict() for b in self.bins], "slope_per_ln_amplitude": self.slope,
                "slope_ci95": plain(self.slope_ci95), "varies": self.varies,
                "reading": self.reading(), "unit": self.unit}


def _bin(iso, pk, keep: np.ndarray, covariance) -> AmplitudeBin:
    """The decrement of the peaks `keep` of `pk`, with its interval (`covariance`: the
    smoothed noise's, :func:`~pipeline.damping.smoother.noise_covariance`)."""
    cycles, height = pk.cycles[keep], pk.height[keep]
    wts = (height / height[0]) ** 2
    slope, _, se = _line(cycles, np.log(height), serial=True, weights=wts)
    se_n, _ = propagated_se(iso.sos, iso.sigma_raw, pk.step, pk.n_seg, pk.dt_d,
                            pk.f_hz / np.sqrt(1 - pk.zeta ** 2), pk.zeta, pk.r_var,
                            pk.pos[keep], height, cycles, wts, pk.f_hz, covariance)
    half = t95(cycles.size - 2) * max(se, se_n)
    delta = -slope
    return AmplitudeBin(amplitude=float(np.exp(np.mean(np.log(height)))),
                        amplitude_span=(float(height.min()), float(height.max())),
                        zeta=float(_zeta(delta)),
                        zeta_ci95=(float(_zeta(delta - half)), float(_zeta(delta + half))),
                        n_peaks=int(cycles.size))


def damping_by_amplitude(rec: TimeRecord, band_hz: tuple[float, float] | None = None,
                         n_bins: int | None = None) -> AmplitudeDamping:
    """zeta of a free decay over bins of its amplitude, with 95 % intervals, and whether it
    changes with amplitude (see the module docstring).

    Parameters
    ----------
    rec : TimeRecord
        The free decay.
    band_hz : (float, float), optional
        Band of the mode, Hz (as :func:`~pipeline.damping.decay.log_decrement`).
    n_bins : int, optional
        Bins (default: as many as hold MIN_BIN_PEAKS peaks each, at most MAX_BINS).

    Returns
    -------
    AmplitudeDamping
        The bins, largest amplitude first, and the trend.

    Raises
    ------
    InputError
        A record without a free decay (as the decrement), or too few peaks for two bins.

    Examples
    --------
    >>> from pipeline import read_time, damping_by_amplitude
    >>> res = damping_by_amplitude(read_time("raw/5.2/mode1_uncontrolled_decay.uff"), (0.9, 2.0))
    >>> len(res.bins), res.varies
    (6, False)
    """
    src = rec.source or None
    if n_bins is not None and n_bins < 2:
        raise InputError(f"{n_bins=} must be at least 2")
    iso, _, _, pk, _ = decay_peaks(rec, band_hz)
    n = pk.cycles.size
    most = n // MIN_BIN_PEAKS
    if most < 2:
        raise InputError(f"{n} peaks of decay above the noise floor: too few for two amplitude "
                         f"bins of {MIN_BIN_PEAKS} (a longer or cleaner decay)", src)
    n_bins = min(n_bins or MAX_BINS, most)
    log_h = np.log(pk.height)
    edges = np.linspace(log_h.max(), log_h.min(), n_bins + 1)
    which = np.clip(np.searchsorted(-edges, -log_h, side="right") - 1, 0, n_bins - 1)
    groups = [np.flatnonzero(which == b) for b in range(n_bins)]
    # a bin with too few peaks (the decay's fast start spans the top bins in few cycles) joins
    # its neighbour towards the tail
    merged: list[np.ndarray] = []
    carry = np.zeros(0, dtype=int)
    for g in groups:
        carry = np.concatenate([carry, g])
        if carry.size >= MIN_BIN_PEAKS:
            merged.append(carry)
            carry = np.zeros(0, dtype=int)
    if carry.size:
        merged[-1] = np.concatenate([merged[-1], carry]) if merged else carry
    if len(merged) < 2:
        raise InputError(f"the decay's {n} peaks fill fewer than two amplitude bins of "
                         f"{MIN_BIN_PEAKS}", src)
    covariance = noise_covariance(iso.sos, iso.sigma_raw, pk.step, pk.n_seg, pk.dt_d,
                                  pk.f_hz / np.sqrt(1 - pk.zeta ** 2), pk.zeta, pk.r_var)
    bins = tuple(_bin(iso, pk, g, covariance) for g in merged)
    z = np.array([b.zeta for b in bins])
    se = np.array([(b.zeta_ci95[1] - b.zeta_ci95[0]) / (2 * t95(b.n_peaks - 2)) for b in bins])
    x = np.log([b.amplitude for b in bins])
    w = 1.0 / se ** 2
    dx = x - np.average(x, weights=w)
    slope = float(np.sum(w * dx * z) / np.sum(w * dx ** 2))  # weighted least squares
    slope_se = float(1.0 / np.sqrt(np.sum(w * dx ** 2)))  # from the bins' own errors
    if len(bins) > 2:  # or from the line's scatter about them, where that is larger
        slope_se = max(slope_se, _line(x, z, weights=w)[2])
    q = t95(len(bins) - 2) if len(bins) > 2 else 1.96
    return AmplitudeDamping(bins=bins, slope=float(slope),
                            slope_ci95=(float(slope - q * slope_se), float(slope + q * slope_se)),
                            unit=rec.unit, fd_hz=float(pk.f_hz))
