//! Synthetic telemetry from an analytic motion, for tests and benchmarks that must not depend on
//! the simulator crate (and as an independent truth for it).
//!
//! Motion: `Λ(t) = Λ_z(θ1(t)) ∘ Λ_y(θ2(t)) ∘ Λ_x(θ3(t))` (elementary rotations about body z, y, x,
//! applied on the right as in DESIGN.md §2). With `Λ̇ = ½ Λ ∘ ω` the body rate is exact:
//! `ω = θ̇1 C(Λ_yΛ_x)ᵀ e_z + θ̇2 C(Λ_x)ᵀ e_y + θ̇3 e_x`. Each angle rate is a slowly varying route
//! rate plus C²-smooth `sin⁴` bumps (the maneuvers), all integrated analytically.
//! Sensors (paper eq. 1): `ω^g_m = (1 − m) S^Δ (ω − b^g)`, increments over `(t − Tq, t]` by
//! 4-point Gauss–Legendre quadrature on two halves of each interval (exact to degree 7 per half),
//! plus white noise per increment; AS quaternions `Λ_m = Λ ∘ exp(n)`, n white per axis.
//! S^Δ is built here by Rodrigues' formula element by element ([`s_delta_rodrigues`]), not with
//! the core's `GyroCalibration::s_delta` or `Quat::to_dcm` that the estimators use: a transposed
//! matrix or a sign error there does not cancel against the data.

use super::noise_model::RateNoise;
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::{mat3, vec3, Mat3, Quat, Vec3, RAD_PER_ARCSEC, RAD_PER_DEG};
use std::f64::consts::PI;

/// `S^Δ = C(Λ^Δ)ᵀ` of the rotation vector Δ = θ e by Rodrigues' formula, written out:
/// `C = I + sin θ [e×] + (1 − cos θ)[e×]²` (Shuster 1993, J. Astronaut. Sci. 41(4), eq. 97 with
/// `v_I = C v_B`), so `S^Δ = I − sin θ [e×] + (1 − cos θ)[e×]²` ≈ `I − [Δ×]` (paper eq. 1).
#[must_use]
pub fn s_delta_rodrigues(delta_rad: Vec3) -> Mat3 {
    let theta = (delta_rad[0] * delta_rad[0] + delta_rad[1] * delta_rad[1] + delta_rad[2] * delta_rad[2]).sqrt();
    if theta == 0.0 {
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    }
    let [x, y, z] = delta_rad.map(|c| c / theta);
    let (s, c1) = (theta.sin(), 1.0 - theta.cos());
    // [e×]² = e eᵀ − I.
    [
        [1.0 + c1 * (x * x - 1.0), s * z + c1 * x * y, -s * y + c1 * x * z],
        [-s * z + c1 * x * y, 1.0 + c1 * (y * y - 1.0), s * x + c1 * y * z],
        [s * y + c1 * x * z, -s * x + c1 * y * z, 1.0 + c1 * (z * z - 1.0)],
    ]
}

/// A `sin⁴` bump of an angle rate: `amp · sin⁴(π (t − t0)/(t1 − t0))` on `[t0, t1]`, zero outside.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bump {
    pub t0: f64,
    pub t1: f64,
    pub amp_rad_s: f64,
}

impl Bump {
    fn rate(&self, t: f64) -> f64 {
        if t <= self.t0 || t >= self.t1 {
            return 0.0;
        }
        let s = (PI * (t - self.t0) / (self.t1 - self.t0)).sin();
        self.amp_rad_s * s * s * s * s
    }

    /// ∫ from t0 to t of the rate: with u = π(t − t0)/T, ∫ sin⁴ = 3u/8 − sin 2u/4 + sin 4u/32.
    fn angle(&self, t: f64) -> f64 {
        let t = t.clamp(self.t0, self.t1);
        let big_t = self.t1 - self.t0;
        let u = PI * (t - self.t0) / big_t;
        self.amp_rad_s * big_t / PI * (3.0 * u / 8.0 - (2.0 * u).sin() / 4.0 + (4.0 * u).sin() / 32.0)
    }
}

/// One Euler-angle rate: `base + wobble·sin(2π t / period + phase) + Σ bumps`.
#[derive(Clone, Debug, PartialEq)]
pub struct AngleProfile {
    pub base_rad_s: f64,
    pub wobble_rad_s: f64,
    pub period_s: f64,
    pub phase_rad: f64,
    pub bumps: Vec<Bump>,
}

impl AngleProfile {
    fn rate(&self, t: f64) -> f64 {
        self.base_rad_s
            + self.wobble_rad_s * (2.0 * PI * t / self.period_s + self.phase_rad).sin()
            + self.bumps.iter().map(|b| b.rate(t)).sum::<f64>()
    }

    fn angle(&self, t: f64) -> f64 {
        let w = 2.0 * PI / self.period_s;
        self.base_rad_s * t - self.wobble_rad_s / w * ((w * t + self.phase_rad).cos() - self.phase_rad.cos())
            + self.bumps.iter().map(|b| b.angle(t)).sum::<f64>()
    }
}

/// The analytic motion (three angle profiles, z-y-x).
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    pub q0: Quat,
    pub angles: [AngleProfile; 3],
}

fn axis_quat(axis: usize, angle: f64) -> Quat {
    let mut v = [0.0; 3];
    v[axis] = angle;
    Quat::from_rotvec(v)
}

impl Motion {
    /// Attitude Λ(t) (body → inertial).
    #[must_use]
    pub fn attitude(&self, t: f64) -> Quat {
        let [a, b, c] = &self.angles;
        self.q0.mul(&axis_quat(2, a.angle(t))).mul(&axis_quat(1, b.angle(t))).mul(&axis_quat(0, c.angle(t)))
    }

    /// Body rate ω(t) [rad/s] in body axes.
    #[must_use]
    pub fn rate(&self, t: f64) -> Vec3 {
        let [a, b, c] = &self.angles;
        let qx = axis_quat(0, c.angle(t));
        let qyx = axis_quat(1, b.angle(t)).mul(&qx);
        let w1 = qyx.rotate_inverse([0.0, 0.0, a.rate(t)]);
        let w2 = qx.rotate_inverse([0.0, b.rate(t), 0.0]);
        vec3::add(vec3::add(w1, w2), [c.rate(t), 0.0, 0.0])
    }

    /// A paper-like motion (DESIGN.md §5): routes [0,60), [80,120), [180,240] at ≤ 0.5 °/s and
    /// maneuvers RM1 [60,80), RM2 [120,180) with a varying rate direction and |ω| up to ≈ 5 °/s.
    /// `variant` changes the amplitudes and phases (0 = the reference shape).
    #[must_use]
    pub fn paper_like(variant: u64) -> Motion {
        let v = variant as f64;
        let d = RAD_PER_DEG;
        let f = |k: f64| 1.0 + 0.15 * (v * k).sin();
        let prof = |base: f64, wob: f64, period: f64, phase: f64, bumps: Vec<Bump>| AngleProfile {
            base_rad_s: base * d,
            wobble_rad_s: wob * d,
            period_s: period,
            phase_rad: phase + 0.7 * v,
            bumps,
        };
        let b = |t0: f64, t1: f64, amp: f64| Bump { t0, t1, amp_rad_s: amp * d };
        Motion {
            q0: Quat::from_rotvec([0.3 + 0.1 * v, -0.5, 1.1]),
            angles: [
                prof(0.20, 0.10, 37.0, 0.0, vec![b(60.0, 80.0, 4.0 * f(1.0)), b(122.0, 150.0, -3.5 * f(2.0))]),
                prof(-0.15, 0.08, 53.0, 1.0, vec![b(62.0, 79.0, -2.5 * f(3.0)), b(135.0, 178.0, 3.0 * f(4.0))]),
                prof(0.10, 0.12, 29.0, 2.0, vec![b(61.0, 78.0, 2.0 * f(5.0)), b(125.0, 160.0, 2.5 * f(6.0))]),
            ],
        }
    }

    /// Rotation about a single fixed body axis (for the observability tests): the rate is
    /// `θ̇(t) e` with a varying modulus.
    #[must_use]
    pub fn single_axis(axis_index: usize, peak_deg_s: f64) -> Motion {
        let d = RAD_PER_DEG;
        let zero = || AngleProfile { base_rad_s: 0.0, wobble_rad_s: 0.0, period_s: 1.0, phase_rad: 0.0, bumps: vec![] };
        let active = AngleProfile {
            base_rad_s: 0.1 * d,
            wobble_rad_s: 0.05 * d,
            period_s: 41.0,
            phase_rad: 0.0,
            bumps: vec![
                Bump { t0: 60.0, t1: 80.0, amp_rad_s: peak_deg_s * d },
                Bump { t0: 120.0, t1: 180.0, amp_rad_s: -peak_deg_s * d },
            ],
        };
        let mut angles = [zero(), zero(), zero()];
        // angles[0] is about z, [1] about y, [2] about x.
        angles[2 - axis_index.min(2)] = active;
        Motion { q0: Quat::IDENTITY, angles }
    }
}

/// Sensor settings of the synthetic telemetry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorSpec {
    pub duration_s: f64,
    pub tq_s: f64,
    /// AS period as a multiple of Tq.
    pub to_per_tq: usize,
    pub calibration: GyroCalibration,
    pub bias_rad_s: Vec3,
    /// Gyro white noise per increment, 1σ per axis [rad].
    pub gyro_noise_rad: f64,
    /// AS noise, 1σ per axis [rad].
    pub star_noise_rad: f64,
    pub seed: u64,
}

impl SensorSpec {
    /// The paper's settings (DESIGN.md §5, §7): 240 s, Tq = 1/32 s, To = 1/4 s, m = 1e-3,
    /// Δ = (20, −30, 15)″ (an assumed value: the paper gives none), b = (1, −0.8, 0.3) ″/s,
    /// 0.013″ per increment, 0.33″ AS noise.
    #[must_use]
    pub fn paper(seed: u64) -> Self {
        Self {
            duration_s: 240.0,
            tq_s: 0.031_25,
            to_per_tq: 8,
            calibration: GyroCalibration {
                scale_error: 1e-3,
                misalignment_rad: vec3::scale([20.0, -30.0, 15.0], RAD_PER_ARCSEC),
            },
            bias_rad_s: vec3::scale([1.0, -0.8, 0.3], RAD_PER_ARCSEC),
            gyro_noise_rad: 0.013 * RAD_PER_ARCSEC,
            star_noise_rad: 0.33 * RAD_PER_ARCSEC,
            seed,
        }
    }

    /// The same without any noise.
    #[must_use]
    pub fn noise_free(self) -> Self {
        Self { gyro_noise_rad: 0.0, star_noise_rad: 0.0, ..self }
    }

    /// The noise of these sensors as the calibration's noise model (isotropic AS noise, no rate
    /// growth; the per-increment gyro noise as angle random walk N² = σ²/Tq; a constant bias).
    #[must_use]
    pub fn rate_noise(&self) -> RateNoise {
        let v = self.star_noise_rad * self.star_noise_rad;
        RateNoise {
            star_cov_rad2: [[v, 0.0, 0.0], [0.0, v, 0.0], [0.0, 0.0, v]],
            star_rate_gain_s_per_rad: 0.0,
            gyro_arw2_rad2_s: self.gyro_noise_rad * self.gyro_noise_rad / self.tq_s,
            gyro_quant2_rad2: 0.0,
            gyro_rrw2_rad2_s3: Some(0.0),
        }
    }
}

/// Synthetic telemetry: gyro rows (t, increment in gyro axes) and AS rows (t, quaternion).
#[derive(Clone, Debug, PartialEq)]
pub struct Telemetry {
    pub gyro_t: Vec<f64>,
    pub gyro_dtheta_rad: Vec<Vec3>,
    pub star_t: Vec<f64>,
    pub star_q: Vec<Quat>,
    /// True rate at the AS times.
    pub truth_omega_at_star: Vec<Vec3>,
}

/// SplitMix64 (Steele, Lea & Flood 2014) and Box–Muller: a tiny reproducible normal generator.
#[derive(Clone, Debug)]
pub struct Normal {
    state: u64,
    spare: Option<f64>,
}

impl Normal {
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self { state: seed ^ 0x9E37_79B9_7F4A_7C15, spare: None }
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// A standard normal draw.
    pub fn sample(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        self.spare = Some(r * (2.0 * PI * u2).sin());
        r * (2.0 * PI * u2).cos()
    }

    /// Three independent draws scaled by `sigma`.
    pub fn vec3(&mut self, sigma: f64) -> Vec3 {
        [self.sample() * sigma, self.sample() * sigma, self.sample() * sigma]
    }
}

/// Gauss–Legendre 4-point nodes and weights on [−1, 1].
const GL4: [(f64, f64); 4] = [
    (-0.861_136_311_594_052_6, 0.347_854_845_137_453_86),
    (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.861_136_311_594_052_6, 0.347_854_845_137_453_86),
];

/// Generates the telemetry of `motion` with the sensors of `spec`.
#[must_use]
pub fn generate(motion: &Motion, spec: &SensorSpec) -> Telemetry {
    let s_delta = s_delta_rodrigues(spec.calibration.misalignment_rad);
    let k = 1.0 - spec.calibration.scale_error;
    let measured = |t: f64| vec3::scale(mat3::mul_vec(&s_delta, vec3::sub(motion.rate(t), spec.bias_rad_s)), k);
    let n = (spec.duration_s / spec.tq_s).round() as usize;
    let mut rng_g = Normal::new(spec.seed.wrapping_mul(2).wrapping_add(1));
    let mut rng_s = Normal::new(spec.seed.wrapping_mul(2).wrapping_add(2));
    let mut tel = Telemetry {
        gyro_t: Vec::with_capacity(n),
        gyro_dtheta_rad: Vec::with_capacity(n),
        star_t: vec![],
        star_q: vec![],
        truth_omega_at_star: vec![],
    };
    for s in 1..=n {
        let (a, b) = ((s - 1) as f64 * spec.tq_s, s as f64 * spec.tq_s);
        let mut inc = [0.0; 3];
        for (lo, hi) in [(a, 0.5 * (a + b)), (0.5 * (a + b), b)] {
            let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
            for (x, w) in GL4 {
                inc = vec3::axpy(inc, w * half, measured(mid + half * x));
            }
        }
        tel.gyro_t.push(b);
        tel.gyro_dtheta_rad.push(vec3::add(inc, rng_g.vec3(spec.gyro_noise_rad)));
    }
    let to = spec.tq_s * spec.to_per_tq as f64;
    let m = (spec.duration_s / to).round() as usize;
    for k in 0..=m {
        let t = k as f64 * to;
        tel.star_t.push(t);
        tel.star_q.push(motion.attitude(t).mul(&Quat::from_rotvec(rng_s.vec3(spec.star_noise_rad))));
        tel.truth_omega_at_star.push(motion.rate(t));
    }
    tel
}
