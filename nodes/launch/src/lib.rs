//! morphwing launch (being built: see issue 7).

/// Errors of the launcher.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// Not built yet.
    #[error("the launcher is not built yet")]
    NotBuilt,
}

/// Options of `morphwing launch`.
#[derive(Debug, Clone, clap::Args)]
pub struct LaunchArgs {}

/// Runs a launch configuration; returns the process exit code (0 when every node ended well).
pub async fn run_launch(_args: LaunchArgs) -> Result<i32, LaunchError> {
    Err(LaunchError::NotBuilt)
}
