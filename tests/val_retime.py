"""Star time tags off the gyro clock (tracker exposure instants): after retiming onto the gyro clock
(``astrosins.estimate.retime_star``, applied by ``estimate.run``) every estimator's route attitude
RMS matches the on-clock run on the paper's scenario, for several seeds and offsets.

The shifted stream is built from the simulated one: each measured quaternion is rotated by the true
body rotation from its instant t to t + δ, q_m(t + δ) = q_m(t) ∘ (Λ̃_true(t) ∘ Λ_true(t + δ)), so the
noise realisation is the same and only the time tags move."""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from astrosins import attitude as att
from astrosins import baselines, estimate, io, metrics, simulate
from astrosins.cli import app
from astrosins.config import EstimatorConfig, calibration_from_telemetry, noise_from_telemetry
from astrosins.telemetry import StarData, Telemetry
from astrosins.units import RAD_PER_ARCSEC

SEEDS = (4, 17, 29)
#: Star-time offsets [s]: within Tq/2 (3 ms), about Tq/3 (10 ms, Tq = 31.25 ms), and negative (−12 ms).
OFFSETS_S = (0.003, 0.010, -0.012)
METHODS = ("mekf", "mekf-gated", "smoother", "sins")
#: |RMS(shifted) − RMS(on clock)| on routes [arcsec]. The retime error itself is ≪ 0.01″ on routes
#: (O(ω̇·Tq²), ut_retime.rs); the rest is the changed set of AS samples (a −12 ms shift drops the
#: first one, the estimators start a step later) — measured ≤ 0.0073″ on seeds 1–4, 17, 29 (docs/retime.md).
RMS_TOL_ARCSEC = 0.03
#: The MEKF runner's first-order fallback carry (no retiming), |RMS − on clock| on routes [arcsec]:
#: measured up to 0.03″ (carries of up to 28 ms with ω̂); 20″ before its first sample was carried.
UNRETIMED_TOL_ARCSEC = 0.1

#: Retime error on routes [arcsec]: the uncorrected true bias (≈ 1.3″/s) over 10 ms and the gyro noise:
#: measured RMS 0.015″, max 0.031″ (seeds 4, 17, 29; +3, +10, −12 ms); RMS below a tenth of the 0.33″
#: AS noise, max below a sixth of it.
ROUTE_RETIME_RMS_TOL_ARCSEC = 0.033
ROUTE_RETIME_MAX_TOL_ARCSEC = 0.055
#: On maneuvers the linear rate inside the increment leaves the same bias term: measured max 0.035″.
#: (A constant-rate fraction erred by ½|ω̇|·δ·(Tq − δ) = 0.33″ there.) A sixth of the AS noise.
MANEUVER_RETIME_TOL_ARCSEC = 0.055


@cache
def _pass(seed: int) -> tuple[Telemetry, EstimatorConfig]:
    tel = simulate.simulate(None, seed=seed)
    return tel, EstimatorConfig(noise=noise_from_telemetry(tel))


@cache
def shifted_star(seed: int, offset_s: float) -> StarData:
    tel, _ = _pass(seed)
    ts = tel.star.t + offset_s
    keep = (ts >= 0.0) & (ts <= tel.gyro.t[-1])
    q_t = simulate.truth_at(None, tel.star.t[keep], seed=seed).q
    q_shift = simulate.truth_at(None, ts[keep], seed=seed).q
    q = att.multiply(tel.star.q[keep], att.multiply(att.conjugate(q_t), q_shift))
    return StarData(ts[keep], q, tel.star.valid[keep], tel.star.head[keep])


def _route_rms(method: str, seed: int, star: StarData) -> tuple[float, int]:
    tel, conf = _pass(seed)
    info: dict[str, Any] = {}
    est = estimate.run(method, tel.gyro, star, config=conf, calibration=calibration_from_telemetry(tel), info=info)
    return metrics.summary(est, tel)["att_rms_route_arcsec"], int(info["retimed"])


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("method", METHODS)
def test_shifted_star_times_match_on_clock_run(method: str, seed: int) -> None:
    tel, _ = _pass(seed)
    on_clock, n0 = _route_rms(method, seed, tel.star)
    assert n0 == 0, "the simulated star stream is on the gyro clock: nothing to retime"
    for offset in OFFSETS_S:
        star = shifted_star(seed, offset)
        rms, n = _route_rms(method, seed, star)
        # The SINS uses every AS sample where it falls (its own carry to the next gyro node).
        expected = 0 if method == "sins" else int(np.count_nonzero(star.valid))
        assert n == expected, f"{method} δ={offset}: every valid sample is retimed (MEKF) or carried (SINS)"
        assert abs(rms - on_clock) <= RMS_TOL_ARCSEC, f'{method} seed {seed} δ={offset}: {rms:.4f}" vs {on_clock:.4f}"'


def test_unretimed_mekf_runner_fallback_stays_close() -> None:
    """The runner's own fallback (carry to the next gyro time with ω̂, first order) now carries the
    first sample too: within UNRETIMED_TOL_ARCSEC of the on-clock run (measured +0.006…+0.03″; before
    that fix an uncarried first sample left the route RMS at ≈ 20″). Retiming stays the closer one."""
    for seed in SEEDS:
        tel, conf = _pass(seed)
        cal = calibration_from_telemetry(tel)
        on_clock = metrics.summary(baselines.run_mekf(tel.gyro, tel.star, noise=conf.noise, calibration=cal), tel)
        for offset in OFFSETS_S:
            est = baselines.run_mekf(tel.gyro, shifted_star(seed, offset), noise=conf.noise, calibration=cal)
            rms = metrics.summary(est, tel)["att_rms_route_arcsec"]
            assert abs(rms - on_clock["att_rms_route_arcsec"]) < UNRETIMED_TOL_ARCSEC, f"seed {seed} δ={offset}"


def test_retimed_quaternions_match_truth_at_gyro_instants() -> None:
    """Row by row: the retimed quaternion at t_g equals the measured one at t_g (same noise) to the
    retime error, far below the 0.33″ AS noise."""
    seed = SEEDS[1]
    tel, _ = _pass(seed)
    star = shifted_star(seed, 0.010)
    out = estimate.retime_star(tel.gyro, star, calibration_from_telemetry(tel))
    idx = np.searchsorted(tel.star.t, out.t)
    assert np.allclose(tel.star.t[idx], out.t, atol=estimate.ON_CLOCK_TOL_S)
    err = np.linalg.norm(att.attitude_error(tel.star.q[idx], out.q), axis=1) / RAD_PER_ARCSEC
    route = metrics.segment_mask(out.t, tel.segments, "route")
    assert route.sum() > 0.5 * len(out.t)
    assert float(np.sqrt(np.mean(err[route] ** 2))) < ROUTE_RETIME_RMS_TOL_ARCSEC
    assert float(np.max(err[route])) < ROUTE_RETIME_MAX_TOL_ARCSEC
    assert float(np.max(err)) < MANEUVER_RETIME_TOL_ARCSEC


def test_sins_grid_rows_far_off_are_left_alone() -> None:
    """For the SINS only rows within Tq/2 of its To grid are retimed; the others are returned as they are."""
    tel, _ = _pass(SEEDS[0])
    tq, to = tel.meta.tq_s, tel.meta.to_s
    star = shifted_star(SEEDS[0], 0.6 * tq)
    out = estimate.retime_star(tel.gyro, star, None, to_grid_s=to)
    assert np.array_equal(out.t, star.t) and np.array_equal(out.q, star.q)
    assert not estimate.star_on_clock(tel.gyro, star)  # for the MEKF they are off the clock


def test_cli_estimate_with_shifted_star_file(tmp_path: Path) -> None:
    seed = SEEDS[2]
    tel, _ = _pass(seed)
    gyro, star_file, out = tmp_path / "gyro.csv", tmp_path / "shifted.csv", tmp_path / "est.csv"
    io.write_gyro(gyro, tel.gyro)
    io.write_star(star_file, shifted_star(seed, 0.010))
    result = CliRunner().invoke(
        app, ["estimate", "--gyro", str(gyro), "--star", str(star_file), "--method", "mekf", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert "retimed" in result.output
    rms = metrics.summary(io.read_estimate(out), tel)["att_rms_route_arcsec"]
    # The CLI runs with the noise it learns from these files and no calibration: compare with the
    # same run on clock.
    from astrosins.characterize import learned_noise
    from astrosins.config import EstimatorConfig

    conf = EstimatorConfig(noise=learned_noise(tel.gyro, shifted_star(seed, 0.010)))
    on_clock = metrics.summary(estimate.run("mekf", tel.gyro, tel.star, config=conf), tel)["att_rms_route_arcsec"]
    assert abs(rms - on_clock) <= RMS_TOL_ARCSEC, f'{rms:.4f}" vs {on_clock:.4f}"'
