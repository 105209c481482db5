"""astrosins.rates: the one rate filter every estimator's rows use (SG derivative of the accumulated
angle at the gyro nodes). Independent truth: a cubic body rate per axis, whose increments are its
exact integrals (closed form here), is reproduced exactly by the order-3 filter, causal and centred;
the calibration is undone (S^Δ from scipy); a row off the gyro clock is refused naming it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from astrosins import rates
from astrosins.telemetry import Calibration, EstimateData, GyroData

TQ = 1.0 / 32.0
# A cubic rate [rad/s] per axis: ω(t) = c0 + c1 t + c2 t² + c3 t³ (|ω| ≲ 0.05 rad/s over 20 s).
COEFFS = np.array([[0.01, -0.02, 0.005], [1e-3, 2e-3, -1e-3], [-1e-4, 5e-5, 2e-4], [2e-6, -3e-6, 1e-6]])
# Rounding: increments ≈ 1e-3 rad summed over ≤ 33 nodes with SG weights ≤ ~10: ≈ 1e-13 rad/s.
EXACT_TOL_RAD_S = 1e-12


def _omega(t: np.ndarray) -> np.ndarray:
    return np.stack([sum(COEFFS[k, a] * t**k for k in range(4)) for a in range(3)], axis=1)


def _angle(t: np.ndarray) -> np.ndarray:
    return np.stack([sum(COEFFS[k, a] * t ** (k + 1) / (k + 1) for k in range(4)) for a in range(3)], axis=1)


def _gyro(n: int = 640) -> GyroData:
    t = np.arange(1, n + 1) * TQ
    return GyroData(t, _angle(t) - _angle(t - TQ))


@pytest.mark.parametrize("causal", [True, False])
def test_a_cubic_rate_is_reproduced_exactly(causal: bool) -> None:
    g = _gyro()
    t = g.t[40:-40:7]
    w = rates.gyro_rate_at(g, t, causal=causal)
    assert np.max(np.abs(w - _omega(t))) < EXACT_TOL_RAD_S


def test_windows_follow_their_spans() -> None:
    assert rates.window_for(1 / 32, causal=False) == 17  # ≈ 0.5 s, the SINS's default
    assert rates.window_for(1 / 32, causal=True) == 25  # ≈ 0.75 s
    assert rates.window_for(1 / 64, causal=True) == rates.MAX_WINDOW
    assert rates.window_for(1 / 4, causal=False) == 5


def test_the_calibration_is_undone() -> None:
    g = _gyro()
    m, delta = 1e-3, np.array([2e-4, -1e-4, 3e-4])
    s_delta = Rotation.from_rotvec(delta).as_matrix().T  # S^Δ = C(Λ^Δ)ᵀ
    measured = GyroData(g.t, (1.0 - m) * g.dtheta @ s_delta.T)
    t = g.t[100:110]
    w = rates.gyro_rate_at(measured, t, Calibration(m, tuple(delta)), causal=False)  # type: ignore[arg-type]
    assert np.max(np.abs(w - _omega(t))) < EXACT_TOL_RAD_S


def test_with_node_rate_adds_the_rows_bias() -> None:
    g = _gyro()
    t = g.t[50:60]
    b = np.full((10, 3), 3e-6)
    est = EstimateData(t, np.tile([1.0, 0, 0, 0], (10, 1)), np.zeros((10, 3)), b)
    out = rates.with_node_rate(est, g, causal=True)
    assert np.max(np.abs(out.omega - (_omega(t) + b))) < EXACT_TOL_RAD_S


def test_a_row_off_the_gyro_clock_is_refused_naming_it() -> None:
    g = _gyro()
    with pytest.raises(ValueError, match="t_rows row 2"):
        rates.gyro_rate_at(g, np.array([g.t[3], g.t[4] + 0.3 * TQ]), causal=True)
