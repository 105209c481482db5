"""Validation of the calibration weighted by the learned noise (docs/calibration.md) on the simulator:
its reported covariance against its errors over many seeds, what the weighting buys on the agile
scenario against the local robust weights, and its errors against the Cramér–Rao bound of each pass.
Truth: the simulator's m and Δ (``tel.meta``). The 50-seed tables: docs/accuracy-calibration.md
(``scripts/accuracy_calibration.py``)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from astrosins import calibrate as cm
from astrosins.simulate import simulate

SEEDS = 16
# NEES of (m, Δ) with the reported 4×4 covariance, / 4, over SEEDS passes: its 99 % χ² band (4 ×
# SEEDS degrees of freedom) is [0.60, 1.51]; a σ 1.5× too large or too small (NEES × 1/2.25 or
# × 2.25) leaves it, as the negative controls below check on the same runs.
BAND = 0.99
# Over 50 seeds (docs/accuracy-calibration.md) the agile errors with the learned-noise weighting are
# ≈ 0.4× (m) and ≈ 0.5× (Δ) those with the local robust weights; 16 seeds estimate each RMS within
# ≈ ±18 % (1σ), so 0.6 and 0.75 hold with margin and fail if the weighting bought nothing.
MAX_RATIO_M = 0.6
MAX_RATIO_DELTA = 0.75
# The default fit attains the bound of its own model (RMS ≈ 1.0–1.3 × the CRB over 50 seeds on the
# agile scenario, ≈ 0.9 on the paper's, docs/accuracy-calibration.md). Test: the mean squared error
# normalised by the bound's variances, over the seeds and the four parameters, lies between the
# low end of its 99 % χ² band (an error below the bound beyond chance: a wrong bound) and
# EFFICIENCY_MAX² × its high end (an estimator farther than 1.4× from the bound fails).
EFFICIENCY_MAX = 1.4


def _runs(scenario: str | None, seed0: int, config: cm.CalibrationConfig | None = None):
    out = []
    for seed in range(seed0, seed0 + SEEDS):
        tel = simulate(scenario, seed=seed)
        r = cm.calibrate_report(tel.gyro, tel.star, config)["rigid"]
        err = np.r_[r["scale_error"], r["misalignment_rad"]] - np.r_[tel.meta.scale_error, tel.meta.misalignment_rad]
        out.append((err, np.asarray(r["covariance_m_delta"]), r))
    return out


def _nees(runs, scale: float = 1.0) -> float:
    return float(np.mean([e @ np.linalg.solve(scale * c, e) for e, c, _ in runs]) / 4)


@pytest.fixture(scope="module")
def default_runs():
    return {"paper": _runs(None, 1), "agile": _runs("agile", 301)}


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["paper", "agile"])
def test_reported_covariance_is_consistent_with_the_errors(default_runs, scenario):
    runs = default_runs[scenario]
    lo, hi = chi2.ppf([(1 - BAND) / 2, (1 + BAND) / 2], 4 * SEEDS) / (4 * SEEDS)
    nees = _nees(runs)
    assert lo <= nees <= hi, f"{scenario}: NEES/4 = {nees:.2f} outside [{lo:.2f}, {hi:.2f}]"
    assert all(r["sigma_source"] == "noise_model" for _, _, r in runs)
    # The test has power: a covariance 1.5² too large or too small on the same errors fails.
    assert not lo <= _nees(runs, 2.25) <= hi
    assert not lo <= _nees(runs, 1 / 2.25) <= hi


@pytest.mark.slow
def test_learned_noise_weighting_beats_local_weights_on_agile(default_runs):
    local = _runs("agile", 301, cm.CalibrationConfig(weighting="local"))
    rms = lambda runs: np.sqrt(np.mean([e**2 for e, _, _ in runs], axis=0))  # noqa: E731
    d, loc = rms(default_runs["agile"]), rms(local)
    assert d[0] < MAX_RATIO_M * loc[0], f"m: learned {d[0] * 1e6:.2f} ppm vs local {loc[0] * 1e6:.2f} ppm"
    dn, ln = np.linalg.norm(d[1:]), np.linalg.norm(loc[1:])
    assert dn < MAX_RATIO_DELTA * ln, f"Δ: learned {dn:.3e} vs local {ln:.3e} rad"


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["paper", "agile"])
def test_errors_approach_the_cramer_rao_bound_of_the_pass(default_runs, scenario):
    runs = default_runs[scenario]
    z2 = []
    for e, _, r in runs:
        b = cm.crb_sigmas(r)["bias_random_walk"]
        z2.append((e / np.r_[b["scale_error"], b["misalignment_rad"]]) ** 2)
        # The constant-bias bound is the lower one (fewer unknowns).
        c = cm.crb_sigmas(r)["constant_bias"]
        assert np.all(
            np.r_[c["scale_error"], c["misalignment_rad"]]
            <= np.r_[b["scale_error"], b["misalignment_rad"]] * (1 + 1e-5)
        )
    ratio2 = float(np.mean(z2))
    lo, hi = chi2.ppf([(1 - BAND) / 2, (1 + BAND) / 2], 4 * SEEDS) / (4 * SEEDS)
    assert lo <= ratio2 <= EFFICIENCY_MAX**2 * hi, f"{scenario}: mean (error / CRB σ)² = {ratio2:.2f}"
