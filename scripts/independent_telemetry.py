"""Every astrosins estimator on telemetry from Basilisk (a simulator other than ours), through the CLI
as a user runs it: told the true noise (``astrosins estimate --config noise.toml``) and with no
configuration. Prints one table (route and maneuver attitude RMS, bias settling time, run status)
and, with ``--out``, writes it into docs/independent-validation.md between its markers.

    .venv/bin/python scripts/independent_telemetry.py --out docs/independent-validation.md

Scenarios: one factor at a time around a 300 s agile pass at 64/4 Hz with a 2″ tracker, 0.02″ gyro
and 0.5″ wheel jitter — the rate pairs 32/4, 50/5, 64/4, 100/10, 200/4 Hz, star/gyro noise from
0.3″/0.005″ to 5″/0.1″, no jitter, a clock at t0 = 1e9 s, three heads with 5× boresight noise —
each on ``--seeds`` seeds (the motion, the wheels' phases and every noise stream change with the seed).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from astrosins.telemetry import EstimateData  # noqa: E402
from independent import basilisk_telemetry as bt  # noqa: E402
from independent import truth_metrics as tm  # noqa: E402
from independent.basilisk_scenario import RAD_PER_ARCSEC, BasiliskScenario  # noqa: E402

METHODS = ("sins", "mekf", "mekf-gated", "smoother")
CONFIGS = ("true noise", "no config")
BEGIN = "<!-- independent-telemetry:begin -->"
END = "<!-- independent-telemetry:end -->"
OPTIMUM_BEGIN = "<!-- independent-optimum:begin -->"
OPTIMUM_END = "<!-- independent-optimum:end -->"
SPEED_BEGIN = "<!-- independent-speed:begin -->"
SPEED_END = "<!-- independent-speed:end -->"
BASE = BasiliskScenario()


def scenarios() -> list[tuple[str, BasiliskScenario]]:
    """(group, scenario) one factor at a time around :data:`BASE` (seed set later)."""
    out = [("rates", replace(BASE, gyro_hz=g, star_hz=s)) for g, s in ((32, 4), (50, 5), (64, 4), (100, 10), (200, 4))]
    out += [
        ("noise", replace(BASE, star_noise_arcsec=st, gyro_noise_arcsec=g))
        for st, g in ((0.3, 0.005), (5.0, 0.1), (0.3, 0.1), (5.0, 0.005))
    ]
    out.append(("jitter", replace(BASE, jitter_arcsec=0.0)))
    out.append(("jitter", replace(BASE, jitter_arcsec=5.0, star_noise_arcsec=0.3, gyro_noise_arcsec=0.005)))
    out += [
        ("clock", replace(BASE, gyro_hz=g, star_hz=s, clock_offset_s=t0))
        for g, s, t0 in ((64, 4, 1e9), (50, 5, 1e9), (64, 4, 1000.1))
    ]
    out.append(("heads", replace(BASE, heads=3, star_boresight_factor=5.0)))
    return out


@dataclass(frozen=True)
class Outcome:
    """One CLI run: exit code, the error line when refused, and the figures when it wrote estimates."""

    exit_code: int
    message: str
    figures: tm.Figures | None
    rows_written: int = 0


def _read_estimate_csv(path: Path) -> EstimateData:
    """The estimate file read with numpy (not astrosins's reader): t, q0..q3, wx..wz, bx..bz, after
    the ``# key = value`` header lines."""
    with open(path, encoding="utf-8") as fh:
        skip = sum(1 for _ in iter(lambda: fh.readline().startswith("#"), False))
    data = np.genfromtxt(path, delimiter=",", names=True, skip_header=skip)
    data = np.atleast_1d(data)
    cols = data.dtype.names or ()
    if len(data) == 0 or "t" not in cols:
        return EstimateData(np.zeros(0), np.zeros((0, 4)), np.zeros((0, 3)), np.zeros((0, 3)))

    def stack(names: Iterable[str]) -> np.ndarray:
        return np.column_stack([np.asarray(data[n], dtype=np.float64) for n in names])

    return EstimateData(
        np.asarray(data["t"], dtype=np.float64),
        stack(("q0", "q1", "q2", "q3")),
        stack(("wx", "wy", "wz")),
        stack(("bx", "by", "bz")),
    )


def run_cli(method: str, files: dict[str, Path], config: Path | None, work: Path, scn: BasiliskScenario) -> Outcome:
    """``astrosins estimate`` in-process (typer's runner: the CLI's own code, exit code and stderr)."""
    from typer.testing import CliRunner

    from astrosins.cli import app

    out = work / f"est-{method}-{'true' if config else 'none'}.csv"
    args = ["estimate", "--gyro", str(files["gyro"]), "--star", str(files["star"]), "--out", str(out)]
    args += ["--method", method] + (["--config", str(config)] if config is not None else [])
    result = CliRunner().invoke(app, args)
    err = (result.stderr or "").strip().splitlines()
    message = next((ln for ln in err if ln.startswith("astrosins")), err[-1] if err else "")
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        return Outcome(1, f"traceback: {type(result.exception).__name__}: {result.exception}", None)
    if result.exit_code != 0 or not out.exists():
        return Outcome(result.exit_code, message, None)
    est = _read_estimate_csv(out)
    return Outcome(0, "", tm.figures(est, bt.telemetry(scn)), len(est))


def run_scenario(scn: BasiliskScenario) -> dict[tuple[str, str], Outcome]:
    """Every method × configuration on one pass (files in a temporary directory)."""
    res: dict[tuple[str, str], Outcome] = {}
    with tempfile.TemporaryDirectory(prefix="bsk-") as tmp:
        work = Path(tmp)
        files = bt.write_files(scn, work)
        for m in METHODS:
            for c in CONFIGS:
                res[(m, c)] = run_cli(m, files, files["noise"] if c == "true noise" else None, work, scn)
    return res


def status_of(o: Outcome) -> str:
    """ok, or why not: refused (exit code + message), exit 0 without a comparable row, non-finite."""
    if o.exit_code != 0:
        return f"exit {o.exit_code}: {o.message}"
    assert o.figures is not None
    if o.rows_written == 0:
        return "exit 0 with a header-only estimate file"
    if o.figures.rows == 0:
        return f"exit 0 but none of the {o.rows_written} estimate rows falls on the truth clock"
    if not math.isfinite(o.figures.route_rms_arcsec):
        return "exit 0 but non-finite estimates"
    return "ok"


def _fmt(x: float) -> str:
    if not math.isfinite(x):
        return "never" if x == math.inf else "—"
    return f"{x:.3g}" if x < 1000 else f"{x:.0f}"


def cell(outs: list[Outcome], notes: dict[str, int]) -> str:
    """median route RMS (worst) · median maneuver RMS · median settling time, or the status note."""
    bad = [status_of(o) for o in outs if status_of(o) != "ok"]
    if bad:
        key = bad[0]
        notes.setdefault(key, len(notes) + 1)
        return f"{'refused' if not key.startswith('exit 0') else 'WRONG, exit 0'} [{notes[key]}] {len(bad)}/{len(outs)}"
    figs = [o.figures for o in outs if o.figures is not None]
    route = [f.route_rms_arcsec for f in figs]
    man = statistics.median(f.maneuver_rms_arcsec for f in figs)
    settle = statistics.median(f.bias_settle_s for f in figs)
    return f"{_fmt(statistics.median(route))} ({_fmt(max(route))}) · {_fmt(man)} · {_fmt(settle)}"


def bound(scn: BasiliskScenario) -> tuple[float, float]:
    """The optimum (per-axis Kalman filter, the heads' noise fused by information Σ C_h D_h⁻² C_hᵀ,
    D_h = diag(σ, σ, kσ) in the head's axes): the steady-state route norm RMS of the attitude [″], and
    the norm 1σ of the bias at the end of the pass (star samples all through, from the MEKF's initial
    σ) as a percentage of |b|."""
    from independent.basilisk_scenario import head_mount, quaternion_to_dcm

    sigma = scn.star_noise_arcsec * RAD_PER_ARCSEC
    d_inv2 = np.diag([sigma**-2, sigma**-2, (sigma * scn.star_boresight_factor) ** -2])
    mounts = [quaternion_to_dcm(head_mount(h, scn.heads)) for h in range(scn.heads)]
    info = sum(c @ d_inv2 @ c.T for c in mounts)
    sigma_axes = np.sqrt(np.diag(np.linalg.inv(info)))
    sigma_v = scn.gyro_noise_arcsec * RAD_PER_ARCSEC / math.sqrt(scn.tq_s)
    post = [
        tm.riccati_post_update(float(sn), sigma_v, scn.rrw_arcsec_s_rt_s * RAD_PER_ARCSEC, scn.to_s)
        for sn in sigma_axes
    ]
    att = math.sqrt(sum(p[0] ** 2 for p in post)) / RAD_PER_ARCSEC
    n = round(scn.duration_s / scn.to_s) + 1
    end = [
        tm.end_of_pass_bias_sigma_rad(
            n,
            scn.to_s,
            float(sn),
            sigma_v,
            scn.rrw_arcsec_s_rt_s * RAD_PER_ARCSEC,
            3600 * RAD_PER_ARCSEC,
            10 * RAD_PER_ARCSEC,
        )
        for sn in sigma_axes
    ]
    bias = math.sqrt(sum(b * b for b in end)) / math.hypot(*scn.bias_arcsec_s) / RAD_PER_ARCSEC
    return att, 100.0 * bias


def table(results: list[tuple[str, BasiliskScenario, list[dict[tuple[str, str], Outcome]]]]) -> str:
    lines = [
        "| scenario | config | bound [″] | bias σ | " + " | ".join(METHODS) + " |",
        "|---|---|---:|---:|" + "---:|" * len(METHODS),
    ]
    notes: dict[str, int] = {}
    for _group, scn, runs in results:
        name = scn.label().rsplit(" s", 1)[0]
        for c in CONFIGS:
            cells = [cell([r[(m, c)] for r in runs], notes) for m in METHODS]
            att, bias = bound(scn)
            lines.append(f"| {name} | {c} | {att:.3g} | {bias:.2g} % | " + " | ".join(cells) + " |")
    lines.append("")
    for msg, k in notes.items():
        lines.append(f"[{k}] {msg}  ")
    return "\n".join(lines) + "\n"


def write_doc(path: Path, text: str, begin: str = BEGIN, end: str = END) -> None:
    """Replaces what lies between the markers ``begin`` and ``end`` of ``path`` (atomically)."""
    doc = path.read_text()
    if begin not in doc or end not in doc:
        raise SystemExit(f"{path}: markers {begin} / {end} not found")
    head, rest = doc.split(begin, 1)
    _, tail = rest.split(end, 1)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(head + begin + "\n" + text + end + tail)
    tmp.replace(path)


def speed() -> str:
    """Wall time of one 300 s Basilisk pass per rate pair (seed 1), and of its export to the contract."""
    import os
    import platform

    t = time.perf_counter()
    import Basilisk.simulation.spacecraft  # noqa: F401  (the one-time import, timed apart)

    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    cpu = platform.processor() or platform.machine()
    lines = [
        f"Generated by `python scripts/independent_telemetry.py --speed` ({cpu}, "
        f"{os.cpu_count()} cores, load average {load} while it ran). Basilisk import: "
        f"{time.perf_counter() - t:.2f} s (once per process).",
        "",
        "| pass | Basilisk run [s] | export to the contract [s] | increments |",
        "|---|---:|---:|---:|",
    ]
    for _group, scn in scenarios()[:5]:
        t = time.perf_counter()
        run = bt.run_basilisk(scn)
        t_run = time.perf_counter() - t
        tel = bt.telemetry(scn)
        lines.append(f"| {scn.label()} | {run.wall_s:.2f} | {time.perf_counter() - t - t_run:.3f} | {len(tel.gyro)} |")
    return "\n".join(lines) + "\n"


def optimum(seeds: list[int]) -> str:
    """Each estimator told the true noise against the optimum for the pass (the ratio the validation
    tests bound): route rows after 60 s, per axis, pooled over ``seeds`` on the default pass."""
    from astrosins import _toml as tomllib
    from astrosins import estimate
    from astrosins.config import EstimatorConfig, noise_from_table

    runs: dict[str, list[tm.RouteErrors]] = {m: [] for m in METHODS}
    for seed in seeds:
        scn = replace(BASE, seed=seed)
        tel = bt.telemetry(scn)
        conf = EstimatorConfig(noise=noise_from_table(tomllib.loads(bt.noise_toml(scn))["sensors"]))
        for m in METHODS:
            est = estimate.run(m, tel.gyro, tel.star, config=conf)
            runs[m].append(tm.route_errors(est, tel, gated=m in ("sins", "mekf-gated"), smooth=m == "smoother"))
        bt.telemetry.cache_clear()
        bt.run_basilisk.cache_clear()
    lines = [
        f"Route RMS / optimum per axis, pooled over seeds {seeds[0]}–{seeds[-1]} ({BASE.label().rsplit(' s', 1)[0]}):",
        "",
        "| method | x | y | z | per-seed range |",
        "|---|---:|---:|---:|---:|",
    ]
    for m, r in runs.items():
        ratio = tm.pooled_ratio(r)
        each = np.concatenate([tm.pooled_ratio([x]) for x in r])
        lines.append(f"| {m} | {ratio[0]:.3f} | {ratio[1]:.3f} | {ratio[2]:.3f} | {each.min():.2f}–{each.max():.2f} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,2,3", help="comma-separated seeds (default 1,2,3)")
    ap.add_argument("--duration", type=float, default=BASE.duration_s, help="pass length [s]")
    ap.add_argument("--only", default="", help="comma-separated scenario groups (rates, noise, jitter, clock, heads)")
    ap.add_argument("--out", type=Path, help="markdown file to write the table into (between its markers)")
    ap.add_argument("--speed", action="store_true", help="only time one pass per rate pair and exit")
    ap.add_argument("--optimum", action="store_true", help="only the ratio to the pass optimum over --seeds and exit")
    args = ap.parse_args()
    if args.optimum:
        text = f"Generated by `python scripts/independent_telemetry.py --optimum --seeds {args.seeds}`.\n\n"
        text += optimum([int(s) for s in args.seeds.split(",") if s.strip()])
        print(text)
        if args.out is not None:
            write_doc(args.out, text, OPTIMUM_BEGIN, OPTIMUM_END)
        return 0
    if args.speed:
        text = speed()
        print(text)
        if args.out is not None:
            write_doc(args.out, text, SPEED_BEGIN, SPEED_END)
        return 0
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    groups = {g.strip() for g in args.only.split(",") if g.strip()}
    start = time.perf_counter()
    results = []
    sim_s = []
    for group, scn in scenarios():
        if groups and group not in groups:
            continue
        runs = []
        for seed in seeds:
            s = replace(scn, seed=seed, duration_s=args.duration)
            runs.append(run_scenario(s))
            sim_s.append(bt.telemetry(s).meta["basilisk_wall_s"])
            bt.telemetry.cache_clear()
            bt.run_basilisk.cache_clear()
        results.append((group, scn, runs))
        print(f"{scn.label().rsplit(' s', 1)[0]}: done ({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    cmd = "python scripts/independent_telemetry.py" + (f" --seeds {args.seeds}" if args.seeds != "1,2,3" else "")
    cmd += f" --duration {args.duration:g}" if args.duration != BASE.duration_s else ""
    header = (
        f"Generated by `{cmd}` (seeds {', '.join(map(str, seeds))}; {len(sim_s)} Basilisk passes of "
        f"{args.duration:g} s, median {statistics.median(sim_s):.2f} s each, whole run "
        f"{time.perf_counter() - start:.0f} s). Cells: median route attitude RMS [″] (worst seed) · "
        "median maneuver RMS [″] · median time [s from the start] after which the bias stays within 5 % "
        "of |b| (`never`: not by the end). `bound`: route attitude RMS of the steady-state optimum (per-axis "
        "Riccati, heads fused); `bias σ`: the optimal filter's bias 1σ (norm, % of |b|) at the end of the pass.\n\n"
    )
    text = header + table(results)
    print(text)
    if args.out is not None:
        write_doc(args.out, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
