//! The paper's estimator (§8): the ratio of rate moduli gives m̂, QUEST on the unit vectors gives
//! Λ̂^Δ, over the fast samples, alternated with a bias estimate from the slow samples.

// Small dense-matrix loops read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use super::newey_west::{bartlett_pairs, PairWeight};
use super::{
    median, observability, rotation_to_calibration, unobservable_err, AlignmentConfig, CalibError, RateSeries,
    Unobservable, ALTERNATION_TOL,
};
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::{mat3, vec3, Quat, Vec3, RAD_PER_DEG};
use astrosins_core::quest::QuestAccumulator;

/// The paper's estimator (§8) with the bias alternation.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperEstimate {
    pub calibration: GyroCalibration,
    /// Λ^Δ (scalar first), C(Λ^Δ) = S^Δᵀ.
    pub misalignment_quaternion: Quat,
    /// Bias estimate b̂ [rad/s], A axes (from slow samples; zero when there are none).
    pub bias_rad_s: Vec3,
    /// Whether the bias was estimated (enough slow samples).
    pub bias_estimated: bool,
    /// Fast samples used for (m, Δ).
    pub samples: usize,
    /// Slow samples used for b̂.
    pub bias_samples: usize,
    /// Alternations run.
    pub iterations: usize,
    /// Statistics of the ratio |ω̂^g| / |ω̂^a − b̂| (weighted mean = 1 − m̂, standard deviation, median).
    pub ratio_mean: f64,
    pub ratio_std: f64,
    pub ratio_median: f64,
    /// QUEST loss at the optimum (weights |ω̂^a − b̂|² [rad²/s²]).
    pub quest_loss: f64,
    /// RMS of ω̂^g − (1 − m̂) S^Δ̂ (ω̂^a − b̂) over the fast samples, per axis [rad/s].
    pub residual_rms_rad_s: Vec3,
    /// 1σ of m̂ (white-noise assumption on the ratios).
    pub scale_error_sigma: f64,
    /// 1σ of Δ̂ per axis [rad] (QUEST covariance, the noise level taken from the loss).
    pub misalignment_sigma_rad: Vec3,
    /// The same allowing for the window correlation (Newey–West on the linearised estimators).
    pub scale_error_sigma_corr: f64,
    pub misalignment_sigma_corr_rad: Vec3,
}

/// The paper's estimator: modulus ratio → m̂, QUEST on unit vectors → Λ̂^Δ, over fast samples;
/// bias from slow samples with the current (m̂, Δ̂), alternated `cfg.iterations` times at most.
pub fn paper_estimate(rates: &RateSeries, cfg: &AlignmentConfig) -> Result<PaperEstimate, CalibError> {
    cfg.validate()?;
    let obs = observability(rates, cfg);
    if !obs.paper_unobservable.is_empty() {
        let reason = format!(
            "{} fast samples (> {:.2} °/s); rate spread {:.3e}, {:.3e}, {:.3e} °/s against the threshold {:.3} °/s",
            obs.fast_samples,
            cfg.min_rate_rad_s / RAD_PER_DEG,
            obs.fast_spread_rad_s[0] / RAD_PER_DEG,
            obs.fast_spread_rad_s[1] / RAD_PER_DEG,
            obs.fast_spread_rad_s[2] / RAD_PER_DEG,
            cfg.min_rate_spread_rad_s / RAD_PER_DEG
        );
        return Err(unobservable_err(obs.paper_unobservable.clone(), &obs, &reason));
    }
    let pairs: Vec<(Vec3, Vec3)> = rates.omega_a.iter().copied().zip(rates.omega_g.iter().copied()).collect();
    let is_fast = |a: &Vec3| vec3::norm(*a) > cfg.min_rate_rad_s;
    let fast: Vec<(Vec3, Vec3)> = pairs.iter().copied().filter(|(a, _)| is_fast(a)).collect();
    let fast_t: Vec<f64> = rates.t.iter().zip(&rates.omega_a).filter(|(_, a)| is_fast(a)).map(|(t, _)| *t).collect();
    let slow: Vec<(Vec3, Vec3)> =
        pairs.iter().copied().filter(|(a, _)| vec3::norm(*a) < cfg.bias_max_rate_rad_s).collect();
    let bias_estimated = !slow.is_empty();
    let mut scale = 1.0; // 1 − m
    let mut s_delta = mat3::IDENTITY;
    let mut bias = [0.0; 3];
    let mut q_delta = Quat::IDENTITY;
    let mut loss = 0.0;
    let mut iterations = 0;
    let mut ratio_mean = 1.0;
    for _ in 0..cfg.iterations {
        iterations += 1;
        if bias_estimated {
            // b̂ = mean(ω̂^a − S^Δᵀ ω̂^g /(1 − m̂)): exact when (m̂, Δ̂) are.
            let sum = slow.iter().fold([0.0; 3], |acc, (a, g)| {
                vec3::add(acc, vec3::sub(*a, vec3::scale(mat3::mul_t_vec(&s_delta, *g), 1.0 / scale)))
            });
            bias = vec3::scale(sum, 1.0 / slow.len() as f64);
        }
        let mut acc = QuestAccumulator::new();
        let (mut wsum, mut rsum) = (0.0, 0.0);
        for (a, g) in &fast {
            let va = vec3::sub(*a, bias);
            let (na, ng) = (vec3::norm(va), vec3::norm(*g));
            let w = na * na;
            // Wahba with body = G, reference = A: u^a = C(Λ^Δ) u^g (S^Δ = C(Λ^Δ)ᵀ), so QUEST's
            // body→reference quaternion is Λ^Δ itself.
            if acc.add(w, vec3::scale(*g, 1.0 / ng), vec3::scale(va, 1.0 / na)).is_ok() {
                wsum += w;
                rsum += w * ng / na;
            }
        }
        let sol = acc
            .solve()
            .map_err(|e| unobservable_err(vec![Unobservable::Misalignment], &obs, &format!("QUEST failed: {e:?}")))?;
        let new_scale = rsum / wsum;
        let new_q = sol.q_ref_body;
        let dq = vec3::norm(q_delta.conj_mul(&new_q).to_rotvec());
        let dm = (new_scale - scale).abs();
        scale = new_scale;
        ratio_mean = new_scale;
        q_delta = new_q;
        loss = sol.loss;
        s_delta = mat3::transpose(&q_delta.to_dcm());
        if dq < ALTERNATION_TOL && dm < ALTERNATION_TOL {
            break;
        }
        if !bias_estimated {
            break;
        }
    }
    // Statistics at the final estimate.
    let mut ratios: Vec<f64> = Vec::with_capacity(fast.len());
    let mut res2 = [0.0; 3];
    let mut info = [[0.0; 3]; 3];
    for (a, g) in &fast {
        let va = vec3::sub(*a, bias);
        let na = vec3::norm(va);
        ratios.push(vec3::norm(*g) / na);
        let pred = vec3::scale(mat3::mul_vec(&s_delta, va), scale);
        let r = vec3::sub(*g, pred);
        res2 = vec3::add(res2, [r[0] * r[0], r[1] * r[1], r[2] * r[2]]);
        // Fisher information of the rotation from a unit vector with weight w = |va|²: w (I − u uᵀ).
        let u = vec3::scale(va, 1.0 / na);
        info = mat3::add(
            &info,
            &mat3::scale(&mat3::add(&mat3::IDENTITY, &mat3::scale(&mat3::outer(u, u), -1.0)), na * na),
        );
    }
    let n = fast.len() as f64;
    let ratio_std =
        (ratios.iter().map(|r| (r - ratio_mean) * (r - ratio_mean)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
    // Per-axis rate noise² from the loss: Σ w |Δu|² = 2 loss ≈ 2 σ² n (two axes per vector).
    let sigma2 = loss.max(0.0) / (n - 3.0).max(1.0);
    let info_inv = mat3::inverse(&info);
    let cov = info_inv.map_or([[f64::INFINITY; 3]; 3], |c| mat3::scale(&c, sigma2));
    // Window-correlated (Newey–West, Bartlett weights, lags ≤ 4h) figures from the linearised
    // estimators: 1 − m̂ = Σ w ρ / Σ w ⇒ error Σ e_k with e_k = w_k (ρ_k − ρ̄)/Σw; QUEST's small
    // rotation error = info⁻¹ Σ w_k (Ĉ u^g_k × u^a_k) (the stationarity condition, linearised).
    let wsum: f64 = fast.iter().map(|(a, _)| vec3::norm2(vec3::sub(*a, bias))).sum();
    let c_hat = q_delta.to_dcm();
    let terms: Vec<(f64, Vec3)> = fast
        .iter()
        .zip(&ratios)
        .map(|((a, g), rho)| {
            let va = vec3::sub(*a, bias);
            let w = vec3::norm2(va);
            let ua = vec3::scale(va, 1.0 / w.sqrt());
            let ug = vec3::scale(*g, 1.0 / vec3::norm(*g));
            let e = vec3::scale(vec3::cross(mat3::mul_vec(&c_hat, ug), ua), w);
            (w * (rho - ratio_mean) / wsum, info_inv.map_or([0.0; 3], |c| mat3::mul_vec(&c, e)))
        })
        .collect();
    let lag_max = 4 * cfg.sg_half_window;
    let (mut var_m, mut var_d) = (0.0, [0.0; 3]);
    bartlett_pairs(&fast_t, rates.to_s, lag_max, |PairWeight { k, l, weight: w, .. }| {
        var_m += w * terms[k].0 * terms[l].0;
        for i in 0..3 {
            var_d[i] += w * terms[k].1[i] * terms[l].1[i];
        }
    });
    let ratio_median = median(&mut ratios);
    let (calibration, _) = rotation_to_calibration(&s_delta, scale);
    Ok(PaperEstimate {
        calibration,
        misalignment_quaternion: q_delta,
        bias_rad_s: bias,
        bias_estimated,
        samples: fast.len(),
        bias_samples: slow.len(),
        iterations,
        ratio_mean,
        ratio_std,
        ratio_median,
        quest_loss: loss,
        residual_rms_rad_s: res2.map(|x| (x / n).sqrt()),
        scale_error_sigma: ratio_std / n.sqrt(),
        misalignment_sigma_rad: [cov[0][0].sqrt(), cov[1][1].sqrt(), cov[2][2].sqrt()],
        scale_error_sigma_corr: var_m.max(0.0).sqrt(),
        misalignment_sigma_corr_rad: var_d.map(|v| v.max(0.0).sqrt()),
    })
}
