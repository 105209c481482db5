#![allow(clippy::panic, clippy::unwrap_used, clippy::needless_range_loop)]
//! Unit tests of the calibration's noise model and noise-weighted fit against independent truth:
//! Rodrigues' formula written out, the empirical covariance of the rate noise over long synthetic
//! passes (the generator's own noise, not the model's), and the bias-knot layout.
use astrosins_calib::alignment::synthetic::{self, AngleProfile, Motion, SensorSpec};
use astrosins_calib::alignment::{self, AlignmentConfig, RateNoise};
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::{mat3, Quat, RAD_PER_ARCSEC, RAD_PER_DEG};

/// Rodrigues' formula against hand values: a few ulps of the trigonometric functions.
const DCM_TOL: f64 = 1e-15;
/// Empirical vs model rate-noise covariance over 2 × 2400 samples × 3 axes: the standard error of a
/// lag covariance is ≈ 2.5 % of the variance (√(2/N_eff), N_eff ≈ N/2 for this correlation); the
/// model is exact for linear noise, so 10 % of the variance is four standard errors.
const COV_TOL_OF_VARIANCE: f64 = 0.10;

fn still() -> Motion {
    let zero = AngleProfile { base_rad_s: 0.0, wobble_rad_s: 0.0, period_s: 1.0, phase_rad: 0.0, bumps: vec![] };
    Motion { q0: Quat::from_rotvec([0.3, -0.2, 0.5]), angles: [zero.clone(), zero.clone(), zero] }
}

#[test]
fn s_delta_is_the_transposed_rotation_of_the_misalignment() {
    // About z by θ: C = [[c, −s, 0], [s, c, 0], [0, 0, 1]] (v_I = C v_B), S^Δ = Cᵀ.
    let th: f64 = 0.3;
    let s = synthetic::s_delta_rodrigues([0.0, 0.0, th]);
    let expected = [[th.cos(), th.sin(), 0.0], [-th.sin(), th.cos(), 0.0], [0.0, 0.0, 1.0]];
    for i in 0..3 {
        for j in 0..3 {
            assert!((s[i][j] - expected[i][j]).abs() < DCM_TOL, "({i}, {j}): {} vs {}", s[i][j], expected[i][j]);
        }
    }
    // Small angles: S^Δ ≈ I − [Δ×] (paper eq. 1): S01 = Δz, S12 = Δx, S20 = Δy.
    let d = [2e-4, -3e-4, 1.5e-4];
    let s = synthetic::s_delta_rodrigues(d);
    assert!((s[0][1] - d[2]).abs() < 1e-7 && (s[1][2] - d[0]).abs() < 1e-7 && (s[2][0] - d[1]).abs() < 1e-7);
    // The core's matrix, which the estimators and the simulator use, is the same one.
    let core = GyroCalibration { scale_error: 0.0, misalignment_rad: [0.1, -0.25, 0.4] }.s_delta();
    let mine = synthetic::s_delta_rodrigues([0.1, -0.25, 0.4]);
    for i in 0..3 {
        for j in 0..3 {
            assert!((core[i][j] - mine[i][j]).abs() < 1e-14, "core S^Δ ({i}, {j}) {} vs {}", core[i][j], mine[i][j]);
        }
    }
}

/// Empirical lag covariances (lag 0 ..= 2h + 2, averaged over the axes) of the rate residual
/// ω̂^g − ω̂^a at rest with an identity calibration: pure noise.
fn empirical(spec: &SensorSpec, seeds: &[u64], cfg: &AlignmentConfig) -> (Vec<f64>, f64, alignment::RateSeries) {
    let lags = 2 * cfg.sg_half_window + 3;
    let mut acc = vec![0.0; lags];
    let mut cross = 0.0;
    let mut count = vec![0usize; lags];
    let mut last = None;
    for &seed in seeds {
        let tel = synthetic::generate(&still(), &SensorSpec { seed, ..*spec });
        let r = alignment::extract_rates(&tel.gyro_t, &tel.gyro_dtheta_rad, &tel.star_t, &tel.star_q, None, cfg)
            .expect("valid");
        let e: Vec<[f64; 3]> =
            r.omega_g.iter().zip(&r.omega_a).map(|(g, a)| [g[0] - a[0], g[1] - a[1], g[2] - a[2]]).collect();
        for (lag, (a, c)) in acc.iter_mut().zip(count.iter_mut()).enumerate() {
            for i in 0..e.len() - lag {
                for ax in 0..3 {
                    *a += e[i][ax] * e[i + lag][ax];
                }
                *c += 3;
            }
        }
        cross += e.iter().map(|x| x[0] * x[1]).sum::<f64>() / e.len() as f64;
        last = Some(r);
    }
    let cov: Vec<f64> = acc.iter().zip(&count).map(|(a, c)| a / *c as f64).collect();
    (cov, cross / seeds.len() as f64, last.expect("seeds"))
}

fn check_model(spec: &SensorSpec, noise: &RateNoise, what: &str) {
    let cfg = AlignmentConfig::default();
    let (emp, cross, rates) = empirical(spec, &[1, 2], &cfg);
    let sg = cfg.validate().expect("valid");
    let band = alignment::residual_covariance(&rates, &sg, noise, 1.0, &mat3::IDENTITY);
    let mid = rates.t.len() / 2;
    let var = band.get(3 * mid, 3 * mid);
    for (lag, e) in emp.iter().enumerate() {
        let model = band.get(3 * mid, 3 * (mid + lag));
        eprintln!("{what}: lag {lag}: empirical {e:.4e}, model {model:.4e}");
        assert!((e - model).abs() < COV_TOL_OF_VARIANCE * var, "{what}: lag {lag}: empirical {e:e} vs model {model:e}");
    }
    // No correlation between axes for isotropic noise; nothing beyond 2h periods.
    assert!(cross.abs() < COV_TOL_OF_VARIANCE * var, "{what}: x–y covariance {cross:e}");
    assert_eq!(band.get(3 * mid, 3 * (mid + 2 * cfg.sg_half_window + 1)), 0.0);
    assert!(band.get(3 * mid, 3 * mid + 1).abs() < 1e-12 * var);
}

#[test]
fn the_rate_noise_model_matches_the_empirical_covariance() {
    // AS noise only (0.33″), then gyro noise only (0.05″ per increment, four times the paper's so
    // that it dominates): each term of the model against 1200 s of generated noise.
    let base = SensorSpec {
        duration_s: 600.0,
        calibration: GyroCalibration::IDENTITY,
        bias_rad_s: [0.0; 3],
        ..SensorSpec::paper(0)
    };
    let star_only = SensorSpec { gyro_noise_rad: 0.0, ..base };
    check_model(&star_only, &star_only.rate_noise(), "AS noise");
    let gyro_only = SensorSpec { star_noise_rad: 0.0, gyro_noise_rad: 0.05 * RAD_PER_ARCSEC, ..base };
    check_model(&gyro_only, &gyro_only.rate_noise(), "gyro noise");
}

/// The variance of the pass-sum of the residual's x and z components over `seeds` passes of a
/// constant rotation about body z (AS noise only), against the model's sums of the same entries.
#[test]
fn the_as_noise_turns_the_rate_vector_at_low_frequency() {
    // Constant 4 °/s about z over 400 s: the differentiated AS noise telescopes in a sum over the
    // pass (its variance stays at the boundary terms), while the rate turned by the smoothed attitude
    // noise, ω × Σ c_j n, adds |ω|² σ² per sample across ω only (x, y): the model's x sum is ≈ 1.8×
    // its z sum; along ω (z) nothing. Over 60 passes a sample variance is within ±18 % (1σ) of its
    // expectation, and the second-order terms left out add ≈ 10 % at this rate (measured: +4 % at
    // 3 °/s, +20 % at 6 °/s over 400 passes), so 50 % is ≈ 2.5σ; without the term the x sum would
    // be off by ≈ 80 %.
    const REL_TOL: f64 = 0.5;
    const PASSES: u64 = 60;
    let d = RAD_PER_DEG;
    let spin = AngleProfile { base_rad_s: 4.0 * d, wobble_rad_s: 0.0, period_s: 1.0, phase_rad: 0.0, bumps: vec![] };
    let zero = AngleProfile { base_rad_s: 0.0, wobble_rad_s: 0.0, period_s: 1.0, phase_rad: 0.0, bumps: vec![] };
    let motion = Motion { q0: Quat::IDENTITY, angles: [spin, zero.clone(), zero] };
    let spec = SensorSpec {
        duration_s: 400.0,
        calibration: GyroCalibration::IDENTITY,
        bias_rad_s: [0.0; 3],
        gyro_noise_rad: 0.0,
        ..SensorSpec::paper(0)
    };
    let cfg = AlignmentConfig::default();
    let sg = cfg.validate().expect("valid");
    let (mut sx, mut sz) = (vec![], vec![]);
    let mut model = None;
    for seed in 0..PASSES {
        let tel = synthetic::generate(&motion, &SensorSpec { seed, ..spec });
        let r = alignment::extract_rates(&tel.gyro_t, &tel.gyro_dtheta_rad, &tel.star_t, &tel.star_q, None, &cfg)
            .expect("valid");
        let sum =
            r.omega_g.iter().zip(&r.omega_a).fold([0.0; 2], |acc, (g, a)| [acc[0] + g[0] - a[0], acc[1] + g[2] - a[2]]);
        sx.push(sum[0]);
        sz.push(sum[1]);
        if model.is_none() {
            let band = alignment::residual_covariance(&r, &sg, &spec.rate_noise(), 1.0, &mat3::IDENTITY);
            let n = r.t.len();
            let total = |ax: usize| -> f64 {
                (0..n).flat_map(|i| (0..n).map(move |l| (i, l))).map(|(i, l)| band.get(3 * i + ax, 3 * l + ax)).sum()
            };
            model = Some((total(0), total(2)));
        }
    }
    let var = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64;
    let (mx, mz) = model.expect("passes");
    let (ex, ez) = (var(&sx), var(&sz));
    eprintln!("sum variance x: empirical {ex:e}, model {mx:e}; z: empirical {ez:e}, model {mz:e}");
    assert!((ex / mx - 1.0).abs() < REL_TOL, "across ω: empirical {ex:e} vs model {mx:e}");
    assert!((ez / mz - 1.0).abs() < REL_TOL, "along ω: empirical {ez:e} vs model {mz:e}");
    assert!(mx > 1.5 * mz, "the turned-rate term is missing: {mx:e} vs {mz:e}");
}

/// The reported variance with an understated noise model, as a fraction of the true model's: at least
/// this (the bare ÷ 4 model would report far less where the AS noise dominates).
const NOT_OPTIMISTIC: f64 = 0.75;

#[test]
fn the_noise_weighted_fit_reports_its_model_check_and_bounds() {
    // The paper's sensors with their true noise model: the whitened residuals are white with unit
    // variance, χ²/dof within 4 standard errors √(2/dof) of 1 (a wrong noise level by 10 % fails).
    let spec = SensorSpec::paper(4);
    let tel = synthetic::generate(&Motion::paper_like(4), &spec);
    let rep = alignment::calibrate(
        &tel.gyro_t,
        &tel.gyro_dtheta_rad,
        &tel.star_t,
        &tel.star_q,
        None,
        &AlignmentConfig::default(),
        Some(&spec.rate_noise()),
    )
    .expect("valid");
    let r = rep.rigid.expect("observable");
    let dof = 3.0 * r.samples as f64;
    let chi2 = r.noise_chi2_per_dof.expect("model");
    assert!((chi2 - 1.0).abs() < 4.0 * (2.0 / dof).sqrt(), "χ²/dof {chi2} over {dof} residuals");
    // Its covariance is the bound of its own bias model (× χ²/dof when above 1, the Birge ratio); a
    // constant bias (fewer unknowns) bounds lower.
    let crb = r.crb.expect("bound");
    let birge = chi2.max(1.0);
    for i in 0..4 {
        let rel = (birge * crb.bias_random_walk[i][i] - r.covariance_m_delta[i][i]).abs() / r.covariance_m_delta[i][i];
        assert!(
            rel < 1e-6,
            "parameter {i}: bound {} vs covariance {}",
            crb.bias_random_walk[i][i],
            r.covariance_m_delta[i][i]
        );
        assert!(crb.constant_bias[i][i] <= crb.bias_random_walk[i][i] * (1.0 + 1e-9));
    }
    assert_eq!(r.bias_knots_t_s.len(), 1, "a constant bias given: one knot");
    // A 10 % wrong AS noise level shows in the check: 1.1² − 1 ≫ its standard error.
    let wrong = RateNoise { star_cov_rad2: mat3::scale(&spec.rate_noise().star_cov_rad2, 1.21), ..spec.rate_noise() };
    let rep = alignment::calibrate(
        &tel.gyro_t,
        &tel.gyro_dtheta_rad,
        &tel.star_t,
        &tel.star_q,
        None,
        &AlignmentConfig::default(),
        Some(&wrong),
    )
    .expect("valid");
    let chi2w = rep.rigid.expect("observable").noise_chi2_per_dof.expect("model");
    assert!((chi2w - 1.0).abs() > 4.0 * (2.0 / dof).sqrt(), "χ²/dof {chi2w} with a wrong model");
    // A model that understates the AS noise (variance ÷ 4): the local inflation (the normalised
    // squared residuals exceed 2 everywhere) and the Birge ratio keep the reported covariance from
    // being optimistic (on this pass it comes out ≈ 3× the true model's variance: conservative, as
    // the inflation scales the gyro part too), and it stays the model's bound × max(χ²/dof, 1).
    let low = RateNoise { star_cov_rad2: mat3::scale(&spec.rate_noise().star_cov_rad2, 0.25), ..spec.rate_noise() };
    let rep = alignment::calibrate(
        &tel.gyro_t,
        &tel.gyro_dtheta_rad,
        &tel.star_t,
        &tel.star_q,
        None,
        &AlignmentConfig::default(),
        Some(&low),
    )
    .expect("valid");
    let rl = rep.rigid.expect("observable");
    assert!(rl.noise_inflated_samples > rl.samples / 2, "{} of {} inflated", rl.noise_inflated_samples, rl.samples);
    let chi2l = rl.noise_chi2_per_dof.expect("model");
    let crbl = rl.crb.expect("bound");
    for i in 0..4 {
        let ratio = rl.covariance_m_delta[i][i] / r.covariance_m_delta[i][i];
        assert!(ratio > NOT_OPTIMISTIC, "parameter {i}: variance with the ÷ 4 model / true model {ratio}");
        let own = rl.covariance_m_delta[i][i] / crbl.bias_random_walk[i][i];
        assert!((own / chi2l.max(1.0) - 1.0).abs() < 1e-6, "parameter {i}: covariance / bound {own}, χ²/dof {chi2l}");
    }
}

#[test]
fn bias_knots_cover_the_span_and_merge_sparse_intervals() {
    let t: Vec<f64> = (0..=1200).map(|i| f64::from(i) * 0.25).filter(|t| *t <= 100.0 || *t >= 176.0).collect();
    // 300 s at 60 s: 0, 60, 120, 180, 240, 300; [120, 180] holds 176–180 s (17 samples): merged.
    assert_eq!(alignment::bias_knots(&t, 60.0), vec![0.0, 60.0, 120.0, 240.0, 300.0]);
    assert_eq!(alignment::bias_knots(&t, 0.0), vec![0.0]);
    assert_eq!(alignment::bias_knots(&t, 400.0), vec![0.0]);
    assert_eq!(alignment::bias_knots(&[], 60.0).len(), 1);
}

#[test]
fn bad_noise_models_are_refused() {
    let ok = SensorSpec::paper(0).rate_noise();
    for bad in [
        RateNoise { gyro_arw2_rad2_s: -1.0, ..ok },
        RateNoise { star_rate_gain_s_per_rad: f64::NAN, ..ok },
        RateNoise { star_cov_rad2: [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], ..ok },
        RateNoise { star_cov_rad2: [[0.0; 3]; 3], gyro_arw2_rad2_s: 0.0, ..ok },
    ] {
        assert!(bad.validate().is_err(), "{bad:?}");
    }
    assert!(ok.validate().is_ok());
}
