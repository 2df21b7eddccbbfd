"""The output-only part (``oma``): ``pipeline oma`` beside pyOMA2's covariance-driven SSI on the
same simulated ambient records, against the structure's true modes.

The structure: two chains of 8 masses (1 kg, springs 4 kN/m and 4.04 kN/m, modal damping 0.005
each), coupled mass to mass by 40 N/m springs, with a 1 N s/m dashpot on every mass of the first
chain only. Its modes in 1-16 Hz come in pairs: 1.87 / 2.34 Hz, and four close pairs 3 %, 1.1 %,
0.7 % and 0.6 % apart (5.53 / 5.70 ... 14.90 / 14.99 Hz) whose non-proportional damping makes them
complex (MPC 0.69-0.86). Every mass is driven by its own random force, low-passed at 10 Hz (a
second-order Butterworth: the modes above it see less), for 15 minutes at 100 Hz; every mass
carries an accelerometer with noise of 5 % of its RMS (:mod:`pipeline.lab.ambient`).

pyOMA2 runs as its documentation's SSIcov example does (``SSI(method="cov", br=50, ordmax=80,
step=2, calc_unc=True)``, ``mpe(sel_freq, order_in="find_min")``), with its default hard
criteria; an analyst picks its frequencies from the diagram, and here it is handed the true ones,
which errs in its favour. ``pipeline oma`` chooses its modes itself.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.signal import butter

from pipeline.errors import InputError
from pipeline.lab import ambient
from pipeline.modal.oma import oma_analysis
from pipeline.modal.shapes import mac
from pipeline.records import Channel, TimeRecord

SEED = 20261225
FS_HZ, DURATION_S, OVERSAMPLE = 100.0, 900.0, 4
BAND_HZ = (1.0, 16.0)
#: Targets: coverage of the 95 % intervals pooled over the modes; errors no larger than the
#: peer's (pooled relative RMS, x 1.1 for the peer's few draws); at least 5 x faster.
TARGET = {"coverage": (0.92, 0.98), "rms_ratio": 1.1, "speed": 5.0}
COLUMNS = ["tool", "mode", "parameter", "truth", "found", "bias", "rms", "coverage", "mac",
           "n_draws", "target"]


def structure() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, damping and stiffness matrices of the two coupled chains (16 DOF).

    Returns
    -------
    m, c, k : ndarray, shape (16, 16)
    """
    n = 8
    m1, c1, k1 = ambient.chain(n, stiffness_n_m=4e3, zeta=0.005)
    m2, c2, k2 = ambient.chain(n, stiffness_n_m=4.04e3, zeta=0.005)
    z = np.zeros((n, n))
    m, c, k = (np.block([[a, z], [z, b]]) for a, b in ((m1, m2), (c1, c2), (k1, k2)))
    i = np.arange(n)
    k[i, i] += 40.0
    k[n + i, n + i] += 40.0
    k[i, n + i] -= 40.0
    k[n + i, i] -= 40.0
    c[i, i] += 1.0
    return m, c, k


def truth() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The structure's modes in the band.

    Returns
    -------
    fn_hz, zeta : ndarray
        Natural frequencies (Hz) and damping ratios.
    shapes : ndarray of complex
        The shapes at every mass (columns).
    """
    lam, shapes = ambient.modes(*structure())
    fn = np.abs(lam) / (2 * np.pi)
    inside = (fn >= BAND_HZ[0]) & (fn <= BAND_HZ[1])
    return fn[inside], (-lam.real / np.abs(lam))[inside], shapes[:, inside]


def records(seed: int) -> np.ndarray:
    """One draw's 16 accelerations.

    Parameters
    ----------
    seed : int
        The draw's seed.

    Returns
    -------
    ndarray, shape (16, n_samples)
    """
    return ambient.simulate(*structure(), FS_HZ, DURATION_S, np.random.default_rng(seed),
                            oversample=OVERSAMPLE,
                            force_filter=butter(2, 10.0, fs=FS_HZ * OVERSAMPLE))


def _match(fn_hz, shapes, fn, vectors) -> dict:
    """Each estimated mode to the true mode of least |df| / f + (1 - MAC), one to one."""
    pairs = sorted((abs(f - fn[k]) / fn[k] + 1 - mac(v, shapes[:, k]), j, k)
                   for j, (f, v) in enumerate(zip(fn_hz, vectors)) for k in range(fn.size))
    out, used = {}, set()
    for d, j, k in pairs:
        if k not in out and j not in used and abs(fn_hz[j] - fn[k]) <= 0.02 * fn[k]:
            out[k] = j
            used.add(j)
    return out


def _ours(seed: int, method: str = "ssi-cov") -> dict:
    """One draw by ``pipeline oma`` (`method`): its modes matched to the truth, with the
    matched modes that the result flags CLOSE (EFDD's one peak of a close pair) apart."""
    y = records(seed)
    fn, zeta, shapes = truth()
    recs = [TimeRecord(0.0, 1 / FS_HZ, y[i], Channel(f"a{i + 1}", "acceleration", i + 1, 1))
            for i in range(y.shape[0])]
    t0 = time.perf_counter()
    try:
        res = oma_analysis(recs, BAND_HZ, method=method)
    except InputError as err:
        return {"wall_s": time.perf_counter() - t0, "modes": {}, "error": err.message}
    wall = time.perf_counter() - t0
    vectors = [np.array([complex(s.re, s.im) for s in m.shape]) for m in res.modes]
    close = {f.split(" Hz:")[0].removeprefix("CLOSE: ") for f in res.flags
             if f.startswith("CLOSE: ")}
    got, flagged = {}, {}
    for k, j in _match([m.fn_hz for m in res.modes], shapes, fn, vectors).items():
        m = res.modes[j]
        into = flagged if f"{m.fn_hz:.5g}" in close else got
        into[k] = (m.fn_hz, m.fn_ci95_hz, m.zeta, m.zeta_ci95, mac(vectors[j], shapes[:, k]))
    return {"wall_s": wall, "modes": got, "flagged": flagged, "n_modes": len(res.modes)}


def _efdd(seed: int) -> dict:
    return _ours(seed, "fdd")


def _peer(args: tuple[int, bool]) -> dict:
    seed, calc_unc = args

    os.environ.setdefault("TQDM_DISABLE", "1")
    from pyoma2.algorithms import SSI  # the bench extra only
    from pyoma2.setup import SingleSetup

    logging.getLogger("pyoma2").setLevel(logging.WARNING)   # after its import configures it

    y = records(seed)
    fn, zeta, shapes = truth()
    t0 = time.perf_counter()
    setup = SingleSetup(np.ascontiguousarray(y.T), fs=FS_HZ)
    alg = SSI(name="SSIcov", method="cov", br=50, ordmax=80, step=2, calc_unc=calc_unc)
    setup.add_algorithms(alg)
    setup.run_by_name("SSIcov")
    setup.mpe("SSIcov", sel_freq=[float(f) for f in fn], order_in="find_min")
    wall = time.perf_counter() - t0
    r = alg.result
    vectors = [r.Phi[:, j] for j in range(r.Fn.size)]
    got = {}
    for k, j in _match(list(r.Fn), shapes, fn, vectors).items():
        if not np.isfinite(r.Fn[j]):
            continue
        hf, hz = ((1.96 * r.Fn_std[j], 1.96 * r.Xi_std[j]) if calc_unc else
                  (float("nan"), float("nan")))
        got[k] = (float(r.Fn[j]), (r.Fn[j] - hf, r.Fn[j] + hf), float(r.Xi[j]),
                  (r.Xi[j] - hz, r.Xi[j] + hz), mac(vectors[j], shapes[:, k]))
    return {"wall_s": wall, "modes": got}


def _rows(tool: str, draws: list[dict]) -> list[dict]:
    """Per mode and pooled: the share of draws that found it, bias, RMS and coverage of f_n and
    zeta, the least MAC."""
    fn, zeta, _ = truth()
    rows, pooled = [], {"fn_hz": ([], []), "zeta": ([], [])}
    for k in range(fn.size):
        got = [d["modes"][k] for d in draws if k in d["modes"]]
        for par, idx, true in (("fn_hz", 0, fn[k]), ("zeta", 2, zeta[k])):
            v = np.array([g[idx] for g in got])
            hit = [g[idx + 1][0] <= true <= g[idx + 1][1] for g in got]
            err = (v - true) / true
            pooled[par][0].extend(err.tolist())
            pooled[par][1].extend(hit)
            rows.append({"tool": tool, "mode": str(k + 1), "parameter": par,
                         "truth": f"{true:.6g}", "found": f"{len(got) / len(draws):.3f}",
                         "bias": f"{err.mean():+.3e}" if got else "",
                         "rms": f"{np.sqrt(np.mean(err ** 2)):.3e}" if got else "",
                         "coverage": f"{np.mean(hit):.3f}" if got else "",
                         "mac": f"{min(g[4] for g in got):.4f}" if got else "",
                         "n_draws": str(len(draws))})
    for par, (err, hit) in pooled.items():
        err = np.array(err)
        rows.append({"tool": tool, "mode": "all", "parameter": par,
                     "found": f"{len(hit) / (len(draws) * fn.size):.3f}",
                     "bias": f"{err.mean():+.3e}", "rms": f"{np.sqrt(np.mean(err ** 2)):.3e}",
                     "coverage": f"{np.mean(hit):.3f}", "n_draws": str(len(draws))})
    return rows


def _efdd_rows(draws: list[dict]) -> list[dict]:
    """``pipeline oma --method fdd``'s rows: the modes it returns unflagged (found, errors,
    coverage), and a row of the matched modes it flags CLOSE."""
    rows = _rows("pipeline oma --method fdd, unflagged", draws)
    fn = truth()[0]
    n_flagged = sum(len(d.get("flagged", {})) for d in draws)
    rows.append({"tool": "pipeline oma --method fdd, flagged CLOSE", "mode": "all",
                 "parameter": "fn_hz", "found": f"{n_flagged / (len(draws) * fn.size):.3f}",
                 "n_draws": str(len(draws)),
                 "target": f"modes of {len({k for d in draws for k in d.get('flagged', {})})} "
                           "true modes"})
    return rows


def run(n_draws: int = 50, n_peer: int = 20, n_unc: int = 4, workers: int = 2,
        n_efdd: int = 10) -> list[dict]:
    """The part's rows: ours over `n_draws` seeded draws; pyOMA2's estimates over the first
    `n_peer` of them (without its intervals, which do not change them), beside ours on the same
    draws; pyOMA2 with its intervals (``calc_unc``) over the first `n_unc`, for their coverage
    and the wall times.

    Parameters
    ----------
    n_draws, n_peer, n_unc : int
        Draws for ``pipeline oma``, for pyOMA2's estimates and for its intervals.
    n_efdd : int
        Draws for ``pipeline oma --method fdd`` (the first of them).
    workers : int
        Processes.

    Returns
    -------
    list of dict
        Rows of :data:`COLUMNS`.
    """
    seeds = [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(SEED).spawn(n_draws)]
    from pipeline.campaign.pool import local_pool

    with local_pool(workers) as pool:  # its workers die with this process
        ours = list(pool.map(_ours, seeds))
        peer = list(pool.map(_peer, [(s, False) for s in seeds[:n_peer]]))
        unc = list(pool.map(_peer, [(s, True) for s in seeds[:n_unc]]))
        efdd = list(pool.map(_efdd, seeds[:n_efdd]))
    rows = _rows("pipeline oma", ours)
    for r in rows:
        if r["mode"] == "all":
            lo, hi = TARGET["coverage"]
            r["target"] = "PASS" if lo <= float(r["coverage"]) <= hi else "FAIL (coverage)"
    same = _rows("pipeline oma, the peer's draws", ours[:n_peer]) if peer else []
    theirs = _rows("pyOMA2 SSIcov", peer) if peer else []
    for mine, other in zip(same, theirs):
        if mine["mode"] == "all":
            ok = float(mine["rms"]) <= TARGET["rms_ratio"] * float(other["rms"])
            found = float(mine["found"]) >= float(other["found"])
            mine["target"] = "PASS" if ok and found else "FAIL (" + ", ".join(
                w for w, bad in (("rms", not ok), ("found", not found)) if bad) + ")"
        other["coverage"] = ""
    intervals = ([r for r in _rows("pyOMA2 SSIcov, calc_unc", unc) if r["mode"] == "all"]
                 if unc else [])
    return (rows + same + theirs + intervals + (_efdd_rows(efdd) if efdd else []) +
            _times(ours, peer, unc))


def _times(ours: list[dict], peer: list[dict], unc: list[dict]) -> list[dict]:
    """Median wall times, ours over pyOMA2's with and without its intervals, on the same draws:
    the target is against pyOMA2 with intervals, as ours always has them."""
    rows = []
    for name, other, target in (("pyOMA2 with intervals (calc_unc)", unc, True),
                                ("pyOMA2 without intervals", peer, False)):
        if not other:
            continue
        a = float(np.median([d["wall_s"] for d in ours[:len(other)]]))
        b = float(np.median([d["wall_s"] for d in other]))
        rows.append({"tool": f"wall time, s (median): pipeline oma / {name}", "mode": "all",
                     "parameter": "time", "found": f"{a:.3g} / {b:.3g}", "bias": f"x{b / a:.3g}",
                     "n_draws": str(len(other)),
                     "target": ("PASS" if b / a >= TARGET["speed"] else "FAIL (speed)")
                     if target else ""})
    return rows


#: The monitoring campaign: hourly 5-minute records of a 3-DOF chain at 50 Hz, its springs
#: varying +-1 % over each day (an uncorrected environment) and losing 5 % at MONITOR_CHANGE of
#: the campaign (f_n -2.5 %).
MONITOR_FS_HZ, MONITOR_S, MONITOR_CHANGE = 50.0, 300.0, 0.48


def _write_monitoring(folder, n: int) -> list[int]:
    """`n` hourly ambient CSV records and their manifest under `folder`; the changed hours."""
    lines = ['[campaign]\ntitle = "monitoring bench: a 3-DOF chain, hourly"\n',
             '[[experiment]]\nid = "chain"\ntitle = "hourly ambient records"\n']
    changed = []
    for i in range(n):
        day = 1 + 0.01 * np.sin(2 * np.pi * i / 24)
        late = i >= int(MONITOR_CHANGE * n)
        changed += [i] if late else []
        m, c, k = ambient.chain(3, stiffness_n_m=4e3 * day * (0.95 if late else 1.0))
        y = ambient.simulate(m, c, k, MONITOR_FS_HZ, MONITOR_S,
                             np.random.default_rng([SEED, i]))
        t = np.arange(y.shape[1]) / MONITOR_FS_HZ
        np.savetxt(folder / f"h{i:04d}.csv", np.c_[t, y.T], delimiter=",", fmt="%.9g",
                   header="time_s,a1 [m/s^2],a2 [m/s^2],a3 [m/s^2]", comments="")
        lines.append(f'[[experiment.recording]]\ncondition = "h{i:04d}"\nkind = "ambient"\n'
                     f'file = "h{i:04d}.csv"\nmethod = "oma"\nband_hz = [1.0, 22.0]\n')
    (folder / "experiments.toml").write_text("\n".join(lines), encoding="utf-8")
    return changed


def _alarms(build, n: int, changed: list[int]) -> str:
    """The tracked modes' alarms: the changed hours alarmed, and the false alarms before."""
    from pipeline.modal.tracking import track

    results = [(f"chain/h{i:04d}.ambient", json.loads(
        (build / "chain" / f"h{i:04d}.ambient.json").read_text(encoding="utf-8")))
        for i in range(n)]
    tracked = track(results)
    late = {f"chain/h{i:04d}.ambient" for i in changed}
    hit = {k for t in tracked for k, w in t.alarms if w.startswith("f_n")} & late
    false = sum(1 for t in tracked for k, _ in t.alarms if k not in late)
    return (f"{len(tracked)} modes tracked; f_n alarms at {len(hit)} of {len(late)} changed "
            f"hours; {false} alarms before the change (of {3 * 2 * (n - len(late))} mode-"
            "parameter-hours)")


def monitoring_rows(n: int = 1000, worker_counts: tuple[int, ...] = (1, 2)) -> list[dict]:
    """A monitoring campaign of `n` hourly ambient records reduced on the local pool and on
    Dask clusters of `worker_counts` workers on 127.0.0.1 (``pipeline reduce``): wall time,
    throughput, outputs identical to the pool's, and the alarms.

    Parameters
    ----------
    n : int
        Records.
    worker_counts : tuple of int
        Cluster sizes.

    Returns
    -------
    list of dict
        Rows: ``what``, ``workers``, ``recordings``, ``wall_s``, ``recordings_per_s``,
        ``identical_to_local``, ``alarms``.
    """
    from pipeline.bench.engine import Cluster, _outputs, measured

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        raw, build = tmp / "campaign", tmp / "build"
        raw.mkdir()
        changed = _write_monitoring(raw, n)
        base = [sys.executable, "-m", "pipeline", "reduce", raw, "--build", build,
                "--reports", tmp / "reports"]
        wall, _ = measured(base + ["--jobs", "2"], cwd=tmp)
        reference, alarms = _outputs(build), _alarms(build, n, changed)
        rows.append({"what": "local pool", "workers": "2", "recordings": str(n),
                     "wall_s": f"{wall:.1f}", "recordings_per_s": f"{n / wall:.2f}",
                     "identical_to_local": "reference", "alarms": alarms})
        for workers in worker_counts:
            shutil.rmtree(build)
            folder = tmp / f"dask{workers}"
            folder.mkdir()
            with Cluster(folder, workers) as cluster:
                wall, _ = measured(base + ["--scheduler", cluster.address], cwd=tmp)
            rows.append({"what": "dask cluster", "workers": str(workers), "recordings": str(n),
                         "wall_s": f"{wall:.1f}", "recordings_per_s": f"{n / wall:.2f}",
                         "identical_to_local": "yes" if _outputs(build) == reference else "NO",
                         "alarms": ""})
    return rows
