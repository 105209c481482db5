//! RTS smoother (smoother.rs) on analytic motion with the IB and AS models of DESIGN.md §2
//! (helpers shared with the MEKF tests of astrosins-core): it must beat the forward filter and its
//! covariance must describe its errors (NEES).
#[path = "../../astrosins-core/tests/mekf_support/mod.rs"]
mod mekf_support;

use astrosins_calib::smoother::{isotropic, run_mekf, smooth, StarSample};
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::correct::mekf::MekfConfig;
use astrosins_core::math::{attitude_error, mat3, vec3, Quat, RAD_PER_ARCSEC, RAD_PER_DEG};
use mekf_support::{simulate, Motion, Pass, PassSpec, Rng};

const TQ: f64 = 1.0 / 32.0;
const SEEDS: u64 = 8;
/// Skip the start-up transient (bias still converging in the forward pass).
const FROM_S: f64 = 20.0;
/// A consistent smoother: attitude NEES/3 averages 1; 8 runs × ≈ 100 s of errors correlated over a
/// few seconds leave a spread of a few per cent: ±10 %.
const NEES_REL_TOL: f64 = 0.10;
/// In steady state with updates every To, the smoother's RMS is ≈ 0.7–0.8 of the filter's; require
/// a clear gain (below 0.9).
const GAIN_MAX: f64 = 0.9;

fn stars(pass: &Pass, sigma: f64) -> Vec<StarSample> {
    pass.star
        .iter()
        .map(|(i, q)| StarSample { t: *i as f64 * TQ, q: *q, r_body: isotropic(sigma), valid: true })
        .collect()
}

fn spec(motion: Motion, seed: u64) -> PassSpec {
    let a = RAD_PER_ARCSEC;
    let _ = seed;
    PassSpec {
        motion,
        tq: TQ,
        n: 120 * 32,
        star_every: 8,
        bias0: [1.0 * a, -0.8 * a, 0.3 * a],
        gyro_noise: 0.02 * a,
        rrw: 1e-4 * a,
        star_noise: 0.33 * a,
        calibration: GyroCalibration::IDENTITY,
    }
}

fn cfg() -> MekfConfig {
    let a = RAD_PER_ARCSEC;
    MekfConfig {
        arw_rad_rt_s: 0.02 * a / TQ.sqrt(),
        rrw_rad_s_rt_s: 1e-4 * a,
        star_noise_rad: 0.33 * a,
        ..MekfConfig::paper_default()
    }
}

#[test]
fn smoother_beats_the_filter_and_is_consistent() {
    let d = RAD_PER_DEG;
    let motions = [
        Motion { q0: Quat::from_rotvec([0.3, 0.1, -0.2]), u1: [0.2 * d, -0.25 * d, 0.1 * d], u2: [0.0; 3] },
        Motion { q0: Quat::IDENTITY, u1: [0.5 * d, 0.0, 0.0], u2: [0.0, 1.0 * d, 2.8 * d] },
    ];
    for (im, m) in motions.iter().enumerate() {
        let (mut ef, mut es, mut nees, mut n) = (0.0, 0.0, 0.0, 0usize);
        for seed in 0..SEEDS {
            let pass = simulate(&spec(*m, seed), &mut Rng::new(500 + seed + 100 * im as u64));
            let st = stars(&pass, 0.33 * RAD_PER_ARCSEC);
            let fwd = run_mekf(&cfg(), &pass.t, &pass.dtheta_g, &st, None, None).expect("run");
            let sm = smooth(&cfg(), &pass.t, &pass.dtheta_g, &st, None, None).expect("smooth");
            assert_eq!(fwd.estimates.t.len(), pass.t.len());
            assert_eq!(sm.estimates.t.len(), pass.t.len());
            for k in 0..pass.t.len() {
                if pass.t[k] < FROM_S {
                    continue;
                }
                let e_f = attitude_error(&pass.q_true[k], &fwd.estimates.q[k]);
                let e_s = attitude_error(&pass.q_true[k], &sm.estimates.q[k]);
                ef += vec3::norm2(e_f);
                es += vec3::norm2(e_s);
                let p = &sm.estimates.p[k];
                let p11 = [[p[0][0], p[0][1], p[0][2]], [p[1][0], p[1][1], p[1][2]], [p[2][0], p[2][1], p[2][2]]];
                let inv = mat3::inverse(&p11).expect("P11 invertible");
                nees += vec3::dot(e_s, mat3::mul_vec(&inv, e_s));
                n += 1;
            }
        }
        let (rf, rs) = ((ef / (3 * n) as f64).sqrt(), (es / (3 * n) as f64).sqrt());
        let mean_nees = nees / n as f64 / 3.0;
        eprintln!(
            "motion {im}: filter RMS {:.4}″, smoother {:.4}″ per axis (ratio {:.3}); smoother NEES/3 {mean_nees:.3}",
            rf / RAD_PER_ARCSEC,
            rs / RAD_PER_ARCSEC,
            rs / rf
        );
        assert!(rs < GAIN_MAX * rf, "motion {im}: smoother {rs} vs filter {rf}");
        assert!((mean_nees - 1.0).abs() < NEES_REL_TOL, "motion {im}: NEES/3 {mean_nees}");
    }
}

#[test]
fn noise_free_smoother_reproduces_the_truth() {
    let d = RAD_PER_DEG;
    let m = Motion { q0: Quat::IDENTITY, u1: [0.0, 2.0 * d, 1.0 * d], u2: [4.0 * d, 0.0, 0.5 * d] };
    let mut sp = spec(m, 0);
    sp.gyro_noise = 0.0;
    sp.rrw = 0.0;
    sp.star_noise = 0.0;
    let pass = simulate(&sp, &mut Rng::new(1));
    // Exact stars, the tuning kept: both passes stay on the truth to ≪ 0.01″ after the bias settles.
    let st = stars(&pass, 0.33 * RAD_PER_ARCSEC);
    let sm = smooth(&cfg(), &pass.t, &pass.dtheta_g, &st, None, None).expect("smooth");
    let worst = (0..pass.t.len())
        .filter(|&k| pass.t[k] > 60.0)
        .map(|k| vec3::norm(attitude_error(&pass.q_true[k], &sm.estimates.q[k])) / RAD_PER_ARCSEC)
        .fold(0.0, f64::max);
    assert!(worst < 0.01, "worst {worst}″");
}

#[test]
fn off_clock_star_samples_are_carried_to_the_gyro_time() {
    // A star sample tagged half a gyro period early, at 3 °/s: without the carry the update would
    // pull the attitude back by 3 °/s × Tq/2 ≈ 170″.
    let d = RAD_PER_DEG;
    let m = Motion { q0: Quat::IDENTITY, u1: [0.0, 0.0, 3.0 * d], u2: [0.0; 3] };
    let mut sp = spec(m, 0);
    sp.gyro_noise = 0.0;
    sp.rrw = 0.0;
    sp.star_noise = 0.0;
    sp.bias0 = [0.0; 3];
    let pass = simulate(&sp, &mut Rng::new(2));
    let st: Vec<StarSample> = (0..480)
        .map(|i| {
            let t = i as f64 * 0.25 + 0.5 * TQ;
            StarSample { t, q: m.q(t), r_body: isotropic(0.33 * RAD_PER_ARCSEC), valid: true }
        })
        .collect();
    let run = run_mekf(&cfg(), &pass.t, &pass.dtheta_g, &st, None, None).expect("run");
    let k_end = run.estimates.t.len() - 1;
    let k_truth = pass.t.len() - (run.estimates.t.len() - k_end);
    let e = vec3::norm(attitude_error(&pass.q_true[k_truth], &run.estimates.q[k_end])) / RAD_PER_ARCSEC;
    assert!(e < 0.05, "{e}″");
}
