//! The ROS 2 node plumbing morphwing's nodes share, on ros2-client 0.12 / RustDDS 0.15:
//!
//! - [`node::RosNode`]: the domain from `ROS_DOMAIN_ID`, name and namespace with `--ros-args`
//!   remapping (`-r from:=to`, `__ns`, `__node`), typed parameters (defaults, `--params-file`,
//!   `-p`) served through the rcl_interfaces parameter services with validation and change
//!   notification, `/clock` as rosgraph_msgs/Clock with `use_sim_time`;
//! - [`args`]: `--ros-args` parsing as rcl does it, with clear errors;
//! - [`qos`]: rclcpp's named QoS profiles;
//! - [`raw`]: raw-CDR publishers and subscriptions of any type (recorder, player);
//! - [`shutdown`]: SIGINT/SIGTERM handling; [`logging`]: tracing set-up;
//! - [`testing`]: a private ROS domain per test process.

pub mod args;
pub mod clock;
pub mod logging;
pub mod names;
pub mod node;
pub mod params;
pub mod qos;
pub mod raw;
pub mod services;
pub mod shutdown;
pub mod testing;

pub use args::{RosArgs, RosArgsError, split_ros_args};
pub use clock::Clock;
pub use node::{NodeSpec, ParamChange, ParamDecl, RosNode};
pub use params::ParamValue;

/// An error of the node plumbing.
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    /// A configuration problem (arguments, names, parameters, environment).
    #[error("{0}")]
    Config(String),
    /// The DDS layer refused something.
    #[error("DDS: {0}")]
    Dds(String),
}
