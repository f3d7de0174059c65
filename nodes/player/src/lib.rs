//! Bag replay, inspection and conversion (being built: see issue 6).

/// Errors of the player and tools.
#[derive(Debug, thiserror::Error)]
pub enum PlayerError {
    /// Not built yet.
    #[error("not built yet")]
    NotBuilt,
}

/// Options of `morphwing play`.
#[derive(Debug, Clone, clap::Args)]
pub struct PlayArgs {}

/// Plays bags until the end or SIGINT/SIGTERM.
pub async fn run_play(_args: PlayArgs, _ros: morphwing_ros::RosArgs) -> Result<(), PlayerError> {
    Err(PlayerError::NotBuilt)
}

/// Options of `morphwing info`.
#[derive(Debug, Clone, clap::Args)]
pub struct InfoArgs {}

/// Prints bag information.
pub fn run_info(_args: InfoArgs, _out: &mut dyn std::io::Write) -> Result<(), PlayerError> {
    Err(PlayerError::NotBuilt)
}

/// Options of `morphwing convert`.
#[derive(Debug, Clone, clap::Args)]
pub struct ConvertArgs {}

/// Converts between .tlog and bags.
pub fn run_convert(_args: ConvertArgs, _out: &mut dyn std::io::Write) -> Result<(), PlayerError> {
    Err(PlayerError::NotBuilt)
}
