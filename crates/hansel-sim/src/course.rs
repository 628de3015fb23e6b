//! Courses: the painted guide line and the static obstacles placed near it
//! (PROTOCOL.md sections 2 and 3). A course is a TOML file; `docs/course-format.md`
//! documents the schema and the built-in `oval`, `arrows` and `triangle` are such files.
//!
//! The line is a closed polyline through `points`. With `smooth = true` every corner is
//! rounded by a circular fillet of `corner_radius_m` (shrunk where a segment is too short
//! to hold it): the paper's oval (C1) is the rectangle (+-1.8, +-0.8) with 0.8 m fillets,
//! exactly two 2.0 m straights joined by semicircles of 0.8 m. With `smooth = false` the
//! corners stay sharp (C2, C3). The result is resampled into segments of at most 5 cm,
//! which is what the renderer's distance field and the ground truth use.

use serde::Deserialize;

use crate::geometry::{self, Polyline, Rect, Shape2, P2};
use crate::SimError;

/// Longest segment of the resampled line, metres.
const MAX_SEGMENT_M: f64 = 0.05;
/// Arc resampling step on fillets, metres.
const ARC_STEP_M: f64 = 0.02;

/// What a course file may ask of the simulator. Every limit is checked before the
/// allocation or the loop that grows with it, so a hostile file is refused in
/// milliseconds, not after gigabytes.
pub mod limits {
    /// Vertices in `points`.
    pub const MAX_POINTS: usize = 2_000;
    /// Largest |coordinate| of a vertex or an obstacle, metres.
    pub const MAX_COORD_M: f64 = 100.0;
    /// Longest course (the polygon's perimeter), metres: the line is resampled every
    /// 5 cm.
    pub const MAX_PERIMETER_M: f64 = 1_000.0;
    /// Largest area of the line's bounding box with its margin, square metres: the
    /// renderer's paint field holds it in 5 mm cells (200 m^2: 8 million cells, 64 MB).
    pub const MAX_AREA_M2: f64 = 200.0;
    pub const MAX_CORNER_RADIUS_M: f64 = 10.0;
    /// Points of the line once its corners are rounded.
    pub const MAX_ROUNDED_POINTS: usize = 50_000;
    pub const MAX_OBSTACLES: usize = 64;
    /// Largest obstacle extent, metres.
    pub const MAX_OBSTACLE_M: f64 = 10.0;
}

fn default_true() -> bool {
    true
}
fn default_width() -> f64 {
    0.05
}
fn default_rgb() -> [u8; 3] {
    [230, 190, 30]
}
fn default_radius() -> f64 {
    0.3
}

/// A course file as written (see `docs/course-format.md`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CourseFile {
    pub name: String,
    #[serde(default = "default_true")]
    pub closed: bool,
    pub smooth: bool,
    #[serde(default = "default_radius")]
    pub corner_radius_m: f64,
    /// Optional fillet radius per point, metres (see `docs/course-format.md`): with
    /// `smooth = false`, 0 keeps that corner sharp and a positive radius rounds it;
    /// with `smooth = true`, every entry must be positive and replaces
    /// `corner_radius_m` at its corner. Absent: every corner as `smooth` says.
    #[serde(default)]
    pub corner_radii_m: Option<Vec<f64>>,
    #[serde(default = "default_width")]
    pub line_width_m: f64,
    #[serde(default = "default_rgb")]
    pub line_rgb: [u8; 3],
    pub points: Vec<[f64; 2]>,
    /// Arc length of the robot's default start (episodes draw their own).
    #[serde(default)]
    pub start_arc_m: f64,
    #[serde(default, rename = "obstacle")]
    pub obstacles: Vec<ObstacleSpec>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleKind {
    Box,
    Cone,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    pub kind: ObstacleKind,
    pub at: [f64; 2],
    /// Box: [x, y, z] extent; cone: [base diameter, height]. Metres.
    pub size: Vec<f64>,
    #[serde(default)]
    pub yaw_deg: f64,
    pub rgb: Option<[u8; 3]>,
}

/// A static obstacle of a course, validated.
#[derive(Clone, Debug, PartialEq)]
pub enum Obstacle {
    Box {
        centre: P2,
        size_m: [f64; 3],
        yaw: f64,
        rgb: [u8; 3],
    },
    Cone {
        centre: P2,
        base_diameter_m: f64,
        height_m: f64,
        rgb: [u8; 3],
    },
}

impl Obstacle {
    pub fn footprint(&self) -> Shape2 {
        match self {
            Obstacle::Box {
                centre,
                size_m,
                yaw,
                ..
            } => Shape2::Rect(Rect {
                centre: *centre,
                half: [size_m[0] / 2.0, size_m[1] / 2.0],
                yaw: *yaw,
            }),
            Obstacle::Cone {
                centre,
                base_diameter_m,
                ..
            } => Shape2::Circle {
                centre: *centre,
                radius: base_diameter_m / 2.0,
            },
        }
    }
}

/// A validated course.
#[derive(Clone, Debug)]
pub struct Course {
    pub name: String,
    pub smooth: bool,
    pub line_width_m: f64,
    pub line_rgb: [u8; 3],
    /// The vertices as written.
    pub corners: Vec<P2>,
    /// The centre of the painted line, resampled.
    pub line: Polyline,
    pub start_arc_m: f64,
    pub obstacles: Vec<Obstacle>,
}

fn finite(file: &str, field: &str, v: f64) -> Result<f64, SimError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(SimError::file(
            file,
            field,
            format!("{v} is not a finite number"),
        ))
    }
}

fn positive(file: &str, field: &str, v: f64) -> Result<f64, SimError> {
    finite(file, field, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(SimError::file(file, field, format!("{v} must be positive")))
    }
}

/// A coordinate: finite and within [`limits::MAX_COORD_M`] of the origin.
fn coordinate(file: &str, field: &str, v: f64) -> Result<f64, SimError> {
    finite(file, field, v)?;
    if v.abs() <= limits::MAX_COORD_M {
        Ok(v)
    } else {
        Err(SimError::file(
            file,
            field,
            format!(
                "{} m: coordinates must be within +-{} m",
                hansel_core::Shown(v),
                limits::MAX_COORD_M
            ),
        ))
    }
}

/// An obstacle's size: positive and at most [`limits::MAX_OBSTACLE_M`].
fn extent(file: &str, field: &str, v: f64) -> Result<f64, SimError> {
    positive(file, field, v)?;
    if v <= limits::MAX_OBSTACLE_M {
        Ok(v)
    } else {
        Err(SimError::file(
            file,
            field,
            format!("{v} m: at most {} m", limits::MAX_OBSTACLE_M),
        ))
    }
}

impl Course {
    /// Parses and validates a course file's text; `file` names it in errors.
    pub fn from_toml(file: &str, text: &str) -> Result<Course, SimError> {
        let spec: CourseFile = toml::from_str(text).map_err(|e| SimError::Parse {
            file: file.to_owned(),
            message: e.to_string(),
        })?;
        Course::from_spec(file, spec)
    }

    pub fn from_spec(file: &str, spec: CourseFile) -> Result<Course, SimError> {
        if !spec.closed {
            return Err(SimError::file(
                file,
                "closed",
                "only closed courses are supported (a lap must end where it starts)",
            ));
        }
        if spec.points.len() > limits::MAX_POINTS {
            return Err(SimError::file(
                file,
                "points",
                format!(
                    "{} points: at most {}",
                    spec.points.len(),
                    limits::MAX_POINTS
                ),
            ));
        }
        if spec.points.len() < 3 {
            return Err(SimError::file(
                file,
                "points",
                format!(
                    "{} points: a closed course needs at least 3",
                    spec.points.len()
                ),
            ));
        }
        for (i, p) in spec.points.iter().enumerate() {
            for (k, v) in p.iter().enumerate() {
                coordinate(file, &format!("points[{i}][{k}]"), *v)?;
            }
        }
        let perimeter: f64 = (0..spec.points.len())
            .map(|i| geometry::dist(spec.points[i], spec.points[(i + 1) % spec.points.len()]))
            .sum();
        if perimeter > limits::MAX_PERIMETER_M {
            return Err(SimError::file(
                file,
                "points",
                format!(
                    "the course is {perimeter:.0} m long: at most {} m",
                    limits::MAX_PERIMETER_M
                ),
            ));
        }
        let (lo, hi) = spec.points.iter().fold(
            ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
            |(lo, hi), p| {
                (
                    [lo[0].min(p[0]), lo[1].min(p[1])],
                    [hi[0].max(p[0]), hi[1].max(p[1])],
                )
            },
        );
        // The paint field's margin (scene.rs) is 0.25 m all round.
        let area = (hi[0] - lo[0] + 0.5) * (hi[1] - lo[1] + 0.5);
        if area > limits::MAX_AREA_M2 {
            return Err(SimError::file(
                file,
                "points",
                format!(
                    "the course spans {:.1} x {:.1} m: the simulator renders at most {} m^2 of floor line (for example 14 x 14 m or 50 x 3.5 m)",
                    hi[0] - lo[0],
                    hi[1] - lo[1],
                    limits::MAX_AREA_M2
                ),
            ));
        }
        for i in 0..spec.points.len() {
            let j = (i + 1) % spec.points.len();
            if geometry::dist(spec.points[i], spec.points[j]) < 1e-6 {
                return Err(SimError::file(
                    file,
                    format!("points[{j}]"),
                    "repeats the point before it",
                ));
            }
        }
        let width = positive(file, "line_width_m", spec.line_width_m)?;
        if width > 0.5 {
            return Err(SimError::file(
                file,
                "line_width_m",
                format!("{width} m is wider than any floor line (at most 0.5)"),
            ));
        }
        let radius = positive(file, "corner_radius_m", spec.corner_radius_m)?;
        if radius > limits::MAX_CORNER_RADIUS_M {
            return Err(SimError::file(
                file,
                "corner_radius_m",
                format!("{radius} m: at most {} m", limits::MAX_CORNER_RADIUS_M),
            ));
        }
        let radii = corner_radii(file, &spec)?;
        finite(file, "start_arc_m", spec.start_arc_m)?;
        if spec.obstacles.len() > limits::MAX_OBSTACLES {
            return Err(SimError::file(
                file,
                "obstacle",
                format!(
                    "{} obstacles: at most {}",
                    spec.obstacles.len(),
                    limits::MAX_OBSTACLES
                ),
            ));
        }
        let corners = spec.points.clone();
        let raw = match &radii {
            Some(r) => fillet_each(&corners, r),
            None if spec.smooth => fillet(&corners, radius),
            None => corners.clone(),
        };
        if raw.len() > limits::MAX_ROUNDED_POINTS {
            return Err(SimError::file(
                file,
                "corner_radius_m",
                format!(
                    "the rounded line has {} points: at most {} (fewer points or a smaller radius)",
                    raw.len(),
                    limits::MAX_ROUNDED_POINTS
                ),
            ));
        }
        if let Some((a, b)) = self_crossing(&raw) {
            return Err(SimError::file(
                file,
                "points",
                format!("the line crosses itself (segments {a} and {b})"),
            ));
        }
        let line = Polyline::closed(resample(&raw, MAX_SEGMENT_M));
        let mut obstacles = Vec::with_capacity(spec.obstacles.len());
        for (i, o) in spec.obstacles.iter().enumerate() {
            let f = |name: &str| format!("obstacle[{i}].{name}");
            coordinate(file, &f("at"), o.at[0])?;
            coordinate(file, &f("at"), o.at[1])?;
            let yaw = finite(file, &f("yaw_deg"), o.yaw_deg)?.to_radians();
            let obstacle = match o.kind {
                ObstacleKind::Box => {
                    if o.size.len() != 3 {
                        return Err(SimError::file(
                            file,
                            f("size"),
                            "a box needs [x, y, z] extents",
                        ));
                    }
                    let mut s = [0.0; 3];
                    for (v, given) in s.iter_mut().zip(&o.size) {
                        *v = extent(file, &f("size"), *given)?;
                    }
                    Obstacle::Box {
                        centre: o.at,
                        size_m: s,
                        yaw,
                        rgb: o.rgb.unwrap_or([150, 110, 70]),
                    }
                }
                ObstacleKind::Cone => {
                    if o.size.len() != 2 {
                        return Err(SimError::file(
                            file,
                            f("size"),
                            "a cone needs [base diameter, height]",
                        ));
                    }
                    Obstacle::Cone {
                        centre: o.at,
                        base_diameter_m: extent(file, &f("size"), o.size[0])?,
                        height_m: extent(file, &f("size"), o.size[1])?,
                        rgb: o.rgb.unwrap_or([240, 90, 20]),
                    }
                }
            };
            obstacles.push(obstacle);
        }
        let course = Course {
            name: spec.name,
            smooth: spec.smooth,
            line_width_m: width,
            line_rgb: spec.line_rgb,
            corners,
            line,
            start_arc_m: spec.start_arc_m,
            obstacles,
        };
        let start = course.pose_at_arc(course.start_arc_m);
        let fp = Rect::footprint(&hansel_core::RobotParams::jetbot(), &start);
        for (i, o) in course.obstacles.iter().enumerate() {
            if o.footprint().overlaps_rect(&fp) {
                return Err(SimError::file(
                    file,
                    format!("obstacle[{i}].at"),
                    format!(
                        "the obstacle stands under the robot's start ({:.2}, {:.2})",
                        start.x, start.y
                    ),
                ));
            }
        }
        Ok(course)
    }

    /// Arc lengths of the sharp corners (a turn of more than 30 deg at a vertex); none
    /// on a smooth course.
    pub fn sharp_corner_arcs(&self) -> Vec<f64> {
        let pts = &self.line.points;
        let n = pts.len();
        if self.smooth || n < 3 {
            return Vec::new();
        }
        (0..n)
            .filter(|&i| {
                let (a, b, c) = (pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]);
                let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - b[0], c[1] - b[1]]);
                let turn = (u[0] * v[1] - u[1] * v[0]).atan2(u[0] * v[0] + u[1] * v[1]);
                turn.abs() > 30f64.to_radians()
            })
            .map(|i| self.line.cum[i])
            .collect()
    }

    pub fn perimeter_m(&self) -> f64 {
        self.line.perimeter()
    }

    /// The robot's pose on the line at arc length `s`, heading along the line.
    pub fn pose_at_arc(&self, s: f64) -> hansel_core::Pose2 {
        let (p, t) = self.line.at_arc(s);
        hansel_core::Pose2::new(p[0], p[1], t[1].atan2(t[0]))
    }

    /// Axis-aligned bounds of the line: (min, max).
    pub fn bounds(&self) -> (P2, P2) {
        self.line.points.iter().fold(
            ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
            |(lo, hi), p| {
                (
                    [lo[0].min(p[0]), lo[1].min(p[1])],
                    [hi[0].max(p[0]), hi[1].max(p[1])],
                )
            },
        )
    }
}

/// `corner_radii_m`, checked: one finite radius in [0, MAX_CORNER_RADIUS_M] per point,
/// none 0 on a smooth course. `None` when the file has none.
fn corner_radii(file: &str, spec: &CourseFile) -> Result<Option<Vec<f64>>, SimError> {
    let Some(radii) = &spec.corner_radii_m else {
        return Ok(None);
    };
    if radii.len() != spec.points.len() {
        return Err(SimError::file(
            file,
            "corner_radii_m",
            format!(
                "{} radii for {} points: give one per point (0 keeps a corner sharp)",
                radii.len(),
                spec.points.len()
            ),
        ));
    }
    for (i, &r) in radii.iter().enumerate() {
        let field = format!("corner_radii_m[{i}]");
        finite(file, &field, r)?;
        if !(0.0..=limits::MAX_CORNER_RADIUS_M).contains(&r) {
            return Err(SimError::file(
                file,
                field,
                format!(
                    "{} m: must be in [0, {}]",
                    hansel_core::Shown(r),
                    limits::MAX_CORNER_RADIUS_M
                ),
            ));
        }
        if spec.smooth && r == 0.0 {
            return Err(SimError::file(
                file,
                field,
                "0 (sharp) on a course with smooth = true: set smooth = false to keep some corners sharp",
            ));
        }
    }
    Ok(Some(radii.clone()))
}

/// Rounds every corner of a closed polygon with a circular fillet of radius `r`,
/// shrinking it where the neighbouring segments cannot hold its tangent length.
fn fillet(pts: &[P2], r: f64) -> Vec<P2> {
    fillet_each(pts, &vec![r; pts.len()])
}

/// Rounds corner `i` of a closed polygon with a circular fillet of radius `radii[i]`
/// (0 keeps it sharp), shrinking it where the neighbouring segments cannot hold its
/// tangent length (at most half of each).
fn fillet_each(pts: &[P2], radii: &[f64]) -> Vec<P2> {
    let n = pts.len();
    let mut out = Vec::new();
    for i in 0..n {
        let r = radii[i];
        let prev = pts[(i + n - 1) % n];
        let cur = pts[i];
        let next = pts[(i + 1) % n];
        let d_in = geometry::sub(cur, prev);
        let d_out = geometry::sub(next, cur);
        let (l_in, l_out) = (geometry::norm(d_in), geometry::norm(d_out));
        let u_in = geometry::scale(d_in, 1.0 / l_in);
        let u_out = geometry::scale(d_out, 1.0 / l_out);
        let turn = geometry::cross(u_in, u_out).atan2(geometry::dot(u_in, u_out));
        if turn.abs() < 1e-6 || r == 0.0 {
            out.push(cur);
            continue;
        }
        // Tangent length for radius r: r tan(|turn| / 2); at most half of each segment.
        let half = (turn.abs() / 2.0).tan();
        let tan_len = (r * half).min(0.5 * l_in).min(0.5 * l_out);
        let radius = tan_len / half;
        let a = geometry::sub(cur, geometry::scale(u_in, tan_len));
        let left = [-u_in[1], u_in[0]];
        let centre = geometry::add(a, geometry::scale(left, radius * turn.signum()));
        let start = (a[1] - centre[1]).atan2(a[0] - centre[0]);
        let steps = ((radius * turn.abs()) / ARC_STEP_M).ceil().max(1.0) as usize;
        for k in 0..=steps {
            let ang = start + turn * k as f64 / steps as f64;
            out.push([
                centre[0] + radius * ang.cos(),
                centre[1] + radius * ang.sin(),
            ]);
        }
    }
    // Consecutive duplicates appear where two fillets meet at a segment's midpoint.
    out.dedup_by(|a, b| geometry::dist(*a, *b) < 1e-9);
    if out.len() > 1 && geometry::dist(out[0], out[out.len() - 1]) < 1e-9 {
        out.pop();
    }
    out
}

/// Splits every segment of a closed polyline into pieces of at most `max_len`.
fn resample(pts: &[P2], max_len: f64) -> Vec<P2> {
    let n = pts.len();
    let mut out = Vec::new();
    for i in 0..n {
        let a = pts[i];
        let b = pts[(i + 1) % n];
        let k = (geometry::dist(a, b) / max_len).ceil().max(1.0) as usize;
        for j in 0..k {
            out.push(geometry::add(
                a,
                geometry::scale(geometry::sub(b, a), j as f64 / k as f64),
            ));
        }
    }
    out
}

/// The first pair (in index order) of non-adjacent segments of a closed polyline that
/// intersect. A sweep over the segments sorted by their left end: only segments whose
/// x ranges overlap are tested, so a course of tens of thousands of points is checked
/// in milliseconds.
fn self_crossing(pts: &[P2]) -> Option<(usize, usize)> {
    let n = pts.len();
    let seg = |i: usize| (pts[i], pts[(i + 1) % n]);
    let x_range = |i: usize| {
        let (a, b) = seg(i);
        (a[0].min(b[0]), a[0].max(b[0]))
    };
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| x_range(i).0.total_cmp(&x_range(j).0));
    let mut first: Option<(usize, usize)> = None;
    for (k, &i) in order.iter().enumerate() {
        let (_, x1) = x_range(i);
        for &j in &order[k + 1..] {
            if x_range(j).0 > x1 {
                break;
            }
            let (lo, hi) = (i.min(j), i.max(j));
            // Neighbours share an end; so do the closing segment and the first one.
            let adjacent = hi - lo == 1 || (lo == 0 && hi == n - 1);
            if adjacent {
                continue;
            }
            let ((a, b), (c, d)) = (seg(lo), seg(hi));
            if geometry::segments_intersect(a, b, c, d) && first.is_none_or(|f| (lo, hi) < f) {
                first = Some((lo, hi));
            }
        }
    }
    first
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fillet_of_a_rectangle_is_the_stadium() {
        let pts = vec![[-1.8, -0.8], [1.8, -0.8], [1.8, 0.8], [-1.8, 0.8]];
        let line = Polyline::closed(fillet(&pts, 0.8));
        let expected = 2.0 * 2.0 + 2.0 * std::f64::consts::PI * 0.8;
        assert!(
            (line.perimeter() - expected).abs() < 2e-3,
            "{}",
            line.perimeter()
        );
        // Every point of the semicircles is 0.8 m from its centre (+-1, 0).
        for p in &line.points {
            if p[0].abs() > 1.0 + 1e-9 {
                let c = [p[0].signum(), 0.0];
                assert!((geometry::dist(*p, c) - 0.8).abs() < 1e-9);
            }
        }
    }
}
