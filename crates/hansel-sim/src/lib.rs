//! # hansel-sim
//!
//! The headless simulator that stands in for the paper's Webots set-up (PROTOCOL.md
//! sections 1 to 4): courses and worlds from TOML files ([`course`], [`world`],
//! [`builtin`]), a ray-casting RGB-D renderer ([`render`]) over a compiled [`Scene`],
//! JetBot kinematics with motor lag, gain error and collisions ([`robot`]), the fault
//! protocols ([`fault`]), ground truth at every step ([`truth`]) and an episode that
//! ties them to a deterministic clock ([`sim::Simulation`]); random courses and
//! worlds, reproducible from a seed ([`gen`]).

pub mod builtin;
pub mod course;
pub mod error;
pub mod fault;
pub mod follower;
pub mod gen;
pub mod geometry;
pub mod map;
pub mod render;
pub mod robot;
pub mod scene;
pub mod sim;
pub mod texture;
pub mod truth;
pub mod world;

pub use course::Course;
pub use error::SimError;
pub use fault::{FaultKind, FaultPlan};
pub use render::{Renderer, SensorModel, View};
pub use scene::Scene;
pub use sim::{EpisodeConfig, Simulation, WorldEvent};
pub use truth::GroundTruth;
pub use world::World;
