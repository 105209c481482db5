"""Error metrics on constructed cases whose answer is known exactly."""

from __future__ import annotations

import numpy as np

from astrosins import attitude as att
from astrosins import metrics
from astrosins.telemetry import EstimateData, Segment, TruthData
from astrosins.units import ARCSEC_PER_RAD, RAD_PER_ARCSEC

# Round trip through rotation vectors of arcsec-sized errors: far below 1e-9 arcsec.
METRIC_TOL_ARCSEC = 1e-9


def test_known_errors_are_recovered(rng: np.random.Generator) -> None:
    n = 400
    t = np.arange(n) * 0.25
    q = att.normalize(rng.normal(size=(n, 4)))
    w = rng.normal(scale=1e-3, size=(n, 3))
    err_rad = rng.normal(scale=2.0 * RAD_PER_ARCSEC, size=(n, 3))
    q_est = att.multiply(q, att.from_rotvec(err_rad))
    b_true = np.array([1.0, -0.8, 0.3]) * RAD_PER_ARCSEC
    est = EstimateData(t, q_est, w + 1e-6, np.tile(b_true * 1.02, (n, 1)))
    e = metrics.errors(est, TruthData(t, q, w), b_true)
    np.testing.assert_allclose(e.attitude_arcsec, err_rad * ARCSEC_PER_RAD, atol=METRIC_TOL_ARCSEC)
    np.testing.assert_allclose(e.rate_arcsec_s, 1e-6 * ARCSEC_PER_RAD, rtol=1e-9)
    assert e.bias_arcsec_s is not None
    np.testing.assert_allclose(e.bias_arcsec_s, np.tile(0.02 * b_true * ARCSEC_PER_RAD, (n, 1)), rtol=1e-9)


def test_match_times_skips_unshared_instants() -> None:
    ia, ib = metrics.match_times(np.array([0.0, 0.1, 0.25, 0.5]), np.array([0.0, 0.25, 0.5, 0.75]))
    assert ia.tolist() == [0, 2, 3]
    assert ib.tolist() == [0, 1, 2]


def test_segment_masks_and_settling() -> None:
    t = np.linspace(0.0, 10.0, 11)
    segs = [
        Segment("M1", "route", 0.0, 4.0),
        Segment("RM1", "maneuver", 4.0, 6.0),
        Segment("M2", "route", 6, 10),
    ]
    assert metrics.segment_mask(t, segs, "maneuver").tolist() == [t_ in (4.0, 5.0) for t_ in t]
    assert metrics.segment_mask(t, segs, "route")[-1]  # the last segment includes its end
    err = np.zeros((11, 3))
    err[:3, 0] = 1.0  # above 5 % of |b| = 1 until t = 2
    err[5, 0] = 0.2  # a later excursion moves the settling time
    assert metrics.bias_settling_time(t, err, np.array([1.0, 0, 0]), 0.05) == 6.0
