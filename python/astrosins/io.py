"""Telemetry files of DESIGN.md §3: CSV with a header row, or Parquet with the same column names.

Readers validate what they read and raise :class:`TelemetryError` naming the file, the row and the
column (missing column, unparsable value, NaN, time not increasing, non-unit quaternion beyond
:data:`QUAT_NORM_TOL`, a cut last line, bytes that are not UTF-8 text). Rows are counted from 1
for the first data row (the header is not a row, nor is a blank line); a CSV message starts with
``file:line:``, the line of the file (header = line 1) an editor jumps to. Writers are atomic
(:mod:`astrosins.atomic`): a reader never sees half a file and a failed write leaves nothing behind.
docs/faults.md lists every defect and what the reader says.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from astrosins import csvtext
from astrosins.atomic import (  # re-exported: the writers of every module use them from here
    OutputPathError,
    atomic_dir,
    atomic_path,
    check_output_dir,
    check_output_file,
    default_mode,
)
from astrosins.telemetry import F64, EstimateData, GyroData, StarData, TruthData
from astrosins.validate import time_unit_problem

__all__ = [
    "OutputPathError",
    "TelemetryError",
    "atomic_dir",
    "atomic_path",
    "check_output_dir",
    "check_output_file",
    "default_mode",
]

# A quaternion written with 7+ significant digits is unit to ~1e-7; beyond 1e-6 it is not a rotation.
QUAT_NORM_TOL = 1e-6

# Rows per Parquet row group written: a reader holds one row group at a time (≈ 100 bytes a row).
PARQUET_ROW_GROUP_ROWS = 1 << 16

# Head indices are small integers (−1 = the combined AS); beyond this a value is not one.
MAX_HEAD_INDEX = 2**31 - 1

GYRO_COLUMNS = ("t", "dtheta_x", "dtheta_y", "dtheta_z")
STAR_COLUMNS = ("t", "q0", "q1", "q2", "q3")
STAR_OPTIONAL = ("valid", "head")
TRUTH_COLUMNS = ("t", "q0", "q1", "q2", "q3", "wx", "wy", "wz")
ESTIMATE_COLUMNS = ("t", "q0", "q1", "q2", "q3", "wx", "wy", "wz", "bx", "by", "bz")
SIGMA_COLUMNS = ("sx", "sy", "sz")

TelemetryError = csvtext.TelemetryError


def check_input_file(path: str | os.PathLike[str]) -> Path:
    """``path`` as a Path if it names a readable regular file, else :class:`TelemetryError`."""
    path = Path(path)
    if not path.exists():
        raise TelemetryError(f"{path}: no such file")
    if path.is_dir():
        raise TelemetryError(f"{path}: is a directory, not a file")
    if not os.access(path, os.R_OK):
        raise TelemetryError(f"{path}: not readable (permission denied)")
    return path


def read_text(path: str | os.PathLike[str], error: type[ValueError] = TelemetryError) -> str:
    """The text of a UTF-8 file (a byte-order mark dropped); a missing file or bytes that are not
    UTF-8 text raise ``error`` naming the file (and the line and byte offset)."""
    try:
        path = check_input_file(path)
        raw = path.read_bytes()
    except TelemetryError as exc:
        raise error(str(exc)) from None
    except OSError as exc:
        raise error(f"{path}: cannot be read ({exc.strerror})") from None
    return csvtext.decode(path, raw, error)


# ----------------------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class _Table:
    """The columns of a file as read (float64, or the raw values where unparsable), with the file
    line of each data row (CSV; None for Parquet) for the messages. A chunk of a file read in
    pieces (:mod:`astrosins.iostream`) starts at data row ``row0 + 1``."""

    path: Path
    cols: dict[str, np.ndarray]
    lines: np.ndarray | None
    row0: int = 0

    def row(self, i: int) -> int:
        """The file's row number (from 1) of the 0-based data row ``i``."""
        return self.row0 + i + 1

    def at(self, i: int) -> str:
        """``file:line: row r`` of the 0-based data row ``i`` (``file: row r`` for Parquet)."""
        where = f"{self.path}:{int(self.lines[i])}" if self.lines is not None else str(self.path)
        return f"{where}: row {self.row(i)}"


def _is_parquet(path: Path) -> bool:
    return path.suffix.lower() in (".parquet", ".pq")


def _read_table(path: Path) -> _Table:
    check_input_file(path)
    if _is_parquet(path):
        return _read_parquet(path)
    header, rows, lines = csvtext.parse(path, read_text(path))
    _check_header(path, header)
    data = np.array(rows, dtype=object).reshape(len(rows), len(header))
    table = _Table(path, {}, np.asarray(lines, dtype=np.int64))
    for j, name in enumerate(header):
        table.cols[name] = _floats(table, name, data[:, j])
    return table


def _numeric_arrow_type(pa: Any, kind: Any) -> bool:
    """Arrow column types read as numbers; text is parsed value by value (a bad one is named). A date
    or time column is refused: its integer ticks would silently become seconds."""
    t = pa.types
    checks = (t.is_integer, t.is_floating, t.is_boolean, t.is_decimal, t.is_string, t.is_large_string, t.is_dictionary)
    return any(is_kind(kind) for is_kind in checks)


def _read_parquet(path: Path) -> _Table:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        _check_header(path, pq.read_schema(path).names)
        parquet = pq.read_table(path)
    except TelemetryError:
        raise
    except Exception as exc:  # pyarrow raises several types (and MemoryError) for a malformed file
        raise TelemetryError(f"{path}: not a readable Parquet file ({_one_line(exc)})") from None
    table = _Table(path, {}, None)
    for name in parquet.column_names:
        column = parquet.column(name)
        if not _numeric_arrow_type(pa, column.type):
            raise TelemetryError(f"{path}: column {name}: Arrow type {column.type} is not a number column")
        if column.null_count:
            first = int(np.nonzero(np.asarray(column.is_null().to_numpy(zero_copy_only=False)))[0][0])
            raise TelemetryError(f"{table.at(first)}, column {name}: missing value (null)")
        try:
            values = np.asarray(column.to_numpy(zero_copy_only=False))
        except Exception as exc:  # e.g. a dictionary of another type
            raise TelemetryError(f"{path}: column {name}: cannot be read as numbers ({_one_line(exc)})") from None
        table.cols[name] = _floats(table, name, values)
    return table


def _one_line(exc: BaseException, limit: int = 200) -> str:
    """A library's message on one line (pyarrow's span several), cut to ``limit`` characters."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _check_header(path: Path, header: Sequence[str]) -> None:
    seen: set[str] = set()
    for name in header:
        if name in seen:
            raise TelemetryError(f"{path}: column {name} appears twice in the header")
        seen.add(name)
    if len(header) == 1 and any(sep in header[0] for sep in ";\t "):
        raise TelemetryError(f"{path}: header {header[0]!r} is one column; the file must be comma-separated")


def _floats(table: _Table, column: str, values: np.ndarray) -> np.ndarray:
    """A column as float64; the first value that is not a number is named with row and column."""
    try:
        return values.astype(np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        for i, v in enumerate(values):
            try:
                float(v)
            except (TypeError, ValueError, OverflowError):
                raise TelemetryError(f"{table.at(i)}, column {column}: {v!r} is not a number") from None
        raise TelemetryError(f"{table.path}: column {column}: not numbers ({_one_line(exc)})") from None


def _require(table: _Table, names: Sequence[str], rows: np.ndarray | None = None) -> list[np.ndarray]:
    """The named columns, each finite (on ``rows`` only, when given: other rows may hold anything)."""
    missing = [n for n in names if n not in table.cols]
    if missing:
        found = ", ".join(table.cols)
        raise TelemetryError(f"{table.path}: missing column(s) {', '.join(missing)} (found: {found})")
    arrays = []
    for n in names:
        a = np.asarray(table.cols[n], dtype=np.float64)
        bad = np.nonzero(~np.isfinite(a) if rows is None else ~np.isfinite(a) & rows)[0]
        if len(bad):
            raise TelemetryError(f"{table.at(int(bad[0]))}, column {n}: value is {float(a[bad[0]])} (not finite)")
        arrays.append(a)
    if arrays and len(arrays[0]) == 0:
        raise TelemetryError(f"{table.path}: no data rows")
    return arrays


def _check_increasing(table: _Table, t: F64, idx: np.ndarray | None = None, what: str = "") -> None:
    """Time strictly increasing (over the rows ``idx``, e.g. one head's, when given)."""
    idx = np.arange(len(t)) if idx is None else idx
    bad = np.nonzero(np.diff(t[idx]) <= 0)[0]
    if len(bad):
        i, prev = int(idx[bad[0] + 1]), int(idx[bad[0]])
        raise time_error(table, i, float(t[i]), float(t[prev]), table.row(prev), what)


def time_error(table: _Table, i: int, t_i: float, t_prev: float, row_prev: int, what: str = "") -> TelemetryError:
    """Row ``i``'s time does not increase after ``t_prev`` at file row ``row_prev``."""
    return TelemetryError(
        f"{table.at(i)}, column t: time does not increase{what} ({t_prev:.9g} at row {row_prev}, then {t_i:.9g})"
    )


def _check_quaternions(table: _Table, q: F64, rows: np.ndarray | None = None) -> F64:
    """Unit quaternions (on ``rows`` when given), renormalised; other rows are returned as read."""
    use = np.ones(len(q), dtype=bool) if rows is None else rows
    n = np.ones(len(q))
    with np.errstate(over="ignore", invalid="ignore"):  # a huge component gives an inf norm: refused below
        n[use] = np.linalg.norm(q[use], axis=1)
    bad = np.nonzero(np.abs(n - 1.0) > QUAT_NORM_TOL)[0]
    if len(bad):
        i = int(bad[0])
        raise TelemetryError(
            f"{table.at(i)}, columns q0..q3: quaternion norm {n[i]:.9f} is not 1 (tolerance {QUAT_NORM_TOL})"
        )
    return np.asarray(q / n[:, None], dtype=np.float64)


def read_gyro(path: str | Path) -> GyroData:
    """Gyro stream: ``t, dtheta_x, dtheta_y, dtheta_z`` (rad over (t − Tq, t], gyro axes)."""
    table = _read_table(Path(path))
    t, *d = _require(table, GYRO_COLUMNS)
    if len(t) < 2:
        raise too_few_gyro_rows(table.path, len(t))
    _check_increasing(table, t)
    check_gyro_time_unit(table.path, t)
    return GyroData(t, np.column_stack(d))


def too_few_gyro_rows(path: Path, n: int) -> TelemetryError:
    return TelemetryError(f"{path}: {n} data row; at least 2 are needed (Tq is their spacing)")


def read_star(path: str | Path) -> StarData:
    """Star stream: ``t, q0..q3`` and optional ``valid`` (0/1), ``head`` (int).

    An invalid row (``valid`` = 0) may hold any quaternion (0, NaN, not unit): it is kept as read and
    no estimator uses it; its time must still be finite. Time must increase within each head (heads
    may share instants)."""
    table = _read_table(Path(path))
    star, head = star_columns(table)
    for hd in np.unique(head) if head is not None else [None]:
        idx = np.arange(len(star)) if hd is None else np.nonzero(head == hd)[0]
        _check_increasing(table, star.t, idx, "" if hd is None else f" within head {hd}")
    check_star_time_unit(table.path, star)
    return star


def check_star_time_unit(path: str | Path, star: StarData) -> None:
    """The star time tags are seconds (:func:`astrosins.validate.time_unit_problem` on the valid rows)."""
    unit = time_unit_problem(star.t[star.valid], "star")
    if unit is not None:
        raise TelemetryError(f"{path}, column t: {unit}")


def check_gyro_time_unit(path: str | Path, t: np.ndarray) -> None:
    """The gyro time tags are seconds (:func:`astrosins.validate.time_unit_problem`)."""
    unit = time_unit_problem(t)
    if unit is not None:
        raise TelemetryError(f"{path}, column t: {unit}")


def star_columns(table: _Table) -> tuple[StarData, np.ndarray | None]:
    """The star stream of a table (:func:`read_star`'s checks but the time order) and its ``head``
    column as read (None without one)."""
    (t,) = _require(table, ("t",))
    valid = None
    if "valid" in table.cols:
        (v,) = _require(table, ("valid",))
        bad = np.nonzero((v != 0) & (v != 1))[0]
        if len(bad):
            raise TelemetryError(f"{table.at(int(bad[0]))}, column valid: {v[bad[0]]} is not 0 or 1")
        valid = v.astype(bool)
    q = np.column_stack(_require(table, STAR_COLUMNS[1:], rows=valid))
    quat = _check_quaternions(table, q, rows=valid)
    head = None
    if "head" in table.cols:
        (h,) = _require(table, ("head",))
        bad = np.nonzero((h != np.round(h)) | (np.abs(h) > MAX_HEAD_INDEX))[0]
        if len(bad):
            i = int(bad[0])
            raise TelemetryError(f"{table.at(i)}, column head: {h[i]} is not a head index (an integer)")
        head = h.astype(np.int64)
    return StarData.from_arrays(t, quat, valid, head), head


def check_same_clock(gyro: GyroData, star: StarData, gyro_path: str | Path, star_path: str | Path) -> None:
    """Gyro and star time tags share one clock (DESIGN.md §3): at least one valid star sample must lie
    within the gyro span (a file with no valid sample is left to the estimator). Otherwise the files
    are from different passes or clocks (e.g. one in seconds of day, the other from 0), and every
    estimator would fail with a less direct message."""
    t0, t1 = float(gyro.t[0]) - gyro.tq_s, float(gyro.t[-1])
    ts = star.t[star.valid]
    if len(ts) and not np.any((ts >= t0) & (ts <= t1)):
        raise clock_error(gyro_path, star_path, (t0, t1), (float(ts[0]), float(ts[-1])))


def clock_error(
    gyro_path: str | Path, star_path: str | Path, gyro_span: tuple[float, float], star_span: tuple[float, float]
) -> TelemetryError:
    """No valid star time within the gyro span (:func:`check_same_clock`)."""
    (t0, t1), (s0, s1) = gyro_span, star_span
    return TelemetryError(
        f"{star_path}: no valid star time within the gyro span of {gyro_path} "
        f"[{t0:.6g}, {t1:.6g}] s (star t from {s0:.6g} to {s1:.6g} s); both must use one clock"
    )


def read_truth(path: str | Path) -> TruthData:
    """Truth stream: ``t, q0..q3, wx, wy, wz`` (simulation)."""
    table = _read_table(Path(path))
    t, *rest = _require(table, TRUTH_COLUMNS)
    _check_increasing(table, t)
    q = _check_quaternions(table, np.column_stack(rest[:4]))
    return TruthData(t, q, np.column_stack(rest[4:]))


def read_header(path: str | os.PathLike[str]) -> dict[str, str]:
    """The ``key = value`` metadata of a CSV (``# key = value`` lines before the header row) or
    Parquet file (schema metadata ``astrosins:key``); other comment lines are ignored."""
    path = check_input_file(path)
    if _is_parquet(path):
        import pyarrow.parquet as pq

        try:
            raw = pq.read_schema(path).metadata or {}
        except Exception as exc:  # pyarrow raises several types for a file that is not Parquet
            raise TelemetryError(f"{path}: not a readable Parquet file ({_one_line(exc)})") from None
        return {k.decode()[len("astrosins:") :]: v.decode() for k, v in raw.items() if k.startswith(b"astrosins:")}
    return csvtext.comment_pairs(read_text(path))


def read_estimate(path: str | Path) -> EstimateData:
    """Estimate stream: ``t, q0..q3, wx, wy, wz, bx, by, bz`` (+ optional ``sx, sy, sz`` 1σ [rad] and
    ``quality`` 0/1); the method and the epoch of t = 0 from the header (:func:`read_header`)."""
    table = _read_table(Path(path))
    t, *rest = _require(table, ESTIMATE_COLUMNS)
    _check_increasing(table, t)
    q = _check_quaternions(table, np.column_stack(rest[:4]))
    sigma = np.column_stack(_require(table, SIGMA_COLUMNS)) if "sx" in table.cols else None
    quality = _require(table, ("quality",))[0] != 0.0 if "quality" in table.cols else None
    meta = read_header(path)
    omega, bias = np.column_stack(rest[4:7]), np.column_stack(rest[7:10])
    return EstimateData(t, q, omega, bias, meta.get("method", ""), sigma, meta.get("epoch", ""), quality=quality)


# ----------------------------------------------------------------------------------------- writing


def write_table(
    path: str | Path,
    columns: Sequence[str],
    data: np.ndarray,
    int_columns: Sequence[str] = (),
    header: dict[str, str] | None = None,
) -> None:
    """Writes an (N, len(columns)) array as CSV (full float precision) or Parquet, atomically, with
    the ``header`` metadata that :func:`read_header` returns (empty values are left out)."""
    meta = header_pairs(header)
    path = Path(path)
    data = np.asarray(data, dtype=np.float64)
    if data.ndim != 2 or data.shape[1] != len(columns):
        raise ValueError(f"{path}: data of shape {data.shape} for {len(columns)} columns")
    with atomic_path(path) as tmp:
        if _is_parquet(path):
            import pyarrow as pa
            import pyarrow.parquet as pq

            arrays = [
                pa.array(data[:, j].astype(np.int64) if c in int_columns else data[:, j]) for j, c in enumerate(columns)
            ]
            table = pa.table(arrays, names=list(columns))
            if meta:
                table = table.replace_schema_metadata({f"astrosins:{k}": v for k, v in meta.items()})
            pq.write_table(table, tmp, row_group_size=PARQUET_ROW_GROUP_ROWS)
        else:
            np.savetxt(
                tmp,
                data,
                delimiter=",",
                header=csv_header(columns, meta),
                comments="",
                fmt=csv_formats(columns, int_columns),
            )


def header_pairs(header: dict[str, str] | None) -> dict[str, str]:
    """The metadata written into a file's header (empty values left out)."""
    return {k: str(v) for k, v in (header or {}).items() if v not in (None, "")}


def csv_header(columns: Sequence[str], meta: dict[str, str]) -> str:
    """The ``# key = value`` lines and the column row of a CSV file (without the last line break)."""
    return "\n".join([*(f"# {k} = {v}" for k, v in meta.items()), ",".join(columns)])


def csv_formats(columns: Sequence[str], int_columns: Sequence[str]) -> list[str]:
    """Every float at full precision (17 significant digits), integers as such."""
    return ["%d" if c in int_columns else "%.17g" for c in columns]


def write_gyro(path: str | Path, gyro: GyroData) -> None:
    write_table(path, GYRO_COLUMNS, np.column_stack([gyro.t, gyro.dtheta]))


def write_star(path: str | Path, star: StarData) -> None:
    data = np.column_stack([star.t, star.q, star.valid.astype(np.float64), star.head.astype(np.float64)])
    write_table(path, (*STAR_COLUMNS, *STAR_OPTIONAL), data, int_columns=STAR_OPTIONAL)


def write_truth(path: str | Path, truth: TruthData) -> None:
    write_table(path, TRUTH_COLUMNS, np.column_stack([truth.t, truth.q, truth.omega]))


def estimate_columns(est: EstimateData) -> tuple[tuple[str, ...], tuple[str, ...], np.ndarray]:
    """(columns, integer columns, data) of the estimate file: the ``sx, sy, sz`` columns when the
    method gives σ, the ``quality`` column when it flags rows it cannot vouch for."""
    cols: tuple[str, ...] = ESTIMATE_COLUMNS
    parts = [est.t, est.q, est.omega, est.bias]
    if est.sigma is not None:
        cols = (*cols, *SIGMA_COLUMNS)
        parts.append(est.sigma)
    ints: tuple[str, ...] = ()
    if est.quality is not None:
        cols, ints = (*cols, "quality"), ("quality",)
        parts.append(np.asarray(est.quality, dtype=np.float64))
    return cols, ints, np.column_stack(parts)


def write_estimate(path: str | Path, est: EstimateData) -> None:
    """The estimate file (DESIGN.md §3), with its method and epoch in the header and, when the
    method flags rows it cannot vouch for, a ``quality`` column (1 = good, 0 = cannot vouch)."""
    cols, ints, data = estimate_columns(est)
    write_table(path, cols, data, int_columns=ints, header={"method": est.method, "epoch": est.epoch})
