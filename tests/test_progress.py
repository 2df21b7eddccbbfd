"""The batch progress display: a bar on a terminal, nothing in CI or into a file."""

from __future__ import annotations

import io

from pipeline.progress import progress


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_bar_on_a_terminal(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    monkeypatch.delenv("PIPELINE_NO_PROGRESS", raising=False)
    term = _Terminal()
    assert list(progress(range(4), label="batch", stream=term)) == [0, 1, 2, 3]
    text = term.getvalue()
    assert "batch [" in text and "0/4" in text and "4/4" in text
    assert text.endswith("\r")  # cleared at the end: the line is free for what follows


def test_silent_in_ci_and_into_files(monkeypatch):
    monkeypatch.setenv("CI", "true")
    term = _Terminal()
    assert list(progress(range(4), label="batch", stream=term)) == [0, 1, 2, 3]
    assert term.getvalue() == ""
    monkeypatch.delenv("CI")
    log = io.StringIO()  # a pipe or a log file
    assert list(progress(iter(range(3)), label="batch", stream=log)) == [0, 1, 2]
    assert log.getvalue() == ""
