//! Semantic detections: the boxes an object detector (YOLOv8n on the robot, a
//! recognition sensor in the simulator) reports for a frame. The trait lives here, in
//! the vocabulary crate, so that the simulator can implement it without depending on
//! the perception crate, and the perception crate can fuse any implementation.

use serde::{Deserialize, Serialize};

use crate::{RgbdFrame, Stamp};

/// An axis-aligned box in frame pixels: `x0 <= x < x1`, `y0 <= y < y1` (floats, as
/// detectors report sub-pixel boxes).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PixelBox {
    pub x0: f32,
    pub y0: f32,
    pub x1: f32,
    pub y1: f32,
}

impl PixelBox {
    pub fn width(&self) -> f32 {
        (self.x1 - self.x0).max(0.0)
    }
    pub fn height(&self) -> f32 {
        (self.y1 - self.y0).max(0.0)
    }
    pub fn area(&self) -> f32 {
        self.width() * self.height()
    }
    /// Intersection over union (0 when either box is empty).
    pub fn iou(&self, o: &PixelBox) -> f32 {
        let iw = (self.x1.min(o.x1) - self.x0.max(o.x0)).max(0.0);
        let ih = (self.y1.min(o.y1) - self.y0.max(o.y0)).max(0.0);
        let inter = iw * ih;
        let uni = self.area() + o.area() - inter;
        if uni > 0.0 {
            inter / uni
        } else {
            0.0
        }
    }
}

/// One detected object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// Class index (COCO's 80 for YOLOv8 models unless the model says otherwise).
    pub class_id: u32,
    pub class_name: String,
    /// Confidence in [0, 1].
    pub score: f32,
    pub bbox: PixelBox,
}

/// The detections of one frame, stamped with that frame's stamp: a consumer uses the
/// stamp to drop results that are too old to fuse with the current depth.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Detections {
    pub stamp: Stamp,
    pub items: Vec<Detection>,
}

/// Anything that turns a frame into semantic boxes.
pub trait Detector {
    type Error: std::error::Error + Send + Sync + 'static;
    fn detect(&mut self, frame: &RgbdFrame) -> Result<Detections, Self::Error>;
}
