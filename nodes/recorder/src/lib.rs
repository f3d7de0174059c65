//! The recorder (being built: see issue 5).

/// Errors of the recorder.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// Not built yet.
    #[error("the recorder is not built yet")]
    NotBuilt,
}

/// Options of `morphwing record` and `morphwing node recorder`.
#[derive(Debug, Clone, clap::Args)]
pub struct RecordArgs {}

/// Records until SIGINT/SIGTERM.
pub async fn run_record(
    _args: RecordArgs,
    _ros: morphwing_ros::RosArgs,
) -> Result<(), RecorderError> {
    Err(RecorderError::NotBuilt)
}

/// Options of `morphwing bag recover`.
#[derive(Debug, Clone, clap::Args)]
pub struct RecoverArgs {}

/// Recovers a bag directory.
pub fn run_recover(_args: RecoverArgs, _out: &mut dyn std::io::Write) -> Result<(), RecorderError> {
    Err(RecorderError::NotBuilt)
}
