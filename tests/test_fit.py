"""Transfer-function fit against analytic FRFs: exactness, close modes, edges, coverage."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from pipeline.damping.fit import fit_modes, probe_modes
from pipeline.damping.tfmodel import model_frf
from pipeline.errors import InputError

from conftest import ROOT, make_frf, pyuff_frf_file, sdof_receptance

F = 7.0 + 0.005 * np.arange(601)


def _y_structure_ratio(f):
    """Film sensor 2 / coil of modes 2 and 3 plus the out-of-band mode 4 (V/V)."""
    return (0.3 * sdof_receptance(f, 7.60, 0.00146) - 0.2 * sdof_receptance(f, 9.092, 0.0023)
            + 0.05 * sdof_receptance(f, 36.91, 0.00181))


def test_close_modes_2_and_3_in_one_fit_with_an_out_of_band_residual():
    h = _y_structure_ratio(F)
    res = fit_modes(make_frf(F, h, "voltage", "voltage", np.full(F.size, 0.999), 50), (7, 10), 2)
    (m2, m3) = res.modes
    # the residuals stand in for mode 4 at 37 Hz: a bias of about 1e-7 in frequency
    assert m2.fn_hz == pytest.approx(7.60, rel=1e-6) and m3.fn_hz == pytest.approx(9.092, rel=1e-6)
    # the residuals absorb mode 4 at 37 Hz up to 1e-4 of zeta
    assert m2.zeta == pytest.approx(0.00146, rel=1e-4)
    assert m3.zeta == pytest.approx(0.0023, rel=1e-4)


@pytest.mark.parametrize("quantity,power", [("displacement", 0), ("acceleration", 2),
                                            ("velocity", 1)])
def test_single_mode_each_form_is_exact(quantity, power):
    f = 35.0 + 0.0125 * np.arange(401)
    h = (2j * np.pi * f) ** power * sdof_receptance(f, 36.91, 0.00181)
    res = fit_modes(make_frf(f, h, quantity, "force", np.full(f.size, 0.999), 10), (35, 40))
    assert res.modes[0].zeta == pytest.approx(0.00181, rel=1e-6)
    assert res.modes[0].fn_hz == pytest.approx(36.91, rel=1e-9)


def test_mode_near_the_band_edge_and_uneven_lines(rng):
    f = np.sort(rng.uniform(7.55, 8.2, 300))
    h = 0.3 * sdof_receptance(f, 7.60, 0.00146) - 0.2 * sdof_receptance(f, 9.092, 0.0023)
    res = fit_modes(make_frf(f, h, "voltage", "voltage", np.full(f.size, 0.999), 50),
                    (f[0], f[-1]))
    # mode 3 (9.09 Hz) lies just above the band; the residuals approximate it, at a bias of 0.15 %
    assert res.modes[0].zeta == pytest.approx(0.00146, rel=3e-3)
    assert res.modes[0].fn_hz == pytest.approx(7.60, rel=1e-5)


def test_interval_coverage_on_noisy_fits(rng):
    """100 seeded noisy FRFs (50 averages): each mode's 95 % interval covers its zeta.

    Binomial standard error of a 95 % rate over 100 draws is 2.2 %; 88 is 3.2 below 95.
    """
    h = _y_structure_ratio(F)
    noise = 0.005 * np.abs(h).max()
    coh = np.abs(h) ** 2 / (np.abs(h) ** 2 + noise ** 2 * 50)
    covered = np.zeros(2, dtype=int)
    for _ in range(100):
        hn = h + noise * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)) / np.sqrt(2)
        res = fit_modes(make_frf(F, hn, "voltage", "voltage", coh, 50), (7, 10), 2)
        covered += [lo <= z <= hi for (lo, hi), z in
                    zip([m.zeta_ci95 for m in res.modes], (0.00146, 0.0023))]
    assert np.all(covered >= 88), covered
    assert np.all(covered <= 100)


def test_refusals(rng):
    noise_only = make_frf(F, 1e-3 * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)))
    with pytest.raises(InputError):
        fit_modes(noise_only, (7, 10), 2)
    with pytest.raises(InputError, match="too few"):
        fit_modes(make_frf(F, _y_structure_ratio(F)), (7.0, 7.02), 2)


@pytest.mark.slow
def test_cli_fit_on_a_pyuff_file(tmp_path):
    h = _y_structure_ratio(F)
    path = pyuff_frf_file(tmp_path / "y.uff", F, h, coherence=np.full(F.size, 0.999),
                          num_type=1, num_label="V", den_type=1, den_label="V", id2="averages=50")
    out = subprocess.run([sys.executable, "-m", "pipeline", "damping", str(path), "--method",
                          "fit", "--band", "7", "10", "--modes", "2", "--json"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["method"] == "fit" and data["form"] == "V/V"
    assert [round(m["fn_hz"], 3) for m in data["modes"]] == [7.6, 9.092]


def test_a_one_mode_fit_over_two_modes_reports_its_lack_of_fit(rng):
    """The default one mode over a band with two: the residuals are not white, the result says
    so, the JSON names the fix, and the two-mode fit is white."""
    from pipeline.stages import frf_json

    f = np.linspace(20.0, 40.0, 1001)
    s = 2j * np.pi * f
    h = sum(a / (s ** 2 + 2 * z * (2 * np.pi * fn) * s + (2 * np.pi * fn) ** 2)
            for fn, z, a in ((28.0, 0.01, 1.0), (31.0, 0.01, 0.4)))
    coh = np.full(f.size, 0.995)
    noisy = h + 0.02 * np.abs(h).mean() * (rng.standard_normal(f.size) +
                                           1j * rng.standard_normal(f.size))
    frf = make_frf(f, noisy, coherence=coh, n_averages=20)
    one = fit_modes(frf, (20.0, 40.0), 1)
    assert one.misfit.startswith("lack of fit") and one.residual_lag1 > 0.5
    out = frf_json("x", frf, one, "fit")
    assert "--modes 2 fits white residuals" in out["misfit"]
    two = fit_modes(frf, (20.0, 40.0), 2)
    assert two.misfit == "" and abs(two.residual_lag1) < 4 / np.sqrt(f.size)
    assert [m.fn_hz for m in two.modes] == pytest.approx([28.0, 31.0], rel=1e-3)


def test_coherence_without_averages_shapes_the_noise(rng):
    """A file with coherence but no stated number of averages (a Dewesoft .mat): the line noise
    follows the coherence, scaled by the lines' scatter, so the fit's weights are right and its
    reduced chi-square near one; and no warning reaches stderr from the fit's trial steps."""
    import warnings

    f = np.linspace(15.0, 25.0, 601)
    h = sdof_receptance(f, 20.0, 0.01)
    coh = np.clip(0.999 - 0.3 * np.exp(-((f - 17.0) / 0.4) ** 2), 0, 1)  # a poor patch
    sigma = np.abs(h) * np.sqrt((1 - coh) / (coh * 2 * 30))
    noisy = h + sigma * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    frf = make_frf(f, noisy, coherence=coh)  # no n_averages
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = fit_modes(frf, (15.0, 25.0), 1)
    assert "shaped by the coherence" in res.noise
    assert 0.7 < res.chi2_reduced < 1.3
    assert res.modes[0].zeta_ci95[0] <= 0.01 <= res.modes[0].zeta_ci95[1]


def test_a_mode_narrower_than_the_line_spacing_is_flagged():
    from pipeline.stages import frf_json

    f = np.arange(10.0, 30.0, 0.25)
    h = sdof_receptance(f, 20.1, 0.002)  # half-power bandwidth 0.08 Hz: a third of a line
    frf = make_frf(f, h * (1 + 1e-4 * np.sin(7 * f)))
    try:
        res = fit_modes(frf, (10.0, 30.0), 1)
    except InputError:
        return  # refusing is as good as flagging
    assert any(n.startswith("RESOLUTION") for n in res.notes)
    assert "RESOLUTION" in frf_json("x", frf, res, "fit")["note"]
    assert "noise_model" in frf_json("x", frf, res, "fit")


def _leak_frf(seed: int = 0):
    f = np.linspace(6.8, 8.2, 561)
    s = 2j * np.pi * f
    h = sum(a / (s ** 2 + 2 * z * (2 * np.pi * fn) * s + (2 * np.pi * fn) ** 2)
            for fn, z, a in ((7.60, 0.0423, 1.0), (9.09, 0.0167, 1.5)))
    rng = np.random.default_rng(seed)
    noisy = h * (1 + 0.002 * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)))
    return make_frf(f, noisy, coherence=np.full(f.size, 0.9995), n_averages=50)


def test_a_mode_leaking_in_from_outside_the_band_is_found_and_fitted():
    """Table 5-3's case: a one-mode fit of a band with a strong mode just above it is biased
    with R0, U2 and R2 alone (the interval misses the truth); the F-test on the lines wants a
    fourth-order upper residual term, the fit adds the upper terms to order 8, says so, and its
    interval holds the truth with white residuals."""
    frf = _leak_frf()
    res = fit_modes(frf, (6.8, 8.2), 1)
    bare = probe_modes(frf, (6.8, 8.2), 1)   # R0, U2, R2 only
    m, b = res.modes[0], bare.modes[0]
    assert not b.zeta_ci95[0] <= 0.0423 <= b.zeta_ci95[1]  # the three terms leave it biased
    assert [(side, p) for side, p, _ in res.residual_terms] == [("upper", 4), ("upper", 6),
                                                               ("upper", 8)]
    assert any(n.startswith("LEAK") and "above" in n for n in res.notes)
    assert m.zeta_ci95[0] <= 0.0423 <= m.zeta_ci95[1]
    assert m.fn_ci95_hz[0] <= 7.60 <= m.fn_ci95_hz[1]
    assert not res.misfit


def test_a_fit_with_its_residual_terms_given_refits_that_model_without_the_leak_test():
    """residual_terms refits the model a fit chose (the chain's smoothed and simulated lines are
    fitted so): the leak fit's own terms give its result back, and none gives the bare model,
    where the leak test would add the terms again."""
    frf = _leak_frf()
    res = fit_modes(frf, (6.8, 8.2), 1)
    terms = tuple((side, p) for side, p, _ in res.residual_terms)
    same = fit_modes(frf, (6.8, 8.2), 1, residual_terms=terms)
    assert same.modes[0].zeta == pytest.approx(res.modes[0].zeta, rel=1e-6)
    assert [(side, p) for side, p, _ in same.residual_terms] == list(terms)
    assert not any(n.startswith("LEAK") for n in same.notes)  # the test did not run again
    bare = fit_modes(frf, (6.8, 8.2), 1, residual_terms=())
    assert bare.residual_terms == () and not any(n.startswith("LEAK") for n in bare.notes)
    assert bare.modes[0].zeta == pytest.approx(probe_modes(frf, (6.8, 8.2), 1).modes[0].zeta,
                                               rel=1e-3)


def test_the_fitted_model_with_leak_terms_is_what_the_json_draws():
    """model_frf from the JSON (the report's fitted curve) is the fit's own model, with the
    residual terms it added: its residuals on the lines are the fit's rms residual."""
    frf = _leak_frf(1)
    res = fit_modes(frf, (6.8, 8.2), 1)
    from pipeline.stages import frf_json

    assert res.residual_terms
    out = frf_json("x", frf, res, "fit")
    model = model_frf(frf.freq_hz, out["modes"], out, out["motion_order"])
    assert np.sqrt(np.mean(np.abs(model - frf.h) ** 2)) == pytest.approx(res.rms_residual,
                                                                         rel=1e-9)


def test_a_lone_mode_gains_no_leak_terms():
    """The F-test holds its level: lone modes in white noise (50 seeds) keep R0, U2 and R2."""
    f = np.linspace(40.0, 56.0, 401)
    s = 2j * np.pi * f
    wn = 2 * np.pi * 48.0
    h = 1 / (s ** 2 + 2 * 0.01 * wn * s + wn ** 2)
    gained = 0
    for seed in range(50):
        rng = np.random.default_rng(seed)
        noisy = h + 0.01 * np.abs(h).max() * (rng.standard_normal(f.size)
                                              + 1j * rng.standard_normal(f.size))
        gained += bool(fit_modes(make_frf(f, noisy), (40.0, 56.0), 1).residual_terms)
    assert gained <= 1


def _stepped_sine(rng, lines_per_band, rel_error, spike=0.0):
    """A stepped-sine accelerance of one mode (20 Hz, zeta 0.02) over +-6 half-power bands, a
    complex multiplicative error of `rel_error` per line, no coherence, and optionally one line
    off by `spike` times the peak."""
    bw = 2 * 0.02 * 20.0
    f = np.arange(20.0 - 6 * bw, 20.0 + 6 * bw, bw / lines_per_band)
    h = -(2 * np.pi * f) ** 2 * sdof_receptance(f, 20.0, 0.02)
    e = rel_error * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
    h = h * (1 + e)
    if spike:
        h[f.size // 3] += spike * np.abs(h).max()
    return make_frf(f, h, "acceleration")


def test_a_multiplicative_error_is_modelled_from_the_residuals(rng):
    """1 % multiplicative error at 10 lines per half-power band, no coherence: with one
    variance for every line the interval covered 60 of 100; with the a + b |H|^2 noise the
    residuals show, refitted, and the leverage-corrected sandwich, at least 90 (nominal 95,
    binomial error 2.2 %). Equal-variance lines keep the one variance (Breusch-Pagan at 0.1 %)."""
    covered = grown = 0
    for _ in range(100):
        res = fit_modes(_stepped_sine(rng, 10, 0.01), (15.2, 24.8))
        grown += "growing with |H|" in res.noise
        m = res.modes[0]
        covered += m.zeta_ci95[0] <= 0.02 <= m.zeta_ci95[1]
    assert grown >= 90 and covered >= 90, (grown, covered)
    flat = make_frf(F, sdof_receptance(F, 8.0, 0.01) + 1e-3 * (
        rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)))
    assert "growing" not in fit_modes(flat, (7.5, 8.5)).noise


def test_an_outlying_line_is_flagged(rng):
    """One line off by 5 % of the peak (a dropped sample, a mains line): flagged by its
    frequency; clean lines raise no flag in 49 of 50 fits or more (the test is at 0.1 %)."""
    spiked = _stepped_sine(rng, 10, 0.0, spike=0.05)
    res = fit_modes(spiked, (15.2, 24.8))
    assert res.flags and "OUTLIER: 1 line(s)" in res.flags[0]
    assert f"{spiked.freq_hz[spiked.freq_hz.size // 3]:.6g} Hz" in res.flags[0]
    clean = sum(bool(fit_modes(_stepped_sine(rng, 10, 0.01), (15.2, 24.8)).flags)
                for _ in range(50))
    assert clean <= 1


@pytest.mark.slow
def test_half_power_models_a_multiplicative_error(rng):
    """The half-power bootstrap with the scatter's one variance covered 36 of 100 at 1 %
    multiplicative error and 10 lines per band; with the noise a local model's residuals show,
    at least 85 (the method's own line-interpolation bias, +0.25 % of zeta against a scatter
    of 1.2 %, costs it a few)."""
    from pipeline.damping.halfpower import half_power_damping

    covered = sum(
        lo <= 0.02 <= hi for lo, hi in (
            half_power_damping(_stepped_sine(rng, 10, 0.01), (15.2, 24.8), n_boot=300,
                               seed=k).zeta_ci95 for k in range(100)))
    assert covered >= 85, covered


def test_many_modes_start_from_the_peaks_where_the_rfp_loses_its_poles():
    """Above RFP_MAX_MODES the rational fraction polynomial's monomials of order 2N lose the
    poles (9 % in frequency at 8 modes here); the fit starts from the peaks instead and still
    lands on every mode. At the limit it keeps the polynomial's start."""
    from pipeline.damping.tfmodel import RFP_MAX_MODES, rfp_poles

    for n in (RFP_MAX_MODES, RFP_MAX_MODES + 2):
        rng = np.random.default_rng(n)
        fn = np.linspace(10.0, 10.0 + 8.0 * n, n)
        f = np.linspace(fn[0] - 5, fn[-1] + 5, 40 * n + 200)
        h = sum(sdof_receptance(f, a, 0.02) for a in fn)
        h = h + 1e-3 * np.abs(h).mean() * (rng.standard_normal(f.size) +
                                           1j * rng.standard_normal(f.size))
        res = fit_modes(make_frf(f, h, coherence=np.full(f.size, 0.9999), n_averages=50),
                        (f[0], f[-1]), n)
        assert res.start.startswith("rational" if n == RFP_MAX_MODES else "peak picking")
        got = np.array([m.fn_hz for m in res.modes])
        # the fit's error on these lines: about 1e-5 of fn, 6e-5 at most over 6-11 modes
        assert np.max(np.abs(got / fn - 1)) < 2e-4
        if n == RFP_MAX_MODES:  # the polynomial's own start, measured 0.08 % off at 6 modes
            w = 2 * np.pi * f
            start = np.sort(np.abs(rfp_poles(w, h, np.ones(f.size), n))) / (2 * np.pi)
            assert np.max(np.abs(start / fn - 1)) < 5e-3
