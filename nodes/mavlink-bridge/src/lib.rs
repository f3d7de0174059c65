//! The `mavlink_bridge` ROS 2 node: the UAV's MAVLink telemetry on ROS 2, converted exactly as
//! MAVROS converts it, with link health MAVROS does not have, the wing deploy command, ground
//! station forwarding and MAVLink 2 signing.
//!
//! ```text
//! morphwing node mavlink-bridge --url ADDRESS [--gcs ADDRESS] [--target-system N]
//!     [--signing-key FILE] [--rate MESSAGE=HZ ...] [--ros-args -r __ns:=/uav -p name:=value ...]
//! ```
//!
//! The MAVLink side is the ROS-free I/O core [`morphwing_mavlink::bridge`] (transports with
//! reconnection, framing with error accounting, signing, statistics, conversion, our 1 Hz
//! HEARTBEAT as an onboard computer 1/191, stream requests on connect, `--gcs` forwarding,
//! commands with retries). This crate is the ROS half:
//!
//! - node `mavlink_bridge` in namespace `/uav` (`-r __ns:=/other` moves every relative topic);
//! - publishes (relative names under the namespace):
//!   - `state` morphwing_msgs/VehicleState, latched (reliable, transient local, depth 1), from
//!     HEARTBEAT; one `connected: false` state at start and on link loss;
//!   - `imu/data`, `imu/data_raw` sensor_msgs/Imu (orientation ENU <- FLU, angular velocity
//!     [rad/s] and linear acceleration (specific force) [m/s^2] in body FLU, covariances as
//!     MAVROS, unknown ones marked with element 0 = -1), `global_position/global`
//!     sensor_msgs/NavSatFix [deg, m], `global_position/rel_alt` std_msgs/Float64 [m],
//!     `airdata` morphwing_msgs/Airdata (VFR_HUD), `battery` sensor_msgs/BatteryState [V, A],
//!     `time_reference` sensor_msgs/TimeReference (the vehicle's clock from SYSTEM_TIME) with
//!     the `sensor_qos` profile (default: reliable, keep last 10, REP-2003);
//!   - `statustext` morphwing_msgs/StatusText, `link` morphwing_msgs/LinkStatus (1 Hz) and
//!     `/diagnostics` diagnostic_msgs/DiagnosticArray (1 Hz, absolute), rclcpp default QoS;
//!   - `mavlink/from` morphwing_msgs/MavlinkFrame: every accepted frame byte for byte,
//!     reliable with a deep history (`mavlink_from_depth`, default 1000);
//!   - `/wing/release` std_msgs/Empty (absolute), once per release the vehicle announces;
//! - serves `cmd/deploy_wing` std_srvs/Trigger: sends MAV_CMD_DO_GRIPPER (1, release) and
//!   answers when the COMMAND_ACK arrives (success = MAV_RESULT_ACCEPTED) or after the retries;
//! - header stamps are receive times [ns since the Unix epoch, system clock]; the vehicle's own
//!   time is on `time_reference` and inside the raw frames on `mavlink/from`.
//!
//! Publishing never blocks the MAVLink receive path: see [`publish`].

#![warn(missing_docs)]

pub mod config;
pub mod publish;

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Duration;

use futures::StreamExt;
use morphwing_mavlink::bridge::{self, BridgeConfig, BridgeHandle};
use morphwing_mavlink::convert::{Output, RosMsg, ros_time, topics};
use morphwing_mavlink::wing::{CommandAck, CommandError, accepted, result_name};
use morphwing_msgs::msg::VehicleState;
use morphwing_msgs::std_msgs::msg::Header;
use morphwing_msgs::std_srvs::srv::{Trigger, Trigger_Response};
use morphwing_ros::{ParamValue, RosArgs, RosNode};
use tokio::sync::{mpsc, oneshot};
use tracing::{error, info, warn};

pub use config::{BridgeArgs, Settings, StreamRate, node_spec};
pub use publish::{PublisherQos, Publishers, TopicStats};

/// Errors of the bridge node.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// Plumbing or DDS error (names, parameters files, participants).
    #[error(transparent)]
    Ros(#[from] morphwing_ros::RosError),
    /// Neither `--url` nor the parameter `url` was given.
    #[error(
        "no vehicle link: give --url ADDRESS or the parameter url (e.g. --ros-args -p url:=udpin:0.0.0.0:14550)"
    )]
    NoUrl,
    /// A command-line option is wrong.
    #[error("option {option}: {reason}")]
    Option {
        /// The option.
        option: String,
        /// What is wrong.
        reason: String,
    },
    /// A parameter value is wrong.
    #[error("parameter '{name}' = {value}: {reason}")]
    Param {
        /// Parameter name.
        name: String,
        /// The value as given.
        value: String,
        /// What is wrong.
        reason: String,
    },
    /// The signing key file is unusable.
    #[error(transparent)]
    SigningKey(#[from] morphwing_mavlink::signing::KeyError),
    /// The geoid file is unusable.
    #[error(transparent)]
    Geoid(#[from] morphwing_mavlink::geoid::GeoidError),
    /// The vehicle or ground-station link could not be opened (a server address that cannot be
    /// bound).
    #[error(transparent)]
    Transport(#[from] morphwing_mavlink::transport::TransportError),
    /// Signal handling could not be set up.
    #[error("signal handling: {0}")]
    Io(#[from] std::io::Error),
}

/// The std_srvs/Trigger answer for the outcome of the deploy command.
pub fn trigger_response(r: &Result<CommandAck, CommandError>) -> Trigger_Response {
    match r {
        Ok(ack) if accepted(ack) => Trigger_Response {
            success: true,
            message: format!(
                "wing deploy command (MAV_CMD_DO_GRIPPER 1, release) ACCEPTED by {}/{}",
                ack.sysid, ack.compid
            ),
        },
        Ok(ack) => Trigger_Response {
            success: false,
            message: format!(
                "wing deploy command refused by {}/{}: MAV_RESULT_{} ({}){}",
                ack.sysid,
                ack.compid,
                result_name(ack.result),
                ack.result,
                if ack.result == morphwing_mavlink::wing::RESULT_DENIED {
                    "; the wing was already released"
                } else {
                    ""
                }
            ),
        },
        Err(e) => Trigger_Response {
            success: false,
            message: format!("wing deploy command failed: {e}"),
        },
    }
}

/// The state published before the first HEARTBEAT: not connected, identity of the target.
pub fn initial_state(cfg: &BridgeConfig, now_ns: i64) -> VehicleState {
    VehicleState {
        header: Header {
            stamp: ros_time(now_ns),
            frame_id: cfg.converter.frame_id.clone(),
        },
        connected: false,
        sysid: cfg.target_sysid,
        compid: cfg.target_compid,
        ..Default::default()
    }
}

/// A running I/O core and the task moving its outputs to the publishers.
struct Core {
    handle: BridgeHandle,
    forwarder: tokio::task::JoinHandle<()>,
    cfg: BridgeConfig,
}

impl Drop for Core {
    fn drop(&mut self) {
        self.forwarder.abort();
    }
}

async fn forward(
    mut outputs: mpsc::Receiver<Output>,
    pubs: Arc<Publishers>,
    url: String,
    status_ns: String,
) {
    while let Some(mut o) = outputs.recv().await {
        if let RosMsg::Diagnostics(d) = &mut o.msg {
            d.status.push(pubs.diagnostic_status(&url));
            for s in &mut d.status {
                // "mavlink_bridge: ..." -> "/uav/mavlink_bridge: ..." so two bridges differ.
                if let Some(rest) = s.name.strip_prefix("mavlink_bridge:") {
                    s.name = format!("{status_ns}:{rest}");
                }
            }
        }
        pubs.dispatch(o);
    }
}

async fn start_core(
    cfg: BridgeConfig,
    pubs: Arc<Publishers>,
    node_fqn: &str,
) -> Result<Core, morphwing_mavlink::transport::TransportError> {
    // A restart re-binds the address the previous core held; its sockets close when its
    // aborted tasks are dropped, a moment later.
    let mut attempt = 0;
    let mut handle = loop {
        match bridge::start(cfg.clone()).await {
            Ok(h) => break h,
            Err(e) if e.source.kind() == std::io::ErrorKind::AddrInUse && attempt < 40 => {
                attempt += 1;
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
            Err(e) => return Err(e),
        }
    };
    let (_, empty) = mpsc::channel(1);
    let outputs = std::mem::replace(&mut handle.outputs, empty);
    let forwarder = tokio::spawn(forward(
        outputs,
        pubs,
        cfg.url.to_string(),
        node_fqn.to_string(),
    ));
    Ok(Core {
        handle,
        forwarder,
        cfg,
    })
}

fn describe(cfg: &BridgeConfig) -> String {
    format!(
        "vehicle link {} (target {}/{}, we are {}/{}){}{}",
        cfg.url,
        cfg.target_sysid,
        cfg.target_compid,
        cfg.sysid,
        cfg.compid,
        cfg.gcs
            .as_ref()
            .map(|g| format!(", ground station {g}"))
            .unwrap_or_default(),
        if cfg.signing_key.is_some() {
            ", MAVLink 2 signing on"
        } else {
            ""
        }
    )
}

/// How long parameter changes are collected before the link restarts with them [s]: 0.2 s, so
/// that a parameters file or a `set_parameters` call with several values restarts it once.
pub const RESTART_DEBOUNCE: f64 = 0.2;

/// How [`run_with`] runs the node.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// ROS domain; `None` reads `ROS_DOMAIN_ID` (default 0).
    pub domain: Option<u16>,
    /// Stops the node when triggered; `None` stops it on SIGINT/SIGTERM.
    pub shutdown: Option<morphwing_ros::shutdown::Shutdown>,
}

/// Runs the bridge node until SIGINT/SIGTERM.
pub async fn run(args: BridgeArgs, ros_args: RosArgs) -> Result<(), BridgeError> {
    run_with(args, ros_args, RunOptions::default()).await
}

/// Runs the bridge node until `opts.shutdown` (or a signal) stops it, on `opts.domain` (or
/// `ROS_DOMAIN_ID`); for embedding the node in another program or a test.
pub async fn run_with(
    args: BridgeArgs,
    ros_args: RosArgs,
    opts: RunOptions,
) -> Result<(), BridgeError> {
    let spec = config::node_spec(&args)?;
    let param_names: Vec<String> = spec.params.iter().map(|p| p.name.clone()).collect();
    let mut node = match opts.domain {
        Some(d) => RosNode::with_domain(spec, &ros_args, d)?,
        None => RosNode::new(spec, &ros_args)?,
    };
    let settings = Settings::from_params(&|n: &str| node.param(n))?;
    node.start()?;
    let fqn = node.fully_qualified_name();
    let pq = PublisherQos::new(&settings.sensor_qos, settings.mavlink_from_depth)?;
    let pubs = Arc::new(Publishers::new(&mut node, &pq, settings.publish_queue)?);
    let server = Arc::new(node.service::<Trigger>("cmd/deploy_wing")?);
    let responder = node.responder();
    let mut changes = node
        .take_param_changes()
        .ok_or_else(|| morphwing_ros::RosError::Config("parameter changes taken twice".into()))?;
    let shutdown = match opts.shutdown {
        Some(s) => s,
        None => morphwing_ros::shutdown::Shutdown::on_signals()?,
    };

    pubs.dispatch(Output {
        topic: topics::STATE,
        msg: RosMsg::State(initial_state(
            &settings.core,
            morphwing_ros::clock::system_now_ns(),
        )),
    });
    let mut core = start_core(settings.core.clone(), Arc::clone(&pubs), &fqn).await?;
    info!(
        "{fqn}: {}; topics under {}, deploy service {}",
        describe(&core.cfg),
        node.namespace(),
        node.resolve("cmd/deploy_wing")?
    );

    // The deploy service: requests go to the main loop (which owns the core), answers come
    // back when the command completes; several calls may be in flight.
    let (svc_tx, mut svc_rx) = mpsc::channel::<oneshot::Sender<Trigger_Response>>(16);
    {
        let server = Arc::clone(&server);
        tokio::spawn(async move {
            let mut reqs = Box::pin(server.receive_request_stream());
            while let Some(r) = reqs.next().await {
                match r {
                    Ok((id, _req)) => {
                        let (tx, rx) = oneshot::channel();
                        if svc_tx.send(tx).await.is_err() {
                            return;
                        }
                        let server = Arc::clone(&server);
                        let responder = responder.clone();
                        tokio::spawn(async move {
                            let resp = rx.await.unwrap_or(Trigger_Response {
                                success: false,
                                message: "mavlink_bridge shutting down".into(),
                            });
                            if let Err(e) = responder.respond(&server, id, resp).await {
                                warn!("deploy_wing response: {e}");
                            }
                        });
                    }
                    Err(e) => warn!("deploy_wing request: {e:?}"),
                }
            }
        });
    }

    let mut restart_at: Option<tokio::time::Instant> = None;
    let snapshot = |node: &RosNode| -> BTreeMap<String, ParamValue> {
        param_names
            .iter()
            .filter_map(|n| node.param(n).map(|v| (n.clone(), v)))
            .collect()
    };
    let mut applied = snapshot(&node);
    loop {
        let restart_sleep = async {
            match restart_at {
                Some(t) => tokio::time::sleep_until(t).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            _ = shutdown.wait() => break,
            Some(reply) = svc_rx.recv() => {
                info!("deploy_wing: sending the wing deploy command to {}/{}", core.cfg.target_sysid, core.cfg.target_compid);
                let fut = core.handle.deploy_request();
                tokio::spawn(async move {
                    let r = fut.await;
                    let resp = trigger_response(&r);
                    if resp.success { info!("deploy_wing: {}", resp.message) } else { warn!("deploy_wing: {}", resp.message) }
                    let _ = reply.send(resp);
                });
            }
            Some(c) = changes.recv() => {
                // ros2-client reports every declared parameter once at start, and a set to the
                // same value is no change: only a new value counts.
                if applied.get(&c.name) == Some(&c.value) {
                    continue;
                }
                if config::START_ONLY.contains(&c.name.as_str()) {
                    warn!("parameter {} is read at start only: restart the node to apply {}", c.name, c.value);
                } else {
                    restart_at = Some(tokio::time::Instant::now() + Duration::from_secs_f64(RESTART_DEBOUNCE));
                }
            }
            _ = restart_sleep => {
                restart_at = None;
                let now_params = snapshot(&node);
                let changed: Vec<&str> = now_params
                    .iter()
                    .filter(|(k, v)| applied.get(*k) != Some(*v) && !config::START_ONLY.contains(&k.as_str()))
                    .map(|(k, _)| k.as_str())
                    .collect();
                if changed.is_empty() {
                    continue;
                }
                let new = match Settings::from_params(&|n: &str| node.param(n)) {
                    Ok(s) => s.core,
                    Err(e) => { error!("new parameters not applied: {e}; the link keeps running as before"); continue; }
                };
                let old = core.cfg.clone();
                info!("parameters {} changed: restarting the MAVLink link with {}", changed.join(", "), describe(&new));
                applied = now_params;
                drop(core);
                core = match start_core(new, Arc::clone(&pubs), &fqn).await {
                    Ok(c) => c,
                    Err(e) => {
                        error!("{e}: going back to the previous link settings");
                        start_core(old, Arc::clone(&pubs), &fqn).await?
                    }
                };
            }
            _ = &mut core.forwarder => {
                error!("the MAVLink link task ended; restarting it in 1 s");
                tokio::time::sleep(Duration::from_secs(1)).await;
                let cfg = core.cfg.clone();
                drop(core);
                core = start_core(cfg, Arc::clone(&pubs), &fqn).await?;
            }
        }
    }
    info!("shutting down");
    drop(core);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use morphwing_mavlink::wing::RESULT_DENIED;

    fn ack(result: u8) -> CommandAck {
        CommandAck {
            command: 211,
            result,
            progress: 0,
            result_param2: 0,
            target_system: 1,
            target_component: 191,
            sysid: 1,
            compid: 1,
        }
    }

    #[test]
    fn trigger_success_only_for_accepted() {
        let r = trigger_response(&Ok(ack(0)));
        assert!(
            r.success && r.message.contains("ACCEPTED by 1/1"),
            "{}",
            r.message
        );
        let r = trigger_response(&Ok(ack(RESULT_DENIED)));
        assert!(
            !r.success && r.message.contains("DENIED") && r.message.contains("already released")
        );
        let r = trigger_response(&Ok(ack(4)));
        assert!(!r.success && r.message.contains("FAILED"));
        let r = trigger_response(&Err(CommandError::Timeout {
            command: 211,
            sysid: 1,
            compid: 1,
            attempts: 4,
            timeout: 1.5,
        }));
        assert!(
            !r.success && r.message.contains("after 4 transmissions"),
            "{}",
            r.message
        );
    }

    #[test]
    fn initial_state_is_not_connected_and_names_the_target() {
        let mut cfg = BridgeConfig::new("udpin:0.0.0.0:14550".parse().unwrap_or_else(|_| {
            morphwing_mavlink::transport::Address::UdpIn("0.0.0.0:14550".into())
        }));
        cfg.target_sysid = 4;
        let s = initial_state(&cfg, 1_500_000_000_123_456_789);
        assert!(!s.connected);
        assert_eq!((s.sysid, s.compid), (4, 1));
        assert_eq!(s.header.stamp.sec, 1_500_000_000);
        assert_eq!(s.header.stamp.nanosec, 123_456_789);
        assert_eq!(s.header.frame_id, "base_link");
    }
}
