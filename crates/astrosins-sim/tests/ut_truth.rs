//! Truth integration against analytic attitudes, and the smoothness of the motion plan.
#![allow(clippy::unwrap_used)]

use astrosins_core::math::{vec3, Quat, Vec3, ARCSEC_PER_RAD, RAD_PER_DEG};
use astrosins_sim::truth::{propagate, TruthGrid};
use astrosins_sim::{Scenario, SegmentKind, PAPER_SCENARIO};

/// Required truth accuracy over a run: 1e-6 arcsec (far below every sensor error it is compared with).
const TRUTH_TOL_ARCSEC: f64 = 1e-6;

/// Coning: Λ(t) = (cos(α/2), sin(α/2) cos Ωt, sin(α/2) sin Ωt, 0), the rotation by α about an axis
/// turning in the xy plane; its rate ω = 2·vect(Λ̃ ∘ Λ̇) from the closed-form Λ̇.
struct Coning {
    alpha: f64,
    big_omega: f64,
}

impl Coning {
    fn q(&self, t: f64) -> Quat {
        let (s, c) = (0.5 * self.alpha).sin_cos();
        let (sw, cw) = (self.big_omega * t).sin_cos();
        Quat([c, s * cw, s * sw, 0.0])
    }
    fn omega(&self, t: f64) -> Vec3 {
        let s = (0.5 * self.alpha).sin();
        let (sw, cw) = (self.big_omega * t).sin_cos();
        let qdot = Quat([0.0, -s * self.big_omega * sw, s * self.big_omega * cw, 0.0]);
        let p = self.q(t).conj().mul(&qdot);
        [2.0 * p.0[1], 2.0 * p.0[2], 2.0 * p.0[3]]
    }
}

fn err_arcsec(a: &Quat, b: &Quat) -> f64 {
    vec3::norm(a.conj_mul(b).to_rotvec()) * ARCSEC_PER_RAD
}

#[test]
fn coning_matches_analytic_over_240_s() {
    // α = 20°, period 30 s: |ω| = 2 Ω sin(α/2) ≈ 4.2 °/s, an agile maneuver's rate that never stops turning.
    let c = Coning { alpha: 20.0 * RAD_PER_DEG, big_omega: 2.0 * core::f64::consts::PI / 30.0 };
    let w = |t: f64| c.omega(t);
    let tq = 1.0 / 32.0;
    let n = (240.0 / tq) as usize;
    let grid = TruthGrid::integrate(&w, &[], c.q(0.0), tq, n, 2);
    let worst = (0..=n).map(|s| err_arcsec(&c.q(s as f64 * tq), &grid.at_index(s))).fold(0.0, f64::max);
    println!("coning: worst error over 240 s = {worst:.3e} arcsec");
    assert!(worst < TRUTH_TOL_ARCSEC, "coning error {worst:e} arcsec");
    // The sampler between grid points.
    let t = 123.456_789;
    assert!(err_arcsec(&c.q(t), &grid.at(&w, &[], t)) < TRUTH_TOL_ARCSEC);
}

#[test]
fn magnus_step_is_sixth_order() {
    // Global error ∝ h⁶: halving h divides it by ≈64 (accept > 40; rounding floors the small end).
    let c = Coning { alpha: 60.0 * RAD_PER_DEG, big_omega: 2.0 };
    let w = |t: f64| c.omega(t);
    let e = |h: f64| err_arcsec(&c.q(10.0), &propagate(&w, &c.q(0.0), 0.0, 10.0, h, &[]));
    let (e1, e2) = (e(0.1), e(0.05));
    println!("magnus: e(0.1) = {e1:e}, e(0.05) = {e2:e}, ratio {}", e1 / e2);
    assert!(e1 / e2 > 40.0, "ratio {}", e1 / e2);
}

#[test]
fn constant_rate_matches_analytic() {
    let w0 = [0.03, -0.05, 0.08];
    let w = |_t: f64| w0;
    let q0 = Quat::from_rotvec([0.3, 0.2, -0.1]);
    let tq = 1.0 / 32.0;
    let n = (240.0 / tq) as usize;
    let grid = TruthGrid::integrate(&w, &[], q0, tq, n, 2);
    let worst = (0..=n)
        .map(|s| err_arcsec(&q0.mul(&Quat::from_rotvec(vec3::scale(w0, s as f64 * tq))), &grid.at_index(s)))
        .fold(0.0, f64::max);
    println!("constant rate: worst error = {worst:.3e} arcsec");
    assert!(worst < TRUTH_TOL_ARCSEC);
}

#[test]
fn paper_truth_converged_against_finer_integration() {
    // The plan's own truth against a 4× finer integration: the default step is converged.
    let s = Scenario::from_toml_str(PAPER_SCENARIO).unwrap();
    let w = |t: f64| s.motion.omega(t);
    let n = s.n_gyro();
    let a = TruthGrid::integrate(&w, s.motion.breakpoints(), s.initial_quaternion, s.tq_s, n, s.substeps_per_tq);
    let b = TruthGrid::integrate(&w, s.motion.breakpoints(), s.initial_quaternion, s.tq_s, n, 4 * s.substeps_per_tq);
    let worst = (0..=n).map(|k| err_arcsec(&a.at_index(k), &b.at_index(k))).fold(0.0, f64::max);
    println!("paper truth vs 4x finer: {worst:.3e} arcsec");
    assert!(worst < TRUTH_TOL_ARCSEC);
}

/// Finite-difference step for the continuity checks, s.
const FD_H: f64 = 1e-6;

#[test]
fn omega_and_omega_dot_continuous_at_every_boundary() {
    for text in [PAPER_SCENARIO, astrosins_sim::AGILE_SCENARIO] {
        let s = Scenario::from_toml_str(text).unwrap();
        let m = &s.motion;
        for &t in m.breakpoints() {
            if t <= 0.0 || t >= m.duration() {
                continue;
            }
            let l = m.omega(t - FD_H);
            let r = m.omega(t + FD_H);
            let c = m.omega(t);
            // A jump in ω would show as |r − l| ≫ |ω̇|·2h; ω̇ ≲ 0.1 rad/s² here.
            let jump = vec3::norm(vec3::sub(r, l));
            assert!(jump < 1e-6, "ω jumps by {jump:e} at t = {t}");
            // One-sided derivatives from each side agree (ω̇ continuous): second-order one-sided
            // differences, error O(h²·ω⃛) ≪ 1e-6.
            let h = 1e-4;
            let dl = vec3::scale(
                vec3::add(vec3::sub(vec3::scale(c, 3.0), vec3::scale(m.omega(t - h), 4.0)), m.omega(t - 2.0 * h)),
                0.5 / h,
            );
            let dr = vec3::scale(
                vec3::sub(vec3::sub(vec3::scale(m.omega(t + h), 4.0), vec3::scale(c, 3.0)), m.omega(t + 2.0 * h)),
                0.5 / h,
            );
            let djump = vec3::norm(vec3::sub(dr, dl));
            assert!(djump < 1e-6, "ω̇ jumps by {djump:e} rad/s² at t = {t}");
        }
    }
}

#[test]
fn paper_plan_rates() {
    let s = Scenario::from_toml_str(PAPER_SCENARIO).unwrap();
    for seg in s.motion.segments() {
        let m = s.motion.max_rate(seg.t0, seg.t1, 0.01) / RAD_PER_DEG;
        println!("{:4} {:9} [{:5.1}, {:5.1})  max |ω| = {m:.3} °/s", seg.name, seg.kind().as_str(), seg.t0, seg.t1);
        match seg.kind() {
            SegmentKind::Route => assert!(m <= 0.5),
            SegmentKind::Maneuver => assert!((4.0..=5.0).contains(&m)),
        }
    }
}
