//! The whole-pass RTS smoother as it was before the streaming one (`src/smoother/`): it stores
//! every gyro step (prior, posterior, Φ) and runs the backward pass per gyro sample. Kept here, for
//! the tests only, as the reference the instant-based smoother must reproduce to rounding (and the
//! forward MEKF bit for bit). Equations: Rauch, Tung & Striebel 1965 (AIAA J. 3(8)); Crassidis &
//! Junkins, *Optimal Estimation of Dynamic Systems*, 2nd ed., §5.4.2.
#![allow(dead_code)]

use astrosins_core::correct::mekf::{Mekf, MekfConfig, MekfConfigError, MekfCounters, UpdateOutcome};
use astrosins_core::math::{error_vector, mat3, vec3, Mat3, Quat, Vec3};
use astrosins_core::math::{mat6, Mat6};

/// Two time tags closer than this are the same instant (float rounding of k·Tq is ≪ 1 µs).
pub const TIME_TOL_S: f64 = 1e-6;
/// Consecutive gyro time tags more than this many Tq apart are a gap (lost increments), bridged by
/// [`Mekf::bridge_gap`].
pub const GAP_FACTOR: f64 = 1.5;

/// One AS sample: time tag, quaternion (B relative to I), body-axes noise covariance [rad²],
/// and whether it is usable (`valid` column).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StarSample {
    pub t: f64,
    pub q: Quat,
    pub r_body: Mat3,
    pub valid: bool,
}

/// What became of each AS sample in a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StarResult {
    /// NIS (NaN when no update was attempted).
    pub nis: f64,
    /// `None` for a sample marked invalid or outside the gyro time span.
    pub outcome: Option<UpdateOutcome>,
}

/// Estimates at the gyro time tags `t[k]` (rows from the first one where the filter has an attitude).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Estimates {
    pub t: Vec<f64>,
    pub q: Vec<Quat>,
    pub omega: Vec<Vec3>,
    pub bias: Vec<Vec3>,
    /// Attitude 1σ per axis [rad].
    pub sigma_att: Vec<Vec3>,
    /// Bias 1σ per axis [rad/s].
    pub sigma_bias: Vec<Vec3>,
    /// Full covariance at every row.
    pub p: Vec<Mat6>,
    /// False where the filter cannot vouch for the row (a gyro saturation not yet followed by a
    /// re-acquisition of the attitude, [`Mekf::quality`]).
    pub quality: Vec<bool>,
}

impl Estimates {
    fn push(&mut self, t: f64, q: Quat, omega: Vec3, bias: Vec3, p: &Mat6, quality: bool) {
        let s = |i: usize| p[i][i].max(0.0).sqrt();
        self.t.push(t);
        self.q.push(q);
        self.omega.push(omega);
        self.bias.push(bias);
        self.sigma_att.push([s(0), s(1), s(2)]);
        self.sigma_bias.push([s(3), s(4), s(5)]);
        self.p.push(*p);
        self.quality.push(quality);
    }
}

/// A whole forward run.
#[derive(Clone, Debug, PartialEq)]
pub struct MekfRun {
    pub estimates: Estimates,
    pub star: Vec<StarResult>,
    /// The filter's counters at the end of the pass (AS outcomes, gyro spikes and saturation).
    pub counters: MekfCounters,
}

/// Why a run could not start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RunError {
    Config(MekfConfigError),
    /// Gyro times must be finite and strictly increasing; star times finite and non-decreasing.
    Time,
    /// No initial attitude: no valid AS sample and none given.
    NoAttitude,
}

impl core::fmt::Display for RunError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RunError::Config(e) => write!(f, "invalid MEKF configuration: {e:?}"),
            RunError::Time => write!(f, "time tags must be finite and increasing"),
            RunError::NoAttitude => write!(f, "no initial attitude: no valid star sample and no initial quaternion"),
        }
    }
}

impl std::error::Error for RunError {}

/// One forward step record for the smoother.
#[derive(Clone, Copy, Debug)]
struct Step {
    t: f64,
    q_prior: Quat,
    b_prior: Vec3,
    p_prior: Mat6,
    q_post: Quat,
    b_post: Vec3,
    p_post: Mat6,
    omega: Vec3,
    /// Φ from the previous step to this one.
    phi: Mat6,
    /// The filter restarted at this step: the backward pass does not cross it.
    restart: bool,
    /// [`Mekf::quality`] after the updates at this step.
    quality: bool,
    /// Steps before this one whose increments the screen now finds saturated too
    /// ([`Mekf::saturated_before`]), or whose attitude a gross re-acquisition contradicts
    /// ([`Mekf::superseded_steps`]): their rows are flagged.
    flag_back: usize,
}

/// Flags the last `n` rows of `quality` (a saturation recognised late, [`Step::flag_back`]).
fn flag_back(quality: &mut [bool], n: usize) {
    let from = quality.len().saturating_sub(n);
    for q in quality.iter_mut().skip(from) {
        *q = false;
    }
}

fn check_times(t_gyro: &[f64], star: &[StarSample]) -> Result<(), RunError> {
    let inc = t_gyro.windows(2).all(|w| w[1] > w[0]) && t_gyro.iter().all(|t| t.is_finite());
    let nondec = star.windows(2).all(|w| w[1].t >= w[0].t) && star.iter().all(|s| s.t.is_finite());
    if inc && nondec {
        Ok(())
    } else {
        Err(RunError::Time)
    }
}

/// The forward pass shared by [`run_mekf`] and [`smooth`]; `record` sees every gyro step.
fn forward(
    cfg: &MekfConfig,
    t_gyro: &[f64],
    dtheta_g_rad: &[Vec3],
    star: &[StarSample],
    q0: Option<Quat>,
    mut record: impl FnMut(&Mekf, Step),
) -> Result<(Vec<StarResult>, MekfCounters), RunError> {
    check_times(t_gyro, star)?;
    let mut f = Mekf::new(cfg).map_err(RunError::Config)?;
    let mut results = vec![StarResult { nis: f64::NAN, outcome: None }; star.len()];
    let n = t_gyro.len().min(dtheta_g_rad.len());
    // The first increment covers (t_0 − Tq, t_0]: samples at or before its start apply first.
    let t_start = t_gyro.first().map_or(f64::INFINITY, |t| t - cfg.tq_s);
    let mut j = 0;
    if let Some(q) = q0 {
        if !f.initialize(&q) {
            return Err(RunError::NoAttitude);
        }
    }
    let apply = |f: &mut Mekf, s: &StarSample, dt_carry: f64, res: &mut StarResult| -> bool {
        if !s.valid {
            return false;
        }
        let q = if dt_carry > TIME_TOL_S {
            // Carry the sample to the gyro time with the current rate estimate (known from the
            // first increment on, also before initialisation: an uncarried first sample starts the
            // attitude |ω|·Δt off and the bias estimate absorbs it for tens of seconds).
            s.q.mul(&Quat::from_rotvec(vec3::scale(f.state().omega_b_rad_s, dt_carry)))
        } else {
            s.q
        };
        let st = f.update(&q, &s.r_body);
        *res = StarResult { nis: st.nis, outcome: Some(st.outcome) };
        st.outcome == UpdateOutcome::Restarted
    };
    while j < star.len() && star[j].t <= t_start + TIME_TOL_S {
        // Before the gyro stream: only the last valid sample matters (initialisation).
        apply(&mut f, &star[j], 0.0, &mut results[j]);
        j += 1;
    }
    for k in 0..n {
        let t = t_gyro[k];
        if k > 0 && t - t_gyro[k - 1] > GAP_FACTOR * cfg.tq_s {
            // Lost increments: bridged, the attitude re-acquired from the AS (Mekf::bridge_gap).
            let missing = ((t - t_gyro[k - 1]) / cfg.tq_s).round() - 1.0;
            f.bridge_gap(if missing >= 1.0 { missing.min(u64::MAX as f64) as u64 } else { 1 });
            // AS samples inside the gap cannot be carried to a gyro time (no increments there):
            // left unused, the attitude is re-acquired from the samples after it.
            while j < star.len() && star[j].t < t - cfg.tq_s - TIME_TOL_S {
                j += 1;
            }
        }
        let status = f.propagate(dtheta_g_rad[k]);
        let prior = f.state();
        let phi = if status == astrosins_core::correct::mekf::PropagateStatus::Propagated {
            f.last_transition()
        } else {
            mat6::identity()
        };
        let mut restart = false;
        let mut superseded = 0;
        while j < star.len() && star[j].t <= t + TIME_TOL_S {
            restart |= apply(&mut f, &star[j], t - star[j].t, &mut results[j]);
            superseded = superseded.max(f.superseded_steps());
            j += 1;
        }
        if f.is_initialized() {
            let post = f.state();
            record(
                &f,
                Step {
                    t,
                    q_prior: prior.q_bi,
                    b_prior: prior.bias_rad_s,
                    p_prior: prior.p,
                    q_post: post.q_bi,
                    b_post: post.bias_rad_s,
                    p_post: post.p,
                    omega: post.omega_b_rad_s,
                    phi,
                    restart,
                    quality: f.quality(),
                    flag_back: (f.saturated_before().max(superseded)) as usize,
                },
            );
        }
    }
    Ok((results, *f.counters()))
}

/// Runs the MEKF over a whole pass; one estimate row per gyro sample from initialisation on.
pub fn run_mekf(
    cfg: &MekfConfig,
    t_gyro: &[f64],
    dtheta_g_rad: &[Vec3],
    star: &[StarSample],
    q0: Option<Quat>,
) -> Result<MekfRun, RunError> {
    let mut est = Estimates::default();
    let (results, counters) = forward(cfg, t_gyro, dtheta_g_rad, star, q0, |_, s| {
        flag_back(&mut est.quality, s.flag_back);
        est.push(s.t, s.q_post, s.omega, s.b_post, &s.p_post, s.quality);
    })?;
    if est.t.is_empty() && !t_gyro.is_empty() {
        return Err(RunError::NoAttitude);
    }
    Ok(MekfRun { estimates: est, star: results, counters })
}

/// Forward MEKF plus backward RTS pass: smoothed estimates at every gyro sample.
pub fn smooth(
    cfg: &MekfConfig,
    t_gyro: &[f64],
    dtheta_g_rad: &[Vec3],
    star: &[StarSample],
    q0: Option<Quat>,
) -> Result<MekfRun, RunError> {
    let mut steps: Vec<Step> = Vec::with_capacity(t_gyro.len());
    let mut quality = Vec::with_capacity(t_gyro.len());
    let (results, counters) = forward(cfg, t_gyro, dtheta_g_rad, star, q0, |_, s| {
        flag_back(&mut quality, s.flag_back);
        quality.push(s.quality);
        steps.push(s);
    })?;
    let Some(last) = steps.last() else {
        return Err(RunError::NoAttitude);
    };
    let n = steps.len();
    let mut qs = vec![Quat::IDENTITY; n];
    let mut bs = vec![[0.0; 3]; n];
    let mut ps = vec![mat6::ZERO; n];
    qs[n - 1] = last.q_post;
    bs[n - 1] = last.b_post;
    ps[n - 1] = last.p_post;
    for k in (0..n - 1).rev() {
        let (cur, next) = (&steps[k], &steps[k + 1]);
        // C = P⁺_k Φᵀ (P⁻_{k+1})⁻¹; a singular prior (no process noise at all) leaves the forward value.
        let c = match mat6::spd_inverse(&next.p_prior) {
            Some(inv) if !next.restart => mat6::mul(&mat6::mul(&cur.p_post, &mat6::transpose(&next.phi)), &inv),
            _ => mat6::ZERO,
        };
        let dth = error_vector(&next.q_prior, &qs[k + 1]);
        let db = vec3::sub(bs[k + 1], next.b_prior);
        let dx = mat6::mul_vec(&c, &[dth[0], dth[1], dth[2], db[0], db[1], db[2]]);
        qs[k] = cur.q_post.mul(&Quat::from_rotvec([dx[0], dx[1], dx[2]])).normalized().unwrap_or(cur.q_post);
        bs[k] = vec3::add(cur.b_post, [dx[3], dx[4], dx[5]]);
        let dp = mat6::sub(&ps[k + 1], &next.p_prior);
        ps[k] = mat6::symmetrized(&mat6::add(&cur.p_post, &mat6::mul(&mat6::mul(&c, &dp), &mat6::transpose(&c))));
    }
    let mut est = Estimates::default();
    for (k, s) in steps.iter().enumerate() {
        // ω̂ = corrected gyro rate + b̂: replace the forward bias by the smoothed one.
        let omega = vec3::add(vec3::sub(s.omega, s.b_post), bs[k]);
        // A row the forward filter could not vouch for stays flagged: the backward pass does not
        // cross the re-acquisition that ends such a stretch, so nothing repairs it.
        est.push(s.t, qs[k], omega, bs[k], &ps[k], quality[k]);
    }
    Ok(MekfRun { estimates: est, star: results, counters })
}

/// Isotropic body noise `σ² I` [rad²].
#[must_use]
pub fn isotropic(sigma_rad: f64) -> Mat3 {
    mat3::scale(&mat3::IDENTITY, sigma_rad * sigma_rad)
}
