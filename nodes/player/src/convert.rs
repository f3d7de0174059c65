//! `morphwing convert IN OUT`: a MAVLink `.tlog` to a bag, or a bag's MAVLink frames back to a
//! `.tlog`.
//!
//! - `.tlog` -> bag directory: the live bridge's own processing
//!   ([`morphwing_mavlink::offline::convert_tlog`]) on the tlog's frames, stamped with the tlog
//!   times, so the bag has the topics the bridge publishes (`/uav/imu/data`, `/uav/mavlink/from`
//!   with every frame, `/uav/link` and `/diagnostics` once per second of tlog time, ...) with
//!   the same messages, schemas from morphwing_msgs, and the QoS the bridge offers
//!   ([`bridge_qos`]). Log time = publish time = the record's time. Plus `/loads/load_factor`
//!   and `/loads/events` from the IMU messages, computed by the same pipeline as the live
//!   recorder ([`morphwing_report::loads::LoadsProcessor`]) against `--limits` (default the
//!   paper's limits).
//! - bag (directory or `.mcap`) -> `.tlog`: every `MavlinkFrame` of `/uav/mavlink/from` (or
//!   `--topic`) written back as a tlog record, time = the frame's header stamp (the receive
//!   time; the log time when the stamp is 0), frame bytes unchanged: a tlog converted to a bag
//!   and back is byte-for-byte the original.
//!
//! The direction follows the input: a directory or a file starting with the MCAP magic is a
//! bag, anything else a tlog. Damage in the input (junk between tlog records, a damaged chunk)
//! is reported with its file and byte offset, everything valid is converted, and the command
//! exits non-zero at the end.

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use morphwing_bag::qos::{Durability, History, Liveliness, QosDuration, QosProfile, Reliability};
use morphwing_bag::{BagWriter, Compression, MessageFilter, Schema, TopicInfo, WriterOptions};
use morphwing_mavlink::convert::{Output, topics};
use morphwing_mavlink::offline::{OfflineConfig, TlogSummary, convert_tlog, tlog_record_of};
use morphwing_mavlink::tlog::TlogWriter;
use morphwing_msgs::RosMessage;
use morphwing_msgs::msg::MavlinkFrame;
use morphwing_report::loads::{LoadsOutput, LoadsProcessor, LoadsTopics};
use tracing::{info, warn};

use crate::PlayerError;

/// The MCAP file magic (MCAP spec: `\x89MCAP0\r\n`).
const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Default namespace of the bridge's topics: `/uav` (issue 6: `/uav/imu/data`, ...).
pub const DEFAULT_NAMESPACE: &str = "/uav";

/// Options of `morphwing convert`.
#[derive(Debug, Clone, clap::Args)]
pub struct ConvertArgs {
    /// Input: a .tlog, or a bag (directory or .mcap file).
    pub input: PathBuf,
    /// Output: a bag directory (from a tlog; must not exist or be empty), or a .tlog file
    /// (from a bag).
    pub output: PathBuf,
    /// Namespace of the converted topics (the bridge's namespace).
    #[arg(long, default_value = DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// Chunk compression of the bag: none, zstd, zstd_fast, zstd_small or lz4.
    #[arg(long, default_value = "none")]
    pub compression: String,
    /// Period of /uav/link and /diagnostics in tlog time [s] (the bridge's status period).
    #[arg(long, default_value_t = 1.0)]
    pub status_period: f64,
    /// Bag to tlog: the topic with the MAVLink frames (default: <namespace>/mavlink/from).
    #[arg(long)]
    pub topic: Option<String>,
    /// Overwrite an existing output .tlog.
    #[arg(long)]
    pub force: bool,
    /// Tlog to bag: the structural limits for /loads/* (a limits YAML; default the paper's,
    /// crates/loads/config/limits.yaml).
    #[arg(long)]
    pub limits: Option<PathBuf>,
    /// Tlog to bag: leave out /loads/load_factor and /loads/events.
    #[arg(long)]
    pub no_loads: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

fn io_err(path: &Path, op: &str, e: std::io::Error) -> PlayerError {
    PlayerError::Io {
        path: path.to_path_buf(),
        op: op.into(),
        source: e,
    }
}

fn is_bag(path: &Path) -> Result<bool, PlayerError> {
    if path.is_dir() {
        return Ok(true);
    }
    let mut f = std::fs::File::open(path).map_err(|e| io_err(path, "open", e))?;
    let mut head = [0u8; 8];
    let mut got = 0;
    while got < head.len() {
        match f.read(&mut head[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(io_err(path, "read", e)),
        }
    }
    Ok(got == 8 && &head == MCAP_MAGIC)
}

fn progress_bar(what: String) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(0);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {bytes}/{total_bytes} ({eta})")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what);
    bar
}

/// Converts between tlog and bag (see the module docs); writes a summary to `out`.
pub fn run_convert(args: ConvertArgs, out: &mut dyn Write) -> Result<(), PlayerError> {
    if is_bag(&args.input)? {
        bag_to_tlog(&args, out)
    } else {
        tlog_to_bag(&args, out)
    }
}

fn compression(name: &str) -> Result<WriterOptions, PlayerError> {
    let mut o = match name {
        "none" | "" => WriterOptions::default(),
        "zstd" => WriterOptions {
            compression: Compression::Zstd {
                level: morphwing_bag::writer::ZSTD_DEFAULT_LEVEL,
            },
            ..Default::default()
        },
        "zstd_fast" => WriterOptions::zstd_fast(),
        "zstd_small" => WriterOptions::zstd_small(),
        "lz4" => WriterOptions {
            compression: Compression::Lz4,
            ..Default::default()
        },
        other => {
            return Err(PlayerError::Invalid {
                what: "--compression".into(),
                problem: format!("{other:?} is not one of none, zstd, zstd_fast, zstd_small, lz4"),
            });
        }
    };
    // An offline conversion needs no power-loss safety: no fdatasync per flush.
    o.sync = false;
    Ok(o)
}

fn profile(reliability: Reliability, durability: Durability, depth: u64) -> QosProfile {
    QosProfile {
        history: History::KeepLast,
        depth,
        reliability,
        durability,
        deadline: QosDuration::INFINITE,
        lifespan: QosDuration::INFINITE,
        liveliness: Liveliness::Automatic,
        liveliness_lease_duration: QosDuration::INFINITE,
        avoid_ros_namespace_conventions: false,
    }
}

/// The QoS the MAVLink bridge offers on each of its topics (recorded as the bag's
/// `offered_qos_profiles`, so the player offers the same): the vehicle state latched
/// (`morphwing_ros::qos::latched`, reliable transient local depth 1, as MAVROS latches
/// `/mavros/state`); IMU, position, air data, battery and time reference as sensor data
/// (best effort, depth 5, as MAVROS's sensor plugins); everything else rclcpp's default
/// (reliable, volatile, depth 10).
pub fn bridge_qos(topic: &str) -> QosProfile {
    match topic {
        topics::STATE => profile(Reliability::Reliable, Durability::TransientLocal, 1),
        topics::IMU_DATA
        | topics::IMU_DATA_RAW
        | topics::GLOBAL
        | topics::REL_ALT
        | topics::AIRDATA
        | topics::BATTERY
        | topics::TIME_REFERENCE => profile(Reliability::BestEffort, Durability::Volatile, 5),
        _ => profile(Reliability::Reliable, Durability::Volatile, 10),
    }
}

/// The absolute name of a bridge topic (relative to `namespace` unless absolute).
pub fn topic_name(namespace: &str, topic: &str) -> String {
    if topic.starts_with('/') {
        topic.to_string()
    } else {
        let ns = namespace.trim_end_matches('/');
        let ns = if ns.starts_with('/') || ns.is_empty() {
            ns.to_string()
        } else {
            format!("/{ns}")
        };
        format!("{ns}/{topic}")
    }
}

/// What a tlog-to-bag conversion did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TlogToBag {
    /// The tlog.
    pub input: PathBuf,
    /// The bag written.
    pub bag: PathBuf,
    /// The tlog's summary (byte accounting, frames per message id, vehicle, link, damage).
    pub tlog: TlogSummary,
    /// Messages written per topic.
    pub topics: BTreeMap<String, u64>,
    /// Messages written in all.
    pub messages: u64,
    /// Bytes of the bag's storage files.
    pub bag_bytes: u64,
}

fn tlog_to_bag(args: &ConvertArgs, out: &mut dyn Write) -> Result<(), PlayerError> {
    let opts = compression(&args.compression)?;
    if !(args.status_period.is_finite() && args.status_period > 0.0) {
        return Err(PlayerError::Invalid {
            what: "--status-period".into(),
            problem: format!(
                "must be a number of seconds > 0, got {}",
                args.status_period
            ),
        });
    }
    let cfg = OfflineConfig {
        status_period: args.status_period,
        ..Default::default()
    };
    let mut loads = if args.no_loads {
        None
    } else {
        let limits = match &args.limits {
            Some(p) => {
                morphwing_loads::Limits::from_yaml_file(p).map_err(|e| PlayerError::Invalid {
                    what: "--limits".into(),
                    problem: e.to_string(),
                })?
            }
            None => morphwing_loads::Limits::paper(),
        };
        let topics = LoadsTopics {
            imu: topic_name(&args.namespace, topics::IMU_DATA),
            airdata: topic_name(&args.namespace, topics::AIRDATA),
            ..LoadsTopics::default()
        };
        Some(LoadsProcessor::with_topics(limits, None, topics))
    };
    let mut w = BagWriter::create(&args.output, opts)?;
    let defs = morphwing_bag::definitions::DefinitionSource::from_env();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut failure: Option<PlayerError> = None;
    let bar = progress_bar(format!("converting {}", args.input.display()));
    let mut write = |stamp: i64, o: Output| {
        if failure.is_some() {
            return;
        }
        let name = topic_name(&args.namespace, o.topic);
        let r = (|| -> Result<(), PlayerError> {
            if !w.has_topic(&name) {
                let type_name = o.msg.type_name();
                w.add_topic(TopicInfo {
                    name: name.clone(),
                    type_name: type_name.to_string(),
                    serialization_format: "cdr".into(),
                    offered_qos_profiles: vec![bridge_qos(o.topic)],
                    type_description_hash: defs.type_hash(type_name).unwrap_or_default(),
                    schema: Some(Schema::ros2msg(o.msg.definition())),
                })?;
            }
            let cdr = o.msg.to_cdr().map_err(|e| PlayerError::Invalid {
                what: format!("message on {name}"),
                problem: format!("cannot be serialized: {e}"),
            })?;
            let t = stamp.max(0) as u64;
            w.write(&name, t, t, &cdr)?;
            if let Some(l) = loads.as_mut() {
                match l.push_cdr(&name, o.msg.type_name(), t, &cdr) {
                    Ok(outs) => write_loads(&mut w, outs, &mut counts)?,
                    Err(e) => warn!("{e}"),
                }
            }
            Ok(())
        })();
        match r {
            Ok(()) => *counts.entry(name).or_default() += 1,
            Err(e) => failure = Some(e),
        }
    };
    let summary = convert_tlog(&args.input, &cfg, None, &mut write, |done, total| {
        bar.set_length(total);
        bar.set_position(done);
    });
    bar.finish_and_clear();
    let summary = match summary {
        Ok(s) => s,
        Err(e) => {
            // Keep what was converted: close the bag, then report.
            let _ = w.close();
            return Err(e.into());
        }
    };
    if let Some(e) = failure {
        let _ = w.close();
        return Err(e);
    }
    if let Some(l) = loads.as_mut() {
        let outs = l.finish();
        write_loads(&mut w, outs, &mut counts)?;
    }
    let closed = w.close()?;
    let res = TlogToBag {
        input: args.input.clone(),
        bag: args.output.clone(),
        messages: counts.values().sum(),
        topics: counts,
        bag_bytes: closed.bytes,
        tlog: summary,
    };
    write_summary(out, args.json, &res, || {
        let s = &res.tlog.tlog;
        let mut t = format!(
            "{} -> {}: {} tlog records ({} frame bytes, {} damaged bytes, {} bytes read), {} messages on {} topics, {} bytes\n",
            res.input.display(),
            res.bag.display(),
            s.records,
            s.frame_bytes,
            s.damaged_bytes,
            s.bytes_read,
            res.messages,
            res.topics.len(),
            res.bag_bytes
        );
        for (k, v) in &res.topics {
            t.push_str(&format!("  {k}: {v}\n"));
        }
        t
    })?;
    info!(
        "wrote {} ({} messages)",
        args.output.display(),
        res.messages
    );
    if !res.tlog.damage.is_empty() {
        return Err(PlayerError::Damaged {
            input: args.input.display().to_string(),
            done: "converted".into(),
            problems: res.tlog.damage.clone(),
        });
    }
    Ok(())
}

/// The QoS the recorder offers on `/loads/load_factor` (rclcpp default) and `/loads/events`
/// (reliable, transient local, depth 100: a late monitor gets the episodes so far).
pub fn loads_qos(type_name: &str) -> QosProfile {
    if type_name == morphwing_msgs::msg::OverloadEvent::TYPE_NAME {
        profile(Reliability::Reliable, Durability::TransientLocal, 100)
    } else {
        profile(Reliability::Reliable, Durability::Volatile, 10)
    }
}

fn write_loads(
    w: &mut BagWriter,
    outs: Vec<LoadsOutput>,
    counts: &mut BTreeMap<String, u64>,
) -> Result<(), PlayerError> {
    for o in outs {
        let name = o.topic.to_string();
        if !w.has_topic(&name) {
            w.add_topic(TopicInfo {
                name: name.clone(),
                type_name: o.type_name().to_string(),
                serialization_format: "cdr".into(),
                offered_qos_profiles: vec![loads_qos(o.type_name())],
                type_description_hash: String::new(),
                schema: Some(Schema::ros2msg(o.definition())),
            })?;
        }
        let cdr = o.to_cdr().map_err(|e| PlayerError::Invalid {
            what: format!("message on {name}"),
            problem: e.to_string(),
        })?;
        let t = o.stamp_ns.max(0) as u64;
        w.write(&name, t, t, &cdr)?;
        *counts.entry(name).or_default() += 1;
    }
    Ok(())
}

fn write_summary<T: serde::Serialize>(
    out: &mut dyn Write,
    json: bool,
    v: &T,
    text: impl FnOnce() -> String,
) -> Result<(), PlayerError> {
    let s = if json {
        serde_json::to_string_pretty(v).unwrap_or_default() + "\n"
    } else {
        text()
    };
    out.write_all(s.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| io_err(Path::new("<stdout>"), "writing", e))
}

/// What a bag-to-tlog conversion did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BagToTlog {
    /// The bag.
    pub input: PathBuf,
    /// The tlog written.
    pub tlog: PathBuf,
    /// The topic read.
    pub topic: String,
    /// Records written.
    pub records: u64,
    /// Frames per message id.
    pub msg_counts: BTreeMap<u32, u64>,
    /// Problems (damage in the bag, messages that are not MavlinkFrames).
    pub problems: Vec<String>,
}

fn bag_to_tlog(args: &ConvertArgs, out: &mut dyn Write) -> Result<(), PlayerError> {
    let r = crate::source::open_bag(&args.input, None)?;
    for p in r.problems() {
        warn!("{p}");
    }
    let topic = match &args.topic {
        Some(t) => t.clone(),
        None => topic_name(&args.namespace, topics::MAVLINK_FROM),
    };
    let Some(t) = r.topic(&topic) else {
        let frames: Vec<String> = r
            .topics()
            .iter()
            .filter(|t| t.type_name == MavlinkFrame::TYPE_NAME)
            .map(|t| t.name.clone())
            .collect();
        return Err(PlayerError::Invalid {
            what: args.input.display().to_string(),
            problem: format!(
                "the bag has no topic {topic}{}",
                if frames.is_empty() {
                    " and no morphwing_msgs/msg/MavlinkFrame topic".to_string()
                } else {
                    format!(
                        " (MavlinkFrame topics: {}; choose one with --topic)",
                        frames.join(", ")
                    )
                }
            ),
        });
    };
    if t.type_name != MavlinkFrame::TYPE_NAME {
        return Err(PlayerError::Invalid {
            what: format!("{}: topic {topic}", args.input.display()),
            problem: format!("has type {}, not {}", t.type_name, MavlinkFrame::TYPE_NAME),
        });
    }
    if args.output.exists() && !args.force {
        return Err(PlayerError::Invalid {
            what: args.output.display().to_string(),
            problem: "exists (use --force to overwrite)".into(),
        });
    }
    let mut w = TlogWriter::create(&args.output).map_err(|e| io_err(&args.output, "create", e))?;
    let bar = progress_bar(format!("converting {}", args.input.display()));
    let mut it = r.messages(&MessageFilter::topics([topic.clone()]));
    let mut problems = Vec::new();
    let mut counts: BTreeMap<u32, u64> = BTreeMap::new();
    let mut n = 0u64;
    while let Some(m) = it.next() {
        match m {
            Ok(m) => match MavlinkFrame::from_cdr(&m.data) {
                Ok(f) => {
                    let (mut ts, data) = tlog_record_of(&f);
                    if f.header.stamp.sec == 0 && f.header.stamp.nanosec == 0 {
                        ts = m.log_time / 1000;
                    }
                    w.write_frame(ts, data)
                        .map_err(|e| io_err(&args.output, "write", e))?;
                    *counts.entry(f.msgid).or_default() += 1;
                }
                Err(e) => problems.push(
                    PlayerError::Decode {
                        path: args.input.clone(),
                        topic: topic.clone(),
                        log_time_ns: m.log_time,
                        problem: format!("not a MavlinkFrame: {e}"),
                    }
                    .to_string(),
                ),
            },
            Err(e) => {
                warn!("{e}");
                problems.push(e.to_string());
            }
        }
        n += 1;
        if n.is_multiple_of(4096) {
            bar.set_length(it.bytes_total());
            bar.set_position(it.bytes_read());
        }
    }
    bar.finish_and_clear();
    let records = w.records();
    w.finish().map_err(|e| io_err(&args.output, "write", e))?;
    let res = BagToTlog {
        input: args.input.clone(),
        tlog: args.output.clone(),
        topic,
        records,
        msg_counts: counts,
        problems: problems.clone(),
    };
    write_summary(out, args.json, &res, || {
        format!(
            "{} ({}) -> {}: {} records\n",
            res.input.display(),
            res.topic,
            res.tlog.display(),
            res.records
        )
    })?;
    if !problems.is_empty() {
        return Err(PlayerError::Damaged {
            input: args.input.display().to_string(),
            done: "converted".into(),
            problems,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_qos() {
        assert_eq!(topic_name("/uav", "imu/data"), "/uav/imu/data");
        assert_eq!(topic_name("/uav/", "link"), "/uav/link");
        assert_eq!(topic_name("uav", "link"), "/uav/link");
        assert_eq!(topic_name("/", "link"), "/link");
        assert_eq!(topic_name("/uav", "/diagnostics"), "/diagnostics");
        assert_eq!(bridge_qos("state").durability, Durability::TransientLocal);
        assert_eq!(bridge_qos("imu/data").reliability, Reliability::BestEffort);
        assert_eq!(
            bridge_qos("mavlink/from").reliability,
            Reliability::Reliable
        );
    }
}
