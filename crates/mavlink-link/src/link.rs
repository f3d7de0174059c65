//! One MAVLink link end to end, without I/O: bytes (or tlog frames) in; accepted frames,
//! statistics and ROS messages out. The live bridge and the offline tlog conversion both run
//! their input through [`LinkProcessor`], so they produce the same topics from the same frames.

use morphwing_msgs::diagnostic_msgs::msg::{DiagnosticArray, DiagnosticStatus, KeyValue};
use morphwing_msgs::msg::{LinkPeer, LinkStatus};
use morphwing_msgs::std_msgs::msg::Header;

use crate::convert::{Converter, ConverterConfig, Output, RosMsg, ros_time, topics};
use crate::frame::RawFrame;
use crate::parser::{FrameError, FrameParser, ParseEvent};
use crate::signing::{SignatureError, Verifier};
use crate::stats::{LinkSnapshot, LinkStats, LinkStatsConfig, LinkTransition};

/// What happened to one input item.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkEvent {
    /// A frame accepted (parsed, and verified when signing is on); forward it.
    Frame(RawFrame),
    /// Bytes that were not a valid frame.
    ParseError(FrameError),
    /// A frame rejected by signing.
    Rejected(RawFrame, SignatureError),
    /// Connected / lost.
    Transition(LinkTransition),
}

/// Parser + signature check + statistics + conversion of one link.
#[derive(Debug)]
pub struct LinkProcessor {
    parser: FrameParser,
    verifier: Option<Verifier>,
    stats: LinkStats,
    conv: Converter,
    url: String,
}

impl LinkProcessor {
    /// A processor for the link `url`. With `verifier`, unsigned and wrongly signed frames are
    /// rejected and counted.
    pub fn new(
        url: &str,
        stats: LinkStatsConfig,
        mut conv: ConverterConfig,
        verifier: Option<Verifier>,
    ) -> Self {
        conv.link_url = url.to_string();
        LinkProcessor {
            parser: FrameParser::new(),
            verifier,
            stats: LinkStats::new(url, stats),
            conv: Converter::new(conv),
            url: url.to_string(),
        }
    }

    /// The statistics.
    pub fn stats(&self) -> &LinkStats {
        &self.stats
    }

    /// Mutable statistics (e.g. `on_reconnect`, `on_sent`).
    pub fn stats_mut(&mut self) -> &mut LinkStats {
        &mut self.stats
    }

    /// The parser (for its counters).
    pub fn parser(&self) -> &FrameParser {
        &self.parser
    }

    /// The converter.
    pub fn converter(&self) -> &Converter {
        &self.conv
    }

    /// Bytes from a stream transport (TCP, serial) received at `recv_ns`.
    pub fn on_bytes(
        &mut self,
        data: &[u8],
        recv_ns: i64,
        events: &mut Vec<LinkEvent>,
        out: &mut Vec<Output>,
    ) {
        self.stats.on_bytes(data.len(), recv_ns);
        self.parser.push(data);
        self.drain(recv_ns, events, out);
    }

    /// One UDP datagram: like `on_bytes`, and a frame cut off at the datagram's end is reported
    /// as truncated right away.
    pub fn on_datagram(
        &mut self,
        data: &[u8],
        recv_ns: i64,
        events: &mut Vec<LinkEvent>,
        out: &mut Vec<Output>,
    ) {
        self.stats.on_bytes(data.len(), recv_ns);
        self.parser.push(data);
        self.parser.finish();
        self.drain(recv_ns, events, out);
    }

    /// End of input (file end, transport closed): what is buffered is decided.
    pub fn finish(&mut self, recv_ns: i64, events: &mut Vec<LinkEvent>, out: &mut Vec<Output>) {
        self.parser.finish();
        self.drain(recv_ns, events, out);
    }

    fn drain(&mut self, recv_ns: i64, events: &mut Vec<LinkEvent>, out: &mut Vec<Output>) {
        while let Some(ev) = self.parser.next_event() {
            match ev {
                ParseEvent::Frame { frame, .. } => self.on_frame(frame, recv_ns, events, out),
                ParseEvent::Error(e) => {
                    self.stats.on_error(&e);
                    events.push(LinkEvent::ParseError(e));
                }
            }
        }
    }

    /// A frame already framed elsewhere (a tlog record), received at `recv_ns`.
    pub fn on_frame(
        &mut self,
        frame: RawFrame,
        recv_ns: i64,
        events: &mut Vec<LinkEvent>,
        out: &mut Vec<Output>,
    ) {
        if let Some(v) = &mut self.verifier
            && let Err(e) = v.verify(&frame, recv_ns)
        {
            tracing::debug!(error = %e, "frame rejected by signing");
            self.stats.on_signature_error(&frame, &e);
            events.push(LinkEvent::Rejected(frame, e));
            return;
        }
        let transition = self.stats.on_frame(&frame, recv_ns);
        if let Some(t) = transition {
            self.conv.on_connection_change();
            events.push(LinkEvent::Transition(t));
        }
        self.conv.convert(&frame, recv_ns, out);
        events.push(LinkEvent::Frame(frame));
    }

    /// Heartbeat timeout check at `now`; on loss, the state message with `connected` false.
    pub fn poll(&mut self, now: i64, events: &mut Vec<LinkEvent>, out: &mut Vec<Output>) {
        if let Some(t) = self.stats.poll(now) {
            self.conv.on_connection_change();
            events.push(LinkEvent::Transition(t));
            if let Some(s) = self.conv.state(now, false) {
                out.push(Output {
                    topic: topics::STATE,
                    msg: RosMsg::State(s),
                });
            }
        }
    }

    /// The LinkStatus message at `now`.
    pub fn link_status(&mut self, now: i64) -> LinkStatus {
        link_status_msg(&self.stats.snapshot(now), now)
    }

    /// The DiagnosticArray at `now`.
    pub fn diagnostics(&mut self, now: i64) -> DiagnosticArray {
        let snap = self.stats.snapshot(now);
        let state = self.conv.state(now, snap.connected);
        diagnostics_msg(
            &snap,
            state.as_ref(),
            &self.parser.stats().clone(),
            now,
            &self.url,
        )
    }
}

/// LinkStatus from a snapshot.
pub fn link_status_msg(s: &LinkSnapshot, now: i64) -> LinkStatus {
    LinkStatus {
        header: Header {
            stamp: ros_time(now),
            frame_id: String::new(),
        },
        url: s.url.clone(),
        connected: s.connected,
        heartbeat_age: s.heartbeat_age,
        reconnects: s.reconnects,
        frames_received: s.frames_received,
        frames_lost: s.frames_lost,
        loss_fraction: s.loss_fraction,
        crc_errors: s.crc_errors,
        parse_errors: s.parse_errors,
        unknown_msgids: s.unknown_msgids,
        signature_errors: s.signature_errors,
        bytes_received: s.bytes_received,
        receive_rate: s.receive_rate,
        byte_rate: s.byte_rate,
        peers: s
            .peers
            .iter()
            .map(|p| LinkPeer {
                sysid: p.sysid,
                compid: p.compid,
                frames_received: p.frames_received,
                frames_lost: p.frames_lost,
                loss_fraction: p.loss_fraction,
                crc_errors: p.crc_errors,
                signature_errors: p.signature_errors,
                bytes_received: p.bytes_received,
                receive_rate: p.receive_rate,
                last_seen_age: p.last_seen_age,
                msg_ids: p.msg_ids.clone(),
                msg_rates: p.msg_rates.clone(),
            })
            .collect(),
    }
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue {
        key: key.to_string(),
        value: value.to_string(),
    }
}

/// A DiagnosticArray like MAVROS's "FCU connection" and "Heartbeat" statuses, plus one status
/// per peer.
pub fn diagnostics_msg(
    s: &LinkSnapshot,
    state: Option<&morphwing_msgs::msg::VehicleState>,
    parser: &crate::parser::ParserStats,
    now: i64,
    url: &str,
) -> DiagnosticArray {
    let mut status = Vec::new();
    let lossy = s.loss_fraction > 0.05 || s.crc_errors > 0 || s.signature_errors > 0;
    status.push(DiagnosticStatus {
        level: if !s.connected {
            DiagnosticStatus::ERROR
        } else if lossy {
            DiagnosticStatus::WARN
        } else {
            DiagnosticStatus::OK
        },
        name: "mavlink_bridge: FCU connection".into(),
        message: if s.connected {
            "connected".into()
        } else {
            "not connected".into()
        },
        hardware_id: url.to_string(),
        values: vec![
            kv("Received packets", s.frames_received),
            kv("Lost packets (sequence)", s.frames_lost),
            kv("Loss", format!("{:.2} %", 100.0 * s.loss_fraction)),
            kv("CRC errors", s.crc_errors),
            kv("Parse errors", s.parse_errors),
            kv("Junk bytes", parser.junk_bytes),
            kv("Truncated frames", parser.truncated),
            kv("Bad lengths", parser.bad_length),
            kv("Unknown message ids", s.unknown_msgids),
            kv("Signature errors", s.signature_errors),
            kv("Rx total bytes", s.bytes_received),
            kv("Tx total bytes", s.bytes_sent),
            kv("Rx speed", format!("{:.1} B/s", s.byte_rate)),
            kv("Rx rate", format!("{:.1} frames/s", s.receive_rate)),
            kv("Reconnects", s.reconnects),
        ],
    });
    let mut hb = vec![
        kv("Heartbeats since startup", s.heartbeats),
        kv(
            "Heartbeat age",
            if s.heartbeat_age.is_finite() {
                format!("{:.2} s", s.heartbeat_age)
            } else {
                "never".into()
            },
        ),
    ];
    if let Some(st) = state {
        hb.push(kv("Vehicle type", st.vehicle_type));
        hb.push(kv("Autopilot type", st.autopilot));
        hb.push(kv("Mode", &st.mode));
        hb.push(kv("System status", st.system_status));
        hb.push(kv("Armed", st.armed));
    }
    status.push(DiagnosticStatus {
        level: if s.connected {
            DiagnosticStatus::OK
        } else {
            DiagnosticStatus::ERROR
        },
        name: "mavlink_bridge: Heartbeat".into(),
        message: if s.connected {
            "normal".into()
        } else {
            "no heartbeat".into()
        },
        hardware_id: url.to_string(),
        values: hb,
    });
    for p in &s.peers {
        status.push(DiagnosticStatus {
            level: if p.loss_fraction > 0.05 {
                DiagnosticStatus::WARN
            } else {
                DiagnosticStatus::OK
            },
            name: format!("mavlink_bridge: peer {}/{}", p.sysid, p.compid),
            message: format!(
                "{:.1} frames/s, {:.2} % lost",
                p.receive_rate,
                100.0 * p.loss_fraction
            ),
            hardware_id: url.to_string(),
            values: vec![
                kv("Received packets", p.frames_received),
                kv("Lost packets (sequence)", p.frames_lost),
                kv("Reordered", p.reordered),
                kv("Duplicates", p.duplicates),
                kv("CRC errors", p.crc_errors),
                kv("Signature errors", p.signature_errors),
                kv("Last seen", format!("{:.2} s", p.last_seen_age)),
            ],
        });
    }
    DiagnosticArray {
        header: Header {
            stamp: ros_time(now),
            frame_id: String::new(),
        },
        status,
    }
}
