"""The SINS estimator of the paper (§3–7): Savitzky–Golay filtering of the IB increments, cubic rate
reconstruction per To, Dormand–Prince 5(4) integration of the MRP kinematics, Luenberger bias
observer with a Kalman-like gain schedule at To, and the bias forecast during fast maneuvers.

The numerics run in the allocation-free Rust core (``astrosins_core::sins``); this module holds the
configuration (:class:`SinsConfig`, also readable from a TOML ``[sins]`` table) and the batch entry
point :func:`run_sins`. See ``docs/sins.md`` for the algorithm, latency, continuity and gains.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from astrosins import _native, rates
from astrosins import _toml as tomllib
from astrosins.telemetry import Calibration, EstimateData, GyroData, SensorNoise, StarData, mean_period
from astrosins.units import ARCSEC_PER_RAD, DEG_PER_RAD, RAD_PER_ARCSEC, RAD_PER_DEG, from_si
from astrosins.validate import checked_inputs

#: ``SinsConfig::default()`` of the Rust core (SI units, Rust field names): the one source of the
#: defaults of :class:`SinsConfig`, hence of the TOML ``[sins]`` table (tests/ut_defaults.py).
CORE_DEFAULTS: dict[str, Any] = dict(_native.sins_defaults())
#: Two periods whose ratio is within this (relative) of a whole number are that multiple: periods
#: measured from float64 tags on a large epoch carry ≈ 1e-9 of rounding (2.4e-7 s over 240 s at Unix
#: time), a real star-tracker period that is not whole gyro periods is off by far more (≥ 1 µs of 0.25 s).
CLOCK_RATIO_TOL = 1e-6
#: The AS period without star data: the core's To.
DEFAULT_TO_S: float = float(CORE_DEFAULTS["to_s"])
#: Time constant [s] of the double pole of the paper's stationary observer (``sins-paper``,
#: :func:`paper_config`). The paper gives no gains, only the requirement "bias restored by 60 s": a
#: critically damped loop restores a bias step to 5 % in 4.74 τ without noise, and its stationary
#: bias noise falls as 1/√τ (σ_b ≈ σ_v/(2√τ) per axis). τ = 10 s is the slowest round value whose
#: noise-free transient at 60 s (1.7 % of |b|) is at the level of that noise (1.5 % of |b| on the
#: paper's scenario); the sweep of τ is measured in docs/accuracy-paper.md (scripts/accuracy_paper.py).
PAPER_OBSERVER_TAU_S = 10.0
#: The paper's stationary observer gains at the default To, used with ``gains = "constant"`` when
#: ``g1``/``g2_per_s`` are not given (Python only: the core's gain schedule has no default constant
#: pair; ``sins-paper`` recomputes them for the To of the data, :func:`paper_config`).
PAPER_G1, PAPER_G2_PER_S = (float(g) for g in _native.luenberger_double_pole_gains(PAPER_OBSERVER_TAU_S, DEFAULT_TO_S))
#: What ``sins-paper`` fixes (the paper's scheme, §4–7): the SG-filtered increments integrated through
#: the pasted cubic per To (Dormand–Prince 5(4) of the MRP kinematics), constant gains (their covariance
#: is the per-axis Joseph recursion), no attitude reset after gaps, no outlier gate, no spike screen.
#: The 0.5 °/s correction threshold and the bias forecast are the paper's and stay as configured.
PAPER_SCHEME: dict[str, Any] = {
    "integration": "pasted_cubic",
    "sg_in_integration": True,
    "gains": "constant",
    "covariance": "per_axis",
    "gap_reset_s": 1e9,
    "gate_sigma": 0.0,
    "gate_chi2": 0.0,
    "max_angular_accel_deg_s2": 0.0,
    "mode": "smoothed",
}
#: Star samples closer than this many Tq are one instant (several heads sampled together).
SAME_INSTANT_TQ = 1e-3


@dataclass(frozen=True)
class SinsConfig:
    """Configuration of the SINS estimator (units in the names; defaults in docs/sins.md, taken from
    the Rust core's ``SinsConfig::default()``, :data:`CORE_DEFAULTS`).

    ``tq_s`` None takes the gyro sampling period from the data (median spacing); ``to_s`` None the
    AS period from the star data (median spacing of the valid samples, rounded to a multiple of Tq),
    :data:`DEFAULT_TO_S` without star data; ``tp_s`` None outputs at To. To/Tq must be a multiple of
    4 (8 at 32 Hz, 16 at 64 Hz) and Tp a multiple of Tq with Tq < Tp ≤ To. ``gains`` is ``"kalman"``
    (schedule from the sensor noise) or ``"constant"`` (the paper's stationary observer with ``g1``
    and ``g2_per_s``). ``mode`` is ``"smoothed"`` (zero-phase, latency h·Tq + 2·To) or ``"realtime"``
    (causal, latency 0). ``covariance`` is ``"coupled"`` (default: the Kalman gains come from the
    6-state attitude/bias covariance with the body-rate transition, and the first AS sample after a
    gap is a Kalman update when its NIS is ≤ ``gap_update_chi2``, default 16.27 = χ²(3) 99.9 %; the
    MEKF-equivalent observer — docs/sins.md) or ``"per_axis"`` (the per-axis 2-state recursion,
    attitude reset after each gap: more tolerant of calibration residuals, less accurate in bias);
    constant gains always use the per-axis model. ``sg_window`` None picks the odd window closest
    to 0.5 s (17 at 32 Hz — the core's default — and 33 at 64 Hz; see docs/sins.md)."""

    tq_s: float | None = None
    to_s: float | None = None
    tp_s: float | None = None
    sg_window: int | None = None
    sg_order: int = CORE_DEFAULTS["sg_order"]
    sg_in_integration: bool = CORE_DEFAULTS["sg_in_integration"]
    dp5_substeps: int = CORE_DEFAULTS["dp5_substeps"]
    gains: str = CORE_DEFAULTS["gains"]
    g1: float = PAPER_G1
    g2_per_s: float = PAPER_G2_PER_S
    rate_threshold_deg_s: float = from_si(CORE_DEFAULTS["rate_threshold_rad_s"], DEG_PER_RAD)
    gap_reset_s: float = CORE_DEFAULTS["gap_reset_s"]
    forecast_window_s: float = CORE_DEFAULTS["forecast_window_s"]
    forecast_z: float = CORE_DEFAULTS["forecast_z"]
    gate_sigma: float = CORE_DEFAULTS["gate_sigma"]
    initial_bias_arcsec_s: tuple[float, float, float] = tuple(  # type: ignore[assignment]
        from_si(x, ARCSEC_PER_RAD) for x in CORE_DEFAULTS["initial_bias_rad_s"]
    )
    initial_bias_sigma_arcsec_s: float = from_si(CORE_DEFAULTS["initial_bias_sigma_rad_s"], ARCSEC_PER_RAD)
    initial_attitude_sigma_arcsec: float = from_si(CORE_DEFAULTS["initial_attitude_sigma_rad"], ARCSEC_PER_RAD)
    mode: str = CORE_DEFAULTS["mode"]
    quat_norm_tol: float = CORE_DEFAULTS["quat_norm_tol"]
    covariance: str = CORE_DEFAULTS["covariance"]
    gap_update_chi2: float = CORE_DEFAULTS["gap_update_chi2"]
    integration: str = CORE_DEFAULTS["integration"]
    max_angular_accel_deg_s2: float = from_si(CORE_DEFAULTS["max_angular_accel_rad_s2"], DEG_PER_RAD)
    gyro_rate_limit_deg_s: float = from_si(CORE_DEFAULTS["gyro_rate_limit_rad_s"], DEG_PER_RAD)
    star_time_sigma_s: float = CORE_DEFAULTS["star_time_sigma_s"]
    gate_chi2: float = CORE_DEFAULTS["gate_chi2"]

    @staticmethod
    def from_toml(source: str | Path | Mapping[str, Any]) -> SinsConfig:
        """From a TOML file (its ``[sins]`` table, or the whole file if it has none) or a mapping.

        Unknown keys raise ``ValueError`` naming the key."""
        if isinstance(source, Mapping):
            table: Mapping[str, Any] = source
        else:
            with open(source, "rb") as fh:
                doc = tomllib.load(fh)
            table = doc.get("sins", doc)
        if "sins" in table and isinstance(table["sins"], Mapping):
            table = table["sins"]
        names = {f.name for f in dataclasses.fields(SinsConfig)}
        for key in table:
            if key not in names:
                raise ValueError(f"[sins] unknown key {key!r} (known: {', '.join(sorted(names))})")
        kwargs = dict(table)
        for f in dataclasses.fields(SinsConfig):
            if f.name in kwargs and f.name != "initial_bias_arcsec_s":
                _check_type(f.name, kwargs[f.name], f.default)
        if "initial_bias_arcsec_s" in kwargs:
            b = tuple(float(x) for x in kwargs["initial_bias_arcsec_s"])
            if len(b) != 3:
                raise ValueError("[sins] initial_bias_arcsec_s must have 3 numbers")
            kwargs["initial_bias_arcsec_s"] = b
        return SinsConfig(**kwargs)


def _check_type(key: str, value: Any, default: Any) -> None:
    """A ``[sins]`` value must have the type of its field's default (None defaults: a number)."""
    if isinstance(default, bool):
        ok, want = isinstance(value, bool), "true or false"
    elif isinstance(default, str):
        ok, want = isinstance(value, str), "a string"
    elif isinstance(default, int) or key == "sg_window":
        ok, want = isinstance(value, int) and not isinstance(value, bool), "an integer"
    else:
        ok, want = isinstance(value, int | float) and not isinstance(value, bool), "a number"
    if not ok:
        raise ValueError(f"[sins] {key} = {value!r} must be {want}")


def default_sg_window(tq_s: float, mode: str = "smoothed") -> int:
    """The odd SG window spanning about 0.5 s (at most 33 samples, at least 5); in real-time mode the
    causal rate's ≈ 0.75 s (an end-point derivative needs the longer window to stay at the raw gyro's
    noise; :func:`astrosins.rates.window_for`)."""
    return rates.window_for(tq_s, causal=mode == "realtime")


def infer_to_s(star: StarData | None, tq_s: float, integration: str = "strapdown") -> float:
    """The AS period: the mean period (:func:`mean_period`) of the distinct instants of the valid star samples (rows of
    several heads at one instant, within 1e-3·Tq, count once; :data:`DEFAULT_TO_S` without two
    instants); for the paper's pasted-cubic integration rounded to a multiple of Tq (its intervals
    hold whole increments)."""
    if star is None:
        return DEFAULT_TO_S
    t = np.sort(np.asarray(star.t, dtype=np.float64)[np.asarray(star.valid, dtype=bool)])
    gaps = np.diff(t)
    if not np.any(gaps > SAME_INSTANT_TQ * tq_s):
        return DEFAULT_TO_S
    distinct = np.concatenate([t[:1], t[1:][gaps > SAME_INSTANT_TQ * tq_s]])
    spacing = mean_period(distinct)
    ratio = spacing / tq_s
    if integration == "pasted_cubic" or abs(ratio - round(ratio)) <= CLOCK_RATIO_TOL * ratio:
        # Whole gyro periods on one clock are exactly that (the float64 steps of the tags aside).
        return max(1, round(ratio)) * tq_s
    return spacing


def default_tp_s(to_s: float, tq_s: float) -> float:
    """The output period: the largest multiple of Tq not above To (at least 2·Tq)."""
    return max(2, math.floor(to_s / tq_s * (1.0 + CLOCK_RATIO_TOL))) * tq_s


def paper_gains(to_s: float, tau_s: float = PAPER_OBSERVER_TAU_S) -> tuple[float, float]:
    """(g1, g2 [1/s]) of the paper's stationary observer: a critically damped double pole of time
    constant ``tau_s`` at the correction period To (``luenberger::double_pole_gains``)."""
    g1, g2 = _native.luenberger_double_pole_gains(float(tau_s), float(to_s))
    return float(g1), float(g2)


def paper_config(
    gyro: GyroData,
    star: StarData | None,
    base: SinsConfig | None = None,
    *,
    tau_s: float = PAPER_OBSERVER_TAU_S,
) -> SinsConfig:
    """The paper's scheme as written (``--method sins-paper``): :data:`PAPER_SCHEME` over ``base``
    (the ``[sins]`` table: clocks, SG window, threshold, forecast), with the stationary gains of
    :func:`paper_gains` for the To of the data (inferred as :func:`run_sins` does)."""
    cfg = base or SinsConfig()
    tq = cfg.tq_s if cfg.tq_s is not None else gyro.tq_s
    to = cfg.to_s if cfg.to_s is not None else infer_to_s(star, tq, "pasted_cubic")
    g1, g2 = paper_gains(to, tau_s)
    return dataclasses.replace(cfg, **PAPER_SCHEME, g1=g1, g2_per_s=g2)


def _native_kwargs(
    cfg: SinsConfig, tq_s: float, to_s: float, noise: SensorNoise, cal: Calibration, q0: np.ndarray | None
) -> dict[str, Any]:
    return {
        "tq_s": tq_s,
        "to_s": to_s,
        "tp_s": default_tp_s(to_s, tq_s) if cfg.tp_s is None else cfg.tp_s,
        "sg_window": int(cfg.sg_window) if cfg.sg_window is not None else default_sg_window(tq_s, cfg.mode),
        "sg_order": int(cfg.sg_order),
        "sg_in_integration": bool(cfg.sg_in_integration),
        "dp5_substeps": int(cfg.dp5_substeps),
        "arw_rad_rt_s": noise.arw_rad_rt_s,
        "rrw_rad_s_rt_s": noise.rrw_rad_s_rt_s,
        "star_noise_rad": noise.star_noise_rad,
        "gains": cfg.gains,
        "g1": cfg.g1,
        "g2_per_s": cfg.g2_per_s,
        "rate_threshold_rad_s": cfg.rate_threshold_deg_s * RAD_PER_DEG,
        "gap_reset_s": cfg.gap_reset_s,
        "forecast_window_s": cfg.forecast_window_s,
        "forecast_z": cfg.forecast_z,
        "gate_sigma": cfg.gate_sigma,
        "initial_bias_rad_s": [float(x) * RAD_PER_ARCSEC for x in cfg.initial_bias_arcsec_s],
        "initial_bias_sigma_rad_s": cfg.initial_bias_sigma_arcsec_s * RAD_PER_ARCSEC,
        "initial_attitude_sigma_rad": cfg.initial_attitude_sigma_arcsec * RAD_PER_ARCSEC,
        "initial_quaternion": None if q0 is None else [float(x) for x in q0],
        "scale_error": float(cal.scale_error),
        "misalignment_rad": [float(x) for x in cal.misalignment_rad],
        "mode": cfg.mode,
        "quat_norm_tol": cfg.quat_norm_tol,
        "covariance": cfg.covariance,
        "gap_update_chi2": cfg.gap_update_chi2,
        "integration": cfg.integration,
        "max_angular_accel_rad_s2": cfg.max_angular_accel_deg_s2 * RAD_PER_DEG,
        "gyro_rate_limit_rad_s": cfg.gyro_rate_limit_deg_s * RAD_PER_DEG,
        "star_rate_noise_gain_per_deg_s": float(noise.star_rate_noise_gain_per_deg_s),
        # [sins] wins when it sets one; else the sensor's (learned by astrosins characterize).
        "star_time_sigma_s": cfg.star_time_sigma_s or float(noise.star_time_sigma_s),
        "gate_chi2": cfg.gate_chi2,
    }


def run_sins_with_counters(
    gyro: GyroData,
    star: StarData | None = None,
    config: SinsConfig | None = None,
    *,
    noise: SensorNoise | None = None,
    calibration: Calibration | None = None,
    initial_quaternion: ArrayLike | None = None,
) -> tuple[EstimateData, dict[str, float]]:
    """As :func:`run_sins`, also returning the estimator's event counters (bad samples, resets, …;
    integers), the NIS sums of the AS samples it judged and used (``nis_judged_sum``,
    ``nis_judged_count``, ``nis_used_sum``, ``nis_used_count``: ``astrosins_core::sins::NisStats``)
    and the bias 1σ per axis of the last estimate (``final_bias_sigma_rad_s``)."""
    gyro, star, q0 = checked_inputs(gyro, star, initial_quaternion)
    cfg = config or SinsConfig()
    noise = noise or SensorNoise.paper_default()
    cal = calibration or Calibration()
    if star is None and q0 is None:
        raise ValueError("run_sins without star data is pure inertial propagation: give initial_quaternion")
    if star is not None:
        star = star.shifted(float(noise.star_time_offset_s))  # a constant tag offset (SensorNoise)
    t = np.ascontiguousarray(gyro.t, dtype=np.float64)
    d = np.ascontiguousarray(gyro.dtheta, dtype=np.float64)
    tq = cfg.tq_s if cfg.tq_s is not None else gyro.tq_s
    to = cfg.to_s if cfg.to_s is not None else infer_to_s(star, tq, cfg.integration)
    r_rows = None
    if star is None:
        st, sq, sv = np.zeros(0), np.zeros((0, 4)), np.zeros(0)
    else:
        st = np.ascontiguousarray(star.t, dtype=np.float64)
        sq = np.ascontiguousarray(star.q, dtype=np.float64)
        sv = np.ascontiguousarray(star.valid, dtype=np.float64)
        order = np.argsort(st, kind="stable")
        st, sq, sv = st[order], sq[order], sv[order]
        if noise.star_heads:  # each head's own (anisotropic) noise
            r_rows = np.ascontiguousarray(noise.star_noise_rows(star)[order])
    stream = _native.sins_stream(**_native_kwargs(cfg, tq, to, noise, cal, q0))
    head, tail = stream.push(t, d, st, sq, sv, star_r_body=r_rows), stream.finish()
    te, qe, we, be, _corrected, sig, quality = (np.concatenate([a, b]) for a, b in zip(head, tail, strict=True))
    counters = stream.counters()
    if len(te) == 0:
        n_valid = int(np.count_nonzero(sv))
        raise ValueError(
            f"SINS produced no estimate: no valid AS sample ({n_valid} valid of {len(st)}) within the gyro "
            f"data (t = {t[0] - tq:.6g} … {t[-1]:.6g} s), and no initial_quaternion was given"
        )
    est = EstimateData(
        t=te, q=qe, omega=we, bias=be, method="sins", sigma=np.repeat(sig[:, :1], 3, axis=1), quality=quality
    )
    counters["final_bias_sigma_rad_s"] = float(sig[-1, 1])
    return est, counters


def run_sins(
    gyro: GyroData,
    star: StarData | None = None,
    config: SinsConfig | None = None,
    *,
    noise: SensorNoise | None = None,
    calibration: Calibration | None = None,
    initial_quaternion: ArrayLike | None = None,
) -> EstimateData:
    """Runs the SINS estimator over a whole pass; returns the coordinated estimates at Tp.

    ``noise`` tunes the observer (default :meth:`SensorNoise.paper_default`); ``calibration``
    (m, Δ) corrects every increment (identity by default — calibrate before judging the bias,
    DESIGN.md §7). Without ``star`` the estimator propagates purely inertially from
    ``initial_quaternion`` (then required), the attitude at the start of the first increment
    (``gyro.t[0] − Tq``). With star data and no initial quaternion, the attitude is taken from the
    first valid AS sample; estimates start there. ``EstimateData.sigma`` is the observer model's
    1σ attitude uncertainty per axis [rad]."""
    est, _ = run_sins_with_counters(
        gyro, star, config, noise=noise, calibration=calibration, initial_quaternion=initial_quaternion
    )
    return est


def savgol_coeffs(window: int, order: int, deriv: int = 0, pos: int | None = None) -> np.ndarray:
    """Savitzky–Golay coefficients of the core in "dot" order (scipy ``savgol_coeffs(use="dot")``)."""
    return _native.savgol_coeffs(window, order, deriv, pos)
