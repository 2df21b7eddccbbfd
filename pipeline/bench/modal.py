"""Modal analysis of FRF sets against the Cramér-Rao bound of the shared-pole model, the
automatic choice of the modes, and the speed against sdypy-EMA's LSCF + LSFD (one run).

Each case is a roving-response test of known modes and shapes (one reference, or two: a MIMO
test with every response measured against both), measured as an analyzer's H1 estimates: `averages` blocks of unit random force with output noise at peak |H| /
snr per block. The bound is the inverse of the reduced Fisher information of the poles
(residues and residual terms eliminated, the information sum_o J_o^T J_o of the global fit at the
truth with the lines' expected noise, sigma^2 = noise^2 / (2 (n_d - 1)) per real component).

Targets (the FRF-set issue): RMS of f_n and zeta <= 1.2 sqrt(CRLB), |bias| <= 0.25 sqrt(CRLB),
shape MAC against the truth >= 0.999, coverage 95 +/- 3 %, the right number of modes on >= 98 %
of the draws with no spurious mode. Coverage is that of the 95 % intervals of f_n and zeta, and of
the shapes' components (``shape_re`` and ``shape_im``: each component's real and imaginary
interval against the true shape scaled as the estimate is, to 1 + 0j at its largest component,
pooled over the components and draws).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass

import numpy as np

from pipeline.bench import montecarlo
from pipeline.errors import InputError
from pipeline.modal.analysis import modal_analysis
from pipeline.modal.frfset import FRFSet, frf_set
from pipeline.modal.globalfit import natural, project
from pipeline.modal.shapes import mac
from pipeline.poles import pole_rad_s
from pipeline.records import Channel, FRFRecord

SEED = 20261217
TARGET = {"rms_over_crlb": 1.2, "bias_over_crlb": 0.25, "coverage": (0.92, 0.98),
          "mac": 0.999, "right_count": 0.98}
COLUMNS = ["case", "parameter", "mode", "truth", "mean", "bias", "rms", "crlb_sd",
           "rms_over_crlb", "bias_over_crlb", "coverage", "min_mac", "right_count", "n_draws",
           "target"]
SPEED_COLUMNS = ["tool", "how", "n_frf", "lines", "wall_s", "fn_max_rel_error",
                 "zeta_max_rel_error", "modes_found", "target"]
#: The speed targets (the FRF-set issue): a set of 100 FRFs x 2,000 lines in under a second on one
#: core, and at least 5 x faster than sdypy-EMA's LSCF + LSFD at equal or better accuracy.
SPEED_TARGET_S, SPEED_TARGET_X = 1.0, 5.0
#: sdypy-EMA's stabilisation sweeps: its README's order 60, this pipeline's 40 (equal model
#: order), and 20 and 10, near the mode count (3 modes: 6 poles; its LSCF needs a few more)
EMA_ORDERS = (10, 20, 40, 60)


@dataclass(frozen=True)
class SetCase:
    name: str
    modes: tuple[tuple[float, float], ...]
    n_out: int
    snr: float
    averages: int = 40
    f_lo_hz: float = 20.0
    f_hi_hz: float = 75.0
    step_hz: float = 0.1
    scale: tuple[float, ...] | None = None
    #: the responses the references sit at (two: a MIMO test)
    refs: tuple[int, ...] = (2,)
    #: the shapes' phase over the responses, rad (complex modes, of non-proportional damping,
    #: where not 0: :func:`shapes`)
    phase: float = 0.0

    @property
    def freq_hz(self) -> np.ndarray:
        return np.arange(self.f_lo_hz, self.f_hi_hz, self.step_hz)

    @property
    def inside(self) -> list[int]:
        """The modes inside the band (the others leak in from outside it: model error)."""
        return [k for k, (fn, _) in enumerate(self.modes) if self.f_lo_hz < fn < self.f_hi_hz]

    @property
    def leak_terms(self) -> tuple[tuple[str, int], ...]:
        """The residual terms of the sides a mode outside the band leaks in from."""
        from pipeline.damping.fit import LEAK_POWERS

        sides = ([("upper", p) for p in LEAK_POWERS] if any(fn >= self.f_hi_hz for fn, _ in
                                                           self.modes) else []) + \
                ([("lower", p) for p in LEAK_POWERS] if any(fn <= self.f_lo_hz for fn, _ in
                                                           self.modes) else [])
        return tuple(sides)


CASES = (
    SetCase("8frf-pair-30-33hz", ((30.0, 0.010), (33.0, 0.012), (61.0, 0.008)), 8, 100.0),
    SetCase("20frf-snr15", ((30.0, 0.010), (33.0, 0.012), (61.0, 0.008)), 20, 15.0),
    SetCase("12frf-weak-61hz", ((30.0, 0.010), (33.0, 0.012), (61.0, 0.008)), 12, 100.0,
            scale=(1.0, 1.0, 0.05)),
    # model error: the 61 Hz mode lies 6 Hz above the band's edge and leaks in
    SetCase("8frf-leak-61hz-above-55hz", ((30.0, 0.010), (33.0, 0.012), (61.0, 0.008)), 8,
            100.0, f_hi_hz=55.0),
    # MIMO: 8 responses against two references, the shapes combined over both
    SetCase("16frf-2ref-pair-30-33hz", ((30.0, 0.010), (33.0, 0.012), (61.0, 0.008)), 8, 100.0,
            refs=(2, 6)),
    # two references tell apart what one cannot: modes 0.2 % apart (a tenth of their
    # half-power bandwidths, 6 lines), and a complex pair 0.5 % apart at MPC 0.3
    SetCase("16frf-2ref-pair-0.2pct", ((30.0, 0.010), (30.06, 0.010)), 8, 100.0,
            f_lo_hz=25.0, f_hi_hz=36.0, step_hz=0.01, refs=(1, 6)),
    SetCase("16frf-2ref-complex-pair-0.5pct", ((30.0, 0.010), (30.15, 0.012)), 8, 100.0,
            f_lo_hz=25.0, f_hi_hz=36.0, step_hz=0.01, phase=2.5, refs=(1, 6)),
    # a close complex pair: 0.6 % apart (a third of the half-power bandwidths), MPC 0.3-0.4
    SetCase("6frf-complex-pair-0.6pct", ((30.0, 0.010), (30.18, 0.012)), 6, 50.0,
            f_lo_hz=25.0, f_hi_hz=36.0, step_hz=0.01, phase=2.5),
    # issue 37's cases: a pair 1.4 % apart, damped 1 : 3; complex modes of MPC 0.8; two
    # complex pairs 0.6 % apart; a weak mode below a strong one above the band; a 6-point set
    # at SNR 10; a plate-like set of 25 points and 5 modes, two of them 3 % apart
    SetCase("8frf-pair-1.4pct-damping-1-to-3", ((30.0, 0.005), (30.42, 0.015)), 8, 100.0,
            f_lo_hz=25.0, f_hi_hz=36.0, step_hz=0.01),
    SetCase("8frf-complex-mpc-0.8", ((30.0, 0.010), (33.0, 0.012)), 8, 100.0, f_lo_hz=25.0,
            f_hi_hz=38.0, step_hz=0.01, phase=1.0),
    SetCase("8frf-two-complex-pairs-0.6pct", ((30.0, 0.010), (30.18, 0.012), (40.0, 0.010),
            (40.24, 0.012)), 8, 100.0, f_lo_hz=26.0, f_hi_hz=44.0, step_hz=0.01, phase=1.5),
    SetCase("8frf-weak-beside-strong-above-band", ((30.0, 0.010), (46.0, 0.010)), 8, 100.0,
            f_lo_hz=25.0, f_hi_hz=42.0, step_hz=0.01, scale=(0.05, 1.0)),
    SetCase("6frf-low-snr-10", ((30.0, 0.010), (33.0, 0.012)), 6, 10.0, f_lo_hz=25.0,
            f_hi_hz=38.0, step_hz=0.01),
    SetCase("25frf-plate-5-modes-pair-3pct", ((20.0, 0.010), (35.0, 0.010), (36.05, 0.012),
            (52.0, 0.008), (68.0, 0.010)), 25, 100.0, f_lo_hz=15.0, f_hi_hz=75.0,
            step_hz=0.05),
)


def shapes(n_out: int, n_modes: int, phase: float = 0.0) -> list[np.ndarray]:
    """The cases' true mode shapes over the responses.

    Parameters
    ----------
    n_out : int
        Responses.
    n_modes : int
        Modes.
    phase : float
        Each shape's phase runs over the responses by up to this many radians, its sign
        alternating from mode to mode; 0: real shapes.

    Returns
    -------
    list of ndarray
        One shape per mode, shape (n_out,) (real where `phase` is 0).
    """
    x = np.linspace(0.05, 1.0, n_out)
    real = [np.sin((k + 1) * np.pi * x / 2 + 0.3 * k) for k in range(n_modes)]
    return real if not phase else [s * np.exp(1j * phase * (-1) ** (k + 1) * x)
                                   for k, s in enumerate(real)]


def receptances(case: SetCase) -> np.ndarray:
    """The true receptances of the set, shape (n_ref n_out, n_f): every response against the
    first reference, then against the next.

    Parameters
    ----------
    case : SetCase
        The case.

    Returns
    -------
    ndarray of complex
        m/N.
    """
    w = 2 * np.pi * case.freq_hz
    scale = case.scale or (1.0,) * len(case.modes)
    modes = shapes(case.n_out, len(case.modes), case.phase)
    if case.phase:  # complex residues: r / (jw - lam) + conj(r) / (jw - conj(lam))
        lam = [complex(pole_rad_s(2 * np.pi * fn, z)) for fn, z in case.modes]
        return np.array([sum(c * s[o] * s[ref] / (2j * p.imag) / (1j * w - p) +
                             np.conj(c * s[o] * s[ref] / (2j * p.imag)) / (1j * w - np.conj(p))
                             for p, s, c in zip(lam, modes, scale))
                         for ref in case.refs for o in range(case.n_out)])
    return np.array([sum(c * s[o] * s[ref] / ((2 * np.pi * fn) ** 2 - w ** 2 +
                                                2j * z * 2 * np.pi * fn * w)
                         for (fn, z), s, c in zip(case.modes, modes, scale))
                     for ref in case.refs for o in range(case.n_out)])


def h1_records(case: SetCase, seed: int, response: str = "displacement") -> list[FRFRecord]:
    """One draw of the case: each FRF an H1 estimate with its coherence.

    Parameters
    ----------
    case : SetCase
        The case.
    seed : int
        The draw's seed.
    response : str
        The response quantity.

    Returns
    -------
    list of FRFRecord
        The set.
    """
    rng = np.random.default_rng(seed)
    f = case.freq_hz
    order = {"displacement": 0, "velocity": 1, "acceleration": 2}[response]
    h = receptances(case) * (2j * np.pi * f) ** order
    noise = np.abs(h).max() / case.snr
    nd = case.averages
    out = []
    for j, (ref, o) in enumerate((ref, o) for ref in case.refs for o in range(case.n_out)):
        x = (rng.standard_normal((nd, f.size)) + 1j * rng.standard_normal((nd, f.size))) / 2 ** .5
        e = (rng.standard_normal((nd, f.size)) + 1j * rng.standard_normal((nd, f.size))) / 2 ** .5
        y = h[j] * x + noise * e
        sxy, sxx, syy = (np.sum(y * np.conj(x), 0), np.sum(np.abs(x) ** 2, 0),
                         np.sum(np.abs(y) ** 2, 0))
        out.append(FRFRecord(f, sxy / sxx, Channel(f"acc{o + 1}", response, o + 1, 3),
                             Channel("hammer", "force", ref + 1, 3),
                             coherence=np.abs(sxy) ** 2 / (sxx * syy), n_averages=nd,
                             source="bench", dataset=j + 1))
    return out


def bound(case: SetCase) -> list[tuple[float, float]]:
    """sqrt(CRLB) of (f_n Hz, zeta) per mode inside the band: the reduced information of the
    poles at the truth (with the leak terms of the side a mode outside the band leaks in from,
    the model the fit then uses).

    Parameters
    ----------
    case : SetCase
        The case.

    Returns
    -------
    list of (float, float)
        (sd f_n in Hz, sd zeta) per mode.
    """
    g = receptances(case)
    f = case.freq_hz
    sigma = np.abs(g).max() / case.snr / np.sqrt(2 * (case.averages - 1))
    fs = FRFSet(f, g, np.full(g.shape, sigma), (), (), "receptance", "m/N", 0, (), ())
    lam = np.array([complex(-z * 2 * np.pi * fn, 2 * np.pi * fn * np.sqrt(1 - z ** 2))
                    for fn, z in (case.modes[k] for k in case.inside)])
    cov = np.linalg.inv(project(fs, lam, 2 * np.pi * f, case.leak_terms).normal()[0])
    out = []
    for r in range(lam.size):
        _, _, se_f, se_z = natural(lam[r], cov[2 * r:2 * r + 2, 2 * r:2 * r + 2])
        out.append((se_f, se_z))
    return out


def _draw(args) -> dict:
    case, seed = args
    truth = shapes(case.n_out, len(case.modes), case.phase)
    try:
        res = modal_analysis(frf_set(h1_records(case, seed)))
    except InputError as err:
        return {"modes": None, "error": err.message}
    found = []
    for m in res.modes:
        k = int(np.argmin([abs(m.fn_hz - fn) for fn, _ in case.modes]))
        v = np.array([c.re + 1j * c.im for c in m.shape])
        # the true shape scaled as the estimate is: 1 + 0j at its largest component (which has
        # no interval); whether each other component's intervals hold it
        top = int(np.argmax(np.abs(v)))
        t = truth[k][[c.node - 1 for c in m.shape]]
        t = t / t[top]
        held = [(c.re_ci95[0] <= t[i].real <= c.re_ci95[1],
                 c.im_ci95[0] <= t[i].imag <= c.im_ci95[1])
                for i, c in enumerate(m.shape) if i != top]
        found.append((k, m.fn_hz, m.fn_ci95_hz, m.zeta, m.zeta_ci95, mac(v, truth[k]),
                      [h[0] for h in held], [h[1] for h in held]))
    return {"modes": found}


def run(n_draws: int = 500, workers: int = 2, cases=CASES) -> list[dict]:
    """Monte Carlo over every case; rows of :data:`COLUMNS`.

    Parameters
    ----------
    n_draws : int
        Seeded draws per case.
    workers : int
        Processes.
    cases : sequence of SetCase
        The cases.

    Returns
    -------
    list of dict
        Rows of the part's CSV.
    """
    rows = []
    for case, draws in montecarlo.draws(_draw, cases, n_draws, workers, SEED):
        sds = dict(zip(case.inside, bound(case)))
        right = [d["modes"] is not None and sorted(x[0] for x in d["modes"]) ==
                 case.inside for d in draws]
        rate = float(np.mean(right))
        for k in case.inside:
            fn, zeta = case.modes[k]
            got = [next(x for x in d["modes"] if x[0] == k) for d, ok in zip(draws, right)
                   if ok]
            if not got:  # no draw found the right modes: nothing to measure but that
                rows += [{"case": case.name, "parameter": par, "mode": str(k + 1),
                          "truth": "", "coverage": "nan", "min_mac": "nan",
                          "right_count": f"{rate:.3f}", "n_draws": str(n_draws),
                          "target": "FAIL (count)"}
                         for par in ("fn_hz", "zeta", "shape_re", "shape_im")]
                continue
            macs = [x[5] for x in got]
            for par, idx, truth, sd in (("fn_hz", 1, fn, sds[k][0]),
                                        ("zeta", 3, zeta, sds[k][1])):
                v = np.array([x[idx] for x in got])
                err = v - truth
                rms, bias = float(np.sqrt(np.mean(err ** 2))), float(err.mean())
                cov = float(np.mean([x[idx + 1][0] <= truth <= x[idx + 1][1] for x in got]))
                row = {"case": case.name, "parameter": par, "mode": str(k + 1),
                       "truth": f"{truth:.6g}", "mean": f"{v.mean():.8g}",
                       "bias": f"{bias:.4g}", "rms": f"{rms:.4g}", "crlb_sd": f"{sd:.4g}",
                       "rms_over_crlb": f"{rms / sd:.3f}",
                       "bias_over_crlb": f"{bias / sd:+.3f}", "coverage": f"{cov:.3f}",
                       "min_mac": f"{min(macs):.6f}", "right_count": f"{rate:.3f}",
                       "n_draws": str(n_draws)}
                row["target"] = _target(row)
                rows.append(row)
            for par, idx in (("shape_re", 6), ("shape_im", 7)):
                held = [h for x in got for h in x[idx]]
                row = {"case": case.name, "parameter": par, "mode": str(k + 1),
                       "coverage": f"{np.mean(held):.3f}", "min_mac": f"{min(macs):.6f}",
                       "right_count": f"{rate:.3f}", "n_draws": str(n_draws)}
                row["target"] = _target(row)
                rows.append(row)
    return rows


def _target(row: dict) -> str:
    t = TARGET
    shape = row["parameter"].startswith("shape")  # a shape's row: its intervals' coverage
    misses = [name for name, ok in (
        ("rms", shape or float(row["rms_over_crlb"]) <= t["rms_over_crlb"]),
        ("bias", shape or abs(float(row["bias_over_crlb"])) <= t["bias_over_crlb"]),
        ("coverage", t["coverage"][0] <= float(row["coverage"]) <= t["coverage"][1]),
        ("mac", float(row["min_mac"]) >= t["mac"]),
        ("count", float(row["right_count"]) >= t["right_count"])) if not ok]
    return "PASS" if not misses else "FAIL (" + ", ".join(misses) + ")"


def _ema(f: np.ndarray, h: np.ndarray, band: tuple[float, float], freqs: list[float],
         order: int):
    """sdypy-EMA as its README runs it: a Model of the whole set, LSCF poles, the stable poles
    nearest the given frequencies, then LSFD constants (its documented pipeline)."""
    import sdypy.EMA as EMA  # the bench extra only

    f0 = np.concatenate([[0.0], f])  # its LSCF assumes lines at k df from 0 Hz
    h0 = np.concatenate([h[:, :1], h], axis=1)
    m = EMA.Model(frf=h0, freq=f0, lower=band[0], upper=band[1], pol_order_high=order,
                  frf_form="receptance")
    m.get_poles(show_progress=False)
    m.select_closest_poles(freqs)
    m.get_constants(whose_poles="own")
    return np.asarray(m.nat_freq, float), np.asarray(m.nat_xi, float)


def speed(n_frf: int = 100, step_hz: float = 0.0275, with_ema: bool = True) -> list[dict]:
    """Wall time of one set of `n_frf` FRFs x about 2,000 lines, this pipeline against
    sdypy-EMA (one thread; each one's fastest call over interleaved rounds), and each one's
    largest relative error of f_n and zeta.

    Parameters
    ----------
    n_frf : int
        FRFs in the set.
    step_hz : float
        Line spacing, Hz.
    with_ema : bool
        Whether to run sdypy-EMA beside.

    Returns
    -------
    list of dict
        Rows of the part's CSV.
    """
    # lines from df (sdypy-EMA's LSCF assumes lines at k df from 0 Hz); both tools use 20..75 Hz
    case = SetCase("speed", CASES[0].modes, n_frf, 100.0, f_lo_hz=step_hz, step_hz=step_hz)
    recs = h1_records(case, 1)
    fs = frf_set(recs)
    band = (20.0, 74.9)  # inside the lines (sdypy-EMA warns where a bound lies beyond them)
    truth = np.array(case.modes)
    rows = []
    modal_analysis(frf_set(h1_records(SetCase("warm", case.modes, 4, 100.0), 2)))  # warm-up
    funs = {"ours": lambda: modal_analysis(fs, band),
            "told": lambda: modal_analysis(fs, band, n_modes=len(case.modes))}
    if with_ema:
        for order in EMA_ORDERS:
            funs[order] = (lambda order=order: _ema(fs.freq_hz, fs.g, band,
                                                    [m[0] for m in case.modes], order))
    walls, results = _fastest(funs)
    res = results["ours"]
    fn = np.array([m.fn_hz for m in res.modes])
    zeta = np.array([m.zeta for m in res.modes])
    rows.append(_speed_row("pipeline modal", "automatic choice, global ML fit", n_frf,
                           fs.band(*band), walls["ours"], fn, zeta, truth))
    ours = rows[0]
    ours["target"] = ("PASS" if walls["ours"] < SPEED_TARGET_S else "FAIL") + \
        f" (under {SPEED_TARGET_S:g} s)"
    res = results["told"]  # at equal mode count: told it, as sdypy-EMA is told the frequencies
    rows.append(_speed_row("pipeline modal", f"told the mode count (--modes {len(case.modes)}), "
                           "global ML fit",
                           n_frf, fs.band(*band), walls["told"],
                           np.array([m.fn_hz for m in res.modes]),
                           np.array([m.zeta for m in res.modes]), truth))
    rows[-1]["target"] = ""
    for order in EMA_ORDERS if with_ema else ():
        fn_e, z_e = results[order]
        how = f"order {order}" + (" (its README's)" if order == 60 else "")
        rows.append(_speed_row("sdypy-EMA LSCF + LSFD", f"{how}, poles picked nearest the "
                               "true frequencies", n_frf, fs.band(*band), walls[order], fn_e,
                               z_e, truth))
        peer = rows[-1]
        as_good = (peer["zeta_max_rel_error"] != "" and
                   float(ours["zeta_max_rel_error"]) <= float(peer["zeta_max_rel_error"]) and
                   float(ours["fn_max_rel_error"]) <= float(peer["fn_max_rel_error"]))
        times = walls[order] / float(ours["wall_s"])
        verdict = ("PASS" if times >= SPEED_TARGET_X and as_good else "FAIL") \
            if order >= 40 else "reported, near equal mode count"  # the target: 40 and 60
        peer["target"] = (f"{verdict} (the pipeline {times:.2f} x as fast, "
                          f"{'as accurate or more' if as_good else 'less accurate'})")
    return rows


#: The tools are timed in rounds, each round calling every tool once, while the rounds take
#: less than this (at most MAX_REPEATS rounds), and each tool's fastest call is reported, as
#: ``timeit`` does and as the fit's speed benchmark does: interleaved, a slow spell of the
#: machine (another tenant's load) slows every tool's calls alike instead of one tool's.
REPEAT_BUDGET_S, MAX_REPEATS = 15.0, 5


def _fastest(funs: dict) -> tuple[dict, dict]:
    """The fastest wall time of each of `funs` (name -> callable) over interleaved rounds of
    calls, and each one's result."""
    best = {name: float("inf") for name in funs}
    out: dict = {}
    spent = 0.0
    for _ in range(MAX_REPEATS):
        for name, fun in funs.items():
            t0 = time.perf_counter()
            out[name] = fun()
            wall = time.perf_counter() - t0
            best[name], spent = min(best[name], wall), spent + wall
        if spent >= REPEAT_BUDGET_S:
            break
    return best, out


def _speed_row(tool, how, n_frf, fs, wall, fn, zeta, truth) -> dict:
    if fn.size == len(truth):
        e_f = float(np.max(np.abs(np.sort(fn) / truth[:, 0] - 1)))
        order = np.argsort(fn)
        e_z = float(np.max(np.abs(zeta[order] / truth[:, 1] - 1)))
        errs = (f"{e_f:.3g}", f"{e_z:.3g}")
    else:
        errs = ("", "")
    return {"tool": tool, "how": how, "n_frf": str(n_frf), "lines": str(fs.freq_hz.size),
            "wall_s": f"{wall:.4g}", "fn_max_rel_error": errs[0], "zeta_max_rel_error": errs[1],
            "modes_found": str(fn.size)}


THREAD_COLUMNS = ["load", "threads", "wall_s", "over_one_thread", "target"]
#: One set of 100 FRFs x 2,000 lines analysed in a fresh interpreter, its fastest of 5 calls:
#: argv[1] "one" limits the numerical libraries to one thread as ``pipeline`` does (its
#: stages, and the campaign's workers); "default" leaves them at theirs (one per core).
THREADS_SNIPPET = """
import sys, time
from threadpoolctl import threadpool_limits
from pipeline.bench.modal import CASES, SetCase, h1_records
from pipeline.modal.analysis import modal_analysis
from pipeline.modal.frfset import frf_set
fs = frf_set(h1_records(SetCase("threads", CASES[0].modes, 100, 100.0, f_lo_hz=0.0275,
                                step_hz=0.0275), 1))
def fastest():
    walls = []
    for _ in range(5):
        t0 = time.perf_counter()
        modal_analysis(fs, (20.0, 74.9))
        walls.append(time.perf_counter() - t0)
    return min(walls)
modal_analysis(fs, (20.0, 74.9))
if sys.argv[1] == "one":
    with threadpool_limits(limits=1):
        print(fastest())
else:
    print(fastest())
"""


def threads() -> list[dict]:
    """The same set's analysis with the libraries' default threads and with one, on this
    machine idle and with every core kept busy by another process (a spinning loop each, as
    another tenant's load), rows of :data:`THREAD_COLUMNS`.

    Returns
    -------
    list of dict
        Rows of ``modal_threads.csv``.
    """
    from pipeline.bench.engine import dies_with_parent

    default_env = {k: v for k, v in os.environ.items()
                   if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    rows = []
    for load in (0, os.cpu_count() or 1):
        spinners = [subprocess.Popen(dies_with_parent([sys.executable, "-c",
                                                       "while True: pass"]))
                    for _ in range(load)]
        try:
            walls = {how: float(subprocess.run(
                dies_with_parent([sys.executable, "-c", THREADS_SNIPPET, how]), env=default_env,
                check=True, capture_output=True, text=True).stdout) for how in ("default", "one")}
        finally:
            for p in spinners:
                p.kill()
                p.wait()
        for how, wall in walls.items():
            rows.append({"load": f"{load} busy process(es)" if load else "idle",
                         "threads": "the libraries' default" if how == "default" else
                         "one (pipeline's stages and workers)", "wall_s": f"{wall:.4g}",
                         "over_one_thread": f"{wall / walls['one']:.2f}",
                         "target": "" if how == "default" else
                         "PASS" if walls["one"] <= walls["default"] * 1.05 else
                         "FAIL (one thread slower than the default)"})
    return rows
