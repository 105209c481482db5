"""Noise characterization (astrosins.characterize) against independent truth: allantools (the
overlapping ADEV, NIST SP 1065 EDF and χ² intervals, Kasdin power-law noise with its predicted
ADEV), scipy's χ² quantiles, and the simulator's per-head star noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats

from astrosins import _native
from astrosins import characterize as ch
from astrosins.telemetry import GyroData, StarData

allantools = pytest.importorskip("allantools")
from allantools import noise_kasdin  # noqa: E402

#: Same estimator, same data: only float rounding of the running sum may differ.
ADEV_REL_TOL = 1e-12
#: Student t (B − 1 = 7 dof) 99 % two-sided: the batch-means interval of a fitted coefficient.
T99 = float(scipy.stats.t.ppf(0.995, ch.BATCHES - 1))
TAU0 = 0.01


def test_overlapping_adev_matches_allantools() -> None:
    rng = np.random.default_rng(5)
    n = 50_000
    # White rate + a random-walk rate + a large constant rate (the precision case of the mean removal).
    rate = 2e-5 * rng.standard_normal(n) + np.cumsum(1e-7 * rng.standard_normal(n)) + 0.05
    d = rate * TAU0
    factors = [2**k for k in range(15) if n + 1 >= 2 * 2**k + 2]
    ours = _native.allan_variance(d, TAU0, factors)
    taus, adev, _, _ = allantools.oadev(rate, rate=1 / TAU0, data_type="freq", taus=ours["tau_s"])
    assert np.allclose(taus, ours["tau_s"], rtol=0, atol=1e-15)
    rel = np.abs(np.sqrt(ours["avar"]) / adev - 1)
    assert rel.max() <= ADEV_REL_TOL, rel.max()


@pytest.mark.parametrize("alpha", [2, 0, -1, -2])
def test_edf_and_interval_match_allantools(alpha: int) -> None:
    for n_phase, m in ((1001, 1), (1001, 4), (100_001, 64), (513, 128)):
        ours = _native.allan_edf(n_phase, m, alpha)
        ref = allantools.edf_simple(n_phase, m, alpha)
        assert ours == pytest.approx(ref, rel=1e-14)
        lo, hi = _native.deviation_interval(2.0, ours, ch.CI_1SIGMA)
        rlo, rhi = allantools.confidence_interval(2.0, ref, ch.CI_1SIGMA)
        assert (lo, hi) == pytest.approx((rlo, rhi), rel=1e-9)


def test_chi2_quantile_matches_scipy() -> None:
    for k in (0.7, 1.0, 3.0, 12.5, 300.0, 40_000.0):
        for p in (1e-4, 0.158, 0.5, 0.841, 0.999):
            assert _native.chi2_quantile(p, k) == pytest.approx(scipy.stats.chi2.ppf(p, k), rel=1e-9)


def _power_law_gyro(seed: int, n: int) -> tuple[GyroData, list[float]]:
    """Three independent axes of Kasdin power-law phase (angle) noise: white PM (Q), white FM (N),
    flicker FM (B), random-walk FM (K); the truth from allantools' predicted ADEV of each."""
    comps = ((0, 1e-18), (-2, 1e-16), (-3, 2e-19), (-4, 1e-23))  # (b of the phase PSD, qd)
    tau = 16 * TAU0
    basis = [3 / tau**2, 1 / tau, 2 * math.log(2) / math.pi, tau / 3]
    truth = [0.0] * 4
    axes = []
    for axis in range(3):
        x = np.zeros(n + 1)
        for i, (b, qd) in enumerate(comps):
            np.random.seed(1000 * seed + 10 * axis + i)  # noqa: NPY002 (allantools draws from the global state)
            g = noise_kasdin.Noise(n + 1, qd, b)
            g.generateNoise()
            x += np.asarray(g.time_series[: n + 1])
            truth[i] = math.sqrt(g.adev(TAU0, tau) ** 2 / basis[i])
        axes.append(np.diff(x))
    return GyroData(np.arange(1, n + 1) * TAU0, np.column_stack(axes)), truth


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_static_fit_recovers_q_n_b_k(seed: int) -> None:
    gyro, truth = _power_law_gyro(seed, 2**17)
    fit = ch.characterize_gyro(gyro, static=True).combined.fit
    for i, name in enumerate(ch.TERM_NAMES):
        err = fit.value(i) - truth[i]
        assert abs(err) <= T99 * fit.sigma[i], f"{name}: {fit.value(i):.4g} vs {truth[i]:.4g} (σ {fit.sigma[i]:.2g})"
    # The intervals are informative, not merely wide: N to 1 %, Q to 30 %; B and K, resolved only at
    # the longest cluster times (and conservatively by batch means), below their own value.
    assert fit.sigma[1] < 0.01 * truth[1] and fit.sigma[0] < 0.3 * truth[0]
    assert fit.sigma[2] < truth[2] and fit.sigma[3] < truth[3]


def test_motion_removed_fit_ignores_a_maneuver() -> None:
    """White increment noise on a rate that slews (quadratic and sinusoidal segments): the raw Allan
    deviation is dominated by the motion, the motion-removed one recovers N."""
    rng = np.random.default_rng(3)
    tq, n = 1 / 32, 32 * 240
    t = np.arange(1, n + 1) * tq
    omega = np.where(t < 120, 0.02 * np.sin(2 * np.pi * t / 20), 0.087 * np.exp(-(((t - 180) / 15) ** 2)))
    sigma = 0.013 * ch.RAD_PER_ARCSEC
    d = np.column_stack([omega * tq + sigma * rng.standard_normal(n) for _ in range(3)])
    g = ch.characterize_gyro(GyroData(t, d))
    f = g.combined.fit
    truth = sigma / math.sqrt(tq)
    assert abs(f.arw_rad_rt_s - truth) <= T99 * f.sigma[1], (f.arw_rad_rt_s / truth, f.sigma[1] / truth)
    raw = ch.characterize_gyro(GyroData(t, d), static=True).combined.fit
    assert raw.arw_rad_rt_s > 1.5 * truth or raw.rrw_rad_s_rt_s > 0  # what the motion does to the raw fit


def test_too_little_data_falls_back_with_warnings() -> None:
    rng = np.random.default_rng(1)
    tq, n = 1 / 32, 32 * 30  # 30 s
    t = np.arange(1, n + 1) * tq
    gyro = GyroData(t, 1e-7 * rng.standard_normal((n, 3)))
    ts = np.arange(0, 30, 0.25)
    star = StarData.from_arrays(ts, np.tile([1.0, 0, 0, 0], (len(ts), 1)))
    res = ch.characterize(gyro, star)
    assert not res.gyro_learned and not res.star_learned
    assert any("gyro: 30.0 s" in w for w in res.warnings)
    assert any("fewer than 200" in w for w in res.warnings)
    from astrosins.telemetry import SensorNoise

    d = SensorNoise.paper_default()
    assert res.noise.arw_rad_rt_s == d.arw_rad_rt_s and res.noise.star_noise_rad == d.star_noise_rad
