//! The path of one received message: stamped, queued to the bag writer, and (for the loads
//! inputs) handed to the loads thread, all under one lock, so that the order the loads thread
//! sees is the bag's log-time order and the offline report over the bag runs the very same
//! sequence (live and offline agree by construction).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::{Arc, Mutex};

use morphwing_bag::ThreadedWriter;
use morphwing_report::loads::LoadsInput;

/// One loads input, as recorded.
#[derive(Debug)]
pub struct LoadsIn {
    /// Which input.
    pub input: LoadsInput,
    /// Its topic.
    pub topic: Arc<str>,
    /// Its log time in the bag, ns.
    pub log_time_ns: u64,
    /// Its CDR bytes.
    pub data: Vec<u8>,
}

/// Counters of one topic.
#[derive(Debug, Default)]
pub struct TopicCounters {
    /// Messages received from DDS.
    pub received: AtomicU64,
    /// Messages handed to the bag writer.
    pub written: AtomicU64,
    /// Messages dropped because the writer queue was full.
    pub dropped: AtomicU64,
    /// Messages not recorded because `use_sim_time` is on and no `/clock` arrived yet (as
    /// rosbag2: "until first /clock message is received, no messages will be written").
    pub before_clock: AtomicU64,
}

struct State {
    last_ns: u64,
    loads: Option<SyncSender<LoadsIn>>,
}

/// Shared by every reader task.
pub struct Ingest {
    state: Mutex<State>,
    writer: Arc<ThreadedWriter>,
    clock: morphwing_ros::Clock,
    /// Loads inputs dropped because the loads thread's queue was full.
    pub loads_dropped: AtomicU64,
}

impl Ingest {
    /// Messages go to `writer`; loads inputs also to `loads`. Log times come from `clock`
    /// (system time, or /clock with use_sim_time).
    pub fn new(
        writer: Arc<ThreadedWriter>,
        loads: Option<SyncSender<LoadsIn>>,
        clock: morphwing_ros::Clock,
    ) -> Self {
        Ingest {
            state: Mutex::new(State { last_ns: 0, loads }),
            writer,
            clock,
            loads_dropped: AtomicU64::new(0),
        }
    }

    /// Stops handing messages to the loads thread (its channel closes once this and the
    /// pending sends are gone).
    pub fn close_loads(&self) {
        if let Ok(mut g) = self.state.lock() {
            g.loads = None;
        }
    }

    /// Records one message received on `topic`: log time = now (never earlier than the
    /// previous message's, so the bag's log-time order is the arrival order), publish time =
    /// the writer's source timestamp when it sent one, else the log time. Never blocks on the
    /// disk: a full writer queue drops the message and counts it.
    pub fn record(
        &self,
        topic: &Arc<str>,
        loads: Option<LoadsInput>,
        counters: &TopicCounters,
        source_time_ns: Option<i64>,
        data: Vec<u8>,
    ) {
        counters.received.fetch_add(1, Ordering::Relaxed);
        if self.clock.use_sim_time() && !self.clock.sim_time_seen() {
            counters.before_clock.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let mut g = match self.state.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        let now = (self.clock.now_ns().max(0) as u64).max(g.last_ns);
        g.last_ns = now;
        let publish = source_time_ns.map_or(now, |t| t.max(0) as u64);
        let copy = match (loads, &g.loads) {
            (Some(_), Some(_)) => Some(data.clone()),
            _ => None,
        };
        match self.writer.try_write(topic.clone(), now, publish, data) {
            Ok(()) => {
                counters.written.fetch_add(1, Ordering::Relaxed);
            }
            Err(_) => {
                let n = counters.dropped.fetch_add(1, Ordering::Relaxed) + 1;
                if n == 1 || n.is_power_of_two() {
                    tracing::error!(
                        "{topic}: bag writer queue full (the disk cannot keep up): {n} message(s) dropped so far"
                    );
                }
                // Not in the bag: not for the loads either (they must agree with the bag).
                return;
            }
        }
        if let (Some(input), Some(data), Some(tx)) = (loads, copy, &g.loads) {
            let m = LoadsIn {
                input,
                topic: topic.clone(),
                log_time_ns: now,
                data,
            };
            if let Err(TrySendError::Full(_)) = tx.try_send(m) {
                let n = self.loads_dropped.fetch_add(1, Ordering::Relaxed) + 1;
                if n == 1 || n.is_power_of_two() {
                    tracing::error!(
                        "loads thread behind: {n} loads input(s) not evaluated live (the report at the end still covers them)"
                    );
                }
            }
        }
    }
}
