//! Integration stage (paper §6): the MRP kinematics σ̇ = ¼B(σ)(ω̂ + b̂) integrated by fixed-step
//! Dormand–Prince 5(4) ([`crate::integrate::dopri5`]), one step (or two substeps) per Tq, over each
//! interval's cubic relative to the attitude at the interval start (σ(0) = 0), then
//! Λ_{k+1} = Λ_k ∘ Λ(σ(To)).
//!
//! Pieces wait in a queue until the integration reaches them. In real time a zero-latency predictor
//! gives the attitude inside the interval being collected: the previous interval's cubic extrapolated
//! over the current one (its shape), offset so that each step integrates the actual increment exactly.

use crate::integrate::dopri5;
use crate::math::{mrp, vec3, Quat, Vec3};
use crate::ring::Ring;
use crate::sins::rate::Piece;

/// Pieces that may wait for the integration (start-up bursts; never reached in steady state).
const PENDING_CAPACITY: usize = 4;

/// The interval being integrated.
#[derive(Clone, Copy, Debug)]
struct Active {
    piece: Piece,
    k: u64,
    j: usize,
    sigma: Vec3,
}

/// What one integration step reached.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Advance {
    /// Nothing to integrate.
    Idle,
    /// A node inside the interval: its global sample index, and the attitude and raw rate there
    /// when an output is due (else None).
    Inside { global: u64, output: Option<(Quat, Vec3)> },
    /// The end of the interval (the next boundary): its global index and the raw rate there.
    End { global: u64, rate_end: Vec3 },
}

/// The integration stage.
#[derive(Clone, Copy, Debug)]
pub struct Integrator {
    n: usize,
    tq_s: f64,
    substeps: usize,
    pending: Ring<(Piece, u64), PENDING_CAPACITY>,
    active: Option<Active>,
    /// Attitude at the start of the interval being integrated (the last boundary).
    q_start: Quat,
    /// Rotation over the last integrated interval (the coupled covariance's transition).
    last_dq: Quat,
    last_piece: Option<Piece>,
    /// Real-time predictor state inside the interval being collected.
    pred_sigma: Vec3,
}

impl Integrator {
    /// `n` steps of `tq_s` per interval, `substeps` DP5 steps per Tq, starting at attitude `q0`.
    #[must_use]
    pub fn new(n: usize, tq_s: f64, substeps: usize, q0: Quat) -> Self {
        Self {
            n,
            tq_s,
            substeps,
            pending: Ring::new(),
            active: None,
            q_start: q0,
            last_dq: Quat::IDENTITY,
            last_piece: None,
            pred_sigma: [0.0; 3],
        }
    }

    /// The attitude at the last boundary.
    #[must_use]
    pub fn attitude(&self) -> Quat {
        self.q_start
    }

    /// Sets the attitude at the current boundary (a correction or reset).
    pub fn set_attitude(&mut self, q: Quat) {
        self.q_start = q;
    }

    /// The rotation over the last integrated interval.
    #[must_use]
    pub fn last_rotation(&self) -> Quat {
        self.last_dq
    }

    /// True while an interval is being integrated or waits.
    #[must_use]
    pub fn busy(&self) -> bool {
        self.active.is_some() || !self.pending.is_empty()
    }

    /// Pieces waiting.
    #[must_use]
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// True when the queue cannot take another piece.
    #[must_use]
    pub fn is_full(&self) -> bool {
        self.pending.is_full()
    }

    /// Queues interval `k`'s piece.
    pub fn enqueue(&mut self, piece: Piece, k: u64) {
        let _ = self.pending.push((piece, k));
    }

    /// Starts the next waiting interval when idle; returns its index and its start rate the first
    /// time (None when busy already or nothing waits).
    pub fn activate(&mut self) -> Option<(u64, Vec3)> {
        if self.active.is_some() {
            return None;
        }
        let (piece, k) = self.pending.pop()?;
        self.active = Some(Active { piece, k, j: 0, sigma: [0.0; 3] });
        Some((k, piece.rate.start()))
    }

    /// One DP5 step of the active interval with bias `b` [rad/s]. `want` tells which global sample
    /// indices need an output inside the interval.
    pub fn advance(&mut self, b: Vec3, want: impl Fn(u64) -> bool) -> Advance {
        let Some(mut a) = self.active else { return Advance::Idle };
        let tq = self.tq_s;
        let cubic = a.piece.att;
        let mut rhs = |tau: f64, s: &[f64; 3]| mrp::sigma_dot(*s, vec3::add(cubic.eval(tau), b));
        let m = self.substeps;
        let hs = tq / m as f64;
        let tau0 = a.j as f64 * tq;
        for i in 0..m {
            a.sigma = dopri5::step(&mut rhs, tau0 + i as f64 * hs, &a.sigma, hs);
        }
        a.j += 1;
        let global = a.k * self.n as u64 + a.j as u64;
        if a.j < self.n {
            self.active = Some(a);
            let output =
                want(global).then(|| (self.q_start.mul(&mrp::to_quat(a.sigma)), a.piece.rate.eval(a.j as f64 * tq)));
            return Advance::Inside { global, output };
        }
        self.active = None;
        self.last_piece = Some(a.piece);
        self.last_dq = mrp::to_quat(a.sigma);
        let q = self.q_start.mul(&self.last_dq);
        self.q_start = q.normalized().unwrap_or(self.q_start);
        Advance::End { global, rate_end: a.piece.rate.end() }
    }

    /// Real time, inside the interval being collected: advances the predictor over sample `s` (its
    /// calibrated increment `raw`) with bias `b`; returns the predicted attitude at the sample's end
    /// when `want` (an output is due there).
    pub fn predict(&mut self, s: u64, raw: Vec3, b: Vec3, want: bool) -> Option<Quat> {
        let n = self.n as u64;
        let j = (s % n) as usize;
        let tq = self.tq_s;
        let to = self.n as f64 * tq;
        let tau0 = j as f64 * tq;
        let shape = self.last_piece.map(|p| p.att);
        let mean = shape.map_or([0.0; 3], |c| vec3::scale(c.integral(to + tau0, to + tau0 + tq), 1.0 / tq));
        let off = vec3::sub(vec3::scale(raw, 1.0 / tq), mean);
        let mut rhs = |tau: f64, sg: &[f64; 3]| {
            let base = shape.map_or([0.0; 3], |c| c.eval(to + tau));
            mrp::sigma_dot(*sg, vec3::add(vec3::add(base, off), b))
        };
        let m = self.substeps;
        let hs = tq / m as f64;
        for i in 0..m {
            self.pred_sigma = dopri5::step(&mut rhs, tau0 + i as f64 * hs, &self.pred_sigma, hs);
        }
        want.then(|| self.q_start.mul(&mrp::to_quat(self.pred_sigma)))
    }

    /// Real time: an interval was integrated exactly; the predictor restarts from its end.
    pub fn reset_predictor(&mut self) {
        self.pred_sigma = [0.0; 3];
    }

    /// Forgets the motion (a restart after a long gap); the attitude is kept for the caller to drop.
    pub fn restart(&mut self) {
        self.pred_sigma = [0.0; 3];
        self.last_piece = None;
        self.last_dq = Quat::IDENTITY;
    }
}
