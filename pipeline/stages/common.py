"""What every stage shares: the defaults of the estimators' options, the JSON text of a
result, the form a user states, the assumptions a reader made, the noise model an interval
assumes, and the manifest recording stamped on a result."""


from __future__ import annotations

import json

#: Bootstrap replicates and seed of the real-part interval (``pipeline damping``).
N_BOOT = 2000
SEED = 0
#: Least prominence (dB) and coherence of a peak (``pipeline modes``).
PROMINENCE_DB = 10.0
MODES_COHERENCE_MIN = 0.8
#: Coherence threshold and largest phase difference from the model (``pipeline k31``).
K31_COHERENCE_MIN = 0.9
K31_PHASE_TOL_DEG = 30.0

#: Record settings that state an assumption the reader or the user made (shown with results).
ASSUMPTION_KEYS = ("form_assumed", "units", "units_from", "phase_unit_assumed", "dt_from",
                   "unit", "encoding", "dialect")


def json_text(obj: dict) -> str:
    """The text of a result file (what ``-o`` writes).

    Parameters
    ----------
    obj : dict
        A stage's JSON object.

    Returns
    -------
    str
        Indented JSON with a final newline.
    """
    return json.dumps(obj, indent=2) + "\n"


def stated_form(frf, form: str | None, recording=None):
    """The FRF with the form the user states (`form`, else the manifest recording's ``form``).

    Parameters
    ----------
    frf : FRFRecord
        The FRF as read.
    form : str or None
        A form from ``--form`` (``receptance``, ``mobility``, ``accelerance``, ``ratio``).
    recording : Recording, optional
        The manifest recording, whose ``form`` applies when `form` is None.

    Returns
    -------
    FRFRecord
        `frf`, with the stated form where one is stated.
    """
    form = form or (recording.form if recording is not None else None)
    return frf.with_form(form) if form else frf


def as_ratio(frf):
    """A voltage-ratio input (k31, coupling): a file that states no units is taken as one.

    Parameters
    ----------
    frf : FRFRecord
        The FRF as read.

    Returns
    -------
    FRFRecord
        `frf`, of form ``ratio`` where its form was unspecified.
    """
    return frf.with_form("ratio") if frf.form == "unspecified" else frf


def assumed(record) -> dict:
    """What the reader assumed about a record, for its result.

    Parameters
    ----------
    record : FRFRecord or TimeRecord
        A record as read.

    Returns
    -------
    dict
        ``{"assumed": {setting: value}}`` for the settings of :data:`ASSUMPTION_KEYS` the record
        carries, else ``{}``.
    """
    found = {k: record.settings[k] for k in ASSUMPTION_KEYS if k in record.settings}
    return {"assumed": found} if found else {}


def stamp(out: dict, recording) -> dict:
    """`out` with the manifest recording's key, experiment and condition, where one is given.

    Parameters
    ----------
    out : dict
        A stage's JSON object (changed in place).
    recording : Recording or None
        The manifest recording reduced.

    Returns
    -------
    dict
        `out`.
    """
    if recording is not None:
        out.update(recording=recording.key, experiment=recording.experiment,
                   condition=recording.condition)
        if getattr(recording, "covariates", ()):
            out["covariates"] = dict(recording.covariates)
    return out


def noise_model(frf) -> str:
    """Which noise model an FRF estimate's interval assumes (for the JSON).

    Parameters
    ----------
    frf : FRFRecord
        The FRF reduced (its coherence and number of averages decide).

    Returns
    -------
    str
        The noise model in words.
    """
    if frf.coherence is not None and frf.n_averages is not None and frf.n_averages >= 2:
        return (f"H1 random error from the coherence and {frf.n_averages} averages (Bendat & "
                "Piersol 9.90), scaled up by the reduced chi2 where the model misfits")
    if frf.coherence is not None:
        return ("relative line noise from the coherence, its level from the lines' scatter (no "
                "number of averages stated)")
    return "white line noise, its level from the lines' scatter (the file has no coherence)"
