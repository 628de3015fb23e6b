//! `hansel campaign` and `hansel report`: fault-injection campaigns and their reports.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;

use anyhow::{Context, Result};
use hansel_eval::report::write_report;
use hansel_eval::{rebuild, run_campaign, CampaignSpec, Progress, RunConfig, Shard};
use hansel_sim::FaultKind;

pub struct CampaignArgs {
    pub protocol: String,
    pub profile: String,
    pub episodes: usize,
    pub seed: u64,
    pub courses: Vec<String>,
    pub worlds: Vec<String>,
    pub threads: usize,
    pub shard: Option<String>,
    pub resume: bool,
    pub out: PathBuf,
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
    let spec = CampaignSpec {
        protocol,
        profile: a.profile,
        episodes: a.episodes,
        seed: a.seed,
        courses: if a.courses.is_empty() {
            default.courses
        } else {
            a.courses
        },
        worlds: if a.worlds.is_empty() {
            default.worlds
        } else {
            a.worlds
        },
        random: None,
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

fn summary(out: &std::path::Path, r: &hansel_eval::Results) {
    let o = &r.overall;
    println!(
        "{}",
        serde_json::json!({
            "out": out,
            "protocol": r.protocol, "profile": r.profile,
            "episodes": o.episodes, "successes": o.successes,
            "success_rate": o.success_rate, "wilson95": o.wilson95,
            "ttr_median_s": o.ttr_s.median, "ttr_mean_s": o.ttr_s.mean,
            "spin": o.mechanism.spin, "nav": o.mechanism.nav,
            "absorbed": o.absorbed, "failures": o.failures,
            "wall_s": r.wall_s, "cpu_s": r.cpu_s,
            "report": out.join("report.html"),
        })
    );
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
