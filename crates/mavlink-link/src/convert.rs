//! Conversion of MAVLink frames to the ROS messages the bridge publishes, exactly as MAVROS
//! converts them (plugins `sys_status.cpp`, `imu.cpp`, `global_position.cpp`, `vfr_hud.cpp`,
//! `sys_time.cpp`), with REP-103 frames and SI units. The same code serves the live bridge and
//! the offline tlog conversion.
//!
//! Differences from MAVROS, on purpose:
//! - header stamps are the receive time (tlog: the record time); the vehicle's time is kept in
//!   `time_reference` (SYSTEM_TIME) and in the raw frames on `mavlink/from`;
//! - NavSatFix.altitude: see [`crate::geoid`] (AMSL by default, ellipsoid with a geoid grid);
//! - BatteryState: unknown current / remaining (-1 in MAVLink) are NaN (MAVROS passes -0.01);
//! - STATUSTEXT chunks (MAVLink 2 `id`/`chunk_seq`) are joined into one message.

use std::collections::HashMap;

use mavlink::dialects::ardupilotmega as apm;
use morphwing_msgs::builtin_interfaces::msg::Time;
use morphwing_msgs::geometry_msgs::msg::{Quaternion, Vector3};
use morphwing_msgs::msg::{Airdata, MavlinkFrame, StatusText, VehicleState};
use morphwing_msgs::sensor_msgs::msg::{BatteryState, Imu, NavSatFix, NavSatStatus, TimeReference};
use morphwing_msgs::std_msgs::msg::{Empty, Float64, Header};
use morphwing_msgs::{CdrError, RosMessage};

use crate::dialect::MavMessage;
use crate::frame::{FrameCheck, RawFrame};
use crate::frames::{Quat, frd_to_flu, ned_aircraft_to_enu_baselink, quaternion_from_rpy};
use crate::geoid::AltitudeReference;
use crate::modes;

/// Standard gravity for milli-g accelerations [m/s^2] (MAVROS `MILLIG_TO_MS2 = 9.80665 / 1000`).
pub const G0: f64 = 9.80665;

/// Topic names, relative to the bridge namespace unless absolute.
pub mod topics {
    /// VehicleState (latched).
    pub const STATE: &str = "state";
    /// sensor_msgs/Imu, orientation ENU/FLU.
    pub const IMU_DATA: &str = "imu/data";
    /// sensor_msgs/Imu without orientation.
    pub const IMU_DATA_RAW: &str = "imu/data_raw";
    /// sensor_msgs/NavSatFix.
    pub const GLOBAL: &str = "global_position/global";
    /// std_msgs/Float64, altitude above home [m].
    pub const REL_ALT: &str = "global_position/rel_alt";
    /// morphwing_msgs/Airdata.
    pub const AIRDATA: &str = "airdata";
    /// sensor_msgs/BatteryState (from BATTERY_STATUS of battery 0 when the vehicle sends it,
    /// else from SYS_STATUS, as MAVROS).
    pub const BATTERY: &str = "battery";
    /// morphwing_msgs/StatusText.
    pub const STATUSTEXT: &str = "statustext";
    /// sensor_msgs/TimeReference.
    pub const TIME_REFERENCE: &str = "time_reference";
    /// morphwing_msgs/MavlinkFrame, every frame.
    pub const MAVLINK_FROM: &str = "mavlink/from";
    /// morphwing_msgs/LinkStatus.
    pub const LINK: &str = "link";
    /// diagnostic_msgs/DiagnosticArray (absolute).
    pub const DIAGNOSTICS: &str = "/diagnostics";
    /// std_msgs/Empty, once per wing release (absolute).
    pub const WING_RELEASE: &str = "/wing/release";
}

/// Settings of the conversion; defaults are MAVROS's parameter defaults.
#[derive(Debug, Clone)]
pub struct ConverterConfig {
    /// Vehicle system id (MAVROS `target_system_id`, default 1).
    pub target_sysid: u8,
    /// Vehicle autopilot component id whose HEARTBEAT gives the state (default 1).
    pub target_compid: u8,
    /// frame_id of body-frame messages (MAVROS imu `frame_id`, default "base_link").
    pub frame_id: String,
    /// frame_id of MavlinkFrame messages: the link address.
    pub link_url: String,
    /// Orientation standard deviation [rad] (MAVROS `orientation_stdev`, default 1.0).
    pub orientation_stdev: f64,
    /// Angular velocity standard deviation [rad/s] (MAVROS default 0.02 deg/s).
    pub angular_velocity_stdev: f64,
    /// Linear acceleration standard deviation [m/s^2] (MAVROS default 0.0003).
    pub linear_acceleration_stdev: f64,
    /// GPS user equivalent range error [m] scaling eph/epv (MAVROS `gps_uere`, default 1.0).
    pub gps_uere: f64,
    /// NavSatFix altitude reference.
    pub altitude: AltitudeReference,
}

impl Default for ConverterConfig {
    fn default() -> Self {
        ConverterConfig {
            target_sysid: 1,
            target_compid: 1,
            frame_id: "base_link".into(),
            link_url: String::new(),
            orientation_stdev: 1.0,
            angular_velocity_stdev: 0.02_f64.to_radians(),
            linear_acceleration_stdev: 0.0003,
            gps_uere: 1.0,
            altitude: AltitudeReference::Amsl,
        }
    }
}

/// One ROS message to publish.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "type", content = "msg")]
#[allow(clippy::large_enum_variant)]
pub enum RosMsg {
    /// morphwing_msgs/VehicleState
    State(VehicleState),
    /// sensor_msgs/Imu
    Imu(Imu),
    /// sensor_msgs/NavSatFix
    NavSatFix(NavSatFix),
    /// std_msgs/Float64
    Float64(Float64),
    /// morphwing_msgs/Airdata
    Airdata(Airdata),
    /// sensor_msgs/BatteryState
    Battery(BatteryState),
    /// morphwing_msgs/StatusText
    StatusText(StatusText),
    /// sensor_msgs/TimeReference
    TimeReference(TimeReference),
    /// morphwing_msgs/MavlinkFrame
    MavlinkFrame(MavlinkFrame),
    /// std_msgs/Empty
    Empty(Empty),
    /// morphwing_msgs/LinkStatus
    LinkStatus(morphwing_msgs::msg::LinkStatus),
    /// diagnostic_msgs/DiagnosticArray
    Diagnostics(morphwing_msgs::diagnostic_msgs::msg::DiagnosticArray),
}

macro_rules! each_msg {
    ($self:ident, $m:ident => $e:expr) => {
        match $self {
            RosMsg::State($m) => $e,
            RosMsg::Imu($m) => $e,
            RosMsg::NavSatFix($m) => $e,
            RosMsg::Float64($m) => $e,
            RosMsg::Airdata($m) => $e,
            RosMsg::Battery($m) => $e,
            RosMsg::StatusText($m) => $e,
            RosMsg::TimeReference($m) => $e,
            RosMsg::MavlinkFrame($m) => $e,
            RosMsg::Empty($m) => $e,
            RosMsg::LinkStatus($m) => $e,
            RosMsg::Diagnostics($m) => $e,
        }
    };
}

fn type_name_of<T: RosMessage>(_: &T) -> &'static str {
    T::TYPE_NAME
}
fn definition_of<T: RosMessage>(_: &T) -> &'static str {
    T::DEFINITION
}

impl RosMsg {
    /// ROS type name, e.g. "sensor_msgs/msg/Imu".
    pub fn type_name(&self) -> &'static str {
        each_msg!(self, m => type_name_of(m))
    }

    /// Full ros2msg definition (for MCAP schemas).
    pub fn definition(&self) -> &'static str {
        each_msg!(self, m => definition_of(m))
    }

    /// CDR serialization (with encapsulation header).
    pub fn to_cdr(&self) -> Result<Vec<u8>, CdrError> {
        each_msg!(self, m => m.to_cdr())
    }
}

/// A message and where to publish it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Output {
    /// Topic relative to the bridge namespace (or absolute when starting with '/').
    pub topic: &'static str,
    /// The message.
    pub msg: RosMsg,
}

/// ROS time from nanoseconds since the Unix epoch.
pub fn ros_time(ns: i64) -> Time {
    Time::from_nanos(ns)
}

fn header(ns: i64, frame_id: &str) -> Header {
    Header {
        stamp: ros_time(ns),
        frame_id: frame_id.to_string(),
    }
}

fn covariance(stdev: f64) -> [f64; 9] {
    // MAVROS setup_covariance: diagonal stdev^2, or element 0 = -1 when stdev is 0 ("unknown").
    let mut c = [0.0; 9];
    if stdev != 0.0 {
        let s = stdev * stdev;
        c[0] = s;
        c[4] = s;
        c[8] = s;
    } else {
        c[0] = -1.0;
    }
    c
}

fn vec3(v: [f64; 3]) -> Vector3 {
    Vector3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

fn quat_msg(q: Quat) -> Quaternion {
    Quaternion {
        x: q.x,
        y: q.y,
        z: q.z,
        w: q.w,
    }
}

fn char_str(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

/// Fields of a HEARTBEAT, read from the payload when rust-mavlink refuses an enum value it does
/// not know (a newer MAV_TYPE, say): the state must not disappear because of that.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Heartbeat {
    /// custom_mode
    pub custom_mode: u32,
    /// MAV_TYPE
    pub mav_type: u8,
    /// MAV_AUTOPILOT
    pub autopilot: u8,
    /// base_mode
    pub base_mode: u8,
    /// MAV_STATE
    pub system_status: u8,
    /// mavlink_version
    pub mavlink_version: u8,
}

impl Heartbeat {
    fn from_payload(p: &[u8]) -> Heartbeat {
        let mut b = [0u8; 9];
        let n = p.len().min(9);
        b[..n].copy_from_slice(&p[..n]);
        Heartbeat {
            custom_mode: u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            mav_type: b[4],
            autopilot: b[5],
            base_mode: b[6],
            system_status: b[7],
            mavlink_version: b[8],
        }
    }
}

#[derive(Debug, Default)]
struct TextAssembly {
    severity: u8,
    next_seq: u8,
    text: String,
}

/// The stateful converter (one per link).
#[derive(Debug)]
pub struct Converter {
    cfg: ConverterConfig,
    orientation_cov: [f64; 9],
    angular_velocity_cov: [f64; 9],
    linear_acceleration_cov: [f64; 9],
    unk_orientation_cov: [f64; 9],
    has_hr_imu: bool,
    has_raw_imu: bool,
    has_scaled_imu: bool,
    has_att_quat: bool,
    linear_accel_flu: Option<[f64; 3]>,
    gps_status: NavSatStatus,
    gps_cov: [f64; 9],
    gps_cov_type: u8,
    last_heartbeat: Option<(Heartbeat, u8, u8)>,
    has_battery_status0: bool,
    last_release_ms: Option<u32>,
    texts: HashMap<(u8, u8, u16), TextAssembly>,
    decode_errors: u64,
}

impl Converter {
    /// A converter with `cfg`.
    pub fn new(cfg: ConverterConfig) -> Converter {
        let mut unknown_gps = [0.0; 9];
        unknown_gps[0] = -1.0;
        Converter {
            orientation_cov: covariance(cfg.orientation_stdev),
            angular_velocity_cov: covariance(cfg.angular_velocity_stdev),
            linear_acceleration_cov: covariance(cfg.linear_acceleration_stdev),
            unk_orientation_cov: covariance(0.0),
            cfg,
            has_hr_imu: false,
            has_raw_imu: false,
            has_scaled_imu: false,
            has_att_quat: false,
            linear_accel_flu: None,
            gps_status: NavSatStatus::default(),
            gps_cov: unknown_gps,
            gps_cov_type: NavSatFix::COVARIANCE_TYPE_UNKNOWN,
            last_heartbeat: None,
            has_battery_status0: false,
            last_release_ms: None,
            texts: HashMap::new(),
            decode_errors: 0,
        }
    }

    /// The settings.
    pub fn config(&self) -> &ConverterConfig {
        &self.cfg
    }

    /// Frames whose payload rust-mavlink could not decode (they are still on `mavlink/from`).
    pub fn decode_errors(&self) -> u64 {
        self.decode_errors
    }

    /// Resets the IMU source selection, as MAVROS does on a connection change.
    pub fn on_connection_change(&mut self) {
        self.has_hr_imu = false;
        self.has_raw_imu = false;
        self.has_scaled_imu = false;
        self.has_att_quat = false;
    }

    /// The vehicle state message from the last target HEARTBEAT, with `connected` as given
    /// (publish it on a connection change too). `None` before the first HEARTBEAT.
    pub fn state(&self, stamp_ns: i64, connected: bool) -> Option<VehicleState> {
        let (hb, sysid, compid) = self.last_heartbeat?;
        Some(VehicleState {
            header: header(stamp_ns, &self.cfg.frame_id),
            connected,
            armed: hb.base_mode & modes::MODE_FLAG_SAFETY_ARMED != 0,
            guided: hb.base_mode & modes::MODE_FLAG_GUIDED_ENABLED != 0,
            mode: modes::mode_name(hb.autopilot, hb.mav_type, hb.base_mode, hb.custom_mode),
            base_mode: hb.base_mode,
            custom_mode: hb.custom_mode,
            system_status: hb.system_status,
            vehicle_type: hb.mav_type,
            autopilot: hb.autopilot,
            mavlink_version: hb.mavlink_version,
            sysid,
            compid,
        })
    }

    /// The raw-frame message of `frame` received at `recv_ns`.
    pub fn mavlink_frame(&self, frame: &RawFrame, recv_ns: i64) -> MavlinkFrame {
        MavlinkFrame {
            header: header(recv_ns, &self.cfg.link_url),
            data: frame.bytes().to_vec(),
            sysid: frame.sysid(),
            compid: frame.compid(),
            msgid: frame.msgid(),
            sequence: frame.seq(),
            version: frame.version().number(),
            is_signed: frame.is_signed(),
        }
    }

    /// Converts one accepted frame received at `recv_ns` [ns since the Unix epoch]; appends to
    /// `out` the raw frame (`mavlink/from`) and every message it gives.
    pub fn convert(&mut self, frame: &RawFrame, recv_ns: i64, out: &mut Vec<Output>) {
        out.push(Output {
            topic: topics::MAVLINK_FROM,
            msg: RosMsg::MavlinkFrame(self.mavlink_frame(frame, recv_ns)),
        });
        self.convert_decoded(frame, recv_ns, out);
    }

    /// Like [`Converter::convert`] without the `mavlink/from` message.
    pub fn convert_decoded(&mut self, frame: &RawFrame, recv_ns: i64, out: &mut Vec<Output>) {
        if frame.check() != FrameCheck::Verified || frame.sysid() != self.cfg.target_sysid {
            return;
        }
        let msg = match frame.decode() {
            Ok(m) => m,
            Err(e) => {
                self.decode_errors += 1;
                if frame.msgid() == 0 {
                    self.heartbeat(
                        Heartbeat::from_payload(frame.payload()),
                        frame,
                        recv_ns,
                        out,
                    );
                } else {
                    tracing::debug!(error = %e, "frame not decodable");
                }
                return;
            }
        };
        let frame_id = self.cfg.frame_id.clone();
        match msg {
            MavMessage::HEARTBEAT(hb) => {
                let h = Heartbeat {
                    custom_mode: hb.custom_mode,
                    mav_type: hb.mavtype as u8,
                    autopilot: hb.autopilot as u8,
                    base_mode: hb.base_mode.bits(),
                    system_status: hb.system_status as u8,
                    mavlink_version: hb.mavlink_version,
                };
                self.heartbeat(h, frame, recv_ns, out);
            }
            MavMessage::ATTITUDE(a) => {
                if self.has_att_quat {
                    return;
                }
                let q = quaternion_from_rpy(a.roll as f64, a.pitch as f64, a.yaw as f64);
                let gyro = [a.rollspeed as f64, a.pitchspeed as f64, a.yawspeed as f64];
                self.imu_data(q, gyro, recv_ns, &frame_id, out);
            }
            MavMessage::ATTITUDE_QUATERNION(a) => {
                self.has_att_quat = true;
                let q = Quat {
                    w: a.q1 as f64,
                    x: a.q2 as f64,
                    y: a.q3 as f64,
                    z: a.q4 as f64,
                };
                let gyro = [a.rollspeed as f64, a.pitchspeed as f64, a.yawspeed as f64];
                self.imu_data(q, gyro, recv_ns, &frame_id, out);
            }
            MavMessage::HIGHRES_IMU(i) => {
                self.has_hr_imu = true;
                // MAVROS: accel + gyro present when fields_updated & ((7 << 3) | 7).
                if i.fields_updated.bits() & 0x3F != 0 {
                    let gyro = [i.xgyro as f64, i.ygyro as f64, i.zgyro as f64];
                    let acc = [i.xacc as f64, i.yacc as f64, i.zacc as f64];
                    self.imu_raw(gyro, acc, recv_ns, &frame_id, out);
                }
            }
            MavMessage::SCALED_IMU(i) => {
                if self.has_hr_imu {
                    return;
                }
                self.has_scaled_imu = true;
                let gyro = [i.xgyro as f64, i.ygyro as f64, i.zgyro as f64].map(|v| v * 1e-3);
                let acc = [i.xacc as f64, i.yacc as f64, i.zacc as f64].map(|v| v * G0 / 1000.0);
                self.imu_raw(gyro, acc, recv_ns, &frame_id, out);
            }
            MavMessage::RAW_IMU(i) => {
                self.has_raw_imu = true;
                if self.has_hr_imu || self.has_scaled_imu {
                    return;
                }
                let autopilot = self.last_heartbeat.map(|h| h.0.autopilot);
                // ArduPilot sends SCALED_IMU data as RAW_IMU (milli-g); PX4 mm/s^2.
                let scale = match autopilot {
                    Some(modes::AUTOPILOT_ARDUPILOT) => G0 / 1000.0,
                    Some(modes::AUTOPILOT_PX4) => 1e-3,
                    _ => 1.0,
                };
                let gyro = [i.xgyro as f64, i.ygyro as f64, i.zgyro as f64].map(|v| v * 1e-3);
                let acc = [i.xacc as f64, i.yacc as f64, i.zacc as f64].map(|v| v * scale);
                self.imu_raw(gyro, acc, recv_ns, &frame_id, out);
                if autopilot != Some(modes::AUTOPILOT_ARDUPILOT) {
                    // MAVROS: acceleration of RAW_IMU is only known on ArduPilot. MAVROS then
                    // publishes zeros; we mark them unknown too (REP-145: covariance[0] = -1),
                    // so that a consumer (the loads monitor) does not read 0 g.
                    self.linear_accel_flu = None;
                }
            }
            MavMessage::GPS_RAW_INT(g) => {
                self.gps_status.service = NavSatStatus::SERVICE_GPS;
                self.gps_status.status = if (g.fix_type as u8) > 2 {
                    NavSatStatus::STATUS_FIX
                } else {
                    NavSatStatus::STATUS_NO_FIX
                };
                let mut cov = [0.0; 9];
                let eph = (g.eph != u16::MAX).then(|| g.eph as f64 / 100.0);
                let epv = (g.epv != u16::MAX).then(|| g.epv as f64 / 100.0);
                if frame.version() == crate::frame::Version::V2 && g.h_acc > 0 && g.v_acc > 0 {
                    let h = (g.h_acc as f64 / 1e3).powi(2);
                    cov[0] = h;
                    cov[4] = h;
                    cov[8] = (g.v_acc as f64 / 1e3).powi(2);
                    self.gps_cov_type = NavSatFix::COVARIANCE_TYPE_DIAGONAL_KNOWN;
                } else if let (Some(eph), Some(epv)) = (eph, epv) {
                    let h = (eph * self.cfg.gps_uere).powi(2);
                    cov[0] = h;
                    cov[4] = h;
                    cov[8] = (epv * self.cfg.gps_uere).powi(2);
                    self.gps_cov_type = NavSatFix::COVARIANCE_TYPE_APPROXIMATED;
                } else {
                    cov[0] = -1.0;
                    self.gps_cov_type = NavSatFix::COVARIANCE_TYPE_UNKNOWN;
                }
                self.gps_cov = cov;
            }
            MavMessage::GLOBAL_POSITION_INT(g) => {
                let lat = g.lat as f64 / 1e7;
                let lon = g.lon as f64 / 1e7;
                let fix = NavSatFix {
                    header: header(recv_ns, &frame_id),
                    status: self.gps_status.clone(),
                    latitude: lat,
                    longitude: lon,
                    altitude: self.cfg.altitude.altitude(g.alt as f64 / 1e3, lat, lon),
                    position_covariance: self.gps_cov,
                    position_covariance_type: self.gps_cov_type,
                };
                out.push(Output {
                    topic: topics::GLOBAL,
                    msg: RosMsg::NavSatFix(fix),
                });
                out.push(Output {
                    topic: topics::REL_ALT,
                    msg: RosMsg::Float64(Float64 {
                        data: g.relative_alt as f64 / 1e3,
                    }),
                });
            }
            MavMessage::VFR_HUD(v) => {
                let heading = (v.heading as f64)
                    .to_radians()
                    .rem_euclid(std::f64::consts::TAU);
                out.push(Output {
                    topic: topics::AIRDATA,
                    msg: RosMsg::Airdata(Airdata {
                        header: header(recv_ns, &frame_id),
                        airspeed: v.airspeed as f64,
                        groundspeed: v.groundspeed as f64,
                        heading,
                        climb_rate: v.climb as f64,
                        altitude: v.alt as f64,
                        throttle: v.throttle as f64 / 100.0,
                    }),
                });
            }
            MavMessage::BATTERY_STATUS(b) if b.id == 0 => {
                // MAVROS: BATTERY_STATUS of battery 0 replaces the SYS_STATUS battery fields.
                self.has_battery_status0 = true;
                let cells: Vec<f32> = b
                    .voltages
                    .iter()
                    .chain(b.voltages_ext.iter())
                    .take_while(|&&v| v != u16::MAX && v != 0)
                    .map(|&v| v as f32 / 1000.0)
                    .collect();
                use apm::{MavBatteryChargeState as C, MavBatteryType as T};
                out.push(Output {
                    topic: topics::BATTERY,
                    msg: RosMsg::Battery(BatteryState {
                        header: header(recv_ns, &frame_id),
                        voltage: if cells.is_empty() {
                            f32::NAN
                        } else {
                            cells.iter().sum()
                        },
                        temperature: if b.temperature == i16::MAX {
                            f32::NAN
                        } else {
                            b.temperature as f32 / 100.0
                        },
                        current: if b.current_battery == -1 {
                            f32::NAN
                        } else {
                            -(b.current_battery as f32) / 100.0
                        },
                        charge: f32::NAN,
                        capacity: f32::NAN,
                        design_capacity: f32::NAN,
                        percentage: if b.battery_remaining < 0 {
                            f32::NAN
                        } else {
                            b.battery_remaining as f32 / 100.0
                        },
                        power_supply_status: match b.charge_state {
                            C::MAV_BATTERY_CHARGE_STATE_CHARGING => {
                                BatteryState::POWER_SUPPLY_STATUS_CHARGING
                            }
                            C::MAV_BATTERY_CHARGE_STATE_UNDEFINED => {
                                BatteryState::POWER_SUPPLY_STATUS_UNKNOWN
                            }
                            _ => BatteryState::POWER_SUPPLY_STATUS_DISCHARGING,
                        },
                        power_supply_health: match b.charge_state {
                            C::MAV_BATTERY_CHARGE_STATE_OK | C::MAV_BATTERY_CHARGE_STATE_LOW => {
                                BatteryState::POWER_SUPPLY_HEALTH_GOOD
                            }
                            C::MAV_BATTERY_CHARGE_STATE_CRITICAL
                            | C::MAV_BATTERY_CHARGE_STATE_EMERGENCY
                            | C::MAV_BATTERY_CHARGE_STATE_FAILED
                            | C::MAV_BATTERY_CHARGE_STATE_UNHEALTHY => {
                                BatteryState::POWER_SUPPLY_HEALTH_UNSPEC_FAILURE
                            }
                            _ => BatteryState::POWER_SUPPLY_HEALTH_UNKNOWN,
                        },
                        power_supply_technology: match b.mavtype {
                            T::MAV_BATTERY_TYPE_LIPO => BatteryState::POWER_SUPPLY_TECHNOLOGY_LIPO,
                            T::MAV_BATTERY_TYPE_LIFE => BatteryState::POWER_SUPPLY_TECHNOLOGY_LIFE,
                            T::MAV_BATTERY_TYPE_LION => BatteryState::POWER_SUPPLY_TECHNOLOGY_LION,
                            T::MAV_BATTERY_TYPE_NIMH => BatteryState::POWER_SUPPLY_TECHNOLOGY_NIMH,
                            _ => BatteryState::POWER_SUPPLY_TECHNOLOGY_UNKNOWN,
                        },
                        present: true,
                        cell_voltage: cells,
                        location: "id0".into(),
                        ..Default::default()
                    }),
                });
            }
            MavMessage::SYS_STATUS(s) => {
                if frame.compid() == apm::MavComponent::MAV_COMP_ID_GIMBAL as u8
                    || self.has_battery_status0
                {
                    return;
                }
                let voltage = s.voltage_battery as f32 / 1000.0;
                out.push(Output {
                    topic: topics::BATTERY,
                    msg: RosMsg::Battery(BatteryState {
                        header: header(recv_ns, &frame_id),
                        voltage,
                        temperature: f32::NAN,
                        current: if s.current_battery == -1 {
                            f32::NAN
                        } else {
                            -(s.current_battery as f32) / 100.0
                        },
                        charge: f32::NAN,
                        capacity: f32::NAN,
                        design_capacity: f32::NAN,
                        percentage: if s.battery_remaining < 0 {
                            f32::NAN
                        } else {
                            s.battery_remaining as f32 / 100.0
                        },
                        power_supply_status: BatteryState::POWER_SUPPLY_STATUS_DISCHARGING,
                        power_supply_health: BatteryState::POWER_SUPPLY_HEALTH_UNKNOWN,
                        power_supply_technology: BatteryState::POWER_SUPPLY_TECHNOLOGY_UNKNOWN,
                        present: voltage > 0.0,
                        ..Default::default()
                    }),
                });
            }
            MavMessage::STATUSTEXT(t) => {
                let severity = t.severity as u8;
                let chunk = char_str(&t.text[..]);
                let complete = t.text.contains(&0);
                let text = if t.id == 0 {
                    Some(chunk)
                } else {
                    let key = (frame.sysid(), frame.compid(), t.id);
                    let a = self.texts.entry(key).or_default();
                    if t.chunk_seq == 0 || t.chunk_seq != a.next_seq {
                        a.text.clear();
                    }
                    a.severity = severity;
                    a.next_seq = t.chunk_seq.wrapping_add(1);
                    a.text.push_str(&chunk);
                    if complete {
                        self.texts.remove(&key).map(|a| a.text)
                    } else {
                        None
                    }
                };
                if let Some(text) = text {
                    out.push(Output {
                        topic: topics::STATUSTEXT,
                        msg: RosMsg::StatusText(StatusText {
                            header: header(recv_ns, &frame_id),
                            severity,
                            text,
                        }),
                    });
                }
            }
            MavMessage::SYSTEM_TIME(t) => {
                let (time_ref, source) = if t.time_unix_usec > 0 {
                    (ros_time(t.time_unix_usec as i64 * 1000), "fcu")
                } else {
                    (ros_time(t.time_boot_ms as i64 * 1_000_000), "fcu_boot")
                };
                out.push(Output {
                    topic: topics::TIME_REFERENCE,
                    msg: RosMsg::TimeReference(TimeReference {
                        header: header(recv_ns, &frame_id),
                        time_ref,
                        source: source.to_string(),
                    }),
                });
            }
            MavMessage::NAMED_VALUE_INT(n)
                if char_str(&n.name[..]) == crate::wing::RELEASE_NAME
                    && n.value == 1
                    && self.last_release_ms != Some(n.time_boot_ms) =>
            {
                self.last_release_ms = Some(n.time_boot_ms);
                tracing::info!(
                    time_boot_ms = n.time_boot_ms,
                    "wing release announced by the vehicle"
                );
                out.push(Output {
                    topic: topics::WING_RELEASE,
                    msg: RosMsg::Empty(Empty::default()),
                });
            }
            _ => {}
        }
    }

    fn heartbeat(&mut self, hb: Heartbeat, frame: &RawFrame, recv_ns: i64, out: &mut Vec<Output>) {
        if frame.compid() != self.cfg.target_compid && self.cfg.target_compid != 0 {
            return;
        }
        self.last_heartbeat = Some((hb, frame.sysid(), frame.compid()));
        if let Some(s) = self.state(recv_ns, true) {
            out.push(Output {
                topic: topics::STATE,
                msg: RosMsg::State(s),
            });
        }
    }

    fn imu_data(
        &mut self,
        q_ned: Quat,
        gyro_frd: [f64; 3],
        recv_ns: i64,
        frame_id: &str,
        out: &mut Vec<Output>,
    ) {
        let q = ned_aircraft_to_enu_baselink(q_ned);
        let mut lin_cov = self.linear_acceleration_cov;
        let acc = match self.linear_accel_flu {
            Some(a) => a,
            None => {
                lin_cov[0] = -1.0;
                [0.0; 3]
            }
        };
        out.push(Output {
            topic: topics::IMU_DATA,
            msg: RosMsg::Imu(Imu {
                header: header(recv_ns, frame_id),
                orientation: quat_msg(q),
                orientation_covariance: self.orientation_cov,
                angular_velocity: vec3(frd_to_flu(gyro_frd)),
                angular_velocity_covariance: self.angular_velocity_cov,
                linear_acceleration: vec3(acc),
                linear_acceleration_covariance: lin_cov,
            }),
        });
    }

    fn imu_raw(
        &mut self,
        gyro_frd: [f64; 3],
        acc_frd: [f64; 3],
        recv_ns: i64,
        frame_id: &str,
        out: &mut Vec<Output>,
    ) {
        let acc = frd_to_flu(acc_frd);
        self.linear_accel_flu = Some(acc);
        out.push(Output {
            topic: topics::IMU_DATA_RAW,
            msg: RosMsg::Imu(Imu {
                header: header(recv_ns, frame_id),
                orientation: Quaternion::default(),
                orientation_covariance: self.unk_orientation_cov,
                angular_velocity: vec3(frd_to_flu(gyro_frd)),
                angular_velocity_covariance: self.angular_velocity_cov,
                linear_acceleration: vec3(acc),
                linear_acceleration_covariance: self.linear_acceleration_cov,
            }),
        });
    }
}
