//! The bridge core over a real UDP socket: our HEARTBEAT goes out as soon as a udpin link learns
//! its peer, then once a second (not a burst of the ticks that had nowhere to go).

use std::time::{Duration, Instant};

use morphwing_mavlink::bridge::{self, BridgeConfig};
use morphwing_mavlink::parser::{FrameParser, ParseEvent};
use tokio::net::UdpSocket;

/// The HEARTBEATs (msgid 0) of 1/191 in one datagram.
fn heartbeats(data: &[u8]) -> usize {
    let mut p = FrameParser::new();
    p.push(data);
    p.finish();
    let mut n = 0;
    while let Some(ev) = p.next_event() {
        if let ParseEvent::Frame { frame, .. } = ev
            && frame.msgid() == 0
            && (frame.sysid(), frame.compid()) == (1, 191)
        {
            n += 1;
        }
    }
    n
}

#[tokio::test]
async fn heartbeat_at_once_when_the_udpin_peer_appears_then_at_1_hz() {
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free port");
    let mut cfg = BridgeConfig::new(
        format!("udpin:127.0.0.1:{port}")
            .parse()
            .expect("an address"),
    );
    cfg.request_streams = false;
    let _core = bridge::start(cfg).await.expect("the bridge core starts");
    // Let the start-up tick pass (it has no peer to go to).
    tokio::time::sleep(Duration::from_millis(200)).await;
    let veh = UdpSocket::bind("127.0.0.1:0").await.expect("a socket");
    veh.send_to(b"\x00", ("127.0.0.1", port))
        .await
        .expect("sent");
    let t0 = Instant::now();
    let mut times = Vec::new();
    let mut buf = vec![0u8; 65536];
    while times.len() < 2 && t0.elapsed() < Duration::from_secs(5) {
        if let Ok(Ok(n)) =
            tokio::time::timeout(Duration::from_millis(500), veh.recv(&mut buf)).await
        {
            for _ in 0..heartbeats(&buf[..n]) {
                times.push(t0.elapsed().as_secs_f64());
            }
        }
    }
    assert_eq!(times.len(), 2, "heartbeats at {times:?}");
    assert!(
        times[0] < 0.3,
        "the first HEARTBEAT came {} s after the peer spoke",
        times[0]
    );
    let gap = times[1] - times[0];
    assert!((0.9..1.2).contains(&gap), "HEARTBEATs {gap} s apart");
}
