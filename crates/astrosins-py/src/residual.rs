//! Binding of the rate-residual check (`astrosins_calib::rate_residual`): do the star-minus-gyro
//! residuals grow with the body rotation (a missing scale or misalignment calibration)? Thin:
//! numerics in the calib crate; the Python front is `astrosins.runreport`.

use crate::arrays::{from_rows, gyro_star, GyroStar};
use astrosins_calib::rate_residual::{fit_rate_residuals, pair_residuals, Pair};
use astrosins_calib::star_noise::GyroTrack;
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::Quat;
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The fit `e = c + A θ` of the residuals of consecutive star samples of each head (`head` index per
/// row; the rows of one head in time order, valid ones only) against the gyro rotation between them,
/// increments corrected with (m, Δ). None when the pass has too few pairs or no rotation; else a dict
/// with `pairs`, `used`, `slope` (3, 3), `intercept_rad`, `chi2`, `residual_sigma_rad`,
/// `induced_p95_rad`, `induced_rms_rad`, `scale_error`, `misalignment_rad`.
#[pyfunction]
#[pyo3(signature = (t_gyro, dtheta, t_star, q_star, head, *, scale_error, misalignment_rad))]
#[allow(clippy::too_many_arguments)]
fn star_rate_residuals<'py>(
    py: Python<'py>,
    t_gyro: PyReadonlyArray1<'py, f64>,
    dtheta: PyReadonlyArray2<'py, f64>,
    t_star: PyReadonlyArray1<'py, f64>,
    q_star: PyReadonlyArray2<'py, f64>,
    head: PyReadonlyArray1<'py, i64>,
    scale_error: f64,
    misalignment_rad: [f64; 3],
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let GyroStar { t_gyro_s: tg, dtheta_rad: inc, t_star_s: ts, q_star: q } =
        gyro_star(&t_gyro, &dtheta, &t_star, &q_star)?;
    let hd: Vec<i64> = head.as_array().iter().copied().collect();
    if hd.len() != q.len() {
        return Err(PyValueError::new_err("t_star, q_star and head must have the same number of rows"));
    }
    let cal = GyroCalibration { scale_error, misalignment_rad };
    let fit = py.detach(|| {
        let track = GyroTrack::new(&tg, &inc, &cal)?;
        let mut heads = hd.clone();
        heads.sort_unstable();
        heads.dedup();
        let mut pairs: Vec<Pair> = Vec::new();
        for h in heads {
            let rows: Vec<usize> = (0..ts.len()).filter(|&i| hd[i] == h).collect();
            let t: Vec<f64> = rows.iter().map(|&i| ts[i]).collect();
            let qh: Vec<Quat> = rows.iter().map(|&i| q[i]).collect();
            pairs.extend(pair_residuals(&track, &t, &qh));
        }
        fit_rate_residuals(&pairs)
    });
    let Some(f) = fit else { return Ok(None) };
    let out = PyDict::new(py);
    out.set_item("pairs", f.pairs)?;
    out.set_item("used", f.used)?;
    out.set_item("slope", from_rows(&f.slope).into_pyarray(py))?;
    out.set_item("intercept_rad", f.intercept_rad.to_vec())?;
    out.set_item("chi2", f.chi2)?;
    out.set_item("residual_sigma_rad", f.residual_sigma_rad.to_vec())?;
    out.set_item("induced_p95_rad", f.induced_p95_rad)?;
    out.set_item("induced_rms_rad", f.induced_rms_rad)?;
    out.set_item("scale_error", f.scale_error())?;
    out.set_item("misalignment_rad", f.misalignment_rad().to_vec())?;
    Ok(Some(out))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(star_rate_residuals, m)?)?;
    Ok(())
}
