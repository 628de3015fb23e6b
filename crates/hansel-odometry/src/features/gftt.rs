//! Shi-Tomasi "good features to track" (Shi and Tomasi 1994), the paper's corner
//! detector (VO step (i)).
//!
//! Algorithm, as OpenCV's `goodFeaturesToTrack(max_corners, quality, min_distance)`
//! with its defaults (`blockSize = 3`, `ksize = 3`, no Harris, no sub-pixel step):
//! 1. Sobel derivatives Ix, Iy (3 x 3, BORDER_REFLECT_101).
//! 2. Structure tensor M = sum over a 3 x 3 block of [Ix^2, IxIy; IxIy, Iy^2]
//!    (unnormalised box filter, BORDER_REFLECT_101).
//! 3. Response (Eq. "Shi-Tomasi"): lambda_min(M) = (a + c)/2 - sqrt(((a - c)/2)^2 + b^2).
//! 4. Keep pixels with lambda_min > quality * max(lambda_min) that are 3 x 3 local maxima
//!    (OpenCV: threshold TOZERO, dilate, compare), excluding the 1-pixel image border.
//! 5. Sort by response, strongest first (ties: larger pixel index first, as OpenCV's
//!    `greaterThanPtr`), then greedily accept corners at least `min_distance` from every
//!    accepted one (a grid of `min_distance` cells), up to `max_corners`.
//!
//! Parity: derivatives and block sums are exact integers here, where OpenCV uses
//! floats scaled by 1/(12 * 255); the scale cancels in the relative quality threshold,
//! so the same corners come out up to float rounding of near-ties.
//!
//! Why not kornia's `gftt_response`: it allocates nine full-size f32 images per call,
//! runs through rayon, and uses a box window without OpenCV's border rule; this kernel
//! is a few integer passes over buffers that the detector owns (see `benches/vo_step.rs`).

use super::{Corner, GrayImage};

/// A reusable Shi-Tomasi detector: all buffers are owned and kept between frames.
/// Rows are streamed: three rows of block sums are kept, the response image is full.
#[derive(Clone, Debug, Default)]
pub struct Gftt {
    width: usize,
    height: usize,
    /// Ix^2, IxIy, Iy^2 of one row (scratch).
    row_a: Vec<i32>,
    row_b: Vec<i32>,
    row_c: Vec<i32>,
    /// Horizontal 3-sums of the products for three rows (slot = row % 3).
    sa: Vec<i32>,
    sb: Vec<i32>,
    sc: Vec<i32>,
    slot_row: [usize; 3],
    /// lambda_min per pixel.
    eig: Vec<f32>,
    /// max(lambda_min) of the last response pass.
    eig_max: f32,
    /// Horizontal 3-maxima of the response for three rows (slot = row % 3), and the
    /// local-maximum flags of one row (non-maximum suppression).
    hmax: Vec<f32>,
    hmax_row: [usize; 3],
    flags: Vec<u8>,
    /// Candidates as sort keys: f32 bits (positive, so ordered as the value) << 32 |
    /// pixel index; descending key = strongest first, ties by larger index.
    candidates: Vec<u64>,
    cell_head: Vec<i32>,
    cell_next: Vec<i32>,
}

#[inline]
fn reflect101(i: isize, n: usize) -> usize {
    // n >= 2 is guaranteed by the caller.
    if i < 0 {
        (-i) as usize
    } else if i as usize >= n {
        2 * n - 2 - i as usize
    } else {
        i as usize
    }
}

impl Gftt {
    pub fn new() -> Gftt {
        Gftt::default()
    }

    fn resize(&mut self, w: usize, h: usize) {
        if (self.width, self.height) == (w, h) && self.eig.len() == w * h {
            return;
        }
        self.width = w;
        self.height = h;
        self.row_a = vec![0; w];
        self.row_b = vec![0; w];
        self.row_c = vec![0; w];
        self.sa = vec![0; 3 * w];
        self.sb = vec![0; 3 * w];
        self.sc = vec![0; 3 * w];
        self.eig = vec![0.0; w * h];
        self.hmax = vec![0.0; 3 * w];
        self.flags = vec![0; w];
    }

    /// The Shi-Tomasi response of the last [`Gftt::detect`] call (row-major).
    pub fn response(&self) -> &[f32] {
        &self.eig
    }

    /// Detects up to `max_corners` corners into `out` (cleared first), strongest first.
    /// Images smaller than 3 x 3 give no corners.
    pub fn detect(
        &mut self,
        img: &GrayImage,
        max_corners: usize,
        quality: f32,
        min_distance: f32,
        out: &mut Vec<Corner>,
    ) {
        out.clear();
        let (w, h) = (img.width, img.height);
        if w < 3 || h < 3 || img.data.len() != w * h || max_corners == 0 {
            return;
        }
        self.resize(w, h);
        self.structure_tensor_response(img);
        self.select(max_corners, quality, min_distance, out);
    }

    /// Sobel derivatives of image row `r`, their products and the products' horizontal
    /// 3-sums, into slot `r % 3`.
    #[inline(always)]
    fn product_row(&mut self, src: &[u8], r: usize) {
        let (w, h) = (self.width, self.height);
        let up = &src[reflect101(r as isize - 1, h) * w..][..w];
        let mid = &src[r * w..][..w];
        let dn = &src[reflect101(r as isize + 1, h) * w..][..w];
        let (ra, rb, rc) = (
            &mut self.row_a[..w],
            &mut self.row_b[..w],
            &mut self.row_c[..w],
        );
        for x in 1..w - 1 {
            let ix = (up[x + 1] as i32 - up[x - 1] as i32)
                + 2 * (mid[x + 1] as i32 - mid[x - 1] as i32)
                + (dn[x + 1] as i32 - dn[x - 1] as i32);
            let iy = (dn[x - 1] as i32 + 2 * dn[x] as i32 + dn[x + 1] as i32)
                - (up[x - 1] as i32 + 2 * up[x] as i32 + up[x + 1] as i32);
            ra[x] = ix * ix;
            rb[x] = ix * iy;
            rc[x] = iy * iy;
        }
        // Columns 0 and w - 1 (BORDER_REFLECT_101: I[-1] = I[1]): Ix = 0.
        for (x, n) in [(0usize, 1usize), (w - 1, w - 2)] {
            let iy = 2 * (dn[n] as i32 + dn[x] as i32) - 2 * (up[n] as i32 + up[x] as i32);
            ra[x] = 0;
            rb[x] = 0;
            rc[x] = iy * iy;
        }
        let slot = r % 3;
        self.slot_row[slot] = r;
        for (row, dst) in [
            (&*ra, &mut self.sa),
            (&*rb, &mut self.sb),
            (&*rc, &mut self.sc),
        ] {
            let d = &mut dst[slot * w..][..w];
            for x in 1..w - 1 {
                d[x] = row[x - 1] + row[x] + row[x + 1];
            }
            d[0] = 2 * row[1] + row[0];
            d[w - 1] = 2 * row[w - 2] + row[w - 1];
        }
    }

    /// Runs the response kernel compiled for AVX2 when the CPU has it (same integer
    /// arithmetic and the same f32 operations, so the same result), else portable.
    fn structure_tensor_response(&mut self, img: &GrayImage) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { self.response_avx2(img) };
                return;
            }
        }
        self.response_impl(img)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn response_avx2(&mut self, img: &GrayImage) {
        self.response_impl(img)
    }

    #[inline(always)]
    fn response_impl(&mut self, img: &GrayImage) {
        let (w, h) = (self.width, self.height);
        let src = &img.data;
        self.slot_row = [usize::MAX; 3];
        // Running maximum in eight lanes (`if v > m` is MAXPS, so this vectorises; no
        // value is NaN: the inputs are integers).
        let mut lanes = [0.0f32; 8];
        for y in 0..h {
            let rows = [
                reflect101(y as isize - 1, h),
                y,
                reflect101(y as isize + 1, h),
            ];
            for &r in &rows {
                if self.slot_row[r % 3] != r {
                    self.product_row(src, r);
                }
            }
            let [m, c, p] = rows.map(|r| (r % 3) * w);
            let e = &mut self.eig[y * w..][..w];
            let (am, ac, ap) = (&self.sa[m..][..w], &self.sa[c..][..w], &self.sa[p..][..w]);
            let (bm, bc, bp) = (&self.sb[m..][..w], &self.sb[c..][..w], &self.sb[p..][..w]);
            let (cm, cc, cp) = (&self.sc[m..][..w], &self.sc[c..][..w], &self.sc[p..][..w]);
            // Eq. "Shi-Tomasi" with OpenCV's halving: a = A/2, c = C/2,
            // lambda_min = (a + c) - sqrt((a - c)^2 + B^2).
            for x in 0..w {
                let a = (am[x] + ac[x] + ap[x]) as f32 * 0.5;
                let b = (bm[x] + bc[x] + bp[x]) as f32;
                let c = (cm[x] + cc[x] + cp[x]) as f32 * 0.5;
                e[x] = (a + c) - ((a - c) * (a - c) + b * b).sqrt();
            }
            let mut chunks = e.chunks_exact(8);
            for ch in &mut chunks {
                for k in 0..8 {
                    lanes[k] = if ch[k] > lanes[k] { ch[k] } else { lanes[k] };
                }
            }
            for &v in chunks.remainder() {
                lanes[0] = if v > lanes[0] { v } else { lanes[0] };
            }
        }
        self.eig_max = lanes.iter().copied().fold(0.0f32, f32::max);
    }

    /// Horizontal 3-maximum of response row `r` (columns 1 .. w - 1) into slot `r % 3`.
    #[inline(always)]
    fn hmax_row(&mut self, r: usize) {
        let w = self.width;
        let slot = r % 3;
        if self.hmax_row[slot] == r {
            return;
        }
        self.hmax_row[slot] = r;
        let e = &self.eig[r * w..][..w];
        let d = &mut self.hmax[slot * w..][..w];
        for x in 1..w - 1 {
            let m = if e[x - 1] > e[x] { e[x - 1] } else { e[x] };
            d[x] = if e[x + 1] > m { e[x + 1] } else { m };
        }
    }

    /// Thresholded 3 x 3 local maxima (excluding the 1-pixel border) into
    /// `self.candidates`, row-major: per row, a vectorised flag pass and a scan of the
    /// flags eight at a time.
    #[inline(always)]
    fn nms_impl(&mut self, thresh: f32) {
        let (w, h) = (self.width, self.height);
        self.hmax_row = [usize::MAX; 3];
        for y in 1..h - 1 {
            for r in [y - 1, y, y + 1] {
                self.hmax_row(r);
            }
            let e = &self.eig[y * w..][..w];
            let (h0, h1, h2) = (
                &self.hmax[((y - 1) % 3) * w..][..w],
                &self.hmax[(y % 3) * w..][..w],
                &self.hmax[((y + 1) % 3) * w..][..w],
            );
            let f = &mut self.flags[..w];
            for x in 1..w - 1 {
                let m = if h0[x] > h1[x] { h0[x] } else { h1[x] };
                let m = if h2[x] > m { h2[x] } else { m };
                // v >= every neighbour <=> v >= the 3 x 3 maximum (v is in the window).
                f[x] = ((e[x] > thresh) & (e[x] >= m)) as u8;
            }
            f[0] = 0;
            f[w - 1] = 0;
            let base = y * w;
            let mut chunks = f.chunks_exact(8);
            let mut x0 = 0;
            for ch in &mut chunks {
                let mut bits = u64::from_le_bytes(ch.try_into().unwrap());
                while bits != 0 {
                    let x = x0 + (bits.trailing_zeros() >> 3) as usize;
                    bits &= bits - 1;
                    self.candidates
                        .push(((e[x].to_bits() as u64) << 32) | (base + x) as u64);
                }
                x0 += 8;
            }
            for (k, &b) in chunks.remainder().iter().enumerate() {
                if b != 0 {
                    let x = x0 + k;
                    self.candidates
                        .push(((e[x].to_bits() as u64) << 32) | (base + x) as u64);
                }
            }
        }
    }

    fn nms(&mut self, thresh: f32) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { self.nms_avx2(thresh) };
                return;
            }
        }
        self.nms_impl(thresh)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn nms_avx2(&mut self, thresh: f32) {
        self.nms_impl(thresh)
    }

    fn select(
        &mut self,
        max_corners: usize,
        quality: f32,
        min_distance: f32,
        out: &mut Vec<Corner>,
    ) {
        let w = self.width;
        let max = self.eig_max;
        if max <= 0.0 {
            return;
        }
        let thresh = max * quality;
        self.candidates.clear();
        self.nms(thresh);
        // Strongest first, ties by larger index: the keys in descending order (a total
        // order, so the result does not depend on the sort). Sorting is lazy, in
        // chunks: the greedy pass below consumes a few times `max_corners` candidates.
        let chunk = (2 * max_corners).max(256);
        let mut sorted = 0;
        let sort_next = |c: &mut [u64], sorted: &mut usize| {
            let rest = &mut c[*sorted..];
            if rest.len() > chunk {
                rest.select_nth_unstable_by(chunk, |a, b| b.cmp(a));
                rest[..chunk].sort_unstable_by(|a, b| b.cmp(a));
                *sorted += chunk;
            } else {
                rest.sort_unstable_by(|a, b| b.cmp(a));
                *sorted = c.len();
            }
        };
        let decode = |k: u64| {
            let i = (k & 0xFFFF_FFFF) as usize;
            (i % w, i / w, f32::from_bits((k >> 32) as u32))
        };

        if min_distance < 1.0 {
            while out.len() < max_corners && sorted < self.candidates.len() {
                let from = sorted;
                sort_next(&mut self.candidates, &mut sorted);
                out.extend(
                    self.candidates[from..sorted]
                        .iter()
                        .take(max_corners - out.len())
                        .map(|&k| {
                            let (x, y, v) = decode(k);
                            Corner {
                                x: x as f32,
                                y: y as f32,
                                response: v,
                            }
                        }),
                );
            }
            return;
        }
        // Minimum-distance rule on a grid of min_distance cells: a conflicting corner is
        // at most one cell away.
        let h = self.height;
        let cell = min_distance as usize;
        let gw = w.div_ceil(cell);
        let gh = h.div_ceil(cell);
        self.cell_head.clear();
        self.cell_head.resize(gw * gh, -1);
        self.cell_next.clear();
        let md2 = min_distance * min_distance;
        for k in 0..self.candidates.len() {
            if k == sorted {
                sort_next(&mut self.candidates, &mut sorted);
            }
            let (x, y, v) = decode(self.candidates[k]);
            let (cx, cy) = (x / cell, y / cell);
            let mut ok = true;
            'cells: for gy in cy.saturating_sub(1)..(cy + 2).min(gh) {
                for gx in cx.saturating_sub(1)..(cx + 2).min(gw) {
                    let mut k = self.cell_head[gy * gw + gx];
                    while k >= 0 {
                        let c = &out[k as usize];
                        let (dx, dy) = (c.x - x as f32, c.y - y as f32);
                        if dx * dx + dy * dy < md2 {
                            ok = false;
                            break 'cells;
                        }
                        k = self.cell_next[k as usize];
                    }
                }
            }
            if ok {
                let slot = cy * gw + cx;
                self.cell_next.push(self.cell_head[slot]);
                self.cell_head[slot] = out.len() as i32;
                out.push(Corner {
                    x: x as f32,
                    y: y as f32,
                    response: v,
                });
                if out.len() >= max_corners {
                    break;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checker(w: usize, h: usize, sq: usize) -> GrayImage {
        let data = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                if ((x / sq) + (y / sq)) % 2 == 0 {
                    40
                } else {
                    200
                }
            })
            .collect();
        GrayImage::new(w, h, data).unwrap()
    }

    #[test]
    fn corners_of_a_checkerboard_are_at_the_square_corners() {
        let img = checker(96, 80, 16);
        let mut g = Gftt::new();
        let mut out = Vec::new();
        g.detect(&img, 100, 0.01, 7.0, &mut out);
        assert!(!out.is_empty());
        // Every interior grid crossing is found, within a pixel.
        for gy in 1..5 {
            for gx in 1..6 {
                let (px, py) = ((gx * 16) as f32, (gy * 16) as f32);
                assert!(
                    out.iter()
                        .any(|c| (c.x - px).abs() <= 1.0 && (c.y - py).abs() <= 1.0),
                    "no corner near ({px}, {py})"
                );
            }
        }
        // Sorted by response and spaced by min_distance.
        for w in out.windows(2) {
            assert!(w[0].response >= w[1].response);
        }
        for (i, a) in out.iter().enumerate() {
            for b in &out[i + 1..] {
                assert!((a.x - b.x).hypot(a.y - b.y) >= 7.0);
            }
        }
    }

    /// The vectorised NMS, lazy sort and grid against the plain definition (module
    /// docs, steps 4 and 5) on random texture of an odd size, with and without spacing.
    #[test]
    fn selection_matches_the_plain_definition() {
        let (w, h) = (97, 61);
        let mut r = hansel_core::rng::Rng::new(4);
        let data: Vec<u8> = (0..w * h).map(|_| r.below(256) as u8).collect();
        let img = GrayImage::new(w, h, data).unwrap();
        let mut g = Gftt::new();
        for (max_corners, md) in [(50, 5.0f32), (3000, 0.0), (300, 2.5), (10, 40.0)] {
            let mut out = Vec::new();
            g.detect(&img, max_corners, 0.01, md, &mut out);
            let e = g.response().to_vec();
            let max = e.iter().copied().fold(0.0f32, f32::max);
            let mut cand = vec![];
            for y in 1..h - 1 {
                for x in 1..w - 1 {
                    let v = e[y * w + x];
                    let nb = (0..9).all(|k| v >= e[(y + k / 3 - 1) * w + x + k % 3 - 1]);
                    if v > max * 0.01 && nb {
                        cand.push((v, y * w + x));
                    }
                }
            }
            cand.sort_by(|a, b| b.0.total_cmp(&a.0).then(b.1.cmp(&a.1)));
            let mut want: Vec<Corner> = vec![];
            for (v, i) in cand {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                if want.len() < max_corners
                    && want
                        .iter()
                        .all(|c| (c.x - x).powi(2) + (c.y - y).powi(2) >= md * md)
                {
                    want.push(Corner { x, y, response: v });
                }
            }
            assert_eq!(out, want, "{max_corners} {md}");
        }
        // The portable kernels give the same response and candidates.
        let (mut p, mut out_p, mut out) = (Gftt::new(), vec![], vec![]);
        p.resize(w, h);
        p.response_impl(&img);
        p.select(500, 0.01, 3.0, &mut out_p);
        g.detect(&img, 500, 0.01, 3.0, &mut out);
        assert_eq!(p.response(), g.response());
        assert_eq!(out_p, out);
        p.candidates.clear();
        p.nms_impl(p.eig_max * 0.01);
        let portable = p.candidates.clone();
        g.candidates.clear();
        g.nms(g.eig_max * 0.01);
        assert_eq!(portable, g.candidates);
    }

    #[test]
    fn flat_and_tiny_images_give_nothing() {
        let mut g = Gftt::new();
        let mut out = vec![];
        g.detect(
            &GrayImage::new(50, 40, vec![128; 2000]).unwrap(),
            10,
            0.01,
            7.0,
            &mut out,
        );
        assert!(out.is_empty());
        g.detect(
            &GrayImage::new(2, 2, vec![0, 255, 255, 0]).unwrap(),
            10,
            0.01,
            7.0,
            &mut out,
        );
        assert!(out.is_empty());
    }
}
