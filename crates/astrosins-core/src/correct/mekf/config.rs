//! The MEKF's configuration (SI units, defaults, validation) and the vocabulary of its outcomes:
//! what became of each gyro and AS sample, the counters of them, the filter's snapshot.

use crate::calibration::GyroCalibration;
use crate::integrate::strapdown::Algorithm;
use crate::math::{vec3, Mat6, Quat, Vec3};

/// Chi-square(3) quantile at 99.9 % (the default NIS gate): `scipy.stats.chi2.ppf(0.999, 3)` = 16.266.
pub const CHI2_3DOF_999: f64 = 16.266_236_196_238_1;
/// Chi-square(3) quantile at 99 %: `scipy.stats.chi2.ppf(0.99, 3)` = 11.345.
pub const CHI2_3DOF_99: f64 = 11.344_866_730_144_373;

/// A unit quaternion is accepted when `| |Λ| − 1 | ≤` this (AS quaternions arrive normalised to float
/// precision; 1e-6 leaves room for single-precision telemetry, ≈ 0.2 arcsec of equivalent rotation).
pub const UNIT_NORM_TOL: f64 = 1e-6;

/// Increments larger than this [rad] are not physical (the SINS's bound,
/// [`crate::sins::MAX_INCREMENT_RAD`]): held like a non-finite one.
pub const MAX_INCREMENT_RAD: f64 = crate::sins::MAX_INCREMENT_RAD;

/// Configuration of the MEKF (SI units). Validated once by [`super::Mekf::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MekfConfig {
    /// Gyro sampling period Tq [s] (one increment per Tq).
    pub tq_s: f64,
    /// Gyro angle random walk σ_v [rad/√s] (per-increment σ = σ_v √Tq).
    pub arw_rad_rt_s: f64,
    /// Gyro rate random walk σ_u [rad/s/√s] (bias drift).
    pub rrw_rad_s_rt_s: f64,
    /// Isotropic AS noise σ_st [rad], 1σ per axis, of the combined quaternion ([`super::Mekf::update_default`]).
    pub star_noise_rad: f64,
    /// NIS gate: a measurement with `zᵀS⁻¹z` above this is rejected (chi-square(3) quantile;
    /// `f64::INFINITY` disables gating).
    pub gate_chi2: f64,
    /// Initial attitude 1σ per axis [rad] when the filter starts from an AS sample or a given Λ̂.
    pub initial_attitude_sigma_rad: f64,
    /// Initial bias 1σ per axis [rad/s].
    pub initial_bias_sigma_rad_s: f64,
    /// Initial bias estimate b̂₀ [rad/s].
    pub initial_bias_rad_s: Vec3,
    /// Gyro calibration applied to every increment (scale error m, misalignment Δ).
    pub calibration: GyroCalibration,
    /// Integrate with the coning (and higher) terms of `integration`; false: φ = a (first order).
    pub coning_correction: bool,
    /// The strapdown algorithm: [`Algorithm::Causal`] (default, the SINS's real-time one) or the
    /// classical [`Algorithm::TwoSample`] (a standard MEKF); the smoothed one needs look-ahead and is
    /// refused.
    pub integration: Algorithm,
    /// After this many consecutive gated AS samples the filter restarts its attitude from the next
    /// valid sample (a wrong start or a long outage must not lock the gate for good); 0 disables.
    pub max_consecutive_rejections: u32,
    /// Rate gate [rad/s]: an AS sample is skipped ([`UpdateOutcome::RateGated`]) while |ω̂| exceeds it.
    /// Must be > 0; `f64::INFINITY` (default) disables the gate.
    pub max_update_rate_rad_s: f64,
    /// Rate-dependent AS noise σ(ω) = σ·(1 + k·|ω̂|[°/s]): k per °/s, finite and ≥ 0 (default 0 = off).
    pub star_rate_noise_gain_per_deg_s: f64,
    /// 1σ error of the AS time tags [s]: adds (σ_t ω̂)(σ_t ω̂)ᵀ to every R (finite, ≥ 0; 0 = none).
    pub star_time_sigma_s: f64,
    /// Largest angular acceleration of the body [rad/s²]: the spike screen's physical bound
    /// ([`crate::screen`]; ≤ 0 disables the spike screen).
    pub max_angular_accel_rad_s2: f64,
    /// Gyro rate limit per axis [rad/s] (saturation; +∞: unknown, flat tops still detected).
    pub gyro_rate_limit_rad_s: f64,
}

impl MekfConfig {
    /// Defaults of the reference scenario (DESIGN.md §5, §7): Tq = 1/32 s, 0.013″ per increment,
    /// RRW 1e-4 ″/s/√s, 0.33″ AS noise, 99.9 % gate, initial σ of 1° in attitude and 10 ″/s in bias;
    /// the SINS's increment screen (100 °/s², rate limit unknown).
    #[must_use]
    pub fn paper_default() -> Self {
        let arcsec = crate::math::RAD_PER_ARCSEC;
        let tq = 1.0 / 32.0;
        Self {
            tq_s: tq,
            arw_rad_rt_s: 0.013 * arcsec / libm::sqrt(tq),
            rrw_rad_s_rt_s: 1e-4 * arcsec,
            star_noise_rad: 0.33 * arcsec,
            gate_chi2: CHI2_3DOF_999,
            initial_attitude_sigma_rad: crate::math::RAD_PER_DEG,
            initial_bias_sigma_rad_s: 10.0 * arcsec,
            initial_bias_rad_s: [0.0; 3],
            calibration: GyroCalibration::IDENTITY,
            coning_correction: true,
            integration: Algorithm::Causal,
            max_consecutive_rejections: 20,
            max_update_rate_rad_s: f64::INFINITY,
            star_rate_noise_gain_per_deg_s: 0.0,
            star_time_sigma_s: 0.0,
            max_angular_accel_rad_s2: crate::screen::DEFAULT_MAX_ANGULAR_ACCEL_RAD_S2,
            gyro_rate_limit_rad_s: f64::INFINITY,
        }
    }

    /// The first invalid parameter, if any.
    pub(super) fn validate(&self) -> Result<(), MekfConfigError> {
        if !finite_pos(self.tq_s) {
            return Err(MekfConfigError::SamplePeriod);
        }
        if !(finite_nonneg(self.arw_rad_rt_s) && finite_nonneg(self.rrw_rad_s_rt_s)) {
            return Err(MekfConfigError::GyroNoise);
        }
        if !finite_pos(self.star_noise_rad) {
            return Err(MekfConfigError::StarNoise);
        }
        if self.gate_chi2.is_nan() || self.gate_chi2 <= 0.0 {
            return Err(MekfConfigError::Gate);
        }
        if !(finite_pos(self.initial_attitude_sigma_rad)
            && finite_pos(self.initial_bias_sigma_rad_s)
            && vec3::is_finite(self.initial_bias_rad_s))
        {
            return Err(MekfConfigError::Initial);
        }
        let cal = &self.calibration;
        if !(cal.scale_error.is_finite() && cal.scale_error.abs() < 0.5 && vec3::is_finite(cal.misalignment_rad)) {
            return Err(MekfConfigError::Calibration);
        }
        if self.integration == Algorithm::Smoothed {
            return Err(MekfConfigError::Integration);
        }
        if self.max_update_rate_rad_s.is_nan()
            || self.max_update_rate_rad_s <= 0.0
            || !finite_nonneg(self.star_rate_noise_gain_per_deg_s)
            || !finite_nonneg(self.star_time_sigma_s)
        {
            return Err(MekfConfigError::RateGate);
        }
        if self.max_angular_accel_rad_s2.is_nan()
            || self.gyro_rate_limit_rad_s.is_nan()
            || self.gyro_rate_limit_rad_s <= 0.0
        {
            return Err(MekfConfigError::Screen);
        }
        Ok(())
    }
}

pub(super) fn finite_nonneg(x: f64) -> bool {
    x.is_finite() && x >= 0.0
}

pub(super) fn finite_pos(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

/// Why a configuration was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MekfConfigError {
    /// Tq must be finite and > 0.
    SamplePeriod,
    /// ARW and RRW must be finite and ≥ 0.
    GyroNoise,
    /// The AS noise must be finite and > 0.
    StarNoise,
    /// The gate must be > 0 (may be infinite).
    Gate,
    /// Initial σ must be finite and > 0; b̂₀ finite.
    Initial,
    /// Scale error must be finite with |m| < 0.5, misalignment finite.
    Calibration,
    /// The rate gate must be > 0 (may be infinite); the rate noise gain and the time-tag σ finite
    /// and ≥ 0.
    RateGate,
    /// The integration must be causal (the filter has no look-ahead).
    Integration,
    /// The screen's acceleration bound must be a number, the gyro rate limit > 0 (may be infinite).
    Screen,
}

/// What became of one gyro sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PropagateStatus {
    /// The state and covariance were propagated over Tq.
    Propagated,
    /// The filter has no attitude yet (no AS sample and no given Λ̂): the sample was ignored.
    NotInitialized,
    /// A non-finite or unphysical increment (above [`MAX_INCREMENT_RAD`]): the previous one was used
    /// in its place (rate hold, as the SINS) and counted.
    InvalidIncrement,
}

/// What became of one AS sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UpdateOutcome {
    /// Used in a Kalman update.
    Accepted,
    /// Rejected by the NIS gate (state unchanged).
    Gated,
    /// The first valid sample: the attitude was initialised from it (no update).
    Initialized,
    /// After `max_consecutive_rejections` gated samples, or on re-acquisition (after a rate-gated
    /// stretch or a gyro saturation, module docs): the attitude restarted from this sample.
    Restarted,
    /// Not finite, or not unit within [`UNIT_NORM_TOL`]: ignored.
    InvalidQuaternion,
    /// The noise matrix is not finite, or S is not invertible: ignored.
    InvalidNoise,
    /// |ω̂| above `max_update_rate_rad_s`: not used (state unchanged; covariance by propagation only).
    RateGated,
    /// After a gyro saturation: not used for an update; a candidate for the re-acquisition of the
    /// attitude (module docs), which needs two agreeing samples.
    Reacquiring,
}

/// How many AS samples ended in each [`UpdateOutcome`] since [`super::Mekf::new`], and what the
/// increment screen found (saturating counts).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MekfCounters {
    pub accepted: u32,
    pub gated: u32,
    pub rate_gated: u32,
    pub initialized: u32,
    pub restarted: u32,
    pub invalid: u32,
    /// AS samples held while the attitude waited for its re-acquisition after a saturation.
    pub reacquiring: u32,
    /// Gyro increments replaced by the line through their predecessors ([`crate::screen`]).
    pub gyro_spikes: u64,
    /// Gyro increments at saturation (flat top or the configured rate limit).
    pub gyro_saturated: u64,
    /// Non-finite or unphysical increments replaced by the previous one.
    pub bad_increments: u64,
    /// Gaps in the gyro stream bridged ([`super::Mekf::bridge_gap`]) and the increments they lost.
    pub gaps: u64,
    pub gyro_filled: u64,
}

impl MekfCounters {
    pub(super) fn count(&mut self, outcome: UpdateOutcome) {
        let c = match outcome {
            UpdateOutcome::Accepted => &mut self.accepted,
            UpdateOutcome::Gated => &mut self.gated,
            UpdateOutcome::RateGated => &mut self.rate_gated,
            UpdateOutcome::Initialized => &mut self.initialized,
            UpdateOutcome::Restarted => &mut self.restarted,
            UpdateOutcome::InvalidQuaternion | UpdateOutcome::InvalidNoise => &mut self.invalid,
            UpdateOutcome::Reacquiring => &mut self.reacquiring,
        };
        *c = c.saturating_add(1);
    }
}

/// Result of [`super::Mekf::update`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpdateStatus {
    /// True when the sample was used in a Kalman update.
    pub accepted: bool,
    /// Normalised innovation squared `zᵀ S⁻¹ z` (NaN when not computed).
    pub nis: f64,
    /// Residual z = 2 vect(Λ̂̃ ∘ Λ_m) before the update [rad, body axes] (zero when not computed).
    pub residual_rad: Vec3,
    pub outcome: UpdateOutcome,
}

/// A snapshot of the filter: Λ̂, b̂ [rad/s], P (error state δθ, δb) and ω̂ [rad/s].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MekfState {
    pub q_bi: Quat,
    pub bias_rad_s: Vec3,
    pub p: Mat6,
    /// Rate estimate at the last gyro time tag (body axes).
    pub omega_b_rad_s: Vec3,
}
