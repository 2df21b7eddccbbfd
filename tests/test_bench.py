"""The benchmark harness keeps working (tiny sizes; the benchmarks themselves run in make bench)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from pipeline.bench import accuracy, k31, speed
from pipeline.bench import modal as modal_bench
from pipeline.tables import to_csv

from conftest import ROOT


def test_accuracy_rows_for_one_case():
    case = next(c for c in accuracy.CASES if c.name.startswith("sdof-receptance"))
    rows = accuracy.run(n_draws=4, workers=1, cases=(case,))
    got = {(r["estimator"], r["parameter"]) for r in rows}
    assert got == {(e, p) for e in ("fit", "real-part", "half-power") for p in ("fn_hz", "zeta")}
    fit = next(r for r in rows if r["estimator"] == "fit" and r["parameter"] == "zeta")
    assert float(fit["crlb_sd"]) > 0 and fit["n_failed"] == "0"
    assert 0.2 < float(fit["rms_over_crlb"]) < 5  # four draws: a sanity bound, not the target
    assert to_csv(rows, accuracy.COLUMNS).startswith(",".join(accuracy.COLUMNS))


@pytest.mark.slow
def test_decay_case_bound_uses_the_switch_off_model():
    case = next(c for c in accuracy.CASES if c.name.startswith("decay-10hz"))
    rows = accuracy.run(n_draws=2, workers=1, cases=(case,))
    assert {r["estimator"] for r in rows} == {"log-decrement", "sine-fit", "sine-bandpassed",
                                              "hilbert"}
    # the cross-checks give zeta only
    assert {r["parameter"] for r in rows if r["estimator"] == "hilbert"} == {"zeta"}
    assert all("switch-off" in r["crlb_model"] for r in rows)


def test_speed_rows_without_the_peer():
    rows = speed.run(sizes=(3,), with_ema=False)
    assert [r["how"] for r in rows] == ["one by one", "batch (fit_batch)"]
    assert all(float(r["per_frf_ms"]) > 0 and r["lines"] == "800" for r in rows)


def test_unknown_part_is_one_error_line(tmp_path):
    got = subprocess.run([sys.executable, "-m", "pipeline.bench", str(tmp_path), "nonsense"],
                         capture_output=True, text=True, cwd=ROOT)
    assert got.returncode == 2 and got.stderr.count("\n") == 1
    assert got.stderr.startswith("error: unknown benchmark part")


def test_k31_coverage_rows():
    rows = k31.run(n_draws=3, root=ROOT)
    got = {(r["experiment"], r["estimator"]) for r in rows}
    assert ("4.1-uniform-sensor", "ratio+drive") in got and ("4.1-uniform-sensor", "ratio") in got
    assert ("4.3-decoupling-circuit", "joint") in got and ("4.2-linear-sensor", "joint") not in got
    assert all(0.0 <= float(r["coverage"]) <= 1.0 and r["target"][:4] in ("PASS", "FAIL")
               for r in rows)
    assert to_csv(rows, k31.COLUMNS).startswith(",".join(k31.COLUMNS))


def test_modal_rows_for_one_case():
    rows = modal_bench.run(n_draws=2, workers=1, cases=modal_bench.CASES[:1])
    assert {(r["parameter"], r["mode"]) for r in rows} == {
        (p, str(k)) for p in ("fn_hz", "zeta", "shape_re", "shape_im") for k in (1, 2, 3)}
    assert all(float(r["crlb_sd"]) > 0 for r in rows if r["parameter"] in ("fn_hz", "zeta"))
    assert all(0 <= float(r["coverage"]) <= 1 and r["target"][:4] in ("PASS", "FAIL")
               for r in rows)
    speed_rows = modal_bench.speed(n_frf=4, with_ema=False)
    assert speed_rows[0]["modes_found"] == "3" and float(speed_rows[0]["wall_s"]) > 0


def test_the_mimo_case_is_a_set_of_two_references():
    from pipeline.modal.analysis import modal_analysis
    from pipeline.modal.frfset import frf_set

    case = next(c for c in modal_bench.CASES if len(c.refs) == 2)
    recs = modal_bench.h1_records(case, 1)
    assert len(recs) == 2 * case.n_out
    assert {r.reference.node for r in recs} == {ref + 1 for ref in case.refs}
    res = modal_analysis(frf_set(recs))
    assert res.n_references == 2 and len(res.modes) == 3
    assert all(len(m.shape) == case.n_out for m in res.modes)  # one value per response



@pytest.mark.slow
def test_chain_rows_for_one_case():
    from pipeline.bench import chain

    stepped = next(c for c in chain.CASES if c.path == "stepped-sine")
    decay = next(c for c in chain.CASES if c.path == "time")
    rows = chain.run(n_draws=2, workers=1, cases=(chain.CASES[1], stepped, decay))
    assert [r["estimator"] for r in rows] == ["fit", "real-part", "half-power"] * 2 + [
        "log-decrement", "sine-fit"]
    assert all(r["draws"] == 2 and r["answered"] == 2 and r["verdict"] for r in rows)
    assert all(abs(float(r["bias_pct"])) < 10 for r in rows)  # two draws: a sanity bound
    speed_rows = chain.speed(n_outputs=2, n=2 ** 14, segment_n=512, repeats=1)
    assert [r["tool"] for r in speed_rows] == ["pipeline frf (estimate_frfs)",
                                               "scipy.signal csd + welch"]
    assert speed_rows[0]["verdict"].split()[0] in ("PASS", "FAIL")


def test_a_chain_rows_coverage_verdict_holds_at_the_edge_of_its_band():
    from pipeline.bench import chain

    def draws(covered, n=200):  # (method, zeta, lo, hi, flagged, refused, CRLB variance)
        z = chain.ZETA
        return [("fit", z, z * (0.99 if k < covered else 1.01), z * 1.02, False, False, 1e-8)
                for k in range(n)]

    case = chain.CASES[2]
    assert chain._row(case, "fit", draws(196))["verdict"] == "PASS"   # 98.0 %, inside 95 +- 3
    assert chain._row(case, "fit", draws(184))["verdict"] == "PASS"   # 92.0 %
    assert chain._row(case, "fit", draws(197))["verdict"] == "FAIL"   # 98.5 %
    assert chain._row(case, "fit", draws(183))["verdict"] == "FAIL"   # 91.5 %
