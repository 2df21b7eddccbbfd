"""The campaign engine: ``pipeline reduce CAMPAIGN [--build DIR] [--jobs N] [--scheduler ADDRESS]``.

One process reads the manifest once, finds the recordings whose results are missing or out of
date, reduces them on a pool of workers, then builds the tables and the report. A recording is
the unit of work (:class:`Job`): a worker reads its raw file, ingests it, reduces it by the
manifest's method (:mod:`pipeline.stages`, as the per-stage commands do) and returns the texts of
its outputs; this process writes every output atomically and records, in a small SQLite state
file in the build folder, the digest each result was computed from. A killed worker or client
therefore loses nothing, and a rerun picks up where it stopped.

Up to date means: the same digest, over the content of the job's input files (SHA-256, cached
by size and modification time), its manifest entry, the paths its outputs name, and the
reduction's code and library versions (:func:`pipeline.digest.code_digest`). A table is rebuilt
when the digests of its inputs change; the report when anything it shows changed.

The pool is a :class:`concurrent.futures.Executor`: by default a local process pool (start
method ``forkserver`` with the numerical libraries preloaded, so that every worker starts warm and
none is forked from a process with threads); with ``scheduler`` a Dask distributed cluster
(:meth:`distributed.Client.get_executor`, the same interface). Workers of a cluster must see the
campaign folder at the same path (shared storage); only the client writes.
"""

from __future__ import annotations

import functools
import importlib
import json
import os
import sqlite3
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from hashlib import sha256
from pathlib import Path
from typing import Iterator

from pipeline import manifest as manifest_module
from pipeline.errors import InputError, located
from pipeline.manifest import Experiment, Manifest, Recording

#: The campaign's results, one row per recording, mode and method (below REPORTS).
RESULTS_FILE = "results.csv"
#: Table name -> output base below REPORTS/tables.
TABLE_FILES = {"4-1": "table_4_1", "4-2": "table_4_2", "4-3": "table_4_3", "4-4": "table_4_4",
               "4-5": "table_4_5", "5-1": "table_5_1", "5-2": "table_5_2", "5-3": "table_5_3",
               "6-1": "table_6_1", "6-2": "table_6_2", "6-3": "table_6_3",
               "methods": "damping_methods"}
#: Methods whose recordings the damping-methods comparison reduces again by every method.
COMPARED = ("fit", "real-part", "log-decrement")
#: Kinds read as they are by the tables (no reduction).
REFERENCE_KINDS = ("listing", "parameters")
#: Modules a local worker imports before its first job (the forkserver preloads them).
PRELOAD = ["pipeline.stages", "pipeline.io", "pipeline.io.uff", "pipeline.io.csv",
           "pipeline.io.bdf", "pipeline.damping.fit", "pipeline.damping.realpart",
           "pipeline.damping.decay", "pipeline.compare", "pipeline.peaks", "pipeline.k31",
           "pipeline.coupling", "pipeline.amplitude", "pipeline.fe", "pipeline.sensor",
           "pipeline.modal.analysis", "scipy.cluster.hierarchy", "scipy.special",
           # the report's figures are drawn on the workers too (Matplotlib's Agg)
           "pipeline.report", "threadpoolctl"]
#: What the client needs once the recordings are reduced (the simulation, the tables, the
#: report): imported on a thread of its own while the pool starts and reduces, where the client
#: waits anyway, rather than after it (about a second on the critical path).
CLIENT_MODULES = ("pipeline.simulate", "pipeline.tables", "pipeline.report", "pipeline.results",
                  "pandas")
#: Where the engine keeps its state, below the build folder.
STATE_FILE = ".campaign.sqlite"
#: The summary of the last complete run (also make's stamp of the campaign).
SUMMARY_FILE = "campaign.json"
#: Times a local pool may break (a worker killed) before the run gives up.
POOL_RESTARTS = 3


# --- the unit of work ----------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Job:
    """One recording of the manifest and what reducing it writes.

    Parameters
    ----------
    recording : Recording
        The manifest entry (raw file, kind, method, band, dataset, modes, form).
    experiment : Experiment
        Its experiment (parameters, the partner and parameter-file recordings).
    build : str
        The build folder, as given (the paths of the outputs, and named inside them).
    manifest_path : str
        The manifest (named in refusals).
    compared : bool
        Whether the damping-methods comparison also reduces it by every method.
    cwd : str
        The client's working directory: relative paths (and the names the outputs give them)
        are relative to it, on whichever machine the job runs.
    code : str
        The client's :func:`~pipeline.digest.code_digest`: a worker running other code refuses
        the job (a cluster's workers outlive the client and may hold an older version).
    """

    recording: Recording
    experiment: Experiment
    build: str
    manifest_path: str
    compared: bool = False
    cwd: str = ""
    code: str = ""

    @property
    def key(self) -> str:
        return self.recording.key

    def out(self, suffix: str, key: str | None = None) -> str:
        """The output path of `key` (this recording's) with `suffix`, as make named it."""
        return f"{self.build}/{key or self.key}{suffix}"

    def outputs(self) -> list[str]:
        """Every file this job writes."""
        rec = self.recording
        if rec.kind == "deck":
            return [self.out(".json"), self.out(".shapes.csv")]
        if rec.kind == "frf-set":
            return [self.out(".json")]
        return [self.out(".csv"), self.out(".json")] + \
            ([self.out(".methods.json")] if self.compared else [])

    def inputs(self) -> list[Path]:
        """Every file this job reads."""
        rec = self.recording
        found = [rec.path]
        if rec.method in ("coupling", "k31"):
            partner = partner_of(self.experiment, rec)
            found += [partner.path] if partner is not None else []
        if rec.method in ("coupling", "k31"):
            from pipeline.stages import params_file

            params = params_file(self.experiment)
            found += [params] if params is not None else []
        return found

    def description(self, inputs: list[Path]) -> str:
        """What the result depends on besides the contents of its `inputs` (:meth:`inputs`) and
        the code."""
        return repr((self.recording, self.experiment.parameters, self.build, self.compared,
                     [str(p) for p in inputs]))


@dataclass(frozen=True, slots=True)
class Outcome:
    """What a worker returns: the outputs' texts by path, or the reason the data were refused."""

    key: str
    texts: dict[str, str] = field(default_factory=dict)
    refusal: str | None = None
    #: a local pool's worker leaves the texts and the refusal in this JSON file (see
    #: :func:`_reduce_spooled`)
    spool: str | None = None


def partner_of(experiment: Experiment, rec: Recording) -> Recording | None:
    """The accelerometer recording a coupling or k31 recording is reduced with: its FRF against
    the drive, from the same measurement."""
    for r in experiment.recordings:
        if r.condition == rec.condition and r.role == "accelerometer" and r.kind == "frf":
            return r
    return None


def _ingest(rec: Recording, csv_path: str):
    """Ingest `rec`'s raw file: the canonical CSV text, and the record read back from it."""
    from pipeline.io import csv as csv_format
    from pipeline.io import read_canonical, read_record

    text = csv_format.format_record(read_record(rec.path, rec.kind, rec.dataset))
    return text, read_canonical(csv_path, text, rec.kind)


def _compute(job: Job) -> dict[str, str]:
    from pipeline import stages

    rec, exp = job.recording, job.experiment
    if rec.kind == "deck":
        from pipeline.io import bdf

        out, modes = stages.fe(bdf.read(rec.path), file=str(rec.path), recording=rec)
        return {job.out(".json"): stages.json_text(out),
                job.out(".shapes.csv"): stages.shapes_csv(modes)}
    if rec.kind == "frf-set":
        out, _, _ = stages.modal([str(rec.path)], band_hz=rec.band_hz, n_modes=rec.modes,
                                 recording=rec)
        return {job.out(".json"): stages.json_text(out)}
    csv_path = job.out(".csv")
    text, record = _ingest(rec, csv_path)
    texts = {csv_path: text}
    if rec.method in ("k31", "coupling"):
        from pipeline.sensor import load_params

        params_path = stages.params_file(exp)
        if params_path is None:
            raise InputError(f"recording {rec.key!r} ({rec.method}) needs a parameter file: its "
                             "experiment names none (a recording of kind 'parameters')")
        params = load_params(params_path)
    if rec.method == "coupling":
        partner = partner_of(exp, rec)
        if partner is None:
            raise InputError(f"recording {rec.key!r} (method coupling) needs an FRF recording "
                             f"with role 'accelerometer' under the condition {rec.condition!r}")
        accel_path = job.out(".csv", partner.key)
        _, accel = _ingest(partner, accel_path)
        out = stages.coupling(stages.as_ratio(record), stages.as_ratio(accel), params,
                              film_file=csv_path, accel_file=accel_path, params_path=params_path,
                              drive_v_rms=stages.drive_v_rms(exp, job.manifest_path),
                              band_hz=rec.band_hz, recording=rec)
    elif rec.method == "k31":
        partner = partner_of(exp, rec)
        drive = drive_path = None
        if partner is not None:  # the drive FRF separates the film channel's noise (pipeline.k31)
            drive_path = job.out(".csv", partner.key)
            _, drive = _ingest(partner, drive_path)
        out = stages.k31(stages.as_ratio(record), params, file=csv_path, params_path=params_path,
                         band_hz=rec.band_hz, drive=drive, drive_file=drive_path, recording=rec)
    elif rec.method == "modes":
        out = stages.modes(stages.stated_form(record, None, rec), file=csv_path,
                           band_hz=rec.band_hz, recording=rec)
    elif rec.method == "peak-to-peak":
        out = stages.voltage(record, file=csv_path, band_hz=rec.band_hz, recording=rec)
    else:
        if rec.kind == "frf":
            record = stages.stated_form(record, None, rec)
        out = stages.damping(record, file=csv_path, method=rec.method, band_hz=rec.band_hz,
                             n_modes=rec.modes, recording=rec)
    texts[job.out(".json")] = stages.json_text(out)
    if job.compared:
        texts[job.out(".methods.json")] = stages.json_text(
            stages.compare(record, file=csv_path, recording=rec))
    return texts


@functools.cache
def _worker_code() -> str:
    from pipeline.digest import code_digest

    return code_digest()


def reduce_job(job: Job) -> Outcome:
    """Reduce one recording (runs in a worker): the texts of its outputs, or why it is refused.

    Reads only the job's input files; writes nothing.
    """
    if job.code and job.code != _worker_code():
        raise InputError("a worker runs other pipeline code or library versions than this "
                         "client; restart the cluster's workers from this installation")
    if job.cwd and os.getcwd() != job.cwd:
        # a cluster worker started elsewhere: every job of a campaign has the same folder, so
        # that worker threads running jobs side by side agree on it
        os.chdir(job.cwd)
    try:
        texts = _compute(job)
    except InputError as err:
        return Outcome(job.key, refusal=located(err, job.manifest_path, job.key,
                                                (*job.outputs(), job.manifest_path)))
    except OSError as err:
        return Outcome(job.key, refusal=f"{err.filename or job.key}: {err.strerror or err}")
    return Outcome(job.key, texts=texts)


def _reduce_spooled(job: Job, spool: str) -> Outcome:
    """:func:`reduce_job` in a local pool's worker: the outcome goes to a file in the folder
    `spool` (JSON, written atomically), and the message back names that file.

    CPython's process pool reads each result message whole: where a worker is killed half-way
    through sending one, the pool's manager thread waits for the rest forever, never sees the
    worker's death, and the run hangs. A pipe writes at most PIPE_BUF bytes (4 KiB on Linux) at
    once, so a message that short is never half-sent: a killed worker's job is then simply
    lost, the pool reports itself broken, and :meth:`Workers.run` resubmits it.
    """
    from pipeline.io.atomic import write_text

    out = reduce_job(job)
    path = Path(spool) / f"outcome.{sha256(job.key.encode()).hexdigest()[:24]}.json"
    write_text(path, json.dumps({"texts": out.texts, "refusal": out.refusal}))
    return Outcome(out.key, spool=str(path))


def _clear(spool: Path) -> None:
    """Empty the spool folder (outcomes a killed run or worker left)."""
    for stale in spool.iterdir():
        stale.unlink(missing_ok=True)


def _unspooled(outcome: Outcome) -> Outcome:
    """The outcome a local pool's worker left in its spool file (which is removed)."""
    if outcome.spool is None:
        return outcome
    path = Path(outcome.spool)
    data = json.loads(path.read_text(encoding="utf-8"))
    path.unlink()
    return Outcome(outcome.key, texts=data["texts"], refusal=data["refusal"])


# --- state ---------------------------------------------------------------------------------------

class State:
    """The engine's record of what was computed from what (SQLite, in the build folder)."""

    def __init__(self, path: Path):
        path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(path)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        self.db.execute("CREATE TABLE IF NOT EXISTS files (path TEXT PRIMARY KEY, size INTEGER, "
                        "mtime_ns INTEGER, sha256 TEXT)")
        self.db.execute("CREATE TABLE IF NOT EXISTS results (name TEXT PRIMARY KEY, "
                        "digest TEXT, refusal TEXT)")
        # looked up row by row (primary keys), not held in memory: a campaign's state grows
        # with its recordings, the engine's memory should not
        self._last_commit = time.monotonic()

    def file_hash(self, path: Path) -> str:
        """SHA-256 of a file, recomputed only where its size or modification time changed."""
        from pipeline.digest import file_sha256

        st = path.stat()
        cached = self.db.execute("SELECT size, mtime_ns, sha256 FROM files WHERE path = ?",
                                 (str(path),)).fetchone()
        if cached is not None and cached[0] == st.st_size and cached[1] == st.st_mtime_ns:
            return cached[2]
        digest = file_sha256(path)
        self.db.execute("INSERT OR REPLACE INTO files VALUES (?, ?, ?, ?)",
                        (str(path), st.st_size, st.st_mtime_ns, digest))
        return digest

    def known(self, name: str, digest: str, outputs) -> tuple[bool, str | None]:
        """Whether `name` was computed from `digest` and nothing need be done again (its
        `outputs` all exist, or it was refused), and the refusal it then ended with."""
        found = self.db.execute("SELECT digest, refusal FROM results WHERE name = ?",
                                (name,)).fetchone()
        if found is None or found[0] != digest:
            return False, None
        if found[1] is not None:
            return True, found[1]
        return all(Path(p).is_file() for p in outputs), None

    def done(self, name: str, digest: str, refusal: str | None = None) -> None:
        self.db.execute("INSERT OR REPLACE INTO results VALUES (?, ?, ?)", (name, digest, refusal))
        if time.monotonic() - self._last_commit > 0.5:
            self.commit()

    def commit(self) -> None:
        self.db.commit()
        self._last_commit = time.monotonic()

    def close(self) -> None:
        self.commit()
        self.db.close()


def _digest(*parts: str) -> str:
    h = sha256()
    for part in parts:
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


# --- executors -----------------------------------------------------------------------------------

def _import_meanwhile(names) -> threading.Thread:
    """Import the modules `names` on a thread started now (joined by the caller)."""
    def load():
        for name in names:
            try:
                importlib.import_module(name)
            except ImportError:
                return  # the client's own import of it raises the error where it is needed

    thread = threading.Thread(target=load, name="pipeline-client-imports", daemon=True)
    thread.start()
    return thread


def _one_thread() -> None:
    """A pool worker's initializer: the numerical libraries' thread pools (OpenBLAS, MKL, BLIS,
    OpenMP) on one thread. The pool's workers are the parallelism; each with a BLAS pool of its
    own as wide as the machine oversubscribes it (on 2 CPUs the shipped campaign's reductions
    took 1.7 x longer). A Dask worker's nanny sets the same limits by default."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)


def local_pool(jobs: int) -> Executor:
    """A process pool of `jobs` workers started by a forkserver that preloaded the libraries,
    each on one thread of the numerical libraries (:func:`_one_thread`)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_one_thread)


def dask_executor(address: str):
    """The executor of the Dask cluster whose scheduler is at `address` (and its client).

    Connecting waits as long as Dask's configuration says (``distributed.comm.timeouts.connect``,
    30 s unless set, e.g. by ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=5s``).

    Raises
    ------
    InputError
        The scheduler cannot be reached (never a silent local run instead).
    """
    try:
        from distributed import Client
        from distributed.comm.addressing import parse_address, parse_host_port
    except ImportError as err:  # the Makefile installs it; a bare install may lack it
        raise InputError(f"--scheduler needs Dask distributed ({err})", address) from None
    try:  # before a client exists: a half-made one hangs on its way out
        parse_host_port(parse_address(address)[1])
    except ValueError as err:
        raise InputError(f"not a scheduler address ({err}); e.g. tcp://host:8786",
                         address) from None
    try:
        client = Client(address, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        raise InputError(f"cannot reach the Dask scheduler ({err})", address) from None
    return client, client.get_executor(pure=False)


class Workers:
    """Where the work runs: a Dask cluster (`scheduler`), else a local pool of `jobs` processes
    (started on first use, started again where a worker was killed), else, for one job, this
    process. The recordings run on it, then the report's figures."""

    def __init__(self, jobs: int, scheduler: str | None = None):
        self.jobs = jobs
        self.client, self._executor = dask_executor(scheduler) if scheduler else (None, None)

    def executor(self) -> Executor | None:
        """The executor (None: work in this process)."""
        if self._executor is None and self.jobs > 1:
            self._executor = local_pool(self.jobs)
        return self._executor

    def run(self, pending: list[Job]) -> Iterator[Outcome]:
        """The outcomes of `pending`, as they complete."""
        if self.client is None and (self.jobs <= 1 or len(pending) <= 1):
            for job in pending:
                yield reduce_job(job)
            return
        in_flight = 4 * (self.jobs if self.client is None else
                         max(1, len(self.client.scheduler_info(n_workers=-1).get("workers", {}))))
        queue = dict(enumerate(pending))
        work = reduce_job
        if self.client is None:  # results come back through a spool folder (_reduce_spooled)
            spool = Path(pending[0].build).resolve() / ".spool"
            spool.mkdir(parents=True, exist_ok=True)
            _clear(spool)  # what a killed run or worker left
            work = functools.partial(_reduce_spooled, spool=str(spool))
        for attempt in range(POOL_RESTARTS + 1):
            try:
                for outcome in _drain(self.executor(), queue, in_flight, work):
                    yield _unspooled(outcome)
                if self.client is None:
                    _clear(spool)
                return
            except BrokenProcessPool:  # a local worker was killed: a new pool, the rest on it
                self._executor.shutdown(wait=True, cancel_futures=True)
                self._executor = None
                if attempt == POOL_RESTARTS:
                    raise RuntimeError(f"the worker pool broke {POOL_RESTARTS + 1} times (a "
                                       "worker was killed each time); rerun to resume") from None

    def close(self) -> None:
        if self.client is not None:
            self._executor.shutdown(wait=False)
            self.client.close()
        elif self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)


def _drain(executor: Executor, queue: dict[int, Job], in_flight: int,
           work=reduce_job) -> Iterator[Outcome]:
    """Submit the jobs of `queue` in order (at most `in_flight` at a time) and yield their
    outcomes as they complete; a job leaves `queue` only once its outcome has been yielded, so
    that whatever a broken pool lost is still there to resubmit."""
    futures: dict[Future, int] = {}
    order = iter(list(queue))
    while True:
        while len(futures) < in_flight:
            k = next(order, None)
            if k is None:
                break
            futures[executor.submit(work, queue[k])] = k
        if not futures:
            return
        done, _ = wait(futures, return_when=FIRST_COMPLETED)
        for fut in done:
            k = futures.pop(fut)
            outcome = fut.result()
            del queue[k]
            yield outcome


# --- the campaign --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Summary:
    """What a run did."""

    reduced: int
    up_to_date: int
    refused: tuple[str, ...]
    tables_built: tuple[str, ...]
    tables_blocked: tuple[str, ...]
    report: str | None
    wall_s: float

    def to_dict(self) -> dict:
        return {"reduced": self.reduced, "up_to_date": self.up_to_date,
                "refused": list(self.refused), "tables_built": list(self.tables_built),
                "tables_blocked": list(self.tables_blocked), "report": self.report}

    def line(self) -> str:
        """The one-line summary a run ends with."""
        parts = [f"{self.reduced} reduced", f"{self.up_to_date} up to date",
                 f"{len(self.refused)} refused"]
        if self.tables_blocked:
            parts.append(f"tables not rebuilt for refused inputs: {', '.join(self.tables_blocked)}")
        tail = f"; report: {self.report}" if self.report else ""
        return f"campaign: {', '.join(parts)} ({self.wall_s:.1f} s){tail}"


def plan(m: Manifest, build: str, code: str = "") -> tuple[list[Job], list[Recording]]:
    """The recording jobs of manifest `m` (for the code of digest `code`), and the simulation
    recordings (reduced after them)."""
    jobs, simulations = [], []
    for exp in m.experiments:
        for rec in exp.recordings:
            if rec.kind in REFERENCE_KINDS:
                continue
            if rec.kind == "deck" and rec.method == "simulate":
                simulations.append(rec)
                continue
            jobs.append(Job(rec, exp, build, str(m.path),
                            compared="methods" in exp.tables and rec.method in COMPARED,
                            cwd=os.getcwd(), code=code))
    return jobs, simulations


def _simulate(m: Manifest, rec: Recording, build: str, state: State, code: str,
              digests: dict) -> tuple[str | None, str, str | None]:
    """The Section 6.2 simulation of `rec`, run in this process where its inputs changed: its
    digest (None where it or an input was refused), what happened (``"reduced"``, ``"up to
    date"``, ``"refused"`` or ``"blocked"`` by a refused input) and the refusal's text."""
    from pipeline import stages
    from pipeline.io.atomic import write_text
    from pipeline.tables import load_results

    measured = [r.key for r in m.table_inputs("5-3") if r.method in ("fit", "log-decrement")]
    if any(digests.get(k) is None for k in measured):
        return None, "blocked", None
    digest = _digest(code, "simulate", repr(rec), build, state.file_hash(rec.path),
                     *(digests[k] for k in measured))
    target = f"{build}/{rec.key}.json"
    skip, refusal = state.known(rec.key, digest, [target])
    if skip:
        return (None, "refused", refusal) if refusal else (digest, "up to date", None)
    from pipeline.tables.table_5_3 import mode_estimates  # pandas: only where it runs

    try:
        out = stages.simulate(m, rec, mode_estimates(
            m, load_results([f"{build}/{k}.json" for k in measured])))
    except InputError as err:
        refusal = located(err, str(m.path), rec.key, (str(m.path),))
        state.done(rec.key, digest, refusal)
        return None, "refused", refusal
    write_text(target, stages.json_text(out))
    state.done(rec.key, digest)
    return digest, "reduced", None


def table_inputs(m: Manifest, table: str) -> tuple[list[str], list[Recording]]:
    """The result keys a table reads (in make's order, once each) and its reference files."""
    recs = m.table_inputs(table)
    if table == "methods":
        keys = [r.key for r in recs if r.method in COMPARED]
        return list(dict.fromkeys(keys)), []
    keys = [r.key for r in recs if r.kind not in REFERENCE_KINDS]
    return list(dict.fromkeys(keys)), [r for r in recs if r.kind in REFERENCE_KINDS]


def reduce_campaign(campaign: str | Path, *, build: str | None = None,
                    reports: str | None = None, jobs: int | None = None,
                    scheduler: str | None = None, stream=None) -> tuple[Summary, int]:
    """Reduce every recording of the campaign folder `campaign` (its ``experiments.toml``) that is
    missing or out of date, then its tables and report.

    Parameters
    ----------
    campaign : str or Path
        The campaign folder (holds ``experiments.toml`` and the recordings it names).
    build : str, optional
        The build folder (default ``build/<campaign folder name>``).
    reports : str, optional
        Where the tables and the report go (default ``<build>/reports``).
    jobs : int, optional
        Local worker processes (default: the CPUs); 1 reduces in this process.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``) to reduce on instead.
    stream : text stream, optional
        Where the progress bar is drawn (standard error).

    Returns
    -------
    summary : Summary
    status : int
        0, or 2 where a recording was refused (its ``error:`` lines go to `stream`).
    """
    from pipeline.digest import code_digest
    from pipeline.io.atomic import write_text, write_texts
    from pipeline.progress import progress

    start = time.perf_counter()
    stream = sys.stderr if stream is None else stream
    campaign = Path(campaign)
    m = manifest_module.load(campaign / "experiments.toml")
    build = build or f"build/{campaign.resolve().name}"
    reports = reports or f"{build}/reports"
    jobs = jobs or os.cpu_count() or 1
    if jobs < 1:
        raise InputError(f"--jobs {jobs} must be at least 1")
    workers = Workers(jobs, scheduler)
    state = State(Path(build) / STATE_FILE)
    imports = None
    try:
        code = code_digest()
        all_jobs, simulations = plan(m, build, code)
        digests: dict[str, str | None] = {}
        pending = []
        refusal_of: dict[str, str] = {}  # recording key -> why it was refused, in order
        up_to_date = 0
        for job in all_jobs:
            paths = job.inputs()
            try:
                inputs = [state.file_hash(p) for p in paths]
            except OSError as err:
                refusal_of[job.key] = f"{err.filename}: {err.strerror or err}"
                digests[job.key] = None
                continue
            digest = _digest(code, job.description(paths), *inputs)
            skip, refusal = state.known(job.key, digest, job.outputs())
            if skip:
                if refusal:
                    refusal_of[job.key] = refusal
                else:
                    up_to_date += 1
                digests[job.key] = None if refusal else digest
                continue
            digests[job.key] = digest
            pending.append(job)
        reduced = 0
        if pending:
            imports = _import_meanwhile(CLIENT_MODULES)
        for outcome in progress(workers.run(pending), label="reduce",
                                total=len(pending), stream=stream):
            digest = digests[outcome.key]
            if outcome.refusal is not None:
                refusal_of[outcome.key] = outcome.refusal
                digests[outcome.key] = None
                state.done(outcome.key, digest, outcome.refusal)
                continue
            write_texts(outcome.texts)
            state.done(outcome.key, digest)
            reduced += 1
        for rec in simulations:
            digests[rec.key], what, refusal = _simulate(m, rec, build, state, code, digests)
            reduced += what == "reduced"
            up_to_date += what == "up to date"
            if refusal:
                refusal_of[rec.key] = refusal
        manifest_hash = state.file_hash(m.path)
        blocked, tables = [], []  # tables: (table, digest, stem, keys) of the buildable ones
        for table, base in TABLE_FILES.items():
            keys, refs = table_inputs(m, table)
            if not keys and not refs:
                continue
            if any(digests.get(k) is None for k in keys):
                blocked.append(table)
                continue
            tables.append((table, _digest(code, "table", table, reports, manifest_hash,
                                          *(digests[k] for k in keys),
                                          *(state.file_hash(r.path) for r in refs)),
                           f"{reports}/tables/{base}", keys))
        results_path = f"{reports}/{RESULTS_FILE}"
        results_digest = _digest(code, "results", build, reports, manifest_hash,
                                 *sorted(d for d in digests.values() if d),
                                 *sorted(f"{k}: {v}" for k, v in refusal_of.items()))
        report_path, drawn = None, None
        if not blocked:
            refs = [r for e in m.experiments for r in e.recordings if r.kind in REFERENCE_KINDS]
            report_digest = _digest(code, "report", build, reports, manifest_hash,
                                    *sorted(d for d in digests.values() if d),
                                    *(t[1] for t in tables), results_digest,
                                    *(state.file_hash(r.path) for r in refs))
            report_path = f"{reports}/report.html"
            report_name = f"report:{reports}"
            if not state.known(report_name, report_digest, [f"{reports}/report{ext}"
                                                     for ext in (".md", ".html")])[0]:
                from pipeline import report

                # the workers draw the figures while this process builds the tables
                drawn = report.draw(m, Path(build), workers.executor())
        built = []
        for table, digest, stem, keys in tables:
            name = f"table:{stem}"
            if state.known(name, digest, [f"{stem}{ext}" for ext in (".csv", ".md", ".tex")])[0]:
                continue
            from pipeline.tables import build_table

            suffix = ".methods.json" if table == "methods" else ".json"
            build_table(table, m, [f"{build}/{k}{suffix}" for k in keys], stem)
            state.done(name, digest)
            built.append(table)
        if not state.known(f"results:{results_path}", results_digest, [results_path])[0]:
            from pipeline import results

            rows = results.campaign_rows(m, Path(build), state.file_hash, refusal_of,
                                         REFERENCE_KINDS)
            write_text(Path(results_path), results.to_csv(rows))
            state.done(f"results:{results_path}", results_digest)
        if drawn is not None:
            report.build(m, Path(build), Path(reports), drawn=drawn)
            state.done(report_name, report_digest)
        summary = Summary(reduced=reduced, up_to_date=up_to_date,
                          refused=tuple(refusal_of.values()), tables_built=tuple(built),
                          tables_blocked=tuple(blocked), report=report_path,
                          wall_s=time.perf_counter() - start)
        if not refusal_of:
            write_text(Path(build) / SUMMARY_FILE, json.dumps(summary.to_dict(), indent=2) + "\n")
    finally:
        if imports is not None:
            imports.join()
        state.close()
        workers.close()
    return summary, (2 if summary.refused else 0)
