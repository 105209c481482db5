//! Screening of the gyro increments before any estimator uses them: spikes and saturation.
//!
//! **Spikes** (single-event upsets, telemetry bit errors: an increment ×1000) are increments that no
//! physical motion explains. Each increment is compared, per axis, with the median of itself and the
//! previous [`SPIKE_WINDOW`] − 1 accepted increments (causal: the same test in real time and
//! offline). It is a spike when it departs from that median by more than
//! `α_max·Tq² + 8·1.4826·MAD + 6·σ_i` on some axis: the change of increment a body can make with
//! angular acceleration α_max in one step, the local spread of the increments (robust: median
//! absolute deviation, scaled to σ for Gaussian data), and six times the increment noise σ_i. A spike
//! is replaced by the straight line through the previous accepted increments of the window, one step
//! on (least squares per axis: the motion of its neighbours, causal), and counted; the window keeps the
//! replacement, so a burst of up to half the window is caught too. (The median itself lags by half the
//! window: ω̇·3Tq² = 10″ at 1 °/s² and 32 Hz, where the line's error is of order ω̈·Tq³.) An increment
//! within the physical bound of the previous accepted one is never a spike (the fast path: no median
//! is formed).
//!
//! **Saturation** (a rate beyond the gyro's range): the gyro outputs its limit, so the increments of
//! that axis are flat-topped. Detected when an increment reaches the configured rate limit (×0.999), or
//! when a run of consecutive increments of an axis are identical to roundoff while the rate on that
//! axis exceeds [`FLAT_MIN_RATE_RAD_S`]. Noise makes real increments differ — unless the output is
//! quantized coarsely against its noise (0.005″ steps under 0.006″ of noise repeat an increment one
//! time in four): the run must be long enough that noise alone makes it with probability below
//! [`FLAT_FALSE_PROB`], from the fraction p of equal neighbours (on any axis, at any rate) seen outside
//! flat runs so far (Laplace's estimate): n − 1 ≥ ln(FLAT_FALSE_PROB)/ln p, at least [`FLAT_RUN`], at
//! most [`FLAT_RUN_MAX`] (5 after 10 s of unquantized increments, 16 under the quantization above). A screen whose increment noise is configured zero (a noise-free gyro model,
//! whose increments repeat) detects flat tops only at the rate limit.
//! The estimator cannot carry the attitude through a saturation: the caller flags its outputs and
//! re-acquires the attitude from the star tracker.

use crate::math::{vec3, Vec3};
use crate::ring::Ring;

/// Increments in the median window (the current one and the six before it).
pub const SPIKE_WINDOW: usize = 7;
/// Consecutive identical increments on an axis that count as a flat top, at least.
pub const FLAT_RUN: u32 = 4;
/// … and at most (≈ 0.5 s at 64 Hz), whatever the quantization.
pub const FLAT_RUN_MAX: u32 = 32;
/// Probability that noise alone makes a flat run as long as the one required.
pub const FLAT_FALSE_PROB: f64 = 1e-9;
/// A flat top only counts above this rate on its axis [rad/s] (1 °/s): a resting, noise-free gyro
/// repeats its increments too.
pub const FLAT_MIN_RATE_RAD_S: f64 = core::f64::consts::PI / 180.0;
/// Default largest angular acceleration of the body [rad/s²] (100 °/s²: far above what wheels or
/// CMGs give an agile satellite, and above the 22 °/s² of 5″ of jitter at 20 Hz).
pub const DEFAULT_MAX_ANGULAR_ACCEL_RAD_S2: f64 = 100.0 * core::f64::consts::PI / 180.0;
/// MAD → σ for Gaussian data.
const MAD_TO_SIGMA: f64 = 1.4826;
/// Spread and noise multipliers of the spike threshold.
const SPREAD_K: f64 = 8.0;
const NOISE_K: f64 = 6.0;

/// What the screen decided for one increment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Screened {
    /// The increment to use [rad].
    pub increment: Vec3,
    /// It was a spike (replaced by the line through its predecessors).
    pub spike: bool,
    /// The gyro is saturated at this increment.
    pub saturated: bool,
    /// How many increments before this one the saturation began, as far as the screen can tell now:
    /// a flat top is recognised only once its run is long enough, so the first increments of the
    /// run were saturated too (0 otherwise). A caller that can still flag those estimates does.
    pub saturated_before: u32,
}

/// The screen's configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScreenConfig {
    /// Gyro period Tq [s].
    pub tq_s: f64,
    /// 1σ noise of one increment [rad] (ARW·√Tq).
    pub increment_sigma_rad: f64,
    /// Largest angular acceleration of the body [rad/s²] (≤ 0 or non-finite: no spike screening).
    pub max_angular_accel_rad_s2: f64,
    /// Gyro rate limit per axis [rad/s] (non-finite: unknown, flat tops only).
    pub rate_limit_rad_s: f64,
}

/// The increment screen (fixed size, no heap).
#[derive(Clone, Copy, Debug)]
pub struct Screen {
    cfg: ScreenConfig,
    recent: Ring<Vec3, SPIKE_WINDOW>,
    flat: [u32; 3],
    last: Vec3,
    /// Pairs of neighbouring increments above the flat-top rate outside flat runs, and how many of
    /// them were equal (the noise's repeat rate, module docs).
    pairs: u64,
    equal_pairs: u64,
}

fn median_of(v: &mut [f64]) -> f64 {
    v.sort_unstable_by(f64::total_cmp);
    let n = v.len();
    match (v.get(n / 2), n % 2) {
        (Some(hi), 1) => *hi,
        (Some(hi), _) => v.get(n / 2 - 1).map_or(*hi, |lo| 0.5 * (lo + hi)),
        (None, _) => 0.0,
    }
}

impl Screen {
    /// A screen with configuration `cfg`.
    #[must_use]
    pub fn new(cfg: ScreenConfig) -> Self {
        Self { cfg, recent: Ring::new(), flat: [0; 3], last: [f64::NAN; 3], pairs: 0, equal_pairs: 0 }
    }

    /// Forgets the history (after a gap).
    pub fn restart(&mut self) {
        self.recent.clear();
        self.flat = [0; 3];
        self.last = [f64::NAN; 3];
    }

    /// Screens a finite increment (body or gyro axes, as long as the caller is consistent).
    pub fn check(&mut self, x: Vec3) -> Screened {
        let (saturated, saturated_before) = self.saturation(x);
        let (increment, spike) = if self.is_spike(x) { (self.predicted(), true) } else { (x, false) };
        self.recent.slide(increment);
        Screened { increment, spike, saturated, saturated_before }
    }

    /// The next increment on the least-squares line through the window's increments (oldest first).
    fn predicted(&self) -> Vec3 {
        let n = self.recent.len() as f64;
        let j_mean = 0.5 * (n - 1.0);
        let mut mean = [0.0; 3];
        for r in self.recent.iter() {
            mean = vec3::axpy(mean, 1.0 / n, *r);
        }
        let (mut sxx, mut sxy) = (0.0, [0.0; 3]);
        for (j, r) in self.recent.iter().enumerate() {
            let dj = j as f64 - j_mean;
            sxx += dj * dj;
            sxy = vec3::axpy(sxy, dj, vec3::sub(*r, mean));
        }
        let slope = if sxx > 0.0 { vec3::scale(sxy, 1.0 / sxx) } else { [0.0; 3] };
        vec3::axpy(mean, n - j_mean, slope)
    }

    /// True when `x` departs from the median of the window with it beyond the threshold (module docs).
    fn is_spike(&self, x: Vec3) -> bool {
        let c = &self.cfg;
        if !(c.max_angular_accel_rad_s2.is_finite() && c.max_angular_accel_rad_s2 > 0.0) || self.recent.len() < 4 {
            return false;
        }
        let physical = c.max_angular_accel_rad_s2 * c.tq_s * c.tq_s + NOISE_K * c.increment_sigma_rad;
        // Fast path: an increment within the physical bound of the previous accepted one is no spike
        // (and a real step of the rate that far from the window's median is not flagged either).
        if let Some(prev) = self.recent.get(self.recent.len() - 1) {
            if x.iter().zip(prev.iter()).all(|(a, b)| (a - b).abs() <= physical) {
                return false;
            }
        }
        let mut spike = false;
        for axis in 0..3 {
            let mut v = [0.0; SPIKE_WINDOW];
            let mut n = 0;
            for (slot, r) in v.iter_mut().zip(self.recent.iter()) {
                *slot = r[axis];
                n += 1;
            }
            if let Some(slot) = v.get_mut(n) {
                *slot = x[axis];
                n += 1;
            }
            let m = median_of(&mut v[..n]);
            let mut dev = [0.0; SPIKE_WINDOW];
            for (d, val) in dev.iter_mut().zip(v.iter()).take(n) {
                *d = (val - m).abs();
            }
            let mad = median_of(&mut dev[..n]);
            if (x[axis] - m).abs() > physical + SPREAD_K * MAD_TO_SIGMA * mad {
                spike = true;
            }
        }
        spike
    }

    /// The flat run that counts as a saturation (module docs).
    fn flat_run_needed(&self) -> u32 {
        let p = (self.equal_pairs as f64 + 1.0) / (self.pairs as f64 + 2.0);
        let n = 1.0 + libm::ceil(libm::log(FLAT_FALSE_PROB) / libm::log(p));
        if n.is_finite() {
            (n as u32).clamp(FLAT_RUN, FLAT_RUN_MAX)
        } else {
            FLAT_RUN_MAX
        }
    }

    /// (saturated, increments before this one that were saturated too).
    fn saturation(&mut self, x: Vec3) -> (bool, u32) {
        let c = self.cfg;
        let needed = self.flat_run_needed();
        let flat_tops = c.increment_sigma_rad > 0.0;
        let mut sat = false;
        let mut before = 0;
        let (mut pairs, mut equal) = (0, 0);
        for ((xi, last), run) in x.iter().zip(self.last.iter()).zip(self.flat.iter_mut()) {
            let rate = xi.abs() / c.tq_s;
            if c.rate_limit_rad_s.is_finite() && rate >= 0.999 * c.rate_limit_rad_s {
                sat = true;
            }
            let same = (xi - last).abs() <= 1e-12 * xi.abs();
            let fast = rate >= FLAT_MIN_RATE_RAD_S && last.is_finite();
            // The repeat rate of the noise, at any rate (quantization against noise), outside runs.
            if last.is_finite() && *run + 1 < FLAT_RUN {
                pairs += 1;
                equal += u64::from(same);
            }
            *run = if same && fast { *run + 1 } else { 0 };
            if flat_tops && *run + 1 >= needed {
                sat = true;
                if *run + 1 == needed {
                    before = before.max(*run);
                }
            }
        }
        self.pairs = self.pairs.saturating_add(pairs);
        self.equal_pairs = self.equal_pairs.saturating_add(equal);
        self.last = x;
        (sat, before)
    }
}

/// The screen configuration of an estimator with gyro period `tq_s` and ARW `arw_rad_rt_s`.
#[must_use]
pub fn config_for(tq_s: f64, arw_rad_rt_s: f64, max_accel_rad_s2: f64, rate_limit_rad_s: f64) -> ScreenConfig {
    ScreenConfig {
        tq_s,
        increment_sigma_rad: arw_rad_rt_s * libm::sqrt(tq_s),
        max_angular_accel_rad_s2: max_accel_rad_s2,
        rate_limit_rad_s,
    }
}
