"""Output-only (operational) modal analysis of ambient response records (``pipeline oma``):
covariance-driven SSI over model orders (:mod:`pipeline.modal.ssi`), the physical poles chosen
from its stabilization diagram as :func:`pipeline.modal.analysis.modal_analysis` chooses them,
and per mode f_n, zeta and the shape with 95 % intervals from the first-order covariance of the
estimate over the record's blocks.

Each mode is taken at the lowest order of its cluster where its estimate has settled
(:func:`_best_member`): at the orders where a mode just enters it is biased, and at orders past
the system's the trailing singular values are close together, a small perturbation turns the
subspace, and the first-order covariance over-states the scatter (twice, in a 3-DOF trial at
order 24 of 6).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.signal import csd, decimate

from pipeline.errors import InputError
from pipeline.inference import t95
from pipeline.modal import efdd, lscf, ssi
from pipeline.modal.analysis import ModalMode
from pipeline.modal.residues import shape_value
from pipeline.modal.shapes import mac, mac_matrix, mpc, mpd_deg
from pipeline.records import Geometry, TimeRecord

#: Highest SSI model order of the stabilization diagram by default. Orders past twice the modes
#: are needed: SSI orders its states by their share of the correlations, and a weak mode (a low
#: one in acceleration) enters after every strong one in and out of the band. In a 16-DOF trial
#: the modes at 1.9 and 2.3 Hz entered at order 34 and were stable at 3 of 20 orders up to 40.
MAX_ORDER = 80
#: Blocks the record is cut into for the estimate's covariance by default, and the fewest.
N_BLOCKS, MIN_BLOCKS = 20, 5
#: Decay times 1 / (zeta omega_n) of the slowest mode a block must hold, or neighbouring blocks
#: correlate: in a 3-DOF trial at zeta 0.003 (40 draws), blocks of 2.5 decay times covered zeta
#: at 89 %, of 10 at 95 %.
BLOCK_DECAYS = 10
#: Samples a block must hold per block row of the Hankel matrix at least (a block 10 times the
#: longest lag, 2i - 1).
MIN_BLOCK_SAMPLES = 20
#: The largest Hankel matrix (rows = channels x block rows) the default block rows make.
MAX_HANKEL_ROWS = 600


@dataclass(frozen=True)
class OMAResult:
    """Outcome of :func:`oma_analysis`."""

    modes: tuple[ModalMode, ...]
    mac: np.ndarray
    n_channels: int
    band_hz: tuple[float, float]
    selection: str
    sources: tuple[str, ...]
    fs_hz: float
    decimation: int
    duration_s: float
    block_rows: int
    n_blocks: int
    refused: tuple[str, ...] = ()
    #: every pole of the stabilization diagram: (order, f_n Hz, zeta, stability code)
    diagram: tuple[tuple[int, float, float, str], ...] = ()
    singular_values: tuple[float, ...] = ()
    geometry: Geometry | None = None
    picks: lscf.Picks | None = None
    #: the singular values of the responses' spectral density matrix in the band (singular
    #: value by line, largest first; the first three in to_dict, for the figure) and their unit
    psd_freq_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    psd_sv: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    psd_unit: str = ""
    #: what the user must see beside the modes (``BLOCKS``: blocks too short for the intervals)
    flags: tuple[str, ...] = ()
    #: the frequency domain decomposition at each mode, a cross-check
    fdd: tuple[FDDCheck, ...] = ()
    #: ``"ssi-cov"`` or ``"fdd"`` (EFDD), and how its intervals were made
    estimator: str = "ssi-cov"
    interval: str = ""
    #: EFDD's bell of each mode (the lines its first singular vector holds), Hz
    bells_hz: tuple[tuple[float, float], ...] = ()

    def to_dict(self) -> dict:
        """The result as ``pipeline oma --json`` writes it.

        Returns
        -------
        dict
            Modes as ``pipeline modal --json`` lists them, the MAC, the stabilization diagram
            and the estimate's settings.
        """
        return {"method": "oma", "estimator": self.estimator,
                "modes": [m.to_dict() for m in self.modes],
                "mac": np.round(self.mac, 6).tolist(), "n_channels": self.n_channels,
                "band_hz": list(self.band_hz), "selection": self.selection,
                "refused": list(self.refused), "sources": list(self.sources),
                "fs_hz": self.fs_hz, "decimation": self.decimation,
                "duration_s": self.duration_s, "block_rows": self.block_rows,
                "n_blocks": self.n_blocks,
                "interval": self.interval or f"first-order covariance over {self.n_blocks} "
                            f"blocks, Student t with {self.n_blocks - 1} degrees of freedom",
                "stabilization": [{"order": o, "fn_hz": f, "zeta": z, "code": c}
                                  for o, f, z, c in self.diagram],
                "singular_values": list(self.singular_values), "flags": list(self.flags),
                "fdd": [c.to_dict() for c in self.fdd],
                "psd": {"freq_hz": self.psd_freq_hz.tolist(), "unit": self.psd_unit,
                        "singular_values": [np.round(v, 9).tolist() for v in self.psd_sv[:3]]},
                "geometry": None if self.geometry is None else self.geometry.to_dict(),
                **({"bells_hz": [list(b) for b in self.bells_hz],
                    "bell_mac": efdd.MAC_BELL[0]} if self.bells_hz else {}),
                **({"chosen_by_hand": self.picks.to_dict()} if self.picks else {})}


def _responses(records: Sequence[TimeRecord]) -> tuple[np.ndarray, float]:
    """The records as one array (channels by samples, over the samples they share) and their
    sampling rate, checked: one rate, simultaneous, one quantity."""
    if not records:
        raise InputError("no response channel to analyse")
    first = records[0]
    for r in records[1:]:
        if abs(r.dt_s - first.dt_s) > 1e-9 * first.dt_s:
            raise InputError(f"channel {r.channel.name!r} is sampled at {r.fs_hz:.6g} Hz and "
                             f"{first.channel.name!r} at {first.fs_hz:.6g} Hz: an output-only "
                             "analysis needs simultaneous samples", r.source or None)
        if abs(r.t0_s - first.t0_s) > 0.5 * first.dt_s:
            raise InputError(f"channel {r.channel.name!r} starts at {r.t0_s:.6g} s and "
                             f"{first.channel.name!r} at {first.t0_s:.6g} s: the channels "
                             "must be recorded together", r.source or None)
    quantities = sorted({r.channel.quantity for r in records})
    if len(quantities) > 1:
        raise InputError(f"the channels measure {', '.join(quantities)}: a shape over "
                         "different quantities has no meaning; name channels of one quantity")
    n = min(r.values.size for r in records)
    return np.stack([r.values[:n] for r in records]), first.fs_hz


def _decimated(y: np.ndarray, fs_hz: float, band_hz) -> tuple[np.ndarray, float, int]:
    """`y` decimated (zero-phase FIR, factors of at most 10) to about 4 x the band's top."""
    q = 1 if band_hz is None else int(fs_hz // (4 * band_hz[1]))
    done = 1
    while q // done >= 2:
        step = min(10, q // done)
        y = decimate(y, step, ftype="fir", zero_phase=True, axis=1)
        done *= step
    return y, fs_hz / done, done


@dataclass(frozen=True)
class FDDCheck:
    """Frequency domain decomposition at one SSI mode: the peak of the first singular value of
    the spectral density matrix within two half-power bandwidths of f_n, and the MAC of its
    first singular vector there with the SSI shape (Brincker, Zhang and Andersen 2001)."""

    fn_hz: float
    mac: float

    def to_dict(self) -> dict:
        """The check as ``pipeline oma --json`` lists it.

        Returns
        -------
        dict
            ``{"fn_hz", "mac"}``.
        """
        return {"fn_hz": self.fn_hz, "mac": self.mac}


def _spectral(y: np.ndarray, fs_hz: float, band: tuple[float, float]):
    """The lines in `band` and the responses' cross-spectral density matrix on them (Welch,
    Hann, 50 % overlap, about 400 lines over the band and at least 15 averages), lines first."""
    df = (band[1] - band[0]) / 400
    n = min(2 ** int(np.ceil(np.log2(fs_hz / df))), 2 ** int(np.log2(y.shape[1] // 8)))
    f, g = csd(y[:, None, :], y[None, :, :], fs_hz, nperseg=n)
    inside = (f >= band[0]) & (f <= band[1])
    return f[inside], np.moveaxis(g[:, :, inside], -1, 0)


def _fdd(freq_hz: np.ndarray, g: np.ndarray, modes) -> tuple[FDDCheck, ...]:
    """The FDD cross-check of each mode (:class:`FDDCheck`)."""
    sv1 = np.linalg.svd(g, compute_uv=False)[:, 0]
    out = []
    for m in modes:
        half = max(4 * m.zeta * m.fn_hz, 2 * (freq_hz[1] - freq_hz[0]))
        near = np.flatnonzero(np.abs(freq_hz - m.fn_hz) <= half)
        if near.size == 0:
            continue
        k = near[int(np.argmax(sv1[near]))]
        u = np.linalg.svd(g[k])[0][:, 0]
        out.append(FDDCheck(float(freq_hz[k]), mac(u, [complex(c.re, c.im) for c in m.shape])))
    return tuple(out)


def _block_rows(n_ch: int, max_order: int, fs_hz: float, lo_hz: float) -> int:
    """Enough block rows for `max_order` and lags over half a period of `lo_hz`, within
    :data:`MAX_HANKEL_ROWS` rows where the order allows."""
    need = -(-(max_order + 2) // n_ch) + 1
    lag = int(np.ceil(fs_hz / (2 * lo_hz) - 1e-9))
    return max(need, min(lag, MAX_HANKEL_ROWS // n_ch))


def _best_member(diagram: list, cluster: lscf.Cluster, s: np.ndarray) -> lscf.Pole:
    """The cluster's settled pole: the lowest order whose f_n and zeta lie within the members'
    median absolute deviation of their medians. A mode enters the diagram biased, at the orders
    where it just fits (a weak one: zeta +17-20 % at its first orders in a 16-DOF trial), and
    past the system's order its covariance over-states the scatter (twice, at order 24 of 6 in
    a 3-DOF trial); the lowest settled order has neither."""
    members = []
    for order in diagram:
        near = [p for p in order if p.code == "s" and p.order in cluster.orders and
                abs(p.fn_hz - cluster.fn_hz) <= lscf.CLUSTER_CUT * cluster.fn_hz]
        if near:
            members.append(min(near, key=lambda p: abs(p.fn_hz - cluster.fn_hz)))
    if not members:
        return cluster.start
    fn, zeta = np.array([p.fn_hz for p in members]), np.array([p.zeta for p in members])
    dev_f, dev_z = np.abs(fn - np.median(fn)), np.abs(zeta - np.median(zeta))
    settled = (dev_f <= np.median(dev_f)) & (dev_z <= np.median(dev_z))
    return members[int(np.flatnonzero(settled)[0])] if settled.any() else cluster.start


def _unsupported(est: ssi.Estimate, dof: int) -> str:
    """Why the data do not support `est` as a mode ("" where they do). At orders past the
    system's, SSI fits poles to the correlations' sampling noise, and they are stable over
    orders too. Refused: a pole that a block's perturbation loses (it has no interval); one
    whose share of the correlations is within their scatter over the blocks (Student t at 95 %,
    :func:`pipeline.modal.ssi.presence`: noise poles read about 1, physical modes 10-18 in a
    3-DOF trial); one whose damping's 95 % interval reaches zero (in the same trial's 40 draws
    every noise pole had a standard error of zeta of 0.69-3.1 of it, every physical mode
    0.05-0.10)."""
    if est.cov is None:
        return (f"a block's perturbation of the Hankel matrix loses the pole at order "
                f"{est.order}, so it has no interval")
    if est.presence_t < t95(dof):
        return (f"its share of the correlations is not told from their scatter over the blocks "
                f"(t = {est.presence_t:.2g}): a pole fitted to the estimate's noise")
    se = float(np.sqrt(max(est.cov[1, 1], 0.0)))
    if est.zeta - t95(dof) * se <= 0:
        return (f"its damping's 95 % interval reaches zero (zeta {est.zeta:.3g} +- "
                f"{t95(dof) * se:.2g}): the data do not tell it from the estimate's noise")
    return ""


def _mode(est: ssi.Estimate, records, geometry, dof: int, n_orders: int) -> ModalMode:
    """A mode of :mod:`pipeline.modal.analysis`'s form from an SSI estimate."""
    t, se = t95(dof), np.sqrt(np.clip(np.diag(est.cov), 0, None)).tolist()
    n = len(records)
    ref = int(np.argmax(np.abs(est.shape)))
    shape = []
    for i, r in enumerate(records):
        hr, hi = (0.0, 0.0) if i == ref else (t * se[2 + i], t * se[2 + n + i])
        z = complex(est.shape[i])
        shape.append(shape_value(geometry, r.channel, z, (z.real - hr, z.real + hr),
                                 (z.imag - hi, z.imag + hi)))
    fn, zeta = est.fn_hz, est.zeta
    return ModalMode(fn, (fn - t * se[0], fn + t * se[0]), zeta,  # 95 %, Student t
                     (zeta - t * se[1], zeta + t * se[1]), tuple(shape),
                     f"output-only: SSI-cov order {est.order}, every channel a reference",
                     mpc(est.shape), mpd_deg(est.shape), n_orders)


def _checked(y: np.ndarray, fs_hz: float, band_hz, max_order: int, n_blocks: int | None):
    """The band (default: from where the blocks hold half a period's lags, up to 0.9 x the
    Nyquist frequency) and the refusals of settings the record cannot carry."""
    if max_order < 4 or max_order % 2:
        raise InputError(f"{max_order=} must be an even number of at least 4")
    if n_blocks is not None and n_blocks < MIN_BLOCKS:
        raise InputError(f"{n_blocks=} must be at least {MIN_BLOCKS} for the interval's "
                         "covariance")
    nyq = fs_hz / 2
    # by default the band starts where half a period's lags fit the blocks' length
    # (MIN_BLOCK_SAMPLES x the block rows), so that the default block rows do
    fit = y.shape[1] // (N_BLOCKS * MIN_BLOCK_SAMPLES)   # the most block rows the blocks hold
    lo, hi = band_hz if band_hz is not None else (fs_hz / (2 * max(fit, 1)), 0.9 * nyq)
    if band_hz is None and lo >= hi:
        raise InputError(f"the record's {y.shape[1]} samples are too few for an output-only "
                         f"analysis: {N_BLOCKS} blocks of {MIN_BLOCK_SAMPLES} x the block rows "
                         f"leave no band below the Nyquist frequency ({nyq:g} Hz)")
    if not 0 < lo < hi <= nyq:
        raise InputError(f"band {lo:g}..{hi:g} Hz must lie inside 0..{nyq:g} Hz (half the "
                         f"sampling rate {fs_hz:g} Hz)")
    return float(lo), float(hi)


def _hankel(y, fs_hz: float, i: int, n_blocks: int, n_order: int, source) -> ssi.Hankel:
    """The Hankel matrices, refused where a block is too short for its lags."""
    n_ch = y.shape[0]
    if n_ch * i < n_order + 2:
        raise InputError(f"block_rows={i} over {n_ch} channel(s) cannot carry order {n_order}:"
                         f" need at least {-(-(n_order + 2) // n_ch)}")
    if y.shape[1] // n_blocks < MIN_BLOCK_SAMPLES * i:
        raise InputError(f"the record's {y.shape[1]} samples at {fs_hz:.6g} Hz are too few for "
                         f"{n_blocks} blocks of {MIN_BLOCK_SAMPLES} x {i} block rows: record "
                         f"{n_blocks * MIN_BLOCK_SAMPLES * i / fs_hz:.4g} s at least, or raise "
                         "the band's low end or --block-rows (shorter lags)", source)
    return ssi.hankel(y, fs_hz, i, n_blocks)


def _blocks_for(duration_s: float, poles: list, given: int | None) -> tuple[int, str]:
    """The blocks for the intervals: :data:`N_BLOCKS` (or `given`), fewer where a block would
    be shorter than :data:`BLOCK_DECAYS` decay times 1 / (zeta omega_n) of the slowest mode,
    and a flag where even :data:`MIN_BLOCKS` are (or the given ones are) too short."""
    tau = max((1 / (p.zeta * 2 * np.pi * p.fn_hz) for p in poles), default=0.0)
    fit = int(duration_s // (BLOCK_DECAYS * tau)) if tau > 0 else N_BLOCKS
    n = given if given is not None else max(MIN_BLOCKS, min(N_BLOCKS, fit))
    if fit >= n:
        return n, ""
    return n, (f"BLOCKS: the {n} blocks of {duration_s / n:.4g} s hold fewer than "
               f"{BLOCK_DECAYS} decay times ({tau:.3g} s) of the slowest mode; neighbouring "
               "blocks correlate and the intervals may be too narrow (a longer record, or "
               f"{fit} blocks)")


#: A mode whose presence t (:func:`pipeline.modal.ssi.presence`) passes the 95 % test but is
#: below this is flagged WEAK: physical modes read 6-19 in every trial (the 3-DOF chain, the
#: bench's 16-DOF structure, the Y-structure's ambient test), noise poles about 1, and the one
#: stable noise pole returned (a 2-channel close pair, 1 draw in 10) 2.3.
WEAK_T = 4.0


def _modes_of(h, clusters, chosen, records, geometry, picks):
    """The chosen poles' estimates as modes, what was refused and why, and the WEAK flags."""
    modes, vectors, refused, weak = [], [], [], []
    for c, est in zip(clusters, ssi.estimates(h, chosen)):
        why = _unsupported(est, h.n_blocks - 1)
        kept = picks is not None and picks.kept(est.fn_hz)
        if why and not (kept and est.cov is not None):
            refused.append(f"{est.fn_hz:.5g} Hz: {why}")
            continue
        if why:
            refused.append(f"{est.fn_hz:.5g} Hz kept by hand, though {why}")
        modes.append(_mode(est, records, geometry, h.n_blocks - 1, len(c.orders)))
        vectors.append(est.shape)
        if est.presence_t < WEAK_T:
            weak.append(f"WEAK: {est.fn_hz:.5g} Hz: its share of the correlations is "
                        f"{est.presence_t:.2g} standard errors over their scatter (physical "
                        "modes read 6 or more): it may be a pole fitted to the estimate's noise")
    return modes, vectors, refused, weak


def _efdd_mode(est: efdd.Estimate, records, geometry) -> ModalMode:
    """A mode of :mod:`pipeline.modal.analysis`'s form from an EFDD estimate."""
    t = t95(est.n_blocks - 1)  # 95 %, Student t
    shape = [shape_value(geometry, r.channel, complex(z), (z.real - t * se.real,
                                                          z.real + t * se.real),
                         (z.imag - t * se.imag, z.imag + t * se.imag))
             for r, z, se in zip(records, est.shape, est.shape_se)]
    return ModalMode(est.fn_hz, (est.fn_hz - t * est.fn_se_hz, est.fn_hz + t * est.fn_se_hz),
                     est.zeta, (est.zeta - t * est.zeta_se, est.zeta + t * est.zeta_se),
                     tuple(shape), f"output-only: EFDD, bell {est.bell_hz[0]:.5g}.."
                     f"{est.bell_hz[1]:.5g} Hz, envelope fitted over {est.lags_s[0]:.3g}.."
                     f"{est.lags_s[1]:.3g} s", mpc(est.shape), mpd_deg(est.shape), 0)


#: Half-power half-widths (zeta f_n) about an EFDD mode within which SSI's modes nearest it
#: are counted: two there are a close pair that EFDD's one peak mixes.
CLOSE_WIDTHS = 10.0


def _close_pairs(records, y: np.ndarray, fs_hz: float, q: int, band: tuple[float, float],
                 found) -> tuple[str, ...]:
    """Flags for the EFDD modes that are close pairs: SSI-cov on the same records finds two
    modes or more nearer to one than to any other and within :data:`CLOSE_WIDTHS` half-power
    half-widths of it (on the bench's 16-DOF structure EFDD's single peak lay between the two
    modes of each pair 0.6-3 % apart, and its intervals covered neither; counted within 3
    half-widths, or inside the bell, whose singular vector turns from one mode's shape to the
    other's, the 3 % pair went unflagged in half the draws or more). SSI runs on EFDD's
    decimated records `y`, with its own defaults."""
    try:
        other = _ssi_analysis(records, y, fs_hz, q, band, None, MAX_ORDER, None, None, None,
                              None)
    except InputError as err:
        return (f"UNCHECKED: SSI-cov, which tells close modes apart, refused the records "
                f"({err.message}); a close pair would be one EFDD mode",)
    flags = []
    for e in found:
        near = [m.fn_hz for m in other.modes
                if abs(m.fn_hz - e.fn_hz) <= CLOSE_WIDTHS * e.zeta * e.fn_hz and
                min(found, key=lambda x: abs(x.fn_hz - m.fn_hz)) is e]
        if len(near) >= 2:
            flags.append(f"CLOSE: {e.fn_hz:.5g} Hz: SSI-cov finds {len(near)} modes nearest it "
                         f"within {CLOSE_WIDTHS:g} half-power half-widths ("
                         + ", ".join(f"{f:.5g}" for f in near) + " Hz); EFDD's one peak mixes "
                         "them, and its fn, zeta and intervals are neither's (--method ssi-cov)")
    return tuple(flags)


def _efdd_analysis(records, y: np.ndarray, fs_hz: float, q: int, band: tuple[float, float],
                   n_modes, n_blocks, picks, geometry) -> OMAResult:
    """:func:`oma_analysis` by EFDD (:mod:`pipeline.modal.efdd`) on the decimated `y`."""
    if n_blocks is not None and n_blocks < efdd.MIN_BLOCKS:
        raise InputError(f"{n_blocks=} must be at least {efdd.MIN_BLOCKS} for the jackknife")
    sp = efdd.spectra(y, fs_hz, band, n_blocks)
    nb = sp.blocks.shape[0]
    found, refused = efdd.modes(sp, n_modes, picks)
    if not found:
        why = f" ({'; '.join(refused[:3])})" if refused else ""
        raise InputError("no mode: no peak of the first singular value of the spectral density "
                         f"matrix in {band[0]:g}..{band[1]:g} Hz gives one{why}")
    modes = [_efdd_mode(e, records, geometry) for e in found]
    inside = (sp.freq_hz >= band[0]) & (sp.freq_hz <= band[1])
    return OMAResult(tuple(modes), mac_matrix([e.shape for e in found]), y.shape[0], band,
                     f"{len(modes)} mode(s): peaks of the first singular value "
                     f"{efdd.PROMINENCE_DB:g} dB or more above their surroundings",
                     tuple(dict.fromkeys(r.origin for r in records)), fs_hz, q,
                     y.shape[1] / fs_hz, 0, nb, tuple(refused), geometry=geometry, picks=picks,
                     psd_freq_hz=sp.freq_hz[inside],
                     psd_sv=np.linalg.svd(sp.g[inside], compute_uv=False).T,
                     psd_unit=f"({records[0].unit})^2/Hz",
                     flags=_close_pairs(records, y, fs_hz, q, band, found), estimator="fdd",
                     bells_hz=tuple(e.bell_hz for e in found),
                     interval=f"delete-one-block jackknife over {nb} blocks of the record's "
                              f"segments, Student t with {nb - 1} degrees of freedom")


#: The estimators of :func:`oma_analysis`.
METHODS = ("ssi-cov", "fdd")


def oma_analysis(records: Sequence[TimeRecord], band_hz: tuple[float, float] | None = None, *,
                 n_modes: int | None = None, max_order: int | None = None,
                 block_rows: int | None = None, n_blocks: int | None = None,
                 picks: lscf.Picks | None = None, geometry: Geometry | None = None,
                 method: str = "ssi-cov") -> OMAResult:
    """Poles, damping and mode shapes of simultaneous ambient response records.

    Parameters
    ----------
    records : sequence of TimeRecord
        The responses, one channel each, of one quantity, sampled together.
    band_hz : (float, float), optional
        The band, Hz; the records are decimated to about 4 x its top. Default: up to
        0.9 x the Nyquist frequency.
    n_modes : int, optional
        The number of modes; chosen from the stabilization diagram where not given.
    max_order : int, optional
        Highest model order (even; default :data:`MAX_ORDER`).
    block_rows : int, optional
        Block rows i of the Hankel matrix (lags 1 .. 2i - 1); default: enough for the order and
        for lags over half a period of the band's lowest frequency.
    n_blocks : int, optional
        Blocks the record is cut into for the intervals (default: :data:`N_BLOCKS`, fewer
        where a block would hold fewer than :data:`BLOCK_DECAYS` decay times of a mode).
    picks : Picks, optional
        The analyst's choice of columns on top of the automatic one.
    geometry : Geometry, optional
        The test's nodes, to place the shapes.
    method : {"ssi-cov", "fdd"}
        Covariance-driven SSI, or EFDD (:mod:`pipeline.modal.efdd`: the peaks of the spectral
        density matrix's first singular value, jackknife intervals over `n_blocks`; no
        diagram, `max_order` and `block_rows` unused).

    Returns
    -------
    OMAResult

    Raises
    ------
    InputError
        Channels not sampled together or of mixed quantities, a record too short for its
        blocks, or no stable pole in the band.

    Examples
    --------
    >>> from pipeline import oma_analysis
    >>> from pipeline.io import read_entries
    >>> recs = [e.record for e in read_entries("raw/6.3/ambient.uff") if e.kind == "time"]
    >>> res = oma_analysis(recs, (0.5, 12.0))
    >>> [f"{m.fn_hz:.2f}" for m in res.modes]
    ['1.38', '7.60', '9.09']
    """
    if method not in METHODS:
        raise InputError(f"method {method!r} is not one of {', '.join(METHODS)}")
    max_order = MAX_ORDER if max_order is None else max_order
    y, fs_hz = _responses(records)
    band = _checked(y, fs_hz, band_hz, max_order, n_blocks)
    y, fs_dec, q = _decimated(y, fs_hz, band_hz)
    if method == "fdd":
        return _efdd_analysis(records, y, fs_dec, q, band, n_modes, n_blocks, picks, geometry)
    return _ssi_analysis(records, y, fs_dec, q, band, n_modes, max_order, block_rows, n_blocks,
                         picks, geometry)


def _ssi_analysis(records, y: np.ndarray, fs_dec: float, q: int, band: tuple[float, float],
                  n_modes, max_order: int, block_rows, n_blocks, picks, geometry) -> OMAResult:
    """:func:`oma_analysis` by covariance-driven SSI on the decimated `y`."""
    i = block_rows or _block_rows(y.shape[0], max_order, fs_dec, band[0])
    source = records[0].source or None
    h = _hankel(y, fs_dec, i, n_blocks or N_BLOCKS, max_order, source)
    s = np.linalg.svd(h.mean, compute_uv=False)
    diagram = ssi.diagram(h, max_order, band)
    clusters, evidence, others = lscf.select(diagram, n_modes, band)
    if picks is not None:
        clusters, others, note = lscf.picked(diagram, clusters, others, picks)
        evidence += f"; {note}" if note else ""
    chosen = [_best_member(diagram, c, s) for c in clusters]
    nb, flag = _blocks_for(y.shape[1] / fs_dec, chosen, n_blocks)
    if nb != h.n_blocks:  # the same correlations, over fewer and longer blocks
        h = _hankel(y, fs_dec, i, nb, max_order, source)
    modes, vectors, refused, weak = _modes_of(h, clusters, chosen, records, geometry, picks)
    freq, g = _spectral(y, fs_dec, band)
    return OMAResult(tuple(modes), mac_matrix(vectors) if vectors else np.zeros((0, 0)),
                     y.shape[0], band, f"{len(modes)} mode(s): {evidence}",
                     tuple(dict.fromkeys(r.origin for r in records)), fs_dec, q,
                     y.shape[1] / fs_dec, i, nb, tuple(refused),
                     tuple((p.order, p.fn_hz, p.zeta, p.code) for o in diagram for p in o),
                     tuple(float(v) for v in s[:max_order + 2]), geometry, picks,
                     freq, np.linalg.svd(g, compute_uv=False).T, f"({records[0].unit})^2/Hz",
                     ((flag,) if flag else ()) + tuple(weak), _fdd(freq, g, modes))
