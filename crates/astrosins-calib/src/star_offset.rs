//! A constant offset between the star tracker's time tags and the gyro clock, learned from the
//! star-minus-gyro residuals (no truth needed).
//!
//! **Model.** A sample tagged t_k that holds the attitude of t_k + δ is `Λ(t_k) ∘ exp(ω_k δ) ∘ exp(ν_k)`
//! (ν the star noise). The residual of consecutive samples against the gyro-propagated rotation R
//! (`star_noise`'s first difference, body axes at t_k) is then
//! `e_k = log((M_{k−1} ∘ R)~ ∘ M_k) ≈ (ω_k − A_k ω_{k−1}) δ + T_k b + T_k C ω̄_k + ν_k − A_k ν_{k−1} + g_k`,
//! A_k the body rotation over the interval, b the gyro bias, C = the small calibration error matrix
//! of eq. (1) (scale error and misalignment, nine numbers: the gyro is taken uncalibrated), ω̄_k the
//! mean rate over the interval, g_k the gyro noise. The offset's regressor is the change of the body
//! rate over the interval, ≈ ω̇ T: a constant offset cancels on a constant-rate route and shows where
//! the rate changes (maneuvers, modulated and turning scans). The second differences of
//! `star_noise`, and with them its noise and jitter estimates, are blind to δ.
//!
//! **Fit.** Ordinary least squares of the 13 unknowns (δ, b, C) over the 3 rows of every pair of
//! equally spaced consecutive samples (none near a saturated increment: the track is wrong there),
//! columns scaled to unit RMS; pairs whose residual is beyond
//! the 5σ-equivalent χ²(3) bound of the residual covariance are clipped and the fit repeated. The
//! standard error of δ is the heteroscedasticity- and autocorrelation-consistent sandwich with
//! Bartlett weights over two lags (Newey & West 1987, Econometrica 55(3); the residuals are MA(1)
//! through ν_k − A_k ν_{k−1}, and time-tag jitter makes them heteroscedastic), so it holds for any
//! star noise.
//!
//! **Reported** when |δ| exceeds [`OFFSET_Z`] standard errors *and* matters: the attitude error it
//! makes at the pass's RMS rate, |δ|·|ω|_rms, exceeds [`OFFSET_MIN_SHARE`] of the per-axis star σ.

use crate::star_noise::{GyroTrack, CLIP_TAIL_PROB, SPACING_TOL};
use crate::stats::{chi2_quantile, solve_spd};
use astrosins_core::math::{vec3, Quat, Vec3};

/// |δ| is reported beyond this many standard errors.
pub const OFFSET_Z: f64 = 5.0;
/// … and when |δ|·|ω|_rms exceeds this share of the per-axis star σ.
pub const OFFSET_MIN_SHARE: f64 = 0.1;
/// Unknowns: δ, b (3), C (9).
const P: usize = 13;
/// Clip-and-refit rounds at most.
const CLIP_ROUNDS: usize = 5;
/// Bartlett weights 1 − l/(L + 1) of lags l = 1, 2 (L = 2): positive semi-definite, and for the MA(1)
/// residuals (negative lag-1 correlation) on the safe side.
const BARTLETT: [f64; 2] = [2.0 / 3.0, 1.0 / 3.0];

/// The offset of one star stream.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OffsetEstimate {
    /// δ [s]: the sample tagged t holds the attitude of t + δ (add δ to the tags).
    pub offset_s: f64,
    /// Its standard error [s].
    pub offset_sigma_s: f64,
    /// Pairs used, and clipped.
    pub pairs: usize,
    pub clipped: usize,
    /// RMS body rate of the pairs [rad/s] and the RMS residual per axis [rad] (for the relevance test).
    pub rms_rate_rad_s: f64,
    pub residual_rms_rad: f64,
    /// Whether δ is reported (module doc).
    pub significant: bool,
}

/// One pair of consecutive samples: the 3 × 13 regressor rows and the residual e_k.
struct Pair {
    x: [[f64; P]; 3],
    e: Vec3,
    rate2: f64,
}

/// The body rate at `t` [rad/s] from the gyro track (central difference over ±`h`).
fn rate_at(track: &GyroTrack, t: f64, h: f64) -> Option<Vec3> {
    track.between(t - h, t + h).map(|r| vec3::scale(r.to_rotvec(), 0.5 / h))
}

/// True when a time of the sorted `excluded` lies in [a, b].
fn touches(excluded: &[f64], a: f64, b: f64) -> bool {
    let i = excluded.partition_point(|x| *x < a);
    excluded.get(i).is_some_and(|x| *x <= b)
}

fn pairs(track: &GyroTrack, t: &[f64], q: &[Quat], h: f64, excluded: &[f64]) -> Vec<Pair> {
    let mut out = Vec::new();
    let spacing: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let mut sorted = spacing.clone();
    sorted.sort_by(f64::total_cmp);
    let Some(med) = sorted.get(sorted.len() / 2).copied() else { return out };
    let unit = |x: &Quat| x.is_finite() && (x.norm() - 1.0).abs() <= 1e-6;
    for k in 1..t.len() {
        let dt = t[k] - t[k - 1];
        if !(dt > 0.0 && (dt - med).abs() <= SPACING_TOL * med && unit(&q[k]) && unit(&q[k - 1])) {
            continue;
        }
        // A saturated increment in the pair's interval or its rate windows: the track is wrong there.
        if touches(excluded, t[k - 1] - 2.0 * h, t[k] + 2.0 * h) {
            continue;
        }
        let (Some(r), Some(w0), Some(w1)) =
            (track.between(t[k - 1], t[k]), rate_at(track, t[k - 1], h), rate_at(track, t[k], h))
        else {
            continue;
        };
        let e = q[k - 1].mul(&r).conj_mul(&q[k]).to_rotvec();
        let d = vec3::sub(w1, r.rotate_inverse(w0));
        let wbar = vec3::scale(r.to_rotvec(), 1.0 / dt);
        let mut x = [[0.0; P]; 3];
        for (a, row) in x.iter_mut().enumerate() {
            row[0] = d[a];
            row[1 + a] = dt;
            for c in 0..3 {
                row[4 + 3 * a + c] = dt * wbar[c];
            }
        }
        out.push(Pair { x, e, rate2: vec3::norm2(wbar) });
    }
    out
}

/// OLS over the pairs `use_` with the columns scaled by `scale`: (β in scaled units, N⁻¹).
fn ols(p: &[Pair], use_: &[bool], scale: &[f64; P]) -> Option<(Vec<f64>, Vec<f64>)> {
    let mut n = vec![0.0; P * P];
    let mut b = vec![0.0; P];
    for (pair, _) in p.iter().zip(use_).filter(|(_, u)| **u) {
        for a in 0..3 {
            for i in 0..P {
                let xi = pair.x[a][i] / scale[i];
                b[i] += xi * pair.e[a];
                for j in 0..P {
                    n[i * P + j] += xi * pair.x[a][j] / scale[j];
                }
            }
        }
    }
    solve_spd(&n, &b, P)
}

fn residual(pair: &Pair, beta: &[f64], scale: &[f64; P]) -> Vec3 {
    [0, 1, 2].map(|a| pair.e[a] - (0..P).map(|i| pair.x[a][i] / scale[i] * beta[i]).sum::<f64>())
}

/// The offset of one head's valid samples `t`, `q` (time order) against the gyro `track`, whose
/// increments have the period `tq_s`; `star_sigma_rad` the per-axis star σ (relevance test);
/// `excluded` the sorted end times of increments the track cannot be trusted over (saturated: no
/// pair near them is used). None when there are too few usable pairs or the regression is singular
/// (no rate change at all).
#[must_use]
pub fn time_offset(
    track: &GyroTrack,
    t: &[f64],
    q: &[Quat],
    tq_s: f64,
    star_sigma_rad: f64,
    excluded: &[f64],
) -> Option<OffsetEstimate> {
    let p = pairs(track, t, q, tq_s, excluded);
    if p.len() < 4 * P {
        return None;
    }
    let mut scale = [0.0; P];
    for pair in &p {
        for row in &pair.x {
            for (s, x) in scale.iter_mut().zip(row) {
                *s += x * x;
            }
        }
    }
    for s in &mut scale {
        *s = (*s / (3 * p.len()) as f64).sqrt();
        if s.is_nan() || *s <= 0.0 {
            return None;
        }
    }
    let limit = chi2_quantile(1.0 - CLIP_TAIL_PROB, 3.0);
    let mut use_ = vec![true; p.len()];
    let (mut beta, mut ninv) = ols(&p, &use_, &scale)?;
    for _ in 0..CLIP_ROUNDS {
        let used = use_.iter().filter(|u| **u).count() as f64;
        let mean_r2 =
            p.iter().zip(&use_).filter(|(_, u)| **u).map(|(x, _)| vec3::norm2(residual(x, &beta, &scale))).sum::<f64>()
                / used;
        // χ²(3)-equivalent bound on |r|²/(σ_r² per axis), σ_r² = mean |r|² / 3.
        let next: Vec<bool> =
            p.iter().map(|x| vec3::norm2(residual(x, &beta, &scale)) * 3.0 / mean_r2 <= limit).collect();
        if next == use_ || next.iter().filter(|u| **u).count() < 4 * P {
            break;
        }
        use_ = next;
        (beta, ninv) = ols(&p, &use_, &scale)?;
    }
    // Sandwich with Bartlett-weighted lags (module doc): S = Σ g_k g_kᵀ + Σ_l w_l Σ (g_k g_{k−l}ᵀ + g_{k−l} g_kᵀ).
    let scores: Vec<Option<[f64; P]>> = p
        .iter()
        .zip(&use_)
        .map(|(pair, u)| {
            u.then(|| {
                let r = residual(pair, &beta, &scale);
                let mut g = [0.0; P];
                for (row, ra) in pair.x.iter().zip(r) {
                    for ((gi, xi), si) in g.iter_mut().zip(row).zip(&scale) {
                        *gi += xi / si * ra;
                    }
                }
                g
            })
        })
        .collect();
    // Only the (δ, δ) element of N⁻¹ S N⁻¹ is needed: with v = N⁻¹ e_0, it is Σ (vᵀg_k)² + 2 Σ (vᵀg_k)(vᵀg_{k−1}).
    let v: Vec<f64> = (0..P).map(|i| ninv[i]).collect();
    let proj: Vec<Option<f64>> = scores.iter().map(|g| g.map(|g| (0..P).map(|i| v[i] * g[i]).sum())).collect();
    let mut var = 0.0;
    for (k, z) in proj.iter().enumerate() {
        let Some(z) = z else { continue };
        var += z * z;
        for (lag, w) in BARTLETT.iter().enumerate() {
            if let Some(Some(prev)) = k.checked_sub(lag + 1).and_then(|j| proj.get(j)) {
                var += 2.0 * w * z * prev;
            }
        }
    }
    let used: Vec<&Pair> = p.iter().zip(&use_).filter(|(_, u)| **u).map(|(x, _)| x).collect();
    let n_used = used.len() as f64;
    let rms_rate = (used.iter().map(|x| x.rate2).sum::<f64>() / n_used).sqrt();
    let residual_rms =
        (used.iter().map(|x| vec3::norm2(residual(x, &beta, &scale))).sum::<f64>() / (3.0 * n_used)).sqrt();
    let offset = beta[0] / scale[0];
    let sigma = var.max(0.0).sqrt() / scale[0];
    let significant = offset.abs() > OFFSET_Z * sigma && offset.abs() * rms_rate > OFFSET_MIN_SHARE * star_sigma_rad;
    Some(OffsetEstimate {
        offset_s: offset,
        offset_sigma_s: sigma,
        pairs: p.len(),
        clipped: p.len() - used.len(),
        rms_rate_rad_s: rms_rate,
        residual_rms_rad: residual_rms,
        significant,
    })
}
