//! The MAPE-K tick: `Controller::tick(&RgbdFrame) -> TickOutput` runs Monitor (validate
//! the frame and its stamp), Analyze (line tracker, obstacle fusion, visual odometry,
//! knowledge base), Plan (the Decision Layer, P1 > P2 > P3) and Execute (the clipped
//! wheel command) in one call, as the paper's 50 ms tick does.
//!
//! Time comes only from frame stamps; nothing here reads a clock. A tick never fails:
//! a frame that cannot be used becomes a stop command and a `FrameRejected` event, and
//! every command leaves clipped and finite.

use hansel_core::{Detections, Intrinsics, Pose2, RgbdFrame, Stamp, WheelCommand};
use hansel_odometry::{CameraMount, LineMap, StepOutcome, VisualOdometry};
use hansel_perception::{
    BlobStats, LineObservation, LineSource, Obstacle, ObstacleReport, ObstacleSource, Perception,
    Side, TrackerMode,
};
use serde::Serialize;

use crate::alignment::FloorLine;
use crate::dead_reckoning::WHEEL_SEPARATION_M;
use crate::decision::{Cues, DecisionLayer, LineCue, Phase, Threat};
use crate::events::{secs, Behaviour, Event};
use crate::params::ControlParams;
use crate::ControlError;

/// Half the robot's footprint width, metres (PROTOCOL.md: 0.14 m wide).
const ROBOT_HALF_WIDTH_M: f64 = 0.07;
/// A forward command (wheel fraction) below which the robot counts as not driving.
const MIN_FORWARD: f64 = 0.05;
/// Candidate pixels within this of an obstacle's median depth belong to it, metres.
const OBSTACLE_DEPTH_TOL_M: f32 = 0.35;
/// Rows of the near blob between the points of the floor line fit (`alignment.rs`).
const LINE_FIT_ROW_STEP: usize = 4;

/// The stages of a tick, for callers that time them (`hansel bench tick`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TickStage {
    /// Monitor: frame and stamp checks.
    Monitor,
    /// HSV conversion, hue model, colour mask.
    HsvMasks,
    /// Per-row floor model, plane fit, floor gate.
    FloorModel,
    /// Near/far masks, median blur, connected components.
    Components,
    /// Geometric and semantic obstacles, fused and ranked.
    Obstacles,
    /// Visual odometry and breadcrumbs.
    Odometry,
    /// Decision layer and actuation.
    Plan,
}

/// Told when each stage of a tick ends (the controller itself has no clock).
pub trait StageProbe {
    fn stage_done(&mut self, stage: TickStage);
}

/// A probe that does nothing.
pub struct NoProbe;

impl StageProbe for NoProbe {
    fn stage_done(&mut self, _: TickStage) {}
}

/// What a tick saw and decided, for logs and plots.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Diagnostics {
    pub t_s: f64,
    pub line_source: Option<&'static str>,
    pub lateral_error: Option<f64>,
    pub near_area_px: u32,
    pub confirming: bool,
    pub hue_ref: Option<f32>,
    pub camera_height_m: Option<f64>,
    pub obstacle_m: Option<f64>,
    pub threat_m: Option<f64>,
    pub vo_updated: bool,
    pub vo_pose: Pose2,
    pub crumbs: usize,
    pub mode: Option<&'static str>,
    /// The side a corner ahead leaves the image on (see `LineCue::exit`).
    pub corner_exit: Option<&'static str>,
    pub near_top_px: Option<u32>,
    /// The nearest obstacle's box columns and rows, pixels.
    pub obstacle_box_px: Option<[f32; 4]>,
}

/// The result of one tick.
#[derive(Clone, Debug, PartialEq)]
pub struct TickOutput {
    pub command: WheelCommand,
    pub behaviour: Behaviour,
    pub events: Vec<Event>,
    pub diagnostics: Diagnostics,
}

/// The controller and its knowledge base (h* and the floor model live in the tracker,
/// the breadcrumbs in `line_map`, the timers in the decision layer).
pub struct Controller {
    k: Intrinsics,
    mount: CameraMount,
    params: ControlParams,
    perception: Perception,
    report: ObstacleReport,
    vo: VisualOdometry,
    line_map: LineMap,
    decision: DecisionLayer,
    last_stamp: Option<Stamp>,
    detections: Option<Detections>,
    pose: Pose2,
    /// The last near blob ran up to the top of the near field (the line continued into
    /// the far field); see `LineFollowingParams::far_needs_continuation_px`.
    near_continued: bool,
    /// The command of the previous tick (the predicted path's curvature).
    last_command: WheelCommand,
    /// The wheels' lagged state, for dead reckoning.
    wheels: crate::dead_reckoning::WheelOdometry,
    /// The VO's robot pose at the previous tick.
    vo_prev: Option<Pose2>,
    /// The side the corner ahead leaves the image on, while the near blob ends in the
    /// near field.
    corner_exit: Option<Side>,
}

impl Controller {
    pub fn new(
        k: Intrinsics,
        mount: CameraMount,
        params: ControlParams,
    ) -> Result<Controller, ControlError> {
        params.validate()?;
        k.validate()?;
        Ok(Controller {
            perception: Perception::new(params.perception.clone(), &k)?,
            report: ObstacleReport::new(),
            vo: VisualOdometry::new(k, mount, params.odometry.clone())?,
            line_map: LineMap::new(params.breadcrumbs.spacing_m, params.breadcrumbs.capacity)?,
            decision: DecisionLayer::new(params.clone()),
            last_stamp: None,
            detections: None,
            pose: Pose2::IDENTITY,
            last_command: WheelCommand::STOP,
            wheels: Default::default(),
            vo_prev: None,
            k,
            mount,
            params,
            near_continued: true,
            corner_exit: None,
        })
    }

    /// The confirmation's alignment conditions (`alignment.rs`): the near mask's row
    /// through the blob's centroid cuts a line that runs along the heading
    /// (`confirm_max_line_angle_deg`), and the blob's line on the floor passes near
    /// the robot (`confirm_max_line_offset_m`).
    fn along_heading(&self, near: Option<&hansel_perception::BlobStats>) -> bool {
        let r = &self.params.recovery;
        let (max_angle, max_offset) = (r.confirm_max_line_angle_deg, r.confirm_max_line_offset_m);
        if max_angle >= 90.0 && max_offset >= 10.0 {
            return true;
        }
        let Some(b) = near else {
            return false;
        };
        let t = &self.perception.tracker;
        let (mask, w, offset) = (t.near_mask(), self.k.width as usize, t.near_row_offset());
        let v = b.centroid_px[1].round() as usize;
        let angle_ok = max_angle >= 90.0
            || v.checked_sub(offset)
                .and_then(|r| mask.get(r * w..(r + 1) * w))
                .and_then(|row| {
                    crate::alignment::line_angle_deg(
                        row,
                        v as f64,
                        &self.k,
                        &self.mount,
                        crate::alignment::PAINT_WIDTH_M,
                    )
                })
                .is_some_and(|a| a <= max_angle);
        let offset_ok = max_offset >= 10.0
            || self
                .floor_line(b)
                .is_some_and(|l| l.distance_from_robot_m() <= max_offset);
        angle_ok && offset_ok
    }

    /// The near blob's line on the floor (`alignment::fit_floor_line` over its box).
    fn floor_line(&self, b: &hansel_perception::BlobStats) -> Option<FloorLine> {
        let t = &self.perception.tracker;
        let (top, left) = (b.bbox.y as usize, b.bbox.x as usize);
        crate::alignment::fit_floor_line(
            t.near_mask(),
            self.k.width as usize,
            t.near_row_offset(),
            top..top + b.bbox.height as usize,
            left..left + b.bbox.width as usize,
            LINE_FIT_ROW_STEP,
            &self.k,
            &self.mount,
        )
    }

    pub fn params(&self) -> &ControlParams {
        &self.params
    }
    pub fn line_map(&self) -> &LineMap {
        &self.line_map
    }
    pub fn phase(&self) -> Phase {
        self.decision.phase()
    }
    pub fn perception(&self) -> &Perception {
        &self.perception
    }
    /// The robot pose the visual odometry believes.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// The latest semantic detections (from a detector running at its own rate); they
    /// are fused with the depth of the next frame unless too old.
    pub fn set_detections(&mut self, d: Detections) {
        self.detections = Some(d);
    }

    /// One MAPE-K tick.
    pub fn tick(&mut self, frame: &RgbdFrame) -> TickOutput {
        self.tick_probed(frame, &mut NoProbe)
    }

    /// One tick, telling `probe` as each stage ends.
    pub fn tick_probed(&mut self, frame: &RgbdFrame, probe: &mut dyn StageProbe) -> TickOutput {
        let now = frame.stamp;
        let mut events = Vec::new();
        let mut diag = Diagnostics {
            t_s: secs(now),
            ..Diagnostics::default()
        };
        // ---- Monitor
        let mut stop_this_tick = false;
        let interval_s = self.last_stamp.map_or(0.0, |p| now.secs_since(p));
        if let Err(e) = frame.validate_for(&self.k) {
            return self.safe_stop(now, format!("{e}"), events, diag);
        }
        if let Some(prev) = self.last_stamp {
            let gap = now.secs_since(prev);
            if gap <= 0.0 {
                return self.safe_stop(
                    now,
                    format!("stamp {now} is not after the previous {prev}"),
                    events,
                    diag,
                );
            }
            // A tolerance of 1 ns: two dropped frames at 20 Hz are exactly 150 ms.
            if gap > self.params.safety.max_stamp_gap_s + 1e-9 {
                events.push(Event::StampGap {
                    t_s: secs(now),
                    gap_s: gap,
                });
                stop_this_tick = true;
            }
        }
        self.last_stamp = Some(now);
        probe.stage_done(TickStage::Monitor);

        // ---- Analyze
        let mode = self.decision.mode(now);
        diag.mode = Some(mode_name(mode));
        let line = match self.analyze_line(frame, mode, probe) {
            Ok(l) => l,
            Err(e) => return self.safe_stop(now, e, events, diag),
        };
        let detections = self.detections.as_ref();
        if let Err(e) = self
            .perception
            .obstacle_stage(frame, detections, &mut self.report)
        {
            return self.safe_stop(now, format!("obstacles: {e}"), events, diag);
        }
        let threat = self.threat(frame, line.near.as_ref());
        probe.stage_done(TickStage::Obstacles);
        // The wheels drove the last command over the interval (dead_reckoning.rs).
        let wheels = self.wheels.advance(&self.last_command, interval_s);
        let dr = &self.params.dead_reckoning;
        let vo_motion = match self.vo.step(frame) {
            Ok(step) => {
                diag.vo_updated = matches!(step.outcome, StepOutcome::Updated(_));
                let motion = self.vo_prev.map(|p| p.inverse().compose(&step.robot));
                self.vo_prev = Some(step.robot);
                if !dr.enabled {
                    // The paper's pose: the VO's alone.
                    self.pose = step.robot;
                }
                motion.filter(|_| diag.vo_updated)
            }
            Err(_) => {
                diag.vo_updated = false;
                None
            }
        };
        if dr.enabled {
            self.pose = self
                .pose
                .compose(&crate::dead_reckoning::fuse(vo_motion, wheels, dr));
        }
        if self.decision.following() {
            self.line_map
                .update(self.pose, line.source == LineSource::Near);
        }
        probe.stage_done(TickStage::Odometry);

        // ---- Plan
        let r = &self.params.recovery;
        // Far-field continuity: a far blob is followed only when the last near blob
        // reached the top of the near field; a near blob that ended lower (a corner or
        // the V notch's tip) means the far blob is another part of the course.
        let gate = self.params.line_following.far_needs_continuation_px;
        let half = self.k.height as f64 / 2.0;
        if let (LineSource::Near, Some(b)) = (line.source, line.near) {
            self.near_continued = b.bbox.y as f64 <= half + gate;
        }
        let far_rejected = line.source == LineSource::Far && !self.near_continued;
        let (source, error) = if far_rejected {
            (LineSource::Lost, None)
        } else {
            (line.source, line.lateral_error())
        };
        // A corner seen ahead stays the corner (its side as first told) until a near
        // blob runs on to the far field again: as the corner nears the bottom of the
        // image the blob stops touching the edge it leaves by.
        if let (LineSource::Near, Some(b)) = (line.source, line.near) {
            self.corner_exit = if self.near_continued {
                None
            } else {
                self.corner_exit.or(exit_side(&b, self.k.width))
            };
        }
        let exit = match line.source {
            LineSource::Near => self.corner_exit,
            _ => None,
        };
        let error = match (exit, line.near) {
            (Some(side), Some(b)) if self.params.line_following.corner_steer_incoming => {
                Some(incoming_error(&b, side, self.k.width))
            }
            _ => error,
        };
        let cue = LineCue {
            source,
            error,
            confirming: line.confirmation.confirmed() && self.along_heading(line.near.as_ref()),
            candidate: line.near.is_some_and(|b| b.area_px >= r.candidate_area_px),
            exit,
        };
        let cues = Cues {
            stamp: now,
            line: cue,
            threat: threat.map(|d| Threat { distance_m: d }),
            gap_side: self.report.gap.wider_side(),
            pose: self.pose,
        };
        let plan = self.decision.plan(&cues, &mut self.line_map, &mut events);

        // ---- Execute: clipped, finite, and stopped after a stamp gap.
        let mut command = plan.command.clipped(self.params.line_following.wheel_max);
        let mut behaviour = plan.behaviour;
        if stop_this_tick {
            command = WheelCommand::STOP;
            behaviour = Behaviour::SafeStop;
        }
        self.last_command = command;
        probe.stage_done(TickStage::Plan);
        diag.line_source = Some(source_name(line.source));
        diag.lateral_error = cue.error;
        diag.near_area_px = line.near.map_or(0, |b| b.area_px);
        diag.confirming = cue.confirming;
        diag.hue_ref = line.hue_ref;
        diag.camera_height_m = line.plane.map(|p| p.camera_height_m());
        diag.obstacle_m = self.report.nearest().map(|o| o.distance_m as f64);
        diag.threat_m = threat;
        diag.vo_pose = self.pose;
        diag.crumbs = self.line_map.len();
        diag.corner_exit = cue.exit.map(|s| match s {
            Side::Left => "left",
            Side::Right => "right",
        });
        diag.near_top_px = line.near.map(|b| b.bbox.y);
        diag.obstacle_box_px = self
            .report
            .nearest()
            .map(|o| [o.bbox.x0, o.bbox.y0, o.bbox.x1, o.bbox.y1]);
        TickOutput {
            command,
            behaviour,
            events,
            diagnostics: diag,
        }
    }

    fn analyze_line(
        &mut self,
        frame: &RgbdFrame,
        mode: TrackerMode,
        probe: &mut dyn StageProbe,
    ) -> Result<LineObservation, String> {
        let t = &mut self.perception.tracker;
        t.hsv_masks(frame, mode)
            .map_err(|e| format!("line tracker: {e}"))?;
        probe.stage_done(TickStage::HsvMasks);
        t.floor_stage(frame)
            .map_err(|e| format!("floor model: {e}"))?;
        probe.stage_done(TickStage::FloorModel);
        let line = t
            .components(frame)
            .map_err(|e| format!("line tracker: {e}"))?;
        probe.stage_done(TickStage::Components);
        Ok(line)
    }

    /// The nearest reported obstacle whose lateral extent reaches the robot's predicted
    /// path (footprint half-width plus `threat_clearance_m`), as a distance. The path is
    /// the arc of the last command's curvature: on a curve, an object outside the bend
    /// lies on the straight tangent ahead but not where the robot is going.
    ///
    /// A robot that is not driving forward (spinning in place in Stage 1, pivoting,
    /// stopped) is driving into nothing: it sees no threat.
    ///
    /// With `avoidance.path_along_line` and a near blob, the obstacle must also reach
    /// the followed line's path (the blob's floor line, extended): coming out of a
    /// corner the arc of a correcting command sweeps over a box 0.29 m beside the
    /// outgoing segment that the line itself passes clear of.
    fn threat(
        &self,
        frame: &RgbdFrame,
        near: Option<&hansel_perception::BlobStats>,
    ) -> Option<f64> {
        let c = self.last_command;
        if 0.5 * (c.left + c.right) <= MIN_FORWARD {
            return None;
        }
        let half = ROBOT_HALF_WIDTH_M + self.params.avoidance.threat_clearance_m;
        let kappa = self.path_curvature();
        // With `path_along_line`, a followed line is the path too.
        // (Fitted only when some obstacle could be a threat.)
        let line = near
            .filter(|_| self.params.avoidance.path_along_line && !self.report.obstacles.is_empty())
            .and_then(|b| self.floor_line(b));
        let relevant = self.params.avoidance.resume_clearance_m;
        self.report
            .obstacles
            .iter()
            .filter(|o| {
                let z = o.distance_m as f64;
                if !z.is_finite() {
                    return false;
                }
                // Past the resume clearance an obstacle changes nothing; nearer, the
                // columns it really occupies.
                let (x0, x1) = if z <= relevant {
                    self.occupied_columns(o, frame)
                } else {
                    (o.bbox.x0 as f64, o.bbox.x1 as f64)
                };
                // Lateral extent in metres, positive to the robot's left.
                let left = -(x0 - self.k.cx) * z / self.k.fx;
                let right = -(x1 - self.k.cx) * z / self.k.fx;
                // The arc's lateral offset at distance z: y = kappa z^2 / 2.
                let arc = 0.5 * kappa * z * z;
                let reaches = |y: f64| left >= y - half && right <= y + half;
                reaches(arc) && line.is_none_or(|l| reaches(l.lateral_at(z)))
            })
            .map(|o| o.distance_m as f64)
            .fold(None, |best: Option<f64>, d| {
                Some(best.map_or(d, |b| b.min(d)))
            })
    }

    /// The columns `[x0, x1)` of a geometric obstacle's box that hold candidate pixels
    /// at its distance (within `OBSTACLE_DEPTH_TOL_M` of its median depth). One
    /// connected component can join a near box with something far behind it (in the
    /// factory hall the shelving 3 m away, which the top rows see below the floor's
    /// depth there): the box would then reach across the robot's path. The candidate
    /// box itself is kept when no pixel qualifies, and for detector boxes.
    fn occupied_columns(&self, o: &Obstacle, frame: &RgbdFrame) -> (f64, f64) {
        let whole = (o.bbox.x0 as f64, o.bbox.x1 as f64);
        if o.source != ObstacleSource::Geometric {
            return whole;
        }
        let det = &self.perception.obstacles;
        let (c0, c1) = det.corridor();
        let cw = c1 - c0;
        let mask = det.candidate_mask();
        let w = frame.width as usize;
        let h = mask.len() / cw.max(1);
        let (bx0, bx1) = (o.bbox.x0.max(0.0) as usize, o.bbox.x1.max(0.0) as usize);
        let (by0, by1) = (o.bbox.y0.max(0.0) as usize, o.bbox.y1.max(0.0) as usize);
        let (xa, xb) = (bx0.max(c0), bx1.min(c1));
        let (ya, yb) = (by0, by1.min(h));
        let (lo, hi) = (
            o.distance_m - OBSTACLE_DEPTH_TOL_M,
            o.distance_m + OBSTACLE_DEPTH_TOL_M,
        );
        let mut found: Option<(usize, usize)> = None;
        for y in ya..yb {
            let mrow = &mask[y * cw..(y + 1) * cw];
            let drow = &frame.depth_m[y * w..(y + 1) * w];
            for x in xa..xb {
                let z = drow[x];
                if mrow[x - c0] != 0 && z >= lo && z <= hi {
                    found = Some(found.map_or((x, x), |(a, b)| (a.min(x), b.max(x))));
                }
            }
        }
        found.map_or(whole, |(a, b)| (a as f64, (b + 1) as f64))
    }

    /// Curvature (1/m, positive turning left) of the last command's arc, 0 when it was
    /// not a forward motion; clamped to what the courses hold (radius 0.33 m).
    fn path_curvature(&self) -> f64 {
        let c = self.last_command;
        let v = 0.5 * (c.left + c.right);
        if v <= MIN_FORWARD {
            return 0.0;
        }
        let w = (c.right - c.left) / WHEEL_SEPARATION_M;
        (w / v).clamp(-3.0, 3.0)
    }

    fn safe_stop(
        &mut self,
        now: Stamp,
        reason: String,
        mut events: Vec<Event>,
        diag: Diagnostics,
    ) -> TickOutput {
        events.push(Event::FrameRejected {
            t_s: secs(now),
            reason,
        });
        TickOutput {
            command: WheelCommand::STOP,
            behaviour: Behaviour::SafeStop,
            events,
            diagnostics: diag,
        }
    }
}

/// Where a near blob that ends inside the near field (a corner ahead) leaves the
/// image: the side edge it touches, if exactly one; else the side its bounding box
/// reaches farther from its centroid (an L-shaped blob's mass sits on the incoming
/// segment, its box reaches out along the outgoing one); else unknown.
fn exit_side(b: &BlobStats, width: u32) -> Option<Side> {
    const EDGE_PX: u32 = 2;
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
/// edge on the other side, less half the line's width near the bottom of the image.
fn incoming_error(b: &BlobStats, exit: Side, width: u32) -> f64 {
    /// Half the 0.05 m line's width in the lower near field, pixels.
    const HALF_LINE_PX: f64 = 55.0;
    let x0 = b.bbox.x as f64;
    let x1 = x0 + b.bbox.width as f64;
    let x = match exit {
        Side::Left => (x1 - HALF_LINE_PX).max(x0),
        Side::Right => (x0 + HALF_LINE_PX).min(x1),
    };
    let half = width as f64 / 2.0;
    (x - half) / half
}

fn source_name(s: LineSource) -> &'static str {
    match s {
        LineSource::Near => "near",
        LineSource::Far => "far",
        LineSource::Lost => "lost",
    }
}

fn mode_name(m: TrackerMode) -> &'static str {
    match m {
        TrackerMode::Normal => "normal",
        TrackerMode::Recovery => "recovery",
        TrackerMode::PostRecoveryRelaxed => "post_recovery_relaxed",
    }
}
