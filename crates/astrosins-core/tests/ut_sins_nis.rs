//! The SINS's NIS statistics (`Sins::nis_stats`): on a consistent synthetic paper-like pass (analytic
//! truth, eq. (1) gyro, AS noise as configured) the mean NIS of the used AS samples lies in its 99 %
//! band for the number of samples; with the AS noise configured six times too small it is far above.
#![allow(clippy::unwrap_used)]
mod common;

use astrosins_core::calibration::GyroCalibration;
use astrosins_core::correct::luenberger::NoiseModel;
use astrosins_core::math::{Quat, Vec3};
use astrosins_core::sins::{NisStats, Sins, SinsConfig};
use common::{measure, paper_like, Sensors, ARCSEC};

/// 99 % two-sided normal quantile (Abramowitz & Stegun 26.2.23 tables: z(0.995) = 2.5758).
const Z_995: f64 = 2.575_829_303_549;

/// The χ²(k) quantile of the standard normal quantile z by Wilson & Hilferty (1931): relative
/// error below 1e-3 for k ≥ 100 (Johnson, Kotz & Balakrishnan, *Continuous Univariate
/// Distributions* 1 (1994), §18.5, Table 18.3), far below the band widths tested here.
fn chi2_quantile(z: f64, k: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

/// The 99 % band of the mean of n independent χ²(3) values: n·mean is χ²(3n).
fn nis_band(n: u64) -> (f64, f64) {
    let k = 3.0 * n as f64;
    (chi2_quantile(-Z_995, k) / k * 3.0, chi2_quantile(Z_995, k) / k * 3.0)
}

fn config(s: &Sensors, star_noise_rad: f64) -> SinsConfig {
    SinsConfig {
        tq_s: s.tq,
        to_s: s.to,
        tp_s: s.to,
        noise: NoiseModel { arw_rad_rt_s: s.gyro_noise / s.tq.sqrt(), rrw_rad_s_rt_s: 1e-4 * ARCSEC, star_noise_rad },
        calibration: GyroCalibration { scale_error: s.scale_error, misalignment_rad: s.misalignment },
        ..SinsConfig::default()
    }
}

fn run(cfg: &SinsConfig, gyro: &[(f64, Vec3)], star: &[(f64, Quat)]) -> NisStats {
    let mut sins = Sins::new(cfg).unwrap();
    let mut k = 0;
    for &(t, d) in gyro {
        while k < star.len() && star[k].0 <= t + 1e-9 {
            sins.push_star(star[k].0, star[k].1, true);
            k += 1;
        }
        sins.push_gyro(t, d);
        while sins.pop_estimate().is_some() {}
    }
    sins.flush();
    sins.nis_stats()
}

#[test]
fn consistent_pass_has_its_nis_mean_within_the_99_percent_band_on_five_seeds() {
    let m = paper_like();
    let s = Sensors::paper();
    for seed in [3, 17, 29, 41, 53] {
        let (gyro, star) = measure(&m, &s, 240.0, seed);
        let nis = run(&config(&s, s.star_noise), &gyro, &star);
        let mean = nis.used_mean().unwrap();
        let (lo, hi) = nis_band(nis.used_count);
        println!("seed {seed}: NIS mean {mean:.3} over {} used ({lo:.3} … {hi:.3})", nis.used_count);
        // Routes only (160 s at 4 Hz, less the first sample): hundreds of samples.
        assert!(nis.used_count > 500, "used {}", nis.used_count);
        assert!((lo..=hi).contains(&mean), "seed {seed}: NIS mean {mean} outside [{lo}, {hi}]");
        assert!(nis.judged_count >= nis.used_count);
    }
}

#[test]
fn star_noise_configured_six_times_too_small_puts_the_nis_far_above_its_band() {
    let m = paper_like();
    let mut s = Sensors::paper();
    s.star_noise = 2.0 * ARCSEC;
    let configured = 0.33 * ARCSEC;
    for seed in [5, 23] {
        let (gyro, star) = measure(&m, &s, 240.0, seed);
        let nis = run(&config(&s, configured), &gyro, &star);
        let used = nis.used_mean().unwrap();
        let judged = nis.judged_mean().unwrap();
        let (_, hi) = nis_band(nis.used_count);
        let (_, hi_judged) = nis_band(nis.judged_count);
        println!("seed {seed}: used {used:.2} over {}, judged {judged:.2} over {}", nis.used_count, nis.judged_count);
        // The χ²(3) gate (16.27) truncates the used samples' NIS: they stay above their band, and
        // the judged samples (the ones the gate refused included) are far above theirs.
        assert!(used > hi, "seed {seed}: used NIS mean {used} not above {hi}");
        assert!(judged > 2.0 * hi_judged, "seed {seed}: judged NIS mean {judged} not far above {hi_judged}");
        // The gate cuts the used samples' tail; the judged ones include the rejected samples.
        assert!(judged > used && nis.judged_count > nis.used_count);
    }
}
