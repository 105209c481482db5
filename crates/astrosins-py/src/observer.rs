//! Bindings of the observer design helpers (`astrosins_core::correct::luenberger`): the gains of the
//! paper's stationary Luenberger observer, by pole placement or as the steady state of the per-axis
//! Kalman recursion. Configuration-time functions; thin.

use astrosins_core::correct::luenberger::{double_pole_gains, steady_state, NoiseModel};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// (g1, g2 [1/s]) of a critically damped double pole of time constant `tau_s` at the correction
/// period `to_s` (`luenberger::double_pole_gains`).
#[pyfunction]
fn luenberger_double_pole_gains(tau_s: f64, to_s: f64) -> PyResult<(f64, f64)> {
    double_pole_gains(tau_s, to_s)
        .ok_or_else(|| PyValueError::new_err(format!("tau_s = {tau_s}, to_s = {to_s}: both must be finite and > 0")))
}

/// (g1, g2 [1/s]) of the steady-state per-axis Kalman recursion for the sensor noise (ARW [rad/√s],
/// RRW [rad/s/√s], AS 1σ [rad]) at `to_s` (`luenberger::steady_state`, iterated to 1e-12).
#[pyfunction]
fn luenberger_steady_state_gains(
    arw_rad_rt_s: f64,
    rrw_rad_s_rt_s: f64,
    star_noise_rad: f64,
    to_s: f64,
) -> PyResult<(f64, f64)> {
    let ok = |x: f64| x.is_finite() && x >= 0.0;
    if !(ok(arw_rad_rt_s) && ok(rrw_rad_s_rt_s) && star_noise_rad.is_finite() && star_noise_rad > 0.0 && to_s > 0.0) {
        return Err(PyValueError::new_err("noise values must be finite and ≥ 0 (AS noise and To > 0)"));
    }
    let noise = NoiseModel { arw_rad_rt_s, rrw_rad_s_rt_s, star_noise_rad };
    Ok(steady_state(&noise, to_s, 10_000_000, 1e-12).0)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(luenberger_double_pole_gains, m)?)?;
    m.add_function(wrap_pyfunction!(luenberger_steady_state_gains, m)?)?;
    Ok(())
}
