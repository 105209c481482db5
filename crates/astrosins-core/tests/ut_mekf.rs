//! Unit tests of the MEKF (correct/mekf.rs) against independent truth: analytic motion,
//! finite differences of the nonlinear propagation, textbook Kalman algebra.
#[path = "mekf_support/mod.rs"]
mod mekf_support;

use astrosins_core::calibration::GyroCalibration;
use astrosins_core::correct::error_state::phi12;
use astrosins_core::correct::mekf::{
    head_noise_body, Mekf, MekfConfig, MekfConfigError, PropagateStatus, UpdateOutcome, CHI2_3DOF_999,
};
use astrosins_core::math::mat6;
use astrosins_core::math::{
    attitude_error, error_vector, mat3, vec3, Quat, ARCSEC_PER_RAD, RAD_PER_ARCSEC, RAD_PER_DEG,
};
use mekf_support::{simulate, Motion, PassSpec, Rng};

/// DESIGN.md §7: noise-free propagation that differs from truth by more than ≈0.01″ is a bug.
const NOISE_FREE_TOL_ARCSEC: f64 = 0.01;
/// Φ against finite differences: the error dynamics are linear to O(|δx|²); with |δθ| = 1e-6 rad
/// the second-order residual is ≈1e-12 rad against a first-order response of ≈1e-6 (1e-6 relative).
const FD_REL_TOL: f64 = 1e-5;
/// Closed-form and series Φ12 agree where both are accurate (θ = 1e-2): ≈ε/θ² = 2e-12 relative.
const PHI12_SWITCH_TOL: f64 = 1e-10;
/// Joseph and short-form covariance updates agree to rounding of 1e-12-sized entries.
const JOSEPH_REL_TOL: f64 = 1e-9;

fn noise_free_cfg() -> MekfConfig {
    MekfConfig { arw_rad_rt_s: 0.0, rrw_rad_s_rt_s: 0.0, ..MekfConfig::paper_default() }
}

fn max_err_arcsec(motion: Motion, coning: bool, calibration: GyroCalibration, bias: [f64; 3]) -> f64 {
    let tq = 1.0 / 32.0;
    let spec = PassSpec {
        motion,
        tq,
        n: 240 * 32,
        star_every: usize::MAX,
        bias0: bias,
        gyro_noise: 0.0,
        rrw: 0.0,
        star_noise: 0.0,
        calibration,
    };
    let pass = simulate(&spec, &mut Rng::new(1));
    let cfg = MekfConfig { coning_correction: coning, calibration, initial_bias_rad_s: bias, ..noise_free_cfg() };
    let mut f = Mekf::new(&cfg).expect("valid config");
    assert!(f.initialize(&motion.q(0.0)));
    let mut worst: f64 = 0.0;
    for (g, q) in pass.dtheta_g.iter().zip(pass.q_true.iter()) {
        assert_eq!(f.propagate(*g), PropagateStatus::Propagated);
        worst = worst.max(vec3::norm(attitude_error(q, &f.state().q_bi)) * ARCSEC_PER_RAD);
    }
    worst
}

fn scenario_motions() -> [Motion; 3] {
    let d = RAD_PER_DEG;
    let q0 = Quat::from_rotvec([0.3, -0.2, 0.5]);
    [
        // Constant rate 0.35 °/s (a route).
        Motion { q0, u1: [0.2 * d, -0.25 * d, 0.1 * d], u2: [0.0; 3] },
        // Coning: 0.5 °/s about one axis composed with 3 °/s about another (maneuver rates).
        Motion { q0, u1: [0.5 * d, 0.0, 0.0], u2: [0.0, 1.0 * d, 2.8 * d] },
        Motion { q0: Quat::IDENTITY, u1: [0.0, 2.0 * d, 1.0 * d], u2: [4.0 * d, 0.0, 0.5 * d] },
    ]
}

#[test]
fn noise_free_propagation_follows_analytic_motion() {
    for m in scenario_motions() {
        let e = max_err_arcsec(m, true, GyroCalibration::IDENTITY, [0.0; 3]);
        assert!(e < NOISE_FREE_TOL_ARCSEC, "max attitude error {e:.2e}″ over 240 s");
    }
}

#[test]
fn noise_free_propagation_removes_known_bias_and_calibration() {
    let ar = RAD_PER_ARCSEC;
    let cal = GyroCalibration { scale_error: 1e-3, misalignment_rad: [20.0 * ar, -35.0 * ar, 10.0 * ar] };
    for m in scenario_motions() {
        let e = max_err_arcsec(m, true, cal, [1.0 * ar, -0.8 * ar, 0.3 * ar]);
        assert!(e < NOISE_FREE_TOL_ARCSEC, "max attitude error {e:.2e}″ over 240 s");
    }
}

#[test]
fn coning_correction_reduces_the_commutation_error() {
    let m = scenario_motions()[2];
    let with = max_err_arcsec(m, true, GyroCalibration::IDENTITY, [0.0; 3]);
    let without = max_err_arcsec(m, false, GyroCalibration::IDENTITY, [0.0; 3]);
    // The uncorrected error is the commutation (coning) drift; the correction removes its leading term.
    assert!(with * 10.0 < without, "with {with:.2e}″, without {without:.2e}″");
}

#[test]
fn transition_matrix_matches_finite_differences_of_the_propagation() {
    let d = RAD_PER_DEG;
    let cfg = noise_free_cfg();
    let g = [2.0 * d / 32.0, -d / 32.0, 4.0 * d / 32.0];
    let q0 = Quat::from_rotvec([0.1, 0.2, -0.3]);
    let b0 = [1e-5, -2e-5, 3e-6];
    let h = 1e-6;
    let mut nominal = Mekf::new(&cfg).expect("cfg");
    nominal.set_state(&q0, b0, &mat6::identity());
    nominal.propagate(g);
    let phi = nominal.last_transition();
    for j in 0..6 {
        let mut dx = [0.0; 6];
        dx[j] = h;
        let mut pert = Mekf::new(&cfg).expect("cfg");
        let q = q0.mul(&Quat::from_rotvec([dx[0], dx[1], dx[2]]));
        pert.set_state(&q, vec3::add(b0, [dx[3], dx[4], dx[5]]), &mat6::identity());
        pert.propagate(g);
        let dth = attitude_error(&nominal.state().q_bi, &pert.state().q_bi);
        let db = vec3::sub(pert.state().bias_rad_s, nominal.state().bias_rad_s);
        let got = [dth[0], dth[1], dth[2], db[0], db[1], db[2]];
        let want = mat6::mul_vec(&phi, &dx);
        for i in 0..6 {
            assert!((got[i] - want[i]).abs() <= FD_REL_TOL * h, "Φ[{i}][{j}]: fd {} vs {}", got[i] / h, want[i] / h);
        }
    }
}

#[test]
fn phi12_series_and_closed_form_agree_at_the_switch() {
    let tq = 1.0 / 32.0;
    let dir = [0.6, -0.0, 0.8];
    let w_switch = 1e-2 / tq;
    let below = phi12(vec3::scale(dir, w_switch * (1.0 - 1e-12)), tq);
    let above = phi12(vec3::scale(dir, w_switch * (1.0 + 1e-12)), tq);
    for i in 0..3 {
        for j in 0..3 {
            assert!((below[i][j] - above[i][j]).abs() <= PHI12_SWITCH_TOL * tq);
        }
    }
    // ω = 0: Φ12 = I Tq.
    let z = phi12([0.0; 3], tq);
    assert_eq!(z, mat3::scale(&mat3::IDENTITY, tq));
}

#[test]
fn invalid_configurations_are_refused() {
    let ok = MekfConfig::paper_default();
    let cases = [
        (MekfConfig { tq_s: 0.0, ..ok }, MekfConfigError::SamplePeriod),
        (MekfConfig { tq_s: f64::NAN, ..ok }, MekfConfigError::SamplePeriod),
        (MekfConfig { arw_rad_rt_s: -1.0, ..ok }, MekfConfigError::GyroNoise),
        (MekfConfig { rrw_rad_s_rt_s: f64::INFINITY, ..ok }, MekfConfigError::GyroNoise),
        (MekfConfig { star_noise_rad: 0.0, ..ok }, MekfConfigError::StarNoise),
        (MekfConfig { gate_chi2: 0.0, ..ok }, MekfConfigError::Gate),
        (MekfConfig { initial_bias_sigma_rad_s: f64::NAN, ..ok }, MekfConfigError::Initial),
        (
            MekfConfig { calibration: GyroCalibration { scale_error: 0.7, ..GyroCalibration::IDENTITY }, ..ok },
            MekfConfigError::Calibration,
        ),
    ];
    for (cfg, err) in cases {
        assert_eq!(Mekf::new(&cfg).err(), Some(err));
    }
    assert!(Mekf::new(&MekfConfig { gate_chi2: f64::INFINITY, ..ok }).is_ok());
}

#[test]
fn bad_numbers_are_rejected_with_a_status() {
    let mut f = Mekf::new(&MekfConfig::paper_default()).expect("cfg");
    assert_eq!(f.propagate([1e-4, 0.0, 0.0]), PropagateStatus::NotInitialized);
    let bad_q = [Quat([f64::NAN, 0.0, 0.0, 0.0]), Quat([1.1, 0.0, 0.0, 0.0]), Quat([0.0; 4])];
    for q in bad_q {
        assert_eq!(f.update_default(&q).outcome, UpdateOutcome::InvalidQuaternion);
    }
    assert!(!f.is_initialized());
    let q = Quat::from_rotvec([0.1, 0.2, 0.3]);
    assert_eq!(f.update_default(&q).outcome, UpdateOutcome::Initialized);
    // A bad increment is replaced by the previous one (rate hold, as the SINS) and counted: the
    // filter ends where a twin fed the previous increment in its place ends.
    let mut twin = f.clone();
    assert_eq!(f.propagate([f64::NAN, 0.0, 0.0]), PropagateStatus::InvalidIncrement);
    assert_eq!(f.propagate([0.0, f64::INFINITY, 0.0]), PropagateStatus::InvalidIncrement);
    assert_eq!(f.propagate([0.6, 0.0, 0.0]), PropagateStatus::InvalidIncrement); // > MAX_INCREMENT_RAD
    for _ in 0..3 {
        assert_eq!(twin.propagate([1e-4, 0.0, 0.0]), PropagateStatus::Propagated);
    }
    assert_eq!(f.state(), twin.state());
    assert_eq!(f.counters().bad_increments, 3);
    let before = f.state();
    let r_nan = [[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    assert_eq!(f.update(&q, &r_nan).outcome, UpdateOutcome::InvalidNoise);
    assert_eq!(f.state(), before);
}

#[test]
fn outliers_are_gated_and_leave_the_state_untouched() {
    let cfg = MekfConfig::paper_default();
    let mut f = Mekf::new(&cfg).expect("cfg");
    let q = Quat::from_rotvec([0.4, -0.1, 0.2]);
    f.update_default(&q);
    for _ in 0..8 {
        f.propagate([0.0; 3]);
    }
    let before = f.state();
    // 100σ away: NIS ≈ 1e4 ≫ 16.27.
    let outlier = q.mul(&Quat::from_rotvec([100.0 * cfg.star_noise_rad, 0.0, 0.0]));
    let st = f.update_default(&outlier);
    assert_eq!(st.outcome, UpdateOutcome::Gated);
    assert!(!st.accepted && st.nis > CHI2_3DOF_999);
    assert_eq!(f.state(), before);
    // A sample within 1σ passes.
    let good = q.mul(&Quat::from_rotvec([0.5 * cfg.star_noise_rad, 0.0, 0.0]));
    let st = f.update_default(&good);
    assert!(st.accepted && st.nis < CHI2_3DOF_999);
}

#[test]
fn update_matches_textbook_kalman_algebra() {
    // Joseph form with the optimal gain equals P − K S Kᵀ, and the state moves by K z.
    let cfg = MekfConfig::paper_default();
    let mut f = Mekf::new(&cfg).expect("cfg");
    let q0 = Quat::from_rotvec([0.2, 0.1, -0.4]);
    let mut p = mat6::ZERO;
    let mut rng = Rng::new(7);
    // A random SPD covariance: A Aᵀ + diag.
    let mut a = mat6::ZERO;
    for r in a.iter_mut() {
        for x in r.iter_mut() {
            *x = 1e-6 * rng.normal();
        }
    }
    let aat = mat6::mul(&a, &mat6::transpose(&a));
    for i in 0..6 {
        for j in 0..6 {
            p[i][j] = aat[i][j] + if i == j { 1e-12 } else { 0.0 };
        }
    }
    f.set_state(&q0, [0.0; 3], &p);
    let r = head_noise_body(&Quat::from_rotvec([0.3, 0.5, -0.2]), [1e-6, 1.5e-6, 8e-6]);
    let qm = q0.mul(&Quat::from_rotvec([2e-6, -1e-6, 3e-6]));
    let z = error_vector(&q0, &qm);
    let st = f.update(&qm, &r);
    assert!(st.accepted);
    // Independent: S, K = P Hᵀ S⁻¹, P⁺ = P − K S Kᵀ, by plain loops.
    let mut s = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            s[i][j] = p[i][j] + r[i][j];
        }
    }
    let s_inv = mat3::inverse(&s).expect("S invertible");
    let mut k = [[0.0; 3]; 6];
    for i in 0..6 {
        for j in 0..3 {
            k[i][j] = (0..3).map(|m| p[i][m] * s_inv[m][j]).sum();
        }
    }
    let nis: f64 = (0..3).map(|i| z[i] * (0..3).map(|j| s_inv[i][j] * z[j]).sum::<f64>()).sum();
    assert!((st.nis - nis).abs() <= 1e-9 * nis);
    let got = f.state();
    for i in 0..6 {
        for j in 0..6 {
            let want = p[i][j] - (0..3).map(|m| k[i][m] * p[j][m]).sum::<f64>();
            assert!((got.p[i][j] - want).abs() <= JOSEPH_REL_TOL * p[i][i].max(p[j][j]), "P[{i}][{j}]");
            assert_eq!(got.p[i][j], got.p[j][i]);
        }
    }
    let dx: Vec<f64> = (0..6).map(|i| (0..3).map(|m| k[i][m] * z[m]).sum()).collect();
    // Scale of the sums behind each correction (they cancel partly): the rounding reference.
    let mag: Vec<f64> = (0..6).map(|i| (0..3).map(|m| (k[i][m] * z[m]).abs()).sum()).collect();
    let dth = attitude_error(&q0, &got.q_bi);
    for i in 0..3 {
        assert!((dth[i] - dx[i]).abs() <= 1e-12);
        let d = (got.bias_rad_s[i] - dx[i + 3]).abs();
        assert!(d <= JOSEPH_REL_TOL * mag[i + 3], "{} vs {}", got.bias_rad_s[i], dx[i + 3]);
    }
}

#[test]
fn head_noise_is_largest_about_the_boresight_in_body_axes() {
    // A head whose boresight (head z) points along body x: rotation of +90° about body y.
    let q_bh = Quat::from_rotvec([0.0, core::f64::consts::FRAC_PI_2, 0.0]);
    assert!(vec3::norm(vec3::sub(q_bh.rotate([0.0, 0.0, 1.0]), [1.0, 0.0, 0.0])) < 1e-15);
    let r = head_noise_body(&q_bh, [1.0, 2.0, 10.0]);
    let want = [[100.0, 0.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, 1.0]];
    for i in 0..3 {
        for j in 0..3 {
            assert!((r[i][j] - want[i][j]).abs() < 1e-12, "R[{i}][{j}] = {}", r[i][j]);
        }
    }
}

#[test]
fn spd_inverse_inverts() {
    let mut rng = Rng::new(3);
    let mut a = mat6::ZERO;
    for r in a.iter_mut() {
        for x in r.iter_mut() {
            *x = rng.normal();
        }
    }
    let mut p = mat6::mul(&a, &mat6::transpose(&a));
    for (i, r) in p.iter_mut().enumerate() {
        r[i] += 0.5;
    }
    let inv = mat6::spd_inverse(&p).expect("SPD");
    let e = mat6::sub(&mat6::mul(&p, &inv), &mat6::identity());
    assert!(e.iter().flatten().all(|x| x.abs() < 1e-10));
    let mut not_pd = mat6::identity();
    not_pd[2][2] = -1.0;
    assert!(mat6::spd_inverse(&not_pd).is_none());
}

#[test]
fn a_wrong_start_does_not_lock_the_gate() {
    let cfg = MekfConfig::paper_default();
    let q = Quat::from_rotvec([0.4, -0.1, 0.2]);
    // Initialised from an outlier 10σ away (not gross): every good sample is gated, then after
    // max_consecutive_rejections the filter restarts.
    let mut f = Mekf::new(&cfg).expect("cfg");
    f.update_default(&q.mul(&Quat::from_rotvec([10.0 * cfg.star_noise_rad, 0.0, 0.0])));
    for _ in 0..cfg.max_consecutive_rejections {
        assert_eq!(f.update_default(&q).outcome, UpdateOutcome::Gated);
        assert!(f.quality(), "a 10σ disagreement is not gross: no flag");
    }
    assert_eq!(f.update_default(&q).outcome, UpdateOutcome::Restarted);
    assert!(vec3::norm(attitude_error(&q, &f.state().q_bi)) < 1e-12);
    assert_eq!(f.update_default(&q).outcome, UpdateOutcome::Accepted);
    // From an outlier 1000σ away (gross): the first good sample is a candidate (the estimates are
    // flagged), the second agrees with it and restarts the filter.
    let mut f = Mekf::new(&cfg).expect("cfg");
    f.update_default(&q.mul(&Quat::from_rotvec([1000.0 * cfg.star_noise_rad, 0.0, 0.0])));
    assert_eq!(f.update_default(&q).outcome, UpdateOutcome::Gated);
    assert!(!f.quality());
    assert_eq!(f.update_default(&q).outcome, UpdateOutcome::Restarted);
    assert!(f.quality() && vec3::norm(attitude_error(&q, &f.state().q_bi)) < 1e-12);
    assert_eq!(f.update_default(&q).outcome, UpdateOutcome::Accepted);
}
