"""The rate table of docs/accuracy-paper.md and docs/baselines.md (blocks ``rates`` and
``baselines-rates`` of scripts/accuracy_paper.py): every estimator's rate, causal and centred, beside
the raw gyro at the same latency, the MEKF core's own rate and the paper scheme's cubic."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from accuracy_common import SETS, Runs, calibrated_increments, numpy_mekf_estimate, spread

from astrosins import metrics, rates
from astrosins.config import EstimatorConfig, calibration_from_telemetry, noise_from_telemetry
from astrosins.estimate import run
from astrosins.sins import SinsConfig, run_sins
from astrosins.telemetry import Calibration, EstimateData, Telemetry
from astrosins.units import ARCSEC_PER_RAD


def mekf_core_rate(tel: Telemetry, est: EstimateData, cal: Calibration) -> EstimateData:
    """What the MEKF core reports as its rate: the calibrated interval mean extrapolated half a step,
    (1.5 a_k − 0.5 a_{k−1})/Tq + b̂ (correct/mekf.rs), for the comparison."""
    inc = calibrated_increments(tel, cal)
    k = np.searchsorted(tel.gyro.t, est.t - 1e-7)
    w = (1.5 * inc[k] - 0.5 * inc[np.maximum(k - 1, 0)]) / tel.gyro.tq_s
    return replace(est, omega=w + est.bias)


def block_rates(runs: Runs) -> str:
    if "rates" not in runs.cache:
        runs.cache["rates"] = _rates_table(runs)
    return str(runs.cache["rates"])


def _rates_table(runs: Runs) -> str:
    out = [
        "Rate error RMS (norm) [″/s] on routes and maneuvers, the true calibration, median (min–max) over "
        f"{runs.seeds} seeds. Every row but the core's and `sins-paper`'s uses the one rate filter "
        "(`astrosins.rates`: SG derivative of the accumulated angle at the gyro nodes, order 3; causal ≈ 0.75 s, "
        "centred ≈ 0.5 s) plus the estimator's own b̂, so rows of one latency differ by b̂ only. "
        "*raw gyro*: calibrated increments over Tq + the MEKF's b̂: the last one at its interval's end (latency 0, "
        "a Tq/2 lag), or the mean of the two around t (latency Tq); *noise of one increment*: what the raw gyro "
        "has at its interval's middle (Tq/2 late). The 5- and 9-sample rows: the same filter with short windows "
        "(the jitter scenario's tones of 1.7–12.5 Hz are smoothed away by the default windows).",
    ]
    for i in (0, 2, 3):
        res: dict[str, list[tuple[float, float]]] = {}

        def add(key: str, est: EstimateData, tel: Telemetry, res: dict[str, list[tuple[float, float]]] = res) -> None:
            s = metrics.summary(est, tel)
            res.setdefault(key, []).append((s["rate_rms_route_arcsec_s"], s["rate_rms_maneuver_arcsec_s"]))

        for seed in runs.seed_list(i):
            tel = runs.tel(i, seed)
            cal = calibration_from_telemetry(tel)
            conf = EstimatorConfig(noise=noise_from_telemetry(tel))
            tp = float(tel.meta.tp_s)
            raw_sigma = math.sqrt(3.0) * float(tel.meta.gyro_noise_rad) / float(tel.meta.tq_s) * ARCSEC_PER_RAD
            res.setdefault("noise of one increment, √3·σ_δ/Tq", []).append((raw_sigma, raw_sigma))
            est = {
                m: run(m, tel.gyro, tel.star, config=conf, calibration=cal) for m in ("mekf", "mekf-gated", "smoother")
            }
            inc = calibrated_increments(tel, cal)
            last = inc[np.searchsorted(tel.gyro.t, est["mekf"].t - 1e-7)] / tel.gyro.tq_s
            add("raw gyro, latency 0 (last increment / Tq)", replace(est["mekf"], omega=last + est["mekf"].bias), tel)
            two = rates.with_node_rate(est["mekf"], tel.gyro, cal, causal=False, window=3, order=0)
            add("raw gyro, latency Tq (the two increments around t / 2Tq)", two, tel)
            add("MEKF core rate (interval mean + half-step extrapolation)", mekf_core_rate(tel, est["mekf"], cal), tel)
            s_cfg = SinsConfig(tp_s=tp)
            add(
                "sins, causal (mode = realtime)",
                run(
                    "sins",
                    tel.gyro,
                    tel.star,
                    config=replace(conf, sins={"tp_s": tp, "mode": "realtime"}),
                    calibration=cal,
                ),
                tel,
            )
            add(
                "sins, centred (smoothed mode)",
                run_sins(tel.gyro, tel.star, s_cfg, noise=conf.noise, calibration=cal),
                tel,
            )
            add(
                "sins-paper (cubic of the SG-filtered increments)",
                run("sins-paper", tel.gyro, tel.star, config=replace(conf, sins={"tp_s": tp}), calibration=cal),
                tel,
            )
            for m in ("mekf", "mekf-gated", "smoother"):
                add(f"{m}, causal", rates.with_node_rate(est[m], tel.gyro, cal, causal=True), tel)
                add(f"{m}, centred", rates.with_node_rate(est[m], tel.gyro, cal, causal=False), tel)
            for w, causal in ((9, True), (5, False)):
                kind = "causal" if causal else "centred"
                short = rates.with_node_rate(est["mekf"], tel.gyro, cal, causal=causal, window=w)
                add(f"mekf, {kind}, {w}-sample window", short, tel)
            if i == 0:
                npm = numpy_mekf_estimate(tel, cal)
                add("numpy-mekf (tests), causal", npm, tel)
                add("numpy-mekf (tests), centred", rates.with_node_rate(npm, tel.gyro, cal, causal=False), tel)
        out += ["", f"**{SETS[i][0]}**", "", "| rate | routes [″/s] | maneuvers [″/s] |", "|---|---:|---:|"]
        for key, v in res.items():
            out.append(f"| {key} | {spread([x[0] for x in v], '{:.3f}')} | {spread([x[1] for x in v], '{:.3f}')} |")
    return "\n".join(out)
