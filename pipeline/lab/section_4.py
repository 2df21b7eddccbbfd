"""Re-create the ratio recordings of Sections 4.1 and 4.2: accelerometer over film sensor.

A cantilever with the accelerometer as a tip mass is driven by the coil (a modal model:
frequencies as the thesis reports them, shapes of an Euler-Bernoulli beam with the tip mass).
The film sensor reads Eq. (4-1) (uniform film: minus the tip slope) or its linear-film analogue
(minus the tip displacement over L) through the buffer, with Q0 of the TRUE k31; the
accelerometer reads G_a s^2 times the tip slope or displacement. The analyzer averages both
channels with noise and writes the H1 ratio Va/Vf (film sensor as reference) with coherence.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from pipeline.io import uff
from pipeline.io.atomic import atomic_path
from pipeline.lab import analyzer, beam
from pipeline.records import Channel
from pipeline.sensor import charge_constant_for

SCENARIO = Path(__file__).with_name("scenarios") / "section_4.toml"


def load(path: Path = SCENARIO) -> dict:
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def _tip(exp: dict, f: np.ndarray) -> np.ndarray:
    """Tip slope (uniform) or tip displacement (linear) per newton of coil force."""
    rho_a = exp["rho_b"] * exp["b_0"] * exp["h_b"]
    length = exp["L"]
    mu = exp["tip_mass_kg"] / (rho_a * length)
    n = len(exp["modes_hz"]) + 1
    lams, shapes = beam.mode_shapes(mu, n, rho_a, length, exp["tip_mass_kg"])
    fn = list(exp["modes_hz"])
    fn.append(fn[-1] * (lams[n - 1] / lams[n - 2]) ** 2)  # the next mode, by beam theory
    w = 2 * np.pi * f
    out = np.zeros(f.size, dtype=complex)
    for fr, shape in zip(fn, shapes):
        wn = 2 * np.pi * fr
        at_tip = ((shape(1.0) - shape(1.0 - 1e-6)) / (1e-6 * length) if exp["sensor"] == "uniform"
                  else shape(1.0))
        out += at_tip * shape(exp["coil_position"]) / (wn ** 2 - w ** 2 + 2j * exp["zeta"] * wn * w)
    return out


def recreate(out_dir: Path, scenario: dict | None = None) -> list[Path]:
    """Write the Chapter 4 ratio recordings under `out_dir`."""
    sc = load() if scenario is None else scenario
    streams = iter(np.random.SeedSequence(sc["scenario"]["seed"]).spawn(8))
    written = []
    for i, exp in enumerate(sc["experiment"]):
        rng = np.random.default_rng(next(streams))
        lines = exp["lines"]
        f = lines["start_hz"] + lines["step_hz"] * np.arange(lines["count"])
        s = 2j * np.pi * f
        motion = _tip(exp, f) * exp["drive_n"]
        q0 = charge_constant_for(exp, exp["k31_true"])
        buffer = exp["R_b"] * s / (exp["R_b"] * exp["C_f"] * s + 1)
        v_f = -q0 * buffer * motion / (exp["L"] if exp["sensor"] == "linear" else 1.0)
        v_a = exp["G_a"] * s ** 2 * motion
        n_avg = exp["averages"]
        sig_f = exp["noise_rel"] * np.median(np.abs(v_f))
        sig_a = exp["noise_rel"] * np.median(np.abs(v_a))
        x = v_f[None, :] + sig_f * (rng.standard_normal((n_avg, f.size)) +
                                    1j * rng.standard_normal((n_avg, f.size))) / np.sqrt(2)
        y = v_a[None, :] + sig_a * (rng.standard_normal((n_avg, f.size)) +
                                    1j * rng.standard_normal((n_avg, f.size))) / np.sqrt(2)
        gxx = np.mean(np.abs(x) ** 2, axis=0)
        gyy = np.mean(np.abs(y) ** 2, axis=0)
        gxy = np.mean(np.conj(x) * y, axis=0)
        h1, coh = gxy / gxx, np.abs(gxy) ** 2 / (gxx * gyy)
        settings = {"id1": "H1 accelerometer / film sensor", "id2": f"run={exp['id']} "
                    f"averages={n_avg}", "id3": f"{sc['scenario']['date']} {9 + i:02d}:00:00",
                    "id4": f"swept sine {f[0]:g}-{f[-1]:g} Hz", "id5": sc["scenario"]["analyzer"]}
        target = out_dir / exp["file"]
        with atomic_path(target) as tmp:
            uff.write(tmp, uff.frf_datasets(
                f, h1, coh, response=Channel("ACCEL", "voltage", node=2, direction=0),
                reference=Channel("FILM", "voltage", node=1, direction=0), settings=settings))
        written.append(target)
    return written
