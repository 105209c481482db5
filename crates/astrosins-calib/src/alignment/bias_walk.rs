//! The gyro bias of the noise-weighted fit as a random walk (the rate random walk K of IEEE Std
//! 952-1997 Annex C): b(t) piecewise linear between knots (hat functions φ_j), the knot values with
//! the prior `β_{j+1} − β_j ~ N(0, K² Δt_j I)` and a free level. One knot is the constant bias of
//! the paper's eq. (1).
//!
//! A bias that wanders correlates with the maneuvers; held constant it leaks into m̂ and Δ̂ and the
//! errors exceed their σ (docs/calibration.md, measured on the agile scenario). The maneuvering
//! data that calibrate cannot resolve K by an Allan deviation (the motion dominates the long cluster
//! times), so when K is not given it is learned from the pass itself: the K that maximises the
//! restricted likelihood of the residuals (Patterson & Thompson 1971, Biometrika 58(3); for a
//! random-walk variance, Harvey, *Forecasting, Structural Time Series Models and the Kalman
//! Filter*, 1989, §3.4), with m, Δ and the bias level integrated out:
//! `−2 ln L_R(K) = min_x [(r − J x)ᵀ Σ⁻¹ (r − J x) + βᵀ Q_K β] + ln det(JᵀΣ⁻¹J + Q_K) − ln det⁺ Q_K`.

// Small dense-matrix loops read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use super::linalg;
use astrosins_core::math::{vec3, Vec3};

/// Default knot spacing [s]: the bias between knots is linear, so a random walk deviates from it
/// by K·√(Δt/6) RMS (0.0026″/s at the agile scenario's 0.002″/s/√s): a tenth of what reaches m̂
/// and Δ̂ at 60 s spacing.
pub const DEFAULT_KNOT_SPACING_S: f64 = 10.0;
/// At most this many knots (long passes get a wider spacing: the normal matrix grows as its square).
pub const MAX_KNOTS: usize = 61;
/// A knot interval needs at least this many samples (two windows); shorter ones are merged.
const MIN_SAMPLES_PER_KNOT_INTERVAL: usize = 26;
/// The search range of K [rad/s/√s]: 1e-7 to 0.1 ″/s/√s. At the lower end the bias moves by
/// 2e-6″/s over 300 s (constant for every purpose); the upper end is far beyond any gyro.
const K_MIN: f64 = 1e-7 * ARCSEC;
const K_MAX: f64 = 1e-1 * ARCSEC;
const ARCSEC: f64 = core::f64::consts::PI / 180.0 / 3600.0;
/// Log-spaced grid points of the search, then golden-section steps inside the best bracket.
const K_GRID: usize = 25;
const K_GOLDEN_STEPS: usize = 20;

/// Knot times over the span of `t`: equally spaced at most `spacing_s` apart (wider when that would
/// exceed [`MAX_KNOTS`]), intervals with too few samples merged; one knot when `spacing_s` is 0 or
/// the span is shorter.
#[must_use]
pub fn bias_knots(t: &[f64], spacing_s: f64) -> Vec<f64> {
    let (Some(&t0), Some(&t1)) = (t.first(), t.last()) else { return vec![0.0] };
    if !(spacing_s > 0.0 && spacing_s.is_finite()) || t1 - t0 <= spacing_s {
        return vec![t0];
    }
    let nk = (((t1 - t0) / spacing_s).ceil() as usize + 1).min(MAX_KNOTS);
    let mut knots: Vec<f64> = (0..nk).map(|i| t0 + (t1 - t0) * i as f64 / (nk - 1) as f64).collect();
    loop {
        let counts: Vec<usize> =
            knots.windows(2).map(|w| t.iter().filter(|x| **x >= w[0] && **x <= w[1]).count()).collect();
        let Some(bad) = counts.iter().position(|c| *c < MIN_SAMPLES_PER_KNOT_INTERVAL) else { break };
        if knots.len() <= 2 {
            return vec![t0];
        }
        // Drop the interval's inner end (its right knot, or its left one for the last interval).
        knots.remove(if bad + 1 < knots.len() - 1 { bad + 1 } else { bad });
    }
    knots
}

/// The hat functions at `t`: (index of the left knot, its weight, the right knot's weight).
#[must_use]
pub fn hat(knots: &[f64], t: f64) -> (usize, f64, f64) {
    if knots.len() == 1 {
        return (0, 1.0, 0.0);
    }
    let j = (knots.partition_point(|x| *x <= t).max(1) - 1).min(knots.len() - 2);
    let f = ((t - knots[j]) / (knots[j + 1] - knots[j])).clamp(0.0, 1.0);
    (j, 1.0 - f, f)
}

/// The bias at `t` from the knot values.
#[must_use]
pub fn bias_at(knots: &[f64], beta: &[Vec3], t: f64) -> Vec3 {
    let (j, a, b) = hat(knots, t);
    if knots.len() == 1 {
        return beta[0];
    }
    vec3::add(vec3::scale(beta[j], a), vec3::scale(beta[j + 1], b))
}

/// Weights a_j with Σ a_j = 1 such that Σ a_j β_j is the mean of b(t) over the sample times.
#[must_use]
pub fn knot_shares(knots: &[f64], t: &[f64]) -> Vec<f64> {
    let mut a = vec![0.0; knots.len()];
    for x in t {
        let (j, wa, wb) = hat(knots, *x);
        a[j] += wa;
        if knots.len() > 1 {
            a[j + 1] += wb;
        }
    }
    let n = t.len().max(1) as f64;
    a.iter().map(|x| x / n).collect()
}

/// The prior precision Q_K of the knot values (K² [rad²/s³]) in a parameter vector of `np` entries
/// whose knot values start at `offset` (three per knot): `Σ_j (β_{j+1} − β_j)² / (K² Δt_j)`.
#[must_use]
pub fn walk_precision(knots: &[f64], k2: f64, np: usize, offset: usize) -> Vec<Vec<f64>> {
    let mut q = vec![vec![0.0; np]; np];
    for (j, w) in knots.windows(2).enumerate() {
        let p = 1.0 / (k2 * (w[1] - w[0]));
        for c in 0..3 {
            let (a, b) = (offset + 3 * j + c, offset + 3 * (j + 1) + c);
            q[a][a] += p;
            q[b][b] += p;
            q[a][b] -= p;
            q[b][a] -= p;
        }
    }
    q
}

/// What the restricted likelihood needs from a linearisation at x₀: `N = JᵀΣ⁻¹J`, `g = JᵀΣ⁻¹r`,
/// `rᵀΣ⁻¹r` and x₀ itself (the knot values from `offset` on).
#[derive(Clone, Debug)]
pub struct Linearisation {
    pub normal: Vec<Vec<f64>>,
    pub gradient: Vec<f64>,
    pub rwr: f64,
    pub x0: Vec<f64>,
    pub offset: usize,
}

/// `−2 ln L_R(K)` up to a constant (module doc), or `None` when a matrix is not positive definite.
#[must_use]
pub fn restricted_deviance(lin: &Linearisation, knots: &[f64], k2: f64) -> Option<f64> {
    let np = lin.normal.len();
    let q = walk_precision(knots, k2, np, lin.offset);
    let a: Vec<Vec<f64>> = (0..np).map(|i| (0..np).map(|j| lin.normal[i][j] + q[i][j]).collect()).collect();
    // With Δ = x − x₀: min (r − JΔ)ᵀΣ⁻¹(r − JΔ) + (x₀ + Δ)ᵀQ(x₀ + Δ) = rᵀΣ⁻¹r + x₀ᵀQx₀ − cᵀ A⁻¹ c,
    // c = g − Q x₀.
    let qx: Vec<f64> = (0..np).map(|i| (0..np).map(|j| q[i][j] * lin.x0[j]).sum()).collect();
    let c: Vec<f64> = (0..np).map(|i| lin.gradient[i] - qx[i]).collect();
    let (sol, ln_det) = linalg::cholesky_solve_ln_det(&a, &c)?;
    let quad = lin.rwr + lin.x0.iter().zip(&qx).map(|(x, y)| x * y).sum::<f64>()
        - c.iter().zip(&sol).map(|(u, v)| u * v).sum::<f64>();
    let rank = 3 * knots.len().saturating_sub(1);
    Some(quad + ln_det + rank as f64 * k2.ln())
}

/// The K² [rad²/s³] that minimises [`restricted_deviance`] over [K_MIN, K_MAX] (log grid, then
/// golden section in ln K). A single knot has no walk: 0.
#[must_use]
pub fn learn_walk(lin: &Linearisation, knots: &[f64]) -> f64 {
    if knots.len() < 2 {
        return 0.0;
    }
    let f = |lnk: f64| restricted_deviance(lin, knots, (2.0 * lnk).exp()).unwrap_or(f64::INFINITY);
    let (lo, hi) = (K_MIN.ln(), K_MAX.ln());
    let grid: Vec<f64> = (0..K_GRID).map(|i| lo + (hi - lo) * i as f64 / (K_GRID - 1) as f64).collect();
    let vals: Vec<f64> = grid.iter().map(|x| f(*x)).collect();
    let best = (0..K_GRID).min_by(|a, b| vals[*a].total_cmp(&vals[*b])).unwrap_or(0);
    let (mut a, mut b) = (grid[best.saturating_sub(1)], grid[(best + 1).min(K_GRID - 1)]);
    let g = 0.5 * (5.0_f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..K_GOLDEN_STEPS {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    let lnk = if fc < fd { c } else { d };
    (2.0 * lnk).exp()
}

/// The likelihood interval of K around the learned `k2` [rad²/s³]: the K² where the restricted
/// deviance exceeds its minimum by 1 on each side (a 68 % profile-likelihood interval; Pawitan,
/// *In All Likelihood*, 2001, §2.6), clipped to the search range, by bisection in ln K.
#[must_use]
pub fn walk_interval(lin: &Linearisation, knots: &[f64], k2: f64) -> (f64, f64) {
    if knots.len() < 2 || k2 <= 0.0 {
        return (0.0, 0.0);
    }
    let f = |lnk: f64| restricted_deviance(lin, knots, (2.0 * lnk).exp()).unwrap_or(f64::INFINITY);
    let l0 = 0.5 * k2.ln();
    let f0 = f(l0);
    let edge = |limit: f64| {
        if f(limit) <= f0 + 1.0 {
            return limit;
        }
        let (mut inside, mut outside) = (l0, limit);
        for _ in 0..20 {
            let mid = 0.5 * (inside + outside);
            if f(mid) <= f0 + 1.0 {
                inside = mid;
            } else {
                outside = mid;
            }
        }
        0.5 * (inside + outside)
    };
    ((2.0 * edge(K_MIN.ln())).exp(), (2.0 * edge(K_MAX.ln())).exp())
}

/// The parameters after one Gauss–Newton step from the linearisation with the prior of `k2`:
/// `x₀ + (N + Q)⁻¹ (g − Q x₀)`.
#[must_use]
pub fn step_with(lin: &Linearisation, knots: &[f64], k2: f64) -> Option<Vec<f64>> {
    let np = lin.normal.len();
    let q =
        if knots.len() > 1 && k2 > 0.0 { walk_precision(knots, k2, np, lin.offset) } else { vec![vec![0.0; np]; np] };
    let a: Vec<Vec<f64>> = (0..np).map(|i| (0..np).map(|j| lin.normal[i][j] + q[i][j]).collect()).collect();
    let c: Vec<f64> = (0..np).map(|i| lin.gradient[i] - (0..np).map(|j| q[i][j] * lin.x0[j]).sum::<f64>()).collect();
    let (d, _) = linalg::cholesky_solve_ln_det(&a, &c)?;
    Some((0..np).map(|i| lin.x0[i] + d[i]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walk_precision_is_the_sum_of_squared_differences() {
        let knots = [0.0, 10.0, 30.0];
        let q = walk_precision(&knots, 4.0, 9, 0);
        // x: β0 = (1, 0, 0), β1 = (3, 0, 0), β2 = (0, 0, 0): (2²/(4·10) + 3²/(4·20)) = 0.1 + 0.1125.
        let x = [1.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let v: f64 = (0..9).map(|i| (0..9).map(|j| x[i] * q[i][j] * x[j]).sum::<f64>()).sum();
        assert!((v - 0.2125).abs() < 1e-12, "{v}");
        // A constant bias costs nothing.
        let ones = [1.0, 2.0, 3.0, 1.0, 2.0, 3.0, 1.0, 2.0, 3.0];
        let v: f64 = (0..9).map(|i| (0..9).map(|j| ones[i] * q[i][j] * ones[j]).sum::<f64>()).sum();
        assert!(v.abs() < 1e-12);
    }

    #[test]
    fn the_learned_walk_recovers_a_simulated_one() {
        // y_i = A_i θ + b(t_i) + e_i (three axes), b a random walk on 30 knots 10 s apart with
        // K = 0.002″/s/√s, e white with σ = 0.003″/s, five samples per interval; θ (4) with random
        // regressors. Truth: the simulated K. 87 walk increments give K² to ≈ 20 % (1σ, √(2/87)
        // inflated by the noise), so a factor 1.5 on K (2.25 on K²) is ≈ 5σ.
        const K_FACTOR_TOL: f64 = 1.5;
        let k_true = 0.002 * ARCSEC;
        let sigma = 0.003 * ARCSEC;
        let knots: Vec<f64> = (0..30).map(|i| 10.0 * f64::from(i)).collect();
        let mut state = 987_654_321_u64;
        let mut normal = || {
            // Box–Muller on a 64-bit LCG: enough for a test.
            let mut u = || {
                state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            let (a, b) = (u(), u());
            (-2.0 * a.ln()).sqrt() * (2.0 * core::f64::consts::PI * b).cos()
        };
        let mut beta = vec![[0.0; 3]; knots.len()];
        for j in 1..knots.len() {
            for c in 0..3 {
                beta[j][c] = beta[j - 1][c] + k_true * 10.0_f64.sqrt() * normal();
            }
        }
        let theta = [1e-5, -2e-5, 3e-5, 5e-6];
        let np = 4 + 3 * knots.len();
        let mut normal_m = vec![vec![0.0; np]; np];
        let mut grad = vec![0.0; np];
        let mut rwr = 0.0;
        let t: Vec<f64> = (0..145).map(|i| 0.2 + 2.0 * f64::from(i)).collect();
        for ti in &t {
            let b = bias_at(&knots, &beta, *ti);
            let (j, wa, wb) = hat(&knots, *ti);
            for c in 0..3 {
                let mut row = vec![0.0; np];
                for p in 0..4 {
                    row[p] = normal();
                }
                row[4 + 3 * j + c] = wa;
                row[4 + 3 * (j + 1) + c] = wb;
                let y = (0..4).map(|p| row[p] * theta[p]).sum::<f64>() + b[c] + sigma * normal();
                let w = 1.0 / (sigma * sigma);
                for a in 0..np {
                    grad[a] += w * row[a] * y;
                    for bb in 0..np {
                        normal_m[a][bb] += w * row[a] * row[bb];
                    }
                }
                rwr += w * y * y;
            }
        }
        let lin = Linearisation { normal: normal_m, gradient: grad, rwr, x0: vec![0.0; np], offset: 4 };
        let k = learn_walk(&lin, &knots).sqrt();
        assert!(k < K_FACTOR_TOL * k_true && k > k_true / K_FACTOR_TOL, "learned K {:e} vs {:e}", k / ARCSEC, 0.002);
        // Its likelihood interval holds it, and the fitted θ is the truth within the noise.
        let (lo, hi) = walk_interval(&lin, &knots, k * k);
        assert!(lo.sqrt() < k && hi.sqrt() > k);
        let x = step_with(&lin, &knots, k * k).expect("regular");
        for p in 0..4 {
            assert!((x[p] - theta[p]).abs() < 1e-6, "θ{p}: {} vs {}", x[p], theta[p]);
        }
        // No walk: a constant bias learns K at the bottom of the range.
        let flat = Linearisation { rwr: 0.0, gradient: vec![0.0; np], ..lin };
        assert!(learn_walk(&flat, &knots).sqrt() < 1e-5 * ARCSEC);
    }
}
