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
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Instant;

use hansel_control::ControlParams;
use hansel_core::CONTROL_PERIOD;
use hansel_sim::{builtin, Scene};
use rayon::prelude::*;

use crate::generalisation::PairSet;
use crate::records::{
    episodes_jsonl, io_err, json_err, mm, read_episodes, write_atomic, EpisodeRecord, Manifest,
    Shard, EPISODES, MANIFEST, PATH_EVERY,
};
use crate::results::Results;
use crate::scoring::{ScoredEpisode, ScoringRules};
use crate::spec::{CampaignSpec, EpisodeJob};
use crate::EvalError;

/// Runs and scores one episode to its end (outcome plus follow-up).
pub fn run_episode(
    scene: Arc<Scene>,
    job: &EpisodeJob,
    params: &ControlParams,
    rules: &ScoringRules,
) -> Result<EpisodeRecord, EvalError> {
    let mut run = ScoredEpisode::new(scene, job.spec.clone(), params.clone(), *rules)?;
    let fault = run.episode.sim.plan().clone();
    let max_ticks = ((rules.onset_limit_s + rules.timeout_s + rules.followup_s)
        / CONTROL_PERIOD.as_secs())
    .ceil() as u64;
    let (mut path_truth, mut path_vo) = (Vec::new(), Vec::new());
    let (mut onset_xy, mut confirmed_xy) = (None, None);
    while !run.scorer.done() && run.ticks() < max_ticks {
        let tick = run.ticks();
        let rec = run.tick();
        let at = rec.truth.robot;
        let score = run.scorer.score();
        if onset_xy.is_none() && score.onset_s.is_some() {
            onset_xy = Some(mm(at.x, at.y));
        }
        if confirmed_xy.is_none() && score.confirmed_s.is_some() {
            confirmed_xy = Some(mm(at.x, at.y));
        }
        if tick % PATH_EVERY == 0 {
            path_truth.push(mm(at.x, at.y));
            path_vo.push(mm(rec.vo_world.x, rec.vo_world.y));
        }
    }
    let ticks = run.ticks();
    Ok(EpisodeRecord {
        index: job.index,
        course: job.spec.course.clone(),
        world: job.spec.world.clone(),
        profile: job.spec.profile.clone(),
        protocol: job.spec.fault,
        seed: job.spec.seed,
        fault,
        score: run.score_at(run.last_t_s()),
        onset_xy,
        confirmed_xy,
        ticks,
        replay_seconds: (ticks as f64 * CONTROL_PERIOD.as_secs()).ceil() + 1.0,
        path_truth,
        path_vo,
        crumbs: run
            .episode
            .crumbs_world()
            .iter()
            .map(|c| mm(c.x, c.y))
            .collect(),
        pair: None,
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
    // A random campaign's pairs: those of this shard's episodes.
    let n_pairs = spec.random.as_ref().map(|r| r.pairs.max(1));
    let needed: BTreeSet<usize> = match n_pairs {
        Some(n) => jobs.iter().map(|j| j.index % n).collect(),
        None => BTreeSet::new(),
    };
    let mut todo: Vec<EpisodeJob> = jobs
        .into_iter()
        .filter(|j| !done.contains(&j.index))
        .collect();
    if let Some(n) = n_pairs {
        // Episodes of one pair next to each other, so that they share its scene (the
        // order of running changes no record).
        todo.sort_by_key(|j| (j.index % n, j.index));
    }
    let scenes = scenes(spec)?;
    let rules = ScoringRules::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cfg.threads)
        .build()
        .map_err(|e| EvalError::Invalid(format!("thread pool: {e}")))?;
    let pairs = match &spec.random {
        Some(r) => Some(pool.install(|| {
            PairSet::prepare(r, &needed, out, cfg.resume, pool.current_num_threads() + 2)
        })?),
        None => None,
    };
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
        let (todo, scenes, params, stop, pairs) = (&todo, &scenes, &params, &stop, &pairs);
        s.spawn(move || {
            pool.install(|| {
                todo.par_iter().for_each_with(tx, |tx, job| {
                    if stop.load(Ordering::Relaxed) {
                        return;
                    }
                    let key = (job.spec.course.clone(), job.spec.world.clone());
                    let r = match (pairs, n_pairs, scenes.get(&key)) {
                        (Some(p), Some(n), _) => {
                            let i = job.index % n;
                            p.scene(i)
                                .and_then(|scene| run_episode(scene, job, params, &rules))
                                .map(|mut rec| {
                                    rec.pair = p.get(i).map(|x| x.tag.clone());
                                    rec
                                })
                        }
                        (_, _, Some(scene)) => run_episode(scene.clone(), job, params, &rules),
                        _ => Err(EvalError::Invalid(format!("no scene for {key:?}"))),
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
    if manifest.spec.random.is_some() {
        crate::generalisation::copy_pair_files(dirs, out)?;
    }
    Ok((manifest, results, records))
}
