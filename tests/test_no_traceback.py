"""Every CLI stage over every file of the test corpora (good and bad): each ends with exit 0 or
the pipeline's own error (exit 2, one line), never a traceback."""

from __future__ import annotations

import pytest

from pipeline.cli import main

from conftest import ROOT

CORPORA = [ROOT / "tests/data/real", ROOT / "tests/data/bad"]
FILES = sorted(p for c in CORPORA for p in c.rglob("*")
               if p.is_file() and p.suffix not in (".md", ".py") and p.name != "LICENSE")
FILES += [ROOT / "raw/5.2/mode2_controlled.uff", ROOT / "raw/5.2/mode1_controlled_decay.uff",
          ROOT / "raw/fe/yframe.bdf", ROOT / "tests/data/bad"]  # and a folder given as a file
PARAMS = str(ROOT / "raw/4/uniform_sensor.toml")


def _commands(path: str, out: str) -> list[list[str]]:
    cmds = [["ingest", path, out, "--kind", "frf"], ["ingest", path, out, "--kind", "time"],
            ["damping", path, "--method", "log-decrement"],
            ["damping", path, "--method", "log-decrement", "--band", "5", "8.5"],
            ["damping", path, "--method", "sine-fit"],
            ["compare", path, "--band", "4.8", "5.2"],
            ["modes", path], ["modes", path, "--band", "0", "30", "--form", "accelerance"],
            ["voltage", path, "--band", "1", "10"],
            ["k31", path, "--params", PARAMS],
            ["coupling", path, path, "--params", PARAMS, "--drive-v", "200"],
            ["fe", path, "--modes", "3"],
            ["modal", path], ["modal", path, path, "--band", "0", "30"],
            ["frf", path, "--input", "1", "-o", out + ".uff"],
            ["frf", path, path, "--input", "1", "--impact", "-o", out + ".uff"],
            ["compare", path, "--manifest", str(ROOT / "raw/experiments.toml"), "--recording",
             "5.2-ystructure-mode2/controlled.frf"]]
    for band in (("0", "30"), ("4.8", "5.2"), ("6.8", "8.2")):
        cmds += [["damping", path, "--band", *band, "--n-boot", "200"],
                 ["damping", path, "--band", *band, "--method", "fit"],
                 ["damping", path, "--band", *band, "--method", "half-power"],
                 ["damping", path, "--band", *band, "--method", "fit", "--modes", "2",
                  "--form", "accelerance"]]
    return cmds


@pytest.mark.slow
@pytest.mark.filterwarnings("error")  # no printed warnings either
@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_stage_raises_a_traceback(path, tmp_path, capsys):
    for argv in _commands(str(path), str(tmp_path / "out.csv")):
        try:
            status = main(argv)
        except SystemExit as stop:  # argparse's own usage errors
            status = stop.code
        err = capsys.readouterr().err
        assert status in (0, 2), (argv, status, err)
        if status == 2:
            lines = err.strip().splitlines()
            assert len(lines) == 1 and (lines[0].startswith("error: ") or
                                        lines[0].startswith("usage:") or "error:" in lines[0]), \
                (argv, err)
