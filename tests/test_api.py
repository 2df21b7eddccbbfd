"""The documented Python API: every public name resolves, ``import pipeline`` stays cheap, and
every example in the docstrings runs as written (doctest, from the repository's root)."""

from __future__ import annotations

import doctest
import os
import subprocess
import sys

import pytest

import pipeline

from conftest import ROOT


@pytest.mark.parametrize("name", pipeline.__all__)
def test_every_public_name_resolves_and_every_function_has_an_example(name):
    obj = getattr(pipeline, name)
    assert name in dir(pipeline)
    if callable(obj) and not isinstance(obj, type):
        assert ">>> " in (obj.__doc__ or ""), f"{name} has no example"


@pytest.mark.slow
def test_the_docstring_examples_run(monkeypatch):
    monkeypatch.chdir(ROOT)
    finder, runner = doctest.DocTestFinder(), doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    tests = [t for name in pipeline.__all__ for t in finder.find(getattr(pipeline, name), name)
             if t.examples]
    tests += finder.find(pipeline, "pipeline")
    assert len([t for t in tests if t.examples]) >= 13
    for test in tests:
        runner.run(test)
    assert runner.failures == 0


def test_importing_pipeline_imports_no_numerical_library():
    code = ("import sys, pipeline; "
            "print(sorted(m for m in ('numpy', 'scipy', 'pandas') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=dict(os.environ), cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'fit_mode'"):
        pipeline.fit_mode  # noqa: B018
