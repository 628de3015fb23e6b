//! hansel's semantic channel: a YOLOv8 ONNX detector behind
//! [`hansel_core::Detector`], and the machinery that runs it off the 50 ms tick.
//!
//! - [`letterbox`], [`decode`], [`names`]: pure functions (no model needed): fitting
//!   a frame into the model input and mapping boxes back, decoding the
//!   1 x (4 + classes) x N output, class-aware NMS, class names from the metadata.
//! - [`YoloDetector`]: loads a model with tract (pure Rust, default feature `tract`)
//!   or onnxruntime (`ort`, feature `ort`, loaded at run time from ORT_DYLIB_PATH).
//! - [`channel`]: [`BackgroundDetector`] (own thread, the robot) and
//!   [`ScheduledDetector`] (simulated time, reproducible campaigns), both
//!   [`SemanticChannel`]s: offer the frame, take the newest fresh result.
//!
//! Why a crate of its own rather than a module of hansel-perception (where the
//! design first put it): the controller depends on hansel-perception, and tract-onnx
//! is the heaviest dependency of the workspace (12 CPU-minutes of build here).
//! Cargo unifies features across a workspace build, so a default-on feature inside
//! hansel-perception would compile tract into every `cargo build` of the controller
//! unless each dependent turned it off. As a separate crate, depending only on
//! hansel-core, the controller and everything robot-side build without it, and only
//! the binaries that load models (`hansel detect`, `hansel run --detector`) pay for
//! it. Without the `tract` feature this crate still provides the pure functions and
//! the channels.

pub mod backend;
pub mod channel;
pub mod decode;
pub mod error;
pub mod letterbox;
pub mod names;
#[cfg(feature = "ort")]
mod ort_backend;
#[cfg(feature = "tract")]
mod tract_backend;
pub mod yolo;

pub use backend::BackendKind;
pub use channel::{
    BackgroundDetector, ChannelStats, ScheduledDetector, SemanticChannel, DEFAULT_MAX_AGE_S,
};
pub use decode::{anchor_count, Candidate, YoloOutput};
pub use error::{DetectError, Result};
pub use letterbox::Letterbox;
pub use names::{class_names, parse_names_dict, COCO_NAMES};
pub use yolo::{YoloConfig, YoloDetector, YOLO_CONF_THRESH, YOLO_NMS_THRESH};
