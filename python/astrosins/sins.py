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
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from astrosins import _native
from astrosins.telemetry import Calibration, EstimateData, GyroData, SensorNoise, StarData
from astrosins.validate import checked_inputs

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ARCSEC = math.pi / 180.0 / 3600.0


@dataclass(frozen=True)
class SinsConfig:
    """Configuration of the SINS estimator (units in the names; defaults in docs/sins.md).

    ``tq_s`` None takes the gyro sampling period from the data (median spacing); ``to_s`` None the
    AS period from the star data (median spacing of the valid samples, rounded to a multiple of Tq),
    0.25 s without star data; ``tp_s`` None outputs at To. To/Tq must be a multiple of 4 (8 at 32 Hz,
    16 at 64 Hz) and Tp a multiple of Tq with Tq < Tp ≤ To. ``gains`` is ``"kalman"`` (schedule from
    the sensor noise) or ``"constant"`` (the paper's stationary observer with ``g1`` and
    ``g2_per_s``). ``mode`` is ``"smoothed"`` (zero-phase, latency h·Tq + 2·To) or ``"realtime"``
    (causal, latency 0). ``covariance`` is ``"coupled"`` (default: the Kalman gains come from the
    6-state attitude/bias covariance with the body-rate transition, and the first AS sample after a
    gap is a Kalman update when its NIS is ≤ ``gap_update_chi2``, default 16.27 = χ²(3) 99.9 %; the
    MEKF-equivalent observer — docs/sins.md) or ``"per_axis"`` (the per-axis 2-state recursion,
    attitude reset after each gap: more tolerant of calibration residuals, less accurate in bias);
    constant gains always use the per-axis model. ``sg_window`` None
    picks the odd window closest to 0.5 s (17 at 32 Hz, 33 at 64 Hz; see docs/sins.md)."""

    tq_s: float | None = None
    to_s: float | None = None
    tp_s: float | None = None
    sg_window: int | None = None
    sg_order: int = 3
    sg_in_integration: bool = False
    dp5_substeps: int = 1
    gains: str = "kalman"
    g1: float = 0.1
    g2_per_s: float = 0.004
    rate_threshold_deg_s: float = 0.5
    gap_reset_s: float = 2.0
    forecast_window_s: float = 20.0
    forecast_z: float = 3.0
    gate_sigma: float = 5.0
    initial_bias_arcsec_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    initial_bias_sigma_arcsec_s: float = 5.0
    initial_attitude_sigma_arcsec: float = 10.0
    mode: str = "smoothed"
    quat_norm_tol: float = 1e-3
    covariance: str = "coupled"
    gap_update_chi2: float = 16.27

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


def default_sg_window(tq_s: float) -> int:
    """The odd SG window spanning about 0.5 s (at most 33 samples, at least 5)."""
    n = round(0.5 / tq_s)
    w = n + 1 if n % 2 == 0 else n
    return max(5, min(33, w))


DEFAULT_TO_S = 0.25


def infer_to_s(star: StarData | None, tq_s: float) -> float:
    """The AS period: median spacing of the valid star samples as a multiple of Tq (0.25 s without)."""
    if star is None:
        return DEFAULT_TO_S
    t = np.asarray(star.t, dtype=np.float64)[np.asarray(star.valid, dtype=bool)]
    if len(t) < 2:
        return DEFAULT_TO_S
    return max(1, round(float(np.median(np.diff(np.sort(t)))) / tq_s)) * tq_s


def _native_kwargs(
    cfg: SinsConfig, tq_s: float, to_s: float, noise: SensorNoise, cal: Calibration, q0: np.ndarray | None
) -> dict[str, Any]:
    return {
        "tq_s": tq_s,
        "to_s": to_s,
        "tp_s": to_s if cfg.tp_s is None else cfg.tp_s,
        "sg_window": int(cfg.sg_window) if cfg.sg_window is not None else default_sg_window(tq_s),
        "sg_order": int(cfg.sg_order),
        "sg_in_integration": bool(cfg.sg_in_integration),
        "dp5_substeps": int(cfg.dp5_substeps),
        "arw_rad_rt_s": noise.arw_rad_rt_s,
        "rrw_rad_s_rt_s": noise.rrw_rad_s_rt_s,
        "star_noise_rad": noise.star_noise_rad,
        "gains": cfg.gains,
        "g1": cfg.g1,
        "g2_per_s": cfg.g2_per_s,
        "rate_threshold_rad_s": math.radians(cfg.rate_threshold_deg_s),
        "gap_reset_s": cfg.gap_reset_s,
        "forecast_window_s": cfg.forecast_window_s,
        "forecast_z": cfg.forecast_z,
        "gate_sigma": cfg.gate_sigma,
        "initial_bias_rad_s": [float(x) * ARCSEC for x in cfg.initial_bias_arcsec_s],
        "initial_bias_sigma_rad_s": cfg.initial_bias_sigma_arcsec_s * ARCSEC,
        "initial_attitude_sigma_rad": cfg.initial_attitude_sigma_arcsec * ARCSEC,
        "initial_quaternion": None if q0 is None else [float(x) for x in q0],
        "scale_error": float(cal.scale_error),
        "misalignment_rad": [float(x) for x in cal.misalignment_rad],
        "mode": cfg.mode,
        "quat_norm_tol": cfg.quat_norm_tol,
        "covariance": cfg.covariance,
        "gap_update_chi2": cfg.gap_update_chi2,
    }


def run_sins_with_counters(
    gyro: GyroData,
    star: StarData | None = None,
    config: SinsConfig | None = None,
    *,
    noise: SensorNoise | None = None,
    calibration: Calibration | None = None,
    initial_quaternion: ArrayLike | None = None,
) -> tuple[EstimateData, dict[str, int]]:
    """As :func:`run_sins`, also returning the estimator's event counters (bad samples, resets, …)."""
    gyro, star, q0 = checked_inputs(gyro, star, initial_quaternion)
    cfg = config or SinsConfig()
    noise = noise or SensorNoise.paper_default()
    cal = calibration or Calibration()
    if star is None and q0 is None:
        raise ValueError("run_sins without star data is pure inertial propagation: give initial_quaternion")
    t = np.ascontiguousarray(gyro.t, dtype=np.float64)
    d = np.ascontiguousarray(gyro.dtheta, dtype=np.float64)
    tq = cfg.tq_s if cfg.tq_s is not None else gyro.tq_s
    to = cfg.to_s if cfg.to_s is not None else infer_to_s(star, tq)
    if star is None:
        st, sq, sv = np.zeros(0), np.zeros((0, 4)), np.zeros(0)
    else:
        st = np.ascontiguousarray(star.t, dtype=np.float64)
        sq = np.ascontiguousarray(star.q, dtype=np.float64)
        sv = np.ascontiguousarray(star.valid, dtype=np.float64)
        order = np.argsort(st, kind="stable")
        st, sq, sv = st[order], sq[order], sv[order]
    te, qe, we, be, _corrected, sig, counters = _native.sins_run(
        t, d, st, sq, sv, **_native_kwargs(cfg, tq, to, noise, cal, q0)
    )
    if len(te) == 0:
        n_valid = int(np.count_nonzero(sv))
        raise ValueError(
            f"SINS produced no estimate: no valid AS sample ({n_valid} valid of {len(st)}) fell on the To grid "
            f"t = t_gyro[0] − Tq + k·{to} s (within Tq/4), and no initial_quaternion was given"
        )
    est = EstimateData(t=te, q=qe, omega=we, bias=be, method="sins", sigma=np.repeat(sig[:, :1], 3, axis=1))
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
