//! Unit tests of the MEKF's increment screen and re-acquisition (correct/mekf): spikes replaced and
//! counted, a saturation (rate limit or flat tops) flags the estimates and suspends the updates until
//! two agreeing AS samples restart the attitude (no bias learnt from it), and the re-acquisition of a
//! large attitude error agrees in the inertial frame. Truth: the analytic motion of `mekf_support`.
#[path = "mekf_support/mod.rs"]
mod mekf_support;

use astrosins_core::calibration::GyroCalibration;
use astrosins_core::correct::mekf::{Mekf, MekfConfig, UpdateOutcome};
use astrosins_core::math::{attitude_error, vec3, Quat, Vec3, ARCSEC_PER_RAD, RAD_PER_ARCSEC, RAD_PER_DEG};
use mekf_support::{simulate, Motion, Pass, PassSpec, Rng};

const TQ: f64 = 1.0 / 32.0;
const STAR_EVERY: usize = 8;
/// The paper's sensors (DESIGN.md §7): 0.013″ per increment, 0.33″ AS.
const GYRO_NOISE_RAD: f64 = 0.013 * RAD_PER_ARCSEC;
const STAR_NOISE_RAD: f64 = 0.33 * RAD_PER_ARCSEC;
/// A re-acquired attitude is the AS sample's: within 3σ of the 0.33″ AS noise per axis (norm).
const REACQUIRED_TOL_ARCSEC: f64 = 3.0 * 0.33 * 1.8;
/// A spike replaced by the line through its predecessors differs from the true increment by about
/// the increment noise (0.013″), three of them by < 0.05″ of attitude.
const SPIKE_COST_TOL_ARCSEC: f64 = 0.05;

fn cfg() -> MekfConfig {
    MekfConfig {
        arw_rad_rt_s: GYRO_NOISE_RAD / TQ.sqrt(),
        star_noise_rad: STAR_NOISE_RAD,
        initial_attitude_sigma_rad: 10.0 * RAD_PER_ARCSEC,
        ..MekfConfig::paper_default()
    }
}

fn pass(motion: Motion, n: usize, seed: u64) -> Pass {
    let spec = PassSpec {
        motion,
        tq: TQ,
        n,
        star_every: STAR_EVERY,
        bias0: [1.0 * RAD_PER_ARCSEC, -0.8 * RAD_PER_ARCSEC, 0.3 * RAD_PER_ARCSEC],
        gyro_noise: GYRO_NOISE_RAD,
        rrw: 0.0,
        star_noise: STAR_NOISE_RAD,
        calibration: GyroCalibration::IDENTITY,
    };
    simulate(&spec, &mut Rng::new(seed))
}

/// One filter over the pass with the increments `dtheta`: per gyro step the attitude error [″] and
/// the quality flag, and the AS outcomes with their gyro index.
struct Run {
    err_arcsec: Vec<f64>,
    quality: Vec<bool>,
    outcomes: Vec<(usize, UpdateOutcome)>,
    bias: Vec<Vec3>,
    filter: Mekf,
    /// Steps flagged after the fact ([`Mekf::saturated_before`]).
    late_flags: usize,
}

fn run(cfg: &MekfConfig, p: &Pass, dtheta: &[Vec3]) -> Run {
    let mut f = Mekf::new(cfg).expect("cfg");
    let mut stars = p.star.iter().peekable();
    let mut out =
        Run { err_arcsec: vec![], quality: vec![], outcomes: vec![], bias: vec![], filter: f.clone(), late_flags: 0 };
    while let Some((0, q)) = stars.peek().copied() {
        out.outcomes.push((0, f.update_default(q).outcome));
        stars.next();
    }
    for (k, d) in dtheta.iter().enumerate() {
        f.propagate(*d);
        while let Some((i, q)) = stars.peek().copied() {
            if *i != k + 1 {
                break;
            }
            out.outcomes.push((k + 1, f.update_default(q).outcome));
            stars.next();
        }
        out.err_arcsec.push(vec3::norm(attitude_error(&p.q_true[k], &f.state().q_bi)) * ARCSEC_PER_RAD);
        // A flat top recognised late flags the steps it began in too (as the whole-pass runner does).
        let back = f.saturated_before() as usize;
        let from = out.quality.len().saturating_sub(back);
        out.quality[from..].iter_mut().for_each(|q| *q = false);
        out.late_flags += back;
        out.quality.push(f.quality());
        out.bias.push(f.state().bias_rad_s);
    }
    out.filter = f;
    out
}

/// A pass whose body rate is piecewise constant over each increment, `rate(t)` at mid-interval: the
/// truth is then exactly Λ_k = Λ_{k−1} ∘ exp(ω_k Tq), and the increments of eq. (1) are
/// (ω_k − b) Tq + noise, with AS samples every `STAR_EVERY` increments.
fn profile_pass(rate: impl Fn(f64) -> Vec3, n: usize, seed: u64) -> Pass {
    let mut rng = Rng::new(seed);
    let b = [1.0 * RAD_PER_ARCSEC, -0.8 * RAD_PER_ARCSEC, 0.3 * RAD_PER_ARCSEC];
    let mut q = Quat::from_rotvec([0.3, -0.2, 0.5]);
    let noisy = |q: Quat, rng: &mut Rng| q.mul(&Quat::from_rotvec(rng.normal3(STAR_NOISE_RAD)));
    let mut p = Pass { tq: TQ, t: vec![], dtheta_g: vec![], q_true: vec![], bias_true: vec![], star: vec![] };
    p.star.push((0, noisy(q, &mut rng)));
    for k in 1..=n {
        let w = rate((k as f64 - 0.5) * TQ);
        q = q.mul(&Quat::from_rotvec(vec3::scale(w, TQ)));
        p.t.push(k as f64 * TQ);
        p.dtheta_g.push(vec3::add(vec3::scale(vec3::sub(w, b), TQ), rng.normal3(GYRO_NOISE_RAD)));
        p.q_true.push(q);
        p.bias_true.push(b);
        if k % STAR_EVERY == 0 {
            p.star.push((k, noisy(q, &mut rng)));
        }
    }
    p
}

/// A route at 0.37 °/s with two slews about x peaking at 2.8 °/s (raised cosines over 20–30 s and
/// 50–60 s): above a 1.2 °/s limit for ≈ 6 s each.
fn slew_pass(seed: u64) -> Pass {
    let bump = |t: f64, t0: f64| {
        let x = (t - t0) / 10.0;
        if (0.0..1.0).contains(&x) {
            0.5 * (1.0 - (2.0 * core::f64::consts::PI * x).cos())
        } else {
            0.0
        }
    };
    let rate = move |t: f64| {
        let slew = 2.5 * (bump(t, 20.0) - bump(t, 50.0));
        vec3::scale([0.3 + slew, 0.2, 0.1], RAD_PER_DEG)
    };
    profile_pass(rate, 2560, seed)
}

/// The increments of `p` with every axis clipped at `limit_rad_s` (a saturated gyro outputs its
/// limit), and which increments were clipped.
fn clipped(p: &Pass, limit_rad_s: f64) -> (Vec<Vec3>, Vec<bool>) {
    let lim = limit_rad_s * TQ;
    let d: Vec<Vec3> = p.dtheta_g.iter().map(|v| v.map(|x| x.clamp(-lim, lim))).collect();
    let hit = p.dtheta_g.iter().map(|v| v.iter().any(|x| x.abs() > lim)).collect();
    (d, hit)
}

#[test]
fn three_spikes_are_replaced_and_counted() {
    for seed in [1, 2, 3] {
        // At 0.36 °/s an increment is 2e-4 rad: × 1000 it is 0.2 rad, below the 0.5 rad of an
        // unphysical increment (held, not screened).
        let p = pass(
            Motion { q0: Quat::IDENTITY, u1: [0.3 * RAD_PER_DEG, 0.2 * RAD_PER_DEG, 0.0], u2: [0.0; 3] },
            1920,
            seed,
        );
        let mut d = p.dtheta_g.clone();
        for k in [400, 900, 1500] {
            d[k] = vec3::scale(d[k], 1000.0);
        }
        let clean = run(&cfg(), &p, &p.dtheta_g);
        let spiked = run(&cfg(), &p, &d);
        assert_eq!(spiked.filter.counters().gyro_spikes, 3, "seed {seed}");
        assert_eq!(clean.filter.counters().gyro_spikes, 0, "seed {seed}: no false spike");
        let worst = spiked.err_arcsec.iter().zip(&clean.err_arcsec).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(worst < SPIKE_COST_TOL_ARCSEC, "seed {seed}: {worst}″ from the spikes");
        assert!(spiked.quality.iter().all(|q| *q), "a replaced spike needs no flag");
        // Unscreened, one spike is 999 increments of 0.36 °/s·Tq: ≈ 40000″ of attitude.
        let unscreened = vec3::norm(vec3::scale(p.dtheta_g[400], 999.0)) * ARCSEC_PER_RAD;
        assert!(unscreened > 1e4);
    }
}

/// The saturation story, with the rate limit configured (`limit_known`) or detected from the flat tops.
fn saturation_is_flagged_and_reacquired(limit_known: bool) {
    let limit = 1.2 * RAD_PER_DEG;
    for seed in [4, 5] {
        let p = slew_pass(seed);
        let (d, hit) = clipped(&p, limit);
        let n_hit = hit.iter().filter(|h| **h).count();
        assert!(n_hit > 300, "the pass must saturate: {n_hit}");
        let c = MekfConfig { gyro_rate_limit_rad_s: if limit_known { limit } else { f64::INFINITY }, ..cfg() };
        let r = run(&c, &p, &d);
        let counted = r.filter.counters().gyro_saturated as usize;
        // A flat top is recognised once its run is long enough (≥ 4 identical increments); the
        // increments before are reported after the fact (`saturated_before`), and flagged.
        assert!(counted + r.late_flags >= n_hit && counted <= n_hit + 2, "seed {seed}: {counted} of {n_hit}");
        assert!(limit_known || r.late_flags > 0, "seed {seed}: no flat top reported after the fact");
        // Every row the filter vouches for is right, and every saturated increment's row is flagged.
        for (k, ((q, e), h)) in r.quality.iter().zip(&r.err_arcsec).zip(&hit).enumerate() {
            assert!(!q || *e < 5.0, "seed {seed}, step {k}: {e}″ with quality 1");
            assert!(!h || !q, "seed {seed}, step {k}: a saturated increment's row is flagged");
        }
        // Unflagged, the clipped increments cost degrees.
        let worst = r.err_arcsec.iter().fold(0.0, |m: f64, x| m.max(*x));
        assert!(worst > 100.0, "seed {seed}: the saturation must hurt ({worst}″)");
        // No update while the attitude waits: the bias is frozen from the first flagged row to the
        // re-acquisition, and every sample in between is a candidate only.
        let first = r.quality.iter().position(|q| !*q).unwrap_or(0);
        let back = (first..d.len()).find(|k| r.quality[*k] && !hit[*k]).unwrap_or(d.len() - 1);
        assert!(r.bias[first..back].windows(2).all(|w| w[0] == w[1]), "seed {seed}: bias learnt while saturated");
        let during: Vec<_> = r.outcomes.iter().filter(|(i, _)| *i > first && *i < back).map(|(_, o)| *o).collect();
        assert!(!during.is_empty() && during.iter().all(|o| *o == UpdateOutcome::Reacquiring), "{during:?}");
        // The attitude comes back within a few AS samples of the end of each stretch.
        assert_eq!(r.filter.counters().restarted, 2, "seed {seed}: {:?}", r.filter.counters());
        for k in 1..d.len() {
            if hit[k - 1] && !hit[k] {
                let back = (k..d.len()).find(|j| r.quality[*j]).expect("re-acquired");
                assert!(back - k <= 3 * STAR_EVERY, "seed {seed}: re-acquired {} steps after the end", back - k);
                assert!(r.err_arcsec[back] < REACQUIRED_TOL_ARCSEC, "seed {seed}: {}″", r.err_arcsec[back]);
            }
        }
    }
}

#[test]
fn a_saturation_at_the_configured_rate_limit_is_flagged_and_reacquired() {
    saturation_is_flagged_and_reacquired(true);
}

#[test]
fn flat_topped_increments_are_flagged_and_reacquired_without_a_configured_limit() {
    saturation_is_flagged_and_reacquired(false);
}

#[test]
fn a_large_attitude_error_after_a_gated_maneuver_is_reacquired_in_the_inertial_frame() {
    // At 0.45 °/s (below the 0.5 °/s gate) the body turns 0.11° between samples: the body-axes
    // residual of a 0.8° error turns by ≈ 5.5″, beyond the ≈ 2″ agreement gate, while the inertial
    // error stays put. The filter enters the route with the error a 10 % scale error over an 8°
    // rate-gated slew leaves.
    let gate = 0.5 * RAD_PER_DEG;
    let c = MekfConfig { max_update_rate_rad_s: gate, max_consecutive_rejections: 0, ..cfg() };
    for seed in [6, 7, 8] {
        let mut rng = Rng::new(seed);
        let slew = Motion { q0: Quat::from_rotvec([0.1, 0.2, 0.3]), u1: [2.0 * RAD_PER_DEG, 0.0, 0.0], u2: [0.0; 3] };
        let mut f = Mekf::new(&c).expect("cfg");
        assert_eq!(f.update_default(&slew.q(0.0)).outcome, UpdateOutcome::Initialized);
        for k in 1..=128 {
            let inc = vec3::add(
                vec3::scale(slew.increment((k - 1) as f64 * TQ, k as f64 * TQ), 1.1),
                rng.normal3(GYRO_NOISE_RAD),
            );
            f.propagate(inc);
            if k % STAR_EVERY == 0 {
                assert_eq!(f.update_default(&slew.q(k as f64 * TQ)).outcome, UpdateOutcome::RateGated);
            }
        }
        let q_end = slew.q(128.0 * TQ);
        let err0 = vec3::norm(attitude_error(&q_end, &f.state().q_bi)) * ARCSEC_PER_RAD;
        assert!(err0 > 2000.0, "the slew must leave a large error: {err0}″");
        // The route: 0.45 °/s about y, correct increments, AS samples with noise.
        let route = Motion { q0: q_end, u1: [0.0, 0.45 * RAD_PER_DEG, 0.0], u2: [0.0; 3] };
        let mut outcomes = vec![];
        for k in 1..=64 {
            let (a, b) = ((k - 1) as f64 * TQ, k as f64 * TQ);
            f.propagate(vec3::add(route.increment(a, b), rng.normal3(GYRO_NOISE_RAD)));
            if k % STAR_EVERY == 0 {
                let qm = route.q(b).mul(&Quat::from_rotvec(rng.normal3(STAR_NOISE_RAD)));
                outcomes.push(f.update_default(&qm).outcome);
            }
        }
        assert_eq!(outcomes[..2], [UpdateOutcome::Gated, UpdateOutcome::Restarted], "seed {seed}: {outcomes:?}");
        assert!(outcomes[2..].iter().all(|o| *o == UpdateOutcome::Accepted), "seed {seed}: {outcomes:?}");
        let err = vec3::norm(attitude_error(&route.q(64.0 * TQ), &f.state().q_bi)) * ARCSEC_PER_RAD;
        assert!(err < REACQUIRED_TOL_ARCSEC, "seed {seed}: {err}″ after the re-acquisition");
    }
}

#[test]
fn a_wrong_initial_attitude_is_reacquired_at_the_second_sample_and_its_rows_flagged() {
    // Started from a given attitude 5° or 30° off (its prior σ is 1°: 5σ, not gross for the state,
    // but 5e4σ of the AS): the first sample is a candidate (rows flagged), the second agrees with it
    // in the inertial frame and restarts the filter; the rows before are reported superseded.
    for (seed, angle_deg) in [(9, 5.0), (10, 30.0)] {
        let p = pass(
            Motion {
                q0: Quat::from_rotvec([0.2, 0.1, -0.4]),
                u1: [0.2 * RAD_PER_DEG, 0.3 * RAD_PER_DEG, 0.0],
                u2: [0.0; 3],
            },
            640,
            seed,
        );
        let mut f = Mekf::new(&cfg()).expect("cfg");
        let wrong = p.star[0].1.mul(&Quat::from_rotvec(vec3::scale([0.6, 0.0, 0.8], angle_deg * RAD_PER_DEG)));
        assert!(f.initialize(&wrong));
        let mut outcomes = vec![];
        let mut rows = vec![];
        let mut superseded = 0;
        for (k, d) in p.dtheta_g.iter().enumerate() {
            f.propagate(*d);
            if let Some((_, q)) = p.star.iter().find(|(i, _)| *i == k + 1) {
                outcomes.push(f.update_default(q).outcome);
                superseded = superseded.max(f.superseded_steps());
            }
            rows.push((f.quality(), vec3::norm(attitude_error(&p.q_true[k], &f.state().q_bi)) * ARCSEC_PER_RAD));
        }
        assert_eq!(outcomes[..2], [UpdateOutcome::Gated, UpdateOutcome::Restarted], "seed {seed}: {outcomes:?}");
        // Restarted with the bias covariance reopened: it converges again (a few samples beyond the
        // gate on the way), with no further restart.
        let accepted = outcomes[2..].iter().filter(|o| **o == UpdateOutcome::Accepted).count();
        assert!(!outcomes[2..].contains(&UpdateOutcome::Restarted) && accepted * 10 >= 9 * (outcomes.len() - 2));
        // Between the two samples the filter cannot vouch; before the first it did not know yet —
        // the restart reports every step since the start superseded (the 15 rows before it).
        assert!(rows[STAR_EVERY..2 * STAR_EVERY - 1].iter().all(|(q, _)| !q), "seed {seed}");
        assert!(superseded as usize >= 2 * STAR_EVERY - 1, "seed {seed}: {superseded}");
        assert!(rows[2 * STAR_EVERY..].iter().all(|(q, e)| *q && *e < REACQUIRED_TOL_ARCSEC), "seed {seed}");
    }
}
