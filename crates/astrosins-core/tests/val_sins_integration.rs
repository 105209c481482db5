//! Validation of the paper's integration chain (SG → pasted cubic → DP5 MRP kinematics,
//! `Integration::PastedCubic`) against analytic attitude truth: coning motion and a noise-free route
//! over 720 s (paper §6: ≤ 0.00025″ per 720 s at 64 Hz; our goal ≤ 1e-5″).
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]
mod common;

use astrosins_core::math::{Quat, ARCSEC_PER_RAD};
use astrosins_core::sins::{Integration, Sins, SinsConfig};
use common::{angle_between, coning, route, Motion};

/// Runs the SINS in pure inertial mode (exact increments, no AS) from the true attitude and returns
/// (max, final) attitude error [arcsec] over all estimates.
fn pure_inertial(m: &Motion, tq: f64, to: f64, duration: f64, sg_window: usize, filtered: bool) -> (f64, f64, usize) {
    let cfg = SinsConfig {
        tq_s: tq,
        to_s: to,
        tp_s: to,
        sg_window,
        sg_order: 3.min(sg_window - 1),
        sg_in_integration: filtered,
        integration: Integration::PastedCubic,
        initial_quaternion: Some(m.q(0.0)),
        ..SinsConfig::default()
    };
    let mut sins = Sins::new(&cfg).unwrap();
    let n = (duration / tq).round() as usize;
    let (mut worst, mut last, mut count) = (0.0f64, 0.0, 0);
    let mut check = |e: astrosins_core::sins::SinsEstimate| {
        let err = angle_between(&m.q(e.t_s), &e.q_bi) * ARCSEC_PER_RAD;
        worst = worst.max(err);
        last = err;
        count += 1;
    };
    for s in 1..=n {
        let t = s as f64 * tq;
        sins.push_gyro(t, m.increment(t - tq, t, 2));
        while let Some(e) = sins.pop_estimate() {
            check(e);
        }
    }
    sins.flush();
    while let Some(e) = sins.pop_estimate() {
        check(e);
    }
    (worst, last, count)
}

#[test]
fn analytic_motion_helper_is_consistent() {
    // ω of the helper against 2·vect(q̃ q̇) by central differences (the helper is test truth).
    let m = route();
    let h = 1e-4;
    for &t in &[0.3, 17.0, 400.0] {
        let (a, b, q) = (m.q(t - h), m.q(t + h), m.q(t));
        let dq: Vec<f64> = (0..4).map(|i| (b.0[i] - a.0[i]) / (2.0 * h)).collect();
        let w = q.conj_mul(&Quat([dq[0], dq[1], dq[2], dq[3]]));
        let om = m.omega(t);
        for i in 0..3 {
            // FD truncation h²·|ω'''| ≈ 1e-8·1e-5 plus roundoff 1e-16/h ≈ 1e-12 rad/s.
            assert!((2.0 * w.0[i + 1] - om[i]).abs() < 1e-10, "t={t} axis {i}");
        }
    }
}

/// Noise-free route, 720 s at 64 Hz (To = 0.25 s): the paper's 0.00025″ and our goal of 1e-5″.
const ROUTE_DRIFT_GOAL_ARCSEC: f64 = 1e-5;
/// The paper's figure (§6): 0.00025″ in 720 s at 64 Hz.
const PAPER_DRIFT_ARCSEC: f64 = 2.5e-4;

#[test]
fn route_drift_over_720_s_at_64_hz_is_below_1e_5_arcsec() {
    let (worst, last, count) = pure_inertial(&route(), 1.0 / 64.0, 0.25, 720.0, 9, false);
    println!("route 720 s 64 Hz: max {worst:.3e}″, final {last:.3e}″ over {count} estimates (paper 2.5e-4″)");
    assert!(count > 2800);
    assert!(worst <= ROUTE_DRIFT_GOAL_ARCSEC, "max drift {worst}″");
}

#[test]
fn route_drift_at_32_hz_and_without_filter_is_small_too() {
    for (tq, w) in [(1.0 / 32.0, 9usize), (1.0 / 32.0, 1), (1.0 / 64.0, 17)] {
        let (worst, _, _) = pure_inertial(&route(), tq, 0.25, 240.0, w, false);
        println!("route 240 s Tq={tq} window {w}: max {worst:.3e}″");
        assert!(worst <= ROUTE_DRIFT_GOAL_ARCSEC, "Tq={tq} window {w}: {worst}″");
    }
}

/// Coning, half-cone 0.1°: the integrated attitude against the analytic one over 60 s. The coning
/// rotation itself (≈ Ω θ²/2 · t, 119″ at 1 Hz over 60 s) is what a first-order scheme loses; the
/// tolerances are the measured worst case ×3 (the error grows as (f·To)^4-ish because the cubic
/// per To sees four quarter sums per interval; it is the same at 32 and 64 Hz for that reason).
const CONING_TOL_ARCSEC: [(f64, f64); 4] = [(0.05, 1e-9), (0.2, 1.2e-6), (0.5, 7e-4), (1.0, 0.1)];

#[test]
fn coning_motion_follows_the_analytic_truth() {
    let theta = 0.1f64.to_radians();
    for (tq, w) in [(1.0 / 32.0, 9usize), (1.0 / 64.0, 17), (1.0 / 64.0, 1)] {
        for (f, tol) in CONING_TOL_ARCSEC {
            let (worst, last, _) = pure_inertial(&coning(theta, f), tq, 0.25, 60.0, w, false);
            println!("coning {f} Hz, Tq={tq}, window {w}: max {worst:.3e}″ final {last:.3e}″ (tol {tol})");
            assert!(worst <= tol, "coning {f} Hz at Tq={tq}: {worst}″ > {tol}″");
        }
    }
}

/// The paper's literal scheme (integrating the SG-filtered increments) loses part of the coning
/// rotation: SG attenuates the fast rate components and their non-commutative product. This test
/// documents it (and fails if the default scheme stopped being better).
#[test]
fn integrating_filtered_increments_costs_coning_accuracy() {
    let theta = 0.1f64.to_radians();
    let m = coning(theta, 1.0);
    let (raw, _, _) = pure_inertial(&m, 1.0 / 32.0, 0.25, 60.0, 9, false);
    let (filt, _, _) = pure_inertial(&m, 1.0 / 32.0, 0.25, 60.0, 9, true);
    println!("coning 1 Hz, 60 s: raw-increment integration {raw:.3e}″, SG-filtered {filt:.3e}″");
    assert!(filt > 10.0 * raw);
    // Still within the paper's figure on the slow route at 64 Hz.
    let (route_filt, _, _) = pure_inertial(&route(), 1.0 / 64.0, 0.25, 720.0, 9, true);
    println!("route 720 s 64 Hz, SG-filtered integration: {route_filt:.3e}″ (paper 2.5e-4″)");
    assert!(route_filt <= PAPER_DRIFT_ARCSEC);
}
