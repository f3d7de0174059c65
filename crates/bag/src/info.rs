//! `ros2 bag info` for our reader: [`BagInfo`] with a text rendering in the layout of rosbag2
//! Jazzy's `format_bag_meta_data` (rosbag2_py/src/rosbag2_py/format_bag_metadata.cpp) and a JSON
//! rendering. Dates are shown in UTC (rosbag2 uses the local time zone).
//!
//! After rosbag2's fields the text adds what `ros2 bag info` leaves out: chunk compression, the
//! offered QoS per topic (and the QoS a player would publish with), per-file indexing state, and
//! any damage found.

use crate::metadata::NO_START_TIME;
use crate::qos::QosProfile;
use crate::reader::BagReader;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// One storage file.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct InfoFile {
    /// File name (relative to the bag directory) or path.
    pub path: String,
    /// Size, bytes.
    pub size: u64,
    /// Messages.
    pub message_count: u64,
    /// Earliest log time, ns.
    pub start_time_ns: Option<u64>,
    /// Latest log time, ns.
    pub end_time_ns: Option<u64>,
    /// Whether its summary was intact.
    pub indexed: bool,
    /// Chunk compressions (`""` = none).
    pub compressions: Vec<String>,
    /// Chunks.
    pub chunk_count: u64,
}

/// One topic.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct InfoTopic {
    /// Name.
    pub name: String,
    /// Type.
    #[serde(rename = "type")]
    pub type_name: String,
    /// Messages.
    pub message_count: u64,
    /// Serialization format.
    pub serialization_format: String,
    /// Offered QoS profiles as recorded.
    pub offered_qos_profiles: Vec<QosProfile>,
    /// QoS the player publishes with (rosbag2's rule).
    pub playback_qos: QosProfile,
    /// Whether the recorded profiles agreed (else playback uses the default).
    pub recorded_profiles_agree: bool,
    /// Type hash.
    pub type_description_hash: String,
    /// Schema encoding (`ros2msg`, `ros2idl`, empty).
    pub schema_encoding: String,
}

/// One service (from service event topics).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct InfoService {
    /// Service name.
    pub name: String,
    /// Service type.
    #[serde(rename = "type")]
    pub type_name: String,
    /// Event messages.
    pub event_count: u64,
    /// Serialization format.
    pub serialization_format: String,
}

/// What `ros2 bag info` shows, and more.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BagInfo {
    /// The bag directory or file.
    pub path: PathBuf,
    /// Storage files.
    pub files: Vec<InfoFile>,
    /// Size of the bag directory's files (or of the single file), bytes.
    pub bag_size: u64,
    /// Storage id, `mcap`.
    pub storage_identifier: String,
    /// ROS distribution (`unknown` if not recorded).
    pub ros_distro: String,
    /// Duration, ns.
    pub duration_ns: u64,
    /// Start, ns since the Unix epoch (i64::MAX without messages, as rosbag2).
    pub start_time_ns: i64,
    /// End, ns since the Unix epoch.
    pub end_time_ns: i64,
    /// Messages, service events excluded (as rosbag2).
    pub message_count: u64,
    /// Topics (service event topics excluded).
    pub topics: Vec<InfoTopic>,
    /// Services.
    pub services: Vec<InfoService>,
    /// rosbag2 compression format/mode from the metadata (file/message compression).
    pub compression_format: String,
    /// rosbag2 compression mode.
    pub compression_mode: String,
    /// MCAP chunk compressions in use.
    pub chunk_compressions: Vec<String>,
    /// `custom_data`.
    pub custom_data: std::collections::BTreeMap<String, String>,
    /// Damage and other problems found.
    pub problems: Vec<String>,
    /// Whether `recover` would change something.
    pub needs_recovery: bool,
}

/// rosbag2_cpp `is_service_event_topic`.
pub fn is_service_event_topic(name: &str, type_name: &str) -> bool {
    name.len() > "/_service_event".len()
        && name.ends_with("/_service_event")
        && type_name.len() > "_Event".len()
        && type_name.contains("/srv/")
        && type_name.ends_with("_Event")
}

impl BagInfo {
    /// Gather the information from an opened bag.
    pub fn from_reader(r: &BagReader) -> BagInfo {
        let path = r.dir().map(PathBuf::from).unwrap_or_else(|| {
            r.files()
                .first()
                .map(|f| f.path.clone())
                .unwrap_or_default()
        });
        let files: Vec<InfoFile> = r
            .files()
            .iter()
            .map(|f| InfoFile {
                path: if r.dir().is_some() {
                    f.path
                        .file_name()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_default()
                } else {
                    f.path.display().to_string()
                },
                size: f.size,
                message_count: f.message_count,
                start_time_ns: f.start_time,
                end_time_ns: f.end_time,
                indexed: f.indexed,
                compressions: f.compressions.iter().cloned().collect(),
                chunk_count: f.chunk_count,
            })
            .collect();
        let bag_size = match r.dir() {
            Some(d) => std::fs::read_dir(d)
                .map(|it| {
                    it.filter_map(|e| e.ok())
                        .filter_map(|e| e.metadata().ok())
                        .filter(|m| m.is_file())
                        .map(|m| m.len())
                        .sum()
                })
                .unwrap_or(0),
            None => files.iter().map(|f| f.size).sum(),
        };
        let md = r.metadata_yaml().cloned().or_else(|| r.rosbag2_record());
        let mut topics = Vec::new();
        let mut services = Vec::new();
        let mut service_msgs = 0;
        for t in r.topics() {
            if is_service_event_topic(&t.name, &t.type_name) {
                service_msgs += t.message_count;
                services.push(InfoService {
                    name: t.name.trim_end_matches("/_service_event").to_string(),
                    type_name: t.type_name.trim_end_matches("_Event").to_string(),
                    event_count: t.message_count,
                    serialization_format: t.serialization_format.clone(),
                });
                continue;
            }
            let (q, agree) = t.playback_qos();
            topics.push(InfoTopic {
                name: t.name.clone(),
                type_name: t.type_name.clone(),
                message_count: t.message_count,
                serialization_format: t.serialization_format.clone(),
                offered_qos_profiles: t.offered_qos_profiles.clone(),
                playback_qos: q,
                recorded_profiles_agree: agree,
                type_description_hash: t.type_description_hash.clone(),
                schema_encoding: t
                    .schema
                    .as_ref()
                    .map(|s| s.encoding.clone())
                    .unwrap_or_default(),
            });
        }
        let (start, end) = match (r.start_time(), r.end_time()) {
            (Some(a), Some(b)) => (a as i64, b as i64),
            _ => (NO_START_TIME, NO_START_TIME),
        };
        let mut cc: Vec<String> = files
            .iter()
            .flat_map(|f| f.compressions.iter().cloned())
            .collect();
        cc.sort();
        cc.dedup();
        BagInfo {
            path,
            bag_size,
            storage_identifier: "mcap".into(),
            ros_distro: md
                .as_ref()
                .map(|m| m.ros_distro.clone())
                .filter(|d| !d.is_empty())
                .unwrap_or_else(|| "unknown".into()),
            duration_ns: (end - start).max(0) as u64,
            start_time_ns: start,
            end_time_ns: end,
            message_count: r.message_count() - service_msgs,
            files,
            topics,
            services,
            compression_format: md
                .as_ref()
                .map(|m| m.compression_format.clone())
                .unwrap_or_default(),
            compression_mode: md
                .as_ref()
                .map(|m| m.compression_mode.clone())
                .unwrap_or_default(),
            chunk_compressions: cc,
            custom_data: md.map(|m| m.custom_data).unwrap_or_default(),
            problems: r.problems(),
            needs_recovery: r.needs_recovery(),
        }
    }

    /// JSON rendering.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// Text rendering: `ros2 bag info`'s layout, then the extra sections.
    pub fn to_text(&self) -> String {
        const IND: usize = 19;
        let pad = " ".repeat(IND);
        let mut s = String::from("\n");
        s.push_str("Files:             ");
        if self.files.is_empty() {
            s.push('\n');
        }
        for (i, f) in self.files.iter().enumerate() {
            if i > 0 {
                s.push_str(&pad);
            }
            s.push_str(&f.path);
            s.push('\n');
        }
        s.push_str(&format!(
            "Bag size:          {}\n",
            format_file_size(self.bag_size)
        ));
        s.push_str(&format!("Storage id:        {}\n", self.storage_identifier));
        s.push_str(&format!("ROS Distro:        {}\n", self.ros_distro));
        s.push_str(&format!(
            "Duration:          {}s\n",
            time_in_sec(self.duration_ns as i64)
        ));
        s.push_str(&format!(
            "Start:             {}\n",
            format_time_point(self.start_time_ns)
        ));
        s.push_str(&format!(
            "End:               {}\n",
            format_time_point(self.end_time_ns)
        ));
        s.push_str(&format!("Messages:          {}\n", self.message_count));
        s.push_str("Topic information: ");
        if self.topics.is_empty() {
            s.push('\n');
        }
        for (i, t) in self.topics.iter().enumerate() {
            if i > 0 {
                s.push_str(&pad);
            }
            s.push_str(&format!(
                "Topic: {} | Type: {} | Count: {} | Serialization Format: {}\n",
                t.name, t.type_name, t.message_count, t.serialization_format
            ));
        }
        s.push_str(&format!("Service:           {}\n", self.services.len()));
        s.push_str("Service information: ");
        for (i, v) in self.services.iter().enumerate() {
            if i > 0 {
                s.push_str(&" ".repeat(IND + 2));
            }
            s.push_str(&format!(
                "Service: {} | Type: {} | Event Count: {} | Serialization Format: {}\n",
                v.name, v.type_name, v.event_count, v.serialization_format
            ));
        }
        if self.services.is_empty() {
            s.push('\n');
        }
        // Extras.
        let comp = if self.chunk_compressions.iter().all(|c| c.is_empty()) {
            "none".to_string()
        } else {
            self.chunk_compressions
                .iter()
                .map(|c| if c.is_empty() { "none" } else { c.as_str() })
                .collect::<Vec<_>>()
                .join(", ")
        };
        s.push_str(&format!("Chunk compression: {comp}\n"));
        if !self.compression_format.is_empty() {
            s.push_str(&format!(
                "Compression:       {} ({})\n",
                self.compression_format, self.compression_mode
            ));
        }
        s.push_str("Topic QoS:         ");
        if self.topics.is_empty() {
            s.push('\n');
        }
        for (i, t) in self.topics.iter().enumerate() {
            if i > 0 {
                s.push_str(&pad);
            }
            let offered = if t.offered_qos_profiles.is_empty() {
                "none recorded".to_string()
            } else {
                t.offered_qos_profiles
                    .iter()
                    .map(qos_short)
                    .collect::<Vec<_>>()
                    .join("; ")
            };
            s.push_str(&format!(
                "{} | Offered: {} | Playback: {}{}\n",
                t.name,
                offered,
                qos_short(&t.playback_qos),
                if t.recorded_profiles_agree {
                    ""
                } else {
                    " (profiles disagree: default)"
                }
            ));
        }
        s.push_str("Indexed files:     ");
        let idx: Vec<String> = self
            .files
            .iter()
            .map(|f| {
                format!(
                    "{}: {}",
                    f.path,
                    if f.indexed { "yes" } else { "no (scanned)" }
                )
            })
            .collect();
        s.push_str(&idx.join(&format!("\n{pad}")));
        s.push('\n');
        if !self.problems.is_empty() {
            s.push_str("Problems:          ");
            s.push_str(&self.problems.join(&format!("\n{pad}")));
            s.push('\n');
            if self.needs_recovery {
                s.push_str(&format!(
                    "{pad}(run `morphwing bag recover {}` to rebuild the index)\n",
                    self.path.display()
                ));
            }
        }
        s
    }
}

fn qos_short(q: &QosProfile) -> String {
    let hist = match q.history {
        crate::qos::History::KeepLast => format!("keep_last({})", q.depth),
        h => h.as_str().to_string(),
    };
    format!(
        "{}, {}, {}",
        q.reliability.as_str(),
        q.durability.as_str(),
        hist
    )
}

/// rosbag2's `format_file_size`: B, KiB, MiB, GiB, TiB with one decimal above bytes.
pub fn format_file_size(size: u64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut s = size as f64;
    let mut i = 0;
    while s >= 1024.0 && i < 4 {
        s /= 1024.0;
        i += 1;
    }
    if i == 0 {
        format!("{} {}", s as u64, units[0])
    } else {
        format!("{:.1} {}", s, units[i])
    }
}

fn time_in_sec(ns: i64) -> String {
    let secs = ns.div_euclid(1_000_000_000);
    let frac = ns.rem_euclid(1_000_000_000);
    format!("{secs}.{frac:09}")
}

/// `Mon dd YYYY HH:MM:SS.nnnnnnnnn (sec.nnnnnnnnn)` as rosbag2 prints it (`%b %e %Y`), in UTC.
pub fn format_time_point(ns: i64) -> String {
    const MON: [&str; 12] = [
        "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
    ];
    let secs = ns.div_euclid(1_000_000_000);
    let frac = ns.rem_euclid(1_000_000_000);
    let (y, m, d) = morphwing_msgs::time::civil_from_days(secs.div_euclid(86_400));
    let tod = secs.rem_euclid(86_400);
    format!(
        "{} {:>2} {} {:02}:{:02}:{:02}.{:09} ({})",
        MON[(m - 1) as usize],
        d,
        y,
        tod / 3600,
        tod % 3600 / 60,
        tod % 60,
        frac,
        time_in_sec(ns)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rosbag2_formats() {
        assert_eq!(format_file_size(12880), "12.6 KiB");
        assert_eq!(format_file_size(999), "999 B");
        assert_eq!(
            format_time_point(1585866235112411371),
            "Apr  2 2020 22:23:55.112411371 (1585866235.112411371)"
        );
        assert_eq!(time_in_sec(4531096768), "4.531096768");
        assert!(is_service_event_topic(
            "/s/_service_event",
            "test_msgs/srv/BasicTypes_Event"
        ));
        assert!(!is_service_event_topic("/topic", "std_msgs/msg/String"));
    }
}
