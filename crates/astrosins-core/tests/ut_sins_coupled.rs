//! The coupled (6-state) covariance of the SINS observer against the per-axis recursion and an
//! explicit 6×6 Φ P Φᵀ + Q / Kalman update (Markley & Crassidis §6.2.4, eq. 6.83; §6.4).
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use astrosins_core::correct::error_state::phi12;
use astrosins_core::correct::luenberger::{Correction, CovarianceModel, GainSchedule, Luenberger, NoiseModel};
use astrosins_core::math::mat6;
use astrosins_core::math::{mat3, Quat, RAD_PER_ARCSEC};

/// Roundoff of a few hundred 3×3 products on variances ~1e-12 rad²: relative 1e-9.
const REL_TOL: f64 = 1e-9;
/// The reference uses the short form (I − KH)P, equal to the Joseph form only to roundoff amplified
/// by the conditioning of P (attitude ~1e-12 rad² against bias-attitude products): 1e-7 of √(PiiPjj).
const FORM_TOL: f64 = 1e-7;

fn observer(model: CovarianceModel) -> Luenberger {
    Luenberger::new(
        NoiseModel::PAPER,
        GainSchedule::Kalman,
        0.25,
        5.0,
        10.0 * RAD_PER_ARCSEC,
        5.0 * RAD_PER_ARCSEC,
        [0.0; 3],
    )
    .with_model(model)
}

fn lcg(state: &mut u64) -> f64 {
    *state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
}

fn close(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= REL_TOL * scale
}

#[test]
fn without_rotation_the_coupled_observer_is_the_per_axis_one() {
    let mut a = observer(CovarianceModel::PerAxis);
    let mut c = observer(CovarianceModel::Coupled);
    assert_eq!(c.model(), CovarianceModel::Coupled);
    let mut rng = 7u64;
    for k in 0..400 {
        a.predict();
        c.predict_rotating(&Quat::IDENTITY);
        if k % 50 > 40 {
            continue; // short outages
        }
        let d = [lcg(&mut rng) * 1e-6, lcg(&mut rng) * 1e-6, lcg(&mut rng) * 1e-6];
        let (ra, rc) = (a.correct(d), c.correct(d));
        match (ra, rc) {
            (
                Correction::Applied { dphi_rad: pa, bias_rad_s: ba },
                Correction::Applied { dphi_rad: pc, bias_rad_s: bc },
            ) => {
                for i in 0..3 {
                    assert!(close(pa[i], pc[i], 1e-6), "{k} {pa:?} {pc:?}");
                    assert!(close(ba[i], bc[i], 1e-6), "{k} {ba:?} {bc:?}");
                }
            }
            (Correction::Rejected, Correction::Rejected) => {}
            other => unreachable!("gate decisions differ at {k}: {other:?}"),
        }
    }
    let p = a.covariance();
    let (p11, p12, p22) = c.covariance_blocks();
    for i in 0..3 {
        assert!(close(p11[i][i], p[0][0], p[0][0]) && close(p12[i][i], p[0][1], p[0][1].abs()));
        assert!(close(p22[i][i], p[1][1], p[1][1]));
        for j in 0..3 {
            if i != j {
                assert!(p11[i][j].abs() <= REL_TOL * p[0][0] && p22[i][j].abs() <= REL_TOL * p[1][1]);
            }
        }
    }
    assert!(close(a.attitude_sigma_rad(), c.attitude_sigma_rad(), a.attitude_sigma_rad()));
}

/// The 6×6 covariance from the blocks.
fn full(c: &Luenberger) -> mat6::Mat6 {
    let (p11, p12, p22) = c.covariance_blocks();
    mat6::from_blocks(&p11, &p12, &mat3::transpose(&p12), &p22)
}

#[test]
fn rotating_prediction_and_update_match_the_explicit_6x6_filter() {
    let mut c = observer(CovarianceModel::Coupled);
    let nz = NoiseModel::PAPER;
    let t = 0.25;
    let r = nz.star_noise_rad * nz.star_noise_rad;
    let mut p = full(&c);
    let mut rng = 11u64;
    let mut b = [0.0; 3];
    for k in 0..200 {
        // A maneuver-like rotation: ≈ 1.5° per To about a wandering axis.
        let w = [0.1 + 0.02 * lcg(&mut rng), -0.05 + 0.02 * lcg(&mut rng), 0.08 * lcg(&mut rng)];
        let dq = Quat::from_rotvec([w[0] * t, w[1] * t, w[2] * t]);
        c.predict_rotating(&dq);
        let a = mat3::transpose(&dq.to_dcm());
        let phi = mat6::from_blocks(&a, &phi12(w, t), &[[0.0; 3]; 3], &mat3::IDENTITY);
        let (v2, u2) = (nz.arw_rad_rt_s * nz.arw_rad_rt_s, nz.rrw_rad_s_rt_s * nz.rrw_rad_s_rt_s);
        let mut q = mat6::ZERO;
        for i in 0..3 {
            q[i][i] = v2 * t + u2 * t * t * t / 3.0;
            q[i][i + 3] = 0.5 * u2 * t * t;
            q[i + 3][i] = 0.5 * u2 * t * t;
            q[i + 3][i + 3] = u2 * t;
        }
        p = mat6::add(&mat6::mul(&mat6::mul(&phi, &p), &mat6::transpose(&phi)), &q);
        if k % 40 >= 20 {
            continue; // a 5 s gap every 10 s
        }
        // Kalman update of the explicit filter (standard form, H = [I 0]).
        let s = mat3::add(&mat6::block(&p, 0, 0), &mat3::scale(&mat3::IDENTITY, r));
        let s_inv = mat3::inverse(&s).unwrap();
        let k1 = mat3::mul(&mat6::block(&p, 0, 0), &s_inv);
        let k2 = mat3::mul(&mat6::block(&p, 1, 0), &s_inv);
        let d = [lcg(&mut rng) * 1e-6, lcg(&mut rng) * 1e-6, lcg(&mut rng) * 1e-6];
        let out = c.correct(d);
        assert!(matches!(out, Correction::Applied { .. }), "rejected at {k}");
        let Correction::Applied { dphi_rad, bias_rad_s } = out else { return };
        let dphi = mat3::mul_vec(&k1, d);
        let db = mat3::mul_vec(&k2, d);
        for i in 0..3 {
            b[i] += db[i];
            assert!(close(dphi_rad[i], dphi[i], 1e-6) && close(bias_rad_s[i], b[i], 1e-6), "{k}");
        }
        let mut kh = mat6::identity();
        for i in 0..3 {
            for j in 0..3 {
                kh[i][j] -= k1[i][j];
                kh[i + 3][j] -= k2[i][j];
            }
        }
        p = mat6::symmetrized(&mat6::mul(&kh, &p)); // (I − KH)P, equal to Joseph for the optimal K
    }
    let pc = full(&c);
    for i in 0..6 {
        for j in 0..6 {
            let scale = (p[i][i] * p[j][j]).sqrt();
            assert!((pc[i][j] - p[i][j]).abs() <= FORM_TOL * scale, "P[{i}][{j}] {} vs {}", pc[i][j], p[i][j]);
        }
    }
    // The rotation couples the axes: the bias covariance is no longer diagonal.
    let (_, _, p22) = c.covariance_blocks();
    assert!(p22[0][1].abs() > 1e-3 * p22[0][0]);
}

#[test]
fn constant_gains_keep_the_per_axis_model() {
    let o = Luenberger::new(
        NoiseModel::PAPER,
        GainSchedule::Constant { g1: 0.1, g2_per_s: 0.004 },
        0.25,
        5.0,
        1e-5,
        1e-5,
        [0.0; 3],
    )
    .with_model(CovarianceModel::Coupled);
    assert_eq!(o.model(), CovarianceModel::PerAxis);
}
