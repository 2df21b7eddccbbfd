"""Modal analysis of FRF sets (pipeline/modal/): analytic MDOF sets with known poles and shapes
(a close pair, a weakly excited mode, low SNR), analysed as an analyzer's H1 estimates with their
coherence; the stabilization diagram's automatic choice; intervals that hold the truth; bad
sets refused by name; the command line."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from pipeline.bench.modal import SetCase, h1_records, shapes
from pipeline.errors import InputError
from pipeline.io import uffwrite
from pipeline.modal.analysis import modal_analysis
from pipeline.modal.frfset import frf_set, read_set
from pipeline.modal.shapes import mac, mpc, mpd_deg
from pipeline.records import Channel, FRFRecord

from conftest import ROOT

MODES = ((30.0, 0.010), (33.0, 0.012), (61.0, 0.008))


def h1_set(seed: int, *, modes=MODES, n_out: int = 8, snr: float = 100.0,
           response: str = "displacement", scale=None) -> tuple[list, list]:
    """A roving-response test's H1 estimates with their coherence (the benchmark's sets: one
    reference at response 3, 40 averages, lines 20..75 Hz), and the true shapes."""
    case = SetCase("test", modes, n_out, snr, scale=scale)
    return h1_records(case, seed, response), shapes(n_out, len(modes))


def _covers(m, fn, zeta) -> tuple[bool, bool]:
    return (m.fn_ci95_hz[0] <= fn <= m.fn_ci95_hz[1], m.zeta_ci95[0] <= zeta <= m.zeta_ci95[1])


def _close(m, fn, zeta, k: float = 3.5) -> bool:
    """The estimate within `k` standard errors (half its 95 % interval over 1.96) of the truth:
    a single draw's check that fails by chance once in 2,000 per parameter (coverage is the
    Monte Carlo test's)."""
    se_f = (m.fn_ci95_hz[1] - m.fn_ci95_hz[0]) / (2 * 1.96)
    se_z = (m.zeta_ci95[1] - m.zeta_ci95[0]) / (2 * 1.96)
    return abs(m.fn_hz - fn) <= k * se_f and abs(m.zeta - zeta) <= k * se_z


def _vector(m) -> np.ndarray:
    return np.array([c.re + 1j * c.im for c in m.shape])


def test_the_modes_of_a_set_are_found_without_being_told_how_many():
    recs, shapes = h1_set(1)
    res = modal_analysis(frf_set(recs))
    assert [round(m.fn_hz) for m in res.modes] == [30, 33, 61]
    assert "3 mode(s)" in res.selection and "orders" in res.selection
    for m, (fn, zeta), s in zip(res.modes, MODES, shapes):
        assert m.fn_hz == pytest.approx(fn, rel=2e-4) and m.zeta == pytest.approx(zeta, rel=0.03)
        assert mac(_vector(m), s) >= 0.999
        assert m.mpc > 0.99 and m.mpd_deg < 3  # a proportionally damped (real) mode
    assert res.misfit == "" and 0.7 < res.chi2_reduced < 1.3
    assert min(res.frf_correlation) > 0.99
    assert res.mac.shape == (3, 3) and np.allclose(np.diag(res.mac), 1.0)
    # the shape is scaled by its largest residue: that component is exactly 1 + 0j
    top = max(res.modes[0].shape, key=lambda c: abs(c.re + 1j * c.im))
    assert (top.re, top.im, top.re_ci95) == (1.0, 0.0, (1.0, 1.0))


@pytest.mark.slow
def test_intervals_of_poles_and_shapes_hold_the_truth():
    """30 draws: every mode's f_n and zeta interval holds the truth on 25 or more (95 % gives
    28.5, and 25 or fewer has probability 3 %), and so do the shape components' intervals."""
    hits = np.zeros((3, 2))
    shape_hits = shape_n = 0
    for seed in range(100, 130):
        recs, shapes = h1_set(seed, n_out=6)
        res = modal_analysis(frf_set(recs))
        assert len(res.modes) == 3
        for k, (m, (fn, zeta)) in enumerate(zip(res.modes, MODES)):
            hits[k] += _covers(m, fn, zeta)
            s = shapes[k] / shapes[k][int(np.argmax(np.abs(_vector(m))))]  # the same scaling
            for c, truth in zip(m.shape, s):
                if c.re_ci95 != (1.0, 1.0):
                    shape_n += 1
                    shape_hits += c.re_ci95[0] <= truth <= c.re_ci95[1]
    assert hits.min() >= 25, hits
    assert shape_hits >= 0.9 * shape_n, (shape_hits, shape_n)


def test_a_weakly_excited_mode_and_low_snr():
    """Mode 3 at a twentieth of the others' residues, and SNR 20: still found, and covered."""
    recs, _ = h1_set(7, scale=[1.0, 1.0, 0.05], snr=20)
    res = modal_analysis(frf_set(recs))
    assert [round(m.fn_hz) for m in res.modes] == [30, 33, 61]
    assert all(_close(m, fn, z) for m, (fn, z) in zip(res.modes, MODES))


def test_the_analyst_keeps_a_mode_the_choice_left_out_and_drops_another():
    """Issue 37: the only say was --modes N. At a fiftieth of the others' residues and SNR 20,
    the 61 Hz mode has no column the automatic choice takes; kept by hand (one pole of the
    diagram near it, stable at no order, starts it), the global fit gives it with intervals
    that hold the truth. A dropped mode stays out: the likelihood-ratio test added 33 Hz straight back."""
    from pipeline.modal.lscf import Picks

    recs, _ = h1_set(7, scale=[1.0, 1.0, 0.02], snr=20)
    fs = frf_set(recs)
    assert [round(m.fn_hz) for m in modal_analysis(fs).modes] == [30, 33]
    res = modal_analysis(fs, picks=Picks(keep_hz=(61.0,)))
    assert [round(m.fn_hz) for m in res.modes] == [30, 33, 61]
    assert all(_covers(m, fn, z) == (True, True) for m, (fn, z) in zip(res.modes, MODES))
    assert "kept by hand: 61.233 Hz (for 61; from the diagram's pole at order 40, stable at no " \
        "order)" in res.selection
    assert res.to_dict()["chosen_by_hand"] == {"keep_hz": [61.0], "drop_hz": [],
                                               "tolerance": 0.01}
    from pipeline import plots

    with plots.style():  # the diagram shows the choice
        fig = plots.modal(fs, res.to_dict())
    assert "kept by hand" in fig.axes[1].get_legend_handles_labels()[1]
    dropped = modal_analysis(fs, picks=Picks(drop_hz=(33.0,)))
    with plots.style():
        fig = plots.modal(fs, dropped.to_dict())
    assert "dropped by hand" in fig.axes[1].get_legend_handles_labels()[1]
    assert all(abs(m.fn_hz - 33) > 1 for m in dropped.modes)
    assert "dropped by hand: 33" in dropped.selection and dropped.misfit  # the fit says so
    with pytest.raises(InputError, match="both kept and dropped"):
        Picks(keep_hz=(33.0,), drop_hz=(33.1,))
    with pytest.raises(InputError, match="every mode of the band is dropped"):
        modal_analysis(fs, picks=Picks(drop_hz=(30.0, 33.0)), n_modes=2)


def test_a_column_kept_on_the_measured_beam_the_set_does_not_support_is_flagged(tmp_path):
    """pyuff's beam: a column near 901 Hz is stable in frequency over 10 orders, in frequency,
    damping and shape at 2 of 20, and left out. Kept, the global fit moves it to 949 Hz (zeta 0.05): the result
    says the set does not support a mode there. A choice that contradicts itself is refused
    by file."""
    beam = str(ROOT / "tests/data/real/pyuff/measurement.uff")
    got = subprocess.run([sys.executable, "-m", "pipeline", "modal", beam, "--band", "2",
                          "1000", "--keep", "901", "--json"], capture_output=True, text=True,
                         cwd=ROOT)
    assert got.returncode == 0, got.stderr
    out = json.loads(got.stdout)
    assert len(out["modes"]) == 7 and out["chosen_by_hand"]["keep_hz"] == [901.0]
    assert "kept by hand: 901.22 Hz (for 901; stable at 2/20 orders)" in \
        out["selection"]
    assert any(f.startswith("KEPT: the column kept near 901 Hz was fitted at") for f in
               out["flags"])
    bad = subprocess.run([sys.executable, "-m", "pipeline", "modal", beam, "--keep", "901",
                          "--drop", "901"], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and bad.stderr == f"error: {beam}: 901 Hz is both kept and dropped\n"


def mimo_set(seed: int, *, n_out: int = 6, refs=(2, 4), measured=None) -> tuple[list, list]:
    """A test with several references (the benchmark's modes and shapes): each response's H1
    estimate against each reference, 40 averages; `measured` maps a reference to the
    responses measured against it (default: all)."""
    rng = np.random.default_rng(seed)
    f = np.arange(20.0, 75.0, 0.1)
    w = 2 * np.pi * f
    true = shapes(n_out, len(MODES))
    out = []
    for j in refs:
        g = np.array([sum(s[o] * s[j] / ((2 * np.pi * fn) ** 2 - w ** 2 +
                                         2j * z * 2 * np.pi * fn * w)
                          for (fn, z), s in zip(MODES, true)) for o in range(n_out)])
        noise = np.abs(g).max() / 100.0
        for o in (measured or {}).get(j, range(n_out)):
            x = (rng.standard_normal((40, f.size)) + 1j * rng.standard_normal((40, f.size))) / 2 ** .5
            e = (rng.standard_normal((40, f.size)) + 1j * rng.standard_normal((40, f.size))) / 2 ** .5
            y = g[o] * x + noise * e
            sxy, sxx, syy = (np.sum(y * np.conj(x), 0), np.sum(np.abs(x) ** 2, 0),
                             np.sum(np.abs(y) ** 2, 0))
            out.append(FRFRecord(f, sxy / sxx, Channel(f"acc{o + 1}", "displacement", o + 1, 3),
                                 Channel(f"hammer{j + 1}", "force", j + 1, 3),
                                 coherence=np.abs(sxy) ** 2 / (sxx * syy), n_averages=40,
                                 source="mimo", dataset=len(out) + 1))
    return out, true


@pytest.mark.slow
def test_a_shape_is_combined_over_several_references():
    """Two references: each mode's shape is the rank-one fit of its residues against both,
    over every response, and its intervals (percentiles of the fit over draws of the residues)
    hold the truth: 30 draws, real and imaginary parts, at 90 % or more of the components."""
    hits = n = 0
    for seed in range(200, 230):
        recs, true = mimo_set(seed)
        res = modal_analysis(frf_set(recs))
        assert [round(m.fn_hz) for m in res.modes] == [30, 33, 61]
        for k, m in enumerate(res.modes):
            assert m.reference.startswith("combined over 2 references")
            v = _vector(m)
            assert len(v) == 6 and mac(v, true[k]) >= 0.999
            s = true[k] / true[k][int(np.argmax(np.abs(v)))]
            for c, t in zip(m.shape, s):
                if c.re_ci95 != (1.0, 1.0):
                    n += 2
                    hits += int(c.re_ci95[0] <= t.real <= c.re_ci95[1]) + \
                        int(c.im_ci95[0] <= t.imag <= c.im_ci95[1])
    assert hits >= 0.9 * n, (hits, n)


def test_references_with_partly_shared_responses_and_with_none():
    """A second reference that measured three responses only still adds to the shape of all
    six; references that share no response cannot be scaled against each other, and the one
    that excites the mode most gives the shape alone."""
    recs, true = mimo_set(5, measured={4: (0, 3, 5)})
    res = modal_analysis(frf_set(recs))
    assert all(m.reference.startswith("combined over 2") and len(m.shape) == 6 and
               mac(_vector(m), true[k]) >= 0.999 for k, m in enumerate(res.modes))
    recs, true = mimo_set(5, measured={2: (0, 1, 2), 4: (3, 4, 5)})
    res = modal_analysis(frf_set(recs))
    assert all(m.reference in ("hammer3", "hammer5") and len(m.shape) == 3 for m in res.modes)


def test_poly_reference_poles_of_an_exact_mimo_set():
    """pLSCF on nearly noise-free FRFs (SNR 1e6) of two references: the two modes 0.2 % apart (a tenth of their
    half-power bandwidths) are both poles of the diagram, f_n within 1e-6 and zeta within 1e-4
    of the truth, with residues over the 16 FRFs whose MAC with the true residues (shape times
    participation) is within 1e-4 of 1 (the rational model in z approximates the FRFs' partial
    fractions in s: 2e-5 at orders 8 to 20, the common-denominator LSCF's 2e-5 to 8e-5 at
    orders 12 to 20); a set of one reference, or a matrix with a hole, is not a grid."""
    from pipeline.modal import plscf

    case = SetCase("exact", ((30.0, 0.010), (30.06, 0.010)), 8, 1e6, f_lo_hz=25.0,
                   f_hi_hz=36.0, step_hz=0.01, refs=(1, 6))
    recs = h1_records(case, 1)
    fs = frf_set(recs)
    g = plscf.grid(fs)
    assert g.n_i == 2 and not g.transposed and g.rows[3, 1] == 11
    top = plscf.poles(fs, 12, g)[-1]
    assert top[0].order == 12
    true = shapes(8, 2)
    for (fn, zeta), s in zip(case.modes, true):
        p = min(top, key=lambda p: abs(p.fn_hz - fn))
        assert p.fn_hz == pytest.approx(fn, rel=1e-6) and p.zeta == pytest.approx(zeta, rel=1e-4)
        assert p.code == "s" and mac(p.shape, np.concatenate([s * s[1], s * s[6]])) > 1 - 1e-4
    assert plscf.grid(frf_set(recs[:8])) is None          # one reference
    assert plscf.grid(frf_set(recs[:-1])) is None         # response 8 lacks reference 2


def test_a_common_denominator_that_runs_two_poles_together_answers(monkeypatch):
    """The same sets through the common-denominator LSCF (the grid withheld): one mode between
    the two, as the poly-reference test's docstring says, and no traceback where the global fit
    ran two poles together (these draws raised numpy's LinAlgError from a singular Gram matrix,
    in the batched residue solve and in the covariance)."""
    from pipeline.bench.modal import CASES
    from pipeline.modal import analysis

    monkeypatch.setattr(analysis.plscf, "grid", lambda fs: None)
    case = next(c for c in CASES if c.name == "16frf-2ref-pair-0.2pct")
    for seed in (5002, 5027):
        res = modal_analysis(frf_set(h1_records(case, seed)))
        assert len(res.modes) == 1 and "poly-reference" not in res.selection


@pytest.mark.slow
def test_two_references_separate_modes_one_reference_cannot():
    """Two modes 0.2 % apart, real shapes, SNR 100, two references (the bench's case): the
    common denominator finds one mode between them in every draw (60 of 60 in a trial), the
    poly-reference diagram both, with intervals holding the truth: 30 draws, f_n and zeta of
    both modes, 120 intervals, at least 105 hold it (95 % intervals miss 6 on average; 15 or
    more misses happen by chance once in 1,000)."""
    from pipeline.bench.modal import CASES

    case = next(c for c in CASES if c.name == "16frf-2ref-pair-0.2pct")
    held = 0
    for seed in range(30):
        res = modal_analysis(frf_set(h1_records(case, 700 + seed)))
        assert len(res.modes) == 2 and "poly-reference LSCF over the 2 references" in \
            res.selection
        for m, (fn, zeta) in zip(res.modes, case.modes):
            held += sum(_covers(m, fn, zeta))
    assert held >= 105, held


def test_a_roving_hammer_set_gives_its_shapes_over_the_excitation_points():
    """One accelerometer, the hammer at six points: by reciprocity the FRF from the hammer at j
    to the accelerometer is that from j's accelerometer to a hammer there, so the shapes are
    over the six excitation points (over the one response each would be a single value, and
    every MAC 1)."""
    recs, true = mimo_set(9, refs=range(6), measured={j: (2,) for j in range(6)})
    res = modal_analysis(frf_set(recs))
    assert "roving hammer" in res.selection and "reciprocity" in res.selection
    assert res.n_references == 6  # the hammer's points, as measured (not the one response)
    assert [round(m.fn_hz) for m in res.modes] == [30, 33, 61]
    for k, m in enumerate(res.modes):
        assert [c.node for c in m.shape] == [1, 2, 3, 4, 5, 6]
        assert mac(_vector(m), true[k]) >= 0.999
    assert res.mac[0, 2] < 0.9
    # its figure says what the shapes are over (issue 35: labelled "response node")
    from pipeline import plots

    assert res.shape_over == "excitation"
    with plots.style():
        fig = plots.modal(frf_set(recs), res.to_dict())
    assert "excitation node" in [ax.get_xlabel() for ax in fig.axes]


def test_a_pole_at_the_bands_edge_is_left_out_not_reported():
    """The band starting at the 30 Hz mode: its peak and lower flank lie outside the lines, so
    its poles are left out by name (a free-free test's rigid-body mode below the first line
    looks the same) and the modes the band resolves are reported."""
    recs, _ = h1_set(3)
    res = modal_analysis(frf_set(recs), (30.0, 75.0))
    assert [round(m.fn_hz) for m in res.modes] == [33, 61]
    assert "left out: within 2 lines of the band's ends" in res.selection


def test_a_candidate_the_fit_damps_beyond_any_mode_is_not_added():
    """A draw of the bench's leak case (the 61 Hz mode above a 20-55 Hz band): a cluster of
    noise poles at the band's lower edge, tried as a missed mode, was moved by the global fit to
    25 Hz with zeta = 1.0 (a pole shaping the leak's background) and reported as a third mode.
    A fitted pole damped beyond the diagram's bound is refused, and the two modes remain."""
    from pipeline.modal.globalfit import fit_set
    from pipeline.modal.lscf import MAX_ZETA

    case = SetCase("leak", ((30.0, 0.01), (33.0, 0.012), (61.0, 0.008)), 8, 100.0,
                   f_lo_hz=20.0, f_hi_hz=55.0, step_hz=0.1, refs=(2,))
    res = modal_analysis(frf_set(h1_records(case, 1643853546)))
    assert [round(m.fn_hz) for m in res.modes] == [30, 33]
    assert all(m.zeta < MAX_ZETA for m in res.modes)
    # the refusal itself: the edge cluster's pole (20.2168 Hz, zeta 0.00162), started beside
    # the two modes, goes to zeta = 1
    fs = frf_set(h1_records(case, 1643853546))
    lam = np.array([complex(-z * 2 * np.pi * f, 2 * np.pi * f * np.sqrt(1 - z ** 2))
                    for f, z in ((20.2168, 0.00162), (30.0, 0.01), (33.0, 0.012))])
    with pytest.raises(InputError, match=r"damping ratio of .* beyond 0\.2"):
        fit_set(fs, lam)


def test_a_close_complex_pair_is_separated_with_intervals_that_cover():
    """The bench's close complex pair (two modes 0.6 % apart, a third of their half-power
    bandwidths, shapes of MPC 0.27 and 0.36, six responses at SNR 50): the diagram splits the
    orders between the two columns, so none held the 40 % the choice asks and the band was
    refused in 36 of 40 draws; in the other 4 the second column, 0.6 % from the first, was never
    tried (candidates within 1 % of a mode were skipped) and the pair was fitted as one mode
    between the two, with lack of fit. Now the steadiest column starts the fit and the
    likelihood-ratio test adds the other: over 60 draws both are found in every one, their
    shapes as complex as the truth's, and fn and zeta cover (at least 88 % of 120 per
    parameter; the bench's 500 draws: 94-97 %)."""
    case = SetCase("pair", ((30.0, 0.010), (30.18, 0.012)), 6, 50.0, f_lo_hz=25.0,
                   f_hi_hz=36.0, step_hz=0.01, phase=2.5)
    truth = shapes(case.n_out, 2, case.phase)
    hits = {"fn": [], "zeta": []}
    for seed in range(60):
        res = modal_analysis(frf_set(h1_records(case, 1000 + seed)))
        assert len(res.modes) == 2, res.selection
        for m, (fn, zeta), true in zip(res.modes, case.modes, truth):
            f_ok, z_ok = _covers(m, fn, zeta)
            hits["fn"].append(f_ok)
            hits["zeta"].append(z_ok)
            assert abs(m.mpc - mpc(true)) < 0.05
        if seed == 0:
            assert "added by the likelihood-ratio test" in res.selection
    assert min(np.mean(v) for v in hits.values()) >= 0.88


def test_a_pair_the_diagram_holds_as_one_column_is_split_where_the_residuals_say():
    """Two complex pairs 0.6 % apart (MPC 0.65 / 0.70 and 0.28 / 0.35): the diagram holds the
    second pair as one column (40.0 Hz, 17 orders of 20), and the fit of it showed lack of fit
    (lag-1 0.83, intervals x3.3) while the residuals' peak, 0.6 % from that column, was never
    tried (within 1 % of a column). A candidate is that column again only within two lines or
    a quarter of its half-power half-bandwidth now: the likelihood-ratio test adds 40.24 Hz,
    and the four modes come out within 3.5 standard errors of the truth."""
    case = SetCase("pairs", ((30.0, 0.010), (30.18, 0.012), (40.0, 0.010), (40.24, 0.012)), 8,
                   100.0, f_lo_hz=26.0, f_hi_hz=44.0, step_hz=0.01, phase=1.5)
    for seed in (100, 101):
        res = modal_analysis(frf_set(h1_records(case, seed)))
        assert len(res.modes) == 4, res.selection
        assert "40.2" in res.selection.split("added by the likelihood-ratio test")[1]
        for m, (fn, zeta) in zip(res.modes, case.modes):
            assert _close(m, fn, zeta), (m.fn_hz, m.zeta, fn, zeta)
        assert not res.misfit


def test_a_strong_mode_beyond_the_band_is_fitted_as_a_pole_there():
    """A weak mode (a twentieth of the strength) at 30 Hz in a 25-42 Hz band, a strong one at 46
    Hz beyond its lines: with the strong mode's tail as leak terms (a power series), the weak
    mode's zeta was 2.5 standard errors biased and covered 38 % over the bench's 500 draws, its
    shapes 72 %. The tail is now a pole beyond the lines where the likelihood-ratio test keeps
    it (fitted at the strong mode's frequency, listed in the JSON, not among the modes): over
    40 draws the weak mode's f_n and zeta cover (at least 34 of 40 each: at 95 %, fewer happen
    in 1.4 % of runs; the bench: 96.4 / 95.6 %). Where the fit of the chosen columns fails (a
    column at the band's low end that the fit ran off with, in draw 2031 as in 3.4 % of the
    bench's draws, which refused the band) that column is left out, by name, and the band
    answered."""
    case = SetCase("beyond", ((30.0, 0.010), (46.0, 0.010)), 8, 100.0, f_lo_hz=25.0,
                   f_hi_hz=42.0, step_hz=0.01, scale=(0.05, 1.0))
    hits = np.zeros(2)
    for seed in range(40):
        res = modal_analysis(frf_set(h1_records(case, 2000 + seed)))
        [m] = res.modes
        hits += _covers(m, 30.0, 0.010)
        [beyond] = res.to_dict()["poles_beyond_band"]
        assert beyond["fn_hz"] == pytest.approx(46.0, rel=1e-3)
        assert "fitted as a pole beyond its lines at" in res.selection
        assert ("Hz left out: the global fit of every chosen column failed with it (the fitted "
                "pole" in res.selection) == (seed == 31)
    assert hits.min() >= 34, hits


def test_the_evidence_names_where_the_fit_put_a_mode_its_column_did_not_say():
    """The selection's text named the column a mode started from (4.61 Hz in a trial) while the
    global fit returned it at 8.0 Hz: a mode fitted beyond the diagram's frequency stability
    (1 %) of its column is named with both; one within it is not."""
    from types import SimpleNamespace

    from pipeline.modal import lscf
    from pipeline.modal.analysis import _moved

    def column(fn):
        return lscf.Cluster(fn, 0.01, 5, (2, 4, 6, 8, 10), lscf.Pole(2, fn, 0.01, "s",
                                                                      np.ones(1)))

    lam = np.array([complex(-0.01 * 2 * np.pi * f, 2 * np.pi * f) for f in (8.0, 20.05)])
    text = _moved([column(4.61), column(20.0)], SimpleNamespace(lam=lam))
    assert "the column at 4.61 Hz at 8" in text and "20 Hz" not in text
    assert _moved([column(8.0)], SimpleNamespace(lam=lam[:1])) == ""


def test_an_accelerance_set_is_read_as_receptance():
    recs, _ = h1_set(3, response="acceleration")
    fs = frf_set(recs)
    assert fs.order == 2 and fs.form == "accelerance"
    res = modal_analysis(fs)
    assert all(_close(m, fn, z) for m, (fn, z) in zip(res.modes, MODES))


def test_a_mode_left_out_is_lack_of_fit_and_widens_the_intervals():
    recs, _ = h1_set(4)
    res = modal_analysis(frf_set(recs), n_modes=2)  # told two: the third is not added
    assert len(res.modes) == 2 and {round(m.fn_hz) for m in res.modes} < {30, 33, 61}
    assert res.misfit.startswith("lack of fit") and "widened" in res.misfit


def test_a_band_without_modes_is_refused():
    recs, _ = h1_set(5)
    with pytest.raises(InputError, match="no pole is stable|cluster"):
        modal_analysis(frf_set(recs), (40.0, 55.0))


@pytest.mark.parametrize("change, match", [
    ("units", "mixed units"), ("grid", "different frequency lines"), ("single", "at least 2 FRFs"),
    ("duplicate", "same response over the same reference")])
def test_a_bad_set_is_refused_by_name(change, match):
    recs, _ = h1_set(6, n_out=4)
    if change == "units":
        r = recs[1]
        recs[1] = FRFRecord(r.freq_hz, r.h, Channel("v", "velocity", 2, 3), r.reference,
                            r.coherence, r.n_averages, "synthetic", 2)
    elif change == "grid":
        r = recs[2]
        recs[2] = FRFRecord(r.freq_hz[:-1], r.h[:-1], r.response, r.reference, r.coherence[:-1],
                            r.n_averages, "synthetic", 3)
    elif change == "single":
        recs = recs[:1]
    else:
        recs[3] = recs[0]
    with pytest.raises(InputError, match=match):
        frf_set(recs)


def test_a_frf_without_coherence_gets_its_noise_from_its_scatter():
    recs, _ = h1_set(8, n_out=5)
    r = recs[4]
    recs[4] = FRFRecord(r.freq_hz, r.h, r.response, r.reference, source="synthetic", dataset=5)
    fs = frf_set(recs)
    assert "scatter" in fs.noise[4] and "coherence" in fs.noise[0]
    res = modal_analysis(fs)
    assert all(_close(m, fn, z) for m, (fn, z) in zip(res.modes, MODES))


def test_shape_complexity_measures():
    real = np.array([1.0, -0.5, 0.25])
    assert mpc(real) == pytest.approx(1.0) and mpd_deg(real) == pytest.approx(0.0, abs=1e-9)
    assert mpc(real * np.exp(0.7j)) == pytest.approx(1.0)  # a rotated real mode is still real
    rotating = np.exp(1j * np.array([0.0, np.pi / 2, np.pi, 3 * np.pi / 2]))
    assert mpc(rotating) == pytest.approx(0.0, abs=1e-12) and mpd_deg(rotating) > 40
    assert mac(real, 2j * real) == pytest.approx(1.0)
    assert mac(np.array([1.0, 0.0]), np.array([0.0, 1.0])) == 0.0


@pytest.fixture(scope="module")
def set_file(tmp_path_factory):
    """The set as one UFF file of FRFs and coherences, as an analyzer exports it."""
    recs, _ = h1_set(9, n_out=6)
    path = tmp_path_factory.mktemp("modal") / "roving.uff"
    datasets = []
    for r in recs:
        datasets += uffwrite.frf_datasets(r.freq_hz, r.h, r.coherence, response=r.response,
                                     reference=r.reference,
                                     settings={"averages": str(r.n_averages)})
    uffwrite.write(path, datasets)
    return path


def _run(*args):
    return subprocess.run([sys.executable, "-m", "pipeline", "modal", *args],
                          capture_output=True, text=True, cwd=ROOT)


@pytest.mark.slow
def test_the_command_line_reads_a_uff_set_and_prints_json(set_file, tmp_path):
    fs = read_set([str(set_file)])
    assert fs.n_frf == 6 and fs.responses[0].node == 1 and fs.references[0].node == 3
    res = _run(str(set_file), "--json", "--plot", str(tmp_path / "modal.png"), "--uff",
               str(tmp_path / "modes.uff"), "--plot-synthesized", str(tmp_path / "fit.svg"))
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    # UFF 55 (one per mode, the shape in the DOF of its direction) and 58 (synthesized FRFs),
    # read back by pyuff as another tool would
    import pyuff

    written = pyuff.UFF(str(tmp_path / "modes.uff"))
    assert list(written.get_set_types()) == [55] * 3 + [58] * 6
    first = written.read_sets(0)
    assert first["analysis_type"] == 3 and list(first["node_nums"]) == [1, 2, 3, 4, 5, 6]
    assert np.allclose(first["r3"], [c["re"] + 1j * c["im"] for c in out["modes"][0]["shape"]],
                       rtol=1e-5, atol=1e-9) and not np.any(first["r1"])
    assert abs(first["eig"]) / (2 * np.pi) == pytest.approx(out["modes"][0]["fn_hz"], rel=1e-5)
    synth = written.read_sets(3)
    assert synth["func_type"] == 4 and synth["rsp_node"] == 1 and synth["rsp_dir"] == 3
    assert out["n_frf"] == 6 and len(out["mac"]) == len(out["modes"]) == 3
    m = out["modes"][0]
    assert {"fn_hz", "zeta", "zeta_ci95", "fn_ci95_hz", "shape", "mpc", "mpd_deg"} <= set(m)
    assert {"node", "dir", "re", "im", "re_ci95", "im_ci95"} <= set(m["shape"][0])
    assert [s["node"] for s in m["shape"]] == [1, 2, 3, 4, 5, 6]
    assert out["stabilization"] and (tmp_path / "modal.png").read_bytes().startswith(b"\x89PNG")
    assert (tmp_path / "fit.svg").read_text().count("synthesized") >= 1 and out["model"]["theta"]
    text = _run(str(set_file), "--modes", "2")
    assert text.returncode == 0 and "mode 2: fn = " in text.stdout
    assert "mode 3" not in text.stdout and "FLAG lack of fit" in text.stdout


def test_the_json_model_gives_back_the_synthesized_frfs_and_draws_them_over_the_measured():
    """The result's ``model`` (poles, residual terms, each FRF's parameters) evaluated again
    gives the analysis's synthesized FRFs, in the records' form (accelerance, the roving
    test); a window-corrected set keeps the model fitted to its lines. The figure draws every
    FRF and refuses a result without a model."""
    from pipeline import plots
    from pipeline.modal.globalfit import SetModel

    fs = read_set([str(ROOT / "raw/6.3/roving_mode4.uff")]).band(34.0, 40.0)
    res = modal_analysis(fs)
    d = json.loads(json.dumps(res.to_dict()))
    model = SetModel.from_dict(d["model"])
    got = model.synthesize(fs.freq_hz)
    assert got.shape == res.synthesized.shape == fs.g.shape and model.order == fs.order == 2
    assert np.max(np.abs(got - res.synthesized)) <= 1e-12 * np.max(np.abs(res.synthesized))
    measured = fs.g * (2j * np.pi * fs.freq_hz) ** fs.order
    assert np.median(np.abs(measured - got) / np.abs(measured)) < 0.01  # a model that fits
    fig = plots.synthesized(fs, d)
    assert len([ax for ax in fig.axes if ax.get_visible()]) == fs.n_frf
    with pytest.raises(InputError, match="no model"):
        plots.synthesized(fs, {k: v for k, v in d.items() if k != "model"})
    from pipeline.bench.chain import MODAL_BAND_HZ, windowed_set

    windowed = modal_analysis(frf_set(list(windowed_set(10, 0).frfs)), MODAL_BAND_HZ)
    assert windowed.window == "hann"  # its poles corrected, its model the fitted one
    again = SetModel.from_dict(windowed.to_dict()["model"]).synthesize(windowed.freq_hz)
    assert np.allclose(again, windowed.synthesized, rtol=0, atol=1e-12 * np.abs(again).max())


@pytest.mark.slow
def test_the_command_line_refuses_a_file_without_frfs():
    res = _run(str(ROOT / "raw/5.2/mode1_uncontrolled_decay.uff"))
    assert res.returncode == 2
    assert res.stderr.startswith("error: ") and "holds no FRF" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_a_users_campaign_reduces_an_frf_set_into_its_report(tmp_path):
    """A manifest of one FRF set (kind frf-set, method modal, no thesis table): the campaign
    reduces it, results.csv holds a row per mode, and the generic report draws the set's
    figure."""
    import csv as csv_module
    import shutil

    campaign = tmp_path / "rig"
    campaign.mkdir()
    shutil.copy(ROOT / "raw/6.3/roving_mode4.uff", campaign / "roving.uff")
    (campaign / "experiments.toml").write_text(
        '[campaign]\ntitle = "A roving test of my own"\n\n[[experiment]]\nid = "roving"\n'
        'title = "Roving accelerometer, 34-40 Hz"\n\n[[experiment.recording]]\n'
        'condition = "bare"\nkind = "frf-set"\nfile = "roving.uff"\nmethod = "modal"\n'
        'band_hz = [34.0, 40.0]\n')
    res = subprocess.run([sys.executable, "-m", "pipeline", "reduce", str(campaign), "--build",
                          str(tmp_path / "build"), "--reports", str(tmp_path / "reports"),
                          "--jobs", "1"], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    rows = list(csv_module.DictReader((tmp_path / "reports/results.csv").read_text().splitlines()))
    assert [(r["method"], r["mode"]) for r in rows] == [("modal", "1")]
    assert abs(float(rows[0]["fn_hz"]) - 36.91) < 0.01
    md = (tmp_path / "reports/report.md").read_text()
    assert "figures/rec_roving_bare_frf_set.svg" in md and "stabilization diagram" in md
    assert (tmp_path / "reports/figures/rec_roving_bare_frf_set.svg").is_file()


def test_the_fit_from_a_subsets_step_reaches_the_optimum_of_the_fit_from_the_diagram(
        monkeypatch):
    """Sets of 2 x PREFIT_FRFS FRFs or more start the global fit from one step of it on every
    k-th FRF; the fit then goes on to its own optimum, the one it reaches from the diagram's
    poles (within its convergence tolerance: far below one standard error)."""
    from pipeline.modal import globalfit, lscf

    recs, _ = h1_set(4, n_out=2 * globalfit.PREFIT_FRFS + 3)
    fs = frf_set(recs)
    clusters, _, _ = lscf.select(lscf.poles(fs, 40), None, lscf.resolved(fs.freq_hz))
    lam0 = np.array([c.start.lam for c in clusters])
    moved = globalfit._prefit(fs, lam0, 2 * np.pi * fs.freq_hz, (), globalfit.line_weights(fs),
                              1e-3)
    assert not np.array_equal(moved, lam0)          # the step was taken
    assert np.all(np.abs(np.abs(moved) / np.abs(lam0) - 1) <= lscf.STABLE_FREQ)
    fast = globalfit.fit_set(fs, lam0)
    monkeypatch.setattr(globalfit, "PREFIT_FRFS", 10 ** 6)   # no subset: the diagram's poles
    slow = globalfit.fit_set(fs, lam0)
    se = np.sqrt(np.diag(slow.lam_cov))
    diff = np.column_stack([fast.lam.real - slow.lam.real, fast.lam.imag - slow.lam.imag])
    assert np.all(np.abs(diff.ravel()) <= 0.05 * se)
    assert abs(fast.cost - slow.cost) <= 1e-7 * slow.cost


def test_a_pole_the_subsets_step_moves_beyond_the_diagrams_tolerance_keeps_its_start(
        monkeypatch):
    from pipeline.modal import globalfit

    recs, _ = h1_set(5, n_out=2 * globalfit.PREFIT_FRFS)
    fs = frf_set(recs)
    lam0 = np.array([complex(-1.9, 2 * np.pi * 30), complex(-2.5, 2 * np.pi * 33)])
    shifted = lam0 * np.array([1.05, 1.001])        # the first 5 % away, the second 0.1 %
    monkeypatch.setattr(globalfit, "_step", lambda fit, lam, mu: shifted)
    out = globalfit._prefit(fs, lam0, 2 * np.pi * fs.freq_hz, (), globalfit.line_weights(fs),
                            1e-3)
    assert out[0] == lam0[0] and out[1] == shifted[1]
    monkeypatch.setattr(globalfit, "_step", lambda fit, lam, mu: np.array(
        [complex(1.0, lam0[0].imag), lam0[1]]))     # an unstable pole keeps its start too
    out = globalfit._prefit(fs, lam0, 2 * np.pi * fs.freq_hz, (), globalfit.line_weights(fs),
                            1e-3)
    assert out[0] == lam0[0]


def test_the_sets_rows_keep_their_channels_and_sources():
    recs, _ = h1_set(6, n_out=6)
    fs = frf_set(recs)
    part = fs.rows(slice(1, None, 2))
    assert part.n_frf == 3 and np.array_equal(part.g, fs.g[1::2])
    assert np.array_equal(part.sigma, fs.sigma[1::2])
    assert part.responses == fs.responses[1::2] and part.sources == fs.sources[1::2]
    assert part.references == fs.references[1::2] and part.noise == fs.noise[1::2]


def test_the_pairs_products_are_the_products_of_their_columns():
    """The residual terms' columns come in pairs [t, j t]: the fit forms their weighted
    products from half as many real products, which must equal the columns' own."""
    from pipeline.modal.globalfit import _re_cross, _re_cross_pairs

    rng = np.random.default_rng(5)
    w2 = rng.uniform(0.5, 2.0, (7, 50))
    t = rng.normal(size=(50, 3)) + 1j * rng.normal(size=(50, 3))
    s = rng.normal(size=(50, 4)) + 1j * rng.normal(size=(50, 4))

    def pairs(x):
        out = np.empty((x.shape[0], 2 * x.shape[1]), complex)
        out[:, 0::2], out[:, 1::2] = x, 1j * x
        return out

    np.testing.assert_allclose(_re_cross_pairs(w2, t, s), _re_cross(w2, pairs(t), pairs(s)),
                               rtol=1e-13, atol=1e-13 * 50)
    np.testing.assert_allclose(_re_cross_pairs(w2, t), _re_cross(w2, pairs(t)),
                               rtol=1e-13, atol=1e-13 * 50)


def test_the_diagrams_medians_roots_and_codes_are_those_of_the_plain_computations():
    """The diagram's row medians, polynomial roots and stability codes, written for speed,
    give exactly what np.median, np.roots and a pole-by-pole comparison give."""
    from pipeline.modal import lscf
    from pipeline.modal.shapes import mac as mac_of
    rng = np.random.default_rng(8)
    for shape in [(5, 1001), (4, 1000), (1, 9), (3, 8)]:
        x = rng.lognormal(size=shape)
        assert np.array_equal(lscf._row_medians(x), np.median(x, axis=1))
    for n in (2, 7, 20, 40):
        a = np.append(rng.normal(size=n), 1.0)
        assert np.array_equal(lscf._roots(a), np.roots(a[::-1]))
    a = np.array([0.0, 0.5, -1.0, 1.0])                       # a root at 0: np.roots's own
    assert np.array_equal(lscf._roots(a), np.roots(a[::-1]))
    f_before = np.array([10.0, 20.0, 20.25, 40.0])
    z_before = np.array([0.01, 0.02, 0.03, 0.05])
    s_before = rng.normal(size=(6, 4)) + 1j * rng.normal(size=(6, 4))
    fn = np.array([10.05, 20.125, 20.49, 30.0, 40.2, 10.02])
    zeta = np.array([0.0105, 0.02, 0.03, 0.01, 0.0501, 0.02])
    shapes_now = s_before[:, [0, 1, 2, 3, 3, 0]] + 0.05 * rng.normal(size=(6, 6))
    shapes_now[:, 1] = s_before[:, 1]    # 20.125: a tie of 20 and 20.25, to the lower: "s"
    codes = lscf._stability(fn, zeta, shapes_now, (f_before, z_before, s_before))
    expected = []
    for i in range(fn.size):
        q = min(range(f_before.size), key=lambda j: (abs(f_before[j] - fn[i]), f_before[j]))
        code = "o"
        if abs(f_before[q] - fn[i]) <= lscf.STABLE_FREQ * fn[i]:
            code = "f"
            if abs(z_before[q] - zeta[i]) <= lscf.STABLE_ZETA * zeta[i]:
                code = "d"
                if mac_of(s_before[:, q], shapes_now[:, i]) >= lscf.STABLE_MAC:
                    code = "s"
        expected.append(code)
    assert codes == expected and codes[1] == "s" and "o" in codes and "f" in codes
    assert lscf._stability(fn, zeta, shapes_now, None) == ["o"] * fn.size


def _csv_set(folder, with_points: bool) -> tuple[list, np.ndarray]:
    """A roving-accelerometer test kept as one CSV per point (two modes, three points)."""
    f = np.arange(1.0, 100.0, 0.25)
    w = 2 * np.pi * f
    true = np.array([[1.0, 0.6, -0.4], [1.0, -0.8, 0.9]])
    rng = np.random.default_rng(5)
    paths = []
    for k in range(3):
        h = -w ** 2 * sum(true[m, k] / ((2 * np.pi * fn) ** 2 - w ** 2 + 2j * z * 2 * np.pi * fn * w)
                          for m, (fn, z) in enumerate(((20.0, 0.02), (55.0, 0.015))))
        h = h * (1 + 0.003 * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)))
        head = "# response_unit: m/s^2\n# reference_unit: N\n"
        if with_points:
            head += (f"# response_node: {k + 1}\n# response_direction: +Z\n"
                     "# reference_node: 1\n# reference_direction: -z\n")
        path = folder / f"point{k + 1}.csv"
        path.write_text(head + "freq_hz,re,im\n" + "".join(
            f"{a:.6f},{z.real:.9g},{z.imag:.9g}\n" for a, z in zip(f, h)))
        paths.append(path)
    return paths, true


def test_a_roving_test_kept_as_csvs_names_its_points_in_their_headers(tmp_path):
    """Issue 35: `modal` refused CSV sets ("the same response over the same reference"), as a
    CSV could not name its node and direction; now '# response_node' / '# response_direction'
    lines do, and the shapes are over those points."""
    paths, true = _csv_set(tmp_path, with_points=False)
    with pytest.raises(InputError, match="a CSV names its points with '# response_node: 3'"):
        read_set(paths)
    paths, true = _csv_set(tmp_path, with_points=True)
    fs = read_set(paths)
    assert [(c.node, c.direction) for c in fs.responses] == [(1, 3), (2, 3), (3, 3)]
    assert {(c.node, c.direction) for c in fs.references} == {(1, -3)}
    res = modal_analysis(fs, (5.0, 90.0), n_modes=2)
    for m, shape in zip(res.modes, true):
        assert [c.node for c in m.shape] == [1, 2, 3]
        assert mac(np.array([c.re + 1j * c.im for c in m.shape]), shape) > 0.999


def test_a_csv_set_is_drawn_on_a_node_table_with_lines_named_on_the_command_line(tmp_path):
    """Issue 37 (lines named apart from a UFF file): a roving test kept as CSVs has no UFF
    geometry; `--geometry nodes.csv` gives its nodes (in mm, read as metres) and
    `--trace-lines 1-2-3` the lines, which the JSON, the UFF (2411, 82), the animation and
    each mode's figure carry;
    a node the table lacks, lines without nodes and a bad chain are refused in one line."""
    import pyuff

    paths, _ = _csv_set(tmp_path, with_points=True)
    nodes = tmp_path / "nodes.csv"
    nodes.write_text("node,x [mm],y [mm]\n1,0,0\n2,250,0\n3,500,40\n")
    files = [str(p) for p in paths]
    res = _run(*files, "--band", "5", "90", "--modes", "2", "--geometry", str(nodes),
               "--trace-lines", "1-2-3", "--json", "--uff", str(tmp_path / "modes.uff"),
               "--animate", str(tmp_path / "moving.svg"), "--plot-modes", str(tmp_path / "m.svg"))
    assert res.returncode == 0, res.stderr
    # --plot-modes: one figure per mode (m_1.svg, m_2.svg)
    assert sorted(p.name for p in tmp_path.glob("m_*.svg")) == ["m_1.svg", "m_2.svg"]
    assert (tmp_path / "m_2.svg").read_bytes().startswith(b"<?xml")
    g = json.loads(res.stdout)["geometry"]
    assert g["length_unit"] == "m" and g["lines"] == [[1, 2], [2, 3]]
    assert [(n["node"], n["x"], n["y"], n["z"]) for n in g["nodes"]] == [
        (1, 0.0, 0.0, 0.0), (2, 0.25, 0.0, 0.0), (3, 0.5, 0.04, 0.0)]
    back = pyuff.UFF(str(tmp_path / "modes.uff")).read_sets()
    (trace,) = [d for d in back if d["type"] == 82]
    assert list(np.asarray(trace["nodes"], dtype=int)) == [1, 2, 3]
    assert (tmp_path / "moving.svg").read_text().count("<animate") > 0
    for args, message in (
            (["--geometry", str(nodes), "--trace-lines", "1-2-7"],
             f"error: {nodes}: trace line 1 names node(s) 7, which the geometry ({nodes}) does "
             "not define"),
            (["--trace-lines", "1-2"], f"error: {', '.join(files)}: trace lines are named, but "
             "no file gives the nodes they join"),
            (["--geometry", str(paths[0])], f"error: {paths[0]}: its header 'freq_hz,re,im' "
             "lacks node and x; expected node,x,y,z"),
            (["--geometry", str(tmp_path / "moving.svg")], f"error: {tmp_path / 'moving.svg'}: "
             "a geometry is read from a UFF file")):
        res = _run(*files, "--modes", "2", *args)
        assert res.returncode == 2 and res.stderr.startswith(message), res.stderr
        assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr
    res = _run(*files, "--trace-lines", "1-x")
    assert res.returncode == 2 and "is not a chain of two or more node numbers" in res.stderr


def test_an_ingested_csv_keeps_its_points(tmp_path):
    """The canonical CSV of `ingest` writes the nodes and directions a UFF states, and reads
    them back."""
    from pipeline.io import csv as csv_format
    from pipeline.io import read_frf

    rec = read_frf(ROOT / "raw/5.2/mode2_uncontrolled.uff")
    path = tmp_path / "ingested.csv"
    path.write_text(csv_format.format_frf(rec))
    back = read_frf(path)
    assert (back.response.node, back.response.direction) == (rec.response.node,
                                                             rec.response.direction)
    assert (back.reference.node, back.reference.direction) == (rec.reference.node,
                                                               rec.reference.direction)


def test_residues_on_nearly_collinear_columns_are_the_least_squares_ones():
    """Upper residual terms of powers 4, 6 and 8 over a narrow band (as Table 6-3's mode 4 takes)
    make the columns nearly collinear: their scaled Gram matrix's condition passes
    GRAM_COND_MAX, where the normal equations keep few digits. The residues are then the
    least-squares solution on the weighted lines, as a QR solve of them gives, and the
    weighted residual is no larger than that solution's."""
    from pipeline.modal import globalfit

    recs, _ = h1_set(5, n_out=4)
    fs = frf_set(recs).band(29.0, 31.5)
    w = 2 * np.pi * fs.freq_hz
    lam = np.array([complex(-1.9, 2 * np.pi * 30)])
    terms = (("upper", 4), ("upper", 6), ("upper", 8))
    cols, _ = globalfit._basis(w, lam, terms)
    sw = 1.0 / fs.sigma
    ill = 0
    proj = globalfit.project(fs, lam, w, terms)
    for f in range(fs.n_frf):
        a = cols * sw[f][:, None]
        scaled = a / np.linalg.norm(np.vstack([a.real, a.imag]), axis=0)
        ill += np.linalg.cond(np.vstack([scaled.real, scaled.imag])) ** 2 > globalfit.GRAM_COND_MAX
        q, r = np.linalg.qr(np.vstack([a.real, a.imag]))
        b = np.concatenate([(fs.g[f] * sw[f]).real, (fs.g[f] * sw[f]).imag])
        ref = np.linalg.solve(r, q.T @ b)
        best = np.linalg.norm(b - np.vstack([a.real, a.imag]) @ ref)
        got = np.linalg.norm(proj.resid[f])
        assert got <= best * (1 + 1e-9), (got, best)
    assert ill == fs.n_frf  # the case the fallback is for


def test_windowed_sets_raise_no_false_lack_of_fit_and_find_no_spurious_mode():
    """`pipeline frf`'s H1 of a two-mode structure at four responses (Hann, 50 %, 30 segments,
    10 lines per half-power band: the lines' errors correlate 4/9 at lag 1). The fit tests
    whiteness 3 lines apart, and its covariances and likelihood-ratio tests carry the
    correlation's variance factor; tested lag-1 with independent lines' thresholds, every set
    reported lack of fit and about half of them gained a spurious mode or leak terms."""
    from pipeline.bench.chain import MODAL_BAND_HZ, MODAL_MODES, windowed_set

    for seed in range(4):
        res = modal_analysis(frf_set(list(windowed_set(10, seed).frfs)), MODAL_BAND_HZ)
        assert res.misfit == "" and "x1.94, whiteness tested 3 lines apart" in res.noise
        assert "leak" not in res.selection and "added by" not in res.selection
        assert [round(m.fn_hz) for m in res.modes] == [round(fn) for fn, _ in MODAL_MODES]
        # the settings give segment, overlap and averages: the intervals are the scatter of
        # 24 sets simulated through the chain, of the scale the chain bench measures (the
        # first mode's zeta scatters 0.24 % of zeta over 200 such sets)
        c = res.window_bias[0]
        assert res.window == "hann" and c.zeta_half is not None
        assert 0.5 < c.zeta_half / 1.96 / (0.0024 * MODAL_MODES[0][1]) < 2.0


def _expected_h1_set(window: str | None) -> list[FRFRecord]:
    """The expectation of a Hann H1 of two modes (20 Hz, zeta 0.02; 31 Hz, 0.015) at four
    responses, 10 lines per the first mode's half-power band, and its settings (the window,
    or none): the true accelerances smoothed by the window's kernel, no noise."""
    from pipeline.damping.chain import Chain, smoothed

    modes, shapes = ((20.0, 0.02), (31.0, 0.015)), ((0.5, 1.0, 0.8, -0.3), (1.0, -0.4, 0.6, 0.9))
    f = np.arange(10.0, 42.0, 0.08)
    out = []
    for o in range(4):
        def acc(v, o=o):
            s = 2j * np.pi * np.asarray(v)
            return sum(sh[0] * sh[o] * s ** 2 / (s ** 2 + 2 * z * (2 * np.pi * fn) * s +
                                                 (2 * np.pi * fn) ** 2)
                       for (fn, z), sh in zip(modes, shapes))
        out.append(FRFRecord(f, smoothed(acc, f, Chain("hann")), Channel(f"acc{o + 1}",
                             "acceleration", o + 1, 3), Channel("force", "force", 1, 3),
                             coherence=np.full(f.size, 0.9999), n_averages=30,
                             settings={"window": window} if window else {}))
    return out


def test_the_window_s_resolution_bias_is_taken_out_of_a_set_that_states_its_window():
    """Known answer: the expectation of a Hann H1 (the true FRFs smoothed by the window's
    kernel, which damping.chain tests against its closed forms). Stated, the poles come back
    to the truth; unstated, the window's bias stays (+0.6 % of zeta at 10 lines per band)."""
    truth = ((20.0, 0.02), (31.0, 0.015))
    stated = modal_analysis(frf_set(_expected_h1_set("hann")), (14.0, 38.0), n_modes=2)
    bare = modal_analysis(frf_set(_expected_h1_set(None)), (14.0, 38.0), n_modes=2)
    assert stated.window == "hann" and bare.window == ""
    for m, b, (fn, zeta), bias in zip(stated.modes, bare.modes, truth, stated.window_bias):
        assert m.zeta == pytest.approx(zeta, rel=2e-4) and m.fn_hz == pytest.approx(fn, rel=1e-6)
        assert b.zeta / zeta - 1 > 3e-3  # the bias the correction removed
        # what was removed is that bias, to the two sets' weights (the stated set's line noise
        # follows the leakage's peak, the bare set's is a moving mean: 3 % apart here)
        assert bias.zeta_bias == pytest.approx(b.zeta - m.zeta, rel=0.05) and bias.zeta_half is None


@pytest.mark.parametrize("averages", [None, "thirty", "1"])
def test_a_window_without_usable_segments_keeps_the_covariance_s_intervals(averages):
    """A set that states its window but not averages it could have been made with (missing,
    not a number, one): the resolution bias is still removed, the intervals are the fit's
    covariance's, and nothing raises."""
    from dataclasses import replace

    from pipeline.bench.chain import MODAL_BAND_HZ, windowed_set

    recs = []
    for rec in windowed_set(10, 0).frfs:
        settings = {k: v for k, v in rec.settings.items() if k != "averages"}
        recs.append(replace(rec, settings=settings | ({"averages": averages} if averages else {})))
    res = modal_analysis(frf_set(recs), MODAL_BAND_HZ)
    assert res.window == "hann" and len(res.window_bias) == 2
    assert all(c.zeta_half is None and c.zeta_bias > 0 for c in res.window_bias)


def _analytic_set(modes, shapes_, refs) -> "FRFSet":
    """Exact receptances H_oj = sum_r phi_or phi_jr / (wr^2 - w^2 + 2 j zeta_r wr w) of a
    structure's `modes` (fn Hz, zeta) and `shapes_`, each response over each reference in
    `refs`, with a nominal coherence."""
    f = np.arange(20.0, 45.0, 0.05)
    w = 2 * np.pi * f
    recs = []
    for j in refs:
        for o in range(len(shapes_[0])):
            g = sum(s[o] * s[j] / ((2 * np.pi * fn) ** 2 - w ** 2 + 2j * z * 2 * np.pi * fn * w)
                    for (fn, z), s in zip(modes, shapes_))
            recs.append(FRFRecord(f, g, Channel(f"acc{o + 1}", "displacement", o + 1, 3),
                                  Channel(f"hammer{j + 1}", "force", j + 1, 3),
                                  coherence=np.full(f.size, 0.999), n_averages=40,
                                  source="analytic", dataset=len(recs) + 1))
    return frf_set(recs)


def test_the_cmif_has_one_peak_per_mode_and_two_where_two_modes_meet():
    """The complex mode indicator function (issue 37): the singular values of the FRF matrix.
    One reference: the first is the norm over the responses, in closed form. Two references:
    at a lone mode the matrix is rank one (the second singular value a few per cent of the
    first), where two modes share a frequency (a symmetric structure's repeated root) both
    peak."""
    from pipeline.modal.shapes import mode_indicator

    phi = [np.array([1.0, 0.6, -0.4, 0.8]), np.array([0.3, -1.0, 0.7, 0.5])]
    one = _analytic_set([(30.0, 0.01), (36.0, 0.01)], phi, refs=(0,))
    sv = mode_indicator(one)
    assert sv.shape == (1, one.freq_hz.size)
    np.testing.assert_allclose(sv[0], np.sqrt(np.sum(np.abs(one.g) ** 2, axis=0)), rtol=1e-12)
    apart = mode_indicator(_analytic_set([(30.0, 0.01), (36.0, 0.01)], phi, refs=(0, 1)))
    met = mode_indicator(_analytic_set([(30.0, 0.01), (30.0, 0.01)], phi, refs=(0, 1)))
    at = int(np.argmin(np.abs(one.freq_hz - 30.0)))
    assert apart[1, at] < 0.05 * apart[0, at]
    assert met[1, at] > 0.3 * met[0, at]
    assert met[1, at] == met[1].max()  # the second singular value peaks there


def test_a_kept_frequency_with_no_pole_near_it_starts_a_pole_there():
    """The last of `picked`'s four sources: no cluster and no pole of the diagram within the
    tolerance of a kept frequency, so a pole is started there, damped as the chosen modes,
    and the note says so (the global fit refines it, or the stage flags it KEPT)."""
    from pipeline.modal.lscf import Cluster, Pole, Picks, picked

    low = Pole(4, 10.0, 0.02, "s", np.ones(2))
    diagram = [[Pole(2, 10.1, 0.02, "o", np.ones(2))], [low]]
    chosen, others, note = picked(diagram, [Cluster(10.0, 0.02, 1, (4,), low)], [],
                                  Picks(keep_hz=(20.0,)))
    assert [c.fn_hz for c in chosen] == [10.0, 20.0] and chosen[1].zeta == 0.02
    assert chosen[1].start.lam == pytest.approx(Pole(0, 20.0, 0.02, "o", np.zeros(0)).lam)
    assert "20 Hz (for 20; no pole of the diagram near it: started there" in note


def test_the_cross_mac_against_another_analysis_pairs_its_modes(set_file, tmp_path):
    """Issue 37: the cross-MAC between two analyses. Against its own JSON it is the AutoMAC;
    against another test of the same structure (another draw, and one response fewer) the
    modes pair one to one with MAC near 1, over the points both hold; a file that is no modal
    result is refused by name."""
    from pipeline import stages

    out, _, res = stages.modal([str(set_file)])
    own = tmp_path / "own.json"
    own.write_text(json.dumps(out))
    again, _, _ = stages.modal([str(set_file)], against=str(own))
    np.testing.assert_allclose(again["cross_mac"]["mac"], np.round(res.mac, 6), atol=1e-6)
    recs, _ = h1_set(10, n_out=6)
    fewer = tmp_path / "fewer.uff"
    uffwrite.write(fewer, [d for r in recs[1:] for d in uffwrite.frf_datasets(
        r.freq_hz, r.h, r.coherence, response=r.response, reference=r.reference,
        settings={"averages": str(r.n_averages)})])
    cross = stages.modal([str(fewer)], against=str(own))[0]["cross_mac"]
    assert cross["points"] == 5 and [p["other"] for p in cross["pairs"]] == [1, 2, 3]
    assert min(p["mac"] for p in cross["pairs"]) > 0.99
    bad = tmp_path / "bad.json"
    bad.write_text('{"modes": []}')
    with pytest.raises(InputError, match="holds no modal result with mode shapes") as err:
        stages.modal([str(set_file)], against=str(bad))
    assert err.value.file == str(bad)
