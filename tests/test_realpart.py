"""Eq. (5-1) against analytic SDOF/MDOF FRFs: exactness, forms, interval coverage, refusals."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.damping.realpart import fn_from_extrema, real_part_damping, zeta_from_extrema
from pipeline.errors import InputError

from conftest import make_frf, sdof_receptance

FN, ZETA = 4.975, 0.00697
F = 3.75 + 0.005 * np.arange(451)  # the Section 5.1 analyzer lines
W = 2 * np.pi * F
REC = sdof_receptance(F, FN, ZETA)
BAND = (4.8, 5.2)
COH = np.full(F.size, 0.9999)


def test_eq_5_1_on_printed_frequencies():
    # reference README: 4.98/5.395 Hz give 0.03994 (printed 0.0399); 4.94/5.01 give 0.00703
    assert zeta_from_extrema(4.98, 5.395) == pytest.approx(0.039936, abs=1e-6)
    assert zeta_from_extrema(4.94, 5.01) == pytest.approx(0.007035, abs=1e-6)
    assert fn_from_extrema(4.94, 5.01, 0) == pytest.approx(4.975, abs=1e-3)


@pytest.mark.parametrize("quantity,h", [
    ("displacement", REC),
    ("acceleration", -W ** 2 * REC),
    ("velocity", 1j * W * REC),
])
def test_noise_free_sdof_is_exact(quantity, h):
    """Receptance and accelerance are exact forms of (5-1); mobility is divided by j omega."""
    res = real_part_damping(make_frf(F, h, quantity, coherence=COH, n_averages=10), BAND)
    assert res.zeta == pytest.approx(ZETA, rel=1e-6)
    assert res.fn_hz == pytest.approx(FN, rel=1e-6)
    order = 2 if quantity == "acceleration" else 0
    # the located extrema are those of the form itself
    if order == 2:
        assert res.f_a_hz == pytest.approx(FN / np.sqrt(1 + 2 * ZETA), rel=1e-7)
    else:
        assert res.f_a_hz == pytest.approx(FN * np.sqrt(1 - 2 * ZETA), rel=1e-7)
    assert res.zeta_ci95[0] <= res.zeta <= res.zeta_ci95[1]
    assert ("mobility" in res.note) == (quantity == "velocity")


def test_ratio_frf_real_constant_is_exact_and_phase_rotation_biases():
    """A V/V ratio that is a real multiple of a receptance is exact; a rotated one is biased."""
    exact = real_part_damping(make_frf(F, -32.0 * REC, "voltage", "voltage", COH, 10), BAND)
    assert exact.form == "V/V"
    assert exact.zeta == pytest.approx(ZETA, rel=1e-6)
    # a film buffer's R_b C_f = 0.1664 s high-pass rotates the phase by ~11 degrees at 5 Hz
    buffer = 1j * W * 0.1664 / (1 + 1j * W * 0.1664)
    rotated = real_part_damping(make_frf(F, REC * buffer, "voltage", "voltage", COH, 10), BAND)
    assert abs(rotated.zeta / ZETA - 1) > 0.01  # about 1.7 %: the docstring's warning is real


def test_closely_spaced_modes_bias_grows_as_modes_crowd():
    """MDOF: a second mode adds a residual that moves the extrema; far away it hardly matters."""
    errors = []
    for f2 in (48.0, 7.0, 6.0):
        h = REC + sdof_receptance(F, f2, 0.01)
        res = real_part_damping(make_frf(F, h, coherence=COH, n_averages=10), BAND)
        errors.append(abs(res.zeta / ZETA - 1))
    assert errors[0] < 2e-3
    assert errors[0] < errors[1] < errors[2]


def _h1(rng, h_true, n_avg, noise):
    """Averaged H1 with output noise only (drive 1 N): estimate and coherence."""
    y = h_true[None, :] + noise * (rng.standard_normal((n_avg, h_true.size))
                                   + 1j * rng.standard_normal((n_avg, h_true.size))) / np.sqrt(2)
    gxy = y.mean(axis=0)
    gyy = (np.abs(y) ** 2).mean(axis=0)
    return gxy, np.abs(gxy) ** 2 / gyy


@pytest.mark.slow
def test_interval_covers_truth_near_nominal_rate(rng):
    """Seeded Monte Carlo: 300 noisy H1 accelerances, 95 % intervals from coherence and averages.

    Measured in development over 2,600 draws (seeds 7, 11, 99, 424242 and this one): coverage
    about 94 %, slightly under the nominal 95 % (see the module docstring). With 300 draws the
    binomial standard error is 1.4 %; 0.89 is about 3.6 standard errors below 94 %, 0.985 about
    3.3 above: an interval that covers at 85 % or at 99.5 % fails.
    """
    h_true = -W ** 2 * REC
    noise = 0.02 * np.abs(h_true).max()  # per average; coherence 0.97-0.999 around the mode
    covered, widths = 0, []
    for _ in range(300):
        h, coh = _h1(rng, h_true, 10, noise)
        res = real_part_damping(make_frf(F, h, "acceleration", coherence=coh, n_averages=10),
                                BAND, n_boot=1000, seed=int(rng.integers(1 << 31)))
        covered += res.zeta_ci95[0] <= ZETA <= res.zeta_ci95[1]
        widths.append(res.zeta_ci95[1] - res.zeta_ci95[0])
    assert 0.89 <= covered / 300 <= 0.985
    assert np.median(widths) < 0.1 * ZETA  # and the interval is informative


def test_scatter_noise_fallback_is_conservative(rng):
    """Without coherence the noise comes from the line scatter (or, where the fit's residuals
    grow with |H|, from them: a Breusch-Pagan test at 0.1 %, which these equal-variance lines
    pass in all but a few draws); coverage is at least nominal."""
    h_true = REC
    noise = 0.01 * np.abs(h_true).max()
    covered = grown = 0
    for _ in range(100):
        h, _ = _h1(rng, h_true, 10, noise)
        res = real_part_damping(make_frf(F, h), BAND, n_boot=400, seed=int(rng.integers(1 << 31)))
        grown += "growing with |H|" in res.ci_method
        assert "scatter" in res.ci_method or "growing with |H|" in res.ci_method
        covered += res.zeta_ci95[0] <= ZETA <= res.zeta_ci95[1]
    assert covered >= 90  # nominal 95 with binomial error 2.2: at least nominal - 2.3 sigma
    assert grown <= 3


def test_a_multiplicative_error_is_modelled_from_the_residuals(rng):
    """A stepped sine's 1 % multiplicative error (noise growing with |H|, no coherence): with one
    variance for every line the interval covered 59-67 %; with the residuals' a + b |H|^2
    and the leverage-corrected sandwich, at least 90 of 100 (nominal 95, 2.2 % binomial)."""
    covered = grown = 0
    for _ in range(100):
        e = 0.01 * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)) / np.sqrt(2)
        res = real_part_damping(make_frf(F, REC * (1 + e)), BAND, n_boot=400,
                                seed=int(rng.integers(1 << 31)))
        grown += "growing with |H|" in res.ci_method
        covered += res.zeta_ci95[0] <= ZETA <= res.zeta_ci95[1]
    assert grown >= 90 and covered >= 90, (grown, covered)


def test_refusals():
    frf = make_frf(F, REC, coherence=COH, n_averages=10)
    with pytest.raises(InputError, match=r"band_hz=\(3, 5\) lies outside the data 3.75..6 Hz"):
        real_part_damping(frf, (3.0, 5.0))
    with pytest.raises(InputError, match="cuts one off|no pair of extrema"):
        real_part_damping(frf, (4.95, 5.2))  # cuts off the lower extremum
    with pytest.raises(InputError, match="lies at the band edge|no resonance"):
        real_part_damping(frf, (5.5, 6.0))  # no mode in the band
    coarse = make_frf(F[::20], REC[::20], coherence=COH[::20], n_averages=10)
    with pytest.raises(InputError, match="line\\(s\\) between the extrema|holds"):
        real_part_damping(coarse, (4.5, 5.6))
    rng = np.random.default_rng(1)
    noise_only = make_frf(F, 1e-3 * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)))
    with pytest.raises(InputError):
        real_part_damping(noise_only, BAND)
    with pytest.raises(InputError, match="not an increasing pair"):
        real_part_damping(frf, (5.2, 4.8))


def test_wide_mode_with_an_extremum_near_the_band_edge():
    """The search around an extremum is clipped to the band (found by the metamorphic test)."""
    f = 46.0 + 0.0125 * np.arange(481)
    w = 2 * np.pi * f
    h = -w ** 2 * sdof_receptance(f, 48.47, 0.0402)  # extrema near 46.64 and 50.53 Hz
    res = real_part_damping(make_frf(f, h, "acceleration", coherence=np.full(f.size, 0.999),
                                     n_averages=10),
                            (46.2, 51.5))
    assert res.zeta == pytest.approx(0.0402, rel=1e-6)


def test_a_band_with_two_modes_is_refused_naming_them():
    """Eq. (5-1) on a band holding two modes paired an extremum of each (zeta 0.376 +- 3e-6);
    it must refuse, naming the resonances."""
    from pipeline.damping.realpart import real_part_damping
    from pipeline.errors import InputError
    from pipeline.records import Channel, FRFRecord

    f = np.arange(5.0, 50.0, 0.05)
    s = 2j * np.pi * f
    h = sum(a / (s ** 2 + 2 * z * (2 * np.pi * fn) * s + (2 * np.pi * fn) ** 2)
            for fn, z, a in ((12.0, 0.02, 1.0), (31.0, 0.01, 1.0)))
    rec = FRFRecord(f, h, Channel("x", "displacement"), Channel("F", "force"))
    with pytest.raises(InputError, match=r"holds 2 resonances of \|H\| \(near 12(\.\d*)?, 31(\.\d*)? Hz\)"):
        real_part_damping(rec, (8.0, 40.0))
    one = real_part_damping(rec, (10.0, 14.0))
    assert one.zeta == pytest.approx(0.02, rel=0.02)


def test_noisy_close_pair_is_answered_and_covered():
    """The close pair 7.60/9.09 Hz at SNR 100 (white line noise, no coherence): the old
    estimator refused 77 % of such draws; the local model answers every one, and its intervals
    cover the truth near the nominal rate (seeded; 60 draws, binomial sd 2.8 %)."""
    f = 7.45 + 0.0025 * np.arange(121)
    s = 2j * np.pi * f
    h = sum((2 * np.pi * fn) ** 2 / (s ** 2 + 2 * z * (2 * np.pi * fn) * s + (2 * np.pi * fn) ** 2)
            for fn, z in ((7.60, 0.0015), (9.09, 0.0023)))
    sigma = np.abs(h).max() / 100
    rng = np.random.default_rng(20261215)
    covered = 0
    for k in range(60):
        noisy = h + sigma * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
        res = real_part_damping(make_frf(f, noisy), (7.45, 7.75), n_boot=400, seed=k)
        covered += res.zeta_ci95[0] <= 0.0015 <= res.zeta_ci95[1]
        assert abs(res.zeta / 0.0015 - 1) < 0.05
    assert covered >= 52  # nominal 57: at least nominal - 2.5 sd


def _with_neighbour(strength: float, snr: float, band=(8.95, 9.25)):
    """Mode 3 of the Y-structure (9.09 Hz, zeta 0.0023) with a broad mode at 7.6 Hz below it,
    `strength` times its modal constant, and white noise at peak / `snr`."""
    f = np.linspace(8.9, 9.3, 161)
    s = 2j * np.pi * f
    h = sum(a / (s ** 2 + 2 * z * (2 * np.pi * fn) * s + (2 * np.pi * fn) ** 2)
            for fn, z, a in ((9.09, 0.0023, 1.0), (7.6, 0.01, strength)))
    rng = np.random.default_rng(0)
    noisy = h + np.abs(h).max() / snr * (rng.standard_normal(f.size)
                                          + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
    return make_frf(f, noisy), band


def test_a_neighbour_tilting_re_h_is_flagged_and_the_interval_holds_the_mode():
    """A neighbour's share tilts Re H: Eq. (5-1) on its extrema reads about 0.3 % low, beyond
    the noise. The result says so (LEAK, both readings) and its interval spans the mode's own
    reading and holds the true damping; without the widening it would not."""
    frf, band = _with_neighbour(4.0, 1000.0)
    r = real_part_damping(frf, band, n_boot=400)
    assert "LEAK" in r.note and "own extrema" in r.note
    assert r.zeta_ci95[0] <= 0.0023 <= r.zeta_ci95[1]
    assert r.zeta < 0.0023 * (1 - 0.002)                   # the reading itself is tilted
    # a lone mode with the same noise is not flagged
    f = frf.freq_hz
    s = 2j * np.pi * f
    lone = 1 / (s ** 2 + 2 * 0.0023 * (2 * np.pi * 9.09) * s + (2 * np.pi * 9.09) ** 2)
    rng = np.random.default_rng(0)
    noisy = lone + np.abs(lone).max() / 1000.0 * (rng.standard_normal(f.size)
                                                  + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
    assert "LEAK" not in real_part_damping(make_frf(f, noisy), band, n_boot=400).note


def test_a_strong_leak_is_refused_with_both_readings():
    """The benchmark's leak case: mode 2 controlled (7.60 Hz, zeta 0.0423) with mode 3 (9.09
    Hz) above; Eq. (5-1) reads about 9 % low, tens of noise half-widths from the mode's own
    extrema: refused, naming both readings and the remedy."""
    f = 6.8 + 0.0025 * np.arange(561)
    w = 2 * np.pi * f
    h = sum((2 * np.pi * fn) ** 2 / ((2 * np.pi * fn) ** 2 - w ** 2 + 2j * z * 2 * np.pi * fn * w)
            for fn, z in ((7.60, 0.0423), (9.09, 0.0167)))
    rng = np.random.default_rng(1)
    noisy = h + np.abs(h).max() / 200 * (rng.standard_normal(f.size)
                                         + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
    with pytest.raises(InputError, match=r"tilts Re H.*reads zeta 0\.03.*own extrema.*modal fit"):
        real_part_damping(make_frf(f, noisy), (7.2, 8.0), n_boot=400)


def test_noise_free_lines_without_coherence_give_the_exact_value():
    """No coherence and no scatter: the interval collapses to the value; a shift of the
    extrema at round-off is no leak (this raised ZeroDivisionError before)."""
    f = np.linspace(6.0, 9.0, 301)
    res = real_part_damping(make_frf(f, sdof_receptance(f, 7.6, 0.01)), (6.8, 8.4), n_boot=200,
                            seed=1)
    assert res.zeta == pytest.approx(0.01, rel=1e-6)  # as the exact SDOF cases above
    assert res.zeta_ci95[0] <= res.zeta <= res.zeta_ci95[1]
    assert "LEAK" not in res.note


def test_a_peak_outside_the_extrema_is_refused_on_either_side(monkeypatch):
    """The guard reads `not (f_a <= f_pk and f_pk <= f_b)`: it used to parse as `(not ...) and
    ...`, so that a peak of |H| above both extrema passed (issue 36, item 1)."""
    import pipeline.damping.realpart as rp

    frf = make_frf(F, REC, coherence=COH, n_averages=10)
    real = rp.stationary

    for side in (0.9, 1.1):  # both extrema below, then above, the peak
        def moved(theta, order, u0, u1, side=side):
            found = real(theta, order, u0, u1)
            return None if found is None else (found[0] * side, found[1] * side)
        monkeypatch.setattr(rp, "stationary", moved)
        with pytest.raises(InputError, match="no resonance between the extrema"):
            real_part_damping(frf, BAND)
