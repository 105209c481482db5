//! Binding of the AS retiming (`astrosins_core::retime`): star quaternions carried from their own
//! time tags to gyro-clock instants with the calibrated gyro increments. Thin: numerics in the core.

use crate::arrays::{check_cols, from_rows, row};
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::Quat;
use astrosins_core::retime::{retime_batch, GyroSpan, RetimeError, MAX_SPAN_INCREMENTS};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Star row k, measured at `t_star[k]`, carried to `t_target[k]` where `mask[k]` (other rows are
/// copied): `Λ(t_target) = Λ(t_star) ∘ R(t_star → t_target)` from the increments `dtheta` (gyro
/// axes, over `(t_gyro[s−1], t_gyro[s]]`) corrected with (m, Δ) and `bias_rad_s` added. Returns the
/// (M, 4) quaternions; a `ValueError` names the star row (counted from 1, as every message of
/// astrosins) that cannot be carried.
#[pyfunction]
#[pyo3(signature = (t_gyro, dtheta, t_star, q_star, t_target, mask, *, scale_error, misalignment_rad, bias_rad_s))]
#[allow(clippy::too_many_arguments)]
fn retime_star<'py>(
    py: Python<'py>,
    t_gyro: PyReadonlyArray1<'py, f64>,
    dtheta: PyReadonlyArray2<'py, f64>,
    t_star: PyReadonlyArray1<'py, f64>,
    q_star: PyReadonlyArray2<'py, f64>,
    t_target: PyReadonlyArray1<'py, f64>,
    mask: PyReadonlyArray1<'py, bool>,
    scale_error: f64,
    misalignment_rad: [f64; 3],
    bias_rad_s: [f64; 3],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (tg, dth, ts, qs, tt, mk) = (
        t_gyro.as_array(),
        dtheta.as_array(),
        t_star.as_array(),
        q_star.as_array(),
        t_target.as_array(),
        mask.as_array(),
    );
    check_cols("dtheta", &dth, 3)?;
    check_cols("q_star", &qs, 4)?;
    let tg: Vec<f64> = tg.iter().copied().collect();
    let inc: Vec<[f64; 3]> = (0..dth.nrows()).map(|i| row::<3>(&dth, i)).collect();
    let ts: Vec<f64> = ts.iter().copied().collect();
    let tt: Vec<f64> = tt.iter().copied().collect();
    let mk: Vec<bool> = mk.iter().copied().collect();
    let q: Vec<Quat> = (0..qs.nrows()).map(|i| Quat(row::<4>(&qs, i))).collect();
    let cal = GyroCalibration { scale_error, misalignment_rad };
    let mut out = vec![Quat::IDENTITY; q.len()];
    let res = py.detach(|| {
        let span = GyroSpan::new(&tg, &inc, &cal, bias_rad_s)?;
        retime_batch(&span, &ts, &q, &tt, &mk, &mut out)
    });
    res.map_err(|e| PyValueError::new_err(message(&e)))?;
    let rows: Vec<[f64; 4]> = out.iter().map(|q| q.0).collect();
    Ok(from_rows(&rows).into_pyarray(py))
}

/// The core's message with the star row counted from 1 (the core's `index` is 0-based).
fn message(e: &RetimeError) -> String {
    match *e {
        RetimeError::OutOfSpan { index } => {
            format!("retime: star row {}: instant outside the gyro increments' time span", index + 1)
        }
        RetimeError::SpanTooLong { index } => {
            format!("retime: star row {}: more than {MAX_SPAN_INCREMENTS} increments to the target", index + 1)
        }
        RetimeError::BadQuaternion { index } => {
            format!("retime: star row {}: not a finite unit quaternion", index + 1)
        }
        RetimeError::Length | RetimeError::GyroTime => e.to_string(),
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(retime_star, m)?)?;
    Ok(())
}
