//! The flight-test recorder: `morphwing record` / `morphwing node recorder`.
//!
//! - Records every topic on the ROS graph by default, whatever its type: raw CDR as received
//!   (no type needed at compile time). Topics are discovered every `--polling-interval` (100 ms,
//!   as rosbag2) from DDS endpoint discovery; new topics are picked up as they appear. The topic
//!   filter is rosbag2 Jazzy's (`--topics`, `-e/--regex`, `-x/--exclude-regex`,
//!   `--exclude-topics`, hidden topics only with `--include-hidden-topics`); `/rosout` and
//!   `/parameter_events` are recorded, as `ros2 bag record -a` does. Service topics are not.
//! - Subscription QoS: rosbag2's rule (reliable only if every publisher offers reliable,
//!   transient local only if every publisher does); the publishers' offered profiles go into the
//!   channel metadata and metadata.yaml (Jazzy's format), with the type hash they announce.
//! - Bags are rosbag2 Jazzy bag directories written by [`morphwing_bag`] on a writer thread
//!   with a bounded queue ([`morphwing_bag::ThreadedWriter`]): the DDS readers never block on
//!   the disk; a full queue drops and counts (reported at the end). Schemas: built-in
//!   definitions for morphwing's and the standard types, else the `.msg` files under
//!   `AMENT_PREFIX_PATH`, else an empty schema, as rosbag2.
//! - Crash safety: at most `--flush-interval` (1 s) of data is lost on SIGKILL or power loss;
//!   `morphwing bag recover DIR` rebuilds the index and metadata.yaml. SIGINT/SIGTERM close the
//!   bag cleanly. A full disk stops the recording with an error naming the file and offset and
//!   leaves a recoverable bag.
//! - Live loads: the recorder runs [`morphwing_report::LoadsProcessor`] on what it records,
//!   publishes `/loads/load_factor` and `/loads/events`, and writes both into the bag itself
//!   (it never subscribes to them). At the end it writes the report next to the bag
//!   (`<DIR>/report/`: report.md, report.json, SVG plots) by running the offline report over the
//!   closed bag, and prints the summary.
//!
//! Times: log_time = receive time by the node's clock (system time, or `/clock` with
//! `use_sim_time`), ns since the epoch; publish_time = the writer's DDS source timestamp.

pub mod discovery;
pub mod ingest;
pub mod live_loads;

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use morphwing_bag::definitions::DefinitionSource;
use morphwing_bag::threaded::DEFAULT_QUEUE_LEN;
use morphwing_bag::writer::ZSTD_DEFAULT_LEVEL;
use morphwing_bag::{
    BagError, BagSummary, BagWriter, Compression, Schema, ThreadedWriter, TopicInfo, WriterOptions,
};
use morphwing_msgs::msg::{LoadFactor, OverloadEvent};
use morphwing_report::builder::OutputPaths;
use morphwing_report::{FlightReport, LoadsArgs, LoadsProcessor, ReportBuilder, ReportOptions};
use morphwing_ros::shutdown::Shutdown;
use morphwing_ros::{NodeSpec, RosArgs, RosNode, qos};
use regex::Regex;

use crate::discovery::{Skip, TopicFilter, TopicOffer, request_qos, topics_from_writers};
use crate::ingest::{Ingest, LoadsIn, TopicCounters};
use crate::live_loads::{EVENTS_HISTORY_DEPTH, LiveLoads, LoadsPublishers};

/// Errors of the recorder.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// A bad option.
    #[error("{option}: {message}")]
    Option {
        /// The option.
        option: String,
        /// What was wrong.
        message: String,
    },
    /// ROS plumbing or DDS.
    #[error(transparent)]
    Ros(#[from] morphwing_ros::RosError),
    /// The bag (names the file and byte offset; a full disk says the bag is recoverable).
    #[error(transparent)]
    Bag(#[from] BagError),
    /// The report at the end (the bag itself is complete).
    #[error("the bag is complete, but its report failed: {0}")]
    Report(#[from] morphwing_report::ReportError),
    /// Signal handling or a thread could not be set up.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The bag writer failed while recording (e.g. the disk is full); the recording was stopped.
    #[error("recording stopped: {message}; the bag in {} holds everything written before it (run `morphwing bag recover {}` if it was not closed)", dir.display(), dir.display())]
    WriterFailed {
        /// The bag directory.
        dir: PathBuf,
        /// The writer's error.
        message: String,
    },
}

/// Chunk compression of `--compression`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CompressionArg {
    /// No compression (rosbag2's MCAP default).
    None,
    /// zstd chunks (what `--storage-preset-profile zstd_fast` and friends write).
    Zstd,
    /// LZ4 frame chunks.
    Lz4,
}

/// Default subscription history depth (our choice: 1000 samples = 0.1 s of a 10 kHz stream
/// buffered between two takes; rosbag2 uses 10, which loses samples in bursts).
pub const DEFAULT_SUBSCRIPTION_DEPTH: usize = 1000;
/// Capacity of the loads thread's input queue, messages (our choice: 1 s of 65 kHz input).
pub const LOADS_QUEUE_LEN: usize = 65_536;
/// Default node name (rosbag2's is `rosbag2_recorder`).
pub const DEFAULT_NODE_NAME: &str = "morphwing_recorder";

/// Options of `morphwing record` and `morphwing node recorder`. Names follow `ros2 bag record`
/// (Jazzy) where it has the option.
#[derive(Debug, Clone, clap::Args)]
pub struct RecordArgs {
    /// Bag directory to create (default: rosbag2_YYYY_MM_DD-HH_MM_SS in the current directory,
    /// local time, as ros2 bag record).
    #[arg(short = 'o', long = "output", value_name = "DIR")]
    pub output: Option<PathBuf>,
    /// Topics to record (default: every topic).
    #[arg(long, num_args = 1.., value_name = "TOPIC")]
    pub topics: Vec<String>,
    /// Record every topic (the default when neither --topics nor --regex is given).
    #[arg(short = 'a', long)]
    pub all: bool,
    /// Record the topics whose name contains a match of this regular expression (with
    /// --topics: listed or matching).
    #[arg(short = 'e', long, value_name = "REGEX")]
    pub regex: Option<String>,
    /// Do not record the topics whose name contains a match of this regular expression.
    #[arg(
        short = 'x',
        long = "exclude",
        alias = "exclude-regex",
        value_name = "REGEX"
    )]
    pub exclude: Option<String>,
    /// Do not record these topics.
    #[arg(long, num_args = 1.., value_name = "TOPIC")]
    pub exclude_topics: Vec<String>,
    /// Record hidden topics too (a name token starting with `_`).
    #[arg(long)]
    pub include_hidden_topics: bool,
    /// Split the bag when a file reaches this size, bytes (0: no split).
    #[arg(short = 'b', long, value_name = "BYTES", default_value_t = 0)]
    pub max_bag_size: u64,
    /// Split the bag when a file spans this long, s (0: no split).
    #[arg(short = 'd', long, value_name = "S", default_value_t = 0.0)]
    pub max_bag_duration: f64,
    /// Chunk compression.
    #[arg(long, value_enum, default_value = "none")]
    pub compression: CompressionArg,
    /// zstd level (-5 fastest .. 19 smallest; libmcap's default 1).
    #[arg(long, value_name = "LEVEL", default_value_t = ZSTD_DEFAULT_LEVEL, allow_negative_numbers = true)]
    pub compression_level: i32,
    /// At most this much data is lost if the recorder is killed or the power fails, s.
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub flush_interval: f64,
    /// Chunk size, bytes (rosbag2's MCAP default 786432).
    #[arg(long, value_name = "BYTES")]
    pub chunk_size: Option<u64>,
    /// The recorder's node name.
    #[arg(long, value_name = "NAME", default_value = DEFAULT_NODE_NAME)]
    pub node_name: String,
    /// Time between two looks for new topics, ms.
    #[arg(short = 'p', long, value_name = "MS", default_value_t = 100)]
    pub polling_interval: u64,
    /// Writer queue, messages (memory bound while the disk is slow; full = dropped and counted).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_QUEUE_LEN)]
    pub queue_size: usize,
    /// History depth of the subscriptions.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_SUBSCRIPTION_DEPTH)]
    pub subscription_depth: usize,
    /// KEY=VALUE pairs stored in metadata.yaml custom_data.
    #[arg(long, num_args = 1.., value_name = "KEY=VALUE")]
    pub custom_data: Vec<String>,
    /// Stop after this long, s (default: until SIGINT/SIGTERM).
    #[arg(long, value_name = "S")]
    pub max_duration: Option<f64>,
    /// Do not run the live loads monitor (then /loads/* topics are recorded like any other).
    #[arg(long)]
    pub no_loads: bool,
    /// Do not write the report at the end.
    #[arg(long)]
    pub no_report: bool,
    /// Where the report goes (default: <DIR>/report).
    #[arg(long, value_name = "DIR")]
    pub report_dir: Option<PathBuf>,
    /// Limits, filter and topics of the loads monitor and the report.
    #[command(flatten)]
    pub loads: LoadsArgs,
}

/// rosbag2's default bag name: `rosbag2_YYYY_MM_DD-HH_MM_SS` in local time.
pub fn default_bag_name() -> String {
    let now = morphwing_ros::clock::system_now_ns() / 1_000_000_000;
    let t: libc::time_t = now as libc::time_t;
    // SAFETY: localtime_r writes into the tm we pass and reads the time_t; both are valid.
    let mut tm: libc::tm = unsafe { std::mem::zeroed() };
    let ok = unsafe { !libc::localtime_r(&t, &mut tm).is_null() };
    if ok {
        format!(
            "rosbag2_{:04}_{:02}_{:02}-{:02}_{:02}_{:02}",
            tm.tm_year + 1900,
            tm.tm_mon + 1,
            tm.tm_mday,
            tm.tm_hour,
            tm.tm_min,
            tm.tm_sec
        )
    } else {
        format!("rosbag2_{now}")
    }
}

fn opt_err(option: &str, message: impl Into<String>) -> RecorderError {
    RecorderError::Option {
        option: option.into(),
        message: message.into(),
    }
}

fn regex_opt(option: &str, re: &Option<String>) -> Result<Option<Regex>, RecorderError> {
    match re {
        None => Ok(None),
        Some(r) if r.is_empty() => Ok(None),
        Some(r) => Regex::new(r)
            .map(Some)
            .map_err(|e| opt_err(option, format!("invalid regular expression {r:?}: {e}"))),
    }
}

/// Everything checked before the bag is created.
struct Config {
    dir: PathBuf,
    writer: WriterOptions,
    filter: TopicFilter,
    report: ReportOptions,
    report_dir: Option<PathBuf>,
    loads: bool,
    polling: Duration,
    queue: usize,
    depth: usize,
    max_duration: Option<Duration>,
}

impl Config {
    fn new(a: &RecordArgs) -> Result<Config, RecorderError> {
        let dir = a
            .output
            .clone()
            .unwrap_or_else(|| PathBuf::from(default_bag_name()));
        if !a.flush_interval.is_finite() || a.flush_interval <= 0.0 {
            return Err(opt_err(
                "--flush-interval",
                format!(
                    "must be a positive number of seconds, got {}",
                    a.flush_interval
                ),
            ));
        }
        if !a.max_bag_duration.is_finite() || a.max_bag_duration < 0.0 {
            return Err(opt_err(
                "--max-bag-duration",
                format!("must be >= 0 s, got {}", a.max_bag_duration),
            ));
        }
        if a.polling_interval == 0 {
            return Err(opt_err("--polling-interval", "must be at least 1 ms"));
        }
        if a.queue_size == 0 {
            return Err(opt_err("--queue-size", "must be at least 1"));
        }
        let max_duration = match a.max_duration {
            None => None,
            Some(s) if s.is_finite() && s > 0.0 => Some(Duration::from_secs_f64(s)),
            Some(s) => {
                return Err(opt_err(
                    "--max-duration",
                    format!("must be a positive number of seconds, got {s}"),
                ));
            }
        };
        let mut custom = BTreeMap::new();
        for kv in &a.custom_data {
            let Some((k, v)) = kv.split_once('=') else {
                return Err(opt_err("--custom-data", format!("{kv:?} is not KEY=VALUE")));
            };
            custom.insert(k.to_string(), v.to_string());
        }
        let compression = match a.compression {
            CompressionArg::None => Compression::None,
            CompressionArg::Zstd => {
                if !(-7..=22).contains(&a.compression_level) {
                    return Err(opt_err(
                        "--compression-level",
                        format!("zstd levels are -7..=22, got {}", a.compression_level),
                    ));
                }
                Compression::Zstd {
                    level: a.compression_level,
                }
            }
            CompressionArg::Lz4 => Compression::Lz4,
        };
        let mut writer = WriterOptions {
            compression,
            flush_interval: Duration::from_secs_f64(a.flush_interval),
            max_bag_size: (a.max_bag_size > 0).then_some(a.max_bag_size),
            max_bag_duration: (a.max_bag_duration > 0.0)
                .then(|| Duration::from_secs_f64(a.max_bag_duration)),
            custom_data: custom,
            library: format!("morphwing_recorder {}", env!("CARGO_PKG_VERSION")),
            ..WriterOptions::default()
        };
        if let Some(c) = a.chunk_size {
            writer.chunk_size = c;
        }
        if let Some(m) = writer.max_bag_size
            && m < morphwing_bag::writer::MIN_SPLIT_SIZE
        {
            return Err(opt_err(
                "--max-bag-size",
                format!(
                    "{m} bytes is below the minimum split size of {} bytes",
                    morphwing_bag::writer::MIN_SPLIT_SIZE
                ),
            ));
        }
        let report = a.loads.options()?;
        let own_topics = if a.no_loads {
            Vec::new()
        } else {
            vec![
                report.loads_topics.load_factor.clone(),
                report.loads_topics.events.clone(),
            ]
        };
        let filter = TopicFilter {
            topics: a.topics.clone(),
            regex: if a.all {
                None
            } else {
                regex_opt("--regex", &a.regex)?
            },
            exclude: regex_opt("--exclude", &a.exclude)?,
            exclude_topics: a.exclude_topics.clone(),
            include_hidden: a.include_hidden_topics,
            own_topics,
        };
        let filter = if a.all {
            TopicFilter {
                topics: Vec::new(),
                ..filter
            }
        } else {
            filter
        };
        let report_dir = if a.no_report {
            None
        } else {
            Some(a.report_dir.clone().unwrap_or_else(|| dir.join("report")))
        };
        Ok(Config {
            dir,
            writer,
            filter,
            report,
            report_dir,
            loads: !a.no_loads,
            polling: Duration::from_millis(a.polling_interval),
            queue: a.queue_size,
            depth: a.subscription_depth.max(1),
            max_duration,
        })
    }
}

/// A subscribed topic.
struct Recorded {
    type_name: String,
    counters: Arc<TopicCounters>,
    task: tokio::task::JoinHandle<()>,
    requested_reliable: bool,
    warned_qos: bool,
}

/// What a recording did.
#[derive(Debug, Clone)]
pub struct RecordSummary {
    /// The closed bag.
    pub bag: BagSummary,
    /// Per topic: (received, dropped).
    pub topics: BTreeMap<String, (u64, u64)>,
    /// Loads outputs written.
    pub loads_outputs: u64,
    /// Loads inputs not evaluated live (queue full).
    pub loads_dropped: u64,
    /// The report, if written.
    pub report: Option<FlightReport>,
}

/// Records until SIGINT/SIGTERM (or `--max-duration`), then closes the bag, writes the report
/// and prints the summary to stdout.
///
/// # Errors
/// Bad options (before anything is created), ROS/DDS set-up, the bag (a full disk: the bag up
/// to the error is on disk and recoverable), the report.
pub async fn run_record(args: RecordArgs, ros: RosArgs) -> Result<(), RecorderError> {
    let s = record(args, ros).await?;
    print_summary(&s);
    Ok(())
}

fn print_summary(s: &RecordSummary) {
    let md = &s.bag.metadata;
    println!(
        "Bag: {} ({} file{}, {} messages, {:.1} s, {} bytes)",
        s.bag.dir.display(),
        s.bag.files.len(),
        if s.bag.files.len() == 1 { "" } else { "s" },
        md.message_count,
        md.duration_ns as f64 * 1e-9,
        s.bag.bytes
    );
    let dropped: u64 = s.topics.values().map(|(_, d)| d).sum();
    if dropped > 0 {
        println!("Dropped (writer queue full): {dropped} messages:");
        for (t, (_, d)) in s.topics.iter().filter(|(_, (_, d))| *d > 0) {
            println!("  {t}: {d}");
        }
    } else {
        println!("Dropped: none");
    }
    if let Some(r) = &s.report {
        print!("{}", r.text_summary());
    }
}

/// [`run_record`] without the printing: returns what was recorded.
///
/// # Errors
/// See [`run_record`].
pub async fn record(args: RecordArgs, ros: RosArgs) -> Result<RecordSummary, RecorderError> {
    let cfg = Config::new(&args)?;
    let shutdown = Shutdown::on_signals().map_err(|source| RecorderError::Io {
        what: "installing the SIGINT/SIGTERM handlers".into(),
        source,
    })?;
    let mut node = RosNode::new(NodeSpec::new(&args.node_name, "/"), &ros)?;
    node.start()?;
    let clock = node.clock().clone();

    let writer = BagWriter::create(&cfg.dir, cfg.writer.clone())?;
    tracing::info!(
        "recording to {} (flush interval {:.3} s)",
        cfg.dir.display(),
        cfg.writer.flush_interval.as_secs_f64()
    );
    let tw = Arc::new(ThreadedWriter::spawn(
        writer,
        cfg.queue,
        cfg.writer.flush_interval,
    ));

    // Live loads.
    let (loads_tx, live) = if cfg.loads {
        let proc = LoadsProcessor::with_topics(
            cfg.report.limits.clone(),
            cfg.report.filter,
            cfg.report.loads_topics.clone(),
        );
        for (topic, ty, def) in proc.output_topics() {
            tw.add_topic(TopicInfo {
                name: topic.to_string(),
                type_name: ty.to_string(),
                serialization_format: "cdr".into(),
                offered_qos_profiles: vec![if ty
                    == <OverloadEvent as morphwing_msgs::RosMessage>::TYPE_NAME
                {
                    events_offer()
                } else {
                    load_factor_offer()
                }],
                type_description_hash: String::new(),
                schema: Some(Schema::ros2msg(def)),
            })?;
        }
        let lt = &cfg.report.loads_topics;
        let lf_pub = node.publisher::<LoadFactor>(&lt.load_factor, &qos::default_profile())?;
        let mut events_qos = qos::latched();
        events_qos.history = ros2_client::qos::History::KeepLast {
            depth: EVENTS_HISTORY_DEPTH,
        };
        let ev_pub = node.publisher::<OverloadEvent>(&lt.events, &events_qos)?;
        let (tx, rx) = std::sync::mpsc::sync_channel::<LoadsIn>(LOADS_QUEUE_LEN);
        let live = LiveLoads::start(
            proc,
            rx,
            tw.clone(),
            Some(LoadsPublishers {
                load_factor: lf_pub,
                events: ev_pub,
            }),
        )
        .map_err(|source| RecorderError::Io {
            what: "starting the loads thread".into(),
            source,
        })?;
        (Some(tx), Some(live))
    } else {
        (None, None)
    };
    let ingest = Arc::new(Ingest::new(tw.clone(), loads_tx, clock));
    let loads_inputs: HashMap<String, morphwing_report::loads::LoadsInput> = if cfg.loads {
        let t = &cfg.report.loads_topics;
        [
            (t.imu.clone(), morphwing_report::loads::LoadsInput::Imu),
            (
                t.airdata.clone(),
                morphwing_report::loads::LoadsInput::Airdata,
            ),
            (
                t.lock_status.clone(),
                morphwing_report::loads::LoadsInput::LockStatus,
            ),
        ]
        .into_iter()
        .collect()
    } else {
        HashMap::new()
    };

    let mut defs = DefinitionSource::from_env().with_known(morphwing_msgs::definition_for);
    let mut recorded: BTreeMap<String, Recorded> = BTreeMap::new();
    let mut skipped: HashSet<String> = HashSet::new();
    let stop = Shutdown::new();
    let started = Instant::now();
    let mut tick = tokio::time::interval(cfg.polling);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut failure: Option<String> = None;
    let participant = node.context().domain_participant();
    loop {
        tokio::select! {
            _ = shutdown.wait() => break,
            _ = tick.tick() => {}
        }
        if let Some(e) = tw.last_error() {
            tracing::error!("bag writer: {e}; stopping the recording");
            failure = Some(e);
            break;
        }
        if cfg.max_duration.is_some_and(|d| started.elapsed() >= d) {
            tracing::info!("--max-duration reached");
            break;
        }
        let topics = topics_from_writers(&participant.discovered_writers());
        for (name, offer) in topics {
            if let Some(r) = recorded.get_mut(&name) {
                check_qos(&name, r, &offer);
                continue;
            }
            if skipped.contains(&name) {
                continue;
            }
            match cfg.filter.check(&offer) {
                Ok(()) => {}
                Err(skip) => {
                    match &skip {
                        Skip::SeveralTypes(t) => tracing::error!(
                            "topic {name} has more than one type ({}); only topics with one type are recorded",
                            t.join(", ")
                        ),
                        Skip::Own => {
                            // Our own loads publisher is discovered too: warn only about others.
                            let own = rustdds::RTPSEntity::guid(&participant).prefix;
                            let dds_name = format!("rt{name}");
                            let others = participant
                                .discovered_writers()
                                .iter()
                                .filter(|w| {
                                    w.publication_topic_data.topic_name == dds_name
                                        && w.writer_proxy.remote_writer_guid.prefix != own
                                })
                                .count();
                            if others > 0 {
                                tracing::warn!(
                                    "topic {name} has another publisher, but the recorder writes its own {name} into the bag (its live loads monitor); the other publisher's messages are not recorded (use --no-loads to record them)"
                                );
                            }
                        }
                        Skip::Hidden => tracing::debug!(
                            "hidden topic {name} not recorded (--include-hidden-topics)"
                        ),
                        _ => tracing::debug!("topic {name} not selected"),
                    }
                    skipped.insert(name);
                    continue;
                }
            }
            match subscribe(
                &node,
                &offer,
                &mut defs,
                &tw,
                &ingest,
                loads_inputs.get(&name).copied(),
                cfg.depth,
                &stop,
            ) {
                Ok(r) => {
                    recorded.insert(name, r);
                }
                Err(e) => {
                    tracing::error!("cannot record {name}: {e}");
                    skipped.insert(name);
                }
            }
        }
    }

    // Stop: the reader tasks drain what DDS already holds, then the loads thread finishes,
    // then the bag is closed.
    stop.trigger();
    for r in recorded.values_mut() {
        let h = &mut r.task;
        if tokio::time::timeout(Duration::from_secs(2), h)
            .await
            .is_err()
        {
            tracing::warn!("a reader task did not stop in 2 s");
        }
    }
    ingest.close_loads();
    let live_summary = match live {
        Some(l) => {
            let h = tokio::task::spawn_blocking(move || l.join());
            Some(h.await.unwrap_or_default())
        }
        None => None,
    };
    let loads_dropped = ingest.loads_dropped.load(Ordering::Relaxed);
    drop(ingest);
    let tw = Arc::try_unwrap(tw).map_err(|_| RecorderError::WriterFailed {
        dir: cfg.dir.clone(),
        message: "the bag writer is still in use".into(),
    })?;
    let closed = tokio::task::spawn_blocking(move || tw.close())
        .await
        .map_err(|e| RecorderError::WriterFailed {
            dir: cfg.dir.clone(),
            message: format!("closing thread failed: {e}"),
        })?;
    let bag = match (closed, failure) {
        (Ok(b), None) => b,
        (Ok(_), Some(f)) => {
            return Err(RecorderError::WriterFailed {
                dir: cfg.dir.clone(),
                message: f,
            });
        }
        (Err(e), f) => {
            return Err(RecorderError::WriterFailed {
                dir: cfg.dir.clone(),
                message: match f {
                    Some(f) => format!("{f}; closing: {e}"),
                    None => e.to_string(),
                },
            });
        }
    };
    let topics: BTreeMap<String, (u64, u64)> = recorded
        .iter()
        .map(|(k, r)| {
            (
                k.clone(),
                (
                    r.counters.received.load(Ordering::Relaxed),
                    r.counters.dropped.load(Ordering::Relaxed),
                ),
            )
        })
        .collect();
    tracing::info!(
        "bag closed: {} messages on {} topics",
        bag.metadata.message_count,
        bag.metadata.topics_with_message_count.len()
    );
    if let Some(l) = &live_summary {
        tracing::info!(
            "live loads: {} LoadFactor and {} OverloadEvent messages ({} samples rejected, {} IMU messages without acceleration)",
            l.load_factors,
            l.events,
            l.counters.samples_rejected,
            l.counters.imu_without_acceleration
        );
    }
    let report = match &cfg.report_dir {
        Some(dir) => Some(report_of_bag(&bag.dir, &cfg.report, dir)?),
        None => None,
    };
    Ok(RecordSummary {
        bag,
        topics,
        loads_outputs: live_summary.map_or(0, |l| l.load_factors + l.events),
        loads_dropped,
        report,
    })
}

/// The offered QoS recorded for `/loads/load_factor` (rclcpp default: reliable, volatile,
/// keep last 10), in rosbag2's form.
fn load_factor_offer() -> morphwing_bag::QosProfile {
    use morphwing_bag::qos::{Durability, History, Reliability};
    morphwing_bag::QosProfile {
        history: History::KeepLast,
        depth: 10,
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        ..morphwing_bag::QosProfile::default()
    }
}

/// The offered QoS recorded for `/loads/events` (reliable, transient local, keep last
/// [`EVENTS_HISTORY_DEPTH`]), in rosbag2's form.
fn events_offer() -> morphwing_bag::QosProfile {
    use morphwing_bag::qos::{Durability, History, Reliability};
    morphwing_bag::QosProfile {
        history: History::KeepLast,
        depth: EVENTS_HISTORY_DEPTH as u64,
        reliability: Reliability::Reliable,
        durability: Durability::TransientLocal,
        ..morphwing_bag::QosProfile::default()
    }
}

fn check_qos(name: &str, r: &mut Recorded, offer: &TopicOffer) {
    if r.warned_qos {
        return;
    }
    if let Some(t) = offer.types.iter().find(|t| **t != r.type_name) {
        tracing::error!(
            "topic {name} now also has type {t}; only {} is recorded",
            r.type_name
        );
        r.warned_qos = true;
    }
    if r.requested_reliable
        && offer
            .offers
            .iter()
            .any(|o| o.reliability != morphwing_bag::qos::Reliability::Reliable)
    {
        tracing::warn!(
            "topic {name}: a best-effort publisher joined after the recorder subscribed reliably; its messages are not received (as rosbag2: the subscription QoS is chosen once)"
        );
        r.warned_qos = true;
    }
}

#[allow(clippy::too_many_arguments)]
fn subscribe(
    node: &RosNode,
    offer: &TopicOffer,
    defs: &mut DefinitionSource,
    tw: &Arc<ThreadedWriter>,
    ingest: &Arc<Ingest>,
    loads: Option<morphwing_report::loads::LoadsInput>,
    depth: usize,
    stop: &Shutdown,
) -> Result<Recorded, RecorderError> {
    let type_name = offer.types[0].clone();
    let loads = match loads {
        Some(input) if !same_type(input.type_name(), &type_name) => {
            tracing::error!(
                "topic {} is a loads input and must be {}, but its type is {type_name}: recorded, not evaluated",
                offer.name,
                input.type_name()
            );
            None
        }
        other => other,
    };
    let schema = defs.find(&type_name);
    if schema.is_none() {
        tracing::warn!(
            "no definition found for {type_name} (topic {}): recorded with an empty schema, as rosbag2 does",
            offer.name
        );
    }
    let hash = offer
        .type_hash
        .clone()
        .or_else(|| defs.type_hash(&type_name))
        .unwrap_or_default();
    tw.add_topic(TopicInfo {
        name: offer.name.clone(),
        type_name: type_name.clone(),
        serialization_format: "cdr".into(),
        offered_qos_profiles: offer.offers.clone(),
        type_description_hash: hash,
        schema,
    })?;
    let q = request_qos(&offer.offers, depth);
    let requested_reliable = matches!(
        q.reliability,
        ros2_client::qos::Reliability::Reliable { .. }
    );
    let sub = node.raw_subscription(&offer.name, &type_name, &q)?;
    tracing::info!(
        "recording {} ({type_name}, {}, {})",
        offer.name,
        if requested_reliable {
            "reliable"
        } else {
            "best effort"
        },
        if q.durability == ros2_client::qos::Durability::TransientLocal {
            "transient local"
        } else {
            "volatile"
        }
    );
    let counters = Arc::new(TopicCounters::default());
    let c2 = counters.clone();
    let ing = ingest.clone();
    let stop = stop.clone();
    let topic: Arc<str> = Arc::from(offer.name.as_str());
    let task = tokio::spawn(async move {
        let take_all = |ing: &Ingest| {
            loop {
                match sub.try_take() {
                    Ok(Some(s)) => ing.record(&topic, loads, &c2, s.source_time_ns, s.data),
                    Ok(None) => break,
                    Err(e) => {
                        tracing::warn!("{e}");
                        break;
                    }
                }
            }
        };
        loop {
            tokio::select! {
                r = sub.next() => match r {
                    Ok(s) => ing.record(&topic, loads, &c2, s.source_time_ns, s.data),
                    Err(e) => {
                        tracing::warn!("{e}");
                        tokio::time::sleep(Duration::from_millis(10)).await;
                    }
                },
                _ = stop.wait() => break,
            }
            take_all(&ing);
        }
        take_all(&ing);
    });
    Ok(Recorded {
        type_name,
        counters,
        task,
        requested_reliable,
        warned_qos: false,
    })
}

/// `pkg/msg/T` and `pkg/T` name the same type.
fn same_type(a: &str, b: &str) -> bool {
    a == b || a.replace("/msg/", "/") == b.replace("/msg/", "/")
}

/// The report of a closed bag, written into `out_dir` (the same code as `morphwing report`).
///
/// # Errors
/// The bag cannot be read; a report file cannot be written.
pub fn report_of_bag(
    bag: &Path,
    opts: &ReportOptions,
    out_dir: &Path,
) -> Result<FlightReport, morphwing_report::ReportError> {
    let mut b = ReportBuilder::new(opts.clone());
    morphwing_report::feed_bag(&mut b, bag, false)?;
    b.finish(&OutputPaths {
        out_dir: Some(out_dir.to_path_buf()),
        plots_dir: None,
    })
}

/// Options of `morphwing bag recover`.
#[derive(Debug, Clone, clap::Args)]
pub struct RecoverArgs {
    /// The bag directory (or a single .mcap file) to recover.
    pub path: PathBuf,
    /// Print the recovery report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Recovers a bag directory after a crash ([`morphwing_bag::recover`]): rebuilds fully indexed
/// files and metadata.yaml from what is on disk, and prints what was kept and dropped.
///
/// # Errors
/// The bag cannot be read or rewritten (names the file and offset).
pub fn run_recover(args: RecoverArgs, out: &mut dyn std::io::Write) -> Result<(), RecorderError> {
    let rep = morphwing_bag::recover(&args.path)?;
    let io = |e: std::io::Error| RecorderError::Io {
        what: "writing to stdout".into(),
        source: e,
    };
    if args.json {
        let j = serde_json::to_string_pretty(&rep).unwrap_or_else(|_| "{}".into());
        writeln!(out, "{j}").map_err(io)?;
        return Ok(());
    }
    writeln!(
        out,
        "{}: {} messages in {} file{}{}",
        args.path.display(),
        rep.messages,
        rep.files.len(),
        if rep.files.len() == 1 { "" } else { "s" },
        if rep.metadata.is_some() {
            "; metadata.yaml written"
        } else {
            ""
        }
    )
    .map_err(io)?;
    for f in &rep.files {
        writeln!(
            out,
            "  {}: {:?}, {} messages kept, {} -> {} bytes, {} bytes dropped{}",
            f.path.display(),
            f.action,
            f.messages,
            f.size_before,
            f.size_after,
            f.bytes_dropped,
            f.backup
                .as_ref()
                .map(|b| format!(", original kept as {}", b.display()))
                .unwrap_or_default()
        )
        .map_err(io)?;
        for d in &f.dropped {
            writeln!(out, "    dropped at byte {}: {}", d.offset, d.reason).map_err(io)?;
        }
    }
    Ok(())
}
