//! The camera model around the pinhole [`Intrinsics`]: radial-tangential lens
//! distortion (for the EuRoC pair) and the camera's mount on the robot.

use hansel_core::nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};
use hansel_core::{Intrinsics, Pose3};
use serde::{Deserialize, Serialize};

use crate::{OdometryError, Result};

/// Radial-tangential ("plumb bob", OpenCV's k1, k2, p1, p2) distortion of normalised
/// image coordinates:
/// x_d = x (1 + k1 r^2 + k2 r^4) + 2 p1 x y + p2 (r^2 + 2 x^2),
/// y_d = y (1 + k1 r^2 + k2 r^4) + p1 (r^2 + 2 y^2) + 2 p2 x y   (Eq. "radtan").
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Distortion {
    pub k1: f64,
    pub k2: f64,
    pub p1: f64,
    pub p2: f64,
}

impl Distortion {
    pub fn new(k1: f64, k2: f64, p1: f64, p2: f64) -> Result<Distortion> {
        let d = Distortion { k1, k2, p1, p2 };
        if [k1, k2, p1, p2].iter().all(|v| v.is_finite()) {
            Ok(d)
        } else {
            Err(OdometryError::Param(format!(
                "distortion {d:?} is not finite"
            )))
        }
    }

    pub fn is_zero(&self) -> bool {
        *self == Distortion::default()
    }

    /// Eq. "radtan" applied to a normalised point.
    pub fn distort(&self, p: Vector2<f64>) -> Vector2<f64> {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + self.k1 * r2 + self.k2 * r2 * r2;
        Vector2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// Inverts Eq. "radtan" by the fixed-point iteration of OpenCV's `undistortPoints`
    /// (x = (x_d - tangential(x)) / radial(x)), run to convergence (at most 20 steps).
    pub fn undistort(&self, pd: Vector2<f64>) -> Vector2<f64> {
        if self.is_zero() {
            return pd;
        }
        let mut p = pd;
        for _ in 0..20 {
            let (x, y) = (p.x, p.y);
            let r2 = x * x + y * y;
            let radial = 1.0 + self.k1 * r2 + self.k2 * r2 * r2;
            let dx = 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
            let dy = self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
            if radial.abs() < 1e-12 {
                break;
            }
            let next = Vector2::new((pd.x - dx) / radial, (pd.y - dy) / radial);
            let done = (next - p).norm() < 1e-12;
            p = next;
            if done {
                break;
            }
        }
        p
    }
}

/// Normalised (z = 1) coordinates of pixel (u, v), undistorted.
#[inline]
pub fn normalise(k: &Intrinsics, dist: &Distortion, u: f64, v: f64) -> Vector2<f64> {
    dist.undistort(Vector2::new((u - k.cx) / k.fx, (v - k.cy) / k.fy))
}

/// Where the camera sits on the robot (PROTOCOL.md section 1): `height_m` above the
/// floor, `forward_m` ahead of the wheel axle on the robot's centre line, pitched down
/// by `pitch_down_deg`, rolled by `roll_deg` (0 on the JetBot).
///
/// Frames: robot x forward, y left, z up, origin on the floor below the axle centre;
/// camera as OpenCV, x right, y down, z forward.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraMount {
    pub height_m: f64,
    pub forward_m: f64,
    pub pitch_down_deg: f64,
    pub roll_deg: f64,
}

impl Default for CameraMount {
    fn default() -> Self {
        CameraMount {
            height_m: 0.20,
            forward_m: 0.05,
            pitch_down_deg: 25.0,
            roll_deg: 0.0,
        }
    }
}

impl CameraMount {
    pub fn validate(&self) -> Result<()> {
        let ok = self.height_m.is_finite()
            && self.height_m > 0.0
            && self.forward_m.is_finite()
            && self.pitch_down_deg.is_finite()
            && (-90.0..=90.0).contains(&self.pitch_down_deg)
            && self.roll_deg.is_finite()
            && self.roll_deg.abs() <= 180.0;
        if ok {
            Ok(())
        } else {
            Err(OdometryError::Param(format!("camera mount {self:?}")))
        }
    }

    /// T_robot_camera: maps camera-frame points into the robot frame.
    pub fn robot_from_camera(&self) -> Pose3 {
        // Camera axes at zero pitch and roll, in robot coordinates: x_c = -y_r (right),
        // y_c = -z_r (down), z_c = x_r (forward).
        let level = Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
        // Pitch down = rotation about the robot's y axis (left) by +pitch; roll about the
        // optical axis.
        let pitch =
            Rotation3::from_axis_angle(&Vector3::y_axis(), self.pitch_down_deg.to_radians());
        let roll = Rotation3::from_axis_angle(&Vector3::z_axis(), self.roll_deg.to_radians());
        let r = pitch.matrix() * level * roll.matrix();
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
        Pose3 {
            iso: hansel_core::nalgebra::Isometry3::from_parts(
                Translation3::new(self.forward_m, 0.0, self.height_m),
                q,
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undistort_inverts_distort() {
        let d = Distortion::new(-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05).unwrap();
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.7, 0.5), (0.8, 0.5)] {
            let p = Vector2::new(x, y);
            let back = d.undistort(d.distort(p));
            assert!((back - p).norm() < 1e-9, "{p:?} -> {back:?}");
        }
        assert!(Distortion::new(f64::NAN, 0.0, 0.0, 0.0).is_err());
    }

    #[test]
    fn mount_puts_the_optical_axis_forward_and_down() {
        let m = CameraMount::default();
        let t = m.robot_from_camera();
        let z = t.iso.rotation * Vector3::z();
        let x = t.iso.rotation * Vector3::x();
        // Optical axis: forward, 25 deg below the horizon.
        assert!((z.x - 25f64.to_radians().cos()).abs() < 1e-12);
        assert!((z.z + 25f64.to_radians().sin()).abs() < 1e-12);
        // Image x is the robot's right.
        assert!((x.y + 1.0).abs() < 1e-12);
        // The optical axis meets the floor 0.2 / tan 25 deg ahead of the camera.
        let c = t.translation();
        let s = -c.z / z.z;
        assert!((c.x + s * z.x - (0.05 + 0.2 / 25f64.to_radians().tan())).abs() < 1e-12);
        let mut bad = m;
        bad.height_m = -1.0;
        assert!(bad.validate().is_err());
    }
}
