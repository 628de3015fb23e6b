//! Phase 3, the Decision Layer (Plan): one behaviour per tick by priority, P1 obstacle
//! avoidance > P2 line following > P3 two-stage recovery, over the knowledge base's
//! timers. This is the algorithm alone: it reads the tick's cues (what Analyze found)
//! and returns a command; it owns no perception, no odometry and no clock, so it can
//! be driven by scripted inputs (see the tests).
//!
//! Corners (P2, before any grace window): the camera sees the floor from 0.24 m ahead
//! of the axle inside a 58 deg view, so at a sharp corner (the courses turn up to 127
//! deg) the outgoing segment is out of view while the robot reaches the apex. A near
//! blob that ends inside the near field and leaves the image on one side (`LineCue::
//! exit`) marks a corner ahead; the robot slows (`corner_speed_scale`), and when the
//! blob has left the view it drives on straight for `corner_advance_s` (to the apex),
//! then pivots toward that side at `corner_turn` for up to `corner_pivot_s`. The line's
//! absence is expected meanwhile; the grace window starts after the manoeuvre (and
//! keeps pivoting), so a corner the pivot finds is no loss. A line that ran on to the
//! far field and vanished (a dropout, a fault) is no corner: the grace window keeps the
//! last command as before.
//!
//! Algorithm "recovery" as implemented:
//!
//! 1. The line cues (near or far mask) absent for the grace window (0.6 s) with no
//!    obstacle blocking: declare the line lost, hold h* (the tracker's `Recovery`
//!    mode), push the VO pose (paper profile).
//! 2. Stage 1, spin and search, at most T_spin (2.0 s) of spinning at the angular
//!    fraction (0.65) with relaxed thresholds; N_confirm (5) consecutive frames must
//!    pass the confirmation test (near blob >= 900 px, centroid in the lower image).
//!    **The spin rule that lets the confirmation happen**: at 0.65 the robot turns
//!    about 310 deg/s and the line crosses the 55 deg view in under 4 frames. So while
//!    any relaxed near blob of at least `candidate_area_px` is in view the spin slows to
//!    `candidate_spin_fraction`, and while frames confirm it stops; ticks spent so
//!    holding do not count against T_spin. A count broken by a failing frame restarts
//!    at 0 (Algorithm "recovery": `stability_count <- 0`).
//! 3. A confirmation: stop for the stabilisation hold (0.6 s), then follow with relaxed
//!    thresholds for 0.8 s. If the line is gone when the hold ends, the cycle counts as
//!    a failed attempt.
//! 4. Stage 1 out of time: one more attempt spent; at N_max (3) attempts, stop and fail
//!    (`budget_exhausted`). Otherwise Stage 2: drive to the nearest breadcrumb more than
//!    0.10 m away (Eq. nav, T_step 8 s), then Stage 1 again.
//!
//! With `reject_reversed` (tuned) a confirming frame counts only while the VO heading
//! faces the way the line runs: within `reacquire_heading_limit_deg` of the heading it
//! was last followed at (after a Stage 2 arrival, of the crumb's heading), or up to
//! `reversal_limit_deg` toward the side of a corner seen before the loss. Stage 1 also
//! spins toward that corner's side first. With `sweep_deg` (tuned), the first Stage 1
//! after a loss away from a corner turns back and forth within that angle of the
//! followed heading for up to `sweep_s` before the full spin; those ticks do not count
//! against T_spin. (The heading is the controller's pose: VO, and with
//! `dead_reckoning` the wheels where the VO gives no update.)

use hansel_core::{Pose2, Stamp, WheelCommand};
use hansel_odometry::LineMap;
use hansel_perception::{LineSource, Side, TrackerMode};

use crate::events::{secs, Behaviour, Event, FailReason};
use crate::line_following::{pd_command, pursuit_command, twist};
use crate::line_memory::Pursuit;
use crate::navigation::{drive_to, turn_to};
use crate::params::{ControlParams, Follower, RecoveryStrategy, SpinDirection};

/// What Analyze found in this tick's frame, for the Decision Layer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cues {
    pub stamp: Stamp,
    pub line: LineCue,
    /// The nearest obstacle in the robot's way, if any.
    pub threat: Option<Threat>,
    /// The side with more free depth in the forward corridor.
    pub gap_side: Option<Side>,
    /// The robot's pose from visual odometry.
    pub pose: Pose2,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineCue {
    pub source: LineSource,
    /// e_k of Eq. (pid), from the followed blob.
    pub error: Option<f64>,
    /// This frame passes the confirmation test.
    pub confirming: bool,
    /// This frame passes the confirmation's area and centroid tests with a corner just
    /// ahead of a line that runs from under the robot (`confirm_corner_ahead`); it
    /// counts only facing the expected heading within `reacquire_heading_limit_deg`.
    pub confirming_corner: bool,
    /// The near line's stretch nearest the robot runs along the heading
    /// (`confirm_max_line_angle_deg`): at a corner ahead, the arm it comes in by.
    pub incoming_in_view: bool,
    /// The near blob ends inside the near field (it does not reach the far field's
    /// border): the line ends ahead, at a corner or a worn stretch.
    pub ends_in_view: bool,
    /// A near blob of at least `candidate_area_px` is in view.
    pub candidate: bool,
    /// The near blob ends inside the near field (a corner ahead) and the line leaves
    /// it on this side of the image: where the outgoing segment is.
    pub exit: Option<Side>,
    /// `line_following.method = memory`: where pure pursuit on the remembered line
    /// steers (none: nothing remembered ahead, or the other method).
    pub pursuit: Option<Pursuit>,
    /// `recovery.approach_max_m`: the near blob's line lies too far to confirm but
    /// within reach; the point to drive to, robot frame (x forward, y left), metres.
    pub approach: Option<[f64; 2]>,
    /// The near blob's floor line runs on ahead to the left of the heading (its lateral
    /// offset grows ahead), when fitted: the way to turn to face along it, away from
    /// where it comes from.
    pub runs_left: Option<bool>,
    /// e_k of a far blob that the far-field gate refused (the last near blob ended
    /// inside the near field): a line seen beyond where the followed one ended. Not
    /// followed; the forward search steers by it across a worn stretch.
    pub beyond: Option<f64>,
    /// The near line lies on the line already driven (the recent breadcrumbs): a
    /// robot turned round at a worn stretch sees it.
    pub on_driven_line: bool,
    /// The near line lies on the breadcrumbs of the last 20 m, and the robot faces
    /// against the way they were driven (computed only while recovering): aligned on
    /// it, the robot would follow the course backward.
    pub against_course: bool,
}

impl LineCue {
    pub fn lost() -> LineCue {
        LineCue {
            source: LineSource::Lost,
            error: None,
            confirming: false,
            confirming_corner: false,
            incoming_in_view: false,
            ends_in_view: false,
            candidate: false,
            exit: None,
            pursuit: None,
            approach: None,
            runs_left: None,
            beyond: None,
            on_driven_line: false,
            against_course: false,
        }
    }
    pub fn visible(&self) -> bool {
        self.source != LineSource::Lost
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Threat {
    pub distance_m: f64,
    /// The threat may make P1 pivot (within `d_near_m`). False for what the image
    /// test finds beyond the path that passing with clearance has checked: P1 then
    /// only slows, until the robot is near enough to know the path there.
    pub may_pivot: bool,
}

/// The tightest arc the forward search drives, 1/m (radius 0.5 m): the last command
/// of a correction can be much tighter than the course.
const MAX_FORWARD_CURVATURE: f64 = 2.0;
/// The forward search's largest turn toward a line in view, wheel fraction.
const FORWARD_TURN_MAX: f64 = 0.15;
/// A turn to a heading is done within this of it, radians (10 deg).
const ALIGNED_RAD: f64 = 0.174_532_925_199_432_95;
/// The forward search steers back onto its arc's heading over this much travel,
/// metres (its curvature is corrected by the heading error over it): P1 may have
/// pivoted the robot off the arc on the way.
const FORWARD_HOLD_M: f64 = 0.25;
/// The forward search ends after this many times its nominal duration (P1 may slow
/// or hold it).
const FORWARD_TIME_FACTOR: f64 = 1.5;
/// The stretch of breadcrumbs whose curvature a forward search after a corner's
/// Stage 1 drives on, metres.
const FORWARD_CURVATURE_OVER_M: f64 = 0.4;
/// The forward search steers for a line beyond the worn stretch only within this of
/// the followed arc's heading, radians (35 deg, the sweep's width).
const FORWARD_ARC_RAD: f64 = 0.610_865_238_198_015_2;

/// A line beyond a corner counts as its continuation only once the robot has turned
/// this far toward the corner's exit, radians (20 deg): straight on along the incoming
/// arm the course turns away, and what shows ahead is another part of it.
const CORNER_EXIT_MIN_RAD: f64 = 0.349_065_850_398_865_9;

/// Where recovery stands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    Following,
    /// The forward search: along the last followed arc, or the line where a part of
    /// it is in view; `driven_m` from the commands (the odometry may stand still on a
    /// featureless floor).
    Forward {
        /// The Stage 1 that follows a search without the line.
        cycle: u32,
        driven_m: f64,
        /// Driven since the line was last in view.
        unseen_m: f64,
        curvature: f64,
        count: u32,
        started: Stamp,
    },
    /// Turning back to where the line ran out, for a forward search (`heading`).
    TurnToForward {
        cycle: u32,
        started: Stamp,
        heading: f64,
        /// The arc to drive: the line driven's last curvature.
        curvature: f64,
    },
    Stage1 {
        cycle: u32,
        spun_s: f64,
        count: u32,
        clockwise: bool,
    },
    Stage2 {
        cycle: u32,
        started: Stamp,
        target: Pose2,
        count: u32,
    },
    AlignCrumb {
        cycle: u32,
        started: Stamp,
        heading: f64,
    },
    Stabilize {
        until: Stamp,
        cycle: u32,
    },
    Failed,
}

/// P1's state.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Avoid {
    pivot_since: Option<Stamp>,
    /// The side chosen at the start (`hold_side`), or at the pivot's start
    /// (`pivot_keeps_side`): turn left.
    left: Option<bool>,
    /// Since when the clearance has been above the resume distance.
    clear_since: Option<Stamp>,
}

/// The Decision Layer and the timers of the knowledge base.
#[derive(Clone, Debug)]
pub struct DecisionLayer {
    p: ControlParams,
    phase: Phase,
    /// Since when both line masks have been empty (the grace window's clock).
    lost_since: Option<Stamp>,
    /// When the loss was declared (recovery start).
    recovery_start: Option<Stamp>,
    post_relax_until: Option<Stamp>,
    avoid: Option<Avoid>,
    pivot_cooldown_until: Option<Stamp>,
    e_prev: f64,
    /// The line was last seen right of the image centre.
    last_seen_right: bool,
    last_follow: WheelCommand,
    last_tick: Option<Stamp>,
    /// The VO heading when the line was last followed (for `reject_reversed`): the
    /// direction the line is expected to run on reacquisition; none when the line was
    /// never followed (a start where the camera cannot see it).
    heading_at_loss: Option<f64>,
    /// The line has been followed at least once.
    followed_once: bool,
    /// The line has been followed since the last detected kidnap: the heading it was
    /// followed at means something in the odometry's frame.
    followed_since_kidnap: bool,
    /// After a kidnap with the breadcrumb map kept for relocalisation, until the pose
    /// is found again in it: the crumbs are in another frame than the pose.
    map_lost: bool,
    /// The heading and corner side of the line at that kidnap (map frame), if it was
    /// being followed: restored when the pose is found.
    before_kidnap: Option<(f64, Option<Side>)>,
    /// The side of the corner the last near blob showed (its `exit`), if any.
    corner_side: Option<Side>,
    /// The last near blob ended inside the near field (`LineCue::ends_in_view`).
    line_ends: bool,
    /// `line_ends` when the line went out of view: the line ran out in view, as at a
    /// worn stretch, not all at once (a visual loss takes the whole line out).
    ended_at_loss: bool,
    /// `corner_side` when the line went out of view: the side the course turns to.
    corner_at_loss: Option<Side>,
    /// `corner_at_loss` once Stage 2 has arrived at a crumb before it: the reversal
    /// test's corner side from then on.
    corner_past_crumb: Option<Side>,
    /// Seconds of this Stage 1 spent sweeping (`sweep_deg`).
    swept_s: f64,
    /// Seconds of this Stage 1 spent approaching after a forward search
    /// (`approach_after_forward`).
    approached_s: f64,
    /// This recovery's forward search ended without the line: the course turns, by
    /// an unknown side, within the worn stretch.
    searched_forward: bool,
    /// This recovery has driven back to a crumb (Stage 2).
    returned_to_crumb: bool,
    /// A line was seen beyond where the followed one ended (`LineCue::beyond`) since
    /// the line went out of view: the line is worn there, not hidden (a visual loss
    /// takes the whole line out of the image), and the forward search is worth it.
    beyond_seen: bool,
    /// `beyond_seen` at this recovery's loss declaration: seen while the line was out
    /// of view, before any search (in a visual loss the line comes back during the
    /// search and may then show beyond: that is no worn stretch).
    beyond_at_loss: bool,
    /// At this recovery's loss declaration, the heading where the line ran out.
    ran_out_heading: Option<f64>,
    /// The last tick that pursued the remembered line (`method = memory`): the corner
    /// manoeuvre and the grace window run from the later of this and the loss of view.
    pursued_at: Option<Stamp>,
    /// The heading at `pursued_at`: where the remembered line ran out, the robot
    /// faced the line's way there.
    pursued_heading: Option<f64>,
    /// The last tick with the line in view or a remembered line ahead to steer by (the
    /// warn zone's hold without the line runs for the grace window from it).
    guided_at: Option<Stamp>,
    /// The heading at the first tick, and the acquisition's state (turning left?,
    /// frames in view so far).
    start_heading: Option<f64>,
    acquire_left: bool,
    /// The start search's reversals so far (`acquire_sweep_step_deg`).
    acquire_swings: u32,
    acquire_count: u32,
    /// The forward search's last command (its distance is integrated from them).
    forward_command: WheelCommand,
}

/// The decision of one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plan {
    pub command: WheelCommand,
    pub behaviour: Behaviour,
}

impl DecisionLayer {
    pub fn new(p: ControlParams) -> DecisionLayer {
        DecisionLayer {
            p,
            phase: Phase::Following,
            lost_since: None,
            recovery_start: None,
            post_relax_until: None,
            avoid: None,
            pivot_cooldown_until: None,
            e_prev: 0.0,
            last_seen_right: false,
            last_follow: WheelCommand::STOP,
            last_tick: None,
            heading_at_loss: None,
            followed_once: false,
            followed_since_kidnap: true,
            map_lost: false,
            before_kidnap: None,
            corner_side: None,
            line_ends: false,
            ended_at_loss: false,
            corner_at_loss: None,
            corner_past_crumb: None,
            swept_s: 0.0,
            approached_s: 0.0,
            searched_forward: false,
            returned_to_crumb: false,
            beyond_seen: false,
            beyond_at_loss: false,
            ran_out_heading: None,
            pursued_at: None,
            pursued_heading: None,
            guided_at: None,
            start_heading: None,
            acquire_left: true,
            acquire_swings: 0,
            acquire_count: 0,
            forward_command: WheelCommand::STOP,
        }
    }

    /// Searching for the line at the start (`acquire_heading_limit_deg`).
    fn acquiring(&self) -> bool {
        !self.followed_once && self.p.recovery.acquire_heading_limit_deg > 0.0
    }

    /// A kidnap was detected (kidnap.rs): the pose is unknown. The heading the line was
    /// followed at no longer says which way it runs, until the line is followed
    /// again; a Stage 2 run toward a breadcrumb (dropped with the rest of the
    /// odometry's frame) gives way to Stage 1 of the same cycle.
    pub fn pose_unknown(&mut self, now: Stamp, events: &mut Vec<Event>) {
        self.map_lost = false;
        self.before_kidnap = None;
        self.heading_at_loss = None;
        self.ran_out_heading = None;
        self.corner_at_loss = None;
        self.corner_past_crumb = None;
        self.corner_side = None;
        self.line_ends = false;
        self.ended_at_loss = false;
        self.followed_since_kidnap = false;
        if let Phase::Stage2 { cycle, .. } | Phase::AlignCrumb { cycle, .. } = self.phase {
            self.start_stage1(cycle, now, events);
        }
    }

    /// As [`Self::pose_unknown`], with the breadcrumb map kept in its own frame for a
    /// relocalisation (`[relocalisation]`): `heading` is the pose's heading at the
    /// kidnap, the direction the line ran in the map's frame. Stage 2 waits for
    /// [`Self::pose_found`]. A second kidnap before the first is found keeps the
    /// first one's heading.
    pub fn pose_unknown_in_map(&mut self, heading: f64, now: Stamp, events: &mut Vec<Event>) {
        let kept = if self.map_lost {
            self.before_kidnap
        } else {
            self.followed_since_kidnap
                .then_some((heading, self.corner_side))
        };
        self.pose_unknown(now, events);
        self.map_lost = true;
        self.before_kidnap = kept;
    }

    /// The pose was found again in the map's frame: the line's heading and corner
    /// side at the kidnap, and the breadcrumbs, are usable again.
    pub fn pose_found(&mut self) {
        self.map_lost = false;
        if let Some((heading, corner)) = self.before_kidnap.take() {
            self.heading_at_loss = Some(heading);
            self.corner_at_loss = corner;
            self.followed_since_kidnap = true;
        }
    }

    /// The map is given up (followed too long without a relocalisation): what is
    /// recorded from now on starts a new one.
    pub fn map_given_up(&mut self) {
        self.map_lost = false;
        self.before_kidnap = None;
    }

    /// The pose is unknown in the map's frame (a kidnap not yet relocalised).
    pub fn map_unusable(&self) -> bool {
        self.map_lost
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    pub fn params(&self) -> &ControlParams {
        &self.p
    }

    /// True while the line is followed, slowed by P1 or not, but not pivoting and not
    /// in the grace window: breadcrumbs are dropped only then (with the near mask
    /// active). A robot that slowed beside an obstacle for long stretches used to drop
    /// none, and Stage 2 then had no target; a line refused as it came back in the
    /// grace window (facing back) dropped crumbs with the turned robot's heading.
    pub fn following(&self) -> bool {
        matches!(self.phase, Phase::Following)
            && self.lost_since.is_none()
            && self.avoid.is_none_or(|a| a.pivot_since.is_none())
    }

    /// When the current recovery began, if one is running.
    pub fn recovery_start(&self) -> Option<Stamp> {
        self.recovery_start
    }

    /// The tracker mode for the frame of the tick at `now`.
    pub fn mode(&self, now: Stamp) -> TrackerMode {
        match self.phase {
            Phase::Following => match self.post_relax_until {
                Some(t) if now < t => TrackerMode::PostRecoveryRelaxed,
                _ => TrackerMode::Normal,
            },
            Phase::Failed => TrackerMode::Normal,
            _ => TrackerMode::Recovery,
        }
    }

    /// One Plan phase: the behaviour and command for `cues`.
    pub fn plan(&mut self, cues: &Cues, crumbs: &mut LineMap, events: &mut Vec<Event>) -> Plan {
        let now = cues.stamp;
        let dt = self.last_tick.map_or(0.0, |t| now.secs_since(t).max(0.0));
        self.last_tick = Some(now);
        if self.phase == Phase::Failed {
            return Plan {
                command: WheelCommand::STOP,
                behaviour: Behaviour::Failed,
            };
        }
        self.start_heading.get_or_insert(cues.pose.theta);
        // A line that comes back during the grace window (or the corner manoeuvre)
        // facing back, or lying on the line already driven, is not taken up: the
        // reversal test holds for it as for a confirmation (a pivot at a worn stretch
        // on a curve turned the robot onto the curve already driven, and P2 followed
        // it back).
        let refused;
        let cues = if self.returns_reversed(cues) {
            refused = Cues {
                line: LineCue::lost(),
                ..*cues
            };
            &refused
        } else {
            cues
        };
        // The grace window's clock runs whatever else happens.
        self.track_loss(cues, events);
        if self.phase == Phase::Following && self.lost_since.is_none() {
            self.beyond_seen = false;
        } else {
            // Only where the robot faces a way the line may run on: within the reversal
            // test's limits, and at a corner once at its apex (the remembered line run
            // out) and turned toward its exit. On the way to the apex, or straight on
            // along the incoming arm, or turned past the limits, a line beyond is
            // another part of the course (at a V notch's tip its far stretch, which the
            // approach then drove across the notch to: `paper`, seed 1, 3 runs).
            let at_apex = cues.line.pursuit.is_none();
            let toward_exit = match (self.corner_at_loss, self.deviation_from_expected(cues)) {
                (Some(Side::Left), Some(dev)) => at_apex && dev >= CORNER_EXIT_MIN_RAD,
                (Some(Side::Right), Some(dev)) => at_apex && dev <= -CORNER_EXIT_MIN_RAD,
                _ => true,
            };
            self.beyond_seen |= cues.line.beyond.is_some() && toward_exit && !self.reversed(cues);
        }
        if cues.line.visible() || cues.line.pursuit.is_some() {
            self.guided_at = Some(now);
        }
        // P1 takes precedence over everything.
        if let Some(plan) = self.avoidance(cues, events) {
            return plan;
        }
        match self.phase {
            Phase::Following => self.follow(cues, crumbs, events),
            Phase::Forward { .. } => self.forward(cues, dt, events),
            Phase::TurnToForward { .. } => self.turn_to_forward(cues, events),
            Phase::Stage1 { .. } => self.stage1(cues, dt, crumbs, events),
            Phase::Stage2 { .. } => self.stage2(cues, crumbs, events),
            Phase::AlignCrumb { .. } => self.align(cues, events),
            Phase::Stabilize { .. } => self.stabilize(cues, crumbs, events),
            Phase::Failed => unreachable_stop(),
        }
    }

    fn track_loss(&mut self, cues: &Cues, events: &mut Vec<Event>) {
        if cues.line.visible() {
            if self.lost_since.take().is_some() && self.phase == Phase::Following {
                events.push(Event::GraceEnded {
                    t_s: secs(cues.stamp),
                });
            }
        } else if self.lost_since.is_none() {
            self.lost_since = Some(cues.stamp);
            if self.phase == Phase::Following && !self.acquiring() {
                self.heading_at_loss =
                    (self.followed_once && self.followed_since_kidnap).then_some(cues.pose.theta);
                self.corner_at_loss = self.corner_side;
                self.ended_at_loss = self.line_ends;
                self.corner_past_crumb = None;
                events.push(Event::GraceStarted {
                    t_s: secs(cues.stamp),
                });
            }
        }
    }

    /// How long the line has been out of view, seconds (0 while seen). With the line
    /// memory, the absence counts from when the remembered line ran out (the robot is
    /// then at its end: a corner's apex).
    fn absent_s(&self, now: Stamp) -> f64 {
        let memory = self.p.line_following.method == Follower::Memory;
        let since = self.lost_since.map_or(now, |l| match self.pursued_at {
            Some(p) if memory => l.max(p),
            _ => l,
        });
        now.secs_since(since)
    }

    // ---- P1
    fn avoidance(&mut self, cues: &Cues, events: &mut Vec<Event>) -> Option<Plan> {
        let a = &self.p.avoidance;
        let now = cues.stamp;
        let d = cues.threat.map(|t| t.distance_m);
        match self.avoid {
            None => {
                let d = d.filter(|d| *d <= a.d_warn_m)?;
                self.avoid = Some(Avoid {
                    pivot_since: None,
                    left: None,
                    clear_since: None,
                });
                events.push(Event::AvoidStarted {
                    t_s: secs(now),
                    distance_m: d,
                    pivot: d <= a.d_near_m && cues.threat.is_some_and(|t| t.may_pivot),
                });
            }
            Some(mut st) => {
                // A pivot holds at least pivot_min_s whatever the clearance: the pivot
                // itself turns the obstacle out of view.
                let pivot_holding = st
                    .pivot_since
                    .is_some_and(|since| now.secs_since(since) < a.pivot_min_s - 1e-9);
                if pivot_holding {
                    st.clear_since = None;
                } else if d.is_none_or(|d| d > a.resume_clearance_m) {
                    let since = *st.clear_since.get_or_insert(now);
                    if now.secs_since(since) >= a.release_s - 1e-9 {
                        self.avoid = None;
                        events.push(Event::AvoidEnded { t_s: secs(now) });
                        // Resume following without a derivative kick.
                        if let Some(e) = cues.line.error {
                            self.e_prev = e;
                        }
                        return None;
                    }
                } else {
                    st.clear_since = None;
                }
                self.avoid = Some(st);
            }
        }
        let mut st = self.avoid.unwrap_or(Avoid {
            pivot_since: None,
            left: None,
            clear_since: None,
        });
        let near = cues
            .threat
            .is_some_and(|t| t.may_pivot && t.distance_m <= a.d_near_m);
        let cooling = self.pivot_cooldown_until.is_some_and(|t| now < t);
        match st.pivot_since {
            None if near && !cooling => st.pivot_since = Some(now),
            Some(since) => {
                let held = now.secs_since(since);
                if held >= a.pivot_max_s {
                    st.pivot_since = None;
                    self.pivot_cooldown_until = Some(now.add_secs(a.pivot_cooldown_s));
                } else if held >= a.pivot_min_s && !near {
                    st.pivot_since = None;
                }
                if st.pivot_since.is_none() && !a.hold_side {
                    st.left = None;
                }
            }
            None => {}
        }
        let gap_left = !matches!(cues.gap_side, Some(Side::Right));
        let keep = a.hold_side || (a.pivot_keeps_side && st.pivot_since.is_some());
        let turn_left = if keep {
            *st.left.get_or_insert(gap_left)
        } else {
            gap_left
        };
        self.avoid = Some(st);
        let lim = self.p.line_following.wheel_max;
        let sign = if turn_left { 1.0 } else { -1.0 };
        Some(if st.pivot_since.is_some() {
            Plan {
                command: twist(0.0, sign * a.pivot_turn, lim),
                behaviour: Behaviour::AvoidPivot,
            }
        } else if let Some(p) = cues.line.pursuit.as_ref() {
            // With the line remembered, slow and pursue it (moved past what the
            // obstacle memory holds, `clearance.rs`): a PD term on the image centroid
            // cuts a curve, and a box inside it is where such a cut goes.
            Plan {
                command: pursuit_command(
                    &self.p.line_following,
                    &self.p.robot,
                    p,
                    a.warn_speed_scale,
                ),
                behaviour: Behaviour::AvoidWarn,
            }
        } else if a.warn_hold_without_line
            && !cues.line.visible()
            && self
                .guided_at
                .is_some_and(|t| now.secs_since(t) <= self.p.recovery.grace_s + 1e-9)
        {
            // Nothing of the line to steer by: slow, and hold the course it was followed
            // on (`warn_hold_without_line`), for the grace window: beyond it the line is
            // not just out of view, and a held course drives away from it.
            let (c, k) = (self.last_follow, a.warn_speed_scale);
            Plan {
                command: WheelCommand::new(k * c.left, k * c.right),
                behaviour: Behaviour::AvoidWarn,
            }
        } else {
            // Slow, steer toward the larger gap; keep the line's PD term while it is in
            // view, so that passing an obstacle does not throw the line away.
            let lf = &self.p.line_following;
            let v = lf.v_base * a.warn_speed_scale;
            let u_line = cues.line.error.map_or(0.0, |e| lf.kp * e);
            Plan {
                command: twist(v, sign * a.warn_turn - u_line, lim),
                behaviour: Behaviour::AvoidWarn,
            }
        })
    }

    // ---- P2 and the grace window
    /// P2 on this tick's blob, if the line is in view.
    fn pd(&mut self, cues: &Cues) -> Option<Plan> {
        let e = cues.line.error.filter(|_| cues.line.visible())?;
        let far = cues.line.source == LineSource::Far;
        let lf = &self.p.line_following;
        if !far {
            self.corner_side = cues.line.exit;
            self.line_ends = cues.line.ends_in_view;
        }
        let mut scale = if far { lf.far_speed_scale } else { 1.0 };
        if cues.line.exit.is_some() {
            scale *= lf.corner_speed_scale;
        }
        let cmd = pd_command(lf, e, self.e_prev, scale);
        self.e_prev = e;
        self.followed_once = true;
        self.followed_since_kidnap |= !far;
        self.last_seen_right = e > 0.0;
        self.last_follow = cmd;
        Some(Plan {
            command: cmd,
            behaviour: if far {
                Behaviour::FollowFar
            } else {
                Behaviour::Follow
            },
        })
    }

    /// P2 by pure pursuit on the remembered line (`method = memory`), seen or not.
    fn pursue(&mut self, cues: &Cues, p: &Pursuit) -> Plan {
        let lf = &self.p.line_following;
        let visible = cues.line.visible();
        let near = cues.line.source == LineSource::Near;
        if near {
            self.corner_side = cues.line.exit;
            self.line_ends = cues.line.ends_in_view;
        }
        let mut scale = if cues.line.source == LineSource::Far {
            lf.far_speed_scale
        } else {
            1.0
        };
        if cues.line.exit.is_some() {
            scale *= lf.corner_speed_scale;
        }
        let cmd = pursuit_command(lf, &self.p.robot, p, scale);
        if let Some(e) = cues.line.error.filter(|_| visible) {
            self.e_prev = e;
            self.last_seen_right = e > 0.0;
        }
        if visible {
            self.followed_once = true;
        }
        self.followed_since_kidnap |= near;
        self.last_follow = cmd;
        self.pursued_at = Some(cues.stamp);
        self.pursued_heading = Some(cues.pose.theta);
        Plan {
            command: cmd,
            behaviour: match (visible, cues.line.source) {
                (false, _) => Behaviour::FollowMemory,
                (true, LineSource::Far) => Behaviour::FollowFar,
                _ => Behaviour::Follow,
            },
        }
    }

    /// Before the line was first followed (`acquire_heading_limit_deg`): turn back and
    /// forth within the limit of the start heading, slowly while a candidate is in
    /// view, and hold while `acquire_frames` frames show one there; then follow.
    fn acquire(&mut self, cues: &Cues, events: &mut Vec<Event>) -> Option<Plan> {
        let r = &self.p.recovery;
        let start = self.start_heading.unwrap_or(cues.pose.theta);
        let dev = hansel_core::pose::wrap_angle(cues.pose.theta - start);
        let limit = r.acquire_heading_limit_deg.to_radians();
        let in_view = cues.line.source == LineSource::Near && cues.line.candidate;
        if in_view && dev.abs() <= limit {
            self.acquire_count += 1;
            if self.acquire_count >= r.acquire_frames {
                events.push(Event::Acquired {
                    t_s: secs(cues.stamp),
                    turned_deg: dev.to_degrees(),
                });
                // Following from this tick on (pd marks the line followed).
                self.lost_since = None;
                return None;
            }
            return Some(Plan {
                command: WheelCommand::STOP,
                behaviour: Behaviour::Acquire,
            });
        }
        self.acquire_count = 0;
        // This swing's reach: one more step each reversal (`acquire_sweep_step_deg`).
        let step = r.acquire_sweep_step_deg.to_radians();
        let swing = if step > 0.0 {
            (step * f64::from(self.acquire_swings + 1)).min(limit)
        } else {
            limit
        };
        if self.acquire_left && dev > swing {
            self.acquire_left = false;
            self.acquire_swings += 1;
        } else if !self.acquire_left && dev < -swing {
            self.acquire_left = true;
            self.acquire_swings += 1;
        }
        let fraction = if cues.line.candidate {
            r.candidate_spin_fraction
        } else {
            r.acquire_spin_fraction
        };
        Some(Plan {
            command: self.spin_command(!self.acquire_left, fraction),
            behaviour: Behaviour::Acquire,
        })
    }

    fn follow(&mut self, cues: &Cues, crumbs: &mut LineMap, events: &mut Vec<Event>) -> Plan {
        let now = cues.stamp;
        if self.acquiring() {
            if let Some(plan) = self.acquire(cues, events) {
                return plan;
            }
            self.followed_once = true;
        }
        let memory = self.p.line_following.method == Follower::Memory;
        if let Some(p) = cues.line.pursuit.filter(|_| memory) {
            return self.pursue(cues, &p);
        }
        if let Some(plan) = self.pd(cues) {
            return plan;
        }
        let absent = self.absent_s(now);
        let lf = &self.p.line_following;
        let corner = self.corner_at_loss.filter(|_| lf.corner_turn > 0.0);
        let pivot = |side: Side| {
            let s = match side {
                Side::Left => lf.corner_turn,
                Side::Right => -lf.corner_turn,
            };
            twist(0.0, s, lf.wheel_max)
        };
        // The corner manoeuvre: the line was seen to run into a corner, so its absence
        // is expected until the robot has turned there; the grace window follows it.
        // Pursuit drove the robot to the remembered line's end already.
        let advance_s = if memory { 0.0 } else { lf.corner_advance_s };
        let corner_window = corner.map_or(0.0, |_| advance_s + lf.corner_pivot_s);
        if let Some(side) = corner {
            if absent < corner_window - 1e-9 {
                let command = if absent < advance_s - 1e-9 {
                    twist(lf.v_base * lf.corner_speed_scale, 0.0, lf.wheel_max)
                } else {
                    pivot(side)
                };
                return Plan {
                    command,
                    behaviour: Behaviour::Corner,
                };
            }
        }
        if absent < corner_window + self.p.recovery.grace_s - 1e-9 {
            let command = if let Some(side) = corner {
                // Still turning toward the outgoing segment.
                pivot(side)
            } else if lf.grace_turn > 0.0 {
                let s = if self.last_seen_right {
                    -lf.grace_turn
                } else {
                    lf.grace_turn
                };
                twist(0.0, s, lf.wheel_max)
            } else {
                self.last_follow
            };
            return Plan {
                command,
                behaviour: Behaviour::Grace,
            };
        }
        // Algorithm "recovery", first call: mark lost, freeze h*, record t_start.
        events.push(Event::LineLost {
            t_s: secs(now),
            pose: cues.pose,
        });
        self.recovery_start = Some(now);
        self.searched_forward = false;
        self.returned_to_crumb = false;
        self.ran_out_heading = self.heading_where_line_ran_out();
        self.beyond_at_loss = self.beyond_seen;
        if self.p.recovery.push_pose_on_loss {
            crumbs.push(cues.pose);
        }
        let off_a_stretch = self.heading_at_loss.is_some() && self.corner_at_loss.is_none();
        if self.p.recovery.forward_search_m > 0.0 && off_a_stretch && self.beyond_at_loss {
            return self.start_forward(0, None, cues, events);
        }
        self.start_stage1(0, now, events)
    }

    /// Starts the forward search along an arc of `curvature` (1/m; `None`: the last
    /// followed command's); its Stage 1, if it ends without the line, is `cycle`.
    fn start_forward(
        &mut self,
        cycle: u32,
        curvature: Option<f64>,
        cues: &Cues,
        events: &mut Vec<Event>,
    ) -> Plan {
        let now = cues.stamp;
        // The arc the robot was following, no tighter than MAX_FORWARD_CURVATURE;
        // straight when the last command did not drive forward.
        let c = self.last_follow;
        let curvature = curvature
            .unwrap_or_else(|| {
                if 0.5 * (c.left + c.right) > 0.05 {
                    self.p.robot.curvature(&c)
                } else {
                    0.0
                }
            })
            .clamp(-MAX_FORWARD_CURVATURE, MAX_FORWARD_CURVATURE);
        self.forward_command = WheelCommand::STOP;
        self.phase = Phase::Forward {
            cycle,
            driven_m: 0.0,
            unseen_m: 0.0,
            curvature,
            count: 0,
            started: now,
        };
        events.push(Event::ForwardStarted {
            t_s: secs(now),
            curvature,
        });
        self.forward(cues, 0.0, events)
    }

    /// Where the line ran out, the heading it ran at: the robot's heading at the end
    /// of the remembered line (`method = memory`, when pursued since the loss of view),
    /// else at the loss of view.
    fn heading_where_line_ran_out(&self) -> Option<f64> {
        let memory = self.p.line_following.method == Follower::Memory;
        match (self.lost_since, self.pursued_at, self.pursued_heading) {
            (Some(lost), Some(at), Some(h)) if memory && at >= lost => Some(h),
            _ => self.heading_at_loss,
        }
    }

    /// Turning back to the heading where the line ran out, before a forward search
    /// after a corner's Stage 1 found nothing.
    fn turn_to_forward(&mut self, cues: &Cues, events: &mut Vec<Event>) -> Plan {
        let Phase::TurnToForward {
            cycle,
            started,
            heading,
            curvature,
        } = self.phase
        else {
            return unreachable_stop();
        };
        let (cmd, err) = turn_to(&self.p.recovery, &cues.pose, heading);
        if err.abs() < ALIGNED_RAD || cues.stamp.secs_since(started) >= self.p.recovery.spin_max_s {
            return self.start_forward(cycle, Some(curvature), cues, events);
        }
        Plan {
            command: cmd,
            behaviour: Behaviour::Forward,
        }
    }

    /// The forward search: drive on, counting confirmations (against the heading the
    /// line was followed at, as Stage 1 does), for `forward_search_m`. Where a part of
    /// the line is in view (the near or the far mask, beyond the worn stretch) the robot
    /// steers for it (the P term of Eq. pid, bounded), slowed; else along the arc.
    fn forward(&mut self, cues: &Cues, dt: f64, events: &mut Vec<Event>) -> Plan {
        let Phase::Forward {
            cycle,
            mut driven_m,
            mut unseen_m,
            curvature,
            count,
            started,
        } = self.phase
        else {
            return unreachable_stop();
        };
        let r = &self.p.recovery;
        let now = cues.stamp;
        let (v_last, _) = self.p.robot.twist(&self.forward_command);
        let step = v_last.max(0.0) * dt;
        driven_m += step;
        // A line beyond the worn stretch is steered for only while the robot stays
        // within `FORWARD_ARC_RAD` of the arc's heading: further round, it is another
        // part of the course (the far arm of a notch).
        let on_arc = self.ran_out_heading.is_none_or(|h| {
            let along = h + curvature * driven_m;
            hansel_core::pose::wrap_angle(cues.pose.theta - along).abs() <= FORWARD_ARC_RAD
        });
        let beyond = cues.line.beyond.filter(|_| on_arc);
        let seen = cues.line.visible() || beyond.is_some();
        unseen_m = if seen { 0.0 } else { unseen_m + step };
        let count = self.count_confirmation(count, cues);
        if count >= r.n_confirm {
            return self.reacquired(0, 0, now, events);
        }
        let v = self.p.line_following.v_base * r.forward_speed_scale;
        if driven_m >= r.forward_search_m - 1e-9
            || unseen_m >= r.forward_unseen_m - 1e-9
            || now.secs_since(started) >= self.forward_time_s()
        {
            // The line did not come back ahead: search here, where the worn stretch
            // turned, any way but back along the line driven (a Stage 2 back to a
            // crumb finds that line again, and the gap again).
            events.push(Event::ForwardEnded { t_s: secs(now) });
            self.searched_forward = true;
            return self.start_stage1(cycle, now, events);
        }
        self.phase = Phase::Forward {
            cycle,
            driven_m,
            unseen_m,
            curvature,
            count,
            started,
        };
        let lf = &self.p.line_following;
        let in_view = cues.line.error.filter(|_| cues.line.visible());
        let command = match in_view.or(beyond) {
            // Proportional only, and bounded: in recovery's relaxed masks the error
            // jumps between the near and the far mask, and a derivative kick on it
            // spun the robot.
            Some(e) => {
                let u = (lf.kp * e).clamp(-FORWARD_TURN_MAX, FORWARD_TURN_MAX);
                WheelCommand::new(v + u, v - u).clipped(lf.wheel_max)
            }
            None => {
                // Along the arc from where the line ran out, held against the
                // odometry's heading: a P1 pivot on the way (a box beside the worn
                // stretch) left the robot 40 deg off it, and the open-loop arc then
                // drove the search across the floor beside the course.
                let hold = self.ran_out_heading.map_or(0.0, |h| {
                    let along = h + curvature * driven_m;
                    hansel_core::pose::wrap_angle(along - cues.pose.theta) / FORWARD_HOLD_M
                });
                let k = (curvature + hold).clamp(-MAX_FORWARD_CURVATURE, MAX_FORWARD_CURVATURE);
                let half = 0.5 * self.p.robot.wheel_separation_m;
                WheelCommand::new(v * (1.0 - k * half), v * (1.0 + k * half)).clipped(lf.wheel_max)
            }
        };
        self.forward_command = command;
        Plan {
            command,
            behaviour: Behaviour::Forward,
        }
    }

    /// The longest a forward search runs: `FORWARD_TIME_FACTOR` times its nominal
    /// duration (`forward_search_m` at the forward speed), seconds.
    fn forward_time_s(&self) -> f64 {
        let r = &self.p.recovery;
        let v = self.p.line_following.v_base * r.forward_speed_scale;
        FORWARD_TIME_FACTOR * r.forward_search_m / (v * self.p.robot.wheel_speed_mps).max(1e-3)
    }

    fn spin_clockwise(&self) -> bool {
        match self.p.recovery.spin_direction {
            SpinDirection::LastSeen => match self.corner_at_loss {
                Some(side) => side == Side::Right,
                None => self.last_seen_right,
            },
            SpinDirection::Left => false,
        }
    }

    fn start_stage1(&mut self, cycle: u32, now: Stamp, events: &mut Vec<Event>) -> Plan {
        let clockwise = self.spin_clockwise();
        self.swept_s = 0.0;
        self.approached_s = 0.0;
        self.phase = Phase::Stage1 {
            cycle,
            spun_s: 0.0,
            count: 0,
            clockwise,
        };
        events.push(Event::Stage1Started {
            t_s: secs(now),
            cycle,
            clockwise,
        });
        Plan {
            command: self.spin_command(clockwise, self.p.recovery.spin_fraction),
            behaviour: Behaviour::Spin,
        }
    }

    fn spin_command(&self, clockwise: bool, fraction: f64) -> WheelCommand {
        let s = if clockwise { -fraction } else { fraction };
        twist(0.0, s, self.p.line_following.wheel_max)
    }

    /// Counts consecutive confirming frames; returns the new count.
    fn count_confirmation(&self, count: u32, cues: &Cues) -> u32 {
        let aligned = cues.line.confirming && !self.reversed(cues);
        // A corner ahead confirms where the robot is known to stand on its incoming
        // arm: that arm is in view along the heading, or Stage 2 has brought the robot
        // back to a crumb on the line driven (beside a sharp corner the arm can run
        // past the camera's nearest floor, with only the other arm in view). Where a
        // worn stretch hid the corner, a forward search that drove on past it saw the
        // outgoing arm cross its view obliquely from the bottom row to one side, took
        // it for a corner ahead 80 deg off the line, and ground truth called that false
        // (`gap`, 600 runs, seed 1, at b6c7839: 22 of the 27 false reacquisitions were
        // 69-82 deg off, 0.2 m beside the line).
        let on_incoming = cues.line.incoming_in_view || self.returned_to_crumb;
        let corner = cues.line.confirming_corner && on_incoming && self.faces_expected(cues);
        // Never facing against the way the crumbs there were driven (`against_course`):
        // beyond a worn stretch that hides a sharp corner, the forward search drove on
        // across the course's inside and confirmed a stretch driven metres before, facing
        // back along it (`gap`, seed 2: 16 of 34 successes facing back).
        let against = self.p.recovery.reject_reversed && cues.line.against_course;
        if (aligned || corner) && !against && !self.back_on_driven_line(cues) {
            count + 1
        } else {
            0
        }
    }

    /// With `reject_reversed`, before any Stage 2 of this recovery: the line in view is
    /// the line already driven (the course goes on ahead of it). After a Stage 2 the
    /// robot is back on the line driven, and that is what it confirms.
    fn back_on_driven_line(&self, cues: &Cues) -> bool {
        self.p.recovery.reject_reversed && !self.returned_to_crumb && cues.line.on_driven_line
    }

    /// The robot faces within `reacquire_heading_limit_deg` of the heading the line is
    /// expected to run (never a corner's wider limit): a corner ahead is a confirmation
    /// only where the robot faces its incoming segment, the way the line was followed.
    /// Without an expected heading nothing vouches for that.
    fn faces_expected(&self, cues: &Cues) -> bool {
        let limit = self.p.recovery.reacquire_heading_limit_deg.to_radians();
        self.deviation_from_expected(cues)
            .is_some_and(|dev| dev.abs() <= limit)
    }

    /// The robot's heading less the heading the line is expected to run (positive:
    /// turned left of it), radians, when one is known.
    fn deviation_from_expected(&self, cues: &Cues) -> Option<f64> {
        self.heading_at_loss
            .map(|expected| hansel_core::pose::wrap_angle(cues.pose.theta - expected))
    }

    /// The line is in view again (or remembered ahead: the memory takes in what is in
    /// view) while following has lost it, with the robot turned past the reversal
    /// test's limits from where the line ran out: the heading at the end of the
    /// remembered line (`method = memory`, when pursued since the loss of view), else
    /// the heading at the loss of view. While the memory is pursued the reference is
    /// the last tick's heading, so only a line taken up after a turn is refused.
    fn returns_reversed(&self, cues: &Cues) -> bool {
        if self.lost_since.is_none() {
            return false;
        }
        let guided = cues.line.visible() || cues.line.pursuit.is_some();
        if self.phase != Phase::Following || self.acquiring() || !guided {
            return false;
        }
        let reference = self.heading_where_line_ran_out();
        (self.p.recovery.reject_reversed && cues.line.on_driven_line)
            || reference.is_some_and(|h| {
                self.turned_past_limits(hansel_core::pose::wrap_angle(cues.pose.theta - h))
            })
    }

    /// True when `reject_reversed` is on and the robot does not face the way the line
    /// is expected to run: more than `reacquire_heading_limit_deg` from the heading the
    /// line was last followed at, except toward the side of a corner seen before the
    /// loss, where the outgoing segment may be up to `reversal_limit_deg` round.
    fn reversed(&self, cues: &Cues) -> bool {
        self.deviation_from_expected(cues)
            .is_some_and(|dev| self.turned_past_limits(dev))
    }

    /// This recovery searches where the line is worn, not hidden, before any Stage 2:
    /// the line ran out in view off a stretch (`ended_at_loss`), or a corner's outgoing
    /// arm showed only beyond the near field, or a forward search has driven on (a
    /// visual loss takes the whole line at once, and shows nothing beyond). The course
    /// may turn there by as much as a corner does, either way, hidden in the worn
    /// stretch, and its continuation may lie off to the side, too far to confirm.
    fn worn_here(&self) -> bool {
        (self.searching_on() && self.ran_out_in_view()) || self.turn_hidden()
    }

    /// `worn_here` off a stretch, or once a forward search has driven on: the course
    /// may turn there either way by as much as a corner does (`forward_turn_limit_deg`).
    /// A corner's own recovery keeps the corner's limits: the turn is the one seen.
    fn turn_hidden(&self) -> bool {
        let off_stretch = self.corner_at_loss.is_none() && self.ended_at_loss;
        (self.searching_on() && off_stretch)
            || self.searched_forward
            || matches!(self.phase, Phase::Forward { .. })
    }

    /// Recovering where the line was lost, before any Stage 2 brought the robot back
    /// to the line driven.
    fn searching_on(&self) -> bool {
        !self.returned_to_crumb && self.phase != Phase::Following
    }

    /// At this recovery's loss the line ran out in view: off a stretch, its near blob
    /// ended inside the near field; at a corner, a line showed beyond it.
    fn ran_out_in_view(&self) -> bool {
        match self.corner_at_loss {
            Some(_) => self.beyond_at_loss,
            None => self.ended_at_loss,
        }
    }

    /// The reversal test's limits on `dev`, the heading less the expected one.
    fn turned_past_limits(&self, dev: f64) -> bool {
        let r = &self.p.recovery;
        if !r.reject_reversed {
            return false;
        }
        let straight = r.reacquire_heading_limit_deg.to_radians();
        let corner = r
            .reversal_limit_deg
            .max(r.reacquire_heading_limit_deg)
            .to_radians();
        let (left, right) = match self.corner_at_loss.or(self.corner_past_crumb) {
            _ if self.turn_hidden() => {
                let turned = r.forward_turn_limit_deg.to_radians();
                (turned, turned)
            }
            Some(Side::Left) => (corner, straight),
            Some(Side::Right) => (straight, corner),
            None => (straight, straight),
        };
        dev > left || dev < -right
    }

    fn reacquired(&mut self, cycle: u32, stage: u8, now: Stamp, events: &mut Vec<Event>) -> Plan {
        events.push(Event::Reacquired {
            t_s: secs(now),
            cycle,
            stage,
        });
        self.phase = Phase::Stabilize {
            until: now.add_secs(self.p.recovery.stabilize_s),
            cycle,
        };
        Plan {
            command: WheelCommand::STOP,
            behaviour: Behaviour::Stabilize,
        }
    }

    fn stage1(
        &mut self,
        cues: &Cues,
        dt: f64,
        crumbs: &mut LineMap,
        events: &mut Vec<Event>,
    ) -> Plan {
        let Phase::Stage1 {
            cycle,
            mut spun_s,
            count,
            clockwise,
        } = self.phase
        else {
            return unreachable_stop();
        };
        let r = &self.p.recovery;
        let now = cues.stamp;
        let count = self.count_confirmation(count, cues);
        if count >= r.n_confirm {
            return self.reacquired(cycle, 1, now, events);
        }
        // The sweep: in the first Stage 1 after a loss off a straight or curved
        // stretch, turn back and forth within `sweep_deg` of the heading the line was
        // followed at, for `sweep_s`, before the full spin: the line is most likely
        // there (a worn stretch, a passing shadow), and a full turn away from it costs
        // a whole revolution to come back. Sweeping ticks do not count against T_spin.
        let mut clockwise = clockwise;
        let sweeping = match self.deviation_from_expected(cues) {
            Some(dev)
                if cycle == 0
                    && r.sweep_deg > 0.0
                    && self.corner_at_loss.is_none()
                    && !self.searched_forward
                    && self.swept_s < r.sweep_s - 1e-9 =>
            {
                if dev > r.sweep_deg.to_radians() {
                    clockwise = true;
                } else if dev < -r.sweep_deg.to_radians() {
                    clockwise = false;
                }
                true
            }
            _ => false,
        };
        let turn = |spun_s: &mut f64, swept_s: &mut f64| {
            if sweeping {
                *swept_s += dt;
            } else {
                *spun_s += dt;
            }
        };
        // The approach (`approach_max_m`; `approach_after_forward` where the line is
        // worn, `worn_here`), toward a line that faces the expected way. Its time counts
        // against T_spin, so an approach cannot run on; where the line is worn it has
        // the forward search's time of its own (the continuation may lie off to the
        // side, up to `forward_search_m` away, and a spin that found it has used its
        // time; T_spin drove an approach 0.3 m of such a metre).
        let worn = r.approach_after_forward && self.worn_here();
        let approach_time_left = !worn || self.approached_s < self.forward_time_s() - 1e-9;
        let approaching =
            (r.approach_max_m > 0.0 || worn) && approach_time_left && !self.reversed(cues);
        let reach = r.approach_reach_m(worn);
        let approach = cues
            .line
            .approach
            .filter(|p| approaching && p[0].hypot(p[1]) <= reach);
        let far_approach = cues
            .line
            .error
            .filter(|_| approaching && cues.line.source == LineSource::Far)
            .or(cues.line.beyond.filter(|_| approaching && worn));
        // An approach also ends the sweep: the robot has left where the line ran out,
        // and sweeping back round that heading turned it away from the line it drove to.
        let sweep_s = r.sweep_s;
        let mut approach_clock = |spun_s: &mut f64| {
            self.swept_s = sweep_s;
            if worn {
                self.approached_s += dt;
            } else {
                *spun_s += dt;
            }
        };
        let (command, behaviour) = if count > 0 && r.hold_on_candidate {
            (WheelCommand::STOP, Behaviour::Confirming)
        } else if let Some([x, y]) = approach {
            // Toward the line's nearest point in view, steered by the view alone; the
            // spin beside it then turns the way the line runs on ahead (spinning the
            // other way faced it only a whole turn later, or faced it backward).
            approach_clock(&mut spun_s);
            if let Some(left) = cues.line.runs_left {
                clockwise = !left;
            }
            let (cmd, _) = drive_to(r, &Pose2::IDENTITY, &Pose2::new(x, y, 0.0));
            (cmd, Behaviour::Approach)
        } else if let Some(e) = far_approach {
            // Only the far field shows it: steer on it as P2 does on the far mask,
            // until the near field holds it.
            approach_clock(&mut spun_s);
            let lf = &self.p.line_following;
            let cmd = pd_command(lf, e, self.e_prev, lf.far_speed_scale);
            self.e_prev = e;
            (cmd, Behaviour::Approach)
        } else if cues.line.candidate && r.hold_on_candidate && !self.reversed(cues) {
            turn(&mut spun_s, &mut self.swept_s);
            (
                self.spin_command(clockwise, r.candidate_spin_fraction),
                Behaviour::Spin,
            )
        } else {
            turn(&mut spun_s, &mut self.swept_s);
            (
                self.spin_command(clockwise, r.spin_fraction),
                Behaviour::Spin,
            )
        };
        let naive = r.strategy == RecoveryStrategy::Naive;
        if !naive && spun_s >= r.spin_max_s - 1e-9 {
            events.push(Event::Stage1Timeout {
                t_s: secs(now),
                cycle,
            });
            return self.after_failed_attempt(cycle, cues, crumbs, events);
        }
        self.phase = Phase::Stage1 {
            cycle,
            spun_s,
            count,
            clockwise,
        };
        Plan { command, behaviour }
    }

    /// An attempt (a Stage 1, or a stabilisation that lost the line) failed.
    fn after_failed_attempt(
        &mut self,
        cycle: u32,
        cues: &Cues,
        crumbs: &mut LineMap,
        events: &mut Vec<Event>,
    ) -> Plan {
        let now = cues.stamp;
        let attempts = cycle + 1;
        if attempts >= self.p.recovery.n_max {
            self.phase = Phase::Failed;
            events.push(Event::RecoveryFailed {
                t_s: secs(now),
                reason: FailReason::BudgetExhausted,
            });
            return Plan {
                command: WheelCommand::STOP,
                behaviour: Behaviour::Failed,
            };
        }
        // A corner's Stage 1 found nothing where the line ran out: it may have been the
        // start of a worn stretch on a curve (its end looks like a corner's). Search
        // forward from there, before driving back to the line already driven. So too
        // off a stretch where the line ran out in view with nothing seen beyond (a
        // worn stretch that hides a corner: its continuation lies off to the side).
        let forward_after_empty = self.p.recovery.forward_search_m > 0.0
            && self.ran_out_in_view()
            && cycle == 0
            && !self.searched_forward
            && !self.returned_to_crumb;
        if let Some(heading) = self.ran_out_heading.filter(|_| forward_after_empty) {
            // The last command there was the corner manoeuvre's; the crumbs tell how the
            // line itself curved. The search and its Stage 1 stay in this cycle: they
            // search on where the line ran out and are not the paper's return to a
            // crumb (spending a cycle on them left one Stage 2 where two had recovered:
            // `gap`, seed 1001, 81 of 89 against 85).
            let curvature = crumbs
                .recent_curvature(FORWARD_CURVATURE_OVER_M)
                .unwrap_or(0.0);
            self.phase = Phase::TurnToForward {
                cycle,
                started: now,
                heading,
                curvature,
            };
            return self.turn_to_forward(cues, events);
        }
        let target = crumbs
            .nearest_beyond(&cues.pose, self.p.recovery.crumb_min_distance_m)
            .filter(|_| !self.map_unusable());
        match target {
            Some((_, target)) => {
                // Back on the line driven, the course's way is the crumb's again.
                self.searched_forward = false;
                self.returned_to_crumb = true;
                events.push(Event::Stage2Started {
                    t_s: secs(now),
                    cycle,
                    target,
                    distance_m: target.distance_to(&cues.pose),
                });
                self.phase = Phase::Stage2 {
                    cycle,
                    started: now,
                    target,
                    count: 0,
                };
                self.stage2(cues, crumbs, events)
            }
            None => {
                events.push(Event::Stage2NoTarget {
                    t_s: secs(now),
                    cycle,
                });
                self.start_stage1(attempts, now, events)
            }
        }
    }

    fn stage2(&mut self, cues: &Cues, _crumbs: &mut LineMap, events: &mut Vec<Event>) -> Plan {
        let Phase::Stage2 {
            cycle,
            started,
            target,
            count,
        } = self.phase
        else {
            return unreachable_stop();
        };
        let r = &self.p.recovery;
        let now = cues.stamp;
        let count = if r.confirm_during_navigation {
            self.count_confirmation(count, cues)
        } else {
            0
        };
        if count >= r.n_confirm {
            return self.reacquired(cycle, 2, now, events);
        }
        if now.secs_since(started) >= r.step_timeout_s - 1e-9 {
            events.push(Event::Stage2Timeout {
                t_s: secs(now),
                cycle,
            });
            return self.after_arrival(cycle, target, now, events);
        }
        let (cmd, d) = drive_to(r, &cues.pose, &target);
        if d <= r.arrive_m {
            events.push(Event::Stage2Arrived {
                t_s: secs(now),
                cycle,
            });
            return self.after_arrival(cycle, target, now, events);
        }
        self.phase = Phase::Stage2 {
            cycle,
            started,
            target,
            count,
        };
        // Hold still while frames confirm, as in Stage 1.
        if count > 0 {
            return Plan {
                command: WheelCommand::STOP,
                behaviour: Behaviour::Confirming,
            };
        }
        Plan {
            command: cmd,
            behaviour: Behaviour::Navigate,
        }
    }

    fn after_arrival(
        &mut self,
        cycle: u32,
        target: Pose2,
        now: Stamp,
        events: &mut Vec<Event>,
    ) -> Plan {
        // At the crumb the line runs the crumb's way: that is what a reacquisition
        // must face from now on. A corner seen before the loss is still ahead of the
        // crumb (the crumbs lie on the stretch followed up to it), so its side keeps
        // the wider limit of the reversal test: the outgoing segment is what the
        // spin must accept (the spin's direction forgets it, as the paper's does).
        self.heading_at_loss = Some(target.theta);
        self.corner_past_crumb = self.corner_at_loss.or(self.corner_past_crumb);
        self.corner_at_loss = None;
        if self.p.recovery.align_to_crumb_heading {
            self.phase = Phase::AlignCrumb {
                cycle,
                started: now,
                heading: target.theta,
            };
            return Plan {
                command: WheelCommand::STOP,
                behaviour: Behaviour::AlignCrumb,
            };
        }
        self.start_stage1(cycle + 1, now, events)
    }

    fn align(&mut self, cues: &Cues, events: &mut Vec<Event>) -> Plan {
        let Phase::AlignCrumb {
            cycle,
            started,
            heading,
        } = self.phase
        else {
            return unreachable_stop();
        };
        let now = cues.stamp;
        let (cmd, err) = turn_to(&self.p.recovery, &cues.pose, heading);
        // Done when facing the crumb's heading, or after one spin budget of turning.
        if err.abs() < ALIGNED_RAD || now.secs_since(started) >= self.p.recovery.spin_max_s {
            return self.start_stage1(cycle + 1, now, events);
        }
        Plan {
            command: cmd,
            behaviour: Behaviour::AlignCrumb,
        }
    }

    fn stabilize(&mut self, cues: &Cues, crumbs: &mut LineMap, events: &mut Vec<Event>) -> Plan {
        let Phase::Stabilize { until, cycle } = self.phase else {
            return unreachable_stop();
        };
        let now = cues.stamp;
        if now < until {
            return Plan {
                command: WheelCommand::STOP,
                behaviour: Behaviour::Stabilize,
            };
        }
        if cues.line.visible() {
            events.push(Event::Recovered { t_s: secs(now) });
            self.phase = Phase::Following;
            self.recovery_start = None;
            self.lost_since = None;
            self.post_relax_until = Some(now.add_secs(self.p.recovery.post_relax_s));
            self.e_prev = cues.line.error.unwrap_or(0.0);
            self.corner_side = None;
            self.line_ends = false;
            self.ended_at_loss = false;
            self.corner_at_loss = None;
            self.corner_past_crumb = None;
            // This tick already follows.
            return self.pd(cues).unwrap_or(Plan {
                command: WheelCommand::STOP,
                behaviour: Behaviour::Follow,
            });
        }
        events.push(Event::StabilizeLost { t_s: secs(now) });
        // Algorithm "recovery": a failed Stabilize falls through to the budget check
        // and then to Stage 2, like a Stage 1 that ran out of time. The naive baseline
        // has no budget: it just searches again.
        if self.p.recovery.strategy == RecoveryStrategy::Naive {
            return self.start_stage1(cycle, now, events);
        }
        self.after_failed_attempt(cycle, cues, crumbs, events)
    }
}

fn unreachable_stop() -> Plan {
    Plan {
        command: WheelCommand::STOP,
        behaviour: Behaviour::SafeStop,
    }
}
