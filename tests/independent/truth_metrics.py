"""Errors of an estimate against Basilisk's truth, computed without astrosins's own attitude code
(scipy's ``Rotation``, scalar last, active: ``Rotation.from_quat([x, y, z, w]).as_matrix()`` is C(Λ)),
and the steady-state optimum the route errors compare with (the per-axis discrete Riccati equation,
iterated here in numpy, not the project's closed form).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from astrosins.telemetry import EstimateData, Segment, Telemetry

ARCSEC_PER_RAD = 180.0 / math.pi * 3600.0
#: An estimate row and a truth row are the same instant when their tags differ by less than this [s]:
#: both are k·Tq of one clock; 1e-5 s covers float rounding at a Unix-time epoch (ulp(1e9 s) ≈ 1.2e-7 s)
#: and is far below Tq ≥ 5 ms, so a row off by a step never matches.
TIME_MATCH_TOL_S = 1e-5
#: Relative bias tolerance for the settling time (DESIGN.md: "bias within 5 %").
BIAS_REL_TOL = 0.05


def _rot(q: np.ndarray) -> Rotation:
    return Rotation.from_quat(np.roll(np.asarray(q, dtype=np.float64), -1, axis=1))


def attitude_error_arcsec(q_true: np.ndarray, q_est: np.ndarray) -> np.ndarray:
    """(N, 3) rotation vector of Λ̃_true ∘ Λ̂ (body axes, DESIGN.md §2) [arcsec]."""
    return (_rot(q_true).inv() * _rot(q_est)).as_rotvec() * ARCSEC_PER_RAD


def match(t_a: np.ndarray, t_b: np.ndarray, tol_s: float = TIME_MATCH_TOL_S) -> tuple[np.ndarray, np.ndarray]:
    """Indices (ia, ib) of the rows of ``t_a`` that have a row of ``t_b`` within ``tol_s``."""
    if len(t_a) == 0 or len(t_b) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    idx = np.clip(np.searchsorted(t_b, t_a), 1, max(len(t_b) - 1, 1))
    near = np.where(np.abs(t_b[idx - 1] - t_a) <= np.abs(t_b[idx] - t_a), idx - 1, idx)
    ok = np.abs(t_b[near] - t_a) <= tol_s
    return np.nonzero(ok)[0], near[ok]


def segment_mask(t: np.ndarray, segments: list[Segment], kind: str) -> np.ndarray:
    mask = np.zeros(len(t), dtype=bool)
    for s in segments:
        if s.kind == kind:
            mask |= (t >= s.t0) & (t < s.t1)
    return mask


@dataclass(frozen=True)
class Figures:
    """Headline figures of one run: RMS of the error norm and per axis [arcsec], the bias settling
    time [s from the pass start] (inf: never within 5 % to the end) and the number of rows compared."""

    route_rms_arcsec: float
    maneuver_rms_arcsec: float
    route_rms_axis_arcsec: tuple[float, float, float]
    bias_settle_s: float
    rows: int


def figures(est: EstimateData, tel: Telemetry, route_from_s: float = 0.0) -> Figures:
    """Errors of ``est`` against ``tel.truth`` at shared instants; routes after ``route_from_s``
    (seconds from the pass start) only."""
    assert tel.truth is not None
    ie, it = match(np.asarray(est.t), tel.truth.t)
    if len(ie) == 0:
        return Figures(math.nan, math.nan, (math.nan,) * 3, math.inf, 0)  # type: ignore[arg-type]
    t = tel.truth.t[it]
    err = attitude_error_arcsec(tel.truth.q[it], np.asarray(est.q)[ie])
    t_start = float(tel.meta["clock_offset_s"])
    route = segment_mask(t, tel.segments, "route") & (t >= t_start + route_from_s)
    man = segment_mask(t, tel.segments, "maneuver")

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.sum(x * x, axis=1)))) if len(x) else math.nan

    axis = tuple(float(v) for v in np.sqrt(np.mean(err[route] ** 2, axis=0))) if route.any() else (math.nan,) * 3
    return Figures(rms(err[route]), rms(err[man]), axis, bias_settle_s(est, tel), len(ie))  # type: ignore[arg-type]


def bias_settle_s(est: EstimateData, tel: Telemetry) -> float:
    """First time (from the pass start) after which |b̂ − b^g| ≤ 5 % of |b^g(0)| at every later row."""
    ig, _ = match(np.asarray(est.t), tel.gyro.t)
    if len(ig) == 0:
        return math.inf
    _, jg = match(np.asarray(est.t)[ig], tel.gyro.t)
    b_true = np.asarray(tel.meta["bias_truth_rad_s"])[jg]
    scale = float(np.linalg.norm(tel.meta["bias_rad_s"]))
    bad = np.linalg.norm(np.asarray(est.bias)[ig] - b_true, axis=1) > BIAS_REL_TOL * scale
    t = np.asarray(est.t)[ig] - float(tel.meta["clock_offset_s"])
    if not bad.any():
        return float(t[0])
    last = int(np.nonzero(bad)[0][-1])
    return float(t[last + 1]) if last + 1 < len(t) else math.inf


def riccati_post_update(
    sigma_n_rad: float, sigma_v_rad_rt_s: float, sigma_u_rad_s_rt_s: float, dt_s: float
) -> tuple[float, float]:
    """Steady-state post-update 1σ (attitude [rad], bias [rad/s]) per axis of the attitude/bias
    Kalman filter with a measurement every ``dt_s`` (Farrenkopf's model: x = (θ, b), θ̇ = −b + ARW,
    ḃ = RRW; Q = [[σ_v²Δt + σ_u²Δt³/3, −σ_u²Δt²/2], [−σ_u²Δt²/2, σ_u²Δt]]), by iterating the
    discrete algebraic Riccati equation with scipy (the filter's DARE is the control DARE of (Fᵀ, Hᵀ))."""
    from scipy.linalg import solve_discrete_are

    f = np.array([[1.0, -dt_s], [0.0, 1.0]])
    su2 = sigma_u_rad_s_rt_s**2
    q = np.array(
        [[sigma_v_rad_rt_s**2 * dt_s + su2 * dt_s**3 / 3.0, -su2 * dt_s**2 / 2.0], [-su2 * dt_s**2 / 2.0, su2 * dt_s]]
    )
    h = np.array([[1.0, 0.0]])
    r = np.array([[sigma_n_rad**2]])
    p_pre = solve_discrete_are(f.T, h.T, q, r)
    p = p_pre - p_pre @ h.T @ np.linalg.inv(h @ p_pre @ h.T + r) @ h @ p_pre
    return math.sqrt(p[0, 0]), math.sqrt(p[1, 1])


def approx_bound_rad(sigma_n_rad: float, sigma_v_rad_rt_s: float, dt_s: float) -> float:
    """DESIGN.md §7's approximation of the post-update attitude σ per axis: √(σ_v σ_st √To)."""
    return math.sqrt(sigma_v_rad_rt_s * sigma_n_rad * math.sqrt(dt_s))


def end_of_pass_bias_sigma_rad(
    updates: int,
    dt_s: float,
    sigma_n_rad: float,
    sigma_v_rad_rt_s: float,
    sigma_u_rad_s_rt_s: float,
    p0_attitude_rad: float,
    p0_bias_rad_s: float,
) -> float:
    """Per-axis bias 1σ [rad/s] of the optimal filter after ``updates`` star samples every ``dt_s``
    (the model of :func:`riccati_post_update`, from the initial 1σ ``p0_*``): how far the bias can
    have converged by the end of a pass, which the steady state does not say when σ_u is small."""
    f = np.array([[1.0, -dt_s], [0.0, 1.0]])
    su2 = sigma_u_rad_s_rt_s**2
    q = np.array(
        [[sigma_v_rad_rt_s**2 * dt_s + su2 * dt_s**3 / 3.0, -su2 * dt_s**2 / 2.0], [-su2 * dt_s**2 / 2.0, su2 * dt_s]]
    )
    p = np.diag([p0_attitude_rad**2, p0_bias_rad_s**2])
    for k in range(updates):
        if k > 0:
            p = f @ p @ f.T + q
        gain = p[:, 0] / (p[0, 0] + sigma_n_rad**2)
        p = p - np.outer(gain, p[0, :])
    return math.sqrt(p[1, 1])


def pass_sigma_rad(
    updates: np.ndarray,
    dt_s: float,
    sigma_n_rad: float,
    sigma_v_rad_rt_s: float,
    sigma_u_rad_s_rt_s: float,
    p0_attitude_rad: float,
    p0_bias_rad_s: float,
    smooth: bool = False,
) -> np.ndarray:
    """Per-axis 1σ attitude [rad] of the optimal filter (or RTS smoother) of the same per-axis model as
    :func:`riccati_post_update` on one pass: rows every ``dt_s``, a measurement at the rows where
    ``updates`` is true (post-update σ there), from the initial 1σ ``p0_*`` — the optimum for this
    pass's schedule, transient and outages included (Rauch, Tung & Striebel 1965 for the smoother)."""
    f = np.array([[1.0, -dt_s], [0.0, 1.0]])
    su2 = sigma_u_rad_s_rt_s**2
    q = np.array(
        [[sigma_v_rad_rt_s**2 * dt_s + su2 * dt_s**3 / 3.0, -su2 * dt_s**2 / 2.0], [-su2 * dt_s**2 / 2.0, su2 * dt_s]]
    )
    n = len(updates)
    p_pred = np.zeros((n, 2, 2))
    p_post = np.zeros((n, 2, 2))
    p = np.diag([p0_attitude_rad**2, p0_bias_rad_s**2])
    for k in range(n):
        if k > 0:
            p = f @ p @ f.T + q
        p_pred[k] = p
        if updates[k]:
            gain = p[:, 0] / (p[0, 0] + sigma_n_rad**2)
            p = p - np.outer(gain, p[0, :])
        p_post[k] = p
    if not smooth:
        return np.sqrt(p_post[:, 0, 0])
    ps = p_post[-1]
    out = np.zeros(n)
    out[-1] = ps[0, 0]
    for k in range(n - 2, -1, -1):
        c = p_post[k] @ f.T @ np.linalg.inv(p_pred[k + 1])
        ps = p_post[k] + c @ (ps - p_pred[k + 1]) @ c.T
        out[k] = ps[0, 0]
    return np.sqrt(out)


@dataclass(frozen=True)
class RouteErrors:
    """Per-axis attitude errors [arcsec] on the route rows of one run and the optimum's 1σ there."""

    err_arcsec: np.ndarray  # (N, 3)
    sigma_arcsec: np.ndarray  # (N,)


def route_errors(
    est: EstimateData,
    tel: Telemetry,
    *,
    gated: bool,
    smooth: bool = False,
    route_from_s: float = 60.0,
    p0_attitude_arcsec: float = 3600.0,
    p0_bias_arcsec_s: float = 10.0,
) -> RouteErrors:
    """The errors of ``est`` on route rows after ``route_from_s`` and :func:`pass_sigma_rad` on the same
    rows: star updates at every row (``gated`` False) or only where the true |ω| ≤ 0.5 °/s (the SINS
    and the gated MEKF). The noise is the pass's (``tel.meta``), the initial σ the MEKF's defaults."""
    assert tel.truth is not None
    ie, it = match(np.asarray(est.t), tel.truth.t)
    t = tel.truth.t[it]
    err = attitude_error_arcsec(tel.truth.q[it], np.asarray(est.q)[ie])
    if gated:
        updates = np.linalg.norm(tel.truth.omega[it], axis=1) <= 0.5 * math.pi / 180.0
    else:
        updates = np.ones(len(t), dtype=bool)
    m = tel.meta
    dt = float(np.median(np.diff(t)))
    sigma = pass_sigma_rad(
        updates,
        dt,
        float(m["star_noise_rad"]) / math.sqrt(max(len(m["heads"]), 1)),
        float(m["gyro_noise_rad"]) / math.sqrt(float(m["tq_s"])),
        float(m["rrw_rad_s_rt_s"]),
        p0_attitude_arcsec / ARCSEC_PER_RAD,
        p0_bias_arcsec_s / ARCSEC_PER_RAD,
        smooth=smooth,
    )
    route = segment_mask(t, tel.segments, "route") & (t >= float(m["clock_offset_s"]) + route_from_s)
    return RouteErrors(err[route], sigma[route] * ARCSEC_PER_RAD)


def pooled_ratio(runs: list[RouteErrors]) -> np.ndarray:
    """Per axis: √(Σ e² / Σ σ²) over every route row of every run (1 = the optimum)."""
    num = sum(np.sum(r.err_arcsec**2, axis=0) for r in runs)
    den = sum(float(np.sum(r.sigma_arcsec**2)) for r in runs)
    return np.sqrt(np.asarray(num) / den)


def rms_relative_std(kalman_gain: float, rows: int) -> float:
    """Sampling 1σ of an RMS over ``rows`` samples of an AR(1) error with coefficient a = 1 − K (the
    steady-state filter's post-update error): √((1 + a²)/(1 − a²)) / √(2·rows) (Bartlett's variance of
    a sample variance of an AR(1) process)."""
    a = 1.0 - kalman_gain
    return math.sqrt((1.0 + a * a) / (1.0 - a * a)) / math.sqrt(2.0 * rows)


def pooled_relative_std(runs: list[RouteErrors], gains: list[float]) -> float:
    """Sampling 1σ of :func:`pooled_ratio` (relative): the runs' :func:`rms_relative_std` combined with
    the weights Σσ² each run has in the pooled ratio."""
    w = np.array([float(np.sum(r.sigma_arcsec**2)) for r in runs])
    s = np.array([rms_relative_std(k, len(r.sigma_arcsec)) for r, k in zip(runs, gains, strict=True)])
    return float(np.sqrt(np.sum((w * s) ** 2)) / np.sum(w))


def steady_state_gain(sigma_n_rad: float, sigma_v_rad_rt_s: float, sigma_u_rad_s_rt_s: float, dt_s: float) -> float:
    """The steady-state attitude Kalman gain K = P⁻/(P⁻ + σ_n²); for a scalar measurement
    P⁺ = (1 − K) P⁻ = K σ_n², so K = P⁺/σ_n² (P⁺ from :func:`riccati_post_update`)."""
    att, _ = riccati_post_update(sigma_n_rad, sigma_v_rad_rt_s, sigma_u_rad_s_rt_s, dt_s)
    return (att / sigma_n_rad) ** 2
