//! Decoding YOLOv8's output and non-maximum suppression: pure functions on slices.
//!
//! YOLOv8 (ultralytics' ONNX export) outputs 1 x (4 + C) x N: for each of the N
//! anchors (80 x 80 + 40 x 40 + 20 x 20 = 8400 at 640 x 640, strides 8, 16, 32),
//! rows 0..4 hold the box centre and size (cx, cy, w, h) in input pixels, already
//! decoded from the DFL distribution in the graph, and rows 4.. the C class scores
//! after the sigmoid. There is no objectness row (YOLOv5 had one). An anchor is a
//! candidate when its best class scores above the confidence threshold
//! (ultralytics: `scores.amax(1) > conf`); candidates then go through class-aware
//! greedy NMS (a box is suppressed by a higher-scored box of the same class with IoU
//! above the NMS threshold, as torchvision's `batched_nms`).

use hansel_core::PixelBox;

use crate::error::{DetectError, Result};

/// The model-input strides of YOLOv8's three heads (P3, P4, P5).
pub const STRIDES: [u32; 3] = [8, 16, 32];

/// The number of anchors of a `w x h` input: one per cell of each head's grid.
pub fn anchor_count(w: u32, h: u32) -> usize {
    STRIDES
        .iter()
        .map(|s| (w / s) as usize * (h / s) as usize)
        .sum()
}

/// A decoded box, in model-input pixels until mapped back.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    pub class_id: u32,
    pub score: f32,
    pub bbox: PixelBox,
}

/// A view of one YOLOv8 output, checked against its shape.
#[derive(Clone, Copy, Debug)]
pub struct YoloOutput<'a> {
    data: &'a [f32],
    classes: usize,
    anchors: usize,
}

impl<'a> YoloOutput<'a> {
    /// `data` in the layout of `shape`, which must be 1 x (4 + C) x N with C >= 1 and,
    /// when `expected_anchors` is given, N equal to it.
    pub fn new(
        data: &'a [f32],
        shape: &[usize],
        expected_anchors: Option<usize>,
    ) -> Result<YoloOutput<'a>> {
        let expected = || match expected_anchors {
            Some(n) => format!("1 x (4 + classes) x {n}"),
            None => "1 x (4 + classes) x anchors".to_owned(),
        };
        let got = || {
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(" x ")
        };
        let ok = shape.len() == 3
            && shape[0] == 1
            && shape[1] > 4
            && shape[2] > 0
            && expected_anchors.is_none_or(|n| shape[2] == n);
        if !ok {
            return Err(DetectError::OutputShape {
                expected: expected(),
                got: got(),
            });
        }
        if data.len() != shape[1] * shape[2] {
            return Err(DetectError::OutputShape {
                expected: format!("{} floats for {}", shape[1] * shape[2], got()),
                got: format!("{} floats", data.len()),
            });
        }
        Ok(YoloOutput {
            data,
            classes: shape[1] - 4,
            anchors: shape[2],
        })
    }

    pub fn classes(&self) -> usize {
        self.classes
    }
    pub fn anchors(&self) -> usize {
        self.anchors
    }
    /// Row `r` (0..4 box, 4.. classes): one value per anchor.
    pub fn row(&self, r: usize) -> &'a [f32] {
        &self.data[r * self.anchors..(r + 1) * self.anchors]
    }
}

/// Appends to `out` every anchor whose best class scores above `conf_thresh`, as a
/// corner box in model pixels. Non-finite boxes and scores are skipped.
pub fn decode(output: &YoloOutput, conf_thresh: f32, out: &mut Vec<Candidate>) {
    let n = output.anchors;
    let (cx, cy, w, h) = (output.row(0), output.row(1), output.row(2), output.row(3));
    for a in 0..n {
        let mut best = f32::NEG_INFINITY;
        let mut best_c = 0;
        for c in 0..output.classes {
            let s = output.data[(4 + c) * n + a];
            if s > best {
                best = s;
                best_c = c;
            }
        }
        // (`best` is never NaN: a NaN score never wins the comparison above.)
        if best <= conf_thresh || !best.is_finite() {
            continue;
        }
        let (hw, hh) = (0.5 * w[a], 0.5 * h[a]);
        let bbox = PixelBox {
            x0: cx[a] - hw,
            y0: cy[a] - hh,
            x1: cx[a] + hw,
            y1: cy[a] + hh,
        };
        if ![bbox.x0, bbox.y0, bbox.x1, bbox.y1]
            .iter()
            .all(|v| v.is_finite())
        {
            continue;
        }
        out.push(Candidate {
            class_id: best_c as u32,
            score: best,
            bbox,
        });
    }
}

/// Class-aware greedy NMS in place: keeps, highest score first (ties by position in
/// the input, so the result is deterministic), each candidate whose IoU with every
/// kept candidate of its class is at most `iou_thresh`; at most `max_detections`.
pub fn nms(candidates: &mut Vec<Candidate>, iou_thresh: f32, max_detections: usize) {
    // A stable sort: equal scores keep anchor order.
    candidates.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept = 0;
    for i in 0..candidates.len() {
        if kept == max_detections {
            break;
        }
        let c = candidates[i];
        let suppressed = candidates[..kept]
            .iter()
            .any(|k| k.class_id == c.class_id && k.bbox.iou(&c.bbox) > iou_thresh);
        if !suppressed {
            candidates[kept] = c;
            kept += 1;
        }
    }
    candidates.truncate(kept);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1 x (4 + classes) x n output with the given anchors set; others score 0.
    fn output(classes: usize, n: usize, set: &[(usize, [f32; 4], usize, f32)]) -> Vec<f32> {
        let mut d = vec![0.0; (4 + classes) * n];
        for &(a, b, c, s) in set {
            for (r, v) in b.iter().enumerate() {
                d[r * n + a] = *v;
            }
            d[(4 + c) * n + a] = s;
        }
        d
    }

    #[test]
    fn anchor_counts_are_yolov8s() {
        assert_eq!(anchor_count(640, 640), 8400);
        assert_eq!(anchor_count(320, 320), 2100);
        assert_eq!(anchor_count(480, 480), 4725);
        assert_eq!(anchor_count(640, 384), 80 * 48 + 40 * 24 + 20 * 12);
    }

    #[test]
    fn decodes_centre_size_to_corners_above_the_threshold_only() {
        let d = output(
            3,
            6,
            &[
                (1, [100.0, 50.0, 20.0, 10.0], 2, 0.9),
                (3, [10.0, 10.0, 4.0, 4.0], 0, 0.35), // not above 0.35
                (4, [30.0, 40.0, 8.0, 6.0], 1, 0.36),
                (5, [f32::NAN, 40.0, 8.0, 6.0], 1, 0.99),
            ],
        );
        let o = YoloOutput::new(&d, &[1, 7, 6], Some(6)).unwrap();
        let mut c = Vec::new();
        decode(&o, 0.35, &mut c);
        assert_eq!(
            c,
            [
                Candidate {
                    class_id: 2,
                    score: 0.9,
                    bbox: PixelBox {
                        x0: 90.0,
                        y0: 45.0,
                        x1: 110.0,
                        y1: 55.0
                    }
                },
                Candidate {
                    class_id: 1,
                    score: 0.36,
                    bbox: PixelBox {
                        x0: 26.0,
                        y0: 37.0,
                        x1: 34.0,
                        y1: 43.0
                    }
                },
            ]
        );
    }

    #[test]
    fn the_best_class_of_an_anchor_wins() {
        let mut d = output(3, 2, &[(0, [10.0, 10.0, 2.0, 2.0], 0, 0.5)]);
        d[(4 + 2) * 2] = 0.7;
        let o = YoloOutput::new(&d, &[1, 7, 2], None).unwrap();
        let mut c = Vec::new();
        decode(&o, 0.35, &mut c);
        assert_eq!((c.len(), c[0].class_id, c[0].score), (1, 2, 0.7));
    }

    #[test]
    fn nms_suppresses_overlaps_of_one_class_only() {
        let b = |x0: f32, s: f32, class_id: u32| Candidate {
            class_id,
            score: s,
            bbox: PixelBox {
                x0,
                y0: 0.0,
                x1: x0 + 10.0,
                y1: 10.0,
            },
        };
        // IoU of boxes shifted by 2: 80 / 120 = 0.67; shifted by 6: 40 / 160 = 0.25.
        let mut c = vec![
            b(2.0, 0.8, 0),
            b(0.0, 0.9, 0),
            b(6.0, 0.7, 0),
            b(0.0, 0.6, 1),
            b(1.0, 0.5, 1),
        ];
        nms(&mut c, 0.45, 300);
        assert_eq!(c, [b(0.0, 0.9, 0), b(6.0, 0.7, 0), b(0.0, 0.6, 1)]);
        let mut c = vec![b(0.0, 0.9, 0), b(20.0, 0.8, 0), b(40.0, 0.7, 0)];
        nms(&mut c, 0.45, 2);
        assert_eq!(c, [b(0.0, 0.9, 0), b(20.0, 0.8, 0)]);
        let mut empty = Vec::new();
        nms(&mut empty, 0.45, 10);
        assert!(empty.is_empty());
    }

    #[test]
    fn a_wrong_shape_names_expected_and_got() {
        let d = vec![0.0; 70];
        let e = YoloOutput::new(&d, &[1, 10, 7], Some(8400))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "YOLOv8 output must be 1 x (4 + classes) x 8400, got 1 x 10 x 7"
        );
        let e = YoloOutput::new(&d, &[70], None).unwrap_err().to_string();
        assert!(e.contains("got 70"), "{e}");
        assert!(YoloOutput::new(&d, &[1, 4, 70], None).is_err());
        assert!(YoloOutput::new(&d[..69], &[1, 10, 7], None).is_err());
    }
}
