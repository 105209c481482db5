"""Scenario-level effect of the MEKF rate gate (docs/baselines.md §1, "Rate gate"):

- the paper's scenario with the *true* calibration: the gated MEKF and the SINS correct on the same
  samples (|ω̂| ≤ 0.5 °/s), and the SINS's default observer is the MEKF's error-state filter
  (coupled covariance, docs/sins.md): their bias RMS agree by construction, so the test checks that
  the construction holds — the two differ only by the integration and the output rows;
- ``agile`` with a calibration estimated by the uniformly weighted rigid fit (3–5″ misalignment error
  left on some axis; the default fit, weighted by the learned noise, leaves ≈ 1″ and the ungated MEKF
  then absorbs little, docs/accuracy-calibration.md): the ungated MEKF absorbs the residual
  calibration error × maneuver rate into b̂ (DESIGN.md §7); the gated one does not.
"""

from __future__ import annotations

import numpy as np

from astrosins import metrics
from astrosins.calibrate import CalibrationConfig, calibrate
from astrosins.config import EstimatorConfig, calibration_from_telemetry, noise_from_telemetry
from astrosins.estimate import run
from astrosins.simulate import simulate

PAPER_SEEDS = range(8100, 8110)
AGILE_SEEDS = range(8200, 8208)
# SINS/gated-MEKF bias RMS: one filter on the same samples, so the median of 10 seeds is 1 to within
# the integration's share (strapdown vs the MEKF's, ≪ 1 % of the bias error): within 1 %. Per seed the
# project's goal (docs/sins.md): ≤ 1.10.
SAME_FILTER_MEDIAN_TOL = 0.01
PER_SEED_RATIO_MAX = 1.10
# On agile the residual calibration error absorbed by an ungated filter is δΔ × ω̄ ≈ 4″ × 3.5 °/s
# ≈ 0.25 ″/s ≈ 10 % of |b|, against a noise level of ≈ 1 % (the SINS's): the gated filter stays below
# the noise level plus a tenth of that (2 %), and the ungated one's mean is at least twice the gated
# one's (what separates "absorbs" from "does not" whatever the seed mix).
AGILE_GATED_MAX_PCT = 2.0
AGILE_FAR_BELOW_FACTOR = 2.0
# Per seed the gate may cost at most sampling noise: the gated filter drops the maneuver samples, a
# few per cent of the bias information (the maneuvers are short against the routes).
AGILE_PER_SEED_SLACK = 1.15


def _bias_pct(tel, cal, methods):  # type: ignore[no-untyped-def]
    conf = EstimatorConfig(noise=noise_from_telemetry(tel))
    return [
        metrics.summary(run(m, tel.gyro, tel.star, config=conf, calibration=cal), tel)["bias_rms_rel_pct"]
        for m in methods
    ]


def test_gated_mekf_and_sins_have_comparable_bias_on_the_paper_scenario() -> None:
    rows = []
    for seed in PAPER_SEEDS:
        tel = simulate(None, seed=seed)
        rows.append(_bias_pct(tel, calibration_from_telemetry(tel), ("sins", "mekf-gated")))
    r = np.asarray(rows)
    ratios = r[:, 0] / r[:, 1]
    ratio = float(np.median(ratios))
    assert abs(ratio - 1.0) <= SAME_FILTER_MEDIAN_TOL, f"median SINS/gated = {ratio:.4f}"
    assert ratios.max() <= PER_SEED_RATIO_MAX, ratios


def test_gated_mekf_bias_is_far_below_the_ungated_on_agile() -> None:
    rows = []
    for seed in AGILE_SEEDS:
        tel = simulate("agile", seed=seed)
        uniform = calibrate(tel.gyro, tel.star, config=CalibrationConfig(weighting="uniform"))
        rows.append(_bias_pct(tel, uniform, ("mekf", "mekf-gated")))
    r = np.asarray(rows)
    ungated, gated = r[:, 0], r[:, 1]
    assert gated.max() <= AGILE_GATED_MAX_PCT, gated
    assert ungated.mean() >= AGILE_FAR_BELOW_FACTOR * gated.mean(), (ungated, gated)
    assert np.all(gated <= AGILE_PER_SEED_SLACK * ungated), (ungated, gated)
