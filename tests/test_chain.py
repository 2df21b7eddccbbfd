"""The measurement chain taken out of damping results: the window's smoothing and line
correlation against their closed forms, and the resolution bias of FRFs that `pipeline frf`
estimated from time-domain simulations, removed where the FRF says how it was made."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as ss

from pipeline import stages
from pipeline.damping.chain import Chain, chain_of, kernel, line_correlation, smoothed
from pipeline.records import Channel, FRFRecord, TimeRecord
from pipeline.spectral import FRFSettings, estimate_frfs

FN, ZETA, FS = 20.0, 0.02, 256.0
BW = 2 * ZETA * FN  # half-power bandwidth, Hz


def _system():
    wn = 2 * np.pi * FN
    b, a, _ = ss.cont2discrete(([1.0, 0, 0], [1.0, 2 * ZETA * wn, wn ** 2]), 1 / FS,
                               method="zoh")
    return b.ravel(), a


def _h1(lines_per_band: float, seed: int, n_avg: int = 30) -> FRFRecord:
    """H1 (Hann, 50 % overlap, `n_avg` segments) of a time-domain simulation of an SDOF with
    2 % output noise, at `lines_per_band` lines per half-power band."""
    b, a = _system()
    seg = int(round(FS / (BW / lines_per_band)))
    n = seg * (n_avg + 1) // 2
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n + 4096)
    y = ss.lfilter(b, a, x)[4096:]  # the start-up transient left out
    x = x[4096:]
    y = y + 0.02 * np.std(y) * rng.standard_normal(n)
    force = TimeRecord(0.0, 1 / FS, x, Channel("force", "force"))
    acc = TimeRecord(0.0, 1 / FS, y, Channel("acc", "acceleration"))
    return estimate_frfs(force, [acc], FRFSettings(segment_n=seg)).frfs[0]


def test_the_hann_kernel_and_its_line_correlation_have_their_closed_forms():
    u, k = kernel("hann")
    assert abs(k.sum() - 1) < 1e-12 and abs(u @ k) < 1e-12
    # sum of w^2 e^(-2 pi j n / N) / sum w^2 for Hann is -2/3, then 1/6 at lag 2
    np.testing.assert_allclose(line_correlation("hann")[:3], [1, 4 / 9, 1 / 36], atol=1e-12)
    np.testing.assert_allclose(line_correlation("rect")[:3], [1, 0, 0], atol=1e-12)
    # a constant and a straight line are unchanged by the smoothing
    f = np.linspace(10, 30, 41)
    np.testing.assert_allclose(smoothed(lambda v: 2 + 0.5j * v, f, Chain("hann")), 2 + 0.5j * f,
                               rtol=1e-12)


def test_only_an_frf_that_states_its_window_is_corrected():
    frf = _h1(4, 0)
    assert chain_of(frf) == Chain("hann")
    bare = FRFRecord(frf.freq_hz, frf.h, frf.response, frf.reference, coherence=frf.coherence,
                     n_averages=frf.n_averages)
    assert chain_of(bare) is None
    band = (FN - 6 * BW, FN + 6 * BW)
    out = stages.damping(bare, file="x", method="fit", band_hz=band)
    assert "chain" not in out


@pytest.mark.parametrize("lines", [2, 4, 10])
def test_the_fit_s_resolution_bias_is_removed_and_its_interval_covers(lines):
    band = (FN - 6 * BW, FN + 6 * BW)
    raw, fixed = [], []
    for seed in range(20):
        frf = _h1(lines, seed)
        bare = FRFRecord(frf.freq_hz, frf.h, frf.response, frf.reference,
                         coherence=frf.coherence, n_averages=frf.n_averages)
        raw.append(stages.damping(bare, file="x", method="fit", band_hz=band)["modes"][0])
        out = stages.damping(frf, file="x", method="fit", band_hz=band)
        assert not out.get("flags") and not out.get("misfit"), (out.get("flags"), out.get("misfit"))
        fixed.append(out["modes"][0])
    bias_raw = np.mean([m["zeta"] for m in raw]) / ZETA - 1
    bias = np.mean([m["zeta"] for m in fixed]) / ZETA - 1
    # the bias the window makes, about (line spacing / half-power band)^2, from 24 % at 2 lines
    assert bias_raw > {2: 0.15, 4: 0.03, 10: 0.005}[lines]
    # what is left: about 1/20 of the raw bias at 2 and 4 lines; at 10 lines the correction
    # overshoots by about a fifth of the raw bias (-0.2 % of zeta in 40 draws, under one standard
    # deviation of the estimate), which the correction's uncertainty in the interval takes
    assert abs(bias) < bias_raw * {2: 0.25, 4: 0.25, 10: 0.4}[lines]
    covered = sum(m["zeta_ci95"][0] <= ZETA <= m["zeta_ci95"][1] for m in fixed)
    # 95 % intervals: at least 17 of 20 cover with probability 0.98; an interval that covered
    # at 85 % would pass only with probability 0.65
    assert covered >= 17, covered
    assert sum(m["zeta_ci95"][0] <= ZETA <= m["zeta_ci95"][1] for m in raw) <= {2: 0, 4: 2, 10: 10}[lines]
    # the intervals are not merely wide: their mean half-width is within a factor 1.6 of
    # 1.96 x the scatter of the estimates
    half = np.mean([(m["zeta_ci95"][1] - m["zeta_ci95"][0]) / 2 for m in fixed])
    assert half < 1.6 * 1.96 * np.std([m["zeta"] for m in fixed])


def test_coarser_lines_than_the_model_can_take_are_flagged():
    frf = _h1(0.7, 0)
    band = (FN - 8 * BW, FN + 8 * BW)
    out = stages.damping(frf, file="x", method="fit", band_hz=band)
    assert any(f.startswith("RESOLUTION: the hann window's resolution bias") for f in out["flags"])


def test_an_impact_frf_s_exponential_window_is_taken_out_of_its_damping():
    from test_frf import FS as IMPACT_FS, _impact_record, records

    x, y = _impact_record([1.0, 5.0, 9.0], [1.0, 1.0, 1.0])
    force, resp = records(x, [y], quantity="displacement")
    frf = estimate_frfs(force, resp, FRFSettings(impact=True, segment_n=int(4 * IMPACT_FS),
                                                 exp_tau_s=0.5)).frfs[0]
    out = stages.damping(frf, file="x", method="fit", band_hz=(15.0, 25.0))
    mode = out["modes"][0]
    assert out["chain"]["exp_tau_s"] == 0.5 and out["chain"]["impact"]
    # the window alone adds 1 / (omega_n tau) = 0.016 to the true 0.02
    assert abs(mode["zeta"] - 0.02) < 5e-4 and mode["zeta_ci95"][0] <= 0.02 <= mode["zeta_ci95"][1]


def test_a_bias_that_cannot_be_computed_is_flagged_not_hidden(monkeypatch):
    from pipeline.errors import InputError
    from pipeline.stages import chain

    frf = _h1(4, 0)
    out = stages.damping(frf, file="x", method="fit", band_hz=(FN - 6 * BW, FN + 6 * BW))

    def refuse(_):
        raise InputError("no pair of extrema")

    plain = dict(out, modes=[{k: v for k, v in m.items()} for m in out["modes"]])
    plain.pop("chain")
    res = chain.corrected(frf, plain, "fit", refuse)
    assert res["modes"] == plain["modes"]
    assert res["flags"][-1].startswith("RESOLUTION: the hann window's resolution bias could not")
