//! The median periodogram of a record and the exact statistics of its ordinates, for the gyro's
//! white-noise floor ([`crate::white_floor`]).
//!
//! **Periodogram** (Welch, IEEE Trans. Audio Electroacoust. 15 (1967), with the median of the
//! segments in place of their mean): segments of L samples overlapping by L/2, each with its least-
//! squares line removed and the 4-term Blackman–Harris window w (Harris, Proc. IEEE 66 (1978), Table 1:
//! −92 dB highest sidelobe, so a line 90 dB above the floor leaks below it beyond ±4 bins), ordinate
//! `P_k = τ0·|Σ w_n x_n e^{−2πikn/L}|² / Σ w_n²`, the two-sided density [unit²/Hz] at `f_k = k/(Lτ0)`.
//! For Gaussian white noise of density S every ordinate away from 0 and the Nyquist frequency is
//! S·E with E exponential of mean 1 (χ²₂/2; Priestley, Spectral Analysis and Time Series (1981),
//! §6.1.3); the median over K segments is robust to motion or bursts in fewer than half of them, and
//! its expectation is exact: by Rényi's representation the r-th order statistic of K unit exponentials
//! has mean Σ_{i=K−r+1}^{K} 1/i and variance Σ 1/i² (David & Nagaraja, Order Statistics (2003),
//! §2.5), → ln 2 and 1/(K ln²2) relative.
//!
//! **Correlations.** Ordinates of one segment at bins d apart, or of segments overlapping by L/2, are
//! correlated (the window's spectral width): their coherence is `|Σ w_n w_{n+s} e^{−2πidn/L}|²/(Σw²)²`
//! and, being squared moduli of correlated complex Gaussians, they follow Kibble's bivariate
//! exponential with that correlation ρ (Kibble, Sankhyā 5 (1941); joint CDF
//! `F(x, y) = (1−ρ) Σ_j ρ^j P(j+1, x/(1−ρ)) P(j+1, y/(1−ρ))`, P the regularized incomplete gamma).
//! Two sample medians are then correlated as the indicators `1{X ≤ med}` (Bahadur representation):
//! `corr = 4 (F(ln 2, ln 2) − 1/4)`, summed over the overlapping neighbours in time.

use crate::stats::{gamma_p, ln_gamma};

/// Coefficients of the 4-term Blackman–Harris window (Harris 1978, Table 1, "−92 dB").
pub const BLACKMAN_HARRIS_4: [f64; 4] = [0.35875, 0.48829, 0.14128, 0.01168];
/// Nominal segment duration [s]: bins of ≈ 0.25 Hz, fine enough to cut a wheel tone out, with
/// ≥ 150 segments in a 300 s pass for the median.
pub const SEGMENT_S: f64 = 4.0;
/// Segment length bounds [samples] (a power of two) and the fewest segments for a median.
pub const MIN_SEGMENT: usize = 256;
pub const MAX_SEGMENT: usize = 4096;
pub const SHORTEST_SEGMENT: usize = 64;
pub const MIN_SEGMENTS: usize = 16;
/// Bin lags over which ordinates of the window are correlated (beyond 6 bins ρ < 1e-8).
pub const CORR_LAGS: usize = 6;

/// The `L`-point periodic Blackman–Harris window.
pub fn blackman_harris(l: usize) -> Vec<f64> {
    let a = BLACKMAN_HARRIS_4;
    (0..l)
        .map(|n| {
            let x = 2.0 * core::f64::consts::PI * n as f64 / l as f64;
            a[0] - a[1] * x.cos() + a[2] * (2.0 * x).cos() - a[3] * (3.0 * x).cos()
        })
        .collect()
}

/// In-place radix-2 decimation-in-time FFT, `X_k = Σ x_n e^{−2πikn/L}` (Cooley & Tukey, Math.
/// Comp. 19 (1965)); `re.len()` must be a power of two.
pub fn fft_in_place(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    let mut j = 0usize;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let ang = -2.0 * core::f64::consts::PI / len as f64;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let (s, c) = (ang * k as f64).sin_cos();
                let (a, b) = (start + k, start + k + len / 2);
                let (tr, ti) = (re[b] * c - im[b] * s, re[b] * s + im[b] * c);
                re[b] = re[a] - tr;
                im[b] = im[a] - ti;
                re[a] += tr;
                im[a] += ti;
            }
        }
        len <<= 1;
    }
}

/// The segment length for `n` samples at `tau0_s`: the power of two nearest [`SEGMENT_S`], within
/// [[`MIN_SEGMENT`], [`MAX_SEGMENT`]], halved (down to [`SHORTEST_SEGMENT`]) until the record holds
/// [`MIN_SEGMENTS`] half-overlapping segments. None when even the shortest does not fit.
pub fn segment_length(n: usize, tau0_s: f64) -> Option<usize> {
    let want = (SEGMENT_S / tau0_s).max(1.0).log2().round();
    let mut l = (1usize << (want as u32).min(20)).clamp(MIN_SEGMENT, MAX_SEGMENT);
    while l > SHORTEST_SEGMENT && segments(n, l) < MIN_SEGMENTS {
        l /= 2;
    }
    (segments(n, l) >= MIN_SEGMENTS).then_some(l)
}

/// Number of half-overlapping segments of `l` samples in `n`.
pub fn segments(n: usize, l: usize) -> usize {
    if n < l {
        0
    } else {
        (n - l) / (l / 2) + 1
    }
}

/// The median periodogram of `x` (module doc) at bins 0 … L/2, divided by the mean of the median of
/// K unit exponentials (so it is unbiased for white noise), and K.
pub fn median_periodogram(x: &[f64], tau0_s: f64, l: usize) -> (Vec<f64>, usize) {
    let k_seg = segments(x.len(), l);
    let w = blackman_harris(l);
    let w2: f64 = w.iter().map(|v| v * v).sum();
    let nb = l / 2 + 1;
    // Bin-major storage: the K ordinates of one bin contiguous for the selection.
    let mut ord = vec![0.0; nb * k_seg];
    let (mut re, mut im) = (vec![0.0; l], vec![0.0; l]);
    let mid = 0.5 * (l as f64 - 1.0);
    let st2: f64 = (0..l).map(|n| (n as f64 - mid).powi(2)).sum();
    for j in 0..k_seg {
        let seg = &x[j * (l / 2)..j * (l / 2) + l];
        let mean = seg.iter().sum::<f64>() / l as f64;
        let slope = seg.iter().enumerate().map(|(n, v)| (n as f64 - mid) * v).sum::<f64>() / st2;
        for n in 0..l {
            re[n] = (seg[n] - mean - slope * (n as f64 - mid)) * w[n];
            im[n] = 0.0;
        }
        fft_in_place(&mut re, &mut im);
        for k in 0..nb {
            ord[k * k_seg + j] = tau0_s * (re[k] * re[k] + im[k] * im[k]) / w2;
        }
    }
    let (c, _) = exp_median_moments(k_seg);
    let med = (0..nb).map(|k| sample_median(&mut ord[k * k_seg..(k + 1) * k_seg]) / c).collect();
    (med, k_seg)
}

/// The median of `v` (reordered in place); NaN when empty.
pub fn sample_median(v: &mut [f64]) -> f64 {
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    let (lo, m, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    let upper = *m;
    if n % 2 == 1 {
        return upper;
    }
    let lower = lo.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    0.5 * (lower + upper)
}

/// Mean and variance of the sample median of K independent unit exponentials (module doc; for even
/// K the mean of the two middle order statistics, Cov(X_(r), X_(r+1)) = Var X_(r)).
pub fn exp_median_moments(k: usize) -> (f64, f64) {
    let order = |r: usize| -> (f64, f64) {
        ((k - r + 1)..=k).fold((0.0, 0.0), |(m, v), i| (m + 1.0 / i as f64, v + 1.0 / (i as f64 * i as f64)))
    };
    if k == 0 {
        return (f64::NAN, f64::NAN);
    }
    if k % 2 == 1 {
        return order(k.div_ceil(2));
    }
    let ((m1, v1), (m2, v2)) = (order(k / 2), order(k / 2 + 1));
    (0.5 * (m1 + m2), 0.25 * (v1 + v2 + 2.0 * v1))
}

/// The x above which the sample median of K unit exponentials falls with probability `alpha`:
/// `P(X_(r) > x) = P(Binomial(K, 1 − e^{−x}) ≤ r − 1)`, r the upper middle order statistic (for even
/// K an upper bound of the mean of the two middle ones, so the threshold is conservative).
pub fn exp_median_upper_quantile(k: usize, alpha: f64) -> f64 {
    let r = k / 2 + 1;
    let tail = |x: f64| binomial_cdf(r - 1, k, 1.0 - (-x).exp());
    let (mut lo, mut hi) = (0.0, 60.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if tail(mid) > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// P(Binomial(n, p) ≤ m), summed in log space.
fn binomial_cdf(m: usize, n: usize, p: f64) -> f64 {
    if p <= 0.0 {
        return 1.0;
    }
    if p >= 1.0 {
        return if m >= n { 1.0 } else { 0.0 };
    }
    let (lp, lq) = (p.ln(), (-p).ln_1p());
    let lnf = |x: usize| ln_gamma(x as f64 + 1.0);
    let mut s = 0.0;
    for j in 0..=m.min(n) {
        s += (lnf(n) - lnf(j) - lnf(n - j) + j as f64 * lp + (n - j) as f64 * lq).exp();
    }
    s.min(1.0)
}

/// P(X ≤ x, Y ≤ x) for Kibble's bivariate exponential (unit means) with correlation `rho` (module doc).
pub fn kibble_joint_cdf(x: f64, rho: f64) -> f64 {
    if rho <= 1e-15 {
        return (1.0 - (-x).exp()).powi(2);
    }
    if rho >= 1.0 - 1e-9 {
        return 1.0 - (-x).exp();
    }
    let z = x / (1.0 - rho);
    let mut s = 0.0;
    let mut rj = 1.0;
    for j in 0..20_000 {
        let p = gamma_p(j as f64 + 1.0, z);
        let term = rj * p * p;
        s += term;
        if rj < 1e-17 || (j > 10 && term < 1e-17 * s) {
            break;
        }
        rj *= rho;
    }
    (1.0 - rho) * s
}

/// `R_d`, d = 0 … [`CORR_LAGS`]: the covariance of the sample medians at bins d apart relative to
/// the variance of one median of independent segments (module doc), for the window of length `l`
/// and half-overlapping segments. `R_0` > 1 by the overlap.
pub fn median_correlations(l: usize) -> [f64; CORR_LAGS + 1] {
    let w = blackman_harris(l);
    let w2: f64 = w.iter().map(|v| v * v).sum();
    let mut out = [0.0; CORR_LAGS + 1];
    for (d, slot) in out.iter_mut().enumerate() {
        let mut total = 0.0;
        for shift in [0usize, l / 2] {
            let (mut cr, mut ci) = (0.0, 0.0);
            for n in 0..l - shift {
                let a = -2.0 * core::f64::consts::PI * (d * n) as f64 / l as f64;
                let p = w[n] * w[n + shift];
                cr += p * a.cos();
                ci += p * a.sin();
            }
            let rho = (cr * cr + ci * ci) / (w2 * w2);
            let c = kibble_joint_cdf(core::f64::consts::LN_2, rho) - 0.25;
            // The overlapping neighbour counts twice (the segment before and after).
            total += if shift == 0 { c } else { 2.0 * c };
        }
        *slot = 4.0 * total;
    }
    out
}
