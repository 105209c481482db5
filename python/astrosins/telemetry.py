"""Telemetry and estimate containers shared by every stage (DESIGN.md §3).

All arrays are float64 numpy arrays in SI units; quaternions are scalar first (Hamilton product)
and give the body (AS) frame relative to the inertial frame. Time ``t`` is in seconds from the
scenario epoch; the epoch (UTC, ISO 8601) lives in :attr:`TelemetryMeta.epoch`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from astrosins import _native
from astrosins.units import ARCSEC_PER_RAD

if TYPE_CHECKING:  # the report is made by a module above this one; only its type is named here
    from astrosins.runreport import RunReport

F64 = NDArray[np.float64]


def mean_period(t: F64) -> float:
    """The sampling period of increasing time tags: the span over the number of periods in it, each
    spacing counted as the whole number of median spacings it holds (a gap of k missing samples is
    k + 1 periods). Tags on a large epoch are quantized (float64 steps of 2.4e-7 s at Unix time
    1.7e9 s), so one spacing, and their median, is only known to that step — 1e-5 of a 50 Hz period,
    0.23 ms of clock drift over 240 s; the span over N periods to that step / N. NaN for fewer than
    two tags; the median itself when it is not positive."""
    t = np.asarray(t, dtype=np.float64)
    if len(t) < 2:
        return float("nan")
    d = np.diff(t)
    med = float(np.median(d))
    if not med > 0:
        return med
    periods = float(np.sum(np.rint(d / med)))
    return float((t[-1] - t[0]) / periods) if periods > 0 else med


@dataclass(frozen=True)
class GyroData:
    """IB output: ``dtheta[s]`` is the angle increment [rad], gyro axes, over ``(t[s] − Tq, t[s]]``."""

    t: F64
    dtheta: F64

    def __len__(self) -> int:
        return len(self.t)

    @property
    def tq_s(self) -> float:
        """Sampling period Tq [s]: :func:`mean_period` of the time tags."""
        return mean_period(self.t)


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

    def shifted(self, offset_s: float) -> StarData:
        """The same samples with ``offset_s`` added to every time tag (a constant tag offset)."""
        return self if offset_s == 0.0 else StarData(self.t + offset_s, self.q, self.valid, self.head)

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
    ``sigma`` optionally holds per-axis 1σ attitude uncertainty [rad] when the method provides one.
    ``epoch`` is the absolute time of t = 0 when known (ISO 8601 / CCSDS label; a trailing ``Z`` or
    `` UTC``, `` TAI``, `` GPS``, `` TT`` names its time system, UTC without one); t counts elapsed
    SI seconds from it. Quaternions may change sign from row to row (q and −q are one attitude)."""

    t: F64
    q: F64
    omega: F64
    bias: F64
    method: str = ""
    sigma: F64 | None = None
    epoch: str = ""
    #: Per row: False where the estimator cannot vouch for the estimate (DESIGN.md §3 ``quality``:
    #: a gyro saturation not yet followed by a re-acquisition); None when the method has no flag.
    quality: NDArray[np.bool_] | None = None
    #: What the run that made it saw and what a user must know (:class:`astrosins.runreport.RunReport`,
    #: set by :func:`astrosins.estimate.run`); None for an estimate read from a file.
    report: RunReport | None = field(default=None, compare=False, repr=False)

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class Segment:
    """A piece of the motion plan: ``kind`` is ``"route"`` (|ω| ≤ 0.5 °/s) or ``"maneuver"``."""

    name: str
    kind: str
    t0: float
    t1: float


Vec3 = tuple[float, float, float]
Quat4 = tuple[float, float, float, float]


@dataclass(frozen=True)
class HeadMeta:
    """One star-tracker head of a simulated pass: its name, mounting quaternion of the head frame H
    relative to B (scalar first, ``v_B = Λ_h ∘ v_H ∘ Λ̃_h``) and 1σ noise across and about its
    boresight (head z axis) [rad]."""

    name: str
    mount_quaternion: Quat4
    cross_boresight_noise_rad: float
    about_boresight_noise_rad: float
    #: Growth of the noise with the body rate: σ(ω) = σ(1 + k|ω|[°/s]), k per °/s.
    rate_noise_gain_per_deg_s: float = 0.0


@dataclass(frozen=True)
class TelemetryMeta:
    """What is known about a pass besides its streams (SI units, names as in DESIGN.md §3).

    Every field may be unset: ``None`` (``heads`` empty) means *not known*. A simulated pass sets
    them all (:func:`astrosins.simulate.simulate`); recorded (flight) telemetry is
    ``TelemetryMeta()`` or sets only what it knows, e.g. ``TelemetryMeta(epoch="2026-03-01T12:00:00")``.
    Functions that need a field (the true bias for a bias error, the simulated noise for
    :func:`astrosins.config.noise_from_telemetry`) say which one when it is unset.

    ``gyro_noise_rad`` is the 1σ of the increment noise δ_s of eq. (1) per increment; ``star_noise_rad``
    the 1σ per axis of the combined AS quaternion; ``bias_rad_s`` the true b^g at t = 0 (body axes)
    and ``bias_truth_rad_s`` (N, 3) the true b^g held over each increment (it moves when the scenario
    has a rate random walk); ``quantization_rad`` and ``saturation_rad_s`` are None also for a
    simulated gyro without quantization or saturation; ``scenario`` the effective scenario TOML text.
    ``extra`` keeps the keys of
    a ``meta.json`` that this version does not know (written back unchanged)."""

    name: str | None = None
    description: str | None = None
    tq_s: float | None = None
    to_s: float | None = None
    tp_s: float | None = None
    duration_s: float | None = None
    seed: int | None = None
    epoch: str | None = None
    bias_rad_s: Vec3 | None = None
    scale_error: float | None = None
    misalignment_rad: Vec3 | None = None
    misalignment_quaternion: Quat4 | None = None
    gyro_noise_rad: float | None = None
    rrw_rad_s_rt_s: float | None = None
    quantization_rad: float | None = None
    saturation_rad_s: float | None = None
    star_noise_rad: float | None = None
    initial_quaternion: Quat4 | None = None
    blend_s: float | None = None
    heads: tuple[HeadMeta, ...] = ()
    scenario: str | None = field(default=None, repr=False)
    bias_truth_rad_s: F64 | None = field(default=None, compare=False, repr=False)
    extra: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def has_sensor_noise(self) -> bool:
        """True when the pass says the noise it was generated with (Tq, increment and AS noise)."""
        return None not in (self.tq_s, self.gyro_noise_rad, self.star_noise_rad)

    def require(self, *names: str, what: str) -> None:
        """Raises ``ValueError`` naming the unset fields among ``names`` that ``what`` needs."""
        unset = [n for n in names if getattr(self, n) is None]
        if unset:
            raise ValueError(
                f"{what} needs the telemetry metadata {', '.join(unset)} (known for simulated passes; "
                "unset for recorded telemetry)"
            )

    def to_json(self) -> dict[str, Any]:
        """The ``meta.json`` object (DESIGN.md §3): the set fields except ``scenario`` (its own file)
        and ``bias_truth_rad_s`` (``bias_truth.csv``), plus ``bias_arcsec_s`` and
        ``misalignment_arcsec`` for a human reader (derived: not read back)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in _NOT_IN_JSON or v is None:
                continue
            if f.name == "heads":
                out["heads"] = [
                    {
                        "name": h.name,
                        "mount_quaternion": list(h.mount_quaternion),
                        "cross_boresight_noise_rad": h.cross_boresight_noise_rad,
                        "about_boresight_noise_rad": h.about_boresight_noise_rad,
                    }
                    for h in v
                ]
            else:
                out[f.name] = list(v) if isinstance(v, tuple) else v
        for src, dst in _DERIVED_ARCSEC.items():
            vec = getattr(self, src)
            if vec is not None:
                out[dst] = [x * ARCSEC_PER_RAD for x in vec]
        out.update(self.extra)
        return out

    @staticmethod
    def from_json(doc: Mapping[str, Any], where: str = "meta.json") -> TelemetryMeta:
        """From a ``meta.json`` object (:meth:`to_json`, or written by hand with any subset of the
        keys). A value of the wrong type is a ``ValueError`` naming ``where`` and the key; the derived
        arcsec keys are ignored; unknown keys go to ``extra``."""
        known = {f.name: f for f in fields(TelemetryMeta)}
        kw: dict[str, Any] = {}
        extra: dict[str, Any] = {}
        for key, value in doc.items():
            if key in _DERIVED_ARCSEC.values():
                continue
            if key not in known or key in _NOT_IN_JSON:
                extra[key] = value
            elif value is not None:
                kw[key] = _parse_meta_value(where, key, value)
        return TelemetryMeta(**kw, extra=extra)


# Kept out of meta.json: the scenario text and the per-increment bias have files of their own.
_NOT_IN_JSON = ("scenario", "bias_truth_rad_s", "extra")
_DERIVED_ARCSEC = {"bias_rad_s": "bias_arcsec_s", "misalignment_rad": "misalignment_arcsec"}
_META_VECTORS = {"bias_rad_s": 3, "misalignment_rad": 3, "misalignment_quaternion": 4, "initial_quaternion": 4}
_META_TEXT = ("name", "description", "epoch")


def _meta_number(where: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}: key {key!r}: expected a number, got {value!r}")
    return float(value)


def _parse_meta_value(where: str, key: str, value: Any) -> Any:
    if key in _META_TEXT:
        if not isinstance(value, str):
            raise ValueError(f"{where}: key {key!r}: expected a string, got {value!r}")
        return value
    if key == "seed":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where}: key 'seed': expected an integer, got {value!r}")
        return value
    if key in _META_VECTORS:
        n = _META_VECTORS[key]
        if not isinstance(value, list | tuple) or len(value) != n:
            raise ValueError(f"{where}: key {key!r}: expected a list of {n} numbers, got {value!r}")
        return tuple(_meta_number(where, f"{key}[{i}]", x) for i, x in enumerate(value))
    if key == "heads":
        return _parse_heads(where, value)
    return _meta_number(where, key, value)


def _parse_heads(where: str, value: Any) -> tuple[HeadMeta, ...]:
    head_keys = {f.name for f in fields(HeadMeta)}
    # Keys with a default may be absent (files written before they existed).
    optional = {f.name for f in fields(HeadMeta) if f.default is not MISSING}
    if not isinstance(value, list):
        raise ValueError(f"{where}: key 'heads': expected a list of head objects, got {value!r}")
    out = []
    for i, h in enumerate(value):
        w = f"heads[{i}]"
        if not isinstance(h, dict) or not (head_keys - optional <= set(h) <= head_keys):
            raise ValueError(f"{where}: key {w!r}: expected an object with keys {', '.join(sorted(head_keys))}")
        q = h["mount_quaternion"]
        if not isinstance(q, list | tuple) or len(q) != 4:
            raise ValueError(f"{where}: key '{w}.mount_quaternion': expected a list of 4 numbers, got {q!r}")
        out.append(
            HeadMeta(
                str(h["name"]),
                tuple(_meta_number(where, f"{w}.mount_quaternion", x) for x in q),  # type: ignore[arg-type]
                _meta_number(where, f"{w}.cross_boresight_noise_rad", h["cross_boresight_noise_rad"]),
                _meta_number(where, f"{w}.about_boresight_noise_rad", h["about_boresight_noise_rad"]),
                _meta_number(where, f"{w}.rate_noise_gain_per_deg_s", h.get("rate_noise_gain_per_deg_s", 0.0)),
            )
        )
    return tuple(out)


@dataclass
class Telemetry:
    """Everything one simulated (or recorded) pass holds. ``truth`` is None for flight data;
    ``meta`` (:class:`TelemetryMeta`) says what is known about the pass — all unset by default."""

    gyro: GyroData
    star: StarData
    truth: TruthData | None = None
    star_heads: list[StarData] = field(default_factory=list)
    segments: list[Segment] = field(default_factory=list)
    meta: TelemetryMeta = field(default_factory=TelemetryMeta)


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
    ``star_noise_rad``: AS noise, 1σ per axis [rad] (combined quaternion);
    ``star_heads``: per-head noise ``(head index, q_bh, 1σ about the head axes ["])`` for the MEKF
    and the SINS (``[mekf.heads.N]`` layout, z = boresight; :meth:`star_noise_rows`);
    ``star_rate_noise_gain_per_deg_s``: k of σ(ω) = σ(1 + k|ω|[°/s]) (0 = off); ``star_time_sigma_s``:
    1σ jitter of the AS time tags [s] (the attitude moves by ω·δt while a tag is wrong by δt; 0 =
    none); ``star_time_offset_s``: a constant offset of the AS time tags from the gyro clock [s] — a
    sample tagged t holds the attitude of t + offset; the estimators add it to the tags (0 = none)."""

    arw_rad_rt_s: float
    rrw_rad_s_rt_s: float
    star_noise_rad: float
    star_heads: tuple[tuple[int, tuple[float, float, float, float], tuple[float, float, float]], ...] = ()
    star_rate_noise_gain_per_deg_s: float = 0.0
    star_time_sigma_s: float = 0.0
    star_time_offset_s: float = 0.0

    def star_noise_rows(self, star: StarData) -> F64:
        """(M, 3, 3) body-axes AS noise covariance of each star row [rad²]: the row's head's
        ``C_h diag(σ²) C_hᵀ`` when ``star_heads`` has that head, the isotropic ``σ_st² I`` otherwise."""
        r = np.broadcast_to(np.eye(3) * self.star_noise_rad**2, (len(star), 3, 3)).copy()
        for idx, q_bh, sigma_arcsec in self.star_heads:
            rows = star.head == idx
            if rows.any():
                sigma = np.asarray([sigma_arcsec], dtype=np.float64) / ARCSEC_PER_RAD
                r[rows] = _native.head_noise_body(np.asarray([q_bh], dtype=np.float64), sigma)[0]
        return r

    @staticmethod
    def paper_default() -> SensorNoise:
        """The reference scenario: 0.013″ per 1/32 s increment (DESIGN §7), 0.33″ AS noise, a slow
        bias drift allowance of 1e-4 ″/s/√s — the noise of the Rust core's ``SinsConfig::default()``
        (``NoiseModel::PAPER``), the one source of the sensor defaults and of the ``[sensors]`` table."""
        n = _native.sins_defaults()["noise"]
        return SensorNoise(float(n["arw_rad_rt_s"]), float(n["rrw_rad_s_rt_s"]), float(n["star_noise_rad"]))
