//! Perspective-n-point in RANSAC: the camera motion from 3D points of the previous
//! frame (its measured depth) and their 2D matches in the current frame. This is how
//! the RGB-D method avoids both degeneracies of the five-point path on this robot:
//! a floor-only scene (the essential matrix's planar "twin") and pure rotation (no
//! epipolar baseline). With metric 3D points neither is ambiguous.
//!
//! 1. Minimal solver: AP3P ([`crate::ap3p`]: Ke and Roumeliotis 2017, OpenCV's AP3P as
//!    kornia-3d 0.2.0 ports it), three 3D-2D pairs, up to four poses, from f32 inputs
//!    on normalised coordinates (K = I), returned rounded to f32.
//! 2. MSAC on the reprojection error (Eq. "reprojection"):
//!    d_i = || pi(R X_i + t) - x_i ||, pi(X) = (X/Z, Y/Z), normalised units;
//!    a point behind the camera costs tau^2. OpenCV's `solvePnPRansac` counts
//!    inliers with the same error; iterations as `RANSACUpdateNumIters` (sample 3).
//! 3. Refit in f64 on the inliers: Levenberg-Marquardt on the reprojection residuals,
//!    R = exp([w]x) R0, t = t0 + v; inliers recomputed and refitted once more.

use hansel_core::nalgebra::{Matrix3, Rotation3, SVector, Vector2, Vector3};
use hansel_core::rng::Rng;

use crate::ap3p::{self, Ap3pPose};
use crate::msac;
use crate::optim::Lm;

/// PnP RANSAC settings; `threshold` in normalised image units.
#[derive(Clone, Copy, Debug)]
pub struct PnpConfig {
    pub threshold: f64,
    pub confidence: f64,
    pub max_iters: usize,
}

/// A PnP result: X_cur = R X_prev + t (metres), and its inliers.
#[derive(Clone, Debug)]
pub struct PnpEstimate {
    pub r: Matrix3<f64>,
    pub t: Vector3<f64>,
    pub inliers: usize,
    pub iterations: usize,
}

#[inline]
fn reproj2(r: &Matrix3<f64>, t: &Vector3<f64>, p: &Vector3<f64>, x: &Vector2<f64>) -> f64 {
    let q = r * p + t;
    if q.z <= 1e-9 {
        return f64::INFINITY;
    }
    let (u, v) = (q.x / q.z - x.x, q.y / q.z - x.y);
    u * u + v * v
}

fn msac(
    r: &Matrix3<f64>,
    t: &Vector3<f64>,
    pts: &[Vector3<f64>],
    x: &[Vector2<f64>],
    t2: f64,
    bound: f64,
) -> (f64, usize) {
    let errors2 = pts.iter().zip(x).map(|(p, xi)| reproj2(r, t, p, xi));
    msac::msac_cost(errors2, t2, bound)
}

fn pose_from(
    r0: &Matrix3<f64>,
    t0: &Vector3<f64>,
    p: &SVector<f64, 6>,
) -> (Matrix3<f64>, Vector3<f64>) {
    let r = Rotation3::new(Vector3::new(p[0], p[1], p[2])).matrix() * r0;
    (r, t0 + Vector3::new(p[3], p[4], p[5]))
}

/// The left Jacobian of SO(3) at w: exp([w + d]x) ~ exp([J_l(w) d]x) exp([w]x).
fn so3_left_jacobian(w: &Vector3<f64>) -> Matrix3<f64> {
    let th2 = w.norm_squared();
    let (a, b) = if th2 < 1e-6 {
        // Series of (1 - cos t)/t^2 and (t - sin t)/t^3 (error below 1e-15 here).
        (0.5 - th2 / 24.0, 1.0 / 6.0 - th2 / 120.0)
    } else {
        let th = th2.sqrt();
        ((1.0 - th.cos()) / th2, (th - th.sin()) / (th2 * th))
    };
    let k = skew(w);
    Matrix3::identity() + k * a + k * k * b
}

#[inline]
fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Levenberg-Marquardt on the reprojection residuals of the inliers over
/// R = exp([w]x) R0, t = t0 + v, with the analytic Jacobian: for q = R X + t,
/// d q / d w = -[R X]x J_l(w), d q / d v = I, and the projection's
/// d (q_x / q_z) / d q = (1 / z, 0, -q_x / z^2) (same for y).
fn refine(
    r0: Matrix3<f64>,
    t0: Vector3<f64>,
    pts: &[Vector3<f64>],
    x: &[Vector2<f64>],
    inlier: &[bool],
    lm: &mut Lm,
) -> (Matrix3<f64>, Vector3<f64>) {
    let (p, _) = lm.minimise_analytic(SVector::<f64, 6>::zeros(), 10, |p, res, jac| {
        let (r, t) = pose_from(&r0, &t0, p);
        let jl = so3_left_jacobian(&Vector3::new(p[0], p[1], p[2]));
        for i in 0..pts.len() {
            if inlier[i] {
                let u = r * pts[i];
                let q = u + t;
                let z = if q.z.abs() < 1e-9 { 1e-9 } else { q.z };
                let iz = 1.0 / z;
                let (px, py) = (q.x * iz, q.y * iz);
                res.push(px - x[i].x);
                res.push(py - x[i].y);
                // d e / d q for each residual, then d e / d w = (u x g)^T J_l.
                let gx = Vector3::new(iz, 0.0, -px * iz);
                let gy = Vector3::new(0.0, iz, -py * iz);
                let wx = jl.tr_mul(&u.cross(&gx));
                let wy = jl.tr_mul(&u.cross(&gy));
                jac.extend([wx.x, wx.y, wx.z, gx.x, gx.y, gx.z]);
                jac.extend([wy.x, wy.y, wy.z, gy.x, gy.y, gy.z]);
            }
        }
    });
    pose_from(&r0, &t0, &p)
}

/// PnP MSAC over 3D points `pts` (previous camera frame, metres) and their normalised
/// image points `x` in the current frame. `inlier` receives the final mask. `None` with
/// fewer than six pairs or when no sample gives a pose.
pub fn estimate(
    pts: &[Vector3<f64>],
    x: &[Vector2<f64>],
    cfg: &PnpConfig,
    rng: &mut Rng,
    lm: &mut Lm,
    inlier: &mut Vec<bool>,
) -> Option<PnpEstimate> {
    let n = pts.len().min(x.len());
    inlier.clear();
    inlier.resize(n, false);
    if n < 6 {
        return None;
    }
    let t2 = cfg.threshold * cfg.threshold;
    let mut sols = [Ap3pPose::default(); ap3p::MAX_SOLUTIONS];
    let (best, it) = msac::search::<(Matrix3<f64>, Vector3<f64>), 3>(
        n,
        cfg.confidence,
        cfg.max_iters,
        rng,
        |idx, emit| {
            let w: [[f32; 3]; 3] = std::array::from_fn(|j| {
                let p = pts[idx[j]];
                [p.x as f32, p.y as f32, p.z as f32]
            });
            let im: [[f32; 2]; 3] =
                std::array::from_fn(|j| [x[idx[j]].x as f32, x[idx[j]].y as f32]);
            let found = ap3p::solve(&w, &im, &mut sols);
            // Rounded to f32, as the solver's results always were (kornia-3d's types):
            // the figures in docs/ were measured so, and the f64 refit follows anyway.
            let f32_then_f64 = |v: f64| v as f32 as f64;
            for s in &sols[..found] {
                let r = Matrix3::from_fn(|i, j| f32_then_f64(s.r[i][j]));
                let t = Vector3::from_fn(|i, _| f32_then_f64(s.t[i]));
                if r.iter().all(|v| v.is_finite()) && t.iter().all(|v| v.is_finite()) {
                    emit((r, t));
                }
            }
        },
        |(r, t), bound| msac(r, t, pts, x, t2, bound),
    );
    let (mut r, mut t) = best?.model;
    // Orthonormalise the f32 rotation before refining.
    r = crate::pose::nearest_rotation(&r).into_inner();
    for _ in 0..2 {
        let mut count = 0;
        for i in 0..n {
            inlier[i] = reproj2(&r, &t, &pts[i], &x[i]) <= t2;
            count += inlier[i] as usize;
        }
        if count < 6 {
            break;
        }
        (r, t) = refine(r, t, pts, x, inlier, lm);
    }
    let mut count = 0;
    for i in 0..n {
        inlier[i] = reproj2(&r, &t, &pts[i], &x[i]) <= t2;
        count += inlier[i] as usize;
    }
    Some(PnpEstimate {
        r,
        t,
        inliers: count,
        iterations: it,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let r0 = *Rotation3::from_euler_angles(0.1, -0.2, 0.05).matrix();
        let t0 = Vector3::new(0.01, -0.02, 0.03);
        let pts = [Vector3::new(0.3, -0.1, 1.2), Vector3::new(-0.4, 0.2, 2.0)];
        let x = [Vector2::new(0.1, 0.0), Vector2::new(-0.2, 0.1)];
        let p0 = SVector::<f64, 6>::new(0.05, -0.03, 0.02, 0.01, 0.0, -0.01);
        let f = |p: &SVector<f64, 6>| -> Vec<f64> {
            let (r, t) = pose_from(&r0, &t0, p);
            pts.iter()
                .zip(&x)
                .flat_map(|(pt, xi)| {
                    let q = r * pt + t;
                    [q.x / q.z - xi.x, q.y / q.z - xi.y]
                })
                .collect()
        };
        let (r, t) = pose_from(&r0, &t0, &p0);
        let jl = so3_left_jacobian(&Vector3::new(p0[0], p0[1], p0[2]));
        for (k, pt) in pts.iter().enumerate() {
            let u = r * pt;
            let q = u + t;
            let iz = 1.0 / q.z;
            let g = [
                Vector3::new(iz, 0.0, -q.x * iz * iz),
                Vector3::new(0.0, iz, -q.y * iz * iz),
            ];
            for (c, g) in g.iter().enumerate() {
                let w = jl.tr_mul(&u.cross(g));
                let row = [w.x, w.y, w.z, g.x, g.y, g.z];
                for j in 0..6 {
                    let h = 1e-6;
                    let (mut a, mut b) = (p0, p0);
                    a[j] += h;
                    b[j] -= h;
                    let fd = (f(&a)[2 * k + c] - f(&b)[2 * k + c]) / (2.0 * h);
                    assert!((fd - row[j]).abs() < 1e-7, "{k} {c} {j}: {fd} {}", row[j]);
                }
            }
        }
    }

    #[test]
    fn recovers_a_planar_floor_motion_exactly_enough() {
        // Points on a floor plane 0.2 m below a camera pitched down: the scene where the
        // five-point path has its twin.
        let mut rng = Rng::new(5);
        let pitch = Rotation3::from_axis_angle(&Vector3::x_axis(), -25f64.to_radians());
        let (mut pts, mut x) = (vec![], vec![]);
        let r = *Rotation3::from_euler_angles(0.0, 0.03, 0.0).matrix();
        let t = Vector3::new(0.004, 0.001, -0.024);
        for i in 0..150 {
            // floor point in a level camera frame (y down): y = 0.2
            let p_level = Vector3::new(rng.range(-0.5, 0.5), 0.2, rng.range(0.4, 2.0));
            let p = pitch * p_level;
            let q = r * p + t;
            let nz = 0.3 / 617.0;
            pts.push(p * (1.0 + 0.001 * rng.gaussian()));
            if i % 8 == 0 {
                x.push(Vector2::new(rng.range(-0.5, 0.5), rng.range(-0.4, 0.4)));
            } else {
                x.push(Vector2::new(
                    q.x / q.z + nz * rng.gaussian(),
                    q.y / q.z + nz * rng.gaussian(),
                ));
            }
        }
        let cfg = PnpConfig {
            threshold: 2.0 / 617.0,
            confidence: 0.999,
            max_iters: 200,
        };
        let mut inl = vec![];
        let est = estimate(
            &pts,
            &x,
            &cfg,
            &mut Rng::new(2),
            &mut Lm::default(),
            &mut inl,
        )
        .unwrap();
        let terr = (est.t - t).norm();
        assert!(terr < 0.002, "translation error {terr} m");
        assert!(est.inliers >= 125, "{}", est.inliers);
        assert!(estimate(
            &pts[..5],
            &x[..5],
            &cfg,
            &mut Rng::new(2),
            &mut Lm::default(),
            &mut inl
        )
        .is_none());
    }
}
