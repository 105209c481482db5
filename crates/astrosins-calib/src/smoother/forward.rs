//! The forward MEKF pass over chunks of a gyro stream and an AS stream on one clock (module docs
//! of [`super`]): the merge, the output rows at Tp, and the instants the smoother keeps.

use super::rts::Instants;
use super::{Row, RunError, StarResult, StarSample, GAP_FACTOR, TIME_TOL_S, TP_MATCH_TOL_S};
use astrosins_core::correct::mekf::{Mekf, MekfConfig, MekfCounters, PropagateStatus, UpdateOutcome};
use astrosins_core::math::{mat3, mat6, vec3, Mat3, Quat, Vec3};
use astrosins_core::screen::FLAT_RUN_MAX;
use std::collections::VecDeque;

/// What a push or the finish produced: the forward rows at Tp (none for the smoother) and the
/// results of the AS samples, in their input order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Output {
    pub rows: Vec<Row>,
    pub stars: Vec<StarResult>,
    /// The span (from, to) [s] of rows given by earlier pushes that the filter now finds it could
    /// not vouch for (a saturation recognised late, a gross re-acquisition contradicting them): they
    /// could not be flagged here; the caller flags or reports them.
    pub unflagged: Option<(f64, f64)>,
    /// The spans (from, to) [s] of rows found not vouched for during this push (the rows of this
    /// output in them are flagged already): a caller holding earlier rows flags those in them.
    pub spans: Vec<(f64, f64)>,
    /// Rows up to this time can no longer be flagged (the AS has confirmed the attitude since, and
    /// a flat top would have been recognised): a caller may release them.
    pub settled_t: f64,
}

/// Which gyro samples are output rows.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Grid {
    /// Every gyro sample.
    Every,
    /// Every p-th gyro sample counted from the first (Tp a whole multiple of Tq): the rows stay on
    /// the grid whatever the last digits of Tq estimated from time tags on a large epoch.
    Samples(u64),
    /// The gyro times within [`TP_MATCH_TOL_S`] of `t_start + k·Tp` (Tp not a multiple of Tq).
    Time(f64),
}

/// Tp is a whole multiple of Tq when Tp/Tq is this close to an integer.
const WHOLE_MULTIPLE_TOL: f64 = 1e-6;

/// The forward pass: the core filter, the clock of the first interval, the AS samples not yet
/// reached, and the transition accumulated since the last instant (smoother).
#[derive(Clone, Debug)]
pub struct Forward {
    f: Mekf,
    tq_s: f64,
    grid: Grid,
    /// Gyro samples pushed so far.
    samples: u64,
    /// Start of the first gyro interval, t_0 − Tq (the origin of the output rows).
    t_start: f64,
    started: bool,
    last_gyro_t: f64,
    last_star_t: f64,
    pending: VecDeque<StarSample>,
    /// The filter had an attitude at some gyro sample.
    initialized_at_gyro: bool,
    /// Φ from the last instant to now, blocks (A, B) of [[A, B], [0, I]].
    phi_a: Mat3,
    phi_b: Mat3,
    /// Time spans (from, to) [s] whose rows the filter cannot vouch for ([`Mekf::attitude_held`] false,
    /// a saturation recognised late, a gross re-acquisition), in time order; the last one open
    /// (to = +∞) while the quality is still false.
    unvouched: Vec<(f64, f64)>,
    /// Rows up to this time were given by earlier pushes.
    handed_t: f64,
    /// Time of the last forward row emitted.
    last_row_t: f64,
    /// The index in `unvouched` of the span still open.
    open_span: Option<usize>,
}

impl Forward {
    pub(super) fn new(cfg: &MekfConfig, q0: Option<Quat>, tp_s: Option<f64>) -> Result<Self, RunError> {
        if tp_s.is_some_and(|tp| !(tp.is_finite() && tp > 0.0)) {
            return Err(RunError::OutputPeriod);
        }
        let mut f = Mekf::new(cfg).map_err(RunError::Config)?;
        if let Some(q) = q0 {
            if !f.initialize(&q) {
                return Err(RunError::NoAttitude);
            }
        }
        let grid = match tp_s {
            None => Grid::Every,
            Some(tp) => {
                let p = (tp / cfg.tq_s).round();
                if p >= 1.0 && (tp / cfg.tq_s - p).abs() <= WHOLE_MULTIPLE_TOL {
                    Grid::Samples(p as u64)
                } else {
                    Grid::Time(tp)
                }
            }
        };
        Ok(Self {
            f,
            tq_s: cfg.tq_s,
            grid,
            samples: 0,
            t_start: f64::INFINITY,
            started: false,
            last_gyro_t: f64::NEG_INFINITY,
            last_star_t: f64::NEG_INFINITY,
            pending: VecDeque::new(),
            initialized_at_gyro: false,
            phi_a: mat3::IDENTITY,
            phi_b: [[0.0; 3]; 3],
            unvouched: Vec::new(),
            handed_t: f64::NEG_INFINITY,
            last_row_t: f64::NEG_INFINITY,
            open_span: None,
        })
    }

    fn check_chunk(&self, t: &[f64], dtheta_g_rad: &[Vec3], star: &[StarSample]) -> Result<(), RunError> {
        if t.len() != dtheta_g_rad.len() {
            return Err(RunError::Length);
        }
        let mut prev = self.last_gyro_t;
        for &x in t {
            if !(x.is_finite() && x > prev) {
                return Err(RunError::Time);
            }
            prev = x;
        }
        let mut prev = self.last_star_t;
        for s in star {
            if !(s.t.is_finite() && s.t >= prev) {
                return Err(RunError::Time);
            }
            prev = s.t;
            if self.started && s.t <= self.last_gyro_t + TIME_TOL_S {
                return Err(RunError::LateStar { t_s: s.t, gyro_t_s: self.last_gyro_t });
            }
        }
        Ok(())
    }

    /// The gyro sample at `t`, the `samples`-th, is on the output grid `t_start + k·Tp`.
    fn on_grid(&self, t: f64) -> bool {
        match self.grid {
            Grid::Every => true,
            Grid::Samples(p) => self.samples % p == 0,
            Grid::Time(tp) => {
                let x = t - self.t_start;
                (x - (x / tp).round() * tp).abs() <= TP_MATCH_TOL_S
            }
        }
    }

    /// Updates with one AS sample carried `dt_carry` forward; true when the filter restarted.
    fn apply(&mut self, s: &StarSample, dt_carry: f64, out: &mut Output) -> bool {
        if !s.valid {
            out.stars.push(StarResult::UNUSED);
            return false;
        }
        let q = if dt_carry > TIME_TOL_S {
            // Carry the sample to the gyro time with the current rate estimate (known from the
            // first increment on, also before initialisation: an uncarried first sample starts the
            // attitude |ω|·Δt off and the bias estimate absorbs it for tens of seconds).
            s.q.mul(&Quat::from_rotvec(vec3::scale(self.f.state().omega_b_rad_s, dt_carry)))
        } else {
            s.q
        };
        let st = self.f.update(&q, &s.r_body);
        out.stars.push(StarResult { nis: st.nis, outcome: Some(st.outcome) });
        st.outcome == UpdateOutcome::Restarted
    }

    /// Applies the pending AS samples up to `t_limit`, carried to `t_gyro` (None: not carried).
    fn apply_until(&mut self, t_limit: f64, t_gyro: Option<f64>, out: &mut Output) -> bool {
        let mut restart = false;
        let mut superseded = 0;
        while let Some(s) = self.pending.front().copied().filter(|s| s.t <= t_limit) {
            self.pending.pop_front();
            restart |= self.apply(&s, t_gyro.map_or(0.0, |t| t - s.t), out);
            superseded = superseded.max(self.f.superseded_steps());
        }
        if let (Some(t), true) = (t_gyro, superseded > 0) {
            // A gross re-acquisition: the steps since the AS last confirmed the attitude were on the
            // one it contradicts (Mekf::superseded_steps).
            self.unvouch(t - f64::from(superseded) * self.tq_s - TIME_TOL_S, t - TIME_TOL_S, out);
        }
        restart
    }

    /// Records the span (from, to) of rows that cannot be vouched for (`from` < t < `to`), flags the
    /// rows of `out` in it and reports the part given by earlier pushes ([`Output::unflagged`]).
    fn unvouch(&mut self, from: f64, to: f64, out: &mut Output) {
        for r in out.rows.iter_mut().filter(|r| r.t > from && r.t < to) {
            r.quality = false;
        }
        if from < self.handed_t {
            let late = (from, to.min(self.handed_t));
            out.unflagged = Some(out.unflagged.map_or(late, |(a, b)| (a.min(late.0), b.max(late.1))));
        }
        self.unvouched.push((from, to));
        out.spans.push((from, to));
    }

    /// Follows [`Mekf::attitude_held`] after the step at `t`: opens a span while it is false, closes
    /// it when it is true again. (A gross disagreement still pending does not flag the rows: the
    /// re-acquisition that would prove it right supersedes them, [`Forward::apply_until`].)
    fn track_quality(&mut self, t: f64) {
        match (self.f.attitude_held(), self.open_span) {
            (false, None) => {
                self.open_span = Some(self.unvouched.len());
                self.unvouched.push((t - TIME_TOL_S, f64::INFINITY));
            }
            (true, Some(i)) => {
                self.unvouched[i].1 = t - TIME_TOL_S;
                self.open_span = None;
            }
            _ => {}
        }
    }

    /// The spans of rows the filter cannot vouch for (after [`Forward::finish`]: sorted by start,
    /// overlapping ones merged; an open one ends at +∞).
    pub(super) fn unvouched(&self) -> &[(f64, f64)] {
        &self.unvouched
    }

    fn merge_unvouched(&mut self) {
        self.unvouched.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut merged: Vec<(f64, f64)> = Vec::with_capacity(self.unvouched.len());
        for &(a, b) in &self.unvouched {
            match merged.last_mut() {
                Some(last) if a <= last.1 => last.1 = last.1.max(b),
                _ => merged.push((a, b)),
            }
        }
        self.unvouched = merged;
    }

    /// The filter's counters (AS outcomes, gyro spikes, saturation, bridged gaps).
    pub(super) fn counters(&self) -> &MekfCounters {
        self.f.counters()
    }

    /// Lost increments before the sample at `tk` (its tag more than [`GAP_FACTOR`] Tq after the
    /// previous one): bridged ([`Mekf::bridge_gap`], the attitude re-acquired from the AS after
    /// the gap); the AS samples inside the gap cannot be carried to a gyro time (no increments
    /// there) and are left unused.
    fn bridge_gap(&mut self, tk: f64, out: &mut Output) {
        let dt = tk - self.last_gyro_t;
        if !(self.last_gyro_t.is_finite() && dt > GAP_FACTOR * self.tq_s) {
            return;
        }
        let missing = (dt / self.tq_s).round() - 1.0;
        self.f.bridge_gap(if missing >= 1.0 { missing.min(u64::MAX as f64) as u64 } else { 1 });
        while self.pending.front().is_some_and(|s| s.t < tk - self.tq_s - TIME_TOL_S) {
            self.pending.pop_front();
            out.stars.push(StarResult::UNUSED);
        }
    }

    /// Φ ← Φ_step Φ: [[A2, B2], [0, I]] [[A1, B1], [0, I]] = [[A2 A1, A2 B1 + B2], [0, I]].
    fn compose_transition(&mut self) {
        let step = self.f.last_transition();
        let (a, b) = (mat6::block(&step, 0, 0), mat6::block(&step, 0, 1));
        self.phi_b = mat3::add(&mat3::mul(&a, &self.phi_b), &b);
        self.phi_a = mat3::mul(&a, &self.phi_a);
    }

    pub(super) fn push(
        &mut self,
        t: &[f64],
        dtheta_g_rad: &[Vec3],
        star: &[StarSample],
        mut instants: Option<&mut Instants>,
        out: &mut Output,
    ) -> Result<(), RunError> {
        self.check_chunk(t, dtheta_g_rad, star)?;
        out.settled_t = f64::NEG_INFINITY;
        self.pending.extend(star.iter().copied());
        if let Some(&last) = star.last() {
            self.last_star_t = last.t;
        }
        let Some(&t_first) = t.first() else {
            return Ok(());
        };
        if !self.started {
            self.started = true;
            // The first increment covers (t_0 − Tq, t_0]: samples at or before its start apply first
            // (before the gyro stream only the last valid sample matters: initialisation).
            self.t_start = t_first - self.tq_s;
            self.apply_until(self.t_start + TIME_TOL_S, None, out);
        }
        self.handed_t = self.last_row_t;
        for (&tk, &dk) in t.iter().zip(dtheta_g_rad) {
            self.bridge_gap(tk, out);
            let status = self.f.propagate(dk);
            self.last_gyro_t = tk;
            self.samples += 1;
            let late = self.f.saturated_before();
            if late > 0 {
                // The screen recognised a flat top only now: the steps before were saturated too.
                self.unvouch(tk - f64::from(late) * self.tq_s - TIME_TOL_S, tk - TIME_TOL_S, out);
            }
            let is_row = self.on_grid(tk);
            let has_star = self.pending.front().is_some_and(|s| s.t <= tk + TIME_TOL_S);
            let Some(inst) = instants.as_deref_mut() else {
                self.apply_until(tk + TIME_TOL_S, Some(tk), out);
                self.track_quality(tk);
                if self.f.is_initialized() {
                    self.initialized_at_gyro = true;
                    if is_row {
                        self.last_row_t = tk;
                        let s = self.f.state();
                        out.rows.push(Row {
                            t: tk,
                            q: s.q_bi,
                            omega: s.omega_b_rad_s,
                            bias: s.bias_rad_s,
                            p: s.p,
                            quality: self.f.attitude_held(),
                        });
                    }
                }
                continue;
            };
            if status == PropagateStatus::Propagated {
                self.compose_transition();
            }
            if !(has_star || is_row) {
                self.track_quality(tk);
                continue;
            }
            let prior = self.f.state();
            let restart = self.apply_until(tk + TIME_TOL_S, Some(tk), out);
            self.track_quality(tk);
            if self.f.is_initialized() {
                self.initialized_at_gyro = true;
                let post = if has_star { self.f.state() } else { prior };
                inst.record(tk, is_row, restart, &prior, &post, &self.phi_a, &self.phi_b)?;
                self.phi_a = mat3::IDENTITY;
                self.phi_b = [[0.0; 3]; 3];
            }
        }
        // A re-acquisition supersedes the steps since the last confirmation; a flat top is
        // recognised at most FLAT_RUN_MAX steps late (screen.rs).
        let back = self.f.unconfirmed_steps().max(FLAT_RUN_MAX);
        out.settled_t = self.last_gyro_t - f64::from(back) * self.tq_s - TIME_TOL_S;
        Ok(())
    }

    pub(super) fn finish(&mut self, out: &mut Output) -> Result<(), RunError> {
        if !self.started {
            // No gyro sample at all: every AS sample precedes the (absent) gyro stream.
            self.apply_until(f64::INFINITY, None, out);
        }
        // Samples after the last gyro time are not used.
        out.stars.extend(self.pending.drain(..).map(|_| StarResult::UNUSED));
        self.merge_unvouched();
        out.settled_t = f64::INFINITY;
        if self.started && !self.initialized_at_gyro {
            return Err(RunError::NoAttitude);
        }
        Ok(())
    }
}
