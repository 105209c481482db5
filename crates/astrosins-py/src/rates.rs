//! Binding of the node-rate filter (`astrosins_core::sins::rate::NodeRate`): the body rate ω̂_raw
//! (no bias) at given gyro-clock instants from the calibrated increments, causal (the window ends at
//! the instant) or centred (zero phase). It gives every estimator's output rows the same rate
//! reconstruction (docs/baselines.md, "Rates"). Thin: numerics in the core.

use crate::arrays::{check_cols, from_rows, row};
use astrosins_core::calibration::{GyroCalibration, IncrementCorrector};
use astrosins_core::sins::rate::NodeRate;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A row time further than this from a gyro node (a gyro time tag, or t_gyro[0] − Tq) is refused [s].
const NODE_TOL_S: f64 = 1e-6;

/// ω̂_raw [rad/s, body axes] at the instants `t_rows` (each a gyro node: a gyro time tag, or the
/// start of the first increment) from the increments `dtheta` (gyro axes, row s over
/// `(t_gyro[s] − Tq, t_gyro[s]]`) corrected with (m, Δ): the Savitzky–Golay derivative of the
/// accumulated angle over `window` nodes of a rate polynomial of order `rate_order`, ending at the
/// instant (`causal`) or centred on it. Nodes are found by their time tags, so a gap in the gyro
/// stream (lost increments, bridged by the estimators) is allowed; a window across it takes the
/// increments on either side as consecutive (the estimators flag those rows until re-acquisition). Returns (M, 3); a `ValueError` names the row (from 1) that is
/// not a gyro node.
#[pyfunction]
#[pyo3(signature = (t_gyro, dtheta, t_rows, *, tq_s, window, rate_order, causal, scale_error, misalignment_rad))]
#[allow(clippy::too_many_arguments)]
fn node_rates<'py>(
    py: Python<'py>,
    t_gyro: PyReadonlyArray1<'py, f64>,
    dtheta: PyReadonlyArray2<'py, f64>,
    t_rows: PyReadonlyArray1<'py, f64>,
    tq_s: f64,
    window: usize,
    rate_order: usize,
    causal: bool,
    scale_error: f64,
    misalignment_rad: [f64; 3],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (tg, dth, tr) = (t_gyro.as_array(), dtheta.as_array(), t_rows.as_array());
    check_cols("dtheta", &dth, 3)?;
    if tg.len() != dth.nrows() {
        return Err(PyValueError::new_err(format!(
            "t_gyro has {} rows and dtheta {}: one time per increment expected",
            tg.len(),
            dth.nrows()
        )));
    }
    if !(tq_s.is_finite() && tq_s > 0.0) {
        return Err(PyValueError::new_err(format!("tq_s = {tq_s}: must be finite and > 0")));
    }
    let filter = NodeRate::for_rate_order(window, rate_order, causal)
        .map_err(|e| PyValueError::new_err(format!("node_rates(window={window}, rate_order={rate_order}): {e:?}")))?;
    let n = tg.len();
    let t_start = tg.first().map_or(0.0, |t| t - tq_s);
    let mut nodes = Vec::with_capacity(tr.len());
    let times = tg.as_slice().map_or_else(|| tg.to_vec(), <[f64]>::to_vec);
    for (i, &t) in tr.iter().enumerate() {
        let k = times.partition_point(|&x| x < t - NODE_TOL_S);
        let node = if n > 0 && (t - t_start).abs() <= NODE_TOL_S {
            Some(0)
        } else if k < n && (times[k] - t).abs() <= NODE_TOL_S {
            Some(k as u64 + 1)
        } else {
            None
        };
        let Some(g) = node else {
            return Err(PyValueError::new_err(format!(
                "t_rows row {}: t = {t} s is not a gyro node (a gyro time tag, or t_gyro[0] − Tq)",
                i + 1
            )));
        };
        nodes.push(g);
    }
    let corrector = IncrementCorrector::new(&GyroCalibration { scale_error, misalignment_rad });
    let incr: Vec<[f64; 3]> = (0..n).map(|i| corrector.apply(row::<3>(&dth, i))).collect();
    let mut out = vec![[0.0; 3]; nodes.len()];
    py.detach(|| filter.rates_at(&nodes, &incr, tq_s, &mut out));
    Ok(from_rows(&out).into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(node_rates, m)?)?;
    Ok(())
}
