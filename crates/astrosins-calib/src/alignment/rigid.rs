//! Joint least squares of the rigid model `ω̂^g = (1 − m) S^Δ (ω̂^a − b)` over all samples
//! (7 unknowns: m, Δ, b), by Gauss–Newton from a first estimate.
//!
//! The linear estimator of `M = (1 − m) S^Δ` (9 unknowns + c) leaves the five non-orthogonal
//! degrees of freedom of M free; when the rate spread is anisotropic (the paper's scenario: RMS
//! 3.2, 1.5 and 0.6 °/s along its principal directions) the weak direction's column of M is noisy
//! and leaks into m̂ and Δ̂. Constraining M to a scaled rotation uses what eq. (1) says.
//! Linearisation of the prediction `k S v` (k = 1 − m, v = ω̂^a − b) with the update
//! `S_new = S C(δ)ᵀ ≈ S (I − [δ×])`, i.e. `Λ^Δ_new = exp(δ) ∘ Λ^Δ`: `∂/∂k = S v`,
//! `∂/∂δ = k S [v×]`, `∂/∂b = −k S`.
//! Uncertainties (no noise model): the Newey–West sandwich (Bartlett weights, lags ≤ 4h), reported,
//! and the white `s² N⁻¹` for comparison. With a noise model the fit is [`super::gls`].

use super::gls::CramerRao;
use super::newey_west::bartlett_pairs;
use super::{linalg, observability, unobservable_err, AlignmentConfig, CalibError, RateSeries};
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::{mat3, vec3, Mat3, Quat, Vec3, RAD_PER_DEG};

/// Gauss–Newton iterations at most (the model is nearly linear: 2–3 suffice).
const GN_MAX_ITER: usize = 10;
/// Stop when the parameter step is below this (rad, dimensionless, rad/s alike: all ≪ 1e-12).
const GN_STEP_TOL: f64 = 1e-13;

/// Where the reported uncertainty of a rigid estimate comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SigmaSource {
    /// The sensors' noise model propagated through the fit ([`super::gls`]): consistent with the
    /// errors when the model holds (docs/accuracy-calibration.md).
    NoiseModel,
    /// The data alone: a Newey–West sandwich (Bartlett weights, lags ≤ 4h); conservative (the
    /// differentiated noise is negatively correlated and the weights shrink the negative lags).
    NeweyWest,
}

/// The rigid joint estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidEstimate {
    pub calibration: GyroCalibration,
    pub misalignment_quaternion: Quat,
    /// b̂ [rad/s], A axes (the mean over the pass when the bias is piecewise linear).
    pub bias_rad_s: Vec3,
    pub samples: usize,
    pub iterations: usize,
    /// Residual RMS per gyro axis [rad/s].
    pub residual_rms_rad_s: Vec3,
    /// The reported covariance of (m, Δx, Δy, Δz) [1, rad²] and the reported 1σ of m, Δ [rad] and
    /// b̂ [rad/s] (see `sigma_source`).
    pub covariance_m_delta: [[f64; 4]; 4],
    pub scale_error_sigma: f64,
    pub misalignment_sigma_rad: Vec3,
    pub bias_sigma_rad_s: Vec3,
    pub sigma_source: SigmaSource,
    /// White-noise 1σ (s² N⁻¹, every sample independent), for comparison only.
    pub scale_error_sigma_white: f64,
    pub misalignment_sigma_white_rad: Vec3,
    /// The bias model: knot times [s] and values [rad/s] (one knot: a constant bias), the rate
    /// random walk K of its prior [rad/s/√s] (None: constant bias, no model) and whether K was
    /// learned from the pass.
    pub bias_knots_t_s: Vec<f64>,
    pub bias_knots_rad_s: Vec<Vec3>,
    pub bias_rrw_rad_s_rt_s: Option<f64>,
    pub bias_rrw_learned: bool,
    /// The 68 % likelihood interval of a learned K [rad/s/√s]; its spread of m̂, Δ̂ is in the
    /// reported covariance.
    pub bias_rrw_interval_rad_s_rt_s: Option<(f64, f64)>,
    /// χ² per degree of freedom of the residuals whitened with the noise model (≈ 1 when the
    /// model holds); `None` without a model.
    pub noise_chi2_per_dof: Option<f64>,
    /// Samples whose covariance was scaled up where the data are noisier than the model
    /// ([`super::noise_model::local_inflation`]).
    pub noise_inflated_samples: usize,
    /// The Cramér–Rao bound of the pass under the noise model; `None` without a model.
    pub crb: Option<CramerRao>,
}

/// Rows of the 3×7 Jacobian at one sample and the residual.
fn jacobian(k: f64, s: &Mat3, b: &Vec3, a: &Vec3, g: &Vec3) -> ([[f64; 7]; 3], Vec3) {
    let v = vec3::sub(*a, *b);
    let sv = mat3::mul_vec(s, v);
    let r = vec3::sub(*g, vec3::scale(sv, k));
    // S_new = S C(δ)ᵀ ≈ S (I − [δ×]) ⇒ k S_new v ≈ k S v − k S [δ×] v = k S v + k S [v×] δ.
    let s_vx = mat3::mul(s, &mat3::skew(v));
    let mut j = [[0.0; 7]; 3];
    for i in 0..3 {
        j[i][0] = sv[i];
        for c in 0..3 {
            j[i][1 + c] = k * s_vx[i][c];
            j[i][4 + c] = -k * s[i][c];
        }
    }
    (j, r)
}

/// Joint Gauss–Newton LS of (m, Δ, b) from `init` = (1 − m, Λ^Δ, b), every sample weighted alike.
pub fn rigid_estimate(
    rates: &RateSeries,
    cfg: &AlignmentConfig,
    init: (f64, Quat, Vec3),
) -> Result<RigidEstimate, CalibError> {
    rigid_estimate_weighted(rates, cfg, init, None)
}

/// The same with per-sample weights (1/σ_k², e.g. from [`super::local_noise_weights`]): the
/// weighted LS for rate-dependent noise. The white covariance is then `s² N⁻¹` with
/// `s² = Σ w |r|² / (3n − 7)`, the sandwich uses `g_k = w_k J_kᵀ r_k`.
pub fn rigid_estimate_weighted(
    rates: &RateSeries,
    cfg: &AlignmentConfig,
    init: (f64, Quat, Vec3),
    weights: Option<&[f64]>,
) -> Result<RigidEstimate, CalibError> {
    let n_all = rates.omega_a.len();
    if weights.is_some_and(|w| w.len() != n_all || w.iter().any(|x| !(x.is_finite() && *x > 0.0))) {
        return Err(CalibError::Config(format!("rigid: need {n_all} finite positive weights")));
    }
    let wt = |k: usize| weights.and_then(|w| w.get(k).copied()).unwrap_or(1.0);
    cfg.validate()?;
    let obs = observability(rates, cfg);
    if !obs.rigid_unobservable.is_empty() {
        let reason = format!(
            "{} samples; centred rate spread {:.3e}, {:.3e}, {:.3e} °/s against the threshold {:.3} °/s",
            rates.omega_a.len(),
            obs.all_spread_rad_s[0] / RAD_PER_DEG,
            obs.all_spread_rad_s[1] / RAD_PER_DEG,
            obs.all_spread_rad_s[2] / RAD_PER_DEG,
            cfg.min_rate_spread_rad_s / RAD_PER_DEG
        );
        return Err(unobservable_err(obs.rigid_unobservable.clone(), &obs, &reason));
    }
    let (mut k, mut q, mut b) = init;
    let n = rates.omega_a.len();
    let mut iterations = 0;
    let mut nm = vec![vec![0.0; 7]; 7];
    for _ in 0..GN_MAX_ITER {
        iterations += 1;
        let s = mat3::transpose(&q.to_dcm()); // S^Δ = C(Λ^Δ)ᵀ
        nm = vec![vec![0.0; 7]; 7];
        let mut rhs = vec![vec![0.0; 1]; 7];
        for (idx, (a, g)) in rates.omega_a.iter().zip(&rates.omega_g).enumerate() {
            let (j, r) = jacobian(k, &s, &b, a, g);
            let w = wt(idx);
            for p in 0..7 {
                for qq in 0..7 {
                    nm[p][qq] += w * (0..3).map(|i| j[i][p] * j[i][qq]).sum::<f64>();
                }
                rhs[p][0] += w * (0..3).map(|i| j[i][p] * r[i]).sum::<f64>();
            }
        }
        let step = linalg::solve(&nm, &rhs).ok_or_else(|| {
            unobservable_err(vec![super::Unobservable::Misalignment], &obs, "singular Gauss–Newton normal matrix")
        })?;
        let d: Vec<f64> = step.iter().map(|x| x[0]).collect();
        k += d[0];
        // S_new = S C(δ)ᵀ = C(Λ^Δ)ᵀ C(δ)ᵀ = C(exp(δ) ∘ Λ^Δ)ᵀ... with C(AB) = C(A)C(B):
        // (C(δ) C(Λ^Δ))ᵀ ⇒ Λ^Δ_new = exp(δ) ∘ Λ^Δ.
        q = Quat::from_rotvec([d[1], d[2], d[3]]).mul(&q).normalized().unwrap_or(q);
        b = vec3::add(b, [d[4], d[5], d[6]]);
        let size = d.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        if size < GN_STEP_TOL {
            break;
        }
    }
    // Residuals and covariances at the solution.
    let s = mat3::transpose(&q.to_dcm());
    let mut jr: Vec<([[f64; 7]; 3], Vec3)> = Vec::with_capacity(n);
    let mut res2 = [0.0; 3];
    let mut wres2 = 0.0;
    for (idx, (a, g)) in rates.omega_a.iter().zip(&rates.omega_g).enumerate() {
        let (j, r) = jacobian(k, &s, &b, a, g);
        res2 = vec3::add(res2, [r[0] * r[0], r[1] * r[1], r[2] * r[2]]);
        wres2 += wt(idx) * vec3::norm2(r);
        jr.push((j, vec3::scale(r, wt(idx))));
    }
    let nm_inv = linalg::inverse(&nm).ok_or_else(|| {
        unobservable_err(vec![super::Unobservable::Misalignment], &obs, "singular Gauss–Newton normal matrix")
    })?;
    let s2 = wres2 / ((3 * n) as f64 - 7.0).max(1.0);
    // Newey–West middle: Σ_{k ≤ l, lag ≤ L} w_L (g_k g_lᵀ + g_l g_kᵀ) with g_k = J_kᵀ r_k (once for k = l).
    let lag_max = 4 * cfg.sg_half_window;
    let gk: Vec<[f64; 7]> =
        jr.iter().map(|(j, r)| std::array::from_fn(|p| (0..3).map(|i| j[i][p] * r[i]).sum::<f64>())).collect();
    // Only the diagonal of N⁻¹ mid N⁻¹ is needed: with h_k = N⁻¹ g_k it is Σ w h_k[p] h_l[p].
    let hk: Vec<[f64; 7]> =
        gk.iter().map(|g| std::array::from_fn(|p| (0..7).map(|a| nm_inv[p][a] * g[a]).sum::<f64>())).collect();
    // The (m, Δ) block in full and the bias variances.
    let mut hac = [[0.0_f64; 7]; 7];
    bartlett_pairs(&rates.t, rates.to_s, lag_max, |pw| {
        for p in 0..7 {
            for c in 0..7 {
                if p == c || (p < 4 && c < 4) {
                    hac[p][c] += 0.5 * pw.weight * (hk[pw.k][p] * hk[pw.l][c] + hk[pw.l][p] * hk[pw.k][c]);
                }
            }
        }
    });
    let sd_w = |p: usize| (s2 * nm_inv[p][p]).max(0.0).sqrt();
    let sd_h = |p: usize| hac[p][p].max(0.0).sqrt();
    // (k, δ) → (m, Δ): m = 1 − k flips the sign of row and column 0.
    let sign = |i: usize| if i == 0 { -1.0 } else { 1.0 };
    let covariance_m_delta = std::array::from_fn(|i| std::array::from_fn(|j| sign(i) * sign(j) * hac[i][j]));
    let q = q.canonical();
    Ok(RigidEstimate {
        calibration: GyroCalibration { scale_error: 1.0 - k, misalignment_rad: q.to_rotvec() },
        misalignment_quaternion: q,
        bias_rad_s: b,
        samples: n,
        iterations,
        residual_rms_rad_s: res2.map(|x| (x / n as f64).sqrt()),
        covariance_m_delta,
        scale_error_sigma: sd_h(0),
        misalignment_sigma_rad: [sd_h(1), sd_h(2), sd_h(3)],
        bias_sigma_rad_s: [sd_h(4), sd_h(5), sd_h(6)],
        sigma_source: SigmaSource::NeweyWest,
        scale_error_sigma_white: sd_w(0),
        misalignment_sigma_white_rad: [sd_w(1), sd_w(2), sd_w(3)],
        bias_knots_t_s: vec![rates.t.first().copied().unwrap_or(0.0)],
        bias_knots_rad_s: vec![b],
        noise_chi2_per_dof: None,
        noise_inflated_samples: 0,
        bias_rrw_rad_s_rt_s: None,
        bias_rrw_learned: false,
        bias_rrw_interval_rad_s_rt_s: None,
        crb: None,
    })
}
