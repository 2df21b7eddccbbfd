"""Bulk-data reader: field formats, continuations, and every refusal naming line and card."""

from __future__ import annotations

import re

import pytest

from pipeline.cli import main
from pipeline.errors import InputError
from pipeline.io import bdf

from conftest import ROOT

BASE = """BEGIN BULK
GRID    1               0.0     0.0     0.0             345
GRID    2               0.1     0.0     0.0             345
CBAR    1       10      1       2       0.      0.      1.
PBAR    10      20      1.0-5   1.0-10  2.0-11
MAT1    20      2.1+11          .3      7800.
SPC1    1       126     1
ENDDATA
"""


def _deck(tmp_path, text, name="d.bdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_small_field_with_implicit_exponents(tmp_path):
    d = bdf.read(_deck(tmp_path, BASE))
    assert d.properties[10].a_m2 == 1.0e-5 and d.properties[10].i2_m4 == 2.0e-11
    assert d.materials[20].e_pa == 2.1e11
    assert d.grids[2].x == (0.1, 0.0, 0.0) and d.grids[2].ps == "345"
    assert d.bars[1].v == (0.0, 0.0, 1.0)


def test_shipped_deck_sections_and_large_field(tmp_path):
    d = bdf.read(ROOT / "raw/fe/yframe.bdf")
    assert d.case_control == {"SPC": "100", "METHOD": "100"}
    assert d.properties[100].i2_m4 == 5.85325e-14  # large-field continuation kept 16 characters
    assert d.coords[2].c == (-1.0, 1.19, 0.0)  # small-field continuation
    assert d.eigrs[100].nd == 10 and d.eigrs[100].norm == "MASS"
    assert len(d.grids) == 33 and len(d.bars) == 32 and len(d.rigid_bars) == 2


def test_free_field_and_crlf_and_tabs(tmp_path):
    text = BASE.replace("PBAR    10      20      1.0-5   1.0-10  2.0-11",
                        "PBAR,10,20,1.0-5,1.0-10,2.0-11")
    text = text.replace("GRID    2               0.1", "GRID\t2\t\t0.1")
    d = bdf.read(_deck(tmp_path, text.replace("\n", "\r\n")))
    assert d.properties[10].i1_m4 == 1.0e-10
    assert d.grids[2].x[0] == 0.1


@pytest.mark.parametrize("old,new,message", [
    ("CBAR    1       10", "CBAR    1       11", "line 4: CBAR 1 names PBAR 11, which the deck does not define"),
    ("PBAR    10      20", "PBAR    10      21", "line 5: PBAR 10 names MAT1 21"),
    ("CBAR    1       10      1       2", "CBAR    1       10      1       9", "names GRID 9"),
    ("SPC1    1       126     1", "SPC1    1       126     7", "SPC1 1 names GRID 7"),
    ("MAT1    20      2.1+11", "MAT1    20      abc", "line 6: MAT1 20: field 3 (E) = 'abc' is not a real"),
    ("GRID    2       ", "GRID    2.5     ", "line 3: GRID 2.5: field 2 (ID) = '2.5' is not an integer"),
    ("SPC1    1       126     1", "SPC1    1       129     1", "field 3 (C) = '129' is not a component"),
    ("SPC1    1       126     1", "CQUAD4  1       126     1", "card CQUAD4 is not supported"),
    ("GRID    2               0.1", "GRID    1               0.1", "GRID 1 is defined twice"),
    ("MAT1    20      2.1+11", "MAT1    20      -2.1+11", "Young's modulus E (field 3) must be given and positive"),
    ("BEGIN BULK\n", "BEGIN BULK\n+C      1.0\n", "line 2: continuation line '+C' has no parent card"),
    ("ENDDATA", "+C      1.0\nENDDATA", "line 7: SPC1 1: field 10 (G7) = '1.0' is not an integer"),
])
def test_refusals_name_line_and_card(tmp_path, capsys, old, new, message):
    assert old in BASE
    path = _deck(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(InputError, match=re.escape(message)) as err:
        bdf.read(path)
    assert err.value.file == str(path)
    assert main(["fe", str(path)]) == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith(f"error: {path}: ") and "\n" not in line


def test_model_refusals(tmp_path):
    from pipeline.fe import normal_modes

    off_plane = BASE.replace("GRID    2               0.1     0.0     0.0",
                             "GRID    2               0.1     0.0     0.1")
    with pytest.raises(InputError, match="GRID 2 lies at Z = 0.1: the frame elements are planar"):
        normal_modes(bdf.read(_deck(tmp_path, off_plane)), 1)
    free = BASE.replace("GRID    2               0.1     0.0     0.0             345",
                        "GRID    2               0.1     0.0     0.0")
    with pytest.raises(InputError, match="components 345 \\(out of plane\\) are free"):
        normal_modes(bdf.read(_deck(tmp_path, free, "f.bdf")), 1)
    axial = BASE.replace("CBAR    1       10      1       2       0.      0.      1.",
                         "CBAR    1       10      1       2       1.      0.      0.")
    with pytest.raises(InputError, match="orientation vector is parallel to the bar"):
        normal_modes(bdf.read(_deck(tmp_path, axial, "a.bdf")), 1)
    with pytest.raises(InputError, match="2 DOFs with mass; 5 modes were asked"):
        normal_modes(bdf.read(_deck(tmp_path, BASE, "b.bdf")), 5)


def test_fe_cli_json(tmp_path, capsys):
    assert main(["fe", str(ROOT / "raw/fe/yframe.bdf"), "--modes", "4", "--json"]) == 0
    import json

    out = json.loads(capsys.readouterr().out)
    assert [m["mode"] for m in out["modes"]] == [1, 2, 3, 4]
    assert out["modes"][0]["eigenvalue"] == pytest.approx(76.00008, rel=1e-5)
    assert out["modes"][3]["freq_hz"] == pytest.approx(39.32687, rel=1e-5)
    shapes = tmp_path / "s.csv"
    assert main(["fe", str(ROOT / "raw/fe/yframe.bdf"), "--modes", "2", "--shapes", str(shapes),
                 "-o", str(tmp_path / "o.json")]) == 0
    lines = shapes.read_text().splitlines()
    assert lines[0] == "mode,grid,x_m,y_m,t1,t2,r3" and len(lines) == 1 + 2 * 33
