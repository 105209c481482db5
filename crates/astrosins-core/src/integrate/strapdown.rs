//! Strapdown attitude integration at the gyro rate: the rotation over one gyro step from a window
//! of neighbouring increments, the partial rotation and the rate inside the step.
//!
//! For the step s from node t_s to t_{s+1} = t_s + Tq with increment θ_s = ∫ω dt over it, the
//! rotation vector φ_s of ΔΛ_s (Λ_{s+1} = Λ_s ∘ ΔΛ_s, DESIGN.md §2) is the Magnus/Bortz series
//!
//! ```text
//! φ_s = θ_s                                  first order, exact: no attitude random walk is added
//!     + Σ_{i<j} c_ij θ_{s+i} × θ_{s+j}        second order (½∫α×ω), designed coefficients
//!     + grades 3–5 of the sixth-order Magnus method (Blanes, Casas & Ros, BIT 40 (2000) 434–450)
//!       on the Legendre moments w1, w2, w3 of the window's rate polynomial over the step
//! ```
//!
//! The second-order coefficients c_ij are the least-norm solution of two sets of linear
//! conditions (docs/integration.md, tables in `strapdown_tables.rs`, generator
//! `scripts/strapdown_coefficients.py`): the term equals ½∫α×ω over the step for every polynomial
//! rate of degree ≤ p, and its coning response 8 sin²(λ/2) Σ c_ij sin((j−i)λ) matches the exact
//! λ − sin λ (λ = 2π f_cone Tq) through a given power of λ — the coning-optimal design of Miller
//! (J. Guidance 6(4), 1983) and Ignagni (J. Guidance 13(2), 1990; 19(2), 1996), generalised from
//! the cross products θ_{s−d} × θ_s to every pair of the window so that polynomial exactness and
//! coning order can be had together.
//!
//! * [`Algorithm::Smoothed`]: increments s−3..s+3 (look-ahead 3), exact for polynomial rates of
//!   degree ≤ 5, coning response through λ^13.
//! * [`Algorithm::Causal`] (real time): increments s−5..s, exact to degree 2, coning through λ^11;
//!   the remaining freedom minimises the largest error of the cross term of the body rate with a
//!   jitter tone (relative to the two-sample algorithm's, over 0 < f < f_gyro/2).
//! * [`Algorithm::TwoSample`]: the classical φ = θ_s + (1/12) θ_{s−1} × θ_s (Savage, *Strapdown
//!   Analytics* §7.1.1.1), no higher terms.
//!
//! The rate polynomial ω̃(u) = Σ a_k u^k (u ∈ [0, 1] over the step, rad per step) is the one whose
//! integral over every step of the window equals its increment (histopolation, degree = window − 1).
//! It gives the rate ω(τ) inside the step and the partial rotation from t_s to t_s + τ·Tq (integrated
//! the same way), plus τ times the difference between the designed second-order term and the
//! polynomial's own, so that the partial rotation at τ = 1 is the step's rotation.
//!
//! No heap, no panic, fixed work per call.

use super::strapdown_tables as tables;
use crate::math::{vec3, Quat, Vec3};

/// The largest window of any algorithm.
pub const MAX_WINDOW: usize = 7;

/// The attitude-integration algorithm (and with it the window of increments it needs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Algorithm {
    /// Classical two-sample coning algorithm φ = θ_s + (1/12) θ_{s−1} × θ_s.
    TwoSample,
    /// Centred window s−3..s+3 (needs 3 increments after the step: a delayed timeline).
    #[default]
    Smoothed,
    /// Causal window s−5..s (real time: the newest increment is the step's own).
    Causal,
}

impl Algorithm {
    /// Increments needed before the step's own.
    #[must_use]
    pub const fn past(self) -> usize {
        match self {
            Algorithm::TwoSample => 1,
            Algorithm::Smoothed => 3,
            Algorithm::Causal => 5,
        }
    }

    /// Increments needed after the step's own (the look-ahead).
    #[must_use]
    pub const fn future(self) -> usize {
        match self {
            Algorithm::Smoothed => 3,
            Algorithm::TwoSample | Algorithm::Causal => 0,
        }
    }

    /// Window length: past + 1 + future.
    #[must_use]
    pub const fn window(self) -> usize {
        self.past() + 1 + self.future()
    }

    /// Highest degree of a polynomial rate for which the first- and second-order terms are exact.
    #[must_use]
    pub const fn exact_degree(self) -> usize {
        match self {
            Algorithm::TwoSample => 1,
            Algorithm::Smoothed => 5,
            Algorithm::Causal => 2,
        }
    }

    /// The second-order coefficients (i, j, c_ij), i < j indices into the window, sorted by i.
    #[must_use]
    pub fn pairs(self) -> &'static [(usize, usize, f64)] {
        match self {
            Algorithm::TwoSample => &tables::TWO_SAMPLE_PAIRS,
            Algorithm::Smoothed => &tables::SMOOTHED_PAIRS,
            Algorithm::Causal => &tables::CAUSAL_PAIRS,
        }
    }

    /// The rotation over the step from the window θ_{s−past} ..= θ_{s+future} (body axes, rad,
    /// oldest first). None when the window has the wrong length or a non-finite increment.
    #[must_use]
    pub fn step(self, window: &[Vec3]) -> Option<Step> {
        let n = self.window();
        if window.len() != n || !window.iter().all(|v| vec3::is_finite(*v)) {
            return None;
        }
        let mut w = [vec3::ZERO; MAX_WINDOW];
        w[..n].copy_from_slice(window);
        let phi = self.phi_of(&w);
        Some(Step { algorithm: self, window: w, phi })
    }

    /// Only the rotation vector of the step (as [`Algorithm::step`], without what the partial
    /// rotation and the rate need): the cheaper call of a filter that integrates and nothing else.
    #[must_use]
    pub fn rotation_vector(self, window: &[Vec3; MAX_WINDOW]) -> Vec3 {
        self.phi_of(window)
    }

    /// φ_s from the window in the first `self.window()` slots (finite).
    fn phi_of(self, w: &[Vec3; MAX_WINDOW]) -> Vec3 {
        let theta = w[self.past()];
        // Fixed-size kernels per algorithm, on the components as separate arrays (vectorised).
        match self {
            Algorithm::TwoSample => vec3::add(theta, second_order_dense(&TWO_SAMPLE_C, first_n::<2>(w))),
            Algorithm::Causal => {
                let (second, [w1, w2, w3]) = kernel(&CAUSAL_C, &tables::CAUSAL_ALPHA, first_n::<6>(w));
                vec3::add(vec3::add(theta, second), magnus_high_grades(w1, w2, w3))
            }
            Algorithm::Smoothed => {
                let (second, [w1, w2, w3]) = kernel(&SMOOTHED_C, &tables::SMOOTHED_ALPHA, first_n::<7>(w));
                vec3::add(vec3::add(theta, second), magnus_high_grades(w1, w2, w3))
            }
        }
    }

    /// Coning error model: the attitude error [rad] after `duration_s` of coning with half-cone angle
    /// `half_cone_rad` at `cone_hz`, gyro period `tq_s`, exact increments. Per step the algorithm's
    /// second-order term misses (sin²θ/2)·(R(λ) − (λ − sin λ)) about the cone axis, with
    /// R(λ) = 8 sin²(λ/2) Σ c_ij sin((j−i)λ) and λ = 2π·cone_hz·tq_s (Ignagni 1990, eq. 9–14 in this
    /// notation); the error grows linearly. Leading order in θ (relative terms O(θ²) left out) and
    /// in exact arithmetic: below roundoff the run's own rounding dominates.
    #[must_use]
    pub fn coning_error(self, half_cone_rad: f64, cone_hz: f64, tq_s: f64, duration_s: f64) -> f64 {
        let lam = 2.0 * core::f64::consts::PI * cone_hz * tq_s;
        let s = libm::sin(0.5 * lam);
        let mut r = 0.0;
        for &(i, j, c) in self.pairs() {
            r += c * libm::sin((j - i) as f64 * lam);
        }
        let r = 8.0 * s * s * r;
        let sin_th = libm::sin(half_cone_rad);
        let per_step = 0.5 * sin_th * sin_th * (r - (lam - libm::sin(lam)));
        libm::fabs(per_step) * (duration_s / tq_s)
    }
}

/// The pair table as a dense upper-triangular matrix C (C[i][j] = c_ij for i < j, else 0).
const fn dense<const N: usize, const P: usize>(pairs: &[(usize, usize, f64); P]) -> [[f64; N]; N] {
    let mut c = [[0.0; N]; N];
    let mut k = 0;
    while k < P {
        let (i, j, v) = pairs[k];
        c[i][j] = v;
        k += 1;
    }
    c
}

const TWO_SAMPLE_C: [[f64; 2]; 2] = dense(&tables::TWO_SAMPLE_PAIRS);
const CAUSAL_C: [[f64; 6]; 6] = dense(&tables::CAUSAL_PAIRS);
const SMOOTHED_C: [[f64; 7]; 7] = dense(&tables::SMOOTHED_PAIRS);

/// The first N entries of the window as a fixed-size array reference.
fn first_n<const N: usize>(w: &[Vec3; MAX_WINDOW]) -> &[Vec3; N] {
    w.first_chunk::<N>().unwrap_or_else(|| unreachable!("N ≤ MAX_WINDOW"))
}

/// Σ c_ij θ_i × θ_j, grouped as Σ_i θ_i × (Σ_{j>i} C_ij θ_j).
fn second_order_dense<const N: usize>(c: &[[f64; N]; N], w: &[Vec3; N]) -> Vec3 {
    let mut out = vec3::ZERO;
    for (i, (ci, wi)) in c.iter().zip(w.iter()).enumerate() {
        let mut acc = vec3::ZERO;
        for (cij, wj) in ci.iter().zip(w.iter()).skip(i + 1) {
            acc = vec3::axpy(acc, *cij, *wj);
        }
        out = vec3::add(out, vec3::cross(*wi, acc));
    }
    out
}

/// The second-order term Σ_i θ_i × (C θ)_i and the Legendre moments (α θ) of a window, computed on
/// the x, y, z components as separate arrays so the products vectorise (the same sums as
/// [`second_order_dense`] in another order: equal to roundoff).
fn kernel<const N: usize>(c: &[[f64; N]; N], alpha: &[[f64; N]; 3], w: &[Vec3; N]) -> (Vec3, [Vec3; 3]) {
    let mut comp = [[0.0; N]; 3];
    for (k, v) in w.iter().enumerate() {
        for (axis, x) in comp.iter_mut().zip(v.iter()) {
            axis[k] = *x;
        }
    }
    let dot = |a: &[f64; N], b: &[f64; N]| a.iter().zip(b.iter()).fold(0.0, |s, (x, y)| s + x * y);
    // acc_i = Σ_{j>i} C_ij θ_j per component (C is strictly upper triangular).
    let mut acc = [[0.0; N]; 3];
    for (ac, cx) in acc.iter_mut().zip(comp.iter()) {
        for (i, (a, row)) in ac.iter_mut().zip(c.iter()).enumerate() {
            *a = row.iter().zip(cx.iter()).skip(i + 1).fold(0.0, |s, (x, y)| s + x * y);
        }
    }
    let [x, y, z] = &comp;
    let [ax, ay, az] = &acc;
    let second = [dot(y, az) - dot(z, ay), dot(z, ax) - dot(x, az), dot(x, ay) - dot(y, ax)];
    let mut m = [vec3::ZERO; 3];
    for (mk, row) in m.iter_mut().zip(alpha.iter()) {
        *mk = [dot(row, x), dot(row, y), dot(row, z)];
    }
    (second, m)
}

/// Grades 3–5 of the sixth-order Magnus method of Blanes, Casas & Ros (2000) (the scheme of
/// astrosins-sim's truth integrator), for the rotation vector of Λ̇ = ½ Λ ∘ ω over one step.
/// w1 + w2 (u − ½) + w3 (u − ½)² is the rate's quadratic Legendre projection over the step (rad
/// per step). In the left form Z' = B Z with Z = Λ̃, B = −ω/2 (pure quaternions, [a, b] = 2 a × b),
/// b_k = −w_k/2: C1 = [b1, b2], C2 = −(1/60)[b1, 2b3 + C1], Ω = b1 + b3/12 + (1/240)[−20b1 − b3 + C1,
/// b2 + C2]; this returns −2 × (the terms of Ω of degree ≥ 3 in b), φ = −2Ω. The first two grades
/// are computed exactly elsewhere.
fn magnus_high_grades(w1: Vec3, w2: Vec3, w3: Vec3) -> Vec3 {
    let br = |a: Vec3, b: Vec3| vec3::scale(vec3::cross(a, b), 2.0);
    let (b1, b2, b3) = (vec3::scale(w1, -0.5), vec3::scale(w2, -0.5), vec3::scale(w3, -0.5));
    let c1 = br(b1, b2);
    let d13 = vec3::scale(br(b1, b3), -1.0 / 30.0);
    let d1c = vec3::scale(br(b1, c1), -1.0 / 60.0);
    let left = vec3::sub(vec3::scale(b1, -20.0), b3);
    let g3 = vec3::add(br(c1, b2), br(left, d13));
    let g4 = vec3::add(br(c1, d13), br(left, d1c));
    let g5 = br(c1, d1c);
    vec3::scale(vec3::add(vec3::add(g3, g4), g5), -2.0 / 240.0)
}

/// Below this squared angle [rad²] the quaternion of a rotation vector is summed from its series.
const SERIES_ANGLE2: f64 = 0.01;

/// (cos θ/2, sin(θ/2)/θ · φ), θ = |φ|: for θ ≤ 0.1 rad (every gyro step below 180 °/s at 32 Hz)
/// from the Taylor series in θ² through θ¹⁰ (the first term left out is below 3e-24), else by
/// [`Quat::from_rotvec`]. No sqrt, sin or cos in the per-sample path.
#[inline]
#[must_use]
pub fn quat_of_rotvec(phi: Vec3) -> Quat {
    let x = vec3::norm2(phi);
    if x > SERIES_ANGLE2 || x.is_nan() {
        return Quat::from_rotvec(phi);
    }
    // cos(θ/2) = Σ (−1)^n (θ²/4)^n/(2n)!; sin(θ/2)/θ = ½ Σ (−1)^n (θ²/4)^n/(2n+1)!.
    let y = 0.25 * x;
    let c = 1.0 - y * (0.5 - y * (1.0 / 24.0 - y * (1.0 / 720.0 - y * (1.0 / 40_320.0 - y / 3_628_800.0))));
    let k = 0.5
        * (1.0 - y * (1.0 / 6.0 - y * (1.0 / 120.0 - y * (1.0 / 5040.0 - y * (1.0 / 362_880.0 - y / 39_916_800.0)))));
    Quat([c, phi[0] * k, phi[1] * k, phi[2] * k])
}

/// ∫_0^1 (u − ½)^p u^k du for p = 0, 1, 2.
fn legendre_moment(p: usize, k: usize) -> f64 {
    let k = k as f64;
    match p {
        0 => 1.0 / (k + 1.0),
        1 => 1.0 / (k + 2.0) - 0.5 / (k + 1.0),
        _ => 1.0 / (k + 3.0) - 1.0 / (k + 2.0) + 0.25 / (k + 1.0),
    }
}

/// Rotation vector over u ∈ [0, 1] of the polynomial rate Σ a_k u^k (rad per unit u): exact first
/// and second orders, grades 3–5 by [`magnus_high_grades`] on its exact Legendre moments.
fn polynomial_rotation(a: &[Vec3]) -> Vec3 {
    let mut first = vec3::ZERO;
    let mut m = [vec3::ZERO; 3];
    for (k, ak) in a.iter().enumerate() {
        first = vec3::axpy(first, 1.0 / (k as f64 + 1.0), *ak);
        for (p, mp) in m.iter_mut().enumerate() {
            *mp = vec3::axpy(*mp, legendre_moment(p, k), *ak);
        }
    }
    // ½∫α×ω = Σ_{k<l} (l−k)/(2(k+1)(l+1)(k+l+2)) a_k × a_l.
    let mut second = vec3::ZERO;
    for (k, ak) in a.iter().enumerate() {
        for (l, al) in a.iter().enumerate().skip(k + 1) {
            let (kf, lf) = (k as f64, l as f64);
            let c = (lf - kf) / (2.0 * (kf + 1.0) * (lf + 1.0) * (kf + lf + 2.0));
            second = vec3::axpy(second, c, vec3::cross(*ak, *al));
        }
    }
    let w2 = vec3::scale(m[1], 12.0);
    let w3 = vec3::scale(vec3::axpy(m[2], -1.0 / 12.0, m[0]), 180.0);
    let w1 = vec3::axpy(m[0], -1.0 / 12.0, w3);
    vec3::add(vec3::add(first, second), magnus_high_grades(w1, w2, w3))
}

/// The rotation over one gyro step, with what is needed for the partial rotation and the rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    algorithm: Algorithm,
    window: [Vec3; MAX_WINDOW],
    phi: Vec3,
}

impl Step {
    /// The algorithm that made this step.
    #[must_use]
    pub const fn algorithm(&self) -> Algorithm {
        self.algorithm
    }

    /// Rotation vector φ_s of ΔΛ_s (body axes at t_s, rad).
    #[must_use]
    pub const fn rotation_vector(&self) -> Vec3 {
        self.phi
    }

    /// ΔΛ_s: Λ_{s+1} = Λ_s ∘ ΔΛ_s.
    #[must_use]
    pub fn rotation(&self) -> Quat {
        quat_of_rotvec(self.phi)
    }

    /// The step's own increment θ_s.
    #[must_use]
    pub const fn increment(&self) -> Vec3 {
        self.window[self.algorithm.past()]
    }

    /// Coefficients a_k of the rate polynomial ω̃(u) = Σ a_k u^k over the step (rad per step).
    fn coefficients(&self) -> [Vec3; MAX_WINDOW] {
        fn apply<const N: usize>(m: &[[f64; N]; N], w: &[Vec3; MAX_WINDOW]) -> [Vec3; MAX_WINDOW] {
            let mut a = [vec3::ZERO; MAX_WINDOW];
            for (ak, row) in a.iter_mut().zip(m.iter()) {
                for (j, c) in row.iter().enumerate() {
                    *ak = vec3::axpy(*ak, *c, w[j % MAX_WINDOW]);
                }
            }
            a
        }
        match self.algorithm {
            Algorithm::TwoSample => apply(&tables::TWO_SAMPLE_POLY, &self.window),
            Algorithm::Smoothed => apply(&tables::SMOOTHED_POLY, &self.window),
            Algorithm::Causal => apply(&tables::CAUSAL_POLY, &self.window),
        }
    }

    /// Rotation vector from t_s to t_s + τ·Tq (τ clamped to [0, 1]; body axes at t_s, rad): the rate
    /// polynomial's rotation over [0, τ] plus τ × (φ_s − the polynomial's rotation over the step),
    /// so that τ = 1 gives φ_s.
    #[must_use]
    pub fn partial_rotation_vector(&self, tau: f64) -> Vec3 {
        let tau = if tau.is_nan() { 0.0 } else { tau.clamp(0.0, 1.0) };
        let n = self.algorithm.window();
        let a = self.coefficients();
        let full = polynomial_rotation(&a[..n]);
        // Over [0, τ] in the variable v = u/τ: coefficients a_k τ^{k+1}.
        let mut scaled = [vec3::ZERO; MAX_WINDOW];
        let mut tp = tau;
        for (s, ak) in scaled.iter_mut().zip(a.iter()).take(n) {
            *s = vec3::scale(*ak, tp);
            tp *= tau;
        }
        let part = polynomial_rotation(&scaled[..n]);
        vec3::axpy(part, tau, vec3::sub(self.phi, full))
    }

    /// The rotation from t_s to t_s + τ·Tq: Λ(t_s + τ Tq) = Λ_s ∘ partial(τ).
    #[must_use]
    pub fn partial(&self, tau: f64) -> Quat {
        quat_of_rotvec(self.partial_rotation_vector(tau))
    }

    /// Body rate ω(t_s + τ·Tq) [rad/s] from the rate polynomial (τ clamped to [0, 1]), gyro period
    /// `tq_s`.
    #[must_use]
    pub fn rate(&self, tau: f64, tq_s: f64) -> Vec3 {
        let tau = if tau.is_nan() { 0.0 } else { tau.clamp(0.0, 1.0) };
        let n = self.algorithm.window();
        let a = self.coefficients();
        let mut w = vec3::ZERO;
        for ak in a[..n].iter().rev() {
            w = vec3::axpy(vec3::scale(w, tau), 1.0, *ak);
        }
        vec3::scale(w, 1.0 / tq_s)
    }
}

/// Steps composed between two rebases of a [`Propagator`].
pub const REBASE_STEPS: u32 = 64;

/// Λ_{s+1} = Λ_s ∘ ΔΛ_s with the product of the last few small rotations kept apart from the
/// reference attitude: a near-identity product has rounding errors of order ε·|angle|, so the
/// attitude collects one unit-quaternion rounding per [`REBASE_STEPS`] steps instead of per step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Propagator {
    reference: Quat,
    small: Quat,
    count: u32,
}

impl Propagator {
    /// Starts at attitude `q0`.
    #[must_use]
    pub fn new(q0: Quat) -> Self {
        Self { reference: q0, small: Quat::IDENTITY, count: 0 }
    }

    /// Applies ΔΛ on the right.
    pub fn apply(&mut self, dq: &Quat) {
        self.small = self.small.mul(dq);
        self.count += 1;
        if self.count >= REBASE_STEPS {
            self.rebase();
        }
    }

    fn rebase(&mut self) {
        let q = self.reference.mul(&self.small);
        self.reference = q.normalized().unwrap_or(self.reference);
        self.small = Quat::IDENTITY;
        self.count = 0;
    }

    /// The current attitude Λ_s (unit).
    #[must_use]
    pub fn attitude(&self) -> Quat {
        let q = self.reference.mul(&self.small);
        q.normalized().unwrap_or(self.reference)
    }
}
