"""Scenario-level validation of the MEKF and the smoother on the simulator (astrosins.simulate):
a constant-rate route scenario (TOML with one custom `strip` segment) for consistency (NEES, NIS in
their 95 % chi-square bands, scipy.stats.chi2) and the attitude RMS against Farrenkopf's bound; the
paper's scenario for the smoother's gain and the per-head noise model."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.stats import chi2

from astrosins import attitude as att
from astrosins import baselines as bl
from astrosins import metrics
from astrosins.config import calibration_from_telemetry, noise_from_telemetry
from astrosins.simulate import scenario_text, simulate
from astrosins.units import RAD_PER_ARCSEC

RUNS = 20
STEADY_FROM_S = 20.0
# The brief: MEKF attitude RMS within 10 % of the analytic bound.
BOUND_REL_TOL = 0.10
# Share of instants whose run-averaged NEES/NIS lies in the 95 % band (95 % expected).
IN_BAND_MIN = 0.88


def constant_rate_scenario(rate_deg_s: tuple[float, float, float], gyro_noise_arcsec: float) -> str:
    """The paper's scenario with its five segments replaced by one 240 s constant-rate strip."""
    text = scenario_text("paper")
    head, rest = text.split("[[segment]]", 1)
    tail = rest[rest.index("[gyro]") :]
    seg = (
        '[[segment]]\nname = "M1"\nmotion = "strip"\nt0_s = 0.0\nt1_s = 240.0\n'
        f"rate_deg_s = [{rate_deg_s[0]}, {rate_deg_s[1]}, {rate_deg_s[2]}]\n\n"
    )
    tail = re.sub(
        r"noise_arcsec_per_increment = [0-9.eE+-]+", f"noise_arcsec_per_increment = {gyro_noise_arcsec}", tail
    )
    return head + seg + tail


@pytest.mark.slow
@pytest.mark.parametrize(
    ("rate", "gyro_noise"), [((0.02, 0.35, 0.05), 0.02), ((0.3, -0.2, 0.1), 0.013)], ids=["design-0.02", "paper-0.013"]
)
def test_mekf_on_the_simulator_is_consistent_and_meets_the_bound(rate: tuple, gyro_noise: float) -> None:
    text = constant_rate_scenario(rate, gyro_noise)
    n6, n3, nis, e_post = [], [], [], []
    noise = None
    for k in range(RUNS):
        tel = simulate(text, seed=4000 + 7 * k)
        assert tel.truth is not None and len(tel.segments) == 1
        noise = noise_from_telemetry(tel)
        res = bl.run_mekf_detailed(tel.gyro, tel.star, noise=noise, calibration=calibration_from_telemetry(tel))
        est = res.estimate
        ie, it = metrics.match_times(est.t, tel.truth.t)
        assert len(ie) == len(est)
        post = np.isin(np.round(est.t / 0.03125), np.round(tel.star.t / 0.03125)) & (est.t >= STEADY_FROM_S)
        dth = att.attitude_error(est.q, tel.truth.q[it])
        b_true = np.asarray(tel.meta.bias_truth_rad_s)
        x = np.hstack([dth, b_true[: len(est)] - est.bias])[post]
        p = res.cov[post]
        n6.append(np.einsum("ni,ni->n", x, np.linalg.solve(p, x[..., None])[..., 0]))
        n3.append(np.einsum("ni,ni->n", x[:, :3], np.linalg.solve(p[:, :3, :3], x[:, :3, None])[..., 0]))
        nis.append(res.nis[(res.outcome == "accepted") & (tel.star.t >= STEADY_FROM_S)])
        e_post.append(dth[post])
    assert noise is not None
    m = min(len(v) for v in nis)
    for label, series, dof in (
        ("NEES6", np.mean(n6, axis=0), 6),
        ("NEES3", np.mean(n3, axis=0), 3),
        ("NIS", np.mean([v[:m] for v in nis], axis=0), 3),
    ):
        lo, hi = chi2.ppf(0.025, dof * RUNS) / RUNS, chi2.ppf(0.975, dof * RUNS) / RUNS
        frac = float(np.mean((series >= lo) & (series <= hi)))
        assert frac >= IN_BAND_MIN, f"{label}: {frac:.3f} of the instants in the 95 % band"
    bound = bl.bound_for(noise, 0.25)["attitude_post_rad"]
    rms = float(np.sqrt(np.mean(np.concatenate(e_post) ** 2)))
    assert rms == pytest.approx(bound, rel=BOUND_REL_TOL), (
        f"{rms / RAD_PER_ARCSEC:.4f}″ vs {bound / RAD_PER_ARCSEC:.4f}″"
    )


def test_smoother_and_per_head_noise_on_the_paper_scenario() -> None:
    for seed in (1, 2):
        tel = simulate(None, seed=seed)
        noise = noise_from_telemetry(tel)
        cal = calibration_from_telemetry(tel)
        fwd = bl.run_mekf(tel.gyro, tel.star, noise=noise, calibration=cal)
        sm = bl.run_smoother(tel.gyro, tel.star, noise=noise, calibration=cal)
        s_f, s_s = metrics.summary(fwd, tel), metrics.summary(sm, tel)
        assert s_s["att_rms_route_arcsec"] < 0.85 * s_f["att_rms_route_arcsec"]
        assert s_s["att_rms_maneuver_arcsec"] < 0.85 * s_f["att_rms_maneuver_arcsec"]
        # With the calibration applied the bias is restored well inside 60 s and followed to ≈1 %.
        assert s_f["bias_settle_5pct_s"] < 60.0 and s_f["bias_rms_rel_pct"] < 3.0
        # One head alone (2.8″ about its boresight, 0.47″ across): consistent with its own R_body,
        # inconsistent with the isotropic 0.33″ of the fused AS.
        one = tel.star_heads[0]
        heads = bl.heads_from_meta(tel.meta)
        res = bl.run_mekf_detailed(tel.gyro, one, bl.MekfConfig(heads=heads), noise=noise, calibration=cal)
        used = res.nis[res.outcome == "accepted"]
        assert np.mean(used) == pytest.approx(3.0, rel=0.1)
        iso = bl.run_mekf_detailed(tel.gyro, one, noise=noise, calibration=cal)
        assert np.nanmean(iso.nis) > 10.0
        # All heads' streams merged, each sample with its own R_body: as good as the fused AS.
        merged = bl.run_mekf_detailed(
            tel.gyro, bl.merge_heads(tel.star_heads), bl.MekfConfig(heads=heads), noise=noise, calibration=cal
        )
        assert np.mean(merged.nis[merged.outcome == "accepted"]) == pytest.approx(3.0, rel=0.1)
        s_m = metrics.summary(merged.estimate, tel)
        assert s_m["att_rms_route_arcsec"] == pytest.approx(s_f["att_rms_route_arcsec"], rel=0.15)
