//! Poses. [`Pose2`] is the robot on the floor (SE(2): x, y in metres, heading in
//! radians, counter-clockwise from the world x axis); [`Pose3`] is a rigid transform in
//! space (SE(3)), used for the camera and for TUM ground truth.

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Wraps an angle to (-pi, pi].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let mut r = a.rem_euclid(std::f64::consts::TAU);
    if r > std::f64::consts::PI {
        r -= std::f64::consts::TAU;
    }
    r
}

/// A pose on the floor plane: position in metres, heading `theta` in radians.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose2 {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

impl Pose2 {
    pub const IDENTITY: Pose2 = Pose2 {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
    };

    pub fn new(x: f64, y: f64, theta: f64) -> Pose2 {
        Pose2 { x, y, theta }
    }

    /// `self ∘ other`: `other` expressed in `self`'s frame, brought to the world frame.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let (s, c) = self.theta.sin_cos();
        Pose2 {
            x: self.x + c * other.x - s * other.y,
            y: self.y + s * other.x + c * other.y,
            theta: wrap_angle(self.theta + other.theta),
        }
    }

    pub fn inverse(&self) -> Pose2 {
        let (s, c) = self.theta.sin_cos();
        Pose2 {
            x: -(c * self.x + s * self.y),
            y: -(-s * self.x + c * self.y),
            theta: wrap_angle(-self.theta),
        }
    }

    /// A point given in this pose's frame (x forward, y left), in world coordinates.
    pub fn transform_point(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.theta.sin_cos();
        [self.x + c * p[0] - s * p[1], self.y + s * p[0] + c * p[1]]
    }

    pub fn distance_to(&self, other: &Pose2) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }

    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }
}

/// A rigid transform in space; `Pose3` read as T_a_b maps points in frame b to frame a.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose3 {
    pub iso: Isometry3<f64>,
}

impl Default for Pose3 {
    fn default() -> Self {
        Pose3::identity()
    }
}

impl Pose3 {
    pub fn identity() -> Pose3 {
        Pose3 {
            iso: Isometry3::identity(),
        }
    }

    pub fn from_parts(translation: Vector3<f64>, rotation: UnitQuaternion<f64>) -> Pose3 {
        Pose3 {
            iso: Isometry3::from_parts(Translation3::from(translation), rotation),
        }
    }

    /// From the TUM ground-truth fields `tx ty tz qx qy qz qw` (the quaternion is
    /// normalised; a zero quaternion gives `None`).
    pub fn from_tum(t: [f64; 3], q_xyzw: [f64; 4]) -> Option<Pose3> {
        let q = Quaternion::new(q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2]);
        let n = q.norm();
        if !(n.is_finite() && n > 1e-12 && t.iter().all(|v| v.is_finite())) {
            return None;
        }
        Some(Pose3::from_parts(
            Vector3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_quaternion(q),
        ))
    }

    /// The TUM fields `tx ty tz qx qy qz qw`, with qw >= 0.
    pub fn to_tum(&self) -> ([f64; 3], [f64; 4]) {
        let t = self.iso.translation.vector;
        let mut q = *self.iso.rotation.quaternion();
        if q.w < 0.0 {
            q = -q;
        }
        ([t.x, t.y, t.z], [q.i, q.j, q.k, q.w])
    }

    pub fn translation(&self) -> Vector3<f64> {
        self.iso.translation.vector
    }

    pub fn rotation(&self) -> UnitQuaternion<f64> {
        self.iso.rotation
    }

    pub fn compose(&self, other: &Pose3) -> Pose3 {
        Pose3 {
            iso: self.iso * other.iso,
        }
    }

    pub fn inverse(&self) -> Pose3 {
        Pose3 {
            iso: self.iso.inverse(),
        }
    }

    pub fn transform_point(&self, p: [f64; 3]) -> [f64; 3] {
        let q = self.iso.transform_point(&Point3::new(p[0], p[1], p[2]));
        [q.x, q.y, q.z]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose2_compose_inverse_is_identity() {
        let a = Pose2::new(1.0, -2.0, 2.5);
        let b = Pose2::new(0.3, 0.4, -1.0);
        let c = a.compose(&b);
        let back = a.inverse().compose(&c);
        assert!((back.x - b.x).abs() < 1e-12 && (back.y - b.y).abs() < 1e-12);
        assert!((wrap_angle(back.theta - b.theta)).abs() < 1e-12);
        let p = a.transform_point([1.0, 0.0]);
        assert!((p[0] - (1.0 + 2.5f64.cos())).abs() < 1e-12);
    }

    #[test]
    fn wrap_angle_range() {
        for k in -10..10 {
            let a = wrap_angle(0.3 + k as f64 * std::f64::consts::TAU);
            assert!((a - 0.3).abs() < 1e-9);
        }
        assert!((wrap_angle(-std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn pose3_tum_round_trip() {
        let p = Pose3::from_tum(
            [0.1, 0.2, 0.3],
            [-0.8138496, 0.2212643, -0.1409609, 0.5184794],
        )
        .unwrap();
        let (t, q) = p.to_tum();
        assert_eq!(t, [0.1, 0.2, 0.3]);
        let q0 = [-0.8138496, 0.2212643, -0.1409609, 0.5184794];
        let n: f64 = q0.iter().map(|v| v * v).sum::<f64>().sqrt();
        for i in 0..4 {
            assert!((q[i] - q0[i] / n).abs() < 1e-12);
        }
        assert!(Pose3::from_tum([0.0; 3], [0.0; 4]).is_none());
    }
}
