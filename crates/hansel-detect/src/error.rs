//! The one error type of hansel-detect.

use std::path::PathBuf;

/// Everything that can go wrong loading a model, running it or feeding it a frame.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    #[error("model file {path}: {err}")]
    ModelFile { path: PathBuf, err: std::io::Error },
    /// The backend could not parse, type or optimise the model.
    #[error("model {path}: {msg}")]
    Model { path: PathBuf, msg: String },
    #[error("model input must be 1 x 3 x H x W with H and W positive multiples of 32, got {got}")]
    InputShape { got: String },
    #[error("YOLOv8 output must be {expected}, got {got}")]
    OutputShape { expected: String, got: String },
    #[error("inference failed: {0}")]
    Inference(String),
    /// A frame whose buffers do not match its size.
    #[error("frame: {0}")]
    Frame(String),
    #[error("detector configuration: {0}")]
    Config(String),
    /// The backend asked for was not compiled in.
    #[error("backend {0} is not compiled in (enable the cargo feature `{0}` of hansel-detect)")]
    BackendMissing(&'static str),
    #[error("cannot start the detector thread: {0}")]
    Thread(std::io::Error),
}

pub type Result<T> = std::result::Result<T, DetectError>;
