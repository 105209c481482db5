//! Astronomical correction of the IB: Luenberger observer and drift forecast (paper §7), and the
//! MEKF baseline (Lefferts, Markley & Shuster 1982).

pub mod error_state;
pub mod forecast;
pub mod luenberger;
pub mod mekf;
