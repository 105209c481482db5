"""Estimator faults beyond the simulator's passes and the API: `astrosins calibrate` under every fault
(survived within 1.5× the clean calibration's error, degraded within 3σ of its own uncertainty or
warned, refused in one line — never wrong), a few faults on Basilisk telemetry (another simulator's
dynamics and sensor models, tests/independent/), and the command line (exit 0, the warning on
stderr, the flagged rows in the quality column, nothing else written). Rows of docs/faults.md.
"""

from __future__ import annotations

import functools
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import fault_injection as fi
from astrosins import io
from astrosins.calibrate import calibrate
from astrosins.cli import app
from astrosins.config import calibration_from_telemetry
from astrosins.telemetry import Telemetry, TelemetryMeta
from conftest import FaultRow
from fault_runs import (
    PART,
    SCENARIOS,
    SEEDS,
    Run,
    _estimate,
    assert_never_wrong,
    clean_calibration,
    clean_pass,
    measured_cost,
    rng_for,
    tally,
)

pytestmark = pytest.mark.slow


@functools.cache
def calibration_runs() -> tuple[tuple[str, str, int, str, tuple[str, ...]], ...]:
    out = []
    for fault in fi.FAULTS:
        if fault.methods is not None and "calibrate" not in fault.methods and fault.name != "star time-tag offset":
            continue
        for scenario in SCENARIOS:
            for seed in SEEDS:
                tel = clean_pass(scenario, seed)
                f = fault.inject(tel, rng_for(fault, seed))
                try:
                    cal = calibrate(f.gyro, f.star)
                except ValueError as exc:
                    out.append((fault.name, scenario, seed, "refused", (str(exc),)))
                    continue
                misses, honest = fi.calibration_misses(cal, clean_calibration(scenario, seed), tel)
                warned = bool(cal.stats.get("warnings"))
                v = "survived" if not misses else ("degraded" if honest or warned else "wrong")
                out.append((fault.name, scenario, seed, v, tuple(misses)))
    return tuple(out)


def test_calibrate_under_every_fault(fault_row: FaultRow) -> None:
    rs = calibration_runs()
    wrong = [r for r in rs if r[3] == "wrong"]
    assert not wrong, wrong
    by_fault: dict[str, list[str]] = {}
    for name, _, _, v, _ in rs:
        by_fault.setdefault(name, []).append(v)
    # Gaps are refused in one line (the calibration integrates every increment); the rest run.
    assert set(by_fault["gyro gap (short)"]) == {"refused"} == set(by_fault["gyro gap (long)"])
    for name in ("gyro spikes", "star time-tag offset", "sign flips", "flicker"):
        assert set(by_fault[name]) == {"survived"}, (name, by_fault[name])
    # Outliers spread over the Savitzky–Golay window (13 rate samples each): on the agile passes the
    # ones the residual screen keeps cost up to 2× the clean error, within the reported uncertainty.
    assert [v for (n, sc, _, v, _) in rs if n == "outliers" and sc == "paper"] == ["survived"] * len(SEEDS)
    summary = "; ".join(
        f"{n}: " + ", ".join(f"{vs.count(v)} {v}" for v in ("survived", "degraded", "refused") if vs.count(v))
        for n, vs in by_fault.items()
    )
    fault_row(
        PART,
        "`calibrate` under every fault above",
        (
            "increment screen (spikes replaced, rate samples whose window holds a saturated increment left "
            "out), star time-tag offset learned and removed, residual screening; gaps refused"
        ),
        summary,
        (
            f"{len(rs)} calibrations; degraded = beyond 1.5× the clean error but within 3σ of its own "
            f"uncertainty or warned"
        ),
    )


# --- Basilisk telemetry (another simulator's dynamics and sensor models) -----------------------


@functools.cache
def basilisk_pass() -> Telemetry:
    from independent import basilisk_telemetry as bt
    from independent.basilisk_scenario import BasiliskScenario

    scn = BasiliskScenario(
        duration_s=120.0,
        seed=11,
        heads=1,
        star_noise_arcsec=0.5,
        scale_error=3e-4,
        misalignment_arcsec=(20.0, -30.0, 15.0),
    )
    tel = bt.telemetry(scn)
    m = tel.meta if isinstance(tel.meta, dict) else {}
    meta = TelemetryMeta(
        tq_s=m["tq_s"],
        bias_rad_s=tuple(m["bias_rad_s"]),
        scale_error=m["scale_error"],
        misalignment_rad=tuple(m["misalignment_rad"]),
        bias_truth_rad_s=np.asarray(m["bias_truth_rad_s"]),
    )
    return replace(tel, meta=meta)


@pytest.mark.parametrize(
    "name",
    ["gyro spikes", "gyro saturation (flat tops)", "outage in the middle", "star time-tag offset", "gyro gap (long)"],
)
def test_basilisk_telemetry(name: str, fault_row: FaultRow) -> None:
    tel = basilisk_pass()
    fault = fi.FAULTS_BY_NAME[name]
    cal = calibration_from_telemetry(tel)
    f = fault.inject(tel, rng_for(fault, 11))
    rs = []
    for method in ("sins", "mekf"):
        figs, warnings, counters = _estimate(method, tel, f, cal)
        ref = _estimate(method, tel, fi.Faulted(tel.gyro, tel.star), cal)[0]
        misses = fi.within(figs, ref)
        rs.append(
            Run(
                method,
                "basilisk",
                11,
                figs,
                tuple(warnings),
                counters,
                fi.verdict(misses, warnings, fault),
                tuple(misses),
                ref,
            )
        )
    rs_t = tuple(rs)
    assert_never_wrong(rs_t, fault)
    if fault.warning is None:
        assert all(r.verdict == "survived" and not r.warnings for r in rs_t), [
            (r.method, r.misses, r.warnings) for r in rs_t
        ]
    fault_row(
        PART,
        f"{name} on Basilisk telemetry (120 s, 64/4 Hz, 0.5″ tracker, wheel jitter)",
        "as above",
        tally(rs_t) + " (sins, mekf)",
        measured_cost(rs_t),
    )


# --- the command line ----------------------------------------------------------------------------


def test_command_line_reports_what_it_learned_and_flags_rows(tmp_path: Path, fault_row: FaultRow) -> None:
    # Time-tag jitter and saturation through `astrosins estimate` (noise learned, the default):
    # exit 0, the warning on stderr, the flagged rows in the quality column, nothing else written.
    tel = clean_pass("paper", 1)
    jitter = fi.FAULTS_BY_NAME["star time-tag jitter"].inject(
        tel, rng_for(fi.FAULTS_BY_NAME["star time-tag jitter"], 1)
    )
    sat = fi.FAULTS_BY_NAME["gyro saturation (flat tops)"].inject(
        tel, rng_for(fi.FAULTS_BY_NAME["gyro saturation (flat tops)"], 1)
    )
    runner = CliRunner()
    lines = []
    for label, f in (("jitter", jitter), ("saturation", sat)):
        d = tmp_path / label
        d.mkdir()
        io.write_gyro(d / "gyro.csv", f.gyro)
        io.write_star(d / "star.csv", f.star)
        r = runner.invoke(
            app,
            [
                "estimate",
                "--gyro",
                str(d / "gyro.csv"),
                "--star",
                str(d / "star.csv"),
                "--out",
                str(d / "est.csv"),
                "--method",
                "mekf",
            ],
        )
        assert r.exit_code == 0, r.output
        assert sorted(p.name for p in d.iterdir()) == ["est.csv", "gyro.csv", "star.csv"]
        est = io.read_estimate(d / "est.csv")
        assert est.quality is not None
        if label == "jitter":
            warn = [ln for ln in r.output.splitlines() if ln.startswith("warning:") and "time tags jitter" in ln]
            assert len(warn) == 1, r.output
            lines.append(warn[0])
        else:
            assert np.count_nonzero(~est.quality) > 0
            lines.append(f"exit 0, {np.count_nonzero(~est.quality)} of {len(est)} rows with quality 0 in est.csv")
    fault_row(
        PART, "the same through `astrosins estimate` (time-tag jitter; saturation)", "as above", " / ".join(lines)
    )
