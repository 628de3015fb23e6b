//! The generators of random courses and worlds (issue 15, PROTOCOL.md section 7): the
//! same seed gives the same bytes; every course of 200 seeds per family parses and
//! keeps the family's bounds, and every world keeps its clearances and the colour
//! rule. Everything is measured here, on the parsed files, with code of its own (not
//! the generator's bookkeeping).

use std::time::Instant;

use hansel_sim::course::{CourseFile, Obstacle};
use hansel_sim::gen::{self, generate_course, generate_world, CourseFamily, FamilyChoice};
use hansel_sim::world::WorldFile;
use hansel_sim::{builtin, Course, Scene, World};

type P = [f64; 2];

const SEEDS: u64 = 200;
const TOL: f64 = 1e-6;

fn sub(a: P, b: P) -> P {
    [a[0] - b[0], a[1] - b[1]]
}
fn len(a: P) -> f64 {
    a[0].hypot(a[1])
}
fn cross(a: P, b: P) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
/// Signed turn at b, radians.
fn turn(a: P, b: P, c: P) -> f64 {
    let (u, v) = (sub(b, a), sub(c, b));
    cross(u, v).atan2(u[0] * v[0] + u[1] * v[1])
}
fn point_segment(p: P, a: P, b: P) -> f64 {
    let d = sub(b, a);
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    len(sub(p, [a[0] + t * d[0], a[1] + t * d[1]]))
}

/// HSV as the textbook defines it (hue degrees, s and v in [0, 1]).
fn hsv(c: [u8; 3]) -> (f64, f64, f64) {
    let (r, g, b) = (
        c[0] as f64 / 255.0,
        c[1] as f64 / 255.0,
        c[2] as f64 / 255.0,
    );
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let c = max - min;
    let h = if c == 0.0 {
        0.0
    } else if max == r {
        60.0 * (((g - b) / c) % 6.0)
    } else if max == g {
        60.0 * ((b - r) / c + 2.0)
    } else {
        60.0 * ((r - g) / c + 4.0)
    };
    let h = (h + 360.0) % 360.0;
    (h, if max == 0.0 { 0.0 } else { c / max }, max)
}

/// The line's turning vertices: (index, turn).
fn turns(line: &[P]) -> Vec<f64> {
    let n = line.len();
    (0..n)
        .map(|i| turn(line[(i + n - 1) % n], line[i], line[(i + 1) % n]))
        .collect()
}

/// Radius of curvature from the heading change over windows of about 6 cm of arc
/// (window length over total turn), leaving out windows that hold a vertex turning
/// by more than 0.3 rad (a sharp corner). Returns the smallest and where.
fn min_window_radius(line: &[P]) -> (f64, usize) {
    let n = line.len();
    let t = turns(line);
    let seg: Vec<f64> = (0..n)
        .map(|i| len(sub(line[(i + 1) % n], line[i])))
        .collect();
    let mut best = (f64::INFINITY, 0);
    for i in 0..n {
        // Vertices i..=j, window length the segments between them.
        let (mut j, mut l, mut tt, mut sharp) = (i, 0.0, t[i], t[i].abs() > 0.3);
        while l < 0.06 {
            l += seg[j % n];
            j += 1;
            tt += t[j % n];
            sharp |= t[j % n].abs() > 0.3;
        }
        // The window's end vertices turn only half inside it.
        let inner = tt - 0.5 * (t[i] + t[j % n]);
        if !sharp && inner.abs() > 1e-9 {
            let r = l / inner.abs();
            if r < best.0 {
                best = (r, (i + j) / 2 % n);
            }
        }
    }
    best
}

/// Lengths of the straight runs between turning vertices (|turn| > 1e-7).
fn straight_runs(line: &[P]) -> Vec<f64> {
    let n = line.len();
    let t = turns(line);
    let turning: Vec<usize> = (0..n).filter(|&i| t[i].abs() > 1e-7).collect();
    let m = turning.len();
    (0..m)
        .map(|k| {
            let (a, b) = (turning[k], turning[(k + 1) % m]);
            let mut l = 0.0;
            let mut i = a;
            while i != b || (l == 0.0 && m == 1) {
                l += len(sub(line[(i + 1) % n], line[i]));
                i = (i + 1) % n;
                if i == a {
                    break;
                }
            }
            l
        })
        .collect()
}

fn segments_cross(a: P, b: P, c: P, d: P) -> bool {
    let o = |p: P, q: P, r: P| cross(sub(q, p), sub(r, p));
    // Proper crossings only (each segment's ends strictly on both sides of the
    // other's line): collinear pieces of one straight differ by rounding noise.
    let (d1, d2, d3, d4) = (o(c, d, a), o(c, d, b), o(a, b, c), o(a, b, d));
    let eps = 1e-12;
    d1 * d2 < 0.0 && d3 * d4 < 0.0 && [d1, d2, d3, d4].iter().all(|x| x.abs() > eps)
}

fn self_crosses(line: &[P]) -> bool {
    let n = line.len();
    let lo = |i: usize, k: usize| line[i][k].min(line[(i + 1) % n][k]);
    let hi = |i: usize, k: usize| line[i][k].max(line[(i + 1) % n][k]);
    for i in 0..n {
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue;
            }
            if lo(i, 0) > hi(j, 0)
                || lo(j, 0) > hi(i, 0)
                || lo(i, 1) > hi(j, 1)
                || lo(j, 1) > hi(i, 1)
            {
                continue;
            }
            if segments_cross(line[i], line[(i + 1) % n], line[j], line[(j + 1) % n]) {
                return true;
            }
        }
    }
    false
}

/// Points of the line every `step` metres.
fn dense(line: &[P], step: f64) -> Vec<P> {
    let n = line.len();
    let mut out = Vec::new();
    for i in 0..n {
        let (a, b) = (line[i], line[(i + 1) % n]);
        let k = (len(sub(b, a)) / step).ceil().max(1.0) as usize;
        for j in 0..k {
            let t = j as f64 / k as f64;
            out.push([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]);
        }
    }
    out
}

/// Distance from a point to an obstacle's footprint (0 inside).
fn to_obstacle(p: P, o: &Obstacle) -> f64 {
    match o {
        Obstacle::Box {
            centre,
            size_m,
            yaw,
            ..
        } => {
            let d = sub(p, *centre);
            let (s, c) = yaw.sin_cos();
            let l = [c * d[0] + s * d[1], -s * d[0] + c * d[1]];
            let dx = (l[0].abs() - size_m[0] / 2.0).max(0.0);
            let dy = (l[1].abs() - size_m[1] / 2.0).max(0.0);
            dx.hypot(dy)
        }
        Obstacle::Cone {
            centre,
            base_diameter_m,
            ..
        } => (len(sub(p, *centre)) - base_diameter_m / 2.0).max(0.0),
    }
}

fn centre(o: &Obstacle) -> P {
    match o {
        Obstacle::Box { centre, .. } | Obstacle::Cone { centre, .. } => *centre,
    }
}

/// Points on an obstacle's outline every 5 mm.
fn outline(o: &Obstacle) -> Vec<P> {
    match o {
        Obstacle::Box {
            centre,
            size_m,
            yaw,
            ..
        } => {
            let (s, c) = yaw.sin_cos();
            let (hx, hy) = (size_m[0] / 2.0, size_m[1] / 2.0);
            let local = [[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]];
            let w: Vec<P> = local
                .iter()
                .map(|l| {
                    [
                        centre[0] + c * l[0] - s * l[1],
                        centre[1] + s * l[0] + c * l[1],
                    ]
                })
                .collect();
            dense(&w, 0.005)
        }
        Obstacle::Cone {
            centre,
            base_diameter_m,
            ..
        } => (0..400)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 400.0;
                let r = base_diameter_m / 2.0;
                [centre[0] + r * a.cos(), centre[1] + r * a.sin()]
            })
            .collect(),
    }
}

/// Every rule of a generated course, measured on the parsed file.
fn check_course(family: CourseFamily, text: &str) -> Result<Stats, String> {
    let file: CourseFile = toml::from_str(text).map_err(|e| e.to_string())?;
    let course = Course::from_toml("gen.toml", text).map_err(|e| e.to_string())?;
    let line = &course.line.points;
    let n = line.len();
    if self_crosses(line) {
        return Err("the line crosses itself".into());
    }
    let (lo, hi) = line
        .iter()
        .fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        });
    if hi[0] - lo[0] > 5.0 + TOL || hi[1] - lo[1] > 4.0 + TOL {
        return Err(format!(
            "extent {:.2} x {:.2} m",
            hi[0] - lo[0],
            hi[1] - lo[1]
        ));
    }
    let t = turns(line);
    let sharp: Vec<usize> = (0..n).filter(|&i| t[i].abs() > 0.3).collect();
    let mut st = Stats::default();
    match family {
        CourseFamily::Smooth => {
            if !file.smooth || !sharp.is_empty() {
                return Err("a smooth course with sharp corners".into());
            }
        }
        CourseFamily::Polygon => {
            if file.smooth || file.corner_radii_m.is_some() {
                return Err("a polygon with rounded corners".into());
            }
            // Every vertex of a polygon is a corner; concave ones turn the other way.
            let sign = t.iter().map(|x| x.signum()).sum::<f64>().signum();
            st.concave = t.iter().any(|x| x.abs() > 0.3 && x.signum() != sign);
        }
        CourseFamily::Mixed => {
            let radii = file.corner_radii_m.as_ref().ok_or("no corner_radii_m")?;
            if file.smooth || !radii.contains(&0.0) || !radii.iter().any(|r| *r > 0.0) {
                return Err(format!("mixed corners {radii:?}"));
            }
        }
    }
    for &i in &sharp {
        let angle = 180.0 - t[i].abs().to_degrees();
        if angle < gen::rules::MIN_CORNER_DEG - TOL {
            return Err(format!("a corner of {angle:.2} deg"));
        }
    }
    if family != CourseFamily::Polygon {
        let (r, at) = min_window_radius(line);
        if r < gen::rules::MIN_RADIUS_M - 0.003 {
            return Err(format!("a radius of {r:.4} m at {:?}", line[at]));
        }
        st.min_radius = Some(r);
    }
    if family != CourseFamily::Smooth {
        for l in straight_runs(line) {
            // Inside a fillet the runs are its 2 cm arc steps.
            if l > 0.021 && l < gen::rules::MIN_STRAIGHT_M - TOL {
                return Err(format!("a straight of {l:.3} m"));
            }
        }
    }
    // Parts of the line far apart along it stay apart (point to segment).
    let per = course.perimeter_m();
    let reach2 = (gen::rules::MIN_SELF_GAP_M + 0.06).powi(2);
    let arc = |a: f64, b: f64| {
        let d = (a - b).abs() % per;
        d.min(per - d)
    };
    for i in 0..n {
        for j in 0..n {
            let d = sub(line[i], line[j]);
            if d[0] * d[0] + d[1] * d[1] >= reach2 {
                continue;
            }
            let (si, sj, sk) = (
                course.line.cum[i],
                course.line.cum[j],
                course.line.cum[j + 1],
            );
            if arc(si, sj).min(arc(si, sk)) >= gen::rules::SELF_GAP_ARC_M
                && point_segment(line[i], line[j], line[(j + 1) % n])
                    < gen::rules::MIN_SELF_GAP_M - TOL
            {
                return Err(format!("the line comes back within 0.5 m at {:?}", line[i]));
            }
        }
    }
    let (_, s, v) = hsv(course.line_rgb);
    if s < 0.6 || v < 0.6 {
        return Err(format!(
            "line colour {:?} (s {s:.2}, v {v:.2})",
            course.line_rgb
        ));
    }
    if !(0.03 - TOL..=0.08 + TOL).contains(&course.line_width_m) {
        return Err(format!("line width {}", course.line_width_m));
    }
    let k = course.obstacles.len();
    if !(2..=4).contains(&k) {
        return Err(format!("{k} obstacles"));
    }
    let fine = dense(line, 0.003);
    let body = hansel_core::RobotParams::jetbot();
    let robot = |s: f64| {
        let pose = course.pose_at_arc(s);
        let (sn, cs) = pose.theta.sin_cos();
        let (hx, hy) = (body.footprint_length_m / 2.0, body.footprint_width_m / 2.0);
        let w: Vec<P> = [[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]]
            .iter()
            .map(|l| {
                [
                    pose.x + cs * l[0] - sn * l[1],
                    pose.y + sn * l[0] + cs * l[1],
                ]
            })
            .collect();
        dense(&w, 0.004)
    };
    let robots: Vec<Vec<P>> = (0..(per / 0.05) as usize)
        .map(|k| robot(k as f64 * 0.05))
        .collect();
    for (i, o) in course.obstacles.iter().enumerate() {
        let edge = fine
            .iter()
            .map(|p| to_obstacle(*p, o))
            .fold(f64::MAX, f64::min);
        let (a, b) = gen::rules::OBSTACLE_EDGE_M;
        if edge < a - 1e-3 || edge > b + 1e-3 {
            return Err(format!("obstacle {i}: edge {edge:.4} m from the line"));
        }
        match o {
            Obstacle::Box { size_m, .. } => {
                if size_m.iter().any(|s| !(0.1 - TOL..=0.3 + TOL).contains(s)) {
                    return Err(format!("box sides {size_m:?}"));
                }
            }
            Obstacle::Cone {
                base_diameter_m,
                height_m,
                ..
            } => {
                if !(0.15 - TOL..=0.25 + TOL).contains(base_diameter_m)
                    || !(0.2 - TOL..=0.35 + TOL).contains(height_m)
                {
                    return Err(format!("cone {base_diameter_m} x {height_m}"));
                }
            }
        }
        for (j, q) in course.obstacles.iter().enumerate().skip(i + 1) {
            let gap = outline(o)
                .iter()
                .map(|p| to_obstacle(*p, q))
                .fold(f64::MAX, f64::min);
            if gap < gen::rules::OBSTACLE_GAP_M - 1e-3 {
                return Err(format!("obstacles {i} and {j} {gap:.3} m apart"));
            }
        }
        // The robot anywhere on the line, heading along it, does not touch it.
        for r in &robots {
            if r.iter().any(|p| to_obstacle(*p, o) <= 0.0) || to_obstacle(centre(o), o) < 0.0 {
                return Err(format!("obstacle {i} under the robot on the line"));
            }
        }
        let rgb = match o {
            Obstacle::Box { rgb, .. } | Obstacle::Cone { rgb, .. } => *rgb,
        };
        st.line_coloured |= rgb == course.line_rgb;
    }
    // An obstacle on the inside of the tightest bend, near it.
    let tight = if family == CourseFamily::Polygon {
        (0..n).max_by(|&a, &b| t[a].abs().total_cmp(&t[b].abs()))
    } else if !sharp.is_empty() && family == CourseFamily::Mixed {
        sharp
            .iter()
            .copied()
            .max_by(|&a, &b| t[a].abs().total_cmp(&t[b].abs()))
    } else {
        Some(min_window_radius(line).1)
    };
    if let Some(i) = tight {
        // The turn's direction around i, over +-5 cm.
        let (a, b) = (line[(i + n - 3) % n], line[(i + 3) % n]);
        let side = cross(sub(line[i], a), sub(b, line[i])).signum();
        st.inside_tightest = course.obstacles.iter().any(|o| {
            let c = centre(o);
            len(sub(c, line[i])) < 0.45 && cross(sub(b, a), sub(c, a)).signum() == side
        });
    }
    // The default start is on a gentle stretch: the line turns by less than a radian
    // in the 0.5 m ahead.
    let ahead: f64 = (0..n)
        .filter(|&i| {
            let d = (course.line.cum[i] - course.start_arc_m).rem_euclid(per);
            d > 1e-9 && d <= 0.5
        })
        .map(|i| t[i].abs())
        .sum();
    if ahead > 1.0 {
        return Err(format!("the start has a turn of {ahead:.2} rad ahead"));
    }
    st.extent = [hi[0] - lo[0], hi[1] - lo[1]];
    Ok(st)
}

#[derive(Default, Debug)]
struct Stats {
    min_radius: Option<f64>,
    concave: bool,
    line_coloured: bool,
    inside_tightest: bool,
    extent: [f64; 2],
}

#[test]
fn the_same_seed_gives_the_same_bytes_and_other_seeds_other_courses() {
    for family in CourseFamily::ALL {
        let a = generate_course(17, family).unwrap();
        let b = generate_course(17, family).unwrap();
        assert_eq!(a.toml, b.toml);
        let c = generate_course(18, family).unwrap();
        assert_ne!(a.toml, c.toml);
        let wa = generate_world(17, &a.course).unwrap();
        let wb = generate_world(17, &b.course).unwrap();
        assert_eq!(wa.toml, wb.toml);
        assert_ne!(wa.toml, generate_world(18, &a.course).unwrap().toml);
    }
}

/// FNV-1a, to pin the bytes of a few draws.
fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

#[test]
fn a_few_draws_have_pinned_bytes() {
    // The files of seed 1 of each family and a world for each: a change here is a
    // change of the generator (or of this platform's floating point), and makes every
    // earlier random campaign unreplayable from its seeds; update the table only with
    // a note in docs/campaign.md.
    let got: Vec<(&str, u64, u64)> = CourseFamily::ALL
        .iter()
        .map(|f| {
            let c = generate_course(1, *f).unwrap();
            let w = generate_world(1, &c.course).unwrap();
            (f.name(), fnv(&c.toml), fnv(&w.toml))
        })
        .collect();
    let pinned: [(&str, u64, u64); 3] = PINNED;
    assert_eq!(got, pinned, "generated bytes changed:\n{got:#x?}");
}

const PINNED: [(&str, u64, u64); 3] = [
    ("smooth", 0xb421_7451_e546_8f5b, 0x4a7c_4234_9c5a_642b),
    ("polygon", 0xdc41_83ca_0682_e143, 0x3e12_e1b8_0e41_d694),
    ("mixed", 0x88d8_bf9d_f98f_22c9, 0x00ff_8d92_0e33_e70d),
];

#[test]
fn every_course_of_200_seeds_per_family_keeps_the_rules() {
    let t0 = Instant::now();
    for family in CourseFamily::ALL {
        let mut stats = Vec::new();
        let mut gen_s = 0.0;
        let mut attempts = 0;
        for seed in 0..SEEDS {
            let t = Instant::now();
            let g = generate_course(seed, family).unwrap();
            gen_s += t.elapsed().as_secs_f64();
            attempts += g.summary.attempts;
            match check_course(family, &g.toml) {
                Ok(s) => stats.push(s),
                Err(e) => panic!("{} seed {seed}: {e}\n{}", family.name(), g.toml),
            }
        }
        let frac = |f: &dyn Fn(&Stats) -> bool| {
            stats.iter().filter(|s| f(s)).count() as f64 / stats.len() as f64
        };
        let tight = frac(&|s| {
            s.min_radius
                .is_some_and(|r| r <= gen::rules::TIGHT_RADIUS_M)
        });
        let concave = frac(&|s| s.concave);
        let coloured = frac(&|s| s.line_coloured);
        let inside = frac(&|s| s.inside_tightest);
        let big = frac(&|s| s.extent[0] > 3.5);
        eprintln!(
            "{}: generated in {gen_s:.2} s, {attempts} attempts; tight {tight:.2}, concave {concave:.2}, line-coloured obstacle {coloured:.2}, inside tightest {inside:.2}, wider than 3.5 m {big:.2}",
            family.name()
        );
        if family != CourseFamily::Polygon {
            assert!(tight >= 0.6, "{}: tight bends in {tight:.2}", family.name());
        }
        if family == CourseFamily::Polygon {
            assert!(concave >= 0.2, "concave polygons {concave:.2}");
        }
        assert!(
            coloured >= 0.2,
            "{}: line-coloured {coloured:.2}",
            family.name()
        );
        assert!(
            inside >= 0.3,
            "{}: inside tightest {inside:.2}",
            family.name()
        );
    }
    eprintln!(
        "{} courses in {:.2} s",
        3 * SEEDS,
        t0.elapsed().as_secs_f64()
    );
}

#[test]
fn a_broken_course_fails_the_checks() {
    // The checks above can fail: a polygon with a 40 deg corner and a 0.3 m straight.
    let text = r#"
name = "bad"
smooth = false
line_rgb = [200, 40, 40]
points = [[0.0, 0.0], [3.0, 0.0], [0.3, 1.0], [0.0, 1.0]]
[[obstacle]]
kind = "box"
at = [1.5, -0.2]
size = [0.2, 0.2, 0.2]
[[obstacle]]
kind = "cone"
at = [2.0, -0.3]
size = [0.2, 0.3]
"#;
    let e = check_course(CourseFamily::Polygon, text).unwrap_err();
    assert!(e.contains("corner") || e.contains("straight"), "{e}");
    // A line of yellow on a floor of yellow breaks the colour rule.
    assert!(!gen::colour::floor_distinct_from_line(
        [200, 170, 40],
        [230, 190, 30]
    ));
}

fn check_world(course: &Course, text: &str) -> Result<String, String> {
    let file: WorldFile = toml::from_str(text).map_err(|e| e.to_string())?;
    World::from_toml("w.toml", text).map_err(|e| e.to_string())?;
    let (hf, sf, _) = hsv(file.floor.rgb);
    let (hl, _, _) = hsv(course.line_rgb);
    let dh = ((hf - hl).abs() % 360.0).min(360.0 - (hf - hl).abs() % 360.0);
    if sf > 0.3 + TOL && dh < 45.0 - TOL {
        return Err(format!(
            "floor {:?} (s {sf:.2}, hue {dh:.0} deg from the line's)",
            file.floor.rgb
        ));
    }
    let l = &file.lighting;
    if !(0.3 - TOL..=0.7 + TOL).contains(&l.ambient) || l.lamps.len() > 4 {
        return Err(format!(
            "ambient {} with {} lamps",
            l.ambient,
            l.lamps.len()
        ));
    }
    if file.walls.len() != 4 {
        return Err(format!("{} walls", file.walls.len()));
    }
    let fine = dense(&course.line.points, 0.005);
    let near = |o: &Obstacle| {
        fine.iter()
            .map(|p| to_obstacle(*p, o))
            .fold(f64::MAX, f64::min)
    };
    let as_box = |at: P, size: [f64; 3], yaw: f64| Obstacle::Box {
        centre: at,
        size_m: size,
        yaw,
        rgb: [0; 3],
    };
    for w in &file.walls {
        let d = sub(w.to, w.from);
        let b = as_box(
            [(w.from[0] + w.to[0]) / 2.0, (w.from[1] + w.to[1]) / 2.0],
            [len(d), w.thickness_m, w.height_m],
            d[1].atan2(d[0]),
        );
        if near(&b) < gen::rules::WALL_CLEARANCE_M - TOL {
            return Err(format!("a wall {:.3} m from the line", near(&b)));
        }
    }
    let mut objects: Vec<Obstacle> = file
        .furniture
        .iter()
        .chain(&file.shelving)
        .chain(&file.ramps)
        .map(|b| as_box(b.at, b.size, b.yaw_deg.to_radians()))
        .collect();
    objects.extend(file.pillars.iter().map(|p| Obstacle::Cone {
        centre: p.at,
        base_diameter_m: 2.0 * p.radius_m,
        height_m: p.height_m,
        rgb: [0; 3],
    }));
    for o in &objects {
        if near(o) < gen::rules::OBJECT_CLEARANCE_M - 1e-3 {
            return Err(format!("an object {:.3} m from the line", near(o)));
        }
        for c in &course.obstacles {
            let gap = outline(c)
                .iter()
                .map(|p| to_obstacle(*p, o))
                .fold(f64::MAX, f64::min);
            if gap < gen::rules::OBJECT_OBSTACLE_GAP_M - 1e-3 {
                return Err(format!("an object {gap:.3} m from a course obstacle"));
            }
        }
    }
    Ok(format!("{:?}", file.floor.material))
}

#[test]
fn every_world_keeps_its_clearances_and_the_colour_rule_and_builds_a_scene() {
    let t0 = Instant::now();
    let mut kinds = std::collections::BTreeMap::new();
    let mut lamps = [0usize; 5];
    for seed in 0..60u64 {
        let family = FamilyChoice::All.for_pair(seed as usize);
        let c = generate_course(seed, family).unwrap();
        let w = generate_world(seed, &c.course).unwrap();
        match check_world(&c.course, &w.toml) {
            Ok(k) => *kinds.entry(k).or_insert(0) += 1,
            Err(e) => panic!("world {seed}: {e}\n{}", w.toml),
        }
        lamps[w.file.lighting.lamps.len()] += 1;
        // The scene of the two files builds (textures: slow in a debug build).
        if seed % 20 == 0 {
            let world = World::from_toml("w.toml", &w.toml).unwrap();
            Scene::new(c.course.clone(), world).unwrap();
        }
    }
    eprintln!(
        "60 worlds in {:.2} s: {kinds:?}, lamps {lamps:?}",
        t0.elapsed().as_secs_f64()
    );
    assert_eq!(kinds.len(), 2, "both floor materials: {kinds:?}");
    assert!(lamps[0] > 0 && lamps[4] > 0, "0 to 4 lamps: {lamps:?}");
    // A world for a built-in course too.
    let oval = builtin::course("oval").unwrap();
    let w = generate_world(5, &oval).unwrap();
    check_world(&oval, &w.toml).unwrap();
}

#[test]
fn written_files_read_back_to_the_same_geometry() {
    // Generated ones ...
    for family in CourseFamily::ALL {
        let g = generate_course(3, family).unwrap();
        let parsed: CourseFile = toml::from_str(&g.toml).unwrap();
        assert_eq!(
            gen::write::course_toml(&parsed, &[]),
            gen::write::course_toml(&g.file, &[])
        );
        let c = Course::from_toml("x.toml", &g.toml).unwrap();
        assert_eq!(c.line.points, g.course.line.points);
        assert_eq!(c.obstacles, g.course.obstacles);
        let w = generate_world(3, &c).unwrap();
        let wf: WorldFile = toml::from_str(&w.toml).unwrap();
        assert_eq!(
            gen::write::world_toml(&wf, &[]),
            gen::write::world_toml(&w.file, &[])
        );
    }
    // ... and the built-in files, rewritten, are the same courses and worlds.
    for (name, text) in builtin::COURSES {
        let f: CourseFile = toml::from_str(text).unwrap();
        let again = gen::write::course_toml(&f, &["rewritten".into()]);
        let (a, b) = (
            Course::from_toml(name, text).unwrap(),
            Course::from_toml(name, &again).unwrap(),
        );
        assert_eq!(a.line.points, b.line.points, "{name}");
        assert_eq!(a.obstacles, b.obstacles, "{name}");
    }
    for (name, text) in builtin::WORLDS {
        let f: WorldFile = toml::from_str(text).unwrap();
        let again = gen::write::world_toml(&f, &[]);
        let g: WorldFile = toml::from_str(&again).unwrap();
        assert_eq!(gen::write::world_toml(&g, &[]), again, "{name}");
        assert_eq!(format!("{:?}", f), format!("{:?}", g), "{name}");
    }
}
