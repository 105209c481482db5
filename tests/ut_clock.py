"""Time tags on any epoch (DESIGN.md §3): the same pass with its clock moved to mission time
(t + 1000.1 s), to Unix time (t + 1.7e9 s, and + 0.3 s so t is no multiple of Tp) or by a fraction
of Tq gives every estimator's estimates of the pass starting at 0, on a dyadic (32 Hz, 1/32 s
exact in binary) and a non-dyadic clock (50 Hz, 0.02 s rounded in every tag). A time column in
another unit than seconds is refused with the unit it looks like.

Tolerances come from the float64 resolution of the tags: at |t| the step is ``np.spacing(t)``
(2.4e-7 s at 1.7e9 s, 2.3e-13 s at 1240 s). A tag moved by that step changes a star sample carried
at body rate ω by ω·step, and through the observer's bias gain (at most 1/To at the first update)
the bias by ω·step/To: the bounds below are those at the pass's largest rate, with a factor 4 for
the steps of a tag, a node time t_start + g·Tq and their difference.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from typer.testing import CliRunner

from astrosins import attitude, config, estimate, io, simulate
from astrosins.cli import EXIT_BAD_INPUT, app
from astrosins.config import EstimatorConfig
from astrosins.telemetry import GyroData, StarData, Telemetry, mean_period
from astrosins.units import ARCSEC_PER_RAD
from astrosins.validate import InputArrayError, checked_inputs

#: Steps of float64 resolution a computed instant may differ from a tag by (module docs).
STEPS = 4.0
#: The attitude comparison's own floor: a unit quaternion holds 1.1e-16 per component, the
#: rotation vector between two equal attitudes 2ε rad = 4.6e-11″; 20× that.
ATT_FLOOR_ARCSEC = 1e-9
BIAS_FLOOR_ARCSEC_S = 1e-9
OFFSETS_S = (1000.1, 1.7e9, 1.7e9 + 0.3, 0.01)
#: The non-dyadic clock: 50 Hz gyro, To = 12 Tq (a multiple of 4 Tq for the simulator).
CLOCK_50HZ = {"timing.tq_s": 0.02, "timing.to_s": 0.24, "timing.tp_s": 0.24}


def _shifted(tel: Telemetry, offset_s: float) -> tuple[GyroData, StarData]:
    """The pass on a clock starting at ``offset_s``: every tag t + offset rounded to float64, as a
    recorder writing seconds on that epoch would."""
    return (
        GyroData(tel.gyro.t + offset_s, tel.gyro.dtheta),
        StarData(tel.star.t + offset_s, tel.star.q, tel.star.valid, tel.star.head),
    )


@pytest.fixture(scope="module", params=["32 Hz", "50 Hz"])
def clocked(request: pytest.FixtureRequest) -> tuple[Telemetry, EstimatorConfig, object]:
    tel = simulate.simulate("paper", seed=3, overrides=CLOCK_50HZ if request.param == "50 Hz" else None)
    return tel, EstimatorConfig(noise=config.noise_from_telemetry(tel)), config.calibration_from_telemetry(tel)


@pytest.mark.parametrize("method", ["sins", "mekf", "smoother"])
def test_estimates_on_any_epoch_equal_those_from_zero(clocked: tuple, method: str) -> None:
    tel, conf, cal = clocked
    ref = estimate.run(method, tel.gyro, tel.star, config=conf, calibration=cal)
    rate_max = float(np.max(np.linalg.norm(tel.gyro.dtheta, axis=1)) / tel.gyro.tq_s)
    to_s = float(np.median(np.diff(tel.star.t)))
    for offset in OFFSETS_S:
        g, s = _shifted(tel, offset)
        est = estimate.run(method, g, s, config=conf, calibration=cal)
        step = float(np.spacing(g.t[-1]))
        assert len(est) == len(ref), f"{method} at t0 = {offset}: {len(est)} rows, {len(ref)} from 0"
        dt = np.max(np.abs((est.t - offset) - ref.t))
        assert dt <= STEPS * step + np.spacing(ref.t[-1]), f"{method} at {offset}: row times off by {dt} s"
        att_tol = max(STEPS * step * rate_max * ARCSEC_PER_RAD, ATT_FLOOR_ARCSEC)
        da = np.max(np.linalg.norm(attitude.attitude_error(ref.q, est.q), axis=1)) * ARCSEC_PER_RAD
        assert da <= att_tol, f"{method} at t0 = {offset}: attitude differs by {da}″ (tolerance {att_tol}″)"
        bias_tol = max(att_tol / to_s, BIAS_FLOOR_ARCSEC_S)
        db = np.max(np.abs(est.bias - ref.bias)) * ARCSEC_PER_RAD
        assert db <= bias_tol, f"{method} at t0 = {offset}: bias differs by {db}″/s (tolerance {bias_tol}″/s)"


def test_mean_period_is_exact_where_single_spacings_are_quantized() -> None:
    # 50 Hz tags on Unix time: each spacing is 0.02 ± 2.4e-7 s; the median is off by a float step.
    t = 1.7e9 + np.arange(12_000) * 0.02
    step = float(np.spacing(t[-1]))
    assert abs(float(np.median(np.diff(t))) - 0.02) > 0.01 * step  # the problem the span solves
    assert abs(mean_period(t) - 0.02) <= 2 * step / (len(t) - 1)
    # Missing samples count as the periods they span.
    gap = np.delete(t, np.arange(100, 110))
    assert abs(mean_period(gap) - 0.02) <= 2 * step / (len(t) - 1)


MS_GYRO = 31.25  # a 32 Hz gyro tagged in milliseconds


@pytest.mark.parametrize(
    ("period", "unit"), [(MS_GYRO, "milliseconds"), (31_250.0, "microseconds"), (1e7, "nanoseconds")]
)
def test_time_in_another_unit_is_refused_naming_it(period: float, unit: str) -> None:
    g = GyroData(np.arange(1, 200) * period, np.zeros((199, 3)))
    with pytest.raises(InputArrayError, match=f"gyro.t: the gyro period is .* t looks like {unit}"):
        checked_inputs(g)


def test_seconds_at_any_plausible_rate_are_accepted() -> None:
    for period in (1.0, 1 / 32, 1 / 200, 1e-4):
        checked_inputs(GyroData(1.7e9 + np.arange(1, 200) * period, np.zeros((199, 3))))


def test_cli_refuses_a_millisecond_gyro_file_and_a_millisecond_star_file(tmp_path, fault_row) -> None:
    tel = simulate.simulate("paper", seed=1)
    io.write_gyro(tmp_path / "gyro_ms.csv", GyroData(tel.gyro.t * 1e3, tel.gyro.dtheta))
    io.write_gyro(tmp_path / "gyro.csv", tel.gyro)
    io.write_star(tmp_path / "star.csv", tel.star)
    io.write_star(tmp_path / "star_ms.csv", StarData(tel.star.t * 1e3, tel.star.q, tel.star.valid, tel.star.head))
    runner = CliRunner()
    for gyro, star, says in (
        ("gyro_ms.csv", "star.csv", "column t: the gyro period is 31.25 .* t looks like milliseconds"),
        ("gyro.csv", "star_ms.csv", "column t: the star period is 250 .* t looks like milliseconds"),
    ):
        out = tmp_path / f"est_{gyro}_{star}"
        r = runner.invoke(
            app, ["estimate", "--gyro", str(tmp_path / gyro), "--star", str(tmp_path / star), "--out", str(out)]
        )
        assert r.exit_code == EXIT_BAD_INPUT, r.output
        assert len(r.output.strip().splitlines()) == 1, r.output
        assert re.search(says, r.output), r.output
        assert not out.exists()
        stream = "gyro" if gyro.endswith("_ms.csv") else "star"
        fault_row(
            "readers and files",
            f"{stream} time column in milliseconds (also µs, ns)",
            f"{stream} period longer than the slowest {stream} ({'1 s' if stream == 'gyro' else '10 s'})",
            r.output.strip(),
        )
