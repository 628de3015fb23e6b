//! The record formats of a campaign directory, and their reading and writing:
//! `campaign.json` (the [`Manifest`]: spec, [`Shard`], parameters), `episodes.jsonl`
//! (one [`EpisodeRecord`] a line, appended as episodes finish and read back after a
//! kill, a torn last line dropped) and the atomic write that every rewritten file goes
//! through. The runner ([`crate::campaign`]) and the statistics ([`crate::results`])
//! both build on these; neither imports from the other.

use std::fs::{self, File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::Path;

use hansel_sim::gen::CourseFamily;
use hansel_sim::{FaultKind, FaultPlan};
use serde::{Deserialize, Serialize};

use crate::scoring::Score;
use crate::spec::CampaignSpec;
use crate::EvalError;

/// A deterministic slice of a campaign: the episodes whose index is `index` modulo
/// `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N` (0 <= I < N).
    pub fn parse(s: &str) -> Result<Shard, EvalError> {
        let bad = || EvalError::Invalid(format!("--shard {s:?}: expected I/N with 0 <= I < N"));
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    pub fn holds(&self, episode: usize) -> bool {
        episode % self.count == self.index
    }
}

/// Which generated pair a record ran on.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PairTag {
    pub index: usize,
    pub family: CourseFamily,
    /// The pair's generator seed (`hansel gen course --seed` and `gen world --seed`).
    pub seed: u64,
    /// The world's kind: its floor material (`carpet_tiles` or `concrete`).
    pub world_kind: String,
}

/// One line of `episodes.jsonl`: the episode's definition, its drawn fault, its score
/// and the paths the report draws. Nothing here depends on the machine or the clock.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    pub index: usize,
    pub course: String,
    pub world: String,
    pub profile: String,
    pub protocol: FaultKind,
    pub seed: u64,
    pub fault: FaultPlan,
    #[serde(flatten)]
    pub score: Score,
    /// Where the robot was at fault onset, and at the first confirmation (world, m).
    pub onset_xy: Option<[f64; 2]>,
    pub confirmed_xy: Option<[f64; 2]>,
    pub ticks: u64,
    /// Simulated seconds that `hansel run` needs to replay the whole episode.
    pub replay_seconds: f64,
    /// Ground truth and odometry paths every [`PATH_EVERY`] ticks, and the
    /// breadcrumbs at the end (world coordinates, millimetre resolution).
    pub path_truth: Vec<[f64; 2]>,
    pub path_vo: Vec<[f64; 2]>,
    pub crumbs: Vec<[f64; 2]>,
    /// The generated pair of a random campaign (its course and world are then files
    /// under the campaign's `gen/`); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pair: Option<PairTag>,
}

/// Path sampling of the records: every 10 ticks (0.5 s).
pub const PATH_EVERY: u64 = 10;

pub(crate) fn mm(x: f64, y: f64) -> [f64; 2] {
    [(x * 1000.0).round() / 1000.0, (y * 1000.0).round() / 1000.0]
}

impl EpisodeRecord {
    /// The command that replays this episode alone in the closed loop.
    pub fn replay_command(&self) -> String {
        format!(
            "hansel run --course {} --world {} --profile {} --fault {} --seed {} --seconds {} --out out/replay-{}",
            self.course,
            self.world,
            self.profile,
            self.protocol.name(),
            self.seed,
            self.replay_seconds,
            self.index
        )
    }

    /// [`EpisodeRecord::replay_command`] for a campaign in `dir`: the generated files
    /// of a random campaign's pair are named under `dir` (`DIR/gen/course-007.toml`).
    pub fn replay_command_in(&self, dir: &Path) -> String {
        if self.pair.is_none() {
            return self.replay_command();
        }
        let at = |f: &str| dir.join(f).display().to_string();
        EpisodeRecord {
            course: at(&self.course),
            world: at(&self.world),
            path_truth: Vec::new(),
            path_vo: Vec::new(),
            crumbs: Vec::new(),
            ..self.clone()
        }
        .replay_command()
    }
}

/// The manifest `campaign.json`: what `out` holds, checked on `--resume` and merge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub spec: CampaignSpec,
    pub shard: Shard,
    /// The controller parameters the episodes ran with, as TOML.
    pub params_toml: String,
    pub hansel_version: String,
}

pub const MANIFEST: &str = "campaign.json";
pub const EPISODES: &str = "episodes.jsonl";

pub(crate) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> EvalError + '_ {
    EvalError::io(path)
}

impl Manifest {
    pub fn read(dir: &Path) -> Result<Manifest, EvalError> {
        let p = dir.join(MANIFEST);
        let text = fs::read_to_string(&p).map_err(io_err(&p))?;
        serde_json::from_str(&text).map_err(|e| EvalError::Invalid(format!("{}: {e}", p.display())))
    }

    pub(crate) fn write(&self, dir: &Path) -> Result<(), EvalError> {
        let p = dir.join(MANIFEST);
        let text = serde_json::to_string_pretty(self).map_err(json_err)?;
        write_atomic(&p, text.as_bytes())
    }
}

pub(crate) fn json_err(e: serde_json::Error) -> EvalError {
    EvalError::Invalid(format!("JSON: {e}"))
}

/// Writes `bytes` to `path` through a temporary file and a rename, so that a kill
/// never leaves a half-written file under the final name.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), EvalError> {
    let tmp = path.with_extension("tmp");
    {
        let mut f = File::create(&tmp).map_err(io_err(&tmp))?;
        f.write_all(bytes).map_err(io_err(&tmp))?;
        f.sync_all().map_err(io_err(&tmp))?;
    }
    fs::rename(&tmp, path).map_err(io_err(path))
}

/// Reads `episodes.jsonl`. A last line cut short by a kill is dropped (and, with
/// `repair`, cut off the file); a bad line anywhere else is an error.
pub fn read_episodes(path: &Path, repair: bool) -> Result<Vec<EpisodeRecord>, EvalError> {
    let f = match File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io_err(path)(e)),
    };
    let mut reader = BufReader::new(f);
    let mut out = Vec::new();
    let (mut good_len, mut line_no) = (0u64, 0usize);
    let mut line = String::new();
    loop {
        line.clear();
        let n = reader.read_line(&mut line).map_err(io_err(path))?;
        if n == 0 {
            break;
        }
        line_no += 1;
        let complete = line.ends_with('\n');
        match serde_json::from_str::<EpisodeRecord>(line.trim_end()) {
            Ok(r) if complete => {
                out.push(r);
                good_len += n as u64;
            }
            Ok(_) | Err(_) => {
                let mut rest = String::new();
                let more = reader.read_line(&mut rest).map_err(io_err(path))?;
                if more > 0 || complete {
                    return Err(EvalError::Invalid(format!(
                        "{}:{line_no}: not an episode record",
                        path.display()
                    )));
                }
                // The torn last line of a killed run.
                if repair {
                    let f = OpenOptions::new()
                        .write(true)
                        .open(path)
                        .map_err(io_err(path))?;
                    f.set_len(good_len).map_err(io_err(path))?;
                }
                break;
            }
        }
    }
    Ok(out)
}

/// Serialises records one per line, in index order.
pub fn episodes_jsonl(records: &[EpisodeRecord]) -> Result<String, EvalError> {
    let mut sorted: Vec<&EpisodeRecord> = records.iter().collect();
    sorted.sort_by_key(|r| r.index);
    let mut s = String::new();
    for r in sorted {
        s.push_str(&serde_json::to_string(r).map_err(json_err)?);
        s.push('\n');
    }
    Ok(s)
}
