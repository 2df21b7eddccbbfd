"""The campaign engine (`pipeline reduce`): a local pool, a real Dask cluster on 127.0.0.1, killed
workers, an interrupted client and an unreachable scheduler all give the sequential run's outputs
byte for byte, or a clear error."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

from conftest import ROOT, tree_hashes
from pipeline.campaign import STATE_FILE, SUMMARY_FILE
from pipeline.report import FIGURE_CACHE
from pipeline.results import COLUMNS as RESULTS_COLUMNS
from pipeline.results import SCALAR_COLUMNS

#: The thesis experiments of the small campaign: component control (Table 5-1) and the decoupling
#: circuit (Tables 4-3 to 4-5: ingest, k31 and a coupling reduced with its accelerometer).
SMALL = ("5.1-component-mode1", "5.1-component-mode2", "4.3-decoupling-circuit")
ENV = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1",
           DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="3s")


def _small_campaign(dest: Path) -> Path:
    """raw/ cut down to the experiments SMALL (their files and manifest blocks)."""
    text = (ROOT / "raw/experiments.toml").read_text()
    head, *blocks = text.split("[[experiment]]")
    kept = [b for b in blocks if any(f'id = "{k}"' in b for k in SMALL)]
    assert len(kept) == len(SMALL)
    for folder in ("4", "5.1"):
        shutil.copytree(ROOT / "raw" / folder, dest / folder)
    (dest / "experiments.toml").write_text(head + "".join("[[experiment]]" + b for b in kept))
    return dest


def _synthetic_campaign(dest: Path, n: int) -> Path:
    from pipeline.bench import campaign

    campaign.write(dest, n, decay_samples=1024)  # the engine is tested, not the decrement
    return dest


#: Where a fixture keeps the build folder its sequential run left (beside its `build`).
BUILT = "built"


def _as_built(build: Path) -> None:
    """`build` as the fixture's sequential run left it (outputs, state and mtimes), for the
    tests that start from a reduced campaign: a copy, where each reduced it again (whatever
    an earlier test that failed left there goes first)."""
    shutil.rmtree(build, ignore_errors=True)
    shutil.copytree(build.parent / BUILT, build)


def _reduce(campaign: Path, build: Path, *extra: str, check: bool = True, **kw):
    cmd = [sys.executable, "-m", "pipeline", "reduce", str(campaign), "--build", str(build),
           "--reports", str(build / "reports"), *extra]
    res = subprocess.run(cmd, capture_output=True, text=True, env=ENV, cwd=build.parent, **kw)
    if check:
        assert res.returncode == 0, res.stderr
    return res


def _outputs(build: Path) -> dict[str, str]:
    """Every output of a run (not the engine's state and summary, nor the report's figure
    cache)."""
    return {k: v for k, v in tree_hashes(build).items()
            if not k.startswith(STATE_FILE) and k != SUMMARY_FILE and
            not k.startswith(FIGURE_CACHE + "/")}


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The small campaign and its outputs reduced in this process, one recording after another."""
    root = tmp_path_factory.mktemp("small")
    campaign = _small_campaign(root / "campaign")
    res = _reduce(campaign, root / "build", "--jobs", "1")
    assert "9 reduced, 0 up to date, 0 refused" in res.stdout
    reference = _outputs(root / "build")
    assert {"reports/tables/table_5_1.csv", "reports/tables/table_4_4.md",
            "reports/report.html"} <= set(reference)
    (root / "build").rename(root / BUILT)
    return campaign, root / "build", reference


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """A synthetic campaign of 12 fits and 12 log decrements, reduced sequentially."""
    root = tmp_path_factory.mktemp("synthetic")
    campaign = _synthetic_campaign(root / "campaign", 12)
    _reduce(campaign, root / "build", "--jobs", "1")
    reference = _outputs(root / "build")
    (root / "build").rename(root / BUILT)
    return campaign, root / "build", reference


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A real Dask scheduler and two single-threaded worker processes (with nannies) on
    127.0.0.1, started with the `dask` command line as a user would (the benchmark's cluster)."""
    from pipeline.bench.engine import Cluster

    with Cluster(tmp_path_factory.mktemp("dask"), 2) as running:
        yield running.address, running.procs[1:]


def _workers(parent: psutil.Process) -> list[psutil.Process]:
    """The worker processes below `parent`: a local (loky) pool's are its children, as a Dask
    nanny's is (not the resource tracker)."""
    return [c for c in parent.children() if "resource_tracker" not in " ".join(c.cmdline())]


def _kill_one_worker_when(build: Path, parent: psutil.Process, n_outputs: int, total: int,
                          proc: subprocess.Popen) -> int:
    """SIGKILL one worker process below `parent` once `n_outputs` results exist; how many
    results existed then (fewer than `total`: the run was still going)."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        done = len(list(build.rglob("*.json")))
        if done >= n_outputs:
            workers = _workers(parent)
            assert workers, "no worker process to kill"
            workers[-1].kill()
            return done
        time.sleep(0.005)
    raise AssertionError("the run ended before a worker could be killed")


@pytest.mark.slow
def test_a_local_pool_gives_the_sequential_outputs(small):
    campaign, build, reference = small
    res = _reduce(campaign, build, "--jobs", "2")
    assert "9 reduced" in res.stdout
    assert _outputs(build) == reference
    clean = (build / SUMMARY_FILE).read_bytes()
    again = _reduce(campaign, build, "--jobs", "2")
    assert "0 reduced, 9 up to date, 0 refused" in again.stdout
    # what the campaign holds, not what this run did: the same after a rerun or a resumed run
    assert (build / SUMMARY_FILE).read_bytes() == clean
    assert json.loads(clean)["recordings"] == 9
    shutil.rmtree(build)


@pytest.mark.slow
def test_a_dask_cluster_gives_the_sequential_outputs(small, cluster):
    campaign, build, reference = small
    address, _ = cluster
    res = _reduce(campaign, build, "--scheduler", address)
    assert "9 reduced" in res.stdout
    # the figures' map closed while the client lives (it printed "IOLoop is closed")
    assert "Traceback" not in res.stderr and "Exception ignored" not in res.stderr
    assert _outputs(build) == reference
    shutil.rmtree(build)


def _run_killing_a_worker(synthetic, extra: list[str], parent) -> None:
    """Reduce the synthetic campaign with `extra` arguments, SIGKILL one worker below the
    process `parent(client)` returns once 3 results exist, and expect the sequential outputs."""
    campaign, build, reference = synthetic
    build.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "pipeline", "reduce", str(campaign),
                             "--build", str(build), *extra], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    done = _kill_one_worker_when(build, parent(proc), 3, 24, proc)
    out, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    assert done < 24
    assert _outputs(build) == reference
    shutil.rmtree(build)


@pytest.mark.slow
def test_a_worker_killed_mid_campaign_loses_nothing_on_dask(synthetic, cluster):
    address, workers = cluster
    # the nanny restarts the worker it supervises
    _run_killing_a_worker(synthetic, ["--scheduler", address],
                          lambda client: psutil.Process(workers[0].pid))


@pytest.mark.slow
def test_a_worker_killed_mid_campaign_loses_nothing_on_the_local_pool(synthetic):
    _run_killing_a_worker(synthetic, ["--jobs", "2"], lambda client: psutil.Process(client.pid))


def _ctrl_c_as_a_terminal_delivers_it() -> None:
    """In the child before it runs: SIGINT's default action. A suite run as a background job of
    a non-interactive shell (``make test &``) inherits SIGINT ignored, and Python then leaves it
    ignored: the run would finish whatever it is sent."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
def test_an_interrupted_run_resumes_where_it_stopped(synthetic):
    campaign, build, reference = synthetic
    # a loaded machine can starve this process until the whole campaign has finished: such a
    # run was not interrupted, and is started again from an empty build (a run that ignores
    # Ctrl-C finishes every time and fails). Three attempts were all starved once, with a
    # second test suite running on the same two CPUs; an attempt costs a few seconds
    for attempt in range(8):
        shutil.rmtree(build, ignore_errors=True)
        build.mkdir()
        proc = subprocess.Popen([sys.executable, "-m", "pipeline", "reduce", str(campaign),
                                 "--build", str(build), "--jobs", "2"], env=ENV,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                preexec_fn=_ctrl_c_as_a_terminal_delivers_it)
        deadline = time.monotonic() + 120
        while len(list(build.rglob("*.json"))) < 3 and time.monotonic() < deadline:
            time.sleep(0.005)
        proc.send_signal(signal.SIGINT)  # Ctrl-C
        out, err = proc.communicate(timeout=60)
        if proc.returncode != 0:
            break
    assert proc.returncode == 130 and err.strip().splitlines()[-1].startswith("error: interrupted")
    assert "Traceback" not in err
    assert not (build / SUMMARY_FILE).exists()
    res = _reduce(campaign, build, "--jobs", "2")
    up_to_date = int(res.stdout.split(" up to date")[0].rsplit(", ", 1)[1])
    assert up_to_date >= 1, res.stdout  # what the interrupted run finished is not done again
    assert _outputs(build) == reference
    shutil.rmtree(build)


@pytest.mark.slow
def test_a_client_killed_mid_run_leaves_no_process_and_the_rerun_is_clean(synthetic, tmp_path):
    """kill -9 of `pipeline reduce` while its local pool works: none of its processes survive
    it (loky's workers and its resource tracker lived on for minutes, 100 MB each), no
    multiprocessing folder is left in the temporary directory, and the rerun gives the clean
    run's outputs byte for byte."""
    campaign, build, reference = synthetic
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    shutil.rmtree(build, ignore_errors=True)
    build.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "pipeline", "reduce", str(campaign),
                             "--build", str(build), "--jobs", "2"], env=dict(ENV, TMPDIR=str(tmp)),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    family: set[int] = set()
    while len(list(build.rglob("*.json"))) < 2 and time.monotonic() < deadline:
        try:
            family |= {c.pid for c in psutil.Process(proc.pid).children(recursive=True)}
        except psutil.NoSuchProcess:
            break
        time.sleep(0.005)
    family |= {c.pid for c in psutil.Process(proc.pid).children(recursive=True)}
    proc.kill()
    proc.wait()
    assert family  # the pool had started
    gone, alive = psutil.wait_procs([psutil.Process(p) for p in family if psutil.pid_exists(p)],
                                    timeout=10)
    assert not alive, [p.cmdline() for p in alive]
    assert not [p for p in tmp.iterdir() if p.name.startswith("pymp-")]
    _reduce(campaign, build, "--jobs", "2")
    assert _outputs(build) == reference
    shutil.rmtree(build)


@pytest.mark.slow
def test_a_changed_recording_is_reduced_again_alone(synthetic):
    campaign, build, reference = synthetic
    _as_built(build)
    target = campaign / "frf/r0003.uff"
    saved = target.read_bytes()
    try:
        shutil.copy(campaign / "frf/r0004.uff", target)
        res = _reduce(campaign, build, "--jobs", "2")
        assert "1 reduced, 23 up to date, 0 refused" in res.stdout
        now = _outputs(build)
        changed = {k for k in reference if now[k] != reference[k]}
        # its outputs, its figure, and the campaign's results table and report that list it;
        # every other recording's figure is untouched
        assert changed == {"run-0003/uncontrolled.frf.csv", "run-0003/uncontrolled.frf.json",
                           "reports/results.csv", "reports/report.md", "reports/report.html",
                           "reports/figures/rec_run-0003_uncontrolled_frf.svg"}
    finally:
        target.write_bytes(saved)
    res = _reduce(campaign, build, "--jobs", "1")
    assert "1 reduced, 23 up to date" in res.stdout and _outputs(build) == reference
    shutil.rmtree(build)


@pytest.mark.slow
def test_an_unreachable_scheduler_is_an_error_never_a_local_run(small, tmp_path):
    campaign, _, _ = small
    with _free_port() as port:
        build = tmp_path / "build"
        res = _reduce(campaign, build, "--scheduler", f"tcp://127.0.0.1:{port}", check=False)
    assert res.returncode == 2
    assert res.stderr.splitlines() == [
        f"error: tcp://127.0.0.1:{port}: cannot reach the Dask scheduler (Timed out trying to "
        f"connect to tcp://127.0.0.1:{port} after 3 s)"]
    assert not build.exists()


@pytest.mark.slow
def test_a_second_engine_on_the_same_build_folder_is_an_error(small, tmp_path):
    """One engine per build folder: a second `pipeline reduce` while one runs ends with one
    error line and exit status 2 (its state file would be locked: a traceback), and leaves the
    first one's outputs alone; once the first has ended, the folder is free again."""
    from pipeline.campaign.state import State

    campaign, _, _ = small
    build = tmp_path / "build"
    first = State(build / STATE_FILE)  # an engine at work on `build`
    try:
        res = _reduce(campaign, build, "--jobs", "1", check=False)
    finally:
        first.close()
    assert res.returncode == 2
    assert res.stderr.splitlines() == [
        f"error: {build}: another `pipeline reduce` is working on this build folder; run again "
        "once it has ended"]
    assert sorted(p.name for p in build.iterdir()) == [STATE_FILE, STATE_FILE + ".lock"]
    _reduce(campaign, build, "--jobs", "1")


@pytest.mark.slow
def test_a_failing_table_keeps_the_tables_it_had(small, tmp_path):
    """A table whose input has become unreadable fails with an error line and leaves its old
    CSV, Markdown and LaTeX in place (make's .DELETE_ON_ERROR removed the .md and .tex)."""
    campaign, build, _ = small
    _as_built(build)
    tables = build / "reports/tables"
    before = {p.name: p.read_bytes() for p in tables.glob("table_5_1.*")}
    assert set(before) == {"table_5_1.csv", "table_5_1.md", "table_5_1.tex"}
    bad = build / "5.1-component-mode1/controlled.frf.json"
    bad.write_text("not json")
    st = bad.stat()
    with sqlite3.connect(build / STATE_FILE) as db:  # the engine believes the table out of date
        db.execute("DELETE FROM results WHERE name LIKE 'table:%table_5_1'")
        # and the result what it wrote (its digest checked, a garbled result is made again)
        db.execute("UPDATE outputs SET size = ?, mtime_ns = ?, sha256 = ? WHERE path LIKE ?",
                   (st.st_size, st.st_mtime_ns, hashlib.sha256(b"not json").hexdigest(),
                    "%5.1-component-mode1/controlled.frf.json"))
    res = _reduce(campaign, build, "--jobs", "1", check=False)
    assert res.returncode == 2 and "not a readable JSON result" in res.stderr
    assert {p.name: p.read_bytes() for p in tables.glob("table_5_1.*")} == before
    shutil.rmtree(build)


class _free_port:
    """A TCP port on 127.0.0.1 nothing listens on (bound, not listening, for the test's span)."""

    def __enter__(self) -> int:
        import socket

        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        return self.sock.getsockname()[1]

    def __exit__(self, *exc) -> None:
        self.sock.close()


@pytest.mark.slow
def test_measured_files_reduce_as_the_stages_do_and_refuse_what_they_refuse(tmp_path):
    """A campaign of measured files from the real-data corpus: the beam's impulse decay gives its
    first two modes within the source's own values (tests/data/real/README.md), byte for byte
    what `pipeline ingest` and `pipeline damping` give, and pyuff's 5 Hz sine is refused by the
    decrement with its reason, while the rest is reduced."""
    real = ROOT / "tests/data/real"
    campaign = tmp_path / "campaign"
    campaign.mkdir()
    shutil.copy(real / "beam_impulse/timeseries_data.lvm", campaign / "beam.lvm")
    shutil.copy(real / "pyuff/binary8byte.uff", campaign / "sine.uff")
    entries = [("beam-mode1", "beam.lvm", (5.0, 8.5)), ("beam-mode2", "beam.lvm", (35.0, 48.0)),
               ("sine", "sine.uff", (2.0, 8.0))]
    text = ['[campaign]', 'title = "measured files"', '']
    for exp_id, file, band in entries:
        text += ['[[experiment]]', f'id = "{exp_id}"', 'section = "real"', f'title = "{exp_id}"',
                 'mode = 1', '', '[[experiment.recording]]', 'condition = "uncontrolled"',
                 'kind = "time"', 'role = "decay"', f'file = "{file}"',
                 'method = "log-decrement"', f'band_hz = [{band[0]}, {band[1]}]', '']
    (campaign / "experiments.toml").write_text("\n".join(text))
    build = tmp_path / "build"
    res = _reduce(campaign, build, "--jobs", "2", check=False)
    assert res.returncode == 2
    assert len(res.stderr.splitlines()) == 1, res.stderr
    [line] = res.stderr.splitlines()
    assert line.startswith(f"error: {campaign}/experiments.toml: recording "
                           "sine/uncontrolled.decay: ")
    assert "2 reduced, 0 up to date, 1 refused" in res.stdout
    for (exp_id, _, _), (lo, hi) in zip(entries, [(6.443, 6.784), (41.212, 41.600)]):
        key = f"{exp_id}/uncontrolled.decay"
        result = json.loads((build / f"{key}.json").read_text())
        assert lo <= result["modes"][0]["fn_hz"] <= hi
        alone = tmp_path / "alone"
        alone.mkdir(exist_ok=True)
        stage = [sys.executable, "-m", "pipeline"]
        manifest = ["--manifest", str(campaign / "experiments.toml"), "--recording", key]
        csv_path = build / f"{key}.csv"
        csv_bytes = csv_path.read_bytes()
        json_bytes = (build / f"{key}.json").read_bytes()
        subprocess.run(stage + ["ingest", str(campaign / "beam.lvm"), str(csv_path),
                                "--kind", "time"], check=True, env=ENV, cwd=tmp_path)
        assert csv_path.read_bytes() == csv_bytes
        subprocess.run(stage + ["damping", str(csv_path), *manifest, "-o",
                                str(alone / "r.json")], check=True, env=ENV, cwd=tmp_path)
        assert (alone / "r.json").read_bytes() == json_bytes
    # the refusal is the stage's own, word for word
    key = "sine/uncontrolled.decay"
    csv_path = tmp_path / "sine.csv"
    subprocess.run(stage + ["ingest", str(campaign / "sine.uff"), str(csv_path), "--kind",
                            "time"], check=True, env=ENV, cwd=tmp_path)
    alone = subprocess.run(stage + ["damping", str(csv_path), "--manifest",
                                    str(campaign / "experiments.toml"), "--recording", key],
                           capture_output=True, text=True, env=ENV, cwd=tmp_path)
    assert alone.returncode == 2 and alone.stderr.splitlines() == [line]
    assert not (build / "sine").exists()  # a refused recording writes nothing
    # the campaign's results load in one line, every recording in them, the refusal with its
    # reason, each row traced to its file's bytes
    import hashlib

    import pandas as pd

    results = pd.read_csv(build / "reports/results.csv")
    # decays only: no result that is not modal, no column for one (issue 35: always empty)
    assert list(results.columns) == [c for c in RESULTS_COLUMNS if c not in SCALAR_COLUMNS]
    assert set(results["recording"]) == {f"{e}/uncontrolled.decay" for e, _, _ in entries}
    beam = results[results["experiment"] == "beam-mode1"].set_index("method")
    assert beam.loc["log-decrement", "fn_hz"] == pytest.approx(
        json.loads((build / "beam-mode1/uncontrolled.decay.json").read_text())["modes"][0][
            "fn_hz"], rel=1e-8)
    assert beam.loc["log-decrement", "source_sha256"] == hashlib.sha256(
        (campaign / "beam.lvm").read_bytes()).hexdigest()
    [(verdict, refused)] = results.loc[results["recording"] == key, ["verdict", "remarks"]].values
    assert verdict == "refused" and refused in line
    # the generic report: titled after the campaign, no thesis wording, every recording with
    # its result and figure, the refusal with its reason
    report = (build / "reports/report.md").read_text()
    assert report.startswith("# Data reduction: measured files") and "thesis" not in report.lower()
    for exp_id, _, _ in entries:
        assert f"| {exp_id}/uncontrolled.decay |" in report
    for exp_id in ("beam-mode1", "beam-mode2"):
        assert f"figures/rec_{exp_id}_uncontrolled_decay.svg" in report
        assert (build / f"reports/figures/rec_{exp_id}_uncontrolled_decay.svg").is_file()
    assert f"- `{key}` (`{campaign / 'sine.uff'}`): " in report
    assert "html" in (build / "reports/report.html").read_text()[:200]


def test_records_travel_to_workers_whole():
    """Records pickle (the report's figures are drawn in worker processes from them) and come
    back equal and as read-only as they left."""
    import pickle

    import numpy as np

    from pipeline.io import read_frf, read_time

    frf = read_frf(ROOT / "raw/5.1/mode1_controlled.uff")
    decay = read_time(ROOT / "raw/5.2/mode1_controlled_decay.uff")
    for rec, arrays in ((frf, ("freq_hz", "h", "coherence")), (decay, ("values",))):
        back = pickle.loads(pickle.dumps(rec))
        for name in arrays:
            assert np.array_equal(getattr(back, name), getattr(rec, name))
            assert not getattr(back, name).flags.writeable
        assert dict(back.settings) == dict(rec.settings) and back.origin == rec.origin
        with pytest.raises(TypeError):
            back.settings["x"] = "y"


def test_a_job_carries_only_the_recordings_it_reads(tmp_path):
    """A task pickles its jobs: each carries its experiment's parameters but of its recordings
    only those it reads (itself, its accelerometer partner, the parameter file), so that a job
    of an experiment of many recordings costs what one of a small experiment does; and it reads
    the same files and has the same digest as with the whole experiment."""
    import pickle
    from dataclasses import replace

    from pipeline import manifest
    from pipeline.campaign import iter_jobs
    from pipeline.stages import params_file

    from pipeline.campaign.jobs import partner_of

    m = manifest.load(ROOT / "raw/experiments.toml")
    full = {e.id: e for e in m.experiments}
    jobs = list(iter_jobs(m, "build"))
    assert any(j.recording.method in ("coupling", "k31") for j in jobs)
    for job in jobs:
        exp, rec = full[job.recording.experiment], job.recording
        assert job.experiment.parameters == exp.parameters
        assert set(job.experiment.recordings) <= set(exp.recordings) and \
            job.experiment.recordings[0] is rec and len(job.experiment.recordings) <= 3
        whole = replace(job, experiment=exp)
        assert job.inputs() == whole.inputs()
        assert job.description(job.inputs()) == whole.description(whole.inputs())
        assert partner_of(job.experiment, rec) == partner_of(exp, rec)
        assert params_file(job.experiment) == params_file(exp)

    def one_experiment(n: int) -> Path:
        folder = tmp_path / f"one{n:04d}"  # paths of one length: the sizes compare
        folder.mkdir()
        blocks = "".join(f'[[experiment.recording]]\ncondition = "c{k}"\nkind = "frf"\n'
                         f'file = "r.uff"\nmethod = "fit"\nband_hz = [4, 6]\n\n' for k in range(n))
        (folder / "experiments.toml").write_text(
            '[campaign]\ntitle = "t"\n\n[[experiment]]\nid = "daily"\nsection = "s"\n'
            'title = "t"\nmode = 1\n\n' + blocks)
        shutil.copy(ROOT / "raw/5.1/mode1_controlled.uff", folder / "r.uff")
        return folder / "experiments.toml"

    sizes = {n: len(pickle.dumps(next(iter_jobs(manifest.load(one_experiment(n)), "b"))))
             for n in (2, 400)}
    assert sizes[400] == sizes[2]


@pytest.mark.slow
def test_the_readmes_user_manifest_reduces(tmp_path):
    """The manifest the README shows a user (own condition name, no section or mode) reduces as
    written, with one FRF of the shipped raw/ in the place it names; results.csv holds its modes
    under that condition."""
    import pandas as pd

    readme = (ROOT / "README.md").read_text()
    block = readme.split("```\n[campaign]", 1)[1].split("```", 1)[0]
    text = "[campaign]" + block.replace("band_hz = [3.0, 9.0]", "band_hz = [7.0, 10.0]")
    campaign = tmp_path / "deck"
    (campaign / "span2").mkdir(parents=True)
    shutil.copy(ROOT / "raw/5.2/mode2-3_uncontrolled.uff", campaign / "span2/point7.uff")
    (campaign / "experiments.toml").write_text(text)
    build = tmp_path / "build"
    res = _reduce(campaign, build, "--jobs", "1")
    assert "1 reduced, 0 up to date, 0 refused" in res.stdout
    results = pd.read_csv(build / "reports/results.csv")
    assert list(results["condition"]) == ["open-loop", "open-loop"]
    assert list(results["fn_hz"].round(2)) == [7.6, 9.09]


@pytest.mark.slow
def test_a_recording_changed_and_restored_mid_run_is_dropped_then_reduced(synthetic, tmp_path,
                                                                          monkeypatch):
    """A recording truncated after the run planned with it, before its worker read it, and
    restored byte for byte after the run (size and modification time too): the outcome,
    computed from other bytes than planned, is dropped and named; nothing is stored for it,
    and the next run reduces it (the refusal "file is empty" was stored under the planned hash
    and returned on every later run)."""
    import shutil as sh

    from pipeline.campaign import pool

    campaign, _, reference = synthetic
    camp = tmp_path / "campaign"
    sh.copytree(campaign, camp)
    victim = sorted(camp.rglob("*.uff"))[0]
    original, st = victim.read_bytes(), victim.stat()
    reduce_job = pool.reduce_job

    def truncating(job):
        if Path(job.recording.path).name == victim.name:
            victim.write_bytes(b"")
        return reduce_job(job)

    monkeypatch.setattr(pool, "reduce_job", truncating)
    monkeypatch.chdir(tmp_path)
    summary, status = _reduce_in_process(camp, tmp_path / "build")
    assert status == 2 and len(summary.refused) == 1
    assert "changed while it was reduced" in summary.refused[0]
    assert victim.name in summary.refused[0]
    victim.write_bytes(original)
    os.utime(victim, ns=(st.st_atime_ns, st.st_mtime_ns))
    monkeypatch.setattr(pool, "reduce_job", reduce_job)
    with open(os.devnull, "w") as quiet:
        from pipeline.campaign import reduce_campaign

        summary, status = reduce_campaign(camp, build=str(tmp_path / "build"),
                                          reports=str(tmp_path / "build/reports"), jobs=1,
                                          stream=quiet)
    assert status == 0 and summary.reduced == 1


@pytest.mark.slow
def test_results_csv_gives_the_bytes_a_result_was_computed_from(synthetic, tmp_path,
                                                                  monkeypatch):
    """A recording truncated once its worker has reduced it: results.csv's source_sha256 is the
    hash the result was computed from (it was the truncated file's, read at the end of the run,
    and stayed so on every rerun)."""
    import hashlib
    import shutil as sh

    import pandas as pd

    from pipeline.campaign import pool

    campaign, _, _ = synthetic
    camp = tmp_path / "campaign"
    sh.copytree(campaign, camp)
    victim = sorted(camp.rglob("*.uff"))[0]
    original = hashlib.sha256(victim.read_bytes()).hexdigest()
    reduce_job = pool.reduce_job

    def then_truncate(job):
        outcome = reduce_job(job)
        if Path(job.recording.path).name == victim.name:
            victim.write_bytes(b"")
        return outcome

    monkeypatch.setattr(pool, "reduce_job", then_truncate)
    monkeypatch.chdir(tmp_path)
    _, status = _reduce_in_process(camp, tmp_path / "build")
    assert status == 0
    rows = pd.read_csv(tmp_path / "build/reports/results.csv")
    assert set(rows[rows["source"].str.endswith(victim.name)]["source_sha256"]) == {original}


def _reduce_in_process(campaign: Path, build: Path):
    """`reduce_campaign` in this process, one job at a time, quietly: (summary, status)."""
    from pipeline.campaign import reduce_campaign

    build.mkdir()
    with open(os.devnull, "w") as quiet:
        return reduce_campaign(campaign, build=str(build), reports=str(build / "reports"),
                               jobs=1, stream=quiet)


@pytest.mark.slow
def test_a_campaign_whose_manifest_is_kept_on_disk_gives_the_same_outputs(synthetic,
                                                                          monkeypatch):
    """The engine on a manifest whose experiments were spilled to disk (as a campaign of more
    than store.IN_MEMORY experiments is) writes the sequential run's outputs byte for byte."""
    from pipeline.manifest import store

    campaign, build, reference = synthetic
    monkeypatch.setattr(store, "IN_MEMORY", 3)
    monkeypatch.chdir(build.parent)
    try:
        summary, status = _reduce_in_process(campaign, build)
        assert status == 0 and summary.reduced == 24
        assert _outputs(build) == reference
    finally:
        shutil.rmtree(build)


@pytest.mark.slow
def test_a_generic_campaigns_results_are_read_once_for_results_csv_and_the_figures(
        synthetic, monkeypatch):
    """results.csv and the generic report's figures (and trend) come from one pass over the
    recordings' results: a campaign of 10^5 reads each result once at the end, not twice."""
    from collections import Counter

    from pipeline import results as results_module
    from pipeline.report import figures

    campaign, build, reference = synthetic
    reads: Counter = Counter()
    read_result = results_module.read_result  # what reads a stage's result, wherever

    def counted(path):
        full = Path(path).resolve()
        if full.suffix == ".json" and full.is_relative_to(build):
            reads[full] += 1
        return read_result(path)

    monkeypatch.setattr(results_module, "read_result", counted)
    monkeypatch.setattr(figures, "_json", counted)
    monkeypatch.setattr(figures, "RECORDING_FIGURES", 5)  # 24 recordings: the trend is drawn
    monkeypatch.chdir(build.parent)
    try:
        summary, status = _reduce_in_process(campaign, build)
        assert status == 0 and summary.reduced == 24
        results = [p for p in reads if p.parent != build]  # not the engine's own summary
        assert len(results) == 24 and set(reads[p] for p in results) == {1}
        report = (build / "reports/report.md").read_text()
        assert report.count("![") == 6  # the trend and five recordings' figures
    finally:
        shutil.rmtree(build)


@pytest.mark.slow
def test_every_damping_estimator_is_a_manifest_method(tmp_path):
    """Half power (an FRF) and the decaying-sinusoid fit (a free decay) reduce in a campaign as
    `pipeline damping --method` gives them: results.csv holds their values and intervals."""
    import pandas as pd

    from pipeline.damping.halfpower import half_power_damping
    from pipeline.io import read_frf

    campaign = tmp_path / "beam"
    campaign.mkdir()
    shutil.copy(ROOT / "raw/5.1/mode1_uncontrolled.uff", campaign / "frf.uff")
    shutil.copy(ROOT / "raw/5.2/mode1_uncontrolled_decay.uff", campaign / "decay.uff")
    (campaign / "experiments.toml").write_text(
        '[campaign]\ntitle = "methods"\n\n[[experiment]]\nid = "beam"\ntitle = "beam"\n\n'
        '[[experiment.recording]]\ncondition = "open-loop"\nkind = "frf"\nfile = "frf.uff"\n'
        'method = "half-power"\nband_hz = [4.85, 5.12]\n\n'
        '[[experiment.recording]]\ncondition = "open-loop"\nkind = "time"\nrole = "decay"\n'
        'file = "decay.uff"\nmethod = "sine-fit"\nband_hz = [0.9, 2.0]\n')
    build = tmp_path / "build"
    res = _reduce(campaign, build, "--jobs", "1")
    assert "2 reduced, 0 up to date, 0 refused" in res.stdout, res.stdout + res.stderr
    rows = pd.read_csv(build / "reports/results.csv").set_index("method")
    direct = half_power_damping(read_frf(campaign / "frf.uff"), (4.85, 5.12))
    assert rows.loc["half-power", "zeta"] == pytest.approx(direct.zeta, rel=1e-8)
    sine = rows.loc["sine-fit"]
    assert sine["zeta_ci95_lo"] <= sine["zeta"] <= sine["zeta_ci95_hi"]
    assert sine["zeta"] == pytest.approx(0.0122, rel=0.05)  # Table 5-3's uncontrolled mode 1


def _force_response_csv(path, seed=0, n=2 ** 14, fs=500.0):
    """A random-excitation test as an acquisition system writes it: time, force and an
    accelerometer of one mode (20 Hz, zeta 0.02), 1 % noise."""
    import scipy.signal as ss

    rng = np.random.default_rng(seed)
    wn = 2 * np.pi * 20.0
    b, a, _ = ss.cont2discrete(([1.0, 0, 0], [1.0, 2 * 0.02 * wn, wn ** 2]), 1 / fs, method="foh")
    x = rng.standard_normal(n + 2048)
    y = ss.lfilter(b.ravel(), a, x)[2048:]
    x = x[2048:]
    y = y + 0.01 * np.std(y) * rng.standard_normal(n)
    np.savetxt(path, np.c_[np.arange(n) / fs, x, y], delimiter=",",
               header="time_s,force [N],tip [m/s^2]", comments="", fmt="%.17g")


@pytest.mark.slow
def test_a_time_frf_recording_is_made_into_its_frf_and_reduced(tmp_path):
    """A manifest recording of force and response time data (kind time-frf, its channels and
    FRF settings): the campaign estimates its FRF as `pipeline frf` does, keeps the settings in
    its canonical CSV, and reduces it as the chain-aware stages do; a setting the estimator
    does not know is refused with the recording's line."""
    import pandas as pd

    from pipeline.io import read_frf

    campaign = tmp_path / "shaker"
    campaign.mkdir()
    _force_response_csv(campaign / "run1.csv")
    head = ('[campaign]\ntitle = "shaker"\n\n[[experiment]]\nid = "plate"\ntitle = "plate"\n\n'
            '[[experiment.recording]]\ncondition = "open-loop"\nkind = "time-frf"\n'
            'file = "run1.csv"\ninput = "force"\noutput = "tip"\nrole = "tip"\n'
            'method = "fit"\nband_hz = [15.0, 25.0]\n')
    (campaign / "experiments.toml").write_text(
        head + '\n[experiment.recording.frf]\nwindow = "hann"\ndf_hz = 0.25\n')
    build = tmp_path / "build"
    res = _reduce(campaign, build, "--jobs", "1")
    assert "1 reduced, 0 up to date, 0 refused" in res.stdout, res.stdout + res.stderr
    frf = read_frf(build / "plate/open-loop.tip.csv")
    assert frf.settings["window"] == "hann" and frf.settings["estimator"] == "h1"
    assert np.median(np.diff(frf.freq_hz)) == pytest.approx(0.25)
    out = json.loads((build / "plate/open-loop.tip.json").read_text())
    assert out["chain"]["window"] == "hann"  # the chain's resolution correction ran
    row = pd.read_csv(build / "reports/results.csv").iloc[0]
    assert row["kind"] == "time-frf" and row["zeta_ci95_lo"] <= 0.02 <= row["zeta_ci95_hi"]
    (campaign / "experiments.toml").write_text(head + '\n[experiment.recording.frf]\n'
                                                      'window = "kaiser"\n')
    bad = _reduce(campaign, build, "--jobs", "1", check=False)
    assert bad.returncode == 2
    assert "recording 1: frf: window kaiser is not one for random excitation" in bad.stderr


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["garbled", "truncated"])
def test_a_broken_state_file_is_set_aside_and_the_run_completes(small, damage):
    """A state file SQLite cannot read (bytes overwritten, or cut in half) is set aside with one
    line saying so and the campaign reduced again, to the clean run's outputs (it was
    sqlite3.DatabaseError, with a traceback, on every run)."""
    campaign, build, reference = small
    _as_built(build)
    state = build / STATE_FILE
    data = bytearray(state.read_bytes())
    if damage == "garbled":
        data[100:4000] = np.random.default_rng(3).integers(0, 256, 3900, dtype=np.uint8).tobytes()
    else:
        data = data[:len(data) // 2]
    state.write_bytes(bytes(data))
    for wal in build.glob(STATE_FILE + "-*"):
        wal.unlink()
    res = _reduce(campaign, build, "--jobs", "1")
    warnings = [line for line in res.stderr.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "set aside" in warnings[0] and "Traceback" not in res.stderr
    assert "9 reduced" in res.stdout and _outputs(build) == reference
    again = _reduce(campaign, build, "--jobs", "1")
    assert "0 reduced, 9 up to date" in again.stdout and "warning" not in again.stderr
    shutil.rmtree(build)


@pytest.mark.slow
def test_outputs_edited_garbled_or_deleted_are_made_again(small):
    """A result JSON edited by hand (zeta = 0.05) or garbled, a table, the report's figure
    deleted, and garbage in the figure cache: each output's digest is checked, so each is made
    again and the run gives the clean outputs (the edited zeta went into Table 5-1, a garbled
    result made every run exit 2, the cache's garbage went into report.html and a deleted
    figure was never drawn again)."""
    campaign, build, reference = small
    _as_built(build)
    result = next(p for p in sorted(build.rglob("*.json")) if '"zeta"' in p.read_text())
    text = result.read_text()
    result.write_text(text.replace('"zeta": 0', '"zeta": 0.05', 1))
    assert result.read_text() != text
    res = _reduce(campaign, build, "--jobs", "1")
    assert "1 reduced, 8 up to date" in res.stdout and _outputs(build) == reference
    result.write_text("{ garbled")
    (build / "reports/tables/table_5_1.md").unlink()
    figure = sorted((build / "reports/figures").glob("*.svg"))[0]
    figure.unlink()
    for cached in sorted((build / FIGURE_CACHE).glob("*.svg"))[:3]:
        cached.write_bytes(b"<svg>garbage</svg>")
    res = _reduce(campaign, build, "--jobs", "1")
    assert "1 reduced, 8 up to date" in res.stdout, res.stderr
    assert _outputs(build) == reference
    shutil.rmtree(build)


def test_a_state_that_cannot_be_written_is_one_error_line(small, tmp_path, monkeypatch, capsys):
    """A full disk while the state is written (a write wrapper that fails as SQLite does): one
    `error:` line naming the state file, exit status 2, no traceback (it was
    sqlite3.OperationalError)."""
    import sqlite3

    from pipeline.campaign import state as state_module
    from pipeline.cli import main

    campaign, _, _ = small

    def full(self, *args):
        raise sqlite3.OperationalError("database or disk is full")

    monkeypatch.setattr(state_module.State, "_record", full)
    monkeypatch.chdir(tmp_path)
    status = main(["reduce", str(campaign), "--build", str(tmp_path / "build"), "--jobs", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and err[-1].startswith("error: ") and STATE_FILE in err[-1]
    assert "disk is full" in err[-1] and not any("Traceback" in line for line in err)


@pytest.mark.slow
def test_a_run_with_a_refusal_writes_its_summary_and_make_runs_again(tmp_path):
    """Issue 35: with any refusal `make RAW=...` exited 2 and never wrote campaign.json. Now the
    summary names the refusal; make's stamp stays unwritten, so the next make reports it again
    rather than passing."""
    from pipeline.bench import campaign

    manifest = campaign.write(tmp_path / "c", 2, decays=False)
    bad = sorted((tmp_path / "c" / "frf").iterdir())[0]
    bad.write_bytes(bad.read_bytes()[:300])
    cmd = ["make", "--no-print-directory", "-C", str(ROOT), f"RAW={manifest.parent}",
           f"BUILD={tmp_path}/build", f"REPORTS={tmp_path}/reports", "BOOTSTRAP=",
           f"PIPELINE={sys.executable} -m pipeline", "JOBS=1"]
    for attempt in range(2):
        run = subprocess.run(cmd, capture_output=True, text=True, env=ENV)
        assert run.returncode == 2, run.stderr
        # the refusal names the file and the manifest entry (issue 35: sometimes only one)
        [line] = [x for x in run.stderr.splitlines() if x.startswith("error:")]
        assert line.startswith(f"error: {bad}: ") and line.endswith(
            " (recording run-0000/uncontrolled.frf)"), line
        summary = json.loads((tmp_path / "build" / SUMMARY_FILE).read_text())
        assert summary["complete"] is False and summary["recordings"] == 1
        assert len(summary["refused"]) == 1 and str(bad) in summary["refused"][0]
        assert not (tmp_path / "build" / ".reduced").exists()


@pytest.mark.slow
def test_the_pools_resource_tracker_starts_without_its_harmless_shutdown_notice():
    """A fresh clone's run once printed loky's resource-tracker notice ("There appear to be 1
    leaked semlock objects", a semaphore of a worker killed at shutdown that the tracker had
    already unlinked) after the run's one error line: the tracker starts with it filtered out,
    and the caller's environment is left as it was."""
    code = ("import os, psutil; from pipeline.campaign.pool import local_pool, TRACKER_NOTICE\n"
            "ex = local_pool(1)\n"
            "env = [c.environ().get('PYTHONWARNINGS') for c in psutil.Process().children()\n"
            "       if 'resource_tracker' in ' '.join(c.cmdline())]\n"
            "ex.shutdown(wait=True, kill_workers=True)\n"
            "print(env == [TRACKER_NOTICE], os.environ.get('PYTHONWARNINGS'))\n")
    env = {k: v for k, v in ENV.items() if k != "PYTHONWARNINGS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=ROOT, timeout=60)
    assert out.stdout.split() == ["True", "None"], out.stderr
