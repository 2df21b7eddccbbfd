"""H1, H2 and Hv from windowed, overlapped and averaged segments (Welch's method), as analyzers
and :func:`scipy.signal.csd` compute them.

The segments start at sample 0 and step by ``segment_n - overlap_n`` samples (scipy's
``boundary=None, padded=False``); each has its mean removed (``detrend="constant"``, scipy's
default) and is windowed before its FFT. Scaling cancels in every ratio, so H1, H2, Hv and the
coherence equal those of ``scipy.signal.csd`` / ``welch`` with the same settings to rounding.

References
----------
J. S. Bendat and A. G. Piersol, *Random Data*, 4th ed., Sections 9.1-9.2 (H1, coherence).
K. Shin and J. Hammond, *Fundamentals of Signal Processing for Sound and Vibration Engineers*,
Section 9.3 (H1, H2 and the total-least-squares Hv).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import get_window

from pipeline.errors import InputError

#: Window names of ``pipeline frf`` for random or periodic excitation -> scipy's names.
WINDOWS = {"hann": "hann", "flattop": "flattop", "rect": "boxcar"}

ESTIMATORS = ("h1", "h2", "hv")


@dataclass(frozen=True)
class Spectra:
    """Averaged auto and cross spectra of one input and several outputs (unscaled).

    Parameters
    ----------
    freq_hz : ndarray, shape (m,)
        One-sided lines, Hz.
    gxx : ndarray, shape (m,)
        Input auto spectrum.
    gyy : ndarray, shape (c, m)
        Output auto spectra.
    gxy : ndarray of complex, shape (c, m)
        Cross spectra, conj(X) Y averaged.
    n_averages : int
        Segments (or hits) averaged.
    """

    freq_hz: np.ndarray
    gxx: np.ndarray
    gyy: np.ndarray
    gxy: np.ndarray
    n_averages: int


def segments(x: np.ndarray, segment_n: int, overlap_n: int) -> np.ndarray:
    """Every full segment of the last axis of `x`, as a strided view.

    Parameters
    ----------
    x : ndarray, shape (..., n)
        The samples.
    segment_n : int
        Samples per segment.
    overlap_n : int
        Samples shared by neighbouring segments (< `segment_n`).

    Returns
    -------
    ndarray, shape (..., k, segment_n)
        The segments, k = (n - overlap_n) // (segment_n - overlap_n).
    """
    view = np.lib.stride_tricks.sliding_window_view(x, segment_n, axis=-1)
    return view[..., ::segment_n - overlap_n, :]


def welch_spectra(x: np.ndarray, y: np.ndarray, *, fs_hz: float, segment_n: int,
                  overlap_n: int, window: str) -> Spectra:
    """Averaged spectra of input `x` and outputs `y` over overlapped, windowed segments.

    Parameters
    ----------
    x : ndarray, shape (n,)
        The input (reference) samples.
    y : ndarray, shape (c, n)
        The output samples.
    fs_hz : float
        Sampling rate, Hz.
    segment_n, overlap_n : int
        Samples per segment, and shared by neighbouring segments.
    window : str
        A key of :data:`WINDOWS`.

    Returns
    -------
    Spectra
        The averaged spectra.
    """
    w = get_window(WINDOWS[window], segment_n)
    both = np.concatenate([x[None, :], y], axis=0)
    seg = segments(both, segment_n, overlap_n)
    spec = np.fft.rfft((seg - seg.mean(axis=-1, keepdims=True)) * w, axis=-1)
    return Spectra(freq_hz=np.fft.rfftfreq(segment_n, 1.0 / fs_hz),
                   gxx=np.mean(np.abs(spec[0]) ** 2, axis=0),
                   gyy=np.mean(np.abs(spec[1:]) ** 2, axis=1),
                   gxy=np.mean(np.conj(spec[0])[None] * spec[1:], axis=1),
                   n_averages=seg.shape[-2])


def frf_of(sp: Spectra, estimator: str) -> tuple[np.ndarray, np.ndarray]:
    """The FRF estimate and the ordinary coherence of each output.

    Parameters
    ----------
    sp : Spectra
        The averaged spectra.
    estimator : {"h1", "h2", "hv"}
        H1 = Gxy / Gxx (noise on the output), H2 = Gyy / Gyx (noise on the input), Hv the total
        least squares of both (equal noise on both channels in their units).

    Returns
    -------
    h : ndarray of complex, shape (c, m)
        The FRFs.
    coherence : ndarray, shape (c, m)
        |Gxy|^2 / (Gxx Gyy), in [0, 1].
    """
    gxx, gyy, gxy = sp.gxx[None, :], sp.gyy, sp.gxy
    with np.errstate(divide="ignore", invalid="ignore"):
        coh = np.clip(np.abs(gxy) ** 2 / (gxx * gyy), 0.0, 1.0)
        if estimator == "h1":
            h = gxy / gxx
        elif estimator == "h2":
            h = gyy / np.conj(gxy)
        else:
            # the smallest eigenvector of [[Gxx, Gxy], [Gyx, Gyy]] (Shin & Hammond Eq. 9.62)
            h = (gyy - gxx + np.sqrt((gxx - gyy) ** 2 + 4 * np.abs(gxy) ** 2)) / (2 * np.conj(gxy))
    return h, coh


def check_segment(n: int, segment_n: int, overlap: float, src: str | None = None) -> int:
    """The overlap in samples, after checking the segment fits the record.

    Parameters
    ----------
    n : int
        Samples in the record.
    segment_n : int
        Samples per segment.
    overlap : float
        Fraction of a segment shared by its neighbours, in [0, 1).
    src : str, optional
        The file, named in errors.

    Returns
    -------
    int
        The overlap, samples.

    Raises
    ------
    InputError
        A segment of fewer than 8 samples or longer than the record, or an overlap outside
        [0, 1).
    """
    if not 0.0 <= overlap < 1.0:
        raise InputError(f"--overlap {overlap:g} must lie in [0, 1)", src)
    if segment_n < 8:
        raise InputError(f"a segment of {segment_n} samples is too short (at least 8)", src)
    if segment_n > n:
        raise InputError(f"a segment of {segment_n} samples is longer than the record "
                         f"({n} samples)", src)
    return min(int(round(overlap * segment_n)), segment_n - 1)
