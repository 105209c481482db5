"""The paper's scheme measured as written, and what each change of ours buys (docs/accuracy-paper.md,
README.md): every figure a median over seeds with its spread, written between the documents' markers
(scripts/gendoc.py).

    .venv/bin/python scripts/accuracy_paper.py [--seeds 20] [--blocks NAME,...] [--check]

Blocks: ``paper-ladder`` (``sins-paper`` → ``sins`` one change at a time, four scenarios, the true
calibration), ``paper-without`` (``sins`` with one change undone), ``paper-tau`` (the stationary
observer's time constant), ``paper-drift`` (noise-free integration on the paper's motion), ``rates``
(every estimator's rate, causal and centred, beside the raw gyro), ``sins-drift`` (docs/sins.md),
``baselines-rates`` (docs/baselines.md), ``readme-headline`` and ``readme-ladder`` (README).
``--check`` regenerates and compares instead of writing (exit 1 on a difference).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import gendoc
from accuracy_common import (
    PAPER_SETTLE_S,
    ROOT,
    SETS,
    Runs,
    numpy_mekf_estimate,
    restored,
    sins_summary,
    spread,
)
from accuracy_rates import block_rates

from astrosins import metrics, rates
from astrosins.calibrate import calibrate
from astrosins.config import EstimatorConfig, calibration_from_telemetry, noise_from_telemetry
from astrosins.estimate import run
from astrosins.simulate import simulate
from astrosins.sins import SinsConfig, paper_config, run_sins
from astrosins.telemetry import Telemetry
from astrosins.units import ARCSEC_PER_RAD

DOC = ROOT / "docs" / "accuracy-paper.md"
SINS_DOC = ROOT / "docs" / "sins.md"
README = ROOT / "README.md"
#: The changes from the paper's scheme to ours, applied one after the other (the last row is the
#: default ``SinsConfig``): (label, what it changes, SinsConfig fields).
LADDER: list[tuple[str, str, dict[str, Any]]] = [
    ("sins-paper", "the paper's scheme as written (astrosins.sins.paper_config)", {}),
    ("+ raw increments integrated", "the SG filter serves the rate only", {"sg_in_integration": False}),
    ("+ strapdown integration", "every increment integrated; node-rate filter", {"integration": "strapdown"}),
    ("+ Kalman gain schedule", "gains from the per-axis covariance recursion", {"gains": "kalman"}),
    ("+ coupled covariance", "6-state covariance, Kalman update after gaps", {"covariance": "coupled"}),
    ("+ attitude reset after gaps", "AS attitude at the first sample after > 2 s without", {"gap_reset_s": 2.0}),
    (
        "+ outlier gate",
        "5σ innovation and χ²(3) gates, re-acquisition on agreeing samples",
        {"gate_sigma": 5.0, "gate_chi2": None},
    ),
    (
        "+ spike screen (= sins)",
        "increments beyond the angular-acceleration bound replaced",
        {"max_angular_accel_deg_s2": None},
    ),
]
#: ``sins`` with one change undone (leave one out): (label, SinsConfig fields; None = the paper's value).
WITHOUT: list[tuple[str, dict[str, Any]]] = [
    (
        "the paper's integration (SG-filtered increments, pasted cubic)",
        {"integration": None, "sg_in_integration": None},
    ),
    ("the pasted cubic of the raw increments", {"integration": None}),
    ("stationary gains (double pole, τ = 10 s)", {"gains": None, "covariance": None}),
    ("the per-axis covariance", {"covariance": None}),
    ("no attitude reset after gaps", {"gap_reset_s": None}),
    ("no outlier gate", {"gate_sigma": None, "gate_chi2": None}),
    ("no spike screen", {"max_angular_accel_deg_s2": None}),
]
COLS = [
    ("bias_settle_5pct_s", "bias within 5 % [s]", "{:.1f}"),
    ("bias_rms_rel_pct", "bias RMS ≥ 60 s [%]", "{:.2f}"),
    ("att_rms_route_arcsec", "att. routes [″]", "{:.3f}"),
    ("att_rms_maneuver_arcsec", "att. maneuvers [″]", "{:.3f}"),
    ("rate_rms_route_arcsec_s", "rate routes [″/s]", "{:.3f}"),
]


def cmd_for(block: str) -> str:
    return f"python scripts/accuracy_paper.py --blocks {block}"


def ladder_configs(tel: Telemetry) -> list[SinsConfig]:
    base = paper_config(tel.gyro, tel.star, SinsConfig(tp_s=float(tel.meta.tp_s)))
    default = SinsConfig(tp_s=float(tel.meta.tp_s))
    out, kw = [], {}
    for _, _, change in LADDER:
        kw.update({k: getattr(default, k) if v is None else v for k, v in change.items()})
        out.append(replace(base, **kw))
    same = [f.name for f in fields(SinsConfig) if f.name not in ("g1", "g2_per_s")]
    last = out[-1]
    assert all(getattr(last, n) == getattr(default, n) for n in same), "the ladder must end at SinsConfig()"
    return out


def without_configs(tel: Telemetry) -> list[SinsConfig]:
    """``sins`` (first) and ``sins`` with each change of :data:`WITHOUT` undone."""
    paper = paper_config(tel.gyro, tel.star, SinsConfig(tp_s=float(tel.meta.tp_s)))
    default = SinsConfig(tp_s=float(tel.meta.tp_s))
    out = [default]
    for _, change in WITHOUT:
        kw = {k: getattr(paper, k) if v is None else v for k, v in change.items()}
        out.append(replace(default, g1=paper.g1, g2_per_s=paper.g2_per_s, **kw))
    return out


def ladder_results(runs: Runs, i: int) -> list[tuple[str, str, list[dict[str, float]]]]:
    """(label, what changes, summaries over the seeds) of every ladder step and reference of set i."""
    key = ("ladder", i)
    if key in runs.cache:
        return runs.cache[key]  # type: ignore[no-any-return]
    rows: list[list[dict[str, float]]] = [[] for _ in LADDER]
    ref: dict[str, list[dict[str, float]]] = {"mekf-gated": [], "mekf": [], "numpy-mekf": []}
    for seed in runs.seed_list(i):
        tel = runs.tel(i, seed)
        for k, cfg in enumerate(ladder_configs(tel)):
            rows[k].append(sins_summary(tel, cfg))
        conf = EstimatorConfig(noise=noise_from_telemetry(tel))
        cal = calibration_from_telemetry(tel)
        for m in ("mekf-gated", "mekf"):
            est = run(m, tel.gyro, tel.star, config=conf, calibration=cal)
            ref[m].append(metrics.summary(rates.with_node_rate(est, tel.gyro, cal, causal=False), tel))
        if SETS[i][1] is None:
            npm = rates.with_node_rate(numpy_mekf_estimate(tel, cal), tel.gyro, cal, causal=False)
            ref["numpy-mekf"].append(metrics.summary(npm, tel))
    table = [(label, what, r) for (label, what, _), r in zip(LADDER, rows, strict=True)]
    table += [(m, "reference", r) for m, r in ref.items() if r]
    runs.cache[key] = table
    return table


def block_ladder(runs: Runs) -> str:
    out = [
        f"Each row adds one change to the row above it (the true calibration, the simulated noise; "
        f"{runs.seeds} seeds per set; median (min–max) over the seeds; errors of `astrosins.metrics.summary`). "
        f"*restored* = seeds whose bias is within 5 % of |b| by {PAPER_SETTLE_S:.0f} s and stays there. "
        "Reference rows below each table: the MEKF rate-gated like the SINS, the plain MEKF and the tests' "
        "independent NumPy MEKF (`tests/ut_baselines_support.py`, paper motion only: no gate, isotropic R), "
        "their rates centred like the SINS's (`astrosins.rates`; causal ones in the rate table).",
    ]
    for i, (name, _, _) in enumerate(SETS):
        out += ["", f"**{name}**", "", "| step | what changes | restored | " + " | ".join(h for _, h, _ in COLS) + " |"]
        out.append("|---|---|---:|" + "---:|" * len(COLS))
        for label, what, r in ladder_results(runs, i):
            cells = [spread([x[k] for x in r], f) for k, _, f in COLS]
            out.append(f"| {label} | {what} | {restored(r)} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def block_without(runs: Runs) -> str:
    """``sins`` with one change undone at a time, every set."""
    keys = [COLS[1], COLS[2], COLS[3], COLS[4]]
    out = [
        f"`sins` with one change undone (the rest kept); the true calibration, {runs.seeds} seeds per set, "
        "median (min–max).",
    ]
    for i, (name, _, _) in enumerate(SETS):
        res: list[list[dict[str, float]]] = [[] for _ in range(len(WITHOUT) + 1)]
        for seed in runs.seed_list(i):
            tel = runs.tel(i, seed)
            for k, cfg in enumerate(without_configs(tel)):
                res[k].append(sins_summary(tel, cfg))
        out += ["", f"**{name}**", "", "| sins with | restored | " + " | ".join(h for _, h, _ in keys) + " |"]
        out.append("|---|---:|" + "---:|" * len(keys))
        for label, r in zip(["(nothing undone: sins)"] + [w for w, _ in WITHOUT], res, strict=True):
            out.append(
                f"| {label} | {restored(r)} | " + " | ".join(spread([x[k] for x in r], f) for k, _, f in keys) + " |"
            )
    return "\n".join(out)


def block_readme_ladder(runs: Runs) -> str:
    """The paper set's ladder, compact (README)."""
    keys = [COLS[1], COLS[2], COLS[3]]
    out = [
        f"The paper's scheme as written (`--method sins-paper`) and what each change of ours buys, on the "
        f"paper's scenario (true calibration; median (min–max) over {runs.seeds} seeds; every scenario and the "
        "rate columns: [docs/accuracy-paper.md](docs/accuracy-paper.md)):",
        "",
        f"| step | restored by {PAPER_SETTLE_S:.0f} s | " + " | ".join(h for _, h, _ in keys) + " |",
        "|---|---:|" + "---:|" * len(keys),
    ]
    paper = ladder_results(runs, 0)[0][2]
    med = float(np.median([x["bias_rms_rel_pct"] for x in paper]))
    out[0] = (
        f"The paper's scheme as written restores the bias within 5 % by 60 s on {restored(paper)} seeds of the "
        f"paper's scenario (the paper: restored at 60 s) and follows it with a median RMS of {med:.2f} % (the "
        "paper: ≈ 1 %). " + out[0]
    )
    for label, _, r in ladder_results(runs, 0):
        out.append(
            f"| {label} | {restored(r)} | " + " | ".join(spread([x[k] for x in r], f) for k, _, f in keys) + " |"
        )
    return "\n".join(out)


def block_tau(runs: Runs) -> str:
    """The stationary observer's time constant, and the steady-state Kalman gains used as constants."""
    from astrosins import _native

    out = [
        "The paper's observer with a critically damped double pole of time constant τ "
        "(`luenberger::double_pole_gains`), and with the steady-state gains of the per-axis Kalman recursion "
        f"for the sensor noise (`luenberger::steady_state`) used as constants; {runs.seeds} seeds, median "
        "(min–max); the rest of the scheme as `sins-paper`.",
        "",
        "| set | gains | g1 | g2 [1/s] | restored by 60 s | bias within 5 % [s] | bias RMS ≥ 60 s [%] "
        "| att. routes [″] |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for i in (0, 1):
        cases: list[tuple[str, Callable[[Telemetry, float], tuple[float, float]]]] = [
            (f"double pole τ = {tau:g} s", lambda tel, to, tau=tau: _native.luenberger_double_pole_gains(tau, to))
            for tau in (5.0, 8.0, 10.0, 12.0, 15.0, 20.0)
        ]
        cases.append(
            (
                "steady-state Kalman gains",
                lambda tel, to: _native.luenberger_steady_state_gains(
                    noise_from_telemetry(tel).arw_rad_rt_s,
                    noise_from_telemetry(tel).rrw_rad_s_rt_s,
                    noise_from_telemetry(tel).star_noise_rad,
                    to,
                ),
            )
        )
        for label, gains in cases:
            res, g = [], (math.nan, math.nan)
            for seed in runs.seed_list(i):
                tel = runs.tel(i, seed)
                cfg = paper_config(tel.gyro, tel.star, SinsConfig(tp_s=float(tel.meta.tp_s)))
                g = gains(tel, float(tel.meta.to_s))
                res.append(sins_summary(tel, replace(cfg, g1=g[0], g2_per_s=g[1])))
            restored = sum(x["bias_settle_5pct_s"] <= PAPER_SETTLE_S for x in res)
            out.append(
                f"| {SETS[i][0]} | {label} | {g[0]:.4g} | {g[1]:.3g} | {restored}/{len(res)} | "
                + " | ".join(
                    spread([x[k] for x in res], f)
                    for k, f in (
                        ("bias_settle_5pct_s", "{:.1f}"),
                        ("bias_rms_rel_pct", "{:.2f}"),
                        ("att_rms_route_arcsec", "{:.3f}"),
                    )
                )
                + " |"
            )
    return "\n".join(out)


def drift_rows() -> list[tuple[str, float, float, float, float]]:
    """(case, max 32 Hz, final 32 Hz, max 64 Hz, final 64 Hz) [″]: pure inertial from the true attitude,
    exact increments (no noise, bias, m, Δ), the paper's 240 s motion, estimates at Tp = 0.125 s."""
    cases = {
        "sins (strapdown, every increment)": lambda tel: SinsConfig(tp_s=0.125),
        "pasted cubic of the raw increments": lambda tel: SinsConfig(tp_s=0.125, to_s=0.25, integration="pasted_cubic"),
        "sins-paper (pasted cubic of the SG-filtered increments)": lambda tel: paper_config(
            tel.gyro, None, SinsConfig(tp_s=0.125, to_s=0.25)
        ),
    }
    vals: dict[str, list[float]] = {k: [] for k in cases}
    for tq in (1.0 / 32.0, 1.0 / 64.0):
        ov = {
            "gyro.noise_arcsec_per_increment": 0.0,
            "gyro.bias_arcsec_s": [0.0, 0.0, 0.0],
            "gyro.scale_error": 0.0,
            "gyro.misalignment_arcsec": [0.0, 0.0, 0.0],
            "timing.tq_s": tq,
        }
        tel = simulate(None, seed=1, overrides=ov)
        assert tel.truth is not None
        for name, make in cases.items():
            est = run_sins(tel.gyro, None, make(tel), initial_quaternion=tel.truth.q[0])
            n = np.linalg.norm(metrics.errors(est, tel.truth).attitude_arcsec, axis=1)
            vals[name] += [float(n.max()), float(n[-1])]
    return [(k, *v) for k, v in vals.items()]  # type: ignore[misc]


def block_drift() -> str:
    out = [
        "Noise-free, pure inertial from the true attitude, the paper's 240 s motion (routes and 4.9 °/s slews), "
        "exact increments (`astrosins.simulate` with no noise, bias, m or Δ); attitude error norm [″] "
        "(the paper: ≤ 0.00025″ in 720 s at 64 Hz on its own motion).",
        "",
        "| integration | max, 32 Hz | end, 32 Hz | max, 64 Hz | end, 64 Hz |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, *v in drift_rows():
        out.append(f"| {name} | " + " | ".join(f"{x:.2g}" for x in v) + " |")
    return "\n".join(out)


HEADLINE_METHODS = ("sins", "sins-paper", "mekf", "mekf-gated", "smoother", "numpy-mekf")


def block_readme_headline(runs: Runs) -> str:
    """`astrosins demo`'s pipeline over the seeds: simulate → calibrate → every estimator (README)."""
    from astrosins.baselines import route_bound_arcsec

    res: dict[str, list[dict[str, float]]] = {m: [] for m in HEADLINE_METHODS}
    calib: list[tuple[float, float]] = []
    bound = math.nan
    for seed in runs.seed_list(0):
        tel = runs.tel(0, seed)
        cal = calibrate(tel.gyro, tel.star)
        true = calibration_from_telemetry(tel)
        d = (np.asarray(cal.misalignment_rad) - np.asarray(true.misalignment_rad)) * ARCSEC_PER_RAD
        calib.append((1e6 * abs(cal.scale_error - true.scale_error), float(np.linalg.norm(d))))
        conf = EstimatorConfig(noise=noise_from_telemetry(tel))
        for m in HEADLINE_METHODS:
            est = (
                numpy_mekf_estimate(tel, cal)
                if m == "numpy-mekf"
                else run(m, tel.gyro, tel.star, config=conf, calibration=cal)
            )
            res[m].append(metrics.summary(est, tel))
        bound = route_bound_arcsec(conf.noise, float(tel.meta.to_s), float(tel.meta.tp_s))
    drift = {name: (v[2], v[0]) for name, *v in drift_rows()}
    rows = [
        ("bias within 5 % of truth by [s]", "60", "bias_settle_5pct_s", "{:.1f}"),
        ("bias RMS after 60 s [%]", "≈ 1", "bias_rms_rel_pct", "{:.2f}"),
        ("attitude RMS on routes [″]", "—", "att_rms_route_arcsec", "{:.3f}"),
        ("attitude RMS on maneuvers [″] (no AS for the SINS)", "—", "att_rms_maneuver_arcsec", "{:.3f}"),
        ("rate RMS on routes [″/s]", "—", "rate_rms_route_arcsec_s", "{:.3f}"),
    ]
    head = " | ".join(HEADLINE_METHODS)
    out = [
        f"`astrosins demo`'s pipeline on {runs.seeds} seeds of the paper's §9 scenario (simulate → offline "
        "calibration → every estimator with the estimated calibration, tuned with the simulated noise); "
        "median (min–max) over the seeds, errors against the simulated truth. `sins-paper` is the paper's "
        "scheme as written, `mekf-gated` the MEKF using the star tracker only where the SINS does "
        "(|ω| ≤ 0.5 °/s), `numpy-mekf` the tests' independent NumPy MEKF (`tests/ut_baselines_support.py`; "
        "no gate); rates: causal for the MEKFs, centred for the SINS and the smoother "
        "([docs/accuracy-paper.md](docs/accuracy-paper.md) has both for each).",
        "",
        f"| | paper §9 | {head} | analytic bound |",
        "|---|---:|" + "---:|" * len(HEADLINE_METHODS) + "---:|",
    ]
    for label, paper, key, fmt in rows:
        cells = [spread([x[key] for x in res[m]], fmt) for m in HEADLINE_METHODS]
        b = f"{bound:.3f}" if key == "att_rms_route_arcsec" else ""
        out.append(f"| {label} | {paper} | " + " | ".join(cells) + f" | {b} |")
    out.append("| bias restored by 60 s (seeds) | | " + " | ".join(restored(res[m]) for m in HEADLINE_METHODS) + " | |")
    blank = " | " * (len(HEADLINE_METHODS) - 1)
    out.append(f"| scale error \\|m̂ − m\\| [ppm] | 250 | {spread([c[0] for c in calib], '{:.2f}')}{blank} | |")
    out.append(f"| misalignment \\|Δ̂ − Δ\\| (norm) [″] | ≈ 3 | {spread([c[1] for c in calib], '{:.2f}')}{blank} | |")
    d_s = drift["sins (strapdown, every increment)"][0]
    d_p = drift["sins-paper (pasted cubic of the SG-filtered increments)"][0]
    pad = " | " * (len(HEADLINE_METHODS) - 2)
    out.append(
        "| integration drift, noise-free, max over 240 s at 64 Hz [″] | 0.00025 (720 s) "
        f"| {d_s:.2g} | {d_p:.2g}{pad} | |"
    )
    return "\n".join(out)


BLOCKS: dict[str, tuple[Path, Callable[[Runs], str]]] = {
    "paper-ladder": (DOC, block_ladder),
    "paper-without": (DOC, block_without),
    "paper-tau": (DOC, block_tau),
    "paper-drift": (DOC, lambda runs: block_drift()),
    "sins-drift": (SINS_DOC, lambda runs: block_drift()),
    "rates": (DOC, block_rates),
    "baselines-rates": (ROOT / "docs" / "baselines.md", block_rates),
    "readme-headline": (README, block_readme_headline),
    "readme-ladder": (README, block_readme_ladder),
}
#: Blocks cheap enough for the quick test to regenerate and compare (tests/ut_generated_docs.py).
QUICK = ("paper-drift", "sins-drift")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="seeds per parameter set")
    ap.add_argument("--blocks", default=",".join(BLOCKS), help="comma-separated block names")
    ap.add_argument("--check", action="store_true", help="compare with the documents instead of writing")
    args = ap.parse_args(argv)
    runs = Runs(args.seeds)
    failed = []
    for name in args.blocks.split(","):
        path, fn = BLOCKS[name]
        body = fn(runs) + "\n"
        if args.check:
            current = gendoc.blocks(path.read_text(encoding="utf-8")).get(name, ("", ""))[1]
            if not gendoc.same_numbers(current, body, 0.02):
                failed.append(name)
                print(f"{path.name}: block {name} differs from a regeneration", file=sys.stderr)
        else:
            gendoc.write_block(path, name, body)
            print(f"wrote block {name} of {path.relative_to(ROOT)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
