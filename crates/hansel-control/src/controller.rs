//! The MAPE-K tick: `Controller::tick(&RgbdFrame) -> TickOutput` runs Monitor (validate
//! the frame and its stamp), Analyze (line tracker, obstacle fusion, visual odometry,
//! knowledge base, and the cues built from them in `cues.rs`), Plan (the Decision
//! Layer, P1 > P2 > P3) and Execute (the clipped wheel command) in one call, as the
//! paper's 50 ms tick does. This file is the wiring; the algorithms live in the
//! modules it calls.
//!
//! Time comes only from frame stamps; nothing here reads a clock. A tick never fails:
//! a frame that cannot be used becomes a stop command and a `FrameRejected` event, and
//! every command leaves clipped and finite.

use hansel_core::{CameraMount, Detections, Intrinsics, Pose2, RgbdFrame, Stamp, WheelCommand};
use hansel_odometry::{LineMap, StepOutcome, VisualOdometry};
use hansel_perception::{
    LineObservation, LineSource, ObstacleReport, Perception, Side, TrackerMode,
};
use serde::Serialize;

use crate::cues::{Analyzed, CueBuilder};
use crate::dead_reckoning::{self, WheelOdometry};
use crate::decision::{Cues, DecisionLayer, Phase};
use crate::events::{secs, Behaviour, Event};
use crate::kidnap::{KidnapDetector, ViewCounts};
use crate::obstacle_memory::{Guarded, ObstacleMemory};
use crate::params::ControlParams;
use crate::ControlError;
use hansel_odometry::KeyframeMap;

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
    /// The VO step's corners, matches against its reference frame and inliers.
    pub vo_counts: [usize; 3],
    /// The keyframe map (`[relocalisation]`): keyframes kept and the bytes they hold.
    pub keyframes: Option<[usize; 2]>,
    pub vo_pose: Pose2,
    pub crumbs: usize,
    pub mode: Option<&'static str>,
    /// The side a corner ahead leaves the image on (see `LineCue::exit`).
    pub corner_exit: Option<&'static str>,
    pub near_top_px: Option<u32>,
    /// The nearest obstacle's box columns and rows, pixels.
    pub obstacle_box_px: Option<[f32; 4]>,
    /// What the obstacle memory's guard did to the command, if anything.
    pub guard: Option<String>,
    /// Passing with clearance (`avoidance.pass_clearance_m`), when it ran.
    pub pass: Option<crate::clearance::Pass>,
    /// The pure-pursuit target (forward, left, m) and its curvature (1/m), when the
    /// remembered line is pursued.
    pub pursuit: Option<[f64; 3]>,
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
/// the breadcrumbs in `line_map`, the timers in the decision layer, the memory of the
/// corner ahead in the cue builder).
pub struct Controller {
    k: Intrinsics,
    params: ControlParams,
    perception: Perception,
    report: ObstacleReport,
    vo: VisualOdometry,
    line_map: LineMap,
    cues: CueBuilder,
    decision: DecisionLayer,
    last_stamp: Option<Stamp>,
    detections: Option<Detections>,
    pose: Pose2,
    /// The command of the previous tick (the predicted path; dead reckoning).
    last_command: WheelCommand,
    /// The wheels' lagged state, for dead reckoning.
    wheels: WheelOdometry,
    /// The VO's robot pose at the previous tick.
    vo_prev: Option<Pose2>,
    /// The wheels' motion alone, integrated: smooth where the VO jumps, and accurate
    /// over the second the line memory needs it (`line_memory.rs`).
    wheel_pose: Pose2,
    /// The wheels' motion over this tick's interval (dead_reckoning.rs).
    wheel_step: Pose2,
    /// Obstacles seen in the last seconds, and the guard on turns and drives
    /// (`safety.obstacle_memory_s`; none: off).
    obstacles: Option<ObstacleMemory>,
    /// Kidnap detection (`[kidnap]`).
    kidnap: KidnapDetector,
    /// The keyframe map for relocalisation (`[relocalisation]`; none: off).
    keyframes: Option<KeyframeMap>,
    /// Ticks followed on the near line while the pose is unknown in the map.
    unmapped_ticks: u32,
}

/// Ticks of following with the pose unknown in the map before the map is given up
/// and a new one begun (5 s).
const MAP_GIVE_UP_TICKS: u32 = 100;

/// What the odometry stage found this tick.
struct OdometryTick {
    /// The VO updated the pose.
    updated: bool,
    /// The VO step's corners, matches against its reference, inliers.
    view: ViewCounts,
    /// The view changed more than the robot's motion explains (kidnap.rs).
    kidnapped: bool,
}

/// What Monitor decided about a frame it lets through.
struct Monitored {
    /// Seconds since the previous frame (0 on the first).
    interval_s: f64,
    /// The stamp gap was too long: this tick's command is a stop.
    stop: bool,
}

impl Controller {
    /// A controller for camera `k` on `mount`. `params` are stated for the reference
    /// camera; their pixel-valued constants are carried over to `k`
    /// (`ControlParams::for_camera`), so any resolution works.
    pub fn new(
        k: Intrinsics,
        mount: CameraMount,
        params: ControlParams,
    ) -> Result<Controller, ControlError> {
        params.validate()?;
        k.validate()?;
        let params = params.for_camera(&k);
        Ok(Controller {
            perception: Perception::new(params.perception.clone(), &k, &mount)?,
            report: ObstacleReport::new(),
            vo: VisualOdometry::new(k, mount, params.odometry.clone())?,
            line_map: LineMap::new(params.breadcrumbs.spacing_m, params.breadcrumbs.capacity)?,
            cues: CueBuilder::new(&k, &mount, &params),
            decision: DecisionLayer::new(params.clone()),
            last_stamp: None,
            detections: None,
            pose: Pose2::IDENTITY,
            last_command: WheelCommand::STOP,
            wheels: WheelOdometry::new(params.robot),
            vo_prev: None,
            wheel_pose: Pose2::IDENTITY,
            wheel_step: Pose2::IDENTITY,
            obstacles: (params.safety.obstacle_memory_s > 0.0).then(|| {
                let ticks = params.safety.obstacle_memory_s / hansel_core::CONTROL_PERIOD.as_secs();
                ObstacleMemory::new(&k, &mount, params.robot, ticks.ceil() as u32)
                    .with_shadow(params.safety.obstacle_shadow_m)
            }),
            kidnap: KidnapDetector::new((k.width as f64 / (2.0 * k.fx)).atan()),
            keyframes: params.relocalisation.enabled.then(|| {
                KeyframeMap::new(
                    params.relocalisation.clone(),
                    mount,
                    0.5 * (k.fx + k.fy),
                    params.odometry.seed,
                )
            }),
            unmapped_ticks: 0,
            k,
            params,
        })
    }

    /// The parameters in force (carried over to this controller's camera).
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
    /// The robot pose the controller believes (VO, and with `dead_reckoning` the
    /// wheels where the VO gives none).
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// The wheels' gain difference (right less left) the dead reckoning has learned
    /// from the line (`dead_reckoning.calibrate_from_line`; 0 without it).
    pub fn wheel_gain_difference(&self) -> f64 {
        self.wheels.differential()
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
        let monitored = match self.monitor(frame, &mut events) {
            Ok(m) => m,
            Err(reason) => return self.safe_stop(now, reason, events, diag),
        };
        probe.stage_done(TickStage::Monitor);

        // ---- Analyze: perception, odometry, the knowledge base, the cues.
        let mode = self.decision.mode(now);
        diag.mode = Some(mode_name(mode));
        let line = match self.perceive(frame, mode, probe) {
            Ok(l) => l,
            Err(reason) => return self.safe_stop(now, reason, events, diag),
        };
        let odo = self.odometry(frame, monitored.interval_s);
        diag.vo_counts = [odo.view.corners, odo.view.matches, odo.view.inliers];
        self.knowledge(now, line.source == LineSource::Near, &odo, &mut events);
        if let Some(m) = self.obstacles.as_mut() {
            m.observe(frame, &self.pose);
        }
        probe.stage_done(TickStage::Odometry);
        let following = matches!(self.decision.phase(), Phase::Following);
        let cues = self.cues.cues(&Analyzed {
            stamp: now,
            line: &line,
            report: &self.report,
            last_command: &self.last_command,
            pose: self.pose,
            wheel_pose: self.wheel_pose,
            following,
            obstacles: self.obstacles.as_ref(),
            crumbs: &self.line_map,
        });
        let dr = &self.params.dead_reckoning;
        if let Some(drift) = self.cues.registration().filter(|_| dr.calibrate_from_line) {
            self.wheels.calibrate(&self.wheel_step, drift.theta);
        }

        // ---- Plan
        let plan = self.decision.plan(&cues, &mut self.line_map, &mut events);

        // ---- Execute: guarded against remembered obstacles, clipped, finite, and
        // stopped after a stamp gap.
        let (command, behaviour) = if monitored.stop {
            (WheelCommand::STOP, Behaviour::SafeStop)
        } else {
            let cmd = plan.command.clipped(self.params.line_following.wheel_max);
            let (cmd, guarded) = match self.obstacles.as_ref() {
                Some(m) if guarded_behaviour(plan.behaviour) => {
                    m.guard(&self.pose, cmd, self.params.safety.guard_margin_m)
                }
                _ => (cmd, Guarded::Clear),
            };
            diag.guard = (guarded != Guarded::Clear).then(|| format!("{guarded:?}"));
            (cmd, plan.behaviour)
        };
        self.last_command = command;
        probe.stage_done(TickStage::Plan);
        self.diagnose(&mut diag, &line, &cues, odo.updated);
        TickOutput {
            command,
            behaviour,
            events,
            diagnostics: diag,
        }
    }

    /// Monitor: the frame fits the camera and its stamp follows the last one. A stamp
    /// gap longer than `max_stamp_gap_s` lets the frame through (the knowledge base
    /// stays current) but stops the motors this tick.
    fn monitor(&mut self, frame: &RgbdFrame, events: &mut Vec<Event>) -> Result<Monitored, String> {
        let now = frame.stamp;
        frame.validate_for(&self.k).map_err(|e| format!("{e}"))?;
        let mut m = Monitored {
            interval_s: 0.0,
            stop: false,
        };
        if let Some(prev) = self.last_stamp {
            let gap = now.secs_since(prev);
            if gap <= 0.0 {
                return Err(format!("stamp {now} is not after the previous {prev}"));
            }
            m.interval_s = gap;
            // A tolerance of 1 ns: two dropped frames at 20 Hz are exactly 150 ms.
            if gap > self.params.safety.max_stamp_gap_s + 1e-9 {
                events.push(Event::StampGap {
                    t_s: secs(now),
                    gap_s: gap,
                });
                m.stop = true;
            }
        }
        self.last_stamp = Some(now);
        Ok(m)
    }

    /// Perception: the line tracker's three stages, then the obstacle stage.
    fn perceive(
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
        self.perception
            .obstacle_stage(frame, self.detections.as_ref(), &mut self.report)
            .map_err(|e| format!("obstacles: {e}"))?;
        probe.stage_done(TickStage::Obstacles);
        Ok(line)
    }

    /// The VO step and the controller's pose: the VO's alone (the paper), or with
    /// `dead_reckoning` the VO's motion where it updated and agrees with the wheels,
    /// the wheels' otherwise; and the kidnap test on the VO's view.
    fn odometry(&mut self, frame: &RgbdFrame, interval_s: f64) -> OdometryTick {
        // The wheels drove the last command over the interval (dead_reckoning.rs).
        let wheels = self.wheels.advance(&self.last_command, interval_s);
        self.wheel_pose = self.wheel_pose.compose(&wheels);
        self.wheel_step = wheels;
        let dr = &self.params.dead_reckoning;
        let mut view = ViewCounts::default();
        let mut kidnapped = false;
        let (updated, vo_motion) = match self.vo.step(frame) {
            Ok(step) => {
                view = ViewCounts {
                    corners: step.features,
                    matches: step.matches,
                    inliers: step.inliers,
                };
                kidnapped = self.kidnap.observe(&self.params.kidnap, view, wheels.theta);
                let updated = matches!(step.outcome, StepOutcome::Updated(_));
                let motion = self.vo_prev.map(|p| p.inverse().compose(&step.robot));
                self.vo_prev = Some(step.robot);
                if !dr.enabled {
                    self.pose = step.robot;
                }
                (updated, motion.filter(|_| updated))
            }
            Err(_) => (false, None),
        };
        if dr.enabled {
            self.pose = self
                .pose
                .compose(&dead_reckoning::fuse(vo_motion, wheels, dr));
        }
        OdometryTick {
            updated,
            view,
            kidnapped,
        }
    }

    /// The knowledge base after the odometry: a detected kidnap, the relocalisation
    /// against the keyframe map while the pose is unknown in it, and the breadcrumbs
    /// and keyframes while following.
    fn knowledge(&mut self, now: Stamp, near: bool, odo: &OdometryTick, events: &mut Vec<Event>) {
        if odo.kidnapped {
            events.push(Event::KidnapDetected { t_s: now.as_secs() });
            if let Some(m) = self.obstacles.as_mut() {
                m.clear();
            }
            self.cues.forget();
            if self.keyframes.as_ref().is_some_and(|k| !k.is_empty()) {
                // The map stays in its frame, to be found again.
                self.decision
                    .pose_unknown_in_map(self.pose.theta, now, events);
                self.unmapped_ticks = 0;
            } else {
                // Nothing recorded in the odometry's frame holds any more.
                self.line_map.clear();
                self.decision.pose_unknown(now, events);
            }
        }
        if self.decision.map_unusable() {
            let found = self
                .keyframes
                .as_mut()
                .and_then(|k| k.relocalise(self.vo.last_frame()));
            if let Some(r) = found {
                self.pose = r.robot;
                self.decision.pose_found();
                events.push(Event::Relocalised {
                    t_s: now.as_secs(),
                    pose: r.robot,
                    keyframe: r.keyframe,
                    inliers: r.inliers,
                });
            } else {
                self.unmapped_ticks += u32::from(near && self.decision.following());
                if self.unmapped_ticks >= MAP_GIVE_UP_TICKS {
                    self.line_map.clear();
                    if let Some(k) = self.keyframes.as_mut() {
                        k.clear();
                    }
                    self.decision.map_given_up();
                }
                return;
            }
        }
        if self.decision.following() {
            self.line_map.update(self.pose, near);
            if let Some(k) = self.keyframes.as_mut().filter(|_| near && odo.updated) {
                k.offer(self.pose, self.vo.last_frame());
            }
        }
    }

    fn diagnose(&self, d: &mut Diagnostics, line: &LineObservation, cues: &Cues, vo: bool) {
        let nearest = self.report.nearest();
        d.line_source = Some(source_name(line.source));
        d.lateral_error = cues.line.error;
        d.near_area_px = line.near.map_or(0, |b| b.area_px);
        d.confirming = cues.line.confirming || cues.line.confirming_corner;
        d.hue_ref = line.hue_ref;
        d.camera_height_m = line.plane.map(|p| p.camera_height_m());
        d.obstacle_m = nearest.map(|o| o.distance_m as f64);
        d.threat_m = cues.threat.map(|t| t.distance_m);
        d.vo_updated = vo;
        d.vo_pose = self.pose;
        d.crumbs = self.line_map.len();
        d.corner_exit = cues.line.exit.map(|s| match s {
            Side::Left => "left",
            Side::Right => "right",
        });
        d.near_top_px = line.near.map(|b| b.bbox.y);
        d.obstacle_box_px = nearest.map(|o| [o.bbox.x0, o.bbox.y0, o.bbox.x1, o.bbox.y1]);
        d.pass = self.cues.pass();
        d.pursuit = cues
            .line
            .pursuit
            .map(|p| [p.target[0], p.target[1], p.curvature]);
        d.keyframes = self.keyframes.as_ref().map(|k| [k.len(), k.memory_bytes()]);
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

/// The behaviours the obstacle memory guards: turns in place and drives to a target.
/// P2 and P1's slow pass keep their commands (the threat test decides there).
fn guarded_behaviour(b: Behaviour) -> bool {
    matches!(
        b,
        Behaviour::Spin
            | Behaviour::Forward
            | Behaviour::Navigate
            | Behaviour::Approach
            | Behaviour::AlignCrumb
            | Behaviour::Corner
            | Behaviour::Grace
            | Behaviour::AvoidPivot
            | Behaviour::Acquire
            | Behaviour::FollowMemory
    )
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
