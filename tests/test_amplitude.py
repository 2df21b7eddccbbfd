"""Peak-to-peak amplitude of a swept sine against synthetic sweeps with a known envelope."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.amplitude import peak_to_peak
from pipeline.errors import InputError
from pipeline.records import Channel, TimeRecord

FS = 256.0


def _sweep(rng, vpp, f0, f1, rate, fn, zeta, noise):
    t = np.arange(int((f1 - f0) / rate * FS)) / FS
    f = f0 + rate * t
    wn, w = 2 * np.pi * fn, 2 * np.pi * f
    g = np.abs(1j * w / (wn ** 2 - w ** 2 + 2j * zeta * wn * w)) * 2 * zeta * wn
    v = 0.5 * vpp * g * np.sin(2 * np.pi * (f0 * t + 0.5 * rate * t ** 2))
    v += noise * rng.standard_normal(t.size)
    return TimeRecord(0.0, 1 / FS, v, Channel("act", "voltage"), source="synthetic")


@pytest.mark.parametrize("vpp,band,fn,zeta", [(350.0, (3.75, 6.0), 5.18, 0.04),
                                              (184.0, (46.0, 52.0), 48.5, 0.027)])
def test_known_peak_to_peak_is_recovered(rng, vpp, band, fn, zeta):
    res = peak_to_peak(_sweep(rng, vpp, *band, 0.05, fn, zeta, noise=0.5), band)
    # the interval is 1.96 x twice the in-band noise: about +-1 V here
    assert res.v_pp_ci95[0] <= vpp <= res.v_pp_ci95[1]
    assert abs(res.v_pp - vpp) < 0.5
    assert res.t_max_s == pytest.approx((fn - band[0]) / 0.05, abs=2.0)


def test_noise_free_sweep_is_exact_to_the_smoothing(rng):
    res = peak_to_peak(_sweep(rng, 100.0, 3.75, 6.0, 0.05, 5.0, 0.04, noise=0.0), (3.75, 6.0))
    assert res.v_pp == pytest.approx(100.0, rel=2e-3)


def test_refusals(rng):
    rec = _sweep(rng, 10.0, 3.75, 6.0, 0.05, 5.0, 0.04, noise=0.1)
    with pytest.raises(InputError, match="reaches the Nyquist frequency 128 Hz"):
        peak_to_peak(rec, (100.0, 130.0))
    with pytest.raises(InputError, match="not an increasing pair"):
        peak_to_peak(rec, (6.0, 3.0))
    short = TimeRecord(0.0, 1 / FS, rec.values[:200], rec.channel, source="s")
    with pytest.raises(InputError, match="too few for a signal"):
        peak_to_peak(short, (3.75, 6.0))
    silent = TimeRecord(0.0, 1 / FS, np.zeros(20000), rec.channel, source="s")
    with pytest.raises(InputError, match="no signal in the sweep band"):
        peak_to_peak(silent, (3.75, 6.0))
