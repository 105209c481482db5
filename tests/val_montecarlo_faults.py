"""Faults of Monte Carlo campaigns on Dask (docs/faults.md, "Monte Carlo"), against a real scheduler
started on the loopback (``dask scheduler`` and ``dask worker`` subprocesses) and killed: results saved
as they arrive, a lost scheduler reported in one line with a non-zero exit, ``--resume`` finishing the
campaign with the rows an uninterrupted one gives; endpoints that are not a Dask scheduler refused
within seconds; a campaign estimated beyond an hour not started without --yes."""

from __future__ import annotations

import contextlib
import csv
import http.server
import json
import math
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from astrosins import cli
from astrosins import montecarlo as mc
from astrosins.cli import app
from astrosins.mcstore import RunStore
from astrosins.simulate import scenario_text
from conftest import FaultRow

pytestmark = pytest.mark.slow
PART = "Monte Carlo"
runner = CliRunner()
ASTROSINS = str(Path(sys.executable).with_name("astrosins"))
# The bound the docs promise for refusing an endpoint that is not a Dask scheduler (the probe's own
# timeouts add to 8 s); a hang guard, not a speed measurement.
REFUSE_WITHIN_S = 15.0
SPEC_ARGS = ["--methods", "sins", "--calibration", "none", "--seed0", "7"]
RUNS = 24


def _spec(runs: int = RUNS) -> mc.CampaignSpec:
    return mc.CampaignSpec(scenario_text("paper"), runs, seed0=7, methods=("sins",), calibration="none")


@contextmanager
def dask_scheduler(tmp: Path, workers: int = 1) -> Iterator[tuple[str, subprocess.Popen[bytes]]]:
    """A scheduler and ``workers`` single-thread workers as subprocesses on the loopback."""
    sf = tmp / f"scheduler-{time.monotonic_ns()}.json"
    cmd = [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0"]
    sched = subprocess.Popen([*cmd, "--no-dashboard", "--scheduler-file", str(sf)], stderr=subprocess.DEVNULL)
    procs = [sched]
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                address = json.loads(sf.read_text())["address"]
                break
            except (OSError, ValueError, KeyError):
                time.sleep(0.05)
        for _ in range(workers):
            wcmd = [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1"]
            procs.append(subprocess.Popen([*wcmd, "--no-dashboard"], stderr=subprocess.DEVNULL))
        yield address, sched
    finally:
        for p in procs:
            p.kill()
            p.wait()


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


def _rows_without_costs(rows: list[dict[str, float]]) -> list[dict[str, float]]:
    return [{k: v for k, v in r.items() if not k.endswith("cost_ns_per_sample")} for r in rows]


def test_lost_scheduler_keeps_results_and_resume_equals_uninterrupted(tmp_path: Path, fault_row: FaultRow) -> None:
    out = tmp_path / "mc"
    with dask_scheduler(tmp_path) as (address, sched):
        args = [ASTROSINS, "montecarlo", "paper", "--runs", str(RUNS), "--out", str(out), "--scheduler", address]
        proc = subprocess.Popen([*args, *SPEC_ARGS], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        while len(list((out / "runs").glob("seed-*.json"))) < 6 and proc.poll() is None:
            time.sleep(0.02)
        sched.kill()
        t_kill = time.monotonic()
        _, err = proc.communicate(timeout=60)
        detect_s = time.monotonic() - t_kill
    assert proc.returncode == cli.EXIT_INTERRUPTED, err
    (line,) = _lines(err)
    assert "Traceback" not in err and "lost the Dask scheduler" in line and f"--resume {out}" in line, err
    kept = {p.name: p.read_text() for p in (out / "runs").glob("seed-*.json")}
    assert 6 <= len(kept) < RUNS
    fault_row(
        PART,
        "Dask scheduler killed mid-campaign",
        "futures cancelled (connection lost)",
        f"exit {cli.EXIT_INTERRUPTED}: {line}",
        f"{len(kept)} of {RUNS} runs kept on disk; reported {detect_s:.1f} s after the kill",
    )
    # Resume on a local cluster: the finished runs are not done again, the campaign is completed.
    r = subprocess.run(
        [ASTROSINS, "montecarlo", "--resume", str(out), "--workers", "1"], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    assert all((out / "runs" / name).read_text() == text for name, text in kept.items())
    with open(out / "runs.csv", newline="") as fh:
        resumed = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]
    serial = [mc.run_one(_spec(), s) for s in range(7, 7 + RUNS)]  # the uninterrupted campaign
    assert [r["seed"] for r in resumed] == [float(s) for s in range(7, 7 + RUNS)]
    for got, want in zip(_rows_without_costs(resumed), _rows_without_costs(serial), strict=True):
        assert got.keys() == want.keys()
        assert all(got[k] == want[k] or (math.isnan(got[k]) and math.isnan(want[k])) for k in want), got
    fault_row(
        PART,
        "`--resume DIR` after the lost scheduler",
        "runs keyed by seed in DIR/runs/",
        "campaign finished; every row equal to the uninterrupted campaign's (costs aside)",
        f"{RUNS - len(kept)} runs done, 0 repeated",
    )


def test_campaign_rows_arrive_in_the_store_and_resume_in_process(tmp_path: Path, fault_row: FaultRow) -> None:
    # Ctrl-C after the 5th row: the rows so far are on disk; resuming gives the full, identical set.
    store = RunStore.create(tmp_path / "mc", _spec(8))

    def stop_after_five(done: int, _total: int) -> None:
        if done == 5:
            raise KeyboardInterrupt

    with pytest.raises(mc.CampaignInterrupted, match="interrupted after 5 of 8 runs"):
        mc.run_campaign(store.spec, n_workers=1, store=store, on_progress=stop_after_five)
    assert len(RunStore.open(tmp_path / "mc").rows()) == 5
    done = mc.run_campaign(store.spec, n_workers=1, store=RunStore.open(tmp_path / "mc"))
    serial = [mc.run_one(_spec(8), s) for s in range(7, 15)]
    assert _rows_without_costs(done.rows) == _rows_without_costs(serial)
    fault_row(
        PART,
        "Ctrl-C during a campaign",
        "KeyboardInterrupt in the campaign loop",
        f"exit {cli.EXIT_CTRL_C}, the runs so far kept; resumed, the rows equal an uninterrupted campaign's",
        "5 of 8 runs kept",
    )


@contextmanager
def _silent_server() -> Iterator[int]:
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    held: list[socket.socket] = []
    threading.Thread(target=lambda: [held.append(srv.accept()[0]) for _ in range(8)], daemon=True).start()
    try:
        yield srv.getsockname()[1]
    finally:
        srv.close()


@contextmanager
def _banner_server() -> Iterator[int]:
    """Greets like an SSH server: its first 8 bytes read as a Dask frame length are 3.9e18 (3 EiB)."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)

    def serve() -> None:
        with contextlib.suppress(OSError):
            while True:
                conn, _ = srv.accept()
                conn.sendall(b"SSH-2.0-OpenSSH_9.6\r\n")

    threading.Thread(target=serve, daemon=True).start()
    try:
        yield srv.getsockname()[1]
    finally:
        srv.close()


@contextmanager
def _http_server() -> Iterator[int]:
    h = http.server.HTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=h.serve_forever, daemon=True).start()
    try:
        yield h.server_address[1]
    finally:
        h.shutdown()


@contextmanager
def _closed_port() -> Iterator[int]:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    yield port


@pytest.mark.parametrize(
    ("what", "server", "expected"),
    [
        ("a closed port", _closed_port, "nothing listens at 127.0.0.1:"),
        ("a TCP server that stays silent", _silent_server, "sent no Dask handshake within"),
        ("an HTTP server", _http_server, "sent no Dask handshake within"),
        ("a server sending another greeting (SSH)", _banner_server, "answered 'SSH-2.0-OpenSSH_9.6'"),
    ],
)
def test_endpoint_that_is_not_a_scheduler_is_refused_in_one_line(
    tmp_path: Path, what: str, server: object, expected: str, fault_row: FaultRow
) -> None:
    with server() as port:  # type: ignore[operator]
        t0 = time.monotonic()
        args = ["montecarlo", "paper", "--runs", "4", "--out", str(tmp_path / "mc"), "--scheduler", f"127.0.0.1:{port}"]
        r = runner.invoke(app, [*args, *SPEC_ARGS])
        elapsed = time.monotonic() - t0
    assert r.exit_code == cli.EXIT_BAD_INPUT, r.output
    (line,) = _lines(r.output)
    assert expected in line and ("not a Dask scheduler" in line or "connection refused" in line), line
    assert elapsed < REFUSE_WITHIN_S
    assert not (tmp_path / "mc").exists()
    fault_row(
        PART, f"`--scheduler` naming {what}", "TCP probe of the Dask greeting", line, f"refused in {elapsed:.1f} s"
    )


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--scheduler", ""], "the Dask scheduler address is empty"),
        (["--runs", "0"], "runs = 0: at least one run"),
        (["--runs", "-3"], "runs = -3: at least one run"),
    ],
)
def test_empty_scheduler_and_no_runs_are_refused(
    tmp_path: Path, args: list[str], expected: str, fault_row: FaultRow
) -> None:
    r = runner.invoke(app, ["montecarlo", "paper", "--out", str(tmp_path / "mc"), *SPEC_ARGS, *args])
    assert r.exit_code == cli.EXIT_BAD_INPUT
    (line,) = _lines(r.output)
    assert expected in line, line
    assert not (tmp_path / "mc").exists()
    label = " ".join(args) if args[1] else f'{args[0]} ""'
    fault_row(PART, f"`{label}`", "argument check", line)


def test_campaign_beyond_an_hour_needs_yes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fault_row: FaultRow
) -> None:
    out = tmp_path / "mc"
    r = runner.invoke(
        app, ["montecarlo", "paper", "--runs", "1000000", "--workers", "1", "--out", str(out), *SPEC_ARGS]
    )
    assert r.exit_code == cli.EXIT_BAD_INPUT
    (line,) = _lines(r.output)
    assert "the campaign is estimated at" in line and " h (1000000 runs" in line and "add --yes" in line, line
    assert not out.exists()  # nothing started, nothing written
    fault_row(PART, "`--runs 1000000` (hours of work)", "first run measured, × runs / workers", line, "one run")
    # The flag: with the limit lowered to 0 s a 3-run campaign is refused, and runs with --yes.
    monkeypatch.setattr(cli, "MONTECARLO_CONFIRM_S", 0.0)
    args = ["montecarlo", "paper", "--runs", "3", "--workers", "1", "--out", str(out), *SPEC_ARGS]
    assert runner.invoke(app, args).exit_code == cli.EXIT_BAD_INPUT
    r = runner.invoke(app, [*args, "--yes"])
    assert r.exit_code == 0, r.output
    assert len(np.genfromtxt(out / "runs.csv", delimiter=",", names=True)) == 3


def test_unfinished_campaign_is_not_overwritten_and_resume_keeps_its_settings(
    tmp_path: Path, fault_row: FaultRow
) -> None:
    out = tmp_path / "mc"
    store = RunStore.create(out, _spec(5))
    store.save(mc.run_one(store.spec, 7))
    r = runner.invoke(app, ["montecarlo", "paper", "--runs", "5", "--out", str(out), *SPEC_ARGS])
    assert r.exit_code == cli.EXIT_BAD_INPUT and "holds an unfinished campaign (4 of 5 runs left)" in r.output
    (line,) = _lines(r.output)
    fault_row(PART, "a new campaign into a directory holding an unfinished one", "campaign.json and runs/", line)
    r = runner.invoke(app, ["montecarlo", "--resume", str(out), "--runs", "9"])
    assert r.exit_code == cli.EXIT_BAD_INPUT and "drop --runs" in r.output
    r = runner.invoke(app, ["montecarlo", "--resume", str(tmp_path)])
    assert r.exit_code == cli.EXIT_BAD_INPUT and "not a Monte Carlo campaign directory" in r.output


def test_scheduler_without_worker_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fault_row: FaultRow
) -> None:
    monkeypatch.setattr(mc, "NO_WORKER_TIMEOUT_S", 1.0)  # 30 s in use
    with dask_scheduler(tmp_path, workers=0) as (address, _):
        with pytest.raises(ValueError, match=r"has no worker \(waited 1 s\)") as exc:
            mc.run_campaign(_spec(2), scheduler=address)
    fault_row(
        PART, "a scheduler without a worker (waiting 1 s here, 30 s in use)", "worker threads polled", str(exc.value)
    )
