"""What the command line's stages share: emitting JSON, drawing ``--plot`` figures, interval
text, and finding a manifest's recording."""

from __future__ import annotations

import argparse
import sys

from pipeline import stages
from pipeline.errors import InputError

DAMPING_METHODS = ("real-part", "fit", "log-decrement")


def emit(obj: dict, out: str | None) -> None:
    from pipeline.io.atomic import write_text

    text = stages.json_text(obj)
    if out:
        write_text(out, text)
    else:
        sys.stdout.write(text)


def draw(path: str, function: str, *args, **kwargs) -> None:
    """Draw :mod:`pipeline.plots` `function` in the report's style and save it to `path`."""
    from pipeline import plots

    with plots.style():
        fig = getattr(plots, function)(*args, **kwargs)
    plots.save(fig, path)


def plot_stage(args: argparse.Namespace, record, out: dict, params: dict | None = None) -> None:
    """Draw the stage's figure into ``--plot`` where it was given (the report's figure)."""
    if getattr(args, "plot", None):
        draw(args.plot, "stage_figure", record, out, params=params, title=str(args.input))


def ci_text(ci) -> str:
    """A zeta interval as the text summaries print it, or that the estimate gives none."""
    return "no interval" if ci is None else "95 % CI {:.6f} .. {:.6f}".format(*ci)


def pair(values: list[float] | None) -> tuple[float, float] | None:
    return None if values is None else (float(values[0]), float(values[1]))


def recording_of(args: argparse.Namespace):
    from pipeline import manifest

    if args.manifest is None or args.recording is None:
        return None
    # only the recording's experiment: a stage per recording must not read the whole campaign
    part = manifest.load_experiment(args.manifest, args.recording.split("/")[0])
    found = [r for e in part.experiments for r in e.recordings if r.key == args.recording]
    return found[0] if found else manifest.load(args.manifest).recording(args.recording)


def experiment_of(args: argparse.Namespace, rec):
    from pipeline import manifest

    return manifest.load_experiment(args.manifest, rec.experiment).experiment(rec.experiment)



def params_file(args: argparse.Namespace, rec):
    """--params, or the parameter file of the manifest recording's experiment."""
    if args.params is not None:
        return args.params
    found = stages.params_file(experiment_of(args, rec)) if rec is not None else None
    if found is None:
        raise InputError("give --params PARAMS.toml (or a manifest recording whose experiment "
                         "names a parameter file)")
    return found


