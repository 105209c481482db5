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
//! candidate; when the next NIS-rejected sample agrees with it, the attitude restarts from that sample
//! *keeping b̂ and its covariance* (P11 = R, P12 = 0, P22 kept), like the SINS's attitude reset after a
//! gap. Reported as [`UpdateOutcome::Restarted`] (a discontinuity the smoother does not cross). The
//! generic restart after `max_consecutive_rejections` reopens the bias covariance instead, which on
//! `agile` costs ≈ 10 % bias RMS. A gross disagreement (a rejected sample beyond [`GROSS_FACTOR`]
//! × the gate in σ of its own noise R: a wrong initial attitude, a misidentified sample, a drift
//! grown from a wrong bias) arms the re-acquisition at any time, as in the SINS: the first such sample
//! is a candidate, and until the next sample settles it (agreeing with the estimate, or with the
//! candidate) the estimates carry quality 0, since either the sample or the estimate is wrong by far
//! more than the noise. Agreeing, it restarts the filter like the generic restart (b̂ kept, its
//! covariance reopened: a drift from a wrong bias is as gross as a jump) and reports the steps since
//! the AS last confirmed the attitude ([`Mekf::superseded_steps`]): their estimates were on the
//! attitude it contradicts, and the whole-pass runner flags them.
//!
//! **Agreement in the inertial frame.** Two samples agree when their errors in the **inertial** frame,
//! ε = rotvec(Λ_m ∘ Λ̂~), differ by less than the gate: `d_Bᵀ (2R)⁻¹ d_B ≤ gate_chi2` with
//! `d_B = Λ̂~ ∘ (ε − ε_c) ∘ Λ̂` (two independent samples of one attitude error; the propagation noise
//! between them, ≪ R, neglected). A wrong attitude carried by correct increments is a constant
//! inertial rotation (Λ̂ = P ∘ Λ), while its body-axes residual turns with the body: a 10° error turns
//! by 10° × 0.06° = 40″ between two samples 0.125 s apart at 0.5 °/s, far beyond the ≈ 3″ of the gate,
//! so a body-axes test never re-acquires a large error (the SINS's rule, `sins::correct`). An isolated
//! outlier does not agree with its neighbour.
//!
//! **Increment screen.** Every increment passes the SINS's screen ([`crate::screen`]) before use:
//! a spike (an increment no body motion explains, ×1000) is replaced by the line through its predecessors
//! and counted ([`MekfCounters::gyro_spikes`]); a saturation (a flat top, or the configured rate
//! limit) is counted and the increments no longer carry the attitude: every AS sample from then on is
//! only a candidate of a re-acquisition ([`UpdateOutcome::Reacquiring`]: no Kalman update, so no bias
//! is learnt from the error), until two agreeing samples (inertial frame, above) restart the attitude
//! keeping b̂. Until then [`Mekf::quality`] is false: the estimates cannot be vouched for. A non-finite
//! or unphysical increment is replaced by the previous one (rate hold) and counted.
//!
//! **Gaps.** Lost increments ([`Mekf::bridge_gap`], called by the whole-pass runner when two gyro
//! time tags are more than 1.5 Tq apart) are bridged by holding the last increment; the attitude over
//! the gap is then not known, so it is re-acquired like after a saturation (rows flagged until two
//! agreeing AS samples restart it, the bias kept).
//!
//! **Rate-dependent noise.** With `star_rate_noise_gain_per_deg_s` = k > 0 the AS noise is modelled as
//! σ(ω) = σ·(1 + k·|ω̂|[°/s]) (the simulator's head model, docs/scenario.md), i.e. every R is scaled by
//! (1 + k·|ω̂|/(1 °/s))² before use; k = 0 (default) leaves R as given. With a time-tag error of 1σ
//! `star_time_sigma_s` = σ_t the measured attitude is that of t + δt, off by ω·δt about ω: every R gets
//! `σ_t² ω̂ ω̂ᵀ` added (0 = none).
//!
//! **Per-head noise.** A head with mounting quaternion `Λ_h` (head frame relative to B) and noise
//! σ = (σ_x, σ_y, σ_z) about its own axes (z = boresight, larger) has `R_body = C_h diag(σ²) C_hᵀ`,
//! [`head_noise_body`]. The combined AS stream uses the isotropic `σ_st² I` of the configuration.

use crate::calibration::IncrementCorrector;
use crate::correct::error_state::{ErrorState, ProcessNoise, Transition};
use crate::integrate::strapdown::{self, Algorithm};
use crate::math::{error_vector, mat3, vec3, Mat3, Mat6, Quat, Vec3};
use crate::ring::Ring;
use crate::screen::Screen;

mod config;

pub use config::{
    MekfConfig, MekfConfigError, MekfCounters, MekfState, PropagateStatus, UpdateOutcome, UpdateStatus, CHI2_3DOF_99,
    CHI2_3DOF_999, MAX_INCREMENT_RAD, UNIT_NORM_TOL,
};

/// A rejected sample is a gross disagreement beyond this multiple of the gate in σ of its own AS
/// noise (the SINS's `REACQUIRE_GROSS_FACTOR`): `zᵀR⁻¹z > 10² × gate_chi2`, ≈ 40σ at the default
/// gate (13″ at 0.33″).
pub const GROSS_FACTOR: f64 = 10.0;

/// Lost increments held at most in [`Mekf::bridge_gap`] (2 s at 32 Hz): beyond, the attitude is
/// held and the covariance grows statically — it is re-acquired from the AS either way.
pub const MAX_GAP_FILL: u64 = 64;

/// Increments of the causal strapdown window (`Algorithm::Causal.window()`).
const STRAPDOWN_WINDOW: usize = 6;
const _: () =
    assert!(STRAPDOWN_WINDOW >= Algorithm::Causal.window() && STRAPDOWN_WINDOW >= Algorithm::TwoSample.window());

/// The MEKF. Create with [`Mekf::new`]; feed [`Mekf::propagate`] every gyro increment and
/// [`Mekf::update`] (or [`Mekf::update_default`]) every AS quaternion, in time order.
#[derive(Clone, Debug)]
pub struct Mekf {
    cfg: MekfConfig,
    corrector: IncrementCorrector,
    screen: Screen,
    q: Quat,
    b: Vec3,
    p: ErrorState,
    process: ProcessNoise,
    initialized: bool,
    r_default: Mat3,
    /// Bias-corrected increment of the previous interval (coning term and rate extrapolation).
    a_prev: Vec3,
    have_prev: bool,
    /// The last screened gyro-axes increment (what a bad one is replaced by).
    last_raw: Vec3,
    /// The last calibrated increments (no bias), oldest first: the strapdown window.
    recent: Ring<Vec3, STRAPDOWN_WINDOW>,
    omega: Vec3,
    /// Transition of the last propagation (for the smoother).
    phi_last: Transition,
    rejections: u32,
    counters: MekfCounters,
    /// Since the last accepted sample a sample was rate-gated (re-acquisition armed).
    after_rate_gate: bool,
    /// A gyro saturation: the attitude must be re-acquired before the next update (module docs).
    reacquire_pending: bool,
    /// Inertial-frame error ε of the last candidate sample while armed (module docs).
    candidate: Option<Vec3>,
    /// Increments before the last one that the screen found saturated too (a flat top recognised late).
    saturated_before: u32,
    /// The last sample disagreed grossly and nothing has settled it yet (module docs).
    gross_pending: bool,
    /// Propagation steps since the AS last confirmed the attitude (an accepted update, an
    /// initialisation, a re-acquisition).
    unconfirmed_steps: u32,
    /// After a gross re-acquisition: the steps before it whose attitude it contradicts.
    superseded: u32,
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
        cfg.validate()?;
        let s2 = cfg.star_noise_rad * cfg.star_noise_rad;
        let screen = crate::screen::config_for(
            cfg.tq_s,
            cfg.arw_rad_rt_s,
            cfg.max_angular_accel_rad_s2,
            cfg.gyro_rate_limit_rad_s,
        );
        Ok(Self {
            cfg: *cfg,
            corrector: IncrementCorrector::new(&cfg.calibration),
            screen: Screen::new(screen),
            q: Quat::IDENTITY,
            b: cfg.initial_bias_rad_s,
            p: Self::initial_covariance(cfg),
            process: ProcessNoise { arw_rad_rt_s: cfg.arw_rad_rt_s, rrw_rad_s_rt_s: cfg.rrw_rad_s_rt_s },
            initialized: false,
            r_default: mat3::scale(&mat3::IDENTITY, s2),
            a_prev: [0.0; 3],
            have_prev: false,
            last_raw: [0.0; 3],
            recent: Ring::new(),
            omega: [0.0; 3],
            phi_last: Transition { a: mat3::IDENTITY, b: [[0.0; 3]; 3] },
            rejections: 0,
            counters: MekfCounters::default(),
            after_rate_gate: false,
            reacquire_pending: false,
            candidate: None,
            saturated_before: 0,
            gross_pending: false,
            unconfirmed_steps: 0,
            superseded: 0,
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

    /// False while the filter cannot vouch for its attitude: after a gyro saturation or a gap, until
    /// the attitude is re-acquired from the AS (module docs, increment screen), and while the last AS
    /// sample disagrees grossly and nothing has settled it (module docs, re-acquisition).
    #[must_use]
    pub fn quality(&self) -> bool {
        !self.reacquire_pending && !self.gross_pending
    }

    /// False after a gyro saturation or gap until the attitude is re-acquired from the AS: the part
    /// of [`Mekf::quality`] hindsight cannot repair. (A gross disagreement pending is settled by the
    /// next samples: a re-acquisition then supersedes the estimates since the last confirmation,
    /// [`Mekf::superseded_steps`]; else the estimates stood.)
    #[must_use]
    pub fn attitude_held(&self) -> bool {
        !self.reacquire_pending
    }

    /// After the last [`Mekf::update`]: when it re-acquired the attitude from a gross disagreement,
    /// the number of propagation steps before it since the AS last confirmed the attitude — their
    /// estimates were on the attitude it contradicts (a wrong initial attitude); else 0.
    #[must_use]
    pub fn superseded_steps(&self) -> u32 {
        self.superseded
    }

    /// Propagation steps since the AS last confirmed the attitude: a later gross re-acquisition
    /// would supersede at most these ([`Mekf::superseded_steps`]).
    #[must_use]
    pub fn unconfirmed_steps(&self) -> u32 {
        self.unconfirmed_steps
    }

    /// After the last [`Mekf::propagate`]: how many increments before it were saturated too, as the
    /// screen recognises a flat top only once its run is long enough ([`crate::screen`]). The
    /// estimates of those steps could not be vouched for either; a caller that keeps them flags them.
    #[must_use]
    pub fn saturated_before(&self) -> u32 {
        self.saturated_before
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
        self.reacquire_pending = false;
        self.gross_pending = false;
        self.unconfirmed_steps = 0;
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

    /// The increment to use for `dtheta_g_rad`: screened (spikes replaced, saturation noted), or the
    /// previous one when it is not finite or not physical. Counts what it found.
    fn screened(&mut self, dtheta_g_rad: Vec3) -> (Vec3, bool) {
        self.saturated_before = 0;
        if !(vec3::is_finite(dtheta_g_rad) && vec3::norm(dtheta_g_rad) <= MAX_INCREMENT_RAD) {
            self.counters.bad_increments = self.counters.bad_increments.saturating_add(1);
            return (self.last_raw, false);
        }
        let s = self.screen.check(dtheta_g_rad);
        self.saturated_before = s.saturated_before;
        if s.spike {
            self.counters.gyro_spikes = self.counters.gyro_spikes.saturating_add(1);
        }
        if s.saturated {
            self.counters.gyro_saturated = self.counters.gyro_saturated.saturating_add(1);
            // The increments no longer carry the attitude: re-acquire it from the AS, learn no bias.
            self.reacquire_pending = true;
            self.candidate = None;
        }
        self.last_raw = s.increment;
        (s.increment, true)
    }

    /// Propagates over one gyro period with the gyro-axes increment `dtheta_g_rad` [rad] (the IB
    /// output of eq. (1) over (t − Tq, t]).
    pub fn propagate(&mut self, dtheta_g_rad: Vec3) -> PropagateStatus {
        let (raw, valid) = self.screened(dtheta_g_rad);
        let status = self.advance(raw);
        if valid {
            status
        } else {
            PropagateStatus::InvalidIncrement
        }
    }

    /// Bridges `missing` lost increments (a gap in the gyro stream, module docs): the last increment
    /// is held for up to [`MAX_GAP_FILL`] of them (the covariance grows statically over the rest),
    /// and since the increments over the gap are unknown, the attitude waits for its re-acquisition
    /// from the AS ([`Mekf::quality`] false until then; no bias is learnt from the gap).
    pub fn bridge_gap(&mut self, missing: u64) {
        if missing == 0 {
            return;
        }
        let fill = missing.min(MAX_GAP_FILL);
        for _ in 0..fill {
            let _ = self.advance(self.last_raw);
        }
        let rest = (missing - fill) as f64 * self.cfg.tq_s;
        if rest > 0.0 && self.initialized {
            self.p.propagate_static(&self.process, rest);
        }
        self.screen.restart();
        self.counters.gyro_filled = self.counters.gyro_filled.saturating_add(missing);
        self.counters.gaps = self.counters.gaps.saturating_add(1);
        if self.initialized {
            self.reacquire_pending = true;
            self.candidate = None;
        }
    }

    /// One step with the screened gyro-axes increment `raw`.
    fn advance(&mut self, raw: Vec3) -> PropagateStatus {
        let tq = self.cfg.tq_s;
        // Calibrated body-axes increment plus the bias: a = S^Δᵀ i/(1 − m) + b̂ Tq.
        let i = self.corrector.apply(raw);
        self.recent.slide(i);
        let a = vec3::axpy(i, tq, self.b);
        if !self.initialized {
            // No attitude yet, but the rate is known (a sample off the gyro clock can be carried).
            self.omega = vec3::scale(a, 1.0 / tq);
            self.a_prev = a;
            self.have_prev = true;
            return PropagateStatus::NotInitialized;
        }
        self.unconfirmed_steps = self.unconfirmed_steps.saturating_add(1);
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

    /// R of a sample at the filter's rate ω̂: `(1 + k|ω̂|)² R + σ_t² ω̂ ω̂ᵀ` (module docs).
    fn noise_at_rate(&self, r_given: &Mat3) -> Mat3 {
        let rate = self.rate_norm_rad_s();
        // σ(ω) = σ·(1 + k·|ω̂|[°/s]) (the simulator's head model): R scales by the square.
        let grow = 1.0 + self.cfg.star_rate_noise_gain_per_deg_s * rate / crate::math::RAD_PER_DEG;
        let tag = vec3::scale(self.omega, self.cfg.star_time_sigma_s);
        mat3::add(&mat3::scale(r_given, grow * grow), &mat3::outer(tag, tag))
    }

    fn update_inner(&mut self, q_meas: &Quat, r_given: &Mat3) -> UpdateStatus {
        self.superseded = 0;
        let none = |outcome| UpdateStatus { accepted: false, nis: f64::NAN, residual_rad: [0.0; 3], outcome };
        if !Self::unit_ok(q_meas) {
            return none(UpdateOutcome::InvalidQuaternion);
        }
        if !r_given.iter().all(|r| r.iter().all(|x| x.is_finite())) {
            return none(UpdateOutcome::InvalidNoise);
        }
        let r_scaled = self.noise_at_rate(r_given);
        let r_body = &r_scaled;
        if !r_body.iter().all(|r| r.iter().all(|x| x.is_finite())) {
            return none(UpdateOutcome::InvalidNoise);
        }
        // Rate gate (the paper's SINS rule, module docs): no update above it; a first sample still
        // initialises the attitude, a pending restart waits for a sample below the gate.
        if self.initialized && self.rate_norm_rad_s() > self.cfg.max_update_rate_rad_s {
            self.after_rate_gate = true;
            self.candidate = None;
            return none(UpdateOutcome::RateGated);
        }
        let restart = self.cfg.max_consecutive_rejections > 0 && self.rejections >= self.cfg.max_consecutive_rejections;
        if !self.initialized || restart {
            self.restart_from(q_meas, r_body, restart);
            return none(if restart { UpdateOutcome::Restarted } else { UpdateOutcome::Initialized });
        }
        let z = error_vector(&self.q, q_meas);
        if self.reacquire_pending {
            // After a saturation: no update until two samples agree on the attitude (module docs).
            let outcome = if self.candidate_agrees(q_meas, r_body) {
                self.reacquire(q_meas, r_body);
                UpdateOutcome::Restarted
            } else {
                UpdateOutcome::Reacquiring
            };
            return UpdateStatus { accepted: false, nis: f64::NAN, residual_rad: z, outcome };
        }
        let Some((k, nis)) = self.p.gain_and_nis(z, r_body) else {
            return none(UpdateOutcome::InvalidNoise);
        };
        if nis > self.cfg.gate_chi2 {
            // Gross against the sample's own noise, not the state's covariance: a given initial
            // attitude 5° off is 5σ of its 1° prior but 5e4σ of the AS.
            let gross = mat3::inverse(r_body)
                .map(|w| vec3::dot(z, mat3::mul_vec(&w, z)))
                .is_some_and(|x| x > GROSS_FACTOR * GROSS_FACTOR * self.cfg.gate_chi2);
            if (self.after_rate_gate || gross) && self.candidate_agrees(q_meas, r_body) {
                if gross {
                    // A gross error: the attitude and the bias learnt with it are both suspect (a
                    // drift that grew from a wrong bias looks the same): the generic restart.
                    self.superseded = self.unconfirmed_steps;
                    self.restart_from(q_meas, r_body, true);
                } else {
                    self.reacquire(q_meas, r_body);
                }
                return UpdateStatus { accepted: false, nis, residual_rad: z, outcome: UpdateOutcome::Restarted };
            }
            self.gross_pending = gross;
            self.rejections = self.rejections.saturating_add(1);
            return UpdateStatus { accepted: false, nis, residual_rad: z, outcome: UpdateOutcome::Gated };
        }
        self.after_rate_gate = false;
        self.gross_pending = false;
        self.unconfirmed_steps = 0;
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

    /// True when `q_meas` agrees with the candidate (module docs: inertial-frame errors,
    /// `d_Bᵀ(2R)⁻¹d_B` within the NIS gate); otherwise `q_meas` becomes the candidate.
    fn candidate_agrees(&mut self, q_meas: &Quat, r_body: &Mat3) -> bool {
        let eps = q_meas.mul(&self.q.conj()).canonical().to_rotvec();
        let agrees = self.candidate.is_some_and(|prev| {
            let d_b = self.q.rotate_inverse(vec3::sub(eps, prev));
            mat3::inverse(&mat3::scale(r_body, 2.0))
                .map(|w| vec3::dot(d_b, mat3::mul_vec(&w, d_b)))
                .is_some_and(|x| x.is_finite() && x <= self.cfg.gate_chi2)
        });
        self.candidate = Some(eps);
        agrees
    }

    /// (Re)starts the attitude from `q_meas` with the configured prior covariance, then P11 = R (the
    /// AS sample is good to σ_st, far better than the prior); `keep_bias`: b̂ kept (its covariance
    /// reopened), else the configured b̂₀.
    fn restart_from(&mut self, q_meas: &Quat, r_body: &Mat3, keep_bias: bool) {
        let q = q_meas.normalized().unwrap_or(Quat::IDENTITY);
        let (b, have_prev, a_prev) = (self.b, self.have_prev, self.a_prev);
        self.initialize(&q);
        if keep_bias {
            self.b = b;
        }
        self.have_prev = have_prev;
        self.a_prev = a_prev;
        self.rejections = 0;
        self.p.reset_attitude(r_body);
    }

    /// Attitude-only restart from `q_meas` (module docs, re-acquisition): P11 = R, P12 = 0, b̂ and P22 kept.
    fn reacquire(&mut self, q_meas: &Quat, r_body: &Mat3) {
        self.q = q_meas.normalized().unwrap_or(self.q);
        self.p.reset_attitude(r_body);
        self.rejections = 0;
        self.after_rate_gate = false;
        self.reacquire_pending = false;
        self.gross_pending = false;
        self.unconfirmed_steps = 0;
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
