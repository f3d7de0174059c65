//! The vehicle's link: rust-mavlink address spellings, and the transports of
//! `morphwing_mavlink::transport` where they behave as a vehicle must (`udpout`, `serial`, with
//! their reconnection).
//!
//! Four forms need a behaviour the shared transport does not have, and are served here by a
//! small adapter that yields the same [`Incoming`] events:
//! - `udpin` answers *every* peer heard (up to [`LinkOptions::max_udp_peers`]), not only the
//!   last one: MAVProxy and the bridge can both listen to one vehicle;
//! - `udpbcast` sends to a broadcast address (SO_BROADCAST) and hears replies from anyone;
//! - `tcpin` serves several clients at once, each with its own queue;
//! - `tcpout`: the shared one abandons a connection attempt whenever a frame is queued meanwhile
//!   (so a streaming vehicle leaves dead connections in the server's backlog); until that is
//!   fixed there, the tcpin client code serves it.
//!
//! Sending never blocks the simulation: a peer that cannot keep up loses frames (counted in
//! [`SendCounts::dropped`]). Incoming bytes of every source go through
//! [`morphwing_mavlink::link::LinkProcessor`] (see [`Inbound`]), so junk, checksum errors,
//! truncated frames and signatures are handled and counted exactly as the bridge does.

use morphwing_mavlink::convert::ConverterConfig;
use morphwing_mavlink::link::{LinkEvent, LinkProcessor};
use morphwing_mavlink::stats::{LinkSnapshot, LinkStatsConfig};
use morphwing_mavlink::transport::{self, Address, Incoming, TransportConfig, TransportError};
use morphwing_mavlink::{FrameCheck, RawFrame, SigningKey, Verifier};
use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;

/// A link address (rust-mavlink spellings; `udp:` and `tcp:` are accepted for `udpout:` and
/// `tcpout:`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkAddress {
    /// `udpin`, `udpout`, `tcpin`, `tcpout` or `serial`, as `morphwing_mavlink` parses them.
    Mavlink(Address),
    /// `udpbcast:HOST:PORT`: send to a broadcast address.
    UdpBcast(String),
}

/// Errors of the link layer.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The address is malformed.
    #[error(
        "--url `{url}`: {reason} (expected udpin:HOST:PORT, udpout:HOST:PORT, udpbcast:HOST:PORT, tcpin:HOST:PORT, tcpout:HOST:PORT or serial:PORT:BAUD)"
    )]
    Address {
        /// The address as given.
        url: String,
        /// What is wrong.
        reason: String,
    },
    /// The socket or port could not be opened.
    #[error("{what}: {source}")]
    Open {
        /// What was being opened.
        what: String,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The shared transport could not bind its server address.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

impl LinkAddress {
    /// Parses a rust-mavlink style address.
    pub fn parse(url: &str) -> Result<Self, LinkError> {
        let bad = |reason: String| LinkError::Address {
            url: url.to_string(),
            reason,
        };
        let (scheme, rest) = url
            .split_once(':')
            .ok_or_else(|| bad("no transport prefix".into()))?;
        // The grammar of HOST:PORT and PORT:BAUD is morphwing_mavlink's.
        let canonical = match scheme {
            "udp" | "udpbcast" => "udpout",
            "tcp" => "tcpout",
            other => other,
        };
        let addr: Address = format!("{canonical}:{rest}")
            .parse()
            .map_err(|e: transport::AddressError| bad(e.reason))?;
        match (scheme, addr) {
            ("udpbcast", Address::UdpOut(host_port)) => Ok(Self::UdpBcast(host_port)),
            (_, addr) => Ok(Self::Mavlink(addr)),
        }
    }
}

impl std::fmt::Display for LinkAddress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LinkAddress::Mavlink(a) => write!(f, "{a}"),
            LinkAddress::UdpBcast(a) => write!(f, "udpbcast:{a}"),
        }
    }
}

/// How the link is opened.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkOptions {
    /// Settings of the `morphwing_mavlink` transports (udpout, serial), and of tcpout's retries:
    /// reconnection delays [s] (tcpout retries every `reconnect_min`), UDP silence timeout [s],
    /// channel capacity [frames].
    pub transport: TransportConfig,
    /// Outgoing queue of each TCP connection (tcpin clients, tcpout) [frames].
    pub client_queue: usize,
    /// Most udpin peers answered at once.
    pub max_udp_peers: usize,
}

/// Depth of the queue of outgoing frames of the link (and of each tcpin client) [frames].
/// 256 is about 1.3 s of the default telemetry (about 200 frames/s): a peer further behind loses
/// frames instead of slowing the simulation down (uav-sim's queue depth so far).
pub const DEFAULT_SEND_QUEUE: usize = 256;

/// Delay between attempts to reach a tcpout server or to (re)open a serial port [s]: 1 s, the
/// retry period uav-sim always had, so a ground station started after the vehicle is served
/// within a second.
pub const DEFAULT_RECONNECT_INTERVAL: f64 = 1.0;

/// Most udpin peers answered at once; the longest known is forgotten when a new one comes.
/// 16: far more ground stations than a flight test runs, few enough that a stray sender costs
/// little.
pub const DEFAULT_MAX_UDP_PEERS: usize = 16;

impl Default for LinkOptions {
    fn default() -> Self {
        LinkOptions::new(DEFAULT_SEND_QUEUE, DEFAULT_RECONNECT_INTERVAL)
    }
}

impl LinkOptions {
    /// Options with a send queue of `send_queue` frames and a fixed reconnection interval
    /// `reconnect_interval_s` [s]; the rest are the `morphwing_mavlink` defaults.
    pub fn new(send_queue: usize, reconnect_interval_s: f64) -> Self {
        LinkOptions {
            transport: TransportConfig {
                reconnect_min: reconnect_interval_s,
                reconnect_max: reconnect_interval_s,
                channel_capacity: send_queue.max(1),
                ..TransportConfig::default()
            },
            client_queue: send_queue.max(1),
            max_udp_peers: DEFAULT_MAX_UDP_PEERS,
        }
    }
}

/// Frames handed to the operating system and frames lost, summed over the peers.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SendCounts {
    /// Frames sent (one per peer they went to).
    pub sent: u64,
    /// Frames not sent: a full queue or socket buffer, no peer yet, or the connection down.
    pub dropped: u64,
}

/// One event of a link and the source it came from: 0 for everything but the clients of a
/// tcpin link, which are numbered from 1 (each is a byte stream of its own).
#[derive(Debug, Clone, PartialEq)]
pub struct Input {
    /// The source.
    pub source: u64,
    /// What happened.
    pub event: Incoming,
}

#[derive(Debug, Default)]
struct FanCounters {
    sent: AtomicU64,
    dropped: AtomicU64,
}

/// The stream clients of a tcpin link and their outgoing queues.
type Clients = Arc<Mutex<Vec<mpsc::Sender<Arc<Vec<u8>>>>>>;

enum Out {
    /// A `morphwing_mavlink` transport, and whether its connection is up.
    Shared {
        link: transport::Link,
        up: Arc<AtomicBool>,
    },
    /// A UDP socket answering a list of peers.
    Udp {
        socket: Arc<UdpSocket>,
        peers: Arc<Mutex<Vec<SocketAddr>>>,
    },
    /// tcpin with several clients.
    Tcp { clients: Clients },
}

/// An open link: frames go to every peer, events come from all of them.
pub struct VehicleLink {
    out: Out,
    rx: Option<mpsc::Receiver<Input>>,
    counters: Arc<FanCounters>,
    tasks: Vec<JoinHandle<()>>,
    local_addr: Option<SocketAddr>,
}

impl Drop for VehicleLink {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

impl VehicleLink {
    /// Opens `addr`. Server addresses (udpin, tcpin) and udpbcast bind now, so a bad address
    /// fails here; clients (udpout, tcpout, serial) keep trying in the background.
    pub async fn open(addr: &LinkAddress, opts: &LinkOptions) -> Result<VehicleLink, LinkError> {
        let cap = opts.transport.channel_capacity.max(1);
        match addr {
            LinkAddress::Mavlink(Address::UdpIn(a)) => {
                let socket = bind_udp(a).await?;
                Ok(Self::udp(socket, Vec::new(), opts.max_udp_peers, cap))
            }
            LinkAddress::UdpBcast(a) => {
                let dest = resolve(a).await?;
                let socket = bind_udp(if dest.is_ipv6() {
                    "[::]:0"
                } else {
                    "0.0.0.0:0"
                })
                .await?;
                socket
                    .set_broadcast(true)
                    .map_err(|source| LinkError::Open {
                        what: "SO_BROADCAST".into(),
                        source,
                    })?;
                Ok(Self::udp(socket, vec![dest], 0, cap))
            }
            LinkAddress::Mavlink(Address::TcpIn(a)) => {
                let listener = TcpListener::bind(a)
                    .await
                    .map_err(|source| LinkError::Open {
                        what: format!("TCP listener on {a}"),
                        source,
                    })?;
                let local_addr = listener.local_addr().ok();
                Ok(Self::tcp(cap, local_addr, |clients, tx| {
                    accept_clients(listener, clients, opts.client_queue.max(1), tx)
                }))
            }
            LinkAddress::Mavlink(Address::TcpOut(a)) => {
                // Not the shared tcpout: it abandons its connection attempt whenever a frame is
                // queued meanwhile, and a streaming vehicle always has one queued, so servers
                // see connections that close at once. Until that is fixed there, the stream
                // client of tcpin serves one connection at a time.
                let retry = Duration::from_secs_f64(opts.transport.reconnect_min.max(0.01));
                let queue = opts.client_queue.max(1);
                Ok(Self::tcp(cap, None, |clients, tx| {
                    connect_client(a.clone(), retry, clients, queue, tx)
                }))
            }
            LinkAddress::Mavlink(a) => {
                let mut link = transport::Link::open(a.clone(), opts.transport.clone()).await?;
                let local_addr = link.local_addr;
                // The link's events, relabelled with their source; they also tell whether the
                // connection is up. Frames are only queued while it is: one queued while down
                // would go out seconds late, and would cut short the transport's wait between
                // attempts.
                let up = Arc::new(AtomicBool::new(false));
                let (tx, rx) = mpsc::channel(cap);
                let (_, mut events) = mpsc::channel(1);
                std::mem::swap(&mut link.rx, &mut events);
                let up2 = up.clone();
                let task = tokio::spawn(async move {
                    while let Some(event) = events.recv().await {
                        match &event {
                            Incoming::Connected(_) | Incoming::Reconnected => {
                                up2.store(true, Ordering::Relaxed)
                            }
                            Incoming::Disconnected(_) => up2.store(false, Ordering::Relaxed),
                            Incoming::Datagram { .. } | Incoming::Bytes { .. } => {}
                        }
                        if tx.send(Input { source: 0, event }).await.is_err() {
                            return;
                        }
                    }
                });
                Ok(VehicleLink {
                    out: Out::Shared { link, up },
                    rx: Some(rx),
                    counters: Arc::default(),
                    tasks: vec![task],
                    local_addr,
                })
            }
        }
    }

    /// A TCP link whose connections `serve` runs.
    fn tcp<F: Future<Output = ()> + Send + 'static>(
        cap: usize,
        local_addr: Option<SocketAddr>,
        serve: impl FnOnce(Clients, mpsc::Sender<Input>) -> F,
    ) -> Self {
        let clients: Clients = Arc::default();
        let (tx, rx) = mpsc::channel(cap);
        let task = tokio::spawn(serve(clients.clone(), tx));
        VehicleLink {
            out: Out::Tcp { clients },
            rx: Some(rx),
            counters: Arc::default(),
            tasks: vec![task],
            local_addr,
        }
    }

    /// A UDP link sending to `peers`, learning up to `learn_peers` more from what it receives.
    fn udp(socket: UdpSocket, peers: Vec<SocketAddr>, learn_peers: usize, cap: usize) -> Self {
        let (tx, rx) = mpsc::channel(cap);
        let local_addr = socket.local_addr().ok();
        let socket = Arc::new(socket);
        let peers = Arc::new(Mutex::new(peers));
        let task = tokio::spawn(receive_datagrams(
            socket.clone(),
            peers.clone(),
            learn_peers,
            tx,
        ));
        VehicleLink {
            out: Out::Udp { socket, peers },
            rx: Some(rx),
            counters: Arc::default(),
            tasks: vec![task],
            local_addr,
        }
    }

    /// The bound address of a udpin, tcpin or udpbcast link (e.g. to learn what port 0 chose).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.local_addr
    }

    /// The events of the link, to be taken once (the sending half stays usable).
    pub fn take_events(&mut self) -> Option<mpsc::Receiver<Input>> {
        self.rx.take()
    }

    /// Sends one frame to every peer, never blocking.
    pub fn send(&self, frame: &[u8]) {
        let c = &self.counters;
        match &self.out {
            Out::Shared { link, up } => {
                if !up.load(Ordering::Relaxed) || link.tx.try_send(frame.to_vec()).is_err() {
                    c.dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
            Out::Udp { socket, peers } => {
                let peers = peers.lock().map(|p| p.clone()).unwrap_or_default();
                for p in peers {
                    let counter = match socket.try_send_to(frame, p) {
                        Ok(_) => &c.sent,
                        Err(_) => &c.dropped,
                    };
                    counter.fetch_add(1, Ordering::Relaxed);
                }
            }
            Out::Tcp { clients } => {
                let frame = Arc::new(frame.to_vec());
                if let Ok(mut clients) = clients.lock() {
                    clients.retain(|tx| !tx.is_closed());
                    for tx in clients.iter() {
                        let counter = match tx.try_send(frame.clone()) {
                            Ok(()) => &c.sent,
                            Err(_) => &c.dropped,
                        };
                        counter.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
        }
    }

    /// Frames sent and lost so far.
    pub fn counts(&self) -> SendCounts {
        let mut s = SendCounts {
            sent: self.counters.sent.load(Ordering::Relaxed),
            dropped: self.counters.dropped.load(Ordering::Relaxed),
        };
        if let Out::Shared { link, .. } = &self.out {
            s.sent += link.counters.frames_out.load(Ordering::Relaxed);
            s.dropped += link.counters.frames_dropped.load(Ordering::Relaxed);
        }
        s
    }

    /// How many peers the link currently sends to (a shared transport: 1 while connected).
    pub fn peer_count(&self) -> usize {
        match &self.out {
            Out::Shared { up, .. } => usize::from(up.load(Ordering::Relaxed)),
            Out::Udp { peers, .. } => peers.lock().map(|p| p.len()).unwrap_or(0),
            Out::Tcp { clients } => clients
                .lock()
                .map(|c| c.iter().filter(|t| !t.is_closed()).count())
                .unwrap_or(0),
        }
    }
}

async fn resolve(a: &str) -> Result<SocketAddr, LinkError> {
    let open = |source| LinkError::Open {
        what: format!("address {a}"),
        source,
    };
    tokio::net::lookup_host(a)
        .await
        .map_err(open)?
        .next()
        .ok_or_else(|| open(std::io::Error::other("no address found")))
}

async fn bind_udp(a: &str) -> Result<UdpSocket, LinkError> {
    let open = |source| LinkError::Open {
        what: format!("UDP socket on {a}"),
        source,
    };
    let socket = UdpSocket::bind(a).await.map_err(open)?;
    // Until the reactor has seen the new socket writable, `try_send_to` refuses at once
    // (WouldBlock): wait for that once, so that the first frames are not dropped.
    socket.writable().await.map_err(open)?;
    Ok(socket)
}

/// Receives datagrams; with `learn_peers` > 0 every new sender becomes a peer (the oldest is
/// forgotten beyond that many).
async fn receive_datagrams(
    socket: Arc<UdpSocket>,
    peers: Arc<Mutex<Vec<SocketAddr>>>,
    learn_peers: usize,
    tx: mpsc::Sender<Input>,
) {
    let mut buf = vec![0u8; 65_536];
    loop {
        match socket.recv_from(&mut buf).await {
            Ok((n, from)) => {
                let new_peer = learn_peers > 0
                    && peers.lock().is_ok_and(|mut p| {
                        if p.contains(&from) {
                            return false;
                        }
                        if p.len() >= learn_peers {
                            p.remove(0);
                        }
                        p.push(from);
                        true
                    });
                if new_peer {
                    let event = Incoming::Connected(from.to_string());
                    if tx.send(Input { source: 0, event }).await.is_err() {
                        return;
                    }
                }
                let event = Incoming::Datagram {
                    data: buf[..n].to_vec(),
                    recv_ns: now_ns(),
                };
                if tx.send(Input { source: 0, event }).await.is_err() {
                    return;
                }
            }
            Err(e) => {
                // ICMP port unreachable and the like: keep listening.
                tracing::debug!(error = %e, "UDP receive");
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
        }
    }
}

async fn accept_clients(
    listener: TcpListener,
    clients: Clients,
    queue: usize,
    tx: mpsc::Sender<Input>,
) {
    let mut next_id = 1u64;
    loop {
        match listener.accept().await {
            Ok((stream, from)) => {
                let id = next_id;
                next_id += 1;
                let Some(q) = register(&stream, from.to_string(), id, &clients, queue, &tx).await
                else {
                    return;
                };
                tokio::spawn(serve_client(stream, id, q, tx.clone()));
            }
            Err(e) => {
                tracing::warn!(error = %e, "TCP accept");
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        }
    }
}

/// Adds a new TCP connection, source `id`, to the clients and reports it; its queue, or `None`
/// when the link is closed.
async fn register(
    stream: &TcpStream,
    peer: String,
    id: u64,
    clients: &Clients,
    queue: usize,
    tx: &mpsc::Sender<Input>,
) -> Option<mpsc::Receiver<Arc<Vec<u8>>>> {
    let _ = stream.set_nodelay(true);
    let (qtx, qrx) = mpsc::channel(queue);
    if let Ok(mut c) = clients.lock() {
        c.push(qtx);
    }
    let event = Incoming::Connected(peer);
    tx.send(Input { source: id, event }).await.ok()?;
    Some(qrx)
}

/// tcpout: connects to `remote`, serves the connection until it drops, and tries again every
/// `retry`. Each connection is a source of its own (numbered from 1).
async fn connect_client(
    remote: String,
    retry: Duration,
    clients: Clients,
    queue: usize,
    tx: mpsc::Sender<Input>,
) {
    let mut id = 0u64;
    loop {
        match TcpStream::connect(&remote).await {
            Ok(stream) => {
                id += 1;
                if let Ok(mut c) = clients.lock() {
                    c.clear();
                }
                let Some(q) = register(&stream, remote.clone(), id, &clients, queue, &tx).await
                else {
                    return;
                };
                serve_client(stream, id, q, tx.clone()).await;
            }
            Err(e) => tracing::debug!(%remote, error = %e, "tcpout: connect failed, retrying"),
        }
        if tx.is_closed() {
            return;
        }
        tokio::time::sleep(retry).await;
    }
}

/// One TCP stream (a tcpin client, the tcpout connection): its queue is written by a task of its
/// own (a slow peer only fills its queue), its bytes are read until it closes.
async fn serve_client(
    stream: TcpStream,
    id: u64,
    mut queue: mpsc::Receiver<Arc<Vec<u8>>>,
    tx: mpsc::Sender<Input>,
) {
    let (mut rd, mut wr) = stream.into_split();
    let writer = tokio::spawn(async move {
        while let Some(frame) = queue.recv().await {
            if wr.write_all(&frame).await.is_err() {
                break;
            }
        }
    });
    let mut buf = vec![0u8; 4096];
    let reason = loop {
        match rd.read(&mut buf).await {
            Ok(0) => break "TCP connection closed by the peer".to_string(),
            Err(e) => break format!("TCP error: {e}"),
            Ok(n) => {
                let event = Incoming::Bytes {
                    data: buf[..n].to_vec(),
                    recv_ns: now_ns(),
                };
                if tx.send(Input { source: id, event }).await.is_err() {
                    break "link closed".to_string();
                }
            }
        }
    };
    writer.abort();
    let _ = tx
        .send(Input {
            source: id,
            event: Incoming::Disconnected(reason),
        })
        .await;
}

/// Counts of what came in, summed over the sources of a link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InboundCounts {
    /// Frames accepted (verified, and signed when signing is on).
    pub frames: u64,
    /// Bytes received.
    pub bytes: u64,
    /// Frames with a checksum mismatch.
    pub crc_errors: u64,
    /// Junk runs, truncated frames and impossible payload lengths.
    pub parse_errors: u64,
    /// Frames of message ids the dialect does not know (not answered).
    pub unknown_msgids: u64,
    /// Frames rejected by signing.
    pub signature_errors: u64,
}

impl InboundCounts {
    fn add(&mut self, s: &LinkSnapshot) {
        self.frames += s.frames_received;
        self.bytes += s.bytes_received;
        self.crc_errors += s.crc_errors;
        self.parse_errors += s.parse_errors;
        self.unknown_msgids += s.unknown_msgids;
        self.signature_errors += s.signature_errors;
    }
}

/// Signature rejections logged as warnings before they are only counted (and logged at debug).
const SIGNATURE_WARNINGS: u64 = 10;

/// Incoming bytes to accepted frames: a [`LinkProcessor`] per source (all datagrams share one,
/// each tcpin client has its own), with the vehicle's signing key when signing is on.
pub struct Inbound {
    url: String,
    key: Option<SigningKey>,
    sources: HashMap<u64, LinkProcessor>,
    closed: InboundCounts,
    events: Vec<LinkEvent>,
    outputs: Vec<morphwing_mavlink::convert::Output>,
    rejections: u64,
    last_peer: Option<String>,
}

impl Inbound {
    /// Frames of `url`; with `key`, unsigned and wrongly signed frames are rejected (counted).
    pub fn new(url: &str, key: Option<SigningKey>) -> Self {
        Inbound {
            url: url.to_string(),
            key,
            sources: HashMap::new(),
            closed: InboundCounts::default(),
            events: Vec::new(),
            outputs: Vec::new(),
            rejections: 0,
            last_peer: None,
        }
    }

    fn processor(&mut self, source: u64) -> &mut LinkProcessor {
        let (url, key) = (&self.url, &self.key);
        self.sources.entry(source).or_insert_with(|| {
            let name = if source == 0 {
                url.clone()
            } else {
                format!("{url} client {source}")
            };
            // No target: the vehicle's peers are ground stations of any system id.
            let stats = LinkStatsConfig {
                target_sysid: 0,
                ..LinkStatsConfig::default()
            };
            LinkProcessor::new(
                &name,
                stats,
                ConverterConfig::default(),
                key.clone().map(Verifier::new),
            )
        })
    }

    /// Handles one link event; the frames it completes that the vehicle should answer (verified
    /// frames of known message ids that passed signing) are appended to `accepted`, in order.
    pub fn on_input(&mut self, input: Input, accepted: &mut Vec<RawFrame>) {
        let mut events = std::mem::take(&mut self.events);
        let mut outputs = std::mem::take(&mut self.outputs);
        match input.event {
            Incoming::Datagram { data, recv_ns } => {
                self.processor(input.source)
                    .on_datagram(&data, recv_ns, &mut events, &mut outputs)
            }
            Incoming::Bytes { data, recv_ns } => {
                self.processor(input.source)
                    .on_bytes(&data, recv_ns, &mut events, &mut outputs)
            }
            Incoming::Connected(peer) => {
                // A new peer at info; the same one again (a reopened serial port, a reconnected
                // server, whose drop the transport has logged) at debug.
                if input.source != 0 || self.last_peer.as_ref() != Some(&peer) {
                    tracing::info!(%peer, source = input.source, "peer connected");
                } else {
                    tracing::debug!(%peer, "peer connected again");
                }
                if input.source == 0 {
                    self.last_peer = Some(peer);
                }
            }
            Incoming::Reconnected => self.processor(input.source).stats_mut().on_reconnect(),
            Incoming::Disconnected(reason) => {
                if input.source != 0 {
                    tracing::info!(%reason, client = input.source, "client gone");
                } else {
                    tracing::debug!(%reason, "link down");
                }
                if let Some(p) = self.sources.get_mut(&input.source) {
                    // What was buffered of the stream is decided now (a cut frame counts).
                    let now = now_ns();
                    p.finish(now, &mut events, &mut outputs);
                    if input.source != 0
                        && let Some(mut p) = self.sources.remove(&input.source)
                    {
                        self.closed.add(&p.stats_mut().snapshot(now));
                    }
                }
            }
        }
        outputs.clear();
        for ev in events.drain(..) {
            match ev {
                LinkEvent::Frame(f) if f.check() == FrameCheck::Verified => accepted.push(f),
                LinkEvent::Frame(f) => {
                    tracing::debug!(msgid = f.msgid(), "frame of an unknown message id ignored")
                }
                LinkEvent::ParseError(e) => tracing::debug!(error = %e, "not a frame"),
                LinkEvent::Rejected(f, e) => {
                    self.rejections += 1;
                    if self.rejections <= SIGNATURE_WARNINGS {
                        tracing::warn!(msgid = f.msgid(), error = %e, "frame rejected by signing");
                    } else {
                        tracing::debug!(msgid = f.msgid(), error = %e, "frame rejected by signing");
                    }
                }
                LinkEvent::Transition(_) => {}
            }
        }
        self.events = events;
        self.outputs = outputs;
    }

    /// What came in so far, over every source (closed ones included).
    pub fn counts(&mut self) -> InboundCounts {
        let now = now_ns();
        let mut c = self.closed;
        for p in self.sources.values_mut() {
            c.add(&p.stats_mut().snapshot(now));
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_rust_mavlink_spellings() {
        let mavlink = |s: &str| LinkAddress::Mavlink(s.parse().expect("valid"));
        assert_eq!(
            LinkAddress::parse("udpin:0.0.0.0:14550").ok(),
            Some(mavlink("udpin:0.0.0.0:14550"))
        );
        assert_eq!(
            LinkAddress::parse("tcpout:127.0.0.1:5760").ok(),
            Some(mavlink("tcpout:127.0.0.1:5760"))
        );
        assert_eq!(
            LinkAddress::parse("serial:/dev/ttyUSB0:57600").ok(),
            Some(LinkAddress::Mavlink(Address::Serial {
                port: "/dev/ttyUSB0".into(),
                baud: 57600
            }))
        );
        // The aliases uav-sim always accepted.
        assert_eq!(
            LinkAddress::parse("udp:10.0.0.2:14550").ok(),
            Some(mavlink("udpout:10.0.0.2:14550"))
        );
        assert_eq!(
            LinkAddress::parse("tcp:10.0.0.2:5760").ok(),
            Some(mavlink("tcpout:10.0.0.2:5760"))
        );
        assert_eq!(
            LinkAddress::parse("udpbcast:192.168.1.255:14550").ok(),
            Some(LinkAddress::UdpBcast("192.168.1.255:14550".into()))
        );
        for bad in [
            "udpin",
            "udpin:1.2.3.4",
            "udpin:host:notaport",
            "ftp:a:1",
            "serial:/dev/x:fast",
            "tcpin::5760",
            "udpbcast::14550",
        ] {
            let e = LinkAddress::parse(bad).expect_err(bad);
            assert!(e.to_string().contains(bad), "{e}");
            assert!(e.to_string().contains("udpbcast:HOST:PORT"), "{e}");
        }
    }
}
