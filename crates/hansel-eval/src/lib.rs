//! # hansel-eval
//!
//! The paper's evaluation in the simulator: closed-loop episodes ([`episode`]), and (in
//! progress) fault-injection campaigns scored as PROTOCOL.md sections 5 and 6 say.

pub mod episode;
pub mod error;

pub use episode::{Episode, EpisodeSpec, LoggedEvent, TickRecord};
pub use error::EvalError;
