"""The report: every table and figure, links that resolve, well-formed HTML, data-driven figures."""

from __future__ import annotations

import base64
import csv
import re
import statistics

import pytest
from html.parser import HTMLParser

import numpy as np

from pipeline import plots
from pipeline.records import Channel, FRFRecord
from pipeline.report import TABLES

from conftest import ROOT

VOID = {"meta", "img", "br", "hr", "link", "input", "source"}


class _Balance(HTMLParser):
    def __init__(self):
        super().__init__()
        self.stack, self.errors, self.ids, self.hrefs = [], [], set(), []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if "id" in attrs:
            self.ids.add(attrs["id"])
        if tag == "a" and attrs.get("href", "").startswith("#"):
            self.hrefs.append(attrs["href"][1:])
        if tag not in VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1:]}")
        else:
            self.stack.pop()


def test_report_holds_every_table_and_figure_and_its_links_resolve(built):
    out, _ = built
    md = (out / "reports/report.md").read_text()
    for stem, title in TABLES:
        assert title in md and f'<a id="{stem}"></a>' in md
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert len(images) >= 10  # Figs. 5-2, 5-3, 5-7..5-14 re-created from the data
    for rel in images:
        assert (out / "reports" / rel).is_file(), rel
    for anchor in re.findall(r"\]\(#([^)]+)\)", md):
        assert f'<a id="{anchor}"></a>' in md
    assert "## Thesis misprints found" in md and "9.79" in md and "0.0069" in md
    assert "SHA-256" in md and "numpy" in md


def test_html_is_well_formed_and_self_contained(built):
    out, _ = built
    page = (out / "reports/report.html").read_text()
    parser = _Balance()
    parser.feed(page)
    assert not parser.errors and parser.stack == []
    assert set(parser.hrefs) <= parser.ids
    # every figure of the Markdown is in the page itself, the SVG file beside the report
    md = (out / "reports/report.md").read_text()
    files = re.findall(r"^!\[[^\]]*\]\((figures/[^)]+\.svg)\)$", md, flags=re.M)
    embedded = re.findall(r'<img src="data:image/svg\+xml;base64,([^"]+)"', page)
    assert len(files) >= 10 and len(embedded) == len(files) == page.count("<figure>")
    for rel, data in zip(files, embedded):
        assert base64.b64decode(data) == (out / "reports" / rel).read_bytes(), rel


def test_committed_report_is_exactly_what_make_produces(built):
    out, _ = built
    for rel in ["report.md", "report.html"] + [f"figures/{p.name}" for p in
                                               (ROOT / "reports/figures").glob("*.svg")]:
        assert (out / "reports" / rel).read_bytes() == (ROOT / "reports" / rel).read_bytes(), rel


def test_figures_are_drawn_from_the_data():
    f = np.linspace(4, 6, 50)
    rec = FRFRecord(f, 1 / (25 - f ** 2 + 0.1j * f), Channel("a", "displacement"),
                    Channel("b", "force"))
    with plots.style():
        fig = plots.bode([(rec, "uncontrolled")])
    line = fig.axes[0].get_lines()[0]
    np.testing.assert_array_equal(line.get_xdata(), f)
    np.testing.assert_allclose(line.get_ydata(), np.abs(rec.h))


def test_phase_is_unwrapped_and_the_simulated_responses_carry_their_unit():
    """A phase passing -180 deg is drawn continuously, not as a 360-degree step; Figs. 6-2 to
    6-5 are film volts over a disturbance torque, V/(N m)."""
    f = np.linspace(4, 6, 200)
    h = -1 / (25 - f ** 2 + 0.1j * f)  # the phase runs from 180 through 270 (= -90) deg
    rec = FRFRecord(f, h, Channel("a", "displacement"), Channel("b", "force"))
    with plots.style():
        fig = plots.bode([(rec, "uncontrolled")])
        phase = fig.axes[1].get_lines()[0].get_ydata()
        assert np.max(np.abs(np.diff(phase))) < 30
        resp = plots.responses(f, {"open loop": h})
    assert "V/(N m)" in resp.axes[0].get_ylabel()


def test_chapter_4_figures_are_in_the_report(built):
    out, _ = built
    md = (out / "reports/report.md").read_text()
    for name in ("fig4_3", "fig4_5", "fig4_6", "fig4_9", "fig4_10", "fig4_coupling",
                 "fig6_measured"):
        assert f"figures/{name}.svg" in md, name
    assert "Fig. 4-10: spectra of the film sensor (top) and the accelerometer (bottom)" in md


def test_spectra_and_dominance_draw_the_data():
    f = np.linspace(7, 120, 40)
    v = np.linspace(1e-5, 1e-3, 40)
    with plots.style():
        fig = plots.spectra(f, [("film", {"a": v}), ("accel", {"b": 2 * v})])
        dom = plots.dominance(f, {"run": np.linspace(-10, 10, 40)})
    np.testing.assert_allclose(fig.axes[1].get_lines()[0].get_ydata(), 20 * np.log10(2 * v))
    np.testing.assert_allclose(dom.axes[0].get_lines()[0].get_ydata(), np.linspace(-10, 10, 40))


def test_provenance_lists_each_file_once_with_the_parameters_read():
    from pipeline.report import cell_sources

    # a description may hold "; " itself: only a file name starts another source
    assert cell_sources("raw/5.2/smart_components.toml [pvf2] k31: Table 5-2 (approximately; "
                        "the manufacturer's value)") == [("raw/5.2/smart_components.toml",
                                                          "pvf2.k31")]
    assert cell_sources("raw/5.2/smart_components.toml [beam] h_m: Table 5-2; line 877: 0.015 "
                        "in") == [("raw/5.2/smart_components.toml", "beam.h_m")]
    assert cell_sources("raw/5.2/mode2_controlled.uff; raw/5.2/mode2_uncontrolled.uff") == [
        ("raw/5.2/mode2_controlled.uff", None), ("raw/5.2/mode2_uncontrolled.uff", None)]
    assert cell_sources("raw/4/linear_sensor.toml: E_b") == [("raw/4/linear_sensor.toml", "E_b")]
    assert cell_sources("") == []
    md = (ROOT / "reports/report.md").read_text()
    provenance = md[md.index("## Provenance"):]
    assert "the manufacturer" not in provenance and "line 873" not in provenance
    assert provenance.count("`raw/4/linear_sensor.toml`") == 1
    assert "`raw/5.2/smart_components.toml` (beam.E_pa" in provenance


def test_figures_are_drawn_once_and_kept_by_what_they_are_drawn_from(tmp_path, monkeypatch):
    """The figure cache: a figure drawn from the same arguments with the same code is read back,
    not drawn again; a changed argument draws that figure only; entries no figure uses go."""
    import numpy as np

    from pipeline import report
    from pipeline.report import drawing

    calls = []
    real = drawing.render
    monkeypatch.setattr(drawing, "render", lambda plot: calls.append(plot) or real(plot))
    gains = np.array([0.5, 1.0, 2.0])
    plot = [report._Plot.of("gain_sweep", gains, np.array([[0.01], [0.02], [0.04]]), [0.02]),
            report._Plot.of("gain_sweep", gains, np.array([[0.01], [0.03], [0.05]]), [0.03])]
    cache = tmp_path / "cache"
    first = report._start(plot, cache).files()
    assert len(calls) == 2 and len(list(cache.iterdir())) == 2
    assert report._start(plot, cache).files() == first and len(calls) == 2  # read back, not drawn
    changed = [plot[0], report._Plot.of("gain_sweep", gains, np.array([[0.01], [0.03], [0.06]]),
                                        [0.03])]
    (cache / "0123abcd.png").write_bytes(b"a PNG of a version that drew both formats")
    again = report._start(changed, cache).files()
    assert len(calls) == 3 and again[0] == first[0] and again[1] != first[1]
    assert len(list(cache.iterdir())) == 2  # the replaced figure's file is gone, and the PNG
    assert all(f.startswith(b"<?xml") and b"<svg" in f for f in first + again)


def test_the_report_keeps_only_the_figures_it_shows(tmp_path):
    """Writing the report removes the figure files of its folder that it no longer shows (a
    recording left the campaign, the PNGs of a version that drew them), and nothing else."""
    from pipeline import report

    figures = tmp_path / "figures"
    figures.mkdir()
    for name in ("gone.svg", "old.png", "notes.txt"):
        (figures / name).write_text("x")
    report._write(["# r", "", "![a](figures/kept.svg)"], [("kept", "a", b"<svg/>", None)],
                  tmp_path)
    assert sorted(p.name for p in figures.iterdir()) == ["kept.svg", "notes.txt"]
    assert (figures / "kept.svg").read_bytes() == b"<svg/>"
    assert "data:image/svg+xml;base64," in (tmp_path / "report.html").read_text()


def test_the_summarys_median_and_range_are_the_exact_ones():
    """The summary's median (the middle two's mean for an even count), least and greatest value
    come from one partitioned copy of the values; they are exactly statistics.median, min and
    max, ties and single values included."""
    from array import array

    from pipeline.report.generic import _median_range

    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 4, 11, 1000, 1001):
        for values in (rng.standard_normal(n) * 10.0 ** rng.uniform(-6, 6, n),
                       np.round(rng.standard_normal(n), 1)):  # ties
            v = array("d", values)
            assert _median_range(v) == (statistics.median(v), min(v), max(v)), n


@pytest.mark.slow
def test_a_large_campaign_is_summarised_with_its_trend_and_bounded_figures(tmp_path, monkeypatch):
    """A campaign past RESULT_ROWS rows gets the summary per method and mode, the trend over its
    recordings and at most RECORDING_FIGURES figures of single recordings, the flagged ones
    first; never one figure per recording (10^5 of them were hours of drawing)."""
    import json

    from pipeline import manifest
    from pipeline.bench import campaign
    from pipeline.campaign import reduce_campaign
    from pipeline.report import figures, generic

    monkeypatch.setattr(figures, "RECORDING_FIGURES", 4)
    monkeypatch.setattr(generic, "RESULT_ROWS", 10)
    path = campaign.write(tmp_path / "c", 30, decays=False)
    build = tmp_path / "build"
    summary, status = reduce_campaign(tmp_path / "c", build=str(build),
                                      reports=str(build / "reports"), jobs=1)
    assert status == 0 and summary.reduced == 30
    md = (build / "reports/report.md").read_text()
    assert "## Summary" in md and "| fit | 1 | 30 |" in md and "## Flagged results" in md
    # its median and range are those of results.csv's values (30 rows: the middle two's mean)
    with open(build / "reports/results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    cells = [c.strip() for c in next(line for line in md.splitlines()
                                     if line.startswith("| fit | 1 | 30 |")).strip("|").split("|")]
    for (median, span), key in ((cells[3:5], "fn_hz"), (cells[5:7], "zeta")):
        values = [float(r[key]) for r in rows if r[key]]
        assert len(values) == 30 and median == f"{statistics.median(values):.6g}"
        assert span == f"{min(values):.6g} .. {max(values):.6g}"
    shown = sorted(p.name for p in (build / "reports/figures").iterdir())
    assert shown == ["campaign_trend.svg"] + [f"rec_run-{k:04d}_uncontrolled_frf.svg"
                                              for k in range(4)]
    assert md.index("figures/campaign_trend.svg") < md.index("figures/rec_run-0000")
    assert "... and 20 more" in md  # the provenance's sources stop at RESULT_ROWS
    # fewer rows than RESULT_ROWS, more recordings than RECORDING_FIGURES: listed one by one,
    # the trend shown above them
    monkeypatch.setattr(generic, "RESULT_ROWS", 200)
    (build / "reports/report.md").unlink()  # the same results: only a missing report is redone
    reduce_campaign(tmp_path / "c", build=str(build), reports=str(build / "reports"), jobs=1)
    md = (build / "reports/report.md").read_text()
    assert "## Summary" not in md and "## run 29" in md
    assert md.index("figures/campaign_trend.svg") < md.index("## run 0")
    # a flagged recording's figure comes before the unflagged ones'
    result = build / "run-0017/uncontrolled.frf.json"
    flagged = json.loads(result.read_text()) | {"flags": ["a flag the reader should see"]}
    result.write_text(json.dumps(flagged))
    names = [d[0] for d in figures._recording_figures(manifest.load(path), build)]
    assert names == ["campaign_trend", "rec_run-0000_uncontrolled_frf",
                     "rec_run-0001_uncontrolled_frf", "rec_run-0002_uncontrolled_frf",
                     "rec_run-0017_uncontrolled_frf"]


def test_the_campaign_trend_draws_every_recording_with_its_interval():
    idx = np.arange(3000)
    fn = 5.0 + 1e-4 * np.sin(idx / 300)
    group = {"label": "fit, mode 1", "index": idx, "fn_hz": fn, "fn_lo_hz": fn - 1e-4,
             "fn_hi_hz": fn + 1e-4, "zeta": np.full(idx.size, 0.007),
             "zeta_lo": np.full(idx.size, np.nan), "zeta_hi": np.full(idx.size, np.nan)}
    with plots.style():
        fig = plots.campaign_trend([group], title="t")
    ax_f, ax_z = fig.axes
    assert np.array_equal(ax_f.get_lines()[0].get_ydata(), fn)
    assert len(ax_f.collections[0].get_segments()) == 3000  # an interval per recording
    assert len(ax_z.collections[0].get_segments()) == 0  # none where the method gives none
    assert ax_f.get_lines()[0].get_rasterized()  # past RASTER_POINTS: an image in the SVG
    assert "fit, mode 1 (3000)" in [t.get_text() for t in ax_f.get_legend().get_texts()]
    # a binned series past RASTER_POINTS bins: its points, bars and band are an image too;
    # up to RASTER_POINTS, vector
    for n, dense in ((plots.stage.RASTER_POINTS + 1, True), (plots.stage.RASTER_POINTS, False)):
        idx = 4 * np.arange(n)
        v = np.full(n, 5.0)
        binned = {"label": "fit, mode 1", "index": idx, "width": 4, "n": 4 * n}
        for q, unit in (("fn", "_hz"), ("zeta", "")):
            for part in ("", "_lo", "_hi", "_min", "_max"):
                binned[f"{q}{part}{unit}"] = v
        with plots.style():
            ax_f = plots.campaign_trend([binned]).axes[0]
        assert [a.get_rasterized() for a in ax_f.collections + ax_f.get_lines()] == \
            [dense] * (len(ax_f.collections) + 1)


def test_a_long_campaigns_trend_is_binned_as_it_is_read(monkeypatch):
    """Past 2 x TREND_BINS recordings a trend series is binned as it is read (the figure and the
    report's memory stay bounded in the campaign's size): each bin holds consecutive recordings,
    its point their mean, its band their range and its bars the range of their intervals; up to
    2 x TREND_BINS it is every recording as it is. The plot draws the bins' band."""
    from pipeline.report import figures

    monkeypatch.setattr(figures, "TREND_BINS", 50)
    rng = np.random.default_rng(7)
    n = 1234
    fn = 5.0 + 1e-3 * rng.standard_normal(n)
    zeta = 0.007 + 1e-4 * rng.standard_normal(n)
    rows = [{"fn_hz": fn[k], "fn_ci95_lo_hz": fn[k] - 1e-3, "fn_ci95_hi_hz": fn[k] + 2e-3,
             "zeta": zeta[k], "zeta_ci95_lo": None if k % 3 == 0 else zeta[k] - 1e-4,
             "zeta_ci95_hi": None if k % 3 == 0 else zeta[k] + 1e-4} for k in range(n)]
    short = figures._Trend()
    for k in range(100):
        short.add(k, rows[k])
    g = short.group("fit, mode 1")
    assert g["width"] == 1 and np.array_equal(g["fn_hz"], fn[:100])
    assert np.array_equal(g["index"], np.arange(100))
    trend = figures._Trend()
    for k in range(n):
        trend.add(k, rows[k])
    g = trend.group("fit, mode 1")
    w = g["width"]
    assert w == 16 and g["n"] == n and g["index"].size <= 2 * figures.TREND_BINS
    for b, start in enumerate(g["index"]):
        part = slice(start, min(start + w, n))
        assert start % w == 0
        assert np.isclose(g["fn_hz"][b], fn[part].mean(), rtol=1e-14)
        assert g["fn_min_hz"][b] == fn[part].min() and g["fn_max_hz"][b] == fn[part].max()
        assert g["fn_lo_hz"][b] == (fn[part] - 1e-3).min()
        assert g["fn_hi_hz"][b] == (fn[part] + 2e-3).max()
        with_ci = [k for k in range(part.start, part.stop) if k % 3]
        assert g["zeta_lo"][b] == min(zeta[k] - 1e-4 for k in with_ci)
    with plots.style():
        fig = plots.campaign_trend([g], title="t")
    ax_f, _ = fig.axes
    assert len(ax_f.collections) == 2  # the intervals' bars and the values' band
    assert f"fit, mode 1 ({n}, means of 16)" in [" ".join(t.get_text().split())  # wrapped
                                                 for t in ax_f.get_legend().get_texts()]


@pytest.mark.slow
def test_results_csv_written_chunk_by_chunk_is_the_whole_table(built, tmp_path, monkeypatch):
    """results.csv is written CSV_CHUNK rows at a time (a campaign's rows never held whole):
    the file is byte for byte the table formatted at once, for the thesis campaign's rows of
    every kind (modal, compared, scalar, refused) in chunks of 1, 7 and all."""
    from pipeline import manifest, results

    m = manifest.load(ROOT / "raw/experiments.toml")
    rows = list(results.campaign_rows(m, built[0] / "build", lambda p: "hash",
                                      {"5.1-component-mode1/controlled.frf": "a reason"}))
    assert len(rows) > 50 and any(r["verdict"] == "refused" for r in rows)
    whole = results.to_csv(rows)
    for size in (1, 7, len(rows)):
        monkeypatch.setattr(results, "CSV_CHUNK", size)
        results.write_csv(tmp_path / "r.csv", iter(rows))
        assert (tmp_path / "r.csv").read_text(encoding="utf-8") == whole, size
    results.write_csv(tmp_path / "empty.csv", iter([]))
    assert (tmp_path / "empty.csv").read_text() == ",".join(results.COLUMNS) + "\n"


def test_a_small_campaign_opens_with_one_verdict_per_recording(tmp_path):
    """Issue 35: the report had no table giving each recording's verdict, its "value [95 %]"
    column was always empty, results.csv's `flags` collided with DataFrame.flags and its `mode`
    read as float."""
    from pipeline import load_results
    from pipeline.bench import campaign
    from pipeline.campaign import reduce_campaign

    path = campaign.write(tmp_path / "c", 2)
    broken = sorted((tmp_path / "c" / "decay").iterdir())[1]
    broken.write_bytes(broken.read_bytes()[:200])  # a truncated recording: refused
    build = tmp_path / "build"
    summary, status = reduce_campaign(path.parent, build=str(build),
                                      reports=str(build / "reports"), jobs=1)
    assert status == 2 and len(summary.refused) == 1
    results = load_results(build / "reports/results.csv")
    assert str(results["mode"].dtype) == "Int64" and "flags" not in results.columns
    assert "value" not in results.columns and "unit" not in results.columns
    assert set(results["verdict"]) <= {"ok", "flagged", "refused"}
    refused = results[results["verdict"] == "refused"]
    assert len(refused) == 1 and refused["mode"].isna().all()
    assert refused["source"].iloc[0].endswith(broken.name) and refused["remarks"].iloc[0]
    md = (build / "reports/report.md").read_text()
    head = md.index("## Verdicts")
    assert head < min(md.index(f"## {e}") for e in ("run 0", "Refused recordings"))
    lines = [line for line in md[head:].split("\n\n")[2].splitlines()[2:]]
    keys = list(dict.fromkeys(results["recording"]))
    assert [line.split("|")[1].strip() for line in lines] == keys
    verdicts = {line.split("|")[1].strip(): line.split("|")[6].strip() for line in lines}
    for key, verdict in verdicts.items():
        mine = results[results["recording"] == key]
        if (mine["verdict"] == "refused").any():
            assert verdict == f"refused: {mine['remarks'].iloc[0]}"
        else:
            assert verdict.split(" ")[0] == ("flagged" if (mine["verdict"] == "flagged").any()
                                             else "ok")
    assert "value [95 %]" not in md and "| flags |" not in md


def test_rejected_peaks_are_written_as_text_not_python_dicts():
    """Issue 35: rejected peaks were printed as {'peak_hz': 40.649999999999984, ...}."""
    from pipeline.results import recording_rows

    result = {"method": "modes", "modes": [{"fn_hz": 30.0, "zeta": 0.01, "zeta_ci95": [0.009, 0.011]}],
              "rejected": [{"peak_hz": 40.649999999999984, "prominence_db": 3.1234,
                            "reason": "coherence 0.3 below 0.8"}]}
    (row,) = recording_rows({"recording": "a"}, result)
    assert row["remarks"] == "rejected 40.65 Hz (3.12 dB): coherence 0.3 below 0.8"
    assert row["verdict"] == "ok"


def test_a_campaigns_figures_carry_the_form_its_manifest_states(tmp_path):
    """Issue 35: an FRF whose file states no units read "(1/1)" on its axes and "unspecified"
    in its legend although the manifest gives its form."""
    from pipeline.campaign import reduce_campaign

    f = np.arange(1.0, 200.0, 0.25)
    w = 2 * np.pi * f
    h = -w ** 2 / ((2 * np.pi * 30) ** 2 - w ** 2 + 2j * 0.01 * 2 * np.pi * 30 * w)
    (tmp_path / "c").mkdir()
    (tmp_path / "c/plain.csv").write_text("freq,re,im\n" + "".join(
        f"{a:.6f},{z.real:.9g},{z.imag:.9g}\n" for a, z in zip(f, h)))
    (tmp_path / "c/experiments.toml").write_text(
        '[campaign]\ntitle = "t"\n\n[[experiment]]\nid = "beam"\ntitle = "Beam"\n\n'
        '[[experiment.recording]]\ncondition = "as-built"\nkind = "frf"\nfile = "plain.csv"\n'
        'method = "fit"\nform = "accelerance"\nband_hz = [20, 40]\n')
    build = tmp_path / "build"
    _, status = reduce_campaign(tmp_path / "c", build=str(build), reports=str(build / "reports"),
                                jobs=1)
    assert status == 0
    svg = (build / "reports/figures/rec_beam_as-built_frf.svg").read_text()
    assert "(1/1)" not in svg and "unspecified" not in svg
    assert "|H| (m/s^2/N)" in svg and "acceleration (measured)" in svg
    import json

    result = json.loads((build / "beam/as-built.frf.json").read_text())
    assert result["form"] == "accelerance"
    assert result["assumed"]["form_assumed"].startswith("accelerance (stated by the user")
