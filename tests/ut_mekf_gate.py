"""The MEKF rate gate from Python: configuration (``[mekf] max_update_rate_deg_s``), the
``"mekf-gated"`` estimator (threshold read from the SINS configuration), where samples are skipped
on the paper's scenario (against the simulated true rate), the dispatcher and the comparison."""

from __future__ import annotations

import math

import numpy as np
import pytest

from astrosins import baselines as bl
from astrosins import compare, sins
from astrosins.config import EstimatorConfig, calibration_from_telemetry, noise_from_telemetry
from astrosins.estimate import METHODS, run
from astrosins.simulate import simulate
from astrosins.units import RAD_PER_DEG

# The gate decides on the filter's |ω̂| (calibrated gyro + b̂, ARW ≈ 0.4″/s per 1/32 s sample):
# against the true rate it can differ by ≪ 0.01 °/s; samples within this of the threshold are not judged.
RATE_MARGIN_DEG_S = 0.01


def test_config_key_and_validation() -> None:
    cfg = bl.MekfConfig.from_toml({"max_update_rate_deg_s": 0.5, "star_rate_noise_gain_per_deg_s": 0.3})
    assert cfg.max_update_rate_deg_s == 0.5 and cfg.star_rate_noise_gain_per_deg_s == 0.3
    assert bl.MekfConfig().max_update_rate_deg_s is None  # the standard MEKF stays the default
    assert bl.MekfConfig.from_toml({"star_rate_noise_gain_per_deg_s": 0}).star_rate_noise_gain_per_deg_s == 0.0
    for bad in (0.0, -1.0, "fast"):
        with pytest.raises(ValueError, match="max_update_rate_deg_s"):
            bl.MekfConfig.from_toml({"max_update_rate_deg_s": bad})
    with pytest.raises(ValueError, match="star_rate_noise_gain_per_deg_s"):
        bl.MekfConfig.from_toml({"star_rate_noise_gain_per_deg_s": -0.1})
    with pytest.raises(ValueError, match="star_rate_noise_gain_per_deg_s"):
        bl.MekfConfig(star_rate_noise_gain_per_deg_s=math.inf).validate()


@pytest.mark.parametrize("seed", [11, 12])
def test_samples_are_skipped_exactly_on_fast_motion(seed: int) -> None:
    tel = simulate(None, seed=seed)
    assert tel.truth is not None
    gate = sins.SinsConfig().rate_threshold_deg_s
    res = bl.run_mekf_detailed(
        tel.gyro,
        tel.star,
        bl.MekfConfig(max_update_rate_deg_s=gate),
        noise=noise_from_telemetry(tel),
        calibration=calibration_from_telemetry(tel),
    )
    # True rate at each star sample (the star clock is a subset of the truth/gyro clock).
    it = np.searchsorted(tel.truth.t, tel.star.t - 1e-9)
    rate = np.linalg.norm(tel.truth.omega[np.clip(it, 0, len(tel.truth) - 1)], axis=1) / RAD_PER_DEG
    skipped = res.outcome == "rate_gated"
    clear = np.abs(rate - gate) > RATE_MARGIN_DEG_S
    assert skipped.sum() > 100  # the paper's maneuvers last ≈ 80 s at 4 Hz
    assert np.all(rate[skipped & clear] > gate)
    used = np.isin(res.outcome, ["accepted", "gated", "restarted"])
    assert np.all(rate[used & clear] <= gate)
    # The ungated filter has no such outcome and updates on the maneuvers too.
    plain = bl.run_mekf_detailed(tel.gyro, tel.star, noise=noise_from_telemetry(tel))
    assert not np.any(plain.outcome == "rate_gated")
    assert np.any((plain.outcome == "accepted") & (rate > gate + RATE_MARGIN_DEG_S))


def test_mekf_gated_uses_the_sins_threshold() -> None:
    tel = simulate(None, seed=21)
    noise = noise_from_telemetry(tel)
    assert "mekf-gated" in METHODS
    est = run("mekf-gated", tel.gyro, tel.star, config=EstimatorConfig(noise=noise))
    ref = bl.run_mekf(
        tel.gyro, tel.star, bl.MekfConfig(max_update_rate_deg_s=sins.SinsConfig().rate_threshold_deg_s), noise=noise
    )
    assert est.method == "mekf-gated"
    np.testing.assert_array_equal(est.q, ref.q)
    np.testing.assert_array_equal(est.bias, ref.bias)
    # A different [sins] threshold moves the MEKF's gate with it; an explicit [mekf] value wins.
    conf = EstimatorConfig(noise=noise, sins={"rate_threshold_deg_s": 0.2})
    low = bl.run_mekf(tel.gyro, tel.star, bl.MekfConfig(max_update_rate_deg_s=0.2), noise=noise)
    np.testing.assert_array_equal(run("mekf-gated", tel.gyro, tel.star, config=conf).bias, low.bias)
    conf = EstimatorConfig(noise=noise, sins={"rate_threshold_deg_s": 0.2}, mekf={"max_update_rate_deg_s": 0.5})
    np.testing.assert_array_equal(run("mekf-gated", tel.gyro, tel.star, config=conf).bias, ref.bias)
    # The plain MEKF is untouched by the [sins] table (gated only when [mekf] says so).
    plain = run("mekf", tel.gyro, tel.star, config=EstimatorConfig(noise=noise, sins={"rate_threshold_deg_s": 0.2}))
    assert plain.method == "mekf"
    assert run("mekf", tel.gyro, tel.star, config=conf).method == "mekf-gated"


def test_compare_includes_the_gated_mekf_by_default() -> None:
    tel = simulate(None, seed=31)
    conf = EstimatorConfig(noise=noise_from_telemetry(tel))
    rows = compare.compare(tel, config=conf, calibration=calibration_from_telemetry(tel))
    names = [r["method"] for r in rows]
    assert names == ["sins", "sins-paper", "mekf", "mekf-gated", "smoother", "bound"]
    gated = rows[names.index("mekf-gated")]
    assert gated["bias_rms_rel_pct"] < 5.0 and gated["att_rms_route_arcsec"] < 1.0
