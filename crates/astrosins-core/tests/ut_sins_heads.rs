//! AS samples with their own noise covariance (a head's anisotropic noise, body axes): an error along
//! a sample's noisy axis (its head's boresight) is weighted less there. Among isotropic samples, one
//! sample offset along z moves the estimate by K·δ with K = P/(P + R): with R_zz 100× larger
//! (boresight 10× noisier) K is ≈ 100× smaller while P ≪ R. A sample with a non-finite or non-positive
//! covariance is refused.
#![allow(clippy::unwrap_used)]

use astrosins_core::math::{Quat, RAD_PER_ARCSEC};
use astrosins_core::sins::{Sins, SinsConfig, Status};

fn run(r_body: Option<[[f64; 3]; 3]>, offset_arcsec: [f64; 3]) -> f64 {
    let cfg = SinsConfig { initial_quaternion: Some(Quat::IDENTITY), ..SinsConfig::default() };
    let mut s = Sins::new(&cfg).unwrap();
    let tq = cfg.tq_s;
    let bad = Quat::from_rotvec(offset_arcsec.map(|x| x * RAD_PER_ARCSEC));
    // A body at rest; stars every To; one sample (t = 5 s) offset along z.
    for k in 1..=320 {
        let t = k as f64 * tq;
        if k % 8 == 0 {
            let (q, r) = if k == 160 { (bad, r_body) } else { (Quat::IDENTITY, None) };
            assert_eq!(s.push_star_with_noise(t, q, true, r), Status::Ok);
        }
        s.push_gyro(t, [0.0; 3]);
    }
    s.flush();
    let mut worst: f64 = 0.0;
    while let Some(e) = s.pop_estimate() {
        worst = worst.max(e.q_bi.to_rotvec()[2].abs() / RAD_PER_ARCSEC);
    }
    worst
}

#[test]
fn a_noisier_axis_is_weighted_less() {
    let s = 0.33 * RAD_PER_ARCSEC;
    let iso = [[s * s, 0.0, 0.0], [0.0, s * s, 0.0], [0.0, 0.0, s * s]];
    let boresight_z = [[s * s, 0.0, 0.0], [0.0, s * s, 0.0], [0.0, 0.0, 100.0 * s * s]];
    // 1″ along z: within both gates (isotropic 3σ; boresight σ = 3.3″).
    let moved_iso = run(Some(iso), [0.0, 0.0, 1.0]);
    let moved_bore = run(Some(boresight_z), [0.0, 0.0, 1.0]);
    let moved_default = run(None, [0.0, 0.0, 1.0]);
    println!("z moved by {moved_iso:.4}″ (isotropic), {moved_bore:.4}″ (boresight 10×), default {moved_default:.4}″");
    // K = P/(P + R) along z: 100× R gives ≈ 1/100 of the step at P ≈ R/20 (20 samples in); a tenth
    // leaves a wide margin and fails if the covariance were ignored.
    assert!(moved_bore < 0.1 * moved_iso, "{moved_bore} vs {moved_iso}");
    // None means the configured isotropic σ_st (0.33″ by default): the same as giving it.
    assert!((moved_default - moved_iso).abs() < 1e-9);
}

#[test]
fn a_bad_noise_covariance_is_refused() {
    let mut s = Sins::new(&SinsConfig::default()).unwrap();
    let nan = [[f64::NAN; 3]; 3];
    assert_eq!(s.push_star_with_noise(0.25, Quat::IDENTITY, true, Some(nan)), Status::BadQuaternion);
    assert_eq!(s.push_star_with_noise(0.5, Quat::IDENTITY, true, Some([[0.0; 3]; 3])), Status::BadQuaternion);
    assert_eq!(s.counters().stars_rejected, 2);
}
