//! PyO3 bindings of astrosins: thin wrappers, numpy in and out, the GIL released on long work.
//! No numerics here: every function forwards to `astrosins-core`, `astrosins-sim` or
//! `astrosins-calib`. One file per pipeline stage.
// PyO3's macros expand to code that trips these pedantic lints.
#![allow(clippy::useless_conversion)]

mod arrays;
mod baselines;
mod calib;
mod math;
mod noise;
mod observer;
mod rates;
mod residual;
mod retime;
mod sim;
mod sins;

use pyo3::prelude::*;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    math::register(m)?;
    sim::register(m)?;
    sins::register(m)?;
    baselines::register(m)?;
    calib::register(m)?;
    retime::register(m)?;
    rates::register(m)?;
    observer::register(m)?;
    noise::register(m)?;
    residual::register(m)?;
    Ok(())
}
