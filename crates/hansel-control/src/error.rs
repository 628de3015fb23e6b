//! The one error enum of hansel-control.

/// Errors of building a controller. A running tick never fails: a bad frame becomes a
/// safe stop of the motors and an event.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    #[error("invalid parameter: {0}")]
    Param(String),
    #[error(transparent)]
    Perception(#[from] hansel_perception::PerceptionError),
    #[error(transparent)]
    Odometry(#[from] hansel_odometry::OdometryError),
    #[error(transparent)]
    Core(#[from] hansel_core::CoreError),
}

impl ControlError {
    /// The message without its kind's prefix, to be placed after a file's name.
    pub fn detail(&self) -> String {
        match self {
            ControlError::Param(m) | ControlError::Core(hansel_core::CoreError::Param(m)) => {
                m.clone()
            }
            e => e.to_string(),
        }
    }
}
