"""Test helper (no tests here): analytic constant-rate passes with the IB model of eq. (1) and an AS
with isotropic or per-head noise, independent of the simulator (DESIGN.md §2)."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from astrosins import attitude as att
from astrosins.telemetry import (
    Calibration,
    GyroData,
    Segment,
    SensorNoise,
    StarData,
    Telemetry,
    TelemetryMeta,
    TruthData,
)
from astrosins.units import RAD_PER_ARCSEC, RAD_PER_DEG


def constant_rate_pass(
    seed: int,
    *,
    duration_s: float = 120.0,
    tq_s: float = 1.0 / 32.0,
    star_every: int = 8,
    omega_deg_s: tuple[float, float, float] = (0.2, -0.25, 0.1),
    bias_arcsec_s: tuple[float, float, float] = (1.0, -0.8, 0.3),
    gyro_noise_arcsec: float = 0.02,
    star_noise_arcsec: float = 0.33,
    scale_error: float = 0.0,
    misalignment_arcsec: tuple[float, float, float] = (0.0, 0.0, 0.0),
    head_q_bh: np.ndarray | None = None,
    head_noise_arcsec: tuple[float, float, float] | None = None,
) -> Telemetry:
    """Λ(t) = Λ0 ∘ exp(ω t) with a constant body rate ω: the exact increment is ω·Tq. Gyro
    increments i = (1 − m) S^Δ (ω − b) Tq + δ (eq. (1)); AS samples every ``star_every`` increments
    (and at t = 0): Λ ∘ exp(v), v ~ N(0, σ² I) — or, with a head, v = C_h n with n ~ N(0, diag σ_h²)
    in head axes."""
    rng = np.random.default_rng(seed)
    n = round(duration_s / tq_s)
    t = np.arange(1, n + 1) * tq_s
    w = np.asarray(omega_deg_s) * RAD_PER_DEG
    q0 = att.from_rotvec(rng.normal(size=3))
    b = np.asarray(bias_arcsec_s) * RAD_PER_ARCSEC

    def q_at(tt: np.ndarray) -> np.ndarray:
        return att.multiply(np.broadcast_to(q0, (len(tt), 4)), att.from_rotvec(np.outer(tt, w)))

    # S^Δ = C(Λ^Δ)ᵀ from scipy (independent of the package's quaternion code: a transposed matrix fails).
    s_delta = Rotation.from_rotvec(np.asarray(misalignment_arcsec) * RAD_PER_ARCSEC).as_matrix().T
    body = np.broadcast_to((w - b) * tq_s, (n, 3))
    dtheta = (1.0 - scale_error) * body @ s_delta.T + rng.normal(scale=gyro_noise_arcsec * RAD_PER_ARCSEC, size=(n, 3))
    t_star = np.concatenate([[0.0], t[star_every - 1 :: star_every]])
    if head_q_bh is None:
        v = rng.normal(scale=star_noise_arcsec * RAD_PER_ARCSEC, size=(len(t_star), 3))
        head = None
    else:
        assert head_noise_arcsec is not None
        nh = rng.normal(size=(len(t_star), 3)) * np.asarray(head_noise_arcsec) * RAD_PER_ARCSEC
        v = att.rotate(np.broadcast_to(head_q_bh, (len(t_star), 4)), nh)
        head = np.zeros(len(t_star), dtype=np.int64)
    q_star = att.multiply(q_at(t_star), att.from_rotvec(v))
    truth = TruthData(t, q_at(t), np.broadcast_to(w, (n, 3)).copy())
    d = np.asarray(misalignment_arcsec) * RAD_PER_ARCSEC
    meta = TelemetryMeta(
        tq_s=tq_s,
        to_s=star_every * tq_s,
        bias_rad_s=(float(b[0]), float(b[1]), float(b[2])),
        scale_error=scale_error,
        misalignment_rad=(float(d[0]), float(d[1]), float(d[2])),
        gyro_noise_rad=gyro_noise_arcsec * RAD_PER_ARCSEC,
        star_noise_rad=star_noise_arcsec * RAD_PER_ARCSEC,
        seed=seed,
    )
    return Telemetry(
        GyroData(t, dtheta),
        StarData.from_arrays(t_star, q_star, head=head),
        truth,
        segments=[Segment("M1", "route", 0.0, float(t[-1]))],
        meta=meta,
    )


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def numpy_mekf(tel: Telemetry, noise: SensorNoise, cal: Calibration) -> np.ndarray:
    """An independent NumPy implementation of the MEKF equations of docs/baselines.md §1 (6×6 arrays,
    one sample at a time; star samples on the gyro clock, the first one initialises), for
    cross-checks and the speed comparison of benches/bench_baselines.py. Returns Λ̂ at the gyro times."""
    return numpy_mekf_with_bias(tel, noise, cal)[0]


def numpy_mekf_with_bias(tel: Telemetry, noise: SensorNoise, cal: Calibration) -> tuple[np.ndarray, np.ndarray]:
    """:func:`numpy_mekf` with b̂ [rad/s] at the gyro times too: (Λ̂ (N, 4), b̂ (N, 3)); the independent
    baseline beside the generated tables (scripts/accuracy_paper.py)."""
    tq = tel.gyro.tq_s
    s_delta = att.to_dcm(att.from_rotvec(np.asarray(cal.misalignment_rad))).T
    corr = s_delta.T / (1.0 - cal.scale_error)
    sv2, su2 = noise.arw_rad_rt_s**2, noise.rrw_rad_s_rt_s**2
    q_d = np.zeros((6, 6))
    q_d[:3, :3] = (sv2 * tq + su2 * tq**3 / 3) * np.eye(3)
    q_d[:3, 3:] = q_d[3:, :3] = 0.5 * su2 * tq**2 * np.eye(3)
    q_d[3:, 3:] = su2 * tq * np.eye(3)
    r = noise.star_noise_rad**2 * np.eye(3)
    q = tel.star.q[0].copy()
    b = np.zeros(3)
    p = np.zeros((6, 6))
    p[:3, :3] = r
    p[3:, 3:] = (10.0 * RAD_PER_ARCSEC) ** 2 * np.eye(3)
    i_prev = None
    star_idx = {round(t / tq): i for i, t in enumerate(tel.star.t)}
    out = np.empty((len(tel.gyro), 4))
    out_b = np.empty((len(tel.gyro), 3))
    for k, (t, d) in enumerate(zip(tel.gyro.t, tel.gyro.dtheta, strict=True)):
        i_k = corr @ d
        a = i_k + b * tq
        # Two-sample coning term, both increments corrected with the current bias estimate.
        phi = a if i_prev is None else a + np.cross(i_prev + b * tq, a) / 12.0
        i_prev = i_k
        dq = att.from_rotvec(phi)
        q = att.normalize(att.multiply(q, dq))
        w = a / tq
        th = np.linalg.norm(w) * tq
        sw = skew(w)
        wn2 = max(float(w @ w), 1e-300)
        c1 = (1 - math.cos(th)) / wn2 if th > 1e-2 else tq**2 / 2
        c2 = (th - math.sin(th)) / (wn2 * math.sqrt(wn2)) if th > 1e-2 else tq**3 / 6
        f = np.eye(6)
        f[:3, :3] = att.to_dcm(dq).T
        f[:3, 3:] = tq * np.eye(3) - c1 * sw + c2 * sw @ sw
        p = f @ p @ f.T + q_d
        i = star_idx.get(round(t / tq))
        if i is not None and tel.star.valid[i]:
            z = att.error_vector(q, tel.star.q[i])
            s = p[:3, :3] + r
            kk = p[:, :3] @ np.linalg.inv(s)
            ikh = np.eye(6)
            ikh[:, :3] -= kk
            p = ikh @ p @ ikh.T + kk @ r @ kk.T
            p = 0.5 * (p + p.T)
            dx = kk @ z
            q = att.normalize(att.multiply(q, att.from_rotvec(dx[:3])))
            b = b + dx[3:]
        out[k] = q
        out_b[k] = b
    return out, out_b
