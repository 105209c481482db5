"""Every estimator as a stream: chunks of telemetry in, the estimate rows completed so far out
(bounded memory over a pass of any length; docs/telemetry.md "Long passes").

The numerics are the native streams (``_native.SinsStream``, ``_native.MekfStream``: the same code
as :func:`astrosins.sins.run_sins` and :func:`astrosins.baselines.run_mekf` on whole arrays, so a
pass fed in chunks gives the same rows bit for bit). This module adds what the whole-array entry
points do on the arrays: the star samples retimed onto the gyro clock for the MEKF and smoother
(:func:`astrosins.estimate.retime_star`, chunk by chunk, in the same order), the per-sample AS noise,
and the rows as :class:`~astrosins.telemetry.EstimateData` chunks.

Each stream's :meth:`push` takes a gyro chunk and the star samples up to ``star_until_s`` (every
sample with t ≤ it, and none later: the caller reads the star file up to there), and returns the
rows it completed; :meth:`finish` the last ones.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Any

import numpy as np

from astrosins import _native, baselines, estimate, rates, runreport, sins
from astrosins.telemetry import Calibration, EstimateData, GyroData, SensorNoise, StarData

#: Rows popped from the smoother at a time after its backward pass.
SMOOTHED_ROWS = 1 << 14


def _empty_star() -> StarData:
    return StarData(np.zeros(0), np.zeros((0, 4)), np.zeros(0, dtype=bool), np.zeros(0, dtype=np.int64))


def _concat_star(a: StarData, b: StarData) -> StarData:
    return StarData(
        np.concatenate([a.t, b.t]),
        np.concatenate([a.q, b.q]),
        np.concatenate([a.valid, b.valid]),
        np.concatenate([a.head, b.head]),
    )


def _take(s: StarData, rows: np.ndarray) -> StarData:
    return StarData(s.t[rows], s.q[rows], s.valid[rows], s.head[rows])


class Retimer:
    """:func:`astrosins.estimate.retime_star` (to the nearest gyro sample) over a stream, giving the
    star rows in the order of the whole-array call (time after retiming, file order for ties).

    A sample in the increment (t_{s−1}, t_s] is carried with increments s − 1, s, s + 1, so it waits
    until t_{s+1} has arrived (or the stream ends); retimed samples move by at most half a gyro
    interval, so one is released once no later sample can be retimed before it."""

    def __init__(self, tq_s: float, calibration: Calibration | None) -> None:
        self.tq_s = tq_s
        self.cal = calibration
        self.span_start: float | None = None
        self.tail = GyroData(np.zeros(0), np.zeros((0, 3)))
        self.waiting = _empty_star()
        self.waiting_idx = np.zeros(0, dtype=np.int64)
        self.ready = _empty_star()
        self.ready_idx = np.zeros(0, dtype=np.int64)
        self.n_star = 0
        self.n_gyro = 0
        self.retimed = 0

    def push(self, gyro: GyroData, star: StarData, star_until_s: float) -> tuple[StarData, float]:
        """The star rows now final (in order) and the time before which every later row falls after."""
        if self.span_start is None:
            self.span_start = float(gyro.t[0]) - self.tq_s
        self._add(star)
        window = GyroData(np.concatenate([self.tail.t, gyro.t]), np.concatenate([self.tail.dtheta, gyro.dtheta]))
        at_start = self.n_gyro == len(self.tail)  # the window starts with the record's first sample
        self.n_gyro += len(gyro)
        if len(window) >= 2:
            due = self.waiting.t <= window.t[-2]
            self._retime(window, due, at_start, float(window.t[-1]))
            self.tail = GyroData(window.t[-2:], window.dtheta[-2:])
        else:
            self.tail = window
        bound = min(float(self.waiting.t[0]) if len(self.waiting) else np.inf, star_until_s) - self.tq_s
        return self._release(bound), bound

    def finish(self, last_gyro_t: float) -> StarData:
        """Every row left (the record's end is known)."""
        if len(self.waiting) and self.span_start is not None and len(self.tail):
            at_start = self.n_gyro == len(self.tail)
            self._retime(self.tail, np.ones(len(self.waiting), dtype=bool), at_start, last_gyro_t, end=True)
        self.ready = _concat_star(self.ready, self.waiting)
        self.ready_idx = np.concatenate([self.ready_idx, self.waiting_idx])
        self.waiting, self.waiting_idx = _empty_star(), np.zeros(0, dtype=np.int64)
        return self._release(np.inf)

    def _add(self, star: StarData) -> None:
        self.waiting = _concat_star(self.waiting, star)
        self.waiting_idx = np.concatenate([self.waiting_idx, np.arange(self.n_star, self.n_star + len(star))])
        self.n_star += len(star)

    def _retime(self, window: GyroData, due: np.ndarray, at_start: bool, t_end: float, end: bool = False) -> None:
        if not due.any():
            return
        assert self.span_start is not None
        star = _take(self.waiting, due)
        nodes = np.concatenate([[self.span_start], window.t]) if at_start else window.t
        # Before the end of the record, a row still due has t ≤ the window's second-to-last sample.
        span_end = t_end if end else np.inf
        target, mask = estimate.retime_targets(nodes, (self.span_start, span_end), star, self.tq_s)
        if mask.any():
            cal = self.cal or Calibration()
            q = _native.retime_star(
                np.ascontiguousarray(window.t),
                np.ascontiguousarray(window.dtheta),
                np.ascontiguousarray(star.t),
                np.ascontiguousarray(star.q),
                np.ascontiguousarray(target),
                np.ascontiguousarray(mask),
                scale_error=cal.scale_error,
                misalignment_rad=[float(x) for x in cal.misalignment_rad],
                bias_rad_s=[0.0, 0.0, 0.0],
            )
            star = StarData(np.where(mask, target, star.t), q, star.valid, star.head)
            self.retimed += int(np.count_nonzero(mask))
        self.ready = _concat_star(self.ready, star)
        self.ready_idx = np.concatenate([self.ready_idx, self.waiting_idx[due]])
        self.waiting, self.waiting_idx = _take(self.waiting, ~due), self.waiting_idx[~due]

    def _release(self, bound: float) -> StarData:
        order = np.lexsort((self.ready_idx, self.ready.t))
        self.ready, self.ready_idx = _take(self.ready, order), self.ready_idx[order]
        n = int(np.searchsorted(self.ready.t, bound, side="left"))
        out = _take(self.ready, np.arange(n))
        keep = np.arange(n, len(self.ready))
        self.ready, self.ready_idx = _take(self.ready, keep), self.ready_idx[keep]
        return out


#: Forward MEKF rows held at most while the AS has not confirmed them (as the native SINS stream).
MAX_HELD_ROWS = 1 << 16


def _spans(out: dict[str, Any]) -> list[tuple[float, float]]:
    return [(float(a), float(b)) for a, b in out["spans"]]


class _Hold:
    """The forward MEKF's rows not yet settled (``settled_t`` of the native output): a later span
    of rows the filter cannot vouch for (a gross re-acquisition, a flat top recognised late) flags
    them before they are given out, so a streamed file carries the flags of the whole-array run."""

    def __init__(self) -> None:
        self.rows: list[EstimateData] = []
        self.spans: list[tuple[float, float]] = []
        self.released_t = -np.inf
        self.unflagged: tuple[float, float] | None = None

    def push(
        self, ready: list[EstimateData], settled_t: float, spans: list[tuple[float, float]], waiting_t: float
    ) -> list[EstimateData]:
        """Adds ``ready`` (rated rows) and the new ``spans``, flags the held rows in the spans, returns
        the rows settled; ``waiting_t``: the first row still waiting for its rate (+∞: none)."""
        self.rows += [r for r in ready if len(r)]
        self.spans += spans
        for a, b in spans:
            if a < self.released_t:
                late = (a, min(b, self.released_t))
                u = self.unflagged
                self.unflagged = late if u is None else (min(u[0], late[0]), max(u[1], late[1]))
        for r in self.rows:
            assert r.quality is not None
            for a, b in self.spans:
                r.quality[(r.t > a) & (r.t < b)] = False
        out: list[EstimateData] = []
        held = sum(len(r) for r in self.rows)
        while self.rows:
            r = self.rows[0]
            n = len(r) if held > MAX_HELD_ROWS else int(np.searchsorted(r.t, settled_t, side="right"))
            if n == 0:
                break
            out.append(rates._take_rows(r, slice(0, n)))
            self.released_t = float(r.t[n - 1])
            held -= n
            if n == len(r):
                self.rows.pop(0)
            else:
                self.rows[0] = rates._take_rows(r, slice(n, len(r)))
                break
        # Spans ending before every held row can flag nothing more.
        first = min(float(self.rows[0].t[0]) if self.rows else np.inf, waiting_t)
        self.spans = [sp for sp in self.spans if sp[1] >= first]
        return out

    def take_unflagged(self) -> tuple[float, float] | None:
        u, self.unflagged = self.unflagged, None
        return u


class SinsStream:
    """:func:`astrosins.sins.run_sins` as a stream (``tq_s``, ``to_s`` given: the whole-array call
    takes them from the data); ``method`` names the rows (``sins``, ``sins-paper``)."""

    def __init__(
        self,
        config: sins.SinsConfig,
        *,
        tq_s: float,
        to_s: float,
        noise: SensorNoise,
        calibration: Calibration | None,
        initial_quaternion: np.ndarray | None,
        method: str = "sins",
    ) -> None:
        kw = sins._native_kwargs(config, tq_s, to_s, noise, calibration or Calibration(), initial_quaternion)
        self.native = _native.sins_stream(**kw)
        self.method = method
        self.noise = noise
        self.tq_s = tq_s
        self.star_tol_s = 0.25 * tq_s
        self.rows = 0

    def push(self, gyro: GyroData, star: StarData, star_until_s: float) -> EstimateData:
        del star_until_s  # the native stream holds the samples ahead of the gyro itself
        valid = np.ascontiguousarray(star.valid, dtype=np.float64)
        # Each head's own (anisotropic) noise, as run_sins gives it.
        r = np.ascontiguousarray(self.noise.star_noise_rows(star)) if self.noise.star_heads and len(star) else None
        return self._rows(self.native.push(gyro.t, gyro.dtheta, star.t, star.q, valid, star_r_body=r))

    def finish(self, last_gyro_t: float) -> Iterator[EstimateData]:
        del last_gyro_t
        yield self._rows(self.native.finish())

    def counters(self) -> dict[str, float]:
        """The native counters and NIS sums (:func:`astrosins.sins.run_sins_with_counters`'s)."""
        return dict(self.native.counters())

    @property
    def unflagged(self) -> tuple[float, float] | None:
        """The span of rows already given that a gross re-acquisition showed wrong (not flagged)."""
        return self.native.unflagged

    def _rows(self, out: tuple[np.ndarray, ...]) -> EstimateData:
        t, q, w, b, _corrected, sig, quality = out
        self.rows += len(t)
        if len(sig):
            self.final_bias_sigma_rad_s = float(sig[-1, 1])
        return EstimateData(t, q, w, b, method=self.method, sigma=np.repeat(sig[:, :1], 3, axis=1), quality=quality)


class MekfStream:
    """:func:`astrosins.estimate.run` of ``mekf``, ``mekf-gated`` or ``smoother`` as a stream: the
    star rows retimed onto the gyro clock, the gyro rows held back until every star row that goes
    before them is known, the rows' ω̂ from the shared rate filter (:class:`astrosins.rates.StreamRates`:
    causal for the filter, centred for the smoother). The smoother's rows come after its backward
    pass, when the gyro chunks have gone: ``gyro_again`` gives them once more (the streamed file read
    again); without it the chunks pushed are kept in memory."""

    def __init__(
        self,
        method: str,
        config: baselines.MekfConfig,
        *,
        tq_s: float,
        tp_s: float,
        noise: SensorNoise,
        calibration: Calibration | None,
        initial_quaternion: np.ndarray | None = None,
        gyro_again: Callable[[], Iterable[GyroData]] | None = None,
    ) -> None:
        config.validate()
        self.smooth = method == "smoother"
        name = "smoother" if self.smooth else "mekf"
        self.method = name if config.max_update_rate_deg_s is None else f"{name}-gated"
        self.config, self.noise = config, noise
        cal = calibration or Calibration()
        self.native = baselines.mekf_stream(config, noise, cal, tq_s, tp_s, initial_quaternion, smooth=self.smooth)
        self.retimer = Retimer(tq_s, calibration)
        self.held = GyroData(np.zeros(0), np.zeros((0, 3)))
        self.tally = runreport.StarTally()
        self.rows = 0
        self.tq_s, self.cal = tq_s, calibration
        self.rates = rates.StreamRates(tq_s, calibration, causal=not self.smooth)
        self.gyro_again = gyro_again
        self.kept: list[GyroData] = []  # the smoother's chunks when they cannot be read again
        self.last_bias_sigma_rad_s: np.ndarray | None = None
        self.unflagged: tuple[float, float] | None = None
        # The forward MEKF's rows held until the AS confirms them (MAX_HELD_ROWS at most), and the
        # spans of rows it found it could not vouch for that may still reach them.
        self.hold = _Hold()

    @property
    def retimed(self) -> int:
        return self.retimer.retimed

    def push(self, gyro: GyroData, star: StarData, star_until_s: float) -> EstimateData:
        ready, bound = self.retimer.push(gyro, star, star_until_s)
        held = GyroData(np.concatenate([self.held.t, gyro.t]), np.concatenate([self.held.dtheta, gyro.dtheta]))
        # A gyro row goes in once every star row up to its time (+ the estimators' 1 µs) is known.
        n = int(np.searchsorted(held.t, bound - 2e-6, side="left"))
        self.held = GyroData(held.t[n:], held.dtheta[n:])
        return self._one(self._push(GyroData(held.t[:n], held.dtheta[:n]), ready))

    def _one(self, parts: list[EstimateData]) -> EstimateData:
        """The rows of ``parts`` as one chunk (none: an empty chunk of this method)."""
        if len(parts) == 1:
            return parts[0]
        if not parts:
            z = np.zeros((0, 3))
            return EstimateData(
                np.zeros(0), np.zeros((0, 4)), z, z, method=self.method, sigma=z, quality=np.zeros(0, dtype=bool)
            )
        cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
        quality = cat("quality") if all(p.quality is not None for p in parts) else None
        return EstimateData(cat("t"), cat("q"), cat("omega"), cat("bias"), method=self.method, sigma=cat("sigma"),
                            quality=quality)  # fmt: skip

    def finish(self, last_gyro_t: float) -> Iterator[EstimateData]:
        yield from self._push(self.held, self.retimer.finish(last_gyro_t))
        self.held = GyroData(np.zeros(0), np.zeros((0, 3)))
        out = self.native.finish()
        self._tally(out)
        if not self.smooth:
            yield from self.hold.push(self.rates.finish(), np.inf, _spans(out), np.inf)
            self._note_unflagged(self.hold.take_unflagged())
            return
        yield from self._smoothed_rows()

    def _smoothed_rows(self) -> Iterator[EstimateData]:
        """The smoother's rows after its backward pass, in time order, with the centred rate of the
        gyro read again alongside them."""
        gyro = iter(self.gyro_again() if self.gyro_again is not None else self.kept)
        self.kept = []
        while True:
            rows = self._rows(self.native.pop_smoothed(SMOOTHED_ROWS))
            if len(rows) == 0:
                break
            ready = self.rates.push(GyroData(np.zeros(0), np.zeros((0, 3))), rows)
            while self.rates.waiting:
                chunk = next(gyro, None)
                if chunk is None:
                    break
                ready += self.rates.push(chunk)
            yield from ready
        yield from self.rates.finish()

    def counters(self) -> dict[str, int]:
        """The native filter's counters (AS outcomes, gyro spikes, saturation, bridged gaps)."""
        return {str(k): int(v) for k, v in dict(self.native.counters()).items()}

    def _note_unflagged(self, span: tuple[float, float] | None) -> None:
        """Rows already given that the filter now cannot vouch for (a saturation recognised late, a
        gross re-acquisition contradicting them): not flagged in the file, warned in the report."""
        if span is not None:
            u = self.unflagged
            self.unflagged = span if u is None else (min(span[0], u[0]), max(span[1], u[1]))

    def _tally(self, out: dict[str, Any]) -> None:
        names = np.array([baselines._OUTCOMES.get(int(c), "unused") for c in out["outcome"]], dtype=object)
        self.tally.add(out["nis"], names)

    def _push(self, gyro: GyroData, star: StarData) -> list[EstimateData]:
        r = baselines.star_noise_for(star, self.config, self.noise)
        out = self.native.push(
            np.ascontiguousarray(gyro.t),
            np.ascontiguousarray(gyro.dtheta),
            np.ascontiguousarray(star.t),
            np.ascontiguousarray(star.q),
            np.ascontiguousarray(star.valid, dtype=bool),
            r,
        )
        self._tally(out)
        rows = self._rows(out)
        if self.smooth:  # rows after the backward pass; the gyro kept for their rates if not read again
            if self.gyro_again is None and len(gyro):
                self.kept.append(gyro)
            return []
        ready = self.rates.push(gyro, rows)
        released = self.hold.push(ready, float(out["settled_t"]), _spans(out), self._waiting_t())
        self._note_unflagged(self.hold.take_unflagged())
        return released

    def _waiting_t(self) -> float:
        w = self.rates.waiting
        return float(w[0].t[0]) if w and len(w[0]) else np.inf

    def _rows(self, out: dict[str, Any]) -> EstimateData:
        self.rows += len(out["t"])
        if len(out["t"]):
            self.last_bias_sigma_rad_s = np.asarray(out["sigma_bias"][-1], dtype=np.float64)
        return EstimateData(out["t"], out["q"], out["omega"], out["bias"], method=self.method, sigma=out["sigma"],
                            quality=np.asarray(out["quality"], dtype=bool))  # fmt: skip
