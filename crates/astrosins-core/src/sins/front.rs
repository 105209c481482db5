//! Front-end stage (paper §4): calibration of each increment, its MRP form, and the Savitzky–Golay
//! filter over a sliding window of MRP increments.
//!
//! Per gyro sample: the increment is screened (finite and below [`MAX_INCREMENT_RAD`], else the
//! caller holds the previous one), corrected with the calibration `S^Δᵀ i/(1 − m)`
//! ([`IncrementCorrector`]), turned into its MRP σ_s = tan(|i|/4)·e and pushed into the window.
//! Filtered increments come out in sample order through [`Front::next_filtered`]:
//! - smoothed mode: the centred fit (row h of the window; zero phase, h samples of latency), the
//!   first h samples from the first window's own rows, the last h at [`Front::finish`];
//! - real time: the end-point fit of the last `window` samples (causal), raw until the window fills.
//!
//! Each filtered increment travels with the raw increment of the same sample (what the attitude
//! integrates unless `sg_in_integration`).

use crate::calibration::{GyroCalibration, IncrementCorrector};
use crate::filter::savgol::{self, SavGol, SavGolError, MAX_WINDOW};
use crate::math::{vec3, Vec3};
use crate::ring::Ring;
use crate::sins::config::{Mode, MAX_INCREMENT_RAD};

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

/// The front end.
#[derive(Clone, Debug)]
pub struct Front {
    corrector: IncrementCorrector,
    sg: SavGol,
    mode: Mode,
    sg_in_integration: bool,
    /// MRP increments of the last `window` samples.
    mrp: Ring<Vec3, MAX_WINDOW>,
    /// The same samples as calibrated rotation vectors.
    raw: Ring<Vec3, MAX_WINDOW>,
    /// Next sample index to come out filtered.
    next: u64,
    /// Samples whose filtered value may come out (set on push and at the end).
    ready: u64,
    finishing: bool,
    last_raw: Vec3,
    /// Causal SG row evaluated half a sample after the newest increment's centre (real-time rate).
    rt_rate_row: [f64; MAX_WINDOW],
}

impl Front {
    /// A front end with a validated SG filter.
    ///
    /// # Errors
    /// The SG coefficients of the real-time rate cannot be formed.
    pub fn new(cal: &GyroCalibration, sg: SavGol, mode: Mode, sg_in_integration: bool) -> Result<Self, SavGolError> {
        let w = sg.window();
        let rt_rate_row = savgol::coefficients_at(w, sg.order(), 0, w as f64 - 0.5)?;
        Ok(Self {
            corrector: IncrementCorrector::new(cal),
            sg,
            mode,
            sg_in_integration,
            mrp: Ring::with_capacity(w),
            raw: Ring::with_capacity(w),
            next: 0,
            ready: 0,
            finishing: false,
            last_raw: [0.0; 3],
            rt_rate_row,
        })
    }

    /// Half window h (the smoothed mode's latency in samples).
    #[must_use]
    pub fn half(&self) -> usize {
        self.sg.half()
    }

    /// Samples pushed since the last restart.
    #[must_use]
    pub fn count(&self) -> u64 {
        self.mrp.pushed()
    }

    /// The last calibrated increment (what a missing or bad sample is replaced by: rate hold).
    #[must_use]
    pub fn last_raw(&self) -> Vec3 {
        self.last_raw
    }

    /// The calibrated increment, or None when it is not finite or not physical.
    #[must_use]
    pub fn screen(&self, dtheta_g_rad: Vec3) -> Option<Vec3> {
        (vec3::is_finite(dtheta_g_rad) && vec3::norm(dtheta_g_rad) <= MAX_INCREMENT_RAD)
            .then(|| self.corrector.apply(dtheta_g_rad))
    }

    /// Pushes a calibrated increment; its filtered values come out of [`Front::next_filtered`].
    pub fn push(&mut self, raw: Vec3) {
        self.last_raw = raw;
        self.mrp.slide(mrp_of_rotvec(raw));
        self.raw.slide(raw);
        let (total, w, h) = (self.mrp.pushed(), self.sg.window() as u64, self.sg.half() as u64);
        self.ready = match self.mode {
            _ if w == 1 => total,
            Mode::Smoothed if total >= w => total - h,
            Mode::Smoothed => 0,
            Mode::RealTime => total,
        };
    }

    /// The end of the stream (or of a stretch before a restart): the last samples come out with the
    /// edge rows of the last window (smoothed mode), or unfiltered when fewer than a window arrived.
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
        match self.mode {
            Mode::Smoothed if total < w => rotvec_of_mrp(self.mrp.get_abs(s).copied().unwrap_or([0.0; 3])),
            Mode::Smoothed if self.finishing && s + h >= total => self.sg_eval(total - w, (s - (total - w)) as usize),
            Mode::Smoothed if s < h => self.sg_eval(0, s as usize),
            Mode::Smoothed => self.sg_eval(s - h, h as usize),
            Mode::RealTime if s + 1 >= w => self.sg_eval(s + 1 - w, w as usize - 1),
            Mode::RealTime => self.raw.get_abs(s).copied().unwrap_or([0.0; 3]),
        }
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

    /// Real time: the SG fit of the last `window` increments at x0 = window − ½, as a rate step
    /// [rad per Tq] (the last raw increment until the window fills).
    #[must_use]
    pub fn causal_rate_increment(&self) -> Vec3 {
        let w = self.sg.window() as u64;
        let total = self.mrp.pushed();
        if total < w {
            return self.last_raw;
        }
        let first = total - w;
        let mut acc = [0.0; 3];
        for (j, c) in self.rt_rate_row.iter().enumerate().take(w as usize) {
            let v = self.mrp.get_abs(first + j as u64).copied().unwrap_or([0.0; 3]);
            acc = vec3::axpy(acc, *c, v);
        }
        rotvec_of_mrp(acc)
    }
}
