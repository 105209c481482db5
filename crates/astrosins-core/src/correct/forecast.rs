//! Bias drift forecast during rotational maneuvers (paper §7).
//!
//! While the AS correction runs, the bias estimate b̂ at every corrected To is stored in a
//! fixed-capacity ring buffer. When the correction stops (fast maneuver, outage), a least-squares
//! straight line is fitted per axis to the stored (t, b̂) of the last `window_s` seconds
//! (ordinary least squares, e.g. Draper & Smith, *Applied Regression Analysis*, §1.2), and the bias
//! is forecast as b̂(t) = b̂_last + slope·(t − t_last). A slope is applied only when it is
//! statistically significant on both counts below, else that axis is held constant — a constant true
//! bias must not be degraded by a noisy slope:
//!
//! * |slope| > z·σ_slope, σ_slope the regression's standard error from its residuals, and
//! * |slope|·span > z·σ_b, the change over the window exceeds z times the observer's 1σ bias
//!   uncertainty (the residual test alone is optimistic: successive b̂ are strongly correlated).
//!
//! **Only once the bias has converged.** The start-up transient of b̂ (and the one after every restart
//! of the observer) is a strong trend of the *estimate*, not of the bias: extrapolated over a 60 s
//! maneuver it costs thousands of arcseconds. So a fit uses only the trailing records whose own 1σ was
//! within [`CONVERGED_SIGMA_RATIO`] of the current one, and only when those span at least half the
//! window; otherwise the bias is held.

use crate::math::Vec3;
use core::cmp::Ordering;

/// Capacity of the (t, b̂) history (samples; 512 at To = 0.25 s is 128 s).
pub const FORECAST_CAPACITY: usize = 512;
/// A record belongs to the converged stretch when its bias 1σ was at most this multiple of the
/// current one (the Kalman σ falls as 1/√t during the transient: a factor 2 is 4× fewer samples).
pub const CONVERGED_SIGMA_RATIO: f64 = 2.0;

/// The trend forecaster.
#[derive(Clone, Debug)]
pub struct Forecast {
    t: [f64; FORECAST_CAPACITY],
    b: [Vec3; FORECAST_CAPACITY],
    sigma: [f64; FORECAST_CAPACITY],
    head: usize,
    len: usize,
    window_s: f64,
    z: f64,
    slope: Vec3,
    anchor_t: f64,
    anchor_b: Vec3,
    active: bool,
}

impl Forecast {
    /// A forecaster fitting the last `window_s` seconds, significance threshold `z` (e.g. 3).
    /// `window_s ≤ 0` disables the trend (always hold).
    #[must_use]
    pub fn new(window_s: f64, z: f64) -> Self {
        Self {
            t: [0.0; FORECAST_CAPACITY],
            b: [[0.0; 3]; FORECAST_CAPACITY],
            sigma: [f64::INFINITY; FORECAST_CAPACITY],
            head: 0,
            len: 0,
            window_s,
            z,
            slope: [0.0; 3],
            anchor_t: 0.0,
            anchor_b: [0.0; 3],
            active: false,
        }
    }

    /// Records the bias after a correction at `t_s` and its 1σ [rad/s]; ends any running forecast.
    pub fn record(&mut self, t_s: f64, b_rad_s: Vec3, sigma_rad_s: f64) {
        if let (Some(ts), Some(bs), Some(ss)) =
            (self.t.get_mut(self.head), self.b.get_mut(self.head), self.sigma.get_mut(self.head))
        {
            *ts = t_s;
            *bs = b_rad_s;
            *ss = sigma_rad_s;
        }
        self.head = (self.head + 1) % FORECAST_CAPACITY;
        self.len = (self.len + 1).min(FORECAST_CAPACITY);
        self.active = false;
    }

    /// The slope in use [rad/s²] (zero on held axes).
    #[must_use]
    pub fn slope(&self) -> Vec3 {
        self.slope
    }

    /// True while a forecast runs (between the first uncorrected instant and the next record).
    #[must_use]
    pub fn is_active(&self) -> bool {
        self.active
    }

    /// Fits the trend over the window ending at the last record; `bias_sigma_rad_s` is the observer's
    /// 1σ bias uncertainty. Sets the slope (zero on axes without a significant trend).
    pub fn fit(&mut self, bias_sigma_rad_s: f64) -> Vec3 {
        self.slope = [0.0; 3];
        if self.len == 0 {
            return self.slope;
        }
        let last = (self.head + FORECAST_CAPACITY - 1) % FORECAST_CAPACITY;
        let (t_last, b_last) =
            (self.t.get(last).copied().unwrap_or(0.0), self.b.get(last).copied().unwrap_or([0.0; 3]));
        self.anchor_t = t_last;
        self.anchor_b = b_last;
        if self.window_s.is_nan() || self.window_s <= 0.0 || self.len < 3 {
            return self.slope;
        }
        // Means over the samples within the window.
        let (mut n, mut st, mut sb) = (0.0, 0.0, [0.0; 3]);
        let (mut t_first, mut count) = (t_last, 0usize);
        let converged_below = CONVERGED_SIGMA_RATIO * bias_sigma_rad_s;
        for i in 0..self.len {
            let idx = (last + FORECAST_CAPACITY - i) % FORECAST_CAPACITY;
            let (Some(&ti), Some(bi), Some(&si)) = (self.t.get(idx), self.b.get(idx), self.sigma.get(idx)) else {
                break;
            };
            // A NaN σ never counts as converged.
            let converged = matches!(si.partial_cmp(&converged_below), Some(Ordering::Less | Ordering::Equal));
            if t_last - ti > self.window_s || !converged {
                break;
            }
            n += 1.0;
            st += ti - t_last;
            for k in 0..3 {
                sb[k] += bi[k];
            }
            t_first = ti;
            count += 1;
        }
        if count < 3 || t_last - t_first < 0.5 * self.window_s {
            return self.slope;
        }
        let tm = st / n;
        let bm = [sb[0] / n, sb[1] / n, sb[2] / n];
        let (mut sxx, mut sxy) = (0.0, [0.0; 3]);
        for i in 0..count {
            let idx = (last + FORECAST_CAPACITY - i) % FORECAST_CAPACITY;
            let (Some(&ti), Some(bi)) = (self.t.get(idx), self.b.get(idx)) else { break };
            let dx = ti - t_last - tm;
            sxx += dx * dx;
            for k in 0..3 {
                sxy[k] += dx * (bi[k] - bm[k]);
            }
        }
        if sxx.is_nan() || sxx <= 0.0 {
            return self.slope;
        }
        let slope = [sxy[0] / sxx, sxy[1] / sxx, sxy[2] / sxx];
        let mut ssr = [0.0; 3];
        for i in 0..count {
            let idx = (last + FORECAST_CAPACITY - i) % FORECAST_CAPACITY;
            let (Some(&ti), Some(bi)) = (self.t.get(idx), self.b.get(idx)) else { break };
            let dx = ti - t_last - tm;
            for k in 0..3 {
                let r = bi[k] - bm[k] - slope[k] * dx;
                ssr[k] += r * r;
            }
        }
        let span = t_last - t_first;
        for k in 0..3 {
            let se = libm::sqrt(ssr[k] / (n - 2.0) / sxx);
            let s = slope[k];
            if s.abs() > self.z * se && s.abs() * span > self.z * bias_sigma_rad_s {
                self.slope[k] = s;
            }
        }
        self.slope
    }

    /// Starts a forecast (fits the trend) unless one runs already.
    pub fn begin(&mut self, bias_sigma_rad_s: f64) {
        if !self.active {
            self.fit(bias_sigma_rad_s);
            self.active = self.len > 0;
        }
    }

    /// The forecast bias at `t_s` (the last recorded b̂ plus the significant trend); None without history.
    #[must_use]
    pub fn predict(&self, t_s: f64) -> Option<Vec3> {
        if !self.active {
            return None;
        }
        let dt = t_s - self.anchor_t;
        Some([
            self.anchor_b[0] + self.slope[0] * dt,
            self.anchor_b[1] + self.slope[1] * dt,
            self.anchor_b[2] + self.slope[2] * dt,
        ])
    }
}
