"""The ``pipeline`` command: one subcommand per stage.

Stages read their inputs, run a pure function on records, and write their output atomically.
Bad input ends with exit status 2 and one line on stderr, ``error: <file>: <what is wrong>``.
"""

from __future__ import annotations

import os
import sys

from threadpoolctl import threadpool_limits

from pipeline.errors import InputError, located

EXIT_INPUT = 2
#: The stages' problems are small: one BLAS / OpenMP thread per process is faster than the
#: libraries' default of one per core, and far faster on a loaded machine (docs/bench.md).
ONE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def main(argv: list[str] | None = None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (``sys.argv[1:]`` by default).

    Returns
    -------
    int
        The exit status: 0, 2 for bad input (one ``error:`` line on stderr), 130 when
        interrupted.
    """
    from pipeline.cli.parser import parser

    args = parser().parse_args(argv)
    try:
        if isinstance(getattr(args, "dataset", None), tuple) and \
                args.func.__name__ not in ("cmd_damping", "cmd_modes"):
            raise InputError(f"pipeline {args.stage} takes one --dataset; a list or all is for "
                             "damping and modes")
        os.environ.update(ONE_THREAD)  # for the libraries a stage loads later (scipy's BLAS)
        with threadpool_limits(limits=1):  # for those loaded already (numpy's)
            status = args.func(args)
    except InputError as err:
        manifest, key = getattr(args, "manifest", None), getattr(args, "recording", None)
        # a campaign's stage reads an intermediate file: name the manifest entry instead
        own = (getattr(args, "input", None), getattr(args, "film", None))
        print(f"error: {located(err, manifest if isinstance(manifest, str) else None, key, own)}",
              file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("error: interrupted; every output written so far is whole, and a rerun resumes",
              file=sys.stderr)
        return 130
    except OSError as err:
        where = f"{err.filename}: " if err.filename else ""
        print(f"error: {where}{err.strerror or err}", file=sys.stderr)
        return EXIT_INPUT
    return status or 0
