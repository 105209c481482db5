//! Screening of the gyro increments before the calibration uses them: the estimators' increment
//! screen ([`astrosins_core::screen`]) over the whole pass.
//!
//! * **Spikes** (an increment ×1000) are replaced by the line through their predecessors, as in the
//!   estimators: one spike propagated into the gyro attitude shifts every later rate sample's window
//!   that holds it, and the least squares take it for a scale or misalignment error.
//! * **Saturation** (a flat top, or a rate at the limit): the gyro rate there is not the body's, so
//!   every AS-instant rate sample whose Savitzky–Golay window (±h AS periods) holds a saturated
//!   increment is left out of the fit (else a clipped 5 °/s slew reads as a 30 % scale error).
//!
//! * **Star jumps** (a misidentified stretch, a gross outlier): a rate sample whose window holds a
//!   step of the star attitude against the gyro — the residual of consecutive samples beyond
//!   [`JUMP_FACTOR`] × its median and [`JUMP_MIN_RAD`] — is left out too (a 20° step in a window reads
//!   as a 100 °/s rate and no least squares survives it). A constant wrong attitude over a stretch does
//!   not matter otherwise: the rates come from rotations within each window.
//!
//! The screen needs the increment noise: it is estimated from the data, `σ_i = 1.4826 ·
//! median|i_{s+1} − 2i_s + i_{s−1}| / √6` over the axes (the second difference of white increments
//! has variance 6σ_i²; the motion's share, ω̈·Tq³, is far below it), so flat tops are recognised on any
//! gyro. The body's largest angular acceleration is the estimators' default
//! ([`astrosins_core::screen::DEFAULT_MAX_ANGULAR_ACCEL_RAD_S2`]); the rate limit is not known here.

use super::RateSeries;
use crate::star_noise::GyroTrack;
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::{Quat, Vec3};
use astrosins_core::screen::{config_for, Screen, DEFAULT_MAX_ANGULAR_ACCEL_RAD_S2};

/// MAD → σ for Gaussian data.
const MAD_TO_SIGMA: f64 = 1.4826;
/// A star residual beyond this multiple of the median residual is a jump …
pub const JUMP_FACTOR: f64 = 50.0;
/// … if also beyond this [rad] (20″: far above any tracker's noise over one period, far below a
/// misidentification).
pub const JUMP_MIN_RAD: f64 = 1e-4;

/// What the screen did to a pass.
#[derive(Clone, Debug, PartialEq)]
pub struct Screened {
    /// The increments to use (spikes replaced).
    pub dtheta_g_rad: Vec<Vec3>,
    /// Spikes replaced.
    pub spikes: usize,
    /// The time tags of the saturated increments (end of their interval).
    pub saturated_t: Vec<f64>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

/// The increment noise σ_i [rad] from the second differences (module doc).
fn increment_sigma(d: &[Vec3]) -> f64 {
    let dev: Vec<f64> =
        d.windows(3).flat_map(|w| (0..3).map(move |a| (w[2][a] - 2.0 * w[1][a] + w[0][a]).abs())).collect();
    MAD_TO_SIGMA * median(dev) / 6f64.sqrt()
}

/// Screens the increments `dtheta_g_rad` closing at `gyro_t`, period `tq_s` (module doc).
#[must_use]
pub fn screen_increments(gyro_t: &[f64], dtheta_g_rad: &[Vec3], tq_s: f64) -> Screened {
    let sigma = increment_sigma(dtheta_g_rad);
    let cfg = config_for(tq_s, sigma / tq_s.sqrt(), DEFAULT_MAX_ANGULAR_ACCEL_RAD_S2, f64::INFINITY);
    let mut screen = Screen::new(cfg);
    let mut out = Screened { dtheta_g_rad: Vec::with_capacity(dtheta_g_rad.len()), spikes: 0, saturated_t: vec![] };
    for (s, d) in dtheta_g_rad.iter().enumerate() {
        let r = screen.check(*d);
        out.spikes += usize::from(r.spike);
        if r.saturated {
            // A flat top recognised late began `saturated_before` increments earlier.
            let from = s.saturating_sub(r.saturated_before as usize);
            out.saturated_t.extend(gyro_t.get(from..=s).unwrap_or_default().iter().copied());
        }
        out.dtheta_g_rad.push(r.increment);
    }
    out.saturated_t.sort_by(f64::total_cmp);
    out.saturated_t.dedup();
    out
}

/// The rate samples whose window (±`half_span_s` about the centre) holds no saturated increment,
/// and how many were left out.
#[must_use]
pub fn without_saturation(rates: &RateSeries, saturated_t: &[f64], half_span_s: f64) -> (RateSeries, usize) {
    if saturated_t.is_empty() {
        return (rates.clone(), 0);
    }
    let mut keep = RateSeries { t: vec![], omega_a: vec![], omega_g: vec![], to_s: rates.to_s, tq_s: rates.tq_s };
    let mut dropped = 0;
    for ((t, a), g) in rates.t.iter().zip(&rates.omega_a).zip(&rates.omega_g) {
        // The first saturated increment ending after the window's start (its interval reaches in).
        let i = saturated_t.partition_point(|x| *x < t - half_span_s);
        let hit = saturated_t.get(i).is_some_and(|x| *x <= t + half_span_s + rates.tq_s);
        if hit {
            dropped += 1;
        } else {
            keep.t.push(*t);
            keep.omega_a.push(*a);
            keep.omega_g.push(*g);
        }
    }
    (keep, dropped)
}

/// The instants (midpoints of consecutive valid samples) where the star attitude jumps against the
/// gyro-propagated rotation (module doc), for the `dtheta_g_rad` already screened.
#[must_use]
pub fn star_jumps(
    gyro_t: &[f64],
    dtheta_g_rad: &[Vec3],
    star_t: &[f64],
    star_q: &[Quat],
    valid: Option<&[bool]>,
) -> Vec<f64> {
    let Some(track) = GyroTrack::new(gyro_t, dtheta_g_rad, &GyroCalibration::IDENTITY) else { return vec![] };
    let idx: Vec<usize> = (0..star_t.len().min(star_q.len()))
        .filter(|&i| valid.is_none_or(|v| v.get(i).copied().unwrap_or(false)) && star_q[i].is_finite())
        .collect();
    let mut pairs = Vec::with_capacity(idx.len());
    for w in idx.windows(2) {
        let (a, b) = (w[0], w[1]);
        if let Some(r) = track.between(star_t[a], star_t[b]) {
            let e = star_q[a].mul(&r).conj_mul(&star_q[b]).canonical().to_rotvec();
            pairs.push((0.5 * (star_t[a] + star_t[b]), astrosins_core::math::vec3::norm(e)));
        }
    }
    let med = median(pairs.iter().map(|p| p.1).collect());
    let bound = (JUMP_FACTOR * med).max(JUMP_MIN_RAD);
    pairs.into_iter().filter(|p| p.1 > bound).map(|p| p.0).collect()
}
