//! Luenberger bias observer at To (paper §7) with a Kalman-like gain schedule.
//!
//! At each correction instant t_k the error vector δ = 2 vect(Λ̃^g ∘ Λ^a_m) (DESIGN.md §2,
//! [`crate::math::error_vector`]: the rotation carrying the SINS attitude onto the AS measurement) updates
//! `Λ̂ ← Λ̂ ∘ exp(g1·δ)` and `b̂ ← b̂ + g2·δ` (paper §7, b̂_{k+1} = b̂_k + g2 δ_{k+1}). Sign: ω ≈ ω^g + b̂,
//! so a too small b̂ makes the estimate lag the truth, δ grows along the missing rate and
//! `b̂ += g2 δ` (g2 > 0) removes the bias error.
//!
//! Gains. A constant (g1, g2) pair — the paper's stationary observer — cannot restore the bias fast
//! and follow it precisely (DESIGN.md §7). [`GainSchedule::Kalman`] takes the gains from a Kalman
//! covariance recursion — the coupled 6-state one (the SINS default, [`CovarianceModel::Coupled`]), or the
//! per-axis 2-state (attitude error θ, bias error β) one
//! (Farrenkopf 1978, J. Guid. Control 1(4); Markley & Crassidis, *Fundamentals of Spacecraft Attitude
//! Determination and Control*, §6.4):
//! θ_{k+1} = θ_k + To β_k + w_θ, β_{k+1} = β_k + w_β, measurement δ = θ + v, with
//! `Q = [[σ_v²To + σ_u²To³/3, σ_u²To²/2], [σ_u²To²/2, σ_u²To]]`, `R = σ_st²` (σ_v ARW [rad/√s],
//! σ_u RRW [rad/s/√s], σ_st AS noise per axis [rad]). Starting from a wide prior, the gains are
//! large at the start and shrink (the time constant grows) as information accumulates; during an
//! outage P grows and the gains grow again; they converge to the discrete steady-state Kalman gains.
//! The covariance is updated in Joseph form, so with constant gains it is the true error covariance
//! of that suboptimal observer (used by the outlier gate either way).
//!
//! The observer is a **gain policy over the shared error-state filter**
//! ([`crate::correct::error_state`], the MEKF's): the same covariance propagation, Joseph update and
//! gates; only the gain and the transition differ — Kalman with the body-rate transition (coupled),
//! Kalman without it (per axis: Φ11 = I, Φ12 = To·I, so the three axes stay independent and equal),
//! or the paper's stationary gains (g1 I, g2 I).

use crate::correct::error_state::{ErrorState, Gain, ProcessNoise, Transition};
use crate::math::{mat3, vec3, Mat3, Quat, Vec3};

/// The covariance model the gains come from.
///
/// `PerAxis`: the per-axis 2-state recursion above (θ̇ = β): the error-state covariance propagated
/// without the body rotation.
/// `Coupled`: the 6-state (3 attitude, 3 bias, body axes) covariance with the body-rate transition of
/// δθ̇ = −ω×δθ + δb over each To, Φ = [[C(ΔΛ)ᵀ, Φ12(ω̄, To)], [0, I]] (Markley & Crassidis §6.2.4,
/// eq. 6.83; the MEKF's, [`crate::correct::error_state::phi12`]), and the 6×3 gain K = P Hᵀ(P11 + R)⁻¹.
/// On a route both agree (ω ≈ 0.05 °/s); across a maneuver the attitude error rotates with the body,
/// so only the coupled model carries the bias information of the drift over the gap to the first
/// sample after it (a Kalman update instead of an attitude reset, see [`crate::sins`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CovarianceModel {
    /// Per-axis 2-state (attitude, bias) recursion, rotation ignored.
    PerAxis,
    /// Full 6×6 covariance with the body-rate transition.
    Coupled,
}

/// Sensor noise the observer is tuned with (SI).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseModel {
    /// Gyro angle random walk σ_v [rad/√s] (per-increment σ = ARW·√Tq).
    pub arw_rad_rt_s: f64,
    /// Gyro rate random walk σ_u [rad/s/√s] (bias drift).
    pub rrw_rad_s_rt_s: f64,
    /// AS noise, 1σ per axis [rad].
    pub star_noise_rad: f64,
}

impl NoiseModel {
    /// The reference scenario (DESIGN.md §7): 0.013″ per 1/32 s increment, RRW 1e-4 ″/s/√s, AS 0.33″.
    pub const PAPER: NoiseModel = NoiseModel {
        arw_rad_rt_s: 0.013 * 5.656_854_249_492_381 * crate::math::RAD_PER_ARCSEC,
        rrw_rad_s_rt_s: 1e-4 * crate::math::RAD_PER_ARCSEC,
        star_noise_rad: 0.33 * crate::math::RAD_PER_ARCSEC,
    };

    /// The steady-state attitude accuracy bound √(σ_v σ_st √To) per axis [rad] (DESIGN.md §7).
    #[must_use]
    pub fn attitude_bound_rad(&self, to_s: f64) -> f64 {
        libm::sqrt(self.arw_rad_rt_s * self.star_noise_rad * libm::sqrt(to_s))
    }
}

/// How the observer gains are chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GainSchedule {
    /// Gains of the Kalman recursion of the observer's [`CovarianceModel`] (time-varying; the SINS
    /// default is the coupled 6-state covariance, the per-axis 2-state one on request).
    Kalman,
    /// The paper's stationary observer: attitude gain g1 (dimensionless) and bias gain g2 [1/s]
    /// (`sins-paper` places a double pole, [`double_pole_gains`]).
    Constant {
        /// Attitude gain g1 (0 < g1 ≤ 1).
        g1: f64,
        /// Bias gain g2 [1/s] (b̂ += g2·δ).
        g2_per_s: f64,
    },
}

/// The 2×2 covariance of (attitude error [rad], bias error [rad/s]) per axis.
pub type Cov2 = [[f64; 2]; 2];

/// The discrete steady-state Kalman gains (g1, g2 [1/s]) and a-priori covariance of the per-axis
/// model, by iterating its Riccati recursion (the observer's own propagation and update) from the AS
/// variance until the gains change by less than `rel_tol` (or `max_iter`). Configuration-time and
/// test helper, not for the per-sample path.
#[must_use]
pub fn steady_state(noise: &NoiseModel, to_s: f64, max_iter: usize, rel_tol: f64) -> ((f64, f64), Cov2) {
    let r = noise.star_noise_rad * noise.star_noise_rad;
    let mut obs = Luenberger::new(*noise, GainSchedule::Kalman, to_s, 0.0, libm::sqrt(r), 1e-4, [0.0; 3])
        .with_model(CovarianceModel::PerAxis);
    let mut g = (0.0, 0.0);
    for _ in 0..max_iter {
        obs.predict();
        let gn = obs.gains();
        let converged = (gn.0 - g.0).abs() <= rel_tol * gn.0.abs() && (gn.1 - g.1).abs() <= rel_tol * gn.1.abs();
        g = gn;
        let _ = obs.correct([0.0; 3]);
        if converged {
            break;
        }
    }
    obs.predict();
    (g, obs.covariance())
}

/// The paper's stationary observer (§7) by pole placement — what makes it a Luenberger observer; the
/// paper gives no gains. Per axis, with the correction at t_k (`θ ← θ − g1 δ`, `β ← β − g2 δ`) and
/// the attitude error then integrating the bias error over To (`θ_{k+1} = θ⁺ + To β⁺`), the error
/// dynamics have the characteristic polynomial z² − (2 − g1 − To g2) z + (1 − g1). A double pole at
/// z = p = e^{−To/τ} (critically damped, time constant τ) gives
/// `g1 = 1 − p²`, `g2 = (1 − p)²/To` [1/s]. Returns (g1, g2); None unless τ > 0 and To > 0, finite.
#[must_use]
pub fn double_pole_gains(tau_s: f64, to_s: f64) -> Option<(f64, f64)> {
    if !(tau_s.is_finite() && tau_s > 0.0 && to_s.is_finite() && to_s > 0.0) {
        return None;
    }
    let p = libm::exp(-to_s / tau_s);
    Some((1.0 - p * p, (1.0 - p) * (1.0 - p) / to_s))
}

/// The outcome of one correction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Correction {
    /// Applied: the attitude rotation vector K1·δ (to apply on the right) and the new bias.
    Applied {
        /// K1·δ [rad], body axes.
        dphi_rad: Vec3,
        /// b̂ after the update [rad/s].
        bias_rad_s: Vec3,
    },
    /// δ was larger than the gate (k σ of the predicted innovation on some axis): not used.
    Rejected,
}

/// The observer: bias estimate, error-state covariance and gain policy.
#[derive(Clone, Copy, Debug)]
pub struct Luenberger {
    noise: NoiseModel,
    process: ProcessNoise,
    schedule: GainSchedule,
    model: CovarianceModel,
    to_s: f64,
    gate_sigma: f64,
    /// χ²(3) gate on the NIS of every correction (≤ 0: none).
    gate_chi2: f64,
    /// AS noise covariance σ_st² I.
    r: Mat3,
    p: ErrorState,
    bias_rad_s: Vec3,
}

impl Luenberger {
    /// A new observer with prior 1σ on the attitude [rad] and bias [rad/s] and outlier gate `gate_sigma`
    /// (δ larger than `gate_sigma`·√(P_θθ + σ_st²) on any axis is rejected; ≤ 0 or non-finite disables).
    #[must_use]
    pub fn new(
        noise: NoiseModel,
        schedule: GainSchedule,
        to_s: f64,
        gate_sigma: f64,
        attitude_sigma_rad: f64,
        bias_sigma_rad_s: f64,
        bias0_rad_s: Vec3,
    ) -> Self {
        let s2 = noise.star_noise_rad * noise.star_noise_rad;
        Self {
            noise,
            process: ProcessNoise { arw_rad_rt_s: noise.arw_rad_rt_s, rrw_rad_s_rt_s: noise.rrw_rad_s_rt_s },
            schedule,
            model: CovarianceModel::PerAxis,
            to_s,
            gate_sigma,
            gate_chi2: 0.0,
            r: mat3::scale(&mat3::IDENTITY, s2),
            p: ErrorState::new(attitude_sigma_rad * attitude_sigma_rad, bias_sigma_rad_s * bias_sigma_rad_s),
            bias_rad_s: bias0_rad_s,
        }
    }

    /// The same observer with covariance model `model`. `Coupled` applies to the Kalman schedule
    /// (its gains are those of the 6×6 covariance); constant gains keep the per-axis model, whose
    /// Joseph-form covariance is then their true error covariance.
    #[must_use]
    pub fn with_model(mut self, model: CovarianceModel) -> Self {
        self.model = if self.schedule == GainSchedule::Kalman { model } else { CovarianceModel::PerAxis };
        self
    }

    /// The same observer with a χ²(3) gate on the normalised innovation squared of every correction
    /// besides the per-axis σ gate (≤ 0 or non-finite: none). The MEKF's gate: with the 99.9 %
    /// quantile a consistent sample is rejected with probability 0.1 %, and a sample whose three
    /// components are each just under the σ gate (NIS ≈ 3·gate²) is not taken.
    #[must_use]
    pub fn with_chi2_gate(mut self, chi2: f64) -> Self {
        self.gate_chi2 = if chi2.is_finite() && chi2 > 0.0 { chi2 } else { 0.0 };
        self
    }

    /// The covariance model.
    #[must_use]
    pub fn model(&self) -> CovarianceModel {
        self.model
    }

    /// The sensor noise it is tuned with.
    #[must_use]
    pub fn noise(&self) -> &NoiseModel {
        &self.noise
    }

    /// The normalised innovation squared zᵀ(P11 + R)⁻¹z of an error vector, or +∞ when it cannot be
    /// formed.
    #[must_use]
    pub fn nis(&self, z: Vec3) -> f64 {
        self.nis_with(z, &self.r)
    }

    /// As [`Luenberger::nis`] with the AS noise covariance `r` of this sample [rad², body axes].
    #[must_use]
    pub fn nis_with(&self, z: Vec3, r: &Mat3) -> f64 {
        self.p.nis(z, r).unwrap_or(f64::INFINITY)
    }

    /// The AS noise covariance the observer is tuned with, σ_st² I [rad²].
    #[must_use]
    pub fn star_noise(&self) -> Mat3 {
        self.r
    }

    /// The 3×3 blocks (P11 attitude, P12 attitude–bias, P22 bias) of the covariance.
    #[must_use]
    pub fn covariance_blocks(&self) -> (Mat3, Mat3, Mat3) {
        self.p.blocks()
    }

    /// The error-state covariance.
    #[must_use]
    pub fn error_state(&self) -> &ErrorState {
        &self.p
    }

    /// The bias estimate b̂ [rad/s].
    #[must_use]
    pub fn bias_rad_s(&self) -> Vec3 {
        self.bias_rad_s
    }

    /// Overrides the bias estimate (the forecast during maneuvers).
    pub fn set_bias(&mut self, b: Vec3) {
        self.bias_rad_s = b;
    }

    /// The covariance of (attitude error, bias error) of the first axis (all three are equal in the
    /// per-axis model).
    #[must_use]
    pub fn covariance(&self) -> Cov2 {
        let (p11, p12, p22) = self.p.blocks();
        [[p11[0][0], p12[0][0]], [p12[0][0], p22[0][0]]]
    }

    /// 1σ attitude uncertainty per axis [rad] (RMS over the axes).
    #[must_use]
    pub fn attitude_sigma_rad(&self) -> f64 {
        self.p.attitude_sigma_rad()
    }

    /// 1σ bias uncertainty per axis [rad/s] (RMS over the axes).
    #[must_use]
    pub fn bias_sigma_rad_s(&self) -> f64 {
        self.p.bias_sigma_rad_s()
    }

    /// The gain the next correction would use (None: the innovation covariance is singular).
    #[must_use]
    pub fn gain(&self) -> Option<Gain> {
        self.gain_with(&self.r)
    }

    /// The gain for a sample with AS noise covariance `r`.
    #[must_use]
    pub fn gain_with(&self, r: &Mat3) -> Option<Gain> {
        match self.schedule {
            GainSchedule::Kalman => self.p.kalman_gain(r),
            GainSchedule::Constant { g1, g2_per_s } => Some(Gain::stationary(g1, g2_per_s)),
        }
    }

    /// The gains (g1, g2 [1/s]) of the first axis the next correction would use.
    #[must_use]
    pub fn gains(&self) -> (f64, f64) {
        self.gain().map_or((0.0, 0.0), |k| (k.k1[0][0], k.k2[0][0]))
    }

    /// Time update over one To (call once per interval, before the correction at its end).
    pub fn predict(&mut self) {
        self.predict_rotating(&Quat::IDENTITY);
    }

    /// Time update over one To during which the body turned by `dq` (the interval's rotation, body
    /// axes at its start).
    pub fn predict_rotating(&mut self, dq: &Quat) {
        self.predict_over(dq, self.to_s);
    }

    /// Time update over `dt_s` during which the body turned by `dq` (body axes at the start). The
    /// per-axis model ignores `dq`; the coupled one propagates with
    /// Φ = [[C(ΔΛ)ᵀ, Φ12(ω̄, dt)], [0, I]], ω̄ = rotvec(ΔΛ)/dt.
    pub fn predict_over(&mut self, dq: &Quat, dt_s: f64) {
        let t = dt_s;
        match self.model {
            CovarianceModel::PerAxis => self.p.propagate_static(&self.process, t),
            CovarianceModel::Coupled => {
                let phi = Transition::rotating(dq, vec3::scale(dq.to_rotvec(), 1.0 / t), t);
                self.p.propagate(&phi, &self.process, t);
            }
        }
    }

    /// The attitude was reset to an AS sample: its error is now the AS noise, uncorrelated with the bias.
    pub fn reset_attitude(&mut self) {
        let r = self.r;
        self.reset_attitude_with(&r);
    }

    /// As [`Luenberger::reset_attitude`] to a sample of noise covariance `r`.
    pub fn reset_attitude_with(&mut self, r: &Mat3) {
        self.p.reset_attitude(r);
    }

    /// True when every component of δ is within the gate (`gate_sigma`·√(P_θθ + σ_st²)).
    #[must_use]
    pub fn passes_gate(&self, delta_rad: Vec3) -> bool {
        self.passes_gate_with(delta_rad, &self.r)
    }

    /// As [`Luenberger::passes_gate`] for a sample of noise covariance `r`.
    #[must_use]
    pub fn passes_gate_with(&self, delta_rad: Vec3, r: &Mat3) -> bool {
        self.p.within_sigma(delta_rad, r, self.gate_sigma)
            && (self.gate_chi2 <= 0.0 || self.nis_with(delta_rad, r) <= self.gate_chi2)
    }

    /// The correction with error vector δ [rad] (paper §7: Λ̂ ← Λ̂ ∘ exp(K1δ), b̂ ← b̂ + K2δ), or a
    /// rejection by the outlier gate.
    pub fn correct(&mut self, delta_rad: Vec3) -> Correction {
        let r = self.r;
        self.correct_with(delta_rad, &r)
    }

    /// As [`Luenberger::correct`] for a sample of noise covariance `r` [rad², body axes].
    pub fn correct_with(&mut self, delta_rad: Vec3, r: &Mat3) -> Correction {
        if !self.passes_gate_with(delta_rad, r) {
            return Correction::Rejected;
        }
        let Some(k) = self.gain_with(r) else { return Correction::Rejected };
        self.p.update(&k, r);
        let (dphi_rad, db) = k.apply(delta_rad);
        self.bias_rad_s = vec3::add(self.bias_rad_s, db);
        Correction::Applied { dphi_rad, bias_rad_s: self.bias_rad_s }
    }
}
