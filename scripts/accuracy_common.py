"""What the accuracy generators of the paper's scheme share (scripts/accuracy_paper.py,
scripts/accuracy_rates.py): the scenarios, the passes simulated once per seed, the summaries over
seeds (median and spread), the tests' independent NumPy MEKF on the estimate rows."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "scripts"), str(ROOT / "tests")]

from astrosins import metrics, rates  # noqa: E402
from astrosins.config import calibration_from_telemetry, noise_from_telemetry  # noqa: E402
from astrosins.simulate import simulate  # noqa: E402
from astrosins.sins import SinsConfig, run_sins  # noqa: E402
from astrosins.telemetry import Calibration, EstimateData, Telemetry  # noqa: E402
from ut_baselines_support import numpy_mekf_with_bias  # noqa: E402

OTHER_B = {
    "gyro.bias_arcsec_s": [-2.0, 0.5, 1.5],
    "gyro.scale_error": -2.0e-3,
    "gyro.misalignment_arcsec": [-40.0, 25.0, 5.0],
}
#: (label, scenario, overrides): the paper's, other b/m/Δ on its motion, agile, agile with jitter.
SETS: list[tuple[str, str | None, dict[str, Any]]] = [
    ("paper §9", None, {}),
    ("paper motion, other b/m/Δ", None, OTHER_B),
    ("agile (64 Hz, 2 heads, outages, outliers)", "agile", {}),
    ("agile with 1.7–12.5 Hz jitter", "agile-jitter", {}),
]


PAPER_SETTLE_S = 60.0  # "restored at 60 sec" (paper §9)


def spread(v: list[float], fmt: str) -> str:
    """Median (min–max) over the seeds; ∞ for a bias never within 5 %."""
    a = np.asarray(v, dtype=np.float64)

    def f(x: float) -> str:
        return "∞" if math.isinf(x) else fmt.format(x)

    return f"{f(float(np.median(a)))} ({f(float(a.min()))}–{f(float(a.max()))})"


class Runs:
    """The passes of each set (simulated once) and the estimators' summaries, cached."""

    def __init__(self, seeds: int) -> None:
        self.seeds = seeds
        self._tel: dict[tuple[int, int], Telemetry] = {}
        self.cache: dict[Any, Any] = {}

    def tel(self, i: int, seed: int) -> Telemetry:
        if (i, seed) not in self._tel:
            _, scenario, ov = SETS[i]
            self._tel[(i, seed)] = simulate(scenario, seed=seed, overrides=ov or None)
        return self._tel[(i, seed)]

    def seed_list(self, i: int) -> range:
        return range(1000 * (i + 1), 1000 * (i + 1) + self.seeds)


def sins_summary(tel: Telemetry, cfg: SinsConfig, cal: Calibration | None = None) -> dict[str, float]:
    cal = cal if cal is not None else calibration_from_telemetry(tel)
    return metrics.summary(run_sins(tel.gyro, tel.star, cfg, noise=noise_from_telemetry(tel), calibration=cal), tel)


def numpy_mekf_estimate(tel: Telemetry, cal: Calibration) -> EstimateData:
    """The tests' independent NumPy MEKF (tests/ut_baselines_support.py) on the rows of Tp, causal rate."""
    q, b = numpy_mekf_with_bias(tel, noise_from_telemetry(tel), cal)
    tp = float(tel.meta.tp_s)
    keep = np.abs(tel.gyro.t - np.round(tel.gyro.t / tp) * tp) <= 1e-6
    est = EstimateData(tel.gyro.t[keep], q[keep], np.zeros((int(keep.sum()), 3)), b[keep], method="numpy-mekf")
    return rates.with_node_rate(est, tel.gyro, cal, causal=True)


def restored(r: list[dict[str, float]]) -> str:
    return f"{sum(x['bias_settle_5pct_s'] <= PAPER_SETTLE_S for x in r)}/{len(r)}"


def calibrated_increments(tel: Telemetry, cal: Calibration) -> np.ndarray:
    """S^Δᵀ i/(1 − m) (S^Δᵀ = C(Λ^Δ)), body axes [rad]."""
    from astrosins import attitude as att

    c = att.to_dcm(att.from_rotvec(np.asarray(cal.misalignment_rad))) / (1.0 - cal.scale_error)
    return np.asarray(tel.gyro.dtheta @ c.T)
