//! # astrosins-sim
//!
//! Truth motion of an agile satellite, the IB model of the paper's eq. (1), the AS heads, TOML
//! scenarios. Conventions of DESIGN.md §2 (CONVENTIONS.md): quaternions scalar first, Hamilton
//! product, Λ maps body to inertial components, Λ̇ = ½ Λ ∘ ω; SI units inside.
//!
//! ```no_run
//! let s = astrosins_sim::Scenario::from_toml_str(astrosins_sim::PAPER_SCENARIO).unwrap();
//! let sim = astrosins_sim::simulate(&s);
//! assert_eq!(sim.gyro.t.len(), 7680);
//! ```
//!
//! Clocks: gyro rows at t_s = s·Tq (s = 1..=N, the end of each increment); star rows at t = k·To
//! (k = 0..=K, including t = 0); truth at t = 0 and at every gyro time.

pub mod error;
pub mod gyro;
pub mod jitter;
pub mod motion;
pub mod quadrature;
pub mod rng;
pub mod scenario;
pub mod star;
pub mod truth;

pub use error::ScenarioError;
pub use gyro::{GyroModel, GyroOutput};
pub use jitter::JitterTone;
pub use motion::{Motion, MotionLaw, MotionSegment, SegmentKind};
pub use scenario::Scenario;
pub use star::{HeadModel, StarOutput, StarSample};
pub use truth::TruthGrid;

use astrosins_core::math::{Quat, Vec3};

/// The paper's §9 scenario (the embedded default; Python reads it through the bindings).
pub const PAPER_SCENARIO: &str = include_str!("../scenarios/paper.toml");
/// An agile scenario with other b, m, Δ, motion and a 64 Hz gyro.
pub const AGILE_SCENARIO: &str = include_str!("../scenarios/agile.toml");
/// The agile scenario with reaction-wheel / solar-array jitter tones (1.7–12 Hz).
pub const AGILE_JITTER_SCENARIO: &str = include_str!("../scenarios/agile-jitter.toml");

/// Truth samples.
#[derive(Debug, Clone, Default)]
pub struct TruthOutput {
    /// t = 0 and every gyro time, s.
    pub t: Vec<f64>,
    /// Λ(t), body relative to inertial.
    pub q: Vec<Quat>,
    /// ω(t), body axes, rad/s.
    pub omega: Vec<Vec3>,
}

/// Everything one simulated pass holds.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// Truth at t = 0 and the gyro times.
    pub truth: TruthOutput,
    /// IB increments.
    pub gyro: GyroOutput,
    /// AS: combined and per head.
    pub star: StarOutput,
    /// The integrated truth (sampler at arbitrary times with [`Simulation::truth_at`]).
    pub grid: TruthGrid,
}

impl Simulation {
    /// True (Λ, ω) at any t ∈ [0, T].
    pub fn truth_at(&self, scenario: &Scenario, t: f64) -> (Quat, Vec3) {
        let w = |x: f64| scenario.motion.omega(x);
        (self.grid.at(&w, scenario.motion.breakpoints(), t), w(t))
    }
}

/// Integrates the truth of a scenario on its gyro grid.
pub fn integrate_truth(s: &Scenario) -> TruthGrid {
    let w = |t: f64| s.motion.omega(t);
    TruthGrid::integrate(&w, s.motion.breakpoints(), s.initial_quaternion, s.tq_s, s.n_gyro(), s.substeps_per_tq)
}

/// Simulates a validated scenario: truth, IB (eq. (1)) and AS.
pub fn simulate(s: &Scenario) -> Simulation {
    let n = s.n_gyro();
    let grid = integrate_truth(s);
    let t: Vec<f64> = (0..=n).map(|k| k as f64 * s.tq_s).collect();
    let omega: Vec<Vec3> = t.iter().map(|&x| s.motion.omega(x)).collect();
    let truth = TruthOutput { q: grid.quaternions().to_vec(), t, omega };
    let gyro = gyro::simulate_gyro(&s.gyro, &s.motion, s.tq_s, n, s.seed);
    // Star times k·To are grid points (To is a multiple of Tq): index k·(To/Tq).
    let ratio = (s.to_s / s.tq_s).round() as usize;
    let ns = s.n_star();
    let st: Vec<f64> = (0..ns).map(|k| k as f64 * s.to_s).collect();
    let sq: Vec<Quat> = (0..ns).map(|k| grid.at_index(k * ratio)).collect();
    let sw: Vec<Vec3> = st.iter().map(|&x| s.motion.omega(x)).collect();
    let star = star::simulate_star(&s.heads, &s.star_outages_s, &st, &sq, &sw, s.to_s, s.seed);
    Simulation { truth, gyro, star, grid }
}
