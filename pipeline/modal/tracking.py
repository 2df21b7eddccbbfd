"""Modes tracked over the records of a monitoring campaign, their band of normal variation, and
the alarms of records that leave it.

Each record's modes (``pipeline oma --json`` or ``modal --json`` results, in campaign order) are
paired with the reference set's (the first record with modes): a mode pairs with the reference
mode of the largest MAC over the points both hold, where the MAC is at least :data:`MAC_MIN` and
the frequency within :data:`FREQ_TOL` of the reference's, one to one. The band of normal
variation of each tracked mode's f_n and zeta is the prediction interval of the training records
(the first :func:`training` of them): mean +- t(0.9995, n - 1) sd sqrt(1 + 1/n), a new record's
value falling outside it with probability 0.1 % where the training records are its like. Where
every record states covariates (temperature, say), the training values are regressed on them
(least squares), and each record's band is the regression's prediction interval at its own
covariates: the environment's effect is taken out, as monitoring practice does (Peeters and De
Roeck 2001, the Z24 bridge). Without them the band holds the environment's variation over the
training records uncorrected. A record raises an alarm where its own 95 % interval lies wholly
outside its band: a change beyond both the normal variation and the record's estimate.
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
    #: the record's covariates (in :attr:`TrackedMode.covariates`' order)
    covariates: tuple[float, ...] = ()
    #: the band of normal variation at this record's covariates
    fn_band_hz: tuple[float, float] = (float("nan"), float("nan"))
    zeta_band: tuple[float, float] = (float("nan"), float("nan"))


@dataclass(frozen=True)
class TrackedMode:
    """A reference mode over the campaign: its points, bands and alarms."""

    reference_fn_hz: float
    points: tuple[Point, ...]
    #: the band at the training records' mean covariates (the band itself, without covariates)
    fn_band_hz: tuple[float, float]
    zeta_band: tuple[float, float]
    alarms: tuple[tuple[str, str], ...]
    #: the covariates regressed out of the bands, and f_n's slope on each (Hz per unit)
    covariates: tuple[str, ...] = ()
    fn_slopes: tuple[float, ...] = ()

    def to_dict(self) -> dict:
        """The mode as the report and the JSON list it.

        Returns
        -------
        dict
            ``reference_fn_hz``, ``found``, ``fn_band_hz``, ``zeta_band``, ``alarms``.
        """
        return {"reference_fn_hz": self.reference_fn_hz, "found": len(self.points),
                "fn_band_hz": list(self.fn_band_hz), "zeta_band": list(self.zeta_band),
                "covariates": list(self.covariates), "fn_slopes": list(self.fn_slopes),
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


def _predictor(x: np.ndarray, y: np.ndarray):
    """The training values `y` regressed on `x` (rows: records; columns: 1 and each
    covariate): the function giving the band of normal variation at a record's row, and the
    coefficients. The band is the prediction interval at 1 - BAND_P, Student t over the
    residual's degrees of freedom; without covariates, mean +- t sd sqrt(1 + 1/n)."""
    n, p = x.shape
    if n <= p:
        return (lambda row: (float("nan"), float("nan"))), np.full(p, np.nan)
    coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    resid = y - x @ coef
    s2 = float(resid @ resid) / (n - p)
    inv = np.linalg.pinv(x.T @ x)
    t = stats.t.ppf(1 - BAND_P / 2, n - p)

    def band(row: np.ndarray) -> tuple[float, float]:
        centre = float(row @ coef)
        half = float(t * np.sqrt(s2 * (1 + row @ inv @ row)))
        return (centre - half, centre + half)

    return band, coef


def _covariate_names(results: list[tuple[str, dict]]) -> tuple[str, ...]:
    """The covariates every record states (``covariates`` of its result), sorted."""
    names = None
    for _, res in results:
        have = set((res.get("covariates") or {}).keys())
        names = have if names is None else names & have
    return tuple(sorted(names or ()))


def track(results: list[tuple[str, dict]]) -> list[TrackedMode]:
    """The reference set's modes over the records `results` ((key, result) in campaign order).

    Where every record states the same covariates (a manifest's ``covariates``, stamped on
    its result), the bands are regressed on them: each record's band is the training
    records' prediction at its own covariates.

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
    names = _covariate_names(results)
    n_train = training(len(results))
    series: list[list[Point]] = [[] for _ in reference]
    for index, (key, res) in enumerate(results):
        cov = tuple(float(res["covariates"][c]) for c in names)
        for r, m in _paired(reference, res.get("modes") or []).items():
            series[r].append(Point(index, key, m["fn_hz"], tuple(m["fn_ci95_hz"]), m["zeta"],
                                   tuple(m["zeta_ci95"]), cov))
    return [_tracked(ref, points, n_train, names) for ref, points in zip(reference, series)]


def _tracked(ref: dict, points: list[Point], n_train: int, names: tuple) -> TrackedMode:
    """One reference mode's points with their bands, and its alarms."""
    def rows(pts):
        return np.array([(1.0,) + p.covariates for p in pts]).reshape(len(pts), 1 + len(names))

    train = [p for p in points if p.index < n_train]
    fb, coef = _predictor(rows(train), np.array([p.fn_hz for p in train]))
    zb, _ = _predictor(rows(train), np.array([p.zeta for p in train]))
    mean_row = rows(train).mean(axis=0) if train else np.r_[1.0, np.zeros(len(names))]
    out, alarms = [], []
    for p, row in zip(points, rows(points)):
        z = zb(row)
        p = Point(**{**p.__dict__, "fn_band_hz": fb(row), "zeta_band": (max(z[0], 0.0), z[1])})
        out.append(p)
        for what, ci, band in (("f_n", p.fn_ci95_hz, p.fn_band_hz),
                               ("zeta", p.zeta_ci95, p.zeta_band)):
            if ci[1] < band[0] or ci[0] > band[1]:
                alarms.append((p.key, f"{what} {'below' if ci[1] < band[0] else 'above'} "
                                      "its band"))
    z = zb(mean_row)
    return TrackedMode(float(ref["fn_hz"]), tuple(out), fb(mean_row), (max(z[0], 0.0), z[1]),
                       tuple(alarms), names, tuple(float(c) for c in coef[1:]))
