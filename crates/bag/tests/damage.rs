//! Bad input: truncation at every offset, garbage in chunks, missing summary, unknown compression;
//! and recovery of each. The reader never panics, yields every message that lies before the
//! damage, reports the damage with file and offset, and `recover` produces an intact bag.
mod common;
use common::*;
use morphwing_bag::{BagReader, WriterOptions, recover};
use std::path::Path;

/// End offsets of the chunk records of a file written by us, with their message counts.
fn chunk_ends(path: &Path) -> Vec<(u64, usize)> {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut v: Vec<(u64, usize)> = summary
        .chunk_indexes
        .iter()
        .map(|c| {
            // Count messages in the chunk from its message index records.
            let n = summary
                .read_message_indexes(&bytes, c)
                .unwrap()
                .values()
                .map(|v| v.len())
                .sum();
            (c.chunk_start_offset + c.chunk_length, n)
        })
        .collect();
    v.sort();
    v
}

#[test]
fn truncation_at_every_offset() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("tr");
    let sent = small_bag(
        &dir,
        12,
        WriterOptions {
            chunk_size: 1,
            ..Default::default()
        },
    );
    let file = dir.join("tr_0.mcap");
    let bytes = std::fs::read(&file).unwrap();
    let ends = chunk_ends(&file);
    assert_eq!(ends.len(), 12, "one message per chunk");
    let cut_dir = d.path().join("cut");
    std::fs::create_dir(&cut_dir).unwrap();
    let cut_file = cut_dir.join("tr_0.mcap");
    let mut checked = 0;
    for cut in 0..bytes.len() {
        std::fs::write(&cut_file, &bytes[..cut]).unwrap();
        let expect: usize = ends
            .iter()
            .filter(|(e, _)| *e <= cut as u64)
            .map(|(_, n)| n)
            .sum();
        match BagReader::open(&cut_file) {
            Err(e) => {
                assert!(cut < 40, "open failed at cut {cut}: {e}");
                assert!(e.to_string().contains("tr_0.mcap"), "{e}");
            }
            Ok(r) => {
                let (got, errs) = read_all(&r);
                assert_eq!(got.len(), expect, "cut {cut}: every message before the cut");
                assert_eq!(got[..], sent[..expect], "cut {cut}");
                if cut < bytes.len() {
                    assert!(
                        !errs.is_empty() || !r.files()[0].indexed,
                        "cut {cut}: damage reported"
                    );
                    for e in &errs {
                        assert!(
                            e.contains("tr_0.mcap") && e.contains("byte"),
                            "cut {cut}: {e}"
                        );
                    }
                }
            }
        }
        checked += 1;
    }
    assert_eq!(checked, bytes.len());
}

#[test]
fn recovery_at_many_offsets() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("rc");
    let sent = small_bag(
        &dir,
        12,
        WriterOptions {
            chunk_size: 1,
            ..Default::default()
        },
    );
    let file = dir.join("rc_0.mcap");
    let bytes = std::fs::read(&file).unwrap();
    let ends = chunk_ends(&file);
    let data_end = ends.last().unwrap().0 as usize;
    for cut in (60..bytes.len())
        .step_by(7)
        .chain([data_end, data_end + 1, bytes.len() - 1])
    {
        let bag = d.path().join(format!("cut{cut}"));
        std::fs::create_dir(&bag).unwrap();
        std::fs::write(bag.join("rc_0.mcap"), &bytes[..cut]).unwrap();
        let expect: usize = ends
            .iter()
            .filter(|(e, _)| *e <= cut as u64)
            .map(|(_, n)| n)
            .sum();
        let rep = recover(&bag).unwrap_or_else(|e| panic!("cut {cut}: {e}"));
        assert_eq!(rep.messages as usize, expect, "cut {cut}");
        let r = BagReader::open(&bag).unwrap();
        assert!(!r.needs_recovery(), "cut {cut}: {:?}", r.problems());
        assert!(r.files()[0].indexed);
        let (got, errs) = read_all(&r);
        assert!(errs.is_empty(), "cut {cut}: {errs:?}");
        assert_eq!(got[..], sent[..expect], "cut {cut}");
        let md = r.metadata_yaml().unwrap();
        assert_eq!(md.message_count as usize, expect);
        // The mcap crate agrees.
        let b = std::fs::read(bag.join("rc_0.mcap")).unwrap();
        let n = mcap::MessageStream::new(&b).unwrap().count();
        assert_eq!(n, expect, "cut {cut}");
        std::fs::remove_dir_all(&bag).unwrap();
    }
}

#[test]
fn garbage_in_a_chunk_and_unknown_compression() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("gb");
    let sent = small_bag(
        &dir,
        12,
        WriterOptions {
            chunk_size: 1,
            ..Default::default()
        },
    );
    let file = dir.join("gb_0.mcap");
    let ends = chunk_ends(&file);
    let mut bytes = std::fs::read(&file).unwrap();
    // Garbage in the payload of the sixth chunk (its last bytes: CRC mismatch).
    let p = ends[5].0 as usize - 10;
    for b in &mut bytes[p..p + 8] {
        *b ^= 0xff;
    }
    std::fs::write(&file, &bytes).unwrap();
    let r = BagReader::open(&dir).unwrap();
    let (got, errs) = read_all(&r);
    assert_eq!(errs.len(), 1, "{errs:?}");
    assert!(
        errs[0].contains("CRC") && errs[0].contains("gb_0.mcap"),
        "{}",
        errs[0]
    );
    assert_eq!(got.len(), 11, "everything but the damaged chunk");
    assert_eq!(got[..5], sent[..5]);
    assert_eq!(got[5..], sent[6..]);
    let rep = recover(&dir).unwrap();
    assert_eq!(
        rep.files[0].action,
        morphwing_bag::recover::RecoveryAction::Rewritten
    );
    assert!(rep.files[0].backup.as_ref().unwrap().exists());
    let r = BagReader::open(&dir).unwrap();
    assert!(!r.needs_recovery(), "{:?}", r.problems());
    assert_eq!(read_all(&r), (got, vec![]));

    // Unknown compression: rename the compression of chunk 3 ("" -> "xz" is not possible in
    // place, so write a chunk with lz4 and rename it to "lz5").
    let dir = d.path().join("uc");
    let sent = small_bag(
        &dir,
        6,
        WriterOptions {
            chunk_size: 1,
            compression: morphwing_bag::Compression::Lz4,
            ..Default::default()
        },
    );
    let file = dir.join("uc_0.mcap");
    let mut bytes = std::fs::read(&file).unwrap();
    let ends = chunk_ends(&file);
    let at = bytes[ends[1].0 as usize..]
        .windows(3)
        .position(|w| w == b"lz4")
        .unwrap()
        + ends[1].0 as usize;
    bytes[at + 2] = b'5';
    std::fs::write(&file, &bytes).unwrap();
    let r = BagReader::open(&dir).unwrap();
    let (got, errs) = read_all(&r);
    assert_eq!(got.len(), 5);
    assert_eq!(got[..2], sent[..2]);
    assert_eq!(errs.len(), 1);
    assert!(
        errs[0].contains("unsupported compression \"lz5\""),
        "{}",
        errs[0]
    );
}

#[test]
fn garbage_between_records_resyncs_and_missing_summary_scans() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("rs");
    let sent = small_bag(
        &dir,
        12,
        WriterOptions {
            chunk_size: 1,
            ..Default::default()
        },
    );
    let file = dir.join("rs_0.mcap");
    let ends = chunk_ends(&file);
    let bytes = std::fs::read(&file).unwrap();
    // Insert 100 bytes of junk after chunk 6 (and its message index) and drop the summary.
    let cut = ends[5].0 as usize;
    // The message index follows the chunk: find the next chunk start.
    let next = ends[6].0 as usize - (ends[6].0 - ends[5].0) as usize;
    let _ = next;
    let idx_end = {
        let mut p = cut;
        while bytes[p] == 0x07 {
            let len = u64::from_le_bytes(bytes[p + 1..p + 9].try_into().unwrap()) as usize;
            p += 9 + len;
        }
        p
    };
    let data_end = ends.last().unwrap().0 as usize;
    let mut out = bytes[..idx_end].to_vec();
    out.extend(std::iter::repeat_n(0x42u8, 100));
    out.extend_from_slice(&bytes[idx_end..data_end]);
    std::fs::write(&file, &out).unwrap();
    let r = BagReader::open(&dir).unwrap();
    assert!(!r.files()[0].indexed);
    let (got, errs) = read_all(&r);
    assert_eq!(got, sent, "all messages survive junk between records");
    assert!(
        errs.iter()
            .any(|e| e.contains(&format!("byte {idx_end}")) && e.contains("skipped")),
        "{errs:?}"
    );
    let rep = recover(&dir).unwrap();
    assert_eq!(rep.messages, 12);
    let r = BagReader::open(&dir).unwrap();
    assert!(!r.needs_recovery());
    assert_eq!(read_all(&r).0, sent);
}

#[test]
fn never_panics_on_random_corruption() {
    fuzz(morphwing_bag::Compression::Zstd { level: 1 }, 7);
    fuzz(morphwing_bag::Compression::None, 8);
}

fn fuzz(compression: morphwing_bag::Compression, seed: u64) {
    use rand::{Rng, SeedableRng};
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("fz");
    small_bag(
        &dir,
        20,
        WriterOptions {
            chunk_size: 200,
            compression,
            ..Default::default()
        },
    );
    let file = dir.join("fz_0.mcap");
    let orig = std::fs::read(&file).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    // MORPHWING_FUZZ_ITERS raises the count for a longer run.
    let iters: usize = std::env::var("MORPHWING_FUZZ_ITERS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300);
    for _ in 0..iters {
        let mut b = orig.clone();
        for _ in 0..rng.random_range(1..6) {
            let i = rng.random_range(0..b.len());
            b[i] = rng.random();
        }
        std::fs::write(&file, &b).unwrap();
        if let Ok(r) = BagReader::open(&dir) {
            let _ = read_all(&r);
            let _ = morphwing_bag::BagInfo::from_reader(&r).to_text();
        }
        // Every 10th damaged bag is recovered (in a copy): afterwards it must read cleanly, with no
        // more messages than were sent.
        if rng.random_range(0..10) == 0 {
            let rdir = d.path().join("fzr");
            let _ = std::fs::remove_dir_all(&rdir);
            std::fs::create_dir(&rdir).unwrap();
            std::fs::write(rdir.join("fz_0.mcap"), &b).unwrap();
            if recover(&rdir).is_ok() {
                let r = BagReader::open(&rdir).unwrap();
                let (got, errs) = read_all(&r);
                assert!(errs.is_empty(), "after recovery: {errs:?}");
                assert!(!r.needs_recovery(), "after recovery: {:?}", r.problems());
                assert!(got.len() <= 20);
            }
        }
    }
}

/// A bag of one chunk of 60 messages (no compression or zstd), its bytes, the chunk offset.
fn one_chunk_bag(dir: &Path, compression: morphwing_bag::Compression) -> (Vec<Msg>, Vec<u8>, u64) {
    let sent = small_bag(
        dir,
        60,
        WriterOptions {
            compression,
            ..Default::default()
        },
    );
    let file = dir.join(format!(
        "{}_0.mcap",
        dir.file_name().unwrap().to_string_lossy()
    ));
    let bytes = std::fs::read(&file).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.chunk_indexes.len(), 1);
    (sent, bytes, summary.chunk_indexes[0].chunk_start_offset)
}

#[test]
fn torn_chunk_keeps_its_complete_messages() {
    let d = tempfile::tempdir().unwrap();
    let (sent, bytes, chunk_at) =
        one_chunk_bag(&d.path().join("tc"), morphwing_bag::Compression::None);
    // Each message record: 9 + 22 + CDR (4 + 4 + len + 1).
    let rec_len = |m: &Msg| 9 + 22 + m.2.len() as u64;
    let records_at = chunk_at + 9 + 8 + 8 + 8 + 4 + 4 + 8;
    for cut_msgs in [0usize, 1, 17, 59] {
        let end_of: u64 = records_at + sent[..cut_msgs].iter().map(rec_len).sum::<u64>();
        for extra in [0u64, 5] {
            let cut = (end_of + extra) as usize;
            let bag = d.path().join(format!("c{cut}"));
            std::fs::create_dir(&bag).unwrap();
            std::fs::write(bag.join("tc_0.mcap"), &bytes[..cut]).unwrap();
            let r = BagReader::open(&bag).unwrap();
            let (got, errs) = read_all(&r);
            assert_eq!(
                got[..],
                sent[..cut_msgs],
                "cut after {cut_msgs} messages + {extra} bytes"
            );
            assert_eq!(errs.len(), 1);
            if cut_msgs > 0 {
                assert!(
                    errs[0].contains(&format!("{cut_msgs} complete messages salvaged")),
                    "{}",
                    errs[0]
                );
            }
            let rep = recover(&bag).unwrap();
            assert_eq!(rep.messages as usize, cut_msgs);
            let r = BagReader::open(&bag).unwrap();
            assert!(!r.needs_recovery(), "{:?}", r.problems());
            assert_eq!(read_all(&r), (sent[..cut_msgs].to_vec(), vec![]));
            let b = std::fs::read(bag.join("tc_0.mcap")).unwrap();
            assert_eq!(
                mcap::MessageStream::new(&b).unwrap().count(),
                cut_msgs,
                "mcap crate agrees"
            );
        }
    }
}

#[test]
fn torn_zstd_chunk_and_placeholder_length_chunk() {
    let d = tempfile::tempdir().unwrap();
    // ~600 KiB of varied messages in one zstd chunk: several zstd blocks.
    let dir = d.path().join("tz");
    let mut w = morphwing_bag::BagWriter::create(
        &dir,
        WriterOptions {
            compression: morphwing_bag::Compression::Zstd { level: 1 },
            ..Default::default()
        },
    )
    .unwrap();
    w.add_topic(string_topic("/a")).unwrap();
    let mut sent = Vec::new();
    let mut x: u64 = 12345;
    for i in 0..3000u64 {
        let s: String = (0..150)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (b'a' + (x % 26) as u8) as char
            })
            .collect();
        let data = string_cdr(&s);
        w.write("/a", i, i, &data).unwrap();
        sent.push(("/a".to_string(), i, data));
    }
    w.close().unwrap();
    let bytes = std::fs::read(dir.join("tz_0.mcap")).unwrap();
    let chunk_end = {
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        (summary.chunk_indexes[0].chunk_start_offset + summary.chunk_indexes[0].chunk_length)
            as usize
    };
    // Cut 30 bytes before the chunk ends: a zstd frame cut short keeps what decodes.
    let bag = d.path().join("z1");
    std::fs::create_dir(&bag).unwrap();
    std::fs::write(bag.join("tz_0.mcap"), &bytes[..chunk_end - 30]).unwrap();
    let (got, errs) = read_all(&BagReader::open(&bag).unwrap());
    assert!(
        got.len() > sent.len() / 2 && got.len() < sent.len(),
        "{} of {} salvaged",
        got.len(),
        sent.len()
    );
    assert!(got[..] == sent[..got.len()], "a prefix, in order");
    assert_eq!(errs.len(), 1);
    recover(&bag).unwrap();
    assert_eq!(read_all(&BagReader::open(&bag).unwrap()).0, got);

    // A streaming writer's placeholder chunk (as the Rust mcap crate writes before it patches
    // the lengths): record length and sizes all ones, data cut short.
    let (sent, mut bytes, chunk_at2) =
        one_chunk_bag(&d.path().join("tp"), morphwing_bag::Compression::None);
    let c = chunk_at2 as usize;
    bytes[c + 1..c + 9].copy_from_slice(&u64::MAX.to_le_bytes());
    bytes[c + 9 + 16..c + 9 + 24].copy_from_slice(&u64::MAX.to_le_bytes()); // uncompressed_size
    bytes[c + 9 + 24..c + 9 + 28].copy_from_slice(&u32::MAX.to_le_bytes()); // crc
    bytes[c + 9 + 32..c + 9 + 40].copy_from_slice(&u64::MAX.to_le_bytes()); // records length
    let records_at = c + 9 + 40;
    let n = 25;
    let cut = records_at + sent[..n].iter().map(|m| 9 + 22 + m.2.len()).sum::<usize>() + 3;
    let bag = d.path().join("p1");
    std::fs::create_dir(&bag).unwrap();
    std::fs::write(bag.join("tp_0.mcap"), &bytes[..cut]).unwrap();
    let (got, errs) = read_all(&BagReader::open(&bag).unwrap());
    assert_eq!(got[..], sent[..n]);
    assert!(
        errs[0].contains("25 complete messages salvaged"),
        "{}",
        errs[0]
    );
    let rep = recover(&bag).unwrap();
    assert_eq!(rep.messages, 25);
    assert_eq!(
        read_all(&BagReader::open(&bag).unwrap()),
        (sent[..n].to_vec(), vec![])
    );
}
