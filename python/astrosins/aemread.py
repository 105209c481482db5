"""Reading CCSDS Attitude Ephemeris Messages (KVN, 504.0-B-1 version 1.0 and 504.0-B-2 version 2.0)
into astrosins conventions, and the attitude they give at other instants.

A quaternion segment is read as Λ of REF_FRAME_B relative to REF_FRAME_A, scalar first, Hamilton:
``v_A = Λ ∘ v_B ∘ Λ̃`` (the file's quaternion rotates A into B; see :mod:`astrosins.aem`). So with
REF_FRAME_A inertial and REF_FRAME_B the body, ``Aem.q`` is astrosins' body attitude ``q_bi``.
2.0 orders ``Q1 Q2 Q3 QC``; 1.0 by QUATERNION_TYPE, and ATTITUDE_DIR = B2A is inverted here.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from astrosins import aemtime
from astrosins import attitude as att
from astrosins.telemetry import F64, GyroData, Telemetry, TruthData

DEG_PER_RAD = 180.0 / np.pi
#: Files of other tools carry 4–9 digits (the 504.0-B-2 examples are 2e-4 from unit norm); a
#: quaternion further than 1 % from unit norm is not a rotation but a broken file.
AEM_QUAT_NORM_TOL = 1e-2
#: Records within this of a requested instant are taken as at it (float rounding of labels ≪ 1 µs).
TIME_TOL_S = 1e-6
#: SANA registry of spacecraft body reference frames (504.0-B-2 annex B): a frame whose name starts
#: so is on the spacecraft; the other one of REF_FRAME_A / REF_FRAME_B is the external frame.
BODY_FRAME_PREFIXES = (
    "SC_BODY", "ACTUATOR", "CSS", "DSS", "ESA", "GYRO_FRAME", "IMU_FRAME", "INSTRUMENT", "MTA", "RW",
    "SA_", "SENSOR", "STARTRACKER", "TAM",
)  # fmt: skip


class AemError(ValueError):
    """An AEM file that astrosins cannot read; the message names the file and line."""


@dataclass(frozen=True)
class Aem:
    """A quaternion AEM: ``t`` [s] counts elapsed SI seconds from ``epoch`` (a label in
    ``time_system``); ``q`` is REF_FRAME_B relative to REF_FRAME_A (``v_A = Λ∘v_B∘Λ̃``, scalar first);
    ``omega_rad_s`` the rate of B relative to A in B axes [rad/s], None without rates (and for 1.0,
    whose QUATERNION/RATE holds Euler-angle rates)."""

    version: str
    header: dict[str, str]
    metadata: dict[str, str]
    time_system: str
    epoch: str
    t: F64
    q: F64
    omega_rad_s: F64 | None

    @property
    def frame_a(self) -> str:
        return self.metadata["REF_FRAME_A"]

    @property
    def frame_b(self) -> str:
        return self.metadata["REF_FRAME_B"]

    def __len__(self) -> int:
        return len(self.t)


@dataclass
class _Segment:
    meta: dict[str, str]
    line: int
    rows: list[tuple[int, list[str]]]


def _split(path: str, text: str) -> tuple[dict[str, str], list[_Segment]]:
    """Header keys and the segments (metadata and data lines, with their line numbers) of a KVN AEM."""
    header: dict[str, str] = {}
    segments: list[_Segment] = []
    state = "header"
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("COMMENT"):
            continue
        if line == "META_START" and state in ("header", "between"):
            segments.append(_Segment({}, lineno, []))
            state = "meta"
        elif line == "META_STOP" and state == "meta":
            state = "after_meta"
        elif line == "DATA_START" and state == "after_meta":
            state = "data"
        elif line == "DATA_STOP" and state == "data":
            state = "between"
        elif state == "data":
            segments[-1].rows.append((lineno, line.split()))
        elif state in ("header", "meta") and "=" in line:
            key, value = (s.strip() for s in line.split("=", 1))
            (header if state == "header" else segments[-1].meta)[key] = value
        else:
            raise AemError(f"{path}: line {lineno}: unexpected {line[:40]!r} (KVN AEM structure, 504.0-B-2 §4.2)")
    if state not in ("between",) or not segments:
        raise AemError(f"{path}: no complete META_START … META_STOP, DATA_START … DATA_STOP segment")
    return header, segments


def _layout(path: str, version: str, seg: _Segment) -> tuple[list[int], int, bool, str]:
    """(indices of QC, Q1, Q2, Q3 in a data line, numbers per line, file rotates B into A, the
    ANGVEL_FRAME of 2.0 rates or ""). 1.0 QUATERNION/RATE lines hold Euler-angle rates of
    EULER_ROT_SEQ, not an angular velocity: their quaternions are read, the rates are not."""
    where = f"{path}: segment at line {seg.line}"
    kind = seg.meta.get("ATTITUDE_TYPE", "").upper()
    rates = {"2.0": "QUATERNION/ANGVEL", "1.0": "QUATERNION/RATE"}[version]
    if kind not in ("QUATERNION", rates):
        raise AemError(f"{where}: ATTITUDE_TYPE {kind or '(missing)'} is not read (QUATERNION or {rates})")
    width = 7 if kind == rates else 4
    # 2.0 dropped both keywords; files of tools that still write them (as Orekit reads them) are taken
    # at their word, except a scalar-first order, which 2.0 does not allow.
    first = seg.meta.get("QUATERNION_TYPE", "LAST" if version == "2.0" else "").upper()
    direction = seg.meta.get("ATTITUDE_DIR", "A2B" if version == "2.0" else "").upper()
    if first not in ("FIRST", "LAST") or (version == "2.0" and first == "FIRST"):
        raise AemError(f"{where}: QUATERNION_TYPE {first or '(missing)'} (1.0: FIRST or LAST; 2.0: Q1 Q2 Q3 QC)")
    if direction not in ("A2B", "B2A"):
        raise AemError(f"{where}: ATTITUDE_DIR {direction or '(missing)'} is not A2B or B2A")
    frame = ""
    if version == "2.0" and kind == rates:
        frame = seg.meta.get("ANGVEL_FRAME", "")
        if frame not in (seg.meta.get("REF_FRAME_A"), seg.meta.get("REF_FRAME_B")) or direction == "B2A":
            raise AemError(f"{where}: ANGVEL_FRAME {frame or '(missing)'} is neither REF_FRAME_A nor REF_FRAME_B")
    return ([0, 1, 2, 3] if first == "FIRST" else [3, 0, 1, 2]), width, direction == "B2A", frame


def _segment_values(path: str, seg: _Segment, width: int) -> tuple[list[str], F64]:
    labels, values = [], []
    for lineno, parts in seg.rows:
        try:
            if len(parts) != width + 1:
                raise ValueError
            values.append([float(x) for x in parts[1:]])
        except ValueError:
            got = " ".join(parts)
            raise AemError(f"{path}: line {lineno}: expected an epoch and {width} numbers, got {got!r}") from None
        labels.append(parts[0])
    return labels, np.array(values, dtype=np.float64).reshape(-1, width)


def _to_b_relative_to_a(seg: _Segment, order: list[int], b2a: bool, frame: str, values: F64) -> tuple[F64, F64 | None]:
    """The segment's quaternions as B relative to A (a 1.0 B2A quaternion, A relative to B, is
    inverted) and its 2.0 angular velocities (B relative to A) in B axes [rad/s]."""
    q = values[:, order]
    if b2a:
        return att.conjugate(q), None
    if not frame:
        return q, None
    w = values[:, 4:7] / DEG_PER_RAD
    return q, (w if frame == seg.meta["REF_FRAME_B"] else att.rotate(att.conjugate(q), w))


def read_aem(path: str | Path, epoch: str | None = None) -> Aem:
    """Reads a KVN AEM of quaternions (one or more segments with the same frames, time system and
    attitude type). ``t`` counts from ``epoch`` when given (a label with an optional ``Z`` / `` UTC`` /
    `` TAI`` / `` GPS`` / `` TT`` suffix, in the file's time system without one), else from the first
    record; the returned ``epoch`` is that instant in the file's time system. Errors name file and line."""
    from astrosins.io import check_input_file

    path = check_input_file(path)
    return read_aem_text(path.read_text(encoding="utf-8", errors="replace"), epoch, name=str(path))


def read_aem_text(text: str, epoch: str | None = None, name: str = "<AEM text>") -> Aem:
    """:func:`read_aem` of the text of a message; ``name`` stands for the file in error messages."""
    path = name
    header, segments = _split(path, text)
    version = header.get("CCSDS_AEM_VERS", "").strip()
    version = {"1": "1.0", "2": "2.0"}.get(version, version)
    if version not in ("1.0", "2.0"):
        raise AemError(f"{path}: CCSDS_AEM_VERS {version or '(missing)'} is not 1.0 or 2.0")
    first = segments[0].meta
    keys = ("REF_FRAME_A", "REF_FRAME_B", "TIME_SYSTEM", "ATTITUDE_TYPE")
    for seg in segments:
        missing = [k for k in keys if k not in seg.meta]
        if missing:
            raise AemError(f"{path}: segment at line {seg.line}: missing {', '.join(missing)}")
        if any(seg.meta[k].upper() != first[k].upper() for k in keys):
            raise AemError(f"{path}: segment at line {seg.line}: frames, time system or type differ from the first")
    try:
        ts = aemtime.check_time_system(first["TIME_SYSTEM"])
    except aemtime.TimeLabelError as exc:
        raise AemError(f"{path}: TIME_SYSTEM: {exc}") from None
    labels: list[str] = []
    qs, ws = [], []
    for seg in segments:
        order, width, b2a, frame = _layout(path, version, seg)
        seg_labels, values = _segment_values(path, seg, width)
        q, w = _to_b_relative_to_a(seg, order, b2a, frame, values)
        labels += seg_labels
        qs.append(q)
        ws.append(w)
    if not labels:
        raise AemError(f"{path}: no data lines")
    try:
        times = aemtime.parse_labels(labels, ts)
        t0 = aemtime.parse_epoch(epoch, ts)[0] if epoch else times[0]
    except aemtime.TimeLabelError as exc:
        raise AemError(f"{path}: {exc}") from None
    t = aemtime.elapsed_s(times, t0)
    q = np.concatenate(qs)
    omega = None if any(w is None for w in ws) else np.concatenate([w for w in ws if w is not None])
    t, q, omega = _ordered(path, t, q, omega, labels)
    norm = np.linalg.norm(q, axis=1)
    bad = np.nonzero(np.abs(norm - 1.0) > AEM_QUAT_NORM_TOL)[0]
    if len(bad):
        raise AemError(f"{path}: record {bad[0] + 1} ({labels[bad[0]]}): quaternion norm {norm[bad[0]]:.6f} is not 1")
    return Aem(version, header, dict(first), ts, aemtime.format_labels(t0, ts)[0], t, q / norm[:, None], omega)


def _ordered(path: str, t: F64, q: F64, w: F64 | None, labels: list[str]) -> tuple[F64, F64, F64 | None]:
    """Records in time order: a record repeating the previous instant (segment boundaries) is
    dropped; time going backwards is refused."""
    d = np.diff(t)
    back = np.nonzero(d < -TIME_TOL_S)[0]
    if len(back):
        k = back[0] + 1
        raise AemError(f"{path}: record {k + 1} ({labels[k]}) is earlier than the record before it")
    keep = np.concatenate([[True], d > TIME_TOL_S])
    return t[keep], q[keep], None if w is None else w[keep]


def is_body_frame(name: str) -> bool:
    """True for a SANA spacecraft body frame name (SC_BODY_1, STARTRACKER_2, …)."""
    return name.strip().upper().startswith(BODY_FRAME_PREFIXES)


def body_attitude(aem: Aem) -> tuple[F64, F64 | None]:
    """The body attitude relative to the external frame (q_bi of astrosins) and the body rate in body
    axes: ``aem.q`` itself when REF_FRAME_B is the body, its inverse when REF_FRAME_A is."""
    if is_body_frame(aem.frame_a) and not is_body_frame(aem.frame_b):
        w = None if aem.omega_rad_s is None else -att.rotate(aem.q, aem.omega_rad_s)
        return att.conjugate(aem.q), w
    return aem.q, aem.omega_rad_s


def attitude_at(aem: Aem, t_s: F64) -> TruthData:
    """The body attitude of :func:`body_attitude` at the instants ``t_s`` inside the file's span:
    slerp between neighbouring records (the file's INTERPOLATION_METHOD is not applied, so records
    should be dense beside the motion), rates linearly (NaN without rates)."""
    q_rec, w_rec = body_attitude(aem)
    t_s = np.asarray(t_s, dtype=np.float64)
    t_s = t_s[(t_s >= aem.t[0] - TIME_TOL_S) & (t_s <= aem.t[-1] + TIME_TOL_S)]
    if len(aem) == 1:
        q = np.repeat(q_rec, len(t_s), axis=0)
        w = np.repeat(w_rec if w_rec is not None else np.full((1, 3), np.nan), len(t_s), axis=0)
        return TruthData(t_s, q, w)
    k = np.clip(np.searchsorted(aem.t, t_s, side="right") - 1, 0, len(aem) - 2)
    frac = np.clip((t_s - aem.t[k]) / (aem.t[k + 1] - aem.t[k]), 0.0, 1.0)
    qa, qb = q_rec[k], q_rec[k + 1]
    qb = np.where((np.sum(qa * qb, axis=1) < 0.0)[:, None], -qb, qb)
    step = att.to_rotvec(att.multiply(att.conjugate(qa), qb))
    q = att.multiply(qa, att.from_rotvec(frac[:, None] * step))
    if w_rec is None:
        w = np.full((len(t_s), 3), np.nan)
    else:
        w = np.column_stack([np.interp(t_s, aem.t, w_rec[:, j]) for j in range(3)])
    return TruthData(t_s, q, w)


def truth_on_gyro_clock(aem: Aem, gyro: GyroData) -> TruthData:
    """:func:`attitude_at` every gyro instant (and the start of the first increment): the estimate
    rows of every estimator fall on them (DESIGN.md §3), so each has a reference sample."""
    t = np.concatenate([[gyro.t[0] - gyro.tq_s], gyro.t])
    truth = attitude_at(aem, t)
    if len(truth) == 0:
        raise AemError(
            f"the AEM spans t = {aem.t[0]:.6g} … {aem.t[-1]:.6g} s on the telemetry clock, the gyro "
            f"{gyro.t[0]:.6g} … {gyro.t[-1]:.6g} s: no common time (is the telemetry epoch right?)"
        )
    return truth


def is_aem_file(path: str | Path) -> bool:
    """A CCSDS AEM (KVN) rather than a telemetry table: ``.aem``, or a file that starts so."""
    path = Path(path)
    if path.suffix.lower() == ".aem":
        return True
    try:
        with path.open(encoding="utf-8", errors="replace") as fh:
            return fh.read(64).lstrip().startswith("CCSDS_AEM_VERS")
    except OSError:
        return False


def with_aem_truth(tel: Telemetry, path: str | Path, epoch: str, known_bias: bool = True) -> Telemetry:
    """``tel`` with the attitude of the AEM ``path`` as its truth at every gyro instant, placed on
    the telemetry clock by ``epoch`` (the time of its t = 0). The route/maneuver plan comes from the
    measured gyro rate when the pass has none and the AEM has no rates. ``known_bias=False`` drops
    the simulated bias from ``meta`` (another tool's attitude says nothing of the gyro bias)."""
    from astrosins.compare import segments_from_truth

    if not epoch:
        raise AemError(
            f"{path}: an AEM has absolute times; give --epoch (the time of the telemetry's t = 0) "
            "or keep the meta.json of astrosins simulate beside the gyro file"
        )
    truth = truth_on_gyro_clock(read_aem(path, epoch=epoch), tel.gyro)
    segments = tel.segments
    if not segments and not np.all(np.isfinite(truth.omega)):
        rate = TruthData(tel.gyro.t, np.zeros((len(tel.gyro), 4)), tel.gyro.dtheta / tel.gyro.tq_s)
        segments = segments_from_truth(Telemetry(tel.gyro, tel.star, rate))
    meta = tel.meta if known_bias else replace(tel.meta, bias_rad_s=None)
    return Telemetry(tel.gyro, tel.star, truth, tel.star_heads, segments, meta)
