"""The window's resolution bias taken out of a set's poles, as ``pipeline damping`` takes it out
of one FRF's (:mod:`pipeline.stages.chain`): where the set's settings state a window on random
data, the global fit is run again on the window-smoothed model of its own result
(:func:`pipeline.damping.chain.kernel`, the expectation of a windowed H1 estimate) until the
smoothed model gives back the poles the data gave (a fixed point); the difference is the bias,
removed from every pole, and its standard uncertainty, :data:`BIAS_UNCERTAINTY` of it, joins
the poles' covariance. The residues and residual terms are held at the fit's values.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pipeline.damping.chain import chain_stated, kernel
from pipeline.modal.frfset import FRFSet
from pipeline.modal.globalfit import GlobalFit, fit_set, model_at, model_columns, natural

#: Fixed-point runs of the global fit on the smoothed model.
ITERATIONS = 3
#: Standard uncertainty of the bias removed, a share of it (as the single-FRF correction's,
#: :data:`pipeline.stages.chain.BIAS_UNCERTAINTY`).
BIAS_UNCERTAINTY = 0.1


def _smoothed(fs: FRFSet, fit: GlobalFit, lam: np.ndarray, window: str) -> FRFSet:
    """The set's lines replaced by the window-smoothed model at poles `lam` (the FRFs' own
    form smoothed, then divided by (j omega)^order again)."""
    u, k = kernel(window)
    f = fs.freq_hz
    grid = (f[:, None] + u[None, :] * float(f[1] - f[0])).ravel()
    w = 2 * np.pi * f
    cols = model_columns(grid, lam, fit.terms, (float(w.max()), float(w.min())))
    cols = cols * ((2j * np.pi * grid) ** fs.order)[:, None]
    cols = np.einsum("fup,u->fp", cols.reshape(f.size, u.size, -1), k)
    return replace(fs, g=model_at(fit.theta, cols / ((1j * w) ** fs.order)[:, None]))


def remove_window_bias(fs: FRFSet, fit: GlobalFit) -> tuple[GlobalFit, str, tuple]:
    """`fit` with the resolution bias of the set's window taken out of its poles.

    Parameters
    ----------
    fs : FRFSet
        The set fitted (its settings state the window).
    fit : GlobalFit
        Its global fit.

    Returns
    -------
    fit : GlobalFit
        The fit with the corrected poles and their covariance (`fit` itself where the set
        states no window on random data).
    window : str
        The window whose bias was removed ("" where none was).
    bias : tuple of (float, float)
        The bias removed from each mode's f_n (Hz) and zeta (empty where none was).
    """
    chain = chain_stated(fs.settings)
    if chain is None or chain.impact:
        return fit, "", ()
    lam = fit.lam.copy()
    for _ in range(ITERATIONS):
        got = fit_set(_smoothed(fs, fit, lam, chain.window), lam, terms=fit.terms).lam
        lam = lam + fit.lam - got
    shift = fit.lam - lam
    extra = np.empty(2 * lam.size)
    extra[0::2], extra[1::2] = -shift.real, shift.imag  # (sigma, omega_d) of each pole
    lam_cov = fit.lam_cov + np.diag((BIAS_UNCERTAINTY * extra) ** 2)
    zero = np.zeros((2, 2))
    seen, true = ([natural(x, zero)[:2] for x in poles] for poles in (fit.lam, lam))
    bias = tuple((float(s[0] - t[0]), float(s[1] - t[1])) for s, t in zip(seen, true))
    return replace(fit, lam=lam, lam_cov=lam_cov), chain.window, bias
