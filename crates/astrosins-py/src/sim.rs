//! Bindings of the sim stage: one call runs a scenario (GIL released) and returns numpy arrays.

use astrosins_core::math::Quat;
use astrosins_sim::{Scenario, ScenarioError};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

type Arr2<'py> = Bound<'py, PyArray2<f64>>;

/// A scenario error as `ValueError(message, key)`: the Python layer re-raises it as
/// `astrosins.simulate.ScenarioError` with the key as an attribute.
fn to_py(e: ScenarioError) -> PyErr {
    PyValueError::new_err((e.to_string(), e.key))
}

fn parse(text: &str, seed: Option<u64>, overrides: Vec<(String, String)>) -> PyResult<Scenario> {
    Scenario::from_toml_str_with(text, seed, &overrides).map_err(to_py)
}

fn quats(q: &[Quat]) -> Array2<f64> {
    let mut a = Array2::<f64>::zeros((q.len(), 4));
    for (i, x) in q.iter().enumerate() {
        for j in 0..4 {
            a[[i, j]] = x.0[j];
        }
    }
    a
}

fn vecs(v: &[[f64; 3]]) -> Array2<f64> {
    let mut a = Array2::<f64>::zeros((v.len(), 3));
    for (i, x) in v.iter().enumerate() {
        for j in 0..3 {
            a[[i, j]] = x[j];
        }
    }
    a
}

/// Validates a scenario (TOML text, optional seed and `(dotted key, TOML literal)` overrides) and
/// returns the effective scenario text; raises `ValueError(message, key)` when it is invalid.
#[pyfunction]
#[pyo3(signature = (text, seed=None, overrides=Vec::new()))]
fn sim_validate(text: &str, seed: Option<u64>, overrides: Vec<(String, String)>) -> PyResult<String> {
    Ok(parse(text, seed, overrides)?.text)
}

/// Runs a scenario: truth, IB (eq. (1)) and AS. Returns a dict of numpy arrays (SI units) and
/// metadata; see `astrosins.simulate` for the meaning of every entry.
#[pyfunction]
#[pyo3(signature = (text, seed=None, overrides=Vec::new()))]
fn sim_run<'py>(
    py: Python<'py>,
    text: &str,
    seed: Option<u64>,
    overrides: Vec<(String, String)>,
) -> PyResult<Bound<'py, PyDict>> {
    let text = text.to_string();
    let (s, sim) = py.detach(move || -> PyResult<_> {
        let s = parse(&text, seed, overrides)?;
        let sim = astrosins_sim::simulate(&s);
        Ok((s, sim))
    })?;
    let d = PyDict::new(py);
    d.set_item("gyro_t", Array1::from(sim.gyro.t.clone()).into_pyarray(py))?;
    d.set_item("gyro_dtheta", vecs(&sim.gyro.dtheta).into_pyarray(py))?;
    d.set_item("gyro_bias", vecs(&sim.gyro.bias).into_pyarray(py))?;
    d.set_item("truth_t", Array1::from(sim.truth.t.clone()).into_pyarray(py))?;
    d.set_item("truth_q", quats(&sim.truth.q).into_pyarray(py))?;
    d.set_item("truth_omega", vecs(&sim.truth.omega).into_pyarray(py))?;
    let c = &sim.star.combined;
    d.set_item("star_t", Array1::from_iter(c.iter().map(|x| x.t)).into_pyarray(py))?;
    d.set_item("star_q", quats(&c.iter().map(|x| x.q).collect::<Vec<_>>()).into_pyarray(py))?;
    d.set_item("star_valid", Array1::from_iter(c.iter().map(|x| x.valid)).into_pyarray(py))?;
    let (nh, nk) = (sim.star.heads.len(), c.len());
    let mut hq = Array3::<f64>::zeros((nh, nk, 4));
    let mut hv = Array2::<bool>::from_elem((nh, nk), false);
    for (h, samples) in sim.star.heads.iter().enumerate() {
        for (k, x) in samples.iter().enumerate() {
            for j in 0..4 {
                hq[[h, k, j]] = x.q.0[j];
            }
            hv[[h, k]] = x.valid;
        }
    }
    d.set_item("head_q", hq.into_pyarray(py))?;
    d.set_item("head_valid", hv.into_pyarray(py))?;
    let heads = PyList::empty(py);
    for h in &s.heads {
        let hd = PyDict::new(py);
        hd.set_item("name", &h.name)?;
        hd.set_item("mount_quaternion", h.mount.0.to_vec())?;
        hd.set_item("cross_boresight_noise_rad", h.sigma_cross_rad)?;
        hd.set_item("rate_noise_gain_per_deg_s", h.rate_noise_gain_per_deg_s)?;
        hd.set_item("about_boresight_noise_rad", h.sigma_about_rad)?;
        heads.append(hd)?;
    }
    d.set_item("heads", heads)?;
    let segs = PyList::empty(py);
    for seg in s.motion.segments() {
        segs.append((seg.name.clone(), seg.kind().as_str(), seg.t0, seg.t1))?;
    }
    d.set_item("segments", segs)?;
    let g = &s.gyro;
    let meta = PyDict::new(py);
    meta.set_item("name", &s.name)?;
    meta.set_item("description", &s.description)?;
    meta.set_item("tq_s", s.tq_s)?;
    meta.set_item("to_s", s.to_s)?;
    meta.set_item("tp_s", s.tp_s)?;
    meta.set_item("duration_s", s.motion.duration())?;
    meta.set_item("seed", s.seed)?;
    meta.set_item("epoch", &s.epoch)?;
    meta.set_item("bias_rad_s", g.bias_rad_s.to_vec())?;
    meta.set_item("scale_error", g.scale_error)?;
    meta.set_item("misalignment_rad", g.misalignment_rad.to_vec())?;
    meta.set_item("misalignment_quaternion", Quat::from_rotvec(g.misalignment_rad).0.to_vec())?;
    meta.set_item("gyro_noise_rad", g.noise_rad)?;
    meta.set_item("rrw_rad_s_rt_s", g.rrw_rad_s_rt_s)?;
    meta.set_item("quantization_rad", g.quantization_rad)?;
    meta.set_item("saturation_rad_s", g.saturation_rad_s)?;
    meta.set_item("star_noise_rad", astrosins_sim::star::combined_sigma(&s.heads))?;
    meta.set_item("initial_quaternion", s.initial_quaternion.0.to_vec())?;
    meta.set_item("blend_s", s.motion.blend_s())?;
    meta.set_item("scenario", &s.text)?;
    d.set_item("meta", meta)?;
    Ok(d)
}

/// True attitude (N, 4) and body rate (N, 3) of a scenario at arbitrary times t ∈ [0, T] (s).
#[pyfunction]
#[pyo3(signature = (text, t, seed=None, overrides=Vec::new()))]
fn sim_truth_at<'py>(
    py: Python<'py>,
    text: &str,
    t: PyReadonlyArray1<'py, f64>,
    seed: Option<u64>,
    overrides: Vec<(String, String)>,
) -> PyResult<(Arr2<'py>, Arr2<'py>)> {
    let times: Vec<f64> = t.as_array().to_vec();
    let text = text.to_string();
    let (q, w) = py.detach(move || -> PyResult<_> {
        let s = parse(&text, seed, overrides)?;
        let end = s.motion.duration();
        if let Some(bad) = times.iter().find(|x| !(x.is_finite() && **x >= 0.0 && **x <= end)) {
            return Err(PyValueError::new_err(format!("t: {bad} is outside the scenario's [0, {end}] s")));
        }
        let grid = astrosins_sim::integrate_truth(&s);
        let omega = |x: f64| s.motion.omega(x);
        let q: Vec<Quat> = times.iter().map(|&x| grid.at(&omega, s.motion.breakpoints(), x)).collect();
        let w: Vec<[f64; 3]> = times.iter().map(|&x| omega(x)).collect();
        Ok((quats(&q), vecs(&w)))
    })?;
    Ok((q.into_pyarray(py), w.into_pyarray(py)))
}

/// The scenarios embedded in the simulator (`crates/astrosins-sim/scenarios/`), by name.
const EMBEDDED: [(&str, &str); 3] = [
    ("paper", astrosins_sim::PAPER_SCENARIO),
    ("agile", astrosins_sim::AGILE_SCENARIO),
    ("agile-jitter", astrosins_sim::AGILE_JITTER_SCENARIO),
];

/// The names of the embedded scenarios, the default (the paper's §9) first.
#[pyfunction]
fn embedded_scenario_names() -> Vec<&'static str> {
    EMBEDDED.iter().map(|(n, _)| *n).collect()
}

/// The TOML text of an embedded scenario; `ValueError` naming the choices for another name.
#[pyfunction]
fn embedded_scenario(name: &str) -> PyResult<&'static str> {
    EMBEDDED.iter().find(|(n, _)| *n == name).map(|(_, text)| *text).ok_or_else(|| {
        PyValueError::new_err(format!("no embedded scenario {name:?}; choose one of {:?}", embedded_scenario_names()))
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(embedded_scenario_names, m)?)?;
    m.add_function(wrap_pyfunction!(embedded_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(sim_validate, m)?)?;
    m.add_function(wrap_pyfunction!(sim_run, m)?)?;
    m.add_function(wrap_pyfunction!(sim_truth_at, m)?)?;
    Ok(())
}
