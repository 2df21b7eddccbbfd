"""The campaign's stages: ``manifest``, ``tables``, ``simulate``, ``reduce`` and ``report``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pipeline import stages
from pipeline.cli.common import emit


def cmd_manifest(args: argparse.Namespace) -> None:
    """``pipeline manifest``: the campaign's recordings and the make rules that reduce them.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Raises
    ------
    InputError
        A bad input file or option (the command line prints it as ``error: <file>: ...``).
    """
    from pipeline import campaign, manifest

    m = manifest.load(args.manifest)
    jobs, found = list(campaign.iter_jobs(m, args.build)), campaign.index(m)
    print(f"{args.manifest}: {m.title}: {len(jobs) + len(found.simulations)} recordings to reduce")
    for job in jobs:
        rec = job.recording
        print(f"  {job.key}: {rec.method} of {rec.path} -> {', '.join(job.outputs())}")
    for rec in found.simulations:
        print(f"  {rec.key}: simulate ({rec.path} and the Table 5-3 results) -> "
              f"{args.build}/{rec.key}.json")
    for table in campaign.TABLE_FILES:
        keys, refs = found.tables.get(table, ([], []))
        if keys or refs:
            print(f"  table {table}: from {len(keys)} results" +
                  (f" and {', '.join(str(r.path) for r in refs)}" if refs else ""))


def cmd_tables(args: argparse.Namespace) -> None:
    """``pipeline tables``: one table built from the stage results.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Raises
    ------
    InputError
        A bad input file or option (the command line prints it as ``error: <file>: ...``).
    """
    from pipeline import manifest
    from pipeline.tables import build_table

    build_table(args.table, manifest.load(args.manifest), args.results, args.output)


def cmd_simulate(args: argparse.Namespace) -> None:
    """``pipeline simulate``: the closed loop of Section 6.2 from the deck and Table 5-3's modes.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Raises
    ------
    InputError
        A bad input file or option (the command line prints it as ``error: <file>: ...``).
    """
    from pipeline import manifest
    from pipeline.tables import load_results
    from pipeline.tables.table_5_3 import mode_estimates

    m = manifest.load(args.manifest)
    out = stages.simulate(m, m.recording(args.recording),
                          mode_estimates(m, load_results(args.results)))
    emit(out, args.output)



def cmd_reduce(args: argparse.Namespace) -> int:
    """``pipeline reduce``: a whole campaign on a local pool or a Dask cluster.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit status: 0, or 2 where recordings were refused.

    Raises
    ------
    InputError
        A bad manifest, an unreachable scheduler.
    """
    from pipeline.campaign import reduce_campaign

    summary, status = reduce_campaign(args.campaign, build=args.build, reports=args.reports,
                                      jobs=args.jobs, scheduler=args.scheduler)
    for line in summary.refused:
        print(f"error: {line}", file=sys.stderr)
    print(summary.line())
    return status


def cmd_report(args: argparse.Namespace) -> None:
    """``pipeline report``: the report from the tables and stage results.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Raises
    ------
    InputError
        A bad input file or option (the command line prints it as ``error: <file>: ...``).
    """
    from pipeline import manifest, report

    report.build(manifest.load(args.manifest), Path(args.build), Path(args.reports))


