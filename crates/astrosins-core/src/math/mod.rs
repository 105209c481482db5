//! Attitude mathematics with the conventions of DESIGN.md §2 (see CONVENTIONS.md).

pub mod mat3;
pub mod mat6;
pub mod mrp;
pub mod quat;
pub mod vec3;

pub use mat3::Mat3;
pub use mat6::Mat6;
pub use quat::{attitude_error, error_vector, Quat};
pub use vec3::Vec3;

/// Arcseconds per radian (180·3600/π).
pub const ARCSEC_PER_RAD: f64 = 206_264.806_247_096_36;
/// Radians per arcsecond.
pub const RAD_PER_ARCSEC: f64 = 1.0 / ARCSEC_PER_RAD;
/// Radians per degree.
pub const RAD_PER_DEG: f64 = core::f64::consts::PI / 180.0;
