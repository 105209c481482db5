//! Body-rate jitter (`[[jitter]]`): the truth with jitter against an independent fine RK4
//! integration, the increments against an independent quadrature of the closed-form tone
//! integrals, the embedded `agile-jitter` scenario, validation errors naming the key.
#![allow(clippy::unwrap_used)]

use astrosins_core::math::{vec3, Quat, Vec3, ARCSEC_PER_RAD, RAD_PER_ARCSEC};
use astrosins_sim::{simulate, Scenario, AGILE_JITTER_SCENARIO, AGILE_SCENARIO, PAPER_SCENARIO};

fn err_arcsec(a: &Quat, b: &Quat) -> f64 {
    vec3::norm(a.conj_mul(b).to_rotvec()) * ARCSEC_PER_RAD
}

/// RK4 of Λ̇ = ½ Λ ∘ ω(t) with a fixed step h from (t0, q0) to t1: independent of the simulator's
/// Magnus scheme and of its breakpoint splitting.
fn rk4(w: &dyn Fn(f64) -> Vec3, q0: Quat, t0: f64, t1: f64, n: usize) -> Quat {
    let h = (t1 - t0) / n as f64;
    let add = |a: Quat, k: f64, b: Quat| {
        Quat([a.0[0] + k * b.0[0], a.0[1] + k * b.0[1], a.0[2] + k * b.0[2], a.0[3] + k * b.0[3]])
    };
    let mut q = q0;
    for i in 0..n {
        let t = t0 + i as f64 * h;
        let k1 = q.derivative(w(t));
        let k2 = add(q, 0.5 * h, k1).derivative(w(t + 0.5 * h));
        let k3 = add(q, 0.5 * h, k2).derivative(w(t + 0.5 * h));
        let k4 = add(q, h, k3).derivative(w(t + h));
        q = add(q, h / 6.0, add(add(add(k1, 2.0, k2), 2.0, k3), 1.0, k4)).normalized().unwrap();
    }
    q
}

/// The truth with jitter against the independent integration (RK4, 256 steps per Tq, composed
/// with the core's rebasing propagator) from the truth at 40 s to 80 s: within the 1e-8″
/// docs/scenario.md claims for the truth. The RK4 reference is converged: halving its step changes
/// no step's rotation by more than a hundredth of that.
const TRUTH_TOL_ARCSEC: f64 = 1e-8;

#[test]
fn truth_with_jitter_matches_an_independent_integration() {
    use astrosins_core::integrate::strapdown::Propagator;
    let s = Scenario::from_toml_str(AGILE_JITTER_SCENARIO).unwrap();
    assert_eq!(s.motion.jitter().len(), 4);
    let sim = simulate(&s);
    let w = |t: f64| s.motion.omega(t);
    // Strip → slew → turning scan: [40, 80] s crosses two joins and the whole slew R1.
    let (k0, k1) = ((40.0 / s.tq_s) as usize, (80.0 / s.tq_s) as usize);
    let mut prop = Propagator::new(sim.truth.q[k0]);
    let (mut worst, mut local, mut conv): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for k in k0..k1 {
        let (a, b) = (k as f64 * s.tq_s, (k + 1) as f64 * s.tq_s);
        let r = rk4(&w, Quat::IDENTITY, a, b, 256);
        if k % 16 == 0 {
            conv = conv.max(err_arcsec(&rk4(&w, Quat::IDENTITY, a, b, 128), &r));
        }
        local = local.max(err_arcsec(&sim.truth.q[k].conj_mul(&sim.truth.q[k + 1]), &r));
        prop.apply(&r);
        worst = worst.max(err_arcsec(&sim.truth.q[k + 1], &prop.attitude()));
    }
    println!(
        "agile-jitter truth vs RK4 (Tq/256) over [40, 80] s: {worst:.3e}″ (largest step difference {local:.3e}″, \
         RK4 Tq/128 vs Tq/256 {conv:.3e}″)"
    );
    assert!(conv < 0.01 * TRUTH_TOL_ARCSEC, "RK4 reference not converged: {conv}″");
    assert!(worst < TRUTH_TOL_ARCSEC, "{worst}″");
}

#[test]
fn jitter_adds_its_closed_form_integral_to_the_increments() {
    // Noise-free, perfect IB: the difference of the increments with and without jitter is the
    // closed-form ∫ a sin(2πft + φ) dt e of each tone.
    let clean = |text: &str| {
        let o: Vec<(String, String)> = [
            ("gyro.arw_arcsec_rt_s", "0.0"),
            ("gyro.rrw_arcsec_s_rt_s", "0.0"),
            ("gyro.scale_error", "0.0"),
            ("gyro.misalignment_arcsec", "[0.0, 0.0, 0.0]"),
        ]
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        let mut t = text.to_string();
        t = t.replace("quantization_arcsec = 0.005", "").replace("saturation_deg_s = 10.0", "");
        Scenario::from_toml_str_with(&t, None, &o).unwrap()
    };
    let (sj, s0) = (clean(AGILE_JITTER_SCENARIO), clean(AGILE_SCENARIO));
    let (gj, g0) = (simulate(&sj).gyro, simulate(&s0).gyro);
    let mut worst: f64 = 0.0;
    for k in (0..gj.t.len()).step_by(7) {
        let (a, b) = (gj.t[k] - sj.tq_s, gj.t[k]);
        let mut expect = vec3::ZERO;
        for tone in sj.motion.jitter() {
            let w = 2.0 * core::f64::consts::PI * tone.frequency_hz;
            let i = tone.rate_amplitude_rad_s / w * ((w * a + tone.phase_rad).cos() - (w * b + tone.phase_rad).cos());
            expect = vec3::axpy(expect, i, tone.axis);
        }
        let got = vec3::sub(gj.dtheta[k], g0.dtheta[k]);
        worst = worst.max(vec3::norm(vec3::sub(got, expect)));
    }
    println!("jitter increments vs closed form: {worst:.3e} rad");
    // Rounding of increments of ≈1e-3 rad and of the closed form: well below 1e-15 rad.
    assert!(worst < 1e-15, "{worst}");
}

#[test]
fn agile_jitter_tones_and_truth_steps() {
    let s = Scenario::from_toml_str(AGILE_JITTER_SCENARIO).unwrap();
    let amps: Vec<f64> = s.motion.jitter().iter().map(|j| j.angle_amplitude_rad() / RAD_PER_ARCSEC).collect();
    for (a, e) in amps.iter().zip([3.0, 4.0, 1.5, 0.5]) {
        assert!((a - e).abs() < 1e-12, "{a} vs {e}");
    }
    // 12.5 Hz at 64 Hz: ⌈64 · 12.5 / 64⌉ = 13 Magnus steps per Tq.
    assert_eq!(s.substeps_per_tq, 13);
    // Without jitter the scenario's own value stays.
    assert_eq!(Scenario::from_toml_str(AGILE_SCENARIO).unwrap().substeps_per_tq, 1);
}

fn with_tone(tone: &str) -> Result<Scenario, astrosins_sim::ScenarioError> {
    let text = PAPER_SCENARIO.replace("\n[gyro]", &format!("\n[[jitter]]\n{tone}\n\n[gyro]"));
    Scenario::from_toml_str(&text)
}

#[test]
fn bad_tones_are_named() {
    let ok = with_tone("rate_amplitude_arcsec_s = 10.0\nfrequency_hz = 3.0\naxis = [0.0, 0.0, 2.0]").unwrap();
    assert_eq!(ok.motion.jitter()[0].axis, [0.0, 0.0, 1.0]);
    let cases = [
        ("rate_amplitude_arcsec_s = 1.0\nfrequency_hz = 17.0\naxis = [1.0, 0.0, 0.0]", "jitter[0].frequency_hz"),
        ("rate_amplitude_arcsec_s = 1.0\nfrequency_hz = 0.0\naxis = [1.0, 0.0, 0.0]", "jitter[0].frequency_hz"),
        ("frequency_hz = 2.0\naxis = [1.0, 0.0, 0.0]", "jitter[0].rate_amplitude_arcsec_s"),
        (
            "rate_amplitude_arcsec_s = 1.0\nangle_amplitude_arcsec = 1.0\nfrequency_hz = 2.0\naxis = [1.0, 0.0, 0.0]",
            "jitter[0].rate_amplitude_arcsec_s",
        ),
        (
            "angle_amplitude_arcsec = -1.0\nfrequency_hz = 2.0\naxis = [1.0, 0.0, 0.0]",
            "jitter[0].angle_amplitude_arcsec",
        ),
        ("angle_amplitude_arcsec = 1.0\nfrequency_hz = 2.0\naxis = [0.0, 0.0, 0.0]", "jitter[0].axis"),
        (
            "angle_amplitude_arcsec = 1.0\nfrequency_hz = 2.0\nphase_deg = nan\naxis = [1.0, 0.0, 0.0]",
            "jitter[0].phase_deg",
        ),
        ("amplitude = 1.0\nfrequency_hz = 2.0\naxis = [1.0, 0.0, 0.0]", "jitter[0].amplitude"),
    ];
    for (tone, key) in cases {
        let e = with_tone(tone).expect_err(tone);
        assert_eq!(e.key, key, "{tone}: {e}");
    }
}
