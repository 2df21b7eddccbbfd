"""Enhanced frequency domain decomposition (EFDD; Brincker, Ventura and Andersen 2001) of
ambient responses, with jackknife intervals (``pipeline oma --method fdd``; docs/oma.md).

Each mode is a peak of the first singular value of the responses' spectral density matrix
(Welch). Its bell, the lines around the peak weighted by their first singular vector's MAC with
the peak's (:data:`MAC_BELL`), is the mode's single-degree-of-freedom spectrum; summed as
positive frequencies it gives the mode's analytic correlation function, whose log envelope and
phase have the decay rate and the damped frequency as slopes (fitted over :data:`ENVELOPE`,
the Hann window's lag window divided out first). The intervals are the delete-one-block
jackknife's over blocks of consecutive segments, the whole estimate made again without each
block; Student t with blocks - 1 degrees of freedom.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.signal import find_peaks

from pipeline.errors import InputError
from pipeline.inference import t95

#: The MAC with the peak's singular vector over which the bell's lines are weighted from 0 to
#: 1 (Brincker et al. 2001 keep the lines above 0.8, all alike).
MAC_BELL = (0.7, 0.9)
#: The shares of its start over which the correlation's envelope is fitted, its weight rising
#: from 0 to 1 between the first two and falling back between the last two: above them the
#: bell's edges ripple it, below them the noise does.
ENVELOPE = (0.9, 0.75, 0.35, 0.25)
#: The fewest lines of a bell.
MIN_BELL_LINES = 5
#: A peak of the first singular value counts if it stands this many dB above its surroundings.
PROMINENCE_DB = 3.0
#: Blocks of segments for the jackknife by default, and the fewest.
N_BLOCKS, MIN_BLOCKS = 20, 5
#: Segments a block holds at least: neighbouring blocks share half a segment (50 % overlap),
#: so with fewer the blocks are not independent enough for the jackknife.
SEGMENTS_PER_BLOCK = 4
#: The matrix is kept from the band's ends divided and multiplied by this (within 0 Hz and the
#: Nyquist frequency): a bell may reach past the band, and the blocks' matrices are the
#: estimator's memory (lines x channels^2 x blocks).
BELL_MARGIN = 1.5
#: Lines of the spectral density matrix over the band at least (the bells' resolution).
BAND_LINES = 400


@dataclass(frozen=True)
class Spectra:
    """The spectral density matrix of the responses over the band and :data:`BELL_MARGIN`
    beyond it (a bell may reach past the band, where the peaks are sought): the full record's
    (`g`, lines x channels x channels) and each block's sum of segments (`blocks`), with the
    segments per block."""

    freq_hz: np.ndarray
    g: np.ndarray
    blocks: np.ndarray
    counts: np.ndarray
    segment_n: int
    fs_hz: float
    band_hz: tuple[float, float]

    @cached_property
    def first(self) -> tuple[np.ndarray, np.ndarray]:
        """The first singular value and vector of every line (computed once)."""
        return _first(self.g)

    @cached_property
    def replicates(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """:attr:`first` without each block in turn, for the jackknife (computed once)."""
        return [_first(self.without(b)) for b in range(self.blocks.shape[0])]

    def without(self, b: int) -> np.ndarray:
        """The matrix of every segment but block `b`'s.

        Parameters
        ----------
        b : int
            The block left out.

        Returns
        -------
        ndarray, shape (lines, channels, channels)
            The spectral density matrix without it.
        """
        total = self.blocks.sum(axis=0) - self.blocks[b]
        return total / (self.counts.sum() - self.counts[b])


def spectra(y: np.ndarray, fs_hz: float, band_hz: tuple[float, float],
            n_blocks: int | None = None) -> Spectra:
    """The Welch estimate of `y`'s spectral density matrix in `band_hz`, kept per block.

    Parameters
    ----------
    y : ndarray, shape (channels, samples)
        The responses.
    fs_hz : float
        Sampling rate, Hz.
    band_hz : (float, float)
        The band, Hz.
    n_blocks : int, optional
        Blocks of consecutive segments for the jackknife (default :data:`N_BLOCKS`, fewer
        where the record holds fewer than two segments each, down to :data:`MIN_BLOCKS`).

    Returns
    -------
    Spectra

    Raises
    ------
    InputError
        A record too short for the band's resolution over the blocks.
    """
    n = 2 ** int(np.ceil(np.log2(fs_hz * BAND_LINES / (band_hz[1] - band_hz[0]))))
    n_seg = 2 * y.shape[1] // n - 1
    if n_blocks is None:
        n_blocks = max(MIN_BLOCKS, min(N_BLOCKS, n_seg // SEGMENTS_PER_BLOCK))
    if n_seg < SEGMENTS_PER_BLOCK * n_blocks:
        raise InputError(f"the record's {y.shape[1] / fs_hz:.4g} s hold {max(n_seg, 0)} "
                         f"segments of {n / fs_hz:.4g} s (for {BAND_LINES} lines over the band); "
                         f"the jackknife's {n_blocks} blocks need {SEGMENTS_PER_BLOCK * n_blocks}: a longer "
                         "record, a wider band or fewer blocks")
    w = np.hanning(n + 1)[:-1]  # periodic Hann, as scipy.signal.csd's
    freq = np.fft.rfftfreq(n, 1 / fs_hz)
    keep = np.flatnonzero((freq > band_hz[0] / BELL_MARGIN) & (freq < band_hz[1] * BELL_MARGIN)
                          & (freq > 0) & (freq < fs_hz / 2))
    starts = np.arange(n_seg) * (n // 2)
    scale = 2.0 / (fs_hz * np.sum(w ** 2))  # one-sided density
    owner = np.minimum(np.arange(n_seg) * n_blocks // n_seg, n_blocks - 1)
    blocks = np.zeros((n_blocks, keep.size, y.shape[0], y.shape[0]), dtype=complex)
    for s, b in zip(starts, owner):
        seg = y[:, s:s + n]
        x = np.fft.rfft((seg - seg.mean(axis=1, keepdims=True)) * w, axis=1)[:, keep]
        blocks[b] += scale * np.einsum("if,jf->fij", x, x.conj())
    counts = np.bincount(owner, minlength=n_blocks).astype(float)
    return Spectra(freq[keep], blocks.sum(axis=0) / n_seg, blocks, counts, n, fs_hz,
                   (float(band_hz[0]), float(band_hz[1])))


def lag_window(n: int) -> np.ndarray:
    """The periodic Hann window's autocorrelation over lags 0 .. n/2, 1 at lag 0: what a Welch
    estimate's inverse transform is the true correlation multiplied by.

    Parameters
    ----------
    n : int
        The segment's samples.

    Returns
    -------
    ndarray, shape (n // 2 + 1,)
        The lag window.
    """
    w = np.hanning(n + 1)[:-1]
    c = np.fft.irfft(np.abs(np.fft.rfft(w, 2 * n)) ** 2)[: n // 2 + 1]
    return c / c[0]


def _first(g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The first singular value and vector of each line's matrix (lines first): its largest
    eigenvalue and eigenvector, the matrix being Hermitian and positive semi-definite."""
    w, v = np.linalg.eigh(g)
    return w[:, -1], v[:, :, -1]


def _bell(s1: np.ndarray, u1: np.ndarray, k0: int) -> tuple[np.ndarray, np.ndarray]:
    """The bell of peak `k0` and its lines' weights: each line's MAC with the peak's singular
    vector mapped from :data:`MAC_BELL`'s lower end (0) to its upper end (1), and never above
    a line's nearer the peak, so that a line crossing the edge moves the estimate little."""
    # MAC of each line's vector with the peak's (unit vectors: |u^H u0|^2)
    m = np.abs(u1.conj() @ u1[k0]) ** 2 / (np.sum(np.abs(u1) ** 2, axis=1) *
                                          np.sum(np.abs(u1[k0]) ** 2))
    taper = np.clip((m - MAC_BELL[0]) / (MAC_BELL[1] - MAC_BELL[0]), 0.0, 1.0)
    right = np.minimum.accumulate(taper[k0:])
    left = np.minimum.accumulate(taper[k0::-1])[::-1]
    weights = np.concatenate([left[:-1], right])
    lines = np.flatnonzero(weights > 0)
    return lines, weights[lines]


def correlation(freq_hz: np.ndarray, s1: np.ndarray, fs_hz: float, lags: np.ndarray,
                window: np.ndarray) -> np.ndarray:
    """The analytic correlation function of a bell (its lines `s1`, weighted): the lines summed
    as positive frequencies at the lag samples `lags`, the Welch window's lag window divided
    out.

    Parameters
    ----------
    freq_hz, s1 : ndarray
        The bell's lines (Hz) and their weighted first singular values.
    fs_hz : float
        Sampling rate, Hz.
    lags : ndarray of int
        Lags, samples.
    window : ndarray
        The lag window (:func:`lag_window`).

    Returns
    -------
    ndarray of complex
        The correlation at the lags.
    """
    tau = lags / fs_hz
    return (s1 @ np.exp(2j * np.pi * np.outer(freq_hz, tau))) / window[lags]


def _fit_weights(env: np.ndarray) -> np.ndarray:
    """The weights of the envelope's lags in the fit (:data:`ENVELOPE`): a trapezoid in the
    log of the envelope's share of its start, over its first descent."""
    u = np.log(np.maximum(env / env[0], 1e-300))
    a, b, c, d = np.log(ENVELOPE)
    w = np.clip((a - u) / (a - b), 0, 1) * np.clip((u - d) / (c - d), 0, 1)
    below = np.flatnonzero(u <= d)
    if below.size:
        w[below[0]:] = 0.0
    return w


@dataclass(frozen=True)
class Estimate:
    """One mode by EFDD: f_n, zeta and the shape (scaled to 1 at its largest component), each
    with its jackknife standard error; the bell's lines and the lags fitted."""

    fn_hz: float
    zeta: float
    shape: np.ndarray
    fn_se_hz: float
    zeta_se: float
    shape_se: np.ndarray
    bell_hz: tuple[float, float]
    lags_s: tuple[float, float]
    n_blocks: int


def _decay(sp: Spectra, lines: np.ndarray, s1: np.ndarray, k0: int):
    """(f_n, zeta, first and last lag fitted, s) of the bell `lines` with weighted values
    `s1`: the log envelope's and the phase's weighted least-squares slopes over
    :data:`ENVELOPE`, the decay rate and the damped frequency; the reason where the envelope
    does not fall so far, or falls within a period."""
    window = lag_window(sp.segment_n)
    lags = np.arange(int(np.count_nonzero(window >= 0.5)))
    r = correlation(sp.freq_hz[lines], s1, sp.fs_hz, lags, window)
    w = _fit_weights(np.abs(r))
    if not np.any(np.abs(r[lags[-1]]) <= ENVELOPE[3] * np.abs(r[0])) and w[-1] > 0:
        return (f"its correlation's envelope stays above {ENVELOPE[3]:g} of its start over the "
                f"{lags.size / sp.fs_hz:.3g} s that segments of {sp.segment_n / sp.fs_hz:.3g} s "
                "resolve: too lightly damped for the record's resolution, or no mode")
    fit = w > 0
    if np.count_nonzero(fit) / sp.fs_hz < 1.0 / sp.freq_hz[k0]:
        return ("its correlation's envelope falls to a quarter of its start within a period: "
                "damped too heavily for the bell's lines")
    tau = lags[fit] / sp.fs_hz
    sigma = -np.polyfit(tau, np.log(np.abs(r[fit])), 1, w=np.sqrt(w[fit]))[0]
    omega_d = np.polyfit(tau, np.unwrap(np.angle(r[fit])), 1, w=np.sqrt(w[fit]))[0]
    omega_n = np.hypot(omega_d, sigma)  # omega_n^2 = omega_d^2 + sigma^2
    return omega_n / (2 * np.pi), sigma / omega_n, tau[0], tau[-1]


def _one(sp: Spectra, first: tuple, k0: int, ref: int | None) -> np.ndarray | str:
    """(f_n, zeta, the bell's first and last line, the first and last lag fitted (s), the
    shape's real parts, imaginary parts) of the peak at line `k0` from `first`, the first
    singular value and vector of a spectral density matrix's lines, the shape scaled by its
    component `ref` (its largest where None); the reason where they give none."""
    s1, u1 = first
    lines, weights = _bell(s1, u1, k0)
    if lines.size < MIN_BELL_LINES:
        return (f"its bell holds {lines.size} line(s) of MAC >= {MAC_BELL[0]:g} with the peak's "
                f"singular vector (at least {MIN_BELL_LINES}): not a mode the first singular "
                "value isolates")
    fitted = _decay(sp, lines, weights * s1[lines], k0)
    if isinstance(fitted, str):
        return fitted
    u = u1[k0] / u1[k0][int(np.argmax(np.abs(u1[k0]))) if ref is None else ref]
    return np.concatenate([fitted[:2], [lines[0], lines[-1]], fitted[2:], u.real, u.imag])


def estimate(sp: Spectra, k0: int) -> Estimate | str:
    """The EFDD estimate of the mode at line `k0` (a peak of the first singular value), with
    its delete-one-block jackknife standard errors; the reason where the data do not give one.

    Parameters
    ----------
    sp : Spectra
        The spectral density matrix, per block.
    k0 : int
        The peak's line.

    Returns
    -------
    Estimate or str
        The estimate, or why there is none.
    """
    full = _one(sp, sp.first, k0, None)
    if isinstance(full, str):
        return full
    n_ch = sp.g.shape[1]
    re, im = slice(6, 6 + n_ch), slice(6 + n_ch, 6 + 2 * n_ch)
    ref = int(np.argmax(np.abs(full[re] + 1j * full[im])))
    reps = [_one(sp, first, k0, ref) for first in sp.replicates]
    lost = [b for b, x in enumerate(reps) if isinstance(x, str)]
    if lost:
        return f"without block {lost[0] + 1} of the record {reps[lost[0]]}"
    reps = np.array(reps)
    nb = reps.shape[0]
    se = np.sqrt((nb - 1) / nb * np.sum((reps - reps.mean(axis=0)) ** 2, axis=0))  # jackknife
    bell = (float(sp.freq_hz[int(full[2])]), float(sp.freq_hz[int(full[3])]))
    return Estimate(float(full[0]), float(full[1]), full[re] + 1j * full[im], float(se[0]),
                    float(se[1]), se[re] + 1j * se[im], bell, (float(full[4]), float(full[5])),
                    nb)


def peaks(sp: Spectra) -> list[tuple[int, float]]:
    """The peaks of the first singular value in the band at least :data:`PROMINENCE_DB` above
    their surroundings.

    Parameters
    ----------
    sp : Spectra
        The spectral density matrix.

    Returns
    -------
    list of (int, float)
        (line, prominence dB), the most prominent first.
    """
    s1 = sp.first[0]
    k, props = find_peaks(10 * np.log10(s1), prominence=PROMINENCE_DB)
    inside = (sp.freq_hz[k] >= sp.band_hz[0]) & (sp.freq_hz[k] <= sp.band_hz[1])
    k, prom = k[inside], props["prominences"][inside]
    order = np.argsort(-prom, kind="stable")
    return [(int(k[i]), float(prom[i])) for i in order]


def nearest_peak(sp: Spectra, fn_hz: float, tolerance: float) -> int | None:
    """The first singular value's highest local maximum near `fn_hz`, whatever its prominence
    (a mode kept by hand).

    Parameters
    ----------
    sp : Spectra
        The spectral density matrix.
    fn_hz : float
        The frequency, Hz.
    tolerance : float
        How near, relative to `fn_hz`.

    Returns
    -------
    int or None
        Its line, None where there is none.
    """
    s1 = sp.first[0]
    k, _ = find_peaks(np.log(s1))
    near = k[np.abs(sp.freq_hz[k] - fn_hz) <= tolerance * fn_hz]
    return int(near[np.argmax(s1[near])]) if near.size else None


def unsupported(est: Estimate) -> str:
    """Why the data do not support `est` as a mode: a damping whose 95 % interval reaches zero.

    Parameters
    ----------
    est : Estimate
        The estimate.

    Returns
    -------
    str
        The reason, "" where the data support it.
    """
    half = t95(est.n_blocks - 1) * est.zeta_se
    if est.zeta - half <= 0:
        return (f"its damping's 95 % interval reaches zero (zeta {est.zeta:.3g} +- {half:.2g}): "
                "the data do not tell it from the estimate's noise")
    return ""


def modes(sp: Spectra, n_modes: int | None = None, picks=None) -> tuple[list, list[str]]:
    """The modes of the first singular value's peaks, the most prominent first: each peak's
    estimate, unless it lies on a more prominent one's bell (the same mode's flank), the data
    do not support it (:func:`unsupported`) or the analyst dropped it; peaks near a frequency
    kept by hand are taken whatever their prominence.

    Parameters
    ----------
    sp : Spectra
        The spectral density matrix, per block.
    n_modes : int, optional
        The most modes returned (the most prominent).
    picks : Picks, optional
        The analyst's choice (:class:`pipeline.modal.lscf.Picks`).

    Returns
    -------
    found : list of Estimate
        The modes, by frequency.
    refused : list of str
        The peaks left out, and why.
    """
    candidates = [k for k, _ in peaks(sp)]
    if picks is not None:
        for f in picks.keep_hz:
            k = nearest_peak(sp, f, picks.tolerance)
            candidates = ([k] if k is not None and k not in candidates else []) + candidates
    found, refused = [], []
    for k in candidates:
        f = float(sp.freq_hz[k])
        kept = picks is not None and picks.kept(f)
        if picks is not None and picks.dropped(f):
            refused.append(f"{f:.5g} Hz: dropped by hand")
            continue
        on = [e for e in found if e.bell_hz[0] <= f <= e.bell_hz[1]]
        if on:
            refused.append(f"{f:.5g} Hz: on the bell of the mode at {on[0].fn_hz:.5g} Hz (its "
                           "flank)")
            continue
        est = estimate(sp, k)
        why = est if isinstance(est, str) else unsupported(est)
        if why and not (kept and not isinstance(est, str)):
            refused.append(f"{f:.5g} Hz: {why}")
            continue
        if why:
            refused.append(f"{est.fn_hz:.5g} Hz kept by hand, though {why}")
        if n_modes is None or len(found) < n_modes or kept:
            found.append(est)
        else:
            refused.append(f"{est.fn_hz:.5g} Hz: beyond the {n_modes} most prominent mode(s) "
                           "asked for")
    return sorted(found, key=lambda e: e.fn_hz), refused
