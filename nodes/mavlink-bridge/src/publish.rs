//! Publishing the I/O core's outputs on ROS 2 without ever making the MAVLink side wait.
//!
//! Each topic has its own DDS writer on its own thread behind a bounded queue
//! ([`Publishers::dispatch`] only enqueues). A reliable writer whose reader's window is full
//! blocks up to 100 ms (rclcpp's `max_blocking_time`): that delays only its own topic's thread,
//! never the receive path nor the other topics. A full queue drops the new message and counts it
//! per topic; the counts are on `/diagnostics` ("mavlink_bridge: ROS publishing").

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError, sync_channel};

use morphwing_mavlink::convert::{Output, RosMsg, topics};
use morphwing_msgs::diagnostic_msgs::msg::{DiagnosticArray, DiagnosticStatus, KeyValue};
use morphwing_msgs::msg::{Airdata, LinkStatus, MavlinkFrame, StatusText, VehicleState};
use morphwing_msgs::sensor_msgs::msg::{BatteryState, Imu, NavSatFix, TimeReference};
use morphwing_msgs::std_msgs::msg::{Empty, Float64};
use morphwing_ros::qos::{self, QosProfile};
use morphwing_ros::{RosError, RosNode};
use ros2_client::qos::{History, Reliability};

/// Counters of one topic.
#[derive(Debug, Default)]
pub struct TopicCounters {
    /// Messages handed to the DDS writer successfully.
    pub published: AtomicU64,
    /// Messages dropped because the topic's queue was full.
    pub queue_full: AtomicU64,
    /// Messages the DDS writer refused (reliable window still full after the blocking time).
    pub write_errors: AtomicU64,
    /// Messages waiting in the queue.
    pub queued: AtomicU64,
}

/// A snapshot of one topic's counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TopicStats {
    /// Published.
    pub published: u64,
    /// Dropped: queue full.
    pub queue_full: u64,
    /// Dropped: DDS write failed.
    pub write_errors: u64,
    /// Waiting.
    pub queued: u64,
}

struct Route {
    tx: SyncSender<RosMsg>,
    counters: Arc<TopicCounters>,
}

/// The node's publishers: one queue and thread per topic.
pub struct Publishers {
    routes: BTreeMap<&'static str, Route>,
    unrouted: AtomicU64,
}

/// History depth of the sensor topics when they are reliable (`sensor_qos` `default`) [samples]:
/// 0.5 s of IMU at 200 Hz, 0.2 s at 500 Hz (our choice; rclcpp's default profile has 10).
pub const SENSOR_RELIABLE_DEPTH: usize = 100;

/// Topic names and QoS of the publishers.
#[derive(Debug, Clone)]
pub struct PublisherQos {
    /// Sensor topics (imu, global_position, airdata, battery, time_reference).
    pub sensor: QosProfile,
    /// `mavlink/from`: reliable, deep history.
    pub mavlink_from: QosProfile,
    /// `state`: latched.
    pub state: QosProfile,
    /// statustext, link, /diagnostics, /wing/release: rclcpp default.
    pub events: QosProfile,
}

impl PublisherQos {
    /// The profiles for `sensor` (a [`qos::by_name`] name) and a `mavlink/from` depth.
    pub fn new(sensor: &str, mavlink_from_depth: usize) -> Result<PublisherQos, RosError> {
        let mut sensor = qos::by_name(sensor)
            .ok_or_else(|| RosError::Config(format!("sensor_qos {sensor:?}: unknown profile")))?;
        // A reliable sensor topic keeps SENSOR_RELIABLE_DEPTH samples for repair, not rclcpp's
        // 10: at 200-500 Hz a reader that misses a few datagrams (a busy subscriber, a loaded
        // machine) would otherwise find the samples it asks again for already replaced.
        if matches!(sensor.reliability, Reliability::Reliable { .. })
            && let History::KeepLast { depth } = sensor.history
        {
            sensor.history = History::KeepLast {
                depth: depth.max(SENSOR_RELIABLE_DEPTH),
            };
        }
        let mut mavlink_from = qos::default_profile();
        mavlink_from.history = History::KeepLast {
            depth: mavlink_from_depth.max(1),
        };
        Ok(PublisherQos {
            sensor,
            mavlink_from,
            state: qos::latched(),
            events: qos::default_profile(),
        })
    }
}

fn spawn_topic<M>(
    node: &mut RosNode,
    topic: &'static str,
    qos: &QosProfile,
    capacity: usize,
    extract: fn(RosMsg) -> Option<M>,
) -> Result<Route, RosError>
where
    M: morphwing_msgs::RosMessage + ros2_client::Message + Send + 'static,
{
    let publisher = node.publisher::<M>(topic, qos)?;
    let resolved = node.resolve(topic)?;
    let (tx, rx) = sync_channel::<RosMsg>(capacity.max(1));
    let counters = Arc::new(TopicCounters::default());
    let c = Arc::clone(&counters);
    std::thread::Builder::new()
        .name(format!("pub {resolved}"))
        .spawn(move || {
            let mut warned = false;
            while let Ok(m) = rx.recv() {
                c.queued.fetch_sub(1, Ordering::Relaxed);
                let Some(m) = extract(m) else { continue };
                match publisher.publish(m) {
                    Ok(()) => {
                        c.published.fetch_add(1, Ordering::Relaxed);
                    }
                    Err(e) => {
                        c.write_errors.fetch_add(1, Ordering::Relaxed);
                        if !warned {
                            tracing::warn!(topic = %resolved, error = %e, "DDS write failed (counted on /diagnostics; further failures not logged)");
                            warned = true;
                        }
                    }
                }
            }
        })
        .map_err(|e| RosError::Config(format!("starting the publisher thread of {topic}: {e}")))?;
    Ok(Route { tx, counters })
}

impl Publishers {
    /// Creates every publisher of the bridge on `node`, each with a queue of `capacity`.
    pub fn new(
        node: &mut RosNode,
        q: &PublisherQos,
        capacity: usize,
    ) -> Result<Publishers, RosError> {
        let mut routes = BTreeMap::new();
        macro_rules! route {
            ($topic:expr, $qos:expr, $variant:ident, $ty:ty) => {
                routes.insert(
                    $topic,
                    spawn_topic::<$ty>(node, $topic, $qos, capacity, |m| match m {
                        RosMsg::$variant(x) => Some(x),
                        _ => None,
                    })?,
                );
            };
        }
        route!(topics::STATE, &q.state, State, VehicleState);
        route!(topics::IMU_DATA, &q.sensor, Imu, Imu);
        route!(topics::IMU_DATA_RAW, &q.sensor, Imu, Imu);
        route!(topics::GLOBAL, &q.sensor, NavSatFix, NavSatFix);
        route!(topics::REL_ALT, &q.sensor, Float64, Float64);
        route!(topics::AIRDATA, &q.sensor, Airdata, Airdata);
        route!(topics::BATTERY, &q.sensor, Battery, BatteryState);
        route!(
            topics::TIME_REFERENCE,
            &q.sensor,
            TimeReference,
            TimeReference
        );
        route!(topics::STATUSTEXT, &q.events, StatusText, StatusText);
        route!(
            topics::MAVLINK_FROM,
            &q.mavlink_from,
            MavlinkFrame,
            MavlinkFrame
        );
        route!(topics::LINK, &q.events, LinkStatus, LinkStatus);
        route!(topics::DIAGNOSTICS, &q.events, Diagnostics, DiagnosticArray);
        route!(topics::WING_RELEASE, &q.events, Empty, Empty);
        Ok(Publishers {
            routes,
            unrouted: AtomicU64::new(0),
        })
    }

    /// The topics published (as the core names them: relative, or absolute with '/').
    pub fn topics(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.routes.keys().copied()
    }

    /// Enqueues `o` for its topic's writer; never blocks. Returns false when it was dropped
    /// (queue full, or a topic the node does not publish).
    pub fn dispatch(&self, o: Output) -> bool {
        let Some(r) = self.routes.get(o.topic) else {
            self.unrouted.fetch_add(1, Ordering::Relaxed);
            tracing::debug!(
                topic = o.topic,
                "output for a topic the node does not publish"
            );
            return false;
        };
        r.counters.queued.fetch_add(1, Ordering::Relaxed);
        match r.tx.try_send(o.msg) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                r.counters.queued.fetch_sub(1, Ordering::Relaxed);
                let n = r.counters.queue_full.fetch_add(1, Ordering::Relaxed);
                if n.is_power_of_two() || n == 0 {
                    tracing::warn!(
                        topic = o.topic,
                        dropped = n + 1,
                        "publish queue full: message dropped (a subscriber too slow for a reliable topic?)"
                    );
                }
                false
            }
        }
    }

    /// Counters of every topic.
    pub fn stats(&self) -> BTreeMap<&'static str, TopicStats> {
        self.routes
            .iter()
            .map(|(k, r)| {
                let c = &r.counters;
                (
                    *k,
                    TopicStats {
                        published: c.published.load(Ordering::Relaxed),
                        queue_full: c.queue_full.load(Ordering::Relaxed),
                        write_errors: c.write_errors.load(Ordering::Relaxed),
                        queued: c.queued.load(Ordering::Relaxed),
                    },
                )
            })
            .collect()
    }

    /// The "mavlink_bridge: ROS publishing" status: per topic published / dropped / queued;
    /// WARN when anything was dropped.
    pub fn diagnostic_status(&self, hardware_id: &str) -> DiagnosticStatus {
        let stats = self.stats();
        let dropped: u64 = stats.values().map(|s| s.queue_full + s.write_errors).sum();
        let published: u64 = stats.values().map(|s| s.published).sum();
        let mut values = vec![
            KeyValue {
                key: "Published".into(),
                value: published.to_string(),
            },
            KeyValue {
                key: "Dropped".into(),
                value: dropped.to_string(),
            },
        ];
        for (topic, s) in &stats {
            values.push(KeyValue {
                key: topic.to_string(),
                value: format!(
                    "published {}, queued {}, dropped {} (queue full) + {} (DDS write)",
                    s.published, s.queued, s.queue_full, s.write_errors
                ),
            });
        }
        DiagnosticStatus {
            level: if dropped > 0 {
                DiagnosticStatus::WARN
            } else {
                DiagnosticStatus::OK
            },
            name: "mavlink_bridge: ROS publishing".into(),
            message: if dropped > 0 {
                format!("{dropped} messages dropped")
            } else {
                "no message dropped".into()
            },
            hardware_id: hardware_id.to_string(),
            values,
        }
    }
}
