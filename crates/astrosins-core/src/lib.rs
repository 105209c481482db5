//! # astrosins-core
//!
//! The onboard algorithms of astrosins: `#![no_std]`, no heap, floats through `libm`, fixed
//! work per sample and no panic in the per-sample path. One module per pipeline stage
//! (DESIGN.md §1, §4); conventions of DESIGN.md §2, restated in CONVENTIONS.md:
//! quaternions scalar first with the Hamilton product, `v_I = Λ ∘ v_B ∘ Λ̃`, `Λ̇ = ½ Λ ∘ ω_b`,
//! SI units inside (rad, rad/s, s).
#![no_std]
#![forbid(unsafe_code)]

pub mod bound;
pub mod calibration;
pub mod correct;
pub mod filter;
pub mod integrate;
pub mod math;
pub mod quest;
pub mod rate;
pub mod retime;
pub mod ring;
pub mod screen;
pub mod sins;
