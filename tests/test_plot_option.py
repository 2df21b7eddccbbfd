"""`--plot OUT` on the single-file stages: the report's figure of the result, written atomically
in the format its suffix names, the same bytes for the same data; an unknown suffix is refused."""

from __future__ import annotations

import subprocess
import sys

import pytest

from conftest import ROOT

CASES = [
    ["damping", "raw/5.2/mode2_uncontrolled.uff", "--method", "fit", "--band", "6.8", "8.2"],
    ["damping", "raw/5.1/mode1_uncontrolled.uff", "--band", "4.85", "5.12"],
    ["damping", "raw/5.2/mode1_uncontrolled_decay.uff", "--method", "log-decrement"],
    ["k31", "raw/4/uniform_ratio.uff", "--params", "raw/4/uniform_sensor.toml", "--band", "15",
     "60"],
    ["modes", "raw/4/linear_drive.uff"],
]
MAGIC = {".png": b"\x89PNG", ".svg": b"<?xml", ".pdf": b"%PDF"}


def _run(args):
    return subprocess.run([sys.executable, "-m", "pipeline", *args], capture_output=True,
                          text=True, cwd=ROOT)


@pytest.mark.parametrize("args,suffix", [(c, s) for c, s in zip(CASES, [".png", ".svg", ".png",
                                                                        ".pdf", ".svg"])])
def test_plot_writes_the_figure(tmp_path, args, suffix):
    out = tmp_path / f"fig{suffix}"
    res = _run([*args, "--plot", str(out)])
    assert res.returncode == 0, res.stderr
    data = out.read_bytes()
    assert data.startswith(MAGIC[suffix]) and len(data) > 5000
    again = tmp_path / f"again{suffix}"
    _run([*args, "--plot", str(again)])
    assert again.read_bytes() == data  # no dates, no paths that change: the same bytes
    assert not list(tmp_path.glob(".*.tmp"))


def test_an_unknown_plot_format_is_refused(tmp_path):
    res = _run([*CASES[1], "--plot", str(tmp_path / "fig.jpg")])
    assert res.returncode == 2 and res.stderr.strip().endswith("give a .png, .svg or .pdf file "
                                                               "name")
    assert not list(tmp_path.iterdir())
