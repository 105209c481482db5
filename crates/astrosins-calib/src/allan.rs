//! Overlapping Allan deviation of gyro increments with confidence intervals, and the fit of the
//! IEEE Std 952-1997 (Annex C) noise terms.
//!
//! **Estimator** (Riley, NIST SP 1065 (2008), eq. (14), the overlapping Allan variance from phase):
//! the increments `dθ_s` [rad] over `τ0` are the rate samples `y_s = dθ_s/τ0`, their running sum
//! the phase `x_k = Σ_{s<k} dθ_s` (N = n + 1 points, the mean rate removed first, as allantools does,
//! so a large mean does not eat the precision), and
//! `σ²(mτ0) = Σ_{i=0}^{N−2m−1} (x_{i+2m} − 2x_{i+m} + x_i)² / (2 (N − 2m) (mτ0)²)`.
//!
//! **Confidence intervals**: `[σ²·edf/χ²_{1−p/2}(edf), σ²·edf/χ²_{p/2}(edf)]` (SP 1065 eq. (45)) with
//! the equivalent degrees of freedom of SP 1065 Table 5 (the simple approximations, by the dominant
//! power-law noise type: white PM for quantization, white FM for angle random walk, flicker FM for
//! bias instability, random-walk FM for rate random walk).
//!
//! **Fit** (IEEE Std 952-1997, Annex C, eq. (C.15)–(C.19)):
//! `σ²(τ) = 3Q²/τ² + N²/τ + (2 ln2/π) B² + K²τ/3`, linear in (Q², N², B², K²): weighted least squares
//! with non-negative coefficients (exact, by enumeration of the active sets of ≤ 4 unknowns), the weight
//! of each τ the inverse variance of its σ² estimate, `2σ⁴/edf`, iterated with σ² and edf taken from
//! the model (weights from the measured σ² would favour the points that fell low).

use crate::stats::{chi2_quantile, solve_spd};

/// ln 2 factor of the bias-instability plateau: σ²_B = (2 ln 2/π) B² (IEEE 952 eq. (C.17)).
pub const BIAS_INSTABILITY_FACTOR: f64 = 2.0 * core::f64::consts::LN_2 / core::f64::consts::PI;
/// Number of noise terms of the IEEE 952 model, in the order Q, N, B, K.
pub const TERMS: usize = 4;
/// Reweighting passes of the fit (the weights converge in two or three).
const FIT_PASSES: usize = 6;

/// Power-law noise type (SP 1065 §5.2.1; α = exponent of f in the rate PSD).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NoiseType {
    /// α = +2: white PM, the quantization term Q.
    WhitePm,
    /// α = 0: white FM, angle random walk N.
    WhiteFm,
    /// α = −1: flicker FM, bias instability B.
    FlickerFm,
    /// α = −2: random-walk FM, rate random walk K.
    RandomWalkFm,
}

impl NoiseType {
    /// The type whose IEEE 952 term is `TERMS`-index `i` (0 = Q, 1 = N, 2 = B, 3 = K).
    pub fn of_term(i: usize) -> NoiseType {
        match i {
            0 => NoiseType::WhitePm,
            1 => NoiseType::WhiteFm,
            2 => NoiseType::FlickerFm,
            _ => NoiseType::RandomWalkFm,
        }
    }
}

/// One cluster time of an Allan deviation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AllanPoint {
    /// Averaging factor m (τ = m·τ0).
    pub m: usize,
    /// Cluster time τ [s].
    pub tau_s: f64,
    /// Overlapping Allan variance [rad²/s²].
    pub avar: f64,
    /// Number of second differences summed (N − 2m).
    pub n_terms: usize,
}

/// Octave-spaced averaging factors 1, 2, 4, … keeping at least `min_terms` second differences each
/// (an n-increment record has N = n + 1 phase points, N − 2m differences).
pub fn octave_factors(n_increments: usize, min_terms: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let mut m = 1usize;
    while n_increments + 1 >= 2 * m + min_terms.max(1) {
        out.push(m);
        m *= 2;
    }
    out
}

/// Phase (running sum of the mean-removed increments), N = n + 1 points starting at 0.
pub fn phase_from_increments(dtheta: &[f64]) -> Vec<f64> {
    let mean = if dtheta.is_empty() { 0.0 } else { dtheta.iter().sum::<f64>() / dtheta.len() as f64 };
    let mut x = Vec::with_capacity(dtheta.len() + 1);
    x.push(0.0);
    let mut acc = 0.0;
    for d in dtheta {
        acc += d - mean;
        x.push(acc);
    }
    x
}

/// Overlapping Allan variance at each averaging factor (module doc). Factors with no second
/// difference (2m ≥ N) are skipped.
pub fn overlapping_avar(dtheta: &[f64], tau0_s: f64, factors: &[usize]) -> Vec<AllanPoint> {
    overlapping_avar_clipped(dtheta, tau0_s, factors, None).into_iter().map(|(p, _)| p).collect()
}

/// [`overlapping_avar`] with the second differences beyond `clip_sigma` times their RMS left out,
/// iterated until none is (`None`: every difference kept). Returns each point with the number of
/// differences left out. For Gaussian differences a 5σ clip removes 6e-7 of them and lowers σ² by
/// < 1e-5 relative; a burst of unmodelled motion (a maneuver's jerk) or an outlier stands far above.
pub fn overlapping_avar_clipped(
    dtheta: &[f64],
    tau0_s: f64,
    factors: &[usize],
    clip_sigma: Option<f64>,
) -> Vec<(AllanPoint, usize)> {
    let x = phase_from_increments(dtheta);
    let big_n = x.len();
    let mut out = Vec::with_capacity(factors.len());
    for &m in factors {
        if m == 0 || 2 * m >= big_n {
            continue;
        }
        let d: Vec<f64> = (0..big_n - 2 * m).map(|i| x[i + 2 * m] - 2.0 * x[i + m] + x[i]).collect();
        let (s, kept) = clipped_sum_of_squares(&d, clip_sigma);
        let tau = m as f64 * tau0_s;
        let avar = if kept > 0 { s / (2.0 * kept as f64 * tau * tau) } else { f64::NAN };
        out.push((AllanPoint { m, tau_s: tau, avar, n_terms: kept }, d.len() - kept));
    }
    out
}

/// Σd² over the values within `clip_sigma`·RMS (iterated to a fixed point) and how many were kept.
fn clipped_sum_of_squares(d: &[f64], clip_sigma: Option<f64>) -> (f64, usize) {
    let mut s: f64 = d.iter().map(|v| v * v).sum();
    let mut kept = d.len();
    let Some(k) = clip_sigma else { return (s, kept) };
    for _ in 0..50 {
        if kept == 0 {
            break;
        }
        let limit2 = k * k * s / kept as f64;
        let (s_new, kept_new) =
            d.iter().filter(|v| *v * *v <= limit2).fold((0.0, 0usize), |a, v| (a.0 + v * v, a.1 + 1));
        if kept_new == kept {
            break;
        }
        (s, kept) = (s_new, kept_new);
    }
    (s, kept)
}

/// Savitzky–Golay weights of the centred quadratic (= cubic) smoother over 2L + 1 samples,
/// `h_j = 3(3L² + 3L − 1 − 5j²) / ((2L − 1)(2L + 1)(2L + 3))` (Savitzky & Golay, Anal. Chem. 36
/// (1964), Table I; closed form e.g. Gorry, Anal. Chem. 62 (1990)).
pub fn sg_quadratic_weights(half: usize) -> Vec<f64> {
    let l = half as f64;
    let den = (2.0 * l - 1.0) * (2.0 * l + 1.0) * (2.0 * l + 3.0);
    (0..=2 * half)
        .map(|i| {
            let j = i as f64 - l;
            3.0 * (3.0 * l * l + 3.0 * l - 1.0 - 5.0 * j * j) / den
        })
        .collect()
}

/// The increments with the body motion removed: `r_s = dθ_s − Σ_j h_j dθ_{s+j}` (quadratic SG of
/// half-width `half`), for the interior samples s = L … n − L − 1. The true rate is smooth over
/// 2L + 1 increments (its quadratic part is removed exactly), the sensor noise is not; what the
/// smoother takes of the noise is known exactly ([`motion_removed_basis`]).
pub fn motion_removed(dtheta: &[f64], half: usize) -> Vec<f64> {
    let h = sg_quadratic_weights(half);
    if dtheta.len() <= 2 * half {
        return Vec::new();
    }
    (half..dtheta.len() - half)
        .map(|s| dtheta[s] - h.iter().enumerate().map(|(j, w)| w * dtheta[s + j - half]).sum::<f64>())
        .collect()
}

/// The IEEE 952 basis of the Allan variance of [`motion_removed`] increments at τ = m·τ0, exact
/// for the two noise terms the short cluster times resolve: white increment noise (N) and white
/// angle quantization (Q, the increment error e_s − e_{s−1}). The second difference at lag m is the
/// FIR `c = g − g∗h` on the raw increments (g = −1 over m samples, then +1 over m), so
/// `σ² = N²τ0·Σc² / (2τ²) + Q²·Σ(c_l − c_{l+1})² / (2τ²)`. Without the smoother Σc² = 2m and
/// Σ(Δc)² = 6, the raw `N²/τ` and `3Q²/τ²`. B and K (long-τ terms) are removed with the motion: 0.
pub fn motion_removed_basis(tau0_s: f64, m: usize, half: usize) -> [f64; TERMS] {
    let h = sg_quadratic_weights(half);
    let len = 2 * m + 2 * half;
    let mut c = vec![0.0; len];
    for k in 0..2 * m {
        let g = if k < m { -1.0 } else { 1.0 };
        c[k + half] += g;
        for (j, w) in h.iter().enumerate() {
            // r_{i+k} = dθ_{i+k} − Σ_j h_j dθ_{i+k+j−L}: raw index k + j (offset by L).
            c[k + j] -= g * w;
        }
    }
    let s_white: f64 = c.iter().map(|v| v * v).sum();
    let mut s_diff = c[0] * c[0] + c[len - 1] * c[len - 1];
    for l in 1..len {
        s_diff += (c[l] - c[l - 1]).powi(2);
    }
    let tau = m as f64 * tau0_s;
    [s_diff / (2.0 * tau * tau), s_white * tau0_s / (2.0 * tau * tau), 0.0, 0.0]
}

/// Equivalent degrees of freedom of the overlapping Allan variance, NIST SP 1065 Table 5 (simple
/// approximations); `n_phase` = N phase points, `m` the averaging factor.
pub fn edf_simple(n_phase: usize, m: usize, noise: NoiseType) -> f64 {
    let n = n_phase as f64;
    let m = m as f64;
    match noise {
        NoiseType::WhitePm => (n + 1.0) * (n - 2.0 * m) / (2.0 * (n - m)),
        NoiseType::WhiteFm => (3.0 * (n - 1.0) / (2.0 * m) - 2.0 * (n - 2.0) / n) * (4.0 * m * m / (4.0 * m * m + 5.0)),
        NoiseType::FlickerFm => {
            if m < 1.5 {
                2.0 * (n - 2.0) / (2.3 * n - 4.9)
            } else {
                5.0 * n * n / (4.0 * m * (n + 3.0 * m))
            }
        }
        NoiseType::RandomWalkFm => {
            (n - 2.0) / (m * (n - 3.0) * (n - 3.0)) * ((n - 1.0) * (n - 1.0) - 3.0 * m * (n - 1.0) + 4.0 * m * m)
        }
    }
}

/// The deviation interval `[lo, hi]` at two-sided confidence `ci` (e.g. 0.683) of a deviation with
/// `edf` degrees of freedom (SP 1065 eq. (45)).
pub fn deviation_interval(dev: f64, edf: f64, ci: f64) -> (f64, f64) {
    let p = 0.5 * (1.0 - ci);
    let lo = chi2_quantile(1.0 - p, edf);
    let hi = chi2_quantile(p, edf);
    (dev * (edf / lo).sqrt(), dev * (edf / hi).sqrt())
}

/// The IEEE 952 basis at τ: σ² = Σ_i c_i·basis_i with c = (Q², N², B², K²).
pub fn ieee952_basis(tau_s: f64) -> [f64; TERMS] {
    [3.0 / (tau_s * tau_s), 1.0 / tau_s, BIAS_INSTABILITY_FACTOR, tau_s / 3.0]
}

/// Result of [`fit_noise_terms`].
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseFit {
    /// Coefficients (Q², N², B², K²) [rad², rad²/s, rad²/s², rad²/s³], ≥ 0 (0 = not resolved).
    pub coef: [f64; TERMS],
    /// Their covariance from the weighted least squares (zero rows for coefficients held at 0).
    pub cov: [[f64; TERMS]; TERMS],
    /// The EDF used at each point (of the dominant term of the fitted model there).
    pub edf: Vec<f64>,
    /// The dominant term at each point (index into Q, N, B, K).
    pub dominant: Vec<usize>,
    /// Weighted residual sum of squares (χ² of the fit, ≈ points − terms when the model holds).
    pub chi2: f64,
}

/// Fits `avar[i] ≈ Σ_j coef_j·basis[i][j]` with coef ≥ 0 on the terms allowed by `use_term`
/// (module doc). `n_phase` and `factors` give each point's EDF (SP 1065 Table 5) by the dominant
/// term of the model; `n_eff_scale` multiplies every EDF (e.g. 3 for the mean of three axes).
pub fn fit_noise_terms(
    avar: &[f64],
    basis: &[[f64; TERMS]],
    n_phase: usize,
    factors: &[usize],
    use_term: [bool; TERMS],
    edf_scale: f64,
) -> NoiseFit {
    let np = avar.len();
    let mut model: Vec<f64> = avar.to_vec();
    let mut best = NoiseFit {
        coef: [0.0; TERMS],
        cov: [[0.0; TERMS]; TERMS],
        edf: vec![1.0; np],
        dominant: vec![1; np],
        chi2: f64::INFINITY,
    };
    for _ in 0..FIT_PASSES {
        let mut dominant = Vec::with_capacity(np);
        let mut edf = Vec::with_capacity(np);
        for i in 0..np {
            let d = dominant_term(&basis[i], &best.coef, use_term);
            dominant.push(d);
            edf.push(edf_simple(n_phase, factors[i], NoiseType::of_term(d)).max(1.0) * edf_scale);
        }
        let w: Vec<f64> = (0..np).map(|i| edf[i] / (2.0 * model[i].max(f64::MIN_POSITIVE).powi(2))).collect();
        let (coef, cov, chi2) = nnls_enumerate(avar, basis, &w, use_term);
        model = (0..np).map(|i| dot(&basis[i], &coef)).collect();
        best = NoiseFit { coef, cov, edf, dominant, chi2 };
        if model.iter().any(|v| *v <= 0.0) {
            // A model that vanishes somewhere (every term 0) cannot weight: keep the measured weights.
            model = avar.to_vec();
        }
    }
    best
}

fn dot(a: &[f64; TERMS], b: &[f64; TERMS]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The term contributing most at a point (white FM before any fit).
fn dominant_term(basis: &[f64; TERMS], coef: &[f64; TERMS], use_term: [bool; TERMS]) -> usize {
    let mut best = (1usize, 0.0f64);
    for j in 0..TERMS {
        let c = basis[j] * coef[j];
        if use_term[j] && c > best.1 {
            best = (j, c);
        }
    }
    best.0
}

/// Non-negative weighted least squares by enumeration: every subset of the allowed terms is solved
/// unconstrained; the feasible (all ≥ 0) solution of least weighted residual wins. Exact for ≤ 4
/// unknowns (16 subsets) and free of the iteration limits of active-set methods.
fn nnls_enumerate(
    y: &[f64],
    basis: &[[f64; TERMS]],
    w: &[f64],
    use_term: [bool; TERMS],
) -> ([f64; TERMS], [[f64; TERMS]; TERMS], f64) {
    let mut best: ([f64; TERMS], [[f64; TERMS]; TERMS], f64) = ([0.0; TERMS], [[0.0; TERMS]; TERMS], f64::INFINITY);
    for mask in 0u32..(1 << TERMS) {
        let cols: Vec<usize> = (0..TERMS).filter(|&j| mask & (1 << j) != 0 && use_term[j]).collect();
        if cols.len() != (mask.count_ones() as usize) {
            continue;
        }
        let p = cols.len();
        let mut ata = vec![0.0; p * p];
        let mut aty = vec![0.0; p];
        for i in 0..y.len() {
            for (a, &ja) in cols.iter().enumerate() {
                aty[a] += w[i] * basis[i][ja] * y[i];
                for (b, &jb) in cols.iter().enumerate() {
                    ata[a * p + b] += w[i] * basis[i][ja] * basis[i][jb];
                }
            }
        }
        let Some((sol, inv)) = solve_spd(&ata, &aty, p) else { continue };
        if sol.iter().any(|c| *c < 0.0) {
            continue;
        }
        let mut coef = [0.0; TERMS];
        let mut cov = [[0.0; TERMS]; TERMS];
        for (a, &ja) in cols.iter().enumerate() {
            coef[ja] = sol[a];
            for (b, &jb) in cols.iter().enumerate() {
                cov[ja][jb] = inv[a * p + b];
            }
        }
        let chi2: f64 = (0..y.len()).map(|i| w[i] * (y[i] - dot(&basis[i], &coef)).powi(2)).sum();
        if chi2 < best.2 {
            best = (coef, cov, chi2);
        }
    }
    best
}
