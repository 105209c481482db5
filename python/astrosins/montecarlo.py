"""Monte Carlo campaigns on Dask: a local cluster by default, an existing scheduler when named.

Each run simulates the scenario with its own seed, runs the estimators on the same telemetry
(after an offline calibration, with the true calibration, or with none) and reduces the pass to
the headline figures of :func:`astrosins.metrics.summary`. Runs are grouped into batches so that
the Dask task overhead stays small next to the ≈50 ms a run costs.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

CALIBRATION_MODES = ("estimated", "true", "none")
DEFAULT_METHODS = ("sins", "mekf")
# A named scheduler that does not answer within this time is an error (Dask's own default is 30 s).
CONNECT_TIMEOUT_S = 10.0


@dataclass(frozen=True)
class CampaignSpec:
    """What every run of a campaign shares; run ``i`` uses seed ``seed0 + i``."""

    scenario_text: str
    runs: int
    seed0: int = 1
    methods: tuple[str, ...] = DEFAULT_METHODS
    calibration: str = "estimated"
    overrides: dict[str, Any] = field(default_factory=dict)  # scenario keys, as astrosins.simulate.simulate

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise ValueError(f"runs = {self.runs}: at least one run")
        if self.calibration not in CALIBRATION_MODES:
            raise ValueError(f"calibration = {self.calibration!r}: one of {', '.join(CALIBRATION_MODES)}")
        from astrosins.estimate import METHODS

        bad = [m for m in self.methods if m not in METHODS]
        if bad:
            raise ValueError(f"unknown method(s) {', '.join(bad)} (choose from {', '.join(METHODS)})")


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
        est = run(method, tel.gyro, tel.star, config=config, calibration=cal)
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


def _batches(spec: CampaignSpec, n_workers: int) -> list[list[int]]:
    seeds = list(range(spec.seed0, spec.seed0 + spec.runs))
    size = max(1, min(25, math.ceil(spec.runs / (4 * max(n_workers, 1)))))
    return [seeds[i : i + size] for i in range(0, len(seeds), size)]


def run_campaign(
    spec: CampaignSpec,
    *,
    scheduler: str | None = None,
    n_workers: int | None = None,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
    on_progress: Callable[[int, int], None] | None = None,
) -> Campaign:
    """Runs the campaign on Dask: ``scheduler`` (an address such as ``tcp://host:8786``) when given,
    else a local cluster of ``n_workers`` processes (default: the CPU count). A scheduler that cannot be
    reached within ``connect_timeout_s`` raises ``ValueError`` naming it."""
    from dask.distributed import Client, LocalCluster, as_completed

    if n_workers is not None and n_workers < 1:
        raise ValueError(f"n_workers = {n_workers}: at least one worker process")
    t0 = time.perf_counter()
    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout=connect_timeout_s)
        except (OSError, TimeoutError) as exc:
            raise ValueError(
                f"cannot connect to the Dask scheduler {scheduler!r} within {connect_timeout_s:g} s ({exc})"
            ) from None
        except (ValueError, TypeError) as exc:
            raise ValueError(f"Dask scheduler address {scheduler!r}: {exc} (e.g. tcp://host:8786)") from None
    else:
        n = n_workers or os.cpu_count() or 1
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        workers = len(client.scheduler_info().get("workers", {})) or (n_workers or 1)
        batches = _batches(spec, workers)
        futures = [client.submit(run_batch, spec, b, pure=False) for b in batches]
        rows: list[dict[str, float]] = []
        done = 0
        for fut in as_completed(futures):
            batch_rows = fut.result()
            rows += batch_rows
            done += len(batch_rows)
            if on_progress:
                on_progress(done, spec.runs)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    rows.sort(key=lambda r: r["seed"])
    return Campaign(spec, rows, statistics(rows), time.perf_counter() - t0, workers)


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
