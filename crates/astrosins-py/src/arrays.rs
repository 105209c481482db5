//! Shape checks and conversions between numpy arrays and the core's fixed-size types.

use astrosins_core::math::{Quat, Vec3};
use numpy::ndarray::{Array2, ArrayView2};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Checks that `a` has `cols` columns; names the argument in the error.
pub fn check_cols(name: &str, a: &ArrayView2<'_, f64>, cols: usize) -> PyResult<()> {
    if a.ncols() != cols {
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape (N, {cols}), got ({}, {})",
            a.nrows(),
            a.ncols()
        )));
    }
    Ok(())
}

/// Number of rows after broadcasting two arrays whose row counts are N and N, or 1 and N.
pub fn broadcast_rows(na: &str, a: usize, nb: &str, b: usize) -> PyResult<usize> {
    match (a, b) {
        (x, y) if x == y => Ok(x),
        (1, y) => Ok(y),
        (x, 1) => Ok(x),
        (x, y) => Err(PyValueError::new_err(format!(
            "{na} has {x} rows and {nb} has {y}: row counts must match (or one of them be 1)"
        ))),
    }
}

/// A gyro stream and a star stream as the core's types, owned (to be used with the GIL released).
pub struct GyroStar {
    pub t_gyro_s: Vec<f64>,
    pub dtheta_rad: Vec<Vec3>,
    pub t_star_s: Vec<f64>,
    pub q_star: Vec<Quat>,
}

/// Converts (t_gyro, dtheta (N, 3), t_star, q_star (M, 4)), checking the shapes; errors name the argument.
pub fn gyro_star(
    t_gyro: &PyReadonlyArray1<'_, f64>,
    dtheta: &PyReadonlyArray2<'_, f64>,
    t_star: &PyReadonlyArray1<'_, f64>,
    q_star: &PyReadonlyArray2<'_, f64>,
) -> PyResult<GyroStar> {
    let (dth, qs) = (dtheta.as_array(), q_star.as_array());
    check_cols("dtheta", &dth, 3)?;
    check_cols("q_star", &qs, 4)?;
    let out = GyroStar {
        t_gyro_s: t_gyro.as_array().iter().copied().collect(),
        dtheta_rad: (0..dth.nrows()).map(|i| row::<3>(&dth, i)).collect(),
        t_star_s: t_star.as_array().iter().copied().collect(),
        q_star: (0..qs.nrows()).map(|i| Quat(row::<4>(&qs, i))).collect(),
    };
    if out.t_star_s.len() != out.q_star.len() {
        return Err(PyValueError::new_err("t_star and q_star must have the same number of rows"));
    }
    Ok(out)
}

/// Row `i` of `a` as a fixed-size array, with row broadcasting (a single row serves every i).
#[inline]
pub fn row<const C: usize>(a: &ArrayView2<'_, f64>, i: usize) -> [f64; C] {
    let r = if a.nrows() == 1 { 0 } else { i };
    let mut out = [0.0; C];
    for (j, o) in out.iter_mut().enumerate() {
        *o = a[[r, j]];
    }
    out
}

/// Builds an (N, C) array from N fixed-size rows.
pub fn from_rows<const C: usize>(rows: &[[f64; C]]) -> Array2<f64> {
    let mut out = Array2::<f64>::zeros((rows.len(), C));
    for (i, r) in rows.iter().enumerate() {
        for (j, x) in r.iter().enumerate() {
            out[[i, j]] = *x;
        }
    }
    out
}

/// Maps each row of an (N, CI) array to a row of CO columns.
pub fn map_rows<'py, const CI: usize, const CO: usize>(
    py: Python<'py>,
    name: &str,
    a: PyReadonlyArray2<'py, f64>,
    f: impl Fn([f64; CI]) -> [f64; CO] + Send + Sync,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let a = a.as_array();
    check_cols(name, &a, CI)?;
    let mut out = Array2::<f64>::zeros((a.nrows(), CO));
    for (i, mut o) in out.rows_mut().into_iter().enumerate() {
        for (x, y) in o.iter_mut().zip(f(row::<CI>(&a, i))) {
            *x = y;
        }
    }
    Ok(out.into_pyarray(py))
}

/// Maps pairs of rows of two arrays (with row broadcasting) to rows of CO columns.
#[allow(clippy::too_many_arguments)]
pub fn map_rows2<'py, const CA: usize, const CB: usize, const CO: usize>(
    py: Python<'py>,
    na: &str,
    a: PyReadonlyArray2<'py, f64>,
    nb: &str,
    b: PyReadonlyArray2<'py, f64>,
    f: impl Fn([f64; CA], [f64; CB]) -> [f64; CO] + Send + Sync,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (a, b) = (a.as_array(), b.as_array());
    check_cols(na, &a, CA)?;
    check_cols(nb, &b, CB)?;
    let n = broadcast_rows(na, a.nrows(), nb, b.nrows())?;
    let mut out = Array2::<f64>::zeros((n, CO));
    for (i, mut o) in out.rows_mut().into_iter().enumerate() {
        for (x, y) in o.iter_mut().zip(f(row::<CA>(&a, i), row::<CB>(&b, i))) {
            *x = y;
        }
    }
    Ok(out.into_pyarray(py))
}
