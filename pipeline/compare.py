"""Every applicable damping estimate of a recording, side by side (``pipeline compare``).

For an FRF: the modal fit over the whole band (the reference), then for each fitted mode the
real-part formula Eq. (5-1) and the half-power bandwidth in a band of +-5 zeta f_n around it
(clipped to the data and to the midpoints between neighbouring modes). For a free decay: the
logarithmic decrement (the reference), the decaying-sinusoid fit and the Hilbert-envelope slope.
An estimate whose 95 % interval does not overlap the reference's is flagged; a method that
cannot be applied (no clean pair of extrema, half-power points outside the data) is reported
with the reason, not dropped.
"""

from __future__ import annotations

from pipeline.damping.decay import log_decrement
from pipeline.damping.fit import fit_modes
from pipeline.damping.halfpower import half_power_damping
from pipeline.damping.realpart import real_part_damping
from pipeline.errors import InputError
from pipeline.records import FRFRecord, TimeRecord

#: Half-width of the per-mode band, in units of zeta f_n.
BAND_ZETAS = 5.0


def _overlap(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return a[0] <= b[1] and b[0] <= a[1]


def _flag(estimates: list[dict]) -> list[dict]:
    ref = estimates[0]
    for e in estimates[1:]:
        if e.get("zeta") is not None and e.get("zeta_ci95") is not None:
            e["agrees"] = _overlap(tuple(e["zeta_ci95"]), tuple(ref["zeta_ci95"]))
    ref["agrees"] = True
    return estimates


def _direct(frf: FRFRecord, fit):
    """The estimators as they stand, in the form of :func:`compare_frf`'s `stage`."""
    def stage(method: str, band: tuple[float, float], n_modes: int) -> dict:
        if method == "fit":
            res = fit_modes(frf, band, n_modes) if fit is None else fit
            return {"modes": [{"fn_hz": m.fn_hz, "zeta": m.zeta, "zeta_ci95": list(m.zeta_ci95)}
                              for m in res.modes]}
        res = (real_part_damping(frf, band, n_boot=500) if method == "real-part" else
               half_power_damping(frf, band))
        return {"modes": [{"fn_hz": res.fn_hz, "zeta": res.zeta,
                           "zeta_ci95": list(res.zeta_ci95)}], "note": getattr(res, "note", "")}
    return stage


def compare_frf(frf: FRFRecord, band_hz: tuple[float, float], n_modes: int,
                fit=None, stage=None) -> list[dict]:
    """Per fitted mode: {"fn_hz", "estimates": [fit, real-part, half-power]}.

    Parameters
    ----------
    frf : FRFRecord
        The FRF (a stated form).
    band_hz : (float, float)
        The fit band, Hz.
    n_modes : int
        Modes in it.
    fit : FitResult, optional
        :func:`~pipeline.damping.fit.fit_modes` of this `frf`, `band_hz` and `n_modes`, where
        the caller has it already (a campaign's fit recording): not computed again.
    stage : callable, optional
        ``stage(method, band_hz, n_modes) -> {"modes": [{fn_hz, zeta, zeta_ci95}], "note",
        "flags"}`` for ``fit``, ``real-part`` and ``half-power``, raising InputError where the
        method does not apply: how each estimate is made (``pipeline compare`` passes the
        stages', which take the measurement chain out as ``pipeline damping`` does); the
        estimators as they stand by default.

    Returns
    -------
    list of dict
        Per fitted mode, its frequency (Hz) and each method's zeta, 95 % interval, band, note
        and flags, flagged where the intervals disagree.

    Examples
    --------
    >>> from pipeline import read_frf, compare_frf
    >>> (mode,) = compare_frf(read_frf("raw/5.2/mode2_uncontrolled.uff"), (6.8, 8.2), 1)
    >>> [e["method"] for e in mode["estimates"]]
    ['fit', 'real-part', 'half-power']
    """
    stage = _direct(frf, fit) if stage is None else stage
    ref = stage("fit", band_hz, n_modes)
    f_lo, f_hi = max(band_hz[0], frf.freq_hz[0]), min(band_hz[1], frf.freq_hz[-1])
    fitted = sorted(ref["modes"], key=lambda m: m["fn_hz"])
    centres = [m["fn_hz"] for m in fitted]
    out = []
    for r, m in enumerate(fitted):
        lo = max(f_lo, m["fn_hz"] * (1 - BAND_ZETAS * m["zeta"]))
        hi = min(f_hi, m["fn_hz"] * (1 + BAND_ZETAS * m["zeta"]))
        if r > 0:
            lo = max(lo, 0.5 * (centres[r - 1] + m["fn_hz"]))
        if r < len(centres) - 1:
            hi = min(hi, 0.5 * (centres[r + 1] + m["fn_hz"]))
        estimates = [_entry("fit", m, ref, list(band_hz), f"{n_modes} mode(s) with residuals")]
        estimates[0]["fn_hz"] = m["fn_hz"]
        for name in ("real-part", "half-power"):
            try:
                res = stage(name, (lo, hi), 1)
                estimates.append(_entry(name, res["modes"][0], res, [lo, hi], res.get("note", "")))
            except InputError as err:
                estimates.append({"method": name, "zeta": None, "zeta_ci95": None,
                                  "band_hz": [lo, hi], "note": f"not applicable: {err.message}"})
        out.append({"fn_hz": m["fn_hz"], "estimates": _flag(estimates)})
    return out


def _entry(method: str, mode: dict, res: dict, band: list, note: str) -> dict:
    """One estimate of :func:`compare_frf`: the mode's zeta and interval, the band, the note,
    and the result's flags where it has any."""
    entry = {"method": method, "zeta": mode["zeta"], "zeta_ci95": list(mode["zeta_ci95"]),
             "band_hz": band, "note": note}
    if res.get("flags"):
        entry["flags"] = list(res["flags"])
    return entry


def compare_decay(rec: TimeRecord, band_hz: tuple[float, float] | None,
                  decrement=None) -> list[dict]:
    """The decrement and its two cross-checks, as one mode.

    Parameters
    ----------
    rec : TimeRecord
        The free decay.
    band_hz : (float, float) or None
        Band of the mode, Hz.
    decrement : DecayResult, optional
        :func:`~pipeline.damping.decay.log_decrement` of this `rec` and `band_hz`, where the
        caller has it already (a campaign's decay recording): not computed again.

    Returns
    -------
    list of dict
        One mode: its frequency (Hz) and the three estimates.

    Examples
    --------
    >>> from pipeline import read_time, compare_decay
    >>> (mode,) = compare_decay(read_time("raw/5.2/mode1_uncontrolled_decay.uff"), (0.9, 2.0))
    >>> [e["method"] for e in mode["estimates"]]
    ['log-decrement', 'sine-fit', 'hilbert-envelope']
    """
    res = log_decrement(rec, band_hz) if decrement is None else decrement
    band = list(res.band_hz)
    # Both cross-checks run on the band-passed record and give no interval (their errors are
    # correlated over the band-pass's memory; none covered at 95 % in make bench). The raw
    # samples' decaying-sinusoid fit has one, but a record holding other modes biases it (+1.6 %
    # on the Y-structure's controlled decay, outside its interval): not a cross-check here.
    sine = {"method": "sine-fit", "zeta": res.sine_fit.zeta, "zeta_ci95": None,
            "band_hz": band, "note": "decaying sinusoid fitted to the band-passed decay; no "
            "interval: " + res.sine_fit.interval.removeprefix("none: ")}
    estimates = [
        {"method": "log-decrement", "zeta": res.zeta, "zeta_ci95": list(res.zeta_ci95),
         "fn_hz": res.fn_hz, "band_hz": band, "note": f"{res.n_cycles} cycles"},
        sine,
        {"method": "hilbert-envelope", "zeta": res.hilbert.zeta, "zeta_ci95": None,
         "band_hz": band, "note": "slope of the log envelope; no interval: " +
         res.hilbert.interval.removeprefix("none: ")},
    ]
    return [{"fn_hz": res.fn_hz, "estimates": _flag(estimates)}]
