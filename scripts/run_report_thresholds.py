"""The measurements behind the run report's thresholds (astrosins.runreport): writes the tables of
docs/telemetry.md "Reading the run report" between its markers.

    .venv/bin/python scripts/run_report_thresholds.py --seeds 8 --out docs/telemetry.md

1. The star noise the estimators are told, scaled by f against the true one: route attitude RMS
   (mean over the seeds, relative to f = 1) and the NIS mean of the used samples — the basis of
   ``NOISE_MODEL_TOL``.
2. The bias 1σ at the end of the first T seconds of the paper's pass — ``BIAS_SIGMA_MAX_ARCSEC_S``.
3. The gyro-calibration test on the paper and agile passes, uncalibrated, calibrated by
   ``astrosins calibrate`` and with the true calibration — ``CAL_CHI2_P``, ``CAL_MATERIAL_FRACTION``.
"""

from __future__ import annotations

import argparse
import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from astrosins import _native, baselines, compare, config, runreport, simulate, sins
from astrosins.calibrate import calibrate
from astrosins.telemetry import Calibration, GyroData, StarData, Telemetry
from astrosins.units import ARCSEC_PER_RAD

BEGIN, END = "<!-- run-report-thresholds:begin -->", "<!-- run-report-thresholds:end -->"
FACTORS = (0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.25, 1.4, 1.6)
SPANS_S = (10.0, 30.0, 60.0, 240.0)


def _first(tel: Telemetry, t_s: float) -> tuple[GyroData, StarData]:
    g, s = tel.gyro, tel.star
    k, j = g.t <= t_s, s.t <= t_s
    return GyroData(g.t[k], g.dtheta[k]), StarData(s.t[j], s.q[j], s.valid[j], s.head[j])


def noise_scale_table(seeds: int) -> list[str]:
    rows: dict[tuple[str, float], list[tuple[float, float]]] = {}
    for seed in range(1, seeds + 1):
        tel = simulate.simulate("paper", seed=seed)
        true, cal = config.noise_from_telemetry(tel), config.calibration_from_telemetry(tel)
        for f in FACTORS:
            n = replace(true, star_noise_rad=true.star_noise_rad * f)
            est, c = sins.run_sins_with_counters(tel.gyro, tel.star, noise=n, calibration=cal)
            nis = c["nis_used_sum"] / c["nis_used_count"]
            rows.setdefault(("sins", f), []).append(
                (compare.summary_against_truth(est, tel)["att_rms_route_arcsec"], nis)
            )
            r = baselines.run_mekf_detailed(tel.gyro, tel.star, noise=n, calibration=cal)
            nis = float(np.mean(r.nis[r.outcome == "accepted"]))
            rows.setdefault(("mekf", f), []).append(
                (compare.summary_against_truth(r.estimate, tel)["att_rms_route_arcsec"], nis)
            )
    out = [
        f"Star noise told / true (paper, seeds 1–{seeds}, true calibration): route attitude RMS over the "
        "one with the true noise (mean over the seeds), and the NIS mean of the used samples.",
        "",
        "| told / true | SINS attitude | SINS NIS | MEKF attitude | MEKF NIS |",
        "|---:|---:|---:|---:|---:|",
    ]
    base = {m: np.mean([a for a, _ in rows[(m, 1.0)]]) for m in ("sins", "mekf")}
    for f in FACTORS:
        cells = []
        for m in ("sins", "mekf"):
            a = np.mean([a for a, _ in rows[(m, f)]]) / base[m]
            cells += [f"{a:.3f}", f"{np.mean([n for _, n in rows[(m, f)]]):.2f}"]
        out.append(f"| {f:g} | " + " | ".join(cells) + " |")
    return out


def bias_sigma_table() -> list[str]:
    out = [
        "Bias 1σ per axis at the end of the first T seconds of the paper's pass (true noise and calibration).",
        "",
        "| T [s] | " + " | ".join(f"seed {s} SINS | seed {s} MEKF" for s in (1, 2)) + " |",
        "|---:|" + "---:|" * 4,
    ]
    tels = {s: simulate.simulate("paper", seed=s) for s in (1, 2)}
    for span in SPANS_S:
        cells = []
        for tel in tels.values():
            g, st = _first(tel, span)
            true, cal = config.noise_from_telemetry(tel), config.calibration_from_telemetry(tel)
            _, c = sins.run_sins_with_counters(g, st, noise=true, calibration=cal)
            r = baselines.run_mekf_detailed(g, st, noise=true, calibration=cal)
            mekf = float(np.sqrt(np.mean(r.sigma_bias[-1] ** 2)))
            cells += [f"{c['final_bias_sigma_rad_s'] * ARCSEC_PER_RAD:.4f}", f"{mekf * ARCSEC_PER_RAD:.4f}"]
        out.append(f"| {span:g} | " + " | ".join(cells) + " |")
    out.append("")
    out.append("[″/s]")
    return out


def calibration_table(seeds: int) -> list[str]:
    out = [
        f"The gyro-calibration test (seeds 1–{min(seeds, 3)}): χ² of the nine slopes (99.9 % limit "
        f"{_native.chi2_quantile(runreport.CAL_CHI2_P, 9.0):.1f}), the rate-induced residual at the fastest 5 % "
        "of the pass over the residual noise (warning beyond "
        f"{runreport.CAL_MATERIAL_FRACTION:g}), and the warning.",
        "",
        "| pass | calibration | χ² (max over seeds) | p95 / noise (max) | warns |",
        "|---|---|---:|---:|---|",
    ]
    for scen in ("paper", "agile"):
        res: dict[str, list[tuple[float, float, bool]]] = {}
        for seed in range(1, min(seeds, 3) + 1):
            tel = simulate.simulate(scen, seed=seed)
            cals = {
                "none": Calibration(),
                "astrosins calibrate": calibrate(tel.gyro, tel.star, method="rigid"),
                "true": config.calibration_from_telemetry(tel),
            }
            for name, cal in cals.items():
                r = runreport.rate_residual_check(tel.gyro, tel.star, cal)
                assert r is not None
                ratio = r["induced_p95_arcsec"] / r["residual_sigma_arcsec"]
                res.setdefault(name, []).append((r["chi2"], ratio, r["grows_with_rate"]))
        for name, v in res.items():
            warns = {w for _, _, w in v}
            word = "yes" if warns == {True} else "no" if warns == {False} else "some seeds"
            out.append(f"| {scen} | {name} | {max(c for c, _, _ in v):.1f} | {max(r for _, r, _ in v):.3f} | {word} |")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--out", type=Path, help="markdown file whose marked block is replaced (else printed)")
    args = ap.parse_args()
    lines = [f"Measured by `scripts/run_report_thresholds.py --seeds {args.seeds}`.", ""]
    for part in (noise_scale_table(args.seeds), bias_sigma_table(), calibration_table(args.seeds)):
        lines += [*part, ""]
    block = "\n".join(lines).rstrip() + "\n"
    if args.out is None:
        print(block)
        return
    text = args.out.read_text(encoding="utf-8")
    pattern = re.compile(re.escape(BEGIN) + r".*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise SystemExit(f"{args.out}: no {BEGIN} … {END} block")
    args.out.write_text(pattern.sub(lambda _: f"{BEGIN}\n{block}{END}", text), encoding="utf-8")


if __name__ == "__main__":
    main()
