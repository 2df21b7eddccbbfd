"""The command line's parser: one subcommand per stage, each with its help."""

from __future__ import annotations

import argparse

from pipeline import __version__, stages
from pipeline.cli.batch import cmd_manifest, cmd_reduce, cmd_report, cmd_simulate, cmd_tables
from pipeline.cli.common import DAMPING_METHODS
from pipeline.cli.single import (cmd_compare, cmd_coupling, cmd_damping, cmd_fe, cmd_frf,
                                 cmd_ingest, cmd_k31, cmd_modal, cmd_modes, cmd_oma,
                                 cmd_voltage)
from pipeline.io import readable_suffixes


def dataset_arg(text: str) -> int | tuple:
    """``--dataset``: a position from 1, or a list of them (``1,3``) or ``all`` as a tuple.

    Parameters
    ----------
    text : str
        The option's value.

    Returns
    -------
    int or tuple
        The position, or ``(1, 3)`` / ``("all",)``.

    Raises
    ------
    argparse.ArgumentTypeError
        A value that is none of these.
    """
    if text.strip().lower() == "all":
        return ("all",)
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a dataset number, a list of them "
                                         "(1,3) or all") from None
    return values[0] if len(values) == 1 else values


def chain_arg(text: str) -> tuple[int, ...]:
    """``--trace-lines``: one chain of node numbers joined by dashes (``1-2-3``).

    Parameters
    ----------
    text : str
        The chain.

    Returns
    -------
    tuple of int
        Its nodes.

    Raises
    ------
    argparse.ArgumentTypeError
        Fewer than two nodes, or a part that is not a positive node number.
    """
    parts = text.split("-")
    if len(parts) < 2 or not all(p.strip().isdigit() and int(p) > 0 for p in parts):
        raise argparse.ArgumentTypeError(f"{text!r} is not a chain of two or more node numbers "
                                         "joined by dashes (1-2-3)")
    return tuple(int(p) for p in parts)


def _geometry_args(s) -> None:
    """``--geometry FILE`` and ``--trace-lines CHAIN ...``: how the shapes are drawn."""
    s.add_argument("--geometry", metavar="FILE", help="the test's nodes (and lines) from this "
                   "file as well: UFF 15/2411 nodes and 82 trace lines, or a node table (CSV: "
                   "node,x,y,z with a unit in brackets, x [mm])")
    s.add_argument("--trace-lines", nargs="+", type=chain_arg, metavar="CHAIN",
                   help="also draw lines along these chains of nodes (1-2-3 4-5), on the files' "
                   "or --geometry's nodes")


def _form_arg(s) -> None:
    """``--form``, for a file that states no units."""
    s.add_argument("--form", choices=("receptance", "mobility", "accelerance", "ratio"),
                   help="what the FRF relates, for a file that states no units (values are "
                   "then taken as SI); refused where the file states another form")


def _plot_arg(s) -> None:
    """``--plot OUT``: the result's figure."""
    s.add_argument("--plot", metavar="OUT", help="also draw the result's figure here "
                   "(.png, .svg or .pdf), as the report draws it")


def _plot_modes_arg(s) -> None:
    """``--plot-modes OUT``: one figure per mode."""
    s.add_argument("--plot-modes", metavar="OUT", help="also draw each mode apart, OUT_1.svg, "
                   "OUT_2.svg ... (.png, .svg or .pdf): its shape's real and imaginary parts "
                   "on the geometry (or along the points), with intervals, and its "
                   "complexity plot with MPC and MPD")


def _animate_arg(s) -> None:
    """``--animate OUT.svg``: the modes moving on the test's geometry."""
    s.add_argument("--animate", metavar="OUT.svg", help="also write the modes moving on the "
                   "test's geometry (an animated SVG a browser plays; needs nodes: the files' "
                   "or --geometry's)")


def _manifest_args(s) -> None:
    """``--manifest``, ``--recording``, ``--dataset``, ``--json`` and ``-o``."""
    s.add_argument("--manifest", help="campaign manifest (raw/experiments.toml); with "
                   "--recording it supplies band, method and dataset")
    s.add_argument("--recording", help="recording key <experiment>/<condition>.<role>")
    s.add_argument("--dataset", type=dataset_arg, help="dataset position in the file, from "
                   "1 (damping and modes: also a list, 1,3, or all, one result each)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("-o", "--output", help="write the JSON here (atomically) instead")


def parser() -> argparse.ArgumentParser:
    """The command line's argument parser: one subcommand per stage.

    Returns
    -------
    argparse.ArgumentParser
        The parser (``pipeline --help`` lists the stages).
    """
    files = "/".join(readable_suffixes())

    p = argparse.ArgumentParser(prog="pipeline", description=(
        "Data reduction for vibration-control experiments on smart structures. "
        "Each subcommand is one stage; `pipeline STAGE --help` says what it reads and writes."))
    p.add_argument("--version", action="version", version=f"pipeline {__version__}")
    sub = p.add_subparsers(dest="stage", required=True, metavar="STAGE")
    for add in (_ingest, _frf, _damping, _voltage, _compare, _modal, _oma, _fe, _manifest, _tables,
                _k31, _modes, _coupling, _simulate, _reduce, _report):
        add(sub, files)
    return p


def _ingest(sub, files: str) -> None:
    """The ``ingest`` subcommand."""
    s = sub.add_parser("ingest", help="read a recording (UFF 58/58b or CSV), check it, write "
                       "canonical SI CSV", description="Read one dataset of a recording, check "
                       "it, and write it as canonical CSV in SI units (readable by every stage).")
    s.add_argument("input", help=f"recording: {files}")
    s.add_argument("output", help="canonical CSV to write")
    s.add_argument("--kind", choices=("frf", "time"), help="record kind (default: what the "
                   "file holds, where it holds one kind)")
    s.add_argument("--dataset", type=int, help="dataset position in the file, from 1")
    s.set_defaults(func=cmd_ingest)


def _damping(sub, files: str) -> None:
    """The ``damping`` subcommand."""
    s = sub.add_parser("damping", help="damping ratios from an FRF or a free decay",
                       description="Damping ratios. real-part: Eq. (5-1) of the thesis from the "
                       "two extrema of Re H in the band (bootstrap 95 % interval). fit: modes "
                       "with modal constants and residuals fitted to the complex FRF (--modes N). "
                       "half-power: the half-power bandwidth of |H|. log-decrement: a free-decay "
                       "time record (Kalman/RTS-smoothed peaks), with a decaying-sinusoid fit and "
                       "the Hilbert envelope as cross-checks. sine-fit: the maximum-likelihood "
                       "decaying sinusoid of a free decay, from its onset found automatically.")
    s.add_argument("input", help="FRF (or, for log-decrement or sine-fit, time record): "
                   f"{files}")
    s.add_argument("--method", choices=DAMPING_METHODS, help="estimator (default real-part; "
                   "log-decrement for a file of time records)")
    s.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"),
                   help="analysis band, Hz (optional for log-decrement)")
    s.add_argument("--modes", type=int, help="modes in the band, for fit (default 1)")
    s.add_argument("--amplitude", action="store_true", help="log-decrement: also zeta over "
                   "bins of the decay's amplitude, with 95 %% intervals and its trend (given "
                   "anyway where the decrement sees more than one decaying component)")
    s.add_argument("--n-boot", type=int, default=stages.N_BOOT,
                   help="bootstrap replicates (%(default)s)")
    s.add_argument("--seed", type=int, default=stages.SEED,
                   help="bootstrap seed (%(default)s)")
    _form_arg(s)
    _manifest_args(s)
    _plot_arg(s)
    s.set_defaults(func=cmd_damping)


def _voltage(sub, files: str) -> None:
    """The ``voltage`` subcommand."""
    s = sub.add_parser("voltage", help="peak-to-peak amplitude of a swept-sine time record",
                       description="Peak-to-peak value of a swept sine (the actuator voltage of "
                       "Table 5-1) from the Hilbert envelope in the sweep band.")
    s.add_argument("input", help=f"time record: {files}")
    s.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), help="sweep band, Hz")
    _manifest_args(s)
    s.set_defaults(func=cmd_voltage)


def _compare(sub, files: str) -> None:
    """The ``compare`` subcommand."""
    s = sub.add_parser("compare", help="every applicable damping estimate of a recording",
                       description="Every damping estimate that applies to one recording of a "
                       "manifest (FRF: fit, real-part, half-power per fitted mode; decay: log "
                       "decrement, sine fit, Hilbert envelope), flagged where the intervals "
                       "disagree with the reference (the fit or the decrement). A single file "
                       "needs no manifest: give the band (and the mode count) for an FRF.")
    s.add_argument("input", help=f"the recording, an FRF or a free decay: {files}")
    s.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), help="band, Hz (an "
                   "FRF's modes; a decay's band-pass, default around its dominant frequency)")
    s.add_argument("--modes", type=int, help="modes the fit gives the band (default 1)")
    s.add_argument("--kind", choices=("frf", "time"), help="what to read from a file that holds "
                   "both")
    _form_arg(s)
    _manifest_args(s)
    _plot_arg(s)
    s.set_defaults(func=cmd_compare)


def _modal(sub, files: str) -> None:
    """The ``modal`` subcommand."""
    s = sub.add_parser("modal", help="modal analysis of an FRF set: global poles, shapes, MAC",
                       description="Every FRF of the given files as one set: poles over LSCF "
                       "model orders (the stabilization diagram), chosen automatically (or "
                       "--modes N), refined by a maximum-likelihood fit shared by every FRF; per "
                       "mode fn, zeta and the shape with 95 % intervals, MPC, MPD, and the "
                       "AutoMAC of the shapes.")
    s.add_argument("inputs", nargs="+", help=f"files holding the FRFs: {files}")
    s.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), help="band, Hz")
    s.add_argument("--modes", type=int, help="the number of modes (default: chosen from the "
                   "stabilization diagram)")
    s.add_argument("--max-order", "--orders", type=int, dest="max_order",
                   help="highest LSCF model order (default 40)")
    _picks_args(s, " (the likelihood-ratio test adds none there either)")
    s.add_argument("--against", metavar="OTHER.json", help="also the cross-MAC of the shapes "
                   "against another analysis's (its modal --json) over the points both hold")
    _geometry_args(s)
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("-o", "--output", help="write the JSON here (atomically) instead")
    s.add_argument("--uff", metavar="OUT.uff", help="also write the mode shapes (UFF 55) and the "
                   "synthesized FRFs (UFF 58), readable by other modal tools")
    _plot_arg(s)
    s.add_argument("--plot-synthesized", metavar="OUT", help="also draw every FRF of the set "
                   "over its synthesized FRF, with their difference and the lines' noise "
                   "(.png, .svg or .pdf)")
    _plot_modes_arg(s)
    _animate_arg(s)
    s.set_defaults(func=cmd_modal)


def _picks_args(s, drop_note: str = "") -> None:
    """``--keep``, ``--drop`` and ``--pick-tolerance``: the analyst's choice of columns."""
    s.add_argument("--keep", nargs="+", type=float, metavar="FN", default=(),
                   help="also keep the diagram's column near each FN Hz as a mode (a cluster "
                   "the automatic choice left out, or poles stable in frequency at least)")
    s.add_argument("--drop", nargs="+", type=float, metavar="FN", default=(),
                   help="leave out the column near each FN Hz" + drop_note)
    s.add_argument("--pick-tolerance", type=float, metavar="REL",
                   help="how near a --keep or --drop frequency a column must lie, as a share "
                   "of the frequency (default 0.01)")


def _oma(sub, files: str) -> None:
    """The ``oma`` subcommand."""
    s = sub.add_parser("oma", help="output-only modal analysis of ambient response records",
                       description="The simultaneous response time records of the given files "
                       "(no force measured) analysed by covariance-driven stochastic subspace "
                       "identification over model orders (the stabilization diagram), the modes "
                       "chosen automatically (or --modes N); per mode fn, zeta and the shape with "
                       "95 % intervals from the estimate's first-order covariance over the "
                       "record's blocks, MPC, MPD, and the AutoMAC of the shapes.")
    s.add_argument("inputs", nargs="+", help="files holding the response time records (UFF 58 "
                   "time datasets, CSV with a time column, .mat, .lvm)")
    s.add_argument("--channels", nargs="+", metavar="CH", help="the response channels, by name, "
                   "dataset number (FILE:K among several files) or node and direction (12:+Z); "
                   "default: every time record of the files")
    s.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), help="band, Hz (the "
                   "records are decimated to about 4 x HI)")
    s.add_argument("--method", choices=("ssi-cov", "fdd"), default="ssi-cov",
                   help="covariance-driven SSI (default), or enhanced frequency domain "
                   "decomposition: the peaks of the spectral density matrix's first singular "
                   "value, zeta from each one's bell, intervals by the jackknife over --blocks")
    s.add_argument("--modes", type=int, help="the number of modes (default: chosen from the "
                   "stabilization diagram)")
    s.add_argument("--max-order", "--orders", type=int, dest="max_order",
                   help="highest SSI model order (default 80)")
    s.add_argument("--block-rows", type=int, help="block rows of the Hankel matrix of the "
                   "output correlations (default: enough for the order and for lags over half "
                   "a period of the band's lowest frequency)")
    s.add_argument("--blocks", type=int, help="blocks the record is cut into for the "
                   "intervals (default 20, fewer where a block would hold fewer than 10 decay "
                   "times of a mode)")
    _picks_args(s)
    _geometry_args(s)
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("-o", "--output", help="write the JSON here (atomically) instead")
    s.add_argument("--uff", metavar="OUT.uff", help="also write the mode shapes (UFF 55), with "
                   "the geometry where the files have one")
    _plot_arg(s)
    _plot_modes_arg(s)
    _animate_arg(s)
    s.set_defaults(func=cmd_oma)


def _fe(sub, files: str) -> None:
    """The ``fe`` subcommand."""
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
    _manifest_args(s)
    s.set_defaults(func=cmd_fe)


def _manifest(sub, files: str) -> None:
    """The ``manifest`` subcommand."""
    s = sub.add_parser("manifest", help="check a manifest and list what reducing it does",
                       description="Check a campaign manifest (every file it names exists inside "
                       "the campaign folder) and list each recording's reduction and outputs and "
                       "the tables it feeds; `pipeline reduce` runs them.")
    s.add_argument("manifest", help="campaign manifest (experiments.toml)")
    s.add_argument("--build", default="build/CAMPAIGN", help="build folder the outputs are "
                   "listed in (%(default)s)")
    s.set_defaults(func=cmd_manifest)


def _tables(sub, files: str) -> None:
    """The ``tables`` subcommand."""
    from pipeline.campaign import TABLE_FILES

    s = sub.add_parser("tables", help="emit a thesis table from stage results",
                       description="Assemble a table in the thesis layout from the JSON results "
                       "of the stages: OUTBASE.csv (long form), OUTBASE.md and OUTBASE.tex.")
    s.add_argument("table", choices=tuple(TABLE_FILES), help="which table")
    s.add_argument("manifest", help="campaign manifest")
    s.add_argument("results", nargs="*", help="stage results (JSON) of the table's recordings")
    s.add_argument("output", help="output base path, e.g. reports/tables/table_5_1")
    s.set_defaults(func=cmd_tables)


def _k31(sub, files: str) -> None:
    """The ``k31`` subcommand."""
    s = sub.add_parser("k31", help="fit the PVF2 coupling factor to a Va/Vf ratio FRF",
                       description="Fit k31 to a measured accelerometer / film-sensor ratio by "
                       "weighted least squares on log-magnitude against Eq. (4-3) (uniform film) "
                       "or Eq. (4-6) (linearly varying film), over the bins whose coherence and "
                       "phase can be trusted.")
    s.add_argument("input", help=f"ratio FRF (Va/Vf): {files}")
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
    _manifest_args(s)
    _plot_arg(s)
    s.set_defaults(func=cmd_k31)


def _modes(sub, files: str) -> None:
    """The ``modes`` subcommand."""
    s = sub.add_parser("modes", help="modal frequencies found from an FRF (peaks, then fits)",
                       description="Find the resonances of an FRF: local maxima of its magnitude "
                       "PROMINENCE dB above their surroundings (on lines with enough coherence), "
                       "each refined by a single-mode transfer-function fit with a 95 % interval.")
    s.add_argument("input", help=f"FRF: {files}")
    s.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), help="band, Hz")
    s.add_argument("--prominence-db", type=float, default=stages.PROMINENCE_DB,
                   help="least prominence, dB (%(default)s)")
    s.add_argument("--coherence-min", type=float, default=stages.MODES_COHERENCE_MIN,
                   help="coherence threshold (%(default)s)")
    _form_arg(s)
    _manifest_args(s)
    _plot_arg(s)
    s.set_defaults(func=cmd_modes)


def _coupling(sub, files: str) -> None:
    """The ``coupling`` subcommand."""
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


def _simulate(sub, files: str) -> None:
    """The ``simulate`` subcommand."""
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


def _reduce(sub, files: str) -> None:
    """The ``reduce`` subcommand."""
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


def _report(sub, files: str) -> None:
    """The ``report`` subcommand."""
    s = sub.add_parser("report", help="the report: every table and figure, with provenance",
                       description="Assemble REPORTS/report.md and a self-contained "
                       "REPORTS/report.html (figures in REPORTS/figures/) from the tables in "
                       "REPORTS/tables and the stage results in BUILD.")
    s.add_argument("manifest", help="campaign manifest")
    s.add_argument("build", help="the build folder of the campaign (stage results)")
    s.add_argument("reports", help="the reports folder (tables in, report out)")
    s.set_defaults(func=cmd_report)


def _frf(sub, files: str) -> None:
    """The ``frf`` subcommand: FRFs with coherence from force and response time records."""
    s = sub.add_parser("frf", help="FRFs with coherence from force and response time records",
                       description="Estimate FRFs and their coherence from multi-channel time "
                       "records (UFF 58 time datasets, CSV with a time column, .mat, .lvm): H1, "
                       "H2 or Hv from windowed, overlapped and averaged segments (the numbers of "
                       "scipy.signal.csd and welch for the same settings), one segment per hit "
                       "with --impact, or the local polynomial method (--estimator lpm) on the "
                       "whole record. Writes UFF 58 FRFs and coherences with the settings in "
                       "their ID lines, where the pipeline's readers get them back.")
    s.add_argument("inputs", nargs="+", metavar="TIME_FILE", help="time-record files")
    s.add_argument("--input", required=True, metavar="CH", help="the input (force or drive) "
                   "channel: its name, its dataset number (FILE:K among several files) or its "
                   "node and direction (12:+Z)")
    s.add_argument("--output", nargs="+", metavar="CH", help="the response channels (default: "
                   "every other channel)")
    s.add_argument("--estimator", choices=("h1", "h2", "hv", "lpm"), default="h1",
                   help="estimator (%(default)s)")
    s.add_argument("--window", choices=("hann", "flattop", "rect", "force-exponential"),
                   help="window (default hann; force-exponential with --impact)")
    size = s.add_mutually_exclusive_group()
    size.add_argument("--df", type=float, metavar="HZ", help="line spacing, Hz (the segment is "
                      "the nearest whole number of samples)")
    size.add_argument("--segment", type=float, metavar="S", help="segment length, s")
    s.add_argument("--overlap", type=float, default=0.5, help="overlap of segments, a fraction "
                   "(%(default)s)")
    s.add_argument("--impact", action="store_true", help="impact test: one segment per hit of "
                   "the hammer; double hits and clipped channels are left out, by name")
    s.add_argument("--trigger", type=float, default=0.1, help="impact trigger level, a fraction "
                   "of the largest force (%(default)s)")
    s.add_argument("--pretrigger", type=float, metavar="S", help="impact pre-trigger, s "
                   "(default 1 %% of the segment)")
    s.add_argument("--exp-tau", type=float, metavar="S", help="exponential window's time "
                   "constant, s (default a quarter of the segment); its damping is removed "
                   "downstream")
    s.add_argument("-o", "--uff", required=True, metavar="OUT.uff", help="UFF file to write "
                   "(FRFs and coherences, dataset 58)")
    s.add_argument("--json", action="store_true", help="print the estimation's settings and "
                   "hits as one JSON object")
    s.set_defaults(func=cmd_frf)
