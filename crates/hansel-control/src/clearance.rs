//! Passing with clearance (hansel's addition): the followed path moved sideways, within
//! bounds, so that the footprint passes a remembered obstacle beside the line with
//! `pass_clearance_m` to spare, and P1 left quiet while that path is clear.
//!
//! Why: PROTOCOL.md section 7 puts boxes 0.08 m from the line, inside curves too;
//! with the 0.14 m footprint centred on the line that leaves a centimetre. The paper's
//! threat test (an obstacle's columns at its nearest depth against the predicted arc)
//! then fires on boxes the line passes clear of, and P1's pivot, not the box, takes the
//! robot off the line and into it.
//!
//! What, each tick while the remembered line is followed:
//! - **The path**: the line memory's points seen facing the same way, binned along the
//!   robot's forward axis every [`BIN_M`] from [`BEHIND_M`] behind the axle; a bin's
//!   path point is its points' mean lateral offset. The path ends at the first bin whose
//!   points spread wider than [`MAX_SPREAD_M`] across (two branches of the line: a
//!   hairpin ahead) or after [`MAX_GAP_BINS`] empty bins. Beyond that, when it was
//!   seen far enough ahead ([`MIN_SEEN_FOR_EXTENSION_M`]), it is extended by the
//!   parabola fitted to its bins ahead of the axle, to at most twice what was seen and
//!   until the extension runs across the robot's axis ([`MAX_EXTRAPOLATED_SLOPE`]):
//!   the camera's near field ends about 0.5 m ahead, and P1 pivots for obstacles up
//!   to 0.75 m away.
//! - **The constraints**: every obstacle cell of the short-term memory
//!   (`obstacle_memory.rs`) within a footprint's half length (forward) of a path bin
//!   bounds that bin's shift: a cell `off` to the left of the path needs the path at
//!   least `r = half width + clearance` to its right (`shift <= off - r`), a cell to the
//!   right the mirror (`shift >= off + r`).
//! - **The shift**: the bins' bounds intersected from the rear of the footprint forward,
//!   and with `[-max_shift, max_shift]`; the shift nearest zero that meets them all.
//!   Where the intersection first becomes empty the path is blocked there: that distance
//!   ahead is P1's threat. The shift the follower steers by moves toward the computed one
//!   at [`SHIFT_RATE_M_S`], so a cell that appears does not jerk the steering.
//!
//! Both memories are kept in their own odometry frames (the line's in the wheels', the
//! obstacles' in the controller's); everything here is in the robot frame now.

use hansel_core::{Pose2, Stamp};

use crate::line_memory::LineMemory;
use crate::obstacle_memory::ObstacleMemory;

/// Path bins along the robot's forward axis, metres.
pub const BIN_M: f64 = 0.02;
/// The path starts this far behind the axle (behind the footprint's rear), metres.
pub const BEHIND_M: f64 = 0.10;
/// Bins: from `-BEHIND_M` to 1.1 m ahead (beyond `d_near`, P1's pivot distance).
const BINS: usize = 60;
/// The extrapolated path ends where it runs more than this steeply across the
/// robot's axis (the bins' x no longer orders it): 45 deg.
pub const MAX_EXTRAPOLATED_SLOPE: f64 = 1.0;
/// A path is extended only when it was seen this far ahead of the axle, in at least
/// [`MIN_FIT_BINS`] bins, and to at most twice that: a few centimetres of line after
/// a pivot say nothing of where it goes.
pub const MIN_SEEN_FOR_EXTENSION_M: f64 = 0.25;
pub const MIN_FIT_BINS: usize = 5;
/// A bin whose points spread wider than this across (standard deviation) holds two
/// branches of the line: the path ends before it, metres.
pub const MAX_SPREAD_M: f64 = 0.03;
/// The path ends after this many empty bins ahead in a row.
pub const MAX_GAP_BINS: usize = 3;
/// How fast the steered shift follows the computed one, metres per second.
pub const SHIFT_RATE_M_S: f64 = 0.1;

/// What the check found.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pass {
    /// The shift to steer by now, metres to the left of the line (rate-limited).
    pub shift_m: f64,
    /// The path is known and checked up to this far ahead of the axle, metres.
    pub checked_to_m: f64,
    /// The nearest distance ahead of the axle at which no shift within bounds clears
    /// the remembered obstacles, metres.
    pub blocked_at_m: Option<f64>,
}

#[derive(Clone, Copy, Debug, Default)]
struct Bin {
    n: u32,
    sum_y: f64,
    sum_y2: f64,
    /// Bounds on the shift from the cells beside this bin.
    lo: f64,
    hi: f64,
}

impl Bin {
    fn y(&self) -> f64 {
        self.sum_y / self.n as f64
    }
    fn spread(&self) -> f64 {
        let m = self.y();
        (self.sum_y2 / self.n as f64 - m * m).max(0.0).sqrt()
    }
    fn x(i: usize) -> f64 {
        -BEHIND_M + (i as f64 + 0.5) * BIN_M
    }
}

/// The check and the shift it steers by.
#[derive(Clone, Debug)]
pub struct Clearance {
    bins: [Bin; BINS],
    shift_m: f64,
    /// The stamp of the last check (the shift's rate limit).
    last: Option<Stamp>,
}

impl Default for Clearance {
    fn default() -> Self {
        Clearance {
            bins: [Bin::default(); BINS],
            shift_m: 0.0,
            last: None,
        }
    }
}

/// The robot's half footprint and the clearance wanted, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassGeometry {
    pub half_length_m: f64,
    pub half_width_m: f64,
    pub clearance_m: f64,
    pub max_shift_m: f64,
}

impl Clearance {
    /// Back on the line (recovery, or nothing to pass).
    pub fn reset(&mut self) {
        self.shift_m = 0.0;
        self.last = None;
    }

    /// The check at `now`: `line` seen from `line_pose` (its frame), `obstacles` from
    /// `pose` (theirs). `None` when no path ahead is remembered.
    pub fn check(
        &mut self,
        now: Stamp,
        line: &LineMemory,
        line_pose: &Pose2,
        obstacles: &ObstacleMemory,
        pose: &Pose2,
        g: &PassGeometry,
    ) -> Option<Pass> {
        let dt_s = self.last.map_or(0.0, |t| now.secs_since(t));
        self.last = Some(now);
        for b in self.bins.iter_mut() {
            *b = Bin {
                lo: f64::NEG_INFINITY,
                hi: f64::INFINITY,
                ..Bin::default()
            };
        }
        for [x, y] in line.same_way(line_pose) {
            let i = ((x + BEHIND_M) / BIN_M).floor();
            if i >= 0.0 && i < BINS as f64 {
                let b = &mut self.bins[i as usize];
                b.n += 1;
                b.sum_y += y;
                b.sum_y2 += y * y;
            }
        }
        let (seen_end, ambiguous) = self.path_end()?;
        // Past two branches the way on is not known; past a gap or the view, it is
        // extended.
        let end = if ambiguous {
            seen_end
        } else {
            self.extrapolate(seen_end)
        };
        let checked_to_m = Bin::x(end - 1) + 0.5 * BIN_M;
        let r = g.half_width_m + g.clearance_m;
        let reach = r + g.max_shift_m;
        let bins = &mut self.bins;
        obstacles.occupied_within(
            pose,
            [-BEHIND_M - g.half_length_m, checked_to_m + g.half_length_m],
            [-1.0, 1.0],
            |[cx, cy]| {
                let i0 = ((cx - g.half_length_m + BEHIND_M) / BIN_M).floor().max(0.0) as usize;
                let i1 =
                    (((cx + g.half_length_m + BEHIND_M) / BIN_M).floor() as usize).min(end - 1);
                if i0 > i1 {
                    return;
                }
                for b in bins[i0..=i1].iter_mut().filter(|b| b.n > 0) {
                    let off = cy - b.y();
                    if off.abs() >= reach {
                        continue;
                    }
                    if off >= 0.0 {
                        b.hi = b.hi.min(off - r);
                    } else {
                        b.lo = b.lo.max(off + r);
                    }
                }
            },
        );
        let (mut lo, mut hi) = (-g.max_shift_m, g.max_shift_m);
        let mut blocked_at_m = None;
        for (i, b) in self.bins[..end].iter().enumerate() {
            let (l, h) = (lo.max(b.lo), hi.min(b.hi));
            if l > h {
                blocked_at_m = Some(Bin::x(i).max(0.0));
                break;
            }
            (lo, hi) = (l, h);
        }
        // The shift nearest zero within [lo, hi] (lo <= hi here); none where blocked:
        // P1 has the obstacle then.
        let target = match blocked_at_m {
            Some(_) => 0.0,
            None if lo > 0.0 => lo,
            None if hi < 0.0 => hi,
            None => 0.0,
        };
        let step = SHIFT_RATE_M_S * dt_s.max(0.0);
        self.shift_m += (target - self.shift_m).clamp(-step, step);
        Some(Pass {
            shift_m: self.shift_m,
            checked_to_m,
            blocked_at_m,
        })
    }

    /// Fills the bins from `end` on with the parabola (or line) through the seen
    /// path's bins ahead of the axle, least squares weighted by their points; returns
    /// one past the last bin filled.
    fn extrapolate(&mut self, end: usize) -> usize {
        let first_ahead = (BEHIND_M / BIN_M).round() as usize;
        // Normal equations of y = c0 + c1 x + c2 x^2: sums of w x^k (k = 0..4) and
        // w x^k y (k = 0..2).
        let (mut sx, mut sxy) = ([0.0f64; 5], [0.0f64; 3]);
        let mut used = 0;
        for (i, b) in self.bins[first_ahead..end].iter().enumerate() {
            if b.n == 0 {
                continue;
            }
            let (x, y, w) = (Bin::x(first_ahead + i), b.y(), b.n as f64);
            let mut xk = 1.0;
            for k in 0..5 {
                sx[k] += w * xk;
                if k < 3 {
                    sxy[k] += w * xk * y;
                }
                xk *= x;
            }
            used += 1;
        }
        let seen_m = Bin::x(end - 1) + 0.5 * BIN_M;
        if used < MIN_FIT_BINS || seen_m < MIN_SEEN_FOR_EXTENSION_M {
            return end;
        }
        let m = hansel_core::nalgebra::Matrix3::new(
            sx[0], sx[1], sx[2], sx[1], sx[2], sx[3], sx[2], sx[3], sx[4],
        );
        let v = hansel_core::nalgebra::Vector3::new(sxy[0], sxy[1], sxy[2]);
        let c = match m.lu().solve(&v) {
            Some(c) if c.iter().all(|x| x.is_finite()) => [c[0], c[1], c[2]],
            _ => return end,
        };
        let mut last = end;
        for (i, b) in self.bins.iter_mut().enumerate().skip(end) {
            let x = Bin::x(i);
            if x > 2.0 * seen_m || (c[1] + 2.0 * c[2] * x).abs() > MAX_EXTRAPOLATED_SLOPE {
                break;
            }
            let y = c[0] + (c[1] + c[2] * x) * x;
            *b = Bin {
                n: 1,
                sum_y: y,
                sum_y2: y * y,
                ..*b
            };
            last = i + 1;
        }
        last
    }

    /// One past the last bin of the path, and whether it ends at two branches;
    /// `None` when no bin ahead of the axle holds a point.
    fn path_end(&self) -> Option<(usize, bool)> {
        let first_ahead = (BEHIND_M / BIN_M).round() as usize;
        let mut gap = 0;
        let mut end = None;
        for (i, b) in self.bins.iter().enumerate().skip(first_ahead) {
            if b.n == 0 {
                gap += 1;
                if gap >= MAX_GAP_BINS {
                    break;
                }
                continue;
            }
            if b.spread() > MAX_SPREAD_M {
                return end.map(|e| (e, true));
            }
            gap = 0;
            end = Some(i + 1);
        }
        end.map(|e| (e, false))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::obstacle_memory::memory_with_box;
    use hansel_perception::FloorPoints;

    /// A line memory holding the line `y(x)` from 0.2 m behind the robot to 0.7 m
    /// ahead, seen facing along +x.
    fn line(y: impl Fn(f64) -> f64) -> LineMemory {
        line_to(0.7, y)
    }

    /// The same, seen up to `to_m` ahead.
    fn line_to(to_m: f64, y: impl Fn(f64) -> f64) -> LineMemory {
        let mut m = LineMemory::new();
        let mut f = FloorPoints::default();
        for i in 0..((to_m + 0.2) / 0.01).round() as usize {
            let x = -0.2 + 0.01 * i as f64;
            f.push([x, y(x)]);
        }
        m.observe(Stamp::ZERO, &Pose2::IDENTITY, &f, 10.0);
        m
    }

    const G: PassGeometry = PassGeometry {
        half_length_m: 0.08,
        half_width_m: 0.07,
        clearance_m: 0.03,
        max_shift_m: 0.06,
    };

    /// Checks every 50 ms until the rate-limited shift has settled.
    fn settle(c: &mut Clearance, l: &LineMemory, o: &ObstacleMemory) -> Pass {
        let mut last = None;
        for k in 0..40 {
            let now = Stamp::from_secs(0.05 * k as f64);
            last = c.check(now, l, &Pose2::IDENTITY, o, &Pose2::IDENTITY, &G);
        }
        last.unwrap()
    }

    #[test]
    fn a_box_beside_the_line_moves_the_path_away_by_what_the_clearance_needs() {
        let l = line(|_| 0.0);
        // Nothing remembered: no shift, the whole path checked.
        let mut c = Clearance::default();
        let p = settle(&mut c, &l, &memory_with_box([1.5, 1.5], 0.05));
        assert_eq!((p.shift_m, p.blocked_at_m), (0.0, None));
        // Seen to 0.7 m, extended straight to the bins' end.
        assert!(p.checked_to_m > 1.0, "{p:?}");
        // A box whose edge is 0.08 m left of the line: the path goes 0.02 m right
        // (0.07 half width + 0.03 clearance), and the same box on the right mirrors it.
        for side in [1.0, -1.0] {
            let mut c = Clearance::default();
            let p = settle(&mut c, &l, &memory_with_box([0.4, side * 0.13], 0.05));
            assert_eq!(p.blocked_at_m, None);
            // (to the cells' centres: 1 cm cells)
            assert!((p.shift_m + side * 0.02).abs() <= 0.006, "{side}: {p:?}");
        }
        // Far enough away, it changes nothing.
        let mut c = Clearance::default();
        let p = settle(&mut c, &l, &memory_with_box([0.4, 0.16], 0.05));
        assert_eq!((p.shift_m, p.blocked_at_m), (0.0, None));
    }

    #[test]
    fn a_box_on_the_line_or_boxes_both_sides_block_the_path_where_they_begin() {
        let l = line(|_| 0.0);
        let mut c = Clearance::default();
        let p = settle(&mut c, &l, &memory_with_box([0.4, 0.0], 0.05));
        // The box's near face at 0.35 m, less the footprint's half length.
        let at = p.blocked_at_m.unwrap();
        assert!((at - 0.27).abs() <= BIN_M, "{p:?}");
        assert_eq!(p.shift_m, 0.0);
        // 0.08 m either side: a gap of 0.16 m for a footprint of 0.14 m and 0.03 m
        // clearance each side is too narrow.
        let mut o = memory_with_box([0.4, 0.13], 0.05);
        o.add_box([0.4, -0.13], 0.05);
        let p = settle(&mut c, &l, &o);
        assert!(p.blocked_at_m.is_some(), "{p:?}");
        // A box that needs more than the largest shift blocks too.
        let p = settle(&mut c, &l, &memory_with_box([0.4, 0.05], 0.05));
        assert!(p.blocked_at_m.is_some(), "{p:?}");
    }

    #[test]
    fn the_shift_follows_at_its_rate_and_the_path_ends_at_two_branches() {
        let l = line(|_| 0.0);
        let o = memory_with_box([0.4, 0.13], 0.05);
        let mut c = Clearance::default();
        let first = c
            .check(Stamp::ZERO, &l, &Pose2::IDENTITY, &o, &Pose2::IDENTITY, &G)
            .unwrap();
        assert_eq!(first.shift_m, 0.0);
        let next = c
            .check(
                Stamp::from_secs(0.05),
                &l,
                &Pose2::IDENTITY,
                &o,
                &Pose2::IDENTITY,
                &G,
            )
            .unwrap();
        assert!(
            (next.shift_m + SHIFT_RATE_M_S * 0.05).abs() < 1e-9,
            "{next:?}"
        );
        // A hairpin ahead: from 0.3 m the memory holds two branches 0.2 m apart; the
        // path, and the check, end there.
        let mut m = line(|_| 0.0);
        let mut f = FloorPoints::default();
        for i in 0..40 {
            f.push([0.3 + 0.01 * i as f64, 0.2]);
        }
        m.observe(Stamp::ZERO, &Pose2::IDENTITY, &f, 10.0);
        let mut c = Clearance::default();
        let p = settle(&mut c, &m, &memory_with_box([1.5, 1.5], 0.05));
        assert!((p.checked_to_m - 0.3).abs() <= BIN_M, "{p:?}");
    }

    #[test]
    fn the_path_is_extended_along_its_curve_beyond_what_was_seen() {
        // y = x^2 / 2 (radius 1 m to the left), seen to 0.45 m; a box on its
        // continuation at 0.8 m, where the straight tangent would pass 0.3 m right.
        let y = |x: f64| 0.5 * x * x;
        let l = line_to(0.45, y);
        let mut c = Clearance::default();
        let p = settle(&mut c, &l, &memory_with_box([0.8, y(0.8)], 0.05));
        assert!(p.checked_to_m > 0.85, "{p:?}");
        let at = p.blocked_at_m.unwrap();
        // The box's near face at 0.75 m, less the footprint's half length.
        assert!((at - 0.67).abs() <= 1.5 * BIN_M, "{p:?}");
        // The same box 0.25 m outside the curve is clear of it.
        let p = settle(&mut c, &l, &memory_with_box([0.8, y(0.8) - 0.25], 0.05));
        assert_eq!(p.blocked_at_m, None, "{p:?}");
    }
}
