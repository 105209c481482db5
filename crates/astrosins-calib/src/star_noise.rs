//! Star-tracker (AS) noise from the telemetry itself, per head and per axis, without truth.
//!
//! **Residual.** For consecutive samples k−1, k of one head, measured `M = Λ ∘ exp(n)` (noise n in
//! body axes, DESIGN.md §2) and the gyro-propagated rotation R between their instants, the
//! measured-minus-gyro residual `e_k = log((M_{k−1} ∘ R)~ ∘ M_k) ≈ n_k − A_k n_{k−1} − w_k` (body
//! axes at t_k; A_k the small rotation between the instants; w_k the gyro error over the interval).
//! Its **second difference** `s_k = e_{k+1} − A_{k+1} e_k ≈ n_{k+1} − 2n_k + n_{k−1} − (w_{k+1} − w_k)`
//! cancels the gyro bias (b·T in both, equal spacing required) and the scale error at constant rate;
//! for white star noise of body covariance Σ and the gyro's angle random walk N and quantization Q
//! (from the Allan fit), `E[s sᵀ] = 6Σ + (N²(T_k + T_{k+1}) + 6Q²) I`. So
//! `Σ = (S − G)/6` with S the covariance of s and G the gyro share.
//!
//! **Robust.** S is the mean of s sᵀ over the triples whose Mahalanobis distance is within the
//! 5σ-equivalent χ²(3) bound (tail probability 5.7e-7), iterated to a fixed point: an outlier
//! (every sample k enters three s) stands far beyond it; for Gaussian s the clip lowers S by < 1e-5.
//!
//! **Confidence.** The s series of one axis is a moving average with weights (1, −2, 1): lag
//! correlations −4/6 and 1/6, so the sample variance of n triples has `var = (2σ⁴/n)(1 + 2Σρ²) =
//! (2σ⁴/n)·70/36` (Bartlett's formula, Priestley, Spectral Analysis and Time Series (1981), eq.
//! (5.3.22)): EDF = 36n/70. The gyro share and its uncertainty reduce the EDF of Σ (delta method).
//! Principal variances equal within their sampling error (Anderson's test of equal roots) are
//! pooled: the sample eigenvalues of equal true ones repel, and the pooled mean is unbiased.
//!
//! **Rate dependence.** The triples, whitened by their covariance (every axis of an anisotropic
//! head weighs alike), binned by body rate |ω| (gyro) give σ per bin; the weighted line
//! σ(ω) = σ0 + c·|ω| gives the gain k = c/σ0 of the model σ(ω) = σ0(1 + k|ω|) (the MEKF's and the
//! simulator's), called significant when c exceeds [`RATE_GAIN_Z`] of its standard error. Σ is then
//! taken at zero rate with max(k, 0) (applied whether significant or not: a threshold would bias
//! σ0 where the gain is real but small), and the variance of each principal σ² includes the gain's
//! error through its derivative (delta method).
//!
//! **Time-tag jitter** (tags wrong by a white δ_k, noise `ω δ_k` along the body rate): learned by
//! [`crate::star_time`] from the same triples; when it is reported, Σ and the rate gain are those
//! of its tag-free fit (the components across the rate).

use crate::stats::{chi2_quantile, solve_spd, sym3_eigen};
use astrosins_core::calibration::{GyroCalibration, IncrementCorrector};
use astrosins_core::math::{vec3, Quat, Vec3};

/// Tail probability of a Gaussian beyond 5σ (two-sided): the clip level of [`robust_second_moment`].
pub const CLIP_TAIL_PROB: f64 = 5.733e-7;
/// EDF of the sample variance of n second differences of white noise, per n (module doc).
pub const EDF_PER_TRIPLE: f64 = 36.0 / 70.0;
/// Two intervals whose lengths differ by more than this fraction are not used: the bias cancels
/// only with equal spacing (1 % of 0.25 s at 1″/s bias leaves 0.0025″).
pub const SPACING_TOL: f64 = 0.01;
/// Principal variances are pooled unless their equality is rejected at this probability.
pub const EQUAL_ROOTS_PROB: f64 = 0.01;
/// A rate gain is reported when its estimate exceeds this many standard errors (99.7 %).
pub const RATE_GAIN_Z: f64 = 3.0;
/// Rate bins [°/s] of the rate dependence and the fewest triples a bin needs.
pub const RATE_BIN_EDGES_DEG_S: [f64; 10] = [0.0, 0.1, 0.3, 0.6, 1.0, 1.5, 2.5, 4.0, 6.0, f64::INFINITY];
pub const MIN_TRIPLES_PER_BIN: usize = 30;
const RAD_PER_DEG: f64 = core::f64::consts::PI / 180.0;

/// The attitude propagated with the gyro increments at any instant of the gyro span.
#[derive(Debug)]
pub struct GyroTrack {
    /// Node instants: the start of the first increment, then every gyro time tag.
    t: Vec<f64>,
    /// Attitude at the nodes relative to the first (Q_0 = identity).
    q: Vec<Quat>,
    /// Calibrated body-axes increments with the two-sample coning term.
    phi: Vec<Vec3>,
}

impl GyroTrack {
    /// `t[s]` closes the increment `dtheta[s]` (gyro axes) over `(t[s−1], t[s]]`, the first over
    /// `(t_0 − (t_1 − t_0), t_0]`; corrected with (m, Δ) to body axes; the two-sample coning term
    /// `φ_s = i_s + (1/12) i_{s−1} × i_s` (Savage, Strapdown Analytics (2000), eq. (7.1.1.1-11)).
    /// None when the time tags are not increasing or fewer than two.
    pub fn new(t: &[f64], dtheta: &[Vec3], cal: &GyroCalibration) -> Option<GyroTrack> {
        if t.len() < 2 || t.len() != dtheta.len() || !t.windows(2).all(|w| w[1] > w[0]) {
            return None;
        }
        let corr = IncrementCorrector::new(cal);
        let inc: Vec<Vec3> = dtheta.iter().map(|d| corr.apply(*d)).collect();
        let mut nodes = Vec::with_capacity(t.len() + 1);
        nodes.push(t[0] - (t[1] - t[0]));
        nodes.extend_from_slice(t);
        let mut phi = Vec::with_capacity(inc.len());
        let mut q = Vec::with_capacity(inc.len() + 1);
        q.push(Quat::IDENTITY);
        for s in 0..inc.len() {
            let p = if s == 0 { inc[0] } else { vec3::axpy(inc[s], 1.0 / 12.0, vec3::cross(inc[s - 1], inc[s])) };
            phi.push(p);
            let next = q[s].mul(&Quat::from_rotvec(p));
            q.push(next.normalized().unwrap_or(next));
        }
        Some(GyroTrack { t: nodes, q, phi })
    }

    /// The attitude at `t` relative to the first node (None outside the span). Inside an increment
    /// the rate is taken linear (slope from the neighbours): the partial rotation over the fraction f
    /// is `f·φ_j + (φ_{j+1} − φ_{j−1})(f² − f)/4`, as in `astrosins_core::retime`.
    pub fn at(&self, t: f64) -> Option<Quat> {
        let n = self.t.len();
        if !(t >= self.t[0] && t <= self.t[n - 1]) {
            return None;
        }
        let j = match self.t.partition_point(|x| *x <= t) {
            0 => 0,
            k if k >= n => return Some(self.q[n - 1]),
            k => k - 1,
        };
        let f = (t - self.t[j]) / (self.t[j + 1] - self.t[j]);
        if f <= 0.0 {
            return Some(self.q[j]);
        }
        let prev = if j > 0 { self.phi[j - 1] } else { self.phi[j] };
        let next = if j + 1 < self.phi.len() { self.phi[j + 1] } else { self.phi[j] };
        let part = vec3::axpy(vec3::scale(self.phi[j], f), 0.25 * (f * f - f), vec3::sub(next, prev));
        Some(self.q[j].mul(&Quat::from_rotvec(part)))
    }

    /// Rotation R(a → b) = Q(a)~ ∘ Q(b) (body at a to body at b).
    pub fn between(&self, a: f64, b: f64) -> Option<Quat> {
        Some(self.at(a)?.conj_mul(&self.at(b)?))
    }
}

/// One second difference of the star-minus-gyro residual (module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triple {
    /// Instant of the middle sample [s].
    pub t_s: f64,
    /// s_k, body axes [rad].
    pub s_rad: Vec3,
    /// Mean body rate over the two intervals [rad/s] (norm of `omega_rad_s`).
    pub rate_rad_s: f64,
    /// Mean body-rate vector over the two intervals [rad/s], body axes.
    pub omega_rad_s: Vec3,
    /// T_k + T_{k+1} [s] (the gyro's angle-random-walk share is N² times this).
    pub span_s: f64,
}

/// The second differences of one head's samples (`t`, `q`, already the valid rows of that head in
/// time order). Pairs outside the gyro span, non-unit quaternions and unequal spacing are skipped.
pub fn second_differences(track: &GyroTrack, t: &[f64], q: &[Quat]) -> Vec<Triple> {
    let mut out = Vec::new();
    let spacing: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let med = median(&spacing);
    let mut prev: Option<(Vec3, f64, f64)> = None; // (e_k, T_k, t_k)
    for k in 1..t.len() {
        let dt = t[k] - t[k - 1];
        let ok = dt > 0.0 && dt <= 10.0 * med && unit(&q[k]) && unit(&q[k - 1]);
        let Some(r) = track.between(t[k - 1], t[k]).filter(|_| ok) else {
            prev = None;
            continue;
        };
        let pred = q[k - 1].mul(&r);
        let e = pred.conj_mul(&q[k]).to_rotvec();
        if let Some((e_prev, dt_prev, _)) = prev {
            if (dt - dt_prev).abs() <= SPACING_TOL * dt.max(dt_prev) {
                let s = vec3::sub(e, r.rotate_inverse(e_prev));
                let turned = track.between(t[k - 2], t[k]).map(|x| x.to_rotvec()).unwrap_or([0.0; 3]);
                let w = vec3::scale(turned, 1.0 / (dt + dt_prev));
                out.push(Triple {
                    t_s: t[k - 1],
                    s_rad: s,
                    rate_rad_s: vec3::norm(w),
                    omega_rad_s: w,
                    span_s: dt + dt_prev,
                });
            }
        }
        prev = Some((e, dt, t[k]));
    }
    out
}

fn unit(q: &Quat) -> bool {
    q.is_finite() && (q.norm() - 1.0).abs() <= 1e-6
}

fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut w = v.to_vec();
    w.sort_by(f64::total_cmp);
    let n = w.len();
    if n % 2 == 1 {
        w[n / 2]
    } else {
        0.5 * (w[n / 2 - 1] + w[n / 2])
    }
}

/// Robust second moment of the (mean-removed) vectors `v_i/scale_i`: the clipped mean of v vᵀ
/// (module doc). Returns (moment, mean, kept mask).
pub fn robust_second_moment(v: &[Vec3], scale: &[f64]) -> ([[f64; 3]; 3], Vec3, Vec<bool>) {
    let limit = chi2_quantile(1.0 - CLIP_TAIL_PROB, 3.0);
    let mut keep = vec![true; v.len()];
    let mut result = ([[0.0; 3]; 3], [0.0; 3]);
    for _ in 0..50 {
        let n = keep.iter().filter(|k| **k).count();
        if n < 4 {
            break;
        }
        let mut mean = [0.0; 3];
        for (i, x) in v.iter().enumerate().filter(|(i, _)| keep[*i]) {
            mean = vec3::axpy(mean, 1.0 / (n as f64 * scale[i]), *x);
        }
        let mut m = [[0.0; 3]; 3];
        for (i, x) in v.iter().enumerate().filter(|(i, _)| keep[*i]) {
            let d = vec3::sub(vec3::scale(*x, 1.0 / scale[i]), mean);
            for a in 0..3 {
                for b in 0..3 {
                    m[a][b] += d[a] * d[b] / (n as f64 - 1.0);
                }
            }
        }
        result = (m, mean);
        let flat: Vec<f64> = m.iter().flatten().copied().collect();
        let Some((_, inv)) = solve_spd(&flat, &[0.0; 3], 3) else { break };
        let mut changed = false;
        for (i, x) in v.iter().enumerate() {
            let d = vec3::sub(vec3::scale(*x, 1.0 / scale[i]), mean);
            let d2: f64 = (0..3).map(|a| (0..3).map(|b| d[a] * inv[a * 3 + b] * d[b]).sum::<f64>()).sum();
            let k = d2 <= limit;
            changed |= k != keep[i];
            keep[i] = k;
        }
        if !changed {
            break;
        }
    }
    (result.0, result.1, keep)
}

/// The star noise of one head (or of the combined stream) learned from its triples.
#[derive(Clone, Debug, PartialEq)]
pub struct StarNoiseEstimate {
    /// Triples formed, and left out by the clip.
    pub n_triples: usize,
    pub n_clipped: usize,
    /// Σ, body axes [rad²], at zero body rate when a rate gain is reported.
    pub cov_rad2: [[f64; 3]; 3],
    /// Eigenvalues of Σ (ascending) [rad²], those the data cannot tell apart pooled
    /// ([`equal_eigenvalue_groups`]), and its eigenvectors (columns; the last is the axis of the
    /// largest noise: a single head's boresight).
    pub principal_var_rad2: [f64; 3],
    pub principal_axes: [[f64; 3]; 3],
    /// EDF of each principal variance (after the gyro share).
    pub principal_edf: [f64; 3],
    /// Per rate bin: (mean |ω| [rad/s], σ per axis [rad], its standard error [rad], triples).
    pub rate_bins: Vec<(f64, f64, f64, usize)>,
    /// σ(ω) = σ0(1 + k|ω|[°/s]): k [1/(°/s)] and its standard error (max(k, 0) scales `cov_rad2`
    /// to zero rate; NaN with fewer than two bins: no scaling); `rate_gain_significant` when k
    /// exceeds [`RATE_GAIN_Z`] standard errors (the growth the data shows beyond doubt).
    pub rate_gain_per_deg_s: f64,
    pub rate_gain_sigma_per_deg_s: f64,
    pub rate_gain_significant: bool,
    /// The time-tag jitter ([`crate::star_time`]): σ_t [s], the standard error of σ_t² [s²], and
    /// whether it is reported (then Σ, its principal values and the rate gain are the tag-free fit's).
    pub time_sigma_s: f64,
    pub time_var_se_s2: f64,
    pub time_sigma_significant: bool,
}

/// Star noise from one head's triples with the gyro's share removed: `arw2_rad2_s` = N² [rad²/s]
/// and its variance, `quant2_rad2` = Q² [rad²] (module doc).
pub fn estimate_star_noise(triples: &[Triple], arw2_rad2_s: f64, arw2_var: f64, quant2_rad2: f64) -> StarNoiseEstimate {
    let n = triples.len();
    let v: Vec<Vec3> = triples.iter().map(|x| x.s_rad).collect();
    let gyro = |x: &Triple| arw2_rad2_s * x.span_s + 6.0 * quant2_rad2;
    // First pass: no rate scaling; the bins (whitened by this pass's moment) and the rate gain;
    // then Σ at zero rate.
    let ones = vec![1.0; n];
    let (m_all, _, keep) = robust_second_moment(&v, &ones);
    let bins = rate_bins(triples, &keep, &gyro, &m_all);
    let (k, k_sigma) = fit_rate_gain(&bins);
    let fitted = k.is_finite() && k_sigma.is_finite();
    let significant = fitted && k > RATE_GAIN_Z * k_sigma;
    // Any fitted gain is applied (≥ 0): a hard threshold would bias σ0 where the gain is real but
    // under RATE_GAIN_Z; its error enters each σ's EDF.
    let gain = if fitted { k.max(0.0) } else { 0.0 };
    let scale: Vec<f64> = triples.iter().map(|x| 1.0 + gain * x.rate_rad_s / RAD_PER_DEG).collect();
    let (m, _, keep) = robust_second_moment(&v, &scale);
    let used: Vec<usize> = (0..n).filter(|i| keep[*i]).collect();
    let nu = used.len().max(1) as f64;
    // The gyro share, brought to the zero-rate scale like the triples: mean of G_i/scale_i².
    let g: f64 = used.iter().map(|&i| gyro(&triples[i]) / scale[i].powi(2)).sum::<f64>() / nu;
    let g_var: f64 = {
        let span: f64 = used.iter().map(|&i| triples[i].span_s / scale[i].powi(2)).sum::<f64>() / nu;
        span * span * arw2_var
    };
    let mut cov = [[0.0; 3]; 3];
    let (vals, vecs) = sym3_eigen(&m);
    // d(6λ_star)/dk of each principal variance (the zero-rate extrapolation's sensitivity to the
    // fitted gain): M(k) = mean s sᵀ/scale², dM/dk = mean −2(ω/°/s) s sᵀ/scale³, likewise the gyro share.
    let dk = |i: usize| -> f64 {
        if gain <= 0.0 {
            return 0.0;
        }
        let axis = [vecs[0][i], vecs[1][i], vecs[2][i]];
        used.iter()
            .map(|&j| {
                let w = -2.0 * (triples[j].rate_rad_s / RAD_PER_DEG) / scale[j].powi(3);
                w * (vec3::dot(axis, triples[j].s_rad).powi(2) - gyro(&triples[j]))
            })
            .sum::<f64>()
            / nu
    };
    let edf_s = EDF_PER_TRIPLE * nu;
    // Principal variances pooled where the data cannot tell them apart (sample eigenvalues of equal
    // true ones repel: the smaller reads low, the larger high).
    let groups = equal_eigenvalue_groups(&vals, edf_s);
    let mut pv = [0.0; 3];
    let mut pedf = [0.0; 3];
    for group in &groups {
        let q = group.len() as f64;
        let lam: f64 = group.iter().map(|&i| vals[i]).sum::<f64>() / q;
        let star = (lam - g) / 6.0;
        // Sampling (χ² EDF, independent across the group's axes), and the errors every axis shares:
        // the gyro share's and the gain's (delta method).
        let sampling: f64 = group.iter().map(|&i| 2.0 * vals[i] * vals[i] / edf_s).sum::<f64>() / (q * q);
        let gain: f64 = group.iter().map(|&i| dk(i)).sum::<f64>() / q * k_sigma;
        let var = (sampling + g_var + gain * gain) / 36.0;
        for &i in group {
            pv[i] = star;
            pedf[i] = if star > 0.0 { 2.0 * star * star / var } else { 0.0 };
        }
    }
    // Σ with the pooled principal variances (same trace).
    for a in 0..3 {
        for b in 0..3 {
            cov[a][b] = (0..3).map(|i| vecs[a][i] * pv[i] * vecs[b][i]).sum();
        }
    }
    let plain = StarNoiseEstimate {
        n_triples: n,
        n_clipped: n - used.len(),
        cov_rad2: cov,
        principal_var_rad2: pv,
        principal_axes: vecs,
        principal_edf: pedf,
        rate_bins: bins,
        rate_gain_per_deg_s: k,
        rate_gain_sigma_per_deg_s: k_sigma,
        rate_gain_significant: significant,
        time_sigma_s: 0.0,
        time_var_se_s2: f64::INFINITY,
        time_sigma_significant: false,
    };
    crate::star_time::with_time_tags(triples, &keep, &gyro, plain)
}

/// Groups of equal principal variances: the sample eigenvalues `vals` (ascending) of a covariance
/// with `edf` degrees of freedom each pass Anderson's test of equal roots, `ν(q ln λ̄ − Σ ln λ_i) ~
/// χ²(q(q + 1)/2 − 1)` (Anderson, Ann. Math. Statist. 34 (1963), §7), at [`EQUAL_ROOTS_PROB`]: all
/// three (an isotropic head), else the adjacent pair of the smaller statistic (a head's two
/// cross-boresight axes), else none.
pub fn equal_eigenvalue_groups(vals: &[f64; 3], edf: f64) -> Vec<Vec<usize>> {
    let stat = |idx: &[usize]| -> f64 {
        if idx.iter().any(|&i| vals[i] <= 0.0) {
            return f64::INFINITY;
        }
        let q = idx.len() as f64;
        let mean = idx.iter().map(|&i| vals[i]).sum::<f64>() / q;
        edf * (q * mean.ln() - idx.iter().map(|&i| vals[i].ln()).sum::<f64>())
    };
    let limit = |q: f64| chi2_quantile(1.0 - EQUAL_ROOTS_PROB, q * (q + 1.0) / 2.0 - 1.0);
    if stat(&[0, 1, 2]) <= limit(3.0) {
        return vec![vec![0, 1, 2]];
    }
    let (s01, s12) = (stat(&[0, 1]), stat(&[1, 2]));
    if s01.min(s12) <= limit(2.0) {
        if s01 <= s12 {
            return vec![vec![0, 1], vec![2]];
        }
        return vec![vec![0], vec![1, 2]];
    }
    vec![vec![0], vec![1], vec![2]]
}

/// σ in each rate bin with enough triples: (mean |ω|, σ per axis [rad], its standard error, count).
/// The triples are whitened by the whole record's moment `m_all` first (W = M^{-1/2}: every axis of
/// an anisotropic head weighs alike, and the bin's three whitened axes are independent with equal
/// variance, so its EDF is 3·36n/70); the bin's level, the mean |W s|²/3 less the whitened gyro
/// share, is (1 + k|ω|)² times that at zero rate, reported back as σ per axis (×√(tr(Σ)/3) of the
/// record over its whitened level).
fn rate_bins(
    triples: &[Triple],
    keep: &[bool],
    gyro: &dyn Fn(&Triple) -> f64,
    m_all: &[[f64; 3]; 3],
) -> Vec<(f64, f64, f64, usize)> {
    let (vals, vecs) = sym3_eigen(m_all);
    if vals[0] <= 0.0 {
        return Vec::new();
    }
    // W = V diag(λ^{-1/2}) Vᵀ; tr(W Wᵀ) = Σ 1/λ.
    let white = |x: Vec3| -> Vec3 {
        let mut out = [0.0; 3];
        for i in 0..3 {
            let axis = [vecs[0][i], vecs[1][i], vecs[2][i]];
            out = vec3::axpy(out, vec3::dot(axis, x) / vals[i].sqrt(), axis);
        }
        out
    };
    let tr_ww: f64 = vals.iter().map(|l| 1.0 / l).sum();
    let level = |idx: &[usize]| -> (f64, f64) {
        let n = idx.len() as f64;
        let ss: f64 = idx.iter().map(|&i| vec3::norm2(white(triples[i].s_rad))).sum::<f64>() / (3.0 * n);
        let g: f64 = idx.iter().map(|&i| gyro(&triples[i])).sum::<f64>() / n;
        (ss - g * tr_ww / 3.0, ss)
    };
    let all: Vec<usize> = (0..triples.len()).filter(|&i| keep[i]).collect();
    let (u_all, _) = level(&all);
    let g_all: f64 = all.iter().map(|&i| gyro(&triples[i])).sum::<f64>() / all.len().max(1) as f64;
    let sigma2_all = (m_all[0][0] + m_all[1][1] + m_all[2][2] - 3.0 * g_all) / 18.0;
    if !(u_all > 0.0 && sigma2_all > 0.0) {
        return Vec::new();
    }
    let mut out = Vec::new();
    for w in RATE_BIN_EDGES_DEG_S.windows(2) {
        let (lo, hi) = (w[0] * RAD_PER_DEG, w[1] * RAD_PER_DEG);
        let idx: Vec<usize> =
            all.iter().copied().filter(|&i| triples[i].rate_rad_s >= lo && triples[i].rate_rad_s < hi).collect();
        if idx.len() < MIN_TRIPLES_PER_BIN {
            continue;
        }
        let (u, ss) = level(&idx);
        if u <= 0.0 {
            continue;
        }
        let n = idx.len() as f64;
        let rate: f64 = idx.iter().map(|&i| triples[i].rate_rad_s).sum::<f64>() / n;
        let edf = 3.0 * EDF_PER_TRIPLE * n * (u / ss);
        let sigma = (u / u_all * sigma2_all).sqrt();
        out.push((rate, sigma, sigma / (2.0 * edf).sqrt(), idx.len()));
    }
    out
}

/// Weighted line σ = a + c·|ω|[°/s] through the bins; k = c/a and its standard error (delta method).
/// NaN when fewer than two bins.
pub(crate) fn fit_rate_gain(bins: &[(f64, f64, f64, usize)]) -> (f64, f64) {
    if bins.len() < 2 {
        return (f64::NAN, f64::NAN);
    }
    let mut ata = [0.0; 4];
    let mut aty = [0.0; 2];
    for &(w, s, se, _) in bins {
        let x = w / RAD_PER_DEG;
        let wt = 1.0 / (se * se);
        ata[0] += wt;
        ata[1] += wt * x;
        ata[3] += wt * x * x;
        aty[0] += wt * s;
        aty[1] += wt * x * s;
    }
    ata[2] = ata[1];
    let Some((p, cov)) = solve_spd(&ata, &aty, 2) else { return (f64::NAN, f64::NAN) };
    let (a, c) = (p[0], p[1]);
    let k = c / a;
    // var(c/a) ≈ (1/a²)var(c) + (c²/a⁴)var(a) − 2(c/a³)cov(a, c).
    let var = cov[3] / (a * a) + c * c / a.powi(4) * cov[0] - 2.0 * c / a.powi(3) * cov[1];
    (k, var.max(0.0).sqrt())
}
