//! Time: the system clock, or the simulated time from `/clock` (rosgraph_msgs/Clock) when the
//! node's `use_sim_time` parameter is true, as rclcpp's TimeSource does. ros2-client subscribes
//! `/clock` with the wrong type (builtin_interfaces/Time), so morphwing does it itself.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

/// Nanoseconds since the Unix epoch by the system clock.
pub fn system_now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

/// A node's clock: system time, or `/clock` time when `use_sim_time` is on. Cheap to clone.
#[derive(Clone, Debug, Default)]
pub struct Clock {
    inner: Arc<ClockInner>,
}

#[derive(Debug, Default)]
struct ClockInner {
    use_sim_time: AtomicBool,
    /// Latest /clock value, ns; 0 before the first message (ROS 2: time is zero until /clock).
    sim_ns: AtomicI64,
    /// Whether any /clock message arrived.
    sim_seen: AtomicBool,
}

impl Clock {
    /// A clock reading the system time.
    pub fn system() -> Self {
        Self::default()
    }

    /// Whether the clock follows `/clock`.
    pub fn use_sim_time(&self) -> bool {
        self.inner.use_sim_time.load(Ordering::Relaxed)
    }

    /// Switches between system time and `/clock` time.
    pub fn set_use_sim_time(&self, on: bool) {
        self.inner.use_sim_time.store(on, Ordering::Relaxed);
    }

    /// Records a `/clock` value (ns).
    pub fn set_sim_time(&self, ns: i64) {
        self.inner.sim_ns.store(ns, Ordering::Relaxed);
        self.inner.sim_seen.store(true, Ordering::Relaxed);
    }

    /// Whether a `/clock` message has arrived.
    pub fn sim_time_seen(&self) -> bool {
        self.inner.sim_seen.load(Ordering::Relaxed)
    }

    /// Current time in ns: `/clock` time when `use_sim_time` (0 until the first message), else
    /// the system time since the Unix epoch.
    pub fn now_ns(&self) -> i64 {
        if self.use_sim_time() {
            self.inner.sim_ns.load(Ordering::Relaxed)
        } else {
            system_now_ns()
        }
    }

    /// Current time as a ROS stamp.
    pub fn now_stamp(&self) -> morphwing_msgs::builtin_interfaces::msg::Time {
        morphwing_msgs::builtin_interfaces::msg::Time::from_nanos(self.now_ns())
    }
}
