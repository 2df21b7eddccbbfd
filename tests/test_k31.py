"""The sensor-model ratio of Eqs. (4-3)/(4-6) and the k31 fit, on FRFs written by another tool."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from pipeline.errors import InputError
from pipeline.k31 import fit_k31
from pipeline.sensor import charge_constant_for, load_params, ratio_model

from conftest import ROOT, make_frf, pyuff_frf_file

UNIFORM = load_params(ROOT / "raw/4/uniform_sensor.toml")
#: parameters unlike the thesis's: thicker beam, other film, gains and buffer
OTHER = dict(UNIFORM, sensor="linear", h_b=1.2e-3, h_f=0.052e-3, b_0=20e-3, L=0.25, C_f=9.1e-9,
             R_b=20e6, G_a=10.2e-3, g31=0.33, k31_nominal=0.15)


def test_eq_4_3_corner_and_phase():
    # the reference: R_b C_f = 0.4024 s, corner 0.3955 Hz; the phase tends to 0 deg above it
    f = np.array([0.3955, 50.0])
    h = ratio_model(f, UNIFORM, 0.12)
    # equations.md: the phase is -90 + atan(omega R_b C_f) deg: -45 at the corner, 0 far above
    assert np.degrees(np.angle(h[0])) == pytest.approx(-45, abs=0.2)
    expected = -90 + np.degrees(np.arctan(2 * np.pi * 50 * UNIFORM["R_b"] * UNIFORM["C_f"]))
    assert np.degrees(np.angle(h[1])) == pytest.approx(expected, abs=1e-9)
    # high-frequency asymptote G_a C_f omega^2 / Q0
    w = 2 * np.pi * 50
    assert abs(h[1]) == pytest.approx(UNIFORM["G_a"] * UNIFORM["C_f"] * w ** 2 /
                                      charge_constant_for(UNIFORM, 0.12), rel=1e-3)


@pytest.mark.parametrize("params,k31", [(UNIFORM, 0.07), (OTHER, 0.06), (OTHER, 0.11)])
def test_k31_is_recovered_from_a_pyuff_ratio_file(tmp_path, rng, params, k31):
    f = np.linspace(6, 120, 500)
    h = ratio_model(f, params, k31)
    coh = np.full(f.size, 0.995)
    coh[200:260] = 0.3  # a band without coherence (a node of the tip motion), to be skipped
    noisy = h * (1 + 0.03 * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)))
    noisy[200:260] *= 5.0  # and garbage there
    path = pyuff_frf_file(tmp_path / "ratio.uff", f, noisy, coherence=coh, num_type=1,
                          num_label="V", den_type=1, den_label="V", id2="averages=50")
    from pipeline.io import read_frf

    res = fit_k31(read_frf(path), params)
    assert abs(res.k31 - k31) < 0.005  # the bound: 0.5 percentage points
    assert res.k31_ci95[0] <= k31 <= res.k31_ci95[1]
    assert res.n_bins == 440
    assert res.offset_db == pytest.approx(40 * np.log10(params["k31_nominal"] / res.k31))


def test_inverted_polarity_is_reported_and_bad_phase_is_skipped():
    f = np.linspace(15, 60, 200)
    h = -ratio_model(f, UNIFORM, 0.07)
    h[:50] *= 1j  # 90 degrees off the model: not trusted
    res = fit_k31(make_frf(f, h, "voltage", "voltage"), UNIFORM)
    assert res.polarity == "inverted" and res.n_bins == 150
    assert res.k31 == pytest.approx(0.07, rel=1e-9)


def test_refusals(tmp_path):
    f = np.linspace(15, 60, 200)
    with pytest.raises(InputError, match="only 0 bins pass"):
        fit_k31(make_frf(f, 1j * ratio_model(f, UNIFORM, 0.07), "voltage", "voltage"), UNIFORM)
    text = (ROOT / "raw/4/uniform_sensor.toml").read_text()
    for old, new, msg in (('g31 = { value = 216e-3, source = "Table 4-1 (approximately)" }\n', "",
                           "missing key 'g31'"),
                          ("R_b = { value = 80e6,", "R_b = { value = -80e6,", "R_b = -80000000.0"),
                          ('sensor = "uniform"', 'sensor = "circular"', "must be 'uniform'"),
                          ("k31_nominal = { value = 0.12,", "k31_nominal = { value = 12,",
                           "fraction below 1")):
        bad = tmp_path / "p.toml"
        bad.write_text(text.replace(old, new, 1))
        with pytest.raises(InputError, match=msg):
            load_params(bad)


def test_cli_k31(tmp_path, rng):
    f = 15 + 0.15 * np.arange(301)  # lines the UFF header's E13.5 increment holds exactly
    path = pyuff_frf_file(tmp_path / "r.uff", f, ratio_model(f, UNIFORM, 0.07),
                          coherence=np.full(f.size, 0.99), num_type=1, num_label="V", den_type=1,
                          den_label="V", id2="averages=20")
    out = subprocess.run([sys.executable, "-m", "pipeline", "k31", str(path), "--params",
                          str(ROOT / "raw/4/uniform_sensor.toml"), "--json"], capture_output=True,
                         text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert set(data) >= {"k31", "k31_ci95", "n_bins", "offset_db"}
    assert data["k31"] == pytest.approx(0.07, rel=1e-6)
    assert data["offset_db"] == pytest.approx(9.363, abs=1e-3)  # equations.md: 12 % vs 7 %


def _three_channels(rng, params, k31, *, noise_film, noise_accel, n_avg=20, pickup=0.0):
    """Per-average spectra of drive, film and accelerometer, as an analyzer takes them: each
    channel with its own noise, the drive clean; H1 (film as reference) with coherence, and
    Va/V_drive with its coherence."""
    f = np.linspace(10.0, 60.0, 400)
    va_per_v = 1.0 / (1 - (f / 33.0) ** 2 + 0.02j * f / 33.0)  # the accelerometer per drive volt
    vf_per_v = va_per_v / ratio_model(f, params, k31) + pickup
    shape = (n_avg, f.size)

    def noise(sigma):
        return sigma * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2)

    drive = np.ones(shape)
    film = vf_per_v * drive + noise(noise_film)
    accel = va_per_v * drive + noise(noise_accel)

    def h1(x, y):
        gxx, gyy = np.mean(abs(x) ** 2, 0), np.mean(abs(y) ** 2, 0)
        gxy = np.mean(np.conj(x) * y, 0)
        return gxy / gxx, abs(gxy) ** 2 / (gxx * gyy)

    ratio, drive_frf = h1(film, accel), h1(drive, accel)
    return (make_frf(f, ratio[0], "voltage", "voltage", coherence=ratio[1], n_averages=n_avg),
            make_frf(f, drive_frf[0], "voltage", "voltage", coherence=drive_frf[1],
                     n_averages=n_avg))


def test_film_channel_noise_is_separated_with_the_drive_frf(rng):
    """Errors in variables: the film sensor is the ratio's reference, so its noise biases H1 low
    and k31 high; the drive FRF of the same averages removes the bias, and without it the
    interval reaches down to H2's k31 and still holds the truth."""
    ratio, drive = _three_channels(rng, UNIFORM, 0.07, noise_film=0.3, noise_accel=0.05)
    bare = fit_k31(ratio, UNIFORM, coherence_min=0.5)
    assert bare.k31 > 0.07 * 1.01  # H1's k31: the film's noise lifts it by more than 1 %
    # with H1's random error alone (the interval above the estimate) it would miss
    assert bare.k31 - (bare.k31_ci95[1] - bare.k31) > 0.07
    assert bare.k31_ci95[0] <= 0.07 <= bare.k31_ci95[1]
    assert "not separable" in bare.input_noise
    fixed = fit_k31(ratio, UNIFORM, drive=drive, coherence_min=0.5)
    assert fixed.k31_ci95[0] <= 0.07 <= fixed.k31_ci95[1]
    assert fixed.k31_ci95[1] - fixed.k31_ci95[0] < bare.k31_ci95[1] - bare.k31_ci95[0]
    assert fixed.input_noise.startswith("removed") and not fixed.notes


def test_the_drive_frf_must_share_the_ratios_lines(rng):
    ratio, drive = _three_channels(rng, UNIFORM, 0.07, noise_film=0.1, noise_accel=0.05)
    other = make_frf(drive.freq_hz[::2], drive.h[::2], "voltage", "voltage",
                     coherence=drive.coherence[::2])
    with pytest.raises(InputError, match="same measurement"):
        fit_k31(ratio, UNIFORM, drive=other)
    with pytest.raises(InputError, match="no coherence"):
        fit_k31(ratio, UNIFORM, drive=dataclasses_replace(drive, coherence=None))


def test_a_path_the_sensor_model_lacks_is_flagged_and_widens_the_interval(rng):
    """An actuator's pickup on the film (Section 4.3) bends ln|H| away from the model smoothly:
    the residuals correlate along frequency, the result says LACK OF FIT and the interval widens
    for the correlation, so it still holds the truth; a clean ratio is not flagged."""
    clean, drive = _three_channels(rng, UNIFORM, 0.07, noise_film=0.02, noise_accel=0.02)
    assert not fit_k31(clean, UNIFORM, drive=drive).notes
    ratio, drive = _three_channels(rng, UNIFORM, 0.07, noise_film=0.02, noise_accel=0.02,
                                   pickup=0.02)
    res = fit_k31(ratio, UNIFORM, drive=drive)
    assert res.notes and res.notes[0].startswith("LACK OF FIT") and res.residual_rho > 0.5
    assert res.k31_ci95[0] <= 0.07 <= res.k31_ci95[1]


def dataclasses_replace(record, **changes):
    import dataclasses

    return dataclasses.replace(record, **changes)
