//! Shared test helpers: analytic attitude motion (products of elementary rotations with analytic
//! angles, so q(t) and ω(t) are exact), exact gyro increments by Gauss–Legendre quadrature, and a
//! small deterministic normal generator.
#![allow(dead_code, clippy::type_complexity)]

use astrosins_core::math::{vec3, Quat, Vec3};

/// An elementary rotation about a fixed unit axis by an analytic angle α(t) with rate α̇(t).
pub struct Elem {
    pub axis: Vec3,
    pub angle: Box<dyn Fn(f64) -> (f64, f64)>,
}

/// q(t) = R_1(α_1(t)) ∘ R_2(α_2(t)) ∘ … (body-to-inertial), ω_b = Σ_i (R_{i+1}∘…)⁻¹ α̇_i e_i.
pub struct Motion {
    pub elems: Vec<Elem>,
    pub q0: Quat,
}

impl Motion {
    pub fn q(&self, t: f64) -> Quat {
        let mut q = self.q0;
        for e in &self.elems {
            let (a, _) = (e.angle)(t);
            q = q.mul(&Quat::from_rotvec(vec3::scale(e.axis, a)));
        }
        q
    }

    pub fn omega(&self, t: f64) -> Vec3 {
        // ω_b = Σ_i Q_{>i}⁻¹ (α̇_i e_i) with Q_{>i} = R_{i+1} ∘ … ∘ R_n.
        let n = self.elems.len();
        let mut out = [0.0; 3];
        for i in 0..n {
            let (_, ad) = (self.elems[i].angle)(t);
            let mut v = vec3::scale(self.elems[i].axis, ad);
            for e in &self.elems[i + 1..] {
                let (a, _) = (e.angle)(t);
                v = Quat::from_rotvec(vec3::scale(e.axis, a)).rotate_inverse(v);
            }
            out = vec3::add(out, v);
        }
        out
    }

    /// ∫_{t0}^{t1} ω_b dt by `panels` × 8-point Gauss–Legendre.
    pub fn increment(&self, t0: f64, t1: f64, panels: usize) -> Vec3 {
        let (x, wts) = gauss_legendre8();
        let h = (t1 - t0) / panels as f64;
        let mut acc = [0.0; 3];
        for p in 0..panels {
            let a = t0 + p as f64 * h;
            for (xi, wi) in x.iter().zip(wts.iter()) {
                let t = a + 0.5 * h * (xi + 1.0);
                acc = vec3::axpy(acc, 0.5 * h * wi, self.omega(t));
            }
        }
        acc
    }
}

/// Nodes and weights of 8-point Gauss–Legendre on [−1, 1] (Newton on P_8; Abramowitz & Stegun 25.4.29).
pub fn gauss_legendre8() -> ([f64; 8], [f64; 8]) {
    let n = 8;
    let mut x = [0.0; 8];
    let mut w = [0.0; 8];
    for i in 0..n {
        let mut z = (core::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let dp = n as f64 * (z * p1 - p0) / (z * z - 1.0);
            let dz = p1 / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                let (mut p0, mut p1) = (1.0, z);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                let dp = n as f64 * (z * p1 - p0) / (z * z - 1.0);
                x[i] = z;
                w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
                break;
            }
        }
    }
    (x, w)
}

/// Coning motion of half-cone angle `theta` at `freq_hz`: q = R_z(Ωt) ∘ R_x(θ) ∘ R_z(−Ωt).
pub fn coning(theta: f64, freq_hz: f64) -> Motion {
    let om = 2.0 * core::f64::consts::PI * freq_hz;
    Motion {
        elems: vec![
            Elem { axis: [0.0, 0.0, 1.0], angle: Box::new(move |t| (om * t, om)) },
            Elem { axis: [1.0, 0.0, 0.0], angle: Box::new(move |_| (theta, 0.0)) },
            Elem { axis: [0.0, 0.0, 1.0], angle: Box::new(move |t| (-om * t, -om)) },
        ],
        q0: Quat::IDENTITY,
    }
}

/// A route-like survey motion: |ω| ≲ 0.4 °/s, smooth, every axis moving (rates of the order of the
/// paper's routes; periods 15–40 s).
pub fn route() -> Motion {
    let d = core::f64::consts::PI / 180.0;
    Motion {
        elems: vec![
            Elem {
                axis: [0.0, 0.0, 1.0],
                angle: Box::new(move |t| {
                    let w = 2.0 * core::f64::consts::PI / 40.0;
                    (0.2 * d * t + 0.5 * d * (w * t).sin(), 0.2 * d + 0.5 * d * w * (w * t).cos())
                }),
            },
            Elem {
                axis: [0.0, 1.0, 0.0],
                angle: Box::new(move |t| {
                    let w = 2.0 * core::f64::consts::PI / 25.0;
                    (0.6 * d * (w * t + 0.3).sin(), 0.6 * d * w * (w * t + 0.3).cos())
                }),
            },
            Elem {
                axis: [1.0, 0.0, 0.0],
                angle: Box::new(move |t| {
                    let w = 2.0 * core::f64::consts::PI / 15.0;
                    (0.1 * d * t + 0.3 * d * (w * t).cos(), 0.1 * d - 0.3 * d * w * (w * t).sin())
                }),
            },
        ],
        q0: Quat([0.8, 0.2, -0.4, 0.4]).normalized().unwrap_or(Quat::IDENTITY),
    }
}

/// A deterministic normal generator (xorshift64* + Box–Muller), independent of any crate.
pub struct Normal {
    state: u64,
    spare: Option<f64>,
}

impl Normal {
    pub fn new(seed: u64) -> Self {
        Self { state: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1, spare: None }
    }

    fn uniform(&mut self) -> f64 {
        self.state ^= self.state >> 12;
        self.state ^= self.state << 25;
        self.state ^= self.state >> 27;
        let v = self.state.wrapping_mul(0x2545_F491_4F6C_DD1D);
        ((v >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    pub fn sample(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let a = 2.0 * core::f64::consts::PI * u2;
        self.spare = Some(r * a.sin());
        r * a.cos()
    }

    pub fn vec(&mut self, sigma: f64) -> Vec3 {
        [sigma * self.sample(), sigma * self.sample(), sigma * self.sample()]
    }
}

/// Max |rotation angle| of q̃_a ∘ q_b (rad).
pub fn angle_between(a: &Quat, b: &Quat) -> f64 {
    vec3::norm(a.conj_mul(b).to_rotvec())
}

/// A paper-like pass (DESIGN.md §5): routes M1 [0,60), M2 [80,120), M3 [180,240] on the slow
/// `route()` motion, with two rest-to-rest rotational maneuvers added (RM1 [60,80) about (1,1,0)/√2,
/// peak 4 °/s; RM2 [120,180) about (0,1,−1)/√2, peak 3 °/s), rate continuous and smooth.
pub fn paper_like() -> Motion {
    let d = core::f64::consts::PI / 180.0;
    let mut m = route();
    let bump = |t0: f64, t1: f64, peak: f64| {
        move |t: f64| {
            let tt = t1 - t0;
            if t < t0 {
                (0.0, 0.0)
            } else if t >= t1 {
                (peak * tt / 2.0, 0.0)
            } else {
                let u = t - t0;
                let s = (core::f64::consts::PI * u / tt).sin();
                (
                    peak * (u / 2.0
                        - tt / (4.0 * core::f64::consts::PI) * (2.0 * core::f64::consts::PI * u / tt).sin()),
                    peak * s * s,
                )
            }
        }
    };
    let r = 0.5f64.sqrt();
    m.elems.push(Elem { axis: [r, r, 0.0], angle: Box::new(bump(60.0, 80.0, 4.0 * d)) });
    m.elems.push(Elem { axis: [0.0, r, -r], angle: Box::new(bump(120.0, 180.0, 3.0 * d)) });
    m
}

/// Route intervals of `paper_like()`.
pub fn in_route(t: f64) -> bool {
    (0.0..60.0).contains(&t) || (80.0..120.0).contains(&t) || (180.0..=240.0).contains(&t)
}

/// Sensor parameters of a synthetic pass.
#[derive(Clone, Copy, Debug)]
pub struct Sensors {
    pub tq: f64,
    pub to: f64,
    pub bias: Vec3,
    /// Bias ramp [rad/s²] (b(t) = bias + ramp·t).
    pub ramp: Vec3,
    pub scale_error: f64,
    pub misalignment: Vec3,
    /// Per-increment gyro noise [rad].
    pub gyro_noise: f64,
    /// AS noise per axis [rad].
    pub star_noise: f64,
}

pub const ARCSEC: f64 = core::f64::consts::PI / 180.0 / 3600.0;

impl Sensors {
    pub fn paper() -> Self {
        Sensors {
            tq: 1.0 / 32.0,
            to: 0.25,
            bias: [1.0 * ARCSEC, -0.8 * ARCSEC, 0.3 * ARCSEC],
            ramp: [0.0; 3],
            scale_error: 1e-3,
            misalignment: [20.0 * ARCSEC, -10.0 * ARCSEC, 15.0 * ARCSEC],
            gyro_noise: 0.013 * ARCSEC,
            star_noise: 0.33 * ARCSEC,
        }
    }

    pub fn bias_at(&self, t: f64) -> Vec3 {
        vec3::axpy(self.bias, t, self.ramp)
    }
}

/// S^Δ = C(Λ^Δ)ᵀ (DESIGN.md §2: A components → G components) built here by Rodrigues' formula,
/// independently of the core's quaternion and DCM code (`GyroCalibration::s_delta`), so that a
/// transposed or sign-flipped matrix in the core cannot cancel between the test data and the
/// estimator: C(Λ^Δ) = I + sin θ [e×] + (1 − cos θ)[e×]² is the rotation by θ = |Δ| about e = Δ/θ
/// (v_A = C v_G), and S^Δ its transpose, ≈ I − [Δ×].
pub fn s_delta_rodrigues(delta: Vec3) -> [[f64; 3]; 3] {
    let theta = vec3::norm(delta);
    let mut s = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    if theta == 0.0 {
        return s;
    }
    let e = vec3::scale(delta, 1.0 / theta);
    let k = [[0.0, -e[2], e[1]], [e[2], 0.0, -e[0]], [-e[1], e[0], 0.0]];
    let (sn, c1) = (theta.sin(), 1.0 - theta.cos());
    for i in 0..3 {
        for j in 0..3 {
            let k2: f64 = (0..3).map(|l| k[i][l] * k[l][j]).sum();
            // Transpose of C: [e×]ᵀ = −[e×], ([e×]²)ᵀ = [e×]².
            s[i][j] += -sn * k[i][j] + c1 * k2;
        }
    }
    s
}

/// Gyro increments of eq. (1), ω^g_m = (1 − m) S^Δ (ω − b) (S^Δ from [`s_delta_rodrigues`]), and AS
/// samples q ∘ exp(noise) at every To.
pub fn measure(m: &Motion, s: &Sensors, duration: f64, seed: u64) -> (Vec<(f64, Vec3)>, Vec<(f64, Quat)>) {
    let sd = s_delta_rodrigues(s.misalignment);
    let apply = |v: Vec3| -> Vec3 { [0, 1, 2].map(|i| (0..3).map(|j| sd[i][j] * v[j]).sum()) };
    let mut rng = Normal::new(seed);
    let n = (duration / s.tq).round() as usize;
    let mut gyro = Vec::with_capacity(n);
    for k in 1..=n {
        let t = k as f64 * s.tq;
        let inc = m.increment(t - s.tq, t, 2);
        // ∫ b(t) dt over the step for a linear bias: b at the midpoint × Tq.
        let b = vec3::scale(s.bias_at(t - 0.5 * s.tq), s.tq);
        let g = vec3::scale(apply(vec3::sub(inc, b)), 1.0 - s.scale_error);
        gyro.push((t, vec3::add(g, rng.vec(s.gyro_noise))));
    }
    let nk = (duration / s.to).round() as usize;
    let mut star = Vec::with_capacity(nk + 1);
    for k in 0..=nk {
        let t = k as f64 * s.to;
        let q = m.q(t).mul(&Quat::from_rotvec(rng.vec(s.star_noise)));
        star.push((t, q));
    }
    (gyro, star)
}
