//! Scenario files (TOML): parsing, overrides and validation. Every key carries its unit when it
//! is not dimensionless (`bias_arcsec_s`, `tq_s`, `peak_rate_deg_s`); unknown keys (and so keys
//! without their unit) are rejected, and every error names the key (docs/scenario.md).

use crate::error::ScenarioError;
use crate::gyro::GyroModel;
use crate::jitter::{self, RawJitter};
use crate::motion::{Motion, MotionLaw, MotionSegment, SegmentKind, MAX_ROUTE_RATE_RAD_S};
use crate::star::HeadModel;
use astrosins_core::math::{vec3, Quat, Vec3, RAD_PER_ARCSEC, RAD_PER_DEG};
use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    scenario: RawMeta,
    timing: RawTiming,
    #[serde(default)]
    truth: RawTruth,
    segment: Vec<RawSegment>,
    #[serde(default)]
    jitter: Vec<RawJitter>,
    gyro: RawGyro,
    star: RawStar,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMeta {
    name: String,
    seed: u64,
    #[serde(default)]
    epoch: Option<String>,
    #[serde(default)]
    description: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTiming {
    tq_s: f64,
    to_s: f64,
    #[serde(default)]
    tp_s: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTruth {
    initial_quaternion: Option<[f64; 4]>,
    initial_rotvec_deg: Option<[f64; 3]>,
    blend_s: Option<f64>,
    substeps_per_tq: Option<u32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSegment {
    name: String,
    motion: String,
    t0_s: f64,
    t1_s: f64,
    rate_deg_s: Option<[f64; 3]>,
    modulation_deg_s: Option<[f64; 3]>,
    period_s: Option<f64>,
    phase_deg: Option<f64>,
    turn_axis: Option<[f64; 3]>,
    turn_rate_deg_s: Option<f64>,
    peak_rate_deg_s: Option<f64>,
    axis_start: Option<[f64; 3]>,
    axis_end: Option<[f64; 3]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGyro {
    bias_arcsec_s: [f64; 3],
    scale_error: f64,
    misalignment_arcsec: [f64; 3],
    noise_arcsec_per_increment: Option<f64>,
    arw_arcsec_rt_s: Option<f64>,
    rrw_arcsec_s_rt_s: Option<f64>,
    quantization_arcsec: Option<f64>,
    saturation_deg_s: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStar {
    #[serde(default)]
    outages_s: Vec<[f64; 2]>,
    head: Vec<RawHead>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHead {
    name: Option<String>,
    mount_quaternion: Option<[f64; 4]>,
    mount_rotvec_deg: Option<[f64; 3]>,
    cross_boresight_noise_arcsec: f64,
    about_boresight_noise_arcsec: f64,
    rate_noise_gain_per_deg_s: Option<f64>,
    max_rate_deg_s: Option<f64>,
    #[serde(default)]
    outages_s: Vec<[f64; 2]>,
    #[serde(default)]
    outlier_times_s: Vec<f64>,
    outlier_probability: Option<f64>,
    outlier_arcsec: Option<f64>,
}

/// Default width of the blend windows at the joins, s.
pub const DEFAULT_BLEND_S: f64 = 3.0;
/// Default number of Magnus steps per Tq for the truth.
pub const DEFAULT_SUBSTEPS_PER_TQ: u32 = 2;
/// Largest departure from unit norm accepted for a quaternion given in a scenario.
const UNIT_NORM_TOL: f64 = 1e-6;
/// Relative tolerance for "a multiple of" checks on periods.
const MULTIPLE_TOL: f64 = 1e-9;

/// A validated scenario, SI units.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Scenario name.
    pub name: String,
    /// Free text description.
    pub description: String,
    /// Seed of every random stream.
    pub seed: u64,
    /// UTC epoch of t = 0 (ISO 8601), metadata.
    pub epoch: String,
    /// Gyro period Tq, s.
    pub tq_s: f64,
    /// AS period To, s.
    pub to_s: f64,
    /// Estimate period Tp (for the estimators), s.
    pub tp_s: f64,
    /// Λ(0), body relative to inertial.
    pub initial_quaternion: Quat,
    /// Magnus steps per Tq for the truth (raised for jitter: [`crate::jitter::truth_substeps`]).
    pub substeps_per_tq: u32,
    /// Motion plan.
    pub motion: Motion,
    /// IB model.
    pub gyro: GyroModel,
    /// AS heads.
    pub heads: Vec<HeadModel>,
    /// Outages of the whole AS, s.
    pub star_outages_s: Vec<[f64; 2]>,
    /// The scenario text the run used (the file, or the overridden table re-serialised).
    pub text: String,
}

impl Scenario {
    /// Number of gyro increments N = T/Tq.
    pub fn n_gyro(&self) -> usize {
        (self.motion.duration() / self.tq_s).round() as usize
    }

    /// Number of star samples K + 1 (t = k·To, k = 0..=K).
    pub fn n_star(&self) -> usize {
        (self.motion.duration() / self.to_s).round() as usize + 1
    }

    /// Parses and validates a scenario.
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).map_err(|e| toml_error(text, &e))?;
        build(raw, text.to_string())
    }

    /// Parses, applies `overrides` (dotted key, TOML literal of the value, e.g.
    /// `("gyro.bias_arcsec_s", "[1.0, 2.0, 3.0]")`, `("segment[1].peak_rate_deg_s", "4.0")`) and
    /// an optional seed, then validates. Without overrides or seed it equals [`Self::from_toml_str`].
    pub fn from_toml_str_with(
        text: &str,
        seed: Option<u64>,
        overrides: &[(String, String)],
    ) -> Result<Self, ScenarioError> {
        if seed.is_none() && overrides.is_empty() {
            return Self::from_toml_str(text);
        }
        let mut table: toml::Table = toml::from_str(text).map_err(|e| toml_error(text, &e))?;
        let mut all: Vec<(String, String)> = overrides.to_vec();
        if let Some(s) = seed {
            all.push(("scenario.seed".to_string(), s.to_string()));
        }
        let mut note = String::from("# Scenario re-serialised by astrosins after overrides:\n");
        for (key, literal) in &all {
            let value = parse_literal(key, literal)?;
            set_path(&mut table, key, value)?;
            note.push_str(&format!("#   {key} = {literal}\n"));
        }
        let new_text = format!("{note}{}", toml::to_string(&table).map_err(|e| ScenarioError::new("", e.to_string()))?);
        let raw: RawScenario = toml::from_str(&new_text).map_err(|e| toml_error(&new_text, &e))?;
        build(raw, new_text)
    }
}

/// Parses `literal` as the TOML value of `key`.
fn parse_literal(key: &str, literal: &str) -> Result<toml::Value, ScenarioError> {
    let doc: toml::Table = toml::from_str(&format!("v = {literal}")).map_err(|e| {
        ScenarioError::new(key, format!("override value `{literal}` is not a TOML value: {}", e.message()))
    })?;
    doc.get("v").cloned().ok_or_else(|| ScenarioError::new(key, "override value missing"))
}

/// Splits `a.b[2].c` / `a.b.2.c` into components (names and indices).
enum PathPart {
    Key(String),
    Index(usize),
}

fn split_path(key: &str) -> Result<Vec<PathPart>, ScenarioError> {
    let mut parts = Vec::new();
    for comp in key.split('.') {
        let (name, rest) = match comp.find('[') {
            Some(i) => (&comp[..i], &comp[i..]),
            None => (comp, ""),
        };
        if !name.is_empty() {
            match name.parse::<usize>() {
                Ok(i) => parts.push(PathPart::Index(i)),
                Err(_) => parts.push(PathPart::Key(name.to_string())),
            }
        }
        let mut r = rest;
        while let Some(stripped) = r.strip_prefix('[') {
            let end =
                stripped.find(']').ok_or_else(|| ScenarioError::new(key, "unbalanced `[` in the override key"))?;
            let i = stripped[..end]
                .parse::<usize>()
                .map_err(|_| ScenarioError::new(key, "index in `[...]` must be an integer"))?;
            parts.push(PathPart::Index(i));
            r = &stripped[end + 1..];
        }
    }
    if parts.is_empty() {
        return Err(ScenarioError::new(key, "empty override key"));
    }
    Ok(parts)
}

fn set_path(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), ScenarioError> {
    let parts = split_path(key)?;
    let mut root = toml::Value::Table(std::mem::take(table));
    let r = set_in(&mut root, &parts, value, key);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    r
}

fn set_in(v: &mut toml::Value, parts: &[PathPart], value: toml::Value, key: &str) -> Result<(), ScenarioError> {
    let Some((head, rest)) = parts.split_first() else {
        *v = value;
        return Ok(());
    };
    match (head, v) {
        (PathPart::Key(k), toml::Value::Table(t)) => {
            if rest.is_empty() {
                t.insert(k.clone(), value);
                return Ok(());
            }
            // A missing table (e.g. `[truth]`) is created.
            let child = t.entry(k.clone()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
            set_in(child, rest, value, key)
        }
        (PathPart::Index(j), toml::Value::Array(a)) => {
            let len = a.len();
            let slot = a
                .get_mut(*j)
                .ok_or_else(|| ScenarioError::new(key, format!("index {j} out of range (the scenario has {len})")))?;
            set_in(slot, rest, value, key)
        }
        _ => Err(ScenarioError::new(key, "override key does not match the scenario's structure")),
    }
}

/// Turns a TOML/serde error into a [`ScenarioError`] naming the dotted key: the table from the
/// last header above the error position, the key from the error line or from the message.
fn toml_error(text: &str, e: &toml::de::Error) -> ScenarioError {
    let msg = e.message().to_string();
    let field = quoted_after(&msg, "unknown field `").or_else(|| quoted_after(&msg, "missing field `"));
    let (table, line_key, line_no) = match e.span() {
        Some(span) => locate(text, span.start),
        None => (String::new(), None, None),
    };
    let key = match field.or(line_key) {
        Some(leaf) if table.is_empty() => leaf,
        // An unknown table: the error points at its own header.
        Some(leaf) if table == leaf || table.ends_with(&format!(".{leaf}")) => table,
        Some(leaf) => format!("{table}.{leaf}"),
        None => table,
    };
    let mut message = msg.clone();
    if let Some(f) = quoted_after(&msg, "unknown field `") {
        if let Some(hint) = unit_hint(&f, &msg) {
            message.push_str(&format!(" — keys carry their unit: did you mean `{hint}`?"));
        }
    }
    if let Some(l) = line_no {
        message.push_str(&format!(" (line {l})"));
    }
    ScenarioError::new(key, message)
}

fn quoted_after(msg: &str, prefix: &str) -> Option<String> {
    let i = msg.find(prefix)? + prefix.len();
    let end = msg[i..].find('`')?;
    Some(msg[i..i + end].to_string())
}

/// An expected key that starts with `field_` (the same name with a unit suffix), if any.
fn unit_hint(field: &str, msg: &str) -> Option<String> {
    let i = msg.find("expected")?;
    msg[i..].split('`').skip(1).step_by(2).find(|k| k.starts_with(&format!("{field}_"))).map(str::to_string)
}

/// (dotted table path, key on that line, 1-based line number) at byte `pos` of `text`.
fn locate(text: &str, pos: usize) -> (String, Option<String>, Option<usize>) {
    let pos = pos.min(text.len());
    let before = &text[..pos];
    let line_no = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[pos..].find('\n').map_or(text.len(), |i| pos + i);
    let line = text[line_start..line_end].trim();
    let line_key = line.split_once('=').map(|(k, _)| k.trim().to_string()).filter(|k| !k.starts_with('['));
    // Last table header at or before this line; count array-of-tables occurrences for the index.
    let mut table = String::new();
    let mut counts: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    for l in text[..line_end].lines() {
        let l = l.trim();
        if let Some(name) = l.strip_prefix("[[").and_then(|r| r.split("]]").next()) {
            let name = name.trim().to_string();
            let c = counts.entry(name.clone()).or_insert(0);
            table = format!("{name}[{c}]");
            *c += 1;
        } else if let Some(name) = l.strip_prefix('[').and_then(|r| r.split(']').next()) {
            table = name.trim().to_string();
        }
    }
    (table, line_key, Some(line_no))
}

fn finite(key: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ScenarioError::new(key, format!("must be a finite number, got {v}")))
    }
}

fn non_negative(key: &str, v: f64) -> Result<f64, ScenarioError> {
    if finite(key, v)? < 0.0 {
        return Err(ScenarioError::new(key, format!("must be ≥ 0, got {v}")));
    }
    Ok(v)
}

fn positive(key: &str, v: f64) -> Result<f64, ScenarioError> {
    if finite(key, v)? <= 0.0 {
        return Err(ScenarioError::new(key, format!("must be > 0, got {v}")));
    }
    Ok(v)
}

fn finite3(key: &str, v: [f64; 3]) -> Result<Vec3, ScenarioError> {
    for x in v {
        finite(key, x)?;
    }
    Ok(v)
}

fn unit3(key: &str, v: [f64; 3]) -> Result<Vec3, ScenarioError> {
    let v = finite3(key, v)?;
    let n = vec3::norm(v);
    if n == 0.0 {
        return Err(ScenarioError::new(key, "direction must be a non-zero vector"));
    }
    Ok(vec3::scale(v, 1.0 / n))
}

fn quaternion(key: &str, q: [f64; 4]) -> Result<Quat, ScenarioError> {
    for x in q {
        finite(key, x)?;
    }
    let q = Quat(q);
    if (q.norm() - 1.0).abs() > UNIT_NORM_TOL {
        return Err(ScenarioError::new(key, format!("must be a unit quaternion (scalar first), |q| = {}", q.norm())));
    }
    q.normalized().ok_or_else(|| ScenarioError::new(key, "must be a unit quaternion"))
}

fn windows(key: &str, w: &[[f64; 2]]) -> Result<Vec<[f64; 2]>, ScenarioError> {
    for [a, b] in w {
        finite(key, *a)?;
        finite(key, *b)?;
        if b < a {
            return Err(ScenarioError::new(key, format!("window [{a}, {b}]: end before start")));
        }
    }
    Ok(w.to_vec())
}

/// Is `a` an integer multiple (≥ 1) of `b`?
fn is_multiple(a: f64, b: f64) -> bool {
    let r = a / b;
    r >= 1.0 - MULTIPLE_TOL && (r - r.round()).abs() <= MULTIPLE_TOL * r.max(1.0)
}

fn deg3(key: &str, v: [f64; 3]) -> Result<Vec3, ScenarioError> {
    Ok(vec3::scale(finite3(key, v)?, RAD_PER_DEG))
}

/// The motion law of one segment; keys the motion does not use are rejected.
fn segment_law(i: usize, s: &RawSegment) -> Result<MotionLaw, ScenarioError> {
    let k = |name: &str| format!("segment[{i}].{name}");
    let present: [(&str, bool); 9] = [
        ("rate_deg_s", s.rate_deg_s.is_some()),
        ("modulation_deg_s", s.modulation_deg_s.is_some()),
        ("period_s", s.period_s.is_some()),
        ("phase_deg", s.phase_deg.is_some()),
        ("turn_axis", s.turn_axis.is_some()),
        ("turn_rate_deg_s", s.turn_rate_deg_s.is_some()),
        ("peak_rate_deg_s", s.peak_rate_deg_s.is_some()),
        ("axis_start", s.axis_start.is_some()),
        ("axis_end", s.axis_end.is_some()),
    ];
    let (allowed, required): (&[&str], &[&str]) = match s.motion.as_str() {
        "strip" => (&["rate_deg_s"], &["rate_deg_s"]),
        "modulated_scan" => (&["rate_deg_s", "modulation_deg_s", "period_s", "phase_deg"], &["rate_deg_s", "modulation_deg_s", "period_s"]),
        "turning_scan" => (&["rate_deg_s", "turn_axis", "turn_rate_deg_s"], &["rate_deg_s", "turn_axis", "turn_rate_deg_s"]),
        "slew" => (&["peak_rate_deg_s", "axis_start", "axis_end"], &["peak_rate_deg_s", "axis_start", "axis_end"]),
        other => {
            return Err(ScenarioError::new(
                k("motion"),
                format!("unknown motion `{other}`: expected `strip`, `modulated_scan`, `turning_scan` (routes) or `slew` (maneuver)"),
            ))
        }
    };
    for (name, is) in present {
        if is && !allowed.contains(&name) {
            return Err(ScenarioError::new(
                k(name),
                format!("not used by motion = \"{}\" (it uses {})", s.motion, allowed.join(", ")),
            ));
        }
    }
    for name in required {
        if !present.iter().any(|(n, is)| n == name && *is) {
            return Err(ScenarioError::new(k(name), format!("required by motion = \"{}\"", s.motion)));
        }
    }
    let z = [0.0; 3];
    Ok(match s.motion.as_str() {
        "strip" => MotionLaw::Strip { rate: deg3(&k("rate_deg_s"), s.rate_deg_s.unwrap_or(z))? },
        "modulated_scan" => MotionLaw::ModulatedScan {
            rate: deg3(&k("rate_deg_s"), s.rate_deg_s.unwrap_or(z))?,
            amplitude: deg3(&k("modulation_deg_s"), s.modulation_deg_s.unwrap_or(z))?,
            angular_frequency: 2.0 * core::f64::consts::PI / positive(&k("period_s"), s.period_s.unwrap_or(0.0))?,
            phase: finite(&k("phase_deg"), s.phase_deg.unwrap_or(0.0))? * RAD_PER_DEG,
        },
        "turning_scan" => MotionLaw::TurningScan {
            rate: deg3(&k("rate_deg_s"), s.rate_deg_s.unwrap_or(z))?,
            axis: unit3(&k("turn_axis"), s.turn_axis.unwrap_or(z))?,
            turn_rate: finite(&k("turn_rate_deg_s"), s.turn_rate_deg_s.unwrap_or(0.0))? * RAD_PER_DEG,
        },
        _ => {
            let a = unit3(&k("axis_start"), s.axis_start.unwrap_or(z))?;
            let b = unit3(&k("axis_end"), s.axis_end.unwrap_or(z))?;
            if vec3::dot(a, b) < -1.0 + 1e-6 {
                return Err(ScenarioError::new(
                    k("axis_end"),
                    "must not be opposite to axis_start (the turn would be undefined)",
                ));
            }
            MotionLaw::Slew {
                peak: positive(&k("peak_rate_deg_s"), s.peak_rate_deg_s.unwrap_or(0.0))? * RAD_PER_DEG,
                axis_start: a,
                axis_end: b,
            }
        }
    })
}

fn build(raw: RawScenario, text: String) -> Result<Scenario, ScenarioError> {
    // Timing: Tq > 0; To a multiple of 4·Tq (four sub-interval increments per To, DESIGN.md §1);
    // Tq < Tp ≤ To, Tp a multiple of Tq.
    let tq = positive("timing.tq_s", raw.timing.tq_s)?;
    let to = positive("timing.to_s", raw.timing.to_s)?;
    if !is_multiple(to, 4.0 * tq) {
        return Err(ScenarioError::new(
            "timing.to_s",
            format!("To = {to} s must be a multiple of 4·Tq = {} s", 4.0 * tq),
        ));
    }
    let tp = positive("timing.tp_s", raw.timing.tp_s.unwrap_or(to))?;
    if !is_multiple(tp, tq) || tp <= tq * (1.0 + MULTIPLE_TOL) || tp > to * (1.0 + MULTIPLE_TOL) {
        return Err(ScenarioError::new(
            "timing.tp_s",
            format!("Tp = {tp} s must be a multiple of Tq = {tq} s with Tq < Tp ≤ To = {to} s"),
        ));
    }
    // Truth.
    let q0 = match (raw.truth.initial_quaternion, raw.truth.initial_rotvec_deg) {
        (Some(_), Some(_)) => {
            return Err(ScenarioError::new(
                "truth.initial_quaternion",
                "give either initial_quaternion or initial_rotvec_deg, not both",
            ))
        }
        (Some(q), None) => quaternion("truth.initial_quaternion", q)?,
        (None, Some(r)) => Quat::from_rotvec(deg3("truth.initial_rotvec_deg", r)?),
        (None, None) => Quat::IDENTITY,
    };
    let blend = positive("truth.blend_s", raw.truth.blend_s.unwrap_or(DEFAULT_BLEND_S))?;
    let substeps = raw.truth.substeps_per_tq.unwrap_or(DEFAULT_SUBSTEPS_PER_TQ);
    if substeps == 0 {
        return Err(ScenarioError::new("truth.substeps_per_tq", "must be ≥ 1"));
    }
    // Segments.
    let mut segs = Vec::with_capacity(raw.segment.len());
    for (i, s) in raw.segment.iter().enumerate() {
        let t0 = finite(&format!("segment[{i}].t0_s"), s.t0_s)?;
        let t1 = finite(&format!("segment[{i}].t1_s"), s.t1_s)?;
        segs.push(MotionSegment { name: s.name.clone(), t0, t1, law: segment_law(i, s)? });
    }
    let motion = Motion::new(segs, blend)?;
    let duration = motion.duration();
    if !is_multiple(duration, to) {
        let last = motion.segments().len() - 1;
        return Err(ScenarioError::new(
            format!("segment[{last}].t1_s"),
            format!("the run's end {duration} s must be a multiple of To = {to} s"),
        ));
    }
    // Routes must keep |ω| ≤ 0.5 °/s (the transitions belong to the maneuvers).
    for (i, s) in motion.segments().iter().enumerate() {
        if s.kind() == SegmentKind::Route {
            // Sampled every Tq: the route laws are smooth on the scale of seconds.
            let m = motion.max_rate(s.t0, s.t1, tq);
            if m > MAX_ROUTE_RATE_RAD_S * (1.0 + 1e-12) {
                return Err(ScenarioError::new(
                    format!("segment[{i}].rate_deg_s"),
                    format!(
                        "route {} reaches |ω| = {:.4} °/s > 0.5 °/s: lower its rate or make it a maneuver (motion = \"slew\")",
                        s.name,
                        m / RAD_PER_DEG
                    ),
                ));
            }
        }
    }
    // Jitter tones (added after the route check: the 0.5 °/s limit is on the plan).
    let motion = motion.with_jitter(jitter::tones(&raw.jitter, tq)?);
    let substeps = jitter::truth_substeps(substeps, tq, motion.max_jitter_hz());
    // Gyro.
    let g = &raw.gyro;
    let noise_rad =
        match (g.noise_arcsec_per_increment, g.arw_arcsec_rt_s) {
            (Some(_), Some(_)) => {
                return Err(ScenarioError::new(
                    "gyro.arw_arcsec_rt_s",
                    "give exactly one of noise_arcsec_per_increment and arw_arcsec_rt_s",
                ))
            }
            (None, None) => return Err(ScenarioError::new(
                "gyro.noise_arcsec_per_increment",
                "missing: give exactly one of noise_arcsec_per_increment and arw_arcsec_rt_s (0 for a noise-free gyro)",
            )),
            (Some(n), None) => non_negative("gyro.noise_arcsec_per_increment", n)? * RAD_PER_ARCSEC,
            // Angle random walk: σ per increment = ARW·√Tq.
            (None, Some(a)) => non_negative("gyro.arw_arcsec_rt_s", a)? * tq.sqrt() * RAD_PER_ARCSEC,
        };
    let scale_error = finite("gyro.scale_error", g.scale_error)?;
    if scale_error.abs() >= 0.5 {
        return Err(ScenarioError::new("gyro.scale_error", format!("|m| must be small (< 0.5), got {scale_error}")));
    }
    let quant = match g.quantization_arcsec {
        Some(q) if positive("gyro.quantization_arcsec", q)? > 0.0 => Some(q * RAD_PER_ARCSEC),
        _ => None,
    };
    let sat = match g.saturation_deg_s {
        Some(s) => Some(positive("gyro.saturation_deg_s", s)? * RAD_PER_DEG),
        None => None,
    };
    let gyro = GyroModel {
        bias_rad_s: vec3::scale(finite3("gyro.bias_arcsec_s", g.bias_arcsec_s)?, RAD_PER_ARCSEC),
        scale_error,
        misalignment_rad: vec3::scale(finite3("gyro.misalignment_arcsec", g.misalignment_arcsec)?, RAD_PER_ARCSEC),
        noise_rad,
        rrw_rad_s_rt_s: non_negative("gyro.rrw_arcsec_s_rt_s", g.rrw_arcsec_s_rt_s.unwrap_or(0.0))? * RAD_PER_ARCSEC,
        quantization_rad: quant,
        saturation_rad_s: sat,
    };
    // Star trackers.
    if raw.star.head.is_empty() {
        return Err(ScenarioError::new("star.head", "at least one [[star.head]] is required"));
    }
    let star_outages = windows("star.outages_s", &raw.star.outages_s)?;
    let mut heads = Vec::with_capacity(raw.star.head.len());
    for (i, h) in raw.star.head.iter().enumerate() {
        let k = |name: &str| format!("star.head[{i}].{name}");
        let mount = match (h.mount_quaternion, h.mount_rotvec_deg) {
            (Some(_), Some(_)) => {
                return Err(ScenarioError::new(
                    k("mount_quaternion"),
                    "give either mount_quaternion or mount_rotvec_deg, not both",
                ))
            }
            (Some(q), None) => quaternion(&k("mount_quaternion"), q)?,
            (None, Some(r)) => Quat::from_rotvec(deg3(&k("mount_rotvec_deg"), r)?),
            (None, None) => Quat::IDENTITY,
        };
        let p = non_negative(&k("outlier_probability"), h.outlier_probability.unwrap_or(0.0))?;
        if p > 1.0 {
            return Err(ScenarioError::new(k("outlier_probability"), format!("must be in [0, 1], got {p}")));
        }
        let outlier_times: Result<Vec<f64>, _> =
            h.outlier_times_s.iter().map(|&t| finite(&k("outlier_times_s"), t)).collect();
        heads.push(HeadModel {
            name: h.name.clone().unwrap_or_else(|| format!("head{i}")),
            mount,
            sigma_cross_rad: positive(&k("cross_boresight_noise_arcsec"), h.cross_boresight_noise_arcsec)?
                * RAD_PER_ARCSEC,
            sigma_about_rad: positive(&k("about_boresight_noise_arcsec"), h.about_boresight_noise_arcsec)?
                * RAD_PER_ARCSEC,
            rate_noise_gain_per_deg_s: non_negative(
                &k("rate_noise_gain_per_deg_s"),
                h.rate_noise_gain_per_deg_s.unwrap_or(0.0),
            )?,
            max_rate_rad_s: match h.max_rate_deg_s {
                Some(m) => Some(positive(&k("max_rate_deg_s"), m)? * RAD_PER_DEG),
                None => None,
            },
            outages_s: windows(&k("outages_s"), &h.outages_s)?,
            outlier_times_s: outlier_times?,
            outlier_probability: p,
            outlier_rad: non_negative(&k("outlier_arcsec"), h.outlier_arcsec.unwrap_or(0.0))? * RAD_PER_ARCSEC,
        });
    }
    Ok(Scenario {
        name: raw.scenario.name,
        description: raw.scenario.description.unwrap_or_default(),
        seed: raw.scenario.seed,
        epoch: raw.scenario.epoch.unwrap_or_else(|| "2000-01-01T12:00:00Z".to_string()),
        tq_s: tq,
        to_s: to,
        tp_s: tp,
        initial_quaternion: q0,
        substeps_per_tq: substeps,
        motion,
        gyro,
        heads,
        star_outages_s: star_outages,
        text,
    })
}
