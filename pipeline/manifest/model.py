"""The manifest's objects: a campaign's experiments and their recordings (see
:mod:`pipeline.manifest`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.errors import InputError

METHODS = {"frf": ("real-part", "fit", "half-power", "k31", "modes", "coupling"),
           "time": ("peak-to-peak", "log-decrement", "sine-fit"), "deck": ("fe", "simulate"),
           "listing": ("reference",), "parameters": ("reference",), "frf-set": ("modal",),
           "time-frf": ("fit", "real-part", "half-power", "modes"), "ambient": ("oma", "fdd")}
#: Kinds that are measurements (a condition other than "model", and an analysis band).
MEASURED = ("frf", "time", "frf-set", "time-frf", "ambient")
#: Kinds whose recording is a whole test reduced into modes and shapes (``pipeline modal``,
#: ``pipeline oma``): no canonical CSV, modes chosen from a stabilization diagram.
MODAL_KINDS = ("frf-set", "ambient")
#: What a ``time-frf`` recording's ``[experiment.recording.frf]`` table may set, with the type
#: of each (:class:`pipeline.spectral.FRFSettings`, and the line spacing or segment length).
FRF_KEYS = {"estimator": str, "window": str, "overlap": float, "impact": bool,
            "trigger": float, "pretrigger_s": float, "exp_tau_s": float, "df_hz": float,
            "segment_s": float}


#: Options of a ``time-frf`` recording that are not FRFSettings' own: its channels and spacing.
NOT_SETTINGS = ("input", "output", "df_hz", "segment_s")


def frf_settings(options: dict) -> dict:
    """The keyword arguments of :class:`pipeline.spectral.FRFSettings` among a ``time-frf``
    recording's `options` (``input``, ``output``, ``df_hz`` and ``segment_s`` left out).

    Parameters
    ----------
    options : dict
        The recording's options.

    Returns
    -------
    dict
        The settings.
    """
    return {k: v for k, v in options.items() if k not in NOT_SETTINGS}


@dataclass(frozen=True, slots=True)
class Recording:
    """One recorded file of an experiment and how it is reduced."""

    experiment: str
    condition: str
    kind: str
    role: str
    file: str
    #: `file` inside the campaign folder, as a string (``str(root / file)``; see
    #: :class:`pipeline.manifest.check._Inside` for why not a Path)
    path: str
    method: str
    band_hz: tuple[float, float] | None
    dataset: int | None = None
    modes: int = 1
    form: str | None = None
    #: a ``time-frf`` recording's input and output channels and its FRF settings, as sorted
    #: (name, value) pairs: ``input``, ``output`` and the keys of :data:`FRF_KEYS` given
    frf: tuple[tuple[str, object], ...] | None = None
    #: a log decrement's zeta over the decay's amplitude too (``amplitude = true``)
    amplitude: bool = False
    #: an FRF set's columns kept and dropped by hand, Hz, and the relative tolerance naming
    #: them (``keep_hz``, ``drop_hz``, ``pick_tolerance``)
    keep_hz: tuple[float, ...] = ()
    drop_hz: tuple[float, ...] = ()
    pick_tolerance: float | None = None
    #: what was measured beside an ambient recording (``covariates``: sorted name, value pairs),
    #: regressed out of a monitoring campaign's bands
    covariates: tuple[tuple[str, float], ...] = ()
    #: an FRF set's or ambient recording's geometry file inside the campaign folder (as `path`)
    #: and the lines drawn along chains of nodes (``geometry``, ``trace_lines``)
    geometry_path: str | None = None
    trace_lines: tuple[tuple[int, ...], ...] = ()

    def frf_settings(self) -> dict:
        """A ``time-frf`` recording's keyword arguments of
        :class:`pipeline.spectral.FRFSettings` (its options but the channels and the spacing).

        Returns
        -------
        dict
            The settings given.
        """
        return frf_settings(self.frf_options())

    def frf_options(self) -> dict:
        """The ``time-frf`` pairs as a dict (empty for other kinds).

        Returns
        -------
        dict
            ``{"input", "output", ...}``.
        """
        return dict(self.frf or ())

    @property
    def key(self) -> str:
        """``<experiment>/<condition>.<role>``: the recording's name and build path."""
        return f"{self.experiment}/{self.condition}.{self.role}"


@dataclass(frozen=True, slots=True)
class Experiment:
    """One experiment of the campaign."""

    id: str
    section: str
    title: str
    mode: int
    tables: tuple[str, ...]
    parameters: dict[str, dict[str, Any]]
    recordings: tuple[Recording, ...]


@dataclass(frozen=True)
class Manifest:
    """A campaign: its folder, title and experiments."""

    path: Path
    root: Path
    title: str
    #: a tuple, or for a large campaign a sequence read back from disk
    #: (:class:`pipeline.manifest.store.Spilled`)
    experiments: Sequence[Experiment]

    def recording(self, key: str) -> Recording:
        """The recording named `key`; the error lists the keys there are.

        Parameters
        ----------
        key : str
            ``<experiment>/<name>``.

        Returns
        -------
        Recording
            The recording.

        Raises
        ------
        InputError
            An unknown key.
        """
        for exp in self.experiments:
            for rec in exp.recordings:
                if rec.key == key:
                    return rec
        keys = ", ".join(r.key for e in self.experiments for r in e.recordings)
        raise InputError(f"no recording {key!r}; the manifest has: {keys}", self.path)

    def experiment(self, exp_id: str) -> Experiment:
        """The experiment with id `exp_id`.

        Parameters
        ----------
        exp_id : str
            The experiment's id.

        Returns
        -------
        Experiment
            The experiment.

        Raises
        ------
        InputError
            An unknown id.
        """
        for exp in self.experiments:
            if exp.id == exp_id:
                return exp
        raise InputError(f"no experiment {exp_id!r}; the manifest has: "
                         f"{', '.join(e.id for e in self.experiments)}", self.path)

    def table_inputs(self, table: str) -> list[Recording]:
        """Every recording of the experiments that feed `table` (e.g. ``"5-1"``).

        Parameters
        ----------
        table : str
            A table's number.

        Returns
        -------
        list of Recording
            The recordings, in manifest order.
        """
        return [r for e in self.experiments if table in e.tables for r in e.recordings]
