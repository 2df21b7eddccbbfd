"""ARCHITECTURE.md's layer table is the import rule: every import in the package, lazy ones
inside functions too, goes to a layer above (or within its own folder), the lab and the
benchmarks stay apart, and the table lists exactly the package's modules."""

from __future__ import annotations

import ast

import pytest
import re

from conftest import ROOT

PKG = ROOT / "pipeline"


def _text() -> str:
    return (ROOT / "ARCHITECTURE.md").read_text()


def lab_max_layer() -> int:
    """The highest layer the lab may import (it solves the FE and writes UFF like the pipeline)."""
    return int(re.search(r"`lab` may import layers 1 to (\d+)", _text()).group(1))


def layers() -> dict[str, int]:
    """Module or folder name -> layer number, from ARCHITECTURE.md's table."""
    text = _text()
    table = text[text.index("<!-- layers: begin -->"):text.index("<!-- layers: end -->")]
    out = {}
    for line in table.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 2 and cells[0].isdigit():
            for name in re.findall(r"`([\w_]+)`", cells[1]):
                assert name not in out, f"{name} is listed twice in ARCHITECTURE.md"
                out[name] = int(cells[0])
    return out


def group_of(path) -> str:
    """The table's name for the module at `path`: its top folder or module below pipeline/."""
    parts = path.relative_to(PKG).with_suffix("").parts
    return "pipeline" if parts == ("__init__",) else parts[0]


def imported_groups(source: str, module: str) -> list[str]:
    """The groups (as :func:`group_of` names them) that `source`, the module `module`
    (``pipeline.x.y``), imports from the package, anywhere in it."""
    found = []
    package = module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            if base == "pipeline":  # `from pipeline import stages` names a module
                targets = [f"pipeline.{a.name}" for a in node.names]
            else:
                targets = [base]
        else:
            continue
        for t in targets:
            if t == "pipeline" or t.startswith("pipeline."):
                name = t.split(".")[1] if "." in t else "pipeline"
                is_module = (PKG / name).is_dir() or (PKG / f"{name}.py").is_file()
                found.append(name if is_module else "pipeline")
    return found


def violations(group: str, targets: list[str], table: dict[str, int]) -> list[str]:
    """What of `targets` the module group `group` may not import."""
    bad = []
    for t in targets:
        if t == group or group == "bench":
            continue
        if t in ("lab", "bench"):
            bad.append(f"{group} imports {t}")
        elif group == "lab":
            if table[t] > lab_max_layer():
                bad.append(f"lab imports {t} (layer {table[t]} > {lab_max_layer()})")
        elif table[t] >= table[group]:
            bad.append(f"{group} (layer {table[group]}) imports {t} (layer {table[t]})")
    return bad


def test_every_import_goes_up_the_layers():
    table = layers()
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        group = group_of(path)
        bad += [f"{path.relative_to(ROOT)}: {v}" for v in
                violations(group, imported_groups(path.read_text(), module), table)]
    assert not bad, "\n".join(bad)


def test_the_table_lists_exactly_the_package():
    table = layers()
    groups = {group_of(p) for p in PKG.rglob("*.py")} - {"lab", "bench"}
    assert groups == set(table), (sorted(groups - set(table)), sorted(set(table) - groups))


def test_the_rule_catches_an_import_down_the_layers():
    table = layers()
    source = "def f():\n    from pipeline.tables import table_5_3\n"
    assert violations("stages", imported_groups(source, "pipeline.stages"), table)
    source = "from pipeline import campaign\n"
    assert violations("tables", imported_groups(source, "pipeline.tables.x"), table)
    assert violations("cli", imported_groups("import pipeline.lab.recreate\n",
                                             "pipeline.cli"), table)
    assert violations("lab", imported_groups("from pipeline import report\n",
                                             "pipeline.lab.x"), table)
    assert not violations("report", imported_groups("from pipeline import plots, __version__\n"
                                                    "from ..tables import render\n",
                                                    "pipeline.report"), table)


def _result_classes():
    """Every frozen dataclass of the package that an estimator or stage returns (its name ends
    in ``Result``, or it is the FE's modes or the simulation), as (module, class name)."""
    found = []
    for path in sorted(PKG.rglob("*.py")):
        if {"lab", "bench"} & set(path.relative_to(PKG).parts):
            continue
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ClassDef) and (node.name.endswith("Result")
                                                   or node.name in ("Modes", "Simulation")):
                found.append((path, node))
    return found


def test_every_result_has_to_dict():
    classes = _result_classes()
    assert len(classes) >= 10, [n.name for _, n in classes]
    missing = [f"{p.relative_to(ROOT)}: {n.name}" for p, n in classes
               if not any(isinstance(f, ast.FunctionDef) and f.name == "to_dict" for f in n.body)]
    assert not missing, f"results without to_dict(): {missing}"


def test_to_dict_is_json_with_complex_as_pairs():
    import json

    import numpy as np

    from pipeline.damping.fit import fit_modes
    from pipeline.damping.realpart import real_part_damping
    from pipeline.records import plain

    from conftest import make_frf, sdof_receptance

    f = np.linspace(6.0, 9.0, 301)
    frf = make_frf(f, sdof_receptance(f, 7.6, 0.01))
    fit = fit_modes(frf, (6.8, 8.4)).to_dict()
    assert json.loads(json.dumps(fit)) == fit
    assert fit["modes"][0]["zeta"] == pytest.approx(0.01, rel=1e-6)
    re_, im_ = fit["modes"][0]["modal_constant"]
    assert isinstance(re_, float) and isinstance(im_, float)
    rp = real_part_damping(frf, (6.8, 8.4), n_boot=200, seed=3).to_dict()
    assert rp["seed"] == 3 and rp["modes"][0]["zeta"] == pytest.approx(0.01, rel=1e-3)
    assert plain((np.float64(1.5), 2 + 1j, np.arange(2), np.bool_(True))) == [1.5, [2.0, 1.0],
                                                                               [0, 1], True]


def _public_functions():
    """Every public function and method of the package (properties are documented as
    attributes, as numpydoc has them), as (module path, qualified name, node)."""
    for path in sorted(PKG.rglob("*.py")):
        def visit(body, prefix=""):
            for node in body:
                if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                    yield from visit(node.body, prefix + node.name + ".")
                elif (isinstance(node, ast.FunctionDef) and not node.name.startswith("_")
                      and not any(isinstance(d, ast.Name) and d.id in ("property",
                                                                        "cached_property")
                                  for d in node.decorator_list)):
                    yield path, prefix + node.name, node
        yield from visit(ast.parse(path.read_text()).body)


def test_every_public_function_has_numpydoc_parameters_and_returns():
    """A public function with arguments documents them under ``Parameters``; one that returns a
    value documents it under ``Returns`` (or ``Yields``)."""
    missing, n = [], 0
    for path, name, node in _public_functions():
        n += 1
        doc = ast.get_docstring(node) or ""
        args = [a.arg for a in node.args.posonlyargs + node.args.args + node.args.kwonlyargs
                if a.arg not in ("self", "cls")] + (["*args"] if node.args.vararg else [])
        # a return of a nested function counts too: the rule errs on the strict side
        returns = any(isinstance(x, ast.Return) and x.value is not None for x in ast.walk(node))
        lacks = [s for s, needed in (("Parameters", bool(args)),
                                     ("Returns", returns and "Yields\n---" not in doc))
                 if needed and f"{s}\n---" not in doc]
        if lacks:
            missing.append(f"{path.relative_to(ROOT)}:{node.lineno} {name}: {', '.join(lacks)}")
    assert n > 300
    assert not missing, "\n".join(missing)


#: Calls that touch files: the builtin open, these methods (Path's) and these module functions.
_READS = {"read_text", "read_bytes", "open"}
_WRITES = {"write_text", "write_bytes", "unlink", "rename", "rmdir", "touch", "mkdir"}
_MODULE_CALLS = {("json", "load"): "read", ("json", "dump"): "write", ("tomllib", "load"): "read",
                 ("np", "load"): "read", ("np", "loadtxt"): "read", ("np", "save"): "write",
                 ("np", "savez"): "write", ("np", "savetxt"): "write", ("os", "replace"): "write",
                 ("os", "remove"): "write", ("os", "rename"): "write", ("shutil", "copy"): "write",
                 ("shutil", "copyfile"): "write", ("shutil", "move"): "write",
                 ("shutil", "rmtree"): "write"}


def file_calls(source: str) -> list[tuple[str, str, int, str | None]]:
    """(read or write, the call, its line, the receiver's name) of every call in `source` that
    touches a file. ``io.BytesIO`` and the like are not files."""
    out = []
    for n in ast.walk(ast.parse(source)):
        if not isinstance(n, ast.Call):
            continue
        f = n.func
        if isinstance(f, ast.Name) and f.id == "open":
            mode = next((a.value for a in n.args[1:2] if isinstance(a, ast.Constant)),
                        next((k.value.value for k in n.keywords
                              if k.arg == "mode" and isinstance(k.value, ast.Constant)), "r"))
            out.append(("write" if set(str(mode)) & set("wax") else "read", "open", n.lineno, None))
        elif isinstance(f, ast.Attribute):
            recv = f.value.id if isinstance(f.value, ast.Name) else None
            if (recv, f.attr) in _MODULE_CALLS:
                out.append((_MODULE_CALLS[recv, f.attr], f"{recv}.{f.attr}", n.lineno, recv))
            elif f.attr in _WRITES:
                out.append(("write", f.attr, n.lineno, recv))
            elif f.attr in _READS and recv not in ("io", "gzip", "webbrowser"):
                out.append(("read", f.attr, n.lineno, recv))
    return out


def io_allowed() -> tuple[str, ...]:
    """The modules and folders ARCHITECTURE.md lets touch files, as paths under pipeline/."""
    text = _text()
    listed = text[text.index("<!-- io: begin -->"):text.index("<!-- io: end -->")]
    return tuple(re.findall(r"`([\w/]+(?:\.py)?)`", listed))


def io_violations(rel: str, source: str, allowed: tuple[str, ...]) -> list[str]:
    """What in module `rel` (a path under pipeline/) breaks the I/O rule."""
    calls = file_calls(source)
    if calls and not rel.startswith(allowed):
        return [f"{rel}:{line}: {call} outside the modules that touch files"
                for _, call, line, _ in calls]
    if rel in ("io/atomic.py", "campaign/state.py"):
        return []
    return [f"{rel}:{line}: {call} on {recv!r}, not on an io.atomic temporary"
            for kind, call, line, recv in calls
            if call in ("write_text", "write_bytes") and not (recv or "").startswith("tmp")]


def test_only_the_edges_touch_files_and_every_write_is_atomic():
    allowed = io_allowed()
    assert "io/" in allowed and "stages/" in allowed and "plots/base.py" in allowed
    found = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG).as_posix()
        if rel.startswith(("lab/", "bench/")):
            continue
        found += io_violations(rel, path.read_text(), allowed)
    assert not found, found


def test_the_io_rule_catches_a_file_read_by_an_estimator_and_a_write_in_place():
    allowed = io_allowed()
    assert io_violations("damping/fit.py", "def f(p):\n    return open(p).read()\n", allowed)
    assert io_violations("modal/x.py", "import numpy as np\nnp.save('x.npy', [1])\n", allowed)
    assert io_violations("stages/x.py", "def f(path):\n    path.write_text('a')\n", allowed)
    assert not io_violations("stages/x.py", "def f(tmp):\n    tmp.write_text('a')\n", allowed)
    assert not io_violations("plots/stage.py", "import io\nbuf = io.BytesIO()\n", allowed)
