//! The streaming SINS estimator (paper §3–7), one module per stage:
//!
//! | stage | module | paper |
//! |---|---|---|
//! | configuration, defaults, validation | [`config`] | §2, §9 |
//! | gyro time grid: gaps, fills, restarts | [`clock`] | — |
//! | screening and calibration of the increments | [`front`] | eq. (1) |
//! | the paper's SG filter of the increments in MRP form | [`filter`] | §4 |
//! | rate ω̂ at the nodes; the paper's pasted cubic per To | [`rate`] | §5 |
//! | strapdown or pasted-cubic Dormand–Prince integration | [`integrate`] | §6 |
//! | Luenberger observer, gate, reset, drift forecast | [`correct`] | §7 |
//! | estimates at Tp, counters | [`output`] | §6 |
//!
//! Per gyro sample: [`clock`] admits it → [`front`] calibrates it → [`integrate`] advances the
//! attitude node by node (t_g = t_start + g·Tq) → at every node [`correct`] uses the AS samples of
//! (t_{g−1}, t_g], carried to t_g with the integrated rotation, or the forecast → [`output`] queues
//! the estimates at every Tp (attitude, ω̂ from [`rate`] plus b̂, bias, 1σ).
//!
//! Latency (smoothed mode): the estimate for t is emitted once the increments up to
//! t + [`Sins::latency_s`] have arrived (the rate window's half width for the strapdown integration;
//! h·Tq + 2·To for the paper's pasted cubic). Real time: zero. Work per pushed sample is fixed (one
//! integration step, at most one rate evaluation and one observer update per AS sample), with
//! bounded bursts at start-up and on [`Sins::flush`].
//!
//! Bad input never panics: a non-finite increment is replaced by the previous one (rate hold) and
//! counted; a gyro time that does not advance is refused; up to N ≈ To/Tq missing samples are filled
//! by rate hold, a longer gap restarts the pipeline (attitude re-taken from the next valid AS
//! sample); a non-finite or non-unit AS quaternion is refused (within `quat_norm_tol` it is
//! renormalised). Every case is counted in [`Counters`]; no buffer drops anything silently.

pub mod clock;
pub mod config;
pub mod correct;
pub mod filter;
pub mod front;
pub mod integrate;
pub mod output;
pub mod rate;

pub use config::{
    ConfigError, Integration, Mode, SinsConfig, GAP_UPDATE_CHI2, MAX_INCREMENT_RAD, MAX_STEPS_PER_INTERVAL,
};
pub use correct::STAR_CAPACITY;
pub use output::{Counters, NisStats, SinsEstimate, OUTPUT_CAPACITY};

use crate::correct::luenberger::Luenberger;
use crate::integrate::strapdown::Algorithm;
use crate::math::{vec3, Mat3, Quat, Vec3};
use clock::{Admit, Clock};
use correct::{Attitude, CorrectionStage, Measured, NodeInput, NodeStars, StarRefusal, STARS_PER_NODE};
use filter::IncrementFilter;
use front::Front;
use integrate::{CubicIntegrator, CubicStep, NodeStep, Strapdown};
use output::Output;
use rate::{CubicRates, NodeRate, Piece};

/// The outcome of a push.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Accepted.
    Ok,
    /// The increment was not finite (or above [`MAX_INCREMENT_RAD`]): replaced by the previous one.
    BadIncrementReplaced,
    /// Samples were missing: filled by rate hold (count in [`Counters::gyro_filled`]).
    GapFilled,
    /// A gap longer than To: the pipeline restarts at the next node of the output grid (samples
    /// before it are dropped; the attitude is re-taken from the next valid AS sample).
    Restarted,
    /// The time did not advance (or is not finite): sample refused.
    TimeNotIncreasing,
    /// The AS quaternion is not finite or not unit within tolerance: refused.
    BadQuaternion,
    /// The AS sample came after the estimator had passed its time: unused.
    StarLate,
    /// [`Sins::flush`] was called: the stream has ended.
    Finished,
}

/// How the attitude moves from node to node. Both variants live inline (no heap in the core).
#[derive(Clone, Debug)]
#[allow(clippy::large_enum_variant)]
enum Motion {
    /// Every increment integrated ([`Integration::Strapdown`]).
    /// `last`: the last step and the sample count it was computed with (its partial rotation is
    /// formed again when an AS sample needs it).
    Strapdown { integ: Strapdown, rate: NodeRate, look_ahead: u64, next_step: u64, last: Option<(u64, u64)> },
    /// The paper's scheme ([`Integration::PastedCubic`]).
    Cubic { filter: IncrementFilter, rates: CubicRates, integ: CubicIntegrator },
}

/// The streaming estimator. Fixed size, no heap.
#[derive(Clone, Debug)]
pub struct Sins {
    cfg: SinsConfig,
    p_out: u64,
    clock: Clock,
    front: Front,
    motion: Motion,
    correct: CorrectionStage,
    output: Output,
    /// Λ̂ at the last node processed.
    q_node: Quat,
    attitude_known: bool,
    /// The next node to process (0: none yet in this stretch).
    next_node: u64,
    finished: bool,
    counters: Counters,
}

impl Sins {
    /// Validates the configuration and builds the estimator.
    ///
    /// # Errors
    /// A [`ConfigError`] naming the first invalid parameter.
    pub fn new(cfg: &SinsConfig) -> Result<Sins, ConfigError> {
        let d = cfg.validate()?;
        let motion = match cfg.integration {
            Integration::Strapdown => {
                // A rate polynomial of degree `sg_order` (the paper's SG of the increments) is an
                // angle polynomial of degree `sg_order + 1`.
                let rate = NodeRate::new(cfg.sg_window, cfg.sg_order + 1, cfg.mode == Mode::RealTime)
                    .map_err(ConfigError::SavGol)?;
                let alg = match cfg.mode {
                    Mode::Smoothed => Algorithm::Smoothed,
                    Mode::RealTime => Algorithm::Causal,
                };
                let integ = Strapdown::new(alg);
                let look_ahead = integ.look_ahead().max(rate.look_ahead());
                Motion::Strapdown { integ, rate, look_ahead, next_step: 0, last: None }
            }
            Integration::PastedCubic => Motion::Cubic {
                filter: IncrementFilter::new(d.sg, cfg.sg_in_integration),
                rates: CubicRates::new(d.n, cfg.to_s),
                integ: CubicIntegrator::new(d.n, cfg.tq_s, cfg.dp5_substeps),
            },
        };
        Ok(Sins {
            cfg: *cfg,
            p_out: d.p_out,
            clock: Clock::new(cfg.tq_s, d.n, Self::grid_steps(cfg, d.n, d.p_out)),
            front: Front::new(
                &cfg.calibration,
                crate::screen::config_for(
                    cfg.tq_s,
                    cfg.noise.arw_rad_rt_s,
                    cfg.max_angular_accel_rad_s2,
                    cfg.gyro_rate_limit_rad_s,
                ),
            ),
            motion,
            correct: CorrectionStage::new(cfg, d.n),
            output: Output::default(),
            q_node: d.q0,
            attitude_known: d.attitude_known,
            next_node: 0,
            finished: false,
            counters: Counters::default(),
        })
    }

    /// Samples per restart-alignment step: the To grid of the pasted cubic, else the output grid.
    fn grid_steps(cfg: &SinsConfig, n: usize, p_out: u64) -> u64 {
        match cfg.integration {
            Integration::PastedCubic => n as u64,
            Integration::Strapdown => p_out,
        }
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &SinsConfig {
        &self.cfg
    }

    /// Event counters so far.
    #[must_use]
    pub fn counters(&self) -> Counters {
        let (stars_dropped, stars_off_grid) = self.correct.stars_lost();
        Counters { output_overflows: self.output.dropped(), stars_dropped, stars_off_grid, ..self.counters }
    }

    /// NIS of the AS samples judged so far ([`NisStats`]).
    #[must_use]
    pub fn nis_stats(&self) -> NisStats {
        self.correct.nis_stats()
    }

    /// The current bias estimate [rad/s].
    #[must_use]
    pub fn bias_rad_s(&self) -> Vec3 {
        self.correct.bias_rad_s()
    }

    /// The observer (gains, covariance).
    #[must_use]
    pub fn observer(&self) -> &Luenberger {
        self.correct.observer()
    }

    /// Latency [s] between a node's time and the push that emits its estimate, at most.
    #[must_use]
    pub fn latency_s(&self) -> f64 {
        match &self.motion {
            Motion::Strapdown { look_ahead, .. } => *look_ahead as f64 * self.cfg.tq_s,
            Motion::Cubic { filter, .. } => filter.half() as f64 * self.cfg.tq_s + 2.0 * self.cfg.to_s,
        }
    }

    /// Pushes an AS sample: the measured body quaternion at `t_s`, anywhere on the gyro clock (it is
    /// used at the first gyro node at or after `t_s`). `valid = false` samples are ignored.
    pub fn push_star(&mut self, t_s: f64, q_meas: Quat, valid: bool) -> Status {
        self.push_star_with_noise(t_s, q_meas, valid, None)
    }

    /// As [`Sins::push_star`] with the sample's own noise covariance in body axes [rad²] (a head's
    /// anisotropic noise, `C_h diag(σ²) C_hᵀ`); None: the configured σ_st² I.
    pub fn push_star_with_noise(&mut self, t_s: f64, q_meas: Quat, valid: bool, r_body: Option<Mat3>) -> Status {
        if self.finished {
            return Status::Finished;
        }
        if !valid {
            return Status::Ok;
        }
        match self.correct.push_star(t_s, q_meas, r_body) {
            Ok(()) => Status::Ok,
            Err(r) => {
                self.counters.stars_rejected += 1;
                match r {
                    StarRefusal::BadQuaternion | StarRefusal::BadNoise => Status::BadQuaternion,
                    StarRefusal::Late => Status::StarLate,
                }
            }
        }
    }

    /// Pushes one gyro increment [rad, gyro axes] over (t_s − Tq, t_s].
    pub fn push_gyro(&mut self, t_s: f64, dtheta_g_rad: Vec3) -> Status {
        if self.finished {
            return Status::Finished;
        }
        let mut status = Status::Ok;
        match self.clock.admit(t_s) {
            Admit::Refused => {
                self.counters.time_errors += 1;
                return Status::TimeNotIncreasing;
            }
            Admit::Dropped => {
                self.counters.gyro_dropped += 1;
                return Status::Restarted;
            }
            Admit::Accept { fill } => {
                for _ in 0..fill {
                    let hold = self.front.last_raw();
                    self.ingest(hold);
                    self.counters.gyro_filled += 1;
                }
                if fill > 0 {
                    status = Status::GapFilled;
                }
            }
            Admit::Restart { new_start_s } => {
                self.restart(new_start_s);
                if !self.clock.admit_after_restart(t_s) {
                    self.counters.gyro_dropped += 1;
                    return Status::Restarted;
                }
                status = Status::Restarted;
            }
        }
        let checked = self.front.check(dtheta_g_rad);
        if checked.spike {
            self.counters.gyro_spikes += 1;
        }
        if checked.saturated {
            self.counters.gyro_saturated += 1;
            // The increments no longer carry the attitude: re-acquire it from the AS, learn no bias.
            self.correct.require_reacquisition();
        }
        let raw = match checked.raw {
            Some(raw) => raw,
            None => {
                self.counters.bad_increments += 1;
                if status == Status::Ok {
                    status = Status::BadIncrementReplaced;
                }
                self.front.last_raw()
            }
        };
        self.counters.gyro_samples += 1;
        self.ingest(raw);
        status
    }

    /// Ends the stream: integrates everything pending with the edge windows (the paper's scheme
    /// drops the incomplete last interval).
    pub fn flush(&mut self) {
        if self.finished {
            return;
        }
        self.flush_pipeline();
        self.finished = true;
    }

    /// The interval (from, to) of estimate times that a gross re-acquisition at `to` showed wrong:
    /// they were on the attitude it contradicts, since the AS last confirmed it at `from` (−∞ for a
    /// wrong initial attitude). Taken once; a caller that still holds those estimates flags them
    /// (`quality` false), as the batch runner does.
    pub fn take_superseded(&mut self) -> Option<(f64, f64)> {
        self.correct.take_superseded()
    }

    /// Time of the last node the AS confirmed the attitude at (−∞: none yet): the estimates up to it
    /// can no longer be superseded ([`Sins::take_superseded`]), a streaming caller may release them.
    #[must_use]
    pub fn confirmed_t(&self) -> f64 {
        self.correct.confirmed_t()
    }

    /// Pops the oldest estimate not yet read.
    pub fn pop_estimate(&mut self) -> Option<SinsEstimate> {
        self.output.pop()
    }

    fn restart(&mut self, new_start_s: f64) {
        self.flush_pipeline();
        self.clock.restart(new_start_s);
        self.front.restart();
        match &mut self.motion {
            Motion::Strapdown { next_step, .. } => *next_step = 0,
            Motion::Cubic { filter, rates, integ } => {
                filter.restart();
                rates.restart();
                integ.restart();
            }
        }
        self.correct.restart();
        self.next_node = 0;
        // The attitude cannot be carried across the gap without increments.
        self.attitude_known = false;
        self.counters.restarts += 1;
    }

    /// One calibrated increment into the front end, and everything downstream it makes ready.
    fn ingest(&mut self, raw: Vec3) {
        self.clock.tick();
        self.front.push(raw);
        match self.motion {
            Motion::Strapdown { .. } => self.advance_strapdown(false),
            Motion::Cubic { .. } => {
                if let Motion::Cubic { filter, .. } = &mut self.motion {
                    filter.push(raw);
                }
                self.drain_filter();
                self.cubic_step();
                while matches!(&self.motion, Motion::Cubic { integ, .. } if integ.pending() >= 2) {
                    self.cubic_step();
                }
            }
        }
    }

    fn flush_pipeline(&mut self) {
        match self.motion {
            Motion::Strapdown { .. } => self.advance_strapdown(true),
            Motion::Cubic { .. } => {
                if let Motion::Cubic { filter, .. } = &mut self.motion {
                    filter.finish();
                }
                self.drain_filter();
                let piece = match &mut self.motion {
                    Motion::Cubic { rates, .. } => rates.finish(),
                    Motion::Strapdown { .. } => None,
                };
                if let Some((piece, k)) = piece {
                    self.enqueue(piece, k);
                }
                while matches!(&self.motion, Motion::Cubic { integ, .. } if integ.busy()) {
                    self.cubic_step();
                }
            }
        }
    }

    /// Strapdown: every step whose look-ahead has arrived (all of them at the end of a stretch).
    fn advance_strapdown(&mut self, finishing: bool) {
        let count = self.front.count();
        loop {
            let (integ, look_ahead, s) = match &self.motion {
                Motion::Strapdown { integ, look_ahead, next_step, .. } => (*integ, *look_ahead, *next_step),
                Motion::Cubic { .. } => return,
            };
            let ready = if finishing { s < count } else { s + 1 + look_ahead <= count };
            if !ready {
                return;
            }
            if self.next_node == 0 {
                self.on_node(0, Quat::IDENTITY, true, NodeSource::Strapdown);
            }
            let b = self.correct.bias_rad_s();
            let tq = self.cfg.tq_s;
            let front = &self.front;
            let dq = integ.rotation(s, count, |i| vec3::axpy(front.increment(i), tq, b));
            if let Motion::Strapdown { next_step, last, .. } = &mut self.motion {
                *next_step = s + 1;
                *last = Some((s, count));
            }
            self.on_node(s + 1, dq, false, NodeSource::Strapdown);
        }
    }

    /// Moves every filtered increment the paper's filter has ready into its cubics.
    fn drain_filter(&mut self) {
        loop {
            let piece = match &mut self.motion {
                Motion::Cubic { filter, rates, .. } => match filter.next_filtered() {
                    Some(f) => rates.push(&f),
                    None => return,
                },
                Motion::Strapdown { .. } => return,
            };
            if let Some((piece, k)) = piece {
                self.enqueue(piece, k);
            }
        }
    }

    fn enqueue(&mut self, piece: Piece, k: u64) {
        let mut guard = 0;
        while matches!(&self.motion, Motion::Cubic { integ, .. } if integ.is_full())
            && guard < 4 * MAX_STEPS_PER_INTERVAL
        {
            // Cannot happen with the catch-up loop; finish the oldest rather than drop data.
            self.cubic_step();
            guard += 1;
        }
        if let Motion::Cubic { integ, .. } = &mut self.motion {
            integ.enqueue(piece, k);
        }
    }

    /// One DP5 step of the paper's integration (starting the next pending interval if idle).
    fn cubic_step(&mut self) {
        let b = self.correct.bias_rad_s();
        let Motion::Cubic { integ, .. } = &mut self.motion else { return };
        let start = integ.activate();
        let step = integ.advance(b);
        if let Some((node, rate_start)) = start {
            if self.next_node == 0 {
                self.on_node(node, Quat::IDENTITY, true, NodeSource::Rate(rate_start));
            }
        }
        if let Some(CubicStep { node, dq, rate_raw }) = step {
            self.on_node(node, dq, false, NodeSource::Rate(rate_raw));
        }
    }

    /// The AS samples of node `g` carried to it (measured attitude at the node).
    fn carried_stars(&self, stars: &NodeStars, dq: &Quat, t_prev: f64) -> [Option<Measured>; STARS_PER_NODE] {
        let mut out = [None; STARS_PER_NODE];
        let tq = self.cfg.tq_s;
        let b = self.correct.bias_rad_s();
        for (slot, s) in out.iter_mut().zip(stars.iter()) {
            let tau = ((s.t_s - t_prev) / tq).clamp(0.0, 1.0);
            // ΔΛ(t_k → t_g) = ΔΛ(t_{g−1} → t_k)~ ∘ ΔΛ(t_{g−1} → t_g).
            let partial = match &self.motion {
                Motion::Strapdown { integ, last, .. } => {
                    let front = &self.front;
                    last.and_then(|(s, count)| integ.step(s, count, |i| vec3::axpy(front.increment(i), tq, b)))
                        .map_or(Quat::IDENTITY, |st: NodeStep| st.partial(tau))
                }
                Motion::Cubic { integ, .. } => integ.partial(tau, b),
            };
            let q = s.q.mul(&partial.conj_mul(dq)).normalized().unwrap_or(s.q);
            *slot = Some(Measured { q, r_body: s.r_body });
        }
        out
    }

    /// ω̂_raw at node `g` (no bias).
    fn node_rate(&self, g: u64, source: NodeSource) -> Vec3 {
        match (source, &self.motion) {
            (NodeSource::Rate(w), _) => w,
            (NodeSource::Strapdown, Motion::Strapdown { rate, .. }) => {
                let front = &self.front;
                rate.rate_at(g, front.count(), self.cfg.tq_s, |i| front.increment(i))
            }
            (NodeSource::Strapdown, Motion::Cubic { .. }) => [0.0; 3],
        }
    }

    /// Node `g` reached by a step of rotation `dq` (`first`: the first node of a stretch): the
    /// attitude there, the AS samples of (t_{g−1}, t_g], the observer, the output.
    fn on_node(&mut self, g: u64, dq: Quat, first: bool, source: NodeSource) {
        self.next_node = g + 1;
        if !first {
            self.q_node = self.q_node.mul(&dq).normalized().unwrap_or(self.q_node);
        }
        let t = self.clock.time_of(g);
        let t_prev = (!first).then(|| self.clock.time_of(g - 1));
        let stars = self.correct.stars_for_node(t_prev, t);
        let carried;
        let measured: &[Option<Measured>] = match &stars {
            Some(s) if !s.is_empty() => {
                carried = self.carried_stars(s, &dq, t_prev.unwrap_or(t));
                &carried
            }
            _ => &[],
        };
        let mut att = Attitude { q: self.q_node, known: self.attitude_known };
        let rate_now = if measured.is_empty() { [0.0; 3] } else { self.node_rate(g, source) };
        let input = NodeInput { t_s: t, dq, first, measured };
        let corrected = self.correct.at_node(&input, || rate_now, &mut att, &mut self.counters);
        self.q_node = att.q;
        self.attitude_known = att.known;
        if self.attitude_known && g % self.p_out == 0 {
            let w = vec3::add(self.node_rate(g, source), self.correct.bias_rad_s());
            self.emit_estimate(t, att.q, w, corrected);
        }
    }

    fn emit_estimate(&mut self, t: f64, q: Quat, w: Vec3, corrected: bool) {
        let obs = self.correct.observer();
        let quality = !self.correct.reacquisition_pending() && !self.correct.gross_disagreement_pending();
        self.output.emit(SinsEstimate {
            quality,
            t_s: t,
            q_bi: q.canonical(),
            omega_b_rad_s: w,
            bias_rad_s: obs.bias_rad_s(),
            corrected,
            attitude_sigma_rad: obs.attitude_sigma_rad(),
            bias_sigma_rad_s: obs.bias_sigma_rad_s(),
        });
    }
}

/// Where a node's rate comes from: the strapdown rate filter, or given (the paper's cubic).
#[derive(Clone, Copy, Debug)]
enum NodeSource {
    Strapdown,
    Rate(Vec3),
}
