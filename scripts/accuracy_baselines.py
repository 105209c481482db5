"""Regenerates docs/accuracy-baselines.md: the analytic bound against the Riccati solution, the MEKF
and the RTS smoother against the bound (Monte Carlo on constant-rate passes, several parameter sets
and seeds), their consistency (NEES, NIS), and — when the simulator is installed — the estimators
side by side on the paper's scenario.

    .venv/bin/python scripts/accuracy_baselines.py --out docs/accuracy-baselines.md
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import chi2

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the analytic constant-rate pass of the tests

from astrosins import attitude as att  # noqa: E402
from astrosins import baselines as bl  # noqa: E402
from astrosins import compare  # noqa: E402
from astrosins.telemetry import SensorNoise  # noqa: E402
from astrosins.units import RAD_PER_ARCSEC  # noqa: E402
from ut_baselines_support import constant_rate_pass  # noqa: E402

BOUND_CASES = [
    # label, σ_n ["], σ_v ["/√s], σ_u ["/s^1.5], Δt [s]
    ("paper default (0.013″/incr.)", 0.33, 0.013 * 32**0.5, 1e-4, 0.25),
    ("DESIGN §7 (0.02″/incr.)", 0.33, 0.02 * 32**0.5, 1e-4, 0.25),
    ("coarse AS, MEMS gyro, 1 Hz", 10.0, 5.0, 0.05, 1.0),
    ("gyro-noise dominated", 1.0, 6.0, 0.1, 0.25),
    ("RRW dominated, 0.1 Hz", 2.0, 1e-3, 0.5, 10.0),
    (
        "C&J example gyro, 17.9″ AS, 1 Hz",
        8.7e-5 / RAD_PER_ARCSEC,
        10**0.5 * 1e-7 / RAD_PER_ARCSEC,
        10**0.5 * 1e-10 / RAD_PER_ARCSEC,
        1.0,
    ),
]

MC_SETS = [
    # label, gyro noise per 1/32 s increment ["], AS noise ["], body rate [°/s], bias ["/s]
    ("design-0.02", 0.02, 0.33, (0.2, -0.25, 0.1), (1.0, -0.8, 0.3)),
    ("paper-0.013", 0.013, 0.33, (0.1, 0.3, -0.2), (1.0, -0.8, 0.3)),
    ("noisy-gyro", 0.06, 0.25, (-0.4, 0.1, 0.3), (-2.0, 0.5, 1.5)),
    ("coarse-AS", 0.03, 1.0, (0.0, 0.0, 0.5), (0.2, 3.0, -1.0)),
]


def bound_table() -> list[str]:
    lines = [
        "| case | σ_n [″] | σ_v [″/√s] | σ_u [″/s^1.5] | Δt [s] | attitude post / pre / mean [″] "
        "| bias post / pre [″/s] | max rel. diff. vs Riccati | Riccati iterations |",
        "|---|---:|---:|---:|---:|---|---|---:|---:|",
    ]
    for label, sn, sv, su, dt in BOUND_CASES:
        f = bl.farrenkopf(sn * RAD_PER_ARCSEC, sv * RAD_PER_ARCSEC, su * RAD_PER_ARCSEC, dt)
        r = bl.riccati_steady_state(sn * RAD_PER_ARCSEC, sv * RAD_PER_ARCSEC, su * RAD_PER_ARCSEC, dt)
        diff = 0.0
        for key in ("cov_post", "cov_pre"):
            a, b = np.asarray(f[key]), np.asarray(r[key])
            diff = max(diff, float(np.max(np.abs(a - b) / np.abs(b))))
        lines.append(
            f"| {label} | {sn:.3g} | {sv:.3g} | {su:.3g} | {dt:g} | "
            f"{f['attitude_post_rad'] / RAD_PER_ARCSEC:.4g} / {f['attitude_pre_rad'] / RAD_PER_ARCSEC:.4g} / "
            f"{f['attitude_mean_rad'] / RAD_PER_ARCSEC:.4g} | "
            f"{f['bias_post_rad_s'] / RAD_PER_ARCSEC:.3g} / {f['bias_pre_rad_s'] / RAD_PER_ARCSEC:.3g} | "
            f"{diff:.1e} | {r['iterations']} |"
        )
    return lines


def mc_table(runs: int, duration_s: float) -> list[str]:
    lines = [
        f"{runs} runs per set (seeds 0…{runs - 1} offset per set), {duration_s:.0f} s at 32 Hz gyro / 4 Hz AS, "
        "errors after 10 attitude-loop time constants (≥ 20 s). Attitude figures are RMS per axis.",
        "",
        "| set | bound post [″] | MEKF post [″] | ratio | bound mean [″] | MEKF all rows [″] | ratio "
        "| NEES/6 (in 95 % band) | attitude NEES/3 (in band) | NIS/3 (in band) | smoother [″] | smoother / MEKF "
        "| smoother NEES/3 |",
        "|---|---:|---:|---:|---:|---:|---:|---|---|---|---:|---:|---:|",
    ]
    for label, gn, sn, w, b in MC_SETS:
        to_s = 0.25
        s_v = gn * math.sqrt(32.0) * math.sqrt(to_s) / sn
        t_from = max(20.0, 20.0 * to_s / s_v)
        noise = SensorNoise(gn * RAD_PER_ARCSEC * math.sqrt(32.0), 1e-4 * RAD_PER_ARCSEC, sn * RAD_PER_ARCSEC)
        bound = bl.bound_for(noise, to_s)
        e_post, e_all, e_sm, n6, n3, nis, ns3 = [], [], [], [], [], [], []
        for k in range(runs):
            tel = constant_rate_pass(
                7919 * (1 + MC_SETS.index((label, gn, sn, w, b))) + k,
                duration_s=duration_s,
                omega_deg_s=w,
                bias_arcsec_s=b,
                gyro_noise_arcsec=gn,
                star_noise_arcsec=sn,
            )
            assert tel.truth is not None
            # Rows at every gyro sample: the interval-RMS columns need them (default rows are at Tp = To).
            tq = tel.gyro.tq_s
            res = bl.run_mekf_detailed(tel.gyro, tel.star, noise=noise, output_period_s=tq)
            sm = bl.run_mekf_detailed(tel.gyro, tel.star, noise=noise, output_period_s=tq, smooth=True)
            est = res.estimate
            post = np.isin(np.round(est.t * 32), np.round(tel.star.t * 32)) & (est.t >= t_from)
            late = est.t >= t_from
            dth = att.attitude_error(est.q, tel.truth.q)
            x = np.hstack([dth, np.asarray(tel.meta.bias_rad_s) - est.bias])
            p = res.cov
            n6.append(np.einsum("ni,ni->n", x[post], np.linalg.solve(p[post], x[post][..., None])[..., 0]))
            n3.append(np.einsum("ni,ni->n", x[post, :3], np.linalg.solve(p[post, :3, :3], x[post, :3, None])[..., 0]))
            used = (res.outcome == "accepted") & (tel.star.t >= t_from)
            nis.append(res.nis[used])
            e_post.append(dth[post])
            e_all.append(dth[late])
            ds = att.attitude_error(sm.estimate.q, tel.truth.q)
            e_sm.append(ds[late])
            ns3.append(
                np.einsum("ni,ni->n", ds[late], np.linalg.solve(sm.cov[late, :3, :3], ds[late][..., None])[..., 0])
            )
        a6, a3 = np.mean(n6, axis=0), np.mean(n3, axis=0)
        m = min(len(v) for v in nis)
        an = np.mean([v[:m] for v in nis], axis=0)

        def inband(series: np.ndarray, dof: int) -> float:
            lo, hi = chi2.ppf(0.025, dof * runs) / runs, chi2.ppf(0.975, dof * runs) / runs
            return 100.0 * float(np.mean((series >= lo) & (series <= hi)))

        def rms(v: list[np.ndarray]) -> float:
            return float(np.sqrt(np.mean(np.concatenate(v) ** 2))) / RAD_PER_ARCSEC

        rp, ra, rs = rms(e_post), rms(e_all), rms(e_sm)
        bp, bm = bound["attitude_post_rad"] / RAD_PER_ARCSEC, bound["attitude_mean_rad"] / RAD_PER_ARCSEC
        lines.append(
            f"| {label} | {bp:.4f} | {rp:.4f} | {rp / bp:.3f} | {bm:.4f} | {ra:.4f} | {ra / bm:.3f} "
            f"| {np.mean(a6) / 6:.3f} ({inband(a6, 6):.0f} %) | {np.mean(a3) / 3:.3f} ({inband(a3, 3):.0f} %) "
            f"| {np.mean(an) / 3:.3f} ({inband(an, 3):.0f} %) | {rs:.4f} | {rs / ra:.3f} "
            f"| {np.mean(np.concatenate(ns3)) / 3:.3f} |"
        )
    return lines


def scenario_table(seeds: list[int]) -> list[str]:
    try:
        from astrosins.config import EstimatorConfig, calibration_from_telemetry, noise_from_telemetry
        from astrosins.simulate import simulate  # type: ignore[import-not-found,unused-ignore]
    except ImportError:
        return ["The simulator (`astrosins.simulate`) is not installed in this build: section skipped."]
    keys = list(compare.COMPARE_COLUMNS)
    acc: dict[str, list[list[float]]] = {}
    for seed in seeds:
        tel = simulate(None, seed=seed)
        conf = EstimatorConfig(noise=noise_from_telemetry(tel))
        cal = calibration_from_telemetry(tel)
        for row in compare.compare(tel, config=conf, calibration=cal):
            acc.setdefault(row["method"], []).append([row[k] for k in keys])
    lines = [
        f"The paper's scenario (`astrosins.simulate.simulate(None, seed=s)`, seeds {seeds[0]}…{seeds[-1]}), "
        "each estimator tuned with the simulated sensor noise and given the true calibration (m, Δ) — "
        "median (min–max) over the seeds. Attitude and rate figures are RMS of the error *norm* "
        "(`metrics.summary`: √3 × the per-axis RMS); rates: the one rate filter of `astrosins.rates` plus each "
        "estimator's b̂, causal for the MEKF rows, centred for the smoother and the SINS (both for each: "
        "[accuracy-paper.md](accuracy-paper.md)). "
        "*bound* = Farrenkopf's interval RMS × √3 for the same noise; the MEKF's route figure includes the "
        "start-up transient at the beginning of M1 (after 20 s it sits at the bound, §3).",
        "",
        "| figure | " + " | ".join(acc) + " |",
        "|---|" + "---:|" * len(acc),
    ]
    for i, k in enumerate(keys):
        cols = [np.asarray([r[i] for r in rows]) for rows in acc.values()]
        vals = [_median_spread(c[np.isfinite(c)]) if np.isfinite(c).any() else "—" for c in cols]
        lines.append(f"| {compare.COMPARE_COLUMNS[k]} | " + " | ".join(vals) + " |")
    return lines


def _median_spread(v: np.ndarray) -> str:
    """Median (min–max), 4 significant digits."""
    return f"{np.median(v):.4g} ({np.min(v):.4g}–{np.max(v):.4g})"


def sim_constant_rate_table(runs: int) -> list[str]:
    try:
        from astrosins.config import calibration_from_telemetry, noise_from_telemetry
        from astrosins.simulate import simulate  # type: ignore[import-not-found,unused-ignore]
        from val_baselines_sim import constant_rate_scenario
    except ImportError:
        return ["The simulator (`astrosins.simulate`) is not installed in this build: section skipped."]
    lines = [
        f"`astrosins.simulate` on the paper's scenario with its segments replaced by one 240 s `strip` "
        f"(constant body rate; tests/val_baselines_sim.py), {runs} seeds, true calibration applied, "
        "errors right after the AS updates, t ≥ 20 s, RMS per axis:",
        "",
        "| rate [°/s] | noise per increment [″] | bound post [″] | MEKF [″] | ratio | NIS/3 "
        "| smoother (all rows) [″] |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for rate, gn in (((0.02, 0.35, 0.05), 0.02), ((0.3, -0.2, 0.1), 0.013), ((0.0, 0.1, 0.45), 0.05)):
        text = constant_rate_scenario(rate, gn)
        e, es, nis = [], [], []
        noise = None
        for k in range(runs):
            tel = simulate(text, seed=9000 + 13 * k)
            assert tel.truth is not None
            noise = noise_from_telemetry(tel)
            cal = calibration_from_telemetry(tel)
            tq = tel.gyro.tq_s
            res = bl.run_mekf_detailed(tel.gyro, tel.star, noise=noise, calibration=cal, output_period_s=tq)
            sm = bl.run_mekf_detailed(tel.gyro, tel.star, noise=noise, calibration=cal, output_period_s=tq, smooth=True)
            est = res.estimate
            q_true = tel.truth.q[1:]  # truth rows: t = 0 and every gyro time
            post = np.isin(np.round(est.t * 32), np.round(tel.star.t * 32)) & (est.t >= 20.0)
            e.append(att.attitude_error(est.q, q_true)[post])
            es.append(att.attitude_error(sm.estimate.q, q_true)[est.t >= 20.0])
            nis.append(res.nis[res.outcome == "accepted"])
        assert noise is not None
        b = bl.bound_for(noise, 0.25)["attitude_post_rad"] / RAD_PER_ARCSEC
        r = float(np.sqrt(np.mean(np.concatenate(e) ** 2))) / RAD_PER_ARCSEC
        rs = float(np.sqrt(np.mean(np.concatenate(es) ** 2))) / RAD_PER_ARCSEC
        lines.append(
            f"| {rate} | {gn} | {b:.4f} | {r:.4f} | {r / b:.3f} | {np.mean(np.concatenate(nis)) / 3:.3f} | {rs:.4f} |"
        )
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "accuracy-baselines.md")
    ap.add_argument("--runs", type=int, default=24)
    ap.add_argument("--duration", type=float, default=240.0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    body = [
        "# Baselines: accuracy (generated)",
        "",
        "Generated by `.venv/bin/python scripts/accuracy_baselines.py --out docs/accuracy-baselines.md` "
        f"on {platform.machine()} / Python {platform.python_version()}. Do not edit by hand. Method and "
        "formulas: [baselines.md](baselines.md).",
        "",
        "## 1. Farrenkopf's closed form against the Riccati fixed point",
        "",
        *bound_table(),
        "",
        "## 2. MEKF and RTS smoother against the bound (constant-rate passes, Monte Carlo)",
        "",
        *mc_table(args.runs, args.duration),
        "",
        "*post* = rows right after an AS update (the bound's post-update σ); *all rows* = every gyro-rate "
        "output (the interval-averaged σ). 95 % bands: scipy.stats.chi2 of runs × dof, divided by runs.",
        "",
        "## 3. The simulator: constant-rate route scenario",
        "",
        *sim_constant_rate_table(args.runs),
        "",
        "## 4. The paper's scenario, every estimator",
        "",
        *scenario_table([1, 2, 3, 4, 5]),
        "",
        f"Generation took {time.perf_counter() - t0:.1f} s.",
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(body))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
