"""Faults of the input files (docs/faults.md, "readers and files"): each is injected into the
simulator's files, and the readers either give the same data as the intact file or refuse the file
with one line naming it, the row (from 1) and the column; the CLI exits 2 with that line."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from astrosins import io, simulate
from astrosins.calibrate import (
    MAX_PLAUSIBLE_MISALIGNMENT_RAD,
    MAX_PLAUSIBLE_SCALE_ERROR,
    CalibrationFileError,
    read_calibration_json,
    write_calibration_json,
)
from astrosins.cli import app
from astrosins.sins import run_sins
from astrosins.telemetry import Calibration, GyroData, StarData
from conftest import FaultRow

runner = CliRunner()
EXIT_BAD_INPUT = 2
PART = "readers and files"
READERS = {"gyro": io.read_gyro, "star": io.read_star, "truth": io.read_truth}


@pytest.fixture(scope="module")
def tel_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("tel")
    simulate.write_telemetry(simulate.simulate(), out, "csv")
    return out


def _one_line(output: str) -> str:
    lines = [ln for ln in output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in output, output
    return lines[0]


# ------------------------------------------------------------------------------- cut last line


# A cut that keeps as many digits as the column's shortest value above (≥ 15 significant digits in a
# %.17g file) changes the value by less than that column's own last digit: passing it is harmless.
CUT_BELOW_COLUMN_PRECISION_REL = 1e-14


@pytest.mark.parametrize("stream", ["gyro", "star", "truth"])
def test_every_cut_inside_the_last_value_is_refused(tel_dir: Path, tmp_path: Path, stream: str) -> None:
    # An interrupted copy cuts the file anywhere: every strict prefix of the last value (5.44e-05 →
    # 5.44, 5.44e-0, 5.44e, 5., ...) is refused with the row and column, or differs from the complete
    # value below the column's precision.
    text = (tel_dir / f"{stream}.csv").read_text()
    body = text.rstrip("\n")
    last = body.rsplit(",", 1)[1]
    n_rows = body.count("\n")
    column = text.splitlines()[0].split(",")[-1]
    p = tmp_path / f"{stream}.csv"
    refused = 0
    for k in range(1, len(last)):
        p.write_text(body[: len(body) - len(last) + k])
        try:
            data = READERS[stream](p)
        except io.TelemetryError as exc:
            assert re.search(rf"{stream}\.csv:{n_rows + 1}: row {n_rows}, column {column}: ", str(exc)), exc
            refused += 1
            continue
        kept = getattr(data, {"gyro": "dtheta", "star": "head", "truth": "omega"}[stream])
        value = float(np.ravel(kept)[-1])
        assert abs(value - float(last)) <= CUT_BELOW_COLUMN_PRECISION_REL * abs(float(last)), last[:k]
    assert refused >= len(last) - 4, (refused, last)


@pytest.mark.parametrize(
    ("name", "stream"), [("gyro", "gyro"), ("star", "star"), ("truth", "truth"), ("star_head0", "star")]
)
def test_complete_last_line_without_a_line_break_is_read(tel_dir: Path, tmp_path: Path, name: str, stream: str) -> None:
    # The rule must not refuse an intact file that merely lacks the final line break.
    p = tmp_path / f"{name}.csv"
    p.write_text((tel_dir / f"{name}.csv").read_text().rstrip("\n"))
    a, b = READERS[stream](tel_dir / f"{name}.csv"), READERS[stream](p)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.q if isinstance(a, StarData) else a.t, b.q if isinstance(b, StarData) else b.t)


def test_cut_last_line_is_refused_by_the_cli(tel_dir: Path, tmp_path: Path, fault_row: FaultRow) -> None:
    text = (tel_dir / "gyro.csv").read_text().rstrip("\n")
    cut = tmp_path / "gyro.csv"
    cut.write_text(text[: text.rindex("e-")])  # 5.4411228957270397e-05 → 5.4411228957270397
    r = runner.invoke(app, ["estimate", "--gyro", str(cut), "--star", str(tel_dir / "star.csv"), "--out", "e.csv"])
    assert r.exit_code == EXIT_BAD_INPUT
    line = _one_line(r.output)
    assert "gyro.csv:7681: row 7680, column dtheta_z:" in line and "looks cut" in line
    fault_row(
        PART,
        "last line cut inside a number (5.44…e-05 → 5.44…), no line break at the end",
        "file does not end with a line break and its last value is written more briefly than the rows above",
        line,
    )
    cut.write_text(text[: text.rindex(",")])  # a whole field lost
    r = runner.invoke(app, ["estimate", "--gyro", str(cut), "--star", str(tel_dir / "star.csv"), "--out", "e.csv"])
    assert r.exit_code == EXIT_BAD_INPUT
    line = _one_line(r.output)
    assert "gyro.csv:7681: row 7680, column dtheta_z: missing" in line
    fault_row(PART, "last line cut between fields", "fewer fields than the header on the unterminated last line", line)


@pytest.mark.parametrize("stream", ["gyro", "star"])
def test_truncated_parquet_is_refused(tel_dir: Path, tmp_path: Path, stream: str, fault_row: FaultRow) -> None:
    data = READERS[stream](tel_dir / f"{stream}.csv")
    full = tmp_path / f"{stream}.parquet"
    (io.write_gyro if stream == "gyro" else io.write_star)(full, data)  # type: ignore[operator]
    raw = full.read_bytes()
    for cut in (len(raw) // 3, len(raw) - 5, len(raw) - 1):
        p = tmp_path / f"cut.{stream}.parquet"
        p.write_bytes(raw[:cut])
        with pytest.raises(io.TelemetryError, match=rf"cut\.{stream}\.parquet: not a readable Parquet file"):
            READERS[stream](p)
    if stream == "gyro":
        r = runner.invoke(app, ["estimate", "--gyro", str(p), "--star", str(tel_dir / "star.csv"), "--out", "e.csv"])
        assert r.exit_code == EXIT_BAD_INPUT
        fault_row(PART, "Parquet file cut short", "Parquet footer (pyarrow)", _one_line(r.output))


# ---------------------------------------------------------------------------- encoding, binary


def test_latin1_byte_is_named_with_line_and_offset(tel_dir: Path, tmp_path: Path, fault_row: FaultRow) -> None:
    raw = bytearray((tel_dir / "gyro.csv").read_bytes())
    off = raw.index(b"\n", 5000) + 3  # inside a number of some line
    raw[off] = 0xE9  # é in Latin-1
    p = tmp_path / "gyro.csv"
    p.write_bytes(bytes(raw))
    r = runner.invoke(app, ["estimate", "--gyro", str(p), "--star", str(tel_dir / "star.csv"), "--out", "e.csv"])
    assert r.exit_code == EXIT_BAD_INPUT
    line = _one_line(r.output)
    m = re.search(r"gyro\.csv:(\d+): byte offset (\d+): byte 0xE9 is not UTF-8", line)
    assert m, line
    assert int(m.group(2)) == off and int(m.group(1)) == raw[:off].count(b"\n") + 1
    assert "codec can't decode" not in line
    fault_row(PART, "a Latin-1 byte in a CSV file", "UTF-8 decoding", line)


@pytest.mark.parametrize(
    ("content", "expected", "what"),
    [
        (b"t,dtheta_x\n0.1,\x00\x01\x02\n", r"bad\.csv:2: byte offset 15: a NUL byte, binary data", "binary data"),
        (b"PAR1\x15\x04", r"bad\.csv: a Parquet file \(it starts with PAR1\)", "a Parquet file named .csv"),
        ("t,dtheta_x\n".encode("utf-16"), r"bad\.csv: UTF-16 text", "a UTF-16 text export"),
    ],
)
def test_binary_and_other_encodings_are_named(
    tmp_path: Path, content: bytes, expected: str, what: str, fault_row: FaultRow
) -> None:
    p = tmp_path / "bad.csv"
    p.write_bytes(content)
    with pytest.raises(io.TelemetryError, match=expected) as exc:
        io.read_gyro(p)
    fault_row(PART, what, "first bytes / NUL byte", str(exc.value))


def test_calibration_json_encoding_error_names_file_and_offset(tmp_path: Path) -> None:
    p = tmp_path / "cal.json"
    p.write_bytes(b'{"scale_error": 0.001, "note": "r\xe9sum\xe9", "misalignment_rad": [0, 0, 0]}')
    with pytest.raises(CalibrationFileError, match=r"cal\.json:1: byte offset 33: byte 0xE9 is not UTF-8"):
        read_calibration_json(p)


# ----------------------------------------------------------------------- invalid star rows


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_invalid_star_rows_may_hold_any_quaternion(
    tel_dir: Path, tmp_path: Path, suffix: str, fault_row: FaultRow
) -> None:
    tel = simulate.read_telemetry(tel_dir)
    s = tel.star
    valid = s.valid.copy()
    valid[[3, 40, 41, 42, 500]] = False
    q_bad = s.q.copy()
    q_bad[3], q_bad[40], q_bad[41], q_bad[42], q_bad[500] = 0.0, np.nan, np.inf, 7.0, -1e300
    p = tmp_path / f"star{suffix}"
    io.write_star(p, StarData(s.t, q_bad, valid, s.head))
    back = io.read_star(p)
    assert back.valid.tolist() == valid.tolist()
    # No estimator uses an invalid row: the estimate is the one with unit quaternions there.
    io.write_star(p_ref := tmp_path / f"ref{suffix}", StarData(s.t, s.q, valid, s.head))
    ref = run_sins(tel.gyro, io.read_star(p_ref))
    est = run_sins(tel.gyro, back)
    np.testing.assert_array_equal(est.q, ref.q)
    np.testing.assert_array_equal(est.bias, ref.bias)
    fault_row(
        PART,
        f"invalid star rows (valid = 0) holding 0, NaN, inf, non-unit quaternions ({suffix[1:]})",
        "quaternion checked on valid rows only",
        "read; estimate identical to the one with unit quaternions in those rows",
    )


def test_invalid_row_still_needs_a_time(tmp_path: Path) -> None:
    p = tmp_path / "star.csv"
    p.write_text("t,q0,q1,q2,q3,valid\n0,1,0,0,0,1\nnan,nan,0,0,0,0\n0.5,1,0,0,0,1\n")
    with pytest.raises(io.TelemetryError, match=r"star\.csv:3: row 2, column t: value is nan"):
        io.read_star(p)


# ---------------------------------------------------------------------- calibration plausibility


@pytest.mark.parametrize(
    ("doc", "key", "value"),
    [
        ({"scale_error": 0.001, "misalignment_rad": [10.0, 0.0, 0.0]}, "misalignment_rad", r"\[10\.0, 0\.0, 0\.0\]"),
        ({"scale_error": 0.02, "misalignment_rad": [0.0, 0.0, 0.0]}, "scale_error", "m = 0.02"),
        ({"scale_error": -0.0101, "misalignment_rad": [0.0, 0.0, 0.0]}, "scale_error", "m = -0.0101"),
        ({"scale_error": 0.0, "misalignment_rad": [0.0, 0.0, 0.0175]}, "misalignment_rad", r"1\.00268°"),
    ],
)
def test_implausible_calibration_is_refused_naming_key_and_value(
    tmp_path: Path, doc: dict[str, object], key: str, value: str, fault_row: FaultRow
) -> None:
    p = tmp_path / "cal.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(CalibrationFileError, match=rf"cal\.json: key '{key}': .*{value}") as exc:
        read_calibration_json(p)
    if doc["misalignment_rad"] == [10.0, 0.0, 0.0]:
        fault_row(PART, "calibration JSON with a 10 rad misalignment", "|Δ| ≤ 1°, |m| ≤ 1 %", str(exc.value))


def test_plausibility_limits_are_inclusive(tmp_path: Path, fault_row: FaultRow) -> None:
    # |m| = 1 % and |Δ| = 1° (about an oblique axis) are still read; the writer refuses what the reader would.
    d = MAX_PLAUSIBLE_MISALIGNMENT_RAD * np.array([0.6, 0.0, 0.8])
    cal = Calibration(-MAX_PLAUSIBLE_SCALE_ERROR, (float(d[0]), float(d[1]), float(d[2])))
    write_calibration_json(tmp_path / "ok.json", cal)
    assert read_calibration_json(tmp_path / "ok.json").scale_error == -MAX_PLAUSIBLE_SCALE_ERROR
    with pytest.raises(CalibrationFileError, match=r"bad\.json: not written: key 'scale_error'") as exc:
        write_calibration_json(tmp_path / "bad.json", Calibration(0.4, (0.0, 0.0, 0.0)))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.json"]
    fault_row(PART, "an implausible calibration to be written (m = 0.4)", "the reader's limits", str(exc.value))


# ------------------------------------------------------------------------- rows counted from 1


def _gyro_with_gap(n: int = 400, after: int = 100) -> GyroData:
    t = np.arange(1, n + 1) / 32.0
    t[after:] += 0.5  # 16 increments lost after data row `after`
    return GyroData(t, np.tile([1e-5, 2e-5, -1e-5], (n, 1)))


def _star(n: int = 60) -> StarData:
    return StarData.from_arrays(np.arange(n) * 0.25, np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))


@pytest.mark.parametrize(("command", "extra"), [("calibrate", [])])
def test_gyro_gap_row_is_one_based_in_every_command(
    tmp_path: Path, command: str, extra: list[str], fault_row: FaultRow
) -> None:
    # Data row 101 (line 102) follows the gap: calibrate said "row 100" (the core's 0-based index).
    io.write_gyro(tmp_path / "gyro.csv", _gyro_with_gap())
    io.write_star(tmp_path / "star.csv", _star())
    args = [command, "--gyro", str(tmp_path / "gyro.csv"), "--star", str(tmp_path / "star.csv")]
    r = runner.invoke(app, [*args, *extra, "--out", str(tmp_path / "out.json")])
    assert r.exit_code == EXIT_BAD_INPUT
    line = _one_line(r.output)
    assert re.search(r"gyro\.csv: gyro row 101 \(?t = 3\.656250", line), line
    assert not (tmp_path / "out.json").exists()
    fault_row(PART, f"gyro gap (lost increments), `{command}`", "time step > 1.5 Tq", line)


def test_rows_and_lines_with_blank_lines(tmp_path: Path, fault_row: FaultRow) -> None:
    # Blank lines are not rows: the row counts data rows (as in Parquet), the line is the file's.
    p = tmp_path / "gyro.csv"
    p.write_text("t,dtheta_x,dtheta_y,dtheta_z\n0.03125,0,0,0\n\n\n0.0625,0,0,0\n0.09375,0,nan,0\n")
    with pytest.raises(io.TelemetryError, match=r"gyro\.csv:6: row 3, column dtheta_y: value is nan") as exc:
        io.read_gyro(p)
    fault_row(PART, "NaN in a CSV file with blank lines", "finite check per column", str(exc.value))


def test_parquet_null_and_date_columns_are_named(tmp_path: Path) -> None:
    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    cols = {"dtheta_x": [0.0] * 3, "dtheta_y": [0.0] * 3, "dtheta_z": [0.0, None, 0.0]}
    pq.write_table(pa.table({"t": [0.03125, 0.0625, 0.09375], **cols}), p := tmp_path / "g.parquet")
    with pytest.raises(io.TelemetryError, match=r"g\.parquet: row 2, column dtheta_z: missing value \(null\)"):
        io.read_gyro(p)
    t = pa.array(np.array([1, 2, 3], dtype="datetime64[s]"))
    pq.write_table(pa.table({"t": t, **{k: [0.0] * 3 for k in cols}}), p)
    with pytest.raises(io.TelemetryError, match=r"g\.parquet: column t: Arrow type timestamp\[m?s\] is not a number"):
        io.read_gyro(p)


def test_retime_binding_rows_are_one_based(fault_row: FaultRow) -> None:
    from astrosins import _native

    g = _gyro_with_gap(n=64, after=64)
    ts = np.array([0.5, 99.0])
    q = np.tile([1.0, 0.0, 0.0, 0.0], (2, 1))
    with pytest.raises(ValueError, match="retime: star row 2: instant outside") as exc:
        _native.retime_star(
            g.t, g.dtheta, ts, q, ts + 0.01, np.array([True, True]),
            scale_error=0.0, misalignment_rad=[0.0, 0.0, 0.0], bias_rad_s=[0.0, 0.0, 0.0],
        )  # fmt: skip
    fault_row(
        PART, "star sample outside the gyro span at retiming (native API)", "the core's span check", str(exc.value)
    )
