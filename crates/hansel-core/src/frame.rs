//! The RGB-D frame: one synchronised colour image and z-depth map, as the Monitor phase
//! receives it.

use crate::{CoreError, Intrinsics, Stamp};

/// The value hansel writes for a depth pixel without a return. Readers treat 0, NaN,
/// infinities and negative values alike as invalid ([`is_valid_depth`]).
pub const INVALID_DEPTH: f32 = 0.0;

/// True when `z` (metres) is a usable depth measurement.
#[inline]
pub fn is_valid_depth(z: f32) -> bool {
    z.is_finite() && z > 0.0
}

/// One RGB-D frame: row-major RGB8 (`3 * width * height` bytes) and z-depth in metres
/// (`width * height` values, invalid pixels marked as in [`is_valid_depth`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RgbdFrame {
    pub stamp: Stamp,
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
    pub depth_m: Vec<f32>,
}

impl RgbdFrame {
    /// A black frame with every depth invalid.
    pub fn blank(width: u32, height: u32) -> RgbdFrame {
        let n = width as usize * height as usize;
        RgbdFrame {
            stamp: Stamp::ZERO,
            width,
            height,
            rgb: vec![0; 3 * n],
            depth_m: vec![INVALID_DEPTH; n],
        }
    }

    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Checks that the buffers hold exactly `width x height` pixels and that the size is
    /// not empty. Depth values themselves may be anything: invalid ones are just invalid.
    pub fn validate(&self) -> Result<(), CoreError> {
        let n = self.pixels();
        if n == 0 {
            return Err(CoreError::Size(format!(
                "empty frame ({} x {})",
                self.width, self.height
            )));
        }
        if self.rgb.len() != 3 * n || self.depth_m.len() != n {
            return Err(CoreError::Size(format!(
                "frame {} x {} needs {} RGB bytes and {} depths, has {} and {}",
                self.width,
                self.height,
                3 * n,
                n,
                self.rgb.len(),
                self.depth_m.len()
            )));
        }
        Ok(())
    }

    /// [`RgbdFrame::validate`] plus a check that the size is the one `k` describes.
    pub fn validate_for(&self, k: &Intrinsics) -> Result<(), CoreError> {
        self.validate()?;
        if self.width != k.width || self.height != k.height {
            return Err(CoreError::Size(format!(
                "frame is {} x {}, the camera is {} x {}",
                self.width, self.height, k.width, k.height
            )));
        }
        Ok(())
    }

    /// The colour of pixel (u, v).
    #[inline]
    pub fn rgb_at(&self, u: u32, v: u32) -> [u8; 3] {
        let i = 3 * (v as usize * self.width as usize + u as usize);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    #[inline]
    pub fn depth_at(&self, u: u32, v: u32) -> f32 {
        self.depth_m[v as usize * self.width as usize + u as usize]
    }

    /// Fraction of pixels with a valid depth.
    pub fn valid_depth_fraction(&self) -> f64 {
        if self.depth_m.is_empty() {
            return 0.0;
        }
        self.depth_m.iter().filter(|z| is_valid_depth(**z)).count() as f64
            / self.depth_m.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_catches_bad_sizes() {
        let mut f = RgbdFrame::blank(4, 3);
        assert!(f.validate().is_ok());
        f.depth_m.pop();
        assert!(f.validate().is_err());
        assert!(RgbdFrame::blank(0, 3).validate().is_err());
        assert!(RgbdFrame::blank(4, 3)
            .validate_for(&Intrinsics::paper())
            .is_err());
    }

    #[test]
    fn invalid_depths() {
        for z in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            assert!(!is_valid_depth(z));
        }
        assert!(is_valid_depth(0.2));
    }
}
