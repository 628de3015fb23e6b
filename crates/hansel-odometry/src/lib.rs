//! # hansel-odometry
//!
//! The paper's "Lightweight Visual Odometry and Knowledge Base" (section
//! `subsec:vo`): GFTT corners ([`features::gftt`]), ORB descriptors at those corners
//! ([`features::orb`]), brute-force Hamming KNN with Lowe's ratio test ([`matching`]),
//! the five-point essential matrix in RANSAC with cheirality and a metric scale from
//! depth ([`essential`]), pose integration through the camera mount
//! ([`pose::integration`]) and the breadcrumb map `line_map` ([`line_map`]).
//!
//! Beside the paper's method ([`VoMethod::FivePoint`]) hansel has an RGB-D method
//! ([`VoMethod::Rgbd`]) for the two degenerate cases of a floor robot: the planar
//! "twin" of the essential matrix on an all-floor scene, and pure rotation. It uses
//! PnP on the previous frame's depth ([`pnp`]) and a rotation-only model
//! ([`rotation_only`]) at low parallax.
//!
//! Entry points: [`VisualOdometry`] (one [`VoStep`] per [`hansel_core::RgbdFrame`]),
//! [`LineMap`], [`two_view()`] and [`replay()`]; trajectory metrics in [`metrics`].

pub mod ap3p;
pub mod camera;
pub mod error;
pub mod essential;
pub mod features;
pub mod line_map;
pub mod matching;
pub mod metrics;
pub mod msac;
mod optim;
pub mod params;
pub mod pnp;
pub mod pose;
pub mod relocalise;
pub mod replay;
pub mod rotation_only;
pub mod two_view;
pub mod vo;

pub use camera::Distortion;
pub use error::{OdometryError, Result};
pub use features::GrayImage;
pub use hansel_core::CameraMount;
pub use line_map::LineMap;
pub use params::{Tracking, VoMethod, VoParams};
pub use pose::integration::PoseUncertainty;
pub use relocalise::{KeyframeMap, RelocParams, Relocalised};
pub use replay::{replay, replay_frames, ReplayReport};
pub use two_view::{two_view, two_view_with, TwoViewResult};
pub use vo::{MotionModel, NoUpdateReason, StepOutcome, VisualOdometry, VoStep};
