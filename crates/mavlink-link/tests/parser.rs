//! Framing under bad input: every kind of damage counted, no valid frame lost, no panic.

use morphwing_mavlink::ardupilotmega::*;
use morphwing_mavlink::frame::{Version, encode_frame};
use morphwing_mavlink::{
    FrameCheck, FrameErrorKind, FrameParser, MavMessage, ParseEvent, RawFrame,
};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn attitude(i: u32) -> MavMessage {
    MavMessage::ATTITUDE(ATTITUDE_DATA {
        time_boot_ms: i,
        roll: 0.1 * i as f32,
        pitch: -0.2,
        yaw: 1.5,
        rollspeed: 0.0,
        pitchspeed: 0.01,
        yawspeed: -0.01,
    })
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 10,
        mavtype: MavType::MAV_TYPE_FIXED_WING,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn all_events(p: &mut FrameParser, data: &[u8], chunk: usize) -> Vec<ParseEvent> {
    let mut out = Vec::new();
    for c in data.chunks(chunk.max(1)) {
        p.feed(c, &mut out);
    }
    p.finish();
    while let Some(e) = p.next_event() {
        out.push(e);
    }
    out
}

fn frames(ev: &[ParseEvent]) -> Vec<RawFrame> {
    ev.iter()
        .filter_map(|e| match e {
            ParseEvent::Frame { frame, .. } => Some(frame.clone()),
            _ => None,
        })
        .collect()
}

/// Every byte is in exactly one event, in order, without gaps.
fn assert_accounted(ev: &[ParseEvent], total: usize) {
    let mut at = 0u64;
    for e in ev {
        let (off, len) = match e {
            ParseEvent::Frame { frame, offset } => (*offset, frame.len()),
            ParseEvent::Error(err) => (err.offset, err.len),
        };
        assert_eq!(off, at, "gap or overlap before {e:?}");
        assert!(len > 0, "empty event {e:?}");
        at += len as u64;
    }
    assert_eq!(at, total as u64, "bytes not accounted for");
}

#[test]
fn clean_mixed_v1_v2_stream_in_any_chunking() {
    let mut data = Vec::new();
    let mut want = Vec::new();
    for i in 0..50u32 {
        let v = if i % 3 == 0 { Version::V1 } else { Version::V2 };
        let f = encode_frame(
            v,
            i as u8,
            1,
            1,
            &if i % 5 == 0 { heartbeat() } else { attitude(i) },
        );
        data.extend_from_slice(f.bytes());
        want.push(f);
    }
    for chunk in [1, 2, 7, 64, 10_000] {
        let mut p = FrameParser::new();
        let ev = all_events(&mut p, &data, chunk);
        assert_eq!(frames(&ev), want, "chunk {chunk}");
        assert_accounted(&ev, data.len());
        assert_eq!(p.stats().frames, 50);
        assert_eq!(p.stats().v1_frames, 17);
        assert_eq!(p.stats().parse_errors() + p.stats().crc_errors, 0);
    }
}

#[test]
fn each_kind_of_damage_is_counted_and_the_next_frame_survives() {
    let good = |i: u32| encode_frame(Version::V2, i as u8, 1, 1, &attitude(i));
    let mut data = Vec::new();
    let mut want = Vec::new();
    let push_good = |data: &mut Vec<u8>, want: &mut Vec<RawFrame>, i: u32| {
        let f = good(i);
        data.extend_from_slice(f.bytes());
        want.push(f);
    };
    push_good(&mut data, &mut want, 0);
    // 1. junk without start markers
    data.extend_from_slice(&[0x11, 0x22, 0x33, 0x44, 0x55]);
    push_good(&mut data, &mut want, 1);
    // 2. bad checksum: a full frame with one payload byte flipped
    let mut bad = good(2).bytes().to_vec();
    bad[12] ^= 0x40;
    data.extend_from_slice(&bad);
    push_good(&mut data, &mut want, 3);
    // 3. truncated frame: the first 15 bytes of a frame, then a valid frame
    data.extend_from_slice(&good(4).bytes()[..15]);
    push_good(&mut data, &mut want, 5);
    // 4. unknown message id (kept unverified): a v2 frame with msgid 60000
    let mut unk = good(6).bytes().to_vec();
    unk[7] = 0x60;
    unk[8] = 0xEA;
    unk[9] = 0x00;
    data.extend_from_slice(&unk);
    push_good(&mut data, &mut want, 7);
    // 5. wrong length with a valid checksum: HEARTBEAT (9 bytes) as MAVLink 1 with 5 bytes
    let mut hb1 = vec![0xFE, 5, 0, 1, 1, 0, 1, 2, 3, 4, 5];
    let c = morphwing_mavlink::crc::frame_crc(&hb1[1..], 50);
    hb1.extend_from_slice(&c.to_le_bytes());
    data.extend_from_slice(&hb1);
    push_good(&mut data, &mut want, 8);
    // 6. bad incompat flags
    data.extend_from_slice(&[0xFD, 9, 0x80, 0, 0]);
    push_good(&mut data, &mut want, 9);
    // 7. a valid frame hidden behind a false start marker whose announced length covers it
    data.extend_from_slice(&[0xFE, 40, 0, 1, 1, 30]);
    push_good(&mut data, &mut want, 10);
    // 8. truncated at the end of the stream
    data.extend_from_slice(&good(11).bytes()[..20]);

    for chunk in [1, 3, 100, 100_000] {
        let mut p = FrameParser::new();
        let ev = all_events(&mut p, &data, chunk);
        assert_accounted(&ev, data.len());
        let got = frames(&ev);
        let verified: Vec<_> = got
            .iter()
            .filter(|f| f.check() == FrameCheck::Verified)
            .cloned()
            .collect();
        assert_eq!(verified, want, "chunk {chunk}");
        let unknown: Vec<_> = got
            .iter()
            .filter(|f| f.check() == FrameCheck::UnknownMsgId)
            .collect();
        assert_eq!(unknown.len(), 1);
        assert_eq!(unknown[0].bytes(), &unk[..]);
        assert_eq!(unknown[0].msgid(), 60000);
        let s = p.stats();
        assert_eq!(s.crc_errors, 1, "{s:?}");
        assert_eq!(
            s.truncated, 3,
            "mid-stream, false start, end of stream: {s:?}"
        );
        assert_eq!(s.bad_length, 1, "{s:?}");
        assert_eq!(s.bad_incompat_flags, 1, "{s:?}");
        assert_eq!(s.unknown_msgid, 1);
        assert_eq!(
            s.junk_runs, 2,
            "plain junk and the bad-incompat bytes: {s:?}"
        );
        assert_eq!(
            s.frame_bytes
                + s.unknown_bytes
                + s.junk_bytes
                + s.crc_error_bytes
                + s.truncated_bytes
                + s.bad_length_bytes,
            data.len() as u64
        );
        // The checksum error names its frame.
        let crc = ev.iter().find_map(|e| match e {
            ParseEvent::Error(err) if matches!(err.kind, FrameErrorKind::CrcMismatch { .. }) => {
                Some(err.clone())
            }
            _ => None,
        });
        let crc = crc.unwrap();
        assert_eq!(crc.header.unwrap().msgid, 30);
        assert_eq!(crc.len, bad.len());
    }
}

#[test]
fn random_bytes_never_panic_and_valid_frames_between_them_survive() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    for round in 0..200 {
        let mut data = Vec::new();
        let mut want = Vec::new();
        for i in 0..20u32 {
            let n = rng.random_range(0..60);
            let mut junk = vec![0u8; n];
            rng.fill_bytes(&mut junk);
            // Start markers in the junk make it hard.
            for b in junk.iter_mut() {
                if rng.random_ratio(1, 8) {
                    *b = if rng.random_bool(0.5) { 0xFD } else { 0xFE };
                }
            }
            data.extend_from_slice(&junk);
            let v = if rng.random_bool(0.3) {
                Version::V1
            } else {
                Version::V2
            };
            let f = encode_frame(v, i as u8, 1, 1, &attitude(i + round));
            data.extend_from_slice(f.bytes());
            want.push(f);
        }
        let chunk = rng.random_range(1..300);
        let mut p = FrameParser::new();
        let ev = all_events(&mut p, &data, chunk);
        assert_accounted(&ev, data.len());
        let got: Vec<_> = frames(&ev)
            .into_iter()
            .filter(|f| f.check() == FrameCheck::Verified)
            .collect();
        // Junk may, with probability ~2^-16 per candidate, form a valid frame; those are extra.
        let mut it = got.iter();
        for w in &want {
            assert!(it.any(|g| g == w), "round {round}: frame {w:?} lost");
        }
    }
    // Pure noise.
    let mut noise = vec![0u8; 200_000];
    rng.fill_bytes(&mut noise);
    let mut p = FrameParser::new();
    let ev = all_events(&mut p, &noise, 4096);
    assert_accounted(&ev, noise.len());
    // Noise is noise: hardly any of it passes as a frame (an unknown-id candidate needs a start
    // marker right after it; a verified one a 16-bit checksum match).
    let s = p.stats();
    assert!(s.unknown_msgid < 20, "{s:?}");
    assert!(s.frames < 3, "{s:?}");
}

#[test]
fn from_bytes_round_trip_with_signature() {
    let key = morphwing_mavlink::SigningKey::from_passphrase("k");
    let mut s = morphwing_mavlink::Signer::new(key, 1, 1_700_000_000_000_000_000);
    let f = s.sign(&encode_frame(Version::V2, 1, 2, 3, &attitude(9)));
    let mut p = FrameParser::new();
    let ev = all_events(&mut p, f.bytes(), 5);
    assert_eq!(frames(&ev), vec![f.clone()]);
    assert!(frames(&ev)[0].is_signed());
}
