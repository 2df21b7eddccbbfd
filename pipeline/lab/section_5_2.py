"""Re-create the analyzer recordings of Section 5.2 (the Y-structure under rate feedback).

The structure is a modal model: mode shapes from the pipeline's FE of the Appendix A deck
(mass-normalised, modes 1-6), natural frequencies and damping ratios from Table 5-3 (the
scenario). Film sensor k reads Q0/C_f times the difference of the rotations at its film's ends
(Eq. 2-28) through the buffer's R_b C_f high-pass, with a DC offset and noise; the coil is a
point force near the tip of beam 2, normal to it. Written under the campaign folder:

* ``5.2/mode1_<condition>_decay.uff`` (58b): beam-1 film sensor, steady forcing at 1.380 Hz,
  then the coil switched off and the free decay (exact modal superposition);
* ``5.2/<stem>_<condition>.uff`` (58): H1 of film sensor 2 / coil drive with coherence, per sweep;
* ``5.2/mode<k>_controlled_actuators.uff`` (58b): the three actuator voltages at resonance;
* ``6.3/roving_<band>.uff`` (58b): a roving-accelerometer modal test (not in the thesis), H1 of
  the acceleration at grid points over the coil force, with coherence, one file per zoom band;
* ``6.3/ambient.uff`` (58b): an ambient test (not in the thesis), the accelerations at eight grid
  points recorded together under random forces, for ``pipeline oma``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.signal import bilinear, butter, decimate, lfilter

from pipeline.fe import along as _along
from pipeline.fe import normal_modes
from pipeline.io import bdf, geometry, uffwrite
from pipeline.io.atomic import atomic_path
from pipeline.io.toml import read_toml
from pipeline.lab import analyzer
from pipeline.records import Channel, Geometry

SCENARIO = Path(__file__).with_name("scenarios") / "section_5_2.toml"
CONDITIONS = ("uncontrolled", "controlled")


def load(path: Path = SCENARIO) -> dict:
    """The scenario as a dictionary (see the TOML file for every value's source).

    Parameters
    ----------
    path : Path
        The scenario file (the lab's own).

    Returns
    -------
    dict
        The scenario.
    """
    return read_toml(path, "lab scenario")


def structure(sc: dict, campaign: Path) -> dict:
    """Per-mode film-sensor gains (V per unit modal coordinate) and coil force participation.

    Parameters
    ----------
    sc : dict
        The scenario.
    campaign : Path
        The campaign folder (its FE deck).

    Returns
    -------
    dict
        ``films`` (V per unit modal coordinate, per film and mode), ``coil`` (N/V per mode) and the
        modes.
    """
    modes = normal_modes(bdf.read(campaign / sc["scenario"]["deck"]), n_modes=6)
    g = sc["geometry"]
    beam1 = list(range(1, 12))
    beam2 = [11] + list(range(12, 23))  # the rigid link from the joint, then the strip
    beam3 = [11] + list(range(32, 43))
    gain = sc["transducers"]["film_gain_v_per_rad"]
    films = {}
    for k, (grids, (a, b)) in enumerate(((beam1, g["film_beam1_m"]), (beam2, g["film_beam2_m"]),
                                         (beam3, g["film_beam3_m"])), start=1):
        films[k] = gain * (_along(modes, grids, a, 2) - _along(modes, grids, b, 2))
    normal = np.array([-1.0, 1.0]) / np.sqrt(2)  # beam 2 runs along (1, 1)/sqrt 2
    t1 = _along(modes, beam2, g["coil_beam2_m"], 0)
    t2 = _along(modes, beam2, g["coil_beam2_m"], 1)
    coil_shape = t1 * normal[0] + t2 * normal[1]
    return {"films": films, "coil": coil_shape * sc["transducers"]["coil_n_per_v"],
            "coil_shape": coil_shape, "modes": modes}


def _buffer(freq_hz, rc):
    s = 2j * np.pi * np.asarray(freq_hz)
    return s * rc / (1 + s * rc)


def _settings(sc, exp_id, condition, what, time, extra="", mode="NONE"):
    return {"id1": what, "id2": f"run={exp_id}/{condition} {extra}".strip(),
            "id3": f"{sc['scenario']['date']} {time}", "id4": mode,
            "id5": sc["scenario"]["analyzer"]}


def recreate(out_dir: Path, scenario: dict | None = None) -> list[Path]:
    """Write the Section 5.2 recordings under `out_dir` (which must hold the FE deck).

    Parameters
    ----------
    out_dir : Path
        The campaign folder (``raw/``).
    scenario : dict, optional
        The scenario (:func:`load` by default).

    Returns
    -------
    list of Path
        The files written.
    """
    sc = load() if scenario is None else scenario
    st = structure(sc, out_dir)
    tr = sc["transducers"]
    fn = np.asarray(sc["modes"]["fn_hz"])
    streams = iter(np.random.SeedSequence(sc["scenario"]["seed"]).spawn(32))
    written = []
    coil = Channel("COIL", "voltage", node=21, direction=0)
    film2 = Channel("FILM2", "voltage", node=2, direction=0)
    for i, sw in enumerate(sc["sweep"]):
        lines = sw["lines"]
        f = lines["start_hz"] + lines["step_hz"] * np.arange(lines["count"])
        for j, cond in enumerate(CONDITIONS):
            rng = np.random.default_rng(next(streams))
            modes = [{"fn_hz": a, "zeta": z} for a, z in zip(fn, sc["modes"][f"zeta_{cond}"])]
            # film sensor 2 over coil drive: -omega^2 accelerance form without the -omega^2
            w = 2 * np.pi * f
            h = np.zeros(f.size, dtype=complex)
            for m, pr, pd in zip(modes, st["films"][2], st["coil"]):
                wn = 2 * np.pi * m["fn_hz"]
                h += pr * pd / (wn ** 2 - w ** 2 + 2j * m["zeta"] * wn * w)
            h *= _buffer(f, tr["buffer_rc_s"])
            h1, coh = analyzer.h1_estimate(h, rng, n_avg=sw["averages"], drive=sw["drive_v"],
                                           drive_noise=tr["coil_noise_rel"] * sw["drive_v"],
                                           response_noise=tr["sensor_noise_v"])
            settings = _settings(sc, sw["experiment"], cond, "H1 film sensor 2 / coil drive",
                                 f"{11 + i:02d}:{20 * j:02d}:00", f"averages={sw['averages']}",
                                 mode="swept sine")
            target = out_dir / f"{sw['stem']}_{cond}.uff"
            with atomic_path(target) as tmp:
                uffwrite.write(tmp, uffwrite.frf_datasets(f, h1, coh, response=film2, reference=coil,
                                                settings=settings))
            written.append(target)
    for j, cond in enumerate(CONDITIONS):
        written.append(_decay(out_dir, sc, st, cond, j, np.random.default_rng(next(streams))))
    for k in range(1, 5):
        written.append(_actuators(out_dir, sc, k, np.random.default_rng(next(streams))))
    for band in sc["roving"]["band"]:
        written.append(_roving(out_dir, sc, st, band, np.random.default_rng(next(streams))))
    written.append(_ambient(out_dir, sc, st, np.random.default_rng(next(streams))))
    return written


def _roving(out_dir, sc, st, band, rng) -> Path:
    """One zoom band of the roving-accelerometer test: accelerance of each grid point (along X
    on beam 1, along Y on beams 2 and 3) over the coil force, H1 with coherence, uncontrolled."""
    rv = sc["roving"]
    modes, coil = st["modes"], st["coil_shape"]
    idx = {int(k): i for i, k in enumerate(modes.grids)}
    fn = np.asarray(sc["modes"]["fn_hz"])
    zeta = np.asarray(sc["modes"]["zeta_uncontrolled"])
    lines = band["lines"]
    f = lines["start_hz"] + lines["step_hz"] * np.arange(lines["count"])
    w = 2 * np.pi * f
    wn = 2 * np.pi * fn
    modal = 1.0 / (wn[None, :] ** 2 - w[:, None] ** 2 + 2j * zeta * wn * w[:, None])
    force = Channel("COIL", "force", node=21, direction=0)
    datasets = []
    for grid in rv["grids"]:
        comp = 0 if grid <= 11 else 1                       # T1 on beam 1, T2 on beams 2, 3
        phi = modes.shapes[:, idx[grid], comp]
        h = -w ** 2 * (modal @ (phi * coil))
        h1, coh = analyzer.h1_estimate(h, rng, n_avg=rv["averages"], drive=rv["force_n"],
                                       drive_noise=rv["force_noise_n"],
                                       response_noise=rv["accel_noise_m_s2"])
        settings = _settings(sc, "6.3-ystructure-roving", "uncontrolled",
                             f"H1 accelerometer grid {grid} / coil force", rv["time"],
                             f"averages={rv['averages']}", mode="swept sine")
        datasets += uffwrite.frf_datasets(f, h1, coh, response=Channel(f"ACC{grid}", "acceleration",
                                                                   node=grid, direction=comp + 1),
                                     reference=force, settings=settings, binary=True)
    test = _test_geometry(modes, rv, rv["grids"])
    target = out_dir / f"{band['stem']}.uff"
    target.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(target) as tmp:
        uffwrite.write(tmp, geometry.datasets(test) + datasets)
    return target


def _test_geometry(modes, rv: dict, grids) -> Geometry:
    """The test's nodes (the grids, the clamped root and the junction) and trace lines."""
    idx = {int(k): i for i, k in enumerate(modes.grids)}
    nodes = sorted({n for line in rv["trace_lines"] for n in line} | set(grids))
    xyz = np.zeros((len(nodes), 3))
    xyz[:, :2] = np.round(modes.xy_m[[idx[n] for n in nodes]], 6)  # surveyed to a micrometre
    return Geometry(nodes=np.array(nodes), xyz=xyz, length_unit="m",
                    frames=np.repeat(np.eye(3)[None], len(nodes), axis=0),
                    lines=tuple((a, b) for line in rv["trace_lines"]
                                for a, b in zip(line, line[1:])), source="lab")


def _ambient(out_dir, sc, st, rng) -> Path:
    """An ambient test: accelerometers at grid points (along X on beam 1, along Y on beams 2
    and 3) recorded together while independent random forces, low-passed, load every roving
    grid point; the modal model's six modes simulated in the time domain
    (:func:`pipeline.lab.ambient.simulate`) at a multiple of the recording's rate, then
    decimated by a zero-phase FIR as an analyzer's anti-alias stage does, with sensor noise."""
    from pipeline.lab import ambient

    am, rv = sc["ambient"], sc["roving"]
    modes = st["modes"]
    idx = {int(k): i for i, k in enumerate(modes.grids)}

    def at(grids):  # the shapes at grids, in their measured direction: (grids, modes)
        return np.array([modes.shapes[:, idx[g], 0 if g <= 11 else 1] for g in grids])

    fn = np.asarray(sc["modes"]["fn_hz"])
    wn, zeta = 2 * np.pi * fn, np.asarray(sc["modes"]["zeta_uncontrolled"])
    q = am["simulate_factor"]
    fs_sim = am["fs_hz"] * q
    y = ambient.simulate(np.eye(fn.size), np.diag(2 * zeta * wn), np.diag(wn ** 2), fs_sim,
                         am["length_s"], rng, oversample=2, noise=0.0,
                         force_filter=butter(1, am["force_lowpass_hz"], fs=2 * fs_sim),
                         sources=am["force_rms_n"] * at(rv["grids"]).T,
                         outputs=at(am["grids"]))
    y = decimate(y, q, ftype="fir", zero_phase=True, axis=1)
    y += am["accel_noise_m_s2"] * rng.standard_normal(y.shape)
    datasets = []
    for g, values in zip(am["grids"], y):
        settings = _settings(sc, "6.3-ystructure-ambient", "uncontrolled",
                             f"ambient, accelerometer grid {g}", am["time"],
                             f"fs={am['fs_hz']:g}Hz")
        datasets.append(uffwrite.time_dataset(
            0.0, 1 / am["fs_hz"], values, settings=settings, binary=True,
            channel=Channel(f"ACC{g}", "acceleration", node=g, direction=1 if g <= 11 else 2)))
    target = out_dir / f"{am['stem']}.uff"
    with atomic_path(target) as tmp:
        uffwrite.write(tmp, geometry.datasets(_test_geometry(modes, rv, am["grids"])) + datasets)
    return target


def _decay(out_dir, sc, st, cond, j, rng) -> Path:
    d, tr = sc["decay"], sc["transducers"]
    fs = d["fs_hz"]
    t = np.arange(int(d["length_s"] * fs)) / fs
    t_off = d["forced_s"]
    fn = np.asarray(sc["modes"]["fn_hz"])
    zeta = np.asarray(sc["modes"][f"zeta_{cond}"])
    w_drive = 2 * np.pi * fn[0]
    y = np.zeros(t.size)
    force = d["drive_v"]
    for r in range(fn.size):
        wn = 2 * np.pi * fn[r]
        z = zeta[r]
        amp = st["coil"][r] * force / (wn ** 2 - w_drive ** 2 + 2j * z * wn * w_drive)
        q_forced = (amp * np.exp(1j * w_drive * t)).real
        q0 = (amp * np.exp(1j * w_drive * t_off)).real
        v0 = (1j * w_drive * amp * np.exp(1j * w_drive * t_off)).real
        wd = wn * np.sqrt(1 - z ** 2)
        tau = t - t_off
        q_free = np.exp(-z * wn * tau) * (q0 * np.cos(wd * tau) + (v0 + z * wn * q0) / wd *
                                          np.sin(wd * tau))
        y += st["films"][1][r] * np.where(t < t_off, q_forced, q_free)
    # the buffer's R_b C_f high-pass, then its offset and the noise
    b, a = bilinear([tr["buffer_rc_s"], 0.0], [tr["buffer_rc_s"], 1.0], fs)
    y = lfilter(b, a, y) + tr["sensor_dc_offset_v"] + tr["sensor_noise_v"] * rng.standard_normal(t.size)
    settings = _settings(sc, "5.2-ystructure-mode1-free-decay", cond,
                         "film sensor 1, coil switched off at resonance", f"10:{30 + 10 * j:02d}:00",
                         f"fs={fs:g}Hz")
    target = out_dir / f"5.2/mode1_{cond}_decay.uff"
    with atomic_path(target) as tmp:
        uffwrite.write(tmp, [uffwrite.time_dataset(0.0, 1 / fs, y, channel=Channel("FILM1", "voltage", 1, 0),
                                         settings=settings, binary=True)])
    return target


def _actuators(out_dir, sc, k, rng) -> Path:
    a = sc["actuators"]
    fs = a["fs_hz"]
    t = np.arange(int(a["length_s"] * fs)) / fs
    f = sc["modes"]["fn_hz"][k - 1]
    sets = []
    for n, amp in enumerate(a[f"mode{k}"], start=1):
        v = amp * np.sin(2 * np.pi * f * t + 0.7 * n) + sc["transducers"]["actuator_noise_v"] * \
            rng.standard_normal(t.size)
        settings = _settings(sc, f"mode{k}", "controlled", f"actuator film {n} voltage",
                             f"12:{10 + k:02d}:00", f"fs={fs:g}Hz")
        sets.append(uffwrite.time_dataset(0.0, 1 / fs, v, channel=Channel(f"ACT{n}", "voltage", 100 + n, 0),
                                     settings=settings, binary=True))
    target = out_dir / f"5.2/mode{k}_controlled_actuators.uff"
    with atomic_path(target) as tmp:
        uffwrite.write(tmp, sets)
    return target
