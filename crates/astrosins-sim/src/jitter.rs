//! Body-rate jitter: a sum of tones (reaction-wheel imbalance, solar-array and structural modes)
//! added to the plan's rate in body axes, ω(t) = ω_plan(t) + Σ_j a_j sin(2π f_j t + φ_j) e_j
//! (docs/scenario.md, `[[jitter]]`). C^∞, so the gyro quadrature and the truth integration keep
//! their order; the truth's Magnus steps are shortened to at most 1/64 of the fastest tone's period
//! ([`truth_substeps`]).

use crate::error::ScenarioError;
use astrosins_core::math::{vec3, Vec3, RAD_PER_ARCSEC, RAD_PER_DEG};
use serde::Deserialize;

/// Magnus steps of the truth per period of the fastest tone.
pub const TRUTH_STEPS_PER_JITTER_PERIOD: f64 = 64.0;

/// One tone: ω_j(t) = `rate_amplitude_rad_s` · sin(2π·`frequency_hz`·t + `phase_rad`) · `axis`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JitterTone {
    /// Amplitude of the rate, rad/s (the attitude amplitude is this / (2π f)).
    pub rate_amplitude_rad_s: f64,
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Phase at t = 0, rad.
    pub phase_rad: f64,
    /// Unit body axis.
    pub axis: Vec3,
}

impl JitterTone {
    /// The tone's rate at t, rad/s.
    #[inline]
    pub fn omega(&self, t: f64) -> Vec3 {
        let a =
            self.rate_amplitude_rad_s * (2.0 * core::f64::consts::PI * self.frequency_hz * t + self.phase_rad).sin();
        vec3::scale(self.axis, a)
    }

    /// Attitude amplitude of the tone, rad.
    pub fn angle_amplitude_rad(&self) -> f64 {
        self.rate_amplitude_rad_s / (2.0 * core::f64::consts::PI * self.frequency_hz)
    }
}

/// A `[[jitter]]` table of a scenario file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawJitter {
    name: Option<String>,
    rate_amplitude_arcsec_s: Option<f64>,
    angle_amplitude_arcsec: Option<f64>,
    frequency_hz: f64,
    phase_deg: Option<f64>,
    axis: [f64; 3],
}

/// Validates the tones (errors name `jitter[i].<key>`); `tq_s` sets the Nyquist limit.
pub(crate) fn tones(raw: &[RawJitter], tq_s: f64) -> Result<Vec<JitterTone>, ScenarioError> {
    let nyquist = 0.5 / tq_s;
    raw.iter()
        .enumerate()
        .map(|(i, r)| {
            let k = |name: &str| format!("jitter[{i}].{name}");
            let f = r.frequency_hz;
            if !(f.is_finite() && f > 0.0 && f <= nyquist) {
                return Err(ScenarioError::new(
                    k("frequency_hz"),
                    format!("must be in (0, {nyquist}] Hz (the gyro's Nyquist frequency), got {f}"),
                ));
            }
            let w = 2.0 * core::f64::consts::PI * f;
            let rate = match (r.rate_amplitude_arcsec_s, r.angle_amplitude_arcsec) {
                (Some(_), Some(_)) | (None, None) => {
                    return Err(ScenarioError::new(
                        k("rate_amplitude_arcsec_s"),
                        "give exactly one of rate_amplitude_arcsec_s and angle_amplitude_arcsec",
                    ))
                }
                (Some(a), None) => amplitude(&k("rate_amplitude_arcsec_s"), a)? * RAD_PER_ARCSEC,
                (None, Some(a)) => amplitude(&k("angle_amplitude_arcsec"), a)? * RAD_PER_ARCSEC * w,
            };
            let phase = r.phase_deg.unwrap_or(0.0);
            if !phase.is_finite() {
                return Err(ScenarioError::new(k("phase_deg"), format!("must be a finite number, got {phase}")));
            }
            let n = vec3::norm(r.axis);
            if !(vec3::is_finite(r.axis) && n > 0.0) {
                return Err(ScenarioError::new(k("axis"), "must be a finite non-zero vector"));
            }
            let _ = &r.name;
            Ok(JitterTone {
                rate_amplitude_rad_s: rate,
                frequency_hz: f,
                phase_rad: phase * RAD_PER_DEG,
                axis: vec3::scale(r.axis, 1.0 / n),
            })
        })
        .collect()
}

fn amplitude(key: &str, a: f64) -> Result<f64, ScenarioError> {
    if a.is_finite() && a >= 0.0 {
        Ok(a)
    } else {
        Err(ScenarioError::new(key, format!("must be ≥ 0 and finite, got {a}")))
    }
}

/// Magnus steps per Tq for the truth: the scenario's `substeps_per_tq`, raised so that no step is
/// longer than 1/[`TRUTH_STEPS_PER_JITTER_PERIOD`] of the fastest tone's period.
pub fn truth_substeps(substeps_per_tq: u32, tq_s: f64, max_jitter_hz: f64) -> u32 {
    let need = (TRUTH_STEPS_PER_JITTER_PERIOD * max_jitter_hz * tq_s).ceil();
    substeps_per_tq.max(need as u32)
}
