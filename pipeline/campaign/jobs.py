"""The unit of work of the campaign engine: a recording's :class:`Job` and what a worker returns
for it (:func:`reduce_job`, :class:`Outcome`); the reduction itself is
:func:`pipeline.stages.recording.reduce_recording`."""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field

from pipeline.errors import InputError, located
from pipeline.manifest import MODAL_KINDS, Experiment, Recording
from pipeline.stages.recording import partner_of, reduce_recording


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
        if rec.kind in MODAL_KINDS:
            return [self.out(".json")]
        return [self.out(".csv"), self.out(".json")] + \
            ([self.out(".methods.json")] if self.compared else [])

    def inputs(self) -> list[str]:
        """Every file this job reads.

        Returns
        -------
        list of str
            The recording, its geometry, partner and parameter files.
        """
        rec = self.recording
        found = [rec.path] + ([rec.geometry_path] if rec.geometry_path else [])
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
        texts = reduce_recording(job.recording, job.experiment, job.out, job.manifest_path,
                                 job.compared)
    except InputError as err:
        return Outcome(job.key, refusal=located(err, job.manifest_path, job.key,
                                                (*job.outputs(), job.manifest_path)),
                       input_sha256=_settled(job, before))
    except OSError as err:
        return Outcome(job.key, refusal=f"{err.filename or job.key}: {err.strerror or err} "
                       f"(recording {job.key})")
    return Outcome(job.key, texts=texts, input_sha256=_settled(job, before))


def _hashes(job: Job) -> tuple[str, ...]:
    from pipeline.digest import file_sha256

    return tuple(file_sha256(p) for p in job.inputs())


def _settled(job: Job, before) -> tuple[str, ...]:
    """The input hashes `before` where the files still hold them after the reduction, else ()
    (changed, or gone, meanwhile)."""
    try:
        return before if _hashes(job) == before else ()
    except OSError:
        return ()
