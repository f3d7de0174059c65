//! Writer -> reader round trips, splits, ordering across overlapping files, QoS and metadata,
//! and a cross-check with the `mcap` crate's reader.
mod common;
use common::*;
use morphwing_bag::{
    BagMetadata, BagReader, BagWriter, Compression, MessageFilter, TopicInfo, WriterOptions,
};
use std::time::Duration;

#[test]
fn round_trip_all_compressions() {
    for c in [
        Compression::None,
        Compression::Zstd { level: 1 },
        Compression::Zstd { level: -5 },
        Compression::Lz4,
    ] {
        let d = tempfile::tempdir().unwrap();
        let dir = d.path().join("rt");
        let sent = small_bag(
            &dir,
            50,
            WriterOptions {
                compression: c,
                chunk_size: 1000,
                ..Default::default()
            },
        );
        let r = BagReader::open(&dir).unwrap();
        assert!(!r.needs_recovery(), "{c:?}: {:?}", r.problems());
        let (got, errs) = read_all(&r);
        assert!(errs.is_empty(), "{errs:?}");
        assert_eq!(got, sent, "{c:?}");
        assert_eq!(r.message_count(), 50);
        let a = r.topic("/a").unwrap();
        assert_eq!(a.message_count, 33);
        assert_eq!(a.offered_qos_profiles, vec![sensor_qos()]);
        assert_eq!(a.schema.as_ref().unwrap().text, "string data\n");
        assert!(
            dir.join("rt_0.mcap").is_file(),
            "file named after the directory"
        );
        let f = r.files();
        let want = match c {
            Compression::None => "",
            Compression::Zstd { .. } => "zstd",
            Compression::Lz4 => "lz4",
        };
        assert!(
            f[0].compressions.iter().all(|x| x == want),
            "{:?}",
            f[0].compressions
        );
    }
}

#[test]
fn metadata_yaml_and_rosbag2_record() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("md");
    let mut opts = WriterOptions::default();
    opts.custom_data.insert("vehicle".into(), "glider-2".into());
    let sent = small_bag(&dir, 10, opts);
    let md = BagMetadata::from_metadata_yaml(
        &std::fs::read_to_string(dir.join("metadata.yaml")).unwrap(),
    )
    .unwrap();
    assert_eq!(md.version, 9);
    assert_eq!(md.storage_identifier, "mcap");
    assert_eq!(md.message_count, 10);
    assert_eq!(md.relative_file_paths, vec!["md_0.mcap"]);
    assert_eq!(md.starting_time_ns, sent[0].1 as i64);
    assert_eq!(md.duration_ns, (sent[9].1 - sent[0].1) as i64);
    assert_eq!(md.files[0].message_count, 10);
    let want = std::env::var("ROS_DISTRO")
        .ok()
        .filter(|d| !d.is_empty())
        .unwrap_or_else(|| "jazzy".into());
    assert_eq!(md.ros_distro, want, "$ROS_DISTRO, else jazzy");
    assert_eq!(
        md.custom_data.get("vehicle").map(String::as_str),
        Some("glider-2")
    );
    let names: Vec<_> = md
        .topics_with_message_count
        .iter()
        .map(|t| (t.topic_metadata.name.clone(), t.message_count))
        .collect();
    assert_eq!(names, vec![("/a".to_string(), 6), ("/b".to_string(), 4)]);
    let r = BagReader::open(&dir).unwrap();
    let rec = r.rosbag2_record().unwrap();
    assert_eq!(rec, md, "the last rosbag2 record equals metadata.yaml");
}

#[test]
fn splits_by_size_and_duration_and_explicit() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("sp");
    let sent = small_bag(
        &dir,
        200,
        WriterOptions {
            chunk_size: 2000,
            max_bag_size: Some(4096),
            ..Default::default()
        },
    );
    let r = BagReader::open(&dir).unwrap();
    assert!(r.files().len() >= 3, "{} files", r.files().len());
    let md = r.metadata_yaml().unwrap();
    assert_eq!(md.relative_file_paths.len(), r.files().len());
    assert_eq!(md.files.iter().map(|f| f.message_count).sum::<u64>(), 200);
    for (i, p) in md.relative_file_paths.iter().enumerate() {
        assert_eq!(p, &format!("sp_{i}.mcap"));
    }
    assert_eq!(read_all(&r).0, sent);

    let dir = d.path().join("dur");
    let mut w = BagWriter::create(
        &dir,
        WriterOptions {
            max_bag_duration: Some(Duration::from_secs(1)),
            ..Default::default()
        },
    )
    .unwrap();
    w.add_topic(string_topic("/a")).unwrap();
    for i in 0..50u64 {
        w.write("/a", i * 100_000_000, 0, &string_cdr("x")).unwrap();
    }
    w.split().unwrap();
    w.write("/a", 6_000_000_000, 0, &string_cdr("y")).unwrap();
    let s = w.close().unwrap();
    // 5 s of data split every > 1 s: files of 11 messages (0..1.0 s inclusive), plus the explicit one.
    assert_eq!(s.files.len(), 6, "{:?}", s.metadata.files);
    let r = BagReader::open(&dir).unwrap();
    assert_eq!(r.message_count(), 51);
    assert_eq!(r.topic("/a").unwrap().message_count, 51);
}

#[test]
fn overlapping_files_merge_in_time_order() {
    // Messages written out of order across an explicit split: the second file starts before the
    // first ends (rosbag2 #857).
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("ov");
    let mut w = BagWriter::create(
        &dir,
        WriterOptions {
            chunk_size: 300,
            ..Default::default()
        },
    )
    .unwrap();
    w.add_topic(string_topic("/a")).unwrap();
    let times_a = [10u64, 30, 50, 70, 90];
    let times_b = [20u64, 40, 60, 80, 100, 5];
    for t in times_a {
        w.write("/a", t, t, &string_cdr(&t.to_string())).unwrap();
    }
    w.split().unwrap();
    for t in times_b {
        w.write("/a", t, t, &string_cdr(&t.to_string())).unwrap();
    }
    w.close().unwrap();
    let r = BagReader::open(&dir).unwrap();
    let (got, errs) = read_all(&r);
    assert!(errs.is_empty());
    let ts: Vec<u64> = got.iter().map(|m| m.1).collect();
    let mut want: Vec<u64> = times_a.iter().chain(times_b.iter()).copied().collect();
    want.sort();
    assert_eq!(ts, want);
    // Filters.
    let f = MessageFilter {
        start_time: Some(40),
        end_time: Some(80),
        ..Default::default()
    };
    let ts: Vec<u64> = r.messages(&f).map(|m| m.unwrap().log_time).collect();
    assert_eq!(ts, vec![40, 50, 60, 70, 80]);
}

#[test]
fn topic_filter_and_late_topics() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("tf");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).unwrap();
    w.add_topic(string_topic("/a")).unwrap();
    w.write("/a", 1, 1, &string_cdr("a1")).unwrap();
    w.add_topic(string_topic("/late")).unwrap();
    w.write("/late", 2, 2, &string_cdr("l1")).unwrap();
    w.write("/a", 3, 3, &string_cdr("a2")).unwrap();
    w.add_topic(TopicInfo::new("/empty", "pkg/msg/Unknown", None))
        .unwrap();
    assert!(w.write("/nope", 4, 4, &[]).is_err());
    w.close().unwrap();
    let r = BagReader::open(&dir).unwrap();
    let ts: Vec<u64> = r
        .messages(&MessageFilter::topics(["/late"]))
        .map(|m| m.unwrap().log_time)
        .collect();
    assert_eq!(ts, vec![2]);
    let e = r.topic("/empty").unwrap();
    assert_eq!(e.message_count, 0);
    assert_eq!(
        e.schema.as_ref().unwrap().encoding,
        "",
        "rosbag2's empty schema"
    );
    let md = r.metadata_yaml().unwrap();
    assert_eq!(md.topics_with_message_count.len(), 3);
}

#[test]
fn mcap_crate_reads_our_files() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("mc");
    let sent = small_bag(
        &dir,
        30,
        WriterOptions {
            compression: Compression::Zstd { level: 1 },
            chunk_size: 500,
            ..Default::default()
        },
    );
    let bytes = std::fs::read(dir.join("mc_0.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.stats.as_ref().unwrap().message_count, 30);
    assert!(!summary.chunk_indexes.is_empty());
    let got: Vec<(String, u64, Vec<u8>)> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.data.to_vec())
        })
        .collect();
    assert_eq!(got, sent);
    // The channel metadata is Jazzy's QoS text and the profile is ros2.
    let ch = summary.channels.values().next().unwrap();
    assert!(
        ch.metadata["offered_qos_profiles"]
            .starts_with("- history: keep_last\n  depth: 5\n  reliability: best_effort\n")
    );
    assert!(ch.metadata.contains_key("topic_type_hash"));
}

#[test]
fn flush_interval_puts_data_on_disk() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("fl");
    let mut w = BagWriter::create(
        &dir,
        WriterOptions {
            flush_interval: Duration::from_millis(100),
            ..Default::default()
        },
    )
    .unwrap();
    w.add_topic(string_topic("/a")).unwrap();
    w.write("/a", 1, 1, &string_cdr("first")).unwrap();
    let f = dir.join("fl_0.mcap");
    let before = std::fs::metadata(&f).unwrap().len();
    std::thread::sleep(Duration::from_millis(90));
    w.flush_if_due().unwrap();
    let after = std::fs::metadata(&f).unwrap().len();
    assert!(
        after > before,
        "a message older than 0.8 x flush interval was written ({before} -> {after})"
    );
    // A reader sees it while the writer is still open (file without summary: scanned).
    let r = BagReader::open(&dir).unwrap();
    assert!(r.needs_recovery());
    let (got, errs) = read_all(&r);
    assert_eq!(got.len(), 1);
    assert_eq!(
        errs.len(),
        1,
        "the missing summary is reported after the messages"
    );
    drop(w);
}

#[test]
fn refuses_non_empty_directory_and_bad_options() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("x"), "x").unwrap();
    assert!(BagWriter::create(d.path(), WriterOptions::default()).is_err());
    let e = BagWriter::create(
        d.path().join("n"),
        WriterOptions {
            max_bag_size: Some(10),
            ..Default::default()
        },
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("max_bag_size"), "{e}");
}

#[test]
fn threaded_writer_keeps_the_flush_deadline_and_all_messages() {
    use morphwing_bag::ThreadedWriter;
    use std::sync::Arc;
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("th");
    let interval = Duration::from_millis(200);
    let w = BagWriter::create(
        &dir,
        WriterOptions {
            flush_interval: interval,
            ..Default::default()
        },
    )
    .unwrap();
    let tw = Arc::new(ThreadedWriter::spawn(w, 1024, interval));
    tw.add_topic(string_topic("/a")).unwrap();
    tw.add_topic(string_topic("/b")).unwrap();
    let topic_a: Arc<str> = Arc::from("/a");
    let topic_b: Arc<str> = Arc::from("/b");
    let hs: Vec<_> = [(topic_a, 0u64), (topic_b, 1u64)]
        .into_iter()
        .map(|(t, k)| {
            let tw = tw.clone();
            std::thread::spawn(move || {
                for i in 0..5000u64 {
                    tw.write(t.clone(), i * 2 + k, i, string_cdr(&i.to_string()))
                        .unwrap();
                }
            })
        })
        .collect();
    for h in hs {
        h.join().unwrap();
    }
    // No explicit flush: the writer thread's timer writes the pending chunk within the interval.
    let f = dir.join("th_0.mcap");
    std::thread::sleep(interval + Duration::from_millis(150));
    let r = BagReader::open(&dir).unwrap();
    assert_eq!(
        r.message_count(),
        10_000,
        "all messages on disk after one flush interval ({} bytes)",
        std::fs::metadata(&f).unwrap().len()
    );
    let tw = Arc::try_unwrap(tw).ok().unwrap();
    assert!(tw.last_error().is_none());
    let s = tw.close().unwrap();
    assert_eq!(s.metadata.message_count, 10_000);
    let r = BagReader::open(&dir).unwrap();
    let ts: Vec<u64> = r
        .messages(&MessageFilter::all())
        .map(|m| m.unwrap().log_time)
        .collect();
    assert_eq!(ts, (0..10_000).collect::<Vec<u64>>());
}

#[test]
fn chunks_closed_by_size_are_synced_within_the_flush_interval() {
    // At a rate where chunks fill before the flush deadline, the data still gets fdatasync'ed
    // every flush interval (power-loss bound), not only at close.
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("sy");
    let mut w = BagWriter::create(
        &dir,
        WriterOptions {
            flush_interval: Duration::from_millis(200),
            chunk_size: 512,
            ..Default::default()
        },
    )
    .unwrap();
    w.add_topic(string_topic("/a")).unwrap();
    let t0 = std::time::Instant::now();
    let mut i = 0u64;
    while t0.elapsed() < Duration::from_millis(1000) {
        w.write("/a", i, i, &string_cdr(&"x".repeat(100))).unwrap();
        i += 1;
        std::thread::sleep(Duration::from_millis(5));
    }
    let st = w.stats();
    assert!(st.chunks > 20, "chunks closed by size: {}", st.chunks);
    assert!(
        st.syncs >= 4,
        "synced about every 0.16 s: {} syncs in 1 s",
        st.syncs
    );
    assert!(st.syncs < st.chunks, "not once per chunk");
    w.close().unwrap();
}

#[test]
fn memory_is_bounded_by_overlapping_chunks() {
    // 200 chunks in one file, then two files overlapping in time: the iterator holds at most
    // one chunk per file at a time.
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("mem");
    let mut w = BagWriter::create(
        &dir,
        WriterOptions {
            chunk_size: 2000,
            ..Default::default()
        },
    )
    .unwrap();
    w.add_topic(string_topic("/a")).unwrap();
    for i in 0..4000u64 {
        w.write("/a", i * 10, i, &string_cdr(&format!("{i:0>40}")))
            .unwrap();
    }
    w.split().unwrap();
    for i in 0..4000u64 {
        w.write("/a", i * 10 + 5, i, &string_cdr(&format!("{i:0>40}")))
            .unwrap();
    }
    w.close().unwrap();
    let r = BagReader::open(&dir).unwrap();
    assert!(r.files().iter().all(|f| f.chunk_count > 100));
    let mut it = r.messages(&MessageFilter::all());
    let mut n = 0;
    let mut max_loaded = 0;
    let mut last = 0;
    while let Some(m) = it.next() {
        let m = m.unwrap();
        assert!(m.log_time >= last);
        last = m.log_time;
        max_loaded = max_loaded.max(it.chunks_in_memory());
        n += 1;
    }
    assert_eq!(n, 8000);
    assert!(max_loaded <= 3, "{max_loaded} chunks in memory at once");
    assert_eq!(it.bytes_read(), it.bytes_total());
}
