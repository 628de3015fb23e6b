//! # hansel-control
//!
//! The paper's controller: the full MAPE-K loop inside one 50 ms tick
//! ([`controller::Controller::tick`]), with the Decision Layer's priorities P1 obstacle
//! avoidance > P2 line following > P3 two-stage recovery ([`decision`]), PD line
//! following (Eq. pid, speed_scaling, wheel_cmd: [`line_following`]), Stage 2's
//! angle-then-distance drive (Eq. nav: [`navigation`]) and every constant in one
//! parameter struct with the `paper`, `tuned` and `naive` profiles ([`params`]).
//!
//! The tick's wiring ([`controller`]) is kept apart from the algorithms it calls: the
//! cues built from perception's outputs ([`cues`]: far-field gate, corner memory,
//! confirmation alignment, threat test), the decision layer's state machine, the wheel
//! dead reckoning ([`dead_reckoning`]).
//!
//! The controller depends on perception and odometry, never on the simulator: it
//! builds for the robot.

pub mod clearance;
pub mod controller;
pub mod cues;
pub mod dead_reckoning;
pub mod decision;
pub mod error;
pub mod events;
pub mod kidnap;
pub mod line_following;
pub mod line_memory;
pub mod navigation;
pub mod obstacle_memory;
pub mod params;

pub use controller::{Controller, Diagnostics, NoProbe, StageProbe, TickOutput, TickStage};
pub use cues::CueBuilder;
pub use decision::{Cues, DecisionLayer, LineCue, Phase, Plan, Threat};
pub use error::ControlError;
pub use events::{Behaviour, Event, FailReason};
pub use params::ControlParams;
