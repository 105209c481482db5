//! Validation of the strapdown attitude algorithms (integrate/strapdown.rs) against analytic truth:
//! closed-form coning (exact increments), constant and polynomial rates against an independent
//! fine RK4 integration, a 720 s route and multi-tone jitter on the analytic motions of
//! tests/common. Tolerances are analytic: the coning error model, the two-sample algorithm's error
//! computed in the same test, the Bortz bound of the third-order terms, the rounding bound.
#![allow(clippy::unwrap_used, clippy::needless_range_loop, clippy::type_complexity)]
mod common;
mod strapdown_support;

use astrosins_core::integrate::strapdown::{Algorithm, Step};
use astrosins_core::math::{vec3, Quat, Vec3, ARCSEC_PER_RAD};
use common::{route, Elem, Motion};
use strapdown_support::{angle_error, roundoff_floor, run, Coning};

const EPS: f64 = f64::EPSILON / 2.0;
const DESIGNS: [Algorithm; 2] = [Algorithm::Smoothed, Algorithm::Causal];

/// ∫ over [n, n+1] of u^k.
fn mono(n: f64, k: i32) -> f64 {
    ((n + 1.0).powi(k + 1) - n.powi(k + 1)) / f64::from(k + 1)
}

#[test]
fn tables_meet_their_polynomial_design_conditions() {
    // Σ c_ij (θ_i^k θ_j^l − θ_i^l θ_j^k) = (l−k)/(2(k+1)(l+1)(k+l+2)) for k < l ≤ p (monomial rates
    // u^k, u ∈ [0, 1] over the step), and not for l = p + 1 (the degree is sharp).
    for alg in [Algorithm::TwoSample, Algorithm::Smoothed, Algorithm::Causal] {
        let off = alg.past() as f64;
        let p = alg.exact_degree() as i32;
        let mut sharp = false;
        for l in 1..=p + 1 {
            for k in 0..l {
                let (mut form, mut scale) = (0.0, 0.0);
                for &(i, j, c) in alg.pairs() {
                    let (ni, nj) = (i as f64 - off, j as f64 - off);
                    let t = c * (mono(ni, k) * mono(nj, l) - mono(ni, l) * mono(nj, k));
                    form += t;
                    scale += t.abs();
                }
                let exact = f64::from(l - k) / f64::from(2 * (k + 1) * (l + 1) * (k + l + 2));
                // Rounding of the f64 literals and of the sum: a few ε of the sum of |terms|.
                let tol = 16.0 * EPS * (scale + exact);
                if l <= p {
                    assert!((form - exact).abs() <= tol, "{alg:?}: pair ({k},{l}) {form} vs {exact}");
                } else if (form - exact).abs() > 1e3 * tol {
                    sharp = true;
                }
            }
        }
        assert!(sharp, "{alg:?} is exact beyond degree {p}: the documented degree is wrong");
    }
}

/// Runs the coning case of the grid: (error of `alg`, error of the two-sample algorithm, model of
/// `alg`, roundoff floor plus the O(θ⁴) terms the model leaves out), all [rad], 60 s, half-cone 0.1°.
fn coning_case(alg: Algorithm, cone_hz: f64, gyro_hz: i64) -> (f64, f64, f64, f64) {
    let c = Coning::new(0.1f64.to_radians(), cone_hz, gyro_hz);
    let n = 60 * gyro_hz;
    let (ours, _) = run(alg, n, |s| c.increment(s), |s| c.q(s));
    let (two, _) = run(Algorithm::TwoSample, n, |s| c.increment(s), |s| c.q(s));
    let total_angle = vec3::norm(c.increment(0)) * n as f64;
    (ours, two, alg.coning_error(c.theta, cone_hz, c.tq(), 60.0), roundoff_floor(n, total_angle) + fourth_order(c, n))
}

/// What the model leaves out at O(θ⁴): the third-order Magnus term of coning drifts by ≈ θ⁴λ³/2
/// per step about the cone axis ([α_xy, [α_xy, ω_z]], ω_z = −Ωθ²/2); the algorithms compute it from
/// the quadratic Legendre projection of the step's rate, which misses O(λ³) of it: ≤ θ⁴λ⁶ per step.
fn fourth_order(c: Coning, n: i64) -> f64 {
    let lam = 2.0 * core::f64::consts::PI * c.cone_hz() * c.tq();
    c.theta.powi(4) * lam.powi(6) * n as f64
}

/// The model is leading order in the half-cone angle θ: the terms it leaves out are O(θ²) of the
/// coning drift itself (θ = 0.1° → 3e-6), and of the same order in the xy oscillation.
const MODEL_SLACK: f64 = 1e-3;

/// Goals on analytic coning (smoothed and real time): ≤ 0.1× the two-sample error up to 1/16 of
/// the gyro rate, ≤ 0.5× up to 1/4, never worse beyond; the error at most the analytic model; a fall
/// of ≥ 4× per doubling of the gyro rate wherever above roundoff.
#[test]
fn coning_grid_meets_the_goals() {
    let cones = [0.5, 2.0, 5.0, 10.0];
    let gyros = [32i64, 64, 128];
    for alg in DESIGNS {
        for cone in cones {
            let mut prev: Option<(f64, f64)> = None;
            for g in gyros {
                let (ours, two, model, floor) = coning_case(alg, cone, g);
                let ratio = cone / g as f64;
                println!(
                    "{alg:?} cone {cone} Hz gyro {g} Hz: {:.3e}″ two-sample {:.3e}″ ratio {:.3e} model {:.3e}″ floor {:.1e}″",
                    ours * ARCSEC_PER_RAD,
                    two * ARCSEC_PER_RAD,
                    ours / two,
                    model * ARCSEC_PER_RAD,
                    floor * ARCSEC_PER_RAD
                );
                assert!(ours <= model * (1.0 + MODEL_SLACK) + floor, "{alg:?} {cone}/{g}: {ours} above model {model}");
                if two > 10.0 * floor {
                    let goal = if ratio <= 1.0 / 16.0 {
                        0.1
                    } else if ratio <= 0.25 {
                        0.5
                    } else {
                        1.0
                    };
                    assert!(ours <= goal * two + floor, "{alg:?} {cone}/{g}: {ours} > {goal} × {two}");
                }
                if let Some((e_prev, f_prev)) = prev {
                    // Above roundoff: the coarser run's error is well clear of its floor.
                    if e_prev > 8.0 * f_prev {
                        assert!(ours <= e_prev / 4.0 + floor, "{alg:?} {cone} Hz: {e_prev} → {ours} at {g} Hz");
                    }
                }
                prev = Some((ours, floor));
            }
        }
    }
}

#[test]
fn coning_model_agrees_with_the_two_sample_run() {
    // The same model with the two-sample coefficients predicts the two-sample run (the classical
    // λ⁵/30 coning drift at small λ), so the model that bounds our algorithms is itself checked.
    for (cone, g) in [(1.0, 32i64), (5.0, 64), (10.0, 128), (2.0, 200)] {
        let c = Coning::new(0.1f64.to_radians(), cone, g);
        let n = 60 * g;
        let (two, _) = run(Algorithm::TwoSample, n, |s| c.increment(s), |s| c.q(s));
        let model = Algorithm::TwoSample.coning_error(c.theta, cone, c.tq(), 60.0);
        let floor = roundoff_floor(n, vec3::norm(c.increment(0)) * n as f64);
        println!("two-sample cone {cone} Hz gyro {g} Hz: run {two:.4e} model {model:.4e} rad");
        assert!((two - model).abs() <= MODEL_SLACK * model + floor, "{cone}/{g}: {two} vs {model}");
    }
}

/// RK4 with `sub` steps of Λ̇ = ½ Λ ∘ ω(u)/1 over u ∈ [0, tau] (rate in rad per unit u), from the
/// identity: an integration independent of the algorithms under test.
fn reference_rotation(omega: &dyn Fn(f64) -> Vec3, tau: f64, sub: usize) -> Vec3 {
    let h = tau / sub as f64;
    let mut q = Quat::IDENTITY;
    let add = |a: Quat, k: f64, b: Quat| {
        Quat([a.0[0] + k * b.0[0], a.0[1] + k * b.0[1], a.0[2] + k * b.0[2], a.0[3] + k * b.0[3]])
    };
    for i in 0..sub {
        let u = i as f64 * h;
        let k1 = q.derivative(omega(u));
        let k2 = add(q, 0.5 * h, k1).derivative(omega(u + 0.5 * h));
        let k3 = add(q, 0.5 * h, k2).derivative(omega(u + 0.5 * h));
        let k4 = add(q, h, k3).derivative(omega(u + h));
        let s = add(add(add(k1, 2.0, k2), 2.0, k3), 1.0, k4);
        q = add(q, h / 6.0, s);
    }
    q.normalized().unwrap().to_rotvec()
}

/// A polynomial rate Σ b_k (u/W)^k [rad per step] (u = 0 at the start of the step under test,
/// W = 4 so the rate changes by O(1) over any window), deterministic coefficients of size `size`.
fn poly_rate(deg: usize, size: f64, seed: u64) -> Vec<Vec3> {
    let mut rng = common::Normal::new(seed);
    (0..=deg).map(|_| rng.vec(size)).collect()
}

fn eval(b: &[Vec3], u: f64) -> Vec3 {
    b.iter().enumerate().fold(vec3::ZERO, |acc, (k, bk)| vec3::axpy(acc, (u / 4.0).powi(k as i32), *bk))
}

fn increment(b: &[Vec3], n: f64) -> Vec3 {
    // ∫_n^{n+1} (u/4)^k du = 4 ((n+1)/4)^{k+1} − (n/4)^{k+1}) / (k+1).
    b.iter().enumerate().fold(vec3::ZERO, |acc, (k, bk)| {
        let k = k as i32;
        let w = 4.0 * (((n + 1.0) / 4.0).powi(k + 1) - (n / 4.0).powi(k + 1)) / f64::from(k + 1);
        vec3::axpy(acc, w, *bk)
    })
}

fn window_of(alg: Algorithm, b: &[Vec3]) -> Vec<Vec3> {
    (0..alg.window()).map(|j| increment(b, j as f64 - alg.past() as f64)).collect()
}

/// Bortz bound of the terms of order ≥ 3 of the rotation vector (with A = ∫|ω| over the interval:
/// |φ₂| ≤ A²/4, |φ₃| ≤ (5/72) A³, geometric beyond for A ≤ 0.1), which the algorithms compute only
/// approximately, plus 16ε A of rounding.
fn high_order_tol(b: &[Vec3], tau: f64) -> f64 {
    let m = 64;
    let a: f64 = (0..m).map(|i| vec3::norm(eval(b, (i as f64 + 0.5) * tau / m as f64))).sum::<f64>() * tau / m as f64;
    let a = a * 1.05; // midpoint sum of a smooth |ω|: 5 % covers its error
    2.0 * (5.0 / 72.0) * a * a * a + 16.0 * EPS * a
}

#[test]
fn constant_rate_is_exact_to_roundoff() {
    let w = [1e-3, -2e-3, 0.5e-3];
    for alg in [Algorithm::TwoSample, Algorithm::Smoothed, Algorithm::Causal] {
        let step = alg.step(&vec![w; alg.window()]).unwrap();
        // A rotation about a fixed axis: ΔΛ = exp(θ), every cross product vanishes.
        let err = angle_error(&Quat::from_rotvec(w), &step.rotation());
        assert!(err <= 8.0 * EPS * vec3::norm(w), "{alg:?}: {err}");
        for tau in [0.0, 0.3, 1.0] {
            let e = vec3::norm(vec3::sub(step.partial_rotation_vector(tau), vec3::scale(w, tau)));
            assert!(e <= 8.0 * EPS * vec3::norm(w), "{alg:?} τ={tau}: {e}");
        }
    }
}

#[test]
fn polynomial_rates_are_exact_to_the_design_degree() {
    // Size 2e-7 rad per step: the second-order term (≈1e-14) is what is checked, the
    // approximately computed third-order terms (≈1e-20) and the rounding stay below the tolerance,
    // and a polynomial one degree higher misses it by far more.
    for alg in [Algorithm::TwoSample, Algorithm::Smoothed, Algorithm::Causal] {
        let p = alg.exact_degree();
        for seed in 1..=3 {
            for deg in [p, p + 1] {
                let b = poly_rate(deg, 2e-7, seed);
                let step = alg.step(&window_of(alg, &b)).unwrap();
                let r = reference_rotation(&|u| eval(&b, u), 1.0, 400);
                let err = vec3::norm(vec3::sub(step.rotation_vector(), r));
                let tol = high_order_tol(&b, 1.0);
                println!("{alg:?} degree {deg} seed {seed}: error {err:.3e} tol {tol:.3e}");
                if deg == p {
                    assert!(err <= tol, "{alg:?} degree {deg} seed {seed}: {err} > {tol}");
                } else {
                    assert!(err > 10.0 * tol, "{alg:?} is exact at degree {deg}: the test cannot fail");
                }
            }
        }
    }
}

#[test]
fn partial_rotation_and_rate_are_consistent() {
    for alg in [Algorithm::TwoSample, Algorithm::Smoothed, Algorithm::Causal] {
        // A polynomial rate of the window's degree: the rate is reproduced exactly; one within the
        // exactness degree: the partial rotation is exact.
        let bw = poly_rate(alg.window() - 1, 1e-5, 11);
        let step = alg.step(&window_of(alg, &bw)).unwrap();
        let tq = 1.0 / 64.0;
        for tau in [0.0, 0.25, 0.5, 0.9, 1.0] {
            let w = step.rate(tau, tq);
            let exact = vec3::scale(eval(&bw, tau), 1.0 / tq);
            // The histopolation matrix has entries ≤ 2 in size: rounding ≤ 64ε of the window's size.
            assert!(vec3::norm(vec3::sub(w, exact)) <= 64.0 * EPS * 7.0 * 1e-5 / tq * 4.0, "{alg:?} rate at τ={tau}");
        }
        // τ = 1 is the step, τ = 0 the identity.
        let full = step.rotation_vector();
        assert!(vec3::norm(vec3::sub(step.partial_rotation_vector(1.0), full)) <= 16.0 * EPS * vec3::norm(full));
        assert_eq!(step.partial_rotation_vector(0.0), vec3::ZERO);
        let b = poly_rate(alg.exact_degree(), 1e-5, 12);
        let step = alg.step(&window_of(alg, &b)).unwrap();
        for tau in [0.1, 0.37, 0.5, 0.8] {
            let r = reference_rotation(&|u| eval(&b, u), tau, 400);
            let err = vec3::norm(vec3::sub(step.partial_rotation_vector(tau), r));
            let tol = high_order_tol(&b, tau);
            assert!(err <= tol, "{alg:?} partial τ={tau}: {err} > {tol}");
            // The rate is the derivative of the partial rotation: 2 vect(Λ̃(τ) Λ(τ+h))/h at τ + h/2
            // against ω(τ + h/2); the difference is O(h²ω̈) + the Bortz terms O(|φ||ω|).
            let h = 1e-3;
            let d = step.partial(tau).conj_mul(&step.partial(tau + h));
            let fd = vec3::scale(d.vector(), 2.0 / (h * tq));
            let w = step.rate(tau + 0.5 * h, tq);
            let tol_fd = (h * h + 2e-5) * vec3::norm(w);
            assert!(vec3::norm(vec3::sub(fd, w)) <= tol_fd, "{alg:?} rate vs partial at τ={tau}");
        }
    }
}

#[test]
fn step_quaternion_series_equals_the_closed_form() {
    // The per-step quaternion is summed from its series below 0.1 rad: the same as sin/cos to ε.
    for e in [1e-9, 1e-6, 1e-4, 1e-3, 0.01, 0.05, 0.0999, 0.1001, 0.3] {
        let w = vec3::scale([0.48, -0.6, 0.64], e);
        let s = Algorithm::TwoSample.step(&[w, w]).unwrap();
        let q = s.rotation();
        let r = Quat::from_rotvec(s.rotation_vector());
        for i in 0..4 {
            assert!((q.0[i] - r.0[i]).abs() <= 2.0 * f64::EPSILON, "angle {e}: component {i}");
        }
    }
}

#[test]
fn window_of_wrong_length_or_not_finite_is_refused() {
    for alg in [Algorithm::TwoSample, Algorithm::Smoothed, Algorithm::Causal] {
        let n = alg.window();
        assert!(alg.step(&vec![[1e-4; 3]; n + 1]).is_none());
        assert!(alg.step(&vec![[1e-4; 3]; n - 1]).is_none());
        let mut w = vec![[1e-4; 3]; n];
        w[n - 1][1] = f64::NAN;
        assert!(alg.step(&w).is_none());
        let s: Step = alg.step(&vec![[1e-4; 3]; n]).unwrap();
        assert_eq!(s.algorithm(), alg);
        assert!(s.partial(f64::NAN).is_finite());
    }
}

/// Noise-free route, 720 s at 64 Hz (and 32 Hz): drift ≤ 1e-8″ (the paper's figure is 2.5e-4″).
const ROUTE_DRIFT_GOAL_ARCSEC: f64 = 1e-8;

#[test]
fn route_drift_over_720_s_is_below_1e_8_arcsec() {
    let m = route();
    for (g, duration) in [(64i64, 720.0), (32, 720.0)] {
        let tq = 1.0 / g as f64;
        let n = (duration * g as f64) as i64;
        let inc = |s: i64| m.increment(s as f64 * tq, (s + 1) as f64 * tq, 1);
        let q = |s: i64| m.q(s as f64 * tq);
        for alg in DESIGNS {
            let (last, worst) = run(alg, n, inc, q);
            println!(
                "route {duration} s {g} Hz {alg:?}: max {:.3e}″ final {:.3e}″",
                worst * ARCSEC_PER_RAD,
                last * ARCSEC_PER_RAD
            );
            assert!(worst * ARCSEC_PER_RAD <= ROUTE_DRIFT_GOAL_ARCSEC, "{alg:?} {g} Hz: {worst}");
        }
    }
}

/// The route plus jitter tones (attitude amplitude [arcsec], frequency [Hz], phase, axis) as
/// elementary rotations with sinusoidal angles: analytic q(t) and ω(t).
fn jittery_route(tones: &[(f64, f64, f64, Vec3)]) -> Motion {
    let mut m = route();
    for &(amp_arcsec, f, ph, axis) in tones {
        let a = amp_arcsec / ARCSEC_PER_RAD;
        let w = 2.0 * core::f64::consts::PI * f;
        let axis = vec3::scale(axis, 1.0 / vec3::norm(axis));
        m.elems.push(Elem { axis, angle: Box::new(move |t| (a * (w * t + ph).sin(), a * w * (w * t + ph).cos())) });
    }
    m
}

/// Multi-tone jitter on a moving body: the error that does not accumulate (the cross term of the body
/// rate with each tone, an oscillation at the tone's frequency) follows each design's
/// "constant × tone" response (docs/integration.md): below the two-sample algorithm's at every
/// frequency for the smoothed design, up to 3/16 of the gyro rate for the causal one (above, its
/// extrapolation to the window's end costs up to 1.5×; the coning drift stays far below).
#[test]
fn multi_tone_jitter_is_integrated_at_least_as_well_as_by_the_two_sample_algorithm() {
    // Reaction-wheel / solar-array-like tones, 1.7–12 Hz, 0.5–3″ of attitude, several axes.
    let m = jittery_route(&[
        (3.0, 1.7, 0.3, [1.0, 0.0, 0.0]),
        (2.0, 2.9, 1.0, [0.0, 1.0, 0.3]),
        (1.0, 4.6, 1.1, [0.0, 1.0, 1.0]),
        (0.5, 12.0, 2.0, [1.0, -1.0, 0.5]),
    ]);
    for g in [32i64, 64] {
        let tq = 1.0 / g as f64;
        let n = 60 * g;
        let inc = |s: i64| m.increment(s as f64 * tq, (s + 1) as f64 * tq, 2);
        let q = |s: i64| m.q(s as f64 * tq);
        let (two_last, two_worst) = run(Algorithm::TwoSample, n, inc, q);
        for alg in DESIGNS {
            let (last, worst) = run(alg, n, inc, q);
            println!(
                "jitter {g} Hz {alg:?}: max {:.3e}″ final {:.3e}″ (two-sample {:.3e}″ / {:.3e}″)",
                worst * ARCSEC_PER_RAD,
                last * ARCSEC_PER_RAD,
                two_worst * ARCSEC_PER_RAD,
                two_last * ARCSEC_PER_RAD
            );
            let highest_tone_hz = 12.0;
            if alg == Algorithm::Smoothed || highest_tone_hz <= 3.0 / 16.0 * g as f64 {
                assert!(worst <= two_worst, "{alg:?} {g} Hz: max {worst} > two-sample {two_worst}");
                assert!(last <= two_last, "{alg:?} {g} Hz: final {last} > two-sample {two_last}");
            }
        }
    }
}
