//! Topic discovery for the recorder: the publishers DDS discovery has seen, grouped by ROS
//! topic, with their offered QoS and type hash; the topic filter (rosbag2 Jazzy's rules); and
//! the subscription QoS rosbag2 picks for a set of offers.

use std::collections::BTreeMap;

use morphwing_bag::qos::{
    Durability, History, Liveliness, QosDuration, QosProfile, Reliability, adapt_request_to_offers,
};
use regex::Regex;
use rustdds::discovery::DiscoveredWriterData;
use rustdds::policy;

/// One topic as discovery shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicOffer {
    /// ROS topic name (absolute, without the DDS `rt` prefix).
    pub name: String,
    /// ROS type names the publishers announce (one, normally).
    pub types: Vec<String>,
    /// The publishers' offered QoS, one profile per publisher (history unknown, depth 0: DDS
    /// discovery does not carry history, as in rosbag2 bags recorded through rmw).
    pub offers: Vec<QosProfile>,
    /// REP-2011 type hash the publishers announce in their USER_DATA (`typehash=RIHS01_...;`,
    /// rmw_fastrtps and rmw_cyclonedds in Jazzy), if any.
    pub type_hash: Option<String>,
}

fn duration(d: rustdds::Duration) -> QosDuration {
    if d == rustdds::Duration::INFINITE {
        return QosDuration::INFINITE;
    }
    let ns = d.to_nanoseconds().max(0) as u64;
    QosDuration {
        sec: ns / 1_000_000_000,
        nsec: ns % 1_000_000_000,
    }
}

/// The QoS profile a discovered writer offers, as rosbag2 records it. Missing policies take the
/// DDS defaults of a DataWriter (reliable, volatile, infinite deadline and lifespan, automatic
/// liveliness with infinite lease).
pub fn offered_profile(w: &DiscoveredWriterData) -> QosProfile {
    let q = &w.publication_topic_data;
    let reliability = match q.reliability {
        Some(policy::Reliability::BestEffort) => Reliability::BestEffort,
        Some(policy::Reliability::Reliable { .. }) | None => Reliability::Reliable,
    };
    let durability = match q.durability {
        Some(policy::Durability::TransientLocal) => Durability::TransientLocal,
        Some(policy::Durability::Volatile) | None => Durability::Volatile,
        // ROS 2 has no transient or persistent durability.
        Some(_) => Durability::Unknown,
    };
    let (liveliness, lease) = match q.liveliness {
        Some(policy::Liveliness::Automatic { lease_duration }) => {
            (Liveliness::Automatic, duration(lease_duration))
        }
        Some(policy::Liveliness::ManualByTopic { lease_duration }) => {
            (Liveliness::ManualByTopic, duration(lease_duration))
        }
        Some(policy::Liveliness::ManualByParticipant { lease_duration }) => {
            (Liveliness::ManualByNode, duration(lease_duration))
        }
        None => (Liveliness::Automatic, QosDuration::INFINITE),
    };
    QosProfile {
        history: History::Unknown,
        depth: 0,
        reliability,
        durability,
        deadline: q
            .deadline
            .map_or(QosDuration::INFINITE, |policy::Deadline(d)| duration(d)),
        lifespan: q
            .lifespan
            .map_or(QosDuration::INFINITE, |l| duration(l.duration)),
        liveliness,
        liveliness_lease_duration: lease,
        avoid_ros_namespace_conventions: false,
    }
}

/// The `typehash=...;` entry of an endpoint's USER_DATA (rmw_dds_common's encoding).
pub fn type_hash_from_user_data(user_data: &[u8]) -> Option<String> {
    let s = std::str::from_utf8(user_data).ok()?;
    s.split(';').find_map(|kv| {
        let (k, v) = kv.split_once('=')?;
        (k.trim() == "typehash" && v.starts_with("RIHS")).then(|| v.trim().to_string())
    })
}

/// Groups discovered writers by ROS topic. Writers on non-ROS topics (no `rt/` prefix:
/// services `rq/`/`rr/`, `ros_discovery_info`, DDS built-ins) are left out.
pub fn topics_from_writers(writers: &[DiscoveredWriterData]) -> BTreeMap<String, TopicOffer> {
    let mut out: BTreeMap<String, TopicOffer> = BTreeMap::new();
    for w in writers {
        let dds = &w.publication_topic_data.topic_name;
        let Some(name) = dds.strip_prefix("rt") else {
            continue;
        };
        if !name.starts_with('/') {
            continue;
        }
        let Some(ty) = morphwing_msgs::ros_type_name(&w.publication_topic_data.type_name) else {
            continue;
        };
        let e = out.entry(name.to_string()).or_insert_with(|| TopicOffer {
            name: name.to_string(),
            types: Vec::new(),
            offers: Vec::new(),
            type_hash: None,
        });
        if !e.types.contains(&ty) {
            e.types.push(ty);
        }
        e.offers.push(offered_profile(w));
        if e.type_hash.is_none() {
            e.type_hash = type_hash_from_user_data(&w.user_data);
        }
    }
    out
}

/// rosbag2's hidden-topic rule: a token of the name starts with `_`
/// (rosbag2_transport topic_filter.cpp `topic_is_hidden`, after rclpy).
pub fn is_hidden(topic: &str) -> bool {
    topic.split('/').any(|t| t.starts_with('_'))
}

/// Which topics to record.
#[derive(Debug, Clone)]
pub struct TopicFilter {
    /// Only these (exact names); empty: all.
    pub topics: Vec<String>,
    /// Only names matching this (whole name), when given and `topics` is empty.
    pub regex: Option<Regex>,
    /// Never names matching this (whole name).
    pub exclude: Option<Regex>,
    /// Never these.
    pub exclude_topics: Vec<String>,
    /// Record hidden topics (a token starting with `_`, e.g. service event topics).
    pub include_hidden: bool,
    /// Topics the recorder writes itself (the loads outputs): never subscribed.
    pub own_topics: Vec<String>,
}

/// Why a topic is not recorded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Skip {
    /// Not asked for (not in `--topics`, not matching `--regex`).
    NotSelected,
    /// Matches `--exclude` or is in `--exclude-topics`.
    Excluded,
    /// Hidden (rosbag2 records them only with `--include-hidden-topics`).
    Hidden,
    /// Written by the recorder itself.
    Own,
    /// More than one type on the topic (rosbag2 refuses these too).
    SeveralTypes(Vec<String>),
}

impl TopicFilter {
    /// Decides on a topic as rosbag2 Jazzy's `TopicFilter::take_topic` does
    /// (rosbag2_transport/src/rosbag2_transport/topic_filter.cpp, jazzy): one type only; when
    /// `--topics` or `--regex` are given, a topic is taken if listed **or** if the regex is found
    /// in its name (`std::regex_search`); then `--exclude-topics` and the exclude regex (found in
    /// the name) drop it; hidden topics are dropped unless `--include-hidden-topics`, even when
    /// listed. Plus: the recorder's own topics are never subscribed.
    pub fn check(&self, t: &TopicOffer) -> Result<(), Skip> {
        if t.types.len() != 1 {
            return Err(Skip::SeveralTypes(t.types.clone()));
        }
        if self.own_topics.contains(&t.name) {
            return Err(Skip::Own);
        }
        if (!self.topics.is_empty() || self.regex.is_some())
            && !self.topics.contains(&t.name)
            && !self.regex.as_ref().is_some_and(|r| r.is_match(&t.name))
        {
            return Err(Skip::NotSelected);
        }
        if self.exclude_topics.contains(&t.name)
            || self.exclude.as_ref().is_some_and(|r| r.is_match(&t.name))
        {
            return Err(Skip::Excluded);
        }
        if !self.include_hidden && is_hidden(&t.name) {
            return Err(Skip::Hidden);
        }
        Ok(())
    }
}

/// The subscription QoS for a topic's offers: rosbag2's rule (reliable only if every
/// publisher is reliable, transient local only if every publisher is), with a history depth of
/// our own (`depth`) so that a burst is buffered instead of overwritten.
pub fn request_qos(offers: &[QosProfile], depth: usize) -> morphwing_ros::qos::QosProfile {
    use ros2_client::qos::{
        Durability as D, History as H, Liveliness as L, Reliability as R, WhenFull,
    };
    let req = adapt_request_to_offers(offers);
    morphwing_ros::qos::QosProfile {
        reliability: if req.reliability == Reliability::Reliable {
            R::Reliable {
                when_full: WhenFull::DEFAULT,
            }
        } else {
            R::BestEffort
        },
        durability: if req.durability == Durability::TransientLocal {
            D::TransientLocal
        } else {
            D::Volatile
        },
        history: H::KeepLast {
            depth: depth.max(1),
        },
        deadline: None,
        lifespan: None,
        liveliness: L::Automatic,
        liveliness_lease: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn offer(name: &str) -> TopicOffer {
        TopicOffer {
            name: name.into(),
            types: vec!["std_msgs/msg/String".into()],
            offers: vec![],
            type_hash: None,
        }
    }

    fn filter() -> TopicFilter {
        TopicFilter {
            topics: vec![],
            regex: None,
            exclude: None,
            exclude_topics: vec![],
            include_hidden: false,
            own_topics: vec!["/loads/events".into()],
        }
    }

    #[test]
    fn rosbag2_rules() {
        let f = filter();
        assert_eq!(f.check(&offer("/a")), Ok(()));
        assert_eq!(f.check(&offer("/rosout")), Ok(()));
        assert_eq!(f.check(&offer("/srv/_service_event")), Err(Skip::Hidden));
        assert_eq!(f.check(&offer("/loads/events")), Err(Skip::Own));
        let mut two = offer("/b");
        two.types.push("std_msgs/msg/Int32".into());
        assert!(matches!(f.check(&two), Err(Skip::SeveralTypes(_))));

        let f = TopicFilter {
            regex: Some(Regex::new("^/uav/").unwrap()),
            exclude: Some(Regex::new("mavlink").unwrap()),
            exclude_topics: vec!["/uav/link".into()],
            topics: vec!["/wing/lock_status".into()],
            ..filter()
        };
        assert_eq!(f.check(&offer("/uav/imu/data")), Ok(()));
        assert_eq!(
            f.check(&offer("/wing/lock_status")),
            Ok(()),
            "listed or matching"
        );
        assert_eq!(f.check(&offer("/uav/mavlink/from")), Err(Skip::Excluded));
        assert_eq!(f.check(&offer("/uav/link")), Err(Skip::Excluded));
        assert_eq!(f.check(&offer("/wing/x")), Err(Skip::NotSelected));
        assert_eq!(f.check(&offer("/x/uav/imu")), Err(Skip::NotSelected));

        let f = TopicFilter {
            regex: Some(Regex::new("imu").unwrap()),
            ..filter()
        };
        assert_eq!(
            f.check(&offer("/x/imu/data")),
            Ok(()),
            "regex_search: contained"
        );

        let f = TopicFilter {
            topics: vec!["/a".into(), "/_hidden".into()],
            ..filter()
        };
        assert_eq!(f.check(&offer("/a")), Ok(()));
        assert_eq!(
            f.check(&offer("/_hidden")),
            Err(Skip::Hidden),
            "as rosbag2 Jazzy"
        );
        assert_eq!(f.check(&offer("/b")), Err(Skip::NotSelected));
    }

    #[test]
    fn type_hash_in_user_data() {
        let h = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
        assert_eq!(
            type_hash_from_user_data(format!("typehash={h};").as_bytes()),
            Some(h.to_string())
        );
        assert_eq!(type_hash_from_user_data(b"enclave=/;"), None);
        assert_eq!(type_hash_from_user_data(&[0xff, 0xfe]), None);
    }

    #[test]
    fn request_follows_every_offer() {
        let rel = QosProfile {
            reliability: Reliability::Reliable,
            durability: Durability::TransientLocal,
            ..QosProfile::default()
        };
        let be = QosProfile {
            reliability: Reliability::BestEffort,
            durability: Durability::Volatile,
            ..QosProfile::default()
        };
        let q = request_qos(&[rel.clone(), rel.clone()], 100);
        assert!(matches!(
            q.reliability,
            ros2_client::qos::Reliability::Reliable { .. }
        ));
        assert_eq!(q.durability, ros2_client::qos::Durability::TransientLocal);
        assert_eq!(
            q.history,
            ros2_client::qos::History::KeepLast { depth: 100 }
        );
        let q = request_qos(&[rel, be], 100);
        assert_eq!(q.reliability, ros2_client::qos::Reliability::BestEffort);
        assert_eq!(q.durability, ros2_client::qos::Durability::Volatile);
    }
}
