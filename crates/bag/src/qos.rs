//! ROS 2 QoS profiles as rosbag2 records them (`offered_qos_profiles`), with the YAML forms Jazzy
//! writes and reads, and rosbag2's rules for choosing a subscription QoS when recording and a
//! publisher QoS when playing.
//!
//! Source: ros2/rosbag2 jazzy `rosbag2_storage/src/rosbag2_storage/qos.cpp` (encode/decode,
//! `adapt_request_to_offers`, `adapt_offer_to_recorded_offers`), ros2/rmw jazzy
//! `rmw/include/rmw/types.h` (enum values) and `rmw/src/qos_string_conversions.c` (strings).
//! Metadata version 9 (Jazzy) writes string enums (`history: keep_last`); versions <= 8 wrote the
//! integer values of the rmw enums (`history: 1`). Both are read, auto-detected per profile from
//! the `history` field as rosbag2 does (and, more leniently than rosbag2, per field).

use crate::yaml::{self, MapBuilder, Node};
use serde::{Deserialize, Serialize};

/// A QoS duration as `rmw_time_t`: whole seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct QosDuration {
    /// Seconds, s.
    pub sec: u64,
    /// Nanoseconds, ns.
    pub nsec: u64,
}

impl QosDuration {
    /// `RMW_DURATION_INFINITE` (rmw/time.h): {9223372036, 854775807}.
    pub const INFINITE: QosDuration = QosDuration {
        sec: 9_223_372_036,
        nsec: 854_775_807,
    };
    /// `RMW_DURATION_UNSPECIFIED` (rmw/time.h): {0, 0}.
    pub const UNSPECIFIED: QosDuration = QosDuration { sec: 0, nsec: 0 };
    /// The "infinite" value Fast DDS reported in Foxy, {0x7FFFFFFF, 0xFFFFFFFF} (qos.cpp).
    pub const FASTRTPS_FOXY_INFINITE: QosDuration = QosDuration {
        sec: 0x7FFF_FFFF,
        nsec: 0xFFFF_FFFF,
    };
    /// The "infinite" value RTI Connext reported in Foxy, {0x7FFFFFFF, 0x7FFFFFFF} (qos.cpp).
    pub const CONNEXT_FOXY_INFINITE: QosDuration = QosDuration {
        sec: 0x7FFF_FFFF,
        nsec: 0x7FFF_FFFF,
    };

    /// Duration from seconds and nanoseconds, mapping the Foxy-era infinities to
    /// [`QosDuration::INFINITE`] as rosbag2's decoder does (CycloneDDS's Foxy value
    /// `rmw_time_from_nsec(INT64_MAX)` already equals `INFINITE`).
    pub fn normalized(sec: u64, nsec: u64) -> QosDuration {
        let d = QosDuration { sec, nsec };
        if d == Self::FASTRTPS_FOXY_INFINITE || d == Self::CONNEXT_FOXY_INFINITE {
            Self::INFINITE
        } else {
            d
        }
    }
    /// Whether this is `RMW_DURATION_INFINITE`.
    pub fn is_infinite(&self) -> bool {
        *self == Self::INFINITE
    }
    /// Total nanoseconds, saturating, ns.
    pub fn as_nanos(&self) -> u128 {
        self.sec as u128 * 1_000_000_000 + self.nsec as u128
    }
}

macro_rules! qos_enum {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $v:ident = $n:expr, $s:expr;)* }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
        #[serde(rename_all = "snake_case")]
        pub enum $name { $($(#[$vm])* $v),* }
        impl $name {
            /// The rmw enum's integer value (metadata version <= 8).
            pub fn to_int(self) -> i64 { match self { $($name::$v => $n),* } }
            /// From the rmw integer value; values outside the enum are `Unknown`.
            pub fn from_int(i: i64) -> Self {
                match i { $(x if x == $n => $name::$v,)* _ => $name::Unknown }
            }
            /// The string Jazzy writes (`rmw_qos_*_policy_to_str`, `unknown` where it gives NULL).
            pub fn as_str(self) -> &'static str { match self { $($name::$v => $s),* } }
            /// From the string (`rmw_qos_*_policy_from_str`): anything else is `Unknown`.
            pub fn from_str_lenient(s: &str) -> Self {
                match s { $(x if x == $s && $s != "unknown" => $name::$v,)* _ => $name::Unknown }
            }
        }
    };
}

qos_enum!(
    /// History policy (`rmw_qos_history_policy_e`).
    History {
        /// System default.
        SystemDefault = 0, "system_default";
        /// Keep the last `depth` samples.
        KeepLast = 1, "keep_last";
        /// Keep all samples.
        KeepAll = 2, "keep_all";
        /// Unknown (what endpoint discovery reports).
        Unknown = 3, "unknown";
    }
);
qos_enum!(
    /// Reliability policy (`rmw_qos_reliability_policy_e`).
    Reliability {
        /// System default.
        SystemDefault = 0, "system_default";
        /// Reliable.
        Reliable = 1, "reliable";
        /// Best effort.
        BestEffort = 2, "best_effort";
        /// Unknown.
        Unknown = 3, "unknown";
        /// Best available (Jazzy).
        BestAvailable = 4, "best_available";
    }
);
qos_enum!(
    /// Durability policy (`rmw_qos_durability_policy_e`).
    Durability {
        /// System default.
        SystemDefault = 0, "system_default";
        /// Transient local ("latched").
        TransientLocal = 1, "transient_local";
        /// Volatile.
        Volatile = 2, "volatile";
        /// Unknown.
        Unknown = 3, "unknown";
        /// Best available (Jazzy).
        BestAvailable = 4, "best_available";
    }
);
qos_enum!(
    /// Liveliness policy (`rmw_qos_liveliness_policy_e`).
    Liveliness {
        /// System default.
        SystemDefault = 0, "system_default";
        /// Automatic.
        Automatic = 1, "automatic";
        /// Manual by node (deprecated; Jazzy writes it as `unknown`).
        ManualByNode = 2, "unknown";
        /// Manual by topic.
        ManualByTopic = 3, "manual_by_topic";
        /// Unknown.
        Unknown = 4, "unknown";
        /// Best available (Jazzy).
        BestAvailable = 5, "best_available";
    }
);

/// One QoS profile (`rmw_qos_profile_t` as rosbag2 serializes it).
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct QosProfile {
    /// History policy.
    pub history: History,
    /// Queue depth for `keep_last`, samples.
    pub depth: u64,
    /// Reliability policy.
    pub reliability: Reliability,
    /// Durability policy.
    pub durability: Durability,
    /// Deadline period.
    pub deadline: QosDuration,
    /// Lifespan of a sample.
    pub lifespan: QosDuration,
    /// Liveliness policy.
    pub liveliness: Liveliness,
    /// Liveliness lease duration.
    pub liveliness_lease_duration: QosDuration,
    /// Whether ROS namespace conventions are bypassed.
    pub avoid_ros_namespace_conventions: bool,
}

impl Default for QosProfile {
    /// `rosbag2_storage::Rosbag2QoS{}`: `rclcpp::QoS(rmw_qos_profile_default.depth)` =
    /// keep_last 10, reliable, volatile, unspecified durations, system-default liveliness.
    fn default() -> Self {
        QosProfile {
            history: History::KeepLast,
            depth: 10,
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            deadline: QosDuration::UNSPECIFIED,
            lifespan: QosDuration::UNSPECIFIED,
            liveliness: Liveliness::SystemDefault,
            liveliness_lease_duration: QosDuration::UNSPECIFIED,
            avoid_ros_namespace_conventions: false,
        }
    }
}

/// An `offered_qos_profiles` text that could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("offered_qos_profiles: {field}: {problem}")]
pub struct QosError {
    /// Which field (e.g. `[0].reliability`).
    pub field: String,
    /// What was wrong.
    pub problem: String,
}

/// Which YAML form to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QosFormat {
    /// Metadata version 9 (Jazzy): string enums.
    Strings,
    /// Metadata versions <= 8: integer enums.
    Integers,
}

impl QosProfile {
    /// The profile with rosbag2's default history (`Rosbag2QoS::default_history`: keep_last 10).
    pub fn with_default_history(mut self) -> Self {
        self.history = History::KeepLast;
        self.depth = 10;
        self
    }

    /// Whether two profiles agree on the policies that affect compatibility: reliability,
    /// durability, deadline, liveliness and lease duration (history and lifespan excluded),
    /// as `all_profiles_effectively_same` in rosbag2's qos.cpp.
    pub fn effectively_same(&self, other: &QosProfile) -> bool {
        self.reliability == other.reliability
            && self.durability == other.durability
            && self.deadline == other.deadline
            && self.liveliness == other.liveliness
            && self.liveliness_lease_duration == other.liveliness_lease_duration
    }

    /// The YAML node of this profile, in rosbag2's key order.
    pub fn to_node(&self, format: QosFormat) -> Node {
        let e = |i: i64, s: &str| match format {
            QosFormat::Strings => Node::s(s),
            QosFormat::Integers => Node::i(i),
        };
        let t = |d: &QosDuration| {
            MapBuilder::new()
                .kv("sec", Node::i(d.sec))
                .kv("nsec", Node::i(d.nsec))
                .build()
        };
        MapBuilder::new()
            .kv("history", e(self.history.to_int(), self.history.as_str()))
            .kv("depth", Node::i(self.depth))
            .kv(
                "reliability",
                e(self.reliability.to_int(), self.reliability.as_str()),
            )
            .kv(
                "durability",
                e(self.durability.to_int(), self.durability.as_str()),
            )
            .kv("deadline", t(&self.deadline))
            .kv("lifespan", t(&self.lifespan))
            .kv(
                "liveliness",
                e(self.liveliness.to_int(), self.liveliness.as_str()),
            )
            .kv(
                "liveliness_lease_duration",
                t(&self.liveliness_lease_duration),
            )
            .kv(
                "avoid_ros_namespace_conventions",
                Node::Bool(self.avoid_ros_namespace_conventions),
            )
            .build()
    }

    /// Read one profile from a YAML value (string or integer enums).
    pub fn from_value(v: &serde_yaml::Value, at: &str) -> Result<QosProfile, QosError> {
        let err = |f: &str, p: &str| QosError {
            field: format!("{at}.{f}"),
            problem: p.to_string(),
        };
        let get = |f: &str| v.get(f).ok_or_else(|| err(f, "missing"));
        fn en<T>(
            v: &serde_yaml::Value,
            from_int: fn(i64) -> T,
            from_str: fn(&str) -> T,
        ) -> Option<T> {
            if let Some(i) = v.as_i64() {
                Some(from_int(i))
            } else {
                v.as_str().map(from_str)
            }
        }
        let u = |f: &str| -> Result<u64, QosError> {
            get(f)?
                .as_u64()
                .ok_or_else(|| err(f, "not a non-negative integer"))
        };
        let dur = |f: &str| -> Result<QosDuration, QosError> {
            let d = get(f)?;
            let sec = d
                .get("sec")
                .and_then(|x| x.as_u64())
                .ok_or_else(|| err(&format!("{f}.sec"), "missing or not an integer"))?;
            let nsec = d
                .get("nsec")
                .and_then(|x| x.as_u64())
                .ok_or_else(|| err(&format!("{f}.nsec"), "missing or not an integer"))?;
            Ok(QosDuration::normalized(sec, nsec))
        };
        let history = en(
            get("history")?,
            History::from_int,
            History::from_str_lenient,
        )
        .ok_or_else(|| err("history", "neither an integer nor a string"))?;
        let depth = u("depth")?;
        let reliability = en(
            get("reliability")?,
            Reliability::from_int,
            Reliability::from_str_lenient,
        )
        .ok_or_else(|| err("reliability", "neither an integer nor a string"))?;
        let durability = en(
            get("durability")?,
            Durability::from_int,
            Durability::from_str_lenient,
        )
        .ok_or_else(|| err("durability", "neither an integer nor a string"))?;
        let liveliness = en(
            get("liveliness")?,
            Liveliness::from_int,
            Liveliness::from_str_lenient,
        )
        .ok_or_else(|| err("liveliness", "neither an integer nor a string"))?;
        let avoid = match v.get("avoid_ros_namespace_conventions") {
            None => false,
            Some(b) => b
                .as_bool()
                .ok_or_else(|| err("avoid_ros_namespace_conventions", "not a boolean"))?,
        };
        Ok(QosProfile {
            history,
            depth,
            reliability,
            durability,
            deadline: dur("deadline")?,
            lifespan: dur("lifespan")?,
            liveliness,
            liveliness_lease_duration: dur("liveliness_lease_duration")?,
            avoid_ros_namespace_conventions: avoid,
        })
    }
}

/// The YAML node of a list of profiles.
pub fn profiles_to_node(profiles: &[QosProfile], format: QosFormat) -> Node {
    Node::Seq(profiles.iter().map(|p| p.to_node(format)).collect())
}

/// `offered_qos_profiles` as Jazzy writes it into MCAP channel metadata
/// (`serialize_rclcpp_qos_vector(..., 9)`: `YAML::Dump` of the sequence, string enums).
pub fn serialize_offered_qos_profiles(profiles: &[QosProfile]) -> String {
    yaml::emit(&profiles_to_node(profiles, QosFormat::Strings))
}

/// Read `offered_qos_profiles` from its YAML text (channel metadata, or metadata.yaml <= v8).
/// An empty text is no profiles.
pub fn parse_offered_qos_profiles(text: &str) -> Result<Vec<QosProfile>, QosError> {
    if text.trim().is_empty() {
        return Ok(Vec::new());
    }
    let v: serde_yaml::Value = serde_yaml::from_str(text).map_err(|e| QosError {
        field: String::new(),
        problem: format!("not YAML: {e}"),
    })?;
    parse_offered_qos_value(&v)
}

/// Read `offered_qos_profiles` from a YAML value: a sequence of profiles (v9), a string holding
/// one (v4..v8), or null (no profiles).
pub fn parse_offered_qos_value(v: &serde_yaml::Value) -> Result<Vec<QosProfile>, QosError> {
    match v {
        serde_yaml::Value::Null => Ok(Vec::new()),
        serde_yaml::Value::String(s) => parse_offered_qos_profiles(s),
        serde_yaml::Value::Sequence(items) => items
            .iter()
            .enumerate()
            .map(|(i, item)| QosProfile::from_value(item, &format!("[{i}]")))
            .collect(),
        _ => Err(QosError {
            field: String::new(),
            problem: "not a sequence of profiles".into(),
        }),
    }
}

/// The publisher QoS rosbag2's player offers for a recorded topic
/// (`Rosbag2QoS::adapt_offer_to_recorded_offers`): the recorded profile with default history
/// when all recorded profiles agree on the compatibility policies, else the default profile
/// (and `false` in the second element, so the caller can warn as rosbag2 does).
pub fn adapt_offer_to_recorded_offers(profiles: &[QosProfile]) -> (QosProfile, bool) {
    match profiles.split_first() {
        None => (QosProfile::default(), true),
        Some((first, rest)) => {
            if rest.iter().all(|p| first.effectively_same(p)) {
                (first.clone().with_default_history(), true)
            } else {
                (QosProfile::default(), false)
            }
        }
    }
}

/// The subscription QoS rosbag2's recorder requests for a topic given the publishers' offers
/// (`Rosbag2QoS::adapt_request_to_offers`): reliable only if every publisher offers reliable,
/// transient local only if every publisher offers it; history keep_last 10; other policies
/// unspecified.
pub fn adapt_request_to_offers(offers: &[QosProfile]) -> QosProfile {
    let mut q = QosProfile::default();
    if offers.is_empty() {
        return q;
    }
    q.reliability = if offers
        .iter()
        .all(|p| p.reliability == Reliability::Reliable)
    {
        Reliability::Reliable
    } else {
        Reliability::BestEffort
    };
    q.durability = if offers
        .iter()
        .all(|p| p.durability == Durability::TransientLocal)
    {
        Durability::TransientLocal
    } else {
        Durability::Volatile
    };
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sensor() -> QosProfile {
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

    #[test]
    fn jazzy_channel_metadata_text() {
        let s = serialize_offered_qos_profiles(&[sensor()]);
        assert_eq!(
            s,
            "- history: keep_last\n  depth: 5\n  reliability: best_effort\n  durability: volatile\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: automatic\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        );
        assert_eq!(parse_offered_qos_profiles(&s).unwrap(), vec![sensor()]);
        assert_eq!(serialize_offered_qos_profiles(&[]), "[]");
        assert_eq!(parse_offered_qos_profiles("[]").unwrap(), vec![]);
    }

    #[test]
    fn integer_enums_and_foxy_infinities() {
        // As in the talker fixture (Foxy, Fast DDS) and the v8 fixtures.
        let t = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 10\n    nsec: 0\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false";
        let p = &parse_offered_qos_profiles(t).unwrap()[0];
        assert_eq!(p.history, History::Unknown);
        assert_eq!(p.reliability, Reliability::Reliable);
        assert_eq!(p.durability, Durability::Volatile);
        assert_eq!(p.deadline, QosDuration::INFINITE);
        assert_eq!(p.lifespan, QosDuration { sec: 10, nsec: 0 });
        assert_eq!(p.liveliness, Liveliness::Automatic);
        let back = yaml::emit(&profiles_to_node(
            std::slice::from_ref(p),
            QosFormat::Integers,
        ));
        assert!(back.starts_with("- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n"));
    }

    #[test]
    fn bad_profiles_name_the_field() {
        let e = parse_offered_qos_profiles("- history: keep_last\n  depth: x").unwrap_err();
        assert_eq!(e.field, "[0].depth");
        let e =
            parse_offered_qos_profiles("- history: 1\n  depth: 1\n  reliability: 1").unwrap_err();
        assert_eq!(e.field, "[0].durability");
    }

    #[test]
    fn player_and_recorder_rules() {
        let a = sensor();
        let mut b = sensor();
        b.history = History::KeepAll;
        b.lifespan = QosDuration { sec: 1, nsec: 0 };
        let (q, agreed) = adapt_offer_to_recorded_offers(&[a.clone(), b]);
        assert!(agreed);
        assert_eq!(q.reliability, Reliability::BestEffort);
        assert_eq!((q.history, q.depth), (History::KeepLast, 10));
        let mut c = sensor();
        c.reliability = Reliability::Reliable;
        let (q, agreed) = adapt_offer_to_recorded_offers(&[a.clone(), c.clone()]);
        assert!(!agreed);
        assert_eq!(q, QosProfile::default());
        let mut latched = c.clone();
        latched.durability = Durability::TransientLocal;
        let r = adapt_request_to_offers(&[latched.clone(), latched.clone()]);
        assert_eq!(
            (r.reliability, r.durability),
            (Reliability::Reliable, Durability::TransientLocal)
        );
        let r = adapt_request_to_offers(&[latched, a]);
        assert_eq!(
            (r.reliability, r.durability),
            (Reliability::BestEffort, Durability::Volatile)
        );
    }
}
