//! The one error enum of hansel-eval.

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Sim(#[from] hansel_sim::SimError),
    #[error(transparent)]
    Control(#[from] hansel_control::ControlError),
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{0}")]
    Invalid(String),
}
