//! SINS configuration: every parameter with its unit, its default (the one source of defaults:
//! Python and the TOML loader read them from here through the bindings) and its validation.

use crate::calibration::GyroCalibration;
use crate::correct::luenberger::{CovarianceModel, GainSchedule, NoiseModel};
use crate::filter::savgol::{SavGol, SavGolError};
use crate::math::{vec3, Quat, Vec3, RAD_PER_ARCSEC, RAD_PER_DEG};

/// Increments larger than this [rad] (0.5 rad: ≥ 900 °/s at 32 Hz) are not physical: treated as bad.
pub const MAX_INCREMENT_RAD: f64 = 0.5;
/// Largest To/Tq of the paper's pasted-cubic integration (its intervals hold four quarters of
/// whole increments).
pub const MAX_STEPS_PER_INTERVAL: usize = 64;
/// Longest SG window (the rate filter and the paper's increment filter).
pub const MAX_SG_WINDOW: usize = crate::filter::savgol::MAX_WINDOW;

/// Default NIS threshold of the post-gap Kalman update of the coupled observer: the χ²(3) 99.9 %
/// quantile, the MEKF's gate (`MekfConfig::paper_default`), so that `Coupled` and `mekf-gated` use the
/// same samples. Measured (docs/sins.md): with the estimated calibration on `agile` it leaves to the
/// attitude reset the post-maneuver samples whose residual calibration error (δΔ × angle turned)
/// would otherwise be taken for bias (median bias RMS 1.38 % with the 5σ gate only, 1.14 % with it).
pub const GAP_UPDATE_CHI2: f64 = 16.27;

/// Smoothed (zero-phase, delayed) or real-time (causal) processing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Centred windows: the estimate for t is computed once the increments up to t + latency have
    /// arrived ([`crate::sins::Sins::latency_s`]).
    Smoothed,
    /// Causal, zero latency: end-point windows; the estimate for t is emitted by the push of the gyro
    /// sample ending at t. Strapdown integration only.
    RealTime,
}

/// How the attitude is integrated from the increments.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integration {
    /// Every increment reaches the integrator: one strapdown update per Tq
    /// ([`crate::sins::integrate`]). Any Tq and To.
    Strapdown,
    /// The paper's scheme (§5–6): the (SG-filtered, with `sg_in_integration`) increments summed over
    /// the four quarters of each To, a cubic ω̂(t) per To pasted to its neighbours, Dormand–Prince
    /// 5(4) of the MRP kinematics over each Tq. Needs To/Tq a multiple of 4; smoothed mode only.
    PastedCubic,
}

/// Estimator configuration (SI units; see docs/sins.md for the defaults and their reasons).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SinsConfig {
    /// Gyro sampling period Tq [s].
    pub tq_s: f64,
    /// Nominal AS period To [s] (> Tq; any ratio to Tq). Corrections happen at every AS sample,
    /// wherever it falls; To sets the covariance propagation cadence and, for
    /// [`Integration::PastedCubic`], the interval of the cubics (then To/Tq must be a multiple of 4,
    /// at most [`MAX_STEPS_PER_INTERVAL`]).
    pub to_s: f64,
    /// Output period Tp [s]: a multiple of Tq with Tq < Tp ≤ To.
    pub tp_s: f64,
    /// Attitude integration ([`Integration`]).
    pub integration: Integration,
    /// SG window (odd, ≤ 33; 1 disables the filter). Default 17 (0.53 s at 32 Hz; chosen by
    /// measurement, docs/sins.md).
    pub sg_window: usize,
    /// SG polynomial order (< window).
    pub sg_order: usize,
    /// Integrate the SG-filtered increments (the paper's literal scheme) instead of the raw ones.
    /// Default false: the filter then serves the rate estimate ω̂ only, the attitude integrates the
    /// raw increments through their own pasted cubic (same latency). SG smoothing attenuates fast
    /// motion and with it the non-commutative (coning) part of the rotation; see docs/sins.md.
    pub sg_in_integration: bool,
    /// DP5 steps per Tq (1 or 2).
    pub dp5_substeps: usize,
    /// Sensor noise (observer gains and gate).
    pub noise: NoiseModel,
    /// Gain schedule of the observer.
    pub gains: GainSchedule,
    /// Covariance model of the observer gains ([`CovarianceModel`]; docs/sins.md "Coupled covariance").
    /// With `Coupled` the first AS sample after a gap is a Kalman update of the propagated 6×6
    /// covariance when it passes its gate (the attitude reset only otherwise).
    pub covariance: CovarianceModel,
    /// With `Coupled`: the first AS sample after a gap is a Kalman update only if its NIS
    /// zᵀ(P11 + R)⁻¹z ≤ this (χ²(3); ≤ 0: never, always the attitude reset; +∞: the σ gate only).
    /// Default [`GAP_UPDATE_CHI2`].
    pub gap_update_chi2: f64,
    /// Correction only while |ω̂| ≤ this [rad/s] (paper: 0.5 °/s).
    pub rate_threshold_rad_s: f64,
    /// Reset the attitude to the AS at the first correction after a gap longer than this [s].
    pub gap_reset_s: f64,
    /// Window of the bias trend fit for the forecast [s] (≤ 0: hold the bias).
    pub forecast_window_s: f64,
    /// Significance threshold of the forecast slope (in σ).
    pub forecast_z: f64,
    /// Outlier gate in σ of the predicted innovation, per axis (≤ 0 disables); also the width of the
    /// agreement test of two samples in a re-acquisition.
    pub gate_sigma: f64,
    /// Outlier gate on the normalised innovation squared, χ²(3) (≤ 0 disables). Default
    /// [`crate::correct::mekf::CHI2_3DOF_999`], the MEKF's: the same samples pass both filters.
    pub gate_chi2: f64,
    /// Bias estimate at start [rad/s].
    pub initial_bias_rad_s: Vec3,
    /// Prior 1σ of the bias per axis [rad/s].
    pub initial_bias_sigma_rad_s: f64,
    /// Prior 1σ of a given initial attitude per axis [rad].
    pub initial_attitude_sigma_rad: f64,
    /// Attitude at the start of the first increment; None: from the first valid AS sample.
    pub initial_quaternion: Option<Quat>,
    /// Gyro calibration applied to every increment.
    pub calibration: GyroCalibration,
    /// Processing mode.
    pub mode: Mode,
    /// AS quaternions whose norm differs from 1 by more than this are refused.
    pub quat_norm_tol: f64,
    /// Largest angular acceleration of the body [rad/s²]: the spike screen's physical bound
    /// ([`crate::screen`]; ≤ 0 disables the spike screen).
    pub max_angular_accel_rad_s2: f64,
    /// Gyro rate limit per axis [rad/s] (saturation; +∞: unknown, flat tops still detected).
    pub gyro_rate_limit_rad_s: f64,
    /// AS noise growth with the body rate: σ(ω) = σ·(1 + k·|ω̂|[°/s]), k per °/s (0: none).
    pub star_rate_noise_gain_per_deg_s: f64,
    /// 1σ error of the AS time tags [s]: adds (σ_t ω̂)(σ_t ω̂)ᵀ to the AS noise covariance (0: none).
    pub star_time_sigma_s: f64,
}

impl Default for SinsConfig {
    fn default() -> Self {
        Self {
            tq_s: 0.031_25,
            to_s: 0.25,
            tp_s: 0.25,
            integration: Integration::Strapdown,
            sg_window: 17,
            sg_order: 3,
            sg_in_integration: false,
            dp5_substeps: 1,
            noise: NoiseModel::PAPER,
            gains: GainSchedule::Kalman,
            covariance: CovarianceModel::Coupled,
            gap_update_chi2: GAP_UPDATE_CHI2,
            rate_threshold_rad_s: 0.5 * RAD_PER_DEG,
            gap_reset_s: 2.0,
            forecast_window_s: 20.0,
            forecast_z: 3.0,
            gate_sigma: 5.0,
            gate_chi2: crate::correct::mekf::CHI2_3DOF_999,
            initial_bias_rad_s: [0.0; 3],
            initial_bias_sigma_rad_s: 5.0 * RAD_PER_ARCSEC,
            initial_attitude_sigma_rad: 10.0 * RAD_PER_ARCSEC,
            initial_quaternion: None,
            calibration: GyroCalibration::IDENTITY,
            mode: Mode::Smoothed,
            quat_norm_tol: 1e-3,
            max_angular_accel_rad_s2: crate::screen::DEFAULT_MAX_ANGULAR_ACCEL_RAD_S2,
            gyro_rate_limit_rad_s: f64::INFINITY,
            star_rate_noise_gain_per_deg_s: 0.0,
            star_time_sigma_s: 0.0,
        }
    }
}

/// Why a configuration was refused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConfigError {
    /// Tq must be finite and > 0.
    Tq,
    /// To must be finite and longer than Tq.
    To,
    /// The pasted-cubic integration needs To/Tq an integer multiple of 4 within 4..=64.
    ToNotMultipleOf4Tq,
    /// The pasted-cubic integration runs in smoothed mode only.
    PastedCubicRealTime,
    /// Tp/Tq must be an integer with Tq < Tp ≤ To.
    Tp,
    /// The SG window/order are invalid.
    SavGol(SavGolError),
    /// DP5 substeps must be 1 or 2.
    Substeps,
    /// A noise value is negative or not finite, or the AS noise is not > 0.
    Noise,
    /// Constant gains must satisfy 0 < g1 ≤ 1 and g2 ≥ 0, finite.
    Gains,
    /// Another parameter is negative or not finite (named).
    Parameter(&'static str),
    /// The initial quaternion is not finite or not unit within `quat_norm_tol`.
    InitialQuaternion,
}

fn finite_pos(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

fn finite_nonneg(x: f64) -> bool {
    x.is_finite() && x >= 0.0
}

/// An integer ratio a/b when it is one to 1e-9 relative.
fn ratio(a: f64, b: f64) -> Option<u64> {
    let r = a / b;
    let n = libm::round(r);
    if r.is_finite() && n >= 1.0 && (r - n).abs() <= 1e-9 * n {
        Some(n as u64)
    } else {
        None
    }
}

/// What a valid configuration implies: N = round(To/Tq) (the gap-fill limit and the propagation
/// cadence; exact for the pasted cubic), P = Tp/Tq, the SG filter, the initial attitude.
#[derive(Clone, Debug)]
pub(crate) struct Derived {
    pub(crate) n: usize,
    pub(crate) p_out: u64,
    pub(crate) sg: SavGol,
    pub(crate) q0: Quat,
    pub(crate) attitude_known: bool,
}

impl SinsConfig {
    /// Checks every parameter; returns what the estimator derives from them.
    pub(crate) fn validate(&self) -> Result<Derived, ConfigError> {
        let cfg = self;
        if !finite_pos(cfg.tq_s) {
            return Err(ConfigError::Tq);
        }
        if !(finite_pos(cfg.to_s) && cfg.to_s > cfg.tq_s) {
            return Err(ConfigError::To);
        }
        let n = match cfg.integration {
            Integration::PastedCubic => {
                let n = ratio(cfg.to_s, cfg.tq_s).ok_or(ConfigError::ToNotMultipleOf4Tq)?;
                if n % 4 != 0 || n as usize > MAX_STEPS_PER_INTERVAL {
                    return Err(ConfigError::ToNotMultipleOf4Tq);
                }
                if cfg.mode == Mode::RealTime {
                    return Err(ConfigError::PastedCubicRealTime);
                }
                n
            }
            Integration::Strapdown => libm::round(cfg.to_s / cfg.tq_s).max(1.0) as u64,
        };
        let p = ratio(cfg.tp_s, cfg.tq_s).ok_or(ConfigError::Tp)?;
        if p < 2 || cfg.tp_s > cfg.to_s * (1.0 + 1e-9) {
            return Err(ConfigError::Tp);
        }
        let sg = SavGol::new(cfg.sg_window, cfg.sg_order).map_err(ConfigError::SavGol)?;
        if !(1..=2).contains(&cfg.dp5_substeps) {
            return Err(ConfigError::Substeps);
        }
        let nz = &cfg.noise;
        if !(finite_nonneg(nz.arw_rad_rt_s) && finite_nonneg(nz.rrw_rad_s_rt_s) && finite_pos(nz.star_noise_rad)) {
            return Err(ConfigError::Noise);
        }
        if let GainSchedule::Constant { g1, g2_per_s } = cfg.gains {
            if !(g1.is_finite() && g1 > 0.0 && g1 <= 1.0 && finite_nonneg(g2_per_s)) {
                return Err(ConfigError::Gains);
            }
        }
        if cfg.max_angular_accel_rad_s2.is_nan() {
            return Err(ConfigError::Parameter("max_angular_accel_rad_s2"));
        }
        if cfg.gyro_rate_limit_rad_s.is_nan() || cfg.gyro_rate_limit_rad_s <= 0.0 {
            return Err(ConfigError::Parameter("gyro_rate_limit_rad_s"));
        }
        let checks: [(&'static str, f64); 10] = [
            ("star_rate_noise_gain_per_deg_s", cfg.star_rate_noise_gain_per_deg_s),
            ("star_time_sigma_s", cfg.star_time_sigma_s),
            ("gate_chi2", if cfg.gate_chi2.is_nan() { f64::NAN } else { cfg.gate_chi2.abs() }),
            ("rate_threshold_rad_s", cfg.rate_threshold_rad_s),
            ("gap_reset_s", cfg.gap_reset_s),
            ("forecast_z", cfg.forecast_z),
            ("initial_bias_sigma_rad_s", cfg.initial_bias_sigma_rad_s),
            ("initial_attitude_sigma_rad", cfg.initial_attitude_sigma_rad),
            ("quat_norm_tol", cfg.quat_norm_tol),
            ("gate_sigma", if cfg.gate_sigma.is_nan() { f64::NAN } else { cfg.gate_sigma.abs() }),
        ];
        for (name, v) in checks {
            if !finite_nonneg(v) {
                return Err(ConfigError::Parameter(name));
            }
        }
        if !cfg.forecast_window_s.is_finite() {
            return Err(ConfigError::Parameter("forecast_window_s"));
        }
        if !vec3::is_finite(cfg.initial_bias_rad_s) {
            return Err(ConfigError::Parameter("initial_bias_rad_s"));
        }
        let m = cfg.calibration.scale_error;
        if !(m.is_finite() && m.abs() < 0.5 && vec3::is_finite(cfg.calibration.misalignment_rad)) {
            return Err(ConfigError::Parameter("calibration"));
        }
        let (q0, attitude_known) = match cfg.initial_quaternion {
            Some(q) => {
                let nq = q.norm();
                if !(q.is_finite() && (nq - 1.0).abs() <= cfg.quat_norm_tol) {
                    return Err(ConfigError::InitialQuaternion);
                }
                (q.normalized().ok_or(ConfigError::InitialQuaternion)?, true)
            }
            None => (Quat::IDENTITY, false),
        };
        Ok(Derived { n: n as usize, p_out: p, sg, q0, attitude_known })
    }
}
