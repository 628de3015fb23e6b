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

/// A number as an error message shows it: as written for everyday magnitudes, in
/// exponent form beyond them (a hostile 1e300 is 5 characters, not 301 digits).
pub struct Shown(pub f64);

impl std::fmt::Display for Shown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let a = self.0.abs();
        if a.is_finite() && a != 0.0 && !(1e-4..1e6).contains(&a) {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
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

#[cfg(test)]
mod tests {
    use super::Shown;

    #[test]
    fn numbers_in_messages_stay_short() {
        assert_eq!(Shown(1e300).to_string(), "1e300");
        assert_eq!(Shown(-1e7).to_string(), "-1e7");
        assert_eq!(Shown(2.5e-9).to_string(), "2.5e-9");
        assert_eq!(Shown(0.12).to_string(), "0.12");
        assert_eq!(Shown(0.0).to_string(), "0");
        assert_eq!(Shown(f64::NAN).to_string(), "NaN");
        assert_eq!(Shown(f64::INFINITY).to_string(), "inf");
    }
}
