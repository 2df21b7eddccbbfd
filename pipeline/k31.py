"""The coupling factor k31 fitted to a measured accelerometer / film-sensor ratio (Chapter 4).

Q0 of Eq. (2-9) is proportional to k31^2, so the model ratio Va/Vf of Eq. (4-3) or (4-6) is a
frequency shape divided by k31^2: ln|H| = ln|M_1| - 2 ln k31, with M_1 the model at k31 = 1. The
fit is the weighted least-squares value of ln k31 over the bins that can be trusted: coherence
at least ``coherence_min`` and a phase within ``phase_tol_deg`` of the model's (either polarity:
a sensor wired the other way round flips the sign, which is reported). Weights are the inverse
variances of ln|H| from coherence and averages (the H1 random error), or equal where the file
gives neither. The 95 % interval is Student-t on the residual scatter of the weighted mean.

Errors in variables. The film sensor is the ratio's reference channel, and its noise biases H1
low, by the film channel's share gamma_f^2 of the coherence (gamma^2 = gamma_f^2 gamma_a^2 for
uncorrelated channel noise), so k31 from H1 comes out high; H2 = H1 / gamma^2 errs the other way.
Given the accelerometer's FRF against the drive from the same averages (a drive channel free of
noise against the others, as an analyzer's source signal is), gamma_a^2 is that FRF's
coherence, and H = H1 gamma_a^2 / gamma^2 is free of the bias. Without it the bias is bounded,
not known: the estimate stays H1's (exact where the noise is the accelerometer's), and the
interval reaches down to H2's k31 (exact where it is the film's), each with its random error.

Lack of fit. Where the residuals are correlated along frequency (a lag-one correlation beyond
3/sqrt(n), white noise's p < 0.001) the model misses a path the film carries (the actuator's
pickup of Section 4.3, a wrong parameter): the result is flagged, and the interval widened by
the AR(1) factor sqrt((1 + rho) / (1 - rho)) for correlated residuals.

References
----------
J. S. Bendat and A. G. Piersol, *Random Data*, 4th ed., Sections 6.1.4 and 9.2 (H1, H2 and the
bias of input noise); R. Pintelon and J. Schoukens, *System Identification*, 2nd ed., Ch. 7
(errors in variables).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.errors import InputError
from pipeline.inference import ar1_inflation, lag_one, t_quantile, white_limit
from pipeline.records import FRFRecord, fields_dict
from pipeline.sensor import ratio_model


@dataclass(frozen=True)
class K31Result:
    """Outcome of :func:`fit_k31`; ``input_noise`` says how the film channel's noise was treated,
    ``notes`` hold the flags (``LACK OF FIT``)."""

    k31: float
    k31_ci95: tuple[float, float]
    n_bins: int
    band_hz: tuple[float, float]
    offset_db: float
    residual_db: float
    polarity: str
    weights: str
    input_noise: str = ""
    residual_rho: float = 0.0
    notes: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict:
        """Every field, JSON-ready (as ``pipeline k31`` writes them).

        Returns
        -------
        dict
            k31 with its interval, the bins, band (Hz), offset and residual (dB), polarity, weights
            and notes.
        """
        return fields_dict(self)


def _weighted_mean(y: np.ndarray, wts: np.ndarray) -> float:
    return float(np.sum(wts * y) / np.sum(wts))


def _film_share(sub: FRFRecord, drive: FRFRecord | None, src) -> np.ndarray | None:
    """gamma_f^2 per line of `sub`: the ratio's coherence over the accelerometer/drive one."""
    if drive is None or sub.coherence is None:
        return None
    if drive.coherence is None:
        raise InputError("the drive FRF states no coherence, so the film channel's noise cannot "
                         "be separated from the accelerometer's", src)
    d, _ = drive.without_dc()
    fd = d.freq_hz
    idx = np.searchsorted(fd, sub.freq_hz)
    ok = (idx < fd.size) & np.isclose(fd[np.minimum(idx, fd.size - 1)], sub.freq_hz,
                                      rtol=1e-9, atol=1e-9)
    if not np.all(ok):
        raise InputError(f"the drive FRF ({fd.size} lines {fd[0]:g}..{fd[-1]:g} Hz) lacks "
                         f"{int((~ok).sum())} of the ratio's lines in the band: both must come "
                         "from the same measurement", src)
    g2_accel = np.clip(d.coherence[idx], 1e-12, 1.0)
    return np.clip(np.asarray(sub.coherence) / g2_accel, 1e-12, 1.0)


def _bins(sub: FRFRecord, m1, coherence_min: float, phase_tol_deg: float, src):
    """The bins whose phase lies within `phase_tol_deg` of the model's (or of its inverse: the
    film's polarity) and whose coherence reaches `coherence_min`, and the polarity."""
    h = np.asarray(sub.h)
    phase = np.angle(h / m1, deg=True)
    good_direct = np.abs(phase) <= phase_tol_deg
    good_flip = np.abs(np.abs(phase) - 180.0) <= phase_tol_deg
    polarity = "as the model" if good_direct.sum() >= good_flip.sum() else "inverted"
    keep = (good_direct if polarity == "as the model" else good_flip) & (np.abs(h) > 0)
    if sub.coherence is not None:
        keep &= sub.coherence >= coherence_min
    if keep.sum() < 5:
        raise InputError(f"only {int(keep.sum())} bins pass coherence >= {coherence_min} and a "
                         f"phase within {phase_tol_deg} deg of the model; at least 5 are needed",
                         src)
    return keep, polarity


def _film_noise(sub: FRFRecord, share, keep) -> tuple[np.ndarray, str]:
    """ln k31 from H less from H1 per kept bin (<= 0: the film channel's noise lowers H1),
    from the drive FRF's film share where there is one, and how the noise was handled."""
    if share is not None:
        return 0.5 * np.log(share[keep]), (
            "removed: H = H1 x (accelerometer/drive coherence) / coherence, from the drive FRF "
            f"(median film share {np.median(share[keep]):.4g})")
    zero = np.zeros(int(keep.sum()))
    if sub.coherence is not None:
        return zero, "not separable (no drive FRF): H1's k31, the interval reaching down to H2's"
    return zero, "not assessed (the file gives no coherence)"


def _weights(sub: FRFRecord, keep) -> tuple[np.ndarray, str]:
    """Each kept bin's weight, the inverse variance of ln|H1| / 2 from its coherence and the
    averages (Bendat and Piersol 9.90), or equal."""
    if sub.coherence is not None and sub.n_averages and sub.n_averages >= 2:
        g2 = np.clip(sub.coherence[keep], 1e-12, 1.0)
        var = (1 - g2) / (g2 * 2 * (sub.n_averages - 1)) / 4 + 1e-12
        return 1.0 / var, "inverse H1 variance from coherence and averages"
    return np.ones(int(keep.sum())), "equal (the file gives no coherence or averages)"


def _lack_of_fit(rho: float, n: int, h1_biased: bool) -> str:
    """The LACK OF FIT note of residuals correlated along frequency."""
    return (f"LACK OF FIT: residuals correlated along frequency (lag-one {rho:.2f}, white noise "
            f"{white_limit(n, 3.0):.2f} at most): the film carries a path the sensor model lacks "
            "(an actuator's pickup, a wrong parameter)"
            + (", or its channel noise biases H1 (give the drive FRF)" if h1_biased else "")
            + "; interval widened for the correlation")


def fit_k31(frf: FRFRecord, params: dict, *, drive: FRFRecord | None = None,
            coherence_min: float = 0.9, phase_tol_deg: float = 30.0,
            band_hz: tuple[float, float] | None = None) -> K31Result:
    """k31 from the ratio FRF `frf` (accelerometer over film sensor) and sensor `params`.

    Parameters
    ----------
    frf : FRFRecord
        Va/Vf, H1 with the film sensor as the reference, V/V; with coherence and averages where
        the analyzer wrote them.
    params : dict
        Sensor parameters (:func:`pipeline.sensor.load_params`).
    drive : FRFRecord, optional
        Va/V_drive from the same averages, with its coherence: separates the film channel's noise
        (the errors-in-variables correction above). Without it the interval bounds that bias.
    coherence_min, phase_tol_deg : float
        The bins' tests.
    band_hz : (float, float), optional
        Lines to use, Hz; all by default.

    Returns
    -------
    K31Result
        k31 (a fraction) with its 95 % interval, the bins used, 40 log10(k31_nominal / k31) in
        dB, the residual's RMS in dB, and the flags.

    Raises
    ------
    InputError
        If fewer than five bins pass the coherence and phase tests, or the drive FRF lacks the
        ratio's lines or its coherence.

    Examples
    --------
    >>> from pipeline import fit_k31, load_params, read_frf
    >>> res = fit_k31(read_frf("raw/4/uniform_ratio.uff"), load_params("raw/4/uniform_sensor.toml"),
    ...               drive=read_frf("raw/4/uniform_drive.uff"), band_hz=(15.0, 60.0))
    >>> print(f"k31 = {100 * res.k31:.2f} %")
    k31 = 7.00 %
    """
    src = frf.source or None
    sub = frf.band(*band_hz) if band_hz else frf
    sub, _ = sub.without_dc()  # the sensor model vanishes at DC (the buffer's high-pass)
    f, h = sub.freq_hz, np.asarray(sub.h)
    m1 = ratio_model(f, params, 1.0)
    keep, polarity = _bins(sub, m1, coherence_min, phase_tol_deg, src)
    share = _film_share(sub, drive, src)
    y1 = 0.5 * (np.log(np.abs(m1[keep])) - np.log(np.abs(h[keep])))  # ln k31 per bin, from H1
    shift, how_noise = _film_noise(sub, share, keep)
    wts, how = _weights(sub, keep)
    # without a drive FRF the bias lies between H1's (shift 0) and H2's (0.5 ln gamma^2 <= 0)
    to_h2 = 0.5 * np.log(np.clip(sub.coherence[keep], 1e-12, 1.0)) \
        if share is None and sub.coherence is not None else np.zeros(y1.size)
    y = y1 + shift
    mean = _weighted_mean(y, wts)
    resid = y - mean
    n = y.size
    s2 = float(np.sum(wts * resid ** 2) / (n - 1))
    se = float(np.sqrt(s2 / np.sum(wts)))
    rho = lag_one(resid * np.sqrt(wts)) if n > 2 else 0.0
    notes = []
    if rho > white_limit(n, 3.0):
        se *= ar1_inflation(rho)
        notes.append(_lack_of_fit(rho, n, share is None and sub.coherence is not None))
    q = float(t_quantile(0.975, n - 1))
    k31 = float(np.exp(mean))
    lo, hi = np.exp(mean + _weighted_mean(to_h2, wts) - q * se), np.exp(mean + q * se)
    return K31Result(k31=k31, k31_ci95=(float(lo), float(hi)),
                     n_bins=int(n), band_hz=(float(f[keep][0]), float(f[keep][-1])),
                     offset_db=float(40 * np.log10(params["k31_nominal"] / k31)),
                     residual_db=float(40 / np.log(10) * np.sqrt(np.mean(resid ** 2))),
                     polarity=polarity, weights=how, input_noise=how_noise, residual_rho=rho,
                     notes=tuple(notes))
