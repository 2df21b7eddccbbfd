"""Re-create every experiment the lab knows, under a campaign folder (``pipeline lab recreate``)."""

from __future__ import annotations

from pathlib import Path

from pipeline.lab import section_5_1


def recreate_all(out_dir: Path) -> list[Path]:
    """Write all re-created recordings under `out_dir`; return their paths in write order."""
    return section_5_1.recreate(out_dir)
