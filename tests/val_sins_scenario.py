"""Validation of the SINS estimator on the simulator (DESIGN.md §5/§7): the paper's scenario
and other parameter sets, several seeds each, calibration known.

The project's goals: bias within 5 % of truth by 30 s on every seed (paper: 60 s), bias RMS after 60 s
about 1 % (DESIGN §7 at the default gyro noise), attitude RMS on routes near the analytic
steady-state bound; against the MEKF: bias RMS ≤ 1.1×, routes ≤ 1.2×.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from astrosins import attitude as att
from astrosins import baselines, metrics
from astrosins import simulate as simulate_mod
from astrosins.config import calibration_from_telemetry, noise_from_telemetry
from astrosins.sins import SinsConfig, run_sins
from astrosins.telemetry import EstimateData, Telemetry
from astrosins.units import ARCSEC_PER_RAD

SEEDS = (1, 2, 3, 4, 5)
SETS = {
    "paper": (None, None),
    "other-b": (
        None,
        {
            "gyro.bias_arcsec_s": [-2.0, 0.5, 1.5],
            "gyro.scale_error": -2.0e-3,
            "gyro.misalignment_arcsec": [-40.0, 25.0, 5.0],
        },
    ),
    "agile": ("agile", None),
}
# The project's goal: within 5 % by 30 s on every seed (the paper: 60 s).
SETTLE_GOAL_S = 30.0
# DESIGN §7: ≈1 % is the optimum at 0.013″ per increment with a constant bias; one 180 s pass has
# few independent bias samples, so a single seed may reach ~1.5 %; 2 % fails a real degradation
# (fast constant gains: ≈5 %). The agile scenario's bias random-walks (RRW 0.002″/s/√s; errors are
# taken against the true bias per increment), its ARW is smaller: the same 2 %.
BIAS_RMS_PCT_MAX = {"paper": 2.0, "other-b": 2.0, "agile": 2.0}
# Attitude RMS (norm) on routes vs the steady-state bound Σ_i σ_v σ_st,i √To (DESIGN §7), with the
# AS error σ_st,i per body axis measured on the routes of the pass itself (the agile heads are
# anisotropic and their noise grows with the rate). Transients after every maneuver and outage add
# to this asymptotic figure: 1.5×.
ATT_BOUND_FACTOR = 1.5


def _att_bound_arcsec(tel: Telemetry) -> float:
    """√(Σ_i σ_v σ_st,i √To) [arcsec], σ_st,i the measured AS error per axis on routes."""
    assert tel.truth is not None
    ia, ib = metrics.match_times(tel.star.t, tel.truth.t)
    e = att.attitude_error(tel.truth.q[ib], tel.star.q[ia])
    route = metrics.segment_mask(tel.star.t[ia], tel.segments, "route") & tel.star.valid[ia]
    sig = metrics.rms(e[route])
    arw = noise_from_telemetry(tel).arw_rad_rt_s
    to = float(tel.meta.to_s)
    return math.sqrt(float(np.sum(arw * sig * math.sqrt(to)))) * ARCSEC_PER_RAD


def _run(tel: Telemetry):  # type: ignore[no-untyped-def]
    return run_sins(
        tel.gyro,
        tel.star,
        SinsConfig(tp_s=float(tel.meta.tp_s)),
        noise=noise_from_telemetry(tel),
        calibration=calibration_from_telemetry(tel),
    )


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SETS))
def test_bias_and_attitude_on_five_seeds(name: str) -> None:
    scenario, overrides = SETS[name]
    for seed in SEEDS:
        tel = simulate_mod.simulate(scenario, seed=seed, overrides=overrides)
        est = _run(tel)
        s = metrics.summary(est, tel)
        bound = _att_bound_arcsec(tel)
        msg = f"{name} seed {seed}: {s}"
        assert s["bias_settle_5pct_s"] <= SETTLE_GOAL_S, msg
        assert s["bias_rms_rel_pct"] <= BIAS_RMS_PCT_MAX[name], msg
        assert s["att_rms_route_arcsec"] <= ATT_BOUND_FACTOR * bound, f"{msg}; bound {bound:.3f}″"
        # The SG filter must beat the raw gyro rate noise (σ per increment / Tq, norm of 3 axes).
        tq = float(tel.meta.tq_s)
        raw_rate = math.sqrt(3.0) * float(tel.meta.gyro_noise_rad) / tq * ARCSEC_PER_RAD
        assert s["rate_rms_route_arcsec_s"] < raw_rate, msg


@pytest.mark.slow
def test_against_the_mekf_on_the_same_data() -> None:
    rb, ra = [], []
    for seed in SEEDS:
        tel = simulate_mod.simulate(None, seed=seed)
        s = metrics.summary(_run(tel), tel)
        m = metrics.summary(
            baselines.run_mekf(
                tel.gyro, tel.star, None, noise=noise_from_telemetry(tel), calibration=calibration_from_telemetry(tel)
            ),
            tel,
        )
        rb.append(s["bias_rms_rel_pct"] / m["bias_rms_rel_pct"])
        ra.append(s["att_rms_route_arcsec"] / m["att_rms_route_arcsec"])
    # The project's goals, on the median over seeds (per-seed ratios of two noisy RMS values scatter).
    assert float(np.median(rb)) <= 1.10, rb
    assert float(np.median(ra)) <= 1.20, ra


def _raw_gyro_rates(tel: Telemetry, est: EstimateData, centred: bool) -> EstimateData:
    """The raw gyro's rate at the estimate rows, plus the row's b̂, written here with NumPy: the last
    calibrated increment / Tq (latency 0) or the mean of the two around t (latency Tq)."""
    cal = calibration_from_telemetry(tel)
    s_delta_t = Rotation.from_rotvec(np.asarray(cal.misalignment_rad)).as_matrix()  # S^Δᵀ = C(Λ^Δ)
    inc = tel.gyro.dtheta @ s_delta_t.T / (1.0 - cal.scale_error)
    k = np.searchsorted(tel.gyro.t, est.t - 1e-7)
    w = (inc[k] + inc[np.minimum(k + 1, len(inc) - 1)]) / 2.0 if centred else inc[k]
    return replace(est, omega=w / tel.gyro.tq_s + est.bias)


@pytest.mark.parametrize("scenario", [None, "agile"])
def test_realtime_mode_has_the_smoothed_attitude_and_a_usable_rate(scenario: str | None) -> None:
    """Zero-latency real-time mode: the attitude integrates the same increments (boundaries exactly
    as in the smoothed mode, inside each interval a predictor that integrates every new increment
    exactly), so its attitude accuracy is the smoothed one; its rate is the causal rate filter at the
    row time. Each rate is compared with the raw gyro at the same latency (computed here): the causal
    one with the last increment (latency 0), the zero-phase one with the two increments around t
    (latency Tq, the shortest centred raw rate)."""
    tel = simulate_mod.simulate(scenario, seed=3)
    kw = {"noise": noise_from_telemetry(tel), "calibration": calibration_from_telemetry(tel)}
    tp = float(tel.meta.tp_s)
    est_s = run_sins(tel.gyro, tel.star, SinsConfig(tp_s=tp), **kw)  # type: ignore[arg-type]
    est_r = run_sins(tel.gyro, tel.star, SinsConfig(tp_s=tp, mode="realtime"), **kw)  # type: ignore[arg-type]
    s, r = metrics.summary(est_s, tel), metrics.summary(est_r, tel)
    # Same boundary attitudes; mid-interval estimates from the predictor: within 5 %.
    assert r["att_rms_route_arcsec"] <= 1.05 * s["att_rms_route_arcsec"], (r, s)
    assert r["att_rms_maneuver_arcsec"] <= 1.05 * s["att_rms_maneuver_arcsec"], (r, s)
    raw0 = metrics.summary(_raw_gyro_rates(tel, est_r, centred=False), tel)
    raw1 = metrics.summary(_raw_gyro_rates(tel, est_s, centred=True), tel)
    for kind in ("route", "maneuver"):
        key = f"rate_rms_{kind}_arcsec_s"
        assert r[key] < raw0[key], (kind, r[key], raw0[key])
        assert s[key] < raw1[key], (kind, s[key], raw1[key])
        assert s[key] < r[key], (kind, s[key], r[key])
