//! Clock stage: the gyro time grid. Sample s of the current grid covers
//! (t_start + s·Tq, t_start + (s + 1)·Tq]; the first sample sets t_start = t − Tq and the grid origin
//! (a restart re-aligns to a multiple of the alignment step — the output period, or To for the
//! pasted cubic — from that origin, so that estimate rows stay on one Tp grid). Time tags may be on
//! any epoch. Decides, per gyro time tag, whether the sample is on the grid, late by a few missing
//! samples (filled by the caller), after a gap that needs a restart, or refused.

/// What to do with a gyro sample at time t.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Admit {
    /// Not finite, not after the previous tag, or before the next grid slot: refused.
    Refused,
    /// After a restart, before the re-aligned grid start: dropped.
    Dropped,
    /// On the grid after `fill` missing samples (0: the next slot).
    Accept { fill: usize },
    /// A gap longer than To: restart the pipeline with the grid starting at `new_start_s`.
    Restart { new_start_s: f64 },
}

/// The time grid of the gyro samples.
#[derive(Clone, Copy, Debug)]
pub struct Clock {
    tq_s: f64,
    n: usize,
    align: u64,
    t_start: f64,
    t_origin: f64,
    t_last: f64,
    started: bool,
    samples: u64,
}

impl Clock {
    /// A grid of period `tq_s`; up to `n` missing samples are filled, a longer gap restarts the grid
    /// at a multiple of `align` samples from the origin.
    #[must_use]
    pub fn new(tq_s: f64, n: usize, align: u64) -> Self {
        Self {
            tq_s,
            n,
            align: align.max(1),
            t_start: 0.0,
            t_origin: 0.0,
            t_last: f64::NEG_INFINITY,
            started: false,
            samples: 0,
        }
    }

    /// Start of the current grid (start of its first increment) [s].
    #[must_use]
    pub fn t_start(&self) -> f64 {
        self.t_start
    }

    /// Samples ingested on the current grid (including filled ones).
    #[must_use]
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Time of grid node `global` (the end of sample `global − 1`) [s].
    #[must_use]
    pub fn time_of(&self, global: u64) -> f64 {
        self.t_start + global as f64 * self.tq_s
    }

    /// Counts one ingested sample (real or filled).
    pub fn tick(&mut self) {
        self.samples += 1;
    }

    /// Classifies the sample at `t_s` (and records its time where it is taken or dropped).
    pub fn admit(&mut self, t_s: f64) -> Admit {
        let tq = self.tq_s;
        if !t_s.is_finite() || t_s <= self.t_last {
            return Admit::Refused;
        }
        if !self.started {
            self.started = true;
            self.t_start = t_s - tq;
            self.t_origin = self.t_start;
            self.t_last = t_s;
            return Admit::Accept { fill: 0 };
        }
        if self.samples == 0 && t_s < self.t_start + 0.75 * tq {
            self.t_last = t_s;
            return Admit::Dropped;
        }
        let expected = self.t_start + (self.samples as f64 + 1.0) * tq;
        if t_s < expected - 0.25 * tq {
            return Admit::Refused;
        }
        let missing = libm::round((t_s - expected) / tq);
        if missing >= 1.0 && missing > self.n as f64 {
            // Re-align to the grid of the first sample, dropping samples before it.
            let step = self.align as f64 * tq;
            let k = libm::ceil((t_s - tq - self.t_origin) / step - 1e-9);
            return Admit::Restart { new_start_s: self.t_origin + k * step };
        }
        self.t_last = t_s;
        Admit::Accept { fill: if missing >= 1.0 { missing as usize } else { 0 } }
    }

    /// Starts a new grid at `t_start_s` (after the caller flushed the pipeline).
    pub fn restart(&mut self, t_start_s: f64) {
        self.t_start = t_start_s;
        self.samples = 0;
    }

    /// After a restart: the sample at `t_s` opens the new grid (true) or lies before it (false: dropped).
    pub fn admit_after_restart(&mut self, t_s: f64) -> bool {
        self.t_last = t_s;
        t_s >= self.t_start + 0.75 * self.tq_s
    }
}
