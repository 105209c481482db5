//! Do the star-minus-gyro residuals grow with the body rotation? The check of a missing gyro
//! calibration that the run report makes on every pass.
//!
//! **Residual.** For consecutive samples k−1, k of one head, measured `M = Λ ∘ exp(n)` and the gyro
//! rotation R between their instants ([`GyroTrack`]; increments corrected with the calibration
//! given), `e_k = log((M_{k−1} ∘ R)~ ∘ M_k)` (body axes at t_k; the first difference of
//! [`crate::star_noise`]). With the gyro of eq. (1), `i = (1 − m) S^Δ ∫(ω − b) dt`, S^Δ ≈ I − [Δ×],
//! a residual scale error m and misalignment Δ leave, to first order in m, Δ,
//! `e_k ≈ (m I + [Δ×]) θ_k + b T_k + n_k − A_k n_{k−1} − w_k` with θ_k = rotvec(R) the gyro rotation
//! over the pair (paper §8: the same model the calibration solves). So the least-squares line
//! `e = c + A θ` (per axis: intercept c = b·T and three slopes) has A = m I + [Δ×] + (other
//! first-order gyro matrix errors), and A = 0 on a calibrated gyro.
//!
//! **Significance.** The Wald statistic of A = 0 is the sum over the three axes of the drop in the
//! residual sum of squares from the intercept-only model to the full one, over the residual variance
//! (Seber & Lee, *Linear Regression Analysis* (2003), §4.3, eq. 4.13): χ²(9) under A = 0 for white
//! residuals. The star noise makes e an MA(1) series (correlation −½ between neighbours): its
//! contribution to a slowly varying regressor's sum telescopes, so the white-noise variance
//! overstates the slopes' variance and the statistic errs small — conservative. **Robust**: pairs
//! whose residual exceeds [`CLIP_SIGMA`] robust σ (1.4826·MAD) on an axis are left out, iterated.
//!
//! **Size.** The rate-induced residual |A θ_k| of each pair; its 95th percentile over the pass says
//! how large the error is where the body turns fastest.

use crate::star_noise::GyroTrack;
use crate::stats::solve_spd;
use astrosins_core::math::{mat3, vec3, Mat3, Quat, Vec3};

/// Residuals beyond this many robust σ on an axis are left out of the fit (outliers).
pub const CLIP_SIGMA: f64 = 5.0;
/// Pairs further apart than this multiple of the median spacing are not used (a gap: the gyro
/// rotation over it is long, and a star outage is no pair).
pub const MAX_SPACING_FACTOR: f64 = 1.5;
/// The clip is iterated at most this many times.
const MAX_ITER: usize = 20;
/// MAD → σ for Gaussian data.
const MAD_TO_SIGMA: f64 = 1.4826;

/// One pair of consecutive AS samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pair {
    /// Instant of the later sample [s].
    pub t_s: f64,
    /// Star-minus-gyro residual e_k [rad], body axes at t_s.
    pub e_rad: Vec3,
    /// Gyro rotation vector θ_k over the pair [rad].
    pub theta_rad: Vec3,
}

/// The residuals of one head's samples (`t`, `q`: the valid rows of that head in time order).
/// Pairs outside the gyro span, with a non-unit quaternion or further apart than
/// [`MAX_SPACING_FACTOR`] times the median spacing are skipped.
#[must_use]
pub fn pair_residuals(track: &GyroTrack, t: &[f64], q: &[Quat]) -> Vec<Pair> {
    let mut spacing: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0.0).collect();
    if spacing.is_empty() || t.len() != q.len() {
        return Vec::new();
    }
    spacing.sort_by(f64::total_cmp);
    let max_dt = MAX_SPACING_FACTOR * spacing[spacing.len() / 2];
    let unit = |x: &Quat| x.is_finite() && (x.norm() - 1.0).abs() <= 1e-6;
    let mut out = Vec::with_capacity(t.len());
    for k in 1..t.len() {
        let dt = t[k] - t[k - 1];
        if !(dt > 0.0 && dt <= max_dt && unit(&q[k]) && unit(&q[k - 1])) {
            continue;
        }
        let Some(r) = track.between(t[k - 1], t[k]) else { continue };
        let e = q[k - 1].mul(&r).conj_mul(&q[k]).to_rotvec();
        out.push(Pair { t_s: t[k], e_rad: e, theta_rad: r.to_rotvec() });
    }
    out
}

/// The fit `e = c + A θ` and what it says.
#[derive(Clone, Debug, PartialEq)]
pub struct RateResidualFit {
    /// Pairs given, and used (not clipped).
    pub pairs: usize,
    pub used: usize,
    /// A (rows: the axes of e) and the intercept c [rad].
    pub slope: Mat3,
    pub intercept_rad: Vec3,
    /// Wald statistic of A = 0 (χ²(9) for white residuals; module docs).
    pub chi2: f64,
    /// Residual 1σ per axis of the full fit [rad].
    pub residual_sigma_rad: Vec3,
    /// 95th percentile and RMS of |A θ_k| over the used pairs [rad].
    pub induced_p95_rad: f64,
    pub induced_rms_rad: f64,
}

impl RateResidualFit {
    /// The scale error the slope implies, m ≈ tr(A)/3 (module docs).
    #[must_use]
    pub fn scale_error(&self) -> f64 {
        mat3::trace(&self.slope) / 3.0
    }

    /// The misalignment Δ the slope implies [rad]: the axial vector of (A − Aᵀ)/2.
    #[must_use]
    pub fn misalignment_rad(&self) -> Vec3 {
        let a = &self.slope;
        [0.5 * (a[2][1] - a[1][2]), 0.5 * (a[0][2] - a[2][0]), 0.5 * (a[1][0] - a[0][1])]
    }
}

/// Least squares of one axis: residual sum of squares of the intercept-only and the full model,
/// and the coefficients (c, A_row).
fn fit_axis(pairs: &[Pair], keep: &[bool], axis: usize) -> Option<(f64, f64, [f64; 4])> {
    let mut xtx = [0.0; 16];
    let mut xty = [0.0; 4];
    let (mut n, mut sum, mut sum2) = (0.0, 0.0, 0.0);
    for (p, _) in pairs.iter().zip(keep).filter(|(_, k)| **k) {
        let x = [1.0, p.theta_rad[0], p.theta_rad[1], p.theta_rad[2]];
        let y = p.e_rad[axis];
        for i in 0..4 {
            for j in 0..4 {
                xtx[i * 4 + j] += x[i] * x[j];
            }
            xty[i] += x[i] * y;
        }
        n += 1.0;
        sum += y;
        sum2 += y * y;
    }
    let (beta, _) = solve_spd(&xtx, &xty, 4)?;
    let rss0 = sum2 - sum * sum / n;
    // RSS of the full model: yᵀy − βᵀXᵀy.
    let rss = (sum2 - (0..4).map(|i| beta[i] * xty[i]).sum::<f64>()).max(0.0);
    Some((rss0, rss, [beta[0], beta[1], beta[2], beta[3]]))
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The robust fit of `e = c + A θ` over the pairs (module docs); None with fewer than 12 pairs or a
/// singular design (no rotation in the pass: A is not observable).
#[must_use]
pub fn fit_rate_residuals(pairs: &[Pair]) -> Option<RateResidualFit> {
    let n = pairs.len();
    if n < 12 {
        return None;
    }
    let mut keep = vec![true; n];
    let mut fits: [(f64, f64, [f64; 4]); 3] = [(0.0, 0.0, [0.0; 4]); 3];
    for _ in 0..MAX_ITER {
        if keep.iter().filter(|k| **k).count() < 12 {
            return None;
        }
        for (axis, f) in fits.iter_mut().enumerate() {
            *f = fit_axis(pairs, &keep, axis)?;
        }
        let resid = |p: &Pair, a: usize| {
            let b = fits[a].2;
            p.e_rad[a] - (b[0] + b[1] * p.theta_rad[0] + b[2] * p.theta_rad[1] + b[3] * p.theta_rad[2])
        };
        let mut scale = [0.0; 3];
        for (a, s) in scale.iter_mut().enumerate() {
            let r: Vec<f64> = pairs.iter().zip(&keep).filter(|(_, k)| **k).map(|(p, _)| resid(p, a)).collect();
            let med = median(r.clone());
            *s = MAD_TO_SIGMA * median(r.iter().map(|x| (x - med).abs()).collect());
        }
        let next: Vec<bool> =
            pairs.iter().map(|p| (0..3).all(|a| resid(p, a).abs() <= CLIP_SIGMA * scale[a].max(1e-300))).collect();
        if next == keep {
            break;
        }
        keep = next;
    }
    let used = keep.iter().filter(|k| **k).count();
    let dof = used as f64 - 4.0;
    let mut slope = [[0.0; 3]; 3];
    let mut intercept = [0.0; 3];
    let mut sigma = [0.0; 3];
    let mut chi2 = 0.0;
    for (a, (rss0, rss, b)) in fits.iter().enumerate() {
        intercept[a] = b[0];
        slope[a] = [b[1], b[2], b[3]];
        let s2 = rss / dof;
        sigma[a] = s2.sqrt();
        if s2 > 0.0 {
            chi2 += (rss0 - rss).max(0.0) / s2;
        }
    }
    let induced: Vec<f64> = pairs
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(p, _)| vec3::norm(mat3::mul_vec(&slope, p.theta_rad)))
        .collect();
    let rms = (induced.iter().map(|x| x * x).sum::<f64>() / used as f64).sqrt();
    let mut sorted = induced;
    sorted.sort_by(f64::total_cmp);
    let p95 = sorted[((0.95 * (used as f64 - 1.0)).round() as usize).min(used - 1)];
    Some(RateResidualFit {
        pairs: n,
        used,
        slope,
        intercept_rad: intercept,
        chi2,
        residual_sigma_rad: sigma,
        induced_p95_rad: p95,
        induced_rms_rad: rms,
    })
}
