"""Fault campaign through the command line: every fault of tests/fault_injection.py on several
scenarios and seeds, every estimator (`astrosins estimate --method sins|mekf|mekf-gated|smoother`,
the noise learned from the faulted telemetry as by default, the clean pass's calibration) and
`astrosins calibrate`, each a fresh process. Prints the tally

    survived / degraded / refused / wrong-without-warning / broken

(definitions in tests/fault_injection.py and docs/faults.md; *broken* is a panic, a traceback, an
exit code other than 0 and 2, a refusal longer than one line, a run past the timeout, or a file left
behind). The goal is zero in the last two columns.

    python scripts/fault_campaign.py                       # 3 scenarios × 2 seeds, 2 workers
    python scripts/fault_campaign.py --write-doc           # and the tables into docs/faults.md
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import zlib
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import fault_injection as fi  # noqa: E402
from astrosins import io  # noqa: E402
from astrosins import simulate as sim  # noqa: E402
from astrosins.calibrate import read_calibration_json  # noqa: E402
from astrosins.telemetry import Telemetry  # noqa: E402

ASTROSINS = str(Path(sys.executable).with_name("astrosins"))
#: A run taking longer than this is a hang (a CLI run of these passes takes ≈ 1–3 s).
TIMEOUT_S = 120.0
VERDICTS = ("survived", "degraded", "refused", "wrong", "broken")
#: The files a run may leave in its directory (inputs and its own outputs).
INPUTS = {"gyro.csv", "star.csv"}


@dataclass(frozen=True)
class Outcome:
    scenario: str
    seed: int
    fault: str
    method: str
    verdict: str
    detail: str
    seconds: float


def cli(args: list[str], cwd: Path) -> tuple[int | None, str, float]:
    """(exit code or None on timeout, stderr + stdout, seconds)."""
    t0 = time.perf_counter()
    try:
        r = subprocess.run([ASTROSINS, *args], cwd=cwd, capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return None, "timeout", time.perf_counter() - t0
    return r.returncode, r.stderr + r.stdout, time.perf_counter() - t0


def broken_because(code: int | None, output: str, directory: Path, outputs: set[str]) -> str | None:
    """Why a finished run is broken, or None (module doc)."""
    if code is None:
        return f"no end within {TIMEOUT_S:g} s"
    if "Traceback" in output or "panicked" in output:
        return "traceback: " + output.strip().splitlines()[-1][:120]
    if code not in (0, 2):
        return f"exit {code}"
    if code == 2 and len([ln for ln in output.splitlines() if ln.strip()]) != 1:
        return "refusal longer than one line"
    left = {p.name for p in directory.iterdir()} - INPUTS - outputs
    if left:
        return "left behind: " + ", ".join(sorted(left))
    return None


def warnings_of(output: str) -> list[str]:
    return [ln[len("warning: ") :] for ln in output.splitlines() if ln.startswith("warning: ")]


def write_pass(directory: Path, gyro, star) -> None:  # type: ignore[no-untyped-def]
    directory.mkdir(parents=True, exist_ok=True)
    io.write_gyro(directory / "gyro.csv", gyro)
    io.write_star(directory / "star.csv", star)


def estimate(directory: Path, method: str, calib: Path, extra: list[str]) -> tuple[int | None, str, float]:
    args = ["estimate", "--gyro", "gyro.csv", "--star", "star.csv", "--out", "est.csv", "--method", method]
    return cli([*args, "--calibration", str(calib), *extra], directory)


def tables_toml(tables: dict[str, dict[str, float]]) -> str:
    return "".join(f"\n[{t}]\n" + "".join(f"{k} = {v}\n" for k, v in kv.items()) for t, kv in tables.items())


class Pass:
    """One scenario and seed: the clean pass, its calibration and the reference figures."""

    def __init__(self, scenario: str, seed: int, work: Path) -> None:
        self.scenario, self.seed = scenario, seed
        self.tel: Telemetry = sim.simulate(scenario, seed=seed)
        self.dir = work / f"{scenario}-s{seed}"
        clean = self.dir / "clean"
        write_pass(clean, self.tel.gyro, self.tel.star)
        code, out, _ = cli(["calibrate", "--gyro", "gyro.csv", "--star", "star.csv", "--out", "calib.json"], clean)
        if code != 0:
            raise SystemExit(f"fault_campaign: the clean calibration of {scenario} seed {seed} failed: {out}")
        self.calib = clean / "calib.json"
        self.clean_cal = read_calibration_json(self.calib)
        self._refs: dict[tuple[str, float | None], fi.Figures] = {}
        self._lock = threading.Lock()

    def reference(self, method: str, from_s: float | None) -> fi.Figures:
        with self._lock:
            return self._reference(method, from_s)

    def _reference(self, method: str, from_s: float | None) -> fi.Figures:
        key = (method, from_s)
        if key not in self._refs:
            d = self.dir / f"ref-{method}-{from_s}"
            g, s = (self.tel.gyro, self.tel.star) if from_s is None else fi.cut(self.tel, from_s)
            write_pass(d, g, s)
            code, out, _ = estimate(d, method, self.calib, [])
            if code != 0:
                raise SystemExit(f"fault_campaign: the reference run {method} of {self.scenario} failed: {out}")
            self._refs[key] = fi.figures(io.read_estimate(d / "est.csv"), self.tel)
        return self._refs[key]


def slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def run_fault(p: Pass, fault: fi.Fault, methods: list[str]) -> list[Outcome]:
    rng = np.random.default_rng([zlib.crc32(fault.name.encode()), p.seed])
    f = fault.inject(p.tel, rng)
    base = p.dir / slug(fault.name)
    out = []
    # The calibration this fault's runs use: the clean pass's, or learned from the faulted pass.
    calib = p.calib
    if f.calibrate_on_fault:
        d = base / "calibration"
        write_pass(d, f.gyro, f.star)
        code, text, _ = cli(["calibrate", "--gyro", "gyro.csv", "--star", "star.csv", "--out", "calib.json"], d)
        calib = d / "calib.json" if code == 0 else p.calib
    for method in methods:
        # A fault restricted to some estimators (a run option, not the telemetry) skips the others;
        # `calibrate` sees only faults of the telemetry (every estimator's).
        if fault.methods is not None and method not in fault.methods:
            continue
        d = base / method
        write_pass(d, f.gyro, f.star)
        if method == "calibrate":
            out.append(calibrate_run(p, fault, d))
            continue
        extra: list[str] = []
        outputs = {"est.csv"}
        if f.tables:
            # The user's way to a rate limit: characterize, then the tables added to its TOML.
            cli(["characterize", "--gyro", "gyro.csv", "--star", "star.csv", "--out", "noise.toml"], d)
            with open(d / "noise.toml", "a", encoding="utf-8") as fh:
                fh.write(tables_toml(f.tables))
            extra += ["--config", "noise.toml"]
            outputs |= {"noise.toml", "noise_allan.png"}
        if f.initial_quaternion is not None:
            extra += ["--initial-quaternion", ",".join(f"{x:.17g}" for x in f.initial_quaternion)]
        code, text, secs = estimate(d, method, calib, extra)
        why = broken_because(code, text, d, outputs)
        if why:
            out.append(Outcome(p.scenario, p.seed, fault.name, method, "broken", why, secs))
        elif code == 2:
            out.append(Outcome(p.scenario, p.seed, fault.name, method, "refused", text.strip(), secs))
        else:
            figs = fi.figures(io.read_estimate(d / "est.csv"), p.tel)
            misses = fi.within(figs, p.reference(method, f.reference_from_s))
            v = fi.verdict(misses, warnings_of(text), fault)
            out.append(Outcome(p.scenario, p.seed, fault.name, method, v, "; ".join(misses), secs))
        shutil.rmtree(d)
    return out


def calibrate_run(p: Pass, fault: fi.Fault, d: Path) -> Outcome:
    code, text, secs = cli(["calibrate", "--gyro", "gyro.csv", "--star", "star.csv", "--out", "calib.json"], d)
    why = broken_because(code, text, d, {"calib.json"})
    if why:
        return Outcome(p.scenario, p.seed, fault.name, "calibrate", "broken", why, secs)
    if code == 2:
        return Outcome(p.scenario, p.seed, fault.name, "calibrate", "refused", text.strip(), secs)
    cal = read_calibration_json(d / "calib.json")
    misses, honest = fi.calibration_misses(cal, p.clean_cal, p.tel)
    v = "survived" if not misses else ("degraded" if honest or warnings_of(text) else "wrong")
    shutil.rmtree(d)
    return Outcome(p.scenario, p.seed, fault.name, "calibrate", v, "; ".join(misses), secs)


def table(outcomes: list[Outcome], rows: list[str], key: str) -> str:
    head = f"| {key} | " + " | ".join(VERDICTS) + " | runs |\n|---|" + "---:|" * (len(VERDICTS) + 1) + "\n"
    body = ""
    for r in rows:
        c = Counter(o.verdict for o in outcomes if getattr(o, key) == r)
        body += f"| {r} | " + " | ".join(str(c[v]) for v in VERDICTS) + f" | {sum(c.values())} |\n"
    c = Counter(o.verdict for o in outcomes)
    return head + body + "| **all** | " + " | ".join(f"**{c[v]}**" for v in VERDICTS) + f" | **{len(outcomes)}** |\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="paper,agile,agile-jitter")
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--methods", default=",".join((*fi.ESTIMATORS, "calibrate")))
    ap.add_argument("--faults", default="", help="comma-separated fault names (default: all)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--markdown", action="store_true", help="print only the tables and the wrong or broken runs")
    ap.add_argument("--write-doc", action="store_true", help="write the tables into docs/faults.md (campaign markers)")
    ap.add_argument("--keep", type=Path, help="work in this directory and keep it (default: a temporary one)")
    args = ap.parse_args()
    methods = args.methods.split(",")
    faults = [fi.FAULTS_BY_NAME[n] for n in args.faults.split(",")] if args.faults else list(fi.FAULTS)
    work = args.keep or Path(tempfile.mkdtemp(prefix="astrosins-faults-"))
    t0 = time.perf_counter()
    passes = [Pass(s, int(seed), work) for s in args.scenarios.split(",") for seed in args.seeds.split(",")]
    jobs = [(p, f) for p in passes for f in faults]
    with ThreadPoolExecutor(max_workers=max(1, args.workers)) as pool:
        outcomes = [o for batch in pool.map(lambda j: run_fault(j[0], j[1], methods), jobs) for o in batch]
    wall = time.perf_counter() - t0
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    by_method = table(outcomes, methods, "method")
    by_fault = table(outcomes, [f.name for f in faults], "fault")
    print(by_method)
    print(by_fault)
    bad = [o for o in outcomes if o.verdict in ("wrong", "broken")]
    for o in bad:
        print(f"{o.verdict}: {o.method} {o.scenario} s{o.seed} {o.fault}: {o.detail}")
    degraded = [o for o in outcomes if o.verdict == "degraded"]
    for o in degraded if not args.markdown else []:
        print(f"degraded: {o.method} {o.scenario} s{o.seed} {o.fault}: {o.detail}")
    seconds = sorted(o.seconds for o in outcomes)
    summary = (
        f"{len(outcomes)} runs on {len(passes)} passes ({args.scenarios} × seeds {args.seeds}) in {wall:.0f} s "
        f"(a run: median {seconds[len(seconds) // 2]:.1f} s, longest {seconds[-1]:.1f} s; "
        f"{os.cpu_count()} CPUs, {args.workers} workers)"
    )
    print(summary)
    if args.write_doc:
        write_doc(by_method, by_fault, summary, [o for o in outcomes if o.verdict == "degraded"])
    return 1 if bad else 0


def write_doc(by_method: str, by_fault: str, summary: str, degraded: list[Outcome]) -> None:
    """The tables between the campaign markers of docs/faults.md."""
    doc = ROOT / "docs" / "faults.md"
    text = doc.read_text(encoding="utf-8")
    kinds = Counter(f"{o.fault} ({o.method})" for o in degraded)
    listing = "; ".join(f"{k} × {n}" for k, n in sorted(kinds.items()))
    body = f"{by_method}\n{by_fault}\n{summary}. Degraded: {listing or 'none'}.\n"
    new, n = re.subn(
        r"(<!-- campaign -->\n).*?(<!-- /campaign -->)", lambda m: m.group(1) + body + m.group(2), text, flags=re.S
    )
    if n != 1:
        raise SystemExit("fault_campaign: docs/faults.md has no <!-- campaign --> markers")
    doc.write_text(new, encoding="utf-8")


if __name__ == "__main__":
    raise SystemExit(main())
