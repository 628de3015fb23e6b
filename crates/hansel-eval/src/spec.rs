//! What a campaign runs: the [`CampaignSpec`] (protocol, profile, episode count, seed,
//! courses and worlds), and the episode jobs it expands into. Episode `i` is defined by
//! the campaign seed and `i` alone ([`episode_seed`]; course and world by `i` modulo the
//! grid), so a record does not depend on how many threads run the campaign.

use hansel_core::rng::splitmix64;
use hansel_sim::gen::{self, CourseFamily, FamilyChoice};
use hansel_sim::{builtin, FaultKind};
use serde::{Deserialize, Serialize};

use crate::episode::EpisodeSpec;
use crate::EvalError;

/// What a campaign runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CampaignSpec {
    pub protocol: FaultKind,
    pub profile: String,
    pub episodes: usize,
    pub seed: u64,
    pub courses: Vec<String>,
    pub worlds: Vec<String>,
    /// A random campaign (PROTOCOL.md section 7): generated course/world pairs
    /// instead of `courses` x `worlds` (which are then empty). Absent from the JSON of
    /// every other campaign, so their `campaign.json` reads and writes as before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub random: Option<RandomSpec>,
}

/// The generated pairs of a random campaign.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RandomSpec {
    /// Course/world pairs drawn.
    pub pairs: usize,
    /// The generator seed: pair `i` is drawn from `gen::pair_seed(gen_seed, i)`.
    pub gen_seed: u64,
    /// `all` (families cycled: pair i is smooth, polygon, mixed for i mod 3) or one
    /// family.
    pub family: String,
}

/// The largest random campaign, in pairs.
pub const MAX_PAIRS: usize = 100_000;

impl RandomSpec {
    pub fn family_choice(&self) -> Result<FamilyChoice, EvalError> {
        FamilyChoice::parse(&self.family).ok_or_else(|| {
            EvalError::Invalid(format!(
                "--family {:?}: expected all, smooth, polygon or mixed",
                self.family
            ))
        })
    }

    /// The family and generator seed of pair `index`.
    pub fn pair(&self, index: usize) -> Result<(CourseFamily, u64), EvalError> {
        Ok((
            self.family_choice()?.for_pair(index),
            gen::pair_seed(self.gen_seed, index),
        ))
    }
}

/// The files of pair `index` of a random campaign, relative to the campaign's
/// directory.
pub fn pair_files(index: usize) -> (String, String) {
    (
        format!("gen/course-{index:03}.toml"),
        format!("gen/world-{index:03}.toml"),
    )
}

impl Default for CampaignSpec {
    /// The default campaign: protocol `paper`, profile `tuned`, 120 episodes over the
    /// three built-in courses and both worlds.
    fn default() -> CampaignSpec {
        CampaignSpec {
            protocol: FaultKind::Paper,
            profile: "tuned".into(),
            episodes: 120,
            seed: 1,
            courses: builtin::COURSES
                .iter()
                .map(|(n, _)| n.to_string())
                .collect(),
            worlds: builtin::WORLDS.iter().map(|(n, _)| n.to_string()).collect(),
            random: None,
        }
    }
}

/// One episode of a campaign, before it runs.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeJob {
    pub index: usize,
    pub spec: EpisodeSpec,
}

/// The seed of episode `index`: a hash of the campaign seed and the index, kept below
/// 2^53 so that it survives any JSON reader.
pub fn episode_seed(campaign_seed: u64, index: usize) -> u64 {
    splitmix64(splitmix64(campaign_seed) ^ index as u64) >> 11
}

impl CampaignSpec {
    pub fn validate(&self) -> Result<(), EvalError> {
        if self.episodes == 0 || self.episodes > 1_000_000 {
            return Err(EvalError::Invalid(format!(
                "--episodes {}: must be in 1..=1000000",
                self.episodes
            )));
        }
        if let Some(r) = &self.random {
            r.family_choice()?;
            if r.pairs == 0 || r.pairs > MAX_PAIRS {
                return Err(EvalError::Invalid(format!(
                    "--random {}: must be in 1..={MAX_PAIRS}",
                    r.pairs
                )));
            }
            if !self.courses.is_empty() || !self.worlds.is_empty() {
                return Err(EvalError::Invalid(
                    "--random draws its own courses and worlds: drop --courses and --worlds".into(),
                ));
            }
        } else if self.courses.is_empty() || self.worlds.is_empty() {
            return Err(EvalError::Invalid(
                "a campaign needs at least one course and one world".into(),
            ));
        }
        if self.protocol == FaultKind::None {
            return Err(EvalError::Invalid(
                "--protocol none: a campaign needs a fault (paper, gap, kidnap, obstacle)".into(),
            ));
        }
        Ok(())
    }

    /// Every episode, in index order: episode `i` runs on course and world cell
    /// `i mod (courses x worlds)` (courses outer), so the cells get equal shares; in a
    /// random campaign on pair `i mod pairs` (its files under `gen/`).
    pub fn jobs(&self) -> Vec<EpisodeJob> {
        if let Some(r) = &self.random {
            return (0..self.episodes)
                .map(|index| {
                    let (course, world) = pair_files(index % r.pairs.max(1));
                    EpisodeJob {
                        index,
                        spec: EpisodeSpec {
                            course,
                            world,
                            profile: self.profile.clone(),
                            fault: self.protocol,
                            seed: episode_seed(self.seed, index),
                        },
                    }
                })
                .collect();
        }
        let cells: Vec<(&String, &String)> = self
            .courses
            .iter()
            .flat_map(|c| self.worlds.iter().map(move |w| (c, w)))
            .collect();
        (0..self.episodes)
            .map(|index| {
                let (course, world) = cells[index % cells.len()];
                EpisodeJob {
                    index,
                    spec: EpisodeSpec {
                        course: course.clone(),
                        world: world.clone(),
                        profile: self.profile.clone(),
                        fault: self.protocol,
                        seed: episode_seed(self.seed, index),
                    },
                }
            })
            .collect()
    }
}
