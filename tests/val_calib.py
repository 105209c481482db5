"""Validation of the offline calibration on the simulator (source: the paper's §8–9 and the
project's accuracy goal below). Truth: the simulator's m, Δ, b (``tel.meta``).

Goal on the paper's scenario: |m̂ − m| ≤ 5 ppm (0.0005 %) and |Δ̂ − Δ| ≤ 1″ per axis on every seed,
noise-limited with no systematic part. The table with more seeds and sets is
docs/accuracy-calibration.md (scripts/accuracy_calibration.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from astrosins import calibrate as cm
from astrosins.simulate import simulate
from astrosins.units import RAD_PER_ARCSEC

# The project's goal on the paper's scenario (50× and 3× finer than the paper's 0.025 % and 3″).
GOAL_M = 5e-6
GOAL_DELTA_ARCSEC = 1.0
# Noise-free: the simulator needs positive noise; 1e-9″ is none. The methods leave ≈1e-11 in m and
# ≈1e-4″ in Δ (Rust tests); 1e-8 and 0.01″ (1 % of the goal) prove there is no systematic part.
NOISE_FREE_M_TOL = 1e-8
NOISE_FREE_DELTA_TOL_ARCSEC = 0.01
# Another parameter set (larger m, Δ, b of other signs): its noise floor is the paper's (≈0.2–0.5″
# per axis RMS, docs/accuracy-calibration.md), whose 3σ tail reaches ≈1.1″ on one run in ten.
# The check there is the goal for m and statistical consistency for Δ: within 4 reported σ (the
# consistency over many seeds is tests/val_calib_noise.py).
CONSISTENCY_SIGMAS = 4.0
PAPER_SEEDS = [1, 2, 3, 4, 5, 6]
# The goal holds for the rigid LS (the default) and the paper's estimator; the linear LS of the full
# M is noisier on this anisotropic motion (docs) and is checked for consistency only.
GOAL_METHODS = ("rigid", "paper")


def _noise_free_overrides() -> dict[str, object]:
    ov: dict[str, object] = {"gyro.noise_arcsec_per_increment": 0.0}
    for h in range(3):
        ov[f"star.head[{h}].cross_boresight_noise_arcsec"] = 1e-9
        ov[f"star.head[{h}].about_boresight_noise_arcsec"] = 1e-9
    return ov


def _errors(tel, est):
    dm = float(est["scale_error"]) - float(tel.meta.scale_error)
    dd = (np.asarray(est["misalignment_rad"]) - np.asarray(tel.meta.misalignment_rad)) / RAD_PER_ARCSEC
    return dm, dd


@pytest.mark.slow
def test_goal_on_the_paper_scenario_every_seed():
    for seed in PAPER_SEEDS:
        tel = simulate(None, seed=seed)
        rep = cm.calibrate_report(tel.gyro, tel.star)
        for method in GOAL_METHODS:
            dm, dd = _errors(tel, rep[method])
            assert abs(dm) <= GOAL_M, f"seed {seed} {method}: |Δm| = {abs(dm) * 1e6:.2f} ppm"
            assert np.max(np.abs(dd)) <= GOAL_DELTA_ARCSEC, f"seed {seed} {method}: ΔΔ = {dd} arcsec"
        # The linear LS: within its reported (window-correlated) uncertainty.
        j = rep["joint"]
        dm, dd = _errors(tel, j)
        assert abs(dm) <= CONSISTENCY_SIGMAS * j["scale_error_sigma_corr"]
        assert np.all(np.abs(dd) <= CONSISTENCY_SIGMAS * np.asarray(j["misalignment_sigma_corr_rad"]) / RAD_PER_ARCSEC)


def test_noise_free_paper_scenario_has_no_systematic_error():
    tel = simulate(None, seed=1, overrides=_noise_free_overrides())
    rep = cm.calibrate_report(tel.gyro, tel.star)
    for method in cm.METHODS:
        dm, dd = _errors(tel, rep[method])
        assert abs(dm) < NOISE_FREE_M_TOL, f"{method}: {dm}"
        assert np.max(np.abs(dd)) < NOISE_FREE_DELTA_TOL_ARCSEC, f"{method}: {dd}"
        db = (np.asarray(rep[method]["bias_rad_s"]) - np.asarray(tel.meta.bias_rad_s)) / RAD_PER_ARCSEC
        assert np.max(np.abs(db)) < 1e-4, f"{method}: bias error {db} arcsec/s"


@pytest.mark.slow
def test_another_parameter_set():
    ov = {
        "gyro.scale_error": -2.5e-3,
        "gyro.misalignment_arcsec": [-60.0, 45.0, 100.0],
        "gyro.bias_arcsec_s": [-2.0, 1.5, 0.5],
    }
    for seed in (101, 102, 103, 104):
        tel = simulate(None, seed=seed, overrides=ov)
        for method in ("rigid", "joint"):
            cal = cm.calibrate(tel.gyro, tel.star, method=method)
            dm, dd = _errors(tel, {"scale_error": cal.scale_error, "misalignment_rad": cal.misalignment_rad})
            assert abs(dm) <= GOAL_M, f"seed {seed} {method}: {dm * 1e6:.2f} ppm"
            sig = np.asarray(cal.stats["misalignment_sigma_rad"]) / RAD_PER_ARCSEC
            assert np.all(np.abs(dd) <= CONSISTENCY_SIGMAS * sig), f"seed {seed} {method}: {dd} vs σ {sig}"
        # The bias comes out too (the paper's estimate, from the routes, alternated with m and Δ).
        b = np.asarray(cal.stats["paper"]["bias_rad_s"]) / RAD_PER_ARCSEC
        assert np.allclose(b, [-2.0, 1.5, 0.5], atol=0.05)  # ″/s: ≈0.01″/s noise, 5σ


# The simulator's increments against eq. (1) with S^Δ from scipy (not the core's matrix the
# estimators use): a transposed S^Δ or a sign error moves the off-diagonal elements of the fitted
# matrix by 2|Δ| ≈ 2.9e-4; integrating the truth rates by the trapezoid rule leaves ≈ 3e-6.
INCREMENT_MATRIX_TOL = 3e-5


def test_simulated_increments_follow_eq1_with_an_independent_dcm():
    from scipy.spatial.transform import Rotation

    tel = simulate(None, seed=1, overrides={"gyro.noise_arcsec_per_increment": 0.0})
    tq = float(tel.meta.tq_s)
    w = tel.truth.omega  # at t = 0 and at every gyro time
    x = 0.5 * (w[:-1] + w[1:]) * tq - np.asarray(tel.meta.bias_rad_s) * tq
    fitted = np.linalg.lstsq(x, tel.gyro.dtheta, rcond=None)[0].T  # dtheta ≈ M x
    s_delta = Rotation.from_rotvec(tel.meta.misalignment_rad).inv().as_matrix()  # S^Δ = C(Λ^Δ)ᵀ
    expected = (1.0 - float(tel.meta.scale_error)) * s_delta
    assert np.max(np.abs(fitted - expected)) < INCREMENT_MATRIX_TOL
    assert np.max(np.abs(fitted - expected.T)) > 5 * INCREMENT_MATRIX_TOL  # the transposed one differs
