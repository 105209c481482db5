//! Offline IB/AS alignment and gyro scale calibration (paper §8; DESIGN.md §1, §7).
//!
//! **Model** (paper eq. 1, DESIGN.md §2): `ω^g_m = (1 − m) S^Δ (ω − b^g)` with `S^Δ = C(Λ^Δ)ᵀ`
//! mapping AS-frame (A ≡ B) components to gyro-frame (G) components, Δ the rotation vector of G
//! w.r.t. A and `b^g` in A axes.
//!
//! **Rates from both sensors, through one filter** ([`extract_rates`]):
//! * AS: quaternions `Λ^a_k` at the AS instants `t_k`.
//! * IB: the increments propagated to a gyro-frame attitude `Λ^g` with the two-sample
//!   coning-corrected rotation vector `φ_s = i_s + (1/12) i_{s−1} × i_s` (Miller 1983,
//!   J. Guidance 6(4), eq. 13 with the two-sample coefficient), `Λ^g_{s} = Λ^g_{s−1} ∘ exp(φ_s)`,
//!   sampled at the same `t_k`.
//! * For each centre k, both series: MRP relative to the centre, `σ_j = mrp(Λ̃_k ∘ Λ_{k+j})`
//!   (|σ| stays far below 1 inside a window, so no window crosses a shadow switch), Savitzky–Golay
//!   smoothing and differentiation over `2h + 1` samples, then the inverse MRP kinematics
//!   `ω = 4/(1+σ²)² {I(1−σ²) − 2[σ×] + 2σσᵀ} σ̇` (paper §1). Identical filter, identical sampling:
//!   the two rate series have the same delay (zero: the window is centred) and distortion.
//!
//! **Estimators.** [`paper_estimate`]: m from the ratio of moduli `|ω̂^g| / |ω̂^a − b̂| = 1 − m`
//! and Λ^Δ from QUEST (Shuster & Oh 1981) on the unit vectors, over fast samples (|ω| above
//! `min_rate_rad_s`), alternating with a bias estimate from slow samples
//! `b̂ = mean(ω̂^a − S^Δᵀ ω̂^g /(1 − m̂))` that uses the current (m̂, Δ̂), so that it is not
//! contaminated by them. [`joint_estimate`]: linear least squares of `ω̂^g = M ω̂^a + c` over all
//! samples, `M = (1 − m) S^Δ`, `c = −M b^g`, with 1σ from the LS covariance scaled by the residual
//! variance; `M = R P` (polar decomposition) gives `S^Δ = R` and `1 − m = tr P / 3`; the rest of
//! P is the non-orthogonal residual, reported.
//!
//! **Observability** ([`Observability`]): from the spread of the rate directions (eigenvalues of
//! the scatter of ω̂^a), with the named threshold [`MIN_RATE_SPREAD_RAD_S`].

// Small dense-matrix loops read best with explicit indices.
#![allow(clippy::needless_range_loop)]

pub mod banded;
pub mod bias_walk;
pub mod gls;
pub mod joint;
pub mod linalg;
pub mod newey_west;
pub mod noise_model;
pub mod paper;
pub mod rates;
pub mod rigid;
pub mod savgol;
pub mod screening;
pub mod synthetic;

use astrosins_core::calibration::GyroCalibration;
use astrosins_core::math::{mat3, vec3, Mat3, Quat, Vec3, RAD_PER_DEG};
pub use bias_walk::bias_knots;
pub use gls::{weighted_rigid_estimate, CramerRao, NoiseWeighting};
pub use joint::{joint_estimate, JointEstimate};
pub use noise_model::{residual_covariance, RateNoise};
pub use paper::{paper_estimate, PaperEstimate};
pub use rates::{extract_rates, gyro_attitude_at, window_rate};
pub use rigid::{rigid_estimate, rigid_estimate_weighted, RigidEstimate, SigmaSource};
pub use savgol::SavGol;
use std::fmt;

/// Default observability threshold: the RMS rate spread along a direction below which the data
/// do not determine the parameters tied to it. 0.05 °/s is ~10⁴× the rate noise of the AS
/// derivative (≈0.1″/s) and ~1 % of the paper's maneuver rates: below it the noise floor of Δ
/// grows past arcseconds and numbers would be noise or model error, not calibration.
pub const MIN_RATE_SPREAD_RAD_S: f64 = 0.05 * RAD_PER_DEG;
/// A direction whose spread is below this fraction of the largest spread is also taken as
/// unobservable (conditioning of the normal matrix, 1/ratio² ≈ 10⁶).
pub const MIN_SPREAD_RATIO: f64 = 1e-3;
/// Time tags closer than this fraction of Tq are the same instant.
const SAME_INSTANT_FRACTION: f64 = 1e-6;
/// A gap in the gyro clock beyond this multiple of Tq breaks the propagation.
const MAX_GYRO_STEP_FACTOR: f64 = 1.5;
/// AS samples count as uniformly spaced within this fraction of To.
const AS_SPACING_TOL: f64 = 1e-3;
/// Outlier screening: a sample whose residual norm exceeds this many local robust σ is dropped
/// (χ with 3 degrees of freedom: P(|r| > 6σ) ≈ 1e-7 for Gaussian noise, so clean data lose nothing).
pub const OUTLIER_SIGMA: f64 = 6.0;
/// Half width of the neighbourhood [samples] for the local robust scale (±10 s at 4 Hz): the AS
/// noise may grow with the rate, so one global scale would clip the maneuvers.
const OUTLIER_SCALE_HALF_WIDTH: usize = 40;
/// Median of the χ₃ distribution (norm of a 3-vector of unit normals): σ ≈ median|r| / 1.5382.
const CHI3_MEDIAN: f64 = 1.538_2;
/// The alternation stops when m̂ moves by less than this and Δ̂ by less than this [rad].
const ALTERNATION_TOL: f64 = 1e-12;

/// How the IB-derived rates are formed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum GyroRate {
    /// Through the same MRP + Savitzky–Golay + inverse-kinematics chain as the AS rates (the method).
    #[default]
    SameFilter,
    /// The plain mean of the increments over the To interval centred at t_k, for comparison only:
    /// biased by ω̈·To²/24 against the SG-filtered AS rates (DESIGN.md §7).
    IncrementMean,
}

/// How the rigid fit weighs its samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Weighting {
    /// Every sample alike (uncertainty: Newey–West from the data).
    Uniform,
    /// By the local robust scale of the residuals ([`local_noise_weights`]; Newey–West).
    Local,
    /// By the noise model, each sample's own 3×3 covariance ([`NoiseWeighting::PerSample`]).
    PerSample,
    /// By the noise model with the correlation of the SG-differentiated noise (the default;
    /// [`NoiseWeighting::Correlated`]). Needs a [`RateNoise`].
    #[default]
    Correlated,
}

/// Default knot spacing of the bias random walk of the weighted fit [s] ([`bias_walk`]).
pub const BIAS_KNOT_SPACING_S: f64 = bias_walk::DEFAULT_KNOT_SPACING_S;

/// Settings of the calibration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AlignmentConfig {
    /// Savitzky–Golay half window h (window of 2h + 1 AS samples).
    pub sg_half_window: usize,
    /// Savitzky–Golay polynomial degree (DESIGN.md §7: 2 leaves hundreds of arcsec, 3 with 13
    /// samples ≈3″ when the gyro rates are not filtered alike; ≥ 4–5 leaves no systematic part).
    pub sg_order: usize,
    /// Samples with |ω̂^a| above this enter the paper's (m, Δ) estimator (the maneuvers).
    pub min_rate_rad_s: f64,
    /// Samples with |ω̂^a| below this enter the bias estimate (the routes).
    pub bias_max_rate_rad_s: f64,
    /// Alternations bias ↔ (m, Δ) at most.
    pub iterations: usize,
    /// Observability threshold on the RMS rate spread per direction.
    pub min_rate_spread_rad_s: f64,
    /// How the IB rates are formed (default: the same filter as the AS rates).
    pub gyro_rate: GyroRate,
    /// How the rigid fit weighs its samples (the default needs a noise model).
    pub weighting: Weighting,
    /// Knot spacing of the bias random walk of the noise-weighted fit [s]; 0 = a constant bias.
    pub bias_knot_spacing_s: f64,
}

impl Default for AlignmentConfig {
    fn default() -> Self {
        Self {
            sg_half_window: 6,
            sg_order: 5,
            min_rate_rad_s: 1.0 * RAD_PER_DEG,
            bias_max_rate_rad_s: 0.6 * RAD_PER_DEG,
            iterations: 10,
            min_rate_spread_rad_s: MIN_RATE_SPREAD_RAD_S,
            gyro_rate: GyroRate::SameFilter,
            weighting: Weighting::Correlated,
            bias_knot_spacing_s: BIAS_KNOT_SPACING_S,
        }
    }
}

/// Parameters the data cannot determine.
#[derive(Clone, Debug, PartialEq)]
pub enum Unobservable {
    /// The scale error m (too little rotation: no sample fast enough, or no rate variation).
    ScaleError,
    /// The misalignment component about this unit axis (A axes): the rates span one direction.
    MisalignmentAbout(Vec3),
    /// The whole misalignment (no usable rate direction at all).
    Misalignment,
    /// The joint estimator's M·n along this unit axis (the rates do not vary along n); the
    /// paper's (m, Δ) may still be determined.
    JointMatrixAlong(Vec3),
}

impl fmt::Display for Unobservable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ax = |v: &Vec3| format!("({:.3}, {:.3}, {:.3})", v[0], v[1], v[2]);
        match self {
            Self::ScaleError => write!(f, "scale error m"),
            Self::MisalignmentAbout(e) => write!(f, "misalignment component about the axis {}", ax(e)),
            Self::Misalignment => write!(f, "misalignment Δ (all components)"),
            Self::JointMatrixAlong(e) => write!(f, "joint matrix M along the axis {}", ax(e)),
        }
    }
}

/// Errors of the calibration.
#[derive(Clone, Debug, PartialEq)]
pub enum CalibError {
    /// Invalid settings.
    Config(String),
    /// Invalid input data (message names the stream and row).
    Input(String),
    /// The data do not determine these parameters (with the observability analysis).
    Unobservable { params: Vec<Unobservable>, observability: Box<Observability>, reason: String },
}

impl fmt::Display for CalibError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Config(s) => write!(f, "calibration settings: {s}"),
            Self::Input(s) => write!(f, "calibration input: {s}"),
            Self::Unobservable { params, reason, .. } => {
                let names: Vec<String> = params.iter().map(ToString::to_string).collect();
                write!(f, "unobservable: {} ({reason})", names.join("; "))
            }
        }
    }
}

impl std::error::Error for CalibError {}

impl AlignmentConfig {
    /// Checks the settings once.
    pub fn validate(&self) -> Result<SavGol, CalibError> {
        let sg = SavGol::new(self.sg_half_window, self.sg_order).map_err(CalibError::Config)?;
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if !pos(self.min_rate_rad_s) || !pos(self.bias_max_rate_rad_s) || !pos(self.min_rate_spread_rad_s) {
            return Err(CalibError::Config("rate thresholds must be finite and positive".into()));
        }
        if self.iterations == 0 {
            return Err(CalibError::Config("iterations must be at least 1".into()));
        }
        if !(self.bias_knot_spacing_s >= 0.0 && self.bias_knot_spacing_s.is_finite()) {
            return Err(CalibError::Config("bias knot spacing must be finite and ≥ 0 (0 = constant bias)".into()));
        }
        Ok(sg)
    }
}

/// Rates from both sensors at the AS instants whose full window is usable.
#[derive(Clone, Debug, PartialEq)]
pub struct RateSeries {
    /// Centre times t_k [s].
    pub t: Vec<f64>,
    /// ω̂^a_k [rad/s], AS (body) axes.
    pub omega_a: Vec<Vec3>,
    /// ω̂^g_k [rad/s], gyro axes (includes the bias, scale and misalignment of eq. 1).
    pub omega_g: Vec<Vec3>,
    /// AS period To [s] (median spacing).
    pub to_s: f64,
    /// Gyro period Tq [s] (median spacing).
    pub tq_s: f64,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Spread of the rate directions and what it leaves unobservable.
#[derive(Clone, Debug, PartialEq)]
pub struct Observability {
    /// RMS rate along each principal direction of the (uncentred) scatter of the fast samples'
    /// ω̂^a, descending [rad/s] (paper estimator).
    pub fast_spread_rad_s: Vec3,
    /// The principal directions (unit, A axes).
    pub fast_directions: [Vec3; 3],
    /// RMS rate variation along each principal direction of the centred scatter of all samples,
    /// descending [rad/s] (joint estimator, whose constant c absorbs the mean).
    pub all_spread_rad_s: Vec3,
    /// Its principal directions.
    pub all_directions: [Vec3; 3],
    /// Number of fast samples (|ω̂^a| > `min_rate_rad_s`).
    pub fast_samples: usize,
    /// Number of slow samples (|ω̂^a| < `bias_max_rate_rad_s`).
    pub slow_samples: usize,
    /// The threshold used [rad/s].
    pub threshold_rad_s: f64,
    /// Unobservable for the paper estimator.
    pub paper_unobservable: Vec<Unobservable>,
    /// Unobservable for the joint estimator.
    pub joint_unobservable: Vec<Unobservable>,
    /// Unobservable for the rigid joint estimator (needs two rate directions, not three).
    pub rigid_unobservable: Vec<Unobservable>,
}

fn scatter(vs: &[Vec3], centre: bool) -> (Vec3, [Vec3; 3]) {
    let n = vs.len().max(1) as f64;
    let mean = if centre { vs.iter().fold([0.0; 3], |a, v| vec3::add(a, *v)).map(|x| x / n) } else { [0.0; 3] };
    let mut s = [[0.0; 3]; 3];
    for v in vs {
        let d = vec3::sub(*v, mean);
        s = mat3::add(&s, &mat3::outer(d, d));
    }
    let (vals, vecs) = linalg::sym_eigen3(&mat3::scale(&s, 1.0 / n));
    (vals.map(|x| x.max(0.0).sqrt()), vecs)
}

/// Observability analysis of a rate series.
#[must_use]
pub fn observability(rates: &RateSeries, cfg: &AlignmentConfig) -> Observability {
    let fast: Vec<Vec3> = rates.omega_a.iter().copied().filter(|w| vec3::norm(*w) > cfg.min_rate_rad_s).collect();
    let slow = rates.omega_a.iter().filter(|w| vec3::norm(**w) < cfg.bias_max_rate_rad_s).count();
    let (fs, fd) = scatter(&fast, false);
    let (als, ad) = scatter(&rates.omega_a, true);
    let thr = cfg.min_rate_spread_rad_s;
    let weak = |spread: &Vec3, k: usize| spread[k] < thr || spread[k] < MIN_SPREAD_RATIO * spread[0];
    // Too few samples or no rate spread: nothing; one direction only: Δ about it leaves every rate
    // unchanged (the first entry of each list below).
    let base = |n: usize, min_n: usize, spread: &Vec3, dirs: &[Vec3; 3]| -> Vec<Unobservable> {
        if n < min_n || weak(spread, 0) {
            vec![Unobservable::ScaleError, Unobservable::Misalignment]
        } else if weak(spread, 1) {
            vec![Unobservable::MisalignmentAbout(dirs[0])]
        } else {
            vec![]
        }
    };
    let paper = base(fast.len(), 3, &fs, &fd);
    let rigid = base(rates.omega_a.len(), 8, &als, &ad);
    let mut joint = base(rates.omega_a.len(), 5, &als, &ad);
    if !matches!(joint.first(), Some(Unobservable::ScaleError)) {
        // The full matrix M also loses the rows along every weak direction.
        if weak(&als, 1) {
            joint.push(Unobservable::JointMatrixAlong(ad[1]));
        }
        if weak(&als, 2) {
            joint.push(Unobservable::JointMatrixAlong(ad[2]));
        }
    }
    Observability {
        fast_spread_rad_s: fs,
        fast_directions: fd,
        all_spread_rad_s: als,
        all_directions: ad,
        fast_samples: fast.len(),
        slow_samples: slow,
        threshold_rad_s: thr,
        paper_unobservable: paper,
        joint_unobservable: joint,
        rigid_unobservable: rigid,
    }
}

fn rotation_to_calibration(s_delta: &Mat3, scale: f64) -> (GyroCalibration, Quat) {
    // S^Δ = C(Λ^Δ)ᵀ ⇒ Λ^Δ = from_dcm(S^Δᵀ).
    let q = Quat::from_dcm(&mat3::transpose(s_delta)).canonical();
    (GyroCalibration { scale_error: 1.0 - scale, misalignment_rad: q.to_rotvec() }, q)
}

pub(crate) fn unobservable_err(params: Vec<Unobservable>, obs: &Observability, reason: &str) -> CalibError {
    CalibError::Unobservable { params, observability: Box::new(obs.clone()), reason: reason.to_string() }
}

/// Both estimators side by side, with the rates and the observability analysis.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationReport {
    pub rates: RateSeries,
    pub observability: Observability,
    pub paper: Result<PaperEstimate, CalibError>,
    pub joint: Result<JointEstimate, CalibError>,
    pub rigid: Result<RigidEstimate, CalibError>,
    /// Samples dropped by the outlier screening (their times).
    pub rejected_t: Vec<f64>,
    /// The increment screen ([`screening`]): spikes replaced, saturated increments, and the rate
    /// samples left out for a saturated increment in their window.
    pub gyro_spikes: usize,
    pub gyro_saturated: usize,
    pub saturated_excluded: usize,
    /// Star jumps against the gyro ([`screening::star_jumps`]) and the rate samples left out for one.
    pub star_jumps: usize,
    pub jump_excluded: usize,
}

/// Per-sample weights 1/σ̂_k² from the local robust scale of the residuals against the rigid model
/// (median |r| over ±[`OUTLIER_SCALE_HALF_WIDTH`] samples / median of χ₃), normalised to mean 1.
/// For AS noise that grows with the rate; on homoscedastic data the weights are ≈1.
#[must_use]
pub fn local_noise_weights(rates: &RateSeries, scale: f64, q_delta: &Quat, bias_rad_s: &Vec3) -> Vec<f64> {
    let s = mat3::transpose(&q_delta.to_dcm());
    let norms: Vec<f64> = rates
        .omega_a
        .iter()
        .zip(&rates.omega_g)
        .map(|(a, g)| vec3::norm(vec3::sub(*g, vec3::scale(mat3::mul_vec(&s, vec3::sub(*a, *bias_rad_s)), scale))))
        .collect();
    let n = norms.len();
    let mut buf: Vec<f64> = Vec::with_capacity(2 * OUTLIER_SCALE_HALF_WIDTH + 1);
    let mut w: Vec<f64> = (0..n)
        .map(|k| {
            buf.clear();
            buf.extend_from_slice(
                &norms[k.saturating_sub(OUTLIER_SCALE_HALF_WIDTH)..(k + OUTLIER_SCALE_HALF_WIDTH + 1).min(n)],
            );
            let sigma = median(&mut buf) / CHI3_MEDIAN;
            1.0 / (sigma * sigma)
        })
        .collect();
    let finite_mean = w.iter().filter(|x| x.is_finite()).sum::<f64>() / n.max(1) as f64;
    for x in &mut w {
        *x = if x.is_finite() && finite_mean > 0.0 { *x / finite_mean } else { 1.0 };
    }
    w
}

/// Drops the samples whose residual against the rigid model `k S (ω^a − b)` exceeds
/// [`OUTLIER_SIGMA`] local robust σ (median absolute residual over ±[`OUTLIER_SCALE_HALF_WIDTH`]
/// samples). Returns the screened series and the times dropped.
#[must_use]
pub fn screen_outliers(rates: &RateSeries, scale: f64, q_delta: &Quat, bias_rad_s: &Vec3) -> (RateSeries, Vec<f64>) {
    let s = mat3::transpose(&q_delta.to_dcm());
    let norms: Vec<f64> = rates
        .omega_a
        .iter()
        .zip(&rates.omega_g)
        .map(|(a, g)| vec3::norm(vec3::sub(*g, vec3::scale(mat3::mul_vec(&s, vec3::sub(*a, *bias_rad_s)), scale))))
        .collect();
    let n = norms.len();
    let mut flagged = vec![];
    let mut buf: Vec<f64> = Vec::with_capacity(2 * OUTLIER_SCALE_HALF_WIDTH + 1);
    for k in 0..n {
        let lo = k.saturating_sub(OUTLIER_SCALE_HALF_WIDTH);
        let hi = (k + OUTLIER_SCALE_HALF_WIDTH + 1).min(n);
        buf.clear();
        buf.extend_from_slice(&norms[lo..hi]);
        let sigma = median(&mut buf) / CHI3_MEDIAN;
        if sigma > 0.0 && norms[k] > OUTLIER_SIGMA * sigma {
            flagged.push(rates.t[k]);
        }
    }
    // Only the flagged centres go: dropping the whole neighbourhood of a bad AS sample (every
    // window that contains it) was tried and is worse, because each gap in the series breaks the
    // telescoping of the differentiated noise and adds its end-point noise.
    let reach = 0.5 * rates.to_s;
    let mut keep = RateSeries { t: vec![], omega_a: vec![], omega_g: vec![], to_s: rates.to_s, tq_s: rates.tq_s };
    let mut rejected = vec![];
    let mut f = 0usize;
    for k in 0..n {
        let t = rates.t[k];
        while f < flagged.len() && flagged[f] < t - reach {
            f += 1;
        }
        if flagged.get(f).is_some_and(|x| (x - t).abs() <= reach) {
            rejected.push(t);
        } else {
            keep.t.push(t);
            keep.omega_a.push(rates.omega_a[k]);
            keep.omega_g.push(rates.omega_g[k]);
        }
    }
    (keep, rejected)
}

/// Screens the increments ([`screening`]: spikes replaced, rate samples near a saturation or a jump
/// of the star attitude left out), extracts the rates and runs the three estimators; screens
/// outliers against the rigid fit ([`screen_outliers`]) and re-runs them on the clean samples; then
/// weighs the rigid fit as `cfg.weighting` says (the noise-model weightings need `noise`) and, with a
/// noise model, adds the Cramér–Rao bound of the pass. Input errors fail the whole call; an
/// estimator that the data cannot support reports `CalibError::Unobservable` in its own slot.
pub fn calibrate(
    gyro_t: &[f64],
    dtheta_g_rad: &[Vec3],
    star_t: &[f64],
    star_q: &[Quat],
    star_valid: Option<&[bool]>,
    cfg: &AlignmentConfig,
    noise: Option<&RateNoise>,
) -> Result<CalibrationReport, CalibError> {
    let model_weighting = match cfg.weighting {
        Weighting::PerSample => Some(NoiseWeighting::PerSample),
        Weighting::Correlated => Some(NoiseWeighting::Correlated),
        Weighting::Uniform | Weighting::Local => None,
    };
    if model_weighting.is_some() && noise.is_none() {
        return Err(CalibError::Config(format!("weighting {:?} needs a noise model", cfg.weighting)));
    }
    if let Some(nm) = noise {
        nm.validate()?;
    }
    let mut steps: Vec<f64> = gyro_t.windows(2).map(|w| w[1] - w[0]).collect();
    let tq = median(&mut steps);
    let screened = screening::screen_increments(gyro_t, dtheta_g_rad, tq);
    let all_rates = extract_rates(gyro_t, &screened.dtheta_g_rad, star_t, star_q, star_valid, cfg)?;
    let half_span = cfg.sg_half_window as f64 * all_rates.to_s;
    let (all_rates, saturated_excluded) = screening::without_saturation(&all_rates, &screened.saturated_t, half_span);
    let jumps = screening::star_jumps(gyro_t, &screened.dtheta_g_rad, star_t, star_q, star_valid);
    let (all_rates, jump_excluded) = screening::without_saturation(&all_rates, &jumps, half_span);
    let run = |rates: &RateSeries| {
        let paper = paper_estimate(rates, cfg);
        let joint = joint_estimate(rates, cfg);
        // The rigid model starts from the paper's estimate (or the joint one, or nothing).
        let init = match (&paper, &joint) {
            (Ok(p), _) => (1.0 - p.calibration.scale_error, p.misalignment_quaternion, p.bias_rad_s),
            (_, Ok(j)) => (1.0 - j.calibration.scale_error, j.misalignment_quaternion, j.bias_rad_s),
            _ => (1.0, Quat::IDENTITY, [0.0; 3]),
        };
        let rigid = rigid_estimate(rates, cfg, init);
        (paper, joint, rigid)
    };
    let (mut paper, mut joint, mut rigid) = run(&all_rates);
    let mut rates = all_rates;
    let mut rejected_t = vec![];
    // Outlier screening against the first rigid fit, then one re-run on the clean samples.
    if let Ok(r) = &rigid {
        let (clean, rejected) =
            screen_outliers(&rates, 1.0 - r.calibration.scale_error, &r.misalignment_quaternion, &r.bias_rad_s);
        if !rejected.is_empty() {
            (paper, joint, rigid) = run(&clean);
            rates = clean;
            rejected_t = rejected;
        }
    }
    if let Ok(r) = &rigid {
        let init = (1.0 - r.calibration.scale_error, r.misalignment_quaternion, r.bias_rad_s);
        match (cfg.weighting, model_weighting, noise) {
            (Weighting::Local, _, _) => {
                let w = local_noise_weights(&rates, init.0, &init.1, &init.2);
                rigid = rigid_estimate_weighted(&rates, cfg, init, Some(&w));
            }
            (_, Some(mw), Some(nm)) => rigid = weighted_rigid_estimate(&rates, cfg, init, nm, mw),
            _ => {}
        }
    }
    // The bound of the pass beside an estimate that is not the noise-weighted one.
    if let (Ok(r), Some(nm), None) = (&mut rigid, noise, model_weighting) {
        let init = (1.0 - r.calibration.scale_error, r.misalignment_quaternion, r.bias_rad_s);
        if let Ok(w) = weighted_rigid_estimate(&rates, cfg, init, nm, NoiseWeighting::Correlated) {
            r.crb = w.crb;
        }
    }
    let observability = observability(&rates, cfg);
    Ok(CalibrationReport {
        rates,
        observability,
        paper,
        joint,
        rigid,
        rejected_t,
        gyro_spikes: screened.spikes,
        gyro_saturated: screened.saturated_t.len(),
        saturated_excluded,
        star_jumps: jumps.len(),
        jump_excluded,
    })
}
