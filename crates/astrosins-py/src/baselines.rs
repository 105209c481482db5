//! Bindings of the baselines: MEKF, RTS smoother, analytic bound. Thin: the numerics are
//! in `astrosins_core::{correct::mekf, bound}` and `astrosins_calib::smoother`.

use crate::arrays::{check_cols, from_rows, row};
use astrosins_calib::smoother::{self, Output, Row, RunError, StarSample};
use astrosins_core::bound::{self, BoundError, SteadyState};
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::correct::mekf::{self, MekfConfig, MekfCounters, UpdateOutcome};
use astrosins_core::integrate::strapdown::Algorithm;
use astrosins_core::math::Quat;
use numpy::ndarray::{Array1, Array3};
use numpy::{IntoPyArray, PyArray3, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn outcome_code(o: Option<UpdateOutcome>) -> i64 {
    match o {
        None => 0,
        Some(UpdateOutcome::Accepted) => 1,
        Some(UpdateOutcome::Gated) => 2,
        Some(UpdateOutcome::Initialized) => 3,
        Some(UpdateOutcome::Restarted) => 4,
        Some(UpdateOutcome::InvalidQuaternion) => 5,
        Some(UpdateOutcome::InvalidNoise) => 6,
        Some(UpdateOutcome::RateGated) => 7,
        Some(UpdateOutcome::Reacquiring) => 8,
    }
}

/// Estimate rows as a dict of arrays: `t, q, omega, bias, sigma, sigma_bias`, `quality` (false
/// where the filter cannot vouch for the row: after a gyro saturation or gap until the attitude is
/// re-acquired, a start a gross re-acquisition contradicts) and, when asked, `cov` (N, 6, 6).
fn rows_dict<'py>(py: Python<'py>, rows: &[Row], with_cov: bool) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("t", Array1::from_iter(rows.iter().map(|r| r.t)).into_pyarray(py))?;
    out.set_item("q", from_rows(&rows.iter().map(|r| r.q.0).collect::<Vec<_>>()).into_pyarray(py))?;
    out.set_item("omega", from_rows(&rows.iter().map(|r| r.omega).collect::<Vec<_>>()).into_pyarray(py))?;
    out.set_item("bias", from_rows(&rows.iter().map(|r| r.bias).collect::<Vec<_>>()).into_pyarray(py))?;
    out.set_item("sigma", from_rows(&rows.iter().map(Row::sigma_att).collect::<Vec<_>>()).into_pyarray(py))?;
    out.set_item("sigma_bias", from_rows(&rows.iter().map(Row::sigma_bias).collect::<Vec<_>>()).into_pyarray(py))?;
    out.set_item("quality", Array1::from_iter(rows.iter().map(|r| r.quality)).into_pyarray(py))?;
    if with_cov {
        let mut cov = Array3::<f64>::zeros((rows.len(), 6, 6));
        for (i, r) in rows.iter().enumerate() {
            for (a, prow) in r.p.iter().enumerate() {
                for (b, x) in prow.iter().enumerate() {
                    cov[[i, a, b]] = *x;
                }
            }
        }
        out.set_item("cov", cov.into_pyarray(py))?;
    }
    Ok(out)
}

/// A chunk's results: the rows (MEKF), per star sample used `nis` and `outcome`, `unflagged`: None
/// or the span (from, to) [s] of rows given by earlier chunks the filter now cannot vouch for,
/// `spans`: every span of rows found not vouched for in this chunk, `settled_t`: rows up to it can
/// no longer be flagged (`astrosins_calib::smoother::Output`).
fn output_dict<'py>(py: Python<'py>, out: &Output, with_cov: bool) -> PyResult<Bound<'py, PyDict>> {
    let d = rows_dict(py, &out.rows, with_cov)?;
    d.set_item("unflagged", out.unflagged)?;
    d.set_item("spans", out.spans.clone())?;
    d.set_item("settled_t", out.settled_t)?;
    d.set_item("nis", Array1::from_iter(out.stars.iter().map(|s| s.nis)).into_pyarray(py))?;
    d.set_item("outcome", Array1::from_iter(out.stars.iter().map(|s| outcome_code(s.outcome))).into_pyarray(py))?;
    Ok(d)
}

fn run_error(e: &RunError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The MEKF (or the RTS smoother) fed in chunks (`astrosins_calib::smoother::MekfStream`). Rows fall
/// on `t_0 − Tq + k·Tp` (every gyro sample without Tp); the smoother gives its rows after `finish`
/// through `pop_smoothed`.
#[pyclass(module = "astrosins._native")]
#[derive(Debug)]
pub struct MekfStream {
    stream: smoother::MekfStream,
    with_cov: bool,
    core_s: f64,
}

#[pymethods]
impl MekfStream {
    /// One chunk: gyro `t_gyro` (N,), `dtheta` (N, 3) [rad, gyro axes]; AS `t_star` (M,), `q_star`
    /// (M, 4), `valid` (M,), `r_star` (M, 3, 3) body-axes noise [rad²], in time order, the AS samples
    /// up to the chunk's last gyro time included. Returns a dict: the MEKF rows this chunk completed
    /// (`t, q, omega, bias, sigma, sigma_bias`, `cov` when asked) and `nis, outcome` of the AS
    /// samples used (outcome 0 unused, 1 accepted, 2 gated, 3 initialised, 4 restarted, 5 invalid
    /// quaternion, 6 invalid noise, 7 rate-gated, 8 waiting for a re-acquisition), `unflagged`.
    #[allow(clippy::too_many_arguments)]
    fn push<'py>(
        &mut self,
        py: Python<'py>,
        t_gyro: PyReadonlyArray1<'py, f64>,
        dtheta: PyReadonlyArray2<'py, f64>,
        t_star: PyReadonlyArray1<'py, f64>,
        q_star: PyReadonlyArray2<'py, f64>,
        valid: PyReadonlyArray1<'py, bool>,
        r_star: PyReadonlyArray3<'py, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (tg, dth, ts, qs, va, rs) = (
            t_gyro.as_array(),
            dtheta.as_array(),
            t_star.as_array(),
            q_star.as_array(),
            valid.as_array(),
            r_star.as_array(),
        );
        check_cols("dtheta", &dth, 3)?;
        check_cols("q_star", &qs, 4)?;
        if dth.nrows() != tg.len() {
            return Err(PyValueError::new_err(format!("t_gyro has {} rows and dtheta {}", tg.len(), dth.nrows())));
        }
        let m = ts.len();
        if qs.nrows() != m || va.len() != m || rs.shape() != [m, 3, 3] {
            return Err(PyValueError::new_err(format!(
                "star arrays disagree: t_star {m}, q_star {}, valid {}, r_star {:?} (expected ({m}, 3, 3))",
                qs.nrows(),
                va.len(),
                rs.shape()
            )));
        }
        let t_g: Vec<f64> = tg.to_vec();
        let d_g: Vec<[f64; 3]> = (0..dth.nrows()).map(|i| row::<3>(&dth, i)).collect();
        let stars: Vec<StarSample> = (0..m)
            .map(|i| {
                let mut r = [[0.0; 3]; 3];
                for (a, rrow) in r.iter_mut().enumerate() {
                    for (b, x) in rrow.iter_mut().enumerate() {
                        *x = rs[[i, a, b]];
                    }
                }
                StarSample { t: ts[i], q: Quat(row::<4>(&qs, i)), r_body: r, valid: va[i] }
            })
            .collect();
        let mut out = Output::default();
        let (res, dt) = py.detach(|| {
            let start = std::time::Instant::now();
            let r = self.stream.push(&t_g, &d_g, &stars, &mut out);
            (r, start.elapsed().as_secs_f64())
        });
        self.core_s += dt;
        res.map_err(|e| run_error(&e))?;
        output_dict(py, &out, self.with_cov)
    }

    /// Ends the stream: `nis, outcome` of the AS samples never reached (the smoother also runs its
    /// backward pass here). A filter that never had an attitude is a `ValueError`.
    fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let mut out = Output::default();
        let (res, dt) = py.detach(|| {
            let start = std::time::Instant::now();
            let r = self.stream.finish(&mut out);
            (r, start.elapsed().as_secs_f64())
        });
        self.core_s += dt;
        res.map_err(|e| run_error(&e))?;
        output_dict(py, &out, self.with_cov)
    }

    /// After `finish`, the smoother's next rows (at most `max_rows`; none left: empty arrays).
    fn pop_smoothed<'py>(&mut self, py: Python<'py>, max_rows: usize) -> PyResult<Bound<'py, PyDict>> {
        let mut rows = Vec::with_capacity(max_rows.min(1 << 16));
        let res = py.detach(|| self.stream.pop_smoothed(max_rows, &mut rows));
        res.map_err(|e| run_error(&e))?;
        rows_dict(py, &rows, self.with_cov)
    }

    /// The filter's counters so far (a dict: AS outcomes, `gyro_spikes`, `gyro_saturated`,
    /// `bad_increments`, `gaps`, `gyro_filled`).
    fn counters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        counters_dict(py, &self.stream.counters())
    }

    /// Seconds spent in the Rust passes so far (conversions excluded).
    #[getter]
    fn core_s(&self) -> f64 {
        self.core_s
    }

    /// Forward instants the smoother holds (`INSTANT_BYTES` each: the newest in memory, the older
    /// ones in its temporary file).
    #[getter]
    fn instants_held(&self) -> usize {
        self.stream.instants_held()
    }

    /// Forward instants in the smoother's temporary file.
    #[getter]
    fn instants_spilled(&self) -> usize {
        self.stream.instants_spilled()
    }
}

/// A streaming MEKF, or with `smooth=True` the RTS smoother (`MekfStream`), for the configuration
/// given (SI units, the Rust field names; no defaults of its own). `tp_s` None: a row at every gyro
/// sample; `with_cov`: the 6×6 covariance of (δθ, δb) at every row (truth = Λ̂ ∘ δΛ(δθ),
/// b = b̂ + δb); `q0`: the attitude at the start of the first increment (None: from the first valid
/// AS sample).
#[pyfunction]
#[pyo3(signature = (
    *, tq_s, arw_rad_rt_s, rrw_rad_s_rt_s, star_noise_rad, gate_chi2, initial_attitude_sigma_rad,
    initial_bias_sigma_rad_s, initial_bias_rad_s, scale_error, misalignment_rad, coning_correction,
    integration, max_consecutive_rejections, max_update_rate_rad_s, star_rate_noise_gain_per_deg_s,
    star_time_sigma_s, max_angular_accel_rad_s2, gyro_rate_limit_rad_s, q0, tp_s, smooth, with_cov
))]
#[allow(clippy::too_many_arguments)]
fn mekf_stream(
    tq_s: f64,
    arw_rad_rt_s: f64,
    rrw_rad_s_rt_s: f64,
    star_noise_rad: f64,
    gate_chi2: f64,
    initial_attitude_sigma_rad: f64,
    initial_bias_sigma_rad_s: f64,
    initial_bias_rad_s: [f64; 3],
    scale_error: f64,
    misalignment_rad: [f64; 3],
    coning_correction: bool,
    integration: &str,
    max_consecutive_rejections: u32,
    max_update_rate_rad_s: f64,
    star_rate_noise_gain_per_deg_s: f64,
    star_time_sigma_s: f64,
    max_angular_accel_rad_s2: f64,
    gyro_rate_limit_rad_s: f64,
    q0: Option<[f64; 4]>,
    tp_s: Option<f64>,
    smooth: bool,
    with_cov: bool,
) -> PyResult<MekfStream> {
    let cfg = MekfConfig {
        tq_s,
        arw_rad_rt_s,
        rrw_rad_s_rt_s,
        star_noise_rad,
        gate_chi2,
        initial_attitude_sigma_rad,
        initial_bias_sigma_rad_s,
        initial_bias_rad_s,
        calibration: GyroCalibration { scale_error, misalignment_rad },
        coning_correction,
        integration: parse_integration(integration)?,
        max_consecutive_rejections,
        max_update_rate_rad_s,
        star_rate_noise_gain_per_deg_s,
        star_time_sigma_s,
        max_angular_accel_rad_s2,
        gyro_rate_limit_rad_s,
    };
    let stream = smoother::MekfStream::new(&cfg, q0.map(Quat), tp_s, smooth).map_err(|e| run_error(&e))?;
    Ok(MekfStream { stream, with_cov, core_s: 0.0 })
}

fn counters_dict<'py>(py: Python<'py>, c: &MekfCounters) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("accepted", c.accepted)?;
    d.set_item("gated", c.gated)?;
    d.set_item("rate_gated", c.rate_gated)?;
    d.set_item("initialized", c.initialized)?;
    d.set_item("restarted", c.restarted)?;
    d.set_item("invalid", c.invalid)?;
    d.set_item("reacquiring", c.reacquiring)?;
    d.set_item("gyro_spikes", c.gyro_spikes)?;
    d.set_item("gyro_saturated", c.gyro_saturated)?;
    d.set_item("bad_increments", c.bad_increments)?;
    d.set_item("gaps", c.gaps)?;
    d.set_item("gyro_filled", c.gyro_filled)?;
    Ok(d)
}

fn steady_dict<'py>(py: Python<'py>, r: Result<SteadyState, BoundError>) -> PyResult<Bound<'py, PyDict>> {
    let s = r.map_err(|e| {
        PyValueError::new_err(match e {
            BoundError::InvalidParameter => {
                "sigma_n and dt must be finite and > 0, sigma_v and sigma_u finite and >= 0".to_string()
            }
            BoundError::NotConverged => "the Riccati iteration did not converge".to_string(),
        })
    })?;
    let d = PyDict::new(py);
    d.set_item("attitude_post_rad", s.attitude_post_rad)?;
    d.set_item("attitude_pre_rad", s.attitude_pre_rad)?;
    d.set_item("attitude_mean_rad", s.attitude_mean_rad)?;
    d.set_item("bias_post_rad_s", s.bias_post_rad_s)?;
    d.set_item("bias_pre_rad_s", s.bias_pre_rad_s)?;
    d.set_item("cov_post", s.cov_post.iter().map(|r| r.to_vec()).collect::<Vec<_>>())?;
    d.set_item("cov_pre", s.cov_pre.iter().map(|r| r.to_vec()).collect::<Vec<_>>())?;
    d.set_item("iterations", s.iterations)?;
    Ok(d)
}

/// Farrenkopf's steady-state accuracy (closed form): per-axis 1σ before/after an update.
#[pyfunction]
fn farrenkopf<'py>(
    py: Python<'py>,
    sigma_n_rad: f64,
    sigma_v_rad_rt_s: f64,
    sigma_u_rad_s_rt_s: f64,
    dt_s: f64,
) -> PyResult<Bound<'py, PyDict>> {
    steady_dict(py, bound::farrenkopf(sigma_n_rad, sigma_v_rad_rt_s, sigma_u_rad_s_rt_s, dt_s))
}

/// The same steady state by iterating the discrete Riccati equation of the per-axis model.
#[pyfunction]
#[pyo3(signature = (sigma_n_rad, sigma_v_rad_rt_s, sigma_u_rad_s_rt_s, dt_s, rel_tol=1e-14, max_iter=5_000_000))]
fn riccati_steady_state<'py>(
    py: Python<'py>,
    sigma_n_rad: f64,
    sigma_v_rad_rt_s: f64,
    sigma_u_rad_s_rt_s: f64,
    dt_s: f64,
    rel_tol: f64,
    max_iter: u32,
) -> PyResult<Bound<'py, PyDict>> {
    let r = py.detach(|| {
        bound::riccati_steady_state(sigma_n_rad, sigma_v_rad_rt_s, sigma_u_rad_s_rt_s, dt_s, rel_tol, max_iter)
    });
    steady_dict(py, r)
}

/// Body-axes AS noise of heads: `C_h diag(σ²) C_hᵀ` for mounting quaternions (N, 4) and head-axes
/// 1σ (N, 3) [rad] (rows broadcast) → (N, 3, 3).
#[pyfunction]
fn head_noise_body<'py>(
    py: Python<'py>,
    q_bh: PyReadonlyArray2<'py, f64>,
    sigma_h_rad: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let (q, s) = (q_bh.as_array(), sigma_h_rad.as_array());
    check_cols("q_bh", &q, 4)?;
    check_cols("sigma_h_rad", &s, 3)?;
    let n = crate::arrays::broadcast_rows("q_bh", q.nrows(), "sigma_h_rad", s.nrows())?;
    let mut out = Array3::<f64>::zeros((n, 3, 3));
    for i in 0..n {
        let r = mekf::head_noise_body(&Quat(row::<4>(&q, i)), row::<3>(&s, i));
        for (a, rrow) in r.iter().enumerate() {
            for (b, x) in rrow.iter().enumerate() {
                out[[i, a, b]] = *x;
            }
        }
    }
    Ok(out.into_pyarray(py))
}

/// `MekfConfig::paper_default()` as a dict (SI units, the Rust field names): the one source of the
/// MEKF defaults of the Python configuration and the TOML loader.
#[pyfunction]
fn mekf_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let c = MekfConfig::paper_default();
    let d = PyDict::new(py);
    d.set_item("tq_s", c.tq_s)?;
    d.set_item("arw_rad_rt_s", c.arw_rad_rt_s)?;
    d.set_item("rrw_rad_s_rt_s", c.rrw_rad_s_rt_s)?;
    d.set_item("star_noise_rad", c.star_noise_rad)?;
    d.set_item("gate_chi2", c.gate_chi2)?;
    d.set_item("initial_attitude_sigma_rad", c.initial_attitude_sigma_rad)?;
    d.set_item("initial_bias_sigma_rad_s", c.initial_bias_sigma_rad_s)?;
    d.set_item("initial_bias_rad_s", c.initial_bias_rad_s.to_vec())?;
    d.set_item("scale_error", c.calibration.scale_error)?;
    d.set_item("misalignment_rad", c.calibration.misalignment_rad.to_vec())?;
    d.set_item("coning_correction", c.coning_correction)?;
    d.set_item("integration", name_of_integration(c.integration))?;
    d.set_item("max_consecutive_rejections", c.max_consecutive_rejections)?;
    d.set_item("max_update_rate_rad_s", c.max_update_rate_rad_s)?;
    d.set_item("star_rate_noise_gain_per_deg_s", c.star_rate_noise_gain_per_deg_s)?;
    d.set_item("star_time_sigma_s", c.star_time_sigma_s)?;
    d.set_item("max_angular_accel_rad_s2", c.max_angular_accel_rad_s2)?;
    d.set_item("gyro_rate_limit_rad_s", c.gyro_rate_limit_rad_s)?;
    Ok(d)
}

/// The MEKF's strapdown algorithms by name, as `mekf_stream` takes them and `mekf_defaults` reports them.
const INTEGRATION_NAMES: [(&str, Algorithm); 2] =
    [("strapdown", Algorithm::Causal), ("two_sample", Algorithm::TwoSample)];

fn parse_integration(value: &str) -> PyResult<Algorithm> {
    INTEGRATION_NAMES.iter().find(|(n, _)| *n == value).map(|(_, a)| *a).ok_or_else(|| {
        PyValueError::new_err(format!("integration: expected 'strapdown' or 'two_sample', got {value:?}"))
    })
}

fn name_of_integration(a: Algorithm) -> &'static str {
    INTEGRATION_NAMES.iter().find(|(_, v)| *v == a).map_or("?", |(n, _)| n)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(mekf_stream, m)?)?;
    m.add_class::<MekfStream>()?;
    m.add("INSTANT_BYTES", smoother::rts::INSTANT_BYTES)?;
    m.add_function(wrap_pyfunction!(mekf_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(farrenkopf, m)?)?;
    m.add_function(wrap_pyfunction!(riccati_steady_state, m)?)?;
    m.add_function(wrap_pyfunction!(head_noise_body, m)?)?;
    m.add("CHI2_3DOF_999", mekf::CHI2_3DOF_999)?;
    Ok(())
}
