//! `hansel campaign` and `hansel report`: fault-injection campaigns and their reports.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;

use anyhow::{Context, Result};
use hansel_eval::report::write_report;
use hansel_eval::{rebuild, run_campaign, CampaignSpec, Progress, RandomSpec, RunConfig, Shard};
use hansel_sim::FaultKind;

#[derive(clap::Args)]
pub struct CampaignArgs {
    /// Fault protocol: paper, gap, kidnap, obstacle.
    #[arg(long, default_value = "paper")]
    protocol: String,
    /// Controller profile: paper, tuned, naive, or a profile file.
    #[arg(long, default_value = "tuned")]
    profile: String,
    #[arg(long, default_value_t = 120)]
    episodes: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Courses (names or files), comma-separated; default all built-in.
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    courses: Vec<String>,
    /// Worlds (names or files), comma-separated; default all built-in.
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    worlds: Vec<String>,
    /// Worker threads (0 = one per core). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Run only the slice I/N of the episodes (index mod N = I).
    #[arg(long)]
    shard: Option<String>,
    /// Continue the campaign already in --out.
    #[arg(long)]
    resume: bool,
    /// A random campaign on N generated course/world pairs (PROTOCOL.md section
    /// 7), written to OUT/gen/; episode i runs on pair i mod N. Needs --gen-seed.
    #[arg(long, value_name = "N")]
    random: Option<usize>,
    /// The generator seed of --random.
    #[arg(long)]
    gen_seed: Option<u64>,
    /// With --random: all (families cycled over the pairs), smooth, polygon or
    /// mixed.
    #[arg(long)]
    family: Option<String>,
    #[arg(long)]
    out: PathBuf,
}

fn clock(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    format!("{}:{:02}", s / 60, s % 60)
}

/// The progress display: a bar redrawn in place on a terminal, a plain line every
/// tenth of the campaign otherwise.
struct ProgressLine {
    tty: bool,
    last_decile: usize,
}

impl ProgressLine {
    fn show(&mut self, p: &Progress) {
        let rate = if p.scored > 0 {
            format!("{:.1} %", 100.0 * p.successes as f64 / p.scored as f64)
        } else {
            "-".into()
        };
        let eta = p.eta_s.map_or("-".into(), clock);
        let text = format!(
            "{}/{} runs, success {} of {} episodes ({rate}), elapsed {}, ETA {eta}",
            p.done,
            p.total,
            p.successes,
            p.scored,
            clock(p.elapsed_s)
        );
        let mut err = std::io::stderr().lock();
        if self.tty {
            let width = 30;
            let filled = (p.done * width).checked_div(p.total).unwrap_or(width);
            let _ = write!(
                err,
                "\r[{}{}] {text}\x1b[K",
                "#".repeat(filled),
                ".".repeat(width - filled)
            );
            if p.done == p.total {
                let _ = writeln!(err);
            }
        } else {
            let decile = (p.done * 10).checked_div(p.total).unwrap_or(10);
            if decile > self.last_decile || p.done == p.total {
                self.last_decile = decile;
                let _ = writeln!(err, "campaign: {text}");
            }
        }
    }
}

pub fn campaign(a: CampaignArgs) -> Result<()> {
    let protocol = FaultKind::parse(&a.protocol)
        .filter(|k| *k != FaultKind::None)
        .with_context(|| {
            format!(
                "--protocol {:?}: expected paper, gap, kidnap or obstacle",
                a.protocol
            )
        })?;
    let default = CampaignSpec::default();
    let random = random_spec(&a)?;
    let builtin_cells = random.is_none();
    let spec = CampaignSpec {
        protocol,
        profile: a.profile,
        episodes: a.episodes,
        seed: a.seed,
        courses: if a.courses.is_empty() && builtin_cells {
            default.courses
        } else {
            a.courses
        },
        worlds: if a.worlds.is_empty() && builtin_cells {
            default.worlds
        } else {
            a.worlds
        },
        random,
    };
    let shard = match &a.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::WHOLE,
    };
    let cfg = RunConfig {
        threads: a.threads,
        shard,
        resume: a.resume,
        out: a.out.clone(),
    };
    let mut line = ProgressLine {
        tty: std::io::stderr().is_terminal(),
        last_decile: 0,
    };
    let (results, records) = run_campaign(&spec, &cfg, &mut |p| line.show(p))?;
    let manifest = hansel_eval::Manifest::read(&a.out)?;
    write_report(&a.out, &manifest, &results, &records)?;
    summary(&a.out, &results);
    Ok(())
}

/// `--random N --gen-seed S [--family F]`, checked.
fn random_spec(a: &CampaignArgs) -> Result<Option<RandomSpec>> {
    match (a.random, a.gen_seed, &a.family) {
        (None, None, None) => Ok(None),
        (None, _, _) => anyhow::bail!("--gen-seed and --family belong to --random N"),
        (Some(_), None, _) => anyhow::bail!(
            "--random needs --gen-seed S (the generator seed; choose one that development did not use)"
        ),
        (Some(pairs), Some(gen_seed), family) => {
            if !a.courses.is_empty() || !a.worlds.is_empty() {
                anyhow::bail!("--random draws its own courses and worlds: drop --courses and --worlds");
            }
            Ok(Some(RandomSpec {
                pairs,
                gen_seed,
                family: family.clone().unwrap_or_else(|| "all".into()),
            }))
        }
    }
}

fn summary(out: &std::path::Path, r: &hansel_eval::Results) {
    let o = &r.overall;
    let all_runs = r.generalisation.as_ref().map(|g| {
        let a = &g.overall;
        serde_json::json!({
            "runs": a.runs, "absorbed": a.absorbed, "counted": a.counted,
            "successes": a.successes, "success_rate": a.success_rate, "wilson95": a.wilson95,
            "never_reached": a.never_reached, "collisions": a.collisions,
            "false_reacquisitions": a.false_reacquisitions,
            "facing_back_successes": a.facing_back_successes,
            "per_family": g.per_family.iter().map(|(k, v)| (k.clone(), serde_json::json!({
                "runs": v.runs, "counted": v.counted, "successes": v.successes,
                "success_rate": v.success_rate,
            }))).collect::<serde_json::Map<_, _>>(),
        })
    });
    let mut line = serde_json::json!({
            "out": out,
            "protocol": r.protocol, "profile": r.profile,
            "episodes": o.episodes, "successes": o.successes,
            "success_rate": o.success_rate, "wilson95": o.wilson95,
            "ttr_median_s": o.ttr_s.median, "ttr_mean_s": o.ttr_s.mean,
            "spin": o.mechanism.spin, "nav": o.mechanism.nav, "forward": o.mechanism.forward,
            "absorbed": o.absorbed, "failures": o.failures,
            "wall_s": r.wall_s, "cpu_s": r.cpu_s,
            "report": out.join("report.html"),
    });
    if let (Some(a), Some(m)) = (all_runs, line.as_object_mut()) {
        m.insert("all_runs".into(), a);
    }
    if let (true, Some(m)) = (r.protocol == "gap", line.as_object_mut()) {
        m.insert(
            "across_gap".into(),
            serde_json::json!({
                "successes": o.successes_across_gap, "absorbed": o.absorbed_across_gap,
            }),
        );
    }
    println!("{line}");
}

/// `hansel report DIR` (rebuild in place) or `hansel report --merge DIR... --out OUT`.
pub fn report(dirs: Vec<PathBuf>, merge: bool, out: Option<PathBuf>) -> Result<()> {
    if dirs.is_empty() {
        anyhow::bail!("hansel report: give a campaign directory (or --merge DIR... --out OUT)");
    }
    if dirs.len() > 1 && !merge {
        anyhow::bail!("hansel report: several directories need --merge and --out");
    }
    let out = match (out, merge) {
        (Some(o), _) => o,
        (None, false) => dirs[0].clone(),
        (None, true) => anyhow::bail!("hansel report --merge: give --out for the merged campaign"),
    };
    let (manifest, results, records) = rebuild(&dirs, &out)?;
    write_report(&out, &manifest, &results, &records)?;
    summary(&out, &results);
    Ok(())
}
