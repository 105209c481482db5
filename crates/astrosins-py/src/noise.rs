//! Bindings of the noise characterization: `astrosins_calib::allan` (overlapping Allan deviation,
//! EDF, intervals, IEEE 952 fit), `astrosins_calib::white_floor` (the spectral white floor) and
//! `astrosins_calib::star_noise`. Thin: numerics in the calib crate;
//! the Python front is `astrosins.characterize`.

use crate::arrays::{check_cols, from_rows, gyro_star, row, GyroStar};
use astrosins_calib::alignment::screening::screen_increments;
use astrosins_calib::allan::{self, NoiseType, TERMS};
use astrosins_calib::star_noise::{estimate_star_noise, second_differences, GyroTrack};
use astrosins_calib::star_offset::time_offset;
use astrosins_calib::stats;
use astrosins_calib::white_floor::{FloorFit, FloorSpectrum};
use astrosins_core::calibration::GyroCalibration;
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn noise_type(code: i32) -> PyResult<NoiseType> {
    Ok(match code {
        2 => NoiseType::WhitePm,
        0 => NoiseType::WhiteFm,
        -1 => NoiseType::FlickerFm,
        -2 => NoiseType::RandomWalkFm,
        _ => return Err(PyValueError::new_err(format!("noise type α = {code}: expected 2, 0, -1 or -2"))),
    })
}

/// Overlapping Allan variance of one axis of increments `dtheta` [rad] at `tau0_s` for each factor;
/// `motion_half` L: the motion removed first (quadratic SG over 2L + 1 increments); `clip_sigma`:
/// second differences beyond that many RMS left out. Dict of arrays m, tau_s, avar, n_terms,
/// n_clipped, and n_phase (phase points of the record analysed).
#[pyfunction]
#[pyo3(signature = (dtheta, tau0_s, factors, *, motion_half=None, clip_sigma=None))]
fn allan_variance<'py>(
    py: Python<'py>,
    dtheta: PyReadonlyArray1<'py, f64>,
    tau0_s: f64,
    factors: Vec<usize>,
    motion_half: Option<usize>,
    clip_sigma: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let d: Vec<f64> = dtheta.as_array().iter().copied().collect();
    let (n_phase, pts) = py.detach(|| {
        let r = match motion_half {
            Some(h) => allan::motion_removed(&d, h),
            None => d,
        };
        (r.len() + 1, allan::overlapping_avar_clipped(&r, tau0_s, &factors, clip_sigma))
    });
    let out = PyDict::new(py);
    let col = |f: &dyn Fn(&(allan::AllanPoint, usize)) -> f64| Array1::from_iter(pts.iter().map(f));
    out.set_item("m", col(&|p| p.0.m as f64).into_pyarray(py))?;
    out.set_item("tau_s", col(&|p| p.0.tau_s).into_pyarray(py))?;
    out.set_item("avar", col(&|p| p.0.avar).into_pyarray(py))?;
    out.set_item("n_terms", col(&|p| p.0.n_terms as f64).into_pyarray(py))?;
    out.set_item("n_clipped", col(&|p| p.1 as f64).into_pyarray(py))?;
    out.set_item("n_phase", n_phase)?;
    Ok(out)
}

/// The (K, 4) basis (Q², N², B², K² columns) at τ = m·tau0_s: IEEE 952 (`motion_half` None) or that
/// of the motion-removed increments.
#[pyfunction]
#[pyo3(signature = (tau0_s, factors, *, motion_half=None))]
fn allan_basis<'py>(
    py: Python<'py>,
    tau0_s: f64,
    factors: Vec<usize>,
    motion_half: Option<usize>,
) -> Bound<'py, numpy::PyArray2<f64>> {
    let rows: Vec<[f64; TERMS]> = factors
        .iter()
        .map(|&m| match motion_half {
            Some(h) => allan::motion_removed_basis(tau0_s, m, h),
            None => allan::ieee952_basis(m as f64 * tau0_s),
        })
        .collect();
    from_rows(&rows).into_pyarray(py)
}

/// EDF of the overlapping Allan variance (NIST SP 1065 Table 5) for power-law α ∈ {2, 0, −1, −2}.
#[pyfunction]
fn allan_edf(n_phase: usize, m: usize, alpha: i32) -> PyResult<f64> {
    Ok(allan::edf_simple(n_phase, m, noise_type(alpha)?))
}

/// (lo, hi) of a deviation with `edf` degrees of freedom at two-sided confidence `ci`.
#[pyfunction]
fn deviation_interval(dev: f64, edf: f64, ci: f64) -> (f64, f64) {
    allan::deviation_interval(dev, edf, ci)
}

/// The p-quantile of χ²(k).
#[pyfunction]
fn chi2_quantile(p: f64, k: f64) -> f64 {
    stats::chi2_quantile(p, k)
}

/// Non-negative weighted fit of the IEEE 952 terms (allan::fit_noise_terms): dict coef (4,),
/// cov (4, 4), edf (K,), dominant (K,) term indices, chi2.
#[pyfunction]
#[pyo3(signature = (avar, basis, n_phase, factors, use_term, edf_scale=1.0))]
fn allan_fit<'py>(
    py: Python<'py>,
    avar: PyReadonlyArray1<'py, f64>,
    basis: PyReadonlyArray2<'py, f64>,
    n_phase: usize,
    factors: Vec<usize>,
    use_term: [bool; TERMS],
    edf_scale: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let b = basis.as_array();
    check_cols("basis", &b, TERMS)?;
    let y: Vec<f64> = avar.as_array().iter().copied().collect();
    if b.nrows() != y.len() || factors.len() != y.len() {
        return Err(PyValueError::new_err("avar, basis and factors must have one row per cluster time"));
    }
    let rows: Vec<[f64; TERMS]> = (0..b.nrows()).map(|i| row::<TERMS>(&b, i)).collect();
    let fit = allan::fit_noise_terms(&y, &rows, n_phase, &factors, use_term, edf_scale);
    let out = PyDict::new(py);
    out.set_item("coef", Array1::from(fit.coef.to_vec()).into_pyarray(py))?;
    out.set_item("cov", from_rows(&fit.cov).into_pyarray(py))?;
    out.set_item("edf", Array1::from(fit.edf).into_pyarray(py))?;
    out.set_item("dominant", fit.dominant)?;
    out.set_item("chi2", fit.chi2)?;
    Ok(out)
}

/// Star noise of one head from its valid samples (`t_star`, `q_star` in time order) against the
/// gyro-propagated rotation (star_noise.rs), with the gyro's share N² [rad²/s] (variance
/// `arw2_var`) and Q² [rad²] removed. Dict: counts, cov_rad2 (3, 3), principal_var_rad2,
/// principal_axes (columns), principal_edf, rate_bins (B, 4), rate_gain*, time_sigma_s (the time-tag
/// jitter), time_var_se_s2, time_sigma_significant, and the triples' t_s, s_rad
/// (T, 3), rate_rad_s for plots.
#[pyfunction]
#[pyo3(signature = (t_gyro, dtheta, t_star, q_star, *, scale_error, misalignment_rad, arw2_rad2_s, arw2_var, quant2_rad2))]
#[allow(clippy::too_many_arguments)]
fn star_noise<'py>(
    py: Python<'py>,
    t_gyro: PyReadonlyArray1<'py, f64>,
    dtheta: PyReadonlyArray2<'py, f64>,
    t_star: PyReadonlyArray1<'py, f64>,
    q_star: PyReadonlyArray2<'py, f64>,
    scale_error: f64,
    misalignment_rad: [f64; 3],
    arw2_rad2_s: f64,
    arw2_var: f64,
    quant2_rad2: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let GyroStar { t_gyro_s: tg, dtheta_rad: inc, t_star_s: ts, q_star: q } =
        gyro_star(&t_gyro, &dtheta, &t_star, &q_star)?;
    let cal = GyroCalibration { scale_error, misalignment_rad };
    let res = py.detach(|| {
        // Spikes replaced and the triples near a saturated increment left out (the track is wrong there).
        let tq = tg.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
        let screened = screen_increments(&tg, &inc, tq);
        let track = GyroTrack::new(&tg, &screened.dtheta_g_rad, &cal)?;
        let mut tr = second_differences(&track, &ts, &q);
        let sat = &screened.saturated_t;
        tr.retain(|x| {
            let (a, b) = (x.t_s - x.span_s - 2.0 * tq, x.t_s + x.span_s + 2.0 * tq);
            let i = sat.partition_point(|s| *s < a);
            sat.get(i).is_none_or(|s| *s > b)
        });
        let est = estimate_star_noise(&tr, arw2_rad2_s, arw2_var, quant2_rad2);
        Some((tr, est))
    });
    let Some((tr, est)) = res else {
        return Err(PyValueError::new_err("gyro: at least two samples with increasing time tags are needed"));
    };
    let out = PyDict::new(py);
    out.set_item("n_triples", est.n_triples)?;
    out.set_item("n_clipped", est.n_clipped)?;
    out.set_item("cov_rad2", from_rows(&est.cov_rad2).into_pyarray(py))?;
    out.set_item("principal_var_rad2", Array1::from(est.principal_var_rad2.to_vec()).into_pyarray(py))?;
    out.set_item("principal_axes", from_rows(&est.principal_axes).into_pyarray(py))?;
    out.set_item("principal_edf", Array1::from(est.principal_edf.to_vec()).into_pyarray(py))?;
    let bins: Vec<[f64; 4]> = est.rate_bins.iter().map(|b| [b.0, b.1, b.2, b.3 as f64]).collect();
    out.set_item(
        "rate_bins",
        numpy::ndarray::Array2::from_shape_fn((bins.len(), 4), |(i, j)| bins[i][j]).into_pyarray(py),
    )?;
    out.set_item("rate_gain_per_deg_s", est.rate_gain_per_deg_s)?;
    out.set_item("rate_gain_sigma_per_deg_s", est.rate_gain_sigma_per_deg_s)?;
    out.set_item("rate_gain_significant", est.rate_gain_significant)?;
    out.set_item("time_sigma_s", est.time_sigma_s)?;
    out.set_item("time_var_se_s2", est.time_var_se_s2)?;
    out.set_item("time_sigma_significant", est.time_sigma_significant)?;
    out.set_item("t_s", Array1::from_iter(tr.iter().map(|x| x.t_s)).into_pyarray(py))?;
    out.set_item("s_rad", from_rows(&tr.iter().map(|x| x.s_rad).collect::<Vec<_>>()).into_pyarray(py))?;
    out.set_item("rate_rad_s", Array1::from_iter(tr.iter().map(|x| x.rate_rad_s)).into_pyarray(py))?;
    Ok(out)
}

/// The constant offset between one head's time tags and the gyro clock (star_offset.rs, on the
/// increments screened for spikes and saturation, alignment/screening.rs): dict with
/// offset_s (add it to the tags), offset_sigma_s, pairs, clipped, rms_rate_rad_s, residual_rms_rad
/// and significant; None when the data cannot determine it (too few pairs, no rate change).
#[pyfunction]
#[pyo3(signature = (t_gyro, dtheta, t_star, q_star, *, scale_error, misalignment_rad, tq_s, star_sigma_rad))]
#[allow(clippy::too_many_arguments)]
fn star_time_offset<'py>(
    py: Python<'py>,
    t_gyro: PyReadonlyArray1<'py, f64>,
    dtheta: PyReadonlyArray2<'py, f64>,
    t_star: PyReadonlyArray1<'py, f64>,
    q_star: PyReadonlyArray2<'py, f64>,
    scale_error: f64,
    misalignment_rad: [f64; 3],
    tq_s: f64,
    star_sigma_rad: f64,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let GyroStar { t_gyro_s: tg, dtheta_rad: inc, t_star_s: ts, q_star: q } =
        gyro_star(&t_gyro, &dtheta, &t_star, &q_star)?;
    let cal = GyroCalibration { scale_error, misalignment_rad };
    let res = py.detach(|| {
        // Spikes screened first: one in a rate window is a high-leverage point of the regression.
        let screened = screen_increments(&tg, &inc, tq_s);
        let track = GyroTrack::new(&tg, &screened.dtheta_g_rad, &cal)?;
        time_offset(&track, &ts, &q, tq_s, star_sigma_rad, &screened.saturated_t)
    });
    let Some(e) = res else { return Ok(None) };
    let out = PyDict::new(py);
    out.set_item("offset_s", e.offset_s)?;
    out.set_item("offset_sigma_s", e.offset_sigma_s)?;
    out.set_item("pairs", e.pairs)?;
    out.set_item("clipped", e.clipped)?;
    out.set_item("rms_rate_rad_s", e.rms_rate_rad_s)?;
    out.set_item("residual_rms_rad", e.residual_rms_rad)?;
    out.set_item("significant", e.significant)?;
    Ok(Some(out))
}

/// The white floor of the increments `dtheta` (N, 3) [rad] at `tau0_s` (white_floor.rs): dict with
/// the combined fit (arw2_rad2_s, arw2_var, scale2, resolved), the per-axis fits (axis_* arrays of 3),
/// lattice_rad (3,), segment_len, segments, and per bin freq_hz (B,), psd, model (B, 3) [rad²/Hz] and
/// kept (B, 3) (1.0 where the combined fit kept the bin).
#[pyfunction]
fn gyro_floor<'py>(py: Python<'py>, dtheta: PyReadonlyArray2<'py, f64>, tau0_s: f64) -> PyResult<Bound<'py, PyDict>> {
    let d = dtheta.as_array();
    check_cols("dtheta", &d, 3)?;
    let rows: Vec<[f64; 3]> = (0..d.nrows()).map(|i| row::<3>(&d, i)).collect();
    let res = py.detach(|| {
        let spec = FloorSpectrum::new(&rows, tau0_s)?;
        let all = spec.fit(&[0, 1, 2]);
        let axes: Vec<FloorFit> = (0..3).map(|a| spec.fit(&[a])).collect();
        Some((spec, all, axes))
    });
    let Some((spec, all, axes)) = res else {
        return Err(PyValueError::new_err(format!(
            "gyro: {} increments are too few for the spectral floor (at least 16 half-overlapping segments of 64)",
            d.nrows()
        )));
    };
    let out = PyDict::new(py);
    out.set_item("arw2_rad2_s", all.arw2_rad2_s)?;
    out.set_item("arw2_var", all.arw2_var)?;
    out.set_item("scale2", all.scale2)?;
    out.set_item("resolved", all.resolved)?;
    let per = |f: &dyn Fn(&FloorFit) -> f64| Array1::from_iter(axes.iter().map(f));
    out.set_item("axis_arw2_rad2_s", per(&|f| f.arw2_rad2_s).into_pyarray(py))?;
    out.set_item("axis_arw2_var", per(&|f| f.arw2_var).into_pyarray(py))?;
    out.set_item("axis_scale2", per(&|f| f.scale2).into_pyarray(py))?;
    out.set_item("axis_resolved", axes.iter().map(|f| f.resolved).collect::<Vec<_>>())?;
    out.set_item("lattice_rad", Array1::from(spec.lattice_rad.to_vec()).into_pyarray(py))?;
    out.set_item("segment_len", spec.segment_len)?;
    out.set_item("segments", spec.segments)?;
    out.set_item("freq_hz", Array1::from(spec.freq_hz.clone()).into_pyarray(py))?;
    let nb = spec.freq_hz.len();
    let cols = |f: &dyn Fn(usize, usize) -> f64| numpy::ndarray::Array2::from_shape_fn((nb, 3), |(k, a)| f(k, a));
    out.set_item("psd", cols(&|k, a| spec.psd[a][k]).into_pyarray(py))?;
    out.set_item("model", cols(&|k, a| all.model[a][k]).into_pyarray(py))?;
    out.set_item("kept", cols(&|k, a| if all.kept[a][k] { 1.0 } else { 0.0 }).into_pyarray(py))?;
    Ok(out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(star_time_offset, m)?)?;
    m.add_function(wrap_pyfunction!(gyro_floor, m)?)?;
    m.add_function(wrap_pyfunction!(allan_variance, m)?)?;
    m.add_function(wrap_pyfunction!(allan_basis, m)?)?;
    m.add_function(wrap_pyfunction!(allan_edf, m)?)?;
    m.add_function(wrap_pyfunction!(deviation_interval, m)?)?;
    m.add_function(wrap_pyfunction!(chi2_quantile, m)?)?;
    m.add_function(wrap_pyfunction!(allan_fit, m)?)?;
    m.add_function(wrap_pyfunction!(star_noise, m)?)?;
    Ok(())
}
