"""The measurement chain taken out of a windowed set's modes, as ``pipeline damping`` takes it
out of one FRF's (:mod:`pipeline.stages.chain`).

Where the set's settings state a window on random data, the global fit is run again on the
window-smoothed model of its own result (:func:`pipeline.damping.chain.kernel`, the expectation
of a windowed H1 estimate; residues and residual terms held) until the smoothed model gives back
the poles the data gave (a fixed point): the difference is the resolution bias, removed from
every pole. Where the settings also give the segment, overlap and averages, the fit is then run
on :data:`~pipeline.damping.chain.NOISE_DRAWS` sets simulated through the chain from that model
(one white force per reference, each response's white output noise what its lines' noise holds
beyond the leakage, :func:`pipeline.damping.chain.output_noise`): their mean's departure from
the fit on the expectation is the noise-induced bias, removed too, and their scatter, each
simulated fit carried through the same resolution correction (one Newton step from the fixed
point, with its gain by finite differences), gives f_n's and zeta's intervals (Student's t), as
the single-FRF fit's. Otherwise the intervals are the
covariance's, with :data:`~pipeline.damping.chain.BIAS_UNCERTAINTY` of the bias in them.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, replace

import numpy as np

from pipeline.damping.chain import (BIAS_UNCERTAINTY, ITERATIONS, NOISE_DRAWS, NOISE_SEED,
                                    WARM_DECAYS, Z95, chain_stated, kernel, output_noise)
from pipeline.errors import InputError
from pipeline.inference import t95
from pipeline.modal.frfset import FRFSet, frf_set
from pipeline.modal.globalfit import GlobalFit, fit_set, model_at, model_columns, natural
from pipeline.poles import pole_rad_s
from pipeline.records import TimeRecord
from pipeline.spectral import FRFSettings, estimate_frfs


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


def _refit(fs: FRFSet, fit: GlobalFit, lam: np.ndarray, window: str) -> np.ndarray:
    """The poles the global fit gives on the window-smoothed model at poles `lam` (`fit`'s
    residues and terms), started there."""
    return fit_set(_smoothed(fs, fit, lam, window), lam, terms=fit.terms,
                   n_outside=fit.n_outside).lam


def _modes(lam: np.ndarray) -> np.ndarray:
    """(f_n Hz, zeta) of each pole, shape (m, 2)."""
    zero = np.zeros((2, 2))
    return np.array([natural(x, zero)[:2] for x in lam])


def _segments(settings) -> tuple[int, int, float] | None:
    """(segment, averages, overlap) the settings state, or None where any is missing or not
    a number an estimate could have been made with."""
    try:
        seg, n_avg = int(float(settings["segment_n"])), int(float(settings["averages"]))
        overlap = float(settings["overlap"])
    except (KeyError, ValueError):
        return None
    return (seg, n_avg, overlap) if seg >= 2 and n_avg >= 2 and 0.0 <= overlap < 1.0 else None


def _simulation(fs: FRFSet, fit: GlobalFit, lam: np.ndarray, window: str):
    """``simulate(ratios) -> FRFSet``: the set estimated through its chain (segment, overlap,
    averages, window) from the fit's model at poles `lam`, one white force per reference as
    measured (the set's; responses to one reference share it), each response with white output noise of
    ``ratios[o]`` times its force's power; the record runs WARM_DECAYS decay times of the
    slowest mode before the segments begin; seeded by the set's lines. Over the band (and 6
    lines either side) the whole model, outside it the modes alone."""
    seg, n_avg, overlap = _segments(fs.settings)
    df = float(fs.freq_hz[1] - fs.freq_hz[0])
    n = (seg - int(round(overlap * seg))) * (n_avg - 1) + seg
    rate = seg * df
    warm = int(min(max(np.ceil(WARM_DECAYS / float(np.min(-lam.real)) * rate), seg), 20 * n))
    f = np.fft.rfftfreq(n + warm, 1 / rate)
    w = 2 * np.pi * fs.freq_hz
    cols = model_columns(np.maximum(f, 1e-9 * df), lam, fit.terms, (float(w.max()), float(w.min())))
    outside = (f < fs.freq_hz[0] - 6 * df) | (f > fs.freq_hz[-1] + 6 * df)
    cols[outside, 2 * lam.size:] = 0.0
    cols[f == 0] = 0.0
    h = model_at(fit.theta, cols) * (2j * np.pi * f) ** fs.order
    rng = np.random.default_rng([NOISE_SEED, zlib.crc32(np.ascontiguousarray(fs.g).tobytes())])
    forces = [(c.node, c.direction, c.name) for c in fs.references]
    groups = {key: [o for o, k in enumerate(forces) if k == key] for key in dict.fromkeys(forces)}
    settings = FRFSettings(segment_n=seg, overlap=overlap, window=window)

    def simulate(ratios) -> FRFSet:
        recs = [None] * fs.n_frf
        for rows in groups.values():
            x = rng.standard_normal(n + warm)
            spec = np.fft.rfft(x)
            ys = [np.fft.irfft(h[o] * spec, n + warm) + np.sqrt(ratios[o]) *
                  rng.standard_normal(n + warm) for o in rows]
            est = estimate_frfs(TimeRecord(0.0, 1 / rate, x[warm:], fs.references[rows[0]]),
                                [TimeRecord(0.0, 1 / rate, y[warm:], fs.responses[o])
                                 for o, y in zip(rows, ys)], settings)
            for o, rec in zip(rows, est.frfs):
                recs[o] = replace(rec, reference=fs.references[o])
        return frf_set(recs).band(float(fs.freq_hz[0]) - 0.25 * df,
                                  float(fs.freq_hz[-1]) + 0.25 * df)
    return simulate


def _incoherent(fs: FRFSet) -> np.ndarray:
    """Each FRF's incoherent output power over its force's on every line, 2 (n_d - 1) times
    its line noise's variance in the record's form."""
    n_avg = _segments(fs.settings)[1]
    return 2 * (n_avg - 1) * (fs.sigma * np.abs(2 * np.pi * fs.freq_hz) ** fs.order) ** 2


def _noise_draws(fs: FRFSet, fit: GlobalFit, lam: np.ndarray, window: str,
                 gain: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(f_n, zeta) of every mode from the fit on NOISE_DRAWS sets simulated through the chain,
    shape (NOISE_DRAWS, m, 2), and the same carried through the resolution correction as the
    data's fit is (one Newton step from the fixed point `lam` with the correction's `gain`:
    each simulated set's own residues in its smoothed model); the output noise is what each
    FRF's lines hold beyond the leakage of two noise-free simulations."""
    simulate = _simulation(fs, fit, lam, window)
    leak = np.mean([_incoherent(simulate(np.zeros(fs.n_frf))) for _ in range(2)], axis=0)
    measured = _incoherent(fs)
    ratios = [output_noise(measured[o], leak[o]) for o in range(fs.n_frf)]
    raw, carried, at = [], [], _modes(lam)
    for _ in range(NOISE_DRAWS):
        sim = simulate(ratios)
        sim_fit = fit_set(sim, lam, terms=fit.terms, n_outside=fit.n_outside)
        back = _modes(_refit(sim, sim_fit, lam, window))
        raw.append(_modes(sim_fit.lam))
        carried.append(at + (gain @ (raw[-1] - back).ravel()).reshape(at.shape))
    return np.array(raw), np.array(carried)


@dataclass(frozen=True)
class ModeCorrection:
    """What :func:`window_correction` did to one mode: the bias removed (the window's
    resolution bias; with the noise-induced bias where simulated), the values it leaves, and
    the 95 % half-widths from the simulated sets (None where the set was not simulated)."""

    fn_bias_hz: float
    zeta_bias: float
    fn_hz: float
    zeta: float
    fn_half_hz: float | None = None
    zeta_half: float | None = None


def window_correction(fs: FRFSet, fit: GlobalFit) -> tuple[GlobalFit, str, tuple]:
    """`fit` with the set's chain taken out of its poles (see the module docstring).

    Parameters
    ----------
    fs : FRFSet
        The set fitted, its references as measured (one force each in the simulation); its
        settings state the window, and the segment, overlap and averages for the simulation.
    fit : GlobalFit
        Its global fit.

    Returns
    -------
    fit : GlobalFit
        The fit at the poles without the resolution bias, with BIAS_UNCERTAINTY of it in their
        covariance (`fit` itself where the set states no window on random data).
    window : str
        The window taken out ("" where none was).
    corrections : tuple of ModeCorrection
        One per mode (empty where nothing was taken out).
    """
    chain = chain_stated(fs.settings)
    if chain is None or chain.impact:
        return fit, "", ()
    try:
        lam = fit.lam.copy()
        for _ in range(ITERATIONS):
            got = _refit(fs, fit, lam, chain.window)
            lam = lam + fit.lam - got
    except InputError:  # the smoothed model's fit fails: the stage bounds the bias instead
        return fit, "", ()
    shift = fit.lam - lam
    extra = np.empty(2 * lam.size)
    extra[0::2], extra[1::2] = -shift.real, shift.imag  # (sigma, omega_d) of each pole
    corrected = replace(fit, lam=lam, lam_cov=fit.lam_cov + np.diag((BIAS_UNCERTAINTY * extra) ** 2))
    seen, true = _modes(fit.lam), _modes(lam)
    plain = tuple(ModeCorrection(*map(float, (*(s - t), *t))) for s, t in zip(seen, true))
    if _segments(fs.settings) is None:
        return corrected, chain.window, plain
    try:
        expected = _modes(_refit(fs, fit, lam, chain.window))
        # each simulated fit carried through the correction as the data's is (a close pair's
        # dampings trade off through it: its intervals covered 80-87 % from the fits alone)
        draws, carried = _noise_draws(fs, fit, lam, chain.window,
                                      _correction_gain(fs, fit, lam, chain.window, expected))
    except (InputError, np.linalg.LinAlgError):  # a fit fails: the covariance's intervals stay
        return corrected, chain.window, plain
    final = true - (draws.mean(axis=0) - expected)
    draws = carried
    sd = draws.std(axis=0, ddof=1) * np.sqrt(1 + 1 / NOISE_DRAWS)
    half = np.sqrt((t95(NOISE_DRAWS - 1) * sd) ** 2 + (Z95 * BIAS_UNCERTAINTY * (seen - true)) ** 2)
    return corrected, chain.window, tuple(ModeCorrection(*map(float, (*(s - v), *v, *h)))
                                          for s, v, h in zip(seen, final, half))


def _correction_gain(fs: FRFSet, fit: GlobalFit, lam: np.ndarray, window: str,
                     expected: np.ndarray) -> np.ndarray:
    """d(corrected) / d(fitted) of the resolution correction at its fixed point `lam`, over
    every pole's (f_n, zeta): the inverse of the smoothed model's fit's Jacobian (`expected`:
    that fit at `lam`), by finite differences (one fit per parameter)."""
    base = _modes(lam).ravel()
    got0 = expected.ravel()
    jac = np.empty((base.size, base.size))
    for k in range(base.size):
        step = 1e-4 * base[k]
        x = base.copy()
        x[k] += step
        trial = np.array([complex(pole_rad_s(2 * np.pi * f, z)) for f, z in x.reshape(-1, 2)])
        got = _modes(_refit(fs, fit, trial, window)).ravel()
        jac[:, k] = (got - got0) / step
    return np.linalg.inv(jac)
