//! The streaming SINS estimator (paper §3–7), one module per stage:
//!
//! | stage | module | paper |
//! |---|---|---|
//! | configuration, defaults, validation | [`config`] | §2, §9 |
//! | gyro time grid: gaps, fills, restarts | [`clock`] | — |
//! | calibration, MRP form, Savitzky–Golay filter | [`front`] | §4 |
//! | quarter sums, pasted cubic ω̂(t) per To | [`rate`] | §5 |
//! | Dormand–Prince 5(4) of the MRP kinematics | [`integrate`] | §6 |
//! | Luenberger observer, gate, reset, drift forecast | [`correct`] | §7 |
//! | estimates at Tp, counters | [`output`] | §6 |
//!
//! Per gyro sample: [`clock`] admits it → [`front`] calibrates and filters → [`rate`] closes an
//! interval's cubics → [`integrate`] steps σ̇ = ¼B(σ)(ω̂ + b̂) once per Tq → at every boundary t_k
//! [`correct`] applies the AS sample (or the forecast) → [`output`] queues the estimates at every Tp.
//!
//! Latency (smoothed mode): the centred SG filter needs h = (window − 1)/2 samples ahead, the pasted
//! cubic one more interval, and the integration runs one Tq step per pushed sample, so the estimate
//! for t is emitted after the sample at about t + h·Tq + 2·To arrives (see docs/sins.md). Work per
//! pushed sample is fixed: one SG evaluation, one DP5 step (six rate evaluations), and every N-th
//! sample one cubic and one observer update; at start-up and on [`Sins::flush`] bounded bursts.
//!
//! Bad input never panics: a non-finite increment is replaced by the previous one (rate hold) and
//! counted; a gyro time that does not advance is refused; up to N missing samples are filled by rate
//! hold, a longer gap restarts the pipeline (attitude re-taken from the next valid AS sample unless it
//! can be propagated); a non-finite or non-unit AS quaternion is refused (within `quat_norm_tol`
//! it is renormalised). Every case is counted in [`Counters`]; no buffer drops anything silently.

pub mod clock;
pub mod config;
pub mod correct;
pub mod front;
pub mod integrate;
pub mod output;
pub mod rate;

pub use config::{ConfigError, Mode, SinsConfig, GAP_UPDATE_CHI2, MAX_INCREMENT_RAD, MAX_STEPS_PER_INTERVAL};
pub use correct::STAR_CAPACITY;
pub use output::{Counters, SinsEstimate, OUTPUT_CAPACITY};

use crate::correct::luenberger::Luenberger;
use crate::math::{vec3, Quat, Vec3};
use clock::{Admit, Clock};
use correct::{Attitude, CorrectionStage, StarRefusal};
use front::Front;
use integrate::{Advance, Integrator};
use output::Output;
use rate::RateStage;

/// The outcome of a push.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Accepted.
    Ok,
    /// The increment was not finite (or above [`MAX_INCREMENT_RAD`]): replaced by the previous one.
    BadIncrementReplaced,
    /// Samples were missing: filled by rate hold (count in [`Counters::gyro_filled`]).
    GapFilled,
    /// A gap longer than To: the pipeline restarts at the next To boundary of the original grid
    /// (samples before it are dropped; the attitude is re-taken from the next valid AS sample).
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

/// The streaming estimator. Fixed size, no heap.
#[derive(Clone, Debug)]
pub struct Sins {
    cfg: SinsConfig,
    n: usize,
    p_out: u64,
    clock: Clock,
    front: Front,
    rate: RateStage,
    integ: Integrator,
    correct: CorrectionStage,
    output: Output,
    attitude_known: bool,
    first_boundary_done: bool,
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
        let front = Front::new(&cfg.calibration, d.sg, cfg.mode, cfg.sg_in_integration).map_err(ConfigError::SavGol)?;
        Ok(Sins {
            cfg: *cfg,
            n: d.n,
            p_out: d.p_out,
            clock: Clock::new(cfg.tq_s, d.n),
            front,
            rate: RateStage::new(d.n, cfg.to_s, cfg.mode),
            integ: Integrator::new(d.n, cfg.tq_s, cfg.dp5_substeps, d.q0),
            correct: CorrectionStage::new(cfg),
            output: Output::default(),
            attitude_known: d.attitude_known,
            first_boundary_done: false,
            finished: false,
            counters: Counters::default(),
        })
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

    /// Latency [s] between a sample's time and the push that emits its estimate, at most
    /// (smoothed: h·Tq + 2·To; real time: 0 — the estimate for t is emitted by the push of the
    /// gyro sample at t).
    #[must_use]
    pub fn latency_s(&self) -> f64 {
        match self.cfg.mode {
            Mode::Smoothed => self.front.half() as f64 * self.cfg.tq_s + 2.0 * self.cfg.to_s,
            Mode::RealTime => 0.0,
        }
    }

    /// Pushes an AS sample: the measured body quaternion at `t_s` (on the To grid of the gyro clock
    /// to within Tq/4; off-grid samples are never matched, and counted). `valid = false` samples
    /// are ignored.
    pub fn push_star(&mut self, t_s: f64, q_meas: Quat, valid: bool) -> Status {
        if self.finished {
            return Status::Finished;
        }
        if !valid {
            return Status::Ok;
        }
        match self.correct.push_star(t_s, q_meas) {
            Ok(()) => Status::Ok,
            Err(r) => {
                self.counters.stars_rejected += 1;
                match r {
                    StarRefusal::BadQuaternion => Status::BadQuaternion,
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
        let raw = match self.front.screen(dtheta_g_rad) {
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

    /// Ends the stream: filters the last samples with the edge SG coefficients, closes the last
    /// complete interval and integrates everything pending (the incomplete last interval is dropped).
    pub fn flush(&mut self) {
        if self.finished {
            return;
        }
        self.flush_pipeline();
        self.finished = true;
    }

    /// Pops the oldest estimate not yet read.
    pub fn pop_estimate(&mut self) -> Option<SinsEstimate> {
        self.output.pop()
    }

    fn flush_pipeline(&mut self) {
        self.front.finish();
        self.drain_front();
        if let Some((piece, k)) = self.rate.finish() {
            self.enqueue(piece, k);
        }
        while self.integ.busy() {
            self.step();
        }
    }

    fn restart(&mut self, new_start_s: f64) {
        self.flush_pipeline();
        self.clock.restart(new_start_s);
        self.front.restart();
        self.rate.restart();
        self.integ.restart();
        self.first_boundary_done = false;
        // The attitude cannot be carried across the gap without increments.
        self.attitude_known = false;
        self.counters.restarts += 1;
    }

    /// One calibrated increment into the front end (and everything downstream).
    fn ingest(&mut self, raw: Vec3) {
        if self.cfg.mode == Mode::RealTime && self.clock.samples() == 0 && !self.first_boundary_done {
            // Real time: the first boundary (t_0) is processed before any estimate inside interval 0.
            self.first_boundary_done = true;
            let t0 = self.clock.t_start();
            self.boundary(t0, vec3::scale(raw, 1.0 / self.cfg.tq_s));
        }
        self.clock.tick();
        self.front.push(raw);
        self.drain_front();
        match self.cfg.mode {
            Mode::Smoothed => {
                self.step();
                // Catch up when more than one interval waits (start-up bursts).
                while self.integ.pending() >= 2 {
                    self.step();
                }
            }
            Mode::RealTime => self.realtime_after(raw),
        }
    }

    /// Moves every filtered increment the front end has ready into the rate stage.
    fn drain_front(&mut self) {
        while let Some(f) = self.front.next_filtered() {
            if let Some((piece, k)) = self.rate.push(&f) {
                self.enqueue(piece, k);
            }
        }
    }

    fn enqueue(&mut self, piece: rate::Piece, k: u64) {
        if self.integ.is_full() {
            // Cannot happen with the catch-up loop; finish the oldest rather than drop data.
            let mut guard = 0;
            while self.integ.is_full() && guard < 4 * MAX_STEPS_PER_INTERVAL {
                self.step();
                guard += 1;
            }
        }
        self.integ.enqueue(piece, k);
    }

    /// Real-time mode after sample s: when it closed an interval, integrate that interval exactly
    /// now (a bounded burst of N DP5 steps) and process its end boundary; otherwise advance the
    /// zero-latency predictor by one step.
    fn realtime_after(&mut self, raw: Vec3) {
        if self.integ.busy() {
            let mut guard = 0;
            while self.integ.busy() && guard < 4 * MAX_STEPS_PER_INTERVAL {
                self.step();
                guard += 1;
            }
            self.integ.reset_predictor();
            return;
        }
        let Some(s) = self.clock.samples().checked_sub(1) else { return };
        let b = self.correct.bias_rad_s();
        let global = s + 1;
        let want = self.attitude_known && global % self.p_out == 0;
        if let Some(q) = self.integ.predict(s, raw, b, want) {
            let t = self.clock.time_of(global);
            // Rate at t: the causal SG fit of the increments evaluated half a sample after the newest
            // increment's centre (the extrapolated cubic's slope is too noisy for the rate).
            let w = vec3::add(vec3::scale(self.front.causal_rate_increment(), 1.0 / self.cfg.tq_s), b);
            self.emit_estimate(t, q, w, false);
        }
    }

    /// One DP5 step of the interval being integrated (starting the next pending one if idle).
    fn step(&mut self) {
        if let Some((k, rate_start)) = self.integ.activate() {
            if !self.first_boundary_done {
                self.first_boundary_done = true;
                let t0 = self.clock.time_of(k * self.n as u64);
                self.boundary(t0, rate_start);
            }
        }
        let b = self.correct.bias_rad_s();
        let smoothed_output = self.cfg.mode == Mode::Smoothed && self.attitude_known;
        let p_out = self.p_out;
        match self.integ.advance(b, |global| smoothed_output && global % p_out == 0) {
            Advance::Idle => {}
            Advance::Inside { global, output } => {
                if let Some((q, rate)) = output {
                    let t = self.clock.time_of(global);
                    self.emit_estimate(t, q, vec3::add(rate, b), false);
                }
            }
            Advance::End { global, rate_end } => {
                let t = self.clock.time_of(global);
                self.boundary(t, rate_end);
            }
        }
    }

    /// Processing at the interval boundary t_k: correction (or forecast), then the output at t_k.
    fn boundary(&mut self, t: f64, omega_raw: Vec3) {
        // No time update at the very first boundary after a (re)start (its prior needs none).
        let propagate = t > self.clock.t_start() + 0.5 * self.cfg.tq_s;
        let mut att = Attitude { q: self.integ.attitude(), known: self.attitude_known };
        let last_dq = self.integ.last_rotation();
        let corrected = self.correct.at_boundary(t, omega_raw, propagate, &last_dq, &mut att, &mut self.counters);
        self.integ.set_attitude(att.q);
        self.attitude_known = att.known;
        if self.attitude_known && self.is_grid_time(t) {
            let w = vec3::add(omega_raw, self.correct.bias_rad_s());
            self.emit_estimate(t, att.q, w, corrected);
        }
    }

    fn is_grid_time(&self, t: f64) -> bool {
        let g = libm::round((t - self.clock.t_start()) / self.cfg.tq_s);
        g >= 0.0 && (g as u64) % self.p_out == 0
    }

    fn emit_estimate(&mut self, t: f64, q: Quat, w: Vec3, corrected: bool) {
        let obs = self.correct.observer();
        self.output.emit(SinsEstimate {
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
