//! The rate-residual check (rate_residual.rs) against analytic truth: a pass of constant body rates
//! about changing axes, gyro increments of eq. (1) with a known scale error and misalignment, AS
//! samples with white noise and outliers. The fit recovers m and Δ; with the true calibration
//! applied, A = 0 is not rejected.
#![allow(clippy::unwrap_used)]

use astrosins_calib::rate_residual::{fit_rate_residuals, pair_residuals};
use astrosins_calib::star_noise::GyroTrack;
use astrosins_calib::stats::chi2_quantile;
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::{mat3, vec3, Quat, Vec3};

const ARCSEC: f64 = core::f64::consts::PI / 180.0 / 3600.0;
const DEG: f64 = core::f64::consts::PI / 180.0;

mod rng;
use rng::Rng;

const TQ: f64 = 1.0 / 32.0;
const TO: f64 = 0.25;
/// 20 s of constant body rate (2 °/s) about each axis in turn, then about diagonals: every
/// component of A is observable.
const AXES: [Vec3; 6] =
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 0.0], [0.0, -1.0, 1.0], [1.0, 0.0, -1.0]];
const SEGMENT_S: f64 = 20.0;
const RATE: f64 = 2.0 * DEG;
const STAR_NOISE: f64 = 0.33 * ARCSEC;

fn omega(t: f64) -> Vec3 {
    let i = ((t / SEGMENT_S) as usize).min(AXES.len() - 1);
    vec3::scale(AXES[i], RATE / vec3::norm(AXES[i]))
}

/// Gyro (t, increment in gyro axes) and AS samples of the pass; `outlier_every` > 0 adds a 60″
/// outlier to every such sample.
fn pass(cal: &GyroCalibration, seed: u64, outlier_every: usize) -> (Vec<f64>, Vec<Vec3>, Vec<f64>, Vec<Quat>) {
    let mut rng = Rng(seed);
    let n = (AXES.len() as f64 * SEGMENT_S / TQ).round() as usize;
    let bias = [1.0 * ARCSEC, -0.8 * ARCSEC, 0.3 * ARCSEC];
    let gyro_to_body = cal.correction_matrix();
    let body_to_gyro = mat3::inverse(&gyro_to_body).unwrap();
    let mut q = Quat::IDENTITY;
    let (mut t, mut d, mut truth) = (Vec::new(), Vec::new(), vec![q]);
    for s in 1..=n {
        // Segment boundaries fall on gyro instants: the rate is constant over each increment.
        let w = omega((s as f64 - 0.5) * TQ);
        let inc = vec3::scale(w, TQ);
        q = q.mul(&Quat::from_rotvec(inc));
        truth.push(q);
        let measured = mat3::mul_vec(&body_to_gyro, vec3::sub(inc, vec3::scale(bias, TQ)));
        t.push(s as f64 * TQ);
        d.push(vec3::add(measured, rng.vec(0.013 * ARCSEC)));
    }
    let per = (TO / TQ).round() as usize;
    let (mut ts, mut qs) = (Vec::new(), Vec::new());
    for (k, s) in (0..=n).step_by(per).enumerate() {
        let mut noise = rng.vec(STAR_NOISE);
        if outlier_every > 0 && k % outlier_every == 7 {
            noise[1] += 60.0 * ARCSEC;
        }
        ts.push(s as f64 * TQ);
        qs.push(truth[s].mul(&Quat::from_rotvec(noise)));
    }
    (t, d, ts, qs)
}

fn paper_calibration() -> GyroCalibration {
    GyroCalibration { scale_error: 1e-3, misalignment_rad: [20.0 * ARCSEC, -30.0 * ARCSEC, 15.0 * ARCSEC] }
}

/// Recovery tolerances: 960 pairs turning 0.5° each with 0.47″ of residual noise determine each
/// slope to ≈ 3e-6 (σ_e/(θ√n) with the MA(1) telescoping); first-order model terms (m·Δ ≈ 1e-7)
/// are far below. Ten times that.
const SCALE_TOL: f64 = 3e-5;
const MISALIGNMENT_TOL_ARCSEC: f64 = 6.0;

#[test]
fn uncalibrated_gyro_scale_and_misalignment_are_recovered_and_significant() {
    let truth = paper_calibration();
    for seed in [1, 2, 3] {
        let (t, d, ts, qs) = pass(&truth, seed, 0);
        let track = GyroTrack::new(&t, &d, &GyroCalibration::default()).unwrap();
        let pairs = pair_residuals(&track, &ts, &qs);
        let f = fit_rate_residuals(&pairs).unwrap();
        let dm = f.scale_error() - truth.scale_error;
        let dd = vec3::sub(f.misalignment_rad(), truth.misalignment_rad);
        println!("seed {seed}: m error {dm:.2e}, Δ error {:?}″, χ² {:.0}", vec3::scale(dd, 1.0 / ARCSEC), f.chi2);
        assert!(dm.abs() < SCALE_TOL, "seed {seed}: m {}", f.scale_error());
        assert!(vec3::norm(dd) < MISALIGNMENT_TOL_ARCSEC * ARCSEC, "seed {seed}: Δ error {dd:?}");
        assert!(f.chi2 > chi2_quantile(0.999, 9.0));
        // 2 °/s over 0.25 s with |mI + [Δ×]| ≈ 1.2e-3: about 2″ of rate-induced residual.
        assert!(f.induced_p95_rad > 1.5 * ARCSEC, "p95 {}″", f.induced_p95_rad / ARCSEC);
    }
}

#[test]
fn calibrated_gyro_is_not_flagged_on_ten_seeds() {
    let truth = paper_calibration();
    let limit = chi2_quantile(0.999, 9.0);
    for seed in 10..20 {
        let (t, d, ts, qs) = pass(&truth, seed, 0);
        let track = GyroTrack::new(&t, &d, &truth).unwrap();
        let f = fit_rate_residuals(&pair_residuals(&track, &ts, &qs)).unwrap();
        assert!(f.chi2 < limit, "seed {seed}: χ² {} ≥ {limit}", f.chi2);
        // Residual noise: two AS samples (√2 · 0.33″) and the gyro noise between them.
        for s in f.residual_sigma_rad {
            assert!((s / (2f64.sqrt() * STAR_NOISE) - 1.0).abs() < 0.1, "residual σ {}″", s / ARCSEC);
        }
    }
}

#[test]
fn outliers_are_clipped_and_do_not_move_the_fit() {
    let truth = paper_calibration();
    let (t, d, ts, qs) = pass(&truth, 5, 50);
    let track = GyroTrack::new(&t, &d, &GyroCalibration::default()).unwrap();
    let f = fit_rate_residuals(&pair_residuals(&track, &ts, &qs)).unwrap();
    // Each outlier spoils its two pairs.
    assert!(f.pairs - f.used >= 2 * (ts.len() / 50) - 2, "clipped {}", f.pairs - f.used);
    assert!((f.scale_error() - truth.scale_error).abs() < SCALE_TOL);
}

#[test]
fn a_pass_without_rotation_has_no_fit() {
    let n = 3200;
    let t: Vec<f64> = (1..=n).map(|s| s as f64 * TQ).collect();
    let d = vec![[0.0; 3]; n];
    let ts: Vec<f64> = (0..400).map(|k| k as f64 * TO).collect();
    let qs = vec![Quat::IDENTITY; ts.len()];
    let track = GyroTrack::new(&t, &d, &GyroCalibration::default()).unwrap();
    assert!(fit_rate_residuals(&pair_residuals(&track, &ts, &qs)).is_none());
}
