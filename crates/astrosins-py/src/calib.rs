//! Bindings of the offline calibration: `astrosins_calib::alignment`.
//!
//! One function, `calibrate_gyro`, returns plain dicts of floats and numpy arrays; the Python
//! front (`astrosins.calibrate`) turns them into the shared `Calibration` container.

use crate::arrays::{check_cols, from_rows, row};
use astrosins_calib::alignment::{
    self, AlignmentConfig, CalibError, GyroRate, JointEstimate, PaperEstimate, RateNoise, RigidEstimate, SigmaSource,
    Unobservable, Weighting,
};
use astrosins_core::math::{Quat, Vec3};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

fn vec_list<'py>(py: Python<'py>, v: &Vec3) -> PyResult<Bound<'py, PyList>> {
    PyList::new(py, v.iter().copied())
}

fn paper_dict<'py>(py: Python<'py>, p: &PaperEstimate) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("scale_error", p.calibration.scale_error)?;
    d.set_item("misalignment_rad", vec_list(py, &p.calibration.misalignment_rad)?)?;
    d.set_item("misalignment_quaternion", PyList::new(py, p.misalignment_quaternion.0.iter().copied())?)?;
    d.set_item("bias_rad_s", vec_list(py, &p.bias_rad_s)?)?;
    d.set_item("bias_estimated", p.bias_estimated)?;
    d.set_item("samples", p.samples)?;
    d.set_item("bias_samples", p.bias_samples)?;
    d.set_item("iterations", p.iterations)?;
    d.set_item("ratio_mean", p.ratio_mean)?;
    d.set_item("ratio_std", p.ratio_std)?;
    d.set_item("ratio_median", p.ratio_median)?;
    d.set_item("quest_loss", p.quest_loss)?;
    d.set_item("residual_rms_rad_s", vec_list(py, &p.residual_rms_rad_s)?)?;
    d.set_item("scale_error_sigma", p.scale_error_sigma)?;
    d.set_item("misalignment_sigma_rad", vec_list(py, &p.misalignment_sigma_rad)?)?;
    d.set_item("scale_error_sigma_corr", p.scale_error_sigma_corr)?;
    d.set_item("misalignment_sigma_corr_rad", vec_list(py, &p.misalignment_sigma_corr_rad)?)?;
    Ok(d)
}

fn joint_dict<'py>(py: Python<'py>, j: &JointEstimate) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("scale_error", j.calibration.scale_error)?;
    d.set_item("misalignment_rad", vec_list(py, &j.calibration.misalignment_rad)?)?;
    d.set_item("misalignment_quaternion", PyList::new(py, j.misalignment_quaternion.0.iter().copied())?)?;
    d.set_item("matrix", from_rows(&j.matrix).into_pyarray(py))?;
    d.set_item("offset_rad_s", vec_list(py, &j.offset_rad_s)?)?;
    d.set_item("bias_rad_s", vec_list(py, &j.bias_rad_s)?)?;
    d.set_item("samples", j.samples)?;
    d.set_item("residual_rms_rad_s", vec_list(py, &j.residual_rms_rad_s)?)?;
    d.set_item("scale_error_sigma", j.scale_error_sigma)?;
    d.set_item("misalignment_sigma_rad", vec_list(py, &j.misalignment_sigma_rad)?)?;
    d.set_item("bias_sigma_rad_s", vec_list(py, &j.bias_sigma_rad_s)?)?;
    d.set_item("scale_error_sigma_corr", j.scale_error_sigma_corr)?;
    d.set_item("misalignment_sigma_corr_rad", vec_list(py, &j.misalignment_sigma_corr_rad)?)?;
    d.set_item("bias_sigma_corr_rad_s", vec_list(py, &j.bias_sigma_corr_rad_s)?)?;
    d.set_item("nonorthogonal", from_rows(&j.nonorthogonal).into_pyarray(py))?;
    d.set_item("nonorthogonal_max", j.nonorthogonal_max)?;
    Ok(d)
}

fn mat4<'py>(py: Python<'py>, m: &[[f64; 4]; 4]) -> Bound<'py, numpy::PyArray2<f64>> {
    from_rows(m).into_pyarray(py)
}

fn rigid_dict<'py>(py: Python<'py>, j: &RigidEstimate) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("scale_error", j.calibration.scale_error)?;
    d.set_item("misalignment_rad", vec_list(py, &j.calibration.misalignment_rad)?)?;
    d.set_item("misalignment_quaternion", PyList::new(py, j.misalignment_quaternion.0.iter().copied())?)?;
    d.set_item("bias_rad_s", vec_list(py, &j.bias_rad_s)?)?;
    d.set_item("samples", j.samples)?;
    d.set_item("iterations", j.iterations)?;
    d.set_item("residual_rms_rad_s", vec_list(py, &j.residual_rms_rad_s)?)?;
    d.set_item("covariance_m_delta", mat4(py, &j.covariance_m_delta))?;
    d.set_item("scale_error_sigma", j.scale_error_sigma)?;
    d.set_item("misalignment_sigma_rad", vec_list(py, &j.misalignment_sigma_rad)?)?;
    d.set_item("bias_sigma_rad_s", vec_list(py, &j.bias_sigma_rad_s)?)?;
    d.set_item(
        "sigma_source",
        match j.sigma_source {
            SigmaSource::NoiseModel => "noise_model",
            SigmaSource::NeweyWest => "newey_west",
        },
    )?;
    d.set_item("scale_error_sigma_white", j.scale_error_sigma_white)?;
    d.set_item("misalignment_sigma_white_rad", vec_list(py, &j.misalignment_sigma_white_rad)?)?;
    d.set_item("bias_knots_t_s", PyList::new(py, j.bias_knots_t_s.iter().copied())?)?;
    d.set_item("bias_knots_rad_s", from_rows(&j.bias_knots_rad_s).into_pyarray(py))?;
    d.set_item("bias_rrw_rad_s_rt_s", j.bias_rrw_rad_s_rt_s)?;
    d.set_item("bias_rrw_learned", j.bias_rrw_learned)?;
    d.set_item("bias_rrw_interval_rad_s_rt_s", j.bias_rrw_interval_rad_s_rt_s)?;
    d.set_item("noise_chi2_per_dof", j.noise_chi2_per_dof)?;
    d.set_item("noise_inflated_samples", j.noise_inflated_samples)?;
    match &j.crb {
        Some(c) => {
            let crb = PyDict::new(py);
            crb.set_item("constant_bias", mat4(py, &c.constant_bias))?;
            crb.set_item("bias_random_walk", mat4(py, &c.bias_random_walk))?;
            d.set_item("crb", crb)?;
        }
        None => d.set_item("crb", py.None())?,
    }
    Ok(d)
}

fn unobservable_names(params: &[Unobservable]) -> Vec<String> {
    params.iter().map(ToString::to_string).collect()
}

fn error_dict<'py>(py: Python<'py>, e: &CalibError) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("error", e.to_string())?;
    if let CalibError::Unobservable { params, .. } = e {
        d.set_item("unobservable", unobservable_names(params))?;
    }
    Ok(d)
}

/// Offline calibration of the gyro scale error m and the IB/AS misalignment Δ (paper §8).
///
/// gyro_t (N,), gyro_dtheta (N, 3) increments [rad] in gyro axes over (t − Tq, t];
/// star_t (K,), star_q (K, 4) scalar-first body quaternions; star_valid (K,) optional (nonzero =
/// usable). `weighting`: "uniform", "local", "per_sample" or "correlated" (the last two need the noise
/// model: `star_cov_rad2` (3, 3) body axes at zero rate, `star_rate_gain_s_per_rad`,
/// `gyro_arw2_rad2_s`, `gyro_quant2_rad2`, `gyro_rrw2_rad2_s3` (None: learned from the pass, 0: a
/// constant bias)); given with another weighting, the noise model adds the
/// Cramér–Rao bound. Returns a dict with "rates", "observability", "paper", "joint" and "rigid"; an
/// estimator the data cannot support holds {"error", "unobservable"} instead of numbers. Bad input
/// or settings raise ValueError.
#[pyfunction]
#[pyo3(signature = (gyro_t, gyro_dtheta, star_t, star_q, star_valid=None, *, sg_half_window=6, sg_order=5,
    min_rate_rad_s=None, bias_max_rate_rad_s=None, iterations=10, min_rate_spread_rad_s=None,
    gyro_rate="same_filter", weighting="uniform", bias_knot_spacing_s=None, star_cov_rad2=None,
    star_rate_gain_s_per_rad=0.0, gyro_arw2_rad2_s=0.0, gyro_quant2_rad2=0.0, gyro_rrw2_rad2_s3=None))]
#[allow(clippy::too_many_arguments)]
fn calibrate_gyro<'py>(
    py: Python<'py>,
    gyro_t: PyReadonlyArray1<'py, f64>,
    gyro_dtheta: PyReadonlyArray2<'py, f64>,
    star_t: PyReadonlyArray1<'py, f64>,
    star_q: PyReadonlyArray2<'py, f64>,
    star_valid: Option<PyReadonlyArray1<'py, f64>>,
    sg_half_window: usize,
    sg_order: usize,
    min_rate_rad_s: Option<f64>,
    bias_max_rate_rad_s: Option<f64>,
    iterations: usize,
    min_rate_spread_rad_s: Option<f64>,
    gyro_rate: &str,
    weighting: &str,
    bias_knot_spacing_s: Option<f64>,
    star_cov_rad2: Option<PyReadonlyArray2<'py, f64>>,
    star_rate_gain_s_per_rad: f64,
    gyro_arw2_rad2_s: f64,
    gyro_quant2_rad2: f64,
    gyro_rrw2_rad2_s3: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = AlignmentConfig::default();
    let gyro_rate = match gyro_rate {
        "same_filter" => GyroRate::SameFilter,
        "increment_mean" => GyroRate::IncrementMean,
        other => {
            return Err(PyValueError::new_err(format!(
                "gyro_rate: {other:?} (choose \"same_filter\" or \"increment_mean\")"
            )))
        }
    };
    let weighting = match weighting {
        "uniform" => Weighting::Uniform,
        "local" => Weighting::Local,
        "per_sample" => Weighting::PerSample,
        "correlated" => Weighting::Correlated,
        other => {
            return Err(PyValueError::new_err(format!(
                "weighting: {other:?} (choose \"uniform\", \"local\", \"per_sample\" or \"correlated\")"
            )))
        }
    };
    let noise = match star_cov_rad2 {
        Some(c) => {
            let c = c.as_array();
            if c.shape() != [3, 3] {
                return Err(PyValueError::new_err(format!(
                    "star_cov_rad2: expected shape (3, 3), got {:?}",
                    c.shape()
                )));
            }
            Some(RateNoise {
                star_cov_rad2: std::array::from_fn(|i| std::array::from_fn(|j| c[[i, j]])),
                star_rate_gain_s_per_rad,
                gyro_arw2_rad2_s,
                gyro_quant2_rad2,
                gyro_rrw2_rad2_s3,
            })
        }
        None => None,
    };
    let cfg = AlignmentConfig {
        sg_half_window,
        sg_order,
        min_rate_rad_s: min_rate_rad_s.unwrap_or(d.min_rate_rad_s),
        bias_max_rate_rad_s: bias_max_rate_rad_s.unwrap_or(d.bias_max_rate_rad_s),
        iterations,
        min_rate_spread_rad_s: min_rate_spread_rad_s.unwrap_or(d.min_rate_spread_rad_s),
        gyro_rate,
        weighting,
        bias_knot_spacing_s: bias_knot_spacing_s.unwrap_or(d.bias_knot_spacing_s),
    };
    let gt = gyro_t.as_slice().map_err(|e| PyValueError::new_err(format!("gyro_t: {e}")))?.to_vec();
    let gd = gyro_dtheta.as_array();
    check_cols("gyro_dtheta", &gd, 3)?;
    let gd: Vec<Vec3> = (0..gd.nrows()).map(|i| row::<3>(&gd, i)).collect();
    let st = star_t.as_slice().map_err(|e| PyValueError::new_err(format!("star_t: {e}")))?.to_vec();
    let sq = star_q.as_array();
    check_cols("star_q", &sq, 4)?;
    let sq: Vec<Quat> = (0..sq.nrows()).map(|i| Quat(row::<4>(&sq, i))).collect();
    let sv: Option<Vec<bool>> = star_valid.map(|v| v.as_array().iter().map(|x| *x != 0.0).collect());
    let report = py
        .detach(|| alignment::calibrate(&gt, &gd, &st, &sq, sv.as_deref(), &cfg, noise.as_ref()))
        .map_err(|e| PyValueError::new_err(e.to_string()))?;

    let out = PyDict::new(py);
    let rates = PyDict::new(py);
    rates.set_item("t", report.rates.t.clone().into_pyarray(py))?;
    rates.set_item("omega_a", from_rows(&report.rates.omega_a).into_pyarray(py))?;
    rates.set_item("omega_g", from_rows(&report.rates.omega_g).into_pyarray(py))?;
    rates.set_item("to_s", report.rates.to_s)?;
    rates.set_item("tq_s", report.rates.tq_s)?;
    rates.set_item("rejected_t", report.rejected_t.clone().into_pyarray(py))?;
    rates.set_item("gyro_spikes", report.gyro_spikes)?;
    rates.set_item("gyro_saturated", report.gyro_saturated)?;
    rates.set_item("saturated_excluded", report.saturated_excluded)?;
    rates.set_item("star_jumps", report.star_jumps)?;
    rates.set_item("jump_excluded", report.jump_excluded)?;
    out.set_item("rates", rates)?;
    let o = &report.observability;
    let obs = PyDict::new(py);
    obs.set_item("fast_spread_rad_s", vec_list(py, &o.fast_spread_rad_s)?)?;
    obs.set_item("fast_directions", from_rows(&o.fast_directions).into_pyarray(py))?;
    obs.set_item("all_spread_rad_s", vec_list(py, &o.all_spread_rad_s)?)?;
    obs.set_item("all_directions", from_rows(&o.all_directions).into_pyarray(py))?;
    obs.set_item("fast_samples", o.fast_samples)?;
    obs.set_item("slow_samples", o.slow_samples)?;
    obs.set_item("threshold_rad_s", o.threshold_rad_s)?;
    obs.set_item("paper_unobservable", unobservable_names(&o.paper_unobservable))?;
    obs.set_item("joint_unobservable", unobservable_names(&o.joint_unobservable))?;
    obs.set_item("rigid_unobservable", unobservable_names(&o.rigid_unobservable))?;
    out.set_item("observability", obs)?;
    out.set_item(
        "paper",
        match &report.paper {
            Ok(p) => paper_dict(py, p)?,
            Err(e) => error_dict(py, e)?,
        },
    )?;
    out.set_item(
        "joint",
        match &report.joint {
            Ok(j) => joint_dict(py, j)?,
            Err(e) => error_dict(py, e)?,
        },
    )?;
    out.set_item(
        "rigid",
        match &report.rigid {
            Ok(j) => rigid_dict(py, j)?,
            Err(e) => error_dict(py, e)?,
        },
    )?;
    out.set_item(
        "config",
        [
            ("sg_half_window", cfg.sg_half_window as f64),
            ("sg_order", cfg.sg_order as f64),
            ("min_rate_rad_s", cfg.min_rate_rad_s),
            ("bias_max_rate_rad_s", cfg.bias_max_rate_rad_s),
            ("iterations", cfg.iterations as f64),
            ("min_rate_spread_rad_s", cfg.min_rate_spread_rad_s),
            ("bias_knot_spacing_s", cfg.bias_knot_spacing_s),
        ]
        .into_iter()
        .collect::<std::collections::HashMap<_, _>>(),
    )?;
    Ok(out)
}

/// QUEST (Shuster & Oh 1981) on weighted vector pairs: weights (N,), body (N, 3), reference (N, 3)
/// unit vectors. Returns (q (4,), loss) with q scalar first, body → reference:
/// r ≈ q ∘ b ∘ q̃. Raises ValueError for empty, non-finite or degenerate (all parallel) input.
#[pyfunction]
fn quest_solve<'py>(
    py: Python<'py>,
    weights: PyReadonlyArray1<'py, f64>,
    body: PyReadonlyArray2<'py, f64>,
    reference: PyReadonlyArray2<'py, f64>,
) -> PyResult<(Bound<'py, numpy::PyArray1<f64>>, f64)> {
    let (b, r) = (body.as_array(), reference.as_array());
    check_cols("body", &b, 3)?;
    check_cols("reference", &r, 3)?;
    let w = weights.as_array();
    if w.len() != b.nrows() || r.nrows() != b.nrows() {
        return Err(PyValueError::new_err(format!(
            "weights, body and reference must have the same length (got {}, {}, {})",
            w.len(),
            b.nrows(),
            r.nrows()
        )));
    }
    let mut acc = astrosins_core::quest::QuestAccumulator::new();
    for i in 0..b.nrows() {
        acc.add(w[i], row::<3>(&b, i), row::<3>(&r, i))
            .map_err(|e| PyValueError::new_err(format!("pair {i}: {e:?} (non-finite or non-positive weight)")))?;
    }
    let sol = acc.solve().map_err(|e| PyValueError::new_err(format!("QUEST: {e:?}")))?;
    Ok((sol.q_ref_body.0.to_vec().into_pyarray(py), sol.loss))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(calibrate_gyro, m)?)?;
    m.add_function(wrap_pyfunction!(quest_solve, m)?)?;
    Ok(())
}
