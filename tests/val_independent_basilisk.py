"""Validation on telemetry from Basilisk (AVSLab, PyPI ``bsk``), a simulator other than ours: its rigid-body
dynamics, reaction-wheel jitter, IMU delta angles and star-tracker model (tests/independent/).

Two groups: (1) the conversions from Basilisk's conventions to the astrosins contract, checked
geometrically against Basilisk's own truth — an analytic torque-free spin, and the residuals of the
exported gyro and star streams against the truth at the configured noise; (2) what the estimators reach
on that telemetry today when told the true noise, against the optimum for the same pass (the per-axis
Kalman filter / RTS smoother of the same noise and star schedule, solved here in numpy). What does not
hold today (no configuration, rate pairs the SINS refuses, clocks off zero) is measured by
``scripts/independent_telemetry.py`` and listed in docs/independent-validation.md, not tested here.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from astrosins import estimate, io
from astrosins.config import EstimatorConfig, load_config
from independent import basilisk_telemetry as bt
from independent import truth_metrics as tm
from independent.basilisk_scenario import (
    RAD_PER_ARCSEC,
    RAD_PER_DEG,
    ROUTE_RATE_MAX_DEG_S,
    BasiliskScenario,
    head_mount,
    misalignment_dcm,
    quat_conj,
    quat_mul,
    quaternion_to_dcm,
    rotvec_to_quaternion,
)

pytestmark = pytest.mark.slow

#: Torque-free spin about a principal axis, every error source off; non-identity IMU platform
#: (scale error and misalignment), two star heads on tilted mounts, a clock at t0 = 1000.1 s.
SPIN = BasiliskScenario(
    motion="spin",
    duration_s=20.0,
    spin_deg_s=2.0,
    spin_axis=1,
    star_noise_arcsec=0.0,
    gyro_noise_arcsec=0.0,
    rrw_arcsec_s_rt_s=0.0,
    bias_arcsec_s=(0.0, 0.0, 0.0),
    scale_error=3e-4,
    misalignment_arcsec=(20.0, -30.0, 15.0),
    heads=2,
    clock_offset_s=1000.1,
    jitter_arcsec=0.0,
)
#: The agile pass with every error of eq. (1) and of the heads switched on (a bias walk 100× the default
#: so it is measurable in 120 s), for the residual checks.
NOISY = BasiliskScenario(
    duration_s=120.0,
    seed=7,
    scale_error=3e-4,
    misalignment_arcsec=(20.0, -30.0, 15.0),
    heads=2,
    star_boresight_factor=4.0,
    rrw_arcsec_s_rt_s=0.01,
    clock_offset_s=1000.1,
)
#: The estimator checks: the default agile pass (64/4 Hz, 2″ tracker, 0.02″ gyro, 0.5″ jitter) on five
#: seeds, and the other rate pairs of real systems on one seed each.
BOUND_SEEDS = (1, 2, 3, 4, 5)
RATE_PAIRS = ((32.0, 4.0, 5), (50.0, 5.0, 6), (100.0, 10.0, 7), (200.0, 4.0, 8))

#: Spin: truth against the analytic rotation [arcsec]. RK4 on a constant rate is exact up to float
#: rounding of σ (≈1e-16 rad per step × 2560 steps ≈ 5e-8″); measured 1.3e-9″.
SPIN_ATT_TOL_ARCSEC = 1e-6
#: Spin: increments against (1 − m) S^Δ ω Tq [rad]: the PRV of two RK4 states, float rounding (measured 6e-16).
SPIN_INCR_TOL_RAD = 1e-13
#: A residual mean is within this many standard errors of zero, an RMS within this many sampling σ
#: of the configured σ (normal samples: 4σ is a 6e-5 two-sided chance per check).
N_SIGMA = 4.0
#: The estimators against the optimum for the pass: per-axis RMS pooled over the runs, within this
#: factor either way. The pooled RMS's own sampling spread is ≈ 7 % (AR(1) with the filter's gain,
#: 5 passes × ≈ 130 s of routes; asserted ≤ 0.3/4 in each test), so 1.3 is ≥ 4σ; measured 0.99–1.02
#: per axis over 16 seeds for every method (``scripts/independent_telemetry.py --optimum``).
BOUND_RATIO_TOL = 1.3


def _arcsec(x: np.ndarray) -> np.ndarray:
    return x / RAD_PER_ARCSEC


def _true_noise(scn: BasiliskScenario) -> EstimatorConfig:
    from astrosins import _toml as tomllib
    from astrosins.config import noise_from_table

    return EstimatorConfig(noise=noise_from_table(tomllib.loads(bt.noise_toml(scn))["sensors"]))


# ------------------------------------------------------------------------------------ conventions


def test_spin_truth_is_the_analytic_rotation_and_turns_the_right_way() -> None:
    tel = bt.telemetry(SPIN)
    assert tel.truth is not None
    t = tel.truth.t - SPIN.clock_offset_s
    w = SPIN.spin_deg_s * RAD_PER_DEG
    axis = np.zeros((len(t), 3))
    axis[:, SPIN.spin_axis] = w * t
    # Λ(t) = Λ(t0) ∘ exp(ω e t / 2): Basilisk's σ_BN read as the astrosins MRP, increments on the right.
    expected = quat_mul(np.broadcast_to(tel.truth.q[0], (len(t), 4)), rotvec_to_quaternion(axis))
    assert np.max(np.abs(tm.attitude_error_arcsec(expected, tel.truth.q))) < SPIN_ATT_TOL_ARCSEC
    np.testing.assert_allclose(tel.truth.omega, np.broadcast_to(axis[1] / t[1], tel.truth.omega.shape), atol=1e-15)
    # A positive rate about +y turns the body about +y: vect(Λ̃(t0) ∘ Λ(t)) along +y, not −y.
    rel = quat_mul(quat_conj(tel.truth.q[:1]), tel.truth.q[1:])
    assert np.all(rel[:, 1 + SPIN.spin_axis] > 0)
    assert np.max(np.abs(np.delete(rel[:, 1:], SPIN.spin_axis, axis=1))) < 1e-12


def test_spin_increments_are_eq1_of_the_body_rotation() -> None:
    tel = bt.telemetry(SPIN)
    w = np.zeros(3)
    w[SPIN.spin_axis] = SPIN.spin_deg_s * RAD_PER_DEG
    # i = (1 − m) S^Δ ω Tq: Basilisk's dcm_PB = S^Δ (AS → gyro axes), gyroScale = 1 − m.
    expected = (1.0 - SPIN.scale_error) * misalignment_dcm(SPIN) @ w * SPIN.tq_s
    assert np.max(np.abs(tel.gyro.dtheta - expected)) < SPIN_INCR_TOL_RAD
    # The misalignment is visible (≈ 1e-4 of the increment), so its sign is tested, not lost in rounding.
    assert np.max(np.abs(expected - (1.0 - SPIN.scale_error) * w * SPIN.tq_s)) > 1e3 * SPIN_INCR_TOL_RAD


def test_spin_every_head_gives_the_body_attitude() -> None:
    tel = bt.telemetry(SPIN)
    assert tel.truth is not None
    assert set(np.unique(tel.star.head)) == {0, 1}
    i, j = tm.match(tel.star.t, tel.truth.t)
    assert len(i) == len(tel.star)  # every star row on the truth clock
    # Λ_B = Λ_C ∘ μ̃ with qInrtl2Case = β_CN, dcm_CB = C(μ)ᵀ; the mounts are 35° off the body axes.
    assert np.max(np.abs(tm.attitude_error_arcsec(tel.truth.q[j], tel.star.q[i]))) < SPIN_ATT_TOL_ARCSEC
    for h in range(SPIN.heads):
        assert 1.0 - abs(head_mount(h, SPIN.heads)[0]) > 1e-3


def test_time_tags_follow_the_contract() -> None:
    tel = bt.telemetry(NOISY)
    assert tel.truth is not None
    t0, tq, to = NOISY.clock_offset_s, NOISY.tq_s, NOISY.to_s
    n = len(tel.gyro)
    assert n == round(NOISY.duration_s / tq)
    # Gyro row k ends its interval (t − Tq, t]: t = t0 + k Tq, k = 1..N; truth from t0; stars at t0 + k To.
    np.testing.assert_allclose(tel.gyro.t, t0 + tq * np.arange(1, n + 1), rtol=0, atol=1e-9)
    np.testing.assert_allclose(tel.truth.t, t0 + tq * np.arange(0, n + 1), rtol=0, atol=1e-9)
    one_head = tel.star.t[tel.star.head == 0]
    np.testing.assert_allclose(one_head, t0 + to * np.arange(len(one_head)), rtol=0, atol=1e-9)


def test_gyro_increments_match_the_truth_to_the_configured_noise() -> None:
    tel = bt.telemetry(NOISY)
    assert tel.truth is not None
    s = misalignment_dcm(NOISY)
    phi = tm.attitude_error_arcsec(tel.truth.q[:-1], tel.truth.q[1:]) * RAD_PER_ARCSEC  # rotvec(Λ̃(t − Tq) ∘ Λ(t))
    b = np.asarray(tel.meta["bias_truth_rad_s"])
    # Eq. (1) inverted with the true m, Δ, b: Sᵀ i/(1 − m) + b Tq − φ is the increment noise alone.
    resid = tel.gyro.dtheta @ s / (1.0 - NOISY.scale_error) + b * NOISY.tq_s - phi
    sigma = NOISY.gyro_noise_arcsec * RAD_PER_ARCSEC
    n = len(resid)
    assert np.all(np.abs(resid.mean(axis=0)) < N_SIGMA * sigma / math.sqrt(n))
    assert np.all(np.abs(resid.std(axis=0) / sigma - 1.0) < N_SIGMA / math.sqrt(2 * n))


#: |rotation vector − ∫ω dt| per 1/50 s increment [arcsec]: the Bortz non-commutativity term ½∫α×ω dt
#: plus Simpson's error on the 200 Hz truth rate; a fifth of the smallest gyro noise of the study
#: (0.005″ per increment), so exporting Basilisk's rotation vector as the increment costs nothing.
ROTVEC_VS_INTEGRAL_TOL_ARCSEC = 1e-3


def test_rotation_vector_increment_is_the_rate_integral() -> None:
    """Basilisk's DRFramePlatform is the rotation vector of the attitude change; the contract's
    increment is ∫ω dt. On the jittered agile pass they agree far below the gyro noise."""
    scn = BasiliskScenario(gyro_hz=200.0, duration_s=60.0, gyro_noise_arcsec=0.0, rrw_arcsec_s_rt_s=0.0, seed=3)
    tel = bt.telemetry(scn)
    assert tel.truth is not None
    n = 4  # 4 truth steps of 5 ms = one 50 Hz increment; Simpson's weights h/3 (1, 4, 2, 4, 1)
    start = np.arange(0, len(tel.truth.t) - n, n)
    rotvec = tm.attitude_error_arcsec(tel.truth.q[start], tel.truth.q[start + n])
    weights = np.array([1.0, 4.0, 2.0, 4.0, 1.0]) * scn.tq_s / 3.0
    integral = np.stack([weights @ tel.truth.omega[k : k + n + 1] for k in start]) / RAD_PER_ARCSEC
    worst = float(np.max(np.linalg.norm(rotvec - integral, axis=1)))
    print(f"|rotation vector − ∫ω dt| per 1/50 s increment: max {worst:.2g}″")
    assert worst < ROTVEC_VS_INTEGRAL_TOL_ARCSEC


def test_integrated_increments_follow_the_truth() -> None:
    """An independent integrator (Λ_k = Λ_{k−1} ∘ exp(δθ_k/2), the corrected increments as rotation
    vectors) started from the truth every second drifts from it like a random walk of the gyro noise."""
    tel = bt.telemetry(NOISY)
    assert tel.truth is not None
    s = misalignment_dcm(NOISY)
    corrected = tel.gyro.dtheta @ s / (1.0 - NOISY.scale_error) + np.asarray(tel.meta["bias_truth_rad_s"]) * NOISY.tq_s
    steps = round(1.0 / NOISY.tq_s)
    ends = []
    for k0 in range(0, len(corrected) - steps, steps):
        q = tel.truth.q[k0].copy()
        for k in range(k0, k0 + steps):
            q = quat_mul(q[None], rotvec_to_quaternion(corrected[k]))[0]
        ends.append(tm.attitude_error_arcsec(tel.truth.q[k0 + steps][None], q[None])[0])
    ends_arr = np.asarray(ends)
    expected = NOISY.gyro_noise_arcsec * math.sqrt(steps)  # per axis, after `steps` increments
    m = len(ends_arr)
    assert np.all(np.abs(ends_arr.std(axis=0) / expected - 1.0) < N_SIGMA / math.sqrt(2 * m))
    assert np.all(np.abs(ends_arr.mean(axis=0)) < N_SIGMA * expected / math.sqrt(m))


def test_star_noise_is_anisotropic_about_each_heads_boresight() -> None:
    tel = bt.telemetry(NOISY)
    assert tel.truth is not None
    sigma = NOISY.star_noise_arcsec
    for h in range(NOISY.heads):
        rows = tel.star.head == h
        i, j = tm.match(tel.star.t[rows], tel.truth.t)
        e_body = tm.attitude_error_arcsec(tel.truth.q[j], tel.star.q[rows][i])
        e_case = e_body @ quaternion_to_dcm(head_mount(h, NOISY.heads))  # C(μ)ᵀ e_B, the head's axes
        m = len(e_case)
        expected = np.array([sigma, sigma, sigma * NOISY.star_boresight_factor])
        assert np.all(np.abs(e_case.std(axis=0) / expected - 1.0) < N_SIGMA / math.sqrt(2 * m))
        assert np.all(np.abs(e_case.mean(axis=0)) < N_SIGMA * expected / math.sqrt(m))


def test_bias_walk_has_the_configured_density() -> None:
    tel = bt.telemetry(NOISY)
    b = np.asarray(tel.meta["bias_truth_rad_s"])
    steps = np.diff(b, axis=0)
    expected = NOISY.rrw_arcsec_s_rt_s * RAD_PER_ARCSEC * math.sqrt(NOISY.tq_s)
    n = len(steps)
    assert np.all(np.abs(steps.std(axis=0) / expected - 1.0) < N_SIGMA / math.sqrt(2 * n))
    np.testing.assert_allclose(b[0], np.asarray(NOISY.bias_arcsec_s) * RAD_PER_ARCSEC, atol=10 * expected)


def test_motion_keeps_routes_below_the_threshold_and_slews_at_their_peak() -> None:
    scn = replace(BasiliskScenario(), seed=BOUND_SEEDS[0])
    tel = bt.telemetry(scn)
    assert tel.truth is not None
    rate = np.linalg.norm(tel.truth.omega, axis=1) / RAD_PER_DEG
    for seg in tel.segments:
        inside = (tel.truth.t >= seg.t0) & (tel.truth.t < seg.t1)
        if seg.kind == "route":
            assert rate[inside].max() < ROUTE_RATE_MAX_DEG_S
        else:  # the controller tracks the commanded peak within 20 %
            assert 0.8 * scn.slew_deg_s < rate[inside].max() < 1.2 * scn.slew_deg_s


def test_wheel_jitter_is_in_the_1_to_10_hz_band() -> None:
    from scipy.signal import welch

    jit = bt.telemetry(replace(BasiliskScenario(), seed=BOUND_SEEDS[0]))
    calm = bt.telemetry(replace(BasiliskScenario(), seed=BOUND_SEEDS[0], jitter_arcsec=0.0, duration_s=60.0))
    band = {}
    for name, tel in (("jitter", jit), ("calm", calm)):
        assert tel.truth is not None
        route = (tel.truth.t >= 10.0) & (tel.truth.t < 60.0)
        f, p = welch(_arcsec(tel.truth.omega[route]), fs=jit.meta["tq_s"] ** -1, nperseg=512, axis=0)
        p = p.sum(axis=1)
        inside = (f >= 1.0) & (f <= 10.0)
        band[name] = math.sqrt(float(np.sum(p[inside])) * (f[1] - f[0]))
        if name == "jitter":
            above = f > 0.5  # below: the guidance's own rate changes
            assert 1.0 <= f[above][np.argmax(p[above])] <= 10.0
    assert band["jitter"] > 100.0 * band["calm"]


def test_files_pass_the_astrosins_readers_and_tell_the_true_noise(tmp_path) -> None:
    tel = bt.telemetry(NOISY)
    assert tel.truth is not None
    paths = bt.write_files(NOISY, tmp_path)
    g, s, tr = io.read_gyro(paths["gyro"]), io.read_star(paths["star"]), io.read_truth(paths["truth"])
    np.testing.assert_array_equal(g.dtheta, tel.gyro.dtheta)  # %.17g round-trips a double exactly
    # The readers renormalise quaternions (a unit quaternion moves by ≤ 1 ulp).
    np.testing.assert_allclose(s.q, tel.star.q, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(s.head, tel.star.head)
    np.testing.assert_allclose(tr.q, tel.truth.q, rtol=0, atol=1e-15)
    conf = load_config(paths["noise"])
    assert conf.noise.arw_rad_rt_s == pytest.approx(NOISY.gyro_noise_arcsec * RAD_PER_ARCSEC / math.sqrt(NOISY.tq_s))
    assert conf.noise.star_noise_rad == pytest.approx(bt.star_noise_body_rms_rad(NOISY))
    # The heads' own noise in [sensors]: every estimator (the SINS too) is given the same model.
    assert [h for h, _, _ in conf.noise.star_heads] == [0, 1]


# ------------------------------------------------------------------------------------ estimators


def _bound_runs(method: str, scenarios: list[BasiliskScenario]) -> list[tm.RouteErrors]:
    gated = method in ("sins", "mekf-gated")
    runs = []
    for scn in scenarios:
        tel = bt.telemetry(scn)
        est = estimate.run(method, tel.gyro, tel.star, config=_true_noise(scn))
        runs.append(tm.route_errors(est, tel, gated=gated, smooth=method == "smoother"))
    return runs


def _check_pooled(runs: list[tm.RouteErrors], scenarios: list[BasiliskScenario]) -> np.ndarray:
    """The pooled per-axis ratio to the optimum, after checking that the tolerance is ≥ 4 sampling σ."""
    gains = [
        tm.steady_state_gain(
            scn.star_noise_arcsec * RAD_PER_ARCSEC,
            scn.gyro_noise_arcsec * RAD_PER_ARCSEC / math.sqrt(scn.tq_s),
            scn.rrw_arcsec_s_rt_s * RAD_PER_ARCSEC,
            scn.to_s,
        )
        for scn in scenarios
    ]
    assert N_SIGMA * tm.pooled_relative_std(runs, gains) <= BOUND_RATIO_TOL - 1.0
    return tm.pooled_ratio(runs)


def _default_passes() -> list[BasiliskScenario]:
    return [replace(BasiliskScenario(), seed=s) for s in BOUND_SEEDS]


def test_optimum_for_the_pass_is_the_analytic_bound_on_routes() -> None:
    """The reference the estimators meet below is DESIGN.md §7's √(σ_v σ_st √To) on these routes."""
    scn = _default_passes()[0]
    sigma_v = scn.gyro_noise_arcsec * RAD_PER_ARCSEC / math.sqrt(scn.tq_s)
    approx = tm.approx_bound_rad(scn.star_noise_arcsec * RAD_PER_ARCSEC, sigma_v, scn.to_s) / RAD_PER_ARCSEC
    run = _bound_runs("mekf", [scn])[0]
    # The steady-state formula neglects σ_v√To/σ_st (≈ 0.04 here) and the bias still converging: 5 %.
    assert math.sqrt(np.mean(run.sigma_arcsec**2)) == pytest.approx(approx, rel=0.05)


@pytest.mark.parametrize("method", ["mekf", "smoother", "mekf-gated", "sins"])
def test_told_the_true_noise_each_estimator_meets_the_optimum_on_routes(method: str) -> None:
    """Route rows after 60 s, per axis, pooled over five seeds, against the optimal filter (RTS smoother
    for the smoother; star updates only where |ω| ≤ 0.5 °/s for the SINS and the gated MEKF)."""
    passes = _default_passes()
    ratio = _check_pooled(_bound_runs(method, passes), passes)
    assert np.all(ratio < BOUND_RATIO_TOL), ratio
    assert np.all(ratio > 1.0 / BOUND_RATIO_TOL), ratio  # far below the optimum is a metric bug


#: The SINS against the MEKF on the same data and noise model, routes (both corrected there): the
#: like-for-like goal of the SINS (within 5 % of the standard filter).
SINS_OVER_MEKF_ROUTE_TOL = 1.05


def test_told_anisotropic_heads_the_sins_matches_the_mekf_on_routes() -> None:
    """Three heads 5× noisier about their boresights, the true noise given as a configuration: the
    SINS must use each head's own noise as the MEKF does (with one isotropic σ it was 1.7× worse)."""
    ratios = []
    for seed in (1, 2):
        scn = replace(BasiliskScenario(), heads=3, star_boresight_factor=5.0, seed=seed)
        tel = bt.telemetry(scn)
        conf = _true_noise(scn)
        sins_rms = tm.figures(estimate.run("sins", tel.gyro, tel.star, config=conf), tel).route_rms_arcsec
        mekf_rms = tm.figures(estimate.run("mekf", tel.gyro, tel.star, config=conf), tel).route_rms_arcsec
        ratios.append(sins_rms / mekf_rms)
    assert max(ratios) <= SINS_OVER_MEKF_ROUTE_TOL, ratios


def test_mekf_meets_the_optimum_at_the_other_rate_pairs() -> None:
    passes = [replace(BasiliskScenario(), gyro_hz=g, star_hz=s, seed=seed) for g, s, seed in RATE_PAIRS]
    ratio = _check_pooled(_bound_runs("mekf", passes), passes)
    assert np.all((ratio < BOUND_RATIO_TOL) & (ratio > 1.0 / BOUND_RATIO_TOL)), ratio


def test_smoother_is_below_the_filter_on_the_same_routes() -> None:
    passes = _default_passes()

    def pooled_rms(runs: list[tm.RouteErrors]) -> np.ndarray:
        return np.sqrt(np.mean(np.concatenate([r.err_arcsec**2 for r in runs]), axis=0))

    filt, smooth = pooled_rms(_bound_runs("mekf", passes)), pooled_rms(_bound_runs("smoother", passes))
    assert np.all(smooth < filt), (smooth, filt)


def test_cli_with_the_true_noise_config_gives_the_api_result(tmp_path) -> None:
    """The user's path: Basilisk's files through ``astrosins estimate --config noise.toml``."""
    from typer.testing import CliRunner

    from astrosins.cli import app

    scn = _default_passes()[0]
    paths = bt.write_files(scn, tmp_path)
    out = tmp_path / "est.csv"
    args = ["estimate", "--gyro", str(paths["gyro"]), "--star", str(paths["star"]), "--out", str(out)]
    result = CliRunner().invoke(app, [*args, "--method", "mekf", "--config", str(paths["noise"])])
    assert result.exit_code == 0, result.output
    tel = bt.telemetry(scn)
    cli = tm.figures(io.read_estimate(out), tel)
    api = tm.figures(estimate.run("mekf", tel.gyro, tel.star, config=_true_noise(scn)), tel)
    assert cli.rows == api.rows > 0
    # The estimate file holds the quaternion to the writer's precision: the same figures to 0.1 %.
    assert cli.route_rms_arcsec == pytest.approx(api.route_rms_arcsec, rel=1e-3)
