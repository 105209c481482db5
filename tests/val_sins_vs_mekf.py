"""SINS against the rate-gated MEKF on the same telemetry: after convergence the SINS bias
RMS error must be within 10 % of the MEKF's on every seed. Both use the AS only while |ω̂| ≤ 0.5 °/s,
the true calibration and the simulated noise, so the comparison isolates the filters."""

from __future__ import annotations

import numpy as np
import pytest

from astrosins import estimate, metrics
from astrosins.config import EstimatorConfig, calibration_from_telemetry, noise_from_telemetry
from astrosins.simulate import simulate

SEEDS = range(10)
# The project's goal: SINS bias RMS ≤ 1.10 × the MEKF's on every seed.
MAX_RATIO = 1.10
COUPLED = {"covariance": "coupled"}  # the default
PER_AXIS = {"covariance": "per_axis"}
# With the coupled (6-state) covariance the SINS observer is the MEKF's error-state filter on the To
# grid: measured median ratio 1.000 (50 seeds, per seed 0.993–1.046; paper and the other-b/m/Δ set),
# the residue from the different integration (DP5 of the pasted cubic vs the MEKF's per-increment
# rotation). 2 % allows that residue.
MEDIAN_TOL = 0.02
# The per-axis observer (the option): measured median 0.99 (20 seeds) / 1.03 (50 seeds), per seed
# 0.60–1.78 (it resets the attitude after each maneuver, so its bias error is a different
# realisation from the MEKF's). 10 %: the goal's bound, held by the median though not by every seed.
PER_AXIS_MEDIAN_TOL = 0.10
OTHER = {
    "gyro.bias_arcsec_s": [-2.0, 0.5, 1.5],
    "gyro.scale_error": -2.0e-3,
    "gyro.misalignment_arcsec": [-40.0, 25.0, 5.0],
}


def _ratios(scenario: str | None, overrides: dict | None, sins: dict) -> np.ndarray:
    out = []
    for seed in SEEDS:
        tel = simulate(scenario, seed=seed, overrides=overrides)
        cfg = EstimatorConfig(noise=noise_from_telemetry(tel), sins=sins)
        cal = calibration_from_telemetry(tel)
        rms = [
            metrics.summary(estimate.run(m, tel.gyro, tel.star, config=cfg, calibration=cal), tel)["bias_rms_rel_pct"]
            for m in ("sins", "mekf-gated")
        ]
        out.append(rms[0] / rms[1])
    return np.array(out)


@pytest.mark.parametrize(("scenario", "overrides"), [(None, None), (None, OTHER)], ids=["paper", "other-b-m-delta"])
def test_coupled_sins_bias_rms_matches_the_gated_mekf(scenario: str | None, overrides: dict | None) -> None:
    r = _ratios(scenario, overrides, COUPLED)
    assert abs(float(np.median(r)) - 1.0) <= MEDIAN_TOL, r
    assert float(r.max()) <= MAX_RATIO, r


def test_per_axis_model_median_and_its_seed_spread() -> None:
    """The diagnosis: the per-axis observer resets the attitude after each maneuver and drops the
    bias information of the drift over it; its median matches the MEKF, single seeds do not."""
    r = _ratios(None, None, PER_AXIS)
    assert abs(float(np.median(r)) - 1.0) <= PER_AXIS_MEDIAN_TOL, r
    assert float(r.max()) > MAX_RATIO, r
