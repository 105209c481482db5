"""Estimator faults injected into telemetry, and the judgement of a run against the same run without
the fault (tests/val_faults_estimators.py and scripts/fault_campaign.py).

A fault takes a clean pass (:class:`astrosins.telemetry.Telemetry` with truth) and returns the
faulted gyro and star streams, and what the run needs besides (a reference other than the clean
pass, a configuration, an initial quaternion). A run is judged on the rows it vouches for
(``quality`` 1):

* **survived** — route attitude RMS within 1.5× that of the reference run + 0.05″ (and the same on
  maneuvers), bias error at the end (its mean over the last 20 s) within 5 % of |b|, and at most
  :data:`MAX_FLAGGED_SHARE` of the rows flagged;
* **degraded** — any of these missed, but the user is told: the warning of this fault (a
  ``warning:`` line naming it), or more than that share of the rows flagged;
* **wrong** — missed without a word: exit 0, rows it vouches for, no warning about it (a warning
  about something else does not count). The goal is none.

The reference is the same estimator on the clean pass — or, for an outage at the start, on the clean
pass cut where the outage ends (no estimator can have attitude or bias before its first star sample,
so the faulted run is held to what starting there gives). A calibration is judged by its scale error
and misalignment against the truth: survived within 1.5× the clean calibration's error + 10 ppm and
1″, degraded when beyond but within 3σ of its own reported uncertainty or warned.

Conventions: DESIGN.md §2 (quaternions scalar first, Hamilton, B relative to I); a star row's time
tag is the instant its quaternion refers to, so a tag error δ means the row holds Λ(t + δ).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from astrosins import attitude as att
from astrosins import metrics
from astrosins.telemetry import EstimateData, GyroData, Segment, StarData, Telemetry
from astrosins.units import ARCSEC_PER_RAD, RAD_PER_ARCSEC, RAD_PER_DEG

#: The goal's criteria (docs/faults.md): route attitude within 1.5× the reference + 0.05″ …
ATT_FACTOR = 1.5
ATT_MARGIN_ARCSEC = 0.05
#: … and the bias back within 5 % of |b| (mean error over the last 20 s of the pass).
BIAS_REL_TOL = 0.05
BIAS_END_WINDOW_S = 20.0
#: A run that flags more than this share of its rows has not survived, it is degraded (told).
MAX_FLAGGED_SHARE = 0.25
#: A calibration survives within 1.5× the clean calibration's error plus these.
CAL_SCALE_MARGIN = 10e-6
CAL_MISALIGNMENT_MARGIN_ARCSEC = 1.0
#: … or is degraded (not wrong) within this many of its own reported σ (window-correlated).
CAL_SIGMA_FACTOR = 3.0

#: Fault sizes (docs/faults.md): the issue's cases.
OUTAGE_START_S = 30.0
OUTAGE_S = 10.0
FLICKER_ROWS, FLICKER_WITHIN_S = 20, 10.0
OUTLIER_SHARE, OUTLIER_MIN_ARCSEC, OUTLIER_MAX_ARCSEC = 0.02, 5.0, 500.0
SIGN_FLIP_SHARE = 0.1
SPIKES, SPIKE_FACTOR = 3, 1000.0
SATURATION_DEG_S = 2.0
SHORT_GAP_SAMPLES, LONG_GAP_S = 3, 2.0
TAG_JITTER_S = 5e-3  # ± (uniform)
TAG_OFFSET_S = 3e-3
WRONG_START_DEG = 5.0
MISIDENTIFIED_S, MISIDENTIFIED_DEG = 2.0, 20.0


@dataclass(frozen=True)
class Faulted:
    """A faulted pass: the streams, and what the run needs besides."""

    gyro: GyroData
    star: StarData
    #: The reference's start [s] (None: the clean pass itself; else the clean pass from there).
    reference_from_s: float | None = None
    #: ``[sins]`` / ``[mekf]`` keys the run is configured with (besides the learned noise).
    tables: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: An initial quaternion to give (the attitude at t0 − Tq).
    initial_quaternion: np.ndarray | None = None
    #: The calibration is learned from this faulted pass (its fault is a property of the system).
    calibrate_on_fault: bool = False


@dataclass(frozen=True)
class Fault:
    """One fault: a name, what it is, which estimators it applies to (None = all), the injector."""

    name: str
    what: str
    inject: Callable[[Telemetry, np.random.Generator], Faulted]
    methods: tuple[str, ...] | None = None
    #: The warning that tells the user of this fault (a substring of the `warning:` line), if any.
    warning: str | None = None


def _star(s: StarData, **kw: Any) -> StarData:
    d = {"t": s.t, "q": s.q, "valid": s.valid, "head": s.head, **kw}
    return StarData(
        np.asarray(d["t"], np.float64), np.asarray(d["q"], np.float64), np.asarray(d["valid"], bool), d["head"]
    )


def truth_rate_at(tel: Telemetry, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Λ, ω) of the truth at `t`: the nearest truth sample carried by its rate (first order in the
    ≤ half-sample offset; the star rows of the passes here fall on truth samples)."""
    assert tel.truth is not None
    tt = tel.truth.t
    i = np.clip(np.searchsorted(tt, t), 1, len(tt) - 1)
    i = np.where(np.abs(tt[i - 1] - t) <= np.abs(tt[i] - t), i - 1, i)
    w = tel.truth.omega[i]
    q = att.multiply(tel.truth.q[i], att.from_rotvec(w * (t - tt[i])[:, None]))
    return q, w


def _retagged(tel: Telemetry, delta_s: np.ndarray) -> StarData:
    """Every star row holding Λ(t + δ) instead of Λ(t), its own noise kept: Λ(t) ∘ exp(ω δ) ∘ n."""
    s = tel.star
    q_true, w = truth_rate_at(tel, s.t)
    noise = att.multiply(att.conjugate(q_true), s.q)
    moved = att.multiply(q_true, att.from_rotvec(w * delta_s[:, None]))
    q = np.where(s.valid[:, None], att.multiply(moved, noise), s.q)
    return _star(s, q=q)


def _route_window(tel: Telemetry, length_s: float) -> tuple[float, float]:
    """A window of `length_s` in the middle of the second route (the first if there is one only)."""
    routes = [g for g in tel.segments if g.kind == "route"] or [Segment("all", "route", tel.gyro.t[0], tel.gyro.t[-1])]
    r = routes[1] if len(routes) > 1 else routes[0]
    mid = 0.5 * (r.t0 + r.t1)
    return mid - 0.5 * length_s, mid + 0.5 * length_s


def _outage(t0: float, t1: float) -> Callable[[Telemetry, np.random.Generator], Faulted]:
    def inject(tel: Telemetry, rng: np.random.Generator) -> Faulted:
        s = tel.star
        v = s.valid & ~((s.t >= t0) & (s.t < t1))
        return Faulted(tel.gyro, _star(s, valid=v))

    return inject


def outage_start(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    t0 = float(tel.gyro.t[0])
    s = tel.star
    return Faulted(tel.gyro, _star(s, valid=s.valid & (s.t >= t0 + OUTAGE_START_S)), t0 + OUTAGE_START_S)


def outage_middle(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    return _outage(*_route_window(tel, OUTAGE_S))(tel, rng)


def outage_end(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    t1 = float(tel.gyro.t[-1])
    return _outage(t1 - OUTAGE_S, t1 + 1.0)(tel, rng)


def flicker(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    s = tel.star
    first = np.nonzero(s.valid & (s.t < s.t[0] + FLICKER_WITHIN_S))[0]
    v = s.valid.copy()
    v[rng.choice(first, min(FLICKER_ROWS, len(first)), replace=False)] = False
    return Faulted(tel.gyro, _star(s, valid=v))


def outliers(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    s = tel.star
    k = rng.choice(len(s), max(1, round(OUTLIER_SHARE * len(s))), replace=False)
    size = np.exp(rng.uniform(math.log(OUTLIER_MIN_ARCSEC), math.log(OUTLIER_MAX_ARCSEC), len(k))) * RAD_PER_ARCSEC
    axis = rng.normal(size=(len(k), 3))
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    q = s.q.copy()
    q[k] = att.multiply(q[k], att.from_rotvec(axis * size[:, None]))
    return Faulted(tel.gyro, _star(s, q=q))


def sign_flips(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    s = tel.star
    q = s.q.copy()
    k = rng.choice(len(s), round(SIGN_FLIP_SHARE * len(s)), replace=False)
    q[k] = -q[k]
    return Faulted(tel.gyro, _star(s, q=q))


def spikes(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    g = tel.gyro
    d = g.dtheta.copy()
    k = rng.choice(np.arange(100, len(d) - 100), SPIKES, replace=False)
    d[k] *= SPIKE_FACTOR
    return Faulted(GyroData(g.t, d), tel.star)


def saturation(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    g = tel.gyro
    lim = SATURATION_DEG_S * RAD_PER_DEG * g.tq_s
    return Faulted(GyroData(g.t, np.clip(g.dtheta, -lim, lim)), tel.star)


def saturation_known_limit(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    limit = {"gyro_rate_limit_deg_s": SATURATION_DEG_S}
    return replace(saturation(tel, rng), tables={"sins": dict(limit), "mekf": dict(limit)})


def _gap(tel: Telemetry, start: int, n: int) -> Faulted:
    g = tel.gyro
    keep = np.ones(len(g), dtype=bool)
    keep[start : start + n] = False
    return Faulted(GyroData(g.t[keep], g.dtheta[keep]), tel.star)


def gap_short(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    g = tel.gyro
    return _gap(tel, int(rng.integers(len(g) // 4, 3 * len(g) // 4)), SHORT_GAP_SAMPLES)


def gap_long(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    g = tel.gyro
    n = round(LONG_GAP_S / g.tq_s)
    return _gap(tel, int(rng.integers(len(g) // 4, 3 * len(g) // 4)), n)


def tag_jitter(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    return Faulted(tel.gyro, _retagged(tel, rng.uniform(-TAG_JITTER_S, TAG_JITTER_S, len(tel.star))))


def tag_offset(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    star = _retagged(tel, np.full(len(tel.star), TAG_OFFSET_S))
    return Faulted(tel.gyro, star, calibrate_on_fault=True)


def wrong_start(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    """An initial attitude given 5° off (the attitude at the start of the first increment)."""
    q0, _ = truth_rate_at(tel, np.array([tel.gyro.t[0] - tel.gyro.tq_s]))
    axis = rng.normal(size=3)
    axis *= WRONG_START_DEG * RAD_PER_DEG / np.linalg.norm(axis)
    return Faulted(tel.gyro, tel.star, initial_quaternion=att.multiply(q0, att.from_rotvec(axis[None]))[0])


def misidentified_start(tel: Telemetry, rng: np.random.Generator) -> Faulted:
    """The star tracker's first 2 s misidentified: every sample there 20° off (one wrong rotation)."""
    s = tel.star
    axis = rng.normal(size=3)
    axis *= MISIDENTIFIED_DEG * RAD_PER_DEG / np.linalg.norm(axis)
    k = s.t < s.t[0] + MISIDENTIFIED_S
    q = s.q.copy()
    q[k] = att.multiply(q[k], np.broadcast_to(att.from_rotvec(axis[None]), (int(k.sum()), 4)))
    return Faulted(tel.gyro, _star(s, q=q))


FAULTS: tuple[Fault, ...] = (
    Fault("outage at the start", f"no valid star for the first {OUTAGE_START_S:g} s", outage_start),
    Fault("outage in the middle", f"{OUTAGE_S:g} s without star in the middle of a route", outage_middle),
    Fault("outage at the end", f"no star for the last {OUTAGE_S:g} s", outage_end),
    Fault("flicker", f"{FLICKER_ROWS} invalid star rows in the first {FLICKER_WITHIN_S:g} s", flicker),
    Fault(
        "outliers",
        f"{OUTLIER_SHARE:.0%} of star rows {OUTLIER_MIN_ARCSEC:g}–{OUTLIER_MAX_ARCSEC:g}″ off (log-uniform)",
        outliers,
    ),
    Fault("sign flips", f"{SIGN_FLIP_SHARE:.0%} of star quaternions q → −q", sign_flips),
    Fault("gyro spikes", f"{SPIKES} increments × {SPIKE_FACTOR:g}", spikes),
    Fault("gyro saturation (flat tops)", f"every axis clipped at {SATURATION_DEG_S:g} °/s", saturation),
    Fault(
        "gyro saturation (rate limit configured)",
        f"clipped at {SATURATION_DEG_S:g} °/s, gyro_rate_limit_deg_s = {SATURATION_DEG_S:g} in [sins], [mekf]",
        saturation_known_limit,
        ("sins", "mekf", "mekf-gated", "smoother"),
    ),
    Fault("gyro gap (short)", f"{SHORT_GAP_SAMPLES} increments lost", gap_short, warning="lost gyro increments"),
    Fault("gyro gap (long)", f"{LONG_GAP_S:g} s of increments lost", gap_long),
    Fault(
        "star time-tag jitter",
        f"tags wrong by ±{TAG_JITTER_S * 1e3:g} ms (uniform)",
        tag_jitter,
        warning="time tags jitter",
    ),
    Fault(
        "star time-tag offset",
        f"tags {TAG_OFFSET_S * 1e3:g} ms early (every row holds Λ(t + {TAG_OFFSET_S * 1e3:g} ms))",
        tag_offset,
        warning="offset from the gyro clock",
    ),
    Fault("wrong initial attitude", f"initial quaternion given {WRONG_START_DEG:g}° off", wrong_start, ("sins",)),
    Fault(
        "misidentified start",
        f"star samples of the first {MISIDENTIFIED_S:g} s {MISIDENTIFIED_DEG:g}° off",
        misidentified_start,
    ),
)
FAULTS_BY_NAME = {f.name: f for f in FAULTS}
ESTIMATORS = ("sins", "mekf", "mekf-gated", "smoother")


def cut(tel: Telemetry, from_s: float) -> tuple[GyroData, StarData]:
    """The clean streams from `from_s` on (the reference of an outage at the start)."""
    g, s = tel.gyro, tel.star
    kg, ks = g.t > from_s, s.t >= from_s
    return GyroData(g.t[kg], g.dtheta[kg]), StarData(s.t[ks], s.q[ks], s.valid[ks], s.head[ks])


@dataclass(frozen=True)
class Figures:
    """What a run reached on the rows it vouches for."""

    route_arcsec: float
    maneuver_arcsec: float
    bias_end_rel: float
    flagged: int
    rows: int


def figures(est: EstimateData, tel: Telemetry) -> Figures:
    q = est.quality if est.quality is not None else np.ones(len(est), dtype=bool)
    assert tel.truth is not None
    vouched = replace(est, t=est.t[q], q=est.q[q], omega=est.omega[q], bias=est.bias[q], sigma=None, quality=None)
    b_true = metrics.true_bias_at(tel, vouched.t) if len(vouched) else np.zeros((0, 3))
    err = metrics.errors(vouched, tel.truth, b_true) if len(vouched) else None
    if err is None or err.bias_arcsec_s is None:
        return Figures(math.inf, math.inf, math.inf, int((~q).sum()), len(est))
    route = metrics.segment_mask(err.t, tel.segments, "route")
    man = metrics.segment_mask(err.t, tel.segments, "maneuver")
    end = err.t >= tel.gyro.t[-1] - BIAS_END_WINDOW_S
    b_norm = float(np.linalg.norm(np.asarray(tel.meta.bias_rad_s))) * ARCSEC_PER_RAD
    bias_end = float(np.mean(np.linalg.norm(err.bias_arcsec_s[end], axis=1))) / b_norm if end.any() else math.inf
    rms = lambda m: metrics.rms_norm(err.attitude_arcsec[m]) if m.any() else 0.0  # noqa: E731
    return Figures(rms(route), rms(man), bias_end, int((~q).sum()), len(est))


def within(fault: Figures, ref: Figures) -> list[str]:
    """The criteria `fault` misses against `ref` (empty: survived)."""
    misses = []
    if not fault.route_arcsec <= ATT_FACTOR * ref.route_arcsec + ATT_MARGIN_ARCSEC:
        misses.append(f"route {fault.route_arcsec:.3g}″ > {ATT_FACTOR:g}×{ref.route_arcsec:.3g}″+{ATT_MARGIN_ARCSEC:g}")
    if not fault.maneuver_arcsec <= ATT_FACTOR * ref.maneuver_arcsec + ATT_MARGIN_ARCSEC:
        misses.append(
            f"maneuvers {fault.maneuver_arcsec:.3g}″ > {ATT_FACTOR:g}×{ref.maneuver_arcsec:.3g}″+{ATT_MARGIN_ARCSEC:g}"
        )
    if not fault.bias_end_rel <= BIAS_REL_TOL:
        misses.append(f"bias {100 * fault.bias_end_rel:.3g} % > {100 * BIAS_REL_TOL:g} %")
    if fault.flagged > MAX_FLAGGED_SHARE * fault.rows:
        misses.append(f"{fault.flagged} of {fault.rows} rows flagged")
    return misses


def verdict(misses: list[str], warnings: list[str] | tuple[str, ...], fault: Fault) -> str:
    """survived / degraded / wrong (module doc). A missed criterion is *degraded* only when the rows
    are flagged (every miss is the flagged share) or the warning of this very fault was given — a
    warning about something else does not excuse it."""
    if not misses:
        return "survived"
    only_flags = all(m.endswith("rows flagged") for m in misses)
    told = fault.warning is not None and any(fault.warning in w for w in warnings)
    return "degraded" if only_flags or told else "wrong"


def calibration_misses(cal: Any, clean: Any, tel: Telemetry) -> tuple[list[str], bool]:
    """(criteria missed, within 3σ of its own uncertainty) of a calibration against the truth."""
    m_true = float(tel.meta.scale_error or 0.0)
    d_true = np.asarray(tel.meta.misalignment_rad or (0.0, 0.0, 0.0))
    dm = abs(cal.scale_error - m_true)
    dd = float(np.linalg.norm(np.asarray(cal.misalignment_rad) - d_true)) * ARCSEC_PER_RAD
    dm0 = abs(clean.scale_error - m_true)
    dd0 = float(np.linalg.norm(np.asarray(clean.misalignment_rad) - d_true)) * ARCSEC_PER_RAD
    misses = []
    if dm > ATT_FACTOR * dm0 + CAL_SCALE_MARGIN:
        misses.append(f"|m̂ − m| {dm * 1e6:.3g} ppm > {ATT_FACTOR:g}×{dm0 * 1e6:.3g}+{CAL_SCALE_MARGIN * 1e6:g}")
    if dd > ATT_FACTOR * dd0 + CAL_MISALIGNMENT_MARGIN_ARCSEC:
        misses.append(f"|Δ̂ − Δ| {dd:.3g}″ > {ATT_FACTOR:g}×{dd0:.3g}+{CAL_MISALIGNMENT_MARGIN_ARCSEC:g}")
    st = cal.stats
    sm = float(st.get("scale_error_sigma_corr", 0.0))
    sd = float(np.linalg.norm(st.get("misalignment_sigma_corr_rad", (0.0, 0.0, 0.0)))) * ARCSEC_PER_RAD
    honest = (
        dm <= CAL_SIGMA_FACTOR * sm + CAL_SCALE_MARGIN and dd <= CAL_SIGMA_FACTOR * sd + CAL_MISALIGNMENT_MARGIN_ARCSEC
    )
    return misses, honest


def cost(f: Figures, ref: Figures) -> str:
    """The measured cost of a fault, for the docs table."""
    return (
        f"route {ref.route_arcsec:.2f}→{f.route_arcsec:.2f}″, maneuvers {ref.maneuver_arcsec:.2f}→"
        f"{f.maneuver_arcsec:.2f}″, bias at the end {100 * f.bias_end_rel:.1f} %, {f.flagged} rows flagged"
    )
