//! The one error enum of hansel-perception.

use hansel_core::CoreError;

/// Errors of the perception stage. A frame that cannot be processed gives one of these;
/// nothing that input can reach panics.
#[derive(Debug, thiserror::Error)]
pub enum PerceptionError {
    /// The frame's buffers do not match its stated size, or the size is empty.
    #[error("invalid frame: {0}")]
    Frame(#[from] CoreError),
    /// The frame is valid but not the size the tracker was built for.
    #[error("frame is {got_width} x {got_height}, perception was built for {width} x {height}")]
    Size {
        got_width: u32,
        got_height: u32,
        width: u32,
        height: u32,
    },
    /// A buffer handed to a kernel has the wrong length for the stated image size.
    #[error("buffer size: {0}")]
    Buffer(String),
    /// A parameter is out of its valid range.
    #[error("invalid parameter {name}: {why}")]
    Param { name: &'static str, why: String },
    /// The frame has no valid depth at all: a sensor failure, not a scene (the floor
    /// model is left untouched).
    #[error("the depth image has no valid pixel")]
    NoValidDepth,
    /// A stage was called before the stage it depends on ran on the same frame.
    #[error("stage {stage} needs stage {needs} first on the same frame")]
    StageOrder {
        stage: &'static str,
        needs: &'static str,
    },
}

pub type Result<T> = std::result::Result<T, PerceptionError>;
