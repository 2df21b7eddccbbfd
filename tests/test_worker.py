"""The warm worker of make runs (pipeline/worker.py): same results, same errors, clean exits."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT
from pipeline import worker

pytestmark = pytest.mark.skipif(not hasattr(os, "fork") or not Path("/proc").is_dir(),
                                reason="the worker needs fork and Unix sockets (Linux here)")

FRF = ROOT / "raw/5.1/mode1_uncontrolled.uff"


def _env(folder: Path | None, log: Path, idle_s: float = 30.0) -> dict:
    env = {k: v for k, v in os.environ.items() if k != worker.ENV_DIR}
    if folder is not None:
        env[worker.ENV_DIR] = str(folder)
    env[worker.ENV_IDLE] = str(idle_s)
    env[worker.ENV_LOG] = str(log)
    return env


def _run(args: list[str], env: dict, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pipeline", *args], capture_output=True,
                          text=True, env=env, cwd=cwd)


def _processes_naming(text: str) -> list[int]:
    """Processes whose command line contains `text` (the worker and its children)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
                state = next(line for line in (entry / "status").read_text().splitlines()
                             if line.startswith("State:"))
            except (OSError, StopIteration):
                continue
            if text in cmd and "zombie" not in state:
                found.append(int(entry.name))
    return found


def _wait_until(predicate, timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


def _log_rows(log: Path) -> list[list[str]]:
    return [line.split(",") for line in log.read_text().splitlines()]


def _stop(folder: Path) -> None:
    """End the test's worker: removing its socket makes it exit."""
    for sock in folder.glob("*.sock"):
        sock.unlink()


def test_a_stage_in_the_worker_writes_what_a_fresh_process_writes(tmp_path):
    folder, log = tmp_path / "w", tmp_path / "stages.csv"
    for name, env in (("fresh", _env(None, log)), ("warm", _env(folder, log))):
        (tmp_path / name).mkdir()
        csv_path = tmp_path / name / "frf.csv"
        assert _run(["ingest", str(FRF), str(csv_path), "--kind", "frf"], env).returncode == 0
        res = _run(["damping", str(csv_path), "--method", "real-part", "--band", "4.4", "5.6",
                    "--json", "-o", str(tmp_path / name / "frf.json")], env)
        assert res.returncode == 0, res.stderr
        assert res.stderr == "" and res.stdout == ""
    try:
        for f in ("frf.csv", "frf.json"):
            fresh = (tmp_path / "fresh" / f).read_text().replace(str(tmp_path / "fresh"), "X")
            warm = (tmp_path / "warm" / f).read_text().replace(str(tmp_path / "warm"), "X")
            assert fresh == warm, f
        rows = _log_rows(log)
        assert [(r[0], r[3]) for r in rows] == [("ingest", "0"), ("damping", "0"),
                                                 ("ingest", "1"), ("damping", "1")]
        assert all(float(r[1]) > 0 and float(r[2]) > 10 for r in rows)  # seconds, MiB
        assert len(list(folder.glob("*.sock"))) == 1
    finally:
        _stop(folder)


def test_standard_output_and_the_working_folder_are_the_callers(tmp_path):
    folder, log = tmp_path / "w", tmp_path / "stages.csv"
    (tmp_path / "here").mkdir()
    try:
        args = ["damping", str(FRF), "--method", "real-part", "--band", "4.4", "5.6", "--json"]
        fresh, warm = _run(args, _env(None, log)), _run(args, _env(folder, log))
        assert fresh.returncode == warm.returncode == 0, warm.stderr
        assert warm.stdout == fresh.stdout and '"zeta"' in warm.stdout
        # a relative output lands in the caller's working folder, not the worker's
        res = _run(["ingest", str(FRF), "rel.csv", "--kind", "frf"], _env(folder, log),
                   cwd=tmp_path / "here")
        assert res.returncode == 0, res.stderr
        assert (tmp_path / "here" / "rel.csv").is_file()
        assert _log_rows(log)[-1][3] == "1"
    finally:
        _stop(folder)


def test_bad_input_ends_the_same_way_through_the_worker(tmp_path):
    folder, log = tmp_path / "w", tmp_path / "stages.csv"
    bad = tmp_path / "bad.uff"
    bad.write_text("    -1\n    58\nnot a dataset\n")
    cases = [["ingest", str(bad), str(tmp_path / "out.csv"), "--kind", "frf"],
             ["ingest", str(tmp_path / "missing.uff"), str(tmp_path / "out.csv")],
             ["ingest"],  # a usage error: argparse's message and status 2
             ["no-such-stage"]]
    try:
        for args in cases:
            fresh = _run(args, _env(None, log))
            warm = _run(args, _env(folder, log))
            assert warm.returncode == fresh.returncode == 2, (args, warm.stderr)
            assert warm.stderr == fresh.stderr, args
            assert warm.stdout == fresh.stdout == ""
            assert not (tmp_path / "out.csv").exists()
        lines = fresh.stderr.strip().splitlines()
        assert lines and "invalid choice" in lines[-1]
        first = _run(cases[0], _env(folder, log)).stderr
        assert first.count("\n") == 1 and first.startswith(f"error: {bad}: "), first
    finally:
        _stop(folder)


def test_the_worker_exits_when_idle_and_when_its_socket_goes(tmp_path):
    log = tmp_path / "stages.csv"
    idle = tmp_path / "idle"
    assert _run(["--version"], _env(idle, log, idle_s=0.3)).returncode == 0
    assert _wait_until(lambda: not list(idle.glob("*.sock"))), "the idle worker did not exit"
    assert _wait_until(lambda: not _processes_naming(str(idle)))

    kept = tmp_path / "kept"
    assert _run(["--version"], _env(kept, log, idle_s=600)).returncode == 0
    assert _processes_naming(str(kept)), "no worker is running"
    _stop(kept)  # what `make clean` does to build/.worker
    assert _wait_until(lambda: not _processes_naming(str(kept))), "the worker outlived its socket"


def test_an_interrupt_reaches_the_stage_and_ends_it(tmp_path):
    folder, log = tmp_path / "w", tmp_path / "stages.csv"
    env = _env(folder, log)
    env.pop("CI", None)
    try:
        assert _run(["--version"], env).returncode == 0  # the worker is up and warm
        # re-creating the recordings of raw/ takes seconds: long enough to interrupt
        proc = subprocess.Popen([sys.executable, "-m", "pipeline", "lab", "recreate",
                                 str(tmp_path / "raw")], env=env, cwd=ROOT,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        assert _wait_until(lambda: len(_processes_naming(str(folder))) == 2, 20), \
            "the stage did not start in the worker"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == -signal.SIGINT, (proc.returncode, err)
        assert "KeyboardInterrupt" in err.decode()
        assert _wait_until(lambda: len(_processes_naming(str(folder))) == 1), \
            "the stage kept running after its caller was interrupted"
    finally:
        _stop(folder)


def test_without_a_usable_folder_the_stage_runs_in_its_own_process(tmp_path):
    log = tmp_path / "stages.csv"
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    too_long = tmp_path / ("x" * 120)
    for folder in (blocker / "w", too_long):
        res = _run(["ingest", str(FRF), str(tmp_path / "out.csv"), "--kind", "frf"],
                   _env(folder, log), cwd=Path("/"))
        assert res.returncode == 0, res.stderr
    empty = _env(None, log) | {worker.ENV_DIR: ""}  # `make PIPELINE_WORKER_DIR=`
    res = _run(["ingest", str(FRF), str(tmp_path / "out.csv"), "--kind", "frf"], empty)
    assert res.returncode == 0, res.stderr
    assert [r[3] for r in _log_rows(log)] == ["0", "0", "0"]
    assert not list(blocker.parent.glob("**/*.sock"))


def test_a_worker_serves_only_callers_that_import_the_same_code(tmp_path, monkeypatch):
    src = tmp_path / "mod.py"
    src.write_text("x = 1\n")
    monkeypatch.setattr(worker, "_sources", lambda: [str(src)])
    first = worker.fingerprint()
    assert worker.fingerprint() == first
    src.write_text("x = 22\n")  # an edited source file
    assert worker.fingerprint() != first
    second = worker.fingerprint()
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")  # read by NumPy when it is imported
    assert worker.fingerprint() != second
    third = worker.fingerprint()
    monkeypatch.setenv("PIPELINE_NO_PROGRESS", "1")  # read at run time: passed per command
    assert worker.fingerprint() == third


def test_the_worker_preloads_no_lab_benchmark_or_plotting_module():
    names = worker._stage_modules()
    assert "pipeline.cli" in names and "pipeline.damping.fit" in names
    assert not [n for n in names if n.split(".")[1:2] and n.split(".")[1] in
                ("lab", "bench", "plots", "report", "worker", "__main__")]
    sources = {Path(p).relative_to(ROOT / "pipeline").as_posix() for p in worker._sources()}
    assert {"cli.py", "worker.py", "lab/beam.py"} <= sources


def test_make_without_the_worker_gives_the_same_tables(built, tmp_path):
    """Table 5-1 from fresh processes (`make PIPELINE_WORKER_DIR=`) equals the worker's."""
    out, _ = built
    target = f"{tmp_path}/reports/tables/table_5_1.csv"
    res = subprocess.run(["make", "-j2", "--no-print-directory", "-C", str(ROOT),
                          f"BUILD={tmp_path}/build", f"REPORTS={tmp_path}/reports", "BOOTSTRAP=",
                          f"PIPELINE={sys.executable} -m pipeline", "PIPELINE_WORKER_DIR=",
                          target], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    for ext in ("csv", "md", "tex"):
        fresh = (tmp_path / f"reports/tables/table_5_1.{ext}").read_bytes()
        assert fresh == (out / f"reports/tables/table_5_1.{ext}").read_bytes(), ext


def test_callers_with_options_of_their_own_or_a_shared_folder_run_the_command_themselves(
        tmp_path):
    log = tmp_path / "stages.csv"
    folder = tmp_path / "w"
    res = subprocess.run([sys.executable, "-X", "importtime", "-m", "pipeline", "--version"],
                         capture_output=True, text=True, env=_env(folder, log), cwd=ROOT)
    assert res.returncode == 0 and "import time:" in res.stderr  # its own imports, reported
    assert not list(folder.glob("*.sock"))
    shared = tmp_path / "shared"
    shared.mkdir(mode=0o777)
    shared.chmod(0o777)
    args = ["ingest", str(FRF), str(tmp_path / "out.csv"), "--kind", "frf"]
    assert _run(args, _env(shared, log)).returncode == 0
    assert not list(shared.glob("*.sock")) and _log_rows(log)[-1][3] == "0"
