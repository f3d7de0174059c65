//! Flight-model tests: the shipped profiles flown end to end, physics sanity, determinism and
//! profile validation.

use morphwing_flight::atmosphere::G0;
use morphwing_flight::{
    EventKind, FlightRecord, Phase, Profile, ProfileError, ReleaseResponse, Sample, Simulator,
    fly_profile,
};
use std::sync::OnceLock;

/// 50 Hz: every 8th step of the default 400 Hz integration, the default IMU stream rate.
const EVERY_50HZ: usize = 8;

fn default_flight() -> &'static FlightRecord {
    static R: OnceLock<FlightRecord> = OnceLock::new();
    R.get_or_init(|| {
        let p = Profile::default_flight_test().expect("default profile parses");
        fly_profile(&p, 1, EVERY_50HZ)
    })
}

/// Load factor as the accelerometer measures it: n_z = -a_z,FRD / g.
fn accel_nz(s: &Sample) -> f64 {
    -s.imu.accel_frd_m_s2.z / G0
}

/// Longest run of consecutive samples satisfying `pred`, in seconds.
fn longest_run(samples: &[Sample], pred: impl Fn(&Sample) -> bool) -> (f64, f64, f64) {
    let mut best = (0.0, 0.0, 0.0);
    let mut start: Option<f64> = None;
    let mut last = 0.0;
    for s in samples {
        if pred(s) {
            let t0 = *start.get_or_insert(s.t_s);
            last = s.t_s;
            if last - t0 > best.0 {
                best = (last - t0, t0, last);
            }
        } else {
            start = None;
        }
    }
    let _ = last;
    best
}

fn event_time(r: &FlightRecord, f: impl Fn(&EventKind) -> bool) -> Option<f64> {
    r.events.iter().find(|e| f(&e.kind)).map(|e| e.t_s)
}

#[test]
fn default_profile_flies_every_part_of_the_flight_test() {
    let r = default_flight();
    let phases: Vec<Phase> = r.samples.iter().map(|s| s.phase).collect();
    for p in [
        Phase::TakeoffRoll,
        Phase::Rotate,
        Phase::InitialClimb,
        Phase::Climb,
        Phase::ReleaseEntry,
        Phase::ReleaseWindow,
        Phase::ReleaseRecovery,
        Phase::RouteStraight,
        Phase::RouteTurn,
        Phase::PullUp,
        Phase::PushOver,
        Phase::LevelOff,
        Phase::Final,
        Phase::Flare,
        Phase::Rollout,
        Phase::Landed,
    ] {
        assert!(
            phases.contains(&p),
            "the default flight never reaches {p:?}"
        );
    }
    let lift_off = event_time(r, |k| matches!(k, EventKind::LiftOff)).expect("lift-off");
    let release = event_time(r, |k| {
        matches!(k, EventKind::WingReleased { commanded: false })
    })
    .expect("the profile releases the wing by itself");
    let touchdown = event_time(r, |k| matches!(k, EventKind::Touchdown { .. })).expect("touchdown");
    let done = event_time(r, |k| matches!(k, EventKind::FlightComplete)).expect("flight complete");
    assert!(lift_off < release && release < touchdown && touchdown < done);
    // About two minutes, so that the whole simulated flight test fits in three.
    assert!((100.0..=150.0).contains(&done), "flight lasts {done} s");
    let last = r.samples.last().expect("samples");
    assert!(!last.armed, "disarmed after landing");
    assert!(!last.airborne);
    assert!(last.velocity_enu_m_s.norm() < 0.3, "stopped");
    // Back on the runway near home.
    assert!(
        last.position_enu_m.x.abs() < 150.0 && last.position_enu_m.y.abs() < 10.0,
        "{:?}",
        last.position_enu_m
    );
}

#[test]
fn pull_up_plateau_is_plus_2_5_g_from_the_accelerometer() {
    let r = default_flight();
    let peak = r.samples.iter().map(accel_nz).fold(f64::MIN, f64::max);
    assert!((peak - 2.5).abs() <= 0.05, "peak n_z {peak}");
    let (dur, t0, _) = longest_run(&r.samples, |s| (accel_nz(s) - 2.5).abs() <= 0.05);
    assert!(dur >= 0.5, "the +2.5 g plateau lasts only {dur} s");
    let at = r.samples.iter().find(|s| s.t_s >= t0).expect("sample");
    assert_eq!(at.phase, Phase::PullUp);
}

#[test]
fn push_over_plateau_is_minus_1_g_from_the_accelerometer() {
    let r = default_flight();
    let low = r.samples.iter().map(accel_nz).fold(f64::MAX, f64::min);
    assert!((low + 1.0).abs() <= 0.05, "lowest n_z {low}");
    let (dur, t0, _) = longest_run(&r.samples, |s| (accel_nz(s) + 1.0).abs() <= 0.05);
    assert!(dur >= 0.5, "the -1 g plateau lasts only {dur} s");
    let at = r.samples.iter().find(|s| s.t_s >= t0).expect("sample");
    assert_eq!(at.phase, Phase::PushOver);
}

#[test]
fn nothing_else_exceeds_the_flight_test_envelope() {
    let r = default_flight();
    for s in &r.samples {
        let n = accel_nz(s);
        assert!(
            (-1.05..=2.55).contains(&n),
            "n_z {n} at t = {} in {:?}",
            s.t_s,
            s.phase
        );
        // The lift never reaches the stall limits in the default flight.
        assert!(
            s.cl < 1.2 - 1e-6 && s.cl > -0.8 + 1e-6,
            "cl {} at {} ({:?})",
            s.cl,
            s.t_s,
            s.phase
        );
    }
    assert!(
        !r.events
            .iter()
            .any(|e| matches!(e.kind, EventKind::LoadFactorLimited { .. })),
        "no load-factor command is cut by the lift limits"
    );
}

#[test]
fn exceedance_profile_pulls_2_8_g() {
    let p = Profile::builtin("exceedance")
        .expect("exists")
        .expect("valid");
    let r = fly_profile(&p, 1, EVERY_50HZ);
    let peak = r.samples.iter().map(accel_nz).fold(f64::MIN, f64::max);
    assert!((peak - 2.8).abs() <= 0.05, "peak {peak}");
}

#[test]
fn release_happens_inside_an_unloaded_window() {
    let r = default_flight();
    let t_rel = event_time(r, |k| matches!(k, EventKind::WingReleased { .. })).expect("release");
    let (dur, t0, t1) = longest_run(&r.samples, |s| accel_nz(s).abs() < 0.2 && s.airborne);
    assert!(dur >= 1.5, "unloaded window lasts {dur} s");
    assert!(
        t0 <= t_rel - 0.4 && t1 >= t_rel + 1.0,
        "release at {t_rel}, window {t0}..{t1}"
    );
    // The flight model's deployment (0.5 s) ends inside the window.
    let deployed = event_time(r, |k| matches!(k, EventKind::WingDeployed)).expect("deployed");
    assert!(deployed <= t1, "deployed at {deployed}, window ends {t1}");
    // Stowed span before, the Table 1 span after.
    let before = r
        .samples
        .iter()
        .rev()
        .find(|s| s.t_s < t_rel)
        .expect("before");
    let after = r
        .samples
        .iter()
        .find(|s| s.t_s > deployed + 0.1)
        .expect("after");
    assert!((before.wing.span_m - 1.22).abs() < 1e-9 && (before.wing.area_m2 - 0.244).abs() < 1e-9);
    assert!((after.wing.span_m - 2.0).abs() < 1e-9 && (after.wing.area_m2 - 0.40).abs() < 1e-9);
}

#[test]
fn route_turns_are_flown_at_30_degrees_of_roll() {
    let r = default_flight();
    let turning: Vec<&Sample> = r
        .samples
        .iter()
        .filter(|s| {
            s.phase == Phase::RouteTurn && (s.roll_rad.to_degrees().abs() - 30.0).abs() < 0.5
        })
        .collect();
    // Three 180 deg turns of about 11 s each.
    assert!(
        turning.len() as f64 * 0.02 > 25.0,
        "{} samples at 30 deg",
        turning.len()
    );
    for pair in turning.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        if b.t_s - a.t_s > 0.03 {
            continue;
        }
        // Level coordinated turn: n = 1 / cos(30 deg), course rate g tan(phi) / V.
        let n = accel_nz(a);
        assert!((n - 1.0 / 30f64.to_radians().cos()).abs() < 0.01, "n {n}");
        let v = (a.velocity_enu_m_s.x.powi(2) + a.velocity_enu_m_s.y.powi(2)).sqrt();
        let rate = morphwing_flight::frames::wrap_pi(b.course_rad - a.course_rad) / (b.t_s - a.t_s);
        let expected = G0 * a.roll_rad.tan() / v;
        assert!(
            (rate - expected).abs() < 0.01 * expected.abs() + 1e-3,
            "rate {rate} vs {expected}"
        );
    }
}

#[test]
fn mechanical_energy_changes_by_the_work_of_thrust_and_drag() {
    // No wind in the default profile: lift does no work, so d(1/2 m V^2 + m g h)/dt equals the
    // thrust power T cos(alpha) cos(beta) V minus the drag power D V. Integrated over the whole
    // airborne flight on the 400 Hz samples.
    let p = Profile::default_flight_test().expect("valid");
    let r = fly_profile(&p, 1, 1);
    let m = p.aircraft.mass_kg;
    let air: Vec<&Sample> = r
        .samples
        .iter()
        .filter(|s| s.airborne && s.gear_force_n == 0.0)
        .collect();
    assert!(air.len() > 10_000);
    let energy =
        |s: &Sample| 0.5 * m * s.velocity_enu_m_s.norm_squared() + m * G0 * s.position_enu_m.z;
    let power = |s: &Sample| {
        s.thrust_n * s.alpha_rad.cos() * s.beta_rad.cos() * s.airspeed_m_s
            - s.drag_n * s.airspeed_m_s
    };
    let mut work = 0.0;
    let mut worst: f64 = 0.0;
    for w in air.windows(2) {
        let (a, b) = (w[0], w[1]);
        if (b.t_s - a.t_s - r.dt_s).abs() > 1e-9 {
            // A gap (not contiguous): restart the comparison there.
            continue;
        }
        // The controls are held over each step and the sample at its start carries them: the
        // left-point rule integrates the held-control power to O(dP/dt dt^2).
        let dw = power(a) * (b.t_s - a.t_s);
        work += dw;
        let de = energy(b) - energy(a);
        worst = worst.max((de - dw).abs());
        // The independent power matches the simulator's own force bookkeeping.
        assert!(
            (power(a) - a.aero_power_w).abs() < 1e-6 * (1.0 + a.aero_power_w.abs()),
            "{} vs {}",
            power(a),
            a.aero_power_w
        );
    }
    let total_de: f64 = air
        .windows(2)
        .filter(|w| (w[1].t_s - w[0].t_s - r.dt_s).abs() <= 1e-9)
        .map(|w| energy(w[1]) - energy(w[0]))
        .sum();
    assert!(
        work.abs() > 100.0,
        "the test must see real work, got {work} J"
    );
    assert!(
        (total_de - work).abs() < 0.002 * work.abs().max(1000.0),
        "dE {total_de} J vs work {work} J"
    );
    assert!(worst < 0.02, "largest per-step energy mismatch {worst} J");
}

#[test]
fn at_rest_the_accelerometer_reads_one_g_up() {
    let r = default_flight();
    let first = &r.samples[0];
    assert!(
        (first.imu.accel_frd_m_s2.z + G0).abs() < 1e-9,
        "{:?}",
        first.imu.accel_frd_m_s2
    );
    assert!(first.imu.accel_frd_m_s2.x.abs() < 1e-9 && first.imu.accel_frd_m_s2.y.abs() < 1e-9);
    assert!((accel_nz(first) - 1.0).abs() < 1e-9);
    assert!(first.position_enu_m.z.abs() < 1e-9, "rests at height 0");
}

#[test]
fn same_seed_same_flight_other_seed_other_noise() {
    let p = Profile::builtin("gusts").expect("exists").expect("valid");
    assert!(p.sensors.noise);
    let a = fly_profile(&p, 42, 40);
    let b = fly_profile(&p, 42, 40);
    let c = fly_profile(&p, 43, 40);
    assert_eq!(a.samples.len(), b.samples.len());
    assert!(
        a.samples == b.samples,
        "a seed must reproduce the flight bit for bit"
    );
    assert_eq!(a.events, b.events);
    // Another seed changes the sensor noise only, not the flight itself.
    assert_eq!(a.samples.len(), c.samples.len());
    let mut differs = 0;
    for (x, y) in a.samples.iter().zip(&c.samples) {
        assert_eq!(x.position_enu_m, y.position_enu_m);
        if x.imu.accel_frd_m_s2 != y.imu.accel_frd_m_s2 {
            differs += 1;
        }
    }
    assert!(
        differs > a.samples.len() / 2,
        "noise must depend on the seed"
    );
}

#[test]
fn noise_has_the_configured_spread() {
    let p = Profile::builtin("gusts").expect("exists").expect("valid");
    let r = fly_profile(&p, 7, 1);
    let resting: Vec<f64> = r
        .samples
        .iter()
        .filter(|s| s.phase == Phase::Idle)
        .map(|s| s.imu.accel_frd_m_s2.x - s.specific_force_frd_m_s2.x)
        .collect();
    let n = resting.len() as f64;
    let mean = resting.iter().sum::<f64>() / n;
    let sd = (resting.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    assert!(n > 500.0);
    assert!(
        (sd - p.sensors.accel_noise_m_s2).abs() < 0.15 * p.sensors.accel_noise_m_s2,
        "sd {sd}"
    );
}

#[test]
fn an_up_gust_loads_the_wing_before_the_autopilot_reacts() {
    let p = Profile::builtin("gusts").expect("exists").expect("valid");
    let r = fly_profile(&p, 1, 1);
    let t0 = r.samples[0].t_s + p.environment.gusts[0].start_s;
    let peak = r
        .samples
        .iter()
        .filter(|s| s.t_s >= t0 && s.t_s <= t0 + 0.3)
        .map(|s| s.n_z)
        .fold(f64::MIN, f64::max);
    // Quasi-steady estimate: dn = rho V a dU / (2 W/S) = 1.225 * 20 * 4.6 * 1.5 / 147.6 ~ 1.15.
    assert!(peak > 1.6 && peak < 2.4, "peak {peak}");
}

fn commanded_profile() -> Profile {
    let text = morphwing_flight::profile::DEFAULT_PROFILE_YAML
        .replace("trigger: auto", "trigger: command");
    Profile::from_yaml_str(&text, "commanded.yaml").expect("valid")
}

#[test]
fn command_trigger_waits_in_an_orbit_and_releases_inside_the_window() {
    let mut sim = Simulator::new(commanded_profile(), 3);
    sim.start_flight();
    let mut waited = 0.0;
    let mut events = Vec::new();
    let mut samples = Vec::new();
    while !sim.finished() {
        let s = sim.step();
        if s.phase == Phase::ReleaseWait {
            waited += sim.dt();
            if waited >= 10.0 && !sim.wing_released() {
                assert_eq!(sim.request_release(), ReleaseResponse::Accepted);
                assert_eq!(sim.request_release(), ReleaseResponse::AlreadyReleased);
            }
        }
        events.extend(sim.drain_events());
        samples.push(s);
    }
    assert!(waited >= 10.0, "the vehicle must wait for the command");
    let t_rel = events
        .iter()
        .find(|e| matches!(e.kind, EventKind::WingReleased { commanded: true }))
        .map(|e| e.t_s)
        .expect("commanded release");
    let at = samples.iter().find(|s| s.t_s >= t_rel).expect("sample");
    assert_eq!(at.phase, Phase::ReleaseWindow);
    assert!(
        accel_nz(at).abs() < 0.05,
        "released loaded: {}",
        accel_nz(at)
    );
    assert!(
        events
            .iter()
            .any(|e| matches!(e.kind, EventKind::FlightComplete))
    );
}

#[test]
fn a_release_command_outside_a_release_step_releases_at_once() {
    let mut sim = Simulator::new(Profile::default_flight_test().expect("valid"), 3);
    sim.start_flight();
    for _ in 0..(12.0 / sim.dt()) as usize {
        sim.step();
    }
    sim.drain_events();
    assert_eq!(sim.request_release(), ReleaseResponse::Accepted);
    let ev = sim.drain_events();
    assert!(
        ev.iter()
            .any(|e| matches!(e.kind, EventKind::WingReleased { commanded: true }))
    );
    assert_eq!(sim.request_release(), ReleaseResponse::AlreadyReleased);
}

// ----- profile validation -------------------------------------------------------------------

fn parse(text: &str) -> Result<Profile, ProfileError> {
    Profile::from_yaml_str(text, "test.yaml")
}

const MINIMAL: &str = "steps:\n  - arm\n  - takeoff: { heading_deg: 90 }\n  - climb: { altitude_m: 30 }\n  - land: {}\n";

#[test]
fn a_minimal_profile_is_valid_and_flies() {
    let p = parse(MINIMAL).expect("valid");
    let r = fly_profile(&p, 0, 40);
    assert!(
        r.events
            .iter()
            .any(|e| matches!(e.kind, EventKind::FlightComplete))
    );
    assert!(
        !r.events
            .iter()
            .any(|e| matches!(e.kind, EventKind::TimedOut))
    );
}

#[test]
fn an_unknown_field_names_the_field_and_its_line() {
    let text =
        "steps:\n  - arm\n  - takeoff: { heading_deg: 90, rotate_speed: 14 }\n  - land: {}\n";
    match parse(text) {
        Err(ProfileError::Parse {
            file,
            line,
            message,
            ..
        }) => {
            assert_eq!(file, "test.yaml");
            assert_eq!(line, 3);
            assert!(message.contains("rotate_speed"), "{message}");
            assert!(message.contains("steps[1]"), "{message}");
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn an_out_of_range_value_names_the_field_and_its_line() {
    let text = "aircraft:\n  mass_kg: 3.01\n  span_m: -2.0\nsteps:\n  - arm\n  - takeoff: {}\n  - land: {}\n";
    match parse(text) {
        Err(ProfileError::Parse { line, message, .. }) => {
            assert_eq!(line, 3, "{message}");
            assert!(
                message.contains("span_m") && message.contains("> 0"),
                "{message}"
            );
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn an_inconsistent_step_names_the_step_field_and_line() {
    let text = "steps:\n  - arm\n  - takeoff: {}\n  - climb: { altitude_m: 40 }\n  - release: { hold_s: 1.0, release_after_s: 1.2 }\n  - land: {}\n";
    match parse(text) {
        Err(ProfileError::Invalid {
            file,
            line,
            field,
            message,
        }) => {
            assert_eq!(file, "test.yaml");
            assert_eq!(line, 5);
            assert_eq!(field, "steps[3].release.release_after_s");
            assert!(message.contains("inside the hold"), "{message}");
        }
        other => panic!("expected a validation error, got {other:?}"),
    }
}

#[test]
fn an_unreachable_load_factor_is_rejected_against_the_v_n_stall_line() {
    // +2.5 g at 15 m/s needs CL = 2.5 W / (q S) = 1.34 > 1.2.
    let text = "steps:\n  - arm\n  - takeoff: {}\n  - pull_up: { n_z: 2.5, entry_airspeed_m_s: 15 }\n  - land: {}\n";
    match parse(text) {
        Err(ProfileError::Invalid {
            line,
            field,
            message,
            ..
        }) => {
            assert_eq!(line, 4);
            assert_eq!(field, "steps[2].pull_up.n_z");
            assert!(message.contains("lift coefficient"), "{message}");
        }
        other => panic!("expected a validation error, got {other:?}"),
    }
}

#[test]
fn a_profile_that_never_lands_or_flies_without_a_takeoff_is_rejected() {
    let no_land = "steps:\n  - arm\n  - takeoff: {}\n  - climb: { altitude_m: 40 }\n";
    assert!(
        matches!(parse(no_land), Err(ProfileError::Invalid { message, .. }) if message.contains("never lands"))
    );
    let no_takeoff = "steps:\n  - arm\n  - climb: { altitude_m: 40 }\n";
    assert!(matches!(
        parse(no_takeoff),
        Err(ProfileError::Invalid { line: 3, .. })
    ));
    let not_armed = "steps:\n  - takeoff: {}\n  - land: {}\n";
    assert!(
        matches!(parse(not_armed), Err(ProfileError::Invalid { message, .. }) if message.contains("arm"))
    );
}

#[test]
fn malformed_yaml_and_missing_files_are_reported_not_panicked() {
    match parse("steps: [\n  - arm\n") {
        Err(ProfileError::Parse { line, .. }) => assert!(line >= 1),
        other => panic!("expected a parse error, got {other:?}"),
    }
    match Profile::load(std::path::Path::new("/nonexistent/profile.yaml")) {
        Err(e @ ProfileError::Io { .. }) => {
            assert!(e.to_string().contains("/nonexistent/profile.yaml"))
        }
        other => panic!("expected an I/O error, got {other:?}"),
    }
    assert!(Profile::builtin("nope").is_none());
}

#[test]
fn shipped_profiles_are_valid() {
    for name in ["default", "exceedance", "gusts", "commanded", "short"] {
        let p = Profile::builtin(name).expect("shipped").expect("valid");
        assert_eq!(p.name, name);
        // The files on disk are the ones compiled in.
        let path = format!("{}/profiles/{name}.yaml", env!("CARGO_MANIFEST_DIR"));
        Profile::load(std::path::Path::new(&path)).expect("valid on disk");
    }
}

#[test]
fn a_profile_starting_deployed_flies_with_the_full_span_and_refuses_a_release() {
    let text = morphwing_flight::profile::DEFAULT_PROFILE_YAML
        .replace("steps:\n", "wing:\n  start_stowed: false\n\nsteps:\n");
    let p = Profile::from_yaml_str(&text, "deployed.yaml").expect("valid");
    let mut sim = Simulator::new(p, 1);
    sim.start_flight();
    let first = sim.step();
    assert!((first.wing.span_m - 2.0).abs() < 1e-12 && first.wing.released);
    assert_eq!(sim.request_release(), ReleaseResponse::AlreadyReleased);
    while !sim.finished() {
        sim.step();
    }
    assert!(
        !sim.drain_events()
            .iter()
            .any(|e| matches!(e.kind, EventKind::WingReleased { .. }))
    );
}

#[test]
fn short_profile_releases_unloaded_pulls_2_5_g_pushes_minus_1_g_and_lands_in_under_80_s() {
    let p = Profile::builtin("short").expect("shipped").expect("valid");
    let r = fly_profile(&p, 1, EVERY_50HZ);
    let peak = r.samples.iter().map(accel_nz).fold(f64::MIN, f64::max);
    let low = r.samples.iter().map(accel_nz).fold(f64::MAX, f64::min);
    assert!((peak - 2.5).abs() <= 0.05, "peak n_z {peak}");
    assert!((low + 1.0).abs() <= 0.05, "lowest n_z {low}");
    let release =
        event_time(&r, |k| matches!(k, EventKind::WingReleased { .. })).expect("released");
    let near = r
        .samples
        .iter()
        .filter(|s| (s.t_s - release).abs() <= 0.5)
        .map(accel_nz)
        .fold(0.0_f64, |m, n| m.max(n.abs()));
    assert!(
        near < 0.2,
        "|n_z| up to {near} g within 0.5 s of the release"
    );
    let last = r.samples.last().expect("samples");
    assert_eq!(last.phase, Phase::Landed);
    assert!(last.t_s < 80.0, "the short flight lasts {} s", last.t_s);
}
