//! Time-tag jitter of the star tracker, learned from the star-minus-gyro residual triples of
//! [`crate::star_noise`] (no truth needed).
//!
//! **Model.** A sample whose tag is wrong by δ_k (white, 1σ = σ_t) holds the attitude of t_k + δ_k,
//! `Λ(t_k) ∘ exp(ω δ_k)`: its body-axes noise gains `ω δ_k`, along the body rate ω only. In the second
//! difference s of the residuals (`star_noise`, ≈ n_{k+1} − 2n_k + n_{k−1}) this adds `6σ_t² ω ωᵀ` to
//! `E[s sᵀ] = 6(1 + k|ω|)² Σ + G I` (Σ the star noise at rest, k its rate gain, G the gyro share).
//!
//! **Fit.** The tag share and the rate-dependent star noise both grow with |ω|, but only the first is
//! along ω, so they are told apart by direction. With `P = I − ω̂ω̂ᵀ` the components across the rate
//! are free of the tags: the rate gain is the line through the rate bins of `(|P s|²/2 − G)/6`
//! (as [`crate::star_noise`] does with all three components), and Σ the least-squares solution of
//! `P (s sᵀ − G I) P / (6(1 + k|ω|)²) = P Σ P` over the triples (6 unknowns; every direction of Σ is
//! seen across some rate once the rate direction varies). Along ω, σ_t² is the weighted least-squares
//! fit of the excess `x = (s·ω̂)² − 6(1 + k|ω|)² ω̂ᵀΣω̂ − G` on `a = 6|ω|²`, weights
//! `1/(2E[(s·ω̂)²]²)` (a χ²(1) variable's), its standard error inflated by the correlation of
//! consecutive triples (70/36, `star_noise`). The fit starts from the triples the tag-free clip of
//! `star_noise` kept (no outlier; at high rate it also drops the tag-widened triples), and each
//! round clips again on the Mahalanobis distance of s against its own covariance
//! `6(1 + k|ω|)²Σ + G I + 6σ_t² ω ωᵀ` (the same 5σ-equivalent bound), re-admitting what the tags
//! explain; the steps repeat to a fixed point.
//!
//! **Reported** when σ_t² exceeds [`TIME_SIGMA_Z`] standard errors *and* matters: the noise it adds
//! at the pass's RMS rate, σ_t·|ω|_rms, exceeds [`TIME_SIGMA_MIN_SHARE`] of the per-axis star σ (a
//! microsecond jitter of a slow pass changes nothing). A constant offset of the tags cancels in the
//! second difference and is not seen here.

use crate::star_noise::{
    fit_rate_gain, StarNoiseEstimate, Triple, CLIP_TAIL_PROB, EDF_PER_TRIPLE, MIN_TRIPLES_PER_BIN,
    RATE_BIN_EDGES_DEG_S, RATE_GAIN_Z,
};
use crate::stats::{chi2_quantile, solve_spd, sym3_eigen};
use astrosins_core::math::{vec3, Vec3};

/// σ_t² is reported beyond this many standard errors (a false report on a clean pass: < 3e-7).
pub const TIME_SIGMA_Z: f64 = 5.0;
/// … and when σ_t·|ω|_rms exceeds this share of the per-axis star σ.
pub const TIME_SIGMA_MIN_SHARE: f64 = 0.1;
/// Fixed-point iterations at most (2–4 suffice).
const ITERATIONS: usize = 10;
/// Correlation inflation of the variance of a sum over consecutive triples (`star_noise`: 70/36).
const TRIPLE_CORRELATION: f64 = 70.0 / 36.0;
/// Slower triples carry no usable rate direction (nor tag information).
const MIN_RATE_RAD_S: f64 = 1e-6;
const RAD_PER_DEG: f64 = core::f64::consts::PI / 180.0;

type Mat3 = [[f64; 3]; 3];

/// The tag-aware fit of one head's triples.
struct Fit {
    cov: Mat3,
    gain: f64,
    gain_fit: (f64, f64),
    bins: Vec<(f64, f64, f64, usize)>,
    tag_var_s2: f64,
    tag_var_se_s2: f64,
    used: Vec<usize>,
}

/// The symmetric basis E_j: (0,0), (1,1), (2,2), (0,1), (0,2), (1,2).
const BASIS: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

fn projector(u: Vec3) -> Mat3 {
    [0, 1, 2].map(|a| [0, 1, 2].map(|b| f64::from(u8::from(a == b)) - u[a] * u[b]))
}

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

fn frobenius(a: &Mat3, b: &Mat3) -> f64 {
    (0..9).map(|j| a[j / 3][j % 3] * b[j / 3][j % 3]).sum()
}

/// `P E_j P` for the basis element j.
fn projected_basis(p: &Mat3, j: usize) -> Mat3 {
    let (a, b) = BASIS[j];
    let mut e = [[0.0; 3]; 3];
    e[a][b] = 1.0;
    e[b][a] = 1.0;
    mul(&mul(p, &e), p)
}

fn quad(m: &Mat3, u: Vec3) -> f64 {
    (0..3).map(|a| (0..3).map(|b| u[a] * m[a][b] * u[b]).sum::<f64>()).sum()
}

/// Rate bins of the per-axis star variance across the rate (module doc).
fn across_bins(triples: &[Triple], used: &[usize], gyro: &dyn Fn(&Triple) -> f64) -> Vec<(f64, f64, f64, usize)> {
    let mut out = Vec::new();
    for w in RATE_BIN_EDGES_DEG_S.windows(2) {
        let (lo, hi) = (w[0] * RAD_PER_DEG, w[1] * RAD_PER_DEG);
        let idx: Vec<usize> =
            used.iter().copied().filter(|&i| triples[i].rate_rad_s >= lo && triples[i].rate_rad_s < hi).collect();
        if idx.len() < MIN_TRIPLES_PER_BIN {
            continue;
        }
        let n = idx.len() as f64;
        let across = |i: usize| {
            let x = &triples[i];
            let u = vec3::scale(x.omega_rad_s, 1.0 / x.rate_rad_s);
            let s_perp = vec3::axpy(x.s_rad, -vec3::dot(x.s_rad, u), u);
            0.5 * vec3::norm2(s_perp) - gyro(x)
        };
        let var = idx.iter().map(|&i| across(i)).sum::<f64>() / (6.0 * n);
        if var <= 0.0 {
            continue;
        }
        let rate = idx.iter().map(|&i| triples[i].rate_rad_s).sum::<f64>() / n;
        // Two components per triple: EDF ≈ 2·36n/70 (as `star_noise`'s three-component bins).
        let edf = 2.0 * EDF_PER_TRIPLE * n;
        let sigma = var.sqrt();
        out.push((rate, sigma, sigma / (2.0 * edf).sqrt(), idx.len()));
    }
    out
}

/// Σ from the projected moments `P (s sᵀ − G I) P / (6 scale²) = P Σ P` (module doc).
fn projected_sigma(triples: &[Triple], used: &[usize], gain: f64, gyro: &dyn Fn(&Triple) -> f64) -> Option<Mat3> {
    let mut a = [0.0; 36];
    let mut b = [0.0; 6];
    for &i in used {
        let x = &triples[i];
        let u = vec3::scale(x.omega_rad_s, 1.0 / x.rate_rad_s);
        let p = projector(u);
        let sc2 = (1.0 + gain * x.rate_rad_s / RAD_PER_DEG).powi(2);
        let g = gyro(x);
        let t: Mat3 = [0, 1, 2]
            .map(|r| [0, 1, 2].map(|c| (x.s_rad[r] * x.s_rad[c] - if r == c { g } else { 0.0 }) / (6.0 * sc2)));
        let t = mul(&mul(&p, &t), &p);
        let pe: Vec<Mat3> = (0..6).map(|j| projected_basis(&p, j)).collect();
        for j in 0..6 {
            b[j] += frobenius(&pe[j], &t);
            for l in 0..6 {
                a[j * 6 + l] += frobenius(&pe[j], &pe[l]);
            }
        }
    }
    let (sol, _) = solve_spd(&a, &b, 6)?;
    let mut cov = [[0.0; 3]; 3];
    for (j, (r, c)) in BASIS.iter().enumerate() {
        cov[*r][*c] = sol[j];
        cov[*c][*r] = sol[j];
    }
    Some(cov)
}

/// σ_t² and its standard error from the along-rate excess (module doc), weights at `prev_s2`.
fn tag_variance(
    triples: &[Triple],
    used: &[usize],
    cov: &Mat3,
    gain: f64,
    prev_s2: f64,
    gyro: &dyn Fn(&Triple) -> f64,
) -> (f64, f64) {
    let (mut num, mut den) = (0.0, 0.0);
    for &i in used {
        let x = &triples[i];
        let u = vec3::scale(x.omega_rad_s, 1.0 / x.rate_rad_s);
        let sc2 = (1.0 + gain * x.rate_rad_s / RAD_PER_DEG).powi(2);
        let along = 6.0 * sc2 * quad(cov, u).max(0.0) + gyro(x);
        let a = 6.0 * x.rate_rad_s * x.rate_rad_s;
        let expected = along + a * prev_s2;
        let w = 1.0 / (2.0 * expected * expected);
        num += w * a * (vec3::dot(x.s_rad, u).powi(2) - along);
        den += w * a * a;
    }
    if den > 0.0 {
        (num / den, (TRIPLE_CORRELATION / den).sqrt())
    } else {
        (0.0, f64::INFINITY)
    }
}

/// The triples within the clip bound of their own covariance (module doc).
fn unclipped(
    triples: &[Triple],
    idx: &[usize],
    cov: &Mat3,
    gain: f64,
    tag_s2: f64,
    gyro: &dyn Fn(&Triple) -> f64,
) -> Vec<usize> {
    let limit = chi2_quantile(1.0 - CLIP_TAIL_PROB, 3.0);
    idx.iter()
        .copied()
        .filter(|&i| {
            let x = &triples[i];
            let sc2 = (1.0 + gain * x.rate_rad_s / RAD_PER_DEG).powi(2);
            let w = x.omega_rad_s;
            let g = gyro(x);
            let c: Vec<f64> = (0..9)
                .map(|j| {
                    let (r, k) = (j / 3, j % 3);
                    6.0 * sc2 * cov[r][k] + if r == k { g } else { 0.0 } + 6.0 * tag_s2 * w[r] * w[k]
                })
                .collect();
            solve_spd(&c, &x.s_rad, 3).is_some_and(|(sol, _)| vec3::dot(x.s_rad, [sol[0], sol[1], sol[2]]) <= limit)
        })
        .collect()
}

fn fit(triples: &[Triple], kept: &[bool], gyro: &dyn Fn(&Triple) -> f64) -> Option<Fit> {
    let moving: Vec<usize> = (0..triples.len()).filter(|&i| triples[i].rate_rad_s > MIN_RATE_RAD_S).collect();
    // Start from the triples the tag-free clip kept (no outlier), re-admit by the tag-aware clip.
    let mut used: Vec<usize> = moving.iter().copied().filter(|&i| kept.get(i).copied().unwrap_or(false)).collect();
    if used.len() < 2 * MIN_TRIPLES_PER_BIN {
        return None;
    }
    let mut tag: (f64, f64) = (0.0, f64::INFINITY);
    let mut last = None;
    for _ in 0..ITERATIONS {
        let bins = across_bins(triples, &used, gyro);
        let (k, k_sigma) = fit_rate_gain(&bins);
        let gain = if k.is_finite() && k_sigma.is_finite() && k > RATE_GAIN_Z * k_sigma { k } else { 0.0 };
        let cov = projected_sigma(triples, &used, gain, gyro)?;
        let next = tag_variance(triples, &used, &cov, gain, tag.0.max(0.0), gyro);
        let kept = unclipped(triples, &moving, &cov, gain, next.0.max(0.0), gyro);
        let settled = kept == used && (next.0 - tag.0).abs() <= 1e-3 * next.1;
        tag = next;
        last = Some(Fit {
            cov,
            gain,
            gain_fit: (k, k_sigma),
            bins,
            tag_var_s2: tag.0,
            tag_var_se_s2: tag.1,
            used: used.clone(),
        });
        if settled || kept.len() < 2 * MIN_TRIPLES_PER_BIN {
            break;
        }
        used = kept;
    }
    last
}

/// `plain` (the tag-free estimate of [`crate::star_noise::estimate_star_noise`], which kept the
/// triples `kept` in its clip) with the time-tag jitter: its σ_t always, and, when σ_t is reported,
/// Σ, its principal values and the rate gain of the tag-aware fit (module doc).
pub(crate) fn with_time_tags(
    triples: &[Triple],
    kept: &[bool],
    gyro: &dyn Fn(&Triple) -> f64,
    plain: StarNoiseEstimate,
) -> StarNoiseEstimate {
    let Some(f) = fit(triples, kept, gyro) else { return plain };
    let sigma_t = f.tag_var_s2.max(0.0).sqrt();
    let n = f.used.len().max(1) as f64;
    let rms_rate = (f.used.iter().map(|&i| triples[i].rate_rad_s.powi(2)).sum::<f64>() / n).sqrt();
    let sigma_axis = ((f.cov[0][0] + f.cov[1][1] + f.cov[2][2]) / 3.0).max(0.0).sqrt();
    let reported =
        f.tag_var_s2 > TIME_SIGMA_Z * f.tag_var_se_s2 && sigma_t * rms_rate > TIME_SIGMA_MIN_SHARE * sigma_axis;
    let base = StarNoiseEstimate {
        time_sigma_s: sigma_t,
        time_var_se_s2: f.tag_var_se_s2,
        time_sigma_significant: reported,
        ..plain
    };
    if !reported {
        return base;
    }
    let (vals, vecs) = sym3_eigen(&f.cov);
    // Two of three components per triple inform Σ: EDF ≈ (2/3)·36n/70 per principal variance.
    let edf = 2.0 / 3.0 * EDF_PER_TRIPLE * n;
    StarNoiseEstimate {
        n_clipped: triples.len() - f.used.len(),
        cov_rad2: f.cov,
        principal_var_rad2: vals,
        principal_axes: vecs,
        principal_edf: vals.map(|v| if v > 0.0 { edf } else { 0.0 }),
        rate_bins: f.bins,
        rate_gain_per_deg_s: f.gain_fit.0,
        rate_gain_sigma_per_deg_s: f.gain_fit.1,
        rate_gain_significant: f.gain != 0.0,
        ..base
    }
}
