"""The campaign engine: ``pipeline reduce CAMPAIGN [--build DIR] [--jobs N] [--scheduler ADDRESS]``.

One process reads the manifest once, finds the recordings whose results are missing or out of
date, reduces them on a pool of workers, then builds the tables and the report. A recording is
the unit of work (:class:`Job`): a worker reads its raw file, ingests it, reduces it by the
manifest's method (:mod:`pipeline.stages`, as the per-stage commands do) and returns the texts of
its outputs with the SHA-256 of the bytes it read; this process drops an outcome computed from
other bytes than it planned with, puts every output in place atomically and records, in a small
SQLite state file in the build folder, the digest each result was computed from. A killed
worker or client therefore loses nothing, and a rerun picks up where it stopped.

Up to date means: the same digest, over the content of the job's input files (SHA-256, cached
by size and modification time), its manifest entry, the paths its outputs name, and the
reduction's code and library versions (:func:`pipeline.digest.code_digest`). A table is rebuilt
when the digests of its inputs change; the report when anything it shows changed.

The pool is a :class:`concurrent.futures.Executor`: by default a local loky process pool whose
workers die with this process (:mod:`pipeline.campaign.pool`); with ``scheduler`` a Dask
distributed cluster
(:meth:`distributed.Client.get_executor`, the same interface). Workers of a cluster must see the
campaign folder at the same path (shared storage); only the client writes.
"""

from __future__ import annotations

import functools
import importlib
import json
import os
import sys
import time
from dataclasses import dataclass, field, replace
from hashlib import sha256
from pathlib import Path

from pipeline import manifest as manifest_module, stages
from pipeline.errors import InputError, located
from pipeline.io import check_size
from pipeline.manifest import Manifest, Recording
from pipeline.campaign.jobs import Job, Outcome, partner_of, reduce_job
from pipeline.campaign.pool import Workers
from pipeline.campaign.state import State, _digest
from pipeline.io.atomic import write_text, write_texts

__all__ = ["Index", "Job", "Outcome", "Summary", "index", "iter_jobs", "partner_of",
           "reduce_campaign", "reduce_job"]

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
#: Where the engine keeps its state, below the build folder.
STATE_FILE = ".campaign.sqlite"
#: The summary of the last complete run (also make's stamp of the campaign).
SUMMARY_FILE = "campaign.json"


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
    tables: tuple[str, ...] = ()  # every table the campaign has, built now or before

    def to_dict(self) -> dict:
        """What the campaign holds once the run is complete, as it writes it to
        ``campaign.json`` in the build folder: the same after a clean run and a resumed one
        (what this run did, reduced or up to date, is its summary line's).

        Returns
        -------
        dict
            The recordings, whether none was refused, the refusals, tables and where the
            report is.
        """
        return {"recordings": self.reduced + self.up_to_date,
                "complete": not self.refused and not self.tables_blocked,
                "refused": list(self.refused),
                "tables": list(self.tables), "tables_blocked": list(self.tables_blocked),
                "report": self.report}

    def line(self) -> str:
        """The one-line summary a run ends with.

        Returns
        -------
        str
            ``campaign: N reduced, M up to date, K refused (T s); report: ...``.
        """
        parts = [f"{self.reduced} reduced", f"{self.up_to_date} up to date",
                 f"{len(self.refused)} refused"]
        if self.tables_blocked:
            parts.append(f"tables not rebuilt for refused inputs: {', '.join(self.tables_blocked)}")
        tail = f"; report: {self.report}" if self.report else ""
        return f"campaign: {', '.join(parts)} ({self.wall_s:.1f} s){tail}"


def _is_simulation(rec: Recording) -> bool:
    return rec.kind == "deck" and rec.method == "simulate"


def iter_jobs(m: Manifest, build: str, code: str = ""):
    """The recording jobs of :func:`plan`, one at a time (none held: a campaign's engine keeps
    its memory flat in the number of recordings).

    Parameters
    ----------
    m : Manifest
        The campaign.
    build : str
        The build folder.
    code : str
        The reduction code's digest.

    Yields
    ------
    Job
        One per recording to reduce, in manifest order.
    """
    cwd, manifest_path = os.getcwd(), str(m.path)
    for exp in m.experiments:
        compared = "methods" in exp.tables
        # what a recording's reduction reads besides itself, found once per experiment; a job
        # carries only those of its experiment's recordings (a task is serialized to its
        # worker: with the whole experiment, n recordings would cost O(n) each, O(n^2) in all)
        params = next((r for r in exp.recordings if r.kind == "parameters"), None)
        partners: dict[str, Recording] = {}
        for r in exp.recordings:
            if r.role == "accelerometer" and r.kind == "frf":
                partners.setdefault(r.condition, r)
        for rec in exp.recordings:
            if rec.kind in REFERENCE_KINDS or _is_simulation(rec):
                continue
            own = (rec,) + tuple(r for r in (partners.get(rec.condition), params)
                                 if r is not None and r is not rec)
            yield Job(rec, replace(exp, recordings=own), build, manifest_path,
                      compared=compared and rec.method in COMPARED, cwd=cwd, code=code)


def _simulate(m: Manifest, rec: Recording, build: str, state: State, code: str,
              digests: dict) -> tuple[str | None, str, str | None]:
    """The Section 6.2 simulation of `rec`, run in this process where its inputs changed: its
    digest (None where it or an input was refused), what happened (``"reduced"``, ``"up to
    date"``, ``"refused"`` or ``"blocked"`` by a refused input) and the refusal's text."""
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
    state.done(rec.key, digest, outputs=[target])
    return digest, "reduced", None


def _inputs(table: str, recs: list[Recording]) -> tuple[list[str], list[Recording]]:
    if table == "methods":
        keys = [r.key for r in recs if r.method in COMPARED]
        return list(dict.fromkeys(keys)), []
    keys = [r.key for r in recs if r.kind not in REFERENCE_KINDS]
    return list(dict.fromkeys(keys)), [r for r in recs if r.kind in REFERENCE_KINDS]


@dataclass(frozen=True)
class Index:
    """What the tables and the simulations of a campaign read, found in one pass over it."""

    tables: dict[str, tuple[list[str], list[Recording]]]  # table -> (result keys, references)
    simulations: list[Recording]
    references: list[Recording]  # every reference file (the report shows them)
    #: whether any experiment names a thesis table (the report's thesis layout;
    #: pipeline.report.figures._is_thesis without a pass of its own)
    thesis: bool = False

    @property
    def needed(self) -> set[str]:
        """The result keys whose digests the tables and simulations are built from."""
        return {k for keys, _ in self.tables.values() for k in keys}


def index(m: Manifest) -> Index:
    """What the tables and the simulations of a campaign read.

    Parameters
    ----------
    m : Manifest
        The campaign.

    Returns
    -------
    Index
        Each table's result keys and reference files, the simulations, the reference files.
    """
    recs: dict[str, list[Recording]] = {t: [] for t in TABLE_FILES}
    simulations, references = [], []
    thesis = False
    for exp in m.experiments:
        thesis = thesis or bool(exp.tables)
        for table in dict.fromkeys(exp.tables):  # a table named twice reads it once
            if table in recs:
                recs[table].extend(exp.recordings)
        simulations += [r for r in exp.recordings if _is_simulation(r)]
        references += [r for r in exp.recordings if r.kind in REFERENCE_KINDS]
    tables = {t: _inputs(t, rs) for t, rs in recs.items()}
    return Index({t: v for t, v in tables.items() if v[0] or v[1]}, simulations, references,
                  thesis)


def _input_hash(state: State, path: str) -> str:
    """The SHA-256 of input file `path` (:meth:`State.file_hash`), its size checked first
    against the readers' limit (a 2 GB file was hashed for 40 s, then refused)."""
    check_size(path, os.stat(path).st_size)
    return state.file_hash(path)


def _source_hash(state: State, planned: dict, path: str) -> str:
    """A recording's SHA-256 for results.csv: the one the run planned with (`planned`, by path:
    a file changed since has its result computed from those bytes), else the file's; empty where
    it was refused unread (too large, gone)."""
    if str(path) in planned:
        return planned[str(path)]
    try:
        return _input_hash(state, path)
    except (InputError, OSError):
        return ""


#: What the client needs once the recordings are reduced (the simulation, the tables, the
#: report): imported while the workers reduce, where the client waits anyway (about a second
#: off the critical path of `make` on raw/).
CLIENT_MODULES = ("pipeline.simulate", "pipeline.tables", "pipeline.report", "pipeline.results",
                  "pandas")


def _client_imports() -> None:
    for name in CLIENT_MODULES:
        importlib.import_module(name)


def _utf8(path: str | Path, whose: str) -> None:
    """Refuse a path that is not UTF-8 text: its name goes into the state, the results and the
    report, all UTF-8 (the OS's undecodable bytes would end in a UnicodeEncodeError)."""
    try:
        os.fsencode(path).decode("utf-8")
    except UnicodeDecodeError:
        shown = os.fsencode(path).decode("utf-8", "backslashreplace")
        raise InputError(f"{whose} name is not UTF-8 text; rename it", shown) from None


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

    start = time.perf_counter()
    stream = sys.stderr if stream is None else stream
    campaign = Path(campaign)
    _utf8(campaign, "the campaign folder's")
    _utf8(os.getcwd(), "the working folder's")
    m = manifest_module.load(campaign / "experiments.toml")
    build = build or f"build/{campaign.resolve().name}"
    reports = reports or f"{build}/reports"
    _utf8(build, "the build folder's")
    _utf8(reports, "the reports folder's")
    jobs = jobs or os.cpu_count() or 1
    if jobs < 1:
        raise InputError(f"--jobs {jobs} must be at least 1")
    workers = Workers(jobs, scheduler)  # first: an unreachable scheduler leaves no build folder
    try:
        state = State(Path(build) / STATE_FILE)
    except BaseException:
        workers.close()
        raise
    if state.set_aside:
        print(f"warning: {state.set_aside}", file=stream)
    try:
        run = _Run(m, build, reports, state, code_digest(), index(m))
        run.reduce(workers, run.plan(), stream)
        run.simulate()
        built, report_path = run.outputs(workers)
        summary = Summary(reduced=run.reduced, up_to_date=run.up_to_date,
                          refused=tuple(run.refusal_of.values()), tables_built=tuple(built),
                          tables_blocked=tuple(run.blocked), report=report_path,
                          wall_s=time.perf_counter() - start,
                          tables=tuple(t[0] for t in run.tables))
        from pipeline.io.atomic import write_text

        # with refusals too: what was reduced, what was refused and why (make's own stamp says
        # whether the run was complete)
        write_text(Path(build) / SUMMARY_FILE, json.dumps(summary.to_dict(), indent=2) + "\n")
    finally:
        state.close()
        workers.close()
    return summary, (2 if summary.refused else 0)


@dataclass
class _Run:
    """One run of the engine, in its phases: :meth:`plan` (what is out of date), :meth:`reduce`
    (on the workers), :meth:`simulate`, :meth:`outputs` (tables, results.csv, the report). It
    keeps the digests the tables need, every digest folded in manifest order, and the
    refusals."""

    m: Manifest
    build: str
    reports: str
    state: State
    code: str
    index: Index
    digests: dict = field(default_factory=dict)  # result key -> digest (None: refused)
    every: object = field(default_factory=sha256)  # the results' and the report's digest
    refusal_of: dict = field(default_factory=dict)  # recording key -> why, in order
    planned: dict = field(default_factory=dict)  # input path -> the SHA-256 planned with
    reduced: int = 0
    up_to_date: int = 0
    blocked: list = field(default_factory=list)  # tables not built for a refused input
    tables: list = field(default_factory=list)  # (table, digest, stem, keys) of the others

    def refuse(self, key: str, why: str) -> None:
        self.refusal_of[key] = why
        if key in self.index.needed:
            self.digests[key] = None

    def plan(self) -> list[Job]:
        """The jobs out of date, each with its digest and its inputs' SHA-256."""
        pending = []
        for job in iter_jobs(self.m, self.build, self.code):
            paths = job.inputs()
            try:
                inputs = tuple(_input_hash(self.state, p) for p in paths)
            except (OSError, InputError) as err:
                self.refuse(job.key, str(err) if isinstance(err, InputError) else
                            f"{err.filename}: {err.strerror or err}")
                continue
            digest = _digest(self.code, job.description(paths), *inputs)
            self.planned.update(zip(map(str, paths), inputs))
            self.every.update(digest.encode())
            skip, refusal = self.state.known(job.key, digest, job.outputs())
            if job.key in self.index.needed:
                self.digests[job.key] = None if refusal else digest
            if skip and refusal:
                self.refusal_of[job.key] = refusal
            elif skip:
                self.up_to_date += 1
            else:
                pending.append(replace(job, digest=digest, input_sha256=inputs))
        return pending

    def reduce(self, workers: Workers, pending: list[Job], stream) -> None:
        """Reduce `pending` on `workers`: each outcome put in place and recorded, or its
        refusal recorded; one computed from other bytes than planned dropped and named."""
        from pipeline.progress import progress

        for job, outcome in progress(workers.run(pending, len(pending), _client_imports),
                                     label="reduce", total=len(pending), stream=stream):
            if outcome.input_sha256 != job.input_sha256:
                self.refuse(job.key, f"{job.recording.path}: changed while it was reduced (its "
                                     "bytes differ from those the run planned with); run again")
            elif outcome.refusal is not None:
                self.refuse(job.key, outcome.refusal)
                self.state.done(job.key, job.digest, outcome.refusal)
            else:
                write_texts(outcome.texts)
                self.state.done(job.key, job.digest, outputs=outcome.texts)
                self.reduced += 1

    def simulate(self) -> None:
        """The simulations (after the recordings they read)."""
        for rec in self.index.simulations:
            digest, what, refusal = _simulate(self.m, rec, self.build, self.state, self.code,
                                              self.digests)
            self.digests[rec.key] = digest
            self.every.update((digest or "").encode())
            self.reduced += what == "reduced"
            self.up_to_date += what == "up to date"
            if refusal:
                self.refusal_of[rec.key] = refusal

    def outputs(self, workers: Workers) -> tuple[list[str], str | None]:
        """The tables, results.csv and the report, each where out of date (the report's
        figures drawn on the workers while the tables are built); the tables built and the
        report's path (None where a table was blocked)."""
        manifest_hash = self.state.file_hash(self.m.path)
        for table, (keys, refs) in self.index.tables.items():
            if any(self.digests.get(k) is None for k in keys):
                self.blocked.append(table)
                continue
            self.tables.append((table, _digest(self.code, "table", table, self.reports,
                                               manifest_hash, *(self.digests[k] for k in keys),
                                               *(self.state.file_hash(r.path) for r in refs)),
                                f"{self.reports}/tables/{TABLE_FILES[table]}", keys))
        results = _Results(self, manifest_hash)
        report = None if self.blocked else _Report(self, manifest_hash, results)
        drawing = report.start(workers) if report is not None else None
        built = [t for t in self.tables if self._table(*t)]
        if results.stale:
            results.write()
        if report is not None:
            report.finish(drawing)
        return [t[0] for t in built], (None if report is None else report.path)

    def _table(self, table: str, digest: str, stem: str, keys: list[str]) -> bool:
        """Build `table` where out of date; whether it was built."""
        outputs = [f"{stem}{ext}" for ext in (".csv", ".md", ".tex")]
        if self.state.known(f"table:{stem}", digest, outputs)[0]:
            return False
        from pipeline.tables import build_table

        suffix = ".methods.json" if table == "methods" else ".json"
        build_table(table, self.m, [f"{self.build}/{k}{suffix}" for k in keys], stem)
        self.state.done(f"table:{stem}", digest, outputs=outputs)
        return True


class _Results:
    """results.csv of a run: out of date where its digest changed or an output did."""

    def __init__(self, run: _Run, manifest_hash: str):
        self.run = run
        self.path = f"{run.reports}/{RESULTS_FILE}"
        self.digest = _digest(run.code, "results", run.build, run.reports, manifest_hash,
                              run.every.hexdigest(),
                              *sorted(f"{k}: {v}" for k, v in run.refusal_of.items()))
        self.stale = not run.state.known(f"results:{self.path}", self.digest, [self.path])[0]

    def write(self, each=None) -> None:
        """Write it (calling `each` with every result as it is read)."""
        from pipeline import results

        run = self.run
        results.write_csv(Path(self.path), results.campaign_rows(
            run.m, Path(run.build), functools.partial(_source_hash, run.state, run.planned),
            run.refusal_of, REFERENCE_KINDS, each), results.columns(run.m))
        run.state.done(f"results:{self.path}", self.digest, outputs=[self.path])
        self.stale = False


class _Report:
    """The report of a run: out of date where its digest changed or one of its outputs (the
    Markdown, the HTML page, its figures) did."""

    def __init__(self, run: _Run, manifest_hash: str, results: _Results):
        self.run, self.results = run, results
        self.path = f"{run.reports}/report.html"
        self.name = f"report:{run.reports}"
        self.digest = _digest(run.code, "report", run.build, run.reports, manifest_hash,
                              run.every.hexdigest(), *(t[1] for t in run.tables),
                              results.digest,
                              *(run.state.file_hash(r.path) for r in run.index.references))
        self.stale = not run.state.known(self.name, self.digest, [
            f"{run.reports}/report.md", self.path])[0]

    def start(self, workers: Workers):
        """Start drawing its figures on the workers (None where it is up to date); an
        InputError is kept for :meth:`finish`, so that the tables are built all the same."""
        if not self.stale:
            return None
        from pipeline import report
        from pipeline.report.figures import RecordingFigures

        run = self.run
        try:
            described = None
            if self.results.stale and not run.index.thesis:
                # a generic report's figures are chosen from the results as results.csv reads
                # them: every result is read once, not twice
                chosen = RecordingFigures(Path(run.build))
                self.results.write(chosen.offer)
                described = chosen.figures()
            return report.draw(run.m, Path(run.build), workers.executor(), described)
        except InputError as err:
            return err

    def finish(self, drawing) -> None:
        """Write it from the figures `drawing` (raising the error :meth:`start` kept)."""
        if drawing is None:
            return
        if isinstance(drawing, InputError):
            raise drawing
        from pipeline import report

        run = self.run
        report.build(run.m, Path(run.build), Path(run.reports), drawn=drawing)
        # its figures among its outputs: one deleted or changed is drawn again
        figures = sorted(str(p) for p in Path(run.reports, "figures").glob("*.svg"))
        run.state.done(self.name, self.digest, outputs=[
            f"{run.reports}/report.md", self.path, *figures])
