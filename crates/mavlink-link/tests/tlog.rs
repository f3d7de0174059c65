//! tlog reading and writing: byte-exact round trip, damage reported with offsets, nothing valid
//! lost.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use morphwing_mavlink::MavMessage;
use morphwing_mavlink::ardupilotmega::*;
use morphwing_mavlink::frame::{Version, encode_frame};
use morphwing_mavlink::tlog::{TlogError, TlogErrorKind, TlogReader, TlogWriter};

fn fixture(name: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/fixtures")
        .join(name);
    assert!(
        p.exists(),
        "fixture {} is missing: the tests need ../shared/fixtures beside the repository",
        p.display()
    );
    p
}

fn sample(n: u32) -> (Vec<u8>, Vec<(u64, Vec<u8>)>) {
    let mut w = TlogWriter::new(Vec::new());
    let mut recs = Vec::new();
    for i in 0..n {
        let msg = MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: i,
            roll: i as f32,
            ..Default::default()
        });
        let f = encode_frame(
            if i % 4 == 0 { Version::V1 } else { Version::V2 },
            i as u8,
            1,
            1,
            &msg,
        );
        // MAVProxy-style link bits in the low 2 bits.
        let ts = 1_700_000_000_000_000 + 20_000 * i as u64 + (i as u64 % 4);
        w.write_frame(ts, f.bytes()).unwrap();
        recs.push((ts, f.bytes().to_vec()));
    }
    (w.finish().unwrap(), recs)
}

#[test]
fn write_read_round_trip_is_byte_exact() {
    let (bytes, recs) = sample(500);
    let r = TlogReader::new(&bytes[..], Path::new("mem.tlog"));
    let mut w = TlogWriter::new(Vec::new());
    let mut n = 0;
    for (rec, (ts, fb)) in r.zip(recs.iter()) {
        let rec = rec.unwrap();
        assert_eq!(rec.timestamp_us, *ts);
        assert_eq!(rec.mavproxy_link_bits(), (ts % 4) as u8);
        assert_eq!(rec.frame.bytes(), &fb[..]);
        w.write_record(&rec).unwrap();
        n += 1;
    }
    assert_eq!(n, 500);
    assert_eq!(w.finish().unwrap(), bytes);
}

#[test]
fn junk_between_records_is_reported_with_its_offset_and_reading_goes_on() {
    let (clean, recs) = sample(30);
    let rec_len = |i: usize| 8 + recs[i].1.len();
    let cut1: usize = (0..10).map(rec_len).sum();
    let cut2: usize = (0..20).map(rec_len).sum();
    let mut damaged = clean[..cut1].to_vec();
    let junk1 = [
        0xFDu8, 0x01, 0x02, 0xFE, 0x33, 0x00, 0x00, 0x00, 0x00, 0x00, 0x11,
    ];
    damaged.extend_from_slice(&junk1);
    damaged.extend_from_slice(&clean[cut1..cut2]);
    // A damaged record: checksum byte flipped.
    let bad_at = damaged.len();
    let mut bad = clean[cut2..cut2 + rec_len(20)].to_vec();
    let n = bad.len();
    bad[n - 1] ^= 0x5A;
    damaged.extend_from_slice(&bad);
    damaged.extend_from_slice(&clean[cut2 + rec_len(20)..]);
    // The last record cut in half.
    let cut_at = damaged.len() - recs[29].1.len() / 2;
    damaged.truncate(cut_at);
    let last_rec_at = cut_at - (8 + recs[29].1.len() - recs[29].1.len() / 2);

    let mut r = TlogReader::new(&damaged[..], Path::new("flight.tlog"));
    let mut got = Vec::new();
    let mut errors = Vec::new();
    for item in &mut r {
        match item {
            Ok(rec) => got.push(rec.frame.bytes().to_vec()),
            Err(e) => errors.push(e),
        }
    }
    let want: Vec<_> = recs
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != 20 && *i != 29)
        .map(|(_, r)| r.1.clone())
        .collect();
    assert_eq!(got, want);
    assert_eq!(errors.len(), 3, "{errors:?}");
    let info: Vec<_> = errors
        .iter()
        .map(|e| match e {
            TlogError::Damaged {
                offset, len, kind, ..
            } => (*offset, *len, *kind),
            other => panic!("{other}"),
        })
        .collect();
    assert_eq!(
        info[0],
        (cut1 as u64, junk1.len() as u64, TlogErrorKind::NotARecord)
    );
    assert_eq!(
        info[1],
        (bad_at as u64, bad.len() as u64, TlogErrorKind::NotARecord)
    );
    assert_eq!(info[2].0, last_rec_at as u64);
    assert_eq!(info[2].2, TlogErrorKind::TruncatedRecord);
    let msg = errors[0].to_string();
    assert!(
        msg.contains("flight.tlog") && msg.contains(&format!("byte offset {cut1}")),
        "{msg}"
    );
    let s = r.stats();
    assert_eq!(
        s.records * 8 + s.frame_bytes + s.damaged_bytes,
        damaged.len() as u64
    );
}

#[test]
fn fixture_every_byte_accounted_and_counts_by_message() {
    let path = fixture("tlog/uavlogviewer_vtol.tlog");
    let size = std::fs::metadata(&path).unwrap().len();
    let mut r = TlogReader::open(&path).unwrap();
    let mut counts: BTreeMap<u32, u64> = BTreeMap::new();
    let mut decoded = 0u64;
    let mut w = TlogWriter::new(Vec::new());
    for rec in &mut r {
        let rec = rec.unwrap_or_else(|e| panic!("fixture damaged? {e}"));
        *counts.entry(rec.frame.msgid()).or_default() += 1;
        if rec.frame.decode().is_ok() {
            decoded += 1;
        }
        w.write_record(&rec).unwrap();
    }
    let s = r.stats().clone();
    assert_eq!(s.records * 8 + s.frame_bytes, size, "{s:?}");
    assert_eq!(s.damaged, 0);
    // pymavlink reads 23894 messages of 41 types from this file (tests/mavlink checks the
    // per-type counts against pymavlink itself).
    assert_eq!(counts.get(&0), Some(&199)); // HEARTBEAT
    assert_eq!(counts.get(&30), Some(&888)); // ATTITUDE
    assert!(decoded > 20_000);
    assert_eq!(
        w.finish().unwrap(),
        std::fs::read(&path).unwrap(),
        "round trip not byte-exact"
    );
}
