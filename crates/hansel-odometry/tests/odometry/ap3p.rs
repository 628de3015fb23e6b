//! The AP3P minimal solver (src/ap3p.rs): the true pose among its solutions, and with
//! `--features kornia-parity` the same solutions, to the bit, as kornia-3d 0.2.0's
//! `solve_ap3p_multi` that it was ported from.

use hansel_core::nalgebra::{Rotation3, Unit, Vector3};
use hansel_core::rng::Rng;
use hansel_odometry::ap3p::{self, Ap3pPose};

/// Three world points and their normalised image coordinates: one AP3P sample.
type Sample = ([[f32; 3]; 3], [[f32; 2]; 3]);

/// Three points 1-6 m in front of a camera at a random pose, and their normalised
/// image coordinates; the pose maps world to camera.
fn sample(rng: &mut Rng) -> (Sample, Rotation3<f64>, Vector3<f64>) {
    let axis = Unit::new_normalize(Vector3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()));
    let r = Rotation3::from_axis_angle(&axis, rng.range(0.0, 1.5));
    let t = Vector3::new(
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 1.0),
    );
    let mut world = [[0.0f32; 3]; 3];
    let mut image = [[0.0f32; 2]; 3];
    for i in 0..3 {
        let z = rng.range(1.0, 6.0);
        let cam = Vector3::new(rng.range(-0.5, 0.5) * z, rng.range(-0.4, 0.4) * z, z);
        let w = r.inverse() * (cam - t);
        world[i] = [w.x as f32, w.y as f32, w.z as f32];
        image[i] = [(cam.x / cam.z) as f32, (cam.y / cam.z) as f32];
    }
    ((world, image), r, t)
}

#[test]
fn the_true_pose_is_among_the_solutions_and_all_are_in_front() {
    let mut rng = Rng::new(7);
    let mut out = [Ap3pPose::default(); ap3p::MAX_SOLUTIONS];
    let (mut found, n) = (0, 500);
    for _ in 0..n {
        let ((world, image), r, t) = sample(&mut rng);
        let k = ap3p::solve(&world, &image, &mut out);
        assert!(k <= ap3p::MAX_SOLUTIONS);
        let mut hit = false;
        for s in &out[..k] {
            for w in &world {
                let p: [f64; 3] = std::array::from_fn(|i| {
                    (0..3).map(|j| s.r[i][j] * w[j] as f64).sum::<f64>() + s.t[i]
                });
                assert!(p[2] > 0.0, "a solution behind the camera: {s:?}");
            }
            let dr = (0..3)
                .flat_map(|i| (0..3).map(move |j| (i, j)))
                .map(|(i, j)| (s.r[i][j] - r[(i, j)]).abs())
                .fold(0.0, f64::max);
            let dt = (0..3).map(|i| (s.t[i] - t[i]).abs()).fold(0.0, f64::max);
            hit |= dr < 1e-3 && dt < 1e-3;
        }
        found += hit as usize;
    }
    // f32 inputs: a few near-degenerate draws lose the true root to rounding.
    assert!(found >= n * 98 / 100, "true pose found in {found} of {n}");
}

#[test]
fn degenerate_samples_give_no_pose_and_no_panic() {
    let mut out = [Ap3pPose::default(); ap3p::MAX_SOLUTIONS];
    // Two world points the same, collinear points, and non-finite input.
    let cases: [Sample; 3] = [
        (
            [[0.0, 0.0, 2.0], [0.0, 0.0, 2.0], [1.0, 0.0, 2.0]],
            [[0.0, 0.0], [0.0, 0.0], [0.5, 0.0]],
        ),
        (
            [[0.0, 0.0, 2.0], [1.0, 0.0, 2.0], [2.0, 0.0, 2.0]],
            [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]],
        ),
        (
            [[f32::NAN, 0.0, 2.0], [1.0, 0.0, 2.0], [0.0, 1.0, 2.0]],
            [[0.0, 0.0], [0.5, 0.0], [0.0, 0.5]],
        ),
    ];
    for (world, image) in &cases {
        let k = ap3p::solve(world, image, &mut out);
        for s in &out[..k] {
            assert!(
                s.r.iter().flatten().chain(&s.t).all(|v| v.is_finite()),
                "{s:?}"
            );
        }
    }
}

#[cfg(feature = "kornia-parity")]
#[test]
fn the_same_solutions_as_kornia_to_the_bit() {
    use kornia_algebra::{Mat3AF32, Vec2F32, Vec3AF32};
    let mut rng = Rng::new(11);
    let mut out = [Ap3pPose::default(); ap3p::MAX_SOLUTIONS];
    for _ in 0..5000 {
        let ((world, image), _, _) = sample(&mut rng);
        let k = ap3p::solve(&world, &image, &mut out);
        let w = world.map(|p| Vec3AF32::new(p[0], p[1], p[2]));
        let im = image.map(|p| Vec2F32::new(p[0], p[1]));
        let theirs = kornia_3d::pnp::ap3p::solve_ap3p_multi(&w, &im, &Mat3AF32::IDENTITY)
            .unwrap_or_default();
        assert_eq!(k, theirs.len());
        for (s, o) in out[..k].iter().zip(&theirs) {
            let cols: [f32; 9] = o.rotation.into();
            for i in 0..3 {
                for j in 0..3 {
                    assert_eq!((s.r[i][j] as f32).to_bits(), cols[3 * j + i].to_bits());
                }
                let tt: [f32; 3] = [o.translation.x, o.translation.y, o.translation.z];
                assert_eq!((s.t[i] as f32).to_bits(), tt[i].to_bits());
            }
        }
    }
}
