//! Transports over real sockets and a pseudo-terminal: data both ways, reconnects counted.

use std::time::Duration;

use morphwing_mavlink::transport::{Address, Incoming, Link, TransportConfig};

fn cfg() -> TransportConfig {
    TransportConfig {
        udp_silence_timeout: 0.3,
        reconnect_min: 0.05,
        reconnect_max: 0.2,
        channel_capacity: 64,
    }
}

async fn next_data(link: &mut Link) -> Vec<u8> {
    loop {
        match tokio::time::timeout(Duration::from_secs(5), link.rx.recv()).await {
            Ok(Some(Incoming::Datagram { data, .. })) | Ok(Some(Incoming::Bytes { data, .. })) => {
                return data;
            }
            Ok(Some(_)) => continue,
            other => panic!("no data: {other:?}"),
        }
    }
}

async fn wait_for(link: &mut Link, pred: impl Fn(&Incoming) -> bool, what: &str) {
    loop {
        match tokio::time::timeout(Duration::from_secs(5), link.rx.recv()).await {
            Ok(Some(i)) if pred(&i) => return,
            Ok(Some(_)) => continue,
            other => panic!("waiting for {what}: {other:?}"),
        }
    }
}

#[tokio::test]
async fn udpin_udpout_both_ways_and_silence() {
    let mut server = Link::open("udpin:127.0.0.1:0".parse().unwrap(), cfg())
        .await
        .unwrap();
    let port = server.local_addr.unwrap().port();
    let mut client = Link::open(format!("udpout:127.0.0.1:{port}").parse().unwrap(), cfg())
        .await
        .unwrap();
    // Frames sent before the server knows a peer cannot go anywhere; the client speaks first.
    client.tx.send(b"hello".to_vec()).await.unwrap();
    assert_eq!(next_data(&mut server).await, b"hello");
    server.tx.send(b"reply".to_vec()).await.unwrap();
    assert_eq!(next_data(&mut client).await, b"reply");
    // Silence on the server side, then traffic again: a reconnection.
    wait_for(
        &mut server,
        |i| matches!(i, Incoming::Disconnected(_)),
        "silence",
    )
    .await;
    client.tx.send(b"again".to_vec()).await.unwrap();
    wait_for(
        &mut server,
        |i| matches!(i, Incoming::Reconnected),
        "reconnect",
    )
    .await;
    assert_eq!(server.reconnects(), 1);
}

#[tokio::test]
async fn tcpout_reconnects_after_the_server_closes() {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let port = listener.local_addr().unwrap().port();
    let mut link = Link::open(Address::TcpOut(format!("127.0.0.1:{port}")), cfg())
        .await
        .unwrap();
    let (mut s1, _) = listener.accept().await.unwrap();
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    s1.write_all(b"abc").await.unwrap();
    assert_eq!(next_data(&mut link).await, b"abc");
    link.tx.send(b"xyz".to_vec()).await.unwrap();
    let mut b = [0u8; 3];
    s1.read_exact(&mut b).await.unwrap();
    assert_eq!(&b, b"xyz");
    drop(s1);
    wait_for(
        &mut link,
        |i| matches!(i, Incoming::Disconnected(_)),
        "drop",
    )
    .await;
    let (mut s2, _) = listener.accept().await.unwrap();
    wait_for(
        &mut link,
        |i| matches!(i, Incoming::Reconnected),
        "reconnect",
    )
    .await;
    s2.write_all(b"def").await.unwrap();
    assert_eq!(next_data(&mut link).await, b"def");
    assert_eq!(link.reconnects(), 1);
}

#[tokio::test]
async fn tcpin_serves_the_next_client_after_a_drop() {
    let mut link = Link::open("tcpin:127.0.0.1:0".parse().unwrap(), cfg())
        .await
        .unwrap();
    let addr = link.local_addr.unwrap();
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut c1 = tokio::net::TcpStream::connect(addr).await.unwrap();
    c1.write_all(b"one").await.unwrap();
    assert_eq!(next_data(&mut link).await, b"one");
    drop(c1);
    wait_for(
        &mut link,
        |i| matches!(i, Incoming::Disconnected(_)),
        "drop",
    )
    .await;
    let mut c2 = tokio::net::TcpStream::connect(addr).await.unwrap();
    wait_for(
        &mut link,
        |i| matches!(i, Incoming::Reconnected),
        "second client",
    )
    .await;
    c2.write_all(b"two").await.unwrap();
    assert_eq!(next_data(&mut link).await, b"two");
    link.tx.send(b"back".to_vec()).await.unwrap();
    let mut b = [0u8; 4];
    c2.read_exact(&mut b).await.unwrap();
    assert_eq!(&b, b"back");
}

// Multi-threaded: the test reads the pty master with blocking calls.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serial_port_on_a_pty() {
    use std::io::{Read, Write};
    let (mut master, slave) = serialport::TTYPort::pair().expect("pseudo-terminal");
    let name = serialport::SerialPort::name(&slave).expect("pty name");
    drop(slave);
    let mut link = Link::open(
        Address::Serial {
            port: name.clone(),
            baud: 57600,
        },
        cfg(),
    )
    .await
    .unwrap();
    wait_for(&mut link, |i| matches!(i, Incoming::Connected(_)), "open").await;
    master.write_all(b"\xfe\x09serial").unwrap();
    let mut got = Vec::new();
    while got.len() < 8 {
        got.extend(next_data(&mut link).await);
    }
    assert_eq!(got, b"\xfe\x09serial");
    link.tx.send(b"out".to_vec()).await.unwrap();
    let mut b = [0u8; 3];
    serialport::SerialPort::set_timeout(&mut master, Duration::from_secs(2)).unwrap();
    master.read_exact(&mut b).unwrap();
    assert_eq!(&b, b"out");
    // Unplug: the pty goes away; the link reports it and keeps retrying.
    drop(master);
    wait_for(
        &mut link,
        |i| matches!(i, Incoming::Disconnected(_)),
        "unplug",
    )
    .await;
}
