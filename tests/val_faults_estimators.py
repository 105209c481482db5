"""Estimator faults, each injected by its own test into `astrosins simulate` telemetry (the paper's
pass, `agile`, `agile-jitter`; two seeds each) and, for a few, into Basilisk telemetry
(tests/independent/): every estimator (sins, mekf, mekf-gated, smoother) and `calibrate` either
survives the fault — route attitude within 1.5× the run without it + 0.05″, bias back within 5 % —
or is degraded with the user told (a `warning:` line, flagged rows), never wrong without a word
(tests/fault_injection.py defines the faults and the judgement). Independent truth: the simulators'
own truth and true bias. Each test records its row of docs/faults.md (scripts/faults_table.py).

The runs go through `astrosins.estimate.run` with the noise learned from the faulted telemetry
(`astrosins.characterize`, what `astrosins estimate` does without `--config`) and the calibration of
the clean pass (`astrosins.calibrate`); the command line itself is exercised by
scripts/fault_campaign.py and the last test here.
"""

from __future__ import annotations

import functools
import math
import statistics
import zlib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import fault_injection as fi
from astrosins import characterize as ch
from astrosins import estimate, io
from astrosins import simulate as sim
from astrosins.calibrate import calibrate
from astrosins.cli import app
from astrosins.config import EstimatorConfig, calibration_from_telemetry
from astrosins.telemetry import Calibration, Telemetry, TelemetryMeta
from conftest import FaultRow

pytestmark = pytest.mark.slow

PART = "estimators"
#: A learned time-tag jitter or offset within 10 % of the truth (measured within 3–5 %: the fits'
#: standard errors, ≈ 0.05–0.17 ms, and their first-order approximations).
TAG_LEARNED_REL_TOL = 0.10
SCENARIOS = ("paper", "agile", "agile-jitter")
SEEDS = (1, 2)


@functools.cache
def clean_pass(scenario: str, seed: int) -> Telemetry:
    return sim.simulate(scenario, seed=seed)


@functools.cache
def clean_calibration(scenario: str, seed: int) -> Calibration:
    tel = clean_pass(scenario, seed)
    return calibrate(tel.gyro, tel.star)


@dataclass(frozen=True)
class Run:
    method: str
    scenario: str
    seed: int
    figures: fi.Figures
    warnings: tuple[str, ...]
    counters: dict[str, int]
    verdict: str
    misses: tuple[str, ...]
    reference: fi.Figures
    #: What characterize learned of the star time tags [s] (jitter σ_t, constant offset).
    learned_tag_s: tuple[float, float] = (0.0, 0.0)


LEARNED: dict[int, tuple[float, float]] = {}


def _estimate(method: str, tel: Telemetry, f: fi.Faulted, cal: Calibration) -> tuple[fi.Figures, list[str], dict]:
    learned = ch.characterize(f.gyro, f.star)
    LEARNED[id(f)] = (learned.noise.star_time_sigma_s, learned.noise.star_time_offset_s)
    conf = EstimatorConfig(noise=learned.noise, sins=f.tables.get("sins", {}), mekf=f.tables.get("mekf", {}))
    info: dict = {}
    est = estimate.run(
        method, f.gyro, f.star, config=conf, calibration=cal, initial_quaternion=f.initial_quaternion, info=info
    )
    return fi.figures(est, tel), list(learned.warnings), dict(info.get("counters", {}))


@functools.cache
def reference(scenario: str, seed: int, method: str, from_s: float | None) -> fi.Figures:
    tel = clean_pass(scenario, seed)
    g, s = (tel.gyro, tel.star) if from_s is None else fi.cut(tel, from_s)
    return _estimate(method, tel, fi.Faulted(g, s), clean_calibration(scenario, seed))[0]


def rng_for(fault: fi.Fault, seed: int) -> np.random.Generator:
    # One stream per (fault, seed), the same for every estimator.
    return np.random.default_rng([zlib.crc32(fault.name.encode()), seed])


@functools.cache
def runs(name: str) -> tuple[Run, ...]:
    fault = fi.FAULTS_BY_NAME[name]
    out = []
    for scenario in SCENARIOS:
        for seed in SEEDS:
            tel = clean_pass(scenario, seed)
            f = fault.inject(tel, rng_for(fault, seed))
            cal = calibrate(f.gyro, f.star) if f.calibrate_on_fault else clean_calibration(scenario, seed)
            for method in fault.methods or fi.ESTIMATORS:
                figs, warnings, counters = _estimate(method, tel, f, cal)
                ref = reference(scenario, seed, method, f.reference_from_s)
                misses = fi.within(figs, ref)
                v = fi.verdict(misses, warnings, fault)
                out.append(
                    Run(method, scenario, seed, figs, tuple(warnings), counters, v, tuple(misses), ref, LEARNED[id(f)])
                )
    return tuple(out)


def tally(rs: tuple[Run, ...]) -> str:
    counts = {v: sum(r.verdict == v for r in rs) for v in ("survived", "degraded", "wrong")}
    text = f"{counts['survived']} of {len(rs)} runs survived"
    if counts["degraded"]:
        text += f", {counts['degraded']} degraded with a warning or flagged rows"
    return text


def measured_cost(rs: tuple[Run, ...]) -> str:
    ratio = [r.figures.route_arcsec / r.reference.route_arcsec for r in rs]
    worst = max(rs, key=lambda r: r.figures.route_arcsec / r.reference.route_arcsec)
    flagged = max(r.figures.flagged for r in rs)
    bias = max(r.figures.bias_end_rel for r in rs)
    return (
        f"route RMS ×{statistics.median(ratio):.2f} of the run without it (median; worst ×{max(ratio):.2f}, "
        f"{worst.method} {worst.scenario}), bias at the end ≤ {100 * bias:.1f} %, ≤ {flagged} rows flagged"
    )


def assert_never_wrong(rs: tuple[Run, ...], fault: fi.Fault | None = None) -> None:
    wrong = [f"{r.method} {r.scenario} s{r.seed}: {'; '.join(r.misses)}" for r in rs if r.verdict == "wrong"]
    assert not wrong, "wrong without a warning: " + " | ".join(wrong)
    # And no warning the fault does not call for (a false alarm is noise to the user).
    stray = [
        (r.method, r.scenario, w)
        for r in rs
        for w in r.warnings
        if not (fault and fault.warning and fault.warning in w)
    ]
    assert not stray, stray


def record(fault_row: FaultRow, name: str, detection: str, rs: tuple[Run, ...], note: str = "") -> None:
    fault = fi.FAULTS_BY_NAME[name]
    got = tally(rs) + (f"; {note}" if note else "")
    fault_row(PART, f"{name}: {fault.what}", detection, got, measured_cost(rs))


def test_outage_at_the_start(fault_row: FaultRow) -> None:
    rs = runs("outage at the start")
    assert_never_wrong(rs, fi.FAULTS_BY_NAME["outage at the start"])
    # Held to the pass cut where the outage ends, and no run loses more: no forecast from the
    # start-up transient (the 2284″/6585″).
    assert all(r.verdict == "survived" for r in rs), [(r.method, r.scenario, r.misses) for r in rs]
    record(
        fault_row,
        "outage at the start",
        "no attitude before the first valid sample; forecast only from converged bias records",
        rs,
        "estimates start at the first valid sample, as good as a pass starting there",
    )


def test_outage_in_the_middle(fault_row: FaultRow) -> None:
    rs = runs("outage in the middle")
    assert_never_wrong(rs, fi.FAULTS_BY_NAME["outage in the middle"])
    assert all(r.verdict == "survived" for r in rs)
    record(fault_row, "outage in the middle", "no sample: propagation, bias held or forecast", rs)


def test_outage_at_the_end(fault_row: FaultRow) -> None:
    rs = runs("outage at the end")
    assert_never_wrong(rs, fi.FAULTS_BY_NAME["outage at the end"])
    assert all(r.verdict == "survived" for r in rs)
    record(fault_row, "outage at the end", "no sample: propagation, bias held or forecast", rs)


def test_flicker(fault_row: FaultRow) -> None:
    rs = runs("flicker")
    assert_never_wrong(rs, fi.FAULTS_BY_NAME["flicker"])
    assert all(r.verdict == "survived" for r in rs)
    record(fault_row, "flicker", "invalid rows skipped; forecast only from converged bias records", rs)


def test_outliers(fault_row: FaultRow) -> None:
    rs = runs("outliers")
    assert_never_wrong(rs, fi.FAULTS_BY_NAME["outliers"])
    assert all(r.verdict == "survived" for r in rs)
    sins = [r for r in rs if r.method == "sins"]
    assert all(r.counters["outliers"] > 0 for r in sins)
    record(
        fault_row,
        "outliers",
        (
            "SINS 5σ gate (counter `outliers`), MEKF NIS gate χ²(3) 99.9 %; beyond 10× the gate the rows "
            "until the next sample are flagged"
        ),
        rs,
    )


def test_sign_flips(fault_row: FaultRow) -> None:
    rs = runs("sign flips")
    assert_never_wrong(rs, fi.FAULTS_BY_NAME["sign flips"])
    assert all(r.verdict == "survived" for r in rs)
    record(
        fault_row, "sign flips", "none needed: q and −q are one attitude (error vectors of the canonical product)", rs
    )


def test_gyro_spikes(fault_row: FaultRow) -> None:
    rs = runs("gyro spikes")
    assert_never_wrong(rs, fi.FAULTS_BY_NAME["gyro spikes"])
    assert all(r.verdict == "survived" for r in rs)
    # Every spike seen by every estimator (counter `gyro_spikes`, or `bad_increments` where × 1000
    # makes an increment above 0.5 rad, held like a non-finite one).
    for r in rs:
        assert r.counters["gyro_spikes"] + r.counters["bad_increments"] == fi.SPIKES, (r.method, r.counters)
    record(
        fault_row,
        "gyro spikes",
        (
            "increment screen: departure from the window median beyond α_max·Tq² + 8 MAD + 6σ (counter "
            "`gyro_spikes`); replaced by the line through its predecessors"
        ),
        rs,
    )


def _saturation(fault_row: FaultRow, name: str, detection: str) -> None:
    rs = runs(name)
    assert_never_wrong(rs, fi.FAULTS_BY_NAME[name])
    for r in rs:
        if r.scenario == "paper":  # the paper's maneuvers reach 4.9 °/s: the clipped pass saturates
            assert r.counters["gyro_saturated"] > 0 and r.figures.flagged > 0, (r.method, r.counters)
    assert all(r.verdict == "survived" for r in rs), [(r.method, r.scenario, r.misses) for r in rs]
    record(
        fault_row,
        name,
        detection,
        rs,
        "rows flagged (quality 0) from the saturation to the re-acquisition, no bias learnt from it",
    )


def test_gyro_saturation_flat_tops(fault_row: FaultRow) -> None:
    _saturation(
        fault_row,
        "gyro saturation (flat tops)",
        (
            "flat tops: a run of identical increments above 1 °/s, its length from the noise's own repeat "
            "rate (counter `gyro_saturated`); re-acquisition from two agreeing samples (inertial frame)"
        ),
    )


def test_gyro_saturation_with_the_rate_limit_configured(fault_row: FaultRow) -> None:
    _saturation(
        fault_row, "gyro saturation (rate limit configured)", "an increment at the configured limit (×0.999), at once"
    )


def _gap(fault_row: FaultRow, name: str) -> None:
    rs = runs(name)
    assert_never_wrong(rs, fi.FAULTS_BY_NAME[name])
    assert all(r.verdict == "survived" for r in rs), [(r.method, r.scenario, r.misses) for r in rs]
    for r in rs:
        if r.method != "sins":
            assert r.counters["gaps"] == 1, r.counters
    record(
        fault_row,
        name,
        (
            "time step > 1.5 Tq: SINS fills ≤ To by rate hold and restarts beyond; MEKF/smoother hold the "
            "last increment and re-acquire the attitude (counters `gaps`, `gyro_filled`)"
        ),
        rs,
        "MEKF rows flagged until two samples after the gap re-acquire",
    )


def test_gyro_gap_short(fault_row: FaultRow) -> None:
    _gap(fault_row, "gyro gap (short)")


def test_gyro_gap_long(fault_row: FaultRow) -> None:
    _gap(fault_row, "gyro gap (long)")


def _learned(rs: tuple[Run, ...], i: int) -> str:
    vals = [1e3 * r.learned_tag_s[i] for r in rs]
    return f"{min(vals):.2f}–{max(vals):.2f} ms"


def test_star_time_tag_jitter(fault_row: FaultRow) -> None:
    rs = runs("star time-tag jitter")
    assert_never_wrong(rs, fi.FAULTS_BY_NAME["star time-tag jitter"])
    # Learned by characterize (σ_t of a uniform ±5 ms is 2.89 ms), warned, and in the star noise.
    sigma_t = fi.TAG_JITTER_S / math.sqrt(3.0)
    for r in rs:
        assert any("time tags jitter" in w for w in r.warnings), r.warnings
        assert abs(r.learned_tag_s[0] - sigma_t) < TAG_LEARNED_REL_TOL * sigma_t, r.learned_tag_s
    record(
        fault_row,
        "star time-tag jitter",
        f"characterize: the star residuals along the body rate grow as |ω|·σ_t (σ_t learned {_learned(rs, 0)}, "
        f"truth {1e3 * sigma_t:.2f} ms; warning); R + σ_t² ω̂ω̂ᵀ in every estimator",
        rs,
        "the information is lost: the degraded runs are warned",
    )


def test_star_time_tag_offset(fault_row: FaultRow) -> None:
    rs = runs("star time-tag offset")
    assert_never_wrong(rs, fi.FAULTS_BY_NAME["star time-tag offset"])
    for r in rs:
        assert any("offset from the gyro clock" in w for w in r.warnings), r.warnings
        assert abs(r.learned_tag_s[1] - fi.TAG_OFFSET_S) < TAG_LEARNED_REL_TOL * fi.TAG_OFFSET_S, r.learned_tag_s
    record(
        fault_row,
        "star time-tag offset",
        f"characterize and calibrate: residual first differences against the rate change (offset learned "
        f"{_learned(rs, 1)}, truth {1e3 * fi.TAG_OFFSET_S:g} ms; warning); added to the tags",
        rs,
    )


def test_wrong_initial_attitude(fault_row: FaultRow) -> None:
    rs = runs("wrong initial attitude")
    assert_never_wrong(rs, fi.FAULTS_BY_NAME["wrong initial attitude"])
    assert all(r.verdict == "survived" and r.figures.flagged >= 1 for r in rs)
    record(
        fault_row,
        "wrong initial attitude",
        (
            "first sample beyond 10× the agreement gate: rows flagged; the second agrees with it (inertial "
            "frame): re-acquired, the rows before flagged"
        ),
        rs,
    )


def test_misidentified_start(fault_row: FaultRow) -> None:
    rs = runs("misidentified start")
    assert_never_wrong(rs, fi.FAULTS_BY_NAME["misidentified start"])
    assert all(r.figures.flagged >= 1 for r in rs), [(r.method, r.scenario) for r in rs if not r.figures.flagged]
    record(
        fault_row,
        "misidentified start",
        (
            "the first good sample disagrees grossly with the attitude taken from the wrong ones: "
            "re-acquired from two agreeing samples, the rows before flagged"
        ),
        rs,
    )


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
