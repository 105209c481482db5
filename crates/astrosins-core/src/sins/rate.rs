//! Rate-reconstruction stage (paper §5).
//!
//! [`NodeRate`] (strapdown integration): ω̂ at every gyro node t_g = t_start + g·Tq from the
//! Savitzky–Golay derivative of the accumulated angle Θ_g = Σ_{i<g} i_i over a window of nodes
//! (centred in smoothed mode, ending at t_g in real time). Written on the increments themselves:
//! ω̂(t_g)·Tq = Σ_j d_j Θ_{first+j} = Σ_m e_m i_{first+m} with e_m = Σ_{j>m} d_j (Σ d_j = 0), so a
//! rate polynomial of the window's order is reproduced exactly (the integrals of the rate over each
//! increment are what the gyro measures; no "increment = rate at mid-interval" approximation).
//!
//! [`CubicRates`] (the paper's pasted cubic): the filtered increments of each interval To are summed
//! over its four quarters I_1..I_4, and a cubic ω̂(τ) per interval is pasted to its neighbours
//! ([`crate::rate::cubic`]). Two cubics per interval: `rate` from the SG-filtered increments (the
//! output ω̂) and `att` from the increments the attitude integrates. The pasted cubic of interval
//! k − 1 is ready when interval k is complete (one interval of look-ahead).

use crate::filter::savgol::{self, SavGolError, MAX_WINDOW};
use crate::math::{vec3, Vec3};
use crate::rate::cubic::{Cubic, Paster};
use crate::sins::filter::Filtered;

/// The SG-derivative rate at the gyro nodes.
#[derive(Clone, Debug)]
pub struct NodeRate {
    /// Nodes in the window (odd, 2h + 1).
    nodes: usize,
    causal: bool,
    /// `kernels[p]`: the increment weights e_m (m = 0..2h) of the rate at window node p.
    kernels: [[f64; MAX_WINDOW]; MAX_WINDOW],
}

impl NodeRate {
    /// The rate filter over `window` nodes (odd, ≥ 3) of polynomial order `order`; `causal`: the
    /// rate at the newest node of the window (real time), else at its centre.
    ///
    /// # Errors
    /// The SG coefficients cannot be formed.
    pub fn new(window: usize, order: usize, causal: bool) -> Result<Self, SavGolError> {
        let nodes = window.max(3);
        let order = order.min(nodes - 1);
        let mut kernels = [[0.0; MAX_WINDOW]; MAX_WINDOW];
        for (p, k) in kernels.iter_mut().enumerate().take(nodes) {
            let d = savgol::coefficients(nodes, order, 1, p)?;
            // e_m = Σ_{j > m} d_j.
            let mut acc = 0.0;
            for m in (0..nodes - 1).rev() {
                acc += d[m + 1];
                k[m] = acc;
            }
        }
        Ok(Self { nodes, causal, kernels })
    }

    /// The rate filter for a rate polynomial of order `rate_order` over `window` nodes: the SG
    /// derivative of an angle polynomial one degree higher (the paper's SG order counts the rate's
    /// degree, §4).
    ///
    /// # Errors
    /// The SG coefficients cannot be formed.
    pub fn for_rate_order(window: usize, rate_order: usize, causal: bool) -> Result<Self, SavGolError> {
        Self::new(window, rate_order + 1, causal)
    }

    /// ω̂_raw [rad/s] at each node of `nodes` from a whole record of calibrated increments `incr`
    /// (increment s over (t_start + s·Tq, t_start + (s + 1)·Tq], node g at t_start + g·Tq), written
    /// into `out` (as many as `nodes`; nodes beyond the record are clamped to its end). The batch
    /// form of [`NodeRate::rate_at`]: the rates of another estimator's output rows.
    pub fn rates_at(&self, nodes: &[u64], incr: &[Vec3], tq_s: f64, out: &mut [Vec3]) {
        let count = incr.len() as u64;
        let get = |s: u64| incr.get(s as usize).copied().unwrap_or([0.0; 3]);
        for (o, &g) in out.iter_mut().zip(nodes) {
            *o = self.rate_at(g.min(count), count, tq_s, get);
        }
    }

    /// Increments after node g that the rate at g needs (the latency of the rate in samples).
    #[must_use]
    pub fn look_ahead(&self) -> u64 {
        if self.causal {
            0
        } else {
            (self.nodes / 2) as u64
        }
    }

    /// ω̂_raw at node `g` [rad/s] from the increments `incr(s)` of samples `0..count` (the bias is not
    /// included). Windows are shifted inside the data near its ends; fewer increments than a window
    /// give the mean of the increments next to the node.
    pub fn rate_at(&self, g: u64, count: u64, tq_s: f64, incr: impl Fn(u64) -> Vec3) -> Vec3 {
        let span = (self.nodes - 1) as u64;
        if count < span {
            let (a, b) = (g.saturating_sub(1).min(count.saturating_sub(1)), g.min(count.saturating_sub(1)));
            return vec3::scale(vec3::add(incr(a), incr(b)), 0.5 / tq_s);
        }
        let ideal = if self.causal { g.saturating_sub(span) } else { g.saturating_sub(span / 2) };
        let first = ideal.min(count - span);
        let p = (g - first).min(span) as usize;
        let k = &self.kernels[p];
        let mut acc = [0.0; 3];
        for (m, e) in k.iter().enumerate().take(span as usize) {
            acc = vec3::axpy(acc, *e, incr(first + m as u64));
        }
        vec3::scale(acc, 1.0 / tq_s)
    }
}

/// One interval's rate polynomials: `att` drives the integration, `rate` gives the output ω̂.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Piece {
    /// Cubic of the integrated increments.
    pub att: Cubic,
    /// Cubic of the filtered increments.
    pub rate: Cubic,
}

/// The paper's pasted cubics per interval.
#[derive(Clone, Copy, Debug)]
pub struct CubicRates {
    n: usize,
    quarter: usize,
    count: u64,
    quarters: [Vec3; 4],
    quarters_att: [Vec3; 4],
    paster: Paster,
    paster_att: Paster,
}

impl CubicRates {
    /// A stage for `n` = To/Tq samples per interval (a multiple of 4).
    #[must_use]
    pub fn new(n: usize, to_s: f64) -> Self {
        Self {
            n,
            quarter: n / 4,
            count: 0,
            quarters: [[0.0; 3]; 4],
            quarters_att: [[0.0; 3]; 4],
            paster: Paster::new(to_s),
            paster_att: Paster::new(to_s),
        }
    }

    /// Adds one filtered sample; returns a piece and its interval index when one is ready.
    pub fn push(&mut self, f: &Filtered) -> Option<(Piece, u64)> {
        let pos = (self.count % self.n as u64) as usize;
        let qi = (pos / self.quarter).min(3);
        if let Some(q) = self.quarters.get_mut(qi) {
            *q = vec3::add(*q, f.filtered);
        }
        if let Some(q) = self.quarters_att.get_mut(qi) {
            *q = vec3::add(*q, f.integrated);
        }
        self.count += 1;
        if pos + 1 != self.n {
            return None;
        }
        let k = self.count / self.n as u64 - 1;
        let (incr, incr_att) = (self.quarters, self.quarters_att);
        self.quarters = [[0.0; 3]; 4];
        self.quarters_att = [[0.0; 3]; 4];
        match (self.paster.push(&incr), self.paster_att.push(&incr_att)) {
            (Some(rate), Some(att)) => Some((Piece { att, rate }, k.saturating_sub(1))),
            _ => None,
        }
    }

    /// The end of a stretch: the last complete interval's piece (smoothed mode), which waited for a
    /// look-ahead that will not come; the incomplete interval is dropped.
    pub fn finish(&mut self) -> Option<(Piece, u64)> {
        let out = match (self.paster.flush(), self.paster_att.flush()) {
            (Some(rate), Some(att)) => Some((Piece { att, rate }, (self.count / self.n as u64).saturating_sub(1))),
            _ => None,
        };
        self.quarters = [[0.0; 3]; 4];
        self.quarters_att = [[0.0; 3]; 4];
        out
    }

    /// Forgets everything (a restart after a long gap): the next interval starts a new C0 piece.
    pub fn restart(&mut self) {
        self.count = 0;
        self.quarters = [[0.0; 3]; 4];
        self.quarters_att = [[0.0; 3]; 4];
        self.paster.reset();
        self.paster_att.reset();
    }
}
