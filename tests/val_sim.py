"""Validation of the sensor models against their specification (named tolerances, enough samples).

Source of the specification: the scenario files (docs/scenario.md) and the paper's §9 (AS error
0.33 arcsec 1σ per axis); DESIGN.md §7 for the gyro noise (0.013 arcsec per 1/32 s increment).
"""

from __future__ import annotations

import numpy as np
import pytest

from astrosins import attitude
from astrosins.simulate import simulate
from astrosins.telemetry import Telemetry
from astrosins.units import ARCSEC_PER_RAD, DEG_PER_RAD

SEEDS = (1, 2, 3, 4, 5)  # 5 × 961 star samples, 5 × 7680 × 3 gyro noise samples
# Tolerance on a sample standard deviation: 4σ of its estimator, σ_s ≈ σ/√(2N) (normal data):
# a false failure has probability ≈ 6e-5 per check.
N_SIGMA = 4.0


def _std_tol(sigma: float, n: int) -> float:
    return N_SIGMA * sigma / np.sqrt(2.0 * n)


@pytest.fixture(scope="module")
def runs() -> list[Telemetry]:
    return [simulate(seed=s) for s in SEEDS]


def _star_errors(tel: Telemetry, q: np.ndarray) -> np.ndarray:
    """Body-axes attitude error (arcsec) of star quaternions q against the truth at the star times."""
    assert tel.truth is not None
    k = np.searchsorted(tel.truth.t, tel.star.t)
    return attitude.attitude_error(tel.truth.q[k], q) * ARCSEC_PER_RAD


def test_combined_as_noise_is_033_arcsec_per_axis(runs: list[Telemetry]) -> None:
    e = np.vstack([_star_errors(t, t.star.q) for t in runs])
    n = e.shape[0]
    std = e.std(axis=0, ddof=1)
    tol = _std_tol(0.33, n)
    print(f"combined AS: std per axis {std} arcsec over {n} samples (spec 0.33 ± {tol:.4f})")
    assert np.abs(std - 0.33).max() < tol
    assert np.abs(e.mean(axis=0)).max() < N_SIGMA * 0.33 / np.sqrt(n)


def test_head_noise_larger_about_boresight(runs: list[Telemetry]) -> None:
    for h, meta in enumerate(runs[0].meta.heads):
        e_b = np.vstack([_star_errors(t, t.star_heads[h].q) for t in runs])
        # Body-axes error into head axes: e_H = M̃ e_B M.
        mount = np.asarray(meta.mount_quaternion)[None, :]
        e_h = attitude.rotate(attitude.conjugate(mount), e_b)
        std = e_h.std(axis=0, ddof=1)
        n = e_h.shape[0]
        cross, about = (
            meta.cross_boresight_noise_rad * ARCSEC_PER_RAD,
            meta.about_boresight_noise_rad * ARCSEC_PER_RAD,
        )
        print(f"head {h}: std (x, y, boresight z) = {std} arcsec, spec ({cross}, {cross}, {about})")
        assert std[2] > 3.0 * max(std[0], std[1])
        assert abs(std[0] - cross) < _std_tol(cross, n) and abs(std[1] - cross) < _std_tol(cross, n)
        assert abs(std[2] - about) < _std_tol(about, n)


def test_gyro_increment_noise_matches(runs: list[Telemetry]) -> None:
    clean = simulate(overrides={"gyro.noise_arcsec_per_increment": 0.0})
    r = np.vstack([(t.gyro.dtheta - clean.gyro.dtheta) * ARCSEC_PER_RAD for t in runs])
    std = r.std(axis=0, ddof=1)
    n = r.shape[0]
    print(f"gyro: std per increment {std} arcsec over {n} (spec 0.013)")
    assert np.abs(std - 0.013).max() < _std_tol(0.013, n)
    # White: lag-1 autocorrelation within 4/√N of zero.
    x = r[:, 0] - r[:, 0].mean()
    rho = float(x[1:] @ x[:-1] / (x @ x))
    assert abs(rho) < N_SIGMA / np.sqrt(n)


def test_noise_free_increments_integrate_to_the_truth() -> None:
    """Eq. (1) inverted (∫ω = S^Δᵀ i/(1 − m) + b·Tq) and propagated with the second-order coning-corrected
    update φ_k + (1/12) φ_{k−1} × φ_k reproduces the independently integrated truth attitude."""
    tel = simulate(overrides={"gyro.noise_arcsec_per_increment": 0.0})
    assert tel.truth is not None
    m, d = tel.meta.scale_error, np.asarray(tel.meta.misalignment_rad)
    s_delta_t = attitude.to_dcm(attitude.from_rotvec(d[None, :]))[0]  # S^Δᵀ = C(Λ^Δ)
    b = np.asarray(tel.meta.bias_rad_s)
    phi = (tel.gyro.dtheta @ s_delta_t.T) / (1.0 - m) + b * tel.meta.tq_s
    rot = phi.copy()
    rot[1:] += np.cross(phi[:-1], phi[1:]) / 12.0
    dq = attitude.from_rotvec(rot)
    q = tel.truth.q[0]
    worst = 0.0
    for k in range(len(dq)):
        q = attitude.multiply(q, dq[k])
        if k % 32 == 31:
            worst = max(worst, float(np.abs(attitude.attitude_error(tel.truth.q[k + 1], q)).max()))
    worst *= ARCSEC_PER_RAD
    print(f"second-order propagation of exact increments vs truth: worst {worst:.2e} arcsec over 240 s")
    # DESIGN.md §7: this scheme stays within ≈3e-4 arcsec on this motion; 1e-3 leaves margin and still
    # catches any error in eq. (1) or in the truth (m alone would give ≈ 1e-3 × 180° ≈ 650 arcsec).
    assert worst < 1e-3


def test_rate_degradation_and_outliers_on_the_agile_heads() -> None:
    """Agile head noise grows as σ(1 + 0.3·|ω|[°/s]); scripted outliers of 30 arcsec at 20 s and 190 s."""
    tel = simulate("agile", overrides={"star.head[0].outlier_probability": 0.0})
    assert tel.truth is not None
    k = np.searchsorted(tel.truth.t, tel.star.t)
    rate = np.linalg.norm(tel.truth.omega[k], axis=1) * DEG_PER_RAD
    h = tel.star_heads[1]  # no outliers on this head
    e = attitude.attitude_error(tel.truth.q[k], h.q) * ARCSEC_PER_RAD
    mount = np.asarray(tel.meta.heads[1].mount_quaternion)[None, :]
    e_h = attitude.rotate(attitude.conjugate(mount), e)
    # Cross-boresight noise normalised by the model's rate factor is σ_c = 0.5 arcsec at every rate.
    z = e_h[h.valid, :2] / (1.0 + 0.3 * rate[h.valid, None])
    n = z.size
    assert abs(z.std(ddof=1) - 0.5) < _std_tol(0.5, n)
    # Unnormalised, the fast-but-valid samples (1–2 °/s) are noisier than the slow ones (< 0.5 °/s).
    slow, fast = h.valid & (rate < 0.5), h.valid & (rate > 1.0)
    assert e_h[fast, :2].std() > 1.2 * e_h[slow, :2].std()
    # Scripted outliers on head 0: against the same run without outliers (same noise streams), exactly
    # 30 arcsec at the samples nearest 20 s and 190 s, nothing anywhere else.
    clean = simulate("agile", overrides={"star.head[0].outlier_probability": 0.0, "star.head[0].outlier_arcsec": 0.0})
    h0, c0 = tel.star_heads[0], clean.star_heads[0]
    d = np.linalg.norm(attitude.attitude_error(c0.q, h0.q), axis=1) * ARCSEC_PER_RAD
    hit = np.flatnonzero(d > 1e-6)
    np.testing.assert_allclose(tel.star.t[hit], [20.0, 190.0])
    # The added rotation is 30 arcsec; composed with the noise (≲ 2 arcsec at rest) its size changes little.
    assert np.all(np.abs(d[hit] - 30.0) < 5.0), d[hit]
