"""One entry point for every estimator on the same telemetry: SINS (ours and the paper's scheme as
written), MEKF, rate-gated MEKF, RTS smoother.

The estimators themselves live in :mod:`astrosins.sins` (the SINS core, both schemes) and
:mod:`astrosins.baselines` (MEKF, smoother); this module only dispatches and parses user input.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from astrosins import _native, baselines, runreport, sins
from astrosins.config import EstimatorConfig
from astrosins.telemetry import Calibration, EstimateData, GyroData, StarData
from astrosins.validate import checked_inputs

log = logging.getLogger(__name__)

#: A star time tag within this of its retiming target is already on the gyro clock (float rounding
#: of k·Tq is ≪ 1 µs; a real tracker's exposure offset is milliseconds).
ON_CLOCK_TOL_S = 1e-6
#: Star quaternions whose norm is further than this from 1 are left to the estimators' own
#: rejection (the core refuses to retime them; ``astrosins_core::retime::UNIT_NORM_TOL``).
UNIT_NORM_TOL = 1e-6

#: ``"mekf-gated"`` is the MEKF updating only while |ω̂| ≤ the SINS's correction threshold
#: (``SinsConfig.rate_threshold_deg_s`` of the ``[sins]`` table, unless ``[mekf]`` sets
#: ``max_update_rate_deg_s``): the like-for-like comparison with the SINS (docs/baselines.md §1).
#: ``"sins-paper"`` is the paper's scheme as written (stationary Luenberger gains, SG-filtered
#: increments through the pasted cubic, no reset or outlier gate; :func:`astrosins.sins.paper_config`),
#: ``"sins"`` the project's estimator (docs/sins.md; what each change buys: docs/accuracy-paper.md).
METHODS = ("sins", "sins-paper", "mekf", "mekf-gated", "smoother")
#: The methods that run the SINS core (the AS samples are used where they fall, not retimed).
SINS_METHODS = ("sins", "sins-paper")


def parse_quaternion(text: str | Sequence[float]) -> np.ndarray:
    """``"q0,q1,q2,q3"`` (scalar first) → a unit quaternion; an error names what is wrong."""
    parts = text.split(",") if isinstance(text, str) else list(text)
    try:
        q = np.array([float(p) for p in parts], dtype=np.float64)
    except ValueError:
        raise ValueError(f"initial quaternion {text!r}: four comma-separated numbers expected") from None
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise ValueError(f"initial quaternion {text!r}: four finite numbers expected (q0,q1,q2,q3)")
    n = float(np.linalg.norm(q))
    if abs(n - 1.0) > 1e-6:
        raise ValueError(f"initial quaternion {text!r}: norm {n:.9f} is not 1")
    return q / n


def _retime_targets(gyro: GyroData, star: StarData, to_grid_s: float | None) -> tuple[np.ndarray, np.ndarray]:
    """(targets, mask): the gyro-clock instant each star row goes to and whether it is carried there."""
    tg = np.asarray(gyro.t, dtype=np.float64)
    tq = float(gyro.tq_s)
    t_start = float(tg[0]) - tq
    # The gyro-clock instants: the sample times, and t_gyro[0] − Tq where the first increment starts.
    nodes = np.concatenate([[t_start], tg])
    return retime_targets(nodes, (t_start, float(tg[-1])), star, tq, to_grid_s)


def retime_targets(
    nodes: np.ndarray, span: tuple[float, float], star: StarData, tq_s: float, to_grid_s: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`retime_star`'s targets and mask for the star rows against gyro-clock ``nodes`` (all of
    them, or a run of consecutive ones bracketing every row) of a gyro record spanning
    ``span`` = (t_gyro[0] − Tq, t_gyro[−1])."""
    ts = np.asarray(star.t, dtype=np.float64)
    t_start, t_end = span
    if to_grid_s is None:
        # The nearest gyro-clock instant.
        i = np.clip(np.searchsorted(nodes, ts), 1, len(nodes) - 1)
        target = np.where(np.abs(ts - nodes[i - 1]) <= np.abs(nodes[i] - ts), nodes[i - 1], nodes[i])
        near = np.ones(len(ts), dtype=bool)
    else:
        # The SINS's To grid t_gyro[0] − Tq + k·To; only when within Tq/2 of τ (else: the SINS's own handling).
        target = t_start + np.round((ts - t_start) / to_grid_s) * to_grid_s
        near = np.abs(target - ts) <= 0.5 * tq_s
    norm_ok = np.abs(np.linalg.norm(star.q, axis=1) - 1.0) <= UNIT_NORM_TOL
    inside = (ts >= t_start) & (ts <= t_end) & (target >= t_start) & (target <= t_end)
    off = np.abs(target - ts) > ON_CLOCK_TOL_S
    mask = near & off & inside & np.asarray(star.valid, dtype=bool) & norm_ok & np.isfinite(ts)
    return target, mask


def star_on_clock(gyro: GyroData, star: StarData | None, to_grid_s: float | None = None) -> bool:
    """True when every valid star time tag is within :data:`ON_CLOCK_TOL_S` of a gyro sample instant
    (``to_grid_s``: of the To grid ``t_gyro[0] − Tq + k·To``, or more than Tq/2 off it) — nothing to retime."""
    if star is None or len(star) == 0 or len(gyro) < 2:
        return True
    return not bool(np.any(_retime_targets(gyro, star, to_grid_s)[1]))


def retime_star(
    gyro: GyroData,
    star: StarData,
    calibration: Calibration | None = None,
    to_grid_s: float | None = None,
    *,
    bias_rad_s: Sequence[float] = (0.0, 0.0, 0.0),
) -> StarData:
    """The star stream carried from the tracker's exposure instants τ onto the gyro clock:
    ``Λ(t_g) = Λ(τ) ∘ R(τ → t_g)`` with R from the calibrated gyro increments (constant rate inside
    an increment; ``astrosins_core::retime``; error O(ω̇·Tq²) + |δb|·|t_g − τ|, ≤ 0.02″ from a
    1.3″/s bias over Tq/2).

    Targets: ``to_grid_s`` None (the MEKF, smoother) → the nearest gyro sample instant; a To
    [s] (the SINS) → the nearest instant ``t_gyro[0] − Tq + k·To`` of its correction grid, only
    when within Tq/2 of τ (other rows are left to the SINS's own handling). Rows already on the
    clock (within :data:`ON_CLOCK_TOL_S`), invalid or non-unit rows and rows outside the gyro span
    are returned unchanged. ``bias_rad_s``: a bias estimate added to the corrected rate (b^g sign)."""
    gyro, star, _ = checked_inputs(gyro, star)
    if len(star) == 0:
        return star
    cal = calibration or Calibration()
    target, mask = _retime_targets(gyro, star, to_grid_s)
    if not mask.any():
        return star
    q = _native.retime_star(
        np.ascontiguousarray(gyro.t, dtype=np.float64),
        np.ascontiguousarray(gyro.dtheta, dtype=np.float64),
        np.ascontiguousarray(star.t, dtype=np.float64),
        np.ascontiguousarray(star.q, dtype=np.float64),
        np.ascontiguousarray(target, dtype=np.float64),
        np.ascontiguousarray(mask, dtype=bool),
        scale_error=cal.scale_error,
        misalignment_rad=[float(x) for x in cal.misalignment_rad],
        bias_rad_s=[float(x) for x in bias_rad_s],
    )
    t = np.where(mask, target, star.t)
    order = np.argsort(t, kind="stable")
    return StarData(t[order], q[order], np.asarray(star.valid)[order], np.asarray(star.head)[order])


def run(
    method: str,
    gyro: GyroData,
    star: StarData | None,
    *,
    config: EstimatorConfig | None = None,
    calibration: Calibration | None = None,
    initial_quaternion: np.ndarray | None = None,
    info: dict[str, Any] | None = None,
    report: bool = True,
) -> EstimateData:
    """Runs ``method`` (one of :data:`METHODS`) on the telemetry; the estimate carries its run
    report in ``.report`` (:class:`astrosins.runreport.RunReport`: counts, noise used and its
    source, NIS, warnings; ``report=False`` skips its checks, e.g. to time the estimator alone).

    Star time tags not on the gyro clock (tracker exposure instants) are first carried onto it by
    :func:`retime_star`: to the nearest gyro sample for the MEKF and smoother, to the SINS's To grid
    (within Tq/2) for the SINS. ``info``, when given, receives ``"retimed"``: the number of star
    rows carried (also logged at INFO level), and ``"counters"``: the estimator's event counters (the
    SINS's :func:`astrosins.sins.run_sins_with_counters`, the MEKF's and smoother's
    :attr:`astrosins.baselines.MekfResult.counters`: spikes, saturation, gaps, resets, …)."""
    config = config or EstimatorConfig()
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r} (choose from {', '.join(METHODS)})")
    gyro, star, initial_quaternion = checked_inputs(gyro, star, initial_quaternion)
    if star is not None and config.noise.star_time_offset_s:
        # A constant tag offset (learned by astrosins characterize): the tags corrected once, here,
        # before any retiming; the estimators then see no offset left.
        star = star.shifted(float(config.noise.star_time_offset_s))
        config = replace(config, noise=replace(config.noise, star_time_offset_s=0.0))
    n_retimed = 0
    # The SINS uses every AS sample where it falls (carried to the next gyro node with its own
    # integration); the MEKF and smoother update at gyro samples, so theirs are retimed first.
    if method not in SINS_METHODS and star is not None and len(star) and len(gyro) >= 2:
        to_grid = None
        n_retimed = int(np.count_nonzero(_retime_targets(gyro, star, to_grid)[1]))
        if n_retimed:
            star = retime_star(gyro, star, calibration, to_grid)
            log.info("%s: %d star samples retimed onto the gyro clock", method, n_retimed)
    if info is not None:
        info["retimed"] = n_retimed
    if method in SINS_METHODS:
        sins_cfg = sins.SinsConfig.from_toml(config.sins)
        if method == "sins-paper":
            sins_cfg = sins.paper_config(gyro, star, sins_cfg)
        est, counters = sins.run_sins_with_counters(
            gyro, star, sins_cfg, noise=config.noise, calibration=calibration, initial_quaternion=initial_quaternion
        )
        est = replace(est, method=method)
        if info is not None:
            info["counters"] = dict(counters)
        outcome = runreport.sins_outcome(counters, runreport.last_bias(est)) if report else None
    else:
        if star is None:
            raise ValueError(f"--method {method} needs a star file (only the SINS propagates without one)")
        res = baselines.run_mekf_detailed(
            gyro,
            star,
            mekf_config(method, config),
            noise=config.noise,
            calibration=calibration,
            smooth=method == "smoother",
        )
        est = res.estimate
        if info is not None:
            info["counters"] = dict(res.counters)
        outcome = None
        if report:
            tally = runreport.StarTally()
            tally.add(res.nis, res.outcome)
            last_sigma = res.sigma_bias[-1] if len(res.sigma_bias) else None
            outcome = runreport.mekf_outcome(tally, len(gyro), runreport.last_bias(est), last_sigma)
    if outcome is None:
        return est
    rep = runreport.build(
        method,
        runreport.PassCounts.of(gyro, star, est),
        gyro,
        star,
        outcome,
        noise=config.noise,
        noise_source=config.source,
        calibration=calibration,
        retimed=n_retimed,
        notes=config.notes,
    )
    return replace(est, report=rep)


def mekf_config(method: str, config: EstimatorConfig) -> baselines.MekfConfig:
    """The ``[mekf]`` configuration of ``method`` (``mekf``, ``mekf-gated``, ``smoother``): the head
    noise and rate gain of ``[sensors]`` unless ``[mekf]`` sets them, the SINS's rate gate for
    ``mekf-gated``."""
    cfg = _mekf_with_sensor_heads(baselines.MekfConfig.from_toml(config.mekf), config)
    if method == "mekf-gated" and cfg.max_update_rate_deg_s is None:
        cfg = replace(cfg, max_update_rate_deg_s=sins.SinsConfig.from_toml(config.sins).rate_threshold_deg_s)
    return cfg


def _mekf_with_sensor_heads(cfg: Any, config: EstimatorConfig) -> Any:
    """The per-head noise and the rate gain of ``[sensors]`` (learned by ``astrosins characterize``)
    for the MEKF, unless its own ``[mekf]`` table sets them."""
    from dataclasses import replace

    from astrosins.baselines import HeadNoise

    n = config.noise
    if n.star_heads and "heads" not in config.mekf:
        cfg = replace(cfg, heads={i: HeadNoise(q, s) for i, q, s in n.star_heads})
    if n.star_rate_noise_gain_per_deg_s > 0 and "star_rate_noise_gain_per_deg_s" not in config.mekf:
        cfg = replace(cfg, star_rate_noise_gain_per_deg_s=n.star_rate_noise_gain_per_deg_s)
    return cfg
