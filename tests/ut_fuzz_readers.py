"""Fuzzing of the telemetry readers with a fixed budget (hypothesis, derandomized: the same examples
on every run, a few seconds in all). Mutated CSV and Parquet files — byte flips, truncation,
inserted rows and columns, NaN/inf, huge numbers, swapped columns, BOM, CRLF — give either valid data
(the reader's contract holds) or a TelemetryError whose message starts with the file name; any
other exception is a failure. docs/faults.md summarises what the readers refuse."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from astrosins import io
from astrosins.telemetry import GyroData, StarData
from conftest import FaultRow

hypothesis = pytest.importorskip("hypothesis")
# A warning (numpy overflow, ...) would be a second line on the user's terminal: it fails the test.
pytestmark = pytest.mark.filterwarnings("error")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

PART = "readers and files"
# The budget: examples per test (derandomized, so CI sees the same ones every time).
CSV_EXAMPLES = 300
PARQUET_EXAMPLES = 150
FUZZ = settings(
    max_examples=CSV_EXAMPLES, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
N_ROWS = 12
CELLS = ["nan", "inf", "-inf", "1e400", "-1e308", "1e308", "", " ", "1e-400", "0x10", "1_0", "+", "NaN", "١", "1,5"]


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


def _gyro() -> GyroData:
    t = np.arange(1, N_ROWS + 1) / 32.0
    return GyroData(t, np.random.default_rng(1).normal(scale=1e-5, size=(N_ROWS, 3)))


def _star() -> StarData:
    q = np.random.default_rng(2).normal(size=(N_ROWS, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    return StarData.from_arrays(np.arange(N_ROWS) * 0.25, q, np.arange(N_ROWS) % 4 != 0, np.zeros(N_ROWS))


def _base(d: Path, kind: str, suffix: str) -> Path:
    p = d / f"base_{kind}{suffix}"
    if not p.exists():
        (io.write_gyro if kind == "gyro" else io.write_star)(p, _gyro() if kind == "gyro" else _star())  # type: ignore[operator]
    return p


def _check_contract(kind: str, data: Any) -> None:
    """What a reader promises about the data it returns."""
    t = data.t
    assert t.dtype == np.float64 and np.all(np.isfinite(t))
    if kind == "gyro":
        assert len(t) >= 2 and np.all(np.diff(t) > 0)
        assert data.dtheta.shape == (len(t), 3) and np.all(np.isfinite(data.dtheta))
        return
    assert data.q.shape == (len(t), 4) and data.valid.dtype == bool and data.head.dtype == np.int64
    qv = data.q[data.valid]
    assert np.all(np.isfinite(qv)) and np.allclose(np.linalg.norm(qv, axis=1), 1.0, atol=1e-12)
    for h in np.unique(data.head):
        assert np.all(np.diff(t[data.head == h]) > 0)


def _read_or_refuse(kind: str, path: Path) -> str:
    reader: Callable[[Path], Any] = io.read_gyro if kind == "gyro" else io.read_star
    try:
        data = reader(path)
    except io.TelemetryError as exc:
        assert str(exc).startswith(str(path)), exc
        assert "\n" not in str(exc).strip(), exc
        return "refused"
    _check_contract(kind, data)
    return "read"


# --------------------------------------------------------------------------------------- CSV


def _lines(raw: bytes) -> list[bytes]:
    return raw.split(b"\n")


def _mutate(raw: bytes, op: tuple[Any, ...]) -> bytes:
    name, a, b, c = op
    lines = _lines(raw)
    if name == "flip":
        i = a % max(len(raw), 1)
        return raw[:i] + bytes([b % 256]) + raw[i + 1 :]
    if name == "truncate":
        return raw[: a % (len(raw) + 1)]
    if name == "delete":
        i = a % max(len(raw), 1)
        return raw[:i] + raw[i + 1 + b % 8 :]
    if name == "insert_bytes":
        i = a % (len(raw) + 1)
        return raw[:i] + c + raw[i:]
    if name == "insert_row":
        i = 1 + a % max(len(lines) - 1, 1)
        row = lines[b % len(lines)] if b % 2 else c
        return b"\n".join([*lines[:i], row, *lines[i:]])
    if name == "insert_column":
        return b"\n".join(ln + (b",x" if k == 0 else b"," + c) for k, ln in enumerate(lines) if ln or k == 0)
    if name == "cell":
        i = a % len(lines)
        cells = lines[i].split(b",")
        cells[b % len(cells)] = CELLS[c[0] % len(CELLS) if c else 0].encode()
        lines[i] = b",".join(cells)
        return b"\n".join(lines)
    if name == "swap_columns":
        rows = [ln.split(b",") for ln in lines]
        w = len(rows[0])
        j, k = a % w, b % w
        for r in rows:
            if len(r) == w:
                r[j], r[k] = r[k], r[j]
        return b"\n".join(b",".join(r) for r in rows)
    if name == "bom":
        return b"\xef\xbb\xbf" + raw
    if name == "crlf":
        return raw.replace(b"\n", b"\r\n" if a % 2 else b"\r")
    raise AssertionError(name)


OPS = st.tuples(
    st.sampled_from(
        [
            "flip",
            "truncate",
            "delete",
            "insert_bytes",
            "insert_row",
            "insert_column",
            "cell",
            "swap_columns",
            "bom",
            "crlf",
        ]
    ),
    st.integers(0, 10_000),
    st.integers(0, 10_000),
    st.binary(max_size=12),
)


@pytest.mark.parametrize("kind", ["gyro", "star"])
@FUZZ
@given(ops=st.lists(OPS, min_size=1, max_size=3))
def test_mutated_csv_is_read_or_refused(fuzz_dir: Path, kind: str, ops: list[tuple[Any, ...]]) -> None:
    raw = _base(fuzz_dir, kind, ".csv").read_bytes()
    for op in ops:
        raw = _mutate(raw, op)
    p = fuzz_dir / f"fuzz_{kind}.csv"
    p.write_bytes(raw)
    _read_or_refuse(kind, p)


# ------------------------------------------------------------------------------------ Parquet

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")


def _column_variant(values: np.ndarray, variant: int, row: int) -> Any:
    v = values.astype(np.float64).copy()
    n = len(v)
    if variant == 0:
        v[row % n] = np.nan
        return pa.array(v)
    if variant == 1:
        v[row % n] = np.inf
        return pa.array(v)
    if variant == 2:
        v[row % n] = 1e308
        return pa.array(v)
    if variant == 3:
        items: list[float | None] = list(v)
        items[row % n] = None
        return pa.array(items, type=pa.float64())
    if variant == 4:
        s = [repr(float(x)) for x in v]
        s[row % n] = "n/a"
        return pa.array(s)
    if variant == 5:
        return pa.array(np.round(v).astype(np.int64))
    if variant == 6:
        return pa.array(v.astype(np.float32))
    if variant == 7:
        return pa.array((v != 0).tolist())
    if variant == 8:
        return pa.array(np.arange(n).astype("datetime64[s]"))
    if variant == 9:
        return pa.array([[float(x)] for x in v])
    return pa.array(v).dictionary_encode() if variant == 10 else pa.array([b"\x00\xff"] * n)


@pytest.mark.parametrize("kind", ["gyro", "star"])
@settings(FUZZ, max_examples=PARQUET_EXAMPLES)
@given(
    column=st.integers(0, 6),
    variant=st.integers(0, 11),
    row=st.integers(0, N_ROWS - 1),
    rename=st.sampled_from(["", "swap", "drop", "extra", "duplicate_name"]),
)
def test_mutated_parquet_table_is_read_or_refused(
    fuzz_dir: Path, kind: str, column: int, variant: int, row: int, rename: str
) -> None:
    table = pq.read_table(_base(fuzz_dir, kind, ".parquet"))
    names = list(table.column_names)
    j = column % len(names)
    cols = [table.column(k).combine_chunks() for k in range(len(names))]
    cols[j] = _column_variant(np.asarray(cols[j].to_numpy(zero_copy_only=False)), variant, row)
    if rename == "swap":
        names[0], names[j] = names[j], names[0]
    elif rename == "drop":
        del names[j], cols[j]
    elif rename == "extra":
        names.append("extra")
        cols.append(pa.array(["x"] * N_ROWS))
    elif rename == "duplicate_name":
        names[j] = names[(j + 1) % len(names)]
    p = fuzz_dir / f"fuzz_{kind}.parquet"
    pq.write_table(pa.table(cols, names=names), p)
    _read_or_refuse(kind, p)


BYTE_OPS = st.tuples(
    st.sampled_from(["flip", "truncate", "delete"]), st.integers(0, 10_000), st.integers(0, 255), st.just(b"")
)


@pytest.mark.parametrize("kind", ["gyro", "star"])
@settings(FUZZ, max_examples=PARQUET_EXAMPLES)
@given(ops=st.lists(BYTE_OPS, min_size=1, max_size=3))
def test_corrupted_parquet_bytes_are_read_or_refused(fuzz_dir: Path, kind: str, ops: list[tuple[Any, ...]]) -> None:
    raw = _base(fuzz_dir, kind, ".parquet").read_bytes()
    for op in ops:
        raw = _mutate(raw, op)
    p = fuzz_dir / f"fuzz_bytes_{kind}.parquet"
    p.write_bytes(raw)
    _read_or_refuse(kind, p)


def test_fuzz_budget_is_recorded(fault_row: FaultRow) -> None:
    fault_row(
        PART,
        f"mutated CSV/Parquet files (byte flips, truncation, rows/columns inserted, NaN/inf, huge numbers, swapped "
        f"columns, BOM, CRLF, Arrow types and nulls): {2 * CSV_EXAMPLES} CSV + {4 * PARQUET_EXAMPLES} Parquet cases",
        "the readers' checks (hypothesis, derandomized)",
        "valid data or one TelemetryError line naming the file; never another exception",
    )
