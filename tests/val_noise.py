"""Noise learned from simulated telemetry against the simulator's truth (no truth given to the
learner), on our simulator and on Basilisk's (tests/independent/: other dynamics, reaction-wheel
jitter, other sensor models): the gyro ARW of the spectral floor within its own derived interval,
with wheel jitter and maneuvers, at 32–200 Hz and noise levels other than the scenarios'; the star σ
within 3.29 standard errors of their χ² EDF. The full table, with the estimators run on the learned
noise, is scripts/noise_validation.py (docs/telemetry.md) and scripts/independent_telemetry.py
(docs/independent-validation.md)."""

from __future__ import annotations

import math

import pytest

from astrosins import characterize as ch
from astrosins import simulate
from astrosins.config import noise_from_telemetry
from independent import basilisk_telemetry as bt
from independent.basilisk_scenario import RAD_PER_ARCSEC, BasiliskScenario

#: 99.9 % two-sided normal quantile: a learned figure against the truth, in its own standard errors.
Z_TOL = 3.29


def _z(value: float, truth: float, sigma: float) -> float:
    return (value - truth) / sigma


@pytest.mark.slow
@pytest.mark.parametrize(
    ("scenario", "overrides"),
    [
        ("paper", {}),
        ("paper", {"gyro.noise_arcsec_per_increment": 0.1}),
        ("agile", {}),
        ("agile", {"gyro.arw_arcsec_rt_s": 0.005 / math.sqrt(1 / 64)}),
        ("agile-jitter", {}),
        ("agile-jitter", {"gyro.arw_arcsec_rt_s": 0.1 / math.sqrt(1 / 64)}),
    ],
)
@pytest.mark.parametrize("seed", [11, 12])
def test_learned_arw_and_star_noise_match_the_truth(scenario: str, overrides: dict[str, float], seed: int) -> None:
    tel = simulate.simulate(scenario, seed=seed, overrides=overrides)
    res = ch.characterize(tel)
    assert res.gyro_learned and res.gyro is not None and res.gyro.floor is not None
    f = res.gyro.floor
    truth = noise_from_telemetry(tel)
    assert abs(_z(f.arw_rad_rt_s, truth.arw_rad_rt_s, f.arw_sigma_rad_rt_s)) <= Z_TOL
    assert res.noise.arw_rad_rt_s == f.arw_rad_rt_s
    if scenario == "paper":
        (h,) = res.heads
        for s, e in zip(h.principal_sigma_rad, h.principal_edf, strict=True):
            assert abs(_z(s, truth.star_noise_rad, s / math.sqrt(2 * e))) <= Z_TOL


@pytest.mark.slow
@pytest.mark.parametrize(
    "scn",
    [
        BasiliskScenario(gyro_hz=32, star_hz=4),
        BasiliskScenario(gyro_hz=64, star_noise_arcsec=0.3, gyro_noise_arcsec=0.005),
        BasiliskScenario(gyro_hz=64, star_noise_arcsec=0.3, gyro_noise_arcsec=0.005, jitter_arcsec=0.0),
        BasiliskScenario(gyro_hz=100, star_hz=10, star_noise_arcsec=5.0, gyro_noise_arcsec=0.1, seed=2),
        BasiliskScenario(gyro_hz=200, star_hz=4, seed=3),
    ],
    ids=lambda s: s.label(),
)
def test_basilisk_noise_with_wheel_jitter(scn: BasiliskScenario) -> None:
    """The lead's measurement before the floor: with the 0.5″ wheel tones the Allan N read 5–30× the
    truth; the floor reads the truth within its interval, and the star σ follow."""
    tel = bt.telemetry(scn)
    res = ch.characterize(tel)
    assert res.gyro is not None and res.gyro.floor is not None
    f = res.gyro.floor
    arw = scn.gyro_noise_arcsec * RAD_PER_ARCSEC / math.sqrt(scn.tq_s)
    assert abs(_z(f.arw_rad_rt_s, arw, f.arw_sigma_rad_rt_s)) <= Z_TOL, f.arw_rad_rt_s / arw
    if scn.jitter_arcsec > 0 and scn.gyro_noise_arcsec <= 0.02 and scn.gyro_hz <= 64:
        # The tones outweigh the noise at short τ (the smoother spans 17 increments, a fraction of a
        # tone period up to 64 Hz): the Allan N is off, and the note says so.
        assert res.gyro.combined.fit.arw_rad_rt_s > 2 * arw and res.notes
    (h,) = res.heads
    sigma = scn.star_noise_arcsec * RAD_PER_ARCSEC
    for s, e in zip(h.principal_sigma_rad, h.principal_edf, strict=True):
        assert abs(_z(s, sigma, s / math.sqrt(2 * e))) <= Z_TOL, s / sigma
