"""Accuracy table of the SINS estimator on the simulator: several seeds x parameter sets, beside the
paper's figures (and the MEKF's on the same data when `astrosins.baselines` is available).

    .venv/bin/python scripts/accuracy_sins.py --out docs/accuracy-sins.md [--seeds 5]

The calibration (m, Δ) is known (passed from the simulation's meta, DESIGN.md §7 "calibrate before
you judge the bias"); the noise the estimators are tuned with is the simulated one.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from accuracy_paper import drift_rows

from astrosins import metrics
from astrosins.config import calibration_from_telemetry, noise_from_telemetry
from astrosins.simulate import simulate
from astrosins.sins import SinsConfig, run_sins
from astrosins.telemetry import EstimateData, Telemetry

# (name, scenario, overrides): the paper's scenario, others of b, m, Δ, and the agile scenario.
PARAMETER_SETS: list[tuple[str, str | None, dict[str, Any]]] = [
    ("paper", None, {}),
    (
        "paper, other b/m/Δ",
        None,
        {
            "gyro.bias_arcsec_s": [-2.0, 0.5, 1.5],
            "gyro.scale_error": -2.0e-3,
            "gyro.misalignment_arcsec": [-40.0, 25.0, 5.0],
        },
    ),
    ("agile", "agile", {}),
]
COLUMNS = [
    ("bias_settle_5pct_s", "bias within 5 % [s]", "{:.2f}"),
    ("bias_rms_rel_pct", "bias RMS after 60 s [%]", "{:.2f}"),
    ("att_rms_route_arcsec", "att. RMS routes [″]", "{:.3f}"),
    ("att_rms_maneuver_arcsec", "att. RMS maneuvers [″]", "{:.3f}"),
    ("rate_rms_route_arcsec_s", "rate RMS routes [″/s]", "{:.3f}"),
    ("rate_rms_maneuver_arcsec_s", "rate RMS maneuvers [″/s]", "{:.3f}"),
]


def config_of(tel: Telemetry) -> SinsConfig:
    """Defaults, with the estimate period Tp of the scenario."""
    return SinsConfig(tp_s=float(tel.meta.tp_s))


def mekf_runner() -> Callable[[Telemetry], EstimateData] | None:
    try:
        from astrosins import baselines  # type: ignore[attr-defined,unused-ignore]
    except ImportError:
        return None
    if not hasattr(baselines, "run_mekf"):
        return None

    def run(tel: Telemetry) -> EstimateData:
        return baselines.run_mekf(  # type: ignore[no-any-return]
            tel.gyro, tel.star, None, noise=noise_from_telemetry(tel), calibration=calibration_from_telemetry(tel)
        )

    return run


def sg_sweep(seeds: int) -> list[str]:
    """Rate RMS (routes, maneuvers) against the SG window and order, paper (32 Hz) and agile (64 Hz)."""
    cases = [(1, 0), (9, 3), (13, 3), (17, 3), (25, 3), (33, 3), (17, 5), (33, 5)]
    out = [
        "",
        f"## Rate RMS against the SG window (mean over seeds 1–{seeds}, smoothed mode)",
        "",
        "| scenario | " + " | ".join(f"w {w}, o {o}" for w, o in cases) + " |",
        "|---|" + "---:|" * len(cases),
    ]
    for name, scenario in (("paper 32 Hz", None), ("agile 64 Hz", "agile")):
        tels = [simulate(scenario, seed=s) for s in range(1, seeds + 1)]
        for kind in ("route", "maneuver"):
            cells = []
            for w, o in cases:
                vals = []
                for tel in tels:
                    cfg = SinsConfig(tp_s=float(tel.meta.tp_s), sg_window=w, sg_order=o)
                    est = run_sins(
                        tel.gyro,
                        tel.star,
                        cfg,
                        noise=noise_from_telemetry(tel),
                        calibration=calibration_from_telemetry(tel),
                    )
                    vals.append(metrics.summary(est, tel)[f"rate_rms_{kind}_arcsec_s"])
                cells.append(f"{np.mean(vals):.3f}")
            out.append(f"| {name}, {kind}s [″/s] | " + " | ".join(cells) + " |")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/accuracy-sins.md"))
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--sweep-sg", action="store_true", help="also tabulate rate RMS against the SG window")
    args = ap.parse_args(argv)
    mekf = mekf_runner()
    rows: list[tuple[str, int, dict[str, float], dict[str, float] | None]] = []
    t0 = time.perf_counter()
    for name, scenario, overrides in PARAMETER_SETS:
        for seed in range(1, args.seeds + 1):
            tel = simulate(scenario, seed=seed, overrides=overrides or None)
            est = run_sins(
                tel.gyro,
                tel.star,
                config_of(tel),
                noise=noise_from_telemetry(tel),
                calibration=calibration_from_telemetry(tel),
            )
            s = metrics.summary(est, tel)
            m = metrics.summary(mekf(tel), tel) if mekf is not None else None
            rows.append((name, seed, s, m))
            print(f"{name:20} seed {seed}: " + ", ".join(f"{k}={s[k]:.3f}" for k, _, _ in COLUMNS), file=sys.stderr)
    elapsed = time.perf_counter() - t0
    cmd = "python scripts/accuracy_sins.py " + " ".join(argv if argv is not None else sys.argv[1:])
    lines = [
        "# SINS accuracy on the simulator",
        "",
        f"Generated by `{cmd.strip()}` ({len(rows)} runs in {elapsed:.1f} s, {platform.machine()}, Python "
        f"{platform.python_version()}). Do not edit by hand.",
        "",
        "Calibration (m, Δ) known and applied; observer tuned with the simulated noise "
        "(`astrosins.config.noise_from_telemetry`); default `SinsConfig` (Kalman gain schedule, SG ≈ 0.5 s, "
        "order 3, Tp of the scenario: 0.125 s paper, 0.0625 s agile). "
        ""
        "Errors from `astrosins.metrics.summary` (attitude error norm, rate error norm, "
        "bias error against the simulator's true bias per increment, which random-walks in agile; "
        "bias error norm relative to |b|).",
        "",
        "## Per run",
        "",
        "| set | seed | "
        + " | ".join(h for _, h, _ in COLUMNS)
        + (
            " | MEKF bias RMS [%] | MEKF att. routes [″] | MEKF att. maneuvers [″] | MEKF rate routes [″/s] |"
            if mekf
            else " |"
        ),
        "|---|---:|" + "---:|" * len(COLUMNS) + ("---:|---:|---:|---:|" if mekf else ""),
    ]
    for name, seed, s, m in rows:
        cells = [f.format(s[k]) for k, _, f in COLUMNS]
        extra = (
            [
                f"{m['bias_rms_rel_pct']:.2f}",
                f"{m['att_rms_route_arcsec']:.3f}",
                f"{m['att_rms_maneuver_arcsec']:.3f}",
                f"{m['rate_rms_route_arcsec_s']:.3f}",
            ]
            if m
            else []
        )
        lines.append(f"| {name} | {seed} | " + " | ".join(cells + extra) + " |")
    lines += ["", "## Summary (worst over seeds) beside the paper", ""]
    lines += [
        "| set | bias within 5 % (max) [s] | bias RMS (max) [%] | att. routes (max) [″] | rate routes (max) [″/s] |"
    ]
    lines += ["|---|---:|---:|---:|---:|"]
    for name, _, _ in PARAMETER_SETS:
        rs = [s for n, _, s, _ in rows if n == name]

        def worst(key: str, rs: list[dict[str, float]] = rs) -> float:
            return max(r[key] for r in rs)

        lines.append(
            f"| {name} | {worst('bias_settle_5pct_s'):.2f} | {worst('bias_rms_rel_pct'):.2f} | "
            f"{worst('att_rms_route_arcsec'):.3f} | {worst('rate_rms_route_arcsec_s'):.3f} |"
        )
    lines.append("| **paper §9** | restored at 60 | ≈ 1 | — | — |")
    if mekf:
        lines += ["", "Ratios SINS / MEKF on the same data (median over all runs):", ""]
        rb = np.median([s["bias_rms_rel_pct"] / m["bias_rms_rel_pct"] for _, _, s, m in rows if m])
        ra = np.median([s["att_rms_route_arcsec"] / m["att_rms_route_arcsec"] for _, _, s, m in rows if m])
        rbs = [s["bias_rms_rel_pct"] / m["bias_rms_rel_pct"] for _, _, s, m in rows if m]
        ras = [s["att_rms_route_arcsec"] / m["att_rms_route_arcsec"] for _, _, s, m in rows if m]
        lines += [
            f"- bias RMS: {rb:.2f} (goal ≤ 1.10; per run {min(rbs):.2f}–{max(rbs):.2f})",
            f"- attitude RMS on routes: {ra:.2f} (goal ≤ 1.20; per run {min(ras):.2f}–{max(ras):.2f})",
            "- maneuvers: the SINS takes no AS correction above 0.5 °/s (paper §7), the MEKF uses every "
            "valid AS sample, hence its smaller maneuver errors.",
        ]
    else:
        lines += ["", "MEKF not available in this build (astrosins.baselines): no ratios."]
    lines += [
        "",
        "## Integration drift (noise-free, pure inertial from the true attitude, the paper's 240 s motion; "
        "measured here by `accuracy_paper.drift_rows`)",
        "",
        "| integration | max, 32 Hz [″] | end, 32 Hz [″] | max, 64 Hz [″] | end, 64 Hz [″] |",
        "|---|---:|---:|---:|---:|",
    ]
    lines += [f"| {name} | " + " | ".join(f"{x:.2g}" for x in v) + " |" for name, *v in drift_rows()]
    lines += [
        "",
        "The paper: ≤ 0.00025″ in 720 s at 64 Hz on its own motion. Against analytic coning and the two-sample "
        "algorithm: `cargo test --release -p astrosins-core --test val_sins_integration -- --nocapture`.",
        "",
    ]
    if args.sweep_sg:
        lines += sg_sweep(min(args.seeds, 3))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
