//! Line memory (hansel's addition): the line's centre as the camera saw it over the
//! last seconds, kept in the controller's odometry frame, and pure pursuit (Coulter
//! 1992) on it.
//!
//! Why: the camera's nearest floor is 0.24 m ahead of the axle and 0.13 m to either
//! side, so on a 0.25 m radius curve the line under and beside the robot is out of view
//! while the robot is on it, and the paper's PD on the image centroid of the near blob
//! (Eq. pid) steers for a point 0.3-0.5 m ahead: it cuts every curve by several
//! centimetres, into boxes that stand 8 cm inside it. Remembered, the line can be
//! followed where it is no longer seen, and the axle can be steered along it.
//!
//! What: each tick with a followed near blob adds the blob's line points
//! (perception's `NearLine::points`, robot frame) to the memory in the odometry frame,
//! with the tick's stamp and the robot's heading then. Points older than `memory_s`,
//! or farther than [`REACH_M`] from the robot, are forgotten. The pursuit target is the
//! mean of the remembered points ahead of the robot (x > 0) at `lookahead_m` from the
//! axle (within [`BAND_M`]) that were seen while the robot faced within
//! [`SAME_WAY_RAD`] of its heading now: after a pivot at a sharp corner, the incoming
//! segment lies ahead and to the side of the robot, and must not be taken for the way
//! on. When none lies at that distance, the nearest one beyond it is the target (at the
//! start the camera's nearest floor is farther than the look-ahead); when no remembered
//! point is that far, the line's end (the mean of the points within [`BAND_M`] short of
//! the farthest such point ahead) is the target: a corner's apex, or where a worn or
//! hidden stretch begins.
//! Pure pursuit's curvature to the target (x, y) is kappa = 2 y / (x^2 + y^2); to an
//! end nearer than the look-ahead, 2 y / lookahead^2 (as near as the end is, its
//! lateral offset is read as if it lay at the look-ahead).
//!
//! Registration (`register`, optional): before a frame's points are added, the
//! memory is moved by the rigid motion that best maps its points in view onto the
//! fresh ones (nearest pairs, 2-D Procrustes), so that what the odometry drifted since
//! a point was seen does not move the line the robot steers along beside its axle.

use std::collections::VecDeque;

use hansel_core::{Pose2, Stamp};
use hansel_perception::floor_line::MAX_FLOOR_POINTS;
use hansel_perception::FloorPoints;

/// Points farther than this from the robot are forgotten, metres.
pub const REACH_M: f64 = 1.2;
/// The pursuit target is the mean of points within this of the look-ahead distance.
pub const BAND_M: f64 = 0.04;
/// Points seen while the robot faced more than this away from its heading now are not
/// the way on (radians: 60 deg).
pub const SAME_WAY_RAD: f64 = std::f64::consts::FRAC_PI_3;
/// Registration pairs a fresh point with the nearest remembered one within this,
/// metres: a tick's drift is millimetres, the line's width centimetres.
pub const REGISTER_MATCH_M: f64 = 0.02;
/// Registration needs this many pairs, and moves the memory by at most
/// [`REGISTER_MAX_M`] and [`REGISTER_MAX_RAD`] a tick (more is a mismatch: another
/// piece of line, a blob that is not the line).
pub const REGISTER_MIN_PAIRS: usize = 8;
pub const REGISTER_MAX_M: f64 = 0.01;
pub const REGISTER_MAX_RAD: f64 = 0.03;
/// Most points kept (a tick adds at most 96).
const CAPACITY: usize = 2048;

/// One remembered point.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Point {
    /// Odometry frame, metres.
    xy: [f64; 2],
    seen: Stamp,
    /// The robot's heading when it was seen.
    heading: f64,
}

/// Where to steer along the remembered line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pursuit {
    /// The target in the robot frame (forward, left), metres.
    pub target: [f64; 2],
    /// Pure pursuit's curvature to the target, 1/m, positive to the left.
    pub curvature: f64,
    /// The target is the end of what is remembered, nearer than the look-ahead.
    pub end: bool,
    /// How far the target was moved to the left of the remembered line to pass an
    /// obstacle with clearance, metres (negative: to the right).
    pub shift_m: f64,
}

/// The mean of the points added whose distance lies in a band.
#[derive(Default)]
struct Mean {
    n: usize,
    sx: f64,
    sy: f64,
}

impl Mean {
    fn add_within(&mut self, x: f64, y: f64, d: f64, from_m: f64, to_m: f64) {
        if d >= from_m && d <= to_m {
            self.n += 1;
            self.sx += x;
            self.sy += y;
        }
    }

    fn get(&self) -> Option<[f64; 2]> {
        (self.n > 0).then(|| [self.sx / self.n as f64, self.sy / self.n as f64])
    }
}

/// The remembered line.
#[derive(Clone, Debug, Default)]
pub struct LineMemory {
    points: VecDeque<Point>,
    /// `register`'s candidates (remembered points near the fresh ones), reused.
    near: Vec<[f64; 2]>,
}

impl LineMemory {
    pub fn new() -> LineMemory {
        LineMemory {
            points: VecDeque::with_capacity(CAPACITY),
            near: Vec::with_capacity(CAPACITY),
        }
    }

    /// Forgets everything (the pose it was kept in no longer holds, or the line is
    /// to be found afresh).
    pub fn clear(&mut self) {
        self.points.clear();
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Adds the points seen at `now` from `pose` (robot frame) and forgets what is too
    /// old or too far.
    pub fn observe(&mut self, now: Stamp, pose: &Pose2, seen: &FloorPoints, memory_s: f64) {
        for p in seen.as_slice() {
            if self.points.len() == CAPACITY {
                self.points.pop_front();
            }
            self.points.push_back(Point {
                xy: pose.transform_point([p[0] as f64, p[1] as f64]),
                seen: now,
                heading: pose.theta,
            });
        }
        self.forget(now, pose, memory_s);
    }

    /// Registers the memory to the points `seen` from `pose` (robot frame) now: pairs
    /// each with the nearest remembered point within [`REGISTER_MATCH_M`] (of those
    /// seen facing the same way), and applies to every remembered point the rigid
    /// motion that maps the pairs' remembered ends onto their fresh ones in the least
    /// squares sense (2-D Procrustes / Kabsch). Along a straight the nearest point lies
    /// across the line, so only the across component is corrected, as only it is seen.
    /// Returns the correction applied, if any.
    pub fn register(&mut self, pose: &Pose2, seen: &FloorPoints) -> Option<Pose2> {
        let heading = pose.theta;
        let r2 = REGISTER_MATCH_M * REGISTER_MATCH_M;
        // The candidates: remembered points (seen facing this way) within the match
        // distance of the fresh points' bounding box, so that the pairing below looks
        // at the few hundred in view, not the whole memory.
        let mut fresh = [[0.0f64; 2]; MAX_FLOOR_POINTS];
        let fresh = &mut fresh[..seen.as_slice().len()];
        for (f, p) in fresh.iter_mut().zip(seen.as_slice()) {
            *f = pose.transform_point([p[0] as f64, p[1] as f64]);
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for f in fresh.iter() {
            for k in 0..2 {
                lo[k] = lo[k].min(f[k] - REGISTER_MATCH_M);
                hi[k] = hi[k].max(f[k] + REGISTER_MATCH_M);
            }
        }
        self.near.clear();
        self.near.extend(
            self.points
                .iter()
                .filter(|q| {
                    (lo[0]..=hi[0]).contains(&q.xy[0])
                        && (lo[1]..=hi[1]).contains(&q.xy[1])
                        && hansel_core::pose::wrap_angle(q.heading - heading).abs() <= SAME_WAY_RAD
                })
                .map(|q| q.xy),
        );
        let (mut n, mut so, mut sf) = (0usize, [0.0f64; 2], [0.0f64; 2]);
        let mut pairs = [[0.0f64; 4]; MAX_FLOOR_POINTS];
        for &f in fresh.iter() {
            let nearest = self
                .near
                .iter()
                .map(|q| {
                    let (dx, dy) = (q[0] - f[0], q[1] - f[1]);
                    (dx * dx + dy * dy, *q)
                })
                .filter(|(d2, _)| *d2 <= r2)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((_, o)) = nearest {
                if n < pairs.len() {
                    pairs[n] = [o[0], o[1], f[0], f[1]];
                    n += 1;
                    for k in 0..2 {
                        so[k] += o[k];
                        sf[k] += f[k];
                    }
                }
            }
        }
        if n < REGISTER_MIN_PAIRS {
            return None;
        }
        let (co, cf) = (
            [so[0] / n as f64, so[1] / n as f64],
            [sf[0] / n as f64, sf[1] / n as f64],
        );
        // The rotation angle from the cross-covariance of the centred pairs.
        let (mut sxx, mut sxy) = (0.0, 0.0);
        for q in &pairs[..n] {
            let (ox, oy) = (q[0] - co[0], q[1] - co[1]);
            let (fx, fy) = (q[2] - cf[0], q[3] - cf[1]);
            sxx += ox * fx + oy * fy;
            sxy += ox * fy - oy * fx;
        }
        let theta = sxy.atan2(sxx);
        let (s, c) = theta.sin_cos();
        let t = [
            cf[0] - (c * co[0] - s * co[1]),
            cf[1] - (s * co[0] + c * co[1]),
        ];
        // The shift at the pairs' centre (where the rotation moves nothing).
        let shift = [cf[0] - co[0], cf[1] - co[1]];
        if theta.abs() > REGISTER_MAX_RAD || shift[0].hypot(shift[1]) > REGISTER_MAX_M {
            return None;
        }
        for q in self.points.iter_mut() {
            let [x, y] = q.xy;
            q.xy = [c * x - s * y + t[0], s * x + c * y + t[1]];
        }
        Some(Pose2::new(t[0], t[1], theta))
    }

    /// Forgets points seen more than `memory_s` before `now` or farther than
    /// [`REACH_M`] from `pose`.
    pub fn forget(&mut self, now: Stamp, pose: &Pose2, memory_s: f64) {
        while self
            .points
            .front()
            .is_some_and(|p| now.secs_since(p.seen) > memory_s)
        {
            self.points.pop_front();
        }
        let r2 = REACH_M * REACH_M;
        self.points.retain(|p| {
            let (dx, dy) = (p.xy[0] - pose.x, p.xy[1] - pose.y);
            dx * dx + dy * dy <= r2
        });
    }

    /// The pursuit target at `lookahead_m` from the robot at `pose`, or the line's end
    /// when nothing remembered is that far ahead; `None` when nothing is ahead (or the
    /// end is within `arrive_m`).
    pub fn pursuit(&self, pose: &Pose2, lookahead_m: f64, arrive_m: f64) -> Option<Pursuit> {
        let mut at_lookahead = Mean::default();
        let mut end: Option<f64> = None;
        let mut beyond: Option<([f64; 2], f64)> = None;
        for [x, y] in self.same_way(pose) {
            if x <= 0.0 {
                continue;
            }
            let d = x.hypot(y);
            at_lookahead.add_within(x, y, d, lookahead_m - BAND_M, lookahead_m + BAND_M);
            if d <= lookahead_m + BAND_M {
                end = Some(end.map_or(d, |de: f64| de.max(d)));
            } else if beyond.is_none_or(|(_, db)| d < db) {
                beyond = Some(([x, y], d));
            }
        }
        let (target, is_end) = match (at_lookahead.get(), beyond, end) {
            (Some(t), _, _) => (t, false),
            // Nothing at the look-ahead but the line farther on (the camera's nearest
            // floor lies beyond it at the start): its nearest point.
            (None, Some((t, _)), _) => (t, false),
            // The line's end: the centre of its last BAND_M (the farthest point alone
            // may lie on the line's edge).
            (None, None, Some(d)) if d > arrive_m => (self.band_mean(pose, d - BAND_M, d)?, true),
            _ => return None,
        };
        // Pure pursuit's curvature 2 y / d^2 to an end nearer than the look-ahead
        // grows as 1 / d^2: the line's half-width at an end 7 cm ahead asked 8 1/m,
        // and the robot pivoted 30 deg off a straight where a worn stretch began.
        // The end steers as a target at the look-ahead with its lateral offset would.
        let d2 = (target[0] * target[0] + target[1] * target[1]).max(if is_end {
            lookahead_m * lookahead_m
        } else {
            0.0
        });
        Some(Pursuit {
            target,
            curvature: 2.0 * target[1] / d2.max(1e-9),
            end: is_end,
            shift_m: 0.0,
        })
    }

    /// The mean of the remembered points ahead (x > 0, seen the same way) whose
    /// distance from the robot at `pose` lies in `[from_m, to_m]`, robot frame.
    fn band_mean(&self, pose: &Pose2, from_m: f64, to_m: f64) -> Option<[f64; 2]> {
        let mut m = Mean::default();
        for [x, y] in self.same_way(pose).filter(|p| p[0] > 0.0) {
            m.add_within(x, y, x.hypot(y), from_m, to_m);
        }
        m.get()
    }

    /// The remembered points seen while the robot faced within [`SAME_WAY_RAD`] of its
    /// heading at `pose`, in the robot frame at `pose` (forward, left), metres.
    pub fn same_way<'a>(&'a self, pose: &Pose2) -> impl Iterator<Item = [f64; 2]> + 'a {
        let inv = pose.inverse();
        let heading = pose.theta;
        self.points
            .iter()
            .filter(move |p| {
                hansel_core::pose::wrap_angle(p.heading - heading).abs() <= SAME_WAY_RAD
            })
            .map(move |p| inv.transform_point(p.xy))
    }
}

impl Pursuit {
    /// The same pursuit toward a target `shift_m` to the left of this one (to the right
    /// when negative): the path moved sideways to pass an obstacle (`clearance.rs`).
    pub fn shifted(&self, shift_m: f64) -> Pursuit {
        let target = [self.target[0], self.target[1] + shift_m];
        let d2 = target[0] * target[0] + target[1] * target[1];
        Pursuit {
            target,
            curvature: 2.0 * target[1] / d2.max(1e-9),
            end: self.end,
            shift_m: self.shift_m + shift_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points(xy: &[[f64; 2]]) -> FloorPoints {
        let mut f = FloorPoints::default();
        for p in xy {
            f.push(*p);
        }
        f
    }

    #[test]
    fn pursuit_of_a_remembered_circle_steers_its_curvature() {
        // A circle of radius 0.5 m to the left, through the robot, seen ahead.
        let r = 0.5;
        let arc: Vec<[f64; 2]> = (1..40)
            .map(|i| {
                let a = i as f64 * 0.03;
                [r * a.sin(), r * (1.0 - a.cos())]
            })
            .collect();
        let mut m = LineMemory::new();
        m.observe(Stamp::ZERO, &Pose2::IDENTITY, &points(&arc), 3.0);
        let p = m.pursuit(&Pose2::IDENTITY, 0.3, 0.03).unwrap();
        assert!(!p.end);
        // On the circle itself, pure pursuit's arc is the circle.
        assert!((p.curvature - 1.0 / r).abs() < 0.05, "{p:?}");
        // Seen from a robot that has driven on along it, the same holds.
        let a = 0.2f64;
        let pose = Pose2::new(r * a.sin(), r * (1.0 - a.cos()), a);
        let p = m.pursuit(&pose, 0.3, 0.03).unwrap();
        assert!((p.curvature - 1.0 / r).abs() < 0.05, "{p:?}");
    }

    /// A straight line along y = 0 in the world, seen from a robot driving along it
    /// whose odometry turns 0.5 deg a tick too far left (a wheel's gain error): kept as
    /// placed, the remembered line beside the axle drifts off the true one by
    /// centimetres; registered to each frame, it stays on it.
    #[test]
    fn registration_keeps_the_remembered_line_on_what_is_seen() {
        let run = |register: bool| {
            let mut m = LineMemory::new();
            let drift = 0.5f64.to_radians();
            let mut est = Pose2::IDENTITY;
            let mut truth = Pose2::IDENTITY;
            for k in 0..40 {
                // The camera sees the line 0.25-0.45 m ahead of the true pose.
                let seen: Vec<[f64; 2]> = (0..20)
                    .map(|i| {
                        truth
                            .inverse()
                            .transform_point([truth.x + 0.25 + 0.01 * i as f64, 0.0])
                    })
                    .collect();
                let seen = points(&seen);
                if register {
                    m.register(&est, &seen);
                }
                m.observe(Stamp::from_secs(0.05 * k as f64), &est, &seen, 3.0);
                truth = truth.compose(&Pose2::new(0.0125, 0.0, 0.0));
                est = est.compose(&Pose2::new(0.0125, 0.0, drift));
            }
            // Where the pursuit aims, against the true line: the target's lateral
            // offset from the line, in the robot's frame, is the truth's y there (0).
            let p = m.pursuit(&est, 0.12, 0.03).unwrap();
            let world = truth.transform_point(p.target);
            world[1].abs()
        };
        let placed = run(false);
        let registered = run(true);
        assert!(
            placed > 0.01,
            "the drift did not move the memory ({placed} m)"
        );
        assert!(
            registered < 0.003,
            "registered target {registered} m off the line"
        );
    }

    /// A straight line that ends 7 cm ahead (a worn stretch begins), its last row
    /// read 2 cm to the right (the blob's edge): the target is the line's centre there,
    /// and the turn toward it is what the same offset at the look-ahead asks, not the
    /// pivot that 2 y / d^2 at 7 cm would be.
    #[test]
    fn an_end_nearer_than_the_look_ahead_is_steered_for_gently() {
        let mut line: Vec<[f64; 2]> = (0..8).map(|i| [0.0 + 0.01 * i as f64, 0.0]).collect();
        line.push([0.071, -0.02]);
        let mut m = LineMemory::new();
        m.observe(Stamp::ZERO, &Pose2::IDENTITY, &points(&line), 3.0);
        let (lookahead, arrive) = (0.12, 0.03);
        let p = m.pursuit(&Pose2::IDENTITY, lookahead, arrive).unwrap();
        assert!(p.end, "{p:?}");
        // The centre of the points within BAND_M short of the end (0.071 m): 0.04-0.07
        // m and the edge point.
        let n = 5.0;
        assert!((p.target[1] - (-0.02 / n)).abs() < 1e-6, "{p:?}");
        let want = 2.0 * p.target[1] / (lookahead * lookahead);
        assert!((p.curvature - want).abs() < 1e-9, "{p:?}");
        let naive = 2.0 * -0.02 / (0.071f64.powi(2) + 0.02f64.powi(2));
        assert!(
            p.curvature.abs() < 0.1 * naive.abs(),
            "{p:?} against {naive}"
        );
    }

    #[test]
    fn the_end_of_the_line_is_the_target_and_old_or_far_points_are_forgotten() {
        let straight: Vec<[f64; 2]> = (0..10).map(|i| [0.25 + 0.01 * i as f64, 0.0]).collect();
        let mut m = LineMemory::new();
        m.observe(Stamp::ZERO, &Pose2::IDENTITY, &points(&straight), 3.0);
        // Nothing at 0.5 m: the end (0.34 m) is the target, the centre of its last
        // BAND_M (0.30-0.34 m).
        let p = m.pursuit(&Pose2::IDENTITY, 0.5, 0.03).unwrap();
        assert!(p.end && (p.target[0] - 0.32).abs() < 1e-6, "{p:?}");
        // Arrived at the end: nothing left ahead.
        assert!(m.pursuit(&Pose2::new(0.33, 0.0, 0.0), 0.5, 0.03).is_none());
        // Nothing at 0.12 m, the line from 0.25 m on (a start): its nearest point.
        let p = m.pursuit(&Pose2::IDENTITY, 0.12, 0.03).unwrap();
        assert!(!p.end && (p.target[0] - 0.25).abs() < 1e-6, "{p:?}");
        // After a pivot of 120 deg the same points lie ahead and to the side, but were
        // seen facing the other way: not the way on.
        assert!(m
            .pursuit(&Pose2::new(0.0, 0.0, 120f64.to_radians()), 0.2, 0.03)
            .is_none());
        m.forget(Stamp::from_secs(3.5), &Pose2::IDENTITY, 3.0);
        assert!(m.is_empty());
        m.observe(Stamp::ZERO, &Pose2::IDENTITY, &points(&straight), 3.0);
        m.forget(Stamp::ZERO, &Pose2::new(2.0, 0.0, 0.0), 3.0);
        assert!(m.is_empty());
    }
}
