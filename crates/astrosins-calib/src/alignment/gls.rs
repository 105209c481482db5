//! The rigid model weighted by the learned noise: generalised least squares of
//! `ω̂^g = (1 − m) S^Δ (ω̂^a − b(t))` with the residual covariance Σ of [`super::noise_model`], and the
//! Cramér–Rao bound of the same pass.
//!
//! **Bias.** b(t) is piecewise linear between knots every `bias_knot_spacing_s` (hat functions φ_j,
//! free values; one knot = the constant bias of eq. 1). A gyro bias that wanders (rate random walk)
//! correlates with the maneuvers; held constant it leaks into m̂ and Δ̂ and makes the errors exceed
//! their σ (docs/calibration.md, measured on the agile scenario).
//!
//! **Weights.** [`NoiseWeighting::Correlated`]: W = Σ⁻¹ through the band Cholesky factor
//! (`Σ = L Lᵀ`, whitened Jacobian `L⁻¹J`), the best linear unbiased estimate when the model holds;
//! its covariance `(Jᵀ Σ⁻¹ J)⁻¹` is the Cramér–Rao bound of the linearised Gaussian model (Kay,
//! *Fundamentals of Statistical Signal Processing: Estimation Theory*, 1993, eq. 3.31 and Thm. 4.1).
//! [`NoiseWeighting::PerSample`]: W = blockdiag(Σ_kk⁻¹), each sample weighted by its own 3×3
//! variance only; covariance the sandwich `(JᵀWJ)⁻¹ JᵀWΣWJ (JᵀWJ)⁻¹`.
//! Linearisation as in [`super::rigid`]: `∂/∂k = S v`, `∂/∂δ = k S [v×]`, `∂/∂β_j = −k S φ_j(t)`.

// Small dense-matrix loops read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use super::banded::BandCholesky;
use super::noise_model::{residual_covariance, RateNoise};
use super::rigid::{RigidEstimate, SigmaSource};
use super::{linalg, observability, unobservable_err, AlignmentConfig, CalibError, RateSeries, Unobservable};
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::{mat3, vec3, Mat3, Quat, Vec3};

/// Gauss–Newton iterations at most and the step that ends them (as in [`super::rigid`]).
const GN_MAX_ITER: usize = 10;
const GN_STEP_TOL: f64 = 1e-13;
/// A knot interval needs at least this many samples (two windows) for its bias slope to be
/// determined; shorter ones are merged with a neighbour.
const MIN_SAMPLES_PER_KNOT_INTERVAL: usize = 26;

/// How the weighted rigid fit uses the noise model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NoiseWeighting {
    /// Each sample by the inverse of its own 3×3 covariance (no correlation between samples).
    PerSample,
    /// The full banded covariance (correlation of the SG-differentiated noise included).
    Correlated,
}

/// The Cramér–Rao bound of (m, Δ) for the pass: the (m, Δ) block of `(Jᵀ Σ⁻¹ J)⁻¹` with a constant
/// bias and with the bias knots of the fit (order m, Δx, Δy, Δz; rad², dimensionless).
#[derive(Clone, Debug, PartialEq)]
pub struct CramerRao {
    pub constant_bias: [[f64; 4]; 4],
    pub knot_bias: [[f64; 4]; 4],
}

/// Knot times of the bias model over the span of `t` (see the module doc): equally spaced at most
/// `spacing_s` apart, intervals with too few samples merged; one knot when `spacing_s` is 0 or the
/// span is shorter.
#[must_use]
pub fn bias_knots(t: &[f64], spacing_s: f64) -> Vec<f64> {
    let (Some(&t0), Some(&t1)) = (t.first(), t.last()) else { return vec![0.0] };
    if !(spacing_s > 0.0 && spacing_s.is_finite()) || t1 - t0 <= spacing_s {
        return vec![t0];
    }
    let nk = ((t1 - t0) / spacing_s).ceil() as usize + 1;
    let mut knots: Vec<f64> = (0..nk).map(|i| t0 + (t1 - t0) * i as f64 / (nk - 1) as f64).collect();
    loop {
        let counts: Vec<usize> =
            knots.windows(2).map(|w| t.iter().filter(|x| **x >= w[0] && **x <= w[1]).count()).collect();
        let Some(bad) = counts.iter().position(|c| *c < MIN_SAMPLES_PER_KNOT_INTERVAL) else { break };
        if knots.len() <= 2 {
            return vec![t0];
        }
        // Drop the interval's inner end (its right knot, or its left one for the last interval).
        knots.remove(if bad + 1 < knots.len() - 1 { bad + 1 } else { bad });
    }
    knots
}

/// The hat functions at `t`: (index of the left knot, its weight, the right knot's weight).
fn hat(knots: &[f64], t: f64) -> (usize, f64, f64) {
    if knots.len() == 1 {
        return (0, 1.0, 0.0);
    }
    let j = (knots.partition_point(|x| *x <= t).max(1) - 1).min(knots.len() - 2);
    let f = ((t - knots[j]) / (knots[j + 1] - knots[j])).clamp(0.0, 1.0);
    (j, 1.0 - f, f)
}

/// The bias at `t` from the knot values.
fn bias_at(knots: &[f64], beta: &[Vec3], t: f64) -> Vec3 {
    let (j, a, b) = hat(knots, t);
    if knots.len() == 1 {
        return beta[0];
    }
    vec3::add(vec3::scale(beta[j], a), vec3::scale(beta[j + 1], b))
}

/// Stacked residuals (3n) and Jacobian columns (4 + 3K columns of 3n) at (k, S, β).
fn linearise(rates: &RateSeries, knots: &[f64], k: f64, s: &Mat3, beta: &[Vec3]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = rates.t.len();
    let np = 4 + 3 * knots.len();
    let mut r = vec![0.0; 3 * n];
    let mut jac = vec![vec![0.0; 3 * n]; np];
    for (i, ((t, a), g)) in rates.t.iter().zip(&rates.omega_a).zip(&rates.omega_g).enumerate() {
        let v = vec3::sub(*a, bias_at(knots, beta, *t));
        let sv = mat3::mul_vec(s, v);
        let s_vx = mat3::mul(s, &mat3::skew(v));
        let (j, wa, wb) = hat(knots, *t);
        for row in 0..3 {
            let idx = 3 * i + row;
            r[idx] = g[row] - k * sv[row];
            jac[0][idx] = sv[row];
            for c in 0..3 {
                jac[1 + c][idx] = k * s_vx[row][c];
                jac[4 + 3 * j + c][idx] = -k * s[row][c] * wa;
                if knots.len() > 1 {
                    jac[4 + 3 * (j + 1) + c][idx] = -k * s[row][c] * wb;
                }
            }
        }
    }
    (r, jac)
}

fn gram(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    a.iter().map(|x| b.iter().map(|y| x.iter().zip(y).map(|(u, v)| u * v).sum()).collect()).collect()
}

/// The weighting as an operator on stacked columns: W x (Correlated: Σ⁻¹ x).
enum Weight {
    Correlated(BandCholesky),
    PerSample(Vec<Mat3>),
}

impl Weight {
    fn apply(&self, x: &[f64]) -> Vec<f64> {
        match self {
            Self::Correlated(l) => l.solve(x),
            Self::PerSample(inv) => {
                let mut y = vec![0.0; x.len()];
                for (i, w) in inv.iter().enumerate() {
                    let v = mat3::mul_vec(w, [x[3 * i], x[3 * i + 1], x[3 * i + 2]]);
                    y[3 * i..3 * i + 3].copy_from_slice(&v);
                }
                y
            }
        }
    }
}

fn singular(obs: &super::Observability) -> CalibError {
    unobservable_err(vec![Unobservable::Misalignment], obs, "singular weighted normal matrix")
}

fn block4(c: &[Vec<f64>]) -> [[f64; 4]; 4] {
    std::array::from_fn(|i| std::array::from_fn(|j| c[i][j]))
}

/// Fisher information `Jᵀ Σ⁻¹ J` inverted, its (m, Δ) block (k → m flips the sign of row/column 0,
/// which leaves the variances and changes only the m–Δ covariances' sign).
fn fisher_block(
    chol: &BandCholesky,
    jac: &[Vec<f64>],
    obs: &super::Observability,
) -> Result<[[f64; 4]; 4], CalibError> {
    let wj: Vec<Vec<f64>> = jac.iter().map(|c| chol.solve(c)).collect();
    let inv = linalg::inverse(&gram(jac, &wj)).ok_or_else(|| singular(obs))?;
    Ok(to_m_delta(&block4(&inv)))
}

/// Covariance of (k, δ) → of (m, Δ): m = 1 − k flips the sign of the first row and column.
fn to_m_delta(c: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let sign = |i: usize| if i == 0 { -1.0 } else { 1.0 };
    std::array::from_fn(|i| std::array::from_fn(|j| sign(i) * sign(j) * c[i][j]))
}

/// Weighted rigid fit of (m, Δ, b(t)) from `init` = (1 − m, Λ^Δ, b) with the noise model (module
/// doc); the reported σ and `covariance_m_delta` come from the model, `crb` is filled.
pub fn weighted_rigid_estimate(
    rates: &RateSeries,
    cfg: &AlignmentConfig,
    init: (f64, Quat, Vec3),
    noise: &RateNoise,
    weighting: NoiseWeighting,
) -> Result<RigidEstimate, CalibError> {
    let sg = cfg.validate()?;
    noise.validate()?;
    let obs = observability(rates, cfg);
    if !obs.rigid_unobservable.is_empty() {
        return Err(unobservable_err(obs.rigid_unobservable.clone(), &obs, "too little rate variation"));
    }
    let n = rates.t.len();
    let knots = bias_knots(&rates.t, cfg.bias_knot_spacing_s);
    let (mut k, mut q, b0) = init;
    let mut beta = vec![b0; knots.len()];
    // Σ at the first estimate: it depends on (k, S) only through k² S Σ₀ Sᵀ, a 1e-3 effect.
    let sigma = residual_covariance(rates, &sg, noise, k, &mat3::transpose(&q.to_dcm()));
    let chol = sigma
        .cholesky()
        .ok_or_else(|| CalibError::Config("rate noise: the residual covariance is not positive definite".into()))?;
    let weight = match weighting {
        NoiseWeighting::Correlated => Weight::Correlated(chol.clone()),
        NoiseWeighting::PerSample => {
            let mut inv = Vec::with_capacity(n);
            for i in 0..n {
                let blk: Mat3 = std::array::from_fn(|a| std::array::from_fn(|b| sigma.get(3 * i + a, 3 * i + b)));
                inv.push(mat3::inverse(&blk).ok_or_else(|| singular(&obs))?);
            }
            Weight::PerSample(inv)
        }
    };
    let mut iterations = 0;
    for _ in 0..GN_MAX_ITER {
        iterations += 1;
        let s = mat3::transpose(&q.to_dcm());
        let (r, jac) = linearise(rates, &knots, k, &s, &beta);
        let wj: Vec<Vec<f64>> = jac.iter().map(|c| weight.apply(c)).collect();
        let nm = gram(&wj, &jac);
        let rhs: Vec<Vec<f64>> = wj.iter().map(|c| vec![c.iter().zip(&r).map(|(u, v)| u * v).sum()]).collect();
        let step = linalg::solve(&nm, &rhs).ok_or_else(|| singular(&obs))?;
        let d: Vec<f64> = step.iter().map(|x| x[0]).collect();
        k += d[0];
        // Λ^Δ_new = exp(δ) ∘ Λ^Δ (see rigid.rs).
        q = Quat::from_rotvec([d[1], d[2], d[3]]).mul(&q).normalized().unwrap_or(q);
        for (j, b) in beta.iter_mut().enumerate() {
            *b = vec3::add(*b, [d[4 + 3 * j], d[5 + 3 * j], d[6 + 3 * j]]);
        }
        if d.iter().fold(0.0_f64, |m, x| m.max(x.abs())) < GN_STEP_TOL {
            break;
        }
    }
    let s = mat3::transpose(&q.to_dcm());
    let (r, jac) = linearise(rates, &knots, k, &s, &beta);
    let np = jac.len();
    let wj: Vec<Vec<f64>> = jac.iter().map(|c| weight.apply(c)).collect();
    let nm_inv = linalg::inverse(&gram(&wj, &jac)).ok_or_else(|| singular(&obs))?;
    // Covariance: (JᵀWJ)⁻¹ for Σ⁻¹ weights, else the sandwich with the model Σ.
    let cov = match weighting {
        NoiseWeighting::Correlated => nm_inv.clone(),
        NoiseWeighting::PerSample => {
            let sw: Vec<Vec<f64>> = wj.iter().map(|c| sigma.mul_vec(c)).collect();
            let mid = gram(&wj, &sw);
            let left: Vec<Vec<f64>> =
                (0..np).map(|a| (0..np).map(|b| (0..np).map(|c| nm_inv[a][c] * mid[c][b]).sum()).collect()).collect();
            (0..np).map(|a| (0..np).map(|b| (0..np).map(|c| left[a][c] * nm_inv[c][b]).sum()).collect()).collect()
        }
    };
    // The white-noise LS figures (s² (JᵀWJ)⁻¹ with the weighted residual variance), diagnostic.
    let wr = weight.apply(&r);
    let s2 = r.iter().zip(&wr).map(|(u, v)| u * v).sum::<f64>() / ((3 * n) as f64 - np as f64).max(1.0);
    // The model check: χ² per degree of freedom of the whitened residuals (≈ 1 when Σ is right).
    let mut white_r = r.clone();
    chol.whiten(&mut white_r);
    let chi2_dof = white_r.iter().map(|x| x * x).sum::<f64>() / ((3 * n) as f64 - np as f64).max(1.0);
    // The pass-mean bias and its variance: b̄ = Σ_j a_j β_j with a_j the time shares of the hats.
    let shares = knot_shares(&knots, &rates.t);
    let bias_mean = beta.iter().zip(&shares).fold([0.0; 3], |acc, (b, a)| vec3::axpy(acc, *a, *b));
    let bias_var: Vec3 = std::array::from_fn(|c| {
        let mut v = 0.0;
        for (i, ai) in shares.iter().enumerate() {
            for (j, aj) in shares.iter().enumerate() {
                v += ai * aj * cov[4 + 3 * i + c][4 + 3 * j + c];
            }
        }
        v
    });
    let sd = |c: &[Vec<f64>], p: usize| c[p][p].max(0.0).sqrt();
    let cov4 = to_m_delta(&block4(&cov));
    // Cramér–Rao bounds of the pass: knots as fitted, and a constant bias.
    let knot_bias = fisher_block(&chol, &jac, &obs)?;
    let one = [bias_mean];
    let (_, jac_c) = linearise(rates, &knots[..1], k, &s, &one);
    let constant_bias = fisher_block(&chol, &jac_c, &obs)?;
    let res2 = (0..3).map(|c| (0..n).map(|i| r[3 * i + c] * r[3 * i + c]).sum::<f64>() / n as f64).collect::<Vec<_>>();
    let q = q.canonical();
    Ok(RigidEstimate {
        calibration: GyroCalibration { scale_error: 1.0 - k, misalignment_rad: q.to_rotvec() },
        misalignment_quaternion: q,
        bias_rad_s: bias_mean,
        samples: n,
        iterations,
        residual_rms_rad_s: [res2[0].sqrt(), res2[1].sqrt(), res2[2].sqrt()],
        covariance_m_delta: cov4,
        scale_error_sigma: sd(&cov, 0),
        misalignment_sigma_rad: [sd(&cov, 1), sd(&cov, 2), sd(&cov, 3)],
        bias_sigma_rad_s: bias_var.map(|v| v.max(0.0).sqrt()),
        sigma_source: SigmaSource::NoiseModel,
        scale_error_sigma_white: (s2 * nm_inv[0][0]).max(0.0).sqrt(),
        misalignment_sigma_white_rad: std::array::from_fn(|c| (s2 * nm_inv[1 + c][1 + c]).max(0.0).sqrt()),
        bias_knots_t_s: knots,
        bias_knots_rad_s: beta,
        noise_chi2_per_dof: Some(chi2_dof),
        crb: Some(CramerRao { constant_bias, knot_bias }),
    })
}

/// Weights a_j with Σ a_j = 1 such that Σ a_j β_j is the mean of b(t) over the sample times.
fn knot_shares(knots: &[f64], t: &[f64]) -> Vec<f64> {
    let mut a = vec![0.0; knots.len()];
    for x in t {
        let (j, wa, wb) = hat(knots, *x);
        a[j] += wa;
        if knots.len() > 1 {
            a[j + 1] += wb;
        }
    }
    let n = t.len().max(1) as f64;
    a.iter().map(|x| x / n).collect()
}
