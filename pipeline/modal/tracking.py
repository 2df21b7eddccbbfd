"""Modes tracked over the records of a monitoring campaign, their band of normal variation, and
the alarms of records that leave it.

Each record's modes (``pipeline oma --json`` or ``modal --json`` results, in campaign order) are
paired with the reference set's (the first record with modes): a mode pairs with the reference
mode of the largest MAC over the points both hold, where the MAC is at least :data:`MAC_MIN` and
the frequency within :data:`FREQ_TOL` of the reference's, one to one. The band of normal
variation of each tracked mode's f_n and zeta is the prediction interval of the training records
(the first :func:`training` of them): mean +- t(0.9995, n - 1) sd sqrt(1 + 1/n), a new record's
value falling outside it with probability 0.1 % where the training records are its like. A
record raises an alarm where its own 95 % interval lies wholly outside the band: a change beyond
both the normal variation and the record's estimate. The band holds the environment's variation
over the training records (temperature, traffic, wind) uncorrected: no covariate is regressed out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from pipeline.modal.shapes import mac

#: Least MAC, and largest relative frequency difference, of a mode paired with a reference mode.
MAC_MIN, FREQ_TOL = 0.8, 0.1
#: Probability of a value outside the band of normal variation, where nothing changed.
BAND_P = 0.001


@dataclass(frozen=True)
class Point:
    """One record's estimate of a tracked mode (Hz; 95 % intervals)."""

    index: int
    key: str
    fn_hz: float
    fn_ci95_hz: tuple[float, float]
    zeta: float
    zeta_ci95: tuple[float, float]


@dataclass(frozen=True)
class TrackedMode:
    """A reference mode over the campaign: its points, bands and alarms."""

    reference_fn_hz: float
    points: tuple[Point, ...]
    fn_band_hz: tuple[float, float]
    zeta_band: tuple[float, float]
    alarms: tuple[tuple[str, str], ...]

    def to_dict(self) -> dict:
        """The mode as the report and the JSON list it.

        Returns
        -------
        dict
            ``reference_fn_hz``, ``found``, ``fn_band_hz``, ``zeta_band``, ``alarms``.
        """
        return {"reference_fn_hz": self.reference_fn_hz, "found": len(self.points),
                "fn_band_hz": list(self.fn_band_hz), "zeta_band": list(self.zeta_band),
                "alarms": [{"recording": k, "what": w} for k, w in self.alarms]}


def training(n_records: int) -> int:
    """The training records: the first quarter of the campaign, at least 3 (all of a campaign
    of fewer).

    Parameters
    ----------
    n_records : int

    Returns
    -------
    int
    """
    return min(n_records, max(3, n_records // 4))


def _points(mode: dict) -> dict:
    return {(c["node"], c["dir"], c["name"]): complex(c["re"], c["im"]) for c in mode["shape"]}


def _paired(reference: list[dict], modes: list[dict]) -> dict[int, dict]:
    """Each reference mode's partner among `modes` (largest MAC first, one to one)."""
    pairs = []
    for r, ref in enumerate(reference):
        a = _points(ref)
        for j, m in enumerate(modes):
            b = _points(m)
            common = sorted(set(a) & set(b), key=str)
            if len(common) < 2 or abs(m["fn_hz"] / ref["fn_hz"] - 1) > FREQ_TOL:
                continue
            value = mac(np.array([a[k] for k in common]), np.array([b[k] for k in common]))
            if value >= MAC_MIN:
                pairs.append((-value, r, j))
    out, used = {}, set()
    for _, r, j in sorted(pairs):
        if r not in out and j not in used:
            out[r] = modes[j]
            used.add(j)
    return out


def _band(values: np.ndarray) -> tuple[float, float]:
    n = values.size
    if n < 2:
        return (float("nan"), float("nan"))
    half = stats.t.ppf(1 - BAND_P / 2, n - 1) * values.std(ddof=1) * np.sqrt(1 + 1 / n)
    return (float(values.mean() - half), float(values.mean() + half))


def track(results: list[tuple[str, dict]]) -> list[TrackedMode]:
    """The reference set's modes over the records `results` ((key, result) in campaign order).

    Parameters
    ----------
    results : list of (str, dict)
        Each record's key and its ``modes`` result.

    Returns
    -------
    list of TrackedMode
        One per reference mode; none where no record has modes.
    """
    with_modes = [(k, r) for k, r in results if r.get("modes")]
    if not with_modes:
        return []
    reference = with_modes[0][1]["modes"]
    n_train = training(len(results))
    series: list[list[Point]] = [[] for _ in reference]
    for index, (key, res) in enumerate(results):
        for r, m in _paired(reference, res.get("modes") or []).items():
            series[r].append(Point(index, key, m["fn_hz"], tuple(m["fn_ci95_hz"]), m["zeta"],
                                   tuple(m["zeta_ci95"])))
    out = []
    for ref, points in zip(reference, series):
        train = [p for p in points if p.index < n_train]
        fb = _band(np.array([p.fn_hz for p in train]))
        zb = _band(np.array([p.zeta for p in train]))
        zb = (max(zb[0], 0.0), zb[1])       # no damping ratio is negative
        alarms = []
        for p in points:
            for what, ci, band in (("f_n", p.fn_ci95_hz, fb), ("zeta", p.zeta_ci95, zb)):
                if ci[1] < band[0] or ci[0] > band[1]:
                    side = "below" if ci[1] < band[0] else "above"
                    alarms.append((p.key, f"{what} {side} its band"))
        out.append(TrackedMode(float(ref["fn_hz"]), tuple(points), fb, zb, tuple(alarms)))
    return out
