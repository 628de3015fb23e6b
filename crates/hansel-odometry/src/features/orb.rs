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

/// The blurred image is followed by this many zero bytes, so that every descriptor
/// patch is a `&[u8; PATCH_SPAN]` indexed by `u16` offsets (no bounds checks).
const PATCH_SPAN: usize = 1 << 16;
/// Largest pattern offset (px) after the -1 deg rotation; checked in `new`.
const PATCH_RADIUS: usize = 16;

/// Computes ORB descriptors at supplied corners; owns its blurred image.
#[derive(Clone, Debug)]
pub struct OrbExtractor {
    offsets: [(isize, isize); 512],
    width: usize,
    height: usize,
    /// `offsets` as linear offsets from the patch corner (-16, -16) for `width`,
    /// (p0, p1) of bit i at 2i, 2i + 1; empty when the patch does not fit PATCH_SPAN.
    linear: Vec<u16>,
    blurred: Vec<u8>,
    /// Ring of seven horizontally smoothed rows (slot = row % 7).
    ring: Vec<u32>,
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
        assert!(offsets
            .iter()
            .all(|&(x, y)| x.unsigned_abs() <= PATCH_RADIUS && y.unsigned_abs() <= PATCH_RADIUS));
        OrbExtractor {
            offsets,
            width: 0,
            height: 0,
            linear: Vec::new(),
            blurred: Vec::new(),
            ring: Vec::new(),
        }
    }

    fn resize(&mut self, w: usize, h: usize) {
        if (self.width, self.height) == (w, h) && self.blurred.len() == w * h + PATCH_SPAN {
            return;
        }
        self.width = w;
        self.height = h;
        self.blurred = vec![0; w * h + PATCH_SPAN];
        self.ring = vec![0; 7 * w];
        self.linear.clear();
        let r = PATCH_RADIUS as isize;
        // Largest offset 32 w + 32: inside the span and a u16.
        if 2 * PATCH_RADIUS * w + 2 * PATCH_RADIUS < PATCH_SPAN {
            self.linear.extend(
                self.offsets
                    .iter()
                    .map(|&(x, y)| ((y + r) * w as isize + (x + r)) as u16),
            );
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

    /// Horizontal pass of image row `y` into ring slot `y % 7`: 8 fractional bits,
    /// (sum_k g_k I[x + k - 3] + 8) >> 4, the taps paired by symmetry (same integers).
    #[inline(always)]
    fn blur_row(&mut self, src: &[u8], y: usize) {
        let (w, r) = (self.width, BLUR_RADIUS);
        let s = &src[y * w..][..w];
        let d = &mut self.ring[(y % 7) * w..][..w];
        let [g0, g1, g2, g3, ..] = GAUSS7;
        for x in r..w - r {
            let acc = g0 * (s[x - 3] as u32 + s[x + 3] as u32)
                + g1 * (s[x - 2] as u32 + s[x + 2] as u32)
                + g2 * (s[x - 1] as u32 + s[x + 1] as u32)
                + g3 * s[x] as u32;
            d[x] = (acc + 8) >> 4;
        }
    }

    #[inline(always)]
    fn blur_impl(&mut self, img: &GrayImage) {
        let (w, h) = (img.width, img.height);
        let r = BLUR_RADIUS;
        let src = &img.data;
        if w <= 2 * r || h <= 2 * r {
            self.blurred[..w * h].copy_from_slice(src);
            return;
        }
        // Border: rows 0..3 and h-3..h, columns 0..3 and w-3..w are copied.
        self.blurred[..r * w].copy_from_slice(&src[..r * w]);
        self.blurred[(h - r) * w..w * h].copy_from_slice(&src[(h - r) * w..]);
        for y in 0..2 * r {
            self.blur_row(src, y);
        }
        let [g0, g1, g2, g3, ..] = GAUSS7;
        for y in r..h - r {
            self.blur_row(src, y + r);
            let t = |k: usize| &self.ring[((y + k - r) % 7) * w..][..w];
            let (t0, t1, t2, t3, t4, t5, t6) = (t(0), t(1), t(2), t(3), t(4), t(5), t(6));
            let row = y * w;
            let dst = &mut self.blurred[row..][..w];
            dst[..r].copy_from_slice(&src[row..row + r]);
            dst[w - r..].copy_from_slice(&src[row + w - r..row + w]);
            for x in r..w - r {
                let a = (1 << 19)
                    + g0 * (t0[x] + t6[x])
                    + g1 * (t1[x] + t5[x])
                    + g2 * (t2[x] + t4[x])
                    + g3 * t3[x];
                dst[x] = (a >> 20) as u8;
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
        self.resize(w, h);
        self.blur(img);
        let (lo, hix, hiy) = (
            ORB_EDGE as f32,
            (w - ORB_EDGE) as f32,
            (h - ORB_EDGE) as f32,
        );
        let corner_of = |c: &Corner| (cv_round(c.x) as usize, cv_round(c.y) as usize);
        for c in corners {
            // runByImageBorder: keep lo <= x < w - lo, same for y.
            if !(c.x >= lo && c.x < hix && c.y >= lo && c.y < hiy) {
                continue;
            }
            let (cx, cy) = corner_of(c);
            let mut d = [0u64; 4];
            if self.linear.len() == 512 {
                // The patch from (cx - 16, cy - 16) on: PATCH_SPAN bytes exist past any
                // pixel (the zero padding), and every u16 offset is inside it.
                let start = (cy - PATCH_RADIUS) * w + cx - PATCH_RADIUS;
                let patch: &[u8; PATCH_SPAN] =
                    self.blurred[start..start + PATCH_SPAN].try_into().unwrap();
                let lin: &[u16; 512] = self.linear[..].try_into().unwrap();
                for (word, pairs) in d.iter_mut().zip(lin.chunks_exact(128)) {
                    let mut v = 0u64;
                    for j in 0..64 {
                        let (o0, o1) = (pairs[2 * j], pairs[2 * j + 1]);
                        v |= ((patch[o0 as usize] < patch[o1 as usize]) as u64) << j;
                    }
                    *word = v;
                }
            } else {
                let center = (cy * w + cx) as isize;
                for i in 0..256 {
                    let (x0, y0) = self.offsets[2 * i];
                    let (x1, y1) = self.offsets[2 * i + 1];
                    let v0 = self.blurred[(center + y0 * w as isize + x0) as usize];
                    let v1 = self.blurred[(center + y1 * w as isize + x1) as usize];
                    d[i >> 6] |= ((v0 < v1) as u64) << (i & 63);
                }
            }
            kept.push(*c);
            desc.push(d);
        }
    }

    /// The smoothed image of the last [`OrbExtractor::compute`] call.
    pub fn blurred(&self) -> &[u8] {
        &self.blurred[..self.width * self.height]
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
        // The portable blur gives the same image, and the checked descriptor path (wide
        // images) the same bits.
        let fast = e.blurred().to_vec();
        let mut p = OrbExtractor::new();
        p.resize(w, h);
        p.blur_impl(&img);
        assert_eq!(p.blurred(), &fast[..]);
        // compute() re-derives `linear` only on a size change, so force the checked path.
        let mut q = OrbExtractor::new();
        q.resize(w, h);
        q.linear.clear();
        let (mut k3, mut d3) = (vec![], vec![]);
        q.compute(&img, &corners, &mut k3, &mut d3);
        assert_eq!(d3, desc);
    }
}
