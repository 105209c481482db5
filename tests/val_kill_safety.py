"""Kill safety (docs/faults.md, "kill safety"): after ``kill -9`` of ``simulate``, ``estimate`` or
``montecarlo`` at any moment, the next run writing to the same place leaves nothing but its outputs —
the temporaries of the killed run are recognised (pid in the name, process gone) and removed.

The moments: a real ``kill -9`` after delays spread over a measured run, and three moments made
certain by a hook in the child process that stops it there (before any output, with half a file
written, with a complete temporary not yet renamed, part-way through moving a set of files in)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from astrosins import atomic, io, simulate
from astrosins.telemetry import GyroData
from conftest import FaultRow

pytestmark = pytest.mark.slow
PART = "kill safety"
ASTROSINS = str(Path(sys.executable).with_name("astrosins"))
# The child runs the real CLI; KILL_AT makes it stop (and signal readiness) at one moment:
# "write:N" in the N-th np.savetxt after half the rows, "replace:N" before the N-th rename of a temporary.
CHILD = r"""
import os, sys, time
import numpy as np
point, marker = os.environ.get("KILL_AT", ""), os.environ.get("KILL_MARKER", "")
calls = {"write": 0, "replace": 0}
def pause():
    open(marker, "w").close()
    time.sleep(600)
def counted(kind):
    calls[kind] += 1
    return point == f"{kind}:{calls[kind]}"
savetxt, replace = np.savetxt, os.replace
def slow_savetxt(fname, X, *a, **k):
    if counted("write"):
        savetxt(fname, X[: len(X) // 2], *a, **k)
        pause()
    savetxt(fname, X, *a, **k)
def slow_replace(src, dst, *a, **k):
    if ".astrosins-" in str(src) and counted("replace"):
        pause()
    replace(src, dst, *a, **k)
np.savetxt, os.replace = slow_savetxt, slow_replace
from astrosins.cli import main
sys.argv = ["astrosins", *sys.argv[1:]]
main()
"""


def _listing(d: Path) -> list[str]:
    return sorted(str(p.relative_to(d)) for p in d.rglob("*"))


def _hidden(d: Path) -> list[str]:
    return [n for n in _listing(d) if any(part.startswith(".") for part in Path(n).parts)]


def _kill_at(tmp: Path, args: list[str], point: str) -> None:
    """Runs the CLI in a child stopped at ``point`` and kills it with SIGKILL there."""
    marker = tmp / f"ready-{time.monotonic_ns()}"
    env = {**os.environ, "KILL_AT": point, "KILL_MARKER": str(marker)}
    proc = subprocess.Popen([sys.executable, "-c", CHILD, *args], env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not marker.exists():
            assert proc.poll() is None, f"{args}: exited before reaching {point}"
            assert time.monotonic() < deadline, f"{args}: never reached {point}"
            time.sleep(0.01)
        proc.kill()  # kill -9 of the command
        proc.wait()
    finally:
        _end_group(proc)
        marker.unlink(missing_ok=True)


def _kill_after(args: list[str], delay_s: float) -> None:
    proc = subprocess.Popen(
        [ASTROSINS, *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    time.sleep(delay_s)
    proc.kill()
    proc.wait()
    _end_group(proc)


def _end_group(proc: subprocess.Popen[bytes]) -> None:
    """Ends what the killed command had started (Dask worker processes), by its process group id."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def _run(args: list[str]) -> None:
    r = subprocess.run([ASTROSINS, *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


# ------------------------------------------------------------------------------ the sweeping


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_temporaries_are_recognised(tmp_path: Path) -> None:
    dead = _dead_pid()
    stale_file = tmp_path / f".gyro.csv.astrosins-{dead}-0a1b2c3d.tmp"
    stale_dir = tmp_path / f".tel.astrosins-{dead}-0a1b2c3e.tmp"
    live = tmp_path / f".star.csv.astrosins-{os.getpid()}-0a1b2c3f.tmp"
    reused = tmp_path / f".truth.csv.astrosins-{os.getpid()}-0a1b2c40.tmp"
    legacy = tmp_path / ".gyro.csv.k2j4_x9q.tmp"  # the earlier mkstemp scheme, no pid
    others = [tmp_path / ".bashrc", tmp_path / ".notes.tmp", tmp_path / ".x.astrosins-1-zz.tmp"]
    for p in (stale_file, live, reused, legacy, *others):
        p.write_text("x")
    stale_dir.mkdir()
    (stale_dir / "gyro.csv").write_text("half")
    hour_ago = time.time() - 3600  # this process started after: the pid in the name was reused
    os.utime(reused, (hour_ago, hour_ago))
    os.utime(legacy, (hour_ago, hour_ago))
    removed = atomic.sweep_stale(tmp_path, "gyro.csv", force=True)
    assert sorted(p.name for p in removed) == sorted(p.name for p in (stale_file, stale_dir, reused, legacy))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in (live, *others))


def test_writers_sweep_their_directory(tmp_path: Path) -> None:
    dead = _dead_pid()
    for name in (f".gyro.csv.astrosins-{dead}-00000001.tmp", f".other.json.astrosins-{dead}-00000002.tmp"):
        (tmp_path / name).write_text("left by a killed run")
    t = np.arange(1, 33) / 32.0
    io.write_gyro(tmp_path / "gyro.csv", GyroData(t, np.zeros((32, 3))))
    assert _listing(tmp_path) == ["gyro.csv"]


# --------------------------------------------------------------------------- kill -9, then run


@pytest.fixture(scope="module")
def long_scenario(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The paper's scenario with its last route lengthened to 900 s (28 800 gyro rows)."""
    text = simulate.scenario_text("paper").replace("t1_s = 240.0", "t1_s = 900.0")
    assert "t1_s = 900.0" in text
    p = tmp_path_factory.mktemp("scenario") / "long.toml"
    p.write_text(text)
    return p


SWEEP = "temporaries named with the pid; that process gone"
MOMENTS = {
    "write:1": "half a file written",
    "replace:1": "a complete temporary not yet renamed",
    "replace:9": "the new files part-way moved in",
}
SIM_OUTPUTS = sorted(
    [f"tel/{n}" for n in ("gyro.csv", "star.csv", "star_head0.csv", "star_head1.csv", "star_head2.csv")]
    + ["tel/truth.csv", "tel/bias_truth.csv", "tel/scenario.toml", "tel/meta.json", "tel"]
)


def test_simulate_killed_at_three_delays(tmp_path: Path, long_scenario: Path, fault_row: FaultRow) -> None:
    args = ["simulate", str(long_scenario), "--out", str(tmp_path / "tel")]
    t0 = time.monotonic()
    _run(args)
    run_s = time.monotonic() - t0
    leftovers = 0
    for frac in (0.3, 0.6, 0.9):
        _kill_after(args, frac * run_s)
        leftovers += len(_hidden(tmp_path))
        _run(args)
        assert _listing(tmp_path) == SIM_OUTPUTS
    fault_row(
        PART,
        "`simulate` killed (kill -9) at 30, 60, 90 % of a measured run",
        SWEEP,
        "the next run leaves only its outputs",
        f"{leftovers} temporaries left by the kills, all removed",
    )


@pytest.mark.parametrize("point", ["write:1", "replace:1", "replace:9"])
def test_simulate_killed_at_certain_moments(tmp_path: Path, point: str, fault_row: FaultRow) -> None:
    args = ["simulate", "--out", str(tmp_path / "tel")]
    _run(args)  # an earlier complete output: replace:9 stops part-way through moving the new set in
    _kill_at(tmp_path, args, point)
    left = _hidden(tmp_path)
    assert left, "the kill left no temporary: the moment was not reached"
    _run(args)
    assert _listing(tmp_path) == SIM_OUTPUTS
    fault_row(PART, f"`simulate` killed with {MOMENTS[point]}", SWEEP, "the next run leaves only its outputs")


def _telemetry(tmp: Path) -> Path:
    d = tmp / "tel"
    simulate.write_telemetry(simulate.simulate(), d)
    return d


@pytest.mark.parametrize("point", ["write:1", "replace:1"])
def test_estimate_killed_then_run_again(tmp_path: Path, point: str, fault_row: FaultRow) -> None:
    tel = _telemetry(tmp_path)
    out = tmp_path / "est" / "sins.csv"
    args = ["estimate", "--gyro", str(tel / "gyro.csv"), "--star", str(tel / "star.csv"), "--out", str(out)]
    _kill_at(tmp_path, args, point)
    assert _hidden(tmp_path / "est"), "the kill left no temporary"
    _run(args)
    assert _listing(tmp_path / "est") == ["sins.csv"]
    assert len(io.read_estimate(out)) > 0
    fault_row(PART, f"`estimate` killed with {MOMENTS[point]}", SWEEP, "the next run leaves only its output")


MC_ARGS = ["montecarlo", "paper", "--runs", "6", "--workers", "1", "--methods", "sins", "--calibration", "none"]
MC_OUTPUTS = ["campaign.json", "histograms.png", "report.html", "runs", "runs.csv", "summary.json"]


@pytest.mark.parametrize("point", ["replace:2", "write:1"])
def test_montecarlo_killed_then_resumed(tmp_path: Path, point: str, fault_row: FaultRow) -> None:
    # replace:2: the first run's file complete but not renamed; write:1: half of runs.csv written.
    out = tmp_path / "mc"
    _kill_at(tmp_path, [*MC_ARGS, "--out", str(out)], point)
    assert _hidden(tmp_path), "the kill left no temporary"
    _run(["montecarlo", "--resume", str(out), "--workers", "1"])
    expected = sorted([*MC_OUTPUTS, *(f"runs/seed-{s}.json" for s in range(1, 7))])
    assert _listing(out) == expected and _listing(tmp_path) == sorted(["mc", *(f"mc/{n}" for n in expected)])
    assert json.loads((out / "summary.json").read_text())["runs"] == 6
    what = "a run file not yet renamed" if point == "replace:2" else "half of runs.csv written"
    fault_row(
        PART, f"`montecarlo` killed with {what}", SWEEP, "`--resume` finishes the campaign; only its outputs remain"
    )
