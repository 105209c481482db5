"""Estimator faults, each injected by its own test into `astrosins simulate` telemetry (the paper's
pass, `agile`, `agile-jitter`; two seeds each): every estimator (sins, mekf, mekf-gated, smoother)
either survives the fault — route attitude within 1.5× the run without it + 0.05″, bias back within
5 % — or is degraded with the user told (the fault's `warning:` line, flagged rows), never wrong
without a word, and no fault raises a warning it does not call for (tests/fault_injection.py defines
the faults and the judgement, tests/fault_runs.py the runs). Independent truth: the simulator's own
truth and true bias. Each test records its row of docs/faults.md (scripts/faults_table.py).
`calibrate`, Basilisk telemetry and the command line: val_faults_sources.py.
"""

from __future__ import annotations

import math

import pytest

import fault_injection as fi
from conftest import FaultRow
from fault_runs import TAG_LEARNED_REL_TOL, assert_never_wrong, learned_range, record, runs

pytestmark = pytest.mark.slow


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
            "SINS 5σ gate (counter `outliers`), MEKF NIS gate χ²(3) 99.9 %; beyond 10× the gate the SINS flags "
            "the rows until the next sample; a later re-acquisition that proves it right flags the rows before"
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
    # The MEKF family re-acquires after the gap; the SINS fills a short one by rate hold, which on
    # fast motion can cost more than 1.5× the clean run: then the run report says so.
    kalman = [r for r in rs if r.method != "sins"]
    assert all(r.verdict == "survived" for r in kalman), [(r.method, r.scenario, r.misses) for r in kalman]
    for r in rs:
        if r.method != "sins":
            assert r.counters["gaps"] == 1, r.counters
        elif r.counters["gyro_filled"]:
            assert any("lost gyro increments" in w for w in r.warnings), r.warnings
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
        f"characterize: the star residuals along the body rate grow as |ω|·σ_t (σ_t learned {learned_range(rs, 0)}, "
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
        f"{learned_range(rs, 1)}, truth {1e3 * fi.TAG_OFFSET_S:g} ms; warning); added to the tags",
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
            "first sample beyond 10× the agreement gate (SINS: rows flagged); the second agrees with it "
            "(inertial frame): re-acquired, the rows before flagged"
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
