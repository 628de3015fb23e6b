//! Pinhole camera intrinsics, the paper's Eq. (focal): `fx = fy = w / (2 tan(HFoV / 2))`.
//!
//! A note on the paper's numbers: Eq. (focal) with w = 640 and HFoV = 58 deg gives
//! fx = 577.3 px, not the 617 px the paper (and PROTOCOL.md) state. 617 px is the
//! focal length of a 54.8 deg HFoV. hansel keeps both honest: [`Intrinsics::from_hfov`]
//! is the equation as written, and [`Intrinsics::paper`] is the camera every run uses,
//! fx = fy = 617 px with the principal point at the image centre, as fixed by
//! PROTOCOL.md section 1 and by `shared/data/tick-sequence/camera.json`.

use serde::{Deserialize, Serialize};

use crate::CoreError;

/// Pinhole intrinsics in pixels for a `width` x `height` image. As in OpenCV, pixel
/// (u, v) has its centre at the integer coordinate (u, v).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// Eq. (focal) of the paper: square pixels and the principal point at
    /// `(w / 2, h / 2)`, (320, 240) for the paper's camera.
    pub fn from_hfov(width: u32, height: u32, hfov_deg: f64) -> Result<Intrinsics, CoreError> {
        if width == 0 || height == 0 {
            return Err(CoreError::Param(format!(
                "image size {width} x {height}: both must be positive"
            )));
        }
        if !(hfov_deg.is_finite() && hfov_deg > 0.0 && hfov_deg < 180.0) {
            return Err(CoreError::Param(format!(
                "horizontal field of view {hfov_deg} deg: must be in (0, 180)"
            )));
        }
        let f = width as f64 / (2.0 * (hfov_deg.to_radians() / 2.0).tan());
        Ok(Intrinsics {
            width,
            height,
            fx: f,
            fy: f,
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
        })
    }

    /// The camera of PROTOCOL.md section 1: 640 x 480, fx = fy = 617 px, (cx, cy) = (320, 240).
    pub fn paper() -> Intrinsics {
        Intrinsics {
            width: 640,
            height: 480,
            fx: 617.0,
            fy: 617.0,
            cx: 320.0,
            cy: 240.0,
        }
    }

    /// The same lens on a sensor of `factor` times the resolution (the same field of
    /// view): every length in pixels times `factor`, the size rounded. Not the
    /// half-pixel shift of resampling one given image (OpenCV's `resize`).
    pub fn scaled(&self, factor: f64) -> Intrinsics {
        Intrinsics {
            width: (self.width as f64 * factor).round() as u32,
            height: (self.height as f64 * factor).round() as u32,
            fx: self.fx * factor,
            fy: self.fy * factor,
            cx: self.cx * factor,
            cy: self.cy * factor,
        }
    }

    /// The horizontal field of view these intrinsics give, in degrees.
    pub fn hfov_deg(&self) -> f64 {
        (2.0 * (self.width as f64 / (2.0 * self.fx)).atan()).to_degrees()
    }

    /// Checks that the values can describe a camera (positive size and focal lengths,
    /// finite principal point).
    pub fn validate(&self) -> Result<(), CoreError> {
        let ok = self.width > 0
            && self.height > 0
            && self.fx.is_finite()
            && self.fy.is_finite()
            && self.fx > 0.0
            && self.fy > 0.0
            && self.cx.is_finite()
            && self.cy.is_finite();
        if ok {
            Ok(())
        } else {
            Err(CoreError::Param(format!(
                "intrinsics {self:?} are not a camera"
            )))
        }
    }

    /// The ray through pixel (u, v) in the camera frame (x right, y down, z forward),
    /// scaled so that its z component is 1.
    #[inline]
    pub fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        [(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0]
    }

    /// Back-projects pixel (u, v) with z-depth `z` (metres) into the camera frame.
    #[inline]
    pub fn back_project(&self, u: f64, v: f64, z: f64) -> [f64; 3] {
        let r = self.ray(u, v);
        [r[0] * z, r[1] * z, z]
    }

    /// Projects a camera-frame point to pixel coordinates, or `None` behind the camera.
    #[inline]
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        if p[2] <= 1e-9 {
            return None;
        }
        Some([
            self.fx * p[0] / p[2] + self.cx,
            self.fy * p[1] / p[2] + self.cy,
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scaled_camera_keeps_its_field_of_view() {
        let k = Intrinsics::paper();
        let half = k.scaled(0.5);
        assert_eq!((half.width, half.height), (320, 240));
        assert_eq!((half.fx, half.cx, half.cy), (308.5, 160.0, 120.0));
        assert!((half.hfov_deg() - k.hfov_deg()).abs() < 1e-12);
        assert_eq!(k.scaled(1.0), k);
    }

    #[test]
    fn eq_focal_as_written_and_the_paper_camera() {
        // Eq. (focal) with the paper's 58 deg gives 577.3 px ...
        let k = Intrinsics::from_hfov(640, 480, 58.0).unwrap();
        assert!((k.fx - 577.30).abs() < 0.01, "fx = {}", k.fx);
        assert_eq!((k.cx, k.cy), (320.0, 240.0));
        // ... and the paper's fx = 617 px is a 54.8 deg camera.
        let p = Intrinsics::paper();
        assert!((p.hfov_deg() - 54.82).abs() < 0.01, "{}", p.hfov_deg());
        let back = Intrinsics::from_hfov(640, 480, p.hfov_deg()).unwrap();
        assert!((back.fx - 617.0).abs() < 1e-9);
    }

    #[test]
    fn project_inverts_back_project() {
        let k = Intrinsics::paper();
        let p = k.back_project(100.25, 400.5, 1.7);
        let uv = k.project(p).unwrap();
        assert!((uv[0] - 100.25).abs() < 1e-9 && (uv[1] - 400.5).abs() < 1e-9);
        assert!(k.project([0.0, 0.0, -1.0]).is_none());
    }

    #[test]
    fn bad_values_are_errors() {
        assert!(Intrinsics::from_hfov(0, 480, 58.0).is_err());
        assert!(Intrinsics::from_hfov(640, 480, f64::NAN).is_err());
        assert!(Intrinsics::from_hfov(640, 480, 180.0).is_err());
        let mut k = Intrinsics::paper();
        k.fx = -1.0;
        assert!(k.validate().is_err());
    }
}
