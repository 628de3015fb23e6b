//! Scoring one episode from ground truth, as PROTOCOL.md section 5 says.
//!
//! The [`Scorer`] watches an episode tick by tick (the controller's and the world's
//! events, and ground truth at each frame) and decides its outcome:
//!
//! - the episode **begins** when the controller first declares the line lost
//!   (`LineLost`, the end of the grace window). A fault that passes without a declared
//!   loss is **absorbed**: the scorer waits for the fault to end (for `gap`, for the
//!   robot to drive past the worn stretch) plus [`ScoringRules::absorb_margin_s`];
//! - **success**: the first `Reacquired` (N_confirm frames) at which ground truth
//!   agrees ([`GroundTruth::agrees_with_reacquisition`]); a confirmation that ground
//!   truth contradicts is a **false reacquisition**, a failure;
//! - **failure** causes: `budget_exhausted` (`RecoveryFailed`), `false_reacquisition`,
//!   `collision` (any contact from the start of the run until the outcome), `timeout`
//!   ([`ScoringRules::timeout_s`] after onset);
//! - **TTR** from fault onset to the confirmation (the paper's definition) and from the
//!   loss declaration; **mechanism** `spin` when Stage 1 alone recovered, `nav` when
//!   Stage 2 drove first;
//! - after a success the robot is followed [`ScoringRules::followup_s`] more, and every
//!   re-entry into recovery (a new loss declaration, or a stabilisation hold that ended
//!   without the line) is counted, as are collisions in that window.
//!
//! Two choices where the protocol is silent, both reported per episode. A loss declared
//! *before* the fault began (the controller lost a clean line, e.g. at a sharp corner)
//! is not the fault's episode: it is counted (`pre_fault_losses`) and, if its recovery
//! ends before the onset, forgotten; if the controller is still recovering when the
//! fault begins, the episode begins at the onset (`loss_before_fault`, with `loss_s`
//! the earlier declaration), so that TTR always runs from the fault. A run in which the
//! fault never began (the robot never reached it) is `no_fault` and not scored.

use std::sync::Arc;

use hansel_control::{ControlParams, Controller, Event};
use hansel_core::{Pose2, RgbdFrame};
use hansel_sim::{FaultPlan, GroundTruth, Scene, WorldEvent};
use serde::{Deserialize, Serialize};

use crate::episode::{Episode, EpisodeSpec, LoggedEvent, TickRecord};
use crate::EvalError;

/// The time limits of the scoring.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScoringRules {
    /// Failure when no success this long after onset (PROTOCOL.md: 30 s).
    pub timeout_s: f64,
    /// How long a success is followed for re-entries (PROTOCOL.md: 5 s).
    pub followup_s: f64,
    /// A fault is absorbed when no loss is declared by its end plus this margin.
    pub absorb_margin_s: f64,
    /// The slowest progress assumed when waiting for the robot to pass a worn stretch,
    /// m/s (a `gap` fault has no duration of its own).
    pub gap_pass_speed_mps: f64,
    /// A run whose fault has not begun by then is `no_fault`.
    pub onset_limit_s: f64,
}

impl Default for ScoringRules {
    fn default() -> ScoringRules {
        ScoringRules {
            timeout_s: 30.0,
            followup_s: 5.0,
            absorb_margin_s: 3.0,
            gap_pass_speed_mps: 0.1,
            onset_limit_s: 60.0,
        }
    }
}

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Success,
    Failure,
    /// The fault passed without a declared loss: not an episode.
    Absorbed,
    /// The fault never began: not an episode.
    NoFault,
}

impl Outcome {
    pub fn is_success(self) -> bool {
        self == Outcome::Success
    }

    /// Successes and failures are episodes; absorbed faults and runs without a fault
    /// are not.
    pub fn is_scored(self) -> bool {
        matches!(self, Outcome::Success | Outcome::Failure)
    }
}

/// Why an episode failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum FailureCause {
    BudgetExhausted,
    FalseReacquisition,
    Collision,
    Timeout,
}

impl FailureCause {
    pub const ALL: [FailureCause; 4] = [
        FailureCause::BudgetExhausted,
        FailureCause::FalseReacquisition,
        FailureCause::Collision,
        FailureCause::Timeout,
    ];

    pub fn name(self) -> &'static str {
        match self {
            FailureCause::BudgetExhausted => "budget_exhausted",
            FailureCause::FalseReacquisition => "false_reacquisition",
            FailureCause::Collision => "collision",
            FailureCause::Timeout => "timeout",
        }
    }
}

/// Which stage recovered the line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mechanism {
    /// Stage 1 alone.
    Spin,
    /// Stage 2 drove before the confirmation.
    Nav,
    /// The forward search (hansel's, before Stage 1) confirmed the line.
    Forward,
}

/// Spin / nav split of the successes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MechanismCount {
    pub spin: usize,
    pub nav: usize,
    /// The forward search alone (`recovery.forward_search_m`); written only when some
    /// run had it, so that the paper's profiles' results keep their layout.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub forward: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

impl MechanismCount {
    /// Counts one success recovered by `m` (a success without one counts as spin).
    pub fn add(&mut self, m: Option<Mechanism>) {
        match m {
            Some(Mechanism::Nav) => self.nav += 1,
            Some(Mechanism::Forward) => self.forward += 1,
            _ => self.spin += 1,
        }
    }

    /// "spin / nav", and " / forward N" when the forward search recovered any.
    pub fn text(&self) -> String {
        match self.forward {
            0 => format!("{} / {}", self.spin, self.nav),
            f => format!("{} / {} / forward {f}", self.spin, self.nav),
        }
    }
}

/// Ground truth at the confirmation, in the units a reader checks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConfirmationTruth {
    pub robot_to_line_m: f64,
    pub axis_point_to_line_m: f64,
    /// Heading against the line taken either way, degrees.
    pub axis_error_deg: f64,
    /// The robot faced against the course's direction of travel.
    pub reversed: bool,
    /// The heading agreed only with the line's direction where the camera looks (a
    /// sharp corner's outgoing segment), not at the robot's nearest point.
    #[serde(default)]
    pub by_view_only: bool,
    /// Distance between the controller's odometry pose and the true pose, metres.
    pub vo_error_m: f64,
    pub agrees: bool,
}

/// The scored outcome and event times of one episode (all times in seconds of
/// simulated time from the start of the run).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Score {
    pub outcome: Outcome,
    pub cause: Option<FailureCause>,
    pub mechanism: Option<Mechanism>,
    pub onset_s: Option<f64>,
    pub fault_end_s: Option<f64>,
    pub loss_s: Option<f64>,
    pub loss_before_fault: bool,
    /// Losses declared on the clean line before the fault began.
    pub pre_fault_losses: u32,
    /// The first confirmation (true or false).
    pub confirmed_s: Option<f64>,
    /// When the outcome was decided.
    pub decided_s: f64,
    /// TTR from onset, successes only.
    pub ttr_s: Option<f64>,
    /// TTR from the loss declaration, successes only.
    pub ttr_declared_s: Option<f64>,
    /// Recovery cycles begun (Stage 1 starts).
    pub cycles: u32,
    pub stage2_runs: u32,
    pub confirmation: Option<ConfirmationTruth>,
    /// Re-entries into recovery in the follow-up window after a success.
    pub reentries: u32,
    pub followup_collisions: u32,
    /// Largest robot-to-line distance between loss and outcome, metres.
    pub max_excursion_m: f64,
    pub collision_with: Option<String>,
    /// The controller's kidnap detections (`[kidnap]`) until the outcome, and the
    /// first one's time: against `onset_s` of a `kidnap` fault, a true detection.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub kidnaps_detected_s: Vec<f64>,
    /// A `gap` fault only: the robot drove past the worn stretch's end, on the line
    /// and facing the course's way (ground truth), within a metre of the course beyond
    /// it, before the episode was decided and followed. A success that
    /// confirms the line *behind* the stretch and loses it there again is a success by
    /// PROTOCOL.md section 5 that never crossed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crossed_gap: Option<bool>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    BeforeLoss,
    Recovering,
    FollowUp { until_s: f64 },
    Done,
}

/// Decides an episode's [`Score`] from its ticks, one at a time.
#[derive(Clone, Debug)]
pub struct Scorer {
    rules: ScoringRules,
    /// When a fault without a declared loss counts as absorbed, seconds after onset
    /// (`None`: decided by the fault's end event).
    absorb_after_onset_s: Option<f64>,
    phase: Phase,
    score: Score,
    /// A recovery from a loss declared before the fault is running.
    pre_fault_recovering: bool,
    /// Progress along the course (ground truth) past which a worn stretch is crossed.
    crossing_progress_m: Option<f64>,
}

/// How far past a worn stretch's end, and how near the line, the robot must be to have
/// crossed it, metres. The crossing is the stretch of course that begins where the worn
/// one ends, `CROSSED_WITHIN_M` long: ground truth's progress is the course's nearest
/// point, so a robot that drives off across the course's inside and lands on another
/// part of it (a lap's later stretch or an earlier one) jumps by metres and has not
/// crossed; one that follows on from the stretch's end passes through it.
const CROSSED_PAST_M: f64 = 0.05;
const CROSSED_WITHIN_M: f64 = 1.0;
const CROSSED_NEAR_LINE_M: f64 = 0.1;

impl Scorer {
    pub fn new(plan: &FaultPlan, rules: ScoringRules) -> Scorer {
        let absorb_after_onset_s = match plan {
            // Timed faults: decided from their end event.
            FaultPlan::Paper { .. } | FaultPlan::Obstacle { .. } => None,
            FaultPlan::Gap { length_m, .. } => {
                Some(length_m / rules.gap_pass_speed_mps + rules.absorb_margin_s)
            }
            FaultPlan::Kidnap { .. } | FaultPlan::None => Some(rules.absorb_margin_s),
        };
        Scorer {
            rules,
            absorb_after_onset_s,
            phase: Phase::BeforeLoss,
            pre_fault_recovering: false,
            crossing_progress_m: None,
            score: Score {
                outcome: Outcome::NoFault,
                cause: None,
                mechanism: None,
                onset_s: None,
                fault_end_s: None,
                loss_s: None,
                loss_before_fault: false,
                pre_fault_losses: 0,
                confirmed_s: None,
                decided_s: 0.0,
                ttr_s: None,
                ttr_declared_s: None,
                cycles: 0,
                stage2_runs: 0,
                confirmation: None,
                reentries: 0,
                followup_collisions: 0,
                max_excursion_m: 0.0,
                collision_with: None,
                kidnaps_detected_s: Vec::new(),
                crossed_gap: None,
            },
        }
    }

    /// Scores whether the robot crosses a worn stretch that ends at `progress_m` of
    /// progress along the course from the start ([`Score::crossed_gap`]).
    pub fn crossing_at(mut self, progress_m: f64) -> Scorer {
        self.crossing_progress_m = Some(progress_m);
        self.score.crossed_gap = Some(false);
        self
    }

    /// True once the outcome and the follow-up are complete: the run can stop.
    pub fn done(&self) -> bool {
        self.phase == Phase::Done
    }

    /// The score so far (final once [`Scorer::done`]).
    pub fn score(&self) -> &Score {
        &self.score
    }

    /// Ends a run cut short (the caller's time ran out): an undecided episode is
    /// scored as it stands (a recovery still running is a timeout).
    pub fn finish(mut self, t_s: f64) -> Score {
        match self.phase {
            Phase::Recovering => self.fail(FailureCause::Timeout, t_s),
            Phase::BeforeLoss if self.score.onset_s.is_some() => self.absorb(t_s),
            _ => {}
        }
        self.score
    }

    /// The reference time of TTR and of the timeout: the onset (a collision before it
    /// is scored from the collision).
    fn t0(&self) -> Option<f64> {
        self.score.onset_s.or(self.score.loss_s)
    }

    fn fail(&mut self, cause: FailureCause, t_s: f64) {
        self.score.outcome = Outcome::Failure;
        self.score.cause = Some(cause);
        self.score.decided_s = t_s;
        self.phase = Phase::Done;
    }

    fn absorb(&mut self, t_s: f64) {
        self.score.outcome = Outcome::Absorbed;
        self.score.decided_s = t_s;
        // Across a worn stretch, followed as a success is, for the crossing: absorption
        // is decided on the clock (the stretch at `gap_pass_speed_mps`), and a robot
        // that a P1 pivot held on the stretch reached its far end just after (`gap`,
        // seed 3: a run 0.1 s short of the crossing was scored as not across).
        self.phase = match self.crossing_progress_m {
            Some(_) => Phase::FollowUp {
                until_s: t_s + self.rules.followup_s,
            },
            None => Phase::Done,
        };
    }

    /// Takes one tick: its record (ground truth at the frame) and the events of the
    /// controller on that frame and of the world during the step that followed.
    pub fn observe(&mut self, rec: &TickRecord, events: &[LoggedEvent]) {
        let t = rec.t_s;
        for e in events {
            if self.phase == Phase::Done {
                return;
            }
            self.event(e, rec);
        }
        if let Some(end) = self
            .crossing_progress_m
            .filter(|_| self.phase != Phase::Done)
        {
            let truth = &rec.truth;
            // On the crossing, near the line, facing the course's way (not a robot
            // that confirmed facing back there).
            let past = truth.progress_m - (end + CROSSED_PAST_M);
            if (0.0..=CROSSED_WITHIN_M).contains(&past)
                && truth.robot_to_line_m <= CROSSED_NEAR_LINE_M
                && truth.heading_error_rad.abs() < std::f64::consts::FRAC_PI_2
            {
                self.score.crossed_gap = Some(true);
            }
        }
        match self.phase {
            Phase::BeforeLoss => match self.score.onset_s {
                None if t >= self.rules.onset_limit_s => {
                    self.score.decided_s = t;
                    self.phase = Phase::Done;
                }
                Some(on) => {
                    let limit = match self.absorb_after_onset_s {
                        Some(d) => Some(on + d),
                        None => self
                            .score
                            .fault_end_s
                            .map(|end| end + self.rules.absorb_margin_s),
                    };
                    if limit.is_some_and(|l| t >= l) {
                        self.absorb(t);
                    }
                }
                None => {}
            },
            Phase::Recovering => {
                self.score.max_excursion_m =
                    self.score.max_excursion_m.max(rec.truth.robot_to_line_m);
                if self.t0().is_some_and(|t0| t - t0 >= self.rules.timeout_s) {
                    self.fail(FailureCause::Timeout, t);
                }
            }
            Phase::FollowUp { until_s } if t >= until_s => self.phase = Phase::Done,
            _ => {}
        }
    }

    fn event(&mut self, e: &LoggedEvent, rec: &TickRecord) {
        match e {
            LoggedEvent::World(WorldEvent::FaultOnset { t_s }) => {
                if self.score.onset_s.is_none() {
                    self.score.onset_s = Some(*t_s);
                    if self.phase == Phase::BeforeLoss && self.pre_fault_recovering {
                        // Still recovering from a clean-line loss: the episode begins now.
                        self.score.loss_before_fault = true;
                        self.phase = Phase::Recovering;
                    }
                }
            }
            LoggedEvent::World(WorldEvent::FaultEnd { t_s }) => {
                self.score.fault_end_s.get_or_insert(*t_s);
            }
            LoggedEvent::World(WorldEvent::Collision { t_s, with, .. }) => match self.phase {
                Phase::FollowUp { .. } => self.score.followup_collisions += 1,
                _ => {
                    // A collision before any loss is still this episode's failure (the
                    // run is over for the robot); it begins the episode then.
                    if self.score.loss_s.is_none() {
                        self.score.loss_s = Some(*t_s);
                    }
                    self.score.collision_with = Some(with.clone());
                    self.fail(FailureCause::Collision, *t_s);
                }
            },
            LoggedEvent::World(_) => {}
            LoggedEvent::Controller(ev) => self.controller_event(ev, rec),
        }
    }

    fn controller_event(&mut self, ev: &Event, rec: &TickRecord) {
        match (self.phase, ev) {
            (Phase::BeforeLoss | Phase::Recovering, Event::KidnapDetected { t_s }) => {
                self.score.kidnaps_detected_s.push(*t_s);
            }
            (Phase::BeforeLoss, Event::LineLost { t_s, .. }) => {
                self.score.loss_s = Some(*t_s);
                if self.score.onset_s.is_some() {
                    self.phase = Phase::Recovering;
                } else {
                    self.score.pre_fault_losses += 1;
                    self.pre_fault_recovering = true;
                }
            }
            (
                Phase::BeforeLoss,
                Event::Recovered { .. } | Event::RecoveryFailed { .. } | Event::Reacquired { .. },
            ) if self.score.onset_s.is_none() => {
                // A clean-line loss recovered (or given up) before the fault began.
                self.pre_fault_recovering = false;
                self.score.loss_s = None;
            }
            (Phase::BeforeLoss, Event::StabilizeLost { t_s }) if self.score.onset_s.is_none() => {
                // The search goes on after a confirmation that did not hold.
                self.pre_fault_recovering = true;
                self.score.loss_s.get_or_insert(*t_s);
            }
            (Phase::Recovering, Event::Stage1Started { .. }) => self.score.cycles += 1,
            (Phase::Recovering, Event::Stage2Started { .. }) => self.score.stage2_runs += 1,
            (Phase::Recovering, Event::RecoveryFailed { t_s, .. }) => {
                self.fail(FailureCause::BudgetExhausted, *t_s)
            }
            (Phase::Recovering, Event::Reacquired { t_s, stage, .. }) => {
                let truth = &rec.truth;
                let agrees = truth.agrees_with_reacquisition();
                self.score.confirmed_s = Some(*t_s);
                self.score.confirmation = Some(confirmation(truth, &rec.vo_world, agrees));
                if agrees {
                    self.score.outcome = Outcome::Success;
                    self.score.decided_s = *t_s;
                    self.score.mechanism = Some(if self.score.stage2_runs > 0 {
                        Mechanism::Nav
                    } else if *stage == 0 {
                        Mechanism::Forward
                    } else {
                        Mechanism::Spin
                    });
                    self.score.ttr_s = self.t0().map(|t0| t_s - t0);
                    self.score.ttr_declared_s = self.score.loss_s.map(|l| t_s - l);
                    self.phase = Phase::FollowUp {
                        until_s: t_s + self.rules.followup_s,
                    };
                } else {
                    self.fail(FailureCause::FalseReacquisition, *t_s);
                }
            }
            (Phase::FollowUp { .. }, Event::LineLost { .. } | Event::StabilizeLost { .. }) => {
                self.score.reentries += 1
            }
            _ => {}
        }
    }
}

fn confirmation(truth: &GroundTruth, vo_world: &Pose2, agrees: bool) -> ConfirmationTruth {
    ConfirmationTruth {
        robot_to_line_m: truth.robot_to_line_m,
        axis_point_to_line_m: truth.axis_point_to_line_m,
        axis_error_deg: truth.axis_error_rad().to_degrees(),
        reversed: truth.reversed(),
        by_view_only: truth.agrees_by_view_only(),
        vo_error_m: (vo_world.x - truth.robot.x).hypot(vo_world.y - truth.robot.y),
        agrees,
    }
}

/// An episode scored as it runs: the loop that `hansel run` and a campaign share.
pub struct ScoredEpisode {
    pub episode: Episode,
    pub scorer: Scorer,
    events: Vec<LoggedEvent>,
    ticks: u64,
    last_t_s: f64,
}

impl ScoredEpisode {
    pub fn new(
        scene: Arc<Scene>,
        spec: EpisodeSpec,
        params: ControlParams,
        rules: ScoringRules,
    ) -> Result<ScoredEpisode, EvalError> {
        let episode = Episode::new(scene, spec, params)?;
        let plan = episode.sim.plan();
        let mut scorer = Scorer::new(plan, rules);
        if let Some((start, end)) = plan.gap_arc_m() {
            let lead = plan.lead_m(&episode.sim.scene().course);
            scorer = scorer.crossing_at(lead + (end - start));
        }
        Ok(ScoredEpisode {
            episode,
            scorer,
            events: Vec::new(),
            ticks: 0,
            last_t_s: 0.0,
        })
    }

    /// One tick (render, `before` on the frame, decide, step) and its score; returns
    /// the tick's record ([`ScoredEpisode::events`] holds its events).
    pub fn tick_with(&mut self, before: impl FnOnce(&RgbdFrame, &mut Controller)) -> TickRecord {
        self.events.clear();
        let rec = self.episode.tick_with(&mut self.events, before);
        self.scorer.observe(&rec, &self.events);
        self.ticks += 1;
        self.last_t_s = rec.t_s;
        rec
    }

    /// [`ScoredEpisode::tick_with`] with nothing before the controller's tick.
    pub fn tick(&mut self) -> TickRecord {
        self.tick_with(|_, _| {})
    }

    /// The events of the last tick, the controller's and the world's.
    pub fn events(&self) -> &[LoggedEvent] {
        &self.events
    }

    /// Ticks run so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Simulated time of the last tick's frame, seconds.
    pub fn last_t_s(&self) -> f64 {
        self.last_t_s
    }

    /// The score if the episode ended at `t_s` (a recovery still running then is a
    /// timeout).
    pub fn score_at(&self, t_s: f64) -> Score {
        self.scorer.clone().finish(t_s)
    }
}
