"""The lab never leaks truth: no reduction module imports pipeline.lab or reads its scenarios."""

from __future__ import annotations

import ast
import subprocess
import sys

import pytest

from conftest import ROOT

PKG = ROOT / "pipeline"
#: The benchmarks, like the tests, generate data with a known truth; they are no stage.
REDUCTION = sorted(p for p in PKG.rglob("*.py")
                   if not {"lab", "bench"} & set(p.relative_to(PKG).parts))


def test_no_stage_imports_the_benchmarks():
    for path in REDUCTION:
        assert "pipeline.bench" not in path.read_text(), path


def _lab_imports(tree: ast.AST, module: str) -> list[str]:
    """Imports of pipeline.lab anywhere in `tree` (lazy ones inside functions too)."""
    nodes = list(ast.walk(tree))
    found = []
    package = module.rsplit(".", 1)[0]
    for node in nodes:
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names if a.name.startswith("pipeline.lab")]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative import: resolve against the package
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            names = [f"{base}.{a.name}" for a in node.names]
            found += [n for n in [base, *names] if n.startswith("pipeline.lab")]
    return found


def test_no_reduction_module_imports_the_lab():
    assert REDUCTION, "no modules found"
    for path in REDUCTION:
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        tree = ast.parse(path.read_text(), filename=str(path))
        assert not _lab_imports(tree, module), path


def test_no_reduction_module_names_the_scenarios():
    for path in REDUCTION:
        text = path.read_text()
        # every module of the lab by name, and its scenario folder
        lab = sorted(p.stem for p in (PKG / "lab").glob("*.py") if p.stem != "__init__")
        for needle in ("scenarios/", "lab/", *(f"lab.{m}" for m in lab),
                       *(m for m in lab if m.startswith("section_"))):
            assert needle not in text, f"{path} mentions {needle!r}"


@pytest.mark.slow
def test_importing_every_stage_loads_no_lab_module():
    modules = [".".join(p.relative_to(ROOT).with_suffix("").parts) for p in REDUCTION
               if p.name != "__main__.py"]
    code = ("import sys\n" + "".join(f"import {m}\n" for m in modules) +
            "bad = [m for m in sys.modules if m.startswith('pipeline.lab')]\n"
            "assert not bad, bad\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=ROOT)
    assert result.returncode == 0, result.stderr


@pytest.mark.slow
def test_the_reduction_runs_with_the_lab_removed(tmp_path):
    """A copy of the tree without pipeline/lab/ reduces raw/ to the same tables, byte for byte:
    no stage can reach the lab's truth at run time (the static checks above only read imports)."""
    import os
    import shutil

    copy = tmp_path / "tree"
    shutil.copytree(ROOT / "pipeline", copy / "pipeline",
                    ignore=shutil.ignore_patterns("lab", "__pycache__"))
    for name in ("Makefile", "pyproject.toml", "constraints.txt"):
        shutil.copy2(ROOT / name, copy / name)
    shutil.copytree(ROOT / "raw", copy / "raw")
    assert not (copy / "pipeline/lab").exists()
    # the editable install's import hook would still find /work/.../pipeline/lab: without
    # site's .pth processing (-S) only the copy and the installed libraries are importable
    import sysconfig

    site = sysconfig.get_paths()["purelib"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(copy), site]))
    probe = subprocess.run([sys.executable, "-S", "-c", "import pipeline.lab"], env=env,
                           capture_output=True, text=True, cwd=tmp_path)
    assert probe.returncode != 0 and "No module named 'pipeline.lab'" in probe.stderr
    res = subprocess.run(
        ["make", "-j2", "--no-print-directory", "-C", str(copy), "BOOTSTRAP=",
         f"PIPELINE={sys.executable} -S -m pipeline", f"REPORTS={copy}/reports", "all"],
        capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr[-2000:]
    produced = sorted((copy / "reports/tables").glob("*.csv"))
    assert len(produced) >= 10
    for path in produced:
        assert path.read_bytes() == (ROOT / "reports/tables" / path.name).read_bytes(), path.name
