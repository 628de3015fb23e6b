//! The line's direction on the floor from the near blob, for the confirmation test.
//!
//! The paper's confirmation test (area and centroid row) also passes when the robot,
//! spinning in Stage 1, stops across the line: a line crossing the view at 80 deg is a
//! big blob low in the image. Ground truth (PROTOCOL.md section 5) calls such a
//! confirmation false (heading more than 60 deg from the line). So hansel can also
//! require the blob to run roughly along the robot's heading.
//!
//! The blob's bounding box is back-projected onto the floor plane through the camera
//! mount (pinhole, pitched camera, z = 0 floor): the box's depth extent along the
//! heading, at its centre column, and its lateral extent, at its centroid row, less
//! the paint's width. A straight line crossing the box from corner to corner makes the
//! angle atan(lateral / depth) with the heading. The image's side edges clip a steep
//! line, which makes the estimate low near 90 deg but keeps the order of angles, which
//! is all the threshold needs.

use hansel_core::Intrinsics;
use hansel_odometry::CameraMount;
use hansel_perception::BlobStats;

/// Where the ray through pixel (u, v) meets the floor, in the robot frame
/// (forward, left) in metres; `None` above the horizon.
pub fn floor_point(k: &Intrinsics, mount: &CameraMount, u: f64, v: f64) -> Option<[f64; 2]> {
    let (s, c) = mount.pitch_down_deg.to_radians().sin_cos();
    let a = (u - k.cx) / k.fx;
    let b = (v - k.cy) / k.fy;
    // The ray a x_c + b y_c + z_c, with the camera pitched down: z_c = forward c -
    // up s, y_c (image down) = -up c - forward s, x_c = right.
    let forward = c - b * s;
    let up = -s - b * c;
    if up >= -1e-9 {
        return None;
    }
    let t = mount.height_m / -up;
    Some([mount.forward_m + t * forward, -t * a])
}

/// The angle between the near blob's line and the robot's heading on the floor,
/// degrees in [0, 90]; `None` when the box does not project onto the floor.
pub fn blob_line_angle_deg(
    blob: &BlobStats,
    k: &Intrinsics,
    mount: &CameraMount,
    line_width_m: f64,
) -> Option<f64> {
    let b = blob.bbox;
    let (x0, x1) = (b.x as f64, (b.x + b.width.max(1) - 1) as f64);
    let (y0, y1) = (b.y as f64, (b.y + b.height.max(1) - 1) as f64);
    let uc = (x0 + x1) / 2.0;
    let top = floor_point(k, mount, uc, y0)?;
    let bottom = floor_point(k, mount, uc, y1)?;
    let vc = blob.centroid_px[1];
    let left = floor_point(k, mount, x0, vc)?;
    let right = floor_point(k, mount, x1, vc)?;
    let depth = (top[0] - bottom[0]).abs();
    let lateral = ((left[1] - right[1]).abs() - line_width_m).max(0.0);
    Some(lateral.atan2(depth).to_degrees())
}

#[cfg(test)]
mod tests {
    use super::*;
    use hansel_perception::PixelRect;

    fn mount() -> CameraMount {
        CameraMount {
            height_m: 0.2,
            forward_m: 0.05,
            pitch_down_deg: 25.0,
            roll_deg: 0.0,
        }
    }

    /// Projects a floor point (robot frame) into the image: the inverse of
    /// `floor_point`.
    fn project(k: &Intrinsics, m: &CameraMount, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = m.pitch_down_deg.to_radians().sin_cos();
        let (f, l, u) = (p[0] - m.forward_m, p[1], -m.height_m);
        // Camera axes in the robot frame (forward, left, up).
        let z = [c, 0.0, -s];
        let y = [-s, 0.0, -c];
        let x = [0.0, -1.0, 0.0];
        let dot = |a: [f64; 3]| a[0] * f + a[1] * l + a[2] * u;
        let zc = dot(z);
        [k.cx + k.fx * dot(x) / zc, k.cy + k.fy * dot(y) / zc]
    }

    #[test]
    fn floor_points_round_trip_through_the_pinhole() {
        let k = Intrinsics::paper();
        let m = mount();
        for p in [[0.3, 0.0], [0.45, 0.1], [0.25, -0.12], [1.0, 0.4]] {
            let uv = project(&k, &m, p);
            let q = floor_point(&k, &m, uv[0], uv[1]).unwrap();
            assert!(
                (q[0] - p[0]).abs() < 1e-9 && (q[1] - p[1]).abs() < 1e-9,
                "{p:?} {q:?}"
            );
        }
        // The principal point meets the floor where the optical axis does.
        let q = floor_point(&k, &m, k.cx, k.cy).unwrap();
        let reach = 0.05 + 0.2 / 25f64.to_radians().tan();
        assert!((q[0] - reach).abs() < 1e-9 && q[1].abs() < 1e-12);
        // The horizon is at v = cy - fy tan(25 deg) = -47.7 (above the image): row 0
        // still sees the floor, far away; above the horizon there is none.
        assert!(floor_point(&k, &m, k.cx, 0.0).unwrap()[0] > 2.5);
        assert!(floor_point(&k, &m, k.cx, -60.0).is_none());
    }

    /// The bounding box in the near half-image of a straight 5 cm line through the
    /// floor point 0.3 m ahead at `angle_deg` to the heading.
    fn blob_of_line(angle_deg: f64) -> BlobStats {
        let k = Intrinsics::paper();
        let m = mount();
        let (s, c) = angle_deg.to_radians().sin_cos();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        let (mut sum, mut n) = ([0.0; 2], 0.0);
        for i in -400..=400 {
            for w in [-0.025, 0.0, 0.025] {
                let t = i as f64 * 0.002;
                let p = [0.3 + t * c - w * s, t * s + w * c];
                let uv = project(&k, &m, p);
                if uv[0] < 0.0 || uv[0] > 639.0 || uv[1] < 240.0 || uv[1] > 479.0 {
                    continue;
                }
                for j in 0..2 {
                    lo[j] = lo[j].min(uv[j]);
                    hi[j] = hi[j].max(uv[j]);
                    sum[j] += uv[j];
                }
                n += 1.0;
            }
        }
        BlobStats {
            area_px: 5000,
            centroid_px: [sum[0] / n, sum[1] / n],
            bbox: PixelRect {
                x: lo[0] as u32,
                y: lo[1] as u32,
                width: (hi[0] - lo[0]) as u32 + 1,
                height: (hi[1] - lo[1]) as u32 + 1,
            },
        }
    }

    #[test]
    fn the_angle_of_a_line_orders_lines_by_how_much_they_cross() {
        let k = Intrinsics::paper();
        let m = mount();
        let angle = |a: f64| blob_line_angle_deg(&blob_of_line(a), &k, &m, 0.05).unwrap();
        assert!(angle(0.0) < 5.0, "{}", angle(0.0));
        assert!((angle(30.0) - 30.0).abs() < 8.0, "{}", angle(30.0));
        // Monotonic, and steep crossings read as steep.
        let mut last = -1.0;
        for a in [0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 85.0] {
            let g = angle(a);
            assert!(g > last, "{a}: {g} after {last}");
            last = g;
        }
        assert!(angle(80.0) > 55.0, "{}", angle(80.0));
    }
}
