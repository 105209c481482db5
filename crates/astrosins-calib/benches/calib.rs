//! Criterion benchmarks of the offline calibration over the paper-like 240 s scenario
//! (7680 gyro increments at 32 Hz, 961 AS quaternions at 4 Hz; synthetic analytic motion).
use astrosins_calib::alignment::synthetic::{generate, Motion, SensorSpec};
use astrosins_calib::alignment::{self, AlignmentConfig};
use criterion::{black_box, criterion_group, criterion_main, Criterion};

fn bench(c: &mut Criterion) {
    let spec = SensorSpec::paper(1);
    let tel = generate(&Motion::paper_like(0), &spec);
    let noise = spec.rate_noise();
    let cfg = AlignmentConfig::default();
    let mut g = c.benchmark_group("calibration_240s");
    g.bench_function("calibrate_noise_weighted", |b| {
        b.iter(|| {
            alignment::calibrate(
                black_box(&tel.gyro_t),
                black_box(&tel.gyro_dtheta_rad),
                black_box(&tel.star_t),
                black_box(&tel.star_q),
                None,
                &cfg,
                Some(&noise),
            )
        });
    });
    let uniform = AlignmentConfig { weighting: alignment::Weighting::Uniform, ..cfg };
    g.bench_function("calibrate_uniform", |b| {
        b.iter(|| {
            alignment::calibrate(
                black_box(&tel.gyro_t),
                black_box(&tel.gyro_dtheta_rad),
                black_box(&tel.star_t),
                black_box(&tel.star_q),
                None,
                &uniform,
                None,
            )
        });
    });
    g.bench_function("extract_rates", |b| {
        b.iter(|| {
            alignment::extract_rates(
                black_box(&tel.gyro_t),
                black_box(&tel.gyro_dtheta_rad),
                black_box(&tel.star_t),
                black_box(&tel.star_q),
                None,
                &cfg,
            )
        });
    });
    let rates = alignment::extract_rates(&tel.gyro_t, &tel.gyro_dtheta_rad, &tel.star_t, &tel.star_q, None, &cfg);
    if let Ok(rates) = rates {
        g.bench_function("paper_estimate", |b| b.iter(|| alignment::paper_estimate(black_box(&rates), &cfg)));
        g.bench_function("joint_estimate", |b| b.iter(|| alignment::joint_estimate(black_box(&rates), &cfg)));
        if let Ok(p) = alignment::paper_estimate(&rates, &cfg) {
            let init = (1.0 - p.calibration.scale_error, p.misalignment_quaternion, p.bias_rad_s);
            g.bench_function("rigid_estimate", |b| b.iter(|| alignment::rigid_estimate(black_box(&rates), &cfg, init)));
        }
    }
    g.finish();
    c.bench_function("quest_1000_pairs", |b| {
        let pairs: Vec<([f64; 3], [f64; 3])> = (0..1000)
            .map(|i| {
                let a = f64::from(i) * 0.37;
                let v = [a.cos(), a.sin() * 0.6, 0.8 * (0.5 * a).sin()];
                (v, [v[1], -v[0], v[2]])
            })
            .collect();
        b.iter(|| {
            let mut acc = astrosins_core::quest::QuestAccumulator::new();
            for (x, y) in &pairs {
                let _ = acc.add(1.0, *x, *y);
            }
            acc.solve()
        });
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
