//! Helpers of the strapdown validation (`val_strapdown.rs`) and of the table generator
//! (`examples/strapdown_tables.rs`, via `#[path]`): analytic coning with exactly reduced phases,
//! pure-inertial runs of an [`Algorithm`], the analytic roundoff floor.
#![allow(dead_code, clippy::unwrap_used)]

use astrosins_core::integrate::strapdown::{Algorithm, Propagator, REBASE_STEPS};
use astrosins_core::math::{vec3, Quat, Vec3};

/// Coning of half-cone angle θ at a rational frequency `num/den` Hz seen by an integer-rate gyro
/// `gyro_hz`: Λ(t) = R_z(Ωt) ∘ R_x(θ) ∘ R_z(−Ωt) = (cos θ/2, sin θ/2 cos Ωt, sin θ/2 sin Ωt, 0),
/// ω_b = Ω (−sin θ sin Ωt, sin θ cos Ωt, cos θ − 1). Phases at nodes and mid-steps are reduced to
/// [0, 1) cycles in integer arithmetic before the one rounding, so the truth carries no
/// Ω·t-proportional rounding.
#[derive(Clone, Copy, Debug)]
pub struct Coning {
    pub theta: f64,
    pub num: i64,
    pub den: i64,
    pub gyro_hz: i64,
}

impl Coning {
    pub fn new(theta: f64, cone_hz: f64, gyro_hz: i64) -> Self {
        // Cone frequencies of the grid are multiples of 0.1 Hz.
        let den = 10;
        let num = (cone_hz * den as f64).round() as i64;
        Self { theta, num, den, gyro_hz }
    }

    pub fn tq(&self) -> f64 {
        1.0 / self.gyro_hz as f64
    }

    pub fn cone_hz(&self) -> f64 {
        self.num as f64 / self.den as f64
    }

    /// Phase Ω·t (rad) at t = k/(2·gyro_hz), reduced exactly.
    fn half_phase(&self, k: i64) -> f64 {
        let period = 2 * self.den * self.gyro_hz;
        let r = (k * self.num).rem_euclid(period);
        2.0 * core::f64::consts::PI * (r as f64 / period as f64)
    }

    /// Λ at node s (t = s·Tq).
    pub fn q(&self, s: i64) -> Quat {
        let p = self.half_phase(2 * s);
        let h = 0.5 * self.theta;
        Quat([h.cos(), h.sin() * p.cos(), h.sin() * p.sin(), 0.0])
    }

    /// Exact increment over step s, [s·Tq, (s+1)·Tq]: ∫ω dt in closed form.
    pub fn increment(&self, s: i64) -> Vec3 {
        let m = self.half_phase(2 * s + 1);
        let lam = 2.0 * core::f64::consts::PI * self.cone_hz() * self.tq();
        let hw = (0.5 * lam).sin();
        let st = self.theta.sin();
        let h = (0.5 * self.theta).sin();
        [-2.0 * st * m.sin() * hw, 2.0 * st * m.cos() * hw, -2.0 * h * h * lam]
    }
}

/// Error angle of `q_est` against `q_ref` (rad).
pub fn angle_error(q_ref: &Quat, q_est: &Quat) -> f64 {
    vec3::norm(q_ref.conj_mul(q_est).to_rotvec())
}

/// Runs `alg` in pure inertial mode over steps 0..n from Λ(0) = q(0), with increments from
/// `inc(s)` (steps before 0 and after n − 1 are supplied too: the window is always full), and
/// returns (final error, largest error) [rad] against `q(s)` at every node.
pub fn run(alg: Algorithm, n: i64, inc: impl Fn(i64) -> Vec3, q: impl Fn(i64) -> Quat) -> (f64, f64) {
    let (past, w) = (alg.past() as i64, alg.window());
    let mut window: Vec<Vec3> = (-past..-past + w as i64).map(&inc).collect();
    let mut prop = Propagator::new(q(0));
    let mut worst = 0.0f64;
    let mut last = 0.0;
    for s in 0..n {
        let step = alg.step(&window).unwrap_or_else(|| unreachable!("window rejected at step {s}"));
        prop.apply(&step.rotation());
        last = angle_error(&q(s + 1), &prop.attitude());
        worst = worst.max(last);
        window.remove(0);
        window.push(inc(s + 1 + alg.future() as i64));
    }
    (last, worst)
}

/// Analytic bound of the rounding in a run of `n` steps that turns through `total_angle` =
/// Σ|θ_s| [rad]: a unit-quaternion product and normalisation (≤ 8ε in angle, ε = 2⁻⁵³) per rebase
/// of the [`Propagator`], at the end and in the truth, plus ≤ 4ε relative in each step's rotation
/// vector, all added up as if they never cancelled.
pub fn roundoff_floor(n: i64, total_angle: f64) -> f64 {
    let eps = f64::EPSILON / 2.0;
    let rebases = n as f64 / f64::from(REBASE_STEPS) + 3.0;
    8.0 * eps * rebases + 4.0 * eps * total_angle
}
