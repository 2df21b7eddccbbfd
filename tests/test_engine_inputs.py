"""What the campaign engine is given that it must refuse in one line, before any work: names
and sizes (issue 34, item 6, and the non-UTF-8 folder of item 5)."""

from __future__ import annotations

import os
import shutil
import time

from conftest import ROOT
from pipeline.cli import main

BAD = ROOT / "tests/data/bad"


def _campaign(tmp_path, file: str = "5.1/m.uff"):
    folder = tmp_path / "campaign"
    folder.mkdir()
    text = (BAD / "manifest_missing_file/experiments.toml").read_text()
    (folder / "experiments.toml").write_text(text.replace("5.1/lost.uff", file))
    (folder / "5.1").mkdir()
    return folder


def test_a_fifo_named_as_a_recording_is_named_as_one(tmp_path, capsys):
    """A named pipe where the recording should be (it was reported as "does not exist", and
    reading it would block)."""
    folder = _campaign(tmp_path)
    os.mkfifo(folder / "5.1/m.uff")
    assert main(["reduce", str(folder), "--build", str(tmp_path / "build")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"error: {folder}/experiments.toml: file '5.1/m.uff' named by the manifest is "
                   "a FIFO (named pipe), not a file of data"]


def test_a_file_beyond_the_readers_limit_is_refused_before_it_is_hashed(tmp_path, capsys,
                                                                         monkeypatch):
    """A 2 GB recording (sparse: no disk used) is refused by its size, never read (it was hashed
    in full first, 40 s)."""
    from pipeline import digest

    folder = _campaign(tmp_path)
    with open(folder / "5.1/m.uff", "wb") as f:
        f.truncate(2 * 1024 ** 3)
    hashed = []
    sha256 = digest.file_sha256
    monkeypatch.setattr(digest, "file_sha256", lambda p: hashed.append(str(p)) or sha256(p))
    t = time.perf_counter()
    assert main(["reduce", str(folder), "--build", str(tmp_path / "build"), "--jobs", "1"]) == 2
    assert time.perf_counter() - t < 10
    assert not [p for p in hashed if p.endswith("m.uff")]
    err = capsys.readouterr().err
    assert f"error: {folder}/5.1/m.uff: file is {2 * 1024 ** 3} bytes, more than the " in err
    assert "Traceback" not in err


def test_a_campaign_folder_whose_name_is_not_utf8_is_one_error_line(tmp_path, capsys,
                                                                    monkeypatch):
    """A folder named in bytes that are not UTF-8 (it was UnicodeEncodeError in the state)."""
    folder = _campaign(tmp_path)
    shutil.copy(BAD / "good.uff", folder / "5.1/m.uff")
    odd = os.fsdecode(bytes(tmp_path) + b"/camp\xff")
    os.rename(folder, odd)
    monkeypatch.chdir(tmp_path)
    assert main(["reduce", os.fsdecode(b"camp\xff"), "--jobs", "1"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == ["error: camp\\xff: the campaign folder's name is not UTF-8 text; rename it"]


def test_a_pool_that_keeps_losing_workers_ends_in_one_error_line(monkeypatch):
    """Every pool loses its worker (loky's TerminatedWorkerError): after POOL_RESTARTS new
    pools the run ends with an InputError, the CLI's one line (it was RuntimeError with a
    traceback)."""
    from concurrent.futures import Future

    import pytest
    from loky.process_executor import TerminatedWorkerError

    from pipeline.campaign import pool
    from pipeline.errors import InputError

    started = []

    class Dying:
        def __init__(self):
            started.append(self)

        def submit(self, fn, *args):
            fut = Future()
            fut.set_exception(TerminatedWorkerError("a worker was killed"))
            return fut

        def shutdown(self, **kwargs):
            pass

    monkeypatch.setattr(pool, "local_pool", lambda jobs: Dying())
    with pytest.raises(InputError, match=r"lost a worker 4 times \(TerminatedWorkerError"):
        list(pool.Workers(2).run(iter(["a", "b", "c"]), 3))
    assert len(started) == pool.POOL_RESTARTS + 1


def test_the_engine_starts_no_thread_of_its_own():
    """The engine's background import thread imported scipy.ndimage beside the main thread
    (KeyError: 'scipy' under load): the pool's libraries own every thread and process."""
    for path in sorted((ROOT / "pipeline/campaign").glob("*.py")):
        text = path.read_text(encoding="utf-8")
        assert "threading" not in text and "Thread(" not in text, path.name


def test_a_task_runs_the_numerical_libraries_on_one_thread(monkeypatch):
    """A task reduces its jobs with every BLAS / OpenMP pool at one thread, on a Dask worker
    (whose threads would each start one per core) as in the local pool's workers."""
    from threadpoolctl import threadpool_info, threadpool_limits

    from pipeline.campaign import pool

    monkeypatch.setattr(pool, "reduce_job",
                        lambda job: {i["num_threads"] for i in threadpool_info()})
    with threadpool_limits(limits=2):
        assert pool.reduce_jobs([None]) == [{1}]
        assert {i["num_threads"] for i in threadpool_info()} == {2}  # restored after the task
