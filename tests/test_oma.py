"""`pipeline oma`: output-only modal analysis by covariance-driven SSI, held to the modes of
chains of masses and springs driven by random forces and simulated in the time domain
(:mod:`pipeline.lab.ambient`), with the coverage of its 95 % intervals measured over seeded
draws; and the command line's files, options and refusals."""

from __future__ import annotations

import contextlib
import io
import json
from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.cli import main
from pipeline.errors import InputError
from pipeline.lab import ambient
from pipeline.modal.oma import oma_analysis
from pipeline.records import Channel, TimeRecord

FS = 100.0
# The tests that analyse tens of records record them at 50 Hz and analyse up to 22 Hz (the
# chain's modes are below 18.1 Hz): half the cost of 100 Hz, and a record's information about
# its modes is in its length, not its rate (40 draws covered fn/zeta/shapes at 97/96/95 % at
# 100 Hz, 97/95/95 % at 50 Hz).
FAST_FS, FAST_BAND = 50.0, (1.0, 22.0)


def run_cli(*args: str) -> SimpleNamespace:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(list(args))
    return SimpleNamespace(returncode=status, stdout=out.getvalue(), stderr=err.getvalue())


def chain_records(seed: int, n_dof: int = 3, duration_s: float = 600.0, c_extra=None,
                  quantity: str = "acceleration", fs_hz: float = FS):
    """Ambient records of a fixed-free chain (modes near 4.5, 12.6, 18.1 Hz for 3 DOF, zeta
    0.02), one channel per mass, and the truth (poles, shapes)."""
    m, c, k = ambient.chain(n_dof)
    if c_extra is not None:
        c = c + c_extra
    y = ambient.simulate(m, c, k, fs_hz, duration_s, np.random.default_rng(seed),
                         quantity=quantity)
    recs = [TimeRecord(0.0, 1 / fs_hz, y[i], Channel(f"acc {i + 1}", quantity, i + 1, 1))
            for i in range(n_dof)]
    return recs, ambient.modes(m, c, k)


def _truth_of(mode, lam, shapes):
    r = int(np.argmin(np.abs(np.abs(lam) / (2 * np.pi) - mode.fn_hz)))
    fn, zeta = abs(lam[r]) / (2 * np.pi), -lam[r].real / abs(lam[r])
    values = np.array([complex(s.re, s.im) for s in mode.shape])
    k = int(np.argmax(np.abs(values)))
    return fn, zeta, shapes[:, r] / shapes[k, r], k


def test_the_modes_of_a_chain_come_out_with_their_shapes():
    recs, (lam, shapes) = chain_records(1)
    res = oma_analysis(recs, (1.0, 30.0))
    assert len(res.modes) == 3
    for mode in res.modes:
        fn, zeta, true_shape, _ = _truth_of(mode, lam, shapes)
        # 0.5 % in fn and 15 % in zeta: about 4 standard errors of a 600 s record at 4.5 Hz
        assert mode.fn_hz == pytest.approx(fn, rel=5e-3)
        assert mode.zeta == pytest.approx(zeta, rel=0.15)
        got = np.array([complex(s.re, s.im) for s in mode.shape])
        assert np.abs(got - true_shape).max() < 0.03
        assert mode.mpc > 0.99                      # proportional damping: real modes
    assert np.all(np.abs(res.mac - np.eye(3)) < 0.05)
    assert res.to_dict()["modes"][0]["shape"][0]["node"] == 1
    # FDD's cross-check: its peak within two of its lines of each mode, the same shape
    df = res.psd_freq_hz[1] - res.psd_freq_hz[0]
    assert len(res.fdd) == 3
    for mode, check in zip(res.modes, res.fdd):
        assert abs(check.fn_hz - mode.fn_hz) <= 2 * df and check.mac > 0.99


def test_the_intervals_cover_at_their_rate_over_draws():
    """40 seeded draws of the 3-DOF chain, 120 modes: fn, zeta and the shapes' real parts
    inside their 95 % intervals. Coverage below 88 % over 120 (binomial p < 0.003 at 95 %)
    fails, and so does an interval wider than 1.5 x the estimates' scatter (one that covers by
    being wide)."""
    hit_f, hit_z, hit_s, err_f, half_f = [], [], [], [], []
    for seed in range(40):
        recs, (lam, shapes) = chain_records(100 + seed, duration_s=400.0, fs_hz=FAST_FS)
        res = oma_analysis(recs, FAST_BAND)
        for mode in res.modes:
            fn, zeta, true_shape, k = _truth_of(mode, lam, shapes)
            hit_f.append(mode.fn_ci95_hz[0] <= fn <= mode.fn_ci95_hz[1])
            hit_z.append(mode.zeta_ci95[0] <= zeta <= mode.zeta_ci95[1])
            hit_s += [s.re_ci95[0] <= true_shape[i].real <= s.re_ci95[1]
                      for i, s in enumerate(mode.shape) if i != k]
            err_f.append((mode.fn_hz - fn) / fn)
            half_f.append((mode.fn_ci95_hz[1] - mode.fn_hz) / fn / 2.09)
    assert len(hit_f) == 120
    for hits in (hit_f, hit_z, hit_s):
        assert np.mean(hits) >= 0.88
    assert np.median(half_f) < 1.5 * np.std(err_f)


def test_complex_modes_of_non_proportional_damping_keep_their_phase():
    extra = np.zeros((3, 3))
    extra[2, 2] = 8.0                                # a dashpot at the tip
    recs, (lam, shapes) = chain_records(7, c_extra=extra)
    res = oma_analysis(recs, (1.0, 30.0))
    assert len(res.modes) == 3
    for mode in res.modes:
        fn, zeta, true_shape, _ = _truth_of(mode, lam, shapes)
        got = np.array([complex(s.re, s.im) for s in mode.shape])
        # within twice the 95 % half-widths (about 4 standard errors)
        assert abs(mode.fn_hz - fn) < 2 * (mode.fn_ci95_hz[1] - mode.fn_hz)
        assert abs(mode.zeta - zeta) < 2 * (mode.zeta_ci95[1] - mode.zeta)
        for s, true in zip(mode.shape, true_shape):
            assert abs(s.re - true.real) <= 2 * (s.re_ci95[1] - s.re) + 1e-12
    from pipeline.modal.shapes import mpc

    truth = [mpc(shapes[:, r]) for r in range(3)]
    assert min(truth) < 0.99                         # the damping makes them complex
    assert [m.mpc for m in res.modes] == pytest.approx(truth, abs=0.02)
    assert res.modes[0].zeta > 0.08                  # the tip's dashpot: zeta 0.097


def test_a_band_decimates_the_record_and_keeps_its_modes():
    recs, (lam, _) = chain_records(3)
    res = oma_analysis(recs, (2.0, 10.0))
    assert res.decimation == 2 and res.fs_hz == FS / 2
    assert len(res.modes) == 1
    assert res.modes[0].fn_hz == pytest.approx(abs(lam[0]) / (2 * np.pi), rel=5e-3)


def test_refusals_name_what_is_wrong():
    recs, _ = chain_records(2, duration_s=60.0)
    with pytest.raises(InputError, match="too few"):
        oma_analysis(recs, (1.0, 30.0))             # 60 s: blocks too short for the lags
    recs, _ = chain_records(2)
    mixed = recs[:2] + [TimeRecord(0.0, 1 / FS, recs[2].values, Channel("v", "velocity"))]
    with pytest.raises(InputError, match="acceleration, velocity"):
        oma_analysis(mixed, (1.0, 30.0))
    late = recs[:2] + [TimeRecord(1.0, 1 / FS, recs[2].values, recs[2].channel)]
    with pytest.raises(InputError, match="recorded together"):
        oma_analysis(late, (1.0, 30.0))
    with pytest.raises(InputError, match="half the sampling rate"):
        oma_analysis(recs, (1.0, 80.0))


def _csv(path, recs):
    t = recs[0].t0_s + np.arange(recs[0].values.size) * recs[0].dt_s
    np.savetxt(path, np.c_[t, np.stack([r.values for r in recs], axis=1)], delimiter=",",
               header="time_s," + ",".join(f"acc{i + 1} [m/s^2]" for i in range(len(recs))),
               comments="")


def test_cli_analyses_a_csv_and_writes_json_plot_and_uff(tmp_path):
    import pyuff

    recs, (lam, _) = chain_records(5)
    src = tmp_path / "ambient.csv"
    _csv(src, recs)
    out, png, uff = tmp_path / "oma.json", tmp_path / "oma.png", tmp_path / "modes.uff"
    res = run_cli("oma", str(src), "--band", "1", "30", "-o", str(out), "--plot", str(png),
                  "--uff", str(uff))
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    assert data["method"] == "oma" and len(data["modes"]) == 3
    assert data["modes"][0]["fn_hz"] == pytest.approx(abs(lam[0]) / (2 * np.pi), rel=5e-3)
    assert png.stat().st_size > 10_000
    sets = pyuff.UFF(str(uff)).read_sets()
    sets = sets if isinstance(sets, list) else [sets]
    assert [s["type"] for s in sets] == [55, 55, 55]
    text = run_cli("oma", str(src), "--band", "1", "30", "--channels", "acc1", "acc3")
    assert text.returncode == 0, text.stderr
    assert "2 channel(s)" in text.stdout and "mode 3:" in text.stdout
    # --orders (the spelling pyOMA2's users know) is --max-order: the diagram stops at it
    low = run_cli("oma", str(src), "--band", "1", "30", "--orders", "12", "--json")
    assert low.returncode == 0, low.stderr
    assert max(p["order"] for p in json.loads(low.stdout)["stabilization"]) == 12


def test_a_csv_names_its_channels_points_and_is_drawn_on_a_node_table(tmp_path):
    """Issue 37's lines named apart, for an ambient CSV: '# acc1_node: 1' and '# acc1_direction:
    +X' lines name each column's point (a name no column has is refused), `--geometry` a node
    table and `--trace-lines` its lines; the shapes are over those nodes, the UFF carries
    the geometry (2411, 82) and `--plot-modes` draws each mode."""
    import pyuff

    recs, _ = chain_records(5)
    plain = tmp_path / "plain.csv"
    _csv(plain, recs)
    head = "".join(f"# acc{i}_node: {i}\n# acc{i}_direction: +X\n" for i in (1, 2, 3))
    src = tmp_path / "ambient.csv"
    src.write_text(head + plain.read_text())
    nodes = tmp_path / "nodes.csv"
    nodes.write_text("node,x [m]\n1,1.0\n2,2.0\n3,3.0\n")
    uff = tmp_path / "modes.uff"
    res = run_cli("oma", str(src), "--band", "1", "30", "--geometry", str(nodes),
                  "--trace-lines", "1-2-3", "--json", "--uff", str(uff), "--plot-modes",
                  str(tmp_path / "mode.png"))
    assert res.returncode == 0, res.stderr
    assert [(tmp_path / f"mode_{k}.png").read_bytes()[:4] for k in (1, 2, 3)] == [b"\x89PNG"] * 3
    data = json.loads(res.stdout)
    assert data["geometry"]["lines"] == [[1, 2], [2, 3]]
    assert [(c["node"], c["dir"]) for c in data["modes"][0]["shape"]] == [(1, 1), (2, 1), (3, 1)]
    types = [d["type"] for d in pyuff.UFF(str(uff)).read_sets()]
    assert 2411 in types and 82 in types and types.count(55) == 3
    by_point = run_cli("oma", str(src), "--band", "1", "30", "--channels", "2:+X", "3:+X")
    assert by_point.returncode == 0 and "2 channel(s)" in by_point.stdout, by_point.stderr
    src.write_text("# acc4_node: 4\n" + plain.read_text())
    res = run_cli("oma", str(src), "--band", "1", "30")
    assert res.returncode == 2 and res.stderr == (
        f"error: {src}: '# acc4_node' names no column (the channels are acc1, acc2, acc3)\n")


def test_cli_refuses_a_file_without_time_records_in_one_line(tmp_path):
    src = tmp_path / "frf.csv"
    src.write_text("freq_hz,re,im\n1,1,0\n2,1,0\n3,1,0\n")
    res = run_cli("oma", str(src))
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and res.stderr.startswith(f"error: {src}:")
    recs, _ = chain_records(2, duration_s=60.0)
    short = tmp_path / "short.csv"
    _csv(short, recs)
    res = run_cli("oma", str(short), "--band", "1", "30")
    assert res.returncode == 2 and "too few" in res.stderr and res.stderr.count("\n") == 1


def test_lightly_damped_modes_get_blocks_long_enough_for_their_interval():
    """At zeta 0.003 the 4.5 Hz mode decays in 11.8 s: 20 blocks of 30 s would hold 2.5 decay
    times each (neighbouring blocks correlate; zeta covered 89 % in a trial), so the analysis
    takes 5-6 blocks of 10 decay times (its estimate's) at least; and says so where the user
    asks for 20."""
    m, c, k = ambient.chain(3, zeta=0.003)
    y = ambient.simulate(m, c, k, FS, 600.0, np.random.default_rng(4))
    recs = [TimeRecord(0.0, 1 / FS, y[i], Channel(f"a{i}", "acceleration", i + 1, 1))
            for i in range(3)]
    res = oma_analysis(recs, (1.0, 30.0))
    tau = max(1 / (m.zeta * 2 * np.pi * m.fn_hz) for m in res.modes)
    # the count comes from the diagram's pole; the final estimate (over the longer blocks'
    # mean) moves zeta by a few per cent
    assert res.n_blocks in (5, 6) and res.duration_s / res.n_blocks >= 0.9 * 10 * tau
    assert not res.flags
    asked = oma_analysis(recs, (1.0, 30.0), n_blocks=20)
    assert asked.n_blocks == 20 and asked.flags[0].startswith("BLOCKS:")


def _record(seed: int, stiffness: float = 4e3, duration_s: float = 300.0):
    m, c, k = ambient.chain(3, stiffness_n_m=stiffness)
    y = ambient.simulate(m, c, k, FAST_FS, duration_s, np.random.default_rng(seed))
    return [TimeRecord(0.0, 1 / FAST_FS, y[i], Channel(f"acc{i + 1}", "acceleration", i + 1, 1))
            for i in range(3)]


def test_monitoring_tracks_the_modes_and_alarms_at_a_stiffness_change():
    """16 hourly records of 5 minutes; the springs lose 15 % of their stiffness from record 12
    on (f_n -7.8 %). Four training records make a wide band at 99.9 % (t(0.9995, 3) = 12.9:
    +-1.8-3.3 % of f_n), so a change is seen only when it clears the band by its record's own
    interval: 1 % and 3 % changes were inside it, and a 10 % loss of stiffness (f_n -5 %)
    alarmed at 11 of 12 changed mode-records (the twelfth's interval reached 0.07 % into the
    band). Every mode is tracked in every record, and the alarms are the changed records' f_n
    and only theirs."""
    from pipeline.modal.tracking import track

    results = []
    for i in range(16):
        recs = _record(900 + i, 4e3 * (0.85 if i >= 12 else 1.0))
        results.append((f"hour{i:02d}", oma_analysis(recs, FAST_BAND).to_dict()))
    tracked = track(results)
    assert len(tracked) == 3 and all(len(t.points) == 16 for t in tracked)
    for t in tracked:
        keys = {k for k, what in t.alarms if what.startswith("f_n")}
        assert keys == {f"hour{i:02d}" for i in range(12, 16)}
        assert all(what == "f_n below its band" for _, what in t.alarms)


def test_a_campaign_of_ambient_records_gets_its_monitoring_section(tmp_path):
    folder = tmp_path / "campaign"
    folder.mkdir()
    lines = ['[campaign]\ntitle = "tower, four hours"\n\n[[experiment]]\nid = "tower"\n'
             'title = "ambient monitoring"\n']
    for i in range(4):
        _csv(folder / f"hour{i}.csv", _record(950 + i))
        lines.append(f'[[experiment.recording]]\ncondition = "hour{i}"\nkind = "ambient"\n'
                     f'file = "hour{i}.csv"\nmethod = "oma"\nband_hz = [1.0, 22.0]\n'
                     f'covariates = {{temperature_c = {10 + i}}}\n')
    (folder / "experiments.toml").write_text("\n".join(lines))
    res = run_cli("reduce", str(folder), "--build", str(tmp_path / "build"), "--reports",
                  str(tmp_path / "reports"), "--jobs", "1")
    assert res.returncode == 0, res.stderr
    report = (tmp_path / "reports/report.md").read_text()
    assert "## Monitoring" in report
    assert "regressed on the recordings' covariates (temperature_c)" in report
    assert "figures/monitoring.svg" in report
    rows = [r for r in (tmp_path / "reports/results.csv").read_text().splitlines()
            if r.startswith("tower,")]
    assert len(rows) == 12                                # 4 recordings x 3 modes
    stamped = json.loads((tmp_path / "build/tower/hour2.ambient.json").read_text())
    assert stamped["covariates"] == {"temperature_c": 12.0}
    bad = (folder / "experiments.toml").read_text().replace(
        "covariates = {temperature_c = 13}", 'covariates = {temperature_c = "warm"}')
    (folder / "experiments.toml").write_text(bad)
    res = run_cli("manifest", str(folder / "experiments.toml"))
    assert res.returncode == 2 and "covariates = {'temperature_c': 'warm'}" in res.stderr


def test_monitoring_regresses_a_covariate_out_of_its_bands():
    """32 records of 5 minutes; the springs follow the temperature (-1 %/K, +-5 K: f_n
    +-2.5 %) and lose 6 % from record 24 on (f_n -3 %). Without the temperature the band of the
    8 training records holds its swing and the change stays inside it; with it stated, each
    record's band is the regression's prediction at its temperature (+-0.9-1.6 % of f_n over
    the three modes: t(0.9995, 6) = 5.96 times the residual scatter), and the change alarms at
    the changed records only."""
    from pipeline.modal.tracking import track

    plain, stated = [], []
    for i in range(32):
        temp = 5.0 * np.sin(2 * np.pi * i / 7)
        k = 4e3 * (1 - 0.01 * temp) * (0.94 if i >= 24 else 1.0)
        res = oma_analysis(_record(980 + i, k), FAST_BAND).to_dict()
        plain.append((f"h{i:02d}", res))
        stated.append((f"h{i:02d}", dict(res, covariates={"temperature_c": temp})))
    first = track(plain)[0]
    assert not [a for a in first.alarms if a[1].startswith("f_n")]
    with_t = track(stated)[0]
    assert with_t.covariates == ("temperature_c",) and with_t.fn_slopes[0] < 0
    keys = {k for k, what in with_t.alarms if what.startswith("f_n")}
    assert keys == {f"h{i:02d}" for i in range(24, 32)}


def test_the_frf_stages_point_an_ambient_file_to_oma():
    """An ambient file given to modal or modes is refused with the stage it is for."""
    from conftest import ROOT

    path = str(ROOT / "raw/6.3/ambient.uff")
    for args in (("modal", path), ("modes", path)):
        res = run_cli(*args)
        assert res.returncode == 2 and "pipeline oma" in res.stderr, res.stderr
        assert res.stderr.startswith(f"error: {path}:") and res.stderr.count("\n") == 1


def test_measured_files_that_are_no_ambient_test_are_refused_with_the_reason():
    """The real-data corpus through oma: a truncated time dataset names its fault (it said
    "holds no time record"), a 13-sample record is too short (it printed a band of
    61538..9000 Hz), and a one-channel shape has a mean phase deviation of 0, not 90 deg."""
    from conftest import ROOT

    from pipeline.modal.shapes import mpd_deg

    real = ROOT / "tests/data/real/pyuff"
    res = run_cli("oma", str(real / "dataset_milestone_in_header.uff"))
    assert res.returncode == 2 and "header claims 2508876 points" in res.stderr
    res = run_cli("oma", str(real / "time-history-not-all-columns-filled.uff"))
    assert res.returncode == 2 and "13 samples are too few" in res.stderr
    assert mpd_deg(np.array([1 + 0j])) == 0.0


def test_efdd_finds_the_chain_s_modes_with_their_bells_and_shapes():
    """`--method fdd` (issue 38's FDD/EFDD): the first singular value's peaks, zeta from each
    bell's correlation function; the chain's three modes within the same tolerances as SSI's
    (about 4 standard errors), the same shapes, and the JSON says how (estimator, bells,
    jackknife interval); the peaks on a mode's flank are named, not returned."""
    recs, (lam, shapes) = chain_records(1)
    res = oma_analysis(recs, (1.0, 30.0), method="fdd")
    assert len(res.modes) == 3
    for mode in res.modes:
        fn, zeta, true_shape, _ = _truth_of(mode, lam, shapes)
        assert mode.fn_hz == pytest.approx(fn, rel=5e-3)
        assert mode.zeta == pytest.approx(zeta, rel=0.15)
        got = np.array([complex(s.re, s.im) for s in mode.shape])
        assert np.abs(got - true_shape).max() < 0.03 and mode.mpc > 0.99
        assert "EFDD, bell" in mode.reference
    out = res.to_dict()
    assert out["estimator"] == "fdd" and out["stabilization"] == []
    # 600 s in segments of 20.5 s (400 lines over the band), 57 with 50 % overlap: 14 blocks
    assert out["interval"].startswith("delete-one-block jackknife over 14 blocks")
    assert all(lo < m["fn_hz"] < hi for (lo, hi), m in zip(out["bells_hz"], out["modes"]))
    with pytest.raises(InputError, match="not one of ssi-cov, fdd"):
        oma_analysis(recs, (1.0, 30.0), method="efdd")
    short = [TimeRecord(r.t0_s, r.dt_s, r.values[:6000], r.channel) for r in recs]
    with pytest.raises(InputError, match="hold 4 segments of 20.48 s .* the jackknife's 5 "
                                         "blocks need 20"):
        oma_analysis(short, (1.0, 30.0), method="fdd")


@pytest.mark.slow
def test_efdd_intervals_cover_at_their_rate_over_draws():
    """The jackknife's intervals over 40 draws of the 3-DOF chain (as SSI's are tested):
    pooled coverage of fn, zeta and the shapes' real parts at least 88 % of 120 (measured
    94/93/95 % here and 97/95/94 % over the next 40 seeds), and no wider than 1.5 x the
    scatter. Blocks of fewer than 4 segments covered zeta at 91 %, their half-widths 0.76 x
    the scatter: neighbouring blocks share half a segment."""
    hit_f, hit_z, hit_s, err_f, half_f, err_z, half_z = [], [], [], [], [], [], []
    for seed in range(40):
        recs, (lam, shapes) = chain_records(100 + seed, duration_s=400.0, fs_hz=FAST_FS)
        for mode in oma_analysis(recs, FAST_BAND, method="fdd").modes:
            fn, zeta, true_shape, k = _truth_of(mode, lam, shapes)
            hit_f.append(mode.fn_ci95_hz[0] <= fn <= mode.fn_ci95_hz[1])
            hit_z.append(mode.zeta_ci95[0] <= zeta <= mode.zeta_ci95[1])
            hit_s += [s.re_ci95[0] <= true_shape[i].real <= s.re_ci95[1]
                      for i, s in enumerate(mode.shape) if i != k]
            err_f.append((mode.fn_hz - fn) / fn)
            half_f.append((mode.fn_ci95_hz[1] - mode.fn_hz) / fn / 2.09)
            err_z.append((mode.zeta - zeta) / zeta)
            half_z.append((mode.zeta_ci95[1] - mode.zeta) / zeta / 2.09)
    assert len(hit_f) >= 117                        # at most one mode in 40 left out
    for hits in (hit_f, hit_z, hit_s):
        assert np.mean(hits) >= 0.88
    assert np.median(half_f) < 1.5 * np.std(err_f) and np.median(half_z) < 1.5 * np.std(err_z)


def test_efdd_from_the_command_line_and_the_manifest(tmp_path):
    """`pipeline oma --method fdd` prints and writes EFDD's result, and an ambient recording's
    `method = "fdd"` reduces by it in a campaign."""
    recs, _ = chain_records(5)
    src = tmp_path / "ambient.csv"
    _csv(src, recs)
    text = run_cli("oma", str(src), "--band", "1", "30", "--method", "fdd")
    assert text.returncode == 0, text.stderr
    assert "EFDD, 14 blocks" in text.stdout and "mode 3:" in text.stdout
    folder = tmp_path / "campaign"
    folder.mkdir()
    _csv(folder / "hour0.csv", recs)
    (folder / "experiments.toml").write_text(
        '[campaign]\ntitle = "t"\n\n[[experiment]]\nid = "tower"\ntitle = "ambient"\n\n'
        '[[experiment.recording]]\ncondition = "hour0"\nkind = "ambient"\nfile = "hour0.csv"\n'
        'method = "fdd"\nband_hz = [1.0, 30.0]\n')
    res = run_cli("reduce", str(folder), "--build", str(tmp_path / "build"), "--reports",
                  str(tmp_path / "reports"), "--jobs", "1")
    assert res.returncode == 0, res.stderr
    out = json.loads((tmp_path / "build/tower/hour0.ambient.json").read_text())
    assert out["estimator"] == "fdd" and len(out["modes"]) == 3


def test_efdd_flags_a_close_pair_its_one_peak_mixes():
    """Two modes 1.2 % apart (10.09 and 10.21 Hz, non-proportional damping) are one peak of the
    first singular value: EFDD's estimate lies between them and its intervals cover neither,
    so the result is flagged CLOSE where SSI-cov on the same records finds two modes there (as
    it did at each of the bench's four close pairs); the chain's well-separated modes are not."""
    m, k, c = np.eye(2), np.array([[4030.0, -30.0], [-30.0, 4110.0]]), np.diag([1.5, 0.8])
    y = ambient.simulate(m, c, k, 50.0, 1200.0, np.random.default_rng(0))
    recs = [TimeRecord(0.0, 0.02, y[i], Channel(f"a{i + 1}", "acceleration", i + 1, 1))
            for i in range(2)]
    res = oma_analysis(recs, (5.0, 15.0), method="fdd")
    assert len(res.modes) == 1 and 10.09 < res.modes[0].fn_hz < 10.22
    (flag,) = res.flags
    assert flag.startswith(f"CLOSE: {res.modes[0].fn_hz:.5g} Hz: SSI-cov finds 2 modes nearest it")
    assert res.to_dict()["flags"] == [flag]
    recs, _ = chain_records(1)
    assert oma_analysis(recs, (1.0, 30.0), method="fdd").flags == ()


def test_a_stable_noise_pole_that_passes_the_presence_test_is_flagged_weak():
    """SSI-cov on two channels of a close pair (10.09 / 10.21 Hz) returned, in 1 draw of 10, a
    third mode at 9.99 Hz stable over half the orders, its share of the correlations 2.3
    standard errors over their scatter (the 95 % test passes at 2.09; physical modes read 6-19
    in every trial): it is flagged WEAK, the two physical modes are not, nor the chain's."""
    m, k, c = np.eye(2), np.array([[4030.0, -30.0], [-30.0, 4110.0]]), np.diag([1.5, 0.8])
    y = ambient.simulate(m, c, k, 50.0, 1200.0, np.random.default_rng(3))
    recs = [TimeRecord(0.0, 0.02, y[i], Channel(f"a{i + 1}", "acceleration", i + 1, 1))
            for i in range(2)]
    res = oma_analysis(recs, (5.0, 15.0))
    assert [round(x.fn_hz, 2) for x in res.modes] == [9.99, 10.1, 10.21]
    (flag,) = res.flags
    assert flag.startswith("WEAK: 9.9898 Hz: its share of the correlations is 2.3 standard")
    recs, _ = chain_records(1)
    assert oma_analysis(recs, (1.0, 30.0)).flags == ()
