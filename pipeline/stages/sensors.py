"""The film-sensor stages of Chapter 4: ``pipeline k31`` (k31 against the sensor model) and
``pipeline coupling`` (the actuator's pickup, Section 4.3), and the experiment parameters they
read."""

from __future__ import annotations

from pipeline.errors import InputError
from pipeline.stages.common import K31_COHERENCE_MIN, K31_PHASE_TOL_DEG, stamp


def params_file(experiment) -> str | None:
    """The sensor parameter file an experiment names (its ``parameters`` recording), if any.

    Parameters
    ----------
    experiment : Experiment
        A manifest experiment.

    Returns
    -------
    str or None
        The parameter file's path (as :attr:`pipeline.manifest.Recording.path`).
    """
    found = [r.path for r in experiment.recordings if r.kind == "parameters"]
    return found[0] if found else None


def drive_v_rms(experiment, manifest_path) -> float:
    """The actuator drive an experiment states as its parameter ``drive_v_rms``.

    Parameters
    ----------
    experiment : Experiment
        A manifest experiment.
    manifest_path : Path
        The manifest (named in the error).

    Returns
    -------
    float
        The drive, V RMS.

    Raises
    ------
    InputError
        Where the parameter is missing or not a number.
    """
    entry = experiment.parameters.get("drive_v_rms")
    drive = entry["value"] if entry else None
    if not isinstance(drive, (int, float)) or isinstance(drive, bool):
        raise InputError(f"experiment {experiment.id!r} needs a numeric parameter drive_v_rms "
                         f"(the actuator drive, V RMS); it has {drive!r}", manifest_path)
    return float(drive)


def k31(frf, params: dict, *, file: str, params_path, band_hz=None,
        coherence_min: float = K31_COHERENCE_MIN, phase_tol_deg: float = K31_PHASE_TOL_DEG,
        drive=None, drive_file: str | None = None, recording=None) -> dict:
    """k31 fitted to a Va/Vf ratio FRF against the sensor model of `params` (Chapter 4).

    Parameters
    ----------
    frf : FRFRecord
        The film-over-accelerometer ratio FRF.
    params : dict
        The sensor's parameters (:mod:`pipeline.sensor`).
    file : str
        The file the FRF was read from.
    params_path : Path
        The parameter file (named in the result).
    band_hz : (float, float), optional
        Fit band, Hz.
    coherence_min : float
        Least coherence of a line used.
    phase_tol_deg : float
        Largest phase difference from the model, deg.
    drive : FRFRecord, optional
        Va/V_drive of the same averages, which separates the film's noise.
    drive_file : str, optional
        The file `drive` was read from.
    recording : Recording, optional
        The manifest recording reduced (its key, experiment and condition are stamped on the
        result).

    Returns
    -------
    dict
        The JSON object of ``pipeline k31`` (k31 and its 95 % interval, the fit's checks).
    """
    from pipeline.k31 import fit_k31

    try:
        res = fit_k31(frf, params, drive=drive, coherence_min=coherence_min,
                      phase_tol_deg=phase_tol_deg, band_hz=band_hz)
    except InputError as err:
        raise err.with_file(file) from None
    out = {"file": file, "method": "k31", **res.to_dict(),
           "drive_source": drive.origin if drive is not None else None,
           "sensor": params["sensor"], "k31_nominal": params["k31_nominal"], "source": frf.origin,
           "params": str(params_path)}
    return stamp(out, recording)


def coupling(film, accel, params: dict, *, film_file: str, accel_file: str, params_path,
             drive_v_rms: float, band_hz=None, recording=None) -> dict:
    """The radiative actuator-to-sensor coupling of a film FRF (Section 4.3).

    Parameters
    ----------
    film, accel : FRFRecord
        The film sensor's and the accelerometer's FRFs over the drive, on the same lines.
    params : dict
        The sensor's parameters.
    film_file, accel_file : str
        The files they were read from.
    params_path : Path
        The parameter file.
    drive_v_rms : float
        The actuator drive, V RMS.
    band_hz : (float, float), optional
        Band, Hz.
    recording : Recording, optional
        The manifest recording reduced (its key, experiment and condition are stamped on the
        result).

    Returns
    -------
    dict
        The JSON object of ``pipeline coupling`` (coupling in dB with its interval, the lines).
    """
    from pipeline.coupling import cross_coupling

    try:
        res = cross_coupling(film, accel, params, drive_v_rms=float(drive_v_rms),
                             band_hz=band_hz)
    except InputError as err:
        raise err.with_file(film_file) from None
    out = {"file": film_file, "accelerometer_file": accel_file, "method": "coupling",
           "source": film.origin, "accelerometer_source": accel.origin, "params": str(params_path),
           "k31_nominal": params["k31_nominal"], **res.to_dict()}
    return stamp(out, recording)
