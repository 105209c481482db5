"""``astrosins estimate`` on files of any length in bounded memory: the telemetry read in chunks
(:mod:`astrosins.iostream`), every estimator fed as a stream (:mod:`astrosins.streams`), the estimate
rows written as they come, atomically (docs/telemetry.md "Long passes").

What the whole-array path takes from a whole file is taken from its first :data:`LEARN_ROWS` gyro
rows and the star rows up to their end (the *prefix*, the whole file when it is shorter): the noise
learned when no ``--config`` is given (:func:`astrosins.characterize.characterize`), the gyro period
Tq (median spacing), the AS period To and the output period Tp. On a file within the prefix every
result is that of :func:`astrosins.estimate.run` on the whole arrays; on a longer one, the same rows
as the whole-array run given that Tq, To and noise (tests/ut_streaming.py).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from astrosins import baselines, estimate, io, iostream, runreport, sins, streams
from astrosins.config import EstimatorConfig
from astrosins.iostream import CHUNK_ROWS, StarOrderError
from astrosins.telemetry import Calibration, GyroData, StarData

#: Gyro rows whose figures stand for the whole pass (2^18 = 68 min at 64 Hz, 2.3 h at 32 Hz,
#: 22 min at 200 Hz: 16 000 star samples at 4 Hz, far more than the noise and the periods need;
#: 8 MB as arrays, and the star-noise characterisation holds ≈ 100 bytes per gyro row while it runs).
LEARN_ROWS = 1 << 18
#: Star rows are read this many Tq beyond a gyro chunk's last time (≥ the SINS's Tq/4 and the
#: retiming's Tq/2 look-ahead).
STAR_LOOKAHEAD_TQ = 2.0


@dataclass
class StreamResult:
    """What a streamed run did: rows written, star samples retimed, the noise lines (where the noise
    came from), the star outcomes (MEKF, smoother) or event counters (SINS), the prefix length, the
    run report (:mod:`astrosins.runreport`, its data checks on the prefix)."""

    rows: int
    method: str
    retimed: int = 0
    noise_lines: list[str] = field(default_factory=list)
    star_outcomes: dict[str, int] = field(default_factory=dict)
    counters: dict[str, float] = field(default_factory=dict)
    learned_from_s: float = 0.0
    whole_in_prefix: bool = True
    report: runreport.RunReport | None = None


class StarFeed:
    """The star file as a time-ordered source: rows up to a time, read in chunks (or, for a file not
    in time order across heads, read whole and sorted as the whole-array estimators sort it)."""

    def __init__(self, path: Path | None, chunk_rows: int, whole: bool = False) -> None:
        self.path = path
        self.buffer = streams._empty_star()
        self.chunks: Iterator[StarData] = iter(())
        self.done = path is None
        self.valid_first_t: float | None = None
        self.valid_last_t: float | None = None
        self.total = self.n_valid = 0
        if path is not None and whole:
            s = io.read_star(path)
            order = np.argsort(s.t, kind="stable")
            self._note(s)
            self.buffer, self.done = streams._take(s, order), True
        elif path is not None:
            self.chunks = iostream.star_chunks(path, chunk_rows)

    def _note(self, s: StarData) -> None:
        """Counts and the first and last valid times (file order) for the clock check."""
        self.total += len(s)
        tv = s.t[s.valid]
        self.n_valid += len(tv)
        if len(tv):
            if self.valid_first_t is None:
                self.valid_first_t = float(tv[0])
            self.valid_last_t = float(tv[-1])

    def drain(self) -> Iterator[StarData]:
        """The rows not yet taken, chunk by chunk (read, checked, counted)."""
        if len(self.buffer):
            yield self.buffer
            self.buffer = streams._empty_star()
        while not self.done:
            chunk = next(self.chunks, None)
            if chunk is None:
                self.done = True
                return
            self._note(chunk)
            yield chunk

    def take_until(self, t_s: float) -> StarData:
        """Every row not yet taken with t ≤ ``t_s``."""
        while not self.done and (len(self.buffer) == 0 or self.buffer.t[-1] <= t_s):
            chunk = next(self.chunks, None)
            if chunk is None:
                self.done = True
                break
            self._note(chunk)
            self.buffer = streams._concat_star(self.buffer, chunk)
        n = int(np.searchsorted(self.buffer.t, t_s, side="right"))
        out = streams._take(self.buffer, np.arange(n))
        self.buffer = streams._take(self.buffer, np.arange(n, len(self.buffer)))
        return out


@dataclass
class Prefix:
    """The first gyro chunks (up to :data:`LEARN_ROWS` rows) with the star rows up to their end."""

    chunks: list[GyroData]
    gyro: GyroData
    star: StarData | None
    whole: bool


def _read_prefix(gyro_chunks: Iterator[GyroData], feed: StarFeed, learn_rows: int) -> Prefix:
    parts: list[GyroData] = []
    n = 0
    whole = False
    while n < learn_rows:
        c = next(gyro_chunks, None)
        if c is None:
            whole = True
            break
        parts.append(c)
        n += len(c)
    gyro = GyroData(np.concatenate([c.t for c in parts]), np.concatenate([c.dtheta for c in parts]))
    # The chunks are fed as views of the one copy of the prefix.
    bounds = np.cumsum([0] + [len(c) for c in parts])
    chunks = [GyroData(gyro.t[a:b], gyro.dtheta[a:b]) for a, b in itertools.pairwise(bounds)]
    del parts
    if feed.path is None:
        return Prefix(chunks, gyro, None, whole)
    # The star rows of the prefix (all of them when the gyro file ended in it, as the whole-array path).
    star = feed.take_until(np.inf if whole else float(gyro.t[-1]))
    feed.buffer = star if whole else streams._concat_star(star, feed.buffer)
    return Prefix(chunks, gyro, star, whole)


def _noise(prefix: Prefix, config_path: Path | None) -> tuple[EstimatorConfig, list[str], float]:
    from astrosins import config as cfg

    conf = cfg.load_config(config_path)
    if config_path is not None:
        return conf, [f"noise: from {config_path}"], 0.0
    from astrosins import characterize as ch_mod

    learned = ch_mod.characterize(prefix.gyro, prefix.star)
    line = ch_mod.summary_line(learned)
    span = float(prefix.gyro.t[-1] - prefix.gyro.t[0] + prefix.gyro.tq_s)
    if not prefix.whole:
        line = line.replace("learned from the telemetry", f"learned from the first {span:.0f} s of the telemetry", 1)
    # The guard rails of the learned noise travel as notes: the run report's first warnings.
    return cfg.EstimatorConfig(noise=learned.noise, source="learned", notes=tuple(learned.warnings)), [line], span


def _stream_for(
    method: str,
    prefix: Prefix,
    conf: EstimatorConfig,
    calibration: Calibration | None,
    q0: np.ndarray | None,
    gyro_again: Any = None,
) -> streams.SinsStream | streams.MekfStream:
    tq = float(prefix.gyro.tq_s)
    if method in estimate.SINS_METHODS:
        scfg = sins.SinsConfig.from_toml(conf.sins)
        if method == "sins-paper":
            scfg = sins.paper_config(prefix.gyro, prefix.star, scfg)
        tq_s = scfg.tq_s if scfg.tq_s is not None else tq
        to_s = scfg.to_s if scfg.to_s is not None else sins.infer_to_s(prefix.star, tq_s, scfg.integration)
        return streams.SinsStream(
            scfg, tq_s=tq_s, to_s=to_s, noise=conf.noise, calibration=calibration, initial_quaternion=q0,
            method=method,
        )  # fmt: skip
    if prefix.star is None:
        raise ValueError(f"--method {method} needs a star file (only the SINS propagates without one)")
    mcfg = estimate.mekf_config(method, conf)
    tp = mcfg.output_period_s or baselines.default_output_period_s(prefix.gyro, prefix.star)
    return streams.MekfStream(method, mcfg, tq_s=tq, tp_s=tp, noise=conf.noise, calibration=calibration,
                              gyro_again=gyro_again)  # fmt: skip


def estimate_files(
    method: str,
    gyro_path: Path,
    star_path: Path | None,
    out_path: Path,
    *,
    config_path: Path | None = None,
    calibration: Calibration | None = None,
    initial_quaternion: np.ndarray | None = None,
    epoch: str = "",
    chunk_rows: int = CHUNK_ROWS,
    learn_rows: int = LEARN_ROWS,
) -> StreamResult:
    """Reads ``gyro_path`` (and ``star_path``) in chunks, runs ``method`` and writes ``out_path``
    (atomically); bad input raises ``ValueError`` naming the file, row and column (a gyro gap:
    ``file: gyro row N …``). A star file not in time order across heads is read whole instead."""
    if method not in estimate.METHODS:
        raise ValueError(f"unknown method {method!r} (choose from {', '.join(estimate.METHODS)})")
    try:
        return _run(method, gyro_path, star_path, out_path, config_path, calibration, initial_quaternion, epoch,
                    chunk_rows, learn_rows, star_whole=False)  # fmt: skip
    except StarOrderError:
        return _run(method, gyro_path, star_path, out_path, config_path, calibration, initial_quaternion, epoch,
                    chunk_rows, learn_rows, star_whole=True)  # fmt: skip


def _run(
    method: str,
    gyro_path: Path,
    star_path: Path | None,
    out_path: Path,
    config_path: Path | None,
    calibration: Calibration | None,
    q0: np.ndarray | None,
    epoch: str,
    chunk_rows: int,
    learn_rows: int,
    *,
    star_whole: bool,
) -> StreamResult:
    gyro_chunks = iostream.gyro_chunks(gyro_path, chunk_rows)
    feed = StarFeed(star_path, chunk_rows, whole=star_whole)
    prefix = _read_prefix(gyro_chunks, feed, learn_rows)
    # Seconds, not ms or µs (the periods of the first stretch, as the whole-file readers check them).
    io.check_gyro_time_unit(gyro_path, prefix.gyro.t)
    if prefix.star is not None and star_path is not None:
        io.check_star_time_unit(star_path, prefix.star)
    if prefix.whole and prefix.star is not None and star_path is not None:
        io.check_same_clock(prefix.gyro, prefix.star, gyro_path, star_path)
    conf, noise_lines, learned_s = _noise(prefix, config_path)
    stream = _stream_for(method, prefix, conf, calibration, q0, lambda: iostream.gyro_chunks(gyro_path, chunk_rows))
    counts = runreport.PassCounts()
    margin = STAR_LOOKAHEAD_TQ * float(prefix.gyro.tq_s)
    t0 = float(prefix.gyro.t[0]) - float(prefix.gyro.tq_s)
    clock = _ClockCheck(t0)
    rest = prefix.whole or star_path is None
    # A constant tag offset (learned by characterize): the tags corrected as they are read, so every
    # chunk brings the samples up to its last gyro time on the gyro clock.
    offset = float(conf.noise.star_time_offset_s)
    with iostream.EstimateWriter(out_path, method=stream.method, epoch=epoch) as writer:
        last_t = t0
        last_bias: tuple[float, float, float] | None = None
        for chunk in _chain(prefix.chunks, gyro_chunks):
            until = float(chunk.t[-1]) + margin
            star = feed.take_until(until - offset) if star_path is not None else streams._empty_star()
            clock.note(star)
            star = star.shifted(offset)
            est = stream.push(chunk, star, until)
            writer.write(est)
            counts.add_estimate(est)
            counts.gyro_rows += len(chunk)
            last_bias = runreport.last_bias(est) if len(est) else last_bias
            last_t = float(chunk.t[-1])
        if star_path is not None:
            for star in feed.drain():  # rows after the gyro span: read (checked), not used
                clock.note(star)
            if not rest:
                clock.check(last_t, feed, gyro_path, star_path)
        for est in stream.finish(last_t):
            writer.write(est)
            counts.add_estimate(est)
            last_bias = runreport.last_bias(est) if len(est) else last_bias
        if stream.rows == 0 and method in estimate.SINS_METHODS:
            raise ValueError(
                f"SINS produced no estimate: no valid AS sample ({feed.n_valid} valid of {feed.total}) within the "
                f"gyro data (t = {t0:.6g} … {last_t:.6g} s), and no initial_quaternion was given"
            )
    result = StreamResult(
        stream.rows, stream.method, noise_lines=noise_lines, learned_from_s=learned_s, whole_in_prefix=prefix.whole
    )
    counts.star_rows, counts.star_valid = feed.total, feed.n_valid
    if isinstance(stream, streams.MekfStream):
        result.retimed, result.star_outcomes = stream.retimed, dict(stream.tally.outcomes)
        result.counters = dict(stream.counters())
        outcome = runreport.mekf_outcome(stream.tally, counts.gyro_rows, last_bias, stream.last_bias_sigma_rad_s)
    else:
        result.counters = stream.counters()
        result.counters["final_bias_sigma_rad_s"] = getattr(stream, "final_bias_sigma_rad_s", float("nan"))
        outcome = runreport.sins_outcome(result.counters, last_bias)
    result.report = runreport.build(
        method, counts, prefix.gyro, prefix.star, outcome, noise=conf.noise, noise_source=conf.source,
        calibration=calibration, retimed=result.retimed, notes=conf.notes + _unflagged_notes(method, stream),
    )  # fmt: skip
    return result


def _unflagged_notes(method: str, stream: streams.SinsStream | streams.MekfStream) -> tuple[str, ...]:
    """A warning for rows written before the estimator found it could not vouch for them (their
    quality column says 1): a saturation recognised late, a gross re-acquisition contradicting them."""
    span = stream.unflagged
    if span is None:
        return ()
    a, b = span
    return (
        f"{method}: the estimate rows from t = {a:.6g} to {b:.6g} s were written before the estimator found "
        "it could not vouch for them (a gyro saturation recognised late, or a re-acquisition of the attitude "
        "contradicting them): their quality column says 1 — do not use them",
    )


def _chain(first: list[GyroData], rest: Iterator[GyroData]) -> Iterator[GyroData]:
    while first:
        yield first.pop(0)  # released as it is fed
    yield from rest


class _ClockCheck:
    """:func:`astrosins.io.check_same_clock` over a stream: a valid star time within the gyro span."""

    def __init__(self, t0: float) -> None:
        self.t0 = t0
        self.first_inside: float | None = None  # the earliest valid star time ≥ t0

    def note(self, star: StarData) -> None:
        tv = star.t[star.valid & (star.t >= self.t0)]
        if len(tv) and self.first_inside is None:
            self.first_inside = float(tv.min())

    def check(self, t1: float, feed: StarFeed, gyro_path: Any, star_path: Any) -> None:
        if feed.valid_first_t is None or (self.first_inside is not None and self.first_inside <= t1):
            return
        first, last = feed.valid_first_t, feed.valid_last_t if feed.valid_last_t is not None else feed.valid_first_t
        raise io.clock_error(gyro_path, star_path, (self.t0, t1), (first, last))
