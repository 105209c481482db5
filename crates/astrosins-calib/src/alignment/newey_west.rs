//! Newey–West (1987, Econometrica 55(3), "A simple, positive semi-definite, heteroskedasticity and
//! autocorrelation consistent covariance matrix") sums over the lagged pairs of a rate series.
//!
//! The SG-differentiated rates are correlated over the filter window, so the covariance of an
//! estimator Σ e_k is Σ_k Σ_l w(|k − l|) e_k e_lᵀ over the pairs up to a maximum lag, with the
//! Bartlett weights w(L) = 1 − L/(L_max + 1), which keep the estimate positive semi-definite. The
//! series may have holes (invalid AS samples): a pair's lag is counted in AS periods from the time
//! tags, and pairs whose time difference is not a whole number of periods are skipped.

/// Time differences within this fraction of To of a whole number of periods count as that lag.
pub const LAG_TOL: f64 = 1e-3;

/// The Bartlett weight of lag `lag` for the maximum lag `lag_max`.
#[must_use]
pub fn bartlett_weight(lag: usize, lag_max: usize) -> f64 {
    1.0 - lag as f64 / (lag_max as f64 + 1.0)
}

/// A pair (k, l ≥ k) of samples `lag` periods apart.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairWeight {
    pub k: usize,
    pub l: usize,
    pub lag: usize,
    /// The Bartlett weight, doubled for k ≠ l (the pair stands for (k, l) and (l, k)).
    pub weight: f64,
}

/// Calls `f` for every pair k ≤ l of the samples at times `t` (increasing) whose time difference is a
/// whole number `lag ≤ lag_max` of `period_s` (within [`LAG_TOL`]), k in order, l in order for each k.
pub fn bartlett_pairs(t: &[f64], period_s: f64, lag_max: usize, mut f: impl FnMut(PairWeight)) {
    let n = t.len();
    for k in 0..n {
        for l in k..n.min(k + lag_max + 1) {
            let lag_t = (t[l] - t[k]) / period_s;
            let lag = lag_t.round() as usize;
            if lag > lag_max || (lag_t - lag as f64).abs() > LAG_TOL {
                continue;
            }
            let weight = bartlett_weight(lag, lag_max) * if l != k { 2.0 } else { 1.0 };
            f(PairWeight { k, l, lag, weight });
        }
    }
}
