"""Time and peak memory of ``astrosins estimate`` on long passes (BENCHMARKS.md, "Long passes").

For each duration the paper's segment plan is repeated (``astrosins.simulate.repeated_scenario``)
at 64 Hz gyro / 4 Hz star tracker (Tq = 1/64 s, the paper's ARW 0.074″/√s = 0.0092″ per increment),
simulated once with ``astrosins simulate`` into ``DIR/<H>h`` (kept for the next run), and every
method runs through ``astrosins estimate`` (no --config: the noise is learned from the telemetry)
as a child process whose wall time, CPU time (user + system) and peak resident set (``wait4``
rusage) are measured. The time and memory are fitted linearly in the duration (least squares over
the durations run) and extrapolated to 7 days. The table goes between the markers of BENCHMARKS.md
with ``--write``.

Run: ``.venv/bin/python benches/bench_memory.py --dir /tmp/astrosins-long [--hours 1 6 24] [--write]``
(24 h: ≈ 2 GB of files and 2 GB of memory for the simulation, a few minutes).
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from astrosins import simulate, streaming

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "BENCHMARKS.md"
START, END = "<!-- long-passes:start -->", "<!-- long-passes:end -->"
METHODS = ("sins", "mekf", "smoother")
#: 64 Hz gyro with the paper's angle random walk (0.0735″/√s × √(1/64 s) = 0.0092″ per increment).
OVERRIDES = {"timing.tq_s": 0.015625, "gyro.noise_arcsec_per_increment": 0.0092}
EXTRAPOLATE_H = 7 * 24
GOAL_MB = 400


@dataclass
class Run:
    wall_s: float
    cpu_s: float
    rss_mb: float


def child(cmd: list[str]) -> Run:
    """Runs ``cmd`` (output discarded) and measures it alone (``os.wait4``: this child's rusage)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    err = p.stderr.read().decode() if p.stderr else ""
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{err}")
    return Run(wall, ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024)  # ru_maxrss: KiB on Linux


def telemetry(root: Path, hours: float, fmt: str) -> tuple[Path, Run | None]:
    d = root / f"{hours:g}h-{fmt}"
    if (d / f"gyro.{fmt}").exists():
        return d, None
    root.mkdir(parents=True, exist_ok=True)
    scenario = root / f"paper-{hours:g}h-64hz.toml"
    scenario.write_text(simulate.validate(simulate.repeated_scenario("paper", hours * 3600.0), overrides=OVERRIDES))
    exe = Path(sys.executable).with_name("astrosins")
    return d, child([str(exe), "simulate", str(scenario), "--out", str(d), "--format", fmt])


def fit(hours: list[float], values: list[float]) -> tuple[float, float, float]:
    """(a, b, largest relative residual) of values ≈ a + b·hours."""
    h, v = np.asarray(hours), np.asarray(values)
    b, a = np.polyfit(h, v, 1)
    return float(a), float(b), float(np.max(np.abs(a + b * h - v) / v))


def table(results: dict[tuple[str, float], Run], rows: dict[float, int], hours: list[float]) -> list[str]:
    out = [
        "| method | pass | gyro rows | wall [s] | CPU [s] | CPU per gyro row [µs] | peak RSS [MB] |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for m in METHODS:
        for h in hours:
            r = results[(m, h)]
            out.append(
                f"| {m} | {h:g} h | {rows[h]:,} | {r.wall_s:.1f} | {r.cpu_s:.1f} | "
                f"{1e6 * r.cpu_s / rows[h]:.2f} | {r.rss_mb:.0f} |"
            )
    # Memory: over the passes longer than the prefix (shorter ones are read whole into it).
    long = [h for h in hours if rows[h] > streaming.LEARN_ROWS] or hours
    out += [
        "",
        f"Linear fits and 7 days ({EXTRAPOLATE_H} h) from them: CPU over {', '.join(f'{h:g}' for h in hours)} h; "
        f"peak RSS over the passes longer than the {streaming.LEARN_ROWS:,}-row prefix "
        f"({', '.join(f'{h:g}' for h in long)} h):",
        "",
    ]
    out += [
        "| method | CPU [s] = a + b·hours | largest residual | 7 days CPU | peak RSS [MB] = c + d·hours | 7 days RSS |",
        "|---|---|---:|---:|---|---:|",
    ]
    for m in METHODS:
        cpu = fit(hours, [results[(m, h)].cpu_s for h in hours])
        rss = fit(long, [results[(m, h)].rss_mb for h in long]) if len(long) > 1 else (0.0, 0.0, 0.0)
        week_cpu_min = (cpu[0] + cpu[1] * EXTRAPOLATE_H) / 60
        out.append(
            f"| {m} | {cpu[0]:.2f} + {cpu[1]:.2f}·h | {100 * cpu[2]:.1f} % | {week_cpu_min:.1f} min "
            f"| {rss[0]:.0f} + {rss[1]:.2f}·h | {rss[0] + rss[1] * EXTRAPOLATE_H:.0f} |"
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", type=Path, default=Path("/tmp/astrosins-long"))
    ap.add_argument("--hours", type=float, nargs="+", default=[1.0, 6.0, 24.0])
    ap.add_argument("--format", default="csv", choices=("csv", "parquet"))
    ap.add_argument("--write", action="store_true", help="write the table into BENCHMARKS.md")
    args = ap.parse_args()
    exe = Path(sys.executable).with_name("astrosins")
    results: dict[tuple[str, float], Run] = {}
    rows: dict[float, int] = {}
    lines = []
    for h in args.hours:
        d, sim = telemetry(args.dir, h, args.format)
        rows[h] = round(h * 3600 * 64)
        if sim is not None:
            lines.append(f"simulate {h:g} h: {sim.wall_s:.0f} s, peak RSS {sim.rss_mb:.0f} MB")
        for m in METHODS:
            out = d / f"estimate_{m}.{args.format}"
            cmd = [str(exe), "estimate", "--gyro", str(d / f"gyro.{args.format}"), "--star",
                   str(d / f"star.{args.format}"), "--method", m, "--out", str(out)]  # fmt: skip
            results[(m, h)] = r = child(cmd)
            print(
                f"{m:9s} {h:5g} h: wall {r.wall_s:7.1f} s, CPU {r.cpu_s:7.1f} s, peak RSS {r.rss_mb:6.0f} MB",
                flush=True,
            )
    load = os.getloadavg()
    body = [
        f"`{Path(sys.executable).name} benches/bench_memory.py --dir {args.dir} --hours "
        f"{' '.join(f'{h:g}' for h in args.hours)} --format {args.format}{' --write' if args.write else ''}` — "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load average "
        f"{load[0]:.1f} at the end (CPU time is the figure to compare; wall time grows with the load):",
        "",
        *table(results, rows, args.hours),
        "",
        *lines,
    ]
    print("\n".join(body))
    if args.write:
        text = BENCHMARKS.read_text()
        if START in text and END in text:
            head, rest = text.split(START, 1)
            text = head + START + "\n" + "\n".join(body) + "\n" + END + rest.split(END, 1)[1]
        else:
            text = text.rstrip("\n") + f"\n\n{START}\n" + "\n".join(body) + f"\n{END}\n"
        BENCHMARKS.write_text(text)


if __name__ == "__main__":
    main()
