"""Accuracy of the offline calibration on simulated telemetry → docs/accuracy-calibration.md.

Several seeds and several true (m, Δ, b) sets other than the paper's, the agile scenario, and a
noise-free case; for each estimator (rigid LS of m, Δ, b weighted by the learned noise — the default;
linear LS of M, c; the paper's ratio + QUEST) the errors of m̂ (ppm and %) and Δ̂ (arcsec per axis),
the reported 1σ and the share of runs meeting the project's goal (|m̂ − m| ≤ 5 ppm and |Δ̂ − Δ| ≤ 1″
per axis); the rigid fit's weightings side by side with the Cramér–Rao bound of each pass; the
consistency of every reported σ with the errors (mean squared normalized errors against their 95 %
χ² band). Tables go between the ``<!-- calibration:NAME -->`` markers of the document.

Usage: ``python scripts/accuracy_calibration.py [--out docs/accuracy-calibration.md] [--seeds N]``
"""

from __future__ import annotations

import argparse
import re
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from astrosins import calibrate as cm
from astrosins.simulate import simulate
from astrosins.telemetry import Calibration
from astrosins.units import RAD_PER_ARCSEC

GOAL_M = 5e-6  # 0.0005 %
GOAL_DELTA_ARCSEC = 1.0
BAND = 0.95
# (m, Δx, Δy, Δz) in display units: ppm and arcsec.
UNITS = np.array([1e6, 1 / RAD_PER_ARCSEC, 1 / RAD_PER_ARCSEC, 1 / RAD_PER_ARCSEC])


def _noise_free() -> dict[str, object]:
    # The simulator requires positive noise: 1e-9″ is noise-free for every purpose here.
    ov: dict[str, object] = {"gyro.noise_arcsec_per_increment": 0.0}
    for h in range(3):
        ov[f"star.head[{h}].cross_boresight_noise_arcsec"] = 1e-9
        ov[f"star.head[{h}].about_boresight_noise_arcsec"] = 1e-9
    return ov


@dataclass
class CaseSet:
    key: str
    name: str
    scenario: str | None
    overrides: dict[str, object]
    seeds: list[int]
    note: str = ""


# The rigid fit's weightings (label, settings, constant bias): the uniform and local weights of the
# fit before the noise model, with their Newey–West σ, and the learned-noise ones; the last is the
# default (the bias a random walk whose K is learned from the pass).
VARIANTS: list[tuple[str, cm.CalibrationConfig, bool]] = [
    ("uniform, Newey–West σ", cm.CalibrationConfig(weighting="uniform"), False),
    ("local robust weights, Newey–West σ", cm.CalibrationConfig(weighting="local"), False),
    ("learned noise per sample", cm.CalibrationConfig(weighting="per_sample"), False),
    ("learned noise, correlated, constant bias", cm.CalibrationConfig(), True),
    ("learned noise, correlated, bias random walk (default)", cm.CalibrationConfig(), False),
]
DEFAULT = VARIANTS[-1][0]


@dataclass
class Runs:
    """Per run: error (m, Δ) [1, rad], reported covariance (4×4), white σ, CRB σ (constant, knots)."""

    err: list[np.ndarray] = field(default_factory=list)
    cov: list[np.ndarray] = field(default_factory=list)
    white: list[np.ndarray] = field(default_factory=list)
    crb_const: list[np.ndarray] = field(default_factory=list)
    crb_walk: list[np.ndarray] = field(default_factory=list)
    rrw: list[float] = field(default_factory=list)
    chi2_dof: list[float] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)


def case_sets(n: int) -> list[CaseSet]:
    seeds = list(range(1, n + 1))
    return [
        CaseSet("A", "A: paper §9 (m = 1e-3, Δ = (20, −30, 15)″, b = (1, −0.8, 0.3)″/s)", None, {}, seeds),
        CaseSet(
            "B",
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
            "C",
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
            "D",
            "D: agile scenario (64 Hz, m = −5e-4, Δ = (−45, 10, 60)″, RRW, outages, outliers)",
            "agile",
            {},
            [s + 300 for s in seeds],
            "bias random walk, two anisotropic heads with rate-dependent noise, AS outliers: "
            "not the scenario the goal is set for",
        ),
        CaseSet("E", "E: paper §9 noise-free", None, _noise_free(), [1]),
    ]


def _true(tel) -> np.ndarray:
    return np.r_[float(tel.meta.scale_error), np.asarray(tel.meta.misalignment_rad, dtype=np.float64)]


def _estimate(e: dict) -> np.ndarray:
    return np.r_[float(e["scale_error"]), np.asarray(e["misalignment_rad"], dtype=np.float64)]


def run(sets: list[CaseSet]) -> tuple[dict[tuple[str, str], Runs], dict[tuple[str, str], Runs], float]:
    """Per (set, variant) the rigid fit's runs; per (set, estimator) the default's three estimators."""
    rigid: dict[tuple[str, str], Runs] = {}
    ests: dict[tuple[str, str], Runs] = {}
    cal_time, cal_runs = 0.0, 0
    for cs in sets:
        for seed in cs.seeds:
            tel = simulate(cs.scenario, seed=seed, overrides=cs.overrides or None)
            truth = _true(tel)
            # The default, as a user runs it (noise learned from the pass after a uniform fit) ...
            t0 = time.perf_counter()
            default = cm.calibrate_report(tel.gyro, tel.star)
            cal_time += time.perf_counter() - t0
            cal_runs += 1
            for method in cm.METHODS:
                r = ests.setdefault((cs.key, method), Runs())
                e = default[method]
                if "error" in e:
                    r.failures.append(f"seed {seed}: {e['error']}")
                    continue
                r.err.append(_estimate(e) - truth)
                sm = e.get("scale_error_sigma_corr", e["scale_error_sigma"])
                sd = e.get("misalignment_sigma_corr_rad", e["misalignment_sigma_rad"])
                r.cov.append(np.diag(np.r_[sm, sd] ** 2))
            # ... and the other weightings with the same learned noise (which gives each its bound).
            noise = cm.RateNoiseModel(**default["noise"]) if default["noise"] else None
            for label, cfg, constant in VARIANTS:
                nm = replace(noise, gyro_rrw_rad_s_rt_s=0.0) if (noise and constant) else noise
                rep = default if label == DEFAULT else cm.calibrate_report(tel.gyro, tel.star, cfg, nm)
                e = rep["rigid"]
                r = rigid.setdefault((cs.key, label), Runs())
                if "error" in e:
                    r.failures.append(f"seed {seed}: {e['error']}")
                    continue
                r.err.append(_estimate(e) - truth)
                r.cov.append(np.asarray(e["covariance_m_delta"], dtype=np.float64))
                r.white.append(np.r_[e["scale_error_sigma_white"], e["misalignment_sigma_white_rad"]])
                crb = cm.crb_sigmas(e)
                if crb:
                    for key, out in (("constant_bias", r.crb_const), ("bias_random_walk", r.crb_walk)):
                        out.append(np.r_[crb[key]["scale_error"], crb[key]["misalignment_rad"]])
                if e["noise_chi2_per_dof"] is not None:
                    r.chi2_dof.append(float(e["noise_chi2_per_dof"]))
                if e["bias_rrw_rad_s_rt_s"] is not None:
                    r.rrw.append(float(e["bias_rrw_rad_s_rt_s"]) / RAD_PER_ARCSEC)
    return rigid, ests, cal_time / max(cal_runs, 1)


def _rms(x: list[np.ndarray]) -> np.ndarray:
    return np.sqrt(np.mean(np.asarray(x) ** 2, axis=0)) * UNITS


def accuracy_table(sets: list[CaseSet], ests: dict[tuple[str, str], Runs]) -> list[str]:
    lines = [
        "| set | estimator | runs | RMS \\|Δm\\| [ppm] | max \\|Δm\\| [ppm] (%) | RMS ΔΔ x/y/z [″] "
        "| max \\|ΔΔ\\| axis [″] | max ‖ΔΔ‖ [″] | mean 1σ m [ppm] / Δ [″] | goal met |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for cs in sets:
        for method in cm.METHODS:
            r = ests[(cs.key, method)]
            if not r.err:
                lines.append(f"| {cs.name} | {method} | 0 | — | — | — | — | — | — | {len(r.failures)} failed |")
                continue
            e = np.asarray(r.err) * UNITS
            dm, dd = np.abs(e[:, 0]), e[:, 1:]
            rms_d = np.sqrt(np.mean(dd**2, axis=0))
            ok = sum(
                1 for a, b in zip(dm, dd, strict=True) if a <= GOAL_M * 1e6 and np.max(np.abs(b)) <= GOAL_DELTA_ARCSEC
            )
            sig = np.mean([np.sqrt(np.diag(c)) for c in r.cov], axis=0) * UNITS
            lines.append(
                f"| {cs.name} | {method} | {len(dm)} | {np.sqrt(np.mean(dm**2)):.2f} | {dm.max():.2f} "
                f"({dm.max() * 1e-4:.5f} %) | {rms_d[0]:.3f} / {rms_d[1]:.3f} / {rms_d[2]:.3f} "
                f"| {np.abs(dd).max():.3f} | {np.linalg.norm(dd, axis=1).max():.3f} "
                f"| {sig[0]:.2f} / {sig[1:].mean():.3f} | {ok}/{len(dm)} |"
            )
    return lines


def weighting_table(sets: list[CaseSet], rigid: dict[tuple[str, str], Runs]) -> list[str]:
    lines = [
        "| set | rigid fit weighted by | runs | RMS \\|Δm\\| [ppm] | RMS ΔΔ x/y/z [″] | mean reported 1σ m [ppm] "
        "/ Δ x/y/z [″] | CRB constant bias: 1σ m [ppm] / Δ x/y/z [″] | CRB bias random walk: 1σ m / Δ x/y/z "
        "| RMS / CRB (random walk) m / Δ x/y/z |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]

    def fmt(v: np.ndarray) -> str:
        return f"{v[0]:.2f} / {v[1]:.2f}, {v[2]:.2f}, {v[3]:.2f}"

    for cs in sets:
        if cs.key == "E":
            continue
        for label, _, _ in VARIANTS:
            r = rigid[(cs.key, label)]
            if not r.err:
                continue
            rms = _rms(r.err)
            sig = np.mean([np.sqrt(np.diag(c)) for c in r.cov], axis=0) * UNITS
            cc = np.mean(r.crb_const, axis=0) * UNITS
            ck = np.mean(r.crb_walk, axis=0) * UNITS
            lines.append(
                f"| {cs.key} | {label} | {len(r.err)} | {rms[0]:.2f} | {rms[1]:.2f} / {rms[2]:.2f} / {rms[3]:.2f} "
                f"| {fmt(sig)} | {fmt(cc)} | {fmt(ck)} | {fmt(rms / ck)} |"
            )
    return lines


def _band(dof: int) -> tuple[float, float]:
    lo, hi = chi2.ppf([(1 - BAND) / 2, (1 + BAND) / 2], dof)
    return float(lo) / dof, float(hi) / dof


def consistency_table(sets: list[CaseSet], rigid: dict[tuple[str, str], Runs]) -> list[str]:
    lines = [
        "| set | reported σ of the rigid fit | runs | NEES (m, Δ) / 4 [95 % band] | MSNE m | MSNE Δx | MSNE Δy "
        "| MSNE Δz [95 % band] | NEES in its band |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for cs in sets:
        if cs.key == "E":
            continue
        rows: list[tuple[str, list[np.ndarray], list[np.ndarray]]] = [
            (label, rigid[(cs.key, label)].err, rigid[(cs.key, label)].cov) for label, _, _ in VARIANTS
        ]
        u = rigid[(cs.key, VARIANTS[0][0])]
        rows.insert(0, ("uniform, white LS (s² N⁻¹: samples independent)", u.err, [np.diag(w**2) for w in u.white]))
        for label, errs, covs in rows:
            if not errs:
                continue
            n = len(errs)
            nees = np.mean([e @ np.linalg.solve(c, e) for e, c in zip(errs, covs, strict=True)]) / 4
            msne = np.mean([e**2 / np.diag(c) for e, c in zip(errs, covs, strict=True)], axis=0)
            lo4, hi4 = _band(4 * n)
            lo1, hi1 = _band(n)
            ok = lo4 <= nees <= hi4

            def cell(x: float, lo: float = lo1, hi: float = hi1) -> str:
                return f"{x:.2f}" if lo <= x <= hi else f"**{x:.2f}**"

            per = " | ".join(cell(x) for x in msne)
            lines.append(
                f"| {cs.key} | {label} | {n} | {cell(nees, lo4, hi4)} [{lo4:.2f}, {hi4:.2f}] | {per} "
                f"[{lo1:.2f}, {hi1:.2f}] | {'yes' if ok else 'no'} |"
            )
    return lines


def model_lines(sets: list[CaseSet], rigid: dict[tuple[str, str], Runs]) -> list[str]:
    """Per set, the default fit's noise-model check and the learned bias random walk."""
    lines = [
        "| set | χ²/dof of the whitened residuals: median (range) | learned bias random walk K [″/s/√s]: median "
        "(quartiles) |",
        "|---|---:|---:|",
    ]
    for cs in sets:
        c = rigid.get((cs.key, DEFAULT))
        if c and c.chi2_dof and cs.key != "E":
            q1, q2, q3 = np.percentile(c.rrw, [25, 50, 75])
            lines.append(
                f"| {cs.key} | {np.median(c.chi2_dof):.3f} ({min(c.chi2_dof):.3f}–{max(c.chi2_dof):.3f}) "
                f"| {q2:.2g} ({q1:.2g}–{q3:.2g}) |"
            )
    return lines


def ablation() -> list[str]:
    """Noise-free paper scenario: systematic error vs SG degree/window and the IB-rate method."""
    tel = simulate(None, seed=1, overrides=_noise_free())
    truth = _true(tel)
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
                e = (_estimate(rep[method]) - truth) * UNITS
                cells += [f"{abs(e[0]):.4f}", f"{np.linalg.norm(e[1:]):.4f}"]
            lines.append(f"| {order} | {2 * half + 1} | {gyro_rate} | " + " | ".join(cells) + " |")
    return lines


def mekf_effect(seeds: list[int]) -> list[str]:
    """MEKF attitude RMS on the maneuvers with no, the estimated and the true calibration."""
    from astrosins import baselines, metrics, sins
    from astrosins.config import noise_from_telemetry
    from astrosins.telemetry import StarData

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
        rows = [(f"MEKF, AS {label}", "mekf", star) for label, star in [("on", tel.star), ("off", routes_only)]]
        rows.append(("SINS (AS at low rate only)", "sins", tel.star))
        for label, kind, star in rows:
            s = {}
            for k, c in cals.items():
                if kind == "mekf":
                    est = baselines.run_mekf(tel.gyro, star, noise=noise, calibration=c)
                else:
                    est = sins.run_sins(tel.gyro, star, noise=noise, calibration=c)
                s[k] = metrics.summary(est, tel)
            lines.append(
                f"| {seed} | {label} | {s['none']['att_rms_maneuver_arcsec']:.2f} "
                f"| {s['estimated']['att_rms_maneuver_arcsec']:.3f} | {s['true']['att_rms_maneuver_arcsec']:.3f} "
                f"| {s['none']['att_rms_route_arcsec']:.2f} / {s['estimated']['att_rms_route_arcsec']:.3f} |"
            )
    return lines


def fill(text: str, name: str, body: list[str]) -> str:
    """Replaces the block between ``<!-- calibration:name -->`` and ``<!-- /calibration:name -->``."""
    pat = re.compile(rf"(<!-- calibration:{name} -->\n)(.*?)(<!-- /calibration:{name} -->)", re.S)
    if not pat.search(text):
        raise SystemExit(f"accuracy_calibration: no <!-- calibration:{name} --> markers in the document")
    return pat.sub(lambda m: m.group(1) + "\n".join(body) + "\n" + m.group(3), text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/accuracy-calibration.md"))
    ap.add_argument("--seeds", type=int, default=50, help="seeds per parameter set (A–D)")
    args = ap.parse_args()
    sets = case_sets(args.seeds)
    t0 = time.perf_counter()
    rigid, ests, per_run = run(sets)
    wall = time.perf_counter() - t0
    e_set = sets[-1]
    notes = [f"- {cs.key}: {cs.note}" for cs in sets if cs.note]
    notes.append(
        "- E (noise-free) shows the methods leave no systematic error: everything above is noise ("
        + "; ".join(
            f"{m}: |Δm| = {abs(ests[(e_set.key, m)].err[0][0]):.1e}, "
            f"max |ΔΔ| = {np.abs(ests[(e_set.key, m)].err[0][1:]).max() / RAD_PER_ARCSEC:.1e}″"
            for m in cm.METHODS
            if ests[(e_set.key, m)].err
        )
        + ")."
    )
    for (key, method), r in ests.items():
        notes += [f"- {key} {method}: {f}" for f in r.failures]
    for (key, label), r in rigid.items():
        notes += [f"- {key} rigid, {label}: {f}" for f in r.failures]
    cmd = f"python scripts/accuracy_calibration.py --seeds {args.seeds}"
    text = args.out.read_text(encoding="utf-8")
    text = fill(
        text,
        "command",
        [
            f"Generated by `{cmd}` ({wall:.0f} s; default calibration {per_run * 1e3:.0f} ms per run"
            " from Python, noise learning included)."
        ],
    )
    text = fill(text, "accuracy", [*accuracy_table(sets, ests), "", "Notes:", *notes])
    text = fill(text, "weighting", weighting_table(sets, rigid))
    text = fill(text, "consistency", consistency_table(sets, rigid))
    text = fill(text, "model", model_lines(sets, rigid))
    text = fill(text, "ablation", ablation())
    text = fill(text, "mekf", mekf_effect([1, 2, 3]))
    args.out.write_text(text, encoding="utf-8")
    print("\n".join(weighting_table(sets, rigid)))
    print("\n".join(consistency_table(sets, rigid)))


if __name__ == "__main__":
    main()
