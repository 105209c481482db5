"""`astrosins demo` end to end: every output is written, the calibration step pays off, and the
headline figures reach the paper's (a regression guard of the README's first command)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from astrosins import aem, io
from astrosins.cli import app
from astrosins.config import calibration_from_telemetry
from astrosins.demo import PAPER, run_demo
from astrosins.estimate import METHODS
from astrosins.units import RAD_PER_ARCSEC

# Single-seed checks use the paper's own figures where it gives one and the run's own uncertainty
# otherwise; the medians over seeds are README's table (scripts/accuracy_paper.py, tests/regress_headline.py).
# The calibration must agree with its own 1σ (stats of the rigid fit) to 3σ per parameter.
CALIB_SIGMAS = 3.0
# After the bias settles within 5 % of |b| (the paper's criterion), the attitude drift over a maneuver
# without AS is at most 5 % |b| × its duration: the longest maneuver (RM2) is 60 s.
SETTLED_FRACTION = 0.05
LONGEST_MANEUVER_S = 60.0
# Uncalibrated, the attitude error grows as m × the angle turned (DESIGN §7): RM2 turns θ (∫|ω| dt of
# the truth), and the RMS of a ramp from 0 to m·θ is m·θ/√3; over both maneuvers (RM1 turns a third
# of that in a third of the time) at least half of it.
RAW_RAMP_FRACTION = 0.5 / np.sqrt(3.0)


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    out = tmp_path_factory.mktemp("demo")
    return out, run_demo(out, seed=7)


def test_outputs_are_written(demo) -> None:  # type: ignore[no-untyped-def]
    out, result = demo
    for name in ("report.html", "sins.aem", "calibration.json", "summary.json", "estimate_sins.csv"):
        assert (out / name).exists(), name
    assert len(list((out / "figures").glob("*.png"))) == 4
    assert (out / "telemetry" / "gyro.csv").exists()
    assert aem.read_aem(out / "sins.aem").q.shape == result.estimates["sins"].q.shape
    assert len(io.read_estimate(out / "estimate_mekf.csv")) == len(result.estimates["mekf"])
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["summaries"]) == {"sins raw", "mekf raw", *METHODS}
    assert (out / "report.html").read_text().count("data:image/png") == 4


def test_calibration_pays_off_and_reaches_the_paper(demo) -> None:  # type: ignore[no-untyped-def]
    _, r = demo
    s = r.summaries
    meta = r.tel.meta
    b_norm = float(np.linalg.norm(meta.bias_rad_s)) / RAD_PER_ARCSEC
    rm2 = next(seg for seg in r.tel.segments if seg.name == "RM2")
    tr = r.tel.truth
    inside = (tr.t >= rm2.t0) & (tr.t < rm2.t1)
    theta_rm2_rad = float(np.sum(np.linalg.norm(tr.omega[inside], axis=1)) * np.median(np.diff(tr.t)))
    raw_floor = RAW_RAMP_FRACTION * abs(meta.scale_error) * theta_rm2_rad / RAD_PER_ARCSEC
    assert s["sins raw"]["att_rms_maneuver_arcsec"] >= raw_floor, (s["sins raw"], raw_floor)
    for method in ("sins", "sins-paper"):
        assert s[method]["bias_settle_5pct_s"] <= PAPER["bias_settle_5pct_s"], (method, s[method])
        drift_max = SETTLED_FRACTION * b_norm * LONGEST_MANEUVER_S
        assert s[method]["att_rms_maneuver_arcsec"] <= drift_max, (method, s[method], drift_max)
    st = r.calibration.stats
    truth = calibration_from_telemetry(r.tel)
    assert abs(r.calibration.scale_error - truth.scale_error) <= CALIB_SIGMAS * st["scale_error_sigma"]
    d = np.asarray(r.calibration.misalignment_rad) - np.asarray(truth.misalignment_rad)
    assert np.all(np.abs(d) <= CALIB_SIGMAS * np.asarray(st["misalignment_sigma_rad"])), (d, st)
    # A filter cannot beat the steady-state optimum by much on routes; far below is a metric bug (§7):
    # one pass has ≈ 500 route rows at the AS instants, an RMS within ≈ 10 % of its expectation.
    assert s["mekf"]["att_rms_route_arcsec"] > 0.8 * r.route_bound_arcsec


def test_cli_demo_prints_the_tables(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["demo", "--out", str(tmp_path / "d")])
    assert res.exit_code == 0, res.output
    for text in ("paper §9", *METHODS, "bound", "|m̂ − m| [%]", "report.html"):
        assert text in res.output, text
