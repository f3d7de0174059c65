//! The I/O core of the mavlink_bridge node, without ROS: a vehicle link (and optionally a
//! ground-station link) on tokio, our HEARTBEAT at 1 Hz, stream-rate requests on connect,
//! forwarding, signing, statistics, conversion, and commands with retries. The node publishes
//! the [`Output`]s it yields and serves `/uav/cmd/deploy_wing` with [`BridgeHandle::deploy_wing`].

use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::sync::{broadcast, mpsc, oneshot};

use crate::convert::{ConverterConfig, Output, RosMsg, topics};
use crate::dialect::MavMessage;
use crate::frame::{FrameEncoder, RawFrame};
use crate::gcs::GcsForwarder;
use crate::link::{LinkEvent, LinkProcessor};
use crate::outgoing::{self, StreamRates};
use crate::signing::{Signer, SigningKey, Verifier};
use crate::stats::{LinkStatsConfig, LinkTransition};
use crate::transport::{Address, Incoming, Link, TransportConfig, TransportError, now_ns};
use crate::wing::{CommandAck, CommandError, CommandLong, RetryPolicy, command_ack, send_command};

/// Settings of the bridge core.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    /// Vehicle link.
    pub url: Address,
    /// Ground-station link to forward to.
    pub gcs: Option<Address>,
    /// Our system id. Default 1: as MAVROS (`system_id`), the onboard computer belongs to the
    /// vehicle's system.
    pub sysid: u8,
    /// Our component id. Default 191, MAV_COMP_ID_ONBOARD_COMPUTER.
    pub compid: u8,
    /// Vehicle system / autopilot component.
    pub target_sysid: u8,
    /// Vehicle autopilot component.
    pub target_compid: u8,
    /// MAVLink 2 signing key: sign what we send, reject unsigned or badly signed input.
    pub signing_key: Option<SigningKey>,
    /// Signing link id of our frames. Default 0.
    pub link_id: u8,
    /// Rates requested on connect.
    pub stream_rates: StreamRates,
    /// Send the requests at all (default true).
    pub request_streams: bool,
    /// Transport behaviour.
    pub transport: TransportConfig,
    /// Statistics.
    pub stats: LinkStatsConfig,
    /// Conversion.
    pub converter: ConverterConfig,
    /// Period of LinkStatus and diagnostics [s]. Default 1 s (/uav/link at 1 Hz).
    pub status_period: f64,
    /// Command protocol.
    pub retry: RetryPolicy,
}

impl BridgeConfig {
    /// Defaults for `url`.
    pub fn new(url: Address) -> BridgeConfig {
        BridgeConfig {
            url,
            gcs: None,
            sysid: 1,
            compid: outgoing::ONBOARD_COMPUTER_COMPID,
            target_sysid: 1,
            target_compid: 1,
            signing_key: None,
            link_id: 0,
            stream_rates: StreamRates::default(),
            request_streams: true,
            transport: TransportConfig::default(),
            stats: LinkStatsConfig::default(),
            converter: ConverterConfig::default(),
            status_period: 1.0,
            retry: RetryPolicy::default(),
        }
    }
}

struct Sender {
    enc: FrameEncoder,
    signer: Option<Signer>,
}

impl Sender {
    fn encode(&mut self, msg: &MavMessage) -> RawFrame {
        match &mut self.signer {
            Some(s) => {
                s.update_clock(now_ns());
                self.enc.encode_signed(msg, s)
            }
            None => self.enc.encode(msg),
        }
    }
}

enum Request {
    Command(
        CommandLong,
        oneshot::Sender<Result<CommandAck, CommandError>>,
    ),
}

/// Handle of a running bridge core.
pub struct BridgeHandle {
    /// Messages to publish.
    pub outputs: mpsc::Receiver<Output>,
    requests: mpsc::Sender<Request>,
    target: (u8, u8),
    task: tokio::task::JoinHandle<()>,
}

impl Drop for BridgeHandle {
    fn drop(&mut self) {
        self.task.abort();
    }
}

impl BridgeHandle {
    /// Sends a COMMAND_LONG with retries and waits for its final COMMAND_ACK.
    pub async fn command(&self, cmd: CommandLong) -> Result<CommandAck, CommandError> {
        self.command_request(cmd).await
    }

    /// The wing deploy command (MAV_CMD_DO_GRIPPER 1, release) to the target.
    pub async fn deploy_wing(&self) -> Result<CommandAck, CommandError> {
        self.deploy_request().await
    }

    /// Like [`BridgeHandle::deploy_wing`], as a future that does not borrow the handle (so a
    /// service callback can await it while the outputs are being drained).
    pub fn deploy_request(
        &self,
    ) -> impl std::future::Future<Output = Result<CommandAck, CommandError>> + Send + 'static {
        self.command_request(CommandLong::deploy_wing(self.target.0, self.target.1))
    }

    /// Like [`BridgeHandle::command`], as a future that does not borrow the handle.
    pub fn command_request(
        &self,
        cmd: CommandLong,
    ) -> impl std::future::Future<Output = Result<CommandAck, CommandError>> + Send + 'static {
        let requests = self.requests.clone();
        async move {
            let id = cmd.command as u32;
            let (tx, rx) = oneshot::channel();
            requests
                .send(Request::Command(cmd, tx))
                .await
                .map_err(|_| CommandError::LinkClosed(id))?;
            rx.await.map_err(|_| CommandError::LinkClosed(id))?
        }
    }
}

/// Opens the links and starts the bridge core.
pub async fn start(cfg: BridgeConfig) -> Result<BridgeHandle, TransportError> {
    let vehicle = Link::open(cfg.url.clone(), cfg.transport.clone()).await?;
    let gcs = match &cfg.gcs {
        Some(a) => Some(Link::open(a.clone(), cfg.transport.clone()).await?),
        None => None,
    };
    let (out_tx, outputs) = mpsc::channel(4096);
    let (req_tx, req_rx) = mpsc::channel(16);
    let target = (cfg.target_sysid, cfg.target_compid);
    let task = tokio::spawn(run(cfg, vehicle, gcs, out_tx, req_rx));
    Ok(BridgeHandle {
        outputs,
        requests: req_tx,
        target,
        task,
    })
}

async fn run(
    cfg: BridgeConfig,
    mut vehicle: Link,
    mut gcs: Option<Link>,
    out_tx: mpsc::Sender<Output>,
    mut req_rx: mpsc::Receiver<Request>,
) {
    let url = cfg.url.to_string();
    let mut stats_cfg = cfg.stats.clone();
    stats_cfg.target_sysid = cfg.target_sysid;
    stats_cfg.target_compid = cfg.target_compid;
    let mut conv_cfg = cfg.converter.clone();
    conv_cfg.target_sysid = cfg.target_sysid;
    conv_cfg.target_compid = cfg.target_compid;
    let verifier = cfg.signing_key.clone().map(Verifier::new);
    let mut proc = LinkProcessor::new(&url, stats_cfg, conv_cfg, verifier);
    let sender = Arc::new(Mutex::new(Sender {
        enc: FrameEncoder::new(cfg.sysid, cfg.compid),
        signer: cfg
            .signing_key
            .clone()
            .map(|k| Signer::new(k, cfg.link_id, now_ns())),
    }));
    let encode = {
        let s = sender.clone();
        move |m: &MavMessage| -> RawFrame {
            match s.lock() {
                Ok(mut g) => g.encode(m),
                Err(p) => p.into_inner().encode(m),
            }
        }
    };
    let (ack_tx, _) = broadcast::channel::<CommandAck>(64);
    let mut fwd = GcsForwarder::new();
    // Delay, not Burst: after a stall (a suspended process, a loaded machine) the timers resume
    // their period instead of firing the missed ticks back to back.
    let mut hb = tokio::time::interval(Duration::from_secs_f64(outgoing::HEARTBEAT_PERIOD));
    hb.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut status = tokio::time::interval(Duration::from_secs_f64(cfg.status_period.max(0.05)));
    status.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let (mut events, mut outs) = (Vec::new(), Vec::new());
    let mut reconnects_seen = 0u64;
    let enc = encode.clone();
    loop {
        tokio::select! {
            inc = vehicle.rx.recv() => {
                let Some(inc) = inc else { return };
                match inc {
                    Incoming::Datagram { data, recv_ns } => proc.on_datagram(&data, recv_ns, &mut events, &mut outs),
                    Incoming::Bytes { data, recv_ns } => proc.on_bytes(&data, recv_ns, &mut events, &mut outs),
                    Incoming::Reconnected => {
                        let r = vehicle.reconnects();
                        while reconnects_seen < r { proc.stats_mut().on_reconnect(); reconnects_seen += 1; }
                        tracing::info!(%url, "vehicle link re-established");
                    }
                    Incoming::Connected(peer) => {
                        tracing::info!(%url, %peer, "vehicle link up");
                        // Announce ourselves at once on a new connection (on udpin, to the peer
                        // just learnt: the ticks before it, even one a moment ago, had nowhere
                        // to go), then every second from here.
                        let f = enc(&outgoing::heartbeat());
                        proc.stats_mut().on_sent(f.len());
                        let _ = vehicle.tx.try_send(f.bytes().to_vec());
                        hb.reset();
                    }
                    Incoming::Disconnected(why) => tracing::warn!(%url, %why, "vehicle link down"),
                }
                for ev in events.drain(..) {
                    match ev {
                        LinkEvent::Frame(f) => {
                            if let Some(a) = command_ack(&f) { let _ = ack_tx.send(a); }
                            if let Some(g) = &gcs {
                                let _ = g.tx.try_send(fwd.from_vehicle(&f).to_vec());
                            }
                        }
                        LinkEvent::Transition(LinkTransition::Connected { .. }) if cfg.request_streams => {
                            // Coarse stream groups first (older ArduPilot), then the per-message
                            // intervals, which override the group rates where supported.
                            let mut msgs = outgoing::request_data_stream_messages(cfg.target_sysid, cfg.target_compid, &cfg.stream_rates);
                            msgs.extend(outgoing::set_message_interval_commands(cfg.target_sysid, cfg.target_compid, &cfg.stream_rates));
                            for m in msgs {
                                let f = enc(&m);
                                proc.stats_mut().on_sent(f.len());
                                let _ = vehicle.tx.try_send(f.bytes().to_vec());
                            }
                        }
                        _ => {}
                    }
                }
                for o in outs.drain(..) {
                    if out_tx.send(o).await.is_err() { return; }
                }
            }
            inc = async { match &mut gcs { Some(g) => g.rx.recv().await, None => std::future::pending().await } } => {
                match inc {
                    None => gcs = None,
                    Some(Incoming::Datagram { data, .. }) => for f in fwd.from_gcs(&data, true) {
                        proc.stats_mut().on_sent(f.len());
                        let _ = vehicle.tx.try_send(f.bytes().to_vec());
                    },
                    Some(Incoming::Bytes { data, .. }) => for f in fwd.from_gcs(&data, false) {
                        proc.stats_mut().on_sent(f.len());
                        let _ = vehicle.tx.try_send(f.bytes().to_vec());
                    },
                    Some(_) => {}
                }
            }
            _ = hb.tick() => {
                let f = enc(&outgoing::heartbeat());
                proc.stats_mut().on_sent(f.len());
                let _ = vehicle.tx.try_send(f.bytes().to_vec());
            }
            _ = status.tick() => {
                let now = now_ns();
                proc.poll(now, &mut events, &mut outs);
                events.clear();
                let ls = proc.link_status(now);
                let diag = proc.diagnostics(now);
                outs.push(Output { topic: topics::LINK, msg: RosMsg::LinkStatus(ls) });
                outs.push(Output { topic: topics::DIAGNOSTICS, msg: RosMsg::Diagnostics(diag) });
                for o in outs.drain(..) {
                    if out_tx.send(o).await.is_err() { return; }
                }
            }
            // A closed request channel disables this branch (matching `None` here would make
            // the loop spin on it).
            Some(req) = req_rx.recv() => {
                match req {
                    Request::Command(cmd, reply) => {
                        let tx = vehicle.tx.clone();
                        let mut acks = ack_tx.subscribe();
                        let policy = cfg.retry;
                        let e = encode.clone();
                        tokio::spawn(async move {
                            let r = send_command(&cmd, policy, e, &tx, &mut acks).await;
                            let _ = reply.send(r);
                        });
                    }
                }
            }
        }
    }
}
