"""The one table renderer (pipeline/tables/render.py): layouts to Markdown and LaTeX, and that
no table module typesets text of its own."""

import re
from pathlib import Path

import pytest

from pipeline.tables.render import EMPTY, Layout, grid, latex, markdown, table, tex_escape, with_interval

ROOT = Path(__file__).resolve().parents[1]


def test_grouped_layout_renders_the_same_cells_in_markdown_and_latex():
    frame = grid([("ζ", ("First Mode", "uncontrolled"), "0.0070 (0.0069)"),
                  ("ζ", ("First Mode", "controlled"), "0.0399 (0.0399)"),
                  ("R", ("Second Mode", "controlled"), "1.93 | 2")], index="parameter")
    layout = Layout("Table 9-9. A test", frame, "9-9", intro="Intro.",
                    notes=("Notes:\n\n- `T9-9/x`: 50 % off",))
    md = markdown(layout).splitlines()
    assert md[:4] == ["Table 9-9. A test", "", "Intro.", ""]
    assert md[4] == ("| parameter | First Mode, uncontrolled | First Mode, controlled | "
                     "Second Mode, controlled |")
    assert md[6] == f"| ζ | 0.0070 (0.0069) | 0.0399 (0.0399) | {EMPTY} |"
    assert md[7] == rf"| R | {EMPTY} | {EMPTY} | 1.93 \| 2 |"  # a pipe in a cell is escaped
    assert md[-1] == "- `T9-9/x`: 50 % off"
    tex = latex(layout)
    assert r"\caption{A test}" in tex and r"\label{tab:9-9}" in tex
    assert r"\begin{tabular}{lccc}" in tex
    assert r" & \multicolumn{2}{c}{First Mode} & Second Mode \\" in tex
    assert r"\cmidrule(lr){2-3}" in tex
    assert r"parameter & uncontrolled & controlled & controlled \\" in tex
    assert r"$\zeta$ & 0.0070 (0.0069) & 0.0399 (0.0399) & --- \\" in tex
    assert r"\item T9-9/x: 50 \% off" in tex
    # balanced braces: every LaTeX group the renderer opens it closes
    assert tex.count("{") - tex.count(r"\{") == tex.count("}") - tex.count(r"\}")


def test_several_label_columns():
    frame = table([["a", "1", "x"], ["b", "2", "y"]], ["experiment", "mode", "value"], labels=2)
    md = markdown(Layout("T", frame, "t")).splitlines()
    assert md[2] == "| experiment | mode | value |" and md[5] == "| b | 2 | y |"
    assert r"experiment & mode & value \\" in latex(Layout("T", frame, "t"))


@pytest.mark.parametrize("text, expected", [
    ("50 % & #1_x", r"50 \% \& \#1\_x"), (r"a\b{c}", r"a\textbackslash{}b\{c\}"),
    ("ω_a (Hz)", r"$\omega_{a}$ (Hz)"), ("ζ ± 1 ⚠", r"$\zeta$ $\pm$ 1 (!)"),
    ("`code`", "code"), ("$5", r"\$5")])
def test_tex_escape(text, expected):
    assert tex_escape(text) == expected


def test_with_interval_adds_the_precision_that_tells_the_bounds_apart():
    assert with_interval(4.94, 4.939, 4.941, ".4f") == "4.9400 [4.9390, 4.9410]"
    assert with_interval(4.94, 4.93996, 4.94004, ".4f") == "4.94000 [4.93996, 4.94004]"
    assert with_interval(0.012200, 0.0121972, 0.0122018, ".6g") == \
        "0.0122 [0.0121972, 0.0122018]"
    assert with_interval(1.0, 1.0, 1.0, ".3f") == "1.000000000000 [1.000000000000, 1.000000000000]"
    with pytest.raises(ValueError, match="spec"):
        with_interval(1.0, 0.9, 1.1, "{:.3f}")


def test_no_table_module_typesets_its_own_text():
    """Markdown rules and LaTeX environments come from the renderer alone."""
    for path in sorted((ROOT / "pipeline").rglob("*.py")):
        if path.name == "render.py":
            continue
        text = path.read_text(encoding="utf-8")
        assert "|---" not in text and r"\begin{tabular}" not in text, path
        assert not re.search(r"\\\\(midrule|toprule|bottomrule)", text), path
