"""Streamed estimation (astrosins.streams, astrosins.streaming) against the whole-array entry points:
the same rows bit for bit — the native streams run the same arithmetic whatever the chunks — with
chunk boundaries at every awkward place (one-row chunks, just before, at and after a star sample's
gyro time, a gap across two chunks, star samples off the gyro clock from two heads), file to file
through ``astrosins estimate``, and the memory of a half-hour pass bounded."""

from __future__ import annotations

import itertools
import subprocess
import sys
import tracemalloc
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from astrosins import baselines, characterize, csvtext, estimate, io, simulate, sins, streaming, streams
from astrosins.baselines import merge_heads
from astrosins.cli import app
from astrosins.config import EstimatorConfig, noise_from_telemetry
from astrosins.telemetry import EstimateData, GyroData, StarData, Telemetry

runner = CliRunner()
METHODS = ("sins", "mekf", "mekf-gated", "smoother")
#: Off-clock offset of the second head's time tags [Tq]: between two gyro samples, nearer the later.
OFF_CLOCK_TQ = 0.6
#: A 24-minute pass at 64 Hz (92 160 gyro rows) against a 4-minute one through the streamed path:
#: the Python-side peak (tracemalloc: numpy and every Python object) may not grow with the
#: duration. The gyro rows as arrays (t and the increments, 32 bytes a row) would add 2.5 MB over
#: the extra 20 min; 1 MB allows for where the peak falls (a text block, a chunk being converted).
PEAK_GROWTH_MB = 1.0
#: Rows per chunk and prefix rows of the memory tests (fewer than both passes hold, star rows too).
CHUNK, LEARN = 512, 8192
#: The same in a separate process by its resident-set peak, the native memory included (the
#: smoother's instants: 4800 more AS samples × 632 bytes = 3 MB). The per-gyro-sample smoother of
#: before held ≈ 1 KB per sample: 79 MB more.
RSS_GROWTH_MB = 25.0


@cache
def agile() -> Telemetry:
    return simulate.simulate("agile", seed=3)


@cache
def two_heads_off_clock() -> StarData:
    """Head 0 on the gyro clock, head 1 tagged OFF_CLOCK_TQ·Tq later (an exposure instant), merged."""
    tel = agile()
    h0, h1 = tel.star_heads[0], tel.star_heads[1]
    shifted = StarData(h1.t + OFF_CLOCK_TQ * tel.gyro.tq_s, h1.q, h1.valid, h1.head)
    return merge_heads([h0, shifted])


def _take(s: StarData, a: int, b: int) -> StarData:
    return StarData(s.t[a:b], s.q[a:b], s.valid[a:b], s.head[a:b])


def _concat(parts: list[EstimateData]) -> EstimateData:
    first = parts[0]
    cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
    quality = cat("quality") if first.quality is not None else None
    return EstimateData(cat("t"), cat("q"), cat("omega"), cat("bias"), first.method, cat("sigma"), quality=quality)


def feed(
    stream: streams.SinsStream | streams.MekfStream, gyro: GyroData, star: StarData, cuts: list[int]
) -> EstimateData:
    """A stream driven as :func:`astrosins.streaming.estimate_files` drives it, cut at ``cuts``."""
    margin = streaming.STAR_LOOKAHEAD_TQ * gyro.tq_s
    edges = [0, *sorted({c for c in cuts if 0 < c < len(gyro)}), len(gyro)]
    parts, j = [], 0
    for a, b in itertools.pairwise(edges):
        chunk = GyroData(gyro.t[a:b], gyro.dtheta[a:b])
        until = float(chunk.t[-1]) + margin
        k = int(np.searchsorted(star.t, until, side="right"))
        parts.append(stream.push(chunk, _take(star, j, k), until))
        j = k
    parts.extend(stream.finish(float(gyro.t[-1])))
    return _concat(parts)


def awkward_cuts(gyro: GyroData, star: StarData) -> list[int]:
    """One-row chunks at the start; around the gyro times of a few star samples; and at random."""
    cuts = [1, 2, 3]
    for tau in star.t[[2, 9, 40, 41, 200, len(star) // 2]]:
        g = int(np.searchsorted(gyro.t, tau))
        cuts += [g - 1, g, g + 1, g + 2]
    cuts += list(np.random.default_rng(5).integers(4, len(gyro) - 1, size=25))
    return cuts


def stream_for(
    method: str, gyro: GyroData, star: StarData, conf: EstimatorConfig
) -> streams.SinsStream | streams.MekfStream:
    if method == "sins":
        cfg = sins.SinsConfig.from_toml(conf.sins)
        tq = gyro.tq_s
        return streams.SinsStream(
            cfg, tq_s=tq, to_s=sins.infer_to_s(star, tq, cfg.integration), noise=conf.noise, calibration=None,
            initial_quaternion=None,
        )  # fmt: skip
    tp = baselines.default_output_period_s(gyro, star)
    mcfg = estimate.mekf_config(method, conf)
    return streams.MekfStream(method, mcfg, tq_s=gyro.tq_s, tp_s=tp, noise=conf.noise, calibration=None)


def assert_same_rows(a: EstimateData, b: EstimateData, what: str) -> None:
    assert a.method == b.method, what
    for name in ("t", "q", "omega", "bias", "sigma", "quality"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), f"{what}: {name}"
        if x is not None:
            assert np.array_equal(x, y), (
                f"{what}: {name} differs (at {np.nonzero(x != y)[0][:5] if x.shape == y.shape else x.shape})"
            )


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("stars", ["combined", "two heads off clock"])
def test_streamed_rows_are_the_whole_array_rows_bit_for_bit(method: str, stars: str) -> None:
    tel = agile()
    star = tel.star if stars == "combined" else two_heads_off_clock()
    conf = EstimatorConfig(noise=noise_from_telemetry(tel))
    info: dict[str, object] = {}
    whole = estimate.run(method, tel.gyro, star, config=conf, info=info)
    stream = stream_for(method, tel.gyro, star, conf)
    streamed = feed(stream, tel.gyro, star, awkward_cuts(tel.gyro, star))
    assert len(whole) > 1000
    assert_same_rows(streamed, whole, f"{method}, {stars}")
    if isinstance(stream, streams.MekfStream):
        assert stream.retimed == info["retimed"]
        assert (stream.retimed > 1000) == (stars != "combined")


@pytest.mark.parametrize("method", ["sins", "mekf"])
def test_a_gap_across_two_chunks(method: str) -> None:
    # Rows lost across a chunk boundary: the SINS fills a short gap and restarts after a long one,
    # the MEKF bridges both (rows flagged until the attitude is re-acquired), as on the whole arrays.
    tel = agile()
    conf = EstimatorConfig(noise=noise_from_telemetry(tel))
    keep = np.ones(len(tel.gyro), dtype=bool)
    keep[5000:5003] = False  # 3 increments: filled by rate hold
    keep[12000:12040] = False  # 40 increments (0.6 s > To): a restart
    gyro = GyroData(tel.gyro.t[keep], tel.gyro.dtheta[keep])
    cuts = [4999, 5000, 5001, 11999, 12000, 12001, 7000]
    whole = estimate.run(method, gyro, tel.star, config=conf)
    assert_same_rows(feed(stream_for(method, gyro, tel.star, conf), gyro, tel.star, cuts), whole, f"{method} with gaps")
    if method == "mekf":
        assert whole.quality is not None
        first_after = int(np.searchsorted(whole.t, gyro.t[11999], side="right"))
        assert not whole.quality[first_after], "the first row after the gap is flagged (attitude not re-acquired)"
        assert whole.quality[-100:].all(), "re-acquired by the end"


@pytest.fixture(scope="module")
def tel_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("stream")
    tel = agile()
    out = {}
    for fmt in ("csv", "parquet"):
        io.write_gyro(d / f"gyro.{fmt}", tel.gyro)
        io.write_star(d / f"star.{fmt}", two_heads_off_clock())
        out[fmt] = d
    return out


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_estimate_files_write_the_whole_array_file(
    tel_files: dict[str, Path], tmp_path: Path, method: str, fmt: str
) -> None:
    # The file as `estimate` wrote it from whole arrays before: the noise learned from the whole
    # pass (it fits in the prefix), rows written in chunks of 333, byte for byte for CSV.
    d = tel_files[fmt]
    g, s = io.read_gyro(d / f"gyro.{fmt}"), io.read_star(d / f"star.{fmt}")
    conf = EstimatorConfig(noise=characterize.characterize(g, s).noise)
    ref = tmp_path / f"whole.{fmt}"
    io.write_estimate(ref, estimate.run(method, g, s, config=conf))
    out = tmp_path / f"streamed.{fmt}"
    res = streaming.estimate_files(method, d / f"gyro.{fmt}", d / f"star.{fmt}", out, chunk_rows=333)
    assert res.whole_in_prefix and res.rows == len(io.read_estimate(ref))
    if fmt == "csv":
        assert out.read_bytes() == ref.read_bytes()
    else:
        assert_same_rows(io.read_estimate(out), io.read_estimate(ref), method)
    cli_out = tmp_path / f"cli.{fmt}"
    r = runner.invoke(app, ["estimate", "--gyro", str(d / f"gyro.{fmt}"), "--star", str(d / f"star.{fmt}"),
                            "--method", method, "--out", str(cli_out)])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert_same_rows(io.read_estimate(cli_out), io.read_estimate(ref), f"cli {method}")


@pytest.mark.parametrize("method", ["sins", "smoother"])
def test_beyond_the_prefix_the_noise_and_periods_come_from_it(
    tel_files: dict[str, Path], tmp_path: Path, method: str
) -> None:
    # A file longer than the prefix: the rows are those of the whole-array run given the noise,
    # Tq and To of the prefix (here the first 4000 gyro rows, 62.5 s).
    d = tel_files["csv"]
    g, s = io.read_gyro(d / "gyro.csv"), io.read_star(d / "star.csv")
    n = 4000
    pg = GyroData(g.t[:n], g.dtheta[:n])
    ps = _take(s, 0, int(np.searchsorted(s.t, pg.t[-1], side="right")))
    # The whole-array run told the prefix's figures (the two heads' spacings make To depend on the span).
    to_s = sins.infer_to_s(ps, pg.tq_s)
    tp_s = baselines.default_output_period_s(pg, ps)
    noise = characterize.characterize(pg, ps).noise
    conf = EstimatorConfig(noise=noise, sins={"to_s": to_s}, mekf={"output_period_s": tp_s})
    assert to_s != sins.infer_to_s(s, g.tq_s)
    out = tmp_path / "streamed.csv"
    res = streaming.estimate_files(method, d / "gyro.csv", d / "star.csv", out, chunk_rows=1000, learn_rows=n)
    assert not res.whole_in_prefix and res.learned_from_s == pytest.approx(62.5)
    assert "learned from the first 62 s of the telemetry" in res.noise_lines[-1]
    ref = tmp_path / "whole.csv"
    io.write_estimate(ref, estimate.run(method, g, s, config=conf))
    assert out.read_bytes() == ref.read_bytes()


@pytest.mark.parametrize("method", ["mekf", "smoother"])
def test_a_clock_not_starting_at_zero(tmp_path: Path, method: str) -> None:
    # Mission time 1000.1 s (not a multiple of Tp): rows on t_0 − Tq + k·Tp, as many as from t = 0,
    # the same estimates to the rounding of the time tags.
    tel = agile()
    for offset, name in ((0.0, "zero"), (1000.1, "mission")):
        io.write_gyro(tmp_path / f"gyro_{name}.csv", GyroData(tel.gyro.t + offset, tel.gyro.dtheta))
        io.write_star(
            tmp_path / f"star_{name}.csv", StarData(tel.star.t + offset, tel.star.q, tel.star.valid, tel.star.head)
        )
        r = runner.invoke(app, ["estimate", "--gyro", str(tmp_path / f"gyro_{name}.csv"), "--star",
                                str(tmp_path / f"star_{name}.csv"), "--method", method, "--out",
                                str(tmp_path / f"est_{name}.csv")])  # fmt: skip
        assert r.exit_code == 0, r.output
    e0, e1 = io.read_estimate(tmp_path / "est_zero.csv"), io.read_estimate(tmp_path / "est_mission.csv")
    assert len(e1) == len(e0) > 2000
    assert np.allclose(e1.t - 1000.1, e0.t, atol=1e-9, rtol=0)
    from astrosins.attitude import attitude_error
    from astrosins.units import ARCSEC_PER_RAD

    err = np.linalg.norm(attitude_error(e0.q, e1.q), axis=1) * ARCSEC_PER_RAD
    assert err.max() < 1e-3, err.max()


# ------------------------------------------------------------------------------ memory


@cache
def _long_pass_files(root: Path) -> dict[int, Path]:
    """The paper's plan at 64 Hz repeated over 24 min, and its first 4 min, as CSV and Parquet."""
    text = simulate.repeated_scenario("paper", 1440.0)
    tel = simulate.simulate(text, overrides={"timing.tq_s": 0.015625, "gyro.noise_arcsec_per_increment": 0.0092})
    out = {}
    for minutes in (4, 24):
        d = root / f"{minutes}min"
        d.mkdir()
        n = int(minutes * 60 * 64)
        m = int(np.searchsorted(tel.star.t, tel.gyro.t[n - 1], side="right"))
        for fmt in ("csv", "parquet"):
            io.write_gyro(d / f"gyro.{fmt}", GyroData(tel.gyro.t[:n], tel.gyro.dtheta[:n]))
            io.write_star(d / f"star.{fmt}", _take(tel.star, 0, m))
        out[minutes] = d
    return out


@pytest.fixture(scope="module")
def long_pass(tmp_path_factory: pytest.TempPathFactory) -> dict[int, Path]:
    return _long_pass_files(tmp_path_factory.mktemp("long"))


def _traced_peak_mb(method: str, d: Path, fmt: str, out: Path) -> float:
    tracemalloc.start()
    try:
        streaming.estimate_files(
            method, d / f"gyro.{fmt}", d / f"star.{fmt}", out, chunk_rows=CHUNK, learn_rows=LEARN
        )  # fmt: skip
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize(("method", "fmt"), [("sins", "csv"), ("sins", "parquet"), ("mekf", "parquet"),
                                             ("smoother", "parquet")])  # fmt: skip
def test_python_memory_does_not_grow_with_the_pass(
    long_pass: dict[int, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, method: str, fmt: str
) -> None:
    # Buffers smaller than both files (text blocks, chunks, prefix), so that only what grows with
    # the pass could differ.
    monkeypatch.setattr(csvtext, "BLOCK_BYTES", 1 << 16)
    d = long_pass[4]
    streaming.estimate_files(method, d / f"gyro.{fmt}", d / f"star.{fmt}", tmp_path / "warm.csv")  # imports
    short = _traced_peak_mb(method, long_pass[4], fmt, tmp_path / "short.csv")
    long = _traced_peak_mb(method, long_pass[24], fmt, tmp_path / "long.csv")
    assert long - short < PEAK_GROWTH_MB, f"{method}: {short:.2f} MB for 4 min, {long:.2f} MB for 24 min"
    assert len(io.read_estimate(tmp_path / "long.csv")) >= 5700


_CHILD = """
import resource, sys
from pathlib import Path
from astrosins import streaming
d = Path(sys.argv[1])
streaming.estimate_files("smoother", d / "gyro.parquet", d / "star.parquet", Path(sys.argv[2]))
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def test_process_memory_of_the_smoother_does_not_grow_with_gyro_samples(
    long_pass: dict[int, Path], tmp_path: Path
) -> None:
    # The whole process (the native smoother's instants included), 4 min against 24 min.
    peaks = []
    for minutes in (4, 24):
        r = subprocess.run([sys.executable, "-c", _CHILD, str(long_pass[minutes]), str(tmp_path / f"{minutes}.csv")],
                           capture_output=True, text=True, check=True)  # fmt: skip
        peaks.append(int(r.stdout.split()[-1]) / 1024)  # ru_maxrss is in KiB on Linux
    assert peaks[1] - peaks[0] < RSS_GROWTH_MB, peaks


@pytest.mark.parametrize("method", ["sins", "mekf", "smoother"])
def test_flags_set_after_the_fact_reach_the_streamed_rows(method: str) -> None:
    # A misidentified start (the first 2 s of star samples one 20° rotation off): the re-acquisition
    # from the good samples flags the rows before it — rows a stream has already completed. The
    # streams hold their rows until the star tracker confirms them, so the streamed flags are the
    # whole-array ones bit for bit, in one-row chunks around the re-acquisition too.
    import fault_injection as fi

    tel = simulate.simulate("agile", seed=1)  # not a seed whose quantized increments look saturated
    f = fi.misidentified_start(tel, np.random.default_rng(11))
    conf = EstimatorConfig(noise=noise_from_telemetry(tel))
    whole = estimate.run(method, f.gyro, f.star, config=conf)
    assert whole.quality is not None
    start = whole.t < f.star.t[0] + fi.MISIDENTIFIED_S + 2.0
    flagged = np.nonzero(~whole.quality & start)[0]
    assert len(flagged) > 0, "the rows before the re-acquisition are flagged"
    g_end = int(np.searchsorted(f.gyro.t, whole.t[flagged[-1]]))
    cuts = [*range(1, 40), *range(max(g_end - 20, 41), g_end + 20), 3000, 7000]
    stream = stream_for(method, f.gyro, f.star, conf)
    assert_same_rows(feed(stream, f.gyro, f.star, cuts), whole, f"{method}, misidentified start")
    assert stream.unflagged is None
