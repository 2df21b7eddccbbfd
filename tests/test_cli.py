"""The command line: answers on files written by another tool, JSON shape, and clean refusals."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main

from conftest import ROOT, pyuff_frf_file, sdof_receptance

FN, ZETA = 47.85, 0.0139
F = 46.0 + 0.0125 * np.arange(481)
W = 2 * np.pi * F


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pipeline", *args], capture_output=True,
                          text=True, cwd=ROOT)


@pytest.fixture
def uff_file(tmp_path):
    h = -W ** 2 * sdof_receptance(F, FN, ZETA)
    return pyuff_frf_file(tmp_path / "other_tool.uff", F, h, coherence=np.full(F.size, 0.998),
                          binary=True, id2="averages=20")


@pytest.mark.slow
def test_damping_json_on_a_file_written_by_pyuff(uff_file):
    result = _run("damping", str(uff_file), "--method", "real-part", "--band", "46.5", "49.5",
                  "--json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["file"] == str(uff_file) and out["method"] == "real-part"
    assert out["form"] == "accelerance"
    (mode,) = out["modes"]
    assert set(mode) >= {"fn_hz", "zeta", "zeta_ci95", "f_a_hz", "f_b_hz"}
    assert mode["zeta"] == pytest.approx(ZETA, rel=1e-6)
    assert mode["fn_hz"] == pytest.approx(FN, rel=1e-7)
    assert mode["zeta_ci95"][0] <= ZETA <= mode["zeta_ci95"][1]
    assert "20 averages" in out["ci_method"]


@pytest.mark.slow
def test_damping_summary_and_console_script(uff_file):
    script = Path(sys.executable).with_name("pipeline")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "pipeline"]
    result = subprocess.run(cmd + ["damping", str(uff_file), "--band", "46.5", "49.5"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "zeta = 0.013900" in result.stdout and "accelerance" in result.stdout


@pytest.mark.slow
def test_every_stage_has_help():
    for stage in ("ingest", "damping", "voltage", "manifest", "tables", "modal", "reduce"):
        result = _run(stage, "--help")
        assert result.returncode == 0 and "usage:" in result.stdout


@pytest.mark.slow
def test_the_lab_has_its_own_command_line_and_the_reduction_has_none():
    """`python -m pipeline.lab` re-creates recordings; `pipeline` has no way into the lab."""
    lab = subprocess.run([sys.executable, "-m", "pipeline.lab", "recreate", "--help"],
                         capture_output=True, text=True, cwd=ROOT)
    assert lab.returncode == 0 and "OUTPUT" in lab.stdout
    assert _run("lab", "recreate", "--help").returncode == 2


def _refused(capsys, argv: list[str], expect: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    assert expect in lines[0], lines[0]
    return lines[0]


def test_refusals_are_one_line_with_exit_2_and_no_output(tmp_path, capsys, uff_file):
    out = tmp_path / "out.json"
    truncated = tmp_path / "cut.uff"
    truncated.write_bytes(uff_file.read_bytes()[:3000])
    line = _refused(capsys, ["damping", str(truncated), "--band", "46.5", "49.5", "-o", str(out)],
                    "truncated")
    assert line.startswith(f"error: {truncated}: ")
    _refused(capsys, ["damping", str(uff_file), "--band", "10", "20", "-o", str(out)],
             "lies outside the data 46..52 Hz")
    _refused(capsys, ["damping", str(uff_file), "--band", "50.5", "52", "-o", str(out)],
             f"error: {uff_file}: ")
    _refused(capsys, ["damping", str(tmp_path / "none.uff"), "--band", "1", "2"], "no such file")
    _refused(capsys, ["damping", str(uff_file)], "give --band LO HI")
    _refused(capsys, ["voltage", str(uff_file), "--band", "46", "52"], "holds no time record")
    _refused(capsys, ["ingest", str(uff_file), str(tmp_path / "x.csv"), "--dataset", "5"],
             "--dataset 5 does not exist")
    assert not out.exists() and not (tmp_path / "x.csv").exists()
    assert not list(tmp_path.glob(".*.tmp"))  # no temporary left behind


def test_failed_stage_keeps_an_existing_output(tmp_path, capsys, uff_file):
    out = tmp_path / "result.json"
    out.write_text("previous\n")
    _refused(capsys, ["damping", str(uff_file), "--band", "10", "20", "-o", str(out)], "outside")
    assert out.read_text() == "previous\n"


@pytest.mark.slow
def test_ingest_then_damping_gives_the_same_answer(tmp_path, uff_file):
    csv_path = tmp_path / "ingested.csv"
    assert _run("ingest", str(uff_file), str(csv_path)).returncode == 0
    direct = json.loads(_run("damping", str(uff_file), "--band", "46.5", "49.5", "--json").stdout)
    via = json.loads(_run("damping", str(csv_path), "--band", "46.5", "49.5", "--json").stdout)
    assert via["modes"] == direct["modes"]
    assert via["source"] == str(uff_file)  # provenance survives ingest


def test_manifest_mode_takes_band_and_stamps_the_recording(tmp_path):
    out = tmp_path / "r.json"
    code = main(["damping", str(ROOT / "raw/5.1/mode1_uncontrolled.uff"), "--manifest",
                 str(ROOT / "raw/experiments.toml"), "--recording",
                 "5.1-component-mode1/uncontrolled.frf", "-o", str(out)])
    assert code == 0
    data = json.loads(out.read_text())
    assert data["band_hz"] == [4.85, 5.12]
    assert data["recording"] == "5.1-component-mode1/uncontrolled.frf"
    assert data["condition"] == "uncontrolled"


def test_unknown_recording_key_lists_the_keys(capsys):
    _refused(capsys, ["damping", str(ROOT / "raw/5.1/mode1_uncontrolled.uff"), "--manifest",
                      str(ROOT / "raw/experiments.toml"), "--recording", "nope"],
             "no recording 'nope'; the manifest has: 5.1-component-mode1/uncontrolled.frf")


def test_a_campaign_stage_error_names_the_manifest_entry_not_the_intermediate(tmp_path, capsys):
    """In a campaign the stage reads an ingested CSV under build/: its refusal names the
    manifest and the recording key the user wrote."""
    from pipeline.cli import main
    from pipeline.io import csv as csv_format, read_frf

    ingested = tmp_path / "uncontrolled.frf.csv"
    ingested.write_text(csv_format.format_frf(read_frf(ROOT / "raw/5.1/mode1_uncontrolled.uff")))
    key = "5.1-component-mode1/uncontrolled.frf"
    assert main(["damping", str(ingested), "--manifest", str(ROOT / "raw/experiments.toml"),
                 "--recording", key, "--band", "5.5", "5.9"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {ROOT / 'raw/experiments.toml'}: recording {key}: band 5.5..5.9")
    assert str(ingested) not in err


@pytest.mark.slow
def test_help_prints_percent_once_and_lists_every_readable_format():
    """Issue 35: descriptions printed "95 %%"; ingest and damping help left out .lvm and .mat."""
    from pipeline.io import readable_suffixes

    for stage in ("damping", "modal", "ingest", "compare", "voltage"):
        text = _run(stage, "--help").stdout
        assert "%%" not in text, stage
        flat = "".join(text.split())
        assert all(suffix in flat for suffix in readable_suffixes()), stage


@pytest.mark.slow
def test_a_stated_form_replaces_the_units_not_stated_line(tmp_path):
    """Issue 35: after --form the output still said "assumed (units): not stated"."""
    path = tmp_path / "plain.csv"
    h = sdof_receptance(F, FN, ZETA)
    path.write_text("freq,re,im\n" + "".join(f"{f:.17g},{z.real:.17g},{z.imag:.17g}\n"
                                             for f, z in zip(F, h)))
    out = _run("damping", str(path), "--method", "half-power", "--band", "46.5", "49.5",
               "--form", "receptance")
    assert out.returncode == 0, out.stderr
    assert "not stated" not in out.stdout
    assert "assumed (form_assumed): receptance (stated by the user" in out.stdout


def test_ingest_reads_a_time_file_without_kind_and_suggests_it_when_frf_is_asked(tmp_path):
    """Issue 35: ingest on a time record said "holds no FRF" instead of reading it."""
    decay = ROOT / "raw" / "5.2" / "mode1_uncontrolled_decay.uff"
    out = _run("ingest", str(decay), str(tmp_path / "decay.csv"))
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "decay.csv").read_text().startswith("# kind: time")
    asked = _run("ingest", str(decay), str(tmp_path / "frf.csv"), "--kind", "frf")
    assert asked.returncode == 2 and "only time records (read it as one)" in asked.stderr
    assert not (tmp_path / "frf.csv").exists()


def test_an_error_about_a_wide_file_is_a_line_of_reasonable_length(tmp_path):
    """Issue 35: errors listing a file's datasets or columns ran to about 10,000 characters."""
    path = tmp_path / "wide.csv"
    names = [f"accelerometer_channel_{k}" for k in range(500)]
    rows = [",".join([f"{t * 1e-3:g}"] + ["0.5"] * len(names)) for t in range(64)]
    path.write_text("time," + ",".join(names) + "\n" + "\n".join(rows) + "\n")
    out = _run("damping", str(path), "--method", "log-decrement")
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    assert "holds 500 time records" in out.stderr and "(and 488 more)" in out.stderr
    assert len(out.stderr) < 1000


def test_messages_print_frequencies_without_float_noise(tmp_path):
    """Issue 35: a band outside the data was echoed as 0.9765649999999999 Hz."""
    f = 0.1 * 9.765649999999999 * np.arange(1, 200)
    path = pyuff_frf_file(tmp_path / "fine.uff", f, sdof_receptance(f, 50.0, 0.02))
    out = _run("damping", str(path), "--method", "fit", "--band", str(0.1 + 0.2), "300")
    assert out.returncode == 2
    assert "0.30000000000000004" not in out.stderr and "0.9765649999999999" not in out.stderr
    assert "band_hz=(0.3, 300) lies outside the data 0.976565..194.336 Hz" in out.stderr


@pytest.mark.slow
def test_every_channel_of_a_multichannel_record_in_one_command(tmp_path):
    """Issue 35: a record of several channels took one --dataset per run. `--dataset all` (or a
    list) reduces each, one result per dataset; a channel refused does not stop the others,
    its error line is printed and the status is 2."""
    t = np.arange(0, 20, 1 / 256.0)
    rng = np.random.default_rng(2)
    cols = [np.exp(-0.02 * 2 * np.pi * f * t) * np.cos(2 * np.pi * f * t)
            + 1e-3 * rng.standard_normal(t.size) for f in (8.0, 12.0, 20.0)]
    cols.append(0.01 * rng.standard_normal(t.size))
    path = tmp_path / "multi.csv"
    path.write_text("time,acc1,acc2,acc3,noise\n" + "".join(
        f"{a:.6f}," + ",".join(f"{c[i]:.6g}" for c in cols) + "\n" for i, a in enumerate(t)))
    out = _run("damping", str(path), "--method", "log-decrement", "--dataset", "all", "--json",
               "--plot", str(tmp_path / "fig.svg"))
    assert out.returncode == 2
    assert out.stderr.strip() == (f"error: {path}: dataset 4: the record holds no decay above "
                                  "the noise floor (0.00648 1 RMS in the band)")
    res = json.loads(out.stdout)
    assert [d["dataset"] for d in res["datasets"]] == [1, 2, 3]
    assert [d["dataset"] for d in res["refused"]] == [4]
    for d, fn in zip(res["datasets"], (8.0, 12.0, 20.0)):
        assert d["modes"][0]["fn_hz"] == pytest.approx(fn, rel=1e-3)
        assert d["modes"][0]["zeta"] == pytest.approx(0.02 / np.hypot(1, 0.02), rel=0.01)
    assert sorted(p.name for p in tmp_path.glob("fig_*.svg")) == ["fig_1.svg", "fig_2.svg",
                                                                  "fig_3.svg"]
    two = _run("damping", str(path), "--method", "log-decrement", "--dataset", "1,3")
    assert two.returncode == 0 and two.stdout.count("dataset ") == 2
    assert _run("voltage", str(path), "--dataset", "all", "--band", "5", "10").returncode == 2


@pytest.mark.slow
def test_damping_of_a_decay_file_needs_no_method():
    """A file that holds only time records is a decay: `damping FILE` reduces it by the log
    decrement (it asked for a band, as for the real part of an FRF)."""
    decay = ROOT / "raw" / "5.2" / "mode1_uncontrolled_decay.uff"
    out = _run("damping", str(decay))
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(f"{decay}: log-decrement")


def test_a_stage_runs_the_numerical_libraries_on_one_thread():
    """Started with the libraries' default threads (one per core: no thread variable set), a
    stage's estimator runs with every BLAS / OpenMP pool at one thread, numpy's loaded before
    the stage and scipy's loaded by it: the default was 2.5 x slower on this 2-CPU host idle
    and 4.6 x with both cores busy (`make bench`'s modal_threads.csv)."""
    spy = ("import json, sys\n"
           "from threadpoolctl import threadpool_info\n"
           "import pipeline.modal.analysis as a\n"
           "seen, original = [], a.modal_analysis\n"
           "def spied(*args, **kw):\n"
           "    seen.extend((i['filepath'], i['num_threads']) for i in threadpool_info())\n"
           "    return original(*args, **kw)\n"
           "a.modal_analysis = spied\n"
           "from pipeline.cli import main\n"
           "status = main(['modal', sys.argv[1], '-o', sys.argv[2]])\n"
           "print(json.dumps([status, seen]))\n")
    env = {k: v for k, v in os.environ.items()
           if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-c", spy, str(ROOT / "raw/6.3/roving_modes1-3.uff"),
                              str(Path(tmp) / "modes.txt")], capture_output=True, text=True,
                             cwd=ROOT, env=env)
    assert out.returncode == 0, out.stderr
    status, seen = json.loads(out.stdout)
    assert status == 0 and len({f for f, _ in seen}) >= 2 and {n for _, n in seen} == {1}, seen
