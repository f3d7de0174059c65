//! morphwing monitor (being built: see issue 7).

/// Errors of the monitor.
#[derive(Debug, thiserror::Error)]
pub enum MonitorError {
    /// Not built yet.
    #[error("the monitor is not built yet")]
    NotBuilt,
}

/// Options of `morphwing monitor`.
#[derive(Debug, Clone, clap::Args)]
pub struct MonitorArgs {}

/// Runs the monitor until quit, SIGINT or SIGTERM.
pub async fn run_monitor(
    _args: MonitorArgs,
    _ros: morphwing_ros::RosArgs,
) -> Result<(), MonitorError> {
    Err(MonitorError::NotBuilt)
}
