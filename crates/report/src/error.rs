//! Errors of the report library. Every variant names what was wrong and where (file, byte
//! offset, field).

use std::path::PathBuf;

/// What went wrong, and where.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The input could not be opened or read at all (not found, not a bag, not a tlog).
    #[error("{}: {message}", path.display())]
    Input {
        /// The file or directory.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
    /// The bag library refused the input (names the file and byte offset).
    #[error(transparent)]
    Bag(#[from] morphwing_bag::BagError),
    /// The tlog could not be read (names the file and byte offset).
    #[error(transparent)]
    Tlog(#[from] morphwing_mavlink::tlog::TlogError),
    /// The limits file or the filter specification is invalid (names file, line and field).
    #[error(transparent)]
    Loads(#[from] morphwing_loads::Error),
    /// A message on an input topic did not decode as its type.
    #[error("topic {topic} ({type_name}) at log time {log_time_ns} ns: {message}")]
    Decode {
        /// Topic.
        topic: String,
        /// Type.
        type_name: String,
        /// Log (receive) time of the message, ns since the Unix epoch.
        log_time_ns: u64,
        /// What the decoder said.
        message: String,
    },
    /// A report file could not be written.
    #[error("{}: {op}: {source}", path.display())]
    Write {
        /// The file or directory.
        path: PathBuf,
        /// What was being done.
        op: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A plot could not be drawn.
    #[error("plot {what}: {message}")]
    Plot {
        /// Which plot.
        what: String,
        /// What the back-end said.
        message: String,
    },
    /// The input was damaged: the report covers everything valid in it (and was written), and
    /// this lists where the damage is.
    #[error("{} damaged: {}; the report covers the {messages} valid messages{}", path.display(), damage.join("; "), written.as_ref().map(|p| format!(" and was written to {}", p.display())).unwrap_or_default())]
    Damaged {
        /// The input.
        path: PathBuf,
        /// Each damage, with its file and byte offset.
        damage: Vec<String>,
        /// Valid messages reported on.
        messages: u64,
        /// Where the report was written, if it was.
        written: Option<PathBuf>,
    },
    /// A bad option.
    #[error("{option}: {message}")]
    Option {
        /// The option.
        option: String,
        /// What was wrong.
        message: String,
    },
}

/// Result alias.
pub type Result<T, E = ReportError> = std::result::Result<T, E>;
