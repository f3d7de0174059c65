//! The library's error type.

use std::fmt;
use std::path::PathBuf;

/// Where in a parameter file something was found: file (if read from one), line and column
/// (1-based, if known).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Location {
    /// The file the text came from; `None` for text given in memory.
    pub file: Option<PathBuf>,
    /// 1-based line, if known.
    pub line: Option<usize>,
    /// 1-based column, if known.
    pub column: Option<usize>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let file = self
            .file
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| "<parameters>".to_string());
        write!(f, "{file}")?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
            if let Some(col) = self.column {
                write!(f, ":{col}")?;
            }
        }
        Ok(())
    }
}

/// Everything that can go wrong in this crate. Every variant names what was wrong and where.
#[derive(Debug, thiserror::Error)]
pub enum WingError {
    /// A file could not be read or written.
    #[error("{path}: {action}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done ("cannot read", "cannot create", ...).
        action: &'static str,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The parameter text is not valid YAML, or a field has the wrong type or is unknown.
    #[error("{location}: field `{field}`: {message}")]
    Yaml {
        /// File, line and column of the problem.
        location: Location,
        /// Dotted path of the field (`unit.rod_mass_kg`), or `.` for the document itself.
        field: String,
        /// What the YAML parser said.
        message: String,
    },
    /// A parameter has a non-physical or out-of-range value.
    #[error("{location}: field `{field}`: {message}")]
    InvalidParameter {
        /// File and line of the field, when the parameters came from a file.
        location: Location,
        /// Dotted path of the field (`unit.spring.wire_diameter_m`).
        field: String,
        /// What is wrong, with the value that was given.
        message: String,
    },
    /// A simulation request that cannot be run (for example `units` = 0).
    #[error("{field}: {message}")]
    InvalidRequest {
        /// The argument that is wrong (`units`, `model`, ...).
        field: &'static str,
        /// What is wrong with it.
        message: String,
    },
    /// The integrator could not continue (step size underflow, non-finite state, too many
    /// steps); names the simulated time and the model.
    #[error("integration failed at t = {t_s:.9} s ({model}): {message}")]
    Integration {
        /// Simulated time since release, s.
        t_s: f64,
        /// The model being integrated.
        model: String,
        /// What went wrong.
        message: String,
    },
    /// An output (JSON, CSV, SVG) could not be produced.
    #[error("{target}: {message}")]
    Output {
        /// The file or stream ("stdout") being written.
        target: String,
        /// What went wrong.
        message: String,
    },
}

impl WingError {
    pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        WingError::InvalidParameter {
            location: Location::default(),
            field: field.into(),
            message: message.into(),
        }
    }
}
