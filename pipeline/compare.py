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

from dataclasses import dataclass, replace

from pipeline.damping.decay import log_decrement
from pipeline.damping.fit import fit_modes
from pipeline.damping.halfpower import half_power_damping
from pipeline.damping.realpart import real_part_damping
from pipeline.errors import InputError
from pipeline.records import FRFRecord, TimeRecord, plain

#: Half-width of the per-mode band, in units of zeta f_n.
BAND_ZETAS = 5.0


@dataclass(frozen=True)
class Estimate:
    """One method's damping of a mode: zeta, its 95 % interval (None where the method gives
    none or does not apply), the band it used, and whether it agrees with the reference."""

    method: str
    zeta: float | None
    zeta_ci95: tuple[float, float] | None
    band_hz: tuple[float, float]
    note: str = ""
    fn_hz: float | None = None
    flags: tuple[str, ...] = ()
    agrees: bool | None = None  # intervals overlap the reference's; None where there is none

    def to_dict(self) -> dict:
        """JSON-ready; ``fn_hz``, ``flags`` and ``agrees`` only where set.

        Returns
        -------
        dict
            ``{"method", "zeta", "zeta_ci95", "band_hz", "note"[, "fn_hz", "flags", "agrees"]}``.
        """
        out = {"method": self.method, "zeta": self.zeta, "zeta_ci95": self.zeta_ci95,
               "band_hz": self.band_hz, "note": self.note}
        for key in ("fn_hz", "flags", "agrees"):
            if getattr(self, key) not in (None, ()):
                out[key] = getattr(self, key)
        return plain(out)

    @classmethod
    def from_dict(cls, d: dict) -> "Estimate":
        """The estimate of :meth:`to_dict`'s `d`.

        Parameters
        ----------
        d : dict
            A :meth:`to_dict` object.

        Returns
        -------
        Estimate
            The estimate.
        """
        pair = (lambda v: None if v is None else (float(v[0]), float(v[1])))
        return cls(d["method"], d["zeta"], pair(d["zeta_ci95"]), pair(d["band_hz"]),
                   d.get("note", ""), d.get("fn_hz"), tuple(d.get("flags", ())), d.get("agrees"))


@dataclass(frozen=True)
class ComparedMode:
    """A mode's frequency and every method's estimate, the reference first."""

    fn_hz: float
    estimates: tuple[Estimate, ...]

    def to_dict(self) -> dict:
        """JSON-ready.

        Returns
        -------
        dict
            ``{"fn_hz", "estimates": [...]}``.
        """
        return {"fn_hz": float(self.fn_hz), "estimates": [e.to_dict() for e in self.estimates]}


@dataclass(frozen=True)
class Comparison:
    """Every applicable damping estimate of a recording's modes (:func:`compare_frf`,
    :func:`compare_decay`)."""

    modes: tuple[ComparedMode, ...]

    def to_dict(self) -> dict:
        """JSON-ready.

        Returns
        -------
        dict
            ``{"modes": [{"fn_hz", "estimates": [...]}, ...]}``.
        """
        return {"modes": [m.to_dict() for m in self.modes]}

    @classmethod
    def from_dict(cls, d: dict) -> "Comparison":
        """The comparison of :meth:`to_dict`'s `d`.

        Parameters
        ----------
        d : dict
            A :meth:`to_dict` object.

        Returns
        -------
        Comparison
            The comparison.
        """
        return cls(tuple(ComparedMode(m["fn_hz"], tuple(Estimate.from_dict(e)
                                                        for e in m["estimates"]))
                         for m in d["modes"]))


def _overlap(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return a[0] <= b[1] and b[0] <= a[1]


def _flag(estimates: list[Estimate]) -> tuple[Estimate, ...]:
    ref = estimates[0]
    return (replace(ref, agrees=True),) + tuple(
        replace(e, agrees=_overlap(e.zeta_ci95, ref.zeta_ci95))
        if e.zeta is not None and e.zeta_ci95 is not None else e for e in estimates[1:])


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


def compare_frf(frf: FRFRecord, band_hz: tuple[float, float], n_modes: int = 1, *,
                fit=None, stage=None) -> Comparison:
    """Per fitted mode, its frequency and each method's estimate: fit, real part, half power.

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
    Comparison
        Per fitted mode, its frequency (Hz) and each method's zeta, 95 % interval, band, note
        and flags, ``agrees`` False where the intervals disagree.

    Examples
    --------
    >>> from pipeline import read_frf, compare_frf
    >>> (mode,) = compare_frf(read_frf("raw/5.2/mode2_uncontrolled.uff"), (6.8, 8.2)).modes
    >>> [e.method for e in mode.estimates]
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
        estimates = [replace(_entry("fit", m, ref, band_hz, f"{n_modes} mode(s) with residuals"),
                             fn_hz=m["fn_hz"])]
        for name in ("real-part", "half-power"):
            try:
                res = stage(name, (lo, hi), 1)
                estimates.append(_entry(name, res["modes"][0], res, (lo, hi), res.get("note", "")))
            except InputError as err:
                estimates.append(Estimate(name, None, None, (lo, hi),
                                          f"not applicable: {err.message}"))
        out.append(ComparedMode(m["fn_hz"], _flag(estimates)))
    return Comparison(tuple(out))


def _entry(method: str, mode: dict, res: dict, band: tuple, note: str) -> Estimate:
    """One estimate of :func:`compare_frf`: the mode's zeta and interval, the band, the note,
    and the result's flags where it has any."""
    return Estimate(method, mode["zeta"], tuple(mode["zeta_ci95"]), tuple(band), note,
                    flags=tuple(res.get("flags", ())))


def compare_decay(rec: TimeRecord, band_hz: tuple[float, float] | None,
                  decrement=None) -> Comparison:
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
    Comparison
        One mode: its frequency (Hz) and the three estimates.

    Examples
    --------
    >>> from pipeline import read_time, compare_decay
    >>> (mode,) = compare_decay(read_time("raw/5.2/mode1_uncontrolled_decay.uff"),
    ...                         (0.9, 2.0)).modes
    >>> [e.method for e in mode.estimates]
    ['log-decrement', 'sine-fit', 'hilbert-envelope']
    """
    res = log_decrement(rec, band_hz) if decrement is None else decrement
    band = tuple(res.band_hz)
    # Both cross-checks run on the band-passed record and give no interval (their errors are
    # correlated over the band-pass's memory; none covered at 95 % in make bench). The raw
    # samples' decaying-sinusoid fit has one, but a record holding other modes biases it (+1.6 %
    # on the Y-structure's controlled decay, outside its interval): not a cross-check here.
    estimates = [
        Estimate("log-decrement", res.zeta, tuple(res.zeta_ci95), band,
                 f"{res.n_cycles} cycles", fn_hz=res.fn_hz),
        Estimate("sine-fit", res.sine_fit.zeta, None, band, "decaying sinusoid fitted to the "
                 "band-passed decay; no interval: " + res.sine_fit.interval.removeprefix("none: ")),
        Estimate("hilbert-envelope", res.hilbert.zeta, None, band, "slope of the log envelope; "
                 "no interval: " + res.hilbert.interval.removeprefix("none: ")),
    ]
    return Comparison((ComparedMode(res.fn_hz, _flag(estimates)),))
