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
        self.data.clear();
        self.data.extend(rgb.chunks_exact(3).map(|p| {
            ((4899 * p[0] as u32 + 9617 * p[1] as u32 + 1868 * p[2] as u32 + (1 << 13)) >> 14) as u8
        }));
    }

    #[inline]
    pub fn at(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }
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
