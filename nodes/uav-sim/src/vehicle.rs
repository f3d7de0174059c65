//! The MAVLink vehicle without sockets: the flight model's samples turned into ArduPlane-style
//! telemetry on the simulation clock, and the answers to what a ground station sends.
//!
//! Units follow each MAVLink field's definition (common.xml): SI floats where the message
//! says so, scaled integers (mm, cm/s, degE7, cdeg, milli-g, mrad/s, mgauss, cdegC, mV, cA)
//! where it does; frames NED/FRD as MAVLink defines them.

// REQUEST_DATA_STREAM, GET_MESSAGE_INTERVAL and REQUEST_AUTOPILOT_CAPABILITIES are deprecated in
// common.xml but ArduPilot still honours them and ground stations still send them.
#![allow(deprecated)]

use crate::streams::{self, Schedule};
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::*;
use morphwing_flight::atmosphere::G0;
use morphwing_flight::frames;
use morphwing_flight::{Event, EventKind, Phase, Profile, ReleaseResponse, Sample, Simulator};
use morphwing_mavlink::frame::{self, CHECKSUM_LEN, HEADER_LEN_V2, STX_V2};
use morphwing_mavlink::{RawFrame, Signer, SigningKey, Version};
use std::collections::BTreeMap;

/// ArduPlane flight-mode numbers (HEARTBEAT custom_mode; ardupilotmega.xml PLANE_MODE).
pub mod plane_mode {
    /// MANUAL.
    pub const MANUAL: u32 = 0;
    /// FLY_BY_WIRE_A.
    pub const FBWA: u32 = 5;
    /// AUTO.
    pub const AUTO: u32 = 10;
    /// LOITER.
    pub const LOITER: u32 = 12;
    /// TAKEOFF.
    pub const TAKEOFF: u32 = 13;
}

/// The ArduPlane mode the vehicle reports in a phase: MANUAL on the ground before the flight,
/// TAKEOFF for the ground run and initial climb, LOITER while holding for the release command,
/// FBWA for the overload manoeuvres (flown stick-in-hand in a real flight test), AUTO otherwise
/// (including the landing, as ArduPlane lands in AUTO).
pub fn mode_of_phase(phase: Phase) -> u32 {
    match phase {
        Phase::PreFlight | Phase::Idle => plane_mode::MANUAL,
        Phase::TakeoffRoll | Phase::Rotate | Phase::InitialClimb => plane_mode::TAKEOFF,
        Phase::ReleaseWait => plane_mode::LOITER,
        Phase::ManoeuvreEntry | Phase::PullUp | Phase::PushOver | Phase::LevelOff => {
            plane_mode::FBWA
        }
        _ => plane_mode::AUTO,
    }
}

/// What the vehicle is and how it starts.
#[derive(Debug, Clone)]
pub struct VehicleConfig {
    /// MAVLink system id (ArduPilot SYSID_THISMAV default 1).
    pub sysid: u8,
    /// MAVLink component id (MAV_COMP_ID_AUTOPILOT1 = 1).
    pub compid: u8,
    /// Stream rates overriding the defaults: message id -> Hz (0: off).
    pub rate_overrides: BTreeMap<u32, f64>,
    /// Start the flight when the first message from a ground station arrives (otherwise at
    /// once).
    pub start_on_gcs: bool,
    /// Unix time of the vehicle's boot, us (SYSTEM_TIME = boot + simulation time).
    pub boot_unix_us: u64,
    /// Noise seed (also reported as the parameter MW_SEED).
    pub seed: u64,
    /// MAVLink 2 signing key: every frame sent is signed (the signature timestamp follows the
    /// vehicle clock, boot + simulation time, so a batch run signs deterministically).
    pub signing_key: Option<SigningKey>,
    /// Signing link id written into the signatures (ArduPilot: the MAVLink channel, 0 first).
    pub signing_link_id: u8,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        Self {
            sysid: 1,
            compid: 1,
            rate_overrides: BTreeMap::new(),
            start_on_gcs: false,
            boot_unix_us: 1_767_225_600_000_000, // 2026-01-01T00:00:00Z, fixed for batch runs
            seed: 0,
            signing_key: None,
            signing_link_id: 0,
        }
    }
}

/// A frame to send: a dialect message, or a raw payload (for answers about ids the dialect does
/// not know, such as a COMMAND_ACK for an unknown command).
#[derive(Debug, Clone, PartialEq)]
pub enum Outgoing {
    /// A decoded message.
    Msg(Box<MavMessage>),
    /// A raw payload of message `msgid`.
    Raw {
        /// Message id.
        msgid: u32,
        /// Payload bytes.
        payload: Vec<u8>,
    },
}

impl Outgoing {
    /// Wraps a dialect message.
    pub fn msg(m: MavMessage) -> Self {
        Outgoing::Msg(Box::new(m))
    }
}

/// The simulated vehicle's MAVLink side.
#[derive(Debug)]
pub struct Vehicle {
    sim: Simulator,
    cfg: VehicleConfig,
    schedule: Schedule,
    tick: u64,
    dt_us: u64,
    seq: u8,
    signer: Option<Signer>,
    last: Option<Sample>,
    wing_rel: Option<(u32, Vec<u64>)>,
    gcs_seen: bool,
    /// COMMAND_LONG / COMMAND_INT messages answered so far.
    pub commands_handled: u64,
}

fn text50(s: &str) -> mavlink::types::CharArray<50> {
    let mut b = [0u8; 50];
    let n = s.len().min(50);
    b[..n].copy_from_slice(&s.as_bytes()[..n]);
    b.into()
}

fn name10(s: &str) -> mavlink::types::CharArray<10> {
    let mut b = [0u8; 10];
    let n = s.len().min(10);
    b[..n].copy_from_slice(&s.as_bytes()[..n]);
    b.into()
}

fn name16(s: &str) -> mavlink::types::CharArray<16> {
    let mut b = [0u8; 16];
    let n = s.len().min(16);
    b[..n].copy_from_slice(&s.as_bytes()[..n]);
    b.into()
}

fn sat_i16(v: f64) -> i16 {
    v.round().clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

fn deg_e7(rad: f64) -> i32 {
    (rad.to_degrees() * 1e7).round() as i32
}

fn cdeg_0_36000(rad: f64) -> u16 {
    ((rad.to_degrees().rem_euclid(360.0) * 100.0).round() as u32 % 36000) as u16
}

/// The answer to a command: its result and the messages that come with it.
struct CommandAnswer {
    result: MavResult,
    extra: Vec<MavMessage>,
}

impl Vehicle {
    /// A vehicle flying `profile` with noise seed `seed`.
    pub fn new(profile: Profile, cfg: VehicleConfig) -> Self {
        let sim = Simulator::new(profile, cfg.seed);
        let dt_us = (sim.dt() * 1e6).round().max(1.0) as u64;
        let schedule = Schedule::new(dt_us, &cfg.rate_overrides);
        let signer = cfg.signing_key.clone().map(|k| {
            Signer::new(
                k,
                cfg.signing_link_id,
                (cfg.boot_unix_us as i64).saturating_mul(1000),
            )
        });
        let mut v = Self {
            sim,
            schedule,
            tick: 0,
            dt_us,
            seq: 0,
            signer,
            last: None,
            wing_rel: None,
            gcs_seen: false,
            commands_handled: 0,
            cfg,
        };
        if !v.cfg.start_on_gcs {
            v.sim.start_flight();
        }
        v
    }

    /// The flight simulator.
    pub fn sim(&self) -> &Simulator {
        &self.sim
    }

    /// The latest sample.
    pub fn last_sample(&self) -> Option<&Sample> {
        self.last.as_ref()
    }

    /// Simulation time of the next tick, us since boot.
    pub fn time_us(&self) -> u64 {
        self.tick * self.dt_us
    }

    /// The simulation step, us.
    pub fn dt_us(&self) -> u64 {
        self.dt_us
    }

    /// Whether the flight has ended (landed, stopped, disarmed after the last step).
    pub fn finished(&self) -> bool {
        self.sim.finished()
    }

    /// Whether a ground station has been heard.
    pub fn gcs_seen(&self) -> bool {
        self.gcs_seen
    }

    /// Starts the flight now if it has not started.
    pub fn start_flight(&mut self) {
        self.sim.start_flight();
    }

    /// The vehicle's identity.
    pub fn config(&self) -> &VehicleConfig {
        &self.cfg
    }

    /// Unix time of the vehicle clock (boot + simulation time), ns.
    pub fn unix_time_ns(&self) -> i64 {
        (self.cfg.boot_unix_us.saturating_add(self.time_us()) as i64).saturating_mul(1000)
    }

    /// Whether outgoing frames are signed.
    pub fn signing(&self) -> bool {
        self.signer.is_some()
    }

    /// Moves the signature clock forward to `unix_ns` (the wall clock of a live run, so that
    /// signatures never fall behind real time when `--speedup` is below 1); it never goes back.
    pub fn advance_signing_clock(&mut self, unix_ns: i64) {
        if let Some(s) = &mut self.signer {
            s.update_clock(unix_ns);
        }
    }

    /// Encodes `out` as a MAVLink 2 frame with the vehicle's next sequence number, signed when
    /// signing is on. `None` (nothing sent, the sequence number not used) for a raw payload of a
    /// message id the dialect does not know or longer than 255 bytes.
    pub fn encode(&mut self, out: &Outgoing) -> Option<RawFrame> {
        let (sysid, compid, seq) = (self.cfg.sysid, self.cfg.compid, self.seq);
        let frame = match out {
            Outgoing::Msg(m) => frame::encode_frame(Version::V2, seq, sysid, compid, m.as_ref()),
            Outgoing::Raw { msgid, payload } => {
                let f = raw_frame(seq, sysid, compid, *msgid, payload);
                if f.is_none() {
                    tracing::error!(msgid, len = payload.len(), "raw payload not encodable");
                }
                f?
            }
        };
        self.seq = self.seq.wrapping_add(1);
        let now = self.unix_time_ns();
        Some(match &mut self.signer {
            Some(s) => {
                s.update_clock(now);
                s.sign(&frame)
            }
            None => frame,
        })
    }

    /// Advances the simulation one step and returns what is due at that step's time: event
    /// messages first (STATUSTEXT, NAMED_VALUE_INT "WING_REL"), then the periodic telemetry.
    pub fn tick(&mut self) -> Vec<Outgoing> {
        let now_us = self.time_us();
        let sample = self.sim.step();
        let events = self.sim.drain_events();
        self.tick += 1;
        let mut out = Vec::new();
        for e in &events {
            self.event_messages(e, &mut out);
        }
        if let Some((t_ms, pending)) = &mut self.wing_rel {
            let t_ms = *t_ms;
            while pending.first().is_some_and(|&due| due <= now_us) {
                pending.remove(0);
                out.push(Outgoing::msg(MavMessage::NAMED_VALUE_INT(
                    NAMED_VALUE_INT_DATA {
                        time_boot_ms: t_ms,
                        value: 1,
                        name: name10("WING_REL"),
                    },
                )));
            }
        }
        for id in self.schedule.due(now_us) {
            if let Some(m) = self.periodic(id, &sample, now_us) {
                out.push(Outgoing::msg(m));
            }
        }
        self.last = Some(sample);
        out
    }

    fn statustext(severity: MavSeverity, text: &str) -> Outgoing {
        Outgoing::msg(MavMessage::STATUSTEXT(STATUSTEXT_DATA {
            severity,
            text: text50(text),
            id: 0,
            chunk_seq: 0,
        }))
    }

    fn event_messages(&mut self, e: &Event, out: &mut Vec<Outgoing>) {
        use MavSeverity::*;
        let t_ms = (e.t_s * 1000.0).round() as u32;
        match &e.kind {
            EventKind::FlightStarted => {
                out.push(Self::statustext(MAV_SEVERITY_INFO, "Flight test started"))
            }
            EventKind::StepStarted { index, kind } => out.push(Self::statustext(
                MAV_SEVERITY_INFO,
                &format!("Step {index}: {kind}"),
            )),
            EventKind::Armed => out.push(Self::statustext(MAV_SEVERITY_INFO, "Throttle armed")),
            EventKind::Disarmed => {
                out.push(Self::statustext(MAV_SEVERITY_INFO, "Throttle disarmed"))
            }
            EventKind::LiftOff => out.push(Self::statustext(
                MAV_SEVERITY_INFO,
                "Takeoff complete: airborne",
            )),
            EventKind::Touchdown { sink_rate_m_s } => out.push(Self::statustext(
                MAV_SEVERITY_INFO,
                &format!("Touchdown, sink rate {sink_rate_m_s:.2} m/s"),
            )),
            EventKind::WingReleased { commanded } => {
                out.push(Self::statustext(MAV_SEVERITY_NOTICE, "Wing released"));
                tracing::info!(t_s = e.t_s, commanded, "wing released");
                // NAMED_VALUE_INT WING_REL at the release and again every second for 5 s.
                let t_us = (e.t_s * 1e6).round() as u64;
                let pending = (0..=5).map(|k| t_us + k * 1_000_000).collect();
                self.wing_rel = Some((t_ms, pending));
            }
            EventKind::WingDeployed => {
                out.push(Self::statustext(MAV_SEVERITY_INFO, "Wing span deployed"))
            }
            EventKind::ReleaseCommandTimeout => out.push(Self::statustext(
                MAV_SEVERITY_WARNING,
                "No release command: continuing with the wing stowed",
            )),
            EventKind::LoadFactorLimited {
                commanded_g,
                achievable_g,
            } => out.push(Self::statustext(
                MAV_SEVERITY_WARNING,
                &format!("Lift limit: {commanded_g:.2} g asked, {achievable_g:.2} g flown"),
            )),
            EventKind::Stopped => {
                out.push(Self::statustext(MAV_SEVERITY_INFO, "Landed and stopped"))
            }
            EventKind::FlightComplete => out.push(Self::statustext(
                MAV_SEVERITY_NOTICE,
                "Flight test complete",
            )),
            EventKind::TimedOut => out.push(Self::statustext(
                MAV_SEVERITY_CRITICAL,
                "Flight time limit reached",
            )),
            EventKind::GustStarted { .. } | EventKind::PhaseChanged { .. } => {}
        }
    }

    fn base_mode(&self, mode: u32, armed: bool) -> MavModeFlag {
        let mut f = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        match mode {
            plane_mode::MANUAL => f |= MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
            plane_mode::FBWA => f |= MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED,
            _ => {
                f |= MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED
            }
        }
        if armed {
            f |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        f
    }

    fn heartbeat(&self, s: &Sample) -> MavMessage {
        let mode = mode_of_phase(s.phase);
        let flying = s.airborne || (s.armed && s.velocity_enu_m_s.norm() > 3.0);
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: mode,
            mavtype: MavType::MAV_TYPE_FIXED_WING,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: self.base_mode(mode, s.armed),
            // ArduPlane: ACTIVE while flying, STANDBY otherwise.
            system_status: if flying {
                MavState::MAV_STATE_ACTIVE
            } else {
                MavState::MAV_STATE_STANDBY
            },
            mavlink_version: 3,
        })
    }

    fn sensors() -> MavSysStatusSensor {
        MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_MAG
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_YAW_POSITION
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
            | MavSysStatusSensor::MAV_SYS_STATUS_AHRS
            | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_BATTERY
    }

    /// Builds periodic message `id` from sample `s` at simulation time `t_us`.
    fn periodic(&self, id: u32, s: &Sample, t_us: u64) -> Option<MavMessage> {
        let t_ms = (t_us / 1000) as u32;
        let home = self.sim.home();
        let v_ned = frames::enu_to_ned(&s.velocity_enu_m_s);
        let q = frames::quaternion_ned_frd(&s.attitude_enu_flu.to_rotation_matrix());
        let rates = s.body_rate_frd_rad_s;
        let imu = &s.imu;
        let m = match id {
            0 => self.heartbeat(s),
            1 => {
                let sensors = Self::sensors();
                MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                    onboard_control_sensors_present: sensors,
                    onboard_control_sensors_enabled: sensors,
                    onboard_control_sensors_health: sensors,
                    load: 200,
                    voltage_battery: (s.battery.voltage_v * 1000.0).round().clamp(0.0, 65534.0)
                        as u16,
                    current_battery: sat_i16(s.battery.current_a * 100.0),
                    drop_rate_comm: 0,
                    errors_comm: 0,
                    errors_count1: 0,
                    errors_count2: 0,
                    errors_count3: 0,
                    errors_count4: 0,
                    battery_remaining: (s.battery.remaining * 100.0).round() as i8,
                    onboard_control_sensors_present_extended: MavSysStatusSensorExtended::empty(),
                    onboard_control_sensors_enabled_extended: MavSysStatusSensorExtended::empty(),
                    onboard_control_sensors_health_extended: MavSysStatusSensorExtended::empty(),
                })
            }
            2 => MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
                time_unix_usec: self.cfg.boot_unix_us + t_us,
                time_boot_ms: t_ms,
            }),
            24 => {
                let g = &s.gps;
                let vel = (g.velocity_ned_m_s.x.powi(2) + g.velocity_ned_m_s.y.powi(2)).sqrt();
                MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
                    time_usec: t_us,
                    lat: deg_e7(g.position.lat),
                    lon: deg_e7(g.position.lon),
                    alt: (g.position.alt_amsl * 1000.0).round() as i32,
                    eph: 70,
                    epv: 110,
                    vel: (vel * 100.0).round().clamp(0.0, 65534.0) as u16,
                    cog: cdeg_0_36000(g.velocity_ned_m_s.y.atan2(g.velocity_ned_m_s.x)),
                    fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
                    satellites_visible: 14,
                    alt_ellipsoid: (g.position.alt_amsl * 1000.0).round() as i32,
                    h_acc: 300,
                    v_acc: 500,
                    vel_acc: 100,
                    hdg_acc: 0,
                    yaw: 0,
                })
            }
            26 => MavMessage::SCALED_IMU(SCALED_IMU_DATA {
                time_boot_ms: t_ms,
                // ArduPilot: accel * 1000 / GRAVITY_MSS (milli-g), gyro * 1000 (mrad/s).
                xacc: sat_i16(imu.accel_frd_m_s2.x * 1000.0 / G0),
                yacc: sat_i16(imu.accel_frd_m_s2.y * 1000.0 / G0),
                zacc: sat_i16(imu.accel_frd_m_s2.z * 1000.0 / G0),
                xgyro: sat_i16(imu.gyro_frd_rad_s.x * 1000.0),
                ygyro: sat_i16(imu.gyro_frd_rad_s.y * 1000.0),
                zgyro: sat_i16(imu.gyro_frd_rad_s.z * 1000.0),
                xmag: sat_i16(imu.mag_frd_gauss.x * 1000.0),
                ymag: sat_i16(imu.mag_frd_gauss.y * 1000.0),
                zmag: sat_i16(imu.mag_frd_gauss.z * 1000.0),
                temperature: sat_i16((imu.temperature_k - 273.15) * 100.0),
            }),
            27 => MavMessage::RAW_IMU(RAW_IMU_DATA {
                time_usec: t_us,
                xacc: sat_i16(imu.accel_frd_m_s2.x * 1000.0 / G0),
                yacc: sat_i16(imu.accel_frd_m_s2.y * 1000.0 / G0),
                zacc: sat_i16(imu.accel_frd_m_s2.z * 1000.0 / G0),
                xgyro: sat_i16(imu.gyro_frd_rad_s.x * 1000.0),
                ygyro: sat_i16(imu.gyro_frd_rad_s.y * 1000.0),
                zgyro: sat_i16(imu.gyro_frd_rad_s.z * 1000.0),
                xmag: sat_i16(imu.mag_frd_gauss.x * 1000.0),
                ymag: sat_i16(imu.mag_frd_gauss.y * 1000.0),
                zmag: sat_i16(imu.mag_frd_gauss.z * 1000.0),
                id: 0,
                temperature: sat_i16((imu.temperature_k - 273.15) * 100.0),
            }),
            29 => MavMessage::SCALED_PRESSURE(SCALED_PRESSURE_DATA {
                time_boot_ms: t_ms,
                press_abs: (imu.abs_pressure_pa / 100.0) as f32,
                press_diff: (imu.diff_pressure_pa / 100.0) as f32,
                temperature: sat_i16((imu.temperature_k - 273.15) * 100.0),
                temperature_press_diff: sat_i16((imu.temperature_k - 273.15) * 100.0),
            }),
            30 => MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: t_ms,
                roll: s.roll_rad as f32,
                pitch: s.pitch_rad as f32,
                yaw: s.yaw_rad as f32,
                rollspeed: rates.x as f32,
                pitchspeed: rates.y as f32,
                yawspeed: rates.z as f32,
            }),
            31 => MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
                time_boot_ms: t_ms,
                q1: q.w as f32,
                q2: q.i as f32,
                q3: q.j as f32,
                q4: q.k as f32,
                rollspeed: rates.x as f32,
                pitchspeed: rates.y as f32,
                yawspeed: rates.z as f32,
                repr_offset_q: [0.0; 4],
            }),
            32 => MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: t_ms,
                x: s.position_enu_m.y as f32,
                y: s.position_enu_m.x as f32,
                z: -s.position_enu_m.z as f32,
                vx: v_ned.x as f32,
                vy: v_ned.y as f32,
                vz: v_ned.z as f32,
            }),
            33 => MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms: t_ms,
                lat: deg_e7(s.geodetic.lat),
                lon: deg_e7(s.geodetic.lon),
                alt: (s.geodetic.alt_amsl * 1000.0).round() as i32,
                relative_alt: (s.position_enu_m.z * 1000.0).round() as i32,
                vx: sat_i16(v_ned.x * 100.0),
                vy: sat_i16(v_ned.y * 100.0),
                vz: sat_i16(v_ned.z * 100.0),
                hdg: cdeg_0_36000(s.yaw_rad),
            }),
            74 => MavMessage::VFR_HUD(VFR_HUD_DATA {
                // ArduPilot reports the airspeed sensor (indicated ~ equivalent airspeed).
                airspeed: s.equivalent_airspeed_m_s as f32,
                groundspeed: (v_ned.x.powi(2) + v_ned.y.powi(2)).sqrt() as f32,
                alt: s.geodetic.alt_amsl as f32,
                climb: s.velocity_enu_m_s.z as f32,
                heading: (s.yaw_rad.to_degrees().rem_euclid(360.0).round() as i16) % 360,
                throttle: (s.throttle * 100.0).round() as u16,
            }),
            105 => MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
                time_usec: t_us,
                xacc: imu.accel_frd_m_s2.x as f32,
                yacc: imu.accel_frd_m_s2.y as f32,
                zacc: imu.accel_frd_m_s2.z as f32,
                xgyro: imu.gyro_frd_rad_s.x as f32,
                ygyro: imu.gyro_frd_rad_s.y as f32,
                zgyro: imu.gyro_frd_rad_s.z as f32,
                xmag: imu.mag_frd_gauss.x as f32,
                ymag: imu.mag_frd_gauss.y as f32,
                zmag: imu.mag_frd_gauss.z as f32,
                abs_pressure: (imu.abs_pressure_pa / 100.0) as f32,
                // The pitot's differential pressure (MAVLink: "Differential pressure", hPa).
                diff_pressure: (imu.diff_pressure_pa / 100.0) as f32,
                pressure_alt: imu.pressure_altitude_m as f32,
                temperature: (imu.temperature_k - 273.15) as f32,
                fields_updated: HighresImuUpdatedFlags::all(),
                id: 0,
            }),
            147 => {
                let b = &s.battery;
                let cells = self.sim.profile().battery.cells.clamp(1, 10) as usize;
                let mut voltages = [u16::MAX; 10];
                let cell_mv = (b.voltage_v * 1000.0 / cells as f64)
                    .round()
                    .clamp(0.0, 65534.0) as u16;
                for v in voltages.iter_mut().take(cells) {
                    *v = cell_mv;
                }
                MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
                    current_consumed: b.consumed_mah.round() as i32,
                    energy_consumed: -1,
                    temperature: i16::MAX,
                    voltages,
                    current_battery: sat_i16(b.current_a * 100.0),
                    id: 0,
                    battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
                    mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
                    battery_remaining: (b.remaining * 100.0).round() as i8,
                    time_remaining: 0,
                    charge_state: MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
                    voltages_ext: [0; 4],
                    mode: MavBatteryMode::MAV_BATTERY_MODE_UNKNOWN,
                    fault_bitmask: MavBatteryFault::empty(),
                })
            }
            242 => MavMessage::HOME_POSITION(HOME_POSITION_DATA {
                latitude: deg_e7(home.lat),
                longitude: deg_e7(home.lon),
                altitude: (home.alt_amsl * 1000.0).round() as i32,
                x: 0.0,
                y: 0.0,
                z: 0.0,
                q: [1.0, 0.0, 0.0, 0.0],
                approach_x: 0.0,
                approach_y: 0.0,
                approach_z: 0.0,
                time_usec: t_us,
            }),
            _ => return None,
        };
        Some(m)
    }

    fn autopilot_version(&self) -> MavMessage {
        let ver = env!("CARGO_PKG_VERSION");
        let mut parts = ver.split('.').map(|p| p.parse::<u32>().unwrap_or(0));
        let (maj, min, pat) = (
            parts.next().unwrap_or(0),
            parts.next().unwrap_or(0),
            parts.next().unwrap_or(0),
        );
        MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
            capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_GRIPPER,
            uid: u64::from(self.cfg.sysid),
            // major.minor.patch, FIRMWARE_VERSION_TYPE_DEV (0).
            flight_sw_version: (maj << 24) | (min << 16) | (pat << 8),
            middleware_sw_version: 0,
            os_sw_version: 0,
            board_version: 0,
            vendor_id: 0,
            product_id: 0,
            flight_custom_version: [0; 8],
            middleware_custom_version: [0; 8],
            os_custom_version: [0; 8],
            uid2: [0; 18],
        })
    }

    fn params(&self) -> Vec<(&'static str, f32)> {
        vec![
            ("SYSID_THISMAV", f32::from(self.cfg.sysid)),
            ("MW_SEED", self.cfg.seed as f32),
            ("MW_SIM_DT", self.sim.dt() as f32),
        ]
    }

    fn param_value(&self, index: usize) -> Option<MavMessage> {
        let params = self.params();
        let (name, value) = *params.get(index)?;
        Some(MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: value,
            param_count: params.len() as u16,
            param_index: index as u16,
            param_id: name16(name),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        }))
    }

    fn addressed(&self, target_system: u8, target_component: u8) -> bool {
        (target_system == 0 || target_system == self.cfg.sysid)
            && (target_component == 0 || target_component == self.cfg.compid)
    }

    /// Handles one frame from a ground station; returns the answers to send.
    pub fn handle(&mut self, frame: &RawFrame) -> Vec<Outgoing> {
        let (sysid, compid) = (frame.sysid(), frame.compid());
        if sysid == self.cfg.sysid && compid == self.cfg.compid {
            // Our own frame reflected back (a loop): ignore.
            return Vec::new();
        }
        if !self.gcs_seen {
            self.gcs_seen = true;
            tracing::info!(sysid, compid, "ground station heard");
            if self.cfg.start_on_gcs && !self.sim.flight_started() {
                self.sim.start_flight();
            }
        }
        let header = MavHeader {
            system_id: u32::from(sysid),
            component_id: compid,
            sequence: frame.seq(),
        };
        match frame.decode() {
            Ok(msg) => self.handle_message(header, &msg),
            Err(e) => {
                if frame.msgid() == 76 || frame.msgid() == 75 {
                    return self.unknown_command(frame);
                }
                tracing::debug!(msgid = frame.msgid(), error = %e, "undecodable frame ignored");
                Vec::new()
            }
        }
    }

    /// A COMMAND_LONG/COMMAND_INT whose command id the dialect does not know: answer
    /// MAV_RESULT_UNSUPPORTED with a raw COMMAND_ACK.
    fn unknown_command(&mut self, frame: &RawFrame) -> Vec<Outgoing> {
        // COMMAND_LONG: 7 floats, then command (u16), target_system, target_component.
        // COMMAND_INT: 4 floats, 2 i32, 1 float, then command, target_system, target_component.
        // MAVLink 2 trims trailing zeros: pad the payload back.
        let mut p = [0u8; 35];
        let got = frame.payload();
        let n = got.len().min(p.len());
        p[..n].copy_from_slice(&got[..n]);
        let off = 28;
        let command = u16::from_le_bytes([p[off], p[off + 1]]);
        let (ts, tc) = (p[off + 2], p[off + 3]);
        if !self.addressed(ts, tc) {
            return Vec::new();
        }
        tracing::info!(command, "unknown command: UNSUPPORTED");
        let mut payload = Vec::with_capacity(10);
        payload.extend_from_slice(&command.to_le_bytes());
        payload.push(MavResult::MAV_RESULT_UNSUPPORTED as u8);
        payload.push(0); // progress
        payload.extend_from_slice(&0i32.to_le_bytes()); // result_param2
        payload.push(frame.sysid());
        payload.push(frame.compid());
        while payload.last() == Some(&0) && payload.len() > 1 {
            payload.pop();
        }
        vec![Outgoing::Raw { msgid: 77, payload }]
    }

    fn ack(&self, header: MavHeader, command: MavCmd, result: MavResult) -> Outgoing {
        Outgoing::msg(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command,
            result,
            progress: 0,
            result_param2: 0,
            target_system: header.system_id as u8,
            target_component: header.component_id,
        }))
    }

    fn handle_message(&mut self, header: MavHeader, msg: &MavMessage) -> Vec<Outgoing> {
        let now_us = self.time_us();
        match msg {
            MavMessage::COMMAND_LONG(c) => {
                if !self.addressed(c.target_system, c.target_component) {
                    return Vec::new();
                }
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ];
                self.command(header, c.command, p)
            }
            MavMessage::COMMAND_INT(c) => {
                if !self.addressed(c.target_system, c.target_component) {
                    return Vec::new();
                }
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                ];
                self.command(header, c.command, p)
            }
            MavMessage::REQUEST_DATA_STREAM(r) => {
                if !self.addressed(r.target_system, r.target_component) {
                    return Vec::new();
                }
                // ArduPilot: start_stop 0 stops, 1 sets req_message_rate (Hz), other values
                // are ignored; ALL sets every stream group.
                let hz = match r.start_stop {
                    0 => 0.0,
                    1 => f64::from(r.req_message_rate),
                    _ => return Vec::new(),
                };
                let n = self.schedule.set_group(r.req_stream_id as u8, hz, now_us);
                tracing::info!(
                    stream = r.req_stream_id as u8,
                    hz,
                    messages = n,
                    "REQUEST_DATA_STREAM"
                );
                Vec::new()
            }
            MavMessage::PARAM_REQUEST_LIST(r) => {
                if !self.addressed(r.target_system, r.target_component) {
                    return Vec::new();
                }
                (0..self.params().len())
                    .filter_map(|i| self.param_value(i))
                    .map(Outgoing::msg)
                    .collect()
            }
            MavMessage::PARAM_REQUEST_READ(r) => {
                if !self.addressed(r.target_system, r.target_component) {
                    return Vec::new();
                }
                let index = if r.param_index >= 0 {
                    Some(r.param_index as usize)
                } else {
                    let want = r
                        .param_id
                        .to_str()
                        .unwrap_or("")
                        .trim_end_matches('\0')
                        .to_string();
                    self.params().iter().position(|(n, _)| *n == want)
                };
                index
                    .and_then(|i| self.param_value(i))
                    .map(Outgoing::msg)
                    .into_iter()
                    .collect()
            }
            MavMessage::PARAM_SET(r) => {
                if !self.addressed(r.target_system, r.target_component) {
                    return Vec::new();
                }
                // Read-only parameters: answer with the current value, as ArduPilot does when a
                // set is refused.
                let want = r
                    .param_id
                    .to_str()
                    .unwrap_or("")
                    .trim_end_matches('\0')
                    .to_string();
                self.params()
                    .iter()
                    .position(|(n, _)| *n == want)
                    .and_then(|i| self.param_value(i))
                    .map(Outgoing::msg)
                    .into_iter()
                    .collect()
            }
            MavMessage::MISSION_REQUEST_LIST(r) => {
                if !self.addressed(r.target_system, r.target_component) {
                    return Vec::new();
                }
                vec![Outgoing::msg(MavMessage::MISSION_COUNT(
                    MISSION_COUNT_DATA {
                        count: 0,
                        target_system: header.system_id as u8,
                        target_component: header.component_id,
                        mission_type: r.mission_type,
                        opaque_id: 0,
                    },
                ))]
            }
            MavMessage::TIMESYNC(ts) => {
                if ts.tc1 != 0 {
                    return Vec::new();
                }
                vec![Outgoing::msg(MavMessage::TIMESYNC(TIMESYNC_DATA {
                    tc1: (now_us * 1000) as i64,
                    ts1: ts.ts1,
                    target_system: header.system_id as u8,
                    target_component: header.component_id,
                }))]
            }
            _ => Vec::new(),
        }
    }

    fn command(&mut self, header: MavHeader, cmd: MavCmd, p: [f32; 7]) -> Vec<Outgoing> {
        self.commands_handled += 1;
        let answer = self.answer(cmd, p);
        tracing::info!(command = ?cmd, result = ?answer.result, "command");
        let mut out = vec![self.ack(header, cmd, answer.result)];
        out.extend(answer.extra.into_iter().map(Outgoing::msg));
        out
    }

    fn answer(&mut self, cmd: MavCmd, p: [f32; 7]) -> CommandAnswer {
        use MavResult::*;
        let now_us = self.time_us();
        let done = |result: MavResult| CommandAnswer {
            result,
            extra: Vec::new(),
        };
        match cmd {
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let id = p[0] as u32;
                let iv = p[1] as i64;
                let ok = match iv {
                    0 => self.schedule.reset(id, now_us),
                    i if i < 0 => self.schedule.set_interval(id, None, now_us),
                    i => self.schedule.set_interval(id, Some(i as u64), now_us),
                };
                // ArduPilot answers FAILED for a message it cannot stream.
                done(if ok {
                    MAV_RESULT_ACCEPTED
                } else {
                    MAV_RESULT_FAILED
                })
            }
            MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => {
                let id = p[0] as u32;
                let interval_us = match self.schedule.interval(id) {
                    Some(Some(iv)) => iv.min(i32::MAX as u64) as i32,
                    Some(None) => -1,
                    None => 0,
                };
                CommandAnswer {
                    result: MAV_RESULT_ACCEPTED,
                    extra: vec![MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
                        interval_us,
                        message_id: id.min(u32::from(u16::MAX)) as u16,
                    })],
                }
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                let id = p[0] as u32;
                let msg = if id == 148 {
                    Some(self.autopilot_version())
                } else {
                    self.last
                        .clone()
                        .and_then(|s| self.periodic(id, &s, now_us))
                };
                match msg {
                    Some(m) => CommandAnswer {
                        result: MAV_RESULT_ACCEPTED,
                        extra: vec![m],
                    },
                    None => done(if streams::lookup(id).is_some() {
                        MAV_RESULT_TEMPORARILY_REJECTED
                    } else {
                        MAV_RESULT_FAILED
                    }),
                }
            }
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => CommandAnswer {
                result: MAV_RESULT_ACCEPTED,
                extra: vec![self.autopilot_version()],
            },
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                if p[0] >= 0.5 {
                    self.sim_arm();
                    done(MAV_RESULT_ACCEPTED)
                } else if self.sim_disarm() {
                    done(MAV_RESULT_ACCEPTED)
                } else {
                    // ArduPilot refuses to disarm in flight with FAILED.
                    done(MAV_RESULT_FAILED)
                }
            }
            MavCmd::MAV_CMD_DO_GRIPPER => {
                // The wing protocol: gripper instance 1 is the dragrope, action 0 releases it.
                let instance = p[0].round() as i32;
                let action = p[1].round() as i32;
                if instance != 1 || action != 0 {
                    return done(MAV_RESULT_DENIED);
                }
                match self.sim_release() {
                    ReleaseResponse::Accepted => done(MAV_RESULT_ACCEPTED),
                    ReleaseResponse::AlreadyReleased => done(MAV_RESULT_DENIED),
                }
            }
            _ => done(MAV_RESULT_UNSUPPORTED),
        }
    }

    /// Asks the flight model for the release; a release done at once emits its event now, and
    /// the next tick turns it into STATUSTEXT and WING_REL.
    fn sim_release(&mut self) -> ReleaseResponse {
        self.sim.request_release()
    }

    fn sim_arm(&mut self) {
        self.sim.arm();
    }

    fn sim_disarm(&mut self) -> bool {
        self.sim.disarm()
    }

    /// The message id -> Hz overrides parsed from `NAME=HZ` or `ID=HZ` strings.
    pub fn parse_rate(spec: &str) -> Result<(u32, f64), String> {
        let (k, v) = spec
            .split_once('=')
            .ok_or_else(|| format!("`{spec}`: expected MESSAGE=HZ, e.g. HIGHRES_IMU=20"))?;
        let id = match k.trim().parse::<u32>() {
            Ok(id) => streams::lookup(id).map(|p| p.id),
            Err(_) => streams::lookup_name(k.trim()).map(|p| p.id),
        }
        .ok_or_else(|| {
            let names: Vec<&str> = streams::CATALOGUE.iter().map(|p| p.name).collect();
            format!(
                "`{k}` is not a message the vehicle streams (one of {})",
                names.join(", ")
            )
        })?;
        let hz: f64 = v
            .trim()
            .parse()
            .map_err(|_| format!("`{v}` in `{spec}` is not a rate in Hz"))?;
        if !(hz.is_finite() && hz >= 0.0) {
            return Err(format!("`{spec}`: the rate must be >= 0 Hz"));
        }
        Ok((id, hz))
    }
}

/// A MAVLink 2 frame (unsigned) of a raw `payload` of message `msgid`, for contents the dialect's
/// types cannot hold (a COMMAND_ACK for a command id the dialect does not know). `None` for an
/// unknown message id or a payload the dialect does not allow.
///
/// Adapter: `morphwing_mavlink::FrameEncoder` encodes typed messages only; this goes once it has
/// a raw-payload encoder.
fn raw_frame(seq: u8, sysid: u8, compid: u8, msgid: u32, payload: &[u8]) -> Option<RawFrame> {
    let info = morphwing_mavlink::dialect::msg_info(msgid)?;
    let len = u8::try_from(payload.len()).ok()?;
    let id = msgid.to_le_bytes();
    let mut b = Vec::with_capacity(HEADER_LEN_V2 + payload.len() + CHECKSUM_LEN);
    b.extend_from_slice(&[STX_V2, len, 0, 0, seq, sysid, compid, id[0], id[1], id[2]]);
    b.extend_from_slice(payload);
    let crc = morphwing_mavlink::crc::frame_crc(&b[1..], info.crc_extra);
    b.extend_from_slice(&crc.to_le_bytes());
    RawFrame::from_bytes(&b).ok()
}
