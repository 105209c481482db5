//! Integration stage (paper §6): the rotation over every gyro step, Λ_{g+1} = Λ_g ∘ ΔΛ_g
//! (DESIGN.md §2: increments applied on the right), in body axes, with the bias estimate added to
//! the rate (ω ≈ S^Δᵀ ω^g_m/(1 − m) + b̂).
//!
//! Two integrators, both producing one step (node to node) at a time:
//! - [`Strapdown`]: every increment reaches the integrator, one update per Tq from a window of
//!   neighbouring increments ([`crate::integrate`]).
//! - [`CubicIntegrator`] (the paper's scheme): each interval's pasted cubic ω̂(τ) (from
//!   [`crate::sins::rate::CubicRates`]) integrated by fixed-step Dormand–Prince 5(4)
//!   ([`crate::integrate::dopri5`]) of the MRP kinematics σ̇ = ¼B(σ)(ω̂ + b̂), one step (or two
//!   substeps) per Tq, relative to the attitude at the interval start (σ(0) = 0).
//!
//! Both also give the rotation over a fraction τ of the last step (AS samples between nodes).

use crate::integrate::dopri5;
use crate::math::{mrp, vec3, Quat, Vec3};
use crate::ring::Ring;
use crate::sins::rate::Piece;

/// Pieces that may wait for the integration (start-up bursts; never reached in steady state).
const PENDING_CAPACITY: usize = 4;

/// The two-sample coning-corrected rotation vector of step s, φ = a_s + (1/12) a_{s−1} × a_s
/// (Miller 1983, J. Guidance 6(4); Savage 1998, J. Guidance 21(1), the Bortz equation truncated at
/// second order), with a = i + b̂·Tq.
#[derive(Clone, Copy, Debug, Default)]
pub struct Strapdown;

impl Strapdown {
    /// Increments after step s the update needs.
    #[must_use]
    pub fn look_ahead(&self) -> u64 {
        0
    }

    /// The rotation over step `s` from the bias-corrected increments `a(s')`.
    #[must_use]
    pub fn step(&self, s: u64, a: impl Fn(u64) -> Vec3) -> Quat {
        let cur = a(s);
        let phi = if s > 0 { vec3::axpy(cur, 1.0 / 12.0, vec3::cross(a(s - 1), cur)) } else { cur };
        Quat::from_rotvec(phi)
    }

    /// The rotation over the first fraction τ ∈ [0, 1] of step `s` (constant rate inside the step).
    #[must_use]
    pub fn partial(&self, s: u64, tau: f64, a: impl Fn(u64) -> Vec3) -> Quat {
        Quat::from_rotvec(vec3::scale(a(s), tau))
    }
}

/// The interval being integrated.
#[derive(Clone, Copy, Debug)]
struct Active {
    piece: Piece,
    k: u64,
    j: usize,
    sigma: Vec3,
}

/// One step of the pasted-cubic integration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CubicStep {
    /// Global index of the node the step ends at.
    pub node: u64,
    /// Rotation over the step.
    pub dq: Quat,
    /// ω̂_raw (the `rate` cubic, no bias) at the node [rad/s].
    pub rate_raw: Vec3,
}

/// The paper's pasted-cubic integration.
#[derive(Clone, Copy, Debug)]
pub struct CubicIntegrator {
    n: usize,
    tq_s: f64,
    substeps: usize,
    pending: Ring<(Piece, u64), PENDING_CAPACITY>,
    active: Option<Active>,
    /// The last step: its piece, its index inside the interval, σ at its start.
    last: Option<(Piece, usize, Vec3)>,
}

impl CubicIntegrator {
    /// `n` steps of `tq_s` per interval, `substeps` DP5 steps per Tq.
    #[must_use]
    pub fn new(n: usize, tq_s: f64, substeps: usize) -> Self {
        Self { n, tq_s, substeps, pending: Ring::new(), active: None, last: None }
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

    /// Starts the next waiting interval when idle: its first node and the rate there (None when
    /// busy already or nothing waits).
    pub fn activate(&mut self) -> Option<(u64, Vec3)> {
        if self.active.is_some() {
            return None;
        }
        let (piece, k) = self.pending.pop()?;
        self.active = Some(Active { piece, k, j: 0, sigma: [0.0; 3] });
        Some((k * self.n as u64, piece.rate.start()))
    }

    fn dp5(&self, cubic: &crate::rate::cubic::Cubic, b: Vec3, tau0: f64, sigma: Vec3, span: f64) -> Vec3 {
        let mut rhs = |tau: f64, s: &[f64; 3]| mrp::sigma_dot(*s, vec3::add(cubic.eval(tau), b));
        let m = self.substeps;
        let hs = span / m as f64;
        let mut out = sigma;
        for i in 0..m {
            out = dopri5::step(&mut rhs, tau0 + i as f64 * hs, &out, hs);
        }
        out
    }

    /// One DP5 step of the active interval with bias `b` [rad/s]; None when idle.
    pub fn advance(&mut self, b: Vec3) -> Option<CubicStep> {
        let mut a = self.active?;
        let tq = self.tq_s;
        let start = a.sigma;
        a.sigma = self.dp5(&a.piece.att, b, a.j as f64 * tq, a.sigma, tq);
        self.last = Some((a.piece, a.j, start));
        a.j += 1;
        let node = a.k * self.n as u64 + a.j as u64;
        let dq = mrp::to_quat(start).conj_mul(&mrp::to_quat(a.sigma));
        let rate_raw = if a.j < self.n { a.piece.rate.eval(a.j as f64 * tq) } else { a.piece.rate.end() };
        self.active = (a.j < self.n).then_some(a);
        Some(CubicStep { node, dq, rate_raw })
    }

    /// The rotation over the first fraction τ of the last step, with bias `b`.
    #[must_use]
    pub fn partial(&self, tau: f64, b: Vec3) -> Quat {
        let Some((piece, j, start)) = self.last else { return Quat::IDENTITY };
        let tq = self.tq_s;
        let end = self.dp5(&piece.att, b, j as f64 * tq, start, tau * tq);
        mrp::to_quat(start).conj_mul(&mrp::to_quat(end))
    }

    /// Forgets the motion (a restart after a long gap).
    pub fn restart(&mut self) {
        self.active = None;
        self.last = None;
        self.pending.clear();
    }
}
