"""Error metrics of an estimate against truth (simulation), shared by every comparison and test.

Errors follow DESIGN.md §2: the attitude error of Λ̂ against Λ is the rotation vector of Λ̃ ∘ Λ̂
(body axes), reported in arcsec; rate and bias errors are estimate minus truth, in arcsec/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from astrosins import attitude as att
from astrosins.telemetry import F64, EstimateData, Segment, Telemetry, TruthData
from astrosins.units import ARCSEC_PER_RAD

# Time tags of two streams on one clock agree to float rounding of t = k·Tq (≪ 1 µs).
TIME_MATCH_TOL_S = 1e-6


def match_times(t_a: F64, t_b: F64, tol_s: float = TIME_MATCH_TOL_S) -> tuple[np.ndarray, np.ndarray]:
    """Indices (ia, ib) of the samples of ``t_a`` that have a sample of ``t_b`` within ``tol_s``."""
    idx = np.clip(np.searchsorted(t_b, t_a), 1, max(len(t_b) - 1, 1))
    left = np.abs(t_b[idx - 1] - t_a)
    right = np.abs(t_b[np.minimum(idx, len(t_b) - 1)] - t_a)
    ib = np.where(left <= right, idx - 1, idx)
    ok = np.abs(t_b[ib] - t_a) <= tol_s
    return np.nonzero(ok)[0], ib[ok]


@dataclass(frozen=True)
class Errors:
    """Errors of an estimate at the times it shares with the truth."""

    t: F64
    attitude_arcsec: F64  # (N, 3) rotation vector of Λ̃_true ∘ Λ̂, body axes
    rate_arcsec_s: F64  # (N, 3) ω̂ − ω
    bias_arcsec_s: F64 | None  # (N, 3) b̂ − b^g (None without a known true bias)


def errors(est: EstimateData, truth: TruthData, bias_true_rad_s: F64 | None = None) -> Errors:
    """Attitude, rate and bias errors of ``est`` at the instants it shares with ``truth``.

    ``bias_true_rad_s``: the true b^g, either constant (3,) or one row per estimate row (N_est, 3)
    (see :func:`true_bias_at`)."""
    ie, it = match_times(est.t, truth.t)
    if len(ie) == 0:
        raise ValueError("estimate and truth share no time tag: are they on the same clock?")
    e_att = att.attitude_error(truth.q[it], est.q[ie]) * ARCSEC_PER_RAD
    e_rate = (est.omega[ie] - truth.omega[it]) * ARCSEC_PER_RAD
    e_bias = None
    if bias_true_rad_s is not None:
        b = np.asarray(bias_true_rad_s, dtype=np.float64)
        b = np.broadcast_to(b, est.bias.shape)[ie] if b.ndim == 1 else b[ie]
        e_bias = (est.bias[ie] - b) * ARCSEC_PER_RAD
    return Errors(est.t[ie], e_att, e_rate, e_bias)


def segment_mask(t: F64, segments: list[Segment], kind: str) -> np.ndarray:
    """True where ``t`` lies inside a segment of the given kind (``"route"`` or ``"maneuver"``)."""
    mask = np.zeros(len(t), dtype=bool)
    last = max((s.t1 for s in segments), default=0.0)
    for s in segments:
        if s.kind == kind:
            upper = t <= s.t1 if s.t1 == last else t < s.t1
            mask |= (t >= s.t0) & upper
    return mask


def rms(x: F64, axis: int | None = 0) -> F64:
    """Root mean square (per column by default); NaN for no samples."""
    if x.size == 0:
        return np.full(x.shape[1] if x.ndim == 2 and axis == 0 else (), np.nan)
    return np.sqrt(np.mean(np.square(x), axis=axis))


def rms_norm(x: F64) -> float:
    """RMS of the vector norm of the rows of ``x``."""
    return float(np.sqrt(np.mean(np.sum(np.square(x), axis=1)))) if len(x) else float("nan")


def bias_settling_time(t: F64, bias_err: F64, bias_true: F64, rel_tol: float = 0.05) -> float:
    """First time after which |b̂ − b| ≤ ``rel_tol``·|b| at every later sample (inf if never)."""
    scale = float(np.linalg.norm(bias_true))
    bad = np.linalg.norm(bias_err, axis=1) > rel_tol * scale
    if not bad.any():
        return float(t[0])
    last_bad = int(np.nonzero(bad)[0][-1])
    return float(t[last_bad + 1]) if last_bad + 1 < len(t) else float("inf")


def true_bias_at(tel: Telemetry, t: F64) -> F64:
    """The true b^g [rad/s] at the instants ``t``, (N, 3): the simulator's per-increment bias
    (``meta.bias_truth_rad_s``, on the gyro clock) when it random-walks, else the constant b(0)."""
    tel.meta.require("bias_rad_s", what="the true bias")
    b0 = np.asarray(tel.meta.bias_rad_s, dtype=np.float64)
    bt = tel.meta.bias_truth_rad_s
    if bt is None:
        return np.tile(b0, (len(t), 1))
    bt = np.asarray(bt, dtype=np.float64)
    it, ig = match_times(t, tel.gyro.t)
    out = np.tile(b0, (len(t), 1))
    out[it] = bt[ig]
    return out


def summary(est: EstimateData, tel: Telemetry, bias_from_s: float = 60.0) -> dict[str, float]:
    """Headline figures of one estimate on a simulated pass (keys name their unit)."""
    if tel.truth is None:
        raise ValueError("summary needs truth (a simulated pass)")
    b_true = true_bias_at(tel, est.t)
    err = errors(est, tel.truth, b_true)
    route = segment_mask(err.t, tel.segments, "route")
    man = segment_mask(err.t, tel.segments, "maneuver")
    out: dict[str, float] = {
        "att_rms_route_arcsec": rms_norm(err.attitude_arcsec[route]),
        "att_rms_maneuver_arcsec": rms_norm(err.attitude_arcsec[man]),
        "att_max_arcsec": float(np.max(np.linalg.norm(err.attitude_arcsec, axis=1))),
        "rate_rms_route_arcsec_s": rms_norm(err.rate_arcsec_s[route]),
        "rate_rms_maneuver_arcsec_s": rms_norm(err.rate_arcsec_s[man]),
    }
    if err.bias_arcsec_s is not None:
        b_arcsec = np.asarray(tel.meta.bias_rad_s, dtype=np.float64) * ARCSEC_PER_RAD  # |b(0)| sets the scale
        after = err.t >= bias_from_s
        out["bias_settle_5pct_s"] = bias_settling_time(err.t, err.bias_arcsec_s, b_arcsec, 0.05)
        out["bias_rms_rel_pct"] = 100.0 * rms_norm(err.bias_arcsec_s[after]) / float(np.linalg.norm(b_arcsec))
    return out
