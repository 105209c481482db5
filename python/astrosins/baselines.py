"""Baselines on the same telemetry: the MEKF with gyro-bias states (Lefferts, Markley & Shuster 1982),
the RTS smoother over it and Farrenkopf's analytic steady-state accuracy (docs/baselines.md). The
side-by-side runs of every estimator are in :mod:`astrosins.compare`.

Conventions (DESIGN.md §2): quaternions scalar first, Hamilton product, B relative to I; the bias
b̂ [rad/s, body axes] is the estimate of b^g of eq. (1) with its sign, ω ≈ S^Δᵀ ω^g_m/(1 − m) + b̂.
The numerics are in the Rust core (``correct/mekf.rs``, ``bound.rs``) and ``astrosins-calib``
(``smoother.rs``); this module converts units, builds the per-sample AS noise and dispatches.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from astrosins import _native, rates, sins
from astrosins.telemetry import (
    F64,
    Calibration,
    EstimateData,
    GyroData,
    SensorNoise,
    StarData,
    TelemetryMeta,
)
from astrosins.units import ARCSEC_PER_RAD, DEG_PER_RAD, RAD_PER_ARCSEC, RAD_PER_DEG, from_si
from astrosins.validate import checked_inputs

#: Chi-square(3) 99.9 % quantile, the default NIS gate (scipy.stats.chi2.ppf(0.999, 3)).
CHI2_3DOF_999: float = float(_native.CHI2_3DOF_999)
#: ``MekfConfig::paper_default()`` of the Rust core (SI units, Rust field names): the one source of
#: the defaults of :class:`MekfConfig`, hence of the TOML ``[mekf]`` table (tests/ut_defaults.py).
CORE_DEFAULTS: dict[str, Any] = dict(_native.mekf_defaults())
#: A head's default noise: the combined AS noise of the paper's scenario, on every axis.
DEFAULT_HEAD_NOISE_ARCSEC = from_si(SensorNoise.paper_default().star_noise_rad, ARCSEC_PER_RAD)


_OUTCOMES = {
    0: "unused",
    1: "accepted",
    2: "gated",
    3: "initialized",
    4: "restarted",
    5: "bad_quaternion",
    6: "bad_noise",
    7: "rate_gated",
    8: "reacquiring",
}


@dataclass(frozen=True)
class HeadNoise:
    """One star-tracker head: mounting quaternion of the head frame H relative to B (scalar first,
    v_B = Λ_h ∘ v_H ∘ Λ̃_h) and 1σ noise about the head axes [arcsec] (z = boresight, larger)."""

    q_bh: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    noise_arcsec: tuple[float, float, float] = (DEFAULT_HEAD_NOISE_ARCSEC,) * 3


@dataclass(frozen=True)
class MekfConfig:
    """MEKF tuning beyond the sensor noise (which comes from :class:`SensorNoise`, the ``[sensors]``
    table; default :meth:`SensorNoise.paper_default`).

    ``gate_chi2``: NIS threshold (chi-square(3) quantile; 16.27 = 99.9 %; ``inf`` disables);
    ``max_consecutive_rejections``: after that many gated AS samples in a row the attitude restarts
    from the next one (0 disables); ``heads``: per-head noise by the star stream's ``head`` index
    (rows with another index, or −1 = the combined AS, use the isotropic ``star_noise_rad``).

    ``max_update_rate_deg_s`` [°/s]: rate gate — an AS sample is not used (outcome ``"rate_gated"``)
    while the filter's own rate estimate |ω̂| (calibrated gyro + b̂) exceeds it, as the SINS corrects
    only on routes; ``None`` (default) = the standard MEKF, every valid sample used. The estimator
    ``"mekf-gated"`` sets it to the SINS threshold (:attr:`astrosins.sins.SinsConfig.rate_threshold_deg_s`).
    ``star_rate_noise_gain_per_deg_s`` [1/(°/s)]: AS noise modelled as σ(ω) = σ·(1 + k·|ω̂|[°/s]), the
    simulator's head model (0 = off). ``star_time_sigma_s`` [s]: 1σ jitter of the AS time tags, adding
    (σ_t ω̂)(σ_t ω̂)ᵀ to every AS noise covariance (0 = the ``[sensors]`` value, learned by
    ``astrosins characterize``). ``max_angular_accel_deg_s2`` and ``gyro_rate_limit_deg_s``: the
    increment screen's spike bound and the gyro's rate limit (``inf``: unknown, flat tops still
    detected), as the SINS (docs/faults.md)."""

    gate_chi2: float = CORE_DEFAULTS["gate_chi2"]
    initial_attitude_sigma_arcsec: float = from_si(CORE_DEFAULTS["initial_attitude_sigma_rad"], ARCSEC_PER_RAD)
    initial_bias_sigma_arcsec_s: float = from_si(CORE_DEFAULTS["initial_bias_sigma_rad_s"], ARCSEC_PER_RAD)
    initial_bias_arcsec_s: tuple[float, float, float] = tuple(  # type: ignore[assignment]
        from_si(x, ARCSEC_PER_RAD) for x in CORE_DEFAULTS["initial_bias_rad_s"]
    )
    coning_correction: bool = CORE_DEFAULTS["coning_correction"]
    integration: str = CORE_DEFAULTS["integration"]
    max_consecutive_rejections: int = CORE_DEFAULTS["max_consecutive_rejections"]
    output_period_s: float | None = None
    heads: dict[int, HeadNoise] = field(default_factory=dict)
    max_update_rate_deg_s: float | None = (
        None
        if math.isinf(CORE_DEFAULTS["max_update_rate_rad_s"])
        else from_si(CORE_DEFAULTS["max_update_rate_rad_s"], DEG_PER_RAD)
    )
    star_rate_noise_gain_per_deg_s: float = CORE_DEFAULTS["star_rate_noise_gain_per_deg_s"]
    star_time_sigma_s: float = CORE_DEFAULTS["star_time_sigma_s"]
    max_angular_accel_deg_s2: float = from_si(CORE_DEFAULTS["max_angular_accel_rad_s2"], DEG_PER_RAD)
    gyro_rate_limit_deg_s: float = from_si(CORE_DEFAULTS["gyro_rate_limit_rad_s"], DEG_PER_RAD)

    @staticmethod
    def from_toml(table: dict[str, Any] | None, where: str = "[mekf]") -> MekfConfig:
        """From a TOML ``[mekf]`` table (keys = the field names; ``[mekf.heads.N]`` tables with
        ``q_bh`` and ``noise_arcsec``). An unknown key or a wrong type is an error naming it."""
        table = dict(table or {})
        names = {f.name for f in fields(MekfConfig)}
        unknown = sorted(set(table) - names)
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {', '.join(unknown)} (known: {', '.join(sorted(names))})")
        kw: dict[str, Any] = {}
        for key, value in table.items():
            if key == "heads":
                kw[key] = _heads_from_toml(value, where)
            elif key == "coning_correction":
                if not isinstance(value, bool):
                    raise ValueError(f"{where}: {key} = {value!r} must be true or false")
                kw[key] = value
            elif key == "initial_bias_arcsec_s":
                kw[key] = _floats(where, key, value, 3)
            elif key == "max_consecutive_rejections":
                if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                    raise ValueError(f"{where}: {key} = {value!r} must be an integer ≥ 0")
                kw[key] = value
            elif key in ("star_rate_noise_gain_per_deg_s", "star_time_sigma_s", "max_angular_accel_deg_s2"):
                kw[key] = _number(where, key, value)
            else:
                kw[key] = _number(where, key, value, positive=True)
        cfg = MekfConfig(**kw)
        cfg.validate(where)
        return cfg

    def validate(self, where: str = "MekfConfig") -> None:
        if not self.gate_chi2 > 0:
            raise ValueError(f"{where}: gate_chi2 = {self.gate_chi2!r} must be > 0")
        for key in ("initial_attitude_sigma_arcsec", "initial_bias_sigma_arcsec_s"):
            v = getattr(self, key)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{where}: {key} = {v!r} must be finite and > 0")
        g = self.max_update_rate_deg_s
        if g is not None and (isinstance(g, bool) or not isinstance(g, int | float) or not g > 0):
            raise ValueError(f"{where}: max_update_rate_deg_s = {g!r} must be > 0 [°/s] (None: no rate gate)")
        for key in ("star_rate_noise_gain_per_deg_s", "star_time_sigma_s"):
            k = getattr(self, key)
            if not (math.isfinite(k) and k >= 0):
                raise ValueError(f"{where}: {key} = {k!r} must be finite and ≥ 0")
        if math.isnan(self.max_angular_accel_deg_s2):
            raise ValueError(f"{where}: max_angular_accel_deg_s2 is NaN (≤ 0 disables the spike screen)")
        if not self.gyro_rate_limit_deg_s > 0:
            raise ValueError(
                f"{where}: gyro_rate_limit_deg_s = {self.gyro_rate_limit_deg_s!r} must be > 0 (inf: unknown)"
            )
        if self.output_period_s is not None and not (math.isfinite(self.output_period_s) and self.output_period_s > 0):
            raise ValueError(f"{where}: output_period_s = {self.output_period_s!r} must be > 0")


def _number(where: str, key: str, value: Any, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or math.isnan(value):
        raise ValueError(f"{where}: {key} = {value!r} must be a number")
    if positive and not value > 0:
        raise ValueError(f"{where}: {key} = {value!r} must be > 0")
    return float(value)


def _floats(where: str, key: str, value: Any, n: int) -> tuple[float, ...]:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise ValueError(f"{where}: {key} = {value!r} must be a list of {n} numbers")
    return tuple(_number(where, f"{key}[{i}]", v) for i, v in enumerate(value))


def _heads_from_toml(value: Any, where: str) -> dict[int, HeadNoise]:
    if not isinstance(value, dict):
        raise ValueError(f"{where}: heads must be a table of [mekf.heads.N] tables")
    out: dict[int, HeadNoise] = {}
    for name, t in value.items():
        w = f"{where}.heads.{name}"
        try:
            idx = int(name)
        except ValueError:
            raise ValueError(f"{w}: the head index must be an integer") from None
        if not isinstance(t, dict):
            raise ValueError(f"{w}: must be a table with q_bh and noise_arcsec")
        unknown = sorted(set(t) - {"q_bh", "noise_arcsec"})
        if unknown:
            raise ValueError(f"{w}: unknown key(s) {', '.join(unknown)} (known: noise_arcsec, q_bh)")
        q = _floats(w, "q_bh", t.get("q_bh", [1.0, 0.0, 0.0, 0.0]), 4)
        if abs(math.sqrt(sum(x * x for x in q)) - 1.0) > 1e-6:
            raise ValueError(f"{w}: q_bh = {list(q)} is not a unit quaternion")
        s = _floats(w, "noise_arcsec", t.get("noise_arcsec", [DEFAULT_HEAD_NOISE_ARCSEC] * 3), 3)
        if not all(x > 0 for x in s):
            raise ValueError(f"{w}: noise_arcsec = {list(s)} must be > 0")
        out[idx] = HeadNoise(q, s)  # type: ignore[arg-type]
    return out


def heads_from_meta(meta: TelemetryMeta) -> dict[int, HeadNoise]:
    """Per-head noise of a simulated pass (``tel.meta.heads``: mounting quaternion, cross- and
    about-boresight 1σ), keyed by the head index of ``tel.star_heads``."""
    out: dict[int, HeadNoise] = {}
    for i, h in enumerate(meta.heads):
        cross = h.cross_boresight_noise_rad * ARCSEC_PER_RAD
        about = h.about_boresight_noise_rad * ARCSEC_PER_RAD
        out[i] = HeadNoise(h.mount_quaternion, (cross, cross, about))
    return out


def merge_heads(heads: Sequence[StarData]) -> StarData:
    """One star stream from several heads' streams (rows in time order, each keeping its ``head``
    index): the MEKF then updates with every head sample in turn, each with its own R_body
    (sequential updates with independent noise equal one batch update)."""
    if not heads:
        raise ValueError("merge_heads: no head stream given")
    t = np.concatenate([h.t for h in heads])
    order = np.argsort(t, kind="stable")
    return StarData(
        t[order],
        np.concatenate([h.q for h in heads])[order],
        np.concatenate([h.valid for h in heads])[order],
        np.concatenate([h.head for h in heads])[order],
    )


@dataclass(frozen=True)
class MekfResult:
    """A whole run with its diagnostics: ``estimate`` (with ``sigma`` and ``quality``), per-star
    ``nis`` and ``outcome`` (``"accepted"``, ``"gated"``, ``"initialized"``, ``"restarted"``,
    ``"reacquiring"``, ``"unused"``, …), ``cov`` (N, 6, 6) error-state covariance of (δθ, δb) at the
    estimate rows, ``sigma_bias`` [rad/s], ``counters`` (AS outcomes and the increment screen's
    ``gyro_spikes``, ``gyro_saturated``, ``bad_increments``) and ``core_s`` (seconds in the native run)."""

    estimate: EstimateData
    nis: F64
    outcome: np.ndarray
    cov: F64
    sigma_bias: F64
    core_s: float
    counters: dict[str, int] = field(default_factory=dict)


def star_noise_body(star: StarData, star_noise_rad: float, heads: dict[int, HeadNoise]) -> F64:
    """(M, 3, 3) body-axes AS noise per star row: the head's ``C_h diag(σ²) C_hᵀ`` for rows of a
    configured head, the isotropic ``σ_st² I`` otherwise (:meth:`SensorNoise.star_noise_rows`)."""
    table = tuple((i, tuple(h.q_bh), tuple(h.noise_arcsec)) for i, h in heads.items())
    return SensorNoise(0.0, 0.0, star_noise_rad, table).star_noise_rows(star)  # type: ignore[arg-type]


def star_noise_for(star: StarData, config: MekfConfig, noise: SensorNoise) -> F64:
    """(M, 3, 3) body-axes AS noise of the MEKF's star rows: the same noise model as the SINS — the
    heads' own noise from the sensor noise unless the MEKF's configuration names its heads
    (explicit ``[mekf]`` keys win, :func:`astrosins.estimate.run`)."""
    if config.heads:
        return star_noise_body(star, noise.star_noise_rad, config.heads)
    return noise.star_noise_rows(star)


def default_output_period_s(gyro: GyroData, star: StarData | None) -> float:
    """The output period Tp when none is configured: the SINS's (``SinsConfig().tp_s``, which
    defaults to To, the AS period inferred from the star stream), so every estimator writes its rows
    on the same multiples of Tp (DESIGN.md §3)."""
    tp = sins.SinsConfig().tp_s
    tq = float(gyro.tq_s)
    return float(tp) if tp is not None else float(sins.default_tp_s(sins.infer_to_s(star, tq), tq))


def mekf_stream(
    config: MekfConfig,
    noise: SensorNoise,
    calibration: Calibration,
    tq_s: float,
    tp_s: float | None,
    initial_quaternion: F64 | None = None,
    *,
    smooth: bool = False,
    with_cov: bool = False,
) -> _native.MekfStream:
    """The native MEKF (``smooth``: RTS smoother) stream for this configuration: rows on
    ``t_gyro[0] − Tq + k·Tp`` (``tp_s`` None: every gyro sample), the covariance with ``with_cov``."""
    q0 = None if initial_quaternion is None else [float(x) for x in np.asarray(initial_quaternion).ravel()]
    return _native.mekf_stream(
        tq_s=tq_s,
        arw_rad_rt_s=noise.arw_rad_rt_s,
        rrw_rad_s_rt_s=noise.rrw_rad_s_rt_s,
        star_noise_rad=noise.star_noise_rad,
        gate_chi2=config.gate_chi2,
        initial_attitude_sigma_rad=config.initial_attitude_sigma_arcsec * RAD_PER_ARCSEC,
        initial_bias_sigma_rad_s=config.initial_bias_sigma_arcsec_s * RAD_PER_ARCSEC,
        initial_bias_rad_s=[x * RAD_PER_ARCSEC for x in config.initial_bias_arcsec_s],
        scale_error=calibration.scale_error,
        misalignment_rad=list(calibration.misalignment_rad),
        coning_correction=config.coning_correction,
        integration=config.integration,
        max_consecutive_rejections=config.max_consecutive_rejections,
        max_update_rate_rad_s=(
            math.inf if config.max_update_rate_deg_s is None else config.max_update_rate_deg_s * RAD_PER_DEG
        ),
        star_rate_noise_gain_per_deg_s=config.star_rate_noise_gain_per_deg_s or noise.star_rate_noise_gain_per_deg_s,
        star_time_sigma_s=config.star_time_sigma_s or noise.star_time_sigma_s,
        max_angular_accel_rad_s2=config.max_angular_accel_deg_s2 * RAD_PER_DEG,
        gyro_rate_limit_rad_s=config.gyro_rate_limit_deg_s * RAD_PER_DEG,
        q0=q0,
        tp_s=tp_s,
        smooth=smooth,
        with_cov=with_cov,
    )


def run_mekf_detailed(
    gyro: GyroData,
    star: StarData,
    config: MekfConfig | None = None,
    *,
    noise: SensorNoise | None = None,
    calibration: Calibration | None = None,
    output_period_s: float | None = None,
    initial_quaternion: F64 | None = None,
    smooth: bool = False,
) -> MekfResult:
    """:func:`run_mekf` / :func:`run_smoother` with every diagnostic (NIS per star sample, covariance)."""
    gyro, star, initial_quaternion = checked_inputs(gyro, star, initial_quaternion)
    config = config or MekfConfig()
    config.validate()
    noise = noise or SensorNoise.paper_default()
    star = star.shifted(float(noise.star_time_offset_s))  # a constant tag offset (SensorNoise)
    cal = calibration or Calibration()
    if len(gyro) < 2:
        raise ValueError("the MEKF needs at least two gyro samples (Tq is their spacing)")
    tq = gyro.tq_s
    dtheta = np.ascontiguousarray(gyro.dtheta, dtype=np.float64)
    if dtheta.ndim != 2 or dtheta.shape[1] != 3:
        raise ValueError(f"gyro dtheta: expected shape (N, 3), got {dtheta.shape}")
    r = star_noise_for(star, config, noise)
    period = output_period_s if output_period_s is not None else config.output_period_s
    tp = period if period is not None else default_output_period_s(gyro, star)
    stream = mekf_stream(config, noise, cal, tq, tp, initial_quaternion, smooth=smooth, with_cov=True)
    star_arrays = (star.t, star.q, np.ascontiguousarray(star.valid, dtype=bool), r)
    head = stream.push(gyro.t, dtheta, *star_arrays)
    tail = stream.finish()
    rows = stream.pop_smoothed(max(len(gyro), 1)) if smooth else head
    name = "smoother" if smooth else "mekf"
    est = EstimateData(
        rows["t"],
        rows["q"],
        rows["omega"],
        rows["bias"],
        method=name if config.max_update_rate_deg_s is None else f"{name}-gated",
        sigma=rows["sigma"],
        quality=np.asarray(rows["quality"], dtype=bool),
    )
    # Rows' ω̂: the shared rate filter (astrosins.rates), causal for the filter, centred for the
    # smoother — not the core's interval mean extrapolated half a step (noisier than the raw gyro).
    est = rates.with_node_rate(est, gyro, cal, causal=not smooth)
    nis, codes = (np.concatenate([head[k], tail[k]]) for k in ("nis", "outcome"))
    outcome = np.array([_OUTCOMES.get(int(c), "unused") for c in codes], dtype=object)
    counters = {str(k): int(v) for k, v in dict(stream.counters()).items()}
    return MekfResult(est, nis, outcome, rows["cov"], rows["sigma_bias"], float(stream.core_s), counters)


def run_mekf(
    gyro: GyroData,
    star: StarData,
    config: MekfConfig | None = None,
    *,
    noise: SensorNoise | None = None,
    calibration: Calibration | None = None,
    output_period_s: float | None = None,
    initial_quaternion: F64 | None = None,
) -> EstimateData:
    """The MEKF over a whole pass: estimates (method ``"mekf"``, with per-axis attitude 1σ in
    ``sigma``) on ``t_gyro[0] − Tq + k·Tp`` (made in Rust, any epoch) from the first valid AS sample
    on: Tp =
    ``output_period_s``, else ``config.output_period_s``, else :func:`default_output_period_s` (the
    SINS's Tp, To by default). ``noise`` defaults to :meth:`SensorNoise.paper_default`;
    ``calibration`` (m, Δ) is applied to every increment."""
    return run_mekf_detailed(
        gyro,
        star,
        config,
        noise=noise,
        calibration=calibration,
        output_period_s=output_period_s,
        initial_quaternion=initial_quaternion,
    ).estimate


def run_smoother(
    gyro: GyroData,
    star: StarData,
    config: MekfConfig | None = None,
    *,
    noise: SensorNoise | None = None,
    calibration: Calibration | None = None,
    output_period_s: float | None = None,
    initial_quaternion: F64 | None = None,
) -> EstimateData:
    """Forward MEKF and backward RTS pass (method ``"smoother"``): the best reconstruction of a whole
    pass, with the smoothed per-axis attitude 1σ in ``sigma``."""
    return run_mekf_detailed(
        gyro,
        star,
        config,
        noise=noise,
        calibration=calibration,
        output_period_s=output_period_s,
        initial_quaternion=initial_quaternion,
        smooth=True,
    ).estimate


def farrenkopf(sigma_n_rad: float, sigma_v_rad_rt_s: float, sigma_u_rad_s_rt_s: float, dt_s: float) -> dict[str, Any]:
    """Farrenkopf's steady-state per-axis accuracy (closed form, ``bound.rs``): ``attitude_post_rad``,
    ``attitude_pre_rad``, ``attitude_mean_rad`` (RMS over an interval), ``bias_post_rad_s``,
    ``bias_pre_rad_s``, ``cov_post``, ``cov_pre``."""
    return dict(_native.farrenkopf(sigma_n_rad, sigma_v_rad_rt_s, sigma_u_rad_s_rt_s, dt_s))


def riccati_steady_state(
    sigma_n_rad: float,
    sigma_v_rad_rt_s: float,
    sigma_u_rad_s_rt_s: float,
    dt_s: float,
    rel_tol: float = 1e-14,
    max_iter: int = 5_000_000,
) -> dict[str, Any]:
    """The same figures by iterating the discrete Riccati equation (independent check)."""
    return dict(
        _native.riccati_steady_state(sigma_n_rad, sigma_v_rad_rt_s, sigma_u_rad_s_rt_s, dt_s, rel_tol, max_iter)
    )


def bound_for(noise: SensorNoise, to_s: float) -> dict[str, Any]:
    """:func:`farrenkopf` for a :class:`SensorNoise` and the AS period To."""
    return farrenkopf(noise.star_noise_rad, noise.arw_rad_rt_s, noise.rrw_rad_s_rt_s, to_s)


def route_bound_arcsec(noise: SensorNoise, to_s: float, tp_s: float | None = None) -> float:
    """The steady-state optimum the route attitude errors compare with: RMS of the error-vector norm
    (√3 × the per-axis σ). Estimate rows at the AS instants (Tp = To, the default) see the
    post-update σ; rows in between (Tp < To) the interval RMS."""
    f = bound_for(noise, to_s)
    at_updates = tp_s is None or abs(tp_s - to_s) < 1e-9
    return math.sqrt(3.0) * f["attitude_post_rad" if at_updates else "attitude_mean_rad"] * ARCSEC_PER_RAD
