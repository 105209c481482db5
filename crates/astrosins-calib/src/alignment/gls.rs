//! The rigid model weighted by the learned noise: generalised least squares of
//! `ω̂^g = (1 − m) S^Δ (ω̂^a − b(t))` with the residual covariance Σ of [`super::noise_model`], the bias
//! a random walk ([`super::bias_walk`]), and the Cramér–Rao bound of the same pass.
//!
//! **Weights.** [`NoiseWeighting::Correlated`]: W = Σ⁻¹ through the band Cholesky factor
//! (`Σ = L Lᵀ`, whitened Jacobian `L⁻¹J`), the best linear unbiased estimate when the model holds;
//! with the bias prior Q its covariance `(JᵀΣ⁻¹J + Q)⁻¹` is the Cramér–Rao bound of the linearised
//! Gaussian model (Kay, *Fundamentals of Statistical Signal Processing: Estimation Theory*, 1993,
//! eq. 3.31 and Thm. 4.1; the Bayesian bound for the random-walk part, Van Trees 1968, eq. 2.288).
//! [`NoiseWeighting::PerSample`]: W = blockdiag(Σ_kk⁻¹), each sample weighted by its own 3×3
//! variance only; covariance the sandwich `A⁻¹ (JᵀWΣWJ + Q) A⁻¹`, A = JᵀWJ + Q.
//! Linearisation as in [`super::rigid`]: `∂/∂k = S v`, `∂/∂δ = k S [v×]`, `∂/∂β_j = −k S φ_j(t)`.

// Small dense-matrix loops read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use super::banded::{BandCholesky, BandMatrix};
use super::bias_walk::{
    bias_at, bias_knots, hat, knot_shares, learn_walk, step_with, walk_interval, walk_precision, Linearisation,
};
use super::noise_model::{local_inflation, residual_covariance, RateNoise};
use super::rigid::{RigidEstimate, SigmaSource};
use super::{linalg, observability, unobservable_err, AlignmentConfig, CalibError, RateSeries, Unobservable};
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::{mat3, vec3, Mat3, Quat, Vec3, RAD_PER_ARCSEC};

/// Gauss–Newton iterations at most and the step that ends them (as in [`super::rigid`]).
const GN_MAX_ITER: usize = 10;
const GN_STEP_TOL: f64 = 1e-13;
/// The random walk the first fit linearises at when K is to be learned: 0.001″/s/√s, between the
/// paper's constant bias and the agile scenario's 0.002″/s/√s (the learned K replaces it).
const START_RRW_RAD_S_RT_S: f64 = 1e-3 * RAD_PER_ARCSEC;

/// How the weighted rigid fit uses the noise model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NoiseWeighting {
    /// Each sample by the inverse of its own 3×3 covariance (no correlation between samples).
    PerSample,
    /// The full banded covariance (correlation of the SG-differentiated noise included).
    Correlated,
}

/// The Cramér–Rao bound of (m, Δ) for the pass, the (m, Δ) block of `(JᵀΣ⁻¹J + Q)⁻¹`: with a
/// constant bias (Q = 0, one knot) and with the bias random walk of the fit (order m, Δx, Δy, Δz;
/// 1, rad²).
#[derive(Clone, Debug, PartialEq)]
pub struct CramerRao {
    pub constant_bias: [[f64; 4]; 4],
    pub bias_random_walk: [[f64; 4]; 4],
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

/// Σ⁻¹ applied to every column.
fn solve_columns(chol: &BandCholesky, jac: &[Vec<f64>]) -> Vec<Vec<f64>> {
    jac.iter().map(|c| chol.solve(c)).collect()
}

fn add(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    a.iter().zip(b).map(|(x, y)| x.iter().zip(y).map(|(u, v)| u + v).collect()).collect()
}

fn matmul(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let (n, m, p) = (a.len(), b.len(), b.first().map_or(0, Vec::len));
    (0..n).map(|i| (0..p).map(|j| (0..m).map(|k| a[i][k] * b[k][j]).sum()).collect()).collect()
}

/// `(JᵀΣ⁻¹J + Q)⁻¹`, its (m, Δ) block (k → m flips the sign of row and column 0).
fn bound_block(
    chol: &BandCholesky,
    jac: &[Vec<f64>],
    prior: &[Vec<f64>],
    obs: &super::Observability,
) -> Result<[[f64; 4]; 4], CalibError> {
    let info = add(&gram(jac, &solve_columns(chol, jac)), prior);
    let inv = linalg::inverse(&info).ok_or_else(|| singular(obs))?;
    Ok(to_m_delta(&block4(&inv)))
}

/// Covariance of (k, δ) → of (m, Δ): m = 1 − k flips the sign of the first row and column.
fn to_m_delta(c: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let sign = |i: usize| if i == 0 { -1.0 } else { 1.0 };
    std::array::from_fn(|i| std::array::from_fn(|j| sign(i) * sign(j) * c[i][j]))
}

/// The parameters of the weighted fit: k = 1 − m, Λ^Δ, the knot values of the bias.
#[derive(Clone, Debug)]
struct Params {
    k: f64,
    q: Quat,
    beta: Vec<Vec3>,
}

impl Params {
    fn flat(&self) -> Vec<f64> {
        let mut x = vec![0.0; 4];
        x.extend(self.beta.iter().flatten());
        x
    }
}

/// Gauss–Newton on `|r − JΔ|²_W + (x + Δ)ᵀ Q (x + Δ)` with the weights of `sigma`; returns the
/// parameters, the iterations, the band factor of `sigma` and the weights.
fn gauss_newton(
    rates: &RateSeries,
    knots: &[f64],
    start: Params,
    sigma: &BandMatrix,
    prior: &[Vec<f64>],
    weighting: NoiseWeighting,
    obs: &super::Observability,
) -> Result<(Params, usize, BandCholesky, Weight), CalibError> {
    let n = rates.t.len();
    let chol = sigma
        .cholesky()
        .ok_or_else(|| CalibError::Config("rate noise: the residual covariance is not positive definite".into()))?;
    let weight = match weighting {
        NoiseWeighting::Correlated => Weight::Correlated(chol.clone()),
        NoiseWeighting::PerSample => {
            let mut inv = Vec::with_capacity(n);
            for i in 0..n {
                let blk: Mat3 = std::array::from_fn(|a| std::array::from_fn(|b| sigma.get(3 * i + a, 3 * i + b)));
                inv.push(mat3::inverse(&blk).ok_or_else(|| singular(obs))?);
            }
            Weight::PerSample(inv)
        }
    };
    let mut p = start;
    let mut iterations = 0;
    for _ in 0..GN_MAX_ITER {
        iterations += 1;
        let (r, jac) = linearise(rates, knots, p.k, &mat3::transpose(&p.q.to_dcm()), &p.beta);
        let wj: Vec<Vec<f64>> = jac.iter().map(|c| weight.apply(c)).collect();
        let nm = add(&gram(&wj, &jac), prior);
        let x = p.flat();
        let rhs: Vec<Vec<f64>> = wj
            .iter()
            .zip(prior)
            .map(|(c, qrow)| {
                vec![
                    c.iter().zip(&r).map(|(u, v)| u * v).sum::<f64>()
                        - qrow.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>(),
                ]
            })
            .collect();
        let step = linalg::solve(&nm, &rhs).ok_or_else(|| singular(obs))?;
        let d: Vec<f64> = step.iter().map(|x| x[0]).collect();
        p.k += d[0];
        // Λ^Δ_new = exp(δ) ∘ Λ^Δ (see rigid.rs).
        p.q = Quat::from_rotvec([d[1], d[2], d[3]]).mul(&p.q).normalized().unwrap_or(p.q);
        for (j, b) in p.beta.iter_mut().enumerate() {
            *b = vec3::add(*b, [d[4 + 3 * j], d[5 + 3 * j], d[6 + 3 * j]]);
        }
        if d.iter().fold(0.0_f64, |m, x| m.max(x.abs())) < GN_STEP_TOL {
            break;
        }
    }
    Ok((p, iterations, chol, weight))
}

/// The restricted-likelihood inputs at `p` (Σ⁻¹ weights whatever the fit's weighting).
fn linearisation(rates: &RateSeries, knots: &[f64], p: &Params, chol: &BandCholesky) -> Linearisation {
    let (r, jac) = linearise(rates, knots, p.k, &mat3::transpose(&p.q.to_dcm()), &p.beta);
    let wr = chol.solve(&r);
    Linearisation {
        normal: gram(&jac, &solve_columns(chol, &jac)),
        gradient: jac.iter().map(|c| c.iter().zip(&wr).map(|(u, v)| u * v).sum()).collect(),
        rwr: r.iter().zip(&wr).map(|(u, v)| u * v).sum(),
        x0: p.flat(),
        offset: 4,
    }
}

/// Weighted rigid fit of (m, Δ, b(t)) from `init` = (1 − m, Λ^Δ, b) with the noise model (module
/// doc): the bias a random walk on knots every `cfg.bias_knot_spacing_s` with the noise's K (learned
/// from the pass when it has none; K = 0: a constant bias); stretches noisier than the model scaled
/// ([`local_inflation`]). The reported σ and `covariance_m_delta` come from the model; `crb` is filled.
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
    let knots = if noise.gyro_rrw2_rad2_s3 == Some(0.0) {
        vec![rates.t.first().copied().unwrap_or(0.0)]
    } else {
        bias_knots(&rates.t, cfg.bias_knot_spacing_s)
    };
    let np = 4 + 3 * knots.len();
    let prior_for = |k2: f64| {
        if knots.len() > 1 {
            walk_precision(&knots, k2, np, 4)
        } else {
            vec![vec![0.0; np]; np]
        }
    };
    let mut k2 = noise.gyro_rrw2_rad2_s3.unwrap_or(START_RRW_RAD_S_RT_S * START_RRW_RAD_S_RT_S);
    let (k0, q0, b0) = init;
    // Σ at the first estimate: it depends on (k, S) only through k² S Σ₀ Sᵀ, a 1e-3 effect.
    let mut sigma = residual_covariance(rates, &sg, noise, k0, &mat3::transpose(&q0.to_dcm()));
    let start = Params { k: k0, q: q0, beta: vec![b0; knots.len()] };
    let (mut p, _, mut chol, _) = gauss_newton(rates, &knots, start, &sigma, &prior_for(k2), weighting, &obs)?;
    // Stretches noisier than the model (a head out): their covariance scaled.
    let (r, _) = linearise(rates, &knots, p.k, &mat3::transpose(&p.q.to_dcm()), &p.beta);
    let factors = local_inflation(&r, &sigma);
    let inflated = factors.iter().filter(|f| **f > 1.0).count();
    if inflated > 0 {
        let d: Vec<f64> = factors.iter().flat_map(|f| [f.sqrt(); 3]).collect();
        sigma = sigma.scaled(&d);
        chol = sigma.cholesky().ok_or_else(|| singular(&obs))?;
    }
    let learned = noise.gyro_rrw2_rad2_s3.is_none() && knots.len() > 1;
    if learned {
        k2 = learn_walk(&linearisation(rates, &knots, &p, &chol), &knots);
    }
    let prior = prior_for(k2);
    let (fit, iterations, chol, weight) = gauss_newton(rates, &knots, p, &sigma, &prior, weighting, &obs)?;
    p = fit;
    let s = mat3::transpose(&p.q.to_dcm());
    let (r, jac) = linearise(rates, &knots, p.k, &s, &p.beta);
    let wj: Vec<Vec<f64>> = jac.iter().map(|c| weight.apply(c)).collect();
    let a_inv = linalg::inverse(&add(&gram(&wj, &jac), &prior)).ok_or_else(|| singular(&obs))?;
    // Covariance: A⁻¹ for Σ⁻¹ weights, else the sandwich A⁻¹ (JᵀWΣWJ + Q) A⁻¹ with the model Σ.
    let cov = match weighting {
        NoiseWeighting::Correlated => a_inv.clone(),
        NoiseWeighting::PerSample => {
            let sw: Vec<Vec<f64>> = wj.iter().map(|c| sigma.mul_vec(c)).collect();
            matmul(&matmul(&a_inv, &add(&gram(&wj, &sw), &prior)), &a_inv)
        }
    };
    let dof = ((3 * n) as f64 - np as f64).max(1.0);
    // The white-noise LS figures (s² A⁻¹ with the weighted residual variance), diagnostic.
    let s2 = r.iter().zip(&weight.apply(&r)).map(|(u, v)| u * v).sum::<f64>() / dof;
    // The model check: χ² per degree of freedom of the whitened residuals (≈ 1 when Σ is right).
    let mut white_r = r.clone();
    chol.whiten(&mut white_r);
    let chi2_dof = white_r.iter().map(|x| x * x).sum::<f64>() / dof;
    // Residuals noisier than the model throughout: the covariance scaled by χ²/dof when above 1
    // (Birge 1932, Phys. Rev. 40; the Particle Data Group's scale factor, PDG Review, Introduction
    // §5.2.2). A right model leaves χ²/dof within ±√(2/dof) (±2 % here) of 1.
    let birge = chi2_dof.max(1.0);
    let mut cov: Vec<Vec<f64>> = cov.iter().map(|row| row.iter().map(|x| x * birge).collect()).collect();
    // A learned K is uncertain: the spread of (k, δ) across its likelihood interval is added
    // ((θ(K_hi) − θ(K_lo))/2 as one more 1σ direction).
    let mut rrw_interval = None;
    if learned {
        let lin = linearisation(rates, &knots, &p, &chol);
        let (lo, hi) = walk_interval(&lin, &knots, k2);
        if let (Some(a), Some(b)) = (step_with(&lin, &knots, lo), step_with(&lin, &knots, hi)) {
            let s: Vec<f64> = (0..np).map(|i| 0.5 * (b[i] - a[i])).collect();
            for i in 0..np {
                for j in 0..np {
                    cov[i][j] += s[i] * s[j];
                }
            }
        }
        rrw_interval = Some((lo.sqrt(), hi.sqrt()));
    }
    // The pass-mean bias and its variance: b̄ = Σ_j a_j β_j with a_j the time shares of the hats.
    let shares = knot_shares(&knots, &rates.t);
    let bias_mean = p.beta.iter().zip(&shares).fold([0.0; 3], |acc, (b, a)| vec3::axpy(acc, *a, *b));
    let bias_var: Vec3 = std::array::from_fn(|c| {
        let mut v = 0.0;
        for (i, ai) in shares.iter().enumerate() {
            for (j, aj) in shares.iter().enumerate() {
                v += ai * aj * cov[4 + 3 * i + c][4 + 3 * j + c];
            }
        }
        v
    });
    let sd = |c: &[Vec<f64>], i: usize| c[i][i].max(0.0).sqrt();
    // Cramér–Rao bounds of the pass: the bias random walk of the fit, and a constant bias.
    let bias_random_walk = bound_block(&chol, &jac, &prior, &obs)?;
    let (_, jac_c) = linearise(rates, &knots[..1], p.k, &s, &[bias_mean]);
    let constant_bias = bound_block(&chol, &jac_c, &vec![vec![0.0; 7]; 7], &obs)?;
    let res2: Vec<f64> = (0..3).map(|c| (0..n).map(|i| r[3 * i + c] * r[3 * i + c]).sum::<f64>() / n as f64).collect();
    let q = p.q.canonical();
    Ok(RigidEstimate {
        calibration: GyroCalibration { scale_error: 1.0 - p.k, misalignment_rad: q.to_rotvec() },
        misalignment_quaternion: q,
        bias_rad_s: bias_mean,
        samples: n,
        iterations,
        residual_rms_rad_s: [res2[0].sqrt(), res2[1].sqrt(), res2[2].sqrt()],
        covariance_m_delta: to_m_delta(&block4(&cov)),
        scale_error_sigma: sd(&cov, 0),
        misalignment_sigma_rad: [sd(&cov, 1), sd(&cov, 2), sd(&cov, 3)],
        bias_sigma_rad_s: bias_var.map(|v| v.max(0.0).sqrt()),
        sigma_source: SigmaSource::NoiseModel,
        scale_error_sigma_white: (s2 * a_inv[0][0]).max(0.0).sqrt(),
        misalignment_sigma_white_rad: std::array::from_fn(|c| (s2 * a_inv[1 + c][1 + c]).max(0.0).sqrt()),
        bias_knots_t_s: knots,
        bias_knots_rad_s: p.beta,
        bias_rrw_rad_s_rt_s: Some(k2.sqrt()),
        bias_rrw_learned: learned,
        bias_rrw_interval_rad_s_rt_s: rrw_interval,
        noise_chi2_per_dof: Some(chi2_dof),
        noise_inflated_samples: inflated,
        crb: Some(CramerRao { constant_bias, bias_random_walk }),
    })
}
