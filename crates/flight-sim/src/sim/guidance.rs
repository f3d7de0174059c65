//! The autopilot: the step sequencer and the loops that fly each step.

use super::*;
use crate::frames::wrap_pi;

/// The aircraft state as the autopilot measures it (true values; the air velocity is estimated
/// with the steady wind only, the gust is unknown to it).
#[derive(Debug, Clone, Copy)]
pub(super) struct Meas {
    /// Height above the runway, m.
    h: f64,
    /// Horizontal position, m, ENU (with `h` as z).
    pos: Vector3<f64>,
    /// Ground velocity, m/s, ENU.
    v: Vector3<f64>,
    /// Estimated air velocity, m/s, ENU.
    v_est: Vector3<f64>,
    /// Estimated airspeed, m/s.
    speed: f64,
    /// Horizontal ground speed, m/s.
    ground_speed: f64,
    /// Air-relative flight-path angle, rad.
    gamma: f64,
    /// Course over ground as an ENU azimuth (rad, counter-clockwise from east).
    course_az: f64,
    /// Air density, kg/m^3.
    rho: f64,
    /// Deployment fraction.
    f: f64,
}

enum Outcome {
    Fly(Controls),
    Done,
}

impl Simulator {
    fn meas(&self, t: f64) -> Meas {
        let h = self.state.p.z - self.rest_z;
        let v = self.state.v;
        let v_est = v - self.wind.steady();
        let speed = v_est.norm();
        let ground_speed = (v.x * v.x + v.y * v.y).sqrt();
        let gamma = if speed > 0.1 {
            (v_est.z / speed).clamp(-1.0, 1.0).asin()
        } else {
            0.0
        };
        let course_az = if ground_speed > 0.5 {
            v.y.atan2(v.x)
        } else {
            self.ground_azimuth
        };
        let air = atmosphere::isa(
            self.home.alt_amsl + h,
            self.profile.environment.temperature_offset_k,
        );
        Meas {
            h,
            pos: Vector3::new(self.state.p.x, self.state.p.y, h),
            v,
            v_est,
            speed,
            ground_speed,
            gamma,
            course_az,
            rho: air.density,
            f: self.deploy_fraction(t),
        }
    }

    pub(super) fn begin_step(&mut self, idx: usize) {
        let t = self.time();
        self.step_idx = idx;
        self.extra_cd0 = 0.0;
        self.limited_reported = false;
        let m = self.meas(t);
        let Some(step) = self.profile.steps.get(idx).cloned() else {
            self.step_state = StepState::None;
            if !self.finished {
                self.finished = true;
                self.set_phase(t, Phase::Landed);
                self.push(t, EventKind::FlightComplete);
            }
            return;
        };
        self.push(
            t,
            EventKind::StepStarted {
                index: idx,
                kind: step.kind(),
            },
        );
        self.step_state = match &step {
            Step::Idle(s) => {
                self.set_phase(t, Phase::Idle);
                StepState::Idle {
                    until: t + s.duration_s,
                }
            }
            Step::Arm | Step::Disarm => StepState::None,
            Step::Takeoff(s) => {
                self.set_phase(t, Phase::TakeoffRoll);
                let azimuth = azimuth_of_compass(s.heading_deg);
                self.ground_azimuth = azimuth;
                StepState::Takeoff {
                    sub: TakeoffSub::Roll,
                    azimuth,
                    pitch: 0.0,
                    airborne_for: 0.0,
                }
            }
            Step::Climb(s) => {
                self.set_phase(t, Phase::Climb);
                StepState::Climb {
                    track: s.heading_deg.map(azimuth_of_compass).unwrap_or(m.course_az),
                }
            }
            Step::Cruise(s) => {
                self.set_phase(t, Phase::Cruise);
                StepState::Cruise {
                    track: s.heading_deg.map(azimuth_of_compass).unwrap_or(m.course_az),
                    h: s.altitude_m.unwrap_or(m.h),
                    start: m.pos,
                    t0: t,
                }
            }
            Step::Release(s) => {
                let waiting =
                    s.trigger == ReleaseTrigger::Command && self.release_pending.is_none();
                let sub = if waiting {
                    Phase::ReleaseWait
                } else {
                    Phase::ReleaseEntry
                };
                self.set_phase(t, sub);
                StepState::Release(ReleaseState {
                    sub,
                    since: t,
                    track: m.course_az,
                    h0: m.h,
                    hold_since: None,
                    throttle: 0.0,
                    captured: None,
                })
            }
            Step::Route(s) => {
                self.set_phase(t, Phase::RouteStraight);
                StepState::Route(RouteState {
                    leg: 0,
                    turning: false,
                    leg_start: m.pos,
                    leg_azimuth: m.course_az,
                    turned: 0.0,
                    last_course: m.course_az,
                    h: s.altitude_m.unwrap_or(m.h),
                })
            }
            Step::PullUp(s) | Step::PushOver(s) => {
                let sub = match s.entry_airspeed_m_s {
                    Some(v) if m.speed < v => ManSub::Entry,
                    _ => ManSub::Ramp,
                };
                let phase = match (sub, &step) {
                    (ManSub::Entry, _) => Phase::ManoeuvreEntry,
                    (_, Step::PullUp(_)) => Phase::PullUp,
                    _ => Phase::PushOver,
                };
                self.set_phase(t, phase);
                StepState::Manoeuvre {
                    sub,
                    hold_since: None,
                    track: m.course_az,
                }
            }
            Step::LevelOff(_) => {
                self.set_phase(t, Phase::LevelOff);
                StepState::LevelOff {
                    captured: None,
                    track: m.course_az,
                }
            }
            Step::Land(s) => {
                self.set_phase(t, Phase::Approach);
                let az = azimuth_of_compass(s.heading_deg);
                let dir = Vector3::new(az.cos(), az.sin(), 0.0);
                let td = Vector3::new(s.touchdown_east_m, s.touchdown_north_m, 0.0);
                let d_gs = s.approach_altitude_m / s.glide_slope_deg.to_radians().tan();
                let iaf = td - dir * (d_gs + s.intercept_m);
                StepState::Land(LandState {
                    sub: Phase::Approach,
                    iaf,
                    td,
                    dir,
                    flare_sink0: None,
                    pitch: 0.0,
                    azimuth: az,
                    stopped_at: None,
                })
            }
        };
    }

    /// The autopilot: chooses the controls for the tick at `t` (flight time `ft`).
    pub(super) fn guidance(&mut self, t: f64, _ft: f64) -> Controls {
        if self.flight_t0.is_none() || (self.finished && !self.airborne) {
            return self.ground_hold();
        }
        for _ in 0..8 {
            match self.run_step(t) {
                Outcome::Fly(c) => return c,
                Outcome::Done => {
                    let next = self.step_idx + 1;
                    self.begin_step(next);
                }
            }
        }
        self.ground_hold()
    }

    fn ground_hold(&mut self) -> Controls {
        Controls {
            attitude: AttitudeMode::Ground {
                azimuth: self.ground_azimuth,
                pitch: 0.0,
            },
            throttle: 0.0,
            brake: true,
            extra_cd0: 0.0,
        }
    }

    fn run_step(&mut self, t: f64) -> Outcome {
        let Some(step) = self.profile.steps.get(self.step_idx).cloned() else {
            if !self.finished {
                self.finished = true;
                self.set_phase(t, Phase::Landed);
                self.push(t, EventKind::FlightComplete);
            }
            return Outcome::Fly(self.ground_hold());
        };
        let m = self.meas(t);
        match step {
            Step::Idle(_) => match self.step_state {
                StepState::Idle { until } if t < until => Outcome::Fly(self.ground_hold()),
                _ => Outcome::Done,
            },
            Step::Arm => {
                self.arm();
                Outcome::Done
            }
            Step::Disarm => {
                self.disarm();
                Outcome::Done
            }
            Step::Takeoff(s) => self.run_takeoff(t, &m, &s),
            Step::Climb(s) => self.run_climb(t, &m, &s),
            Step::Cruise(s) => self.run_cruise(t, &m, &s),
            Step::Release(s) => self.run_release(t, &m, &s),
            Step::Route(s) => self.run_route(t, &m, &s),
            Step::PullUp(s) => self.run_manoeuvre(t, &m, &s, true),
            Step::PushOver(s) => self.run_manoeuvre(t, &m, &s, false),
            Step::LevelOff(s) => self.run_level_off(t, &m, &s),
            Step::Land(s) => self.run_land(t, &m, &s),
        }
    }

    // ----- inner loops -----------------------------------------------------------------------

    /// Body-normal load factor n_z(alpha) = (L cos(alpha) + D sin(alpha)) / W at the measured
    /// airspeed (no sideslip, no gust).
    fn n_of_alpha(&self, m: &Meas, alpha: f64) -> f64 {
        let q_s = 0.5 * m.rho * m.speed * m.speed * self.aero.geometry().area(m.f);
        let c = self.aero.coefficients(alpha, m.f);
        q_s * (c.cl * alpha.cos() + (c.cd + self.extra_cd0) * alpha.sin()) / (self.aero.mass() * G0)
    }

    /// The angle of attack that gives body-normal load factor `n` (Newton iteration on the lift
    /// and drag model), the load factor reachable, and whether the lift limits cut it.
    fn invert(&self, m: &Meas, n: f64) -> (f64, f64, bool) {
        let q_s = 0.5 * m.rho * m.speed * m.speed * self.aero.geometry().area(m.f);
        if q_s < 1e-3 {
            return (self.alpha_last, 0.0, false);
        }
        let cfg = self.aero.config();
        let a_min = self.aero.alpha_for_cl(cfg.cl_min, m.f);
        let a_max = self.aero.alpha_for_cl(cfg.cl_max, m.f);
        let w = self.aero.mass() * G0;
        let mut alpha = self
            .aero
            .alpha_for_cl((n * w / q_s).clamp(cfg.cl_min, cfg.cl_max), m.f);
        for _ in 0..8 {
            let g = self.n_of_alpha(m, alpha) - n;
            if g.abs() < 1e-12 {
                break;
            }
            let h = 1e-7;
            let dg = (self.n_of_alpha(m, alpha + h) - self.n_of_alpha(m, alpha - h)) / (2.0 * h);
            if dg.abs() < 1e-9 {
                break;
            }
            alpha = (alpha - g / dg).clamp(a_min, a_max);
        }
        let reachable = self.n_of_alpha(m, alpha);
        (alpha, reachable, (reachable - n).abs() > 1e-3)
    }

    /// Rate-limits the load-factor and bank commands and turns them into air-mode controls.
    fn fly(
        &mut self,
        t: f64,
        m: &Meas,
        n_target: f64,
        n_rate: f64,
        mu_target: f64,
        throttle: f64,
    ) -> Controls {
        let ap = &self.profile.autopilot;
        let roll_step = ap.roll_rate_deg_s.to_radians() * self.dt;
        let bank_cap = 75f64.to_radians();
        self.n_cmd = rate_limit(self.n_cmd, n_target, n_rate * self.dt);
        self.mu_cmd = rate_limit(self.mu_cmd, mu_target.clamp(-bank_cap, bank_cap), roll_step);
        let (alpha, reachable, limited) = self.invert(m, self.n_cmd);
        if limited && !self.limited_reported {
            self.limited_reported = true;
            let commanded_g = self.n_cmd;
            self.push(
                t,
                EventKind::LoadFactorLimited {
                    commanded_g,
                    achievable_g: reachable,
                },
            );
        }
        self.alpha_last = alpha;
        Controls {
            attitude: AttitudeMode::Air {
                alpha,
                mu: self.mu_cmd,
            },
            throttle: throttle.clamp(0.0, 1.0),
            brake: false,
            extra_cd0: self.extra_cd0,
        }
    }

    /// Load factor that makes the flight-path angle converge to `gamma_cmd` at bank `mu`.
    fn fpa_n(&self, m: &Meas, gamma_cmd: f64) -> f64 {
        self.fpa_n_gain(m, gamma_cmd, self.profile.autopilot.flight_path_gain_1_s)
    }

    /// As [`Simulator::fpa_n`] with loop gain `k` 1/s.
    fn fpa_n_gain(&self, m: &Meas, gamma_cmd: f64, k: f64) -> f64 {
        let cos_mu = self.mu_cmd.cos().max(0.3);
        (m.gamma.cos() + m.speed * k * (gamma_cmd - m.gamma) / G0) / cos_mu
    }

    fn nav_clamp(&self, n: f64) -> f64 {
        let ap = &self.profile.autopilot;
        n.clamp(ap.nav_n_min, ap.nav_n_max / self.mu_cmd.cos().max(0.3))
    }

    /// Total-energy control: the flight-path angle and throttle that hold height `h_cmd` (with
    /// climb-rate feed-forward `hdot_ff`) and airspeed `v_cmd`, within the thrust available.
    fn energy(
        &mut self,
        m: &Meas,
        h_cmd: f64,
        v_cmd: f64,
        hdot_ff: f64,
        climb_max: f64,
        sink_max: f64,
    ) -> (f64, f64) {
        let ap = self.profile.autopilot.clone();
        let mass = self.aero.mass();
        let w = mass * G0;
        let v = m.speed.max(1.0);
        let hdot_cmd = (hdot_ff + ap.altitude_gain_1_s * (h_cmd - m.h)).clamp(-sink_max, climb_max);
        let vdot_cmd =
            (ap.airspeed_gain_1_s * (v_cmd - m.speed)).clamp(-ap.accel_max_m_s2, ap.accel_max_m_s2);
        let q_s = 0.5 * m.rho * v * v * self.aero.geometry().area(m.f);
        let cfg = self.aero.config();
        let cl = (self.n_cmd * w / q_s).clamp(cfg.cl_min, cfg.cl_max);
        let alpha = self.aero.alpha_for_cl(cl, m.f);
        let drag = q_s * (self.aero.coefficients(alpha, m.f).cd + self.extra_cd0);
        let t_max = self.aero.max_thrust(v);
        let t_req = drag + w * hdot_cmd / v + mass * vdot_cmd;
        let hdot = if t_req > t_max {
            ((t_max - drag - mass * vdot_cmd) * v / w).clamp(-sink_max, climb_max)
        } else if t_req < 0.0 {
            ((-drag - mass * vdot_cmd) * v / w).clamp(-sink_max, climb_max)
        } else {
            hdot_cmd
        };
        let thrust = drag + w * hdot / v + mass * vdot_cmd;
        let per_throttle = self.aero.max_thrust(v).max(1e-6);
        let saturated = !(0.0..=t_max).contains(&t_req);
        if !saturated {
            self.speed_integral =
                (self.speed_integral + 0.02 * (v_cmd - m.speed) * self.dt).clamp(-0.15, 0.15);
        }
        let throttle = (thrust / per_throttle + self.speed_integral).clamp(0.0, 1.0);
        let gamma = (hdot / v).clamp(-0.7, 0.7).asin();
        (gamma, throttle)
    }

    /// Bank that turns the course towards ENU azimuth `az`.
    fn heading_mu(&self, m: &Meas, az: f64) -> f64 {
        let ap = &self.profile.autopilot;
        let err = wrap_pi(az - m.course_az);
        let turn_rate = ap.heading_gain_1_s * err;
        let limit = ap.bank_limit_deg.to_radians();
        (-(m.ground_speed.max(5.0) * turn_rate / G0).atan()).clamp(-limit, limit)
    }

    /// L1 lateral guidance towards the reference point `r` (relative to the aircraft, ENU).
    fn l1_mu(&self, m: &Meas, r: Vector3<f64>) -> f64 {
        let ap = &self.profile.autopilot;
        let vx = m.v.x;
        let vy = m.v.y;
        let cross = vx * r.y - vy * r.x;
        let dot = vx * r.x + vy * r.y;
        let eta = cross.atan2(dot).clamp(-FRAC_PI_2, FRAC_PI_2);
        let vg = m.ground_speed.max(5.0);
        let a = 2.0 * vg * vg / ap.l1_distance_m * eta.sin();
        let limit = ap.bank_limit_deg.to_radians();
        (-(a / G0).atan()).clamp(-limit, limit)
    }

    /// L1 guidance along the line through `a` with direction `dir`.
    fn l1_line_mu(&self, m: &Meas, a: Vector3<f64>, dir: Vector3<f64>) -> f64 {
        let l1 = self.profile.autopilot.l1_distance_m;
        let rel = Vector3::new(m.pos.x - a.x, m.pos.y - a.y, 0.0);
        let along = rel.dot(&dir);
        let normal = Vector3::new(-dir.y, dir.x, 0.0);
        let cross = rel.dot(&normal);
        let ahead = (l1 * l1 - cross * cross).max(0.0).sqrt();
        let reference = a + dir * (along + ahead);
        self.l1_mu(
            m,
            Vector3::new(reference.x - m.pos.x, reference.y - m.pos.y, 0.0),
        )
    }

    fn cruise_speed(&self, v: Option<f64>) -> f64 {
        v.unwrap_or(self.profile.autopilot.cruise_airspeed_m_s)
    }

    fn path_controls(
        &mut self,
        t: f64,
        m: &Meas,
        h_cmd: f64,
        v_cmd: f64,
        mu_target: f64,
        climb_max: f64,
    ) -> Controls {
        let sink = self.profile.autopilot.sink_rate_max_m_s;
        let (gamma_cmd, throttle) = self.energy(m, h_cmd, v_cmd, 0.0, climb_max, sink);
        let n = self.nav_clamp(self.fpa_n(m, gamma_cmd));
        let rate = self.profile.autopilot.load_factor_rate_g_s;
        self.fly(t, m, n, rate, mu_target, throttle)
    }

    // ----- steps -------------------------------------------------------------------------------

    fn run_takeoff(&mut self, t: f64, m: &Meas, s: &TakeoffStep) -> Outcome {
        let StepState::Takeoff {
            mut sub,
            azimuth,
            mut pitch,
            mut airborne_for,
        } = self.step_state.clone()
        else {
            return Outcome::Done;
        };
        let out = match sub {
            TakeoffSub::Roll | TakeoffSub::Rotate => {
                let along = m.v_est.x * azimuth.cos() + m.v_est.y * azimuth.sin();
                if sub == TakeoffSub::Roll && along >= s.rotate_airspeed_m_s {
                    sub = TakeoffSub::Rotate;
                    self.set_phase(t, Phase::Rotate);
                }
                if sub == TakeoffSub::Rotate {
                    pitch = rate_limit(
                        pitch,
                        s.rotate_pitch_deg.to_radians(),
                        s.pitch_rate_deg_s.to_radians() * self.dt,
                    );
                    if self.state.p.z > 0.0 {
                        airborne_for += self.dt;
                    } else {
                        airborne_for = 0.0;
                    }
                }
                if airborne_for >= self.profile.autopilot.liftoff_confirm_s {
                    sub = TakeoffSub::Climb;
                    self.airborne = true;
                    self.push(t, EventKind::LiftOff);
                    self.set_phase(t, Phase::InitialClimb);
                    self.n_cmd = self.last_n_z;
                    self.mu_cmd = 0.0;
                    self.speed_integral = 0.0;
                    None
                } else {
                    self.ground_azimuth = azimuth;
                    Some(Controls {
                        attitude: AttitudeMode::Ground { azimuth, pitch },
                        throttle: 1.0,
                        brake: false,
                        extra_cd0: 0.0,
                    })
                }
            }
            TakeoffSub::Climb => None,
        };
        self.step_state = StepState::Takeoff {
            sub,
            azimuth,
            pitch,
            airborne_for,
        };
        if let Some(c) = out {
            return Outcome::Fly(c);
        }
        if m.h >= s.until_height_m {
            return Outcome::Done;
        }
        let climb_max = m.speed * s.climb_angle_deg.to_radians().sin();
        let mu = self.heading_mu(m, azimuth);
        Outcome::Fly(self.path_controls(
            t,
            m,
            s.until_height_m + 20.0,
            s.climb_airspeed_m_s,
            mu,
            climb_max,
        ))
    }

    fn run_climb(&mut self, t: f64, m: &Meas, s: &ClimbStep) -> Outcome {
        let StepState::Climb { track } = self.step_state else {
            return Outcome::Done;
        };
        if (m.h - s.altitude_m).abs() < 1.0 && m.v.z.abs() < 0.5 {
            return Outcome::Done;
        }
        let v = self.cruise_speed(s.airspeed_m_s);
        let angle = s
            .max_climb_angle_deg
            .unwrap_or(self.profile.autopilot.default_climb_angle_deg)
            .to_radians();
        let climb_max = m.speed * angle.sin();
        let mu = self.heading_mu(m, track);
        Outcome::Fly(self.path_controls(t, m, s.altitude_m, v, mu, climb_max))
    }

    fn run_cruise(&mut self, t: f64, m: &Meas, s: &CruiseStep) -> Outcome {
        let StepState::Cruise {
            track,
            h,
            start,
            t0,
        } = self.step_state
        else {
            return Outcome::Done;
        };
        let travelled = ((m.pos.x - start.x).powi(2) + (m.pos.y - start.y).powi(2)).sqrt();
        let done = match (s.duration_s, s.distance_m) {
            (Some(d), _) => t - t0 >= d,
            (None, Some(d)) => travelled >= d,
            (None, None) => true,
        };
        if done {
            return Outcome::Done;
        }
        let v = self.cruise_speed(s.airspeed_m_s);
        let mu = self.heading_mu(m, track);
        let climb = self.profile.autopilot.climb_rate_max_m_s;
        Outcome::Fly(self.path_controls(t, m, h, v, mu, climb))
    }

    fn run_release(&mut self, t: f64, m: &Meas, s: &ReleaseStep) -> Outcome {
        let StepState::Release(mut r) = self.step_state.clone() else {
            return Outcome::Done;
        };
        let ap = self.profile.autopilot.clone();
        let mut result = None;
        for _ in 0..4 {
            match r.sub {
                Phase::ReleaseWait => {
                    if self.release_pending == Some(true) {
                        r.sub = Phase::ReleaseEntry;
                        r.since = t;
                        r.track = m.course_az;
                        self.set_phase(t, Phase::ReleaseEntry);
                        continue;
                    }
                    if t - r.since >= s.command_timeout_s {
                        self.push(t, EventKind::ReleaseCommandTimeout);
                        result = Some(Outcome::Done);
                        break;
                    }
                    // Holding orbit (left) at the step's height and entry airspeed.
                    let mu = -s.wait_bank_deg.to_radians();
                    let c =
                        self.path_controls(t, m, r.h0, s.airspeed_m_s, mu, ap.climb_rate_max_m_s);
                    result = Some(Outcome::Fly(c));
                    break;
                }
                Phase::ReleaseEntry => {
                    let entry = s.entry_climb_angle_deg.to_radians();
                    if m.gamma >= entry - 1f64.to_radians() {
                        r.sub = Phase::ReleaseWindow;
                        r.since = t;
                        // Cruise throttle through the window: the thrust that balances the
                        // zero-lift drag at the entry airspeed.
                        let v = m.speed.max(1.0);
                        let q_s = 0.5 * m.rho * v * v * self.aero.geometry().area(m.f);
                        let a0 = self.aero.alpha_for_cl(0.0, m.f);
                        let drag0 = q_s * self.aero.coefficients(a0, m.f).cd;
                        r.throttle = (drag0 / self.aero.max_thrust(v).max(1e-6)).clamp(0.0, 1.0);
                        self.set_phase(t, Phase::ReleaseWindow);
                        continue;
                    }
                    let n = self.fpa_n(m, entry).clamp(ap.nav_n_min, s.entry_n_max);
                    let mu = self.heading_mu(m, r.track);
                    let c = self.fly(t, m, n, s.onset_rate_g_s, mu, 1.0);
                    result = Some(Outcome::Fly(c));
                    break;
                }
                Phase::ReleaseWindow => {
                    if r.hold_since.is_none() && (self.n_cmd - s.n_z).abs() < 1e-9 {
                        r.hold_since = Some(t);
                    }
                    if let Some(h0) = r.hold_since {
                        if t - h0 >= s.release_after_s && self.released_at.is_none() {
                            let commanded = self.release_pending == Some(true);
                            self.do_release(t, commanded);
                        }
                        if t - h0 >= s.hold_s {
                            r.sub = Phase::ReleaseRecovery;
                            r.since = t;
                            self.set_phase(t, Phase::ReleaseRecovery);
                            continue;
                        }
                    }
                    let c = self.fly(t, m, s.n_z, s.onset_rate_g_s, 0.0, r.throttle);
                    result = Some(Outcome::Fly(c));
                    break;
                }
                _ => {
                    // Recovery: level the flight path with bounded load factor, then hold.
                    let v_cmd = s.airspeed_m_s;
                    if r.captured.is_none() && m.gamma.abs() < ap.release_capture_deg.to_radians() {
                        r.captured = Some((m.h, t));
                    }
                    let c = match r.captured {
                        None => {
                            let (_, throttle) = self.energy(
                                m,
                                m.h,
                                v_cmd,
                                0.0,
                                ap.climb_rate_max_m_s,
                                ap.sink_rate_max_m_s,
                            );
                            let n = self.fpa_n(m, 0.0).clamp(0.0, s.recover_n_max);
                            let mu = self.heading_mu(m, r.track);
                            self.fly(t, m, n, s.onset_rate_g_s, mu, throttle)
                        }
                        Some((h, t_cap)) => {
                            if t - t_cap >= ap.release_settle_s {
                                result = Some(Outcome::Done);
                                break;
                            }
                            let mu = self.heading_mu(m, r.track);
                            self.path_controls(t, m, h, v_cmd, mu, ap.climb_rate_max_m_s)
                        }
                    };
                    result = Some(Outcome::Fly(c));
                    break;
                }
            }
        }
        self.step_state = StepState::Release(r);
        result.unwrap_or(Outcome::Done)
    }

    fn run_route(&mut self, t: f64, m: &Meas, s: &RouteStep) -> Outcome {
        let StepState::Route(mut r) = self.step_state.clone() else {
            return Outcome::Done;
        };
        let ap = self.profile.autopilot.clone();
        let v_cmd = self.cruise_speed(s.airspeed_m_s);
        let sign = match s.turn {
            TurnDirection::Left => 1.0,
            TurnDirection::Right => -1.0,
        };
        let bank = s.bank_deg.to_radians();
        if r.turning {
            r.turned += wrap_pi(m.course_az - r.last_course) * sign;
            r.last_course = m.course_az;
            let turn_rate = G0 * bank.tan() / m.ground_speed.max(5.0);
            let lead = 0.5 * turn_rate * bank / ap.roll_rate_deg_s.to_radians();
            if r.turned >= std::f64::consts::PI - lead {
                r.leg += 1;
                r.turning = false;
                r.leg_start = m.pos;
                r.leg_azimuth = wrap_pi(r.leg_azimuth + sign * std::f64::consts::PI);
                self.set_phase(t, Phase::RouteStraight);
                if f64::from(r.leg) >= 2.0 * s.laps {
                    self.step_state = StepState::Route(r);
                    return Outcome::Done;
                }
            }
        } else {
            let dir = Vector3::new(r.leg_azimuth.cos(), r.leg_azimuth.sin(), 0.0);
            let along = (m.pos - r.leg_start).dot(&dir);
            if along >= s.straight_m {
                r.turning = true;
                r.turned = 0.0;
                r.last_course = m.course_az;
                self.set_phase(t, Phase::RouteTurn);
            }
        }
        let mu = if r.turning {
            // Left turn (counter-clockwise) is a negative roll (left wing down).
            -sign * bank
        } else {
            self.heading_mu(m, r.leg_azimuth)
        };
        let h = r.h;
        self.step_state = StepState::Route(r);
        Outcome::Fly(self.path_controls(t, m, h, v_cmd, mu, ap.climb_rate_max_m_s))
    }

    fn run_manoeuvre(&mut self, t: f64, m: &Meas, s: &ManoeuvreStep, pull: bool) -> Outcome {
        let StepState::Manoeuvre {
            mut sub,
            mut hold_since,
            track,
        } = self.step_state.clone()
        else {
            return Outcome::Done;
        };
        let ap = self.profile.autopilot.clone();
        if sub == ManSub::Entry {
            match s.entry_airspeed_m_s {
                Some(v) if m.speed < v => {
                    let mu = self.heading_mu(m, track);
                    let (gamma, _) = self.energy(
                        m,
                        m.h,
                        v + 1.0,
                        0.0,
                        ap.climb_rate_max_m_s,
                        ap.sink_rate_max_m_s,
                    );
                    let n = self.nav_clamp(self.fpa_n(m, gamma.min(0.0)));
                    let c = self.fly(t, m, n, ap.load_factor_rate_g_s, mu, 1.0);
                    return Outcome::Fly(c);
                }
                _ => {
                    sub = ManSub::Ramp;
                    self.set_phase(t, if pull { Phase::PullUp } else { Phase::PushOver });
                }
            }
        }
        if hold_since.is_none() && (self.n_cmd - s.n_z).abs() < 1e-9 {
            hold_since = Some(t);
        }
        if let Some(h0) = hold_since
            && t - h0 >= s.hold_s
        {
            self.step_state = StepState::Manoeuvre {
                sub,
                hold_since,
                track,
            };
            return Outcome::Done;
        }
        self.step_state = StepState::Manoeuvre {
            sub,
            hold_since,
            track,
        };
        Outcome::Fly(self.fly(t, m, s.n_z, s.onset_rate_g_s, 0.0, s.throttle))
    }

    fn run_level_off(&mut self, t: f64, m: &Meas, s: &LevelOffStep) -> Outcome {
        let StepState::LevelOff {
            mut captured,
            track,
        } = self.step_state.clone()
        else {
            return Outcome::Done;
        };
        let ap = self.profile.autopilot.clone();
        let v_cmd = self.cruise_speed(s.airspeed_m_s);
        if captured.is_none()
            && m.gamma.abs() < ap.level_capture_deg.to_radians()
            && self.n_cmd > 0.5
        {
            captured = Some((s.altitude_m.unwrap_or(m.h), t));
        }
        self.step_state = StepState::LevelOff { captured, track };
        let mu = self.heading_mu(m, track);
        match captured {
            None => {
                let (_, throttle) = self.energy(
                    m,
                    m.h,
                    v_cmd,
                    0.0,
                    ap.climb_rate_max_m_s,
                    ap.sink_rate_max_m_s,
                );
                let n = self.fpa_n(m, 0.0).clamp(s.n_min, s.n_max);
                Outcome::Fly(self.fly(t, m, n, ap.load_factor_rate_g_s, mu, throttle))
            }
            Some((h, t_cap)) => {
                if t - t_cap >= s.settle_s {
                    return Outcome::Done;
                }
                Outcome::Fly(self.path_controls(t, m, h, v_cmd, mu, ap.climb_rate_max_m_s))
            }
        }
    }

    fn run_land(&mut self, t: f64, m: &Meas, s: &LandStep) -> Outcome {
        let StepState::Land(mut l) = self.step_state.clone() else {
            return Outcome::Done;
        };
        let ap = self.profile.autopilot.clone();
        let gs = s.glide_slope_deg.to_radians();
        let mut out = None;
        for _ in 0..4 {
            match l.sub {
                Phase::Approach => {
                    let r = Vector3::new(l.iaf.x - m.pos.x, l.iaf.y - m.pos.y, 0.0);
                    let dist = r.norm();
                    let behind = r.x * m.v.x + r.y * m.v.y < 0.0;
                    if dist < ap.fix_capture_m || (behind && dist < 2.0 * ap.l1_distance_m) {
                        l.sub = Phase::Final;
                        self.set_phase(t, Phase::Final);
                        continue;
                    }
                    let mu = self.l1_mu(m, r);
                    let c = self.path_controls(
                        t,
                        m,
                        s.approach_altitude_m,
                        s.approach_airspeed_m_s + ap.approach_speed_margin_m_s,
                        mu,
                        ap.climb_rate_max_m_s,
                    );
                    out = Some(Outcome::Fly(c));
                    break;
                }
                Phase::Final => {
                    self.extra_cd0 = s.landing_drag_cd0;
                    if m.h <= s.flare_height_m {
                        l.sub = Phase::Flare;
                        l.flare_sink0 = Some((-m.v.z).max(s.flare_sink_rate_m_s));
                        self.set_phase(t, Phase::Flare);
                        continue;
                    }
                    let to_td = Vector3::new(l.td.x - m.pos.x, l.td.y - m.pos.y, 0.0).dot(&l.dir);
                    let h_gp = to_td.max(0.0) * gs.tan();
                    let (h_cmd, hdot_ff) = if h_gp < s.approach_altitude_m {
                        (h_gp, -m.ground_speed * gs.tan())
                    } else {
                        (s.approach_altitude_m, 0.0)
                    };
                    let mu = self.l1_line_mu(m, l.iaf, l.dir);
                    let sink = (m.ground_speed * gs.tan() * 1.5).max(ap.sink_rate_max_m_s);
                    let (gamma, throttle) = self.energy(
                        m,
                        h_cmd,
                        s.approach_airspeed_m_s,
                        hdot_ff,
                        ap.climb_rate_max_m_s,
                        sink,
                    );
                    let n = self.nav_clamp(self.fpa_n(m, gamma));
                    let c = self.fly(t, m, n, ap.load_factor_rate_g_s, mu, throttle);
                    out = Some(Outcome::Fly(c));
                    break;
                }
                Phase::Flare => {
                    if self.state.p.z <= 0.0 {
                        let sink = -self.state.v.z;
                        self.airborne = false;
                        self.push(
                            t,
                            EventKind::Touchdown {
                                sink_rate_m_s: sink,
                            },
                        );
                        let (_, pitch, _) = frames::euler_ned_frd(
                            &self.last_attitude.unwrap_or_else(Rotation3::identity),
                        );
                        l.pitch = pitch;
                        l.azimuth = m.course_az;
                        self.ground_azimuth = m.course_az;
                        l.sub = Phase::Rollout;
                        self.set_phase(t, Phase::Rollout);
                        continue;
                    }
                    let sink0 = l.flare_sink0.unwrap_or(1.0);
                    let frac = (m.h / s.flare_height_m).clamp(0.0, 1.0);
                    let hdot = -(s.flare_sink_rate_m_s + frac * (sink0 - s.flare_sink_rate_m_s));
                    let gamma = (hdot / m.speed.max(1.0)).clamp(-0.5, 0.5).asin();
                    // The flare is faster than the path loop's usual bandwidth: 3x the gain.
                    let k = ap.flare_gain_factor * ap.flight_path_gain_1_s;
                    let n = self.nav_clamp(self.fpa_n_gain(m, gamma, k));
                    let mu = self.heading_mu(m, l.dir.y.atan2(l.dir.x));
                    let c = self.fly(t, m, n, ap.load_factor_rate_g_s, mu, 0.0);
                    out = Some(Outcome::Fly(c));
                    break;
                }
                _ => {
                    // Roll-out: lower the nose, brake once the nose wheel is down, stop, disarm.
                    l.pitch = rate_limit(
                        l.pitch,
                        0.0,
                        ap.derotation_rate_deg_s.to_radians() * self.dt,
                    );
                    let brake = l.pitch.abs() < 1f64.to_radians();
                    if l.stopped_at.is_none() && m.ground_speed < ap.stop_speed_m_s && brake {
                        l.stopped_at = Some(t);
                        self.push(t, EventKind::Stopped);
                        self.set_phase(t, Phase::Landed);
                    }
                    if let Some(ts) = l.stopped_at
                        && t - ts >= s.disarm_after_s
                    {
                        self.disarm();
                        out = Some(Outcome::Done);
                        break;
                    }
                    out = Some(Outcome::Fly(Controls {
                        attitude: AttitudeMode::Ground {
                            azimuth: l.azimuth,
                            pitch: l.pitch,
                        },
                        throttle: 0.0,
                        brake,
                        extra_cd0: s.landing_drag_cd0,
                    }));
                    break;
                }
            }
        }
        self.step_state = StepState::Land(l);
        out.unwrap_or(Outcome::Done)
    }
}
