//! The (attitude, bias) error-state filter shared by the MEKF and the SINS bias observer.
//!
//! **Error state** x = (δθ, δb), body axes: the truth is `Λ = Λ̂ ∘ δΛ(δθ)` and `b = b̂ + δb`
//! (b̂ is *added* to the calibrated gyro rate: ω ≈ S^Δᵀ ω^g_m/(1 − m) + b̂, DESIGN.md §2). Dynamics
//! (Markley & Crassidis, *Fundamentals of Spacecraft Attitude Determination and Control*, 2014,
//! §6.2, with this project's bias sign): `δθ̇ = −[ω̂×] δθ + δb − η_v`, `δḃ = η_u`.
//!
//! **Propagation** over dt with a constant ω̂: `P ← Φ P Φᵀ + Q`, `Φ = [[A, B], [0, I]]` with
//! `A = exp(−[ω̂×]dt) = C(ΔΛ)ᵀ` and `B = Φ12 = ∫₀^dt exp(−[ω̂×]s) ds`
//! `= I dt − [ω̂×](1 − cos θ)/|ω̂|² + [ω̂×]²(θ − sin θ)/|ω̂|³`, θ = |ω̂|dt ([`phi12`]; Markley &
//! Crassidis eq. 6.83). Without the rotation ([`ErrorState::propagate_static`]) `A = I`, `B = I dt`:
//! the per-axis model θ̇ = β of Farrenkopf (1978). Discrete process noise of the ARW σ_v and RRW σ_u
//! model (Crassidis & Junkins, *Optimal Estimation of Dynamic Systems*, 2nd ed. 2012, §7.2.1):
//! `Q11 = (σ_v² dt + σ_u² dt³/3) I`, `Q12 = (σ_u² dt²/2) I`, `Q22 = σ_u² dt I`.
//!
//! **Update** with an attitude residual z (measurement δθ + v, v ~ N(0, R)), `H = [I 0]`,
//! `S = P11 + R`: any gain `K = [K1; K2]` (the Kalman gain `[P11; P21] S⁻¹`, or the paper's stationary
//! `g1 I, g2 I`) in Joseph form `P ← (I − KH) P (I − KH)ᵀ + K R Kᵀ` (Bucy & Joseph 1968; Markley &
//! Crassidis eq. 6.27), so the covariance stays the true error covariance of a suboptimal gain.
//! Gates: the normalised innovation squared `zᵀ S⁻¹ z` (χ²(3)) and the per-axis k-σ test
//! `|z_i| ≤ k √S_ii`.
//!
//! P is held as its three 3×3 blocks (P21 = P12ᵀ): the block products cost a third of the 6×6 ones.

use crate::math::{mat3, mat6, vec3, Mat3, Mat6, Quat, Vec3};

/// Below this rotation per step θ = |ω̂|dt [rad] Φ12 uses its Taylor series (the closed form loses
/// ≈ ε/θ² relative accuracy; the series truncated after θ⁴ is exact to ≈ θ⁶/5040 < 1e-16 here).
const PHI12_SERIES_BELOW: f64 = 1e-2;

/// Gyro process noise (SI): angle random walk σ_v [rad/√s] and rate random walk σ_u [rad/s/√s].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProcessNoise {
    /// σ_v [rad/√s] (per-increment σ = σ_v √Tq).
    pub arw_rad_rt_s: f64,
    /// σ_u [rad/s/√s] (bias drift).
    pub rrw_rad_s_rt_s: f64,
}

impl ProcessNoise {
    /// The diagonal values (Q11, Q12, Q22) of the discrete noise over `dt_s` (module docs).
    #[must_use]
    pub fn q_diagonal(&self, dt_s: f64) -> (f64, f64, f64) {
        let (v2, u2) = (self.arw_rad_rt_s * self.arw_rad_rt_s, self.rrw_rad_s_rt_s * self.rrw_rad_s_rt_s);
        let t = dt_s;
        (v2 * t + u2 * t * t * t / 3.0, 0.5 * u2 * t * t, u2 * t)
    }
}

/// `Φ12 = ∫₀^T exp(−[ω×]s) ds` for a constant ω (module docs).
#[must_use]
pub fn phi12(omega_b_rad_s: Vec3, dt_s: f64) -> Mat3 {
    let w2 = vec3::norm2(omega_b_rad_s);
    let theta2 = w2 * dt_s * dt_s;
    let (c1, c2) = if theta2 < PHI12_SERIES_BELOW * PHI12_SERIES_BELOW {
        // (1 − cos θ)/|ω|² = T²(1/2 − θ²/24 + θ⁴/720); (θ − sin θ)/|ω|³ = T³(1/6 − θ²/120 + θ⁴/5040).
        let t2 = dt_s * dt_s;
        (
            t2 * (0.5 - theta2 / 24.0 + theta2 * theta2 / 720.0),
            t2 * dt_s * (1.0 / 6.0 - theta2 / 120.0 + theta2 * theta2 / 5040.0),
        )
    } else {
        let w = libm::sqrt(w2);
        let theta = w * dt_s;
        ((1.0 - libm::cos(theta)) / w2, (theta - libm::sin(theta)) / (w2 * w))
    };
    // I T − c1 [ω×] + c2 [ω×]², with [ω×]² = ω ωᵀ − |ω|² I: (T − c2|ω|²) I − c1 [ω×] + c2 ω ωᵀ.
    let w = omega_b_rad_s;
    let d = dt_s - c2 * w2;
    let (x, y, z) = (w[0], w[1], w[2]);
    [
        [d + c2 * x * x, c1 * z + c2 * x * y, -c1 * y + c2 * x * z],
        [-c1 * z + c2 * y * x, d + c2 * y * y, c1 * x + c2 * y * z],
        [c1 * y + c2 * z * x, -c1 * x + c2 * z * y, d + c2 * z * z],
    ]
}

/// The blocks (A, B) of a transition Φ = [[A, B], [0, I]].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// Φ11 = C(ΔΛ)ᵀ.
    pub a: Mat3,
    /// Φ12.
    pub b: Mat3,
}

impl Transition {
    /// The transition over a step that turned the body by `dq` (body axes at the step start) at the
    /// mean rate `omega_mean_b_rad_s` over `dt_s`.
    #[must_use]
    pub fn rotating(dq: &Quat, omega_mean_b_rad_s: Vec3, dt_s: f64) -> Self {
        Self { a: mat3::transpose(&dq.to_dcm()), b: phi12(omega_mean_b_rad_s, dt_s) }
    }

    /// Φ as a 6×6 matrix.
    #[must_use]
    pub fn to_mat6(&self) -> Mat6 {
        mat6::from_blocks(&self.a, &self.b, &[[0.0; 3]; 3], &mat3::IDENTITY)
    }
}

/// A gain `K = [K1; K2]` (6×3): K1 corrects the attitude, K2 the bias.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gain {
    /// Attitude block K1 (dimensionless).
    pub k1: Mat3,
    /// Bias block K2 [1/s].
    pub k2: Mat3,
}

impl Gain {
    /// The paper's stationary observer gains g1 I, g2 I (§7).
    #[must_use]
    pub fn stationary(g1: f64, g2_per_s: f64) -> Self {
        Self { k1: mat3::scale(&mat3::IDENTITY, g1), k2: mat3::scale(&mat3::IDENTITY, g2_per_s) }
    }

    /// The corrections (δθ̂ = K1 z, δb̂ = K2 z) of a residual z.
    #[must_use]
    pub fn apply(&self, z: Vec3) -> (Vec3, Vec3) {
        (mat3::mul_vec(&self.k1, z), mat3::mul_vec(&self.k2, z))
    }
}

fn sym(a: &Mat3) -> Mat3 {
    let mut o = *a;
    for (i, row) in o.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = 0.5 * (a[i][j] + a[j][i]);
        }
    }
    o
}

fn msub(a: &Mat3, b: &Mat3) -> Mat3 {
    mat3::add(a, &mat3::scale(b, -1.0))
}

/// The covariance of the error state, as its blocks P11 (attitude), P12 (attitude–bias), P22 (bias).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorState {
    p11: Mat3,
    p12: Mat3,
    p22: Mat3,
}

impl ErrorState {
    /// A diagonal prior: attitude variance [rad²] and bias variance [(rad/s)²] per axis.
    #[must_use]
    pub fn new(attitude_var_rad2: f64, bias_var: f64) -> Self {
        Self {
            p11: mat3::scale(&mat3::IDENTITY, attitude_var_rad2),
            p12: [[0.0; 3]; 3],
            p22: mat3::scale(&mat3::IDENTITY, bias_var),
        }
    }

    /// From a full 6×6 covariance (symmetrised).
    #[must_use]
    pub fn from_mat6(p: &Mat6) -> Self {
        let s = mat6::symmetrized(p);
        Self { p11: mat6::block(&s, 0, 0), p12: mat6::block(&s, 0, 1), p22: mat6::block(&s, 1, 1) }
    }

    /// The full 6×6 covariance.
    #[must_use]
    pub fn to_mat6(&self) -> Mat6 {
        mat6::from_blocks(&self.p11, &self.p12, &mat3::transpose(&self.p12), &self.p22)
    }

    /// (P11, P12, P22).
    #[must_use]
    pub fn blocks(&self) -> (Mat3, Mat3, Mat3) {
        (self.p11, self.p12, self.p22)
    }

    /// True when every element is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        [self.p11, self.p12, self.p22].iter().all(|m| m.iter().all(|r| r.iter().all(|x| x.is_finite())))
    }

    /// RMS over the axes of the attitude 1σ, √(tr P11 / 3) [rad].
    #[must_use]
    pub fn attitude_sigma_rad(&self) -> f64 {
        libm::sqrt((mat3::trace(&self.p11) / 3.0).max(0.0))
    }

    /// RMS over the axes of the bias 1σ, √(tr P22 / 3) [rad/s].
    #[must_use]
    pub fn bias_sigma_rad_s(&self) -> f64 {
        libm::sqrt((mat3::trace(&self.p22) / 3.0).max(0.0))
    }

    /// Per-axis attitude 1σ, √diag P11 [rad].
    #[must_use]
    pub fn attitude_sigma_axes_rad(&self) -> Vec3 {
        let d = |i: usize| libm::sqrt(self.p11[i][i].max(0.0));
        [d(0), d(1), d(2)]
    }

    /// `P ← Φ P Φᵀ + Q` (module docs).
    // Index loops over fixed 3×3 blocks: structurally in bounds, and the form the compiler unrolls.
    #[allow(clippy::needless_range_loop)]
    pub fn propagate(&mut self, phi: &Transition, noise: &ProcessNoise, dt_s: f64) {
        let (a, b) = (&phi.a, &phi.b);
        let (p11, p12, p22) = (&self.p11, &self.p12, &self.p22);
        // Φ P Φᵀ by blocks (P21 = P12ᵀ): M = A P11 + B P21, N = A P12 + B P22;
        // (ΦPΦᵀ)11 = M Aᵀ + N Bᵀ (symmetric: upper triangle, mirrored), (ΦPΦᵀ)12 = N, (ΦPΦᵀ)22 = P22.
        let mut m = [[0.0; 3]; 3];
        let mut n = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                let (mut sm, mut sn) = (0.0, 0.0);
                for k in 0..3 {
                    sm += a[i][k] * p11[k][j] + b[i][k] * p12[j][k];
                    sn += a[i][k] * p12[k][j] + b[i][k] * p22[k][j];
                }
                m[i][j] = sm;
                n[i][j] = sn;
            }
        }
        let (q11, q12, q22) = noise.q_diagonal(dt_s);
        let mut n11 = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in i..3 {
                let mut s = 0.0;
                for k in 0..3 {
                    s += m[i][k] * a[j][k] + n[i][k] * b[j][k];
                }
                n11[i][j] = s;
                n11[j][i] = s;
            }
            n11[i][i] += q11;
            n[i][i] += q12;
        }
        self.p11 = n11;
        self.p12 = n;
        for i in 0..3 {
            self.p22[i][i] += q22;
        }
    }

    /// Propagation without the body rotation (A = I, B = I dt): the per-axis model.
    pub fn propagate_static(&mut self, noise: &ProcessNoise, dt_s: f64) {
        let phi = Transition { a: mat3::IDENTITY, b: mat3::scale(&mat3::IDENTITY, dt_s) };
        self.propagate(&phi, noise, dt_s);
    }

    /// The innovation covariance S = P11 + R.
    #[must_use]
    pub fn innovation_covariance(&self, r: &Mat3) -> Mat3 {
        mat3::add(&self.p11, r)
    }

    /// `zᵀ S⁻¹ z`, or None when S is not invertible or the value not finite and ≥ 0.
    #[must_use]
    pub fn nis(&self, z: Vec3, r: &Mat3) -> Option<f64> {
        let si = mat3::inverse(&self.innovation_covariance(r))?;
        let v = vec3::dot(z, mat3::mul_vec(&si, z));
        (v.is_finite() && v >= 0.0).then_some(v)
    }

    /// `|z_i| ≤ k √S_ii` on every axis (false for a NaN residual; true for k ≤ 0 or non-finite).
    #[must_use]
    pub fn within_sigma(&self, z: Vec3, r: &Mat3, k: f64) -> bool {
        if z.iter().any(|d| d.is_nan()) {
            return false;
        }
        if !(k.is_finite() && k > 0.0) {
            return true;
        }
        let s = self.innovation_covariance(r);
        z.iter().enumerate().all(|(i, d)| d.abs() <= k * libm::sqrt(s[i][i]))
    }

    /// The Kalman gain and the NIS `zᵀ S⁻¹ z` of residual z from one inverse of S; None when S is not
    /// invertible or the NIS not finite and ≥ 0.
    #[must_use]
    pub fn gain_and_nis(&self, z: Vec3, r: &Mat3) -> Option<(Gain, f64)> {
        let s_inv = mat3::inverse(&self.innovation_covariance(r))?;
        let nis = vec3::dot(z, mat3::mul_vec(&s_inv, z));
        if !(nis.is_finite() && nis >= 0.0) {
            return None;
        }
        Some((Gain { k1: mat3::mul(&self.p11, &s_inv), k2: mat3::mul(&mat3::transpose(&self.p12), &s_inv) }, nis))
    }

    /// The Kalman gain `K = [P11; P21] S⁻¹`, or None when S is not invertible.
    #[must_use]
    pub fn kalman_gain(&self, r: &Mat3) -> Option<Gain> {
        let s_inv = mat3::inverse(&self.innovation_covariance(r))?;
        Some(Gain { k1: mat3::mul(&self.p11, &s_inv), k2: mat3::mul(&mat3::transpose(&self.p12), &s_inv) })
    }

    /// Joseph-form update with gain `k` and measurement noise `r` (module docs). By blocks, with
    /// `I − KH = [[I − K1, 0], [−K2, I]]` and A = I − K1:
    /// `P11' = A P11 Aᵀ + K1 R K1ᵀ`, `P12' = A (P12 − P11 K2ᵀ) + K1 R K2ᵀ`,
    /// `P22' = P22 − K2 P12 − P21 K2ᵀ + K2 P11 K2ᵀ + K2 R K2ᵀ`.
    pub fn update(&mut self, k: &Gain, r: &Mat3) {
        let (k1, k2) = (&k.k1, &k.k2);
        let p21 = mat3::transpose(&self.p12);
        let a = msub(&mat3::IDENTITY, k1);
        let k1t = mat3::transpose(k1);
        let k2t = mat3::transpose(k2);
        let k1r = mat3::mul(k1, r);
        let k2r = mat3::mul(k2, r);
        let p11 = mat3::add(&mat3::mul(&mat3::mul(&a, &self.p11), &mat3::transpose(&a)), &mat3::mul(&k1r, &k1t));
        let p12 = mat3::add(&mat3::mul(&a, &msub(&self.p12, &mat3::mul(&self.p11, &k2t))), &mat3::mul(&k1r, &k2t));
        let p22 = mat3::add(
            &msub(&msub(&self.p22, &mat3::mul(k2, &self.p12)), &mat3::mul(&p21, &k2t)),
            &mat3::add(&mat3::mul(&mat3::mul(k2, &self.p11), &k2t), &mat3::mul(&k2r, &k2t)),
        );
        self.p11 = sym(&p11);
        self.p12 = p12;
        self.p22 = sym(&p22);
    }

    /// The attitude was re-taken from a measurement with noise `r`: P11 = R, P12 = 0, P22 kept.
    pub fn reset_attitude(&mut self, r: &Mat3) {
        self.p11 = *r;
        self.p12 = [[0.0; 3]; 3];
    }
}
