//! What is played: the opened bags, the topics chosen from them, and the reader thread that
//! streams their messages in log-time order (merged over all bags and their split files) into a
//! bounded read-ahead queue, so that decompressing a chunk never delays the player's pacing.

use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, Sender, SyncSender, TryRecvError};
use std::thread::JoinHandle;

use bytes::Bytes;
use morphwing_bag::info::is_service_event_topic;
use morphwing_bag::{BagError, BagMessage, BagReader, MessageFilter, MessageIter};
use tracing::warn;

use crate::PlayerError;
use crate::qos;
use crate::select::TopicSelection;

/// rosbag2's `--read-ahead-queue-size` default: 1000 messages (play_options.hpp).
pub const DEFAULT_READ_AHEAD: usize = 1000;

/// A topic that is played.
#[derive(Debug, Clone)]
pub struct PlayTopic {
    /// Name in the bag.
    pub recorded_name: String,
    /// Name it is published on (after `--remap` and `--ros-args -r`).
    pub name: String,
    /// ROS type name, e.g. `sensor_msgs/msg/Imu`.
    pub type_name: String,
    /// Publisher QoS (rosbag2's rule, see [`qos::playback_qos`]).
    pub qos: morphwing_bag::QosProfile,
    /// Whether the recorded profiles agreed (else `qos` is rosbag2's default profile).
    pub qos_agreed: bool,
    /// Transient local: its last messages are re-sent when playback starts later in the bag.
    pub latched: bool,
    /// How many of its last messages are re-sent then ([`qos::latched_depth`]).
    pub latched_depth: usize,
    /// Messages in the bags.
    pub message_count: u64,
}

/// One message to play.
#[derive(Debug, Clone)]
pub struct Msg {
    /// Index into [`BagSet::topics`].
    pub topic: usize,
    /// Log (receive) time, ns since the Unix epoch.
    pub log_time: u64,
    /// Serialized message (CDR with its 4-byte encapsulation header).
    pub data: Bytes,
}

/// The bags being played and the topics chosen from them.
pub struct BagSet {
    bags: Vec<BagReader>,
    paths: Vec<PathBuf>,
    /// The played topics (index = publisher).
    pub topics: Vec<PlayTopic>,
    /// Per bag: the bag's topic index -> played topic index.
    map: Vec<HashMap<usize, usize>>,
    /// Per bag: recorded names of the played topics it holds.
    selected: Vec<Vec<String>>,
    /// Earliest log time of the bags, ns.
    pub start: u64,
    /// Latest log time of the bags, ns.
    pub end: u64,
    /// Problems found when opening (unreadable files, metadata disagreeing with the files, ...).
    pub open_problems: Vec<String>,
    /// Files that could not be read at all (their messages are lost to playback).
    pub unreadable: Vec<String>,
}

/// Opens a bag (directory or `.mcap` file), calling `progress(done, total)` [bytes] while files
/// without an intact summary are scanned.
pub fn open_bag(
    path: &Path,
    progress: Option<morphwing_bag::reader::Progress>,
) -> Result<BagReader, PlayerError> {
    let opts = morphwing_bag::reader::ReadOptions { progress };
    BagReader::open_with(path, &opts).map_err(PlayerError::from)
}

/// Storage files of a bag that the reader could not index at all: listed in the directory (or
/// in metadata.yaml) but absent from the reader's files.
fn unreadable_files(path: &Path, r: &BagReader) -> Vec<String> {
    let have: HashSet<PathBuf> = r.files().iter().map(|f| f.path.clone()).collect();
    let mut want: Vec<PathBuf> = Vec::new();
    if path.is_dir() {
        if let Ok(rd) = std::fs::read_dir(path) {
            for e in rd.flatten() {
                let p = e.path();
                if p.is_file() && p.extension().is_some_and(|x| x == "mcap") {
                    want.push(p);
                }
            }
        }
        if let Some(md) = r.metadata_yaml() {
            for rel in &md.relative_file_paths {
                let name = Path::new(rel)
                    .file_name()
                    .map(PathBuf::from)
                    .unwrap_or_else(|| PathBuf::from(rel));
                let p = path.join(name);
                if !want.contains(&p) {
                    want.push(p);
                }
            }
        }
    }
    want.sort();
    want.into_iter()
        .filter(|p| !have.contains(p))
        .map(|p| p.display().to_string())
        .collect()
}

impl BagSet {
    /// Chooses the topics to play from `bags` (opened from `paths`): those `sel` allows, CDR
    /// encoded, with a type name; `resolve` gives the name each is published on. A topic name
    /// that two bags record with different types is played with the first bag's type (warned).
    pub fn plan(
        bags: Vec<BagReader>,
        paths: Vec<PathBuf>,
        sel: &TopicSelection,
        resolve: &dyn Fn(&str) -> Result<String, PlayerError>,
    ) -> Result<BagSet, PlayerError> {
        let mut topics: Vec<PlayTopic> = Vec::new();
        let mut by_out: HashMap<String, usize> = HashMap::new();
        let mut map = Vec::new();
        let mut selected = Vec::new();
        let mut open_problems = Vec::new();
        let mut unreadable = Vec::new();
        for (b, r) in bags.iter().enumerate() {
            let mut m = HashMap::new();
            let mut names = Vec::new();
            for p in r.problems() {
                open_problems.push(p);
            }
            unreadable.extend(unreadable_files(&paths[b], r));
            for (ti, t) in r.topics().iter().enumerate() {
                let service = is_service_event_topic(&t.name, &t.type_name);
                if !sel.allows(&t.name, service) {
                    continue;
                }
                if t.type_name.is_empty() {
                    warn!(
                        "{}: topic {} has no type name (no schema); not played",
                        paths[b].display(),
                        t.name
                    );
                    continue;
                }
                if t.serialization_format != "cdr" {
                    warn!(
                        "{}: topic {} is serialized as {:?}, not cdr; not played",
                        paths[b].display(),
                        t.name,
                        t.serialization_format
                    );
                    continue;
                }
                if let Some(e) = &t.qos_error {
                    warn!(
                        "{}: topic {}: offered_qos_profiles unreadable ({e}); playing with rosbag2's default QoS",
                        paths[b].display(),
                        t.name
                    );
                }
                let out = resolve(&t.name)?;
                let idx = match by_out.get(&out) {
                    Some(&i) => {
                        if topics[i].type_name != t.type_name {
                            warn!(
                                "{}: topic {} has type {} but is already played as {} with type {}; not played from this bag",
                                paths[b].display(),
                                t.name,
                                t.type_name,
                                out,
                                topics[i].type_name
                            );
                            continue;
                        }
                        topics[i].message_count += t.message_count;
                        i
                    }
                    None => {
                        let (q, agreed) = qos::playback_qos(&t.offered_qos_profiles);
                        if !agreed {
                            warn!(
                                "topic {}: the recorded publishers offered different QoS; playing with rosbag2's default (reliable, volatile, keep_last 10)",
                                t.name
                            );
                        }
                        let latched =
                            q.durability == morphwing_bag::qos::Durability::TransientLocal;
                        topics.push(PlayTopic {
                            recorded_name: t.name.clone(),
                            name: out.clone(),
                            type_name: t.type_name.clone(),
                            latched,
                            latched_depth: qos::latched_depth(&t.offered_qos_profiles),
                            qos: q,
                            qos_agreed: agreed,
                            message_count: t.message_count,
                        });
                        by_out.insert(out, topics.len() - 1);
                        topics.len() - 1
                    }
                };
                m.insert(ti, idx);
                if !names.contains(&t.name) {
                    names.push(t.name.clone());
                }
            }
            map.push(m);
            selected.push(names);
        }
        let start = bags
            .iter()
            .filter_map(|r| r.start_time())
            .min()
            .unwrap_or(0);
        let end = bags
            .iter()
            .filter_map(|r| r.end_time())
            .max()
            .unwrap_or(start);
        Ok(BagSet {
            bags,
            paths,
            topics,
            map,
            selected,
            start,
            end,
            open_problems,
            unreadable,
        })
    }

    /// The bag paths.
    pub fn paths(&self) -> &[PathBuf] {
        &self.paths
    }

    /// Messages of the played topics with `from <= log_time <= until` [ns], in log-time order
    /// across the bags; `Err` items name damage (file and byte offset) at the point it sits.
    pub fn messages(self: &Arc<Self>, from: Option<u64>, until: Option<u64>) -> Merged {
        self.messages_of(from, until, None)
    }

    fn messages_of(
        self: &Arc<Self>,
        from: Option<u64>,
        until: Option<u64>,
        only: Option<&HashSet<usize>>,
    ) -> Merged {
        let iters = self
            .bags
            .iter()
            .enumerate()
            .map(|(b, r)| {
                let names: Vec<String> = match only {
                    None => self.selected[b].clone(),
                    Some(set) => self.selected[b]
                        .iter()
                        .filter(|n| {
                            r.topics().iter().enumerate().any(|(ti, t)| {
                                &t.name == *n
                                    && self.map[b].get(&ti).is_some_and(|p| set.contains(p))
                            })
                        })
                        .cloned()
                        .collect(),
                };
                r.messages(&MessageFilter {
                    topics: Some(names),
                    start_time: from,
                    end_time: until,
                })
            })
            .collect::<Vec<_>>();
        let heads = iters.iter().map(|_| None).collect();
        Merged {
            set: Arc::clone(self),
            iters,
            heads,
        }
    }

    /// The last messages of each latched topic before bag time `from` [ns] (up to the topic's
    /// latched depth), in log-time order, and the damage met while reading them.
    pub fn latched_before(self: &Arc<Self>, from: u64) -> (Vec<Msg>, Vec<String>) {
        let latched: HashSet<usize> = self
            .topics
            .iter()
            .enumerate()
            .filter(|(_, t)| t.latched)
            .map(|(i, _)| i)
            .collect();
        if latched.is_empty() || from <= self.start {
            return (Vec::new(), Vec::new());
        }
        let mut last: BTreeMap<usize, VecDeque<Msg>> = BTreeMap::new();
        let mut damage = Vec::new();
        for m in self.messages_of(None, Some(from - 1), Some(&latched)) {
            match m {
                Ok(m) => {
                    let depth = self.topics[m.topic].latched_depth.max(1);
                    let q = last.entry(m.topic).or_default();
                    if q.len() == depth {
                        q.pop_front();
                    }
                    q.push_back(m);
                }
                Err(e) => damage.push(e),
            }
        }
        let mut out: Vec<Msg> = last.into_values().flatten().collect();
        out.sort_by_key(|m| m.log_time);
        (out, damage)
    }

    /// Messages in the bags (all topics, not only the played ones).
    pub fn total_messages(&self) -> u64 {
        self.bags.iter().map(|r| r.message_count()).sum()
    }
}

/// The k-way merge of the bags' message streams.
pub struct Merged {
    set: Arc<BagSet>,
    iters: Vec<MessageIter>,
    heads: Vec<Option<Result<BagMessage, BagError>>>,
}

impl Merged {
    fn fill(&mut self, b: usize) {
        if self.heads[b].is_none() {
            self.heads[b] = self.iters[b].next();
        }
    }

    /// Bytes of the chunks read so far and in all, for progress bars.
    pub fn progress(&self) -> (u64, u64) {
        (
            self.iters.iter().map(|i| i.bytes_read()).sum(),
            self.iters.iter().map(|i| i.bytes_total()).sum(),
        )
    }
}

impl Iterator for Merged {
    /// A message, or the description of damage (file and byte offset).
    type Item = Result<Msg, String>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            for b in 0..self.iters.len() {
                self.fill(b);
            }
            // Damage first: it sits before the messages that follow it in its stream.
            if let Some(b) = self.heads.iter().position(|h| matches!(h, Some(Err(_))))
                && let Some(Err(e)) = self.heads[b].take()
            {
                return Some(Err(e.to_string()));
            }
            let b = self
                .heads
                .iter()
                .enumerate()
                .filter_map(|(b, h)| match h {
                    Some(Ok(m)) => Some((m.log_time, b)),
                    _ => None,
                })
                .min()?
                .1;
            let Some(Ok(m)) = self.heads[b].take() else {
                continue;
            };
            let Some(&topic) = self.set.map[b].get(&m.topic_index) else {
                continue;
            };
            return Some(Ok(Msg {
                topic,
                log_time: m.log_time,
                data: m.data,
            }));
        }
    }
}

// ---- the reader thread -------------------------------------------------------------------------

/// A command to the reader thread.
#[derive(Debug, Clone)]
pub(crate) enum ReaderCmd {
    /// Stream generation `generation` from bag time `from` to `until` [ns]; first the latched topics'
    /// messages before `from` when `prefix`.
    Start {
        generation: u64,
        from: u64,
        until: Option<u64>,
        prefix: bool,
    },
    /// Stop the thread.
    Quit,
}

/// What the reader thread sends.
#[derive(Debug)]
pub(crate) enum ItemKind {
    /// A latched topic's message from before the start point: publish at once.
    Latched(Msg),
    /// A message to play at its time.
    Msg(Msg),
    /// Damage met while reading (file, offset).
    Damage(String),
    /// The end of this generation's stream.
    End,
}

/// An item of a generation (generations change on seek and loop; stale items are dropped).
#[derive(Debug)]
pub(crate) struct Item {
    pub generation: u64,
    pub kind: ItemKind,
}

/// The reader thread's handles.
pub(crate) struct Reader {
    pub cmd: Sender<ReaderCmd>,
    pub data: Receiver<Item>,
    pub thread: Option<JoinHandle<()>>,
}

impl Drop for Reader {
    fn drop(&mut self) {
        let _ = self.cmd.send(ReaderCmd::Quit);
        // Unblock a send on a full queue, then join.
        while self.data.try_recv().is_ok() {}
        if let Some(t) = self.thread.take() {
            // The thread checks its command queue between messages; drain until it is gone.
            loop {
                if t.is_finished() {
                    let _ = t.join();
                    break;
                }
                while self.data.try_recv().is_ok() {}
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
        }
    }
}

/// Starts the reader thread with a read-ahead queue of `queue` messages.
pub(crate) fn spawn_reader(set: Arc<BagSet>, queue: usize) -> Result<Reader, PlayerError> {
    let (cmd_tx, cmd_rx) = mpsc::channel::<ReaderCmd>();
    let (data_tx, data_rx) = mpsc::sync_channel::<Item>(queue.max(1));
    let thread = std::thread::Builder::new()
        .name("bag-reader".into())
        .spawn(move || reader_main(set, cmd_rx, data_tx))
        .map_err(|e| PlayerError::Io {
            path: PathBuf::new(),
            op: "starting the reader thread".into(),
            source: e,
        })?;
    Ok(Reader {
        cmd: cmd_tx,
        data: data_rx,
        thread: Some(thread),
    })
}

fn reader_main(set: Arc<BagSet>, cmds: Receiver<ReaderCmd>, out: SyncSender<Item>) {
    let mut prefixes: HashMap<u64, Vec<Msg>> = HashMap::new();
    let mut prefix_damage_sent: HashSet<String> = HashSet::new();
    let Ok(mut cmd) = cmds.recv() else { return };
    loop {
        let (generation, from, until, prefix) = match cmd {
            ReaderCmd::Quit => return,
            ReaderCmd::Start {
                generation,
                from,
                until,
                prefix,
            } => (generation, from, until, prefix),
        };
        let send = |kind: ItemKind| out.send(Item { generation, kind }).is_ok();
        if prefix {
            let msgs = match prefixes.get(&from) {
                Some(m) => m.clone(),
                None => {
                    let (m, damage) = set.latched_before(from);
                    for d in damage {
                        if prefix_damage_sent.insert(d.clone()) && !send(ItemKind::Damage(d)) {
                            return;
                        }
                    }
                    prefixes.insert(from, m.clone());
                    m
                }
            };
            for m in msgs {
                if !send(ItemKind::Latched(m)) {
                    return;
                }
            }
        }
        let mut next = None;
        for x in set.messages(Some(from), until) {
            match cmds.try_recv() {
                Ok(c) => {
                    next = Some(c);
                    break;
                }
                Err(TryRecvError::Empty) => {}
                Err(TryRecvError::Disconnected) => return,
            }
            let kind = match x {
                Ok(m) => ItemKind::Msg(m),
                Err(e) => ItemKind::Damage(e),
            };
            if !send(kind) {
                return;
            }
        }
        cmd = match next {
            Some(c) => c,
            None => {
                if !send(ItemKind::End) {
                    return;
                }
                match cmds.recv() {
                    Ok(c) => c,
                    Err(_) => return,
                }
            }
        };
    }
}
