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

/// The robot's footprint at a pose on the line (PROTOCOL.md: 0.16 m x 0.14 m, centred
/// on the axle).
pub(crate) fn footprint_at(x: f64, y: f64, heading: f64) -> Rect {
    Rect {
        centre: [x, y],
        half: [
            crate::robot::FOOTPRINT_LENGTH_M / 2.0,
            crate::robot::FOOTPRINT_WIDTH_M / 2.0,
        ],
        yaw: heading,
    }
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
                finite(file, &format!("points[{i}][{k}]"), *v)?;
            }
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
        finite(file, "start_arc_m", spec.start_arc_m)?;
        let corners = spec.points.clone();
        let raw = if spec.smooth {
            fillet(&corners, radius)
        } else {
            corners.clone()
        };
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
            finite(file, &f("at"), o.at[0])?;
            finite(file, &f("at"), o.at[1])?;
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
                        *v = positive(file, &f("size"), *given)?;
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
                        base_diameter_m: positive(file, &f("size"), o.size[0])?,
                        height_m: positive(file, &f("size"), o.size[1])?,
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
        let fp = footprint_at(start.x, start.y, start.theta);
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

/// Rounds every corner of a closed polygon with a circular fillet of radius `r`,
/// shrinking it where the neighbouring segments cannot hold its tangent length.
fn fillet(pts: &[P2], r: f64) -> Vec<P2> {
    let n = pts.len();
    let mut out = Vec::new();
    for i in 0..n {
        let prev = pts[(i + n - 1) % n];
        let cur = pts[i];
        let next = pts[(i + 1) % n];
        let d_in = geometry::sub(cur, prev);
        let d_out = geometry::sub(next, cur);
        let (l_in, l_out) = (geometry::norm(d_in), geometry::norm(d_out));
        let u_in = geometry::scale(d_in, 1.0 / l_in);
        let u_out = geometry::scale(d_out, 1.0 / l_out);
        let turn = geometry::cross(u_in, u_out).atan2(geometry::dot(u_in, u_out));
        if turn.abs() < 1e-6 {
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

/// The first pair of non-adjacent segments of a closed polyline that intersect.
fn self_crossing(pts: &[P2]) -> Option<(usize, usize)> {
    let n = pts.len();
    for i in 0..n {
        let (a, b) = (pts[i], pts[(i + 1) % n]);
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue; // the closing segment touches the first one
            }
            let (c, d) = (pts[j], pts[(j + 1) % n]);
            if geometry::segments_intersect(a, b, c, d) {
                return Some((i, j));
            }
        }
    }
    None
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
