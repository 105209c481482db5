"""Validation of the arrays given to the Python API, in one place.

Every entry point that hands telemetry arrays to the native core (:func:`astrosins.sins.run_sins`,
:func:`astrosins.baselines.run_mekf` and ``run_smoother``, :func:`astrosins.calibrate.calibrate`,
:func:`astrosins.estimate.run` and ``retime_star``) calls :func:`checked_inputs` first. A bad
array raises :class:`InputArrayError` (a ``ValueError``) naming the array and its first bad
element by its numpy index (from 0, ``gyro.dtheta[17, 2]``); files are checked by the readers,
whose rows count from 1 (:mod:`astrosins.io`).

What is accepted (docs/faults.md, "Python API"):

* dtype: float64 in either byte order, or integers below 2**53 (converted exactly). Refused:
  float32/float16 (7 significant digits: a time tag of 43200 s known to ±2 ms, a quaternion to
  1e-7 = 0.02″ — convert with ``.astype(np.float64)`` if that is what the data are), complex,
  bool (except ``valid``), object and text arrays;
* memory layout: anything numpy can index (Fortran order, strided views, big-endian, read-only);
  it is copied into C order, native byte order — a lossless conversion, so it is done, not refused;
* shape: ``t`` 1-D, ``dtheta`` (N, 3) with N = len(t) ≥ 2, ``q`` (M, 4), ``valid``/``head`` (M,);
* time in seconds: a gyro period longer than 1 s, a star period (valid rows) longer than 10 s is
  refused, naming the unit the tags look like (a 32 Hz gyro tagged in milliseconds has a period of
  31.25; :func:`time_unit_problem`);
* values: finite everywhere, except the quaternion of an invalid star row (``valid`` False),
  which may hold anything as in a file; gyro time strictly increasing; star time never going
  backwards within a head (two samples retimed onto one gyro instant share it; a file's star
  time must increase); ``valid`` 0/1, ``head`` integral.
"""

from __future__ import annotations

import math
from typing import Any, overload

import numpy as np

from astrosins.telemetry import F64, GyroData, StarData, mean_period

#: Integers up to this magnitude convert to float64 exactly.
MAX_EXACT_INT = 2**53
#: Head indices are small integers (−1 = the combined AS).
MAX_HEAD_INDEX = 2**31 - 1
#: A gyro delivers increments at 1 Hz or faster (DESIGN.md §3: 32–200 Hz), a star tracker its
#: quaternions at 0.1 Hz or faster (1–10 Hz): a longer period means a time column not in seconds.
#: Periods down to 0.1 ms (10 kHz) and 10 ms (100 Hz) are plausible in seconds.
GYRO_PERIOD_RANGE_S = (1e-4, 1.0)
STAR_PERIOD_RANGE_S = (1e-2, 10.0)
#: The unit a time column may be in by mistake, its symbol and its size in seconds.
TIME_UNITS = (("milliseconds", "ms", 1e-3), ("microseconds", "µs", 1e-6), ("nanoseconds", "ns", 1e-9))
#: Among the units that give a plausible period, the likeliest gives the one nearest 64 Hz (gyro),
#: 4 Hz (star tracker).
TYPICAL_PERIOD_S = {"gyro": 1.0 / 64.0, "star": 0.25}


class InputArrayError(ValueError):
    """An array given to the API that the estimators cannot use; names the array and the index."""


def time_unit_problem(t: F64, sensor: str = "gyro") -> str | None:
    """Why the time tags ``t`` of a ``"gyro"`` or ``"star"`` stream are not seconds (their period
    is longer than the slowest such sensor's), naming the likely unit; None when they may be."""
    lo, hi = GYRO_PERIOD_RANGE_S if sensor == "gyro" else STAR_PERIOD_RANGE_S
    period = mean_period(np.sort(np.asarray(t, dtype=np.float64)))
    if not period > hi:
        return None
    fits = [
        (abs(math.log(period * f / TYPICAL_PERIOD_S[sensor])), unit, sym, period * f)
        for unit, sym, f in TIME_UNITS
        if lo <= period * f <= hi
    ]
    slowest = "gyro (1 Hz)" if sensor == "gyro" else "star tracker (0.1 Hz)"
    what = (
        f"the {sensor} period is {period:.6g} (spacing of the time tags): {1.0 / period:.3g} Hz if in seconds, "
        f"slower than any {slowest}"
    )
    if not fits:
        return f"{what}; give t in seconds"
    _, unit, sym, seconds = min(fits)
    return f"{what}; t looks like {unit} ({period:.6g} {sym} = {1.0 / seconds:.4g} Hz): give t in seconds"


def _index(name: str, flat: int, shape: tuple[int, ...]) -> str:
    return f"{name}[{', '.join(str(int(i)) for i in np.unravel_index(flat, shape))}]"


def _array(name: str, value: Any, ndim: int, cols: int | None = None, rows: int | None = None) -> np.ndarray:
    """``value`` as an array of a real dtype and the given shape (not yet converted, not checked)."""
    try:
        a = np.asarray(value)
    except (ValueError, TypeError) as exc:  # e.g. ragged nested lists
        raise InputArrayError(f"{name}: not an array of numbers ({exc})") from None
    kind = a.dtype.kind
    if kind == "f" and a.dtype.itemsize < 8:
        raise InputArrayError(
            f"{name}: dtype {a.dtype} keeps 7 significant digits (a time tag of 43200 s to ±2 ms); "
            "give float64 (.astype(np.float64) if the data really are single precision)"
        )
    if kind not in "fiu" and not (kind == "b" and name.endswith(".valid")):
        raise InputArrayError(f"{name}: dtype {a.dtype} is not a real number type (give float64)")
    if kind in "iu" and a.size and int(np.max(np.abs(a.astype(np.float64)))) > MAX_EXACT_INT:
        raise InputArrayError(f"{name}: integers beyond 2**53 do not convert exactly to float64")
    want = ("N",) if ndim == 1 else ("N", cols)
    if a.ndim != ndim or (cols is not None and a.shape[1] != cols):
        raise InputArrayError(f"{name}: shape {a.shape}, expected ({', '.join(map(str, want))})")
    if rows is not None and a.shape[0] != rows:
        raise InputArrayError(f"{name}: {a.shape[0]} rows, expected {rows} (one per time tag)")
    return a


def _float64(name: str, value: Any, ndim: int, cols: int | None = None, rows: int | None = None) -> F64:
    """A C-contiguous native float64 copy (or view) of the validated array."""
    return np.ascontiguousarray(_array(name, value, ndim, cols, rows), dtype=np.float64)


def _finite(name: str, a: np.ndarray, rows: np.ndarray | None = None) -> None:
    bad = ~np.isfinite(a)
    if rows is not None:
        bad &= rows.reshape((-1,) + (1,) * (a.ndim - 1))
    if bad.any():
        flat = int(np.flatnonzero(bad)[0])
        raise InputArrayError(f"{_index(name, flat, a.shape)} is {float(a.flat[flat])}: every value must be finite")


def _increasing(name: str, t: F64, idx: np.ndarray | None = None, what: str = "", strict: bool = True) -> None:
    idx = np.arange(len(t)) if idx is None else idx
    d = np.diff(t[idx])
    bad = np.nonzero(d <= 0 if strict else d < 0)[0]
    if len(bad):
        i, prev = int(idx[bad[0] + 1]), int(idx[bad[0]])
        word = "does not increase" if strict else "goes backwards"
        raise InputArrayError(f"{name}[{i}] = {float(t[i])!r} {word}{what} ({name}[{prev}] = {float(t[prev])!r})")


def check_gyro(gyro: GyroData, name: str = "gyro") -> GyroData:
    """The gyro stream as native float64 arrays, at least 2 samples, finite, time increasing."""
    t = _float64(f"{name}.t", gyro.t, 1)
    if len(t) < 2:
        raise InputArrayError(f"{name}.t: {len(t)} samples; at least 2 are needed (Tq is their spacing)")
    d = _float64(f"{name}.dtheta", gyro.dtheta, 2, 3, len(t))
    _finite(f"{name}.t", t)
    _finite(f"{name}.dtheta", d)
    _increasing(f"{name}.t", t)
    unit = time_unit_problem(t)
    if unit is not None:
        raise InputArrayError(f"{name}.t: {unit}")
    return GyroData(t, d)


def check_star(star: StarData, name: str = "star") -> StarData:
    """The star stream as native arrays; an invalid row's quaternion is not checked."""
    t = _float64(f"{name}.t", star.t, 1)
    m = len(t)
    q = _float64(f"{name}.q", star.q, 2, 4, m)
    v = _array(f"{name}.valid", star.valid, 1, rows=m)
    if v.dtype.kind != "b":
        bad = np.nonzero((v != 0) & (v != 1))[0]
        if len(bad):
            raise InputArrayError(f"{name}.valid[{int(bad[0])}] is {v[bad[0]]}: 0 or 1 (False or True)")
    valid = np.ascontiguousarray(v, dtype=bool)
    h = _float64(f"{name}.head", star.head, 1, rows=m)
    _finite(f"{name}.t", t)
    _finite(f"{name}.q", q, rows=valid)
    _finite(f"{name}.head", h)
    bad = np.nonzero((h != np.round(h)) | (np.abs(h) > MAX_HEAD_INDEX))[0]
    if len(bad):
        i = int(bad[0])
        raise InputArrayError(f"{name}.head[{i}] is {h[i]}: a head index is an integer")
    head = h.astype(np.int64)
    for hd in np.unique(head):
        _increasing(f"{name}.t", t, np.nonzero(head == hd)[0], f" within head {hd}", strict=False)
    unit = time_unit_problem(t[valid], "star")
    if unit is not None:
        raise InputArrayError(f"{name}.t: {unit}")
    return StarData(t, q, valid, head)


@overload
def checked_inputs(
    gyro: GyroData, star: StarData, initial_quaternion: Any = None
) -> tuple[GyroData, StarData, F64 | None]: ...
@overload
def checked_inputs(
    gyro: GyroData, star: StarData | None = None, initial_quaternion: Any = None
) -> tuple[GyroData, StarData | None, F64 | None]: ...
def checked_inputs(
    gyro: GyroData, star: StarData | None = None, initial_quaternion: Any = None
) -> tuple[GyroData, StarData | None, F64 | None]:
    """The one check of every API entry point: ``gyro``, ``star`` (optional) and the initial
    quaternion (optional, 4 finite numbers), as validated native float64 copies."""
    q0 = None
    if initial_quaternion is not None:
        q0 = _float64("initial_quaternion", np.asarray(initial_quaternion).reshape(-1), 1)
        if q0.shape != (4,):
            raise InputArrayError(f"initial_quaternion: expected 4 numbers, got {q0.shape[0]}")
        _finite("initial_quaternion", q0)
    return check_gyro(gyro), None if star is None else check_star(star), q0
