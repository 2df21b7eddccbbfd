"""The measurement chain taken out of damping results: the window's smoothing and line
correlation against their closed forms, and the resolution bias of FRFs that `pipeline frf`
estimated from time-domain simulations, removed where the FRF says how it was made."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as ss

from conftest import ROOT
from pipeline import stages
from pipeline.damping.chain import (Chain, chain_of, error_correlation, kernel, line_correlation,
                                    smoothed, variance_factor)
from pipeline.records import Channel, FRFRecord, TimeRecord
from pipeline.spectral import FRFSettings, estimate_frfs

FN, ZETA, FS = 20.0, 0.02, 256.0
BW = 2 * ZETA * FN  # half-power bandwidth, Hz


def _system():
    wn = 2 * np.pi * FN
    b, a, _ = ss.cont2discrete(([1.0, 0, 0], [1.0, 2 * ZETA * wn, wn ** 2]), 1 / FS,
                               method="zoh")
    return b.ravel(), a


def _h1(lines_per_band: float, seed: int, n_avg: int = 30, noise: float = 0.02) -> FRFRecord:
    """H1 (Hann, 50 % overlap, `n_avg` segments) of a time-domain simulation of an SDOF with
    output noise of `noise` times the response's RMS, at `lines_per_band` lines per half-power
    band."""
    b, a = _system()
    seg = int(round(FS / (BW / lines_per_band)))
    n = seg * (n_avg + 1) // 2
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n + 4096)
    y = ss.lfilter(b, a, x)[4096:]  # the start-up transient left out
    x = x[4096:]
    y = y + noise * np.std(y) * rng.standard_normal(n)
    force = TimeRecord(0.0, 1 / FS, x, Channel("force", "force"))
    acc = TimeRecord(0.0, 1 / FS, y, Channel("acc", "acceleration"))
    return estimate_frfs(force, [acc], FRFSettings(segment_n=seg)).frfs[0]


def test_the_hann_kernel_and_its_line_correlation_have_their_closed_forms():
    u, k = kernel("hann")
    assert abs(k.sum() - 1) < 1e-12 and abs(u @ k) < 1e-12
    # sum of w^2 e^(-2 pi j n / N) / sum w^2 for Hann is -2/3, then 1/6 at lag 2
    np.testing.assert_allclose(line_correlation("hann")[:3], [1, 4 / 9, 1 / 36], atol=1e-12)
    np.testing.assert_allclose(line_correlation("rect")[:3], [1, 0, 0], atol=1e-12)
    # a constant and a straight line are unchanged by the smoothing
    f = np.linspace(10, 30, 41)
    np.testing.assert_allclose(smoothed(lambda v: 2 + 0.5j * v, f, Chain("hann")), 2 + 0.5j * f,
                               rtol=1e-12)


def test_the_variance_factor_of_correlated_lines_is_one_plus_twice_their_correlations():
    # Hann: 1 + 2 (4/9 + 1/36), over the 3 lags it correlates; independent lines: 1
    assert variance_factor({"window": "hann"}) == pytest.approx(1 + 2 * (4 / 9 + 1 / 36), abs=1e-9)
    assert error_correlation({"window": "hann"}).size == 3
    for independent in ({}, {"window": "rect"}, {"window": "force-exponential"},
                        {"window": "hann", "hits": "5"}):
        assert variance_factor(independent) == 1.0


def test_only_an_frf_that_states_its_window_is_corrected():
    frf = _h1(4, 0)
    assert chain_of(frf) == Chain("hann")
    bare = FRFRecord(frf.freq_hz, frf.h, frf.response, frf.reference, coherence=frf.coherence,
                     n_averages=frf.n_averages)
    assert chain_of(bare) is None
    band = (FN - 6 * BW, FN + 6 * BW)
    out = stages.damping(bare, file="x", method="fit", band_hz=band)
    assert "chain" not in out


@pytest.mark.slow
@pytest.mark.parametrize("lines", [2, 4, 10])
def test_the_fit_s_resolution_bias_is_removed_and_its_interval_covers(lines):
    band = (FN - 6 * BW, FN + 6 * BW)
    raw, fixed = [], []
    for seed in range(20):
        frf = _h1(lines, seed)
        bare = FRFRecord(frf.freq_hz, frf.h, frf.response, frf.reference,
                         coherence=frf.coherence, n_averages=frf.n_averages)
        m = stages.estimate(bare, file="x", method="fit", band_hz=band).modes[0]
        raw.append({"zeta": m.zeta, "zeta_ci95": m.zeta_ci95})
        out = stages.damping(frf, file="x", method="fit", band_hz=band)
        assert not out.get("flags") and not out.get("misfit"), (out.get("flags"), out.get("misfit"))
        fixed.append(out["modes"][0])
    bias_raw = np.mean([m["zeta"] for m in raw]) / ZETA - 1
    bias = np.mean([m["zeta"] for m in fixed]) / ZETA - 1
    # the bias the window makes, about (line spacing / half-power band)^2, from 24 % at 2 lines
    assert bias_raw > {2: 0.15, 4: 0.03, 10: 0.005}[lines]
    # what is left: 2, 4 and 12 % of the raw bias at 2, 4 and 10 lines (-0.49, -0.21, +0.10 %
    # of zeta), each within 1.5 standard errors of these 20 draws' mean of zero; before the
    # simulated noise left out the leakage's incoherence and used one seed for every FRF it
    # was -1.6, -0.64, +0.19 %
    assert abs(bias) < bias_raw * {2: 0.15, 4: 0.25, 10: 0.3}[lines]
    covered = sum(m["zeta_ci95"][0] <= ZETA <= m["zeta_ci95"][1] for m in fixed)
    # 95 % intervals: at least 17 of 20 cover with probability 0.98; an interval that covered
    # at 85 % would pass only with probability 0.65
    assert covered >= 17, covered
    assert sum(m["zeta_ci95"][0] <= ZETA <= m["zeta_ci95"][1] for m in raw) <= {2: 0, 4: 2, 10: 10}[lines]
    # the intervals are not merely wide: their mean half-width is within a factor 1.6 of
    # 1.96 x the scatter of the estimates
    half = np.mean([(m["zeta_ci95"][1] - m["zeta_ci95"][0]) / 2 for m in fixed])
    assert half < 1.6 * 1.96 * np.std([m["zeta"] for m in fixed])


@pytest.mark.parametrize("lines", [2, 4, 10])
def test_the_simulated_output_noise_is_the_incoherence_beyond_the_window_s_leakage(lines):
    """The chain's simulation adds as output noise what the FRF's incoherence holds beyond the
    leakage a noise-free simulation of the same chain shows. Against the known noise of the
    time-domain simulation (2 % of the response's RMS), over 6 seeds, where the leakage near the resonance is some 50, 14 and 2 times the noise at 2, 4 and 10
    lines per half-power band (a median of the differences, weighing every line alike, read
    0 at 2 lines)."""
    from pipeline.stages.chain import _incoherent, _simulation, output_noise

    b, a = _system()
    band = (FN - 6 * BW, FN + 6 * BW)
    ratios = []
    for seed in range(6):
        frf = _h1(lines, seed)
        out = stages.estimate(frf, file="x", method="fit", band_hz=band).to_dict()
        simulate = _simulation(frf, out, Chain("hann"), [(FN, ZETA)])
        leak = np.mean([_incoherent(simulate(0.0), band) for _ in range(2)], axis=0)
        ratios.append(output_noise(_incoherent(frf, band), leak))
    # the truth: the noise's variance over the unit force's, 0.02^2 times the response's
    # variance, the sum of the impulse response's squares
    truth = 0.02 ** 2 * np.sum(ss.lfilter(b, a, np.r_[1.0, np.zeros(2 ** 14)]) ** 2)
    # measured: 0.80, 0.99 and 0.99 of it at 2, 4 and 10 lines; at 2 lines one seed reads 0.12
    # and another 1.32, the noise being a fiftieth of the leakage there (what it changes is the
    # fit's weights off the resonance)
    lo, hi = (0.6, 1.4) if lines == 2 else (0.85, 1.15)
    assert lo < np.mean(ratios) / truth < hi, np.array(ratios) / truth


def test_coarser_lines_than_the_model_can_take_are_flagged():
    frf = _h1(0.7, 0)
    band = (FN - 8 * BW, FN + 8 * BW)
    out = stages.damping(frf, file="x", method="fit", band_hz=band)
    assert any(f.startswith("RESOLUTION: the hann window's resolution bias") for f in out["flags"])


def test_an_impact_frf_s_exponential_window_is_taken_out_of_its_damping():
    from test_frf import FS as IMPACT_FS, _impact_record, records

    x, y = _impact_record([1.0, 5.0, 9.0], [1.0, 1.0, 1.0])
    force, resp = records(x, [y], quantity="displacement")
    frf = estimate_frfs(force, resp, FRFSettings(impact=True, segment_n=int(4 * IMPACT_FS),
                                                 exp_tau_s=0.5)).frfs[0]
    out = stages.damping(frf, file="x", method="fit", band_hz=(15.0, 25.0))
    mode = out["modes"][0]
    assert out["chain"]["exp_tau_s"] == 0.5 and out["chain"]["impact"]
    # the window alone adds 1 / (omega_n tau) = 0.016 to the true 0.02
    assert abs(mode["zeta"] - 0.02) < 5e-4 and mode["zeta_ci95"][0] <= 0.02 <= mode["zeta_ci95"][1]
    # its lines' correlation over about T / tau = 8 lines is not in the interval: said
    assert any(f.startswith("CORRELATED LINES: the exponential window (tau = 0.5 s) correlates "
                            "the FRF's errors over about 8 lines") for f in out["flags"])
    # half power, whose fn has no interval, loses the window's damping too
    hp = stages.damping(frf, file="x", method="half-power", band_hz=(15.0, 25.0))["modes"][0]
    assert hp["fn_ci95_hz"] is None and abs(hp["zeta"] - 0.02) < 2e-3


def test_a_bias_that_cannot_be_computed_is_flagged_not_hidden(monkeypatch):
    from pipeline.errors import InputError
    from pipeline.stages import chain

    frf = _h1(4, 0)
    out = stages.damping(frf, file="x", method="fit", band_hz=(FN - 6 * BW, FN + 6 * BW))

    def refuse(_):
        raise InputError("no pair of extrema")

    plain = dict(out, modes=[{k: v for k, v in m.items()} for m in out["modes"]])
    plain.pop("chain")
    res = chain.corrected(frf, plain, "fit", refuse)
    assert res["modes"] == plain["modes"]
    assert res["flags"][-1].startswith("RESOLUTION: the hann window's resolution bias could not")


def test_an_frf_that_does_not_say_how_it_was_made_gets_the_hann_bound_flagged():
    frf = _h1(4, 0)
    bare = FRFRecord(frf.freq_hz, frf.h, frf.response, frf.reference, coherence=frf.coherence,
                     n_averages=frf.n_averages)
    band = (FN - 6 * BW, FN + 6 * BW)
    out = stages.damping(bare, file="x", method="fit", band_hz=band)
    raw = stages.estimate(bare, file="x", method="fit", band_hz=band).modes[0]
    m = out["modes"][0]
    # the value stays; the interval reaches down over a Hann window's bias, the upper end stays
    assert m["zeta"] == raw.zeta and m["zeta_ci95"][1] == raw.zeta_ci95[1]
    assert m["zeta_ci95"][0] < raw.zeta_ci95[0] - 0.03 * ZETA
    assert m["zeta_ci95"][0] <= ZETA
    assert any(f.startswith("RESOLUTION: the mode near") and
               "a Hann (assumed: the files do not say) window's resolution bias" in f
               for f in out["flags"])
    # a swept sine says so, and is left alone
    swept = FRFRecord(frf.freq_hz, frf.h, frf.response, frf.reference, coherence=frf.coherence,
                      n_averages=frf.n_averages, settings={"measurement": "swept sine"})
    assert stages.damping(swept, file="x", method="fit", band_hz=band)["modes"][0]["zeta_ci95"] \
        == list(raw.zeta_ci95)


def test_the_chain_survives_the_canonical_csv_and_a_swept_sine_is_read_from_the_id_lines(tmp_path):
    from pipeline.io import csv as csv_format, read_frf

    frf = _h1(4, 0)
    path = tmp_path / "frf.csv"
    path.write_text(csv_format.format_record(frf), encoding="utf-8")
    back = read_frf(path)
    assert chain_of(back) == Chain("hann") and back.settings["segment_n"] == frf.settings["segment_n"]
    swept = read_frf(ROOT / "raw/5.2/mode2_uncontrolled.uff")
    assert swept.settings["measurement"] == "swept sine"
    assert read_frf(ROOT / "raw/5.1/mode1_uncontrolled.uff").settings["measurement"] == "swept sine"


@pytest.mark.slow
def test_damping_offers_half_power_and_the_sine_fit():
    from pipeline.cli import main
    import contextlib
    import io
    import json

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["damping", str(ROOT / "raw/5.2/mode1_uncontrolled_decay.uff"), "--method",
                     "sine-fit", "--json"]) == 0
    sine = json.loads(buf.getvalue())
    assert sine["method"] == "sine-fit" and abs(sine["modes"][0]["fn_hz"] - 1.38) < 0.01
    assert sine["modes"][0]["zeta_ci95"][0] < sine["modes"][0]["zeta"] < sine["modes"][0]["zeta_ci95"][1]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["damping", str(ROOT / "raw/5.1/mode1_uncontrolled.uff"), "--method",
                     "half-power", "--band", "4.85", "5.12", "--json"]) == 0
    half = json.loads(buf.getvalue())
    assert half["method"] == "half-power" and half["band_hz"] == [4.85, 5.12]
    assert abs(half["modes"][0]["zeta"] / 0.00697 - 1) < 0.02  # Table 5-1's mode 1


def test_half_power_on_windowed_lines_takes_the_bias_out_too():
    frf = _h1(4, 0)
    band = (FN - 6 * BW, FN + 6 * BW)
    raw = stages.estimate(frf, file="x", method="half-power", band_hz=band).zeta
    out = stages.damping(frf, file="x", method="half-power", band_hz=band)
    assert out["chain"]["modes"][0]["zeta_bias"] > 0.02 * ZETA
    assert abs(out["modes"][0]["zeta"] - ZETA) < abs(raw - ZETA)


def test_an_interval_that_reaches_zero_damping_is_a_refusal():
    from pipeline.damping.sinefit import decaying_sinusoid_fit
    from pipeline.errors import InputError

    rng = np.random.default_rng(0)
    t = np.arange(400) / 200
    y = np.exp(-0.0002 * 2 * np.pi * 5 * t) * np.cos(2 * np.pi * 5 * t) + 0.3 * rng.standard_normal(t.size)
    rec = TimeRecord(0.0, 1 / 200, y, Channel("y", "displacement"))
    res = decaying_sinusoid_fit(rec)
    assert res.zeta_ci95[0] < 0
    with pytest.raises(InputError, match=r"the damping near 5\.\d+ Hz is not resolved: its 95 % "
                                         r"interval -0\.\d+ \.\. 0\.\d+ reaches zeta <= 0"):
        stages.damping(rec, file="x", method="sine-fit", band_hz=None, result=res)


def test_modal_and_modes_take_the_window_s_bias_out(tmp_path):
    from test_frf import _write_time_uff, random_test

    from pipeline.cli import main
    import contextlib
    import io
    import json

    x, ys = random_test()
    _write_time_uff(tmp_path / "run.uff", x, ys)

    def run(*args):
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            assert main(list(args)) == 0
        return json.loads(buf.getvalue())

    run("frf", str(tmp_path / "run.uff"), "--input", "1:+Z", "--df", "0.25", "-o",
        str(tmp_path / "set.uff"), "--json")
    # 3.4 lines per half-power band at 20 Hz (zeta 0.02): Hann's bias is about +5 % of zeta
    # (+5.3 % over 18 such sets, bounded and flagged before modal took it out; +0.6 % after)
    modal = run("modal", str(tmp_path / "set.uff"), "--band", "10", "70", "--json")
    first, removed = modal["modes"][0], modal["chain"]["modes"][0]["zeta_bias"]
    assert modal["chain"]["window"] == "hann" and 0.02 * 0.01 < removed < 0.02 * 0.1
    assert abs(first["zeta"] - 0.02) < abs(first["zeta"] + removed - 0.02)
    assert not any(f.startswith("RESOLUTION") for f in modal.get("flags", []))
    # modes: each peak's fit through the chain, as pipeline damping's fit
    modes = run("modes", str(tmp_path / "set.uff"), "--dataset", "1", "--json")
    first, removed = modes["modes"][0], modes["chain"]["modes"][0]["zeta_bias"]
    assert first["zeta_ci95"][0] <= 0.02 <= first["zeta_ci95"][1]
    assert modes["chain"]["window"] == "hann" and 0.02 * 0.01 < removed < 0.02 * 0.1
    assert not any(f.startswith("RESOLUTION") for f in modes.get("flags", []))
    # the measured beam of pyuff's showcase: 1 Hz lines, half-power bands of 0.05-0.25 lines
    beam = run("modal", str(ROOT / "tests/data/real/pyuff/measurement.uff"), "--band", "2",
               "1000", "--json")
    assert all(m["zeta_ci95"][0] == 0.0 for m in beam["modes"])
    assert sum("the lines do not resolve its zeta" in f for f in beam["flags"]) == len(beam["modes"])


def test_modes_allows_a_windowed_peak_the_coherence_its_leakage_takes():
    """At 2 lines per half-power band a Hann H1 of a clean mode has a coherence of about 0.8 at
    its peak from the leakage alone: modes refused half the chain bench's draws so (this one's
    least coherence on the band is 0.71). The coherence tested is now what the leakage of the
    fitted mode leaves; a mains harmonic's notch on the same FRF is still refused, saying so."""
    import dataclasses

    from pipeline.peaks import search_modes

    frf = _h1(2, 1)
    band = (FN - 6 * BW, FN + 6 * BW)
    (peak,), rejected = search_modes(frf, band_hz=band)
    assert abs(peak.fn_hz - FN) < 0.1 and peak.zeta is not None and not rejected
    assert frf.coherence[np.abs(frf.freq_hz - FN) <= BW / 2].min() < 0.75
    mode = stages.modes(frf, file="x", band_hz=band)["modes"][0]
    assert mode["zeta_ci95"][0] <= ZETA <= mode["zeta_ci95"][1]
    k = int(np.searchsorted(frf.freq_hz, 23.0))
    h, coh = frf.h.copy(), frf.coherence.copy()
    coh[k:k + 2], h[k:k + 2] = 0.005, 4 * h[k:k + 2]
    found, rejected = search_modes(dataclasses.replace(frf, h=h, coherence=coh), band_hz=band)
    assert [round(p.fn_hz) for p in found] == [20]
    assert [round(r.peak_hz, 1) for r in rejected] == [23.2]
    assert "of what the hann window's leakage alone leaves" in rejected[0].reason


def test_the_chain_s_correction_does_not_jump_with_the_band_s_edge_lines():
    """The resolution bias is the fixed point of the fit on the window-smoothed model. Its leak
    test, run afresh on each smoothed model, added terms to some and not to others: at 2 lines
    the corrected zeta of this draw moved by 3.1 of its standard deviations when the band lost
    its two edge lines, 6 half-power bandwidths from the mode. The fit's own terms are kept
    now; the two estimates are nested, so they may differ by a fraction of one sd."""
    frf = _h1(2, 13)
    band = (FN - 6 * BW, FN + 6 * BW)
    full, inner = (stages.damping(frf, file="x", method="fit", band_hz=b)["modes"][0]
                   for b in (band, (band[0] + 1e-9, band[1] - 1e-9)))
    sd = (full["zeta_ci95"][1] - full["zeta_ci95"][0]) / 3.92
    assert abs(inner["zeta"] - full["zeta"]) < sd


def test_compare_takes_the_chain_out_as_damping_does():
    """`pipeline compare` on an FRF that states its window gives each method's estimate as
    `pipeline damping` gives it (the resolution bias removed), not the estimators' raw values."""
    frf = _h1(4, 1)
    band = (FN - 6 * BW, FN + 6 * BW)
    (mode,) = stages.compare(frf, file="x", band_hz=band, n_modes=1)["modes"]
    by = {e["method"]: e for e in mode["estimates"]}
    fit = stages.damping(frf, file="x", method="fit", band_hz=band)["modes"][0]
    assert by["fit"]["zeta"] == pytest.approx(fit["zeta"], rel=1e-12)
    raw = stages.estimate(frf, file="x", method="fit", band_hz=band).modes[0].zeta
    assert abs(raw - fit["zeta"]) > 0.01 * ZETA  # the correction is not negligible at 4 lines
    rp = stages.damping(frf, file="x", method="real-part", band_hz=tuple(by["real-part"]["band_hz"]))
    assert by["real-part"]["zeta"] == pytest.approx(rp["modes"][0]["zeta"], rel=1e-12)


def test_half_power_on_windowed_lines_too_coarse_for_its_interval_is_flagged():
    """Below 6 lines per half-power band of a Hann FRF half power's interval covered 85-90 % in
    the chain bench: flagged RESOLUTION; at 10 lines it holds and is not."""
    band = (FN - 6 * BW, FN + 6 * BW)
    coarse = stages.damping(_h1(4, 2), file="x", method="half-power", band_hz=band)
    assert any(f.startswith("RESOLUTION: half power on") for f in coarse.get("flags", []))
    fine = stages.damping(_h1(10, 2), file="x", method="half-power", band_hz=band)
    assert not any(f.startswith("RESOLUTION: half power") for f in fine.get("flags", []))


def test_a_trial_pole_the_lines_hardly_see_does_not_break_the_modal_fit(tmp_path):
    """One random test of the set above (seed 215) led a trial pole's parameter to a J^T J
    diagonal rounded to about zero, whose 1e-300 floor overflowed the Levenberg-Marquardt
    scaling: a LinAlgError traceback. The scale is floored at 1e-8 of the largest now."""
    from test_frf import _write_time_uff, random_test

    from pipeline.cli import main

    _write_time_uff(tmp_path / "run.uff", *random_test(seed=215))
    assert main(["frf", str(tmp_path / "run.uff"), "--input", "1:+Z", "--df", "0.25", "-o",
                 str(tmp_path / "set.uff")]) == 0
    assert main(["modal", str(tmp_path / "set.uff"), "--band", "10", "70", "--json"]) == 0



def test_the_resolution_correction_s_gain_spreads_a_close_pair_s_dampings_apart():
    """The correction's response to the fitted poles (:func:`pipeline.modal.leakage.
    _correction_gain`, which carries each set simulated through the chain as the data is
    carried): about the identity for modes 20 and 31 Hz apart (within 2 %), but for a pair 0.5 %
    apart it amplifies each zeta (by 13 % here) and subtracts the other's (-0.12): the two
    dampings are pushed apart, which the intervals missed without it (80-87 % coverage in the
    chain bench, 93-95 % with it)."""
    from pipeline.bench import chain as cb
    from pipeline.modal import leakage
    from pipeline.modal.frfset import frf_set
    from pipeline.modal.globalfit import fit_set
    from pipeline.poles import pole_rad_s

    gains = {}
    for name in ("modal-2ref-h1-hann-10-lines-pair-0.5pct", "modal-h1-hann-10-lines-4-responses"):
        case = next(c for c in cb.CASES if c.name == name)
        recs = [r for k, ref in enumerate(case.refs) for r in cb.windowed_set(
            case.lines_per_band, 7 + k * 2 ** 32, ref, case.modal_modes).frfs]
        fs = frf_set(recs).band(*cb.MODAL_BAND_HZ)
        fit = fit_set(fs, np.array([complex(pole_rad_s(2 * np.pi * f, z))
                                    for f, z in case.modal_modes]))
        expected = leakage._modes(fit_set(leakage._smoothed(fs, fit, fit.lam, "hann"), fit.lam,
                                          terms=fit.terms).lam)
        gains[name] = leakage._correction_gain(fs, fit, fit.lam, "hann", expected)
    apart = gains["modal-h1-hann-10-lines-4-responses"]
    assert np.abs(apart - np.eye(4)).max() < 0.02
    pair = gains["modal-2ref-h1-hann-10-lines-pair-0.5pct"]  # (fn1, zeta1, fn2, zeta2)
    assert pair[1, 1] > 1.05 and pair[3, 3] > 1.05
    assert pair[1, 3] < -0.05 and pair[3, 1] < -0.05
