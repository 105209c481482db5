//! Streaming API: configuration checks, bad numbers, time errors, output grid, counters.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]
use astrosins_core::correct::forecast::Forecast;
use astrosins_core::correct::luenberger::{steady_state, GainSchedule, Luenberger, NoiseModel};
use astrosins_core::math::{Quat, RAD_PER_ARCSEC};
use astrosins_core::sins::{ConfigError, Integration, Mode, Sins, SinsConfig, Status};

fn base() -> SinsConfig {
    SinsConfig { initial_quaternion: Some(Quat::IDENTITY), ..SinsConfig::default() }
}

#[test]
fn configuration_is_validated() {
    let bad = |f: &dyn Fn(&mut SinsConfig)| {
        let mut c = base();
        f(&mut c);
        Sins::new(&c).err()
    };
    assert!(Sins::new(&base()).is_ok());
    assert_eq!(bad(&|c| c.tq_s = 0.0), Some(ConfigError::Tq));
    assert_eq!(bad(&|c| c.tq_s = f64::NAN), Some(ConfigError::Tq));
    // The strapdown integration takes any To > Tq; the paper's pasted cubic needs To/Tq = 4k ≤ 64.
    assert_eq!(bad(&|c| c.to_s = 0.02), Some(ConfigError::To));
    assert_eq!(bad(&|c| c.to_s = f64::INFINITY), Some(ConfigError::To));
    assert!(bad(&|c| {
        c.to_s = 0.2;
        c.tp_s = 0.1875
    })
    .is_none()); // 6.4 Tq: 32 Hz gyro, 5 Hz tracker
    let cubic = |c: &mut SinsConfig| c.integration = Integration::PastedCubic;
    assert_eq!(
        bad(&|c| {
            cubic(c);
            c.to_s = 0.2
        }),
        Some(ConfigError::ToNotMultipleOf4Tq)
    ); // 6.4 Tq
    assert_eq!(
        bad(&|c| {
            cubic(c);
            c.to_s = 6.0 * 0.031_25
        }),
        Some(ConfigError::ToNotMultipleOf4Tq)
    );
    assert_eq!(
        bad(&|c| {
            cubic(c);
            c.to_s = 68.0 * 0.031_25
        }),
        Some(ConfigError::ToNotMultipleOf4Tq)
    );
    assert_eq!(
        bad(&|c| {
            cubic(c);
            c.mode = Mode::RealTime
        }),
        Some(ConfigError::PastedCubicRealTime)
    );
    assert_eq!(bad(&|c| c.tp_s = 0.031_25), Some(ConfigError::Tp)); // Tp = Tq
    assert_eq!(bad(&|c| c.tp_s = 0.5), Some(ConfigError::Tp)); // Tp > To
    assert_eq!(bad(&|c| c.tp_s = 0.05), Some(ConfigError::Tp)); // not a multiple of Tq
    assert!(matches!(bad(&|c| c.sg_window = 8), Some(ConfigError::SavGol(_))));
    assert!(matches!(bad(&|c| c.sg_order = 9), Some(ConfigError::SavGol(_))));
    assert_eq!(bad(&|c| c.noise.star_noise_rad = 0.0), Some(ConfigError::Noise));
    assert_eq!(bad(&|c| c.gains = GainSchedule::Constant { g1: 1.5, g2_per_s: 0.1 }), Some(ConfigError::Gains));
    assert_eq!(bad(&|c| c.gap_reset_s = -1.0), Some(ConfigError::Parameter("gap_reset_s")));
    assert_eq!(bad(&|c| c.initial_quaternion = Some(Quat([2.0, 0.0, 0.0, 0.0]))), Some(ConfigError::InitialQuaternion));
    assert_eq!(bad(&|c| c.dp5_substeps = 3), Some(ConfigError::Substeps));
    // 64 Hz with To = 0.25 s (16 Tq) and Tp = 0.125 s is fine.
    let mut c = base();
    c.tq_s = 1.0 / 64.0;
    c.tp_s = 0.125;
    assert!(Sins::new(&c).is_ok());
}

#[test]
fn constant_rate_gives_estimates_on_the_tp_grid_with_the_exact_attitude() {
    let mut c = base();
    c.tp_s = 0.0625; // 2 Tq
    let mut s = Sins::new(&c).unwrap();
    let w = [1e-3, -2e-3, 5e-4];
    let tq = c.tq_s;
    let mut out = Vec::new();
    for k in 1..=320 {
        assert_eq!(s.push_gyro(k as f64 * tq, [w[0] * tq, w[1] * tq, w[2] * tq]), Status::Ok);
        while let Some(e) = s.pop_estimate() {
            out.push(e);
        }
    }
    s.flush();
    while let Some(e) = s.pop_estimate() {
        out.push(e);
    }
    // 320 samples = 40 intervals = 10 s: estimates at 0, 0.0625, …, 10.0.
    assert_eq!(out.len(), 161);
    for (i, e) in out.iter().enumerate() {
        assert!((e.t_s - i as f64 * 0.0625).abs() < 1e-12);
        let truth = Quat::from_rotvec([w[0] * e.t_s, w[1] * e.t_s, w[2] * e.t_s]);
        let err = truth.conj_mul(&e.q_bi).to_rotvec();
        // Constant rate: every stage is exact; roundoff over 160 steps.
        assert!(err.iter().all(|x| x.abs() < 1e-13), "t={} err {err:?}", e.t_s);
        assert!((0..3).all(|i| (e.omega_b_rad_s[i] - w[i]).abs() < 1e-13));
    }
    // Pushing after flush is refused.
    assert_eq!(s.push_gyro(100.0, [0.0; 3]), Status::Finished);
}

#[test]
fn bad_numbers_and_time_errors_never_panic_and_are_counted() {
    let mut s = Sins::new(&base()).unwrap();
    let tq = 0.031_25;
    let d = [1e-5, 0.0, 0.0];
    assert_eq!(s.push_gyro(tq, d), Status::Ok);
    assert_eq!(s.push_gyro(2.0 * tq, [f64::NAN, 0.0, 0.0]), Status::BadIncrementReplaced);
    assert_eq!(s.push_gyro(2.0 * tq, d), Status::TimeNotIncreasing);
    assert_eq!(s.push_gyro(1.0 * tq, d), Status::TimeNotIncreasing);
    assert_eq!(s.push_gyro(f64::INFINITY, d), Status::TimeNotIncreasing);
    assert_eq!(s.push_gyro(3.0 * tq, [f64::INFINITY, 1.0, 0.0]), Status::BadIncrementReplaced);
    assert_eq!(s.push_gyro(4.0 * tq, [0.0, 0.6, 0.0]), Status::BadIncrementReplaced);
    // One sample missing: filled.
    assert_eq!(s.push_gyro(6.0 * tq, d), Status::GapFilled);
    // A gap longer than To: restart.
    assert_eq!(s.push_gyro(100.0, d), Status::Restarted);
    assert_eq!(s.push_star(100.0, Quat([f64::NAN, 0.0, 0.0, 0.0]), true), Status::BadQuaternion);
    assert_eq!(s.push_star(100.0, Quat([1.1, 0.0, 0.0, 0.0]), true), Status::BadQuaternion);
    // Slightly off unit: renormalised and accepted.
    assert_eq!(s.push_star(100.25, Quat([1.0 + 1e-6, 0.0, 0.0, 0.0]), true), Status::Ok);
    assert_eq!(s.push_star(100.5, Quat([0.0, 0.0, 0.0, 0.0]), false), Status::Ok);
    for k in 1..200 {
        let _ = s.push_gyro(100.0 + k as f64 * tq, d);
    }
    let c = s.counters();
    assert_eq!(c.bad_increments, 3);
    assert_eq!(c.time_errors, 3);
    assert_eq!(c.gyro_filled, 1);
    assert_eq!(c.restarts, 1);
    assert_eq!(c.stars_rejected, 2);
    // After the restart the attitude was re-taken from the AS sample at 100.25 s.
    let mut after = 0;
    while let Some(e) = s.pop_estimate() {
        assert!(e.q_bi.is_finite() && (e.q_bi.norm() - 1.0).abs() < 1e-12);
        if e.t_s > 99.0 {
            after += 1;
        }
    }
    assert!(after > 0);
    assert_eq!(c.resets, 1);
}

#[test]
fn attitude_unknown_until_the_first_star_sample() {
    let c = SinsConfig::default();
    let mut s = Sins::new(&c).unwrap();
    let q0 = Quat([0.5, 0.5, 0.5, 0.5]);
    let tq = c.tq_s;
    for k in 1..=200 {
        let t = k as f64 * tq;
        if (t - 1.0).abs() < 1e-9 {
            s.push_star(1.0, q0, true);
        }
        s.push_gyro(t, [0.0; 3]);
    }
    s.flush();
    let first = s.pop_estimate().unwrap();
    assert!((first.t_s - 1.0).abs() < 1e-12 && first.corrected);
    assert!(q0.conj_mul(&first.q_bi).to_rotvec().iter().all(|x| x.abs() < 1e-15));
}

#[test]
fn real_time_mode_is_exact_on_constant_rate_with_zero_latency() {
    let mut c = base();
    c.mode = Mode::RealTime;
    let mut s = Sins::new(&c).unwrap();
    assert_eq!(s.latency_s(), 0.0);
    let mut count = 0;
    let w = [2e-3, 1e-3, -1e-3];
    let tq = c.tq_s;
    let mut max_delay: f64 = 0.0;
    for k in 1..=160 {
        let t = k as f64 * tq;
        s.push_gyro(t, [w[0] * tq, w[1] * tq, w[2] * tq]);
        while let Some(e) = s.pop_estimate() {
            // The estimate at t_0 (start of the first increment) can only come with the first sample.
            if e.t_s > 0.0 {
                max_delay = max_delay.max(t - e.t_s);
            }
            count += 1;
            let truth = Quat::from_rotvec([w[0] * e.t_s, w[1] * e.t_s, w[2] * e.t_s]);
            assert!(truth.conj_mul(&e.q_bi).to_rotvec().iter().all(|x| x.abs() < 1e-13));
        }
    }
    // Every estimate is emitted by the push of the sample at its own time; all of them (0..5 s at Tp).
    assert!(max_delay.abs() < 1e-12, "delay {max_delay}");
    assert_eq!(count, 21);
    // Smoothed: the half rate window (strapdown: at least the integration's own 5 increments of
    // look-ahead), plus two intervals for the paper's pasted cubic.
    let mut cs = base();
    cs.sg_window = 17;
    let s2 = Sins::new(&cs).unwrap();
    assert!((s2.latency_s() - 8.0 * tq).abs() < 1e-12);
    cs.sg_window = 5;
    assert!((Sins::new(&cs).unwrap().latency_s() - 5.0 * tq).abs() < 1e-12);
    cs.sg_window = 9;
    cs.integration = Integration::PastedCubic;
    let s3 = Sins::new(&cs).unwrap();
    assert!((s3.latency_s() - (4.0 * tq + 2.0 * cs.to_s)).abs() < 1e-12);
}

#[test]
fn covariance_recursion_converges_to_the_steady_state_kalman_gains() {
    let noise = NoiseModel::PAPER;
    let to = 0.25;
    let mut obs =
        Luenberger::new(noise, GainSchedule::Kalman, to, 5.0, 10.0 * RAD_PER_ARCSEC, 5.0 * RAD_PER_ARCSEC, [0.0; 3]);
    let mut g_prev = (f64::INFINITY, f64::INFINITY);
    for i in 0..400_000 {
        obs.predict();
        let g = obs.gains();
        if i > 10 {
            // Monotone from above after the first updates: the time constant grows with time.
            assert!(g.1 <= g_prev.1 * (1.0 + 1e-12));
        }
        g_prev = g;
        let _ = obs.correct([0.0; 3]);
    }
    let ((g1, g2), _) = steady_state(&noise, to, 2_000_000, 1e-13);
    obs.predict();
    let (k1, k2) = obs.gains();
    assert!((k1 / g1 - 1.0).abs() < 1e-6 && (k2 / g2 - 1.0).abs() < 1e-6, "{k1} {g1} {k2} {g2}");
    // Steady-state a-posteriori attitude σ vs the analytic bound √(σ_v σ_st √To) (DESIGN §7; valid
    // when the gyro term dominates the RRW one): within 15 %.
    let sig = obs.attitude_sigma_rad();
    let bound = noise.attitude_bound_rad(to);
    println!(
        "steady state: g1 {k1:.4e}, g2 {k2:.4e}/s, σ_att {:.4}″, bound {:.4}″",
        sig / RAD_PER_ARCSEC,
        bound / RAD_PER_ARCSEC
    );
    assert!((sig / bound - 1.0).abs() < 0.15);
    // Outage: the gains grow again.
    for _ in 0..240 {
        obs.predict();
    }
    assert!(obs.gains().0 > 2.0 * k1 && obs.gains().1 > k2);
}

#[test]
fn forecast_recovers_a_ramp_and_holds_a_noisy_constant() {
    let mut f = Forecast::new(20.0, 3.0);
    let slope = [1e-3, -2e-3, 0.0];
    let mut rng = 12345u64;
    let mut noise = || {
        rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e-4
    };
    for k in 0..200 {
        let t = k as f64 * 0.25;
        f.record(t, [0.1 + slope[0] * t + noise(), 0.2 + slope[1] * t + noise(), 0.3 + noise()], 1e-4);
    }
    f.begin(1e-4);
    let s = f.slope();
    // 80 samples over 20 s with ±1e-4 uniform noise: slope σ ≈ 1e-4/√(80·33) ≈ 2e-6 per s.
    assert!((s[0] - slope[0]).abs() < 2e-5 && (s[1] - slope[1]).abs() < 2e-5);
    assert_eq!(s[2], 0.0, "no significant trend on z: held");
    let b = f.predict(59.75 + 10.0).unwrap();
    let expect = 0.1 + slope[0] * 69.75;
    assert!((b[0] - expect).abs() < 2e-3);
    // With a large observer σ_b the change over the window is not significant: hold everything.
    let mut g = Forecast::new(20.0, 3.0);
    for k in 0..200 {
        let t = k as f64 * 0.25;
        g.record(t, [0.1 + slope[0] * t, 0.0, 0.0], 1.0);
    }
    g.begin(1.0);
    assert_eq!(g.slope(), [0.0; 3]);
    // Recording ends the forecast.
    g.record(60.0, [0.0; 3], 1.0);
    assert!(!g.is_active() && g.predict(61.0).is_none());
}

#[test]
fn forecast_ignores_the_start_up_transient() {
    // A converging estimate: b̂ = b(1 − e^{−t/5}) with its 1σ falling as 1/√t, recorded for 8 s, then
    // the AS stops. The trend of the transient must not be extrapolated (the bias is held).
    let b = 1e-5;
    let mut f = Forecast::new(20.0, 3.0);
    for k in 1..=32 {
        let t = k as f64 * 0.25;
        f.record(t, [b * (1.0 - (-t / 5.0).exp()), 0.0, 0.0], 5e-5 / t.sqrt());
    }
    let sigma_now = 5e-5 / 8f64.sqrt();
    f.begin(sigma_now);
    assert_eq!(f.slope(), [0.0; 3], "only records with σ ≤ 2σ_now count, and they span < half the window");
    // The same estimate after a long converged stretch: a real ramp is followed.
    let mut g = Forecast::new(20.0, 3.0);
    for k in 1..=200 {
        let t = k as f64 * 0.25;
        g.record(t, [1e-6 * t, 0.0, 0.0], 1e-8);
    }
    g.begin(1e-8);
    assert!((g.slope()[0] - 1e-6).abs() < 1e-9);
}

mod fuzz {
    use super::*;
    use proptest::prelude::*;

    fn weird() -> impl Strategy<Value = f64> {
        prop_oneof![
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(-f64::INFINITY),
            Just(0.0),
            Just(1e300),
            -1e-3..1e-3f64,
            -10.0..10.0f64,
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Arbitrary streams (bad numbers, time jumps back and forward, odd quaternions, both modes):
        /// no panic (debug build: also no arithmetic overflow), every estimate finite and unit.
        #[test]
        fn arbitrary_streams_never_panic(
            steps in proptest::collection::vec((0u8..10, weird(), weird(), weird(), weird()), 1..400),
            realtime in any::<bool>(),
            with_q0 in any::<bool>(),
        ) {
            let c = SinsConfig {
                mode: if realtime { Mode::RealTime } else { Mode::Smoothed },
                initial_quaternion: if with_q0 { Some(Quat::IDENTITY) } else { None },
                ..SinsConfig::default()
            };
            let mut s = Sins::new(&c).unwrap();
            let mut t = 0.0;
            for (kind, a, b, d, e) in steps {
                match kind {
                    0 => { let _ = s.push_gyro(a, [b, d, e]); }
                    1 => { t += 10.0; let _ = s.push_gyro(t, [b, d, e]); }
                    2 => { let _ = s.push_star(t, Quat([a, b, d, e]), true); }
                    3 => { let _ = s.push_star((t / 0.25).round() * 0.25, Quat::IDENTITY, a > 0.0); }
                    4 => { t -= 0.1; let _ = s.push_gyro(t, [1e-6; 3]); }
                    _ => { t += c.tq_s; let _ = s.push_gyro(t, [b * 1e-4, d * 1e-4, e * 1e-4]); }
                }
                while let Some(est) = s.pop_estimate() {
                    prop_assert!(est.q_bi.is_finite() && (est.q_bi.norm() - 1.0).abs() < 1e-9, "{est:?}");
                    prop_assert!(est.t_s.is_finite());
                }
            }
            s.flush();
            while let Some(est) = s.pop_estimate() {
                prop_assert!(est.q_bi.is_finite() && (est.q_bi.norm() - 1.0).abs() < 1e-9, "{est:?}");
            }
        }
    }

    /// The fuzzing budget of the structured streams: fixed cases and seed (reproducible in CI), no
    /// regression files.
    fn budget(cases: u32) -> ProptestConfig {
        ProptestConfig {
            cases,
            rng_seed: proptest::test_runner::RngSeed::Fixed(20_261_215),
            failure_persistence: None,
            ..ProptestConfig::default()
        }
    }

    /// One event of a stream: mostly regular increments (rate ≤ 6 °/s plus noise), and every fault
    /// the estimators meet — gaps, time jumps, non-finite and huge increments, spikes, flat tops,
    /// star samples good, bad, late, early, flipped, non-unit.
    #[derive(Clone, Debug)]
    enum Event {
        Gyro([f64; 3]),
        Gap(u8),
        Jump(f64),
        Bad(f64),
        Spike(f64),
        Flat(u8),
        Star { dt: f64, off: [f64; 3], flip: bool, scale: f64, valid: bool },
    }

    fn event() -> impl Strategy<Value = Event> {
        let small = -1e-3..1e-3f64;
        prop_oneof![
            8 => proptest::array::uniform3(small.clone()).prop_map(Event::Gyro),
            1 => (1u8..80).prop_map(Event::Gap),
            1 => prop_oneof![Just(-5.0), Just(1e6), -1.0..100.0f64].prop_map(Event::Jump),
            1 => weird().prop_map(Event::Bad),
            1 => prop_oneof![Just(1000.0), Just(-1e6), 10.0..500.0f64].prop_map(Event::Spike),
            1 => (1u8..40).prop_map(Event::Flat),
            3 => (
                prop_oneof![Just(0.0), -1.0..0.3f64],
                proptest::array::uniform3(prop_oneof![Just(0.0), -1e-4..1e-4f64, -3.0..3.0f64]),
                any::<bool>(),
                prop_oneof![4 => Just(1.0), 1 => weird()],
                any::<bool>(),
            )
                .prop_map(|(dt, off, flip, scale, valid)| Event::Star { dt, off, flip, scale, valid }),
        ]
    }

    fn finite3(v: [f64; 3]) -> bool {
        v.iter().all(|x| x.is_finite())
    }

    /// Bounded state: finite everywhere, unit attitude, a bias below 1 rad/s (the 0.5 rad increment
    /// limit over Tq is 16 rad/s; a bias beyond 1 rad/s is no gyro's), σ finite and ≥ 0.
    fn check_sins_estimate(e: &astrosins_core::sins::SinsEstimate) -> Result<(), TestCaseError> {
        prop_assert!(e.t_s.is_finite() && e.q_bi.is_finite() && (e.q_bi.norm() - 1.0).abs() < 1e-9, "{e:?}");
        prop_assert!(finite3(e.omega_b_rad_s) && finite3(e.bias_rad_s), "{e:?}");
        prop_assert!(e.bias_rad_s.iter().all(|b| b.abs() < 1.0), "{e:?}");
        prop_assert!(e.attitude_sigma_rad.is_finite() && e.attitude_sigma_rad >= 0.0, "{e:?}");
        prop_assert!(e.bias_sigma_rad_s.is_finite() && e.bias_sigma_rad_s >= 0.0, "{e:?}");
        Ok(())
    }

    proptest! {
        #![proptest_config(budget(64))]
        /// Structured fault streams into the SINS, both integrations, both modes, both covariance
        /// models, with and without a rate limit: no panic, every estimate finite and bounded, the
        /// counters consistent with what was pushed.
        #[test]
        fn fault_streams_keep_the_sins_bounded(
            events in proptest::collection::vec(event(), 1..600),
            realtime in any::<bool>(),
            cubic in any::<bool>(),
            coupled in any::<bool>(),
            limit in any::<bool>(),
            with_q0 in any::<bool>(),
        ) {
            use astrosins_core::correct::luenberger::CovarianceModel;
            let c = SinsConfig {
                mode: if realtime { Mode::RealTime } else { Mode::Smoothed },
                // The pasted cubic runs in smoothed mode only.
                integration: if cubic && !realtime { Integration::PastedCubic } else { Integration::Strapdown },
                covariance: if coupled { CovarianceModel::Coupled } else { CovarianceModel::PerAxis },
                gyro_rate_limit_rad_s: if limit { 2.0 * astrosins_core::math::RAD_PER_DEG } else { f64::INFINITY },
                initial_quaternion: if with_q0 { Some(Quat::IDENTITY) } else { None },
                ..SinsConfig::default()
            };
            let mut s = Sins::new(&c).unwrap();
            let tq = c.tq_s;
            let (mut t, mut truth, mut last) = (0.0, Quat::IDENTITY, [1e-4, -2e-4, 5e-5]);
            let mut pushes = 0u64;
            for ev in events {
                match ev {
                    Event::Gyro(d) => {
                        t += tq;
                        last = [1e-4 + d[0] * 0.1, -2e-4 + d[1] * 0.1, 5e-5 + d[2] * 0.1];
                        truth = truth.mul(&Quat::from_rotvec(last));
                        let _ = s.push_gyro(t, last);
                        pushes += 1;
                    }
                    Event::Gap(n) => t += f64::from(n) * tq,
                    Event::Jump(dt) => { t += dt; let _ = s.push_gyro(t, last); pushes += 1; }
                    Event::Bad(x) => { t += tq; let _ = s.push_gyro(t, [x, last[1], last[2]]); pushes += 1; }
                    Event::Spike(k) => { t += tq; let _ = s.push_gyro(t, [last[0] * k, last[1], last[2]]); pushes += 1; }
                    Event::Flat(n) => {
                        for _ in 0..n {
                            t += tq;
                            let _ = s.push_gyro(t, [0.0015, last[1], last[2]]);
                            pushes += 1;
                        }
                    }
                    Event::Star { dt, off, flip, scale, valid } => {
                        let q = truth.mul(&Quat::from_rotvec(off));
                        let q = Quat(q.0.map(|x| x * scale * if flip { -1.0 } else { 1.0 }));
                        let _ = s.push_star(t + dt, q, valid);
                    }
                }
                while let Some(e) = s.pop_estimate() {
                    check_sins_estimate(&e)?;
                }
                prop_assert!(finite3(s.bias_rad_s()));
            }
            s.flush();
            while let Some(e) = s.pop_estimate() {
                check_sins_estimate(&e)?;
            }
            let k = s.counters();
            prop_assert!(k.gyro_samples + k.time_errors + k.gyro_dropped <= pushes, "{k:?} of {pushes}");
        }
    }

    proptest! {
        #![proptest_config(budget(64))]
        /// The same streams into the MEKF (propagate, update, bridge_gap, re-initialisation, both
        /// strapdown algorithms, with and without the rate gate and a rate limit): no panic, a finite
        /// unit attitude, a finite symmetric covariance with a non-negative diagonal, a bias below
        /// 1 rad/s.
        #[test]
        fn fault_streams_keep_the_mekf_bounded(
            events in proptest::collection::vec(event(), 1..600),
            two_sample in any::<bool>(),
            gated in any::<bool>(),
            limit in any::<bool>(),
            tag in prop_oneof![Just(0.0), 0.0..0.01f64],
        ) {
            use astrosins_core::correct::mekf::{Mekf, MekfConfig};
            use astrosins_core::integrate::strapdown::Algorithm;
            let c = MekfConfig {
                integration: if two_sample { Algorithm::TwoSample } else { Algorithm::Causal },
                max_update_rate_rad_s: if gated { 0.5 * astrosins_core::math::RAD_PER_DEG } else { f64::INFINITY },
                gyro_rate_limit_rad_s: if limit { 2.0 * astrosins_core::math::RAD_PER_DEG } else { f64::INFINITY },
                star_time_sigma_s: tag,
                ..MekfConfig::paper_default()
            };
            let mut f = Mekf::new(&c).unwrap();
            let mut truth = Quat::IDENTITY;
            let mut last = [1e-4, -2e-4, 5e-5];
            for ev in events {
                match ev {
                    Event::Gyro(d) => {
                        last = [1e-4 + d[0] * 0.1, -2e-4 + d[1] * 0.1, 5e-5 + d[2] * 0.1];
                        truth = truth.mul(&Quat::from_rotvec(last));
                        let _ = f.propagate(last);
                    }
                    Event::Gap(n) => f.bridge_gap(u64::from(n)),
                    Event::Jump(dt) => f.bridge_gap(if dt > 0.0 { (dt * 32.0) as u64 } else { 0 }),
                    Event::Bad(x) => { let _ = f.propagate([x, last[1], last[2]]); }
                    Event::Spike(k) => { let _ = f.propagate([last[0] * k, last[1], last[2]]); }
                    Event::Flat(n) => for _ in 0..n { let _ = f.propagate([0.0015, last[1], last[2]]); },
                    Event::Star { off, flip, scale, valid, .. } => {
                        let q = truth.mul(&Quat::from_rotvec(off));
                        let q = Quat(q.0.map(|x| x * scale * if flip { -1.0 } else { 1.0 }));
                        if valid { let _ = f.update_default(&q); } else { let _ = f.initialize(&q); }
                    }
                }
                let st = f.state();
                prop_assert!(st.q_bi.is_finite() && (st.q_bi.norm() - 1.0).abs() < 1e-9, "{st:?}");
                prop_assert!(finite3(st.bias_rad_s) && st.bias_rad_s.iter().all(|b| b.abs() < 1.0), "{st:?}");
                prop_assert!(finite3(st.omega_b_rad_s), "{st:?}");
                for i in 0..6 {
                    prop_assert!(st.p[i][i].is_finite() && st.p[i][i] >= 0.0, "P[{i}][{i}] {st:?}");
                    for j in 0..6 {
                        let (a, b) = (st.p[i][j], st.p[j][i]);
                        prop_assert!(a.is_finite() && (a - b).abs() <= 1e-9 * (a.abs() + b.abs() + 1e-30), "P {st:?}");
                    }
                }
            }
        }
    }
}

#[test]
fn the_estimator_state_is_a_fixed_size_below_64_kib() {
    // Everything (SG rows, rings, queues, forecast history) lives inline: no heap. Budget for an
    // onboard computer: 64 KiB.
    let size = core::mem::size_of::<Sins>();
    println!("size_of::<Sins>() = {size} bytes");
    assert!(size < 64 * 1024, "{size}");
}

#[test]
fn double_pole_gains_refuse_bad_input_and_decay_as_a_double_pole() {
    use astrosins_core::correct::luenberger::double_pole_gains;
    for (tau, to) in [(0.0, 0.25), (10.0, 0.0), (f64::NAN, 0.25), (10.0, f64::INFINITY), (-1.0, 0.25)] {
        assert!(double_pole_gains(tau, to).is_none(), "τ = {tau}, To = {to}");
    }
    // The error loop after each correction, x⁺ ← (1 − g1)(x⁺ + To β⁺), β⁺ ← β⁺ − g2 (x⁺ + To β⁺), from a
    // unit bias error: a critically damped response is (a + b k) p^k, so the second difference of
    // β_k / p^k vanishes (to rounding of the ≈ 1 values over 400 steps).
    let (tau, to) = (10.0, 0.25);
    let (g1, g2) = double_pole_gains(tau, to).unwrap();
    let p = (-to / tau).exp();
    let (mut x, mut beta) = (0.0f64, 1.0f64);
    let mut scaled = Vec::new();
    for k in 0..400 {
        let pre = x + to * beta;
        beta -= g2 * pre;
        x = (1.0 - g1) * pre;
        scaled.push(beta / p.powi(k + 1));
    }
    for w in scaled.windows(3) {
        assert!((w[0] - 2.0 * w[1] + w[2]).abs() < 1e-12, "{w:?}");
    }
}
