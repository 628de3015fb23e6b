//! Random campaigns' figures over all runs (PROTOCOL.md section 7), on hand-made
//! records: a run that never reached its fault is a failure, absorbed faults are
//! apart, collisions count everywhere; and a campaign.json without `random` reads and
//! writes as before.

use hansel_eval::generalisation::{AllRuns, Generalisation, PairTag, NEVER_REACHED};
use hansel_eval::records::EpisodeRecord;
use hansel_eval::scoring::ConfirmationTruth;
use hansel_eval::{CampaignSpec, FailureCause, Manifest, Outcome, RandomSpec, Results, Scorer};
use hansel_eval::{ScoringRules, Shard};
use hansel_sim::gen::CourseFamily;
use hansel_sim::{FaultKind, FaultPlan};

fn record(index: usize, outcome: Outcome, pair: usize) -> EpisodeRecord {
    let fault = FaultPlan::Paper {
        onset_arc_m: 1.0,
        duration_s: 1.0,
    };
    let mut score = Scorer::new(&fault, ScoringRules::default()).score().clone();
    score.outcome = outcome;
    if outcome == Outcome::Success {
        score.ttr_s = Some(1.0 + index as f64);
        score.ttr_declared_s = Some(0.5 + index as f64);
    }
    let family = [CourseFamily::Smooth, CourseFamily::Polygon][pair % 2];
    EpisodeRecord {
        index,
        course: format!("gen/course-{pair:03}.toml"),
        world: format!("gen/world-{pair:03}.toml"),
        profile: "tuned".into(),
        protocol: FaultKind::Paper,
        seed: index as u64,
        score,
        fault,
        onset_xy: None,
        confirmed_xy: None,
        ticks: 10,
        replay_seconds: 2.0,
        path_truth: vec![],
        path_vo: vec![],
        crumbs: vec![],
        pair: Some(PairTag {
            index: pair,
            family,
            seed: 100 + pair as u64,
            world_kind: ["carpet_tiles", "concrete"][pair % 2].into(),
        }),
    }
}

fn truth(reversed: bool) -> ConfirmationTruth {
    ConfirmationTruth {
        robot_to_line_m: 0.01,
        axis_point_to_line_m: 0.02,
        axis_error_deg: 3.0,
        reversed,
        by_view_only: false,
        vo_error_m: 0.05,
        agrees: true,
    }
}

#[test]
fn all_runs_count_never_reached_as_failures_and_absorbed_apart() {
    let mut rs = vec![
        record(0, Outcome::Success, 0),
        record(1, Outcome::Success, 1),
        record(2, Outcome::Failure, 0),
        record(3, Outcome::Absorbed, 1),
        record(4, Outcome::NoFault, 0),
        record(5, Outcome::Failure, 1),
    ];
    rs[0].score.confirmation = Some(truth(true));
    rs[1].score.confirmation = Some(truth(false));
    rs[1].score.followup_collisions = 3;
    rs[2].score.cause = Some(FailureCause::Collision);
    rs[5].score.cause = Some(FailureCause::FalseReacquisition);
    let a = AllRuns::of(&rs);
    assert_eq!((a.runs, a.absorbed, a.counted, a.successes), (6, 1, 5, 2));
    assert_eq!(a.success_rate, Some(0.4));
    assert_eq!(a.never_reached, 1);
    assert_eq!(a.failures[NEVER_REACHED], 1);
    assert_eq!(a.failures["collision"], 1);
    assert_eq!(a.failures["false_reacquisition"], 1);
    assert_eq!(
        a.collisions, 2,
        "the failed run and the collision after a success"
    );
    assert_eq!(a.false_reacquisitions, 1);
    assert_eq!(a.facing_back_successes, 1);
    assert_eq!(a.ttr_s.n, 2);
    // The same rate as section 5 would give, had the never-reached run been left out:
    // here it is a failure, so the two differ.
    let spec = RandomSpec {
        pairs: 2,
        gen_seed: 9,
        family: "all".into(),
    };
    let g = Generalisation::of(&spec, &rs);
    assert_eq!(g.overall, a);
    assert_eq!(g.per_family["smooth"].runs, 3);
    assert_eq!(g.per_family["polygon"].counted, 2);
    assert_eq!(g.per_world_kind["concrete"].successes, 1);
    assert_eq!(
        g.per_family_world_kind["smooth/carpet_tiles"].never_reached,
        1
    );
    assert_eq!(g.per_pair["001"].runs.runs, 3);
    assert_eq!(g.per_pair["000"].course, "gen/course-000.toml");
    // results.json of a random campaign carries the block; its episode figures keep
    // section 5's rule.
    let manifest = Manifest {
        spec: CampaignSpec {
            courses: vec![],
            worlds: vec![],
            random: Some(spec),
            ..CampaignSpec::default()
        },
        shard: Shard::WHOLE,
        params_toml: String::new(),
        hansel_version: "0".into(),
    };
    let r = Results::of(&manifest, &rs);
    assert_eq!(r.overall.episodes, 4);
    assert_eq!(r.overall.no_fault, 1);
    assert_eq!(r.generalisation.as_ref().unwrap().overall.counted, 5);
    let json = serde_json::to_string(&r).unwrap();
    assert_eq!(serde_json::from_str::<Results>(&json).unwrap(), r);
}

#[test]
fn a_campaign_without_random_reads_and_writes_as_before() {
    // campaign.json as written before random campaigns existed.
    let old = r#"{"protocol":"paper","profile":"tuned","episodes":120,"seed":1,"courses":["oval","arrows","triangle"],"worlds":["office","factory_hall"]}"#;
    let spec: CampaignSpec = serde_json::from_str(old).unwrap();
    assert_eq!(spec, CampaignSpec::default());
    assert_eq!(serde_json::to_string(&spec).unwrap(), old);
    // Records and results of built-in campaigns carry no new keys.
    let mut r = record(0, Outcome::Success, 0);
    r.pair = None;
    let line = serde_json::to_string(&r).unwrap();
    assert!(!line.contains("\"pair\""), "{line}");
    let manifest = Manifest {
        spec: CampaignSpec::default(),
        shard: Shard::WHOLE,
        params_toml: String::new(),
        hansel_version: "0".into(),
    };
    let json = serde_json::to_string(&Results::of(&manifest, &[r])).unwrap();
    assert!(!json.contains("generalisation"), "{json}");
}

#[test]
fn random_specs_are_checked() {
    let random = |pairs: usize, family: &str| CampaignSpec {
        courses: vec![],
        worlds: vec![],
        random: Some(RandomSpec {
            pairs,
            gen_seed: 1,
            family: family.into(),
        }),
        ..CampaignSpec::default()
    };
    random(3, "all").validate().unwrap();
    assert!(random(0, "all").validate().is_err());
    let e = random(3, "wavy").validate().unwrap_err().to_string();
    assert!(e.contains("--family"), "{e}");
    let mut both = random(3, "mixed");
    both.courses = vec!["oval".into()];
    assert!(both.validate().is_err());
    // Episode i on pair i mod N, files under gen/; seeds as any campaign's.
    let jobs = random(3, "all").jobs();
    assert_eq!(jobs[4].spec.course, "gen/course-001.toml");
    assert_eq!(jobs[4].spec.world, "gen/world-001.toml");
    assert_eq!(
        jobs[4].spec.seed,
        CampaignSpec::default().jobs()[4].spec.seed
    );
}
