"""Half-power bandwidth and the method comparison on analytic FRFs and decays."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.compare import compare_decay, compare_frf
from pipeline.damping.halfpower import half_power_damping
from pipeline.errors import InputError
from pipeline.records import Channel, TimeRecord

from conftest import make_frf, sdof_receptance

F = 7.0 + 0.0025 * np.arange(1201)


@pytest.mark.parametrize("quantity,power", [("displacement", 0), ("acceleration", 2)])
def test_half_power_on_an_sdof(quantity, power):
    h = (2j * np.pi * F) ** power * sdof_receptance(F, 7.6, 0.0146)
    res = half_power_damping(make_frf(F, h, quantity, coherence=np.full(F.size, 0.999),
                                      n_averages=50), (7.0, 8.2))
    # (f2 - f1) / (2 f_peak) is exact to O(zeta^2) for a receptance, and lines are 0.0025 Hz
    assert res.zeta == pytest.approx(0.0146, rel=2e-3)
    assert res.zeta_ci95[0] <= res.zeta <= res.zeta_ci95[1]
    lo, hi = res.f_peak_ci95_hz  # the same bootstrap; the peak of |H| is at fn sqrt(1 - 2 zeta^2)
    assert lo <= res.f_peak_hz <= hi and 0 < hi - lo < res.f_2_hz - res.f_1_hz
    assert res.f_peak_hz == pytest.approx(7.6 * np.sqrt(1 - 2 * 0.0146 ** 2), abs=0.0025)


def test_half_power_on_a_finely_resolved_noisy_peak_is_unbiased_and_covers():
    """Fine lines (67 in the bandwidth) and SNR 100: the highest of the near-equal noisy lines
    at the peak stands above it by about the noise, which read zeta 1.8 % low with the highest
    line's parabola; the peak's least-squares fit over the top lines does not, and the bootstrap
    interval holds the truth (40 seeds: mean within 0.5 %, 36 or more covering)."""
    f = 45.0 + 0.02 * np.arange(301)
    h = sdof_receptance(f, 47.86, 0.014)
    sigma = np.abs(h).max() / 100
    zetas, covered = [], 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        noisy = h + sigma * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / 2 ** .5
        res = half_power_damping(make_frf(f, noisy), (45.0, 51.0), n_boot=200, seed=seed)
        zetas.append(res.zeta)
        covered += res.zeta_ci95[0] <= 0.014 <= res.zeta_ci95[1]
    assert np.mean(zetas) == pytest.approx(0.014, rel=5e-3)
    assert covered >= 36


def test_half_power_gives_fn_without_an_interval_because_a_neighbour_moves_the_peak():
    """A second mode 1.5 Hz away (60 bandwidths) shifts the peak of |H| by more than the noise
    does at SNR 100 (half the peak's 95 % interval), and |H| alone cannot show it: f_n comes
    with the reason instead of an interval that would miss (80 % coverage in make bench)."""
    h = sdof_receptance(F, 7.60, 0.0015) + sdof_receptance(F, 9.09, 0.0023)
    sigma = np.abs(h).max() / 100
    rng = np.random.default_rng(3)
    noisy = h + sigma * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)) / 2 ** .5
    res = half_power_damping(make_frf(F, noisy), (7.45, 7.75), n_boot=200)
    assert res.fn_ci95_hz is None and "neighbouring mode" in res.fn_interval
    clean = half_power_damping(make_frf(F, h + 1e-9 * sigma), (7.45, 7.75), n_boot=200)
    half_width = 0.5 * (res.f_peak_ci95_hz[1] - res.f_peak_ci95_hz[0])
    assert abs(clean.fn_hz - 7.60) > 0.5 * half_width


def test_half_power_replicates_estimated_together_are_each_its_own_estimate(monkeypatch):
    """The bootstrap estimates its replicates as rows of one array: a row's estimate is that of
    the row alone (whatever the others, the quadratic peak or the three-line parabola, with or
    without both half-power points), and the interval does not depend on how many replicates
    are estimated at a time (the same draws, in the same order)."""
    from pipeline.damping import halfpower

    rng = np.random.default_rng(11)
    f = 45.0 + 0.02 * np.arange(301)
    h = np.abs(sdof_receptance(f, 47.86, 0.014))
    rows = np.abs(h + h.max() * 10 ** rng.uniform(-3, -0.3, (60, 1)) *
                  (rng.standard_normal((60, f.size)) + 1j * rng.standard_normal((60, f.size))))
    rows[0, :] = np.linspace(1.0, 2.0, f.size)  # the peak at the band's edge: no estimate
    together = np.array(halfpower._estimates(f, rows))
    alone = np.array([halfpower._estimates(f, r[None, :]) for r in rows])[..., 0].T
    assert np.isnan(together[0, 0]) and np.isfinite(together[0, 1:]).sum() > 40
    np.testing.assert_allclose(together, alone, rtol=1e-12)
    frf = make_frf(f, sdof_receptance(f, 47.86, 0.014), coherence=np.full(f.size, 0.99),
                   n_averages=20)
    ref = half_power_damping(frf, (45.0, 51.0), n_boot=250)
    monkeypatch.setattr(halfpower, "CHUNK", 7)
    assert half_power_damping(frf, (45.0, 51.0), n_boot=250) == ref


def test_half_power_refuses_a_band_without_both_points():
    h = sdof_receptance(F, 7.6, 0.0146)
    with pytest.raises(InputError, match="half-power points"):
        half_power_damping(make_frf(F, h, coherence=np.full(F.size, 0.999), n_averages=50),
                           (7.55, 7.62))


def test_compare_frf_agrees_on_a_clean_mode_and_flags_a_biased_one():
    h = 0.3 * sdof_receptance(F, 7.6, 0.00146) - 0.2 * sdof_receptance(F, 9.092, 0.0023)
    frf = make_frf(F, h, "voltage", "voltage", np.full(F.size, 0.9999), 50)
    modes = compare_frf(frf, (7.0, 10.0), n_modes=2).modes
    assert [m.fn_hz for m in modes] == pytest.approx([7.6, 9.092], rel=1e-6)
    for mode in modes:
        methods = {e.method: e for e in mode.estimates}
        assert set(methods) == {"fit", "real-part", "half-power"}
        assert methods["fit"].agrees is True
        for name in ("real-part", "half-power"):
            assert methods[name].zeta == pytest.approx(methods["fit"].zeta, rel=0.02)


def test_compare_decay_reports_the_cross_checks(rng):
    fs, zeta, f = 128.0, 0.0122, 1.38
    t = np.arange(int(50 * fs)) / fs
    wn = 2 * np.pi * f
    y = np.where(t < 5, np.cos(wn * t), np.exp(-zeta * wn * (t - 5)) *
                 np.cos(wn * np.sqrt(1 - zeta ** 2) * (t - 5) + wn * 5))
    rec = TimeRecord(0.0, 1 / fs, y + 0.01 * rng.standard_normal(t.size), Channel("f", "voltage"))
    (mode,) = compare_decay(rec, None).modes
    methods = {e.method: e for e in mode.estimates}
    assert set(methods) == {"log-decrement", "sine-fit", "hilbert-envelope"}
    for e in methods.values():
        assert e.zeta == pytest.approx(zeta, rel=0.03)


def test_a_campaign_compares_with_the_recordings_own_estimate_not_a_second_one(monkeypatch):
    """A campaign reduces a recording, then compares its methods: the comparison takes the
    recording's own fit (an FRF whose method is ``fit``) or decrement rather than computing it
    again, and gives what it gives computed afresh."""
    import pipeline.compare as cmp
    from pipeline import manifest, stages
    from pipeline.io import read_record

    m = manifest.load("raw/experiments.toml")
    recs = {r.method: r for e in m.experiments if "methods" in e.tables for r in e.recordings
            if r.method in ("fit", "log-decrement")}
    for method, rec in sorted(recs.items()):
        record = read_record(rec.path, rec.kind, rec.dataset)
        if rec.kind == "frf":
            record = stages.stated_form(record, None, rec)
        fresh = stages.compare(record, file="f", recording=rec)
        own = stages.estimate(record, file="f", method=method, band_hz=rec.band_hz,
                              n_modes=rec.modes)
        calls = []
        for name in ("fit_modes", "log_decrement"):
            monkeypatch.setattr(cmp, name, lambda *a, _n=name, **k: calls.append(_n))
        assert stages.compare(record, file="f", recording=rec, known=own) == fresh, method
        assert calls == [], method
        monkeypatch.undo()


def test_decay_cross_checks_give_no_interval_and_flag_nothing(rng):
    """The band-passed cross-checks' errors are correlated over the filter's memory and their
    intervals covered 18-89 % (make bench): they are compared by value, never flagged from an
    interval they do not have."""
    fs, zeta, f = 128.0, 0.0122, 1.38
    t = np.arange(int(50 * fs)) / fs
    wn = 2 * np.pi * f
    y = np.exp(-zeta * wn * t) * np.cos(wn * np.sqrt(1 - zeta ** 2) * t)
    rec = TimeRecord(0.0, 1 / fs, y + 0.01 * rng.standard_normal(t.size), Channel("f", "voltage"))
    (mode,) = compare_decay(rec, None).to_dict()["modes"]
    for e in mode["estimates"][1:]:
        assert e["zeta_ci95"] is None and "agrees" not in e and "no interval" in e["note"]


@pytest.mark.slow
def test_compare_a_single_file_needs_no_manifest():
    """`pipeline compare FILE --band LO HI`: every applicable method on one FRF, in text and in
    JSON; a decay needs no band; an FRF without one is refused with the remedy."""
    import json
    import subprocess
    import sys

    from conftest import ROOT

    def run(*args):
        return subprocess.run([sys.executable, "-m", "pipeline", "compare", *args],
                              capture_output=True, text=True, cwd=ROOT)

    text = run("raw/5.2/mode2_uncontrolled.uff", "--band", "6.8", "8.2")
    assert text.returncode == 0 and "fit" in text.stdout and "half-power" in text.stdout
    data = json.loads(run("raw/5.2/mode2-3_uncontrolled.uff", "--band", "7", "10", "--modes",
                          "2", "--json").stdout)
    assert [round(m["fn_hz"], 2) for m in data["modes"]] == [7.6, 9.09]
    decay = run("raw/5.2/mode1_uncontrolled_decay.uff")
    assert decay.returncode == 0 and "log-decrement" in decay.stdout
    assert "no interval" in decay.stdout
    refused = run("raw/5.2/mode2_uncontrolled.uff")
    assert refused.returncode == 2 and refused.stderr.strip().endswith("give --band LO HI")


@pytest.mark.parametrize("lines_per_band", [3.5, 6.0])
def test_half_power_takes_out_its_own_error_at_coarse_lines(lines_per_band):
    """The half-power points are interpolated between lines and the peak lies between them: on
    an exact receptance (20 Hz, zeta 0.02) at 3.5 lines per half-power band, off the peak by a
    third of a line, the raw reading is several percent off; the estimator's own error on these
    lines, computed on the lone mode it reads and taken out, leaves less than 0.2 %, inside the
    interval."""
    from pipeline.damping.halfpower import _estimates

    bw = 2 * 0.02 * 20.0
    df = bw / lines_per_band
    f = 20.0 + df / 3 + df * np.arange(-40, 41)
    h = sdof_receptance(f, 20.0, 0.02)
    raw = float(_estimates(f, np.abs(h)[None, :])[0][0])
    res = half_power_damping(make_frf(f, h + 1e-9), (f[0], f[-1]))
    assert abs(res.zeta / 0.02 - 1) < 0.002 < abs(raw / 0.02 - 1)
    assert res.zeta_ci95[0] <= 0.02 <= res.zeta_ci95[1]


def test_a_comparison_is_a_result_object_that_round_trips_through_json():
    """Issue 35: compare_frf needed n_modes positionally and returned a list of dicts."""
    import json

    from pipeline.compare import Comparison

    h = 0.3 * sdof_receptance(F, 7.6, 0.00146)
    frf = make_frf(F, h, "voltage", "voltage", np.full(F.size, 0.9999), 50)
    result = compare_frf(frf, (7.0, 8.2))
    assert isinstance(result, Comparison) and len(result.modes) == 1
    back = Comparison.from_dict(json.loads(json.dumps(result.to_dict())))
    assert back == result
    assert back.modes[0].estimates[0].method == "fit" and back.modes[0].estimates[0].agrees
