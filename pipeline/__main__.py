"""``python -m pipeline``: the same command line as the ``pipeline`` console script.

Where ``PIPELINE_WORKER_DIR`` is set (the Makefile sets it), the command runs in a warm worker
process that has imported the numerical libraries once (:mod:`pipeline.worker`); elsewhere, or
where no worker can run it, in this process. The result is the same either way.
"""

import sys

from pipeline import worker

_code = worker.delegate(sys.argv[1:])
if _code is None:
    _code = worker.run_here(sys.argv[1:])
worker.exit_like(_code)
