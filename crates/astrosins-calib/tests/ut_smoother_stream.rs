//! The streaming MEKF and the instant-based smoother (src/smoother/) against the whole-pass,
//! per-gyro-sample implementation they replaced (tests/reference/per_step_rts.rs): the forward pass
//! bit for bit, the smoother to rounding, on passes with off-clock, invalid, gated and several-head
//! star samples, restarts and rate gating; chunked pushes identical to one push; rows on the Tp grid
//! of the data's own clock.
#[path = "../../astrosins-core/tests/mekf_support/mod.rs"]
mod mekf_support;
#[path = "reference/per_step_rts.rs"]
mod reference;

use astrosins_calib::smoother::{self, isotropic, MekfRun, MekfStream, Output, Row, StarSample};
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::correct::mekf::MekfConfig;
use astrosins_core::math::{attitude_error, vec3, Quat, RAD_PER_ARCSEC, RAD_PER_DEG};
use mekf_support::{simulate, Motion, PassSpec, Rng};

const TQ: f64 = 1.0 / 64.0;
/// The smoother may differ from the per-step pass by rounding and by the third order of the error
/// parametrisation only: the transition is composed over the steps between instants (one gain
/// instead of a chain), the covariances are stored as their upper triangles, and the per-step pass
/// re-linearises the correction at every step (2 vect(δΛ) and the rotation vector differ by
/// |δθ|³/24: 4e-14 rad at the 1e-4 rad corrections of the start-up). Measured: ≤ 1.1e-9″.
const SMOOTH_ATT_TOL_ARCSEC: f64 = 1e-8;
/// Bias: measured ≤ 8e-14 ″/s; 1e-9 of the 1″/s bias.
const SMOOTH_BIAS_TOL_RAD_S: f64 = 1e-9 * RAD_PER_ARCSEC;
/// Covariance entries relative to √(P_ii P_jj). The gain inverts P⁻, whose condition is worst right
/// after the initialisation (attitude from one AS sample, bias still at its prior) and a restart:
/// rounding grows to 1.3e-7 there (2e-8 after a restart, 4e-13 in steady state, measured).
const SMOOTH_COV_REL_TOL: f64 = 1e-6;

/// A pass and its star stream; `variant` adds what the plain pass lacks.
struct Case {
    t: Vec<f64>,
    d: Vec<[f64; 3]>,
    stars: Vec<StarSample>,
    cfg: MekfConfig,
}

fn case(variant: usize, seed: u64, t_offset: f64) -> Case {
    let a = RAD_PER_ARCSEC;
    let d = RAD_PER_DEG;
    let motion = match variant % 3 {
        0 => Motion { q0: Quat::from_rotvec([0.3, 0.1, -0.2]), u1: [0.2 * d, -0.25 * d, 0.1 * d], u2: [0.0; 3] },
        1 => Motion { q0: Quat::IDENTITY, u1: [0.5 * d, 0.0, 0.0], u2: [0.0, 1.0 * d, 2.8 * d] },
        _ => Motion { q0: Quat::from_rotvec([-1.0, 0.4, 2.0]), u1: [0.0, 0.3 * d, 0.2 * d], u2: [0.1 * d, 0.0, 0.0] },
    };
    let spec = PassSpec {
        motion,
        tq: TQ,
        n: 90 * 64,
        star_every: 16,
        bias0: [1.0 * a, -0.8 * a, 0.3 * a],
        gyro_noise: 0.01 * a,
        rrw: 1e-4 * a,
        star_noise: 0.33 * a,
        calibration: GyroCalibration::IDENTITY,
    };
    let mut rng = Rng::new(1000 + seed + 17 * variant as u64);
    let pass = simulate(&spec, &mut rng);
    let r = isotropic(0.33 * a);
    let mut stars: Vec<StarSample> = Vec::new();
    for (n, (i, q)) in pass.star.iter().enumerate() {
        let mut t = *i as f64 * TQ;
        let mut q = *q;
        match variant {
            // Off the gyro clock (0.3 Tq late: carried by the filter) and every 7th invalid.
            1 => {
                t += 0.3 * TQ;
                q = q.mul(&Quat::from_rotvec(vec3::scale(motion.omega(t), 0.3 * TQ)));
            }
            // A burst of gross errors: gated, then a restart after `max_consecutive_rejections`.
            2 if (200..212).contains(&n) => q = q.mul(&Quat::from_rotvec([0.0, 200.0 * a, 0.0])),
            _ => {}
        }
        stars.push(StarSample { t, q, r_body: r, valid: !(variant == 1 && n % 7 == 3) });
        if variant == 3 {
            // A second head at the same instant with anisotropic noise.
            let r2 = [[0.2 * a * a, 0.0, 0.0], [0.0, 0.2 * a * a, 0.0], [0.0, 0.0, 4.0 * a * a]];
            stars.push(StarSample { t, q: q.mul(&Quat::from_rotvec(rng.normal3(0.2 * a))), r_body: r2, valid: true });
        }
    }
    let mut cfg = MekfConfig {
        tq_s: TQ,
        arw_rad_rt_s: 0.01 * a / TQ.sqrt(),
        rrw_rad_s_rt_s: 1e-4 * a,
        star_noise_rad: 0.33 * a,
        max_consecutive_rejections: 5,
        ..MekfConfig::paper_default()
    };
    if variant == 4 {
        // Rate gate below the coning motion's rate: long stretches without updates, re-acquisition.
        cfg.max_update_rate_rad_s = 2.5 * d;
    }
    let t: Vec<f64> = pass.t.iter().map(|x| x + t_offset).collect();
    stars.iter_mut().for_each(|s| s.t += t_offset);
    Case { t, d: pass.dtheta_g, stars, cfg }
}

fn as_reference(stars: &[StarSample]) -> Vec<reference::StarSample> {
    stars.iter().map(|s| reference::StarSample { t: s.t, q: s.q, r_body: s.r_body, valid: s.valid }).collect()
}

fn same_f64(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

#[test]
fn forward_rows_at_every_sample_are_the_per_step_pass_bit_for_bit() {
    for variant in 0..5 {
        let c = case(variant, 1, 0.0);
        let new = smoother::run_mekf(&c.cfg, &c.t, &c.d, &c.stars, None, None).expect("run");
        let old = reference::run_mekf(&c.cfg, &c.t, &c.d, &as_reference(&c.stars), None).expect("reference");
        assert_eq!(new.estimates.t, old.estimates.t, "variant {variant}");
        assert_eq!(new.estimates.q, old.estimates.q, "variant {variant}");
        assert_eq!(new.estimates.omega, old.estimates.omega, "variant {variant}");
        assert_eq!(new.estimates.bias, old.estimates.bias, "variant {variant}");
        assert_eq!(new.estimates.p, old.estimates.p, "variant {variant}");
        assert_eq!(new.star.len(), old.star.len());
        for (a, b) in new.star.iter().zip(&old.star) {
            assert!(same_f64(a.nis, b.nis) && a.outcome == b.outcome, "variant {variant}: {a:?} vs {b:?}");
        }
    }
}

fn max_rel(a: &[[f64; 6]; 6], b: &[[f64; 6]; 6]) -> f64 {
    let scale = (0..6).map(|i| b[i][i].abs()).fold(0.0, f64::max);
    let mut worst: f64 = 0.0;
    for i in 0..6 {
        for j in 0..6 {
            let s = (b[i][i] * b[j][j]).abs().sqrt().max(1e-300 * scale);
            worst = worst.max((a[i][j] - b[i][j]).abs() / s);
        }
    }
    worst
}

fn assert_smoothed_close(new: &MekfRun, old: &reference::MekfRun, what: &str) {
    // Rows of the new run are a subset of the reference's (every gyro sample).
    let mut k = 0;
    for (i, t) in new.estimates.t.iter().enumerate() {
        while old.estimates.t[k] != *t {
            k += 1;
        }
        let e = vec3::norm(attitude_error(&old.estimates.q[k], &new.estimates.q[i])) / RAD_PER_ARCSEC;
        assert!(e < SMOOTH_ATT_TOL_ARCSEC, "{what}: t = {t}: attitude differs by {e}″");
        let db = vec3::norm(vec3::sub(new.estimates.bias[i], old.estimates.bias[k]));
        assert!(db < SMOOTH_BIAS_TOL_RAD_S, "{what}: t = {t}: bias differs by {db}");
        let dw = vec3::norm(vec3::sub(new.estimates.omega[i], old.estimates.omega[k]));
        assert!(dw < SMOOTH_BIAS_TOL_RAD_S, "{what}: t = {t}: rate differs by {dw}");
        let dp = max_rel(&new.estimates.p[i], &old.estimates.p[k]);
        assert!(dp < SMOOTH_COV_REL_TOL, "{what}: t = {t}: covariance differs by {dp} (relative)");
    }
}

#[test]
fn smoother_at_every_sample_and_at_tp_matches_the_per_step_pass() {
    for variant in 0..5 {
        for seed in [1, 2] {
            let c = case(variant, seed, 0.0);
            let old = reference::smooth(&c.cfg, &c.t, &c.d, &as_reference(&c.stars), None).expect("reference");
            for tp in [None, Some(16.0 * TQ), Some(8.0 * TQ), Some(24.0 * TQ)] {
                let new = smoother::smooth(&c.cfg, &c.t, &c.d, &c.stars, None, tp).expect("smooth");
                assert!(!new.estimates.t.is_empty());
                assert_smoothed_close(&new, &old, &format!("variant {variant}, seed {seed}, Tp {tp:?}"));
            }
        }
    }
}

fn run_chunked(c: &Case, tp: Option<f64>, smooth: bool, cuts: &[usize]) -> (Vec<Row>, Vec<smoother::StarResult>) {
    let mut stream = MekfStream::new(&c.cfg, None, tp, smooth).expect("stream");
    let mut out = Output::default();
    let mut from = 0;
    let mut s_from = 0;
    for &to in cuts.iter().chain(std::iter::once(&c.t.len())) {
        // The stars up to this chunk's last gyro time (and none later).
        let t_last = c.t[to - 1];
        let s_to = c.stars.iter().position(|s| s.t > t_last + 1e-6).unwrap_or(c.stars.len());
        stream.push(&c.t[from..to], &c.d[from..to], &c.stars[s_from..s_to], &mut out).expect("push");
        (from, s_from) = (to, s_to);
    }
    stream.finish(&mut out).expect("finish");
    while stream.pop_smoothed(37, &mut out.rows).expect("rows") > 0 {}
    (out.rows, out.stars)
}

#[test]
fn chunked_pushes_equal_one_push() {
    for variant in [0, 1, 3] {
        let c = case(variant, 3, 0.0);
        // Cuts: one sample, mid-interval between two star samples, just before and just after a
        // star sample's gyro time (16·k), and large chunks.
        let cuts = [1, 2, 7, 15, 16, 17, 31, 33, 40, 41, 1000, 1001, 1003, 3000, 5000];
        for smooth in [false, true] {
            for tp in [None, Some(16.0 * TQ), Some(0.125)] {
                let (whole_rows, whole_stars) = run_chunked(&c, tp, smooth, &[]);
                let (rows, stars) = run_chunked(&c, tp, smooth, &cuts);
                assert_eq!(rows, whole_rows, "variant {variant}, smooth {smooth}, Tp {tp:?}");
                assert_eq!(stars.len(), whole_stars.len());
                for (a, b) in stars.iter().zip(&whole_stars) {
                    assert!(same_f64(a.nis, b.nis) && a.outcome == b.outcome);
                }
            }
        }
    }
}

#[test]
fn rows_fall_on_the_tp_grid_of_the_data_clock() {
    // A real clock (mission time 1000.1 s, not a multiple of Tp): rows at t_0 − Tq + k·Tp, the
    // same estimates as the pass starting at 0 (the arithmetic sees only differences of times, to
    // the rounding of 1000.1 + k·Tq).
    let tp = 0.25;
    let c0 = case(0, 4, 0.0);
    let c1 = case(0, 4, 1000.1);
    for smooth in [false, true] {
        let f = if smooth { smoother::smooth } else { smoother::run_mekf };
        let r0 = f(&c0.cfg, &c0.t, &c0.d, &c0.stars, None, Some(tp)).expect("t from 0");
        let r1 = f(&c1.cfg, &c1.t, &c1.d, &c1.stars, None, Some(tp)).expect("t from 1000.1");
        assert_eq!(r0.estimates.t.len(), r1.estimates.t.len(), "smooth {smooth}");
        assert!(r1.estimates.t.len() > 300);
        let start = c1.t[0] - TQ;
        for (i, t) in r1.estimates.t.iter().enumerate() {
            let k = ((t - start) / tp).round();
            assert!((t - start - k * tp).abs() < 1e-9, "row at {t} is off the grid");
            assert!((t - 1000.1 - r0.estimates.t[i]).abs() < 1e-9);
            let e = vec3::norm(attitude_error(&r0.estimates.q[i], &r1.estimates.q[i])) / RAD_PER_ARCSEC;
            assert!(e < 1e-3, "smooth {smooth}: {e}″ between the two clocks at row {i}");
        }
    }
}

#[test]
fn a_star_sample_given_after_its_gyro_time_is_refused() {
    let c = case(0, 5, 0.0);
    let mut stream = MekfStream::new(&c.cfg, None, None, false).expect("stream");
    let mut out = Output::default();
    stream.push(&c.t[..100], &c.d[..100], &c.stars[..2], &mut out).expect("push");
    // The star at gyro sample 96 belongs to the first chunk.
    let late = c.stars.iter().position(|s| s.t > c.t[95] - 1e-9).expect("a star in the first chunk");
    let err = stream.push(&c.t[100..200], &c.d[100..200], &c.stars[late..late + 1], &mut out);
    assert!(matches!(err, Err(smoother::RunError::LateStar { .. })), "{err:?}");
}

#[test]
fn rows_stay_on_the_grid_when_tq_is_known_to_a_few_digits() {
    // Time tags near t = 1e9 s are resolved to 1.2e-7 s, so a Tq taken from their spacing is off by
    // ~1e-5 relative at 50 Hz; a row rule on times (t − t_start within 1 µs of k·Tp) would lose the
    // grid after a few rows. Rows fall on every (Tp/Tq)-th sample instead.
    let c = case(0, 6, 0.0);
    let cfg = MekfConfig { tq_s: TQ * (1.0 + 1e-5), ..c.cfg };
    let tp = 16.0 * cfg.tq_s;
    for f in [smoother::run_mekf, smoother::smooth] {
        let r = f(&cfg, &c.t, &c.d, &c.stars, None, Some(tp)).expect("run");
        let expected: Vec<f64> = c.t.iter().copied().skip(15).step_by(16).collect();
        assert_eq!(r.estimates.t, expected);
    }
}

#[test]
fn instants_kept_in_the_temporary_file_give_the_same_rows() {
    // One block (4096 instants) in memory: a row at every one of the 5760 gyro samples sends the
    // first block to the file, read back by the backward pass and by the rows.
    for variant in [0, 2] {
        let c = case(variant, 7, 0.0);
        let mut rows = Vec::new();
        for blocks in [smoother::store::MEMORY_BLOCKS, 1] {
            let mut stream = MekfStream::new(&c.cfg, None, None, true).expect("stream").with_memory_blocks(blocks);
            let mut out = Output::default();
            stream.push(&c.t, &c.d, &c.stars, &mut out).expect("push");
            stream.finish(&mut out).expect("finish");
            assert_eq!(stream.instants_spilled() > 0, blocks == 1, "blocks {blocks}");
            while stream.pop_smoothed(1000, &mut out.rows).expect("rows") > 0 {}
            rows.push(out.rows);
        }
        assert_eq!(rows[0].len(), c.t.len());
        assert_eq!(rows[0], rows[1], "variant {variant}");
    }
}
