//! The point-mass flight model with attitude, its autopilot and its sensors.
//!
//! State: position and velocity of the aircraft (world ENU, m and m/s), integrated with a
//! fixed-step classical Runge-Kutta (RK4) scheme. The attitude is that of an ideal attitude
//! autopilot: in the air the body axes are the wind axes of the *estimated* air velocity
//! (ground velocity less the steady wind) rotated by the commanded bank angle and angle of
//! attack; on the wheels the body keeps the runway heading and the commanded pitch. Forces are
//! computed from the *true* air velocity (which includes gusts), so a gust changes the angle of
//! attack and loads the aircraft before the outer loops respond.
//!
//! Outer loops: a load-factor command (rate limited) that the autopilot turns into an angle of
//! attack by inverting the lift and drag model (so that the body-normal load factor the
//! accelerometer measures equals the command), a flight-path-angle loop, a total-energy
//! climb/speed controller, heading hold and L1 path following.

use crate::aircraft::{AeroCoefficients, AeroModel};
use crate::atmosphere::{self, Air, G0};
use crate::frames::{self, Geodetic};
use crate::noise::Gaussian;
use crate::profile::{
    ClimbStep, CruiseStep, LandStep, LevelOffStep, ManoeuvreStep, Profile, ReleaseStep,
    ReleaseTrigger, RouteStep, Step, TakeoffStep, TurnDirection,
};
use crate::wind::WindField;
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use serde::Serialize;
use std::f64::consts::FRAC_PI_2;

mod guidance;

/// What the aircraft is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// On the ground before the flight started (waiting for a ground station).
    PreFlight,
    /// On the ground, an `idle`, `arm` or `disarm` step.
    Idle,
    /// Take-off ground run.
    TakeoffRoll,
    /// Rotation on the wheels.
    Rotate,
    /// Initial climb after lift-off.
    InitialClimb,
    /// A `climb` step.
    Climb,
    /// A `cruise` step.
    Cruise,
    /// Holding orbit waiting for the release command.
    ReleaseWait,
    /// Pull-up to the release entry angle.
    ReleaseEntry,
    /// The ~0 g release window.
    ReleaseWindow,
    /// Recovery after the release window.
    ReleaseRecovery,
    /// Straight of the route.
    RouteStraight,
    /// Turn of the route.
    RouteTurn,
    /// Level acceleration before a manoeuvre.
    ManoeuvreEntry,
    /// Pull-up.
    PullUp,
    /// Push-over.
    PushOver,
    /// Recovery to level flight.
    LevelOff,
    /// Approach to the final.
    Approach,
    /// Final and glide path.
    Final,
    /// Flare.
    Flare,
    /// Landing roll-out.
    Rollout,
    /// Stopped on the ground after the landing, or after the last step.
    Landed,
}

/// Something that happened, at sample time `t_s`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Event {
    /// Time since the simulation started (vehicle boot), s.
    pub t_s: f64,
    /// What happened.
    pub kind: EventKind,
}

/// The kinds of [`Event`].
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "event")]
pub enum EventKind {
    /// The profile's first step started.
    FlightStarted,
    /// A step started.
    StepStarted {
        /// Index in the profile's steps.
        index: usize,
        /// Its type name.
        kind: &'static str,
    },
    /// The phase changed.
    PhaseChanged {
        /// The new phase.
        phase: Phase,
    },
    /// Motor armed.
    Armed,
    /// Motor disarmed.
    Disarmed,
    /// Weight off wheels.
    LiftOff,
    /// Wheels on the ground again.
    Touchdown {
        /// Sink rate at touchdown, m/s (positive down).
        sink_rate_m_s: f64,
    },
    /// The dragrope was released: the wing tips start deploying.
    WingReleased {
        /// Whether a command caused it (otherwise the profile's own release step).
        commanded: bool,
    },
    /// The flight model's span reached the deployed span.
    WingDeployed,
    /// A release step waited for the command in vain and went on with the wing stowed.
    ReleaseCommandTimeout,
    /// The commanded load factor could not be reached within the lift limits.
    LoadFactorLimited {
        /// Commanded, g.
        commanded_g: f64,
        /// Reachable, g.
        achievable_g: f64,
    },
    /// A gust started.
    GustStarted {
        /// Index in the profile's gusts.
        index: usize,
    },
    /// The aircraft stopped after the landing roll-out.
    Stopped,
    /// All steps are done.
    FlightComplete,
    /// The flight exceeded `simulation.max_flight_time_s` and was stopped.
    TimedOut,
}

/// The answer to a release request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ReleaseResponse {
    /// The wing was stowed; the release is done now or within the ~0 g window that the current
    /// release step is about to fly.
    Accepted,
    /// The wing was already released.
    AlreadyReleased,
}

/// Inertial measurement as the simulated sensors report it (noise included when enabled).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ImuSample {
    /// Specific force, m/s^2, body FRD (level and unaccelerated: z = -9.81).
    pub accel_frd_m_s2: Vector3<f64>,
    /// Angular rate, rad/s, body FRD.
    pub gyro_frd_rad_s: Vector3<f64>,
    /// Magnetic field, gauss, body FRD.
    pub mag_frd_gauss: Vector3<f64>,
    /// Static pressure, Pa.
    pub abs_pressure_pa: f64,
    /// Pitot differential (dynamic) pressure, Pa.
    pub diff_pressure_pa: f64,
    /// Pressure altitude of the static pressure, m.
    pub pressure_altitude_m: f64,
    /// Static air temperature, K.
    pub temperature_k: f64,
}

/// GNSS fix as the simulated receiver reports it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GpsSample {
    /// Position.
    pub position: Geodetic,
    /// Ground velocity, m/s, world NED.
    pub velocity_ned_m_s: Vector3<f64>,
}

/// The wing tips as the flight model sees them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WingSample {
    /// Whether the dragrope has been released.
    pub released: bool,
    /// When, s since boot.
    pub release_time_s: Option<f64>,
    /// Deployment fraction of the span (0 stowed .. 1 deployed), flight-model ramp.
    pub deploy_fraction: f64,
    /// Span, m.
    pub span_m: f64,
    /// Area, m^2.
    pub area_m2: f64,
}

/// The flight battery.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BatterySample {
    /// Terminal voltage, V.
    pub voltage_v: f64,
    /// Current, A.
    pub current_a: f64,
    /// Charge used, mAh.
    pub consumed_mah: f64,
    /// State of charge, 0..1.
    pub remaining: f64,
}

/// Everything about the aircraft at one time step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sample {
    /// Time since the simulation started (vehicle boot), s.
    pub t_s: f64,
    /// Time since the first step started, s (0 before).
    pub flight_time_s: f64,
    /// Index of the current step (0 before the flight).
    pub step_index: usize,
    /// Type of the current step ("pre_flight" before the flight, "done" after the last).
    pub step_kind: &'static str,
    /// What the aircraft is doing.
    pub phase: Phase,
    /// Motor armed.
    pub armed: bool,
    /// Weight off wheels.
    pub airborne: bool,
    /// Position of the aircraft reference point, m, world ENU from home (z: height above the
    /// runway, 0 when resting on its wheels).
    pub position_enu_m: Vector3<f64>,
    /// Ground velocity, m/s, world ENU.
    pub velocity_enu_m_s: Vector3<f64>,
    /// Geodetic position (WGS-84, altitude above mean sea level).
    pub geodetic: Geodetic,
    /// Attitude: rotation body FLU -> world ENU.
    pub attitude_enu_flu: UnitQuaternion<f64>,
    /// Roll, rad (Z-Y-X Euler of body FRD in NED; positive right wing down).
    pub roll_rad: f64,
    /// Pitch, rad (positive nose up).
    pub pitch_rad: f64,
    /// Yaw, rad (0 north, positive east, (-pi, pi]).
    pub yaw_rad: f64,
    /// Angular rate, rad/s, body FRD (true).
    pub body_rate_frd_rad_s: Vector3<f64>,
    /// True airspeed, m/s.
    pub airspeed_m_s: f64,
    /// Equivalent airspeed, m/s (TAS sqrt(rho / rho0); what a pitot reports).
    pub equivalent_airspeed_m_s: f64,
    /// Angle of attack, rad.
    pub alpha_rad: f64,
    /// Sideslip angle, rad (positive with the air coming from the right).
    pub beta_rad: f64,
    /// Dynamic pressure, Pa.
    pub dynamic_pressure_pa: f64,
    /// Flight-path angle of the ground velocity, rad (positive climbing).
    pub flight_path_rad: f64,
    /// Course over ground, rad (compass, 0 north, [0, 2 pi)).
    pub course_rad: f64,
    /// The air at the aircraft.
    pub air: Air,
    /// True specific force (non-gravitational force / mass), m/s^2, body FRD.
    pub specific_force_frd_m_s2: Vector3<f64>,
    /// Body-normal load factor from the true specific force, g: n_z = -f_z,FRD / g.
    pub n_z: f64,
    /// The autopilot's load-factor command, g (rate limited; 1 on the ground).
    pub n_z_command: f64,
    /// Lift coefficient.
    pub cl: f64,
    /// Drag coefficient.
    pub cd: f64,
    /// Lift, N.
    pub lift_n: f64,
    /// Drag, N.
    pub drag_n: f64,
    /// Thrust, N (along body x).
    pub thrust_n: f64,
    /// Throttle, 0..1.
    pub throttle: f64,
    /// Landing-gear normal force, N.
    pub gear_force_n: f64,
    /// Power of the aerodynamic and propulsive forces on the ground velocity, W.
    pub aero_power_w: f64,
    /// Wind, m/s, world ENU (steady plus gusts).
    pub wind_enu_m_s: Vector3<f64>,
    /// The wing tips.
    pub wing: WingSample,
    /// The battery.
    pub battery: BatterySample,
    /// The IMU, magnetometer and air-data sensors.
    pub imu: ImuSample,
    /// The GNSS receiver.
    pub gps: GpsSample,
}

/// Errors of the simulator.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The profile failed validation.
    #[error(transparent)]
    Profile(#[from] crate::profile::ProfileError),
}

#[derive(Debug, Clone, Copy)]
enum AttitudeMode {
    /// On the wheels: heading (ENU azimuth, rad) and pitch (rad).
    Ground { azimuth: f64, pitch: f64 },
    /// In the air: angle of attack and bank (rad) about the estimated air velocity.
    Air { alpha: f64, mu: f64 },
}

#[derive(Debug, Clone, Copy)]
struct Controls {
    attitude: AttitudeMode,
    throttle: f64,
    brake: bool,
    /// Zero-lift drag coefficient added by the landing configuration (flaperons / crow).
    extra_cd0: f64,
}

/// Per-step state of the guidance.
#[derive(Debug, Clone)]
enum StepState {
    None,
    Idle {
        until: f64,
    },
    Takeoff {
        sub: TakeoffSub,
        azimuth: f64,
        pitch: f64,
        airborne_for: f64,
    },
    Climb {
        track: f64,
    },
    Cruise {
        track: f64,
        h: f64,
        start: Vector3<f64>,
        t0: f64,
    },
    Release(ReleaseState),
    Route(RouteState),
    Manoeuvre {
        sub: ManSub,
        hold_since: Option<f64>,
        track: f64,
    },
    LevelOff {
        captured: Option<(f64, f64)>,
        track: f64,
    },
    Land(LandState),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum TakeoffSub {
    Roll,
    Rotate,
    Climb,
}

#[derive(Debug, Clone)]
struct ReleaseState {
    sub: Phase,
    since: f64,
    track: f64,
    h0: f64,
    hold_since: Option<f64>,
    throttle: f64,
    captured: Option<(f64, f64)>,
}

#[derive(Debug, Clone)]
struct RouteState {
    leg: u32,
    turning: bool,
    leg_start: Vector3<f64>,
    leg_azimuth: f64,
    turned: f64,
    last_course: f64,
    h: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum ManSub {
    Entry,
    Ramp,
}

#[derive(Debug, Clone)]
struct LandState {
    sub: Phase,
    iaf: Vector3<f64>,
    td: Vector3<f64>,
    dir: Vector3<f64>,
    flare_sink0: Option<f64>,
    pitch: f64,
    azimuth: f64,
    stopped_at: Option<f64>,
}

/// Continuous state integrated by RK4.
#[derive(Debug, Clone, Copy)]
struct State {
    /// Wheel contact point, m, ENU (z = 0: wheels touching, uncompressed).
    p: Vector3<f64>,
    /// Ground velocity, m/s, ENU.
    v: Vector3<f64>,
}

/// Forces and derived quantities at one evaluation.
#[derive(Debug, Clone, Copy)]
struct Eval {
    accel: Vector3<f64>,
    attitude: Rotation3<f64>,
    specific_force_flu: Vector3<f64>,
    airspeed: f64,
    alpha: f64,
    beta: f64,
    qbar: f64,
    coeffs: AeroCoefficients,
    lift: f64,
    drag: f64,
    thrust: f64,
    gear: f64,
    aero_power: f64,
    wind: Vector3<f64>,
    air: Air,
}

/// The simulated UAV: flight model, autopilot, wing release and sensors.
///
/// Deterministic: a given profile, seed and sequence of calls (at the same ticks) gives the
/// same samples bit for bit; the time step is fixed and independent of any wall clock.
#[derive(Debug, Clone)]
pub struct Simulator {
    profile: Profile,
    aero: AeroModel,
    wind: WindField,
    home: Geodetic,
    mag_ned: Vector3<f64>,
    dt: f64,
    tick: u64,
    state: State,
    rest_z: f64,
    flight_t0: Option<f64>,
    step_idx: usize,
    step_state: StepState,
    phase: Phase,
    armed: bool,
    airborne: bool,
    finished: bool,
    n_cmd: f64,
    mu_cmd: f64,
    alpha_last: f64,
    speed_integral: f64,
    limited_reported: bool,
    release_pending: Option<bool>,
    released_at: Option<f64>,
    deployed_reported: bool,
    last_attitude: Option<Rotation3<f64>>,
    consumed_ah: f64,
    gusts_started: Vec<bool>,
    last_n_z: f64,
    ground_azimuth: f64,
    extra_cd0: f64,
    noise: Gaussian,
    events: Vec<Event>,
}

fn azimuth_of_compass(deg: f64) -> f64 {
    FRAC_PI_2 - deg.to_radians()
}

fn rate_limit(current: f64, target: f64, max_step: f64) -> f64 {
    current + (target - current).clamp(-max_step, max_step)
}

/// Body attitude (FLU -> ENU) in the air: wind axes of `v_est` rotated by bank `mu` about the
/// air velocity, then nose up by `alpha`.
fn air_attitude(
    v_est: &Vector3<f64>,
    alpha: f64,
    mu: f64,
    fallback: &Rotation3<f64>,
) -> Rotation3<f64> {
    let speed = v_est.norm();
    if speed < 0.5 {
        return *fallback;
    }
    let x = v_est / speed;
    let horizontal = (x.x * x.x + x.y * x.y).sqrt();
    let (y0, z0) = if horizontal > 1e-6 {
        let y0 = Vector3::new(-x.y / horizontal, x.x / horizontal, 0.0);
        (y0, x.cross(&y0))
    } else {
        // Vertical flight: keep the previous lateral axis.
        let y0 = fallback * Vector3::y();
        let z0 = x.cross(&y0).normalize();
        (z0.cross(&x), z0)
    };
    let wind_axes = Rotation3::from_basis_unchecked(&[x, y0, z0]);
    wind_axes
        * Rotation3::from_axis_angle(&Vector3::x_axis(), mu)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), -alpha)
}

fn ground_attitude(azimuth: f64, pitch: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), azimuth)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), -pitch)
}

impl Simulator {
    /// A simulator for `profile` with noise seed `seed`, on the ground at home, before the flight
    /// starts (call [`Simulator::start_flight`] to begin the first step).
    pub fn new(profile: Profile, seed: u64) -> Self {
        let aero = AeroModel::new(&profile.aircraft, &profile.wing);
        let env = &profile.environment;
        let wind = WindField::new(Vector3::from(env.wind_enu_m_s), env.gusts.clone());
        let home = Geodetic {
            lat: env.home_lat_deg.to_radians(),
            lon: env.home_lon_deg.to_radians(),
            alt_amsl: env.home_alt_amsl_m,
        };
        let weight = aero.mass() * G0;
        let rest_z = -weight / profile.aircraft.gear_stiffness_n_m;
        let heading = profile
            .steps
            .iter()
            .find_map(|s| match s {
                Step::Takeoff(t) => Some(t.heading_deg),
                _ => None,
            })
            .unwrap_or(90.0);
        let azimuth = azimuth_of_compass(heading);
        let gusts_started = vec![false; env.gusts.len()];
        Self {
            mag_ned: Vector3::from(env.magnetic_field_ned_gauss),
            dt: profile.simulation.dt_s,
            aero,
            wind,
            home,
            tick: 0,
            state: State {
                p: Vector3::new(0.0, 0.0, rest_z),
                v: Vector3::zeros(),
            },
            rest_z,
            flight_t0: None,
            step_idx: 0,
            step_state: StepState::Idle { until: 0.0 },
            phase: Phase::PreFlight,
            armed: false,
            airborne: false,
            finished: false,
            n_cmd: 1.0,
            mu_cmd: 0.0,
            alpha_last: 0.0,
            speed_integral: 0.0,
            limited_reported: false,
            release_pending: if profile.wing.start_stowed {
                None
            } else {
                Some(false)
            },
            // Not stowed at the start: deployed since before boot.
            released_at: if profile.wing.start_stowed {
                None
            } else {
                Some(-profile.wing.deploy_time_s)
            },
            deployed_reported: !profile.wing.start_stowed,
            last_attitude: Some(ground_attitude(azimuth, 0.0)),
            consumed_ah: 0.0,
            gusts_started,
            last_n_z: 1.0,
            ground_azimuth: azimuth,
            extra_cd0: 0.0,
            noise: Gaussian::new(seed, 0),
            events: Vec::new(),
            profile,
        }
    }

    /// The fixed time step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Time of the next sample, s since boot.
    pub fn time(&self) -> f64 {
        self.tick as f64 * self.dt
    }

    /// The profile.
    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    /// The aerodynamic model.
    pub fn aero(&self) -> &AeroModel {
        &self.aero
    }

    /// Home (runway origin).
    pub fn home(&self) -> Geodetic {
        self.home
    }

    /// Whether the flight (the first step) has started.
    pub fn flight_started(&self) -> bool {
        self.flight_t0.is_some()
    }

    /// Whether every step is done (or the flight timed out).
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// Whether the motor is armed.
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// Whether the wing tips have been released.
    pub fn wing_released(&self) -> bool {
        self.released_at.is_some() || self.release_pending.is_some()
    }

    /// Starts the flight: the first step begins at the next tick. Does nothing if started.
    pub fn start_flight(&mut self) {
        if self.flight_t0.is_none() {
            self.flight_t0 = Some(self.time());
            let t = self.time();
            self.push(t, EventKind::FlightStarted);
            self.begin_step(0);
        }
    }

    /// Arms the motor (a ground-station command). Returns whether the vehicle is armed.
    pub fn arm(&mut self) -> bool {
        if !self.armed {
            self.armed = true;
            let t = self.time();
            self.push(t, EventKind::Armed);
        }
        true
    }

    /// Disarms the motor (a ground-station command); refused (returns false) while the
    /// aircraft is in the air or rolling.
    pub fn disarm(&mut self) -> bool {
        if !self.armed {
            return true;
        }
        if self.airborne || self.state.v.norm() > 0.5 {
            return false;
        }
        self.armed = false;
        let t = self.time();
        self.push(t, EventKind::Disarmed);
        true
    }

    /// Asks for the wing release (the dragrope). See [`ReleaseResponse`]: inside a release step
    /// that is waiting for the command, or before its release instant, the release happens in
    /// the ~0 g window; at any other time it happens at the next tick.
    pub fn request_release(&mut self) -> ReleaseResponse {
        if self.wing_released() {
            return ReleaseResponse::AlreadyReleased;
        }
        match &self.step_state {
            StepState::Release(r)
                if matches!(
                    r.sub,
                    Phase::ReleaseWait | Phase::ReleaseEntry | Phase::ReleaseWindow
                ) =>
            {
                self.release_pending = Some(true);
                // Released at the step's planned instant; mark as requested.
            }
            _ => {
                self.release_pending = Some(true);
                self.released_at = None;
                let t = self.time();
                self.do_release(t, true);
            }
        }
        ReleaseResponse::Accepted
    }

    /// Takes the events since the last call.
    pub fn drain_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    fn push(&mut self, t: f64, kind: EventKind) {
        self.events.push(Event { t_s: t, kind });
    }

    fn set_phase(&mut self, t: f64, phase: Phase) {
        if self.phase != phase {
            self.phase = phase;
            self.push(t, EventKind::PhaseChanged { phase });
        }
    }

    fn do_release(&mut self, t: f64, commanded: bool) {
        if self.released_at.is_none() {
            self.released_at = Some(t);
            self.release_pending = Some(commanded);
            self.push(t, EventKind::WingReleased { commanded });
        }
    }

    fn deploy_fraction(&self, t: f64) -> f64 {
        match self.released_at {
            None => 0.0,
            Some(tr) => ((t - tr) / self.profile.wing.deploy_time_s).clamp(0.0, 1.0),
        }
    }

    /// Advances one time step. Returns the sample at the time *before* the step (the state at
    /// `time()` with the controls the autopilot chose for it), then integrates to the next tick.
    pub fn step(&mut self) -> Sample {
        let t = self.time();
        let flight_t = self.flight_t0.map(|t0| t - t0).unwrap_or(0.0);
        if let Some(t0) = self.flight_t0 {
            for i in 0..self.gusts_started.len() {
                if !self.gusts_started[i] && t - t0 >= self.profile.environment.gusts[i].start_s {
                    self.gusts_started[i] = true;
                    self.push(t, EventKind::GustStarted { index: i });
                }
            }
            if !self.finished && t - t0 > self.profile.simulation.max_flight_time_s {
                self.finished = true;
                self.push(t, EventKind::TimedOut);
            }
        }
        let controls = self.guidance(t, flight_t);
        let f = self.deploy_fraction(t);
        let eval = self.evaluate(&self.state, flight_t, f, &controls);
        let sample = self.make_sample(t, flight_t, &controls, &eval, f);
        self.last_n_z = sample.n_z;

        // Integrate (RK4) with the controls held over the step.
        let dt = self.dt;
        let s0 = self.state;
        let f_mid = self.deploy_fraction(t + 0.5 * dt);
        let f_end = self.deploy_fraction(t + dt);
        let k1 = (s0.v, eval.accel);
        let s1 = State {
            p: s0.p + k1.0 * (0.5 * dt),
            v: s0.v + k1.1 * (0.5 * dt),
        };
        let e2 = self.evaluate(&s1, flight_t + 0.5 * dt, f_mid, &controls);
        let k2 = (s1.v, e2.accel);
        let s2 = State {
            p: s0.p + k2.0 * (0.5 * dt),
            v: s0.v + k2.1 * (0.5 * dt),
        };
        let e3 = self.evaluate(&s2, flight_t + 0.5 * dt, f_mid, &controls);
        let k3 = (s2.v, e3.accel);
        let s3 = State {
            p: s0.p + k3.0 * dt,
            v: s0.v + k3.1 * dt,
        };
        let e4 = self.evaluate(&s3, flight_t + dt, f_end, &controls);
        let k4 = (s3.v, e4.accel);
        self.state = State {
            p: s0.p + (k1.0 + k2.0 * 2.0 + k3.0 * 2.0 + k4.0) * (dt / 6.0),
            v: s0.v + (k1.1 + k2.1 * 2.0 + k3.1 * 2.0 + k4.1) * (dt / 6.0),
        };
        // Battery (forward Euler; the current is piecewise constant per tick).
        self.consumed_ah += sample.battery.current_a * dt / 3600.0;
        self.last_attitude = Some(eval.attitude);
        if let Some(tr) = self.released_at
            && !self.deployed_reported
            && t + dt - tr >= self.profile.wing.deploy_time_s
        {
            self.deployed_reported = true;
            self.push(t + dt, EventKind::WingDeployed);
        }
        self.tick += 1;
        sample
    }

    /// Forces and accelerations at state `s`, flight time `ft`, deployment fraction `f`.
    fn evaluate(&self, s: &State, ft: f64, f: f64, c: &Controls) -> Eval {
        let cfg = &self.profile.aircraft;
        let m = self.aero.mass();
        let steady = self.wind.steady();
        let wind = if self.flight_t0.is_some() {
            self.wind.total(ft)
        } else {
            steady
        };
        let height = s.p.z - self.rest_z;
        let air = atmosphere::isa(
            self.home.alt_amsl + height,
            self.profile.environment.temperature_offset_k,
        );
        let fallback = self.last_attitude.unwrap_or_else(Rotation3::identity);
        let attitude = match c.attitude {
            AttitudeMode::Ground { azimuth, pitch } => ground_attitude(azimuth, pitch),
            AttitudeMode::Air { alpha, mu } => air_attitude(&(s.v - steady), alpha, mu, &fallback),
        };
        let v_air_world = s.v - wind;
        let air_body = attitude.inverse() * v_air_world;
        let airspeed = air_body.norm();
        let qbar = 0.5 * air.density * airspeed * airspeed;
        let (alpha, beta) = if airspeed > 1e-3 {
            (
                (-air_body.z).atan2(air_body.x),
                (-air_body.y / airspeed).clamp(-1.0, 1.0).asin(),
            )
        } else {
            (0.0, 0.0)
        };
        let mut coeffs = self.aero.coefficients(alpha, f);
        coeffs.cd += c.extra_cd0;
        let area = self.aero.geometry().area(f);
        let lift = qbar * area * coeffs.cl;
        let drag = qbar * area * coeffs.cd;
        let mut aero_body = Vector3::zeros();
        if airspeed > 1e-3 {
            let vhat = air_body / airspeed;
            let z = Vector3::z();
            let lift_dir = z - vhat * z.dot(&vhat);
            let lift_dir = if lift_dir.norm() > 1e-9 {
                lift_dir.normalize()
            } else {
                z
            };
            aero_body = lift_dir * lift - vhat * drag;
        }
        let thrust = self.aero.thrust(c.throttle, airspeed);
        let prop_body = Vector3::new(thrust, 0.0, 0.0);
        let aero_world = attitude * (aero_body + prop_body);
        // Landing gear: vertical spring-damper at the wheel contact point, friction along the
        // ground track and a side force across it.
        let mut gear_world = Vector3::zeros();
        let mut gear = 0.0;
        if s.p.z < 0.0 {
            gear = (-cfg.gear_stiffness_n_m * s.p.z - cfg.gear_damping_n_s_m * s.v.z).max(0.0);
            let heading = attitude * Vector3::x();
            let fwd_h = Vector3::new(heading.x, heading.y, 0.0);
            let fwd = if fwd_h.norm() > 1e-9 {
                fwd_h.normalize()
            } else {
                Vector3::x()
            };
            let side = Vector3::new(-fwd.y, fwd.x, 0.0);
            let v_along = s.v.dot(&fwd);
            let v_side = s.v.dot(&side);
            let mu = if c.brake {
                cfg.brake_friction
            } else {
                cfg.rolling_friction
            };
            let f_along = -mu * gear * (v_along / 0.05).tanh();
            let side_limit = 0.8 * gear;
            let f_side = (-cfg.gear_side_damping_n_s_m * v_side).clamp(-side_limit, side_limit);
            gear_world = Vector3::new(0.0, 0.0, gear) + fwd * f_along + side * f_side;
        }
        let non_grav = aero_world + gear_world;
        let accel = non_grav / m + Vector3::new(0.0, 0.0, -G0);
        let specific_force_flu = attitude.inverse() * (non_grav / m);
        Eval {
            accel,
            attitude,
            specific_force_flu,
            airspeed,
            alpha,
            beta,
            qbar,
            coeffs,
            lift,
            drag,
            thrust,
            gear,
            aero_power: aero_world.dot(&s.v),
            wind,
            air,
        }
    }

    fn make_sample(&mut self, t: f64, ft: f64, c: &Controls, e: &Eval, f: f64) -> Sample {
        let sc = self.profile.sensors.clone();
        let noise_on = sc.noise;
        let mut n = |sigma: f64| {
            if noise_on {
                self.noise.sample(sigma)
            } else {
                0.0
            }
        };
        let height = self.state.p.z - self.rest_z;
        let position = Vector3::new(self.state.p.x, self.state.p.y, height);
        let geodetic = frames::enu_to_geodetic(&self.home, &position);
        let (roll, pitch, yaw) = frames::euler_ned_frd(&e.attitude);
        let rate_flu = match self.last_attitude {
            Some(prev) if self.tick > 0 => (prev.inverse() * e.attitude).scaled_axis() / self.dt,
            _ => Vector3::zeros(),
        };
        let rate_frd = frames::flu_to_frd(&rate_flu);
        let f_frd = frames::flu_to_frd(&e.specific_force_flu);
        let r_ned_frd = frames::ned_frd_from_enu_flu(&e.attitude);
        let mag = r_ned_frd.inverse() * self.mag_ned;
        let accel_noisy = f_frd
            + Vector3::new(
                n(sc.accel_noise_m_s2),
                n(sc.accel_noise_m_s2),
                n(sc.accel_noise_m_s2),
            );
        let gyro_noisy = rate_frd
            + Vector3::new(
                n(sc.gyro_noise_rad_s),
                n(sc.gyro_noise_rad_s),
                n(sc.gyro_noise_rad_s),
            );
        let mag_noisy = mag
            + Vector3::new(
                n(sc.mag_noise_gauss),
                n(sc.mag_noise_gauss),
                n(sc.mag_noise_gauss),
            );
        let p_static = e.air.pressure + n(sc.baro_noise_pa);
        let p_diff = e.qbar + n(sc.diff_pressure_noise_pa);
        let gps_pos = Vector3::new(
            position.x + n(sc.gps_position_noise_m),
            position.y + n(sc.gps_position_noise_m),
            position.z + n(sc.gps_position_noise_m),
        );
        let gps_vel = frames::enu_to_ned(&self.state.v)
            + Vector3::new(
                n(sc.gps_velocity_noise_m_s),
                n(sc.gps_velocity_noise_m_s),
                n(sc.gps_velocity_noise_m_s),
            );
        let b = &self.profile.battery;
        let current = b.idle_current_a + b.max_current_a * c.throttle.clamp(0.0, 1.0).powf(1.5);
        let remaining = (1.0 - self.consumed_ah * 1000.0 / b.capacity_mah).clamp(0.0, 1.0);
        let ocv = f64::from(b.cells)
            * (b.empty_cell_voltage_v
                + remaining * (b.full_cell_voltage_v - b.empty_cell_voltage_v));
        let vh = (self.state.v.x * self.state.v.x + self.state.v.y * self.state.v.y).sqrt();
        let geometry = *self.aero.geometry();
        let step_kind = if self.flight_t0.is_none() {
            "pre_flight"
        } else {
            self.profile
                .steps
                .get(self.step_idx)
                .map(Step::kind)
                .unwrap_or("done")
        };
        Sample {
            t_s: t,
            flight_time_s: ft,
            step_index: self.step_idx,
            step_kind,
            phase: self.phase,
            armed: self.armed,
            airborne: self.airborne,
            position_enu_m: position,
            velocity_enu_m_s: self.state.v,
            geodetic,
            attitude_enu_flu: UnitQuaternion::from_rotation_matrix(&e.attitude),
            roll_rad: roll,
            pitch_rad: pitch,
            yaw_rad: yaw,
            body_rate_frd_rad_s: rate_frd,
            airspeed_m_s: e.airspeed,
            equivalent_airspeed_m_s: e.airspeed * (e.air.density / atmosphere::RHO0).sqrt(),
            alpha_rad: e.alpha,
            beta_rad: e.beta,
            dynamic_pressure_pa: e.qbar,
            flight_path_rad: self.state.v.z.atan2(vh),
            course_rad: frames::compass_heading(self.state.v.x, self.state.v.y),
            air: e.air,
            specific_force_frd_m_s2: f_frd,
            n_z: -f_frd.z / G0,
            n_z_command: if matches!(c.attitude, AttitudeMode::Air { .. }) {
                self.n_cmd
            } else {
                1.0
            },
            cl: e.coeffs.cl,
            cd: e.coeffs.cd,
            lift_n: e.lift,
            drag_n: e.drag,
            thrust_n: e.thrust,
            throttle: c.throttle,
            gear_force_n: e.gear,
            aero_power_w: e.aero_power,
            wind_enu_m_s: e.wind,
            wing: WingSample {
                released: self.released_at.is_some(),
                release_time_s: self.released_at,
                deploy_fraction: f,
                span_m: geometry.span(f),
                area_m2: geometry.area(f),
            },
            battery: BatterySample {
                voltage_v: ocv - current * b.internal_resistance_ohm,
                current_a: current,
                consumed_mah: self.consumed_ah * 1000.0,
                remaining,
            },
            imu: ImuSample {
                accel_frd_m_s2: accel_noisy,
                gyro_frd_rad_s: gyro_noisy,
                mag_frd_gauss: mag_noisy,
                abs_pressure_pa: p_static,
                diff_pressure_pa: p_diff,
                pressure_altitude_m: atmosphere::pressure_altitude(p_static),
                temperature_k: e.air.temperature,
            },
            gps: GpsSample {
                position: frames::enu_to_geodetic(&self.home, &gps_pos),
                velocity_ned_m_s: gps_vel,
            },
        }
    }
}
