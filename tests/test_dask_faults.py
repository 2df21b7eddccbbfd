"""A real Dask cluster on 127.0.0.1 that fails under the campaign engine: the scheduler killed
mid-run, and the last worker (no nanny) killed. Each ends in one ``error:`` line naming the
scheduler, exit status 2 (issue 34: three tracebacks of CancelledError; minutes of silence)."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time

import pytest
from pathlib import Path

from test_campaign import ENV, _synthetic_campaign

BIN = Path(sys.executable).parent


def _scheduler(folder: Path):
    file = folder / "scheduler.json"
    proc = subprocess.Popen([BIN / "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                             "--no-dashboard", "--scheduler-file", file], cwd=folder, env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(300):
        if file.is_file() and file.stat().st_size:
            break
        time.sleep(0.1)
    return proc, json.loads(file.read_text())["address"]


def _worker(folder: Path, address: str, *extra: str):
    proc = subprocess.Popen([BIN / "dask", "worker", address, "--nthreads", "1",
                             "--no-dashboard", "--host", "127.0.0.1", "--local-directory",
                             folder / "w", *extra], cwd=folder, env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    from distributed import Client

    with Client(address, timeout=30) as client:
        client.wait_for_workers(1, timeout=120)
    return proc


def _when_results(build: Path, n: int, action) -> threading.Thread:
    def watch():
        deadline = time.monotonic() + 120
        while len(list(build.rglob("*.json"))) < n and time.monotonic() < deadline:
            time.sleep(0.005)
        action()

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


@pytest.mark.slow
def test_a_scheduler_killed_mid_run_is_one_error_line(tmp_path):
    campaign = _synthetic_campaign(tmp_path / "campaign", 30)
    scheduler, address = _scheduler(tmp_path)
    worker = _worker(tmp_path, address)
    build = tmp_path / "build"
    try:
        run = subprocess.Popen([sys.executable, "-m", "pipeline", "reduce", str(campaign),
                                "--build", str(build), "--scheduler", address], env=ENV,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _when_results(build, 3, scheduler.kill).join(timeout=150)
        out, err = run.communicate(timeout=120)
    finally:
        for p in (worker, scheduler):
            p.kill()
            p.wait()
    assert run.returncode == 2
    assert err.strip().splitlines() == [f"error: {address}: the Dask scheduler was lost during "
                                        f"the run (CancelledError); what was reduced is kept, "
                                        "rerun to resume"], err


@pytest.mark.slow
def test_a_cluster_that_loses_its_last_worker_ends_with_an_error(tmp_path, monkeypatch):
    from pipeline.campaign import pool, reduce_campaign
    from pipeline.errors import InputError

    monkeypatch.setattr(pool, "NO_WORKER_S", 3.0)
    campaign = _synthetic_campaign(tmp_path / "campaign", 30)
    scheduler, address = _scheduler(tmp_path)
    worker = _worker(tmp_path, address, "--no-nanny")
    build = tmp_path / "build"
    try:
        _when_results(build, 3, worker.kill)
        t = time.monotonic()
        try:
            with open("/dev/null", "w") as quiet:
                reduce_campaign(campaign, build=str(build), scheduler=address, stream=quiet)
        except InputError as err:
            message = str(err)
        else:
            message = ""
        waited = time.monotonic() - t
    finally:
        for p in (worker, scheduler):
            p.kill()
            p.wait()
    assert message == (f"{address}: the Dask cluster has had no worker for 3 s; start workers, "
                       "then rerun to resume")
    assert waited < 60
