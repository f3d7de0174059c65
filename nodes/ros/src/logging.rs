//! Logging set-up for the `morphwing` binaries: `tracing` to stderr, level from `--log-level`
//! (ROS style) or `RUST_LOG`.

use crate::args::RosArgs;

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
        (Some(l), _) => EnvFilter::new(format!("{l},rustdds=warn,ros2_client=warn")),
        (None, Ok(env)) if !env.is_empty() => EnvFilter::new(env),
        _ => EnvFilter::new(format!("{default_level},rustdds=warn,ros2_client=warn")),
    };
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
}
