"""Coverage of the k31 intervals over re-created Chapter 4 recordings (Monte Carlo).

Each draw re-measures every Chapter 4 experiment of the virtual laboratory with fresh channel
noise (its own seed; the lab's scenario otherwise as shipped) and reduces it three ways:

* ``ratio+drive`` -- :func:`pipeline.k31.fit_k31` on Va/Vf with the Va/V_drive FRF of the same
  averages, which separates the film channel's noise (errors in variables): what the campaign
  runs where the manifest pairs the two;
* ``ratio`` -- the same without the drive FRF: H1's k31 with an interval reaching down to H2's;
* ``joint`` -- :func:`pipeline.coupling.cross_coupling` (Section 4.3's experiments only): k31 and
  the actuator's pickup fitted together on Vf/V and Va/V.

Targets: coverage 95 +/- 3 % where the model fits the data; where the estimator flags lack of
fit (the pickup of Section 4.3 that the ratio's sensor model lacks) it must flag it on >= 99 % of
the draws and still cover on >= 92 % (no silently wrong number); without the drive FRF the
interval is a bound and must cover on >= 95 %.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.coupling import cross_coupling
from pipeline.k31 import fit_k31
from pipeline.lab import section_4
from pipeline.records import Channel, FRFRecord
from pipeline.sensor import load_params

SEED = 20261217
COLUMNS = ["experiment", "estimator", "truth", "mean", "bias_rel", "sd_rel", "half_width_rel",
           "coverage", "flagged", "n_draws", "target"]
#: the manifest's bands and parameter files of the four experiments (raw/experiments.toml)
BANDS_HZ = {"4.1-uniform-sensor": (15.0, 60.0), "4.2-linear-sensor": (6.0, 120.0),
            "4.3-pvf2-actuator-crosscoupling": (7.0, 120.0),
            "4.3-decoupling-circuit": (7.0, 120.0)}
PARAMS = {"uniform": "raw/4/uniform_sensor.toml", "linear": "raw/4/linear_sensor.toml"}


def _record(f, pair, n_avg, name) -> FRFRecord:
    h, g2 = pair
    return FRFRecord(f, h, Channel(name, "voltage"), Channel("REF", "voltage"),
                     coherence=np.clip(g2, 0.0, 1.0), n_averages=n_avg)


def _target(estimator: str, pickup: bool, coverage: float, flagged: float) -> str:
    if estimator == "ratio":
        ok = coverage >= 0.95
        return ("PASS" if ok else "FAIL") + " (a bound: covering >= 95 %)"
    if pickup and estimator == "ratio+drive":  # the film carries a path the ratio's model lacks
        ok = flagged >= 0.99 and coverage >= 0.92
        return ("PASS" if ok else "FAIL") + " (lack of fit flagged >= 99 %, covering >= 92 %)"
    ok = 0.92 <= coverage <= 0.98 and flagged <= 0.01
    return ("PASS" if ok else "FAIL") + " (covering 95 +/- 3 %, flagged <= 1 %)"


def run(n_draws: int = 200, root=".") -> list[dict]:
    """One row per experiment and estimator; `root` is where raw/ lies.

    Parameters
    ----------
    n_draws : int
        Seeded draws per experiment.
    root : str or Path
        Where ``raw/`` lies.

    Returns
    -------
    list of dict
        Rows of the part's CSV.
    """
    rows = []
    for i, exp in enumerate(section_4.load()["experiment"]):
        params = load_params(Path(root) / PARAMS[exp["sensor"]])
        f = section_4._lines(exp["lines"])
        band = BANDS_HZ[exp["id"]]
        n_avg = exp["averages"]
        found: dict[str, list] = {}
        for d in range(n_draws):
            rng = np.random.default_rng([SEED, i, d])
            got = section_4.measure(exp, f, rng)
            ratio = _record(f, got["ratio"], n_avg, "ACCEL")
            accel = _record(f, got["accel"], n_avg, "ACCEL")
            fits = {"ratio+drive": fit_k31(ratio, params, drive=accel, band_hz=band),
                    "ratio": fit_k31(ratio, params, band_hz=band)}
            if exp["excitation"] == "film":  # the film/drive FRF is recorded there only
                fits["joint"] = cross_coupling(_record(f, got["film"], n_avg, "FILM"), accel,
                                               params, drive_v_rms=200.0, band_hz=band)
            for name, res in fits.items():
                found.setdefault(name, []).append(
                    (res.k31, *res.k31_ci95, bool(getattr(res, "notes", ()))))
        truth = exp["k31_true"]
        for name, draws in found.items():
            a = np.asarray(draws, dtype=float)
            cover = float(np.mean((a[:, 1] <= truth) & (truth <= a[:, 2])))
            flagged = float(np.mean(a[:, 3]))
            rows.append({"experiment": exp["id"], "estimator": name, "truth": truth,
                         "mean": f"{a[:, 0].mean():.6g}",
                         "bias_rel": f"{a[:, 0].mean() / truth - 1:.2e}",
                         "sd_rel": f"{a[:, 0].std(ddof=1) / truth:.2e}",
                         "half_width_rel": f"{np.mean((a[:, 2] - a[:, 1]) / 2) / truth:.2e}",
                         "coverage": f"{cover:.3f}", "flagged": f"{flagged:.3f}",
                         "n_draws": n_draws,
                         "target": _target(name, exp["excitation"] == "film", cover, flagged)})
    return rows
