//! # hansel-core
//!
//! The vocabulary every other hansel crate speaks: an [`RgbdFrame`] with its [`Stamp`],
//! the pinhole [`Intrinsics`] of the paper's Eq. (focal), planar and spatial poses
//! ([`Pose2`], [`Pose3`]), the [`WheelCommand`] sent to the motors, the robot's body
//! and drive ([`RobotParams`]), the camera's [`CameraMount`], the control period, a
//! deterministic random number generator ([`rng::Rng`]) and readers and writers for the TUM RGB-D
//! layout ([`tum`]).
//!
//! Nothing here knows about the simulator or the controller; both depend on it.

pub mod command;
pub mod detection;
pub mod error;
pub mod frame;
pub mod intrinsics;
pub mod mount;
pub mod pngio;
pub mod pose;
pub mod rng;
pub mod robot;
pub mod stamp;
pub mod tum;

pub use command::WheelCommand;
pub use detection::{Detection, Detections, Detector, PixelBox};
pub use error::{CoreError, Shown};
pub use frame::{is_valid_depth, RgbdFrame, INVALID_DEPTH};
pub use intrinsics::Intrinsics;
pub use mount::CameraMount;
pub use pose::{Pose2, Pose3};
pub use robot::RobotParams;
pub use stamp::{Stamp, CONTROL_PERIOD};

/// Re-exported so that downstream crates use the same linear-algebra types.
pub use nalgebra;
