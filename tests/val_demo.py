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
from astrosins.demo import PAPER, run_demo

# The paper's own figures are the floor (DESIGN §5): restored by 60 s, ≈1 % RMS, 0.025 %, ≈3″.
# Per-seed spread of the bias RMS is ±50 % around ≈1 % (docs/accuracy-sins.md), so 2 % guards it.
BIAS_RMS_PCT_MAX = 2.0
# The project's calibration goal on the paper's scenario: 5 ppm in m, 1″ per axis (norm ≤ √3″).
SCALE_ERR_PCT_MAX = 5e-4
MISALIGN_NORM_ARCSEC_MAX = np.sqrt(3.0)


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
    assert set(summary["summaries"]) == {"sins raw", "mekf raw", "sins", "mekf", "mekf-gated", "smoother"}
    assert (out / "report.html").read_text().count("data:image/png") == 4


def test_calibration_pays_off_and_reaches_the_paper(demo) -> None:  # type: ignore[no-untyped-def]
    _, r = demo
    s = r.summaries
    # Uncalibrated, the maneuver attitude error is m × rotation angle (DESIGN §7): hundreds of ″.
    assert s["sins"]["att_rms_maneuver_arcsec"] < 0.05 * s["sins raw"]["att_rms_maneuver_arcsec"]
    assert s["sins"]["bias_settle_5pct_s"] <= PAPER["bias_settle_5pct_s"]
    assert s["sins"]["bias_rms_rel_pct"] <= BIAS_RMS_PCT_MAX
    assert r.calib_errors["scale_error_pct"] <= SCALE_ERR_PCT_MAX
    assert r.calib_errors["misalignment_arcsec"] <= MISALIGN_NORM_ARCSEC_MAX
    # A filter cannot beat the steady-state optimum by much on routes; far below is a metric bug (§7).
    assert s["mekf"]["att_rms_route_arcsec"] > 0.8 * r.route_bound_arcsec


def test_cli_demo_prints_the_tables(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["demo", "--out", str(tmp_path / "d")])
    assert res.exit_code == 0, res.output
    for text in ("paper §9", "sins", "mekf", "mekf-gated", "smoother", "bound", "|m̂ − m| [%]", "report.html"):
        assert text in res.output, text
