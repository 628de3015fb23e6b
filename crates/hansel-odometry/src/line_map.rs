//! The breadcrumb map `line_map` of the paper's Knowledge Base: "whenever the
//! near-field line mask is active, and the robot has moved more than 0.10 m since the
//! last stored pose, the current trajectory pose is appended to a FIFO list". Stage 2
//! of recovery drives to "the nearest breadcrumb pose more than 0.10 m away".
//!
//! The first crumb is the first pose seen with the line active (as the reference).
//! Capacity is bounded: the oldest crumb is dropped when full.

use std::collections::VecDeque;

use hansel_core::Pose2;

use crate::{OdometryError, Result};

/// A bounded FIFO of robot poses at which the line was seen.
#[derive(Clone, Debug)]
pub struct LineMap {
    crumbs: VecDeque<Pose2>,
    capacity: usize,
    spacing_m: f64,
}

impl LineMap {
    pub fn new(spacing_m: f64, capacity: usize) -> Result<LineMap> {
        if !(spacing_m.is_finite() && spacing_m > 0.0) || capacity == 0 {
            return Err(OdometryError::Param(format!(
                "line map spacing {spacing_m} m, capacity {capacity}: both must be positive"
            )));
        }
        Ok(LineMap {
            crumbs: VecDeque::with_capacity(capacity),
            capacity,
            spacing_m,
        })
    }

    /// Offers the current pose; appends it when the near mask is active and the robot
    /// is more than `spacing_m` from the last crumb (or there is none). Returns whether
    /// a crumb was dropped. Non-finite poses are ignored.
    pub fn update(&mut self, pose: Pose2, near_mask_active: bool) -> bool {
        if !near_mask_active || !pose.is_finite() {
            return false;
        }
        if let Some(last) = self.crumbs.back() {
            if last.distance_to(&pose) <= self.spacing_m {
                return false;
            }
        }
        self.push(pose)
    }

    /// Appends `pose` whatever the spacing (Algorithm "recovery" pushes the VO pose when
    /// the line is declared lost); the oldest crumb goes when full. Non-finite poses are
    /// ignored. Returns whether the pose was stored.
    pub fn push(&mut self, pose: Pose2) -> bool {
        if !pose.is_finite() {
            return false;
        }
        if self.crumbs.len() == self.capacity {
            self.crumbs.pop_front();
        }
        self.crumbs.push_back(pose);
        true
    }

    /// The crumb nearest to `from` among those more than `min_distance_m` away
    /// (ties: the most recent), with its index (0 = oldest).
    pub fn nearest_beyond(&self, from: &Pose2, min_distance_m: f64) -> Option<(usize, Pose2)> {
        let mut best: Option<(usize, Pose2, f64)> = None;
        for (i, c) in self.crumbs.iter().enumerate() {
            let d = c.distance_to(from);
            if d > min_distance_m && best.as_ref().is_none_or(|b| d <= b.2) {
                best = Some((i, *c, d));
            }
        }
        best.map(|(i, c, _)| (i, c))
    }

    pub fn len(&self) -> usize {
        self.crumbs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.crumbs.is_empty()
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    pub fn spacing_m(&self) -> f64 {
        self.spacing_m
    }

    pub fn last(&self) -> Option<&Pose2> {
        self.crumbs.back()
    }

    /// Oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &Pose2> {
        self.crumbs.iter()
    }

    pub fn clear(&mut self) {
        self.crumbs.clear();
    }

    /// The curvature of the line driven over its last `over_m` (at least two crumbs):
    /// the newest crumb's heading less the heading of the crumb that far back along
    /// them, over the path between, 1/m (positive: turning left); `None` with fewer
    /// crumbs or no length between.
    pub fn recent_curvature(&self, over_m: f64) -> Option<f64> {
        let newest = *self.crumbs.back()?;
        let (mut path_m, mut prev) = (0.0, newest);
        for c in self.crumbs.iter().rev().skip(1) {
            path_m += prev.distance_to(c);
            prev = *c;
            if path_m >= over_m {
                break;
            }
        }
        (path_m > 0.0).then(|| hansel_core::pose::wrap_angle(newest.theta - prev.theta) / path_m)
    }

    /// The distance from `p` (the crumbs' frame) to the polyline through the newest
    /// `recent` crumbs, metres; `None` with no crumb.
    pub fn distance_to_recent(&self, p: [f64; 2], recent: usize) -> Option<f64> {
        self.nearest_recent(p, recent).map(|(d, _)| d)
    }

    /// [`LineMap::distance_to_recent`] with the direction the robot drove along the
    /// polyline there: the nearest segment's, from the older crumb to the newer, radians
    /// (a single crumb: its heading).
    pub fn nearest_recent(&self, p: [f64; 2], recent: usize) -> Option<(f64, f64)> {
        let n = self.crumbs.len();
        let from = n.saturating_sub(recent.max(1));
        let mut pts = self.crumbs.range(from..);
        let first = pts.next()?;
        let mut a = [first.x, first.y];
        let mut best = ((p[0] - a[0]).hypot(p[1] - a[1]), first.theta);
        for c in pts {
            let b = [c.x, c.y];
            let d = distance_to_segment(p, a, b);
            if d < best.0 {
                best = (d, (b[1] - a[1]).atan2(b[0] - a[0]));
            }
            a = b;
        }
        Some(best)
    }
}

/// The distance from `p` to the segment `a`-`b`, metres.
fn distance_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

#[cfg(test)]
mod tests {

    #[test]
    fn distance_to_the_recent_crumbs_is_to_their_polyline_only() {
        let mut m = LineMap::new(0.1, 100).unwrap();
        assert_eq!(m.distance_to_recent([0.0, 0.0], 5), None);
        // Crumbs along y = 0 from x = 0 to 1, then up along x = 1.
        for i in 0..=10 {
            assert!(m.push(Pose2::new(0.1 * i as f64, 0.0, 0.0)));
        }
        for i in 1..=5 {
            assert!(m.push(Pose2::new(1.0, 0.1 * i as f64, 0.0)));
        }
        let d = |p: [f64; 2], k: usize| m.distance_to_recent(p, k).unwrap();
        // Between two crumbs, beside the segment joining them.
        assert!((d([0.35, 0.04], 16) - 0.04).abs() < 1e-12);
        assert!((d([1.03, 0.25], 16) - 0.03).abs() < 1e-12);
        // The newest 6 crumbs are (1, 0)..(1, 0.5): the first leg is not among them.
        assert!((d([0.35, 0.04], 6) - 0.65).abs() < 1e-12);
        // Beyond the end, to the end crumb.
        assert!((d([1.0, 0.8], 16) - 0.3).abs() < 1e-12);
        // The way driven there: along +x on the first leg, +y on the second.
        let way = |p: [f64; 2]| m.nearest_recent(p, 16).unwrap().1;
        assert!(way([0.35, 0.04]).abs() < 1e-12);
        assert!((way([1.03, 0.25]) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn the_recent_curvature_is_the_heading_change_over_the_path() {
        let mut m = LineMap::new(0.1, 100).unwrap();
        assert_eq!(m.recent_curvature(0.3), None);
        // Crumbs on a circle of radius 0.5 m, turning left, 0.1 m of arc apart.
        let r = 0.5;
        for i in 0..10 {
            let a = 0.1 * i as f64 / r;
            assert!(m.push(Pose2::new(r * a.sin(), r * (1.0 - a.cos()), a)));
        }
        let k = m.recent_curvature(0.3).unwrap();
        // The chords are 0.17 % shorter than the arc between them.
        assert!((k - 1.0 / r).abs() < 5e-3, "{k}");
        assert_eq!(LineMap::new(0.1, 4).unwrap().recent_curvature(0.3), None);
    }
    use super::*;

    #[test]
    fn crumbs_are_spaced_bounded_and_queried() {
        let mut m = LineMap::new(0.10, 5).unwrap();
        assert!(!m.update(Pose2::new(0.0, 0.0, 0.0), false));
        assert!(m.update(Pose2::new(0.0, 0.0, 0.0), true));
        assert!(!m.update(Pose2::new(0.05, 0.0, 0.0), true));
        assert!(!m.update(Pose2::new(0.10, 0.0, 0.0), true)); // not *more* than 0.10
        assert!(m.update(Pose2::new(0.11, 0.0, 0.0), true));
        for k in 2..10 {
            m.update(Pose2::new(0.11 * k as f64, 0.0, 0.0), true);
        }
        assert_eq!(m.len(), 5);
        assert!((m.iter().next().unwrap().x - 0.55).abs() < 1e-12);
        // Nearest beyond 0.10 m from x = 0.80: 0.77 is too close... no, 0.03 away; 0.88
        // is 0.08 away; so 0.66 (0.14 away) or 0.99 (0.19) -> 0.66.
        let (i, c) = m.nearest_beyond(&Pose2::new(0.80, 0.0, 0.0), 0.10).unwrap();
        assert!((c.x - 0.66).abs() < 1e-12, "{c:?}");
        assert_eq!(i, 1);
        assert!(m.nearest_beyond(&Pose2::new(0.77, 0.0, 0.0), 5.0).is_none());
        assert!(!m.update(Pose2::new(f64::NAN, 0.0, 0.0), true));
        assert!(LineMap::new(0.0, 3).is_err());
        m.clear();
        assert!(m.is_empty());
    }
}
