//! Pose integration: camera motion chained into the camera pose, and the robot's
//! SE(2) pose on the floor through the camera mount.

pub mod integration;

use hansel_core::nalgebra::{Matrix3, Rotation3};

/// The rotation nearest to `m` (nalgebra's iterative polar fit), in at most 64
/// iterations. `Rotation3::from_matrix` iterates until it converges, which a matrix
/// with NaN never does: a tick must never hang, so every caller comes through here.
/// Non-finite input gives the identity (callers reject such motions anyway).
pub fn nearest_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    if !m.iter().all(|v| v.is_finite()) {
        return Rotation3::identity();
    }
    Rotation3::from_matrix_eps(m, 1e-12, 64, Rotation3::identity())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rotation_terminates_on_bad_input_and_keeps_good_rotations() {
        let r = Rotation3::from_euler_angles(0.1, -0.2, 0.3);
        let back = nearest_rotation(r.matrix());
        assert!(back.angle_to(&r) < 1e-9);
        let mut bad = *r.matrix();
        bad[(1, 2)] = f64::NAN;
        assert_eq!(nearest_rotation(&bad), Rotation3::identity());
        // A degenerate matrix still terminates.
        let _ = nearest_rotation(&Matrix3::zeros());
        let _ = nearest_rotation(&Matrix3::from_element(1e300));
    }
}
