"""The report in a real headless browser (Chromium, driven by its own --dump-dom and
--screenshot): every figure loads, as SVG; no table overflows an 800 px window; a screenshot of
each section is kept under build/test-artifacts/browser/. Skipped, saying why, where no Chromium
is installed (.ci/run installs Debian's)."""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from conftest import ROOT

CHROMIUM = (os.environ.get("CHROMIUM") or shutil.which("chromium") or
            shutil.which("chromium-browser") or shutil.which("google-chrome"))
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="no Chromium to test the report in: install Debian's chromium "
    "(apt-get install chromium; .ci/run does) or set CHROMIUM=/path/to/chrome")

ARTIFACTS = ROOT / "build" / "test-artifacts" / "browser"
WIDTH = 800
#: headless, no sandbox (CI runs as root), and no connections of its own (the machine's network
#: is closed; without these Chromium retries its background services at every start)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars"]

#: run when the page has loaded (images included): what a reader would see go wrong
PROBE = """<script>
window.addEventListener('load', () => {
  const root = document.documentElement, imgs = [...document.images];
  const out = document.createElement('pre'); out.id = 'probe';
  out.textContent = JSON.stringify({
    images: imgs.length,
    broken: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt),
    svg: imgs.filter(i => i.currentSrc.startsWith('data:image/svg+xml')).length,
    wide: [...document.querySelectorAll('table')]
      .filter(t => t.getBoundingClientRect().right > root.clientWidth + 0.5)
      .map(t => t.rows[0].innerText.slice(0, 80)),
    client_width: root.clientWidth, scroll_width: root.scrollWidth,
    height: root.scrollHeight,
    sections: [...document.querySelectorAll('a[id]')]
      .map(a => [a.id, a.getBoundingClientRect().top + window.scrollY])});
  document.body.appendChild(out);
});
</script>"""


def _chromium(tmp_path, *args: str) -> str:
    profile = tmp_path / f"profile{len(list(tmp_path.glob('profile*')))}"
    res = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    return res.stdout


def _probe(tmp_path, page: str, height: int = 1000) -> dict:
    path = tmp_path / "probed.html"
    path.write_text(page.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    dom = _chromium(tmp_path, f"--window-size={WIDTH},{height}", "--dump-dom", path.as_uri())
    found = re.search(r'<pre id="probe">(.*?)</pre>', dom, re.S)
    assert found, "the probe did not run: " + dom[-500:]
    return json.loads(html.unescape(found.group(1)))


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    page = (ROOT / "reports/report.html").read_text(encoding="utf-8")
    return page, _probe(tmp_path_factory.mktemp("browser"), page)


@pytest.mark.slow
def test_every_figure_loads_as_svg(report):
    _, seen = report
    n_figures = (ROOT / "reports/report.md").read_text(encoding="utf-8").count("\n![")
    assert seen["images"] == n_figures > 0
    assert seen["broken"] == []
    assert seen["svg"] == n_figures  # each embedded in the page


def test_no_table_overflows_at_800_px(report):
    _, seen = report
    assert seen["client_width"] <= WIDTH
    assert seen["wide"] == []
    assert seen["scroll_width"] <= seen["client_width"]


@pytest.mark.slow
def test_the_probe_sees_a_broken_figure_and_a_wide_table(tmp_path):
    """The checks above can fail: a missing image and an unbreakable wide cell are caught."""
    page = ("<!DOCTYPE html><html><body><img src='missing.png' alt='lost'>"
            "<table><tr><td>" + "x" * 400 + "</td></tr></table></body></html>")
    seen = _probe(tmp_path, page)
    assert seen["broken"] == ["lost"]
    assert len(seen["wide"]) == 1 and seen["scroll_width"] > seen["client_width"]


@pytest.mark.slow
def test_a_screenshot_of_each_section(report, tmp_path):
    """One screenshot of the whole page at 800 px, cut at the section anchors; each section's
    picture is kept as a test artifact, and none is blank."""
    from PIL import Image

    page, seen = report
    path = tmp_path / "report.html"
    path.write_text(page, encoding="utf-8")
    shot = tmp_path / "page.png"
    _chromium(tmp_path, f"--window-size={WIDTH},{seen['height']}", f"--screenshot={shot}",
              path.as_uri())
    image = Image.open(shot).convert("L")
    assert image.size == (WIDTH, seen["height"])
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    tops = [(name, int(top)) for name, top in seen["sections"]]
    assert len(tops) >= 10
    for (name, top), (_, bottom) in zip(tops, tops[1:] + [("end", seen["height"])]):
        part = image.crop((0, top, WIDTH, max(bottom, top + 1)))
        part.save(ARTIFACTS / f"{name}.png")
        lo, hi = part.getextrema()
        assert hi - lo > 100, f"section {name} is blank in the browser"


#: run on load: the first animated figure's moving nodes at the cycle's start and a quarter on
ANIMATION_PROBE = """<script>
window.addEventListener('load', () => {
  const svg = document.querySelector('svg');
  svg.pauseAnimations();
  const nodes = () => [...svg.querySelectorAll('circle.node')].map(
    c => [c.cx.animVal.value, c.cy.animVal.value]);
  const seen = {animations: svg.querySelectorAll('animate').length};
  // the animated values are sampled at the next frame after a seek: read them a little later
  const step = (times, names) => {
    if (!times.length) {
      const out = document.createElement('pre'); out.id = 'probe';
      out.textContent = JSON.stringify(seen); document.body.appendChild(out); return;
    }
    svg.setCurrentTime(times[0]);
    setTimeout(() => { seen[names[0]] = nodes(); step(times.slice(1), names.slice(1)); }, 100);
  };
  step([0, CYCLE / 4, CYCLE], ['start', 'quarter', 'whole']);
});
</script>"""


@pytest.mark.slow
def test_the_report_s_mode_shapes_move_on_the_y_structure_in_chromium(tmp_path):
    """The roving test's figure of Table 6-3 moving on the Y-structure's geometry, as the
    report shows it, played by Chromium's SMIL engine: a quarter cycle on, measured nodes have
    moved (by more than 5 px), the unmeasured ones have not, and a whole cycle brings every
    node back."""
    from pipeline.plots.animated import CYCLE_S

    svg = (ROOT / "reports/figures/rec_6_3-ystructure-roving_uncontrolled_modes1_3_moving.svg"
           ).read_text(encoding="utf-8")
    assert ("rec_6_3-ystructure-roving_uncontrolled_modes1_3_moving.svg" in
            (ROOT / "reports/report.md").read_text(encoding="utf-8"))
    page = ("<!DOCTYPE html><html><body>" + svg + "</body></html>")
    path = tmp_path / "moving.html"
    path.write_text(page.replace("</body>", ANIMATION_PROBE.replace("CYCLE", str(CYCLE_S)) +
                                 "</body>"), encoding="utf-8")
    dom = _chromium(tmp_path, "--window-size=800,1000", "--virtual-time-budget=5000",
                    "--dump-dom", path.as_uri())
    found = re.search(r'<pre id="probe">(.*?)</pre>', dom, re.S)
    assert found, "the probe did not run: " + dom[-500:]
    seen = json.loads(html.unescape(found.group(1)))
    start, quarter, whole = (np.array(seen[k]) for k in ("start", "quarter", "whole"))
    moved = np.hypot(*(quarter - start).T)
    assert seen["animations"] > 0 and moved.max() > 5.0
    assert np.count_nonzero(moved < 1e-6) >= 1            # the nodes without a measurement
    assert np.allclose(whole, start, atol=0.01)


#: what a reader of a campaign's report should never see (issue 35): doubled percent signs,
#: Python dicts, float noise, an axis of unspecified units
UNREADABLE = (re.compile(r"%%"), re.compile(r"\{'"), re.compile(r"\d\.\d{12,}"),
              re.compile(r"\(1/1\)"))


@pytest.mark.slow
def test_a_campaigns_report_opens_with_its_verdicts_and_reads_cleanly(tmp_path):
    """A generic campaign of FRFs and decays, one recording refused, in Chromium: the verdicts
    table is the first section, one row per recording with the refusal's reason; no table
    overflows 800 px; neither the page nor its figures show float noise, dicts or "(1/1)"."""
    import base64
    import urllib.parse

    from pipeline.bench import campaign
    from pipeline.campaign import reduce_campaign

    path = campaign.write(tmp_path / "c", 3)
    broken = sorted((tmp_path / "c" / "frf").iterdir())[2]
    broken.write_bytes(broken.read_bytes()[:300])
    build = tmp_path / "build"
    summary, _ = reduce_campaign(path.parent, build=str(build), reports=str(build / "reports"),
                                 jobs=1)
    assert len(summary.refused) == 1
    page = (build / "reports/report.html").read_text(encoding="utf-8")
    seen = _probe(tmp_path, page)
    assert seen["broken"] == [] and seen["svg"] == seen["images"] > 0
    assert seen["wide"] == [] and seen["scroll_width"] <= seen["client_width"]
    anchors = [name for name, _ in seen["sections"]]
    assert anchors[0] == "verdicts", anchors
    dom = _chromium(tmp_path, f"--window-size={WIDTH},1000", "--dump-dom",
                    (build / "reports/report.html").as_uri())
    table = dom[dom.index('id="verdicts"'):].split("</table>")[0]
    rows = re.findall(r"<tr>(.*?)</tr>", table, re.S)[1:]
    assert len(rows) == 6 and sum("refused: " in r for r in rows) == 1
    figures = [urllib.parse.unquote(src) if ";base64," not in src else
               base64.b64decode(src.split(";base64,", 1)[1]).decode()
               for src in re.findall(r'src="data:image/svg\+xml[^"]*', page)]
    text = re.sub(r"<[^>]+>", " ", dom) + "".join(re.findall(r">([^<]*)</text>", "".join(figures)))
    for pattern in UNREADABLE:
        assert not pattern.search(text), pattern.pattern
