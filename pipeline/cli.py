"""The ``pipeline`` command: one subcommand per stage.

Stages read their inputs, run a pure function on records, and write their output atomically.
Bad input ends with exit status 2 and one line on stderr, ``error: <file>: <what is wrong>``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pipeline import stages
from pipeline.errors import InputError, located

EXIT_INPUT = 2
DAMPING_METHODS = ("real-part", "fit", "log-decrement")


def _emit(obj: dict, out: str | None) -> None:
    from pipeline.io.atomic import write_text

    text = stages.json_text(obj)
    if out:
        write_text(out, text)
    else:
        sys.stdout.write(text)


def _draw(path: str, function: str, *args, **kwargs) -> None:
    """Draw :mod:`pipeline.plots` `function` in the report's style and save it to `path`."""
    from pipeline import plots

    with plots.style():
        fig = getattr(plots, function)(*args, **kwargs)
    plots.save(fig, path)


def _plot(args: argparse.Namespace, record, out: dict, params: dict | None = None) -> None:
    """Draw the stage's figure into ``--plot`` where it was given (the report's figure)."""
    if getattr(args, "plot", None):
        _draw(args.plot, "stage_figure", record, out, params=params, title=str(args.input))


def _ci_text(ci) -> str:
    """A zeta interval as the text summaries print it, or that the estimate gives none."""
    return "no interval" if ci is None else "95 % CI {:.6f} .. {:.6f}".format(*ci)


def _pair(values: list[float] | None) -> tuple[float, float] | None:
    return None if values is None else (float(values[0]), float(values[1]))


# --- ingest --------------------------------------------------------------------------------------

def cmd_ingest(args: argparse.Namespace) -> None:
    from pipeline.io import csv as csv_format
    from pipeline.io import read_record
    from pipeline.io.atomic import write_text

    write_text(args.output,
               csv_format.format_record(read_record(args.input, args.kind, args.dataset)))


# --- damping -------------------------------------------------------------------------------------

def _recording(args: argparse.Namespace):
    from pipeline import manifest

    if args.manifest is None or args.recording is None:
        return None
    # only the recording's experiment: a stage per recording must not read the whole campaign
    part = manifest.load_experiment(args.manifest, args.recording.split("/")[0])
    found = [r for e in part.experiments for r in e.recordings if r.key == args.recording]
    return found[0] if found else manifest.load(args.manifest).recording(args.recording)


def _experiment(args: argparse.Namespace, rec):
    from pipeline import manifest

    return manifest.load_experiment(args.manifest, rec.experiment).experiment(rec.experiment)


def _print_assumed(out: dict) -> None:
    for key, value in out.get("assumed", {}).items():
        print(f"  assumed ({key}): {value}")


def cmd_damping(args: argparse.Namespace) -> None:
    from pipeline.io import read_frf, read_time

    rec = _recording(args)
    method = args.method or (rec.method if rec else "real-part")
    if method not in DAMPING_METHODS:
        raise InputError(f"--method {method} is not a damping method; methods: "
                         f"{', '.join(DAMPING_METHODS)}")
    band = _pair(args.band) or (rec.band_hz if rec else None)
    if band is None and method != "log-decrement":
        raise InputError("give --band LO HI, or --manifest and --recording")
    # A manifest's dataset number applies to the raw file at ingest, not to the ingested CSV.
    record = (read_time(args.input, args.dataset) if method == "log-decrement" else
              stages.stated_form(read_frf(args.input, args.dataset), args.form, rec))
    out = stages.damping(record, file=args.input, method=method, band_hz=band,
                         n_modes=args.modes or (rec.modes if rec else 1), recording=rec,
                         n_boot=args.n_boot, seed=args.seed)
    _plot(args, record, out)
    if args.json or args.output:
        _emit(out, args.output)
        return
    print(f"{args.input}: {method}" + (f", {out['form']}" if "form" in out else "") +
          f", band {out['band_hz'][0]:g}-{out['band_hz'][1]:g} Hz")
    for m in out["modes"]:
        extra = (f", f_a = {m['f_a_hz']:.5f} Hz, f_b = {m['f_b_hz']:.5f} Hz" if "f_a_hz" in m
                 else f", {m['n_cycles']} cycles from {m['onset_s']:.4g} s" if "n_cycles" in m
                 else "")
        print(f"  f_n = {m['fn_hz']:.5f} Hz{extra}\n"
              f"  zeta = {m['zeta']:.6f}  (95 % CI {m['zeta_ci95'][0]:.6f} .. "
              f"{m['zeta_ci95'][1]:.6f})")
    for name, check in out.get("cross_checks", {}).items():
        print(f"  cross-check {name.replace('_', ' ')}: zeta = {check['zeta']:.6f}  "
              f"({_ci_text(check['zeta_ci95'])})"
              + (f"  [{check['flag']}]" if check.get("flag") else ""))
    if "chi2_reduced" in out:
        print(f"  fit: reduced chi2 {out['chi2_reduced']:.3g}" +
              (f"; {out['misfit']}" if out.get("misfit") else ""))
    if out.get("note"):
        print(f"  note: {out['note']}")
    for flag in out.get("flags", []):
        print(f"  FLAG: {flag}")
    _print_assumed(out)


# --- voltage -------------------------------------------------------------------------------------

def cmd_voltage(args: argparse.Namespace) -> None:
    from pipeline.io import read_time

    rec = _recording(args)
    band = _pair(args.band) or (rec.band_hz if rec else None)
    if band is None:
        raise InputError("give --band LO HI (the sweep band), or --manifest and --recording")
    out = stages.voltage(read_time(args.input, args.dataset), file=args.input, band_hz=band,
                         recording=rec)
    if args.json or args.output:
        _emit(out, args.output)
    else:
        print(f"{args.input}: {out['v_pp']:.2f} {out['unit']} peak-to-peak at t = "
              f"{out['t_max_s']:.2f} s ({out['detail']})")


# --- compare -------------------------------------------------------------------------------------

def cmd_compare(args: argparse.Namespace) -> None:
    from pipeline.io import read_entries, read_frf, read_time

    rec = _recording(args)
    kind = rec.kind if rec is not None else args.kind
    if kind is None:  # a single file: what it holds decides
        entries = read_entries(args.input)
        picked = [entries[args.dataset - 1]] if args.dataset and args.dataset <= len(entries) \
            else entries
        kinds = {e.kind for e in picked} & {"frf", "time"}
        kind = kinds.pop() if len(kinds) == 1 else "frf"
    record = (stages.stated_form(read_frf(args.input, args.dataset), args.form, rec)
              if kind == "frf" else read_time(args.input, args.dataset))
    out = stages.compare(record, file=args.input, recording=rec, band_hz=_pair(args.band),
                         n_modes=args.modes or 1)
    _plot(args, record, out)
    if args.json or args.output:
        _emit(out, args.output)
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
            print(f"    {e['method']:17s} zeta = {e['zeta']:.6f}  ({_ci_text(e['zeta_ci95'])})"
                  f"{verdict}")


# --- modal ---------------------------------------------------------------------------------------

def _write_modal_uff(path: str, fs, res) -> None:
    """The test's geometry where the set has one (UFF 164, 2420, 2411, 82), the mode shapes
    (UFF 55) and the synthesized FRFs (UFF 58) of `res`, atomically."""
    from pipeline.io import geometry, uff
    from pipeline.io.atomic import atomic_path

    datasets = geometry.datasets(res.geometry) if res.geometry is not None else []
    datasets += uff.mode_datasets(res.modes, settings={})
    for o in range(res.synthesized.shape[0]):
        datasets += uff.frf_datasets(res.freq_hz, res.synthesized[o], None,
                                     response=fs.responses[o], reference=fs.references[o],
                                     settings={"description": "synthesized by pipeline modal"})
    with atomic_path(Path(path)) as tmp:
        uff.write(tmp, datasets)


def cmd_modal(args: argparse.Namespace) -> None:
    out, fs, res = stages.modal(args.inputs, band_hz=_pair(args.band), n_modes=args.modes,
                                max_order=args.max_order)
    if args.plot:
        _draw(args.plot, "modal", fs.band(*res.band_hz), out)
    if args.uff:
        _write_modal_uff(args.uff, fs, res)
    if args.json or args.output:
        _emit(out, args.output)
        return
    print(f"{len(args.inputs)} file(s): {res.n_frf} FRFs ({res.form}), {res.n_references} "
          f"reference(s), band {res.band_hz[0]:.5g}..{res.band_hz[1]:.5g} Hz")
    print(f"  {res.selection}")
    for k, m in enumerate(res.modes, start=1):
        print(f"  mode {k}: fn = {m.fn_hz:.6g} Hz (95 % CI {m.fn_ci95_hz[0]:.6g} .. "
              f"{m.fn_ci95_hz[1]:.6g}), zeta = {m.zeta:.6f} ({_ci_text(m.zeta_ci95)}), "
              f"MPC {m.mpc:.3f}, MPD {m.mpd_deg:.1f} deg")
    if res.misfit:
        print(f"  FLAG {res.misfit}")
    print("  AutoMAC:")
    for row in res.mac:
        print("    " + " ".join(f"{v:5.3f}" for v in row))


# --- fe ------------------------------------------------------------------------------------------

def cmd_fe(args: argparse.Namespace) -> None:
    from pipeline.io import bdf
    from pipeline.io.atomic import write_texts

    rec = _recording(args)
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


# --- manifest, tables, report -----------------------------------------------------------------------

def cmd_manifest(args: argparse.Namespace) -> None:
    from pipeline import campaign, manifest

    m = manifest.load(args.manifest)
    jobs, simulations = campaign.plan(m, args.build)
    print(f"{args.manifest}: {m.title}: {len(jobs) + len(simulations)} recordings to reduce")
    for job in jobs:
        rec = job.recording
        print(f"  {job.key}: {rec.method} of {rec.path} -> {', '.join(job.outputs())}")
    for rec in simulations:
        print(f"  {rec.key}: simulate ({rec.path} and the Table 5-3 results) -> "
              f"{args.build}/{rec.key}.json")
    for table in campaign.TABLE_FILES:
        keys, refs = campaign.table_inputs(m, table)
        if keys or refs:
            print(f"  table {table}: from {len(keys)} results" +
                  (f" and {', '.join(str(r.path) for r in refs)}" if refs else ""))


def cmd_tables(args: argparse.Namespace) -> None:
    from pipeline import manifest
    from pipeline.tables import build_table

    build_table(args.table, manifest.load(args.manifest), args.results, args.output)


def cmd_simulate(args: argparse.Namespace) -> None:
    from pipeline import manifest
    from pipeline.tables import load_results
    from pipeline.tables.table_5_3 import mode_estimates

    m = manifest.load(args.manifest)
    out = stages.simulate(m, m.recording(args.recording),
                          mode_estimates(m, load_results(args.results)))
    _emit(out, args.output)


def _params_path(args: argparse.Namespace, rec):
    """--params, or the parameter file of the manifest recording's experiment."""
    if args.params is not None:
        return args.params
    found = stages.params_file(_experiment(args, rec)) if rec is not None else None
    if found is None:
        raise InputError("give --params PARAMS.toml (or a manifest recording whose experiment "
                         "names a parameter file)")
    return found


def cmd_modes(args: argparse.Namespace) -> None:
    from pipeline.io import read_frf

    rec = _recording(args)
    frf = stages.stated_form(read_frf(args.input, args.dataset), args.form, rec)
    out = stages.modes(frf, file=args.input, band_hz=_pair(args.band) or (rec.band_hz if rec
                                                                          else None),
                       prominence_db=args.prominence_db, coherence_min=args.coherence_min,
                       recording=rec)
    _plot(args, frf, out)
    if args.json or args.output:
        _emit(out, args.output)
        return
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
    import math

    from pipeline.io import read_frf
    from pipeline.sensor import load_params

    rec = _recording(args)
    params_path = _params_path(args, rec)
    params = load_params(params_path)
    drive = args.drive_v
    if drive is None and rec is not None:
        drive = stages.drive_v_rms(_experiment(args, rec), args.manifest)
    if drive is None:
        raise InputError("give --drive-v (the actuator drive, V RMS)")
    # ratios against the actuator voltage by definition: a file without units is taken as one
    film = stages.as_ratio(read_frf(args.film, args.film_dataset))
    accel = stages.as_ratio(read_frf(args.accel, args.accel_dataset))
    out = stages.coupling(film, accel, params, film_file=args.film, accel_file=args.accel,
                          params_path=params_path, drive_v_rms=drive,
                          band_hz=_pair(args.band) or (rec.band_hz if rec else None),
                          recording=rec)
    if args.json or args.output:
        _emit(out, args.output)
        return
    bands = ", ".join(f"{lo:g}-{hi:g}" for lo, hi in out["dominant_bands_hz"]) or "none"
    print(f"{args.film}: coupling {out['coupling_db']:.1f} dB at "
          f"{out['coupling_phase_deg']:.1f} deg; k31 = {100 * out['k31']:.2f} %; structural "
          f"signal dominates in {bands} Hz; noise floor "
          f"{20 * math.log10(out['noise_floor_median_v']):.1f} dB re 1 V")


def cmd_k31(args: argparse.Namespace) -> None:
    from pipeline.io import read_frf
    from pipeline.sensor import load_params

    rec = _recording(args)
    params_path = _params_path(args, rec)
    params = load_params(params_path)
    frf = stages.as_ratio(read_frf(args.input, args.dataset))  # Va/Vf: a voltage ratio
    drive_file, drive_dataset = args.drive, args.drive_dataset
    if drive_file is None and rec is not None:
        from pipeline.campaign import partner_of

        partner = partner_of(_experiment(args, rec), rec)
        if partner is not None:
            drive_file, drive_dataset = str(partner.path), partner.dataset
    drive = read_frf(drive_file, drive_dataset) if drive_file is not None else None
    out = stages.k31(frf, params, file=args.input, params_path=params_path,
                     band_hz=_pair(args.band) or (rec.band_hz if rec else None),
                     coherence_min=args.coherence_min, phase_tol_deg=args.phase_tol_deg,
                     drive=drive, drive_file=drive_file, recording=rec)
    _plot(args, frf, out, params)
    if args.json or args.output:
        _emit(out, args.output)
        return
    lo, hi = out["k31_ci95"]
    print(f"{args.input}: k31 = {100 * out['k31']:.2f} % (95 % CI {100 * lo:.2f} .. "
          f"{100 * hi:.2f} %) from {out['n_bins']} bins; {out['offset_db']:+.2f} dB from "
          f"the nominal {100 * params['k31_nominal']:.0f} %; polarity {out['polarity']}")
    print(f"  film channel noise: {out['input_noise']}")
    for note in out["notes"]:
        print(f"  {note}")


def cmd_reduce(args: argparse.Namespace) -> int:
    from pipeline.campaign import reduce_campaign

    summary, status = reduce_campaign(args.campaign, build=args.build, reports=args.reports,
                                      jobs=args.jobs, scheduler=args.scheduler)
    for line in summary.refused:
        print(f"error: {line}", file=sys.stderr)
    print(summary.line())
    return status


def cmd_report(args: argparse.Namespace) -> None:
    from pipeline import manifest, report

    report.build(manifest.load(args.manifest), Path(args.build), Path(args.reports))


def _parser() -> argparse.ArgumentParser:
    from pipeline.campaign import TABLE_FILES

    from pipeline import __version__

    p = argparse.ArgumentParser(prog="pipeline", description=(
        "Data reduction for vibration-control experiments on smart structures. "
        "Each subcommand is one stage; `pipeline STAGE --help` says what it reads and writes."))
    p.add_argument("--version", action="version", version=f"pipeline {__version__}")
    sub = p.add_subparsers(dest="stage", required=True, metavar="STAGE")

    s = sub.add_parser("ingest", help="read a recording (UFF 58/58b or CSV), check it, write "
                       "canonical SI CSV", description="Read one dataset of a recording, check "
                       "it, and write it as canonical CSV in SI units (readable by every stage).")
    s.add_argument("input", help="recording: .uff/.unv (UFF 58/58b) or .csv")
    s.add_argument("output", help="canonical CSV to write")
    s.add_argument("--kind", choices=("frf", "time"), default="frf", help="record kind")
    s.add_argument("--dataset", type=int, help="dataset position in the file, from 1")
    s.set_defaults(func=cmd_ingest)

    def add_form_arg(s):
        s.add_argument("--form", choices=("receptance", "mobility", "accelerance", "ratio"),
                       help="what the FRF relates, for a file that states no units (values are "
                       "then taken as SI); refused where the file states another form")

    def add_plot_arg(s):
        s.add_argument("--plot", metavar="OUT", help="also draw the result's figure here "
                       "(.png, .svg or .pdf), as the report draws it")

    def add_manifest_args(s):
        s.add_argument("--manifest", help="campaign manifest (raw/experiments.toml); with "
                       "--recording it supplies band, method and dataset")
        s.add_argument("--recording", help="recording key <experiment>/<condition>.<role>")
        s.add_argument("--dataset", type=int, help="dataset position in the file, from 1")
        s.add_argument("--json", action="store_true", help="print one JSON object")
        s.add_argument("-o", "--output", help="write the JSON here (atomically) instead")

    s = sub.add_parser("damping", help="damping ratios from an FRF or a free decay",
                       description="Damping ratios. real-part: Eq. (5-1) of the thesis from the "
                       "two extrema of Re H in the band (bootstrap 95 %% interval). fit: modes "
                       "with modal constants and residuals fitted to the complex FRF (--modes N). "
                       "log-decrement: a free-decay time record (Kalman/RTS-smoothed peaks), with "
                       "a decaying-sinusoid fit and the Hilbert envelope as cross-checks.")
    s.add_argument("input", help="FRF (or, for log-decrement, time record): .uff/.unv or .csv")
    s.add_argument("--method", choices=DAMPING_METHODS, help="estimator (default real-part)")
    s.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"),
                   help="analysis band, Hz (optional for log-decrement)")
    s.add_argument("--modes", type=int, help="modes in the band, for fit (default 1)")
    s.add_argument("--n-boot", type=int, default=stages.N_BOOT,
                   help="bootstrap replicates (%(default)s)")
    s.add_argument("--seed", type=int, default=stages.SEED,
                   help="bootstrap seed (%(default)s)")
    add_form_arg(s)
    add_manifest_args(s)
    add_plot_arg(s)
    s.set_defaults(func=cmd_damping)

    s = sub.add_parser("voltage", help="peak-to-peak amplitude of a swept-sine time record",
                       description="Peak-to-peak value of a swept sine (the actuator voltage of "
                       "Table 5-1) from the Hilbert envelope in the sweep band.")
    s.add_argument("input", help="time record: .uff/.unv or .csv")
    s.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), help="sweep band, Hz")
    add_manifest_args(s)
    s.set_defaults(func=cmd_voltage)

    s = sub.add_parser("compare", help="every applicable damping estimate of a recording",
                       description="Every damping estimate that applies to one recording of a "
                       "manifest (FRF: fit, real-part, half-power per fitted mode; decay: log "
                       "decrement, sine fit, Hilbert envelope), flagged where the intervals "
                       "disagree with the reference (the fit or the decrement). A single file "
                       "needs no manifest: give the band (and the mode count) for an FRF.")
    s.add_argument("input", help="the recording: an FRF or a free decay (.uff, .csv, .lvm, ...)")
    s.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), help="band, Hz (an "
                   "FRF's modes; a decay's band-pass, default around its dominant frequency)")
    s.add_argument("--modes", type=int, help="modes the fit gives the band (default 1)")
    s.add_argument("--kind", choices=("frf", "time"), help="what to read from a file that holds "
                   "both")
    add_form_arg(s)
    add_manifest_args(s)
    add_plot_arg(s)
    s.set_defaults(func=cmd_compare)

    s = sub.add_parser("modal", help="modal analysis of an FRF set: global poles, shapes, MAC",
                       description="Every FRF of the given files as one set: poles over LSCF "
                       "model orders (the stabilization diagram), chosen automatically (or "
                       "--modes N), refined by a maximum-likelihood fit shared by every FRF; per "
                       "mode fn, zeta and the shape with 95 %% intervals, MPC, MPD, and the "
                       "AutoMAC of the shapes.")
    s.add_argument("inputs", nargs="+", help="files holding the FRFs (.uff, .csv, ...)")
    s.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), help="band, Hz")
    s.add_argument("--modes", type=int, help="the number of modes (default: chosen from the "
                   "stabilization diagram)")
    s.add_argument("--max-order", type=int, help="highest LSCF model order (default 40)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("-o", "--output", help="write the JSON here (atomically) instead")
    s.add_argument("--uff", metavar="OUT.uff", help="also write the mode shapes (UFF 55) and the "
                   "synthesized FRFs (UFF 58), readable by other modal tools")
    add_plot_arg(s)
    s.set_defaults(func=cmd_modal)

    s = sub.add_parser("fe", help="normal modes of a NASTRAN bulk-data deck (planar frames)",
                       description="Normal modes of a planar frame model given as a NASTRAN "
                       "bulk-data deck (GRID, CBAR, PBAR, MAT1, CONM2, CORD2R, RBAR, SPC1, EIGR, "
                       "BAROR, PARAM; small, large and free field).")
    s.add_argument("input", help="bulk-data deck (.bdf, .dat, .nas)")
    s.add_argument("--modes", type=int, help="number of modes (default: the EIGR's ND, or 10)")
    s.add_argument("--mass", choices=("lumped", "consistent"),
                   help="mass matrix (default lumped, NASTRAN's default; consistent with "
                   "PARAM COUPMASS)")
    s.add_argument("--shapes", help="also write the mode shapes (CSV) here")
    add_manifest_args(s)
    s.set_defaults(func=cmd_fe)

    s = sub.add_parser("manifest", help="check a manifest and list what reducing it does",
                       description="Check a campaign manifest (every file it names exists inside "
                       "the campaign folder) and list each recording's reduction and outputs and "
                       "the tables it feeds; `pipeline reduce` runs them.")
    s.add_argument("manifest", help="campaign manifest (experiments.toml)")
    s.add_argument("--build", default="build/CAMPAIGN", help="build folder the outputs are "
                   "listed in (%(default)s)")
    s.set_defaults(func=cmd_manifest)

    s = sub.add_parser("tables", help="emit a thesis table from stage results",
                       description="Assemble a table in the thesis layout from the JSON results "
                       "of the stages: OUTBASE.csv (long form), OUTBASE.md and OUTBASE.tex.")
    s.add_argument("table", choices=tuple(TABLE_FILES), help="which table")
    s.add_argument("manifest", help="campaign manifest")
    s.add_argument("results", nargs="*", help="stage results (JSON) of the table's recordings")
    s.add_argument("output", help="output base path, e.g. reports/tables/table_5_1")
    s.set_defaults(func=cmd_tables)

    s = sub.add_parser("k31", help="fit the PVF2 coupling factor to a Va/Vf ratio FRF",
                       description="Fit k31 to a measured accelerometer / film-sensor ratio by "
                       "weighted least squares on log-magnitude against Eq. (4-3) (uniform film) "
                       "or Eq. (4-6) (linearly varying film), over the bins whose coherence and "
                       "phase can be trusted.")
    s.add_argument("input", help="ratio FRF (Va/Vf): .uff/.unv or .csv")
    s.add_argument("--params", help="sensor parameter file (TOML, SI): sensor, E_b, E_f, h_b, "
                   "h_f, b_0, L, C_f, R_b, G_a, g31, k31_nominal")
    s.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), help="fit band, Hz")
    s.add_argument("--coherence-min", type=float, default=stages.K31_COHERENCE_MIN,
                   help="coherence threshold (%(default)s)")
    s.add_argument("--phase-tol-deg", type=float, default=stages.K31_PHASE_TOL_DEG,
                   help="largest phase difference from the model, deg (%(default)s)")
    s.add_argument("--drive", help="accelerometer over drive, Va/V, from the same averages (with "
                   "coherence): separates the film channel's noise from the accelerometer's "
                   "(default: the manifest recording's accelerometer partner; without one the "
                   "interval spans H1 and H2)")
    s.add_argument("--drive-dataset", type=int, help="dataset of DRIVE, from 1")
    add_manifest_args(s)
    add_plot_arg(s)
    s.set_defaults(func=cmd_k31)

    s = sub.add_parser("modes", help="modal frequencies found from an FRF (peaks, then fits)",
                       description="Find the resonances of an FRF: local maxima of its magnitude "
                       "PROMINENCE dB above their surroundings (on lines with enough coherence), "
                       "each refined by a single-mode transfer-function fit with a 95 % interval.")
    s.add_argument("input", help="FRF: .uff/.unv or .csv")
    s.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), help="band, Hz")
    s.add_argument("--prominence-db", type=float, default=stages.PROMINENCE_DB,
                   help="least prominence, dB (%(default)s)")
    s.add_argument("--coherence-min", type=float, default=stages.MODES_COHERENCE_MIN,
                   help="coherence threshold (%(default)s)")
    add_form_arg(s)
    add_manifest_args(s)
    add_plot_arg(s)
    s.set_defaults(func=cmd_modes)

    s = sub.add_parser("coupling", help="radiative actuator-to-sensor coupling (Section 4.3)",
                       description="Separate the structural and the radiatively coupled parts of "
                       "a film sensor's FRF against the actuator voltage, using the "
                       "accelerometer's FRF and the sensor model of Eq. (4-3)/(4-6).")
    s.add_argument("film", help="film sensor over actuator voltage, Vf/V (FRF with coherence)")
    s.add_argument("accel", help="accelerometer over actuator voltage, Va/V")
    s.add_argument("--film-dataset", type=int, help="dataset of FILM, from 1")
    s.add_argument("--accel-dataset", type=int, help="dataset of ACCEL, from 1")
    s.add_argument("--params", help="sensor parameter file (TOML, SI), as for `pipeline k31`")
    s.add_argument("--drive-v", type=float, help="actuator drive, V RMS (else the manifest's "
                   "drive_v_rms)")
    s.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), help="band, Hz")
    s.add_argument("--manifest", help="campaign manifest (with --recording)")
    s.add_argument("--recording", help="the film recording's key in the manifest")
    s.add_argument("-o", "--output", help="JSON to write (default: a summary line on stdout)")
    s.add_argument("--json", action="store_true", help="print JSON on stdout")
    s.set_defaults(func=cmd_coupling)

    s = sub.add_parser("simulate", help="the closed-loop simulation of Section 6.2",
                       description="Closed-loop poles of the FE modes under the three component "
                       "controllers (Eqs. 6-1 to 6-11): at the printed gains, at the gain that "
                       "matches the measured damping of mode 2, over a gain sweep; and the film "
                       "sensors' responses to a disturbance torque at point 3.")
    s.add_argument("manifest", help="campaign manifest")
    s.add_argument("recording", help="the simulation's deck recording key")
    s.add_argument("results", nargs="+", help="the Table 5-3 stage results (measured damping)")
    s.add_argument("output", help="JSON to write")
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("reduce", help="reduce a whole campaign: every recording that is missing "
                       "or out of date, then the tables and the report",
                       description="Reduce the campaign folder CAMPAIGN (its experiments.toml): "
                       "every recording whose result is missing or out of date (its file, its "
                       "manifest entry or the reduction's code changed) on a pool of worker "
                       "processes, or on a Dask cluster with --scheduler; then the tables and the "
                       "report. Refused recordings are listed (exit status 2); the rest is "
                       "reduced all the same.")
    s.add_argument("campaign", help="campaign folder (holds experiments.toml), e.g. raw")
    s.add_argument("--build", help="build folder (default build/<campaign folder name>)")
    s.add_argument("--reports", help="tables and report folder (default <build>/reports)")
    s.add_argument("--jobs", type=int, help="local worker processes (default: the CPUs; 1 "
                   "reduces in this process)")
    s.add_argument("--scheduler", metavar="ADDRESS", help="Dask distributed scheduler to reduce "
                   "on, e.g. tcp://host:8786 (its workers must see CAMPAIGN at the same path)")
    s.set_defaults(func=cmd_reduce)

    s = sub.add_parser("report", help="the report: every table and figure, with provenance",
                       description="Assemble REPORTS/report.md and a self-contained "
                       "REPORTS/report.html (figures in REPORTS/figures/) from the tables in "
                       "REPORTS/tables and the stage results in BUILD.")
    s.add_argument("manifest", help="campaign manifest")
    s.add_argument("build", help="the build folder of the campaign (stage results)")
    s.add_argument("reports", help="the reports folder (tables in, report out)")
    s.set_defaults(func=cmd_report)

    return p


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        status = args.func(args)
    except InputError as err:
        manifest, key = getattr(args, "manifest", None), getattr(args, "recording", None)
        # a campaign's stage reads an intermediate file: name the manifest entry instead
        own = (getattr(args, "input", None), getattr(args, "film", None))
        print(f"error: {located(err, manifest if isinstance(manifest, str) else None, key, own)}",
              file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("error: interrupted; every output written so far is whole, and a rerun resumes",
              file=sys.stderr)
        return 130
    except OSError as err:
        where = f"{err.filename}: " if err.filename else ""
        print(f"error: {where}{err.strerror or err}", file=sys.stderr)
        return EXIT_INPUT
    return status or 0
