"""SINS batch speed from Python on the paper's scenario (and the MEKF beside it when built).

    .venv/bin/python benches/bench_sins.py [repeats]

Prints the best-of-N wall time of `run_sins` (whole 240 s pass, 7680 gyro samples) and per gyro
sample, and the MEKF's on the same telemetry with the ratio when `astrosins.baselines` is present.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

from astrosins.config import calibration_from_telemetry, noise_from_telemetry
from astrosins.simulate import simulate
from astrosins.sins import SinsConfig, run_sins


def best(fn: Callable[[], object], repeats: int) -> float:
    out = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - t0)
    return out


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    tel = simulate(None, seed=1)
    noise = noise_from_telemetry(tel)
    m = tel.meta
    cal = calibration_from_telemetry(tel)
    n = len(tel.gyro)
    t_sim = best(lambda: simulate(None, seed=1), repeats)
    cfg = SinsConfig(tp_s=m.tp_s)
    t_sins = best(lambda: run_sins(tel.gyro, tel.star, cfg, noise=noise, calibration=cal), repeats)
    print(f"simulate (paper, 240 s):       {1e3 * t_sim:7.2f} ms")
    print(f"run_sins (paper, {n} samples): {1e3 * t_sins:7.2f} ms = {1e9 * t_sins / n:6.0f} ns per gyro sample")
    try:
        from astrosins import baselines  # type: ignore[attr-defined,unused-ignore]

        def mekf() -> object:
            return baselines.run_mekf(tel.gyro, tel.star, None, noise=noise, calibration=cal)

        t_mekf = best(mekf, repeats)
        print(f"run_mekf (same data):          {1e3 * t_mekf:7.2f} ms; MEKF / SINS = {t_mekf / t_sins:.2f}")
    except (ImportError, AttributeError):
        print("run_mekf: astrosins.baselines not in this build")


if __name__ == "__main__":
    main()
