//! Transports: UDP (server, client, broadcast), TCP (server with several clients, client with
//! reconnection) and serial ports, with rust-mavlink's address spellings.
//!
//! Every transport delivers checked frames to one channel and takes frames to send without
//! ever blocking the vehicle: a peer that cannot keep up loses frames (counted), it does not
//! slow the simulation down.

use crate::codec::{FrameParser, RawFrame};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::mpsc;

/// A link address (rust-mavlink spellings).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkAddress {
    /// `udpin:HOST:PORT`: listen; answer every peer that has sent something.
    UdpIn(String),
    /// `udpout:HOST:PORT`: send to HOST:PORT, receive its answers.
    UdpOut(String),
    /// `udpbcast:HOST:PORT`: send to a broadcast address.
    UdpBcast(String),
    /// `tcpin:HOST:PORT`: listen; serve every client that connects.
    TcpIn(String),
    /// `tcpout:HOST:PORT`: connect (and reconnect) to a server.
    TcpOut(String),
    /// `serial:PORT:BAUD`.
    Serial {
        /// Device path.
        port: String,
        /// Baud rate.
        baud: u32,
    },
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
}

impl LinkAddress {
    /// Parses a rust-mavlink style address.
    pub fn parse(url: &str) -> Result<Self, LinkError> {
        let bad = |reason: &str| LinkError::Address {
            url: url.to_string(),
            reason: reason.to_string(),
        };
        let (scheme, rest) = url
            .split_once(':')
            .ok_or_else(|| bad("no transport prefix"))?;
        let host_port = |rest: &str| -> Result<String, LinkError> {
            let (host, port) = rest.rsplit_once(':').ok_or_else(|| bad("missing :PORT"))?;
            if host.is_empty() {
                return Err(bad("missing host"));
            }
            port.parse::<u16>()
                .map_err(|_| bad(&format!("`{port}` is not a port number")))?;
            Ok(rest.to_string())
        };
        match scheme {
            "udpin" => Ok(Self::UdpIn(host_port(rest)?)),
            "udpout" | "udp" => Ok(Self::UdpOut(host_port(rest)?)),
            "udpbcast" => Ok(Self::UdpBcast(host_port(rest)?)),
            "tcpin" => Ok(Self::TcpIn(host_port(rest)?)),
            "tcpout" | "tcp" => Ok(Self::TcpOut(host_port(rest)?)),
            "serial" => {
                let (port, baud) = rest.rsplit_once(':').ok_or_else(|| bad("missing :BAUD"))?;
                let baud = baud
                    .parse::<u32>()
                    .map_err(|_| bad(&format!("`{baud}` is not a baud rate")))?;
                if port.is_empty() {
                    return Err(bad("missing serial port"));
                }
                Ok(Self::Serial {
                    port: port.to_string(),
                    baud,
                })
            }
            other => Err(bad(&format!("unknown transport `{other}`"))),
        }
    }
}

/// Counters of a link.
#[derive(Debug, Default)]
pub struct LinkStats {
    /// Frames sent (per peer).
    pub sent: AtomicU64,
    /// Frames dropped because a peer's queue or socket buffer was full.
    pub dropped: AtomicU64,
    /// Checked frames received.
    pub received: AtomicU64,
    /// Frames with a bad checksum.
    pub crc_errors: AtomicU64,
}

/// The outgoing queues of the connected stream clients.
type Clients = Arc<Mutex<Vec<mpsc::Sender<Arc<Vec<u8>>>>>>;

enum Tx {
    Udp {
        socket: Arc<UdpSocket>,
        peers: Arc<Mutex<Vec<SocketAddr>>>,
    },
    Streams {
        clients: Clients,
    },
    Serial {
        tx: std::sync::mpsc::SyncSender<Vec<u8>>,
    },
}

/// An open link: send frames to every peer, receive frames from any.
pub struct Link {
    tx: Tx,
    /// Counters.
    pub stats: Arc<LinkStats>,
    /// Where the link listens or sends, for logs.
    pub description: String,
}

/// Depth of each stream client's queue of outgoing frames (about 1.5 s of default telemetry).
const CLIENT_QUEUE: usize = 256;

fn feed(
    parser: &mut FrameParser,
    bytes: &[u8],
    stats: &LinkStats,
    incoming: &mpsc::Sender<RawFrame>,
) -> bool {
    parser.push(bytes);
    let before = parser.stats.crc_errors;
    while let Some(f) = parser.next_frame() {
        stats.received.fetch_add(1, Ordering::Relaxed);
        if incoming.try_send(f).is_err() && incoming.is_closed() {
            return false;
        }
    }
    stats
        .crc_errors
        .fetch_add(parser.stats.crc_errors - before, Ordering::Relaxed);
    true
}

impl Link {
    /// Opens `addr`; received frames go to `incoming`.
    pub async fn open(
        addr: &LinkAddress,
        incoming: mpsc::Sender<RawFrame>,
    ) -> Result<Link, LinkError> {
        let stats = Arc::new(LinkStats::default());
        match addr {
            LinkAddress::UdpIn(a) | LinkAddress::UdpOut(a) | LinkAddress::UdpBcast(a) => {
                let listen = matches!(addr, LinkAddress::UdpIn(_));
                let bind = if listen {
                    a.clone()
                } else {
                    "0.0.0.0:0".to_string()
                };
                let socket = UdpSocket::bind(&bind)
                    .await
                    .map_err(|source| LinkError::Open {
                        what: format!("UDP socket on {bind}"),
                        source,
                    })?;
                let mut peers = Vec::new();
                if !listen {
                    let dest = tokio::net::lookup_host(a)
                        .await
                        .map_err(|source| LinkError::Open {
                            what: format!("address {a}"),
                            source,
                        })?
                        .next()
                        .ok_or_else(|| LinkError::Open {
                            what: format!("address {a}"),
                            source: std::io::Error::other("no address found"),
                        })?;
                    if matches!(addr, LinkAddress::UdpBcast(_)) {
                        socket
                            .set_broadcast(true)
                            .map_err(|source| LinkError::Open {
                                what: "SO_BROADCAST".into(),
                                source,
                            })?;
                    }
                    peers.push(dest);
                }
                let socket = Arc::new(socket);
                let peers = Arc::new(Mutex::new(peers));
                let (s2, p2, st2) = (socket.clone(), peers.clone(), stats.clone());
                tokio::spawn(async move {
                    let mut buf = vec![0u8; 65_536];
                    loop {
                        match s2.recv_from(&mut buf).await {
                            Ok((n, from)) => {
                                if listen
                                    && let Ok(mut p) = p2.lock()
                                    && !p.contains(&from)
                                {
                                    if p.len() >= 16 {
                                        p.remove(0);
                                    }
                                    tracing::info!(%from, "UDP peer");
                                    p.push(from);
                                }
                                // Frames never span datagrams: a parser per datagram.
                                let mut parser = FrameParser::new();
                                if !feed(&mut parser, &buf[..n], &st2, &incoming) {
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
                });
                Ok(Link {
                    tx: Tx::Udp { socket, peers },
                    stats,
                    description: format!("{addr:?}"),
                })
            }
            LinkAddress::TcpIn(a) => {
                let listener = TcpListener::bind(a)
                    .await
                    .map_err(|source| LinkError::Open {
                        what: format!("TCP listener on {a}"),
                        source,
                    })?;
                let clients: Clients = Arc::new(Mutex::new(Vec::new()));
                let (c2, st2) = (clients.clone(), stats.clone());
                tokio::spawn(async move {
                    loop {
                        match listener.accept().await {
                            Ok((stream, from)) => {
                                tracing::info!(%from, "TCP client connected");
                                let _ = stream.set_nodelay(true);
                                let (tx, rx) = mpsc::channel(CLIENT_QUEUE);
                                if let Ok(mut c) = c2.lock() {
                                    c.push(tx);
                                }
                                tokio::spawn(serve_stream(
                                    stream,
                                    rx,
                                    st2.clone(),
                                    incoming.clone(),
                                ));
                            }
                            Err(e) => {
                                tracing::warn!(error = %e, "TCP accept");
                                tokio::time::sleep(Duration::from_millis(100)).await;
                            }
                        }
                    }
                });
                Ok(Link {
                    tx: Tx::Streams { clients },
                    stats,
                    description: format!("{addr:?}"),
                })
            }
            LinkAddress::TcpOut(a) => {
                let clients: Clients = Arc::new(Mutex::new(Vec::new()));
                let (c2, st2, a2) = (clients.clone(), stats.clone(), a.clone());
                tokio::spawn(async move {
                    loop {
                        match TcpStream::connect(&a2).await {
                            Ok(stream) => {
                                tracing::info!(server = %a2, "TCP connected");
                                let _ = stream.set_nodelay(true);
                                let (tx, rx) = mpsc::channel(CLIENT_QUEUE);
                                if let Ok(mut c) = c2.lock() {
                                    c.clear();
                                    c.push(tx);
                                }
                                serve_stream(stream, rx, st2.clone(), incoming.clone()).await;
                                tracing::warn!(server = %a2, "TCP connection lost; reconnecting");
                            }
                            Err(e) => tracing::debug!(server = %a2, error = %e, "TCP connect"),
                        }
                        if incoming.is_closed() {
                            return;
                        }
                        tokio::time::sleep(Duration::from_secs(1)).await;
                    }
                });
                Ok(Link {
                    tx: Tx::Streams { clients },
                    stats,
                    description: format!("{addr:?}"),
                })
            }
            LinkAddress::Serial { port, baud } => {
                let dev = serialport::new(port, *baud)
                    .timeout(Duration::from_millis(100))
                    .open()
                    .map_err(|e| LinkError::Open {
                        what: format!("serial port {port} at {baud} baud"),
                        source: std::io::Error::other(e.to_string()),
                    })?;
                let mut reader = dev.try_clone().map_err(|e| LinkError::Open {
                    what: format!("serial port {port}"),
                    source: std::io::Error::other(e.to_string()),
                })?;
                let mut writer = dev;
                let (tx, rx) = std::sync::mpsc::sync_channel::<Vec<u8>>(CLIENT_QUEUE);
                std::thread::spawn(move || {
                    while let Ok(frame) = rx.recv() {
                        if let Err(e) = std::io::Write::write_all(&mut writer, &frame) {
                            tracing::warn!(error = %e, "serial write");
                        }
                    }
                });
                let st2 = stats.clone();
                std::thread::spawn(move || {
                    let mut parser = FrameParser::new();
                    let mut buf = [0u8; 1024];
                    loop {
                        match std::io::Read::read(&mut reader, &mut buf) {
                            Ok(0) => std::thread::sleep(Duration::from_millis(5)),
                            Ok(n) => {
                                if !feed(&mut parser, &buf[..n], &st2, &incoming) {
                                    return;
                                }
                            }
                            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                            Err(e) => {
                                tracing::warn!(error = %e, "serial read");
                                std::thread::sleep(Duration::from_millis(200));
                            }
                        }
                    }
                });
                Ok(Link {
                    tx: Tx::Serial { tx },
                    stats,
                    description: format!("{addr:?}"),
                })
            }
        }
    }

    /// Sends one frame to every peer, never blocking.
    pub fn send(&self, frame: Vec<u8>) {
        match &self.tx {
            Tx::Udp { socket, peers } => {
                let peers = peers.lock().map(|p| p.clone()).unwrap_or_default();
                for p in peers {
                    match socket.try_send_to(&frame, p) {
                        Ok(_) => {
                            self.stats.sent.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(_) => {
                            self.stats.dropped.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                }
            }
            Tx::Streams { clients } => {
                let frame = Arc::new(frame);
                if let Ok(mut c) = clients.lock() {
                    c.retain(|tx| !tx.is_closed());
                    for tx in c.iter() {
                        match tx.try_send(frame.clone()) {
                            Ok(()) => {
                                self.stats.sent.fetch_add(1, Ordering::Relaxed);
                            }
                            Err(_) => {
                                self.stats.dropped.fetch_add(1, Ordering::Relaxed);
                            }
                        }
                    }
                }
            }
            Tx::Serial { tx } => match tx.try_send(frame) {
                Ok(()) => {
                    self.stats.sent.fetch_add(1, Ordering::Relaxed);
                }
                Err(_) => {
                    self.stats.dropped.fetch_add(1, Ordering::Relaxed);
                }
            },
        }
    }

    /// How many peers the link currently sends to.
    pub fn peer_count(&self) -> usize {
        match &self.tx {
            Tx::Udp { peers, .. } => peers.lock().map(|p| p.len()).unwrap_or(0),
            Tx::Streams { clients } => clients
                .lock()
                .map(|c| c.iter().filter(|t| !t.is_closed()).count())
                .unwrap_or(0),
            Tx::Serial { .. } => 1,
        }
    }
}

/// Serves one TCP stream: writes queued frames, reads and parses incoming bytes, until either
/// side closes.
async fn serve_stream(
    stream: TcpStream,
    mut rx: mpsc::Receiver<Arc<Vec<u8>>>,
    stats: Arc<LinkStats>,
    incoming: mpsc::Sender<RawFrame>,
) {
    let (mut rd, mut wr) = stream.into_split();
    let writer = tokio::spawn(async move {
        while let Some(frame) = rx.recv().await {
            if wr.write_all(&frame).await.is_err() {
                break;
            }
        }
    });
    let mut parser = FrameParser::new();
    let mut buf = vec![0u8; 4096];
    loop {
        match rd.read(&mut buf).await {
            Ok(0) | Err(_) => break,
            Ok(n) => {
                if !feed(&mut parser, &buf[..n], &stats, &incoming) {
                    break;
                }
            }
        }
    }
    writer.abort();
    tracing::info!("TCP peer closed");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_rust_mavlink_spellings() {
        assert_eq!(
            LinkAddress::parse("udpin:0.0.0.0:14550").ok(),
            Some(LinkAddress::UdpIn("0.0.0.0:14550".into()))
        );
        assert_eq!(
            LinkAddress::parse("tcpout:127.0.0.1:5760").ok(),
            Some(LinkAddress::TcpOut("127.0.0.1:5760".into()))
        );
        assert_eq!(
            LinkAddress::parse("serial:/dev/ttyUSB0:57600").ok(),
            Some(LinkAddress::Serial {
                port: "/dev/ttyUSB0".into(),
                baud: 57600
            })
        );
        for bad in [
            "udpin",
            "udpin:1.2.3.4",
            "udpin:host:notaport",
            "ftp:a:1",
            "serial:/dev/x:fast",
            "tcpin::5760",
        ] {
            let e = LinkAddress::parse(bad).expect_err(bad);
            assert!(e.to_string().contains(bad), "{e}");
        }
    }
}
