"""`pipeline frf`: FRFs with coherence from time records (H1, H2, Hv, impact hits, the LPM),
held to scipy.signal's csd/welch/coherence, to the exact FRF of a discrete system simulated in
the time domain, and to the UFF round trip that carries the settings to the estimators."""

from __future__ import annotations

import contextlib
import io
import json
import re
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.signal as ss
from scipy import stats

from conftest import ROOT
from pipeline.cli import main
from pipeline.errors import InputError
from pipeline.io import read_entries, read_frf, uffwrite
from pipeline.records import Channel, TimeRecord
from pipeline.spectral import FRFSettings, estimate_frfs, exponential_correction
from pipeline.spectral.lpm import lpm

FS = 500.0


def run_cli(*args: str) -> SimpleNamespace:
    """The command line run in this process (an exception it lets through fails the test)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(list(args))
    return SimpleNamespace(returncode=status, stdout=out.getvalue(), stderr=err.getvalue())


def sdof(fn_hz: float, zeta: float, fs_hz: float = FS, receptance: bool = False):
    """A discrete accelerance (zero-order hold of s^2 / (s^2 + 2 zeta wn s + wn^2)), or a
    receptance (1 / (...)), as b, a."""
    wn = 2 * np.pi * fn_hz
    num = [1.0] if receptance else [1.0, 0, 0]
    b, a, _ = ss.cont2discrete((num, [1.0, 2 * zeta * wn, wn ** 2]), 1 / fs_hz, method="zoh")
    return b.ravel(), a


def records(x, ys, names=("acc",), quantity="acceleration"):
    """The force and response records (an impact test's response is a displacement)."""
    force = TimeRecord(0.0, 1 / FS, x, Channel("force", "force"))
    return force, [TimeRecord(0.0, 1 / FS, y, Channel(n, quantity)) for y, n in zip(ys, names)]


def random_test(n=2 ** 15, seed=0, noise=0.01):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n)
    b1, a1 = sdof(20.0, 0.02)
    b2, a2 = sdof(55.0, 0.01)
    y1 = ss.lfilter(b1, a1, x) + noise * rng.standard_normal(n)
    y2 = ss.lfilter(b2, a2, x) + ss.lfilter(b1, a1, x) + noise * rng.standard_normal(n)
    return x, [y1, y2]


@pytest.mark.parametrize("window,scipy_window", [("hann", "hann"), ("flattop", "flattop"),
                                                 ("rect", "boxcar")])
@pytest.mark.parametrize("segment_n,overlap", [(1024, 0.5), (1000, 0.0), (777, 0.75)])
def test_h1_h2_and_coherence_equal_scipy_csd_and_welch(window, scipy_window, segment_n, overlap):
    x, ys = random_test()
    force, resp = records(x, ys, names=("a", "b"))
    settings = dict(window=window, segment_n=segment_n, overlap=overlap)
    h1 = estimate_frfs(force, resp, FRFSettings(estimator="h1", **settings))
    h2 = estimate_frfs(force, resp, FRFSettings(estimator="h2", **settings))
    noverlap = int(round(overlap * segment_n))
    kw = dict(fs=FS, window=scipy_window, nperseg=segment_n, noverlap=noverlap)
    f, pxx = ss.welch(x, **kw)
    for o, y in enumerate(ys):
        _, pxy = ss.csd(x, y, **kw)
        _, pyy = ss.welch(y, **kw)
        _, coh = ss.coherence(x, y, **kw)
        np.testing.assert_allclose(h1.frfs[o].freq_hz, f[1:], rtol=1e-15)
        np.testing.assert_allclose(h1.frfs[o].h, (pxy / pxx)[1:], rtol=1e-11)
        np.testing.assert_allclose(h2.frfs[o].h, (pyy / np.conj(pxy))[1:], rtol=1e-11)
        np.testing.assert_allclose(h1.frfs[o].coherence, coh[1:], rtol=1e-10, atol=1e-13)
    segments = (x.size - noverlap) // (segment_n - noverlap)
    assert h1.frfs[0].n_averages == segments
    assert h1.settings == {"estimator": "h1", "window": window, "segment_n": str(segment_n),
                           "overlap": f"{noverlap / segment_n:.6g}", "averages": str(segments)}


def test_hv_lies_between_h1_and_h2_and_is_exact_without_noise():
    x, ys = random_test(noise=0.05)
    force, resp = records(x, ys[:1])
    est = {e: estimate_frfs(force, resp, FRFSettings(estimator=e, segment_n=1024)).frfs[0].h
           for e in ("h1", "h2", "hv")}
    mag = {e: np.abs(h) for e, h in est.items()}
    assert np.all(mag["h1"] <= mag["hv"] * (1 + 1e-12))
    assert np.all(mag["hv"] <= mag["h2"] * (1 + 1e-12))
    # periodic excitation in steady state, a rectangular window of one period, no noise: no
    # leakage, so every estimator gives the system's exact FRF
    rng = np.random.default_rng(2)
    period = rng.standard_normal(1024)
    b, a = sdof(20.0, 0.02)
    xp = np.tile(period, 16)
    yp = ss.lfilter(b, a, xp)[6 * 1024:]  # the start-up transient has decayed (e^-30)
    clean = records(xp[6 * 1024:], [yp])
    hs = [estimate_frfs(*clean, FRFSettings(estimator=e, window="rect", segment_n=1024,
                                            overlap=0.0)).frfs[0] for e in ("h1", "h2", "hv")]
    _, h_true = ss.freqz(b, a, worN=hs[0].freq_hz, fs=FS)
    for h in hs:
        np.testing.assert_allclose(h.h, h_true, rtol=1e-7)


def _impact_record(hits_at_s, peaks, *, clip_at=None, double=None, n=None, seed=3):
    """A force of half-sine pulses (2 ms) and the SDOF's accelerance response, with noise."""
    n = n or int(FS * (hits_at_s[-1] + 4.0))
    t = np.arange(n) / FS
    x = np.zeros(n)
    width = 0.004
    for t0, p in zip(hits_at_s, peaks):
        on = (t >= t0) & (t < t0 + width)
        x[on] += p * np.sin(np.pi * (t[on] - t0) / width)
    if double is not None:
        on = (t >= double) & (t < double + width)
        x[on] += 0.5 * np.sin(np.pi * (t[on] - double) / width)
    b, a = sdof(20.0, 0.02, receptance=True)
    y = ss.lfilter(b, a, x)
    rng = np.random.default_rng(seed)
    y = y + 1e-4 * np.max(np.abs(y)) * rng.standard_normal(n)
    if clip_at is not None:
        lo, hi = int(clip_at[0] * FS), int(clip_at[1] * FS)
        seg = y[lo:hi]
        y[lo:hi] = np.clip(seg, -0.6 * np.abs(seg).max(), 0.6 * np.abs(seg).max())
        top = np.max(np.abs(y))
        y = np.clip(y, -top, top)
    return x + 1e-3 * rng.standard_normal(n), y


def test_impact_hits_are_found_and_double_hits_and_overloads_are_left_out_by_name():
    hits = [1.0, 5.0, 9.0, 13.0, 17.0]
    x, y = _impact_record(hits, [1.0, 0.9, 1.1, 3.0, 0.95], double=9.05)
    # the 4th hit, three times harder, overloads the response channel: the analyzer's range
    # clips its pulse and first cycles and lies above every other hit's response
    four = slice(int(12.9 * FS), int(14.0 * FS))
    top = 0.6 * np.abs(y[four]).max()
    assert np.abs(y[:four.start]).max() < top and np.abs(y[four.stop:]).max() < top
    y = np.clip(y, -top, top)
    force, resp = records(x, [y], quantity="displacement")
    est = estimate_frfs(force, resp, FRFSettings(impact=True, segment_n=int(4 * FS)))
    assert [round(h.t_s) for h in est.hits] == [1, 5, 9, 13, 17]
    refused = {round(h.t_s): h.refused for h in est.hits if h.refused}
    assert re.fullmatch(r"double hit \((4[89].\d|50) ms after the first\)", refused[9]), refused[9]
    assert refused[13] == "overload: acc is clipped"
    assert set(refused) == {9, 13}
    assert est.frfs[0].n_averages == 3 and est.settings["hits"] == "3"
    assert est.settings["refused_hits"] == "2"


def test_impact_frf_with_the_exponential_window_gives_the_structure_s_pole_back():
    x, y = _impact_record([1.0, 5.0, 9.0], [1.0, 1.0, 1.0])
    force, resp = records(x, [y], quantity="displacement")
    est = estimate_frfs(force, resp, FRFSettings(impact=True, segment_n=int(4 * FS),
                                                 exp_tau_s=0.5))
    frf = est.frfs[0]
    tau = float(frf.settings["exp_tau_s"])
    assert tau == 0.5
    # the windowed FRF is the SDOF whose pole moved by -1/tau: its fn and zeta, corrected
    from pipeline.damping.fit import fit_modes

    fit = fit_modes(frf, (15.0, 25.0), 1)
    fn, zeta = exponential_correction(fit.modes[0].fn_hz, fit.modes[0].zeta, tau)
    assert fit.modes[0].zeta > 0.02 + 0.5 / (2 * np.pi * 20 * tau)  # the window's damping
    assert abs(fn - 20.0) < 0.01 and abs(zeta - 0.02) < 0.0005


def test_no_usable_hit_is_refused_with_each_hit_s_reason():
    x, y = _impact_record([1.0], [1.0], double=1.1)
    force, resp = records(x, [y])
    with pytest.raises(InputError, match=r"no usable hit \(1.00\d s: double hit \((99.\d|100) ms after"):
        estimate_frfs(force, resp, FRFSettings(impact=True, segment_n=int(2 * FS)))


def test_lpm_removes_the_leakage_that_a_plain_dft_ratio_keeps():
    # one record of random force, started from rest and stopped mid-response: not periodic
    rng = np.random.default_rng(5)
    n = 4096
    x = rng.standard_normal(n)
    b, a = sdof(20.0, 0.02)
    y = ss.lfilter(b, a, x)
    est = lpm(x, y[None, :], fs_hz=FS)
    _, h_true = ss.freqz(b, a, worN=est.freq_hz, fs=FS)
    raw = np.fft.rfft(y)[1:] / np.fft.rfft(x)[1:]
    band = (est.freq_hz > 10) & (est.freq_hz < 40)
    err_lpm = np.abs(est.h[0] - h_true)[band] / np.abs(h_true[band])
    err_raw = np.abs(raw - h_true)[band] / np.abs(h_true[band])
    assert np.median(err_lpm) < 1e-3 and np.median(err_raw) > 10 * np.median(err_lpm)


def test_lpm_line_variance_matches_the_scatter_of_its_lines():
    rng = np.random.default_rng(7)
    n = 8192
    b, a = sdof(20.0, 0.02)
    ratios = []
    for _ in range(20):
        x = rng.standard_normal(n)
        y = ss.lfilter(b, a, x) + 0.05 * rng.standard_normal(n)
        est = lpm(x, y[None, :], fs_hz=FS)
        _, h_true = ss.freqz(b, a, worN=est.freq_hz, fs=FS)
        band = (est.freq_hz > 5) & (est.freq_hz < 100)
        ratios.append(np.abs(est.h[0] - h_true)[band] ** 2 / est.var_h[0][band])
    r = np.concatenate(ratios)
    # |e|^2 / var with the variance estimated on 3 complex dof: F(2, 6)-distributed, mean 1.5
    assert 1.3 < r.mean() < 1.7
    assert abs(np.mean(r < stats.f.isf(0.05, 2, 2 * 3)) - 0.95) < 0.02


def _write_time_uff(path, x, ys):
    sets = [uffwrite.time_dataset(0.0, 1 / FS, x, channel=Channel("hammer", "force", 1, 3),
                                  settings={})]
    for k, y in enumerate(ys):
        sets.append(uffwrite.time_dataset(0.0, 1 / FS, y, settings={},
                                          channel=Channel(f"acc{k + 1}", "acceleration", 10 + k, 3)))
    uffwrite.write(path, sets)


def test_cli_writes_uff_whose_settings_the_readers_and_estimators_get_back(tmp_path):
    x, ys = random_test()
    src = tmp_path / "run.uff"
    _write_time_uff(src, x, ys)
    out = tmp_path / "frf.uff"
    res = run_cli("frf", str(src), "--input", "1:+Z", "--output", "acc1", "11:3", "--df", "0.5",
                  "-o", str(out), "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["n_frf"] == 2 and summary["df_hz"] == 0.5
    entries = read_entries(out)
    assert [e.kind for e in entries] == ["frf", "coherence", "frf", "coherence"]
    frf = read_frf(out, 3)
    assert frf.form == "accelerance" and frf.response.node == 11
    assert frf.n_averages == 64 and frf.coherence is not None
    assert {k: frf.settings[k] for k in ("estimator", "window", "segment_n", "overlap")} == \
        {"estimator": "h1", "window": "hann", "segment_n": "1000", "overlap": "0.5"}
    direct = estimate_frfs(*records(x, ys, names=("a", "b")), FRFSettings(segment_n=1000))
    np.testing.assert_allclose(frf.h, direct.frfs[1].h, rtol=1e-6)  # UFF's ASCII digits
    res = run_cli("damping", str(out), "--dataset", "1", "--method", "fit", "--band", "15", "25",
                  "--json")
    assert res.returncode == 0, res.stderr
    assert abs(json.loads(res.stdout)["modes"][0]["fn_hz"] - 20.0) < 0.05


def test_cli_reads_csv_channels_by_column_name(tmp_path):
    x, ys = random_test(n=2 ** 13)
    t = np.arange(x.size) / FS
    src = tmp_path / "run.csv"
    np.savetxt(src, np.c_[t, x, ys[0]], delimiter=",", header="time_s,force [N],acc [m/s^2]",
               comments="", fmt="%.17g")
    out = tmp_path / "frf.uff"
    res = run_cli("frf", str(src), "--input", "force", "--segment", "1", "--window", "flattop",
                  "-o", str(out))
    assert res.returncode == 0, res.stderr
    assert "1 FRF(s) over 'force', 250 lines at 1 Hz" in res.stdout
    frf = read_frf(out)
    assert frf.settings["window"] == "flattop" and frf.form == "accelerance"


@pytest.mark.parametrize("args,message", [
    (["--input", "nothing"], "--input 'nothing' names no channel; the files hold: 1 'hammer"),
    (["--input", "1:+Z", "--output", "1:+Z"], "--output names the --input channel itself"),
    (["--input", "1:+Z", "--df", "0.01"], "a segment of 50000 samples is longer than the record"),
    (["--input", "1:+Z", "--overlap", "1"], "--overlap 1 must lie in [0, 1)"),
    (["--input", "1:+Z", "--df", "-1"], "--df -1 must be positive"),
    (["--input", "1:+Z", "--impact", "--window", "hann"], "--window hann is not one for impact"),
])
def test_cli_refuses_bad_channels_and_settings_in_one_line(tmp_path, args, message):
    x, ys = random_test(n=2 ** 12)
    src = tmp_path / "run.uff"
    _write_time_uff(src, x, ys)
    out = tmp_path / "frf.uff"
    res = run_cli("frf", str(src), *args, "-o", str(out))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], lines
    assert not out.exists()


def test_cli_refuses_a_file_without_time_records(tmp_path):
    res = run_cli("frf", str(ROOT / "raw/5.1/mode1_uncontrolled.uff"), "--input", "1", "-o",
                  str(tmp_path / "x.uff"))
    assert res.returncode == 2
    assert "holds no time record for pipeline frf" in res.stderr


def test_lpm_frfs_have_one_line_per_local_window_and_carry_its_variance():
    rng = np.random.default_rng(11)
    x = rng.standard_normal(8192)
    b, a = sdof(20.0, 0.02)
    y = ss.lfilter(b, a, x) + 0.05 * rng.standard_normal(x.size)
    frf = estimate_frfs(*records(x, [y]), FRFSettings(estimator="lpm")).frfs[0]
    full = lpm(x, y[None, :], fs_hz=FS)
    # lines 5, 14, 23, ...: each estimate from 9 DFT lines of its own
    np.testing.assert_allclose(frf.freq_hz, full.freq_hz[4::9][:frf.freq_hz.size])
    np.testing.assert_allclose(frf.h, full.h[0, 4::9][:frf.freq_hz.size], rtol=1e-12)
    assert frf.settings["estimator"] == "lpm" and frf.n_averages == full.dof + 1
    # the equivalent coherence gives the LPM's variance back through Bendat & Piersol 9.90
    var = np.abs(frf.h) ** 2 * (1 - frf.coherence) / (frf.coherence * (frf.n_averages - 1))
    np.testing.assert_allclose(var, full.var_h[0, 4::9][:frf.freq_hz.size], rtol=1e-9)
