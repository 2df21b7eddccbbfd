"""Where the campaign's work runs: a local process pool (forkserver, the libraries preloaded)
or a Dask cluster's executor, and the loop that keeps a pool fed and resubmits what a killed
worker lost."""

from __future__ import annotations

import functools
import importlib
import threading
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Iterable, Iterator

from pipeline.campaign.jobs import (Job, Outcome, _clear, _reduce_spooled, _unspooled, reduce_job,
                                   reduce_jobs)
from pipeline.errors import InputError

#: Modules a local worker imports before its first job (the forkserver preloads them).
PRELOAD = ["pipeline.stages", "pipeline.io", "pipeline.io.uff", "pipeline.io.csv",
           "pipeline.io.bdf", "pipeline.damping.fit", "pipeline.damping.realpart",
           "pipeline.damping.decay", "filterpy.kalman", "pipeline.compare", "pipeline.peaks",
           "pipeline.k31", "pipeline.coupling", "pipeline.amplitude", "pipeline.fe",
           "pipeline.sensor", "pipeline.modal.analysis", "scipy.cluster.hierarchy", "scipy.special",
           # the report's figures are drawn on the workers too (Matplotlib's Agg)
           "pipeline.report", "threadpoolctl"]
#: What the client needs once the recordings are reduced (the simulation, the tables, the
#: report): imported on a thread of its own while the pool starts and reduces, where the client
#: waits anyway, rather than after it (about a second on the critical path).
CLIENT_MODULES = ("pipeline.simulate", "pipeline.tables", "pipeline.report", "pipeline.results",
                  "pandas")
#: Recordings a local worker reduces per task at most: the pool's own cost per task (about
#: 0.25 ms of CPU, pickling and queues) is then shared (see :func:`batches`).
BATCH = 8
#: Bytes of recording keys per batch at most: the worker's message back names them, and must
#: stay under PIPE_BUF (see :func:`pipeline.campaign.jobs._reduce_spooled`).
BATCH_KEY_BYTES = 2048
#: Times a local pool may break (a worker killed) before the run gives up.
POOL_RESTARTS = 3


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
    each on one thread of the numerical libraries (:func:`_one_thread`).

    Parameters
    ----------
    jobs : int
        Worker processes.

    Returns
    -------
    concurrent.futures.ProcessPoolExecutor
        The pool.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_one_thread)


def dask_executor(address: str):
    """The executor of the Dask cluster whose scheduler is at `address` (and its client).

    Connecting waits as long as Dask's configuration says (``distributed.comm.timeouts.connect``,
    30 s unless set, e.g. by ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=5s``).

    Parameters
    ----------
    address : str
        The scheduler (``tcp://host:8786``).

    Returns
    -------
    client : distributed.Client
        The connection (closed by the caller).
    executor : concurrent.futures.Executor
        Its executor.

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
        """The executor (None: work in this process).

        Returns
        -------
        concurrent.futures.Executor or None
            The executor.
        """
        if self._executor is None and self.jobs > 1:
            self._executor = local_pool(self.jobs)
        return self._executor

    def run(self, pending: Iterable[Job], count: int, build: str) -> Iterator[tuple[Job, Outcome]]:
        """The outcomes of `pending`, as they complete.

        Parameters
        ----------
        pending : iterable of Job
            The jobs to reduce, consumed as the workers take them (none held beyond those in
            flight).
        count : int
            How many there are.
        build : str
            Their build folder.

        Yields
        ------
        job : Job
            A job...
        outcome : Outcome
            ... and its outcome, in completion order.
        """
        if self.client is None and (self.jobs <= 1 or count <= 1):
            for job in pending:
                yield job, reduce_job(job)
            return
        if self.client is not None:  # a Dask cluster: one recording per task
            in_flight = 4 * max(1, len(self.client.scheduler_info(n_workers=-1).get("workers", {})))
            tasks = ([job] for job in pending)
            work = reduce_jobs
        else:  # batches, their outcomes back through a spool folder (_reduce_spooled)
            in_flight = 4 * self.jobs
            tasks = batches(pending, count, self.jobs)
            spool = Path(build).resolve() / ".spool"
            spool.mkdir(parents=True, exist_ok=True)
            _clear(spool)  # what a killed run or worker left
            work = functools.partial(_reduce_spooled, spool=str(spool))
        unfinished: dict[int, list[Job]] = {}  # submitted, outcomes not yet yielded
        for attempt in range(POOL_RESTARTS + 1):
            try:
                for task, results in _drain(self.executor(), unfinished, tasks, in_flight, work):
                    for job, result in zip(task, results):
                        yield job, (result if self.client is not None else
                                    _unspooled(result, spool, build))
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


def batches(pending: Iterable[Job], count: int, jobs: int) -> Iterator[list[Job]]:
    """The `count` jobs `pending` cut into the local pool's tasks, in order: up to
    :data:`BATCH` recordings each where there are many (at least 16 tasks per worker remain, so
    that the workers finish together), and no more than :data:`BATCH_KEY_BYTES` of keys.

    Parameters
    ----------
    pending : iterable of Job
        The jobs.
    count : int
        How many.
    jobs : int
        Worker processes.

    Yields
    ------
    list of Job
        The tasks.
    """
    size = max(1, min(BATCH, count // (16 * jobs)))
    task: list[Job] = []
    key_bytes = 0
    for job in pending:
        n = len(job.key.encode())
        if task and (len(task) >= size or key_bytes + n > BATCH_KEY_BYTES):
            yield task
            task, key_bytes = [], 0
        task.append(job)
        key_bytes += n
    if task:
        yield task


def _drain(executor: Executor, unfinished: dict[int, list[Job]], tasks: Iterator[list[Job]],
           in_flight: int, work) -> Iterator[tuple[list[Job], list]]:
    """Submit the tasks `unfinished` (those a broken pool lost) then those of `tasks`, at most
    `in_flight` at a time, to `work`, and yield each task with its results as they complete; a
    task leaves `unfinished` only once its results have been yielded, so that whatever a broken
    pool lost is still there to resubmit."""
    futures: dict[Future, int] = {}
    lost = iter(sorted(unfinished))
    while True:
        while len(futures) < in_flight:
            k = next(lost, None)
            if k is None:
                task = next(tasks, None)
                if task is None:
                    break
                k = max(unfinished, default=-1) + 1
                unfinished[k] = task
            futures[executor.submit(work, unfinished[k])] = k
        if not futures:
            return
        done, _ = wait(futures, return_when=FIRST_COMPLETED)
        for fut in done:
            k = futures.pop(fut)
            results = fut.result()
            yield unfinished.pop(k), results
