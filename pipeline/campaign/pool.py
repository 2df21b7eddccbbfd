"""Where the campaign's work runs: a local process pool (loky, joblib's executor) or a Dask
cluster's executor, and the loop that keeps it fed and resubmits what a lost worker held.

Both are well-kept libraries' executors; the engine adds only the loop. loky reports a worker
that died (:class:`loky.process_executor.TerminatedWorkerError`, also where it died half-way
through sending its result) and its workers are started by a process of its own, not forked
from this one's threads; each worker here also asks the kernel to kill it when the engine dies
(:func:`die_with_parent`).
"""

from __future__ import annotations

import logging
import os
import sys
from concurrent.futures import FIRST_COMPLETED, CancelledError, Executor, Future, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Iterable, Iterator

from threadpoolctl import threadpool_limits

from pipeline.campaign.jobs import Job, Outcome, reduce_job
from pipeline.errors import InputError

#: Recordings a local worker reduces per task at most where there are many (at least 16 tasks
#: per worker remain, so that the workers finish together): the pool's cost per task (pickling,
#: its queues) is shared. At 10^4 fits of 1.25 ms each on 2 workers one per task cost the engine
#: 2.1 x the estimator's time beyond it.
BATCH = 8
#: Times a local pool may lose a worker (killed, out of memory) before the run gives up.
POOL_RESTARTS = 3
#: Seconds a Dask cluster may go without finishing a task while it has no worker, before the
#: run ends with an error naming the scheduler.
NO_WORKER_S = 30.0


def reduce_jobs(task: list[Job]) -> list[Outcome]:
    """:func:`~pipeline.campaign.jobs.reduce_job` on each job of `task`, in a worker.

    Parameters
    ----------
    task : list of Job
        The jobs.

    Returns
    -------
    list of Outcome
        Their outcomes, in order.
    """
    with threadpool_limits(limits=1):  # a Dask worker's threads each with one BLAS thread
        return [reduce_job(job) for job in task]


def _batches(pending: Iterable[Job], size: int) -> Iterator[list[Job]]:
    """`pending` cut into tasks of `size` jobs (the last shorter)."""
    task: list[Job] = []
    for job in pending:
        task.append(job)
        if len(task) == size:
            yield task
            task = []
    if task:
        yield task


def die_with_parent(parent: int | None = None) -> None:
    """A worker's initializer: the kernel kills the worker when the process that started it dies
    (Linux's PR_SET_PDEATHSIG), and the numerical libraries' thread pools run on one thread.

    loky's workers otherwise outlive a kill -9 of the engine, idle until their timeout (300 s),
    and go on writing what they were computing. `parent` is the engine's process id: a worker
    whose engine died before this call ran (while it was starting) has another parent by then
    and ends at once (its own parent id read here would be the orphan's, and match). The
    pool's workers are the parallelism: with a BLAS pool each as wide as the machine, the
    shipped campaign's reductions took 1.7 x longer on 2 CPUs.

    Parameters
    ----------
    parent : int, optional
        The process id the worker must still be the child of (default: its parent now).
    """
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # 1: PR_SET_PDEATHSIG
        if os.getppid() != (parent if parent is not None else os.getppid()):
            os._exit(1)  # the engine died before the call
    threadpool_limits(limits=1)


def local_pool(jobs: int) -> Executor:
    """A loky process pool of `jobs` workers that die with this process (:func:`die_with_parent`).

    Parameters
    ----------
    jobs : int
        Worker processes.

    Returns
    -------
    loky.ProcessPoolExecutor
        The pool.
    """
    from loky import ProcessPoolExecutor

    # loky's resource tracker, started with the first pool, reports at its exit a semaphore of
    # a worker killed at shutdown that it has already unlinked itself ("There appear to be 1
    # leaked semlock objects ...", "FileNotFoundError"): a notice on stderr after the run's one
    # error line, with nothing left behind. It is started with that warning filtered out.
    before = os.environ.get("PYTHONWARNINGS")
    os.environ["PYTHONWARNINGS"] = ",".join(filter(None, (before, TRACKER_NOTICE)))
    try:
        return ProcessPoolExecutor(max_workers=jobs, initializer=die_with_parent,
                                   initargs=(os.getpid(),))
    finally:
        if before is None:
            del os.environ["PYTHONWARNINGS"]
        else:
            os.environ["PYTHONWARNINGS"] = before


#: The warning filter the resource tracker of :func:`local_pool` starts with.
TRACKER_NOTICE = "ignore:resource_tracker:UserWarning"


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
    (started on first use, started again where a worker was lost), else, for one job, this
    process. The recordings run on it, then the report's figures."""

    def __init__(self, jobs: int, scheduler: str | None = None):
        self.jobs = jobs
        self.scheduler = scheduler
        self._meanwhile = None
        self._levels = _quiet(DASK_LOGGERS) if scheduler else {}
        try:
            self.client, self._executor = dask_executor(scheduler) if scheduler else (None, None)
        except BaseException:
            _restore(self._levels)
            raise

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

    def run(self, pending: Iterable[Job], count: int,
            meanwhile=None) -> Iterator[tuple[Job, Outcome]]:
        """The outcomes of `pending`, as they complete.

        Parameters
        ----------
        pending : iterable of Job
            The jobs to reduce, consumed as the workers take them.
        count : int
            How many there are.
        meanwhile : callable, optional
            Called once, in this thread, as soon as the workers have their first tasks (what
            the client needs after the reduction, imported while it waits anyway).

        Yields
        ------
        job : Job
            A job...
        outcome : Outcome
            ... and its outcome, in completion order.

        Raises
        ------
        InputError
            The local pool lost a worker more than POOL_RESTARTS times; the cluster lost its
            scheduler, or had no worker for NO_WORKER_S.
        """
        if self.client is None and (self.jobs <= 1 or count <= 1):
            for job in pending:
                yield job, reduce_job(job)
            return
        self._meanwhile = meanwhile
        size = 1 if self.client is not None else max(1, min(BATCH, count // (16 * self.jobs)))
        tasks = _batches(pending, size)
        unfinished: dict[int, list[Job]] = {}  # submitted, outcomes not yet yielded
        in_flight = 4 * (self.jobs if self.client is None else self._cluster_size())
        for attempt in range(POOL_RESTARTS + 1):
            try:
                yield from self._drain(unfinished, tasks, max(in_flight, 4))
                return
            except BrokenProcessPool as err:  # loky's TerminatedWorkerError among them
                if self.client is not None:
                    raise
                self._executor.shutdown(wait=True, kill_workers=True)
                self._executor = None
                if attempt == POOL_RESTARTS:
                    raise InputError(f"the local pool lost a worker {POOL_RESTARTS + 1} times "
                                     f"({type(err).__name__}: killed, or out of memory); what "
                                     "was reduced is kept, rerun to resume") from None
            except (CancelledError, OSError) as err:  # Dask: the scheduler went away
                raise InputError(f"the Dask scheduler was lost during the run ({type(err).__name__})"
                                 "; what was reduced is kept, rerun to resume",
                                 self.scheduler) from None

    def _cluster_size(self) -> int:
        return len(self.client.scheduler_info(n_workers=-1).get("workers", {}))

    def _drain(self, unfinished: dict[int, list[Job]], tasks: Iterator[list[Job]],
               in_flight: int) -> Iterator[tuple[Job, Outcome]]:
        """Submit the tasks `unfinished` (those a lost worker held) then those of `tasks`, at
        most `in_flight` at a time, and yield each job with its outcome as its task completes;
        a task leaves `unfinished` only once yielded, so that what a broken pool lost is
        resubmitted."""
        executor = self.executor()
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
                futures[executor.submit(reduce_jobs, unfinished[k])] = k
            if not futures:
                return
            if self._meanwhile is not None:
                self._meanwhile, meanwhile = None, self._meanwhile
                meanwhile()
            done, _ = wait(futures, timeout=NO_WORKER_S, return_when=FIRST_COMPLETED)
            if not done and self.client is not None and self._cluster_size() == 0:
                raise InputError(f"the Dask cluster has had no worker for {NO_WORKER_S:g} s; "
                                 "start workers, then rerun to resume", self.scheduler)
            for fut in done:
                k = futures.pop(fut)
                outcomes = fut.result()
                yield from zip(unfinished.pop(k), outcomes)

    def close(self) -> None:
        """Shut the executor down (a local pool's workers with it) and close the cluster's
        client."""
        try:
            if self.client is not None:
                self._executor.shutdown(wait=False)
                self.client.close()
            elif self._executor is not None:
                self._executor.shutdown(wait=True, kill_workers=True)
        finally:
            _restore(self._levels)


#: The Dask client's loggers: a lost scheduler is reported by the run's one error line, not by
#: their tracebacks (three of them, as the client retried) before it.
DASK_LOGGERS = ("distributed.client", "distributed.comm", "distributed.core",
                "distributed.batched", "distributed.utils")


def _quiet(names) -> dict:
    """Set the loggers `names` to CRITICAL (after Dask's import, which sets them from its
    configuration); their previous levels."""
    try:
        import distributed  # noqa: F401
    except ImportError:  # dask_executor says so
        return {}
    levels = {name: logging.getLogger(name).level for name in names}
    for name in names:
        logging.getLogger(name).setLevel(logging.CRITICAL)
    return levels


def _restore(levels: dict) -> None:
    for name, level in levels.items():
        logging.getLogger(name).setLevel(level)
