"""The damping stages of one recording: ``pipeline damping`` (real part, fit, log decrement),
``pipeline voltage``, ``pipeline compare`` and ``pipeline modes``."""

from __future__ import annotations

import numpy as np

from pipeline.errors import InputError
from pipeline.stages.common import (MODES_COHERENCE_MIN, N_BOOT, PROMINENCE_DB, SEED, assumed,
                                    noise_model, stamp)


#: Bootstrap replicates of the real part on a smoothed model (only its point estimate is used).
CHAIN_N_BOOT = 100


def frf_json(file: str, frf, res, method: str, recording=None) -> dict:
    """The JSON object of ``pipeline damping`` on an FRF: the real part's or the fit's.

    Parameters
    ----------
    file : str
        The file the FRF was read from.
    frf : FRFRecord
        The FRF.
    res : RealPartResult or FitResult
        Its :func:`~pipeline.damping.realpart.real_part_damping` or
        :func:`~pipeline.damping.fit.fit_modes`.
    method : {"real-part", "fit"}
        Which of the two.
    recording : Recording, optional
        The manifest recording reduced.

    Returns
    -------
    dict
        ``res.to_dict()`` with the file, method, source, noise model and assumptions.
    """
    out = {"file": file, "method": method, **res.to_dict(), "source": frf.origin,
           "noise_model": noise_model(frf)}
    out.update(assumed(frf))
    return stamp(out, recording)


def _one_mode_json(file: str, rec, res, method: str, recording, extra: tuple) -> dict:
    """The JSON object of a one-mode estimator whose result is flat (half power, sine fit):
    ``modes`` with fn, zeta and their intervals, and `extra` fields beside them."""
    d = res.to_dict()
    mode = {k: d[k] for k in ("fn_hz", "fn_ci95_hz", "zeta", "zeta_ci95") + extra}
    out = {"file": file, "method": method, "modes": [mode], "source": rec.origin}
    if "band_hz" in d:
        out["band_hz"] = d["band_hz"]
    if d.get("flags"):
        out["flags"] = list(d["flags"])
    out.update(assumed(rec))
    return stamp(out, recording)


def decay_json(file: str, rec, res, recording=None) -> dict:
    """The JSON object of ``pipeline damping --method log-decrement``.

    Parameters
    ----------
    file : str
        The file the decay was read from.
    rec : TimeRecord
        The decay.
    res : DecayResult
        Its :func:`~pipeline.damping.decay.log_decrement`.
    recording : Recording, optional
        The manifest recording reduced (its key, experiment and condition are stamped on the
        result).

    Returns
    -------
    dict
        ``res.to_dict()`` with the file, method, unit, source and assumptions.
    """
    out = {"file": file, "method": "log-decrement", **res.to_dict(), "unit": rec.unit,
           "source": rec.origin}
    out.update(assumed(rec))
    return stamp(out, recording)


def estimate(record, *, file: str, method: str, band_hz, n_modes: int = 1,
             n_boot: int = N_BOOT, seed: int = SEED):
    """The estimator's result for the damping of one record by `method` (what :func:`damping`
    writes as JSON; :func:`compare` takes it to not compute it again).

    Parameters
    ----------
    record : FRFRecord or TimeRecord
        The FRF (its form as stated) or, for ``log-decrement``, the free decay.
    file : str
        The file the record was read from (named in errors).
    method : str
        ``real-part`` (Eq. 5-1), ``fit`` or ``log-decrement``.
    band_hz : (float, float) or None
        Analysis band, Hz (optional for ``log-decrement``).
    n_modes : int
        Modes in the band, for ``fit``.
    n_boot, seed : int
        Bootstrap replicates and seed of the real-part interval.

    Returns
    -------
    DecayResult, FitResult or RealPartResult
        The estimate.

    Raises
    ------
    InputError
        The estimator's refusal, attributed to `file`.
    """
    try:
        if method == "log-decrement":
            from pipeline.damping.decay import log_decrement  # imports kept to what runs

            return log_decrement(record, band_hz)
        if method == "fit":
            from pipeline.damping.fit import fit_modes

            return fit_modes(record, band_hz, n_modes)
        if method == "half-power":
            from pipeline.damping.halfpower import half_power_damping

            return half_power_damping(record, band_hz, seed=seed)
        if method == "sine-fit":
            from pipeline.damping.sinefit import decaying_sinusoid_fit

            return decaying_sinusoid_fit(record, onset_s="auto")
        from pipeline.damping.realpart import real_part_damping

        return real_part_damping(record, band_hz, n_boot=n_boot, seed=seed)
    except InputError as err:
        raise err.with_file(file) from None


def damping(record, *, file: str, method: str, band_hz, n_modes: int = 1, recording=None,
            n_boot: int = N_BOOT, seed: int = SEED, result=None, amplitude: bool = False) -> dict:
    """Damping of one record by `method` (``real-part``, ``fit``, ``half-power``,
    ``log-decrement`` or ``sine-fit``).

    Parameters
    ----------
    record : FRFRecord or TimeRecord
        The FRF (its form as stated) or, for ``log-decrement``, the free decay.
    file : str
        The file the record was read from (named in the result and in errors).
    method : str
        ``real-part`` (Eq. 5-1), ``fit`` or ``log-decrement``.
    band_hz : (float, float) or None
        Analysis band, Hz (optional for ``log-decrement``).
    n_modes : int
        Modes in the band, for ``fit``.
    recording : Recording, optional
        The manifest recording reduced (its key, experiment and condition are stamped on the
        result).
    n_boot, seed : int
        Bootstrap replicates and seed of the real-part interval.
    result : optional
        :func:`estimate` of the same arguments, where the caller has it already.
    amplitude : bool
        For ``log-decrement``: also zeta over the decay's amplitude
        (:func:`~pipeline.damping.by_amplitude.damping_by_amplitude`), given anyway where the
        decrement sees more than one decaying component; a decay that no one zeta describes is
        then reported by amplitude instead of refused.

    Returns
    -------
    dict
        The stage's JSON object (``modes`` with fn_hz, zeta and 95 % intervals).

    Raises
    ------
    InputError
        The estimator's refusal, attributed to `file`.
    """
    if method == "log-decrement":
        return _decay(record, file, band_hz, recording, result, amplitude)
    if result is None:
        result = estimate(record, file=file, method=method, band_hz=band_hz, n_modes=n_modes,
                          n_boot=n_boot, seed=seed)
    if method == "sine-fit":
        return _resolved(_one_mode_json(file, record, result, method, recording, (
            "start_s", "n_samples", "noise_rms", "onset", "other_components_hz")), file)
    if method == "half-power":
        out = _one_mode_json(file, record, result, method, recording,
                             ("f_peak_hz", "f_peak_ci95_hz", "f_1_hz", "f_2_hz", "fn_interval"))
        name = method
    else:
        name = "fit" if method == "fit" else "real-part"
        out = frf_json(file, record, result, name, recording)

    def again(frf) -> dict:
        if method == "fit":  # the measured fit's own model: its leak terms kept, none tested
            # (a leak test run afresh on each smoothed model made the resolution bias jump by
            # 10 % of zeta between two poles 5 % apart, at 2 lines per half-power band)
            from pipeline.damping.fit import fit_modes

            return fit_modes(frf, band_hz, n_modes, residual_terms=tuple(
                (side, power) for side, power, _ in result.residual_terms)).to_dict()
        d = estimate(frf, file=file, method=method, band_hz=band_hz, n_modes=n_modes,
                     n_boot=CHAIN_N_BOOT, seed=seed).to_dict()
        return d if "modes" in d else {"modes": [d]}  # the half power's flat result
    from pipeline.stages.chain import corrected  # SciPy's signal module: only where it runs

    return _resolved(corrected(record, out, name, again), file)


def _by_amplitude(record, band_hz):
    """The decay's zeta over its amplitude, or None where its peaks do not fill two bins."""
    from pipeline.damping.by_amplitude import damping_by_amplitude

    try:
        return damping_by_amplitude(record, band_hz)
    except InputError:
        return None


def _decay(record, file: str, band_hz, recording, result, amplitude: bool) -> dict:
    """The log-decrement stage (see :func:`damping`'s `amplitude`)."""
    try:
        if result is None:
            result = estimate(record, file=file, method="log-decrement", band_hz=band_hz)
    except InputError as err:
        if "scatter about the decay line" not in err.message:
            raise err.with_file(file) from None
        by = _by_amplitude(record, band_hz)
        if by is None or not by.varies:
            raise err.with_file(file) from None
        if not amplitude:
            raise InputError(f"{err.message}; but {by.reading()} (--amplitude reports it)",
                             file) from None
        out = {"file": file, "method": "log-decrement", "modes": [], "unit": record.unit,
               "source": record.origin, "amplitude_dependence": by.to_dict(),
               "flags": [f"AMPLITUDE: {by.reading()}"],
               "note": f"no one zeta for the whole decay ({err.message})"}
        out.update(assumed(record))
        return stamp(out, recording)
    out = decay_json(file, record, result, recording)
    if amplitude or "more than one decaying component" in result.interval_from:
        by = _by_amplitude(record, band_hz)
        if by is not None:
            out["amplitude_dependence"] = by.to_dict()
            if by.varies:
                out["flags"] = list(out.get("flags", [])) + [f"AMPLITUDE: {by.reading()}"]
    return _resolved(out, file)


def _resolved(out: dict, file: str) -> dict:
    """`out`, unless a mode's zeta interval reaches zero or below: then the damping is not
    resolved, and the stage refuses."""
    for m in out["modes"]:
        if m["zeta_ci95"] is not None and m["zeta_ci95"][0] <= 0:
            raise InputError(f"the damping near {m['fn_hz']:.5g} Hz is not resolved: its 95 % "
                             f"interval {m['zeta_ci95'][0]:.3g} .. {m['zeta_ci95'][1]:.3g} "
                             "reaches zeta <= 0", file)
    return out


def voltage(record, *, file: str, band_hz, recording=None) -> dict:
    """Peak-to-peak amplitude of a swept-sine time record in its sweep band.

    Parameters
    ----------
    record : TimeRecord
        The actuator voltage record.
    file : str
        The file it was read from.
    band_hz : (float, float)
        The sweep band, Hz.
    recording : Recording, optional
        The manifest recording reduced (its key, experiment and condition are stamped on the
        result).

    Returns
    -------
    dict
        The JSON object of ``pipeline voltage`` (v_pp in the record's unit, its 95 % interval).
    """
    from pipeline.amplitude import peak_to_peak

    try:
        res = peak_to_peak(record, band_hz)
    except InputError as err:
        raise err.with_file(file) from None
    out = {"file": file, "method": "peak-to-peak", **res.to_dict(), "source": record.origin}
    return stamp(out, recording)


def compare(record, *, file: str, recording=None, band_hz=None, n_modes: int = 1,
            known=None) -> dict:
    """Every applicable damping estimate of one recording, side by side.

    An FRF's modes in `band_hz` get the fit, the real part and the half power; a free decay the
    decrement and its cross-checks. A manifest `recording` supplies the band and the mode count.

    Parameters
    ----------
    record : FRFRecord or TimeRecord
        The recording.
    file : str
        The file it was read from.
    recording : Recording, optional
        The manifest recording reduced (its key, experiment and condition are stamped on the
        result).
    band_hz : (float, float), optional
        Analysis band, Hz (required for an FRF without a recording).
    n_modes : int
        Modes in the band.
    known : optional
        The :func:`estimate` of `recording`'s own method on this record, where the caller has it
        (a campaign reduces the recording, then compares): the fit of an FRF recording whose
        method is ``fit``, or the decrement of a decay, is then not computed again.

    Returns
    -------
    dict
        ``{"file", "method": "compare", "modes": [{"fn_hz", "estimates": [...]}], "source"}``.
    """
    from pipeline.compare import compare_decay, compare_frf
    from pipeline.records import FRFRecord

    if recording is not None:
        band_hz, n_modes = recording.band_hz, recording.modes
        if recording.kind not in ("frf", "time-frf") and recording.method != "log-decrement":
            raise InputError(f"recording {recording.key!r} ({recording.method}) has no damping "
                             "to compare", file)
    try:
        if isinstance(record, FRFRecord):
            if band_hz is None:
                raise InputError("an FRF's damping is compared over a band: give --band LO HI")
            reuse = recording is not None and recording.method == "fit"

            def stage(method, band, n):
                return damping(record, file=file, method=method, band_hz=band, n_modes=n,
                               result=known if reuse and method == "fit" else None)
            modes = compare_frf(record, band_hz, n_modes, stage=stage).to_dict()["modes"]
        else:
            modes = compare_decay(record, band_hz, decrement=known).to_dict()["modes"]
    except InputError as err:
        raise err.with_file(file) from None
    return stamp({"file": file, "method": "compare", "modes": modes, "source": record.origin},
                  recording)




def _modes_through_chain(frf, file: str, peaks, out: dict, window: str) -> dict:
    """`out` with each peak's single-mode fit taken through the FRF's chain as ``pipeline
    damping``'s fit is (:func:`pipeline.stages.chain.corrected`, on the peak's fit band): its
    values and intervals, and in ``chain`` the bias removed; a peak whose fit through the chain
    fails keeps no damping, and says why."""
    modes, notes, flags = [], [], list(out.get("flags", []))
    for p, m in zip(peaks, out["modes"]):
        if p.zeta is None:
            modes.append(m)
            notes.append({"fn_bias_hz": 0.0, "zeta_bias": 0.0})
            continue
        try:
            d = damping(frf, file=file, method="fit", band_hz=p.fit_band_hz)
        except InputError as err:
            modes.append(dict(m, zeta=None, zeta_ci95=None,
                              flag=f"its fit through the {window} window's chain fails: "
                                   f"{err.message}"))
            notes.append({"fn_bias_hz": 0.0, "zeta_bias": 0.0})
            continue
        c = d["modes"][0]
        modes.append(dict(m, **{k: c[k] for k in ("fn_hz", "fn_ci95_hz", "zeta", "zeta_ci95")}))
        notes.append(d["chain"]["modes"][0])
        flags += [f"the mode near {c['fn_hz']:.5g} Hz: {f}" for f in d.get("flags", [])]
    return dict(out, modes=modes, chain={"window": window, "modes": notes},
                **({"flags": flags} if flags else {}))


def modes(frf, *, file: str, band_hz=None, prominence_db: float = PROMINENCE_DB,
          coherence_min: float = MODES_COHERENCE_MIN, recording=None) -> dict:
    """The resonances of an FRF (peaks, each refined by a one-mode fit) and the rejected peaks.

    Parameters
    ----------
    frf : FRFRecord
        The FRF.
    file : str
        The file it was read from.
    band_hz : (float, float), optional
        Band searched, Hz (all lines by default).
    prominence_db : float
        Least prominence of a peak, dB.
    coherence_min : float
        Least coherence at a peak.
    recording : Recording, optional
        The manifest recording reduced (its key, experiment and condition are stamped on the
        result).

    Returns
    -------
    dict
        The JSON object of ``pipeline modes``: ``modes`` (fn_hz, zeta, intervals) and
        ``rejected`` (peak_hz and why).
    """
    from pipeline.peaks import search_modes

    try:
        peaks, rejected = search_modes(frf, band_hz=band_hz, prominence_db=prominence_db,
                                       coherence_min=coherence_min)
    except InputError as err:
        raise err.with_file(file) from None
    df = float(np.median(np.diff(frf.freq_hz)))
    out = {"file": file, "method": "modes", "source": frf.origin, "line_spacing_hz": df,
           "band_hz": list(band_hz) if band_hz else [float(frf.freq_hz[0]),
                                                     float(frf.freq_hz[-1])],
           "modes": [p.to_dict() for p in peaks]}
    if rejected:
        out["rejected"] = [r.to_dict() for r in rejected]
    from pipeline.damping.chain import chain_of
    from pipeline.stages.chain import spacing_bound

    chain = chain_of(frf)
    if chain is not None and not chain.impact:  # its flags are the fit's through the chain
        out = _modes_through_chain(frf, file, peaks, out, chain.window)
    else:
        out = spacing_bound(out, frf.settings, frf.freq_hz)
    out.update(assumed(frf))
    return stamp(out, recording)
