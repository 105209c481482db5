//! Integration stage (paper §6): the rotation over every gyro step, Λ_{g+1} = Λ_g ∘ ΔΛ_g
//! (DESIGN.md §2: increments applied on the right), in body axes, with the bias estimate added to
//! the rate (ω ≈ S^Δᵀ ω^g_m/(1 − m) + b̂).
//!
//! Two integrators, both producing one step (node to node) at a time:
//! - [`Strapdown`]: every increment reaches the integrator, one update per Tq from a window of
//!   neighbouring increments ([`crate::integrate::strapdown`]).
//! - [`CubicIntegrator`] (the paper's scheme): each interval's pasted cubic ω̂(τ) (from
//!   [`crate::sins::rate::CubicRates`]) integrated by fixed-step Dormand–Prince 5(4)
//!   ([`crate::integrate::dopri5`]) of the MRP kinematics σ̇ = ¼B(σ)(ω̂ + b̂), one step (or two
//!   substeps) per Tq, relative to the attitude at the interval start (σ(0) = 0).
//!
//! Both also give the rotation over a fraction τ of the last step (AS samples between nodes).

use crate::integrate::dopri5;
use crate::integrate::strapdown::{self, Algorithm, Step, MAX_WINDOW as MAX_STRAPDOWN_WINDOW};
use crate::math::{mrp, vec3, Quat, Vec3};
use crate::ring::Ring;
use crate::sins::rate::Piece;

/// Pieces that may wait for the integration (start-up bursts; never reached in steady state).
const PENDING_CAPACITY: usize = 4;

/// Every increment integrated ([`crate::integrate::strapdown`]): in smoothed mode the centred window
/// θ_{s−3}..θ_{s+3} (exact for polynomial rates of degree ≤ 5, coning error ≪ the two-sample
/// algorithm's), in real time the causal window θ_{s−5}..θ_s.
///
/// Ends of a stretch. Smoothed: the first steps, which have no past, use the causal algorithm on the
/// time-reversed window θ_{s+5}..θ_s (the rotation over a step reversed in time is the inverse one,
/// exp(φ_rev) = exp(φ)⁻¹, and the reversed increments are −θ in reverse order); the last steps,
/// which have no future, the causal window. Real time: the first five steps, with fewer past
/// increments than the causal window, the two-sample algorithm.
#[derive(Clone, Copy, Debug)]
pub struct Strapdown {
    alg: Algorithm,
}

/// One strapdown step, possibly computed in reversed time (module docs of [`Strapdown`]).
#[derive(Clone, Copy, Debug)]
pub struct NodeStep {
    step: Step,
    reversed: bool,
}

impl NodeStep {
    /// ΔΛ_s: Λ_{s+1} = Λ_s ∘ ΔΛ_s.
    #[must_use]
    pub fn rotation(&self) -> Quat {
        let r = self.step.rotation();
        if self.reversed {
            r.conj()
        } else {
            r
        }
    }

    /// The rotation from t_s to t_s + τ·Tq. Reversed: Λ(t_s + τTq) = Λ_{s+1} ∘ R(1 − τ), R the
    /// reversed step's partial rotation from t_{s+1} backwards.
    #[must_use]
    pub fn partial(&self, tau: f64) -> Quat {
        if self.reversed {
            self.rotation().mul(&self.step.partial(1.0 - tau))
        } else {
            self.step.partial(tau)
        }
    }
}

impl Strapdown {
    /// The strapdown integration of `algorithm`.
    #[must_use]
    pub fn new(algorithm: Algorithm) -> Self {
        Self { alg: algorithm }
    }

    /// Increments after step s the update needs (the causal window of the first steps reaches
    /// [`Algorithm::Causal`]`.past()` ahead: within the SINS's rate look-ahead).
    #[must_use]
    pub fn look_ahead(&self) -> u64 {
        match self.alg {
            Algorithm::Smoothed => Algorithm::Causal.past() as u64,
            other => other.future() as u64,
        }
    }

    /// ΔΛ_s alone (the per-sample path: no [`NodeStep`] is formed); as [`Strapdown::step`].
    #[must_use]
    pub fn rotation(&self, s: u64, count: u64, a: impl Fn(u64) -> Vec3) -> Quat {
        let (alg, w, reversed) = self.window_of(s, count, a);
        let r = strapdown::quat_of_rotvec(alg.rotation_vector(&w));
        if reversed {
            r.conj()
        } else {
            r
        }
    }

    /// The step s from the bias-corrected increments `a(s')` of samples `0..count`.
    #[must_use]
    pub fn step(&self, s: u64, count: u64, a: impl Fn(u64) -> Vec3) -> Option<NodeStep> {
        let (alg, w, reversed) = self.window_of(s, count, a);
        alg.step(w.get(..alg.window())?).map(|step| NodeStep { step, reversed })
    }

    /// The algorithm, window and time direction of step s (module docs of [`Strapdown`]).
    fn window_of(
        &self,
        s: u64,
        count: u64,
        a: impl Fn(u64) -> Vec3,
    ) -> (Algorithm, [Vec3; MAX_STRAPDOWN_WINDOW], bool) {
        let (past, future) = (self.alg.past() as u64, self.alg.future() as u64);
        let causal = Algorithm::Causal;
        let cp = causal.past() as u64;
        if self.alg == Algorithm::Smoothed && s < past && s + cp < count {
            // No past: the causal algorithm in reversed time on θ_{s+5}, …, θ_s (negated).
            let w = window(causal.window(), |k| vec3::scale(a(s + cp - k as u64), -1.0));
            return (causal, w, true);
        }
        let (alg, back) = if self.alg == Algorithm::Smoothed && s + future >= count && s >= cp {
            (causal, cp) // no future: the causal window
        } else if self.alg == Algorithm::Causal && s < cp {
            // Real time, fewer past increments than the window: the two-sample algorithm (its one
            // past increment padded at s = 0, where it adds nothing: θ_0 × θ_0 = 0).
            (Algorithm::TwoSample, Algorithm::TwoSample.past() as u64)
        } else {
            (self.alg, past)
        };
        let last = count.saturating_sub(1);
        (alg, window(alg.window(), |k| a((s + k as u64).saturating_sub(back).min(last))), false)
    }
}

/// The first `n` entries of a window filled by `f(k)`.
fn window(n: usize, f: impl Fn(usize) -> Vec3) -> [Vec3; MAX_STRAPDOWN_WINDOW] {
    let mut w = [[0.0; 3]; MAX_STRAPDOWN_WINDOW];
    for (k, slot) in w.iter_mut().enumerate().take(n) {
        *slot = f(k);
    }
    w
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
