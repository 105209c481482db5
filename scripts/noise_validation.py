"""Noise learned from the telemetry against the simulator's truth, and the estimators run with it
against the same estimators told the true noise. Writes the tables of docs/telemetry.md between
its markers.

    .venv/bin/python scripts/noise_validation.py --seeds 4 --out docs/telemetry.md

Tolerances come from each estimate's own error: the ARW within t(7, 0.995) = 3.50 batch-means
standard errors (99 %), each star σ within 3 standard errors of its χ² EDF (99.7 %).
"""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

import numpy as np
import scipy.stats

from astrosins import characterize as ch
from astrosins import estimate, metrics, simulate
from astrosins.baselines import heads_from_meta, merge_heads
from astrosins.config import EstimatorConfig, noise_from_telemetry
from astrosins.telemetry import SensorNoise, Telemetry

A = ch.RAD_PER_ARCSEC
T99 = float(scipy.stats.t.ppf(0.995, ch.BATCHES - 1))
Z_STAR = 3.0
BEGIN, END = "<!-- noise-validation:begin -->", "<!-- noise-validation:end -->"
#: (scenario, star σ of the combined AS ["] or None = the scenario's, gyro σ per increment ["] or None)
CASES = [
    ("paper", None, None),
    ("paper", 2.0, 0.005),
    ("paper", 5.0, 0.1),
    ("agile", None, None),
    ("agile", 0.3, 0.1),
    ("agile", 2.0, 0.005),
]
BASE_STAR = {"paper": 0.33, "agile": None}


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


def star_stream(tel: Telemetry, scenario: str):  # type: ignore[no-untyped-def]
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
    from dataclasses import replace

    n = noise_from_telemetry(tel)
    heads = tuple((i, h.q_bh, h.noise_arcsec) for i, h in heads_from_meta(tel.meta).items())
    gain = max([h.rate_noise_gain_per_deg_s for h in tel.meta.heads] + [0.0])
    return replace(n, star_heads=heads, star_rate_noise_gain_per_deg_s=float(gain))


def run(seeds: int) -> tuple[list[str], list[str]]:
    noise_rows, acc_rows = [], []
    for scenario, star, gyro in CASES:
        tel0 = simulate.simulate(scenario)
        ov = overrides(tel0, scenario, star, gyro)
        z_arw, z_star, ratios = [], [], {"sins": [], "mekf": []}
        arw_true = star_true = 0.0
        for seed in range(1, seeds + 1):
            tel = simulate.simulate(scenario, seed=seed, overrides=ov)
            res = ch.characterize(tel.gyro, star_stream(tel, scenario))
            f = res.gyro.combined.fit  # type: ignore[union-attr]
            truth = noise_from_telemetry(tel)
            arw_true, star_true = truth.arw_rad_rt_s / A, truth.star_noise_rad / A
            z_arw.append((f.arw_rad_rt_s - truth.arw_rad_rt_s) / f.sigma[1])
            st = star_truth(tel, scenario)
            for h in res.heads:
                for s, e, t in zip(h.principal_sigma_rad, h.principal_edf, st[h.head], strict=True):
                    z_star.append((s - t) / (s / math.sqrt(2 * e)))
            tn = true_noise(tel)
            # Each estimator with the noise learned from the stream it is given (as a user would).
            learned = {"mekf": res.noise, "sins": res.noise if scenario == "paper" else ch.learned_noise(tel)}
            for m in ratios:
                ratios[m].append(route_rms(m, tel, learned[m], scenario) / route_rms(m, tel, tn, scenario))
        za, zs = np.abs(z_arw), np.abs(z_star)
        label = f"{scenario}, star {star if star is not None else star_true:.3g}″, gyro " + (
            f"{gyro:g}″/incr." if gyro is not None else "scenario's"
        )
        noise_rows.append(
            f"| {label} | {arw_true:.4g} | {za.max():.2f} | {'pass' if za.max() <= T99 else 'FAIL'} | "
            f"{len(zs)} | {zs.max():.2f} | {'pass' if zs.max() <= Z_STAR else 'FAIL'} |"
        )
        acc_rows.append(
            f"| {label} | {np.median(ratios['sins']):.3f} | {max(ratios['sins']):.3f} | "
            f"{np.median(ratios['mekf']):.3f} | {max(ratios['mekf']):.3f} |"
        )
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
            f"own standard error; tolerance {T99:.2f} for the ARW (batch means, t with {ch.BATCHES - 1} dof, 99 %), "
            f"{Z_STAR:g} for each star σ (χ² EDF, 99.7 %).",
            "",
            "| case | ARW truth [″/√s] | ARW max \\|z\\| | ARW | star σ checked | star max \\|z\\| | star |",
            "|---|---:|---:|---|---:|---:|---|",
            *noise_rows,
            "",
            "Route attitude RMS with the learned noise over the same estimator told the true noise (SINS on the "
            "combined AS stream; MEKF on the combined stream (paper) or the heads interleaved with per-head noise "
            "(agile)):",
            "",
            "| case | SINS median | SINS worst | MEKF median | MEKF worst |",
            "|---|---:|---:|---:|---:|",
            *acc_rows,
        ]
    )
    text = a.out.read_text()
    new = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), BEGIN + "\n" + table + "\n" + END, text, flags=re.S)
    a.out.write_text(new)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
