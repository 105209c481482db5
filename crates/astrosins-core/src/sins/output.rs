//! Output stage: the coordinated estimates (paper §6: Λ̂_l, ω̂_l at the period Tp) queued for the
//! caller, and the event counters that tell what happened to every input.

use crate::math::{Quat, Vec3};
use crate::ring::Ring;
use crate::sins::config::MAX_STEPS_PER_INTERVAL;

/// Output queue capacity (estimates not yet popped).
pub const OUTPUT_CAPACITY: usize = 2 * MAX_STEPS_PER_INTERVAL + 16;

/// One coordinated estimate with the bias estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SinsEstimate {
    /// Time [s] (a multiple of Tp from the start of the first increment).
    pub t_s: f64,
    /// Body-to-inertial attitude Λ̂ (scalar first, λ0 ≥ 0).
    pub q_bi: Quat,
    /// Body rate ω̂ = ω̂_raw + b̂ [rad/s], body axes.
    pub omega_b_rad_s: Vec3,
    /// Bias estimate b̂ [rad/s] (ω ≈ S^Δᵀ ω^g_m/(1 − m) + b̂).
    pub bias_rad_s: Vec3,
    /// True when an AS correction (or reset) was applied at this instant.
    pub corrected: bool,
    /// 1σ attitude uncertainty per axis [rad] of the observer model.
    pub attitude_sigma_rad: f64,
    /// 1σ bias uncertainty per axis [rad/s].
    pub bias_sigma_rad_s: f64,
    /// False when the estimator cannot vouch for this estimate: a gyro saturation not yet followed by
    /// a re-acquisition of the attitude from the AS, or a gross disagreement with the last AS sample
    /// not yet settled ([`crate::sins::correct`]).
    pub quality: bool,
}

/// Event counters: every input sample ends in exactly one of them (or several for AS samples:
/// rejected, outlier, correction, reset).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Gyro samples accepted.
    pub gyro_samples: u64,
    /// Non-finite increments replaced.
    pub bad_increments: u64,
    /// Spikes replaced by the line through their predecessors ([`crate::screen`]).
    pub gyro_spikes: u64,
    /// Increments at saturation (flat top or the configured rate limit).
    pub gyro_saturated: u64,
    /// Missing gyro samples filled by rate hold.
    pub gyro_filled: u64,
    /// Restarts after long gaps.
    pub restarts: u64,
    /// Gyro samples dropped after a restart (before the re-aligned To grid).
    pub gyro_dropped: u64,
    /// Gyro samples refused for their time tag.
    pub time_errors: u64,
    /// AS samples refused (non-finite, non-unit) or too late.
    pub stars_rejected: u64,
    /// AS samples lost because the AS queue was full (more than its capacity ahead of the integration).
    pub stars_dropped: u64,
    /// Valid AS samples that matched no correction instant (more than Tq/4 off the To grid).
    pub stars_off_grid: u64,
    /// Corrections applied (bias updated).
    pub corrections: u64,
    /// Attitude resets to the AS (initialisation and after gaps).
    pub resets: u64,
    /// AS samples rejected by the outlier gate.
    pub outliers: u64,
    /// Estimates dropped because the output queue was full (oldest dropped).
    pub output_overflows: u64,
}

/// Normalised innovation squared zᵀ(P11 + R)⁻¹z of the AS samples (z = δ, the error vector; P11 the
/// propagated attitude covariance, R the sample's AS noise): sums and counts over the samples the
/// observer judged (attitude known, on a route) and over those it used for a Kalman update. For a
/// consistent filter the innovations are white with covariance P11 + R, so the NIS is χ²(3)
/// distributed: mean 3 (Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking and
/// Navigation* (2001), §5.4.2, eq. 5.4.2-8).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NisStats {
    /// Σ NIS over the samples used for an update (the gate passed).
    pub used_sum: f64,
    /// Samples used for an update.
    pub used_count: u64,
    /// Σ NIS over every judged sample (used, outliers, resets after a gap).
    pub judged_sum: f64,
    /// Samples judged.
    pub judged_count: u64,
}

impl NisStats {
    /// Records a judged sample's NIS (`used`: it updated the observer). A NIS that cannot be formed
    /// (singular innovation covariance) is not counted.
    pub fn record(&mut self, nis: f64, used: bool) {
        if !nis.is_finite() {
            return;
        }
        self.judged_sum += nis;
        self.judged_count += 1;
        if used {
            self.used_sum += nis;
            self.used_count += 1;
        }
    }

    /// Mean NIS of the used samples (None without any).
    #[must_use]
    pub fn used_mean(&self) -> Option<f64> {
        (self.used_count > 0).then(|| self.used_sum / self.used_count as f64)
    }

    /// Mean NIS of the judged samples (None without any).
    #[must_use]
    pub fn judged_mean(&self) -> Option<f64> {
        (self.judged_count > 0).then(|| self.judged_sum / self.judged_count as f64)
    }
}

/// The queue of estimates not yet read; a full queue drops its oldest estimate and counts it.
#[derive(Clone, Debug, Default)]
pub struct Output {
    queue: Ring<SinsEstimate, OUTPUT_CAPACITY>,
}

impl Output {
    /// Queues an estimate (the oldest is dropped, and counted, when the caller does not read).
    pub fn emit(&mut self, e: SinsEstimate) {
        let _ = self.queue.push(e);
    }

    /// The oldest estimate not yet read.
    pub fn pop(&mut self) -> Option<SinsEstimate> {
        self.queue.pop()
    }

    /// Estimates dropped so far.
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.queue.dropped()
    }
}
