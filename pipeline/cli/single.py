"""The single-file stages: ``ingest``, ``damping``, ``voltage``, ``compare``, ``modal``, ``fe``,
``modes``, ``coupling`` and ``k31``; each reads its file(s), calls the estimator and emits its
result (JSON, or text for ``compare``), with ``--plot`` the report's figure."""

from __future__ import annotations

import argparse
import copy
import math
import sys
from pathlib import Path

from pipeline import stages
from pipeline.errors import InputError
from pipeline.cli.common import (DAMPING_METHODS, DECAY_METHODS, animation, ci_text, draw,
                                 emit, experiment_of, pair, params_file, plot_stage,
                                 recording_of)
from pipeline.io import read_entries, read_frf, read_record, read_time, select
from pipeline.io.atomic import atomic_path, write_text, write_texts


# --- ingest --------------------------------------------------------------------------------------

def cmd_ingest(args: argparse.Namespace) -> None:
    """``pipeline ingest``: a recording read and written as the canonical CSV (or its datasets listed).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Raises
    ------
    InputError
        A bad input file or option (the command line prints it as ``error: <file>: ...``).
    """
    from pipeline.io import csv as csv_format

    write_text(args.output,
               csv_format.format_record(read_record(args.input, args.kind, args.dataset)))


def _print_assumed(out: dict) -> None:
    for key, value in out.get("assumed", {}).items():
        print(f"  assumed ({key}): {value}")


def cmd_damping(args: argparse.Namespace) -> int:
    """``pipeline damping``: the damping of one FRF or decay, as JSON or text.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Returns
    -------
    int
        0, or 2 where a dataset of a ``--dataset`` list was refused.

    Raises
    ------
    InputError
        A bad input file or option (the command line prints it as ``error: <file>: ...``).
    """
    rec = recording_of(args)
    entries = None if args.method or rec else read_entries(args.input)  # read once, below too
    method = args.method or (rec.method if rec else _default_method(entries))
    if method not in DAMPING_METHODS:
        raise InputError(f"--method {method} is not a damping method; methods: "
                         f"{', '.join(DAMPING_METHODS)}")
    band = pair(args.band) or (rec.band_hz if rec else None)
    if band is None and method not in DECAY_METHODS:
        raise InputError("give --band LO HI, or --manifest and --recording")

    def one(a: argparse.Namespace, record) -> dict:
        # A manifest's dataset number applies to the raw file at ingest, not to the ingested CSV.
        if method not in DECAY_METHODS:
            record = stages.stated_form(record, a.form, rec)
        out = stages.damping(record, file=a.input, method=method, band_hz=band,
                             n_modes=a.modes or (rec.modes if rec else 1), recording=rec,
                             n_boot=a.n_boot, seed=a.seed, amplitude=a.amplitude)
        plot_stage(a, record, out)
        return out

    kind = "time" if method in DECAY_METHODS else "frf"
    return several(args, kind, one, lambda a, out: _print_damping(a, method, out), entries)


def _default_method(entries) -> str:
    """``real-part``, or ``log-decrement`` for a file (its `entries`) that holds time records
    and no FRF."""
    kinds = {e.wanted or e.kind for e in entries}
    return "log-decrement" if "time" in kinds and "frf" not in kinds else "real-part"


def several(args: argparse.Namespace, kind: str, one, show, entries=None) -> int:
    """Run `one(args)` on the dataset ``--dataset`` names, or on each of a list of them
    (``--dataset 1,3`` or ``all``: every dataset of `kind`); print each with `show`, or emit the
    JSON (``{"file", "datasets": [...], "refused": [...]}`` for a list). A dataset refused does
    not stop the others: its ``error:`` line is printed and the status is 2.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    kind : {"frf", "time"}
        What ``all`` takes.
    one : callable
        ``one(args, record) -> dict``: the stage's JSON object of the record of
        ``args.dataset`` (the file is read once, whatever the datasets).
    show : callable
        ``show(args, out)``: its text.
    entries : list of Entry, optional
        The file's datasets, where the caller has read them already.

    Returns
    -------
    int
        0, or 2 where a dataset of the list was refused.
    """
    entries = read_entries(args.input) if entries is None else entries
    if not isinstance(args.dataset, tuple):
        out = one(args, select(entries, args.input, kind, args.dataset))
        if args.json or args.output:
            emit(out, args.output)
        else:
            show(args, out)
        return 0
    chosen = [e.index for e in entries if kind in (e.kind, e.wanted)] \
        if args.dataset == ("all",) else list(args.dataset)
    if not chosen:
        raise InputError(f"--dataset all: the file holds no {kind} dataset", args.input)
    done, refused = [], []
    for k in chosen:
        a = copy.copy(args)
        a.dataset = k
        if args.plot:
            a.plot = str(Path(args.plot).with_stem(f"{Path(args.plot).stem}_{k}"))
        try:
            done.append((a, dict(one(a, select(entries, args.input, kind, k)), dataset=k)))
        except InputError as err:
            refused.append((k, err.message))
    if args.json or args.output:
        emit({"file": args.input, "datasets": [out for _, out in done],
              "refused": [{"dataset": k, "error": why} for k, why in refused]}, args.output)
    else:
        for a, out in done:
            print(f"dataset {a.dataset}:")
            show(a, out)
    for k, why in refused:
        print(f"error: {args.input}: dataset {k}: {why}", file=sys.stderr)
    return 2 if refused else 0


def _print_damping(args: argparse.Namespace, method: str, out: dict) -> None:
    print(f"{args.input}: {method}" + (f", {out['form']}" if "form" in out else "") +
          (f", band {out['band_hz'][0]:g}-{out['band_hz'][1]:g} Hz" if "band_hz" in out else ""))
    for m in out["modes"]:
        extra = (f", f_a = {m['f_a_hz']:.5f} Hz, f_b = {m['f_b_hz']:.5f} Hz" if "f_a_hz" in m
                 else f", {m['n_cycles']} cycles from {m['onset_s']:.4g} s" if "n_cycles" in m
                 else f", {m['n_samples']} samples from {m['start_s']:.4g} s"
                 + (f" ({m['onset']})" if m.get("onset", "given") != "given" else "")
                 + ("; other components fitted at " + ", ".join(
                     f"{f:.5g}" for f in m["other_components_hz"]) + " Hz"
                    if m.get("other_components_hz") else "")
                 if "start_s" in m
                 else "")
        print(f"  f_n = {m['fn_hz']:.5f} Hz{extra}\n"
              f"  zeta = {m['zeta']:.6f}  (95 % CI {m['zeta_ci95'][0]:.6f} .. "
              f"{m['zeta_ci95'][1]:.6f})")
    for name, check in out.get("cross_checks", {}).items():
        print(f"  cross-check {name.replace('_', ' ')}: zeta = {check['zeta']:.6f}  "
              f"({ci_text(check['zeta_ci95'])})"
              + (f"  [{check['flag']}]" if check.get("flag") else ""))
    if "chi2_reduced" in out:
        print(f"  fit: reduced chi2 {out['chi2_reduced']:.3g}" +
              (f"; {out['misfit']}" if out.get("misfit") else ""))
    if out.get("note"):
        print(f"  note: {out['note']}")
    for b in out.get("amplitude_dependence", {}).get("bins", ()):
        unit = "" if out["unit"] in ("", "1") else f" {out['unit']}"
        print(f"  at {b['amplitude']:.4g}{unit} ({b['n_peaks']} peaks): zeta = "
              f"{b['zeta']:.6f}  (95 % CI {b['zeta_ci95'][0]:.6f} .. {b['zeta_ci95'][1]:.6f})")
    for flag in out.get("flags", []):
        print(f"  FLAG: {flag}")
    _print_assumed(out)


# --- voltage -------------------------------------------------------------------------------------

def cmd_voltage(args: argparse.Namespace) -> None:
    """``pipeline voltage``: the peak-to-peak amplitude of a swept-sine record.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Raises
    ------
    InputError
        A bad input file or option (the command line prints it as ``error: <file>: ...``).
    """
    rec = recording_of(args)
    band = pair(args.band) or (rec.band_hz if rec else None)
    if band is None:
        raise InputError("give --band LO HI (the sweep band), or --manifest and --recording")
    out = stages.voltage(read_time(args.input, args.dataset), file=args.input, band_hz=band,
                         recording=rec)
    if args.json or args.output:
        emit(out, args.output)
    else:
        print(f"{args.input}: {out['v_pp']:.2f} {out['unit']} peak-to-peak at t = "
              f"{out['t_max_s']:.2f} s ({out['detail']})")


# --- compare -------------------------------------------------------------------------------------

def cmd_compare(args: argparse.Namespace) -> None:
    """``pipeline compare``: every applicable damping estimate of one recording.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Raises
    ------
    InputError
        A bad input file or option (the command line prints it as ``error: <file>: ...``).
    """
    rec = recording_of(args)
    kind = rec.kind if rec is not None else args.kind
    if kind is None:  # a single file: what it holds decides
        entries = read_entries(args.input)
        picked = [entries[args.dataset - 1]] if args.dataset and args.dataset <= len(entries) \
            else entries
        kinds = {e.kind for e in picked} & {"frf", "time"}
        kind = kinds.pop() if len(kinds) == 1 else "frf"
    record = (stages.stated_form(read_frf(args.input, args.dataset), args.form, rec)
              if kind == "frf" else read_time(args.input, args.dataset))
    out = stages.compare(record, file=args.input, recording=rec, band_hz=pair(args.band),
                         n_modes=args.modes or 1)
    plot_stage(args, record, out)
    if args.json or args.output:
        emit(out, args.output)
        return
    print(f"{args.input}: damping by every applicable method (reference first)")
    for m in out["modes"]:
        print(f"  mode at {m['fn_hz']:.5g} Hz")
        for e in m["estimates"]:
            if e["zeta"] is None:
                print(f"    {e['method']:17s} n/a: {e['note'].removeprefix('not applicable: ')}")
                continue
            verdict = ("" if "agrees" not in e or e is m["estimates"][0] else
                       "  agrees" if e["agrees"] else "  DISAGREES with the reference")
            print(f"    {e['method']:17s} zeta = {e['zeta']:.6f}  ({ci_text(e['zeta_ci95'])})"
                  f"{verdict}")


# --- frf -----------------------------------------------------------------------------------------

def cmd_frf(args: argparse.Namespace) -> None:
    """``pipeline frf``: FRFs with coherence from time records, written as UFF 58.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Raises
    ------
    InputError
        A bad input file, channel or option (printed as ``error: <file>: ...``).
    """
    from pipeline.io import uffwrite
    from pipeline.spectral import FRFSettings
    from pipeline.stages.spectra import frf

    if Path(args.uff).suffix.lower() not in (".uff", ".unv"):
        raise InputError(f"-o {args.uff}: write the FRFs to a .uff or .unv file")
    settings = FRFSettings(estimator=args.estimator, window=args.window, overlap=args.overlap,
                           impact=args.impact, trigger=args.trigger,
                           pretrigger_s=args.pretrigger, exp_tau_s=args.exp_tau)
    out, est = frf(args.inputs, input_channel=args.input, outputs=args.output,
                   settings=settings, df_hz=args.df, segment_s=args.segment)
    datasets = []
    for rec in est.frfs:
        ids = uffwrite.settings_lines(dict(est.settings), f"pipeline frf {rec.response.name}")
        datasets += uffwrite.frf_datasets(rec.freq_hz, rec.h, rec.coherence, response=rec.response,
                                          reference=rec.reference, settings=ids)
    with atomic_path(Path(args.uff)) as tmp:
        uffwrite.write(tmp, datasets)
    if args.json:
        emit(out, None)
        return
    words = " ".join(f"{k}={v}" for k, v in est.settings.items())
    print(f"{args.uff}: {out['n_frf']} FRF(s) over {out['input']!r}, {out['lines']} lines at "
          f"{out['df_hz']:.6g} Hz ({words})")
    for hit in est.hits:
        print(f"  hit at {hit.t_s:.6g} s, peak {hit.peak:.4g}: "
              f"{'REFUSED, ' + hit.refused if hit.refused else 'used'}")


# --- modal ---------------------------------------------------------------------------------------

def _write_modal_uff(path: str, fs, res) -> None:
    """The test's geometry where the set has one (UFF 164, 2420, 2411, 82), the mode shapes
    (UFF 55) and the synthesized FRFs (UFF 58) of `res`, atomically."""
    from pipeline.io import geometry, uffwrite

    datasets = geometry.datasets(res.geometry) if res.geometry is not None else []
    datasets += uffwrite.mode_datasets(res.modes, settings={})
    for o in range(res.synthesized.shape[0]):
        datasets += uffwrite.frf_datasets(res.freq_hz, res.synthesized[o], None,
                                     response=fs.responses[o], reference=fs.references[o],
                                     settings={"description": "synthesized by pipeline modal"})
    with atomic_path(Path(path)) as tmp:
        uffwrite.write(tmp, datasets)


def _mode_lines(modes: list[dict]) -> None:
    """One line per mode of ``modal`` or ``oma``: fn and zeta with intervals, MPC, MPD."""
    for k, m in enumerate(modes, start=1):
        print(f"  mode {k}: fn = {m['fn_hz']:.6g} Hz (95 % CI {m['fn_ci95_hz'][0]:.6g} .. "
              f"{m['fn_ci95_hz'][1]:.6g}), zeta = {m['zeta']:.6f} ({ci_text(m['zeta_ci95'])}), "
              f"MPC {m['mpc']:.3f}, MPD {m['mpd_deg']:.1f} deg")


def _print_mac(title: str, mac) -> None:
    """A MAC matrix under its title, three decimals."""
    print(f"  {title}:")
    for row in mac:
        print("    " + " ".join(f"{v:5.3f}" for v in row))


def cmd_modal(args: argparse.Namespace) -> None:
    """``pipeline modal``: the modal analysis of an FRF set (JSON, text, UFF 55/58, plot).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Raises
    ------
    InputError
        A bad input file or option (the command line prints it as ``error: <file>: ...``).
    """
    from pipeline.modal.lscf import Picks

    try:
        picks = Picks.given(args.keep, args.drop, args.pick_tolerance)
    except InputError as err:
        raise err.with_file(", ".join(args.inputs)) from None
    out, fs, res = stages.modal(args.inputs, band_hz=pair(args.band), n_modes=args.modes,
                                max_order=args.max_order, picks=picks, against=args.against,
                                geometry=args.geometry, trace_lines=args.trace_lines)
    moving = animation(args.animate, out, ", ".join(args.inputs))
    if args.plot:
        draw(args.plot, "modal", fs.band(*res.band_hz), out)
    if args.plot_synthesized:
        draw(args.plot_synthesized, "synthesized", fs.band(*res.band_hz), out)
    _draw_modes(args.plot_modes, out)
    if moving:
        write_text(args.animate, moving.decode("utf-8"))
    if args.uff:
        _write_modal_uff(args.uff, fs, res)
    if args.json or args.output:
        emit(out, args.output)
        return
    print(f"{len(args.inputs)} file(s): {res.n_frf} FRFs ({res.form}), {res.n_references} "
          f"reference(s), band {res.band_hz[0]:.5g}..{res.band_hz[1]:.5g} Hz")
    print(f"  {res.selection}")
    _mode_lines(out["modes"])
    if res.misfit:
        print(f"  FLAG {res.misfit}")
    for flag in out.get("flags", []):
        print(f"  FLAG {flag}")
    _print_mac("AutoMAC", res.mac)
    cross = out.get("cross_mac")
    if cross:
        _print_mac(f"cross-MAC against {cross['against']} ({cross['points']} points; its modes "
                   "at " + ", ".join(f"{f:.5g}" for f in cross["other_fn_hz"]) + " Hz)",
                   cross["mac"])


def _draw_modes(path: str | None, out: dict) -> None:
    """``--plot-modes OUT``: each mode of `out` drawn apart, as OUT_1, OUT_2 ... (stem
    numbered, suffix kept)."""
    if not path:
        return
    for k in range(1, len(out["modes"]) + 1):
        draw(str(Path(path).with_stem(f"{Path(path).stem}_{k}")), "mode_view", out, k)


# --- oma ---------------------------------------------------------------------------------------

def cmd_oma(args: argparse.Namespace) -> None:
    """``pipeline oma``: the output-only modal analysis of ambient records (JSON, text, UFF 55,
    plot).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Raises
    ------
    InputError
        A bad input file, channel or option (printed as ``error: <file>: ...``).
    """
    from pipeline.modal.lscf import Picks

    named = ", ".join(args.inputs)
    try:
        picks = Picks.given(args.keep, args.drop, args.pick_tolerance)
    except InputError as err:
        raise err.with_file(named) from None
    out, res = stages.oma(args.inputs, channels=args.channels, band_hz=pair(args.band),
                          n_modes=args.modes, max_order=args.max_order,
                          block_rows=args.block_rows, n_blocks=args.blocks, picks=picks,
                          geometry=args.geometry, trace_lines=args.trace_lines,
                          method=args.method)
    moving = animation(args.animate, out, named)
    if args.plot:
        draw(args.plot, "oma", out)
    _draw_modes(args.plot_modes, out)
    if moving:
        write_text(args.animate, moving.decode("utf-8"))
    if args.uff:
        _write_shapes_uff(args.uff, res)
    if args.json or args.output:
        emit(out, args.output)
        return
    print(f"{named}: {res.n_channels} channel(s), {res.duration_s:.6g} s at {res.fs_hz:.6g} Hz"
          + (f" (decimated {res.decimation} x)" if res.decimation > 1 else "")
          + f", band {res.band_hz[0]:.5g}..{res.band_hz[1]:.5g} Hz, "
          + (f"{res.block_rows} block rows, " if res.estimator == "ssi-cov" else "EFDD, ")
          + f"{res.n_blocks} blocks")
    print(f"  {res.selection}")
    _mode_lines(out["modes"])
    if res.fdd:
        print("  FDD cross-check (first singular value's peak, MAC with the SSI shape): " +
              ", ".join(f"{c.fn_hz:.5g} Hz ({c.mac:.3f})" for c in res.fdd))
    for why in res.refused:
        print(f"  REFUSED {why}")
    for flag in res.flags:
        print(f"  FLAG {flag}")
    _print_mac("AutoMAC", res.mac)


def _write_shapes_uff(path: str, res) -> None:
    """The geometry where the result has one (UFF 164, 2420, 2411, 82) and its mode shapes
    (UFF 55), atomically."""
    from pipeline.io import geometry, uffwrite

    datasets = geometry.datasets(res.geometry) if res.geometry is not None else []
    datasets += uffwrite.mode_datasets(res.modes, settings={})
    with atomic_path(Path(path)) as tmp:
        uffwrite.write(tmp, datasets)


# --- fe ------------------------------------------------------------------------------------------

def cmd_fe(args: argparse.Namespace) -> None:
    """``pipeline fe``: the normal modes of a bulk-data deck (JSON and the shapes CSV).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Raises
    ------
    InputError
        A bad input file or option (the command line prints it as ``error: <file>: ...``).
    """
    from pipeline.io import bdf

    rec = recording_of(args)
    out, modes = stages.fe(bdf.read(args.input), file=args.input, n_modes=args.modes,
                           mass=args.mass, recording=rec)
    texts = {}
    if args.shapes:
        texts[args.shapes] = stages.shapes_csv(modes)
    if args.output:
        texts[args.output] = stages.json_text(out)
    write_texts(texts)
    if args.output:
        return
    if args.json:
        sys.stdout.write(stages.json_text(out))
        return
    print(f"{args.input}: {modes.grids.size} grids, {modes.mass} mass")
    print(" mode   eigenvalue (rad^2/s^2)   frequency (Hz)")
    for m in out["modes"]:
        print(f"{m['mode']:5d}   {m['eigenvalue']:22.7e}   {m['freq_hz']:14.6f}")



def cmd_modes(args: argparse.Namespace) -> int:
    """``pipeline modes``: the resonances of an FRF and the rejected peaks.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Returns
    -------
    int
        0, or 2 where a dataset of a ``--dataset`` list was refused.

    Raises
    ------
    InputError
        A bad input file or option (the command line prints it as ``error: <file>: ...``).
    """
    rec = recording_of(args)

    def one(a: argparse.Namespace, record) -> dict:
        frf = stages.stated_form(record, a.form, rec)
        out = stages.modes(frf, file=a.input, band_hz=pair(a.band) or (rec.band_hz if rec
                                                                       else None),
                           prominence_db=a.prominence_db, coherence_min=a.coherence_min,
                           recording=rec)
        plot_stage(a, frf, out)
        return out

    return several(args, "frf", one, _print_modes)


def _print_modes(args: argparse.Namespace, out: dict) -> None:
    for p in out["modes"]:
        zeta = (f", zeta {p['zeta']:.4g} (95 % CI {p['zeta_ci95'][0]:.4g} .. "
                f"{p['zeta_ci95'][1]:.4g})" if p["zeta"] is not None else "")
        print(f"{args.input}: mode at {p['fn_hz']:.3f} Hz (95 % CI {p['fn_ci95_hz'][0]:.3f} .. "
              f"{p['fn_ci95_hz'][1]:.3f}){zeta}, {p['prominence_db']:.1f} dB above its "
              "surroundings")
        if p.get("flag"):
            print(f"  flag: {p['flag']}")
    for r in out.get("rejected", []):
        print(f"  not a mode: peak at {r['peak_hz']:.3f} Hz ({r['prominence_db']:.1f} dB): "
              f"{r['reason']}")
    _print_assumed(out)


def cmd_coupling(args: argparse.Namespace) -> None:
    """``pipeline coupling``: the radiative actuator-to-sensor coupling of a film FRF.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Raises
    ------
    InputError
        A bad input file or option (the command line prints it as ``error: <file>: ...``).
    """
    from pipeline.sensor import load_params

    rec = recording_of(args)
    params_path = params_file(args, rec)
    params = load_params(params_path)
    drive = args.drive_v
    if drive is None and rec is not None:
        drive = stages.drive_v_rms(experiment_of(args, rec), args.manifest)
    if drive is None:
        raise InputError("give --drive-v (the actuator drive, V RMS)")
    # ratios against the actuator voltage by definition: a file without units is taken as one
    film = stages.as_ratio(read_frf(args.film, args.film_dataset))
    accel = stages.as_ratio(read_frf(args.accel, args.accel_dataset))
    out = stages.coupling(film, accel, params, film_file=args.film, accel_file=args.accel,
                          params_path=params_path, drive_v_rms=drive,
                          band_hz=pair(args.band) or (rec.band_hz if rec else None),
                          recording=rec)
    if args.json or args.output:
        emit(out, args.output)
        return
    bands = ", ".join(f"{lo:g}-{hi:g}" for lo, hi in out["dominant_bands_hz"]) or "none"
    print(f"{args.film}: coupling {out['coupling_db']:.1f} dB at "
          f"{out['coupling_phase_deg']:.1f} deg; k31 = {100 * out['k31']:.2f} %; structural "
          f"signal dominates in {bands} Hz; noise floor "
          f"{20 * math.log10(out['noise_floor_median_v']):.1f} dB re 1 V")


def cmd_k31(args: argparse.Namespace) -> None:
    """``pipeline k31``: k31 fitted to a film-sensor ratio FRF.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`pipeline.cli.parser.parser`).

    Raises
    ------
    InputError
        A bad input file or option (the command line prints it as ``error: <file>: ...``).
    """
    from pipeline.sensor import load_params

    rec = recording_of(args)
    params_path = params_file(args, rec)
    params = load_params(params_path)
    frf = stages.as_ratio(read_frf(args.input, args.dataset))  # Va/Vf: a voltage ratio
    drive_file, drive_dataset = args.drive, args.drive_dataset
    if drive_file is None and rec is not None:
        from pipeline.stages.recording import partner_of

        partner = partner_of(experiment_of(args, rec), rec)
        if partner is not None:
            drive_file, drive_dataset = str(partner.path), partner.dataset
    drive = read_frf(drive_file, drive_dataset) if drive_file is not None else None
    out = stages.k31(frf, params, file=args.input, params_path=params_path,
                     band_hz=pair(args.band) or (rec.band_hz if rec else None),
                     coherence_min=args.coherence_min, phase_tol_deg=args.phase_tol_deg,
                     drive=drive, drive_file=drive_file, recording=rec)
    plot_stage(args, frf, out, params)
    if args.json or args.output:
        emit(out, args.output)
        return
    lo, hi = out["k31_ci95"]
    print(f"{args.input}: k31 = {100 * out['k31']:.2f} % (95 % CI {100 * lo:.2f} .. "
          f"{100 * hi:.2f} %) from {out['n_bins']} bins; {out['offset_db']:+.2f} dB from "
          f"the nominal {100 * params['k31_nominal']:.0f} %; polarity {out['polarity']}")
    print(f"  film channel noise: {out['input_noise']}")
    for note in out["notes"]:
        print(f"  {note}")


