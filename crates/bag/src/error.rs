//! Errors of the bag library. Every variant names the file and, where it applies, the byte
//! offset of the problem.

use crate::metadata::MetadataError;
use std::io;
use std::path::PathBuf;

/// What went wrong, and where.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// An I/O error on a file or directory.
    #[error("{}: {op}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What was being done (e.g. `write at byte 1024`).
        op: String,
        /// The OS error.
        #[source]
        source: io::Error,
    },
    /// The disk (or quota) is full. Everything before `offset` is on disk and recoverable;
    /// the data not yet written is kept in memory and written on the next successful flush.
    #[error("{}: disk full writing at byte {offset}: {source}; the bag up to byte {offset} is intact and recoverable (morphwing bag recover)", path.display())]
    DiskFull {
        /// The file being written.
        path: PathBuf,
        /// File size that is intact, bytes.
        offset: u64,
        /// The OS error (ENOSPC / EDQUOT).
        #[source]
        source: io::Error,
    },
    /// The file is not an MCAP file (bad magic or header).
    #[error("{}: not an MCAP file: {problem}", path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// What was found.
        problem: String,
    },
    /// The file ends in the middle of a record (e.g. a recording that was killed).
    #[error("{}: truncated at byte {offset}: {problem}", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Offset of the incomplete record, bytes.
        offset: u64,
        /// What was incomplete.
        problem: String,
    },
    /// A record or chunk is damaged (CRC mismatch, decompression failure, bad field).
    #[error("{}: byte {offset}: {problem}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Offset of the damaged record (the chunk record for damage inside a chunk), bytes.
        offset: u64,
        /// What was wrong.
        problem: String,
    },
    /// A chunk uses a compression this reader does not support.
    #[error("{}: chunk at byte {offset}: unsupported compression {compression:?} (supported: \"\", \"zstd\", \"lz4\")", path.display())]
    UnknownCompression {
        /// The file.
        path: PathBuf,
        /// Offset of the chunk record, bytes.
        offset: u64,
        /// The compression named in the chunk.
        compression: String,
    },
    /// `metadata.yaml` or a `rosbag2` metadata record could not be read.
    #[error("{}: {source}", path.display())]
    Metadata {
        /// The file.
        path: PathBuf,
        /// The field and problem.
        #[source]
        source: MetadataError,
    },
    /// A message was written on a topic that was not added.
    #[error("topic {0:?} was not added to the bag (call add_topic first)")]
    UnknownTopic(String),
    /// A bad argument or option.
    #[error("invalid {what}: {problem}")]
    Invalid {
        /// The option or argument.
        what: String,
        /// What was wrong.
        problem: String,
    },
    /// The writer was already closed.
    #[error("the bag writer for {} is closed", .0.display())]
    Closed(PathBuf),
}

/// Result alias.
pub type Result<T, E = BagError> = std::result::Result<T, E>;

impl BagError {
    /// An I/O error, classifying a full disk (ENOSPC, EDQUOT) as [`BagError::DiskFull`].
    pub(crate) fn io_at(
        path: &std::path::Path,
        op: impl Into<String>,
        offset: u64,
        source: io::Error,
    ) -> BagError {
        let full = matches!(
            source.kind(),
            io::ErrorKind::StorageFull | io::ErrorKind::QuotaExceeded
        ) || matches!(source.raw_os_error(), Some(28) | Some(122));
        if full {
            BagError::DiskFull {
                path: path.to_path_buf(),
                offset,
                source,
            }
        } else {
            BagError::Io {
                path: path.to_path_buf(),
                op: op.into(),
                source,
            }
        }
    }
    pub(crate) fn io(path: &std::path::Path, op: impl Into<String>, source: io::Error) -> BagError {
        BagError::Io {
            path: path.to_path_buf(),
            op: op.into(),
            source,
        }
    }
    /// The byte offset the error points at, if any.
    pub fn offset(&self) -> Option<u64> {
        match self {
            BagError::DiskFull { offset, .. }
            | BagError::Truncated { offset, .. }
            | BagError::Corrupt { offset, .. }
            | BagError::UnknownCompression { offset, .. } => Some(*offset),
            _ => None,
        }
    }
    /// The file the error is about, if any.
    pub fn path(&self) -> Option<&std::path::Path> {
        match self {
            BagError::Io { path, .. }
            | BagError::DiskFull { path, .. }
            | BagError::NotMcap { path, .. }
            | BagError::Truncated { path, .. }
            | BagError::Corrupt { path, .. }
            | BagError::UnknownCompression { path, .. }
            | BagError::Metadata { path, .. } => Some(path),
            _ => None,
        }
    }
}
