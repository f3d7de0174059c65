//! Profile checks: a flight-test profile like the simulated UAV's (release, +2.5 g pull-up,
//! -1 g push-over: limits reached, nothing exceeded) and an exceedance profile (the episode
//! found with the right peak). The cross-crate test feeds the real simulated UAV's samples to
//! the same functions (`morphwing_loads::analyze` + `morphwing_loads::profile`).

use morphwing_loads::{EventKind, Limits, LoadAnalysis, LoadSample, WingState, analyze, profile};

const RATE_HZ: f64 = 50.0;

/// A raised-cosine excursion from 1 g to `peak` and back over `len_s`, starting at `t0`.
fn excursion(t: f64, t0: f64, len_s: f64, peak: f64) -> Option<f64> {
    let x = (t - t0) / len_s;
    (0.0..=1.0)
        .contains(&x)
        .then(|| 1.0 + (peak - 1.0) * 0.5 * (1.0 - (2.0 * std::f64::consts::PI * x).cos()))
}

/// 40 s: cruise at 1 g, a +`pos` pull-up at 10 s and a `neg` push-over at 25 s (each 2 s
/// long, the peak on a sample), airspeed 14..22 m/s.
fn profile_samples(pos: f64, neg: f64) -> Vec<LoadSample> {
    (0..(40.0 * RATE_HZ) as usize)
        .map(|i| {
            let t = i as f64 / RATE_HZ;
            let n = excursion(t, 10.0, 2.0, pos)
                .or_else(|| excursion(t, 25.0, 2.0, neg))
                .unwrap_or(1.0);
            LoadSample {
                t_s: t,
                n_z_raw: n,
                airspeed_mps: Some(18.0 + 4.0 * (t / 40.0 * 6.3).sin()),
            }
        })
        .collect()
}

#[test]
fn uav_sim_like_profile_reaches_the_limits_without_exceeding() {
    let r = analyze(Limits::paper(), profile_samples(2.5, -1.0)).unwrap();
    let s = r.summary();
    assert!((s.n_max.unwrap() - 2.5).abs() < 1e-12, "{:?}", s.n_max);
    assert!((s.n_min.unwrap() + 1.0).abs() < 1e-12, "{:?}", s.n_min);
    assert_eq!(s.t_n_max_s, Some(11.0));
    assert_eq!(s.t_n_min_s, Some(26.0));
    profile::check_limits_reached_not_exceeded(&s, 0.01).unwrap();
    // Warnings, yes (2.5 > 2.25 and -1 < -0.9): one per side.
    assert_eq!(s.events_by_kind["WARNING"], 2);
    assert_eq!(s.events_by_kind["LIMIT_EXCEEDED"], 0);
}

#[test]
fn the_check_fails_when_the_profile_falls_short_or_exceeds() {
    let short = analyze(Limits::paper(), profile_samples(2.2, -0.8)).unwrap();
    let why = profile::check_limits_reached_not_exceeded(&short.summary(), 0.05).unwrap_err();
    assert_eq!(why.len(), 2, "{why:?}");
    let over = analyze(Limits::paper(), profile_samples(2.6, -1.0)).unwrap();
    let why = profile::check_limits_reached_not_exceeded(&over.summary(), 0.05).unwrap_err();
    assert!(why.iter().any(|w| w.contains("LIMIT_EXCEEDED")), "{why:?}");
}

#[test]
fn exceedance_profile_finds_the_event_with_its_peak() {
    let r = analyze(Limits::paper(), profile_samples(3.1, -1.0)).unwrap();
    let s = r.summary();
    let e = profile::check_exceedance(&s, EventKind::LimitExceeded, 3.1, 1e-9).unwrap();
    assert_eq!(e.peak_time_s, 11.0);
    // By hand: 1 + 2.1 x 0.5 (1 - cos 2 pi x) > 2.5 for cos 2 pi x < -3/7, i.e.
    // x in (0.32049, 0.67951): t in (10.64098, 11.35902); first and last samples beyond at 50 Hz:
    // 10.66 and 11.34, so the episode runs 10.66 .. 11.36 (first sample back within).
    let x0 = (-3.0f64 / 7.0).acos() / (2.0 * std::f64::consts::PI);
    assert!((10.0 + 2.0 * x0 - 10.640_98).abs() < 1e-5);
    assert!((e.start_s - 10.66).abs() < 1e-9, "{}", e.start_s);
    assert!((e.end_s - 11.36).abs() < 1e-9, "{}", e.end_s);
    assert!(profile::check_exceedance(&s, EventKind::LimitExceeded, 3.5, 0.05).is_err());
    assert!(profile::check_exceedance(&s, EventKind::UltimateExceeded, 3.1, 0.05).is_err());
}

#[test]
fn release_in_a_push_over_is_not_critical_but_a_late_lock_is() {
    // Release at 5 s in a ~0 g push-over; the units lock at 5.3 s; the pull-out reaches 0.5 g
    // at 5.5 s. A second run locks late (6 s), after the pull-out loaded the wing.
    let run = |lock_at: f64| {
        let mut a = LoadAnalysis::new(Limits::paper());
        a.set_wing_state(
            0.0,
            WingState {
                released: false,
                all_locked: false,
            },
        );
        for i in 0..(10.0 * RATE_HZ) as usize {
            let t = i as f64 / RATE_HZ;
            if t >= 5.0 {
                a.set_wing_state(
                    t,
                    WingState {
                        released: true,
                        all_locked: t >= lock_at,
                    },
                );
            }
            // Carried at 1 g, push-over to 0.05 g from 4.5 s, pull-out from 5.3 s to 1 g at 6 s.
            let n = if t < 4.5 {
                1.0
            } else if t < 5.3 {
                0.05
            } else if t < 6.0 {
                0.05 + 0.95 * (t - 5.3) / 0.7
            } else {
                1.0
            };
            a.push(LoadSample {
                t_s: t,
                n_z_raw: n,
                airspeed_mps: Some(16.0),
            })
            .unwrap();
        }
        a.finish(10.0);
        a.into_report().summary()
    };
    let ok = run(5.3);
    assert_eq!(ok.events_by_kind["CRITICAL"], 0);
    assert_eq!(ok.samples_released_unlocked, 15); // 5.00 .. 5.28 s at 50 Hz
    let late = run(6.0);
    assert_eq!(late.events_by_kind["CRITICAL"], 1);
    let c = late
        .events
        .iter()
        .find(|e| e.kind == EventKind::Critical)
        .unwrap();
    // |n| > 0.5 from 0.05 + 0.95 (t - 5.3) / 0.7 > 0.5: t > 5.6316 -> first sample 5.64;
    // ends at the first sample with every unit locked, 6.00.
    assert!(
        (c.start_s - 5.64).abs() < 1e-9 && (c.end_s - 6.0).abs() < 1e-9,
        "{c:?}"
    );
    assert_eq!(c.wing_locked, Some(false));
}
