//! Front-end stage: each gyro increment is checked (finite and below [`MAX_INCREMENT_RAD`], else the
//! caller holds the previous one), screened for spikes and saturation ([`crate::screen`]) and
//! corrected with the calibration `S^Δᵀ i/(1 − m)` ([`IncrementCorrector`], eq. (1) inverted), then
//! kept in a window that the rate and the integration stages read by absolute sample index.

use crate::calibration::{GyroCalibration, IncrementCorrector};
use crate::math::{vec3, Vec3};
use crate::ring::Ring;
use crate::screen::{Screen, ScreenConfig};
use crate::sins::config::{MAX_INCREMENT_RAD, MAX_SG_WINDOW};

/// What the front end made of one increment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Checked {
    /// The calibrated increment to use, or None (not finite or not physical: hold the previous one).
    pub raw: Option<Vec3>,
    /// A spike, replaced by the line through its predecessors ([`crate::screen`]).
    pub spike: bool,
    /// The gyro is saturated.
    pub saturated: bool,
}

/// Increments held: the rate window on both sides of a node plus the integration's look-around.
pub const INCREMENT_CAPACITY: usize = 2 * MAX_SG_WINDOW + 16;

/// The front end: calibration and the window of calibrated increments.
#[derive(Clone, Debug)]
pub struct Front {
    corrector: IncrementCorrector,
    screen: Screen,
    increments: Ring<Vec3, INCREMENT_CAPACITY>,
    last_raw: Vec3,
}

impl Front {
    /// A front end applying calibration `cal` after the screen `screen`.
    #[must_use]
    pub fn new(cal: &GyroCalibration, screen: ScreenConfig) -> Self {
        Self {
            corrector: IncrementCorrector::new(cal),
            screen: Screen::new(screen),
            increments: Ring::new(),
            last_raw: [0.0; 3],
        }
    }

    /// Checks, screens and calibrates one gyro-axes increment.
    pub fn check(&mut self, dtheta_g_rad: Vec3) -> Checked {
        if !(vec3::is_finite(dtheta_g_rad) && vec3::norm(dtheta_g_rad) <= MAX_INCREMENT_RAD) {
            return Checked { raw: None, spike: false, saturated: false };
        }
        let s = self.screen.check(dtheta_g_rad);
        Checked { raw: Some(self.corrector.apply(s.increment)), spike: s.spike, saturated: s.saturated }
    }

    /// The last calibrated increment (what a missing or bad sample is replaced by: rate hold).
    #[must_use]
    pub fn last_raw(&self) -> Vec3 {
        self.last_raw
    }

    /// Keeps a calibrated increment (sample number [`Front::count`] before the call).
    pub fn push(&mut self, raw: Vec3) {
        self.last_raw = raw;
        self.increments.slide(raw);
    }

    /// Samples pushed since the last restart.
    #[must_use]
    pub fn count(&self) -> u64 {
        self.increments.pushed()
    }

    /// The calibrated increment of sample `s` (zero once it left the window, or before it arrived).
    #[must_use]
    pub fn increment(&self, s: u64) -> Vec3 {
        self.increments.get_abs(s).copied().unwrap_or([0.0; 3])
    }

    /// Forgets the window (a restart after a long gap); the last increment is kept for rate hold.
    pub fn restart(&mut self) {
        self.increments.restart();
        self.screen.restart();
    }
}
