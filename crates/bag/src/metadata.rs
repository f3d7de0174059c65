//! rosbag2 bag metadata: `metadata.yaml` and the `rosbag2` MCAP metadata record.
//!
//! Layout from ros2/rosbag2 jazzy `rosbag2_storage/include/rosbag2_storage/yaml.hpp`
//! (`convert<BagMetadata>`, key order as written there) and `metadata_io.cpp` (the file wraps
//! the map in `rosbag2_bagfile_information:`). Version 9 (Jazzy) writes `offered_qos_profiles`
//! as a YAML sequence with string enums; versions 4..8 as a YAML string holding the sequence
//! (integer enums). Versions 4..9 are read; fields a version lacks get their defaults, as
//! rosbag2's decoder does.

use crate::qos::{self, QosFormat, QosProfile};
use crate::yaml::{self, MapBuilder, Node};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The metadata version this crate writes (rosbag2 Jazzy).
pub const METADATA_VERSION: u32 = 9;
/// `starting_time` of a bag without messages: `std::chrono::nanoseconds::max()` as rosbag2's
/// `SequentialWriter::init_metadata` sets it, ns.
pub const NO_START_TIME: i64 = i64::MAX;

/// One topic as rosbag2 describes it (`rosbag2_storage::TopicMetadata`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TopicMetadata {
    /// Topic name, e.g. `/imu/data`.
    pub name: String,
    /// Type name, e.g. `sensor_msgs/msg/Imu`.
    #[serde(rename = "type")]
    pub type_name: String,
    /// Serialization format, `cdr`.
    pub serialization_format: String,
    /// The QoS profiles the publishers offered when recorded.
    pub offered_qos_profiles: Vec<QosProfile>,
    /// REP-2011 type hash `RIHS01_<hex>`, or empty.
    pub type_description_hash: String,
}

/// A topic and its message count (`rosbag2_storage::TopicInformation`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TopicInformation {
    /// The topic.
    pub topic_metadata: TopicMetadata,
    /// Messages recorded on it.
    pub message_count: u64,
}

/// One storage file (`rosbag2_storage::FileInformation`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileInformation {
    /// File name relative to the bag directory.
    pub path: String,
    /// Earliest log time in the file, ns since the Unix epoch ([`NO_START_TIME`] if empty).
    pub starting_time_ns: i64,
    /// Latest minus earliest log time, ns.
    pub duration_ns: i64,
    /// Messages in the file.
    pub message_count: u64,
}

/// Bag metadata (`rosbag2_storage::BagMetadata`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BagMetadata {
    /// Metadata version (9 when written by this crate).
    pub version: u32,
    /// Storage plugin, `mcap`.
    pub storage_identifier: String,
    /// Storage files relative to the bag directory, in order.
    pub relative_file_paths: Vec<String>,
    /// Per-file information (version >= 5).
    pub files: Vec<FileInformation>,
    /// Latest minus earliest log time, ns.
    pub duration_ns: i64,
    /// Earliest log time, ns since the Unix epoch ([`NO_START_TIME`] if no messages).
    pub starting_time_ns: i64,
    /// Total messages.
    pub message_count: u64,
    /// Topics with their message counts.
    pub topics_with_message_count: Vec<TopicInformation>,
    /// rosbag2 file/message compression format (`""`: none; chunk compression inside MCAP is not
    /// reported here, as rosbag2's MCAP plugin does not).
    pub compression_format: String,
    /// rosbag2 compression mode (`""`, `FILE`, `MESSAGE`).
    pub compression_mode: String,
    /// User key/values (`--custom-data`).
    pub custom_data: BTreeMap<String, String>,
    /// ROS distribution, e.g. `jazzy`.
    pub ros_distro: String,
}

impl Default for BagMetadata {
    fn default() -> Self {
        BagMetadata {
            version: METADATA_VERSION,
            storage_identifier: "mcap".into(),
            relative_file_paths: Vec::new(),
            files: Vec::new(),
            duration_ns: 0,
            starting_time_ns: NO_START_TIME,
            message_count: 0,
            topics_with_message_count: Vec::new(),
            compression_format: String::new(),
            compression_mode: String::new(),
            custom_data: BTreeMap::new(),
            ros_distro: String::new(),
        }
    }
}

/// A metadata text that could not be read: which field and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {problem}")]
pub struct MetadataError {
    /// Field path, e.g. `topics_with_message_count[2].topic_metadata.name`.
    pub field: String,
    /// What was wrong.
    pub problem: String,
}

fn merr(field: impl Into<String>, problem: impl Into<String>) -> MetadataError {
    MetadataError {
        field: field.into(),
        problem: problem.into(),
    }
}

impl BagMetadata {
    /// The YAML node in rosbag2's key order (`convert<BagMetadata>::encode`).
    pub fn to_node(&self) -> Node {
        let fmt = if self.version >= 9 {
            QosFormat::Strings
        } else {
            QosFormat::Integers
        };
        let topics = self
            .topics_with_message_count
            .iter()
            .map(|t| {
                let m = &t.topic_metadata;
                let qos = if self.version >= 9 {
                    qos::profiles_to_node(&m.offered_qos_profiles, fmt)
                } else {
                    Node::s(yaml::emit(&qos::profiles_to_node(
                        &m.offered_qos_profiles,
                        fmt,
                    )))
                };
                MapBuilder::new()
                    .kv(
                        "topic_metadata",
                        MapBuilder::new()
                            .kv("name", Node::s(&m.name))
                            .kv("type", Node::s(&m.type_name))
                            .kv("serialization_format", Node::s(&m.serialization_format))
                            .kv("offered_qos_profiles", qos)
                            .kv("type_description_hash", Node::s(&m.type_description_hash))
                            .build(),
                    )
                    .kv("message_count", Node::i(t.message_count))
                    .build()
            })
            .collect();
        let files = self
            .files
            .iter()
            .map(|f| {
                MapBuilder::new()
                    .kv("path", Node::s(&f.path))
                    .kv(
                        "starting_time",
                        MapBuilder::new()
                            .kv("nanoseconds_since_epoch", Node::i(f.starting_time_ns))
                            .build(),
                    )
                    .kv(
                        "duration",
                        MapBuilder::new()
                            .kv("nanoseconds", Node::i(f.duration_ns))
                            .build(),
                    )
                    .kv("message_count", Node::i(f.message_count))
                    .build()
            })
            .collect();
        let custom = if self.custom_data.is_empty() {
            Node::Null
        } else {
            Node::Map(
                self.custom_data
                    .iter()
                    .map(|(k, v)| (k.clone(), Node::s(v)))
                    .collect(),
            )
        };
        MapBuilder::new()
            .kv("version", Node::i(self.version))
            .kv("storage_identifier", Node::s(&self.storage_identifier))
            .kv(
                "duration",
                MapBuilder::new()
                    .kv("nanoseconds", Node::i(self.duration_ns))
                    .build(),
            )
            .kv(
                "starting_time",
                MapBuilder::new()
                    .kv("nanoseconds_since_epoch", Node::i(self.starting_time_ns))
                    .build(),
            )
            .kv("message_count", Node::i(self.message_count))
            .kv("topics_with_message_count", Node::Seq(topics))
            .kv("compression_format", Node::s(&self.compression_format))
            .kv("compression_mode", Node::s(&self.compression_mode))
            .kv(
                "relative_file_paths",
                Node::Seq(self.relative_file_paths.iter().map(Node::s).collect()),
            )
            .kv("files", Node::Seq(files))
            .kv("custom_data", custom)
            .kv("ros_distro", Node::s(&self.ros_distro))
            .build()
    }

    /// The `serialized_metadata` value of the `rosbag2` MCAP metadata record.
    pub fn to_serialized(&self) -> String {
        yaml::emit(&self.to_node())
    }

    /// The text of `metadata.yaml`.
    pub fn to_metadata_yaml(&self) -> String {
        yaml::emit(
            &MapBuilder::new()
                .kv("rosbag2_bagfile_information", self.to_node())
                .build(),
        )
    }

    /// Parse `metadata.yaml` text (with the `rosbag2_bagfile_information` root).
    pub fn from_metadata_yaml(text: &str) -> Result<BagMetadata, MetadataError> {
        let v: serde_yaml::Value =
            serde_yaml::from_str(text).map_err(|e| merr("", format!("not YAML: {e}")))?;
        let inner = v
            .get("rosbag2_bagfile_information")
            .ok_or_else(|| merr("rosbag2_bagfile_information", "missing"))?;
        Self::from_value(inner)
    }

    /// Parse a `serialized_metadata` text (no root key).
    pub fn from_serialized(text: &str) -> Result<BagMetadata, MetadataError> {
        let v: serde_yaml::Value =
            serde_yaml::from_str(text).map_err(|e| merr("", format!("not YAML: {e}")))?;
        Self::from_value(&v)
    }

    /// Parse the metadata map.
    pub fn from_value(v: &serde_yaml::Value) -> Result<BagMetadata, MetadataError> {
        let req = |v: &serde_yaml::Value,
                   path: &str,
                   k: &str|
         -> Result<serde_yaml::Value, MetadataError> {
            v.get(k)
                .cloned()
                .ok_or_else(|| merr(format!("{path}{k}"), "missing"))
        };
        let int = |v: &serde_yaml::Value, path: &str, k: &str| -> Result<i64, MetadataError> {
            let x = req(v, path, k)?;
            x.as_i64()
                .or_else(|| x.as_u64().map(|u| u.min(i64::MAX as u64) as i64))
                .ok_or_else(|| merr(format!("{path}{k}"), "not an integer"))
        };
        let string =
            |v: &serde_yaml::Value, path: &str, k: &str| -> Result<String, MetadataError> {
                match req(v, path, k)? {
                    serde_yaml::Value::String(s) => Ok(s),
                    serde_yaml::Value::Null => Ok(String::new()),
                    serde_yaml::Value::Number(n) => Ok(n.to_string()),
                    serde_yaml::Value::Bool(b) => Ok(b.to_string()),
                    _ => Err(merr(format!("{path}{k}"), "not a string")),
                }
            };
        let version = int(v, "", "version")?;
        if !(1..=METADATA_VERSION as i64).contains(&version) {
            return Err(merr(
                "version",
                format!("{version} is not a rosbag2 metadata version this reader knows (1..=9)"),
            ));
        }
        let version = version as u32;
        let mut md = BagMetadata {
            version,
            storage_identifier: string(v, "", "storage_identifier")?,
            duration_ns: int(&req(v, "", "duration")?, "duration.", "nanoseconds")?,
            starting_time_ns: int(
                &req(v, "", "starting_time")?,
                "starting_time.",
                "nanoseconds_since_epoch",
            )?,
            message_count: int(v, "", "message_count")?.max(0) as u64,
            ..BagMetadata::default()
        };
        let topics = req(v, "", "topics_with_message_count")?;
        if let Some(seq) = topics.as_sequence() {
            for (i, t) in seq.iter().enumerate() {
                let p = format!("topics_with_message_count[{i}].");
                let tm = req(t, &p, "topic_metadata")?;
                let pm = format!("{p}topic_metadata.");
                let qos_v = tm
                    .get("offered_qos_profiles")
                    .cloned()
                    .unwrap_or(serde_yaml::Value::Null);
                let offered = qos::parse_offered_qos_value(&qos_v).map_err(|e| {
                    merr(
                        format!(
                            "{pm}offered_qos_profiles{}",
                            if e.field.is_empty() {
                                String::new()
                            } else {
                                e.field.clone()
                            }
                        ),
                        e.problem,
                    )
                })?;
                md.topics_with_message_count.push(TopicInformation {
                    topic_metadata: TopicMetadata {
                        name: string(&tm, &pm, "name")?,
                        type_name: string(&tm, &pm, "type")?,
                        serialization_format: string(&tm, &pm, "serialization_format")?,
                        offered_qos_profiles: offered,
                        type_description_hash: if tm.get("type_description_hash").is_some() {
                            string(&tm, &pm, "type_description_hash")?
                        } else {
                            String::new()
                        },
                    },
                    message_count: int(t, &p, "message_count")?.max(0) as u64,
                });
            }
        } else if !topics.is_null() {
            return Err(merr("topics_with_message_count", "not a sequence"));
        }
        if let Some(seq) = v.get("relative_file_paths").and_then(|x| x.as_sequence()) {
            for (i, p) in seq.iter().enumerate() {
                md.relative_file_paths.push(
                    p.as_str()
                        .ok_or_else(|| merr(format!("relative_file_paths[{i}]"), "not a string"))?
                        .to_string(),
                );
            }
        }
        if v.get("compression_format").is_some() {
            md.compression_format = string(v, "", "compression_format")?;
        }
        if v.get("compression_mode").is_some() {
            md.compression_mode = string(v, "", "compression_mode")?;
        }
        if let Some(seq) = v.get("files").and_then(|x| x.as_sequence()) {
            for (i, f) in seq.iter().enumerate() {
                let p = format!("files[{i}].");
                md.files.push(FileInformation {
                    path: string(f, &p, "path")?,
                    starting_time_ns: int(
                        &req(f, &p, "starting_time")?,
                        &format!("{p}starting_time."),
                        "nanoseconds_since_epoch",
                    )?,
                    duration_ns: int(
                        &req(f, &p, "duration")?,
                        &format!("{p}duration."),
                        "nanoseconds",
                    )?,
                    message_count: int(f, &p, "message_count")?.max(0) as u64,
                });
            }
        }
        if let Some(m) = v.get("custom_data").and_then(|x| x.as_mapping()) {
            for (k, val) in m {
                let k = k
                    .as_str()
                    .map(str::to_string)
                    .unwrap_or_else(|| format!("{k:?}"));
                let val = match val {
                    serde_yaml::Value::String(s) => s.clone(),
                    serde_yaml::Value::Null => String::new(),
                    other => serde_yaml::to_string(other)
                        .unwrap_or_default()
                        .trim()
                        .to_string(),
                };
                md.custom_data.insert(k, val);
            }
        }
        if v.get("ros_distro").is_some() {
            md.ros_distro = string(v, "", "ros_distro")?;
        }
        Ok(md)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qos::*;

    #[test]
    fn v9_round_trip_and_layout() {
        let md = BagMetadata {
            relative_file_paths: vec!["b_0.mcap".into()],
            files: vec![FileInformation {
                path: "b_0.mcap".into(),
                starting_time_ns: 5,
                duration_ns: 7,
                message_count: 2,
            }],
            duration_ns: 7,
            starting_time_ns: 5,
            message_count: 2,
            topics_with_message_count: vec![TopicInformation {
                topic_metadata: TopicMetadata {
                    name: "/imu".into(),
                    type_name: "sensor_msgs/msg/Imu".into(),
                    serialization_format: "cdr".into(),
                    offered_qos_profiles: vec![QosProfile::default()],
                    type_description_hash: "RIHS01_00".into(),
                },
                message_count: 2,
            }],
            ros_distro: "jazzy".into(),
            ..BagMetadata::default()
        };
        let text = md.to_metadata_yaml();
        assert!(text.starts_with("rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n  duration:\n    nanoseconds: 7\n"));
        assert!(text.contains("\n        offered_qos_profiles:\n          - history: keep_last\n            depth: 10\n            reliability: reliable\n"));
        assert!(text.ends_with("  custom_data: ~\n  ros_distro: jazzy"));
        assert_eq!(BagMetadata::from_metadata_yaml(&text).unwrap(), md);
        assert_eq!(
            BagMetadata::from_serialized(&md.to_serialized()).unwrap(),
            md
        );
    }

    #[test]
    fn errors_name_the_field() {
        let e = BagMetadata::from_metadata_yaml("rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n  duration:\n    nanoseconds: x\n").unwrap_err();
        assert_eq!(e.field, "duration.nanoseconds");
        let e = BagMetadata::from_metadata_yaml("a: 1").unwrap_err();
        assert_eq!(e.field, "rosbag2_bagfile_information");
    }
}
