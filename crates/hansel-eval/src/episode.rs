//! One closed-loop episode: the simulator renders a frame, the controller ticks on it,
//! the simulator steps 50 ms under the command; ground truth rides along. Scored as it
//! runs (`scoring::ScoredEpisode`), this is the loop `hansel run` drives for a fixed
//! time and a campaign until the episode is scored.

use std::sync::Arc;

use hansel_control::{Behaviour, ControlParams, Controller, Event, TickOutput};
use hansel_core::{Pose2, RgbdFrame, WheelCommand};
use hansel_sim::{EpisodeConfig, FaultKind, GroundTruth, Scene, Simulation, WorldEvent};
use serde::{Deserialize, Serialize};

use crate::EvalError;

/// What defines an episode: enough to replay it exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSpec {
    pub course: String,
    pub world: String,
    pub profile: String,
    pub fault: FaultKind,
    pub seed: u64,
}

/// One tick as the logs keep it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TickRecord {
    pub t_s: f64,
    pub behaviour: Behaviour,
    pub command: WheelCommand,
    /// The controller's pose, brought into world coordinates (its odometry starts at
    /// the episode's start pose).
    pub vo_world: Pose2,
    /// Ground truth when the frame was taken (before the step under `command`): what
    /// the controller's decision on this frame is judged against.
    pub truth: GroundTruth,
    /// What the line tracker gave the decision layer this tick.
    #[serde(default)]
    pub line: LineLog,
    /// The VO step's corners, matches and inliers.
    #[serde(default)]
    pub vo_counts: [usize; 3],
    /// The keyframe map's size and bytes, when the profile keeps one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub keyframes: Option<[usize; 2]>,
}

/// The line cue of a tick, for logs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LineLog {
    pub source: Option<String>,
    pub error: Option<f64>,
    pub near_area_px: u32,
    /// The frame passed the confirmation test and its alignment conditions (or, with
    /// `confirm_corner_ahead`, showed a corner just ahead).
    pub confirming: bool,
    pub near_top_px: Option<u32>,
    pub corner_exit: Option<String>,
    /// The nearest obstacle and the nearest one in the robot's path (the threat), m.
    pub obstacle_m: Option<f64>,
    pub threat_m: Option<f64>,
    pub obstacle_box_px: Option<[f32; 4]>,
    /// Passing with clearance, when the profile has it on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pass: Option<hansel_control::clearance::Pass>,
    /// The pure-pursuit target on the remembered line (forward, left, m) and its
    /// curvature (1/m), when the line memory is followed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pursuit: Option<[f64; 3]>,
    /// What the obstacle memory's guard did to the command, if anything.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub guard: Option<String>,
}

/// A controller event or a world event, in one log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum LoggedEvent {
    Controller(Event),
    World(WorldEvent),
}

/// A running closed-loop episode.
pub struct Episode {
    pub spec: EpisodeSpec,
    pub sim: Simulation,
    pub controller: Controller,
    start: Pose2,
    frame: RgbdFrame,
    last: Option<TickOutput>,
}

impl Episode {
    pub fn new(
        scene: Arc<Scene>,
        spec: EpisodeSpec,
        params: ControlParams,
    ) -> Result<Episode, EvalError> {
        let cfg = EpisodeConfig::new(spec.seed, spec.fault);
        Episode::with_config(scene, spec, params, cfg)
    }

    /// An episode on `cfg`'s camera (intrinsics and mount); the simulated robot is the
    /// one the profile describes (its `[robot]` table), whatever `cfg.robot` says.
    pub fn with_config(
        scene: Arc<Scene>,
        spec: EpisodeSpec,
        params: ControlParams,
        mut cfg: EpisodeConfig,
    ) -> Result<Episode, EvalError> {
        cfg.robot.body = params.robot;
        let (k, mount) = (cfg.intrinsics, cfg.mount);
        let sim = Simulation::new(scene, cfg)?;
        let controller = Controller::new(k, mount, params)?;
        let start = sim.robot().pose;
        Ok(Episode {
            spec,
            sim,
            controller,
            start,
            frame: RgbdFrame::default(),
            last: None,
        })
    }

    /// The frame of the last tick.
    pub fn frame(&self) -> &RgbdFrame {
        &self.frame
    }

    /// The output of the last tick.
    pub fn last_output(&self) -> Option<&TickOutput> {
        self.last.as_ref()
    }

    /// The controller's odometry pose in world coordinates.
    pub fn vo_world(&self, vo: &Pose2) -> Pose2 {
        self.start.compose(vo)
    }

    /// One tick: render, decide, step. Events of both sides go to `events`.
    pub fn tick(&mut self, events: &mut Vec<LoggedEvent>) -> TickRecord {
        self.tick_with(events, |_, _| {})
    }

    /// [`Episode::tick`], calling `before` on the rendered frame before the controller
    /// ticks on it (where a semantic channel offers the frame and hands its latest
    /// detections to `Controller::set_detections`).
    pub fn tick_with(
        &mut self,
        events: &mut Vec<LoggedEvent>,
        before: impl FnOnce(&RgbdFrame, &mut Controller),
    ) -> TickRecord {
        self.sim.render(&mut self.frame);
        let truth = self.sim.truth().clone();
        before(&self.frame, &mut self.controller);
        let out = self.controller.tick(&self.frame);
        events.extend(out.events.iter().cloned().map(LoggedEvent::Controller));
        let world = self.sim.step(out.command);
        events.extend(world.into_iter().map(LoggedEvent::World));
        let rec = TickRecord {
            t_s: self.frame.stamp.as_secs(),
            behaviour: out.behaviour,
            command: out.command,
            vo_world: self.vo_world(&out.diagnostics.vo_pose),
            truth,
            line: LineLog {
                source: out.diagnostics.line_source.map(str::to_owned),
                error: out.diagnostics.lateral_error,
                near_area_px: out.diagnostics.near_area_px,
                confirming: out.diagnostics.confirming,
                near_top_px: out.diagnostics.near_top_px,
                corner_exit: out.diagnostics.corner_exit.map(str::to_owned),
                obstacle_m: out.diagnostics.obstacle_m,
                threat_m: out.diagnostics.threat_m,
                obstacle_box_px: out.diagnostics.obstacle_box_px,
                pass: out.diagnostics.pass,
                pursuit: out.diagnostics.pursuit,
                guard: out.diagnostics.guard.clone(),
            },
            vo_counts: out.diagnostics.vo_counts,
            keyframes: out.diagnostics.keyframes,
        };
        self.last = Some(out);
        rec
    }

    /// The breadcrumbs in world coordinates.
    pub fn crumbs_world(&self) -> Vec<Pose2> {
        self.controller
            .line_map()
            .iter()
            .map(|c| self.vo_world(c))
            .collect()
    }
}
