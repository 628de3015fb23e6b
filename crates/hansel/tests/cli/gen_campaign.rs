//! `hansel gen` and `hansel campaign --random` end to end, on a tiny random campaign
//! (2 pairs, 2 episodes): the same `episodes.jsonl` and generated files with 1 or 2
//! threads; a resume after a lost line ends with the same file; results.json carries
//! the all-runs figures; the pair's files are what `hansel gen` writes from the seeds
//! in the record; bad options are refused with a message.

use crate::{hansel, read, run_ok, with_out};
use std::path::Path;
use std::process::Command;

use hansel_eval::records::read_episodes;
use hansel_eval::Results;

fn args(out: &Path, threads: &str) -> Vec<String> {
    let words = [
        "campaign",
        "--random",
        "2",
        "--gen-seed",
        "77",
        "--episodes",
        "2",
        "--seed",
        "5",
        "--threads",
        threads,
        "--out",
    ];
    with_out(&words, out)
}

fn refused(cmd: &mut Command, needle: &str) {
    let out = cmd.output().expect("hansel runs");
    assert!(!out.status.success(), "{cmd:?} was accepted");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(needle), "{cmd:?}: {err}");
}

#[test]
fn a_random_campaign_is_deterministic_resumes_and_scores_all_runs() {
    let root = std::env::temp_dir().join(format!("hansel-gen-campaign-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (one, two) = (root.join("one"), root.join("two"));
    run_ok(hansel().args(args(&one, "1")));
    run_ok(hansel().args(args(&two, "2")));
    let reference = read(one.join("episodes.jsonl"));
    assert_eq!(reference.lines().count(), 2);
    assert_eq!(read(two.join("episodes.jsonl")), reference);
    for f in ["course-000", "world-000", "course-001", "world-001"] {
        assert_eq!(
            read(one.join(format!("gen/{f}.toml"))),
            read(two.join(format!("gen/{f}.toml"))),
            "{f}"
        );
    }

    // The all-runs figures, per family and pair.
    let r = Results::read(&one).unwrap();
    let g = r.generalisation.as_ref().expect("a generalisation block");
    assert_eq!((g.pairs, g.gen_seed), (2, 77));
    assert_eq!(g.overall.runs, 2);
    assert_eq!(
        g.overall.counted,
        g.overall.runs - g.overall.absorbed,
        "{:?}",
        g.overall
    );
    assert_eq!(
        g.per_family.keys().collect::<Vec<_>>(),
        ["polygon", "smooth"],
        "pairs 0 and 1 are smooth and polygon"
    );
    assert_eq!(g.per_pair.len(), 2);
    assert!(r.per_course.is_empty() && r.courses.is_empty());
    let md = read(one.join("report.md"));
    assert!(md.contains("Generalisation: all runs"), "{md}");

    // Each record names its pair; `hansel gen` rewrites the pair's files from it, and
    // the course file replays with `hansel run --course OUT/gen/...`.
    let recs = read_episodes(&one.join("episodes.jsonl"), false).unwrap();
    for rec in &recs {
        let tag = rec.pair.as_ref().expect("a pair tag");
        let course = root.join(format!("regen-course-{}.toml", tag.index));
        let world = root.join(format!("regen-world-{}.toml", tag.index));
        let seed = tag.seed.to_string();
        run_ok(
            hansel()
                .args([
                    "gen",
                    "course",
                    "--seed",
                    &seed,
                    "--family",
                    tag.family.name(),
                    "--out",
                ])
                .arg(&course),
        );
        assert_eq!(read(course.clone()), read(one.join(&rec.course)));
        run_ok(
            hansel()
                .args(["gen", "world", "--seed", &seed, "--course"])
                .arg(&course)
                .arg("--out")
                .arg(&world),
        );
        assert_eq!(read(world), read(one.join(&rec.world)));
        let cmd = rec.replay_command_in(&one);
        assert!(
            cmd.contains(&format!("--course {}", one.join(&rec.course).display())),
            "{cmd}"
        );
    }

    // Two shards merged: the same records, and the merged directory holds the pairs'
    // files its replay commands name.
    let (s0, s1, merged) = (root.join("s0"), root.join("s1"), root.join("merged"));
    for (dir, shard) in [(&s0, "0/2"), (&s1, "1/2")] {
        let mut a = args(dir, "1");
        a.extend(["--shard".into(), shard.into()]);
        run_ok(hansel().args(a));
    }
    assert!(s0.join("gen/course-000.toml").exists() && !s0.join("gen/course-001.toml").exists());
    run_ok(
        hansel()
            .args(["report", "--merge"])
            .arg(&s0)
            .arg(&s1)
            .arg("--out")
            .arg(&merged),
    );
    assert_eq!(read(merged.join("episodes.jsonl")), reference);
    assert_eq!(
        Results::read(&merged).unwrap().without_timing(),
        r.without_timing()
    );
    assert_eq!(
        read(merged.join("gen/world-001.toml")),
        read(one.join("gen/world-001.toml"))
    );

    // A lost last line, resumed: the same file.
    let text = reference.clone();
    let first = text.lines().next().unwrap();
    std::fs::write(one.join("episodes.jsonl"), format!("{first}\n")).unwrap();
    refused(hansel().args(args(&one, "2")), "--resume");
    let mut resume = args(&one, "2");
    resume.push("--resume".into());
    run_ok(hansel().args(&resume));
    assert_eq!(read(one.join("episodes.jsonl")), reference);
    // A generated file that is not the generator's own is refused on resume.
    std::fs::write(one.join("gen/world-001.toml"), "name = \"other\"\n").unwrap();
    refused(
        hansel().args(&resume),
        "differs from what the generator draws",
    );

    // Bad options: each refused with a message naming the option.
    let random = ["campaign", "--random", "2"];
    let bad: [(Vec<&str>, &str, &str); 4] = [
        (random.to_vec(), "x", "--gen-seed"),
        (
            [&random[..], &["--gen-seed", "1", "--courses", "oval"]].concat(),
            "x",
            "--courses",
        ),
        (
            [&random[..], &["--gen-seed", "1", "--family", "wavy"]].concat(),
            "x",
            "--family",
        ),
        (
            vec!["gen", "course", "--seed", "1", "--family", "wavy"],
            "x.toml",
            "--family",
        ),
    ];
    for (words, out, needle) in bad {
        refused(
            hansel().args(words).arg("--out").arg(root.join(out)),
            needle,
        );
    }
    let _ = std::fs::remove_dir_all(&root);
}
