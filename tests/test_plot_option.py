"""`--plot OUT` on the single-file stages: the report's figure of the result, written atomically
in the format its suffix names, the same bytes for the same data; an unknown suffix is refused.
The figures of every method are drawn in process from the stages' results (what the command
draws); the command line itself is run for one case and the refusal."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from pipeline import plots, stages
from pipeline.io import read_frf, read_time
from pipeline.sensor import load_params

from conftest import ROOT

MAGIC = {".png": b"\x89PNG", ".svg": b"<?xml", ".pdf": b"%PDF"}


@pytest.fixture(scope="module")
def results():
    """The stages' results on shipped recordings, one per method that draws a figure."""
    frf = read_frf(ROOT / "raw/5.2/mode2_uncontrolled.uff")
    accel = read_frf(ROOT / "raw/5.1/mode1_uncontrolled.uff")
    decay = read_time(ROOT / "raw/5.2/mode1_uncontrolled_decay.uff")
    ratio = read_frf(ROOT / "raw/4/uniform_ratio.uff")
    params = load_params(ROOT / "raw/4/uniform_sensor.toml")
    drive = read_frf(ROOT / "raw/4/linear_drive.uff")
    return [
        (frf, stages.damping(frf, file="f", method="fit", band_hz=(6.8, 8.2), n_modes=1), None),
        (accel, stages.damping(accel, file="a", method="real-part", band_hz=(4.85, 5.12)), None),
        (decay, stages.damping(decay, file="d", method="log-decrement", band_hz=None), None),
        (ratio, stages.k31(stages.as_ratio(ratio), params, file="r", params_path="p",
                           band_hz=(15.0, 60.0)), params),
        (drive, stages.modes(drive, file="m"), None),
        (frf, stages.compare(frf, file="c", band_hz=(6.8, 8.2)), None),
        (decay, stages.compare(decay, file="c"), None),
    ]


def _texts(fig) -> list[str]:
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


@pytest.mark.slow
def test_each_figure_shows_what_its_method_read(results):
    """The fit with its model and a residual panel, Re H with both extrema named, the decay
    with its envelope and onset, the comparison with every method that applies."""
    with plots.style():
        figs = [plots.stage_figure(rec, res, params=params) for rec, res, params in results]
    fit, real, decay, _, _, compare_frf, compare_decay = figs
    assert [ax.get_ylabel() for ax in fit.axes] == ["|H| (V/V)", "phase (deg)", "|H - model| (V/V)"]
    assert any("fitted model" in t for t in _texts(fit))
    assert real.axes[0].get_ylabel().startswith("Re H")
    mode = results[1][1]["modes"][0]
    assert [t for t in _texts(real) if t.startswith("f_")] == [
        f"f_a = {mode['f_a_hz']:.5g} Hz", f"f_b = {mode['f_b_hz']:.5g} Hz"]
    onset = results[2][1]["modes"][0]["onset_s"]
    assert f"decay onset, t = {onset:.3g} s" in _texts(decay)
    assert any(t.startswith("envelope, zeta") for t in _texts(decay))
    assert [t.get_text() for t in compare_frf.axes[1].get_xticklabels()] == [
        "fit", "real-part", "half-power"]
    assert [t.get_text() for t in compare_decay.axes[1].get_xticklabels()] == [
        "log-decrement", "sine-fit", "hilbert-envelope"]
    assert "no interval" in _texts(compare_decay)


def test_legends_are_off_the_data(results):
    """Every legend lies beside its axes, never over a curve."""
    for rec, res, params in results:
        with plots.style():
            fig = plots.stage_figure(rec, res, params=params)
            canvas = FigureCanvasAgg(fig)
            canvas.draw()
        renderer = canvas.get_renderer()
        legends = [ax for ax in fig.axes if ax.get_legend()]
        assert legends, res["method"]
        for ax in legends:
            box = ax.get_legend().get_window_extent(renderer)
            assert box.x0 >= ax.get_window_extent(renderer).x1, res["method"]
            assert box.x1 <= fig.bbox.x1 + 1, res["method"]  # and inside the figure


@pytest.mark.slow
def test_every_methods_figure_is_written(tmp_path, results):
    for k, (record, result, params) in enumerate(results):
        with plots.style():
            fig = plots.stage_figure(record, result, params=params, title=result["method"])
        plots.save(fig, tmp_path / f"{k}.png")
        data = (tmp_path / f"{k}.png").read_bytes()
        assert data.startswith(MAGIC[".png"]) and len(data) > 5000, result["method"]
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("suffix", [".png", ".svg", ".pdf"])
def test_the_same_data_give_the_same_bytes(tmp_path, suffix, results):
    """No dates, no software versions, no salted ids: a figure is reproducible like a table."""
    record, result, params = results[2]  # the decay: the longest record
    outs = []
    for run in ("a", "b"):
        with plots.style():
            fig = plots.stage_figure(record, result, params=params)
        plots.save(fig, tmp_path / f"{run}{suffix}")
        outs.append((tmp_path / f"{run}{suffix}").read_bytes())
    assert outs[0].startswith(MAGIC[suffix]) and outs[0] == outs[1]


def _run(args):
    return subprocess.run([sys.executable, "-m", "pipeline", *args], capture_output=True,
                          text=True, cwd=ROOT)


@pytest.mark.slow
def test_the_command_line_draws_its_figure_and_refuses_an_unknown_format(tmp_path):
    args = ["damping", "raw/5.2/mode2_uncontrolled.uff", "--method", "fit", "--band", "6.8",
            "8.2"]
    res = _run([*args, "--plot", str(tmp_path / "fig.svg")])
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "fig.svg").read_bytes().startswith(MAGIC[".svg"])
    bad = _run([*args, "--plot", str(tmp_path / "fig.jpg")])
    assert bad.returncode == 2 and bad.stderr.strip().endswith("give a .png, .svg or .pdf file "
                                                               "name")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.svg"]


def test_no_legend_runs_off_its_figure():
    """Issue 35: some legends were clipped at the figure's right edge. A channel's long name is
    wrapped to the room beside the axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from pipeline import plots
    from pipeline.records import Channel, FRFRecord

    f = np.linspace(4, 6, 50)
    long = "accelerometer PCB 352C33 at the tip, point 17 +Z of the roving grid"
    rec = FRFRecord(f, 1 / (25 - f ** 2 + 0.1j * f), Channel(long, "displacement"),
                    Channel("hammer", "force"))
    with plots.style():
        fig = plots.bode([(rec, "a condition named at length by its experimenter")])
        renderer = FigureCanvasAgg(fig).get_renderer()
        width = fig.bbox.width
        texts = [t for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
        assert texts and all(t.get_window_extent(renderer).x1 <= width for t in texts)
        assert any("\n" in t.get_text() for t in texts)  # wrapped, not cut


def test_a_long_decay_is_drawn_zoomed_on_the_cycles_its_decrement_used(rng):
    """Issue 35: a 50 s record whose decay is over in a few seconds was drawn whole, its
    envelope invisible."""
    from pipeline import log_decrement, plot_result
    from pipeline.records import Channel, TimeRecord

    fs, fn, zeta = 256.0, 12.0, 0.01
    t = np.arange(int(50 * fs)) / fs
    y = np.exp(-zeta * 2 * np.pi * fn * t) * np.cos(2 * np.pi * fn * t)
    rec = TimeRecord(0.0, 1 / fs, y + 0.002 * rng.standard_normal(t.size), Channel("acc", "voltage"))
    res = log_decrement(rec, (8.0, 16.0))
    fig = plot_result(rec, res)
    lo, hi = fig.axes[0].get_xlim()
    used = res.onset_s + res.n_cycles / res.fd_hz
    assert lo == 0.0 and used < hi <= 1.3 * used < 25.0
    assert "the record runs to 50 s" in fig.axes[-1].get_xlabel()
