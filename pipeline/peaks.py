"""Modal frequencies found from a drive-point or transfer FRF: peak picking, then a modal fit.

Candidates are the local maxima of 20 log10 |H| standing at least ``prominence_db`` above their
surroundings on lines with coherence at least ``coherence_min``. Each is refined by the
single-mode transfer-function fit of :func:`pipeline.damping.fit.fit_modes` over the lines within
``width`` half-power bandwidths of the peak (at least ``min_lines`` lines each side), which gives
f_n and zeta with 95 % intervals.

A peak is a mode only where the data support it: every line across its half-power band must
have coherence of at least ``coherence_min`` (a mains harmonic that notches the coherence on two
lines is not a mode), and its single-mode fit must converge and stand above the noise. A peak
that fails either is not reported as a mode; it is listed in :attr:`ModeSearch.rejected` with
the reason. A mode whose half-power bandwidth is narrower than the line spacing is reported
with its frequency but a flag, and no damping: the lines do not resolve it.

This is how the Chapter 4 text's modal frequencies (lines 700, 750, 794) are found from the
accelerometer-over-drive recordings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.damping.fit import fit_modes
from pipeline.damping.lines import half_power_bounds
from pipeline.errors import InputError, listed
from pipeline.records import FRFRecord, fields_dict, plain


@dataclass(frozen=True)
class Peak:
    """One resonance found in an FRF (Hz; 95 % intervals); `flag` is '' or why its damping is
    not given."""

    fn_hz: float
    fn_ci95_hz: tuple[float, float]
    zeta: float | None
    peak_hz: float
    prominence_db: float
    method: str
    zeta_ci95: tuple[float, float] | None = None
    flag: str = ""

    def to_dict(self) -> dict:
        """The mode as ``pipeline modes`` lists it (JSON-ready; Hz, dB); ``flag`` only where
        set.

        Returns
        -------
        dict
            ``{"fn_hz", "fn_ci95_hz", "zeta", "zeta_ci95", "peak_hz", "prominence_db", "method"[, "flag"]}``.
        """
        out = {k: plain(getattr(self, k)) for k in ("fn_hz", "fn_ci95_hz", "zeta", "zeta_ci95",
                                                    "peak_hz", "prominence_db", "method")}
        return out | {"flag": self.flag} if self.flag else out


@dataclass(frozen=True)
class Rejected:
    """A peak of |H| that is not reported as a mode, and why."""

    peak_hz: float
    prominence_db: float
    reason: str

    def to_dict(self) -> dict:
        """Every field, JSON-ready (Hz, dB).

        Returns
        -------
        dict
            ``{"peak_hz", "prominence_db", "reason"}``.
        """
        return fields_dict(self)


def _half_power_width(f: np.ndarray, mag: np.ndarray, i: int) -> float:
    lo, hi = half_power_bounds(mag, i)
    return float(f[hi] - f[lo])


def find_modes(frf: FRFRecord, *, band_hz: tuple[float, float] | None = None,
               prominence_db: float = 10.0, coherence_min: float = 0.8, width: float = 3.0,
               min_lines: int = 6) -> tuple[Peak, ...]:
    """Resonances of `frf` in `band_hz`, lowest first (see :func:`search_modes`).

    Parameters
    ----------
    frf : FRFRecord
        The FRF.
    band_hz, prominence_db, coherence_min, width, min_lines
        As :func:`search_modes`.

    Returns
    -------
    tuple of Peak
        The resonances.
    """
    return search_modes(frf, band_hz=band_hz, prominence_db=prominence_db,
                        coherence_min=coherence_min, width=width, min_lines=min_lines)[0]


def search_modes(frf: FRFRecord, *, band_hz: tuple[float, float] | None = None,
                 prominence_db: float = 10.0, coherence_min: float = 0.8, width: float = 3.0,
                 min_lines: int = 6) -> tuple[tuple[Peak, ...], tuple[Rejected, ...]]:
    """Resonances of `frf` in `band_hz`, lowest first, and the peaks refused as modes.

    Parameters
    ----------
    frf : FRFRecord
        Any stated form (the single-mode fit depends on it).
    band_hz : (float, float), optional
        Search band, Hz (default: every line but 0 Hz).
    prominence_db : float
        Least prominence of a peak of 20 log10 |H|, dB.
    coherence_min : float
        Least coherence on every line of a mode's half-power band.
    width : float
        Half-width of a mode's fit band, in half-power bandwidths.
    min_lines : int
        Fewest lines each side of the peak in a mode's fit band.

    Returns
    -------
    peaks : tuple of Peak
        The resonances, lowest first.
    rejected : tuple of Rejected
        The peaks refused, with why.

    Raises
    ------
    InputError
        If the band lies outside the data or holds no resonance.
    """
    src = frf.source or None
    frf.require_form("the modal fit of each peak")
    f_all = frf.freq_hz
    if band_hz is not None and (band_hz[1] < f_all[0] or band_hz[0] > f_all[-1]):
        raise InputError(f"{band_hz=} lies outside the data {f_all[0]:g}..{f_all[-1]:g} Hz", src)
    sub = frf.band(*band_hz) if band_hz else frf
    sub, _ = sub.without_dc()
    f, mag = sub.freq_hz, np.abs(np.asarray(sub.h))
    db = 20 * np.log10(np.maximum(mag, 1e-300))
    from scipy.signal import find_peaks  # lazily: scipy.signal's import is heavy

    idx, props = find_peaks(db, prominence=prominence_db)
    prom = props["prominences"]
    df = float(np.median(np.diff(f)))
    out, rejected = [], []
    for i, p in zip(idx, prom):
        k_lo, k_hi = half_power_bounds(mag, i)
        if sub.coherence is not None:
            coh = sub.coherence[k_lo:k_hi + 1]
            if np.min(coh) < coherence_min:
                rejected.append(Rejected(float(f[i]), float(p), (
                    f"coherence {np.min(coh):.3g} below {coherence_min:g} on its half-power band "
                    f"{f[k_lo]:g}..{f[k_hi]:g} Hz")))
                continue
        half = max(width * _half_power_width(f, mag, i), min_lines * df)
        lo, hi = max(f[i] - half, f[0]), min(f[i] + half, f[-1])
        try:
            res = fit_modes(sub, (lo, hi), 1)
        except InputError as err:
            rejected.append(Rejected(float(f[i]), float(p), f"its fit failed: {err.message}"))
            continue
        m = res.modes[0]
        flag = ""
        if 2 * m.zeta * m.fn_hz < df:
            flag = (f"half-power bandwidth {2 * m.zeta * m.fn_hz:.3g} Hz is narrower than the "
                    f"line spacing {df:.3g} Hz: the lines do not resolve the damping")
        out.append(Peak(fn_hz=m.fn_hz, fn_ci95_hz=m.fn_ci95_hz,
                        zeta=None if flag else m.zeta,
                        zeta_ci95=None if flag else m.zeta_ci95,
                        peak_hz=float(f[i]), prominence_db=float(p),
                        method=f"single-mode fit over {lo:g}..{hi:g} Hz", flag=flag))
    if not out:
        why = listed((f"{r.peak_hz:g} Hz: {r.reason}" for r in rejected), "; ")
        raise InputError(f"no resonance {prominence_db:g} dB above its surroundings in "
                         f"{f[0]:g}..{f[-1]:g} Hz" + (f" that the data support ({why})"
                                                     if why else ""), src)
    return tuple(out), tuple(rejected)
