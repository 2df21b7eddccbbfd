"""Logarithmic decrement on synthetic free decays, the cross-checks, and refusals."""

from __future__ import annotations

import functools
import json
import subprocess
import sys

import numpy as np
import pytest
import pyuff

from pipeline.damping.decay import log_decrement
from pipeline.errors import InputError
from pipeline.records import Channel, TimeRecord
from pipeline import stages
from pipeline.io import read_time

from conftest import ROOT

FS = 128.0


def _decay(rng, zeta, f, *, t_off=5.0, length=50.0, noise=0.01, extra=None):
    t = np.arange(int(length * FS)) / FS
    wn = 2 * np.pi * f
    wd = wn * np.sqrt(1 - zeta ** 2)
    y = np.where(t < t_off, np.cos(wn * t),
                 np.exp(-zeta * wn * (t - t_off)) * np.cos(wd * (t - t_off) + wn * t_off))
    if extra is not None:  # a second, higher mode decaying from the switch-off
        fe, ze, ae = extra
        we = 2 * np.pi * fe
        y = y + np.where(t < t_off, 0.0, ae * np.exp(-ze * we * (t - t_off)) * np.sin(we * (t - t_off)))
    y = y + 0.3 + noise * rng.standard_normal(t.size)  # DC offset and noise
    return TimeRecord(0.0, 1 / FS, y, Channel("film", "voltage"), source="synthetic")


@pytest.mark.slow
@pytest.mark.parametrize("zeta,f", [(0.0122, 1.38), (0.03435, 1.38), (0.002, 10.0)])
def test_decrement_recovers_zeta_and_frequency(rng, zeta, f):
    res = log_decrement(_decay(rng, zeta, f))
    assert res.zeta == pytest.approx(zeta, rel=0.01)
    assert res.zeta_ci95[0] <= zeta <= res.zeta_ci95[1]
    assert res.fn_hz == pytest.approx(f, rel=1e-3)
    assert res.onset_s == pytest.approx(5.0, abs=0.5)
    assert res.n_cycles >= 10
    assert res.sine_fit.zeta == pytest.approx(zeta, rel=0.02)
    assert res.hilbert.zeta == pytest.approx(zeta, rel=0.1)


def test_a_second_mode_is_filtered_out(rng):
    rec = _decay(rng, 0.0122, 1.38, extra=(7.6, 0.0015, 0.5))
    res = log_decrement(rec, (0.9, 2.0))
    assert res.zeta == pytest.approx(0.0122, rel=0.01)


@pytest.mark.slow
def test_interval_coverage(rng):
    """40 seeded decays (zeta 0.0122): the 95 % interval covers at about its rate, at least 34
    of 40 (fewer happen in 0.34 % of runs at 95 %; `make bench`'s accuracy part measures the
    rate over 500 draws)."""
    hits = 0
    for _ in range(40):
        r = log_decrement(_decay(rng, 0.0122, 1.38, noise=0.03))
        hits += r.zeta_ci95[0] <= 0.0122 <= r.zeta_ci95[1]
    assert hits >= 34, hits


def _released(rng, *, second=True, fs=1000.0, pre_s=0.5, length_s=8.0):
    """A hammer-like release from rest after a pre-trigger: 10 Hz at zeta 0.02, a 30 Hz mode
    ringing at half its amplitude, a DC of 0.3, white noise 1e-3 and a 12-bit converter."""
    t = np.arange(int((pre_s + length_s) * fs)) / fs - pre_s
    on = t >= 0
    y = np.zeros(t.size)
    for f, z, a in ((10.0, 0.02, 1.0),) + (((30.0, 0.01, 0.5),) if second else ()):
        wn = 2 * np.pi * f
        y[on] += a * np.exp(-z * wn * t[on]) * np.sin(wn * np.sqrt(1 - z * z) * t[on])
    y = y + 0.3 + 1e-3 * rng.standard_normal(t.size)
    q = 4.0 / 2 ** 12  # +-2 V over 12 bits
    return TimeRecord(0.0, 1 / fs, np.round(y / q) * q, Channel("a", "acceleration"))


@pytest.mark.slow
def test_another_mode_ringing_is_not_read_as_noise(rng):
    """The 30 Hz mode lies above the band's top: the noise floor is the spectrum's median
    there, not the RMS above the band (which read the ringing as noise, 13 times the white
    noise here, and an interval 35 times wider than the decrement's scatter). Over 20 draws
    the interval is about as wide as the scatter (95 % half-width / 1.96 sd in 0.6-1.6) and
    covers (at least 16 of 20: at 95 % fewer happen in 1.6 % of runs)."""
    zs, half, hits = [], [], 0
    for _ in range(20):
        r = log_decrement(_released(rng))
        zs.append(r.zeta)
        half.append(0.5 * (r.zeta_ci95[1] - r.zeta_ci95[0]))
        hits += r.zeta_ci95[0] <= 0.02 <= r.zeta_ci95[1]
    ratio = np.mean(half) / (1.96 * np.std(zs))
    assert 0.6 < ratio < 1.6, ratio
    assert hits >= 16
    # in-band white noise: (1e-3^2 + q^2/12) over 7 Hz of 500: the floor within a factor 1.6
    q = 4.0 / 2 ** 12
    assert r.noise_rms == pytest.approx(np.sqrt((1e-6 + q * q / 12) * 7 / 500), rel=0.6)


def test_a_slow_component_in_the_tail_ends_the_decay(rng):
    """A slowly decaying offset (a sensor's high-pass recovering from the switch-off, 5 % of
    the mode, 10 s) leaks into the band and stands above the white-noise floor late in the record: the decay ends where
    the envelope leaves the mode's line, and the switch-off is found where it is (8 s)."""
    fs, f, zeta, t_off = 128.0, 1.38, 0.03435, 8.0
    t = np.arange(int(60 * fs)) / fs
    wn = 2 * np.pi * f
    tau = np.maximum(t - t_off, 0)
    y = np.where(t < t_off, np.sin(wn * t), np.exp(-zeta * wn * tau) *
                 np.sin(wn * np.sqrt(1 - zeta ** 2) * tau + wn * t_off))
    y = y + 0.05 * np.exp(-tau / 10.0) * (t >= t_off)  # the high-pass's recovery, 10 s
    y = y + 2e-4 * rng.standard_normal(t.size)
    r = log_decrement(TimeRecord(0.0, 1 / fs, y, Channel("film", "voltage")), (0.9, 2.0))
    assert r.onset_s == pytest.approx(t_off, abs=0.5 / f)
    assert r.zeta_ci95[0] <= zeta <= r.zeta_ci95[1]
    assert r.zeta == pytest.approx(zeta, rel=0.01)


@pytest.mark.slow
def test_the_sine_fits_onset_tells_a_release_from_a_switch_off(rng):
    """``onset_s="auto"``: a record that decays from its first sample is fitted from it (the
    onset search, held up by the band-pass's start-up, put it 3.3 cycles late and the fit
    then modelled a forced response before it: zeta +1.2 %, no interval covering); one after a
    pre-trigger from the release (the forced model did not converge); a forced response from
    its switch-off. Over 10 draws each the interval covers at least 8 (95 %: 8 or fewer in
    1.2 % of runs)."""
    from pipeline.damping.sinefit import decaying_sinusoid_fit

    for pre_s, kind in ((0.0, "decaying"), (0.5, "release")):
        hits = 0
        for _ in range(10):
            r = decaying_sinusoid_fit(_released(rng, second=False, pre_s=pre_s), onset_s="auto")
            assert r.onset == kind and not r.flags
            assert pre_s <= r.start_s < pre_s + 0.1  # within a period of the release
            hits += r.zeta_ci95[0] <= 0.02 <= r.zeta_ci95[1]
        assert hits >= 8, (kind, hits)
    forced = decaying_sinusoid_fit(_decay(rng, 0.0122, 1.38), onset_s="auto")
    assert forced.onset == "switch-off" and forced.start_s == pytest.approx(5.0, abs=0.2)


@pytest.mark.slow
def test_the_sine_fit_fits_another_mode_ringing_beside_the_mode():
    """The raw-sample fit of a record with a second mode ringing (30 Hz at half the 10 Hz
    mode's amplitude): fitted as one more decaying component, its residuals white, no flag,
    and the interval covers over 20 draws (at least 16: at 95 % fewer happen in 1.6 % of runs;
    30 draws in development covered 27, the half-width 0.92 x 1.96 sd). With the mode alone the
    residuals were the other mode (lag-1 correlation 0.98) and the interval ignored them."""
    from pipeline.damping.sinefit import decaying_sinusoid_fit

    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(20):
        r = decaying_sinusoid_fit(_released(rng), onset_s="auto")
        assert not r.flags and len(r.other_components_hz) >= 1
        assert r.other_components_hz[0] == pytest.approx(30.0, rel=1e-3)
        hits += r.zeta_ci95[0] <= 0.02 <= r.zeta_ci95[1]
    assert hits >= 16


@pytest.mark.slow
def test_the_sine_fit_widens_and_flags_coloured_noise():
    """Noise that is not white (an AR(1) process, lag-1 correlation 0.9, as a sensor's
    anti-alias filter leaves when oversampled) is no decaying component: the interval is
    widened for the residuals' correlation and flagged, and covers over 20 draws (at least 16).
    The fit starts at the record's start: the log decrement, which reads the noise above the
    band as white, refuses such records (left open)."""
    from scipy.signal import lfilter

    from pipeline.damping.sinefit import decaying_sinusoid_fit

    rng = np.random.default_rng(8)
    hits = 0
    for _ in range(20):
        rec = _released(rng, second=False, pre_s=0.0)
        coloured = lfilter([1.0], [1.0, -0.9], 3e-3 * rng.standard_normal(rec.values.size))
        r = decaying_sinusoid_fit(TimeRecord(0.0, rec.dt_s, rec.values + coloured, rec.channel),
                                  onset_s=0.0)
        assert r.flags and "CORRELATED RESIDUALS" in r.flags[0]
        hits += r.zeta_ci95[0] <= 0.02 <= r.zeta_ci95[1]
    assert hits >= 16


def test_refusals(rng):
    noise = TimeRecord(0.0, 1 / FS, rng.standard_normal(6000), Channel("n", "voltage"))
    with pytest.raises(InputError, match="decay|cycle"):
        log_decrement(noise, (1.0, 2.0))
    short = _decay(rng, 0.3, 1.38, length=12.0)
    with pytest.raises(InputError, match="cycle|decay"):
        log_decrement(short)
    with pytest.raises(InputError, match="Nyquist"):
        log_decrement(_decay(rng, 0.01, 1.38), (10.0, 80.0))


@pytest.mark.slow
def test_cli_log_decrement_on_a_pyuff_time_record(tmp_path, rng):
    rec = _decay(rng, 0.0122, 1.38)
    path = tmp_path / "decay.uff"
    pyuff.UFF(str(path)).write_sets([pyuff.prepare_58(
        binary=1, func_type=1, rsp_node=1, rsp_dir=0, ref_node=0, ref_dir=0, abscissa_spacing=1,
        abscissa_spec_data_type=17, abscissa_axis_units_lab="s", ordinate_spec_data_type=1,
        ordinate_axis_units_lab="mV", orddenom_spec_data_type=0, data=rec.values * 1e3,
        x=rec.time_s)], mode="add")
    out = subprocess.run([sys.executable, "-m", "pipeline", "damping", str(path), "--method",
                          "log-decrement", "--json"], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["method"] == "log-decrement" and data["unit"] == "V"
    assert data["modes"][0]["zeta"] == pytest.approx(0.0122, rel=0.01)
    assert set(data["cross_checks"]) == {"sine_fit", "hilbert_envelope"}


@pytest.mark.slow
def test_decaying_sinusoid_fit_recovers_a_synthetic_decay_with_covering_interval():
    from pipeline.crlb import decay_bound
    from pipeline.damping.sinefit import decaying_sinusoid_fit
    from pipeline.records import Channel, TimeRecord

    rng = np.random.default_rng(20261213)
    fs, fn, zeta = 50.0, 1.38, 0.0122
    t = np.arange(2000) / fs
    wn = 2 * np.pi * fn
    clean = np.exp(-zeta * wn * t) * np.cos(wn * np.sqrt(1 - zeta ** 2) * t + 0.3)
    bound = decay_bound(t, 1.0, zeta, fn, 0.3, 0.01)
    hits, errs = 0, []
    for _ in range(40):
        y = clean + 0.01 * rng.standard_normal(t.size)
        rec = TimeRecord(t0_s=0.0, dt_s=1 / fs, values=y, channel=Channel("film", "voltage"))
        res = decaying_sinusoid_fit(rec)
        errs.append(res.zeta - zeta)
        hits += res.zeta_ci95[0] <= zeta <= res.zeta_ci95[1]
    assert hits >= 34  # 95 % nominal; 40 draws
    assert np.sqrt(np.mean(np.square(errs))) < 1.5 * bound["zeta_sd"]


def _onset_by_loop(log_env, dt, step):
    """The onset search written out split by split (the reference for the O(n) one)."""
    t = np.arange(log_env.size) * dt
    best, best_k = np.inf, None
    for k in range(step, log_env.size - 4 * step, step):
        pre, post_t, post = log_env[:k], t[k:], log_env[k:]
        slope, icpt = np.polyfit(post_t, post, 1)
        sse = np.sum((pre - pre.mean()) ** 2) + np.sum((post - (slope * post_t + icpt)) ** 2)
        if slope < 0 and sse < best:
            best, best_k = sse, k
    return best_k


@pytest.mark.slow
def test_onset_search_finds_the_split_a_loop_over_all_splits_finds(rng):
    from pipeline.damping.isolation import onset as _onset

    for _ in range(200):
        n = int(rng.integers(50, 3000))
        dt, step = 10 ** rng.uniform(-4, -1), int(rng.integers(1, max(2, n // 30)))
        k0 = int(rng.integers(0, n // 2))
        t = np.arange(n) * dt
        y = np.where(np.arange(n) < k0, 0.0, -rng.uniform(0.1, 5) * (t - t[k0]))
        y = y + rng.normal(0, 10 ** rng.uniform(-3, 0), n)
        want = _onset_by_loop(y, dt, step)
        if want is None:
            with pytest.raises(InputError, match="never falls"):
                _onset(y, dt, step)
        else:
            assert _onset(y, dt, step) == want
    with pytest.raises(InputError, match="never falls"):
        _onset(np.linspace(0, 1, 400), 0.01, 5)  # a rising envelope


def _release_record(fs=256.0, fn=5.0, zeta=0.01, t_release=3.0, length=40.0):
    t = np.arange(int(length * fs)) / fs
    wn = 2 * np.pi * fn
    wd = wn * np.sqrt(1 - zeta ** 2)
    tt = t - t_release
    y = np.where(t >= t_release, np.exp(-zeta * wn * tt) * np.cos(wd * tt), 0.0)
    return TimeRecord(0.0, 1 / fs, y, Channel("tip", "acceleration"), source="synthetic")


@pytest.mark.slow
def _two_mode_decay(rng, pre_s: float) -> TimeRecord:
    """The chain bench's decay: 20 Hz (zeta 0.02) released from rest with 61 Hz (0.01) at half
    its amplitude, DC 0.3, white noise 1e-3, a 12-bit converter over +-2, 1,024 Hz, 5 s after
    `pre_s` of pre-trigger."""
    fs = 1024.0
    t = np.arange(int((pre_s + 5.0) * fs)) / fs - pre_s
    on = t >= 0
    y = np.zeros(t.size)
    for f, z, a in ((20.0, 0.02, 1.0), (61.0, 0.01, 0.5)):
        wn = 2 * np.pi * f
        y[on] += a * np.exp(-z * wn * t[on]) * np.sin(wn * np.sqrt(1 - z * z) * t[on])
    q = 4.0 / 2 ** 12
    y = np.round((y + 0.3 + 1e-3 * rng.standard_normal(t.size)) / q) * q
    return TimeRecord(0.0, 1 / fs, y, Channel("acc", "acceleration"))


def test_a_release_s_kink_does_not_raise_the_decrement_s_noise():
    """After a pre-trigger the release's kink puts broadband power into the few Welch segments
    that hold it, and raised the white floor above the band 1.8 times: the decrement's
    interval was twice its scatter (100 % coverage over the chain bench's 200 draws). The
    noise is now the band's own, its mode removed, where that is lower: over 20 draws the
    95 % half-width is about 1.96 sd (1.16 over the bench's 200; here under 1.5, where it was
    2.0), and it covers."""
    rng = np.random.default_rng(11)
    res = [log_decrement(_two_mode_decay(rng, 0.5)) for _ in range(20)]
    zs = np.array([r.zeta for r in res])
    half = np.mean([0.5 * (r.zeta_ci95[1] - r.zeta_ci95[0]) for r in res])
    assert 0.7 < half / (1.96 * np.std(zs, ddof=1)) < 1.5
    assert sum(r.zeta_ci95[0] <= 0.02 <= r.zeta_ci95[1] for r in res) >= 17
    # the result says where its noise came from, and reports the band's: the white noise
    # (1e-3^2 + q^2/12 per sample) over the band's share of the record's bandwidth
    assert all(r.interval_from.startswith("the band's own noise once its decaying sinusoid")
               for r in res)
    q = 4.0 / 2 ** 12
    white = np.sqrt(1e-6 + q * q / 12) * np.sqrt((res[0].band_hz[1] - res[0].band_hz[0]) / 512)
    assert np.median([r.noise_rms for r in res]) == pytest.approx(white, rel=0.15)


def test_a_pre_trigger_release_is_found_at_the_release_and_zeta_covers():
    """Zeros, then a release: the onset is the release, and the decrement's interval holds
    the truth on noise-free data (it was 0.8 % low, outside its interval)."""
    res = log_decrement(_release_record(), (3.0, 7.0))
    assert res.onset_s == pytest.approx(3.0, abs=1 / 256.0)
    assert res.zeta_ci95[0] <= 0.01 <= res.zeta_ci95[1]
    assert res.zeta == pytest.approx(0.01, rel=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("fs,fn,zeta,phase", [(256.0, 20.0, 0.01, 0.0), (256.0, 20.0, 0.02, 1.0),
                                              (1024.0, 5.0, 0.02, np.pi / 2),
                                              (1024.0, 20.0, 0.005, 0.0)])
def test_a_release_after_a_pre_trigger_has_the_band_pass_ringing_taken_out(fs, fn, zeta, phase):
    """Noise-free releases after 3 s at rest: the band-pass's ringing from the release biased
    the decrement by -1e-4 to -1.4e-3 of zeta, outside its interval; the bias simulated on the
    record's own model is removed and bounds the interval."""
    t = np.arange(int(40 * fs)) / fs
    wn = 2 * np.pi * fn
    tt = t - 3.0
    y = np.where(tt >= 0, np.exp(-zeta * wn * tt) * np.cos(wn * np.sqrt(1 - zeta ** 2) * tt
                                                          + phase), 0.0)
    res = log_decrement(TimeRecord(0.0, 1 / fs, y, Channel("a", "acceleration")),
                        (0.6 * fn, 1.4 * fn))
    assert res.zeta_ci95[0] <= zeta <= res.zeta_ci95[1]
    assert res.zeta == pytest.approx(zeta, rel=2e-4)


@pytest.mark.slow
def test_records_that_do_not_decay_are_refused(rng):
    """A stationary response to white noise (an operational record) and a band without a mode
    are not free decays: refused, never an interval clipped at zero."""
    from scipy.signal import cont2discrete, lfilter

    fs, fn, zeta = 256.0, 5.0, 0.01
    wn = 2 * np.pi * fn
    b, a, _ = cont2discrete(([1.0], [1, 2 * zeta * wn, wn ** 2]), 1 / fs, method="bilinear")
    for seed in range(8):  # every draw, whichever test it fails
        y = lfilter(b.ravel(), a, np.random.default_rng(seed).standard_normal(int(20 * fs)))
        with pytest.raises(InputError, match="does not decay significantly|not the free decay"):
            log_decrement(TimeRecord(0.0, 1 / fs, y, Channel("a", "acceleration")), (3.0, 7.0))
    rec = _release_record()
    noisy = TimeRecord(0.0, rec.dt_s, rec.values + 1e-3 * rng.standard_normal(rec.values.size),
                       rec.channel)
    with pytest.raises(InputError, match="no decay|does not decay|cycle"):
        log_decrement(noisy, (20.0, 30.0))  # a band far from the 5 Hz mode


def test_a_record_of_a_few_samples_is_refused_with_the_reason():
    rec = TimeRecord(0.0, 0.01, np.sin(np.arange(13.0)), Channel("a", "acceleration"))
    with pytest.raises(InputError, match="holds 13 samples"):
        log_decrement(rec, (1.0, 10.0))


@pytest.mark.parametrize("drive", [1.0, 0.99, 1.01])
def test_a_switched_off_forcing_near_resonance_gives_zeta_within_its_interval(drive):
    """Forced (at or near resonance), then switched off: noise-free, the decrement's interval
    holds the truth (it was 1.2-1.3 % low with the onset two cycles early)."""
    fs, fn, zeta, ts = 128.0, 1.38, 0.0122, 5.0
    wn, wf = 2 * np.pi * fn, 2 * np.pi * fn * drive
    wd, s = wn * np.sqrt(1 - zeta ** 2), zeta * wn
    t = np.arange(int(50 * fs)) / fs
    x0, v0 = np.cos(wf * ts), -wf * np.sin(wf * ts)
    tt = t - ts
    y = np.where(t < ts, np.cos(wf * t),
                 np.exp(-s * tt) * (x0 * np.cos(wd * tt) + (v0 + s * x0) / wd * np.sin(wd * tt)))
    res = log_decrement(TimeRecord(0.0, 1 / fs, y, Channel("film", "voltage")))
    assert res.zeta_ci95[0] <= zeta <= res.zeta_ci95[1]
    assert res.zeta == pytest.approx(zeta, rel=1e-3)
    assert ts <= res.onset_s <= ts + 1 / fn


def test_beating_beyond_the_noise_sets_the_interval_from_the_residuals():
    """A close second mode in the band (1.45 Hz at 5 % beside 1.38 Hz) makes the log peaks
    scatter several times what the record's noise explains: the interval is then the residual
    scatter's, wide enough for the truth, and the result says so; a clean decay's interval is the
    noise's."""
    fs = 50.0
    t = np.arange(int(44 * fs)) / fs
    wn = 2 * np.pi * 1.38

    def record(amp):
        y = (np.exp(-0.0122 * wn * t) * np.cos(wn * t)
             + amp * np.exp(-0.0122 * 2 * np.pi * 1.45 * t) * np.cos(2 * np.pi * 1.45 * t))
        return TimeRecord(0.0, 1 / fs, y + 0.01 * np.random.default_rng(3).standard_normal(
            t.size), Channel("f", "voltage"))

    clean = log_decrement(record(0.0), (0.9, 2.0))
    assert clean.interval_from.startswith("the record's white noise")
    beating = log_decrement(record(0.05), (0.9, 2.0))
    assert beating.interval_from.startswith("the peaks' residual scatter")
    assert beating.zeta_ci95[0] <= 0.0122 <= beating.zeta_ci95[1]
    assert np.diff(beating.zeta_ci95)[0] > 3 * np.diff(clean.zeta_ci95)[0]


@functools.lru_cache(maxsize=None)
def _amplitude_decay(z0: float, z1: float, seed: int, fn: float = 10.0, fs: float = 512.0,
                     seconds: float = 40.0, noise: float = 1e-3) -> TimeRecord:
    """A free decay whose damping grows with amplitude, zeta(A) = z0 + z1 A (a joint's, a
    polymer's), integrated in time at four steps a sample, with white sensor noise (made once
    per argument set: the records are frozen)."""
    wn, dt = 2 * np.pi * fn, 1.0 / fs
    n = int(seconds * fs)
    y, x, v = np.zeros(n), 1.0, 0.0
    for k in range(n):
        zeta = z0 + z1 * np.hypot(x, v / wn)
        for _ in range(4):
            v += (-2 * zeta * wn * v - wn ** 2 * x) * dt / 4
            x += v * dt / 4
        y[k] = x
    rng = np.random.default_rng(seed)
    return TimeRecord(0.0, dt, y + noise * rng.standard_normal(n), Channel("acc", "acceleration"))


@pytest.mark.slow
def test_damping_against_amplitude_follows_an_amplitude_dependent_decay():
    """Issue 35: a decay whose zeta changes with amplitude was flagged as "more than one
    decaying component" (or refused). Each amplitude bin's interval covers zeta(A) at its
    amplitude; the trend says it changes; a linear decay's bins agree with one zeta."""
    from pipeline.damping.by_amplitude import damping_by_amplitude

    rec = _amplitude_decay(0.004, 0.006, seed=3)
    with pytest.raises(InputError, match="scatter about the decay line"):
        log_decrement(rec, (7.0, 13.0))
    res = damping_by_amplitude(rec, (7.0, 13.0))
    assert res.varies and len(res.bins) >= 4
    for b in res.bins:
        true = 0.004 + 0.006 * b.amplitude
        assert b.zeta_ci95[0] <= true <= b.zeta_ci95[1], (b.amplitude, b.zeta, b.zeta_ci95)
    assert res.bins[0].amplitude > res.bins[-1].amplitude
    assert res.reading().startswith("amplitude-dependent damping: zeta")
    flat = damping_by_amplitude(_amplitude_decay(0.005, 0.0, seed=4), (7.0, 13.0))
    assert not flat.varies
    assert all(b.zeta_ci95[0] <= 0.005 <= b.zeta_ci95[1] for b in flat.bins)


@pytest.mark.slow
def test_the_decay_stage_reports_by_amplitude_what_one_zeta_cannot(tmp_path):
    """The refusal says the decay's damping depends on amplitude; --amplitude reports it, with
    a flag the user sees, and draws zeta over amplitude."""
    rec = _amplitude_decay(0.004, 0.006, seed=3)
    path = tmp_path / "joint.csv"
    path.write_text("time,acc\n" + "".join(f"{t:.6f},{v:.9g}\n"
                                           for t, v in zip(rec.time_s, rec.values)))
    with pytest.raises(InputError, match=r"amplitude-dependent damping: zeta .*\(--amplitude reports it\)"):
        stages.damping(read_time(path), file=str(path), method="log-decrement",
                       band_hz=(7.0, 13.0))
    out = stages.damping(read_time(path), file=str(path), method="log-decrement",
                         band_hz=(7.0, 13.0), amplitude=True)
    assert out["modes"] == [] and out["amplitude_dependence"]["varies"] is True
    assert out["flags"][0].startswith("AMPLITUDE: amplitude-dependent damping")
    from pipeline import plot_result

    fig = plot_result(read_time(path), out)
    assert fig.axes[-1].get_xscale() == "log" and fig.axes[-1].get_ylabel() == "damping ratio"


@pytest.mark.slow
def test_a_campaign_reports_an_amplitude_dependent_decay_by_amplitude(tmp_path):
    """`amplitude = true` on a log-decrement recording: the decay no one zeta describes is
    reported by amplitude in its result, results.csv (flagged) and the report's figure; without
    it the refusal says what the damping does."""
    from pipeline import load_results
    from pipeline.campaign import reduce_campaign

    rec = _amplitude_decay(0.004, 0.006, seed=3)
    (tmp_path / "c").mkdir()
    (tmp_path / "c/joint.csv").write_text("time,acc\n" + "".join(
        f"{t:.6f},{v:.9g}\n" for t, v in zip(rec.time_s, rec.values)))
    entry = ('[[experiment.recording]]\ncondition = "{c}"\nkind = "time"\nrole = "decay"\n'
             'file = "joint.csv"\nmethod = "log-decrement"\nband_hz = [7, 13]\n{extra}\n')
    (tmp_path / "c/experiments.toml").write_text(
        '[campaign]\ntitle = "t"\n\n[[experiment]]\nid = "joint"\ntitle = "Joint"\n\n'
        + entry.format(c="bolted", extra="amplitude = true") + "\n"
        + entry.format(c="plain", extra=""))
    build = tmp_path / "build"
    summary, status = reduce_campaign(tmp_path / "c", build=str(build),
                                      reports=str(build / "reports"), jobs=1)
    assert status == 2 and len(summary.refused) == 1
    assert "but amplitude-dependent damping: zeta" in summary.refused[0]
    result = json.loads((build / "joint/bolted.decay.json").read_text())
    assert result["amplitude_dependence"]["varies"] is True
    rows = load_results(build / "reports/results.csv")
    bolted = rows[rows["condition"] == "bolted"]
    assert list(bolted["verdict"]) == ["flagged"]
    assert bolted["remarks"].iloc[0].startswith("AMPLITUDE: amplitude-dependent damping")
    svg = (build / "reports/figures/rec_joint_bolted_decay.svg").read_text()
    assert "damping ratio" in svg
