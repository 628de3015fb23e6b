//! The one error enum of hansel-odometry.

use hansel_core::CoreError;

/// Errors of visual odometry set-up, two-view estimation and replay.
///
/// A frame that VO cannot use (too few features, failed solve) is *not* an error: it is
/// a flagged "no update" step ([`crate::StepOutcome::NoUpdate`]). Errors are for inputs
/// that are not what the API requires.
#[derive(Debug, thiserror::Error)]
pub enum OdometryError {
    /// A parameter (of [`crate::VoParams`], [`crate::CameraMount`], intrinsics,
    /// distortion) is outside its valid range.
    #[error("invalid parameter: {0}")]
    Param(String),
    /// An image or frame does not have the size the camera describes.
    #[error("size mismatch: {0}")]
    Size(String),
    /// Two views gave no motion estimate (too few features or matches, failed solve).
    #[error("no two-view solution: {0}")]
    NoSolution(String),
    /// Frame, image or file handling in hansel-core failed.
    #[error(transparent)]
    Core(#[from] CoreError),
    /// A report could not be written.
    #[error("{path}: {source}")]
    Io {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
}

pub type Result<T> = std::result::Result<T, OdometryError>;
