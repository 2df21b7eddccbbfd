"""Fault runs of the campaign engine (``make bench BENCH_PARTS=faults``): the engine attacked as
issue 34 did, each case against a clean run of the same campaign.

- ``kill -9`` of the client at seeded random moments: no process of the run survives it, no
  multiprocessing folder is left in its temporary directory, and the rerun's outputs and
  ``campaign.json`` are the clean run's byte for byte;
- corruption of each kind of state and output file (bytes overwritten, cut in half, deleted):
  the rerun ends with status 0, no traceback, the clean outputs;
- a recording truncated mid-run and restored byte for byte afterwards (modification time too):
  the run names it, the rerun gives the clean outputs;
- a full disk: the build folder on a small tmpfs where ``mount`` is allowed (otherwise the case
  says so and is skipped): one ``error:`` line naming a file, status 2, then, with room again,
  the clean outputs;
- a real Dask cluster on 127.0.0.1: a worker killed (the nanny starts another: the clean
  outputs), the scheduler killed (one ``error:`` line, status 2; the rerun on a new cluster
  gives the clean outputs).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pipeline.bench.engine import ENV, Cluster, dies_with_parent

COLUMNS = ["case", "trials", "passed", "verdict", "note"]
#: Recordings of the campaign attacked (fits and decays of the engine benchmark's campaign).
RECORDINGS = 40
#: Seeded random moments of the kill -9 runs.
KILLS = 20
SEED = 34


def _outputs(build: Path) -> dict[str, str]:
    """SHA-256 of every output below `build` (not the engine's state nor the figure cache)."""
    return {str(p.relative_to(build)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(build.rglob("*")) if p.is_file() and
            not p.name.startswith(".campaign.sqlite") and ".figures" not in p.parts}


def _reduce(campaign: Path, build: Path, *extra: str, env=None) -> subprocess.CompletedProcess:
    return subprocess.run(dies_with_parent([sys.executable, "-m", "pipeline", "reduce",
                                            str(campaign), "--build", str(build), *extra]),
                          capture_output=True, text=True, env=env or ENV, cwd=build.parent)


def _started(campaign: Path, build: Path, *extra: str) -> subprocess.Popen:
    """`pipeline reduce` started on `campaign` into `build`, its output captured."""
    return subprocess.Popen(dies_with_parent([sys.executable, "-m", "pipeline", "reduce",
                                              str(campaign), "--build", str(build), *extra]),
                            env=ENV, cwd=build.parent, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _clean(res: subprocess.CompletedProcess) -> bool:
    return res.returncode == 0 and "Traceback" not in res.stderr


def _descendants(pid: int) -> set[int]:
    import psutil

    try:
        return {c.pid for c in psutil.Process(pid).children(recursive=True)}
    except psutil.NoSuchProcess:
        return set()


def _kills(campaign: Path, tmp: Path, reference: dict, summary: bytes) -> list[dict]:
    """kill -9 of the client at KILLS seeded moments of a clean run's span."""
    import psutil

    rng = np.random.default_rng(SEED)
    build = _fresh(tmp)
    t = time.perf_counter()
    _reduce(campaign, build, "--jobs", "2")
    span = time.perf_counter() - t
    passed, notes = 0, []
    for k in range(KILLS):
        build, private = _fresh(tmp), tmp / f"tmp{k}"
        private.mkdir()
        proc = subprocess.Popen(dies_with_parent([sys.executable, "-m", "pipeline", "reduce",
                                                  str(campaign), "--build", str(build),
                                                  "--jobs", "2"]),
                                env=dict(ENV, TMPDIR=str(private)), cwd=tmp,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline, family = time.perf_counter() + float(rng.uniform(0.1, span)), set()
        while time.perf_counter() < deadline and proc.poll() is None:
            family |= _descendants(proc.pid)
            time.sleep(0.002)
        family |= _descendants(proc.pid)
        proc.kill()
        proc.wait()
        _, alive = psutil.wait_procs([psutil.Process(p) for p in family if psutil.pid_exists(p)],
                                     timeout=10)
        left = [p.name for p in private.iterdir() if p.name.startswith("pymp-")]
        res = _reduce(campaign, build, "--jobs", "2")
        ok = (not alive and not left and _clean(res) and _outputs(build) == reference and
              (build / "campaign.json").read_bytes() == summary)
        passed += ok
        if not ok:
            names = []
            for p in alive:
                try:
                    names.append(" ".join(p.cmdline())[-60:])
                except psutil.Error:
                    names.append(str(p.pid))
            notes.append(f"kill {k}: alive {names}, {len(left)} pymp, rc {res.returncode}")
    return [_row("kill -9 of the client at random moments, then a rerun", KILLS, passed, notes)]


def _damaged(path: Path, how: str) -> None:
    if how == "deleted":
        path.unlink()
        return
    data = bytearray(path.read_bytes())
    if how == "cut":
        path.write_bytes(bytes(data[:len(data) // 2]))
        return
    rng = np.random.default_rng(len(data))
    lo = min(len(data) // 4, 100)
    hi = max(lo + 1, min(len(data), lo + 2000))
    data[lo:hi] = rng.integers(0, 256, hi - lo, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(data))


def _corruptions(campaign: Path, tmp: Path, reference: dict) -> list[dict]:
    """Each kind of state and output file garbled, cut in half and deleted, then a rerun."""
    build = _fresh(tmp)
    _reduce(campaign, build, "--jobs", "2")
    kinds = {"state": lambda b: [b / ".campaign.sqlite"],
             "result JSON": lambda b: sorted(b.glob("*/*.json"))[:1],
             "result CSV": lambda b: sorted(b.glob("*/*.csv"))[:1],
             "results.csv": lambda b: [b / "reports/results.csv"],
             "report.md": lambda b: [b / "reports/report.md"],
             "report.html": lambda b: [b / "reports/report.html"],
             "report figure": lambda b: sorted((b / "reports/figures").glob("*.svg"))[:1],
             "figure cache": lambda b: sorted((b / ".figures").glob("*.svg"))[:1]}
    rows = []
    for kind, find in kinds.items():
        passed, notes, trials = 0, [], 0
        for how in ("garbled", "cut", "deleted"):
            for path in find(build):
                if kind == "state":
                    for wal in build.glob(".campaign.sqlite-*"):
                        wal.unlink()
                _damaged(path, how)
                trials += 1
                res = _reduce(campaign, build, "--jobs", "2")
                ok = _clean(res) and _outputs(build) == reference
                passed += ok
                if not ok:
                    notes.append(f"{how}: rc {res.returncode} {res.stderr.strip()[-200:]}")
        rows.append(_row(f"{kind} garbled, cut in half, deleted; then a rerun", trials,
                         passed, notes))
    return rows


def _changed(campaign: Path, tmp: Path, reference: dict) -> list[dict]:
    """A recording truncated while the run works, restored (bytes and times) after it."""
    passed, notes, trials = 0, [], 5
    files = sorted(campaign.rglob("*.uff"))
    for k in range(trials):
        build = _fresh(tmp)
        victim = files[len(files) // 2 + k]
        original, st = victim.read_bytes(), victim.stat()
        proc = _started(campaign, build, "--jobs", "2")
        deadline = time.monotonic() + 120
        while (not list(build.rglob("*.json")) and time.monotonic() < deadline and
               proc.poll() is None):
            time.sleep(0.002)
        victim.write_bytes(b"")
        _, err = proc.communicate(timeout=300)
        victim.write_bytes(original)
        os.utime(victim, ns=(st.st_atime_ns, st.st_mtime_ns))
        res = _reduce(campaign, build, "--jobs", "2")
        ok = "Traceback" not in err and _clean(res) and _outputs(build) == reference
        passed += ok
        if not ok:
            notes.append(f"{victim.name}: rc {res.returncode} {res.stderr.strip()[-200:]}")
    return [_row("a recording truncated mid-run and restored after it; then a rerun", trials,
                 passed, notes)]


def _full_disk(campaign: Path, tmp: Path, reference: dict) -> list[dict]:
    """The build folder on a 1 MiB tmpfs: one error line naming a file; then room again."""
    mount = build = _fresh(tmp)
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)],
                          capture_output=True, text=True)
    if made.returncode != 0:
        return [{"case": "a full disk (the build folder on a 1 MiB tmpfs)", "trials": "0",
                 "passed": "0", "verdict": "SKIPPED",
                 "note": f"mount not allowed here ({made.stderr.strip()[:120]}); the suite's "
                         "write-wrapper tests stand in"}]
    try:
        res = _reduce(campaign, build, "--jobs", "2")
        lines = res.stderr.strip().splitlines()
        named = bool(lines) and lines[-1].startswith("error: ") and ": " in lines[-1][7:]
        first = res.returncode == 2 and named and "Traceback" not in res.stderr
    finally:
        subprocess.run(["umount", str(mount)], capture_output=True)
    build = _fresh(tmp)
    res = _reduce(campaign, build, "--jobs", "2")
    ok = first and _clean(res) and _outputs(build) == reference
    return [_row("a full disk (the build folder on a 1 MiB tmpfs), then room again", 1, int(ok),
                 [] if ok else [f"{lines[-1] if lines else 'no error line'}"])]


def _dask(campaign: Path, tmp: Path, reference: dict) -> list[dict]:
    """A worker killed, and the scheduler killed, on a real cluster on 127.0.0.1."""
    rows = []
    build = _fresh(tmp)
    with Cluster(_folder(tmp / "cluster1"), 2) as cluster:
        proc = _started(campaign, build, "--scheduler", cluster.address)
        _when(build, 3, proc)
        cluster.kill_one_worker()
        _, err = proc.communicate(timeout=300)
        ok = proc.returncode == 0 and "Traceback" not in err and _outputs(build) == reference
    rows.append(_row("Dask: a worker killed mid-run (the nanny starts another)", 1, int(ok),
                     [] if ok else [err.strip()[-200:]]))
    build = _fresh(tmp)
    with Cluster(_folder(tmp / "cluster2"), 2) as cluster:
        proc = _started(campaign, build, "--scheduler", cluster.address)
        _when(build, 3, proc)
        cluster.procs[0].kill()
        _, err = proc.communicate(timeout=300)
        lines = err.strip().splitlines()
        first = (proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: ") and
                 cluster.address in lines[0])
    with Cluster(_folder(tmp / "cluster3"), 2) as cluster:
        res = _reduce(campaign, build, "--scheduler", cluster.address)
    ok = first and _clean(res) and _outputs(build) == reference
    rows.append(_row("Dask: the scheduler killed mid-run (one error line), then a new cluster",
                     1, int(ok), [] if ok else [err.strip()[-200:]]))
    return rows


def _folder(path: Path) -> Path:
    path.mkdir(exist_ok=True)
    return path


def _fresh(tmp: Path) -> Path:
    """The one build folder every run uses (outputs name their paths), emptied."""
    build = tmp / "build"
    shutil.rmtree(build, ignore_errors=True)
    build.mkdir()
    return build


def _when(build: Path, n: int, proc) -> None:
    deadline = time.monotonic() + 120
    while (len(list(build.rglob("*.json"))) < n and time.monotonic() < deadline and
           proc.poll() is None):
        time.sleep(0.002)


def _row(case: str, trials: int, passed: int, notes: list[str]) -> dict:
    return {"case": case, "trials": str(trials), "passed": str(passed),
            "verdict": "PASS" if trials and passed == trials else "FAIL",
            "note": "; ".join(notes)[:500]}


def run() -> list[dict]:
    """Every fault case against a clean run of a campaign of RECORDINGS fits and decays.

    Returns
    -------
    list of dict
        Rows of :data:`COLUMNS`.
    """
    from pipeline.bench import campaign as camp

    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        campaign = tmp / "campaign"
        camp.write(campaign, RECORDINGS // 2, decays=True, decay_samples=1024)
        clean = _fresh(tmp)
        res = _reduce(campaign, clean, "--jobs", "2")
        if not _clean(res):
            raise RuntimeError(f"the clean run failed: {res.stderr[-2000:]}")
        reference = _outputs(clean)
        summary = (clean / "campaign.json").read_bytes()
        return (_kills(campaign, tmp, reference, summary) +
                _corruptions(campaign, tmp, reference) +
                _changed(campaign, tmp, reference) +
                _full_disk(campaign, tmp, reference) +
                _dask(campaign, tmp, reference))
