"""CCSDS Attitude Ephemeris Message (AEM), KVN: written as version 2.0 (CCSDS 504.0-B-2) by default
or 1.0 (504.0-B-1) on request; read in both (:mod:`astrosins.aemread`).

The quaternion direction. astrosins' Λ maps body components to inertial ones, ``v_I = Λ ∘ v_B ∘ Λ̃``
(Hamilton, DESIGN.md §2), so ``v_B = C(Λ)ᵀ v_I`` with ``C(Λ)ᵀ = (λ0² − λ·λ)I + 2λλᵀ − 2λ0[λ×]``: the
attitude matrix A(q) of the ADM quaternion annex (504.0-B-2; Shuster's convention, v_B = A v_A) of the
rotation from REF_FRAME_A = the inertial frame into REF_FRAME_B = the body frame, with the same four
numbers. Orekit reads it that way: the file's quaternion rotates REF_FRAME_A into REF_FRAME_B.

- 2.0: no ATTITUDE_DIR or QUATERNION_TYPE (removed by B-2, which fixes the direction A → B and the
  order ``Q1 Q2 Q3 QC``, scalar last); rates ``QUATERNION/ANGVEL`` with ``ANGVEL_FRAME`` naming the
  frame of their components: here REF_FRAME_B, so ANGVEL is ω̂ (rate of B relative to A, body axes)
  in deg/s (504.0-B-2 §4.2.4, table 4-4).
- 1.0: ``ATTITUDE_DIR = A2B``, ``QUATERNION_TYPE = FIRST`` (``QC Q1 Q2 Q3``), quaternions only:
  1.0 has no angular-velocity type (its ``QUATERNION/RATE`` carries Euler-angle rates of an
  EULER_ROT_SEQ, as Orekit and ccsds-ndm read it), so ``QUATERNION/ANGVEL`` needs version 2.

Records are ``epoch + t`` (t in elapsed SI seconds) in ``TIME_SYSTEM`` (:mod:`astrosins.aemtime`),
quaternions made hemisphere-continuous (q and −q are one attitude, but a reader interpolating
component-wise between q and −q passes through zero).
"""

from __future__ import annotations

import datetime as dt
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from astrosins import __version__, aemtime
from astrosins import io as tio
from astrosins.aemread import DEG_PER_RAD, Aem, attitude_at, read_aem, read_aem_text
from astrosins.telemetry import F64, EstimateData

__all__ = ["Aem", "AemOptions", "attitude_at", "format_aem", "load_estimate", "read_aem", "read_aem_text", "write_aem"]

VERSIONS = (1, 2)
ATTITUDE_TYPES = ("QUATERNION", "QUATERNION/ANGVEL")
#: The INTERPOLATION_METHOD values the AEM metadata table of 504.0-B-2 names.
INTERPOLATION_METHODS = ("LINEAR", "LAGRANGE", "HERMITE")
# 17 decimals keep a unit-quaternion component to 1e-17 (below its float spacing); rates in deg/s to 1e-15.
_Q_FMT, _W_FMT = "{: .17f}", "{: .15f}"
_KVN_VALUE = re.compile(r"[ -~]+")  # a KVN value: one line of printable ASCII


class EpochMissingError(ValueError):
    """An estimate with no absolute time and no epoch given: the AEM would need an invented one."""


@dataclass(frozen=True)
class AemOptions:
    """What an AEM says beside the records; every field is a CLI option of ``export-aem``."""

    version: int = 2
    attitude_type: str = "QUATERNION"
    time_system: str = "UTC"
    epoch_form: str = "calendar"
    object_name: str = "ASTROSINS_SC"
    object_id: str = "UNKNOWN"
    center_name: str = "EARTH"
    ref_frame_a: str = "EME2000"
    ref_frame_b: str = "SC_BODY_1"
    interpolation_method: str = "LINEAR"
    interpolation_degree: int = 1

    def checked(self) -> AemOptions:
        """The options upper-cased where CCSDS values are, or a one-line error naming the bad one."""
        if self.version not in VERSIONS:
            raise ValueError(f"AEM version {self.version!r} is not 1 or 2")
        kind = self.attitude_type.strip().upper()
        if kind not in ATTITUDE_TYPES:
            raise ValueError(f"attitude type {self.attitude_type!r} is not one of {', '.join(ATTITUDE_TYPES)}")
        if kind == "QUATERNION/ANGVEL" and self.version == 1:
            raise ValueError(
                "QUATERNION/ANGVEL is AEM 2.0 only: 1.0 has no angular-velocity type (its QUATERNION/RATE "
                "holds Euler-angle rates); use version 2 for rates, or QUATERNION"
            )
        method = self.interpolation_method.strip().upper()
        if method not in INTERPOLATION_METHODS:
            raise ValueError(
                f"interpolation method {self.interpolation_method!r} is not one of {', '.join(INTERPOLATION_METHODS)}"
            )
        degree = self.interpolation_degree
        if not isinstance(degree, int) or degree < 1 or (method == "LINEAR" and degree != 1):
            raise ValueError(f"interpolation degree {degree!r}: an integer ≥ 1, and 1 for LINEAR")
        for key in ("object_name", "object_id", "center_name", "ref_frame_a", "ref_frame_b"):
            value = getattr(self, key)
            if not _KVN_VALUE.fullmatch(value.strip()) or value.strip() != value:
                raise ValueError(f"{key.upper()} {value!r}: one line of printable ASCII, no surrounding spaces")
        if self.ref_frame_a == self.ref_frame_b:
            raise ValueError(f"REF_FRAME_A and REF_FRAME_B are both {self.ref_frame_a!r}")
        if self.epoch_form not in aemtime.EPOCH_FORMS:
            raise ValueError(f"epoch form {self.epoch_form!r} is not one of {', '.join(aemtime.EPOCH_FORMS)}")
        ts = aemtime.check_time_system(self.time_system)
        return replace(self, attitude_type=kind, interpolation_method=method, time_system=ts)


def hemisphere_continuous(q: F64) -> F64:
    """``q`` with rows negated where needed so that consecutive rows have a non-negative dot product
    (the same attitudes; what a component-wise interpolator between records needs)."""
    q = np.array(q, dtype=np.float64)
    if len(q) > 1:
        flips = np.sum(q[1:] * q[:-1], axis=1) < 0.0
        sign = np.concatenate([[1.0], np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)])
        q *= sign[:, None]
    return q


def method_from_name(path: str | Path) -> str:
    """The estimator named by a file name (``estimate_mekf-gated.csv`` → ``mekf-gated``), or ``""``."""
    from astrosins.estimate import METHODS

    stem = Path(path).stem
    for m in sorted(METHODS, key=len, reverse=True):
        if re.search(rf"(?<![A-Za-z0-9]){re.escape(m)}(?![A-Za-z0-9-])", stem):
            return m
    return ""


def directory_epoch(path: str | Path) -> str:
    """The epoch of t = 0 that ``astrosins simulate`` wrote into ``meta.json`` beside ``path``, or ""."""
    import json

    meta = Path(path).parent / "meta.json"
    try:
        return str(json.loads(meta.read_text()).get("epoch", "")) if meta.is_file() else ""
    except (OSError, ValueError, AttributeError):
        return ""


def load_estimate(path: str | Path) -> EstimateData:
    """An estimate file for export: ``t, q0..q3`` required, ``wx, wy, wz`` [rad/s] optional (NaN
    when absent), bias columns not read; ``method`` and ``epoch`` from the file's header
    (:func:`astrosins.io.read_header`), else the method from the file name and the epoch from the
    ``meta.json`` of a telemetry directory (:func:`directory_epoch`)."""
    path = Path(path)
    table = tio._read_table(path)
    t, *q = tio._require(table, ("t", "q0", "q1", "q2", "q3"))
    tio._check_increasing(table, t)
    quat = tio._check_quaternions(table, np.column_stack(q))
    rate_cols = ("wx", "wy", "wz")
    present = [c for c in rate_cols if c in table.cols]
    if present and len(present) < 3:
        missing = ", ".join(c for c in rate_cols if c not in table.cols)
        raise tio.TelemetryError(f"{path}: has {', '.join(present)} but not {missing} (rates need all three)")
    omega = np.column_stack(tio._require(table, rate_cols)) if present else np.full((len(t), 3), np.nan)
    meta = tio.read_header(path)
    method = meta.get("method") or method_from_name(path)
    epoch = meta.get("epoch") or directory_epoch(path)
    return EstimateData(t, quat, omega, np.full((len(t), 3), np.nan), method, epoch=epoch)


def resolve_epoch(est: EstimateData, epoch: str | None, time_system: str) -> Any:
    """The instant of t = 0: ``epoch`` when given (no suffix: in ``time_system``), else the
    estimate's own (UTC unless suffixed), else :class:`EpochMissingError`."""
    if epoch:
        return aemtime.parse_epoch(epoch, time_system)[0]
    if est.epoch:
        return aemtime.parse_epoch(est.epoch, "UTC")[0]
    raise EpochMissingError(
        "the estimate carries no absolute time: give --epoch (the time of t = 0, e.g. 2026-01-01T00:00:00Z)"
    )


def _check_records(est: EstimateData, opts: AemOptions) -> None:
    need = opts.interpolation_degree + 1
    if len(est) < need:
        raise ValueError(
            f"{len(est)} estimate row(s): an AEM with {opts.interpolation_method} interpolation of degree "
            f"{opts.interpolation_degree} needs at least {need} records (a reader interpolates between them)"
        )
    if opts.attitude_type == "QUATERNION/ANGVEL" and not np.all(np.isfinite(est.omega)):
        row = int(np.nonzero(~np.all(np.isfinite(est.omega), axis=1))[0][0]) + 1
        raise ValueError(f"QUATERNION/ANGVEL needs the rates wx, wy, wz: row {row} has none (or NaN)")


def _metadata(opts: AemOptions, start: str, stop: str, epoch_line: str) -> list[str]:
    rates = opts.attitude_type == "QUATERNION/ANGVEL"
    lines = [
        "META_START",
        f"COMMENT t = 0 of the estimate is {epoch_line}; each record is that epoch + t (elapsed SI seconds)",
        f"OBJECT_NAME = {opts.object_name}",
        f"OBJECT_ID = {opts.object_id}",
        f"CENTER_NAME = {opts.center_name}",
        f"REF_FRAME_A = {opts.ref_frame_a}",
        f"REF_FRAME_B = {opts.ref_frame_b}",
    ]
    if opts.version == 1:
        lines.append("ATTITUDE_DIR = A2B")
    lines += [f"TIME_SYSTEM = {opts.time_system}", f"START_TIME = {start}", f"STOP_TIME = {stop}"]
    if opts.version == 1:
        lines += ["ATTITUDE_TYPE = QUATERNION", "QUATERNION_TYPE = FIRST"]
    else:
        lines.append(f"ATTITUDE_TYPE = {opts.attitude_type}")
        lines += [f"ANGVEL_FRAME = {opts.ref_frame_b}"] if rates else []
    lines += [
        f"INTERPOLATION_METHOD = {opts.interpolation_method}",
        f"INTERPOLATION_DEGREE = {opts.interpolation_degree}",
        "META_STOP",
    ]
    return lines


def _data_lines(labels: list[str], q: F64, omega_deg_s: F64 | None, version: int) -> list[str]:
    order = [0, 1, 2, 3] if version == 1 else [1, 2, 3, 0]  # 1.0 FIRST: QC Q1 Q2 Q3; 2.0: Q1 Q2 Q3 QC
    rows = []
    for k, label in enumerate(labels):
        parts = [label, *(_Q_FMT.format(q[k, j]) for j in order)]
        if omega_deg_s is not None:
            parts += [_W_FMT.format(w) for w in omega_deg_s[k]]
        rows.append(" ".join(parts))
    return rows


def format_aem(
    est: EstimateData,
    *,
    epoch: str | None = None,
    source: str | None = None,
    options: AemOptions | None = None,
    **overrides: Any,
) -> str:
    """The AEM text of an estimate. ``epoch``: the time of t = 0 (CCSDS calendar or day-of-year label,
    optional ``Z``/`` UTC``/`` TAI``/`` GPS``/`` TT`` suffix; default: the estimate's own, refused when
    it has none). ``source`` names the estimate in a header comment; ``options`` / ``overrides``
    (:class:`AemOptions` fields) set the version, attitude type, time system and metadata."""
    opts = replace(options or AemOptions(), **overrides).checked()
    if len(est) == 0:
        raise ValueError("cannot export an empty estimate")
    _check_records(est, opts)
    t0 = resolve_epoch(est, epoch, opts.time_system)
    labels = aemtime.format_labels(aemtime.instants(t0, est.t), opts.time_system, opts.epoch_form)
    epoch_line = aemtime.describe(t0, opts.time_system)
    rates = est.omega * DEG_PER_RAD if opts.attitude_type == "QUATERNION/ANGVEL" else None
    what = " ".join(filter(None, [source, f"(method {est.method})" if est.method else ""]))
    created = dt.datetime.now(dt.timezone.utc).replace(tzinfo=None).isoformat(timespec="seconds")
    lines = [
        f"CCSDS_AEM_VERS = {opts.version}.0",
        f"COMMENT written by astrosins {__version__}" + (f" from {what}" if what else ""),
        "COMMENT the quaternion rotates REF_FRAME_A into REF_FRAME_B (body attitude relative to REF_FRAME_A)",
        f"CREATION_DATE = {created}",
        "ORIGINATOR = ASTROSINS",
        "",
        *_metadata(opts, labels[0], labels[-1], epoch_line),
        "",
        "DATA_START",
        *_data_lines(labels, hemisphere_continuous(est.q), rates, opts.version),
        "DATA_STOP",
        "",
    ]
    return "\n".join(lines)


def write_aem(
    path: str | Path,
    est: EstimateData,
    *,
    epoch: str | None = None,
    source: str | None = None,
    options: AemOptions | None = None,
    **overrides: Any,
) -> None:
    """Writes :func:`format_aem` atomically (nothing is written if anything is refused)."""
    text = format_aem(est, epoch=epoch, source=source, options=options, **overrides)
    with tio.atomic_path(path) as tmp:
        tmp.write_text(text, encoding="ascii")
