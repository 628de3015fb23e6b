//! ORB descriptors (Rublee et al. 2011) at given corners, the paper's VO step (ii).
//!
//! As OpenCV's `ORB::compute` on keypoints of size 31 with angle -1 (the reference
//! converts GFTT corners with `KeyPoint_convert(pts, 31)`; ORB does not compute an
//! orientation for supplied keypoints):
//! 1. Keypoints closer than `edgeThreshold = 31` px to the border are dropped
//!    (`KeyPointsFilter::runByImageBorder`).
//! 2. The image is smoothed with a 7 x 7 Gaussian, sigma 2 (`GaussianBlur`).
//! 3. Bit i of the 256-bit descriptor is `I(c + p0_i) < I(c + p1_i)` for the learned
//!    pattern `bit_pattern_31_`, each offset rotated by the keypoint angle and rounded
//!    (`cvRound`). OpenCV uses the angle -1 deg as given, so the pattern is rotated by
//!    -1 deg; hansel does the same (the rotated offsets are computed once).
//!
//! Parity: the Gaussian is applied in 12-bit fixed point (OpenCV: 16-bit fixed point),
//! so a comparison of two nearly equal smoothed pixels can flip; the rest is exact.
//!
//! Why not kornia's ORB: `OrbDetector::extract` detects its own FAST keypoints on a
//! pyramid and computes orientation; its descriptor at given corners is not exposed,
//! and the pattern table is private (transcribed in `pattern.rs`).

use super::pattern::BIT_PATTERN_31;
use super::{Corner, GrayImage};

/// A 256-bit binary descriptor, bit i of byte j of OpenCV's layout is bit 8j + i here.
pub type Descriptor = [u64; 4];

/// OpenCV's `edgeThreshold` and `patchSize` (31): keypoints nearer the border are dropped.
pub const ORB_EDGE: usize = 31;
/// The angle OpenCV's `KeyPoint_convert` leaves on a keypoint (deg): "not computed".
const OPENCV_UNSET_ANGLE_DEG: f32 = -1.0;
/// 7-tap Gaussian, sigma 2, in 12-bit fixed point (sum 4096).
const GAUSS7: [u32; 7] = [287, 537, 781, 886, 781, 537, 287];
const BLUR_RADIUS: usize = 3;

/// Computes ORB descriptors at supplied corners; owns its blurred image.
#[derive(Clone, Debug)]
pub struct OrbExtractor {
    offsets: [(isize, isize); 512],
    width: usize,
    blurred: Vec<u8>,
    tmp: Vec<u16>,
    acc: Vec<u32>,
}

impl Default for OrbExtractor {
    fn default() -> Self {
        OrbExtractor::new()
    }
}

/// OpenCV's `cvRound`: round half to even.
#[inline]
fn cv_round(v: f32) -> isize {
    v.round_ties_even() as isize
}

impl OrbExtractor {
    pub fn new() -> OrbExtractor {
        let ang = OPENCV_UNSET_ANGLE_DEG * (std::f32::consts::PI / 180.0);
        let (b, a) = ang.sin_cos();
        let mut offsets = [(0isize, 0isize); 512];
        for (i, p) in BIT_PATTERN_31.iter().enumerate() {
            for k in 0..2 {
                let (px, py) = (p[2 * k] as f32, p[2 * k + 1] as f32);
                offsets[2 * i + k] = (cv_round(px * a - py * b), cv_round(px * b + py * a));
            }
        }
        OrbExtractor {
            offsets,
            width: 0,
            blurred: Vec::new(),
            tmp: Vec::new(),
            acc: Vec::new(),
        }
    }

    /// Gaussian 7 x 7, sigma 2, separable. Only pixels at least 3 px inside the image
    /// are smoothed (the rest are copied): descriptors sample no nearer than
    /// `ORB_EDGE - 16` px to the border.
    fn blur(&mut self, img: &GrayImage) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { self.blur_avx2(img) };
                return;
            }
        }
        self.blur_impl(img)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn blur_avx2(&mut self, img: &GrayImage) {
        self.blur_impl(img)
    }

    #[inline(always)]
    fn blur_impl(&mut self, img: &GrayImage) {
        let (w, h) = (img.width, img.height);
        self.width = w;
        self.blurred.clear();
        self.blurred.extend_from_slice(&img.data);
        self.tmp.clear();
        self.tmp.resize(w * h, 0);
        if w <= 2 * BLUR_RADIUS || h <= 2 * BLUR_RADIUS {
            return;
        }
        let r = BLUR_RADIUS;
        for y in 0..h {
            let src = &img.data[y * w..(y + 1) * w];
            let dst = &mut self.tmp[y * w..(y + 1) * w];
            for x in r..w - r {
                let acc: u32 = GAUSS7
                    .iter()
                    .zip(&src[x - r..x + r + 1])
                    .map(|(&g, &v)| g * v as u32)
                    .sum();
                dst[x] = ((acc + 8) >> 4) as u16; // 8 fractional bits
            }
        }
        // Vertical pass row by row (vectorises across x).
        self.acc.clear();
        self.acc.resize(w, 0);
        for y in r..h - r {
            self.acc.fill(1 << 19);
            for (k, &g) in GAUSS7.iter().enumerate() {
                let src = &self.tmp[(y + k - r) * w..][..w];
                for (a, &v) in self.acc.iter_mut().zip(src) {
                    *a += g * v as u32;
                }
            }
            let dst = &mut self.blurred[y * w..][..w];
            for (d, &a) in dst[r..w - r].iter_mut().zip(&self.acc[r..w - r]) {
                *d = (a >> 20) as u8;
            }
        }
    }

    /// Computes descriptors for `corners` that lie at least [`ORB_EDGE`] px inside the
    /// image; `kept` receives those corners and `desc` their descriptors (both cleared).
    pub fn compute(
        &mut self,
        img: &GrayImage,
        corners: &[Corner],
        kept: &mut Vec<Corner>,
        desc: &mut Vec<Descriptor>,
    ) {
        kept.clear();
        desc.clear();
        let (w, h) = (img.width, img.height);
        if w <= 2 * ORB_EDGE || h <= 2 * ORB_EDGE || img.data.len() != w * h {
            return;
        }
        self.blur(img);
        let (lo, hix, hiy) = (
            ORB_EDGE as f32,
            (w - ORB_EDGE) as f32,
            (h - ORB_EDGE) as f32,
        );
        for c in corners {
            // runByImageBorder: keep lo <= x < w - lo, same for y.
            if !(c.x >= lo && c.x < hix && c.y >= lo && c.y < hiy) {
                continue;
            }
            let (cx, cy) = (cv_round(c.x), cv_round(c.y));
            let center = cy * w as isize + cx;
            let mut d = [0u64; 4];
            for i in 0..256 {
                let (x0, y0) = self.offsets[2 * i];
                let (x1, y1) = self.offsets[2 * i + 1];
                let v0 = self.blurred[(center + y0 * w as isize + x0) as usize];
                let v1 = self.blurred[(center + y1 * w as isize + x1) as usize];
                d[i >> 6] |= ((v0 < v1) as u64) << (i & 63);
            }
            kept.push(*c);
            desc.push(d);
        }
    }

    /// The smoothed image of the last [`OrbExtractor::compute`] call.
    pub fn blurred(&self) -> &[u8] {
        &self.blurred
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pattern_is_opencvs_and_offsets_stay_in_the_patch() {
        assert_eq!(BIT_PATTERN_31[0], [8, -3, 9, 5]);
        assert_eq!(BIT_PATTERN_31[255], [-1, -6, 0, -11]);
        let e = OrbExtractor::new();
        assert!(e
            .offsets
            .iter()
            .all(|&(x, y)| x.abs() <= 16 && y.abs() <= 16));
        let s: u32 = GAUSS7.iter().sum();
        assert_eq!(s, 4096);
    }

    #[test]
    fn border_corners_are_dropped_and_descriptors_are_deterministic() {
        let (w, h) = (120, 100);
        let data: Vec<u8> = (0..w * h)
            .map(|i| ((i * 2654435761usize) >> 13) as u8)
            .collect();
        let img = GrayImage::new(w, h, data).unwrap();
        let corners = [
            Corner {
                x: 30.0,
                y: 50.0,
                response: 1.0,
            },
            Corner {
                x: 31.0,
                y: 31.0,
                response: 1.0,
            },
            Corner {
                x: 88.0,
                y: 68.0,
                response: 1.0,
            },
            Corner {
                x: 89.0,
                y: 50.0,
                response: 1.0,
            },
            Corner {
                x: 60.0,
                y: 50.0,
                response: 1.0,
            },
        ];
        let mut e = OrbExtractor::new();
        let (mut kept, mut desc) = (vec![], vec![]);
        e.compute(&img, &corners, &mut kept, &mut desc);
        assert_eq!(kept.len(), 3);
        assert_eq!(desc.len(), 3);
        let again = desc.clone();
        e.compute(&img, &corners, &mut kept, &mut desc);
        assert_eq!(desc, again);
        // Random texture: descriptors of different places differ in about half the bits.
        let d: u32 = (0..4).map(|k| (desc[0][k] ^ desc[2][k]).count_ones()).sum();
        assert!((64..192).contains(&d), "{d}");
    }
}
