//! Transports on tokio, addressed as rust-mavlink spells them: `udpin:HOST:PORT` (bind; replies
//! go to the last peer that sent), `udpout:HOST:PORT`, `tcpin:HOST:PORT` (server, one client at a
//! time: the newest connection replaces the current one, so a GCS that reconnects is served at
//! once), `tcpout:HOST:PORT` (client; reconnects with backoff) and
//! `serial:PORT:BAUD` (reopened after an unplug).
//!
//! [`Link::open`] starts a task that owns the connection and keeps it up; the caller gets byte
//! chunks ([`Incoming`]) and sends whole frames. UDP keeps datagram boundaries
//! ([`Incoming::Datagram`]), stream transports give [`Incoming::Bytes`]. Every re-open after a
//! drop (TCP closed, serial unplugged, UDP silent for the silence timeout) is reported as
//! [`Incoming::Reconnected`] and counted.

use std::fmt;
use std::net::SocketAddr;
use std::str::FromStr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::mpsc;

/// A link address.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Address {
    /// Bind and listen; replies go to the last sender.
    UdpIn(String),
    /// Send to a remote address (and receive its answers).
    UdpOut(String),
    /// TCP server.
    TcpIn(String),
    /// TCP client.
    TcpOut(String),
    /// Serial port and baud rate [bit/s].
    Serial {
        /// Device path, e.g. /dev/ttyUSB0.
        port: String,
        /// Baud rate [bit/s].
        baud: u32,
    },
}

/// An address that could not be parsed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "link address {address:?}: {reason} (expected udpin:HOST:PORT, udpout:HOST:PORT, tcpin:HOST:PORT, tcpout:HOST:PORT or serial:PORT:BAUD)"
)]
pub struct AddressError {
    /// The address as given.
    pub address: String,
    /// What was wrong.
    pub reason: String,
}

impl FromStr for Address {
    type Err = AddressError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |reason: &str| AddressError {
            address: s.to_string(),
            reason: reason.to_string(),
        };
        let (scheme, rest) = s.split_once(':').ok_or_else(|| err("no scheme"))?;
        let host_port = |rest: &str| -> Result<String, AddressError> {
            let (host, port) = rest.rsplit_once(':').ok_or_else(|| err("no :PORT"))?;
            if host.is_empty() {
                return Err(err("empty host"));
            }
            port.parse::<u16>()
                .map_err(|_| err(&format!("port {port:?} is not a number 0..65535")))?;
            Ok(rest.to_string())
        };
        match scheme {
            "udpin" => Ok(Address::UdpIn(host_port(rest)?)),
            "udpout" => Ok(Address::UdpOut(host_port(rest)?)),
            "tcpin" => Ok(Address::TcpIn(host_port(rest)?)),
            "tcpout" => Ok(Address::TcpOut(host_port(rest)?)),
            "serial" => {
                let (port, baud) = rest.rsplit_once(':').ok_or_else(|| err("no :BAUD"))?;
                if port.is_empty() {
                    return Err(err("empty serial port"));
                }
                let baud =
                    baud.parse::<u32>().ok().filter(|&b| b > 0).ok_or_else(|| {
                        err(&format!("baud rate {baud:?} is not a positive number"))
                    })?;
                Ok(Address::Serial {
                    port: port.to_string(),
                    baud,
                })
            }
            other => Err(err(&format!("unknown scheme {other:?}"))),
        }
    }
}

impl fmt::Display for Address {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Address::UdpIn(a) => write!(f, "udpin:{a}"),
            Address::UdpOut(a) => write!(f, "udpout:{a}"),
            Address::TcpIn(a) => write!(f, "tcpin:{a}"),
            Address::TcpOut(a) => write!(f, "tcpout:{a}"),
            Address::Serial { port, baud } => write!(f, "serial:{port}:{baud}"),
        }
    }
}

/// Reconnection behaviour.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct TransportConfig {
    /// A UDP link with no datagram for this long counts as dropped [s]; the next datagram is a
    /// reconnection (udpout also re-creates its socket). Default 5 s: five missed 1 Hz
    /// HEARTBEATs, half the MAVROS heartbeat timeout, so the link is re-established before the
    /// connection is declared lost.
    pub udp_silence_timeout: f64,
    /// First delay before re-opening a TCP client or serial port [s]. Default 0.5 s.
    pub reconnect_min: f64,
    /// Largest delay between attempts (doubling from `reconnect_min`) [s]. Default 5 s.
    pub reconnect_max: f64,
    /// Capacity of the channels to and from the link task [items]. Default 1024: 1 s of a fast
    /// telemetry stream.
    pub channel_capacity: usize,
}

impl Default for TransportConfig {
    fn default() -> Self {
        TransportConfig {
            udp_silence_timeout: 5.0,
            reconnect_min: 0.5,
            reconnect_max: 5.0,
            channel_capacity: 1024,
        }
    }
}

/// What the link task reports.
#[derive(Debug, Clone, PartialEq)]
pub enum Incoming {
    /// One UDP datagram, received at `recv_ns` [ns since the Unix epoch].
    Datagram {
        /// The datagram.
        data: Vec<u8>,
        /// Receive time.
        recv_ns: i64,
    },
    /// Bytes from a stream transport.
    Bytes {
        /// The bytes.
        data: Vec<u8>,
        /// Receive time.
        recv_ns: i64,
    },
    /// The connection is (again) up.
    Connected(String),
    /// The connection dropped (reason); the task keeps trying.
    Disconnected(String),
    /// Re-opened after a drop.
    Reconnected,
}

/// Counters of a link task.
#[derive(Debug, Default)]
pub struct TransportCounters {
    /// Bytes received.
    pub bytes_in: AtomicU64,
    /// Bytes sent.
    pub bytes_out: AtomicU64,
    /// Frames sent.
    pub frames_out: AtomicU64,
    /// Frames that could not be sent (no peer yet, or the connection was down).
    pub frames_dropped: AtomicU64,
    /// Re-opens after a drop.
    pub reconnects: AtomicU64,
}

/// A running link.
pub struct Link {
    /// The address.
    pub address: Address,
    /// Data and connection events.
    pub rx: mpsc::Receiver<Incoming>,
    /// Frames to send.
    pub tx: mpsc::Sender<Vec<u8>>,
    /// Counters.
    pub counters: Arc<TransportCounters>,
    /// The bound address of a server link (udpin, tcpin), e.g. to learn port 0's choice.
    pub local_addr: Option<SocketAddr>,
    task: tokio::task::JoinHandle<()>,
}

impl Drop for Link {
    fn drop(&mut self) {
        self.task.abort();
    }
}

/// A link that could not be opened at all (binding a UDP or TCP server address).
#[derive(Debug, thiserror::Error)]
#[error("cannot open {address}: {source}")]
pub struct TransportError {
    /// The address.
    pub address: String,
    /// Why.
    #[source]
    pub source: std::io::Error,
}

pub(crate) fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

impl Link {
    /// Opens `address` and starts its task. Servers (udpin, tcpin) bind now, so a bad address
    /// fails here; clients (udpout, tcpout, serial) keep retrying in the background.
    pub async fn open(address: Address, cfg: TransportConfig) -> Result<Link, TransportError> {
        let (in_tx, rx) = mpsc::channel(cfg.channel_capacity.max(1));
        let (tx, out_rx) = mpsc::channel::<Vec<u8>>(cfg.channel_capacity.max(1));
        let counters = Arc::new(TransportCounters::default());
        let terr = |source| TransportError {
            address: address.to_string(),
            source,
        };
        let c = counters.clone();
        let mut local_addr = None;
        let task = match &address {
            Address::UdpIn(a) => {
                let sock = UdpSocket::bind(a).await.map_err(terr)?;
                local_addr = sock.local_addr().ok();
                tokio::spawn(udp_in(sock, cfg, in_tx, out_rx, c))
            }
            Address::UdpOut(a) => tokio::spawn(udp_out(a.clone(), cfg, in_tx, out_rx, c)),
            Address::TcpIn(a) => {
                let l = TcpListener::bind(a).await.map_err(terr)?;
                local_addr = l.local_addr().ok();
                tokio::spawn(tcp_in(l, in_tx, out_rx, c))
            }
            Address::TcpOut(a) => tokio::spawn(tcp_out(a.clone(), cfg, in_tx, out_rx, c)),
            Address::Serial { port, baud } => {
                tokio::spawn(serial(port.clone(), *baud, cfg, in_tx, out_rx, c))
            }
        };
        Ok(Link {
            address,
            rx,
            tx,
            counters,
            local_addr,
            task,
        })
    }

    /// Times the connection was re-opened after a drop.
    pub fn reconnects(&self) -> u64 {
        self.counters.reconnects.load(Ordering::Relaxed)
    }
}

fn backoff(cfg: &TransportConfig, attempt: u32) -> Duration {
    let d = cfg.reconnect_min.max(0.01) * 2f64.powi(attempt.min(16) as i32);
    Duration::from_secs_f64(d.min(cfg.reconnect_max.max(cfg.reconnect_min)))
}

async fn udp_in(
    sock: UdpSocket,
    cfg: TransportConfig,
    tx: mpsc::Sender<Incoming>,
    mut out: mpsc::Receiver<Vec<u8>>,
    c: Arc<TransportCounters>,
) {
    let mut peer: Option<SocketAddr> = None;
    let mut silent = false;
    let mut ever = false;
    let silence = Duration::from_secs_f64(cfg.udp_silence_timeout.max(0.01));
    let mut buf = vec![0u8; 65536];
    loop {
        tokio::select! {
            r = tokio::time::timeout(silence, sock.recv_from(&mut buf)) => match r {
                Err(_) => {
                    if ever && !silent {
                        silent = true;
                        tracing::warn!(?peer, "UDP link silent");
                        if tx.send(Incoming::Disconnected("UDP silence".into())).await.is_err() { return; }
                    }
                }
                Ok(Err(e)) => {
                    // ICMP errors surface here on some systems; keep listening.
                    tracing::debug!(error = %e, "udpin receive error");
                }
                Ok(Ok((n, from))) => {
                    if silent {
                        silent = false;
                        c.reconnects.fetch_add(1, Ordering::Relaxed);
                        if tx.send(Incoming::Reconnected).await.is_err() { return; }
                    }
                    if peer != Some(from) {
                        tracing::info!(%from, "udpin: replies now go to this peer");
                        if tx.send(Incoming::Connected(from.to_string())).await.is_err() { return; }
                        peer = Some(from);
                    }
                    ever = true;
                    c.bytes_in.fetch_add(n as u64, Ordering::Relaxed);
                    if tx.send(Incoming::Datagram { data: buf[..n].to_vec(), recv_ns: now_ns() }).await.is_err() { return; }
                }
            },
            f = out.recv() => match f {
                None => return,
                Some(frame) => match peer {
                    Some(p) => match sock.send_to(&frame, p).await {
                        Ok(n) => {
                            c.bytes_out.fetch_add(n as u64, Ordering::Relaxed);
                            c.frames_out.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(_) => { c.frames_dropped.fetch_add(1, Ordering::Relaxed); }
                    },
                    None => { c.frames_dropped.fetch_add(1, Ordering::Relaxed); }
                },
            },
        }
    }
}

async fn udp_out(
    remote: String,
    cfg: TransportConfig,
    tx: mpsc::Sender<Incoming>,
    mut out: mpsc::Receiver<Vec<u8>>,
    c: Arc<TransportCounters>,
) {
    let silence = Duration::from_secs_f64(cfg.udp_silence_timeout.max(0.01));
    let mut attempt = 0u32;
    let mut first = true;
    loop {
        let bind = if remote.starts_with('[') {
            "[::]:0"
        } else {
            "0.0.0.0:0"
        };
        let sock = match UdpSocket::bind(bind).await {
            Ok(s) => s,
            Err(e) => {
                tracing::warn!(error = %e, "udpout: cannot bind");
                tokio::time::sleep(backoff(&cfg, attempt)).await;
                attempt += 1;
                continue;
            }
        };
        if let Err(e) = sock.connect(&remote).await {
            tracing::warn!(%remote, error = %e, "udpout: cannot resolve/connect");
            tokio::time::sleep(backoff(&cfg, attempt)).await;
            attempt += 1;
            continue;
        }
        attempt = 0;
        if !first {
            c.reconnects.fetch_add(1, Ordering::Relaxed);
            if tx.send(Incoming::Reconnected).await.is_err() {
                return;
            }
        }
        first = false;
        if tx.send(Incoming::Connected(remote.clone())).await.is_err() {
            return;
        }
        let mut heard = false;
        let mut buf = vec![0u8; 65536];
        loop {
            tokio::select! {
                r = tokio::time::timeout(silence, sock.recv(&mut buf)) => match r {
                    Err(_) => {
                        if heard {
                            tracing::warn!(%remote, "udpout: remote silent, re-creating the socket");
                            if tx.send(Incoming::Disconnected("UDP silence".into())).await.is_err() { return; }
                            break;
                        }
                    }
                    Ok(Err(e)) => tracing::debug!(error = %e, "udpout receive error (remote not listening?)"),
                    Ok(Ok(n)) => {
                        heard = true;
                        c.bytes_in.fetch_add(n as u64, Ordering::Relaxed);
                        if tx.send(Incoming::Datagram { data: buf[..n].to_vec(), recv_ns: now_ns() }).await.is_err() { return; }
                    }
                },
                f = out.recv() => match f {
                    None => return,
                    Some(frame) => match sock.send(&frame).await {
                        Ok(n) => {
                            c.bytes_out.fetch_add(n as u64, Ordering::Relaxed);
                            c.frames_out.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(_) => { c.frames_dropped.fetch_add(1, Ordering::Relaxed); }
                    },
                },
            }
        }
    }
}

/// Runs one TCP connection until it drops; returns false when the link is closed by the user.
async fn tcp_session(
    mut stream: TcpStream,
    tx: &mpsc::Sender<Incoming>,
    out: &mut mpsc::Receiver<Vec<u8>>,
    c: &TransportCounters,
    listener: Option<&TcpListener>,
) -> Result<Option<TcpStream>, ()> {
    let _ = stream.set_nodelay(true);
    let mut buf = vec![0u8; 16384];
    loop {
        tokio::select! {
            r = stream.read(&mut buf) => match r {
                Ok(0) => {
                    let _ = tx.send(Incoming::Disconnected("TCP connection closed by the peer".into())).await;
                    return Ok(None);
                }
                Err(e) => {
                    let _ = tx.send(Incoming::Disconnected(format!("TCP error: {e}"))).await;
                    return Ok(None);
                }
                Ok(n) => {
                    c.bytes_in.fetch_add(n as u64, Ordering::Relaxed);
                    if tx.send(Incoming::Bytes { data: buf[..n].to_vec(), recv_ns: now_ns() }).await.is_err() { return Err(()); }
                }
            },
            f = out.recv() => match f {
                None => return Err(()),
                Some(frame) => match stream.write_all(&frame).await {
                    Ok(()) => {
                        c.bytes_out.fetch_add(frame.len() as u64, Ordering::Relaxed);
                        c.frames_out.fetch_add(1, Ordering::Relaxed);
                    }
                    Err(e) => {
                        c.frames_dropped.fetch_add(1, Ordering::Relaxed);
                        let _ = tx.send(Incoming::Disconnected(format!("TCP write error: {e}"))).await;
                        return Ok(None);
                    }
                },
            },
            a = async { match listener { Some(l) => l.accept().await, None => std::future::pending().await } } => {
                if let Ok((s, from)) = a {
                    tracing::info!(%from, "tcpin: a new client replaces the current one");
                    let _ = tx.send(Incoming::Disconnected("replaced by a new TCP client".into())).await;
                    return Ok(Some(s));
                }
            }
        }
    }
}

async fn tcp_in(
    l: TcpListener,
    tx: mpsc::Sender<Incoming>,
    mut out: mpsc::Receiver<Vec<u8>>,
    c: Arc<TransportCounters>,
) {
    let mut first = true;
    let mut next: Option<TcpStream> = None;
    loop {
        let stream = match next.take() {
            Some(s) => s,
            None => loop {
                tokio::select! {
                    a = l.accept() => match a {
                        Ok((s, _)) => break s,
                        Err(e) => { tracing::warn!(error = %e, "tcpin accept"); tokio::time::sleep(Duration::from_millis(100)).await; }
                    },
                    f = out.recv() => match f {
                        None => return,
                        Some(_) => { c.frames_dropped.fetch_add(1, Ordering::Relaxed); }
                    },
                }
            },
        };
        let from = stream
            .peer_addr()
            .map(|a| a.to_string())
            .unwrap_or_default();
        if !first {
            c.reconnects.fetch_add(1, Ordering::Relaxed);
            if tx.send(Incoming::Reconnected).await.is_err() {
                return;
            }
        }
        first = false;
        if tx.send(Incoming::Connected(from)).await.is_err() {
            return;
        }
        match tcp_session(stream, &tx, &mut out, &c, Some(&l)).await {
            Err(()) => return,
            Ok(replacement) => next = replacement,
        }
    }
}

async fn tcp_out(
    remote: String,
    cfg: TransportConfig,
    tx: mpsc::Sender<Incoming>,
    mut out: mpsc::Receiver<Vec<u8>>,
    c: Arc<TransportCounters>,
) {
    let mut attempt = 0u32;
    let mut first = true;
    loop {
        // Keep the connect going while frames queued meanwhile are dropped (and counted): a
        // streaming sender always has one waiting, and abandoning the connect for it would never
        // let the connection complete.
        let connect = TcpStream::connect(&remote);
        tokio::pin!(connect);
        let stream = loop {
            tokio::select! {
                r = &mut connect => break r,
                f = out.recv() => match f {
                    None => return,
                    Some(_) => { c.frames_dropped.fetch_add(1, Ordering::Relaxed); }
                },
            }
        };
        let stream = match stream {
            Ok(s) => s,
            Err(e) => {
                tracing::debug!(%remote, error = %e, "tcpout: connect failed, retrying");
                let wait = tokio::time::sleep(backoff(&cfg, attempt));
                tokio::pin!(wait);
                loop {
                    tokio::select! {
                        _ = &mut wait => break,
                        f = out.recv() => match f { None => return, Some(_) => { c.frames_dropped.fetch_add(1, Ordering::Relaxed); } },
                    }
                }
                attempt += 1;
                continue;
            }
        };
        attempt = 0;
        if !first {
            c.reconnects.fetch_add(1, Ordering::Relaxed);
            if tx.send(Incoming::Reconnected).await.is_err() {
                return;
            }
        }
        first = false;
        if tx.send(Incoming::Connected(remote.clone())).await.is_err() {
            return;
        }
        if tcp_session(stream, &tx, &mut out, &c, None).await.is_err() {
            return;
        }
    }
}

async fn serial(
    port: String,
    baud: u32,
    cfg: TransportConfig,
    tx: mpsc::Sender<Incoming>,
    mut out: mpsc::Receiver<Vec<u8>>,
    c: Arc<TransportCounters>,
) {
    let mut attempt = 0u32;
    let mut first = true;
    loop {
        let opened = serialport::new(&port, baud)
            .timeout(Duration::from_millis(50))
            .open();
        let p = match opened {
            Ok(p) => p,
            Err(e) => {
                if attempt == 0 {
                    tracing::warn!(%port, error = %e, "serial port not available, retrying");
                }
                let wait = tokio::time::sleep(backoff(&cfg, attempt));
                tokio::pin!(wait);
                loop {
                    tokio::select! {
                        _ = &mut wait => break,
                        f = out.recv() => match f { None => return, Some(_) => { c.frames_dropped.fetch_add(1, Ordering::Relaxed); } },
                    }
                }
                attempt += 1;
                continue;
            }
        };
        attempt = 0;
        if !first {
            c.reconnects.fetch_add(1, Ordering::Relaxed);
            if tx.send(Incoming::Reconnected).await.is_err() {
                return;
            }
        }
        first = false;
        if tx.send(Incoming::Connected(port.clone())).await.is_err() {
            return;
        }
        let mut writer = match p.try_clone() {
            Ok(w) => w,
            Err(e) => {
                tracing::warn!(error = %e, "serial: cannot clone the port handle");
                continue;
            }
        };
        // Blocking reader thread: reads until an error (unplug) or until the link is closed.
        let (rtx, mut rrx) = mpsc::channel::<Result<Vec<u8>, String>>(256);
        let mut reader = p;
        let reader_task = tokio::task::spawn_blocking(move || {
            let mut buf = vec![0u8; 4096];
            loop {
                match reader.read(&mut buf) {
                    Ok(0) => {}
                    Ok(n) => {
                        if rtx.blocking_send(Ok(buf[..n].to_vec())).is_err() {
                            return;
                        }
                    }
                    Err(e)
                        if e.kind() == std::io::ErrorKind::TimedOut
                            || e.kind() == std::io::ErrorKind::Interrupted =>
                    {
                        if rtx.is_closed() {
                            return;
                        }
                    }
                    Err(e) => {
                        let _ = rtx.blocking_send(Err(e.to_string()));
                        return;
                    }
                }
            }
        });
        let reason = loop {
            tokio::select! {
                r = rrx.recv() => match r {
                    Some(Ok(data)) => {
                        c.bytes_in.fetch_add(data.len() as u64, Ordering::Relaxed);
                        if tx.send(Incoming::Bytes { data, recv_ns: now_ns() }).await.is_err() { return; }
                    }
                    Some(Err(e)) => break format!("serial read error: {e}"),
                    None => break "serial reader stopped".to_string(),
                },
                f = out.recv() => match f {
                    None => { drop(rrx); let _ = reader_task.await; return; }
                    Some(frame) => {
                        // Serial writes are short (one frame); do them inline.
                        match std::io::Write::write_all(&mut writer, &frame) {
                            Ok(()) => {
                                c.bytes_out.fetch_add(frame.len() as u64, Ordering::Relaxed);
                                c.frames_out.fetch_add(1, Ordering::Relaxed);
                            }
                            // The peer is not reading (write timeout): drop and count the
                            // frame; only a real error (unplug) reopens the port.
                            Err(e) if e.kind() == std::io::ErrorKind::TimedOut
                                || e.kind() == std::io::ErrorKind::WouldBlock => {
                                c.frames_dropped.fetch_add(1, Ordering::Relaxed);
                            }
                            Err(e) => { c.frames_dropped.fetch_add(1, Ordering::Relaxed); break format!("serial write error: {e}"); }
                        }
                    }
                },
            }
        };
        drop(rrx);
        let _ = reader_task.await;
        tracing::warn!(%port, %reason, "serial link dropped, reopening");
        if tx.send(Incoming::Disconnected(reason)).await.is_err() {
            return;
        }
    }
}

use std::io::Read as _;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses() {
        assert_eq!(
            "udpin:0.0.0.0:14550".parse(),
            Ok(Address::UdpIn("0.0.0.0:14550".into()))
        );
        assert_eq!(
            "tcpout:localhost:5760".parse(),
            Ok(Address::TcpOut("localhost:5760".into()))
        );
        assert_eq!(
            "serial:/dev/ttyUSB0:57600".parse(),
            Ok(Address::Serial {
                port: "/dev/ttyUSB0".into(),
                baud: 57600
            })
        );
        assert_eq!(
            "udpout:[::1]:14550"
                .parse::<Address>()
                .map(|a| a.to_string()),
            Ok("udpout:[::1]:14550".into())
        );
        for bad in [
            "udp:1.2.3.4:5",
            "udpin:1.2.3.4",
            "udpin::5",
            "tcpin:h:99999",
            "serial:/dev/x:fast",
            "nothing",
        ] {
            let e = bad.parse::<Address>().unwrap_err();
            assert!(e.to_string().contains(bad), "{e}");
        }
    }
}
