"""Seeded Monte Carlo draws of the benchmarks' cases on a process pool whose workers die with
the bench (:func:`pipeline.campaign.pool.local_pool`)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence

import numpy as np


def draws(draw: Callable, cases: Sequence, n_draws: int, workers: int, seed: int,
          chunksize: int = 4) -> Iterator[tuple[object, list]]:
    """Each case with ``draw((case, s))`` for its `n_draws` seeds, in order.

    Parameters
    ----------
    draw : callable
        ``draw((case, seed)) -> object``, picklable (a module-level function).
    cases : sequence
        The cases; case k's seeds are child k of ``SeedSequence(seed)`` spawned over all of
        them, so a case's draws depend on its place in `cases`.
    n_draws : int
        Draws per case.
    workers : int
        Processes.
    seed : int
        The part's seed.
    chunksize : int
        Draws sent to a worker at once.

    Yields
    ------
    (case, list)
        The case and its draws' results.
    """
    from pipeline.campaign.pool import local_pool

    with local_pool(workers) as pool:
        for case, child in zip(cases, np.random.SeedSequence(seed).spawn(len(cases))):
            seeds = [int(s.generate_state(1)[0]) for s in child.spawn(n_draws)]
            yield case, list(pool.map(draw, [(case, s) for s in seeds], chunksize=chunksize))
