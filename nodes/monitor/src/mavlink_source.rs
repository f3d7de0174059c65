//! `--url`: the vehicle's MAVLink directly, without a ROS graph.
//!
//! The link runs through `morphwing_mavlink` exactly as in the bridge: [`Link`] (transport with
//! reconnection), [`LinkProcessor`] (framing, signing, link statistics, the MAVROS conversion),
//! so the values shown are the ones the bridge would publish. As a ground station does, the
//! monitor sends its own HEARTBEAT at 1 Hz (MAV_TYPE_GCS) and asks for the telemetry streams on
//! every (re)connection (REQUEST_DATA_STREAM groups, then SET_MESSAGE_INTERVAL per message),
//! because ArduPilot and PX4 send only what was requested. The wing release comes from the
//! vehicle's NAMED_VALUE_INT "WING_REL" (value 1, time_boot_ms = the release instant).

use std::sync::{Arc, Mutex};
use std::time::Duration;

use morphwing_mavlink::ardupilotmega::{
    HEARTBEAT_DATA, MavAutopilot, MavModeFlag, MavState, MavType,
};
use morphwing_mavlink::convert::{ConverterConfig, Output, RosMsg, topics};
use morphwing_mavlink::link::{LinkEvent, LinkProcessor};
use morphwing_mavlink::outgoing::{self, StreamRates};
use morphwing_mavlink::stats::{LinkStatsConfig, LinkTransition};
use morphwing_mavlink::transport::{Address, Incoming, Link, TransportConfig};
use morphwing_mavlink::{FrameEncoder, MavMessage, RawFrame, Signer, SigningKey, Verifier};
use morphwing_ros::shutdown::Shutdown;

use crate::MonitorError;
use crate::model::{Model, Release, Update};

/// MAV_COMP_ID_MISSIONPLANNER (190), the component id ground stations use (QGroundControl).
pub const GCS_COMPID: u8 = 190;
/// System id of a ground station: 255, the MAVLink convention (MAVProxy, QGroundControl).
pub const GCS_SYSID: u8 = 255;

/// Settings of the MAVLink source.
#[derive(Debug, Clone)]
pub struct MavlinkOptions {
    /// Vehicle link.
    pub url: Address,
    /// Our system id (default [`GCS_SYSID`]).
    pub sysid: u8,
    /// Our component id (default [`GCS_COMPID`]).
    pub compid: u8,
    /// Vehicle system id (default 1).
    pub target_sysid: u8,
    /// Vehicle autopilot component id (default 1).
    pub target_compid: u8,
    /// Rates asked for on connection (default: the bridge's, [`StreamRates::default`]).
    pub stream_rates: StreamRates,
    /// Ask for them at all.
    pub request_streams: bool,
    /// MAVLink 2 signing key: our frames are signed, unsigned or badly signed input rejected.
    pub signing_key: Option<SigningKey>,
    /// Transport behaviour.
    pub transport: TransportConfig,
    /// Link statistics period [s]. Default 1 s, the bridge's `/uav/link` period, so both
    /// sources refresh the link panel alike.
    pub status_period_s: f64,
}

impl MavlinkOptions {
    /// Defaults for `url`.
    pub fn new(url: Address) -> Self {
        MavlinkOptions {
            url,
            sysid: GCS_SYSID,
            compid: GCS_COMPID,
            target_sysid: 1,
            target_compid: 1,
            stream_rates: StreamRates::default(),
            request_streams: true,
            signing_key: None,
            transport: TransportConfig::default(),
            status_period_s: 1.0,
        }
    }
}

/// Our HEARTBEAT: a ground station (MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, MAV_STATE_ACTIVE), as
/// MAVProxy and QGroundControl send it.
pub fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// Parses a `--rate MESSAGE=HZ` (message name or id) into (id, Hz).
pub fn parse_rate(s: &str) -> Result<(u32, f64), String> {
    use mavlink::Message;
    let (name, hz) = s
        .split_once('=')
        .ok_or_else(|| format!("--rate {s:?}: expected MESSAGE=HZ, e.g. ATTITUDE=50"))?;
    let id = match name.trim().parse::<u32>() {
        Ok(id) => id,
        Err(_) => MavMessage::message_id_from_name(&name.trim().to_ascii_uppercase()).ok_or_else(
            || format!("--rate {s:?}: {name:?} is not a message of the ardupilotmega dialect"),
        )?,
    };
    let hz: f64 = hz
        .trim()
        .parse()
        .ok()
        .filter(|h: &f64| h.is_finite() && *h >= 0.0)
        .ok_or_else(|| {
            format!("--rate {s:?}: {hz:?} is not a rate in Hz >= 0 (0 turns the message off)")
        })?;
    Ok((id, hz))
}

/// `rates` with `overrides` applied (replacing the rate of a message already listed).
pub fn with_overrides(mut rates: StreamRates, overrides: &[(u32, f64)]) -> StreamRates {
    for &(id, hz) in overrides {
        match rates.messages.iter_mut().find(|(m, _)| *m == id) {
            Some(e) => e.1 = hz,
            None => rates.messages.push((id, hz)),
        }
    }
    rates
}

struct Sender {
    enc: FrameEncoder,
    signer: Option<Signer>,
}

impl Sender {
    fn encode(&mut self, msg: &MavMessage) -> RawFrame {
        match &mut self.signer {
            Some(s) => {
                s.update_clock(morphwing_ros::clock::system_now_ns());
                self.enc.encode_signed(msg, s)
            }
            None => self.enc.encode(msg),
        }
    }
}

/// What the vehicle clock and the wing release in a frame of the target say.
fn frame_updates(f: &RawFrame, target: (u8, u8), out: &mut Vec<Update>) {
    if f.sysid() != target.0 || (target.1 != 0 && f.compid() != target.1) {
        return;
    }
    // Only messages that carry time_boot_ms and come often (ATTITUDE 30, ATTITUDE_QUATERNION
    // 31, SYSTEM_TIME 2) or announce the release (NAMED_VALUE_INT 252) are decoded again.
    if !matches!(f.msgid(), 2 | 30 | 31 | 252) {
        return;
    }
    match f.decode() {
        Ok(MavMessage::ATTITUDE(a)) => out.push(Update::VehicleClock(a.time_boot_ms)),
        Ok(MavMessage::ATTITUDE_QUATERNION(a)) => out.push(Update::VehicleClock(a.time_boot_ms)),
        Ok(MavMessage::SYSTEM_TIME(t)) => out.push(Update::VehicleClock(t.time_boot_ms)),
        Ok(MavMessage::NAMED_VALUE_INT(n)) => {
            let end = n.name.iter().position(|&b| b == 0).unwrap_or(n.name.len());
            if &n.name[..end] == morphwing_mavlink::wing::RELEASE_NAME.as_bytes() && n.value == 1 {
                out.push(Update::VehicleClock(n.time_boot_ms));
                out.push(Update::Release(Release::Vehicle {
                    release_boot_ms: n.time_boot_ms,
                }));
            }
        }
        _ => {}
    }
}

/// The update an output of the converter gives, if the dashboard shows it.
pub fn update_of(o: Output) -> Option<Update> {
    Some(match (o.topic, o.msg) {
        (_, RosMsg::State(s)) => Update::Vehicle(s),
        (topics::IMU_DATA, RosMsg::Imu(i)) => Update::Imu(i),
        (_, RosMsg::Airdata(a)) => Update::Airdata(a),
        (_, RosMsg::NavSatFix(g)) => Update::Global(g),
        (topics::REL_ALT, RosMsg::Float64(h)) => Update::RelAlt(h.data),
        (_, RosMsg::Battery(b)) => Update::Battery(b),
        (_, RosMsg::StatusText(t)) => Update::StatusText(t),
        (_, RosMsg::LinkStatus(l)) => Update::Link(l),
        _ => return None,
    })
}

fn lock(model: &Mutex<Model>) -> std::sync::MutexGuard<'_, Model> {
    match model.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    }
}

/// An open vehicle link, ready to [`MavlinkSource::run`].
pub struct MavlinkSource {
    opts: MavlinkOptions,
    link: Link,
}

/// Opens the link (a server address that cannot be bound fails here, before the screen starts;
/// clients keep retrying in the background).
pub async fn open(opts: MavlinkOptions) -> Result<MavlinkSource, MonitorError> {
    let link = Link::open(opts.url.clone(), opts.transport.clone())
        .await
        .map_err(MonitorError::Transport)?;
    tracing::info!(url = %opts.url, "MAVLink link open");
    Ok(MavlinkSource { opts, link })
}

impl MavlinkSource {
    /// The bound address of a server link (udpin, tcpin).
    pub fn local_addr(&self) -> Option<std::net::SocketAddr> {
        self.link.local_addr
    }

    /// Runs until `shutdown`, feeding `model`.
    pub async fn run(
        self,
        model: Arc<Mutex<Model>>,
        shutdown: Shutdown,
    ) -> Result<(), MonitorError> {
        run(self.opts, self.link, model, shutdown).await
    }
}

async fn run(
    opts: MavlinkOptions,
    mut link: Link,
    model: Arc<Mutex<Model>>,
    shutdown: Shutdown,
) -> Result<(), MonitorError> {
    let url = opts.url.to_string();
    let stats = LinkStatsConfig {
        target_sysid: opts.target_sysid,
        target_compid: opts.target_compid,
        ..LinkStatsConfig::default()
    };
    let conv = ConverterConfig {
        target_sysid: opts.target_sysid,
        target_compid: opts.target_compid,
        ..ConverterConfig::default()
    };
    let verifier = opts.signing_key.clone().map(Verifier::new);
    let mut proc = LinkProcessor::new(&url, stats, conv, verifier);
    let mut sender = Sender {
        enc: FrameEncoder::new(opts.sysid, opts.compid),
        signer: opts
            .signing_key
            .clone()
            .map(|k| Signer::new(k, 0, morphwing_ros::clock::system_now_ns())),
    };
    let target = (opts.target_sysid, opts.target_compid);
    let mut hb = tokio::time::interval(Duration::from_secs_f64(outgoing::HEARTBEAT_PERIOD));
    hb.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut status = tokio::time::interval(Duration::from_secs_f64(opts.status_period_s.max(0.05)));
    status.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let (mut events, mut outs, mut updates) = (Vec::new(), Vec::new(), Vec::new());
    let mut reconnects_seen = 0u64;
    loop {
        tokio::select! {
            _ = shutdown.wait() => return Ok(()),
            inc = link.rx.recv() => {
                let Some(inc) = inc else {
                    return Err(MonitorError::LinkClosed(url));
                };
                match inc {
                    Incoming::Datagram { data, recv_ns } => proc.on_datagram(&data, recv_ns, &mut events, &mut outs),
                    Incoming::Bytes { data, recv_ns } => proc.on_bytes(&data, recv_ns, &mut events, &mut outs),
                    Incoming::Reconnected => {
                        let r = link.reconnects();
                        while reconnects_seen < r {
                            proc.stats_mut().on_reconnect();
                            reconnects_seen += 1;
                        }
                        tracing::info!(%url, "link re-established");
                    }
                    Incoming::Connected(peer) => tracing::info!(%url, %peer, "link up"),
                    Incoming::Disconnected(why) => tracing::warn!(%url, %why, "link down"),
                }
                for ev in events.drain(..) {
                    match ev {
                        LinkEvent::Frame(f) => frame_updates(&f, target, &mut updates),
                        LinkEvent::Transition(LinkTransition::Connected { sysid, compid }) => {
                            tracing::info!(sysid, compid, "vehicle connected");
                            if opts.request_streams {
                                let mut msgs = outgoing::request_data_stream_messages(target.0, target.1, &opts.stream_rates);
                                msgs.extend(outgoing::set_message_interval_commands(target.0, target.1, &opts.stream_rates));
                                for m in msgs {
                                    let f = sender.encode(&m);
                                    proc.stats_mut().on_sent(f.len());
                                    let _ = link.tx.try_send(f.bytes().to_vec());
                                }
                            }
                        }
                        LinkEvent::Transition(LinkTransition::Lost { heartbeat_age }) => {
                            tracing::warn!(heartbeat_age, "vehicle lost");
                        }
                        LinkEvent::ParseError(_) | LinkEvent::Rejected(..) => {}
                    }
                }
                updates.extend(outs.drain(..).filter_map(update_of));
                if !updates.is_empty() {
                    let now = morphwing_ros::clock::system_now_ns();
                    let mut m = lock(&model);
                    for u in updates.drain(..) {
                        m.apply(u, now);
                    }
                }
            }
            _ = hb.tick() => {
                let f = sender.encode(&gcs_heartbeat());
                proc.stats_mut().on_sent(f.len());
                // try_send: a link that is down (no peer yet) must not stall the data path.
                let _ = link.tx.try_send(f.bytes().to_vec());
            }
            _ = status.tick() => {
                let now = morphwing_ros::clock::system_now_ns();
                proc.poll(now, &mut events, &mut outs);
                events.clear();
                let ls = proc.link_status(now);
                let mut m = lock(&model);
                for u in outs.drain(..).filter_map(update_of) {
                    m.apply(u, now);
                }
                m.apply(Update::Link(ls), now);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_arguments() {
        assert_eq!(parse_rate("ATTITUDE=50"), Ok((30, 50.0)));
        assert_eq!(parse_rate("vfr_hud=5"), Ok((74, 5.0)));
        assert_eq!(parse_rate("105=0"), Ok((105, 0.0)));
        let e = parse_rate("NOPE=3").unwrap_err();
        assert!(e.contains("\"NOPE\"") && e.contains("ardupilotmega"), "{e}");
        assert!(parse_rate("ATTITUDE").unwrap_err().contains("MESSAGE=HZ"));
        assert!(parse_rate("ATTITUDE=-1").unwrap_err().contains(">= 0"));
        let r = with_overrides(StreamRates::default(), &[(30, 20.0), (31, 50.0)]);
        assert!(r.messages.contains(&(30, 20.0)) && r.messages.contains(&(31, 50.0)));
        assert_eq!(
            r.messages.iter().filter(|(id, _)| *id == 30).count(),
            1,
            "replaced, not added"
        );
    }

    #[test]
    fn heartbeat_is_a_ground_station() {
        let mut enc = FrameEncoder::new(GCS_SYSID, GCS_COMPID);
        let f = enc.encode(&gcs_heartbeat());
        assert_eq!((f.sysid(), f.compid(), f.msgid()), (255, 190, 0));
        match f.decode() {
            Ok(MavMessage::HEARTBEAT(h)) => {
                assert_eq!(h.mavtype, MavType::MAV_TYPE_GCS);
                assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_INVALID);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn release_and_clock_from_frames() {
        use morphwing_mavlink::ardupilotmega::{ATTITUDE_DATA, NAMED_VALUE_INT_DATA};
        let mut enc = FrameEncoder::new(1, 1);
        let mut name = [0u8; 10];
        name[..8].copy_from_slice(b"WING_REL");
        let rel = enc.encode(&MavMessage::NAMED_VALUE_INT(NAMED_VALUE_INT_DATA {
            time_boot_ms: 42_000,
            value: 1,
            name: name.into(),
        }));
        let att = enc.encode(&MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: 43_500,
            ..Default::default()
        }));
        let mut out = Vec::new();
        frame_updates(&rel, (1, 1), &mut out);
        frame_updates(&att, (1, 1), &mut out);
        frame_updates(&att, (2, 1), &mut out); // another system: ignored
        assert_eq!(
            out,
            vec![
                Update::VehicleClock(42_000),
                Update::Release(Release::Vehicle {
                    release_boot_ms: 42_000
                }),
                Update::VehicleClock(43_500),
            ]
        );
        let mut other = [0u8; 10];
        other[..4].copy_from_slice(b"WING");
        let f = enc.encode(&MavMessage::NAMED_VALUE_INT(NAMED_VALUE_INT_DATA {
            time_boot_ms: 1,
            value: 1,
            name: other.into(),
        }));
        let mut out = Vec::new();
        frame_updates(&f, (1, 1), &mut out);
        assert!(out.is_empty());
    }
}
