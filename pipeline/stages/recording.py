"""A campaign recording reduced by its manifest method, as the campaign engine's workers do:
the raw file read and ingested, the stage its method names, the outputs' texts. The engine
(:mod:`pipeline.campaign`) decides what to reduce and puts the texts in place."""

from __future__ import annotations

from pipeline import stages
from pipeline.errors import InputError
from pipeline.io import read_canonical, read_record
from pipeline.manifest import Experiment, Recording


def partner_of(experiment: Experiment, rec: Recording) -> Recording | None:
    """The accelerometer recording a coupling or k31 recording is reduced with: its FRF against
    the drive, from the same measurement.

    Parameters
    ----------
    experiment : Experiment
        The recording's experiment.
    rec : Recording
        A coupling or k31 recording.

    Returns
    -------
    Recording or None
        The accelerometer recording, None where the experiment has none.
    """
    for r in experiment.recordings:
        if r.condition == rec.condition and r.role == "accelerometer" and r.kind == "frf":
            return r
    return None


def _ingest(rec: Recording, csv_path: str):
    """Ingest `rec`'s raw file: the canonical CSV text, and the record read back from it. A
    ``time-frf`` recording's FRF is estimated from its time records first (as ``pipeline frf``
    does, its settings kept in the CSV)."""
    from pipeline.io import csv as csv_format

    if rec.kind == "time-frf":
        record = _estimated_frf(rec)
    else:
        record = read_record(rec.path, rec.kind, rec.dataset)
        if rec.kind == "frf":  # the manifest's form: the ingested CSV (and its figure) state it
            record = stages.stated_form(record, None, rec)
    text, numbers = csv_format.canonical(record)
    return text, read_canonical(csv_path, text, "frf" if rec.kind == "time-frf" else rec.kind,
                                numbers)


def _estimated_frf(rec: Recording):
    """The FRF of a ``time-frf`` recording: its output channel over its input channel."""
    from pipeline.spectral import FRFSettings
    from pipeline.stages.spectra import frf

    opts = rec.frf_options()
    _, est = frf([rec.path], input_channel=opts["input"], outputs=[opts["output"]],
                 settings=FRFSettings(**rec.frf_settings()), df_hz=opts.get("df_hz"),
                 segment_s=opts.get("segment_s"))
    return est.frfs[0]


def reduce_recording(rec: Recording, exp: Experiment, out, manifest_path: str,
                     compared: bool = False) -> dict[str, str]:
    """Reduce one recording of a campaign by its manifest method: the texts of its outputs.

    Reads the recording (and its partner and parameter file); writes nothing.

    Parameters
    ----------
    rec : Recording
        The manifest entry.
    exp : Experiment
        Its experiment (with at least the recordings it reads).
    out : callable
        ``out(suffix, key=None)``: the output path of the recording `key` (this one by default).
    manifest_path : str
        The manifest (named where a drive level is read from it).
    compared : bool
        Also reduce it by every method (the damping-methods comparison).

    Returns
    -------
    dict of str to str
        Output path -> text.
    """
    if rec.kind == "deck":
        from pipeline.io import bdf

        result, modes = stages.fe(bdf.read(rec.path), file=rec.path, recording=rec)
        return {out(".json"): stages.json_text(result),
                out(".shapes.csv"): stages.shapes_csv(modes)}
    if rec.kind == "frf-set":
        result, _, _ = stages.modal([rec.path], band_hz=rec.band_hz, n_modes=rec.modes,
                                    recording=rec)
        return {out(".json"): stages.json_text(result)}
    if rec.kind == "ambient":
        result, _ = stages.oma([rec.path], band_hz=rec.band_hz, n_modes=rec.modes,
                               recording=rec)
        return {out(".json"): stages.json_text(result)}
    csv_path = out(".csv")
    text, record = _ingest(rec, csv_path)
    texts = {csv_path: text}
    estimate = None  # the damping estimate, where the recording has one
    if rec.method in ("k31", "coupling"):
        result = _sensor(rec, exp, record, csv_path, out, manifest_path)
    elif rec.method == "modes":
        result = stages.modes(stages.stated_form(record, None, rec), file=csv_path,
                              band_hz=rec.band_hz, recording=rec)
    elif rec.method == "peak-to-peak":
        result = stages.voltage(record, file=csv_path, band_hz=rec.band_hz, recording=rec)
    else:
        if rec.kind in ("frf", "time-frf"):
            record = stages.stated_form(record, None, rec)
        try:
            estimate = stages.estimate(record, file=csv_path, method=rec.method,
                                       band_hz=rec.band_hz, n_modes=rec.modes)
        except InputError:
            if rec.method != "log-decrement":
                raise
            estimate = None  # the stage says why, or gives the decay's zeta by amplitude
        result = stages.damping(record, file=csv_path, method=rec.method, band_hz=rec.band_hz,
                                n_modes=rec.modes, recording=rec, result=estimate,
                                amplitude=rec.amplitude)
    texts[out(".json")] = stages.json_text(result)
    if compared and estimate is not None:  # the recording's own estimate: not redone
        texts[out(".methods.json")] = stages.json_text(
            stages.compare(record, file=csv_path, recording=rec, known=estimate))
    return texts


def _sensor(rec: Recording, exp: Experiment, record, csv_path: str, out,
            manifest_path: str) -> dict:
    """A k31 or coupling recording's result: reduced with its parameter file and its
    accelerometer partner (the drive FRF, which separates the film channel's noise for k31)."""
    from pipeline.sensor import load_params

    params_path = stages.params_file(exp)
    if params_path is None:
        raise InputError(f"recording {rec.key!r} ({rec.method}) needs a parameter file: its "
                         "experiment names none (a recording of kind 'parameters')")
    params = load_params(params_path)
    partner = partner_of(exp, rec)
    if rec.method == "coupling":
        if partner is None:
            raise InputError(f"recording {rec.key!r} (method coupling) needs an FRF recording "
                             f"with role 'accelerometer' under the condition {rec.condition!r}")
        accel_path = out(".csv", partner.key)
        _, accel = _ingest(partner, accel_path)
        return stages.coupling(stages.as_ratio(record), stages.as_ratio(accel), params,
                               film_file=csv_path, accel_file=accel_path, params_path=params_path,
                               drive_v_rms=stages.drive_v_rms(exp, manifest_path),
                               band_hz=rec.band_hz, recording=rec)
    drive = drive_path = None
    if partner is not None:
        drive_path = out(".csv", partner.key)
        _, drive = _ingest(partner, drive_path)
    return stages.k31(stages.as_ratio(record), params, file=csv_path, params_path=params_path,
                      band_hz=rec.band_hz, drive=drive, drive_file=drive_path, recording=rec)
