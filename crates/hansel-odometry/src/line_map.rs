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
}

#[cfg(test)]
mod tests {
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
