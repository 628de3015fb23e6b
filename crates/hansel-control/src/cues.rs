//! The last step of Analyze: from perception's outputs (this frame's
//! [`LineObservation`] and [`ObstacleReport`]) and the last command to the Decision
//! Layer's [`Cues`]. The rules here are hansel's readings of what the paper leaves
//! open; each is a field of the profile, and the paper profile turns off those the
//! paper does not have.
//!
//! - **Far-field continuity** (`far_needs_continuation_px`): a far blob is followed
//!   only when the last near blob reached the top of the near field; a near blob that
//!   ended lower (a corner, the V notch's tip) means the far blob is another part of
//!   the course.
//! - **Corner memory**: a near blob that ends inside the near field and leaves the
//!   image on one side marks a corner ahead (`LineCue::exit`); the side as first told
//!   is kept until a near blob runs on to the far field again, because as the corner
//!   nears the bottom of the image the blob stops touching the edge it leaves by.
//!   While a corner is ahead the robot steers on the incoming segment
//!   (`corner_steer_incoming`): the blob's edge away from the exit, less half the
//!   line's width in pixels (from the intrinsics, the mount and the line's width).
//! - **Confirmation alignment** (`confirm_max_line_angle_deg`,
//!   `confirm_max_line_offset_m`): a confirming frame must also show a line that runs
//!   along the heading and passes near the robot (perception's [`NearLine`]).
//! - **The threat test**: the nearest obstacle whose occupied columns reach the
//!   robot's predicted path (footprint half-width plus `threat_clearance_m`): the arc
//!   of the last command's curvature, and with `path_along_line` also the followed
//!   line's floor fit, extended. A robot that is not driving forward sees no threat.
//!   With `path_to_line_end`, where the line ends ahead (a corner, a worn stretch),
//!   only what comes within the footprint's reach of the remembered line is: the robot
//!   turns or searches at the end, and what lies beyond is judged from there.
//! - **Passing with clearance** (`pass_clearance_m`, `clearance.rs`): while the
//!   remembered line is pursued, the pursuit target moves sideways past remembered
//!   obstacles; within the stretch of path that check covers, its blocked distance is
//!   the threat, and the test above judges only what lies beyond.

use hansel_core::{CameraMount, Intrinsics, Pose2, RobotParams, Stamp, WheelCommand};
use hansel_odometry::LineMap;
use hansel_perception::{
    BlobStats, FloorPoints, LineObservation, LineSource, NearLine, ObstacleReport, ObstacleSource,
    Side,
};

use crate::clearance::{Clearance, Pass, PassGeometry};
use crate::decision::{Cues, LineCue, Threat};
use crate::line_memory::{LineMemory, Pursuit};
use crate::obstacle_memory::ObstacleMemory;
use crate::params::{ControlParams, Follower};

/// Line points this close to a remembered obstacle cell are an object's foot, not
/// paint, metres (the generators keep boxes 8 cm or more from the line).
pub const PAINT_CLEAR_OF_OBSTACLE_M: f64 = 0.03;

/// A forward command (wheel fraction) below which the robot counts as not driving.
const MIN_FORWARD: f64 = 0.05;
/// Largest path curvature the threat test predicts, 1/m (the tightest turn the robot
/// follows at speed: radius 0.33 m).
const MAX_PATH_CURVATURE: f64 = 3.0;
/// A blob within this many pixels of the image's side touches it.
const EDGE_PX: u32 = 2;
/// The stretch of a corner's incoming arm whose direction the corner-ahead
/// confirmation tests, metres of forward distance from the nearest point seen.
const INCOMING_SPAN_M: f64 = 0.10;

/// The near blob reaches the image's bottom row: the painted line runs on toward
/// the robot, under the nearest floor the camera sees.
fn reaches_bottom(b: &BlobStats, height: u32) -> bool {
    b.bbox.y + b.bbox.height + EDGE_PX >= height
}

/// What Analyze has for the cue builder this tick.
#[derive(Clone, Copy)]
pub struct Analyzed<'a> {
    pub stamp: Stamp,
    pub line: &'a LineObservation,
    pub report: &'a ObstacleReport,
    /// The command of the previous tick (the predicted path).
    pub last_command: &'a WheelCommand,
    /// The controller's pose.
    pub pose: Pose2,
    /// The wheels' motion alone, integrated: the line memory's frame (smooth from tick
    /// to tick).
    pub wheel_pose: Pose2,
    /// The decision layer is following the line (not recovering): the line memory is
    /// kept.
    pub following: bool,
    /// The short-term obstacle memory, if kept.
    pub obstacles: Option<&'a ObstacleMemory>,
    /// The breadcrumbs (the line driven), in the pose's frame.
    pub crumbs: &'a LineMap,
}

/// A near line is the line already driven when at least `DRIVEN_SHARE` of its floor
/// points lie within `DRIVEN_NEAR_M` of the breadcrumbs dropped over the last
/// `DRIVEN_RECENT_M` of following (the crumbs sit on the line, a few millimetres off
/// while following; the odometry drifts well under a centimetre over that distance).
/// Older crumbs are left out: after a lap they cover the course ahead too.
const DRIVEN_NEAR_M: f64 = 0.06;
const DRIVEN_RECENT_M: f64 = 3.0;
const DRIVEN_SHARE: f64 = 0.6;
/// Fewer points than this tell nothing.
const DRIVEN_MIN_POINTS: usize = 3;

/// A near line runs against the course when at least `DRIVEN_SHARE` of its floor points
/// lie within `AGAINST_NEAR_M` of the breadcrumbs of the last `AGAINST_RECENT_M` and
/// the robot faces more than 90 deg from the way those crumbs were driven: aligned on
/// it, the robot would follow the course backward. Over 20 m the odometry drifts a few
/// centimetres on the built-in worlds; a course longer than that is judged on its last
/// 20 m only.
const AGAINST_NEAR_M: f64 = 0.08;
const AGAINST_RECENT_M: f64 = 20.0;

/// The cue builder and its memory across frames.
#[derive(Clone, Debug)]
pub struct CueBuilder {
    width: u32,
    height: u32,
    cx: f64,
    fx: f64,
    robot: RobotParams,
    p: ControlParams,
    /// Half the line's width, pixels, low in the near field (`half_line_px`).
    half_line_px: f64,
    /// The last near blob ran up to the top of the near field.
    near_continued: bool,
    /// The side the corner ahead leaves the image on, while the near blob ends in the
    /// near field.
    corner_exit: Option<Side>,
    /// The line as seen while following (`line_following.method = memory`).
    memory: LineMemory,
    /// The camera's optical centre ahead of the axle, metres (obstacle depths are
    /// from it).
    camera_forward_m: f64,
    /// The nearest floor the camera sees, ahead of the axle, metres (the bottom row).
    nearest_floor_m: f64,
    /// Passing with clearance (`avoidance.pass_clearance_m`), and its last finding.
    clearance: Clearance,
    last_pass: Option<Pass>,
    /// This tick's registration of the line memory (`registration`).
    registration: Option<Pose2>,
    /// The remembered line ahead, robot frame, where the followed line ends ahead
    /// (`path_to_line_end`); reused from tick to tick.
    end_path: Vec<[f64; 2]>,
}

/// Half the painted line's width in whole pixels at the middle of the image's bottom
/// sixth (row 11 h / 12), where the incoming segment of a corner ahead is seen: 55 px
/// for the protocol's camera and 5 cm line.
pub fn half_line_px(k: &Intrinsics, mount: &CameraMount, line_width_m: f64) -> Option<f64> {
    let v = 11.0 * k.height as f64 / 12.0;
    let a = mount.floor_point(k, k.cx - 0.5, v)?;
    let b = mount.floor_point(k, k.cx + 0.5, v)?;
    let metres_per_px = (a[1] - b[1]).abs();
    (metres_per_px > 0.0).then(|| (0.5 * line_width_m / metres_per_px).round())
}

impl CueBuilder {
    /// `p` must already be carried over to camera `k` (`ControlParams::for_camera`).
    pub fn new(k: &Intrinsics, mount: &CameraMount, p: &ControlParams) -> CueBuilder {
        CueBuilder {
            width: k.width,
            height: k.height,
            cx: k.cx,
            fx: k.fx,
            robot: p.robot,
            // A mount that does not see the floor low in the image has no corner
            // steering to offer: the centroid's error stands.
            half_line_px: half_line_px(k, mount, p.perception.line_width_m).unwrap_or(0.0),
            p: p.clone(),
            near_continued: true,
            corner_exit: None,
            memory: LineMemory::new(),
            camera_forward_m: mount.forward_m,
            nearest_floor_m: mount
                .floor_point(k, k.cx, k.height as f64 - 1.0)
                .map_or(0.0, |p| p[0].max(0.0)),
            clearance: Clearance::default(),
            last_pass: None,
            registration: None,
            end_path: Vec::new(),
        }
    }

    /// Forgets what was recorded in the odometry's frame or from the last views (after
    /// a kidnap): the remembered line and the corner ahead.
    pub fn forget(&mut self) {
        self.memory.clear();
        self.near_continued = true;
        self.corner_exit = None;
    }

    /// The remembered line.
    pub fn memory(&self) -> &LineMemory {
        &self.memory
    }

    /// What passing with clearance found this tick, if it ran.
    pub fn pass(&self) -> Option<Pass> {
        self.last_pass
    }

    /// The correction this tick's registration of the line memory applied (in the
    /// wheels' frame, `line_following.register_memory`), if it ran: its rotation is
    /// the wheels' heading error over the tick (dead_reckoning.rs, calibration).
    pub fn registration(&self) -> Option<Pose2> {
        self.registration
    }

    /// The Decision Layer's cues for this tick.
    pub fn cues(&mut self, a: &Analyzed) -> Cues {
        self.registration = None;
        let Analyzed {
            stamp,
            line,
            report,
            last_command,
            pose,
            wheel_pose,
            following: _,
            obstacles,
            crumbs,
        } = *a;
        let mut cue = self.line(line, a.following);
        cue.on_driven_line = line
            .near_line
            .filter(|_| cue.source == LineSource::Near)
            .is_some_and(|n| on_driven_line(n.points.as_slice(), &pose, crumbs));
        // Only a recovery confirms against it: the following tick skips the search of
        // every point against the last 20 m of crumbs.
        cue.against_course = !a.following
            && line
                .near_line
                .filter(|_| cue.source == LineSource::Near)
                .is_some_and(|n| against_course(n.points.as_slice(), &pose, crumbs));
        cue.pursuit = self.pursue(a, &cue);
        let pass = self.check_pass(stamp, cue.pursuit.as_ref(), obstacles, &pose, &wheel_pose);
        self.last_pass = pass;
        let mut threat_beyond_m = 0.0;
        let mut blocked = None;
        if let (Some(p), Some(pass)) = (cue.pursuit.as_mut(), pass) {
            *p = p.shifted(pass.shift_m);
            threat_beyond_m = pass.checked_to_m;
            // Depths are from the camera, the path's distances from the axle.
            blocked = pass.blocked_at_m.map(|x| Threat {
                distance_m: (x - self.camera_forward_m).max(0.0),
                may_pivot: true,
            });
        }
        let to_end = self.path_to_line_end(a, &cue);
        let threat = self
            .threat(
                line,
                report,
                last_command,
                threat_beyond_m,
                to_end.then_some(self.end_path.as_slice()),
            )
            .map(|t| Threat {
                may_pivot: pass.is_none(),
                ..t
            });
        Cues {
            stamp,
            line: cue,
            threat: match (blocked, threat) {
                (Some(a), Some(b)) if b.distance_m < a.distance_m => Some(b),
                (Some(a), _) => Some(a),
                (None, t) => t,
            },
            gap_side: report.gap.wider_side(),
            pose,
        }
    }

    /// `path_to_line_end`: whether the followed line ends ahead (the near blob ends in
    /// the near field, or no blob is followed and only the remembered line is left)
    /// with something of it remembered ahead; if so, `end_path` holds that, robot frame.
    fn path_to_line_end(&mut self, a: &Analyzed, cue: &LineCue) -> bool {
        self.end_path.clear();
        let ends = match cue.source {
            LineSource::Near => cue.ends_in_view,
            LineSource::Far => false,
            LineSource::Lost => true,
        };
        if !(self.p.avoidance.path_to_line_end && a.following && ends) {
            return false;
        }
        let ahead = self.memory.same_way(&a.wheel_pose).filter(|p| p[0] > 0.0);
        self.end_path.extend(ahead);
        !self.end_path.is_empty()
    }

    /// Passing with clearance along the pursued line, when it is on and both memories
    /// are kept; otherwise (and while recovering) back on the line.
    fn check_pass(
        &mut self,
        now: Stamp,
        pursuit: Option<&Pursuit>,
        obstacles: Option<&ObstacleMemory>,
        pose: &Pose2,
        wheel_pose: &Pose2,
    ) -> Option<Pass> {
        let a = &self.p.avoidance;
        let (Some(_), Some(obstacles)) = (pursuit, obstacles.filter(|_| a.pass_clearance_m > 0.0))
        else {
            self.clearance.reset();
            return None;
        };
        let g = PassGeometry {
            half_length_m: 0.5 * self.robot.footprint_length_m,
            half_width_m: self.robot.half_width_m(),
            clearance_m: a.pass_clearance_m,
            max_shift_m: a.pass_max_shift_m,
        };
        self.clearance
            .check(now, &self.memory, wheel_pose, obstacles, pose, &g)
    }

    /// `method = memory`: the line memory, updated with this frame's line points while
    /// the near blob is followed, and its pursuit target. The memory is dropped while
    /// the decision layer recovers: what it holds is then stale. With the obstacle
    /// memory, points within [`PAINT_CLEAR_OF_OBSTACLE_M`] of a remembered obstacle are
    /// not kept: paint is never where an object stands, and the foot of one of the
    /// line's hue passes the floor gate. The line memory is kept in the wheels' frame
    /// (`wheel_pose`), the obstacle memory in the controller's (`pose`).
    fn pursue(&mut self, a: &Analyzed, cue: &LineCue) -> Option<Pursuit> {
        let lf = &self.p.line_following;
        if lf.method != Follower::Memory {
            return None;
        }
        if !a.following {
            self.memory.clear();
            return None;
        }
        let (now, pose) = (a.stamp, &a.wheel_pose);
        let seen = a.line.near_line.filter(|_| cue.source == LineSource::Near);
        if let Some(nl) = seen.filter(|_| lf.register_memory) {
            self.registration = self.memory.register(pose, &nl.points);
        }
        match seen {
            Some(nl) => match a.obstacles {
                Some(m) => {
                    let paint = paint_points(&nl.points, m, &a.pose);
                    self.memory.observe(now, pose, &paint, lf.memory_s)
                }
                None => self.memory.observe(now, pose, &nl.points, lf.memory_s),
            },
            None => self.memory.forget(now, pose, lf.memory_s),
        }
        self.memory.pursuit(pose, lf.lookahead_m, lf.end_arrive_m)
    }

    /// The line cue: the far-field gate, the corner memory, the error to steer by and
    /// the confirmation with its alignment conditions.
    /// While not `following`, the corner memory keeps no side: a robot turning in
    /// place sees the corner's exit move across the image, and a side told before the
    /// turn steered the first ticks of P2 on the wrong edge.
    pub fn line(&mut self, line: &LineObservation, following: bool) -> LineCue {
        let near = line.near.filter(|_| line.source == LineSource::Near);
        let seen = near.and_then(|b| exit_side(&b, self.width));
        if let Some(b) = near {
            self.near_continued = self.continued(&b);
            self.corner_exit = match (self.near_continued, following) {
                (true, _) => None,
                (false, true) => self.corner_exit.or(seen),
                (false, false) => seen,
            };
        }
        let far_rejected = line.source == LineSource::Far && !self.near_continued;
        let (source, error) = if far_rejected {
            (LineSource::Lost, None)
        } else {
            (line.source, line.lateral_error())
        };
        let beyond = line.lateral_error().filter(|_| far_rejected);
        let exit = near.and(self.corner_exit);
        let error = match (exit, near) {
            (Some(side), Some(b)) if self.p.line_following.corner_steer_incoming => {
                Some(incoming_error(&b, side, self.width, self.half_line_px))
            }
            _ => error,
        };
        let r = &self.p.recovery;
        LineCue {
            source,
            error,
            confirming: line.confirmation.confirmed() && self.along_heading(line),
            confirming_corner: r.confirm_corner_ahead
                && line.confirmation.confirmed()
                && near.is_some_and(|b| self.corner_ahead(&b, line, seen)),
            incoming_in_view: self.incoming_in_view(line),
            ends_in_view: near.is_some() && !self.near_continued,
            candidate: line.near.is_some_and(|b| b.area_px >= r.candidate_area_px),
            exit,
            pursuit: None,
            approach: self.approach(line),
            runs_left: line.near_line.and_then(|n| n.floor).map(|f| f.slope > 0.0),
            beyond,
            on_driven_line: false,
            against_course: false,
        }
    }

    /// Where to drive to reach a line too far away to confirm (`approach_max_m`), or
    /// one whose painted stretch begins ahead of the nearest floor the camera sees:
    /// the foot of the perpendicular from the axle to the near blob's floor fit, or,
    /// where that lies behind the painted stretch's nearest point in view (or behind
    /// the nearest floor seen), the line's point there; without a fit (a line across
    /// the view), its nearest centre point.
    fn approach(&self, line: &LineObservation) -> Option<[f64; 2]> {
        let r = &self.p.recovery;
        let near_line = line.near_line?;
        // The widest reach: whether a forward search preceded is the decision layer's.
        let reach = r.approach_reach_m(true);
        let Some(floor) = near_line.floor else {
            // A line across the view spans too few rows for a fit along the heading (a
            // robot set down beside the line, facing it): its nearest centre point,
            // within `approach_max_m` only. Beyond a worn stretch such a line was more
            // often another part of the course than the continuation (`gap` seed 3,
            // 300 runs: 2 more successes facing back with it).
            let p = near_line
                .points
                .as_slice()
                .iter()
                .map(|p| [f64::from(p[0]), f64::from(p[1])])
                .min_by(|a, b| a[0].hypot(a[1]).total_cmp(&b[0].hypot(b[1])))?;
            let d = p[0].hypot(p[1]);
            return (d > r.confirm_max_line_offset_m && d <= r.approach_max_m).then_some(p);
        };
        let d = floor.distance_from_robot_m();
        let confirmable = d <= r.confirm_max_line_offset_m
            && line.near.is_some_and(|b| reaches_bottom(&b, self.height));
        if reach <= 0.0 || confirmable || d > reach {
            return None;
        }
        let painted_from = near_line
            .points
            .as_slice()
            .first()
            .map_or(self.nearest_floor_m, |p| f64::from(p[0]));
        let (a, s) = (floor.lateral_m, floor.slope);
        let x = (-a * s / (1.0 + s * s))
            .max(self.nearest_floor_m)
            .max(painted_from);
        Some([x, floor.lateral_at(x)])
    }

    /// The near blob reached the far field's border (within
    /// `far_needs_continuation_px`): the line runs on beyond the near field.
    fn continued(&self, b: &BlobStats) -> bool {
        let gate = self.p.line_following.far_needs_continuation_px;
        b.bbox.y as f64 <= self.height as f64 / 2.0 + gate
    }

    /// `confirm_corner_ahead`: the near blob is a corner just ahead of a line that
    /// runs from under the robot. It ends inside the near field and leaves the image by
    /// one side (the corner's two arms), reaches the image's bottom row (the incoming
    /// arm comes from under the camera), and its nearest centre point on the floor
    /// lies within `confirm_max_line_offset_m` of the robot's axis. A spin that stops
    /// across the line sees a blob leaving by both sides; a line that runs on into the
    /// far field is judged by the alignment test.
    /// `seen` is this frame's exit side of `b`, `self.near_continued` its continuation.
    fn corner_ahead(&self, b: &BlobStats, line: &LineObservation, seen: Option<Side>) -> bool {
        let bottom = reaches_bottom(b, self.height);
        let nearest = line
            .near_line
            .and_then(|n| n.points.as_slice().first().copied());
        let max_offset = self.p.recovery.confirm_max_line_offset_m;
        !self.near_continued
            && bottom
            && seen.is_some()
            && nearest.is_some_and(|p| f64::from(p[1]).abs() <= max_offset)
    }

    /// The line's stretch nearest the robot (its first `INCOMING_SPAN_M`) runs along
    /// the heading (`confirm_max_line_angle_deg`): at a corner ahead, the arm it comes
    /// in by is in view.
    fn incoming_in_view(&self, line: &LineObservation) -> bool {
        let max_angle = self.p.recovery.confirm_max_line_angle_deg;
        max_angle >= 90.0
            || line
                .near_line
                .and_then(|n| n.points.nearest_stretch_angle_deg(INCOMING_SPAN_M))
                .is_some_and(|a| a <= max_angle)
    }

    /// The confirmation's alignment conditions: the near blob's line runs along the
    /// heading (`confirm_max_line_angle_deg`) and passes near the robot
    /// (`confirm_max_line_offset_m`); 90 deg and 10 m turn each off.
    fn along_heading(&self, line: &LineObservation) -> bool {
        let r = &self.p.recovery;
        let (max_angle, max_offset) = (r.confirm_max_line_angle_deg, r.confirm_max_line_offset_m);
        if max_angle >= 90.0 && max_offset >= 10.0 {
            return true;
        }
        let Some(NearLine {
            angle_deg, floor, ..
        }) = line.near_line
        else {
            return false;
        };
        let angle_ok = max_angle >= 90.0 || angle_deg.is_some_and(|a| a <= max_angle);
        // The painted line must also run to the nearest floor in view: its fit passes
        // near the robot, but a stretch that begins ahead (beyond a worn one) can lie
        // 0.3 m and more from it.
        let offset_ok = max_offset >= 10.0
            || (floor.is_some_and(|l| l.distance_from_robot_m() <= max_offset)
                && line.near.is_some_and(|b| reaches_bottom(&b, self.height)));
        angle_ok && offset_ok
    }

    /// The nearest reported obstacle whose occupied columns reach the robot's predicted
    /// path, as a threat. The path is the arc of the last command's curvature: on a
    /// curve, an object outside the bend lies on the straight tangent ahead but not
    /// where the robot is going. With `path_along_line` and a near blob, the obstacle
    /// must also reach the followed line's path: coming out of a corner the arc of a
    /// correcting command sweeps over a box 0.29 m beside the outgoing segment that the
    /// line itself passes clear of. Obstacles within `beyond_m` of the axle are left
    /// out: the clearance check has judged them. With `to_end` (the remembered line
    /// ahead, robot frame, where the followed line ends ahead: `path_to_line_end`),
    /// the obstacle must also come within the footprint's reach of one of its points:
    /// the robot drives there and turns or searches, and beyond the line's end nothing
    /// is in its way yet.
    pub fn threat(
        &self,
        line: &LineObservation,
        report: &ObstacleReport,
        last_command: &WheelCommand,
        beyond_m: f64,
        to_end: Option<&[[f64; 2]]>,
    ) -> Option<Threat> {
        let c = last_command;
        // A robot spinning in place, pivoting or stopped drives into nothing.
        if 0.5 * (c.left + c.right) <= MIN_FORWARD {
            return None;
        }
        let a = &self.p.avoidance;
        let half = self.robot.half_width_m() + a.threat_clearance_m;
        let kappa = self
            .robot
            .curvature(c)
            .clamp(-MAX_PATH_CURVATURE, MAX_PATH_CURVATURE);
        let along = line
            .near_line
            .and_then(|l| l.floor)
            .filter(|_| a.path_along_line && line.near.is_some());
        // Where the line ends the robot turns in place: its corners reach this far.
        let reach = self.robot.reach_m() + a.threat_clearance_m;
        report
            .obstacles
            .iter()
            .filter(|o| {
                let z = o.distance_m as f64;
                if !z.is_finite() || z + self.camera_forward_m <= beyond_m {
                    return false;
                }
                // Past the resume clearance an obstacle changes nothing; nearer, the
                // columns it really occupies.
                let [x0, x1] = if z <= a.resume_clearance_m && o.source == ObstacleSource::Geometric
                {
                    o.occupied_x_px
                } else {
                    [o.bbox.x0, o.bbox.x1]
                };
                // Lateral extent in metres, positive to the robot's left.
                let left = -(x0 as f64 - self.cx) * z / self.fx;
                let right = -(x1 as f64 - self.cx) * z / self.fx;
                // The arc's lateral offset at distance z: y = kappa z^2 / 2.
                let arc = 0.5 * kappa * z * z;
                let reaches = |y: f64| left >= y - half && right <= y + half;
                let ahead = z + self.camera_forward_m;
                let near_path = |path: &[[f64; 2]]| {
                    path.iter().any(|p| {
                        (ahead - p[0]).abs() <= reach
                            && left >= p[1] - reach
                            && right <= p[1] + reach
                    })
                };
                reaches(arc)
                    && along.is_none_or(|l| reaches(l.lateral_at(z)))
                    && to_end.is_none_or(near_path)
            })
            .map(|o| o.distance_m as f64)
            .fold(None, |best: Option<f64>, d| {
                Some(best.map_or(d, |b| b.min(d)))
            })
            .map(|distance_m| Threat {
                distance_m,
                may_pivot: true,
            })
    }
}

/// The near line's floor `points` (robot frame) lie on the line already driven: see
/// `DRIVEN_SHARE`.
fn on_driven_line(points: &[[f32; 2]], pose: &Pose2, crumbs: &LineMap) -> bool {
    let recent = (DRIVEN_RECENT_M / crumbs.spacing_m()).ceil() as usize + 1;
    most_points(points, pose, crumbs, |q| {
        crumbs
            .distance_to_recent(q, recent)
            .is_some_and(|d| d <= DRIVEN_NEAR_M)
    })
}

/// The near line's floor `points` (robot frame) lie on the crumbs, driven the other
/// way from the robot's heading: see `AGAINST_NEAR_M`.
fn against_course(points: &[[f32; 2]], pose: &Pose2, crumbs: &LineMap) -> bool {
    let recent = (AGAINST_RECENT_M / crumbs.spacing_m()).ceil() as usize + 1;
    most_points(points, pose, crumbs, |q| {
        crumbs.nearest_recent(q, recent).is_some_and(|(d, way)| {
            d <= AGAINST_NEAR_M
                && hansel_core::pose::wrap_angle(way - pose.theta).abs()
                    > std::f64::consts::FRAC_PI_2
        })
    })
}

/// At least `DRIVEN_SHARE` of `points` (robot frame; at least `DRIVEN_MIN_POINTS`),
/// taken to the crumbs' frame at `pose`, pass `test`; never without crumbs.
fn most_points(
    points: &[[f32; 2]],
    pose: &Pose2,
    crumbs: &LineMap,
    test: impl Fn([f64; 2]) -> bool,
) -> bool {
    if points.len() < DRIVEN_MIN_POINTS || crumbs.is_empty() {
        return false;
    }
    let passing = points
        .iter()
        .filter(|p| test(pose.transform_point([f64::from(p[0]), f64::from(p[1])])))
        .count();
    passing as f64 >= DRIVEN_SHARE * points.len() as f64
}

/// Where a near blob that ends inside the near field (a corner ahead) leaves the
/// image: the side edge it touches, if exactly one; else the side its bounding box
/// reaches farther from its centroid (an L-shaped blob's mass sits on the incoming
/// segment, its box reaches out along the outgoing one); else unknown.
fn exit_side(b: &BlobStats, width: u32) -> Option<Side> {
    let left = b.bbox.x <= EDGE_PX;
    let right = b.bbox.x + b.bbox.width + EDGE_PX >= width;
    match (left, right) {
        (true, false) => Some(Side::Left),
        (false, true) => Some(Side::Right),
        _ => {
            let w = b.bbox.width as f64;
            let off = b.centroid_px[0] - (b.bbox.x as f64 + 0.5 * w);
            if off > 0.1 * w {
                Some(Side::Left)
            } else if off < -0.1 * w {
                Some(Side::Right)
            } else {
                None
            }
        }
    }
}

/// e_k of the incoming segment of a corner's blob that leaves the image on `exit`: its
/// edge on the other side, less half the line's width.
fn incoming_error(b: &BlobStats, exit: Side, width: u32, half_line_px: f64) -> f64 {
    let x0 = b.bbox.x as f64;
    let x1 = x0 + b.bbox.width as f64;
    let x = match exit {
        Side::Left => (x1 - half_line_px).max(x0),
        Side::Right => (x0 + half_line_px).min(x1),
    };
    let half = width as f64 / 2.0;
    (x - half) / half
}

/// The line points (robot frame) that are paint: those farther than
/// [`PAINT_CLEAR_OF_OBSTACLE_M`] from every cell `obstacles` remembers (seen from
/// `pose`, its frame).
pub fn paint_points(points: &FloorPoints, obstacles: &ObstacleMemory, pose: &Pose2) -> FloorPoints {
    let mut paint = FloorPoints::default();
    for p in points.as_slice() {
        let p = [p[0] as f64, p[1] as f64];
        if !obstacles.near(pose, p, PAINT_CLEAR_OF_OBSTACLE_M) {
            paint.push(p);
        }
    }
    paint
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_the_line_is_55_px_for_the_protocols_camera_and_scales_with_it() {
        let m = CameraMount::protocol();
        let k = Intrinsics::paper();
        assert_eq!(half_line_px(&k, &m, 0.05), Some(55.0));
        // Half the resolution, half the pixels (and the same field of view).
        let small = Intrinsics::paper().scaled(0.5);
        assert_eq!(half_line_px(&small, &m, 0.05), Some(28.0));
        // A line 8 cm wide.
        assert_eq!(half_line_px(&k, &m, 0.08), Some(88.0));
    }

    #[test]
    fn line_points_where_an_object_stands_are_not_paint() {
        // A box of half side 5 cm at (0.5, 0.2) in the odometry frame; the robot at
        // (0.1, 0) facing +x, so the box is 0.4 m ahead and 0.2 m left.
        let m = crate::obstacle_memory::memory_with_box([0.5, 0.2], 0.05);
        let pose = Pose2::new(0.1, 0.0, 0.0);
        let mut seen = FloorPoints::default();
        // The line straight ahead, and a foot's points along the box's near face.
        for i in 0..10 {
            seen.push([0.3 + 0.02 * i as f64, 0.0]);
        }
        for y in [0.16, 0.18, 0.2, 0.22] {
            seen.push([0.34, y]);
        }
        let paint = paint_points(&seen, &m, &pose);
        assert_eq!(paint.len(), 10);
        assert!(paint.as_slice().iter().all(|p| p[1] == 0.0));
        // With the box elsewhere every point is kept.
        let far = crate::obstacle_memory::memory_with_box([-1.0, -1.0], 0.05);
        assert_eq!(paint_points(&seen, &far, &pose).len(), 14);
    }

    /// A frame's line observation with only `source` and `near_line` (no blob stats).
    fn observation(source: LineSource, near_line: Option<NearLine>, width: u32) -> LineObservation {
        LineObservation {
            frame_index: 0,
            mode: Default::default(),
            source,
            near: None,
            near_line,
            far: None,
            hue_ref: None,
            hue_band: None,
            confirmation: Default::default(),
            plane: None,
            floor_ready: true,
            width,
        }
    }

    /// A box straight ahead at `depth_m`, its columns the middle `half_px` either side
    /// of the image's centre, as the geometric channel reports it.
    fn box_ahead(depth_m: f32, half_px: f32) -> ObstacleReport {
        let mut r = ObstacleReport::new();
        r.obstacles.push(hansel_perception::Obstacle {
            distance_m: depth_m,
            bbox: hansel_core::PixelBox {
                x0: 320.0 - half_px,
                y0: 100.0,
                x1: 320.0 + half_px,
                y1: 300.0,
            },
            centroid_px: [320.0, 200.0],
            area_px: 1000,
            width_m: 0.2,
            height_m: 0.2,
            occupied_x_px: [320.0 - half_px, 320.0 + half_px],
            source: ObstacleSource::Geometric,
        });
        r
    }

    #[test]
    fn beyond_the_line_s_end_an_obstacle_is_no_threat_until_the_robot_turns_there() {
        let (k, m) = (Intrinsics::paper(), CameraMount::protocol());
        let mut p = ControlParams::default();
        p.avoidance.path_to_line_end = true;
        let b = CueBuilder::new(&k, &m, &p);
        let line = observation(LineSource::Lost, None, k.width);
        let ahead = WheelCommand::new(0.3, 0.3);
        // A box 0.40 m from the camera (0.45 m from the axle), 0.08 m either side.
        let report = box_ahead(0.40, 0.08 * 617.0 / 0.40);
        let threat = |to_end: Option<&[[f64; 2]]>| {
            b.threat(&line, &report, &ahead, 0.0, to_end)
                .map(|t| t.distance_m)
        };
        assert_eq!(threat(None), Some(0.4000000059604645));
        // The line runs 0.15 m ahead to a corner and leaves it to the right: the robot
        // turns there, its corners reaching 0.106 m; the box lies 0.3 m beyond.
        let corner: Vec<[f64; 2]> = (0..=15)
            .map(|i| [0.01 * f64::from(i), 0.0])
            .chain((1..=10).map(|i| [0.15, -0.02 * f64::from(i)]))
            .collect();
        assert_eq!(threat(Some(&corner)), None);
        // The line runs on to the box: it is in the way.
        let on: Vec<[f64; 2]> = (0..=50).map(|i| [0.01 * f64::from(i), 0.0]).collect();
        assert!(threat(Some(&on)).is_some());
        // ... as it is where the line ends just short of it (a box on the line hides
        // what lies beyond its foot).
        assert!(threat(Some(&on[..40])).is_some());
        // A line that ends 0.35 m ahead but 0.3 m to the left passes beside it.
        let beside: Vec<[f64; 2]> = (0..=35).map(|i| [0.01 * f64::from(i), 0.3]).collect();
        assert_eq!(threat(Some(&beside)), None);
    }

    #[test]
    fn a_line_across_the_view_is_approached_at_its_nearest_point() {
        let (k, m) = (Intrinsics::paper(), CameraMount::protocol());
        let mut p = ControlParams::default();
        p.recovery.approach_max_m = 1.0;
        p.recovery.confirm_max_line_offset_m = 0.2;
        let b = CueBuilder::new(&k, &m, &p);
        // A line running across the view 0.45-0.5 m ahead: its centre points on three
        // rows, too few for a fit along the heading.
        let mut points = FloorPoints::default();
        for q in [[0.50, 0.15], [0.47, 0.0], [0.45, -0.2]] {
            points.push(q);
        }
        let near_line = NearLine {
            angle_deg: None,
            floor: None,
            points,
        };
        let mut line = observation(LineSource::Near, Some(near_line), k.width);
        let target = b.approach(&line).unwrap();
        assert!((target[0] - 0.47).abs() < 1e-6 && target[1].abs() < 1e-6);
        // Beyond approach_max_m, or without the approach (`tuned`: only after a worn
        // stretch, where such a line is more often another part of the course): none.
        let mut far = FloorPoints::default();
        far.push([1.2, 0.0]);
        line.near_line = Some(NearLine {
            angle_deg: None,
            floor: None,
            points: far,
        });
        assert_eq!(b.approach(&line), None);
        p.recovery.approach_max_m = 0.0;
        p.recovery.forward_search_m = 1.2;
        p.recovery.approach_after_forward = true;
        let tuned_like = CueBuilder::new(&k, &m, &p);
        line.near_line.as_mut().unwrap().points = points;
        assert_eq!(tuned_like.approach(&line), None);
    }

    /// Crumbs along y = 0 driven toward +x, 0.1 m apart, then a leg up x = 3.
    fn crumbs() -> LineMap {
        let mut m = LineMap::new(0.1, 2000).unwrap();
        for i in 0..=30 {
            m.push(Pose2::new(0.1 * f64::from(i), 0.0, 0.0));
        }
        for i in 1..=20 {
            m.push(Pose2::new(
                3.0,
                0.1 * f64::from(i),
                std::f64::consts::FRAC_PI_2,
            ));
        }
        m
    }

    /// Points along the robot's axis from 0.3 to 0.5 m ahead.
    fn ahead() -> Vec<[f32; 2]> {
        (0..10).map(|i| [0.3 + 0.02 * i as f32, 0.0]).collect()
    }

    #[test]
    fn a_line_on_the_crumbs_faced_the_other_way_runs_against_the_course() {
        let m = crumbs();
        let pts = ahead();
        // At (1.5, 0.03) on the first leg: facing -x, against it; at (1.0, 0.03) facing
        // +x, along it (either way 2-3 m back along the crumbs: not the line just driven).
        assert!(against_course(&pts, &Pose2::new(1.5, 0.03, 3.1), &m));
        assert!(!on_driven_line(&pts, &Pose2::new(1.5, 0.03, 3.1), &m));
        assert!(!against_course(&pts, &Pose2::new(1.0, 0.03, 0.1), &m));
        // 0.15 m beside it: no crumb near, nothing said.
        assert!(!against_course(&pts, &Pose2::new(1.5, 0.15, 3.1), &m));
        // On the second leg facing down it (-y): against.
        assert!(against_course(&pts, &Pose2::new(3.0, 1.9, -1.57), &m));
        // Too few points tell nothing.
        assert!(!against_course(&pts[..2], &Pose2::new(1.5, 0.03, 3.1), &m));
    }
}
