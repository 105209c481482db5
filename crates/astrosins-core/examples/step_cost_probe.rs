//! Deterministic cost probe: N gyro samples (32 Hz, 4 Hz AS, a 0.37 °/s body rate) through the whole
//! SINS or MEKF step, for instruction counting under callgrind, which is repeatable whatever else the
//! machine does (`benches/instructions.sh` runs it for two N and reports instructions per sample).
//!
//! Usage: `step_cost_probe sins|mekf N`.
#![allow(clippy::unwrap_used)]
use astrosins_core::correct::mekf::{Mekf, MekfConfig};
use astrosins_core::math::{vec3, Quat, RAD_PER_ARCSEC, RAD_PER_DEG};
use astrosins_core::sins::{Sins, SinsConfig};

fn main() {
    let what = std::env::args().nth(1).unwrap_or_default();
    let n: usize = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(76_800);
    let tq = 1.0 / 32.0;
    let b = [1.0 * RAD_PER_ARCSEC, -0.8 * RAD_PER_ARCSEC, 0.3 * RAD_PER_ARCSEC];
    let w = [0.3 * RAD_PER_DEG, -0.2 * RAD_PER_DEG, 0.1 * RAD_PER_DEG];
    let increment = |k: usize| {
        let wig = 0.01 * RAD_PER_ARCSEC * (k as f64 * 1.7).sin();
        vec3::add(vec3::scale(vec3::sub(w, b), tq), [wig, -wig, 0.5 * wig])
    };
    let mut acc = 0.0;
    if what == "sins" {
        let mut s = Sins::new(&SinsConfig::default()).unwrap();
        for k in 1..=n {
            let t = k as f64 * tq;
            if k % 8 == 0 {
                s.push_star(t, Quat::from_rotvec(vec3::scale(w, t)), true);
            }
            s.push_gyro(t, increment(k));
            while let Some(e) = s.pop_estimate() {
                acc += e.q_bi.0[0];
            }
        }
    } else {
        let mut f = Mekf::new(&MekfConfig::paper_default()).unwrap();
        f.initialize(&Quat::IDENTITY);
        for k in 1..=n {
            let t = k as f64 * tq;
            f.propagate(increment(k));
            if k % 8 == 0 {
                let _ = f.update_default(&Quat::from_rotvec(vec3::scale(w, t)));
                acc += f.state().q_bi.0[0];
            }
        }
    }
    println!("{acc}");
}
