//! Scoring on hand-made episode logs (PROTOCOL.md section 5), and the statistics
//! against known values.

use hansel_control::{Behaviour, Event, FailReason};
use hansel_core::{Pose2, WheelCommand};
use hansel_eval::stats::{percentile_sorted, wilson, TimeStats, Z95};
use hansel_eval::{
    FailureCause, LoggedEvent, Mechanism, Outcome, Score, Scorer, ScoringRules, TickRecord,
};
use hansel_sim::{FaultPlan, GroundTruth, WorldEvent};

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn wilson_matches_the_papers_interval_and_known_values() {
    // The paper: 103 of 119 gives [0.79, 0.92].
    let [lo, hi] = wilson(103, 119, Z95);
    assert!(
        close(lo, 0.7927, 5e-4) && close(hi, 0.9155, 5e-4),
        "{lo} {hi}"
    );
    assert_eq!(format!("[{lo:.2}, {hi:.2}]"), "[0.79, 0.92]");
    // 8 of 10: the textbook [0.490, 0.943].
    let [lo, hi] = wilson(8, 10, Z95);
    assert!(
        close(lo, 0.4902, 5e-4) && close(hi, 0.9433, 5e-4),
        "{lo} {hi}"
    );
    // Edges stay inside [0, 1] and are not degenerate.
    let [lo, hi] = wilson(0, 20, Z95);
    assert!(lo == 0.0 && close(hi, 0.1611, 5e-4), "{hi}");
    let [lo, hi] = wilson(20, 20, Z95);
    assert!(close(lo, 0.8389, 5e-4) && close(hi, 1.0, 1e-12), "{lo}");
    assert_eq!(wilson(0, 0, Z95), [0.0, 1.0]);
}

#[test]
fn percentiles_are_numpys_linear_interpolation() {
    let v = [1.0, 2.0, 3.0, 4.0];
    // numpy.percentile([1,2,3,4], [10, 50, 90]) = [1.3, 2.5, 3.7]
    assert!(close(percentile_sorted(&v, 10.0).unwrap(), 1.3, 1e-12));
    assert!(close(percentile_sorted(&v, 50.0).unwrap(), 2.5, 1e-12));
    assert!(close(percentile_sorted(&v, 90.0).unwrap(), 3.7, 1e-12));
    assert_eq!(percentile_sorted(&[], 50.0), None);
    assert_eq!(percentile_sorted(&[7.0], 90.0), Some(7.0));
    // Unsorted input with a NaN: the NaN is dropped, the rest sorted.
    let s = TimeStats::of([9.0, 2.0, 4.0, f64::NAN, 4.0, 4.0, 5.0, 5.0, 7.0]);
    assert_eq!(s.n, 8);
    assert!(close(s.mean.unwrap(), 5.0, 1e-12));
    // Sample SD of 2,4,4,4,5,5,7,9: sqrt(32 / 7).
    assert!(close(s.sd.unwrap(), (32.0f64 / 7.0).sqrt(), 1e-12));
    assert!(close(s.median.unwrap(), 4.5, 1e-12));
    assert!(close(s.p10.unwrap(), 3.4, 1e-12));
    assert!(close(s.p90.unwrap(), 7.6, 1e-12));
    assert_eq!(TimeStats::of([]), TimeStats::default());
}

/// A hand-made log: ticks every 50 ms with ground truth, and events at given ticks.
struct Log {
    scorer: Scorer,
    t: f64,
    /// Ground truth of the next ticks.
    truth: GroundTruth,
}

fn on_line() -> GroundTruth {
    GroundTruth {
        robot_to_line_m: 0.02,
        axis_point_to_line_m: 0.05,
        heading_error_rad: 0.1,
        view_heading_error_rad: 0.1,
        ..GroundTruth::default()
    }
}

fn across_line() -> GroundTruth {
    // Over the line but turned 80 deg across it: a confirmation here is false.
    GroundTruth {
        robot_to_line_m: 0.03,
        axis_point_to_line_m: 0.4,
        heading_error_rad: 80f64.to_radians(),
        view_heading_error_rad: 80f64.to_radians(),
        ..GroundTruth::default()
    }
}

impl Log {
    fn new(plan: FaultPlan) -> Log {
        Log {
            scorer: Scorer::new(&plan, ScoringRules::default()),
            t: 0.0,
            truth: on_line(),
        }
    }

    /// Ticks until time `t_s` with no events.
    fn until(&mut self, t_s: f64) -> &mut Log {
        while self.t + 0.025 < t_s && !self.scorer.done() {
            self.tick(vec![]);
        }
        self
    }

    /// One tick with `events` (times stamped with this tick).
    fn tick(&mut self, events: Vec<LoggedEvent>) -> &mut Log {
        let rec = TickRecord {
            t_s: self.t,
            behaviour: Behaviour::Follow,
            command: WheelCommand::new(0.0, 0.0),
            vo_world: Pose2::new(0.0, 0.0, 0.0),
            truth: GroundTruth {
                t_s: self.t,
                ..self.truth.clone()
            },
            line: Default::default(),
            vo_counts: [0; 3],
            keyframes: None,
        };
        self.scorer.observe(&rec, &events);
        self.t = ((self.t + 0.05) * 20.0).round() / 20.0;
        self
    }

    fn at(&mut self, t_s: f64, f: impl FnOnce(f64) -> Vec<LoggedEvent>) -> &mut Log {
        self.until(t_s);
        let e = f(self.t);
        self.tick(e)
    }

    fn score(&self) -> Score {
        self.scorer.score().clone()
    }
}

fn c(e: Event) -> LoggedEvent {
    LoggedEvent::Controller(e)
}

fn w(e: WorldEvent) -> LoggedEvent {
    LoggedEvent::World(e)
}

fn lost(t_s: f64) -> LoggedEvent {
    c(Event::LineLost {
        t_s,
        pose: Pose2::new(0.0, 0.0, 0.0),
    })
}

fn stage1(t_s: f64, cycle: u32) -> LoggedEvent {
    c(Event::Stage1Started {
        t_s,
        cycle,
        clockwise: true,
    })
}

fn reacquired(t_s: f64, stage: u8) -> LoggedEvent {
    c(Event::Reacquired {
        t_s,
        cycle: 1,
        stage,
    })
}

fn paper_fault() -> FaultPlan {
    FaultPlan::Paper {
        onset_arc_m: 1.0,
        duration_s: 1.5,
    }
}

#[test]
fn spin_success_measures_ttr_from_onset_and_from_declaration() {
    let mut log = Log::new(paper_fault());
    log.at(4.0, |t| vec![w(WorldEvent::FaultOnset { t_s: t })])
        .at(4.6, |t| vec![lost(t), stage1(t, 1)])
        .at(5.5, |t| vec![w(WorldEvent::FaultEnd { t_s: t })])
        .at(6.0, |t| vec![reacquired(t, 1)]);
    let s = log.score();
    assert_eq!(s.outcome, Outcome::Success);
    assert_eq!(s.mechanism, Some(Mechanism::Spin));
    assert!(close(s.ttr_s.unwrap(), 2.0, 1e-9), "{:?}", s.ttr_s);
    assert!(close(s.ttr_declared_s.unwrap(), 1.4, 1e-9));
    assert!(s.confirmation.unwrap().agrees);
    // The follow-up runs 5 s; then the scorer is done.
    assert!(!log.scorer.done());
    log.until(11.1);
    assert!(log.scorer.done());
}

/// The forward search (stage 0) confirming before any Stage 2 is its own mechanism;
/// after a Stage 2 the success is `nav` whatever stage confirms.
#[test]
fn a_forward_search_success_is_forward_unless_stage2_ran() {
    for stage2 in [false, true] {
        let mut log = Log::new(paper_fault());
        log.at(4.0, |t| vec![w(WorldEvent::FaultOnset { t_s: t })])
            .at(4.6, |t| {
                vec![
                    lost(t),
                    c(Event::ForwardStarted {
                        t_s: t,
                        curvature: 0.0,
                    }),
                ]
            });
        if stage2 {
            log.at(6.0, |t| {
                vec![c(Event::Stage2Started {
                    t_s: t,
                    cycle: 0,
                    target: Pose2::new(0.0, 0.0, 0.0),
                    distance_m: 0.3,
                })]
            });
        }
        log.at(6.5, |t| vec![reacquired(t, 0)]);
        let s = log.score();
        assert_eq!(s.outcome, Outcome::Success);
        let want = if stage2 {
            Mechanism::Nav
        } else {
            Mechanism::Forward
        };
        assert_eq!(s.mechanism, Some(want));
        assert_eq!(s.cycles, 0, "no Stage 1 ran");
    }
}

#[test]
fn nav_success_and_reentries_in_the_follow_up() {
    let mut log = Log::new(paper_fault());
    log.at(4.0, |t| vec![w(WorldEvent::FaultOnset { t_s: t })])
        .at(4.6, |t| vec![lost(t), stage1(t, 1)])
        .at(6.6, |t| {
            vec![c(Event::Stage2Started {
                t_s: t,
                cycle: 1,
                target: Pose2::new(0.0, 0.0, 0.0),
                distance_m: 0.3,
            })]
        })
        .at(8.0, |t| vec![stage1(t, 2)])
        .at(9.0, |t| vec![reacquired(t, 1)])
        .at(10.0, |t| vec![c(Event::StabilizeLost { t_s: t })])
        .at(12.0, |t| vec![lost(t)])
        // Outside the 5 s window: not counted.
        .at(14.5, |t| vec![lost(t)]);
    let s = log.score();
    assert_eq!(s.outcome, Outcome::Success);
    assert_eq!(s.mechanism, Some(Mechanism::Nav));
    assert_eq!((s.cycles, s.stage2_runs, s.reentries), (2, 1, 2));
    assert!(close(s.ttr_s.unwrap(), 5.0, 1e-9));
}

#[test]
fn a_confirmation_that_ground_truth_contradicts_is_a_false_reacquisition() {
    let mut log = Log::new(paper_fault());
    log.at(4.0, |t| vec![w(WorldEvent::FaultOnset { t_s: t })])
        .at(4.6, |t| vec![lost(t), stage1(t, 1)]);
    log.truth = across_line();
    log.at(5.2, |t| vec![reacquired(t, 1)]);
    let s = log.score();
    assert_eq!(s.outcome, Outcome::Failure);
    assert_eq!(s.cause, Some(FailureCause::FalseReacquisition));
    assert_eq!(s.ttr_s, None);
    let conf = s.confirmation.unwrap();
    assert!(!conf.agrees && close(conf.axis_error_deg, 80.0, 1e-9));
    assert!(log.scorer.done());
}

#[test]
fn budget_collision_and_timeout_are_failures() {
    let mut log = Log::new(paper_fault());
    log.at(4.0, |t| vec![w(WorldEvent::FaultOnset { t_s: t })])
        .at(4.6, |t| vec![lost(t)])
        .at(20.0, |t| {
            vec![c(Event::RecoveryFailed {
                t_s: t,
                reason: FailReason::BudgetExhausted,
            })]
        });
    assert_eq!(log.score().cause, Some(FailureCause::BudgetExhausted));

    let mut log = Log::new(paper_fault());
    log.at(4.0, |t| vec![w(WorldEvent::FaultOnset { t_s: t })])
        .at(4.6, |t| vec![lost(t)])
        .at(7.0, |t| {
            vec![w(WorldEvent::Collision {
                t_s: t,
                with: "obstacle[1]".into(),
                at: Pose2::new(0.0, 0.0, 0.0),
            })]
        });
    let s = log.score();
    assert_eq!(s.cause, Some(FailureCause::Collision));
    assert_eq!(s.collision_with.as_deref(), Some("obstacle[1]"));

    // Still searching 30 s after onset.
    let mut log = Log::new(paper_fault());
    log.at(4.0, |t| vec![w(WorldEvent::FaultOnset { t_s: t })])
        .at(4.6, |t| vec![lost(t)])
        .until(40.0);
    let s = log.score();
    assert_eq!(s.cause, Some(FailureCause::Timeout));
    assert!(close(s.decided_s, 34.0, 1e-9), "{}", s.decided_s);
}

#[test]
fn a_fault_ridden_through_is_absorbed_and_a_missing_fault_is_not_scored() {
    let mut log = Log::new(paper_fault());
    log.at(4.0, |t| vec![w(WorldEvent::FaultOnset { t_s: t })])
        .at(4.3, |t| vec![c(Event::GraceStarted { t_s: t })])
        .at(4.5, |t| vec![c(Event::GraceEnded { t_s: t })])
        .at(5.5, |t| vec![w(WorldEvent::FaultEnd { t_s: t })]);
    assert!(!log.scorer.done());
    log.until(8.6);
    assert!(log.scorer.done());
    assert_eq!(log.score().outcome, Outcome::Absorbed);

    let mut log = Log::new(paper_fault());
    log.until(61.0);
    assert!(log.scorer.done());
    assert_eq!(log.score().outcome, Outcome::NoFault);
    assert!(!log.score().outcome.is_scored());
}

#[test]
fn clean_line_losses_before_the_fault_do_not_begin_the_episode() {
    // Lost and recovered before the fault: forgotten, counted; the fault's own loss
    // begins the episode and TTR runs from the onset.
    let mut log = Log::new(paper_fault());
    log.at(1.5, |t| vec![lost(t), stage1(t, 1)])
        .at(2.0, |t| vec![reacquired(t, 1)])
        .at(2.6, |t| vec![c(Event::Recovered { t_s: t })])
        .at(4.0, |t| vec![w(WorldEvent::FaultOnset { t_s: t })])
        .at(4.6, |t| vec![lost(t), stage1(t, 1)])
        .at(5.0, |t| vec![reacquired(t, 1)]);
    let s = log.score();
    assert_eq!(s.outcome, Outcome::Success);
    assert_eq!(s.pre_fault_losses, 1);
    assert!(!s.loss_before_fault);
    assert!(close(s.loss_s.unwrap(), 4.6, 1e-9));
    assert!(close(s.ttr_s.unwrap(), 1.0, 1e-9));

    // Still recovering at the onset: the episode begins at the onset.
    let mut log = Log::new(paper_fault());
    log.at(3.5, |t| vec![lost(t), stage1(t, 1)])
        .at(4.0, |t| vec![w(WorldEvent::FaultOnset { t_s: t })])
        .at(6.0, |t| vec![reacquired(t, 1)]);
    let s = log.score();
    assert_eq!(s.outcome, Outcome::Success);
    assert!(s.loss_before_fault);
    assert!(close(s.ttr_s.unwrap(), 2.0, 1e-9));
    assert!(close(s.ttr_declared_s.unwrap(), 2.5, 1e-9));
}

#[test]
fn a_worn_stretch_is_absorbed_only_after_the_robot_could_pass_it() {
    let plan = FaultPlan::Gap {
        start_arc_m: 2.0,
        length_m: 0.5,
    };
    let mut log = Log::new(plan);
    log.at(3.0, |t| vec![w(WorldEvent::FaultOnset { t_s: t })]);
    // 0.5 m at 0.1 m/s, plus the 3 s margin: 8 s after onset.
    log.until(10.9);
    assert!(!log.scorer.done());
    log.until(11.1);
    assert_eq!(log.score().outcome, Outcome::Absorbed);
}

#[test]
fn finishing_early_scores_what_stands() {
    let mut log = Log::new(paper_fault());
    log.at(4.0, |t| vec![w(WorldEvent::FaultOnset { t_s: t })])
        .at(4.6, |t| vec![lost(t)])
        .until(10.0);
    let s = log.scorer.clone().finish(10.0);
    assert_eq!(s.cause, Some(FailureCause::Timeout));
}

/// A `gap` success counts as across the worn stretch only once ground truth has the
/// robot past its end on the line, facing the course's way: a confirmation behind the
/// stretch that loses the line there again never crossed, nor does a robot past the end
/// but off the line or facing back, nor one that landed metres on along the course.
#[test]
fn a_gap_success_crossed_only_when_the_robot_passes_the_stretch_on_the_line() {
    let gap = FaultPlan::Gap {
        start_arc_m: 2.0,
        length_m: 0.5,
    };
    // The stretch ends 1.0 + 0.5 m of progress from the start.
    let run = |progress_after_m: f64, off_line_m: f64, heading_error_rad: f64| {
        let mut log = Log {
            scorer: Scorer::new(&gap, ScoringRules::default()).crossing_at(1.5),
            t: 0.0,
            truth: GroundTruth {
                progress_m: 0.9,
                ..on_line()
            },
        };
        log.at(4.0, |t| vec![w(WorldEvent::FaultOnset { t_s: t })])
            .at(4.6, |t| vec![lost(t), stage1(t, 1)])
            .at(8.0, |t| vec![reacquired(t, 1)]);
        assert_eq!(log.score().crossed_gap, Some(false));
        log.truth.progress_m = progress_after_m;
        log.truth.robot_to_line_m = off_line_m;
        log.truth.heading_error_rad = heading_error_rad;
        log.until(12.0);
        let s = log.score();
        assert_eq!(s.outcome, Outcome::Success);
        s.crossed_gap
    };
    assert_eq!(run(1.6, 0.02, 0.3), Some(true));
    assert_eq!(run(2.5, 0.02, 0.0), Some(true), "at the crossing's far end");
    assert_eq!(run(1.5, 0.02, 0.0), Some(false), "at the end, not past it");
    assert_eq!(run(1.2, 0.02, 0.0), Some(false), "behind the stretch");
    assert_eq!(run(1.6, 0.3, 0.0), Some(false), "past it, but off the line");
    assert_eq!(run(1.6, 0.02, 2.5), Some(false), "past it, facing back");
    // Landed on a part of the course metres on (across the course's inside).
    assert_eq!(
        run(5.5, 0.02, 0.0),
        Some(false),
        "on another part of the course"
    );
    // Another fault kind has no crossing to score.
    let log = Log::new(paper_fault());
    assert_eq!(log.score().crossed_gap, None);
}

/// A `gap` run absorbed (no loss declared) is followed for `followup_s` as a success
/// is, and crosses if it passes the stretch's end on the line within that time.
#[test]
fn an_absorbed_gap_run_is_followed_for_the_crossing() {
    let gap = FaultPlan::Gap {
        start_arc_m: 2.0,
        length_m: 0.5,
    };
    let rules = ScoringRules::default();
    let absorbed_at = 3.0 + 0.5 / rules.gap_pass_speed_mps + rules.absorb_margin_s;
    for (past_at, crossed) in [
        (absorbed_at + 1.0, true),
        (absorbed_at + rules.followup_s + 0.5, false),
    ] {
        let mut log = Log {
            scorer: Scorer::new(&gap, rules).crossing_at(1.5),
            t: 0.0,
            truth: GroundTruth {
                progress_m: 1.2,
                ..on_line()
            },
        };
        log.at(3.0, |t| vec![w(WorldEvent::FaultOnset { t_s: t })]);
        log.until(absorbed_at + 0.1);
        assert_eq!(log.score().outcome, Outcome::Absorbed);
        assert!(!log.scorer.done(), "followed on after absorption");
        log.until(past_at);
        log.truth.progress_m = 1.7;
        log.until(past_at + 0.2);
        assert_eq!(
            log.score().crossed_gap,
            Some(crossed),
            "past the end at {past_at} s"
        );
        log.until(absorbed_at + rules.followup_s + 1.0);
        assert!(log.scorer.done());
        assert_eq!(log.score().outcome, Outcome::Absorbed);
    }
}
