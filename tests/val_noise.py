"""Noise learned from simulated telemetry against the simulator's truth (no truth given to the
learner): ARW within its own 99 % batch-means interval on both scenarios and at noise levels other
than theirs; the paper's combined star σ within 3 standard errors of its χ² EDF. The full table,
with the estimators run on the learned noise, is scripts/noise_validation.py (docs/telemetry.md)."""

from __future__ import annotations

import math

import pytest
import scipy.stats

from astrosins import characterize as ch
from astrosins import simulate
from astrosins.config import noise_from_telemetry

T99 = float(scipy.stats.t.ppf(0.995, ch.BATCHES - 1))
Z_STAR = 3.0  # 99.7 %


@pytest.mark.slow
@pytest.mark.parametrize(
    ("scenario", "overrides"),
    [
        ("paper", {}),
        ("paper", {"gyro.noise_arcsec_per_increment": 0.1}),
        ("agile", {}),
        ("agile", {"gyro.arw_arcsec_rt_s": 0.005 / math.sqrt(1 / 64)}),
    ],
)
@pytest.mark.parametrize("seed", [11, 12])
def test_learned_arw_and_star_noise_match_the_truth(scenario: str, overrides: dict[str, float], seed: int) -> None:
    tel = simulate.simulate(scenario, seed=seed, overrides=overrides)
    res = ch.characterize(tel)
    assert res.gyro_learned
    f = res.gyro.combined.fit  # type: ignore[union-attr]
    truth = noise_from_telemetry(tel)
    assert abs(f.arw_rad_rt_s - truth.arw_rad_rt_s) <= T99 * f.sigma[1]
    if scenario == "paper":
        (h,) = res.heads
        for s, e in zip(h.principal_sigma_rad, h.principal_edf, strict=True):
            assert abs(s - truth.star_noise_rad) <= Z_STAR * s / math.sqrt(2 * e)
