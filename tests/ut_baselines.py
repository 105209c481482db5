"""astrosins.baselines: MEKF and smoother runs on analytic passes, the analytic bound, configuration,
the comparison and the CLI paths. Independent truth: constant-rate motion (ut_baselines_support)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from astrosins import attitude as att
from astrosins import baselines as bl
from astrosins import compare, io
from astrosins.cli import app
from astrosins.telemetry import Calibration, SensorNoise, StarData
from astrosins.units import RAD_PER_ARCSEC
from ut_baselines_support import constant_rate_pass, numpy_mekf

# Closed form vs Riccati fixed point (the brief's figure).
BOUND_REL_TOL = 1e-9
# One 120 s pass, errors after 30 s: ≈ 3 × 25 independent stretches → RMS spread ≈ 8 %; 20 %.
SINGLE_PASS_REL_TOL = 0.20
STEADY_FROM_S = 30.0
#: The smoother at Tp against its every-sample run: rounding (and the third order of the error
#: parametrisation, |δθ|³/24, during the start-up), measured 2e-10″.
SMOOTHER_ROUNDING_ARCSEC = 1e-8


def _noise(tel) -> SensorNoise:  # type: ignore[no-untyped-def]
    m = tel.meta
    return SensorNoise(m.gyro_noise_rad / math.sqrt(m.tq_s), 1e-4 * RAD_PER_ARCSEC, m.star_noise_rad)


def _att_rms_per_axis(est, tel, t_from: float = STEADY_FROM_S) -> float:  # type: ignore[no-untyped-def]
    from astrosins import metrics

    err = metrics.errors(est, tel.truth)
    keep = err.t >= t_from
    return float(np.sqrt(np.mean(err.attitude_arcsec[keep] ** 2)))


@pytest.mark.parametrize(
    ("sn", "sv", "su", "dt"),
    [(0.33, 0.02 * 32**0.5, 1e-4, 0.25), (5.0, 1.0, 0.01, 1.0), (1.0, 6.0, 0.1, 0.1)],
)
def test_farrenkopf_matches_riccati(sn: float, sv: float, su: float, dt: float) -> None:
    f = bl.farrenkopf(sn * RAD_PER_ARCSEC, sv * RAD_PER_ARCSEC, su * RAD_PER_ARCSEC, dt)
    r = bl.riccati_steady_state(sn * RAD_PER_ARCSEC, sv * RAD_PER_ARCSEC, su * RAD_PER_ARCSEC, dt)
    for key in ("attitude_post_rad", "attitude_pre_rad", "attitude_mean_rad", "bias_post_rad_s", "bias_pre_rad_s"):
        assert f[key] == pytest.approx(r[key], rel=BOUND_REL_TOL), key
    assert r["iterations"] > 0


def test_farrenkopf_design_figure_and_errors() -> None:
    # DESIGN §7: ≈0.14″ per axis at 0.02″ per increment (exact: 0.131″ after, 0.151″ before an update).
    f = bl.farrenkopf(0.33 * RAD_PER_ARCSEC, 0.02 * 32**0.5 * RAD_PER_ARCSEC, 1e-4 * RAD_PER_ARCSEC, 0.25)
    assert f["attitude_post_rad"] / RAD_PER_ARCSEC == pytest.approx(0.14, rel=0.1)
    with pytest.raises(ValueError, match="sigma_n"):
        bl.farrenkopf(0.0, 1.0, 1.0, 1.0)


def test_mekf_on_a_constant_rate_pass_meets_the_bound() -> None:
    tel = constant_rate_pass(11)
    noise = _noise(tel)
    # Every gyro sample (Tp = Tq): the interval-averaged figures below need gyro-rate rows.
    res = bl.run_mekf_detailed(tel.gyro, tel.star, noise=noise, output_period_s=tel.gyro.tq_s)
    est = res.estimate
    assert est.method == "mekf" and est.sigma is not None
    assert len(est) == len(tel.gyro) and est.q.shape == (len(est), 4)
    bound = bl.bound_for(noise, tel.meta.to_s)
    # Gyro-rate outputs see the interval-averaged variance.
    rms = _att_rms_per_axis(est, tel)
    assert rms == pytest.approx(bound["attitude_mean_rad"] / RAD_PER_ARCSEC, rel=SINGLE_PASS_REL_TOL)
    # Its own σ agrees with the bound too (steady state), and the bias is restored.
    late = est.t >= 60.0
    assert np.sqrt(np.mean(est.sigma[late] ** 2)) == pytest.approx(bound["attitude_mean_rad"], rel=0.05)
    b_err = (est.bias[late] - np.asarray(tel.meta.bias_rad_s)) / RAD_PER_ARCSEC
    assert np.sqrt(np.mean(b_err**2)) < 0.05  # ″/s: σ_b ≈ σ_v/√T ≈ 0.01″/s here
    used = res.nis[res.outcome == "accepted"]
    assert len(used) > 400 and np.mean(used) == pytest.approx(3.0, rel=0.1)
    assert res.outcome[0] == "initialized"


def test_smoother_beats_the_filter() -> None:
    tel = constant_rate_pass(12)
    noise = _noise(tel)
    fwd = bl.run_mekf(tel.gyro, tel.star, noise=noise)
    sm = bl.run_smoother(tel.gyro, tel.star, noise=noise)
    assert sm.method == "smoother"
    assert _att_rms_per_axis(sm, tel) < 0.85 * _att_rms_per_axis(fwd, tel)
    assert sm.sigma is not None and fwd.sigma is not None
    assert np.all(sm.sigma[len(sm) // 2] < fwd.sigma[len(fwd) // 2])


def test_calibration_is_applied() -> None:
    tel = constant_rate_pass(13, scale_error=2e-3, misalignment_arcsec=(30.0, -20.0, 50.0), omega_deg_s=(0.3, 0.3, 0.2))
    noise = _noise(tel)
    cal = Calibration(2e-3, tuple(np.asarray(tel.meta.misalignment_rad)))  # type: ignore[arg-type]
    good = bl.run_mekf(tel.gyro, tel.star, noise=noise, calibration=cal)
    raw = bl.run_mekf(tel.gyro, tel.star, noise=noise)
    b_true = np.asarray(tel.meta.bias_rad_s)
    late = good.t >= 60.0
    # Uncalibrated, b̂ absorbs (m I + [Δ×]) ω ≈ 2e-3 × 1600″/s ≈ 3″/s (DESIGN §7's trap).
    assert np.max(np.abs(good.bias[late] - b_true)) / RAD_PER_ARCSEC < 0.1
    assert np.max(np.abs(raw.bias[late] - b_true)) / RAD_PER_ARCSEC > 1.0


def test_output_period_and_invalid_samples() -> None:
    tel = constant_rate_pass(14, duration_s=30.0)
    q = tel.star.q.copy()
    valid = np.ones(len(q), dtype=bool)
    q[5] = [0.3, 0.3, 0.3, 0.3]  # wrong (but unit) and marked invalid: must be ignored
    valid[5] = False
    q[7] = [2.0, 0.0, 0.0, 0.0]  # not unit: rejected by the core
    star = StarData(tel.star.t, q, valid, tel.star.head)
    res = bl.run_mekf_detailed(tel.gyro, star, noise=_noise(tel), output_period_s=0.125)
    assert res.outcome[5] == "unused" and res.outcome[7] == "bad_quaternion"
    t = res.estimate.t
    assert np.allclose(t / 0.125, np.round(t / 0.125), atol=1e-9) and np.all(np.diff(t) > 0.124)
    assert _att_rms_per_axis(res.estimate, tel, 10.0) < 0.5


def test_per_head_noise_keeps_the_filter_consistent() -> None:
    # A head looking along body x with 5″ about its boresight and 0.3″ across.
    q_bh = att.from_rotvec([0.0, np.pi / 2, 0.0])
    tel = constant_rate_pass(15, head_q_bh=q_bh, head_noise_arcsec=(0.3, 0.3, 5.0))
    noise = _noise(tel)
    heads = {0: bl.HeadNoise(tuple(q_bh), (0.3, 0.3, 5.0))}  # type: ignore[arg-type]
    res = bl.run_mekf_detailed(tel.gyro, tel.star, bl.MekfConfig(heads=heads), noise=noise)
    iso = bl.run_mekf_detailed(tel.gyro, tel.star, noise=noise)
    nis = res.nis[res.outcome == "accepted"]
    assert np.mean(nis) == pytest.approx(3.0, rel=0.12)
    # Isotropic 0.33″ cannot explain 5″ boresight errors: NIS far above 3 and many samples gated.
    assert np.nanmean(iso.nis) > 10.0
    # The boresight (body x) error is larger than across it, and the filter knows it.
    from astrosins import metrics

    e = metrics.errors(res.estimate, tel.truth).attitude_arcsec[res.estimate.t > 30.0]
    assert res.estimate.sigma is not None
    s = res.estimate.sigma[res.estimate.t > 30.0] / RAD_PER_ARCSEC
    assert np.sqrt(np.mean(e[:, 0] ** 2)) > 2.0 * np.sqrt(np.mean(e[:, 1] ** 2))
    assert np.mean(s[:, 0]) > 2.0 * np.mean(s[:, 1])


def test_config_from_toml() -> None:
    cfg = bl.MekfConfig.from_toml(
        {
            "gate_chi2": 11.34,
            "initial_bias_arcsec_s": [1, 2, 3],
            "coning_correction": False,
            "heads": {"1": {"q_bh": [1, 0, 0, 0], "noise_arcsec": [1, 1, 8]}},
        }
    )
    assert cfg.gate_chi2 == 11.34 and cfg.initial_bias_arcsec_s == (1.0, 2.0, 3.0) and not cfg.coning_correction
    assert cfg.heads[1].noise_arcsec == (1.0, 1.0, 8.0)
    assert bl.MekfConfig.from_toml({}) == bl.MekfConfig()
    with pytest.raises(ValueError, match="gate_chi"):
        bl.MekfConfig.from_toml({"gate_chi": 3.0})
    with pytest.raises(ValueError, match="gate_chi2"):
        bl.MekfConfig.from_toml({"gate_chi2": "high"})
    with pytest.raises(ValueError, match="initial_bias_arcsec_s"):
        bl.MekfConfig.from_toml({"initial_bias_arcsec_s": [1, 2]})
    with pytest.raises(ValueError, match="boresight"):
        bl.MekfConfig.from_toml({"heads": {"0": {"boresight": 1}}})
    with pytest.raises(ValueError, match="not a unit"):
        bl.MekfConfig.from_toml({"heads": {"0": {"q_bh": [1, 1, 0, 0]}}})


def test_compare_rows_for_every_available_method() -> None:
    tel = constant_rate_pass(16, duration_s=90.0)
    from astrosins.config import EstimatorConfig

    rows = compare.compare(tel, config=EstimatorConfig(noise=_noise(tel)), methods=["mekf", "smoother"])
    assert [r["method"] for r in rows] == ["mekf", "smoother", "bound"]
    bound = rows.pop()
    # The filter sits at the optimum (its start-up transient inflates the whole-pass RMS a little).
    assert bound["att_rms_route_arcsec"] < rows[0]["att_rms_route_arcsec"] < 1.5 * bound["att_rms_route_arcsec"]
    for r in rows:
        assert 0.0 < r["att_rms_route_arcsec"] < 1.0 and r["ns_per_sample"] > 0
        assert math.isnan(r["att_rms_maneuver_arcsec"])  # no maneuver on this pass
        assert r["bias_rms_rel_pct"] < 5.0
    assert rows[1]["att_rms_route_arcsec"] < rows[0]["att_rms_route_arcsec"]


def test_cli_estimate_and_compare(tmp_path: Path) -> None:
    tel = constant_rate_pass(17, duration_s=40.0)
    g, s, tr = tmp_path / "gyro.csv", tmp_path / "star.csv", tmp_path / "truth.csv"
    io.write_gyro(g, tel.gyro)
    io.write_star(s, tel.star)
    io.write_truth(tr, tel.truth)  # type: ignore[arg-type]
    runner = CliRunner()
    for method in ("mekf", "smoother"):
        out = tmp_path / f"est_{method}.csv"
        r = runner.invoke(app, ["estimate", "--gyro", str(g), "--star", str(s), "--out", str(out), "--method", method])
        assert r.exit_code == 0, r.output
        est = io.read_estimate(out)
        # Rows on multiples of Tp, by default the SINS's (To): DESIGN.md §3.
        to_s = tel.meta.to_s
        assert np.allclose(est.t / to_s, np.round(est.t / to_s), atol=1e-9)
        assert len(est) == round(float(tel.gyro.t[-1]) / to_s)
        assert _att_rms_per_axis(est, tel, 20.0) < 0.5
    r = runner.invoke(app, ["compare", "--gyro", str(g), "--star", str(s), "--truth", str(tr)])
    assert r.exit_code == 0, r.output
    assert "mekf" in r.stdout and "smoother" in r.stdout
    # Bad input: a clear message and exit code 2.
    r = runner.invoke(app, ["compare", "--gyro", str(tmp_path / "missing.csv"), "--star", str(s)])
    assert r.exit_code == 2


def test_core_matches_an_independent_numpy_mekf() -> None:
    # Same equations, written independently with NumPy (ut_baselines_support.numpy_mekf).
    tel = constant_rate_pass(18, duration_s=20.0, omega_deg_s=(2.0, -1.0, 3.0), scale_error=1e-3)
    noise = _noise(tel)
    cal = Calibration(1e-3, (0.0, 0.0, 0.0))
    # The NumPy MEKF integrates with the classical two-sample algorithm: the core's option of that name.
    cfg = bl.MekfConfig(initial_bias_sigma_arcsec_s=10.0, integration="two_sample")
    est = bl.run_mekf(tel.gyro, tel.star, cfg, noise=noise, calibration=cal, output_period_s=tel.gyro.tq_s)
    q_np = numpy_mekf(tel, noise, cal)
    # Both round at ≈1e-16 per step over 640 steps: 1e-9″ leaves a wide margin, far below any effect.
    assert np.max(np.linalg.norm(att.attitude_error(q_np, est.q), axis=1)) / RAD_PER_ARCSEC < 1e-9


def test_cli_compare_on_a_simulated_directory(tmp_path: Path) -> None:
    from astrosins.simulate import simulate, write_telemetry

    tel = simulate(None, seed=3)
    write_telemetry(tel, tmp_path / "tel")
    d = tmp_path / "tel"
    loaded = compare.load_for_compare(d / "gyro.csv", d / "star.csv", d / "truth.csv")
    assert [s.name for s in loaded.segments] == [s.name for s in tel.segments]
    assert loaded.meta.bias_rad_s == pytest.approx(tel.meta.bias_rad_s, rel=1e-15)
    r = CliRunner().invoke(
        app, ["compare", "--gyro", str(d / "gyro.csv"), "--star", str(d / "star.csv"), "--truth", str(d / "truth.csv")]
    )
    assert r.exit_code == 0, r.output
    assert "maneuver" in r.stdout and "bias RMS" in r.stdout


def test_default_output_period_is_the_sins_tp() -> None:
    tel = constant_rate_pass(23, duration_s=20.0)
    noise = _noise(tel)
    to_s = tel.meta.to_s
    assert bl.default_output_period_s(tel.gyro, tel.star) == pytest.approx(to_s)
    for fn in (bl.run_mekf, bl.run_smoother):
        est = fn(tel.gyro, tel.star, noise=noise)
        assert np.allclose(np.diff(est.t), to_s) and len(est) == round(20.0 / to_s)
        every = fn(tel.gyro, tel.star, noise=noise, output_period_s=tel.gyro.tq_s)
        assert len(every) == len(tel.gyro)
        # The decimated rows are the same estimates as the full-rate run at those instants: the MEKF
        # bit for bit; the smoother, which composes the transitions between its instants (AS
        # samples and rows) instead of chaining per-sample gains, to rounding.
        idx = np.searchsorted(every.t, est.t)
        if fn is bl.run_mekf:
            assert np.array_equal(every.q[idx], est.q)
        else:
            err = np.linalg.norm(att.attitude_error(every.q[idx], est.q), axis=1) / RAD_PER_ARCSEC
            assert err.max() < SMOOTHER_ROUNDING_ARCSEC


#: After a gap the attitude is re-acquired from the AS: within 3σ of the 0.33″ AS noise (norm).
REACQUIRED_TOL_ARCSEC = 3.0 * 0.33 * 1.8


@pytest.mark.parametrize("lost", [3, 48, 200_000])
def test_gyro_gaps_are_bridged_and_the_attitude_reacquired(lost: int) -> None:
    # Lost increments (3, 1.5 s, and a time jump of 6250 s) are bridged by holding the last one; the
    # attitude over the gap is unknown, so the rows wait for two agreeing AS samples (flagged).
    from astrosins import metrics
    from astrosins.telemetry import GyroData, StarData, TruthData

    tel = constant_rate_pass(19, duration_s=30.0)
    k0 = 400
    keep = np.ones(len(tel.gyro), dtype=bool)
    keep[k0 : k0 + min(lost, 100)] = False
    shift = (lost - min(lost, 100)) * tel.gyro.tq_s  # the rest as a jump of the clock after the gap
    t = np.where(np.arange(len(tel.gyro)) >= k0, tel.gyro.t + shift, tel.gyro.t)
    gyro = GyroData(t[keep], tel.gyro.dtheta[keep])
    star_t = np.where(tel.star.t > tel.gyro.t[k0 - 1], tel.star.t + shift, tel.star.t)
    star = StarData.from_arrays(star_t, tel.star.q)
    assert tel.truth is not None
    truth_t = np.where(tel.truth.t > tel.gyro.t[k0 - 1], tel.truth.t + shift, tel.truth.t)
    truth = TruthData(truth_t, tel.truth.q, tel.truth.omega)
    for smooth in (False, True):
        res = bl.run_mekf_detailed(gyro, star, noise=_noise(tel), smooth=smooth, output_period_s=tel.gyro.tq_s)
        assert res.counters["gaps"] == 1 and res.counters["gyro_filled"] == lost
        est = res.estimate
        assert est.quality is not None
        after = est.t > t[k0 - 1]
        # The rows after the gap wait for the next two AS samples (≈ 0.5 s), flagged; samples inside
        # the gap are not used (no increments to carry them).
        flagged = np.nonzero(~est.quality)[0]
        assert len(flagged) and est.t[flagged[0]] > t[k0 - 1] and est.t[flagged[-1]] < gyro.t[k0] + 1.0
        gap_stars = (star.t > t[k0 - 1]) & (star.t < gyro.t[k0] - gyro.tq_s)
        assert np.all(res.outcome[gap_stars] == "unused")
        err = np.linalg.norm(metrics.errors(est, truth).attitude_arcsec, axis=1)
        assert np.all(err[est.quality & after] < REACQUIRED_TOL_ARCSEC), err[est.quality & after].max()
        assert res.counters["restarted"] >= 1


def test_cli_writes_the_flagged_rows_of_a_gap(tmp_path: Path) -> None:
    from astrosins.telemetry import GyroData

    tel = constant_rate_pass(19, duration_s=10.0)
    keep = np.ones(len(tel.gyro), dtype=bool)
    keep[100:103] = False
    g, s, out = tmp_path / "gappy.csv", tmp_path / "star.csv", tmp_path / "est.csv"
    io.write_gyro(g, GyroData(tel.gyro.t[keep], tel.gyro.dtheta[keep]))
    io.write_star(s, tel.star)
    r = CliRunner().invoke(app, ["estimate", "--gyro", str(g), "--star", str(s), "--out", str(out), "--method", "mekf"])
    assert r.exit_code == 0, r.output
    est = io.read_estimate(out)
    assert est.quality is not None and 0 < np.count_nonzero(~est.quality) < 10
