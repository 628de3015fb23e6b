//! The one error enum of hansel-sim.

use hansel_core::CoreError;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A course or world file that is well-formed TOML but says something impossible.
    #[error("{file}: field `{field}`: {why}")]
    File {
        file: String,
        field: String,
        why: String,
    },
    /// A course or world file that does not parse (unknown key, wrong type, bad TOML):
    /// the message from the parser names the key and the line.
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    /// A course or world named on the command line that is neither built in nor a file.
    #[error("no built-in {kind} called {name:?} and no such file (built in: {known})")]
    Unknown {
        kind: &'static str,
        name: String,
        known: String,
    },
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A simulation parameter out of its range.
    #[error("invalid parameter: {0}")]
    Param(String),
    #[error(transparent)]
    Core(#[from] CoreError),
}

impl SimError {
    pub(crate) fn file(file: &str, field: impl Into<String>, why: impl Into<String>) -> SimError {
        SimError::File {
            file: file.to_owned(),
            field: field.into(),
            why: why.into(),
        }
    }
}
