"""Run one pipeline stage and log its wall time and import time (``make bench``'s PIPELINE).

``python -m pipeline.bench.timed LOG ARGS...`` runs ``python -X importtime -m pipeline ARGS...``,
appends ``stage,wall_s,import_s`` to LOG (the import time is the sum of the top-level imports
that ``-X importtime`` reports), passes the stage's other standard-error lines through, and exits
with the stage's status.
"""

from __future__ import annotations

import subprocess
import sys
import time


def main(argv: list[str]) -> int:
    log, args = argv[0], argv[1:]
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "pipeline", *args],
                          stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    imports = 0.0
    for line in proc.stderr.splitlines():
        if line.startswith("import time:"):
            parts = line.split("|")
            if len(parts) == 3 and parts[2].strip() and not parts[2].startswith("  ") \
                    and parts[1].strip().isdigit():
                imports += int(parts[1]) * 1e-6
        else:
            sys.stderr.write(line + "\n")
    with open(log, "a", encoding="utf-8") as fh:
        fh.write(f"{args[0] if args else ''},{wall:.4f},{imports:.4f}\n")
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
