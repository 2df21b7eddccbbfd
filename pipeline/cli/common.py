"""What the command line's stages share: emitting JSON, drawing ``--plot`` figures, interval
text, and finding a manifest's recording."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pipeline import stages
from pipeline.errors import InputError

DAMPING_METHODS = ("real-part", "fit", "half-power", "log-decrement", "sine-fit")
#: The methods that read a time record (a free decay), not an FRF.
DECAY_METHODS = ("log-decrement", "sine-fit")


def emit(obj: dict, out: str | None) -> None:
    """Write a stage's JSON object to `out`, or to standard output.

    Parameters
    ----------
    obj : dict
        The stage's JSON object.
    out : str or None
        The ``-o`` file (written atomically), None for standard output.
    """
    from pipeline.io.atomic import write_text

    text = stages.json_text(obj)
    if out:
        write_text(out, text)
    else:
        sys.stdout.write(text)


def draw(path: str, function: str, *args, **kwargs) -> None:
    """Draw :mod:`pipeline.plots` `function` in the report's style and save it to `path`.

    Parameters
    ----------
    path : str
        The figure file (its suffix picks the format; written atomically).
    function : str
        The name of a function of :mod:`pipeline.plots`.
    *args, **kwargs
        Its arguments.
    """
    from pipeline import plots

    with plots.style():
        fig = getattr(plots, function)(*args, **kwargs)
    plots.save(fig, path)


def animation(path: str | None, out: dict, named: str) -> bytes | None:
    """The SVG of the result's modes moving on its geometry for ``--animate`` (None where not
    asked), made before any output is written.

    Parameters
    ----------
    path : str or None
        The ``--animate`` file.
    out : dict
        The stage's JSON object (``geometry``, ``modes``).
    named : str
        The input files, for the error.

    Returns
    -------
    bytes or None
        The SVG.

    Raises
    ------
    InputError
        A file that is not .svg, or a result without a geometry or modes.
    """
    from pipeline import plots

    if path is None:
        return None
    if Path(path).suffix.lower() != ".svg":
        raise InputError(f"--animate writes an animated SVG: {path} must end in .svg")
    if out.get("geometry") is None:
        raise InputError("--animate needs the test's geometry (nodes and trace lines: UFF "
                         "15/2411 and 82 beside the data), and the files hold none", named)
    return plots.animated_shapes(out["geometry"], out["modes"],
                                 title=f"{len(out['modes'])} mode(s), moving")


def plot_stage(args: argparse.Namespace, record, out: dict, params: dict | None = None) -> None:
    """Draw the stage's figure into ``--plot`` where it was given (the report's figure).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``args.plot``).
    record : FRFRecord or TimeRecord
        The recording reduced.
    out : dict
        The stage's JSON object.
    params : dict, optional
        The sensor's parameters (k31, coupling).
    """
    if getattr(args, "plot", None):
        draw(args.plot, "stage_figure", record, out, params=params, title=str(args.input))


def ci_text(ci) -> str:
    """A zeta interval as the text summaries print it, or that the estimate gives none.

    Parameters
    ----------
    ci : (float, float) or None
        The 95 % interval.

    Returns
    -------
    str
        ``"95 % CI lo .. hi"`` or ``"no interval"``.
    """
    return "no interval" if ci is None else "95 % CI {:.6f} .. {:.6f}".format(*ci)


def pair(values: list[float] | None) -> tuple[float, float] | None:
    """Two numbers of the command line as a tuple.

    Parameters
    ----------
    values : list of float or None
        ``--band LO HI`` as argparse gives it.

    Returns
    -------
    (float, float) or None
        The pair.
    """
    return None if values is None else (float(values[0]), float(values[1]))


def recording_of(args: argparse.Namespace):
    """The manifest recording that ``--manifest`` and ``--recording`` name.

    Only the recording's experiment is read (a stage per recording must not read the whole
    campaign).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    Recording or None
        The recording, None where either option is missing.

    Raises
    ------
    InputError
        A bad manifest or an unknown recording.
    """
    from pipeline import manifest

    if args.manifest is None or args.recording is None:
        return None
    # only the recording's experiment: a stage per recording must not read the whole campaign
    part = manifest.load_experiment(args.manifest, args.recording.split("/")[0])
    found = [r for e in part.experiments for r in e.recordings if r.key == args.recording]
    return found[0] if found else manifest.load(args.manifest).recording(args.recording)


def experiment_of(args: argparse.Namespace, rec):
    """The manifest experiment of a recording.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``args.manifest``).
    rec : Recording
        The recording.

    Returns
    -------
    Experiment
        Its experiment.
    """
    from pipeline import manifest

    return manifest.load_experiment(args.manifest, rec.experiment).experiment(rec.experiment)



def params_file(args: argparse.Namespace, rec):
    """``--params``, or the parameter file of the manifest recording's experiment.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    rec : Recording or None
        The manifest recording.

    Returns
    -------
    str or Path or None
        The sensor parameter file.
    """
    if args.params is not None:
        return args.params
    found = stages.params_file(experiment_of(args, rec)) if rec is not None else None
    if found is None:
        raise InputError("give --params PARAMS.toml (or a manifest recording whose experiment "
                         "names a parameter file)")
    return found


