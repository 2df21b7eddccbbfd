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
