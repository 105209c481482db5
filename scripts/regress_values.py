"""Writes tests/regress_values.json: today's headline figures on fixed seeds, which
tests/regress_headline.py recomputes and compares within 5 %. Run it after a change that moves a
figure on purpose (and say why in the commit); the test then guards the new values.

    .venv/bin/python scripts/regress_values.py
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from astrosins import metrics
from astrosins.calibrate import calibrate
from astrosins.config import EstimatorConfig, calibration_from_telemetry, noise_from_telemetry
from astrosins.estimate import METHODS, run
from astrosins.simulate import simulate
from astrosins.sins import SinsConfig, paper_config, run_sins
from astrosins.units import ARCSEC_PER_RAD

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "tests" / "regress_values.json"
GENERATOR = "python scripts/regress_values.py"
#: (case name, scenario, seed, calibration): the passes the figures are pinned on.
CASES: list[tuple[str, str | None, int, str]] = [
    ("paper-seed-1-true", None, 1, "true"),
    ("paper-seed-2-estimated", None, 2, "estimated"),
    ("agile-seed-1-true", "agile", 1, "true"),
]
#: The figures pinned per estimator (all of `metrics.summary` but the maximum, which one sample sets).
FIGURES = (
    "bias_settle_5pct_s",
    "bias_rms_rel_pct",
    "att_rms_route_arcsec",
    "att_rms_maneuver_arcsec",
    "rate_rms_route_arcsec_s",
    "rate_rms_maneuver_arcsec_s",
)
#: Relative tolerance of the comparison: a change of a headline figure by 5 % is a change to explain.
TOLERANCE_REL = 0.05


def figures() -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, scenario, seed, calibration in CASES:
        tel = simulate(scenario, seed=seed)
        true = calibration_from_telemetry(tel)
        cal = true if calibration == "true" else calibrate(tel.gyro, tel.star)
        conf = EstimatorConfig(noise=noise_from_telemetry(tel))
        case: dict[str, Any] = {}
        for m in METHODS:
            s = metrics.summary(run(m, tel.gyro, tel.star, config=conf, calibration=cal), tel)
            case[m] = {k: float(s[k]) for k in FIGURES}
        if calibration == "estimated":
            d = (np.asarray(cal.misalignment_rad) - np.asarray(true.misalignment_rad)) * ARCSEC_PER_RAD
            case["calibration"] = {
                "scale_error_ppm": 1e6 * abs(cal.scale_error - true.scale_error),
                "misalignment_err_arcsec": float(np.linalg.norm(d)),
            }
        out[name] = case
    # The paper's literal scheme drifts by truncation on the paper's motion, noise-free (deterministic).
    ov = {
        "gyro.noise_arcsec_per_increment": 0.0,
        "gyro.bias_arcsec_s": [0.0, 0.0, 0.0],
        "gyro.scale_error": 0.0,
        "gyro.misalignment_arcsec": [0.0, 0.0, 0.0],
    }
    tel = simulate(None, seed=1, overrides=ov)
    assert tel.truth is not None
    est = run_sins(
        tel.gyro,
        None,
        paper_config(tel.gyro, None, SinsConfig(tp_s=0.125, to_s=0.25)),
        initial_quaternion=tel.truth.q[0],
    )
    drift = float(np.max(np.linalg.norm(metrics.errors(est, tel.truth).attitude_arcsec, axis=1)))
    out["paper-noise-free"] = {"sins-paper": {"drift_max_arcsec": drift}}
    return out


def main() -> int:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    doc = {"generator": GENERATOR, "tolerance_rel": TOLERANCE_REL, "cases": figures()}
    OUT.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    print(f"wrote {OUT.relative_to(ROOT)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
