"""Modal frequencies found from a drive-point or transfer FRF: peak picking, then a modal fit.

Candidates are the local maxima of 20 log10 |H| standing at least ``prominence_db`` above their
surroundings on lines with coherence at least ``coherence_min``. Each is refined by the
single-mode transfer-function fit of :func:`pipeline.damping.fit.fit_modes` over the lines within
``width`` half-power bandwidths of the peak (at least ``min_lines`` lines each side), which gives
f_n and zeta with 95 % intervals.

A peak is a mode only where the data support it: every line across its half-power band must
have coherence of at least ``coherence_min`` (a mains harmonic that notches the coherence on two
lines is not a mode), and its single-mode fit must converge and stand above the noise. On an FRF
that states its window on random data, the coherence tested is what is left once the share
the window's leakage alone takes from the fitted mode is divided out (at 2 lines per half-power
band a Hann H1 of a clean mode has a coherence of about 0.8 at its peak). A peak
that fails either is not reported as a mode; it is listed in :attr:`ModeSearch.rejected` with
the reason. A mode whose half-power bandwidth is narrower than the line spacing is reported
with its frequency but a flag, and no damping: the lines do not resolve it.

This is how the Chapter 4 text's modal frequencies (lines 700, 750, 794) are found from the
accelerometer-over-drive recordings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.damping.chain import chain_of, smoothed
from pipeline.damping.fit import fit_modes, probe_modes
from pipeline.damping.lines import half_power_bounds
from pipeline.errors import InputError, listed
from pipeline.poles import pole_rad_s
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
    #: the band of its single-mode fit, Hz (not listed: the method says it)
    fit_band_hz: tuple[float, float] | None = None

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


#: A mode's fit band keeps at most this many lines, every k-th from the peak's (at +-3
#: half-power bandwidths, 33 lines per bandwidth). A fine FRF (51,200 lines) puts thousands
#: in one band: their fit took seconds, and a windowed estimate's neighbouring lines have
#: correlated errors (Hann, 50 % overlap: lag-one +0.45) that the fit reads as lack of fit.
#: Lines k apart are nearly independent; on a 358 Hz mode of 2,356 lines the fit at k = 12
#: gave the same fn and zeta within their intervals in 0.01 s instead of 4.6 s.
MAX_FIT_LINES = 200
#: The residual after the modes found is searched once more (a weaker mode on the flank of a
#: stronger one, 13 % apart, stands only 4 to 7 dB above the valley between them): within
#: PEEL_SPAN of a found mode's frequency (a flank), at least PEEL_GUARD of its half-power
#: bandwidths from it and from every peak already tried, where the residual is at least
#: PEEL_SHARE of |H| (a mode's own peak; the residual's noise about a zero of it is not).
PEEL_SPAN, PEEL_GUARD, PEEL_SHARE = 0.3, 2.0, 0.3


def _half_power_width(f: np.ndarray, mag: np.ndarray, i: int) -> float:
    lo, hi = half_power_bounds(mag, i)
    return float(f[hi] - f[lo])


def _fit_lines(sub: FRFRecord, lo: float, hi: float, f_peak: float) -> FRFRecord:
    """The lines of `sub` in lo..hi, every k-th counted from the peak's where they are more than
    :data:`MAX_FIT_LINES`."""
    band = sub.band(lo, hi)
    n = band.freq_hz.size
    if n <= MAX_FIT_LINES:
        return band
    k = -(-n // MAX_FIT_LINES)
    i = int(np.argmin(np.abs(band.freq_hz - f_peak)))
    return band._lines((np.arange(n) - i) % k == 0)


def _mode_terms(freq_hz: np.ndarray, peaks: list, motion_order: int) -> np.ndarray:
    """The found modes' own terms (their poles and modal constants, no residuals) on
    `freq_hz`, in the FRF's form."""
    s = 2j * np.pi * freq_hz
    g = np.zeros(freq_hz.size, complex)
    for _, m in peaks:
        wn = 2 * np.pi * m.fn_hz
        lam = complex(pole_rad_s(wn, m.zeta))
        g += m.modal_constant / (s - lam) + np.conj(m.modal_constant) / (s - np.conj(lam))
    return g * s ** motion_order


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
    from scipy.signal import find_peaks  # lazily: scipy.signal's import is heavy

    rule = dict(coherence_min=coherence_min, width=width, min_lines=min_lines)
    idx, props = find_peaks(20 * np.log10(np.maximum(mag, 1e-300)), prominence=prominence_db)
    found, rejected = [], []
    for i, p in zip(idx, props["prominences"]):
        _take(_candidate(sub, mag, int(i), float(p), **rule), found, rejected)
    if found:  # the residual of the modes found: a weaker mode on a stronger one's flank
        rest = np.abs(sub.h - _mode_terms(f, found, frf.motion_order or 0))
        more, props = find_peaks(20 * np.log10(np.maximum(rest, 1e-300)),
                                 prominence=prominence_db)
        modes = [m for _, m in found]
        near = [(m.fn_hz, PEEL_GUARD * 2 * m.zeta * m.fn_hz) for m in modes] + \
            [(f[i], PEEL_GUARD * _half_power_width(f, mag, i)) for i in idx]
        for i, p in zip(more, props["prominences"]):
            if rest[i] >= PEEL_SHARE * mag[i] and \
                    any(abs(f[i] - m.fn_hz) <= PEEL_SPAN * m.fn_hz for m in modes) and \
                    all(abs(f[i] - fc) > guard for fc, guard in near):
                _take(_candidate(sub, rest, int(i), float(p), **rule), found, rejected)
    out = _distinct(found, rejected)
    if not out:
        why = listed((f"{r.peak_hz:g} Hz: {r.reason}" for r in rejected), "; ")
        raise InputError(f"no resonance {prominence_db:g} dB above its surroundings in "
                         f"{f[0]:g}..{f[-1]:g} Hz" + (f" that the data support ({why})"
                                                     if why else ""), src)
    return tuple(sorted(out, key=lambda p: p.fn_hz)), tuple(rejected)


def _take(outcome, found: list, rejected: list) -> None:
    (found if isinstance(outcome, tuple) else rejected).append(outcome)


def _candidate(sub: FRFRecord, mag: np.ndarray, i: int, prominence: float, *,
               coherence_min: float, width: float, min_lines: int):
    """Peak `i` of `mag` (|H|, or the residual's after the modes found) as a mode: (Peak, its
    fitted mode), or the Rejected and why."""
    f = sub.freq_hz
    k_lo, k_hi = half_power_bounds(mag, i)
    chain = chain_of(sub)
    leaky = chain is not None and not chain.impact and sub.coherence is not None
    if sub.coherence is not None and not leaky:
        coh = sub.coherence[k_lo:k_hi + 1]
        if np.min(coh) < coherence_min:
            return Rejected(float(f[i]), prominence, (
                f"coherence {np.min(coh):.3g} below {coherence_min:g} on its half-power band "
                f"{f[k_lo]:g}..{f[k_hi]:g} Hz"))
    df = float(np.median(np.diff(f)))
    half = max(width * _half_power_width(f, mag, i), min_lines * df)
    lo, hi = max(f[i] - half, f[0]), min(f[i] + half, f[-1])
    lines = _fit_lines(sub, lo, hi, f[i])
    band = (lines.freq_hz[0], lines.freq_hz[-1])
    try:
        # a short probe first: a noise peak's fit fails there in a few hundred evaluations,
        # not after the full fit's 2,000 in its bounded search (a second a peak on a long FRF)
        probe_modes(lines, band, 1)
        res = fit_modes(lines, band, 1)
    except InputError as err:
        return Rejected(float(f[i]), prominence, f"its fit failed: {err.message}")
    m = res.modes[0]
    if leaky:
        coh = sub.coherence[k_lo:k_hi + 1]
        share = coh / _leakage_coherence(f, k_lo, k_hi, m, sub.motion_order or 0, chain)
        j = int(np.argmin(share))
        if share[j] < coherence_min:
            return Rejected(float(f[i]), prominence, (
                f"coherence {coh[j]:.3g}, {share[j]:.3g} of what the {chain.window} window's "
                f"leakage alone leaves, below {coherence_min:g} on its half-power band "
                f"{f[k_lo]:g}..{f[k_hi]:g} Hz"))
    flag = ""
    if 2 * m.zeta * m.fn_hz < df:
        flag = (f"half-power bandwidth {2 * m.zeta * m.fn_hz:.3g} Hz is narrower than the "
                f"line spacing {df:.3g} Hz: the lines do not resolve the damping")
    return Peak(fn_hz=m.fn_hz, fn_ci95_hz=m.fn_ci95_hz, zeta=None if flag else m.zeta,
                zeta_ci95=None if flag else m.zeta_ci95, peak_hz=float(f[i]),
                prominence_db=prominence, method=f"single-mode fit over {lo:g}..{hi:g} Hz",
                flag=flag, fit_band_hz=(float(lo), float(hi))), m


def _leakage_coherence(f: np.ndarray, k_lo: int, k_hi: int, mode, motion_order: int,
                       chain) -> np.ndarray:
    """The coherence that the window's leakage alone leaves to a windowed H1 of the fitted
    `mode` under white force, on lines `k_lo`..`k_hi` of `f`: |E Gxy|^2 / (Gxx E Gyy), the
    smoothed FRF's power over its smoothed power (Schmidt 1985). The fit's zeta, widened by
    the leakage, predicts less leakage than there is, so the test errs toward refusing."""
    def h(freq_hz):
        return _mode_terms(freq_hz, [(None, mode)], motion_order)

    lines = np.arange(k_hi - k_lo + 2) * (f[k_lo + 1] - f[k_lo]) + f[k_lo]  # >= 2, even
    cross = smoothed(h, lines, chain)
    power = smoothed(lambda freq_hz: np.abs(h(freq_hz)) ** 2, lines, chain).real
    return (np.abs(cross) ** 2 / power)[:-1]


def _distinct(found: list, rejected: list) -> list:
    """The modes of `found` ((Peak, fitted mode) pairs), one per mode: two peaks whose fits
    converge within half a half-power bandwidth of each other are one mode, kept once (the more
    prominent peak's fit); the other is listed in `rejected` saying so."""
    out = []
    for peak, m in sorted(found, key=lambda c: -c[0].prominence_db):
        same = next((q for q, n in out if abs(m.fn_hz - n.fn_hz) <= n.zeta * n.fn_hz), None)
        if same is None:
            out.append((peak, m))
        else:
            rejected.append(Rejected(peak.peak_hz, peak.prominence_db, (
                f"the same mode as the one at {same.fn_hz:.6g} Hz (its fit converged "
                f"{abs(m.fn_hz - same.fn_hz):.2g} Hz from it)")))
    return [peak for peak, _ in out]
