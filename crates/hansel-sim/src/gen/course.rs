//! The course generator: a closed line of a [`CourseFamily`], a saturated colour and
//! width, and 2 to 4 obstacles near it, drawn from a seed (see [`super::rules`]).
//!
//! - `smooth`: a star-shaped polar curve r(phi) = 1 + sum of a few low harmonics
//!   (simple because r > 0), stretched, turned, and scaled so that its tightest bend
//!   has a drawn radius (0.27 to 0.40 m in most draws). It is written as control
//!   points every 8 cm with `smooth = true` and `corner_radius_m = 10`: each corner's
//!   fillet is then limited by half of its segments, so the line becomes the arc
//!   spline through the segments' midpoints, a curve of continuous tangent whose
//!   radius at each point is the curve's.
//! - `polygon`: 3 to 8 vertices at jittered angles around a centre, some pulled in
//!   (concave notches), stretched, turned, scaled into the box; sharp corners.
//! - `mixed`: such a polygon with some corners rounded (`corner_radii_m`), radii from
//!   0.27 m, each fillet fitting its segments with a straight of 0.4 m left between.
//!
//! Every draw is checked on the course parsed from its own rounded values (the
//! file's geometry) and redrawn when it breaks a rule.

use std::f64::consts::{PI, TAU};

use hansel_core::rng::Rng;
use hansel_core::RobotParams;

use super::colour;
use super::rules;
use super::write::course_toml;
use super::CourseFamily;
use crate::course::{Course, CourseFile, ObstacleKind, ObstacleSpec};
use crate::geometry::{self, Rect, Shape2, P2};
use crate::SimError;

/// Course draws tried before a seed is given up (never reached in tests).
const MAX_ATTEMPTS: u32 = 20_000;
/// The generator's margins inside [`rules`], so that a measurement made another way
/// never meets a boundary case.
const GEN_MIN_RADIUS_M: f64 = 0.26;
const GEN_MIN_CORNER_DEG: f64 = rules::MIN_CORNER_DEG + 0.5;
const GEN_MIN_STRAIGHT_M: f64 = rules::MIN_STRAIGHT_M + 0.01;
const GEN_MIN_SELF_GAP_M: f64 = rules::MIN_SELF_GAP_M + 0.01;
const GEN_EXTENT_M: [f64; 2] = [rules::MAX_EXTENT_M[0] - 0.1, rules::MAX_EXTENT_M[1] - 0.1];
const GEN_EDGE_M: (f64, f64) = (
    rules::OBSTACLE_EDGE_M.0 + 0.005,
    rules::OBSTACLE_EDGE_M.1 - 0.005,
);
/// Smallest turn at a polygon vertex, degrees (a straighter vertex is no corner).
const MIN_TURN_DEG: f64 = 12.0;
/// Control point spacing of a smooth course, metres.
const SMOOTH_STEP_M: f64 = 0.08;
/// A robot pivoting on a sharp corner's apex sweeps a disc of its footprint's half
/// diagonal (0.106 m): obstacles keep this far from every apex, metres.
const APEX_CLEARANCE_M: f64 = 0.12;

/// A generated course: the file (values as written), its text and the parsed course.
#[derive(Clone, Debug)]
pub struct GeneratedCourse {
    pub seed: u64,
    pub family: CourseFamily,
    pub file: CourseFile,
    /// The course file's text (`hansel gen course` writes exactly this).
    pub toml: String,
    pub course: Course,
    pub summary: CourseSummary,
}

/// The draw's figures, as the generator measured them.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CourseSummary {
    pub perimeter_m: f64,
    pub extent_m: [f64; 2],
    /// Smallest radius of curvature of the rounded parts (none on a polygon).
    pub min_radius_m: Option<f64>,
    /// Sharpest corner (angle between its segments), degrees; none on a smooth course.
    pub min_corner_deg: Option<f64>,
    pub sharp_corners: usize,
    pub rounded_corners: usize,
    pub line_rgb: [u8; 3],
    pub line_width_m: f64,
    pub obstacles: usize,
    /// Obstacles in the line's own colour.
    pub obstacles_line_colour: usize,
    /// An obstacle stands on the inside of the tightest bend or sharpest corner.
    pub obstacle_inside_tightest: bool,
    pub attempts: u32,
}

fn r4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}
fn r3(x: f64) -> f64 {
    (x * 1e3).round() / 1e3
}
fn r1(x: f64) -> f64 {
    (x * 10.0).round() / 10.0
}

/// Circumradius of three points (infinite when collinear).
fn circumradius(a: P2, b: P2, c: P2) -> f64 {
    let cr = geometry::cross(geometry::sub(b, a), geometry::sub(c, a));
    if cr.abs() < 1e-15 {
        return f64::INFINITY;
    }
    geometry::dist(a, b) * geometry::dist(b, c) * geometry::dist(c, a) / (2.0 * cr.abs())
}

/// Signed turn at `b` between `a -> b` and `b -> c`, radians (+ left).
fn turn(a: P2, b: P2, c: P2) -> f64 {
    let u = geometry::sub(b, a);
    let v = geometry::sub(c, b);
    geometry::cross(u, v).atan2(geometry::dot(u, v))
}

fn bbox(pts: &[P2]) -> (P2, P2) {
    pts.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    )
}

fn rotate(pts: &mut [P2], a: f64) {
    let (s, c) = a.sin_cos();
    for p in pts.iter_mut() {
        *p = [c * p[0] - s * p[1], s * p[0] + c * p[1]];
    }
}

/// Turns the outline so that its long side lies along x, scales it by `s` and centres
/// its bounding box on the origin.
fn place(pts: &mut [P2], s: f64) {
    let (lo, hi) = bbox(pts);
    if hi[1] - lo[1] > hi[0] - lo[0] {
        rotate(pts, PI / 2.0);
    }
    let (lo, hi) = bbox(pts);
    let c = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    for p in pts.iter_mut() {
        *p = [(p[0] - c[0]) * s, (p[1] - c[1]) * s];
    }
}

fn extent(pts: &[P2]) -> [f64; 2] {
    let (lo, hi) = bbox(pts);
    [hi[0] - lo[0], hi[1] - lo[1]]
}

/// Smallest radius of curvature along `line` (three consecutive points), leaving out
/// the vertices where the line turns by more than 30 deg (sharp corners).
fn min_radius(line: &[P2]) -> (f64, usize) {
    let n = line.len();
    let mut best = (f64::INFINITY, 0);
    for i in 0..n {
        let (a, b, c) = (line[(i + n - 1) % n], line[i], line[(i + 1) % n]);
        if turn(a, b, c).abs() > 30f64.to_radians() {
            continue;
        }
        let r = circumradius(a, b, c);
        if r < best.0 {
            best = (r, i);
        }
    }
    best
}

/// True when every two parts of the line more than `SELF_GAP_ARC_M` apart along it
/// keep `GEN_MIN_SELF_GAP_M` (point to segment).
fn self_gap_ok(course: &Course) -> bool {
    let line = &course.line;
    let n = line.points.len();
    let per = line.perimeter();
    let arc_gap = |a: f64, b: f64| {
        let d = (a - b).rem_euclid(per);
        d.min(per - d)
    };
    // Segments are at most 5 cm: a point farther than this from a segment's start is
    // clear of it.
    let reach2 = (GEN_MIN_SELF_GAP_M + 0.06).powi(2);
    for i in 0..n {
        let p = line.points[i];
        for j in 0..n {
            let a = line.points[j];
            let (dx, dy) = (p[0] - a[0], p[1] - a[1]);
            if dx * dx + dy * dy > reach2 {
                continue;
            }
            let b = line.points[(j + 1) % n];
            if geometry::closest_on_segment(p, a, b).1 >= GEN_MIN_SELF_GAP_M.powi(2) {
                continue;
            }
            // Near in space: it must be near along the line too (either end).
            let s = line.cum[i];
            if arc_gap(line.cum[j], s).min(arc_gap(line.cum[j + 1], s)) >= rules::SELF_GAP_ARC_M {
                return false;
            }
        }
    }
    true
}

/// The segments of `line` that come within `reach` of `p`.
fn segments_near(line: &crate::geometry::Polyline, p: P2, reach: f64) -> Vec<(P2, P2)> {
    line.segments()
        .filter(|(_, a, b)| geometry::closest_on_segment(p, *a, *b).1 <= reach * reach)
        .map(|(_, a, b)| (a, b))
        .collect()
}

/// [`Shape2::distance_to_polyline`] over some segments only.
fn shape_to_segments(s: &Shape2, segs: &[(P2, P2)]) -> f64 {
    match s {
        Shape2::Circle { centre, radius } => {
            let d = segs
                .iter()
                .map(|(a, b)| geometry::closest_on_segment(*centre, *a, *b).1.sqrt())
                .fold(f64::INFINITY, f64::min);
            (d - radius).max(0.0)
        }
        Shape2::Rect(r) => {
            let cs = r.corners();
            let mut best = f64::INFINITY;
            for (a, b) in segs {
                for k in 0..4 {
                    if geometry::segments_intersect(*a, *b, cs[k], cs[(k + 1) % 4]) {
                        return 0.0;
                    }
                    best = best.min(geometry::closest_on_segment(cs[k], *a, *b).1.sqrt());
                }
                best = best.min(r.distance_to(*a));
            }
            best
        }
    }
}

/// A smooth outline: the control points (rounded) of a star-shaped curve.
fn smooth_outline(rng: &mut Rng) -> Option<Vec<P2>> {
    const M: usize = 2048;
    let kmax = 3 + rng.below(3) as usize;
    let harm: Vec<(f64, f64, f64)> = (1..=kmax)
        .map(|k| {
            let amp = if k == 1 {
                rng.range(0.0, 0.15)
            } else {
                rng.range(0.0, 0.5 / (k as f64).powf(0.9))
            };
            (k as f64, amp, rng.range(0.0, TAU))
        })
        .collect();
    let stretch = rng.range(1.0, 1.6);
    let rot = rng.range(0.0, TAU);
    let mut dense = Vec::with_capacity(M);
    for i in 0..M {
        let phi = TAU * i as f64 / M as f64;
        let r = 1.0
            + harm
                .iter()
                .map(|(k, a, p)| a * (k * phi + p).cos())
                .sum::<f64>();
        if r < 0.3 {
            return None;
        }
        dense.push([r * phi.cos() * stretch, r * phi.sin()]);
    }
    rotate(&mut dense, rot);
    // Radius of curvature of the unscaled curve, from points 8 apart.
    let rho = (0..M)
        .map(|i| circumradius(dense[(i + M - 8) % M], dense[i], dense[(i + 8) % M]))
        .fold(f64::INFINITY, f64::min);
    place(&mut dense, 1.0);
    let [w, h] = extent(&dense);
    let target = if rng.uniform() < 0.85 {
        rng.range(0.27, rules::TIGHT_RADIUS_M)
    } else {
        rng.range(rules::TIGHT_RADIUS_M, 0.8)
    };
    let s_tight = target / rho;
    let s_box = (GEN_EXTENT_M[0] / w).min(GEN_EXTENT_M[1] / h);
    let s = if s_tight > s_box {
        return None;
    } else if s_tight * w < 1.8 || s_tight * h < 1.4 {
        // Too small at that radius: mostly another shape, sometimes a gentler course
        // that fills more of the box.
        if rng.uniform() < 0.75 {
            return None;
        }
        rng.range(0.7, 1.0) * s_box
    } else {
        s_tight
    };
    for p in dense.iter_mut() {
        *p = [p[0] * s, p[1] * s];
    }
    // Resample at equal arc length.
    let mut cum = vec![0.0];
    for i in 0..M {
        let d = geometry::dist(dense[i], dense[(i + 1) % M]);
        cum.push(cum[i] + d);
    }
    let per = cum[M];
    let n = (per / SMOOTH_STEP_M).round().max(12.0) as usize;
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    for k in 0..n {
        let s = per * k as f64 / n as f64;
        while cum[j + 1] < s {
            j += 1;
        }
        let t = (s - cum[j]) / (cum[j + 1] - cum[j]);
        let (a, b) = (dense[j], dense[(j + 1) % M]);
        out.push([r4(a[0] + (b[0] - a[0]) * t), r4(a[1] + (b[1] - a[1]) * t)]);
    }
    Some(out)
}

/// A polygon outline (rounded vertices): a triangle of corners near 60 deg, or 4 to
/// 8 vertices at jittered angles with some pulled in.
fn polygon_outline(rng: &mut Rng, min_vertices: usize) -> Option<Vec<P2>> {
    let n = min_vertices + rng.below((9 - min_vertices) as u64) as usize;
    let mut pts: Vec<P2> = if n == 3 {
        let a = rng.range(GEN_MIN_CORNER_DEG, 70.0).to_radians();
        let b = rng.range(GEN_MIN_CORNER_DEG, 70.0).to_radians();
        let c = PI - a - b;
        if c < GEN_MIN_CORNER_DEG.to_radians() {
            return None;
        }
        // A at the origin, B at (1, 0), C where the sides from A and B meet.
        let ac = b.sin() / c.sin();
        vec![[0.0, 0.0], [1.0, 0.0], [ac * a.cos(), ac * a.sin()]]
    } else {
        let phi0 = rng.range(0.0, TAU);
        let notch_p = if n >= 5 { 0.3 } else { 0.1 };
        (0..n)
            .map(|i| {
                let phi = phi0 + (i as f64 + rng.range(-0.3, 0.3)) * TAU / n as f64;
                let r = if rng.uniform() < notch_p {
                    rng.range(0.3, 0.5)
                } else {
                    rng.range(0.6, 1.0)
                };
                [r * phi.cos(), r * phi.sin()]
            })
            .collect()
    };
    let stretch = rng.range(1.0, 1.6);
    for p in pts.iter_mut() {
        p[0] *= stretch;
    }
    rotate(&mut pts, rng.range(0.0, TAU));
    place(&mut pts, 1.0);
    let [w, h] = extent(&pts);
    let s = (rng.range(2.4, GEN_EXTENT_M[0]) / w).min(rng.range(1.8, GEN_EXTENT_M[1]) / h);
    for p in pts.iter_mut() {
        *p = [r4(p[0] * s), r4(p[1] * s)];
    }
    // Corners and straights, on the rounded vertices.
    for i in 0..n {
        let (a, b, c) = (pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]);
        let t = turn(a, b, c).abs().to_degrees();
        if 180.0 - t < GEN_MIN_CORNER_DEG || t < MIN_TURN_DEG {
            return None;
        }
        if geometry::dist(b, c) < GEN_MIN_STRAIGHT_M {
            return None;
        }
    }
    Some(pts)
}

/// Corner radii for a mixed course: some corners rounded, each fillet fitting its
/// segments with a straight of at least 0.4 m left; `None` unless at least one corner
/// is rounded and one sharp.
fn mixed_radii(rng: &mut Rng, pts: &[P2]) -> Option<Vec<f64>> {
    let n = pts.len();
    let turns: Vec<f64> = (0..n)
        .map(|i| turn(pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]).abs())
        .collect();
    let len: Vec<f64> = (0..n)
        .map(|i| geometry::dist(pts[i], pts[(i + 1) % n]))
        .collect();
    let mut radii: Vec<f64> = (0..n)
        .map(|_| {
            if rng.uniform() < 0.5 {
                // Small radii mostly: 0.27 to 0.6 m, skewed to the tight end.
                r3(0.27 + 0.33 * rng.uniform().powi(2))
            } else {
                0.0
            }
        })
        .collect();
    let tangent = |r: f64, i: usize| r * (turns[i] / 2.0).tan();
    for _ in 0..2 * n {
        let mut changed = false;
        for i in 0..n {
            let j = (i + 1) % n;
            // Segment i runs from corner i to corner j.
            let room = len[i] - GEN_MIN_STRAIGHT_M;
            let (ti, tj) = (tangent(radii[i], i), tangent(radii[j], j));
            let over = ti + tj > room || ti > 0.5 * len[i] || tj > 0.5 * len[i];
            if !over {
                continue;
            }
            changed = true;
            // Shrink both fillets into the room; a fillet below the smallest radius
            // becomes a sharp corner.
            let f = (room / (ti + tj))
                .min(0.5 * len[i] / ti.max(1e-12))
                .min(0.5 * len[i] / tj.max(1e-12))
                .min(1.0);
            for k in [i, j] {
                if radii[k] > 0.0 {
                    let r = r3(radii[k] * f * 0.999);
                    radii[k] = if r < 0.27 { 0.0 } else { r };
                }
            }
        }
        if !changed {
            break;
        }
    }
    let rounded = radii.iter().filter(|r| **r > 0.0).count();
    (rounded > 0 && rounded < n).then_some(radii)
}

/// The line and its colour, without obstacles.
fn base_file(seed: u64, family: CourseFamily, rng: &mut Rng) -> Option<CourseFile> {
    let (mut points, smooth, corner_radius_m, mut radii) = match family {
        CourseFamily::Smooth => (smooth_outline(rng)?, true, 10.0, None),
        CourseFamily::Polygon => (polygon_outline(rng, 3)?, false, 0.3, None),
        CourseFamily::Mixed => {
            let pts = polygon_outline(rng, 4)?;
            let radii = mixed_radii(rng, &pts)?;
            (pts, false, 0.3, Some(radii))
        }
    };
    // Any start, either direction.
    let n = points.len();
    let k = rng.below(n as u64) as usize;
    points.rotate_left(k);
    if let Some(r) = radii.as_mut() {
        r.rotate_left(k);
    }
    if rng.uniform() < 0.5 {
        points.reverse();
        if let Some(r) = radii.as_mut() {
            r.reverse();
        }
    }
    Some(CourseFile {
        name: format!("gen-{}-{seed}", family.name()),
        closed: true,
        smooth,
        corner_radius_m,
        corner_radii_m: radii,
        line_width_m: r3(rng.range(rules::LINE_WIDTH_M.0, rules::LINE_WIDTH_M.1)),
        line_rgb: colour::draw_line_colour(rng),
        points,
        start_arc_m: 0.0,
        obstacles: Vec::new(),
    })
}

/// Checks the line of a parsed course against the rules of its family; returns the
/// smallest radius (rounded parts) and the sharpest corner.
fn check_line(course: &Course, family: CourseFamily) -> Option<(Option<f64>, Option<f64>)> {
    let [w, h] = {
        let (lo, hi) = course.bounds();
        [hi[0] - lo[0], hi[1] - lo[1]]
    };
    if w > GEN_EXTENT_M[0] || h > GEN_EXTENT_M[1] {
        return None;
    }
    let line = &course.line.points;
    let radius = match family {
        CourseFamily::Polygon => None,
        _ => {
            let (r, _) = min_radius(line);
            if r < GEN_MIN_RADIUS_M {
                return None;
            }
            Some(r)
        }
    };
    let corner = if family == CourseFamily::Smooth {
        None
    } else {
        let n = line.len();
        let sharpest = (0..n)
            .map(|i| turn(line[(i + n - 1) % n], line[i], line[(i + 1) % n]).abs())
            .filter(|t| *t > 30f64.to_radians())
            .fold(0.0f64, f64::max);
        Some(180.0 - sharpest.to_degrees())
    };
    if !self_gap_ok(course) {
        return None;
    }
    Some((radius, corner))
}

/// Where an obstacle is anchored: a point of the line and the direction away from it.
struct Anchor {
    at: P2,
    dir: P2,
}

/// The inside of the tightest bend (smooth and mixed) or of the sharpest corner
/// (polygon; mixed when it has the sharper turn).
fn tightest_anchor(course: &Course) -> Option<Anchor> {
    let pts = &course.line.points;
    let n = pts.len();
    // Sharpest vertex turn, and tightest radius elsewhere.
    let mut sharp: Option<(f64, usize)> = None;
    for i in 0..n {
        let t = turn(pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]);
        if t.abs() > 30f64.to_radians() && sharp.is_none_or(|(b, _)| t.abs() > b) {
            sharp = Some((t.abs(), i));
        }
    }
    let (r, ri) = min_radius(pts);
    let i = match sharp {
        Some((_, i)) => i,
        None if r.is_finite() => ri,
        None => return None,
    };
    let (a, b, c) = (pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]);
    let u_in = geometry::scale(geometry::sub(b, a), 1.0 / geometry::dist(a, b));
    let u_out = geometry::scale(geometry::sub(c, b), 1.0 / geometry::dist(b, c));
    // Into the turn: the bisector of -u_in and u_out.
    let d = geometry::sub(u_out, u_in);
    let l = geometry::norm(d);
    (l > 1e-9).then(|| Anchor {
        at: b,
        dir: geometry::scale(d, 1.0 / l),
    })
}

fn random_anchor(course: &Course, rng: &mut Rng) -> Anchor {
    let s = rng.range(0.0, course.perimeter_m());
    let (p, t) = course.line.at_arc(s);
    let side = rng.sign();
    Anchor {
        at: p,
        dir: [-t[1] * side, t[0] * side],
    }
}

fn obstacle_shape(o: &ObstacleSpec) -> Shape2 {
    match o.kind {
        ObstacleKind::Box => Shape2::Rect(Rect {
            centre: o.at,
            half: [o.size[0] / 2.0, o.size[1] / 2.0],
            yaw: o.yaw_deg.to_radians(),
        }),
        ObstacleKind::Cone => Shape2::Circle {
            centre: o.at,
            radius: o.size[0] / 2.0,
        },
    }
}

/// True when two footprints come within `gap` of each other.
pub(crate) fn shapes_near(a: &Shape2, b: &Shape2, gap: f64) -> bool {
    let grow = |s: &Shape2| match *s {
        Shape2::Rect(r) => Shape2::Rect(Rect {
            half: [r.half[0] + gap / 2.0, r.half[1] + gap / 2.0],
            ..r
        }),
        Shape2::Circle { centre, radius } => Shape2::Circle {
            centre,
            radius: radius + gap / 2.0,
        },
    };
    match (grow(a), grow(b)) {
        (
            Shape2::Circle {
                centre: c1,
                radius: r1,
            },
            Shape2::Circle {
                centre: c2,
                radius: r2,
            },
        ) => geometry::dist(c1, c2) <= r1 + r2,
        (s, Shape2::Rect(r)) | (Shape2::Rect(r), s) => s.overlaps_rect(&r),
    }
}

/// True when the robot's footprint, anywhere on the line (every 2 cm, heading along
/// it), stays clear of `shape`, and `shape` keeps clear of every sharp corner's apex.
fn clear_of_robot(course: &Course, shape: &Shape2, apexes: &[P2]) -> bool {
    let body = RobotParams::jetbot();
    let c = crate::world::centre_of(shape);
    let per = course.perimeter_m();
    let steps = (per / 0.02).ceil() as usize;
    for k in 0..steps {
        let s = per * k as f64 / steps as f64;
        let pose = course.pose_at_arc(s);
        if geometry::dist([pose.x, pose.y], c) > 0.6 {
            continue;
        }
        if shape.overlaps_rect(&Rect::footprint(&body, &pose)) {
            return false;
        }
    }
    apexes
        .iter()
        .all(|a| shape.distance_to(*a) >= APEX_CLEARANCE_M)
}

/// One obstacle at `anchor`, its nearest edge `edge` from the line; `None` when it
/// does not fit.
fn obstacle_at(
    course: &Course,
    anchor: &Anchor,
    mut o: ObstacleSpec,
    edge: f64,
) -> Option<ObstacleSpec> {
    let at = |t: f64| {
        [
            anchor.at[0] + anchor.dir[0] * t,
            anchor.at[1] + anchor.dir[1] * t,
        ]
    };
    // Only the line within reach matters while searching (an obstacle is at most
    // 0.43 m across, searched up to 0.8 m out); the result is measured on all of it.
    let segs = segments_near(&course.line, anchor.at, 1.4);
    let clearance = |o: &ObstacleSpec| shape_to_segments(&obstacle_shape(o), &segs);
    // The first distance along `dir` at which the edge clears `edge`, then bisection.
    let (mut lo, mut hi) = (0.0, f64::NAN);
    let mut t = 0.0;
    while t < 0.8 {
        t += 0.02;
        o.at = at(t);
        if clearance(&o) >= edge {
            hi = t;
            break;
        }
        lo = t;
    }
    if hi.is_nan() {
        return None;
    }
    for _ in 0..20 {
        let mid = 0.5 * (lo + hi);
        o.at = at(mid);
        if clearance(&o) >= edge {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let p = at(hi);
    o.at = [r4(p[0]), r4(p[1])];
    let d = obstacle_shape(&o).distance_to_polyline(&course.line);
    (GEN_EDGE_M.0..=GEN_EDGE_M.1).contains(&d).then_some(o)
}

/// Draws an obstacle's kind, size, yaw and colour.
fn draw_obstacle(rng: &mut Rng, line_rgb: [u8; 3]) -> (ObstacleSpec, bool) {
    let kind = if rng.uniform() < 0.6 {
        ObstacleKind::Box
    } else {
        ObstacleKind::Cone
    };
    let (size, yaw_deg) = match kind {
        ObstacleKind::Box => {
            let (a, b) = rules::BOX_SIDE_M;
            (
                vec![
                    r3(rng.range(a, b)),
                    r3(rng.range(a, b)),
                    r3(rng.range(a, b)),
                ],
                r1(rng.range(0.0, 180.0)),
            )
        }
        ObstacleKind::Cone => (
            vec![
                r3(rng.range(rules::CONE_BASE_M.0, rules::CONE_BASE_M.1)),
                r3(rng.range(rules::CONE_HEIGHT_M.0, rules::CONE_HEIGHT_M.1)),
            ],
            0.0,
        ),
    };
    let u = rng.uniform();
    let (rgb, line_colour) = if u < 0.25 {
        (line_rgb, true)
    } else if u < 0.35 {
        // The line's hue in another shade.
        let [h, _, _] = colour::hsv(line_rgb);
        let c = colour::from_hsv(h, rng.range(0.3, 1.0), rng.range(0.3, 1.0));
        (c, c == line_rgb)
    } else {
        let c = colour::draw_any_colour(rng);
        (c, c == line_rgb)
    };
    (
        ObstacleSpec {
            kind,
            at: [0.0, 0.0],
            size,
            yaw_deg,
            rgb: Some(rgb),
        },
        line_colour,
    )
}

/// Places 2 to 4 obstacles by the rules; `None` when fewer than 2 fit.
fn place_obstacles(
    course: &Course,
    family: CourseFamily,
    rng: &mut Rng,
) -> Option<(Vec<ObstacleSpec>, usize, bool)> {
    let want = rules::OBSTACLES.0
        + rng.below((rules::OBSTACLES.1 - rules::OBSTACLES.0 + 1) as u64) as usize;
    let pts = &course.line.points;
    let n = pts.len();
    let apexes: Vec<P2> = if family == CourseFamily::Smooth {
        Vec::new()
    } else {
        (0..n)
            .filter(|&i| {
                turn(pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]).abs() > 30f64.to_radians()
            })
            .map(|i| pts[i])
            .collect()
    };
    let inside_first = rng.uniform() < 0.6;
    let tight = tightest_anchor(course);
    let mut placed: Vec<(ObstacleSpec, Shape2)> = Vec::new();
    let (mut line_coloured, mut inside) = (0, false);
    for j in 0..want {
        for attempt in 0..60 {
            let (mut o, same_colour) = draw_obstacle(rng, course.line_rgb);
            let want_inside = j == 0 && inside_first && attempt < 30 && tight.is_some();
            if want_inside && attempt >= 10 && o.kind == ObstacleKind::Box {
                // Smaller boxes for the inside of a tight bend.
                for v in o.size.iter_mut().take(2) {
                    *v = r3(*v * 0.7).max(rules::BOX_SIDE_M.0);
                }
            }
            let anchor = match (&tight, want_inside) {
                (Some(a), true) => Anchor {
                    at: a.at,
                    dir: a.dir,
                },
                _ => random_anchor(course, rng),
            };
            let edge = rng.range(GEN_EDGE_M.0 + 0.002, GEN_EDGE_M.1 - 0.002);
            let Some(o) = obstacle_at(course, &anchor, o, edge) else {
                continue;
            };
            let shape = obstacle_shape(&o);
            if placed
                .iter()
                .any(|(_, s)| shapes_near(s, &shape, rules::OBSTACLE_GAP_M + 0.005))
            {
                continue;
            }
            if !clear_of_robot(course, &shape, &apexes) {
                continue;
            }
            line_coloured += same_colour as usize;
            inside |= want_inside;
            placed.push((o, shape));
            break;
        }
    }
    (placed.len() >= rules::OBSTACLES.0).then(|| {
        (
            placed.into_iter().map(|(o, _)| o).collect(),
            line_coloured,
            inside,
        )
    })
}

fn header(seed: u64, family: CourseFamily, s: &CourseSummary) -> Vec<String> {
    let mut figures = format!(
        "{} course, {:.2} m long, {:.2} x {:.2} m",
        family.name(),
        s.perimeter_m,
        s.extent_m[0],
        s.extent_m[1]
    );
    if let Some(r) = s.min_radius_m {
        figures.push_str(&format!(", tightest radius {r:.3} m"));
    }
    if let Some(c) = s.min_corner_deg.filter(|_| s.sharp_corners > 0) {
        figures.push_str(&format!(
            ", {} sharp corners (sharpest {c:.1} deg)",
            s.sharp_corners
        ));
    }
    if s.rounded_corners > 0 {
        figures.push_str(&format!(", {} rounded corners", s.rounded_corners));
    }
    figures.push_str(&format!(", {} obstacles.", s.obstacles));
    vec![
        format!(
            "Generated by `hansel gen course --seed {seed} --family {}` (PROTOCOL.md section 7).",
            family.name()
        ),
        figures,
    ]
}

/// The default start (`start_arc_m`): where the line turns least from 0.15 m behind
/// the robot to 0.7 m ahead (on a polygon, just past a corner on a long straight; on a
/// smooth course, a gentle stretch), as an operator would put the robot down. Episodes
/// draw their own starts; this one is where `hansel run --fault none` begins.
fn gentle_start(course: &Course) -> f64 {
    let pts = &course.line.points;
    let n = pts.len();
    let cum = &course.line.cum;
    let per = course.perimeter_m();
    let turn_abs: Vec<f64> = (0..n)
        .map(|i| turn(pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]).abs())
        .collect();
    let steps = (per / 0.05).floor() as usize;
    let mut best = (f64::INFINITY, 0.0);
    for k in 0..steps {
        let s = k as f64 * 0.05;
        let total: f64 = (0..n)
            .filter(|&i| {
                let d = (cum[i] - s).rem_euclid(per);
                d <= 0.7 || d >= per - 0.15
            })
            .map(|i| turn_abs[i])
            .sum();
        if total < best.0 - 1e-9 {
            best = (total, s);
        }
    }
    r4(best.1)
}

/// Draws the course of `family` for `seed`. The same arguments give the same file,
/// byte for byte.
pub fn generate_course(seed: u64, family: CourseFamily) -> Result<GeneratedCourse, SimError> {
    let stream = 0x636F_7572_7365 + family as u64;
    let mut rng = Rng::derive(seed, stream);
    let file_name = format!("generated course (seed {seed}, {})", family.name());
    for attempt in 1..=MAX_ATTEMPTS {
        let Some(mut file) = base_file(seed, family, &mut rng) else {
            continue;
        };
        let Ok(course) = Course::from_spec(&file_name, file.clone()) else {
            continue;
        };
        let Some((min_radius_m, min_corner_deg)) = check_line(&course, family) else {
            continue;
        };
        file.start_arc_m = gentle_start(&course);
        let course = Course::from_spec(&file_name, file.clone())?;
        let Some((obstacles, line_coloured, inside)) = place_obstacles(&course, family, &mut rng)
        else {
            continue;
        };
        file.obstacles = obstacles;
        let course = Course::from_spec(&file_name, file.clone())?;
        let pts = &course.line.points;
        let n = pts.len();
        let sharp = (0..n)
            .filter(|&i| {
                turn(pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]).abs() > 30f64.to_radians()
            })
            .count();
        let (lo, hi) = course.bounds();
        let summary = CourseSummary {
            perimeter_m: course.perimeter_m(),
            extent_m: [hi[0] - lo[0], hi[1] - lo[1]],
            min_radius_m,
            min_corner_deg: min_corner_deg.filter(|_| sharp > 0),
            sharp_corners: sharp,
            rounded_corners: file
                .corner_radii_m
                .as_ref()
                .map_or(0, |r| r.iter().filter(|r| **r > 0.0).count()),
            line_rgb: file.line_rgb,
            line_width_m: file.line_width_m,
            obstacles: file.obstacles.len(),
            obstacles_line_colour: line_coloured,
            obstacle_inside_tightest: inside,
            attempts: attempt,
        };
        let toml = course_toml(&file, &header(seed, family, &summary));
        return Ok(GeneratedCourse {
            seed,
            family,
            file,
            toml,
            course,
            summary,
        });
    }
    Err(SimError::Param(format!(
        "no {} course found for seed {seed} in {MAX_ATTEMPTS} draws",
        family.name()
    )))
}
