"""QA of the telemetry readers on files as users produce them (spreadsheet exports, other tools'
Parquet, files from another clock): each defect is named with file, row and column (DESIGN.md §3)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from astrosins import io
from astrosins.cli import app
from astrosins.telemetry import GyroData, StarData

runner = CliRunner()
EXIT_BAD_INPUT = 2
TQ, TO = 1.0 / 32.0, 0.25


def _gyro(n: int = 320) -> GyroData:
    t = np.arange(1, n + 1) * TQ
    return GyroData(t, np.tile([1e-5, 2e-5, -1e-5], (n, 1)))


def _star(t0: float = 0.0, n: int = 41) -> StarData:
    t = t0 + np.arange(n) * TO
    return StarData.from_arrays(t, np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))


def _csv_text(g: GyroData) -> str:
    return "t,dtheta_x,dtheta_y,dtheta_z\n" + "".join(
        ",".join(repr(float(x)) for x in row) + "\n" for row in np.column_stack([g.t, g.dtheta])
    )


def test_byte_order_mark_is_not_part_of_the_first_column(tmp_path: Path) -> None:
    # Spreadsheet "CSV UTF-8" exports start with a BOM; it made column t "missing".
    p = tmp_path / "g.csv"
    p.write_text(_csv_text(_gyro()), encoding="utf-8-sig")
    np.testing.assert_array_equal(io.read_gyro(p).t, _gyro().t)


def test_duplicate_column_is_named(tmp_path: Path) -> None:
    p = tmp_path / "g.csv"
    lines = _csv_text(_gyro()).splitlines()
    p.write_text("\n".join([lines[0] + ",dtheta_x"] + [ln + ",0" for ln in lines[1:]]) + "\n")
    with pytest.raises(io.TelemetryError, match=r"g\.csv: column dtheta_x appears twice"):
        io.read_gyro(p)


@pytest.mark.parametrize("sep", [";", "\t"])
def test_not_comma_separated_is_said_so(tmp_path: Path, sep: str) -> None:
    p = tmp_path / "g.csv"
    p.write_text(_csv_text(_gyro()).replace(",", sep))
    with pytest.raises(io.TelemetryError, match="must be comma-separated"):
        io.read_gyro(p)


def test_parquet_text_column_names_row_and_column(tmp_path: Path) -> None:
    import pyarrow as pa  # a runtime dependency (pyproject.toml); imported here as astrosins.io does
    import pyarrow.parquet as pq

    g = _gyro()
    col = [repr(float(x)) for x in g.dtheta[:, 1]]
    col[6] = "n/a"
    table = pa.table({"t": g.t, "dtheta_x": g.dtheta[:, 0], "dtheta_y": col, "dtheta_z": g.dtheta[:, 2]})
    p = tmp_path / "g.parquet"
    pq.write_table(table, p)
    with pytest.raises(io.TelemetryError, match=r"g\.parquet: row 7, column dtheta_y: 'n/a' is not a number"):
        io.read_gyro(p)


@pytest.mark.parametrize("command", ["estimate", "calibrate"])
def test_star_on_another_clock_is_refused_naming_both_files(tmp_path: Path, command: str) -> None:
    # Star times in seconds of day, gyro from 0: the MEKF said "no valid star sample", the SINS
    # "no valid AS sample fell on the To grid" — neither pointed at the clocks.
    io.write_gyro(tmp_path / "gyro.csv", _gyro())
    io.write_star(tmp_path / "star.csv", _star(t0=43200.0))
    args = [command, "--gyro", str(tmp_path / "gyro.csv"), "--star", str(tmp_path / "star.csv")]
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "out.csv")])
    assert r.exit_code == EXIT_BAD_INPUT, r.output
    assert "star.csv: no valid star time within the gyro span of" in r.output and "one clock" in r.output
    assert not (tmp_path / "out.csv").exists()


def test_same_clock_accepts_overlap_and_all_invalid() -> None:
    g = _gyro()
    io.check_same_clock(g, _star(t0=9.0), "g", "s")  # partial overlap is fine
    s = _star(t0=500.0)
    io.check_same_clock(g, StarData.from_arrays(s.t, s.q, np.zeros(len(s))), "g", "s")  # left to the estimator


def test_native_sins_configuration_error_is_readable(tmp_path: Path) -> None:
    # A gyro file at 1 Hz under a 4 Hz tracker: the binding said "invalid SINS configuration: To".
    n = 20
    io.write_gyro(tmp_path / "gyro.csv", GyroData(np.arange(1.0, n + 1), np.zeros((n, 3))))
    io.write_star(tmp_path / "star.csv", _star(n=80))
    args = ["estimate", "--gyro", str(tmp_path / "gyro.csv"), "--star", str(tmp_path / "star.csv")]
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "e.csv")])
    assert r.exit_code == EXIT_BAD_INPUT, r.output
    assert "(star period) must be finite and longer than Tq = 1 s" in r.output, r.output
    assert not r.output.rstrip().endswith("configuration: To"), r.output


@pytest.mark.parametrize("option", ["--calibration", "--config"])
def test_directory_given_for_a_json_or_toml_file(tmp_path: Path, option: str) -> None:
    io.write_gyro(tmp_path / "gyro.csv", _gyro())
    io.write_star(tmp_path / "star.csv", _star())
    (tmp_path / "adir").mkdir()
    args = ["estimate", "--gyro", str(tmp_path / "gyro.csv"), "--star", str(tmp_path / "star.csv")]
    r = runner.invoke(app, [*args, option, str(tmp_path / "adir"), "--out", str(tmp_path / "e.csv")])
    assert r.exit_code == EXIT_BAD_INPUT, r.output
    assert "adir: is a directory, not a file" in r.output and "Errno" not in r.output


def test_scale_error_of_one_half_is_refused_by_the_reader(tmp_path: Path) -> None:
    # 0.5 passed the reader's "> 0.5" check and the core then said "calibration must be finite and ≥ 0";
    # now anything beyond the plausible 1 % is refused (docs/faults.md).
    from astrosins.calibrate import CalibrationFileError, read_calibration_json

    p = tmp_path / "cal.json"
    p.write_text('{"scale_error": 0.5, "misalignment_rad": [0, 0, 0]}')
    with pytest.raises(CalibrationFileError, match=r"cal\.json: key 'scale_error': m = 0\.5 \(50 %\) is beyond"):
        read_calibration_json(p)
    p.write_text('{"scale_error": 0.01, "misalignment_rad": [0, 0, 0]}')
    assert read_calibration_json(p).scale_error == 0.01


def test_native_calibration_error_names_the_limit() -> None:
    # Through the Python API (no reader in between) the core's refusal must say what is wrong.
    from astrosins.sins import run_sins
    from astrosins.telemetry import Calibration

    with pytest.raises(ValueError, match=r"scale error m = 0\.6 must be finite with \|m\| < 0\.5"):
        run_sins(_gyro(), _star(), calibration=Calibration(0.6, (0.0, 0.0, 0.0)))
