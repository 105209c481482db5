"""Validation of the MEKF baseline: consistency over a Monte Carlo set (NEES, NIS inside their 95 %
chi-square bands; Bar-Shalom, Li & Kirubarajan 2001, §5.4) and the attitude error RMS within 10 % of
Farrenkopf's analytic bound (1978) on constant-rate passes, several seeds and parameter sets.
Truth: analytic constant-rate motion with the IB model of eq. (1) (ut_baselines_support)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from astrosins import attitude as att
from astrosins import baselines as bl
from astrosins.telemetry import SensorNoise
from astrosins.units import RAD_PER_ARCSEC
from ut_baselines_support import constant_rate_pass

RUNS = 24
DURATION_S = 240.0
# Steady state: the attitude loop's time constant is ≈ 2·To/S_v (S_v = σ_v √To/σ_n); errors are
# compared after ten of them (and never before 20 s, while the bias is still being restored).
STEADY_MIN_S = 20.0
# The brief: MEKF attitude RMS within 10 % of the analytic bound.
BOUND_REL_TOL = 0.10
# Share of instants whose run-averaged NEES/NIS lies in the 95 % band: 95 % expected; 88 % allows the
# sampling spread of ≈ 400 correlated instants.
IN_BAND_MIN = 0.88
# Grand mean of NIS/3 and attitude NEES/3: three standard deviations of a mean of n_eff independent
# chi-square(1) terms, 3·√(2/n_eff), with n_eff = runs × 3 axes × (span / 2τ) for errors correlated
# over the attitude loop's time constant τ (NIS terms are ≈ independent: per update).
MEAN_SIGMAS = 3.0

PARAMS = [
    # name, gyro noise per 1/32 s increment ["], AS noise ["], body rate [°/s], bias ["/s]
    ("design-0.02", 0.02, 0.33, (0.2, -0.25, 0.1), (1.0, -0.8, 0.3)),
    ("noisy-gyro", 0.06, 0.25, (-0.4, 0.1, 0.3), (-2.0, 0.5, 1.5)),
    ("coarse-AS", 0.03, 1.0, (0.0, 0.0, 0.5), (0.2, 3.0, -1.0)),
]


def _run(seed: int, gyro_noise: float, star_noise: float, omega: tuple, bias: tuple):  # type: ignore[no-untyped-def]
    tel = constant_rate_pass(
        seed,
        duration_s=DURATION_S,
        omega_deg_s=omega,
        bias_arcsec_s=bias,
        gyro_noise_arcsec=gyro_noise,
        star_noise_arcsec=star_noise,
    )
    noise = SensorNoise(
        gyro_noise * RAD_PER_ARCSEC / math.sqrt(tel.meta.tq_s), 1e-4 * RAD_PER_ARCSEC, star_noise * RAD_PER_ARCSEC
    )
    # Every gyro sample (Tp = Tq): the statistics need the rows between updates too.
    res = bl.run_mekf_detailed(tel.gyro, tel.star, noise=noise, output_period_s=tel.gyro.tq_s)
    return tel, noise, res


@pytest.mark.slow
@pytest.mark.parametrize(("name", "gyro_noise", "star_noise", "omega", "bias"), PARAMS, ids=[p[0] for p in PARAMS])
def test_mekf_consistency_and_bound(name: str, gyro_noise: float, star_noise: float, omega: tuple, bias: tuple) -> None:
    nees6, nees3, nis, err_post, err_all = [], [], [], [], []
    t_post = None
    to_s = 8.0 / 32.0
    s_v = gyro_noise * math.sqrt(32.0) * math.sqrt(to_s) / star_noise
    steady_from_s = max(STEADY_MIN_S, 10.0 * 2.0 * to_s / s_v)
    assert steady_from_s < 0.5 * DURATION_S
    for k in range(RUNS):
        tel, noise, res = _run(1000 * len(name) + 17 * k, gyro_noise, star_noise, omega, bias)
        est = res.estimate
        assert tel.truth is not None
        # Rows after an update: the star time tags (on the gyro clock), steady state only.
        post = np.isin(np.round(est.t / tel.meta.tq_s), np.round(tel.star.t / tel.meta.tq_s))
        post &= est.t >= steady_from_s
        # Error state of the filter: truth = Λ̂ ∘ δΛ(δθ), b = b̂ + δb.
        dth = att.attitude_error(est.q, tel.truth.q)
        db = np.asarray(tel.meta.bias_rad_s) - est.bias
        x = np.hstack([dth, db])[post]
        p = res.cov[post]
        nees6.append(np.einsum("ni,ni->n", x, np.linalg.solve(p, x[..., None])[..., 0]))
        nees3.append(np.einsum("ni,ni->n", x[:, :3], np.linalg.solve(p[:, :3, :3], x[:, :3, None])[..., 0]))
        used = (res.outcome == "accepted") & (tel.star.t >= steady_from_s)
        nis.append(res.nis[used])
        err_post.append(dth[post])
        err_all.append(dth[est.t >= steady_from_s])
        t_post = est.t[post]
    assert t_post is not None
    bound = bl.bound_for(noise, tel.meta.to_s)
    a_nees6, a_nees3 = np.mean(nees6, axis=0), np.mean(nees3, axis=0)
    n_min = min(len(x) for x in nis)
    a_nis = np.mean([x[:n_min] for x in nis], axis=0)

    def band(dof: int) -> tuple[float, float]:
        return chi2.ppf(0.025, dof * RUNS) / RUNS, chi2.ppf(0.975, dof * RUNS) / RUNS

    frac = {}
    for label, series, dof in (("NEES6", a_nees6, 6), ("NEES3", a_nees3, 3), ("NIS", a_nis, 3)):
        lo, hi = band(dof)
        frac[label] = float(np.mean((series >= lo) & (series <= hi)))
    rms_post = float(np.sqrt(np.mean(np.concatenate(err_post) ** 2)))
    rms_all = float(np.sqrt(np.mean(np.concatenate(err_all) ** 2)))
    print(
        f"{name}: NEES6/6 {np.mean(a_nees6) / 6:.3f}, NEES3/3 {np.mean(a_nees3) / 3:.3f}, "
        f"NIS/3 {np.mean(a_nis) / 3:.3f}, "
        f"in band {frac}; post RMS {rms_post / RAD_PER_ARCSEC:.4f}″ "
        f"vs bound {bound['attitude_post_rad'] / RAD_PER_ARCSEC:.4f}″, "
        f"all-rows RMS {rms_all / RAD_PER_ARCSEC:.4f}″ vs {bound['attitude_mean_rad'] / RAD_PER_ARCSEC:.4f}″"
    )
    for label in frac:
        assert frac[label] >= IN_BAND_MIN, f"{name}: {label} in 95 % band {frac[label]:.3f}"
    tau_s = 2.0 * to_s / s_v
    n_eff = RUNS * 3 * (DURATION_S - steady_from_s) / (2.0 * tau_s)
    assert np.mean(a_nees3) / 3 == pytest.approx(1.0, rel=MEAN_SIGMAS * math.sqrt(2.0 / n_eff))
    n_nis = RUNS * 3 * len(a_nis)
    assert np.mean(a_nis) / 3 == pytest.approx(1.0, rel=MEAN_SIGMAS * math.sqrt(2.0 / n_nis))
    assert rms_post == pytest.approx(bound["attitude_post_rad"], rel=BOUND_REL_TOL)
    assert rms_all == pytest.approx(bound["attitude_mean_rad"], rel=BOUND_REL_TOL)
    # Far below the bound would be a bug in the error metric (DESIGN §7), not a triumph.
    assert rms_post > 0.8 * bound["attitude_post_rad"]
