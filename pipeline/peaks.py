"""Modal frequencies found from a drive-point or transfer FRF: peak picking, then a modal fit.

Candidates are the local maxima of 20 log10 |H| standing at least ``prominence_db`` above their
surroundings on lines with coherence at least ``coherence_min``. Each is refined by the
single-mode transfer-function fit of :func:`pipeline.damping.fit.fit_modes` over the lines within
``width`` half-power bandwidths of the peak (at least ``min_lines`` lines each side), which gives
f_n and zeta with 95 % intervals; where the fit fails the peak line is reported with an interval
of one line spacing and the reason.

This is how the Chapter 4 text's modal frequencies (lines 700, 750, 794) are found from the
accelerometer-over-drive recordings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.damping.fit import fit_modes, half_power_bounds
from pipeline.errors import InputError
from pipeline.records import FRFRecord


@dataclass(frozen=True)
class Peak:
    """One resonance found in an FRF."""

    fn_hz: float
    fn_ci95_hz: tuple[float, float]
    zeta: float | None
    peak_hz: float
    prominence_db: float
    method: str


def _half_power_width(f: np.ndarray, mag: np.ndarray, i: int) -> float:
    lo, hi = half_power_bounds(mag, i)
    return float(f[hi] - f[lo])


def find_modes(frf: FRFRecord, *, band_hz: tuple[float, float] | None = None,
               prominence_db: float = 10.0, coherence_min: float = 0.8, width: float = 3.0,
               min_lines: int = 6) -> tuple[Peak, ...]:
    """Resonances of `frf` in `band_hz`, lowest first.

    Raises
    ------
    InputError
        If the band lies outside the data or holds no resonance.
    """
    src = frf.source or None
    f_all = frf.freq_hz
    if band_hz is not None and (band_hz[1] < f_all[0] or band_hz[0] > f_all[-1]):
        raise InputError(f"{band_hz=} lies outside the data {f_all[0]:g}..{f_all[-1]:g} Hz", src)
    sub = frf.band(*band_hz) if band_hz else frf
    f, mag = sub.freq_hz, np.abs(np.asarray(sub.h))
    db = 20 * np.log10(np.maximum(mag, 1e-300))
    from scipy.signal import find_peaks  # lazily: scipy.signal's import is heavy

    idx, props = find_peaks(db, prominence=prominence_db)
    if sub.coherence is not None:
        ok = sub.coherence[idx] >= coherence_min
        idx, prom = idx[ok], props["prominences"][ok]
    else:
        prom = props["prominences"]
    if idx.size == 0:
        raise InputError(f"no resonance {prominence_db:g} dB above its surroundings in "
                         f"{f[0]:g}..{f[-1]:g} Hz", src)
    df = float(np.median(np.diff(f)))
    out = []
    for i, p in zip(idx, prom):
        half = max(width * _half_power_width(f, mag, i), min_lines * df)
        lo, hi = max(f[i] - half, f[0]), min(f[i] + half, f[-1])
        try:
            res = fit_modes(sub, (lo, hi), 1)
            m = res.modes[0]
            out.append(Peak(fn_hz=m.fn_hz, fn_ci95_hz=m.fn_ci95_hz, zeta=m.zeta,
                            peak_hz=float(f[i]), prominence_db=float(p),
                            method=f"single-mode fit over {lo:g}..{hi:g} Hz"))
        except InputError as err:
            out.append(Peak(fn_hz=float(f[i]), fn_ci95_hz=(float(f[i] - df), float(f[i] + df)),
                            zeta=None, peak_hz=float(f[i]), prominence_db=float(p),
                            method=f"peak line (the fit failed: {err.message})"))
    return tuple(out)
