#![allow(clippy::panic, clippy::unwrap_used)]
//! Unit tests of the offline alignment against independent truth: classic Savitzky–Golay tables,
//! analytic motions (exact attitude and rate, increments by Gauss–Legendre quadrature), exact
//! noise-free recovery, time alignment of the two rate series, observability and input checks.
use astrosins_calib::alignment::synthetic::{self, Motion, SensorSpec};
use astrosins_calib::alignment::{self, AlignmentConfig, CalibError, SavGol, Unobservable};
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::{vec3, Quat, Vec3, ARCSEC_PER_RAD, RAD_PER_ARCSEC};

/// Savitzky–Golay coefficients are rationals computed by one small solve: a few ulps.
const SG_TOL: f64 = 1e-13;
/// Coning-corrected propagation over 240 s of the paper-like motion with exact increments:
/// DESIGN.md §7 measured ≈3e-4″; 0.01″ is its bug threshold.
const PROPAGATION_TOL_ARCSEC: f64 = 0.01;
/// Between gyro nodes the rotation vector is interpolated linearly (constant rate within a step):
/// error ½ f(1 − f) |ω̇| Tq² ≈ 0.01″ at the paper-like motion's |ω̇| ≈ 4e-4 rad/s² on routes; the
/// AS instants normally fall on nodes, so 0.05″ only checks that the interpolation is right.
const INTERPOLATION_TOL_ARCSEC: f64 = 0.05;
/// Noise-free AS and IB rates through the same filter differ only by the nonlinearity of the MRP
/// in a window (second order in m·θ): 1e-9 rad/s against rates of 0.1 rad/s.
const SAME_FILTER_TOL_RAD_S: f64 = 1e-9;
/// Time alignment: a lag of the IB series against the AS series must be below 1e-3 Tq
/// (a small fraction of Tq; a time-tag slip would be Tq/2 or more).
const LAG_TOL_FRACTION_OF_TQ: f64 = 1e-3;
/// Noise-free recovery: DESIGN §7 says a right method leaves no systematic part; observed
/// ≈5e-11 in m and ≈1e-4″ in Δ here. Bounds at 1e-9 and 0.005″ (1/200 of the 1″ goal).
const NOISE_FREE_M_TOL: f64 = 1e-9;
const NOISE_FREE_DELTA_TOL_ARCSEC: f64 = 0.005;
/// Noise-free bias recovery [″/s]: 1e-5″/s, 1e-5 of the bias.
const NOISE_FREE_BIAS_TOL_ARCSEC_S: f64 = 1e-5;

/// The calibration with the default settings and the paper sensors' noise model (the noise-free
/// passes keep it: the weights do not matter there, the estimate must be exact).
fn calibrate(tel: &synthetic::Telemetry, cfg: &AlignmentConfig) -> alignment::CalibrationReport {
    calibrate_q(tel, &tel.star_q, cfg)
}

fn calibrate_q(tel: &synthetic::Telemetry, q: &[Quat], cfg: &AlignmentConfig) -> alignment::CalibrationReport {
    let noise = SensorSpec::paper(0).rate_noise();
    alignment::calibrate(&tel.gyro_t, &tel.gyro_dtheta_rad, &tel.star_t, q, None, cfg, Some(&noise))
        .expect("valid input")
}

fn paper_like(seed: u64, noise_free: bool) -> (synthetic::Telemetry, SensorSpec) {
    let spec = if noise_free { SensorSpec::paper(seed).noise_free() } else { SensorSpec::paper(seed) };
    (synthetic::generate(&Motion::paper_like(seed), &spec), spec)
}

#[test]
fn savgol_matches_classic_tables() {
    // Savitzky & Golay (1964), 5-point quadratic: smoothing (−3, 12, 17, 12, −3)/35,
    // first derivative (−2, −1, 0, 1, 2)/10.
    let sg = SavGol::new(2, 2).expect("valid");
    for (c, e) in sg.smooth().iter().zip([-3.0, 12.0, 17.0, 12.0, -3.0]) {
        assert!((c - e / 35.0).abs() < SG_TOL);
    }
    for (c, e) in sg.deriv().iter().zip([-2.0, -1.0, 0.0, 1.0, 2.0]) {
        assert!((c - e / 10.0).abs() < SG_TOL);
    }
    // 7-point cubic/quartic derivative (22, −67, −58, 0, 58, 67, −22)/252.
    let sg = SavGol::new(3, 3).expect("valid");
    for (c, e) in sg.deriv().iter().zip([22.0, -67.0, -58.0, 0.0, 58.0, 67.0, -22.0]) {
        assert!((c - e / 252.0).abs() < SG_TOL);
    }
    // Exact on polynomials of the filter's degree (here degree 5, window 13).
    let sg = SavGol::new(6, 5).expect("valid");
    let poly = |x: f64| 0.3 - 1.2 * x + 0.5 * x * x - 0.07 * x.powi(3) + 0.01 * x.powi(4) - 0.002 * x.powi(5);
    let ys: Vec<f64> = (-6..=6).map(|j| poly(f64::from(j))).collect();
    let s: f64 = sg.smooth().iter().zip(&ys).map(|(c, y)| c * y).sum();
    let d: f64 = sg.deriv().iter().zip(&ys).map(|(c, y)| c * y).sum();
    assert!((s - 0.3).abs() < 1e-12 && (d + 1.2).abs() < 1e-12, "{s} {d}");
    assert!(SavGol::new(2, 5).is_err() && SavGol::new(3, 0).is_err());
}

#[test]
fn coning_corrected_propagation_follows_the_truth() {
    // m = Δ = b = 0, no noise: Λ^g(t) must equal Λ̃(t0) ∘ Λ(t) (the gyro frame starts at identity).
    let motion = Motion::paper_like(0);
    let spec = SensorSpec {
        calibration: GyroCalibration::IDENTITY,
        bias_rad_s: [0.0; 3],
        ..SensorSpec::paper(0).noise_free()
    };
    let tel = synthetic::generate(&motion, &spec);
    let q = alignment::gyro_attitude_at(&tel.gyro_t, &tel.gyro_dtheta_rad, &tel.star_t).expect("valid");
    let q0 = motion.attitude(0.0);
    let mut worst = 0.0_f64;
    for (t, qg) in tel.star_t.iter().zip(&q) {
        let truth = q0.conj_mul(&motion.attitude(*t));
        let qg = qg.expect("covered");
        worst = worst.max(vec3::norm(truth.conj_mul(&qg).to_rotvec()) * ARCSEC_PER_RAD);
    }
    assert!(worst < PROPAGATION_TOL_ARCSEC, "propagation error {worst}″");
    // Between nodes: interpolated within the same bound.
    let mid: Vec<f64> = tel.star_t.iter().take(50).map(|t| t + 0.3 * spec.tq_s).collect();
    let qm = alignment::gyro_attitude_at(&tel.gyro_t, &tel.gyro_dtheta_rad, &mid).expect("valid");
    for (t, qg) in mid.iter().zip(&qm) {
        let truth = q0.conj_mul(&motion.attitude(*t));
        let e = vec3::norm(truth.conj_mul(&qg.expect("covered")).to_rotvec()) * ARCSEC_PER_RAD;
        assert!(e < INTERPOLATION_TOL_ARCSEC, "interpolated error {e}″ at {t}");
    }
    // Outside the covered span: None.
    let out = alignment::gyro_attitude_at(&tel.gyro_t, &tel.gyro_dtheta_rad, &[-1.0, 1e6]).expect("valid");
    assert!(out.iter().all(Option::is_none));
}

/// Least-squares lag τ of `resid ≈ −τ·v̇` over the samples, with v̇ the rate derivative.
fn fitted_lag(resid: &[Vec3], vdot: &[Vec3]) -> f64 {
    let num: f64 = resid.iter().zip(vdot).map(|(r, d)| vec3::dot(*r, *d)).sum();
    let den: f64 = vdot.iter().map(|d| vec3::dot(*d, *d)).sum();
    -num / den
}

#[test]
fn as_and_ib_rates_share_one_filter_and_are_time_aligned() {
    let cfg = AlignmentConfig::default();
    let motion = Motion::paper_like(1);
    let cal = GyroCalibration { scale_error: 2e-3, misalignment_rad: vec3::scale([40.0, 10.0, -25.0], RAD_PER_ARCSEC) };
    let spec = SensorSpec { calibration: cal, bias_rad_s: [0.0; 3], ..SensorSpec::paper(1).noise_free() };
    let tel = synthetic::generate(&motion, &spec);
    let rates =
        alignment::extract_rates(&tel.gyro_t, &tel.gyro_dtheta_rad, &tel.star_t, &tel.star_q, None, &cfg).expect("ok");
    assert_eq!(rates.t.len(), tel.star_t.len() - 2 * cfg.sg_half_window);
    // S^Δ written out in the test's generator, not the core's (a transposed core matrix fails).
    let s = synthetic::s_delta_rodrigues(cal.misalignment_rad);
    let k = 1.0 - cal.scale_error;
    let mut resid = vec![];
    let mut vdot = vec![];
    let h = 1e-3;
    for ((t, a), g) in rates.t.iter().zip(&rates.omega_a).zip(&rates.omega_g) {
        let pred = vec3::scale(astrosins_core::math::mat3::mul_vec(&s, *a), k);
        let r = vec3::sub(*g, pred);
        assert!(vec3::norm(r) < SAME_FILTER_TOL_RAD_S, "t = {t}: |ω^g − M ω^a| = {:e}", vec3::norm(r));
        resid.push(r);
        let d = vec3::scale(vec3::sub(motion.rate(t + h), motion.rate(t - h)), 0.5 / h);
        vdot.push(vec3::scale(astrosins_core::math::mat3::mul_vec(&s, d), k));
    }
    let lag = fitted_lag(&resid, &vdot);
    assert!(lag.abs() < LAG_TOL_FRACTION_OF_TQ * spec.tq_s, "IB lag {lag:e} s");

    // The AS series itself is centred on its time tags: its error against the true rate has no
    // component along ω̇ (a lag) beyond the same bound.
    let ra: Vec<Vec3> = rates.t.iter().zip(&rates.omega_a).map(|(t, a)| vec3::sub(*a, motion.rate(*t))).collect();
    let vd: Vec<Vec3> =
        rates.t.iter().map(|t| vec3::scale(vec3::sub(motion.rate(t + h), motion.rate(t - h)), 0.5 / h)).collect();
    let lag_a = fitted_lag(&ra, &vd);
    assert!(lag_a.abs() < LAG_TOL_FRACTION_OF_TQ * spec.tq_s, "AS lag {lag_a:e} s");

    // Negative control: tag every increment Tq/2 late; the fit must see that lag.
    let late: Vec<f64> = tel.gyro_t.iter().map(|t| t + 0.5 * spec.tq_s).collect();
    let r2 = alignment::extract_rates(&late, &tel.gyro_dtheta_rad, &tel.star_t, &tel.star_q, None, &cfg).expect("ok");
    let resid2: Vec<Vec3> = r2
        .omega_a
        .iter()
        .zip(&r2.omega_g)
        .map(|(a, g)| vec3::sub(*g, vec3::scale(astrosins_core::math::mat3::mul_vec(&s, *a), k)))
        .collect();
    let vdot2: Vec<Vec3> =
        r2.t.iter()
            .map(|t| {
                let d = vec3::scale(vec3::sub(motion.rate(t + h), motion.rate(t - h)), 0.5 / h);
                vec3::scale(astrosins_core::math::mat3::mul_vec(&s, d), k)
            })
            .collect();
    let lag2 = fitted_lag(&resid2, &vdot2);
    assert!((lag2 - 0.5 * spec.tq_s).abs() < 0.05 * spec.tq_s, "late tags: fitted lag {lag2} s");
}

#[test]
fn noise_free_data_give_the_true_calibration() {
    let cfg = AlignmentConfig::default();
    for seed in [0, 3] {
        let (tel, spec) = paper_like(seed, true);
        let rep = calibrate(&tel, &cfg);
        let p = rep.paper.as_ref().expect("observable");
        let j = rep.joint.as_ref().expect("observable");
        let r = rep.rigid.as_ref().expect("observable");
        assert_eq!(r.sigma_source, alignment::SigmaSource::NoiseModel);
        for (name, cal, bias) in [
            ("paper", p.calibration, p.bias_rad_s),
            ("joint", j.calibration, j.bias_rad_s),
            ("rigid (noise-weighted)", r.calibration, r.bias_rad_s),
        ] {
            let dm = (cal.scale_error - spec.calibration.scale_error).abs();
            let dd = vec3::norm(vec3::sub(cal.misalignment_rad, spec.calibration.misalignment_rad)) * ARCSEC_PER_RAD;
            let db = vec3::norm(vec3::sub(bias, spec.bias_rad_s)) * ARCSEC_PER_RAD;
            assert!(dm < NOISE_FREE_M_TOL, "{name} seed {seed}: |Δm| = {dm:e}");
            assert!(dd < NOISE_FREE_DELTA_TOL_ARCSEC, "{name} seed {seed}: |ΔΔ| = {dd}″");
            assert!(db < NOISE_FREE_BIAS_TOL_ARCSEC_S, "{name} seed {seed}: |Δb| = {db}″/s");
        }
        // The quaternion is the one of Δ (S^Δ = C(Λ^Δ)ᵀ).
        let q = Quat::from_rotvec(spec.calibration.misalignment_rad);
        assert!(
            vec3::norm(q.conj_mul(&p.misalignment_quaternion).to_rotvec()) * ARCSEC_PER_RAD
                < NOISE_FREE_DELTA_TOL_ARCSEC
        );
        assert!(j.nonorthogonal_max < 1e-8, "non-orthogonal residual {}", j.nonorthogonal_max);
    }
}

#[test]
fn the_bias_is_not_contaminated_by_scale_and_misalignment() {
    // Without the alternation the bias from slow samples would absorb (m I + [Δ×]) ω on the routes:
    // with m = 5e-3 and ≈0.3 °/s that is ≈5″/s. The estimate must stay at the noise-free level.
    let cfg = AlignmentConfig::default();
    let cal =
        GyroCalibration { scale_error: 5e-3, misalignment_rad: vec3::scale([-120.0, 60.0, 90.0], RAD_PER_ARCSEC) };
    let spec = SensorSpec {
        calibration: cal,
        bias_rad_s: vec3::scale([3.0, 2.0, -1.5], RAD_PER_ARCSEC),
        ..SensorSpec::paper(7).noise_free()
    };
    let tel = synthetic::generate(&Motion::paper_like(2), &spec);
    let rep = calibrate(&tel, &cfg);
    let p = rep.paper.expect("observable");
    assert!(p.iterations > 1 && p.bias_estimated);
    let db = vec3::norm(vec3::sub(p.bias_rad_s, spec.bias_rad_s)) * ARCSEC_PER_RAD;
    assert!(db < NOISE_FREE_BIAS_TOL_ARCSEC_S * 10.0, "bias error {db}″/s");
    assert!((p.calibration.scale_error - cal.scale_error).abs() < NOISE_FREE_M_TOL * 10.0);
    // One iteration only (no alternation) is visibly contaminated: the test can fail.
    let one = AlignmentConfig { iterations: 1, ..cfg };
    let p1 = alignment::paper_estimate(&rep.rates, &one).expect("observable");
    let db1 = vec3::norm(vec3::sub(p1.bias_rad_s, spec.bias_rad_s)) * ARCSEC_PER_RAD;
    assert!(db1 > 100.0 * db.max(1e-9), "one pass {db1}″/s vs alternated {db}″/s");
}

#[test]
fn single_axis_rotation_leaves_the_misalignment_about_it_unobservable() {
    let cfg = AlignmentConfig::default();
    for axis in 0..3 {
        let motion = Motion::single_axis(axis, 4.0);
        let spec = SensorSpec::paper(11 + axis as u64);
        let tel = synthetic::generate(&motion, &spec);
        let rep = calibrate(&tel, &cfg);
        let Err(CalibError::Unobservable { params, .. }) = &rep.paper else {
            panic!("axis {axis}: paper estimator returned numbers: {:?}", rep.paper)
        };
        match params.as_slice() {
            [Unobservable::MisalignmentAbout(e)] => {
                assert!(e[axis].abs() > 0.999, "axis {axis}: reported axis {e:?}");
            }
            other => panic!("axis {axis}: {other:?}"),
        }
        for est in [rep.joint.as_ref().err(), rep.rigid.as_ref().err()] {
            assert!(matches!(est, Some(CalibError::Unobservable { params, .. })
                if params.iter().any(|p| matches!(p, Unobservable::MisalignmentAbout(e) if e[axis].abs() > 0.999))));
        }
    }
}

#[test]
fn too_little_rotation_is_unobservable() {
    let cfg = AlignmentConfig::default();
    // The first route only (t < 58 s, |ω| ≤ 0.5 °/s): no fast sample for the paper estimator.
    let (tel, _) = paper_like(0, false);
    let ng = tel.gyro_t.iter().filter(|t| **t < 58.0).count();
    let ns = tel.star_t.iter().filter(|t| **t < 58.0).count();
    let rep = alignment::calibrate(
        &tel.gyro_t[..ng],
        &tel.gyro_dtheta_rad[..ng],
        &tel.star_t[..ns],
        &tel.star_q[..ns],
        None,
        &cfg,
        Some(&SensorSpec::paper(0).rate_noise()),
    )
    .expect("valid input");
    assert!(rep.observability.fast_samples == 0);
    assert!(matches!(&rep.paper, Err(CalibError::Unobservable { params, .. })
        if params.contains(&Unobservable::ScaleError) && params.contains(&Unobservable::Misalignment)));
    // At rest nothing is observable for either estimator.
    let still = SensorSpec { ..SensorSpec::paper(5) };
    let zero =
        synthetic::AngleProfile { base_rad_s: 0.0, wobble_rad_s: 0.0, period_s: 1.0, phase_rad: 0.0, bumps: vec![] };
    let motion = Motion { q0: Quat::IDENTITY, angles: [zero.clone(), zero.clone(), zero] };
    let tel = synthetic::generate(&motion, &still);
    let rep = calibrate(&tel, &cfg);
    for r in [rep.paper.as_ref().err(), rep.joint.as_ref().err(), rep.rigid.as_ref().err()] {
        assert!(
            matches!(r, Some(CalibError::Unobservable { params, .. }) if params.contains(&Unobservable::ScaleError))
        );
    }
}

#[test]
fn invalid_samples_and_gaps_are_skipped_and_bad_input_is_rejected() {
    let cfg = AlignmentConfig::default();
    let (tel, _) = paper_like(4, false);
    let mut valid = vec![true; tel.star_t.len()];
    valid[100] = false;
    let r = alignment::extract_rates(&tel.gyro_t, &tel.gyro_dtheta_rad, &tel.star_t, &tel.star_q, Some(&valid), &cfg)
        .expect("ok");
    let h = cfg.sg_half_window;
    // Every window containing sample 100 is dropped.
    assert_eq!(r.t.len(), tel.star_t.len() - 2 * h - (2 * h + 1));
    assert!(r.t.iter().all(|t| (t - tel.star_t[100]).abs() > h as f64 * r.to_s - 1e-9));
    // Non-increasing star time, NaN increment, mismatched lengths: errors naming the stream.
    let mut t2 = tel.star_t.clone();
    t2[10] = t2[9];
    let e = alignment::extract_rates(&tel.gyro_t, &tel.gyro_dtheta_rad, &t2, &tel.star_q, None, &cfg).unwrap_err();
    assert!(matches!(&e, CalibError::Input(s) if s.contains("star") && s.contains("row 10")), "{e}");
    let mut d2 = tel.gyro_dtheta_rad.clone();
    d2[5][1] = f64::NAN;
    let e = alignment::extract_rates(&tel.gyro_t, &d2, &tel.star_t, &tel.star_q, None, &cfg).unwrap_err();
    assert!(matches!(&e, CalibError::Input(s) if s.contains("gyro") && s.contains("row 5")), "{e}");
    let e = alignment::extract_rates(&tel.gyro_t[..10], &tel.gyro_dtheta_rad, &tel.star_t, &tel.star_q, None, &cfg)
        .unwrap_err();
    assert!(matches!(e, CalibError::Input(_)));
    let bad = AlignmentConfig { sg_order: 0, ..cfg };
    assert!(matches!(bad.validate(), Err(CalibError::Config(_))));
}

#[test]
fn as_outliers_are_screened() {
    // Three 30″ AS outliers (the agile scenario's size) in noisy paper-like data: the screened
    // estimate stays within 0.2″ and 0.5 ppm of the clean one, and the outliers' windows are dropped.
    let cfg = AlignmentConfig::default();
    let (tel, _) = paper_like(6, false);
    let clean = calibrate(&tel, &cfg);
    assert!(clean.rejected_t.is_empty(), "clean data lost {} samples", clean.rejected_t.len());
    let mut q = tel.star_q.clone();
    for (k, axis) in [(300usize, [1.0, 0.0, 0.0]), (520, [0.0, 0.6, 0.8]), (700, [0.0, 0.0, -1.0])] {
        q[k] = q[k].mul(&Quat::from_rotvec(vec3::scale(axis, 30.0 * RAD_PER_ARCSEC)));
    }
    let dirty = calibrate_q(&tel, &q, &cfg);
    assert!(dirty.rejected_t.len() >= 3, "rejected {:?}", dirty.rejected_t);
    for t in [tel.star_t[300], tel.star_t[520], tel.star_t[700]] {
        assert!(dirty.rejected_t.iter().any(|r| (r - t).abs() < 2.0), "outlier at {t} s kept");
    }
    // Unscreened, the same data (the rigid fit on every sample):
    let raw = alignment::extract_rates(&tel.gyro_t, &tel.gyro_dtheta_rad, &tel.star_t, &q, None, &cfg).expect("ok");
    let c = clean.rigid.expect("ok");
    let init = (1.0 - c.calibration.scale_error, c.misalignment_quaternion, c.bias_rad_s);
    let unscreened = alignment::rigid_estimate(&raw, &cfg, init).expect("ok");
    let screened = dirty.rigid.expect("ok");
    let dist = |x: &alignment::RigidEstimate| {
        vec3::norm(vec3::sub(x.calibration.misalignment_rad, c.calibration.misalignment_rad)) * ARCSEC_PER_RAD
    };
    let (du, ds) = (dist(&unscreened), dist(&screened));
    eprintln!("unscreened {du}″, screened {ds}″ from the clean estimate");
    assert!(ds < 0.5 * du, "screening does not help: unscreened {du}″, screened {ds}″");
}

#[test]
fn gyro_rates_must_pass_through_the_same_filter() {
    // Noise-free: the plain mean of the increments over To against SG-filtered AS rates leaves a
    // systematic error (DESIGN.md §7: biased by ω̈·To²/24); the same filter leaves none.
    let (tel, spec) = paper_like(2, true);
    let err = |gyro_rate| {
        let cfg = AlignmentConfig { gyro_rate, ..AlignmentConfig::default() };
        let rep = calibrate(&tel, &cfg);
        let r = rep.rigid.expect("observable");
        let dd = vec3::norm(vec3::sub(r.calibration.misalignment_rad, spec.calibration.misalignment_rad));
        ((r.calibration.scale_error - spec.calibration.scale_error).abs(), dd * ARCSEC_PER_RAD)
    };
    let (m_same, d_same) = err(alignment::GyroRate::SameFilter);
    let (m_mean, d_mean) = err(alignment::GyroRate::IncrementMean);
    eprintln!("same filter: {m_same:e}, {d_same}″; increment mean: {m_mean:e}, {d_mean}″");
    assert!(m_same < NOISE_FREE_M_TOL && d_same < NOISE_FREE_DELTA_TOL_ARCSEC);
    assert!(m_mean > 100.0 * m_same.max(1e-12) || d_mean > 100.0 * d_same.max(1e-6));
}

#[test]
fn local_and_per_sample_weighting_recover_noise_free_data_and_bad_weights_are_refused() {
    let (tel, spec) = paper_like(3, true);
    for weighting in [alignment::Weighting::Local, alignment::Weighting::PerSample, alignment::Weighting::Uniform] {
        let cfg = AlignmentConfig { weighting, ..AlignmentConfig::default() };
        let r = calibrate(&tel, &cfg).rigid.expect("observable");
        assert!((r.calibration.scale_error - spec.calibration.scale_error).abs() < NOISE_FREE_M_TOL, "{weighting:?}");
        let dd = vec3::norm(vec3::sub(r.calibration.misalignment_rad, spec.calibration.misalignment_rad));
        assert!(dd * ARCSEC_PER_RAD < NOISE_FREE_DELTA_TOL_ARCSEC, "{weighting:?}");
        // With a noise model the bound of the pass is reported beside every weighting.
        assert!(r.crb.is_some(), "{weighting:?}");
    }
    // The noise-model weightings need a model.
    let cfg = AlignmentConfig::default();
    let e = alignment::calibrate(&tel.gyro_t, &tel.gyro_dtheta_rad, &tel.star_t, &tel.star_q, None, &cfg, None);
    assert!(matches!(&e, Err(CalibError::Config(s)) if s.contains("noise model")), "{e:?}");
    let cfg = AlignmentConfig { weighting: alignment::Weighting::Local, ..AlignmentConfig::default() };
    let rep = calibrate(&tel, &cfg);
    let r = rep.rigid.expect("observable");
    assert!((r.calibration.scale_error - spec.calibration.scale_error).abs() < NOISE_FREE_M_TOL);
    let dd = vec3::norm(vec3::sub(r.calibration.misalignment_rad, spec.calibration.misalignment_rad));
    assert!(dd * ARCSEC_PER_RAD < NOISE_FREE_DELTA_TOL_ARCSEC);
    let init = (1.0, Quat::IDENTITY, [0.0; 3]);
    let bad = vec![1.0; rep.rates.t.len() - 1];
    assert!(alignment::rigid_estimate_weighted(&rep.rates, &cfg, init, Some(&bad)).is_err());
}
