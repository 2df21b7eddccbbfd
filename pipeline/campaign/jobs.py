"""The unit of work of the campaign engine: a recording's :class:`Job`, what a worker computes
for it (:func:`reduce_job`) and returns (:class:`Outcome`), and how the engine puts it in place
(:func:`land`)."""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field

from pipeline.errors import InputError, located
from pipeline.manifest import Experiment, Recording


@dataclass(frozen=True, slots=True)
class Job:
    """One recording of the manifest and what reducing it writes.

    Parameters
    ----------
    recording : Recording
        The manifest entry (raw file, kind, method, band, dataset, modes, form).
    experiment : Experiment
        Its experiment, with only the recordings the job reads (this one, its partner and the
        parameter file; see :func:`pipeline.campaign.iter_jobs`).
    build : str
        The build folder, as given (the paths of the outputs, and named inside them).
    manifest_path : str
        The manifest (named in refusals).
    compared : bool
        Whether the damping-methods comparison also reduces it by every method.
    cwd : str
        The client's working directory: relative paths (and the names the outputs give them)
        are relative to it, on whichever machine the job runs.
    code : str
        The client's :func:`~pipeline.digest.code_digest`: a worker running other code refuses
        the job (a cluster's workers outlive the client and may hold an older version).
    digest : str
        What the client computed its result from (:mod:`pipeline.campaign.state`), recorded
        once the outcome is in place.
    input_sha256 : tuple of str
        The SHA-256 of each of :meth:`inputs` when the client planned the job: an outcome
        computed from other bytes is dropped (:attr:`Outcome.input_sha256`).
    """

    recording: Recording
    experiment: Experiment
    build: str
    manifest_path: str
    compared: bool = False
    cwd: str = ""
    code: str = ""
    digest: str = ""
    input_sha256: tuple[str, ...] = ()

    @property
    def key(self) -> str:
        return self.recording.key

    def out(self, suffix: str, key: str | None = None) -> str:
        """The output path of `key` (this recording's) with `suffix`, as make named it.

        Parameters
        ----------
        suffix : str
            ``.json``, ``.csv``, ...
        key : str, optional
            A recording key (this job's by default).

        Returns
        -------
        str
            The path under the build folder.
        """
        return f"{self.build}/{key or self.key}{suffix}"

    def outputs(self) -> list[str]:
        """Every file this job writes.

        Returns
        -------
        list of str
            The paths.
        """
        rec = self.recording
        if rec.kind == "deck":
            return [self.out(".json"), self.out(".shapes.csv")]
        if rec.kind == "frf-set":
            return [self.out(".json")]
        return [self.out(".csv"), self.out(".json")] + \
            ([self.out(".methods.json")] if self.compared else [])

    def inputs(self) -> list[str]:
        """Every file this job reads.

        Returns
        -------
        list of str
            The recording, its partner and parameter files.
        """
        rec = self.recording
        found = [rec.path]
        if rec.method in ("coupling", "k31"):
            partner = partner_of(self.experiment, rec)
            found += [partner.path] if partner is not None else []
        if rec.method in ("coupling", "k31"):
            from pipeline.stages import params_file

            params = params_file(self.experiment)
            found += [params] if params is not None else []
        return found

    def description(self, inputs: list[str]) -> str:
        """What the result depends on besides the contents of its `inputs` (:meth:`inputs`) and
        the code.

        Parameters
        ----------
        inputs : list of str
            The job's input files.

        Returns
        -------
        str
            A deterministic text (part of the job's digest).
        """
        return repr((self.recording, self.experiment.parameters, self.build, self.compared,
                     [str(p) for p in inputs]))


@dataclass(frozen=True, slots=True)
class Outcome:
    """What a worker returns: the outputs' texts by path, or the reason the data were refused,
    and the SHA-256 of each input file as the worker read it (before and after reducing it:
    empty where they differ, the file changed meanwhile)."""

    key: str
    texts: dict[str, str] = field(default_factory=dict)
    refusal: str | None = None
    input_sha256: tuple[str, ...] = ()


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
    from pipeline.io import read_canonical, read_record

    if rec.kind == "time-frf":
        record = _estimated_frf(rec)
    else:
        record = read_record(rec.path, rec.kind, rec.dataset)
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


def _compute(job: Job) -> dict[str, str]:
    from pipeline import stages

    rec, exp = job.recording, job.experiment
    if rec.kind == "deck":
        from pipeline.io import bdf

        out, modes = stages.fe(bdf.read(rec.path), file=rec.path, recording=rec)
        return {job.out(".json"): stages.json_text(out),
                job.out(".shapes.csv"): stages.shapes_csv(modes)}
    if rec.kind == "frf-set":
        out, _, _ = stages.modal([rec.path], band_hz=rec.band_hz, n_modes=rec.modes,
                                 recording=rec)
        return {job.out(".json"): stages.json_text(out)}
    csv_path = job.out(".csv")
    text, record = _ingest(rec, csv_path)
    texts = {csv_path: text}
    estimate = None  # the damping estimate, where the recording has one
    if rec.method in ("k31", "coupling"):
        from pipeline.sensor import load_params

        params_path = stages.params_file(exp)
        if params_path is None:
            raise InputError(f"recording {rec.key!r} ({rec.method}) needs a parameter file: its "
                             "experiment names none (a recording of kind 'parameters')")
        params = load_params(params_path)
    if rec.method == "coupling":
        partner = partner_of(exp, rec)
        if partner is None:
            raise InputError(f"recording {rec.key!r} (method coupling) needs an FRF recording "
                             f"with role 'accelerometer' under the condition {rec.condition!r}")
        accel_path = job.out(".csv", partner.key)
        _, accel = _ingest(partner, accel_path)
        out = stages.coupling(stages.as_ratio(record), stages.as_ratio(accel), params,
                              film_file=csv_path, accel_file=accel_path, params_path=params_path,
                              drive_v_rms=stages.drive_v_rms(exp, job.manifest_path),
                              band_hz=rec.band_hz, recording=rec)
    elif rec.method == "k31":
        partner = partner_of(exp, rec)
        drive = drive_path = None
        if partner is not None:  # the drive FRF separates the film channel's noise (pipeline.k31)
            drive_path = job.out(".csv", partner.key)
            _, drive = _ingest(partner, drive_path)
        out = stages.k31(stages.as_ratio(record), params, file=csv_path, params_path=params_path,
                         band_hz=rec.band_hz, drive=drive, drive_file=drive_path, recording=rec)
    elif rec.method == "modes":
        out = stages.modes(stages.stated_form(record, None, rec), file=csv_path,
                           band_hz=rec.band_hz, recording=rec)
    elif rec.method == "peak-to-peak":
        out = stages.voltage(record, file=csv_path, band_hz=rec.band_hz, recording=rec)
    else:
        if rec.kind in ("frf", "time-frf"):
            record = stages.stated_form(record, None, rec)
        estimate = stages.estimate(record, file=csv_path, method=rec.method,
                                   band_hz=rec.band_hz, n_modes=rec.modes)
        out = stages.damping(record, file=csv_path, method=rec.method, band_hz=rec.band_hz,
                             n_modes=rec.modes, recording=rec, result=estimate)
    texts[job.out(".json")] = stages.json_text(out)
    if job.compared:  # the recording's own estimate is one of those compared: not redone
        texts[job.out(".methods.json")] = stages.json_text(
            stages.compare(record, file=csv_path, recording=rec, known=estimate))
    return texts


@functools.cache
def _worker_code() -> str:
    from pipeline.digest import code_digest

    return code_digest()


def reduce_job(job: Job) -> Outcome:
    """Reduce one recording (runs in a worker): the texts of its outputs, or why it is refused.

    Reads only the job's input files; writes nothing.

    Parameters
    ----------
    job : Job
        The recording to reduce.

    Returns
    -------
    Outcome
        Output texts by path, or the refusal (``error:`` text).
    """
    if job.code and job.code != _worker_code():
        raise InputError("a worker runs other pipeline code or library versions than this "
                         "client; restart the cluster's workers from this installation")
    if job.cwd and os.getcwd() != job.cwd:
        # a cluster worker started elsewhere: every job of a campaign has the same folder, so
        # that worker threads running jobs side by side agree on it
        os.chdir(job.cwd)
    try:
        before = _hashes(job)
        texts = _compute(job)
        read = before if _hashes(job) == before else ()
    except InputError as err:
        return Outcome(job.key, refusal=located(err, job.manifest_path, job.key,
                                                (*job.outputs(), job.manifest_path)),
                       input_sha256=_settled(job, before))
    except OSError as err:
        return Outcome(job.key, refusal=f"{err.filename or job.key}: {err.strerror or err}")
    return Outcome(job.key, texts=texts, input_sha256=read)


def _hashes(job: Job) -> tuple[str, ...]:
    from pipeline.digest import file_sha256

    return tuple(file_sha256(p) for p in job.inputs())


def _settled(job: Job, before) -> tuple[str, ...]:
    """The input hashes `before` where the files still hold them (a refusal's), else ()."""
    try:
        return before if _hashes(job) == before else ()
    except OSError:
        return ()


def land(outcome: Outcome) -> None:
    """Put a reduced recording's outputs in place, each atomically (:mod:`pipeline.io.atomic`).

    Parameters
    ----------
    outcome : Outcome
        A recording's outcome (not a refusal).
    """
    from pipeline.io.atomic import write_texts

    write_texts(outcome.texts)
