//! The near blob's line on the floor, for the controller's confirmation and threat
//! tests (hansel's addition; the paper's confirmation test looks at area and centroid
//! row only).
//!
//! The paper's confirmation test also passes when the robot, spinning in Stage 1,
//! stops across the line, or facing a box or cone whose colour is near the line's hue
//! (its face too close for the depth gate): a big blob low in the image. Ground truth
//! (PROTOCOL.md section 5) calls a confirmation more than 60 deg off the line false.
//! So hansel can also require the blob to be a line that runs roughly along the
//! robot's heading, and near the robot.
//!
//! The angle: the near mask's row through the blob's centroid is back-projected onto
//! the floor ([`CameraMount::floor_point`]: pinhole, pitched camera, z = 0 floor). A
//! straight line of width w that makes the angle a with the heading cuts that row over
//! a lateral width w / cos(a), so a = acos(w / cut). A line along the heading cuts
//! about w; a crossing line, a box face or a cone cut far more. (Anti-aliased edges and
//! the median blur widen the cut a little, which reads as a few degrees.)
//!
//! The line's distance from the robot: the centre of the blob's pixels on every few
//! rows is back-projected onto the floor, a straight line is fitted through those
//! points by least squares (lateral offset as a function of forward distance), and its
//! distance from the axle midpoint is read off. Ground truth also refuses a
//! confirmation with the robot more than 0.25 m from the line, and a spin that stops
//! 0.3 m beside the line sees it well. The same fitted line, extended ahead, is the
//! followed line's path for the controller's threat test.

use hansel_core::{CameraMount, Intrinsics};

/// Rows of the near blob between the points of the floor line fit.
pub const FIT_ROW_STEP: usize = 4;

/// The most points [`FloorPoints`] holds (every 4th row of a 480-row frame's near half,
/// some rows twice where the blob branches).
pub const MAX_FLOOR_POINTS: usize = 96;

/// Points of the line's centre on the floor in the robot frame (forward, left; metres),
/// in a fixed buffer (a frame allocates nothing).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorPoints {
    xy: [[f32; 2]; MAX_FLOOR_POINTS],
    len: usize,
}

impl Default for FloorPoints {
    fn default() -> Self {
        FloorPoints {
            xy: [[0.0; 2]; MAX_FLOOR_POINTS],
            len: 0,
        }
    }
}

impl FloorPoints {
    /// Adds a point; false (and nothing added) when full.
    pub fn push(&mut self, p: [f64; 2]) -> bool {
        if self.len == MAX_FLOOR_POINTS {
            return false;
        }
        self.xy[self.len] = [p[0] as f32, p[1] as f32];
        self.len += 1;
        true
    }
    pub fn as_slice(&self) -> &[[f32; 2]] {
        &self.xy[..self.len]
    }
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The angle between the heading and the line's stretch nearest the robot,
    /// degrees in [0, 90]: the chain of points from the nearest one over `span_m` of
    /// forward distance, one a row (where a row crosses two branches, the point
    /// nearest the chain's last one: at a corner the incoming arm, not the other arm's
    /// stub), and the principal axis of the chain. `None` with fewer than three rows
    /// there. A line seen crossing the view obliquely has no stretch along the heading.
    /// (A run cut by the image's side has its point half the line's width in from its
    /// inner edge: a line nearly across the view, cut by the side on each row, reads
    /// as running along the heading.)
    pub fn nearest_stretch_angle_deg(&self, span_m: f64) -> Option<f64> {
        // Points of one image row share their forward distance on a flat floor.
        const SAME_ROW_M: f64 = 1e-4;
        let pts = self.as_slice();
        let first = *pts.first()?;
        let x0 = f64::from(first[0]);
        let mut last = [x0, f64::from(first[1])];
        let mut row: Option<[f64; 2]> = None;
        let (mut n, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let mut add = |p: [f64; 2]| {
            n += 1.0;
            sx += p[0];
            sy += p[1];
            sxx += p[0] * p[0];
            syy += p[1] * p[1];
            sxy += p[0] * p[1];
        };
        add(last);
        for p in &pts[1..] {
            let p = [f64::from(p[0]), f64::from(p[1])];
            if p[0] > x0 + span_m {
                break;
            }
            if p[0] <= last[0] + SAME_ROW_M {
                continue; // the nearest row's other branch
            }
            match row {
                Some(r) if (p[0] - r[0]).abs() <= SAME_ROW_M => {
                    if (p[1] - last[1]).abs() < (r[1] - last[1]).abs() {
                        row = Some(p);
                    }
                }
                Some(r) => {
                    add(r);
                    last = r;
                    row = Some(p);
                }
                None => row = Some(p),
            }
        }
        if let Some(r) = row {
            add(r);
        }
        if n < 3.0 {
            return None;
        }
        let (sxx, syy, sxy) = (sxx - sx * sx / n, syy - sy * sy / n, sxy - sx * sy / n);
        // The principal axis's angle from the forward axis.
        let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        Some(theta.abs().to_degrees())
    }
}

/// What the tracker measured of the near blob's line on the floor.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NearLine {
    /// The angle between the line and the heading, degrees in [0, 90], from the cut of
    /// the near mask's row through the blob's centroid; `None` when that row holds no
    /// line or does not meet the floor.
    pub angle_deg: Option<f64>,
    /// The straight floor line through the blob's rows; `None` with too few rows.
    pub floor: Option<FloorLine>,
    /// The line's centre on the floor: one point per run of the blob's pixels on every
    /// [`FIT_ROW_STEP`]-th row (a row that crosses two branches of the line gives two). A
    /// run cut by the image's side holds part of the line: its point is half the line's
    /// width in from the run's inner edge. Nearest rows first.
    pub points: FloorPoints,
}

/// The line's centre on the floor for one run `x0..x1` of its pixels on image row `v`
/// of a `width`-pixel image, or `None` for a run that spans the whole row or misses the
/// floor.
pub fn run_centre_on_floor(
    x0: usize,
    x1: usize,
    v: f64,
    width: usize,
    k: &Intrinsics,
    mount: &CameraMount,
    line_width_m: f64,
) -> Option<[f64; 2]> {
    let (left, right) = (x0 == 0, x1 >= width);
    let u = match (left, right) {
        (true, true) => return None,
        (false, false) => 0.5 * (x0 + x1) as f64,
        _ => {
            // Half the line's width in pixels on this row.
            let a = mount.floor_point(k, k.cx - 0.5, v)?;
            let b = mount.floor_point(k, k.cx + 0.5, v)?;
            let half_px = 0.5 * line_width_m / (a[1] - b[1]).abs().max(1e-9);
            if left {
                x1 as f64 - half_px
            } else {
                x0 as f64 + half_px
            }
        }
    };
    mount.floor_point(k, u, v)
}

/// The angle between the line and the robot's heading on the floor, degrees in
/// [0, 90], from `mask_row` (the near mask's row at image row `v`, non-zero = line);
/// `None` when the row holds no line pixel or does not meet the floor.
pub fn line_angle_deg(
    mask_row: &[u8],
    v: f64,
    k: &Intrinsics,
    mount: &CameraMount,
    line_width_m: f64,
) -> Option<f64> {
    let n = mask_row.iter().filter(|&&m| m != 0).count();
    if n == 0 {
        return None;
    }
    // Lateral metres per pixel at this row (constant along a row of a level floor).
    let a = mount.floor_point(k, k.cx - 0.5, v)?;
    let b = mount.floor_point(k, k.cx + 0.5, v)?;
    let cut = n as f64 * (a[1] - b[1]).abs();
    Some((line_width_m / cut).min(1.0).acos().to_degrees())
}

/// The line's width on the floor from `mask_row` (the near mask's row at image row
/// `v`) where the line runs at `angle_rad` to the heading: the row's one run of line
/// pixels, its lateral extent times the cosine of that angle. `None` when the row holds
/// no run, more than one, or one the image's edge cuts.
pub fn line_width_on_floor(
    mask_row: &[u8],
    v: f64,
    angle_rad: f64,
    k: &Intrinsics,
    mount: &CameraMount,
) -> Option<f64> {
    let x0 = mask_row.iter().position(|&m| m != 0)?;
    let x1 = x0 + mask_row[x0..].iter().take_while(|&&m| m != 0).count();
    if x0 == 0 || x1 >= mask_row.len() || mask_row[x1..].iter().any(|&m| m != 0) {
        return None;
    }
    let a = mount.floor_point(k, x0 as f64, v)?;
    let b = mount.floor_point(k, x1 as f64, v)?;
    Some((a[1] - b[1]).abs() * angle_rad.cos())
}

/// A straight line on the floor in the robot frame: lateral = `lateral_m` + `slope` x
/// forward (metres, lateral positive to the left).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorLine {
    pub lateral_m: f64,
    pub slope: f64,
}

impl FloorLine {
    /// Distance from the robot (axle midpoint) to the line, metres.
    pub fn distance_from_robot_m(&self) -> f64 {
        self.lateral_m.abs() / self.slope.hypot(1.0)
    }

    /// The line's lateral offset at `forward_m` ahead of the axle.
    pub fn lateral_at(&self, forward_m: f64) -> f64 {
        self.lateral_m + self.slope * forward_m
    }
}

/// The straight floor line through the centres of the mask's set pixels on every
/// `step`-th row of `rows` (image rows; `mask` holds `width`-pixel rows starting at
/// image row `row_offset`), counting only columns `cols`, and leaving out rows where
/// the line runs into the image's side. `None` with fewer than 3 such rows, or for a
/// fit that runs across the heading (no forward extent).
#[allow(clippy::too_many_arguments)]
pub fn fit_floor_line(
    mask: &[u8],
    width: usize,
    row_offset: usize,
    rows: std::ops::Range<usize>,
    cols: std::ops::Range<usize>,
    step: usize,
    k: &Intrinsics,
    mount: &CameraMount,
) -> Option<FloorLine> {
    // Sums for the fit lateral = a + b forward.
    let (mut n, mut sf, mut sl, mut sff, mut sfl) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for v in rows.step_by(step.max(1)) {
        let Some(r) = v.checked_sub(row_offset) else {
            continue;
        };
        let Some(row) = mask.get(r * width..(r + 1) * width) else {
            break;
        };
        let Some(row) = row.get(cols.clone()) else {
            continue;
        };
        let (mut count, mut sum) = (0usize, 0usize);
        for (i, &m) in row.iter().enumerate() {
            if m != 0 {
                count += 1;
                sum += i;
            }
        }
        // A row the image's side cuts holds only part of the line: its centre is off.
        let cut_by_side = (row.first() != Some(&0) && cols.start == 0)
            || (row.last() != Some(&0) && cols.end >= width);
        if count == 0 || cut_by_side {
            continue;
        }
        let u = cols.start as f64 + sum as f64 / count as f64 + 0.5;
        let Some([f, l]) = mount.floor_point(k, u, v as f64 + 0.5) else {
            continue;
        };
        n += 1.0;
        sf += f;
        sl += l;
        sff += f * f;
        sfl += f * l;
    }
    let det = n * sff - sf * sf;
    if n < 3.0 || det <= 1e-9 * n * n {
        return None;
    }
    let slope = (n * sfl - sf * sl) / det;
    Some(FloorLine {
        lateral_m: (sl - slope * sf) / n,
        slope,
    })
}

#[cfg(test)]
mod tests {

    /// Points of a straight line through `(x, y0)` at `angle_deg` to the heading, one
    /// a forward distance from 0.24 m on (rows 2 mm apart, as at the image's bottom).
    fn straight(y0: f64, angle_deg: f64, rows: usize) -> Vec<[f64; 2]> {
        let t = angle_deg.to_radians().tan();
        (0..rows)
            .map(|i| {
                let x = 0.24 + 0.002 * i as f64;
                [x, y0 + t * (x - 0.24)]
            })
            .collect()
    }

    fn floor_points(pts: &[[f64; 2]]) -> FloorPoints {
        let mut f = FloorPoints::default();
        for &p in pts {
            assert!(f.push(p));
        }
        f
    }

    #[test]
    fn the_nearest_stretch_angle_is_the_lines_angle_to_the_heading() {
        for a in [0.0, 20.0, -35.0, 60.0, 80.0] {
            let f = floor_points(&straight(0.02, a, 40));
            let got = f.nearest_stretch_angle_deg(0.10).unwrap();
            assert!((got - f64::abs(a)).abs() < 0.5, "{a}: {got}");
        }
        assert_eq!(
            floor_points(&straight(0.0, 0.0, 2)).nearest_stretch_angle_deg(0.1),
            None
        );
    }

    #[test]
    fn where_rows_cross_two_branches_the_stretch_follows_the_nearest_point() {
        // An arm along the heading 0.1 m to the right and, on the same rows, the
        // other arm's stub crossing at 75 deg: rows nearest first, the arm first.
        let arm = straight(-0.1, 5.0, 30);
        let stub = straight(0.05, -75.0, 30);
        // Each row's two points, `first` before `second`.
        let rows = |first: &[[f64; 2]], second: &[[f64; 2]]| {
            let pts: Vec<[f64; 2]> = first
                .iter()
                .zip(second)
                .flat_map(|(a, b)| [*a, *b])
                .collect();
            floor_points(&pts).nearest_stretch_angle_deg(0.03).unwrap()
        };
        let got = rows(&arm, &stub);
        assert!((got - 5.0).abs() < 1.0, "{got}");
        // Starting on the stub, the chain follows the stub.
        let got = rows(&stub, &arm);
        assert!(got > 70.0, "{got}");
    }

    use super::*;

    fn mount() -> CameraMount {
        CameraMount::protocol()
    }

    /// The near-mask row at image row 360 of a straight line of `width_m` through
    /// the floor point ahead at `angle_deg` to the heading.
    fn row_of_line(angle_deg: f64, width_m: f64) -> Vec<u8> {
        let k = Intrinsics::paper();
        let m = mount();
        let v = 360.0;
        let (s, c) = angle_deg.to_radians().sin_cos();
        let centre = m.floor_point(&k, k.cx, v).unwrap();
        (0..640)
            .map(|u| {
                let p = m.floor_point(&k, u as f64 + 0.5, v).unwrap();
                // Distance from the line through `centre` with direction (c, s).
                let d = ((p[0] - centre[0]) * s - (p[1] - centre[1]) * c).abs();
                (d <= width_m / 2.0) as u8
            })
            .collect()
    }

    #[test]
    fn the_cut_width_gives_the_lines_angle() {
        let k = Intrinsics::paper();
        let m = mount();
        let angle = |a: f64| line_angle_deg(&row_of_line(a, 0.05), 360.0, &k, &m, 0.05).unwrap();
        for a in [0.0, 20.0, 40.0, 55.0, 70.0] {
            // A few degrees from pixel rounding near 0 (acos is flat there).
            let tol = if a < 10.0 { 12.0 } else { 3.0 };
            assert!((angle(a) - a).abs() < tol, "{a}: {}", angle(a));
        }
        // A full-width blob (a box face) reads as a steep crossing; an empty row as none.
        assert!(line_angle_deg(&[1u8; 640], 360.0, &k, &m, 0.05).unwrap() > 75.0);
        assert!(line_angle_deg(&[0u8; 640], 360.0, &k, &m, 0.05).is_none());
    }

    /// The near half (rows 240..480) of a straight floor line of 5 cm at `offset_m` to
    /// the left of the robot, at `angle_deg` to the heading, crossing the lateral axis
    /// there.
    fn half_of_line(offset_m: f64, angle_deg: f64) -> Vec<u8> {
        let k = Intrinsics::paper();
        let m = mount();
        let (s, c) = angle_deg.to_radians().sin_cos();
        let mut mask = vec![0u8; 640 * 240];
        for v in 240..480 {
            for u in 0..640 {
                let p = m.floor_point(&k, u as f64 + 0.5, v as f64 + 0.5).unwrap();
                let d = (p[0] * s - (p[1] - offset_m) * c).abs();
                mask[(v - 240) * 640 + u] = (d <= 0.025) as u8;
            }
        }
        mask
    }

    #[test]
    fn the_floor_fit_gives_the_lines_distance_from_the_robot() {
        let k = Intrinsics::paper();
        let m = mount();
        for (offset, angle) in [
            (0.0, 0.0),
            (0.1, 10.0),
            (0.15, -20.0),
            (-0.2, 15.0),
            (0.3, -25.0),
        ] {
            let mask = half_of_line(offset, angle);
            let fit = fit_floor_line(&mask, 640, 240, 240..480, 0..640, 4, &k, &m)
                .unwrap_or_else(|| panic!("{offset} {angle}: no fit"));
            let d = fit.distance_from_robot_m();
            let want = offset * angle.to_radians().cos();
            let lateral_1m = offset + angle.to_radians().tan();
            assert!((fit.lateral_at(1.0) - lateral_1m).abs() < 0.01);
            assert!(
                (d - want.abs()).abs() < 0.01,
                "{offset} {angle}: {d} vs {want}"
            );
        }
        // Only the columns given count: a second line beside the first is left out.
        let mut mask = half_of_line(0.0, 0.0);
        let other = half_of_line(0.4, 0.0);
        let u_mid = 320;
        for (i, (a, b)) in mask.iter_mut().zip(&other).enumerate() {
            if i % 640 < u_mid - 150 {
                *a |= b;
            }
        }
        let fit = fit_floor_line(&mask, 640, 240, 240..480, 250..400, 4, &k, &m).unwrap();
        assert!(fit.distance_from_robot_m() < 0.01, "{fit:?}");
        // Too few rows: none.
        assert!(fit_floor_line(&[0u8; 640 * 240], 640, 240, 240..480, 0..640, 4, &k, &m).is_none());
    }
}
