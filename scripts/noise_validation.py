"""Noise learned from the telemetry against the simulator's truth, and the estimators run with it
against the same estimators told the true noise. Writes the tables of docs/telemetry.md between
its markers.

    .venv/bin/python scripts/noise_validation.py --seeds 4 --out docs/telemetry.md

Tolerances come from each estimate's own error: the gyro ARW (the spectral floor the estimators
use) within Z_TOL = 3.29 of its derived standard error (99.9 % two-sided, normal), each star σ
within 3.29 standard errors of its χ² EDF (principal variances the data cannot tell apart are
pooled and counted once). Beside them, the Allan deviation's N over the truth (what wheel jitter and
motion do to it). Estimators: the route attitude RMS with the learned noise over that with the true
noise, and (K true) with the learned noise but the true rate random walk, which the pass cannot
resolve (docs/telemetry.md).
"""

from __future__ import annotations

import argparse
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import scipy.stats

from astrosins import characterize as ch
from astrosins import estimate, metrics, simulate
from astrosins.baselines import heads_from_meta, merge_heads
from astrosins.config import EstimatorConfig, noise_from_telemetry
from astrosins.telemetry import SensorNoise, StarData, Telemetry

A = ch.RAD_PER_ARCSEC
Z_TOL = float(scipy.stats.norm.ppf(0.9995))
BEGIN, END = "<!-- noise-validation:begin -->", "<!-- noise-validation:end -->"
#: (scenario, star σ ["]: the combined AS (paper) or each head's cross-boresight σ scaled so the
#: combined stream has it (agile), or None = the scenario's; gyro σ per increment ["] or None)
CASES = [
    ("paper", None, None),
    ("paper", 2.0, 0.005),
    ("paper", 5.0, 0.1),
    ("paper", 0.3, 0.1),
    ("agile", None, None),
    ("agile", 0.3, 0.1),
    ("agile", 2.0, 0.005),
    ("agile", 5.0, 0.02),
    ("agile-jitter", None, None),
    ("agile-jitter", 0.3, 0.005),
    ("agile-jitter", 5.0, 0.1),
]
METHODS = ("sins", "mekf")


def overrides(tel0: Telemetry, scenario: str, star: float | None, gyro: float | None) -> dict[str, object]:
    ov: dict[str, object] = {}
    if star is not None:
        k = star / (tel0.meta.star_noise_rad / A)
        for i, h in enumerate(tel0.meta.heads):
            ov[f"star.head[{i}].cross_boresight_noise_arcsec"] = h.cross_boresight_noise_rad / A * k
            ov[f"star.head[{i}].about_boresight_noise_arcsec"] = h.about_boresight_noise_rad / A * k
    if gyro is not None:
        tq = float(tel0.meta.tq_s or 0.0)
        if scenario == "paper":
            ov["gyro.noise_arcsec_per_increment"] = gyro
        else:
            ov["gyro.arw_arcsec_rt_s"] = gyro / math.sqrt(tq)
    return ov


def star_stream(tel: Telemetry, scenario: str) -> StarData:
    """The paper's combined (isotropic, always valid) AS stream; agile: its heads interleaved."""
    return tel.star if scenario == "paper" else merge_heads(tel.star_heads)


def star_truth(tel: Telemetry, scenario: str) -> dict[int, np.ndarray]:
    if scenario == "paper":
        return {-1: np.full(3, tel.meta.star_noise_rad)}
    return {
        i: np.sort([h.cross_boresight_noise_rad, h.cross_boresight_noise_rad, h.about_boresight_noise_rad])
        for i, h in enumerate(tel.meta.heads)
    }


def route_rms(method: str, tel: Telemetry, noise: SensorNoise, scenario: str) -> float:
    star = tel.star if method == "sins" else star_stream(tel, scenario)
    est = estimate.run(method, tel.gyro, star, config=EstimatorConfig(noise=noise))
    return metrics.summary(est, tel)["att_rms_route_arcsec"]


def true_noise(tel: Telemetry) -> SensorNoise:
    n = noise_from_telemetry(tel)
    heads = tuple((i, h.q_bh, h.noise_arcsec) for i, h in heads_from_meta(tel.meta).items())
    gain = max([h.rate_noise_gain_per_deg_s for h in tel.meta.heads] + [0.0])
    return replace(n, star_heads=heads, star_rate_noise_gain_per_deg_s=float(gain))


def star_z(res: ch.Characterization, truth: dict[int, np.ndarray]) -> list[float]:
    """z of each distinct learned principal σ (pooled ones once) against the truth's."""
    out = []
    for h in res.heads:
        seen: set[float] = set()
        for s, e, t in zip(h.principal_sigma_rad, h.principal_edf, truth[h.head], strict=True):
            if float(s) in seen:
                continue
            seen.add(float(s))
            out.append((s - t) / (s / math.sqrt(2 * e)))
    return out


def run(seeds: int) -> tuple[list[str], list[str]]:
    noise_rows, acc_rows = [], []
    for scenario, star, gyro in CASES:
        tel0 = simulate.simulate(scenario)
        ov = overrides(tel0, scenario, star, gyro)
        z_arw, allan, z_star = [], [], []
        ratios: dict[str, list[float]] = {k: [] for k in ("sins", "mekf", "sins K", "mekf K")}
        arw_true = star_true = 0.0
        for seed in range(1, seeds + 1):
            tel = simulate.simulate(scenario, seed=seed, overrides=ov)
            res = ch.characterize(tel.gyro, star_stream(tel, scenario))
            assert res.gyro is not None and res.gyro.floor is not None
            f = res.gyro.floor
            truth = noise_from_telemetry(tel)
            arw_true, star_true = truth.arw_rad_rt_s / A, truth.star_noise_rad / A
            z_arw.append((f.arw_rad_rt_s - truth.arw_rad_rt_s) / f.arw_sigma_rad_rt_s)
            allan.append(res.gyro.combined.fit.arw_rad_rt_s / truth.arw_rad_rt_s)
            z_star += star_z(res, star_truth(tel, scenario))
            tn = true_noise(tel)
            # Each estimator with the noise learned from the stream it is given (as a user would).
            learned = {"mekf": res.noise, "sins": res.noise if scenario == "paper" else ch.learned_noise(tel)}
            for m in METHODS:
                base = route_rms(m, tel, tn, scenario)
                ratios[m].append(route_rms(m, tel, learned[m], scenario) / base)
                k_true = replace(learned[m], rrw_rad_s_rt_s=tn.rrw_rad_s_rt_s)
                ratios[f"{m} K"].append(route_rms(m, tel, k_true, scenario) / base)
        za, zs = np.abs(z_arw), np.abs(z_star)
        label = f"{scenario}, star {star if star is not None else star_true:.3g}″, gyro " + (
            f"{gyro:g}″/incr." if gyro is not None else "scenario's"
        )
        noise_rows.append(
            f"| {label} | {arw_true:.4g} | {za.max():.2f} | {'pass' if za.max() <= Z_TOL else 'FAIL'} | "
            f"{min(allan):.2f}–{max(allan):.2f} | {len(zs)} | {zs.max():.2f} | "
            f"{'pass' if zs.max() <= Z_TOL else 'FAIL'} |"
        )
        acc = " | ".join(
            f"{np.median(ratios[k]):.3f} | {max(ratios[k]):.3f}" for k in ("sins", "sins K", "mekf", "mekf K")
        )
        acc_rows.append(f"| {label} | {acc} |")
        print(noise_rows[-1], flush=True)
        print(acc_rows[-1], flush=True)
    return noise_rows, acc_rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--out", type=Path, default=Path("docs/telemetry.md"))
    a = ap.parse_args()
    noise_rows, acc_rows = run(a.seeds)
    table = "\n".join(
        [
            f"Seeds 1–{a.seeds} per row (`{Path(__file__).name} --seeds {a.seeds}`). |z|: error over the estimate's "
            f"own standard error; tolerance {Z_TOL:.2f} (99.9 % two-sided) for the ARW of the spectral floor (derived "
            "interval) and for each star σ (χ² EDF; principal σ pooled by the test of equal roots counted once). "
            "Allan/truth: the motion-removed Allan deviation's N over the truth, min–max over the seeds.",
            "",
            "| case | ARW truth [″/√s] | ARW max \\|z\\| | ARW | Allan/truth | star σ checked "
            "| star max \\|z\\| | star |",
            "|---|---:|---:|---|---:|---:|---:|---|",
            *noise_rows,
            "",
            "Route attitude RMS with the learned noise over the same estimator told the true noise, median and worst "
            "seed (SINS on the combined AS stream; MEKF on the combined stream (paper) or the heads interleaved with "
            "per-head noise (agile)); *K true*: the learned noise with the true rate random walk:",
            "",
            "| case | SINS median | SINS worst | SINS K true median | worst | MEKF median | MEKF worst "
            "| MEKF K true median | worst |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
            *acc_rows,
        ]
    )
    text = a.out.read_text()
    new = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), BEGIN + "\n" + table + "\n" + END, text, flags=re.S)
    a.out.write_text(new)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
