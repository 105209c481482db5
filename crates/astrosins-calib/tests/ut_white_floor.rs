//! The spectral white floor (spectral.rs, white_floor.rs) against analytic truth: the FFT against
//! the defining sum, the order statistics of exponential medians in closed form, Kibble's joint CDF
//! and the median's tail against Monte Carlo, the lattice step of a quantizer, and the floor of white
//! noise buried under strong tones and a maneuver.

use astrosins_calib::spectral::{
    exp_median_moments, exp_median_upper_quantile, fft_in_place, kibble_joint_cdf, median_correlations, sample_median,
    segment_length,
};
use astrosins_calib::white_floor::{lattice_step, FloorSpectrum};

mod rng;
use rng::Rng;

/// Monte Carlo probabilities within this many binomial standard errors.
const Z_MC: f64 = 4.5;

#[test]
fn fft_matches_the_defining_sum() {
    let n = 64;
    let mut rng = Rng(3);
    let x: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
    let (mut re, mut im) = (x.clone(), vec![0.0; n]);
    fft_in_place(&mut re, &mut im);
    for k in 0..n {
        let (mut sr, mut si) = (0.0, 0.0);
        for (j, v) in x.iter().enumerate() {
            let a = -2.0 * core::f64::consts::PI * (k * j) as f64 / n as f64;
            sr += v * a.cos();
            si += v * a.sin();
        }
        assert!((re[k] - sr).abs() < 1e-12 && (im[k] - si).abs() < 1e-12, "bin {k}");
    }
}

#[test]
fn exponential_median_moments_in_closed_form() {
    // K = 1: Exp(1) itself; K = 3: X_(2), mean 1/3 + 1/2, variance 1/9 + 1/4 (Rényi); K = 2: the mean
    // of both, mean 1 and variance 1/2.
    let close = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-14 && (a.1 - b.1).abs() < 1e-14;
    assert!(close(exp_median_moments(1), (1.0, 1.0)));
    assert!(close(exp_median_moments(3), (1.0 / 3.0 + 0.5, 1.0 / 9.0 + 0.25)));
    assert!(close(exp_median_moments(2), (1.0, 0.5)));
    // Large K: ln 2 and 1/K (the median of Exp(1) and its asymptotic variance 1/(4K f(m)²), f(m) = 1/2).
    let k = 20001;
    let (m, v) = exp_median_moments(k);
    assert!((m - core::f64::consts::LN_2).abs() < 1e-4);
    assert!((v * k as f64 - 1.0).abs() < 1e-3);
}

#[test]
fn median_tail_quantile_matches_monte_carlo() {
    let (k, alpha) = (31, 0.01);
    let x = exp_median_upper_quantile(k, alpha);
    let mut rng = Rng(11);
    let trials = 200_000;
    let mut above = 0usize;
    let mut buf = vec![0.0; k];
    for _ in 0..trials {
        for b in buf.iter_mut() {
            *b = -(rng.uniform().max(1e-300)).ln();
        }
        if sample_median(&mut buf) > x {
            above += 1;
        }
    }
    let p = above as f64 / trials as f64;
    let se = (alpha * (1.0 - alpha) / trials as f64).sqrt();
    assert!((p - alpha).abs() < Z_MC * se, "P(median > {x}) = {p} for {alpha}");
}

#[test]
fn kibble_joint_cdf_matches_correlated_complex_gaussians() {
    // X = |a|², Y = |√ρ a + √(1−ρ) b|² with a, b unit complex Gaussians: unit exponentials of
    // correlation ρ (Kibble's distribution).
    let x = core::f64::consts::LN_2;
    let mut rng = Rng(5);
    for rho in [0.0f64, 0.3, 0.8, 0.97] {
        let trials = 400_000;
        let mut both = 0usize;
        for _ in 0..trials {
            let s = core::f64::consts::FRAC_1_SQRT_2;
            let (ar, ai, br, bi) = (s * rng.normal(), s * rng.normal(), s * rng.normal(), s * rng.normal());
            let (cr, ci) = (rho.sqrt() * ar + (1.0 - rho).sqrt() * br, rho.sqrt() * ai + (1.0 - rho).sqrt() * bi);
            if ar * ar + ai * ai <= x && cr * cr + ci * ci <= x {
                both += 1;
            }
        }
        let p = kibble_joint_cdf(x, rho);
        let q = both as f64 / trials as f64;
        let se = (p * (1.0 - p) / trials as f64).sqrt();
        assert!((p - q).abs() < Z_MC * se, "ρ = {rho}: {p} against {q}");
    }
    assert!((kibble_joint_cdf(x, 1.0) - 0.5).abs() < 1e-12);
}

#[test]
fn median_correlations_are_those_of_neighbouring_bins() {
    let r = median_correlations(256);
    // Half-overlapping Blackman–Harris segments are nearly independent (window overlap correlation
    // 3.8 %, Harris 1978 Table 1: ρ ≈ 0.0014), and adjacent bins strongly correlated; decreasing with lag.
    assert!(r[0] > 1.0 && r[0] < 1.01, "R0 = {}", r[0]);
    assert!(r[1] > 0.3 && r[1] < 0.6, "R1 = {}", r[1]);
    assert!(r.windows(2).all(|w| w[1] < w[0]) && r[6] < 1e-6);
}

#[test]
fn lattice_step_of_a_quantized_angle() {
    let lsb = 2.4e-8;
    let mut rng = Rng(9);
    let (mut acc, mut prev) = (0.3, (0.3f64 / lsb).round() * lsb);
    let q: Vec<f64> = (0..5000)
        .map(|i| {
            acc += 3e-8 * rng.normal() + if i > 2000 { 1e-4 } else { 0.0 }; // a slew: ≈ 4000 steps
            let out = (acc / lsb).round() * lsb;
            let inc = out - prev;
            prev = out;
            inc
        })
        .collect();
    let step = lattice_step(&q);
    assert!((step / lsb - 1.0).abs() < 1e-9, "step {step:e}");
    let white: Vec<f64> = (0..5000).map(|_| 3e-8 * rng.normal()).collect();
    assert_eq!(lattice_step(&white), 0.0);
}

#[test]
fn segment_length_is_about_four_seconds() {
    assert_eq!(segment_length(19_200, 1.0 / 64.0), Some(256));
    assert_eq!(segment_length(60_000, 1.0 / 200.0), Some(1024));
    assert_eq!(segment_length(9_600, 1.0 / 32.0), Some(256));
    // A short record: halved until 16 segments fit.
    assert_eq!(segment_length(1_100, 1.0 / 64.0), Some(128));
    assert_eq!(segment_length(500, 1.0 / 64.0), None);
}

/// White increments of σ per sample with tones and a maneuver on top.
fn jittered(seed: u64, n: usize, tq: f64, sigma: f64, tone_rad: f64) -> Vec<[f64; 3]> {
    let mut rng = Rng(seed);
    let tones = [(2.3, [1.0, 0.2, 0.1]), (3.1, [0.1, 1.0, 0.3]), (4.7, [0.4, 0.3, 1.0]), (12.5, [0.5, -0.5, 0.7])];
    (0..n)
        .map(|s| {
            let (a, b) = (s as f64 * tq, (s + 1) as f64 * tq);
            let mut d = [0.0; 3];
            for (f, axis) in tones {
                // Angle amplitude tone_rad: increment = θ(b) − θ(a).
                let inc = tone_rad
                    * ((2.0 * core::f64::consts::PI * f * b).sin() - (2.0 * core::f64::consts::PI * f * a).sin());
                for i in 0..3 {
                    d[i] += inc * axis[i];
                }
            }
            // A 20 s slew peaking at 3 °/s (sin² bump) about x.
            let slew = |t: f64| {
                let u = ((t - 100.0) / 20.0).clamp(0.0, 1.0);
                0.0524 * 20.0 * (u / 2.0 - (2.0 * core::f64::consts::PI * u).sin() / (4.0 * core::f64::consts::PI))
            };
            d[0] += slew(b) - slew(a);
            for x in d.iter_mut() {
                *x += sigma * rng.normal();
            }
            d
        })
        .collect()
}

#[test]
fn white_floor_under_tones_and_a_slew() {
    let (tq, sigma) = (1.0 / 64.0, 0.005 * 4.848e-6);
    let truth = sigma * sigma / tq;
    for seed in [1, 2, 3] {
        // Tones 1000× the noise in angle (0.5″ against 0.005″ per increment).
        let d = jittered(seed, 19_200, tq, sigma, 0.5 * 4.848e-6);
        let spec = FloorSpectrum::new(&d, tq).expect("spectrum");
        let fit = spec.fit(&[0, 1, 2]);
        let z = (fit.arw2_rad2_s - truth) / fit.arw2_var.sqrt();
        assert!(fit.resolved && z.abs() < 3.3, "seed {seed}: N² {:.4e} against {truth:.4e}, z {z:.2}", fit.arw2_rad2_s);
        // The tones' bins are cut, the band above them kept.
        let cut_at = |f: f64| {
            let k = spec.freq_hz.iter().position(|x| *x >= f).unwrap_or(0);
            !fit.kept[0][k]
        };
        let cuts = [cut_at(2.3), cut_at(4.7), cut_at(12.5), cut_at(20.0)];
        assert_eq!(cuts, [true, true, true, false], "seed {seed}: cut at 2.3, 4.7, 12.5, 20 Hz");
        assert_eq!(spec.lattice_rad, [0.0; 3]);
    }
}
