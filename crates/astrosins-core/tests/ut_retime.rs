//! Retiming of AS quaternions to gyro-clock instants against analytic truth (constant rate, coning,
//! a paper-like pass) and its error cases.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]
mod common;

use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::{mat3, vec3, Quat, Vec3, ARCSEC_PER_RAD};
use astrosins_core::retime::{retime_batch, GyroSpan, RetimeError};
use common::{angle_between, coning, paper_like, Motion};

/// Constant rate is integrated exactly by the constant-rate fraction: only float rounding remains.
const CONSTANT_RATE_TOL_RAD: f64 = 1e-12;
/// Gauss–Legendre increments are exact to ~1e-15 rad; the bound ½|ω̇|Tq² is checked with this margin.
const BOUND_MARGIN: f64 = 1.05;
const TQ: f64 = 0.01;
/// A tenth of the paper's 0.33″ AS noise: the retime error on maneuvers (|ω̇| ≈ 0.3 °/s²) must stay below it.
const NEGLIGIBLE_ARCSEC: f64 = 0.033;

fn gyro_times(n: usize) -> Vec<f64> {
    (1..=n).map(|k| k as f64 * TQ).collect()
}

fn constant_rate(omega: Vec3) -> (Vec<f64>, Vec<Vec3>, impl Fn(f64) -> Quat) {
    let q0 = Quat::from_rotvec([0.3, -0.2, 0.9]);
    let t = gyro_times(200);
    let inc = t.iter().map(|_| vec3::scale(omega, TQ)).collect();
    (t, inc, move |tt: f64| q0.mul(&Quat::from_rotvec(vec3::scale(omega, tt))))
}

#[test]
fn constant_rate_retimed_to_nearest_sample_matches_truth() {
    let omega = [0.03, -0.05, 0.02]; // ≈ 3.5 °/s: a maneuver rate
    let (t, inc, truth) = constant_rate(omega);
    let span = GyroSpan::new(&t, &inc, &GyroCalibration::IDENTITY, [0.0; 3]).unwrap();
    for (k, off) in [0.003, -0.0049, 0.0012, -0.0001, 0.0].iter().enumerate() {
        let tg = t[50 + k];
        let tau = tg + off;
        let q = span.retime(tau, &truth(tau), tg, k).unwrap();
        assert!(angle_between(&q, &truth(tg)) < CONSTANT_RATE_TOL_RAD, "offset {off}");
    }
    // Several increments away, either direction, and at the first increment's open end.
    let q = span.retime(0.5234, &truth(0.5234), 0.61, 0).unwrap();
    assert!(angle_between(&q, &truth(0.61)) < CONSTANT_RATE_TOL_RAD);
    let q = span.retime(0.61, &truth(0.61), 0.5234, 0).unwrap();
    assert!(angle_between(&q, &truth(0.5234)) < CONSTANT_RATE_TOL_RAD);
    let q = span.retime(0.0004, &truth(0.0004), TQ, 0).unwrap();
    assert!(angle_between(&q, &truth(TQ)) < CONSTANT_RATE_TOL_RAD);
}

#[test]
fn calibration_and_bias_are_applied() {
    // Gyro measures ω^g_m = (1 − m) S^Δ (ω − b): the retime must undo m, Δ and b.
    let cal = GyroCalibration { scale_error: 2e-3, misalignment_rad: [1e-3, -2e-3, 5e-4] };
    let bias = [3e-5, -2e-5, 1e-5];
    let omega = [0.02, 0.01, -0.04];
    let (t, _, truth) = constant_rate(omega);
    // The data's S^Δ by Rodrigues' formula, independent of the core's (a transposed core matrix fails).
    let m_g = mat3::scale(&common::s_delta_rodrigues(cal.misalignment_rad), 1.0 - cal.scale_error);
    let inc: Vec<Vec3> = t.iter().map(|_| mat3::mul_vec(&m_g, vec3::scale(vec3::sub(omega, bias), TQ))).collect();
    let span = GyroSpan::new(&t, &inc, &cal, bias).unwrap();
    let q = span.retime(0.7039, &truth(0.7039), 0.70, 0).unwrap();
    assert!(angle_between(&q, &truth(0.70)) < CONSTANT_RATE_TOL_RAD);
    // Without the calibration the error is of the order of (m + |Δ|)·|ω|·|t_g − τ| and of b·|t_g − τ|.
    let raw = GyroSpan::new(&t, &inc, &GyroCalibration::IDENTITY, [0.0; 3]).unwrap();
    let q = raw.retime(0.7039, &truth(0.7039), 0.70, 0).unwrap();
    assert!(angle_between(&q, &truth(0.70)) > 1e3 * CONSTANT_RATE_TOL_RAD);
}

/// max over the pass of ½|ω̇|Tq² (finite-difference ω̇), the documented bound of the retime error.
fn bound(m: &Motion, t_end: f64) -> f64 {
    let h = 1e-4;
    let mut w = 0.0f64;
    let mut tt = h;
    while tt < t_end {
        let d = vec3::scale(vec3::sub(m.omega(tt + h), m.omega(tt - h)), 0.5 / h);
        w = w.max(vec3::norm(d));
        tt += 1e-3;
    }
    0.5 * w * TQ * TQ
}

fn check_motion(m: &Motion, n: usize, stride: usize) -> (f64, f64) {
    let t = gyro_times(n);
    let inc: Vec<Vec3> = t.iter().map(|&tk| m.increment(tk - TQ, tk, 2)).collect();
    let span = GyroSpan::new(&t, &inc, &GyroCalibration::IDENTITY, [0.0; 3]).unwrap();
    let mut worst = 0.0f64;
    for k in (5..n - 5).step_by(stride) {
        for frac in [-0.5, -0.31, -0.1, 0.13, 0.37, 0.49] {
            let tau = t[k] + frac * TQ;
            let q = span.retime(tau, &m.q(tau), t[k], k).unwrap();
            worst = worst.max(angle_between(&q, &m.q(t[k])));
        }
    }
    (worst, bound(m, t[n - 1]))
}

#[test]
fn coning_error_within_the_documented_bound() {
    for (theta, f_hz) in [(0.01, 1.0), (0.05, 0.5), (0.002, 5.0)] {
        let (worst, b) = check_motion(&coning(theta, f_hz), 300, 7);
        assert!(worst <= BOUND_MARGIN * b, "coning θ={theta} f={f_hz}: {worst:e} > bound {b:e}");
        // Far better than not retiming at all (|ω|·|t_g − τ|).
        assert!(worst < 1e-3 * 2.0 * theta * 6.3 * f_hz * TQ / 2.0 + b);
    }
}

#[test]
fn paper_like_pass_error_far_below_star_noise() {
    let (worst, b) = check_motion(&paper_like(), 24_000, 97);
    assert!(worst <= BOUND_MARGIN * b, "{worst:e} > {b:e}");
    assert!(worst * ARCSEC_PER_RAD < NEGLIGIBLE_ARCSEC, "{}″", worst * ARCSEC_PER_RAD);
}

#[test]
fn errors_are_named() {
    let (t, inc, truth) = constant_rate([0.01, 0.0, 0.0]);
    let span = GyroSpan::new(&t, &inc, &GyroCalibration::IDENTITY, [0.0; 3]).unwrap();
    assert_eq!(span.retime(-0.02, &truth(0.0), 0.01, 3), Err(RetimeError::OutOfSpan { index: 3 }));
    assert_eq!(span.retime(2.0 + 0.004, &truth(2.0), 2.0, 4), Err(RetimeError::OutOfSpan { index: 4 }));
    assert_eq!(span.retime(f64::NAN, &truth(1.0), 1.0, 0), Err(RetimeError::OutOfSpan { index: 0 }));
    let bad = Quat([1.0, 1.0, 0.0, 0.0]);
    assert_eq!(span.retime(1.0, &bad, 1.0, 1), Err(RetimeError::BadQuaternion { index: 1 }));
    assert_eq!(span.retime(0.1, &truth(0.1), 1.9, 2), Err(RetimeError::SpanTooLong { index: 2 }));
    assert_eq!(GyroSpan::new(&t[..3], &inc, &GyroCalibration::IDENTITY, [0.0; 3]).err(), Some(RetimeError::Length));
    let back = [0.02, 0.01];
    assert_eq!(
        GyroSpan::new(&back, &inc[..2], &GyroCalibration::IDENTITY, [0.0; 3]).err(),
        Some(RetimeError::GyroTime)
    );
    // Batch: rows not flagged are copied; a bad flagged row names its index.
    let ts = [0.5034, 0.6, 0.7971];
    let qs = [truth(ts[0]), bad, truth(ts[2])];
    let tg = [0.50, 0.6, 0.80];
    let mut out = [Quat::IDENTITY; 3];
    retime_batch(&span, &ts, &qs, &tg, &[true, false, true], &mut out).unwrap();
    assert!(angle_between(&out[0], &truth(0.50)) < CONSTANT_RATE_TOL_RAD);
    assert_eq!(out[1], bad);
    assert!(angle_between(&out[2], &truth(0.80)) < CONSTANT_RATE_TOL_RAD);
    assert_eq!(retime_batch(&span, &ts, &qs, &tg, &[true; 3], &mut out), Err(RetimeError::BadQuaternion { index: 1 }));
    assert_eq!(retime_batch(&span, &ts, &qs, &tg[..2], &[true; 3], &mut out), Err(RetimeError::Length));
}

/// A rate ramping linearly about a fixed axis (rotations commute, so the truth is the integral of
/// ω): the linear-rate piece reproduces any part of an increment exactly, where a constant-rate
/// fraction would miss by ½ω̇·δ·(Tq − δ) (here 5.3e-6 rad = 1.1″ at δ = 3 ms).
#[test]
fn linearly_ramped_rate_is_carried_exactly() {
    let axis = [0.6, 0.0, 0.8];
    let (w0, w1) = (0.01, 0.5); // rad/s and rad/s²: a hard ramp
    let angle = |t: f64| w0 * t + 0.5 * w1 * t * t;
    let q0 = Quat::from_rotvec([0.1, 0.2, -0.3]);
    let truth = |t: f64| q0.mul(&Quat::from_rotvec(vec3::scale(axis, angle(t))));
    let t = gyro_times(100);
    let inc: Vec<Vec3> = t.iter().map(|&tk| vec3::scale(axis, angle(tk) - angle(tk - TQ))).collect();
    let span = GyroSpan::new(&t, &inc, &GyroCalibration::IDENTITY, [0.0; 3]).unwrap();
    for (k, off) in [0.003, -0.0049, 0.0012].iter().enumerate() {
        let tg = t[40 + k];
        let tau = tg + off;
        let q = span.retime(tau, &truth(tau), tg, k).unwrap();
        assert!(angle_between(&q, &truth(tg)) < CONSTANT_RATE_TOL_RAD, "offset {off}");
    }
}
