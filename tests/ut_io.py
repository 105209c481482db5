"""Telemetry files: round trips, and bad input named by file, row and column with nothing written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from astrosins import attitude as att
from astrosins import io
from astrosins.telemetry import EstimateData, GyroData, StarData


def _gyro(rng: np.random.Generator, n: int = 50) -> GyroData:
    return GyroData(np.arange(1, n + 1) / 32.0, rng.normal(scale=1e-5, size=(n, 3)))


def _star(rng: np.random.Generator, n: int = 20) -> StarData:
    q = att.normalize(rng.normal(size=(n, 4)))
    return StarData.from_arrays(np.arange(n) * 0.25, q, np.arange(n) % 5 != 0, np.zeros(n, dtype=np.int64))


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_round_trips_are_exact(tmp_path: Path, rng: np.random.Generator, suffix: str) -> None:
    g, s = _gyro(rng), _star(rng)
    io.write_gyro(tmp_path / f"gyro{suffix}", g)
    io.write_star(tmp_path / f"star{suffix}", s)
    g2, s2 = io.read_gyro(tmp_path / f"gyro{suffix}"), io.read_star(tmp_path / f"star{suffix}")
    # %.17g and Parquet float64 both round-trip a double exactly.
    np.testing.assert_array_equal(g2.dtheta, g.dtheta)
    np.testing.assert_array_equal(g2.t, g.t)
    np.testing.assert_allclose(s2.q, s.q, rtol=0, atol=1e-15)  # renormalised on read
    assert s2.valid.tolist() == s.valid.tolist()
    n = 10
    est = EstimateData(np.arange(n) * 0.125, s.q[:n], rng.normal(size=(n, 3)), rng.normal(size=(n, 3)))
    io.write_estimate(tmp_path / f"est{suffix}", est)
    np.testing.assert_array_equal(io.read_estimate(tmp_path / f"est{suffix}").bias, est.bias)


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "bad.csv"
    p.write_text(text)
    return p


def test_missing_column_is_named(tmp_path: Path) -> None:
    p = _write(tmp_path, "t,dtheta_x,dtheta_y\n0.03125,1e-6,2e-6\n")
    with pytest.raises(io.TelemetryError, match=r"bad.csv: missing column\(s\) dtheta_z"):
        io.read_gyro(p)


def test_nan_names_row_and_column(tmp_path: Path) -> None:
    p = _write(tmp_path, "t,dtheta_x,dtheta_y,dtheta_z\n0.03125,1e-6,2e-6,0\n0.0625,nan,0,0\n")
    with pytest.raises(io.TelemetryError, match="row 2, column dtheta_x: value is nan"):
        io.read_gyro(p)


def test_unparsable_value_names_row_and_column(tmp_path: Path) -> None:
    p = _write(tmp_path, "t,dtheta_x,dtheta_y,dtheta_z\n0.03125,1e-6,2e-6,0\n0.0625,0,abc,0\n")
    with pytest.raises(io.TelemetryError, match="row 2, column dtheta_y: 'abc' is not a number"):
        io.read_gyro(p)


def test_time_going_backwards_is_named(tmp_path: Path) -> None:
    p = _write(tmp_path, "t,dtheta_x,dtheta_y,dtheta_z\n0.1,0,0,0\n0.2,0,0,0\n0.15,0,0,0\n")
    with pytest.raises(io.TelemetryError, match="row 3, column t: time does not increase"):
        io.read_gyro(p)


def test_non_unit_quaternion_is_named(tmp_path: Path) -> None:
    p = _write(tmp_path, "t,q0,q1,q2,q3\n0,1,0,0,0\n0.25,0.9,0.1,0,0\n")
    with pytest.raises(io.TelemetryError, match=r"row 2, columns q0..q3: quaternion norm 0.905"):
        io.read_star(p)


def test_ragged_row_and_empty_file(tmp_path: Path) -> None:
    with pytest.raises(io.TelemetryError, match=r"bad\.csv:2: row 1 has 3 fields"):
        io.read_gyro(_write(tmp_path, "t,dtheta_x,dtheta_y,dtheta_z\n0.1,0,0\n"))
    with pytest.raises(io.TelemetryError, match="empty file"):
        io.read_gyro(_write(tmp_path, ""))
    with pytest.raises(io.TelemetryError, match="no such file"):
        io.read_gyro(tmp_path / "absent.csv")


def test_failed_write_leaves_nothing(tmp_path: Path) -> None:
    target = tmp_path / "out.csv"
    with pytest.raises(ValueError, match="data of shape"):
        io.write_table(target, ("a", "b"), np.zeros((3, 3)))
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError), io.atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []


def test_atomic_dir_merges_subdirectories(tmp_path: Path) -> None:
    """A second multi-file output into the same folder replaces its files, keeps the user's own."""
    out = tmp_path / "out"
    for run in ("first", "second"):
        with io.atomic_dir(out) as tmp:
            (tmp / "figures").mkdir()
            (tmp / "figures" / "a.png").write_text(run)
            (tmp / "report.html").write_text(run)
        if run == "first":
            (out / "figures" / "mine.txt").write_text("keep")
    assert (out / "figures" / "a.png").read_text() == "second"
    assert (out / "report.html").read_text() == "second"
    assert (out / "figures" / "mine.txt").read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temporary directory left
