//! The joint linear least-squares estimator `ω̂^g = M ω̂^a + c` (12 unknowns), with white-noise and
//! Newey–West (window-correlated) covariances.

// Small dense-matrix loops read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use super::newey_west::{bartlett_pairs, bartlett_weight};
use super::{
    linalg, observability, rotation_to_calibration, unobservable_err, AlignmentConfig, CalibError, RateSeries,
    Unobservable,
};
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::{mat3, vec3, Mat3, Quat, Vec3, RAD_PER_DEG};

/// The joint least-squares estimator ω̂^g = M ω̂^a + c.
#[derive(Clone, Debug, PartialEq)]
pub struct JointEstimate {
    pub calibration: GyroCalibration,
    pub misalignment_quaternion: Quat,
    /// M = (1 − m) S^Δ.
    pub matrix: Mat3,
    /// c = −M b^g [rad/s], gyro axes.
    pub offset_rad_s: Vec3,
    /// b̂ = −M⁻¹ c [rad/s], A axes.
    pub bias_rad_s: Vec3,
    /// Samples used.
    pub samples: usize,
    /// Residual RMS per gyro axis [rad/s].
    pub residual_rms_rad_s: Vec3,
    /// 1σ of m̂, Δ̂ [rad], b̂ [rad/s] from the LS covariance scaled by the residual variance
    /// (white-noise assumption).
    pub scale_error_sigma: f64,
    pub misalignment_sigma_rad: Vec3,
    pub bias_sigma_rad_s: Vec3,
    /// The same 1σ from the Newey–West sandwich covariance that allows for the residuals'
    /// correlation over the filter window. The SG-differentiated noise is negatively correlated:
    /// on the paper-like scenario the white figures are ≈3× the observed scatter, these ≈1.7×
    /// (still conservative; see docs/calibration.md).
    pub scale_error_sigma_corr: f64,
    pub misalignment_sigma_corr_rad: Vec3,
    pub bias_sigma_corr_rad_s: Vec3,
    /// Symmetric non-orthogonal residual `P − (1 − m̂) I` of the polar decomposition M = S^Δ P.
    pub nonorthogonal: Mat3,
    /// Largest |element| of `nonorthogonal`.
    pub nonorthogonal_max: f64,
}

/// Joint linear least squares `ω̂^g = M ω̂^a + c` over all samples (12 unknowns: three
/// regressions sharing the regressor `[ω̂^a − ω̄^a, 1]`, centred for conditioning).
pub fn joint_estimate(rates: &RateSeries, cfg: &AlignmentConfig) -> Result<JointEstimate, CalibError> {
    cfg.validate()?;
    let obs = observability(rates, cfg);
    if !obs.joint_unobservable.is_empty() {
        let reason = format!(
            "{} samples; centred rate spread {:.3e}, {:.3e}, {:.3e} °/s against the threshold {:.3} °/s",
            rates.omega_a.len(),
            obs.all_spread_rad_s[0] / RAD_PER_DEG,
            obs.all_spread_rad_s[1] / RAD_PER_DEG,
            obs.all_spread_rad_s[2] / RAD_PER_DEG,
            cfg.min_rate_spread_rad_s / RAD_PER_DEG
        );
        return Err(unobservable_err(obs.joint_unobservable.clone(), &obs, &reason));
    }
    let n = rates.omega_a.len();
    let nf = n as f64;
    let mean_a = rates.omega_a.iter().fold([0.0; 3], |a, v| vec3::add(a, *v)).map(|x| x / nf);
    // Normal matrix of the centred regressor: block-diagonal (3×3 scatter, n).
    let mut nm = [[0.0; 3]; 3];
    let mut rhs = [[0.0; 3]; 3]; // rhs[i] = Σ (ω^a − ω̄) ω^g_i
    let mut mean_g = [0.0; 3];
    for (a, g) in rates.omega_a.iter().zip(&rates.omega_g) {
        let d = vec3::sub(*a, mean_a);
        nm = mat3::add(&nm, &mat3::outer(d, d));
        for (r, gi) in rhs.iter_mut().zip(g) {
            *r = vec3::axpy(*r, *gi, d);
        }
        mean_g = vec3::axpy(mean_g, 1.0 / nf, *g);
    }
    let nm_inv = mat3::inverse(&nm).ok_or_else(|| {
        unobservable_err(vec![Unobservable::JointMatrixAlong(obs.all_directions[2])], &obs, "singular normal matrix")
    })?;
    let mut m = [[0.0; 3]; 3];
    for (row, r) in m.iter_mut().zip(&rhs) {
        *row = mat3::mul_vec(&nm_inv, *r);
    }
    // c' = ḡ (intercept of the centred regression); c = c' − M ω̄^a.
    let c = vec3::sub(mean_g, mat3::mul_vec(&m, mean_a));
    let mut res2 = [0.0; 3];
    for (a, g) in rates.omega_a.iter().zip(&rates.omega_g) {
        let r = vec3::sub(*g, vec3::add(mat3::mul_vec(&m, *a), c));
        res2 = vec3::add(res2, [r[0] * r[0], r[1] * r[1], r[2] * r[2]]);
    }
    let dof = (nf - 4.0).max(1.0);
    let s2 = res2.map(|x| x / dof);
    // Cov(M_i·) = s_i² N⁻¹; Var(c'_i) = s_i²/n; Var(c_i) = s_i²/n + ω̄ᵀ Cov(M_i·) ω̄.
    let (r, p) = linalg::polar(&m).ok_or_else(|| {
        unobservable_err(vec![Unobservable::Misalignment], &obs, "M is not orientation-preserving (det M ≤ 0)")
    })?;
    let scale = (p[0][0] + p[1][1] + p[2][2]) / 3.0;
    let (calibration, q) = rotation_to_calibration(&r, scale);
    let mut nonorth = p;
    for (i, row) in nonorth.iter_mut().enumerate() {
        row[i] -= scale;
    }
    let nonorthogonal_max = nonorth.iter().flatten().fold(0.0_f64, |a, x| a.max(x.abs()));
    // Covariance of (M_i·, c_i) for each gyro axis i: the white-noise LS covariance s_i² N⁻¹ and
    // the sandwich N⁻¹ (Σ_L w_L γ_i(L) Q_L) N⁻¹ that allows for the correlation of the residuals
    // over the filter window (the SG output is a moving average of the input noise).
    let (white, hac) = joint_covariances(rates, &mean_a, &m, &c, &nm_inv, &s2, cfg.sg_half_window);
    // Small-angle extraction for the uncertainties: 1 − m ≈ tr M / 3; M ≈ (1 − m)(I − [Δ×]) gives
    // Δx = (M23 − M32)/2, Δy = (M31 − M13)/2, Δz = (M12 − M21)/2 (divided by 1 − m).
    let sig = |cov: &[[[f64; 4]; 4]; 3]| {
        let var_m = |i: usize, j: usize| cov[i][j][j].max(0.0);
        let sm = ((var_m(0, 0) + var_m(1, 1) + var_m(2, 2)) / 9.0).sqrt();
        let half = |a: f64, b: f64| 0.5 * (a + b).sqrt() / scale;
        let sd = [half(var_m(1, 2), var_m(2, 1)), half(var_m(2, 0), var_m(0, 2)), half(var_m(0, 1), var_m(1, 0))];
        let var_c: Vec3 = std::array::from_fn(|i| cov[i][3][3].max(0.0));
        (sm, sd, var_c)
    };
    let (scale_error_sigma, misalignment_sigma_rad, var_c) = sig(&white);
    let (scale_error_sigma_corr, misalignment_sigma_corr_rad, var_c_corr) = sig(&hac);
    let m_inv = mat3::inverse(&m).unwrap_or(mat3::IDENTITY);
    let bias = vec3::scale(mat3::mul_vec(&m_inv, c), -1.0);
    // Var(b̂) ≈ M⁻¹ diag(Var c) M⁻ᵀ (diagonal).
    let bsig = |vc: &Vec3| -> Vec3 {
        std::array::from_fn(|i| (0..3).map(|j| m_inv[i][j] * m_inv[i][j] * vc[j]).sum::<f64>().sqrt())
    };
    let (bias_sigma_rad_s, bias_sigma_corr_rad_s) = (bsig(&var_c), bsig(&var_c_corr));
    Ok(JointEstimate {
        calibration,
        misalignment_quaternion: q,
        matrix: m,
        offset_rad_s: c,
        bias_rad_s: bias,
        samples: n,
        residual_rms_rad_s: res2.map(|x| (x / nf).sqrt()),
        scale_error_sigma,
        misalignment_sigma_rad,
        bias_sigma_rad_s,
        scale_error_sigma_corr,
        misalignment_sigma_corr_rad,
        bias_sigma_corr_rad_s,
        nonorthogonal: nonorth,
        nonorthogonal_max,
    })
}

/// One 4×4 covariance of (M_i0, M_i1, M_i2, c_i) per gyro axis i.
type AxisCovariances = [[[f64; 4]; 4]; 3];

/// White-noise and window-correlated covariances of (M_i·, c_i), i = gyro axis, in the
/// uncentred parameters (4×4 per axis: M_i0, M_i1, M_i2, c_i).
#[allow(clippy::too_many_arguments)]
fn joint_covariances(
    rates: &RateSeries,
    mean_a: &Vec3,
    m: &Mat3,
    c: &Vec3,
    nm_inv: &Mat3,
    s2: &Vec3,
    half_window: usize,
) -> (AxisCovariances, AxisCovariances) {
    let n = rates.omega_a.len();
    let nf = n as f64;
    // Centred regressor x = [ω^a − ω̄, 1]; N⁻¹ is block-diagonal (nm_inv, 1/n).
    let x: Vec<[f64; 4]> = rates
        .omega_a
        .iter()
        .map(|a| {
            let d = vec3::sub(*a, *mean_a);
            [d[0], d[1], d[2], 1.0]
        })
        .collect();
    let ninv = |v: &[f64; 4]| -> [f64; 4] {
        let d = mat3::mul_vec(nm_inv, [v[0], v[1], v[2]]);
        [d[0], d[1], d[2], v[3] / nf]
    };
    let resid: Vec<Vec3> = rates
        .omega_a
        .iter()
        .zip(&rates.omega_g)
        .map(|(a, g)| vec3::sub(*g, vec3::add(mat3::mul_vec(m, *a), *c)))
        .collect();
    // Newey–West (1987, Econometrica 55(3)) Bartlett weights 1 − L/(L_max + 1) keep the estimate
    // positive semi-definite; L_max = 2 × the window length 2h covers the filter's correlation.
    let lag_max = 4 * half_window;
    // Q_L = Σ over pairs (k, l = k + L samples apart in time) of x_k x_lᵀ + x_l x_kᵀ, and γ_i(L).
    let mut q = vec![[[0.0; 4]; 4]; lag_max + 1];
    let mut gamma = vec![[0.0; 3]; lag_max + 1];
    bartlett_pairs(&rates.t, rates.to_s, lag_max, |p| {
        let (k, l, lag) = (p.k, p.l, p.lag);
        for a in 0..4 {
            for b in 0..4 {
                let v = x[k][a] * x[l][b] + if l != k { x[l][a] * x[k][b] } else { 0.0 };
                q[lag][a][b] += v;
            }
        }
        for i in 0..3 {
            gamma[lag][i] += resid[k][i] * resid[l][i] / nf;
        }
    });
    let mut white = [[[0.0; 4]; 4]; 3];
    let mut hac = [[[0.0; 4]; 4]; 3];
    for i in 0..3 {
        // White: s_i² N⁻¹ in centred parameters.
        let mut mid = [[0.0; 4]; 4];
        for (lag, ql) in q.iter().enumerate() {
            for a in 0..4 {
                for b in 0..4 {
                    let wk = bartlett_weight(lag, lag_max);
                    mid[a][b] += wk * gamma[lag][i] * ql[a][b];
                }
            }
        }
        let mut cw = [[0.0; 4]; 4];
        let mut ch = [[0.0; 4]; 4];
        // N⁻¹ · mid · N⁻¹ column by column.
        let mut tmp = [[0.0; 4]; 4];
        for b in 0..4 {
            let col = ninv(&[mid[0][b], mid[1][b], mid[2][b], mid[3][b]]);
            for a in 0..4 {
                tmp[a][b] = col[a];
            }
        }
        for a in 0..4 {
            let row = ninv(&tmp[a]);
            ch[a] = row;
            let e: [f64; 4] = std::array::from_fn(|j| f64::from(u8::from(j == a)));
            let w = ninv(&e);
            cw[a] = w.map(|v| v * s2[i]);
        }
        // Uncentred intercept c = c' − M_i· ω̄ = gᵀ (M_i·, c'), g = (−ω̄, 1): Cov ← J Cov Jᵀ.
        for cov in [&mut cw, &mut ch] {
            let g = [-mean_a[0], -mean_a[1], -mean_a[2], 1.0];
            // J maps centred (M, c') to (M, c): rows 0..3 identity, row 3 = g.
            let jac = |r: usize| -> [f64; 4] {
                if r < 3 {
                    std::array::from_fn(|j| f64::from(u8::from(j == r)))
                } else {
                    g
                }
            };
            let old = *cov;
            for r in 0..4 {
                for s in 0..4 {
                    let (jr, js) = (jac(r), jac(s));
                    cov[r][s] = (0..4).map(|a| (0..4).map(|b| jr[a] * old[a][b] * js[b]).sum::<f64>()).sum();
                }
            }
        }
        white[i] = cw;
        hac[i] = ch;
    }
    (white, hac)
}
