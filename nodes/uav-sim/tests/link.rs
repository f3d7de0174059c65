//! The vehicle's link on localhost: the fan-out forms (udpin answering every peer, udpbcast,
//! tcpin with several clients and a stalled one) and the inbound accounting through the shared
//! parser.

use morphwing_mavlink::ardupilotmega::{
    HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavState, MavType,
};
use morphwing_mavlink::transport::Incoming;
use morphwing_mavlink::{FrameEncoder, FrameParser, RawFrame, Signer, SigningKey};
use morphwing_uav_sim::link::{Inbound, Input, LinkAddress, LinkOptions, VehicleLink};
use std::time::{Duration, Instant};
use tokio::io::AsyncReadExt;
use tokio::net::UdpSocket;

/// What a ground station sends once a second.
fn heartbeat() -> MavMessage {
    let mut hb = HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        mavlink_version: 3,
        ..HEARTBEAT_DATA::default()
    };
    hb.system_status = MavState::MAV_STATE_ACTIVE;
    hb.base_mode = MavModeFlag::empty();
    MavMessage::HEARTBEAT(hb)
}

fn gcs_frames(n: usize) -> Vec<RawFrame> {
    let mut enc = FrameEncoder::new(255, 190);
    (0..n).map(|_| enc.encode(&heartbeat())).collect()
}

fn bytes(source: u64, data: &[u8]) -> Input {
    Input {
        source,
        event: Incoming::Bytes {
            data: data.to_vec(),
            recv_ns: 1_767_225_600_000_000_000,
        },
    }
}

#[test]
fn junk_is_counted_as_the_shared_parser_counts_it_and_the_good_frames_kept() {
    let f = gcs_frames(4);
    let mut bad_crc = f[1].bytes().to_vec();
    let n = bad_crc.len();
    bad_crc[n - 1] ^= 0x5A;
    let mut stream = b"\x00noise\xFD\x13".to_vec();
    stream.extend_from_slice(f[0].bytes());
    stream.extend_from_slice(&bad_crc);
    stream.extend_from_slice(b"more junk");
    stream.extend_from_slice(&f[2].bytes()[..7]); // cut short by the next frame
    stream.extend_from_slice(f[3].bytes());
    // The reference: the shared parser over the whole stream at once.
    let mut parser = FrameParser::new();
    parser.push(&stream);
    parser.finish();
    while parser.next_event().is_some() {}
    let want = parser.stats().clone();
    assert_eq!(want.frames, 2);
    assert!(want.crc_errors == 1 && want.truncated >= 1 && want.junk_runs >= 2);
    // The vehicle's inbound path, fed in small TCP-like pieces, then the connection drops.
    let mut inbound = Inbound::new("tcpout:test:1", None);
    let mut accepted = Vec::new();
    for piece in stream.chunks(5) {
        inbound.on_input(bytes(0, piece), &mut accepted);
    }
    inbound.on_input(
        Input {
            source: 0,
            event: Incoming::Disconnected("test".into()),
        },
        &mut accepted,
    );
    let got: Vec<u8> = accepted.iter().map(|f| f.seq()).collect();
    assert_eq!(got, vec![0, 3], "the two intact frames, in order");
    let c = inbound.counts();
    assert_eq!(c.frames, 2);
    assert_eq!(c.crc_errors, want.crc_errors);
    assert_eq!(c.parse_errors, want.parse_errors());
    assert_eq!(c.bytes, stream.len() as u64);
}

#[test]
fn tcp_clients_are_framed_apart() {
    // Frame A of client 1 arrives in two pieces with a whole frame of client 2 in between:
    // one parser for both would lose both.
    let f = gcs_frames(2);
    let a = f[0].bytes();
    let mut inbound = Inbound::new("tcpin:test:1", None);
    let mut accepted = Vec::new();
    inbound.on_input(bytes(1, &a[..9]), &mut accepted);
    inbound.on_input(bytes(2, f[1].bytes()), &mut accepted);
    inbound.on_input(bytes(1, &a[9..]), &mut accepted);
    let seqs: Vec<u8> = accepted.iter().map(|f| f.seq()).collect();
    assert_eq!(seqs, vec![1, 0]);
    let c = inbound.counts();
    assert_eq!((c.frames, c.crc_errors, c.parse_errors), (2, 0, 0));
    // A client that leaves keeps its counts in the totals.
    inbound.on_input(
        Input {
            source: 2,
            event: Incoming::Disconnected("closed".into()),
        },
        &mut accepted,
    );
    assert_eq!(inbound.counts().frames, 2);
}

#[test]
fn with_a_key_only_correctly_signed_frames_are_accepted() {
    let key = SigningKey::from_passphrase("morphwing test");
    let t0 = 1_767_225_600_000_000_000;
    let mut enc = FrameEncoder::new(255, 190);
    let mut signer = Signer::new(key.clone(), 0, t0);
    let signed = enc.encode_signed(&heartbeat(), &mut signer);
    let mut other = Signer::new(SigningKey::from_passphrase("another key"), 0, t0);
    let wrong = enc.encode_signed(&heartbeat(), &mut other);
    let unsigned = enc.encode(&heartbeat());
    let mut inbound = Inbound::new("udpin:test:1", Some(key));
    let mut accepted = Vec::new();
    for f in [&unsigned, &wrong, &signed] {
        inbound.on_input(
            Input {
                source: 0,
                event: Incoming::Datagram {
                    data: f.bytes().to_vec(),
                    recv_ns: t0,
                },
            },
            &mut accepted,
        );
    }
    assert_eq!(accepted.len(), 1);
    assert_eq!(accepted[0].bytes(), signed.bytes());
    let c = inbound.counts();
    assert_eq!((c.frames, c.signature_errors), (1, 2));
}

fn rt() -> tokio::runtime::Runtime {
    match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => panic!("no tokio runtime: {e}"),
    }
}

async fn open(url: &str, opts: LinkOptions) -> VehicleLink {
    let addr = LinkAddress::parse(url).expect("valid address");
    VehicleLink::open(&addr, &opts).await.expect("opens")
}

/// Reads from `s` until `want` bytes came or `timeout` passed; returns what came.
async fn read_for(s: &mut tokio::net::TcpStream, want: usize, timeout: Duration) -> Vec<u8> {
    let mut got = Vec::new();
    let mut buf = vec![0u8; 65536];
    let end = Instant::now() + timeout;
    while got.len() < want {
        let left = end.saturating_duration_since(Instant::now());
        match tokio::time::timeout(left, s.read(&mut buf)).await {
            Ok(Ok(n)) if n > 0 => got.extend_from_slice(&buf[..n]),
            _ => break,
        }
    }
    got
}

async fn wait_until(what: &str, mut cond: impl FnMut() -> bool) {
    let end = Instant::now() + Duration::from_secs(10);
    while !cond() {
        assert!(Instant::now() < end, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

#[test]
fn tcpin_serves_several_clients_at_once() {
    rt().block_on(async {
        let mut link = open("tcpin:127.0.0.1:0", LinkOptions::default()).await;
        let port = link.local_addr().expect("bound").port();
        let mut events = link.take_events().expect("events");
        let mut a = tokio::net::TcpStream::connect(("127.0.0.1", port))
            .await
            .expect("a");
        let mut b = tokio::net::TcpStream::connect(("127.0.0.1", port))
            .await
            .expect("b");
        for _ in 0..2 {
            let ev = tokio::time::timeout(Duration::from_secs(10), events.recv()).await;
            assert!(
                matches!(
                    ev,
                    Ok(Some(Input {
                        event: Incoming::Connected(_),
                        ..
                    }))
                ),
                "{ev:?}"
            );
        }
        wait_until("two clients", || link.peer_count() == 2).await;
        let frames = gcs_frames(100);
        let total: usize = frames.iter().map(|f| f.len()).sum();
        for f in &frames {
            link.send(f.bytes());
        }
        let got_a = read_for(&mut a, total, Duration::from_secs(10)).await;
        let got_b = read_for(&mut b, total, Duration::from_secs(10)).await;
        let want: Vec<u8> = frames.iter().flat_map(|f| f.bytes().to_vec()).collect();
        assert!(
            got_a == want,
            "client a got {} of {} bytes",
            got_a.len(),
            total
        );
        assert!(
            got_b == want,
            "client b got {} of {} bytes",
            got_b.len(),
            total
        );
        let c = link.counts();
        assert_eq!((c.sent, c.dropped), (200, 0));
        // Both can talk back, each on its own stream.
        use tokio::io::AsyncWriteExt;
        a.write_all(frames[0].bytes()).await.expect("write a");
        b.write_all(frames[1].bytes()).await.expect("write b");
        let mut sources = Vec::new();
        while sources.len() < 2 {
            match tokio::time::timeout(Duration::from_secs(10), events.recv()).await {
                Ok(Some(Input {
                    source,
                    event: Incoming::Bytes { .. },
                })) => sources.push(source),
                other => panic!("{other:?}"),
            }
        }
        sources.sort();
        assert_eq!(sources, vec![1, 2]);
    });
}

#[test]
fn a_stalled_tcpin_client_loses_frames_and_neither_the_sender_nor_the_others_wait() {
    rt().block_on(async {
        let opts = LinkOptions::new(1024, 1.0);
        let link = open("tcpin:127.0.0.1:0", opts).await;
        let port = link.local_addr().expect("bound").port();
        let mut reader = tokio::net::TcpStream::connect(("127.0.0.1", port))
            .await
            .expect("reader");
        // The stalled client: a small receive window, and it never reads.
        let sock = tokio::net::TcpSocket::new_v4().expect("socket");
        sock.set_recv_buffer_size(4096).expect("SO_RCVBUF");
        let _stalled = sock
            .connect(([127, 0, 0, 1], port).into())
            .await
            .expect("stalled");
        wait_until("two clients", || link.peer_count() == 2).await;
        // 16.8 MB in bursts of 100 frames of 280 bytes.
        let frame = vec![0xA5u8; 280];
        let (bursts, per_burst) = (600usize, 100usize);
        let total = bursts * per_burst * frame.len();
        let read = tokio::spawn(async move {
            read_for(&mut reader, total, Duration::from_secs(60))
                .await
                .len()
        });
        let mut slowest = Duration::ZERO;
        for _ in 0..bursts {
            let t = Instant::now();
            for _ in 0..per_burst {
                link.send(&frame);
            }
            slowest = slowest.max(t.elapsed());
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
        let got = read.await.expect("reader task");
        let c = link.counts();
        assert!(c.dropped > 0, "the stalled client must lose frames: {c:?}");
        assert!(
            got == total,
            "the reading client got {got} of {total} bytes ({c:?})"
        );
        assert!(
            slowest < Duration::from_millis(200),
            "a burst of sends took {slowest:?}"
        );
    });
}

#[test]
fn udpin_answers_every_peer_heard() {
    rt().block_on(async {
        let mut link = open("udpin:127.0.0.1:0", LinkOptions::default()).await;
        let to = link.local_addr().expect("bound");
        let mut events = link.take_events().expect("events");
        let p1 = UdpSocket::bind("127.0.0.1:0").await.expect("p1");
        let p2 = UdpSocket::bind("127.0.0.1:0").await.expect("p2");
        let hello = gcs_frames(1);
        p1.send_to(hello[0].bytes(), to).await.expect("send p1");
        p2.send_to(hello[0].bytes(), to).await.expect("send p2");
        let mut datagrams = 0;
        while datagrams < 2 {
            match tokio::time::timeout(Duration::from_secs(10), events.recv()).await {
                Ok(Some(Input {
                    event: Incoming::Datagram { .. },
                    ..
                })) => datagrams += 1,
                Ok(Some(_)) => {}
                other => panic!("{other:?}"),
            }
        }
        assert_eq!(link.peer_count(), 2);
        let frame = gcs_frames(1);
        link.send(frame[0].bytes());
        let mut buf = [0u8; 512];
        for p in [&p1, &p2] {
            let r = tokio::time::timeout(Duration::from_secs(5), p.recv(&mut buf)).await;
            let n = r.expect("answered in time").expect("received");
            assert_eq!(&buf[..n], frame[0].bytes());
        }
        assert_eq!(link.counts().sent, 2);
    });
}

#[test]
fn udpbcast_sends_with_so_broadcast_and_hears_replies() {
    rt().block_on(async {
        // 127.255.255.255 is the broadcast address of the loopback network; sending to it needs
        // SO_BROADCAST (EACCES otherwise).
        let listener = UdpSocket::bind("0.0.0.0:0").await.expect("listener");
        let port = listener.local_addr().expect("addr").port();
        let mut link = open(
            &format!("udpbcast:127.255.255.255:{port}"),
            LinkOptions::default(),
        )
        .await;
        let mut events = link.take_events().expect("events");
        let frame = gcs_frames(1);
        link.send(frame[0].bytes());
        let mut buf = [0u8; 512];
        let r = tokio::time::timeout(Duration::from_secs(5), listener.recv_from(&mut buf)).await;
        let (n, from) = r.expect("broadcast in time").expect("received");
        assert_eq!(&buf[..n], frame[0].bytes());
        assert_eq!(link.counts().sent, 1);
        // The answer comes back to the vehicle's socket.
        listener
            .send_to(frame[0].bytes(), from)
            .await
            .expect("reply");
        let ev = tokio::time::timeout(Duration::from_secs(5), events.recv()).await;
        assert!(
            matches!(&ev, Ok(Some(Input { event: Incoming::Datagram { data, .. }, .. })) if data == frame[0].bytes()),
            "{ev:?}"
        );
    });
}
