//! The paper's increment filter (§4): the Savitzky–Golay filter over a sliding window of the
//! increments in MRP form σ_s = tan(|i|/4)·e, zero phase (centred window), used by the pasted-cubic
//! integration ([`crate::sins::config::Integration::PastedCubic`]).
//!
//! Filtered increments come out in sample order through [`IncrementFilter::next_filtered`]: the
//! centred fit (row h of the window; h samples of latency), the first h samples from the first
//! window's own rows, the last h at [`IncrementFilter::finish`] from the last window's rows; fewer
//! samples than a window pass unfiltered. Each travels with the raw increment of the same sample
//! (what the attitude integrates unless `sg_in_integration`).

use crate::filter::savgol::{SavGol, MAX_WINDOW};
use crate::math::{vec3, Vec3};
use crate::ring::Ring;

/// MRP of the rotation vector φ: tan(|φ|/4)·φ/|φ|.
#[inline]
fn mrp_of_rotvec(phi: Vec3) -> Vec3 {
    let th = vec3::norm(phi);
    let k = if th > 1e-12 { libm::tan(0.25 * th) / th } else { 0.25 };
    vec3::scale(phi, k)
}

/// Rotation vector of an MRP: 4·atan(|σ|)·σ/|σ|.
#[inline]
fn rotvec_of_mrp(s: Vec3) -> Vec3 {
    let n = vec3::norm(s);
    let k = if n > 1e-12 { 4.0 * libm::atan(n) / n } else { 4.0 };
    vec3::scale(s, k)
}

/// One filtered increment and the raw (calibrated) increment of the same sample [rad, body axes].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Filtered {
    /// SG-filtered increment (feeds the rate estimate ω̂).
    pub filtered: Vec3,
    /// What the attitude integrates: the raw increment, or the filtered one (`sg_in_integration`).
    pub integrated: Vec3,
}

/// The MRP Savitzky–Golay filter of the increments.
#[derive(Clone, Debug)]
pub struct IncrementFilter {
    sg: SavGol,
    sg_in_integration: bool,
    /// MRP increments of the last `window` samples.
    mrp: Ring<Vec3, MAX_WINDOW>,
    /// The same samples as calibrated rotation vectors.
    raw: Ring<Vec3, MAX_WINDOW>,
    /// Next sample index to come out filtered.
    next: u64,
    /// Samples whose filtered value may come out.
    ready: u64,
    finishing: bool,
}

impl IncrementFilter {
    /// A filter with a validated SG smoother.
    #[must_use]
    pub fn new(sg: SavGol, sg_in_integration: bool) -> Self {
        let w = sg.window();
        Self {
            sg,
            sg_in_integration,
            mrp: Ring::with_capacity(w),
            raw: Ring::with_capacity(w),
            next: 0,
            ready: 0,
            finishing: false,
        }
    }

    /// Half window h (the latency in samples).
    #[must_use]
    pub fn half(&self) -> usize {
        self.sg.half()
    }

    /// Pushes a calibrated increment; its filtered value comes out of [`IncrementFilter::next_filtered`].
    pub fn push(&mut self, raw: Vec3) {
        self.mrp.slide(mrp_of_rotvec(raw));
        self.raw.slide(raw);
        let (total, w, h) = (self.mrp.pushed(), self.sg.window() as u64, self.sg.half() as u64);
        self.ready = if w == 1 {
            total
        } else if total >= w {
            total - h
        } else {
            0
        };
    }

    /// The end of a stretch: the last samples come out with the edge rows of the last window.
    pub fn finish(&mut self) {
        self.finishing = true;
        self.ready = self.mrp.pushed();
    }

    /// Forgets everything (a restart after a long gap).
    pub fn restart(&mut self) {
        self.mrp.restart();
        self.raw.restart();
        self.next = 0;
        self.ready = 0;
        self.finishing = false;
    }

    /// The next filtered increment, in sample order, once it can be computed.
    pub fn next_filtered(&mut self) -> Option<Filtered> {
        if self.next >= self.ready {
            return None;
        }
        let s = self.next;
        let f = self.filtered_at(s);
        self.next += 1;
        let raw = self.raw.get_abs(s).copied().unwrap_or(f);
        Some(Filtered { filtered: f, integrated: if self.sg_in_integration { f } else { raw } })
    }

    fn filtered_at(&self, s: u64) -> Vec3 {
        let total = self.mrp.pushed();
        let (w, h) = (self.sg.window() as u64, self.sg.half() as u64);
        if w == 1 {
            return self.raw.get_abs(s).copied().unwrap_or([0.0; 3]);
        }
        if total < w {
            return rotvec_of_mrp(self.mrp.get_abs(s).copied().unwrap_or([0.0; 3]));
        }
        if self.finishing && s + h >= total {
            return self.sg_eval(total - w, (s - (total - w)) as usize);
        }
        if s < h {
            return self.sg_eval(0, s as usize);
        }
        self.sg_eval(s - h, h as usize)
    }

    /// SG of the MRP window starting at sample `first`, evaluated at window sample `pos`.
    fn sg_eval(&self, first: u64, pos: usize) -> Vec3 {
        let w = self.sg.window();
        let row = self.sg.row(pos);
        let mut acc = [0.0; 3];
        for (j, c) in row.iter().enumerate().take(w) {
            let v = self.mrp.get_abs(first + j as u64).copied().unwrap_or([0.0; 3]);
            acc = vec3::axpy(acc, *c, v);
        }
        rotvec_of_mrp(acc)
    }
}
