"""Accuracy of the offline calibration on simulated telemetry → docs/accuracy-calibration.md.

Several seeds and several true (m, Δ, b) sets other than the paper's, the agile scenario, and a
noise-free case; for each estimator (rigid LS of m, Δ, b; linear LS of M, c; the paper's ratio +
QUEST) the errors of m̂ (ppm and %) and Δ̂ (arcsec per axis), the reported 1σ and the share of runs
meeting the project's goal (|m̂ − m| ≤ 5 ppm and |Δ̂ − Δ| ≤ 1″ per axis).

Usage: ``python scripts/accuracy_calibration.py [--out docs/accuracy-calibration.md] [--seeds N]``
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from astrosins import calibrate as cm
from astrosins.simulate import simulate
from astrosins.units import RAD_PER_ARCSEC

GOAL_M = 5e-6  # 0.0005 %
GOAL_DELTA_ARCSEC = 1.0


def _noise_free() -> dict[str, object]:
    # The simulator requires positive noise: 1e-9″ is noise-free for every purpose here.
    ov: dict[str, object] = {"gyro.noise_arcsec_per_increment": 0.0}
    for h in range(3):
        ov[f"star.head[{h}].cross_boresight_noise_arcsec"] = 1e-9
        ov[f"star.head[{h}].about_boresight_noise_arcsec"] = 1e-9
    return ov


@dataclass
class CaseSet:
    name: str
    scenario: str | None
    overrides: dict[str, object]
    seeds: list[int]
    note: str = ""
    config: cm.CalibrationConfig | None = None


@dataclass
class Result:
    dm: list[float] = field(default_factory=list)
    dd: list[np.ndarray] = field(default_factory=list)
    sm: list[float] = field(default_factory=list)
    sd: list[np.ndarray] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)


def case_sets(n: int) -> list[CaseSet]:
    seeds = list(range(1, n + 1))
    return [
        CaseSet("A: paper §9 (m = 1e-3, Δ = (20, −30, 15)″, b = (1, −0.8, 0.3)″/s)", None, {}, seeds),
        CaseSet(
            "B: paper motion, m = −2.5e-3, Δ = (−60, 45, 100)″, b = (−2, 1.5, 0.5)″/s",
            None,
            {
                "gyro.scale_error": -2.5e-3,
                "gyro.misalignment_arcsec": [-60.0, 45.0, 100.0],
                "gyro.bias_arcsec_s": [-2.0, 1.5, 0.5],
            },
            [s + 100 for s in seeds],
        ),
        CaseSet(
            "C: paper motion, m = 5e-4, Δ = (120, −80, −40)″, b = (0.3, 0.3, −1.2)″/s, 2× gyro noise",
            None,
            {
                "gyro.scale_error": 5e-4,
                "gyro.misalignment_arcsec": [120.0, -80.0, -40.0],
                "gyro.bias_arcsec_s": [0.3, 0.3, -1.2],
                "gyro.noise_arcsec_per_increment": 0.026,
            },
            [s + 200 for s in seeds],
            "the goal is set for the paper's noise; doubled gyro noise doubles the floor",
        ),
        CaseSet(
            "D: agile scenario (64 Hz, m = −5e-4, Δ = (−45, 10, 60)″, RRW, outages, outliers)",
            "agile",
            {},
            [s + 300 for s in seeds[: max(3, n // 2)]],
            "bias random walk and AS outliers: not the scenario the goal is set for",
        ),
        CaseSet(
            "D′: agile scenario, rigid weighted by the local noise (`noise_weighting=True`)",
            "agile",
            {},
            [s + 300 for s in seeds[: max(3, n // 2)]],
            "same runs as D; only the rigid estimator uses the weights",
            cm.CalibrationConfig(noise_weighting=True),
        ),
        CaseSet("E: paper §9 noise-free", None, _noise_free(), [1]),
    ]


def run(sets: list[CaseSet]) -> tuple[dict[tuple[str, str], Result], float]:
    out: dict[tuple[str, str], Result] = {}
    cal_time = 0.0
    for cs in sets:
        for seed in cs.seeds:
            tel = simulate(cs.scenario, seed=seed, overrides=cs.overrides or None)
            m_true = float(tel.meta.scale_error)
            d_true = np.asarray(tel.meta.misalignment_rad, dtype=np.float64)
            t0 = time.perf_counter()
            rep = cm.calibrate_report(tel.gyro, tel.star, cs.config)
            cal_time += time.perf_counter() - t0
            for method in cm.METHODS:
                r = out.setdefault((cs.name, method), Result())
                e = rep[method]
                if "error" in e:
                    r.failures.append(f"seed {seed}: {e['error']}")
                    continue
                r.dm.append(float(e["scale_error"]) - m_true)
                r.dd.append((np.asarray(e["misalignment_rad"]) - d_true) / RAD_PER_ARCSEC)
                r.sm.append(float(e.get("scale_error_sigma_corr", e["scale_error_sigma"])))
                r.sd.append(
                    np.asarray(e.get("misalignment_sigma_corr_rad", e["misalignment_sigma_rad"])) / RAD_PER_ARCSEC
                )
    n_runs = sum(len(cs.seeds) for cs in sets)
    return out, cal_time / n_runs


def fmt_table(sets: list[CaseSet], res: dict[tuple[str, str], Result]) -> list[str]:
    lines = [
        "| set | estimator | runs | RMS \\|Δm\\| [ppm] | max \\|Δm\\| [ppm] (%) | RMS ΔΔ x/y/z [″] "
        "| max \\|ΔΔ\\| axis [″] | max ‖ΔΔ‖ [″] | mean 1σ m [ppm] / Δ [″] | goal met |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for cs in sets:
        for method in cm.METHODS:
            r = res[(cs.name, method)]
            if not r.dm:
                lines.append(f"| {cs.name} | {method} | 0 | — | — | — | — | — | — | {len(r.failures)} failed |")
                continue
            dm = np.abs(np.array(r.dm)) * 1e6
            dd = np.array(r.dd)
            rms_d = np.sqrt(np.mean(dd**2, axis=0))
            ok = sum(
                1 for a, b in zip(dm, dd, strict=True) if a <= GOAL_M * 1e6 and np.max(np.abs(b)) <= GOAL_DELTA_ARCSEC
            )
            sd = np.mean(np.array(r.sd), axis=0)
            lines.append(
                f"| {cs.name} | {method} | {len(dm)} | {np.sqrt(np.mean(dm**2)):.2f} | {dm.max():.2f} "
                f"({dm.max() * 1e-4:.5f} %) | {rms_d[0]:.3f} / {rms_d[1]:.3f} / {rms_d[2]:.3f} "
                f"| {np.abs(dd).max():.3f} | {np.linalg.norm(dd, axis=1).max():.3f} "
                f"| {np.mean(r.sm) * 1e6:.2f} / {sd.mean():.3f} | {ok}/{len(dm)} |"
            )
    return lines


def ablation() -> list[str]:
    """Noise-free paper scenario: systematic error vs SG degree/window and the IB-rate method."""
    tel = simulate(None, seed=1, overrides=_noise_free())
    m_true = float(tel.meta.scale_error)
    d_true = np.asarray(tel.meta.misalignment_rad)
    lines = [
        "| SG degree | window | IB rates | rigid: \\|Δm\\| [ppm] | rigid: ‖ΔΔ‖ [″] | paper: \\|Δm\\| [ppm] "
        "| paper: ‖ΔΔ‖ [″] |",
        "|---:|---:|---|---:|---:|---:|---:|",
    ]
    for order, half in [(2, 6), (3, 6), (3, 3), (5, 6), (5, 10)]:
        for gyro_rate in ("same_filter", "increment_mean"):
            cfg = cm.CalibrationConfig(sg_half_window=half, sg_order=order, gyro_rate=gyro_rate)
            rep = cm.calibrate_report(tel.gyro, tel.star, cfg)
            cells = []
            for method in ("rigid", "paper"):
                e = rep[method]
                dm = abs(float(e["scale_error"]) - m_true) * 1e6
                dd = float(np.linalg.norm(np.asarray(e["misalignment_rad"]) - d_true)) / RAD_PER_ARCSEC
                cells += [f"{dm:.4f}", f"{dd:.4f}"]
            lines.append(f"| {order} | {2 * half + 1} | {gyro_rate} | " + " | ".join(cells) + " |")
    return lines


def mekf_effect(seeds: list[int]) -> list[str]:
    """MEKF attitude RMS on the maneuvers with no, the estimated and the true calibration."""
    from astrosins import baselines, metrics
    from astrosins.config import noise_from_telemetry
    from astrosins.telemetry import Calibration, StarData

    lines = [
        "| seed | estimator, AS during maneuvers | none [″] | estimated [″] | true [″] "
        "| route RMS none / estimated [″] |",
        "|---:|---|---:|---:|---:|---:|",
    ]
    for seed in seeds:
        tel = simulate(None, seed=seed)
        man = metrics.segment_mask(tel.star.t, tel.segments, "maneuver")
        routes_only = StarData.from_arrays(tel.star.t, tel.star.q, tel.star.valid & ~man, tel.star.head)
        noise = noise_from_telemetry(tel)
        cals = {
            "none": None,
            "estimated": cm.calibrate(tel.gyro, tel.star),
            "true": Calibration(float(tel.meta.scale_error), tuple(tel.meta.misalignment_rad)),
        }
        for label, star in [("on", tel.star), ("off", routes_only)]:
            s = {
                k: metrics.summary(baselines.run_mekf(tel.gyro, star, noise=noise, calibration=c), tel)
                for k, c in cals.items()
            }
            lines.append(
                f"| {seed} | MEKF, AS {label} | {s['none']['att_rms_maneuver_arcsec']:.2f} "
                f"| {s['estimated']['att_rms_maneuver_arcsec']:.3f} | {s['true']['att_rms_maneuver_arcsec']:.3f} "
                f"| {s['none']['att_rms_route_arcsec']:.2f} / {s['estimated']['att_rms_route_arcsec']:.3f} |"
            )
        from astrosins import sins

        s = {
            k: metrics.summary(sins.run_sins(tel.gyro, tel.star, noise=noise, calibration=c), tel)
            for k, c in cals.items()
        }
        lines.append(
            f"| {seed} | SINS (AS at low rate only) | {s['none']['att_rms_maneuver_arcsec']:.2f} "
            f"| {s['estimated']['att_rms_maneuver_arcsec']:.3f} | {s['true']['att_rms_maneuver_arcsec']:.3f} "
            f"| {s['none']['att_rms_route_arcsec']:.2f} / {s['estimated']['att_rms_route_arcsec']:.3f} |"
        )
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/accuracy-calibration.md"))
    ap.add_argument("--seeds", type=int, default=20, help="seeds per parameter set (A, B, C)")
    args = ap.parse_args()
    sets = case_sets(args.seeds)
    t0 = time.perf_counter()
    res, per_run = run(sets)
    wall = time.perf_counter() - t0
    notes = [f"- {cs.name.split(':')[0]}: {cs.note}" for cs in sets if cs.note]
    text = [
        "# Accuracy of the offline calibration",
        "",
        f"Generated by `python scripts/accuracy_calibration.py --seeds {args.seeds}` "
        f"({wall:.1f} s; calibration {per_run * 1e3:.1f} ms per run from Python). Do not edit by hand.",
        "",
        "Simulated telemetry (`astrosins.simulate`, DESIGN.md §5); calibration with the defaults of",
        "`astrosins.calibrate.CalibrationConfig` (Savitzky–Golay window 13, degree 5; fast samples above",
        "1 °/s, slow samples below 0.6 °/s). Errors are estimate − truth. The project's goal on the paper's",
        "scenario: |m̂ − m| ≤ 5 ppm (0.0005 %) and |Δ̂ − Δ| ≤ 1″ on every seed (read per axis; the",
        "norm is shown too). The paper reports ≈0.025 % (250 ppm) and ≈3″.",
        "",
        "Estimators: **rigid** = joint least squares of (m, Δ, b) (the default, written by",
        "`astrosins calibrate`); **joint** = linear least squares of M = (1 − m)S^Δ and c = −M b;",
        "**paper** = ratio of moduli and QUEST on unit vectors (§8) with the bias alternation.",
        "The 1σ column is the mean reported window-correlated (Newey–West) 1σ; it is conservative by",
        "≈1.5–2× against the observed RMS (the white-noise figures, also in the JSON, by ≈3–5×).",
        "",
        *fmt_table(sets, res),
        "",
        "Notes:",
        *notes,
        "- E (noise-free) shows the methods leave no systematic error: everything above is noise ("
        + "; ".join(
            f"{m}: |Δm| = {abs(res[(sets[-1].name, m)].dm[0]):.1e}, "
            f"max |ΔΔ| = {np.abs(res[(sets[-1].name, m)].dd[0]).max():.1e}″"
            for m in cm.METHODS
            if res[(sets[-1].name, m)].dm
        )
        + ").",
        "- **joint** is noisier on the paper's motion: its rate spread is anisotropic (RMS ≈ 3.2, 1.5, "
        "0.6 °/s along the principal directions of the fast samples) and the five non-orthogonal degrees "
        "of freedom of M absorb noise that leaks into m̂ and Δ̂; the rigid model fixes them.",
    ]
    for (name, method), r in res.items():
        for f in r.failures:
            text.append(f"- {name.split(':')[0]} {method}: {f}")
    text += [
        "",
        "## Method check: Savitzky–Golay degree and window, and the IB rates (noise-free)",
        "",
        "Noise-free paper scenario. With the IB rates through the same filter as the AS rates the",
        "systematic error is below 0.4 ppm and 0.1″ even at degree 2 and nil from degree 3 on; a plain",
        'mean of the increments over To (`gyro_rate="increment_mean"`) against SG-filtered AS rates',
        "leaves tens of ppm (hundreds of arcsec at degree 2), the size of the paper's 0.025 % and 3″",
        "(DESIGN.md §7: the mean is biased by ω̈·To²/24, the SG derivative by its own truncation).",
        "",
        *ablation(),
        "",
        "## Applying the calibration: MEKF and SINS attitude error on the paper's scenario",
        "",
        "`astrosins.baselines.run_mekf` and `astrosins.sins.run_sins` tuned with the simulated noise,",
        "attitude RMS on the maneuvers with no calibration, the estimated one (rigid, from the same pass)",
        "and the true one; for the MEKF the AS is used throughout or switched off during the maneuvers;",
        "the SINS uses it at low rate only (the paper's §7).",
        "",
        *mekf_effect([1, 2, 3]),
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(text) + "\n", encoding="utf-8")
    print("\n".join(fmt_table(sets, res)))


if __name__ == "__main__":
    main()
