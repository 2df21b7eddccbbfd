"""The virtual laboratory: beam theory, determinism, calibration, and recordings without truth."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from scipy.integrate import quad

from pipeline.io import read_entries, read_frf
from pipeline.lab import beam, calibrate, section_4, section_5_1, section_5_2
from pipeline.lab.recreate import recreate_all

from conftest import ROOT


def test_cantilever_roots_without_and_with_tip_mass():
    # Euler-Bernoulli clamped-free roots (Meirovitch, Table 8.x): 1.8751, 4.6941, 7.8548
    np.testing.assert_allclose(beam.eigenvalues(0.0, 3), [1.875104, 4.694091, 7.854757],
                               rtol=1e-6)
    # a tip mass lowers every root
    assert np.all(beam.eigenvalues(0.69, 3) < beam.eigenvalues(0.0, 3))


def test_mode_shapes_are_mass_normalised_and_orthogonal():
    rho_a, length, tip = 0.0516, 0.14, 0.005
    mu = tip / (rho_a * length)
    _, shapes = beam.mode_shapes(mu, 3, rho_a, length, tip)
    gram = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            gram[i, j] = rho_a * length * quad(lambda x: shapes[i](x) * shapes[j](x), 0, 1,
                                               limit=200)[0] + tip * shapes[i](1.0) * shapes[j](1.0)
    np.testing.assert_allclose(gram, np.eye(3), atol=1e-8)


def test_mode_shape_slopes_are_the_shapes_derivatives():
    """The uniform film reads the tip slope: analytic, against a central difference of the shape
    (step 1e-5 of L: truncation 1e-10 relative, cancellation 1e-11), and zero at the clamp."""
    rho_a, length, tip = 0.0297, 0.14, 0.035
    _, shapes = beam.mode_shapes(tip / (rho_a * length), 3, rho_a, length, tip)
    h = 1e-5
    for shape in shapes:
        for xi in (0.3, 0.77, 1.0 - h):
            numeric = (shape(xi + h) - shape(xi - h)) / (2 * h * length)
            assert shape.slope_per_m(xi) == pytest.approx(numeric, rel=1e-8)
        assert shape.slope_per_m(0.0) == 0.0


def test_recreation_is_byte_identical_to_committed_raw(tmp_path):
    shutil.copytree(ROOT / "raw/fe", tmp_path / "fe")  # Section 5.2 takes its shapes from the deck
    written = recreate_all(tmp_path)
    assert written
    for path in written:
        committed = ROOT / "raw" / path.relative_to(tmp_path)
        assert committed.read_bytes() == path.read_bytes(), f"{committed} differs from the lab"


@pytest.mark.parametrize("exp_id,condition", sorted(calibrate.TARGETS))
def test_scenario_values_meet_the_printed_extrema(exp_id, condition):
    """The scenario's in-band mode puts the noise-free model's extrema on Table 5-1's values."""
    sc = section_5_1.load()
    exp = next(e for e in sc["experiment"] if e["id"] == exp_id)
    shapes = section_5_1._structure(sc)
    phi_r = np.array([s(exp["accelerometer_position"]) for s in shapes])
    phi_d = np.array([s(sc["beam"]["coil_position"]) for s in shapes])
    f_a, f_b = calibrate.TARGETS[(exp_id, condition)]
    band = (f_a - 0.5 * (f_b - f_a), f_b + 0.5 * (f_b - f_a))
    got = calibrate.model_extrema(band, exp[condition]["modes"], phi_r, phi_d)
    # 1e-4 Hz: the scenario stores f_n to 6 significant figures and zeta to 5
    np.testing.assert_allclose(got, (f_a, f_b), atol=1e-4)


def test_recordings_carry_no_modal_truth():
    """Headers hold channels, units, settings and date; no true f_n or zeta of the scenario."""
    sc = section_5_1.load()
    truths = {f"{m[k]:g}" for e in sc["experiment"] for c in ("uncontrolled", "controlled")
              for m in e[c]["modes"] for k in ("fn_hz", "zeta")}
    modes = section_5_2.load()["modes"]
    truths |= {f"{v:g}" for key in ("fn_hz", "zeta_uncontrolled", "zeta_controlled")
               for v in modes[key]}
    truths |= {f"{e['k31_true']:g}" for e in section_4.load()["experiment"]}
    for path in sorted((ROOT / "raw").rglob("*.uff")):
        for entry in read_entries(path):
            settings = entry.record.settings if entry.record is not None else {}
            text = " ".join(settings.values()).lower()
            assert "zeta" not in text and "damping" not in text
            for value in truths:
                assert value not in text, f"{path.name} header names the true value {value}"


def test_recorded_frf_is_an_accelerance_with_averages():
    rec = read_frf(ROOT / "raw/5.1/mode1_uncontrolled.uff")
    assert rec.form == "accelerance"
    assert rec.n_averages == 10
    assert rec.freq_hz[0] == 3.75 and rec.freq_hz[-1] == pytest.approx(6.0)
    assert 0.9 < rec.coherence.min() <= rec.coherence.max() <= 1.0


def test_y_structure_sensor_sees_the_fe_mode_shapes():
    """Film 1 is blind to mode 2 (beam 1 is not displaced, line 924); films 2 and 3 see it."""
    st = section_5_2.structure(section_5_2.load(), ROOT / "raw")
    films = st["films"]
    assert abs(films[1][1]) < 1e-3 * abs(films[2][1])
    assert abs(films[2][1]) == pytest.approx(abs(films[3][1]), rel=1e-6)  # symmetric beams
    assert np.all(np.abs(st["coil"][:4]) > 0)  # the coil on beam 2 drives modes 1-4


def test_section_4_2_loses_coherence_around_the_second_mode():
    """Line 750: no coherence in a band near the second mode (the coil sits near its node), while
    the first mode's band is clean."""
    from pipeline.io import read_frf

    ratio = read_frf(ROOT / "raw/4/linear_ratio.uff")
    f, coh = ratio.freq_hz, ratio.coherence
    near2 = (f > 69.0) & (f < 90.0)
    near1 = (f > 15.0) & (f < 21.0)
    assert np.mean(coh[near2] < 0.9) > 0.8
    assert np.all(coh[near1] > 0.95)


def test_section_4_3_coupling_spoils_the_coherence_off_resonance():
    """Line 794: where the radiative pickup dominates (off-modal, near mode 2) the coherence is
    poor; near modes 1 and 3 it is good. The circuit restores it in between."""
    from pipeline.io import read_frf

    plain = read_frf(ROOT / "raw/4/actuator_ratio.uff")
    fixed = read_frf(ROOT / "raw/4/decoupled_ratio.uff")
    f = plain.freq_hz
    off = (f > 35.0) & (f < 45.0)
    assert np.median(plain.coherence[off]) < 0.8 < np.median(fixed.coherence[off])
    assert plain.coherence[np.argmin(np.abs(f - 11.25))] > 0.99
