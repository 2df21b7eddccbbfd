"""Test geometry from UFF files (15/2411 nodes, 18/2420 systems, 82 trace lines, 2412 elements,
164 units): real exports read to the values they hold, local systems turned global, defects
refused by name, and the geometry carried through an FRF set's modal analysis."""

from __future__ import annotations

import re

import numpy as np
import pytest

from pipeline.errors import InputError
from pipeline.io import geometry, uffwrite
from pipeline.records import Geometry

from conftest import ROOT

REAL = ROOT / "tests/data/real/pyuff"


def test_a_testlab_export_with_a_rotated_system_per_node():
    """Simcenter Testlab's geometry export: 36 nodes in global coordinates, each with its own
    displacement system (dataset 18). pyuff's test_18 asserts SYS1's points: origin
    (-2.4, -0.95, 0), x point (-3.4, -0.95, 0), xz point (-3.4, -0.95, -1), so node 1's local
    +x is global -X, its local +z global -Z."""
    g = geometry.read(REAL / "TestLab_161_164_18_15_82.uff")
    assert g.nodes.size == 36 and g.length_unit == "m"  # dataset 164, length factor 1
    assert np.allclose(g.xyz[g.index(1)], [-2.4, -0.95, 0.0])
    assert np.allclose(g.direction(1, 1), [-1, 0, 0], atol=1e-6)
    assert np.allclose(g.direction(1, 3), [0, 0, -1], atol=1e-6)
    assert np.allclose(g.direction(1, 2), [0, 1, 0], atol=1e-6)
    assert np.allclose(g.direction(1, -1), [1, 0, 0], atol=1e-6)
    assert g.direction(1, 4) is None and g.direction(999, 1) is None
    # the three trace lines ("Massif", "Stator", "Dalle"): 7 + 16 + 7 segments, 0 = pen up
    assert len(g.lines) == 30 and (2, 5) in g.lines and (18, 30) in g.lines
    assert (3, 4) in g.lines and (0, 30) not in g.lines


def test_millimetres_are_turned_into_metres_by_the_units_dataset():
    """heat_engine_housing.uff: dataset 164 is code 5 (mm) with a length factor of 1000; node 1
    is written at (-171.1755676269531, 103.6403427124023, 138.48291015625) mm."""
    g = geometry.read(REAL / "heat_engine_housing.uff")
    assert g.length_unit == "m" and g.nodes.size == 10
    assert np.allclose(g.xyz[g.index(1)], [-0.1711755676269531, 0.1036403427124023,
                                           0.13848291015625], rtol=1e-12)


def test_element_edges_and_a_file_without_units():
    """mesh_test_uff2412_mixed.uff: one quadrilateral (3-4-5-6) and four triangles to node 11,
    no dataset 164: eight distinct edges, lengths in the file's own units."""
    g = geometry.read(REAL / "mesh_test_uff2412_mixed.uff")
    assert g.length_unit == "file units"
    assert set(g.lines) == {(3, 4), (4, 5), (5, 6), (3, 6), (3, 11), (4, 11), (5, 11), (6, 11)}


def test_files_without_nodes_have_no_geometry():
    assert geometry.read(REAL / "uff55_translation.uff") is None
    assert geometry.read(REAL / "binary8byte.uff") is None


def _write(path, sets):
    uffwrite.write(path, sets)
    return path


def _nodes(**kw):
    import pyuff

    base = dict(node_nums=np.array([1, 2]), def_cs=np.array([0, 0]), disp_cs=np.array([0, 0]),
                color=np.array([8, 8]), x=np.array([0.0, 1.0]), y=np.array([0.0, 0.0]),
                z=np.array([0.0, 0.0]))
    return pyuff.prepare_2411(**(base | kw))


@pytest.mark.parametrize("sets, expect", [
    (lambda p: [_nodes(disp_cs=np.array([0, 7]))], "uses coordinate system 7, which the file "
                                                    "does not define"),
    (lambda p: [_nodes(), p.prepare_82(trace_num=1, n_nodes=2, color=8, id="l",
                                       nodes=np.array([1, 5]))],
     "trace line 1 names node(s) 5, which the file does not define"),
    (lambda p: [p.prepare_82(trace_num=1, n_nodes=2, color=8, id="l", nodes=np.array([1, 2]))],
     "has trace lines or elements but no nodes"),
    (lambda p: [_nodes(), _nodes(x=np.array([0.0, 2.0]))], "node 2 is defined twice"),
    (lambda p: [p.prepare_2420(Part_UID=1, Part_Name="x", CS_sys_labels=[3], CS_types=[1],
                               CS_colors=[8], CS_names=["cyl"],
                               CS_matrices=[np.vstack([np.eye(3), np.zeros(3)])]),
                _nodes(def_cs=np.array([3, 0]))], "coordinate system 3 is cylindrical"),
])
def test_defects_are_refused_by_name(tmp_path, sets, expect):
    import pyuff

    path = _write(tmp_path / "g.uff", sets(pyuff))
    with pytest.raises(InputError, match=re.escape(expect)) as err:
        geometry.read(path)
    assert str(path) in str(err.value)


def test_a_geometry_with_rotated_node_systems_is_written_and_read_back(tmp_path):
    """geometry.datasets writes what geometry.read reads: positions, each node's axes (as a
    dataset 2420 where rotated), units and lines."""
    c, s = np.cos(0.3), np.sin(0.3)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    g = Geometry(nodes=np.array([1, 2, 5]), xyz=np.array([[0, 0, 0], [0.5, 0, 0], [1, 0.2, 0]]),
                 length_unit="m", frames=np.array([np.eye(3), rot, rot]),
                 lines=((1, 2), (2, 5)), source="test")
    back = geometry.read(_write(tmp_path / "g.uff", geometry.datasets(g)))
    assert np.array_equal(back.nodes, g.nodes) and back.length_unit == "m"
    assert np.allclose(back.xyz, g.xyz) and np.allclose(back.frames, g.frames)
    assert back.lines == g.lines
    assert np.allclose(back.direction(5, 1), [c, s, 0])


def test_the_roving_set_carries_its_geometry_into_the_shapes():
    """The lab's roving test ships the test geometry with its FRFs (UFF 164, 2411, 82): the
    set reads it, and every shape value is placed on it with its direction."""
    from pipeline.modal.analysis import modal_analysis
    from pipeline.modal.frfset import read_set

    fs = read_set([str(ROOT / "raw/6.3/roving_mode4.uff")])
    assert fs.geometry is not None and fs.geometry.length_unit == "m"
    assert {c.node for c in fs.responses} <= set(fs.geometry.nodes.tolist())
    res = modal_analysis(fs, n_modes=1).to_dict()
    assert res["geometry"]["nodes"][0] == {"node": 1, "x": 0.0, "y": 0.0, "z": 0.0}
    for c in res["modes"][0]["shape"]:
        assert c["direction_xyz"] == ([1.0, 0.0, 0.0] if c["dir"] == 1 else [0.0, 1.0, 0.0])
        node = next(n for n in res["geometry"]["nodes"] if n["node"] == c["node"])
        assert c["xyz"] == [node["x"], node["y"], node["z"]]


def test_a_geometry_file_beside_the_frf_files_and_a_conflict(tmp_path):
    """Test systems export the geometry as a file of its own: the set takes it from there; two
    files placing one node differently are refused, naming both."""
    from pipeline.modal.frfset import read_set

    frfs = ROOT / "raw/6.3/roving_mode4.uff"
    g = geometry.read(frfs)
    only = _write(tmp_path / "geometry.uff", geometry.datasets(g))
    fs = read_set([str(only), str(frfs)])
    assert np.array_equal(fs.geometry.nodes, g.nodes)
    moved = Geometry(g.nodes, g.xyz + 0.01, g.length_unit, g.frames, g.lines, "x")
    other = _write(tmp_path / "moved.uff", geometry.datasets(moved))
    with pytest.raises(InputError, match="node 1 is placed differently by .*geometry.uff and "
                                         ".*moved.uff"):
        read_set([str(only), str(other), str(frfs)])


def test_the_modal_command_writes_the_geometry_with_the_shapes(tmp_path):
    """`pipeline modal --uff` writes the set's geometry before the shapes, so that another
    tool draws them on it: read back by pyuff, every shape node is a geometry node."""
    import pyuff

    from pipeline.cli import main

    out = tmp_path / "modes.uff"
    assert main(["modal", str(ROOT / "raw/6.3/roving_mode4.uff"), "--uff", str(out)]) == 0
    written = pyuff.UFF(str(out))
    types = [int(t) for t in written.get_set_types()]
    assert types[:2] == [164, 2411] and 82 in types and 55 in types
    nodes = set(int(n) for n in written.read_sets(1)["node_nums"])
    shape = written.read_sets(types.index(55))
    assert set(int(n) for n in shape["node_nums"]) <= nodes
    assert geometry.read(out).nodes.tolist() == sorted(nodes)


def _plate(phase_deg: float = 0.0) -> tuple[dict, list[dict]]:
    """A 3 x 3 plate in the xy plane, measured out of plane (z) at 8 of its nodes (node 9 not
    measured, and on no line): the first bending mode, node 1 lagging by `phase_deg`."""
    nodes = [{"node": 3 * r + c + 1, "x": 0.5 * c, "y": 0.5 * r, "z": 0.0}
             for r in range(3) for c in range(3)]
    lines = [[1, 2], [2, 3], [4, 5], [5, 6], [7, 8], [1, 4], [4, 7], [2, 5], [5, 8], [3, 6]]
    shape = []
    for n in nodes[:8]:
        v = np.sin(np.pi * (n["x"] + 0.25)) * np.sin(np.pi * (n["y"] + 0.25))
        if n["node"] == 1:
            v = v * np.exp(-1j * np.radians(phase_deg))
        shape.append({"node": n["node"], "dir": 3, "re": float(v.real), "im": float(v.imag),
                      "direction_xyz": [0.0, 0.0, 1.0]})
    return {"nodes": nodes, "lines": lines}, shape


def test_an_animated_shape_moves_out_of_plane_with_each_point_s_phase():
    """A plate's out-of-plane mode (which a view in the plate's plane draws as nothing) is drawn
    in the axonometric view: each measured node's circle moves over the cycle's frames by
    Re(shape exp(j phi)), node 1 lagging 90 degrees passes its extreme a quarter cycle later,
    the node without a measurement (or a line) is marked and stays at rest; the same input
    gives the same bytes."""
    import xml.etree.ElementTree as ET

    from pipeline.plots import animated_shapes
    from pipeline.plots.animated import FRAMES

    geometry, shape = _plate(90.0)
    mode = {"fn_hz": 12.5, "zeta": 0.01, "mpc": 0.9, "shape": shape}
    svg = animated_shapes(geometry, [mode, {**mode, "fn_hz": 13.0}], title="plate")
    assert svg == animated_shapes(geometry, [mode, {**mode, "fn_hz": 13.0}], title="plate")
    ns = {"s": "http://www.w3.org/2000/svg"}
    root = ET.fromstring(svg)
    circles = root.findall(".//s:circle", ns)
    assert len(circles) == 2 * 9                               # every node, in both panels
    by_node = {c.get("data-node"): c for c in circles[:9]}
    assert by_node["9"].find("s:animate", ns) is None and by_node["9"].get("fill") == "#fff"

    def cy(node: str) -> np.ndarray:
        a = [x for x in by_node[node].findall("s:animate", ns) if x.get("attributeName") == "cy"]
        return np.array([float(v) for v in a[0].get("values").split(";")])

    one, five = cy("1"), cy("5")
    assert one.size == FRAMES + 1 and one[0] == one[-1]
    assert np.ptp(five) > 20                                   # out of plane: it moves on screen
    # node 5 (in phase) at its extreme at frame 0; node 1 (lagging 90 deg) a quarter later
    assert int(np.argmax(np.abs(five - five.mean()))) % (FRAMES // 2) == 0
    assert int(np.argmax(np.abs(one - one.mean()))) % (FRAMES // 2) == FRAMES // 4
    flat = animated_shapes(geometry, [{**mode, "shape": [dict(c, direction_xyz=[1.0, 0.0, 0.0])
                                                         for c in shape]}])
    # moving in its own plane, the plate is drawn in that plane: node 9 at rest at (x, y) max
    c9 = [c for c in ET.fromstring(flat).findall(".//s:circle", ns) if c.get("data-node") == "9"]
    c1 = [c for c in ET.fromstring(flat).findall(".//s:circle", ns) if c.get("data-node") == "1"]
    assert float(c9[0].get("cx")) > float(c1[0].get("cx")) and \
        float(c9[0].get("cy")) < float(c1[0].get("cy"))


def test_a_plate_s_out_of_plane_mode_is_drawn_off_its_plane():
    """The static view projected every shape onto the structure's own plane, so a plate's
    out-of-plane mode drew its lines at rest only (issue 37's empty panels): drawn now in the
    axonometric view, the moved lines leave the lines at rest by a tenth of the plate's size."""
    from pipeline.plots import shape_on_geometry

    geometry, shape = _plate()
    shape = [dict(c, re_ci95=[0.99 * c["re"], 1.01 * c["re"]]) for c in shape]
    fig = shape_on_geometry(geometry, shape)
    lines = fig.axes[0].get_lines()
    rest = [ln for ln in lines if ln.get_color() == "0.75"]
    moved = [ln for ln in lines if ln.get_color() == "C1" and ln.get_linestyle() == "-"]
    assert len(rest) == len(moved) == len(geometry["lines"])
    shift = max(float(np.max(np.abs(m.get_ydata() - r.get_ydata()))) for m, r in zip(moved, rest))
    assert shift > 0.05 * 1.0                     # the plate is 1 m across; peak moves 0.1 m
    assert "axonometric" in fig.axes[0].get_xlabel()


def test_the_modal_command_animates_the_shapes_or_refuses_before_writing(tmp_path, capsys):
    """`--animate OUT.svg` writes the modes moving on the set's geometry beside the JSON; a set
    without a geometry, or a file that is not .svg, is one error line with exit 2 and nothing
    written."""
    from pipeline.cli import main

    moving, out = tmp_path / "moving.svg", tmp_path / "modes.json"
    assert main(["modal", str(ROOT / "raw/6.3/roving_mode4.uff"), "--animate", str(moving),
                 "-o", str(out)]) == 0
    svg = moving.read_text(encoding="utf-8")
    assert svg.startswith("<svg") and svg.count("<animate ") > 10 and out.exists()
    from pipeline.bench.modal import SetCase, h1_records

    bare = tmp_path / "bare.uff"  # an FRF set without nodes and trace lines
    uffwrite.write(bare, [d for r in h1_records(SetCase("bare", ((30.0, 0.01),), 4, 100.0), 1)
                          for d in uffwrite.frf_datasets(r.freq_hz, r.h, r.coherence,
                                                         response=r.response,
                                                         reference=r.reference, settings={})])
    capsys.readouterr()
    for target, why in ((tmp_path / "a.svg", "needs the test's geometry"),
                        (tmp_path / "a.png", "must end in .svg")):
        status = main(["modal", str(bare if why.startswith("needs") else
                                    ROOT / "raw/6.3/roving_mode4.uff"),
                       "--animate", str(target), "-o", str(tmp_path / "b.json")])
        err = capsys.readouterr().err
        assert status == 2 and err.startswith("error: ") and why in err and err.count("\n") == 1
        assert not target.exists() and not (tmp_path / "b.json").exists()


def test_a_node_table_is_read_in_metres_and_takes_lines_named_apart(tmp_path):
    """Issue 37's geometry without a UFF file: a node table (any delimiter the CSV reader takes,
    one length unit) is read in metres, y and z may be left out, and `with_lines` draws chains
    on it; defects are refused by name."""
    table = tmp_path / "nodes.csv"
    table.write_text("# exported by hand\nNode;X [mm];Y [mm]\n3;500,0;40\n1;0;0\n2;250;0\n")
    g = geometry.load(table)
    assert list(g.nodes) == [1, 2, 3] and g.length_unit == "m" and g.lines == ()
    np.testing.assert_allclose(g.xyz, [[0, 0, 0], [0.25, 0, 0], [0.5, 0.04, 0]])
    assert np.allclose(g.direction(3, -2), [0, -1, 0])
    lined = geometry.with_lines(g, [(1, 2, 0, 2, 3), (3, 1)])
    assert lined.lines == ((1, 2), (2, 3), (1, 3))
    (tmp_path / "plain.txt").write_text("node x\n1 0.0\n2 1.5\n")
    assert geometry.load(tmp_path / "plain.txt").length_unit == "file units"
    for text, why in (("node,x [mm],y [m]\n1,0,0\n", "in different units (x: mm, y: m)"),
                      ("node,x\n1,0\n1,2\n", "node 1 is given twice"),
                      ("node,x\n1.5,0\n", "node 1.5 is not a positive integer"),
                      ("id,x\n1,0\n", "lacks node and x"),
                      ("node,x [s]\n1,0\n", "unit 's' is not a unit of displacement")):
        table.write_text(text)
        with pytest.raises(InputError, match=re.escape(why)) as err:
            geometry.load(table)
        assert err.value.file == str(table)
    with pytest.raises(InputError, match="trace line 2 names node"):
        geometry.with_lines(g, [(1, 2), (2, 9)])
    with pytest.raises(InputError, match="holds no nodes"):
        geometry.load(ROOT / "raw/5.2/mode2_uncontrolled.uff")


def test_one_mode_is_drawn_with_both_parts_and_its_complexity():
    """`--plot-modes`' figure (issue 37's per-mode plot, complex shapes shown as such): node 1
    lags 60 deg, so the imaginary part (dashed) leaves the plate at rest there, and the
    complexity plot draws one vector per point at its phase; without a geometry, both parts
    along the points with their intervals."""
    from pipeline.plots import mode_view
    from pipeline.plots.animated import projection

    geometry, shape = _plate(phase_deg=60.0)
    shape = [dict(c, re_ci95=[c["re"] - 0.01, c["re"] + 0.01],
                  im_ci95=[c["im"] - 0.01, c["im"] + 0.01]) for c in shape]
    mode = {"fn_hz": 12.5, "fn_ci95_hz": [12.4, 12.6], "zeta": 0.02, "zeta_ci95": [0.018, 0.022],
            "mpc": 0.9, "mpd_deg": 12.0, "shape": shape}
    fig = mode_view({"geometry": geometry, "modes": [mode]}, 1)
    on, plane = fig.axes
    dashed = [ln for ln in on.get_lines() if ln.get_linestyle() == "--" and ln.get_xydata().size]
    assert len(dashed) == len(geometry["lines"])
    vectors = [ln for ln in plane.get_lines() if len(ln.get_xdata()) == 2]
    angles = {round(float(np.degrees(np.arctan2(ln.get_ydata()[1], ln.get_xdata()[1]))))
              for ln in vectors}
    assert len(vectors) == len(shape) and angles == {0, 180, -60}   # in phase, anti, node 1
    assert "MPC 0.900" in plane.get_title() and "12.5 (-0.1/+0.1) Hz" in fig._suptitle.get_text()
    bare = mode_view({"modes": [mode]}, 1)
    assert bare.axes[0].get_xlabel() == "response point" and len(bare.axes[0].containers) == 2
    # a line of nodes along x measured along y is drawn in the x-y plane, not axonometric
    line = np.c_[np.arange(3.0), np.zeros(3), np.zeros(3)]
    np.testing.assert_array_equal(projection(line, np.array([[0.0, 1.0, 0.0]])), np.eye(3)[:2])
    assert projection(line, np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]))[1, 2] != 0
