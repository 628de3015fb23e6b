//! `results.json`: the campaign's figures overall, per course and per world, in the
//! layout of PROTOCOL.md section 6, and the paper's Table "results" to set beside them.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::records::{write_atomic, EpisodeRecord, Manifest, Shard};
use crate::scoring::{FailureCause, Mechanism, MechanismCount, Outcome};
use crate::stats::{wilson, TimeStats, Z95};
use crate::EvalError;

/// The figures of one group of episodes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scored episodes: successes plus failures (absorbed faults are not episodes).
    pub episodes: usize,
    pub successes: usize,
    pub success_rate: Option<f64>,
    pub wilson95: [f64; 2],
    /// From fault onset to confirmation, successes only (the paper's TTR).
    pub ttr_s: TimeStats,
    /// From the loss declaration to confirmation.
    pub ttr_declared_s: TimeStats,
    pub ttr_spin_s: TimeStats,
    pub ttr_nav_s: TimeStats,
    pub mechanism: MechanismCount,
    pub absorbed: usize,
    /// Runs whose fault never began (not episodes).
    pub no_fault: usize,
    /// Re-entries into recovery within 5 s after a success, summed.
    pub reentries: usize,
    /// Successes followed by at least one re-entry.
    pub episodes_with_reentry: usize,
    pub failures: BTreeMap<String, usize>,
    /// Collisions in the 5 s after a success (the episode stays a success).
    pub followup_collisions: usize,
    /// Episodes that began at the onset while a clean-line recovery was running.
    pub loss_before_fault: usize,
    /// Losses declared on the clean line before the fault (all runs).
    pub pre_fault_losses: usize,
    /// True confirmations made facing against the course's direction.
    pub reversed_confirmations: usize,
    /// True confirmations whose heading agreed only with the line's direction where the
    /// camera looks: a sharp corner's outgoing segment (see
    /// `GroundTruth::agrees_with_reacquisition`).
    #[serde(default)]
    pub view_only_confirmations: usize,
    /// `gap`: successes after which the robot drove past the worn stretch on the line
    /// (the rest confirmed the line behind it), and absorbed faults that crossed it.
    #[serde(default)]
    pub successes_across_gap: usize,
    #[serde(default)]
    pub absorbed_across_gap: usize,
    /// Odometry error at true confirmations, metres.
    pub vo_error_at_confirmation_m: TimeStats,
}

impl Summary {
    pub fn of<'a>(records: impl IntoIterator<Item = &'a EpisodeRecord>) -> Summary {
        let records: Vec<&EpisodeRecord> = records.into_iter().collect();
        let mut s = Summary {
            failures: FailureCause::ALL
                .iter()
                .map(|c| (c.name().to_owned(), 0))
                .collect(),
            ..Summary::default()
        };
        let ok: Vec<&EpisodeRecord> = records
            .iter()
            .copied()
            .filter(|r| r.score.outcome == Outcome::Success)
            .collect();
        for r in &records {
            let sc = &r.score;
            match sc.outcome {
                Outcome::Success => {
                    s.episodes += 1;
                    s.successes += 1;
                    s.mechanism.add(sc.mechanism);
                    s.reentries += sc.reentries as usize;
                    s.episodes_with_reentry += (sc.reentries > 0) as usize;
                    s.followup_collisions += sc.followup_collisions as usize;
                    let reversed = sc.confirmation.as_ref().is_some_and(|c| c.reversed);
                    s.reversed_confirmations += reversed as usize;
                    let by_view = sc.confirmation.as_ref().is_some_and(|c| c.by_view_only);
                    s.view_only_confirmations += by_view as usize;
                    s.successes_across_gap += (sc.crossed_gap == Some(true)) as usize;
                }
                Outcome::Failure => {
                    s.episodes += 1;
                    if let Some(c) = sc.cause {
                        *s.failures.entry(c.name().to_owned()).or_default() += 1;
                    }
                }
                Outcome::Absorbed => {
                    s.absorbed += 1;
                    s.absorbed_across_gap += (sc.crossed_gap == Some(true)) as usize;
                }
                Outcome::NoFault => s.no_fault += 1,
            }
            s.loss_before_fault += (sc.outcome.is_scored() && sc.loss_before_fault) as usize;
            s.pre_fault_losses += sc.pre_fault_losses as usize;
        }
        s.success_rate = (s.episodes > 0).then(|| s.successes as f64 / s.episodes as f64);
        s.wilson95 = wilson(s.successes, s.episodes, Z95);
        s.ttr_s = TimeStats::of(ok.iter().filter_map(|r| r.score.ttr_s));
        s.ttr_declared_s = TimeStats::of(ok.iter().filter_map(|r| r.score.ttr_declared_s));
        let by = |m: Mechanism| {
            TimeStats::of(
                ok.iter()
                    .filter(|r| r.score.mechanism == Some(m))
                    .filter_map(|r| r.score.ttr_s),
            )
        };
        s.ttr_spin_s = by(Mechanism::Spin);
        s.ttr_nav_s = by(Mechanism::Nav);
        s.vo_error_at_confirmation_m = TimeStats::of(
            ok.iter()
                .filter_map(|r| r.score.confirmation.as_ref().map(|c| c.vo_error_m)),
        );
        s
    }
}

/// `results.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Results {
    pub protocol: String,
    pub profile: String,
    pub seed: u64,
    pub episodes_requested: usize,
    /// Runs held (episodes, absorbed faults and runs without a fault).
    pub runs: usize,
    pub shard: Shard,
    pub courses: Vec<String>,
    pub worlds: Vec<String>,
    pub overall: Summary,
    pub per_course: BTreeMap<String, Summary>,
    pub per_world: BTreeMap<String, Summary>,
    /// Wall-clock seconds of the invocation that completed the campaign (for merged
    /// shards: the longest shard); machine-dependent, unlike everything above.
    pub wall_s: Option<f64>,
    /// CPU seconds of that invocation, all threads.
    pub cpu_s: Option<f64>,
    pub threads: Option<usize>,
    /// Runs done by that invocation (fewer than `runs` after a resume).
    pub episodes_this_run: Option<usize>,
    /// A random campaign's figures over all runs, per family, world kind and pair
    /// (PROTOCOL.md section 7); absent for every other campaign.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generalisation: Option<crate::generalisation::Generalisation>,
}

pub const RESULTS: &str = "results.json";

impl Results {
    /// The figures of `records` (every run of the campaign in `manifest`).
    pub fn of(manifest: &Manifest, records: &[EpisodeRecord]) -> Results {
        let spec = &manifest.spec;
        let group = |key: &dyn Fn(&EpisodeRecord) -> &str, names: &[String]| {
            names
                .iter()
                .map(|n| {
                    (
                        n.clone(),
                        Summary::of(records.iter().filter(|r| key(r) == n)),
                    )
                })
                .collect()
        };
        Results {
            protocol: spec.protocol.name().to_owned(),
            profile: spec.profile.clone(),
            seed: spec.seed,
            episodes_requested: spec.episodes,
            runs: records.len(),
            shard: manifest.shard,
            courses: spec.courses.clone(),
            worlds: spec.worlds.clone(),
            overall: Summary::of(records),
            per_course: group(&|r| r.course.as_str(), &spec.courses),
            per_world: group(&|r| r.world.as_str(), &spec.worlds),
            wall_s: None,
            cpu_s: None,
            threads: None,
            episodes_this_run: None,
            generalisation: spec
                .random
                .as_ref()
                .map(|r| crate::generalisation::Generalisation::of(r, records)),
        }
    }

    pub fn read(dir: &Path) -> Result<Results, EvalError> {
        let p = dir.join(RESULTS);
        let text = std::fs::read_to_string(&p).map_err(EvalError::io(&p))?;
        serde_json::from_str(&text).map_err(|e| EvalError::Invalid(format!("{}: {e}", p.display())))
    }

    pub fn write(&self, dir: &Path) -> Result<(), EvalError> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| EvalError::Invalid(format!("JSON: {e}")))?;
        write_atomic(&dir.join(RESULTS), text.as_bytes())
    }

    /// Everything but the machine-dependent timing fields: what must be equal between
    /// a campaign and the merge of its shards.
    pub fn without_timing(&self) -> Results {
        Results {
            wall_s: None,
            cpu_s: None,
            threads: None,
            episodes_this_run: None,
            ..self.clone()
        }
    }
}

/// One row of the paper's Table "results".
#[derive(Clone, Copy, Debug)]
pub struct PaperRow {
    pub label: &'static str,
    /// hansel's course of the same geometry.
    pub course: Option<&'static str>,
    pub episodes: usize,
    pub successes: usize,
    pub mean_s: f64,
    pub sd_s: f64,
    pub median_s: f64,
    pub p10_s: f64,
    pub p90_s: f64,
    pub spin: usize,
    pub nav: usize,
}

/// The paper's Table "results" (119 visual-loss episodes in Webots).
pub const PAPER_TABLE: [PaperRow; 4] = [
    PaperRow {
        label: "Course 1",
        course: Some("oval"),
        episodes: 26,
        successes: 20,
        mean_s: 3.99,
        sd_s: 1.92,
        median_s: 3.48,
        p10_s: 2.64,
        p90_s: 7.34,
        spin: 2,
        nav: 18,
    },
    PaperRow {
        label: "Course 2",
        course: Some("arrows"),
        episodes: 49,
        successes: 45,
        mean_s: 2.51,
        sd_s: 2.57,
        median_s: 0.85,
        p10_s: 0.33,
        p90_s: 6.93,
        spin: 24,
        nav: 21,
    },
    PaperRow {
        label: "Course 3",
        course: Some("triangle"),
        episodes: 44,
        successes: 38,
        mean_s: 4.36,
        sd_s: 2.42,
        median_s: 4.27,
        p10_s: 1.21,
        p90_s: 8.33,
        spin: 8,
        nav: 30,
    },
    PaperRow {
        label: "Overall",
        course: None,
        episodes: 119,
        successes: 103,
        mean_s: 3.48,
        sd_s: 2.55,
        median_s: 3.26,
        p10_s: 0.41,
        p90_s: 7.27,
        spin: 34,
        nav: 69,
    },
];
