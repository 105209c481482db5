//! Noise characterization (allan.rs, star_noise.rs) against analytic truth: exact motion removal,
//! the motion-removed Allan basis against white and quantization noise, the fit on an exact model,
//! and the star noise of an anisotropic head with a gyro bias and outliers.

use astrosins_calib::allan::{
    fit_noise_terms, ieee952_basis, motion_removed, motion_removed_basis, overlapping_avar_clipped, TERMS,
};
use astrosins_calib::star_noise::{estimate_star_noise, second_differences, GyroTrack, EDF_PER_TRIPLE};
use astrosins_calib::star_offset::time_offset;
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::{Quat, Vec3};

mod rng;
use rng::Rng;

/// A measured σ² against its expectation: within Z standard errors of a χ² with `edf` degrees.
const Z: f64 = 4.0;

#[test]
fn quadratic_rate_is_removed_exactly() {
    let tq = 1.0 / 32.0;
    // Increments of a rate 0.1 + 0.05 t − 0.01 t² [rad/s]: exact integrals over each interval.
    let th = |t: f64| 0.1 * t + 0.025 * t * t - 0.01 / 3.0 * t * t * t;
    let d: Vec<f64> = (1..2000).map(|s| th(s as f64 * tq) - th((s - 1) as f64 * tq)).collect();
    let r = motion_removed(&d, 16);
    let worst = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let scale = d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    // Rounding of the increments themselves (≈ 1e-16 of the ≈ 800 rad angle they are differences of).
    assert!(worst < 1e-10 * scale, "residual of a quadratic rate {worst:e} rad of {scale:e}");
}

#[test]
fn motion_removed_basis_matches_white_and_quantization_noise() {
    let tq = 1.0 / 64.0;
    // σ = LSB: the rounding error is uniform and white (its characteristic function at 2π/LSB is
    // e^{−2π²} ≈ 3e-9), the textbook quantization noise Q = LSB/√12.
    let (sigma, lsb) = (2e-7, 2e-7);
    let mut rng = Rng(7);
    let n = 400_000;
    // White increments plus the quantizer of the accumulated angle (error e_s − e_{s−1}).
    let (mut acc, mut out_prev) = (0.0f64, 0.0f64);
    let d: Vec<f64> = (0..n)
        .map(|_| {
            acc += sigma * rng.normal() + 3e-4; // a constant rate passes through untouched
            let out = (acc / lsb).round() * lsb;
            let inc = out - out_prev;
            out_prev = out;
            inc
        })
        .collect();
    let half = 32;
    let r = motion_removed(&d, half);
    let q2 = lsb * lsb / 12.0;
    let n2 = sigma * sigma / tq;
    for (p, _) in overlapping_avar_clipped(&r, tq, &[1, 2, 4, 8], None) {
        let b = motion_removed_basis(tq, p.m, half);
        let expect = b[0] * q2 + b[1] * n2;
        let edf = 36.0 / 70.0 * p.n_terms as f64 / p.m as f64; // conservative: overlap shares data
        let rel = (p.avar / expect - 1.0).abs();
        assert!(rel < Z * (2.0 / edf).sqrt(), "m = {}: σ² {:e} vs {:e} ({rel:.4})", p.m, p.avar, expect);
    }
}

#[test]
fn fit_recovers_an_exact_model() {
    let tau0 = 0.01;
    let factors: Vec<usize> = (0..16).map(|k| 1usize << k).collect();
    let truth = [1e-14, 4e-12, 1e-12, 3e-15];
    let basis: Vec<[f64; TERMS]> = factors.iter().map(|m| ieee952_basis(*m as f64 * tau0)).collect();
    let avar: Vec<f64> = basis.iter().map(|b| (0..TERMS).map(|j| b[j] * truth[j]).sum()).collect();
    let fit = fit_noise_terms(&avar, &basis, 1 << 18, &factors, [true; TERMS], 1.0);
    for (j, t) in truth.iter().enumerate() {
        assert!((fit.coef[j] / t - 1.0).abs() < 1e-9, "term {j}: {:e} vs {t:e}", fit.coef[j]);
    }
    // A term absent from the data is held at zero, never negative.
    let mut t2 = truth;
    t2[2] = 0.0;
    let avar2: Vec<f64> = basis.iter().map(|b| (0..TERMS).map(|j| b[j] * t2[j]).sum()).collect();
    let fit2 = fit_noise_terms(&avar2, &basis, 1 << 18, &factors, [true; TERMS], 1.0);
    assert!(fit2.coef.iter().all(|c| *c >= 0.0) && fit2.coef[2] < 1e-20, "{:?}", fit2.coef);
}

fn rotvec_to_quat(v: Vec3) -> Quat {
    Quat::from_rotvec(v)
}

#[test]
fn star_noise_of_an_anisotropic_head_with_bias_and_outliers() {
    let tq = 1.0 / 32.0;
    let n = 32 * 600; // 600 s
    let arw = 0.05 * 4.848e-6; // rad/√s
    let bias = [1.0 * 4.848e-6, -0.8 * 4.848e-6, 0.3 * 4.848e-6];
    let rate = [0.002, 0.006, -0.001]; // rad/s, constant
    let mut rng = Rng(11);
    let t: Vec<f64> = (1..=n).map(|s| s as f64 * tq).collect();
    let d: Vec<[f64; 3]> = (0..n)
        .map(|_| {
            let mut x = [0.0; 3];
            for a in 0..3 {
                x[a] = (rate[a] - bias[a]) * tq + arw * tq.sqrt() * rng.normal();
            }
            x
        })
        .collect();
    // True attitude: constant body rate from identity (exact exponential).
    let truth = |t: f64| rotvec_to_quat([rate[0] * t, rate[1] * t, rate[2] * t]);
    // Body-axes noise: σ = (0.5, 0.5, 3)″ about a boresight along (1, 1, 0)/√2 (head z).
    let (c, s) = (0.5f64.sqrt(), 0.5f64.sqrt());
    let axes = [[c, -s, 0.0], [0.0, 0.0, 1.0], [s, c, 0.0]]; // rows: head x, y, z in body axes
    let sig = [0.5 * 4.848e-6, 0.5 * 4.848e-6, 3.0 * 4.848e-6];
    let ts: Vec<f64> = (0..4 * 600).map(|k| k as f64 * 0.25).collect();
    let qs: Vec<Quat> = ts
        .iter()
        .enumerate()
        .map(|(k, &tk)| {
            let mut nb = [0.0; 3];
            for h in 0..3 {
                let z = sig[h] * rng.normal();
                for a in 0..3 {
                    nb[a] += axes[h][a] * z;
                }
            }
            if k % 200 == 77 {
                nb[0] += 60.0 * 4.848e-6; // outliers
            }
            truth(tk).mul(&rotvec_to_quat(nb))
        })
        .collect();
    let track = GyroTrack::new(&t, &d, &GyroCalibration::default()).expect("increasing gyro times");
    let tr = second_differences(&track, &ts, &qs);
    assert!(tr.len() > 2000);
    let est = estimate_star_noise(&tr, arw * arw, 0.0, 0.0);
    assert!(est.n_clipped >= 3 * 10, "outliers clipped: {}", est.n_clipped);
    let edf = EDF_PER_TRIPLE * (est.n_triples - est.n_clipped) as f64;
    for h in 0..3 {
        // The variance along each head axis against its truth, Z standard errors of the EDF.
        let a = axes[h];
        let v: f64 = (0..3).map(|i| (0..3).map(|j| a[i] * est.cov_rad2[i][j] * a[j]).sum::<f64>()).sum();
        let rel = v / (sig[h] * sig[h]) - 1.0;
        assert!(rel.abs() < Z * (2.0 / edf).sqrt() + 0.02, "head axis {h}: σ² rel. error {rel:.4}");
    }
    // The largest principal axis is the boresight.
    let bore = [est.principal_axes[0][2], est.principal_axes[1][2], est.principal_axes[2][2]];
    let cosang = (bore[0] * axes[2][0] + bore[1] * axes[2][1] + bore[2] * axes[2][2]).abs();
    assert!(cosang > 0.999, "boresight off by {:.3} rad", cosang.acos());
    assert!(!est.rate_gain_significant, "no rate gain in the data, found {}", est.rate_gain_per_deg_s);
}

/// A 600 s pass whose body rate turns and changes size (up to ≈ 3 °/s; piecewise constant over each
/// increment, so the truth is the exact product of the steps), a head of σ = (0.5, 0.5, 3)″ growing as
/// (1 + 0.3|ω|[°/s]), and star time tags jittered by a white `tag_sigma_s`. Returns the estimate.
fn pass_with_time_tags(tag_sigma_s: f64, seed: u64) -> astrosins_calib::star_noise::StarNoiseEstimate {
    let (track, ts, qs, arw) = tagged_pass(tag_sigma_s, 0.0, seed);
    estimate_star_noise(&second_differences(&track, &ts, &qs), arw * arw, 0.0, 0.0)
}

/// The pass of [`pass_with_time_tags`] with also a constant tag offset (a sample tagged t holds the
/// attitude of t + `offset_s`): the gyro track, the star tags and quaternions, and the ARW.
fn tagged_pass(tag_sigma_s: f64, offset_s: f64, seed: u64) -> (GyroTrack, Vec<f64>, Vec<Quat>, f64) {
    let (tq, as_every, n) = (1.0 / 32.0, 8, 32 * 600);
    let arcsec = 4.848_136_811e-6;
    let deg = core::f64::consts::PI / 180.0;
    let arw = 0.05 * arcsec;
    let bias = [1.0 * arcsec, -0.8 * arcsec, 0.3 * arcsec];
    let rate = |t: f64| {
        let tau = 2.0 * core::f64::consts::PI * t;
        [2.0 * (tau / 60.0).sin() * deg, 1.5 * (tau / 45.0).cos() * deg, (0.3 + 1.0 * (tau / 30.0).sin()) * deg]
    };
    let mut rng = Rng(seed);
    let (mut t, mut d, mut q_true) = (vec![], vec![], vec![Quat::IDENTITY]);
    for s in 1..=n {
        let w = rate((s as f64 - 0.5) * tq);
        let prev = q_true[s - 1];
        q_true.push(prev.mul(&rotvec_to_quat([w[0] * tq, w[1] * tq, w[2] * tq])));
        t.push(s as f64 * tq);
        d.push([0, 1, 2].map(|a| (w[a] - bias[a]) * tq + arw * tq.sqrt() * rng.normal()));
    }
    let (c, s) = (0.5f64.sqrt(), 0.5f64.sqrt());
    let axes = [[c, -s, 0.0], [0.0, 0.0, 1.0], [s, c, 0.0]];
    let sig = [0.5 * arcsec, 0.5 * arcsec, 3.0 * arcsec];
    let (mut ts, mut qs) = (vec![], vec![]);
    for k in 0..=n / as_every {
        let i = k * as_every;
        let w = rate((i as f64 - 0.5).max(0.0) * tq);
        let grow = 1.0 + 0.3 * (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt() / deg;
        let mut nb = [0.0; 3];
        for h in 0..3 {
            let z = grow * sig[h] * rng.normal();
            for a in 0..3 {
                nb[a] += axes[h][a] * z;
            }
        }
        // The tag says t_i while the sample holds the attitude of t_i + δ: the rotation ω δ on top.
        let delta = offset_s + tag_sigma_s * rng.normal();
        let q = q_true[i].mul(&rotvec_to_quat([w[0] * delta, w[1] * delta, w[2] * delta]));
        ts.push(i as f64 * tq);
        qs.push(q.mul(&rotvec_to_quat(nb)));
    }
    let track = GyroTrack::new(&t, &d, &GyroCalibration::default()).expect("increasing gyro times");
    (track, ts, qs, arw)
}

#[test]
fn time_tag_jitter_is_learned_along_the_rate_and_kept_out_of_the_star_noise() {
    let arcsec = 4.848_136_811e-6;
    for (seed, tag) in [(21, 3e-3), (22, 1e-3), (23, 5e-3)] {
        let est = pass_with_time_tags(tag, seed);
        assert!(est.time_sigma_significant, "seed {seed}: σ_t = {tag} s not reported");
        // σ_t² within Z of its standard error (and 10 %: the fit's approximations).
        let err = (est.time_sigma_s.powi(2) - tag * tag).abs();
        assert!(err < Z * est.time_var_se_s2 + 0.1 * tag * tag, "seed {seed}: σ_t {} vs {tag}", est.time_sigma_s);
        // The head noise and its rate gain are those of the head, not inflated by the tags.
        let per_axis = ((est.cov_rad2[0][0] + est.cov_rad2[1][1] + est.cov_rad2[2][2]) / 3.0).sqrt() / arcsec;
        let truth = ((0.25 + 0.25 + 9.0) / 3.0f64).sqrt();
        assert!((per_axis / truth - 1.0).abs() < 0.1, "seed {seed}: σ per axis {per_axis}″ vs {truth}″");
        let k_tol = Z * est.rate_gain_sigma_per_deg_s;
        assert!((est.rate_gain_per_deg_s - 0.3).abs() < k_tol, "seed {seed}: k {} ± {k_tol}", est.rate_gain_per_deg_s);
    }
}

#[test]
fn no_time_tag_jitter_is_reported_on_a_pass_without_one() {
    for seed in [31, 32, 33, 34] {
        let est = pass_with_time_tags(0.0, seed);
        assert!(!est.time_sigma_significant, "seed {seed}: σ_t = {} s reported", est.time_sigma_s);
        let k_tol = Z * est.rate_gain_sigma_per_deg_s;
        assert!((est.rate_gain_per_deg_s - 0.3).abs() < k_tol, "seed {seed}: k {} ± {k_tol}", est.rate_gain_per_deg_s);
    }
}

#[test]
fn a_constant_time_tag_offset_is_learned_where_the_rate_changes() {
    // Offsets of −4, 1.5 and 8 ms, with and without tag jitter; and none (not reported).
    let arcsec = 4.848_136_811e-6;
    for (seed, offset, jitter) in
        [(41, -4e-3, 0.0), (42, 1.5e-3, 0.0), (43, 8e-3, 2e-3), (44, 0.0, 0.0), (45, 0.0, 2e-3)]
    {
        let (track, ts, qs, _) = tagged_pass(jitter, offset, seed);
        let est = time_offset(&track, &ts, &qs, 1.0 / 32.0, 1.8 * arcsec, &[]).expect("offset observable");
        assert!(
            (est.offset_s - offset).abs() < Z * est.offset_sigma_s,
            "seed {seed}: {} ± {} vs {offset}",
            est.offset_s,
            est.offset_sigma_s
        );
        assert_eq!(est.significant, offset != 0.0, "seed {seed}: {est:?}");
        // The standard error is of the size the data allow (≈ 0.05 ms here, ≈ 0.5 ms with a 2 ms
        // jitter of 14″ at 2 °/s on top), not a degenerate 0 or ∞.
        assert!(est.offset_sigma_s > 1e-6 && est.offset_sigma_s < 1e-3, "seed {seed}: {est:?}");
    }
}
