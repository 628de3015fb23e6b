//! `ControlParams`: every constant of the controller, one struct loaded from TOML, with
//! the built-in profiles `paper`, `tuned` and `naive` (`profiles/*.toml`, embedded).
//!
//! Every field of the paper's Table "params" is here under the paper's name. Where the
//! paper is silent the `paper` profile makes a documented choice (each such field's doc
//! says "unstated"), and `tuned` changes only what a campaign justified (its file says
//! why for each value). Perception and odometry parameters are nested tables.

use hansel_core::{Intrinsics, RobotParams};
use hansel_odometry::VoParams;
use hansel_perception::params::{pixel_scale, scaled_px};
use hansel_perception::PerceptionParams;
use serde::{Deserialize, Serialize};

use crate::ControlError;

/// How P2 steers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Follower {
    /// The paper's: Eq. (pid) on the followed blob's image centroid.
    #[default]
    Centroid,
    /// hansel's: pure pursuit along the remembered line (`line_memory.rs`), which
    /// steers the axle along the line, also where the camera no longer sees it.
    Memory,
}

/// P2 line following: Eq. (pid), Eq. (speed_scaling), Eq. (wheel_cmd).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LineFollowingParams {
    /// K_p of Eq. (pid) (paper 0.9).
    pub kp: f64,
    /// K_d of Eq. (pid) (paper 0.1).
    pub kd: f64,
    /// Delta t of Eq. (pid) in seconds (paper 0.05, the control period).
    pub dt_s: f64,
    /// v_base of Eq. (speed_scaling), as a wheel-command fraction (unstated; the
    /// reference's 0.5, i.e. 0.25 m/s).
    pub v_base: f64,
    /// v_min of Eq. (speed_scaling) (unstated; reference 0.3).
    pub v_min: f64,
    /// beta of Eq. (speed_scaling) (unstated; reference 0.6).
    pub beta: f64,
    /// Wheel commands are clipped to +-this (the hardware limit, 1.0).
    pub wheel_max: f64,
    /// Speed scale when only the far-field mask holds the line (paper 0.65).
    pub far_speed_scale: f64,
    /// What the robot does in the grace window (unstated by the paper; 0): 0 keeps the
    /// last line-following command; a positive value turns in place at this wheel
    /// fraction toward the side the line was last seen on. Turning helps at sharp
    /// corners but turns the robot off a straight line hidden by a brief dropout
    /// (0.35 turned it 100 deg in the 0.6 s window), so it is off until tuned. A sharp corner leaves the
    /// near field that way, and turning finds the outgoing segment before the window
    /// ends instead of driving on into the floor.
    pub grace_turn: f64,
    /// Far-field continuity gate (unstated by the paper; 12 px): after near-field
    /// following, the far blob is used only if the last near blob's top row was within
    /// this many pixels of the near field's top (row h/2), i.e. the line ran on into
    /// the far field. Otherwise the line ended in the near field (a sharp corner) and a
    /// far blob is another segment of the course, so it is treated as no line (grace).
    /// `inf` is the paper's literal fallback (any far blob once the near one is gone).
    pub far_needs_continuation_px: f64,
    /// Grace-window pivot at a corner (unstated by the paper; 0.35): when the last near
    /// blob ended inside the near field (a corner ahead, see `far_needs_continuation_px`)
    /// and the line then leaves the view, the outgoing segment lies beside the camera's
    /// 58 deg view on the side the blob left the image (up to 127 deg of turn on these
    /// courses). The grace window then turns in place toward that side at this wheel
    /// fraction instead of keeping the last command; a straight line hidden by a dropout
    /// (its blob ran on to the far field) keeps the last command as before. 0: off.
    pub corner_turn: f64,
    /// v_k scale while the near blob shows a corner ahead (unstated: 1.0). 0.6 with the
    /// centroid's e_k still cut `arrows`' 90 deg corners by 0.15 m (150 s, office).
    pub corner_speed_scale: f64,
    /// When a corner's blob leaves the view (its apex then lies about 0.24 m ahead of
    /// the axle, under the camera's nearest visible row), drive straight on at
    /// `v_base * corner_speed_scale` this long before the corner pivot (unstated).
    pub corner_advance_s: f64,
    /// Longest corner pivot before the grace window starts (unstated): 150 deg at
    /// `corner_turn` 0.35 (2.9 rad/s) takes 0.9 s.
    pub corner_pivot_s: f64,
    /// While a corner is ahead, steer on the incoming segment (the blob's edge away
    /// from the exit side, less half the line's width) instead of the blob's centroid,
    /// which the outgoing segment pulls toward the inside of the turn: the robot then
    /// cuts 90 deg corners by 0.13 m and meets the boxes placed beside them (unstated
    /// for corners, so on in both profiles: true). On `arrows` (office) with the
    /// centroid, the box beside the (2.4, 0) corner came within the predicted path,
    /// P1 pivoted the robot off the course and it followed the far field across to the
    /// V notch (max tracking error 0.62 m, 60 s and 150 s); with it, max 0.12 m.
    pub corner_steer_incoming: bool,
    /// How P2 steers (paper: `centroid`, Eq. pid).
    pub method: Follower,
    /// `memory`: pure pursuit's look-ahead distance, metres.
    pub lookahead_m: f64,
    /// `memory`: how long a seen line point is remembered, seconds.
    pub memory_s: f64,
    /// `memory`: the speed is divided by (1 + this x |curvature|): on a 0.25 m radius
    /// curve with 0.4 m, by 2.6 (metres).
    pub curve_slowdown_m: f64,
    /// `memory`: the end of the remembered line counts as reached within this of the
    /// axle, metres.
    pub end_arrive_m: f64,
    /// `memory`: register the remembered line to each frame's fresh line points before
    /// adding them (`LineMemory::register`): the rigid motion that best maps the
    /// remembered points in view onto what the camera sees now is applied to the whole
    /// memory, so the odometry's drift since a point was seen no longer moves it.
    /// Without it the wheels' gain error (3 %, which the follower's steady turn command
    /// offsets) rotates the memory, and the robot follows 1.5-2 cm beside the line on
    /// a straight while the image shows it off (random seeds 1001 pair 38, 7007 pair
    /// 8: into a box 8 cm from the line). false: the points as the odometry placed them.
    pub register_memory: bool,
}

impl Default for LineFollowingParams {
    fn default() -> Self {
        LineFollowingParams {
            kp: 0.9,
            kd: 0.1,
            dt_s: 0.05,
            v_base: 0.5,
            v_min: 0.3,
            beta: 0.6,
            wheel_max: 1.0,
            far_speed_scale: 0.65,
            grace_turn: 0.0,
            far_needs_continuation_px: 12.0,
            corner_turn: 0.35,
            corner_speed_scale: 1.0,
            corner_advance_s: 0.6,
            corner_pivot_s: 0.9,
            corner_steer_incoming: true,
            method: Follower::Centroid,
            lookahead_m: 0.3,
            memory_s: 3.0,
            curve_slowdown_m: 0.4,
            end_arrive_m: 0.03,
            register_memory: false,
        }
    }
}

/// P1 obstacle avoidance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AvoidanceParams {
    /// d_warn: within this, slow and steer toward the larger depth gap (paper 1.40 m).
    pub d_warn_m: f64,
    /// d_near: within this, a bounded pivot in place (paper 0.75 m).
    pub d_near_m: f64,
    /// Line tracking resumes when the clearance exceeds this (paper 1.65 m).
    pub resume_clearance_m: f64,
    /// Least and greatest pivot hold (paper 1.0 s and the 3.0 s hard timeout).
    pub pivot_min_s: f64,
    pub pivot_max_s: f64,
    /// Speed scale of the warn zone (unstated: 0.5).
    pub warn_speed_scale: f64,
    /// Steering bias toward the larger gap in the warn zone, wheel fraction (unstated: 0.15).
    pub warn_turn: f64,
    /// Pivot rate, wheel fraction (unstated: 0.35).
    pub pivot_turn: f64,
    /// An obstacle is a threat only if it comes within this of the robot's predicted
    /// path (the last command's arc, either side of the 0.14 m wide footprint), metres
    /// (unstated: 0.0). The paper triggers on anything in its half-width corridor; an
    /// object beside the path is not in the way, and with the course boxes 0.29 m from
    /// the line any margin here made the robot pivot away from a line it was following.
    pub threat_clearance_m: f64,
    /// While a near blob is followed, an obstacle is a threat only if it also reaches
    /// the line's own path (the blob's floor line, extended), not only the arc of the
    /// last command (false: the paper's test, the command's path alone).
    pub path_along_line: bool,
    /// After a pivot's hard timeout, no new pivot for this long (unstated: 1.0 s), so
    /// that the warn behaviour can make progress instead of pivoting forever.
    pub pivot_cooldown_s: f64,
    /// Avoidance ends once the clearance has stayed above `resume_clearance_m` this
    /// long (unstated: 0.3 s): a detection that flickers for a frame must not toggle it.
    pub release_s: f64,
    /// Keep the side chosen when avoidance starts (toward the larger gap then) until it
    /// ends (false: the paper's reading, the larger gap of every frame). Pivoting turns
    /// the gaps round with it: beside a box the larger gap flipped side every 0.15 s and
    /// the robot pivoted back and forth in place until the pivot's timeout.
    pub hold_side: bool,
    /// Keep each pivot's side, chosen toward the larger gap when the pivot starts,
    /// until that pivot ends (false: the paper's reading). Narrower than `hold_side`:
    /// the next pivot chooses again. Without it a pivot beside a box turned the gaps
    /// round every few frames and dithered in place for its whole pivot_min_s.
    pub pivot_keeps_side: bool,
    /// Pass obstacles beside the followed line with this much clearance beyond the
    /// footprint, by moving the followed path sideways, and leave P1 quiet while that
    /// path is clear (`clearance.rs`), metres (0: off, the paper). Needs the line
    /// memory (`line_following.method = "memory"`) and the obstacle memory
    /// (`safety.obstacle_memory_s`). Measured on random pairs, not better yet on the
    /// whole than without (docs/results.md, "Work in progress").
    pub pass_clearance_m: f64,
    /// The farthest the path may move off the line to pass, metres (0.06: the line
    /// stays in the near field's view).
    pub pass_max_shift_m: f64,
    /// In the warn zone with neither the line in view nor a remembered line ahead, for
    /// at most the grace window, hold the last followed command at `warn_speed_scale`
    /// instead of steering toward the larger gap (false: the paper's steer). Blind, the
    /// gap's steer throws the line away: where the remembered line ended before a
    /// corner, a far wall's warn turned the robot 18 deg off the incoming segment into
    /// a cone beside it (random 5005 pair 46). Unbounded, the hold drove a robot that a
    /// pivot had turned off the line 1.1 m away from it for 13 s (1001 run 115). The
    /// pivot within d_near is unchanged.
    pub warn_hold_without_line: bool,
    /// Where the followed line ends ahead (the near blob ends inside the near field: a
    /// corner or a worn stretch; or only the remembered line is left), an obstacle is a
    /// threat only if it comes within the footprint's reach (half its diagonal) of the
    /// remembered line's points (false: the paper's test alone). Beyond the line's end
    /// the robot turns or searches, and the obstacle is judged again from where it
    /// does: a box 0.2 m past a sharp corner, straight on along the incoming segment,
    /// made P1 pivot away from the corner, and the pivot's side flipped with the
    /// larger gap every few frames until the line was lost (random 9811, pairs 004,
    /// 011, 017, fault-free).
    pub path_to_line_end: bool,
}

impl Default for AvoidanceParams {
    fn default() -> Self {
        AvoidanceParams {
            d_warn_m: 1.40,
            d_near_m: 0.75,
            resume_clearance_m: 1.65,
            pivot_min_s: 1.0,
            pivot_max_s: 3.0,
            warn_speed_scale: 0.5,
            warn_turn: 0.15,
            pivot_turn: 0.35,
            threat_clearance_m: 0.0,
            path_along_line: false,
            pivot_cooldown_s: 1.0,
            release_s: 0.3,
            hold_side: false,
            pivot_keeps_side: false,
            pass_clearance_m: 0.0,
            pass_max_shift_m: 0.06,
            warn_hold_without_line: false,
            path_to_line_end: false,
        }
    }
}

/// Which recovery P3 runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecoveryStrategy {
    /// The paper's Algorithm "recovery": spin and search, then breadcrumbs, N_max cycles.
    TwoStage,
    /// The usual ROS line-follower: spin toward where the line was last seen until it
    /// shows again; no breadcrumbs, no budget.
    Naive,
}

/// Which way Stage 1 turns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpinDirection {
    /// Toward the side of the image the line was last seen on.
    LastSeen,
    /// Always counter-clockwise.
    Left,
}

/// P3 two-stage recovery (Algorithm "recovery").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecoveryParams {
    pub strategy: RecoveryStrategy,
    /// Grace window: the line cues must stay absent this long (paper 0.6 s).
    pub grace_s: f64,
    /// T_spin: longest spin-and-search (paper 2.0 s). Ticks spent holding for a
    /// candidate do not count.
    pub spin_max_s: f64,
    /// Spin rate as a wheel fraction (paper's "angular fraction" 0.65).
    pub spin_fraction: f64,
    /// N_confirm consecutive confirming frames (paper 5).
    pub n_confirm: u32,
    /// Stabilisation hold after a confirmation (paper 0.6 s).
    pub stabilize_s: f64,
    /// Relaxed thresholds after the hold (paper 0.8 s).
    pub post_relax_s: f64,
    /// N_max spin-navigate cycles (paper 3).
    pub n_max: u32,
    /// T_step: longest drive to one breadcrumb (paper 8.0 s).
    pub step_timeout_s: f64,
    /// Stage 2 goes to the nearest crumb farther than this (paper 0.10 m).
    pub crumb_min_distance_m: f64,
    /// K_{p,theta} and K_{p,d} of Eq. (nav) (unstated: 0.8 per rad and 1.5 per m).
    pub kp_theta: f64,
    pub kp_d: f64,
    /// Largest turn and forward commands of Stage 2, wheel fractions (unstated).
    pub nav_turn_max: f64,
    pub nav_speed_max: f64,
    /// Stage 2 turns in place while the target bearing is off by more than this (deg).
    pub nav_align_deg: f64,
    /// Arrived within this distance of the crumb (unstated: 0.05 m).
    pub arrive_m: f64,
    pub spin_direction: SpinDirection,
    /// Spin rules that let the confirmation happen (see `recovery.rs`): slow to
    /// `candidate_spin_fraction` while any relaxed near blob of at least
    /// `candidate_area_px` is in view, and stop while frames confirm.
    pub hold_on_candidate: bool,
    pub candidate_area_px: u32,
    pub candidate_spin_fraction: f64,
    /// The first Stage 1 after a loss off a straight or curved stretch first sweeps
    /// within this angle of the heading the line was followed at (0 = off, the
    /// paper's spin), for at most `sweep_s` seconds, not counted against T_spin.
    pub sweep_deg: f64,
    pub sweep_s: f64,
    /// Count confirmations while driving to a breadcrumb (the paper only spins).
    pub confirm_during_navigation: bool,
    /// On arrival, turn to the crumb's heading (the line's direction there) first.
    pub align_to_crumb_heading: bool,
    /// Push the VO pose onto the breadcrumb map when loss is declared (Algorithm
    /// "recovery", line 3).
    pub push_pose_on_loss: bool,
    /// Refuse confirmations while the VO heading is more than `reversal_limit_deg` from
    /// the heading the line was last followed at: the robot would follow the line
    /// backwards. 150 deg keeps the outgoing branch of the courses' sharpest corners
    /// (about 127 deg of turn) and refuses the way back (180 deg).
    pub reject_reversed: bool,
    pub reversal_limit_deg: f64,
    /// The confirmation test also needs the near blob's line to run within this angle
    /// of the heading on the floor (perception's `floor_line`): ground truth calls a confirmation
    /// across the line (more than 60 deg) false. 90 = off, the paper's test.
    pub confirm_max_line_angle_deg: f64,
    /// ... and that line, fitted on the floor through the blob's rows, must pass within
    /// this distance of the robot (perception's `floor_line`): ground truth calls a confirmation
    /// more than 0.25 m from the line false, and a spin 0.3 m beside the line sees it
    /// well. 10 m = off, the paper's test.
    pub confirm_max_line_offset_m: f64,
    /// A frame whose near blob is a corner just ahead of a line that runs from under
    /// the robot (it ends inside the near field, leaves the image by one side, reaches
    /// the image's bottom row, and its nearest point lies within
    /// `confirm_max_line_offset_m` of the axis) passes the alignment test, where the
    /// robot faces within `reacquire_heading_limit_deg` of the expected heading (never
    /// through a corner's wider limit). The two arms of a corner's blob cut the
    /// centroid row far wider than one line (52-71 deg read), so a Stage 2 arrival at a
    /// crumb 0.3-0.4 m before a sharp corner, facing the course's way, refused the line
    /// it stood on and spent the budget (built-in triangle office, random 1001 pair 26).
    pub confirm_corner_ahead: bool,
    /// At the start, before the line was ever followed, search for it by turning within
    /// this of the start heading (the robot starts aligned with the line, so that is
    /// the course's way), and follow it once a candidate is in view there for
    /// `acquire_frames` frames; no loss is declared and no budget spent meanwhile. 0 =
    /// off (the paper: the grace window and Algorithm "recovery" from the first frame).
    pub acquire_heading_limit_deg: f64,
    pub acquire_frames: u32,
    /// The start search swings out from the start heading by this much more at each
    /// reversal (left first), up to `acquire_heading_limit_deg` (degrees; 0: straight to
    /// the limit one way, then the other). The line is most likely near the heading
    /// the robot starts at, and a short swing finds it with the least turn: a search
    /// that went 100 deg left first swung a front corner into a box beside the start
    /// (before anything beside the robot can have been seen) while the line lay 10
    /// deg to the right.
    pub acquire_sweep_step_deg: f64,
    /// The start search's turn rate while no candidate is in view, a wheel fraction.
    /// Nothing presses at the start, and a candidate seen mid-turn is held from a
    /// stop that the motors' lag overshoots by about the turn rate times (tick + lag):
    /// at 0.4 (190 deg/s) 20-25 deg, enough to swing a front corner into a box
    /// 0.1 m beside a tight curve; at 0.2 about half.
    pub acquire_spin_fraction: f64,
    /// With `reject_reversed`: without a corner seen before the loss, a confirmation
    /// must face within this of the heading the line was last followed at (after a
    /// Stage 2 arrival, of the crumb's heading). Ground truth calls a reacquisition
    /// more than 60 deg off the line's direction false. Toward the side of a corner
    /// seen before the loss, `reversal_limit_deg` applies instead.
    pub reacquire_heading_limit_deg: f64,
    /// The forward search (hansel's, issue 16): a loss off a followed stretch that was
    /// not a corner first drives on along the last followed arc, at
    /// `forward_speed_scale` of v_base, for up to this far (metres, odometry), counting
    /// confirmations as Stage 1 does. It stands for the first cycle's Stage 1: when it
    /// ends without the line, Stage 2 drives back to a breadcrumb. A worn stretch lies
    /// ahead of where the line ran out, and a spin there turns the robot back onto the
    /// line already driven. 0 = off (the paper: Stage 1 at once).
    pub forward_search_m: f64,
    pub forward_speed_scale: f64,
    /// The forward search ends after this far (metres) with nothing of the line in
    /// view, near or far (the far field sees the floor 0.45-3 m ahead, and a line that
    /// ran on within the search's reach would be in it): the course turned within the
    /// worn stretch, and the spin is best made near where it did.
    pub forward_unseen_m: f64,
    /// With `reject_reversed`: after a forward search that ended without the line,
    /// the spin there confirms facing within this of the heading the line was followed
    /// at, either side (the course turned within the worn stretch, by a side not
    /// seen). A 60 deg interior corner turns the course 120 deg; the line already
    /// driven lies behind, near 180.
    pub forward_turn_limit_deg: f64,
    /// The approach (hansel's, issue 16): in Stage 1, a line seen on the floor further
    /// than `confirm_max_line_offset_m` and at most this far (metres, from its floor
    /// fit) is driven to, its nearest point in view, by the view alone (no pose);
    /// then the spin resumes beside it and confirms it. 0 = off: a spin in place never
    /// confirms a line it stands too far from.
    pub approach_max_m: f64,
    /// In a Stage 1 where the line is worn (after a forward search, or where the line
    /// ran out in view: its near blob ended inside the near field, or a corner's
    /// outgoing arm showed only beyond it), the approach also runs, up to
    /// `forward_search_m`, for as long as a forward search may: past a corner hidden in
    /// the stretch the line's continuation is in view, off to the side, but too far to
    /// confirm. Off: that Stage 1 confirms only what it stands beside.
    pub approach_after_forward: bool,
}

impl RecoveryParams {
    /// How far away a line may be that Stage 1 approaches, metres: `approach_max_m`, and
    /// in the Stage 1 after a forward search (`after_forward`) with
    /// `approach_after_forward` at least `forward_search_m`.
    pub fn approach_reach_m(&self, after_forward: bool) -> f64 {
        if after_forward && self.approach_after_forward {
            self.approach_max_m.max(self.forward_search_m)
        } else {
            self.approach_max_m
        }
    }
}

impl Default for RecoveryParams {
    fn default() -> Self {
        RecoveryParams {
            strategy: RecoveryStrategy::TwoStage,
            grace_s: 0.6,
            spin_max_s: 2.0,
            spin_fraction: 0.65,
            n_confirm: 5,
            stabilize_s: 0.6,
            post_relax_s: 0.8,
            n_max: 3,
            step_timeout_s: 8.0,
            crumb_min_distance_m: 0.10,
            kp_theta: 0.8,
            kp_d: 1.5,
            nav_turn_max: 0.35,
            nav_speed_max: 0.4,
            nav_align_deg: 15.0,
            arrive_m: 0.05,
            spin_direction: SpinDirection::LastSeen,
            sweep_deg: 0.0,
            sweep_s: 0.0,
            hold_on_candidate: true,
            candidate_area_px: 150,
            candidate_spin_fraction: 0.12,
            confirm_during_navigation: false,
            align_to_crumb_heading: false,
            push_pose_on_loss: true,
            reject_reversed: false,
            reversal_limit_deg: 150.0,
            confirm_max_line_angle_deg: 90.0,
            confirm_max_line_offset_m: 10.0,
            confirm_corner_ahead: false,
            reacquire_heading_limit_deg: 150.0,
            acquire_heading_limit_deg: 0.0,
            acquire_frames: 2,
            acquire_sweep_step_deg: 0.0,
            acquire_spin_fraction: 0.4,
            forward_search_m: 0.0,
            forward_speed_scale: 0.5,
            forward_turn_limit_deg: 120.0,
            forward_unseen_m: 0.4,
            approach_max_m: 0.0,
            approach_after_forward: false,
        }
    }
}

/// Breadcrumb map (`line_map`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BreadcrumbParams {
    /// A crumb each time the robot has moved this far with the near mask active (0.10 m).
    pub spacing_m: f64,
    /// FIFO capacity (unstated: 2000 crumbs, 200 m of line).
    pub capacity: usize,
}

impl Default for BreadcrumbParams {
    fn default() -> Self {
        BreadcrumbParams {
            spacing_m: 0.10,
            capacity: 2000,
        }
    }
}

/// Monitor-phase safety, and the obstacle memory's guard (`obstacle_memory.rs`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetyParams {
    /// A gap between frame stamps longer than this stops the motors (0.15 s).
    pub max_stamp_gap_s: f64,
    /// Remember obstacles seen in depth this long, and guard turns in place and
    /// Stage 2 drives against them (0: off, the paper: nothing is guarded).
    pub obstacle_memory_s: f64,
    /// How far behind each surface the memory sees an obstacle is taken to extend,
    /// metres (0: the surface alone). The camera sees a box's near faces; a robot that
    /// has driven up beside it has its side face out of view, and a spin there sweeps
    /// a rear corner into it (random seed 5005, pair 23).
    pub obstacle_shadow_m: f64,
    /// The guard keeps the footprint this far from a remembered obstacle, metres.
    pub guard_margin_m: f64,
}

impl Default for SafetyParams {
    fn default() -> Self {
        SafetyParams {
            max_stamp_gap_s: 0.15,
            obstacle_memory_s: 0.0,
            obstacle_shadow_m: 0.0,
            guard_margin_m: 0.01,
        }
    }
}

/// Every constant of the controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlParams {
    /// The profile's name, for logs.
    pub profile: String,
    /// The robot's body and drive (defaults: the protocol's JetBot). The simulator
    /// builds its robot from the same table.
    pub robot: RobotParams,
    pub line_following: LineFollowingParams,
    pub avoidance: AvoidanceParams,
    pub recovery: RecoveryParams,
    pub breadcrumbs: BreadcrumbParams,
    pub safety: SafetyParams,
    pub perception: PerceptionParams,
    pub odometry: VoParams,
    pub dead_reckoning: crate::dead_reckoning::DeadReckoningParams,
    pub kidnap: crate::kidnap::KidnapParams,
    pub relocalisation: hansel_odometry::RelocParams,
}

impl Default for ControlParams {
    fn default() -> Self {
        ControlParams {
            profile: "custom".into(),
            robot: RobotParams::jetbot(),
            line_following: LineFollowingParams::default(),
            avoidance: AvoidanceParams::default(),
            recovery: RecoveryParams::default(),
            breadcrumbs: BreadcrumbParams::default(),
            safety: SafetyParams::default(),
            perception: PerceptionParams::default(),
            odometry: VoParams::default(),
            dead_reckoning: Default::default(),
            kidnap: Default::default(),
            relocalisation: Default::default(),
        }
    }
}

/// The largest profile file read, bytes (the built-in ones are a few KB).
pub const MAX_PROFILE_BYTES: u64 = 1 << 20;

/// The built-in profiles, embedded from `profiles/`.
pub const PROFILES: [(&str, &str); 3] = [
    ("paper", include_str!("../profiles/paper.toml")),
    ("tuned", include_str!("../profiles/tuned.toml")),
    ("naive", include_str!("../profiles/naive.toml")),
];

fn check(name: &str, v: f64, lo: f64, hi: f64) -> Result<(), ControlError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(ControlError::Param(format!(
            "{name} = {}: must be in [{lo}, {hi}]",
            hansel_core::Shown(v)
        )))
    }
}

impl ControlParams {
    /// A built-in profile by name, or a profile file by path.
    pub fn load(name_or_path: &str) -> Result<ControlParams, ControlError> {
        let (file, text) = match PROFILES.iter().find(|(n, _)| *n == name_or_path) {
            Some((n, t)) => (format!("profiles/{n}.toml (built in)"), (*t).to_owned()),
            None => {
                let p = std::path::Path::new(name_or_path);
                if !p.is_file() {
                    return Err(ControlError::Param(format!(
                        "no built-in profile {name_or_path:?} and no such file (built in: paper, tuned, naive)"
                    )));
                }
                let io = |e: std::io::Error| ControlError::Param(format!("{name_or_path}: {e}"));
                // At most one byte past the limit is read: a huge file is refused.
                let mut t = String::new();
                std::io::Read::read_to_string(
                    &mut std::io::Read::take(
                        std::fs::File::open(p).map_err(io)?,
                        MAX_PROFILE_BYTES + 1,
                    ),
                    &mut t,
                )
                .map_err(io)?;
                if t.len() as u64 > MAX_PROFILE_BYTES {
                    return Err(ControlError::Param(format!(
                        "{name_or_path}: larger than {MAX_PROFILE_BYTES} bytes: not a profile"
                    )));
                }
                (name_or_path.to_owned(), t)
            }
        };
        ControlParams::from_toml(&file, &text)
    }

    pub fn from_toml(file: &str, text: &str) -> Result<ControlParams, ControlError> {
        let p: ControlParams =
            toml::from_str(text).map_err(|e| ControlError::Param(format!("{file}: {e}")))?;
        p.validate()
            .map_err(|e| ControlError::Param(format!("{file}: {}", e.detail())))?;
        Ok(p)
    }

    /// The whole table as TOML (what `hansel params --profile NAME` prints).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot print: {e}\n"))
    }

    /// These parameters carried over to camera `k`: the pixel-valued constants are
    /// stated for the reference camera (perception's `REFERENCE_FOCAL_PX`) and scale
    /// with the focal length (lengths) or its square (areas); at the reference camera
    /// nothing changes.
    pub fn for_camera(&self, k: &Intrinsics) -> ControlParams {
        let [sx, sy] = pixel_scale(k);
        let mut p = self.clone();
        p.perception = self.perception.for_camera(k);
        p.recovery.candidate_area_px = scaled_px(self.recovery.candidate_area_px, sx * sy);
        p.line_following.far_needs_continuation_px *= sy;
        p
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        self.robot.validate()?;
        check(
            "dead_reckoning.max_disagreement_deg",
            self.dead_reckoning.max_disagreement_deg,
            0.0,
            180.0,
        )?;
        check(
            "dead_reckoning.max_disagreement_m",
            self.dead_reckoning.max_disagreement_m,
            0.0,
            1.0,
        )?;
        let k = &self.kidnap;
        check(
            "kidnap.min_tracked_inliers",
            k.min_tracked_inliers as f64,
            1.0,
            1e5,
        )?;
        check("kidnap.max_match_ratio", k.max_match_ratio, 0.0, 1.0)?;
        check("kidnap.min_corner_ratio", k.min_corner_ratio, 0.0, 1.0)?;
        let rl = &self.relocalisation;
        check("relocalisation.spacing_m", rl.spacing_m, 0.01, 10.0)?;
        check("relocalisation.turn_deg", rl.turn_deg, 1.0, 360.0)?;
        check("relocalisation.capacity", rl.capacity as f64, 0.0, 4096.0)?;
        check(
            "relocalisation.tries_per_tick",
            rl.tries_per_tick as f64,
            1.0,
            64.0,
        )?;
        check(
            "relocalisation.min_inliers",
            rl.min_inliers as f64,
            6.0,
            10_000.0,
        )?;
        check("relocalisation.depth_min_m", rl.depth_min_m, 0.0, 100.0)?;
        check(
            "relocalisation.depth_max_m",
            rl.depth_max_m,
            rl.depth_min_m,
            100.0,
        )?;
        check("relocalisation.threshold_px", rl.threshold_px, 0.1, 50.0)?;
        check("relocalisation.ratio", rl.ratio as f64, 0.1, 1.0)?;
        let l = &self.line_following;
        check("line_following.kp", l.kp, 0.0, 10.0)?;
        check("line_following.kd", l.kd, 0.0, 10.0)?;
        check("line_following.dt_s", l.dt_s, 1e-3, 1.0)?;
        check("line_following.v_base", l.v_base, 0.0, 1.0)?;
        check("line_following.v_min", l.v_min, 0.0, 1.0)?;
        check("line_following.beta", l.beta, 0.0, 10.0)?;
        check("line_following.wheel_max", l.wheel_max, 0.0, 1.0)?;
        check("line_following.corner_turn", l.corner_turn, 0.0, 1.0)?;
        check("line_following.grace_turn", l.grace_turn, 0.0, 1.0)?;
        check("line_following.lookahead_m", l.lookahead_m, 0.05, 2.0)?;
        check("line_following.memory_s", l.memory_s, 0.0, 60.0)?;
        check(
            "line_following.curve_slowdown_m",
            l.curve_slowdown_m,
            0.0,
            10.0,
        )?;
        check("line_following.end_arrive_m", l.end_arrive_m, 0.001, 1.0)?;
        // `inf` is the paper's literal fallback (any far blob once the near one is gone).
        if l.far_needs_continuation_px.is_nan() || l.far_needs_continuation_px < 0.0 {
            return Err(ControlError::Param(format!(
                "line_following.far_needs_continuation_px = {}: must be >= 0 (inf: off)",
                l.far_needs_continuation_px
            )));
        }
        check(
            "line_following.corner_speed_scale",
            l.corner_speed_scale,
            0.0,
            1.0,
        )?;
        check(
            "line_following.corner_advance_s",
            l.corner_advance_s,
            0.0,
            10.0,
        )?;
        check("line_following.corner_pivot_s", l.corner_pivot_s, 0.0, 10.0)?;
        check(
            "line_following.far_speed_scale",
            l.far_speed_scale,
            0.0,
            1.0,
        )?;
        let a = &self.avoidance;
        check("avoidance.d_near_m", a.d_near_m, 0.0, 10.0)?;
        check("avoidance.d_warn_m", a.d_warn_m, a.d_near_m, 10.0)?;
        check(
            "avoidance.resume_clearance_m",
            a.resume_clearance_m,
            a.d_warn_m,
            20.0,
        )?;
        check("avoidance.pivot_min_s", a.pivot_min_s, 0.0, 10.0)?;
        check("avoidance.pivot_max_s", a.pivot_max_s, a.pivot_min_s, 30.0)?;
        check("avoidance.warn_speed_scale", a.warn_speed_scale, 0.0, 1.0)?;
        check("avoidance.warn_turn", a.warn_turn, 0.0, 1.0)?;
        check("avoidance.pivot_turn", a.pivot_turn, 0.0, 1.0)?;
        check(
            "avoidance.threat_clearance_m",
            a.threat_clearance_m,
            0.0,
            2.0,
        )?;
        check("avoidance.pivot_cooldown_s", a.pivot_cooldown_s, 0.0, 30.0)?;
        check("avoidance.release_s", a.release_s, 0.0, 30.0)?;
        check("avoidance.pass_clearance_m", a.pass_clearance_m, 0.0, 0.5)?;
        check("avoidance.pass_max_shift_m", a.pass_max_shift_m, 0.0, 0.5)?;
        let r = &self.recovery;
        check("recovery.grace_s", r.grace_s, 0.0, 10.0)?;
        check(
            "recovery.confirm_max_line_angle_deg",
            r.confirm_max_line_angle_deg,
            1.0,
            90.0,
        )?;
        check("recovery.spin_max_s", r.spin_max_s, 0.05, 60.0)?;
        check("recovery.spin_fraction", r.spin_fraction, 0.0, 1.0)?;
        check("recovery.n_confirm", r.n_confirm as f64, 1.0, 100.0)?;
        check("recovery.stabilize_s", r.stabilize_s, 0.0, 10.0)?;
        check("recovery.post_relax_s", r.post_relax_s, 0.0, 10.0)?;
        check("recovery.n_max", r.n_max as f64, 1.0, 100.0)?;
        check("recovery.step_timeout_s", r.step_timeout_s, 0.05, 120.0)?;
        check(
            "recovery.crumb_min_distance_m",
            r.crumb_min_distance_m,
            0.0,
            10.0,
        )?;
        check("recovery.kp_theta", r.kp_theta, 0.0, 10.0)?;
        check("recovery.kp_d", r.kp_d, 0.0, 10.0)?;
        check("recovery.nav_turn_max", r.nav_turn_max, 0.0, 1.0)?;
        check("recovery.nav_speed_max", r.nav_speed_max, 0.0, 1.0)?;
        check(
            "recovery.confirm_max_line_offset_m",
            r.confirm_max_line_offset_m,
            0.01,
            10.0,
        )?;
        check("recovery.sweep_deg", r.sweep_deg, 0.0, 90.0)?;
        check("recovery.forward_search_m", r.forward_search_m, 0.0, 5.0)?;
        check("recovery.forward_unseen_m", r.forward_unseen_m, 0.0, 5.0)?;
        check(
            "recovery.forward_turn_limit_deg",
            r.forward_turn_limit_deg,
            0.0,
            180.0,
        )?;
        check("recovery.approach_max_m", r.approach_max_m, 0.0, 5.0)?;
        check(
            "recovery.forward_speed_scale",
            r.forward_speed_scale,
            0.05,
            1.0,
        )?;
        check("recovery.sweep_s", r.sweep_s, 0.0, 10.0)?;
        check("recovery.nav_align_deg", r.nav_align_deg, 0.0, 180.0)?;
        check("recovery.arrive_m", r.arrive_m, 0.001, 1.0)?;
        check(
            "recovery.reacquire_heading_limit_deg",
            r.reacquire_heading_limit_deg,
            0.0,
            180.0,
        )?;
        check(
            "recovery.acquire_heading_limit_deg",
            r.acquire_heading_limit_deg,
            0.0,
            180.0,
        )?;
        check(
            "recovery.acquire_sweep_step_deg",
            r.acquire_sweep_step_deg,
            0.0,
            180.0,
        )?;
        check(
            "recovery.acquire_frames",
            r.acquire_frames as f64,
            1.0,
            100.0,
        )?;
        check(
            "recovery.acquire_spin_fraction",
            r.acquire_spin_fraction,
            0.01,
            1.0,
        )?;
        check(
            "recovery.candidate_spin_fraction",
            r.candidate_spin_fraction,
            0.0,
            1.0,
        )?;
        check(
            "breadcrumbs.spacing_m",
            self.breadcrumbs.spacing_m,
            0.001,
            10.0,
        )?;
        // The map is allocated whole: 100 000 crumbs are 10 km of line at 0.1 m.
        check(
            "breadcrumbs.capacity",
            self.breadcrumbs.capacity as f64,
            1.0,
            1e5,
        )?;
        check(
            "recovery.candidate_area_px",
            self.recovery.candidate_area_px as f64,
            0.0,
            1e8,
        )?;
        check(
            "safety.max_stamp_gap_s",
            self.safety.max_stamp_gap_s,
            0.01,
            10.0,
        )?;
        check(
            "safety.obstacle_shadow_m",
            self.safety.obstacle_shadow_m,
            0.0,
            0.5,
        )?;
        check(
            "safety.obstacle_memory_s",
            self.safety.obstacle_memory_s,
            0.0,
            600.0,
        )?;
        check(
            "safety.guard_margin_m",
            self.safety.guard_margin_m,
            0.0,
            0.5,
        )?;
        self.perception
            .validate()
            .map_err(|e| ControlError::Param(format!("perception: {e}")))?;
        self.odometry
            .validate()
            .map_err(|e| ControlError::Param(format!("odometry: {e}")))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_profiles_load_and_paper_holds_the_paper_values() {
        for (name, _) in PROFILES {
            let p = ControlParams::load(name).unwrap();
            assert_eq!(p.profile, name);
            // Printing and reading back gives the same table.
            let back = ControlParams::from_toml("printed", &p.to_toml()).unwrap();
            assert_eq!(back, p, "{name}");
        }
        let p = ControlParams::load("paper").unwrap();
        let (l, a, r) = (&p.line_following, &p.avoidance, &p.recovery);
        assert_eq!(
            (l.kp, l.kd, l.dt_s, l.far_speed_scale),
            (0.9, 0.1, 0.05, 0.65)
        );
        assert_eq!(
            (a.d_warn_m, a.d_near_m, a.resume_clearance_m, a.pivot_max_s),
            (1.40, 0.75, 1.65, 3.0)
        );
        assert_eq!(
            (r.grace_s, r.spin_max_s, r.spin_fraction, r.n_confirm),
            (0.6, 2.0, 0.65, 5)
        );
        assert_eq!(
            (r.stabilize_s, r.post_relax_s, r.n_max, r.step_timeout_s),
            (0.6, 0.8, 3, 8.0)
        );
        assert_eq!(r.crumb_min_distance_m, 0.10);
        assert_eq!(p.breadcrumbs.spacing_m, 0.10);
        assert_eq!(
            ControlParams::load("naive").unwrap().recovery.strategy,
            RecoveryStrategy::Naive
        );
    }

    #[test]
    fn out_of_range_and_unknown_values_are_refused() {
        let e = ControlParams::from_toml("x.toml", "[recovery]\ngrace_s = -1.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("recovery.grace_s"), "{e}");
        let e = ControlParams::from_toml("x.toml", "[recovery]\ngrace = 1.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("grace"), "{e}");
        let e = ControlParams::from_toml("x.toml", "[line_following]\nkp = nan\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("kp"), "{e}");
        assert!(ControlParams::load("fast").is_err());
    }
}
