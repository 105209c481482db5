//! Fixed-step integration of the attitude kinematics: Dormand–Prince 5(4) of the MRP kinematics
//! (paper §6) and the strapdown algorithms at the gyro rate.

pub mod dopri5;
pub mod strapdown;
mod strapdown_tables;
