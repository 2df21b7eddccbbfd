"""``pipeline modes`` on a long FRF made as an analyzer makes it (51,200 lines, a common setting).

The structure: five modes of a receptance, among them a pair 13 % apart (30 and 34 Hz) whose
second mode stands only 7 dB above the valley between them (opposite modal constants). The
force is white noise; the displacement is its convolution with the modes' impulse response
(exact poles at the samples, z = exp(lambda dt)), with white sensor noise at 2 % of its rms.
The FRF is scipy's H1 (``csd`` over ``welch``, Hann, 64 s segments, 50 % overlap, 15 averages),
0.015625..800 Hz, as a user brings it: once with scipy's coherence, once without (a third-party
export that holds only H).

A row's targets: the whole band searched in under :data:`WALL_TARGET_S` (after the first call,
which pays scipy.signal's import), no mode listed twice (two within half a half-power
bandwidth), and every true mode found (its fn within 2 standard errors plus half a line).
"""

from __future__ import annotations

import time

import numpy as np

from pipeline.peaks import search_modes
from pipeline.records import Channel, FRFRecord

#: (f_n Hz, zeta, modal constant over omega_n^2): the second is the weak one on the first's flank
MODES = ((30.0, 0.01, 1.0), (34.0, 0.01, -0.5), (80.0, 0.015, 0.5), (150.0, 0.02, 0.4),
         (400.0, 0.01, 0.3))
FS_HZ, SEGMENT_S, AVERAGES, F_MAX_HZ = 2048.0, 64.0, 15, 800.0
WALL_TARGET_S = 2.0


def long_frf(seed: int = 2026, coherence: bool = True) -> FRFRecord:
    """The benchmark's H1 FRF (51,200 lines), from a simulated force and displacement.

    Parameters
    ----------
    seed : int
        The noise seed.
    coherence : bool
        Whether the FRF carries scipy's coherence.

    Returns
    -------
    FRFRecord
        The receptance, m/N.
    """
    from scipy import signal

    rng = np.random.default_rng(seed)
    nseg = int(SEGMENT_S * FS_HZ)
    n = nseg * (AVERAGES + 1) // 2
    force = rng.standard_normal(n)
    t = np.arange(int(20.0 * FS_HZ)) / FS_HZ  # the slowest mode's impulse response, to 1e-16
    h = np.zeros(t.size)
    for fn, zeta, c in MODES:
        wn = 2 * np.pi * fn
        wd = wn * np.sqrt(1 - zeta ** 2)
        h += c * wn ** 2 * np.exp(-zeta * wn * t) * np.sin(wd * t) / wd
    x = signal.fftconvolve(force, h)[:n] / FS_HZ
    x += 0.02 * np.std(x) * rng.standard_normal(n)
    kw = dict(fs=FS_HZ, window="hann", nperseg=nseg, noverlap=nseg // 2)
    f, pfx = signal.csd(force, x, **kw)
    _, pff = signal.welch(force, **kw)
    keep = (f > 0) & (f <= F_MAX_HZ)
    coh = signal.coherence(force, x, **kw)[1][keep] if coherence else None
    return FRFRecord(f[keep], (pfx / pff)[keep], Channel("x", "displacement"),
                     Channel("force", "force"), coherence=coh, n_averages=AVERAGES)


def _row(label: str, frf: FRFRecord) -> dict:
    search_modes(frf.band(20.0, 40.0))  # the first call pays for lazy imports
    start = time.perf_counter()
    peaks, rejected = search_modes(frf)
    wall = time.perf_counter() - start
    df = float(frf.freq_hz[1] - frf.freq_hz[0])
    fns = sorted(p.fn_hz for p in peaks)
    twice = sum(1 for a, b in zip(fns, fns[1:])
                if b - a < 0.5 * min(2 * z * fn for fn, z, _ in MODES))
    missed = [fn for fn, _, _ in MODES if not any(
        abs(p.fn_hz - fn) <= 2 * (p.fn_ci95_hz[1] - p.fn_ci95_hz[0]) / 3.92 + 0.5 * df
        for p in peaks)]
    ok = wall < WALL_TARGET_S and twice == 0 and not missed
    return {"frf": label, "lines": str(frf.freq_hz.size), "wall_s": f"{wall:.3f}",
            "modes_true": str(len(MODES)), "modes_found": str(len(peaks)),
            "listed_twice": str(twice), "missed_hz": " ".join(f"{m:g}" for m in missed),
            "rejected_peaks": str(len(rejected)),
            "target": ("PASS" if ok else "FAIL") + f" (under {WALL_TARGET_S:g} s, none twice, "
                      "none missed)"}


def run() -> list[dict]:
    """The rows: the long FRF with and without its coherence.

    Returns
    -------
    list of dict
        Rows of the part's CSV.
    """
    frf = long_frf()
    bare = FRFRecord(frf.freq_hz, frf.h, frf.response, frf.reference, n_averages=AVERAGES)
    return [_row("H1 with coherence (scipy csd/welch/coherence)", frf),
            _row("H1 without coherence (a third-party export)", bare)]


COLUMNS = ["frf", "lines", "wall_s", "modes_true", "modes_found", "listed_twice", "missed_hz",
           "rejected_peaks", "target"]
