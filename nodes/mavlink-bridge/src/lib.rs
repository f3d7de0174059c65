//! The mavlink_bridge node (being built: see issue 4).

/// Errors of the bridge.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// Not built yet.
    #[error("the MAVLink bridge node is not built yet")]
    NotBuilt,
}

/// Options of `morphwing node mavlink-bridge`.
#[derive(Debug, Clone, clap::Args)]
pub struct BridgeArgs {}

/// Runs the bridge node until SIGINT/SIGTERM.
pub async fn run(_args: BridgeArgs, _ros: morphwing_ros::RosArgs) -> Result<(), BridgeError> {
    Err(BridgeError::NotBuilt)
}
