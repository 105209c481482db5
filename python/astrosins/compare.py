"""Side by side: every estimator of :data:`astrosins.estimate.METHODS` on the same telemetry, the
figures of :func:`astrosins.metrics.summary` per estimator, Farrenkopf's route optimum beside them
(docs/baselines.md), and the table ``astrosins compare`` prints.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rich.markup import escape
from rich.table import Table

from astrosins import io, metrics
from astrosins.baselines import route_bound_arcsec
from astrosins.config import EstimatorConfig, noise_from_telemetry
from astrosins.estimate import METHODS, run
from astrosins.simulate import read_telemetry
from astrosins.telemetry import Calibration, EstimateData, Segment, Telemetry
from astrosins.units import RAD_PER_DEG

#: Routes are |ω| ≤ 0.5 °/s (DESIGN.md §5); used to split errors when a pass carries no segment list.
ROUTE_RATE_MAX_RAD_S = 0.5 * RAD_PER_DEG
#: Each estimator runs this many times; the best wall time is its cost (the first run pays the page-in).
TIMING_REPEATS = 3

#: Columns of :func:`compare` (besides ``method``), with their headers.
COMPARE_COLUMNS: dict[str, str] = {
    "att_rms_route_arcsec": 'att route ["]',
    "att_rms_maneuver_arcsec": 'att maneuver ["]',
    "rate_rms_route_arcsec_s": 'rate route ["/s]',
    "rate_rms_maneuver_arcsec_s": 'rate maneuver ["/s]',
    "bias_rms_rel_pct": "bias RMS [%] (t ≥ 60 s)",
    "bias_settle_5pct_s": "bias settle 5 % [s]",
    "ns_per_sample": "cost [ns/gyro sample]",
}
#: The run report's key counts (:mod:`astrosins.runreport`) shown under the figures.
REPORT_COLUMNS: dict[str, str] = {
    "star_accepted": "star samples accepted",
    "star_rejected": "star samples rejected",
    "resets": "attitude resets",
    "warnings": "run report warnings",
}


def segments_from_truth(tel: Telemetry) -> list[Segment]:
    """Route/maneuver segments of a pass without a segment list: |ω| ≤ 0.5 °/s is a route."""
    if tel.truth is None or len(tel.truth) == 0:
        return []
    t = tel.truth.t
    fast = np.linalg.norm(tel.truth.omega, axis=1) > ROUTE_RATE_MAX_RAD_S
    edges = np.nonzero(np.diff(fast.astype(np.int8)))[0] + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [len(t)]])
    segs = []
    for n, (a, b) in enumerate(zip(starts, ends, strict=True)):
        kind = "maneuver" if fast[a] else "route"
        t1 = float(t[b]) if b < len(t) else float(t[-1])
        segs.append(Segment(f"{kind[0].upper()}{n + 1}", kind, float(t[a]), t1))
    return segs


def summary_against_truth(est: EstimateData, tel: Telemetry) -> dict[str, float]:
    """:func:`astrosins.metrics.summary` when the pass knows its true bias; attitude and rate errors
    only for flight-like truth without one; nothing without truth."""
    truth = tel.truth
    if truth is None:
        return {}
    if not tel.segments:
        tel = Telemetry(tel.gyro, tel.star, tel.truth, tel.star_heads, segments_from_truth(tel), tel.meta)
    if tel.meta.bias_rad_s is not None:
        return metrics.summary(est, tel)
    err = metrics.errors(est, truth)
    route = metrics.segment_mask(err.t, tel.segments, "route")
    man = metrics.segment_mask(err.t, tel.segments, "maneuver")
    return {
        "att_rms_route_arcsec": metrics.rms_norm(err.attitude_arcsec[route]),
        "att_rms_maneuver_arcsec": metrics.rms_norm(err.attitude_arcsec[man]),
        "rate_rms_route_arcsec_s": metrics.rms_norm(err.rate_arcsec_s[route]),
        "rate_rms_maneuver_arcsec_s": metrics.rms_norm(err.rate_arcsec_s[man]),
    }


def compare(
    tel: Telemetry,
    *,
    config: EstimatorConfig | None = None,
    calibration: Calibration | None = None,
    methods: Sequence[str] | None = None,
    bound: bool = True,
) -> list[dict[str, Any]]:
    """Runs every estimator of :data:`~astrosins.estimate.METHODS` (or ``methods``) on the same
    telemetry; one row per method: ``method``, the :data:`COMPARE_COLUMNS` figures (NaN where the
    pass has no truth or no known bias), ``ns_per_sample`` (wall time of the estimator call per
    gyro sample, best of :data:`TIMING_REPEATS`) and the run report's :data:`REPORT_COLUMNS`. With
    ``bound`` a last row ``"bound"`` holds Farrenkopf's route attitude figure for the configured
    sensor noise (a steady-state optimum on routes with the AS on: far below it is a bug, DESIGN §7)."""
    conf = config if config is not None else EstimatorConfig()
    rows = []
    for method in methods or METHODS:
        best = math.inf
        est = None
        report = None
        for i in range(TIMING_REPEATS):
            # The run report once (its checks are not the estimator's cost: the best time is a run without).
            t0 = time.perf_counter()
            est = run(method, tel.gyro, tel.star, config=conf, calibration=calibration, report=i == 0)
            best = min(best, time.perf_counter() - t0)
            report = est.report if i == 0 else report
        assert est is not None and report is not None
        row: dict[str, Any] = {"method": method}
        row.update({k: float(report.samples[k]) for k in REPORT_COLUMNS if k in report.samples})
        row["warnings"] = float(len(report.warnings))
        summ = summary_against_truth(est, tel)
        for key in COMPARE_COLUMNS:
            row[key] = float(summ.get(key, math.nan))
        row["ns_per_sample"] = 1e9 * best / max(len(tel.gyro), 1)
        rows.append(row)
    if bound and len(tel.star) > 1:
        to_s = float(np.median(np.diff(tel.star.t)))
        ref = dict.fromkeys(COMPARE_COLUMNS, math.nan)
        ref["att_rms_route_arcsec"] = route_bound_arcsec(conf.noise, to_s)
        rows.append({"method": "bound", **ref})
    return rows


def load_for_compare(gyro: str | Path, star: str | Path, truth: str | Path | None = None) -> Telemetry:
    """Telemetry for :func:`compare` from files. When the gyro file sits in a telemetry directory
    written by ``astrosins simulate`` (a ``meta.json`` beside it), its segment plan and true
    parameters (bias, noise) are used too; otherwise segments come from the truth rate."""
    tel = Telemetry(io.read_gyro(gyro), io.read_star(star), io.read_truth(truth) if truth is not None else None)
    if (Path(gyro).parent / "meta.json").exists():
        d = read_telemetry(Path(gyro).parent)
        tel.meta, tel.segments = d.meta, d.segments
    return tel


def compare_config(tel: Telemetry) -> EstimatorConfig:
    """The estimator configuration :func:`compare` uses from the command line: the simulated sensor
    noise when the pass says what it was (``meta``), else the documented defaults."""
    if tel.meta.has_sensor_noise:
        return EstimatorConfig(noise=noise_from_telemetry(tel))
    return EstimatorConfig()


def compare_table(rows: list[dict[str, Any]], title: str = "Estimators on the same telemetry") -> Table:
    """A rich Table of :func:`compare` rows: one column per estimator (side by side), one row per figure."""
    table = Table(title=escape(title))
    table.add_column("figure")
    for r in rows:
        table.add_column(r["method"], justify="right")
    for key, header in COMPARE_COLUMNS.items():
        table.add_row(escape(header), *(_fmt(r[key]) for r in rows))
    for key, header in REPORT_COLUMNS.items():
        table.add_row(escape(header), *(_fmt(r.get(key, math.nan)) for r in rows))
    return table


def _fmt(x: float) -> str:
    if not math.isfinite(x):
        return "—" if math.isnan(x) else "∞"
    return f"{x:.4g}" if abs(x) < 1e4 else f"{x:.0f}"
