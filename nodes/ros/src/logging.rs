//! Logging set-up for the `morphwing` binaries: `tracing` to stderr, level from `--log-level`
//! (ROS style) or `RUST_LOG`.

use crate::args::RosArgs;

/// Log directives for the DDS libraries (RUST_LOG overrides them):
/// - RustDDS and ros2-client at warn;
/// - RustDDS's discovery database off: ros2-client's spinner always reads `/clock` as
///   `builtin_interfaces/Time` (its quirk, ../shared/reference/ros2-interop.md), our plumbing
///   reads it as the right `rosgraph_msgs/Clock`, and RustDDS logs the two types of one topic in
///   one participant as an ERROR "Inconsistent topic update" at every start; harmless;
/// - RustDDS's publisher/subscriber module off: its only error logs are failures to tell its
///   discovery thread about a new topic or a removed endpoint ("shouldn't be that serious", its
///   own comment), which happen for every endpoint of a node whose DDS participant stops before
///   ros2-client's spinner task drops its parameter services at exit ("Cannot remove Reader");
/// - ros2-client's ROS_DISTRO check at error: we run without a ROS install, where ROS_DISTRO is
///   unset, and it would warn at every start.
pub const QUIET_LIBRARIES: &str = "rustdds=warn,rustdds::discovery::discovery_db=off,rustdds::dds::pubsub=off,ros2_client=warn,\
ros2_client::distributions=error";

/// Initializes the global tracing subscriber. `default_level` applies when neither
/// `--ros-args --log-level` nor `RUST_LOG` says otherwise. Safe to call twice (the second call
/// does nothing).
pub fn init(ros_args: Option<&RosArgs>, default_level: &str) {
    use tracing_subscriber::EnvFilter;
    let ros_level = ros_args.and_then(|a| {
        a.log_levels
            .iter()
            .rev()
            .find(|l| l.logger.is_none())
            .map(|l| match l.level.as_str() {
                "fatal" => "error".to_string(),
                other => other.to_string(),
            })
    });
    let filter = match (ros_level, std::env::var("RUST_LOG")) {
        (Some(l), _) => EnvFilter::new(format!("{l},{QUIET_LIBRARIES}")),
        (None, Ok(env)) if !env.is_empty() => EnvFilter::new(env),
        _ => EnvFilter::new(format!("{default_level},{QUIET_LIBRARIES}")),
    };
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        // Colours only on a terminal: launch prefixes, log files and pipes get plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .try_init();
}
