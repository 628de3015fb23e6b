//! # hansel-perception
//!
//! The Analyze phase's perception, as the paper's Section "Phase 2: State Estimation"
//! describes it:
//!
//! * the **depth-gated line tracker** ([`line_tracker`]): the hue model h*
//!   ([`hue_model`], Eq. ema), the per-row floor model with its plane fit and floor gate
//!   ([`floor_model`], Eq. row_ema), and the near mask
//!   `M_near = medBlur(M_color AND M_floor)` (Eq. mask) with the far-field fallback,
//!   and the near blob's line on the floor ([`floor_line`], hansel's addition);
//! * the **depth-fused obstacle detector**: geometric obstacles from depth residuals
//!   ([`obstacles`]) fused with semantic boxes from any [`hansel_core::Detector`] and
//!   ranked by distance ([`fusion`]).
//!
//! The image kernels reproduce OpenCV exactly ([`hsv`]: `cvtColor(RGB2HSV)`, `inRange`;
//! [`median_blur`]: `medianBlur`; [`components`]: `connectedComponentsWithStats`), as
//! the parity tests against recorded OpenCV output show. The behaviour follows the
//! Python + OpenCV reference tick in `shared/reference/tick.py` wherever the paper is
//! silent. [`Perception`] runs a whole frame; the stages stay separately callable.

pub mod acquisition;
pub mod components;
pub mod error;
pub mod floor_line;
pub mod floor_model;
pub mod fusion;
pub mod hsv;
pub mod hue_model;
pub mod line_tracker;
pub mod median_blur;
pub mod object_foot;
pub mod obstacles;
pub mod params;
pub(crate) mod row_stats;

use hansel_core::{CameraMount, Detections, Intrinsics, RgbdFrame};

pub use components::{ComponentStats, ConnectedComponents, PixelRect};
pub use error::PerceptionError;
pub use floor_line::{FloorLine, FloorPoints, NearLine};
pub use floor_model::{FloorModel, FloorPlane};
pub use line_tracker::{BlobStats, Confirmation, LineObservation, LineSource, LineTracker};
pub use obstacles::{DepthGap, Obstacle, ObstacleDetector, ObstacleReport, ObstacleSource, Side};
pub use params::{FloorGate, HueSeed, PerceptionParams, TrackerMode};

/// The whole perception stage of one tick: line tracker, then obstacle detector.
#[derive(Clone, Debug)]
pub struct Perception {
    pub tracker: LineTracker,
    pub obstacles: ObstacleDetector,
}

impl Perception {
    /// Perception for camera `k` on `mount`, with `params` stated for the reference
    /// camera ([`PerceptionParams::for_camera`]).
    pub fn new(
        params: PerceptionParams,
        k: &Intrinsics,
        mount: &CameraMount,
    ) -> Result<Perception, PerceptionError> {
        Ok(Perception {
            tracker: LineTracker::new(params.clone(), k, mount)?,
            obstacles: ObstacleDetector::new(params, k)?,
        })
    }

    pub fn reset(&mut self) {
        self.tracker.reset();
        self.obstacles.reset();
    }

    /// One frame: the line observation, and the ranked obstacles written into the
    /// caller's `report` (cleared first). `detections` are this frame's semantic boxes.
    pub fn process(
        &mut self,
        frame: &RgbdFrame,
        mode: TrackerMode,
        detections: Option<&Detections>,
        report: &mut ObstacleReport,
    ) -> Result<LineObservation, PerceptionError> {
        report.clear();
        let line = self.tracker.process(frame, mode)?;
        self.obstacle_stage(frame, detections, report)?;
        Ok(line)
    }

    /// Stage "obstacles" alone (after the tracker's stages ran on `frame`).
    pub fn obstacle_stage(
        &mut self,
        frame: &RgbdFrame,
        detections: Option<&Detections>,
        report: &mut ObstacleReport,
    ) -> Result<(), PerceptionError> {
        self.obstacles
            .geometric(frame, self.tracker.floor_model(), report)?;
        if let Some(d) = detections {
            self.obstacles.semantic(frame, d, report)?;
        }
        fusion::rank(&mut report.obstacles);
        Ok(())
    }
}
