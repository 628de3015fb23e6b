//! Fault-injection campaigns: many scored episodes, run in parallel, appended to
//! `episodes.jsonl` as they finish, resumable after a kill, and sliceable into shards.
//!
//! Determinism: episode `i` of a campaign is defined by the campaign seed and `i`
//! alone ([`episode_seed`], course and world by `i` modulo the grid), and runs on one
//! thread, so its record does not depend on how many threads run the campaign or in
//! which order episodes finish. Finished episodes are appended in the order they
//! finish (each line flushed at once, so a kill loses at most the episodes still
//! running); when the campaign completes the file is rewritten in index order, so
//! an interrupted-and-resumed run ends with the same bytes as an uninterrupted one.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::{self, File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Instant;

use hansel_control::ControlParams;
use hansel_core::rng::splitmix64;
use hansel_sim::{builtin, FaultKind, FaultPlan, Scene};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::episode::{Episode, EpisodeSpec, LoggedEvent};
use crate::results::Results;
use crate::scoring::{Score, Scorer, ScoringRules};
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
        }
    }
}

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
        if self.courses.is_empty() || self.worlds.is_empty() {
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
    /// `i mod (courses x worlds)` (courses outer), so the cells get equal shares.
    pub fn jobs(&self) -> Vec<EpisodeJob> {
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
}

/// Path sampling of the records: every 10 ticks (0.5 s).
pub const PATH_EVERY: u64 = 10;

fn mm(x: f64, y: f64) -> [f64; 2] {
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
}

/// Runs and scores one episode to its end (outcome plus follow-up).
pub fn run_episode(
    scene: Arc<Scene>,
    job: &EpisodeJob,
    params: &ControlParams,
    rules: &ScoringRules,
) -> Result<EpisodeRecord, EvalError> {
    let mut ep = Episode::new(scene, job.spec.clone(), params.clone())?;
    let fault = ep.sim.plan().clone();
    let mut scorer = Scorer::new(&fault, *rules);
    let max_ticks =
        ((rules.onset_limit_s + rules.timeout_s + rules.followup_s) / 0.05).ceil() as u64;
    let mut events: Vec<LoggedEvent> = Vec::new();
    let (mut path_truth, mut path_vo) = (Vec::new(), Vec::new());
    let (mut onset_xy, mut confirmed_xy) = (None, None);
    let mut ticks = 0u64;
    let mut t_s = 0.0;
    while !scorer.done() && ticks < max_ticks {
        events.clear();
        let rec = ep.tick(&mut events);
        scorer.observe(&rec, &events);
        t_s = rec.t_s;
        let at = rec.truth.robot;
        if onset_xy.is_none() && scorer.score().onset_s.is_some() {
            onset_xy = Some(mm(at.x, at.y));
        }
        if confirmed_xy.is_none() && scorer.score().confirmed_s.is_some() {
            confirmed_xy = Some(mm(at.x, at.y));
        }
        if ticks % PATH_EVERY == 0 {
            path_truth.push(mm(at.x, at.y));
            path_vo.push(mm(rec.vo_world.x, rec.vo_world.y));
        }
        ticks += 1;
    }
    let score = scorer.finish(t_s);
    Ok(EpisodeRecord {
        index: job.index,
        course: job.spec.course.clone(),
        world: job.spec.world.clone(),
        profile: job.spec.profile.clone(),
        protocol: job.spec.fault,
        seed: job.spec.seed,
        fault,
        score,
        onset_xy,
        confirmed_xy,
        ticks,
        replay_seconds: (ticks as f64 * 0.05).ceil() + 1.0,
        path_truth,
        path_vo,
        crumbs: ep.crumbs_world().iter().map(|c| mm(c.x, c.y)).collect(),
    })
}

/// How a campaign runs (none of it changes the results).
#[derive(Clone, Debug)]
pub struct RunConfig {
    /// Worker threads; 0 = one per core.
    pub threads: usize,
    pub shard: Shard,
    /// Continue the campaign already in `out` instead of refusing to overwrite it.
    pub resume: bool,
    pub out: PathBuf,
}

/// What the progress display is told after each episode.
#[derive(Clone, Debug)]
pub struct Progress {
    pub done: usize,
    pub total: usize,
    /// Done before this invocation (resumed).
    pub resumed: usize,
    pub successes: usize,
    /// Scored episodes (successes and failures) so far.
    pub scored: usize,
    pub elapsed_s: f64,
    /// Estimated seconds left, from this invocation's rate.
    pub eta_s: Option<f64>,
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

use EvalError as E;

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> EvalError + '_ {
    E::io(path)
}

impl Manifest {
    pub fn read(dir: &Path) -> Result<Manifest, EvalError> {
        let p = dir.join(MANIFEST);
        let text = fs::read_to_string(&p).map_err(io_err(&p))?;
        serde_json::from_str(&text).map_err(|e| EvalError::Invalid(format!("{}: {e}", p.display())))
    }

    fn write(&self, dir: &Path) -> Result<(), EvalError> {
        let p = dir.join(MANIFEST);
        let text = serde_json::to_string_pretty(self).map_err(json_err)?;
        write_atomic(&p, text.as_bytes())
    }
}

fn json_err(e: serde_json::Error) -> EvalError {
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

/// Builds the scene of every course and world cell once; episodes share them.
fn scenes(spec: &CampaignSpec) -> Result<BTreeMap<(String, String), Arc<Scene>>, EvalError> {
    let mut m = BTreeMap::new();
    for c in &spec.courses {
        for w in &spec.worlds {
            m.insert((c.clone(), w.clone()), Arc::new(builtin::scene(c, w)?));
        }
    }
    Ok(m)
}

/// Runs (or resumes) a campaign into `cfg.out`: `campaign.json`, `episodes.jsonl`
/// (appended as episodes finish, rewritten in index order at the end) and
/// `results.json`. The report is written by the caller from the returned records.
pub fn run_campaign(
    spec: &CampaignSpec,
    cfg: &RunConfig,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(Results, Vec<EpisodeRecord>), EvalError> {
    spec.validate()?;
    let params = ControlParams::load(&spec.profile)?;
    let manifest = Manifest {
        spec: spec.clone(),
        shard: cfg.shard,
        params_toml: params.to_toml(),
        hansel_version: env!("CARGO_PKG_VERSION").to_owned(),
    };
    let out = &cfg.out;
    fs::create_dir_all(out).map_err(io_err(out))?;
    let ep_path = out.join(EPISODES);
    let mut records = if cfg.resume && out.join(MANIFEST).exists() {
        let old = Manifest::read(out)?;
        if old != manifest {
            return Err(EvalError::Invalid(format!(
                "{}: holds a different campaign (spec, shard or parameters differ); resume it with its own options or choose another --out",
                out.join(MANIFEST).display()
            )));
        }
        read_episodes(&ep_path, true)?
    } else {
        if ep_path.exists() && fs::metadata(&ep_path).map(|m| m.len() > 0).unwrap_or(false) {
            return Err(EvalError::Invalid(format!(
                "{} exists: pass --resume to continue that campaign, or choose another --out",
                ep_path.display()
            )));
        }
        File::create(&ep_path).map_err(io_err(&ep_path))?;
        manifest.write(out)?;
        Vec::new()
    };
    let done: BTreeSet<usize> = records.iter().map(|r| r.index).collect();
    let jobs: Vec<EpisodeJob> = spec
        .jobs()
        .into_iter()
        .filter(|j| cfg.shard.holds(j.index))
        .collect();
    let total = jobs.len();
    let todo: Vec<EpisodeJob> = jobs
        .into_iter()
        .filter(|j| !done.contains(&j.index))
        .collect();
    let scenes = scenes(spec)?;
    let rules = ScoringRules::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cfg.threads)
        .build()
        .map_err(|e| EvalError::Invalid(format!("thread pool: {e}")))?;
    let start = Instant::now();
    let cpu0 = process_cpu_s();
    let resumed = records.len();
    let mut file = OpenOptions::new()
        .append(true)
        .open(&ep_path)
        .map_err(io_err(&ep_path))?;
    let (tx, rx) = mpsc::channel::<Result<EpisodeRecord, EvalError>>();
    let mut first_err: Option<EvalError> = None;
    let stop = AtomicBool::new(false);
    std::thread::scope(|s| {
        let (todo, scenes, params, stop) = (&todo, &scenes, &params, &stop);
        s.spawn(move || {
            pool.install(|| {
                todo.par_iter().for_each_with(tx, |tx, job| {
                    if stop.load(Ordering::Relaxed) {
                        return;
                    }
                    let key = (job.spec.course.clone(), job.spec.world.clone());
                    let r = match scenes.get(&key) {
                        Some(scene) => run_episode(scene.clone(), job, params, &rules),
                        None => Err(EvalError::Invalid(format!("no scene for {key:?}"))),
                    };
                    // A closed receiver means the campaign is stopping on an error.
                    let _ = tx.send(r);
                });
            });
        });
        let mut new = 0usize;
        let mut successes = records
            .iter()
            .filter(|r| r.score.outcome.is_success())
            .count();
        let mut scored = records
            .iter()
            .filter(|r| r.score.outcome.is_scored())
            .count();
        for r in rx {
            let r = match r {
                Ok(r) => r,
                Err(e) => {
                    first_err.get_or_insert(e);
                    break;
                }
            };
            let line = match serde_json::to_string(&r) {
                Ok(l) => l,
                Err(e) => {
                    first_err.get_or_insert(json_err(e));
                    break;
                }
            };
            // One write per line and a flush: a kill loses no finished episode.
            if let Err(e) = file
                .write_all(format!("{line}\n").as_bytes())
                .and_then(|_| file.flush())
            {
                first_err.get_or_insert(io_err(&ep_path)(e));
                break;
            }
            successes += r.score.outcome.is_success() as usize;
            scored += r.score.outcome.is_scored() as usize;
            records.push(r);
            new += 1;
            let elapsed_s = start.elapsed().as_secs_f64();
            let left = total - records.len();
            progress(&Progress {
                done: records.len(),
                total,
                resumed,
                successes,
                scored,
                elapsed_s,
                eta_s: (new > 0).then(|| elapsed_s / new as f64 * left as f64),
            });
        }
        // On an error, the workers skip what is left.
        stop.store(true, Ordering::Relaxed);
    });
    if let Some(e) = first_err {
        return Err(e);
    }
    drop(file);
    records.sort_by_key(|r| r.index);
    write_atomic(&ep_path, episodes_jsonl(&records)?.as_bytes())?;
    let wall_s = start.elapsed().as_secs_f64();
    let mut results = Results::of(&manifest, &records);
    results.wall_s = Some(wall_s);
    results.cpu_s = match (cpu0, process_cpu_s()) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    results.threads = Some(pool_threads(cfg.threads));
    results.episodes_this_run = Some(todo.len());
    results.write(out)?;
    Ok((results, records))
}

fn pool_threads(requested: usize) -> usize {
    if requested > 0 {
        requested
    } else {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    }
}

/// CPU seconds (user + system) of this process so far, from /proc (Linux); `None`
/// elsewhere.
pub fn process_cpu_s() -> Option<f64> {
    let stat = fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name, which is in parentheses and may hold spaces.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    // USER_HZ is 100 on every Linux this runs on.
    Some((utime + stime) / 100.0)
}

/// Rebuilds a campaign's results from the `episodes.jsonl` of `dirs` alone (one
/// campaign directory, or the directories of its shards) into `out`: the merged
/// `campaign.json`, `episodes.jsonl` in index order and `results.json`. Shards must
/// come from the same campaign (spec and parameters) and together cover it.
pub fn rebuild(
    dirs: &[PathBuf],
    out: &Path,
) -> Result<(Manifest, Results, Vec<EpisodeRecord>), EvalError> {
    let first = dirs
        .first()
        .ok_or_else(|| EvalError::Invalid("no campaign directory given".into()))?;
    let base = Manifest::read(first)?;
    let mut shards = BTreeSet::new();
    let mut records: Vec<EpisodeRecord> = Vec::new();
    let (mut wall, mut cpu) = (None::<f64>, None::<f64>);
    let mut timing_of_one = None;
    for d in dirs {
        let m = Manifest::read(d)?;
        if m.spec != base.spec || m.params_toml != base.params_toml {
            return Err(EvalError::Invalid(format!(
                "{}: a different campaign from {} (spec or parameters differ)",
                d.display(),
                first.display()
            )));
        }
        if m.shard.count != base.shard.count || !shards.insert(m.shard.index) {
            return Err(EvalError::Invalid(format!(
                "{}: shard {}/{} repeats or does not fit the others",
                d.display(),
                m.shard.index,
                m.shard.count
            )));
        }
        if let Ok(r) = Results::read(d) {
            wall = r.wall_s.map(|w| wall.map_or(w, |x: f64| x.max(w)));
            cpu = r.cpu_s.map(|c| cpu.unwrap_or(0.0) + c);
            timing_of_one = Some(r);
        }
        records.extend(read_episodes(&d.join(EPISODES), false)?);
    }
    let shard = if dirs.len() == 1 {
        base.shard
    } else if shards.len() == base.shard.count {
        Shard::WHOLE
    } else {
        return Err(EvalError::Invalid(format!(
            "shards {:?} of {} given: all are needed to merge",
            shards, base.shard.count
        )));
    };
    records.sort_by_key(|r| r.index);
    records.dedup_by_key(|r| r.index);
    let manifest = Manifest { shard, ..base };
    let mut results = Results::of(&manifest, &records);
    if dirs.len() == 1 {
        if let Some(r) = timing_of_one {
            results.wall_s = r.wall_s;
            results.cpu_s = r.cpu_s;
            results.threads = r.threads;
            results.episodes_this_run = r.episodes_this_run;
        }
    } else {
        results.wall_s = wall;
        results.cpu_s = cpu;
    }
    fs::create_dir_all(out).map_err(io_err(out))?;
    manifest.write(out)?;
    write_atomic(&out.join(EPISODES), episodes_jsonl(&records)?.as_bytes())?;
    results.write(out)?;
    Ok((manifest, results, records))
}
