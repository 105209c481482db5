//! The noise of the two rate series, propagated from the sensors' noise through the
//! Savitzky–Golay differentiation: the banded covariance of the calibration residuals
//! `r_k = ω̂^g_k − k S (ω̂^a_k − b)`, for the weighted fit and its Cramér–Rao bound.
//!
//! **AS.** `Λ^a_p = Λ_p ∘ exp(n_p)`, n white with covariance `Σ_p = Σ₀ (1 + γ|ω_p|)²` in body axes
//! (the learned noise and its growth with body rate). Relative to the window's centre k,
//! `Λ̃^a_k Λ^a_{k+j} = R_j ∘ exp(ε_j)`, `ε_j = n_{k+j} − C(R_j)ᵀ n_k ≈ n_{k+j} − n_k + θ_j × n_k`
//! (θ_j ≈ j To ω the true rotation), whose rotation vector is `θ_j + ε_j + ½ θ_j × ε_j`; the SG
//! derivative and the inverse MRP kinematics at the centre (`δω ≈ 4 δσ̇ + 2 ω × δσ`) then give, to
//! first order in the noise and in ω To,
//! `e^a_k = Σ_j (d_j/To + c_j [ω_k×]) n_{k+j}`, `c_j = ½ (j d_j + s_j)` (Σ d_j = 0 and
//! Σ j d_j = Σ s_j = 1 cancel every n_k term). The first part is the differentiated noise, which
//! telescopes and has no power at low frequency; the second is the rate vector turned by the
//! smoothed attitude noise (Σ c_j = 1): a fraction of a percent per sample, but what remains of the
//! AS noise at the low frequencies where the maneuvers inform Δ, so the correlated fit needs it.
//! Two centres L periods apart share the samples p = k + j = l + j′ (j′ = j − L).
//!
//! **Gyro.** The propagated attitude carries the accumulated increment noise C(t) (angle random
//! walk, `Cov(C(t), C(t′)) = N² min(t, t′)`) plus a white angle error of variance Q² at every node
//! (quantization of the accumulated angle, IEEE Std 952-1997 Annex C). With Σ d_j = 0 the `min`
//! becomes `−|t − t′|/2`: `Cov(e^g_k, e^g_l) = (1/To²) Σ_j Σ_j′ d_j d_j′ (−N²|t_{k+j} − t_{l+j′}|/2
//! + Q² δ)`, zero beyond 2h periods like the AS part.
//!
//! **Residual.** `Cov(r_k, r_l) = Cov(e^g_k, e^g_l) I + k² S Cov(e^a_k, e^a_l) Sᵀ` (the sensors are
//! independent). Stacked over the n samples: a 3n × 3n band matrix with 6h + 2 sub-diagonals.
//!
//! **Where the data are noisier than the model** ([`local_inflation`]): one covariance learned from
//! the whole pass misses a stretch in which a head is out (the combined stream then carries one
//! head's boresight noise, several times the fused one). Such stretches show as a local mean of the
//! normalised squared residuals well above its expected 1, and their samples' covariance is scaled by
//! that mean.

use super::banded::BandMatrix;
use super::newey_west::LAG_TOL;
use super::savgol::SavGol;
use super::{CalibError, RateSeries};
use astrosins_core::math::{mat3, vec3, Mat3};

/// The sensor noise behind the rate series: learned from the same telemetry
/// (`astrosins.characterize`) or configured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateNoise {
    /// AS noise covariance at zero body rate [rad²], body (A) axes.
    pub star_cov_rad2: Mat3,
    /// Growth of the AS noise with body rate, σ(ω) = σ(0)·(1 + γ|ω|): γ [s/rad].
    pub star_rate_gain_s_per_rad: f64,
    /// Gyro angle random walk N² [rad²/s] (per-increment variance N²·Tq).
    pub gyro_arw2_rad2_s: f64,
    /// Gyro angle quantization Q² [rad²] (white error of the accumulated angle).
    pub gyro_quant2_rad2: f64,
    /// Gyro rate random walk K² [rad²/s³] of the bias ([`super::bias_walk`]); `None`: learned from
    /// the pass; 0: a constant bias.
    pub gyro_rrw2_rad2_s3: Option<f64>,
}

impl RateNoise {
    /// Checks the values once: finite, non-negative, a symmetric positive semi-definite Σ₀ and some
    /// noise at all (a zero model has no inverse).
    pub fn validate(&self) -> Result<(), CalibError> {
        let c = &self.star_cov_rad2;
        let finite = c.iter().flatten().all(|x| x.is_finite())
            && [self.star_rate_gain_s_per_rad, self.gyro_arw2_rad2_s, self.gyro_quant2_rad2]
                .iter()
                .all(|x| x.is_finite());
        let symmetric = (0..3).all(|i| (0..3).all(|j| (c[i][j] - c[j][i]).abs() <= 1e-12 * (c[i][i] + c[j][j]).abs()));
        let (eig, _) = super::linalg::sym_eigen3(c);
        let nonneg = eig[2] >= -1e-12 * eig[0].abs()
            && self.star_rate_gain_s_per_rad >= 0.0
            && self.gyro_arw2_rad2_s >= 0.0
            && self.gyro_quant2_rad2 >= 0.0;
        if !(finite && symmetric && nonneg) {
            return Err(CalibError::Config(format!("rate noise: need finite, non-negative values and a symmetric positive semi-definite star covariance (got {self:?})")));
        }
        if !(eig[2] > 0.0 || self.gyro_arw2_rad2_s > 0.0 || self.gyro_quant2_rad2 > 0.0) {
            return Err(CalibError::Config(
                "rate noise: the model has no noise in some direction (star covariance singular and no gyro noise)"
                    .into(),
            ));
        }
        Ok(())
    }
}

/// Σ_j d_j d_{j−L} for L = 0 ..= 2h (the lag-L autocorrelation of the derivative weights).
fn lag_products(d: &[f64]) -> Vec<f64> {
    let w = d.len();
    (0..w).map(|lag| (lag..w).map(|j| d[j] * d[j - lag]).sum()).collect()
}

/// Σ_j Σ_j′ d_j d_j′ |j − L − j′| for L = 0 ..= 2h (the random-walk kernel, in periods).
fn random_walk_products(d: &[f64]) -> Vec<f64> {
    let w = d.len() as i64;
    (0..w)
        .map(|lag| {
            let mut s = 0.0;
            for j in 0..w {
                for jj in 0..w {
                    s += d[j as usize] * d[jj as usize] * ((j - lag - jj).abs() as f64);
                }
            }
            s
        })
        .collect()
}

/// |ω| at the instant `t` [rad/s]: the gyro rate of the nearest centre, divided by k.
fn rate_at(rates: &RateSeries, k: f64, t: f64) -> f64 {
    let i = rates.t.partition_point(|x| *x < t);
    let pick = match (i.checked_sub(1), rates.t.get(i)) {
        (Some(a), Some(b)) if (t - rates.t[a]) <= (b - t) => a,
        (Some(a), None) => a,
        _ => i.min(rates.t.len().saturating_sub(1)),
    };
    rates.omega_g.get(pick).map_or(0.0, |w| vec3::norm(*w) / k)
}

/// The covariance of the stacked residuals (module doc) at the calibration (k = 1 − m, S = S^Δ).
#[must_use]
pub fn residual_covariance(rates: &RateSeries, sg: &SavGol, noise: &RateNoise, k: f64, s: &Mat3) -> BandMatrix {
    let n = rates.t.len();
    let h = sg.half_window();
    let d = sg.deriv();
    let to = rates.to_s;
    let lag_prod = lag_products(d);
    let rw_prod = random_walk_products(d);
    let sm = sg.smooth();
    let c: Vec<f64> = (0..=2 * h).map(|j| 0.5 * ((j as f64 - h as f64) * d[j] + sm[j])).collect();
    let sigma0 = noise.star_cov_rad2;
    let omega: Vec<Mat3> = rates.omega_a.iter().map(|w| mat3::skew(*w)).collect();
    // (1 + γ|ω|)² of the AS samples of each window.
    let scale2: Vec<Vec<f64>> = rates
        .t
        .iter()
        .map(|tk| {
            (0..=2 * h)
                .map(|j| {
                    let g = 1.0 + noise.star_rate_gain_s_per_rad * rate_at(rates, k, tk + (j as f64 - h as f64) * to);
                    g * g
                })
                .collect()
        })
        .collect();
    let mut band = BandMatrix::zeros(3 * n, 6 * h + 2);
    for i in 0..n {
        for l in i..n {
            let lag_t = (rates.t[l] - rates.t[i]) / to;
            if lag_t > 2.0 * h as f64 + 0.5 {
                break;
            }
            let lag = lag_t.round() as usize;
            if (lag_t - lag as f64).abs() > LAG_TOL {
                continue;
            }
            // Shared AS samples: offset j of window i is offset j − L of window l. With
            // a_kp = d_j/To I + c_j Ω_k: Σ_p a_ip Σ_p a_lpᵀ = α/To² Σ₀ + β₁/To Σ₀ Ω_lᵀ + β₂/To Ω_i Σ₀ + γ Ω_i Σ₀ Ω_lᵀ.
            let (mut al, mut b1, mut b2, mut ga) = (0.0, 0.0, 0.0, 0.0);
            for j in lag..=2 * h {
                let g2 = scale2[i][j];
                al += g2 * d[j] * d[j - lag];
                b1 += g2 * d[j] * c[j - lag];
                b2 += g2 * c[j] * d[j - lag];
                ga += g2 * c[j] * c[j - lag];
            }
            let (oi, ol_t) = (&omega[i], mat3::transpose(&omega[l]));
            let mut a_star = mat3::scale(&sigma0, al / (to * to));
            a_star = mat3::add(&a_star, &mat3::scale(&mat3::mul(&sigma0, &ol_t), b1 / to));
            a_star = mat3::add(&a_star, &mat3::scale(&mat3::mul(oi, &sigma0), b2 / to));
            a_star = mat3::add(&a_star, &mat3::scale(&mat3::mul(&mat3::mul(oi, &sigma0), &ol_t), ga));
            let star_g = mat3::scale(&mat3::mul(&mat3::mul(s, &a_star), &mat3::transpose(s)), k * k);
            let gyro = -0.5 * noise.gyro_arw2_rad2_s * to * rw_prod[lag] + noise.gyro_quant2_rad2 * lag_prod[lag];
            let mut block = star_g;
            for (a, row) in block.iter_mut().enumerate() {
                row[a] += gyro / (to * to);
            }
            for a in 0..3 {
                for b in 0..3 {
                    // Element (3i + a, 3l + b); the diagonal block once (its lower half).
                    if l > i || b <= a {
                        band.add(3 * l + b, 3 * i + a, block[a][b]);
                    }
                }
            }
        }
    }
    band
}

/// Half width [samples] of the local mean of the normalised squared residuals (±2.5 s at 8 Hz).
pub const LOCAL_HALF_WIDTH: usize = 20;
/// The local mean above which a stretch is taken as noisier than the model. The normalised squared
/// residual z = rᵀ Σ_kk⁻¹ r / 3 has mean 1 and variance 2/3; over 41 samples correlated over about
/// three (the SG window), the local mean has σ ≈ 0.22, so 2 is 4.5 σ: clean data are left alone.
pub const INFLATE_ABOVE: f64 = 2.0;

/// Per-sample variance factors (≥ 1): the local mean of `z_k = r_kᵀ Σ_kk⁻¹ r_k / 3` over
/// ±[`LOCAL_HALF_WIDTH`] samples where it exceeds [`INFLATE_ABOVE`], else 1. `r` is stacked (3n).
#[must_use]
pub fn local_inflation(r: &[f64], sigma: &BandMatrix) -> Vec<f64> {
    let n = r.len() / 3;
    let z: Vec<f64> = (0..n)
        .map(|i| {
            let blk: Mat3 = std::array::from_fn(|a| std::array::from_fn(|b| sigma.get(3 * i + a, 3 * i + b)));
            mat3::inverse(&blk).map_or(1.0, |w| {
                let v = [r[3 * i], r[3 * i + 1], r[3 * i + 2]];
                vec3::dot(v, mat3::mul_vec(&w, v)) / 3.0
            })
        })
        .collect();
    let mut prefix = vec![0.0; n + 1];
    for i in 0..n {
        prefix[i + 1] = prefix[i] + z[i];
    }
    (0..n)
        .map(|i| {
            let (lo, hi) = (i.saturating_sub(LOCAL_HALF_WIDTH), (i + LOCAL_HALF_WIDTH + 1).min(n));
            let mean = (prefix[hi] - prefix[lo]) / (hi - lo) as f64;
            if mean > INFLATE_ABOVE {
                mean
            } else {
                1.0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lag_sums_vanish_beyond_the_window_and_match_the_definitions() {
        let sg = SavGol::new(3, 3).expect("valid");
        let d = sg.deriv();
        let c = lag_products(d);
        // L = 0: Σ d²; the derivative of a line is exact: Σ_j d_j j = 1.
        assert!((c[0] - d.iter().map(|x| x * x).sum::<f64>()).abs() < 1e-15);
        assert!((d.iter().enumerate().map(|(j, x)| x * (j as f64 - 3.0)).sum::<f64>() - 1.0).abs() < 1e-12);
        // The random-walk kernel of lag 2h + 1 and beyond is zero (Σ d_j = 0): check one by hand.
        let w = d.len() as i64;
        let far: f64 = (0..w)
            .flat_map(|j| (0..w).map(move |jj| (j, jj)))
            .map(|(j, jj)| d[j as usize] * d[jj as usize] * ((j - (w + 2) - jj).abs() as f64))
            .sum();
        assert!(far.abs() < 1e-12, "{far}");
        // The variance of the SG derivative of a unit random walk (rate noise N² = 1 per period) is
        // positive: −½ Σ d d |Δ| > 0.
        assert!(-0.5 * random_walk_products(d)[0] > 0.0);
    }
}
