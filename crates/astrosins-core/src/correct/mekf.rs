//! Multiplicative extended Kalman filter with gyro-bias states (Lefferts, Markley & Shuster 1982,
//! J. Guidance 5(5), "Kalman filtering for spacecraft attitude estimation"), propagated with the IB
//! increments and updated with AS quaternions. Fixed 6×6 arrays, no heap, no panic per sample.
//!
//! **State.** Attitude Λ̂ (body B relative to I, DESIGN.md §2) and gyro bias b̂ [rad/s, body axes]
//! with the project's sign: `ω ≈ S^Δᵀ ω^g_m /(1 − m) + b̂` (b̂ is *added* to the corrected rate).
//! **Error state** x = (δθ, δb): the truth is `Λ = Λ̂ ∘ δΛ(δθ)` (δθ a small rotation in the estimate's
//! body axes) and `b = b̂ + δb`. Its dynamics (body-frame error; Markley & Crassidis, *Fundamentals of
//! Spacecraft Attitude Determination and Control*, 2014, §6.2 with the bias sign of this project):
//! `δθ̇ = −[ω̂×] δθ + δb − η_v`, `δḃ = η_u`, so `F = [[−[ω̂×], I], [0, 0]]`.
//!
//! **Propagation** over one gyro period Tq with the calibrated increment `i = S^Δᵀ i^g/(1 − m)`
//! ([`IncrementCorrector::apply`]): the rotation vector φ of the step from the causal window of the
//! last six bias-corrected increments `a = i + b̂ Tq` — the SINS's own real-time strapdown algorithm
//! ([`crate::integrate::strapdown::Algorithm::Causal`]: designed second-order coning terms and the
//! sixth-order Magnus grades; the classical two-sample `a + (1/12) a_prev × a` of Savage 1998 is the
//! `TwoSample` variant), then `Λ̂ ← Λ̂ ∘ Λ(φ)`. Covariance `P ← Φ P Φᵀ + Q` with the exact
//! transition of `F` for a constant ω̂ over Tq:
//! `Φ11 = exp(−[ω̂×]Tq) = C(Λ(φ))ᵀ`, `Φ12 = ∫₀^Tq exp(−[ω̂×]s) ds
//!      = I Tq − [ω̂×](1 − cos θ)/|ω̂|² + [ω̂×]²(θ − sin θ)/|ω̂|³`, θ = |ω̂|Tq, `Φ21 = 0`, `Φ22 = I`,
//! and the discrete process noise of the ARW σ_v and RRW σ_u model (Crassidis & Junkins, *Optimal
//! Estimation of Dynamic Systems*, 2nd ed. 2012, §7.2.1, with the sign of Φ12 of this error model):
//! `Q11 = (σ_v² Tq + σ_u² Tq³/3) I`, `Q12 = Q21 = (σ_u² Tq²/2) I`, `Q22 = σ_u² Tq I`.
//!
//! **Update** with an AS quaternion `Λ_m = Λ ∘ δΛ(v)`, v ~ N(0, R_body): residual
//! `z = 2 vect(Λ̂̃ ∘ Λ_m)` ([`crate::math::error_vector`]), `H = [I 0]`, `S = P11 + R`,
//! `K = P Hᵀ S⁻¹`, Joseph form `P ← (I − KH) P (I − KH)ᵀ + K R Kᵀ` (Bucy & Joseph 1968), symmetrised;
//! the correction `Λ̂ ← Λ̂ ∘ Λ(δθ̂)`, `b̂ ← b̂ + δb̂` resets the error state to zero (the second-order
//! reset term of Markley 2003 is neglected: δθ̂ ≈ 1e-6 rad). Innovation gating: a sample with
//! `NIS = zᵀ S⁻¹ z` above the configured chi-square(3) threshold is rejected and leaves the state
//! untouched ([`CHI2_3DOF_999`] = 16.27 for 99.9 %; a sample of a consistent filter is rejected with
//! probability 0.1 %).
//!
//! **Rate gate.** With `max_update_rate_rad_s` finite, an AS sample is not used while the filter's own
//! rate estimate |ω̂| (calibrated gyro rate + b̂, at the last gyro time) exceeds it
//! ([`UpdateOutcome::RateGated`], counted in [`MekfCounters::rate_gated`]): state and covariance then
//! evolve by pure propagation. This is the paper's rule for the SINS (Somov et al. §9: correction only
//! on routes, |ω| ≤ 0.5 °/s): during a fast maneuver the residual calibration error × |ω| is
//! indistinguishable from a bias and would be absorbed into b̂ (DESIGN.md §7). The first valid sample
//! still initialises the attitude at any rate; a pending restart waits for a sample below the gate.
//! Default `f64::INFINITY`: the standard MEKF, every valid sample used.
//!
//! **Re-acquisition after a gated maneuver.** The filter has no calibration states, so the attitude
//! error that a residual calibration error builds up over a maneuver (≈ |δΔ|·angle turned: 4″ × 75°
//! ≈ 5″ on `agile`) is not in the propagated P, and the first samples after the maneuver fail the NIS
//! gate. After a rate-gated stretch (until the next accepted sample) an NIS-rejected sample becomes a
//! candidate; when the next NIS-rejected sample's residual agrees with it,
//! `(z − z_c)ᵀ (2R)⁻¹ (z − z_c) ≤ gate_chi2` (two independent samples of the same attitude error;
//! an isolated outlier does not agree with its neighbour), the attitude restarts from that sample
//! *keeping b̂ and its covariance* (P11 = R, P12 = 0, P22 kept), like the SINS's attitude reset after a
//! gap. Reported as [`UpdateOutcome::Restarted`] (a discontinuity the smoother does not cross). The
//! generic restart after `max_consecutive_rejections` reopens the bias covariance instead, which on
//! `agile` costs ≈ 10 % bias RMS. Only a rate-gated filter ever re-acquires.
//!
//! **Rate-dependent noise.** With `star_rate_noise_gain_per_deg_s` = k > 0 the AS noise is modelled as
//! σ(ω) = σ·(1 + k·|ω̂|[°/s]) (the simulator's head model, docs/scenario.md), i.e. every R is scaled by
//! (1 + k·|ω̂|/(1 °/s))² before use; k = 0 (default) leaves R as given.
//!
//! **Per-head noise.** A head with mounting quaternion `Λ_h` (head frame relative to B) and noise
//! σ = (σ_x, σ_y, σ_z) about its own axes (z = boresight, larger) has `R_body = C_h diag(σ²) C_hᵀ`,
//! [`head_noise_body`]. The combined AS stream uses the isotropic `σ_st² I` of the configuration.

use crate::calibration::{GyroCalibration, IncrementCorrector};
use crate::correct::error_state::{ErrorState, ProcessNoise, Transition};
use crate::integrate::strapdown::{self, Algorithm};
use crate::math::{error_vector, mat3, vec3, Mat3, Mat6, Quat, Vec3};
use crate::ring::Ring;

/// Increments of the causal strapdown window (`Algorithm::Causal.window()`).
const STRAPDOWN_WINDOW: usize = 6;
const _: () =
    assert!(STRAPDOWN_WINDOW >= Algorithm::Causal.window() && STRAPDOWN_WINDOW >= Algorithm::TwoSample.window());

/// Chi-square(3) quantile at 99.9 % (the default NIS gate): `scipy.stats.chi2.ppf(0.999, 3)` = 16.266.
pub const CHI2_3DOF_999: f64 = 16.266_236_196_238_1;
/// Chi-square(3) quantile at 99 %: `scipy.stats.chi2.ppf(0.99, 3)` = 11.345.
pub const CHI2_3DOF_99: f64 = 11.344_866_730_144_373;

/// A unit quaternion is accepted when `| |Λ| − 1 | ≤` this (AS quaternions arrive normalised to float
/// precision; 1e-6 leaves room for single-precision telemetry, ≈ 0.2 arcsec of equivalent rotation).
pub const UNIT_NORM_TOL: f64 = 1e-6;

/// Configuration of the MEKF (SI units). Validated once by [`Mekf::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MekfConfig {
    /// Gyro sampling period Tq [s] (one increment per Tq).
    pub tq_s: f64,
    /// Gyro angle random walk σ_v [rad/√s] (per-increment σ = σ_v √Tq).
    pub arw_rad_rt_s: f64,
    /// Gyro rate random walk σ_u [rad/s/√s] (bias drift).
    pub rrw_rad_s_rt_s: f64,
    /// Isotropic AS noise σ_st [rad], 1σ per axis, of the combined quaternion ([`Mekf::update_default`]).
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
}

impl MekfConfig {
    /// Defaults of the reference scenario (DESIGN.md §5, §7): Tq = 1/32 s, 0.013″ per increment,
    /// RRW 1e-4 ″/s/√s, 0.33″ AS noise, 99.9 % gate, initial σ of 1° in attitude and 10 ″/s in bias.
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
        }
    }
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
    /// The rate gate must be > 0 (may be infinite); the rate noise gain finite and ≥ 0.
    RateGate,
    /// The integration must be causal (the filter has no look-ahead).
    Integration,
}

/// What became of one gyro sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PropagateStatus {
    /// The state and covariance were propagated over Tq.
    Propagated,
    /// The filter has no attitude yet (no AS sample and no given Λ̂): the sample was ignored.
    NotInitialized,
    /// A non-finite increment: ignored, state unchanged.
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
    /// After `max_consecutive_rejections` gated samples, or on re-acquisition after a rate-gated
    /// stretch (module docs): the attitude restarted from this sample.
    Restarted,
    /// Not finite, or not unit within [`UNIT_NORM_TOL`]: ignored.
    InvalidQuaternion,
    /// The noise matrix is not finite, or S is not invertible: ignored.
    InvalidNoise,
    /// |ω̂| above `max_update_rate_rad_s`: not used (state unchanged; covariance by propagation only).
    RateGated,
}

/// How many AS samples ended in each [`UpdateOutcome`] since [`Mekf::new`] (saturating).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MekfCounters {
    pub accepted: u32,
    pub gated: u32,
    pub rate_gated: u32,
    pub initialized: u32,
    pub restarted: u32,
    pub invalid: u32,
}

impl MekfCounters {
    fn count(&mut self, outcome: UpdateOutcome) {
        let c = match outcome {
            UpdateOutcome::Accepted => &mut self.accepted,
            UpdateOutcome::Gated => &mut self.gated,
            UpdateOutcome::RateGated => &mut self.rate_gated,
            UpdateOutcome::Initialized => &mut self.initialized,
            UpdateOutcome::Restarted => &mut self.restarted,
            UpdateOutcome::InvalidQuaternion | UpdateOutcome::InvalidNoise => &mut self.invalid,
        };
        *c = c.saturating_add(1);
    }
}

/// Result of [`Mekf::update`].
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

/// The MEKF. Create with [`Mekf::new`]; feed [`Mekf::propagate`] every gyro increment and
/// [`Mekf::update`] (or [`Mekf::update_default`]) every AS quaternion, in time order.
#[derive(Clone, Debug)]
pub struct Mekf {
    cfg: MekfConfig,
    corrector: IncrementCorrector,
    q: Quat,
    b: Vec3,
    p: ErrorState,
    process: ProcessNoise,
    initialized: bool,
    r_default: Mat3,
    /// Bias-corrected increment of the previous interval (coning term and rate extrapolation).
    a_prev: Vec3,
    have_prev: bool,
    /// The last calibrated increments (no bias), oldest first: the strapdown window.
    recent: Ring<Vec3, STRAPDOWN_WINDOW>,
    omega: Vec3,
    /// Transition of the last propagation (for the smoother).
    phi_last: Transition,
    rejections: u32,
    counters: MekfCounters,
    /// Since the last accepted sample a sample was rate-gated (re-acquisition armed).
    after_rate_gate: bool,
    /// Residual of the last NIS-rejected sample while armed (the re-acquisition candidate).
    candidate: Option<Vec3>,
}

fn finite_nonneg(x: f64) -> bool {
    x.is_finite() && x >= 0.0
}

fn finite_pos(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

/// `C_h diag(σ_x², σ_y², σ_z²) C_hᵀ`: the body-axes noise of a head with mounting quaternion `q_bh`
/// (head frame H relative to B, `v_B = Λ_h ∘ v_H ∘ Λ̃_h`) and 1σ noise `sigma_h_rad` about the head
/// axes (z = boresight).
#[must_use]
pub fn head_noise_body(q_bh: &Quat, sigma_h_rad: Vec3) -> Mat3 {
    let c = q_bh.to_dcm();
    let d = [
        [sigma_h_rad[0] * sigma_h_rad[0], 0.0, 0.0],
        [0.0, sigma_h_rad[1] * sigma_h_rad[1], 0.0],
        [0.0, 0.0, sigma_h_rad[2] * sigma_h_rad[2]],
    ];
    mat3::mul(&mat3::mul(&c, &d), &mat3::transpose(&c))
}

impl Mekf {
    /// Validates the configuration once; the filter starts uninitialised (no attitude) until
    /// [`Mekf::initialize`] or the first valid AS sample.
    pub fn new(cfg: &MekfConfig) -> Result<Self, MekfConfigError> {
        if !finite_pos(cfg.tq_s) {
            return Err(MekfConfigError::SamplePeriod);
        }
        if !(finite_nonneg(cfg.arw_rad_rt_s) && finite_nonneg(cfg.rrw_rad_s_rt_s)) {
            return Err(MekfConfigError::GyroNoise);
        }
        if !finite_pos(cfg.star_noise_rad) {
            return Err(MekfConfigError::StarNoise);
        }
        if cfg.gate_chi2.is_nan() || cfg.gate_chi2 <= 0.0 {
            return Err(MekfConfigError::Gate);
        }
        if !(finite_pos(cfg.initial_attitude_sigma_rad)
            && finite_pos(cfg.initial_bias_sigma_rad_s)
            && vec3::is_finite(cfg.initial_bias_rad_s))
        {
            return Err(MekfConfigError::Initial);
        }
        let cal = &cfg.calibration;
        if !(cal.scale_error.is_finite() && cal.scale_error.abs() < 0.5 && vec3::is_finite(cal.misalignment_rad)) {
            return Err(MekfConfigError::Calibration);
        }
        if cfg.integration == Algorithm::Smoothed {
            return Err(MekfConfigError::Integration);
        }
        if cfg.max_update_rate_rad_s.is_nan()
            || cfg.max_update_rate_rad_s <= 0.0
            || !finite_nonneg(cfg.star_rate_noise_gain_per_deg_s)
        {
            return Err(MekfConfigError::RateGate);
        }
        let s2 = cfg.star_noise_rad * cfg.star_noise_rad;
        Ok(Self {
            cfg: *cfg,
            corrector: IncrementCorrector::new(cal),
            q: Quat::IDENTITY,
            b: cfg.initial_bias_rad_s,
            p: Self::initial_covariance(cfg),
            process: ProcessNoise { arw_rad_rt_s: cfg.arw_rad_rt_s, rrw_rad_s_rt_s: cfg.rrw_rad_s_rt_s },
            initialized: false,
            r_default: mat3::scale(&mat3::IDENTITY, s2),
            a_prev: [0.0; 3],
            have_prev: false,
            recent: Ring::new(),
            omega: [0.0; 3],
            phi_last: Transition { a: mat3::IDENTITY, b: [[0.0; 3]; 3] },
            rejections: 0,
            counters: MekfCounters::default(),
            after_rate_gate: false,
            candidate: None,
        })
    }

    fn initial_covariance(cfg: &MekfConfig) -> ErrorState {
        ErrorState::new(
            cfg.initial_attitude_sigma_rad * cfg.initial_attitude_sigma_rad,
            cfg.initial_bias_sigma_rad_s * cfg.initial_bias_sigma_rad_s,
        )
    }

    /// The configuration the filter was built with.
    #[must_use]
    pub fn config(&self) -> &MekfConfig {
        &self.cfg
    }

    /// True once the filter has an attitude.
    #[must_use]
    pub fn is_initialized(&self) -> bool {
        self.initialized
    }

    /// Starts (or restarts) from a given attitude with the configured initial covariance and b̂₀.
    /// Returns false (and changes nothing) for a non-finite or non-unit quaternion.
    pub fn initialize(&mut self, q_bi: &Quat) -> bool {
        if !Self::unit_ok(q_bi) {
            return false;
        }
        self.q = q_bi.normalized().unwrap_or(Quat::IDENTITY);
        self.b = self.cfg.initial_bias_rad_s;
        self.p = Self::initial_covariance(&self.cfg);
        self.initialized = true;
        self.rejections = 0;
        self.after_rate_gate = false;
        self.candidate = None;
        true
    }

    /// Overwrites the state (e.g. a restart from a stored snapshot). The covariance is symmetrised;
    /// returns false (and changes nothing) when an input is not finite or Λ̂ not unit.
    pub fn set_state(&mut self, q_bi: &Quat, bias_rad_s: Vec3, p: &Mat6) -> bool {
        let p_ok = p.iter().all(|r| r.iter().all(|x| x.is_finite()));
        if !(Self::unit_ok(q_bi) && vec3::is_finite(bias_rad_s) && p_ok) {
            return false;
        }
        self.q = q_bi.normalized().unwrap_or(Quat::IDENTITY);
        self.b = bias_rad_s;
        self.p = ErrorState::from_mat6(p);
        self.initialized = true;
        true
    }

    fn unit_ok(q: &Quat) -> bool {
        q.is_finite() && (q.norm() - 1.0).abs() <= UNIT_NORM_TOL
    }

    /// Propagates over one gyro period with the gyro-axes increment `dtheta_g_rad` [rad] (the IB
    /// output of eq. (1) over (t − Tq, t]).
    pub fn propagate(&mut self, dtheta_g_rad: Vec3) -> PropagateStatus {
        if !vec3::is_finite(dtheta_g_rad) {
            return PropagateStatus::InvalidIncrement;
        }
        let tq = self.cfg.tq_s;
        // Calibrated body-axes increment plus the bias: a = S^Δᵀ i/(1 − m) + b̂ Tq.
        let i = self.corrector.apply(dtheta_g_rad);
        self.recent.slide(i);
        let a = vec3::axpy(i, tq, self.b);
        if !self.initialized {
            // No attitude yet, but the rate is known (a sample off the gyro clock can be carried).
            self.omega = vec3::scale(a, 1.0 / tq);
            self.a_prev = a;
            self.have_prev = true;
            return PropagateStatus::NotInitialized;
        }
        let phi = if self.cfg.coning_correction { self.strapdown_rotation(a) } else { a };
        let dq = strapdown::quat_of_rotvec(phi);
        self.q = self.q.mul(&dq).normalized().unwrap_or(self.q);
        // Rate at the end of the interval: the interval mean a/Tq is the rate at mid-interval;
        // extrapolate half a step with the difference of the last two means (second order).
        let w_mean = vec3::scale(a, 1.0 / tq);
        self.omega = if self.have_prev {
            vec3::axpy(w_mean, 0.5, vec3::sub(w_mean, vec3::scale(self.a_prev, 1.0 / tq)))
        } else {
            w_mean
        };
        self.a_prev = a;
        self.have_prev = true;

        // Φ = [[A, B], [0, I]], A = C(ΔΛ)ᵀ = exp(−[ω̂×]Tq), B = Φ12 (module docs).
        self.phi_last = Transition::rotating(&dq, w_mean, tq);
        self.p.propagate(&self.phi_last, &self.process, tq);
        PropagateStatus::Propagated
    }

    /// The rotation vector of the step that ends with the bias-corrected increment `a`: the causal
    /// strapdown window of the last increments at the current b̂ (completed with the oldest one at
    /// the start: a constant rate, exact for one).
    fn strapdown_rotation(&self, a: Vec3) -> Vec3 {
        let alg = self.cfg.integration;
        let n = alg.window();
        let tq = self.cfg.tq_s;
        let mut w = [[0.0; 3]; strapdown::MAX_WINDOW];
        let held = self.recent.len();
        for (k, slot) in w.iter_mut().enumerate().take(n) {
            let j = (k + held).saturating_sub(n);
            *slot = self.recent.get(j).map_or(a, |i| vec3::axpy(*i, tq, self.b));
        }
        alg.rotation_vector(&w)
    }

    /// The transition matrix Φ of the last [`Mekf::propagate`] (identity before the first).
    #[must_use]
    pub fn last_transition(&self) -> Mat6 {
        self.phi_last.to_mat6()
    }

    /// Update with an AS quaternion and its body-axes noise covariance `r_body` [rad²].
    /// The first valid sample of an uninitialised filter initialises the attitude.
    pub fn update(&mut self, q_meas: &Quat, r_body: &Mat3) -> UpdateStatus {
        let st = self.update_inner(q_meas, r_body);
        self.counters.count(st.outcome);
        st
    }

    /// |ω̂| [rad/s]: the rate estimate the gate and the rate-dependent noise use.
    #[must_use]
    pub fn rate_norm_rad_s(&self) -> f64 {
        vec3::norm(self.omega)
    }

    /// Outcome counts of every [`Mekf::update`] so far.
    #[must_use]
    pub fn counters(&self) -> &MekfCounters {
        &self.counters
    }

    fn update_inner(&mut self, q_meas: &Quat, r_given: &Mat3) -> UpdateStatus {
        let none = |outcome| UpdateStatus { accepted: false, nis: f64::NAN, residual_rad: [0.0; 3], outcome };
        if !Self::unit_ok(q_meas) {
            return none(UpdateOutcome::InvalidQuaternion);
        }
        if !r_given.iter().all(|r| r.iter().all(|x| x.is_finite())) {
            return none(UpdateOutcome::InvalidNoise);
        }
        let rate = self.rate_norm_rad_s();
        // σ(ω) = σ·(1 + k·|ω̂|[°/s]) (the simulator's head model): R scales by the square.
        let grow = 1.0 + self.cfg.star_rate_noise_gain_per_deg_s * rate / crate::math::RAD_PER_DEG;
        let r_scaled = mat3::scale(r_given, grow * grow);
        let r_body = &r_scaled;
        if !r_body.iter().all(|r| r.iter().all(|x| x.is_finite())) {
            return none(UpdateOutcome::InvalidNoise);
        }
        // Rate gate (the paper's SINS rule, module docs): no update above it; a first sample still
        // initialises the attitude, a pending restart waits for a sample below the gate.
        if self.initialized && rate > self.cfg.max_update_rate_rad_s {
            self.after_rate_gate = true;
            self.candidate = None;
            return none(UpdateOutcome::RateGated);
        }
        let restart = self.cfg.max_consecutive_rejections > 0 && self.rejections >= self.cfg.max_consecutive_rejections;
        if !self.initialized || restart {
            // The configured σ₀ is the prior; the AS sample is good to σ_st, far better. A restart
            // keeps b̂ but reopens its covariance.
            let q = q_meas.normalized().unwrap_or(Quat::IDENTITY);
            let (b, have_prev, a_prev) = (self.b, self.have_prev, self.a_prev);
            self.initialize(&q);
            if restart {
                self.b = b;
            }
            self.have_prev = have_prev;
            self.a_prev = a_prev;
            self.rejections = 0;
            self.p.reset_attitude(r_body);
            return none(if restart { UpdateOutcome::Restarted } else { UpdateOutcome::Initialized });
        }
        let z = error_vector(&self.q, q_meas);
        let Some((k, nis)) = self.p.gain_and_nis(z, r_body) else {
            return none(UpdateOutcome::InvalidNoise);
        };
        if nis > self.cfg.gate_chi2 {
            if self.after_rate_gate {
                if let Some(zc) = self.candidate {
                    if self.agrees(z, zc, r_body) {
                        self.reacquire(q_meas, r_body);
                        return UpdateStatus {
                            accepted: false,
                            nis,
                            residual_rad: z,
                            outcome: UpdateOutcome::Restarted,
                        };
                    }
                }
                self.candidate = Some(z);
            }
            self.rejections = self.rejections.saturating_add(1);
            return UpdateStatus { accepted: false, nis, residual_rad: z, outcome: UpdateOutcome::Gated };
        }
        self.after_rate_gate = false;
        self.candidate = None;
        // K = [P11; P21] S⁻¹ (6×3), Joseph form (module docs).
        let (dtheta, db) = k.apply(z);
        self.rejections = 0;
        self.p.update(&k, r_body);
        self.q = self.q.mul(&Quat::from_rotvec(dtheta)).normalized().unwrap_or(self.q);
        self.b = vec3::add(self.b, db);
        // ω̂ carries b̂: move it with the corrected bias.
        self.omega = vec3::add(self.omega, db);
        UpdateStatus { accepted: true, nis, residual_rad: z, outcome: UpdateOutcome::Accepted }
    }

    /// Two residuals of the same attitude error with independent noise R each: `(z − z_c)ᵀ(2R)⁻¹(z − z_c)`
    /// within the NIS gate (the propagation noise between two AS samples is ≪ R and neglected).
    fn agrees(&self, z: Vec3, zc: Vec3, r_body: &Mat3) -> bool {
        let d = vec3::sub(z, zc);
        mat3::inverse(&mat3::scale(r_body, 2.0))
            .map(|w| vec3::dot(d, mat3::mul_vec(&w, d)))
            .is_some_and(|x| x.is_finite() && x <= self.cfg.gate_chi2)
    }

    /// Attitude-only restart from `q_meas` (module docs, re-acquisition): P11 = R, P12 = 0, b̂ and P22 kept.
    fn reacquire(&mut self, q_meas: &Quat, r_body: &Mat3) {
        self.q = q_meas.normalized().unwrap_or(self.q);
        self.p.reset_attitude(r_body);
        self.rejections = 0;
        self.after_rate_gate = false;
        self.candidate = None;
    }

    /// Update with the isotropic noise `σ_st² I` of the configuration (combined AS quaternion).
    pub fn update_default(&mut self, q_meas: &Quat) -> UpdateStatus {
        let r = self.r_default;
        self.update(q_meas, &r)
    }

    /// Λ̂, b̂, P and ω̂ now.
    #[must_use]
    pub fn state(&self) -> MekfState {
        MekfState { q_bi: self.q, bias_rad_s: self.b, p: self.p.to_mat6(), omega_b_rad_s: self.omega }
    }

    /// Per-axis attitude 1σ [rad]: square roots of the diagonal of P11.
    #[must_use]
    pub fn attitude_sigma_rad(&self) -> Vec3 {
        self.p.attitude_sigma_axes_rad()
    }
}
