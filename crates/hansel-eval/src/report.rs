//! `report.md` and `report.html`: this campaign's table beside the paper's Table
//! "results", TTR histograms and mechanism bars per course (the paper's Figures
//! "ttr_hists" and "mechanisms"), a top-down map per course, and the failed episodes
//! with the command that replays each one alone. The HTML is one file with inline
//! SVG; the Markdown links the same figures, written under `figures/`.

use std::fmt::Write as _;
use std::fs;
use std::path::Path;

use hansel_sim::builtin;
use hansel_sim::geometry::Shape2;

use crate::records::{EpisodeRecord, Manifest};
use crate::results::{Results, Summary, PAPER_TABLE};
use crate::scoring::{FailureCause, Outcome};
use crate::stats::wilson;
use crate::svg::{self, esc, MapLayers};
use crate::EvalError;

/// A protocol that the naive baseline recovers from this often is too easy
/// (PROTOCOL.md section 5).
pub const NAIVE_TOO_EASY: f64 = 0.70;

fn f2(x: Option<f64>) -> String {
    x.map_or("-".into(), |v| format!("{v:.2}"))
}

/// The cells of one table row, in the paper's column order.
fn row(label: &str, s: &Summary) -> [String; 9] {
    let t = &s.ttr_s;
    [
        label.to_owned(),
        s.episodes.to_string(),
        s.successes.to_string(),
        s.success_rate
            .map_or("-".into(), |r| format!("{:.1}", r * 100.0)),
        format!("[{:.2}, {:.2}]", s.wilson95[0], s.wilson95[1]),
        match (t.mean, t.sd) {
            (Some(m), Some(sd)) => format!("{m:.2} ± {sd:.2}"),
            _ => "-".into(),
        },
        f2(t.median),
        format!("{} – {}", f2(t.p10), f2(t.p90)),
        s.mechanism.text(),
    ]
}

const HEADER: [&str; 9] = [
    "",
    "Episodes",
    "Success",
    "%",
    "Wilson 95 %",
    "TTR mean ± SD (s)",
    "Median (s)",
    "p10 – p90 (s)",
    "Spin / Nav",
];

/// The comparison table: for each course this run's row, then the paper's row for
/// the course of the same geometry; overall last.
fn table_rows(results: &Results) -> Vec<([String; 9], bool)> {
    let mut rows = Vec::new();
    let paper = |course: Option<&str>| PAPER_TABLE.iter().find(|p| p.course == course);
    let paper_row = |p: &crate::results::PaperRow| -> [String; 9] {
        let w = wilson(p.successes, p.episodes, crate::stats::Z95);
        [
            format!("paper {}", p.label),
            p.episodes.to_string(),
            p.successes.to_string(),
            format!("{:.1}", 100.0 * p.successes as f64 / p.episodes as f64),
            format!("[{:.2}, {:.2}]", w[0], w[1]),
            format!("{:.2} ± {:.2}", p.mean_s, p.sd_s),
            format!("{:.2}", p.median_s),
            format!("{:.2} – {:.2}", p.p10_s, p.p90_s),
            format!("{} / {}", p.spin, p.nav),
        ]
    };
    for c in &results.courses {
        if let Some(s) = results.per_course.get(c) {
            rows.push((row(c, s), false));
        }
        if let Some(p) = paper(Some(c.as_str())) {
            rows.push((paper_row(p), true));
        }
    }
    rows.push((row("overall", &results.overall), false));
    if let Some(p) = paper(None) {
        rows.push((paper_row(p), true));
    }
    rows
}

fn failures_line(s: &Summary) -> String {
    FailureCause::ALL
        .iter()
        .map(|c| {
            format!(
                "{} {}",
                c.name(),
                s.failures.get(c.name()).copied().unwrap_or(0)
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn findings(results: &Results) -> Vec<String> {
    let mut out = Vec::new();
    let o = &results.overall;
    if results.profile == "naive" {
        if let Some(r) = o.success_rate {
            if r > NAIVE_TOO_EASY {
                out.push(format!(
                    "The naive baseline recovers in {:.1} % of episodes (more than {:.0} %): by PROTOCOL.md section 5 this protocol is too easy to tell recovery strategies apart.",
                    r * 100.0,
                    NAIVE_TOO_EASY * 100.0
                ));
            }
        }
    }
    if o.episodes == 0 {
        out.push("No episode was scored: every fault was absorbed or never began.".into());
    }
    out
}

/// One map per course: the line, the course obstacles, every episode's ground-truth
/// path (grey), odometry path (by outcome), breadcrumbs, fault onset and confirmation.
fn course_map(course: &str, records: &[&EpisodeRecord]) -> String {
    let mut layers = MapLayers::default();
    if let Ok(c) = builtin::course(course) {
        layers.lines.push(c.line.points.clone());
        for o in &c.obstacles {
            let poly = match o.footprint() {
                Shape2::Rect(r) => r.corners().to_vec(),
                Shape2::Circle { centre, radius } => (0..16)
                    .map(|k| {
                        let a = k as f64 * std::f64::consts::TAU / 16.0;
                        [centre[0] + radius * a.cos(), centre[1] + radius * a.sin()]
                    })
                    .collect(),
            };
            layers.polygons.push((poly, "#7a5230".into()));
        }
    }
    for r in records {
        let colour = outcome_colour(r);
        layers
            .paths
            .push((r.path_truth.clone(), "#888".into(), 0.8, 0.35));
        layers
            .paths
            .push((r.path_vo.clone(), colour.into(), 1.0, 0.6));
        for c in &r.crumbs {
            layers.dots.push((
                *c,
                1.2,
                "#1a9a3a".into(),
                format!("breadcrumb, episode {}", r.index),
            ));
        }
    }
    for r in records {
        let label = format!(
            "episode {} ({}, seed {}): {}",
            r.index,
            r.world,
            r.seed,
            outcome_text(r)
        );
        if let Some(p) = r.onset_xy {
            layers.dots.push((
                p,
                4.0,
                outcome_colour(r).into(),
                format!("fault onset, {label}"),
            ));
        }
        if let Some(p) = r.confirmed_xy {
            layers
                .dots
                .push((p, 2.0, "#8a2be2".into(), format!("confirmation, {label}")));
        }
    }
    svg::map(
        &format!("{course}: fault onsets, paths and breadcrumbs"),
        &layers,
    )
}

fn outcome_colour(r: &EpisodeRecord) -> &'static str {
    match r.score.outcome {
        Outcome::Success => "#2a7de1",
        Outcome::Failure => "#d62728",
        Outcome::Absorbed | Outcome::NoFault => "#999999",
    }
}

fn outcome_text(r: &EpisodeRecord) -> String {
    match (r.score.outcome, r.score.cause) {
        (Outcome::Failure, Some(c)) => format!("failure ({})", c.name()),
        (Outcome::Success, _) => format!(
            "success, TTR {} s ({})",
            f2(r.score.ttr_s),
            r.score.mechanism.map_or("-", |m| match m {
                crate::scoring::Mechanism::Spin => "spin",
                crate::scoring::Mechanism::Nav => "nav",
                crate::scoring::Mechanism::Forward => "forward",
            })
        ),
        (o, _) => format!("{o:?}").to_lowercase(),
    }
}

/// The figures of one course: TTR histogram, mechanism and failure bars, map.
fn course_figures(course: &str, s: &Summary, records: &[&EpisodeRecord]) -> [String; 3] {
    let ttr: Vec<f64> = records.iter().filter_map(|r| r.score.ttr_s).collect();
    let mut items = vec![
        ("spin", s.mechanism.spin, "#4a7bd0"),
        ("nav", s.mechanism.nav, "#f28e2b"),
    ];
    if s.mechanism.forward > 0 {
        items.push(("forward", s.mechanism.forward, "#59a14f"));
    }
    for c in FailureCause::ALL {
        let short = match c {
            FailureCause::BudgetExhausted => "budget",
            FailureCause::FalseReacquisition => "false reacq.",
            FailureCause::Collision => "collision",
            FailureCause::Timeout => "timeout",
        };
        let n = s.failures.get(c.name()).copied().unwrap_or(0);
        items.push((short, n, "#d62728"));
    }
    items.push(("absorbed", s.absorbed, "#999999"));
    [
        svg::histogram(
            &format!("{course}: time to recovery (successes)"),
            "TTR from onset (s)",
            &ttr,
            0.5,
        ),
        svg::bars(&format!("{course}: mechanism and outcome"), &items),
        course_map(course, records),
    ]
}

/// Writes `report.md`, `report.html` and `figures/*.svg` into `dir`.
pub fn write_report(
    dir: &Path,
    manifest: &Manifest,
    results: &Results,
    records: &[EpisodeRecord],
) -> Result<(), EvalError> {
    let io = EvalError::io;
    let figs = dir.join("figures");
    fs::create_dir_all(&figs).map_err(io(&figs))?;
    let mut md = String::new();
    let mut html = String::new();
    let title = format!(
        "hansel campaign: protocol {}, profile {}",
        results.protocol, results.profile
    );
    let o = &results.overall;
    let meta = format!(
        "seed {}, {} episodes requested{}, {} runs held: {} scored episodes, {} absorbed faults, {} without a fault; courses {}; worlds {}.",
        results.seed,
        results.episodes_requested,
        if results.shard.count > 1 {
            format!(" (shard {}/{})", results.shard.index, results.shard.count)
        } else {
            String::new()
        },
        results.runs,
        o.episodes,
        o.absorbed,
        o.no_fault,
        results.courses.join(", "),
        results.worlds.join(", "),
    );
    let timing = match (results.wall_s, results.cpu_s, results.episodes_this_run) {
        (Some(w), cpu, Some(n)) => format!(
            "This invocation ran {n} runs in {w:.1} s wall{}{}.",
            cpu.map_or(String::new(), |c| format!(", {c:.1} CPU-s")),
            cpu.filter(|c| *c > 0.0).map_or(String::new(), |c| format!(
                " ({:.3} runs per CPU-second)",
                n as f64 / c
            ))
        ),
        _ => String::new(),
    };
    let _ = writeln!(md, "# {title}\n\n{meta} {timing}\n");
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>body{{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}}table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #ccc;padding:3px 8px;text-align:right}}td:first-child{{text-align:left}}tr.paper{{color:#666;font-style:italic}}.figs{{display:flex;flex-wrap:wrap;gap:8px}}code{{font-size:90%}}</style></head><body><h1>{}</h1><p>{} {}</p>",
        esc(&title),
        esc(&title),
        esc(&meta),
        esc(&timing)
    );
    for f in findings(results) {
        let _ = writeln!(md, "**Finding.** {f}\n");
        let _ = write!(html, "<p><strong>Finding.</strong> {}</p>", esc(&f));
    }
    // The table beside the paper's.
    let _ = writeln!(
        md,
        "## Recovery results beside the paper's Table \"results\"\n\nTTR from fault onset to confirmed reacquisition, successful episodes only; percentiles by linear interpolation (type 7). Paper rows (italic in the HTML) are the paper's 119 Webots episodes; its Course 1, 2, 3 are hansel's oval, arrows, triangle.\n"
    );
    let _ = writeln!(md, "| {} |", HEADER.join(" | "));
    let _ = writeln!(md, "|{}", "---|".repeat(HEADER.len()));
    let _ = write!(
        html,
        "<h2>Recovery results beside the paper's Table \"results\"</h2><table><tr>"
    );
    for h in HEADER {
        let _ = write!(html, "<th>{}</th>", esc(h));
    }
    html.push_str("</tr>");
    for (cells, paper) in table_rows(results) {
        let md_cells: Vec<String> = cells
            .iter()
            .map(|c| if paper { format!("*{c}*") } else { c.clone() })
            .collect();
        let _ = writeln!(md, "| {} |", md_cells.join(" | "));
        let _ = write!(html, "<tr{}>", if paper { " class=\"paper\"" } else { "" });
        for c in &cells {
            let _ = write!(html, "<td>{}</td>", esc(c));
        }
        html.push_str("</tr>");
    }
    html.push_str("</table>");
    // Beyond the paper's table.
    let _ = writeln!(md, "\n## Failures, absorbed faults and re-entries\n");
    let _ = writeln!(
        md,
        "| | failures by cause | absorbed | clean-line losses before the fault | re-entries (episodes) | collisions after success | reversed confirmations | corner confirmations | TTR from declaration, median (s) | VO error at confirmation, median (m) |\n|---|---|---|---|---|---|---|---|---|---|"
    );
    let _ = write!(html, "<h2>Failures, absorbed faults and re-entries</h2><table><tr><th></th><th>failures by cause</th><th>absorbed</th><th>clean-line losses before the fault</th><th>re-entries (episodes)</th><th>collisions after success</th><th>reversed confirmations</th><th>corner confirmations</th><th>TTR from declaration, median (s)</th><th>VO error at confirmation, median (m)</th></tr>");
    let groups: Vec<(String, &Summary)> = results
        .courses
        .iter()
        .filter_map(|c| results.per_course.get(c).map(|s| (c.clone(), s)))
        .chain(
            results
                .worlds
                .iter()
                .filter_map(|w| results.per_world.get(w).map(|s| (format!("world {w}"), s))),
        )
        .chain(std::iter::once(("overall".to_owned(), o)))
        .collect();
    for (label, s) in &groups {
        let cells = [
            label.clone(),
            failures_line(s),
            s.absorbed.to_string(),
            s.pre_fault_losses.to_string(),
            format!("{} ({})", s.reentries, s.episodes_with_reentry),
            s.followup_collisions.to_string(),
            s.reversed_confirmations.to_string(),
            s.view_only_confirmations.to_string(),
            f2(s.ttr_declared_s.median),
            f2(s.vo_error_at_confirmation_m.median),
        ];
        let _ = writeln!(md, "| {} |", cells.join(" | "));
        html.push_str("<tr>");
        for c in &cells {
            let _ = write!(html, "<td>{}</td>", esc(c));
        }
        html.push_str("</tr>");
    }
    html.push_str("</table>");
    if results.protocol == "gap" {
        let across = format!(
            "Across the worn stretch (ground truth: past its end, on the line): {} of {} \
             successes and {} of {} absorbed faults.",
            o.successes_across_gap, o.successes, o.absorbed_across_gap, o.absorbed
        );
        let _ = writeln!(md, "\n{across}");
        let _ = write!(html, "<p>{}</p>", esc(&across));
    }
    if let Some(g) = &results.generalisation {
        let (m, h) = crate::generalisation::report_section(dir, g, records);
        md.push_str(&m);
        html.push_str(&h);
    }
    // Figures per course.
    let _ = writeln!(md, "\n## Per course\n");
    html.push_str("<h2>Per course</h2>");
    for c in &results.courses {
        let Some(s) = results.per_course.get(c) else {
            continue;
        };
        let recs: Vec<&EpisodeRecord> = records.iter().filter(|r| &r.course == c).collect();
        let figures = course_figures(c, s, &recs);
        let _ = write!(html, "<h3>{}</h3><div class=\"figs\">", esc(c));
        let _ = writeln!(md, "### {c}\n");
        let slug: String = c
            .chars()
            .map(|ch| if ch.is_ascii_alphanumeric() { ch } else { '_' })
            .collect();
        for (name, fig) in ["ttr", "mechanism", "map"].iter().zip(figures.iter()) {
            let file = format!("{slug}-{name}.svg");
            let p = figs.join(&file);
            fs::write(&p, fig).map_err(io(&p))?;
            let _ = writeln!(md, "![{c} {name}](figures/{file})");
            html.push_str(fig);
        }
        html.push_str("</div>");
        md.push('\n');
    }
    // Failed episodes.
    let failed: Vec<&EpisodeRecord> = records
        .iter()
        .filter(|r| r.score.outcome == Outcome::Failure)
        .collect();
    let _ = writeln!(
        md,
        "## Failed episodes ({})\n\nEach command replays the episode alone in the closed loop, exactly (`hansel run` prints its score).\n",
        failed.len()
    );
    let _ = write!(
        html,
        "<h2>Failed episodes ({})</h2><p>Each command replays the episode alone in the closed loop, exactly (<code>hansel run</code> prints its score).</p><table><tr><th>episode</th><th>course</th><th>world</th><th>cause</th><th>decided (s)</th><th>replay</th></tr>",
        failed.len()
    );
    for r in &failed {
        let cause = r.score.cause.map_or("-", |c| c.name());
        let _ = writeln!(
            md,
            "- episode {} ({}, {}): {} at {:.2} s — `{}`",
            r.index,
            r.course,
            r.world,
            cause,
            r.score.decided_s,
            r.replay_command_in(dir)
        );
        let _ = write!(
            html,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.2}</td><td style=\"text-align:left\"><code>{}</code></td></tr>",
            r.index,
            esc(&r.course),
            esc(&r.world),
            cause,
            r.score.decided_s,
            esc(&r.replay_command_in(dir))
        );
    }
    html.push_str("</table>");
    let _ = writeln!(
        md,
        "\n## Parameters\n\nProfile `{}`:\n\n```toml\n{}```",
        results.profile, manifest.params_toml
    );
    let _ = writeln!(
        html,
        "<h2>Parameters</h2><p>Profile <code>{}</code>:</p><pre>{}</pre></body></html>",
        esc(&results.profile),
        esc(&manifest.params_toml)
    );
    let p = dir.join("report.md");
    fs::write(&p, md).map_err(io(&p))?;
    let p = dir.join("report.html");
    fs::write(&p, html).map_err(io(&p))?;
    Ok(())
}
