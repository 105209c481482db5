//! Rates from both sensors at the AS instants, through one filter (paper §8): the AS quaternions and
//! the gyro-propagated attitude sampled at the same instants, MRP relative to each window's centre,
//! Savitzky–Golay smoothing and differentiation, inverse MRP kinematics (see the parent module).

// Small dense-matrix loops read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use super::savgol::SavGol;
use super::{
    median, AlignmentConfig, CalibError, GyroRate, RateSeries, AS_SPACING_TOL, MAX_GYRO_STEP_FACTOR,
    SAME_INSTANT_FRACTION,
};
use astrosins_core::math::{mrp, vec3, Quat, Vec3};

/// The two-sample coning-corrected rotation vector of increment s (Miller 1983).
fn coning_step(prev: Vec3, cur: Vec3) -> Vec3 {
    vec3::axpy(cur, 1.0 / 12.0, vec3::cross(prev, cur))
}

/// Gyro-frame attitude (arbitrary initial value: identity at the start of the first increment)
/// at each of `times`, by coning-corrected propagation of the increments; `None` outside the
/// covered span. `gyro_t[s]` is the end of increment s over `(gyro_t[s] − Tq, gyro_t[s]]`.
pub fn gyro_attitude_at(gyro_t: &[f64], dtheta_g_rad: &[Vec3], times: &[f64]) -> Result<Vec<Option<Quat>>, CalibError> {
    let n = gyro_t.len();
    if n < 2 || dtheta_g_rad.len() != n {
        return Err(CalibError::Input(format!(
            "gyro: need at least 2 rows and as many increments as times (got {n} times, {} increments)",
            dtheta_g_rad.len()
        )));
    }
    let mut steps: Vec<f64> = gyro_t.windows(2).map(|w| w[1] - w[0]).collect();
    let tq = median(&mut steps);
    for (s, w) in gyro_t.windows(2).enumerate() {
        let dt = w[1] - w[0];
        if dt <= 0.0 || dt.is_nan() || dt > MAX_GYRO_STEP_FACTOR * tq {
            return Err(CalibError::Input(format!(
                "gyro: row {}: time step {dt} s is not in (0, {MAX_GYRO_STEP_FACTOR}·Tq = {} s]",
                s + 1,
                MAX_GYRO_STEP_FACTOR * tq
            )));
        }
    }
    for (s, d) in dtheta_g_rad.iter().enumerate() {
        if !vec3::is_finite(*d) || !gyro_t[s].is_finite() {
            return Err(CalibError::Input(format!("gyro: row {s}: non-finite value")));
        }
    }
    // Nodes: node 0 at gyro_t[0] − Tq, node s + 1 at gyro_t[s].
    let mut nodes = Vec::with_capacity(n + 1);
    let mut phis = Vec::with_capacity(n);
    let mut q = Quat::IDENTITY;
    nodes.push(q);
    let mut prev = dtheta_g_rad[0];
    for d in dtheta_g_rad {
        let phi = coning_step(prev, *d);
        q = q.mul(&Quat::from_rotvec(phi));
        // Renormalise the rounding (a unit quaternion times a unit quaternion).
        q = q.normalized().unwrap_or(q);
        nodes.push(q);
        phis.push(phi);
        prev = *d;
    }
    let t_start = gyro_t[0] - (gyro_t[1] - gyro_t[0]);
    let node_t = |i: usize| if i == 0 { t_start } else { gyro_t[i - 1] };
    let tol = SAME_INSTANT_FRACTION * tq;
    let mut out = Vec::with_capacity(times.len());
    for &t in times {
        if !t.is_finite() || t < t_start - tol || t > gyro_t[n - 1] + tol {
            out.push(None);
            continue;
        }
        // First node with time ≥ t − tol.
        let i = gyro_t.partition_point(|&x| x < t - tol) + 1;
        let i = if t_start >= t - tol { 0 } else { i };
        let ti = node_t(i.min(n));
        if (ti - t).abs() <= tol {
            out.push(nodes.get(i).copied());
        } else {
            // Between nodes i − 1 and i: Λ(t) = Λ_{i−1} ∘ exp(f φ_i), f the fraction of the step.
            let (Some(q0), Some(phi)) = (nodes.get(i - 1), phis.get(i - 1)) else {
                out.push(None);
                continue;
            };
            let t0 = node_t(i - 1);
            let f = (t - t0) / (ti - t0);
            out.push(Some(q0.mul(&Quat::from_rotvec(vec3::scale(*phi, f)))));
        }
    }
    Ok(out)
}

/// Mean rate over (t − To/2, t + To/2] from the cumulative increments (linear inside a step).
fn increment_mean(gyro_t: &[f64], cumulative: &[Vec3], t: f64, to: f64) -> Option<Vec3> {
    let n = gyro_t.len();
    let tq = gyro_t.get(1)? - gyro_t.first()?;
    let t_start = gyro_t.first()? - tq;
    let at = |x: f64| -> Option<Vec3> {
        if x < t_start - 1e-9 * tq || x > gyro_t.last()? + 1e-9 * tq {
            return None;
        }
        // Node i (time t_start for i = 0, gyro_t[i − 1] otherwise) holds cumulative[i].
        let i = gyro_t.partition_point(|&g| g < x);
        let (t1, c1) = (*gyro_t.get(i.min(n - 1))?, *cumulative.get(i.min(n - 1) + 1)?);
        let (t0, c0) = if i == 0 { (t_start, *cumulative.first()?) } else { (gyro_t[i - 1], *cumulative.get(i)?) };
        let f = if t1 > t0 { ((x - t0) / (t1 - t0)).clamp(0.0, 1.0) } else { 0.0 };
        Some(vec3::add(c0, vec3::scale(vec3::sub(c1, c0), f)))
    };
    let (a, b) = (at(t - 0.5 * to)?, at(t + 0.5 * to)?);
    Some(vec3::scale(vec3::sub(b, a), 1.0 / to))
}

/// The rate at the centre of a window of attitudes: MRP relative to the centre, SG smoothing and
/// differentiation, inverse MRP kinematics. `window` holds 2h + 1 attitudes spaced by `dt_s`.
#[must_use]
pub fn window_rate(sg: &SavGol, window: &[Quat], dt_s: f64) -> Option<Vec3> {
    let h = sg.half_window();
    let centre = window.get(h)?;
    if window.len() != 2 * h + 1 {
        return None;
    }
    let mut sigma = [0.0; 3];
    let mut sigma_dot = [0.0; 3];
    for ((q, s), d) in window.iter().zip(sg.smooth()).zip(sg.deriv()) {
        let rel = mrp::from_quat(&centre.conj_mul(q));
        sigma = vec3::axpy(sigma, *s, rel);
        sigma_dot = vec3::axpy(sigma_dot, *d / dt_s, rel);
    }
    let w = mrp::omega_from_sigma_dot(sigma, sigma_dot);
    vec3::is_finite(w).then_some(w)
}

/// AS-derived and IB-derived rates at the AS instants, through the same filter.
///
/// `star_valid` marks usable AS samples (`None` = all valid). A centre k is used when the 2h + 1
/// AS samples around it are valid, uniformly spaced (To) and covered by the gyro data.
pub fn extract_rates(
    gyro_t: &[f64],
    dtheta_g_rad: &[Vec3],
    star_t: &[f64],
    star_q: &[Quat],
    star_valid: Option<&[bool]>,
    cfg: &AlignmentConfig,
) -> Result<RateSeries, CalibError> {
    let sg = cfg.validate()?;
    let h = sg.half_window();
    let k_n = star_t.len();
    if star_q.len() != k_n || star_valid.is_some_and(|v| v.len() != k_n) {
        return Err(CalibError::Input("star: t, q and valid must have the same length".into()));
    }
    if k_n < 2 * h + 1 {
        return Err(CalibError::Input(format!("star: {k_n} rows, fewer than one filter window ({})", 2 * h + 1)));
    }
    for (k, w) in star_t.windows(2).enumerate() {
        if w[1] <= w[0] || w[1].is_nan() || w[0].is_nan() {
            return Err(CalibError::Input(format!("star: row {}: time not increasing", k + 1)));
        }
    }
    let mut steps: Vec<f64> = star_t.windows(2).map(|w| w[1] - w[0]).collect();
    let to = median(&mut steps);
    let mut gsteps: Vec<f64> = gyro_t.windows(2).map(|w| w[1] - w[0]).collect();
    let tq = median(&mut gsteps);
    let q_g = gyro_attitude_at(gyro_t, dtheta_g_rad, star_t)?;
    // Usable AS samples: valid, finite and unit within 1e-6 (normalised).
    let q_a: Vec<Option<Quat>> = star_q
        .iter()
        .enumerate()
        .map(|(k, q)| {
            let ok = star_valid.is_none_or(|v| v.get(k).copied().unwrap_or(false));
            let n = q.norm();
            (ok && q.is_finite() && (n - 1.0).abs() < 1e-6).then(|| q.normalized()).flatten()
        })
        .collect();
    // Σ of the increments up to each gyro node (for GyroRate::IncrementMean only).
    let mut cumulative = Vec::with_capacity(gyro_t.len() + 1);
    if cfg.gyro_rate == GyroRate::IncrementMean {
        let mut c = [0.0; 3];
        cumulative.push(c);
        for d in dtheta_g_rad {
            c = vec3::add(c, *d);
            cumulative.push(c);
        }
    }
    let mut out = RateSeries { t: vec![], omega_a: vec![], omega_g: vec![], to_s: to, tq_s: tq };
    let mut wa: Vec<Quat> = Vec::with_capacity(2 * h + 1);
    let mut wg: Vec<Quat> = Vec::with_capacity(2 * h + 1);
    for k in h..k_n - h {
        wa.clear();
        wg.clear();
        let tk = star_t[k];
        let mut ok = true;
        for j in k - h..=k + h {
            let expected = tk + (j as f64 - k as f64) * to;
            match (q_a[j], q_g[j]) {
                (Some(a), Some(g)) if (star_t[j] - expected).abs() <= AS_SPACING_TOL * to => {
                    wa.push(a);
                    wg.push(g);
                }
                _ => {
                    ok = false;
                    break;
                }
            }
        }
        if !ok {
            continue;
        }
        let g = match cfg.gyro_rate {
            GyroRate::SameFilter => window_rate(&sg, &wg, to),
            GyroRate::IncrementMean => increment_mean(gyro_t, &cumulative, tk, to),
        };
        if let (Some(a), Some(g)) = (window_rate(&sg, &wa, to), g) {
            out.t.push(tk);
            out.omega_a.push(a);
            out.omega_g.push(g);
        }
    }
    Ok(out)
}
