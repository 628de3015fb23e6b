//! Pose integration: camera motion chained into the camera pose, and the robot's
//! SE(2) pose on the floor through the camera mount.

pub mod integration;

use hansel_core::nalgebra::{Matrix3, Rotation3};

/// The rotation nearest to `m` in the Frobenius norm (the orthogonal polar factor):
/// R = U diag(1, 1, det(U V^T)) V^T from the SVD m = U S V^T, with a bounded number of
/// SVD sweeps. nalgebra's `Rotation3::from_matrix(_eps)` is not used: its perturbation
/// loop has no bound and never returns on some inputs (NaN, and degenerate matrices
/// seen in factory-hall episodes), and a tick must never hang. Non-finite input, or an
/// SVD that does not converge, gives the identity (callers reject such motions anyway).
pub fn nearest_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    if !m.iter().all(|v| v.is_finite()) {
        return Rotation3::identity();
    }
    let Some(svd) = m.try_svd(true, true, f64::EPSILON, 1000) else {
        return Rotation3::identity();
    };
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Rotation3::identity();
    };
    let d = (u * v_t).determinant().signum();
    let r = u * Matrix3::from_diagonal(&hansel_core::nalgebra::Vector3::new(1.0, 1.0, d)) * v_t;
    if r.iter().all(|v| v.is_finite()) {
        Rotation3::from_matrix_unchecked(r)
    } else {
        Rotation3::identity()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rotation_terminates_on_bad_input_and_keeps_good_rotations() {
        let r = Rotation3::from_euler_angles(0.1, -0.2, 0.3);
        let back = nearest_rotation(r.matrix());
        assert!((back.matrix() - r.matrix()).norm() < 1e-12);
        let mut bad = *r.matrix();
        bad[(1, 2)] = f64::NAN;
        assert_eq!(nearest_rotation(&bad), Rotation3::identity());
        // A degenerate matrix still terminates.
        for m in [
            Matrix3::zeros(),
            Matrix3::from_element(1e300),
            Matrix3::from_element(1.0),
            Matrix3::from_diagonal_element(-1.0),
        ] {
            let q = nearest_rotation(&m);
            // Always a proper rotation.
            assert!((q.matrix().determinant() - 1.0).abs() < 1e-9, "{m}");
            assert!((q.matrix() * q.matrix().transpose() - Matrix3::identity()).norm() < 1e-9);
        }
        // A scaled, noisy rotation comes back to the rotation.
        let noisy = r.matrix() * 2.5 + Matrix3::from_element(1e-9);
        assert!((nearest_rotation(&noisy).matrix() - r.matrix()).norm() < 1e-8);
    }
}
