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

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.signal import get_window

from pipeline.records import FRFRecord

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
    window = frf.settings.get("window", "").lower()
    tau = frf.settings.get("exp_tau_s")
    if window == "force-exponential" or "hits" in frf.settings:
        return Chain("rect", float(tau) if tau else None, impact=True)
    return Chain(window) if window in WINDOWS else None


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
    w2 = get_window(WINDOWS[window], N_REF) ** 2
    n = np.arange(N_REF)
    rho = np.array([np.sum(w2 * np.exp(-2j * np.pi * lag * n / N_REF)) for lag in range(lags)])
    return np.abs(rho / w2.sum()) ** 2


def variance_factor(freq_hz: np.ndarray, sigma: np.ndarray, fn_hz: float, zeta: float,
                    chain: Chain) -> tuple[float, float]:
    """How much more the fn and zeta of a mode vary when the lines' errors are correlated as
    the chain makes them than when they are independent, for a single-mode fit.

    The fit's influence on each line, g = W^(1/2) J (J^T W J)^(-1) e, for the mode's
    parameters (fn, zeta, complex residue), gives the ratio g^T R g / g^T g with R the lines'
    correlation (:func:`line_correlation`), for the real and imaginary parts alike.

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        The lines fitted, Hz.
    sigma : ndarray, shape (n,)
        Each line's noise per real component.
    fn_hz, zeta : float
        The mode.
    chain : Chain
        The windowing.

    Returns
    -------
    fn_factor, zeta_factor : float
        Variance ratios (>= 0; 1 for independent lines).
    """
    if chain.impact:
        return 1.0, 1.0
    w = 2 * np.pi * freq_hz

    def h(p):
        wn = 2 * np.pi * p[0]
        return (p[2] + 1j * p[3]) / (wn ** 2 - w ** 2 + 2j * p[1] * wn * w)

    p0 = np.array([fn_hz, zeta, 1.0, 0.0])
    scale = np.abs(h(p0))
    steps = np.array([1e-6 * fn_hz, 1e-6 * max(zeta, 1e-6), 1e-6, 1e-6])
    cols = [(h(p0 + np.eye(4)[i] * steps[i]) - h(p0 - np.eye(4)[i] * steps[i])) / (2 * steps[i])
            for i in range(4)]
    wgt = scale / np.maximum(sigma, 1e-300 * scale.max())  # relative noise, whitened
    jac = np.concatenate([np.stack([c.real for c in cols], 1), np.stack([c.imag for c in cols], 1)])
    jac = jac / np.concatenate([scale, scale])[:, None] * np.concatenate([wgt, wgt])[:, None]
    g = jac @ np.linalg.pinv(jac.T @ jac)  # (2n, 4): each parameter's influence
    rho = line_correlation(chain.window)
    n = w.size
    out = []
    for j in (0, 1):
        gr, gi = g[:n, j], g[n:, j]
        num = sum(rho[lag] * (gr[:n - lag] @ gr[lag:] + gi[:n - lag] @ gi[lag:]) * (1 if lag == 0 else 2)
                  for lag in range(rho.size))
        out.append(float(num / (gr @ gr + gi @ gi)))
    return out[0], out[1]
