//! Link statistics over time, converter state (STATUSTEXT chunks, release dedup, HEARTBEAT with
//! an enum value rust-mavlink does not know), forwarding, the command protocol.

use morphwing_mavlink::ardupilotmega::*;
use morphwing_mavlink::convert::{ConverterConfig, RosMsg, topics};
use morphwing_mavlink::frame::{Version, encode_frame};
use morphwing_mavlink::gcs::GcsForwarder;
use morphwing_mavlink::link::{LinkEvent, LinkProcessor};
use morphwing_mavlink::stats::{LinkStatsConfig, LinkTransition};
use morphwing_mavlink::wing::{CommandLong, RetryPolicy, command_ack, send_command};
use morphwing_mavlink::{MavMessage, RawFrame};

const T0: i64 = 1_700_000_000_000_000_000;
const S: i64 = 1_000_000_000;

fn hb() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 5,
        mavtype: MavType::MAV_TYPE_FIXED_WING,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn processor() -> LinkProcessor {
    LinkProcessor::new(
        "test",
        LinkStatsConfig::default(),
        ConverterConfig::default(),
        None,
    )
}

#[test]
fn connected_lost_and_rates() {
    let mut p = processor();
    let (mut ev, mut out) = (Vec::new(), Vec::new());
    // 10 s of 1 Hz HEARTBEAT and 10 Hz ATTITUDE.
    let mut seq = 0u8;
    for k in 0..100 {
        let t = T0 + k * S / 10;
        let msg = if k % 10 == 0 {
            hb()
        } else {
            MavMessage::ATTITUDE(ATTITUDE_DATA::default())
        };
        let f = encode_frame(Version::V2, seq, 1, 1, &msg);
        seq = seq.wrapping_add(1);
        p.on_bytes(f.bytes(), t, &mut ev, &mut out);
    }
    assert!(matches!(
        ev.iter().find(|e| matches!(e, LinkEvent::Transition(_))),
        Some(LinkEvent::Transition(LinkTransition::Connected {
            sysid: 1,
            compid: 1
        }))
    ));
    let t_end = T0 + 99 * S / 10;
    let ls = p.link_status(t_end);
    assert!(ls.connected);
    assert_eq!(ls.frames_received, 100);
    // 5 s window: 50 frames -> 10 /s; HEARTBEAT 1 /s.
    assert!((ls.receive_rate - 10.0).abs() < 0.3, "{}", ls.receive_rate);
    let peer = &ls.peers[0];
    let i_hb = peer.msg_ids.iter().position(|&id| id == 0).unwrap();
    assert!((peer.msg_rates[i_hb] - 1.0).abs() < 0.3);
    assert!((ls.heartbeat_age - 0.9).abs() < 1e-9);
    // Silence: lost after the 10 s timeout, once, with a state message saying so.
    ev.clear();
    out.clear();
    p.poll(T0 + 9 * S + 10 * S, &mut ev, &mut out);
    assert!(ev.is_empty(), "not yet lost at 10.0 s");
    p.poll(T0 + 9 * S + 10 * S + S / 10, &mut ev, &mut out);
    assert!(matches!(
        ev[..],
        [LinkEvent::Transition(LinkTransition::Lost { .. })]
    ));
    match &out[..] {
        [o] => match &o.msg {
            RosMsg::State(s) => assert!(!s.connected && s.mode == "FBWA"),
            other => panic!("{other:?}"),
        },
        other => panic!("{other:?}"),
    }
    ev.clear();
    p.poll(T0 + 30 * S, &mut ev, &mut out);
    assert!(ev.is_empty());
    let ls = p.link_status(T0 + 30 * S);
    assert!(!ls.connected && ls.receive_rate == 0.0);
    // The diagnostics say so too.
    let d = p.diagnostics(T0 + 30 * S);
    assert_eq!(
        d.status[0].level,
        morphwing_msgs::diagnostic_msgs::msg::DiagnosticStatus::ERROR
    );
}

#[test]
fn statustext_chunks_release_dedup_and_unknown_enum_heartbeat() {
    let mut p = processor();
    let (mut ev, mut out) = (Vec::new(), Vec::new());
    let text = |id: u16, seq: u8, s: &str| {
        let mut t = [0u8; 50];
        t[..s.len()].copy_from_slice(s.as_bytes());
        MavMessage::STATUSTEXT(STATUSTEXT_DATA {
            severity: MavSeverity::MAV_SEVERITY_NOTICE,
            text: t.into(),
            id,
            chunk_seq: seq,
        })
    };
    let long = "x".repeat(50);
    let msgs = [
        text(7, 0, &long),
        text(7, 1, "tail"),
        text(0, 0, "single"),
        MavMessage::NAMED_VALUE_INT(NAMED_VALUE_INT_DATA {
            time_boot_ms: 100,
            value: 1,
            name: (*b"WING_REL\0\0").into(),
        }),
        MavMessage::NAMED_VALUE_INT(NAMED_VALUE_INT_DATA {
            time_boot_ms: 100,
            value: 1,
            name: (*b"WING_REL\0\0").into(),
        }),
        MavMessage::NAMED_VALUE_INT(NAMED_VALUE_INT_DATA {
            time_boot_ms: 100,
            value: 0,
            name: (*b"OTHER\0\0\0\0\0").into(),
        }),
    ];
    for (i, m) in msgs.iter().enumerate() {
        let f = encode_frame(Version::V2, i as u8, 1, 1, m);
        p.on_bytes(f.bytes(), T0, &mut ev, &mut out);
    }
    let texts: Vec<String> = out
        .iter()
        .filter_map(|o| match &o.msg {
            RosMsg::StatusText(t) => Some(t.text.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(texts, vec![format!("{long}tail"), "single".to_string()]);
    assert_eq!(
        out.iter()
            .filter(|o| o.topic == topics::WING_RELEASE)
            .count(),
        1
    );
    // HEARTBEAT with MAV_TYPE 250 (not in the dialect): rust-mavlink refuses it, the state
    // still comes through.
    let mut f = encode_frame(Version::V2, 9, 1, 1, &hb()).bytes().to_vec();
    f[10 + 4] = 250;
    let c = morphwing_mavlink::crc::frame_crc(&f[1..f.len() - 2], 50);
    let n = f.len();
    f[n - 2..].copy_from_slice(&c.to_le_bytes());
    out.clear();
    p.on_bytes(&f, T0, &mut ev, &mut out);
    let st = out.iter().find_map(|o| match &o.msg {
        RosMsg::State(s) => Some(s.clone()),
        _ => None,
    });
    let st = st.expect("state from an undecodable HEARTBEAT");
    assert_eq!((st.vehicle_type, st.mode.as_str()), (250, "CUSTOM(5)"));
    assert_eq!(p.converter().decode_errors(), 1);
}

#[test]
fn gcs_forwarding_is_byte_exact_and_drops_junk() {
    let mut fwd = GcsForwarder::new();
    let a = encode_frame(Version::V2, 1, 255, 190, &hb());
    let b = encode_frame(Version::V1, 2, 255, 190, &hb());
    let mut bytes = a.bytes().to_vec();
    bytes.extend_from_slice(&[1, 2, 3, 0xFD, 0x99]);
    bytes.extend_from_slice(b.bytes());
    let mut got: Vec<RawFrame> = Vec::new();
    for chunk in bytes.chunks(3) {
        got.extend(fwd.from_gcs(chunk, false));
    }
    assert_eq!(got, vec![a.clone(), b]);
    assert_eq!(fwd.from_vehicle(&a), a.bytes());
    assert_eq!(fwd.gcs_parser_stats().junk_runs, 1);
}

#[tokio::test]
async fn command_retries_with_confirmation_then_ack() {
    let (out_tx, mut out_rx) = tokio::sync::mpsc::channel::<Vec<u8>>(16);
    let (ack_tx, mut ack_rx) = tokio::sync::broadcast::channel(16);
    let mut enc = morphwing_mavlink::FrameEncoder::new(1, 191);
    let cmd = CommandLong::deploy_wing(1, 1);
    let policy = RetryPolicy {
        ack_timeout: 0.1,
        retries: 3,
        in_progress_timeout: 1.0,
    };
    let vehicle = tokio::spawn(async move {
        let mut confirmations = Vec::new();
        while let Some(bytes) = out_rx.recv().await {
            let f = RawFrame::from_bytes(&bytes).unwrap();
            if let Ok(MavMessage::COMMAND_LONG(c)) = f.decode() {
                confirmations.push(c.confirmation);
                assert_eq!(
                    (c.command, c.param1, c.param2),
                    (MavCmd::MAV_CMD_DO_GRIPPER, 1.0, 0.0)
                );
                if confirmations.len() == 3 {
                    let ack = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                        command: MavCmd::MAV_CMD_DO_GRIPPER,
                        result: MavResult::MAV_RESULT_ACCEPTED,
                        target_system: 1,
                        target_component: 191,
                        ..Default::default()
                    });
                    let a = command_ack(&encode_frame(Version::V2, 0, 1, 1, &ack)).unwrap();
                    ack_tx.send(a).unwrap();
                    return confirmations;
                }
            }
        }
        confirmations
    });
    let ack = send_command(&cmd, policy, |m| enc.encode(m), &out_tx, &mut ack_rx)
        .await
        .unwrap();
    assert_eq!((ack.command, ack.result), (211, 0));
    assert_eq!(vehicle.await.unwrap(), vec![0, 1, 2]);
}
