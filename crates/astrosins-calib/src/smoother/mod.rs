//! MEKF runs over a gyro stream and an AS stream, and the Rauch–Tung–Striebel smoother over a
//! forward MEKF pass (post-processing; heap allowed). Both stream: the passes take the telemetry in
//! chunks ([`MekfStream::push`]) and emit their estimate rows at the output period only.
//!
//! **Forward pass** ([`forward`]): the gyro and AS streams are merged on one clock and drive the
//! core [`Mekf`](astrosins_core::correct::mekf::Mekf): every increment is propagated, then every AS
//! sample whose time tag is ≤ the gyro time (within [`TIME_TOL_S`]) updates. An AS sample tagged
//! between two gyro times (not on the gyro clock) is carried to the next gyro time with the current
//! rate estimate, `Λ_m ← Λ_m ∘ Λ(ω̂ Δt)` (first order in Δt ≤ Tq; `astrosins.estimate.run` first
//! retimes such samples onto the gyro clock with the increments themselves,
//! `astrosins_core::retime`, so this carry is only the fallback).
//!
//! **Output rows** fall on the multiples of Tp counted from the start of the first gyro interval,
//! `t_0 − Tq + k·Tp` (DESIGN.md §3; any epoch: the count starts at the data, not at t = 0): every
//! (Tp/Tq)-th gyro sample when Tp is a whole multiple of Tq (the default: robust to the last digits
//! of a Tq estimated from time tags on a large epoch), else the gyro times within
//! [`TP_MATCH_TOL_S`] of one. Rows carry Λ̂, ω̂, b̂, the 1σ and the covariance; nothing is built for
//! the other gyro samples.
//!
//! **Smoother** ([`rts`]): the forward pass stores its state at the *instants* only — the gyro steps
//! where AS samples were applied and the output rows — not at every gyro sample: the prior (after
//! propagation) and posterior (after the updates) state and covariance, and the transition from the
//! previous instant, composed over the gyro steps between (`Φ = Φ_k ⋯ Φ_{j+1}`; with no update in
//! between, `P⁺ = P⁻` at those steps and the per-step gains chain into one,
//! `C_j C_{j+1} ⋯ = P⁺_j Φᵀ (P⁻_k)⁻¹`, so the instants' results are those of the per-step RTS pass
//! to rounding). The backward pass on the error state (Rauch, Tung & Striebel 1965, AIAA J. 3(8);
//! Crassidis & Junkins, *Optimal Estimation of Dynamic Systems*, 2nd ed., §5.4.2, applied to the
//! multiplicative error state as in Markley & Crassidis 2014 §6.2), from instant k + 1 back to k:
//! - `C_k = P⁺_k Φ_{k+1}ᵀ (P⁻_{k+1})⁻¹`;
//! - the smoothed error at k+1 relative to the forward prior: `δθ = 2 vect(Λ̃⁻_{k+1} ∘ Λˢ_{k+1})`,
//!   `δb = bˢ_{k+1} − b⁻_{k+1}`; the correction at k: `(δθ_k, δb_k) = C_k (δθ, δb)`;
//! - `Λˢ_k = Λ⁺_k ∘ Λ(δθ_k)`, `bˢ_k = b⁺_k + δb_k`, `Pˢ_k = P⁺_k + C_k (Pˢ_{k+1} − P⁻_{k+1}) C_kᵀ`.
//!
//! The reference of the linearisation is the forward trajectory itself (whose error state is reset to
//! zero after every update), so the forward a-posteriori and a-priori error means are zero and only
//! the smoothed corrections propagate backwards. Memory: [`rts::INSTANT_BYTES`] per instant (one per
//! AS sample at Tp = To), nothing per gyro sample; beyond [`store::MEMORY_BLOCKS`] blocks of
//! instants the older ones wait in a temporary file ([`store`]), so a pass of any length is smoothed
//! in bounded memory.

pub mod forward;
pub mod rts;
pub mod store;

pub use forward::{Forward, Output};
pub use rts::Instants;

use astrosins_core::correct::mekf::{MekfConfig, MekfConfigError, MekfCounters, UpdateOutcome};
use astrosins_core::math::{mat3, Mat3, Mat6, Quat, Vec3};

/// Two time tags closer than this are the same instant (float rounding of k·Tq is ≪ 1 µs).
pub const TIME_TOL_S: f64 = 1e-6;
/// A gyro time within this of `t_0 − Tq + k·Tp` is an output row.
pub const TP_MATCH_TOL_S: f64 = 1e-6;
/// Consecutive gyro time tags more than this many Tq apart are a gap (lost increments), bridged by
/// [`Mekf::bridge_gap`](astrosins_core::correct::mekf::Mekf::bridge_gap).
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

impl StarResult {
    /// No update attempted.
    pub const UNUSED: StarResult = StarResult { nis: f64::NAN, outcome: None };
}

/// One estimate row: time, attitude, rate, bias, per-axis 1σ and the 6×6 error-state covariance
/// of (δθ, δb) (truth = Λ̂ ∘ δΛ(δθ), b = b̂ + δb).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    pub t: f64,
    pub q: Quat,
    pub omega: Vec3,
    pub bias: Vec3,
    pub p: Mat6,
    /// False where the filter cannot vouch for the row: after a gyro saturation or gap until the
    /// attitude is re-acquired ([`Mekf::attitude_held`](astrosins_core::correct::mekf::Mekf::attitude_held)),
    /// and the rows a gross re-acquisition contradicts.
    pub quality: bool,
}

impl Row {
    /// Attitude 1σ per axis [rad].
    #[must_use]
    pub fn sigma_att(&self) -> Vec3 {
        self.sigma(0)
    }

    /// Bias 1σ per axis [rad/s].
    #[must_use]
    pub fn sigma_bias(&self) -> Vec3 {
        self.sigma(3)
    }

    fn sigma(&self, from: usize) -> Vec3 {
        let s = |i: usize| self.p[from + i][from + i].max(0.0).sqrt();
        [s(0), s(1), s(2)]
    }
}

/// Estimates at the output rows, as columns.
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
    /// [`Row::quality`] of every row.
    pub quality: Vec<bool>,
}

impl Estimates {
    /// Appends a row.
    pub fn push(&mut self, r: &Row) {
        self.t.push(r.t);
        self.q.push(r.q);
        self.omega.push(r.omega);
        self.bias.push(r.bias);
        self.sigma_att.push(r.sigma_att());
        self.sigma_bias.push(r.sigma_bias());
        self.p.push(r.p);
        self.quality.push(r.quality);
    }
}

/// A whole run.
#[derive(Clone, Debug, PartialEq)]
pub struct MekfRun {
    pub estimates: Estimates,
    pub star: Vec<StarResult>,
    /// The filter's counters at the end of the pass (AS outcomes, gyro spikes and saturation).
    pub counters: MekfCounters,
}

/// Why a run could not start or go on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RunError {
    Config(MekfConfigError),
    /// Gyro times must be finite and strictly increasing; star times finite and non-decreasing.
    Time,
    /// An AS sample given after the gyro stream had passed its time (a later chunk than its own).
    LateStar {
        t_s: f64,
        gyro_t_s: f64,
    },
    /// The output period must be finite and > 0.
    OutputPeriod,
    /// Slices of one chunk disagree in length.
    Length,
    /// No initial attitude: no valid AS sample and none given.
    NoAttitude,
    /// [`MekfStream::push`] after [`MekfStream::finish`].
    Finished,
    /// The smoother's temporary file of instants could not be written or read back.
    Spill(std::io::ErrorKind),
}

impl core::fmt::Display for RunError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RunError::Config(e) => write!(f, "invalid MEKF configuration: {e:?}"),
            RunError::Time => write!(f, "time tags must be finite and increasing"),
            RunError::LateStar { t_s, gyro_t_s } => write!(
                f,
                "star sample at t = {t_s} s given after the gyro samples up to t = {gyro_t_s} s: \
                 a chunk must bring the star samples up to its last gyro time"
            ),
            RunError::OutputPeriod => write!(f, "the output period Tp must be finite and > 0"),
            RunError::Length => write!(f, "the arrays of a chunk disagree in length"),
            RunError::NoAttitude => write!(f, "no initial attitude: no valid star sample and no initial quaternion"),
            RunError::Finished => write!(f, "the stream has already finished"),
            RunError::Spill(kind) => write!(
                f,
                "the smoother's temporary file of forward states (in {}) failed: {kind}",
                std::env::temp_dir().display()
            ),
        }
    }
}

impl std::error::Error for RunError {}

/// The forward MEKF or the smoother, fed in chunks: [`MekfStream::push`] each chunk of gyro
/// samples with the AS samples up to its last gyro time (or earlier ones), then
/// [`MekfStream::finish`]. The MEKF emits its rows as it goes; the smoother keeps its instants and
/// gives its rows after `finish` ([`MekfStream::pop_smoothed`]).
#[derive(Debug)]
pub struct MekfStream {
    forward: Forward,
    instants: Option<Instants>,
    finished: bool,
    /// The first span of [`Forward::unvouched`] that may still hold a smoothed row to pop.
    span_cursor: usize,
}

impl MekfStream {
    /// `tp_s` None: a row at every gyro sample. `smooth`: the RTS smoother (rows after `finish`).
    ///
    /// # Errors
    /// An invalid configuration or output period; an initial quaternion that is not a rotation.
    pub fn new(cfg: &MekfConfig, q0: Option<Quat>, tp_s: Option<f64>, smooth: bool) -> Result<Self, RunError> {
        Ok(Self {
            forward: Forward::new(cfg, q0, tp_s)?,
            instants: smooth.then(Instants::default),
            finished: false,
            span_cursor: 0,
        })
    }

    /// One chunk: gyro times and increments (gyro axes, rad), AS samples. The forward rows (MEKF
    /// only; none for the smoother) and the results of the AS samples used go to `out`.
    ///
    /// # Errors
    /// Times not increasing (also across chunks), lengths that disagree, an AS sample later than
    /// its chunk, a push after `finish`.
    pub fn push(
        &mut self,
        t: &[f64],
        dtheta_g_rad: &[Vec3],
        star: &[StarSample],
        out: &mut Output,
    ) -> Result<(), RunError> {
        if self.finished {
            return Err(RunError::Finished);
        }
        self.forward.push(t, dtheta_g_rad, star, self.instants.as_mut(), out)
    }

    /// Ends the stream: the AS samples never reached get [`StarResult::UNUSED`]; the smoother runs
    /// its backward pass.
    ///
    /// # Errors
    /// [`RunError::NoAttitude`] when the filter never had an attitude.
    pub fn finish(&mut self, out: &mut Output) -> Result<(), RunError> {
        if self.finished {
            return Err(RunError::Finished);
        }
        self.finished = true;
        self.forward.finish(out)?;
        if let Some(inst) = self.instants.as_mut() {
            if !inst.smooth()? {
                return Err(RunError::NoAttitude);
            }
        }
        Ok(())
    }

    /// After `finish`: up to `max` smoothed rows, in time order, appended to `rows` (none left: 0).
    ///
    /// # Errors
    /// [`RunError::Spill`] when the temporary file cannot be read back.
    pub fn pop_smoothed(&mut self, max: usize, rows: &mut Vec<Row>) -> Result<usize, RunError> {
        let from = rows.len();
        let added = match self.instants.as_mut() {
            Some(inst) if self.finished => inst.pop_rows(max, rows)?,
            _ => 0,
        };
        // A row the forward filter could not vouch for stays flagged: the backward pass does not
        // cross the re-acquisition that ends such a stretch, so nothing repairs it.
        let spans = self.forward.unvouched();
        for r in &mut rows[from..] {
            while self.span_cursor < spans.len() && spans[self.span_cursor].1 <= r.t {
                self.span_cursor += 1;
            }
            r.quality = !spans[self.span_cursor..].iter().take_while(|s| s.0 < r.t).any(|s| r.t < s.1);
        }
        Ok(added)
    }

    /// The filter's counters so far (AS outcomes, gyro spikes, saturation, bridged gaps).
    #[must_use]
    pub fn counters(&self) -> MekfCounters {
        *self.forward.counters()
    }

    /// The smoother keeps at most `blocks` blocks of [`store::BLOCK`] instants in memory (the
    /// default [`store::MEMORY_BLOCKS`]); older ones go to a temporary file.
    #[must_use]
    pub fn with_memory_blocks(mut self, blocks: usize) -> Self {
        if self.instants.as_ref().is_some_and(Instants::is_empty) {
            self.instants = Some(Instants::with_memory_blocks(blocks));
        }
        self
    }

    /// Instants held by the smoother (memory: [`rts::INSTANT_BYTES`] each, up to the memory budget).
    #[must_use]
    pub fn instants_held(&self) -> usize {
        self.instants.as_ref().map_or(0, Instants::len)
    }

    /// Instants the smoother moved to its temporary file.
    #[must_use]
    pub fn instants_spilled(&self) -> usize {
        self.instants.as_ref().map_or(0, Instants::spilled)
    }
}

fn whole_pass(
    cfg: &MekfConfig,
    t_gyro: &[f64],
    dtheta_g_rad: &[Vec3],
    star: &[StarSample],
    q0: Option<Quat>,
    tp_s: Option<f64>,
    smooth: bool,
) -> Result<MekfRun, RunError> {
    let mut stream = MekfStream::new(cfg, q0, tp_s, smooth)?;
    let mut out = Output::default();
    stream.push(t_gyro, dtheta_g_rad, star, &mut out)?;
    stream.finish(&mut out)?;
    let mut rows = std::mem::take(&mut out.rows);
    while stream.pop_smoothed(usize::MAX, &mut rows)? > 0 {}
    let mut estimates = Estimates::default();
    rows.iter().for_each(|r| estimates.push(r));
    Ok(MekfRun { estimates, star: out.stars, counters: stream.counters() })
}

/// Runs the MEKF over a whole pass; one estimate row per output instant (`tp_s` None: per gyro
/// sample) from initialisation on.
///
/// # Errors
/// See [`MekfStream::push`] and [`MekfStream::finish`].
pub fn run_mekf(
    cfg: &MekfConfig,
    t_gyro: &[f64],
    dtheta_g_rad: &[Vec3],
    star: &[StarSample],
    q0: Option<Quat>,
    tp_s: Option<f64>,
) -> Result<MekfRun, RunError> {
    whole_pass(cfg, t_gyro, dtheta_g_rad, star, q0, tp_s, false)
}

/// Forward MEKF plus backward RTS pass over a whole pass: smoothed rows at the output instants.
///
/// # Errors
/// See [`MekfStream::push`] and [`MekfStream::finish`].
pub fn smooth(
    cfg: &MekfConfig,
    t_gyro: &[f64],
    dtheta_g_rad: &[Vec3],
    star: &[StarSample],
    q0: Option<Quat>,
    tp_s: Option<f64>,
) -> Result<MekfRun, RunError> {
    whole_pass(cfg, t_gyro, dtheta_g_rad, star, q0, tp_s, true)
}

/// Isotropic body noise `σ² I` [rad²].
#[must_use]
pub fn isotropic(sigma_rad: f64) -> Mat3 {
    mat3::scale(&mat3::IDENTITY, sigma_rad * sigma_rad)
}
