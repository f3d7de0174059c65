//! The live loads monitor inside the recorder: a thread running the one loads pipeline
//! ([`morphwing_report::LoadsProcessor`]) on the recorded IMU, air-data and lock-status
//! messages, in the bag's log-time order. Its outputs are written into the bag directly (with
//! the log time of the input that produced them) and published on `/loads/load_factor` and
//! `/loads/events`. The loads library logs every event as it opens and closes (`info` for
//! WARNING, `warn` for the others); the recorder adds an `error` line for LIMIT_EXCEEDED,
//! ULTIMATE_EXCEEDED and CRITICAL openings so that they stand out in a launch log.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::Receiver;
use std::thread::JoinHandle;

use morphwing_bag::ThreadedWriter;
use morphwing_loads::EventKind;
use morphwing_msgs::msg::{LoadFactor, OverloadEvent};
use morphwing_report::loads::{LoadsMsg, LoadsOutput};
use morphwing_report::{LoadsCounters, LoadsProcessor};

use crate::ingest::LoadsIn;

/// QoS history depth of `/loads/events` (reliable, transient local): a monitor started late
/// still gets the last this-many episode messages (our choice: 100 openings and closings,
/// more than any test flight has).
pub const EVENTS_HISTORY_DEPTH: usize = 100;

/// The publishers.
pub struct LoadsPublishers {
    /// `/loads/load_factor`.
    pub load_factor: ros2_client::Publisher<LoadFactor>,
    /// `/loads/events`.
    pub events: ros2_client::Publisher<OverloadEvent>,
}

/// What the loads thread did.
#[derive(Debug, Clone, Default)]
pub struct LiveLoadsSummary {
    /// Pipeline counters.
    pub counters: LoadsCounters,
    /// LoadFactor messages written and published.
    pub load_factors: u64,
    /// OverloadEvent messages written and published.
    pub events: u64,
    /// Outputs the bag writer refused (queue full).
    pub not_recorded: u64,
    /// Publications DDS refused.
    pub publish_errors: u64,
}

/// A running loads thread.
pub struct LiveLoads {
    thread: Option<JoinHandle<LiveLoadsSummary>>,
    /// Outputs written so far.
    pub outputs: Arc<AtomicU64>,
}

impl LiveLoads {
    /// Starts the thread: reads `rx` until it closes, then finishes the open episodes.
    pub fn start(
        mut proc: LoadsProcessor,
        rx: Receiver<LoadsIn>,
        writer: Arc<ThreadedWriter>,
        pubs: Option<LoadsPublishers>,
    ) -> std::io::Result<Self> {
        let outputs = Arc::new(AtomicU64::new(0));
        let out2 = outputs.clone();
        let thread = std::thread::Builder::new()
            .name("loads".into())
            .spawn(move || {
                let mut s = LiveLoadsSummary::default();
                let mut last_log = 0u64;
                for m in rx.iter() {
                    last_log = m.log_time_ns;
                    let outs = match proc.push_cdr(
                        &m.topic,
                        m.input.type_name(),
                        m.log_time_ns,
                        &m.data,
                    ) {
                        Ok(o) => o,
                        Err(e) => {
                            if proc.counters().decode_errors <= 10 {
                                tracing::warn!("{e}");
                            }
                            continue;
                        }
                    };
                    emit(outs, m.log_time_ns, &writer, pubs.as_ref(), &mut s, &out2);
                }
                let outs = proc.finish();
                emit(outs, last_log, &writer, pubs.as_ref(), &mut s, &out2);
                s.counters = proc.counters();
                s
            })?;
        Ok(LiveLoads {
            thread: Some(thread),
            outputs,
        })
    }

    /// Waits for the thread (after the input channel was closed).
    pub fn join(mut self) -> LiveLoadsSummary {
        self.thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default()
    }
}

fn emit(
    outs: Vec<LoadsOutput>,
    log_time_ns: u64,
    writer: &ThreadedWriter,
    pubs: Option<&LoadsPublishers>,
    s: &mut LiveLoadsSummary,
    count: &AtomicU64,
) {
    for o in outs {
        if let Some(ev) = &o.event
            && ev.in_progress
            && ev.kind != EventKind::Warning
        {
            tracing::error!("structural load episode: {}", ev.description);
        }
        match o.to_cdr() {
            Ok(cdr) => {
                if writer
                    .try_write(o.topic.clone(), log_time_ns, o.stamp_ns.max(0) as u64, cdr)
                    .is_err()
                {
                    s.not_recorded += 1;
                }
            }
            Err(e) => tracing::error!("{e}"),
        }
        count.fetch_add(1, Ordering::Relaxed);
        let r = match (pubs, o.msg) {
            (Some(p), LoadsMsg::LoadFactor(m)) => {
                s.load_factors += 1;
                p.load_factor.publish(*m).map_err(|e| format!("{e:?}"))
            }
            (Some(p), LoadsMsg::Event(m)) => {
                s.events += 1;
                p.events.publish(*m).map_err(|e| format!("{e:?}"))
            }
            (None, LoadsMsg::LoadFactor(_)) => {
                s.load_factors += 1;
                Ok(())
            }
            (None, LoadsMsg::Event(_)) => {
                s.events += 1;
                Ok(())
            }
        };
        if let Err(e) = r {
            s.publish_errors += 1;
            if s.publish_errors <= 5 {
                tracing::warn!("publishing {}: {e}", o.topic);
            }
        }
    }
}
