//! Trajectory error metrics, as the `evo` package computes them.
//!
//! - ATE (`evo_ape tum gt est --align`): the estimated positions are aligned to ground
//!   truth by the SE(3) that minimises sum |q_i - (R p_i + t)|^2 (Umeyama 1991,
//!   Eq. "Umeyama", without scale): with means mu_p, mu_q and
//!   Sigma = 1/n sum (q_i - mu_q)(p_i - mu_p)^T = U D V^T,
//!   R = U S V^T, S = diag(1, 1, -1) if det(U) det(V) < 0 else I, t = mu_q - R mu_p.
//!   The errors are |q_i - (R p_i + t)|; reported as rmse, mean, median, std
//!   (population), min, max, sse.
//! - RPE per metre (`evo_rpe --delta 1 --delta_unit m`, translation part): pairs (i, j)
//!   of consecutive ids where the estimate's path has grown by at least delta;
//!   error |trans((Q_i^-1 Q_j)^-1 (P_i^-1 P_j))|, divided by delta.
//! - Per-step relative motion errors (hansel's VO checks).

use hansel_core::nalgebra::{Matrix3, Vector3, SVD};
use hansel_core::Pose3;
use serde::{Deserialize, Serialize};

use crate::essential::median;

/// Summary statistics of an error sequence, as evo's `get_all_statistics`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    pub rmse: f64,
    pub mean: f64,
    pub median: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
    pub sse: f64,
    pub count: usize,
}

impl ErrorStats {
    /// `None` for an empty sequence.
    pub fn of(errors: &[f64]) -> Option<ErrorStats> {
        let n = errors.len();
        if n == 0 {
            return None;
        }
        let sse: f64 = errors.iter().map(|e| e * e).sum();
        let mean = errors.iter().sum::<f64>() / n as f64;
        let var = errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n as f64;
        let mut v = errors.to_vec();
        Some(ErrorStats {
            rmse: (sse / n as f64).sqrt(),
            mean,
            median: median(&mut v).unwrap_or(f64::NAN),
            std: var.sqrt(),
            min: errors.iter().copied().fold(f64::INFINITY, f64::min),
            max: errors.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            sse,
            count: n,
        })
    }
}

/// Eq. "Umeyama" without scale: (R, t) with q ~ R p + t. `None` for fewer than 3
/// pairs or a failed SVD.
pub fn umeyama_se3(p: &[Vector3<f64>], q: &[Vector3<f64>]) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let n = p.len();
    if n < 3 || q.len() != n {
        return None;
    }
    let mp = p.iter().sum::<Vector3<f64>>() / n as f64;
    let mq = q.iter().sum::<Vector3<f64>>() / n as f64;
    let mut sigma = Matrix3::zeros();
    for (a, b) in p.iter().zip(q) {
        sigma += (b - mq) * (a - mp).transpose();
    }
    sigma /= n as f64;
    let svd = SVD::new(sigma, true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut s = Matrix3::identity();
    if u.determinant() * vt.determinant() < 0.0 {
        s[(2, 2)] = -1.0;
    }
    let r = u * s * vt;
    Some((r, mq - r * mp))
}

/// ATE after SE(3) alignment of `est` to `gt` (same length, associated pairs).
pub fn ate(gt: &[Pose3], est: &[Pose3]) -> Option<ErrorStats> {
    let p: Vec<Vector3<f64>> = est.iter().map(|x| x.translation()).collect();
    let q: Vec<Vector3<f64>> = gt.iter().map(|x| x.translation()).collect();
    let (r, t) = umeyama_se3(&p, &q)?;
    let e: Vec<f64> = p
        .iter()
        .zip(&q)
        .map(|(a, b)| (b - (r * a + t)).norm())
        .collect();
    ErrorStats::of(&e)
}

/// evo's `filter_pairs_by_path` (not all pairs): id 0, then every id where the
/// accumulated path of `poses` since the last id reaches `delta_m`; consecutive ids are
/// paired. `evo_rpe` takes the path of the *estimate* unless `--pairs_from_reference`.
pub fn pairs_by_path(poses: &[Pose3], delta_m: f64) -> Vec<(usize, usize)> {
    if poses.is_empty() {
        return vec![];
    }
    let mut ids = vec![0];
    let mut prev = poses[0].translation();
    let mut path = 0.0;
    for (i, g) in poses.iter().enumerate().skip(1) {
        let c = g.translation();
        path += (c - prev).norm();
        prev = c;
        if path >= delta_m {
            ids.push(i);
            path = 0.0;
        }
    }
    ids.windows(2).map(|w| (w[0], w[1])).collect()
}

/// RPE translation errors over `pairs`, divided by `delta_m` (error per metre).
pub fn rpe_per_metre(
    gt: &[Pose3],
    est: &[Pose3],
    delta_m: f64,
    pairs: &[(usize, usize)],
) -> Option<ErrorStats> {
    let e: Vec<f64> = pairs
        .iter()
        .filter(|(i, j)| *i < gt.len() && *j < gt.len() && *j < est.len())
        .map(|&(i, j)| {
            let dq = gt[i].inverse().compose(&gt[j]);
            let dp = est[i].inverse().compose(&est[j]);
            dq.inverse().compose(&dp).translation().norm() / delta_m
        })
        .collect();
    ErrorStats::of(&e)
}

/// The error of one relative motion: |t_est - t_gt| (m) and the angle between the two
/// translation directions (deg; `None` when either is below 1e-9 m), and the rotation
/// error angle (deg). Inputs are T_prev_cur (the motion of the camera).
pub fn step_error(gt: &Pose3, est: &Pose3) -> (f64, Option<f64>, f64) {
    let (a, b) = (gt.translation(), est.translation());
    let dir = (a.norm() > 1e-9 && b.norm() > 1e-9).then(|| {
        (a.dot(&b) / (a.norm() * b.norm()))
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees()
    });
    let rot = (gt.rotation().inverse() * est.rotation())
        .angle()
        .to_degrees();
    ((a - b).norm(), dir, rot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hansel_core::nalgebra::{Isometry3, Translation3, UnitQuaternion};

    fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Pose3 {
        Pose3 {
            iso: Isometry3::from_parts(
                Translation3::new(x, y, z),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
            ),
        }
    }

    #[test]
    fn a_rigidly_moved_trajectory_has_zero_ate_and_rpe() {
        let gt: Vec<Pose3> = (0..50)
            .map(|i| pose(0.1 * i as f64, (0.2 * i as f64).sin(), 0.0, 0.05 * i as f64))
            .collect();
        let off = pose(1.0, -2.0, 0.5, 0.7);
        let est: Vec<Pose3> = gt.iter().map(|g| off.compose(g)).collect();
        let a = ate(&gt, &est).unwrap();
        assert!(a.rmse < 1e-12 && a.max < 1e-12, "{a:?}");
        let pairs = pairs_by_path(&gt, 1.0);
        assert!(pairs.len() >= 3);
        assert!(rpe_per_metre(&gt, &est, 1.0, &pairs).unwrap().max < 1e-12);
        // A constant 0.1 m offset in z after alignment of a planar path stays 0 (pure
        // translation is aligned away); noise does not.
        let noisy: Vec<Pose3> = est
            .iter()
            .enumerate()
            .map(|(i, e)| pose(0.0, 0.0, if i % 2 == 0 { 0.01 } else { -0.01 }, 0.0).compose(e))
            .collect();
        let a = ate(&gt, &noisy).unwrap();
        assert!(a.rmse > 0.005 && a.rmse < 0.0101, "{a:?}");
        let s = ErrorStats::of(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!((s.median, s.mean, s.max, s.sse), (2.5, 2.5, 4.0, 30.0));
        assert!((s.std - 1.25f64.sqrt()).abs() < 1e-12);
    }
}
