//! The gyro's angle random walk from the white floor of its increments' spectrum, robust to
//! narrowband lines (reaction-wheel jitter, structural modes, a controller's sampling images) and to
//! body motion, which the Allan deviation at short cluster times is not (a few-Hz tone adds its
//! whole power there).
//!
//! **Model.** First differences of the increments `x_s = dθ_{s+1} − dθ_s` (a motion of slowly
//! varying acceleration becomes nearly constant, removed with each segment's line) have the two-sided
//! density `S(f) = T(f)·(N² τ0² + 4 Q² τ0 sin²(π f τ0))`, `T(f) = 4 sin²(π f τ0)`: white increment noise
//! of variance N²τ0 (angle random walk N) and white angle quantization of variance Q² (its increments
//! e_s − e_{s−1}); IEEE Std 952-1997 Annex C, in the frequency domain (its eq. (C.4)). Motion and
//! jitter only add power.
//!
//! **Quantization.** Q is not fitted (it is nearly collinear with N over the band, and a floor that
//! rises toward Nyquist from residual motion would be taken for it): increments that lie on a lattice
//! (integer multiples of one step q, an angle counter's LSB) give Q² = q²/12, the uniform rounding
//! error (Widrow, Kollár & Liu, IEEE Trans. Instrum. Meas. 45 (1996): exact when the noise spans a
//! step or more); otherwise Q = 0.
//!
//! **Fit.** Per axis, the median periodogram ([`crate::spectral`]) at bins from [`LOW_BIN`] to below
//! Nyquist; N² the weighted mean of `(y_k − a_q,k Q²)/a_n,k` (weights the inverse variance from the
//! model), started at the median over all bins and iterated with three robust cuts until no bin
//! changes: a **line** cut (a bin above the `1 − LINE_TAIL_PROB` quantile of the exact distribution of
//! the median, with ±[`GUARD_BINS`] around it: the window's main lobe) and a **band** cut (any
//! window of [`BAND_BINS`] bins, over the bins the line cut left, whose mean standardized excess
//! exceeds [`BAND_Z`] of its own standard error: broad skirts of drifting tones) and a **low-edge
//! trim** (the lowest kept bins dropped while they stand above the level by [`LOW_Z`]: motion, whose
//! spectrum falls steeply, leaks into the lowest frequencies). The cuts never leave
//! fewer than [`MIN_KEPT_FRACTION`] of the bins (then the floor is "not resolved": the lowest level
//! found, an upper bound).
//!
//! **Uncertainty.** Var(N̂²) = Σ_{k,k'} g_k g_k' Cov(u_k, u_k') / (Σ w)² with the exact variance of the
//! median of K exponentials and the correlations of medians of neighbouring bins
//! ([`crate::spectral::median_correlations`]), times the scale factor `S² = max(1, χ²/(n − 1))`
//! (Particle Data Group, Review of Particle Physics, Introduction §5.2.2: residual structure the
//! cuts let through widens the interval instead of hiding), taken at two scales: the kept bins, and
//! the levels of [`SUB_BANDS`] sub-bands.

use crate::spectral::{
    exp_median_moments, exp_median_upper_quantile, median_correlations, median_periodogram, segment_length, CORR_LAGS,
};

/// The lowest bin used: below it the detrended motion of a segment leaks through the window's main lobe.
pub const LOW_BIN: usize = 8;
/// Per-bin tail probability of the line cut (exact for white noise: ~0.1 false cuts per 1000 bins).
pub const LINE_TAIL_PROB: f64 = 1e-4;
/// Bins cut on either side of a line (the Blackman–Harris main lobe is ±4 bins).
pub const GUARD_BINS: usize = 4;
/// Widths of the band cut's sliding windows [bins] (the wide one at most a quarter of the band).
pub const BAND_BINS: [usize; 2] = [8, 32];
/// Standard errors of a window's mean excess above which it is cut (one-sided; for white noise a
/// false cut per ≈ 10⁴ windows).
pub const BAND_Z: f64 = 4.0;
/// Low-edge trim: window [bins], step [bins] and threshold (one-sided standard errors; a low bar,
/// since a clean edge trimmed by chance costs a few bins, never a bias).
pub const LOW_WINDOW: usize = 8;
pub const LOW_STEP: usize = 4;
pub const LOW_Z: f64 = 2.0;
/// The cuts keep at least this fraction of the bins, and at least [`MIN_KEPT_BINS`].
pub const MIN_KEPT_FRACTION: f64 = 0.2;
pub const MIN_KEPT_BINS: usize = 24;
/// Sub-bands of the coarse scale factor.
pub const SUB_BANDS: usize = 8;
/// Lattice test: this fraction of the nonzero increments within the rounding tolerance of a multiple.
const LATTICE_FRACTION: f64 = 0.99;
const MAX_PASSES: usize = 50;

/// The spectrum of the three axes' increments, computed once for every fit.
#[derive(Clone, Debug, PartialEq)]
pub struct FloorSpectrum {
    pub tau0_s: f64,
    /// Segment length L [samples] and number of segments K.
    pub segment_len: usize,
    pub segments: usize,
    /// Frequencies of the bins used [Hz].
    pub freq_hz: Vec<f64>,
    /// Median periodogram of the differenced increments per axis at those bins [rad²/Hz].
    pub psd: [Vec<f64>; 3],
    /// Basis of each bin: S = a_n·N² + a_q·Q².
    pub a_n: Vec<f64>,
    pub a_q: Vec<f64>,
    /// Quantization step of each axis [rad] (0: none found) and Q² = step²/12.
    pub lattice_rad: [f64; 3],
    /// Relative variance of one bin's median (exact, independent segments), the line-cut ratio and
    /// the median correlations R_d.
    pub rel_var: f64,
    pub line_ratio: f64,
    pub corr: [f64; CORR_LAGS + 1],
}

/// One fit of the floor (all three axes, or one).
#[derive(Clone, Debug, PartialEq)]
pub struct FloorFit {
    /// N² [rad²/s] and its variance (scale factor included).
    pub arw2_rad2_s: f64,
    pub arw2_var: f64,
    /// S² ≥ 1 (module doc) and whether the cuts left enough of the band.
    pub scale2: f64,
    pub resolved: bool,
    /// Kept bins per axis (false for axes not in the fit), and the fitted density per axis.
    pub kept: [Vec<bool>; 3],
    pub model: [Vec<f64>; 3],
}

/// The quantization step of increments on a lattice (module doc), or 0: the smallest gap between
/// distinct magnitudes (above 1e-3 of the typical first difference, so rounding in the last bits
/// does not count), refined by least squares over the increments within 1000 steps, accepted when
/// [`LATTICE_FRACTION`] of all are multiples of it to 1e-6 of a step (plus float rounding).
pub fn lattice_step(x: &[f64]) -> f64 {
    let mut v: Vec<f64> = x.iter().map(|a| a.abs()).filter(|a| *a > 0.0 && a.is_finite()).collect();
    if v.len() < 100 {
        return 0.0;
    }
    let mut dx: Vec<f64> = x.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    let spread = crate::spectral::sample_median(&mut dx);
    v.sort_by(f64::total_cmp);
    let mut q0 = v[0];
    for w in v.windows(2) {
        let g = w[1] - w[0];
        if g > 1e-3 * spread && g < q0 {
            q0 = g;
        }
    }
    if q0.is_nan() || q0 <= 0.0 {
        return 0.0;
    }
    let (mut sn, mut sn2) = (0.0, 0.0);
    for a in v.iter().take_while(|a| **a <= 1000.0 * q0) {
        let n = (a / q0).round();
        sn += n * a;
        sn2 += n * n;
    }
    let q = if sn2 > 0.0 { sn / sn2 } else { q0 };
    let on = v
        .iter()
        .filter(|a| {
            let r = *a / q;
            (r - r.round()).abs() <= 1e-6 + 1e-12 * r
        })
        .count();
    if on as f64 >= LATTICE_FRACTION * v.len() as f64 {
        q
    } else {
        0.0
    }
}

impl FloorSpectrum {
    /// The spectrum of increments `dtheta` [rad] at `tau0_s` (module doc). None when the record is
    /// too short for [`crate::spectral::MIN_SEGMENTS`] segments with bins above [`LOW_BIN`].
    pub fn new(dtheta: &[[f64; 3]], tau0_s: f64) -> Option<FloorSpectrum> {
        if dtheta.len() < 3 || tau0_s.is_nan() || tau0_s <= 0.0 {
            return None;
        }
        let n = dtheta.len() - 1;
        let l = segment_length(n, tau0_s)?;
        if l / 2 <= LOW_BIN + MIN_KEPT_BINS / 3 {
            return None;
        }
        let mut psd: [Vec<f64>; 3] = Default::default();
        let mut lattice_rad = [0.0; 3];
        let mut k_seg = 0;
        for a in 0..3 {
            let axis: Vec<f64> = dtheta.iter().map(|d| d[a]).collect();
            lattice_rad[a] = lattice_step(&axis);
            let x: Vec<f64> = axis.windows(2).map(|w| w[1] - w[0]).collect();
            let (med, k) = median_periodogram(&x, tau0_s, l);
            psd[a] = med[LOW_BIN..l / 2].to_vec();
            k_seg = k;
        }
        let bins = LOW_BIN..l / 2;
        let freq_hz: Vec<f64> = bins.clone().map(|k| k as f64 / (l as f64 * tau0_s)).collect();
        let s2: Vec<f64> = freq_hz.iter().map(|f| (core::f64::consts::PI * f * tau0_s).sin().powi(2)).collect();
        let a_n = s2.iter().map(|s| 4.0 * s * tau0_s * tau0_s).collect();
        let a_q = s2.iter().map(|s| 16.0 * s * s * tau0_s).collect();
        let (c, v) = exp_median_moments(k_seg);
        Some(FloorSpectrum {
            tau0_s,
            segment_len: l,
            segments: k_seg,
            freq_hz,
            psd,
            a_n,
            a_q,
            lattice_rad,
            rel_var: v / (c * c),
            line_ratio: exp_median_upper_quantile(k_seg, LINE_TAIL_PROB) / c,
            corr: median_correlations(l),
        })
    }

    /// Q² of axis `a` [rad²] from its lattice.
    pub fn quant2_rad2(&self, a: usize) -> f64 {
        self.lattice_rad[a] * self.lattice_rad[a] / 12.0
    }

    /// The density of axis `a` at bin `k` for a given N².
    fn model(&self, a: usize, k: usize, arw2: f64) -> f64 {
        self.a_n[k] * arw2 + self.a_q[k] * self.quant2_rad2(a)
    }

    /// The standard error of the mean of `b` consecutive standardized residuals, in units of one.
    fn window_se(&self, b: usize) -> f64 {
        let mut s = b as f64 * self.corr[0];
        for d in 1..=CORR_LAGS.min(b.saturating_sub(1)) {
            s += 2.0 * (b - d) as f64 * self.corr[d];
        }
        s.sqrt() / b as f64
    }

    /// The floor of the axes in `axes` (module doc).
    pub fn fit(&self, axes: &[usize]) -> FloorFit {
        let nb = self.a_n.len();
        let total = axes.len() * nb;
        let min_kept = MIN_KEPT_BINS.max((MIN_KEPT_FRACTION * total as f64).ceil() as usize).min(total);
        let mut u: Vec<f64> = axes
            .iter()
            .flat_map(|&a| (0..nb).map(move |k| (a, k)))
            .map(|(a, k)| (self.psd[a][k] - self.a_q[k] * self.quant2_rad2(a)) / self.a_n[k])
            .collect();
        let mut arw2 = crate::spectral::sample_median(&mut u);
        let mut kept: [Vec<bool>; 3] = Default::default();
        for &a in axes {
            kept[a] = vec![true; nb];
        }
        let mut resolved = true;
        for pass in 0..MAX_PASSES {
            let mut next: [Vec<bool>; 3] = Default::default();
            for &a in axes {
                next[a] = self.cuts(a, arw2);
            }
            let n_next: usize = axes.iter().map(|&a| next[a].iter().filter(|k| **k).count()).sum();
            if n_next < min_kept {
                resolved = false;
                break;
            }
            let changed = axes.iter().any(|&a| next[a] != kept[a]);
            kept = next;
            arw2 = self.level_stats(axes, &kept, arw2).level;
            if !changed && pass >= 2 {
                break;
            }
        }
        let all = self.level_stats(axes, &kept, arw2);
        let scale2 = self.scale_factor(axes, &kept, arw2, &all);
        let mut model: [Vec<f64>; 3] = Default::default();
        for &a in axes {
            model[a] = (0..nb).map(|k| self.model(a, k, arw2)).collect();
        }
        FloorFit { arw2_rad2_s: arw2, arw2_var: all.var * scale2, scale2, resolved, kept, model }
    }

    /// The bins of axis `a` the line and band cuts keep at level `arw2`.
    fn cuts(&self, a: usize, arw2: f64) -> Vec<bool> {
        let nb = self.a_n.len();
        let mut keep = vec![true; nb];
        let sd = self.rel_var.sqrt();
        let r: Vec<f64> = (0..nb)
            .map(|k| {
                let m = self.model(a, k, arw2);
                if m > 0.0 {
                    (self.psd[a][k] / m - 1.0) / sd
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        for k in 0..nb {
            if self.psd[a][k] > self.model(a, k, arw2) * self.line_ratio {
                let lo = k.saturating_sub(GUARD_BINS);
                keep[lo..(k + GUARD_BINS + 1).min(nb)].iter_mut().for_each(|x| *x = false);
            }
        }
        // Band cut over the bins the line cut left (a line would otherwise condemn its whole window):
        // the mean of a window's remaining residuals against its own standard error.
        let lines = keep.clone();
        let mut widths: Vec<usize> = BAND_BINS.iter().map(|&b| b.min(BAND_BINS[0].max(nb / 4))).collect();
        widths.dedup();
        for b in widths.into_iter().filter(|b| *b <= nb) {
            for start in 0..=nb - b {
                let idx: Vec<usize> = (start..start + b).filter(|k| lines[*k]).collect();
                if idx.len() < b / 2 {
                    continue;
                }
                let mean = idx.iter().map(|k| r[*k]).sum::<f64>() / idx.len() as f64;
                if mean > BAND_Z * self.window_se(idx.len()) {
                    idx.iter().for_each(|k| keep[*k] = false);
                }
            }
        }
        self.trim_low_edge(&r, &mut keep);
        keep
    }

    /// The low-edge trim (module doc): while the lowest [`LOW_WINDOW`] kept bins stand above the
    /// level by more than [`LOW_Z`] standard errors of their mean, the lowest [`LOW_STEP`] go, up to
    /// half the band.
    fn trim_low_edge(&self, r: &[f64], keep: &mut [bool]) {
        let nb = keep.len();
        loop {
            let idx: Vec<usize> = (0..nb).filter(|k| keep[*k]).take(LOW_WINDOW).collect();
            if idx.len() < LOW_WINDOW || idx[0] >= nb / 2 {
                return;
            }
            let mean = idx.iter().map(|k| r[*k]).sum::<f64>() / idx.len() as f64;
            if mean <= LOW_Z * self.window_se(idx.len()) {
                return;
            }
            idx.iter().take(LOW_STEP).for_each(|k| keep[*k] = false);
        }
    }

    /// Over the bins of `mask`: N² as the inverse-variance weighted mean of the per-bin levels
    /// (weights from the model at `arw2`), its variance before the scale factor (module doc), the χ²
    /// of the bins against `arw2`, and their number.
    fn level_stats(&self, axes: &[usize], mask: &[Vec<bool>; 3], arw2: f64) -> LevelStats {
        let nb = self.a_n.len();
        let (mut sw, mut swu, mut var, mut chi2, mut n) = (0.0, 0.0, 0.0, 0.0, 0usize);
        for &a in axes {
            // g_k = w_k · sd(u_k)/√rel_var = w_k·model/a_n, zero where not in the mask.
            let mut g = vec![0.0; nb];
            for k in (0..nb).filter(|k| mask[a][*k]) {
                let m = self.model(a, k, arw2);
                let w = (self.a_n[k] / m).powi(2);
                sw += w;
                swu += w * (self.psd[a][k] - self.a_q[k] * self.quant2_rad2(a)) / self.a_n[k];
                g[k] = w * m / self.a_n[k];
                chi2 += (self.psd[a][k] / m - 1.0).powi(2) / self.rel_var;
                n += 1;
            }
            for k in 0..nb {
                for d in 0..=CORR_LAGS.min(nb - 1 - k) {
                    let c = g[k] * g[k + d] * self.corr[d];
                    var += if d == 0 { c } else { 2.0 * c };
                }
            }
        }
        if sw > 0.0 {
            LevelStats { level: swu / sw, var: var * self.rel_var / (sw * sw), chi2, n }
        } else {
            LevelStats { level: arw2, var: f64::INFINITY, chi2, n }
        }
    }

    /// The scale factor S² ≥ 1 (module doc) of the fit at `arw2` over the kept bins: the larger of
    /// the bins' χ²/(n − 1) and that of the levels of [`SUB_BANDS`] sub-bands of equal count,
    /// χ²/(M − 1) (structure broader than a bin that the cuts let through shows at that scale).
    fn scale_factor(&self, axes: &[usize], kept: &[Vec<bool>; 3], arw2: f64, all: &LevelStats) -> f64 {
        let mut s2: f64 = if all.n > 1 { all.chi2 / (all.n - 1) as f64 } else { 1.0 };
        let nb = self.a_n.len();
        let per = all.n.div_ceil(SUB_BANDS).max(1);
        let (mut chi2, mut bands, mut k0) = (0.0, 0usize, 0usize);
        while k0 < nb {
            // The sub-band: bins k0.. until `per` kept observations (over the axes) are in it.
            let mut mask: [Vec<bool>; 3] = Default::default();
            for &a in axes {
                mask[a] = vec![false; nb];
            }
            let (mut k, mut count) = (k0, 0usize);
            while k < nb && count < per {
                for &a in axes {
                    if kept[a][k] {
                        mask[a][k] = true;
                        count += 1;
                    }
                }
                k += 1;
            }
            let st = self.level_stats(axes, &mask, arw2);
            if count > 0 && st.var.is_finite() && st.var > 0.0 {
                chi2 += (st.level - arw2).powi(2) / st.var;
                bands += 1;
            }
            k0 = k;
        }
        if bands > 1 {
            s2 = s2.max(chi2 / (bands - 1) as f64);
        }
        s2.max(1.0)
    }
}

/// Weighted level of a set of bins and its statistics ([`FloorSpectrum::level_stats`]).
#[derive(Clone, Copy, Debug, PartialEq)]
struct LevelStats {
    level: f64,
    var: f64,
    chi2: f64,
    n: usize,
}
