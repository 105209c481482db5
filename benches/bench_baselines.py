"""Side-by-side speed of the MEKF baseline, in one process: the Rust core through the Python API
(`astrosins.baselines.run_mekf`, wall time and the native part alone), the RTS smoother, and a plain
NumPy MEKF of the same equations (the kind of reference implementation users already have), on the
paper's 240 s scenario. The NumPy filter also cross-checks the result (largest attitude difference).

Run: ``.venv/bin/python benches/bench_baselines.py [REPEATS]``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the NumPy reference MEKF

from astrosins import attitude as att
from astrosins import baselines as bl
from astrosins.config import calibration_from_telemetry, noise_from_telemetry
from astrosins.simulate import simulate
from astrosins.units import ARCSEC_PER_RAD
from ut_baselines_support import numpy_mekf


def best(fn, repeats: int) -> float:  # type: ignore[no-untyped-def]
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    tel = simulate(None, seed=1)
    noise = noise_from_telemetry(tel)
    cal = calibration_from_telemetry(tel)
    n = len(tel.gyro)
    core = min(bl.run_mekf_detailed(tel.gyro, tel.star, noise=noise, calibration=cal).core_s for _ in range(repeats))
    t_api = best(lambda: bl.run_mekf(tel.gyro, tel.star, noise=noise, calibration=cal), repeats)
    t_sm = best(lambda: bl.run_smoother(tel.gyro, tel.star, noise=noise, calibration=cal), repeats)
    t0 = time.perf_counter()
    q_np = numpy_mekf(tel, noise, cal)
    t_np = time.perf_counter() - t0
    est = bl.run_mekf(tel.gyro, tel.star, noise=noise, calibration=cal, output_period_s=tel.gyro.tq_s)
    diff = float(np.max(np.linalg.norm(att.attitude_error(q_np, est.q), axis=1))) * ARCSEC_PER_RAD
    print(f"paper scenario: {n} gyro samples, {len(tel.star)} AS samples; best of {repeats}")
    print(f"{'run':34s} {'total [ms]':>11s} {'per gyro sample [ns]':>21s}")
    rows = [
        ("MEKF, Rust core only", core),
        ("MEKF, Python API (run_mekf)", t_api),
        ("MEKF + RTS smoother, Python API", t_sm),
        ("MEKF, NumPy reference (1 run)", t_np),
    ]
    for name, t in rows:
        print(f"{name:34s} {1e3 * t:11.2f} {1e9 * t / n:21.0f}")
    print(f"NumPy / astrosins API: {t_np / t_api:.0f}x; largest attitude difference {diff:.2e} arcsec")


if __name__ == "__main__":
    main()
