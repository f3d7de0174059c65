//! Named QoS profiles matching rclcpp's (rclcpp/qos.hpp, rmw/qos_profiles.h), so that our topics
//! match what ROS 2 users and tools expect. ros2-client's own defaults differ (its subscription
//! default is best effort, depth 1): every topic in morphwing takes one of these explicitly.

use std::time::Duration;

pub use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, Liveliness, Reliability, WhenFull};

/// How long a reliable `publish` waits for room in a full send window before failing: 100 ms,
/// Fast DDS's default `max_blocking_time` (what rclcpp publishers get).
pub const MAX_BLOCKING: Duration = Duration::from_millis(100);

const fn base(reliability: Reliability, durability: Durability, depth: usize) -> QosProfile {
    QosProfile {
        reliability,
        durability,
        history: History::KeepLast { depth },
        deadline: None,
        lifespan: None,
        liveliness: Liveliness::Automatic,
        liveliness_lease: None,
    }
}

const RELIABLE: Reliability = Reliability::Reliable {
    when_full: WhenFull::Wait(MAX_BLOCKING),
};

/// rclcpp's default (`rmw_qos_profile_default`): reliable, volatile, keep last 10.
pub const fn default_profile() -> QosProfile {
    base(RELIABLE, Durability::Volatile, 10)
}

/// `rmw_qos_profile_sensor_data` (rclcpp `SensorDataQoS`): best effort, volatile, keep last 5.
pub const fn sensor_data() -> QosProfile {
    base(Reliability::BestEffort, Durability::Volatile, 5)
}

/// Latched state (`rclcpp::QoS(1).transient_local()`): reliable, transient local, keep last 1,
/// so a late subscriber gets the current value.
pub const fn latched() -> QosProfile {
    base(RELIABLE, Durability::TransientLocal, 1)
}

/// `/clock` (rclcpp `ClockQoS`, rclpy's TimeSource subscription): best effort, volatile, keep
/// last 1.
pub const fn clock() -> QosProfile {
    base(Reliability::BestEffort, Durability::Volatile, 1)
}

/// `rmw_qos_profile_services_default`: reliable, volatile, keep last 10.
pub const fn services() -> QosProfile {
    base(RELIABLE, Durability::Volatile, 10)
}

/// `rmw_qos_profile_parameter_events`: reliable, volatile, keep last 1000.
pub const fn parameter_events() -> QosProfile {
    base(RELIABLE, Durability::Volatile, 1000)
}

/// A profile by the name used in configuration files: `default`, `sensor_data`, `latched`,
/// `clock`, `services`.
pub fn by_name(name: &str) -> Option<QosProfile> {
    Some(match name {
        "default" => default_profile(),
        "sensor_data" => sensor_data(),
        "latched" => latched(),
        "clock" => clock(),
        "services" => services(),
        _ => return None,
    })
}

/// Whether a reader with QoS `reader` matches a writer with QoS `writer` (DDS request/offered
/// rules for reliability and durability, which are the ones ROS 2 profiles differ in).
pub fn compatible(writer: &QosProfile, reader: &QosProfile) -> bool {
    let rel_ok = !(matches!(reader.reliability, Reliability::Reliable { .. })
        && matches!(writer.reliability, Reliability::BestEffort));
    let dur_ok = !(matches!(reader.durability, Durability::TransientLocal)
        && matches!(writer.durability, Durability::Volatile));
    rel_ok && dur_ok
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiles_match_rclcpp() {
        assert_eq!(default_profile().history, History::KeepLast { depth: 10 });
        assert!(matches!(
            default_profile().reliability,
            Reliability::Reliable { .. }
        ));
        assert_eq!(sensor_data().reliability, Reliability::BestEffort);
        assert_eq!(sensor_data().history, History::KeepLast { depth: 5 });
        assert_eq!(latched().durability, Durability::TransientLocal);
        assert_eq!(latched().history, History::KeepLast { depth: 1 });
        assert!(compatible(&latched(), &default_profile()));
        assert!(!compatible(&sensor_data(), &default_profile()));
        assert!(compatible(&default_profile(), &sensor_data()));
        assert!(!compatible(&default_profile(), &latched()));
    }
}
