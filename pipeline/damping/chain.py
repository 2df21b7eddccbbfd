"""What a windowed, averaged FRF estimate does to the lines an estimator sees: the window's
smoothing (leakage and resolution bias) and the correlation of neighbouring lines.

An H1 estimate from windowed segments of random data has the expectation
``E[H1](f) = sum_i K(u_i) H(f + u_i df)``, the true FRF smoothed by the window's spectral
kernel K = |W(u)|^2 / sum |W|^2 (u in lines; Bendat and Piersol, *Random Data*, 4th ed.,
Section 8.5.1; Schmidt, *J. Sound Vib.* 101 (1985) 347-362, for the resulting resolution bias of
damping). Its errors on neighbouring lines are correlated, with the complex coefficient of the
window's squared samples at that lag (Hann: |rho_1|^2 = 4/9, |rho_2|^2 = 1/36).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from pipeline.records import FRFRecord

#: Fixed-point runs of an estimator on the window-smoothed model of its own result (the
#: resolution bias: :mod:`pipeline.stages.chain`, :mod:`pipeline.modal.leakage`).
ITERATIONS = 3
#: Standard uncertainty of the bias correction, a share of the bias removed: what the
#: correction left in a time-domain Monte Carlo of Hann / 50 % overlap H1 was 1-18 % of what it
#: removed at 2-40 lines per half-power band (docs/chain.md).
BIAS_UNCERTAINTY = 0.1
#: The normal's 97.5 % quantile, for that share in a 95 % interval.
Z95 = 1.959964
#: H1 estimates simulated through the chain for a fit's noise-induced bias and interval, and
#: their seed. The interval is Student's t over NOISE_DRAWS - 1 degrees of freedom.
NOISE_DRAWS = 24
NOISE_SEED = 20261224
#: Decay times of the slowest mode simulated before the first segment.
WARM_DECAYS = 8.0
#: Fixed-point steps of :func:`output_noise`.
NOISE_STEPS = 20
#: Windows whose smoothing is modelled -> scipy's names.
WINDOWS = {"hann": "hann", "flattop": "flattop", "rect": "boxcar"}
#: Sub-lines per line of the kernel, and its half-width in lines (Hann's |W|^2 falls as u^-6).
SUB, HALF = 16, 8
#: Reference segment for the kernel's shape in lines (the shape hardly depends on it).
N_REF = 1024


@dataclass(frozen=True)
class Chain:
    """How an FRF's lines were estimated, as its settings say.

    Parameters
    ----------
    window : str
        A key of :data:`WINDOWS`.
    exp_tau_s : float or None
        An impact test's exponential window time constant, s.
    impact : bool
        One segment per hit (no smoothing by a window on random data).
    """

    window: str
    exp_tau_s: float | None = None
    impact: bool = False


def chain_of(frf: FRFRecord) -> Chain | None:
    """The chain an FRF's settings state, or None (no window stated, or no window used).

    Parameters
    ----------
    frf : FRFRecord
        The FRF (``window``, ``exp_tau_s``, ``hits`` settings).

    Returns
    -------
    Chain or None
        The windowing to model.
    """
    return chain_stated(frf.settings)


def chain_stated(settings: Mapping[str, str]) -> Chain | None:
    """:func:`chain_of` from the settings themselves (an FRF set's).

    Parameters
    ----------
    settings : mapping of str to str
        ``window``, ``exp_tau_s``, ``hits``.

    Returns
    -------
    Chain or None
        The windowing to model.
    """
    window = settings.get("window", "").lower()
    tau = settings.get("exp_tau_s")
    if window == "force-exponential" or "hits" in settings:
        return Chain("rect", float(tau) if tau else None, impact=True)
    return Chain(window) if window in WINDOWS else None


def simulated(frf: FRFRecord) -> bool:
    """Whether the fit's bias and interval on `frf` come from its chain's simulation.

    Parameters
    ----------
    frf : FRFRecord
        The FRF (its settings).

    Returns
    -------
    bool
        True for a windowed random-excitation estimate whose settings give its segment, overlap
        and averages (not an impact test's).
    """
    chain = chain_of(frf)
    return (chain is not None and not chain.impact and
            {"segment_n", "overlap", "averages"} <= set(frf.settings))


@lru_cache(maxsize=8)
def kernel(window: str) -> tuple[np.ndarray, np.ndarray]:
    """The window's spectral kernel |W(u)|^2, normalised to sum 1, on sub-lines.

    Parameters
    ----------
    window : str
        A key of :data:`WINDOWS`.

    Returns
    -------
    u : ndarray
        Offsets, lines.
    k : ndarray
        Weights.
    """
    from scipy.signal import get_window  # SciPy's signal module only where a window is used

    w = get_window(WINDOWS[window], N_REF)
    p = np.abs(np.fft.fft(w, SUB * N_REF)) ** 2
    u = np.fft.fftfreq(SUB * N_REF, 1.0 / N_REF)
    keep = np.abs(u) <= HALF
    order = np.argsort(u[keep])
    return u[keep][order], p[keep][order] / p[keep].sum()


def smoothed(model, freq_hz: np.ndarray, chain: Chain) -> np.ndarray:
    """The expectation of the windowed estimate of the FRF `model` on the lines `freq_hz`.

    Parameters
    ----------
    model : callable
        ``model(freq_hz) -> complex ndarray`` for any shape of frequencies.
    freq_hz : ndarray, shape (n,)
        Evenly spaced lines, Hz.
    chain : Chain
        The windowing (an impact test's FRF is not smoothed).

    Returns
    -------
    ndarray of complex, shape (n,)
        The smoothed model.
    """
    if chain.impact:
        return model(freq_hz)
    u, k = kernel(chain.window)
    df = float(freq_hz[1] - freq_hz[0])
    grid = (freq_hz[:, None] + u[None, :] * df).ravel()
    return model(grid).reshape(freq_hz.size, u.size) @ k


@lru_cache(maxsize=8)
def line_correlation(window: str, lags: int = 4) -> np.ndarray:
    """Correlation of the errors of an averaged windowed estimate on lines `lag` apart.

    Parameters
    ----------
    window : str
        A key of :data:`WINDOWS`.
    lags : int
        How many lags (from 0).

    Returns
    -------
    ndarray, shape (lags,)
        |sum w^2 e^(-2 pi j lag n / N) / sum w^2|^2, 1 at lag 0.
    """
    from scipy.signal import get_window

    w2 = get_window(WINDOWS[window], N_REF) ** 2
    n = np.arange(N_REF)
    rho = np.array([np.sum(w2 * np.exp(-2j * np.pi * lag * n / N_REF)) for lag in range(lags)])
    return np.abs(rho / w2.sum()) ** 2


@lru_cache(maxsize=8)
def decorrelation_lag(window: str) -> int:
    """The fewest lines apart at which a windowed estimate's errors are uncorrelated: the first
    lag where the window's |sum w^2 e^(-2 pi j lag n / N)| / sum w^2 falls below 0.02 (rect 1,
    Hann 3). Both the measurement noise (which correlates as its square) and the leakage error
    (as the coefficient itself) are then uncorrelated.

    Parameters
    ----------
    window : str
        A key of :data:`WINDOWS`.

    Returns
    -------
    int
        The lag, >= 1.
    """
    rho = np.sqrt(line_correlation(window, lags=16))
    small = np.flatnonzero(rho[1:] < 0.02)
    return int(small[0]) + 1 if small.size else 16


def error_correlation(settings: Mapping[str, str]) -> np.ndarray:
    """Correlation of the lines' errors at lags 0, 1, ... up to the last correlated one, as
    the settings' window makes it on random data (Hann: 1, 0.444, 0.028); ``[1.0]`` where the
    lines are independent (no window stated, rect, an impact test's, the LPM's).

    Parameters
    ----------
    settings : mapping of str to str
        How the FRFs were made.

    Returns
    -------
    ndarray, shape (lags,)
        :func:`line_correlation` over :func:`decorrelation_lag` lags.
    """
    chain = chain_stated(settings)
    if chain is None or chain.impact:
        return np.ones(1)
    return line_correlation(chain.window, lags=decorrelation_lag(chain.window))


def variance_factor(settings: Mapping[str, str]) -> float:
    """How much more a smooth function of the lines varies than it would on independent lines
    of the same variance: 1 + 2 sum of :func:`error_correlation` beyond lag 0 (Hann 1.94).
    It scales a least-squares covariance and a chi-square drop (the statistic of a
    likelihood-ratio test) whose columns vary slowly over the correlated lines.

    Parameters
    ----------
    settings : mapping of str to str
        How the FRFs were made.

    Returns
    -------
    float
        >= 1.
    """
    rho = error_correlation(settings)
    return float(1.0 + 2.0 * rho[1:].sum())


def correlated_lines(frf: FRFRecord) -> int:
    """Lines apart at which the FRF's errors are uncorrelated: 1 unless its settings state a
    window on random data (:func:`decorrelation_lag`). The local polynomial method's lines are
    independent as ``pipeline frf`` writes them (one per local window). An impact test's
    exponential window correlates its lines too, over about T / tau lines: not yet modelled.

    Parameters
    ----------
    frf : FRFRecord
        The FRF.

    Returns
    -------
    int
        The lag, >= 1.
    """
    return int(error_correlation(frf.settings).size)


def output_noise(measured: np.ndarray, leak: np.ndarray) -> float:
    """The white output noise over the force's power that, added to the window's leakage,
    gives the incoherent power measured on each line.

    The inverse-variance weighted mean of their difference, each line's estimate having a
    variance of about (leak + noise)^2, found by fixed point. Near a resonance at 2 lines per
    half-power band the leakage is some 50 times the noise; a median of the differences, which
    weighs every line alike, read 0 there.

    Parameters
    ----------
    measured : ndarray
        |H|^2 (1 - g2) / g2 of the FRF's lines.
    leak : ndarray
        The same of a noise-free simulation of its chain, on the same lines.

    Returns
    -------
    float
        The noise's power over the force's (at least 1e-3 of the median measured).
    """
    floor = 1e-3 * float(np.median(measured))
    ratio = float(np.median(measured))
    for _ in range(NOISE_STEPS):
        w = 1.0 / (leak + ratio) ** 2
        ratio = max(float(np.sum(w * (measured - leak)) / np.sum(w)), floor)
    return ratio
