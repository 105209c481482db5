//! Rate-reconstruction stage (paper §5): the filtered increments of each correction interval To are
//! summed over its four quarters I_1..I_4, and a cubic ω̂(τ) per interval is pasted to its neighbours
//! ([`crate::rate::cubic`]). Two cubics per interval: `rate` from the SG-filtered increments (the
//! output ω̂) and `att` from the increments the attitude integrates.
//!
//! Smoothed mode: the pasted cubic of interval k − 1 is ready when interval k is complete (one
//! interval of look-ahead). Real time: each interval's cubic is ready when it is complete (causal).

use crate::math::{vec3, Vec3};
use crate::rate::cubic::{Cubic, Paster};
use crate::sins::config::Mode;
use crate::sins::front::Filtered;

/// One interval's rate polynomials: `att` drives the integration, `rate` gives the output ω̂.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Piece {
    /// Cubic of the integrated increments.
    pub att: Cubic,
    /// Cubic of the filtered increments.
    pub rate: Cubic,
}

/// The rate-reconstruction stage.
#[derive(Clone, Copy, Debug)]
pub struct RateStage {
    n: usize,
    quarter: usize,
    mode: Mode,
    count: u64,
    quarters: [Vec3; 4],
    quarters_att: [Vec3; 4],
    paster: Paster,
    paster_att: Paster,
}

impl RateStage {
    /// A stage for `n` = To/Tq samples per interval (a multiple of 4).
    #[must_use]
    pub fn new(n: usize, to_s: f64, mode: Mode) -> Self {
        Self {
            n,
            quarter: n / 4,
            mode,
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
        match self.mode {
            Mode::Smoothed => match (self.paster.push(&incr), self.paster_att.push(&incr_att)) {
                (Some(rate), Some(att)) => Some((Piece { att, rate }, k.saturating_sub(1))),
                _ => None,
            },
            Mode::RealTime => {
                // The interval's own end value closes it: no look-ahead.
                let rate = self.paster.push_causal(&incr);
                let att = self.paster_att.push_causal(&incr_att);
                Some((Piece { att, rate }, k))
            }
        }
    }

    /// The end of a stretch: the last complete interval's piece (smoothed mode), which waited for a
    /// look-ahead that will not come; the incomplete interval is dropped.
    pub fn finish(&mut self) -> Option<(Piece, u64)> {
        let out = match self.mode {
            Mode::Smoothed => match (self.paster.flush(), self.paster_att.flush()) {
                (Some(rate), Some(att)) => Some((Piece { att, rate }, (self.count / self.n as u64).saturating_sub(1))),
                _ => None,
            },
            Mode::RealTime => None,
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
