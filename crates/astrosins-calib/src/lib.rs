//! # astrosins-calib
//!
//! Offline (ground) processing: IB/AS misalignment and scale calibration (paper §8), the RTS
//! smoother, and the noise characterization of the sensors from their own telemetry (Allan
//! deviation and white spectral floor of the gyro, star-tracker noise per head). Heap allowed;
//! conventions of DESIGN.md §2 (CONVENTIONS.md).

pub mod alignment;
pub mod allan;
pub mod rate_residual;
pub mod smoother;
pub mod spectral;
pub mod star_noise;
pub mod star_offset;
pub mod star_time;
pub mod stats;
pub mod white_floor;
