//! The SINS's own integration (strapdown, every increment) against analytic coning truth, pure
//! inertial, exact closed-form increments, 60 s: its error must be at most a tenth of the classical
//! two-sample algorithm's on the same increments (computed here) wherever the cone frequency is at
//! most 1/16 of the gyro rate and that error is above roundoff, and must fall at least 4× when the
//! gyro rate doubles. Smoothed and real-time modes; the estimates are the SINS's output rows.
//!
//! The error measured is the drift between the first output row after the start-up (node 16) and the
//! end, angle((Λ_16~ Λ_n) vs (Λ̂_16~ Λ̂_n)): the first steps of a stretch have no past increments (a
//! causal integrator cannot know the rate variation inside its first step: one step's coning term,
//! ≈ 5e-5″ here, once), and the two-sample reference is given the increments before the start.
#![allow(clippy::unwrap_used)]
mod strapdown_support;

use astrosins_core::integrate::strapdown::Algorithm;
use astrosins_core::math::ARCSEC_PER_RAD;
use astrosins_core::sins::{Mode, Sins, SinsConfig};
use strapdown_support::{angle_error, roundoff_floor, run, Coning};

/// Half-cone angle (the grid): 0.1°.
const HALF_CONE_RAD: f64 = 0.1 * core::f64::consts::PI / 180.0;
/// The goal: ≤ 0.1 × the two-sample error at f_cone ≤ f_gyro/16 (issue 12).
const RATIO_GOAL: f64 = 0.1;
/// Duration of each run [s].
const DURATION_S: f64 = 60.0;
/// The node the drift is measured from (the first output row after the start-up steps).
const START_NODE: i64 = 16;

/// Final attitude error [rad] of the SINS in pure inertial mode on coning `c`.
fn sins_final_error(c: &Coning, mode: Mode) -> f64 {
    let tq = c.tq();
    let cfg = SinsConfig {
        tq_s: tq,
        to_s: 16.0 * tq,
        tp_s: 16.0 * tq,
        mode,
        initial_quaternion: Some(c.q(0)),
        max_angular_accel_rad_s2: 0.0,
        ..SinsConfig::default()
    };
    let mut sins = Sins::new(&cfg).unwrap();
    let n = (DURATION_S / tq).round() as i64;
    let (mut first, mut last) = (None, None);
    let mut take = |sins: &mut Sins| {
        while let Some(e) = sins.pop_estimate() {
            match (e.t_s / tq).round() as i64 {
                START_NODE => first = Some(e.q_bi),
                node if node == n => last = Some(e.q_bi),
                _ => {}
            }
        }
    };
    // Extra increments after the end so the smoothed window is full at the last node of interest.
    for s in 0..n + 8 {
        sins.push_gyro((s + 1) as f64 * tq, c.increment(s));
        take(&mut sins);
    }
    sins.flush();
    take(&mut sins);
    let (a, b) = (first.unwrap(), last.unwrap());
    angle_error(&c.q(START_NODE).conj_mul(&c.q(n)), &a.conj_mul(&b))
}

fn two_sample_final_error(c: &Coning) -> f64 {
    let n = (DURATION_S / c.tq()).round() as i64;
    run(Algorithm::TwoSample, n, |s| c.increment(s), |s| c.q(s)).0
}

#[test]
fn sins_coning_error_is_a_tenth_of_the_two_sample_algorithm() {
    for mode in [Mode::Smoothed, Mode::RealTime] {
        for gyro_hz in [32i64, 64, 128] {
            for cone_hz in [0.5, 1.0, 2.0] {
                if cone_hz > gyro_hz as f64 / 16.0 {
                    continue;
                }
                let c = Coning::new(HALF_CONE_RAD, cone_hz, gyro_hz);
                let n = (DURATION_S / c.tq()).round() as i64;
                let floor =
                    roundoff_floor(n, n as f64 * 2.0 * core::f64::consts::PI * cone_hz * c.tq() * HALF_CONE_RAD);
                let ours = sins_final_error(&c, mode);
                let two = two_sample_final_error(&c);
                println!(
                    "{mode:?} {gyro_hz} Hz, cone {cone_hz} Hz: SINS {:.3e}″, two-sample {:.3e}″",
                    ours * ARCSEC_PER_RAD,
                    two * ARCSEC_PER_RAD
                );
                // The SINS's output goes through the estimate's quaternion (≤ a few ε) besides the
                // integration: compare above 100× the roundoff floor only.
                if two > 100.0 * floor {
                    assert!(ours <= RATIO_GOAL * two + 10.0 * floor, "{mode:?} {gyro_hz}/{cone_hz}: {ours} vs {two}");
                }
            }
        }
    }
}

#[test]
fn sins_coning_error_falls_at_least_4x_per_gyro_rate_doubling() {
    // 5 Hz coning: far above roundoff at 32–128 Hz for both modes.
    for mode in [Mode::Smoothed, Mode::RealTime] {
        let errs: Vec<f64> =
            [32i64, 64, 128].iter().map(|&g| sins_final_error(&Coning::new(HALF_CONE_RAD, 5.0, g), mode)).collect();
        println!(
            "{mode:?} 5 Hz cone at 32/64/128 Hz: {:?}″",
            errs.iter().map(|e| e * ARCSEC_PER_RAD).collect::<Vec<_>>()
        );
        for w in errs.windows(2) {
            assert!(w[1] <= w[0] / 4.0, "{mode:?}: {w:?}");
        }
    }
}
