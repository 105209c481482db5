"""The chunked readers and the incremental writer (astrosins.iostream, csvtext.parse_chunks) against
the whole-file ones (astrosins.io): every fault of docs/faults.md refused with the same message,
wherever it falls (first chunk, a chunk boundary, the last row, a text block boundary), mutated
files (the fuzzing of ut_fuzz_readers) read or refused alike, and the estimate file written chunk
by chunk byte for byte the same, atomically."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from astrosins import csvtext, io, iostream, streaming
from astrosins.cli import app
from astrosins.telemetry import EstimateData, GyroData, StarData
from conftest import FaultRow

runner = CliRunner()
PART = "readers and files"
N_GYRO, N_STAR = 300, 80
#: Chunk sizes: one row, a few rows (faults land on boundaries), more than the file.
CHUNKS = (1, 7, 64, 10_000)
#: Text blocks of 64 bytes: every line break and multi-byte character crosses a block boundary somewhere.
SMALL_BLOCK = 64


def _gyro(n: int = N_GYRO) -> GyroData:
    t = np.arange(1, n + 1) / 32.0
    return GyroData(t, np.random.default_rng(1).normal(scale=1e-5, size=(n, 3)))


def _star(n: int = N_STAR, heads: int = 1) -> StarData:
    q = np.random.default_rng(2).normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    t = np.repeat(np.arange(n // heads) * 0.25, heads)[:n]
    head = np.tile(np.arange(heads), n // heads + 1)[:n]
    return StarData.from_arrays(t, q, np.arange(n) % 5 != 0, head)


def _whole(kind: str, path: Path) -> Any:
    return (io.read_gyro if kind == "gyro" else io.read_star)(path)


def _chunked(kind: str, path: Path, chunk_rows: int) -> Any:
    chunks = list((iostream.gyro_chunks if kind == "gyro" else iostream.star_chunks)(path, chunk_rows))
    if kind == "gyro":
        return GyroData(np.concatenate([c.t for c in chunks]), np.concatenate([c.dtheta for c in chunks]))
    cat = lambda name: np.concatenate([getattr(c, name) for c in chunks])  # noqa: E731
    return StarData(cat("t"), cat("q"), cat("valid"), cat("head"))


def _outcome(read: Callable[[], Any]) -> tuple[str, Any]:
    try:
        return "read", read()
    except io.TelemetryError as exc:
        return "refused", str(exc)


def assert_same_outcome(kind: str, path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """Whole and chunked (every chunk size, big and small text blocks) read the same arrays or refuse
    with the same message; returns that message ("" when read)."""
    whole = _outcome(lambda: _whole(kind, path))
    for block in (SMALL_BLOCK, csvtext.BLOCK_BYTES):
        monkeypatch.setattr(csvtext, "BLOCK_BYTES", block)
        for rows in CHUNKS:
            got = _outcome(lambda: _chunked(kind, path, rows))  # noqa: B023
            assert got[0] == whole[0], f"chunks of {rows}, blocks of {block}: {got[1]!r} vs {whole[1]!r}"
            if whole[0] == "refused":
                assert got[1] == whole[1], f"chunks of {rows}, blocks of {block}"
            else:
                for name in ("t", "dtheta") if kind == "gyro" else ("t", "q", "valid", "head"):
                    assert np.array_equal(getattr(got[1], name), getattr(whole[1], name), equal_nan=True), name
    return "" if whole[0] == "read" else str(whole[1])


def _lines_of(kind: str, tmp_path: Path, heads: int = 1) -> list[str]:
    p = tmp_path / f"base_{kind}.csv"
    if kind == "gyro":
        io.write_gyro(p, _gyro())
    else:
        io.write_star(p, _star(heads=heads))
    return p.read_text().splitlines(keepends=True)


def _set_cell(lines: list[str], row: int, col: int, value: str) -> list[str]:
    out = list(lines)
    cells = out[row].rstrip("\n").split(",")
    cells[col] = value
    out[row] = ",".join(cells) + "\n"
    return out


# Faults as edits of the lines of a valid file (line 0 is the header, row r is line r).
GYRO_FAULTS: dict[str, Callable[[list[str]], list[str]]] = {
    "NaN early": lambda ln: _set_cell(ln, 3, 2, "nan"),
    "NaN at a boundary": lambda ln: _set_cell(ln, 64, 1, "nan"),
    "inf in the last row": lambda ln: _set_cell(ln, len(ln) - 1, 3, "inf"),
    "not a number": lambda ln: _set_cell(ln, 150, 2, "1.2.3"),
    "empty cell": lambda ln: _set_cell(ln, 29, 1, ""),
    "time back at a boundary": lambda ln: _set_cell(ln, 65, 0, "1.0"),
    "time repeated": lambda ln: _set_cell(ln, 200, 0, ln[199].split(",")[0]),
    "ragged row": lambda ln: [*ln[:100], "1,2\n", *ln[101:]],
    "extra field": lambda ln: [*ln[:8], ln[8].rstrip("\n") + ",5\n", *ln[9:]],
    "missing column": lambda ln: [",".join(x.split(",")[:3]) + ("\n" if not x.endswith("\n") else "") for x in ln],
    "duplicate column": lambda ln: ["t,dtheta_x,dtheta_x,dtheta_z\n", *ln[1:]],
    "semicolons": lambda ln: [x.replace(",", ";") for x in ln],
    "blank lines and a NaN": lambda ln: [*ln[:50], "\n", "  \n", ",,,\n", *_set_cell(ln, 120, 1, "nan")[50:]],
    "comment lines and a NaN": lambda ln: ["# method = x\n", "# other\n", *_set_cell(ln, 70, 3, "nan")],
    "cut last value": lambda ln: [*ln[:-1], ln[-1].rstrip("\n")[:-6]],
    "cut between fields": lambda ln: [*ln[:-1], ",".join(ln[-1].split(",")[:2])],
    "complete last line without a line break": lambda ln: [*ln[:-1], ln[-1].rstrip("\n")],
    "one data row": lambda ln: ln[:2],
    "header only": lambda ln: ln[:1],
    "CRLF line breaks": lambda ln: [x.replace("\n", "\r\n") for x in ln],
    "CR line breaks and a NaN": lambda ln: [x.replace("\n", "\r") for x in _set_cell(ln, 90, 2, "nan")],
    "quoted values": lambda ln: [*ln[:10], ",".join(f'"{c}"' for c in ln[10].rstrip("\n").split(",")) + "\n", *ln[11:]],
    "unterminated quote": lambda ln: [*ln[:40], '"' + ln[40], *ln[41:]],
}
STAR_FAULTS: dict[str, Callable[[list[str]], list[str]]] = {
    "valid not 0/1": lambda ln: _set_cell(ln, 33, 5, "2"),
    "non-unit quaternion at a boundary": lambda ln: _set_cell(ln, 64, 1, "0.9"),
    "NaN in a valid row": lambda ln: _set_cell(ln, 2, 3, "nan"),
    "NaN in an invalid row (accepted)": lambda ln: _set_cell(ln, 6, 3, "nan"),
    "head not an integer": lambda ln: _set_cell(ln, 70, 6, "0.5"),
    "time back within the head": lambda ln: _set_cell(ln, 8, 0, "0.5"),
}


def _write(tmp_path: Path, name: str, lines: list[str]) -> Path:
    p = tmp_path / name
    p.write_text("".join(lines))
    return p


@pytest.mark.parametrize("fault", list(GYRO_FAULTS))
def test_gyro_faults_give_the_same_message_in_chunks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fault_row: FaultRow, fault: str
) -> None:
    p = _write(tmp_path, "gyro.csv", GYRO_FAULTS[fault](_lines_of("gyro", tmp_path)))
    message = assert_same_outcome("gyro", p, monkeypatch)
    expect_read = fault in ("complete last line without a line break", "CRLF line breaks", "quoted values")
    assert (message == "") == expect_read, message
    if fault == "NaN at a boundary":
        fault_row(PART, "NaN in a file read in chunks", "the checks of the whole-file reader per chunk", message)


@pytest.mark.parametrize("fault", list(STAR_FAULTS))
def test_star_faults_give_the_same_message_in_chunks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fault: str
) -> None:
    p = _write(tmp_path, "star.csv", STAR_FAULTS[fault](_lines_of("star", tmp_path)))
    message = assert_same_outcome("star", p, monkeypatch)
    assert (message == "") == fault.endswith("(accepted)"), message


def test_time_within_a_head_across_chunks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Two heads sharing instants; head 1's time goes back at a chunk boundary of 7 rows.
    lines = _lines_of("star", tmp_path, heads=2)
    p = _write(tmp_path, "star.csv", _set_cell(lines, 15, 0, lines[13].split(",")[0]))
    assert "within head" in assert_same_outcome("star", p, monkeypatch)


@pytest.mark.parametrize(
    ("content", "what"),
    [
        (b"\xff\xfet\x00,\x00", "UTF-16"),
        (b"PAR1\x00\x00", "Parquet as CSV"),
        (b"", "empty file"),
        (b"t,dtheta_x,dtheta_y,dtheta_z\n0.1,1,2,3\n0.2,1,\x002,3\n", "NUL byte"),
        (b"t,dtheta_x,dtheta_y,dtheta_z\n0.1,1,2,3\n0.2,1,\xe92,3\n", "Latin-1 byte"),
        ("t,dtheta_x,dtheta_y,dtheta_z\n0.1,1,2,3\n0.2,1,2,3é\n".encode(), "a UTF-8 letter in a number"),
        (b"\xef\xbb\xbft,dtheta_x,dtheta_y,dtheta_z\n0.1,1,2,3\n0.2,1,2,3\n", "BOM (accepted)"),
        (b"t,dtheta_x,dtheta_y,dtheta_z\n0.1,1,2,3\n0.2,1,2,3\n\xe2\x82", "cut multi-byte character"),
    ],
)
def test_text_faults_give_the_same_message_in_chunks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, content: bytes, what: str
) -> None:
    p = tmp_path / "gyro.csv"
    p.write_bytes(content)
    message = assert_same_outcome("gyro", p, monkeypatch)
    assert (message == "") == what.endswith("(accepted)"), message


def test_a_late_encoding_fault_names_its_line_and_byte(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # A Latin-1 byte in row 250, several text blocks into the file.
    lines = _lines_of("gyro", tmp_path)
    raw = "".join(lines[:250]).encode() + lines[250].replace("e-0", "\xe9-0", 1).encode("latin-1")
    p = tmp_path / "gyro.csv"
    p.write_bytes(raw + "".join(lines[251:]).encode())
    message = assert_same_outcome("gyro", p, monkeypatch)
    offset = raw.index(bytes([0xE9]))
    assert f"gyro.csv:251: byte offset {offset}" in message, message


# ------------------------------------------------------------------------------------ Parquet


pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")


def _parquet(tmp_path: Path, columns: dict[str, Any], row_group_size: int = 16) -> Path:
    p = tmp_path / "gyro.parquet"
    pq.write_table(pa.table(columns), p, row_group_size=row_group_size)
    return p


def _gyro_columns() -> dict[str, Any]:
    g = _gyro()
    return {"t": g.t, "dtheta_x": g.dtheta[:, 0], "dtheta_y": g.dtheta[:, 1], "dtheta_z": g.dtheta[:, 2]}


def test_parquet_faults_give_the_same_message_in_chunks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cols = _gyro_columns()
    null = list(cols["dtheta_y"])
    null[77] = None
    cases = {
        "null in a later row group": {**cols, "dtheta_y": pa.array(null, type=pa.float64())},
        "text column": {**cols, "dtheta_x": pa.array([repr(x) for x in cols["dtheta_x"][:-1]] + ["n/a"])},
        "date column": {**cols, "t": pa.array(np.arange(N_GYRO).astype("datetime64[s]"))},
        "NaN": {**cols, "dtheta_z": np.where(np.arange(N_GYRO) == 250, np.nan, cols["dtheta_z"])},
        "time back": {**cols, "t": np.where(np.arange(N_GYRO) == 48, 0.5, cols["t"])},
        "integers (accepted)": {**cols, "t": np.arange(1, N_GYRO + 1)},
    }
    for what, columns in cases.items():
        p = _parquet(tmp_path, columns)
        message = assert_same_outcome("gyro", p, monkeypatch)
        assert (message == "") == what.endswith("(accepted)"), (what, message)
    p = _parquet(tmp_path, cols)
    p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2])
    assert "not a readable Parquet file" in assert_same_outcome("gyro", p, monkeypatch)


def test_a_head_major_star_file_is_not_in_time_order(tmp_path: Path) -> None:
    # Valid (time increases within each head) but not readable in time order piece by piece: the
    # chunked reader says so, and `estimate` reads such a file whole (sorted, as before).
    s = _star(heads=2)
    order = np.lexsort((s.t, s.head))
    p = tmp_path / "star.csv"
    io.write_star(p, StarData(s.t[order], s.q[order], s.valid[order], s.head[order]))
    io.read_star(p)
    with pytest.raises(iostream.StarOrderError, match=r"star.csv:\d+: row 41, column t: 0 is earlier than 9.75"):
        list(iostream.star_chunks(p, 16))
    g = tmp_path / "gyro.csv"
    io.write_gyro(g, GyroData(np.arange(1, 321) / 32.0, np.zeros((320, 3))))
    out = tmp_path / "est.csv"
    res = streaming.estimate_files("sins", g, p, out, chunk_rows=16)
    assert res.rows == len(io.read_estimate(out)) > 0


# ------------------------------------------------------------------------------------ fuzzing


hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from ut_fuzz_readers import _mutate  # noqa: E402

FUZZ = settings(max_examples=200, derandomize=True, deadline=None, suppress_health_check=list(HealthCheck))
#: The mutations of ut_fuzz_readers that touch one place of the file. A column inserted or swapped
#: changes every row: several faults, of which the chunked reader names the first in file order.
LOCAL_OPS = st.tuples(
    st.sampled_from(["flip", "truncate", "delete", "insert_bytes", "insert_row", "cell", "bom", "crlf"]),
    st.integers(0, 10_000),
    st.integers(0, 10_000),
    st.binary(max_size=12),
)


@pytest.mark.parametrize("kind", ["gyro", "star"])
@FUZZ
@given(op=LOCAL_OPS)
def test_one_mutation_is_read_or_refused_alike_in_chunks(
    tmp_path_factory: pytest.TempPathFactory, kind: str, op: tuple[Any, ...]
) -> None:
    # One mutation (a flipped byte, a cut, an inserted row or column, a bad cell, ...) makes at most
    # one fault, which the chunked reader must name as the whole-file reader does.
    d = tmp_path_factory.getbasetemp() / "stream_fuzz"
    d.mkdir(exist_ok=True)
    base = d / f"base_{kind}.csv"
    if not base.exists():
        (io.write_gyro(base, _gyro(40)) if kind == "gyro" else io.write_star(base, _star(40)))
    p = d / f"fuzz_{kind}.csv"
    p.write_bytes(_mutate(base.read_bytes(), op))
    with pytest.MonkeyPatch.context() as mp:
        assert_same_outcome(kind, p, mp)


# ------------------------------------------------------------------------------------ writing


def _estimate(n: int, quality: bool) -> EstimateData:
    rng = np.random.default_rng(3)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    flags = (np.arange(n) % 9 != 0) if quality else None
    sigma = np.abs(rng.normal(size=(n, 3))) * 1e-6
    omega, bias = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 1e-6
    return EstimateData(np.arange(n) * 0.25, q, omega, bias, "sins", sigma, "2010-09-01T00:00:00Z", quality=flags)


def _rows(e: EstimateData, a: int, b: int) -> EstimateData:
    sl = slice(a, b)
    quality = None if e.quality is None else e.quality[sl]
    return EstimateData(e.t[sl], e.q[sl], e.omega[sl], e.bias[sl], e.method, e.sigma[sl], e.epoch, quality=quality)


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
@pytest.mark.parametrize("quality", [True, False])
def test_the_writer_in_chunks_writes_the_whole_file(tmp_path: Path, fmt: str, quality: bool) -> None:
    est = _estimate(1000, quality)
    ref, out = tmp_path / f"ref.{fmt}", tmp_path / f"out.{fmt}"
    io.write_estimate(ref, est)
    with iostream.EstimateWriter(out, method=est.method, epoch=est.epoch) as w:
        for a, b in ((0, 0), (0, 1), (1, 300), (300, 300), (300, 1000)):
            w.write(_rows(est, a, b))
    if fmt == "csv":
        assert out.read_bytes() == ref.read_bytes()
    back, want = io.read_estimate(out), io.read_estimate(ref)
    for name in ("t", "q", "omega", "bias", "sigma", "quality", "method", "epoch"):
        assert np.array_equal(getattr(back, name), getattr(want, name)), name
    assert io.read_header(out) == io.read_header(ref)


def test_a_failure_part_way_leaves_nothing(tmp_path: Path) -> None:
    out = tmp_path / "est.csv"
    est = _estimate(100, True)
    with pytest.raises(RuntimeError), iostream.EstimateWriter(out, method="sins") as w:
        w.write(_rows(est, 0, 50))
        raise RuntimeError("killed")
    assert list(tmp_path.iterdir()) == []


def test_the_cli_refuses_a_streamed_fault_with_the_readers_line(tmp_path: Path, fault_row: FaultRow) -> None:
    lines = _lines_of("gyro", tmp_path)
    g = _write(tmp_path, "gyro.csv", _set_cell(lines, 250, 2, "nan"))
    s = tmp_path / "star.csv"
    io.write_star(s, _star())
    with pytest.raises(io.TelemetryError) as exc:
        io.read_gyro(g)
    out = tmp_path / "est.csv"
    r = runner.invoke(app, ["estimate", "--gyro", str(g), "--star", str(s), "--out", str(out)])
    assert r.exit_code == 2, r.output
    assert r.output.strip().splitlines()[-1] == f"astrosins estimate: {exc.value}"
    assert not out.exists()
