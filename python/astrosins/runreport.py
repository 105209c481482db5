"""The run report of every estimate (DESIGN.md §3): what happened to every input sample, the noise
the estimator was tuned with and where it came from, whether the data agree with that noise (NIS),
whether the star residuals point to a missing gyro calibration, and the ``warning:`` lines a user
must read. docs/telemetry.md "Reading the run report" explains every field and warning.

:func:`astrosins.estimate.run` attaches the report to the estimate it returns
(:attr:`EstimateData.report <astrosins.telemetry.EstimateData.report>`); ``astrosins estimate``
(:func:`astrosins.streaming.estimate_files`) builds the same report from what it counted chunk by
chunk, prints its summary and warnings, and ``--report F.json`` writes :meth:`RunReport.to_json`.
The report is built from summaries (:class:`PassCounts`, :class:`Outcome`, :class:`StarTally`),
never from the whole estimate, so a pass of any length is reported in bounded memory; its two
data checks (the calibration test, the noise the NIS warning suggests) run on the telemetry given
to :func:`build` — the whole pass, or the first stretch of a streamed one
(``rate_residual["checked_span_s"]``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from astrosins import _native
from astrosins.atomic import atomic_path
from astrosins.characterize import characterize
from astrosins.telemetry import Calibration, EstimateData, GyroData, SensorNoise, StarData
from astrosins.units import ARCSEC_PER_RAD

#: More than this fraction of the judged star samples rejected by the outlier gate is a warning.
REJECTED_WARN_FRACTION = 0.05
#: The NIS band: two-sided, of the mean of n independent χ²(3) values (n·mean is χ²(3n)).
NIS_CONFIDENCE = 0.99
#: The NIS of an attitude residual has 3 degrees of freedom: expected value 3.
NIS_DOF = 3
#: A noise within ±20 % of the one the data suggests costs at most 3 % of route attitude accuracy
#: (SINS and MEKF, 8 seeds of the paper's pass with the star noise scaled 0.8–1.25:
#: ``python scripts/nis_tolerance.py``); the NIS warns only beyond it, NIS ∉ 3·[1/1.2², 1.2²]. The
#: 99 % band alone flags, over thousands of samples, model differences of 5 % that no estimate feels
#: (the combined stream of the agile pass, whose noise changes with the heads tracking).
NOISE_MODEL_TOL = 0.2
#: Fewest used samples for the NIS test of the used samples; with fewer (the gate refused most),
#: the judged samples are tested.
NIS_MIN_SAMPLES = 30
#: The gyro-calibration test: χ²(9) 99.9 % for the nine slopes of the residual against the gyro
#: rotation (``astrosins_calib::rate_residual``), and a size that matters: at the fastest 5 % of the
#: pass the rate-induced residual exceeds a quarter of the residual noise — about the steady-state
#: attitude σ of the estimators (0.14″ per axis against 0.47″ of pair residual on the paper's pass),
#: so the calibration error is as large as the estimation error.
CAL_CHI2_P = 0.999
CAL_MATERIAL_FRACTION = 0.25
#: A bias beyond this is not a gyro the estimators can use (a tactical MEMS gyro is ≈ 100 °/h, 100″/s).
BIAS_MAX_ARCSEC_S = 100.0
#: The bias has not converged when its 1σ at the end of a pass with star data exceeds this: 20× the
#: steady state of the paper's pass (0.005″/s) and 3× its value after 10 s of data (0.03″/s); a
#: 60 s maneuver then drifts by 6″, 18× the star noise (MEKF on paper seeds 1–2: docs/telemetry.md).
BIAS_SIGMA_MAX_ARCSEC_S = 0.1


@dataclass(frozen=True)
class Outcome:
    """What one estimator run says of its inputs (before the report's own checks): the counts of
    :attr:`RunReport.samples` that come from the estimator, the NIS sums, the last bias and its 1σ."""

    counts: dict[str, int]
    nis_used: tuple[float, int]
    nis_judged: tuple[float, int]
    bias_rad_s: tuple[float, float, float] | None
    bias_sigma_rad_s: float | None


def sins_outcome(counters: dict[str, float], last_bias_rad_s: tuple[float, float, float] | None) -> Outcome:
    """The :class:`Outcome` of a SINS run from its counters (:func:`astrosins.sins.run_sins_with_counters`)
    and the bias of its last row (:func:`last_bias`)."""
    c = {k: int(v) for k, v in counters.items() if not k.startswith("nis_") and k != "final_bias_sigma_rad_s"}
    counts = {
        "gyro_used": c["gyro_samples"],
        "gyro_filled": c["gyro_filled"],
        "gyro_dropped": c["gyro_dropped"],
        "gyro_time_errors": c["time_errors"],
        "gyro_bad_increments": c["bad_increments"],
        "gyro_spikes": c["gyro_spikes"],
        "gyro_saturated": c["gyro_saturated"],
        "restarts": c["restarts"],
        "star_accepted": c["corrections"],
        "star_rejected": c["outliers"],
        "resets": c["resets"],
        "star_bad": c["stars_rejected"],
        "star_off_grid": c["stars_off_grid"],
        "star_dropped": c["stars_dropped"],
    }
    sigma = counters.get("final_bias_sigma_rad_s")
    return Outcome(
        counts,
        (float(counters["nis_used_sum"]), int(counters["nis_used_count"])),
        (float(counters["nis_judged_sum"]), int(counters["nis_judged_count"])),
        last_bias_rad_s,
        None if sigma is None or not math.isfinite(sigma) else float(sigma),
    )


@dataclass
class StarTally:
    """What became of an MEKF's star samples, added chunk by chunk: the count of each outcome
    (:data:`astrosins.baselines._OUTCOMES` names) and the NIS sums of the used (``accepted``) and the
    judged (accepted or ``gated``) samples."""

    outcomes: dict[str, int] = field(default_factory=dict)
    nis_used: tuple[float, int] = (0.0, 0)
    nis_judged: tuple[float, int] = (0.0, 0)

    def add(self, nis: np.ndarray, outcome: np.ndarray) -> None:
        """One chunk: per star sample its NIS and outcome name."""
        outcome = np.asarray(outcome, dtype=object)
        for name in set(outcome.tolist()):
            self.outcomes[name] = self.outcomes.get(name, 0) + int(np.count_nonzero(outcome == name))
        nis = np.asarray(nis, dtype=np.float64)
        ok = np.isfinite(nis)
        used = (outcome == "accepted") & ok
        judged = (used | (outcome == "gated")) & ok
        self.nis_used = (self.nis_used[0] + float(np.sum(nis[used])), self.nis_used[1] + int(np.count_nonzero(used)))
        self.nis_judged = (
            self.nis_judged[0] + float(np.sum(nis[judged])),
            self.nis_judged[1] + int(np.count_nonzero(judged)),
        )


def mekf_outcome(
    tally: StarTally,
    n_gyro: int,
    last_bias_rad_s: tuple[float, float, float] | None,
    last_sigma_bias_rad_s: np.ndarray | None,
) -> Outcome:
    """The :class:`Outcome` of an MEKF or smoother run from its star tally (the forward filter's),
    the gyro samples fed, the bias of its last row and that row's bias 1σ per axis."""
    n = tally.outcomes
    counts = {
        "gyro_used": n_gyro,
        "star_accepted": n.get("accepted", 0),
        "star_rejected": n.get("gated", 0),
        "resets": n.get("initialized", 0) + n.get("restarted", 0),
        "star_bad": n.get("bad_quaternion", 0) + n.get("bad_noise", 0),
    }
    sig = None
    if last_sigma_bias_rad_s is not None:
        sig = float(np.sqrt(np.mean(np.asarray(last_sigma_bias_rad_s, dtype=np.float64) ** 2)))
    return Outcome(counts, tally.nis_used, tally.nis_judged, last_bias_rad_s, sig)


def last_bias(est: EstimateData) -> tuple[float, float, float] | None:
    """The bias of the last row of ``est`` [rad/s] (None without rows)."""
    if len(est) == 0:
        return None
    b = np.asarray(est.bias[-1], dtype=np.float64)
    return (float(b[0]), float(b[1]), float(b[2]))


@dataclass
class PassCounts:
    """The rows of a whole pass, counted at once (:meth:`of`) or chunk by chunk (:meth:`add_estimate`)."""

    gyro_rows: int = 0
    star_rows: int = 0
    star_valid: int = 0
    estimate_rows: int = 0
    rows_unvouched: int = 0

    @classmethod
    def of(cls, gyro: GyroData, star: StarData | None, est: EstimateData) -> PassCounts:
        c = cls(len(gyro), len(star) if star is not None else 0)
        c.star_valid = int(np.count_nonzero(star.valid)) if star is not None else 0
        c.add_estimate(est)
        return c

    def add_estimate(self, est: EstimateData) -> None:
        self.estimate_rows += len(est)
        if est.quality is not None:
            self.rows_unvouched += int(np.count_nonzero(~np.asarray(est.quality, dtype=bool)))


@dataclass(frozen=True)
class RunReport:
    """The report of one estimate. ``samples``: the counts (docs/telemetry.md lists each key);
    ``noise``: the noise used and ``noise["source"]`` where it came from; ``nis``: the consistency
    test of the star residuals; ``bias``: the bias at the end and its 1σ; ``rate_residual``: the
    gyro-calibration test (None without star pairs); ``warnings``: lines starting ``warning:``."""

    method: str
    samples: dict[str, int]
    noise: dict[str, Any]
    nis: dict[str, Any] | None
    bias: dict[str, Any] | None
    rate_residual: dict[str, Any] | None
    warnings: tuple[str, ...] = field(default=())

    def to_json(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "samples": dict(self.samples),
            "noise": self.noise,
            "nis": self.nis,
            "bias": self.bias,
            "rate_residual": self.rate_residual,
            "warnings": list(self.warnings),
        }

    def summary_lines(self) -> list[str]:
        """Two or three lines for a terminal: the counts, the NIS test."""
        s = self.samples
        gyro = (
            f"{self.method}: {s['gyro_used']} of {s['gyro_rows']} gyro samples used ({s['gyro_filled']} filled, "
            f"{s['gyro_spikes']} spikes, {s['gyro_saturated']} saturated, {s['restarts']} restarts)"
        )
        star = (
            f"{self.method}: star samples {s['star_valid']} valid of {s['star_rows']}: {s['star_accepted']} accepted, "
            f"{s['star_rejected']} rejected, {s['resets']} resets, {s['star_unused']} unused"
            + (f", {s['star_bad']} bad" if s["star_bad"] else "")
            + (f", {s['star_retimed']} retimed" if s["star_retimed"] else "")
        )
        out = [gyro, star]
        n = self.nis
        if n is not None and n["mean"] is not None:
            lo, hi = n["band_99"]
            out.append(
                f"{self.method}: NIS {n['mean']:.3g} over {n['samples']} {n['tested']} star samples "
                f"(expected {n['expected']:g}; 99 % band {lo:.3g}–{hi:.3g})"
            )
        return out

    def write_json(self, path: str | Path) -> None:
        """``--report F.json``: written atomically."""
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n", encoding="utf-8")


def nis_band(n: int, dof: int = NIS_DOF, confidence: float = NIS_CONFIDENCE) -> tuple[float, float]:
    """The two-sided ``confidence`` band of the mean of ``n`` independent χ²(dof) values
    (Bar-Shalom, Li & Kirubarajan (2001), §5.4.2: n·mean is χ²(n·dof))."""
    k = float(n * dof)
    a = 0.5 * (1.0 - confidence)
    return (_native.chi2_quantile(a, k) / n, _native.chi2_quantile(1.0 - a, k) / n)


def nis_check(outcome: Outcome) -> dict[str, Any] | None:
    """The NIS test (the used samples, or the judged ones when the gate kept fewer than
    :data:`NIS_MIN_SAMPLES`); None without any judged sample."""
    (su, nu), (sj, nj) = outcome.nis_used, outcome.nis_judged
    if nj == 0:
        return None
    tested, total, n = ("used", su, nu) if nu >= NIS_MIN_SAMPLES else ("judged", sj, nj)
    mean = total / n if n else None
    band = nis_band(max(n, 1))
    tol = (NIS_DOF / (1 + NOISE_MODEL_TOL) ** 2, NIS_DOF * (1 + NOISE_MODEL_TOL) ** 2)
    out = mean is not None and (mean < min(band[0], tol[0]) or mean > max(band[1], tol[1]))
    return {
        "sensor": "star tracker",
        "tested": tested,
        "samples": n,
        "mean": mean,
        "expected": float(NIS_DOF),
        "band_99": list(band),
        "model_tolerance": list(tol),
        "outside": bool(out),
        "used_samples": nu,
        "used_mean": su / nu if nu else None,
        "judged_samples": nj,
        "judged_mean": sj / nj,
    }


def rate_residual_check(gyro: GyroData, star: StarData | None, calibration: Calibration) -> dict[str, Any] | None:
    """The gyro-calibration test of the star residuals against the gyro rotation
    (``astrosins_calib::rate_residual``), None without enough star pairs or rotation."""
    if star is None or len(star) < 2:
        return None
    v = np.asarray(star.valid, dtype=bool)
    if np.count_nonzero(v) < 2:
        return None
    r = _native.star_rate_residuals(
        np.ascontiguousarray(gyro.t, dtype=np.float64),
        np.ascontiguousarray(gyro.dtheta, dtype=np.float64),
        np.ascontiguousarray(star.t[v], dtype=np.float64),
        np.ascontiguousarray(star.q[v], dtype=np.float64),
        np.ascontiguousarray(star.head[v], dtype=np.int64),
        scale_error=float(calibration.scale_error),
        misalignment_rad=[float(x) for x in calibration.misalignment_rad],
    )
    if r is None:
        return None
    limit = float(_native.chi2_quantile(CAL_CHI2_P, 9.0))
    noise = float(np.sqrt(np.mean(np.asarray(r["residual_sigma_rad"]) ** 2)))
    p95 = float(r["induced_p95_rad"])
    return {
        "pairs": int(r["pairs"]),
        "used": int(r["used"]),
        "chi2": float(r["chi2"]),
        "chi2_limit": limit,
        "induced_p95_arcsec": p95 * ARCSEC_PER_RAD,
        "residual_sigma_arcsec": noise * ARCSEC_PER_RAD,
        "scale_error": float(r["scale_error"]),
        "misalignment_arcsec": [float(x) * ARCSEC_PER_RAD for x in r["misalignment_rad"]],
        "grows_with_rate": bool(r["chi2"] > limit and p95 > CAL_MATERIAL_FRACTION * noise),
    }


def noise_json(noise: SensorNoise, source: str) -> dict[str, Any]:
    return {
        "source": source,
        "arw_arcsec_rt_s": noise.arw_rad_rt_s * ARCSEC_PER_RAD,
        "rrw_arcsec_s_rt_s": noise.rrw_rad_s_rt_s * ARCSEC_PER_RAD,
        "star_noise_arcsec": noise.star_noise_rad * ARCSEC_PER_RAD,
        "star_rate_noise_gain_per_deg_s": noise.star_rate_noise_gain_per_deg_s,
        "star_heads": [{"head": h, "q_bh": list(q), "noise_arcsec": list(s)} for h, q, s in noise.star_heads],
    }


def build(
    method: str,
    counts: PassCounts,
    gyro: GyroData,
    star: StarData | None,
    outcome: Outcome,
    *,
    noise: SensorNoise,
    noise_source: str,
    calibration: Calibration | None = None,
    retimed: int = 0,
    notes: tuple[str, ...] = (),
) -> RunReport:
    """The report of one run: ``counts`` of the whole pass, ``outcome`` from :func:`sins_outcome` /
    :func:`mekf_outcome`, the noise the estimator used and where it came from, ``notes``: warnings
    made before the run (the guard rails of the learned noise), kept first. ``gyro`` and ``star``
    are the telemetry the data checks run on (the pass, or its first stretch)."""
    cal = calibration or Calibration()
    valid = counts.star_valid
    samples = {
        "gyro_rows": counts.gyro_rows,
        "gyro_used": 0,
        "gyro_filled": 0,
        "gyro_dropped": 0,
        "gyro_time_errors": 0,
        "gyro_bad_increments": 0,
        "gyro_spikes": 0,
        "gyro_saturated": 0,
        "restarts": 0,
        "star_rows": counts.star_rows,
        "star_valid": valid,
        "star_accepted": 0,
        "star_rejected": 0,
        "resets": 0,
        "star_unused": 0,
        "star_bad": 0,
        "star_off_grid": 0,
        "star_dropped": 0,
        "star_retimed": retimed,
        "estimate_rows": counts.estimate_rows,
        "rows_unvouched": counts.rows_unvouched,
    }
    samples.update(outcome.counts)
    accounted = sum(
        samples[k] for k in ("star_accepted", "star_rejected", "resets", "star_bad", "star_off_grid", "star_dropped")
    )
    samples["star_unused"] = max(valid - accounted, 0)
    nis = nis_check(outcome) if counts.star_rows else None
    rate = rate_residual_check(gyro, star, cal)
    if rate is not None:  # the span it looked at: the pass, or the first stretch of a streamed one
        rate["checked_span_s"] = float(gyro.t[-1] - gyro.t[0] + gyro.tq_s)
    bias = None
    if outcome.bias_rad_s is not None:
        bias = {
            "final_arcsec_s": [x * ARCSEC_PER_RAD for x in outcome.bias_rad_s],
            "sigma_arcsec_s": None if outcome.bias_sigma_rad_s is None else outcome.bias_sigma_rad_s * ARCSEC_PER_RAD,
            "estimated": valid > 0,
        }
    report = RunReport(method, samples, noise_json(noise, noise_source), nis, bias, rate)
    lines = [f"warning: {n}" for n in notes] + [f"warning: {w}" for w in _warnings(report, noise, gyro, star, cal)]
    return RunReport(method, samples, report.noise, nis, bias, rate, tuple(lines))


def _warnings(r: RunReport, noise: SensorNoise, gyro: GyroData, star: StarData | None, cal: Calibration) -> list[str]:
    """The warnings of docs/telemetry.md "Reading the run report", each a sentence naming the method."""
    m, s, out = r.method, r.samples, []
    judged = s["star_accepted"] + s["star_rejected"] + s["resets"]
    if judged and s["star_rejected"] > REJECTED_WARN_FRACTION * judged:
        out.append(
            f"{m}: {s['star_rejected']} of {judged} star samples judged ({100 * s['star_rejected'] / judged:.1f} %) "
            f"rejected by the outlier gate (more than {100 * REJECTED_WARN_FRACTION:g} %): the star noise used "
            f"({noise.star_noise_rad * ARCSEC_PER_RAD:.3g}″) may be too small for the data, or the star samples "
            "have outliers"
        )
    rate = r.rate_residual
    if rate is not None and rate["grows_with_rate"]:
        d = float(np.linalg.norm(rate["misalignment_arcsec"]))
        out.append(
            f"{m}: star residuals grow with the body rate (χ² {rate['chi2']:.0f} for 9 degrees of freedom, 99.9 % "
            f"limit {rate['chi2_limit']:.1f}; {rate['induced_p95_arcsec']:.2g}″ at the fastest 5 % of the pass "
            f"against {rate['residual_sigma_arcsec']:.2g}″ of residual noise): a gyro scale or misalignment error "
            f"(about m = {rate['scale_error']:.2g}, |Δ| = {d:.2g}″): run astrosins calibrate and estimate with "
            "--calibration"
        )
    n = r.nis
    if n is not None and n["outside"]:
        out.append(_nis_warning(m, n, noise, gyro, star, cal, rate is not None and rate["grows_with_rate"]))
    b = r.bias
    if b is not None:
        big = max(abs(x) for x in b["final_arcsec_s"])
        if big > BIAS_MAX_ARCSEC_S:
            vec = ", ".join(f"{x:.4g}" for x in b["final_arcsec_s"])
            out.append(
                f"{m}: the bias estimate at the end, ({vec})″/s, exceeds {BIAS_MAX_ARCSEC_S:g}″/s: implausible for a "
                "gyro the estimator can carry; check the gyro units, axes and calibration"
            )
        sig = b["sigma_arcsec_s"]
        if b["estimated"] and sig is not None and sig > BIAS_SIGMA_MAX_ARCSEC_S:
            out.append(
                f"{m}: the bias has not converged: its 1σ at the end is {sig:.2g}″/s (above "
                f"{BIAS_SIGMA_MAX_ARCSEC_S:g}″/s) after {s['star_accepted']} accepted star samples: too few for "
                "this pass"
            )
    if s.get("gyro_filled"):
        out.append(
            f"{m}: {s['gyro_filled']} lost gyro increments filled by holding the last one (gaps in the gyro "
            "stream up to To): the attitude across them is propagated without measurement, worse on fast "
            "motion until the next star sample"
        )
    if s["rows_unvouched"]:
        out.append(
            f"{m}: {s['rows_unvouched']} of {s['estimate_rows']} estimate rows the estimator cannot vouch for "
            "(quality = 0 in the file: a gyro saturation or gap not yet followed by a re-acquisition of the "
            "attitude from the star tracker, or a start the star tracker grossly contradicts)"
        )
    return out


def _nis_warning(
    m: str, n: dict[str, Any], noise: SensorNoise, gyro: GyroData, star: StarData | None, cal: Calibration, calib: bool
) -> str:
    """The NIS warning, naming the sensor the data blame and the noise they suggest: the noise
    learned from this telemetry when it disagrees with the one used, else √(NIS/3)·σ_st."""
    lo, hi = n["band_99"]
    side = "above" if n["mean"] > hi else "below"
    head = (
        f"{m}: NIS mean {n['mean']:.3g} over {n['samples']} {n['tested']} star samples is {side} its 99 % band "
        f"{lo:.3g}–{hi:.3g} (expected 3)"
    )
    used_st = noise.star_noise_rad * ARCSEC_PER_RAD
    used_arw = noise.arw_rad_rt_s * ARCSEC_PER_RAD
    ch = characterize(gyro, star, calibration=cal)
    learned_st = ch.noise.star_noise_rad * ARCSEC_PER_RAD
    learned_arw = ch.noise.arw_rad_rt_s * ARCSEC_PER_RAD
    off = 1.0 + NOISE_MODEL_TOL
    if ch.star_learned and not 1 / off <= learned_st / used_st <= off:
        return (
            f"{head}: the star tracker's noise used, {used_st:.3g}″, disagrees with the {learned_st:.3g}″ the "
            "telemetry suggests (astrosins characterize): estimate without --config to use the learned noise, or set "
            f"[sensors] star_noise_arcsec = {learned_st:.3g}"
        )
    if ch.gyro_learned and not 1 / off <= learned_arw / used_arw <= off:
        return (
            f"{head}: the gyro's angle random walk used, {used_arw:.3g}″/√s, disagrees with the {learned_arw:.3g}″/√s "
            "the telemetry suggests (astrosins characterize): set [sensors] arw_arcsec_rt_s or estimate without "
            "--config"
        )
    suggested = math.sqrt(max(n["mean"], 0.0) / NIS_DOF) * used_st
    cause = (
        "the gyro calibration: see the warning on the body rate"
        if calib
        else "a gyro calibration, star time tags, a head's boresight noise"
    )
    return (
        f"{head}: the star tracker's residuals suggest a noise of {suggested:.3g}″ (√(NIS/3) × {used_st:.3g}″), "
        f"while the noise learned from the telemetry is {learned_st:.3g}″, so an error the noise model leaves out is "
        f"likely ({cause})"
    )
