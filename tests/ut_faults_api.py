"""Faults of the arrays given to the Python API (docs/faults.md, "Python API"): NaN/inf, wrong dtype,
shape or memory layout into run_sins, run_mekf, run_smoother, calibrate and estimate.run raise one
ValueError naming the array and the first bad index, or (memory layout) give bit-identical results."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from astrosins import baselines, calibrate, estimate, simulate, sins
from astrosins.telemetry import GyroData, StarData, Telemetry
from astrosins.validate import InputArrayError
from conftest import FaultRow

PART = "Python API"
ENTRY_POINTS: dict[str, Callable[[GyroData, StarData], Any]] = {
    "run_sins": sins.run_sins,
    "run_mekf": baselines.run_mekf,
    "run_smoother": baselines.run_smoother,
    "calibrate": calibrate.calibrate,
    "estimate.run": lambda g, s: estimate.run("mekf-gated", g, s),
}


@pytest.fixture(scope="module")
def tel() -> Telemetry:
    return simulate.simulate()


def _with(arr: np.ndarray, index: tuple[int, ...], value: float) -> np.ndarray:
    out = arr.copy()
    out[index] = value
    return out


def _gyro(g: GyroData, t: Any = None, d: Any = None) -> GyroData:
    return GyroData(g.t if t is None else t, g.dtheta if d is None else d)


def _star(s: StarData, q: Any = None, valid: Any = None) -> StarData:
    return StarData(s.t, s.q if q is None else q, s.valid if valid is None else valid, s.head)


Change = Callable[[GyroData, StarData], tuple[GyroData, StarData]]
BAD_ARRAYS: list[tuple[str, Change, str]] = [
    (
        "NaN increment",
        lambda g, s: (_gyro(g, d=_with(g.dtheta, (100, 1), np.nan)), s),
        r"gyro\.dtheta\[100, 1\] is nan",
    ),
    ("inf time tag", lambda g, s: (_gyro(g, t=_with(g.t, (7,), np.inf)), s), r"gyro\.t\[7\] is inf"),
    (
        "NaN in a valid star quaternion",
        lambda g, s: (g, _star(s, q=_with(s.q, (30, 2), np.nan))),
        r"star\.q\[30, 2\] is nan",
    ),
    (
        "gyro time going backwards",
        lambda g, s: (_gyro(g, t=_with(g.t, (50,), g.t[48])), s),
        r"gyro\.t\[50\] = .* does not",
    ),
    (
        "complex increments",
        lambda g, s: (_gyro(g, d=g.dtheta.astype(complex)), s),
        r"gyro\.dtheta: dtype complex128 is not",
    ),
    (
        "float32 time tags",
        lambda g, s: (_gyro(g, t=g.t.astype(np.float32)), s),
        r"gyro\.t: dtype float32 keeps 7 significant",
    ),
    ("object array", lambda g, s: (g, _star(s, q=s.q.astype(object))), r"star\.q: dtype object is not a real number"),
    (
        "increments of shape (N, 4)",
        lambda g, s: (_gyro(g, d=np.ones((len(g), 4))), s),
        r"gyro\.dtheta: shape \(7680, 4\), expected",
    ),
    ("one increment missing", lambda g, s: (_gyro(g, d=g.dtheta[:-1]), s), r"gyro\.dtheta: 7679 rows, expected 7680"),
    (
        "time tags as a column",
        lambda g, s: (_gyro(g, t=g.t[:, None]), s),
        r"gyro\.t: shape \(7680, 1\), expected \(N\)",
    ),
    (
        "valid = 2",
        lambda g, s: (g, _star(s, valid=_with(s.valid.astype(float), (4,), 2.0))),
        r"star\.valid\[4\] is 2\.0",
    ),
]


@pytest.mark.parametrize("entry", ENTRY_POINTS)
@pytest.mark.parametrize(("what", "change", "message"), BAD_ARRAYS)
def test_bad_arrays_are_refused_naming_array_and_index(
    tel: Telemetry, entry: str, what: str, change: Change, message: str, fault_row: FaultRow
) -> None:
    gyro, star = change(tel.gyro, tel.star)
    with pytest.raises(InputArrayError, match=message) as exc:
        ENTRY_POINTS[entry](gyro, star)
    assert isinstance(exc.value, ValueError)
    if entry == "run_sins":
        fault_row(PART, f"{what} (every entry point)", "validate.checked_inputs", f"ValueError: {exc.value}")


def test_initial_quaternion_is_checked(tel: Telemetry) -> None:
    with pytest.raises(InputArrayError, match=r"initial_quaternion\[2\] is nan"):
        sins.run_sins(tel.gyro, None, initial_quaternion=[1.0, 0.0, np.nan, 0.0])
    with pytest.raises(InputArrayError, match="initial_quaternion: expected 4 numbers, got 3"):
        sins.run_sins(tel.gyro, None, initial_quaternion=[1.0, 0.0, 0.0])


def test_invalid_rows_may_hold_nan_through_the_api(tel: Telemetry, fault_row: FaultRow) -> None:
    s = tel.star
    valid = s.valid.copy()
    valid[30:40] = False
    q = s.q.copy()
    q[30:40] = np.nan
    for entry in ("run_sins", "run_mekf"):
        a = ENTRY_POINTS[entry](tel.gyro, StarData(s.t, s.q, valid, s.head))
        b = ENTRY_POINTS[entry](tel.gyro, StarData(s.t, q, valid, s.head))
        np.testing.assert_array_equal(a.q, b.q)
    fault_row(
        PART, "NaN quaternions in invalid star rows", "finite check on valid rows only", "accepted; estimates identical"
    )


def _layouts(a: np.ndarray) -> dict[str, np.ndarray]:
    wide = np.zeros((a.shape[0], 2 * a.shape[1]) if a.ndim == 2 else (2 * a.shape[0],))
    strided = wide[:, ::2] if a.ndim == 2 else wide[::2]
    strided[...] = a
    ro = a.copy()
    ro.setflags(write=False)
    return {"fortran": np.asfortranarray(a), "strided": strided, "big-endian": a.astype(">f8"), "read-only": ro}


@pytest.mark.parametrize("layout", ["fortran", "strided", "big-endian", "read-only"])
def test_memory_layouts_are_converted_with_identical_results(tel: Telemetry, layout: str, fault_row: FaultRow) -> None:
    g = GyroData(_layouts(tel.gyro.t)[layout], _layouts(tel.gyro.dtheta)[layout])
    s = StarData(_layouts(tel.star.t)[layout], _layouts(tel.star.q)[layout], tel.star.valid, tel.star.head)
    assert not g.dtheta.flags.c_contiguous or layout in ("big-endian", "read-only")
    for entry in ("run_sins", "run_mekf", "calibrate"):
        ref, got = ENTRY_POINTS[entry](tel.gyro, tel.star), ENTRY_POINTS[entry](g, s)
        if entry == "calibrate":
            assert (got.scale_error, got.misalignment_rad) == (ref.scale_error, ref.misalignment_rad)
        else:
            np.testing.assert_array_equal(got.q, ref.q)
            np.testing.assert_array_equal(got.bias, ref.bias)
    fault_row(
        PART,
        f"{layout} arrays",
        "numpy flags and dtype byte order",
        "copied into C order, native float64; results bit-identical",
    )
