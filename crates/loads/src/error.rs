//! Errors of the loads library. Every variant names what was wrong and where.

use std::path::PathBuf;

/// Where a value came from when it was rejected: a file (with its line when known) or code.
#[derive(Debug, Clone, PartialEq)]
pub struct Origin {
    /// The file the value was read from, `None` when it was built in code.
    pub path: Option<PathBuf>,
    /// 1-based line of the value in that file, when known.
    pub line: Option<usize>,
}

impl std::fmt::Display for Origin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (&self.path, self.line) {
            (Some(p), Some(l)) => write!(f, "{}:{}", p.display(), l),
            (Some(p), None) => write!(f, "{}", p.display()),
            (None, Some(l)) => write!(f, "line {l}"),
            (None, None) => write!(f, "limits built in code"),
        }
    }
}

/// The errors of `morphwing_loads`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A limits or sample file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },

    /// The limits YAML is not valid YAML or does not match the schema (unknown field, wrong type).
    #[error("{origin}: column {column}: field `{field}`: {message}")]
    LimitsParse {
        /// File and line.
        origin: Origin,
        /// 1-based column, 0 when unknown.
        column: usize,
        /// Dotted path of the field (`load_factor.limit_positive_g`), `.` for the document.
        field: String,
        /// What the YAML parser said.
        message: String,
    },

    /// A limit value is not physical (a negative mass, a positive negative-limit, ...).
    #[error("{origin}: field `{field}` = {value}: {reason}")]
    LimitsInvalid {
        /// File and line of the field when the limits came from a file.
        origin: Origin,
        /// Dotted path of the field.
        field: String,
        /// The rejected value, as written.
        value: String,
        /// Why it was rejected.
        reason: String,
    },

    /// A filter specification (`none`, `lowpass:5`, `moving-average:0.2`) could not be parsed.
    #[error("filter `{spec}`: {reason}")]
    FilterSpec {
        /// The specification as given.
        spec: String,
        /// What was wrong with it.
        reason: String,
    },

    /// A sample was rejected by the monitor; nothing already accepted is lost.
    #[error("sample {index} (t = {t_s} s): field `{field}`: {reason}")]
    Sample {
        /// 0-based index of the sample among those pushed (accepted or not).
        index: u64,
        /// Time stamp of the rejected sample \[s\].
        t_s: f64,
        /// The offending field (`t_s`, `n_z_raw`, `airspeed_mps`).
        field: &'static str,
        /// Why.
        reason: String,
    },

    /// A CSV sample file has a bad header or a bad value.
    #[error("{path}:{line} (byte {byte_offset}): column `{column}`: {reason}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Byte offset of the start of that line in the file.
        byte_offset: u64,
        /// The column (header name) the bad value is in, or `header`.
        column: String,
        /// What was wrong.
        reason: String,
    },

    /// A plot could not be drawn or written.
    #[error("plot {what}: {message}")]
    Plot {
        /// Which plot (and file, if any).
        what: String,
        /// The drawing back-end's error.
        message: String,
    },
}

/// Result alias of the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
