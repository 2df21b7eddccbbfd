"""The bad-input corpus (tests/data/bad): every case ends with exit 2 and its one exact line."""

from __future__ import annotations

import subprocess
import sys
import tomllib

import pytest

from pipeline.cli import main

from conftest import ROOT

CASES = tomllib.loads((ROOT / "tests/data/bad/cases.toml").read_text(encoding="utf-8"))["case"]


def test_the_corpus_is_broad():
    assert len(CASES) >= 30
    stages = {c["argv"][0] for c in CASES}
    assert stages >= {"damping", "voltage", "ingest", "fe", "reduce", "tables"}


@pytest.mark.parametrize("case", CASES, ids=lambda c: c["name"])
def test_bad_input_is_refused_with_one_exact_line(case, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "out"
    argv = [a.replace("{out}", str(out)) for a in case["argv"]]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [case["stderr"]]
    assert captured.out == ""
    assert not any(tmp_path.iterdir()), "a refused stage wrote output"


@pytest.mark.slow
def test_no_traceback_from_the_real_command():
    """The same through the console entry point: a subprocess shows no traceback either."""
    for case in CASES[::6]:
        argv = [a.replace("{out}", "/nonexistent-dir/never") for a in case["argv"]]
        result = subprocess.run([sys.executable, "-m", "pipeline", *argv], capture_output=True,
                                text=True, cwd=ROOT)
        assert result.returncode == 2
        assert result.stderr.strip() == case["stderr"]
        assert "Traceback" not in result.stderr
