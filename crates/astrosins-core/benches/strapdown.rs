//! Criterion benchmarks of one strapdown step (integrate/strapdown.rs) per gyro sample: smoothed,
//! causal and the classical two-sample algorithm, and the partial rotation / rate inside a step.
//! Run: `cargo bench -p astrosins-core --bench strapdown`.
#![allow(clippy::unwrap_used)]
use astrosins_core::integrate::strapdown::{Algorithm, Propagator};
use astrosins_core::math::{Quat, Vec3};
use criterion::{black_box, criterion_group, criterion_main, Criterion};

/// A window of coning-like increments (5 Hz cone at 32 Hz, 0.1°).
fn window(n: usize) -> Vec<Vec3> {
    (0..n)
        .map(|k| {
            let p = 2.0 * core::f64::consts::PI * 5.0 * k as f64 / 32.0;
            [-1.7e-4 * p.sin(), 1.7e-4 * p.cos(), -1.5e-7]
        })
        .collect()
}

fn bench_step(c: &mut Criterion) {
    for (name, alg) in
        [("two_sample", Algorithm::TwoSample), ("smoothed", Algorithm::Smoothed), ("causal", Algorithm::Causal)]
    {
        let w = window(alg.window());
        c.bench_function(&format!("strapdown_step_{name}"), |b| {
            b.iter(|| black_box(alg.step(black_box(&w)).unwrap().rotation()))
        });
        // The step and the attitude update together, as a propagator per gyro sample would run them.
        let mut prop = Propagator::new(Quat::IDENTITY);
        c.bench_function(&format!("strapdown_step_and_update_{name}"), |b| {
            b.iter(|| {
                prop.apply(&alg.step(black_box(&w)).unwrap().rotation());
                black_box(prop.attitude())
            })
        });
    }
    let alg = Algorithm::Smoothed;
    let step = alg.step(&window(alg.window())).unwrap();
    c.bench_function("strapdown_partial_smoothed", |b| b.iter(|| black_box(step.partial(black_box(0.37)))));
    c.bench_function("strapdown_rate_smoothed", |b| b.iter(|| black_box(step.rate(black_box(0.37), 1.0 / 32.0))));
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
