//! The tests' reproducible Gaussian source (shared by the test files of this crate).

use astrosins_core::math::Vec3;

/// SplitMix64 (Steele, Lea & Flood 2014) + Box–Muller: a reproducible Gaussian source.
pub struct Rng(pub u64);

impl Rng {
    /// Uniform on [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        (-2.0 * u.ln()).sqrt() * (2.0 * core::f64::consts::PI * self.uniform()).cos()
    }

    /// Three independent normals of standard deviation `s`.
    #[allow(dead_code)] // not every test file draws vectors
    pub fn vec(&mut self, s: f64) -> Vec3 {
        [s * self.normal(), s * self.normal(), s * self.normal()]
    }
}
