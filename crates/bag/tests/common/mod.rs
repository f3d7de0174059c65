#![allow(dead_code)]
use morphwing_bag::qos::{Durability, History, Liveliness, QosDuration, QosProfile, Reliability};
use morphwing_bag::{BagReader, BagWriter, MessageFilter, Schema, TopicInfo, WriterOptions};
use std::path::{Path, PathBuf};

pub fn fixtures() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/fixtures");
    assert!(
        p.is_dir(),
        "the shared fixtures are missing: expected them at {} (<repo>/../shared/fixtures)",
        p.display()
    );
    p
}

pub fn sensor_qos() -> QosProfile {
    QosProfile {
        history: History::KeepLast,
        depth: 5,
        reliability: Reliability::BestEffort,
        durability: Durability::Volatile,
        deadline: QosDuration::INFINITE,
        lifespan: QosDuration::INFINITE,
        liveliness: Liveliness::Automatic,
        liveliness_lease_duration: QosDuration::INFINITE,
        avoid_ros_namespace_conventions: false,
    }
}

/// A std_msgs/String CDR payload.
pub fn string_cdr(s: &str) -> Vec<u8> {
    let mut v = vec![0u8, 1, 0, 0];
    v.extend_from_slice(&((s.len() + 1) as u32).to_le_bytes());
    v.extend_from_slice(s.as_bytes());
    v.push(0);
    v
}

pub fn string_topic(name: &str) -> TopicInfo {
    let mut t = TopicInfo::new(
        name,
        "std_msgs/msg/String",
        Some(Schema::ros2msg("string data\n")),
    );
    t.offered_qos_profiles = vec![sensor_qos()];
    t
}

/// (topic, log_time, data).
pub type Msg = (String, u64, Vec<u8>);

/// (topic, log_time, data) of every message, and the errors, in stream order.
pub fn read_all(r: &BagReader) -> (Vec<Msg>, Vec<String>) {
    let mut ok = Vec::new();
    let mut errs = Vec::new();
    for m in r.messages(&MessageFilter::all()) {
        match m {
            Ok(m) => ok.push((m.topic.to_string(), m.log_time, m.data.to_vec())),
            Err(e) => errs.push(e.to_string()),
        }
    }
    (ok, errs)
}

/// Write a bag of `n` messages on two topics, one message per chunk (tiny chunk size).
pub fn small_bag(dir: &Path, n: u64, opts: WriterOptions) -> Vec<Msg> {
    let mut w = BagWriter::create(dir, opts).unwrap();
    w.add_topic(string_topic("/a")).unwrap();
    w.add_topic(string_topic("/b")).unwrap();
    let mut sent = Vec::new();
    for i in 0..n {
        let topic = if i % 3 == 0 { "/b" } else { "/a" };
        let data = string_cdr(&format!("msg {i}"));
        let t = 1_700_000_000_000_000_000 + i * 10_000_000;
        w.write(topic, t, t - 5, &data).unwrap();
        sent.push((topic.to_string(), t, data));
    }
    w.close().unwrap();
    sent
}
