//! Where the camera sits on the robot (PROTOCOL.md section 1): 0.20 m above the floor,
//! 0.05 m ahead of the axle, pitched down 25 deg, no roll. This fixes the map between
//! the robot's pose on the floor ([`Pose2`]) and the camera's pose in space
//! ([`Pose3`], T_world_camera with OpenCV's camera axes: x right, y down, z forward).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::{CoreError, Pose2, Pose3};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraMount {
    /// Height of the optical centre above the floor, metres.
    pub height_m: f64,
    /// Distance of the optical centre ahead of the axle midpoint, metres.
    pub forward_m: f64,
    /// Downward pitch of the optical axis below the horizontal, degrees.
    pub pitch_down_deg: f64,
}

impl Default for CameraMount {
    fn default() -> Self {
        CameraMount::protocol()
    }
}

impl CameraMount {
    /// The JetBot mount of PROTOCOL.md section 1.
    pub fn protocol() -> CameraMount {
        CameraMount {
            height_m: 0.20,
            forward_m: 0.05,
            pitch_down_deg: 25.0,
        }
    }

    pub fn validate(&self) -> Result<(), CoreError> {
        let ok = self.height_m.is_finite()
            && self.height_m > 0.0
            && self.forward_m.is_finite()
            && self.pitch_down_deg.is_finite()
            && self.pitch_down_deg > -89.0
            && self.pitch_down_deg < 89.0;
        if ok {
            Ok(())
        } else {
            Err(CoreError::Param(format!(
                "camera mount {self:?} is not physical"
            )))
        }
    }

    /// R_world_camera for a robot heading `theta`: columns are the camera's x (right),
    /// y (down) and z (forward) axes in world coordinates (z up).
    pub fn rotation(&self, theta: f64) -> Matrix3<f64> {
        let p = self.pitch_down_deg.to_radians();
        let (s, c) = theta.sin_cos();
        let fwd = Vector3::new(c, s, 0.0);
        let z_c = fwd * p.cos() + Vector3::new(0.0, 0.0, -p.sin());
        let x_c = Vector3::new(s, -c, 0.0);
        let y_c = z_c.cross(&x_c);
        Matrix3::from_columns(&[x_c, y_c, z_c])
    }

    /// T_world_camera for the robot at `robot`.
    pub fn camera_pose(&self, robot: &Pose2) -> Pose3 {
        let (s, c) = robot.theta.sin_cos();
        let t = Vector3::new(
            robot.x + c * self.forward_m,
            robot.y + s * self.forward_m,
            self.height_m,
        );
        let r = Rotation3::from_matrix_unchecked(self.rotation(robot.theta));
        Pose3::from_parts(t, UnitQuaternion::from_rotation_matrix(&r))
    }

    /// The robot pose whose camera pose is nearest `cam` (the heading from the optical
    /// axis projected on the floor; height, roll and pitch errors are ignored).
    pub fn robot_pose(&self, cam: &Pose3) -> Pose2 {
        let r = cam.rotation().to_rotation_matrix();
        let z_c = r.matrix().column(2);
        let x_c = r.matrix().column(0);
        // The optical axis points down; with a near-vertical axis use the right vector.
        let theta = if z_c.x.hypot(z_c.y) > 1e-6 {
            z_c.y.atan2(z_c.x)
        } else {
            (-x_c.x).atan2(x_c.y)
        };
        let t = cam.translation();
        let (s, c) = theta.sin_cos();
        Pose2::new(t.x - c * self.forward_m, t.y - s * self.forward_m, theta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_pose_round_trip_and_geometry() {
        let m = CameraMount::protocol();
        let robot = Pose2::new(1.0, -0.5, 0.7);
        let cam = m.camera_pose(&robot);
        let back = m.robot_pose(&cam);
        assert!(back.distance_to(&robot) < 1e-12);
        assert!((back.theta - robot.theta).abs() < 1e-12);
        // The optical axis meets the floor 0.20 / tan(25 deg) = 0.429 m ahead of the camera.
        let p = cam.transform_point([0.0, 0.0, 0.2 / 25f64.to_radians().sin()]);
        assert!(p[2].abs() < 1e-12);
        let ahead = (p[0] - 1.0).hypot(p[1] + 0.5);
        assert!((ahead - (0.05 + 0.2 / 25f64.to_radians().tan())).abs() < 1e-12);
        // The image's x axis points to the robot's right.
        let right = cam.rotation() * Vector3::x();
        assert!((right.x - 0.7f64.sin()).abs() < 1e-12 && (right.y + 0.7f64.cos()).abs() < 1e-12);
    }
}
