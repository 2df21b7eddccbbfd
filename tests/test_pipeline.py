"""End to end through make: raw -> tables, against the thesis (golden) and the lab (metamorphic)."""

from __future__ import annotations

import csv
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pipeline.damping.realpart import zeta_from_extrema
from pipeline.lab import section_5_1

from conftest import ROOT, make_campaign as _make, tree_hashes as _tree

TABLE = "reports/tables/table_5_1"


def _rows(path: Path) -> dict[str, dict[str, str]]:
    with open(path, newline="") as fh:
        return {r["cell_id"]: r for r in csv.DictReader(fh)}


def test_make_leaves_raw_unchanged(built):
    out, before = built
    assert _tree(ROOT / "raw") == before


@pytest.mark.parametrize("table", ["table_4_1", "table_4_2", "table_4_3", "table_4_4",
                                   "table_4_5", "table_5_1", "table_5_2",
                                   "table_5_3", "table_6_1", "table_6_2", "damping_methods"])
def test_committed_tables_are_exactly_what_make_produces(built, table):
    out, _ = built
    for suffix in (".csv", ".md", ".tex"):
        produced = (out / "reports/tables" / table).with_suffix(suffix)
        committed = (ROOT / "reports/tables" / table).with_suffix(suffix)
        assert produced.read_bytes() == committed.read_bytes(), f"{committed} is stale"


def test_results_csv_holds_every_recording_and_the_tables_numbers(built):
    """reports/results.csv (one row per recording, mode and method, built with pandas) is what
    make writes, lists every reduced recording of raw/, and Table 5-3's damping cells are its
    rows: the thesis table is a view of the campaign's results."""
    import pandas as pd

    from pipeline import manifest
    from pipeline.campaign import REFERENCE_KINDS

    out, _ = built
    produced = out / "reports/results.csv"
    assert produced.read_bytes() == (ROOT / "reports/results.csv").read_bytes(), "stale"
    results = pd.read_csv(produced)
    m = manifest.load(ROOT / "raw/experiments.toml")
    keys = {r.key for e in m.experiments for r in e.recordings
            if r.kind not in REFERENCE_KINDS}  # the parameter files and the listing: read as is
    assert set(results["recording"]) == keys
    t53 = _rows(out / "reports/tables/table_5_3.csv")
    for cell in (c for c in t53 if c.startswith("T5-3/zeta_")):
        row = t53[cell]
        condition = cell.split("/")[1].removeprefix("zeta_")
        match = results[(results["source"] == row["source"]) & (results["condition"] == condition)
                        & results["method"].isin(["fit", "log-decrement"])]
        assert any(abs(z / float(row["value"]) - 1) < 1e-5 for z in match["zeta"]), cell


def test_second_make_has_nothing_to_do(built):
    out, _ = built
    question = _make(out, "-q", "all", check=False)
    assert question.returncode == 0, question.stdout + question.stderr


def test_make_help_lists_the_targets():
    result = subprocess.run(["make", "-C", str(ROOT), "help"], capture_output=True, text=True,
                            check=True)
    for target in ("all", "test", "raw", "clean", "help"):
        assert f"  {target} " in result.stdout


def _golden(table: str = "table_5_1") -> list[dict[str, str]]:
    with open(ROOT / f"tests/golden/{table}.csv", newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("golden", _golden(), ids=lambda g: g["cell_id"])
def test_golden_table_5_1(built, golden):
    """Each reduced cell against the printed value, with the tolerance named in the golden file."""
    out, _ = built
    row = _rows(out / "reports/tables/table_5_1.csv")[golden["cell_id"]]
    assert row["printed"] == golden["printed"]
    value, printed, tol = float(row["value"]), float(golden["printed"]), float(golden["tolerance"])
    limit = tol if golden["kind"] == "abs" else tol * abs(printed)
    assert abs(value - printed) <= limit, f"{value} vs printed {printed} (+-{limit})"
    lo, hi = float(row["ci95_lo"]), float(row["ci95_hi"])
    assert lo <= value <= hi
    assert row["source"].startswith("raw/5.1/")


def test_thesis_inconsistencies_are_reported_not_reproduced(built):
    out, _ = built
    rows = _rows(out / "reports/tables/table_5_1.csv")
    z = rows["T5-1/zeta/mode1/uncontrolled"]
    # Eq. (5-1) on the printed 4.94/5.01 Hz is 0.00703 (reference README), printed 0.0069
    assert float(z["from_printed"]) == pytest.approx(0.007035, abs=1e-6)
    assert "thesis inconsistency" in z["note"] and "0.00703" in z["note"]
    r = rows["T5-1/R/mode1"]
    assert float(r["from_printed"]) == pytest.approx(0.0399 / 0.0069, rel=1e-6)
    assert "thesis inconsistency" in r["note"]
    # cells the thesis derived consistently reproduce from its printed inputs
    for cell in ("zeta/mode1/controlled", "zeta/mode2/uncontrolled", "zeta/mode2/controlled"):
        row = rows[f"T5-1/{cell}"]
        decimals = len(row["printed"].split(".")[1])
        assert round(float(row["from_printed"]), decimals) == float(row["printed"])
        assert "inconsistency" not in row["note"]
    assert round(float(rows["T5-1/R/mode2"]["from_printed"]), 3) == 1.928
    md = (out / "reports/tables/table_5_1.md").read_text()
    assert "Notes:" in md and "T5-1/zeta/mode1/uncontrolled" in md


@pytest.mark.slow
def test_changing_a_true_damping_ratio_changes_the_table(tmp_path, built):
    """Metamorphic: zeta of mode 2 (controlled) x1.5 in the lab -> the table follows, nothing else."""
    out, _ = built
    campaign = tmp_path / "campaign"
    campaign.mkdir()
    text = (ROOT / "raw/experiments.toml").read_text()  # the Section 5.1 experiments only
    (campaign / "experiments.toml").write_text(text[:text.index('[[experiment]]\nid = "6.1')])
    scenario = section_5_1.load()
    exp = next(e for e in scenario["experiment"] if e["id"] == "5.1-component-mode2")
    exp["controlled"]["modes"][1]["zeta"] *= 1.5
    section_5_1.recreate(campaign, scenario)
    committed = (ROOT / TABLE).with_suffix(".csv").read_bytes()
    _make(tmp_path / "out", "all", raw=campaign)
    assert (ROOT / TABLE).with_suffix(".csv").read_bytes() == committed  # reports/ untouched
    base = _rows(out / "reports/tables/table_5_1.csv")
    new = _rows(tmp_path / "out/build/reports/tables/table_5_1.csv")
    ratio = float(new["T5-1/zeta/mode2/controlled"]["value"]) / float(
        base["T5-1/zeta/mode2/controlled"]["value"])
    assert ratio == pytest.approx(1.5, rel=0.02)
    assert float(new["T5-1/R/mode2"]["value"]) == pytest.approx(
        1.5 * float(base["T5-1/R/mode2"]["value"]), rel=0.02)
    # the figure of that run follows the recording; the first mode's does not change
    new_fig = tmp_path / "out/build/reports/figures"
    assert (new_fig / "fig5_3.svg").read_bytes() != (out / "reports/figures/fig5_3.svg").read_bytes()
    assert (new_fig / "fig5_2.svg").read_bytes() == (out / "reports/figures/fig5_2.svg").read_bytes()
    # the uncontrolled recordings and the first mode are untouched
    for cell in ("zeta/mode2/uncontrolled", "zeta/mode1/controlled", "omega_a/mode1/uncontrolled",
                 "R/mode1"):
        assert new[f"T5-1/{cell}"]["value"] == base[f"T5-1/{cell}"]["value"]


def test_eq_5_1_table_values_follow_from_the_reduced_extrema(built):
    out, _ = built
    rows = _rows(out / "reports/tables/table_5_1.csv")
    for mode in (1, 2):
        for cond in ("uncontrolled", "controlled"):
            fa = float(rows[f"T5-1/omega_a/mode{mode}/{cond}"]["value"])
            fb = float(rows[f"T5-1/omega_b/mode{mode}/{cond}"]["value"])
            z = float(rows[f"T5-1/zeta/mode{mode}/{cond}"]["value"])
            # the CSV holds 6 significant figures: each frequency is off by up to half a unit of
            # its sixth figure, and zeta ~ ln(f_b / f_a) / 2 by up to half their relative sum
            ulp = [0.5 * 10.0 ** (math.floor(math.log10(x)) - 5) / x for x in (fa, fb)]
            assert zeta_from_extrema(fa, fb) == pytest.approx(z, abs=0.5 * sum(ulp) + 1e-9)


@pytest.mark.parametrize("golden", _golden("table_6_1"), ids=lambda g: g["cell_id"])
def test_golden_table_6_1(built, golden):
    out, _ = built
    rows = _rows(out / "reports/tables/table_6_1.csv")
    row = rows[golden["cell_id"]]
    value = float(row["value"])
    if golden["kind"] == "rel_to_nastran":
        nastran = float(rows[golden["cell_id"].replace("/fe/", "/nastran/")]["value"])
        assert value == pytest.approx(nastran, rel=float(golden["tolerance"]))
        return
    printed = golden["printed"]
    assert row["printed"] == printed
    if golden["kind"] == "round":
        assert float(f"{value:.4g}") == float(printed)
    else:
        assert abs(value - float(printed)) <= float(golden["tolerance"])
        assert "truncated" in row["note"]


def test_table_6_3_pairs_the_roving_test_with_the_fe_by_mac(built):
    """The roving test's four modes pair with FE modes 1-4 by MAC (>= 0.999 on the diagonal, the
    shapes recovered), each frequency difference is the test's over the FE's, and every MAC
    column of the other FE modes is below the pair's."""
    out, _ = built
    rows = _rows(out / "reports/tables/table_6_3.csv")
    fe = _rows(out / "reports/tables/table_6_1.csv")
    for k in (1, 2, 3, 4):
        assert rows[f"T6-3/test{k}/fe_mode"]["value"] == str(k)
        assert float(rows[f"T6-3/test{k}/mac_fe{k}"]["value"]) >= 0.999
        others = [float(rows[f"T6-3/test{k}/mac_fe{j}"]["value"]) for j in range(1, 7) if j != k]
        assert max(others) < 0.5
        f_test, f_fe = float(rows[f"T6-3/test{k}/fn_hz"]["value"]), float(fe[f"T6-1/fe/mode{k}"]["value"])
        assert float(rows[f"T6-3/test{k}/df_percent"]["value"]) == pytest.approx(
            100 * (f_test / f_fe - 1), abs=1e-3)
    md = (out / "reports/tables/table_6_3.md").read_text()
    assert "MAC FE 1" in md and "| 4 |" in md


def test_table_6_1_takes_the_experiment_from_table_5_3_and_flags_the_printed_errors(built):
    out, _ = built
    rows = _rows(out / "reports/tables/table_6_1.csv")
    t53 = _rows(out / "reports/tables/table_5_3.csv")
    for k in range(1, 5):
        f_exp = float(rows[f"T6-1/experiment/mode{k}"]["value"])
        assert f_exp == float(t53[f"T5-3/omega_n/mode{k}"]["value"])
        nastran = float(rows[f"T6-1/nastran/mode{k}"]["value"])
        # the CSV holds 6 significant figures; the error is a small difference of two of them
        # (mode 2: 7.5943 - 7.6000), which amplifies their rounding about 1300 times
        assert float(rows[f"T6-1/error/mode{k}"]["value"]) == pytest.approx(
            abs(nastran - f_exp) / f_exp * 100, rel=2e-3)
    for k in range(5, 11):
        assert rows[f"T6-1/experiment/mode{k}"]["value"] == ""
    # recomputed from the printed frequencies (reference README): 0.51, 0.08, 0.60, 6.53 %
    recomputed = [float(rows[f"T6-1/error/mode{k}"]["from_printed"]) for k in range(1, 5)]
    np.testing.assert_allclose(recomputed, [0.5072, 0.0789, 0.6049, 6.5294], atol=1e-4)
    for k in (3, 4):
        assert "thesis inconsistency" in rows[f"T6-1/error/mode{k}"]["note"]
    assert "misprint 7.037213E+00" in rows["T6-1/nastran/mode3"]["note"]


def test_table_6_1_without_the_y_structure_invents_no_experiment(tmp_path):
    from pipeline.cli import main

    campaign = tmp_path / "fe_only"
    shutil.copytree(ROOT / "raw/fe", campaign / "fe")
    text = (ROOT / "raw/experiments.toml").read_text()
    start = text.index('[[experiment]]\nid = "6.1-nastran-modal"')
    end = text.index("[[experiment]]", start + 10)
    (campaign / "experiments.toml").write_text(text[:text.index("[[experiment]]")] +
                                               text[start:end])
    manifest = str(campaign / "experiments.toml")
    result = tmp_path / "fe.json"
    assert main(["fe", str(campaign / "fe/yframe.bdf"), "--manifest", manifest, "--recording",
                 "6.1-nastran-modal/model.deck", "-o", str(result)]) == 0
    assert main(["tables", "6-1", manifest, str(result), str(tmp_path / "t61")]) == 0
    rows = _rows(tmp_path / "t61.csv")
    for k in range(1, 5):
        assert rows[f"T6-1/experiment/mode{k}"]["value"] == ""
        assert "not reduced" in rows[f"T6-1/experiment/mode{k}"]["note"]


def _printed_number(text: str) -> float:
    """'210 x 10^9' -> 210e9, '≅ 12' -> 12, '> 7000' -> 7000, '±200' -> 200."""
    body = text.replace("≅", "").replace(">", "").replace("±", "").strip()
    if " x 10^" in body:
        mantissa, exponent = body.split(" x 10^")
        return float(mantissa) * 10.0 ** int(exponent)
    return float(body)


@pytest.mark.parametrize("golden", _golden("table_5_3"), ids=lambda g: g["cell_id"])
def test_golden_table_5_3(built, golden):
    out, _ = built
    row = _rows(out / "reports/tables/table_5_3.csv")[golden["cell_id"]]
    assert row["printed"] == golden["printed"]
    value, printed = float(row["value"]), _printed_number(golden["printed"])
    limit = _golden_limit(golden, row)
    assert abs(value - printed) <= limit, f"{value} vs printed {printed} (+-{limit})"
    assert float(row["ci95_lo"]) <= value <= float(row["ci95_hi"])


def _half_unit(printed: str) -> float:
    """Half a unit of the last printed figure: '0.01220' -> 5e-6, '36.91' -> 0.005."""
    body = printed.replace("±", "").strip()
    decimals = len(body.split(".")[1]) if "." in body else 0
    return 0.5 * 10.0 ** -decimals


def _golden_limit(golden: dict, row: dict) -> float:
    if golden["kind"] == "printed+ci":
        value = float(row["value"])
        half = max(value - float(row["ci95_lo"]), float(row["ci95_hi"]) - value)
        return _half_unit(golden["printed"]) + half
    tol = float(golden["tolerance"])
    return tol if golden["kind"] == "abs" else tol * abs(_printed_number(golden["printed"]))


def test_table_5_3_zeta_tolerances_fail_the_wrong_methods(built):
    """The damping tolerances come from the printed precision and the reduced value's interval;
    the estimates of the method that is biased here (half power on the Y-structure's modes 3 and
    4) fall outside them."""
    out, _ = built
    t53 = _rows(out / "reports/tables/table_5_3.csv")
    methods = _rows(out / "reports/tables/damping_methods.csv")
    golden = {g["cell_id"]: g for g in _golden("table_5_3")}
    wrong = [("T5-3/zeta_controlled/mode3", "5.2-ystructure-mode2-3/controlled/mode3/half-power"),
             ("T5-3/zeta_uncontrolled/mode3", "5.2-ystructure-mode2-3/uncontrolled/mode3/half-power"),
             ("T5-3/zeta_controlled/mode4", "5.2-ystructure-mode4/controlled/mode4/half-power")]
    for cell, method in wrong:
        row = t53[cell]
        printed = _printed_number(golden[cell]["printed"])
        other = float(methods[f"methods/{method}"]["value"])
        assert abs(other - printed) > _golden_limit(golden[cell], row), (cell, method, other)


def test_table_5_3_damping_factors_beside_the_text(built):
    out, _ = built
    rows = _rows(out / "reports/tables/table_5_3.csv")
    # reference README: the printed zetas give 2.82, 29.0, 7.25, 4.80 (the text: 2, 28.8, 7.3, 5)
    for mode, expect in zip(range(1, 5), (2.816, 29.0, 7.248, 4.801)):
        row = rows[f"T5-3/factor/mode{mode}"]
        assert float(row["from_printed"]) == pytest.approx(expect, rel=2e-3)
        assert float(row["value"]) == pytest.approx(expect, rel=0.05)


@pytest.mark.parametrize("golden", _golden("table_5_2"), ids=lambda g: g["cell_id"])
def test_golden_table_5_2(built, golden):
    out, _ = built
    row = _rows(out / "reports/tables/table_5_2.csv")[golden["cell_id"]]
    assert row["printed"] == golden["printed"]
    value, printed = float(row["value"]), _printed_number(golden["printed"])
    if golden["kind"] == "exact":
        assert value == pytest.approx(printed, rel=1e-12)
    else:
        assert float(f"{value:.{int(golden['tolerance'])}g}") == pytest.approx(printed, rel=1e-12)
        assert "first term" in row["method"]


def test_damping_methods_table_flags_what_disagrees(built):
    out, _ = built
    rows = _rows(out / "reports/tables/damping_methods.csv")
    assert rows["methods/5.2-ystructure-mode1-free-decay/uncontrolled/mode1/log-decrement"][
        "note"].startswith("reference")
    # mode 4 controlled: a weak mode on a strong residual, where the half-power width fails
    hp = rows["methods/5.2-ystructure-mode4/controlled/mode4/half-power"]
    assert "DISAGREES" in hp["note"]
    # the real part of this phase-rotated ratio FRF (the film buffer's high-pass) depends on how
    # the residual is modelled: refused, not a biased number with a narrow interval
    rp = rows["methods/5.2-ystructure-mode4/controlled/mode4/real-part"]
    assert rp["value"] == "" and "depend on how the other modes' share is modelled" in rp["note"]
    # where the lines do not follow one mode even with a curved residual, it is refused
    rp2 = rows["methods/5.2-ystructure-mode2/controlled/mode2/real-part"]
    assert rp2["value"] == "" and "do not follow one mode" in rp2["note"]
    for cond in ("uncontrolled", "controlled"):
        for method in ("sine-fit", "hilbert-envelope"):
            z = float(rows[f"methods/5.2-ystructure-mode1-free-decay/{cond}/mode1/{method}"]["value"])
            ref = float(rows[f"methods/5.2-ystructure-mode1-free-decay/{cond}/mode1/log-decrement"][
                "value"])
            assert z == pytest.approx(ref, rel=0.01)


def test_table_6_2_checks_the_thesis_remarks(built):
    out, _ = built
    rows = _rows(out / "reports/tables/table_6_2.csv")
    assert float(rows["T6-2/gain_factor"]["value"]) > 1e3  # printed gains are far too small
    assert "mode 1 least controllable" in rows["T6-2/zeta_pred_matched/mode1"]["note"]
    assert "confirmed" in rows["T6-2/ratio/mode4"]["note"]
    assert float(rows["T6-2/ratio/mode2"]["value"]) == pytest.approx(1.0, rel=1e-5)


@pytest.mark.parametrize("table", ["4_1", "4_2"])
def test_golden_tables_4(built, table):
    """Inputs exactly as printed; D to the printed decimals, Q0 to 3 significant figures
    (regression_policy.csv: input_exact / derived_exact)."""
    out, _ = built
    rows = _rows(out / f"reports/tables/table_{table}.csv")
    for cid, row in rows.items():
        value = float(row["value"])
        if cid.endswith("/D/other"):
            decimals = len(row["printed"].split(".")[1]) if "." in row["printed"] else 0
            assert round(value, decimals) == float(row["printed"])
            assert "first term" in row["note"]
        elif cid.endswith("/Q0/other"):
            assert float(f"{value:.3g}") == pytest.approx(_printed_number(row["printed"]),
                                                          rel=1e-12)
        else:
            assert value == pytest.approx(_printed_number(row["printed"]), rel=1e-12)


def test_table_4_3_recovers_the_labs_k31(built):
    """The issue's bound: k31 within 0.5 percentage points of the lab's truth (a test may read
    the lab's scenario; no reduction stage does)."""
    from pipeline.lab import section_4

    out, _ = built
    rows = _rows(out / "reports/tables/table_4_3.csv")
    for exp in section_4.load()["experiment"]:
        row = rows[f"T4-3/{exp['id']}/k31"]
        assert abs(float(row["value"]) - 100 * exp["k31_true"]) <= 0.5
        assert float(row["ci95_lo"]) <= float(row["value"]) <= float(row["ci95_hi"])
        offset = float(rows[f"T4-3/{exp['id']}/offset_db"]["value"])
        assert offset == pytest.approx(40 * np.log10(0.12 / exp["k31_true"]), abs=0.05)


def test_golden_chapter_4_frequencies(built):
    """Table 4-5 (and the tip-motion minimum of Table 4-4) within one analyzer line of the text."""
    out, _ = built
    rows = _rows(out / "reports/tables/table_4_5.csv") | _rows(out / "reports/tables/table_4_4.csv")
    for g in _golden("table_4_5"):
        row = rows[g["cell_id"]]
        assert row["printed"] == g["printed"]
        assert abs(float(row["value"]) - float(g["printed"])) <= float(g["tolerance"]), g["cell_id"]


def test_table_4_4_shows_what_section_4_3_describes(built):
    """Without the circuit the film follows the structure only near modes 1 and 3 (lines 787,
    794); with it, everywhere but near 51.6 Hz and above about 75 Hz away from mode 3 (796-803).
    The coupling and the rejection come back as the lab made them (a test may read the lab)."""
    from pipeline.lab import section_4

    out, _ = built
    rows = _rows(out / "reports/tables/table_4_4.csv")

    def bands(exp_id):
        text = rows[f"T4-4/{exp_id}/structural_dominates_hz"]["value"]
        return [tuple(float(v) for v in b.split("-")) for b in text.split("; ")]

    def inside(f, bs):
        return any(lo <= f <= hi for lo, hi in bs)

    plain, circuit = "4.3-pvf2-actuator-crosscoupling", "4.3-decoupling-circuit"
    assert inside(11.25, bands(plain)) and inside(94.22, bands(plain))
    assert not any(inside(f, bands(plain)) for f in (40.0, 66.5, 80.0, 110.0))
    assert inside(66.5, bands(circuit)) and inside(40.0, bands(circuit))
    assert not inside(51.6, bands(circuit)) and not inside(80.0, bands(circuit))
    truth = {e["id"]: e for e in section_4.load()["experiment"]}
    for exp_id in (plain, circuit):
        row = rows[f"T4-4/{exp_id}/coupling_db"]
        assert float(row["ci95_lo"]) <= truth[exp_id]["coupling_db"] <= float(row["ci95_hi"])
        assert float(rows[f"T4-4/{exp_id}/coupling_phase_deg"]["value"]) == pytest.approx(
            truth[exp_id]["coupling_phase_deg"], abs=1.0)
        assert abs(float(rows[f"T4-4/{exp_id}/k31"]["value"]) - 100 * truth[exp_id]["k31_true"]) \
            <= 0.5
    rej = rows["T4-4/rejection_db"]
    true_rej = truth[plain]["coupling_db"] - truth[circuit]["coupling_db"]
    assert float(rej["ci95_lo"]) <= true_rej <= float(rej["ci95_hi"])
    limit = rows["T4-4/circuit_limit_db"]
    assert limit["printed"] == "-75" and "not reproduced" in limit["note"]
    # the noise floor drops with the coupling it comes from
    assert float(rows[f"T4-4/{circuit}/noise_floor_db"]["value"]) < \
        float(rows[f"T4-4/{plain}/noise_floor_db"]["value"]) - 20


def _sub_campaign(tmp_path: Path, keep, copies=()) -> Path:
    """A campaign folder for the lab to re-create into: the shipped manifest's experiments whose
    block `keep` accepts, and copies of the raw files or folders `copies` (relative to raw/)."""
    campaign = tmp_path / "campaign"
    campaign.mkdir()
    text = (ROOT / "raw/experiments.toml").read_text()
    head = text[:text.index("[[experiment]]")]
    blocks = ["[[experiment]]" + b for b in text.split("[[experiment]]")[1:]]
    (campaign / "experiments.toml").write_text(head + "".join(b for b in blocks if keep(b)))
    for rel in copies:
        src, dst = ROOT / "raw" / rel, campaign / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        (shutil.copytree if src.is_dir() else shutil.copy)(src, dst)
    return campaign


@pytest.mark.slow
def test_changing_the_true_coupling_changes_table_4_4(tmp_path, built):
    """Metamorphic: 6 dB more radiative coupling in the lab -> Table 4-4 follows, k31 does not."""
    from pipeline.lab import section_4

    out, _ = built
    campaign = _sub_campaign(tmp_path, lambda b: 'section = "4.3"' in b,
                             ["4/linear_sensor.toml"])
    scenario = section_4.load()
    for e in scenario["experiment"]:
        if e["id"].startswith("4.3"):
            e["coupling_db"] += 6.0
    section_4.recreate(campaign, scenario)
    _make(tmp_path / "out", "all", raw=campaign)
    base = _rows(out / "reports/tables/table_4_4.csv")
    new = _rows(tmp_path / "out/build/reports/tables/table_4_4.csv")
    for exp_id in ("4.3-pvf2-actuator-crosscoupling", "4.3-decoupling-circuit"):
        cell = f"T4-4/{exp_id}/coupling_db"
        assert float(new[cell]["value"]) - float(base[cell]["value"]) == pytest.approx(6.0, abs=0.3)
        cell = f"T4-4/{exp_id}/k31"
        assert float(new[cell]["value"]) == pytest.approx(float(base[cell]["value"]), abs=0.05)
    assert float(new["T4-4/rejection_db"]["value"]) == pytest.approx(
        float(base["T4-4/rejection_db"]["value"]), abs=0.5)


def _holds(cell: dict, value: float) -> bool:
    """Whether `value` lies in the cell's 95 % interval as printed: each bound to half a unit of
    its last printed digit (the CSV prints 6 significant digits, which a narrow interval of a
    frequency can round onto the value)."""
    def half_unit(text: str) -> float:
        mantissa = text.lower().split("e")[0]
        exp = int(text.lower().split("e")[1]) if "e" in text.lower() else 0
        decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
        return 0.5 * 10.0 ** (exp - decimals)

    lo, hi = cell["ci95_lo"], cell["ci95_hi"]
    return float(lo) - half_unit(lo) <= value <= float(hi) + half_unit(hi)


@pytest.mark.slow
def test_changing_true_damping_ratios_changes_table_5_3(tmp_path, built):
    """Metamorphic, Table 5-3: the Y-structure's true damping changed in the lab, differently per
    mode and condition (mode 1 open loop x0.8, mode 2 closed loop x1.3, mode 3 open loop x0.7,
    mode 4 closed loop x1.2), its recordings re-created, reduced: each changed cell's 95 %
    interval holds its new truth and its value moved by the factor; the cells of the other
    condition stay within their intervals of the shipped table."""
    from pipeline.lab import section_5_2

    out, _ = built
    # the deck, the Section 5.2 experiments and the simulation of Section 6.2
    campaign = _sub_campaign(tmp_path, lambda b: 'id = "6.' in b or 'id = "5.2' in b,
                             ["fe", "5.2/smart_components.toml"])
    scenario = section_5_2.load()
    changes = {(1, "uncontrolled"): 0.8, (2, "controlled"): 1.3, (3, "uncontrolled"): 0.7,
               (4, "controlled"): 1.2}
    truth = {}
    for (mode, cond), factor in changes.items():
        zetas = scenario["modes"][f"zeta_{cond}"]
        truth[mode, cond] = zetas[mode - 1] = zetas[mode - 1] * factor
    volts = scenario["actuators"]["mode3"] = [150.0, 100.0, 120.0]  # was 200, 142, 142
    fn4 = scenario["modes"]["fn_hz"][3] = scenario["modes"]["fn_hz"][3] * 1.02
    section_5_2.recreate(campaign, scenario)
    _make(tmp_path / "out", "all", raw=campaign)
    base = _rows(out / "reports/tables/table_5_3.csv")
    new = _rows(tmp_path / "out/build/reports/tables/table_5_3.csv")
    for (mode, cond), factor in changes.items():
        cell = new[f"T5-3/zeta_{cond}/mode{mode}"]
        lo, hi = float(cell["ci95_lo"]), float(cell["ci95_hi"])
        assert lo <= truth[mode, cond] <= hi, (mode, cond, cell["value"], lo, hi)
        ratio = float(cell["value"]) / float(base[f"T5-3/zeta_{cond}/mode{mode}"]["value"])
        assert ratio == pytest.approx(factor, rel=0.02), (mode, cond)
        other = "controlled" if cond == "uncontrolled" else "uncontrolled"
        kept, was = new[f"T5-3/zeta_{other}/mode{mode}"], base[f"T5-3/zeta_{other}/mode{mode}"]
        assert float(was["ci95_lo"]) <= float(kept["value"]) <= float(was["ci95_hi"]), (mode, other)
    # the actuator voltages of mode 3 follow theirs; mode 4's (at its moved frequency) stay
    # within the shipped table's intervals
    for act, v in enumerate(volts, start=1):
        cell, was = new[f"T5-3/Vmax_act{act}/mode3"], base[f"T5-3/Vmax_act{act}/mode3"]
        assert float(cell["ci95_lo"]) <= v <= float(cell["ci95_hi"]), (act, cell["value"])
        assert not float(was["ci95_lo"]) <= float(cell["value"]) <= float(was["ci95_hi"])
        kept, was = new[f"T5-3/Vmax_act{act}/mode4"], base[f"T5-3/Vmax_act{act}/mode4"]
        assert float(was["ci95_lo"]) <= float(kept["value"]) <= float(was["ci95_hi"])
    # mode 4's frequency, 2 % up, in Table 5-3 and in Table 6-1's experiment column; Table 6-2's
    # measured damping is Table 5-3's
    cell = new["T5-3/omega_n/mode4"]
    assert _holds(cell, fn4), (cell["value"], fn4)
    t61 = _rows(tmp_path / "out/build/reports/tables/table_6_1.csv")
    assert float(t61["T6-1/experiment/mode4"]["value"]) == pytest.approx(float(cell["value"]),
                                                                        rel=1e-5)
    assert float(t61["T6-1/error/mode4"]["value"]) == pytest.approx(
        100 * abs(float(t61["T6-1/nastran/mode4"]["value"]) / fn4 - 1), abs=0.01)
    t62 = _rows(tmp_path / "out/build/reports/tables/table_6_2.csv")
    for mode in (1, 2, 3, 4):
        assert float(t62[f"T6-2/zeta_measured/mode{mode}"]["value"]) == pytest.approx(
            float(new[f"T5-3/zeta_controlled/mode{mode}"]["value"]), rel=1e-5)
        # and names the recording it was reduced from, not the deck
        assert t62[f"T6-2/zeta_measured/mode{mode}"]["source"] == \
            new[f"T5-3/zeta_controlled/mode{mode}"]["source"]
    # Table 6-3: the roving test is re-created with the same (uncontrolled) truths: modes 1 and
    # 3 damped x0.8 and x0.7, mode 4 2 % up, each within its interval; mode 2 unchanged
    t63 = _rows(tmp_path / "out/build/reports/tables/table_6_3.csv")
    for mode in (1, 3):
        cell = t63[f"T6-3/test{mode}/zeta"]
        assert float(cell["ci95_lo"]) <= truth[mode, "uncontrolled"] <= float(cell["ci95_hi"])
    assert _holds(t63["T6-3/test4/fn_hz"], fn4)
    assert _holds(t63["T6-3/test2/zeta"], scenario["modes"]["zeta_uncontrolled"][1])
    assert [t63[f"T6-3/test{k}/fe_mode"]["value"] for k in (1, 2, 3, 4)] == ["1", "2", "3", "4"]


@pytest.mark.slow
def test_changing_the_true_k31_changes_table_4_3(tmp_path, built):
    """Metamorphic, Tables 4-3 and 4-5: each Chapter 4 experiment's true k31 changed in the lab
    (7 % -> 9 %, 6 % -> 5 %, 6 % -> 7.2 % and 6.6 %) and the uniform beam's modes 3 % up, the
    recordings re-created and reduced: every k31 cell moves by its factor, and Table 4-5's
    frequencies of that beam hold the new ones in their intervals. Each k31 cell's interval holds
    its new truth (the film channel's noise separated by the drive FRF; Section 4.3's pickup
    flagged as lack of fit, its interval widened) and excludes the old value."""
    from pipeline.lab import section_4

    out, _ = built
    campaign = _sub_campaign(tmp_path, lambda b: 'section = "4.' in b,
                             ["4/uniform_sensor.toml", "4/linear_sensor.toml"])
    scenario = section_4.load()
    new_k31 = {"4.1-uniform-sensor": 0.09, "4.2-linear-sensor": 0.05,
               "4.3-pvf2-actuator-crosscoupling": 0.072, "4.3-decoupling-circuit": 0.066}
    for e in scenario["experiment"]:
        e["k31_true"] = new_k31[e["id"]]
        if e["id"] == "4.1-uniform-sensor":
            e["modes_hz"] = [f * 1.03 for f in e["modes_hz"]]  # Table 4-5 must follow
    section_4.recreate(campaign, scenario)
    _make(tmp_path / "out", "all", raw=campaign)
    new = _rows(tmp_path / "out/build/reports/tables/table_4_3.csv")
    base = _rows(out / "reports/tables/table_4_3.csv")
    for exp_id, k31 in new_k31.items():
        cell = f"T4-3/{exp_id}/k31"
        assert float(new[cell]["value"]) == pytest.approx(100 * k31, rel=1e-3), exp_id
        assert _holds(new[cell], 100 * k31), (exp_id, new[cell]["ci95_lo"], new[cell]["ci95_hi"])
        assert not _holds(new[cell], float(base[cell]["value"])), exp_id
        assert not float(base[cell]["ci95_lo"]) <= float(new[cell]["value"]) <= float(
            base[cell]["ci95_hi"])
    t45 = _rows(tmp_path / "out/build/reports/tables/table_4_5.csv")
    for mode, f in ((1, 2.2 * 1.03), (2, 33.75 * 1.03)):
        cell = t45[f"T4-5/4.1-uniform-sensor/mode{mode}/fn_hz"]
        assert _holds(cell, f), (mode, cell["value"], f)
