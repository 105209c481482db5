"""``astrosins demo``: the paper's §9 scenario end to end with the embedded defaults.

simulate → SINS and MEKF on the raw telemetry → offline calibration (m, Δ) → every estimator of
:data:`astrosins.estimate.METHODS` (the SINS, the paper's scheme as written ``sins-paper``, the MEKF,
the MEKF rate-gated like the SINS ``mekf-gated``, the RTS smoother) with the calibration applied →
errors against truth beside the paper's figures and the analytic bound → figures (the paper's
Figs. 6–9), HTML report, CCSDS AEM, estimate files.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from astrosins import aem, baselines, estimate, io, metrics, plots, report, simulate, sins
from astrosins.calibrate import calibrate, write_calibration_json
from astrosins.config import EstimatorConfig, calibration_from_telemetry, noise_from_telemetry
from astrosins.estimate import METHODS
from astrosins.telemetry import Calibration, EstimateData, Telemetry
from astrosins.units import ARCSEC_PER_RAD

# The paper's section 9 figures (Somov, Butyrin & Somov): what the demo is measured against.
PAPER = {
    "bias_settle_5pct_s": 60.0,  # "restored at 60 sec"
    "bias_rms_rel_pct": 1.0,  # "followed with the QMD ≈ 1 %"
    "scale_error_pct": 0.025,  # scale error estimated "with an accuracy of 0.025 %"
    "misalignment_arcsec": 3.0,  # "alignment vector with accuracy ≈ 3 arc sec"
}


STEPS = 5  # the stages run_demo announces through ``step``


@dataclass
class DemoResult:
    tel: Telemetry
    calibration: Calibration
    estimates: dict[str, EstimateData]
    summaries: dict[str, dict[str, float]]
    costs_ns: dict[str, float]
    calib_errors: dict[str, float]
    bound: dict[str, float]
    route_bound_arcsec: float  # the Farrenkopf optimum for the demo's output rows (at the AS instants)
    files: dict[str, Path] = field(default_factory=dict)


def _timed(fn: Callable[[], EstimateData], n: int) -> tuple[EstimateData, float]:
    t0 = time.perf_counter()
    est = fn()
    return est, 1e9 * (time.perf_counter() - t0) / n


def run_demo(out_dir: str | Path, *, seed: int | None = None, step: Callable[[str], None] | None = None) -> DemoResult:
    """Runs the whole demo, writes every output under ``out_dir`` and returns the figures."""

    def say(msg: str) -> None:
        if step:
            step(msg)

    final = Path(out_dir)
    with io.atomic_dir(final) as out:  # every output, or none (a failure part-way leaves final as it was)
        result = _run_in(out, seed, say)
    result.files = {k: final / p.relative_to(out) for k, p in result.files.items()}
    return result


def _run_in(out: Path, seed: int | None, say: Callable[[str], None]) -> DemoResult:
    say("simulate the paper's scenario")
    tel = simulate.simulate(None, seed=seed)
    simulate.write_telemetry(tel, out / "telemetry")
    noise = noise_from_telemetry(tel)
    n = len(tel.gyro)
    ests: dict[str, EstimateData] = {}
    costs: dict[str, float] = {}

    say("SINS and MEKF on the raw (uncalibrated) telemetry")
    ests["sins raw"], costs["sins raw"] = _timed(lambda: sins.run_sins(tel.gyro, tel.star, noise=noise), n)
    ests["mekf raw"], costs["mekf raw"] = _timed(lambda: baselines.run_mekf(tel.gyro, tel.star, noise=noise), n)

    say("offline calibration of m and Δ (paper §8)")
    t0 = time.perf_counter()
    cal = calibrate(tel.gyro, tel.star)
    costs["calibration"] = 1e9 * (time.perf_counter() - t0) / n
    write_calibration_json(out / "calibration.json", cal)
    truth = calibration_from_telemetry(tel)
    m_true = truth.scale_error
    d_true = np.asarray(truth.misalignment_rad, dtype=np.float64)
    calib_errors = {
        "scale_error_pct": 100.0 * abs(cal.scale_error - m_true),
        "misalignment_arcsec": float(np.linalg.norm(np.asarray(cal.misalignment_rad) - d_true) * ARCSEC_PER_RAD),
    }

    say("SINS (ours and the paper's scheme), MEKF (plain and rate-gated) and RTS smoother with the calibration")
    conf = EstimatorConfig(noise=noise)  # one noise model for every estimator
    for name in METHODS:
        t0 = time.perf_counter()
        ests[name] = estimate.run(name, tel.gyro, tel.star, config=conf, calibration=cal)
        costs[name] = 1e9 * (time.perf_counter() - t0) / n

    summaries = {k: metrics.summary(e, tel) for k, e in ests.items()}
    to_s = float(tel.meta.to_s) if tel.meta.to_s is not None else sins.DEFAULT_TO_S
    bound = baselines.bound_for(noise, to_s)
    route_bound = baselines.route_bound_arcsec(noise, to_s)

    say("figures, report, AEM and estimate files")
    files: dict[str, Path] = {}
    epoch = str(tel.meta.epoch)  # the scenario's: estimate files and the AEM carry absolute time
    for k in ("sins", "sins-paper", "mekf", "smoother"):
        files[f"estimate_{k}"] = out / f"estimate_{k}.csv"
        io.write_estimate(files[f"estimate_{k}"], replace(ests[k], epoch=epoch))
    files["aem"] = out / "sins.aem"
    aem.write_aem(
        files["aem"], ests["sins"], epoch=epoch, source="estimate_sins.csv", attitude_type="QUATERNION/ANGVEL"
    )
    figs = plots.write_review_figures([ests["mekf"], ests["sins"]], tel, out / "figures")
    files.update({f"fig_{k}": v for k, v in figs.items()})
    result = DemoResult(tel, cal, ests, summaries, costs, calib_errors, bound, route_bound, files)
    rows = summary_rows(result)
    files["report"] = report.write_report(
        out / "report.html",
        "astrosins demo — the paper's §9 scenario",
        [
            report.Section(
                "Estimation accuracy beside the paper",
                [
                    "Errors against the simulated truth; routes |ω| ≤ 0.5 °/s with AS correction, maneuvers up to "
                    "5 °/s without it. 'raw' = before the offline calibration."
                ],
                [("", rows)],
            ),
            report.Section("Calibration (paper §8)", [], [("", calibration_rows(result))]),
            report.Section("Figures (paper Figs. 6–9)", [], [], list(figs.values())),
        ],
        command="astrosins demo",
    )
    with io.atomic_path(out / "summary.json") as tmp:
        tmp.write_text(
            json.dumps(
                {
                    "summaries": summaries,
                    "costs_ns_per_sample": costs,
                    "calibration_errors": calib_errors,
                    "bound": bound,
                },
                indent=2,
            )
        )
    files["summary"] = out / "summary.json"
    return result


def summary_rows(r: DemoResult) -> list[dict[str, Any]]:
    """One row per estimator of this run's seed (``sins-paper``: the paper's scheme as written;
    ``mekf-gated``: the MEKF correcting on the SINS's samples only, the like-for-like comparison), plus
    the paper's figures and the analytic bound. Medians over many seeds: README.md, generated by
    scripts/accuracy_paper.py."""
    rows: list[dict[str, Any]] = [
        {
            "estimator": "paper §9",
            "bias 5 % by [s]": PAPER["bias_settle_5pct_s"],
            "bias RMS ≥ 60 s [%]": PAPER["bias_rms_rel_pct"],
        }
    ]
    for name, s in r.summaries.items():
        rows.append(
            {
                "estimator": name,
                "bias 5 % by [s]": s.get("bias_settle_5pct_s", float("nan")),
                "bias RMS ≥ 60 s [%]": s.get("bias_rms_rel_pct", float("nan")),
                "att routes [″]": s["att_rms_route_arcsec"],
                "att maneuvers [″]": s["att_rms_maneuver_arcsec"],
                "rate routes [″/s]": s["rate_rms_route_arcsec_s"],
                "cost [ns/sample]": r.costs_ns.get(name, float("nan")),
            }
        )
    rows.append({"estimator": "bound", "att routes [″]": r.route_bound_arcsec})
    return rows


def calibration_rows(r: DemoResult) -> list[dict[str, Any]]:
    """The offline calibration errors beside the paper's."""
    return [
        {
            "quantity": "astrosins",
            "|m̂ − m| [%]": r.calib_errors["scale_error_pct"],
            "|Δ̂ − Δ| [″]": r.calib_errors["misalignment_arcsec"],
        },
        {"quantity": "paper §9", "|m̂ − m| [%]": PAPER["scale_error_pct"], "|Δ̂ − Δ| [″]": PAPER["misalignment_arcsec"]},
    ]
