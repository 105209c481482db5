"""The runs of the estimator fault tests (val_faults_estimators.py, val_faults_sources.py): the clean
passes and their calibration, one run of an estimator on a faulted pass (the noise learned from it,
as `astrosins estimate` does without `--config`), the reference run, the tally and the measured cost
of a fault for its row of docs/faults.md. The faults and the judgement: fault_injection.py."""

from __future__ import annotations

import functools
import statistics
import zlib
from dataclasses import dataclass

import numpy as np

import fault_injection as fi
from astrosins import characterize as ch
from astrosins import estimate
from astrosins import simulate as sim
from astrosins.calibrate import calibrate
from astrosins.config import EstimatorConfig
from astrosins.telemetry import Calibration, Telemetry
from conftest import FaultRow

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
    # The run report's warnings that name a fault of the catalogue (its other checks, e.g. the NIS
    # band, are judged by their own tests).
    names = [x.warning for x in fi.FAULTS if x.warning]
    told = [w for w in (est.report.warnings if est.report else ()) if any(n in w for n in names)]
    return fi.figures(est, tel), [*learned.warnings, *told], dict(info.get("counters", {}))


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


def learned_range(rs: tuple[Run, ...], i: int) -> str:
    vals = [1e3 * r.learned_tag_s[i] for r in rs]
    return f"{min(vals):.2f}–{max(vals):.2f} ms"
