"""Benchmarks of the campaign engine: `make` on raw/, campaign throughput and memory from 10 to
10^5 recordings, and a Dask cluster on this machine (1, 2 and 4 worker processes, one killed).

Every run is a real command (``make``, ``python -m pipeline reduce``, ``dask scheduler``,
``dask worker``), timed from outside; peak memory is the largest process's resident set among
the command and its descendants.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
#: The libraries a reduction imports (the bare import time the make target is measured against).
LIBRARIES = ("import numpy, scipy.signal, scipy.optimize, scipy.linalg, scipy.stats, pandas, "
             "matplotlib.figure, matplotlib.backends.backend_agg, pyuff, filterpy.kalman")
ENV = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1",
           PIPELINE_NO_PROGRESS="1")


#: Runs its arguments as a command that the kernel kills when the process that started it dies
#: (PR_SET_PDEATHSIG survives the exec), or not at all where that process died already: a
#: scheduler, a worker or a campaign started by a benchmark killed with -9 goes with it.
DIES_WITH_PARENT = ("import ctypes, os, signal, sys\n"
                    "parent = int(sys.argv[1])\n"
                    "ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))\n"
                    "if os.getppid() != parent:\n"
                    "    os._exit(1)\n"
                    "os.execvp(sys.argv[2], sys.argv[2:])\n")


def dies_with_parent(cmd: list) -> list:
    """`cmd` started so that it dies with this process (:data:`DIES_WITH_PARENT`; Linux).

    Parameters
    ----------
    cmd : list
        The command.

    Returns
    -------
    list
        The command to start instead.
    """
    return [sys.executable, "-c", DIES_WITH_PARENT, str(os.getpid()), *map(str, cmd)]


def measured(cmd: list, cwd: Path | None = None) -> tuple[float, float]:
    """Wall time (s) and the largest peak RSS (MiB) of `cmd` and its waited-for descendants.

    Parameters
    ----------
    cmd : list
        The command.
    cwd : Path, optional
        Its working folder.

    Returns
    -------
    wall_s : float
    rss_mib : float
    """
    helper = ("import os, resource, subprocess, sys, time\n"
              "t = time.perf_counter()\n"
              "r = subprocess.run([sys.executable, '-c', sys.argv[1], str(os.getpid())] + "
              "sys.argv[2:], stdout=subprocess.DEVNULL)\n"
              "w = time.perf_counter() - t\n"
              "print(w, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0)\n"
              "sys.exit(r.returncode)\n")
    out = subprocess.run(dies_with_parent([sys.executable, "-c", helper, DIES_WITH_PARENT,
                                           *map(str, cmd)]), capture_output=True,
                         text=True, env=ENV, cwd=cwd)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed: {out.stderr[-2000:]}")
    wall, rss = out.stdout.split()
    return float(wall), float(rss)


def import_time_s(repeats: int = 5) -> float:
    """Median wall time of a fresh interpreter importing the libraries.

    Parameters
    ----------
    repeats : int
        Fresh interpreters timed.

    Returns
    -------
    float
        s.
    """
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", LIBRARIES], check=True, env=ENV)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def _outputs(build: Path) -> str:
    """One digest of every output below `build` (not the engine's state and summary)."""
    h = hashlib.sha256()
    for p in sorted(build.rglob("*")):
        if p.is_file() and not p.name.startswith(".campaign.sqlite") and p.name != "campaign.json":
            h.update(str(p.relative_to(build)).encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


#: The issue's target: `make` from an empty build folder at most this many times the bare import
#: time of the libraries.
MAKE_TARGET_X = 3.0


def make_rows() -> list[dict]:
    """`make` on raw/ from an empty build folder, against the bare import time.

    Returns
    -------
    list of dict
        Rows of the part's CSV.
    """
    imports = import_time_s()
    rows = [{"what": "bare import of the libraries (fresh interpreter, median of 5)",
             "wall_s": f"{imports:.3f}", "x_import": "1.00"}]
    with tempfile.TemporaryDirectory() as tmp:
        def make(*jobs: str) -> list:
            return ["make", *jobs, "--no-print-directory", "-C", ROOT, f"BUILD={tmp}/build",
                    f"REPORTS={tmp}/reports", "BOOTSTRAP=", f"PIPELINE={sys.executable} -m pipeline"]

        for jobs in ("-j1", "-j2", ""):
            shutil.rmtree(Path(tmp) / "build", ignore_errors=True)
            wall, rss = measured(make(*([jobs] if jobs else [])))
            what = (f"make {jobs}" if jobs else
                    f"make (the default: a worker per CPU, {os.cpu_count()} here)")
            row = {"what": f"{what}, empty build folder", "wall_s": f"{wall:.3f}",
                   "x_import": f"{wall / imports:.2f}", "peak_rss_mib": f"{rss:.0f}"}
            if not jobs:
                row["target"] = ("PASS" if wall / imports <= MAKE_TARGET_X else "FAIL") + \
                    f" (at most {MAKE_TARGET_X:g} x the bare import time)"
            rows.append(row)
        cmd = make("-j2")
        wall, rss = measured(cmd)
        rows.append({"what": "make -j2, nothing to do", "wall_s": f"{wall:.3f}",
                     "x_import": f"{wall / imports:.2f}", "peak_rss_mib": f"{rss:.0f}"})
        (Path(tmp) / "build/.reduced").unlink()  # make must run the engine: all up to date
        wall, rss = measured(cmd)
        rows.append({"what": "make -j2, engine finds every result up to date",
                     "wall_s": f"{wall:.3f}", "x_import": f"{wall / imports:.2f}",
                     "peak_rss_mib": f"{rss:.0f}"})
    return rows


def estimator_ms(campaign: Path, n: int = 40) -> dict[str, float]:
    """Median time (ms, one thread) of the estimator alone on a campaign's records: the fit of
    an FRF and the log decrement of a decay, as the stage function runs them.

    Parameters
    ----------
    campaign : Path
        A campaign's manifest.
    n : int
        Records timed.

    Returns
    -------
    dict of str to float
        ms per fit and per decrement.
    """
    from pipeline import stages
    from pipeline.io import read_record

    out = {}
    for kind, folder, method, band in (("frf", "frf", "fit", (4.6, 5.39)),
                                       ("time", "decay", "log-decrement", (0.9, 2.0))):
        files = sorted((campaign / folder).glob("*.uff"))[:n]
        if not files:
            continue
        times = []
        for f in files:
            rec = read_record(f, kind)
            t = time.perf_counter()
            stages.damping(rec, file=str(f), method=method, band_hz=band)
            times.append(time.perf_counter() - t)
        out[method] = 1e3 * statistics.median(times)
    return out


#: The issue's targets for a campaign: a recording's overhead at most this many times its
#: estimator's own time (at 10^4 recordings and more) ...
OVERHEAD_TARGET_X = 2.0
#: ... and the peak memory growing by at most this many KiB per recording over the smallest
#: campaign's (issue 34: the engine keeps its pending jobs in memory rather than in a packed
#: temporary file of its own).
PEAK_KIB_PER_RECORDING = 2.0


def campaign_rows(sizes: list[int], mixed_max: int, jobs: int = 2) -> list[dict]:
    """Throughput and memory of `pipeline reduce --jobs 2`: FRF campaigns of every size in
    `sizes` and campaigns of FRFs and decays up to `mixed_max` recordings of each.

    Parameters
    ----------
    sizes : list of int
        Campaign sizes of FRFs.
    mixed_max : int
        Largest mixed campaign.
    jobs : int
        Worker processes.

    Returns
    -------
    list of dict
        Rows of the part's CSV.
    """
    from pipeline.bench import campaign as camp

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for decays in (False, True):
            prev = smallest = first = None
            for n in sizes:
                if decays and n > mixed_max:
                    continue
                raw = Path(tmp) / f"c{n}"
                camp.write(raw, n, decays=decays, distinct=1000)
                # the estimator is timed just before each campaign: this machine's speed drifts
                # by a quarter over minutes, and an estimator timed once, at another speed,
                # would move the overhead by as much
                est = estimator_ms(raw)
                own = est["fit"] + (est["log-decrement"] if decays else 0.0)
                own /= 2 if decays else 1  # mean estimator time per recording
                build = Path(tmp) / "build"
                wall, rss = measured([sys.executable, "-m", "pipeline", "reduce", raw, "--build",
                                      build, "--jobs", str(jobs)], cwd=Path(tmp))
                count = 2 * n if decays else n
                row = {"what": "fits and log decrements" if decays else "fits",
                       "recordings": str(count), "jobs": str(jobs), "wall_s": f"{wall:.2f}",
                       "per_recording_ms": f"{1e3 * wall / count:.2f}",
                       "estimator_ms": f"{own:.2f}", "peak_rss_mib": f"{rss:.0f}"}
                if smallest is None:
                    smallest, first = rss, count
                row["peak_x_smallest"] = f"{rss / smallest:.3f}"
                verdicts = []
                if prev is not None:  # the marginal cost: startup cancels out
                    marginal = 1e3 * (wall - prev[1]) / (count - prev[0])
                    # the estimator's time over both runs the marginal spans
                    both = (own + prev[2]) / 2
                    overhead = (marginal * jobs - both) / both
                    row["marginal_ms"] = f"{marginal:.2f}"
                    row["overhead_x_estimator"] = f"{overhead:.2f}"
                    if count >= 10 ** 4:
                        verdicts.append(("PASS" if overhead <= OVERHEAD_TARGET_X else "FAIL") +
                                        f" overhead (at most {OVERHEAD_TARGET_X:g} x)")
                if n == max(m for m in sizes if not decays or m <= mixed_max) and prev:
                    grown_kib = 1024 * (rss - smallest) / (count - first)
                    row["peak_kib_per_recording"] = f"{grown_kib:.3f}"
                    verdicts.append(("PASS" if grown_kib <= PEAK_KIB_PER_RECORDING else "FAIL") +
                                    f" peak growth (at most {PEAK_KIB_PER_RECORDING:g} KiB per "
                                    "recording over the smallest campaign's)")
                if verdicts:
                    row["target"] = "; ".join(verdicts)
                rows.append(row)
                prev = (count, wall, own)
                shutil.rmtree(build)
                shutil.rmtree(raw)
    return rows


class Cluster:
    """A Dask scheduler and `workers` single-threaded worker processes (one nanny each) on
    127.0.0.1, started with the ``dask`` command line as a user would."""

    def __init__(self, folder: Path, workers: int):
        self.folder, self.n = folder, workers
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> "Cluster":
        file = self.folder / "scheduler.json"
        self.procs.append(subprocess.Popen(dies_with_parent(
            [BIN / "dask", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", file]), cwd=self.folder, env=ENV,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        for _ in range(300):
            if file.is_file() and file.stat().st_size:
                break
            time.sleep(0.1)
        self.address = json.loads(file.read_text())["address"]
        for k in range(self.n):
            self.procs.append(subprocess.Popen(dies_with_parent(
                [BIN / "dask", "worker", self.address, "--nthreads", "1", "--no-dashboard",
                 "--host", "127.0.0.1", "--local-directory", self.folder / f"w{k}"]),
                cwd=self.folder, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(self.address, timeout=30) as client:
            client.wait_for_workers(self.n, timeout=120)
        return self

    def kill_one_worker(self) -> None:
        """SIGKILL the worker process under the first nanny (the nanny starts a new one)."""
        import psutil

        nanny = psutil.Process(self.procs[1].pid)
        victims = [c for c in nanny.children() if "resource_tracker" not in " ".join(c.cmdline())]
        victims[0].kill()

    def __exit__(self, *exc) -> None:
        for p in self.procs[::-1]:
            p.terminate()
        for p in self.procs:
            p.wait(timeout=60)


def cluster_rows(n: int, worker_counts: tuple[int, ...] = (1, 2, 4)) -> list[dict]:
    """A campaign of `n` fits and `n` log decrements on a local pool and on Dask clusters of 1,
    2 and 4 workers: wall time, throughput, and whether the outputs are the local pool's byte for
    byte; then the 2-worker cluster with one worker killed mid-campaign.

    Parameters
    ----------
    n : int
        Recordings of each kind.
    worker_counts : tuple of int
        Cluster sizes.

    Returns
    -------
    list of dict
        Rows of the part's CSV.
    """
    from pipeline.bench import campaign as camp

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        raw = tmp / "campaign"
        camp.write(raw, n, distinct=1000)
        build = tmp / "build"
        base = [sys.executable, "-m", "pipeline", "reduce", raw, "--build", build]
        wall, _ = measured(base + ["--jobs", "2"], cwd=tmp)
        reference = _outputs(build)
        rows.append({"what": "local pool", "workers": "2", "recordings": str(2 * n),
                     "wall_s": f"{wall:.2f}", "recordings_per_s": f"{2 * n / wall:.1f}",
                     "identical_to_local": "reference"})
        shutil.rmtree(build)
        for workers in worker_counts:
            folder = tmp / f"dask{workers}"
            folder.mkdir()
            with Cluster(folder, workers) as cluster:
                wall, _ = measured(base + ["--scheduler", cluster.address], cwd=tmp)
                same = _outputs(build) == reference
                rows.append({"what": "dask cluster", "workers": str(workers),
                             "recordings": str(2 * n), "wall_s": f"{wall:.2f}",
                             "recordings_per_s": f"{2 * n / wall:.1f}",
                             "identical_to_local": "yes" if same else "NO"})
                shutil.rmtree(build)
                if workers == 2:
                    build.mkdir()
                    proc = subprocess.Popen(dies_with_parent(
                        base + ["--scheduler", cluster.address]), cwd=tmp,
                                            env=ENV, stdout=subprocess.DEVNULL,
                                            stderr=subprocess.PIPE, text=True)
                    t = time.perf_counter()
                    while len(list(build.rglob("*.json"))) < n // 4 and proc.poll() is None:
                        time.sleep(0.01)
                    done_at_kill = len(list(build.rglob("*.json")))
                    cluster.kill_one_worker()
                    _, err = proc.communicate(timeout=3600)
                    wall = time.perf_counter() - t
                    same = proc.returncode == 0 and _outputs(build) == reference
                    rows.append({"what": f"dask cluster, one worker killed after {done_at_kill} "
                                 "results", "workers": "2", "recordings": str(2 * n),
                                 "wall_s": f"{wall:.2f}", "recordings_per_s": f"{2 * n / wall:.1f}",
                                 "identical_to_local": "yes" if same else f"NO ({err[-200:]})"})
                    shutil.rmtree(build)
    return rows
