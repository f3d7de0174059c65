//! Bags written by rosbag2 itself (../shared/fixtures/rosbag2): counts and types equal their
//! metadata.yaml; bags without metadata.yaml and split bags; integer QoS enums and Foxy
//! infinities; `ros2 bag info` layout.
mod common;
use common::*;
use morphwing_bag::qos::{Durability, QosDuration, Reliability};
use morphwing_bag::{BagInfo, BagMetadata, BagReader};

fn check_against_metadata(name: &str) {
    let dir = fixtures().join("rosbag2").join(name);
    let md = BagMetadata::from_metadata_yaml(
        &std::fs::read_to_string(dir.join("metadata.yaml")).unwrap(),
    )
    .unwrap();
    let r = BagReader::open(&dir).unwrap();
    assert!(r.problems().is_empty(), "{name}: {:?}", r.problems());
    assert!(!r.needs_recovery());
    assert_eq!(r.message_count(), md.message_count, "{name}");
    for t in &md.topics_with_message_count {
        let ours = r
            .topic(&t.topic_metadata.name)
            .unwrap_or_else(|| panic!("{name}: topic {}", t.topic_metadata.name));
        assert_eq!(ours.type_name, t.topic_metadata.type_name, "{name}");
        assert_eq!(
            ours.message_count, t.message_count,
            "{name} {}",
            t.topic_metadata.name
        );
        assert_eq!(
            ours.serialization_format,
            t.topic_metadata.serialization_format
        );
        assert_eq!(
            ours.offered_qos_profiles, t.topic_metadata.offered_qos_profiles,
            "{name} {}",
            t.topic_metadata.name
        );
    }
    let (got, errs) = read_all(&r);
    assert!(errs.is_empty(), "{errs:?}");
    assert_eq!(got.len() as u64, md.message_count);
    assert!(got.windows(2).all(|w| w[0].1 <= w[1].1), "log-time order");
    assert_eq!(got.first().unwrap().1 as i64, md.starting_time_ns);
    assert_eq!(
        got.last().unwrap().1 as i64 - md.starting_time_ns,
        md.duration_ns
    );
}

#[test]
fn fixture_bags_match_their_metadata() {
    check_against_metadata("cdr_test");
    check_against_metadata("talker");
    check_against_metadata("bag_with_topics_and_service_events");
}

#[test]
fn talker_v4_qos_with_foxy_infinities() {
    // The channel metadata in the file holds Fast DDS's Foxy "infinity" {2147483647, 4294967295};
    // opened as a single file (no metadata.yaml) it is read from there and normalized.
    let r = BagReader::open(fixtures().join("rosbag2/talker/talker.mcap")).unwrap();
    let rosout = r.topic("/rosout").unwrap();
    let q = &rosout.offered_qos_profiles[0];
    assert_eq!(q.reliability, Reliability::Reliable);
    assert_eq!(q.durability, Durability::TransientLocal);
    assert_eq!(
        q.deadline,
        QosDuration::INFINITE,
        "Fast DDS Foxy infinity normalized"
    );
    assert_eq!(q.lifespan, QosDuration { sec: 10, nsec: 0 });
    let (play, agree) = rosout.playback_qos();
    assert!(agree);
    assert_eq!(play.durability, Durability::TransientLocal);
    // The bag directory's metadata.yaml (v4) says 0 / 0 for the same topic and wins, as in rosbag2.
    let r = BagReader::open(fixtures().join("rosbag2/talker")).unwrap();
    assert_eq!(
        r.topic("/rosout").unwrap().offered_qos_profiles[0].deadline,
        QosDuration::UNSPECIFIED
    );
}

#[test]
fn split_bag_without_metadata_yaml() {
    let dir = fixtures().join("rosbag2/multiple_files");
    assert!(!dir.join("metadata.yaml").exists());
    let r = BagReader::open(&dir).unwrap();
    assert_eq!(r.files().len(), 3);
    let names: Vec<String> = r
        .files()
        .iter()
        .map(|f| f.path.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "multiple_files_0.mcap",
            "multiple_files_1.mcap",
            "multiple_files_2.mcap"
        ]
    );
    assert!(r.files().iter().all(|f| f.compressions.contains("zstd")));
    let per_file: Vec<u64> = r.files().iter().map(|f| f.message_count).collect();
    assert_eq!(per_file[0], 1324);
    assert_eq!(per_file[2], 529);
    let (got, errs) = read_all(&r);
    assert!(errs.is_empty());
    assert_eq!(got.len() as u64, per_file.iter().sum::<u64>());
    assert!(got.windows(2).all(|w| w[0].1 <= w[1].1));
    assert_eq!(
        r.topic("/chatter").unwrap().type_name,
        "std_msgs/msg/String"
    );
    // A single file of it.
    let one = BagReader::open(dir.join("multiple_files_1.mcap")).unwrap();
    assert_eq!(one.message_count(), per_file[1]);
}

#[test]
fn info_layout_like_ros2_bag_info() {
    let r = BagReader::open(fixtures().join("rosbag2/talker")).unwrap();
    let t = BagInfo::from_reader(&r).to_text();
    let want_head = "\nFiles:             talker.mcap\nBag size:          14.2 KiB\nStorage id:        mcap\nROS Distro:        unknown\nDuration:          4.531096768s\nStart:             Apr  2 2020 22:23:55.112411371 (1585866235.112411371)\nEnd:               Apr  2 2020 22:23:59.643508139 (1585866239.643508139)\nMessages:          20\nTopic information: ";
    assert!(t.starts_with(want_head), "{t}");
    assert!(t.contains(
        "Topic: /topic | Type: std_msgs/msg/String | Count: 10 | Serialization Format: cdr\n"
    ));
    assert!(t.contains("                   Topic: "));
    let j: serde_json::Value = serde_json::from_str(&BagInfo::from_reader(&r).to_json()).unwrap();
    assert_eq!(j["message_count"], 20);
    // Services split out as ros2 bag info does.
    let r = BagReader::open(fixtures().join("rosbag2/bag_with_topics_and_service_events")).unwrap();
    let i = BagInfo::from_reader(&r);
    assert_eq!(i.services.len(), 2);
    assert_eq!(i.message_count, 2);
    assert!(
        i.to_text()
            .contains("Service:           2\nService information: Service: ")
    );
}
