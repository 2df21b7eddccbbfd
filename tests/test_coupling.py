"""Cross-coupling separation (Section 4.3), the modal-peak finder, and their command lines."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from pipeline.coupling import cross_coupling
from pipeline.errors import InputError
from pipeline.peaks import find_modes
from pipeline.sensor import load_params, ratio_model

from conftest import ROOT, make_frf, pyuff_frf_file

LINEAR = load_params(ROOT / "raw/4/linear_sensor.toml")


def _tip(f, modes):
    w = 2 * np.pi * f
    return sum(r / ((2 * np.pi * fn) ** 2 - w ** 2 + 2j * z * 2 * np.pi * fn * w)
               for fn, z, r in modes)


def _coupled_pair(rng, *, k31=0.06, c=1e-6 * np.exp(0.3j), n_avg=20, jitter=0.5):
    """Vf/V and Va/V H1 estimates from averaged spectra with a wandering coupling path."""
    f = np.arange(7.0, 120.0, 0.125)
    s = 2j * np.pi * f
    va = 37.1e-3 * s ** 2 * _tip(f, [(11.25, 0.01, 400.0), (55.0, 0.01, 60.0),
                                     (94.22, 0.005, 200.0)]) * 1e-6
    vf_struct = va / ratio_model(f, LINEAR, k31)
    p = LINEAR["R_b"] * LINEAR["C_f"] * s / (LINEAR["R_b"] * LINEAR["C_f"] * s + 1)
    shape = (n_avg, f.size)
    noise = lambda sd: sd * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape))
    drive = 200.0 + noise(1e-3)
    film = 200.0 * (vf_struct + c * p * (1 + noise(jitter))) + noise(1e-7)
    accel = 200.0 * va + noise(1e-6)

    def h1(x, y):
        gxx, gyy = np.mean(abs(x) ** 2, 0), np.mean(abs(y) ** 2, 0)
        gxy = np.mean(np.conj(x) * y, 0)
        return gxy / gxx, abs(gxy) ** 2 / (gxx * gyy)

    hf, cf = h1(drive, film)
    ha, ca = h1(drive, accel)
    return (make_frf(f, hf, "voltage", "voltage", coherence=cf, n_averages=n_avg),
            make_frf(f, ha, "voltage", "voltage", coherence=ca, n_averages=n_avg),
            vf_struct, c * p)


def test_coupling_and_k31_are_separated(rng):
    c = 1e-6 * np.exp(0.3j)
    film, accel, struct, coupled = _coupled_pair(rng, c=c)
    res = cross_coupling(film, accel, LINEAR, drive_v_rms=200.0)
    assert res.coupling_db_ci95[0] <= 20 * np.log10(abs(c)) <= res.coupling_db_ci95[1]
    assert res.coupling_phase_deg == pytest.approx(np.degrees(0.3), abs=1.0)
    assert res.k31_ci95[0] <= 0.06 <= res.k31_ci95[1]
    # the structural-to-coupled ratio follows the true one where either is well above noise
    true_scr = 20 * np.log10(abs(struct) / abs(coupled))
    assert np.max(np.abs(res.structural_to_coupled_db - true_scr)) < 0.5
    # dominance bands hold the lines where the true structural signal is the larger
    inside = np.zeros(res.freq_hz.size, bool)
    for lo, hi in res.dominant_bands_hz:
        inside |= (res.freq_hz >= lo) & (res.freq_hz <= hi)
    agree = inside == (true_scr > 0)
    assert agree[np.abs(true_scr) > 1.0].all()


def test_noise_floor_is_the_non_coherent_output(rng):
    """Where the wandering coupling dominates, the non-coherent part of the film channel is the
    jitter's share, |c P| V jitter sqrt(2) (circular jitter, jitter per component)."""
    film, accel, struct, coupled = _coupled_pair(rng, jitter=0.5, n_avg=200)
    res = cross_coupling(film, accel, LINEAR, drive_v_rms=200.0)
    expected = np.abs(coupled) * 200.0 * 0.5 * np.sqrt(2)
    dominated = np.abs(struct) < 0.1 * np.abs(coupled)
    assert dominated.sum() > 30
    assert np.median(res.noise_floor_v[dominated] / expected[dominated]) == pytest.approx(
        1.0, rel=0.05)


def test_coupling_refuses_inconsistent_pairs(rng):
    film, accel, _, _ = _coupled_pair(rng)
    shifted = make_frf(accel.freq_hz + 0.05, accel.h, "voltage", "voltage",
                       coherence=accel.coherence, n_averages=20)
    with pytest.raises(InputError, match="not on the same lines"):
        cross_coupling(film, shifted, LINEAR, drive_v_rms=200.0)
    with pytest.raises(InputError, match="drive_v_rms"):
        cross_coupling(film, accel, LINEAR, drive_v_rms=0.0)
    with pytest.raises(InputError, match="outside the data"):
        cross_coupling(film, accel, LINEAR, drive_v_rms=200.0, band_hz=(150.0, 200.0))
    bare = make_frf(film.freq_hz, film.h, "voltage", "voltage")
    with pytest.raises(InputError, match="coherence"):
        cross_coupling(bare, accel, LINEAR, drive_v_rms=200.0)


def test_find_modes_on_an_analytic_three_mode_frf(rng):
    f = np.arange(5.0, 130.0, 0.125)
    modes = [(17.81, 0.01, 1.0), (67.5, 0.008, 0.3), (115.3, 0.012, 2.0)]
    h = _tip(f, modes) * (1 + 0.002 * rng.standard_normal(f.size))
    found = find_modes(make_frf(f, h, coherence=np.full(f.size, 0.99)))
    assert len(found) == 3
    for peak, (fn, zeta, _) in zip(found, modes):
        assert peak.fn_ci95_hz[0] - 1e-3 <= fn <= peak.fn_ci95_hz[1] + 1e-3
        assert abs(peak.fn_hz - fn) < 0.01 * 0.125 * 10
        assert peak.zeta == pytest.approx(zeta, rel=0.05)


def test_find_modes_skips_incoherent_peaks_and_says_when_none():
    f = np.arange(5.0, 60.0, 0.05)
    h = _tip(f, [(20.0, 0.01, 1.0), (40.0, 0.01, 1.0)])
    coh = np.where(np.abs(f - 40.0) < 1.0, 0.2, 0.99)
    found = find_modes(make_frf(f, h, coherence=coh))
    assert [round(p.fn_hz, 2) for p in found] == [20.0]
    with pytest.raises(InputError, match="no resonance"):
        find_modes(make_frf(f, np.ones(f.size, complex)))


def _run(*args):
    return subprocess.run([sys.executable, "-m", "pipeline", *args], capture_output=True,
                          text=True, cwd=ROOT)


@pytest.mark.slow
def test_modes_and_coupling_command_lines(tmp_path, rng):
    film, accel, _, _ = _coupled_pair(rng)
    fpath = pyuff_frf_file(tmp_path / "film.uff", film.freq_hz, film.h, coherence=film.coherence,
                           num_type=1, num_label="V", den_type=1, den_label="V",
                           id2="averages=20")
    apath = pyuff_frf_file(tmp_path / "accel.uff", accel.freq_hz, accel.h,
                           coherence=accel.coherence, num_type=1, num_label="V", den_type=1,
                           den_label="V", id2="averages=20")
    got = _run("coupling", str(fpath), str(apath), "--params", str(ROOT / "raw/4/linear_sensor.toml"),
               "--drive-v", "200", "--json")
    assert got.returncode == 0, got.stderr
    out = json.loads(got.stdout)
    assert out["coupling_db"] == pytest.approx(-120.0, abs=0.5)
    assert len(out["lines"]["freq_hz"]) == film.freq_hz.size
    got = _run("modes", str(apath), "--json")
    assert got.returncode == 0, got.stderr
    assert [round(m["fn_hz"], 2) for m in json.loads(got.stdout)["modes"]] == [11.25, 55.0, 94.22]
    # no drive level: one error line, exit status 2
    got = _run("coupling", str(fpath), str(apath), "--params",
               str(ROOT / "raw/4/linear_sensor.toml"))
    assert got.returncode == 2 and got.stderr.count("\n") == 1
    assert got.stderr.startswith("error: ") and "--drive-v" in got.stderr
    # FRFs on other lines: named file, one line
    other = pyuff_frf_file(tmp_path / "other.uff", accel.freq_hz[::2], accel.h[::2],
                           coherence=accel.coherence[::2], num_type=1, num_label="V", den_type=1,
                           den_label="V")
    got = _run("coupling", str(fpath), str(other), "--params",
               str(ROOT / "raw/4/linear_sensor.toml"), "--drive-v", "200")
    assert got.returncode == 2 and got.stderr.count("\n") == 1
    assert f"error: {fpath}:" in got.stderr and "same lines" in got.stderr


@pytest.mark.slow
def test_modes_refuses_noise_and_a_mains_harmonic_with_reasons():
    """Without coherence, noise peaks whose fits fail are no modes (five were reported); with
    coherence, a harmonic that notches it on two lines is listed as not a mode, with why."""
    from pipeline.errors import InputError
    from pipeline.peaks import search_modes

    rng = np.random.default_rng(3)
    f = np.arange(0.0, 400.0, 0.25)
    noise = 1e-3 * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    with pytest.raises(InputError, match="that the data support"):
        search_modes(make_frf(f, noise, "acceleration", "force"))
    s = 2j * np.pi * f
    wn = 2 * np.pi * 60.0
    h = -(s ** 2) / (s ** 2 + 2 * 0.01 * wn * s + wn ** 2)
    h = h * (1 + 0.003 * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)))
    coh = np.full(f.size, 0.99)
    k = int(np.searchsorted(f, 250.5))
    coh[k:k + 2], h[k:k + 2] = 0.005, 4 * h[k:k + 2]
    found, rejected = search_modes(make_frf(f, h, "acceleration", "force", coherence=coh,
                                            n_averages=20))
    assert [round(m.fn_hz, 1) for m in found] == [60.0]
    assert found[0].zeta == pytest.approx(0.01, rel=0.02)
    assert [r.peak_hz for r in rejected] == [250.5] and "coherence 0.005" in rejected[0].reason


@pytest.mark.slow
def test_modes_on_a_long_h1_frf_is_fast_finds_the_weak_pair_mode_and_lists_none_twice():
    """Issue 35: on 51,200 lines `modes` took minutes, listed one peak twice and dropped the
    second mode of a pair 13 % apart (7 dB above the valley between them) without an entry.
    The benchmark's FRF (scipy's H1 from simulated time data), with and without coherence."""
    import time

    from pipeline.bench import peaks as bench
    from pipeline.peaks import search_modes
    from pipeline.records import FRFRecord

    frf = bench.long_frf()
    for record in (frf, FRFRecord(frf.freq_hz, frf.h, frf.response, frf.reference)):
        search_modes(record.band(20.0, 40.0))
        start = time.perf_counter()
        found, rejected = search_modes(record)
        assert time.perf_counter() - start < 4 * bench.WALL_TARGET_S  # a loaded CI machine
        assert len(found) == len(bench.MODES)
        for p, (fn, zeta, _) in zip(found, bench.MODES):
            assert p.fn_ci95_hz[0] - 0.01 <= fn <= p.fn_ci95_hz[1] + 0.01
            assert p.zeta == pytest.approx(zeta, rel=0.05)
        assert all("same mode" not in r.reason for r in rejected)


def test_two_peaks_whose_fits_meet_are_one_mode_listed_once():
    """A peak on a mode's flank whose one-mode fit converges to that mode is not a second
    mode: it is listed among the rejected peaks, saying which mode it is."""
    from pipeline.damping.fit import FittedMode
    from pipeline.peaks import Peak, _distinct

    def candidate(fn, prominence):
        return (Peak(fn, (fn - 1e-3, fn + 1e-3), 0.01, fn, prominence, "fit"),
                FittedMode(fn, (fn - 1e-3, fn + 1e-3), 0.01, (0.009, 0.011), 1.0 + 0j))

    rejected = []
    kept = _distinct([candidate(30.0002, 12.0), candidate(30.0, 40.0), candidate(34.0, 20.0)],
                     rejected)
    assert [p.fn_hz for p in kept] == [30.0, 34.0]
    assert len(rejected) == 1 and rejected[0].reason.startswith(
        "the same mode as the one at 30 Hz")
