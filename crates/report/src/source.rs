//! Report sources (a bag directory, a single `.mcap` file, a MAVLink `.tlog`) and the
//! `morphwing report` command.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use morphwing_bag::reader::ReadOptions;
use morphwing_bag::{BagReader, MessageFilter};
use morphwing_loads::{FilterSpec, Limits};
use morphwing_mavlink::offline::{OfflineConfig, convert_tlog};

use crate::builder::{
    DEFAULT_LINK_TOPIC, DEFAULT_STATE_TOPIC, FlightReport, LinkInfo, OutputPaths, ReportBuilder,
    ReportOptions, VehicleInfo,
};
use crate::error::{ReportError, Result};
use crate::loads::{
    DEFAULT_AIRDATA_TOPIC, DEFAULT_DEPLOYMENT_TOPIC, DEFAULT_EVENTS_TOPIC, DEFAULT_IMU_TOPIC,
    DEFAULT_LOAD_FACTOR_TOPIC, DEFAULT_LOCK_STATUS_TOPIC, LoadsTopics,
};

/// The namespace the MAVLink bridge publishes in by default; a tlog's conversion is put there
/// so that its topics are those of a live recording (`/uav/imu/data`, ...).
pub const DEFAULT_TLOG_NAMESPACE: &str = "/uav";

/// The MCAP magic (spec: `0x89 M C A P 0x30 \r \n`).
const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// What an input path is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// A rosbag2 bag directory.
    BagDir,
    /// A single MCAP file.
    Mcap,
    /// A MAVLink telemetry log.
    Tlog,
}

impl InputKind {
    /// `bag`, `mcap` or `tlog`.
    pub fn as_str(self) -> &'static str {
        match self {
            InputKind::BagDir => "bag",
            InputKind::Mcap => "mcap",
            InputKind::Tlog => "tlog",
        }
    }
}

/// Decides what `path` is: a directory is a bag; a file starting with the MCAP magic or named
/// `*.mcap` is MCAP; `*.tlog` is a tlog.
///
/// # Errors
/// [`ReportError::Input`] if the path does not exist or is none of these.
pub fn detect(path: &Path) -> Result<InputKind> {
    let meta = std::fs::metadata(path).map_err(|e| ReportError::Input {
        path: path.to_path_buf(),
        message: format!("cannot open: {e}"),
    })?;
    if meta.is_dir() {
        return Ok(InputKind::BagDir);
    }
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if ext == "tlog" {
        return Ok(InputKind::Tlog);
    }
    let mut head = [0u8; 8];
    let n = std::fs::File::open(path)
        .and_then(|mut f| {
            use std::io::Read;
            f.read(&mut head)
        })
        .map_err(|e| ReportError::Input {
            path: path.to_path_buf(),
            message: format!("cannot read: {e}"),
        })?;
    if ext == "mcap" || (n == 8 && &head == MCAP_MAGIC) {
        return Ok(InputKind::Mcap);
    }
    Err(ReportError::Input {
        path: path.to_path_buf(),
        message: "not a bag directory, an .mcap file (no MCAP magic at byte 0) or a .tlog file"
            .into(),
    })
}

/// Options for a tlog input.
#[derive(Debug, Clone)]
pub struct TlogOptions {
    /// Namespace of the converted topics (`/uav`).
    pub namespace: String,
    /// The vehicle's system id (MAVROS `target_system_id`).
    pub target_sysid: u8,
}

impl Default for TlogOptions {
    fn default() -> Self {
        TlogOptions {
            namespace: DEFAULT_TLOG_NAMESPACE.into(),
            target_sysid: 1,
        }
    }
}

fn progress_bar(total: u64, enabled: bool, what: &str) -> ProgressBar {
    if !enabled || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template(
        "{msg} [{bar:40}] {bytes}/{total_bytes} ({bytes_per_sec}, {eta})",
    ) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_message(what.to_string());
    pb
}

/// Streams a bag directory or `.mcap` file into `b` (log-time order across files). Damage is
/// noted in the builder (file and offset) and reading goes on with what is valid after it.
///
/// # Errors
/// [`ReportError::Bag`] if nothing in it can be read at all.
pub fn feed_bag(b: &mut ReportBuilder, path: &Path, progress: bool) -> Result<()> {
    let kind = if path.is_dir() { "bag" } else { "mcap" };
    let total = std::fs::metadata(path)
        .map(|m| {
            if m.is_dir() {
                std::fs::read_dir(path)
                    .map(|it| {
                        it.filter_map(|e| e.ok())
                            .filter_map(|e| e.metadata().ok())
                            .filter(|m| m.is_file())
                            .map(|m| m.len())
                            .sum()
                    })
                    .unwrap_or(0)
            } else {
                m.len()
            }
        })
        .unwrap_or(0);
    let scan = progress_bar(total, progress, "indexing");
    let scan2 = scan.clone();
    let ro = ReadOptions {
        progress: Some(Arc::new(move |done, tot| {
            scan2.set_length(tot);
            scan2.set_position(done);
        })),
    };
    let reader = BagReader::open_with(path, &ro)?;
    scan.finish_and_clear();
    let files: Vec<PathBuf> = reader.files().iter().map(|f| f.path.clone()).collect();
    b.set_source(path, kind, files);
    let open_problems = reader.problems();
    let types: Vec<String> = reader
        .topics()
        .iter()
        .map(|t| t.type_name.clone())
        .collect();
    let mut it = reader.messages(&MessageFilter::all());
    let pb = progress_bar(it.bytes_total(), progress, "reading");
    let mut n = 0u64;
    let mut stream_problems = Vec::new();
    while let Some(item) = it.next() {
        match item {
            Ok(m) => {
                let ty = types.get(m.topic_index).map_or("", String::as_str);
                b.push(&m.topic, ty, m.log_time, &m.data);
            }
            Err(e) => {
                tracing::warn!("{e}");
                let msg = e.to_string();
                b.problem(e.path().map(Path::to_path_buf), e.offset(), msg.clone());
                stream_problems.push(msg);
            }
        }
        n += 1;
        if n.is_multiple_of(8192) {
            pb.set_position(it.bytes_read());
        }
    }
    pb.set_position(it.bytes_read());
    pb.finish_and_clear();
    for p in open_problems {
        if !stream_problems.contains(&p) {
            b.problem(None, None, p);
        }
    }
    Ok(())
}

/// Streams a tlog through the bridge's own offline conversion
/// ([`morphwing_mavlink::offline::convert_tlog`]) into `b`; the vehicle and the link statistics
/// come from the conversion's summary.
///
/// # Errors
/// [`ReportError::Tlog`] if the file cannot be read (damage inside it is only noted).
pub fn feed_tlog(
    b: &mut ReportBuilder,
    path: &Path,
    topts: &TlogOptions,
    progress: bool,
) -> Result<()> {
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let pb = progress_bar(size, progress, "converting");
    let mut cfg = OfflineConfig::default();
    cfg.converter.target_sysid = topts.target_sysid;
    cfg.stats.target_sysid = topts.target_sysid;
    let ns = topts.namespace.trim_end_matches('/').to_string();
    b.set_source(path, "tlog", vec![path.to_path_buf()]);
    let mut name_cache: std::collections::HashMap<&'static str, String> =
        std::collections::HashMap::new();
    let summary = convert_tlog(
        path,
        &cfg,
        None,
        |stamp, out| {
            let topic = name_cache.entry(out.topic).or_insert_with(|| {
                if out.topic.starts_with('/') {
                    out.topic.to_string()
                } else {
                    format!("{ns}/{}", out.topic)
                }
            });
            b.push_converted(topic, stamp.max(0) as u64, &out.msg);
        },
        |done, _| pb.set_position(done),
    )?;
    pb.finish_and_clear();
    if let Some(v) = &summary.vehicle {
        b.set_vehicle(VehicleInfo::from_state(v));
    }
    let mut link = LinkInfo::from_snapshot(&summary.link);
    // The damaged stretches of the file (junk between records, a record cut short) are bytes
    // the link delivered that did not parse; the tlog reader skips them before the link
    // statistics see any frame, so they are counted here.
    link.parse_errors += summary.tlog.damaged;
    b.set_link(link);
    b.set_tlog_stats(summary.tlog.clone());
    for d in &summary.damage {
        b.problem(Some(path.to_path_buf()), None, d.clone());
    }
    Ok(())
}

/// Builds the report of `path` (bag directory, `.mcap` or `.tlog`) and writes its files where
/// `out` says. Damage does not stop it: the report covers every valid message and lists the
/// damage ([`FlightReport::has_problems`]).
///
/// # Errors
/// The input cannot be opened at all; a report file cannot be written.
pub fn report_path(
    path: &Path,
    opts: &ReportOptions,
    tlog: &TlogOptions,
    out: &OutputPaths,
    progress: bool,
) -> Result<FlightReport> {
    let kind = detect(path)?;
    let mut b = ReportBuilder::new(opts.clone());
    match kind {
        InputKind::BagDir | InputKind::Mcap => feed_bag(&mut b, path, progress)?,
        InputKind::Tlog => feed_tlog(&mut b, path, tlog, progress)?,
    }
    b.finish(out)
}

/// Topic names of the report inputs and of the loads outputs (shared by `morphwing report` and
/// `morphwing record`).
#[derive(Debug, Clone, clap::Args)]
pub struct TopicArgs {
    /// sensor_msgs/Imu topic the load factor is computed from (n_z = linear_acceleration.z / g0, FLU).
    #[arg(long, value_name = "TOPIC", default_value = DEFAULT_IMU_TOPIC)]
    pub imu_topic: String,
    /// morphwing_msgs/Airdata topic (airspeed for the V-n diagram).
    #[arg(long, value_name = "TOPIC", default_value = DEFAULT_AIRDATA_TOPIC)]
    pub airdata_topic: String,
    /// morphwing_msgs/LockStatus topic (wing released / locked).
    #[arg(long, value_name = "TOPIC", default_value = DEFAULT_LOCK_STATUS_TOPIC)]
    pub lock_status_topic: String,
    /// morphwing_msgs/WingDeploymentState topic.
    #[arg(long, value_name = "TOPIC", default_value = DEFAULT_DEPLOYMENT_TOPIC)]
    pub deployment_topic: String,
    /// morphwing_msgs/VehicleState topic.
    #[arg(long, value_name = "TOPIC", default_value = DEFAULT_STATE_TOPIC)]
    pub state_topic: String,
    /// morphwing_msgs/LinkStatus topic.
    #[arg(long, value_name = "TOPIC", default_value = DEFAULT_LINK_TOPIC)]
    pub link_topic: String,
    /// Topic of the published morphwing_msgs/LoadFactor.
    #[arg(long, value_name = "TOPIC", default_value = DEFAULT_LOAD_FACTOR_TOPIC)]
    pub load_factor_topic: String,
    /// Topic of the published morphwing_msgs/OverloadEvent.
    #[arg(long, value_name = "TOPIC", default_value = DEFAULT_EVENTS_TOPIC)]
    pub events_topic: String,
}

/// The limits and filter options (shared by `morphwing report` and `morphwing record`).
#[derive(Debug, Clone, clap::Args)]
pub struct LoadsArgs {
    /// Filter on n_z before the comparison: none | lowpass:<Hz> | moving-average:<s>
    /// (default: the limits file's monitor.filter, `none` in the shipped limits).
    #[arg(long, value_name = "SPEC")]
    pub filter: Option<FilterSpec>,
    /// Structural limits YAML (default: the paper's, crates/loads/config/limits.yaml).
    #[arg(long, value_name = "FILE")]
    pub limits: Option<PathBuf>,
    /// Topics.
    #[command(flatten)]
    pub topics: TopicArgs,
}

impl LoadsArgs {
    /// The report options these arguments give.
    ///
    /// # Errors
    /// [`ReportError::Loads`] naming the limits file, line and field.
    pub fn options(&self) -> Result<ReportOptions> {
        let limits = match &self.limits {
            Some(p) => Limits::from_yaml_file(p)?,
            None => Limits::paper(),
        };
        let t = &self.topics;
        Ok(ReportOptions {
            limits,
            filter: self.filter,
            loads_topics: LoadsTopics {
                imu: t.imu_topic.clone(),
                airdata: t.airdata_topic.clone(),
                lock_status: t.lock_status_topic.clone(),
                load_factor: t.load_factor_topic.clone(),
                events: t.events_topic.clone(),
            },
            deployment_topic: t.deployment_topic.clone(),
            state_topic: t.state_topic.clone(),
            link_topic: t.link_topic.clone(),
            ..ReportOptions::default()
        })
    }
}

/// Options of `morphwing report`.
#[derive(Debug, Clone, clap::Args)]
pub struct ReportArgs {
    /// A bag directory, an .mcap file or a MAVLink .tlog.
    pub path: PathBuf,
    /// Print the report as one JSON object (the report.json content) instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Write report.json, report.md and the SVG plots into this directory.
    #[arg(long, short = 'o', value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write the SVG plots (load_factor.svg, vn_diagram.svg, deployment.svg) into this
    /// directory (default: --out).
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
    /// Limits, filter and topics.
    #[command(flatten)]
    pub loads: LoadsArgs,
    /// Namespace the topics of a .tlog are converted into (the bridge's).
    #[arg(long, value_name = "NS", default_value = DEFAULT_TLOG_NAMESPACE)]
    pub tlog_namespace: String,
    /// The vehicle's MAVLink system id in a .tlog.
    #[arg(long, value_name = "SYSID", default_value_t = 1)]
    pub target_system: u8,
    /// No progress bar (it is shown only when stderr is a terminal anyway).
    #[arg(long)]
    pub no_progress: bool,
}

/// Runs `morphwing report`: prints the summary (or the JSON with `--json`) to `out`, writes
/// the files asked for. If the input was damaged the report is still printed and written, and
/// then [`ReportError::Damaged`] names each damage (file and byte offset).
///
/// # Errors
/// Bad options, an unreadable input, a file that cannot be written, or damage (see above).
pub fn run_report(args: ReportArgs, out: &mut dyn Write) -> Result<()> {
    let opts = args.loads.options()?;
    let tlog = TlogOptions {
        namespace: args.tlog_namespace.clone(),
        target_sysid: args.target_system,
    };
    let paths = OutputPaths {
        out_dir: args.out.clone(),
        plots_dir: args.plots.clone(),
    };
    let report = report_path(&args.path, &opts, &tlog, &paths, !args.no_progress)?;
    let io = |e: std::io::Error| ReportError::Write {
        path: PathBuf::from("<stdout>"),
        op: "write".into(),
        source: e,
    };
    if args.json {
        writeln!(out, "{}", report.to_json()).map_err(io)?;
    } else {
        write!(out, "{}", report.text_summary()).map_err(io)?;
    }
    out.flush().map_err(io)?;
    if report.has_problems() {
        let mut damage: Vec<String> = report
            .source
            .problems
            .iter()
            .map(|p| p.message.clone())
            .collect();
        if report.source.problems_not_listed > 0 {
            damage.push(format!("{} more", report.source.problems_not_listed));
        }
        return Err(ReportError::Damaged {
            path: args.path,
            damage,
            messages: report.source.messages,
            written: args.out.or(args.plots),
        });
    }
    Ok(())
}
