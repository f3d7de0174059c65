//! The node's settings: command-line options, the ROS parameters they start, and the
//! [`BridgeConfig`] of the I/O core built from them.
//!
//! Every option is also a ROS parameter (a params file or `-p name:=value` sets it; a
//! command-line option only changes the parameter's starting value). Parameters set at run time
//! through the parameter services restart the MAVLink link with the new values, except the
//! publishing ones ([`START_ONLY`]), which are read once at start.

use std::path::Path;
use std::str::FromStr;

use morphwing_mavlink::bridge::BridgeConfig;
use morphwing_mavlink::convert::ConverterConfig;
use morphwing_mavlink::geoid::{AltitudeReference, GeoidGrid};
use morphwing_mavlink::outgoing::{self, StreamRates};
use morphwing_mavlink::signing::SigningKey;
use morphwing_mavlink::stats::LinkStatsConfig;
use morphwing_mavlink::transport::{Address, TransportConfig};
use morphwing_mavlink::wing::RetryPolicy;
use morphwing_ros::{NodeSpec, ParamDecl, ParamValue, qos};

use crate::BridgeError;

/// Node name.
pub const NODE_NAME: &str = "mavlink_bridge";
/// Default namespace: `/uav`, so the topics are `/uav/state`, `/uav/imu/data`, ... (as MAVROS's
/// `/mavros/...`); `-r __ns:=/other` moves every relative topic.
pub const DEFAULT_NAMESPACE: &str = "/uav";

/// Default depth of the `mavlink/from` history [messages]: 1000, one second of a 1 kHz link, so
/// a recorder that stalls for up to a second (a disk flush, a DDS repair round) loses nothing.
/// No source gives a value; this is the reasoning.
pub const DEFAULT_MAVLINK_FROM_DEPTH: i64 = 1000;
/// Default capacity of each topic's publish queue between the MAVLink side and its DDS writer
/// [messages]: 8192, eight seconds of a 1 kHz topic. A writer that blocks (a reliable reader's
/// window full) delays only its own topic; the MAVLink receive path never waits on DDS.
pub const DEFAULT_PUBLISH_QUEUE: i64 = 8192;
/// Default QoS of the sensor topics: `default` (reliable, volatile, keep last 10). REP-2003:
/// sensor drivers publish reliable, so both reliable and best-effort (sensor-data) subscribers
/// match; MAVROS publishes best effort, which a reliable subscriber cannot match (mavros #1601).
pub const DEFAULT_SENSOR_QOS: &str = "default";

/// Parameters read once at start (publisher set-up); changing them at run time is refused.
pub const START_ONLY: &[&str] = &["sensor_qos", "mavlink_from_depth", "publish_queue"];

/// Command-line options of `morphwing node mavlink-bridge` (each one is the starting value of
/// the ROS parameter of the same name, `-p` wins over it).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct BridgeArgs {
    /// Vehicle link: udpin:HOST:PORT, udpout:HOST:PORT, tcpin:HOST:PORT, tcpout:HOST:PORT or
    /// serial:PORT:BAUD (parameter `url`).
    #[arg(long, value_name = "ADDRESS")]
    pub url: Option<String>,
    /// Ground station link: every vehicle frame is forwarded to it and every frame from it to
    /// the vehicle (parameter `gcs_url`).
    #[arg(long, value_name = "ADDRESS")]
    pub gcs: Option<String>,
    /// MAVLink system id of the vehicle (parameter `target_system`, default 1).
    #[arg(long, value_name = "N")]
    pub target_system: Option<u8>,
    /// Component id of the vehicle's autopilot (parameter `target_component`, default 1).
    #[arg(long, value_name = "N")]
    pub target_component: Option<u8>,
    /// Our MAVLink system id (parameter `system_id`, default 1).
    #[arg(long, value_name = "N")]
    pub system_id: Option<u8>,
    /// Our component id (parameter `component_id`, default 191, onboard computer).
    #[arg(long, value_name = "N")]
    pub component_id: Option<u8>,
    /// MAVLink 2 signing key file: 64 hex digits, 32 raw bytes or a MAVProxy passphrase
    /// (parameter `signing_key`). Outgoing frames are signed; unsigned or wrongly signed
    /// incoming frames are rejected and counted.
    #[arg(long, value_name = "FILE")]
    pub signing_key: Option<String>,
    /// The link is lost when no HEARTBEAT of the vehicle arrived for this long [s]
    /// (parameter `heartbeat_timeout`, default 10 s as MAVROS).
    #[arg(long, value_name = "SECONDS")]
    pub heartbeat_timeout: Option<f64>,
    /// Stream rate to request on connect, MESSAGE=HZ (name or id; 0 turns it off); repeatable,
    /// replaces the default rate of that message (parameter `stream_rates`).
    #[arg(long = "rate", value_name = "MESSAGE=HZ")]
    pub rates: Vec<String>,
    /// Do not request stream rates on connect (parameter `request_streams`).
    #[arg(long)]
    pub no_stream_requests: bool,
}

/// One requested stream rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamRate {
    /// MAVLink message id.
    pub msgid: u32,
    /// Rate [Hz]; 0 asks the vehicle to stop the message.
    pub hz: f64,
}

impl FromStr for StreamRate {
    type Err = String;

    /// `NAME=HZ` or `ID=HZ`, e.g. `ATTITUDE=50`, `30=50`, `HIGHRES_IMU=0`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (m, r) = s
            .split_once('=')
            .ok_or_else(|| format!("{s:?}: expected MESSAGE=HZ, e.g. ATTITUDE=50"))?;
        let m = m.trim();
        let msgid =
            match m.parse::<u32>() {
                Ok(id) => morphwing_mavlink::dialect::msg_name(id)
                    .map(|_| id)
                    .ok_or_else(|| {
                        format!("{s:?}: message id {id} is not in the ardupilotmega dialect")
                    })?,
                Err(_) => morphwing_mavlink::dialect::msg_id(&m.to_ascii_uppercase()).ok_or_else(
                    || format!("{s:?}: no message named {m:?} in the ardupilotmega dialect"),
                )?,
            };
        let hz: f64 = r
            .trim()
            .parse()
            .map_err(|_| format!("{s:?}: rate {:?} is not a number [Hz]", r.trim()))?;
        if !(hz.is_finite() && hz >= 0.0) {
            return Err(format!("{s:?}: rate must be a finite number >= 0 [Hz]"));
        }
        Ok(StreamRate { msgid, hz })
    }
}

impl std::fmt::Display for StreamRate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match morphwing_mavlink::dialect::msg_name(self.msgid) {
            Some(n) => write!(f, "{n}={}", self.hz),
            None => write!(f, "{}={}", self.msgid, self.hz),
        }
    }
}

/// The default stream rates (the I/O core's [`StreamRates::default`], with its reasoning) as
/// `NAME=HZ` strings.
pub fn default_rate_strings() -> Vec<String> {
    StreamRates::default()
        .messages
        .iter()
        .map(|&(msgid, hz)| StreamRate { msgid, hz }.to_string())
        .collect()
}

/// Merges `overrides` (`NAME=HZ`) into `base`: an override replaces the entry of its message,
/// or is appended.
pub fn merge_rates(base: &[String], overrides: &[String]) -> Result<Vec<String>, String> {
    let mut out: Vec<StreamRate> = base
        .iter()
        .map(|s| s.parse())
        .collect::<Result<_, String>>()?;
    for o in overrides {
        let r: StreamRate = o.parse()?;
        match out.iter_mut().find(|x| x.msgid == r.msgid) {
            Some(x) => x.hz = r.hz,
            None => out.push(r),
        }
    }
    Ok(out.iter().map(|r| r.to_string()).collect())
}

fn check_address(v: &ParamValue, allow_empty: bool) -> Result<(), String> {
    match v.as_str() {
        Some("") if allow_empty => Ok(()),
        Some(s) => s.parse::<Address>().map(|_| ()).map_err(|e| e.to_string()),
        None => Err("must be a string".into()),
    }
}

fn id_param(name: &str, default: u8, description: &str, allow_zero: bool) -> ParamDecl {
    ParamDecl::new(name, ParamValue::Integer(default as i64), description).check(move |v| {
        let lo = if allow_zero { 0 } else { 1 };
        match v.as_i64() {
            Some(n) if (lo..=255).contains(&n) => Ok(()),
            _ => Err(format!("must be an integer {lo}..=255")),
        }
    })
}

fn nonneg(name: &str, default: f64, description: &str) -> ParamDecl {
    ParamDecl::new(name, ParamValue::Double(default), description).check(|v| match v.as_f64() {
        Some(x) if x >= 0.0 && x.is_finite() => Ok(()),
        _ => Err("must be a finite number >= 0".into()),
    })
}

/// The node's declaration: name, namespace and every parameter with its default (the
/// command-line options in `args` as starting values).
pub fn node_spec(args: &BridgeArgs) -> Result<NodeSpec, BridgeError> {
    let link = BridgeConfig::new(Address::UdpIn("0.0.0.0:14550".into()));
    let conv = ConverterConfig::default();
    let rates = merge_rates(&default_rate_strings(), &args.rates).map_err(|reason| {
        BridgeError::Option {
            option: "--rate".into(),
            reason,
        }
    })?;
    Ok(NodeSpec::new(NODE_NAME, DEFAULT_NAMESPACE)
        .param(
            ParamDecl::new(
                "url",
                ParamValue::String(args.url.clone().unwrap_or_default()),
                "vehicle link: udpin:HOST:PORT, udpout:HOST:PORT, tcpin:HOST:PORT, tcpout:HOST:PORT or serial:PORT:BAUD",
            )
            .check(|v| check_address(v, true)),
        )
        .param(
            ParamDecl::new(
                "gcs_url",
                ParamValue::String(args.gcs.clone().unwrap_or_default()),
                "ground station link to forward to (both ways); empty for none",
            )
            .check(|v| check_address(v, true)),
        )
        .param(id_param(
            "target_system",
            args.target_system.unwrap_or(link.target_sysid),
            "MAVLink system id of the vehicle (MAVROS target_system_id, default 1)",
            false,
        ))
        .param(id_param(
            "target_component",
            args.target_component.unwrap_or(link.target_compid),
            "component id of the vehicle's autopilot; 0 accepts any component (default 1)",
            true,
        ))
        .param(id_param(
            "system_id",
            args.system_id.unwrap_or(link.sysid),
            "our MAVLink system id (MAVROS system_id, default 1: the vehicle's own system)",
            false,
        ))
        .param(id_param(
            "component_id",
            args.component_id.unwrap_or(link.compid),
            "our component id (default 191, MAV_COMP_ID_ONBOARD_COMPUTER, as MAVROS)",
            false,
        ))
        .param(
            ParamDecl::new(
                "signing_key",
                ParamValue::String(args.signing_key.clone().unwrap_or_default()),
                "MAVLink 2 signing key file (64 hex digits, 32 raw bytes or a passphrase); empty: no signing",
            )
            .check(|v| match v.as_str() {
                Some("") => Ok(()),
                Some(p) => SigningKey::from_file(Path::new(p))
                    .map(|_| ())
                    .map_err(|e| e.to_string()),
                None => Err("must be a string".into()),
            }),
        )
        .param(id_param(
            "signing_link_id",
            link.link_id,
            "signing link id of our frames (default 0)",
            true,
        ))
        .param(ParamDecl::positive(
            "heartbeat_timeout",
            args.heartbeat_timeout
                .unwrap_or(LinkStatsConfig::default().heartbeat_timeout),
            "the link is lost after this long without a vehicle HEARTBEAT [s] (MAVROS conn/timeout 10 s)",
        ))
        .param(ParamDecl::new(
            "request_streams",
            ParamValue::Bool(!args.no_stream_requests),
            "request the stream rates on connect (SET_MESSAGE_INTERVAL after REQUEST_DATA_STREAM)",
        ))
        .param(
            ParamDecl::new(
                "stream_rates",
                ParamValue::StringArray(rates),
                "rates requested on connect, MESSAGE=HZ (name or id; 0 stops the message)",
            )
            .check(|v| match v {
                ParamValue::StringArray(list) => list
                    .iter()
                    .try_for_each(|s| s.parse::<StreamRate>().map(|_| ())),
                _ => Err("must be a list of strings MESSAGE=HZ".into()),
            }),
        )
        .param(ParamDecl::positive(
            "status_period",
            link.status_period,
            "period of link and /diagnostics [s] (default 1 s)",
        ))
        .param(ParamDecl::new(
            "frame_id",
            ParamValue::String(conv.frame_id.clone()),
            "frame_id of body-frame messages (REP-105 base_link, FLU)",
        ))
        .param(nonneg(
            "orientation_stdev",
            conv.orientation_stdev,
            "Imu orientation standard deviation [rad] (MAVROS 1.0; 0 marks it unknown)",
        ))
        .param(nonneg(
            "angular_velocity_stdev",
            conv.angular_velocity_stdev,
            "Imu angular velocity standard deviation [rad/s] (MAVROS 0.02 deg/s)",
        ))
        .param(nonneg(
            "linear_acceleration_stdev",
            conv.linear_acceleration_stdev,
            "Imu linear acceleration standard deviation [m/s^2] (MAVROS 0.0003)",
        ))
        .param(nonneg(
            "gps_uere",
            conv.gps_uere,
            "GPS user equivalent range error scaling eph/epv [m] (MAVROS gps_uere 1.0)",
        ))
        .param(
            ParamDecl::new(
                "geoid_file",
                ParamValue::String(String::new()),
                "GeographicLib .pgm geoid grid: NavSatFix altitude above the WGS-84 ellipsoid as MAVROS; empty: AMSL",
            )
            .check(|v| match v.as_str() {
                Some("") => Ok(()),
                Some(p) => GeoidGrid::from_pgm(Path::new(p))
                    .map(|_| ())
                    .map_err(|e| e.to_string()),
                None => Err("must be a string".into()),
            }),
        )
        .param(ParamDecl::positive(
            "command_ack_timeout",
            link.retry.ack_timeout,
            "wait for a COMMAND_ACK after each transmission [s] (default 1.5 s)",
        ))
        .param(
            ParamDecl::new(
                "command_retries",
                ParamValue::Integer(link.retry.retries as i64),
                "command transmissions after the first (default 3, as QGroundControl)",
            )
            .check(|v| match v.as_i64() {
                Some(n) if (0..=100).contains(&n) => Ok(()),
                _ => Err("must be an integer 0..=100".into()),
            }),
        )
        .param(ParamDecl::positive(
            "command_in_progress_timeout",
            link.retry.in_progress_timeout,
            "after MAV_RESULT_IN_PROGRESS, wait this long for the final ACK [s] (default 10 s)",
        ))
        .param(ParamDecl::positive(
            "udp_silence_timeout",
            link.transport.udp_silence_timeout,
            "a UDP link silent this long counts as dropped; the next datagram is a reconnection [s] (default 5 s)",
        ))
        .param(ParamDecl::positive(
            "reconnect_min",
            link.transport.reconnect_min,
            "first delay before re-opening a TCP client or serial port [s] (default 0.5 s)",
        ))
        .param(ParamDecl::positive(
            "reconnect_max",
            link.transport.reconnect_max,
            "largest delay between re-open attempts [s] (default 5 s)",
        ))
        .param(
            ParamDecl::new(
                "sensor_qos",
                ParamValue::String(DEFAULT_SENSOR_QOS.into()),
                "QoS of the sensor topics: default (reliable, REP-2003) or sensor_data (best effort, as MAVROS); read at start",
            )
            .check(|v| match v.as_str() {
                Some("default") | Some("sensor_data") => Ok(()),
                _ => Err("must be \"default\" or \"sensor_data\"".into()),
            }),
        )
        .param(
            ParamDecl::new(
                "mavlink_from_depth",
                ParamValue::Integer(DEFAULT_MAVLINK_FROM_DEPTH),
                "history depth of mavlink/from (reliable) [messages]; read at start",
            )
            .check(|v| match v.as_i64() {
                Some(n) if (1..=1_000_000).contains(&n) => Ok(()),
                _ => Err("must be an integer 1..=1000000".into()),
            }),
        )
        .param(
            ParamDecl::new(
                "publish_queue",
                ParamValue::Integer(DEFAULT_PUBLISH_QUEUE),
                "capacity of each topic's queue in front of its DDS writer [messages]; read at start",
            )
            .check(|v| match v.as_i64() {
                Some(n) if (1..=10_000_000).contains(&n) => Ok(()),
                _ => Err("must be an integer 1..=10000000".into()),
            }),
        ))
}

/// What the parameters say, checked.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The I/O core's configuration.
    pub core: BridgeConfig,
    /// QoS of the sensor topics.
    pub sensor_qos: String,
    /// History depth of `mavlink/from`.
    pub mavlink_from_depth: usize,
    /// Capacity of each topic's publish queue.
    pub publish_queue: usize,
}

fn get<'a>(
    params: &'a dyn Fn(&str) -> Option<ParamValue>,
) -> impl Fn(&str) -> Result<ParamValue, BridgeError> + 'a {
    move |name: &str| {
        params(name).ok_or_else(|| BridgeError::Param {
            name: name.into(),
            value: String::new(),
            reason: "not declared".into(),
        })
    }
}

fn bad(name: &str, v: &ParamValue, reason: impl Into<String>) -> BridgeError {
    BridgeError::Param {
        name: name.into(),
        value: v.to_string(),
        reason: reason.into(),
    }
}

impl Settings {
    /// Reads and checks every parameter through `params` (the node's current values), loading
    /// the signing key and the geoid grid they name.
    pub fn from_params(
        params: &dyn Fn(&str) -> Option<ParamValue>,
    ) -> Result<Settings, BridgeError> {
        let get = get(params);
        let string = |n: &str| -> Result<String, BridgeError> {
            let v = get(n)?;
            v.as_str()
                .map(str::to_string)
                .ok_or_else(|| bad(n, &v, "must be a string"))
        };
        let float = |n: &str| -> Result<f64, BridgeError> {
            let v = get(n)?;
            v.as_f64().ok_or_else(|| bad(n, &v, "must be a number"))
        };
        let int = |n: &str, lo: i64, hi: i64| -> Result<i64, BridgeError> {
            let v = get(n)?;
            match v.as_i64() {
                Some(x) if (lo..=hi).contains(&x) => Ok(x),
                _ => Err(bad(n, &v, format!("must be an integer {lo}..={hi}"))),
            }
        };
        let url = string("url")?;
        if url.is_empty() {
            return Err(BridgeError::NoUrl);
        }
        let address: Address =
            url.parse()
                .map_err(|e: morphwing_mavlink::transport::AddressError| {
                    bad("url", &ParamValue::String(url.clone()), e.reason)
                })?;
        let mut core = BridgeConfig::new(address);
        let gcs = string("gcs_url")?;
        core.gcs = if gcs.is_empty() {
            None
        } else {
            Some(
                gcs.parse()
                    .map_err(|e: morphwing_mavlink::transport::AddressError| {
                        bad("gcs_url", &ParamValue::String(gcs.clone()), e.reason)
                    })?,
            )
        };
        core.target_sysid = int("target_system", 1, 255)? as u8;
        core.target_compid = int("target_component", 0, 255)? as u8;
        core.sysid = int("system_id", 1, 255)? as u8;
        core.compid = int("component_id", 1, 255)? as u8;
        let key = string("signing_key")?;
        core.signing_key = if key.is_empty() {
            None
        } else {
            Some(SigningKey::from_file(Path::new(&key))?)
        };
        core.link_id = int("signing_link_id", 0, 255)? as u8;
        let hb = float("heartbeat_timeout")?;
        if !(hb > 0.0 && hb.is_finite()) {
            return Err(bad(
                "heartbeat_timeout",
                &ParamValue::Double(hb),
                "must be > 0",
            ));
        }
        core.stats.heartbeat_timeout = hb;
        core.request_streams = {
            let v = get("request_streams")?;
            v.as_bool()
                .ok_or_else(|| bad("request_streams", &v, "must be a bool"))?
        };
        let rates = get("stream_rates")?;
        core.stream_rates = match &rates {
            ParamValue::StringArray(list) => StreamRates {
                messages: list
                    .iter()
                    .map(|s| s.parse::<StreamRate>().map(|r| (r.msgid, r.hz)))
                    .collect::<Result<_, String>>()
                    .map_err(|e| bad("stream_rates", &rates, e))?,
            },
            // An empty list given as `-p stream_rates:=[]` arrives untyped.
            ParamValue::IntegerArray(l) if l.is_empty() => StreamRates { messages: vec![] },
            _ => {
                return Err(bad(
                    "stream_rates",
                    &rates,
                    "must be a list of MESSAGE=HZ strings",
                ));
            }
        };
        core.status_period = float("status_period")?;
        core.converter.frame_id = string("frame_id")?;
        core.converter.orientation_stdev = float("orientation_stdev")?;
        core.converter.angular_velocity_stdev = float("angular_velocity_stdev")?;
        core.converter.linear_acceleration_stdev = float("linear_acceleration_stdev")?;
        core.converter.gps_uere = float("gps_uere")?;
        let geoid = string("geoid_file")?;
        core.converter.altitude = if geoid.is_empty() {
            AltitudeReference::Amsl
        } else {
            AltitudeReference::Ellipsoid(std::sync::Arc::new(GeoidGrid::from_pgm(Path::new(
                &geoid,
            ))?))
        };
        core.retry = RetryPolicy {
            ack_timeout: float("command_ack_timeout")?,
            retries: int("command_retries", 0, 100)? as u32,
            in_progress_timeout: float("command_in_progress_timeout")?,
        };
        core.transport = TransportConfig {
            udp_silence_timeout: float("udp_silence_timeout")?,
            reconnect_min: float("reconnect_min")?,
            reconnect_max: float("reconnect_max")?,
            ..TransportConfig::default()
        };
        let sensor_qos = string("sensor_qos")?;
        if qos::by_name(&sensor_qos).is_none() {
            return Err(bad(
                "sensor_qos",
                &ParamValue::String(sensor_qos),
                "must be default or sensor_data",
            ));
        }
        Ok(Settings {
            core,
            sensor_qos,
            mavlink_from_depth: int("mavlink_from_depth", 1, 1_000_000)? as usize,
            publish_queue: int("publish_queue", 1, 10_000_000)? as usize,
        })
    }
}

/// Our HEARTBEAT period [s] (for the docs: the core sends it at 1 Hz).
pub const HEARTBEAT_PERIOD: f64 = outgoing::HEARTBEAT_PERIOD;

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;

    fn defaults(args: &BridgeArgs) -> BTreeMap<String, ParamValue> {
        node_spec(args)
            .map(|s| s.params.into_iter().map(|p| (p.name, p.default)).collect())
            .unwrap_or_default()
    }

    fn settings(m: &BTreeMap<String, ParamValue>) -> Result<Settings, BridgeError> {
        Settings::from_params(&|n: &str| m.get(n).cloned())
    }

    #[test]
    fn rates_parse_by_name_and_id_and_reject_nonsense() {
        assert_eq!(
            "ATTITUDE=50".parse::<StreamRate>(),
            Ok(StreamRate {
                msgid: 30,
                hz: 50.0
            })
        );
        assert_eq!(
            "highres_imu=0".parse::<StreamRate>(),
            Ok(StreamRate {
                msgid: 105,
                hz: 0.0
            })
        );
        assert_eq!("33=10".parse::<StreamRate>().map(|r| r.msgid), Ok(33));
        for bad in [
            "ATTITUDE",
            "NOPE=1",
            "ATTITUDE=fast",
            "ATTITUDE=-1",
            "60000=1",
            "30=inf",
        ] {
            let e = bad.parse::<StreamRate>().unwrap_err();
            assert!(
                e.contains(bad.split('=').next().unwrap_or(bad)),
                "{bad}: {e}"
            );
        }
        let merged = merge_rates(
            &default_rate_strings(),
            &["ATTITUDE=100".into(), "ATTITUDE_QUATERNION=25".into()],
        );
        let merged = merged.unwrap_or_default();
        assert!(merged.contains(&"ATTITUDE=100".to_string()));
        assert!(merged.contains(&"ATTITUDE_QUATERNION=25".to_string()));
        assert_eq!(merged.len(), StreamRates::default().messages.len() + 1);
    }

    #[test]
    fn options_are_the_parameters_starting_values() {
        let args = BridgeArgs {
            url: Some("tcpout:127.0.0.1:5760".into()),
            gcs: Some("udpout:127.0.0.1:14551".into()),
            target_system: Some(7),
            heartbeat_timeout: Some(3.0),
            rates: vec!["VFR_HUD=4".into()],
            no_stream_requests: true,
            ..Default::default()
        };
        let s = settings(&defaults(&args)).map_err(|e| e.to_string());
        let s = match s {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        };
        assert_eq!(s.core.url, Address::TcpOut("127.0.0.1:5760".into()));
        assert_eq!(s.core.gcs, Some(Address::UdpOut("127.0.0.1:14551".into())));
        assert_eq!(s.core.target_sysid, 7);
        assert_eq!((s.core.sysid, s.core.compid), (1, 191));
        assert_eq!(s.core.stats.heartbeat_timeout, 3.0);
        assert!(!s.core.request_streams);
        assert!(s.core.stream_rates.messages.contains(&(74, 4.0)));
        assert!(s.core.signing_key.is_none());
        assert_eq!(s.sensor_qos, "default");
        assert_eq!(s.mavlink_from_depth, 1000);
    }

    #[test]
    fn missing_or_bad_values_are_named() {
        let mut m = defaults(&BridgeArgs::default());
        assert!(matches!(settings(&m), Err(BridgeError::NoUrl)));
        m.insert("url".into(), ParamValue::String("udp:1.2.3.4:5".into()));
        let e = settings(&m).map(|_| ()).unwrap_err().to_string();
        assert!(
            e.contains("url") && e.contains("udp:1.2.3.4:5") && e.contains("scheme"),
            "{e}"
        );
        m.insert(
            "url".into(),
            ParamValue::String("udpin:0.0.0.0:14550".into()),
        );
        m.insert(
            "signing_key".into(),
            ParamValue::String("/nonexistent/key".into()),
        );
        let e = settings(&m).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/key"), "{e}");
        m.insert("signing_key".into(), ParamValue::String(String::new()));
        m.insert("target_system".into(), ParamValue::Integer(300));
        let e = settings(&m).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains("target_system") && e.contains("300"), "{e}");
    }

    #[test]
    fn declared_checks_refuse_bad_values() {
        let spec = node_spec(&BridgeArgs::default()).map_err(|e| e.to_string());
        let spec = match spec {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        };
        let check = |name: &str, v: ParamValue| {
            let d = spec.params.iter().find(|p| p.name == name);
            d.and_then(|d| d.check.as_ref()).map(|c| c(&v))
        };
        assert_eq!(
            check("url", ParamValue::String("tcpin:0.0.0.0:5760".into())),
            Some(Ok(()))
        );
        assert!(matches!(
            check("url", ParamValue::String("bogus".into())),
            Some(Err(_))
        ));
        assert!(matches!(
            check(
                "stream_rates",
                ParamValue::StringArray(vec!["ATTITUDE=x".into()])
            ),
            Some(Err(_))
        ));
        assert!(matches!(
            check("sensor_qos", ParamValue::String("fast".into())),
            Some(Err(_))
        ));
        assert!(matches!(
            check("signing_key", ParamValue::String("/nonexistent".into())),
            Some(Err(_))
        ));
    }

    #[test]
    fn bad_rate_option_is_reported_with_the_option() {
        let args = BridgeArgs {
            rates: vec!["ATTITUDE=abc".into()],
            ..Default::default()
        };
        let e = node_spec(&args).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains("--rate") && e.contains("ATTITUDE=abc"), "{e}");
    }
}
