//! Bindings of the SINS estimator: thin wrappers over `astrosins_core::sins` and
//! `astrosins_core::filter::savgol`. The stream object (interleaving AS samples by time, chunk by
//! chunk) lives here because it needs heap queues; the core stays allocation-free.

use crate::arrays::check_cols;
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::correct::luenberger::{CovarianceModel, GainSchedule, NoiseModel};
use astrosins_core::filter::savgol;
use astrosins_core::math::Quat;
use astrosins_core::sins::{
    ConfigError, Counters, Integration, Mode, NisStats, Sins, SinsConfig, SinsEstimate, MAX_STEPS_PER_INTERVAL,
};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::collections::VecDeque;

/// Savitzky–Golay coefficients in "dot" order (scipy's `savgol_coeffs(..., pos=pos, use="dot")`).
#[pyfunction]
#[pyo3(signature = (window, order, deriv = 0, pos = None))]
fn savgol_coeffs<'py>(
    py: Python<'py>,
    window: usize,
    order: usize,
    deriv: usize,
    pos: Option<usize>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let p = pos.unwrap_or(window / 2);
    let c = savgol::coefficients(window, order, deriv, p).map_err(|e| {
        PyValueError::new_err(format!("savgol_coeffs(window={window}, order={order}, deriv={deriv}, pos={p}): {e:?}"))
    })?;
    Ok(Array1::from_iter(c.iter().take(window).copied()).into_pyarray(py))
}

/// The names of the enum options as `sins_stream` takes them and `sins_defaults` reports them: one
/// table per option, read both ways.
const COVARIANCE_NAMES: [(&str, CovarianceModel); 2] =
    [("per_axis", CovarianceModel::PerAxis), ("coupled", CovarianceModel::Coupled)];
const MODE_NAMES: [(&str, Mode); 2] = [("smoothed", Mode::Smoothed), ("realtime", Mode::RealTime)];
const INTEGRATION_NAMES: [(&str, Integration); 2] =
    [("strapdown", Integration::Strapdown), ("pasted_cubic", Integration::PastedCubic)];

fn parse_named<T: Copy>(option: &str, names: &[(&'static str, T)], value: &str) -> PyResult<T> {
    names.iter().find(|(n, _)| *n == value).map(|(_, v)| *v).ok_or_else(|| {
        let known: Vec<String> = names.iter().map(|(n, _)| format!("'{n}'")).collect();
        PyValueError::new_err(format!("{option}: expected {}, got {value:?}", known.join(" or ")))
    })
}

fn name_of<T: PartialEq>(names: &[(&'static str, T)], value: &T) -> &'static str {
    names.iter().find(|(_, v)| v == value).map_or("?", |(n, _)| n)
}

fn parse_covariance(value: &str) -> PyResult<CovarianceModel> {
    parse_named("covariance", &COVARIANCE_NAMES, value)
}

fn parse_mode(value: &str) -> PyResult<Mode> {
    parse_named("mode", &MODE_NAMES, value)
}

fn parse_gains(value: &str, g1: f64, g2_per_s: f64) -> PyResult<GainSchedule> {
    match value {
        "kalman" => Ok(GainSchedule::Kalman),
        "constant" => Ok(GainSchedule::Constant { g1, g2_per_s }),
        other => Err(PyValueError::new_err(format!("gains: expected 'kalman' or 'constant', got {other:?}"))),
    }
}

/// `SinsConfig::default()` as a dict (SI units, the Rust field names; the enums as `sins_stream`
/// takes them): the one source of the SINS defaults of the Python configuration and the TOML loader.
#[pyfunction]
fn sins_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let c = SinsConfig::default();
    let d = PyDict::new(py);
    d.set_item("tq_s", c.tq_s)?;
    d.set_item("to_s", c.to_s)?;
    d.set_item("tp_s", c.tp_s)?;
    d.set_item("sg_window", c.sg_window)?;
    d.set_item("sg_order", c.sg_order)?;
    d.set_item("sg_in_integration", c.sg_in_integration)?;
    d.set_item("dp5_substeps", c.dp5_substeps)?;
    let noise = PyDict::new(py);
    noise.set_item("arw_rad_rt_s", c.noise.arw_rad_rt_s)?;
    noise.set_item("rrw_rad_s_rt_s", c.noise.rrw_rad_s_rt_s)?;
    noise.set_item("star_noise_rad", c.noise.star_noise_rad)?;
    d.set_item("noise", noise)?;
    match c.gains {
        GainSchedule::Kalman => d.set_item("gains", "kalman")?,
        GainSchedule::Constant { g1, g2_per_s } => {
            d.set_item("gains", "constant")?;
            d.set_item("g1", g1)?;
            d.set_item("g2_per_s", g2_per_s)?;
        }
    }
    d.set_item("covariance", name_of(&COVARIANCE_NAMES, &c.covariance))?;
    d.set_item("gap_update_chi2", c.gap_update_chi2)?;
    d.set_item("rate_threshold_rad_s", c.rate_threshold_rad_s)?;
    d.set_item("gap_reset_s", c.gap_reset_s)?;
    d.set_item("forecast_window_s", c.forecast_window_s)?;
    d.set_item("forecast_z", c.forecast_z)?;
    d.set_item("gate_sigma", c.gate_sigma)?;
    d.set_item("initial_bias_rad_s", c.initial_bias_rad_s.to_vec())?;
    d.set_item("initial_bias_sigma_rad_s", c.initial_bias_sigma_rad_s)?;
    d.set_item("initial_attitude_sigma_rad", c.initial_attitude_sigma_rad)?;
    d.set_item("initial_quaternion", c.initial_quaternion.map(|q| q.0.to_vec()))?;
    d.set_item("scale_error", c.calibration.scale_error)?;
    d.set_item("misalignment_rad", c.calibration.misalignment_rad.to_vec())?;
    d.set_item("mode", name_of(&MODE_NAMES, &c.mode))?;
    d.set_item("quat_norm_tol", c.quat_norm_tol)?;
    d.set_item("integration", name_of(&INTEGRATION_NAMES, &c.integration))?;
    d.set_item("max_angular_accel_rad_s2", c.max_angular_accel_rad_s2)?;
    d.set_item("gyro_rate_limit_rad_s", c.gyro_rate_limit_rad_s)?;
    d.set_item("star_rate_noise_gain_per_deg_s", c.star_rate_noise_gain_per_deg_s)?;
    d.set_item("star_time_sigma_s", c.star_time_sigma_s)?;
    d.set_item("gate_chi2", c.gate_chi2)?;
    Ok(d)
}

/// One pending AS row: time, quaternion, valid, its body-axes noise covariance (a head's own).
type StarRow = (f64, Quat, bool, Option<[[f64; 3]; 3]>);

/// Estimate rows as numpy arrays: (t, q, omega, bias, corrected, sigma[att rad, bias rad/s], quality).
type Rows<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, numpy::PyArray2<f64>>,
    Bound<'py, numpy::PyArray2<f64>>,
    Bound<'py, numpy::PyArray2<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, numpy::PyArray2<f64>>,
    Bound<'py, PyArray1<bool>>,
);

/// The event counters and the NIS sums (`nis_used_sum`, `nis_used_count`, `nis_judged_sum`,
/// `nis_judged_count`: `astrosins_core::sins::NisStats`).
fn counters_dict<'py>(py: Python<'py>, c: &Counters, nis: &NisStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("nis_used_sum", nis.used_sum)?;
    d.set_item("nis_used_count", nis.used_count)?;
    d.set_item("nis_judged_sum", nis.judged_sum)?;
    d.set_item("nis_judged_count", nis.judged_count)?;
    d.set_item("gyro_samples", c.gyro_samples)?;
    d.set_item("bad_increments", c.bad_increments)?;
    d.set_item("gyro_filled", c.gyro_filled)?;
    d.set_item("restarts", c.restarts)?;
    d.set_item("gyro_dropped", c.gyro_dropped)?;
    d.set_item("time_errors", c.time_errors)?;
    d.set_item("stars_rejected", c.stars_rejected)?;
    d.set_item("corrections", c.corrections)?;
    d.set_item("resets", c.resets)?;
    d.set_item("outliers", c.outliers)?;
    d.set_item("stars_dropped", c.stars_dropped)?;
    d.set_item("gyro_spikes", c.gyro_spikes)?;
    d.set_item("gyro_saturated", c.gyro_saturated)?;
    d.set_item("stars_off_grid", c.stars_off_grid)?;
    d.set_item("output_overflows", c.output_overflows)?;
    Ok(d)
}

/// The streaming SINS fed in chunks: the core estimator and the AS samples not yet due (an AS
/// sample is pushed before the gyro sample of its time, both on one clock; samples after the last
/// gyro sample are never pushed). Heap here, not in the core.
#[pyclass(module = "astrosins._native")]
#[derive(Debug)]
pub struct SinsStream {
    sins: Sins,
    pending: VecDeque<StarRow>,
    /// An AS sample up to this after a gyro time is pushed before that gyro sample.
    tol_s: f64,
    last_gyro_t: f64,
    finished: bool,
    /// Estimates after the AS last confirmed the attitude: a gross re-acquisition may still show
    /// them wrong (`Sins::take_superseded`), so they are held (up to [`MAX_HELD_ROWS`]) and flagged.
    held: VecDeque<SinsEstimate>,
    /// The superseded intervals (from, to) not yet past every held estimate.
    superseded: Vec<(f64, f64)>,
    /// Time of the last estimate returned.
    released_t: f64,
    /// The span of estimates already returned that a re-acquisition superseded (not flagged).
    unflagged: Option<(f64, f64)>,
}

/// Estimates held while unconfirmed at most (≈ 1.8 h at Tp = 0.1 s, ≈ 7 MB of 112-byte estimates): beyond, the oldest are
/// returned unflagged and a later supersession of them is reported (`SinsStream.unflagged`).
const MAX_HELD_ROWS: usize = 1 << 16;

impl SinsStream {
    fn feed(&mut self, gyro: &[(f64, [f64; 3])], out: &mut Vec<SinsEstimate>) {
        for &(t, d) in gyro {
            while let Some(&(ts, q, v, r)) = self.pending.front() {
                if ts > t + self.tol_s {
                    break;
                }
                let _ = self.sins.push_star_with_noise(ts, q, v, r);
                self.pending.pop_front();
            }
            let _ = self.sins.push_gyro(t, d);
            self.last_gyro_t = t;
            self.collect(out, false);
        }
    }

    /// Moves the new estimates into the held queue, flags the superseded ones, and returns those the
    /// AS has confirmed since (all of them at the end of the stream).
    fn collect(&mut self, out: &mut Vec<SinsEstimate>, all: bool) {
        if let Some((a, b)) = self.sins.take_superseded() {
            for e in self.held.iter_mut().filter(|e| e.t_s > a && e.t_s < b) {
                e.quality = false;
            }
            if a < self.released_t {
                let late = (a, b.min(self.released_t));
                self.unflagged = Some(self.unflagged.map_or(late, |(x, y)| (x.min(late.0), y.max(late.1))));
            }
            self.superseded.push((a, b));
        }
        while let Some(mut e) = self.sins.pop_estimate() {
            if self.superseded.iter().any(|(a, b)| e.t_s > *a && e.t_s < *b) {
                e.quality = false;
            }
            self.held.push_back(e);
        }
        let confirmed = self.sins.confirmed_t();
        while let Some(e) = self.held.front() {
            if !(all || e.t_s <= confirmed || self.held.len() > MAX_HELD_ROWS) {
                break;
            }
            self.released_t = e.t_s;
            out.extend(self.held.pop_front());
        }
        let released = self.released_t;
        self.superseded.retain(|(_, b)| *b > released);
    }
}

fn rows<'py>(py: Python<'py>, est: &[SinsEstimate]) -> Rows<'py> {
    let n = est.len();
    let mut t = Array1::<f64>::zeros(n);
    let mut q = Array2::<f64>::zeros((n, 4));
    let mut w = Array2::<f64>::zeros((n, 3));
    let mut b = Array2::<f64>::zeros((n, 3));
    let mut c = Array1::<bool>::from_elem(n, false);
    let mut s = Array2::<f64>::zeros((n, 2));
    let mut quality = Array1::<bool>::from_elem(n, true);
    for (i, e) in est.iter().enumerate() {
        t[i] = e.t_s;
        for j in 0..4 {
            q[[i, j]] = e.q_bi.0[j];
        }
        for j in 0..3 {
            w[[i, j]] = e.omega_b_rad_s[j];
            b[[i, j]] = e.bias_rad_s[j];
        }
        c[i] = e.corrected;
        quality[i] = e.quality;
        s[[i, 0]] = e.attitude_sigma_rad;
        s[[i, 1]] = e.bias_sigma_rad_s;
    }
    (
        t.into_pyarray(py),
        q.into_pyarray(py),
        w.into_pyarray(py),
        b.into_pyarray(py),
        c.into_pyarray(py),
        s.into_pyarray(py),
        quality.into_pyarray(py),
    )
}

#[pymethods]
impl SinsStream {
    /// One chunk: gyro `t` (N,), `dtheta` (N, 3) [rad, gyro axes]; AS `t` (M,), `q` (M, 4), `valid`
    /// (M,) (non-zero = valid), in time order, every AS sample up to the chunk's last gyro time
    /// included (a sample due before an earlier chunk's gyro sample is refused); `star_r_body`
    /// (M, 3, 3), optional: each AS sample's body-axes noise covariance [rad²]. Returns the
    /// estimate rows this chunk completed.
    #[pyo3(signature = (gyro_t, gyro_dtheta, star_t, star_q, star_valid, star_r_body = None))]
    #[allow(clippy::too_many_arguments)]
    fn push<'py>(
        &mut self,
        py: Python<'py>,
        gyro_t: PyReadonlyArray1<'py, f64>,
        gyro_dtheta: PyReadonlyArray2<'py, f64>,
        star_t: PyReadonlyArray1<'py, f64>,
        star_q: PyReadonlyArray2<'py, f64>,
        star_valid: PyReadonlyArray1<'py, f64>,
        star_r_body: Option<PyReadonlyArray3<'py, f64>>,
    ) -> PyResult<Rows<'py>> {
        if self.finished {
            return Err(PyValueError::new_err("SinsStream.push after finish"));
        }
        let (gt, gd) = (gyro_t.as_array(), gyro_dtheta.as_array());
        check_cols("gyro_dtheta", &gd, 3)?;
        if gd.nrows() != gt.len() {
            return Err(PyValueError::new_err(format!("gyro_t has {} rows, gyro_dtheta {}", gt.len(), gd.nrows())));
        }
        let (st, sq, sv) = (star_t.as_array(), star_q.as_array(), star_valid.as_array());
        check_cols("star_q", &sq, 4)?;
        if sq.nrows() != st.len() || sv.len() != st.len() {
            return Err(PyValueError::new_err(format!(
                "star_t has {} rows, star_q {}, star_valid {}",
                st.len(),
                sq.nrows(),
                sv.len()
            )));
        }
        if let Some(&ts) = st.iter().find(|&&ts| ts <= self.last_gyro_t + self.tol_s) {
            return Err(PyValueError::new_err(format!(
                "star sample at t = {ts} s given after the gyro samples up to t = {} s: a chunk must bring \
                 the star samples up to its last gyro time",
                self.last_gyro_t
            )));
        }
        let gyro: Vec<(f64, [f64; 3])> = (0..gt.len()).map(|i| (gt[i], [gd[[i, 0]], gd[[i, 1]], gd[[i, 2]]])).collect();
        let r_body = star_r_body.as_ref().map(|r| r.as_array());
        if let Some(r) = &r_body {
            if r.shape() != [st.len(), 3, 3] {
                return Err(PyValueError::new_err(format!(
                    "star_r_body has shape {:?}, expected ({}, 3, 3) (one body-axes covariance per star row)",
                    r.shape(),
                    st.len()
                )));
            }
        }
        self.pending.extend((0..st.len()).map(|i| {
            let q = Quat([sq[[i, 0]], sq[[i, 1]], sq[[i, 2]], sq[[i, 3]]]);
            let r = r_body.as_ref().map(|r| std::array::from_fn(|a| std::array::from_fn(|b| r[[i, a, b]])));
            (st[i], q, sv[i] != 0.0, r)
        }));
        let est = py.detach(|| {
            let mut out = Vec::with_capacity(gyro.len() / 2 + 8);
            self.feed(&gyro, &mut out);
            out
        });
        Ok(rows(py, &est))
    }

    /// Ends the stream (the core's flush): the last estimate rows. AS samples after the last gyro
    /// sample are not used.
    fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Rows<'py>> {
        if self.finished {
            return Err(PyValueError::new_err("SinsStream.finish called twice"));
        }
        self.finished = true;
        self.pending.clear();
        self.sins.flush();
        let mut out = Vec::new();
        self.collect(&mut out, true);
        Ok(rows(py, &out))
    }

    /// None, or the span (from, to) [s] of estimates already returned that a gross re-acquisition
    /// showed wrong (held too long to be flagged: more than `MAX_HELD_ROWS` unconfirmed rows).
    #[getter]
    fn unflagged(&self) -> Option<(f64, f64)> {
        self.unflagged
    }

    /// The estimator's event counters so far.
    fn counters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        counters_dict(py, &self.sins.counters(), &self.sins.nis_stats())
    }
}

/// A streaming SINS (`SinsStream`) for the configuration given (SI units, the Rust field names;
/// the enums by name; no defaults of its own).
#[pyfunction]
#[pyo3(signature = (
    *, tq_s, to_s, tp_s, sg_window, sg_order, sg_in_integration, dp5_substeps,
    arw_rad_rt_s, rrw_rad_s_rt_s, star_noise_rad, gains, g1, g2_per_s,
    rate_threshold_rad_s, gap_reset_s, forecast_window_s, forecast_z, gate_sigma,
    initial_bias_rad_s, initial_bias_sigma_rad_s, initial_attitude_sigma_rad, initial_quaternion,
    scale_error, misalignment_rad, mode, quat_norm_tol, covariance, gap_update_chi2,
    integration, max_angular_accel_rad_s2, gyro_rate_limit_rad_s, star_rate_noise_gain_per_deg_s,
    star_time_sigma_s, gate_chi2
))]
#[allow(clippy::too_many_arguments)]
fn sins_stream(
    tq_s: f64,
    to_s: f64,
    tp_s: f64,
    sg_window: usize,
    sg_order: usize,
    sg_in_integration: bool,
    dp5_substeps: usize,
    arw_rad_rt_s: f64,
    rrw_rad_s_rt_s: f64,
    star_noise_rad: f64,
    gains: &str,
    g1: f64,
    g2_per_s: f64,
    rate_threshold_rad_s: f64,
    gap_reset_s: f64,
    forecast_window_s: f64,
    forecast_z: f64,
    gate_sigma: f64,
    initial_bias_rad_s: [f64; 3],
    initial_bias_sigma_rad_s: f64,
    initial_attitude_sigma_rad: f64,
    initial_quaternion: Option<[f64; 4]>,
    scale_error: f64,
    misalignment_rad: [f64; 3],
    mode: &str,
    quat_norm_tol: f64,
    covariance: &str,
    gap_update_chi2: f64,
    integration: &str,
    max_angular_accel_rad_s2: f64,
    gyro_rate_limit_rad_s: f64,
    star_rate_noise_gain_per_deg_s: f64,
    star_time_sigma_s: f64,
    gate_chi2: f64,
) -> PyResult<SinsStream> {
    let covariance = parse_covariance(covariance)?;
    let gains = parse_gains(gains, g1, g2_per_s)?;
    let mode = parse_mode(mode)?;
    let integration = parse_named("integration", &INTEGRATION_NAMES, integration)?;
    let cfg = SinsConfig {
        tq_s,
        to_s,
        tp_s,
        integration,
        sg_window,
        sg_order,
        sg_in_integration,
        dp5_substeps,
        noise: NoiseModel { arw_rad_rt_s, rrw_rad_s_rt_s, star_noise_rad },
        gains,
        covariance,
        gap_update_chi2,
        rate_threshold_rad_s,
        gap_reset_s,
        forecast_window_s,
        forecast_z,
        gate_sigma,
        initial_bias_rad_s,
        initial_bias_sigma_rad_s,
        initial_attitude_sigma_rad,
        initial_quaternion: initial_quaternion.map(Quat),
        calibration: GyroCalibration { scale_error, misalignment_rad },
        mode,
        quat_norm_tol,
        max_angular_accel_rad_s2,
        gyro_rate_limit_rad_s,
        star_rate_noise_gain_per_deg_s,
        star_time_sigma_s,
        gate_chi2,
    };
    let sins = Sins::new(&cfg).map_err(|e| {
        PyValueError::new_err(format!("invalid SINS configuration: {}", describe_config_error(&e, &cfg)))
    })?;
    Ok(SinsStream {
        sins,
        pending: VecDeque::new(),
        tol_s: 0.25 * tq_s,
        last_gyro_t: f64::NEG_INFINITY,
        finished: false,
        held: VecDeque::new(),
        superseded: Vec::new(),
        released_t: f64::NEG_INFINITY,
        unflagged: None,
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(savgol_coeffs, m)?)?;
    m.add_function(wrap_pyfunction!(sins_stream, m)?)?;
    m.add_class::<SinsStream>()?;
    m.add_function(wrap_pyfunction!(sins_defaults, m)?)?;
    Ok(())
}

/// A readable reason, with the values involved, for a rejected configuration (the enum name alone,
/// e.g. `ToNotMultipleOf4Tq`, does not tell a user which of their numbers is wrong).
fn describe_config_error(e: &ConfigError, cfg: &SinsConfig) -> String {
    let (tq, to, tp) = (cfg.tq_s, cfg.to_s, cfg.tp_s);
    match e {
        ConfigError::Tq => format!("Tq = {tq} s (gyro sample spacing) must be finite and > 0"),
        ConfigError::To => format!("To = {to} s (star period) must be finite and longer than Tq = {tq} s"),
        ConfigError::ToNotMultipleOf4Tq => format!(
            "the paper's pasted-cubic integration needs To/Tq a multiple of 4 (≤ {MAX_STEPS_PER_INTERVAL}): \
             To = {to} s (star period) and Tq = {tq} s (gyro period) give To/Tq = {}; \
             use the strapdown integration (any rates)",
            to / tq
        ),
        ConfigError::PastedCubicRealTime => {
            "the paper's pasted-cubic integration runs in smoothed mode only (use mode = \"smoothed\")".into()
        }
        ConfigError::Tp => {
            format!("Tp = {tp} s (output period) must be a multiple of Tq = {tq} s with Tq < Tp ≤ To = {to} s")
        }
        ConfigError::SavGol(sg) => {
            format!("Savitzky–Golay window {} / order {} rejected ({sg:?})", cfg.sg_window, cfg.sg_order)
        }
        ConfigError::Substeps => format!("dp5_substeps = {} must be 1 or 2", cfg.dp5_substeps),
        ConfigError::Noise => "sensor noise: values must be finite and ≥ 0, the star noise > 0".into(),
        ConfigError::Gains => "constant gains need 0 < g1 ≤ 1 and g2 ≥ 0 (finite)".into(),
        ConfigError::Parameter("calibration") => format!(
            "calibration: the scale error m = {} must be finite with |m| < 0.5, the misalignment finite",
            cfg.calibration.scale_error
        ),
        ConfigError::Parameter(name) => format!("{name} must be finite and ≥ 0"),
        ConfigError::InitialQuaternion => {
            format!("the initial quaternion is not finite or not unit within quat_norm_tol = {}", cfg.quat_norm_tol)
        }
    }
}
