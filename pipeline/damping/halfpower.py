"""Half-power bandwidth of |H|: zeta = (f_2 - f_1) / (2 f_peak).

On the receptance-like FRF (accelerance divided by (j omega)^2, mobility by j omega), the peak of
|H| is located by a least-squares fit of 1/|H|^2, a quadratic in f^2 for a lone mode, over the
lines near the peak (a parabola through the three highest lines where fewer stand there), and the
two frequencies where |H| falls to the peak over sqrt 2 by linear interpolation between lines.
For a single mode of a receptance the formula is accurate to O(zeta^2); neighbouring modes and
coarse lines bias it, which is why it stands beside the fit as a check. The 95 % intervals of zeta and of the peak frequency
are the parametric bootstrap of :mod:`pipeline.damping.realpart` (line noise from coherence and
averages): zeta's covers at 96-98 % on lone modes, a close pair, an H1 estimate and at SNR 15
in make bench. Neighbouring modes beyond the band's reach and coarse lines still bias it.

The natural frequency f_n = f_peak / sqrt(1 - 2 zeta^2) comes without an interval: a neighbour
adds a nearly constant term to H that moves the peak of |H| by about the peak's own interval (a
mode 1.5 Hz, some 60 bandwidths, away at SNR 100 put the bootstrap interval of f_n over its truth
on 80 % of make bench's draws), and |H| alone cannot show that shift (without the phase it looks
like a lone mode). The interval of f_peak is that of the measured peak of |H|; the modal fit
gives f_n with one.

References
----------
D. J. Ewins, *Modal Testing*, 2nd ed., Section 4.3.2 (the half-power point method).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.damping.lines import growing_noise, line_noise, parabolic_vertex
from pipeline.errors import InputError
from pipeline.records import FRFRecord, fields_dict


@dataclass(frozen=True)
class HalfPowerResult:
    """Outcome of :func:`half_power_damping` (Hz; 95 % intervals)."""

    zeta: float
    zeta_ci95: tuple[float, float]
    f_peak_hz: float
    f_peak_ci95_hz: tuple[float, float]
    f_1_hz: float
    f_2_hz: float
    band_hz: tuple[float, float]
    #: the natural frequency from the peak's, f_peak / sqrt(1 - 2 zeta^2) (the receptance's peak
    #: lies below f_n); no interval (see :data:`FN_INTERVAL`)
    fn_hz: float = float("nan")
    fn_ci95_hz: None = None
    fn_interval: str = ""

    def to_dict(self) -> dict:
        """Every field, JSON-ready.

        Returns
        -------
        dict
            Every field by name, JSON-ready (Hz, s; tuples as lists).
        """
        return fields_dict(self)


#: Why the half-power f_n has no interval.
FN_INTERVAL = ("none: a neighbouring mode moves the peak of |H| by about its interval and |H| "
               "alone cannot show it (80 % coverage on a pair in make bench); the modal fit "
               "gives f_n with an interval")


#: The peak is fitted over the contiguous lines at least this fraction of the highest one.
PEAK_FRACTION = 0.8


#: Bootstrap replicates estimated together (bounds the memory of a wide band's replicates).
CHUNK = 100


def _peaks(f: np.ndarray, mags: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frequency and height of the peak of each row of |H| `mags` (shape (r, n)) around its
    highest line `k` (shape (r,), interior).

    For a lone mode of a receptance 1/|H|^2 = (f_n^2 - f^2)^2 + (2 zeta f_n f)^2 (times a
    constant) is a quadratic in f^2, so a least-squares quadratic over the contiguous lines at
    PEAK_FRACTION of the highest one and more locates the peak without the bias of its highest
    line: on a peak that fine lines resolve, the highest of several near-equal noisy lines
    stands above the peak by about the noise, which narrowed the bandwidth (zeta 1.8 % low at
    SNR 100, 6.8 % at SNR 15 in make bench, its interval covering 45-77 %). Where fewer than
    four lines stand that high, or the quadratic has no peak among them, a parabola through the
    three highest (between-line interpolation)."""
    rows, n = mags.shape
    r = np.arange(rows)
    idx = np.arange(n)
    high = mags >= PEAK_FRACTION * mags[r, k][:, None]
    lo = np.where((idx < k[:, None]) & ~high, idx, -1).max(axis=1) + 1
    hi = np.where((idx > k[:, None]) & ~high, idx, n).min(axis=1) - 1
    window = (idx >= lo[:, None]) & (idx <= hi[:, None])
    count = hi - lo + 1
    # the quadratic in t = (f^2 - centre) / half-range, by the normal equations of its three
    # columns (well conditioned on [-1, 1]), per row over its window
    u = f ** 2
    quad = count >= 4
    centre = np.where(window, u, 0.0).sum(axis=1) / count
    scale = np.where(quad, 0.5 * (u[hi] - u[lo]), 1.0)
    t = np.where(window, (u - centre[:, None]) / scale[:, None], 0.0)
    with np.errstate(divide="ignore"):
        y = np.where(window, 1.0 / mags ** 2, 0.0)
    quad &= np.isfinite(y).all(axis=1)
    y[~quad] = 0.0
    powers = np.stack([(t ** p * window).sum(axis=1) for p in range(5)], axis=1)
    gram = powers[:, [[4, 3, 2], [3, 2, 1], [2, 1, 0]]]
    rhs = np.stack([(t ** 2 * y).sum(axis=1), (t * y).sum(axis=1), y.sum(axis=1)], axis=1)
    gram[~quad] = np.eye(3)  # rows without a quadratic: any solvable system
    a, b, c = np.linalg.solve(gram, rhs[..., None])[..., 0].T
    with np.errstate(divide="ignore", invalid="ignore"):
        t_pk = -b / (2 * a)
        inv2 = (a * t_pk + b) * t_pk + c
        u_pk = t_pk * scale + centre
        quad &= (a > 0) & (inv2 > 0) & (u[lo] <= u_pk) & (u_pk <= u[hi])
        f_quad = np.sqrt(np.where(quad, u_pk, 1.0))
        h_quad = 1.0 / np.sqrt(np.where(quad, inv2, 1.0))
    shift, height = parabolic_vertex(mags[r, k - 1], mags[r, k], mags[r, k + 1])
    step = np.where(shift > 0, f[k + 1] - f[k], f[k] - f[k - 1])
    return np.where(quad, f_quad, f[k] + shift * step), np.where(quad, h_quad, height)


def _natural(f_peak_hz: float, zeta: float) -> float:
    """f_n of a receptance whose |H| peaks at `f_peak_hz`: f_peak / sqrt(1 - 2 zeta^2)."""
    return float(f_peak_hz / np.sqrt(max(1.0 - 2.0 * zeta ** 2, 1e-12)))


def _estimates(f: np.ndarray, mags: np.ndarray):
    """The half-power estimate of each row of |H| `mags` (shape (r, n)) on the lines `f`.

    Returns
    -------
    zeta, f_peak_hz, f_1_hz, f_2_hz : ndarray, shape (r,)
        NaN in the rows without an interior peak and both half-power points.
    """
    rows, n = mags.shape
    r = np.arange(rows)
    idx = np.arange(n)
    k = np.argmax(mags, axis=1)
    ok = (k > 0) & (k < n - 1)
    k = np.clip(k, 1, n - 2)
    f_pk, peak = _peaks(f, mags, k)
    half = peak / np.sqrt(2)
    below = mags < half[:, None]
    i = np.where((idx < k[:, None]) & below, idx, -1).max(axis=1)
    j = np.where((idx > k[:, None]) & below, idx, n).min(axis=1)
    ok &= (i >= 0) & (j < n)
    i, j = np.clip(i, 0, n - 2), np.clip(j, 1, n - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        f1 = f[i] + (half - mags[r, i]) / (mags[r, i + 1] - mags[r, i]) * (f[i + 1] - f[i])
        f2 = f[j - 1] + (mags[r, j - 1] - half) / (mags[r, j - 1] - mags[r, j]) * (f[j] - f[j - 1])
        zeta = (f2 - f1) / (2 * f_pk)
    nan = np.where(ok, 1.0, np.nan)
    return zeta * nan, f_pk * nan, f1 * nan, f2 * nan


def _grown_noise(f: np.ndarray, g: np.ndarray, sigma: np.ndarray, zeta: float,
                 f_pk: float) -> np.ndarray:
    """The line noise where the file gives no coherence: the one variance of the lines'
    scatter, or, where a local model's residuals (:func:`~pipeline.damping.localmodel.fit_local`,
    one mode on a straight residual, as the real part fits) grow with |H|, the noise they show
    (:func:`~pipeline.damping.lines.growing_noise`): a multiplicative error peaks at the
    resonance, which the half-power points stand on (the bootstrap with the scatter's one
    variance covered 36-45 % at 1 %)."""
    from pipeline.damping.localmodel import fit_local
    from pipeline.inference import line_leverage

    floor = 1e-9 * float(np.max(np.abs(g)))
    weight = 1.0 / np.maximum(sigma, floor)
    u = f / f_pk
    if u.size < 12:
        return sigma
    _, jac, _, fun = fit_local(u, g, weight, 0, float(np.clip(zeta, 1e-5, 0.3)))
    # each line's residual with its leverage removed: the few lines at the resonance, whose
    # noise the half-power points stand on, draw the local model to themselves (unscaled, their
    # noise read 25 % low at 4 lines per band and the interval covered 84 %)
    keep = np.clip(1.0 - line_leverage(jac), 1e-3, None)
    resid = (fun[:u.size] + 1j * fun[u.size:]) / weight / np.sqrt(keep)  # E r^2 = s^2 (1 - h)
    grown = growing_noise(np.abs(g), resid)
    return sigma if grown is None else np.maximum(grown[0], floor)


#: Share of the sampling bias (:func:`_sampling_bias`) added to each side of the interval: the
#: lone mode it is computed on is not quite the lines' (residuals of other modes, the noise);
#: on the chain bench's local-polynomial FRFs about 1 % of the bias was left after the correction.
SAMPLING_UNCERTAINTY = 0.02
#: Fixed-point steps of :func:`_sampling_bias`.
SAMPLING_STEPS = 6


def _sampling_bias(f: np.ndarray, zeta: float, f_pk: float) -> float:
    """The half-power estimator's own error on these lines: its estimate of the exact lone
    receptance whose damping and peak make it return `zeta` and `f_pk` (a fixed point in both,
    SAMPLING_STEPS steps: the peak read between lines is off too), less that damping. The
    half-power points are interpolated between lines and the peak lies between them: at 3.4
    lines per half-power band (the local polynomial method's) zeta read 4.7 % high, at 4 lines
    of a stepped sine 0.46 %, and the bootstrap of the noise, which holds the same error in
    every replicate, covered 0-82 %. NaN where the model loses its points."""
    z, peak = zeta, f_pk
    w = 2 * np.pi * f
    for _ in range(SAMPLING_STEPS):
        wn = 2 * np.pi * peak / np.sqrt(max(1.0 - 2.0 * z * z, 1e-12))
        got_z, got_pk, _, _ = (float(v[0]) for v in _estimates(
            f, 1.0 / np.abs(wn ** 2 - w ** 2 + 2j * z * wn * w)[None, :]))
        if not (np.isfinite(got_z) and np.isfinite(got_pk)):
            return float("nan")
        z, peak = max(z + (zeta - got_z), 1e-9), peak + (f_pk - got_pk)
    return float(zeta - z)


def half_power_damping(frf: FRFRecord, band_hz: tuple[float, float], *, n_boot: int = 500,
                       seed: int = 0) -> HalfPowerResult:
    """Damping ratio of the mode in `band_hz` from the half-power bandwidth of |H|.

    Parameters
    ----------
    frf : FRFRecord
        The FRF (an accelerance or mobility read as receptance-like, as its |H| is).
    band_hz : (float, float)
        Band of the mode, Hz.
    n_boot : int
        Bootstrap replicates of the interval.
    seed : int
        Their seed.

    Returns
    -------
    HalfPowerResult
        zeta with its 95 % interval, the peak and the half-power frequencies (Hz).

    Raises
    ------
    InputError
        If the band does not reach both half-power points around an interior peak, or fewer
        than three lines lie between them.

    Examples
    --------
    >>> from pipeline import read_frf, half_power_damping
    >>> frf = read_frf("raw/5.1/mode1_uncontrolled.uff")  # an accelerance: read as receptance
    >>> res = half_power_damping(frf, (4.85, 5.12))
    >>> print(f"zeta {res.zeta:.4f} between {res.f_1_hz:.3f} and {res.f_2_hz:.3f} Hz")
    zeta 0.0070 between 4.939 and 5.009 Hz
    """
    src = frf.source or None
    frf.require_form("the half-power method")
    sub, _ = frf.band(*band_hz).without_dc()
    f = sub.freq_hz
    w = 2 * np.pi * f
    order = sub.motion_order or 0
    g = np.asarray(sub.h) / (1j * w) ** order
    zeta, f_pk, f1, f2 = (float(v[0]) for v in _estimates(f, np.abs(g)[None, :]))
    if np.isnan(zeta):
        raise InputError(f"band {band_hz[0]:g}..{band_hz[1]:g} Hz does not hold a peak of |H| with "
                         "both half-power points", src)
    if np.count_nonzero((f > f1) & (f < f2)) < 3:
        raise InputError(f"fewer than 3 lines between the half-power points {f1:.5g} and "
                         f"{f2:.5g} Hz: the lines do not resolve the mode", src)
    sigma, _ = line_noise(sub)
    sigma = sigma / w ** order
    if sub.coherence is None:
        sigma = _grown_noise(f, g, sigma, zeta, f_pk)
    rng = np.random.default_rng(seed)
    zs, fs = [], []
    for first in range(0, n_boot, CHUNK):  # the draws of replicate after replicate, as one
        noise = rng.standard_normal((min(CHUNK, n_boot - first), 2, f.size))
        z, fp, _, _ = _estimates(f, np.abs(g + sigma * (noise[:, 0] + 1j * noise[:, 1])))
        zs.append(z[~np.isnan(z)])
        fs.append(fp[~np.isnan(z)])
    zs, fs = np.concatenate(zs), np.concatenate(fs)
    if zs.size < 0.95 * n_boot:
        raise InputError(f"the half-power points in band {band_hz[0]:g}..{band_hz[1]:g} Hz are not "
                         "resolved above the noise", src)
    lo, hi = np.percentile(zs, [2.5, 97.5])
    f_lo, f_hi = np.percentile(fs, [2.5, 97.5])
    bias = _sampling_bias(f, zeta, f_pk)
    if np.isfinite(bias):  # the estimator's own error at these lines, taken out with its share
        zeta, lo, hi = zeta - bias, lo - bias - SAMPLING_UNCERTAINTY * abs(bias), \
            hi - bias + SAMPLING_UNCERTAINTY * abs(bias)
    return HalfPowerResult(zeta=float(zeta), zeta_ci95=(float(lo), float(hi)), f_peak_hz=float(f_pk),
                           f_peak_ci95_hz=(float(f_lo), float(f_hi)), f_1_hz=float(f1), f_2_hz=float(f2),
                           band_hz=(float(band_hz[0]), float(band_hz[1])),
                           fn_hz=_natural(f_pk, zeta), fn_interval=FN_INTERVAL)
