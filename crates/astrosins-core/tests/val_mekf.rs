//! Validation of the MEKF: consistency (NEES, NIS) over a Monte Carlo set, and the attitude error
//! against Farrenkopf's analytic bound (bound.rs) on a constant-rate scenario. Truth: analytic
//! constant-rate motion; sensors: the IB model of eq. (1) and an AS with isotropic noise
//! (tests/mekf_support). Sources: Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to
//! Tracking and Navigation* (2001) §5.4 (NEES/NIS chi-square tests); Farrenkopf 1978.
#[path = "mekf_support/mod.rs"]
mod mekf_support;

use astrosins_core::bound::farrenkopf;
use astrosins_core::calibration::GyroCalibration;
use astrosins_core::correct::mekf::{Mekf, MekfConfig};
use astrosins_core::math::mat6;
use astrosins_core::math::{attitude_error, vec3, Quat, RAD_PER_ARCSEC, RAD_PER_DEG};
use mekf_support::{simulate, Motion, Pass, PassSpec, Rng};

const RUNS: u64 = 24;
const TQ: f64 = 1.0 / 32.0;
const STAR_EVERY: usize = 8; // To = 0.25 s
const DURATION_S: f64 = 240.0;
/// The attitude error settles in a few filter time constants (≈ 2Δt/S_v ≈ 3 s); the bound is a
/// steady-state figure: compare after 30 s.
const STEADY_FROM_S: f64 = 30.0;
/// The brief: MEKF attitude RMS within 10 % of the analytic bound.
const BOUND_REL_TOL: f64 = 0.10;
/// Share of instants whose run-averaged NEES/NIS must fall inside the 95 % band: 95 % expected;
/// 88 % leaves room for the sampling spread of ≈1900 correlated instants.
const IN_BAND_MIN: f64 = 0.88;
/// The grand mean of NEES/dof over every run and instant. Attitude NEES and NIS decorrelate within
/// seconds (≈ 24 runs × 70 independent stretches: spread ≈ 1 %): ±5 %. The 6-dof NEES carries the
/// bias errors, correlated over ~100 s (≈ 50 independent samples of chi-square(3): spread ≈ 12 %
/// on the bias half, 6 % on the whole): ±15 %.
const MEAN_REL_TOL: f64 = 0.05;
const MEAN6_REL_TOL: f64 = 0.15;

/// Chi-square quantile by Wilson & Hilferty (1931): k(1 − 2/(9k) + z√(2/(9k)))³; relative error
/// < 1e-3 for k ≥ 50 (here k = 72 and 144), far below the band width.
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}
const Z_975: f64 = 1.959_963_984_540_054;

struct Params {
    gyro_noise_arcsec: f64,
    star_noise_arcsec: f64,
    rrw_arcsec: f64,
    rate_deg_s: [f64; 3],
    bias_arcsec_s: [f64; 3],
}

fn param_sets() -> [Params; 3] {
    [
        // DESIGN §7: 0.02″ per increment → bound ≈ 0.13–0.15″.
        Params {
            gyro_noise_arcsec: 0.02,
            star_noise_arcsec: 0.33,
            rrw_arcsec: 1e-4,
            rate_deg_s: [0.2, -0.25, 0.1],
            bias_arcsec_s: [1.0, -0.8, 0.3],
        },
        // Not the paper's: noisier gyro, better AS, faster rotation, other bias.
        Params {
            gyro_noise_arcsec: 0.05,
            star_noise_arcsec: 0.2,
            rrw_arcsec: 1e-3,
            rate_deg_s: [-0.4, 0.1, 0.3],
            bias_arcsec_s: [-2.0, 0.5, 1.5],
        },
        Params {
            gyro_noise_arcsec: 0.01,
            star_noise_arcsec: 1.0,
            rrw_arcsec: 5e-4,
            rate_deg_s: [0.0, 0.0, 0.5],
            bias_arcsec_s: [0.2, 3.0, -1.0],
        },
    ]
}

fn spec(p: &Params, seed: u64) -> PassSpec {
    let a = RAD_PER_ARCSEC;
    let mut rng = Rng::new(seed ^ 0xABCD);
    let q0 = Quat::from_rotvec(rng.normal3(1.0));
    PassSpec {
        motion: Motion { q0, u1: vec3::scale(p.rate_deg_s, RAD_PER_DEG), u2: [0.0; 3] },
        tq: TQ,
        n: (DURATION_S / TQ) as usize,
        star_every: STAR_EVERY,
        bias0: vec3::scale(p.bias_arcsec_s, a),
        gyro_noise: p.gyro_noise_arcsec * a,
        rrw: p.rrw_arcsec * a,
        star_noise: p.star_noise_arcsec * a,
        calibration: GyroCalibration::IDENTITY,
    }
}

fn cfg(p: &Params) -> MekfConfig {
    let a = RAD_PER_ARCSEC;
    MekfConfig {
        tq_s: TQ,
        arw_rad_rt_s: p.gyro_noise_arcsec * a / TQ.sqrt(),
        rrw_rad_s_rt_s: p.rrw_arcsec * a,
        star_noise_rad: p.star_noise_arcsec * a,
        ..MekfConfig::paper_default()
    }
}

/// Per update instant: (t, NEES 6-dof, NIS, post-update attitude error [rad] 3 axes, attitude 1σ²).
struct Sample {
    t: f64,
    nees: f64,
    nees_att: f64,
    nis: f64,
    err: [f64; 3],
    var: [f64; 3],
}

fn run(pass: &Pass, cfg: &MekfConfig) -> Vec<Sample> {
    let mut f = Mekf::new(cfg).expect("cfg");
    let mut out = Vec::new();
    let mut star = pass.star.iter().peekable();
    if let Some((0, q)) = star.peek() {
        f.update_default(q);
        star.next();
    }
    for (k, g) in pass.dtheta_g.iter().enumerate() {
        f.propagate(*g);
        if let Some((i, q)) = star.peek() {
            if *i == k + 1 {
                let st = f.update_default(q);
                star.next();
                let s = f.state();
                // Error state of the filter: truth = Λ̂ ∘ δΛ(δθ), b = b̂ + δb.
                let dth = attitude_error(&s.q_bi, &pass.q_true[k]);
                let db = vec3::sub(pass.bias_true[k], s.bias_rad_s);
                let x = [dth[0], dth[1], dth[2], db[0], db[1], db[2]];
                let pinv = mat6::spd_inverse(&s.p).expect("P positive definite");
                let nees: f64 = x.iter().zip(mat6::mul_vec(&pinv, &x).iter()).map(|(a, b)| a * b).sum();
                let pa_inv = astrosins_core::math::mat3::inverse(&mat6::block(&s.p, 0, 0)).expect("P11 invertible");
                let nees_att = vec3::dot(dth, astrosins_core::math::mat3::mul_vec(&pa_inv, dth));
                out.push(Sample {
                    t: pass.t[k],
                    nees,
                    nees_att,
                    nis: st.nis,
                    err: dth,
                    var: [s.p[0][0], s.p[1][1], s.p[2][2]],
                });
            }
        }
    }
    out
}

#[test]
fn mekf_is_consistent_and_meets_the_farrenkopf_bound() {
    for (ip, p) in param_sets().iter().enumerate() {
        let c = cfg(p);
        let runs: Vec<Vec<Sample>> = (0..RUNS)
            .map(|s| run(&simulate(&spec(p, 1000 * ip as u64 + s), &mut Rng::new(77 + s + 1000 * ip as u64)), &c))
            .collect();
        let n_t = runs[0].len();
        let (nees_lo, nees_hi) = (
            chi2_quantile(6.0 * RUNS as f64, -Z_975) / RUNS as f64,
            chi2_quantile(6.0 * RUNS as f64, Z_975) / RUNS as f64,
        );
        let (nis_lo, nis_hi) = (
            chi2_quantile(3.0 * RUNS as f64, -Z_975) / RUNS as f64,
            chi2_quantile(3.0 * RUNS as f64, Z_975) / RUNS as f64,
        );
        let (att_lo, att_hi) = (nis_lo, nis_hi);
        let (mut in_nees, mut in_nis, mut sum_nees, mut sum_nis, mut cnt) = (0usize, 0usize, 0.0, 0.0, 0usize);
        let (mut in_att, mut sum_att) = (0usize, 0.0);
        let (mut se2, mut sv, mut ne) = (0.0, 0.0, 0usize);
        for k in 0..n_t {
            let t = runs[0][k].t;
            if t < STEADY_FROM_S {
                continue;
            }
            let anees = runs.iter().map(|r| r[k].nees).sum::<f64>() / RUNS as f64;
            let anis = runs.iter().map(|r| r[k].nis).sum::<f64>() / RUNS as f64;
            let aatt = runs.iter().map(|r| r[k].nees_att).sum::<f64>() / RUNS as f64;
            in_att += usize::from(aatt >= att_lo && aatt <= att_hi);
            sum_att += aatt;
            in_nees += usize::from(anees >= nees_lo && anees <= nees_hi);
            in_nis += usize::from(anis >= nis_lo && anis <= nis_hi);
            sum_nees += anees;
            sum_nis += anis;
            cnt += 1;
            for r in &runs {
                se2 += r[k].err.iter().map(|e| e * e).sum::<f64>();
                sv += r[k].var.iter().sum::<f64>();
                ne += 3;
            }
        }
        let frac_nees = in_nees as f64 / cnt as f64;
        let frac_nis = in_nis as f64 / cnt as f64;
        let mean_nees = sum_nees / cnt as f64 / 6.0;
        let mean_nis = sum_nis / cnt as f64 / 3.0;
        let frac_att = in_att as f64 / cnt as f64;
        let mean_att = sum_att / cnt as f64 / 3.0;
        let rms_err = (se2 / ne as f64).sqrt();
        let rms_sigma = (sv / ne as f64).sqrt();
        let bound =
            farrenkopf(c.star_noise_rad, c.arw_rad_rt_s, c.rrw_rad_s_rt_s, TQ * STAR_EVERY as f64).expect("bound");
        let a = RAD_PER_ARCSEC;
        eprintln!(
            "set {ip}: NEES/6 {mean_nees:.3} ({:.1}% in band), attitude NEES/3 {mean_att:.3} ({:.1}% in band), NIS/3 {mean_nis:.3} ({:.1}% in band), \
             att RMS {:.4}″ per axis, filter σ {:.4}″, Farrenkopf post {:.4}″",
            100.0 * frac_nees,
            100.0 * frac_att,
            100.0 * frac_nis,
            rms_err / a,
            rms_sigma / a,
            bound.attitude_post_rad / a
        );
        assert!(frac_nees >= IN_BAND_MIN, "set {ip}: NEES in band {frac_nees}");
        assert!(frac_nis >= IN_BAND_MIN, "set {ip}: NIS in band {frac_nis}");
        assert!(frac_att >= IN_BAND_MIN, "set {ip}: attitude NEES in band {frac_att}");
        assert!((mean_nees - 1.0).abs() < MEAN6_REL_TOL, "set {ip}: mean NEES/dof {mean_nees}");
        assert!((mean_att - 1.0).abs() < MEAN_REL_TOL, "set {ip}: mean attitude NEES/dof {mean_att}");
        assert!((mean_nis - 1.0).abs() < MEAN_REL_TOL, "set {ip}: mean NIS/dof {mean_nis}");
        let rel = (rms_err - bound.attitude_post_rad).abs() / bound.attitude_post_rad;
        assert!(
            rel < BOUND_REL_TOL,
            "set {ip}: RMS {} vs bound {} (rel {rel})",
            rms_err / a,
            bound.attitude_post_rad / a
        );
        // The filter's own σ agrees with the bound (its covariance is the Riccati solution).
        let rel_sigma = (rms_sigma - bound.attitude_post_rad).abs() / bound.attitude_post_rad;
        assert!(
            rel_sigma < BOUND_REL_TOL / 2.0,
            "set {ip}: filter σ {} vs bound {}",
            rms_sigma / a,
            bound.attitude_post_rad / a
        );
    }
}
