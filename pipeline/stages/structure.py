"""The structure's stages: ``pipeline modal`` (an FRF set's modes and shapes), ``pipeline oma``
(the modes and shapes of ambient responses), ``pipeline fe`` (the deck's normal modes) and
``pipeline simulate`` (the closed loop of Section 6.2)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import InputError
from pipeline.stages.common import stamp


def modal(paths: list[str], *, band_hz=None, n_modes: int | None = None,
          max_order: int | None = None, picks=None, against: str | None = None,
          geometry: str | None = None, trace_lines=None,
          recording=None) -> tuple[dict, Any, Any]:
    """The modal analysis of the FRF set in the files `paths` (:mod:`pipeline.modal`).

    Parameters
    ----------
    paths : list of str
        UFF or CSV files of one set (with their geometry, if any).
    band_hz : (float, float), optional
        Analysis band, Hz.
    n_modes : int, optional
        Modes to select (chosen automatically by default).
    max_order : int, optional
        Highest model order of the stabilization diagram (``MAX_ORDER`` by default).
    picks : Picks, optional
        The analyst's choice of columns (:class:`pipeline.modal.lscf.Picks`; a manifest
        recording's ``keep_hz``, ``drop_hz`` and ``pick_tolerance`` where not given).
    against : str, optional
        Another analysis's ``pipeline modal --json`` file: the cross-MAC of the shapes over
        the points both hold (:func:`_cross_mac`).
    geometry : str, optional
        A geometry file (UFF nodes and lines, or a node table), merged with the set's own.
    trace_lines : sequence of sequence of int, optional
        Lines drawn along chains of nodes (:func:`pipeline.io.geometry.with_lines`).
    recording : Recording, optional
        The manifest recording reduced (its key, experiment and condition are stamped on the
        result).

    Returns
    -------
    out : dict
        The JSON object of ``pipeline modal``.
    fs : FRFSet
        The set read.
    res : ModalResult
        The analysis (shapes, synthesized FRFs).
    """
    from pipeline.modal.analysis import modal_analysis
    from pipeline.modal.frfset import read_set

    from pipeline.modal.lscf import Picks

    if picks is None and recording is not None:
        picks = Picks.given(recording.keep_hz, recording.drop_hz, recording.pick_tolerance)
    fs = read_set(paths)
    named = ", ".join(str(p) for p in paths)
    fs = replace(fs, geometry=_layout(fs.geometry, geometry, trace_lines, named, recording))
    try:
        res = modal_analysis(fs, band_hz, n_modes=n_modes, max_order=max_order, picks=picks)
    except InputError as err:  # the set's refusal names its files
        raise err.with_file(named) from None
    out = {"file": named, "source": named}
    out.update(res.to_dict())
    out = _unsupported_picks(out, res, picks)
    if against is not None:
        out = _cross_mac(out, against)
    out["noise_model"] = res.noise
    from pipeline.stages.chain import spacing_bound

    out = spacing_bound(out, fs.settings, fs.freq_hz)
    return stamp(out, recording), fs, res


def oma(paths: list[str], *, channels: list[str] | None = None, band_hz=None,
        n_modes: int | None = None, max_order: int | None = None,
        block_rows: int | None = None, n_blocks: int | None = None, picks=None,
        geometry: str | None = None, trace_lines=None, method: str = "ssi-cov",
        recording=None) -> tuple[dict, Any]:
    """The output-only modal analysis of the ambient response records in `paths`
    (:mod:`pipeline.modal.oma`).

    Parameters
    ----------
    paths : list of str
        Time-record files (UFF 58 time datasets, with their geometry if any; CSV, .mat, .lvm).
    channels : list of str, optional
        The response channels, as :func:`pipeline.stages.spectra.pick` reads them (default:
        every time record of the files).
    band_hz : (float, float), optional
        Analysis band, Hz.
    n_modes, max_order, block_rows, n_blocks, picks
        As :func:`pipeline.modal.oma.oma_analysis` takes them.
    geometry, trace_lines
        A geometry file and lines along chains of nodes, as :func:`modal` takes them.
    method : {"ssi-cov", "fdd"}
        The estimator (a manifest recording's ``method = "fdd"`` picks EFDD).
    recording : Recording, optional
        The manifest recording reduced.

    Returns
    -------
    out : dict
        The JSON object of ``pipeline oma``.
    res : OMAResult
        The analysis.
    """
    from pipeline.io import geometry as io_geometry
    from pipeline.modal.oma import oma_analysis
    from pipeline.stages.spectra import pick, time_channels

    from pipeline.modal.lscf import Picks

    if picks is None and recording is not None:
        picks = Picks.given(recording.keep_hz, recording.drop_hz, recording.pick_tolerance)
    found = time_channels(paths, "pipeline oma")
    named = ", ".join(str(p) for p in paths)
    try:
        records = ([pick(c, found, "--channels") for c in channels] if channels else
                   [r for _, _, r in found])
    except InputError as err:  # a channel the files do not hold: named with the files
        raise err.with_file(named) from None
    shapes = [io_geometry.read(p) for p in paths
              if Path(p).suffix.lower() in io_geometry.SUFFIXES]
    shapes = [g for g in shapes if g is not None]
    layout = _layout(io_geometry.merge(shapes) if shapes else None, geometry, trace_lines, named,
                     recording)
    if recording is not None and recording.method == "fdd":
        method = "fdd"
    try:
        res = oma_analysis(records, band_hz, n_modes=n_modes, max_order=max_order, method=method,
                           block_rows=block_rows, n_blocks=n_blocks, picks=picks,
                           geometry=layout)
    except InputError as err:  # the analysis's refusal names its files
        raise err.with_file(named) from None
    out = {"file": named, "source": named}
    out.update(res.to_dict())
    return stamp(out, recording), res


def _layout(found, geometry: str | None, trace_lines, named: str, recording=None):
    """The test's geometry: the files' own (`found`, or None) merged with a geometry file's,
    with the trace lines drawn (a manifest recording's ``geometry`` and ``trace_lines`` where
    not given); refused where lines are named without nodes to join."""
    from pipeline.io import geometry as io_geometry

    if recording is not None:
        geometry = geometry if geometry is not None else recording.geometry_path
        trace_lines = trace_lines if trace_lines is not None else recording.trace_lines
    if geometry is not None:
        given = io_geometry.load(geometry)
        try:
            found = given if found is None else io_geometry.merge([found, given])
        except InputError as err:
            raise err.with_file(geometry) from None
    if not trace_lines:
        return found
    if found is None:
        raise InputError("trace lines are named, but no file gives the nodes they join (a "
                         "geometry file: --geometry, or UFF nodes 15/2411)", named)
    try:
        return io_geometry.with_lines(found, trace_lines)
    except InputError as err:
        raise err.with_file(geometry or named) from None


def _cross_mac(out: dict, against: str) -> dict:
    """`out` with the MAC of its shapes against another analysis's (the ``pipeline modal
    --json`` file `against`: two tests of one structure, or before and after a change), over
    the points (node and direction) both hold; each mode paired with the other's of largest
    MAC."""
    from pipeline.modal.shapes import mac_matrix

    try:
        other = json.loads(Path(against).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise InputError(f"cannot be read as a modal result's JSON ({err})", against) from None
    theirs = other.get("modes") if isinstance(other, dict) else None
    if not theirs or not all(isinstance(m, dict) and m.get("shape") for m in theirs):
        raise InputError("holds no modal result with mode shapes (pipeline modal --json)",
                         against)

    def points(m: dict) -> dict:
        return {(c.get("node"), c.get("dir")): complex(c["re"], c["im"]) for c in m["shape"]}

    ours, other_pts = [points(m) for m in out["modes"]], [points(m) for m in theirs]
    common = sorted(set.intersection(*(set(p) for p in ours + other_pts)) - {(None, None)},
                    key=str)
    if len(common) < 2:
        raise InputError(f"shares {len(common)} point(s) (node and direction) with this "
                         "analysis; a cross-MAC needs two at least", against)
    mac = mac_matrix([[p[k] for k in common] for p in ours],
                     [[p[k] for k in common] for p in other_pts])
    pairs = [{"mode": i + 1, "other": int(np.argmax(row)) + 1, "mac": float(np.max(row))}
             for i, row in enumerate(mac)]
    return dict(out, cross_mac={"against": str(against), "points": len(common),
                                "other_fn_hz": [float(m["fn_hz"]) for m in theirs],
                                "mac": np.round(mac, 6).tolist(), "pairs": pairs})


def _unsupported_picks(out: dict, res, picks) -> dict:
    """`out` flagged where a column kept by hand found no mode: the global fit moved it beyond
    the pick tolerance (the set does not support a mode there)."""
    if picks is None:
        return out
    flags = list(out.get("flags", []))
    for f in picks.keep_hz:
        if not any(abs(m.fn_hz - f) <= picks.tolerance * f for m in res.modes):
            near = min(res.modes, key=lambda m: abs(m.fn_hz - f))
            flags.append(f"KEPT: the column kept near {f:g} Hz was fitted at {near.fn_hz:.5g} Hz, "
                         f"beyond the pick tolerance of {picks.tolerance:g}: the set does not "
                         "support a mode there")
    return dict(out, flags=flags) if flags else out


def shapes_csv(modes) -> str:
    """Mode shapes as CSV: one row per mode and grid (SI, mass-normalised).

    Parameters
    ----------
    modes : Modes
        Normal modes of a deck (:func:`pipeline.fe.normal_modes`).

    Returns
    -------
    str
        ``mode,grid,x_m,y_m,t1,t2,r3`` rows (m, m/sqrt(kg), rad/sqrt(kg)).
    """
    lines = ["mode,grid,x_m,y_m,t1,t2,r3"]
    for k in range(modes.freq_hz.size):
        for g, (x, y), (t1, t2, r3) in zip(modes.grids, modes.xy_m, modes.shapes[k]):
            lines.append(f"{k + 1},{int(g)},{float(x)!r},{float(y)!r},{t1:.9e},{t2:.9e},{r3:.9e}")
    return "\n".join(lines) + "\n"


def fe(deck, *, file: str, n_modes: int | None = None, mass: str | None = None,
       recording=None) -> tuple[dict, Any]:
    """Normal modes of a bulk-data deck.

    Parameters
    ----------
    deck : Deck
        The deck (:func:`pipeline.io.bdf.read`).
    file : str
        The file it was read from.
    n_modes : int, optional
        Modes to keep (all by default).
    mass : str, optional
        ``lumped`` or ``consistent`` (the deck's PARAM,COUPMASS by default).
    recording : Recording, optional
        The manifest recording reduced (its key, experiment and condition are stamped on the
        result).

    Returns
    -------
    out : dict
        The JSON object of ``pipeline fe``.
    modes : Modes
        The modes themselves (for the shapes CSV).
    """
    from pipeline.fe import normal_modes

    try:
        modes = normal_modes(deck, n_modes, mass)
    except InputError as err:
        raise err.with_file(file) from None
    out = {"file": file, "method": "fe", **modes.to_dict(), "source": file}
    return stamp(out, recording), modes


def simulate(manifest, recording, est: dict[int, dict[str, dict]]) -> dict:
    """The closed-loop simulation of Section 6.2 from the deck of `recording` and the
    measured modes of Table 5-3.

    Parameters
    ----------
    manifest : Manifest
        The campaign manifest (the experiment's gains and film positions).
    recording : Recording
        The simulation's recording (its deck).
    est : dict
        ``{mode: {condition: mode dict}}``, as
        :func:`pipeline.tables.table_5_3.mode_estimates` selects them from the stage results.

    Returns
    -------
    dict
        :meth:`pipeline.simulate.Simulation.to_dict` with the measured frequencies and sources.
    """
    from pipeline import simulate as sim
    from pipeline.fe import normal_modes
    from pipeline.io import bdf

    exp = manifest.experiment(recording.experiment)
    n = len(est)
    zeta_open = np.array([est[k]["uncontrolled"]["zeta"] for k in range(1, n + 1)])
    zeta_meas = np.array([est[k]["controlled"]["zeta"] for k in range(1, n + 1)])

    def param(name, default):
        value = exp.parameters.get(name, {}).get("value", default)
        return tuple(value) if isinstance(value, list) else value

    try:
        modes = normal_modes(bdf.read(recording.path), max(n, 6))
        res = sim.run(modes, zeta_open, zeta_meas, film1_m=param("film1_m", (0.0, 0.140)),
                      film23_m=param("film23_m", (0.014, 0.154)),
                      sensor_gain=param("sensor_gain_v_per_rad", 32.0),
                      actuator_gain=param("actuator_gain_n_m_per_v", 1.11e-7))
    except InputError as err:
        raise err.with_file(recording.path) from None
    out = res.to_dict()
    for r, mode in enumerate(out["modes"][:n]):  # beside the prediction, what was measured
        mode["fn_measured_hz"] = float(est[r + 1]["uncontrolled"]["fn_hz"])
        mode["measured_sources"] = {cond: est[r + 1][cond]["_source"]
                                    for cond in ("uncontrolled", "controlled")}
    return stamp(dict(out, file=str(recording.path), method="simulate",
                       source=str(recording.path)), recording)
