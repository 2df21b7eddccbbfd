"""``python -m pipeline.bench OUTDIR [PART...]``: run the benchmarks and write OUTDIR/*.csv, the
plots and OUTDIR/README.md. Parts: accuracy, modal, chain, oma, speed, modes, pipeline,
campaign, cluster, faults (default: all).

Environment: BENCH_DRAWS (Monte Carlo draws per case, 500), BENCH_CAMPAIGN (FRF campaign sizes,
"10 100 1000 10000 100000"), BENCH_MIXED_MAX (largest campaign also run with as many decays,
1000), BENCH_LENGTHS (decay lengths, "1000 10000 100000 1000000"), BENCH_CLUSTER (fits and
decays of the Dask campaign, 1000 each), BENCH_CHAIN_DRAWS (draws per chain case, 200),
BENCH_OMA_DRAWS, BENCH_OMA_PEER and BENCH_OMA_UNC (the output-only part's draws, 50; pyOMA2's
estimates, 20, and its intervals, 4), BENCH_OMA_MONITOR (its monitoring campaign's hourly
records, 1000).
"""

from __future__ import annotations

import os
import platform
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path

from matplotlib.figure import Figure

from pipeline.tables import to_csv as _csv

ROOT = Path(__file__).resolve().parents[2]
PARTS = ("accuracy", "modal", "chain", "oma", "speed", "modes", "pipeline", "campaign",
         "cluster", "faults")




#: Monte Carlo draws per case. A coverage row is held to 95 +/- 3 %: at 200 draws its binomial
#: standard error at 95 % is 1.5 %, so each row leaves the band by chance one time in twenty and a
#: run of some forty rows fails two (seen: the sine fit's f_n covered 99 % at 10 Hz on 200 draws,
#: 93.7 % on 600 others); at 500 it is 0.97 %, and a row leaves by chance one time in 500.
DRAWS = 500
#: Draws per chain case: each simulates and reduces a time record (0.1-1 s); at 200 the
#: coverage's binomial standard error at 95 % is 1.5 %.
CHAIN_DRAWS = 200


def accuracy(out: Path) -> None:
    """The accuracy part: Monte Carlo of every single-FRF and decay estimator against the CRLB
    (``accuracy.csv``), and of the k31 fits (``k31.csv``).

    Parameters
    ----------
    out : Path
        The benchmark's output folder.
    """
    from pipeline.bench import accuracy as acc

    draws = int(os.environ.get("BENCH_DRAWS", str(DRAWS)))
    rows = acc.run(n_draws=draws, workers=os.cpu_count() or 1)
    (out / "accuracy.csv").write_text(_csv(rows, acc.COLUMNS), encoding="utf-8")
    from pipeline.bench import k31

    (out / "k31.csv").write_text(_csv(k31.run(draws), k31.COLUMNS), encoding="utf-8")
    fig = Figure(figsize=(8, 5))
    ax = fig.subplots()
    labels, values, colors = [], [], []
    ests = sorted({r["estimator"] for r in rows})
    for r in rows:
        if r["parameter"] == "zeta" and r.get("rms_over_crlb"):
            labels.append(f"{r['case']} m{r['mode']}\n{r['estimator']}")
            values.append(float(r["rms_over_crlb"]))
            colors.append(f"C{ests.index(r['estimator'])}")
    ax.bar(range(len(values)), values, color=colors)
    ax.axhline(1.0, color="0.3", linewidth=0.8)
    ax.axhline(1.2, color="0.3", linestyle=":", linewidth=0.8)
    ax.set_yscale("log")
    ax.set_xticks(range(len(values)), labels, rotation=90, fontsize=6)
    ax.set_ylabel("RMS error of zeta / sqrt(CRLB)")
    fig.tight_layout()
    fig.savefig(out / "accuracy.png", metadata={"Software": None})


def modal(out: Path) -> None:
    """The modal part: the FRF-set analysis's accuracy, selection and speed beside sdypy-EMA
    (``modal.csv``, ``modal_speed.csv``), and with and without a thread limit on a loaded
    machine (``modal_threads.csv``).

    Parameters
    ----------
    out : Path
        The benchmark's output folder.
    """
    from pipeline.bench import modal as mb

    with_ema = _has("sdypy-EMA")
    rows = mb.run(n_draws=int(os.environ.get("BENCH_DRAWS", str(DRAWS))),
                  workers=os.cpu_count() or 1)
    (out / "modal.csv").write_text(_csv(rows, mb.COLUMNS), encoding="utf-8")
    (out / "modal_speed.csv").write_text(_csv(mb.speed(with_ema=with_ema), mb.SPEED_COLUMNS),
                                         encoding="utf-8")
    (out / "modal_threads.csv").write_text(_csv(mb.threads(), mb.THREAD_COLUMNS),
                                           encoding="utf-8")


def chain(out: Path) -> None:
    """The chain part: damping on FRFs estimated from time-domain simulations, through
    ``pipeline frf`` and through scipy's csd (``chain.csv``), and the estimator's speed against
    scipy.signal.csd (``chain_speed.csv``).

    Parameters
    ----------
    out : Path
        The benchmark's output folder.
    """
    from pipeline.bench import chain as cb

    rows = cb.run(n_draws=int(os.environ.get("BENCH_CHAIN_DRAWS", str(CHAIN_DRAWS))),
                  workers=os.cpu_count() or 1)
    (out / "chain.csv").write_text(_csv(rows, cb.COLUMNS), encoding="utf-8")
    (out / "chain_speed.csv").write_text(_csv(cb.speed(), cb.SPEED_COLUMNS), encoding="utf-8")


def oma(out: Path) -> None:
    """The output-only part: ``pipeline oma`` beside pyOMA2 on simulated ambient records
    (``oma.csv``).

    Parameters
    ----------
    out : Path
        The benchmark's output folder.
    """
    from pipeline.bench import oma as part

    rows = part.run(int(os.environ.get("BENCH_OMA_DRAWS", "50")),
                    int(os.environ.get("BENCH_OMA_PEER", "20")),
                    int(os.environ.get("BENCH_OMA_UNC", "4")), workers=os.cpu_count() or 1,
                    n_efdd=int(os.environ.get("BENCH_OMA_EFDD", "10")))
    (out / "oma.csv").write_text(_csv(rows, part.COLUMNS), encoding="utf-8")
    rows = part.monitoring_rows(int(os.environ.get("BENCH_OMA_MONITOR", "1000")))
    (out / "oma_monitoring.csv").write_text(_csv(rows, [
        "what", "workers", "recordings", "wall_s", "recordings_per_s", "identical_to_local",
        "alarms"]), encoding="utf-8")


def modes(out: Path) -> None:
    """The modes part: ``pipeline modes`` on a 51,200-line H1 FRF (``modes.csv``).

    Parameters
    ----------
    out : Path
        The benchmark's output folder.
    """
    from pipeline.bench import peaks

    (out / "modes.csv").write_text(_csv(peaks.run(), peaks.COLUMNS), encoding="utf-8")


def speed(out: Path) -> None:
    """The speed part: the single-FRF fit beside sdypy-EMA (``speed.csv``).

    Parameters
    ----------
    out : Path
        The benchmark's output folder.
    """
    from pipeline.bench import speed as sp

    with_ema = _has("sdypy-EMA")
    rows = sp.run(with_ema=with_ema)
    (out / "speed.csv").write_text(_csv(rows, sp.COLUMNS), encoding="utf-8")
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    for k, key in enumerate(sorted({(r["tool"], r["how"]) for r in rows})):
        sel = [r for r in rows if (r["tool"], r["how"]) == key]
        ax.loglog([int(r["batch_size"]) for r in sel], [float(r["per_frf_ms"]) for r in sel],
                  "o-", color=f"C{k}", label=f"{key[0]}, {key[1]}")
    ax.set_xlabel("FRFs in the batch")
    ax.set_ylabel("wall time per FRF (ms, one thread)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "speed.png", metadata={"Software": None})


def pipeline_time(out: Path) -> None:
    """The pipeline part: ``make`` from an empty build against the bare import time
    (``pipeline.csv``).

    Parameters
    ----------
    out : Path
        The benchmark's output folder.
    """
    from pipeline.bench import engine

    rows = engine.make_rows()
    (out / "pipeline.csv").write_text(_csv(rows, ["what", "wall_s", "x_import", "peak_rss_mib", "target"]),
                                      encoding="utf-8")


def campaign(out: Path) -> None:
    """The campaign part: throughput and memory of ``pipeline reduce`` over campaign sizes
    (``campaign.csv``).

    Parameters
    ----------
    out : Path
        The benchmark's output folder.
    """
    from pipeline.bench import campaign as camp
    from pipeline.bench import engine

    sizes = [int(v) for v in os.environ.get("BENCH_CAMPAIGN", "10 100 1000 10000 100000").split()]
    lengths = [int(v) for v in os.environ.get("BENCH_LENGTHS",
                                              "1000 10000 100000 1000000").split()]
    rows = engine.campaign_rows(sizes, int(os.environ.get("BENCH_MIXED_MAX", "1000")))
    with tempfile.TemporaryDirectory() as tmp:
        for n in lengths:
            raw = Path(tmp) / f"length{n}"
            camp.write(raw, 1, decay_samples=n)
            decay = raw / "decay/d0000.uff"
            csv_path = Path(tmp) / f"d{n}.csv"
            w1, r1 = engine.measured([sys.executable, "-m", "pipeline", "ingest", str(decay),
                                      str(csv_path), "--kind", "time"])
            w2, r2 = engine.measured([sys.executable, "-m", "pipeline", "damping", str(csv_path),
                                      "--method", "log-decrement", "--band", "0.9", "2.0", "-o",
                                      str(Path(tmp) / f"d{n}.json")])
            rows.append({"what": "decay record length (ingest + log-decrement)",
                         "recordings": "1", "samples": str(n), "wall_s": f"{w1 + w2:.2f}",
                         "peak_rss_mib": f"{max(r1, r2):.1f}"})
    columns = ["what", "recordings", "samples", "jobs", "wall_s", "per_recording_ms",
               "marginal_ms", "estimator_ms", "overhead_x_estimator", "peak_rss_mib",
               "peak_x_smallest", "peak_kib_per_recording", "target"]
    (out / "campaign.csv").write_text(_csv(rows, columns), encoding="utf-8")
    fig = Figure(figsize=(8, 3.5))
    ax1, ax2 = fig.subplots(1, 2)
    for k, what in enumerate(("fits", "fits and log decrements")):
        sel = [r for r in rows if r["what"] == what]
        if not sel:
            continue
        x = [int(r["recordings"]) for r in sel]
        ax1.loglog(x, [float(r["wall_s"]) for r in sel], "o-", color=f"C{k}",
                   label=f"wall time (s), {what}")
        ax1.loglog(x, [float(r["peak_rss_mib"]) for r in sel], "s--", color=f"C{k}",
                   label=f"peak RSS (MiB), {what}")
    ax1.set_xlabel("recordings (pipeline reduce --jobs 2)")
    ax1.legend(fontsize=6)
    sel = [r for r in rows if r["what"].startswith("decay record length")]
    if sel:
        x = [int(r["samples"]) for r in sel]
        ax2.loglog(x, [float(r["wall_s"]) for r in sel], "o-", label="wall time (s)")
        ax2.loglog(x, [float(r["peak_rss_mib"]) for r in sel], "s--", label="peak RSS (MiB)")
        ax2.set_xlabel("samples in one decay")
        ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "campaign.png", metadata={"Software": None})


def cluster(out: Path) -> None:
    """The cluster part: a campaign on Dask clusters of 1, 2 and 4 workers on this machine, and a
    killed worker (``cluster.csv``).

    Parameters
    ----------
    out : Path
        The benchmark's output folder.
    """
    from pipeline.bench import engine

    rows = engine.cluster_rows(int(os.environ.get("BENCH_CLUSTER", "1000")))
    (out / "cluster.csv").write_text(_csv(rows, ["what", "workers", "recordings", "wall_s",
                                                 "recordings_per_s", "identical_to_local"]),
                                     encoding="utf-8")


def faults(out: Path) -> None:
    """The faults part: the campaign engine killed, its files corrupted, a recording changed
    mid-run, a full disk, a Dask worker and scheduler lost (``faults.csv``).

    Parameters
    ----------
    out : Path
        The benchmark's output folder.
    """
    from pipeline.bench import faults as fb

    (out / "faults.csv").write_text(_csv(fb.run(), fb.COLUMNS), encoding="utf-8")


#: The README's section on each part (placeholders: draws, mixed_max, cluster, cpus).
SECTIONS = """## accuracy.csv, accuracy.png

Monte Carlo ({draws} draws per case) of every damping estimator
against the Cramér-Rao lower bound of the parameter model it assumes (`crlb_model`): bias, RMS
error, both over sqrt(CRLB), and the coverage of the estimator's 95 % interval (blank where the
estimator gives none). Targets: the transfer-function fit (`fit`) and the decaying-sinusoid fit
(`sine-fit`) within RMS <= 1.2 sqrt(CRLB), |bias| <= 0.25 sqrt(CRLB), coverage 95 +/- 3 %. The
real part (Eq. 5-1 on the extrema of a local lone-mode model fitted to the band, its parameters
resampled for the interval) must answer on >= 99 % of the draws wherever sqrt(CRLB) of zeta is
below 10 % of zeta, with RMS <= 3 sqrt(CRLB) and coverage 95 +/- 3 % over all draws, a refusal
counting as a miss (`coverage_all_draws`); the `target` column says PASS or FAIL per case. The
half-power bandwidth and the logarithmic decrement are less efficient by construction;
`n_failed` counts the draws where an estimator refused the data. Bias, RMS and `coverage` are
over the draws the estimator accepted. The case `leak-7.60-with-9.09hz` measures model error:
the fit is given one mode over 6.8-8.2 Hz while a mode at 9.09 Hz leaks in from above (Table
5-3's mode 2); the fit must see it (it adds residual terms where an F-test on the lines wants
them) and cover at 95 +/- 3 %, against the bound of the model with both modes. The real part
sees the leak's slope in Re H, which moves the extrema Eq. (5-1) reads: there its target is no
silently wrong number, each draw refused with the reason or covered by its interval (`refused or
covering` >= 92 % of the draws). The case `h1-50avg-47.86hz` is an analyzer's H1 estimate of
50 averages (input and output noise per block, then H1 and its coherence), so that the intervals
take their production path: line noise from the coherence and the number of averages. The
decays are forced at resonance and then switched off, as Section 5.2 recorded them; their bound includes the switch-off time as a parameter.

## k31.csv

Coverage of the k31 intervals (Table 4-3, and Table 4-4's joint fit) over the same number of
draws: every Chapter 4 experiment re-measured in the virtual laboratory with fresh channel noise
and reduced from Va/Vf with the drive FRF of the same averages (`ratio+drive`, the film channel's
noise separated: errors in variables), without it (`ratio`: H1's k31, the interval reaching down
to H2's, a bound), and, where the actuator film drives the beam, by the joint fit of k31 and the
actuator's pickup (`joint`). Targets: 95 +/- 3 % where the model fits, with at most 1 % of the
draws flagged; where it does not (Va/Vf of Section 4.3, whose film carries the pickup) lack of
fit flagged on >= 99 % of the draws and the widened interval covering >= 92 %; the bound
covering >= 95 %. See `pipeline/bench/k31.py`.

## modal.csv, modal_speed.csv

The modal analysis of FRF sets (`pipeline modal`) over the same number of draws per case:
roving-response sets of 8, 12 and 20 H1 estimates (40 averages) of three modes, a close pair at
30/33 Hz and one at 61 Hz, at SNR 100 and 15, with the 61 Hz mode excited at a twentieth, and
with model error: the band cut at 55 Hz, so that the 61 Hz mode leaks in from above it (the
analysis must find the two modes inside and add the leak terms itself), and a MIMO test (8
responses against two references, 16 FRFs; each shape combined over both); and a close complex
pair (30 and 30.18 Hz, 0.6 % apart, a third of their half-power bandwidths; shapes of MPC 0.27
and 0.36, non-proportional damping; 6 responses at SNR 50, lines 25-36 Hz at 0.01 Hz), which
the diagram splits between two columns of 5-7 stable orders of 20; and the cases of the
modal-analysis issue: a pair 1.4 % apart damped 1 : 3 (zeta 0.005 and 0.015), complex modes of
MPC 0.82-0.85, two complex pairs 0.6 % apart (MPC 0.65 / 0.70 and 0.28 / 0.35), a mode at a
twentieth of the strength of one 4 Hz above the band's top, a 6-point set at SNR 10, and 25
points of 5 modes, two of them 3 % apart. Per mode inside the band: bias, RMS and both over sqrt(CRLB) of the shared-pole model (the poles' reduced
information at the truth; with the leak terms where a mode leaks in), coverage of the 95 %
intervals of f_n and zeta and of the shapes' components (`shape_re`, `shape_im`: each
component's real and imaginary interval against the true shape, scaled as the estimate is),
the shapes' smallest MAC against the truth, and how often the automatic choice found exactly
the modes inside the band (`right_count`).
Targets: RMS <= 1.2 sqrt(CRLB), |bias| <= 0.25 sqrt(CRLB), coverage 95 +/- 3 %, MAC >= 0.999,
the right count on >= 98 % of the draws. `modal_speed.csv`: one set of 100 FRFs x 2,000 lines,
this pipeline (automatic choice and global fit, and told the mode count) against sdypy-EMA's
LSCF + LSFD at orders 60 (its README's), 40 (this pipeline's highest: equal model order), 20 and
10 (near equal mode count; reported, the 5 x target is at 40 and 60) (the modes picked nearest
the true frequencies, which this pipeline is not told), wall
time (each tool's fastest call over rounds that call every tool once, so that a slow spell of
the machine slows them alike) and each one's largest relative error. See `pipeline/bench/modal.py`.
`modal_threads.csv`: the same set analysed in a fresh interpreter with the numerical libraries'
default threads (one per core) and with one (as `pipeline`'s stages and the campaign's workers
run), on this machine idle and with every core kept busy by another process; target: one
thread at most 5 % slower than the default, idle or loaded.

## chain.csv, chain_speed.csv

Damping on FRFs made as analyzers make them: an SDOF accelerance (20 Hz, zeta 0.02) simulated
in the time domain (first-order hold, exact poles; a random force, 2 % output noise), H1 with a
Hann window, 50 % overlap and 30 segments at 2, 4, 10 and 40 lines per half-power band, through
`pipeline frf` (the FRF states its window, so the resolution bias is removed and the lines'
correlation is in the intervals) and through a third party's H1 (scipy.signal.csd and welch
written to a CSV with coherence, stating no window: the bias a Hann window would make is bounded
and flagged); the LPM on the same record length as the 2-line H1; an impact test (5 hits,
exponential window, 1 % noise on both channels, simulated at 16 x the sampling rate); the 10-line
H1 with a second mode at 30 or 40 Hz outside the band; a stepped sine's exact lines times a 1 or
2 % complex multiplicative error, in a CSV without coherence, at 10 and 4 lines; free decays of
the 20 Hz mode with a 61 Hz mode ringing, a DC, white noise and a 12-bit converter, after a
pre-trigger or recorded from the release. Each row: `pipeline damping --method fit`,
`real-part` and `half-power` (`log-decrement` and `sine-fit` for decays) over
`BENCH_CHAIN_DRAWS` draws (200): bias, scatter, the intervals' mean standard deviation,
coverage of the unflagged draws and of all.
Targets: coverage 95 +/- 3 % where unflagged and at most 5 % of clean draws flagged or refused,
or at least 90 % flagged. `chain_speed.csv`: `pipeline frf`'s estimator against scipy.signal's
csd and welch called directly for the same set (one input, 8 outputs, 2^18 samples), fastest of
5 interleaved rounds; target: at least as fast. See `pipeline/bench/chain.py`.

## speed.csv, speed.png

Wall time per FRF (800 lines, 20-100 Hz used) of this pipeline's fit, one by one and as a batch,
against sdypy-EMA's LSCF run per FRF (with its README's stabilisation sweep to order 60, and
to the orders 20 and 10, comparable to a fit told the mode count, where it is faster and more
accurate) and as one global model of the batch, with each one's damping error; the fastest of `repeats` runs (as `timeit` reports). Targets: <= 5 ms for a
single FRF, <= 2 ms per FRF in a batch of 100. See
`pipeline/bench/speed.py` for how sdypy-EMA is run and its pitfalls (lines from 0 Hz; pole
selection below about 25 Hz).

## modes.csv

`pipeline modes` (peak picking, each peak refined by a one-mode fit; the residual of the modes
found searched once more) on a 51,200-line H1 FRF of five modes, among them a pair 13 % apart
whose weaker mode stands 7 dB above the valley between them, made from simulated force and
displacement time data by scipy's `csd`/`welch` (Hann, 50 % overlap, 15 averages), with its
coherence and without (`pipeline/bench/peaks.py`). Targets: the whole band in under 2 s, no
mode listed twice, none missed.

## pipeline.csv

`make` on the shipped `raw/` from an empty build folder with a warm `.venv` (`make -j1` and
`make -j2`: the engine's local pool of 1 and 2 workers; plain `make`: a worker per CPU, what a
user runs), then `make -j2` with nothing to do, and with the engine run but every result up to
date. `x_import` is the wall time over the bare import
time of the libraries a reduction uses (a fresh interpreter importing NumPy, SciPy, pandas,
Matplotlib's Agg, pyuff and filterpy; median of 5), measured in the same run. Target: plain
`make` from an empty build at most 3 x the bare import time (`target`).

## campaign.csv, campaign.png

Synthetic campaigns from the lab (`pipeline/bench/campaign.py`; past 1,000 recordings the files
repeat byte for byte, each still a recording of its own) reduced by
`pipeline reduce --jobs 2` from an empty build folder: N fits (10 to 10^5) and, up to
{mixed_max}, N fits with N log decrements. `per_recording_ms`:
wall time over recordings (start-up included); `marginal_ms`: the wall time a recording adds
between two sizes (start-up cancels); `estimator_ms`: the estimator alone on one thread (median
of 40 records through the stage function, no I/O), timed just before each campaign (this
machine's speed drifts over minutes); `overhead_x_estimator`: (`marginal_ms` x jobs - e) / e, e
the mean `estimator_ms` of the two campaigns the marginal spans: the CPU time a recording costs
beyond its estimator, in units of the estimator; `peak_x_smallest`: the peak RSS (the largest
process's: the client) over the smallest campaign's of the same kind; `peak_kib_per_recording`:
its growth from there per recording. Targets (`target`): overhead at most 2 x the estimator from
10^4 recordings; wall time linear; peak memory growing by at most 2 KiB per recording (the
engine keeps the jobs it has still to reduce in memory). Then one decay record of 10^3 to 10^6 samples through
`ingest` and the logarithmic decrement, each in a process of its own.

## cluster.csv

A campaign of {cluster} fits and as many log decrements on the
local pool (2 workers, the reference) and on Dask clusters started on this machine by the
benchmark (`dask scheduler` and `dask worker` processes on 127.0.0.1, one thread each, with 1, 2
and 4 workers; this machine has {cpus} CPUs, so 4 oversubscribes it): wall time,
throughput, and whether every output equals the local pool's byte for byte. Then the 2-worker
cluster with one worker process killed (SIGKILL) mid-campaign: its recordings are recomputed on
the other worker and by the one the nanny restarts, and the outputs must still be identical.

## faults.csv

The campaign engine attacked (`pipeline/bench/faults.py`), each case against a clean run of the
same campaign of 20 fits and 20 log decrements, every run in the one build folder: kill -9 of
the client at 20 seeded random moments (no process of the run may survive it, no `pymp-` folder
be left, the rerun's outputs and `campaign.json` must be the clean run's byte for byte); each
kind of state and output file garbled, cut in half and deleted (the rerun: status 0, no
traceback, the clean outputs); a recording truncated mid-run and restored after it (bytes and
modification time); the build folder on a 1 MiB tmpfs (where `mount` is allowed: one `error:`
line naming a file, then the clean outputs with room again); on a real Dask cluster a worker
killed, and the scheduler killed (one `error:` line naming it, then a new cluster). A case
passes when every trial does.
"""


def readme(out: Path, parts: list[str]) -> None:
    """The benchmark's README: what each part measured, with its rows.

    Parameters
    ----------
    out : Path
        The benchmark's output folder.
    parts : list of str
        The parts run.
    """
    versions = ", ".join(f"{p} {metadata.version(p)}" for p in
                         ("numpy", "scipy", "pyuff", "filterpy", "matplotlib")
                         if _has(p))
    ema = metadata.version("sdypy-EMA") if _has("sdypy-EMA") else "not installed"
    text = f"""# Benchmarks

Written by `make bench` on {platform.node() or 'this machine'} ({platform.machine()},
{os.cpu_count()} CPUs, Python {platform.python_version()}, {platform.system()}); {versions};
sdypy-EMA {ema}. Numerical libraries single-threaded (OMP/OpenBLAS/MKL threads = 1). Parts run:
{', '.join(parts)}. Timings are this machine's and change from run to run; the accuracy numbers
are seeded and reproduce.

"""
    text += SECTIONS.format(draws=os.environ.get("BENCH_DRAWS", str(DRAWS)),
                            mixed_max=os.environ.get("BENCH_MIXED_MAX", "1000"),
                            cluster=os.environ.get("BENCH_CLUSTER", "1000"), cpus=os.cpu_count())
    (out / "README.md").write_text(text, encoding="utf-8")


def _has(name: str) -> bool:
    """Whether the distribution `name` is installed (a peer of the benchmarks)."""
    try:
        metadata.version(name)
        return True
    except metadata.PackageNotFoundError:
        return False


def main(argv: list[str]) -> int:
    """Run the benchmark parts (``python -m pipeline.bench OUTDIR PART...``).

    Parameters
    ----------
    argv : list of str
        ``[OUTDIR, PART...]``.

    Returns
    -------
    int
        0, or 2 for an unknown part.
    """
    out = Path(argv[0]) if argv else ROOT / "reports/bench"
    parts = argv[1:] or list(PARTS)
    unknown = [p for p in parts if p not in PARTS]
    if unknown:
        print(f"error: unknown benchmark part(s) {', '.join(unknown)}; parts: "
              f"{', '.join(PARTS)}", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    for part in parts:
        t = time.perf_counter()
        {"accuracy": accuracy, "modal": modal, "chain": chain, "oma": oma, "speed": speed,
         "modes": modes,
         "pipeline": pipeline_time,
         "campaign": campaign, "cluster": cluster, "faults": faults}[part](out)
        print(f"bench: {part} done in {time.perf_counter() - t:.0f} s", file=sys.stderr)
    readme(out, parts)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
