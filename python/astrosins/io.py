"""Telemetry files of DESIGN.md §3: CSV with a header row, or Parquet with the same column names.

Readers validate what they read and raise :class:`TelemetryError` naming the file, the row and the
column (missing column, unparsable value, NaN, time not increasing, non-unit quaternion beyond
:data:`QUAT_NORM_TOL`). Rows are numbered from 1 for the first data row (its line is row + 1 in a
CSV file, after the header). Writers are atomic: a temporary file in the same directory is renamed
over the target, so a reader never sees half a file and a failed write leaves nothing behind.

A file may carry ``key = value`` metadata (an estimate's ``method`` and ``epoch``): in a CSV as
``# key = value`` lines before the header row, in Parquet as schema metadata ``astrosins:key``
(:func:`read_header`).
"""

from __future__ import annotations

import contextlib
import csv
import itertools
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from astrosins.telemetry import F64, EstimateData, GyroData, StarData, TruthData

# A quaternion written with 7+ significant digits is unit to ~1e-7; beyond 1e-6 it is not a rotation.
QUAT_NORM_TOL = 1e-6

GYRO_COLUMNS = ("t", "dtheta_x", "dtheta_y", "dtheta_z")
STAR_COLUMNS = ("t", "q0", "q1", "q2", "q3")
STAR_OPTIONAL = ("valid", "head")
TRUTH_COLUMNS = ("t", "q0", "q1", "q2", "q3", "wx", "wy", "wz")
ESTIMATE_COLUMNS = ("t", "q0", "q1", "q2", "q3", "wx", "wy", "wz", "bx", "by", "bz")
SIGMA_COLUMNS = ("sx", "sy", "sz")


class TelemetryError(ValueError):
    """A telemetry file that cannot be used as it is; the message names file, row and column."""


class OutputPathError(ValueError):
    """An output path that cannot be written (a directory where a file is wanted, a file in the way
    of a directory, no permission); raised before any work is done, so nothing is left behind."""


# ------------------------------------------------------------------------------------------ paths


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


def _check_parent(path: Path) -> None:
    """The nearest existing ancestor of ``path`` must be a writable directory (the rest is created)."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise OutputPathError(f"{path}: cannot be created, {parent} is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputPathError(f"{path}: cannot be written, directory {parent} is not writable")


def check_output_file(path: str | os.PathLike[str], inputs: Sequence[str | os.PathLike[str] | None] = ()) -> Path:
    """Checks, before any work, that a file can be written at ``path`` and that it is none of the
    ``inputs`` (``--out`` naming the gyro file would replace the telemetry); returns it as a Path."""
    path = Path(path)
    for src in inputs:
        if src is not None and path.exists() and Path(src).exists() and path.samefile(src):
            raise OutputPathError(f"{path}: is also an input file; writing it would replace the input")
    if path.is_dir():
        raise OutputPathError(f"{path}: is a directory; give a file name to write")
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputPathError(f"{path}: exists and is not writable")
    _check_parent(path)
    return path


def check_output_dir(path: str | os.PathLike[str]) -> Path:
    """Checks, before any work, that ``path`` is (or can be created as) a writable directory."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputPathError(f"{path}: exists and is a file, not a directory")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise OutputPathError(f"{path}: directory is not writable")
        return path
    _check_parent(path)
    return path


# ----------------------------------------------------------------------------------------- reading


def _is_parquet(path: Path) -> bool:
    return path.suffix.lower() in (".parquet", ".pq")


def _read_columns(path: Path) -> dict[str, np.ndarray]:
    """All columns of a CSV or Parquet file as float64 arrays (``str`` where unparsable)."""
    check_input_file(path)
    if _is_parquet(path):
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(path)
        except Exception as exc:  # pyarrow raises several types for a malformed file
            raise TelemetryError(f"{path}: not a readable Parquet file ({exc})") from exc
        _check_header(path, table.column_names)
        return {
            name: _floats(path, name, np.asarray(table.column(name).to_numpy(zero_copy_only=False)))
            for name in table.column_names
        }
    return _read_csv(path)


def _check_header(path: Path, header: Sequence[str]) -> None:
    seen: set[str] = set()
    for name in header:
        if name in seen:
            raise TelemetryError(f"{path}: column {name} appears twice in the header")
        seen.add(name)
    if len(header) == 1 and any(sep in header[0] for sep in ";\t "):
        raise TelemetryError(f"{path}: header {header[0]!r} is one column; the file must be comma-separated")


def _comment_lines(path: Path) -> list[str]:
    """The ``#`` lines before the header row of a CSV file."""
    with path.open(newline="", encoding="utf-8-sig") as fh:
        return [line.rstrip("\r\n") for line in itertools.takewhile(lambda x: x.startswith("#"), fh)]


def read_header(path: str | os.PathLike[str]) -> dict[str, str]:
    """The ``key = value`` metadata of a CSV (``# key = value`` lines before the header row) or
    Parquet file (schema metadata ``astrosins:key``); other comment lines are ignored."""
    path = check_input_file(path)
    if _is_parquet(path):
        import pyarrow.parquet as pq

        raw = pq.read_schema(path).metadata or {}
        return {k.decode()[len("astrosins:") :]: v.decode() for k, v in raw.items() if k.startswith(b"astrosins:")}
    pairs = (line.lstrip("#").split("=", 1) for line in _comment_lines(path))
    return {p[0].strip(): p[1].strip() for p in pairs if len(p) == 2 and p[0].strip()}


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    skipped = len(_comment_lines(path))
    # utf-8-sig: a byte-order mark (spreadsheet exports) must not become part of the first column name.
    with path.open(newline="", encoding="utf-8-sig") as fh:
        reader = csv.reader(itertools.islice(fh, skipped, None))
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise TelemetryError(f"{path}: empty file (no header row)") from None
        rows = list(reader)
    _check_header(path, header)
    width = len(header)
    for i, r in enumerate(rows, start=1):
        if len(r) != width and any(c.strip() for c in r):
            line = i + 1 + skipped
            raise TelemetryError(f"{path}: row {i} (line {line}) has {len(r)} fields, the header has {width}")
    rows = [r for r in rows if any(c.strip() for c in r)]
    data = np.array(rows, dtype=object).reshape(len(rows), width)
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        out[name] = _floats(path, name, data[:, j])
    return out


def _floats(path: Path, column: str, values: np.ndarray) -> np.ndarray:
    try:
        return values.astype(np.float64)
    except (TypeError, ValueError):
        for i, v in enumerate(values, start=1):
            try:
                float(v)
            except (TypeError, ValueError):
                raise TelemetryError(f"{path}: row {i}, column {column}: {v!r} is not a number") from None
        raise


def _require(path: Path, cols: dict[str, np.ndarray], names: Sequence[str]) -> list[np.ndarray]:
    missing = [n for n in names if n not in cols]
    if missing:
        raise TelemetryError(f"{path}: missing column(s) {', '.join(missing)} (found: {', '.join(cols)})")
    arrays = []
    for n in names:
        a = np.asarray(cols[n], dtype=np.float64)
        bad = np.nonzero(~np.isfinite(a))[0]
        if len(bad):
            raise TelemetryError(f"{path}: row {bad[0] + 1}, column {n}: value is {float(a[bad[0]])} (not finite)")
        arrays.append(a)
    if arrays and len(arrays[0]) == 0:
        raise TelemetryError(f"{path}: no data rows")
    return arrays


def _check_increasing(path: Path, t: F64, strict: bool = True, what: str = "t") -> None:
    d = np.diff(t)
    bad = np.nonzero(d <= 0 if strict else d < 0)[0]
    if len(bad):
        i = bad[0] + 2  # 1-based row of the offending (second) sample
        word = "does not increase" if strict else "goes backwards"
        raise TelemetryError(f"{path}: row {i}, column {what}: time {word} ({t[i - 2]:.9g} then {t[i - 1]:.9g})")


def _check_quaternions(path: Path, q: F64) -> F64:
    n = np.linalg.norm(q, axis=1)
    bad = np.nonzero(np.abs(n - 1.0) > QUAT_NORM_TOL)[0]
    if len(bad):
        i = bad[0]
        raise TelemetryError(
            f"{path}: row {i + 1}, columns q0..q3: quaternion norm {n[i]:.9f} is not 1 (tolerance {QUAT_NORM_TOL})"
        )
    return q / n[:, None]


def read_gyro(path: str | Path) -> GyroData:
    """Gyro stream: ``t, dtheta_x, dtheta_y, dtheta_z`` (rad over (t − Tq, t], gyro axes)."""
    path = Path(path)
    t, *d = _require(path, _read_columns(path), GYRO_COLUMNS)
    if len(t) < 2:
        raise TelemetryError(f"{path}: {len(t)} data row; at least 2 are needed (Tq is their spacing)")
    _check_increasing(path, t)
    return GyroData(t, np.column_stack(d))


def read_star(path: str | Path) -> StarData:
    """Star stream: ``t, q0..q3`` and optional ``valid`` (0/1), ``head`` (int).

    Time must increase within each head (heads may share instants)."""
    path = Path(path)
    cols = _read_columns(path)
    t, *q = _require(path, cols, STAR_COLUMNS)
    quat = _check_quaternions(path, np.column_stack(q))
    valid = None
    if "valid" in cols:
        (v,) = _require(path, cols, ("valid",))
        bad = np.nonzero((v != 0) & (v != 1))[0]
        if len(bad):
            raise TelemetryError(f"{path}: row {bad[0] + 1}, column valid: {v[bad[0]]} is not 0 or 1")
        valid = v.astype(bool)
    head = None
    if "head" in cols:
        (h,) = _require(path, cols, ("head",))
        if np.any(h != np.round(h)):
            i = int(np.nonzero(h != np.round(h))[0][0])
            raise TelemetryError(f"{path}: row {i + 1}, column head: {h[i]} is not an integer")
        head = h.astype(np.int64)
    for hd in np.unique(head) if head is not None else [None]:
        sel = np.ones(len(t), bool) if hd is None else head == hd
        idx = np.nonzero(sel)[0]
        d = np.diff(t[idx])
        bad = np.nonzero(d <= 0)[0]
        if len(bad):
            row = idx[bad[0] + 1] + 1
            raise TelemetryError(f"{path}: row {row}, column t: time does not increase (head {hd})")
    return StarData.from_arrays(t, quat, valid, head)


def check_same_clock(gyro: GyroData, star: StarData, gyro_path: str | Path, star_path: str | Path) -> None:
    """Gyro and star time tags share one clock (DESIGN.md §3): at least one valid star sample must lie
    within the gyro span (a file with no valid sample is left to the estimator). Otherwise the files
    are from different passes or clocks (e.g. one in seconds of day, the other from 0), and every
    estimator would fail with a less direct message."""
    t0, t1 = float(gyro.t[0]) - gyro.tq_s, float(gyro.t[-1])
    ts = star.t[star.valid]
    if len(ts) and not np.any((ts >= t0) & (ts <= t1)):
        raise TelemetryError(
            f"{star_path}: no valid star time within the gyro span of {gyro_path} "
            f"[{t0:.6g}, {t1:.6g}] s (star t from {ts[0]:.6g} to {ts[-1]:.6g} s); both must use one clock"
        )


def read_truth(path: str | Path) -> TruthData:
    """Truth stream: ``t, q0..q3, wx, wy, wz`` (simulation)."""
    path = Path(path)
    t, *rest = _require(path, _read_columns(path), TRUTH_COLUMNS)
    _check_increasing(path, t)
    q = _check_quaternions(path, np.column_stack(rest[:4]))
    return TruthData(t, q, np.column_stack(rest[4:]))


def read_estimate(path: str | Path) -> EstimateData:
    """Estimate stream: ``t, q0..q3, wx, wy, wz, bx, by, bz`` (+ optional ``sx, sy, sz`` 1σ [rad])."""
    path = Path(path)
    cols = _read_columns(path)
    t, *rest = _require(path, cols, ESTIMATE_COLUMNS)
    _check_increasing(path, t)
    q = _check_quaternions(path, np.column_stack(rest[:4]))
    sigma = np.column_stack(_require(path, cols, SIGMA_COLUMNS)) if "sx" in cols else None
    meta = read_header(path)
    omega, bias = np.column_stack(rest[4:7]), np.column_stack(rest[7:10])
    return EstimateData(t, q, omega, bias, meta.get("method", ""), sigma, meta.get("epoch", ""))


# ----------------------------------------------------------------------------------------- writing


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yields a temporary path beside ``path``; renames it over ``path`` only if the block succeeds.

    The file gets the usual permissions (0666 less the umask), not mkstemp's owner-only 0600; an
    unusable target raises :class:`OutputPathError` naming ``path`` (never the temporary name)."""
    path = check_output_file(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        os.chmod(tmp_path, default_mode())
        yield tmp_path
        try:
            os.replace(tmp_path, path)
        except OSError as exc:
            raise OutputPathError(f"{path}: cannot be written ({exc.strerror})") from None
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yields a temporary directory beside ``path``; only if the block succeeds is every file in it
    moved into ``path`` (created if missing; other files already there are kept), each by an atomic
    rename. A failure part-way leaves ``path`` as it was (no partial set of outputs)."""
    path = check_output_dir(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"))
    try:
        os.chmod(tmp, default_mode(directory=True))  # mkdtemp's 0700 would become path's mode
        yield tmp
        if not path.exists():
            os.replace(tmp, path)
            return
        _move_into(tmp, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _move_into(src: Path, dst: Path) -> None:
    """Moves every entry of ``src`` into the existing directory ``dst``, merging subdirectories
    that exist on both sides (a second ``demo`` into the same folder replaces its figures/)."""
    for entry in sorted(src.iterdir()):
        target = dst / entry.name
        if entry.is_dir() and target.is_dir():
            _move_into(entry, target)
        else:
            os.replace(entry, target)


def default_mode(directory: bool = False) -> int:
    """The permissions a plain ``open``/``mkdir`` would give (0666 or 0777 less the umask)."""
    mask = os.umask(0)
    os.umask(mask)
    return (0o777 if directory else 0o666) & ~mask


def write_table(
    path: str | Path,
    columns: Sequence[str],
    data: np.ndarray,
    int_columns: Sequence[str] = (),
    header: dict[str, str] | None = None,
) -> None:
    """Writes an (N, len(columns)) array as CSV (full float precision) or Parquet, atomically, with
    the ``header`` metadata that :func:`read_header` returns."""
    path = Path(path)
    data = np.asarray(data, dtype=np.float64)
    if data.ndim != 2 or data.shape[1] != len(columns):
        raise ValueError(f"{path}: data of shape {data.shape} for {len(columns)} columns")
    header = {k: v for k, v in (header or {}).items() if v}
    for k, v in header.items():
        if "\n" in k + v or "=" in k or not k.strip():
            raise ValueError(f"{path}: header entry {k!r} = {v!r} cannot be written on one line")
    with atomic_path(path) as tmp:
        if _is_parquet(path):
            import pyarrow as pa
            import pyarrow.parquet as pq

            arrays = [
                pa.array(data[:, j].astype(np.int64) if c in int_columns else data[:, j]) for j, c in enumerate(columns)
            ]
            meta = {f"astrosins:{k}": v for k, v in header.items()} or None
            pq.write_table(pa.table(arrays, names=list(columns), metadata=meta), tmp)
        else:
            fmt = ["%d" if c in int_columns else "%.17g" for c in columns]
            top = "".join(f"# {k} = {v}\n" for k, v in header.items())
            np.savetxt(tmp, data, delimiter=",", header=top + ",".join(columns), comments="", fmt=fmt)


def write_gyro(path: str | Path, gyro: GyroData) -> None:
    write_table(path, GYRO_COLUMNS, np.column_stack([gyro.t, gyro.dtheta]))


def write_star(path: str | Path, star: StarData) -> None:
    data = np.column_stack([star.t, star.q, star.valid.astype(np.float64), star.head.astype(np.float64)])
    write_table(path, (*STAR_COLUMNS, *STAR_OPTIONAL), data, int_columns=STAR_OPTIONAL)


def write_truth(path: str | Path, truth: TruthData) -> None:
    write_table(path, TRUTH_COLUMNS, np.column_stack([truth.t, truth.q, truth.omega]))


def write_estimate(path: str | Path, est: EstimateData) -> None:
    cols: tuple[str, ...] = ESTIMATE_COLUMNS
    parts = [est.t, est.q, est.omega, est.bias]
    if est.sigma is not None:
        cols = (*cols, *SIGMA_COLUMNS)
        parts.append(est.sigma)
    write_table(path, cols, np.column_stack(parts), header={"method": est.method, "epoch": est.epoch})
