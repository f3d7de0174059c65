//! Hand-computed cases of the streaming monitor: episode start/end/duration/peak, margins,
//! warnings, ultimate, the not-locked CRITICAL case, filters, errors. Sample times are binary
//! fractions (multiples of 1/8 s) so every expected time and duration is exact.

use morphwing_loads::{
    EventKind, FilterSpec, Limits, LoadAnalysis, LoadMonitor, LoadSample, MarginKind, Status,
    WingState,
};

const DT: f64 = 0.125;

fn s(t_s: f64, n: f64) -> LoadSample {
    LoadSample {
        t_s,
        n_z_raw: n,
        airspeed_mps: None,
    }
}

/// Pushes `ns` at t = i x DT; returns every event message in order.
fn run(m: &mut LoadMonitor, ns: &[f64]) -> Vec<morphwing_loads::Event> {
    let mut out = Vec::new();
    for (i, &n) in ns.iter().enumerate() {
        out.extend(m.push(s(i as f64 * DT, n)).unwrap().events);
    }
    out
}

#[test]
fn positive_limit_exceedance_by_hand() {
    let mut m = LoadMonitor::new(Limits::paper());
    // t:      0    .125  .25  .375  .5   .625  .75  .875  1.0
    let ns = [1.0, 2.0, 2.3, 2.6, 2.9, 2.7, 2.4, 2.0, 1.0];
    let statuses: Vec<Status> = ns
        .iter()
        .enumerate()
        .map(|(i, &n)| {
            let mut probe = LoadMonitor::new(Limits::paper());
            probe.push(s(i as f64, n)).unwrap().status
        })
        .collect();
    use Status::*;
    assert_eq!(
        statuses,
        [
            Ok,
            Ok,
            Warning,
            LimitExceeded,
            LimitExceeded,
            LimitExceeded,
            Warning,
            Ok,
            Ok
        ]
    );
    let ev = run(&mut m, &ns);
    // Messages: open WARNING (t .25), open LIMIT (.375), close LIMIT (.75), close WARNING (.875).
    let summary: Vec<(EventKind, bool, f64)> = ev
        .iter()
        .map(|e| (e.kind, e.in_progress, e.end_s))
        .collect();
    assert_eq!(
        summary,
        [
            (EventKind::Warning, true, 0.25),
            (EventKind::LimitExceeded, true, 0.375),
            (EventKind::LimitExceeded, false, 0.75),
            (EventKind::Warning, false, 0.875),
        ]
    );
    let lim = &ev[2];
    assert_eq!(lim.id, ev[1].id);
    assert_eq!(lim.start_s, 0.375); // first sample beyond +2.5
    assert_eq!(lim.end_s, 0.75); // first sample back within
    assert_eq!(lim.duration_s, 0.375);
    assert_eq!(lim.peak_n_z, 2.9);
    assert_eq!(lim.peak_time_s, 0.5);
    assert_eq!(lim.limit_g, 2.5);
    assert_eq!(lim.samples, 3);
    assert_eq!(lim.wing_locked, None);
    assert!(!lim.truncated);
    let warn = &ev[3];
    assert_eq!(warn.start_s, 0.25);
    assert_eq!(warn.end_s, 0.875);
    assert_eq!(warn.duration_s, 0.625);
    assert_eq!(warn.peak_n_z, 2.9);
    assert_eq!(warn.limit_g, 2.25);
    assert!(lim.description.contains("LIMIT_EXCEEDED") && lim.description.contains("+2.900"));
    // The opening message is "in progress": end = start, duration 0.
    assert_eq!(ev[1].end_s, ev[1].start_s);
    assert_eq!(ev[1].duration_s, 0.0);
    assert!(m.finish(1.0).is_empty());
}

#[test]
fn exactly_at_the_limit_is_not_an_exceedance() {
    let mut m = LoadMonitor::new(Limits::paper());
    let ev = run(&mut m, &[1.0, 2.5, 2.5, 1.0, -1.0, 0.0]);
    assert!(ev.iter().all(|e| e.kind == EventKind::Warning));
    assert_eq!(ev.iter().filter(|e| !e.in_progress).count(), 2); // +2.25 and -0.9 warnings
}

#[test]
fn ultimate_exceedance_by_hand() {
    let mut m = LoadMonitor::new(Limits::paper());
    // t:  0   .125 .25  .375 .5   .625
    let ev = run(&mut m, &[1.0, 3.0, 4.0, 3.9, 3.5, 1.0]);
    let closed: Vec<_> = ev.iter().filter(|e| !e.in_progress).collect();
    let ult = closed
        .iter()
        .find(|e| e.kind == EventKind::UltimateExceeded)
        .unwrap();
    assert_eq!((ult.start_s, ult.end_s, ult.duration_s), (0.25, 0.5, 0.25));
    assert_eq!(
        (ult.peak_n_z, ult.peak_time_s, ult.limit_g),
        (4.0, 0.25, 3.75)
    );
    let lim = closed
        .iter()
        .find(|e| e.kind == EventKind::LimitExceeded)
        .unwrap();
    assert_eq!((lim.start_s, lim.end_s), (0.125, 0.625));
    assert_eq!(closed.len(), 3);
}

#[test]
fn negative_side_by_hand() {
    let mut m = LoadMonitor::new(Limits::paper());
    // t:  0    .125  .25   .375  .5    .625  .75
    let ev = run(&mut m, &[1.0, -0.5, -0.95, -1.2, -1.6, -0.8, 0.5]);
    let closed: Vec<_> = ev.iter().filter(|e| !e.in_progress).collect();
    let get = |k| closed.iter().find(|e| e.kind == k).unwrap();
    let w = get(EventKind::Warning);
    assert_eq!((w.start_s, w.end_s, w.limit_g), (0.25, 0.625, -0.9));
    let l = get(EventKind::LimitExceeded);
    assert_eq!(
        (l.start_s, l.end_s, l.duration_s, l.limit_g),
        (0.375, 0.625, 0.25, -1.0)
    );
    let u = get(EventKind::UltimateExceeded);
    assert_eq!((u.start_s, u.end_s, u.limit_g), (0.5, 0.625, -1.5));
    for e in [w, l, u] {
        assert_eq!((e.peak_n_z, e.peak_time_s), (-1.6, 0.5));
    }
}

#[test]
fn jump_from_positive_to_negative_closes_then_opens() {
    let mut m = LoadMonitor::new(Limits::paper());
    m.push(s(0.0, 2.7)).unwrap();
    let e = m.push(s(DT, -1.2)).unwrap();
    let kinds: Vec<(EventKind, bool, f64)> = e
        .events
        .iter()
        .map(|e| (e.kind, e.in_progress, e.limit_g))
        .collect();
    assert_eq!(
        kinds,
        [
            (EventKind::Warning, false, 2.25),
            (EventKind::LimitExceeded, false, 2.5),
            (EventKind::Warning, true, -0.9),
            (EventKind::LimitExceeded, true, -1.0),
        ]
    );
}

#[test]
fn margins_in_the_evaluation_by_hand() {
    let mut m = LoadMonitor::new(Limits::paper());
    let e = m.push(s(0.0, 2.5)).unwrap();
    assert_eq!(e.limit_positive, 2.5);
    assert_eq!(e.limit_negative, -1.0);
    assert_eq!(e.ultimate_positive, 3.75);
    assert_eq!(e.ultimate_negative, -1.5);
    // n_ref = 1.9: stress 2.5 x 10.356 / 1.9 MPa, deflection 2.5 x 1.47 / 1.9 mm.
    assert!((e.skeleton_stress - 13.626_316e6).abs() < 1.0);
    assert_eq!(e.skeleton_allowable, 60e6);
    assert!((e.skin_deflection - 2.5 * 1.47e-3 / 1.9).abs() < 1e-15);
    assert!((e.skin_deflection_allowable - 2e-3).abs() < 1e-18);
    assert_eq!(e.margin_of_safety_load, 0.0);
    // 60 / (13.626316 x 1.5) - 1 = 1.935496; 2 / 1.934211 - 1 = 0.034014.
    assert!((e.margin_of_safety_skeleton - 1.935_496).abs() < 1e-6);
    assert!((e.margin_of_safety_skin - 0.034_014).abs() < 1e-6);
    assert_eq!(e.margin_of_safety, e.margin_of_safety_load);
    assert_eq!(e.margin_governing, MarginKind::Load);
    // 1 g: skeleton 60 / (10.356 / 1.9 x 1.5) - 1 = 6.338741, skin 2 / (1.47 / 1.9) - 1 =
    // 1.585034, load 2.5 / 1 - 1 = 1.5: the load margin governs.
    let e = m.push(s(DT, 1.0)).unwrap();
    assert!((e.margin_of_safety_skeleton - 6.338_741).abs() < 1e-6);
    assert!((e.margin_of_safety_skin - 1.585_034).abs() < 1e-6);
    assert_eq!(e.margin_of_safety_load, 1.5);
    assert_eq!(e.margin_governing, MarginKind::Load);
    // -0.5 g: load -1 / -0.5 - 1 = 1.
    let e = m.push(s(2.0 * DT, -0.5)).unwrap();
    assert_eq!(e.margin_of_safety_load, 1.0);
}

#[test]
fn critical_when_loaded_while_released_and_not_locked() {
    let mut m = LoadMonitor::new(Limits::paper());
    m.set_wing_state(
        0.0,
        WingState {
            released: true,
            all_locked: false,
        },
    );
    // The push-over after release: ~0 g, then the pull-out loads the wing before the lock.
    // t:  0    .125 .25  .375 .5
    let mut ev = run(&mut m, &[0.1, 0.3, 0.6, 0.8, 0.4]);
    // Load again, still unlocked, then the lock engages while loaded.
    ev.extend(m.push(s(0.625, 0.7)).unwrap().events);
    m.set_wing_state(
        0.7,
        WingState {
            released: true,
            all_locked: true,
        },
    );
    ev.extend(m.push(s(0.75, 0.9)).unwrap().events);
    ev.extend(m.push(s(0.875, 1.0)).unwrap().events);
    let crit: Vec<_> = ev
        .iter()
        .filter(|e| e.kind == EventKind::Critical && !e.in_progress)
        .collect();
    assert_eq!(crit.len(), 2, "{ev:#?}");
    assert_eq!(
        (crit[0].start_s, crit[0].end_s, crit[0].duration_s),
        (0.25, 0.5, 0.25)
    );
    assert_eq!((crit[0].peak_n_z, crit[0].peak_time_s), (0.8, 0.375));
    assert_eq!(crit[0].limit_g, 0.5);
    assert_eq!(crit[0].wing_locked, Some(false));
    assert!(crit[0].description.contains("NOT locked"));
    // Second episode: from 0.625 to the first sample after the lock engaged.
    assert_eq!((crit[1].start_s, crit[1].end_s), (0.625, 0.75));
    // Each announced when it began.
    let opened: Vec<f64> = ev
        .iter()
        .filter(|e| e.kind == EventKind::Critical && e.in_progress)
        .map(|e| e.start_s)
        .collect();
    assert_eq!(opened, [0.25, 0.625]);
    // Pushed in the other direction (negative load) the threshold carries the sign.
    let mut m = LoadMonitor::new(Limits::paper());
    m.set_wing_state(
        0.0,
        WingState {
            released: true,
            all_locked: false,
        },
    );
    let ev = run(&mut m, &[0.0, -0.7, 0.0]);
    assert_eq!(
        ev.last().map(|e| (e.limit_g, e.peak_n_z)),
        Some((-0.5, -0.7))
    );
}

#[test]
fn stowed_or_unknown_wing_is_never_critical() {
    for state in [
        Some(WingState {
            released: false,
            all_locked: false,
        }),
        Some(WingState {
            released: true,
            all_locked: true,
        }),
        None,
    ] {
        let mut m = LoadMonitor::new(Limits::paper());
        if let Some(w) = state {
            m.set_wing_state(0.0, w);
        }
        let ev = run(&mut m, &[1.0, 2.0, 1.0]);
        assert!(
            ev.iter().all(|e| e.kind != EventKind::Critical),
            "{state:?}"
        );
        let e = m.push(s(1.0, 1.0)).unwrap();
        assert_eq!(e.wing_locked, state.map(|w| w.all_locked));
    }
}

#[test]
fn wing_locked_of_an_episode_covers_every_sample() {
    let mut m = LoadMonitor::new(Limits::paper());
    m.set_wing_state(
        0.0,
        WingState {
            released: true,
            all_locked: true,
        },
    );
    m.push(s(0.0, 2.7)).unwrap();
    m.set_wing_state(
        0.1,
        WingState {
            released: true,
            all_locked: false,
        },
    );
    m.push(s(DT, 2.8)).unwrap();
    m.set_wing_state(
        0.2,
        WingState {
            released: true,
            all_locked: true,
        },
    );
    let e = m.push(s(2.0 * DT, 1.0)).unwrap();
    let lim = e
        .events
        .iter()
        .find(|e| e.kind == EventKind::LimitExceeded)
        .unwrap();
    assert_eq!(lim.wing_locked, Some(false));
}

#[test]
fn finish_closes_open_episodes_at_the_end_of_data() {
    let mut m = LoadMonitor::new(Limits::paper());
    run(&mut m, &[1.0, 2.6, 2.8]);
    let ev = m.finish(0.5);
    assert_eq!(ev.len(), 2);
    for e in &ev {
        assert!(!e.in_progress && e.truncated);
        assert_eq!(e.end_s, 0.5);
        assert_eq!(e.peak_n_z, 2.8);
    }
    let lim = ev
        .iter()
        .find(|e| e.kind == EventKind::LimitExceeded)
        .unwrap();
    assert_eq!((lim.start_s, lim.duration_s), (0.125, 0.375));
    // An end before the last sample is taken as the last sample.
    let mut m = LoadMonitor::new(Limits::paper());
    run(&mut m, &[2.6, 2.6]);
    assert!(m.finish(f64::NAN).iter().all(|e| e.end_s == DT));
}

#[test]
fn hysteresis_merges_chatter_when_configured() {
    let ns = [1.0, 2.6, 2.45, 2.6, 2.45, 2.3, 1.0];
    let count = |l: Limits| {
        let mut m = LoadMonitor::new(l);
        run(&mut m, &ns)
            .iter()
            .filter(|e| e.kind == EventKind::LimitExceeded && !e.in_progress)
            .map(|e| (e.start_s, e.end_s))
            .collect::<Vec<_>>()
    };
    // Default (off): two LIMIT episodes.
    assert_eq!(count(Limits::paper()), [(0.125, 0.25), (0.375, 0.5)]);
    let mut l = Limits::paper();
    l.monitor.hysteresis_g = 0.1; // ends at or below 2.4
    l.validate().unwrap();
    assert_eq!(count(l), [(0.125, 0.625)]);
}

#[test]
fn minimum_duration_when_configured() {
    let mut l = Limits::paper();
    l.monitor.min_duration_s = 0.25;
    let mut m = LoadMonitor::new(l);
    // One-sample spike at .125 (dropped), then 2.6 from .5 to .875 (lasts .375).
    let mut ev = Vec::new();
    for (i, n) in [1.0, 2.6, 1.0, 1.0, 2.6, 2.6, 2.6, 1.0].iter().enumerate() {
        let e = m.push(s(i as f64 * DT, *n)).unwrap();
        for x in &e.events {
            ev.push((x.kind, x.in_progress, e.t_s, x.start_s));
        }
    }
    let lim: Vec<_> = ev
        .iter()
        .filter(|e| e.0 == EventKind::LimitExceeded)
        .collect();
    // Announced at .75 (lasted .25), with start .5; closed at .875.
    assert_eq!(
        lim,
        [
            &(EventKind::LimitExceeded, true, 0.75, 0.5),
            &(EventKind::LimitExceeded, false, 0.875, 0.5)
        ]
    );
}

#[test]
fn bad_samples_are_rejected_and_change_nothing() {
    let mut m = LoadMonitor::new(Limits::paper());
    m.push(s(0.0, 2.7)).unwrap();
    m.push(s(DT, 2.9)).unwrap();
    let e = m.push(s(0.0625, 1.0)).unwrap_err().to_string();
    assert!(
        e.contains("sample 2") && e.contains("t_s") && e.contains("backwards"),
        "{e}"
    );
    let e = m.push(s(0.25, f64::NAN)).unwrap_err().to_string();
    assert!(e.contains("n_z_raw"), "{e}");
    let e = m
        .push(LoadSample {
            t_s: 0.25,
            n_z_raw: 1.0,
            airspeed_mps: Some(f64::INFINITY),
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("airspeed_mps"), "{e}");
    // The open episode survived, with its peak.
    let e = m.push(s(0.25, 1.0)).unwrap();
    let lim = e
        .events
        .iter()
        .find(|e| e.kind == EventKind::LimitExceeded)
        .unwrap();
    assert_eq!((lim.start_s, lim.end_s, lim.peak_n_z), (0.0, 0.25, 2.9));
}

#[test]
fn lowpass_filter_in_the_monitor_by_hand() {
    // Step 1 g -> 3 g at t = 0 (ramped over the 1 ms before), low-pass 1 Hz: n_z at t is
    // 3 - 2 (1 - y0) e^{-t/tau} with y0 the fraction reached over the ramp.
    let fc = 1.0;
    let tau = 1.0 / (2.0 * std::f64::consts::PI * fc);
    let h = 1e-3;
    let mut m = LoadMonitor::with_filter(Limits::paper(), FilterSpec::LowPass { cutoff_hz: fc });
    m.push(s(-h, 1.0)).unwrap();
    let y0 = 1.0 - (tau / h) * (1.0 - (-h / tau).exp());
    let mut first_limit = None;
    for i in 0..=400 {
        let t = i as f64 * 0.0025;
        let e = m.push(s(t, 3.0)).unwrap();
        let want = 1.0 + 2.0 * (1.0 - (1.0 - y0) * (-t / tau).exp());
        assert!((e.n_z - want).abs() < 1e-12, "t {t}: {} vs {want}", e.n_z);
        assert_eq!(e.n_z_raw, 3.0);
        if first_limit.is_none() && e.status >= Status::LimitExceeded {
            first_limit = Some(t);
        }
    }
    // Filtered n crosses 2.5 at t = -tau ln(0.25 / (1 - y0)) = 0.2202 s: first sample after.
    let t_cross = -tau * (0.25 / (1.0 - y0)).ln();
    let first = first_limit.unwrap();
    assert!(
        first >= t_cross && first - t_cross < 0.0025,
        "{first} vs {t_cross}"
    );
    // --filter none gives the raw value.
    let mut m = LoadMonitor::with_filter(Limits::paper(), FilterSpec::None);
    assert_eq!(m.push(s(0.0, 2.71)).unwrap().n_z, 2.71);
}

#[test]
fn airspeed_is_held_while_fresh() {
    let mut m = LoadMonitor::new(Limits::paper());
    m.set_airspeed(0.0, 18.0);
    assert_eq!(m.push(s(0.5, 1.0)).unwrap().airspeed_mps, Some(18.0));
    assert_eq!(m.push(s(1.0, 1.0)).unwrap().airspeed_mps, Some(18.0));
    assert_eq!(m.push(s(1.125, 1.0)).unwrap().airspeed_mps, None); // older than 1 s
    let own = LoadSample {
        t_s: 1.25,
        n_z_raw: 1.0,
        airspeed_mps: Some(20.0),
    };
    assert_eq!(m.push(own).unwrap().airspeed_mps, Some(20.0));
}

#[test]
fn report_counts_and_extremes_by_hand() {
    let mut a = LoadAnalysis::new(Limits::paper());
    let ns = [1.0, 2.0, 2.3, 2.6, 2.9, 2.7, 2.4, 2.0, 1.0, -0.5, -1.2, 0.0];
    for (i, n) in ns.iter().enumerate() {
        a.push(LoadSample {
            t_s: 10.0 + i as f64 * DT,
            n_z_raw: *n,
            airspeed_mps: Some(20.0),
        })
        .unwrap();
    }
    a.finish(12.0);
    let sum = a.report().summary();
    assert_eq!(sum.samples, 12);
    assert_eq!(sum.duration_s, 11.0 * DT);
    assert_eq!((sum.n_max, sum.t_n_max_s), (Some(2.9), Some(10.5)));
    assert_eq!((sum.n_min, sum.t_n_min_s), (Some(-1.2), Some(11.25)));
    assert_eq!(sum.counts_by_status["OK"], 6);
    assert_eq!(sum.counts_by_status["WARNING"], 2);
    assert_eq!(sum.counts_by_status["LIMIT_EXCEEDED"], 4);
    assert_eq!(sum.events_by_kind["WARNING"], 2);
    assert_eq!(sum.events_by_kind["LIMIT_EXCEEDED"], 2);
    assert_eq!(sum.events.len(), 4);
    // The smallest margin: load at -1.2 g, -1 / -1.2 - 1 = -0.166667 (skin at 2.9 g is
    // 2 / (2.9 x 1.47 / 1.9) - 1 = -0.108625, load at 2.9 g 2.5 / 2.9 - 1 = -0.137931).
    assert!((sum.min_margin_of_safety.unwrap() + 1.0 / 6.0).abs() < 1e-12);
    assert_eq!(sum.min_margin_component, Some(MarginKind::Load));
    assert_eq!(sum.t_min_margin_s, Some(11.25));
    assert!((sum.min_margins["skin"].value - (2.0 / (2.9 * 1.47 / 1.9) - 1.0)).abs() < 1e-12);
    // Load margin -1 / -1.2 - 1 = -0.1667 at 11.25 s; skeleton at 2.9 g.
    assert!((sum.min_margins["load"].value + 1.0 / 6.0).abs() < 1e-12);
    assert_eq!(sum.min_margins["load"].t_s, 11.25);
    assert!((sum.max_skeleton_stress_pa.unwrap() - 2.9 * 10.356e6 / 1.9).abs() < 1e-3);
    // At 20 m/s the envelope is -1 .. +2.5: 2.6, 2.9, 2.7 and -1.2 are outside.
    assert_eq!(sum.samples_outside_envelope, 4);
    assert_eq!(sum.samples_with_airspeed, 12);
}

#[test]
fn limits_flown_exactly_through_float32_telemetry_are_not_exceeded() {
    // Accelerations reach the monitor through float32 (MAVLink HIGHRES_IMU): exactly +2.5 g and
    // -1 g arrive as 2.49999994 g and -1.0000000165 g. Touching a limit is not exceeding it.
    let g0 = morphwing_loads::G0;
    let f32_g = |n: f64| f64::from((n * g0) as f32) / g0;
    let ns: Vec<f64> = [1.0, 2.0, 2.5, 2.5, 1.0, -0.5, -1.0, -1.0, 0.0, 1.0]
        .iter()
        .map(|&n| f32_g(n))
        .collect();
    assert!(ns[6] < -1.0, "{}", ns[6]);
    let mut m = LoadMonitor::new(Limits::paper());
    let evs = run(&mut m, &ns);
    assert!(evs.iter().all(|e| e.kind == EventKind::Warning), "{evs:?}");
    // Both warning episodes, opened and closed.
    assert_eq!(evs.len(), 4, "{evs:?}");
    // A sample a micro-g beyond the limit is an exceedance.
    let mut m = LoadMonitor::new(Limits::paper());
    let evs = run(&mut m, &[1.0, -1.000001, 1.0]);
    assert!(
        evs.iter().any(|e| e.kind == EventKind::LimitExceeded),
        "{evs:?}"
    );
}
