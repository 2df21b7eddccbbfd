"""The modal analysis of an FRF set (``pipeline modal``): poles from the stabilization diagram,
chosen automatically, refined by the global maximum-likelihood fit; per mode f_n, zeta and the
mode shape with 95 % intervals, its complexity, and the AutoMAC of the shapes.

Shapes come from the fit's residues (:mod:`pipeline.modal.residues`): scaled by the largest
for one reference, a weighted rank-one fit over several. References that share no response
cannot be scaled against each other; there the reference that excites the mode most gives its
shape alone. A set whose settings state a window on random data has the chain taken out of its
poles, and where it states segment, overlap and averages its f_n and zeta intervals come from
sets simulated through the chain (:mod:`pipeline.modal.leakage`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.special import chdtri

from pipeline import poles
from pipeline.errors import InputError
from pipeline.modal import lscf, plscf
from pipeline.modal.frfset import FRFSet
from pipeline.modal.globalfit import SetModel, added_drop, fit_set, line_weights, natural
from pipeline.modal.leakage import ModeCorrection, window_correction
from pipeline.modal.residues import ShapeValue, combined_shape, shape_values
from pipeline.modal.shapes import mac_matrix, mpc, mpd_deg
from pipeline.records import Geometry

#: Highest LSCF model order of the stabilization diagram by default.
MAX_ORDER = 40


@dataclass(frozen=True)
class ModalMode:
    """One mode of the set (Hz; 95 % intervals)."""

    fn_hz: float
    fn_ci95_hz: tuple[float, float]
    zeta: float
    zeta_ci95: tuple[float, float]
    shape: tuple[ShapeValue, ...]
    reference: str
    mpc: float
    mpd_deg: float
    stable_orders: int

    def to_dict(self) -> dict:
        """The mode as ``pipeline modal --json`` lists it.

        Returns
        -------
        dict
            The mode as ``pipeline modal --json`` lists it (fn_hz, zeta, intervals, shape, MPC, MPD, correlation).
        """
        return {"fn_hz": self.fn_hz, "fn_ci95_hz": list(self.fn_ci95_hz), "zeta": self.zeta,
                "zeta_ci95": list(self.zeta_ci95), "shape": [s.to_dict() for s in self.shape],
                "reference": self.reference, "mpc": self.mpc, "mpd_deg": self.mpd_deg,
                "stable_orders": self.stable_orders}


@dataclass(frozen=True)
class ModalResult:
    """Outcome of :func:`modal_analysis`."""

    modes: tuple[ModalMode, ...]
    mac: np.ndarray
    n_frf: int
    #: the references the set was measured with (a roving hammer's excitation points, which
    #: the analysis takes as responses by reciprocity)
    n_references: int
    band_hz: tuple[float, float]
    selection: str
    frf_correlation: tuple[float, ...]
    chi2_reduced: float
    misfit: str
    noise: str
    form: str
    sources: tuple[str, ...]
    #: every pole of the stabilization diagram: (order, f_n Hz, zeta, stability code)
    diagram: tuple[tuple[int, float, float, str], ...] = ()
    #: the lines of the band (Hz) and the fitted model of each FRF on them, in the records' own
    #: form (``--uff`` writes them as synthesized FRFs)
    freq_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    synthesized: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), complex))
    #: the test's nodes and lines, where a file of the set has them
    geometry: Geometry | None = None
    #: the points the shapes are over: "response" (the responses measured), or "excitation" (a
    #: roving hammer's excitation points, by reciprocity)
    shape_over: str = "response"
    #: the window taken out of the poles ("" where none was), and per mode what was removed
    #: and where its intervals come from (:mod:`pipeline.modal.leakage`)
    window: str = ""
    window_bias: tuple[ModeCorrection, ...] = ()
    #: the analyst's choice of columns, where one was made
    picks: lscf.Picks | None = None
    #: (f_n Hz, zeta) of the poles fitted beyond the lines (modes outside the band whose tails
    #: the lines hold: :func:`_add_beyond`), in the model, not among the modes
    beyond: tuple[tuple[float, float], ...] = ()
    #: the fitted model (at the poles fitted to the lines, before a window's correction), as
    #: the JSON carries it: ``model.synthesize(freq_hz)`` is `synthesized`
    model: SetModel | None = None

    def to_dict(self) -> dict:
        """The result as ``pipeline modal --json`` writes it.

        Returns
        -------
        dict
            The result as ``pipeline modal --json`` writes it: modes, MAC, the stabilization
            evidence, the set's size, and the fitted model (``model``: its poles and each
            FRF's parameters, :class:`~pipeline.modal.globalfit.SetModel`, from which the
            synthesized FRFs are computed anywhere).
        """
        return {"method": "modal", "modes": [m.to_dict() for m in self.modes],
                "mac": np.round(self.mac, 6).tolist(), "n_frf": self.n_frf,
                "n_references": self.n_references, "band_hz": list(self.band_hz),
                "selection": self.selection, "frf_correlation": list(self.frf_correlation),
                "chi2_reduced": self.chi2_reduced, "misfit": self.misfit, "noise": self.noise,
                "form": self.form, "sources": list(self.sources), "shape_over": self.shape_over,
                "stabilization": [{"order": o, "fn_hz": f, "zeta": z, "code": c}
                                  for o, f, z, c in self.diagram],
                "geometry": None if self.geometry is None else self.geometry.to_dict(),
                **({"chain": {"window": self.window, "modes": [
                    {"fn_bias_hz": b.fn_bias_hz, "zeta_bias": b.zeta_bias,
                     "interval": "the fit's scatter over sets simulated through the chain"
                     if b.zeta_half is not None else "the fit's covariance"}
                    for b in self.window_bias]}}
                   if self.window else {}),
                **({"chosen_by_hand": self.picks.to_dict()} if self.picks else {}),
                **({"poles_beyond_band": [{"fn_hz": f, "zeta": z} for f, z in self.beyond]}
                   if self.beyond else {}),
                **({"model": self.model.to_dict()} if self.model is not None else {})}


#: A candidate mode is added where the chi-square falls beyond this quantile of the chi-square
#: of its added parameters (a likelihood-ratio test; spurious poles do not pass it).
ADD_LEVEL = 1e-4
#: The leak terms' likelihood-ratio test level (:func:`_add_leak`).
LEAK_LEVEL = 1e-4
#: Candidates tried: clusters with stable poles at this many orders at least, then up to
#: ADD_MAX_RESIDUAL poles where the residuals' weighted power peaks.
ADD_MIN_ORDERS = 3
ADD_MAX_RESIDUAL = 3


#: A candidate within this share of a chosen column's half-power half-bandwidth (zeta f_n), or
#: within DUPLICATE_LINES line spacings, of it is that mode again, not tried.
DUPLICATE_SHARE, DUPLICATE_LINES = 0.25, 2


def _duplicate(cand: lscf.Cluster, clusters: list, df_hz: float) -> bool:
    """Whether a candidate is a mode the fit has already: within DUPLICATE_SHARE x zeta f_n of
    a chosen column, or within DUPLICATE_LINES line spacings of it (two poles the lines do
    not separate). A fixed 1 % (the diagram's frequency stability) never let a mode 0.6 % from
    another be tried, and the pair was fitted as one mode between the two (measured against
    the fitted pole, which such a merged fit moves to the middle, the other column was within
    it). The lines' rule keeps a measured beam's lightly damped modes (zeta 2e-4, 1 Hz lines)
    from being split into poles 0.2-0.4 Hz apart, each lowering the chi-square beyond any
    chance level by the model error of a measured mode."""
    return any(abs(cand.fn_hz - c.fn_hz) < max(DUPLICATE_SHARE * c.zeta * c.fn_hz,
                                               DUPLICATE_LINES * df_hz) for c in clusters)


def _fell(drop: float, limit: float, level: float, df: int) -> str:
    """A likelihood-ratio test's evidence in words."""
    return (f"the chi-square fell by {drop:.4g}, beyond {limit:.4g}, its {1 - level:.2%} level "
            f"for {df} parameters")


def _add_missed(sub: FRFSet, clusters: list, fit, others: list, evidence: str, weights,
                picks: lscf.Picks | None = None):
    """Modes the diagram holds too weakly for the selection (a weakly excited mode is stable at
    fewer orders, or at none where each FRF alone is too noisy), added while the fit shows lack
    of fit and each lowers the chi-square beyond chance: a likelihood-ratio test of the pole and
    its residues (2 + 2 n_frf parameters). Candidates: the diagram's other clusters, then the
    peak of the residuals' weighted power summed over the set; none near a frequency the
    analyst dropped."""
    added, spacing = [], float(sub.freq_hz[1] - sub.freq_hz[0])

    def attempt(candidates, where: str) -> None:
        nonlocal clusters, fit
        for cand in candidates:
            if not fit.misfit:
                return
            if _duplicate(cand, clusters, spacing) or (picks is not None and
                                                        picks.dropped(cand.fn_hz)):
                continue
            trial_clusters = sorted(clusters + [cand], key=lambda c: c.fn_hz)
            try:
                trial = fit_set(sub, np.array([c.start.lam for c in trial_clusters]),
                                terms=fit.terms, weights=weights)
            except InputError:
                continue
            df = 2 + 2 * sub.n_frf
            drop = fit.cost - trial.cost
            # correlated lines: the drop is variance_factor times a chi-square under chance
            limit = float(chdtri(df, ADD_LEVEL)) * trial.chi2_reduced * trial.variance_factor
            if drop > limit:
                clusters, fit = trial_clusters, trial
                stable = f", stable at {len(cand.orders)} orders" if cand.orders else ""
                added.append(f"{cand.fn_hz:.5g} Hz (from {where}{stable}; "
                             f"{_fell(drop, limit, ADD_LEVEL, df)})")

    attempt([c for c in others if len(c.orders) >= ADD_MIN_ORDERS], "the set's diagram")
    for _ in range(ADD_MAX_RESIDUAL):
        if not fit.misfit:
            break
        # what the fitted modes leave: a weak mode, too noisy in any one FRF for the diagram,
        # stands out in the weighted residual power summed over the set; a pole there, damped
        # as the modes found, starts the test
        excess = uniform_filter1d(np.sum(np.abs(sub.g - fit.model) ** 2 / sub.sigma ** 2, axis=0),
                                  5, mode="nearest")
        f0 = float(sub.freq_hz[int(np.argmax(excess))])
        z0 = float(np.median([-lam.real / abs(lam) for lam in fit.lam]))
        start = lscf.Pole(0, f0, z0, "o", np.zeros(sub.n_frf))
        before = len(added)
        attempt([lscf.Cluster(f0, z0, 0, (), start)], "the residuals' largest excess")
        if len(added) == before:
            break
    if added:
        evidence += "; added by the likelihood-ratio test of the global fit: " + ", ".join(added)
    return clusters, fit, evidence


#: Where a mode outside the band is tried as a pole beyond the lines (:func:`_add_beyond`): the
#: starts, as shares of the band's width beyond its edge.
BEYOND_STARTS = (0.1, 0.25, 0.5)


def _add_beyond(sub: FRFSet, fit, weights) -> tuple:
    """A mode just outside the band as a pole beyond the lines, on the side the leak test
    points to: the pole (started BEYOND_STARTS of the band's width past its edge, the best of
    the fits that stay beyond it) is kept where it lowers the chi-square beyond chance (a
    likelihood-ratio test of its 2 + 2 n_frf parameters at :data:`LEAK_LEVEL`). The leak
    terms, a power series of the tail, left a weak mode 4 Hz below a strong one above a 25-42
    Hz band 2.5 standard errors biased in zeta, its shapes covering 72 %; the pole, fitted at
    the strong mode's 46.00 Hz, took the weak mode's scatter to its bound. Returns the fit and
    the evidence."""
    from pipeline.damping.fit import LEAK_POWERS

    notes = []
    width = float(sub.freq_hz[-1] - sub.freq_hz[0])
    zeta = float(np.median(poles.natural(fit.lam)[1]))
    limit_terms = float(chdtri(2 * len(LEAK_POWERS) * sub.n_frf, LEAK_LEVEL))
    limit_pole = float(chdtri(2 + 2 * sub.n_frf, LEAK_LEVEL))
    for side, edge, sign in (("upper", sub.freq_hz[-1], 1), ("lower", sub.freq_hz[0], -1)):
        drop, = added_drop(sub, fit.lam, fit.terms, [tuple((side, p) for p in LEAK_POWERS)],
                           fit.model, fit.gram, weights)
        if drop <= limit_terms * fit.chi2_reduced * fit.variance_factor:
            continue  # no tail on this side
        best = None
        for share in BEYOND_STARTS:
            f0 = float(edge + sign * share * width)
            if f0 <= 0:
                continue
            start = complex(poles.pole_rad_s(2 * np.pi * f0, zeta))
            try:
                trial = fit_set(sub, np.append(fit.lam, start), terms=fit.terms,
                                weights=weights, n_outside=fit.n_outside + 1)
            except InputError:
                continue
            if best is None or trial.cost < best.cost:
                best = trial
        if best is None:
            continue
        limit = limit_pole * best.chi2_reduced * best.variance_factor
        if fit.cost - best.cost > limit:
            f_fit = float(abs(best.lam[-1]) / (2 * np.pi))
            notes.append(f"a mode {'above' if side == 'upper' else 'below'} the band fitted as a "
                         f"pole beyond its lines at {f_fit:.5g} Hz "
                         f"({_fell(fit.cost - best.cost, limit, LEAK_LEVEL, 2 + 2 * sub.n_frf)})")
            fit = best
    return fit, "; ".join(notes)


def _moved(clusters: list, fit) -> str:
    """The columns the global fit moved beyond the diagram's frequency stability, named with
    where the modes returned are (the evidence named a column at 4.61 Hz for a mode the fit
    put at 8.0 Hz)."""
    fn = poles.natural(fit.lam[:len(clusters)])[0] / (2 * np.pi)
    moved = [f"the column at {c.fn_hz:.5g} Hz at {f:.5g} Hz" for c, f in zip(clusters, fn)
             if abs(f - c.fn_hz) > lscf.STABLE_FREQ * c.fn_hz]
    return "; fitted elsewhere than their columns: " + ", ".join(moved) if moved else ""


def _tails(sub: FRFSet, fit, weights) -> tuple:
    """The modes outside the band that the lines see: a pole beyond them where the set holds
    one (:func:`_add_beyond`), then the leak terms (:func:`_add_leak`). Returns the fit and
    the evidence."""
    fit, beyond = _add_beyond(sub, fit, weights)
    fit, leak = _add_leak(sub, fit, weights)
    return fit, "; ".join(filter(None, (beyond, leak)))


def _add_leak(sub: FRFSet, fit, weights) -> tuple:
    """The single-FRF fit's leak terms (:data:`pipeline.damping.fit.LEAK_POWERS`, on the
    side a mode just outside the band leaks in from) in every FRF, where they lower the
    chi-square beyond chance: a likelihood-ratio test of their 2 x len(LEAK_POWERS) x n_frf
    parameters at :data:`LEAK_LEVEL`, with the poles held where the fit put them (a drop that
    the poles' freedom could only enlarge), then the fit repeated with them. The side that
    lowers it more is taken, then the other side is tested. Tested whether or not the residuals
    look correlated: a leak biases the modes near the edge before the whiteness test sees it.
    Returns the fit and the evidence."""
    from pipeline.damping.fit import LEAK_POWERS

    df = 2 * len(LEAK_POWERS) * sub.n_frf
    notes = []
    for _ in range(2):
        sides = [s for s in ("upper", "lower") if all(t[0] != s for t in fit.terms)]
        if not sides:
            break
        drops = dict(zip(sides, added_drop(sub, fit.lam, fit.terms, [
            tuple((s, p) for p in LEAK_POWERS) for s in sides], fit.model, fit.gram, weights)))
        side = max(drops, key=drops.get)
        limit = float(chdtri(df, LEAK_LEVEL)) * fit.chi2_reduced * fit.variance_factor
        if drops[side] <= limit:
            break
        try:
            trial = fit_set(sub, fit.lam, terms=fit.terms + tuple((side, p) for p in LEAK_POWERS),
                            weights=weights, n_outside=fit.n_outside)
        except InputError:
            break
        notes.append(f"{side} residual terms of powers {', '.join(map(str, LEAK_POWERS))} in "
                     f"every FRF (a mode leaking in from {'above' if side == 'upper' else 'below'}"
                     f" the band; {_fell(fit.cost - trial.cost, limit, LEAK_LEVEL, df)})")
        fit = trial
    return fit, "; ".join(notes)


def _roving_hammer(fs: FRFSet) -> str:
    """Why the set's shapes are over its references, or "": a set of one response and several
    references is a roving-hammer test, whose FRF from the hammer at j to the accelerometer at
    i is, by Maxwell-Betti reciprocity, the FRF from i to j; its modes' shapes are over the
    excitation points (over its one response each would be a single value, every MAC 1)."""
    responses = {(c.node, c.direction, c.name) for c in fs.responses}
    references = {(c.node, c.direction, c.name) for c in fs.references}
    if len(responses) == 1 and len(references) > 1:
        return (f"one response ({fs.responses[0].name}) over {len(references)} references, a "
                "roving hammer: the shapes are over the excitation points, by reciprocity "
                "(H_ij = H_ji)")
    return ""


def _simulated(mode: ModalMode, c: ModeCorrection) -> ModalMode:
    """`mode` at the values the chain's simulation left, with its intervals (`mode` itself where
    the set was not simulated)."""
    if c.zeta_half is None:
        return mode
    return replace(mode, fn_hz=c.fn_hz, zeta=c.zeta,
                   fn_ci95_hz=(c.fn_hz - c.fn_half_hz, c.fn_hz + c.fn_half_hz),
                   zeta_ci95=(c.zeta - c.zeta_half, c.zeta + c.zeta_half))


def _mode(sub, fit, r: int, refs: dict, n_orders: int):
    """Mode `r` of the global fit with its intervals and shape (combined over the references
    where there are several, else from the reference that excites it most), and the shape's
    vector."""
    fn, zeta, se_f, se_z = natural(fit.lam[r], fit.lam_cov[2 * r:2 * r + 2, 2 * r:2 * r + 2])
    combined = combined_shape(sub, fit, r, refs) if len(refs) > 1 else None
    if combined is not None:
        shape, vec = combined
        ref = (f"combined over {len(refs)} references (rank-one fit of the residues): "
               + ", ".join(sub.references[rows[0]].name for rows in refs.values()))
    else:  # the reference that excites mode r most gives its shape
        rows = max(refs.values(), key=lambda rows: float(np.sum(
            np.abs(fit.theta[rows, 2 * r] + 1j * fit.theta[rows, 2 * r + 1]))))
        shape, vec = shape_values(sub, fit, r, rows)
        ref = sub.references[rows[0]].name
    return ModalMode(fn, (fn - fit.t95 * se_f, fn + fit.t95 * se_f), zeta,
                     (zeta - fit.t95 * se_z, zeta + fit.t95 * se_z), tuple(shape), ref,
                     mpc(vec), mpd_deg(vec), n_orders), vec


def _noise_text(sub: FRFSet, fit) -> str:
    """How the set's line noise was obtained, and what the window's correlated lines did to
    the fit's covariances and tests."""
    noise = "; ".join(sorted(set(sub.noise)))
    if fit.lag > 1:
        noise += (f"; the window correlates the lines' errors over {fit.lag - 1} neighbours: "
                  f"covariances and likelihood-ratio tests x{fit.variance_factor:.3g}, "
                  f"whiteness tested {fit.lag} lines apart")
    return noise


def _without_one(sub: FRFSet, clusters: list, weights, picks, failure: InputError):
    """The global fit of the chosen columns but one, where the fit of all of them failed (a
    pole left the band, or ran off damped): the column nearest an end of the band first, never
    one the analyst kept. Beside a strong mode above a 25-42 Hz band, a column at 25.2 Hz was
    chosen in 3.4 % of the bench's draws and the fit ran off with it (to 155 or 309 Hz), which
    refused the band; without it the weak mode is fitted and the strong one's tail is tested
    as a pole beyond the lines (:func:`_tails`).
    Returns (clusters, fit, evidence); raises `failure` (the fit of all) where none succeeds."""
    lo, hi = float(sub.freq_hz[0]), float(sub.freq_hz[-1])
    order = sorted(range(len(clusters)),
                   key=lambda k: min(clusters[k].fn_hz - lo, hi - clusters[k].fn_hz))
    for k in order:
        if picks is not None and picks.kept(clusters[k].fn_hz):
            continue
        rest = clusters[:k] + clusters[k + 1:]
        try:
            fit = fit_set(sub, np.array([c.start.lam for c in rest]), weights=weights)
        except InputError:
            continue
        return rest, fit, (f"; the column at {clusters[k].fn_hz:.5g} Hz left out: the global "
                           f"fit of every chosen column failed with it ({failure.message})")
    raise failure


def _chosen(sub: FRFSet, diagram: list, n_modes: int | None, picks, weights):
    """The modes of the diagram (:func:`pipeline.modal.lscf.select`, with the analyst's
    `picks` on top) and their global fit, with the modes the likelihood-ratio test adds where
    `n_modes` is not given: (clusters, fit, evidence)."""
    clusters, evidence, others = lscf.select(diagram, n_modes, lscf.resolved(sub.freq_hz))
    if picks is not None:
        clusters, others, note = lscf.picked(diagram, clusters, others, picks)
        evidence += f"; {note}" if note else ""
    try:
        fit = fit_set(sub, np.array([c.start.lam for c in clusters]), weights=weights)
    except InputError as err:
        if n_modes is not None or len(clusters) < 2:
            raise
        clusters, fit, note = _without_one(sub, clusters, weights, picks, err)
        evidence += note
    if n_modes is None:  # a weak mode first: leak terms near its side would hide it
        clusters, fit, evidence = _add_missed(sub, clusters, fit, others, evidence, weights,
                                              picks)
    return clusters, fit, evidence


def _diagram(sub: FRFSet, max_order: int) -> tuple[list, str]:
    """The stabilization diagram: poly-reference LSCF where every response is measured against
    each of several references, the common-denominator LSCF otherwise; and, for the evidence,
    which."""
    matrix = plscf.grid(sub)
    if matrix is None:
        return lscf.poles(sub, max_order), ""
    return plscf.poles(sub, max_order, matrix), (
        f"; the diagram's poles by poly-reference LSCF over the {matrix.n_i} "
        f"{'responses' if matrix.transposed else 'references'} (every response against each "
        "reference)")


def modal_analysis(fs: FRFSet, band_hz: tuple[float, float] | None = None, *,
                   n_modes: int | None = None, max_order: int | None = None,
                   picks: lscf.Picks | None = None) -> ModalResult:
    """Poles, damping and mode shapes of the FRF set `fs` in `band_hz`.

    Parameters
    ----------
    fs : FRFSet
        The set (:func:`pipeline.modal.frfset.read_set`).
    band_hz : (float, float), optional
        Analysis band, Hz (default: every line).
    n_modes : int, optional
        The number of modes; chosen from the stabilization diagram where not given.
    max_order : int, optional
        Highest LSCF model order of the diagram (even; default :data:`MAX_ORDER`).
    picks : Picks, optional
        The analyst's choice on top of the automatic one (or of `n_modes`): columns kept and
        dropped by frequency (:func:`pipeline.modal.lscf.picked`); the likelihood-ratio test
        adds no mode near a dropped one.

    Returns
    -------
    ModalResult
        Modes with intervals, shapes, MAC and the stabilization diagram.

    Raises
    ------
    InputError
        No stable poles, fewer clusters than `n_modes`, or a fit that the set does not support.

    Examples
    --------
    >>> from pipeline import read_set, modal_analysis
    >>> res = modal_analysis(read_set(["raw/6.3/roving_modes1-3.uff"]), (0.5, 12.0))
    >>> [f"{m.fn_hz:.3f}" for m in res.modes]
    ['1.380', '7.600', '9.092']
    """
    max_order = MAX_ORDER if max_order is None else max_order
    if n_modes is not None and n_modes < 1:
        raise InputError(f"{n_modes=} must be at least 1")
    if max_order < 4 or max_order % 2:
        raise InputError(f"{max_order=} must be an even number of at least 4")
    sub = fs.band(*band_hz) if band_hz else fs
    # the references the set was measured with (a roving hammer's are analysed as responses)
    n_measured_refs = len({(c.node, c.direction, c.name) for c in sub.references})
    roving, measured = _roving_hammer(sub), sub
    if roving:
        sub = replace(sub, responses=sub.references, references=sub.responses)
    if n_modes is not None and 2 * n_modes > max_order:
        max_order = 2 * n_modes + 10
    diagram, estimator = _diagram(sub, max_order)
    weights = line_weights(sub)  # the lines' weights, once for every fit of the set
    clusters, fit, evidence = _chosen(sub, diagram, n_modes, picks, weights)
    fit, leak = _tails(sub, fit, weights)
    set_model = SetModel.of(fit, sub)
    fit, window, corrections = window_correction(measured, fit)
    evidence = f"{len(clusters)} mode(s): {evidence}" + (f"; {leak}" if leak else "") + \
        (f"; {roving}" if roving else "") + _moved(clusters, fit) + estimator
    at = sub.matrix()  # the FRFs of each reference
    refs = {j: [int(o) for o in sorted(at[at[:, j] >= 0, j])] for j in range(at.shape[1])}
    modes, vectors = [], []
    for r, cluster in enumerate(clusters):
        mode, vec = _mode(sub, fit, r, refs, len(cluster.orders))
        modes.append(_simulated(mode, corrections[r]) if corrections else mode)
        vectors.append(vec)
    g, model = sub.g, fit.model
    corr = tuple(float(abs(np.vdot(model[o], g[o])) ** 2 /
                       (np.vdot(g[o], g[o]).real * np.vdot(model[o], model[o]).real))
                 for o in range(sub.n_frf))
    noise = _noise_text(sub, fit)
    same_rows = len({len(v) for v in vectors}) == 1
    return ModalResult(tuple(modes), mac_matrix(vectors) if same_rows else np.full(
        (len(vectors),) * 2, np.nan), sub.n_frf, n_measured_refs,
        (float(sub.freq_hz[0]), float(sub.freq_hz[-1])), evidence, corr, fit.chi2_reduced,
        fit.misfit, noise, sub.form, sub.sources,
        tuple((p.order, p.fn_hz, p.zeta, p.code) for order in diagram for p in order),
        sub.freq_hz, model * (2j * np.pi * sub.freq_hz) ** sub.order, sub.geometry,
        "excitation" if roving else "response", window, corrections[:len(clusters)], picks,
        tuple((float(wn / (2 * np.pi)), float(z))
              for wn, z in zip(*poles.natural(fit.lam[len(clusters):]))), set_model)
