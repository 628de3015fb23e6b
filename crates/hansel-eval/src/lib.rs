//! # hansel-eval
//!
//! The paper's evaluation in the simulator: closed-loop episodes ([`episode`]), their
//! scoring from ground truth as PROTOCOL.md section 5 says ([`scoring`]), the
//! statistics of the paper's Table "results" ([`stats`]), fault-injection campaigns
//! that run in parallel, resume after a kill and split into shards ([`campaign`], on
//! the definitions of [`spec`] and the file formats of [`records`]), `results.json`
//! ([`results`]) and the Markdown and HTML reports ([`report`]); random campaigns on
//! generated course/world pairs, scored over all runs ([`generalisation`]).

pub mod campaign;
pub mod episode;
pub mod error;
pub mod generalisation;
pub mod records;
pub mod report;
pub mod results;
pub mod scoring;
pub mod spec;
pub mod stats;
pub mod svg;

pub use campaign::{rebuild, run_campaign, run_episode, Progress, RunConfig};
pub use episode::{Episode, EpisodeSpec, LoggedEvent, TickRecord};
pub use error::EvalError;
pub use records::{EpisodeRecord, Manifest, Shard};
pub use results::{Results, Summary};
pub use scoring::{FailureCause, Mechanism, Outcome, Score, ScoredEpisode, Scorer, ScoringRules};
pub use spec::{CampaignSpec, EpisodeJob, RandomSpec};
