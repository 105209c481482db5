"""The SINS Python front: SG coefficients against scipy, configuration from TOML, run_sins on
analytic motion (constant rate and pure inertial mode), input errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import savgol_coeffs

from astrosins import attitude as att
from astrosins.sins import SinsConfig, run_sins, run_sins_with_counters
from astrosins.sins import savgol_coeffs as core_coeffs
from astrosins.telemetry import GyroData, SensorNoise, StarData
from astrosins.units import RAD_PER_ARCSEC, RAD_PER_DEG

# Both compute the same least-squares coefficients in double precision (scipy by lstsq on the raw
# Vandermonde matrix, the core by Gram–Schmidt QR on abscissae scaled to [−1, 1]): agreement to a
# few hundred ulps of O(1) numbers while scipy's Vandermonde is well conditioned.
SAVGOL_TOL = 1e-11
# Window 33 with order 8: scipy's unscaled Vandermonde (entries up to 32^8) loses ~5 digits; its
# coefficients miss exact polynomial reproduction by up to 4e-5, the core's by 1e-14 (checked below).
SAVGOL_TOL_ILL_CONDITIONED = 1e-4
# Exact reproduction of monomials by the core's coefficients: roundoff of a 33-term dot product.
MONOMIAL_TOL = 1e-12


@pytest.mark.parametrize(
    ("window", "order", "tol"),
    [
        (5, 2, SAVGOL_TOL),
        (9, 3, SAVGOL_TOL),
        (13, 3, SAVGOL_TOL),
        (17, 4, SAVGOL_TOL),
        (7, 0, SAVGOL_TOL),
        (21, 5, SAVGOL_TOL),
        (33, 8, SAVGOL_TOL_ILL_CONDITIONED),
    ],
)
def test_savgol_matches_scipy_for_every_position_and_derivative(window: int, order: int, tol: float) -> None:
    for deriv in range(min(order, 2) + 1):
        for pos in range(window):
            ref = savgol_coeffs(window, order, deriv=deriv, pos=pos, use="dot")
            got = core_coeffs(window, order, deriv, pos)
            np.testing.assert_allclose(got, ref, atol=tol * max(1.0, float(np.abs(ref).max())))
            # The core's coefficients differentiate every monomial (j − pos)^m, m ≤ order, exactly.
            x = np.arange(window) - pos
            for m in range(order + 1):
                want = math.factorial(deriv) if m == deriv else 0.0
                scale = float(np.abs(x).max()) ** m
                assert abs(got @ (x.astype(float) ** m) - want) <= MONOMIAL_TOL * max(1.0, scale)
    # Default position is the centre; scipy's "conv" order is the reverse of "dot".
    np.testing.assert_allclose(
        core_coeffs(window, order)[::-1], savgol_coeffs(window, order, use="conv"), atol=SAVGOL_TOL
    )


def test_savgol_refuses_bad_arguments() -> None:
    with pytest.raises(ValueError, match="window=4"):
        core_coeffs(4, 2)
    with pytest.raises(ValueError, match="order=5"):
        core_coeffs(5, 5)


def _constant_rate(n: int, tq: float, w: np.ndarray) -> GyroData:
    t = np.arange(1, n + 1) * tq
    return GyroData(t, np.tile(w * tq, (n, 1)))


def test_pure_inertial_constant_rate_is_exact_on_the_tp_grid() -> None:
    tq, w = 1 / 32, np.array([1e-3, -2e-3, 5e-4])
    gyro = _constant_rate(640, tq, w)
    q0 = att.from_rotvec(np.array([0.1, 0.2, -0.3]))
    est = run_sins(gyro, None, SinsConfig(tp_s=0.125), initial_quaternion=q0)
    assert est.method == "sins"
    np.testing.assert_allclose(est.t, np.arange(len(est.t)) * 0.125, atol=1e-12)
    assert est.t[-1] == pytest.approx(20.0)
    truth = att.multiply(np.tile(q0, (len(est.t), 1)), att.from_rotvec(np.outer(est.t, w)))
    err = att.attitude_error(truth, est.q)
    # Constant rate: every stage is exact; roundoff over 640 steps.
    assert np.abs(err).max() < 1e-12
    np.testing.assert_allclose(est.omega, np.tile(w, (len(est.t), 1)), atol=1e-13)
    assert est.sigma is not None and est.sigma.shape == (len(est.t), 3)


def test_attitude_and_bias_from_star_data_with_noise() -> None:
    rng = np.random.default_rng(7)
    tq, n = 1 / 32, 32 * 60
    arcsec = RAD_PER_ARCSEC
    w = np.array([0.2, -0.1, 0.15]) * RAD_PER_DEG  # 0.27 °/s
    b = np.array([1.0, -0.8, 0.3]) * arcsec
    t = np.arange(1, n + 1) * tq
    d = np.tile((w - b) * tq, (n, 1)) + rng.normal(0, 0.013 * arcsec, (n, 3))
    ts = np.arange(0, 60.0 + 1e-9, 0.25)
    q0 = att.from_rotvec(np.array([0.5, -0.2, 0.1]))
    qt = att.multiply(np.tile(q0, (len(ts), 1)), att.from_rotvec(np.outer(ts, w)))
    qm = att.multiply(qt, att.from_rotvec(rng.normal(0, 0.33 * arcsec, (len(ts), 3))))
    est, counters = run_sins_with_counters(GyroData(t, d), StarData.from_arrays(ts, qm))
    assert counters["corrections"] > 200 and counters["outliers"] == 0
    # From the first AS sample on, estimates on the To grid.
    assert est.t[0] == pytest.approx(0.0)
    late = est.t >= 30.0
    bias_err = np.linalg.norm(est.bias[late] - b, axis=1) / np.linalg.norm(b)
    # Bias within 5 % after 30 s (the project's goal; the paper: 60 s) on this seed and the next test's other ones.
    assert bias_err.max() < 0.05
    truth = att.multiply(np.tile(q0, (len(est.t), 1)), att.from_rotvec(np.outer(est.t, w)))
    e_att = np.linalg.norm(att.attitude_error(truth, est.q), axis=1) / arcsec
    # Attitude RMS after the transient near the analytic bound √3·√(σ_v σ_st √To) ≈ 0.19″ (×1.5).
    assert np.sqrt(np.mean(e_att[late] ** 2)) < 1.5 * 0.19


def test_inputs_are_checked() -> None:
    gyro = _constant_rate(64, 1 / 32, np.zeros(3))
    with pytest.raises(ValueError, match="initial_quaternion"):
        run_sins(gyro, None)
    with pytest.raises(ValueError, match="multiple of 4"):
        run_sins(gyro, None, SinsConfig(to_s=0.2, integration="pasted_cubic"), initial_quaternion=[1, 0, 0, 0])
    with pytest.raises(ValueError, match="longer than Tq"):
        run_sins(gyro, None, SinsConfig(to_s=0.01), initial_quaternion=[1, 0, 0, 0])
    with pytest.raises(ValueError, match="gains"):
        run_sins(gyro, None, SinsConfig(gains="fast"), initial_quaternion=[1, 0, 0, 0])
    with pytest.raises(ValueError, match="4 numbers"):
        run_sins(gyro, None, initial_quaternion=[1, 0, 0])


def test_config_from_toml_file_and_dict(tmp_path: Path) -> None:
    p = tmp_path / "est.toml"
    p.write_text('[sins]\nsg_window = 13\ngains = "constant"\ng1 = 0.2\ninitial_bias_arcsec_s = [1, 2, 3]\n')
    cfg = SinsConfig.from_toml(p)
    assert cfg.sg_window == 13 and cfg.gains == "constant" and cfg.g1 == 0.2
    assert cfg.initial_bias_arcsec_s == (1.0, 2.0, 3.0)
    assert SinsConfig.from_toml({"sins": {"to_s": 0.5}}).to_s == 0.5
    with pytest.raises(ValueError, match="'sg_windw'"):
        SinsConfig.from_toml({"sg_windw": 9})


def test_noise_model_changes_the_gains_not_the_pure_inertial_solution() -> None:
    gyro = _constant_rate(128, 1 / 32, np.array([1e-3, 0, 0]))
    a = run_sins(gyro, None, initial_quaternion=[1, 0, 0, 0])
    b = run_sins(gyro, None, noise=SensorNoise(1e-6, 1e-9, 1e-5), initial_quaternion=[1, 0, 0, 0])
    np.testing.assert_array_equal(a.q, b.q)


def test_cli_estimate_sins_pure_inertial_and_with_star(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from astrosins import io
    from astrosins.cli import app

    tq, w = 1 / 32, np.array([2e-3, -1e-3, 5e-4])
    gyro = _constant_rate(320, tq, w)
    io.write_gyro(tmp_path / "gyro.csv", gyro)
    q0 = att.from_rotvec(np.array([0.3, 0.1, -0.2]))
    runner = CliRunner()
    args = ["estimate", "--gyro", str(tmp_path / "gyro.csv"), "--out", str(tmp_path / "est.csv")]
    r = runner.invoke(app, [*args, "--method", "sins", "--initial-quaternion", ",".join(f"{x:.17g}" for x in q0)])
    assert r.exit_code == 0, r.output
    est = io.read_estimate(tmp_path / "est.csv")
    truth = att.multiply(np.tile(q0, (len(est.t), 1)), att.from_rotvec(np.outer(est.t, w)))
    # CSV round trip of 17 significant digits plus the exact constant-rate integration.
    assert np.abs(att.attitude_error(truth, est.q)).max() < 1e-12
    # With a star file and no initial quaternion: the attitude from the first AS sample.
    ts = np.arange(0.0, 10.0 + 1e-9, 0.25)
    qs = att.multiply(np.tile(q0, (len(ts), 1)), att.from_rotvec(np.outer(ts, w)))
    io.write_star(tmp_path / "star.csv", StarData.from_arrays(ts, qs))
    r = runner.invoke(app, [*args, "--star", str(tmp_path / "star.csv")])
    assert r.exit_code == 0, r.output
    est = io.read_estimate(tmp_path / "est.csv")
    assert est.t[0] == pytest.approx(0.0) and len(est.t) == 41
    truth = att.multiply(np.tile(q0, (len(est.t), 1)), att.from_rotvec(np.outer(est.t, w)))
    assert np.abs(att.attitude_error(truth, est.q)).max() < 1e-9


def test_default_window_is_about_half_a_second_and_realtime_mode_runs() -> None:
    from astrosins.sins import default_sg_window

    assert (default_sg_window(1 / 32), default_sg_window(1 / 64), default_sg_window(1 / 8)) == (17, 33, 5)
    tq, w = 1 / 64, np.array([1e-3, 0.0, 0.0])
    gyro = _constant_rate(640, tq, w)
    est = run_sins(gyro, None, SinsConfig(mode="realtime"), initial_quaternion=[1, 0, 0, 0])
    truth = att.from_rotvec(np.outer(est.t, w))
    assert np.abs(att.attitude_error(truth, est.q)).max() < 1e-12


#: Attitude error [rad] of exact (noise-free) AS samples off the gyro clock at a constant body rate:
#: the carry to the next node integrates the same constant rate, exact to roundoff (≈ 1e-15 rad per
#: step over 320 steps).
OFF_CLOCK_EXACT_TOL_RAD = 1e-12


@pytest.mark.parametrize("offset_s", [0.1, 0.013, 0.2 - 1 / 64])
def test_star_samples_off_the_gyro_clock_are_used_where_they_fall(offset_s: float) -> None:
    """AS samples at any instant (here 5 Hz, off the 32 Hz gyro nodes by a fraction of Tq) correct the
    attitude exactly when they are exact: the truth of a constant-rate spin, q(t) = q0 ∘ exp(ω t)."""
    tq, w = 1 / 32, np.array([2e-3, -1e-3, 5e-4])
    gyro = _constant_rate(320, tq, w)
    q0 = att.from_rotvec(np.array([0.3, -0.1, 0.2]))
    ts = np.arange(offset_s, 9.9, 0.2)
    q = att.multiply(np.tile(q0, (len(ts), 1)), att.from_rotvec(np.outer(ts, w)))
    est, counters = run_sins_with_counters(gyro, StarData.from_arrays(ts, q), SinsConfig(to_s=0.2, tp_s=0.1875))
    assert counters["corrections"] + counters["resets"] == len(ts)
    assert counters["stars_off_grid"] == 0 and counters["outliers"] == 0
    truth = att.multiply(np.tile(q0, (len(est.t), 1)), att.from_rotvec(np.outer(est.t, w)))
    err = np.linalg.norm(att.attitude_error(truth, est.q), axis=1)
    assert float(np.max(err)) < OFF_CLOCK_EXACT_TOL_RAD


#: Route attitude RMS ratio of the SINS on agile's heads interleaved (each with its own anisotropic
#: noise, the true head model) to the SINS on the combined stream: the heads' own noise must not make
#: it worse (it is the better-informed estimate) — at most the 2 % sampling spread of one pass.
HEADS_RATIO_MAX = 1.02


def test_interleaved_heads_with_their_own_noise() -> None:
    from dataclasses import replace

    from astrosins import metrics, simulate
    from astrosins.baselines import heads_from_meta, merge_heads
    from astrosins.config import calibration_from_telemetry, noise_from_telemetry

    tel = simulate.simulate("agile", seed=2)
    noise, cal = noise_from_telemetry(tel), calibration_from_telemetry(tel)
    heads = heads_from_meta(tel.meta)
    table = tuple((i, tuple(h.q_bh), tuple(h.noise_arcsec)) for i, h in heads.items())
    interleaved = merge_heads(tel.star_heads)
    assert len(np.unique(interleaved.head)) == len(heads) >= 2
    combined = metrics.summary(run_sins(tel.gyro, tel.star, noise=noise, calibration=cal), tel)
    est, counters = run_sins_with_counters(
        tel.gyro,
        interleaved,
        noise=replace(noise, star_heads=table),
        calibration=cal,  # type: ignore[arg-type]
    )
    per_head = metrics.summary(est, tel)
    assert counters["corrections"] > 1.5 * len(tel.star)  # both heads' samples used
    assert per_head["att_rms_route_arcsec"] <= HEADS_RATIO_MAX * combined["att_rms_route_arcsec"]
