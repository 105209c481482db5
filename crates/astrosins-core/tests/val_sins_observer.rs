//! Validation of the whole streaming SINS on synthetic paper-like passes (analytic truth, eq. (1)
//! gyro with m, Δ and bias, AS noise): bias restoration and following, attitude accuracy against
//! the analytic steady-state bound, the gain schedule, the forecast, outage and outlier recovery.
//! The simulator-based scenario tests are in tests/val_sins_scenario.py.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]
mod common;

use astrosins_core::calibration::GyroCalibration;
use astrosins_core::correct::luenberger::{double_pole_gains, steady_state, CovarianceModel, GainSchedule, NoiseModel};
use astrosins_core::math::{attitude_error, vec3, Quat, Vec3, ARCSEC_PER_RAD};
use astrosins_core::sins::{Integration, Sins, SinsConfig, SinsEstimate};
use common::{in_route, measure, paper_like, Motion, Sensors, ARCSEC};

fn config_for(s: &Sensors) -> SinsConfig {
    SinsConfig {
        tq_s: s.tq,
        to_s: s.to,
        tp_s: s.to,
        noise: NoiseModel {
            arw_rad_rt_s: s.gyro_noise / s.tq.sqrt(),
            rrw_rad_s_rt_s: 1e-4 * ARCSEC,
            star_noise_rad: s.star_noise,
        },
        calibration: GyroCalibration { scale_error: s.scale_error, misalignment_rad: s.misalignment },
        ..SinsConfig::default()
    }
}

/// Runs the SINS on (gyro, star) with AS samples kept where `keep(t)`, modified by `edit`.
fn run(
    cfg: &SinsConfig,
    gyro: &[(f64, Vec3)],
    star: &[(f64, Quat)],
    keep: &dyn Fn(f64) -> bool,
    edit: &dyn Fn(f64, Quat) -> Quat,
) -> (Vec<SinsEstimate>, Sins) {
    let mut sins = Sins::new(cfg).unwrap();
    let mut out = Vec::new();
    let mut k = 0;
    for &(t, d) in gyro {
        while k < star.len() && star[k].0 <= t + 1e-9 {
            let (ts, q) = star[k];
            sins.push_star(ts, edit(ts, q), keep(ts));
            k += 1;
        }
        sins.push_gyro(t, d);
        while let Some(e) = sins.pop_estimate() {
            out.push(e);
        }
    }
    sins.flush();
    while let Some(e) = sins.pop_estimate() {
        out.push(e);
    }
    (out, sins)
}

struct Figures {
    settle_s: f64,
    bias_rms_rel: f64,
    att_rms_route_arcsec: f64,
    att_rms_maneuver_arcsec: f64,
    rate_rms_route_arcsec_s: f64,
}

fn figures(est: &[SinsEstimate], m: &Motion, s: &Sensors) -> Figures {
    let mut last_bad = f64::NEG_INFINITY;
    let (mut sb, mut nb) = (0.0, 0.0);
    let (mut sa, mut na, mut sm, mut nm, mut sr) = (0.0, 0.0, 0.0, 0.0f64, 0.0);
    for e in est {
        let b = s.bias_at(e.t_s);
        let err = vec3::norm(vec3::sub(e.bias_rad_s, b));
        if err > 0.05 * vec3::norm(b) {
            last_bad = e.t_s;
        }
        if e.t_s >= 60.0 {
            sb += err * err;
            nb += 1.0;
        }
        let a = vec3::norm2(attitude_error(&m.q(e.t_s), &e.q_bi)) * ARCSEC_PER_RAD * ARCSEC_PER_RAD;
        if in_route(e.t_s) {
            sa += a;
            na += 1.0;
            let w = vec3::norm2(vec3::sub(e.omega_b_rad_s, m.omega(e.t_s)));
            sr += w * ARCSEC_PER_RAD * ARCSEC_PER_RAD;
        } else {
            sm += a;
            nm += 1.0;
        }
    }
    let bn = vec3::norm(s.bias_at(120.0));
    Figures {
        settle_s: last_bad + s.to,
        bias_rms_rel: (sb / nb).sqrt() / bn,
        att_rms_route_arcsec: (sa / na).sqrt(),
        att_rms_maneuver_arcsec: (sm / nm.max(1.0)).sqrt(),
        rate_rms_route_arcsec_s: (sr / na).sqrt(),
    }
}

/// False-alarm probability of the observer's χ²(3) 99.9 % gate on a consistent sample.
const GATE_FALSE_ALARM: f64 = 1e-3;

#[test]
fn the_cores_s_delta_is_the_transposed_rodrigues_rotation() {
    // S^Δ = C(Λ^Δ)ᵀ: the core's quaternion → DCM path against Rodrigues' formula written in the test
    // helpers; a transposed core matrix differs by 2 sin|Δ| ≈ 2|Δ| in the off-diagonal terms.
    for d in [[20.0, -30.0, 15.0], [-40.0, 25.0, 5.0], [3600.0, -1800.0, 900.0]] {
        let delta = vec3::scale(d, ARCSEC);
        let core = GyroCalibration { scale_error: 0.0, misalignment_rad: delta }.s_delta();
        let indep = common::s_delta_rodrigues(delta);
        for i in 0..3 {
            for j in 0..3 {
                // Both are rotations of entries ≤ 1 computed in a few operations: ≤ 4 ulps.
                assert!((core[i][j] - indep[i][j]).abs() <= 4.0 * f64::EPSILON, "{d:?} [{i}][{j}]");
            }
        }
    }
}

/// Goal: bias within 5 % by 30 s on every seed (half the paper's 60 s).
const SETTLE_GOAL_S: f64 = 30.0;
/// Relative bias RMS after 60 s: DESIGN §7 puts the optimum near 1 % at this gyro noise; 1.6 %
/// leaves room for seed-to-seed spread (a single 180 s pass has few independent bias samples).
const BIAS_RMS_REL_MAX: f64 = 0.016;
/// Attitude RMS (norm) on routes against the analytic steady-state bound √3·√(σ_v σ_st √To):
/// the bound is an asymptotic per-axis figure; transients after each maneuver and the start add
/// some. 1.3× the bound.
const ATT_BOUND_FACTOR: f64 = 1.3;

#[test]
fn paper_like_pass_on_five_seeds_and_three_parameter_sets() {
    let m = paper_like();
    let mut sets = vec![("paper", Sensors::paper())];
    let mut other_b = Sensors::paper();
    other_b.bias = [-2.0 * ARCSEC, 0.5 * ARCSEC, 1.5 * ARCSEC];
    other_b.scale_error = -2e-3;
    other_b.misalignment = [-40.0 * ARCSEC, 25.0 * ARCSEC, 5.0 * ARCSEC];
    sets.push(("other b, m, Δ", other_b));
    let mut fast = Sensors::paper();
    fast.tq = 1.0 / 64.0;
    fast.gyro_noise = 0.013 * ARCSEC / 2f64.sqrt(); // same ARW
    fast.bias = [0.5 * ARCSEC, 0.7 * ARCSEC, -1.2 * ARCSEC];
    sets.push(("64 Hz", fast));
    for (name, s) in sets {
        let cfg = config_for(&s);
        let bound = 3f64.sqrt() * cfg.noise.attitude_bound_rad(s.to) * ARCSEC_PER_RAD;
        for seed in 1..=5u64 {
            let (gyro, star) = measure(&m, &s, 240.0, seed * 7919 + name.len() as u64);
            let (est, sins) = run(&cfg, &gyro, &star, &|_| true, &|_, q| q);
            let f = figures(&est, &m, &s);
            println!(
                "{name:14} seed {seed}: settle {:5.2} s, bias RMS {:.2} %, att route {:.3}″ (bound {:.3}″), \
                 maneuver {:.3}″, rate route {:.3}″/s, corrections {}, resets {}",
                f.settle_s,
                100.0 * f.bias_rms_rel,
                f.att_rms_route_arcsec,
                bound,
                f.att_rms_maneuver_arcsec,
                f.rate_rms_route_arcsec_s,
                sins.counters().corrections,
                sins.counters().resets
            );
            assert!(f.settle_s <= SETTLE_GOAL_S, "{name} seed {seed}: settles at {} s", f.settle_s);
            assert!(f.bias_rms_rel <= BIAS_RMS_REL_MAX, "{name} seed {seed}: bias RMS {}", f.bias_rms_rel);
            assert!(
                f.att_rms_route_arcsec <= ATT_BOUND_FACTOR * bound,
                "{name} seed {seed}: att {}",
                f.att_rms_route_arcsec
            );
            // No outliers were injected: only the χ²(3) 99.9 % gate's false alarms (probability
            // 1e-3 per sample), at most their mean + 5σ (Poisson) + 1.
            let c = sins.counters();
            let mean = GATE_FALSE_ALARM * c.corrections as f64;
            assert!(
                (c.outliers as f64) <= mean + 5.0 * mean.sqrt() + 1.0,
                "{name} seed {seed}: {} outliers in {} samples",
                c.outliers,
                c.corrections
            );
        }
    }
}

#[test]
fn kalman_gains_converge_to_the_steady_state_gains() {
    let s = Sensors::paper();
    let cfg = config_for(&s);
    let m = common::route();
    let (gyro, star) = measure(&m, &s, 600.0, 3);
    let (_, sins) = run(&cfg, &gyro, &star, &|_| true, &|_, q| q);
    let ((g1, g2), _) = steady_state(&cfg.noise, cfg.to_s, 2_000_000, 1e-12);
    let (k1, k2) = sins.observer().gains();
    println!("after 600 s: g1 {k1:.4e} g2 {k2:.4e}/s; steady state g1 {g1:.4e} g2 {g2:.4e}/s");
    // After 600 s (2400 updates, continuous AS) the schedule is near its steady state; the bias
    // gain converges slowest (its time constant grows like the time since start until the RRW
    // allowance stops it). Within 50 %.
    assert!((k1 / g1 - 1.0).abs() < 0.5 && (k2 / g2 - 1.0).abs() < 0.5, "g1 {k1}/{g1}, g2 {k2}/{g2}");
}

/// The paper's stationary observer is the per-axis Luenberger loop, exactly: at rest (ω = 0), with exact
/// increments and noise-free AS samples, the SINS's b̂ after each correction equals the analytic
/// recursion x⁻_{k+1} = x⁺_k + To·β⁺_k, x⁺ = (1 − g1)x⁻, β⁺ = β − g2·x⁻ (x: truth relative to the
/// estimate, β = b − b̂; x_0 = 0 from the first sample, β_0 = b), for the double-pole gains — in both
/// of the paper's integrations and in the strapdown one.
#[test]
fn constant_gains_are_the_papers_luenberger_loop() {
    let mut s = Sensors::paper();
    s.gyro_noise = 0.0;
    s.star_noise = 0.0;
    let still = Motion { elems: vec![], q0: Quat([0.8, 0.2, -0.4, 0.4]).normalized().unwrap() };
    let (gyro, star) = measure(&still, &s, 120.0, 1);
    let (g1, g2) = double_pole_gains(10.0, s.to).unwrap();
    for (integration, filtered) in
        [(Integration::PastedCubic, true), (Integration::PastedCubic, false), (Integration::Strapdown, false)]
    {
        let mut cfg = config_for(&s);
        cfg.noise.star_noise_rad = 0.33 * ARCSEC; // the gate's and covariance's; the data are exact
        cfg.gains = GainSchedule::Constant { g1, g2_per_s: g2 };
        cfg.integration = integration;
        cfg.sg_in_integration = filtered;
        cfg.gate_sigma = 0.0;
        let (est, _) = run(&cfg, &gyro, &star, &|_| true, &|_, q| q);
        let (mut x, mut beta) = ([0.0; 3], s.bias);
        let mut worst = 0.0f64;
        for k in 1..=(120.0 / s.to) as usize {
            for a in 0..3 {
                x[a] += s.to * beta[a];
                beta[a] -= g2 * x[a];
                x[a] *= 1.0 - g1;
            }
            let t = k as f64 * s.to;
            let e = est.iter().find(|e| (e.t_s - t).abs() < 1e-9).unwrap();
            for a in 0..3 {
                worst = worst.max((e.bias_rad_s[a] - (s.bias[a] - beta[a])).abs());
            }
        }
        println!("{integration:?} (filtered {filtered}): max |b̂ − recursion| {:.2e}″/s", worst / ARCSEC);
        // Roundoff only: constant increments are integrated exactly by every scheme (≈ 1e-16 of the
        // ≈ 1e-5 rad increments per step, over 3840 steps), against |b| ≈ 6e-6 rad/s.
        assert!(worst <= 1e-9 * vec3::norm(s.bias), "{integration:?}: {worst} rad/s");
    }
}

#[test]
fn forecast_follows_a_ramped_bias_through_the_maneuvers_and_holds_a_constant_one() {
    let m = paper_like();
    let mut s = Sensors::paper();
    // 0.01 ″/s per s: the bias changes by 0.2–0.6 ″/s across a maneuver.
    s.ramp = [0.01 * ARCSEC, -0.008 * ARCSEC, 0.004 * ARCSEC];
    let (gyro, star) = measure(&m, &s, 240.0, 5);
    let mut cfg = config_for(&s);
    // A drifting bias needs a rate random walk allowance of the order of the ramp·√(…).
    cfg.noise.rrw_rad_s_rt_s = 1e-2 * ARCSEC;
    // The last instant of RM2 without AS correction (|ω| > 0.5 °/s in its middle part).
    let last_uncorrected = |est: &[SinsEstimate]| -> SinsEstimate {
        *est.iter().rfind(|e| (120.0..180.0).contains(&e.t_s) && !e.corrected).unwrap()
    };
    let end_of_rm2 = |est: &[SinsEstimate]| {
        let e = last_uncorrected(est);
        vec3::norm(vec3::sub(e.bias_rad_s, s.bias_at(e.t_s))) / ARCSEC
    };
    let (est, _) = run(&cfg, &gyro, &star, &|_| true, &|_, q| q);
    let with = end_of_rm2(&est);
    let mut hold = cfg;
    hold.forecast_window_s = 0.0;
    let (est_h, _) = run(&hold, &gyro, &star, &|_| true, &|_, q| q);
    let without = end_of_rm2(&est_h);
    println!(
        "ramped bias, end of RM2 (t = {} s): error with forecast {with:.3}″/s, held {without:.3}″/s",
        last_uncorrected(&est).t_s
    );
    assert!(with < 0.3 * without, "forecast {with} vs hold {without}");
    // Attitude at the end of RM2 (60 s without AS) is better with the forecast as well.
    let att = |est: &[SinsEstimate]| {
        let e = last_uncorrected(est);
        vec3::norm(attitude_error(&m.q(e.t_s), &e.q_bi)) * ARCSEC_PER_RAD
    };
    assert!(att(&est) < att(&est_h));

    // Constant bias: the forecast must not degrade it (no significant slope → hold).
    let s0 = Sensors::paper();
    let cfg0 = config_for(&s0);
    let mut worse = 0;
    for seed in 1..=5 {
        let (gyro, star) = measure(&m, &s0, 240.0, 100 + seed);
        let (est, _) = run(&cfg0, &gyro, &star, &|_| true, &|_, q| q);
        let mut h = cfg0;
        h.forecast_window_s = 0.0;
        let (est_h, _) = run(&h, &gyro, &star, &|_| true, &|_, q| q);
        let (a, b) = (figures(&est, &m, &s0).bias_rms_rel, figures(&est_h, &m, &s0).bias_rms_rel);
        println!("constant bias seed {seed}: bias RMS with forecast {:.3} %, held {:.3} %", 100.0 * a, 100.0 * b);
        // Allow 5 % relative: a significant slope may rarely be found by chance.
        if a > 1.05 * b {
            worse += 1;
        }
    }
    assert!(worse <= 1, "the forecast degraded a constant bias on {worse} of 5 seeds");
}

#[test]
fn outage_and_outliers_are_recovered() {
    let m = common::route();
    let s = Sensors::paper();
    let (gyro, star) = measure(&m, &s, 180.0, 21);
    // 30 s AS outage, and a 200″ outlier every 10 s outside it.
    let keep = |t: f64| !(90.0..120.0).contains(&t);
    let outlier = |t: f64, q: Quat| {
        if ((t / 10.0).round() * 10.0 - t).abs() < 1e-9 && t > 20.0 {
            q.mul(&Quat::from_rotvec([200.0 * ARCSEC, 0.0, 0.0]))
        } else {
            q
        }
    };
    for model in [CovarianceModel::PerAxis, CovarianceModel::Coupled] {
        let mut cfg = config_for(&s);
        cfg.covariance = model;
        let (est, sins) = run(&cfg, &gyro, &star, &keep, &outlier);
        let c = sins.counters();
        println!("{model:?}: counters {c:?}");
        // Every outlier was gated: t = 30, 40, …, 180 except inside the outage [90, 120) (the one at
        // 120, the first sample after it, included).
        let injected = (3..=18).filter(|k| !(9..12).contains(k)).count() as u64;
        // Plus the χ²(3) 99.9 % gate's false alarms among the good samples (mean + 5σ + 1, Poisson).
        let alarms = GATE_FALSE_ALARM * c.corrections as f64;
        let extra = c.outliers.saturating_sub(injected) as f64;
        assert!(c.outliers >= injected && extra <= alarms + 5.0 * alarms.sqrt() + 1.0, "outliers rejected: {c:?}");
        // Every valid AS sample ends as exactly one of: correction, reset, outlier.
        let valid = star.iter().filter(|(t, _)| keep(*t)).count() as u64;
        assert_eq!(c.corrections + c.resets + c.outliers, valid, "{c:?}");
        if model == CovarianceModel::PerAxis {
            // The initialisation, and the reset at the first good sample after the outage (120.25 s).
            assert_eq!(c.resets, 2);
        } else {
            // The coupled covariance grew over the outage: the first good sample after it passes the
            // χ² gate and is a Kalman update; the only reset is the initialisation.
            assert_eq!(c.resets, 1);
        }
        // One second after the outage the attitude error is back at the AS level.
        let e = est.iter().find(|e| (e.t_s - 121.0).abs() < 1e-6).unwrap();
        let a = vec3::norm(attitude_error(&m.q(e.t_s), &e.q_bi)) * ARCSEC_PER_RAD;
        // AS noise 0.33″ per axis: 3σ of the norm ≈ 1.7″.
        assert!(a < 1.7, "attitude error after the outage {a}″");
        let f = figures(&est, &m, &s);
        assert!(f.bias_rms_rel < BIAS_RMS_REL_MAX, "bias {}", f.bias_rms_rel);
    }
}
