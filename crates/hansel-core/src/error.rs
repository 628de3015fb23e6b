//! The one error enum of hansel-core.

use std::path::PathBuf;

/// Errors of frame handling and file I/O in hansel-core.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file was read but its content is not what the format requires.
    #[error("{path}: {what}")]
    Format { path: PathBuf, what: String },
    /// An image or buffer has the wrong size for what it is used with.
    #[error("size mismatch: {0}")]
    Size(String),
    /// A parameter is outside its valid range.
    #[error("invalid parameter: {0}")]
    Param(String),
}

impl CoreError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        CoreError::Io {
            path: path.into(),
            source,
        }
    }
    pub(crate) fn format(path: impl Into<PathBuf>, what: impl Into<String>) -> Self {
        CoreError::Format {
            path: path.into(),
            what: what.into(),
        }
    }
}
