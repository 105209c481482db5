"""Applying the calibration lowers the attitude error of the MEKF and of the SINS on the paper's
scenario. Truth: the simulator. Two AS modes: available throughout, and switched off during the
maneuvers (the paper's SINS mode, §7), where an uncalibrated scale error m leaves m × rotation
angle of error (DESIGN.md §7: hundreds of arcsec)."""

from __future__ import annotations

import pytest

from astrosins import baselines, metrics
from astrosins import calibrate as cm
from astrosins.config import noise_from_telemetry
from astrosins.simulate import simulate
from astrosins.telemetry import Calibration, StarData

# Observed (seeds 1, 2): maneuver RMS 9.3″ → 0.19″ with the AS on, 280″ → 0.5–0.7″ with it off.
# A calibration must cut the maneuver error at least 5× (AS on) and 50× (AS off) …
MIN_GAIN_AS_ON = 5.0
MIN_GAIN_AS_OFF = 50.0
# … and do as well as the true calibration within 30 % + 0.1″ (its own Δ̂ error ≈0.3″ per axis
# times the rotation of a maneuver without AS is a few tenths of an arcsec).
REL_TO_TRUE = 1.3
ABS_TO_TRUE_ARCSEC = 0.1


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_calibration_lowers_the_mekf_attitude_error(seed):
    tel = simulate(None, seed=seed)
    man = metrics.segment_mask(tel.star.t, tel.segments, "maneuver")
    routes_only = StarData.from_arrays(tel.star.t, tel.star.q, tel.star.valid & ~man, tel.star.head)
    noise = noise_from_telemetry(tel)
    estimated = cm.calibrate(tel.gyro, tel.star)
    true = Calibration(float(tel.meta.scale_error), tuple(tel.meta.misalignment_rad))
    for star, gain in [(tel.star, MIN_GAIN_AS_ON), (routes_only, MIN_GAIN_AS_OFF)]:
        err = {
            name: metrics.summary(baselines.run_mekf(tel.gyro, star, noise=noise, calibration=c), tel)[
                "att_rms_maneuver_arcsec"
            ]
            for name, c in [("none", None), ("estimated", estimated), ("true", true)]
        }
        assert err["estimated"] * gain < err["none"], err
        assert err["estimated"] < REL_TO_TRUE * err["true"] + ABS_TO_TRUE_ARCSEC, err


def test_cli_calibrate_then_estimate_with_the_calibration(tmp_path):
    # The command-line path: simulate → calibrate → estimate --calibration.
    from typer.testing import CliRunner

    from astrosins import io
    from astrosins.cli import app
    from astrosins.simulate import read_telemetry

    run = CliRunner()
    d = tmp_path / "tel"
    assert run.invoke(app, ["simulate", "--out", str(d)]).exit_code == 0
    cal = tmp_path / "calib.json"
    res = run.invoke(
        app, ["calibrate", "--gyro", str(d / "gyro.csv"), "--star", str(d / "star.csv"), "--out", str(cal)]
    )
    assert res.exit_code == 0, res.output
    tel = read_telemetry(d)
    err = {}
    for name, extra in [("none", []), ("calibrated", ["--calibration", str(cal)])]:
        out = tmp_path / f"est_{name}.csv"
        args = ["estimate", "--gyro", str(d / "gyro.csv"), "--star", str(d / "star.csv"), "--out", str(out)]
        res = run.invoke(app, [*args, "--method", "mekf", *extra])
        assert res.exit_code == 0, res.output
        err[name] = metrics.summary(io.read_estimate(out), tel)["att_rms_maneuver_arcsec"]
    assert err["calibrated"] * MIN_GAIN_AS_ON < err["none"], err


# SINS (paper's method: AS corrections only at low rate, forecast during the maneuvers). Observed
# (seeds 1, 2): maneuver RMS ≈225″ uncalibrated, ≈0.41″ with the estimated calibration, ≈0.42–0.48″
# with the true one.
MIN_GAIN_SINS = 50.0


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_calibration_lowers_the_sins_attitude_error(seed):
    from astrosins import sins

    tel = simulate(None, seed=seed)
    noise = noise_from_telemetry(tel)
    cals = {
        "none": None,
        "estimated": cm.calibrate(tel.gyro, tel.star),
        "true": Calibration(float(tel.meta.scale_error), tuple(tel.meta.misalignment_rad)),
    }
    err = {
        k: metrics.summary(sins.run_sins(tel.gyro, tel.star, noise=noise, calibration=c), tel)[
            "att_rms_maneuver_arcsec"
        ]
        for k, c in cals.items()
    }
    assert err["estimated"] * MIN_GAIN_SINS < err["none"], err
    assert err["estimated"] < REL_TO_TRUE * err["true"] + ABS_TO_TRUE_ARCSEC, err
