//! Unit tests of the MEKF rate gate and rate-dependent AS noise (correct/mekf.rs): the decision uses
//! the filter's own |ω̂| (calibrated gyro + b̂), a skipped sample leaves the state untouched and the
//! covariance grows as pure propagation (compared with a twin filter that never sees the sample),
//! an accepted one is bit-identical to the ungated filter's.
use astrosins_core::correct::mekf::{Mekf, MekfConfig, MekfConfigError, MekfState, UpdateOutcome};
use astrosins_core::math::{mat3, vec3, Quat, RAD_PER_ARCSEC, RAD_PER_DEG};

const TQ: f64 = 1.0 / 32.0;
/// One AS sample every 8 increments (4 Hz, the paper's To = 0.25 s).
const STAR_EVERY: usize = 8;
/// The SINS threshold of the paper, 0.5 °/s.
const GATE_RAD_S: f64 = 0.5 * RAD_PER_DEG;
/// The AS sample carries a 2″ rotation off the truth so that an accepted update visibly moves Λ̂.
const MEAS_OFFSET_RAD: f64 = 2.0 * RAD_PER_ARCSEC;
/// Scaling R by g² and the rate-noise path compute the same numbers up to rounding of ≈1e-12 entries.
const SCALED_R_REL_TOL: f64 = 1e-12;

/// A real gyro's increments differ in their last digits (its noise); identical increments at ≥ 1 °/s
/// are the increment screen's flat-top signature of a saturation (`astrosins_core::screen`). The
/// constant-rate increments here alternate by ±1e-11 rad (2e-6″, far below every tolerance) so that
/// they read as a working gyro.
const DITHER_RAD: f64 = 1e-11;

/// The increment of step `k` at the constant rate `omega`: ω·Tq with the dither.
fn increment(omega: [f64; 3], k: usize) -> [f64; 3] {
    let d = if k % 2 == 0 { DITHER_RAD } else { -DITHER_RAD };
    vec3::add(vec3::scale(omega, TQ), [d; 3])
}

fn cfg(gate_rad_s: f64) -> MekfConfig {
    MekfConfig { max_update_rate_rad_s: gate_rad_s, ..MekfConfig::paper_default() }
}

/// Constant body rate ω from q0: Λ(t) = Λ0 ∘ Λ(ω t); the exact IB increment over Tq is ω·Tq.
fn truth(q0: &Quat, omega: [f64; 3], t: f64) -> Quat {
    q0.mul(&Quat::from_rotvec(vec3::scale(omega, t)))
}

fn measurement(q0: &Quat, omega: [f64; 3], t: f64) -> Quat {
    truth(q0, omega, t).mul(&Quat::from_rotvec([MEAS_OFFSET_RAD, -0.5 * MEAS_OFFSET_RAD, 0.3 * MEAS_OFFSET_RAD]))
}

fn max_abs_diff_p(a: &MekfState, b: &MekfState) -> f64 {
    let mut m: f64 = 0.0;
    for (ra, rb) in a.p.iter().zip(b.p.iter()) {
        for (x, y) in ra.iter().zip(rb.iter()) {
            m = m.max((x - y).abs());
        }
    }
    m
}

fn trace_p11(s: &MekfState) -> f64 {
    s.p[0][0] + s.p[1][1] + s.p[2][2]
}

/// Runs `steps` increments of a constant rate; every STAR_EVERY-th step an AS sample goes to `f`
/// (and to `twin` never). Returns the outcomes of `f`'s updates after the initialising one.
fn drive(f: &mut Mekf, twin: &mut Mekf, q0: &Quat, omega: [f64; 3], steps: usize) -> Vec<UpdateOutcome> {
    let mut out = Vec::new();
    for k in 1..=steps {
        let inc = increment(omega, k);
        f.propagate(inc);
        twin.propagate(inc);
        if k % STAR_EVERY == 0 {
            let before = f.state();
            let st = f.update_default(&measurement(q0, omega, k as f64 * TQ));
            if st.outcome == UpdateOutcome::RateGated {
                assert!(!st.accepted);
                assert_eq!(f.state(), before, "a rate-gated sample must leave the state untouched");
            }
            out.push(st.outcome);
        }
    }
    out
}

#[test]
fn gate_configuration_is_validated() {
    let ok = MekfConfig::paper_default();
    assert_eq!(ok.max_update_rate_rad_s, f64::INFINITY, "the standard (ungated) MEKF is the default");
    assert_eq!(ok.star_rate_noise_gain_per_deg_s, 0.0);
    for bad in [0.0, -1.0, f64::NAN, f64::NEG_INFINITY] {
        assert_eq!(Mekf::new(&cfg(bad)).err(), Some(MekfConfigError::RateGate), "gate {bad}");
    }
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let c = MekfConfig { star_rate_noise_gain_per_deg_s: bad, ..ok };
        assert_eq!(Mekf::new(&c).err(), Some(MekfConfigError::RateGate), "gain {bad}");
    }
    assert!(Mekf::new(&cfg(GATE_RAD_S)).is_ok());
}

#[test]
fn updates_at_high_rate_are_skipped_and_the_covariance_grows_as_pure_propagation() {
    let q0 = Quat::from_rotvec([0.3, -0.2, 0.5]);
    // Several maneuver rates above the gate (1, 3 and 5 °/s about different axes).
    for (i, omega_deg) in [[1.0, 0.0, 0.0], [0.0, 2.0, -2.2], [3.0, 3.0, 2.6]].iter().enumerate() {
        let omega = vec3::scale(*omega_deg, RAD_PER_DEG);
        assert!(vec3::norm(omega) > GATE_RAD_S, "case {i}");
        let mut f = Mekf::new(&cfg(GATE_RAD_S)).expect("cfg");
        let mut ungated = Mekf::new(&cfg(f64::INFINITY)).expect("cfg");
        // The first sample initialises the attitude whatever the rate.
        assert_eq!(f.update_default(&truth(&q0, omega, 0.0)).outcome, UpdateOutcome::Initialized);
        assert_eq!(ungated.update_default(&truth(&q0, omega, 0.0)).outcome, UpdateOutcome::Initialized);
        let mut twin = f.clone();
        let mut ungated_twin = ungated.clone();
        let p0 = trace_p11(&f.state());
        let steps = 40 * STAR_EVERY;
        let outcomes = drive(&mut f, &mut twin, &q0, omega, steps);
        assert!(outcomes.iter().all(|o| *o == UpdateOutcome::RateGated), "case {i}: {outcomes:?}");
        assert_eq!(f.counters().rate_gated as usize, outcomes.len());
        assert_eq!(f.counters().accepted, 0);
        assert_eq!(f.counters().initialized, 1);
        // Pure propagation: bit-identical to the twin that never saw a sample, and growing.
        assert_eq!(f.state(), twin.state(), "case {i}");
        assert_eq!(max_abs_diff_p(&f.state(), &twin.state()), 0.0);
        assert!(trace_p11(&f.state()) > p0, "case {i}: the attitude covariance must grow");
        // The ungated filter takes every sample and its covariance stays below the propagated one.
        let outcomes_u = drive(&mut ungated, &mut ungated_twin, &q0, omega, steps);
        assert!(outcomes_u.iter().all(|o| *o == UpdateOutcome::Accepted), "case {i}: {outcomes_u:?}");
        assert!(trace_p11(&ungated.state()) < trace_p11(&f.state()));
    }
}

#[test]
fn updates_at_low_rate_are_accepted_exactly_as_without_the_gate() {
    let q0 = Quat::from_rotvec([-0.1, 0.4, 0.2]);
    for omega_deg in [[0.0, 0.0, 0.0], [0.2, -0.25, 0.1], [0.0, 0.45, 0.0]] {
        let omega = vec3::scale(omega_deg, RAD_PER_DEG);
        let mut f = Mekf::new(&cfg(GATE_RAD_S)).expect("cfg");
        let mut u = Mekf::new(&cfg(f64::INFINITY)).expect("cfg");
        f.update_default(&truth(&q0, omega, 0.0));
        u.update_default(&truth(&q0, omega, 0.0));
        let (mut tf, mut tu) = (f.clone(), u.clone());
        let of = drive(&mut f, &mut tf, &q0, omega, 30 * STAR_EVERY);
        let ou = drive(&mut u, &mut tu, &q0, omega, 30 * STAR_EVERY);
        assert!(of.iter().all(|o| *o == UpdateOutcome::Accepted), "{omega_deg:?}: {of:?}");
        assert_eq!(of, ou);
        assert_eq!(f.state(), u.state(), "below the gate the gated filter is the standard MEKF");
        assert_eq!(f.counters().rate_gated, 0);
        assert_eq!(f.counters().accepted as usize, of.len());
        // The updates did something: the covariance is below the twin's pure propagation.
        assert!(trace_p11(&f.state()) < trace_p11(&tf.state()));
    }
}

#[test]
fn the_gate_uses_the_filter_rate_estimate_including_the_bias() {
    // Gyro reads 0.45 °/s about x; with b̂₀ = +0.1 °/s the estimated rate is 0.55 °/s (gated),
    // with b̂₀ = −0.1 °/s it is 0.35 °/s (accepted). The true motion is irrelevant to the decision.
    let q0 = Quat::IDENTITY;
    let omega_gyro = [0.45 * RAD_PER_DEG, 0.0, 0.0];
    for (b_deg, expect) in [(0.1, UpdateOutcome::RateGated), (-0.1, UpdateOutcome::Accepted)] {
        let c = MekfConfig { initial_bias_rad_s: [b_deg * RAD_PER_DEG, 0.0, 0.0], ..cfg(GATE_RAD_S) };
        let mut f = Mekf::new(&c).expect("cfg");
        assert!(f.initialize(&q0));
        for _ in 0..STAR_EVERY {
            f.propagate(vec3::scale(omega_gyro, TQ));
        }
        let w = (0.45 + b_deg) * RAD_PER_DEG;
        assert!((f.rate_norm_rad_s() - w).abs() < 1e-12 * w, "|ω̂| = {}", f.rate_norm_rad_s());
        let q_true = Quat::from_rotvec([w * STAR_EVERY as f64 * TQ, 0.0, 0.0]);
        assert_eq!(f.update_default(&q_true).outcome, expect, "b̂₀ = {b_deg} °/s");
    }
}

#[test]
fn a_pending_restart_waits_for_a_sample_below_the_gate() {
    // Twenty wildly wrong samples at rest lock the NIS gate; at 2 °/s the restart must not happen
    // (the sample is rate-gated), at rest again it does.
    let c = MekfConfig { max_consecutive_rejections: 5, ..cfg(GATE_RAD_S) };
    let mut f = Mekf::new(&c).expect("cfg");
    assert!(f.initialize(&Quat::IDENTITY));
    // Two wrong attitudes in turn: gross, but no two consecutive samples agree (no re-acquisition).
    let far = |i: usize| Quat::from_rotvec(if i % 2 == 0 { [0.0, 0.0, 0.17] } else { [0.17, 0.0, 0.0] });
    for i in 0..5 {
        f.propagate([0.0; 3]);
        assert_eq!(f.update_default(&far(i)).outcome, UpdateOutcome::Gated);
    }
    let far = far(5);
    let fast = [2.0 * RAD_PER_DEG * TQ, 0.0, 0.0];
    f.propagate(fast);
    f.propagate(fast);
    assert_eq!(f.update_default(&far).outcome, UpdateOutcome::RateGated);
    f.propagate([0.0; 3]);
    f.propagate([0.0; 3]);
    assert_eq!(f.update_default(&far).outcome, UpdateOutcome::Restarted);
    assert_eq!(f.counters().gated, 5);
    assert_eq!(f.counters().rate_gated, 1);
    assert_eq!(f.counters().restarted, 1);
}

#[test]
fn rate_dependent_noise_scales_r_by_the_square_of_the_growth() {
    // σ(ω) = σ(1 + k|ω|[°/s]): the filter with gain k must equal the k = 0 filter fed R·(1 + k|ω̂|)².
    let q0 = Quat::from_rotvec([0.2, 0.1, -0.3]);
    let r = mat3::scale(&mat3::IDENTITY, (0.33 * RAD_PER_ARCSEC) * (0.33 * RAD_PER_ARCSEC));
    for (k, omega_deg) in [(0.3, [0.0, 2.0, 1.0]), (1.0, [0.4, 0.0, 0.0]), (0.05, [3.0, -3.0, 1.0])] {
        let omega = vec3::scale(omega_deg, RAD_PER_DEG);
        let mut f =
            Mekf::new(&MekfConfig { star_rate_noise_gain_per_deg_s: k, ..MekfConfig::paper_default() }).expect("cfg");
        let mut g = Mekf::new(&MekfConfig::paper_default()).expect("cfg");
        assert!(f.initialize(&q0) && g.initialize(&q0));
        for step in 1..=20 * STAR_EVERY {
            f.propagate(increment(omega, step));
            g.propagate(increment(omega, step));
            if step % STAR_EVERY == 0 {
                let qm = measurement(&q0, omega, step as f64 * TQ);
                let grow = 1.0 + k * g.rate_norm_rad_s() / RAD_PER_DEG;
                let sf = f.update(&qm, &r);
                let sg = g.update(&qm, &mat3::scale(&r, grow * grow));
                assert_eq!(sf.outcome, UpdateOutcome::Accepted);
                assert_eq!(sg.outcome, UpdateOutcome::Accepted);
                assert!((sf.nis - sg.nis).abs() <= SCALED_R_REL_TOL * sg.nis.max(1.0));
            }
        }
        let (sf, sg) = (f.state(), g.state());
        let p_scale = sg.p.iter().flatten().fold(0.0_f64, |m, x| m.max(x.abs()));
        assert!(max_abs_diff_p(&sf, &sg) <= SCALED_R_REL_TOL * p_scale, "k = {k}");
        assert!(vec3::norm(vec3::sub(sf.bias_rad_s, sg.bias_rad_s)) <= 1e-9 * RAD_PER_ARCSEC);
        // And the growth made the filter trust the sample less than the k = 0 filter on the same R.
        let mut h = Mekf::new(&MekfConfig::paper_default()).expect("cfg");
        assert!(h.initialize(&q0));
        for step in 1..=20 * STAR_EVERY {
            h.propagate(increment(omega, step));
            if step % STAR_EVERY == 0 {
                h.update(&measurement(&q0, omega, step as f64 * TQ), &r);
            }
        }
        assert!(trace_p11(&sf) > trace_p11(&h.state()), "k = {k}");
    }
}

/// After a rate-gated stretch: at rest again, every AS sample is 5″ off the filter (the attitude the
/// uncalibrated maneuver left) — or only one is (an outlier).
fn after_maneuver(offsets_arcsec: &[f64]) -> (Mekf, Vec<UpdateOutcome>, MekfState) {
    let mut f = Mekf::new(&cfg(GATE_RAD_S)).expect("cfg");
    assert!(f.initialize(&Quat::IDENTITY));
    // Settle at rest, then a 2 °/s stretch (rate-gated), then rest again.
    for k in 1..=40 * STAR_EVERY {
        f.propagate([0.0; 3]);
        if k % STAR_EVERY == 0 {
            assert_eq!(f.update_default(&Quat::IDENTITY).outcome, UpdateOutcome::Accepted);
        }
    }
    let w = 2.0 * RAD_PER_DEG;
    let mut angle = 0.0;
    for k in 1..=4 * STAR_EVERY {
        f.propagate(increment([w, 0.0, 0.0], k));
        angle += w * TQ;
        if k % STAR_EVERY == 0 {
            let q = Quat::from_rotvec([angle, 0.0, 0.0]);
            assert_eq!(f.update_default(&q).outcome, UpdateOutcome::RateGated);
        }
    }
    let q_end = Quat::from_rotvec([angle, 0.0, 0.0]);
    for _ in 0..2 {
        f.propagate([0.0; 3]);
    }
    let before = f.state();
    let mut out = Vec::new();
    for off in offsets_arcsec {
        for _ in 0..STAR_EVERY {
            f.propagate([0.0; 3]);
        }
        let qm = q_end.mul(&Quat::from_rotvec([0.0, off * RAD_PER_ARCSEC, 0.0]));
        out.push(f.update_default(&qm).outcome);
    }
    (f, out, before)
}

#[test]
fn after_a_gated_maneuver_two_agreeing_rejected_samples_restart_the_attitude_keeping_the_bias() {
    let (f, out, before) = after_maneuver(&[5.0, 5.0, 5.0]);
    assert_eq!(out, [UpdateOutcome::Gated, UpdateOutcome::Restarted, UpdateOutcome::Accepted]);
    let s = f.state();
    // b̂ moved only by the one accepted update; P22 was kept, not reopened to the initial 10″/s.
    let sb = |st: &MekfState| (st.p[3][3] + st.p[4][4] + st.p[5][5]).sqrt();
    assert!(sb(&s) <= sb(&before) * 1.01, "bias σ {} → {}", sb(&before), sb(&s));
    assert!(sb(&s) < 0.1 * 10.0 * RAD_PER_ARCSEC);
    // The attitude follows the samples: within 1″ of the 5″-off measurement (σ_st = 0.33″).
    let q_end = Quat::from_rotvec([2.0 * RAD_PER_DEG * 4.0 * STAR_EVERY as f64 * TQ, 0.0, 0.0]);
    let q_meas = q_end.mul(&Quat::from_rotvec([0.0, 5.0 * RAD_PER_ARCSEC, 0.0]));
    let err = vec3::norm(astrosins_core::math::error_vector(&s.q_bi, &q_meas));
    assert!(err < 1.0 * RAD_PER_ARCSEC, "{} arcsec", err / RAD_PER_ARCSEC);
    assert_eq!(f.counters().restarted, 1);
    assert_eq!(f.counters().gated, 1);
}

#[test]
fn an_isolated_outlier_after_a_gated_maneuver_does_not_restart() {
    let (f, out, _) = after_maneuver(&[30.0, 0.0, 0.0]);
    assert_eq!(out, [UpdateOutcome::Gated, UpdateOutcome::Accepted, UpdateOutcome::Accepted]);
    assert_eq!(f.counters().restarted, 0);
    // Two outliers that disagree (30″ about +y, then −30″) do not restart either.
    let (f, out, _) = after_maneuver(&[30.0, -30.0, 0.0]);
    assert_eq!(out, [UpdateOutcome::Gated, UpdateOutcome::Gated, UpdateOutcome::Accepted]);
    assert_eq!(f.counters().restarted, 0);
}

#[test]
fn the_ungated_filter_reacquires_only_gross_errors() {
    // Without the gate there is no rate-gated stretch: agreeing rejected samples of a moderate error
    // (5″ = 15σ of the AS) only count towards the generic restart; a gross one (20″ = 60σ, beyond
    // GROSS_FACTOR × the gate) re-acquires at the second sample.
    for (off_arcsec, expect) in [
        (5.0, [UpdateOutcome::Gated; 5]),
        (
            20.0,
            [
                UpdateOutcome::Gated,
                UpdateOutcome::Restarted,
                UpdateOutcome::Accepted,
                UpdateOutcome::Accepted,
                UpdateOutcome::Accepted,
            ],
        ),
    ] {
        let mut f = Mekf::new(&MekfConfig { max_consecutive_rejections: 0, ..cfg(f64::INFINITY) }).expect("cfg");
        assert!(f.initialize(&Quat::IDENTITY));
        for k in 1..=40 * STAR_EVERY {
            f.propagate([0.0; 3]);
            if k % STAR_EVERY == 0 {
                f.update_default(&Quat::IDENTITY);
            }
        }
        let off = Quat::from_rotvec([0.0, off_arcsec * RAD_PER_ARCSEC, 0.0]);
        let mut out = vec![];
        for _ in 0..5 {
            for _ in 0..STAR_EVERY {
                f.propagate([0.0; 3]);
            }
            out.push(f.update_default(&off).outcome);
        }
        assert_eq!(out, expect, "{off_arcsec}″");
    }
}
