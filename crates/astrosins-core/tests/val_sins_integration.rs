//! Validation of the paper's integration chain (SG → pasted cubic → DP5 MRP kinematics,
//! `Integration::PastedCubic`) against analytic attitude truth — coning motion and a noise-free route
//! over 720 s (paper §6: ≤ 0.00025″ per 720 s at 64 Hz) — and against an independent integrator
//! computed here: the classical two-sample coning algorithm (Savage 1998) on the same exact
//! increments (`strapdown_support::run`), on the gyro's own increments and on the quarter sums the
//! paper's cubic is built from.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]
mod common;
mod strapdown_support;

use astrosins_core::integrate::strapdown::Algorithm;
use astrosins_core::math::{Quat, ARCSEC_PER_RAD};
use astrosins_core::sins::{Integration, Sins, SinsConfig};
use common::{angle_between, coning, route, Motion};
use strapdown_support::roundoff_floor;

/// AS period of every run [s]: the cubic per To sees four quarter sums of To/4.
const TO_S: f64 = 0.25;

/// Runs the SINS in pure inertial mode (exact increments, no AS) from the true attitude and returns
/// (max, final) attitude error [rad] over all estimates, and their count.
fn pure_inertial(m: &Motion, tq: f64, duration: f64, sg_window: usize, filtered: bool) -> (f64, f64, usize) {
    let cfg = SinsConfig {
        tq_s: tq,
        to_s: TO_S,
        tp_s: TO_S,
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
        let err = angle_between(&m.q(e.t_s), &e.q_bi);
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

/// The two-sample algorithm on the exact increments of `m` over steps of `h` [s] for `duration`:
/// the largest attitude error [rad] at the step ends.
fn two_sample(m: &Motion, h: f64, duration: f64) -> f64 {
    let n = (duration / h).round() as i64;
    let inc = |s: i64| m.increment(s as f64 * h, (s + 1) as f64 * h, 2);
    strapdown_support::run(Algorithm::TwoSample, n, inc, |s| m.q(s as f64 * h)).1
}

/// The roundoff floor of a two-sample run of `duration` at `tq` turning through `angle_rad` in all.
fn floor(duration: f64, tq: f64, angle_rad: f64) -> f64 {
    roundoff_floor((duration / tq).round() as i64, angle_rad)
}

/// The rounding of a pasted-cubic run, added up as if it never cancelled: ≤ 8ε in angle per DP5
/// step (an MRP update and its conversion) and per interval (the product Λ_k ∘ Λ(σ) and its
/// normalisation), ε = 2⁻⁵³.
fn cubic_roundoff(duration: f64, tq: f64) -> f64 {
    8.0 * (f64::EPSILON / 2.0) * (duration / tq + duration / TO_S)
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

/// The paper's figure (§6): 0.00025″ in 720 s at 64 Hz.
const PAPER_DRIFT_ARCSEC: f64 = 2.5e-4;

#[test]
fn route_drift_over_720_s_at_64_hz_beats_the_two_sample_algorithm_and_the_paper() {
    let tq = 1.0 / 64.0;
    let (worst, last, count) = pure_inertial(&route(), tq, 720.0, 9, false);
    let two = two_sample(&route(), tq, 720.0);
    println!(
        "route 720 s 64 Hz: max {:.3e}″, final {:.3e}″ over {count} estimates; two-sample {:.3e}″ (paper 2.5e-4″)",
        worst * ARCSEC_PER_RAD,
        last * ARCSEC_PER_RAD,
        two * ARCSEC_PER_RAD
    );
    // One estimate per To over 720 s.
    assert_eq!(count, (720.0 / TO_S) as usize + 1);
    // A cubic rate per To with exact half-interval integrals is of higher order than the two-sample
    // algorithm's linear one on the same increments: never worse on this smooth motion.
    assert!(worst <= two, "max drift {worst} rad vs two-sample {two} rad");
    assert!(worst * ARCSEC_PER_RAD <= PAPER_DRIFT_ARCSEC);
}

#[test]
fn route_drift_at_32_hz_and_without_filter_beats_the_two_sample_algorithm() {
    for (tq, w) in [(1.0 / 32.0, 9usize), (1.0 / 32.0, 1), (1.0 / 64.0, 17)] {
        let (worst, _, _) = pure_inertial(&route(), tq, 240.0, w, false);
        let two = two_sample(&route(), tq, 240.0);
        println!(
            "route 240 s Tq={tq} window {w}: max {:.3e}″, two-sample {:.3e}″",
            worst * ARCSEC_PER_RAD,
            two * ARCSEC_PER_RAD
        );
        assert!(worst <= two, "Tq={tq} window {w}: {worst} vs {two}");
    }
}

/// Half-cone angle of the coning runs (0.1°) and their length [s].
const HALF_CONE_RAD: f64 = 0.1 * core::f64::consts::PI / 180.0;
const CONING_S: f64 = 60.0;

/// Coning q = R_z(Ωt) ∘ R_x(θ) ∘ R_z(−Ωt) against the two-sample algorithm computed here. The cubic per
/// To sees only the four quarter sums of each interval, so (i) its error is the same at 32 and 64 Hz
/// (exact increments: identical quarter sums, to roundoff), (ii) it is never worse than the
/// two-sample algorithm on those quarter sums (a cubic reconstruction against a linear one from the
/// same data), (iii) it beats the two-sample algorithm on the gyro's own increments while the cone is
/// slow (f·To ≤ 1/20), and (iv) loses to it at 1 Hz, where four samples per To are too few (why the
/// default integrates every increment: docs/integration.md).
#[test]
fn coning_against_the_two_sample_algorithm_on_the_same_data() {
    for f in [0.05, 0.2, 0.5, 1.0] {
        let m = coning(HALF_CONE_RAD, f);
        let angle = 2.0 * core::f64::consts::PI * f * HALF_CONE_RAD * CONING_S;
        let (p32, _, _) = pure_inertial(&m, 1.0 / 32.0, CONING_S, 9, false);
        let (p64, _, _) = pure_inertial(&m, 1.0 / 64.0, CONING_S, 17, false);
        let two_quarters = two_sample(&m, TO_S / 4.0, CONING_S);
        let two_gyro = two_sample(&m, 1.0 / 32.0, CONING_S);
        let fl = floor(CONING_S, 1.0 / 64.0, angle);
        println!(
            "coning {f} Hz: pasted cubic 32 Hz {:.3e}″, 64 Hz {:.3e}″; two-sample on quarter sums {:.3e}″, on 32 Hz increments {:.3e}″",
            p32 * ARCSEC_PER_RAD,
            p64 * ARCSEC_PER_RAD,
            two_quarters * ARCSEC_PER_RAD,
            two_gyro * ARCSEC_PER_RAD
        );
        // (i) The quarter sums differ by the quadrature's rounding only; the runs by their rounding.
        let r = cubic_roundoff(CONING_S, 1.0 / 32.0) + cubic_roundoff(CONING_S, 1.0 / 64.0);
        assert!((p32 - p64).abs() <= r, "{f} Hz: 32 Hz {p32} vs 64 Hz {p64} (rounding {r})");
        // (ii)
        assert!(p32 <= two_quarters + fl, "{f} Hz: {p32} vs two-sample on quarters {two_quarters}");
        // (iii) and (iv)
        if f * TO_S <= 1.0 / 20.0 {
            assert!(p32 <= two_gyro + fl, "{f} Hz: {p32} vs two-sample on the increments {two_gyro}");
        }
        if f >= 1.0 {
            assert!(p32 > two_gyro, "{f} Hz: {p32} vs two-sample on the increments {two_gyro}");
        }
    }
}

/// The paper's literal scheme (integrating the SG-filtered increments) loses part of the coning
/// rotation: SG attenuates the fast rate components and their non-commutative product. At 1 Hz it
/// is worse than integrating the raw increments through the same cubic, and worse than the
/// two-sample algorithm on the raw increments; on the slow route at 64 Hz it stays within the
/// paper's figure.
#[test]
fn integrating_filtered_increments_costs_coning_accuracy() {
    let m = coning(HALF_CONE_RAD, 1.0);
    let (raw, _, _) = pure_inertial(&m, 1.0 / 32.0, CONING_S, 9, false);
    let (filt, _, _) = pure_inertial(&m, 1.0 / 32.0, CONING_S, 9, true);
    let two = two_sample(&m, 1.0 / 32.0, CONING_S);
    println!(
        "coning 1 Hz, 60 s: raw-increment integration {:.3e}″, SG-filtered {:.3e}″, two-sample {:.3e}″",
        raw * ARCSEC_PER_RAD,
        filt * ARCSEC_PER_RAD,
        two * ARCSEC_PER_RAD
    );
    assert!(filt > raw && filt > two, "filtered {filt}, raw {raw}, two-sample {two}");
    let (route_filt, _, _) = pure_inertial(&route(), 1.0 / 64.0, 720.0, 9, true);
    println!("route 720 s 64 Hz, SG-filtered integration: {:.3e}″ (paper 2.5e-4″)", route_filt * ARCSEC_PER_RAD);
    assert!(route_filt * ARCSEC_PER_RAD <= PAPER_DRIFT_ARCSEC);
}
