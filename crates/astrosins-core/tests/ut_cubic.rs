//! Cubic rate reconstruction: exact integrals, continuity at the nodes, exactness for cubic ω.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]
use astrosins_core::math::Vec3;
use astrosins_core::rate::cubic::{Cubic, CubicMaps, Paster};

/// Integrals and node values are a few O(1) linear combinations: roundoff ~1e-15 relative.
const REL_TOL: f64 = 1e-12;

fn close(a: Vec3, b: Vec3, scale: f64) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() <= REL_TOL * scale)
}

fn pseudo(k: usize) -> Vec3 {
    // Deterministic "noisy" increments (no structure the cubic could match exactly).
    let f = |x: f64| (x * 12.9898).sin() * 43758.5453 % 1.0;
    [f(k as f64 + 0.1) * 1e-3, f(k as f64 + 0.7) * 1e-3, f(k as f64 + 0.3) * 1e-3]
}

#[test]
fn unique_cubic_has_the_four_quarter_integrals() {
    let maps = CubicMaps::new();
    let t = 0.25;
    let incr = [pseudo(1), pseudo(2), pseudo(3), pseudo(4)];
    let c = maps.unique(&incr, t);
    for (j, ij) in incr.iter().enumerate() {
        let got = c.integral(j as f64 * t / 4.0, (j + 1) as f64 * t / 4.0);
        assert!(close(got, *ij, 1e-3));
    }
}

#[test]
fn pasted_cubics_are_continuous_with_exact_half_integrals() {
    let t = 0.25;
    let mut paster = Paster::new(t);
    let mut prev: Option<Cubic> = None;
    let mut incrs = Vec::new();
    let mut outs = Vec::new();
    for k in 0..40 {
        let incr = [pseudo(4 * k), pseudo(4 * k + 1), pseudo(4 * k + 2), pseudo(4 * k + 3)];
        incrs.push(incr);
        if let Some(c) = paster.push(&incr) {
            outs.push(c);
        }
    }
    if let Some(c) = paster.flush() {
        outs.push(c);
    }
    assert_eq!(outs.len(), incrs.len());
    let scale = 1e-3 / t;
    for (k, c) in outs.iter().enumerate() {
        let i = incrs[k];
        let h1 = c.integral(0.0, t / 2.0);
        let h2 = c.integral(t / 2.0, t);
        assert!(close(h1, [i[0][0] + i[1][0], i[0][1] + i[1][1], i[0][2] + i[1][2]], 1e-3));
        assert!(close(h2, [i[2][0] + i[3][0], i[2][1] + i[3][1], i[2][2] + i[3][2]], 1e-3));
        if let Some(p) = prev {
            assert!(close(p.end(), c.start(), scale), "C0 broken at node {k}");
        }
        prev = Some(*c);
    }
}

#[test]
fn a_cubic_rate_is_reproduced_exactly() {
    // ω(t) = a + b t + c t² + d t³ over many intervals: its quarter integrals, pasted, must give ω back.
    let w = |t: f64| -> Vec3 {
        [0.01 - 0.002 * t + 3e-4 * t * t - 2e-5 * t.powi(3), -0.004 + 1e-3 * t * t, 0.002 * t - 1e-4 * t.powi(3)]
    };
    let prim = |t: f64| -> Vec3 {
        [
            0.01 * t - 0.001 * t * t + 1e-4 * t.powi(3) - 5e-6 * t.powi(4),
            -0.004 * t + 1e-3 * t.powi(3) / 3.0,
            0.001 * t * t - 2.5e-5 * t.powi(4),
        ]
    };
    let to = 0.25;
    for causal in [false, true] {
        let mut paster = Paster::new(to);
        let mut outs = Vec::new();
        for k in 0..20 {
            let t0 = k as f64 * to;
            let mut incr = [[0.0; 3]; 4];
            for (j, ij) in incr.iter_mut().enumerate() {
                let (a, b) = (prim(t0 + j as f64 * to / 4.0), prim(t0 + (j + 1) as f64 * to / 4.0));
                *ij = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            }
            if causal {
                outs.push(paster.push_causal(&incr));
            } else if let Some(c) = paster.push(&incr) {
                outs.push(c);
            }
        }
        for (k, c) in outs.iter().enumerate() {
            for s in 0..=10 {
                let tau = s as f64 * to / 10.0;
                // Rates ~1e-2 rad/s, t up to 5 s: roundoff in the differences of primitives ~1e-16/Tq.
                assert!(close(c.eval(tau), w(k as f64 * to + tau), 1e-2 * 1e2), "causal={causal} k={k}");
            }
        }
    }
}

#[test]
fn extrapolation_continues_the_polynomial() {
    let c = Cubic { a: [[1.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.25, 0.0, 0.0], [0.125, 0.0, 0.0]], span_s: 2.0 };
    // u = τ/T = 1.5: 1 + 0.75 + 0.5625 + 0.421875.
    assert!((c.eval(3.0)[0] - 2.734375).abs() < 1e-15);
}
