//! The publisher QoS of a replayed topic: rosbag2's rule (the recorded profile, with rosbag2's
//! default history keep_last 10, when every recorded profile agrees on the policies that matter
//! for compatibility; else rosbag2's default profile), converted from the rosbag2 form
//! ([`morphwing_bag::QosProfile`]) to the form the DDS layer takes ([`ros2_client::QosProfile`]).

use std::time::Duration;

use morphwing_bag::qos::{self as bagqos, QosDuration};
use ros2_client::qos::{Durability, History, Liveliness, Reliability, WhenFull};

/// The QoS profile type the DDS layer takes.
pub type RosQos = ros2_client::QosProfile;

fn duration(d: &QosDuration) -> Option<Duration> {
    // rmw: {0, 0} is "unspecified" (the middleware default: infinite), INFINITE is infinite.
    if d.is_infinite() || *d == QosDuration::UNSPECIFIED {
        None
    } else {
        let ns = d.as_nanos().min(u64::MAX as u128) as u64;
        Some(Duration::from_nanos(ns))
    }
}

/// Converts a rosbag2 QoS profile to the DDS layer's. Policies rmw leaves to the middleware
/// (`system_default`, `unknown`, `best_available`) get Fast DDS's publisher defaults: reliable,
/// volatile, automatic liveliness. A reliable `publish` waits at most
/// [`morphwing_ros::qos::MAX_BLOCKING`] for room in the send window, as rclcpp publishers do.
pub fn to_ros(q: &bagqos::QosProfile) -> RosQos {
    let history = match q.history {
        bagqos::History::KeepAll => History::KeepAll,
        _ => History::KeepLast {
            depth: (q.depth.max(1)).min(usize::MAX as u64) as usize,
        },
    };
    let reliability = match q.reliability {
        bagqos::Reliability::BestEffort => Reliability::BestEffort,
        _ => Reliability::Reliable {
            when_full: WhenFull::Wait(morphwing_ros::qos::MAX_BLOCKING),
        },
    };
    let durability = match q.durability {
        bagqos::Durability::TransientLocal => Durability::TransientLocal,
        _ => Durability::Volatile,
    };
    let liveliness = match q.liveliness {
        bagqos::Liveliness::ManualByTopic => Liveliness::ManualByTopic,
        _ => Liveliness::Automatic,
    };
    RosQos {
        reliability,
        durability,
        history,
        deadline: duration(&q.deadline),
        lifespan: duration(&q.lifespan),
        liveliness,
        liveliness_lease: duration(&q.liveliness_lease_duration),
    }
}

/// The publisher QoS rosbag2's player uses for a topic recorded with `offered` profiles, and
/// whether the recorded profiles agreed (when they do not, rosbag2 warns and uses its default).
pub fn playback_qos(offered: &[bagqos::QosProfile]) -> (bagqos::QosProfile, bool) {
    bagqos::adapt_offer_to_recorded_offers(offered)
}

/// The number of messages of a latched topic re-sent before playback starts at a later point
/// (a start offset, a seek, every loop): the depth the original publishers kept, when the bag
/// recorded it (a keep_last depth > 0), else 1 (the current value, as ROS 1 rosbag does).
/// rosbag2 records depth 0 / history unknown from DDS discovery, which does not carry it.
pub fn latched_depth(offered: &[bagqos::QosProfile]) -> usize {
    offered
        .iter()
        .filter(|p| p.history == bagqos::History::KeepLast && p.depth > 0)
        .map(|p| p.depth.min(1000) as usize)
        .max()
        .unwrap_or(1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use morphwing_bag::qos::parse_offered_qos_profiles;

    #[test]
    fn foxy_integer_profiles_convert() {
        // The talker fixture's /rosout: reliable, transient local, lifespan 10 s, Foxy infinities.
        let t = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 10\n    nsec: 0\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n  avoid_ros_namespace_conventions: false";
        let offered = parse_offered_qos_profiles(t).unwrap();
        let (p, agree) = playback_qos(&offered);
        assert!(agree);
        let r = to_ros(&p);
        assert!(matches!(r.reliability, Reliability::Reliable { .. }));
        assert_eq!(r.durability, Durability::TransientLocal);
        assert_eq!(r.history, History::KeepLast { depth: 10 });
        assert_eq!(r.deadline, None);
        assert_eq!(r.lifespan, Some(Duration::from_secs(10)));
        assert_eq!(r.liveliness_lease, None);
        assert_eq!(latched_depth(&offered), 1);
    }

    #[test]
    fn disagreeing_profiles_fall_back_to_the_default() {
        let a = bagqos::QosProfile {
            reliability: bagqos::Reliability::BestEffort,
            ..Default::default()
        };
        let b = bagqos::QosProfile::default();
        let (p, agree) = playback_qos(&[a, b]);
        assert!(!agree);
        let r = to_ros(&p);
        assert!(matches!(r.reliability, Reliability::Reliable { .. }));
        assert_eq!(r.durability, Durability::Volatile);
    }

    #[test]
    fn best_effort_and_depths() {
        let a = bagqos::QosProfile {
            reliability: bagqos::Reliability::BestEffort,
            depth: 5,
            ..Default::default()
        };
        let r = to_ros(&playback_qos(std::slice::from_ref(&a)).0);
        assert_eq!(r.reliability, Reliability::BestEffort);
        assert_eq!(latched_depth(&[a]), 5);
    }
}
