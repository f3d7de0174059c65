//! The vehicle without sockets: wing protocol, command answers, determinism of the telemetry.

use mavlink::dialects::ardupilotmega::*;
use morphwing_flight::Profile;
use morphwing_mavlink::{FrameEncoder, FrameParser, ParseEvent, RawFrame};
use morphwing_uav_sim::vehicle::{Outgoing, Vehicle, VehicleConfig};

/// The first frame the shared parser finds in `bytes`.
fn parse_one(bytes: &[u8]) -> Option<RawFrame> {
    let mut p = FrameParser::new();
    p.push(bytes);
    p.finish();
    std::iter::from_fn(|| p.next_event()).find_map(|e| match e {
        ParseEvent::Frame { frame, .. } => Some(frame),
        ParseEvent::Error(_) => None,
    })
}

fn frame_from_gcs(msg: &MavMessage) -> RawFrame {
    let bytes = FrameEncoder::new(255, 190).encode(msg);
    parse_one(bytes.bytes()).expect("a frame")
}

/// `frame` (MAVLink 2, unsigned) with its payload replaced and the checksum recomputed: what a
/// peer with a newer dialect may send.
fn with_payload(frame: &RawFrame, payload: &[u8], crc_extra: u8) -> Vec<u8> {
    let mut f = frame.bytes()[..10].to_vec();
    f[1] = payload.len() as u8;
    f.extend_from_slice(payload);
    let crc = morphwing_mavlink::crc::frame_crc(&f[1..], crc_extra);
    f.extend(crc.to_le_bytes());
    f
}

fn gripper(instance: f32, action: f32) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: instance,
        param2: action,
        param3: 0.0,
        param4: 0.0,
        param5: 0.0,
        param6: 0.0,
        param7: 0.0,
        command: MavCmd::MAV_CMD_DO_GRIPPER,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

fn ack_result(out: &[Outgoing]) -> Option<MavResult> {
    out.iter().find_map(|o| match o {
        Outgoing::Msg(m) => match m.as_ref() {
            MavMessage::COMMAND_ACK(a) => Some(a.result),
            _ => None,
        },
        _ => None,
    })
}

fn vehicle() -> Vehicle {
    Vehicle::new(
        Profile::default_flight_test().expect("valid"),
        VehicleConfig::default(),
    )
}

#[test]
fn gripper_release_is_acked_once_and_announced_six_times() {
    let mut v = vehicle();
    for _ in 0..400 {
        v.tick();
    }
    assert_eq!(
        ack_result(&v.handle(&frame_from_gcs(&gripper(2.0, 0.0)))),
        Some(MavResult::MAV_RESULT_DENIED)
    );
    let t_cmd_ms = (v.time_us() / 1000) as u32;
    let out = v.handle(&frame_from_gcs(&gripper(1.0, 0.0)));
    assert_eq!(ack_result(&out), Some(MavResult::MAV_RESULT_ACCEPTED));
    let mut rel = Vec::new();
    let mut notice = false;
    for _ in 0..(7 * 400) {
        let now = v.time_us();
        for o in v.tick() {
            if let Outgoing::Msg(m) = o {
                match *m {
                    MavMessage::NAMED_VALUE_INT(n)
                        if n.name.to_str().unwrap_or("").starts_with("WING_REL") =>
                    {
                        assert_eq!(n.value, 1);
                        rel.push((now, n.time_boot_ms));
                    }
                    MavMessage::STATUSTEXT(s)
                        if s.text.to_str().unwrap_or("").starts_with("Wing released") =>
                    {
                        assert_eq!(s.severity, MavSeverity::MAV_SEVERITY_NOTICE);
                        notice = true;
                    }
                    _ => {}
                }
            }
        }
    }
    assert!(notice);
    assert_eq!(rel.len(), 6, "{rel:?}");
    assert!(rel.iter().all(|&(_, t)| t == t_cmd_ms), "{rel:?}");
    for (k, w) in rel.windows(2).enumerate() {
        assert_eq!(w[1].0 - w[0].0, 1_000_000, "repeat {k}");
    }
    assert_eq!(
        ack_result(&v.handle(&frame_from_gcs(&gripper(1.0, 0.0)))),
        Some(MavResult::MAV_RESULT_DENIED)
    );
}

#[test]
fn an_unknown_command_gets_a_raw_unsupported_ack() {
    let mut v = vehicle();
    v.tick();
    // COMMAND_LONG with command 45678 (not in the dialect): 7 floats, command, target.
    let mut payload = vec![0u8; 33];
    payload[28..30].copy_from_slice(&45678u16.to_le_bytes());
    payload[30] = 1;
    payload[31] = 1;
    let known = frame_from_gcs(&gripper(1.0, 0.0));
    let bytes = with_payload(&known, &payload, 152);
    let frame = parse_one(&bytes).expect("CRC ok");
    assert!(frame.decode().is_err(), "the dialect cannot decode it");
    let out = v.handle(&frame);
    let Some(Outgoing::Raw { msgid, payload }) = out.first() else {
        panic!("{out:?}")
    };
    assert_eq!(*msgid, 77);
    let encoded = v.encode(&out[0]).expect("encodable");
    let ack = parse_one(encoded.bytes()).expect("our ACK has a valid CRC");
    let mut pl = ack.payload().to_vec();
    pl.resize(10, 0);
    assert_eq!(u16::from_le_bytes([pl[0], pl[1]]), 45678);
    assert_eq!(pl[2], MavResult::MAV_RESULT_UNSUPPORTED as u8);
    assert_eq!((pl[8], pl[9]), (255, 190));
    assert!(!payload.is_empty());
}

#[test]
fn batch_telemetry_is_deterministic_for_a_seed() {
    let dir = std::env::temp_dir();
    let profile = Profile::builtin("gusts").expect("shipped").expect("valid");
    let run = |seed: u64, name: &str| {
        let path = dir.join(format!("uavsim-{}-{name}.tlog", std::process::id()));
        let cfg = VehicleConfig {
            seed,
            ..VehicleConfig::default()
        };
        let s = morphwing_uav_sim::write_tlog(profile.clone(), cfg, &path, 1.0).expect("written");
        assert!(s.flight_complete);
        let bytes = std::fs::read(&path).expect("read");
        let _ = std::fs::remove_file(&path);
        bytes
    };
    let a = run(5, "a");
    let b = run(5, "b");
    let c = run(6, "c");
    assert!(a.len() > 1_000_000);
    assert!(a == b, "same seed, same bytes");
    assert!(a != c, "another seed changes the sensor noise");
}

#[test]
fn unwritable_output_is_an_error_naming_the_file() {
    let cfg = VehicleConfig::default();
    let p = std::path::Path::new("/nonexistent-dir/flight.tlog");
    let e =
        morphwing_uav_sim::write_tlog(Profile::default_flight_test().expect("valid"), cfg, p, 0.0)
            .expect_err("must fail");
    assert!(
        e.to_string().contains("/nonexistent-dir/flight.tlog"),
        "{e}"
    );
}
