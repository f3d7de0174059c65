//! `morphwing play`: the `morphwing_player` node.
//!
//! Plays bags into ROS 2 with their original timing, as `ros2 bag play` does, and then some:
//!
//! - every topic is published as raw CDR with its recorded type name (no type support needed);
//!   publisher QoS by rosbag2's rule (the recorded profile with history keep_last 10 when all
//!   recorded profiles agree, else rosbag2's default);
//! - pacing by log time on the monotonic clock (see [`crate::engine`]): a 1 kHz stream keeps its
//!   intervals to well under a millisecond; `--rate`, `--start-offset`, `--playback-duration`,
//!   `--delay`, `--start-paused`, `--loop`;
//! - latched (transient local) topics: whenever playback starts at a later point than the
//!   bag's first message (`--start-offset`, a seek, every loop from such a point), the last
//!   messages of each latched topic before that point are published first, so subscribers get
//!   the state (`/tf_static`, the vehicle state) that held there (rosbag2 #1049, #1159, #2333);
//! - `--clock [HZ]`: rosgraph_msgs/Clock on `/clock` with the bag time at HZ (default 40 Hz, as
//!   rosbag2), best effort (rclcpp `ClockQoS`); it holds while paused;
//! - in a terminal, keys (see [`crate::keyboard`]); always the services `~/pause`, `~/resume`,
//!   `~/play_next` (std_srvs/Trigger), `~/set_rate` (morphwing_msgs/SetRate), `~/seek`
//!   (morphwing_msgs/Seek) in the node's namespace (rosbag2's are rosbag2_interfaces types,
//!   which the Jazzy wheels do not ship; ours take the same arguments);
//! - damage in a bag: every valid message is played, each problem is printed with its file and
//!   byte offset, and the command exits non-zero at the end.
//!
//! Samples are sent with the current time as their source timestamp, as rosbag2 does (the
//! recorded publish time is not reused: a recorded `lifespan` would expire every old sample).
//! Like rosbag2, playback starts at once; `--wait-for-subscribers N` waits first until N
//! subscriptions (summed over the played topics) are matched, so that nothing is published
//! before a late-starting node listens.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use futures::StreamExt;
use morphwing_msgs::rosgraph_msgs::msg::Clock;
use morphwing_msgs::srv::{Seek, SetRate, SetRate_Response};
use morphwing_msgs::std_srvs::srv::{Trigger, Trigger_Response};
use morphwing_ros::raw::{RawAdapter, RawCdr};
use morphwing_ros::{NodeSpec, RosArgs, RosNode};
use rustdds::TopicKind;
use tracing::{info, warn};

use crate::PlayerError;
use crate::engine::{Control, Engine, EngineOptions, PlayReport, Priority, Sink, control_channel};
use crate::keyboard::Keyboard;
use crate::qos::{RosQos, to_ros};
use crate::select::TopicSelection;
use crate::source::{BagSet, PlayTopic, open_bag};
use crate::timeline::{PlayClock, SharedClock};

/// rosbag2's `--clock` default rate: 40 Hz (ros2bag play.py).
pub const DEFAULT_CLOCK_HZ: f64 = 40.0;

/// After the last message, how long to wait for reliable subscribers to acknowledge everything,
/// so that the end of a bag is not lost when the process exits (rosbag2's
/// `--wait-for-all-acked`, there off by default): 3 s, a few DDS heartbeat periods.
pub const DEFAULT_WAIT_ACKED_S: f64 = 3.0;

/// Options of `morphwing play`.
#[derive(Debug, Clone, clap::Args)]
pub struct PlayArgs {
    /// Bags to play: bag directories (with or without metadata.yaml) or .mcap files; several
    /// are merged by log time.
    #[arg(required = true)]
    pub bags: Vec<PathBuf>,
    /// Playback rate [1]: 1 is real time, 10 ten times faster.
    #[arg(short = 'r', long, default_value_t = 1.0)]
    pub rate: f64,
    /// Play again from the start point when the end is reached.
    #[arg(short = 'l', long = "loop")]
    pub loop_playback: bool,
    /// Play only these topics (recorded names; with --regex, topics matching either are played).
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
    /// Play only topics whose whole name matches this regular expression.
    #[arg(short = 'e', long)]
    pub regex: Option<String>,
    /// Do not play topics whose whole name matches this regular expression.
    #[arg(short = 'x', long, alias = "exclude-regex")]
    pub exclude: Option<String>,
    /// Publish recorded topic OLD as NEW: OLD:=NEW (several allowed).
    #[arg(short = 'm', long, num_args = 1..)]
    pub remap: Vec<String>,
    /// Start this far into the bag [s].
    #[arg(long, default_value_t = 0.0)]
    pub start_offset: f64,
    /// Play only this much bag time from the start point [s].
    #[arg(long)]
    pub playback_duration: Option<f64>,
    /// Publish rosgraph_msgs/Clock on /clock with the bag time at HZ [Hz] (default 40). Put it
    /// after the bags, or write --clock=HZ.
    #[arg(long, value_name = "HZ", num_args = 0..=1, default_missing_value = "40")]
    pub clock: Option<f64>,
    /// Start paused (resume with SPACE or the ~/resume service).
    #[arg(short = 'p', long)]
    pub start_paused: bool,
    /// Wait this long before playing, and before each loop [s] (as rosbag2).
    #[arg(short = 'd', long, default_value_t = 0.0)]
    pub delay: f64,
    /// Before playing, wait until this many subscriptions (summed over the played topics) are
    /// matched.
    #[arg(long, default_value_t = 0)]
    pub wait_for_subscribers: usize,
    /// Messages read ahead of the playback.
    #[arg(long, default_value_t = crate::source::DEFAULT_READ_AHEAD)]
    pub read_ahead_queue_size: usize,
    /// Do not read keys even in a terminal.
    #[arg(long)]
    pub disable_keyboard_controls: bool,
    /// After the last message, wait up to this long for reliable subscribers to acknowledge [s].
    #[arg(long, default_value_t = DEFAULT_WAIT_ACKED_S)]
    pub wait_acked: f64,
    /// Spin (instead of sleeping) this long before each message's instant [us], at most half
    /// the interval since the previous message.
    #[arg(long, default_value_t = crate::engine::DEFAULT_SPIN.as_micros() as u64)]
    pub spin_us: u64,
    /// Real-time (SCHED_FIFO) priority of the player's timing thread (the DDS event loop gets
    /// one more); 0 leaves the scheduling as it is. Without permission (CAP_SYS_NICE) the
    /// player tries nice -10, then normal scheduling.
    #[arg(long, default_value_t = crate::engine::DEFAULT_REALTIME_PRIORITY)]
    pub realtime_priority: i32,
    /// Write playback statistics (counts, timing) as JSON to this file at the end.
    #[arg(long)]
    pub stats: Option<PathBuf>,
}

fn seconds(what: &str, v: f64) -> Result<Duration, PlayerError> {
    if !(v.is_finite() && v >= 0.0) {
        return Err(PlayerError::Invalid {
            what: what.into(),
            problem: format!("must be a number of seconds >= 0, got {v}"),
        });
    }
    Ok(Duration::from_secs_f64(v))
}

fn parse_remap(r: &str) -> Result<morphwing_ros::args::Remap, PlayerError> {
    match r.split_once(":=") {
        Some((from, to)) if !from.is_empty() && !to.is_empty() => Ok(morphwing_ros::args::Remap {
            node: None,
            from: from.to_string(),
            to: to.to_string(),
        }),
        _ => Err(PlayerError::Invalid {
            what: "--remap".into(),
            problem: format!("{r:?} is not OLD:=NEW"),
        }),
    }
}

impl PlayArgs {
    fn engine_options(&self) -> Result<EngineOptions, PlayerError> {
        if !(self.rate.is_finite() && self.rate > 0.0) {
            return Err(PlayerError::Invalid {
                what: "--rate".into(),
                problem: format!("must be a number > 0, got {}", self.rate),
            });
        }
        if let Some(hz) = self.clock
            && !(hz.is_finite() && hz > 0.0)
        {
            return Err(PlayerError::Invalid {
                what: "--clock".into(),
                problem: format!("must be a rate > 0 [Hz], got {hz}"),
            });
        }
        Ok(EngineOptions {
            rate: self.rate,
            loop_playback: self.loop_playback,
            start_offset: seconds("--start-offset", self.start_offset)?,
            playback_duration: self
                .playback_duration
                .map(|d| seconds("--playback-duration", d))
                .transpose()?,
            delay: seconds("--delay", self.delay)?,
            start_paused: self.start_paused,
            spin: Duration::from_micros(self.spin_us),
            read_ahead: self.read_ahead_queue_size.max(1),
            priority: match self.realtime_priority {
                0 => Priority::Inherit,
                p if (1..=98).contains(&p) => Priority::Realtime(p),
                p => {
                    return Err(PlayerError::Invalid {
                        what: "--realtime-priority".into(),
                        problem: format!("must be 0 (off) or 1 ..= 98, got {p}"),
                    });
                }
            },
        })
    }
}

/// A raw-CDR DDS writer of one played topic.
struct Writer {
    w: rustdds::no_key::DataWriter<RawCdr, RawAdapter>,
    /// `rt` + topic name: the DDS topic.
    dds_topic: String,
    qos: RosQos,
    reliable: bool,
}

/// The DDS publishers of the played topics.
struct DdsSink {
    writers: Vec<Writer>,
}

impl DdsSink {
    fn new(node: &RosNode, topics: &[PlayTopic]) -> Result<DdsSink, PlayerError> {
        let dp = node.context().domain_participant();
        let publisher = dp
            .create_publisher(&rustdds::QosPolicyBuilder::new().build())
            .map_err(|e| morphwing_ros::RosError::Dds(format!("creating a publisher: {e:?}")))?;
        let mut writers = Vec::with_capacity(topics.len());
        for t in topics {
            let q: RosQos = to_ros(&t.qos);
            let qp: rustdds::QosPolicies = (&q).into();
            let topic = dp
                .create_topic(
                    format!("rt{}", t.name),
                    morphwing_msgs::dds_type_name(&t.type_name),
                    &qp,
                    TopicKind::NoKey,
                )
                .map_err(|e| {
                    morphwing_ros::RosError::Dds(format!(
                        "creating topic {} ({}): {e:?}",
                        t.name, t.type_name
                    ))
                })?;
            let w = publisher
                .create_datawriter_no_key::<RawCdr, RawAdapter>(&topic, Some(qp))
                .map_err(|e| {
                    morphwing_ros::RosError::Dds(format!(
                        "creating the writer of {}: {e:?}",
                        t.name
                    ))
                })?;
            writers.push(Writer {
                w,
                dds_topic: format!("rt{}", t.name),
                qos: q.clone(),
                reliable: matches!(
                    q.reliability,
                    ros2_client::qos::Reliability::Reliable { .. }
                ),
            });
        }
        Ok(DdsSink { writers })
    }

    /// Subscriptions discovered on the played topics whose QoS matches the writer's (RustDDS
    /// has no matched-subscription count yet).
    fn matched(&self, participant: &rustdds::DomainParticipant) -> usize {
        let readers = participant.discovered_readers();
        self.writers
            .iter()
            .map(|w| {
                readers
                    .iter()
                    .filter(|r| {
                        let d = &r.subscription_topic_data;
                        d.topic_name() == &w.dds_topic
                            && morphwing_ros::qos::compatible(&w.qos, &RosQos::from(&d.qos()))
                    })
                    .count()
            })
            .sum()
    }

    fn wait_acked(&self, timeout: Duration) -> bool {
        let end = Instant::now() + timeout;
        let mut all = true;
        for w in self.writers.iter().filter(|w| w.reliable) {
            let left = end.saturating_duration_since(Instant::now());
            match w.w.wait_for_acknowledgments(left) {
                Ok(true) => {}
                _ => all = false,
            }
        }
        all
    }
}

impl Sink for DdsSink {
    fn publish(&mut self, topic: usize, data: &[u8]) -> Result<(), String> {
        let w = self
            .writers
            .get(topic)
            .ok_or_else(|| format!("no writer {topic}"))?;
        if data.len() < 4 {
            return Err(format!(
                "a CDR message needs a 4-byte encapsulation header, this one has {} bytes",
                data.len()
            ));
        }
        if data[0] != 0 || data[1] != 1 {
            return Err(format!(
                "only little-endian plain CDR (header 00 01) can be published, this message's header is {:02x} {:02x}",
                data[0], data[1]
            ));
        }
        // The source timestamp is the send time, as rosbag2's player (rclcpp stamps every
        // publish); without one the sample carries no INFO_TS and a subscriber sees 0, which a
        // recorder would store as the publish time.
        w.w.write(RawCdr(data.to_vec()), Some(rustdds::Timestamp::now()))
            .map_err(|e| format!("{e:?}"))
    }
}

/// Gives the RustDDS event-loop threads (which send the samples) the real-time priority `p`.
fn raise_dds_threads(p: i32) {
    let Ok(rd) = std::fs::read_dir("/proc/self/task") else {
        return;
    };
    for e in rd.flatten() {
        let comm = std::fs::read_to_string(e.path().join("comm")).unwrap_or_default();
        if !comm.starts_with("RustDDS Partici") {
            continue;
        }
        let Some(tid) = e.file_name().to_str().and_then(|s| s.parse::<i32>().ok()) else {
            continue;
        };
        let how = crate::engine::apply_priority(tid, Priority::Realtime(p));
        info!("DDS event loop thread {tid}: {how}");
    }
}

fn open_all(paths: &[PathBuf]) -> Result<Vec<morphwing_bag::BagReader>, PlayerError> {
    let mut out = Vec::new();
    for p in paths {
        let bar = crate::info::scan_progress(p);
        let cb = bar.clone().map(|b| {
            Arc::new(move |done: u64, total: u64| {
                b.set_length(total);
                b.set_position(done);
            }) as morphwing_bag::reader::Progress
        });
        let r = open_bag(p, cb);
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        out.push(r?);
    }
    Ok(out)
}

/// The tokio tasks that own DDS entities (service servers, the /clock publisher). They are
/// stopped, and their entities dropped, while the node (and its DDS participant) still lives:
/// an entity dropped after the participant's event loop has ended cannot unregister itself
/// ("Cannot remove Writer/Reader ...: TrySendError::Disconnected").
#[derive(Default)]
struct Tasks(Vec<tokio::task::JoinHandle<()>>);

impl Tasks {
    fn spawn(&mut self, f: impl std::future::Future<Output = ()> + Send + 'static) {
        self.0.push(tokio::spawn(f));
    }

    /// Aborts every task and waits until each has been dropped.
    async fn stop(self) {
        for t in &self.0 {
            t.abort();
        }
        for t in self.0 {
            let _ = t.await;
        }
    }
}

fn trigger_service(
    node: &mut RosNode,
    tasks: &mut Tasks,
    name: &str,
    ctrl: std::sync::mpsc::Sender<Control>,
    make: fn(tokio::sync::oneshot::Sender<Result<String, String>>) -> Control,
) -> Result<(), PlayerError> {
    let server = Arc::new(node.service::<Trigger>(name)?);
    let responder = node.responder();
    let name = node.resolve(name)?;
    tasks.spawn(async move {
        let mut reqs = server.receive_request_stream();
        while let Some(r) = reqs.next().await {
            let Ok((id, _)) = r.map_err(|e| warn!("{name}: {e:?}")) else {
                continue;
            };
            let (tx, rx) = tokio::sync::oneshot::channel();
            let resp = if ctrl.send(make(tx)).is_err() {
                Trigger_Response {
                    success: false,
                    message: "playback has ended".into(),
                }
            } else {
                match rx.await {
                    Ok(Ok(m)) => Trigger_Response {
                        success: true,
                        message: m,
                    },
                    Ok(Err(m)) => Trigger_Response {
                        success: false,
                        message: m,
                    },
                    Err(_) => Trigger_Response {
                        success: false,
                        message: "playback has ended".into(),
                    },
                }
            };
            if let Err(e) = responder.respond(&server, id, resp).await {
                warn!("{name}: sending the response: {e}");
            }
        }
    });
    Ok(())
}

fn start_services(
    node: &mut RosNode,
    tasks: &mut Tasks,
    ctrl: &std::sync::mpsc::Sender<Control>,
) -> Result<(), PlayerError> {
    fn ok_string(
        tx: tokio::sync::oneshot::Sender<Result<String, String>>,
    ) -> tokio::sync::oneshot::Sender<String> {
        // Pause/Resume reply with a plain description; wrap it as Ok.
        let (t2, r2) = tokio::sync::oneshot::channel::<String>();
        tokio::spawn(async move {
            if let Ok(s) = r2.await {
                let _ = tx.send(Ok(s));
            }
        });
        t2
    }
    trigger_service(node, tasks, "~/pause", ctrl.clone(), |tx| {
        Control::Pause(Some(ok_string(tx)))
    })?;
    trigger_service(node, tasks, "~/resume", ctrl.clone(), |tx| {
        Control::Resume(Some(ok_string(tx)))
    })?;
    trigger_service(node, tasks, "~/play_next", ctrl.clone(), |tx| {
        Control::PlayNext(Some(tx))
    })?;

    let set_rate = Arc::new(node.service::<SetRate>("~/set_rate")?);
    let responder = node.responder();
    let c = ctrl.clone();
    tasks.spawn(async move {
        let mut reqs = set_rate.receive_request_stream();
        while let Some(r) = reqs.next().await {
            let Ok((id, req)) = r.map_err(|e| warn!("set_rate: {e:?}")) else {
                continue;
            };
            let (tx, rx) = tokio::sync::oneshot::channel();
            let resp = if c.send(Control::SetRate(req.rate, Some(tx))).is_err() {
                Err("playback has ended".to_string())
            } else {
                rx.await
                    .unwrap_or_else(|_| Err("playback has ended".to_string()))
            };
            let resp = match resp {
                Ok(m) => SetRate_Response {
                    success: true,
                    message: m,
                },
                Err(m) => SetRate_Response {
                    success: false,
                    message: m,
                },
            };
            if let Err(e) = responder.respond(&set_rate, id, resp).await {
                warn!("set_rate: sending the response: {e}");
            }
        }
    });

    let seek = Arc::new(node.service::<Seek>("~/seek")?);
    let responder = node.responder();
    let c = ctrl.clone();
    tasks.spawn(async move {
        let mut reqs = seek.receive_request_stream();
        while let Some(r) = reqs.next().await {
            let Ok((id, req)) = r.map_err(|e| warn!("seek: {e:?}")) else {
                continue;
            };
            let (tx, rx) = tokio::sync::oneshot::channel();
            let t = req.time.to_nanos();
            let resp = if c.send(Control::Seek(t, Some(tx))).is_err() {
                Err("playback has ended".to_string())
            } else {
                rx.await
                    .unwrap_or_else(|_| Err("playback has ended".to_string()))
            };
            let resp = match resp {
                Ok(m) => morphwing_msgs::srv::Seek_Response {
                    success: true,
                    message: m,
                },
                Err(m) => morphwing_msgs::srv::Seek_Response {
                    success: false,
                    message: m,
                },
            };
            if let Err(e) = responder.respond(&seek, id, resp).await {
                warn!("seek: sending the response: {e}");
            }
        }
    });
    Ok(())
}

fn start_clock(
    node: &mut RosNode,
    tasks: &mut Tasks,
    hz: f64,
    clock: SharedClock,
) -> Result<(), PlayerError> {
    let publisher = node.publisher::<Clock>("/clock", &morphwing_ros::qos::clock())?;
    let period = Duration::from_secs_f64(1.0 / hz);
    tasks.spawn(async move {
        let mut tick = tokio::time::interval(period);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        loop {
            tick.tick().await;
            let msg = Clock {
                clock: morphwing_msgs::builtin_interfaces::msg::Time::from_nanos(clock.now()),
            };
            if let Err(e) = publisher.publish(msg) {
                warn!("/clock: {e:?}");
            }
        }
    });
    Ok(())
}

/// Statistics of a playback, as written by `--stats`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PlayStats {
    /// Messages published per topic (published name).
    pub published: std::collections::BTreeMap<String, u64>,
    /// Messages published in all.
    pub total: u64,
    /// Latched messages re-sent at start points.
    pub latched_resent: u64,
    /// Failed publish calls.
    pub publish_errors: u64,
    /// Complete passes through the bag.
    pub passes: u64,
    /// Wall time of the playback [s].
    pub wall_s: f64,
    /// CPU time (user + system) of the whole player process up to the end of playback [s].
    pub cpu_s: f64,
    /// Median lateness of the paced messages [s].
    pub lateness_p50_s: f64,
    /// 99th percentile lateness [s].
    pub lateness_p99_s: f64,
    /// Largest lateness [s].
    pub lateness_max_s: f64,
    /// Paced messages later than 1 ms.
    pub later_than_1ms: u64,
    /// Problems (file, offset): damage met while playing, then what opening the bags found.
    pub damage: Vec<String>,
    /// Stopped early (SIGINT).
    pub interrupted: bool,
}

fn stats(set: &BagSet, r: &PlayReport) -> PlayStats {
    let mut published = std::collections::BTreeMap::new();
    for (t, n) in set.topics.iter().zip(&r.published) {
        *published.entry(t.name.clone()).or_insert(0) += n;
    }
    PlayStats {
        published,
        total: r.total(),
        latched_resent: r.latched_resent,
        publish_errors: r.publish_errors,
        passes: r.passes,
        wall_s: r.wall.as_secs_f64(),
        cpu_s: process_cpu_s(),
        lateness_p50_s: r.lateness.quantile_s(0.5),
        lateness_p99_s: r.lateness.quantile_s(0.99),
        lateness_max_s: r.lateness.max_s(),
        later_than_1ms: r.lateness.later_than(1e-3),
        damage: r.damage.clone(),
        interrupted: r.interrupted,
    }
}

/// CPU time (user + system) the process has used so far [s]; 0 where unknown.
fn process_cpu_s() -> f64 {
    #[cfg(unix)]
    {
        // SAFETY: getrusage fills the zeroed struct it is given.
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } == 0 {
            let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
            return t(u.ru_utime) + t(u.ru_stime);
        }
    }
    0.0
}

/// Plays bags until the end (or, with `--loop`, until SIGINT/SIGTERM).
pub async fn run_play(args: PlayArgs, ros: RosArgs) -> Result<(), PlayerError> {
    let opts = args.engine_options()?;
    let sel = TopicSelection::new(&args.topics, args.regex.as_deref(), args.exclude.as_deref())?;
    let mut ros = ros;
    for r in &args.remap {
        ros.remaps.push(parse_remap(r)?);
    }
    let paths = args.bags.clone();
    let bags = {
        let p = paths.clone();
        tokio::task::spawn_blocking(move || open_all(&p))
            .await
            .map_err(|e| PlayerError::Internal(format!("opening the bags: {e}")))??
    };
    let mut node = RosNode::new(NodeSpec::new("morphwing_player", "/"), &ros)?;
    node.start()?;
    let mut tasks = Tasks::default();
    let r = play_on(&args, opts, sel, paths, bags, &mut node, &mut tasks).await;
    // The DDS entities go before the node and its participant.
    tasks.stop().await;
    drop(node);
    r
}

async fn play_on(
    args: &PlayArgs,
    opts: EngineOptions,
    sel: TopicSelection,
    paths: Vec<PathBuf>,
    bags: Vec<morphwing_bag::BagReader>,
    node: &mut RosNode,
    tasks: &mut Tasks,
) -> Result<(), PlayerError> {
    let set = BagSet::plan(bags, paths.clone(), &sel, &|n| {
        node.resolve(n).map_err(PlayerError::from)
    })?;
    for p in &set.open_problems {
        warn!("{p}");
    }
    for f in &set.unreadable {
        warn!("{f}: could not be read; its messages are not played");
    }
    let damaged = !set.open_problems.is_empty() || !set.unreadable.is_empty();
    if set.topics.is_empty() && !damaged {
        return Err(PlayerError::Invalid {
            what: "topics".into(),
            problem: format!(
                "no topic of {} is selected for playback (check --topics / --regex / --exclude)",
                paths
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        });
    }
    for t in &set.topics {
        let remapped = if t.name != t.recorded_name {
            format!(" (recorded as {})", t.recorded_name)
        } else {
            String::new()
        };
        info!(
            "{}{remapped} [{}] {} messages, QoS {:?}/{:?}{}",
            t.name,
            t.type_name,
            t.message_count,
            t.qos.reliability,
            t.qos.durability,
            if t.qos_agreed {
                ""
            } else {
                " (recorded profiles disagree: rosbag2 default)"
            }
        );
    }
    if set.topics.is_empty() {
        // Damage left no playable topic (a bag cut before its first channel): nothing is
        // played, the statistics are written and the damage reported as for any other bag.
        warn!("the damage left no topic to play");
    }
    let mut sink = DdsSink::new(node, &set.topics)?;
    if let Priority::Realtime(p) = opts.priority {
        raise_dds_threads(p + 1);
    }
    let (ctrl_tx, ctrl_rx) = control_channel();
    start_services(node, tasks, &ctrl_tx)?;
    let clock = SharedClock::new(PlayClock::new(set.start as i64, opts.rate, true));
    if let Some(hz) = args.clock {
        start_clock(node, tasks, hz, clock.clone())?;
        info!("publishing /clock at {hz} Hz");
    }
    let shutdown =
        morphwing_ros::shutdown::Shutdown::on_signals().map_err(|e| PlayerError::Io {
            path: PathBuf::new(),
            op: "setting up signal handling".into(),
            source: e,
        })?;
    {
        let tx = ctrl_tx.clone();
        let s = shutdown.clone();
        tokio::spawn(async move {
            s.wait().await;
            let _ = tx.send(Control::Quit);
        });
    }
    if args.wait_for_subscribers > 0 && !set.topics.is_empty() {
        info!(
            "waiting for {} subscription(s) on the played topics",
            args.wait_for_subscribers
        );
        let mut last_log = Instant::now();
        loop {
            let m = sink.matched(&node.context().domain_participant());
            if m >= args.wait_for_subscribers {
                info!("{m} subscription(s) matched; playing");
                break;
            }
            if shutdown.is_triggered() {
                return Ok(());
            }
            if last_log.elapsed() > Duration::from_secs(5) {
                info!(
                    "still waiting: {m} of {} subscription(s) matched",
                    args.wait_for_subscribers
                );
                last_log = Instant::now();
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
    let keyboard = if args.disable_keyboard_controls {
        None
    } else {
        Keyboard::start(ctrl_tx.clone())
    };
    let set = Arc::new(set);
    let (done_tx, done_rx) = tokio::sync::oneshot::channel();
    {
        let set = Arc::clone(&set);
        let clock = clock.clone();
        let opts = opts.clone();
        std::thread::Builder::new()
            .name("player".into())
            .spawn(move || {
                let r = Engine::new(set, &mut sink, ctrl_rx, clock, opts).and_then(|e| e.run());
                let _ = done_tx.send((r, sink));
            })
            .map_err(|e| PlayerError::Io {
                path: PathBuf::new(),
                op: "starting the player thread".into(),
                source: e,
            })?;
    }
    let (report, sink) = done_rx
        .await
        .map_err(|_| PlayerError::Internal("the player thread died".into()))?;
    drop(keyboard);
    let report = report?;
    let wait = seconds("--wait-acked", args.wait_acked)?;
    if !wait.is_zero() && !report.interrupted {
        let acked = tokio::task::spawn_blocking(move || sink.wait_acked(wait))
            .await
            .unwrap_or(false);
        if !acked {
            warn!(
                "not every reliable subscriber acknowledged the last messages within {:.1} s",
                wait.as_secs_f64()
            );
        }
    }
    // Damage met while playing, then what opening found (a damaged summary, a metadata.yaml
    // that disagrees with the files, a file cut after its data section, ...) that playback did
    // not meet again.
    let mut problems: Vec<String> = report.damage.clone();
    for p in &set.open_problems {
        if !problems.contains(p) {
            problems.push(p.clone());
        }
    }
    problems.extend(
        set.unreadable
            .iter()
            .map(|f| format!("{f}: could not be read")),
    );
    let mut s = stats(&set, &report);
    s.damage = problems.clone();
    info!(
        "played {} messages ({} latched re-sent) in {:.3} s, {} pass(es); lateness p50 {:.0} us, p99 {:.0} us, max {:.0} us; {} later than 1 ms{}",
        s.total,
        s.latched_resent,
        s.wall_s,
        s.passes,
        s.lateness_p50_s * 1e6,
        s.lateness_p99_s * 1e6,
        s.lateness_max_s * 1e6,
        s.later_than_1ms,
        if s.publish_errors > 0 {
            format!("; {} publish errors", s.publish_errors)
        } else {
            String::new()
        }
    );
    if let Some(p) = &args.stats {
        let text = serde_json::to_string_pretty(&s).unwrap_or_default();
        std::fs::write(p, text).map_err(|e| PlayerError::Io {
            path: p.clone(),
            op: "writing the statistics".into(),
            source: e,
        })?;
    }
    if !problems.is_empty() {
        return Err(PlayerError::Damaged {
            input: paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
            done: "played".into(),
            problems,
        });
    }
    Ok(())
}
