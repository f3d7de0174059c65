//! Flight-test reports (being built: see issues 5 and 6).

/// Errors of the report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Not built yet.
    #[error("reports are not built yet")]
    NotBuilt,
}

/// Options of `morphwing report`.
#[derive(Debug, Clone, clap::Args)]
pub struct ReportArgs {}

/// Writes a report.
pub fn run_report(_args: ReportArgs, _out: &mut dyn std::io::Write) -> Result<(), ReportError> {
    Err(ReportError::NotBuilt)
}
