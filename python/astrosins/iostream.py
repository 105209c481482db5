"""Telemetry files read and written in pieces, for passes that need not fit in memory
(``astrosins estimate``; docs/telemetry.md "Long passes").

The readers are those of :mod:`astrosins.io`, chunk by chunk: CSV in batches of rows
(:func:`astrosins.csvtext.parse_chunks`), Parquet by record batches. Every check and message is
kept — rows counted from 1 over the whole file, ``file:line:`` for CSV, time increasing across
the chunks, the cut last line, NaN, non-unit quaternions; a file with several faults may see
another one named first (the first in file order). A star file read in pieces must also be in
time order across its heads (:class:`StarOrderError`; :mod:`astrosins.streaming` then reads it
whole). The estimate writer appends rows as they come to a temporary file renamed over the target
at the end (:func:`astrosins.atomic.atomic_path`): a failure part-way leaves nothing behind.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np

from astrosins import csvtext, io
from astrosins.io import TelemetryError
from astrosins.telemetry import EstimateData, GyroData, StarData

#: Rows per chunk: 65 536 gyro rows are 1 024 s at 64 Hz, 2 MB as float64 (the parsed text of a
#: CSV chunk is ≈ 30 MB while it is converted).
CHUNK_ROWS = 1 << 14


class StarOrderError(TelemetryError):
    """A star file whose rows go back in time across heads (a file of one head after the other):
    valid, but not readable in time order one piece at a time."""


def table_chunks(path: str | Path, chunk_rows: int = CHUNK_ROWS) -> Iterator[io._Table]:
    """The file's columns as float64, ``chunk_rows`` rows at a time (at least one chunk, empty for a
    file without data rows), each chunk a table whose rows count on from the previous one."""
    path = io.check_input_file(Path(path))
    if io._is_parquet(path):
        yield from _parquet_chunks(path, chunk_rows)
        return
    row0 = 0
    try:
        for header, rows, lines in csvtext.parse_chunks(path, chunk_rows):
            io._check_header(path, header)
            data = np.array(rows, dtype=object).reshape(len(rows), len(header))
            table = io._Table(path, {}, np.asarray(lines, dtype=np.int64), row0)
            for j, name in enumerate(header):
                table.cols[name] = io._floats(table, name, data[:, j])
            yield table
            row0 += len(rows)
    except OSError as exc:
        raise TelemetryError(f"{path}: cannot be read ({exc.strerror})") from None


def _parquet_chunks(path: Path, chunk_rows: int) -> Iterator[io._Table]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    def unreadable(exc: BaseException) -> TelemetryError:
        return TelemetryError(f"{path}: not a readable Parquet file ({io._one_line(exc)})")

    try:
        # No pre-buffering of whole column chunks and no reader threads: 30 MB less held (measured).
        pf = pq.ParquetFile(path, pre_buffer=False)
        schema = pf.schema_arrow
    except Exception as exc:  # pyarrow raises several types (and MemoryError) for a malformed file
        raise unreadable(exc) from None
    io._check_header(path, schema.names)
    for f in schema:
        if not io._numeric_arrow_type(pa, f.type):
            raise TelemetryError(f"{path}: column {f.name}: Arrow type {f.type} is not a number column")
    batches = pf.iter_batches(batch_size=chunk_rows, use_threads=False)
    row0 = 0
    while True:
        try:
            batch = next(batches, None)
        except Exception as exc:
            raise unreadable(exc) from None
        if batch is None:
            break
        table = io._Table(path, {}, None, row0)
        for name in batch.schema.names:
            column = batch.column(name)
            if column.null_count:
                first = int(np.nonzero(np.asarray(column.is_null().to_numpy(zero_copy_only=False)))[0][0])
                raise TelemetryError(f"{table.at(first)}, column {name}: missing value (null)")
            try:
                values = np.asarray(column.to_numpy(zero_copy_only=False))
            except Exception as exc:  # e.g. a dictionary of another type
                why = io._one_line(exc)
                raise TelemetryError(f"{path}: column {name}: cannot be read as numbers ({why})") from None
            table.cols[name] = io._floats(table, name, values)
        yield table
        row0 += batch.num_rows
    if row0 == 0:
        yield io._Table(path, {name: np.zeros(0) for name in schema.names}, None, 0)


def gyro_chunks(path: str | Path, chunk_rows: int = CHUNK_ROWS) -> Iterator[GyroData]:
    """:func:`astrosins.io.read_gyro` in chunks (its checks, time increasing across chunks)."""
    last: tuple[float, int] | None = None
    n = 0
    for table in table_chunks(path, chunk_rows):
        t, *d = io._require(table, io.GYRO_COLUMNS)
        if last is not None and t[0] <= last[0]:
            raise io.time_error(table, 0, float(t[0]), last[0], last[1])
        io._check_increasing(table, t)
        n += len(t)
        last = (float(t[-1]), table.row(len(t) - 1))
        yield GyroData(t, np.column_stack(d))
    if n < 2:
        raise io.too_few_gyro_rows(Path(path), n)


def star_chunks(path: str | Path, chunk_rows: int = CHUNK_ROWS) -> Iterator[StarData]:
    """:func:`astrosins.io.read_star` in chunks (its checks, time increasing within each head across
    chunks), and time never going back across heads (else :class:`StarOrderError`)."""
    last_of_head: dict[int | None, tuple[float, int]] = {}
    last: tuple[float, int] | None = None
    for table in table_chunks(path, chunk_rows):
        star, head = io.star_columns(table)
        t = star.t
        heads = np.zeros(len(t), dtype=np.int64) if head is None else head
        groups: list[int | None] = [None] if head is None else [int(h) for h in np.unique(head)]
        for hd in groups:
            idx = np.arange(len(t)) if hd is None else np.nonzero(heads == hd)[0]
            what = "" if hd is None else f" within head {hd}"
            before = last_of_head.get(hd)
            if before is not None and t[idx[0]] <= before[0]:
                raise io.time_error(table, int(idx[0]), float(t[idx[0]]), before[0], before[1], what)
            io._check_increasing(table, t, idx, what)
            last_of_head[hd] = (float(t[idx[-1]]), table.row(int(idx[-1])))
        _check_time_order(table, t, last)
        last = (float(t[-1]), table.row(len(t) - 1))
        yield star


def _check_time_order(table: io._Table, t: np.ndarray, last: tuple[float, int] | None) -> None:
    prev = np.concatenate([[last[0] if last else -np.inf], t[:-1]])
    bad = np.nonzero(t < prev)[0]
    if len(bad):
        i = int(bad[0])
        row_prev = table.row(i - 1) if i > 0 else (last[1] if last else 0)
        raise StarOrderError(
            f"{table.at(i)}, column t: {t[i]:.9g} is earlier than {prev[i]:.9g} at row {row_prev} "
            "(another head's): read in pieces, a star file must be in time order across its heads"
        )


class EstimateWriter:
    """The estimate file of :func:`astrosins.io.write_estimate` written chunk by chunk: the same
    columns, header and number formats (a CSV file byte for byte the same), one Parquet row group
    per chunk; renamed over ``path`` only when the ``with`` block succeeds."""

    def __init__(self, path: str | Path, *, method: str, epoch: str = "") -> None:
        self.path = Path(path)
        self.meta = io.header_pairs({"method": method, "epoch": epoch})
        self.rows = 0
        self._stack = contextlib.ExitStack()
        self._tmp: Path | None = None
        self._fh: IO[str] | None = None
        self._parquet: Any = None
        self._columns: tuple[str, ...] = ()

    def __enter__(self) -> EstimateWriter:
        self._tmp = self._stack.enter_context(io.atomic_path(self.path))
        return self

    def write(self, est: EstimateData) -> None:
        """Appends the rows of ``est`` (every chunk with the same columns: σ, quality)."""
        cols, ints, data = io.estimate_columns(est)
        if self._tmp is None:
            raise RuntimeError("EstimateWriter.write outside its with block")
        if not self._columns:
            self._columns = cols
            self._open(cols, ints)
        elif cols != self._columns:
            raise ValueError(f"{self.path}: a chunk with columns {cols} after {self._columns}")
        if self._parquet is not None:
            import pyarrow as pa

            arrays = [pa.array(data[:, j].astype(np.int64) if c in ints else data[:, j]) for j, c in enumerate(cols)]
            self._parquet.write_table(pa.table(arrays, schema=self._parquet.schema))
        elif self._fh is not None and len(data):
            np.savetxt(self._fh, data, delimiter=",", fmt=io.csv_formats(cols, ints))
        self.rows += len(data)

    def _open(self, cols: tuple[str, ...], ints: tuple[str, ...]) -> None:
        assert self._tmp is not None
        if io._is_parquet(self.path):
            import pyarrow as pa
            import pyarrow.parquet as pq

            fields = [pa.field(c, pa.int64() if c in ints else pa.float64()) for c in cols]
            schema = pa.schema(fields, metadata={f"astrosins:{k}": v for k, v in self.meta.items()} or None)
            self._parquet = self._stack.enter_context(pq.ParquetWriter(self._tmp, schema))
        else:
            self._fh = self._stack.enter_context(open(self._tmp, "w", encoding="utf-8"))
            self._fh.write(io.csv_header(cols, self.meta) + "\n")

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> bool | None:
        return self._stack.__exit__(exc_type, exc, tb)
