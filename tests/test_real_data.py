"""The real-data corpus (tests/data/real, README there): measured files from public sources,
held to reference values from those sources."""

from __future__ import annotations

import re

import numpy as np
import pytest

from pipeline.cli import main
from pipeline.damping.decay import log_decrement
from pipeline.errors import InputError
from pipeline.io import read_entries, read_frf, read_time

from conftest import ROOT

REAL = ROOT / "tests/data/real"
PYUFF = REAL / "pyuff"
BEAM = REAL / "beam_impulse/timeseries_data.lvm"


def test_the_corpus_is_small():
    size = sum(p.stat().st_size for p in REAL.rglob("*") if p.is_file())
    assert size < 5 * 2 ** 20


def test_ascii_and_binary_58_of_one_record_read_alike():
    """pyuff's own test asserts the two files hold the same data."""
    a = read_time(PYUFF / "Sample_UFF58_ascii.uff")
    b = read_time(PYUFF / "Sample_UFF58b_bin.uff")
    assert a.channel.quantity == b.channel.quantity == "pressure" and a.unit == "Pa"
    assert a.values.size == b.values.size == 79292
    assert a.dt_s == b.dt_s == pytest.approx(1.52588e-05)
    np.testing.assert_allclose(a.values, b.values, rtol=1e-5, atol=1e-9)


def test_a_latin1_compound_frf_unit_is_an_accelerance():
    rec = read_frf(PYUFF / "non_ascii_header.uff")
    assert rec.form == "accelerance" and rec.freq_hz.size == 6 and rec.freq_hz[0] == 0.0
    assert rec.h[1] == pytest.approx(-0.0599924 - 0.055326j)  # the file's second line, SI


def test_short_and_non_decaying_time_records_are_read_then_refused_by_the_decrement():
    short = read_time(PYUFF / "time-history-not-all-columns-filled.uff")
    assert short.values.size == 13 and short.dt_s == pytest.approx(5e-5)
    assert short.unit == "m/s^2"
    with pytest.raises(InputError, match="13 samples"):
        log_decrement(short)
    sine = read_time(PYUFF / "binary8byte.uff")
    assert sine.values.size == 250 and sine.dt_s == pytest.approx(0.01)
    assert sine.channel.name.startswith("sine 5 Hz")
    with pytest.raises(InputError):
        log_decrement(sine)


@pytest.mark.parametrize("name,match", [
    ("sample_dataset58_psd.uff", r"function type 9 \(power spectral density\)"),
    ("dataset_milestone_in_header.uff", "header claims 2508876 points, the file holds 42"),
    ("heat_engine_housing.uff", r"type 2411 \(nodes \(double precision\)"),
    ("TestLab_161_164_18_15_82.uff", r"type 82 \(trace lines"),
    ("uff55_translation.uff", r"type 55 \(data at nodes \(modal results\)"),
    ("mesh_test_uff2412_mixed.uff", r"type 2412 \(elements"),
])
def test_datasets_the_pipeline_does_not_reduce_are_named(name, match):
    with pytest.raises(InputError, match=match):
        read_frf(PYUFF / name)
    with pytest.raises(InputError, match=match):
        read_time(PYUFF / name)


def test_labview_step_comes_from_the_x_column_not_the_rounded_delta_x():
    rec = read_time(BEAM)
    assert rec.values.size == 81920 and rec.unit == "m/s^2"
    assert rec.dt_s == pytest.approx(0.00060546875, rel=1e-7)  # 1651.6 Hz; Delta_X says 0.000605
    assert "least-squares slope of the X column" in rec.settings["dt_from"]


@pytest.mark.slow
@pytest.mark.parametrize("band,lo,hi", [((5.0, 8.5), 6.443, 6.784), ((35.0, 48.0), 41.212, 41.600)])
def test_beam_natural_frequencies_match_the_source(band, lo, hi):
    """Within the spread of the source's own FFT peaks plus their coarsest resolution."""
    res = log_decrement(read_time(BEAM), band)
    assert lo <= res.fn_hz <= hi
    # the cross-checks give no interval (correlated errors after the band-pass): by value
    assert res.sine_fit.zeta_ci95 is None and res.hilbert.zeta_ci95 is None
    for check in (res.sine_fit, res.hilbert):
        assert check.zeta == pytest.approx(res.zeta, rel=0.1), "the decay estimates disagree"


@pytest.mark.slow
def test_beam_mode_3_matches_the_records_own_periodogram():
    rec = read_time(BEAM)
    res = log_decrement(rec, (105.0, 130.0))
    y = rec.values[int(1.2 / rec.dt_s):]
    spec = np.abs(np.fft.rfft(y, 32 * y.size))
    f = np.fft.rfftfreq(32 * y.size, rec.dt_s)
    band = (f > 105) & (f < 130)
    peak = f[band][np.argmax(spec[band])]
    assert res.fn_hz == pytest.approx(peak, abs=0.1)


def test_every_real_file_is_read_or_refused_by_name():
    for path in sorted(REAL.rglob("*")):
        if path.suffix in (".uff", ".lvm"):
            entries = read_entries(path)
            assert entries and all(e.description for e in entries)


@pytest.mark.slow
def test_decay_text_shows_every_cross_check(capsys):
    assert main(["damping", str(BEAM), "--method", "log-decrement"]) == 0
    out = capsys.readouterr().out
    assert "cross-check sine fit" in out and "cross-check hilbert envelope" in out


def test_a_microphone_record_that_does_not_decay_is_refused(capsys):
    """pyuff's sound-pressure record is no free decay: the envelope of its strongest band
    (22-44 Hz) rises over the record's first two thirds (computed here with SciPy alone); the
    decrement refuses it by that reason rather than answering from a noise level read high."""
    from scipy.signal import butter, hilbert, sosfiltfilt

    rec = read_time(PYUFF / "Sample_UFF58b_bin.uff")
    x = rec.values - np.median(rec.values)
    env = np.abs(hilbert(sosfiltfilt(butter(4, (22, 44), "bandpass", fs=rec.fs_hz,
                                            output="sos"), x)))
    tenths = [float(np.mean(b)) for b in np.array_split(env, 10)]
    assert max(tenths[5:8]) > 1.3 * tenths[0]  # the band's envelope grows: no decay
    assert main(["damping", str(PYUFF / "Sample_UFF58b_bin.uff"), "--method",
                 "log-decrement"]) == 2
    assert "not the free decay of one mode" in capsys.readouterr().err


def test_decay_flags_estimates_that_disagree(capsys):
    """Where two of the three decay estimates disagree beyond their intervals, the JSON and the
    text say so."""
    import dataclasses

    from pipeline.stages import decay_json

    rec = read_time(BEAM)
    res = log_decrement(rec, (5.0, 8.5))
    off = dataclasses.replace(res.sine_fit, zeta=2 * res.zeta,
                              zeta_ci95=(1.9 * res.zeta, 2.1 * res.zeta))
    out = decay_json("x", rec, dataclasses.replace(res, sine_fit=off))
    # the decrement against the one cross-check given an interval; none without
    assert len(out["flags"]) == 1 and "disagree" in out["flags"][0]
    assert "flags" not in decay_json("x", rec, res)


#: The free-free Euler-Bernoulli beam's eigenvalues beta_n L of its first six flexural modes
#: (cosh(x) cos(x) = 1; Blevins, *Formulas for natural frequency and mode shape*, Table 8-1).
FREE_FREE_BETA_L = np.array([4.730041, 7.853205, 10.995608, 14.137165, 17.278760, 20.420352])


def test_pyuffs_measured_beam_set_gives_the_free_free_beams_modes():
    """pyuff's showcase accelerances of a beam (one accelerometer, the hammer at three points,
    1 Hz lines to 1 kHz, no coherence) as one roving-hammer set. The source gives no modal
    values; the beam's physics does: a free-free beam's natural frequencies stand in the ratios
    (beta_n L / beta_1 L)^2 (2.757, 5.404, 8.933, 13.34, 18.64), whatever its size and material.
    The six modes found hold them within 0.5 % (a real beam's shear, rotary inertia and
    accelerometer mass depart from the Euler-Bernoulli model by that order; a missed or
    spurious mode moves a ratio by 30 % or more). The rigid-body mode on the soft suspension,
    below the second line, is left out by name; the shapes are over the three hammer points."""
    from pipeline.modal.analysis import modal_analysis
    from pipeline.modal.frfset import read_set

    fs = read_set([str(PYUFF / "measurement.uff")])
    assert fs.n_frf == 3 and fs.form == "accelerance" and fs.freq_hz[-1] == 1000.0
    res = modal_analysis(fs)
    fn = np.array([m.fn_hz for m in res.modes])
    assert fn.size == 6
    np.testing.assert_allclose(fn[1:] / fn[0], (FREE_FREE_BETA_L[1:] / FREE_FREE_BETA_L[0]) ** 2,
                               rtol=0.005)
    assert re.search(r"stable pole\(s\) at 1\.\d+(\.\.1\.\d+)? Hz left out: within 2 lines of "
                     "the band's ends", res.selection)  # the rigid-body mode, at about 1 Hz
    assert "roving hammer" in res.selection and res.n_references == 3  # the hammer's points
    assert all(len(m.shape) == 3 and m.mpc > 0.98 for m in res.modes)  # a lightly damped beam
    assert all(0 < m.zeta_ci95[0] < m.zeta < m.zeta_ci95[1] < 0.01 for m in res.modes)
