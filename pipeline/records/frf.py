"""One frequency response function as an analyzer exports it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from pipeline.errors import InputError
from pipeline.records.channel import (FORCE_FORMS, MOTION_ORDER, STATED_FORMS, Channel, _frozen,
                                      _mapping, _reduce)
from pipeline.units import UNSPECIFIED


@dataclass(frozen=True, eq=False)
class FRFRecord:
    """A frequency response function on an analyzer's lines, in SI units.

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Strictly increasing, finite, non-negative line frequencies, Hz. Lines need not be even.
    h : ndarray of complex, shape (n,)
        Response over reference in SI units (``unit``), finite.
    response, reference : Channel
        Numerator and denominator channels; their quantities give the FRF :attr:`form`.
    coherence : ndarray, shape (n,), optional
        Ordinary coherence of the estimate, in [0, 1].
    n_averages : int, optional
        Number of averages the analyzer took, where the file states it.
    source : str
        The file the record was read from (as given to the reader).
    dataset : int, optional
        Position of the dataset in its file, from 1.
    settings : mapping of str to str
        Analyzer settings and identification as the file states them (date, description...).
    """

    freq_hz: np.ndarray
    h: np.ndarray
    response: Channel
    reference: Channel
    coherence: np.ndarray | None = None
    n_averages: int | None = None
    source: str = ""
    dataset: int | None = None
    settings: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        f = np.asarray(self.freq_hz, dtype=float)
        h = np.asarray(self.h, dtype=complex)
        src = self.source or None
        if f.ndim != 1 or h.shape != f.shape:
            raise InputError(
                f"frequency and FRF lengths differ: {f.shape} lines against {h.shape} values", src)
        if f.size < 2:
            raise InputError(f"an FRF needs at least 2 lines, got {f.size}", src)
        if not np.all(np.isfinite(f)):
            bad = int(np.flatnonzero(~np.isfinite(f))[0])
            raise InputError(f"frequency line {bad + 1} is not finite ({f[bad]})", src)
        if f[0] < 0:
            raise InputError(f"negative frequency {f[0]:.6g} Hz at line 1", src)
        steps = np.diff(f)
        if np.any(steps <= 0):
            bad = int(np.flatnonzero(steps <= 0)[0])
            raise InputError(
                f"frequencies are not strictly increasing: line {bad + 2} is {f[bad + 1]} Hz "
                f"after {f[bad]} Hz", src)
        if not np.all(np.isfinite(h)):
            bad = int(np.flatnonzero(~np.isfinite(h))[0])
            raise InputError(f"FRF value at line {bad + 1} ({f[bad]} Hz) is not finite: "
                             f"{h[bad].real:g}{h[bad].imag:+g}j", src)
        coh = None
        if self.coherence is not None:
            coh = np.asarray(self.coherence, dtype=float)
            if coh.shape != f.shape:
                raise InputError(
                    f"coherence has {coh.size} lines but the FRF has {f.size}", src)
            if not np.all(np.isfinite(coh)) or np.any(coh < 0) or np.any(coh > 1):
                bad = int(np.flatnonzero(~((coh >= 0) & (coh <= 1)))[0])
                raise InputError(
                    f"coherence {coh[bad]} at line {bad + 1} ({f[bad]} Hz) lies outside [0, 1]", src)
        if self.n_averages is not None and int(self.n_averages) < 1:
            raise InputError(f"{self.n_averages=} must be a positive count", src)
        object.__setattr__(self, "freq_hz", _frozen(f))
        object.__setattr__(self, "h", _frozen(h))
        object.__setattr__(self, "coherence", None if coh is None else _frozen(coh))
        object.__setattr__(self, "settings", _mapping(self.settings))

    __reduce__ = _reduce

    @property
    def origin(self) -> str:
        """The raw recording behind this record: an ingested file's ``source`` setting, else
        :attr:`source`."""
        return self.settings.get("source", self.source)

    @property
    def unit(self) -> str:
        """SI unit of :attr:`h`, response over reference (``"m/s^2/N"``)."""
        return f"{self.response.unit}/{self.reference.unit}"

    @property
    def form(self) -> str:
        """``"receptance"``, ``"mobility"``, ``"accelerance"``, a ratio such as ``"V/V"``, or
        ``"unspecified"`` where the file does not say what the FRF relates."""
        if UNSPECIFIED in (self.response.quantity, self.reference.quantity):
            return UNSPECIFIED
        if self.reference.quantity == "force" and self.response.quantity in FORCE_FORMS:
            return FORCE_FORMS[self.response.quantity]
        return self.unit

    def require_form(self, what: str) -> None:
        """Refuse an FRF of unspecified form for an estimator whose answer depends on it.

        Parameters
        ----------
        what : str
            The estimator, named in the refusal ("the modal fit").

        Raises
        ------
        InputError
            Naming the forms the user may state (``--form``, ``form=``, the manifest's ``form``).
        """
        if self.form == UNSPECIFIED:
            raise InputError(
                f"the file does not say what the FRF relates (no units), and {what} depends on "
                f"it: give its form (--form {'|'.join(STATED_FORMS)}; form= in read_frf, "
                "form = in a manifest; or '# response_unit:' and '# reference_unit:' lines)",
                self.source or None)

    def with_form(self, form: str) -> "FRFRecord":
        """The same lines with the form stated by the user (values kept, taken as SI).

        Parameters
        ----------
        form : {"receptance", "mobility", "accelerance", "ratio"}
            The stated form.

        Returns
        -------
        FRFRecord
            The record with its response and reference quantities set (itself where the file
            already states that form).

        Raises
        ------
        InputError
            If `form` is unknown, or the file states a different form.
        """
        if form not in STATED_FORMS:
            raise InputError(f"--form {form!r} is not a form; forms: {', '.join(STATED_FORMS)}")
        rq, fq = STATED_FORMS[form]
        if self.form != UNSPECIFIED:
            stated = "ratio" if self.response.quantity == self.reference.quantity or \
                self.motion_order is None else self.form
            if stated != form:
                raise InputError(f"--form {form} contradicts the file, which states {self.form}",
                                 self.source or None)
            return self
        settings = {k: v for k, v in self.settings.items()
                    if not (k == "units" and str(v).startswith("not stated"))}
        settings["form_assumed"] = f"{form} (stated by the user; the file states no units, " \
            "values taken as SI)"
        def named(channel: Channel, quantity: str) -> str:  # a channel named for its quantity
            return quantity if channel.name == channel.quantity else channel.name

        return FRFRecord(
            freq_hz=self.freq_hz, h=self.h,
            response=Channel(named(self.response, rq), rq, self.response.node,
                             self.response.direction),
            reference=Channel(named(self.reference, fq), fq, self.reference.node,
                              self.reference.direction),
            coherence=self.coherence, n_averages=self.n_averages, source=self.source,
            dataset=self.dataset, settings=settings)

    @property
    def motion_order(self) -> int | None:
        """Time-derivative order of a motion response (0, 1, 2), ``None`` for other responses."""
        return MOTION_ORDER.get(self.response.quantity)

    def without_dc(self) -> tuple["FRFRecord", str]:
        """The record without its 0 Hz line (most analyzer exports start there).

        A model in powers of 1/(j omega) (lower residuals, a mobility or accelerance made
        receptance-like) is infinite at DC, and the analyzer's DC line carries offsets rather than
        dynamics: estimators leave it out and say so in their result.

        Returns
        -------
        record : FRFRecord
            The lines above 0 Hz (itself where there is no 0 Hz line).
        note : str
            What was left out, '' where nothing was.
        """
        if self.freq_hz[0] > 0:
            return self, ""
        keep = self.freq_hz > 0
        if keep.sum() < 2:
            raise InputError("the FRF holds only its 0 Hz line", self.source or None)
        return self._lines(keep), "the 0 Hz line is left out (the model is infinite at DC)"

    def _lines(self, keep: np.ndarray) -> "FRFRecord":
        """The lines where `keep` is true, as a new record (everything else kept)."""
        return FRFRecord(
            freq_hz=self.freq_hz[keep], h=self.h[keep], response=self.response,
            reference=self.reference,
            coherence=None if self.coherence is None else self.coherence[keep],
            n_averages=self.n_averages, source=self.source, dataset=self.dataset,
            settings=self.settings)

    def band(self, lo_hz: float, hi_hz: float) -> "FRFRecord":
        """The lines with ``lo_hz <= f <= hi_hz`` as a new record.

        Parameters
        ----------
        lo_hz, hi_hz : float
            The band's edges, Hz.

        Returns
        -------
        FRFRecord
            The band's lines, with their coherence.

        Raises
        ------
        InputError
            If the band is empty, inverted or outside the data.
        """
        f = self.freq_hz
        if not (np.isfinite(lo_hz) and np.isfinite(hi_hz) and lo_hz < hi_hz):
            raise InputError(f"band {lo_hz:g}..{hi_hz:g} Hz is not an increasing pair of frequencies",
                             self.source or None)
        if lo_hz < f[0] or hi_hz > f[-1]:
            raise InputError(
                f"band_hz=({lo_hz:g}, {hi_hz:g}) lies outside the data {f[0]:.6g}..{f[-1]:.6g} Hz",
                self.source or None)
        keep = (f >= lo_hz) & (f <= hi_hz)
        if keep.sum() < 2:
            raise InputError(f"band {lo_hz:g}..{hi_hz:g} Hz holds {int(keep.sum())} lines",
                             self.source or None)
        return self._lines(keep)
