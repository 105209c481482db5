//! SINS fault behaviour the estimates must show (sins/correct.rs): a wrong initial attitude is
//! re-acquired from two agreeing AS samples, and the estimates between a gross disagreement and its
//! settlement carry quality 0. Truth: a constant body rate, exact increments.
#![allow(clippy::unwrap_used)]
use astrosins_core::math::{Quat, RAD_PER_ARCSEC, RAD_PER_DEG};
use astrosins_core::sins::{Sins, SinsConfig};

/// A re-acquired attitude is within the AS noise of the samples (noise-free here: ≪ 1″).
const REACQUIRED_TOL_ARCSEC: f64 = 0.01;

#[test]
fn a_wrong_initial_attitude_is_flagged_until_two_samples_reacquire_it() {
    let w = [0.2 * RAD_PER_DEG, -0.1 * RAD_PER_DEG, 0.05 * RAD_PER_DEG];
    let truth = |t: f64| Quat::from_rotvec([w[0] * t, w[1] * t, w[2] * t]);
    for angle_deg in [0.05, 5.0, 30.0] {
        let wrong = Quat::from_rotvec([0.0, angle_deg * RAD_PER_DEG, 0.0]);
        let c = SinsConfig { initial_quaternion: Some(wrong), ..SinsConfig::default() };
        let mut s = Sins::new(&c).unwrap();
        let tq = c.tq_s;
        let mut out = vec![];
        let mut superseded = vec![];
        for k in 1..=320 {
            let t = k as f64 * tq;
            if k % 8 == 0 {
                s.push_star(t, truth(t), true);
            }
            s.push_gyro(t, [w[0] * tq, w[1] * tq, w[2] * tq]);
            superseded.extend(s.take_superseded());
            while let Some(e) = s.pop_estimate() {
                out.push(e);
            }
        }
        s.flush();
        while let Some(e) = s.pop_estimate() {
            out.push(e);
        }
        // The caller flags what a gross re-acquisition showed wrong (as the batch runner does).
        for e in &mut out {
            if superseded.iter().any(|(a, b): &(f64, f64)| e.t_s > *a && e.t_s < *b) {
                e.quality = false;
            }
        }
        let err = |e: &astrosins_core::sins::SinsEstimate| {
            let v = truth(e.t_s).conj_mul(&e.q_bi).to_rotvec();
            (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() / RAD_PER_ARCSEC
        };
        // Every estimate it vouches for is right; the wrong start is flagged, not vouched for.
        for e in &out {
            assert!(!e.quality || err(e) < REACQUIRED_TOL_ARCSEC + 1.0, "{angle_deg}°: t = {} {}″", e.t_s, err(e));
        }
        // 180″ (0.05°) is gross too (beyond 10 × the 3.3″ agreement gate): every case re-acquires at
        // the second AS sample (t = 0.5 s) and flags the rows before it.
        let flagged = out.iter().filter(|e| !e.quality).count();
        assert!((1..=4).contains(&flagged), "{angle_deg}°: {flagged} rows flagged");
        assert_eq!(superseded.len(), 1, "{angle_deg}°: {superseded:?}");
        let last = out.last().unwrap();
        assert!(last.quality && err(last) < REACQUIRED_TOL_ARCSEC, "{angle_deg}°: {}″ at the end", err(last));
    }
}
