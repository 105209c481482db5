//! Truth motion: the body rate ω(t) (body axes, rad/s) of an agile satellite as a sequence of
//! segments — routes (imaging scans, |ω| ≤ 0.5 °/s) and rotational maneuvers (spatial slews with a
//! variable ω direction, |ω| up to ≈5 °/s) — joined so that ω, ω̇ and ω̈ are continuous.
//!
//! Construction (all analytic, a few flops and at most three sin/cos per evaluation):
//!
//! ```text
//! ω(t) = Σ_routes φ_j(t) f_j(t) + Σ_maneuvers p_j(t)
//! φ_j(t) = S_{j−1}(t) · (1 − S_j(t))          partition of unity over the segments
//! S_j(t) = s((t − w_j)/τ),  s(x) = 10x³ − 15x⁴ + 6x⁵ (C² smoothstep, clamped to [0, 1])
//! p_j(t) = ω_peak · β(u) · e(u),  β(u) = 64 u³ (1 − u)³,  u = (t − t0)/(t1 − t0) ∈ [0, 1]
//! ```
//!
//! The blend window [w_j, w_j + τ] of the join j lies inside the maneuver when one side is a
//! maneuver (the transitions belong to the maneuvers, so a route never exceeds its own rate law),
//! and is centred on the join otherwise. β vanishes with its first two derivatives at both ends, so a
//! maneuver starts and ends on the neighbouring routes' rates; e(u) is the unit vector that turns
//! uniformly (great-circle interpolation) from `axis_start` to `axis_end`.

use crate::error::ScenarioError;
use crate::jitter::JitterTone;
use astrosins_core::math::{vec3, Vec3};

/// Route (|ω| ≤ 0.5 °/s: imaging) or rotational maneuver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SegmentKind {
    /// An imaging route, |ω| ≤ [`MAX_ROUTE_RATE_RAD_S`].
    Route,
    /// A rotational maneuver (spatial slew).
    Maneuver,
}

impl SegmentKind {
    /// `"route"` or `"maneuver"`.
    pub fn as_str(&self) -> &'static str {
        match self {
            SegmentKind::Route => "route",
            SegmentKind::Maneuver => "maneuver",
        }
    }
}

/// The largest body rate of a route, 0.5 °/s (the paper, §1), rad/s.
pub const MAX_ROUTE_RATE_RAD_S: f64 = 0.5 * astrosins_core::math::RAD_PER_DEG;

/// The analytic rate law of one segment (rad/s, rad, s; `u` = time since the segment start).
#[derive(Debug, Clone, PartialEq)]
pub enum MotionLaw {
    /// Constant-rate strip: ω = `rate`.
    Strip {
        /// Body rate, rad/s.
        rate: Vec3,
    },
    /// Rate-modulated scan: ω = `rate` + `amplitude`·sin(`angular_frequency`·u + `phase`).
    ModulatedScan {
        /// Mean body rate, rad/s.
        rate: Vec3,
        /// Modulation amplitude (per axis), rad/s.
        amplitude: Vec3,
        /// 2π / period, rad/s.
        angular_frequency: f64,
        /// Phase at the segment start, rad.
        phase: f64,
    },
    /// Scan whose rate direction turns slowly: ω = R(`axis`, `turn_rate`·u) `rate` (Rodrigues'
    /// rotation formula), |ω| = |`rate`|.
    TurningScan {
        /// Body rate at the segment start, rad/s.
        rate: Vec3,
        /// Unit axis about which the rate vector turns (body).
        axis: Vec3,
        /// Turning rate of the ω direction, rad/s.
        turn_rate: f64,
    },
    /// Spatial slew: p = `peak`·β(u)·e(u), e turning from `axis_start` to `axis_end` (unit vectors).
    Slew {
        /// Largest |ω| of the slew term (reached at mid-segment), rad/s.
        peak: f64,
        /// Unit rate direction at the start.
        axis_start: Vec3,
        /// Unit rate direction at the end.
        axis_end: Vec3,
    },
}

impl MotionLaw {
    /// The kind of segment this law makes.
    pub fn kind(&self) -> SegmentKind {
        match self {
            MotionLaw::Slew { .. } => SegmentKind::Maneuver,
            _ => SegmentKind::Route,
        }
    }
}

/// One segment of the motion plan on [t0, t1).
#[derive(Debug, Clone, PartialEq)]
pub struct MotionSegment {
    /// Name in the plan (`M1`, `RM1`, ...).
    pub name: String,
    /// Start, s.
    pub t0: f64,
    /// End, s.
    pub t1: f64,
    /// Rate law.
    pub law: MotionLaw,
}

impl MotionSegment {
    /// Route or maneuver.
    pub fn kind(&self) -> SegmentKind {
        self.law.kind()
    }
}

/// C² quintic smoothstep s(x) = 10x³ − 15x⁴ + 6x⁵ on [0, 1], 0 below, 1 above.
#[inline]
fn smoothstep(x: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else if x >= 1.0 {
        1.0
    } else {
        x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
    }
}

/// Rodrigues' rotation of v about the unit axis k by the angle θ.
#[inline]
fn rotate_about(v: Vec3, k: Vec3, theta: f64) -> Vec3 {
    let (s, c) = theta.sin_cos();
    let kxv = vec3::cross(k, v);
    let kdv = vec3::dot(k, v);
    vec3::add(vec3::add(vec3::scale(v, c), vec3::scale(kxv, s)), vec3::scale(k, kdv * (1.0 - c)))
}

/// The motion plan: segments, blend windows and ω(t).
#[derive(Debug, Clone)]
pub struct Motion {
    segments: Vec<MotionSegment>,
    /// Jitter tones added to the plan's rate.
    jitter: Vec<JitterTone>,
    blend_s: f64,
    /// Start w_j of the blend window of join j (between segments j and j + 1).
    window_start: Vec<f64>,
    /// Sorted points where ω is only C² (joins and window edges).
    breakpoints: Vec<f64>,
    /// Per segment: angle θ between a slew's axes and 1/sin θ (0 when the axes coincide).
    slew_geom: Vec<(f64, f64)>,
}

/// Relative tolerance on time tags given in the scenario (joins must agree to this many seconds).
const TIME_TOL_S: f64 = 1e-9;

impl Motion {
    /// Builds the plan; the segments must tile [0, T] without gap or overlap and every blend window
    /// (width `blend_s`) must fit in its segments. Errors name the key (`segment[i].t0_s`, ...).
    pub fn new(segments: Vec<MotionSegment>, blend_s: f64) -> Result<Self, ScenarioError> {
        if segments.is_empty() {
            return Err(ScenarioError::new("segment", "at least one [[segment]] is required"));
        }
        if !(blend_s.is_finite() && blend_s > 0.0) {
            return Err(ScenarioError::new(
                "truth.blend_s",
                format!("must be a positive number of seconds, got {blend_s}"),
            ));
        }
        for (i, s) in segments.iter().enumerate() {
            if !(s.t0.is_finite() && s.t1.is_finite()) {
                return Err(ScenarioError::new(format!("segment[{i}].t0_s"), "times must be finite"));
            }
            if s.t1 <= s.t0 {
                return Err(ScenarioError::new(
                    format!("segment[{i}].t1_s"),
                    format!("t1_s = {} must exceed t0_s = {}", s.t1, s.t0),
                ));
            }
            let expected = if i == 0 { 0.0 } else { segments[i - 1].t1 };
            if (s.t0 - expected).abs() > TIME_TOL_S {
                let what = if i == 0 {
                    "the first segment must start at t0_s = 0".to_string()
                } else if s.t0 > expected {
                    format!("gap: segment[{}] ends at {expected} s but this one starts at {} s", i - 1, s.t0)
                } else {
                    format!("overlap: segment[{}] ends at {expected} s but this one starts at {} s", i - 1, s.t0)
                };
                return Err(ScenarioError::new(format!("segment[{i}].t0_s"), what));
            }
        }
        // Blend windows: inside the maneuver when one side is a maneuver, centred otherwise.
        let n = segments.len();
        let mut window_start = Vec::with_capacity(n.saturating_sub(1));
        // Time each segment gives to windows (for the fit check).
        let mut used = vec![0.0_f64; n];
        for j in 0..n.saturating_sub(1) {
            let b = segments[j].t1;
            let (k0, k1) = (segments[j].kind(), segments[j + 1].kind());
            let w = match (k0, k1) {
                (SegmentKind::Maneuver, SegmentKind::Route) => {
                    used[j] += blend_s;
                    b - blend_s
                }
                (SegmentKind::Route, SegmentKind::Maneuver) => {
                    used[j + 1] += blend_s;
                    b
                }
                _ => {
                    used[j] += 0.5 * blend_s;
                    used[j + 1] += 0.5 * blend_s;
                    b - 0.5 * blend_s
                }
            };
            window_start.push(w);
        }
        for (i, s) in segments.iter().enumerate() {
            if used[i] > (s.t1 - s.t0) + TIME_TOL_S {
                return Err(ScenarioError::new(
                    "truth.blend_s",
                    format!(
                        "blend windows of {blend_s} s do not fit in segment[{i}] ({}, {} s long): shorten blend_s or lengthen the segment",
                        s.name,
                        s.t1 - s.t0
                    ),
                ));
            }
        }
        let mut breakpoints: Vec<f64> = segments.iter().flat_map(|s| [s.t0, s.t1]).collect();
        for w in &window_start {
            breakpoints.push(*w);
            breakpoints.push(*w + blend_s);
        }
        breakpoints.sort_by(f64::total_cmp);
        breakpoints.dedup_by(|a, b| (*a - *b).abs() <= TIME_TOL_S);
        let slew_geom = segments
            .iter()
            .map(|s| match &s.law {
                MotionLaw::Slew { axis_start, axis_end, .. } => {
                    let theta = vec3::dot(*axis_start, *axis_end).clamp(-1.0, 1.0).acos();
                    if theta < 1e-9 {
                        (0.0, 0.0)
                    } else {
                        (theta, 1.0 / theta.sin())
                    }
                }
                _ => (0.0, 0.0),
            })
            .collect();
        Ok(Self { segments, jitter: Vec::new(), blend_s, window_start, breakpoints, slew_geom })
    }

    /// The same plan with body-rate jitter tones added to ω(t).
    pub fn with_jitter(mut self, tones: Vec<JitterTone>) -> Self {
        self.jitter = tones;
        self
    }

    /// The jitter tones.
    pub fn jitter(&self) -> &[JitterTone] {
        &self.jitter
    }

    /// The highest jitter frequency, Hz (0 without jitter).
    pub fn max_jitter_hz(&self) -> f64 {
        self.jitter.iter().map(|j| j.frequency_hz).fold(0.0, f64::max)
    }

    /// The segments of the plan.
    pub fn segments(&self) -> &[MotionSegment] {
        &self.segments
    }

    /// Width of the blend windows, s.
    pub fn blend_s(&self) -> f64 {
        self.blend_s
    }

    /// End of the plan T, s.
    pub fn duration(&self) -> f64 {
        self.segments.last().map_or(0.0, |s| s.t1)
    }

    /// Sorted instants where ω is only C² (segment joins and blend-window edges): quadrature and
    /// integration split their steps there.
    pub fn breakpoints(&self) -> &[f64] {
        &self.breakpoints
    }

    /// Index of the segment that holds t ([t0, t1); the last one holds its end; clamped outside).
    #[inline]
    pub fn segment_index(&self, t: f64) -> usize {
        let i = self.segments.partition_point(|s| s.t1 <= t);
        i.min(self.segments.len() - 1)
    }

    /// Blend S_j(t) of the join j (0 before its window, 1 after).
    #[inline]
    fn step(&self, j: usize, t: f64) -> f64 {
        smoothstep((t - self.window_start[j]) / self.blend_s)
    }

    /// Partition-of-unity weight φ_j(t) of segment j.
    #[inline]
    fn weight(&self, j: usize, t: f64) -> f64 {
        let s_in = if j == 0 { 1.0 } else { self.step(j - 1, t) };
        let s_out = if j + 1 == self.segments.len() { 0.0 } else { self.step(j, t) };
        s_in * (1.0 - s_out)
    }

    /// The rate law of segment j at t (routes: extended analytically beyond their interval).
    #[inline]
    fn law(&self, j: usize, t: f64) -> Vec3 {
        let s = &self.segments[j];
        let u = t - s.t0;
        match &s.law {
            MotionLaw::Strip { rate } => *rate,
            MotionLaw::ModulatedScan { rate, amplitude, angular_frequency, phase } => {
                vec3::axpy(*rate, (angular_frequency * u + phase).sin(), *amplitude)
            }
            MotionLaw::TurningScan { rate, axis, turn_rate } => rotate_about(*rate, *axis, turn_rate * u),
            MotionLaw::Slew { peak, axis_start, axis_end } => {
                let x = u / (s.t1 - s.t0);
                if !(0.0..=1.0).contains(&x) {
                    return vec3::ZERO;
                }
                let y = x * (1.0 - x);
                let beta = 64.0 * y * y * y;
                // Great-circle interpolation of the direction (angle θ between the axes).
                let (theta, inv_sin) = self.slew_geom[j];
                let e = if theta == 0.0 {
                    *axis_start
                } else {
                    vec3::add(
                        vec3::scale(*axis_start, ((1.0 - x) * theta).sin() * inv_sin),
                        vec3::scale(*axis_end, (x * theta).sin() * inv_sin),
                    )
                };
                vec3::scale(e, peak * beta)
            }
        }
    }

    /// True body rate ω(t) in body axes, rad/s: the plan's rate plus the jitter tones.
    #[inline]
    pub fn omega(&self, t: f64) -> Vec3 {
        let mut w = self.plan_omega(t);
        for j in &self.jitter {
            w = vec3::add(w, j.omega(t));
        }
        w
    }

    /// The plan's rate (segments only, without jitter), rad/s.
    #[inline]
    pub fn plan_omega(&self, t: f64) -> Vec3 {
        let i = self.segment_index(t);
        let lo = i.saturating_sub(1);
        let hi = (i + 1).min(self.segments.len() - 1);
        let mut w = vec3::ZERO;
        for j in lo..=hi {
            match self.segments[j].kind() {
                SegmentKind::Route => {
                    let phi = self.weight(j, t);
                    if phi != 0.0 {
                        w = vec3::axpy(w, phi, self.law(j, t));
                    }
                }
                SegmentKind::Maneuver => {
                    if j == i {
                        w = vec3::add(w, self.law(j, t));
                    }
                }
            }
        }
        w
    }

    /// Largest |ω| of the plan (without jitter) over [t0, t1] sampled every `dt` s (and at t1), rad/s.
    pub fn max_rate(&self, t0: f64, t1: f64, dt: f64) -> f64 {
        let n = ((t1 - t0) / dt).ceil().max(1.0) as usize;
        (0..=n)
            .map(|k| {
                let t = if k == n { t1 } else { t0 + k as f64 * dt };
                vec3::norm(self.plan_omega(t))
            })
            .fold(0.0, f64::max)
    }
}
