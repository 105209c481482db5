"""Parameters, motion plan and frame conventions of the Basilisk telemetry source (no Basilisk import).

Conventions (each checked geometrically in ``tests/val_independent_basilisk.py``):

- Basilisk's Euler parameters β of a DCM [FN] (``C2EP``; Schaub & Junkins, *Analytical Mechanics of
  Space Systems*, ch. 3: [FN] = (β0² − ε·ε) I + 2εεᵀ − 2β0[ε×], β0 ≥ 0) are numerically the
  astrosins quaternion Λ of F relative to N (scalar first, Hamilton, v_N = Λ ∘ v_F ∘ Λ̃): the
  Hamilton rotation matrix C(Λ) = (λ0² − λ·λ) I + 2λλᵀ + 2λ0[λ×] is [FN]ᵀ = [NF]. No conjugation.
- Basilisk's MRP σ_BN = ε/(1 + β0) (same book) is the astrosins MRP of Λ: Λ = ((1 − σ²), 2σ)/(1 + σ²).
  ``omega_BN_B`` is astrosins's ω (rate of B relative to N in B components).
- The star tracker's ``qInrtl2Case`` is β of [CN] = ``dcm_CB``·[BN]: the case frame C relative to N.
  With the head mounting quaternion μ (v_B = μ ∘ v_C ∘ μ̃, so C(μ) = ``dcm_CB``ᵀ) the body quaternion
  is Λ_B = Λ_C ∘ μ̃ (what the astrosins star stream holds for every head).
- Signs: Basilisk returns β0 ≥ 0; the exported streams are made sign-continuous (q ≡ −q), so a
  rotation through 180° does not flip a row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

RAD_PER_ARCSEC = math.pi / 180.0 / 3600.0
RAD_PER_DEG = math.pi / 180.0
#: The route threshold of the SINS (|ω| ≤ 0.5 °/s, DESIGN.md §1): route segments must stay below it.
ROUTE_RATE_MAX_DEG_S = 0.5
#: The Basilisk clock is integer nanoseconds: periods must be whole nanoseconds.
NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class BasiliskScenario:
    """One Basilisk pass. Units in the names; defaults: a 300 s agile pass at 64/4 Hz, a 2″ tracker.

    ``motion``: ``"agile"`` (routes ≤ ``route_deg_s[1]`` and smooth slews peaking at ``slew_deg_s``,
    tracked by MRP feedback on a reaction-wheel pyramid) or ``"spin"`` (torque-free spin about body
    axis ``spin_axis`` at ``spin_deg_s``, no wheels: the analytic check of the conventions).
    ``jitter_arcsec``: target amplitude of each wheel's imbalance jitter (0 = balanced wheels);
    ``wheel_hz``: the four wheels' initial speeds [Hz] (alternate signs, near null motion): the
    jitter tones, which drift as the wheels exchange momentum with the body.
    ``heads``: star-tracker heads sampled together (rows interleaved, ``head`` = index);
    ``star_boresight_factor``: about-boresight σ / cross-boresight σ of each head.
    ``gyro_noise_arcsec``: 1σ per increment (angle random walk ARW·√Tq); ``rrw_arcsec_s_rt_s``: the
    bias random walk; ``bias_arcsec_s``: b^g of eq. (1) at t = 0 (body axes); ``scale_error`` m and
    ``misalignment_arcsec`` Δ of eq. (1). ``clock_offset_s``: added to every time tag (t0)."""

    duration_s: float = 300.0
    gyro_hz: float = 64.0
    star_hz: float = 4.0
    heads: int = 1
    star_noise_arcsec: float = 2.0
    star_boresight_factor: float = 1.0
    gyro_noise_arcsec: float = 0.02
    rrw_arcsec_s_rt_s: float = 1e-4
    bias_arcsec_s: tuple[float, float, float] = (1.0, -0.8, 0.3)
    scale_error: float = 0.0
    misalignment_arcsec: tuple[float, float, float] = (0.0, 0.0, 0.0)
    jitter_arcsec: float = 0.5
    wheel_hz: tuple[float, float, float, float] = (2.3, 3.1, 4.0, 4.7)
    route_deg_s: tuple[float, float] = (0.05, 0.35)
    slew_deg_s: float = 3.0
    clock_offset_s: float = 0.0
    motion: str = "agile"
    spin_deg_s: float = 1.0
    spin_axis: int = 2
    seed: int = 1

    @property
    def tq_ns(self) -> int:
        return _period_ns(self.gyro_hz, "gyro_hz")

    @property
    def to_ns(self) -> int:
        return _period_ns(self.star_hz, "star_hz")

    @property
    def tq_s(self) -> float:
        return self.tq_ns / NS_PER_S

    @property
    def to_s(self) -> float:
        return self.to_ns / NS_PER_S

    def label(self) -> str:
        """A short name for tables: rates, noise, jitter, clock, seed."""
        jit = f"jit {self.jitter_arcsec:g}″" if self.jitter_arcsec > 0 else "no jit"
        clock = f" t0 {self.clock_offset_s:g}" if self.clock_offset_s else ""
        heads = f" {self.heads}h×{self.star_boresight_factor:g}" if self.heads > 1 else ""
        return (
            f"{self.gyro_hz:g}/{self.star_hz:g} Hz st {self.star_noise_arcsec:g}″ g {self.gyro_noise_arcsec:g}″"
            f"{heads} {jit}{clock} s{self.seed}"
        )


def _period_ns(hz: float, name: str) -> int:
    ns = NS_PER_S / hz
    if not hz > 0 or abs(ns - round(ns)) > 1e-6:
        raise ValueError(f"{name} = {hz!r}: the period must be a whole number of nanoseconds (Basilisk's clock)")
    return round(ns)


# ---------------------------------------------------------------------------------------- motion plan


@dataclass(frozen=True)
class PlanSegment:
    """A piece of the commanded motion: a route (constant rate ``w0``) or a slew from ``w0`` to ``w1``
    with a bump of peak ``peak_rad_s`` along an axis turning from ``e0`` to ``e1``."""

    kind: str
    t0_s: float
    t1_s: float
    w0: tuple[float, float, float]
    w1: tuple[float, float, float]
    e0: tuple[float, float, float] = (1.0, 0.0, 0.0)
    e1: tuple[float, float, float] = (1.0, 0.0, 0.0)
    peak_rad_s: float = 0.0


#: The pattern of (kind, duration [s]) repeated over the pass (routes and slews of varied length).
PLAN_PATTERN = (("route", 60.0), ("slew", 20.0), ("route", 50.0), ("slew", 40.0), ("route", 60.0), ("slew", 25.0))


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def motion_plan(scn: BasiliskScenario) -> list[PlanSegment]:
    """The commanded rate profile of an ``"agile"`` pass, drawn from the seed (numpy, not Basilisk's
    RNG): route rates of random direction and magnitude in ``route_deg_s``, slews peaking at
    ``slew_deg_s`` about an axis that turns during the slew (variable ω direction, paper §9)."""
    rng = np.random.default_rng([scn.seed, 0xB5])
    lo, hi = (x * RAD_PER_DEG for x in scn.route_deg_s)
    segs: list[PlanSegment] = []
    t = 0.0
    w_prev = tuple(_unit(rng) * rng.uniform(lo, hi))
    k = 0
    while t < scn.duration_s - 1e-9:
        kind, dur = PLAN_PATTERN[k % len(PLAN_PATTERN)]
        t1 = min(t + dur, scn.duration_s)
        if kind == "route":
            segs.append(PlanSegment("route", t, t1, w_prev, w_prev))  # type: ignore[arg-type]
        else:
            w_next = tuple(_unit(rng) * rng.uniform(lo, hi))
            e0, e1 = _unit(rng), _unit(rng)
            segs.append(
                PlanSegment("slew", t, t1, w_prev, w_next, tuple(e0), tuple(e1), scn.slew_deg_s * RAD_PER_DEG)  # type: ignore[arg-type]
            )
            w_prev = w_next
        t, k = t1, k + 1
    return segs


def rate_command(plan: list[PlanSegment], t_s: float) -> np.ndarray:
    """The commanded body rate [rad/s] at ``t_s``: continuous and smooth across every boundary
    (smoothstep blend of the route rates plus a sin² bump along a slerped axis)."""
    seg = next((s for s in plan if s.t0_s <= t_s < s.t1_s), plan[-1])
    w0, w1 = np.asarray(seg.w0), np.asarray(seg.w1)
    if seg.kind == "route":
        return w0
    u = min(max((t_s - seg.t0_s) / (seg.t1_s - seg.t0_s), 0.0), 1.0)
    s = u * u * (3.0 - 2.0 * u)
    e0, e1 = np.asarray(seg.e0), np.asarray(seg.e1)
    ang = math.acos(min(max(float(e0 @ e1), -1.0), 1.0))
    e = e0 if ang < 1e-9 else (math.sin((1 - u) * ang) * e0 + math.sin(u * ang) * e1) / math.sin(ang)
    return w0 * (1.0 - s) + w1 * s + seg.peak_rad_s * math.sin(math.pi * u) ** 2 * e


#: After a slew the MRP feedback loop (ω_n = 0.6 rad/s, ζ = 0.9) still tracks its lag: the first
#: seconds of the next route are labelled maneuver (lag × e^(−ζω_n·t) < 1 % after 8 s).
SETTLE_S = 8.0


def segments(scn: BasiliskScenario) -> list[tuple[str, str, float, float]]:
    """(name, kind, t0, t1) for the metrics, on the pass clock (t0 = 0 at the start, no offset):
    each slew plus :data:`SETTLE_S` is a ``"maneuver"``, the rest of each route a ``"route"``."""
    if scn.motion != "agile":
        return [("R1", "route", 0.0, scn.duration_s)]
    out: list[tuple[str, str, float, float]] = []
    for i, s in enumerate(motion_plan(scn)):
        if s.kind == "slew":
            out.append((f"M{i + 1}", "maneuver", s.t0_s, min(s.t1_s + SETTLE_S, scn.duration_s)))
        else:
            start = s.t0_s + (SETTLE_S if i > 0 else 0.0)
            if start < s.t1_s:
                out.append((f"R{i + 1}", "route", start, s.t1_s))
    return out


def initial_mrp(scn: BasiliskScenario) -> np.ndarray:
    """σ_BN at t = 0 (a random attitude from the seed, inner set |σ| ≤ 1)."""
    q = np.random.default_rng([scn.seed, 0x5A]).normal(size=4)
    q /= np.linalg.norm(q)
    if q[0] < 0:
        q = -q
    return q[1:] / (1.0 + q[0])


# ---------------------------------------------------------------------------------------- conventions


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (N, 4) scalar-first quaternions (CONVENTIONS.md)."""
    a0, av = a[..., :1], a[..., 1:]
    b0, bv = b[..., :1], b[..., 1:]
    return np.concatenate(
        [a0 * b0 - np.sum(av * bv, axis=-1, keepdims=True), a0 * bv + b0 * av + np.cross(av, bv)], axis=-1
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def mrp_to_quaternion(sigma: np.ndarray) -> np.ndarray:
    """Basilisk σ_BN (N, 3) → Λ (N, 4): λ0 = (1 − σ²)/(1 + σ²), λ = 2σ/(1 + σ²) (DESIGN.md §2)."""
    s2 = np.sum(sigma * sigma, axis=-1, keepdims=True)
    return np.concatenate([(1.0 - s2) / (1.0 + s2), 2.0 * sigma / (1.0 + s2)], axis=-1)


def sign_continuous(q: np.ndarray) -> np.ndarray:
    """Flips rows so each has a non-negative dot product with the previous (q ≡ −q)."""
    out = q.copy()
    dots = np.sum(out[1:] * out[:-1], axis=1)
    flips = np.cumsum(np.concatenate([[0], (dots < 0).astype(np.int64)])) % 2 == 1
    out[flips] *= -1.0
    return out


def rotvec_to_quaternion(v: np.ndarray) -> np.ndarray:
    """exp(v/2): the quaternion of the rotation vector ``v`` (angle·axis), scalar first."""
    v = np.atleast_2d(v)
    ang = np.linalg.norm(v, axis=1, keepdims=True)
    half = 0.5 * ang
    k = np.where(ang > 1e-12, np.sin(half) / np.where(ang > 0, ang, 1.0), 0.5 - ang * ang / 48.0)
    return np.concatenate([np.cos(half), k * v], axis=1)


def quaternion_to_dcm(q: np.ndarray) -> np.ndarray:
    """C(Λ) of one quaternion: the matrix of v ↦ Λ ∘ v ∘ Λ̃ (Hamilton)."""
    q0, x, y, z = (float(c) for c in q)
    return np.array(
        [
            [q0 * q0 + x * x - y * y - z * z, 2 * (x * y - q0 * z), 2 * (x * z + q0 * y)],
            [2 * (x * y + q0 * z), q0 * q0 - x * x + y * y - z * z, 2 * (y * z - q0 * x)],
            [2 * (x * z - q0 * y), 2 * (y * z + q0 * x), q0 * q0 - x * x - y * y + z * z],
        ]
    )


def head_mount(i: int, heads: int) -> np.ndarray:
    """Mounting quaternion μ of head ``i`` (v_B = μ ∘ v_C ∘ μ̃): the boresight tilted 35° from body +z,
    the heads spread by 360°/heads in azimuth (a non-identity mount even for one head)."""
    az = 2.0 * math.pi * i / max(heads, 1) + 0.3
    tilt = math.radians(35.0)
    qz = np.array([math.cos(az / 2), 0.0, 0.0, math.sin(az / 2)])
    qx = np.array([math.cos(tilt / 2), math.sin(tilt / 2), 0.0, 0.0])
    return quat_mul(qz[None], qx[None])[0]


def misalignment_dcm(scn: BasiliskScenario) -> np.ndarray:
    """S^Δ = C(Λ^Δ)ᵀ of eq. (1) (AS-frame → gyro-frame components), Λ^Δ = exp(Δ/2): Basilisk's
    IMU ``dcm_PB`` (body → platform)."""
    d = np.asarray(scn.misalignment_arcsec, dtype=np.float64) * RAD_PER_ARCSEC
    return quaternion_to_dcm(rotvec_to_quaternion(d)[0]).T
