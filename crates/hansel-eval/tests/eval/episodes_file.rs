//! `episodes.jsonl` after a kill: a torn last line is dropped (and cut off with
//! `repair`), a bad line elsewhere is an error naming the line; shard parsing.

use hansel_eval::records::{episodes_jsonl, read_episodes, EpisodeRecord};
use hansel_eval::{Scorer, ScoringRules, Shard};
use hansel_sim::{FaultKind, FaultPlan};

fn record(index: usize) -> EpisodeRecord {
    let fault = FaultPlan::Paper {
        onset_arc_m: 1.25,
        duration_s: 0.1 + index as f64 / 3.0,
    };
    EpisodeRecord {
        index,
        course: "oval".into(),
        world: "office".into(),
        profile: "tuned".into(),
        protocol: FaultKind::Paper,
        seed: 1000 + index as u64,
        score: Scorer::new(&fault, ScoringRules::default()).score().clone(),
        fault,
        onset_xy: Some([0.1, -0.8]),
        confirmed_xy: None,
        ticks: 100,
        replay_seconds: 6.0,
        path_truth: vec![[0.0, 0.1], [0.2, 0.3]],
        path_vo: vec![[0.0, 0.1]],
        crumbs: vec![],
        pair: None,
    }
}

#[test]
fn a_torn_last_line_is_dropped_and_cut_off() {
    let dir = std::env::temp_dir().join(format!("hansel-episodes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("episodes.jsonl");
    // Written out of order, as a parallel run appends them.
    let full = episodes_jsonl(&[record(2), record(0)]).unwrap();
    let one = episodes_jsonl(&[record(1)]).unwrap();
    let torn = &one[..one.len() / 2];
    std::fs::write(&p, format!("{full}{torn}")).unwrap();
    let got = read_episodes(&p, false).unwrap();
    assert_eq!(got, vec![record(0), record(2)]);
    assert_eq!(
        std::fs::read_to_string(&p).unwrap().len(),
        full.len() + torn.len()
    );
    let got = read_episodes(&p, true).unwrap();
    assert_eq!(got.len(), 2);
    assert_eq!(std::fs::read_to_string(&p).unwrap(), full);

    // A bad line that is not the last is damage, not a kill.
    std::fs::write(&p, format!("{torn}\n{full}")).unwrap();
    let err = read_episodes(&p, true).unwrap_err().to_string();
    assert!(err.contains("episodes.jsonl:1"), "{err}");
    // Floats survive the round trip bit for bit (a resumed file must equal a fresh one).
    std::fs::write(&p, &full).unwrap();
    let again = episodes_jsonl(&read_episodes(&p, false).unwrap()).unwrap();
    assert_eq!(again, full);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn shards_parse_and_partition() {
    let s = Shard::parse("1/3").unwrap();
    assert_eq!((s.index, s.count), (1, 3));
    assert!(s.holds(4) && !s.holds(3));
    for bad in ["3/3", "1", "a/2", "0/0", "-1/2"] {
        assert!(Shard::parse(bad).is_err(), "{bad}");
    }
    let shards: Vec<Shard> = (0..3).map(|i| Shard { index: i, count: 3 }).collect();
    for e in 0..20 {
        assert_eq!(shards.iter().filter(|s| s.holds(e)).count(), 1);
    }
}
