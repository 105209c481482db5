//! Correction stage (paper §7): the AS samples correct the attitude and the bias through the
//! Luenberger observer ([`crate::correct::luenberger`]) — only while |ω̂| ≤ the rate threshold
//! (paper: 0.5 °/s) — and while there is no correction (fast maneuvers, outages) the bias follows
//! the drift forecast ([`crate::correct::forecast`]).
//!
//! **Where.** Every AS sample is used at the first gyro node at or after its time: the caller carries
//! the measured attitude from t_k to the node t_g with the integrated rotation over (t_k, t_g]
//! (Λ_m(t_g) = Λ_m(t_k) ∘ ΔΛ(t_k → t_g)), so AS samples may fall anywhere on the gyro clock, at any
//! rate, several per node (several heads). The covariance is propagated with the accumulated body
//! rotation at every node that has a sample and at least every `n` nodes (≈ To).
//!
//! Error vector δ = 2 vect(Λ̃^g ∘ Λ^a_m) ([`crate::math::error_vector`]; sign: `b̂ += g2·δ` drives the
//! bias error to zero). Decisions for one valid AS sample:
//! - no attitude yet: the attitude is taken from the sample (a reset);
//! - after a gap longer than `gap_reset_s`: with the coupled covariance, a Kalman update of the
//!   propagated covariance when the sample passes its χ² gate (`gap_update_chi2`), else an attitude
//!   reset — but not to an outlier: the sample must pass the σ gate of the grown covariance, or
//!   agree with the previous post-gap sample (two AS errors and the gyro noise between them);
//! - otherwise the observer's correction, or the sample is an outlier (σ gate).
//!
//! **Re-acquisition.** A rejected sample (outlier, or a post-gap sample that failed the gate) becomes
//! the candidate; when the next rejected sample agrees with it, the attitude is re-taken from it (the
//! bias is kept). Agreement is tested on the error in the **inertial** frame, ε = rotvec(Λ_m ∘ Λ̂~):
//! a wrong attitude carried by correct increments is a constant inertial rotation (Λ̂ = P ∘ Λ), while
//! its body-axes error vector turns with the body (23° of error turn by 180″ between two samples
//! 0.25 s apart at 0.5 °/s, far beyond the agreement gate). An isolated outlier does not agree with
//! its neighbour. While the last sample disagrees grossly and nothing has settled it (the next
//! sample agrees with the estimate, or with it), the estimates carry quality 0: either the sample or
//! the estimate is wrong by far more than the AS noise, and the estimator cannot tell which yet (a
//! wrong initial attitude, a misidentified sample). A re-acquisition that settles a gross
//! disagreement reports the estimates since the AS last confirmed the attitude as superseded
//! ([`crate::sins::Sins::take_superseded`]): a caller that still holds them flags them.

use crate::correct::forecast::Forecast;
use crate::correct::luenberger::{Correction, CovarianceModel, Luenberger, NoiseModel};
use crate::math::{error_vector, mat3, vec3, Mat3, Quat, Vec3, RAD_PER_DEG};
use crate::ring::Ring;
use crate::sins::config::SinsConfig;
use crate::sins::output::{Counters, NisStats};

/// AS samples held until the integration reaches them.
pub const STAR_CAPACITY: usize = 32;
/// AS samples usable at one gyro node (several heads at the same instant).
pub const STARS_PER_NODE: usize = 8;
/// On a route, two agreeing rejected samples re-acquire the attitude only when their error exceeds this
/// multiple of the agreement gate (a gross error: 10 × 5σ·√2 ≈ 33″ at 0.46″), or after
/// [`REACQUIRE_AFTER_REJECTIONS`] consecutive rejections: a stretch of degraded AS samples (one head
/// tracking, 2–9″ about its boresight) must be rejected and coasted through, not re-acquired on.
pub const REACQUIRE_GROSS_FACTOR: f64 = 10.0;
/// Consecutive rejections (5 s at 4 Hz) after which agreeing samples re-acquire at any error size (the
/// MEKF's restart rule).
pub const REACQUIRE_AFTER_REJECTIONS: u32 = 20;

/// Two instants within this many float64 steps (ulp) of their magnitude are the same: a star tag and
/// a gyro node computed as t_start + g·Tq agree to a few ulp on any epoch.
pub const TIME_ULPS: f64 = 8.0;

/// A valid AS sample waiting for the integration: measured attitude at `t_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Star {
    /// Measurement time [s].
    pub t_s: f64,
    /// Measured body-to-inertial attitude (unit).
    pub q: Quat,
    /// Its noise covariance in body axes [rad²] (a head's anisotropic noise), or None: σ_st² I.
    pub r_body: Option<Mat3>,
}

/// An AS sample carried to its node: the measured attitude there and its noise covariance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measured {
    /// Measured attitude at the node.
    pub q: Quat,
    /// Body-axes noise covariance [rad²], or None: σ_st² I.
    pub r_body: Option<Mat3>,
}

/// The AS samples of one node, in time order.
#[derive(Clone, Copy, Debug)]
pub struct NodeStars {
    stars: [Option<Star>; STARS_PER_NODE],
    len: usize,
}

impl NodeStars {
    const EMPTY: NodeStars = NodeStars { stars: [None; STARS_PER_NODE], len: 0 };

    /// The samples.
    pub fn iter(&self) -> impl Iterator<Item = &Star> + '_ {
        self.stars.iter().take(self.len).flatten()
    }

    /// True when the node has no sample.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Why an AS sample was not queued.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StarRefusal {
    /// Not finite, or not unit within the tolerance.
    BadQuaternion,
    /// The estimator has already passed its time.
    Late,
    /// Its noise covariance is not finite or not positive.
    BadNoise,
}

/// What the correction stage sees at a node.
#[derive(Clone, Copy, Debug)]
pub struct NodeInput<'a> {
    /// Node time [s].
    pub t_s: f64,
    /// Rotation of the step that reached the node (identity for the first node of a stretch).
    pub dq: Quat,
    /// The first node of a stretch (no time update).
    pub first: bool,
    /// The AS samples carried to the node.
    pub measured: &'a [Option<Measured>],
}

/// The attitude the correction acts on: Λ̂ at the node and whether it is known yet.
#[derive(Clone, Copy, Debug)]
pub struct Attitude {
    /// Λ̂ at the node.
    pub q: Quat,
    /// False until the first AS sample (or a given initial attitude); after a restart.
    pub known: bool,
}

/// The correction stage.
#[derive(Clone, Debug)]
pub struct CorrectionStage {
    observer: Luenberger,
    forecast: Forecast,
    stars: Ring<Star, STAR_CAPACITY>,
    tq_s: f64,
    to_s: f64,
    noise: NoiseModel,
    rate_threshold_rad_s: f64,
    gap_reset_s: f64,
    gap_update_chi2: f64,
    gate_sigma: f64,
    quat_norm_tol: f64,
    star_rate_gain_per_deg_s: f64,
    star_time_sigma_s: f64,
    /// Time of the last node processed: samples at or before it are late.
    processed_t: f64,
    last_correction_t: f64,
    ever_corrected: bool,
    /// Inertial-frame error of the last rejected sample (module docs, re-acquisition).
    reset_candidate: Option<Vec3>,
    /// The last AS sample disagreed grossly (beyond [`REACQUIRE_GROSS_FACTOR`] × the agreement gate)
    /// and nothing has settled it yet: the estimate cannot be vouched for (module docs).
    gross_pending: bool,
    /// Time of the last node the AS confirmed the attitude at (a correction or a reset).
    confirmed_t: f64,
    /// A gross re-acquisition contradicted the estimates in (from, to) (module docs); taken by the caller.
    superseded: Option<(f64, f64)>,
    /// The attitude must be re-acquired (after a gyro saturation).
    force_reacquire: bool,
    /// Consecutive rejected samples.
    rejections: u32,
    off_grid: u64,
    /// Rotation, time and nodes since the last time update of the covariance.
    acc_dq: Quat,
    acc_dt_s: f64,
    acc_nodes: usize,
    /// Nodes between time updates without AS samples.
    cadence: usize,
    /// NIS of the judged and used AS samples (the run report's consistency check).
    nis: NisStats,
}

impl CorrectionStage {
    /// The stage of a validated configuration; `cadence` nodes between time updates without AS.
    #[must_use]
    pub fn new(cfg: &SinsConfig, cadence: usize) -> Self {
        let observer = Luenberger::new(
            cfg.noise,
            cfg.gains,
            cfg.to_s,
            cfg.gate_sigma,
            cfg.initial_attitude_sigma_rad,
            cfg.initial_bias_sigma_rad_s,
            cfg.initial_bias_rad_s,
        )
        .with_model(cfg.covariance)
        .with_chi2_gate(cfg.gate_chi2);
        Self {
            observer,
            forecast: Forecast::new(cfg.forecast_window_s, cfg.forecast_z),
            stars: Ring::new(),
            tq_s: cfg.tq_s,
            to_s: cfg.to_s,
            noise: cfg.noise,
            rate_threshold_rad_s: cfg.rate_threshold_rad_s,
            gap_reset_s: cfg.gap_reset_s,
            gap_update_chi2: cfg.gap_update_chi2,
            gate_sigma: cfg.gate_sigma,
            quat_norm_tol: cfg.quat_norm_tol,
            star_rate_gain_per_deg_s: cfg.star_rate_noise_gain_per_deg_s,
            star_time_sigma_s: cfg.star_time_sigma_s,
            processed_t: f64::NEG_INFINITY,
            last_correction_t: f64::NEG_INFINITY,
            ever_corrected: false,
            reset_candidate: None,
            gross_pending: false,
            confirmed_t: f64::NEG_INFINITY,
            superseded: None,
            force_reacquire: false,
            rejections: 0,
            off_grid: 0,
            acc_dq: Quat::IDENTITY,
            acc_dt_s: 0.0,
            acc_nodes: 0,
            cadence: cadence.max(1),
            nis: NisStats::default(),
        }
    }

    /// The observer (gains, covariance, bias).
    #[must_use]
    pub fn observer(&self) -> &Luenberger {
        &self.observer
    }

    /// The bias estimate b̂ [rad/s].
    #[must_use]
    pub fn bias_rad_s(&self) -> Vec3 {
        self.observer.bias_rad_s()
    }

    /// NIS of the AS samples judged so far (module docs of [`NisStats`]).
    #[must_use]
    pub fn nis_stats(&self) -> NisStats {
        self.nis
    }

    /// AS samples lost: queue full (`.0`), and samples no node could use (before the first node of a
    /// stretch, or left behind by a restart, `.1`).
    #[must_use]
    pub fn stars_lost(&self) -> (u64, u64) {
        (self.stars.dropped(), self.off_grid)
    }

    /// Queues a valid AS sample measured at `t_s`.
    pub fn push_star(&mut self, t_s: f64, q_meas: Quat, r_body: Option<Mat3>) -> Result<(), StarRefusal> {
        let nq = q_meas.norm();
        if !(t_s.is_finite() && q_meas.is_finite() && (nq - 1.0).abs() <= self.quat_norm_tol) {
            return Err(StarRefusal::BadQuaternion);
        }
        let q = q_meas.normalized().ok_or(StarRefusal::BadQuaternion)?;
        if t_s <= self.processed_t {
            return Err(StarRefusal::Late);
        }
        let r_ok = r_body.is_none_or(|r| r.iter().flatten().all(|x| x.is_finite()) && mat3::trace(&r) > 0.0);
        if !r_ok {
            return Err(StarRefusal::BadNoise);
        }
        let _ = self.stars.push(Star { t_s, q, r_body });
        Ok(())
    }

    /// Takes the AS samples of the node at `t_node_s`: those after `t_prev_s` (the previous node;
    /// None for the first node of a stretch, which takes only samples at its own time) up to the
    /// node, in time order (None when no sample is due by the node). Older samples are counted as lost.
    pub fn stars_for_node(&mut self, t_prev_s: Option<f64>, t_node_s: f64) -> Option<NodeStars> {
        // Same instant: within 1e-6 Tq, or a few float64 steps of the time tag where those are
        // coarser (2.4e-7 s at Unix time 1.7e9 s; tags on any epoch, DESIGN.md §3).
        let eps = (1e-6 * self.tq_s).max(TIME_ULPS * f64::EPSILON * libm::fabs(t_node_s));
        let lower = t_prev_s.map_or(t_node_s - eps, |t| t + eps);
        self.processed_t = t_node_s + eps;
        if self.stars.front().is_none_or(|s| s.t_s > t_node_s + eps) {
            // Most nodes have no sample: no NodeStars (≈ 1 KB) is built or copied for them.
            return None;
        }
        let mut out = NodeStars::EMPTY;
        while let Some(s) = self.stars.front().copied() {
            if s.t_s > t_node_s + eps {
                break;
            }
            let _ = self.stars.pop();
            if s.t_s <= lower {
                self.off_grid += 1;
            } else if let Some(slot) = out.stars.get_mut(out.len) {
                *slot = Some(s);
                out.len += 1;
            } else {
                self.off_grid += 1;
            }
        }
        Some(out)
    }

    /// The AS noise covariance of a sample taken at body rate `omega` [rad/s]: its own `r_body` (a
    /// head's) or σ_st² I, times (1 + k|ω|)²
    /// (rate-dependent noise, k per °/s) plus σ_t² ω ωᵀ (time-tag error σ_t: the attitude moves by
    /// ω·δt while the tag is wrong by δt). Exactly the configured σ_st² I when both are zero.
    fn star_noise_at(&self, omega: Vec3, r_body: Option<Mat3>) -> Mat3 {
        let base = r_body.unwrap_or_else(|| self.observer.star_noise());
        if self.star_rate_gain_per_deg_s == 0.0 && self.star_time_sigma_s == 0.0 {
            return base;
        }
        let grow = 1.0 + self.star_rate_gain_per_deg_s * vec3::norm(omega) / RAD_PER_DEG;
        let tag = vec3::scale(omega, self.star_time_sigma_s);
        mat3::add(&mat3::scale(&base, grow * grow), &mat3::outer(tag, tag))
    }

    /// Two AS samples agree when their error vectors differ by less than the gate on
    /// √(2σ² + σ_v²To) (two AS errors of the mean variance σ² of `r`, plus the gyro noise between them).
    fn reset_agreement_rad(&self, r: &Mat3) -> f64 {
        let nz = &self.noise;
        let s2 = mat3::trace(r) / 3.0;
        let sd = libm::sqrt(2.0 * s2 + nz.arw_rad_rt_s * nz.arw_rad_rt_s * self.to_s);
        let k = if self.gate_sigma > 0.0 { self.gate_sigma } else { f64::INFINITY };
        k * sd
    }

    /// Processing at a node (`node`): time update, the AS samples carried to it, or the forecast.
    /// `omega_raw` gives the reconstructed rate there without the bias (asked only when needed).
    /// Returns true when the attitude was corrected or reset at the node.
    pub fn at_node(
        &mut self,
        node: &NodeInput<'_>,
        omega_raw: impl FnOnce() -> Vec3,
        att: &mut Attitude,
        counters: &mut Counters,
    ) -> bool {
        let NodeInput { t_s: t, dq, first, measured } = *node;
        if !first {
            self.acc_dq = self.acc_dq.mul(&dq);
            self.acc_dt_s += self.tq_s;
            self.acc_nodes += 1;
        }
        let has_star = measured.iter().any(Option::is_some);
        if !has_star && self.acc_nodes < self.cadence && !first {
            return false;
        }
        if self.acc_nodes > 0 {
            self.observer.predict_over(&self.acc_dq, self.acc_dt_s);
            self.acc_dq = Quat::IDENTITY;
            self.acc_dt_s = 0.0;
            self.acc_nodes = 0;
        }
        let mut corrected = false;
        if has_star {
            let omega = vec3::add(omega_raw(), self.observer.bias_rad_s());
            let rate = vec3::norm(omega);
            for m in measured.iter().flatten() {
                let r = self.star_noise_at(omega, m.r_body);
                let used = if !att.known {
                    att.q = m.q;
                    att.known = true;
                    self.observer.reset_attitude_with(&r);
                    self.force_reacquire = false;
                    self.gross_pending = false;
                    counters.resets += 1;
                    true
                } else if rate <= self.rate_threshold_rad_s {
                    self.correct_with(t, m.q, &r, att, counters)
                } else {
                    false
                };
                if used {
                    self.last_correction_t = t;
                    self.ever_corrected = true;
                    corrected = true;
                }
            }
        }
        if !corrected && self.ever_corrected {
            self.forecast.begin(self.observer.bias_sigma_rad_s());
            if let Some(b) = self.forecast.predict(t) {
                self.observer.set_bias(b);
            }
        }
        corrected
    }

    /// The AS sample `qm` at `t` on a route, attitude known (module docs).
    fn correct_with(&mut self, t: f64, qm: Quat, r: &Mat3, att: &mut Attitude, counters: &mut Counters) -> bool {
        let gap = self.force_reacquire || (t - self.last_correction_t > self.gap_reset_s && self.ever_corrected);
        let delta = error_vector(&att.q, &qm);
        // Before any update: the innovation covariance P11 + R of this sample.
        let nis = self.observer.nis_with(delta, r);
        // Coupled covariance: the first sample after a gap is a Kalman update of the propagated
        // covariance if it passes its gate (its P12 carries the drift's bias information).
        let kalman_after_gap = gap
            && !self.force_reacquire
            && self.observer.model() == CovarianceModel::Coupled
            && self.gap_update_chi2 > 0.0
            && nis <= self.gap_update_chi2;
        if kalman_after_gap && self.apply(t, delta, qm, r, att, counters) {
            self.nis.record(nis, true);
            self.reset_candidate = None;
            self.gross_pending = false;
            return true;
        }
        if gap {
            self.nis.record(nis, false);
            return self.reset_after_gap(t, delta, qm, r, att, counters);
        }
        let used = self.apply(t, delta, qm, r, att, counters);
        self.nis.record(nis, used);
        if used {
            self.reset_candidate = None;
            self.gross_pending = false;
            self.rejections = 0;
            return true;
        }
        self.reacquire_or_reject(t, qm, r, att, counters, false)
    }

    /// The inertial-frame error of the estimate against a measurement (module docs).
    fn inertial_error(att: &Attitude, qm: &Quat) -> Vec3 {
        qm.mul(&att.q.conj()).canonical().to_rotvec()
    }

    /// A rejected sample: re-acquire when it agrees with the previous rejected one (after a gap or a
    /// saturation; on a route only for a gross error or a long run of rejections), else it becomes
    /// the candidate and counts as an outlier.
    fn reacquire_or_reject(
        &mut self,
        t: f64,
        qm: Quat,
        r: &Mat3,
        att: &mut Attitude,
        counters: &mut Counters,
        after_gap: bool,
    ) -> bool {
        let eps = Self::inertial_error(att, &qm);
        let lim = self.reset_agreement_rad(r);
        self.rejections = self.rejections.saturating_add(1);
        let gross = lim * REACQUIRE_GROSS_FACTOR;
        let allowed = after_gap || self.rejections >= REACQUIRE_AFTER_REJECTIONS || vec3::norm(eps) > gross;
        let agrees = self.reset_candidate.is_some_and(|prev| vec3::sub(eps, prev).iter().all(|x| x.abs() <= lim));
        if allowed && agrees {
            if self.gross_pending {
                // The estimates since the AS last confirmed the attitude were on the one it contradicts.
                self.superseded = Some((self.confirmed_t, t));
            }
            att.q = qm;
            self.observer.reset_attitude_with(r);
            counters.resets += 1;
            self.confirmed_t = t;
            self.reset_candidate = None;
            self.gross_pending = false;
            self.force_reacquire = false;
            self.rejections = 0;
            return true;
        }
        self.reset_candidate = Some(eps);
        self.gross_pending = vec3::norm(eps) > gross;
        counters.outliers += 1;
        false
    }

    /// The interval (from, to) of estimate times a gross re-acquisition at `to` contradicted, since
    /// the AS last confirmed the attitude at `from` (−∞: never, a wrong initial attitude); taken once.
    pub fn take_superseded(&mut self) -> Option<(f64, f64)> {
        self.superseded.take()
    }

    /// Time of the last node the AS confirmed the attitude at (−∞: none yet): a later gross
    /// re-acquisition supersedes only the estimates after it.
    pub fn confirmed_t(&self) -> f64 {
        self.confirmed_t
    }

    /// True while the last AS sample disagreed grossly with the estimate and no later sample has
    /// settled it (agreed with the estimate, or with the disagreeing one: a re-acquisition).
    #[must_use]
    pub fn gross_disagreement_pending(&self) -> bool {
        self.gross_pending
    }

    /// The observer's correction with δ; false when its gate rejects δ.
    fn apply(&mut self, t: f64, delta: Vec3, qm: Quat, r: &Mat3, att: &mut Attitude, counters: &mut Counters) -> bool {
        match self.observer.correct_with(delta, r) {
            Correction::Applied { dphi_rad, bias_rad_s } => {
                self.confirmed_t = t;
                let q = att.q.mul(&Quat::from_rotvec(dphi_rad));
                att.q = q.normalized().unwrap_or(qm);
                self.forecast.record(t, bias_rad_s, self.observer.bias_sigma_rad_s());
                counters.corrections += 1;
                true
            }
            Correction::Rejected => false,
        }
    }

    /// Attitude reset after a gap, but not to an outlier: the sample must pass the gate of the
    /// (grown) predicted covariance, or agree with the previous rejected sample.
    fn reset_after_gap(
        &mut self,
        t: f64,
        delta: Vec3,
        qm: Quat,
        r: &Mat3,
        att: &mut Attitude,
        counters: &mut Counters,
    ) -> bool {
        if self.observer.passes_gate_with(delta, r) && !self.force_reacquire {
            att.q = qm;
            self.observer.reset_attitude_with(r);
            counters.resets += 1;
            self.reset_candidate = None;
            self.gross_pending = false;
            self.rejections = 0;
            return true;
        }
        self.reacquire_or_reject(t, qm, r, att, counters, true)
    }

    /// The increments can no longer be trusted to have carried the attitude (gyro saturation): the next
    /// samples re-acquire it (confirmed by two agreeing samples) instead of correcting it, so no bias is
    /// learnt from the error.
    pub fn require_reacquisition(&mut self) {
        self.force_reacquire = true;
        self.reset_candidate = None;
    }

    /// True while the attitude waits for a re-acquisition.
    #[must_use]
    pub fn reacquisition_pending(&self) -> bool {
        self.force_reacquire
    }

    /// A restart: the accumulated rotation is dropped (the attitude is re-taken from the next sample).
    pub fn restart(&mut self) {
        self.acc_dq = Quat::IDENTITY;
        self.acc_dt_s = 0.0;
        self.acc_nodes = 0;
    }
}
