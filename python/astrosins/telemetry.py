"""Telemetry and estimate containers shared by every stage (DESIGN.md §3).

All arrays are float64 numpy arrays in SI units; quaternions are scalar first (Hamilton product)
and give the body (AS) frame relative to the inertial frame. Time ``t`` is in seconds from the
scenario epoch; the epoch (UTC, ISO 8601) lives in ``meta``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from astrosins.units import RAD_PER_ARCSEC

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class GyroData:
    """IB output: ``dtheta[s]`` is the angle increment [rad], gyro axes, over ``(t[s] − Tq, t[s]]``."""

    t: F64
    dtheta: F64

    def __len__(self) -> int:
        return len(self.t)

    @property
    def tq_s(self) -> float:
        """Sampling period Tq [s] (median spacing of the time tags)."""
        return float(np.median(np.diff(self.t))) if len(self.t) > 1 else float("nan")


@dataclass(frozen=True)
class StarData:
    """AS output: ``q[k]`` is the measured body quaternion at ``t[k]``; ``valid`` marks usable samples;
    ``head`` is the star-tracker head index (−1 for the combined AS quaternion)."""

    t: F64
    q: F64
    valid: NDArray[np.bool_]
    head: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.t)

    @staticmethod
    def from_arrays(t: F64, q: F64, valid: Any = None, head: Any = None) -> StarData:
        n = len(t)
        v = np.ones(n, dtype=bool) if valid is None else np.asarray(valid).astype(bool)
        h = np.full(n, -1, dtype=np.int64) if head is None else np.asarray(head, dtype=np.int64)
        return StarData(np.asarray(t, dtype=np.float64), np.asarray(q, dtype=np.float64), v, h)


@dataclass(frozen=True)
class TruthData:
    """Simulation truth: body quaternion ``q`` and body rate ``omega`` [rad/s] at ``t``."""

    t: F64
    q: F64
    omega: F64

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class EstimateData:
    """Coordinated estimates at multiples of Tp: Λ̂ ``q``, ω̂ ``omega`` [rad/s] and b̂ ``bias`` [rad/s]
    (the estimate of b^g of eq. (1), same sign and axes: ω ≈ S^Δᵀ ω^g_m /(1 − m) + b̂).
    ``sigma`` optionally holds per-axis 1σ attitude uncertainty [rad] when the method provides one."""

    t: F64
    q: F64
    omega: F64
    bias: F64
    method: str = ""
    sigma: F64 | None = None

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class Segment:
    """A piece of the motion plan: ``kind`` is ``"route"`` (|ω| ≤ 0.5 °/s) or ``"maneuver"``."""

    name: str
    kind: str
    t0: float
    t1: float


@dataclass
class Telemetry:
    """Everything one simulated (or recorded) pass holds. ``truth`` is None for flight data.

    ``meta`` keys (simulation): ``tq_s``, ``to_s``, ``seed``, ``epoch``, ``bias_rad_s`` (3),
    ``scale_error``, ``misalignment_rad`` (3), ``gyro_noise_rad`` (per increment),
    ``star_noise_rad`` (1σ per axis of the combined AS), ``scenario`` (the TOML text)."""

    gyro: GyroData
    star: StarData
    truth: TruthData | None = None
    star_heads: list[StarData] = field(default_factory=list)
    segments: list[Segment] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Calibration:
    """Gyro calibration of eq. (1): scale error ``m`` and misalignment ``Δ`` [rad] of the gyro frame G
    w.r.t. the AS frame A (S^Δ = C(Λ^Δ)ᵀ ≈ I − [Δ×]). ``stats`` holds what produced it (sample count,
    residual RMS, uncertainties, method). JSON layout of DESIGN.md §3 (see :mod:`astrosins.calibrate`)."""

    scale_error: float = 0.0
    misalignment_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    stats: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class SensorNoise:
    """Sensor noise the estimators are tuned with (SI).

    ``arw_rad_rt_s``: gyro angle random walk [rad/√s] (per-increment σ = ARW·√Tq);
    ``rrw_rad_s_rt_s``: gyro rate random walk [rad/s/√s] (bias drift);
    ``star_noise_rad``: AS noise, 1σ per axis [rad] (combined quaternion)."""

    arw_rad_rt_s: float
    rrw_rad_s_rt_s: float
    star_noise_rad: float

    @staticmethod
    def paper_default() -> SensorNoise:
        """The reference scenario: 0.013″ per 1/32 s increment (DESIGN §7), 0.33″ AS noise, a slow
        bias drift allowance of 1e-4 ″/s/√s."""
        arcsec = RAD_PER_ARCSEC
        return SensorNoise(0.013 * arcsec * np.sqrt(32.0), 1e-4 * arcsec, 0.33 * arcsec)
