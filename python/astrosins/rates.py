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

#: A row time within this of a gyro time tag is that node (the binding's NODE_TOL_S) [s].
NODE_TOL_S = 1e-6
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


class StreamRates:
    """:func:`with_node_rate` over a stream, bit for bit: the gyro chunks pushed in order with the
    estimate rows their estimator completed, the rows given back once the increments their window
    needs are in (causal: at once, once a window's worth of the record is in; centred: h·Tq later),
    the rest at :meth:`finish`. It holds the last window of increments and the rows waiting.

    The rate at a node uses only the increments of its window (``NodeRate::rate_at``: the window
    shifted inside the record near its ends), so the window taken from a slice of the record gives
    the whole record's value when the slice holds the window and, near the record's end, the
    record's end."""

    def __init__(
        self,
        tq_s: float,
        calibration: Calibration | None = None,
        *,
        causal: bool,
        window: int | None = None,
        order: int = RATE_ORDER,
    ) -> None:
        self.tq_s = float(tq_s)
        self.cal = calibration
        self.causal = causal
        self.window = int(window if window is not None else window_for(self.tq_s, causal))
        self.order = order
        self.span = self.window - 1
        self.ahead = 0 if causal else self.span // 2
        self.t = np.zeros(0)
        self.d = np.zeros((0, 3))
        self.first = 0  # record index of the first increment held
        self.count = 0  # increments pushed
        self.t_start: float | None = None  # the record's first node (start of the first increment)
        self.waiting: list[EstimateData] = []

    def push(self, gyro: GyroData, rows: EstimateData | None = None) -> list[EstimateData]:
        """Adds the chunk's increments and ``rows`` (times up to its last node); the rows now ready."""
        if len(gyro):
            if self.t_start is None:
                self.t_start = float(gyro.t[0]) - self.tq_s
            self.t = np.concatenate([self.t, np.asarray(gyro.t, dtype=np.float64)])
            self.d = np.concatenate([self.d, np.asarray(gyro.dtheta, dtype=np.float64)])
            self.count += len(gyro)
        if rows is not None and len(rows):
            self.waiting.append(rows)
        return self._release(final=False)

    def finish(self) -> list[EstimateData]:
        """The rows left (the record ends with the increments pushed)."""
        return self._release(final=True)

    def _nodes(self, t: F64) -> np.ndarray:
        """Record node indices of the row times (by the gyro time tags held: gaps allowed)."""
        assert self.t_start is not None
        t = np.asarray(t, dtype=np.float64)
        k = self.first + np.searchsorted(self.t, t - NODE_TOL_S, side="left") + 1
        return np.where(np.abs(t - self.t_start) <= NODE_TOL_S, 0, k).astype(np.int64)

    def _release(self, *, final: bool) -> list[EstimateData]:
        out: list[EstimateData] = []
        while self.waiting:
            rows = self.waiting[0]
            if final:
                n = len(rows)
            elif self.count < self.span:  # the record may still be shorter than a window
                break
            else:
                n = int(np.searchsorted(self._nodes(rows.t) + self.ahead, self.count, side="right"))
            if n == 0:
                break
            ready = _take_rows(rows, slice(0, n))
            out.append(self._rated(ready))
            if n == len(rows):
                self.waiting.pop(0)
            else:
                self.waiting[0] = _take_rows(rows, slice(n, len(rows)))
        self._trim()
        return out

    def _rated(self, rows: EstimateData) -> EstimateData:
        cal = self.cal or Calibration()
        w = _native.node_rates(
            self.t, self.d, np.ascontiguousarray(rows.t, dtype=np.float64), tq_s=self.tq_s, window=self.window,
            rate_order=int(self.order), causal=self.causal, scale_error=float(cal.scale_error),
            misalignment_rad=[float(x) for x in cal.misalignment_rad],
        )  # fmt: skip
        return replace(rows, omega=np.asarray(w) + rows.bias)

    def _trim(self) -> None:
        """Keeps the increments a later row or the record's end may need (a window and one more
        before the next row's node, and the last window)."""
        if self.t_start is None:
            return
        nxt = int(self._nodes(self.waiting[0].t[:1])[0]) if self.waiting else self.count
        keep_from = max(0, min(nxt - self.span - 1, self.count - self.span - 1))
        drop = keep_from - self.first
        if drop > 0:
            self.t, self.d = self.t[drop:], self.d[drop:]
            self.first = keep_from


def _take_rows(est: EstimateData, rows: slice) -> EstimateData:
    quality = None if est.quality is None else est.quality[rows]
    return replace(est, t=est.t[rows], q=est.q[rows], omega=est.omega[rows], bias=est.bias[rows],
                   sigma=None if est.sigma is None else est.sigma[rows], quality=quality)  # fmt: skip
