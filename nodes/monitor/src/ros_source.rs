//! The ROS 2 source: the bridge's, the wing node's and the loads node's topics.
//!
//! QoS as the publishers offer it and REP-2003 recommends for readers: the latched topics
//! (`state`, `lock_status`) with reliable + transient local depth 1, so the current value
//! arrives on joining; every other topic with sensor-data QoS (best effort, keep last 5),
//! which matches reliable and best-effort writers alike and never holds a publisher back.
//! Topic names are `<ns>/<name>` with the namespaces of `--uav-ns`, `--wing-ns` and
//! `--loads-ns`, then `--ros-args -r` remaps as rcl applies them.

use std::sync::{Arc, Mutex};

use futures::StreamExt;
use morphwing_msgs::RosMessage;
use morphwing_msgs::msg::{
    Airdata, LinkStatus, LoadFactor, LockStatus, OverloadEvent, StatusText, VehicleState,
    WingDeploymentState,
};
use morphwing_msgs::sensor_msgs::msg::{BatteryState, Imu, NavSatFix};
use morphwing_msgs::std_msgs::msg::{Empty, Float64};
use morphwing_ros::qos::{self, QosProfile};
use morphwing_ros::{NodeSpec, RosArgs, RosNode};

use crate::MonitorError;
use crate::model::{Model, Release, Update};

/// Default node name (`__node:=` renames it).
pub const NODE_NAME: &str = "morphwing_monitor";

/// Topic prefixes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Namespaces {
    /// The bridge's namespace (default `/uav`).
    pub uav: String,
    /// The wing node's namespace (default `/wing`).
    pub wing: String,
    /// The loads node's namespace (default `/loads`).
    pub loads: String,
}

impl Default for Namespaces {
    fn default() -> Self {
        Namespaces {
            uav: "/uav".into(),
            wing: "/wing".into(),
            loads: "/loads".into(),
        }
    }
}

/// `ns` + `/` + `name`, without doubled or trailing slashes.
pub fn join(ns: &str, name: &str) -> String {
    let ns = ns.trim_end_matches('/');
    if ns.is_empty() {
        format!("/{name}")
    } else {
        format!("{ns}/{name}")
    }
}

/// The topics of one monitor: (resolved name, ROS type), in subscription order.
pub fn topic_list(ns: &Namespaces, wing_only: bool) -> Vec<(String, &'static str)> {
    let mut v = Vec::new();
    if !wing_only {
        v.push((join(&ns.uav, "state"), VehicleState::TYPE_NAME));
        v.push((join(&ns.uav, "imu/data"), Imu::TYPE_NAME));
        v.push((join(&ns.uav, "airdata"), Airdata::TYPE_NAME));
        v.push((
            join(&ns.uav, "global_position/global"),
            NavSatFix::TYPE_NAME,
        ));
        v.push((join(&ns.uav, "global_position/rel_alt"), Float64::TYPE_NAME));
        v.push((join(&ns.uav, "battery"), BatteryState::TYPE_NAME));
        v.push((join(&ns.uav, "link"), LinkStatus::TYPE_NAME));
        v.push((join(&ns.uav, "statustext"), StatusText::TYPE_NAME));
        v.push((join(&ns.loads, "load_factor"), LoadFactor::TYPE_NAME));
        v.push((join(&ns.loads, "events"), OverloadEvent::TYPE_NAME));
    }
    v.push((
        join(&ns.wing, "deployment_state"),
        WingDeploymentState::TYPE_NAME,
    ));
    v.push((join(&ns.wing, "lock_status"), LockStatus::TYPE_NAME));
    v.push((join(&ns.wing, "release"), Empty::TYPE_NAME));
    v
}

fn lock(model: &Mutex<Model>) -> std::sync::MutexGuard<'_, Model> {
    match model.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    }
}

fn subscribe<M, F>(
    node: &mut RosNode,
    topic: &str,
    profile: &QosProfile,
    model: &Arc<Mutex<Model>>,
    to_update: F,
) -> Result<(), MonitorError>
where
    M: RosMessage + ros2_client::Message + Send + Sync + 'static,
    F: Fn(M) -> Update + Send + 'static,
{
    let resolved = node.resolve(topic).map_err(MonitorError::Ros)?;
    let sub = node
        .subscription::<M>(topic, profile)
        .map_err(MonitorError::Ros)?;
    tracing::debug!(topic = %resolved, type_name = M::TYPE_NAME, "subscribed");
    let model = Arc::clone(model);
    tokio::spawn(async move {
        let mut stream = Box::pin(sub.async_stream());
        let mut bad = 0u64;
        while let Some(r) = stream.next().await {
            match r {
                Ok((msg, _info)) => {
                    let u = to_update(msg);
                    let now = morphwing_ros::clock::system_now_ns();
                    lock(&model).apply(u, now);
                }
                Err(e) => {
                    bad += 1;
                    // Logged at the first bad sample and then every 100th: a wrong-typed
                    // publisher must not flood the log.
                    if bad == 1 || bad.is_multiple_of(100) {
                        tracing::warn!(topic = %resolved, count = bad, "sample not readable: {e:?}");
                    }
                }
            }
        }
    });
    Ok(())
}

/// Creates the node and subscribes; the node must live as long as the monitor. With
/// `wing_only`, only the wing topics (for `--url --with-ros`).
pub fn start(
    ns: &Namespaces,
    wing_only: bool,
    ros_args: &RosArgs,
    model: &Arc<Mutex<Model>>,
) -> Result<RosNode, MonitorError> {
    let mut node =
        RosNode::new(NodeSpec::new(NODE_NAME, "/"), ros_args).map_err(MonitorError::Ros)?;
    node.start().map_err(MonitorError::Ros)?;
    let sensor = qos::sensor_data();
    let latched = qos::latched();
    if !wing_only {
        subscribe::<VehicleState, _>(
            &mut node,
            &join(&ns.uav, "state"),
            &latched,
            model,
            Update::Vehicle,
        )?;
        subscribe::<Imu, _>(
            &mut node,
            &join(&ns.uav, "imu/data"),
            &sensor,
            model,
            Update::Imu,
        )?;
        subscribe::<Airdata, _>(
            &mut node,
            &join(&ns.uav, "airdata"),
            &sensor,
            model,
            Update::Airdata,
        )?;
        subscribe::<NavSatFix, _>(
            &mut node,
            &join(&ns.uav, "global_position/global"),
            &sensor,
            model,
            Update::Global,
        )?;
        subscribe::<Float64, _>(
            &mut node,
            &join(&ns.uav, "global_position/rel_alt"),
            &sensor,
            model,
            |m| Update::RelAlt(m.data),
        )?;
        subscribe::<BatteryState, _>(
            &mut node,
            &join(&ns.uav, "battery"),
            &sensor,
            model,
            Update::Battery,
        )?;
        subscribe::<LinkStatus, _>(
            &mut node,
            &join(&ns.uav, "link"),
            &sensor,
            model,
            Update::Link,
        )?;
        subscribe::<StatusText, _>(
            &mut node,
            &join(&ns.uav, "statustext"),
            &sensor,
            model,
            Update::StatusText,
        )?;
        subscribe::<LoadFactor, _>(
            &mut node,
            &join(&ns.loads, "load_factor"),
            &sensor,
            model,
            Update::LoadFactor,
        )?;
        subscribe::<OverloadEvent, _>(
            &mut node,
            &join(&ns.loads, "events"),
            &sensor,
            model,
            Update::Overload,
        )?;
    }
    subscribe::<WingDeploymentState, _>(
        &mut node,
        &join(&ns.wing, "deployment_state"),
        &sensor,
        model,
        Update::Deployment,
    )?;
    subscribe::<LockStatus, _>(
        &mut node,
        &join(&ns.wing, "lock_status"),
        &latched,
        model,
        Update::Lock,
    )?;
    subscribe::<Empty, _>(
        &mut node,
        &join(&ns.wing, "release"),
        &sensor,
        model,
        |_| Update::Release(Release::Ros),
    )?;
    tracing::info!(
        node = %node.fully_qualified_name(),
        domain = node.domain_id(),
        "subscribed to {} topics",
        topic_list(ns, wing_only).len()
    );
    Ok(node)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_names() {
        assert_eq!(join("/uav", "state"), "/uav/state");
        assert_eq!(join("/uav/", "state"), "/uav/state");
        assert_eq!(join("/", "state"), "/state");
        assert_eq!(join("", "state"), "/state");
        assert_eq!(join("vehicle", "imu/data"), "vehicle/imu/data");
        let t = topic_list(&Namespaces::default(), false);
        assert_eq!(t.len(), 13);
        assert!(t.contains(&("/loads/load_factor".into(), "morphwing_msgs/msg/LoadFactor")));
        assert!(t.contains(&("/uav/imu/data".into(), "sensor_msgs/msg/Imu")));
        let w = topic_list(&Namespaces::default(), true);
        assert_eq!(
            w.iter().map(|x| x.0.as_str()).collect::<Vec<_>>(),
            [
                "/wing/deployment_state",
                "/wing/lock_status",
                "/wing/release"
            ]
        );
    }
}
