//! Features of the paper's VO front end (section "Lightweight Visual Odometry"):
//! Shi-Tomasi corners ([`gftt`]) and ORB rBRIEF descriptors computed at those corners
//! ([`orb`]), on an 8-bit grey image ([`GrayImage`]).

pub mod gftt;
pub mod orb;
mod pattern;

/// An 8-bit grey image, row-major, `width * height` bytes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GrayImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

impl GrayImage {
    pub fn new(width: usize, height: usize, data: Vec<u8>) -> Option<GrayImage> {
        (data.len() == width * height && width > 0 && height > 0).then_some(GrayImage {
            width,
            height,
            data,
        })
    }

    /// Converts row-major RGB8 into this image, reusing its buffer.
    ///
    /// OpenCV's `cvtColor(BGR2GRAY)` for 8 bits: Y = 0.299 R + 0.587 G + 0.114 B in
    /// 14-bit fixed point with rounding, (4899 R + 9617 G + 1868 B + 2^13) >> 14, which
    /// is bit-exact with OpenCV.
    pub fn set_from_rgb(&mut self, width: usize, height: usize, rgb: &[u8]) {
        self.width = width;
        self.height = height;
        let n = rgb.len() / 3;
        // Resizing to the same length is free: the steady state neither allocates nor
        // clears.
        self.data.resize(n, 0);
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { gray_avx2(&mut self.data, &rgb[..3 * n]) };
                return;
            }
        }
        gray_impl(&mut self.data, &rgb[..3 * n]);
    }

    #[inline]
    pub fn at(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }
}

/// OpenCV's BGR2GRAY weights for RGB8 (14-bit fixed point, rounded).
#[inline(always)]
fn gray_px(r: u8, g: u8, b: u8) -> u8 {
    ((4899 * r as u32 + 9617 * g as u32 + 1868 * b as u32 + (1 << 13)) >> 14) as u8
}

/// Grey conversion in blocks of 16 pixels, a shape the compiler vectorises (the
/// stride-3 loads become shuffles); the same integer arithmetic as [`gray_px`].
#[inline(always)]
fn gray_impl(dst: &mut [u8], rgb: &[u8]) {
    const B: usize = 16;
    let mut d = dst.chunks_exact_mut(B);
    let mut s = rgb.chunks_exact(3 * B);
    for (d, s) in (&mut d).zip(&mut s) {
        let s: &[u8; 3 * B] = s.try_into().unwrap();
        for i in 0..B {
            d[i] = gray_px(s[3 * i], s[3 * i + 1], s[3 * i + 2]);
        }
    }
    for (d, p) in d
        .into_remainder()
        .iter_mut()
        .zip(s.remainder().chunks_exact(3))
    {
        *d = gray_px(p[0], p[1], p[2]);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn gray_avx2(dst: &mut [u8], rgb: &[u8]) {
    gray_impl(dst, rgb)
}

/// A feature location in pixels (integer pixel centres for GFTT corners, as OpenCV's
/// `goodFeaturesToTrack` without sub-pixel refinement).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corner {
    pub x: f32,
    pub y: f32,
    /// Shi-Tomasi response min(lambda1, lambda2) of the structure tensor.
    pub response: f32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_is_opencvs_formula_on_both_paths() {
        let mut r = hansel_core::rng::Rng::new(8);
        // 37 x 3 pixels: blocks of 16 and a remainder.
        let rgb: Vec<u8> = (0..3 * 37 * 3).map(|_| r.below(256) as u8).collect();
        let want: Vec<u8> = rgb
            .chunks_exact(3)
            .map(|p| gray_px(p[0], p[1], p[2]))
            .collect();
        let mut g = GrayImage::default();
        g.set_from_rgb(37, 3, &rgb);
        assert_eq!(g.data, want);
        let mut portable = vec![0; want.len()];
        gray_impl(&mut portable, &rgb);
        assert_eq!(portable, want);
        assert_eq!(gray_px(255, 255, 255), 255);
        assert_eq!(
            gray_px(10, 200, 30),
            ((4899 * 10 + 9617 * 200 + 1868 * 30 + 8192) >> 14) as u8
        );
    }
}
