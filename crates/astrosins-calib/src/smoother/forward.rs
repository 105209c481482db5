//! The forward MEKF pass over chunks of a gyro stream and an AS stream on one clock (module docs
//! of [`super`]): the merge, the output rows at Tp, and the instants the smoother keeps.

use super::rts::Instants;
use super::{Row, RunError, StarResult, StarSample, TIME_TOL_S, TP_MATCH_TOL_S};
use astrosins_core::correct::mekf::{Mekf, MekfConfig, PropagateStatus, UpdateOutcome};
use astrosins_core::math::{mat3, mat6, vec3, Mat3, Quat, Vec3};
use std::collections::VecDeque;

/// What a push or the finish produced: the forward rows at Tp (none for the smoother) and the
/// results of the AS samples, in their input order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Output {
    pub rows: Vec<Row>,
    pub stars: Vec<StarResult>,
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
        while let Some(s) = self.pending.front().copied().filter(|s| s.t <= t_limit) {
            self.pending.pop_front();
            restart |= self.apply(&s, t_gyro.map_or(0.0, |t| t - s.t), out);
        }
        restart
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
        for (&tk, &dk) in t.iter().zip(dtheta_g_rad) {
            let status = self.f.propagate(dk);
            self.last_gyro_t = tk;
            self.samples += 1;
            let is_row = self.on_grid(tk);
            let has_star = self.pending.front().is_some_and(|s| s.t <= tk + TIME_TOL_S);
            let Some(inst) = instants.as_deref_mut() else {
                self.apply_until(tk + TIME_TOL_S, Some(tk), out);
                if self.f.is_initialized() {
                    self.initialized_at_gyro = true;
                    if is_row {
                        let s = self.f.state();
                        out.rows.push(Row { t: tk, q: s.q_bi, omega: s.omega_b_rad_s, bias: s.bias_rad_s, p: s.p });
                    }
                }
                continue;
            };
            if status == PropagateStatus::Propagated {
                self.compose_transition();
            }
            if !(has_star || is_row) {
                continue;
            }
            let prior = self.f.state();
            let restart = self.apply_until(tk + TIME_TOL_S, Some(tk), out);
            if self.f.is_initialized() {
                self.initialized_at_gyro = true;
                let post = if has_star { self.f.state() } else { prior };
                inst.record(tk, is_row, restart, &prior, &post, &self.phi_a, &self.phi_b)?;
                self.phi_a = mat3::IDENTITY;
                self.phi_b = [[0.0; 3]; 3];
            }
        }
        Ok(())
    }

    pub(super) fn finish(&mut self, out: &mut Output) -> Result<(), RunError> {
        if !self.started {
            // No gyro sample at all: every AS sample precedes the (absent) gyro stream.
            self.apply_until(f64::INFINITY, None, out);
        }
        // Samples after the last gyro time are not used.
        out.stars.extend(self.pending.drain(..).map(|_| StarResult::UNUSED));
        if self.started && !self.initialized_at_gyro {
            return Err(RunError::NoAttitude);
        }
        Ok(())
    }
}
