"""Outputs are atomic, raw/ is never written, runs are reproducible, inputs are parsed safely."""

from __future__ import annotations

import hashlib
import re
import subprocess
import sys
import textwrap

import pytest

from conftest import ROOT, make_campaign

UFF = ROOT / "raw/5.1/mode1_uncontrolled.uff"


def _sums(folder):
    return {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*"))
            if p.is_file()}


@pytest.mark.slow
def test_a_stage_killed_before_its_rename_leaves_no_output_and_a_rerun_completes(tmp_path):
    target = tmp_path / "result.json"
    killer = textwrap.dedent(f"""
        import os, signal
        os.replace = lambda *a, **k: os.kill(os.getpid(), signal.SIGKILL)
        from pipeline.cli import main
        main(["damping", {str(UFF)!r}, "--band", "4.85", "5.12", "-o", {str(target)!r}])
    """)
    killed = subprocess.run([sys.executable, "-c", killer], capture_output=True, cwd=ROOT)
    assert killed.returncode == -9  # killed mid-write, after the temporary was complete
    assert not target.exists()
    assert list(tmp_path.glob(".result.json.*.tmp"))  # the killed write's temporary
    rerun = subprocess.run([sys.executable, "-m", "pipeline", "damping", str(UFF), "--band",
                            "4.85", "5.12", "-o", str(target)], capture_output=True, cwd=ROOT)
    assert rerun.returncode == 0 and target.read_text().startswith("{")
    assert not list(tmp_path.glob(".result.json.*.tmp"))  # cleaned up by the next write


def test_stages_write_atomically_so_make_need_not_delete_failed_targets():
    """Outputs are whole because every stage renames a finished temporary file into place
    (pipeline.io.atomic); make's .DELETE_ON_ERROR would only remove committed outputs."""
    assert not re.search(r"^\.DELETE_ON_ERROR:", (ROOT / "Makefile").read_text(), re.M)
    direct = re.compile(r"\.write_(text|bytes)\(|open\([^)]*[\"']w")
    for path in sorted((ROOT / "pipeline").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith(("pipeline/lab/", "pipeline/bench/")) or rel in (
                "pipeline/io/atomic.py",):
            continue
        for n, line in enumerate(path.read_text().splitlines(), start=1):
            if direct.search(line):
                assert "atomic_path" in path.read_text() and "tmp." in line, f"{rel}:{n}"


def test_a_failed_run_leaves_raw_unchanged(tmp_path):
    before = _sums(ROOT / "raw")
    failed = subprocess.run([sys.executable, "-m", "pipeline", "damping", str(UFF), "--band",
                             "40", "50", "-o", str(tmp_path / "x.json")], capture_output=True,
                            cwd=ROOT)
    assert failed.returncode == 2
    assert _sums(ROOT / "raw") == before


@pytest.mark.slow
def test_two_make_runs_give_byte_identical_tables(tmp_path, built):
    """A second make from an empty build folder reproduces the first byte for byte."""
    first_out, _ = built
    make_campaign(tmp_path, "all")
    first = {p.relative_to(first_out): h for p, h in _sums(first_out / "reports").items()}
    second = {p.relative_to(tmp_path): h for p, h in _sums(tmp_path / "reports").items()}
    assert first == second and len(first) >= 15


def test_no_unsafe_deserialisation_in_the_package():
    for path in (ROOT / "pipeline").rglob("*.py"):
        text = path.read_text()
        for needle in ("pickle", "eval(", "exec(", "allow_pickle", "yaml.load"):
            assert needle not in text, f"{path} uses {needle}"


def test_a_full_disk_while_an_output_is_written_names_the_output(tmp_path, monkeypatch, capsys):
    """ENOSPC from write() names no file: the error line names the output being written (it
    read `error: No space left on device`), and nothing half-written is left."""
    import errno
    from pathlib import Path

    from pipeline.cli import main

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Path, "write_text", full)
    out = tmp_path / "out.csv"
    assert main(["ingest", str(ROOT / "tests/data/bad/good.uff"), str(out)]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"error: {out}: No space left on device"]
    assert not list(tmp_path.iterdir())
