//! The IB model against an independent computation of eq. (1), bias random walk statistics,
//! reproducibility and independence of the random streams, the AS fusion.
#![allow(clippy::unwrap_used)]

use astrosins_core::math::{vec3, Mat3, Quat, Vec3, ARCSEC_PER_RAD, RAD_PER_ARCSEC};
use astrosins_sim::{simulate, Scenario, PAPER_SCENARIO};

fn with(over: &[(&str, &str)]) -> Scenario {
    let o: Vec<(String, String)> = over.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    Scenario::from_toml_str_with(PAPER_SCENARIO, None, &o).unwrap()
}

/// Composite Simpson of ω over [a, b] with `n` (even) panels: independent of the simulator's
/// Gauss–Legendre rule and breakpoint splitting.
fn simpson(s: &Scenario, a: f64, b: f64, n: usize) -> Vec3 {
    let h = (b - a) / n as f64;
    let mut acc = vec3::add(s.motion.omega(a), s.motion.omega(b));
    for k in 1..n {
        let wgt = if k % 2 == 1 { 4.0 } else { 2.0 };
        acc = vec3::axpy(acc, wgt, s.motion.omega(a + k as f64 * h));
    }
    vec3::scale(acc, h / 3.0)
}

/// C(Λ^Δ) by Rodrigues' formula I + sin θ [e×] + (1 − cos θ)[e×]², independent of `Quat::to_dcm`.
fn rodrigues_dcm(d: Vec3) -> Mat3 {
    let th = vec3::norm(d);
    let e = vec3::scale(d, 1.0 / th);
    let k = [[0.0, -e[2], e[1]], [e[2], 0.0, -e[0]], [-e[1], e[0], 0.0]];
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let k2: f64 = (0..3).map(|l| k[i][l] * k[l][j]).sum();
            c[i][j] = if i == j { 1.0 } else { 0.0 } + th.sin() * k[i][j] + (1.0 - th.cos()) * k2;
        }
    }
    c
}

/// Eq. (1) must hold to 1e-12 rad per increment ; both quadratures are exact far below.
const EQ1_TOL_RAD: f64 = 1e-12;

#[test]
fn increments_reproduce_eq1() {
    // Noise-free IB with a bias random walk (the bias held over each increment is reported).
    let s = with(&[("gyro.noise_arcsec_per_increment", "0.0"), ("gyro.rrw_arcsec_s_rt_s", "0.01")]);
    let sim = simulate(&s);
    let m = s.gyro.scale_error;
    let c = rodrigues_dcm(s.gyro.misalignment_rad);
    let mut worst: f64 = 0.0;
    for (k, (&t, inc)) in sim.gyro.t.iter().zip(&sim.gyro.dtheta).enumerate() {
        let a = t - s.tq_s;
        let iw = simpson(&s, a, t, 64);
        let d = vec3::axpy(iw, -s.tq_s, sim.gyro.bias[k]);
        // (1 − m) S^Δ d with S^Δ = C(Λ^Δ)ᵀ.
        let sd = [0, 1, 2].map(|i| (0..3).map(|j| c[j][i] * d[j]).sum::<f64>());
        let expect = vec3::scale(sd, 1.0 - m);
        worst = worst.max(vec3::norm(vec3::sub(*inc, expect)));
    }
    println!("eq. (1): worst |i_s − independent| = {worst:.3e} rad over {} increments", sim.gyro.t.len());
    assert!(worst < EQ1_TOL_RAD, "{worst:e}");
}

#[test]
fn bias_random_walk_statistics() {
    let rrw = 0.05; // arcsec/s/√s
    let s = with(&[("gyro.rrw_arcsec_s_rt_s", &rrw.to_string())]);
    let sim = simulate(&s);
    let b = &sim.gyro.bias;
    let sigma = rrw * RAD_PER_ARCSEC * s.tq_s.sqrt();
    let mut d = Vec::new();
    for k in 1..b.len() {
        d.extend_from_slice(&vec3::sub(b[k], b[k - 1]));
    }
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let std = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    // 4σ of the estimators: std ± σ/√(2n), mean ± σ/√n.
    assert!((std / sigma - 1.0).abs() < 4.0 / (2.0 * n).sqrt(), "std {std} vs {sigma}");
    assert!(mean.abs() < 4.0 * sigma / n.sqrt());
    assert_eq!(b[0], s.gyro.bias_rad_s);
}

#[test]
fn gyro_white_noise_matches_its_sigma() {
    let s = with(&[]);
    let clean = simulate(&with(&[("gyro.noise_arcsec_per_increment", "0.0")]));
    let sim = simulate(&s);
    let r: Vec<f64> = sim.gyro.dtheta.iter().zip(&clean.gyro.dtheta).flat_map(|(a, b)| vec3::sub(*a, *b)).collect();
    let n = r.len() as f64;
    let std = (r.iter().map(|x| x * x).sum::<f64>() / n).sqrt() * ARCSEC_PER_RAD;
    // 4σ of the std estimator.
    assert!((std / 0.013 - 1.0).abs() < 4.0 / (2.0 * n).sqrt(), "{std}");
}

#[test]
fn arw_form_equals_per_increment_form() {
    // σ per increment = ARW·√Tq: 0.013 arcsec per 1/32 s ↔ 0.013·√32 arcsec/√s.
    let a = with(&[]);
    let b = Scenario::from_toml_str(
        &PAPER_SCENARIO
            .replace("noise_arcsec_per_increment = 0.013", &format!("arw_arcsec_rt_s = {}", 0.013 * 32f64.sqrt())),
    )
    .unwrap();
    assert!((a.gyro.noise_rad - b.gyro.noise_rad).abs() < 1e-18);
}

#[test]
fn seeds_reproduce_and_streams_are_independent() {
    let a = simulate(&with(&[]));
    let b = simulate(&with(&[]));
    assert_eq!(a.gyro.dtheta, b.gyro.dtheta);
    assert_eq!(a.star.combined, b.star.combined);
    // Changing the AS noise leaves the gyro sequence untouched, and vice versa.
    let c = simulate(&with(&[("star.head[0].cross_boresight_noise_arcsec", "1.0")]));
    assert_eq!(a.gyro.dtheta, c.gyro.dtheta);
    assert_ne!(a.star.heads[0], c.star.heads[0]);
    assert_eq!(a.star.heads[1], c.star.heads[1]);
    let d = simulate(&with(&[("gyro.noise_arcsec_per_increment", "0.02")]));
    assert_eq!(a.star.combined, d.star.combined);
    assert_ne!(a.gyro.dtheta, d.gyro.dtheta);
    // Another seed changes everything random.
    let o: Vec<(String, String)> = vec![];
    let e = simulate(&Scenario::from_toml_str_with(PAPER_SCENARIO, Some(8), &o).unwrap());
    assert_ne!(a.gyro.dtheta, e.gyro.dtheta);
    assert_ne!(a.star.combined, e.star.combined);
    assert_eq!(a.truth.q, e.truth.q);
}

#[test]
fn fusion_of_identical_heads_is_exact_and_weighting_is_by_information() {
    use astrosins_sim::star::fuse;
    let q = Quat::from_rotvec([0.1, 0.2, 0.3]);
    let eye = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let f = fuse(&[(q, eye), (q, eye)]).unwrap();
    assert!(vec3::norm(q.conj_mul(&f).to_rotvec()) < 1e-15);
    // Two heads 2 arcsec apart about x, weights 3:1 → the fused attitude is 0.5 arcsec from the first.
    let d = 2.0 * RAD_PER_ARCSEC;
    let q2 = q.mul(&Quat::from_rotvec([d, 0.0, 0.0]));
    let w3 = [[3.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 3.0]];
    let f = fuse(&[(q, w3), (q2, eye)]).unwrap();
    let e = q.conj_mul(&f).to_rotvec();
    assert!((e[0] * ARCSEC_PER_RAD - 0.5).abs() < 1e-9 && e[1].abs() < 1e-15);
    assert!(fuse(&[]).is_none());
}

#[test]
fn paper_combined_sigma_is_033_arcsec() {
    let s = with(&[]);
    let sig = astrosins_sim::star::combined_sigma(&s.heads) * ARCSEC_PER_RAD;
    assert!((sig - 0.33).abs() < 1e-4, "{sig}");
}

#[test]
fn star_samples_on_the_truth_clock() {
    let s = with(&[]);
    let sim = simulate(&s);
    assert_eq!(sim.star.combined.len(), 961);
    assert_eq!(sim.gyro.t.len(), 7680);
    assert_eq!(sim.truth.t.len(), 7681);
    assert_eq!(sim.star.combined[4].t, 1.0);
    // The combined sample is the truth within a few σ.
    let worst = sim
        .star
        .combined
        .iter()
        .map(|x| {
            let k = (x.t / s.tq_s).round() as usize;
            vec3::norm(sim.truth.q[k].conj_mul(&x.q).to_rotvec()) * ARCSEC_PER_RAD
        })
        .fold(0.0, f64::max);
    assert!(worst < 3.0, "{worst}");
    // truth_at at a grid time equals the grid.
    let (q, w) = sim.truth_at(&s, 100.0);
    assert!(vec3::norm(q.conj_mul(&sim.truth.q[3200]).to_rotvec()) < 1e-14);
    assert_eq!(w, sim.truth.omega[3200]);
}

#[test]
fn quantisation_keeps_the_accumulated_angle_within_half_an_lsb() {
    let lsb = 0.01; // arcsec
    let q = simulate(&with(&[("gyro.quantization_arcsec", &lsb.to_string())]));
    let raw = simulate(&with(&[]));
    let (mut aq, mut ar) = (vec3::ZERO, vec3::ZERO);
    let mut worst: f64 = 0.0;
    for (a, b) in q.gyro.dtheta.iter().zip(&raw.gyro.dtheta) {
        aq = vec3::add(aq, *a);
        ar = vec3::add(ar, *b);
        for i in 0..3 {
            // Every output is a whole number of LSBs (up to the summation's rounding).
            let k = a[i] * ARCSEC_PER_RAD / lsb;
            assert!((k - k.round()).abs() < 1e-6, "{k}");
            worst = worst.max((aq[i] - ar[i]).abs() * ARCSEC_PER_RAD);
        }
    }
    // Half an LSB plus the rounding of 7680 sums (≪ 1e-9 arcsec).
    assert!(worst <= 0.5 * lsb + 1e-9, "{worst}");
}

#[test]
fn saturation_clips_the_measured_rate() {
    let sat = 2.0; // °/s, below the maneuvers' 4.9 °/s
    let s = with(&[("gyro.saturation_deg_s", &sat.to_string())]);
    let sim = simulate(&s);
    let lim = sat * astrosins_core::math::RAD_PER_DEG * s.tq_s;
    let clipped = sim.gyro.dtheta.iter().flatten().filter(|x| (x.abs() - lim).abs() < 1e-18).count();
    assert!(clipped > 100);
    assert!(sim.gyro.dtheta.iter().flatten().all(|x| x.abs() <= lim));
}
