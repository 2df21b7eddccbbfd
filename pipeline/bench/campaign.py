"""A synthetic campaign larger than the thesis, in the ``raw/`` layout, from the lab's analyzer.

N FRF recordings (a viscous SDOF accelerance near 5 Hz through the analyzer's H1 estimate with
20 averages) and N free decays (forced at 1.38 Hz, then switched off, white noise), with their
manifest: every FRF reduced by the transfer-function fit, every decay by the logarithmic
decrement. Seeded; the files are what an analyzer writes (no truth in them).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from pipeline.io import uffwrite
from pipeline.lab import analyzer
from pipeline.progress import progress
from pipeline.records import Channel

FRF_LINES = 201
FS_HZ = 64.0


def decay_values(n_samples: int, fs_hz: float, rng: np.random.Generator,
                 zeta: float = 0.0122, fn_hz: float = 1.38, forced_s: float = 4.0) -> np.ndarray:
    """A forced-then-free decay with white noise (RMS 0.01), as a campaign's decay recordings hold.

    Parameters
    ----------
    n_samples : int
        Samples.
    fs_hz : float
        Sampling rate, Hz.
    rng : numpy.random.Generator
        The seeded noise source.
    zeta : float
        Damping ratio.
    fn_hz : float
        Natural frequency, Hz.
    forced_s : float
        Time of the switch-off, s.

    Returns
    -------
    ndarray, shape (n_samples,)
        The record.
    """
    t = np.arange(n_samples) / fs_hz
    wn = 2 * np.pi * fn_hz
    sig, wd = zeta * wn, wn * np.sqrt(1 - zeta ** 2)
    x0, v0 = np.cos(wn * forced_s), -wn * np.sin(wn * forced_s)
    tau = np.maximum(t - forced_s, 0.0)
    free = np.exp(-sig * tau) * (x0 * np.cos(wd * tau) + (v0 + sig * x0) / wd * np.sin(wd * tau))
    y = np.where(t < forced_s, np.cos(wn * t), free)
    return y + 0.01 * rng.standard_normal(t.size)


def write(out: Path, n: int, *, decay_samples: int = 2560, seed: int = 2026,
          decays: bool = True, distinct: int | None = None) -> Path:
    """Write a campaign of `n` FRFs and (where `decays`) `n` decays under `out`; return its
    manifest. Past `distinct` recordings the files repeat earlier ones byte for byte (a large
    campaign is written in seconds; each is still its own recording to the engine).

    Parameters
    ----------
    out : Path
        The campaign folder.
    n : int
        Recordings of each kind.
    decay_samples : int
        Samples per decay.
    seed : int
        The noise seed.
    decays : bool
        Whether to write decays.
    distinct : int, optional
        Distinct recordings before they repeat.

    Returns
    -------
    Path
        The manifest.
    """
    (out / "frf").mkdir(parents=True, exist_ok=True)
    (out / "decay").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    f = 4.6 + 0.004 * np.arange(FRF_LINES)
    modes = [{"fn_hz": 4.97, "zeta": 0.007}]
    h_true = analyzer.modal_accelerance(f, modes, np.array([1.0]), np.array([1.0]))
    manifest = ['[campaign]', f'title = "Synthetic campaign: {n} FRFs' +
                (f' and {n} decays"' if decays else '"'), '']
    fs = FS_HZ if decay_samples <= 2560 else decay_samples / 40.0
    for k in progress(range(n), label="bench: campaign", total=n):
        manifest += ['[[experiment]]', f'id = "run-{k:04d}"', 'section = "bench"',
                     f'title = "run {k}"', 'mode = 1', '',
                     '[[experiment.recording]]', 'condition = "uncontrolled"', 'kind = "frf"',
                     f'file = "frf/r{k:04d}.uff"', 'method = "fit"', 'band_hz = [4.6, 5.39]', '']
        if decays:
            manifest += ['[[experiment.recording]]', 'condition = "uncontrolled"',
                         'kind = "time"', 'role = "decay"', f'file = "decay/d{k:04d}.uff"',
                         'method = "log-decrement"', 'band_hz = [0.9, 2.0]', '']
        if distinct is not None and k >= distinct:
            shutil.copyfile(out / f"frf/r{k % distinct:04d}.uff", out / f"frf/r{k:04d}.uff")
            if decays:
                shutil.copyfile(out / f"decay/d{k % distinct:04d}.uff",
                                out / f"decay/d{k:04d}.uff")
            continue
        h1, coh = analyzer.h1_estimate(h_true, rng, n_avg=20, drive=1.0, drive_noise=0.005,
                                       response_noise=0.02 * float(np.abs(h_true).max()))
        settings = {"id1": "H1 acceleration / force", "id2": "averages=20",
                    "id3": "13-DEC-26 10:00:00", "id4": "swept sine", "id5": "synthetic"}
        uffwrite.write(out / f"frf/r{k:04d}.uff", uffwrite.frf_datasets(
            f, h1, coh, response=Channel("ACC", "acceleration", node=2, direction=3),
            reference=Channel("FORCE", "force", node=1, direction=3), settings=settings))
        decay = decay_values(decay_samples, float(f"{1 / fs:.5e}") ** -1, rng)
        if decays:
            uffwrite.write(out / f"decay/d{k:04d}.uff", [uffwrite.time_dataset(
                0.0, float(f"{1 / fs:.5e}"), decay,
                channel=Channel("FILM", "voltage", node=1, direction=0),
                settings=settings | {"id1": "film sensor, free decay"})])
    path = out / "experiments.toml"
    path.write_text("\n".join(manifest), encoding="utf-8")
    return path
