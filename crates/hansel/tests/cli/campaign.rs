//! `hansel campaign` end to end, on a small campaign: the same `episodes.jsonl`
//! whatever the number of threads; shards merged by `hansel report --merge` equal one
//! run; a run killed (SIGKILL) mid-way and resumed with `--resume` ends with the same
//! file as an uninterrupted run; `hansel report DIR` rebuilds the results from
//! `episodes.jsonl` alone.

use crate::{hansel, read, run_ok, with_out};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use hansel_eval::Results;

const EPISODES: &str = "4";

fn campaign_args(out: &Path, threads: &str) -> Vec<String> {
    let words = [
        "campaign",
        "--episodes",
        EPISODES,
        "--seed",
        "7",
        "--courses",
        "oval,arrows",
        "--worlds",
        "office",
        "--threads",
        threads,
        "--out",
    ];
    with_out(&words, out)
}

/// Equal files, or a short message naming the first line and field that differ.
fn same_lines(got: &str, want: &str) {
    assert_eq!(
        got.lines().count(),
        want.lines().count(),
        "line counts differ"
    );
    for (i, (g, w)) in got.lines().zip(want.lines()).enumerate() {
        if g != w {
            let at = g.bytes().zip(w.bytes()).take_while(|(a, b)| a == b).count();
            let lo = at.saturating_sub(60);
            panic!(
                "line {i} differs at byte {at}:\n got …{}\nwant …{}",
                &g[lo..(at + 40).min(g.len())],
                &w[lo..(at + 40).min(w.len())]
            );
        }
    }
}

fn lines(p: &Path) -> usize {
    std::fs::read_to_string(p.join("episodes.jsonl"))
        .map(|s| s.matches('\n').count())
        .unwrap_or(0)
}

#[test]
fn threads_shards_resume_and_rebuild_give_the_same_campaign() {
    let root = std::env::temp_dir().join(format!("hansel-campaign-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let whole = root.join("whole");
    run_ok(hansel().args(campaign_args(&whole, "2")));
    let reference = read(whole.join("episodes.jsonl"));
    assert_eq!(reference.lines().count(), 4);
    let results = Results::read(&whole).unwrap();
    assert_eq!(results.runs, 4);
    assert_eq!(results.per_course.len(), 2);
    let html = read(whole.join("report.html"));
    assert!(
        html.contains("paper Course 1") && html.contains("<svg") && html.ends_with("</html>\n")
    );
    // Self-contained: the only address is the SVG namespace.
    assert_eq!(
        html.matches("http").count(),
        html.matches("xmlns=\"http://www.w3.org/2000/svg\"").count()
    );
    assert!(!html.contains("<script"), "the report needs no scripts");

    // Two shards, one thread each, merged: the same records and results.
    let (s0, s1) = (root.join("shard0"), root.join("shard1"));
    for (dir, shard) in [(&s0, "0/2"), (&s1, "1/2")] {
        let mut args = campaign_args(dir, "1");
        args.extend(["--shard".into(), shard.into()]);
        run_ok(hansel().args(args));
    }
    assert_eq!(lines(&s0) + lines(&s1), 4);
    let merged = root.join("merged");
    run_ok(
        hansel()
            .args(["report", "--merge"])
            .arg(&s0)
            .arg(&s1)
            .arg("--out")
            .arg(&merged),
    );
    same_lines(&read(merged.join("episodes.jsonl")), &reference);
    assert_eq!(
        Results::read(&merged).unwrap().without_timing(),
        results.without_timing()
    );

    // Killed once an episode is written, then resumed.
    let killed = root.join("killed");
    let mut child = hansel()
        .args(campaign_args(&killed, "2"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while lines(&killed) < 1 && t0.elapsed() < Duration::from_secs(600) {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill(); // SIGKILL
    let _ = child.wait();
    let partial = lines(&killed);
    assert!(partial < 4, "the run finished before it could be killed");
    // A resume without --resume is refused rather than overwriting.
    let refused = hansel().args(campaign_args(&killed, "2")).output().unwrap();
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--resume"));
    let mut args = campaign_args(&killed, "2");
    args.push("--resume".into());
    run_ok(hansel().args(args));
    same_lines(&read(killed.join("episodes.jsonl")), &reference);

    // Resuming with other options is refused.
    let mut args = campaign_args(&killed, "2");
    args[2] = "7".into();
    args.push("--resume".into());
    let refused = hansel().args(args).output().unwrap();
    assert!(!refused.status.success());

    // The report rebuilt from episodes.jsonl alone.
    std::fs::remove_file(whole.join("report.md")).unwrap();
    run_ok(hansel().arg("report").arg(&whole));
    assert!(read(whole.join("report.md")).contains("| overall |"));
    assert_eq!(
        Results::read(&whole).unwrap().without_timing(),
        results.without_timing()
    );
    let _ = std::fs::remove_dir_all(&root);
}
