//! `hansel detect`: a YOLOv8 ONNX model on images, boxes as JSON; and the semantic
//! channel options of `hansel run` (`--detector PATH`, deterministic schedule).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use hansel_control::Controller;
use hansel_core::{pngio, Detection, RgbdFrame};
use hansel_detect::{
    BackendKind, ScheduledDetector, SemanticChannel, YoloConfig, YoloDetector, DEFAULT_MAX_AGE_S,
    YOLO_CONF_THRESH, YOLO_NMS_THRESH,
};

/// The model options shared by `hansel detect` and `hansel run --detector`.
#[derive(clap::Args, Clone, Debug)]
pub struct ModelArgs {
    /// Confidence threshold (the paper's YOLO_CONF_THRESH).
    #[arg(long, default_value_t = YOLO_CONF_THRESH)]
    pub conf: f32,
    /// Class-aware NMS IoU threshold (the paper's YOLO_NMS_THRESH).
    #[arg(long, default_value_t = YOLO_NMS_THRESH)]
    pub nms: f32,
    /// Force a square input size (320, 480, 640) on a model whose input is open;
    /// default: the model's own.
    #[arg(long)]
    pub input_size: Option<u32>,
    /// tract (pure Rust) or ort (onnxruntime; needs the `ort` feature and
    /// ORT_DYLIB_PATH=/path/to/libonnxruntime.so).
    #[arg(long, default_value = "tract")]
    pub backend: String,
}

impl ModelArgs {
    pub fn load(&self, path: &Path) -> Result<YoloDetector> {
        let backend = BackendKind::parse(&self.backend)
            .with_context(|| format!("--backend {:?}: expected tract or ort", self.backend))?;
        let cfg = YoloConfig {
            conf_thresh: self.conf,
            nms_thresh: self.nms,
            input_size: self.input_size,
            backend,
            ..YoloConfig::default()
        };
        YoloDetector::load(path, cfg).with_context(|| format!("loading {}", path.display()))
    }
}

#[derive(clap::Args, Debug)]
pub struct DetectArgs {
    /// The YOLOv8 ONNX model (ultralytics export: 1 x 3 x S x S in, 1 x (4 + C) x N out).
    #[arg(long)]
    pub model: PathBuf,
    /// PNG images.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Also write each image with its boxes drawn to DIR/<name>.png.
    #[arg(long)]
    pub draw: Option<PathBuf>,
    #[command(flatten)]
    pub model_args: ModelArgs,
}

/// Prints one JSON object a line, one line an image.
pub fn detect(a: &DetectArgs) -> Result<()> {
    let mut det = a.model_args.load(&a.model)?;
    if let Some(d) = &a.draw {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let mut boxes = Vec::new();
    for path in &a.images {
        let img = pngio::read_rgb8(path)?;
        det.detect_rgb(&img.data, img.width, img.height, &mut boxes)
            .with_context(|| format!("detecting in {}", path.display()))?;
        let items: Vec<_> = boxes
            .iter()
            .map(|d| {
                serde_json::json!({
                    "class_id": d.class_id, "class_name": d.class_name, "confidence": d.score,
                    "x0": d.bbox.x0, "y0": d.bbox.y0, "x1": d.bbox.x1, "y1": d.bbox.y1,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "path": path, "width": img.width, "height": img.height, "boxes": items,
            })
        );
        if let Some(dir) = &a.draw {
            let mut rgb = img.data.clone();
            draw_boxes(&mut rgb, img.width, img.height, &boxes);
            let name = path
                .file_stem()
                .map_or("image".into(), |s| s.to_string_lossy());
            pngio::write_rgb8(
                &dir.join(format!("{name}.png")),
                img.width,
                img.height,
                &rgb,
            )?;
        }
    }
    Ok(())
}

/// A colour per class, bright enough on any background.
fn class_colour(class_id: u32) -> [u8; 3] {
    const P: [[u8; 3]; 8] = [
        [255, 56, 56],
        [255, 157, 151],
        [255, 112, 31],
        [255, 178, 29],
        [207, 210, 49],
        [72, 249, 10],
        [26, 147, 52],
        [0, 212, 187],
    ];
    P[class_id as usize % P.len()]
}

/// Draws each box as a 2-pixel frame, with a bar above it as long as its confidence.
pub fn draw_boxes(rgb: &mut [u8], width: u32, height: u32, boxes: &[Detection]) {
    let (w, h) = (width as i64, height as i64);
    let mut put = |x: i64, y: i64, c: [u8; 3]| {
        if (0..w).contains(&x) && (0..h).contains(&y) {
            let i = 3 * (y * w + x) as usize;
            rgb[i..i + 3].copy_from_slice(&c);
        }
    };
    for d in boxes {
        let c = class_colour(d.class_id);
        let (x0, y0) = (d.bbox.x0.floor() as i64, d.bbox.y0.floor() as i64);
        let (x1, y1) = (d.bbox.x1.ceil() as i64 - 1, d.bbox.y1.ceil() as i64 - 1);
        for t in 0..2 {
            for x in x0..=x1 {
                put(x, y0 + t, c);
                put(x, y1 - t, c);
            }
            for y in y0..=y1 {
                put(x0 + t, y, c);
                put(x1 - t, y, c);
            }
        }
        let bar = ((x1 - x0) as f32 * d.score.clamp(0.0, 1.0)) as i64;
        for y in (y0 - 4).max(0)..y0.max(0) {
            for x in x0..x0 + bar {
                put(x, y, c);
            }
        }
    }
}

/// `hansel run`'s semantic channel: a model run on a deterministic schedule in
/// simulated time (see hansel_detect::ScheduledDetector).
#[derive(clap::Args, Clone, Debug)]
pub struct RunDetectorArgs {
    /// YOLOv8 ONNX model for the semantic obstacle channel (default: none).
    #[arg(long)]
    pub detector: Option<PathBuf>,
    /// Run the detector on every K-th tick (when no run is in flight).
    #[arg(long, default_value_t = 4)]
    pub detector_every: u32,
    /// A result becomes visible L ticks (of 50 ms) after its frame; 8 is tract at
    /// 640 here, 2 tract at 320 or onnxruntime at 640.
    #[arg(long, default_value_t = 2)]
    pub detector_latency_ticks: u32,
    /// Results whose frame is older than this (seconds, frame stamps) are ignored.
    #[arg(long, default_value_t = DEFAULT_MAX_AGE_S)]
    pub detector_max_age: f64,
    #[command(flatten)]
    pub model_args: ModelArgs,
}

/// A channel and what the tick does with it.
pub struct RunDetector {
    channel: Box<dyn SemanticChannel>,
}

impl RunDetectorArgs {
    pub fn build(&self) -> Result<Option<RunDetector>> {
        let Some(path) = &self.detector else {
            return Ok(None);
        };
        if self.detector_every == 0 {
            bail!("--detector-every must be at least 1");
        }
        let det = self.model_args.load(path)?;
        let ch = ScheduledDetector::new(
            det,
            self.detector_every,
            self.detector_latency_ticks,
            self.detector_max_age,
        )?;
        Ok(Some(RunDetector {
            channel: Box::new(ch),
        }))
    }
}

impl RunDetector {
    /// Before the controller ticks on `frame`: offer it, and hand a fresh result over.
    pub fn before_tick(&mut self, frame: &RgbdFrame, controller: &mut Controller) {
        self.channel.offer(frame);
        if let Some(d) = self.channel.take_fresh(frame.stamp) {
            controller.set_detections(d);
        }
    }

    pub fn stats(&self) -> serde_json::Value {
        serde_json::to_value(self.channel.stats()).unwrap_or_default()
    }
}
