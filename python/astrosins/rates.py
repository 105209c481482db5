"""Body rates of the estimate rows, like for like: one rate reconstruction for every estimator.

The rate of an estimate row is the calibrated gyro rate plus the estimator's b̂ (ω ≈ S^Δᵀ ω^g_m/(1 − m)
+ b̂, DESIGN.md §3), so what separates two estimators' rates is mostly how the gyro increments are
turned into a rate at the row time — its latency and its smoothing — not the filter. This module
gives every estimator the SINS's rate filter (``astrosins_core::sins::rate::NodeRate``: the
Savitzky–Golay derivative of the accumulated angle at the gyro nodes): **causal** (the window ends at
the row time: zero latency; the MEKF's rows, the SINS in real-time mode) or **centred** (zero phase,
latency h·Tq; the smoother's rows, the SINS in smoothed mode). Windows are chosen by measurement
(docs/baselines.md "Rates"): centred ≈ 0.5 s (the SINS's default), causal ≈ 0.75 s, order 3.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from astrosins import _native
from astrosins.telemetry import F64, Calibration, EstimateData, GyroData

#: Polynomial order of the rate over the window (an angle polynomial one degree higher).
RATE_ORDER = 3
#: Longest SG window of the core (``astrosins_core::filter::savgol::MAX_WINDOW``).
MAX_WINDOW = 33
#: Span of the centred window [s]: the SINS's default SG window (docs/sins.md, chosen by measurement).
CENTRED_SPAN_S = 0.5
#: Span of the causal window [s]: an end-point derivative is noisier than a centred one, so it needs
#: a longer window to stay at the raw gyro's noise (measured: order 3 over 0.75 s at 32 Hz gives
#: 0.71 ″/s on routes against the raw gyro's 0.72 ″/s, with no delay; docs/baselines.md "Rates").
CAUSAL_SPAN_S = 0.75


def window_for(tq_s: float, causal: bool) -> int:
    """The odd window closest to :data:`CAUSAL_SPAN_S` (causal) or :data:`CENTRED_SPAN_S` (centred)
    of samples of Tq, within 5 … :data:`MAX_WINDOW`."""
    n = round((CAUSAL_SPAN_S if causal else CENTRED_SPAN_S) / tq_s)
    w = n + 1 if n % 2 == 0 else n
    return max(5, min(MAX_WINDOW, w))


def gyro_rate_at(
    gyro: GyroData,
    t: F64,
    calibration: Calibration | None = None,
    *,
    causal: bool,
    window: int | None = None,
    order: int = RATE_ORDER,
) -> F64:
    """The calibrated gyro rate ω̂_raw [rad/s, body axes, no bias] at the instants ``t`` (gyro nodes:
    gyro time tags, or the start of the first increment), causal or centred (:func:`window_for`).
    A ``ValueError`` names a row of ``t`` that is not a gyro node."""
    cal = calibration or Calibration()
    tq = float(gyro.tq_s)
    return np.asarray(
        _native.node_rates(
            np.ascontiguousarray(gyro.t, dtype=np.float64),
            np.ascontiguousarray(gyro.dtheta, dtype=np.float64),
            np.ascontiguousarray(t, dtype=np.float64),
            tq_s=tq,
            window=int(window if window is not None else window_for(tq, causal)),
            rate_order=int(order),
            causal=causal,
            scale_error=float(cal.scale_error),
            misalignment_rad=[float(x) for x in cal.misalignment_rad],
        )
    )


def with_node_rate(
    est: EstimateData,
    gyro: GyroData,
    calibration: Calibration | None = None,
    *,
    causal: bool,
    window: int | None = None,
    order: int = RATE_ORDER,
) -> EstimateData:
    """``est`` with ω̂ = :func:`gyro_rate_at` (causal or centred) + the row's own b̂."""
    if len(est) == 0:
        return est
    w = gyro_rate_at(gyro, est.t, calibration, causal=causal, window=window, order=order)
    return replace(est, omega=w + est.bias)
