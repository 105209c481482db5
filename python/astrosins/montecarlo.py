"""Monte Carlo campaigns on Dask: a local cluster by default, an existing scheduler when named.

Each run simulates the scenario with its own seed, runs the estimators on the same telemetry
(after an offline calibration, with the true calibration, or with none) and reduces the pass to
the headline figures of :func:`astrosins.metrics.summary`. Runs are grouped into batches so that
the Dask task overhead stays small next to the ≈50 ms a run costs.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from astrosins.mcstore import CampaignSpec, RunStore

# A named scheduler that does not answer within this time is an error (Dask's own default is 30 s).
CONNECT_TIMEOUT_S = 10.0
# Runs per Dask task at most (a run costs ≈0.05–0.2 s): a lost scheduler costs at most one batch per worker.
MAX_BATCH = 10
# How often the campaign loop looks at its futures; a scheduler without a worker for this long stops it.
POLL_S = 1.0
NO_WORKER_TIMEOUT_S = 30.0
CLOSE_TIMEOUT_S = 2.0


@dataclass
class Campaign:
    """Per-run rows (flat dicts, keys ``<method>.<metric>``) and their statistics."""

    spec: CampaignSpec
    rows: list[dict[str, float]]
    stats: dict[str, dict[str, float]] = field(default_factory=dict)
    wall_s: float = 0.0
    workers: int = 0


def run_one(spec: CampaignSpec, seed: int) -> dict[str, float]:
    """One run: simulate, (calibrate), estimate with every method, summarise. Pure function of the seed."""
    from astrosins import metrics
    from astrosins.calibrate import calibrate
    from astrosins.config import EstimatorConfig, calibration_from_telemetry, noise_from_telemetry
    from astrosins.estimate import run
    from astrosins.simulate import simulate
    from astrosins.telemetry import Calibration
    from astrosins.units import ARCSEC_PER_RAD

    tel = simulate(spec.scenario_text, seed=seed, overrides=spec.overrides or None)
    row: dict[str, float] = {"seed": float(seed)}
    cal: Calibration | None = None
    if spec.calibration == "true":
        cal = calibration_from_telemetry(tel)
    elif spec.calibration == "estimated":
        cal = calibrate(tel.gyro, tel.star)
        true_cal = calibration_from_telemetry(tel)
        row["calib.scale_error_ppm"] = 1e6 * (cal.scale_error - true_cal.scale_error)
        d = (np.asarray(cal.misalignment_rad) - np.asarray(true_cal.misalignment_rad)) * ARCSEC_PER_RAD
        row["calib.misalignment_err_arcsec"] = float(np.linalg.norm(d))
    config = EstimatorConfig(noise=noise_from_telemetry(tel))
    for method in spec.methods:
        t0 = time.perf_counter()
        # The estimator's own cost: the run report's checks are not timed (nor made) here.
        est = run(method, tel.gyro, tel.star, config=config, calibration=cal, report=False)
        row[f"{method}.cost_ns_per_sample"] = 1e9 * (time.perf_counter() - t0) / len(tel.gyro)
        for k, v in metrics.summary(est, tel).items():
            row[f"{method}.{k}"] = float(v)
    return row


def run_batch(spec: CampaignSpec, seeds: Sequence[int]) -> list[dict[str, float]]:
    """A batch of runs in one task (the unit Dask schedules)."""
    return [run_one(spec, s) for s in seeds]


def statistics(rows: Sequence[dict[str, float]]) -> dict[str, dict[str, float]]:
    """Mean, std, median, 95th percentile, min and max of every metric over the runs."""
    keys = sorted({k for r in rows for k in r if k != "seed"})
    out: dict[str, dict[str, float]] = {}
    for k in keys:
        v = np.array([r.get(k, math.nan) for r in rows], dtype=np.float64)
        finite = v[np.isfinite(v)]
        if len(finite) == 0:
            out[k] = {"n": 0.0}
            continue
        out[k] = {
            "n": float(len(finite)),
            "mean": float(np.mean(finite)),
            "std": float(np.std(finite, ddof=1)) if len(finite) > 1 else 0.0,
            "median": float(np.median(finite)),
            "p95": float(np.percentile(finite, 95)),
            "min": float(np.min(finite)),
            "max": float(np.max(finite)),
            "non_finite": float(len(v) - len(finite)),
        }
    return out


def _batches(seeds: Sequence[int], n_workers: int) -> list[list[int]]:
    """Batches of at most :data:`MAX_BATCH` runs, about four per worker: few Dask tasks, and little
    lost (one batch per worker) when the scheduler goes."""
    size = max(1, min(MAX_BATCH, math.ceil(len(seeds) / (4 * max(n_workers, 1)))))
    return [list(seeds[i : i + size]) for i in range(0, len(seeds), size)]


class CampaignTooLong(ValueError):
    """The campaign is estimated to take longer than allowed; nothing was started."""

    def __init__(self, estimate_s: float, runs: int, first_run_s: float, workers: int, limit_s: float) -> None:
        self.estimate_s, self.limit_s = estimate_s, limit_s
        super().__init__(
            f"the campaign is estimated at {format_duration(estimate_s)} ({runs} runs × {first_run_s:.3g} s, the "
            f"first run's measured time, / {workers} worker{'s' if workers != 1 else ''}), more than "
            f"{format_duration(limit_s)}"
        )


class CampaignInterrupted(RuntimeError):
    """The campaign stopped before its end (scheduler lost, workers gone, interrupted); the runs
    that finished are in the store (``done`` of ``total``)."""

    def __init__(self, reason: str, done: int, total: int) -> None:
        self.reason, self.done, self.total = reason, done, total
        super().__init__(f"{reason} after {done} of {total} runs")


def format_duration(s: float) -> str:
    if s < 120:
        return f"{s:.0f} s"
    return f"{s / 60:.0f} min" if s < 3600 else f"{s / 3600:.1f} h"


def run_campaign(
    spec: CampaignSpec,
    *,
    scheduler: str | None = None,
    n_workers: int | None = None,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
    on_progress: Callable[[int, int], None] | None = None,
    store: RunStore | None = None,
    max_wall_s: float | None = None,
    on_estimate: Callable[[float, int], None] | None = None,
) -> Campaign:
    """Runs the campaign on Dask: ``scheduler`` (an address such as ``tcp://host:8786``, checked by
    :func:`astrosins.dask_endpoint.probe`) when given, else a local cluster of ``n_workers``
    processes (default: the CPU count).

    With a ``store`` every run is saved as it arrives and runs already there are not repeated
    (resume). The first run to do is measured in this process: ``on_estimate(seconds, workers)``
    gets the estimated wall time, and beyond ``max_wall_s`` :class:`CampaignTooLong` is raised
    before anything starts. A lost scheduler, workers that die or leave, or Ctrl-C raise
    :class:`CampaignInterrupted`; a bad address raises :class:`~astrosins.dask_endpoint.SchedulerError`."""
    from dask.distributed import Client, LocalCluster

    from astrosins import dask_endpoint

    if n_workers is not None and n_workers < 1:
        raise ValueError(f"n_workers = {n_workers}: at least one worker process")
    if scheduler is not None and not scheduler.strip():
        raise dask_endpoint.SchedulerError("the Dask scheduler address is empty (give tcp://host:8786, or none)")
    t0 = time.perf_counter()
    rows = dict(store.rows()) if store is not None else {}
    todo = [s for s in range(spec.seed0, spec.seed0 + spec.runs) if s not in rows]
    client = dask_endpoint.connect(scheduler, connect_timeout_s) if scheduler else None
    cluster = None
    try:
        workers = (
            _wait_for_workers(client, NO_WORKER_TIMEOUT_S) if client is not None else n_workers or os.cpu_count() or 1
        )
        if todo:
            first_t0 = time.perf_counter()
            first = run_one(spec, todo[0])
            first_s = time.perf_counter() - first_t0
            estimate_s = first_s * (len(todo) - 1) / workers
            if on_estimate is not None:
                on_estimate(estimate_s, workers)
            if max_wall_s is not None and estimate_s > max_wall_s:
                raise CampaignTooLong(estimate_s, len(todo), first_s, workers, max_wall_s)
            _keep(first, rows, store, on_progress, spec.runs)
            todo = todo[1:]
        if todo:
            if client is None:
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
                client = Client(cluster)
            _run_batches(client, spec, _batches(todo, workers), rows, store, on_progress)
    except KeyboardInterrupt:
        raise CampaignInterrupted("interrupted", len(rows), spec.runs) from None
    finally:
        _close(client, cluster)
    ordered = [rows[s] for s in sorted(rows)]
    return Campaign(spec, ordered, statistics(ordered), time.perf_counter() - t0, workers)


def _keep(
    row: dict[str, float],
    rows: dict[int, dict[str, float]],
    store: RunStore | None,
    on_progress: Callable[[int, int], None] | None,
    total: int,
) -> None:
    if store is not None:
        store.save(row)
    rows[int(row["seed"])] = row
    if on_progress:
        on_progress(len(rows), total)


def _run_batches(
    client: Any,
    spec: CampaignSpec,
    batches: list[list[int]],
    rows: dict[int, dict[str, float]],
    store: RunStore | None,
    on_progress: Callable[[int, int], None] | None,
) -> None:
    """Submits the batches and keeps each run as its batch arrives (module doc of :mod:`astrosins.mcstore`)."""
    from concurrent.futures import CancelledError

    from dask.distributed import KilledWorker, wait
    from distributed.comm import CommClosedError

    pending = [client.submit(run_batch, spec, b, pure=False) for b in batches]
    lost = (CancelledError, CommClosedError, OSError)
    where = getattr(client.scheduler, "address", "")
    idle_s = 0.0
    while pending:
        try:
            done, not_done = wait(pending, timeout=POLL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done, not_done = set(), set(pending)
        except lost as exc:
            raise CampaignInterrupted(
                f"lost the Dask scheduler {where} ({_reason(exc)})", len(rows), spec.runs
            ) from None
        for fut in done:
            try:
                batch = fut.result()
            except lost as exc:
                raise CampaignInterrupted(
                    f"lost the Dask scheduler {where} ({_reason(exc)})", len(rows), spec.runs
                ) from None
            except KilledWorker as exc:
                raise CampaignInterrupted(
                    f"Dask workers died running a batch ({_reason(exc)})", len(rows), spec.runs
                ) from None
            for row in batch:
                _keep(row, rows, store, on_progress, spec.runs)
        pending = list(not_done)
        idle_s = 0.0 if done else idle_s + POLL_S
        if idle_s >= NO_WORKER_TIMEOUT_S and not _n_workers(client):
            raise CampaignInterrupted(f"no Dask worker for {NO_WORKER_TIMEOUT_S:g} s", len(rows), spec.runs)


def _reason(exc: BaseException) -> str:
    from concurrent.futures import CancelledError

    if isinstance(exc, CancelledError):  # Dask cancels every future when the connection is lost
        return "connection lost"
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 120 else text[:119] + "…"


def _n_workers(client: Any) -> int:
    """Threads of the scheduler's workers (each runs one batch at a time); 0 when it cannot say."""
    try:
        return int(sum(client.nthreads().values()))
    except Exception:  # the scheduler is gone: no worker either
        return 0


def _wait_for_workers(client: Any, timeout_s: float) -> int:
    """The named scheduler's worker threads, waiting up to ``timeout_s`` for the first to join."""
    deadline = time.monotonic() + timeout_s
    while (n := _n_workers(client)) == 0:
        if time.monotonic() > deadline:
            from astrosins.dask_endpoint import SchedulerError

            where = getattr(client.scheduler, "address", "")
            raise SchedulerError(f"the Dask scheduler {where} has no worker (waited {timeout_s:g} s)")
        time.sleep(POLL_S / 4)
    return n


def _close(client: Any, cluster: Any) -> None:
    """Closes what was opened, quickly and quietly even when the scheduler is gone."""
    if client is not None:
        with contextlib.suppress(Exception):
            client.close(timeout=CLOSE_TIMEOUT_S)
    if cluster is not None:
        with contextlib.suppress(Exception):
            cluster.close()


def campaign_store(
    scenario: str | None,
    runs: int | None,
    out: Path | None,
    seed0: int | None,
    methods: str | None,
    calibration: str | None,
    resume: Path | None,
) -> tuple[RunStore, Path]:
    """The run store of ``astrosins montecarlo``'s arguments: the one in ``resume`` (whose own
    settings are used: giving others is refused), or a fresh one in ``out`` (default ``montecarlo``)
    for ``scenario`` (a TOML path, ``paper`` or ``agile``) with the defaults of the command line."""
    from astrosins import io
    from astrosins.simulate import resolve_scenario

    if resume is not None:
        settings = {"SCENARIO": scenario, "--runs": runs, "--seed0": seed0, "--methods": methods}
        given = [name for name, value in {**settings, "--calibration": calibration}.items() if value is not None]
        if given:
            raise ValueError(f"--resume {resume}: the campaign's own settings are used; drop {', '.join(given)}")
        if out is not None and out.resolve() != resume.resolve():
            raise ValueError(f"--resume {resume} writes there; drop --out {out}")
        io.check_output_dir(resume)
        return RunStore.open(resume), resume
    if scenario is None:
        raise ValueError("give a SCENARIO (a TOML file, 'paper' or 'agile'), or --resume DIR")
    out = Path("montecarlo") if out is None else out
    io.check_output_dir(out)
    spec = CampaignSpec(
        resolve_scenario(scenario),
        100 if runs is None else runs,
        seed0=1 if seed0 is None else seed0,
        methods=tuple(m.strip() for m in (methods or "sins,mekf").split(",") if m.strip()),
        calibration=calibration or "estimated",
    )
    return RunStore.create(out, spec), out


def write_campaign(campaign: Campaign, out_dir: str | Path) -> dict[str, Path]:
    """Writes runs.csv, summary.json, histograms.png and report.html into ``out_dir``, all or none
    (written into a temporary directory, then moved in; see :func:`astrosins.io.atomic_dir`)."""
    from astrosins.io import atomic_dir

    final = Path(out_dir)
    with atomic_dir(final) as tmp:
        paths = _write_campaign_files(campaign, tmp)
    return {k: final / p.name for k, p in paths.items()}


def _write_campaign_files(campaign: Campaign, out: Path) -> dict[str, Path]:
    from astrosins import plots, report
    from astrosins.io import atomic_path, write_table

    keys = ["seed", *sorted({k for r in campaign.rows for k in r if k != "seed"})]
    data = np.array([[r.get(k, math.nan) for k in keys] for r in campaign.rows], dtype=np.float64)
    paths = {"runs": out / "runs.csv", "summary": out / "summary.json"}
    write_table(paths["runs"], keys, data, int_columns=("seed",))
    summary: dict[str, Any] = {
        "runs": campaign.spec.runs,
        "seed0": campaign.spec.seed0,
        "methods": list(campaign.spec.methods),
        "calibration": campaign.spec.calibration,
        "workers": campaign.workers,
        "wall_s": campaign.wall_s,
        "statistics": campaign.stats,
    }
    with atomic_path(paths["summary"]) as tmp:
        tmp.write_text(json.dumps(summary, indent=2))
    hist_keys = [
        k
        for k in (
            *(f"{m}.bias_rms_rel_pct" for m in campaign.spec.methods),
            *(f"{m}.att_rms_route_arcsec" for m in campaign.spec.methods),
            "calib.scale_error_ppm",
            "calib.misalignment_err_arcsec",
        )
        if k in campaign.stats
    ]
    paths["histograms"] = plots.save(
        plots.fig_histograms(campaign.rows, hist_keys, f"{campaign.spec.runs} runs"), out / "histograms.png"
    )
    rows = [{"metric": k, **v} for k, v in campaign.stats.items()]
    section = report.Section(
        "Statistics over the runs",
        [
            f"{campaign.spec.runs} runs, seeds {campaign.spec.seed0}…{campaign.spec.seed0 + campaign.spec.runs - 1}, "
            f"calibration {campaign.spec.calibration}, {campaign.workers} Dask workers, {campaign.wall_s:.1f} s wall."
        ],
        [("", rows)],
        [paths["histograms"]],
    )
    paths["report"] = report.write_report(out / "report.html", "astrosins Monte Carlo", [section])
    return paths
