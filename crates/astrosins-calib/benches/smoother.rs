//! Whole-pass costs (criterion): forward MEKF and MEKF + RTS smoother over the paper's 240 s at
//! 32 Hz gyro / 4 Hz AS (7680 gyro samples, 961 AS samples), constant-rate motion.
use astrosins_calib::smoother::{isotropic, run_mekf, smooth, StarSample};
use astrosins_core::correct::mekf::MekfConfig;
use astrosins_core::math::{vec3, Quat, RAD_PER_ARCSEC, RAD_PER_DEG};
use criterion::{black_box, criterion_group, criterion_main, Criterion};

fn pass() -> (Vec<f64>, Vec<[f64; 3]>, Vec<StarSample>) {
    let tq = 1.0 / 32.0;
    let w = [0.2 * RAD_PER_DEG, -0.25 * RAD_PER_DEG, 0.1 * RAD_PER_DEG];
    let n = 240 * 32;
    let t: Vec<f64> = (1..=n).map(|k| k as f64 * tq).collect();
    let d = vec![vec3::scale(w, tq); n];
    let star = (0..=n / 8)
        .map(|k| {
            let tk = k as f64 * 8.0 * tq;
            StarSample {
                t: tk,
                q: Quat::from_rotvec(vec3::scale(w, tk)),
                r_body: isotropic(0.33 * RAD_PER_ARCSEC),
                valid: true,
            }
        })
        .collect();
    (t, d, star)
}

fn bench(c: &mut Criterion) {
    let (t, d, s) = pass();
    let cfg = MekfConfig::paper_default();
    let mut g = c.benchmark_group("pass_240s");
    g.sample_size(20);
    g.bench_function("mekf_forward", |b| b.iter(|| run_mekf(&cfg, black_box(&t), &d, &s, None, Some(0.25))));
    g.bench_function("mekf_rts_smoother", |b| b.iter(|| smooth(&cfg, black_box(&t), &d, &s, None, Some(0.25))));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
