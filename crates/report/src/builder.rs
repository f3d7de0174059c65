//! [`ReportBuilder`]: the flight-test report, streaming over any message source (a bag, an
//! `.mcap` file, a tlog's conversion, or the recorder's own bag at the end of a recording).
//!
//! Memory stays flat whatever the input size: the loads report keeps its figures and a bounded
//! plot series (`report.plot_buckets` in the limits), the event list is bounded
//! (`report.max_events`), the deployment keeps at most
//! [`crate::deployment::DEFAULT_MAX_POINTS_PER_UNIT`] points per unit, and the vehicle and link
//! are the last message of their topics.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use morphwing_loads::{FilterSpec, Limits, ReportSummary};
use morphwing_msgs::RosMessage;
use morphwing_msgs::msg::{LinkStatus, LockStatus, VehicleState, WingDeploymentState};
use serde::Serialize;

use crate::deployment::{DeploymentSummary, DeploymentTracker};
use crate::error::{ReportError, Result};
use crate::loads::{
    DEFAULT_DEPLOYMENT_TOPIC, LoadsCounters, LoadsInput, LoadsProcessor, LoadsTopics,
};
use crate::names::{mav_autopilot_name, mav_type_name, utc_iso};

/// Default vehicle-state topic (the bridge's latched `state` in `/uav`).
pub const DEFAULT_STATE_TOPIC: &str = "/uav/state";
/// Default link-statistics topic (the bridge's `link` in `/uav`, 1 Hz).
pub const DEFAULT_LINK_TOPIC: &str = "/uav/link";

/// Problems kept in the report one by one; more are counted (our choice: enough to see the
/// pattern of a damaged file without letting a garbage file grow the report without bound).
pub const MAX_LISTED_PROBLEMS: usize = 100;

/// Names of the report's output files.
pub mod files {
    /// The JSON report.
    pub const JSON: &str = "report.json";
    /// The Markdown report.
    pub const MARKDOWN: &str = "report.md";
    /// n_z against time with the limits and the episodes (drawn by morphwing_loads).
    pub const LOAD_FACTOR_SVG: &str = "load_factor.svg";
    /// The V-n diagram with the flight points (drawn by morphwing_loads).
    pub const VN_SVG: &str = "vn_diagram.svg";
    /// Deployment angles against time since release, with the lock instants.
    pub const DEPLOYMENT_SVG: &str = "deployment.svg";
}

/// Settings of a report.
#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// Structural limits.
    pub limits: Limits,
    /// Filter instead of the limits' `monitor.filter`.
    pub filter: Option<FilterSpec>,
    /// Loads topics.
    pub loads_topics: LoadsTopics,
    /// `morphwing_msgs/msg/WingDeploymentState` topic.
    pub deployment_topic: String,
    /// `morphwing_msgs/msg/VehicleState` topic.
    pub state_topic: String,
    /// `morphwing_msgs/msg/LinkStatus` topic.
    pub link_topic: String,
    /// Deployment plot points kept per unit.
    pub max_deployment_points: usize,
}

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions {
            limits: Limits::paper(),
            filter: None,
            loads_topics: LoadsTopics::default(),
            deployment_topic: DEFAULT_DEPLOYMENT_TOPIC.into(),
            state_topic: DEFAULT_STATE_TOPIC.into(),
            link_topic: DEFAULT_LINK_TOPIC.into(),
            max_deployment_points: crate::deployment::DEFAULT_MAX_POINTS_PER_UNIT,
        }
    }
}

/// The vehicle, from its last HEARTBEAT (VehicleState).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehicleInfo {
    /// MAV_TYPE value.
    pub vehicle_type: u8,
    /// MAV_TYPE name (`FIXED_WING`, ...).
    pub vehicle_type_name: String,
    /// MAV_AUTOPILOT value.
    pub autopilot: u8,
    /// MAV_AUTOPILOT name (`ARDUPILOTMEGA`, `PX4`, ...).
    pub autopilot_name: String,
    /// Flight mode name.
    pub mode: String,
    /// Armed.
    pub armed: bool,
    /// Connected (HEARTBEAT within the timeout) at the last state.
    pub connected: bool,
    /// MAV_STATE.
    pub system_status: u8,
    /// System id.
    pub sysid: u8,
    /// Component id.
    pub compid: u8,
    /// HEARTBEAT mavlink_version.
    pub mavlink_version: u8,
}

impl VehicleInfo {
    /// From a VehicleState message.
    pub fn from_state(s: &VehicleState) -> Self {
        VehicleInfo {
            vehicle_type: s.vehicle_type,
            vehicle_type_name: mav_type_name(s.vehicle_type),
            autopilot: s.autopilot,
            autopilot_name: mav_autopilot_name(s.autopilot),
            mode: s.mode.clone(),
            armed: s.armed,
            connected: s.connected,
            system_status: s.system_status,
            sysid: s.sysid,
            compid: s.compid,
            mavlink_version: s.mavlink_version,
        }
    }
}

/// Link statistics of one (sysid, compid).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PeerInfo {
    /// System id.
    pub sysid: u8,
    /// Component id.
    pub compid: u8,
    /// Valid frames.
    pub frames_received: u64,
    /// Lost by sequence gap.
    pub frames_lost: u64,
    /// frames_lost / (frames_received + frames_lost) \[1\].
    pub loss_fraction: f64,
    /// Checksum failures with this peer's header.
    pub crc_errors: u64,
}

/// Link health at the end of the data.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkInfo {
    /// Where the figures come from: `link topic <name>` or `tlog`.
    pub source: String,
    /// Link address.
    pub url: String,
    /// Connected at the end.
    pub connected: bool,
    /// Valid frames, all peers.
    pub frames_received: u64,
    /// Frames lost by sequence gap.
    pub frames_lost: u64,
    /// frames_lost / (frames_received + frames_lost) \[1\].
    pub loss_fraction: f64,
    /// Checksum errors.
    pub crc_errors: u64,
    /// Junk, truncated frames, bad lengths.
    pub parse_errors: u64,
    /// Frames with message ids the dialect does not know.
    pub unknown_msgids: u64,
    /// Frames rejected by signing.
    pub signature_errors: u64,
    /// Bytes read from the transport \[bytes\].
    pub bytes_received: u64,
    /// Transport re-opened after a drop.
    pub reconnects: u32,
    /// Per peer.
    pub peers: Vec<PeerInfo>,
}

impl LinkInfo {
    /// From a LinkStatus message.
    pub fn from_status(s: &LinkStatus, topic: &str) -> Self {
        LinkInfo {
            source: format!("link topic {topic}"),
            url: s.url.clone(),
            connected: s.connected,
            frames_received: s.frames_received,
            frames_lost: s.frames_lost,
            loss_fraction: s.loss_fraction,
            crc_errors: s.crc_errors,
            parse_errors: s.parse_errors,
            unknown_msgids: s.unknown_msgids,
            signature_errors: s.signature_errors,
            bytes_received: s.bytes_received,
            reconnects: s.reconnects,
            peers: s
                .peers
                .iter()
                .map(|p| PeerInfo {
                    sysid: p.sysid,
                    compid: p.compid,
                    frames_received: p.frames_received,
                    frames_lost: p.frames_lost,
                    loss_fraction: p.loss_fraction,
                    crc_errors: p.crc_errors,
                })
                .collect(),
        }
    }

    /// From the link statistics of a tlog conversion.
    pub fn from_snapshot(s: &morphwing_mavlink::stats::LinkSnapshot) -> Self {
        LinkInfo {
            source: "tlog".into(),
            url: s.url.clone(),
            connected: s.connected,
            frames_received: s.frames_received,
            frames_lost: s.frames_lost,
            loss_fraction: s.loss_fraction,
            crc_errors: s.crc_errors,
            parse_errors: s.parse_errors,
            unknown_msgids: s.unknown_msgids,
            signature_errors: s.signature_errors,
            bytes_received: s.bytes_received,
            reconnects: s.reconnects,
            peers: s
                .peers
                .iter()
                .map(|p| PeerInfo {
                    sysid: p.sysid,
                    compid: p.compid,
                    frames_received: p.frames_received,
                    frames_lost: p.frames_lost,
                    loss_fraction: p.loss_fraction,
                    crc_errors: p.crc_errors,
                })
                .collect(),
        }
    }
}

/// Messages of one topic in the input.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TopicCount {
    /// Topic.
    pub name: String,
    /// Type.
    #[serde(rename = "type")]
    pub type_name: String,
    /// Messages read.
    pub messages: u64,
}

/// Damage or another problem of the input.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Problem {
    /// The file, when known.
    pub file: Option<PathBuf>,
    /// Byte offset in it, when known.
    pub offset: Option<u64>,
    /// What it was (names file and offset itself).
    pub message: String,
}

/// What the report was made from.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct SourceInfo {
    /// The input path.
    pub path: PathBuf,
    /// `bag`, `mcap` or `tlog`.
    pub kind: String,
    /// Storage files read.
    pub files: Vec<PathBuf>,
    /// Messages read.
    pub messages: u64,
    /// First log time, ns since the Unix epoch.
    pub start_ns: Option<u64>,
    /// Last log time.
    pub end_ns: Option<u64>,
    /// Last minus first log time \[s\].
    pub duration_s: f64,
    /// Per topic, sorted by name.
    pub topics: Vec<TopicCount>,
    /// Damage and other problems (at most [`MAX_LISTED_PROBLEMS`]).
    pub problems: Vec<Problem>,
    /// Problems not listed.
    pub problems_not_listed: u64,
    /// Messages on report input topics that did not decode.
    pub decode_errors: u64,
    /// tlog byte accounting (tlogs only).
    pub tlog: Option<morphwing_mavlink::tlog::TlogStats>,
}

/// A finished report.
#[derive(Debug, Clone, Serialize)]
pub struct FlightReport {
    /// The loads figures (the `--json` top-level fields).
    #[serde(flatten)]
    pub loads: ReportSummary,
    /// Origin of the loads times: the header stamp of the first IMU sample, ns since the epoch
    /// of the stamps' clock (every `*_s` time of the loads figures is seconds after it).
    pub t0_ns: Option<i64>,
    /// `t0_ns` as UTC date and time.
    pub t0_utc: Option<String>,
    /// Loads pipeline counters (skipped and rejected samples).
    pub loads_counters: LoadsCounters,
    /// The deployment.
    pub deployment: Option<DeploymentSummary>,
    /// The vehicle.
    pub vehicle: Option<VehicleInfo>,
    /// The link health.
    pub link: Option<LinkInfo>,
    /// The input.
    pub source: SourceInfo,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// Where to write the report.
#[derive(Debug, Clone, Default)]
pub struct OutputPaths {
    /// report.json, report.md (and the plots, unless `plots_dir`) go here.
    pub out_dir: Option<PathBuf>,
    /// The SVG plots go here.
    pub plots_dir: Option<PathBuf>,
}

/// Accumulates a report while streaming messages. See the module documentation.
pub struct ReportBuilder {
    opts: ReportOptions,
    loads: LoadsProcessor,
    deploy: DeploymentTracker,
    vehicle: Option<VehicleInfo>,
    link: Option<LinkInfo>,
    topics: HashMap<String, TopicCount>,
    source: SourceInfo,
}

impl ReportBuilder {
    /// A builder with `opts`.
    pub fn new(opts: ReportOptions) -> Self {
        let loads = LoadsProcessor::with_topics(
            opts.limits.clone(),
            opts.filter,
            opts.loads_topics.clone(),
        );
        ReportBuilder {
            deploy: DeploymentTracker::new(opts.max_deployment_points),
            opts,
            loads,
            vehicle: None,
            link: None,
            topics: HashMap::new(),
            source: SourceInfo::default(),
        }
    }

    /// Sets what the report is made from (path, kind, files).
    pub fn set_source(&mut self, path: &Path, kind: &str, files: Vec<PathBuf>) {
        self.source.path = path.to_path_buf();
        self.source.kind = kind.to_string();
        self.source.files = files;
    }

    fn count(&mut self, topic: &str, type_name: &str, log_time_ns: u64) {
        self.source.messages += 1;
        self.source.start_ns = Some(
            self.source
                .start_ns
                .map_or(log_time_ns, |s| s.min(log_time_ns)),
        );
        self.source.end_ns = Some(
            self.source
                .end_ns
                .map_or(log_time_ns, |s| s.max(log_time_ns)),
        );
        match self.topics.get_mut(topic) {
            Some(t) => t.messages += 1,
            None => {
                self.topics.insert(
                    topic.to_string(),
                    TopicCount {
                        name: topic.to_string(),
                        type_name: type_name.to_string(),
                        messages: 1,
                    },
                );
            }
        }
    }

    fn decode_problem(&mut self, e: ReportError) {
        self.source.decode_errors += 1;
        if self.source.decode_errors <= 20 {
            tracing::warn!("{e}");
        }
        self.problem(None, None, e.to_string());
    }

    /// Feeds one serialized message in log-time order (`log_time_ns` = receive time, ns since
    /// the Unix epoch). Topics the report does not use are only counted. A message that does
    /// not decode is noted as a problem and skipped.
    pub fn push(&mut self, topic: &str, type_name: &str, log_time_ns: u64, cdr: &[u8]) {
        self.count(topic, type_name, log_time_ns);
        if let Some(input) = self.loads.input(topic) {
            match self.loads.push_cdr(topic, type_name, log_time_ns, cdr) {
                Ok(_) => {
                    if input == LoadsInput::LockStatus
                        && let Ok(l) = LockStatus::from_cdr(cdr)
                    {
                        self.deploy.push_lock_status(&l);
                    }
                }
                Err(e) => self.decode_problem(e),
            }
            return;
        }
        let o = &self.opts;
        let r = if topic == o.deployment_topic {
            decode::<WingDeploymentState>(topic, type_name, log_time_ns, cdr)
                .map(|m| self.deploy.push_state(&m))
        } else if topic == o.state_topic {
            decode::<VehicleState>(topic, type_name, log_time_ns, cdr)
                .map(|m| self.vehicle = Some(VehicleInfo::from_state(&m)))
        } else if topic == o.link_topic {
            let t = o.link_topic.clone();
            decode::<LinkStatus>(topic, type_name, log_time_ns, cdr)
                .map(|m| self.link = Some(LinkInfo::from_status(&m, &t)))
        } else {
            Ok(())
        };
        if let Err(e) = r {
            self.decode_problem(e);
        }
    }

    /// Feeds one message of a tlog conversion (already decoded; no CDR round trip). `topic` is
    /// the absolute topic name.
    pub fn push_converted(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        msg: &morphwing_mavlink::convert::RosMsg,
    ) {
        use morphwing_mavlink::convert::RosMsg;
        self.count(topic, msg.type_name(), log_time_ns);
        match (self.loads.input(topic), msg) {
            (Some(LoadsInput::Imu), RosMsg::Imu(m)) => {
                self.loads.push_imu(m);
            }
            (Some(LoadsInput::Airdata), RosMsg::Airdata(m)) => self.loads.push_airdata(m),
            (None, RosMsg::State(s)) if topic == self.opts.state_topic => {
                self.vehicle = Some(VehicleInfo::from_state(s));
            }
            (None, RosMsg::LinkStatus(s)) if topic == self.opts.link_topic => {
                self.link = Some(LinkInfo::from_status(s, &self.opts.link_topic));
            }
            _ => {}
        }
    }

    /// Notes damage or another problem of the input (file and offset when known).
    pub fn problem(&mut self, file: Option<PathBuf>, offset: Option<u64>, message: String) {
        if self.source.problems.iter().any(|p| p.message == message) {
            return;
        }
        if self.source.problems.len() < MAX_LISTED_PROBLEMS {
            self.source.problems.push(Problem {
                file,
                offset,
                message,
            });
        } else {
            self.source.problems_not_listed += 1;
        }
    }

    /// Sets the vehicle (e.g. from a tlog summary), replacing what the messages gave.
    pub fn set_vehicle(&mut self, v: VehicleInfo) {
        self.vehicle = Some(v);
    }

    /// Sets the link statistics (e.g. from a tlog summary).
    pub fn set_link(&mut self, l: LinkInfo) {
        self.link = Some(l);
    }

    /// Sets the tlog byte accounting.
    pub fn set_tlog_stats(&mut self, s: morphwing_mavlink::tlog::TlogStats) {
        self.source.tlog = Some(s);
    }

    /// The loads pipeline (e.g. to compare its events with published ones).
    pub fn loads(&self) -> &LoadsProcessor {
        &self.loads
    }

    /// Messages counted so far.
    pub fn messages(&self) -> u64 {
        self.source.messages
    }

    /// Finishes the report (closing the open episodes at the last sample) and writes its files
    /// where `out` says.
    ///
    /// # Errors
    /// [`ReportError::Write`] naming a file that could not be written, [`ReportError::Plot`].
    pub fn finish(mut self, out: &OutputPaths) -> Result<FlightReport> {
        self.loads.finish();
        let t0 = self.loads.t0_ns();
        let mut topics: Vec<TopicCount> = self.topics.into_values().collect();
        topics.sort_by(|a, b| a.name.cmp(&b.name));
        let mut source = self.source;
        source.topics = topics;
        source.duration_s = match (source.start_ns, source.end_ns) {
            (Some(a), Some(b)) => b.saturating_sub(a) as f64 * 1e-9,
            _ => 0.0,
        };
        let loads_report = self.loads.report();
        let mut report = FlightReport {
            loads: loads_report.summary(),
            t0_ns: t0,
            t0_utc: t0.map(utc_iso),
            loads_counters: self.loads.counters(),
            deployment: self.deploy.summary(t0),
            vehicle: self.vehicle,
            link: self.link,
            source,
            files: Vec::new(),
        };
        let plots_dir = out.plots_dir.clone().or_else(|| out.out_dir.clone());
        let mut plot_names: Vec<(&str, String)> = Vec::new();
        if let Some(dir) = &plots_dir {
            mkdir(dir)?;
            let lf = morphwing_loads::time_plot_svg(loads_report)?;
            let vn = morphwing_loads::vn_plot_svg(loads_report)?;
            for (name, text) in [(files::LOAD_FACTOR_SVG, lf), (files::VN_SVG, vn)] {
                let p = dir.join(name);
                write(&p, &text)?;
                report.files.push(p);
                plot_names.push((name, String::new()));
            }
            if let Some(svg) = self.deploy.plot_svg()? {
                let p = dir.join(files::DEPLOYMENT_SVG);
                write(&p, &svg)?;
                report.files.push(p);
                plot_names.push((files::DEPLOYMENT_SVG, String::new()));
            }
        }
        if let Some(dir) = &out.out_dir {
            mkdir(dir)?;
            // Plots referenced relative to the markdown file.
            let rel = |name: &str| -> Option<String> {
                let d = plots_dir.as_ref()?;
                if !plot_names.iter().any(|(n, _)| *n == name) {
                    return None;
                }
                Some(relative_link(dir, &d.join(name)))
            };
            let links = PlotLinks {
                load_factor: rel(files::LOAD_FACTOR_SVG),
                vn: rel(files::VN_SVG),
                deployment: rel(files::DEPLOYMENT_SVG),
            };
            let md_path = dir.join(files::MARKDOWN);
            let json_path = dir.join(files::JSON);
            report.files.push(json_path.clone());
            report.files.push(md_path.clone());
            let md = crate::markdown::render(&report, loads_report, &links);
            write(&md_path, &md)?;
            write(&json_path, &(report.to_json() + "\n"))?;
        }
        Ok(report)
    }
}

/// Relative links from the markdown to the plots.
#[derive(Debug, Clone, Default)]
pub struct PlotLinks {
    /// n_z against time.
    pub load_factor: Option<String>,
    /// V-n diagram.
    pub vn: Option<String>,
    /// Deployment.
    pub deployment: Option<String>,
}

fn relative_link(from_dir: &Path, target: &Path) -> String {
    let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let (a, b) = (abs(from_dir), abs(target));
    if let Ok(r) = b.strip_prefix(&a) {
        return r.display().to_string();
    }
    // Walk up from `from_dir` to the common ancestor.
    let ac: Vec<_> = a.components().collect();
    let bc: Vec<_> = b.components().collect();
    let common = ac.iter().zip(&bc).take_while(|(x, y)| x == y).count();
    let mut s = PathBuf::new();
    for _ in common..ac.len() {
        s.push("..");
    }
    for c in &bc[common..] {
        s.push(c.as_os_str());
    }
    s.display().to_string()
}

fn mkdir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Write {
        path: dir.to_path_buf(),
        op: "create directory".into(),
        source,
    })
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|source| ReportError::Write {
        path: path.to_path_buf(),
        op: "write".into(),
        source,
    })
}

fn decode<M: RosMessage>(topic: &str, type_name: &str, log_time_ns: u64, cdr: &[u8]) -> Result<M> {
    let err = |message: String| ReportError::Decode {
        topic: topic.to_string(),
        type_name: type_name.to_string(),
        log_time_ns,
        message,
    };
    if !type_name.is_empty()
        && type_name.replace("/msg/", "/") != M::TYPE_NAME.replace("/msg/", "/")
    {
        return Err(err(format!("expected {}", M::TYPE_NAME)));
    }
    M::from_cdr(cdr).map_err(|e| err(e.to_string()))
}

impl FlightReport {
    /// The report as a JSON value: the loads figures at the top level (samples, duration_s,
    /// n_max, n_min, t_n_max_s, t_n_min_s, limits, events, min_margin_of_safety, ...), then
    /// `t0_ns`, `deployment`, `vehicle`, `link`, `source`, `files`. Non-finite numbers are
    /// `null`.
    pub fn to_json_value(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }

    /// Pretty JSON of [`FlightReport::to_json_value`].
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.to_json_value()).unwrap_or_else(|_| "{}".into())
    }

    /// Whether the input had damage or other problems.
    pub fn has_problems(&self) -> bool {
        !self.source.problems.is_empty() || self.source.problems_not_listed > 0
    }

    /// The short summary for a terminal (a few lines).
    pub fn text_summary(&self) -> String {
        crate::markdown::text_summary(self)
    }
}
