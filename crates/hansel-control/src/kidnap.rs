//! Kidnap detection (issue 16, beyond the paper): a change of view that the robot's own
//! motion cannot explain marks the pose as unknown.
//!
//! The VO matches every frame against its reference (the keyframe, or the previous
//! frame) with Lowe's ratio test. A robot that drives at most 0.5 m/s and turns at most
//! about 10 deg per 50 ms tick keeps most of its view from one frame to the next, so
//! the ratio-test matches of one tick stay a large share of the last tick's. When a
//! frame that has at least half the corners of the last one and of the recent ones (it
//! is not a bare wall or a covered lens) matches almost nothing of a reference the last tick tracked (a VO step with
//! inliers), and the wheels turned less than half the camera's field of view
//! over the interval, the camera was moved by something other than the wheels: the
//! odometry's frame no longer holds for what was recorded in it (the heading the line
//! ran at, the breadcrumbs, the line and obstacle memories).
//!
//! Measured (docs/results.md, "Kidnap detection"): on the `kidnap` protocol, 120 runs
//! on each of two episode seeds, all 120 office kidnaps are detected at the kidnap
//! tick (the matches fall from 180-270 to 5-17 with the corners unchanged), and none of
//! the 120 factory-hall ones: on its bare floor the VO is not tracking before the
//! kidnap (2-75 corners, no inliers), so nothing can be told from the view. On random
//! worlds about half are detected. No false detection in 720 runs (built-in and
//! random, kidnap and paper protocols), once the corners are compared with their
//! running mean rather than the last frame's alone: a spin past a poor view on a
//! random world had fired twice.

use serde::{Deserialize, Serialize};

/// `[kidnap]` of a profile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KidnapParams {
    /// Detect kidnaps (false: the odometry is trusted whatever the view does).
    pub enabled: bool,
    /// The last tick's VO step had at least this many inliers: the VO was tracking.
    pub min_tracked_inliers: usize,
    /// This tick's matches at most this fraction of the last tick's.
    pub max_match_ratio: f64,
    /// This frame's corners at least this fraction of the recent frames' (their
    /// running mean over about a second): the view is as rich as it has been (not a
    /// bare wall, nor the last of a few poor frames).
    pub min_corner_ratio: f64,
}

impl Default for KidnapParams {
    fn default() -> Self {
        KidnapParams {
            enabled: false,
            min_tracked_inliers: 20,
            max_match_ratio: 0.1,
            min_corner_ratio: 0.5,
        }
    }
}

/// What the VO said of one frame: its corners and ratio-test matches.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ViewCounts {
    pub corners: usize,
    pub matches: usize,
    pub inliers: usize,
}

/// The detector's memory: the last frame's counts, and the corners' running mean.
#[derive(Clone, Debug)]
pub struct KidnapDetector {
    /// Half the camera's horizontal field of view, radians.
    half_fov_rad: f64,
    last: Option<ViewCounts>,
    mean_corners: f64,
}

/// Weight of a new frame in the corners' running mean (a time constant of about 20
/// frames, a second).
const CORNER_MEAN_WEIGHT: f64 = 0.05;

impl KidnapDetector {
    /// For a camera of horizontal field of view `2 half_fov_rad`.
    pub fn new(half_fov_rad: f64) -> KidnapDetector {
        KidnapDetector {
            half_fov_rad,
            last: None,
            mean_corners: 0.0,
        }
    }

    /// True when this frame's view cannot follow from the last one by the robot's own
    /// motion: `wheel_turn_rad` is the wheels' turn over the interval.
    pub fn observe(&mut self, p: &KidnapParams, now: ViewCounts, wheel_turn_rad: f64) -> bool {
        let last = self.last.replace(now);
        let mean = match last {
            Some(_) => self.mean_corners,
            None => now.corners as f64,
        };
        self.mean_corners = mean + CORNER_MEAN_WEIGHT * (now.corners as f64 - mean);
        let Some(last) = last.filter(|_| p.enabled) else {
            return false;
        };
        last.inliers >= p.min_tracked_inliers
            && (now.matches as f64) <= p.max_match_ratio * last.matches as f64
            && (now.corners as f64) >= p.min_corner_ratio * last.corners.max(mean as usize) as f64
            && wheel_turn_rad.abs() < self.half_fov_rad
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn on() -> KidnapParams {
        KidnapParams {
            enabled: true,
            ..KidnapParams::default()
        }
    }

    /// A step's counts, with inliers 90 % of the matches as in the office.
    fn counts(corners: usize, matches: usize) -> ViewCounts {
        ViewCounts {
            corners,
            matches,
            inliers: matches * 9 / 10,
        }
    }

    const HALF_FOV: f64 = 0.478; // the protocol's 54.8 deg camera

    #[test]
    fn a_view_that_matches_nothing_of_a_tracked_reference_is_a_kidnap() {
        let mut d = KidnapDetector::new(HALF_FOV);
        // The figures of a kidnap episode (oval, office, seed 1): 197, 184, then 10.
        assert!(!d.observe(&on(), counts(382, 197), 0.0));
        assert!(!d.observe(&on(), counts(383, 184), 0.0));
        assert!(d.observe(&on(), counts(359, 10), 0.0));
        // Tracking again from the new view: no second detection.
        assert!(!d.observe(&on(), counts(352, 179), 0.0));
    }

    #[test]
    fn bare_views_fast_turns_and_weak_tracking_are_not_kidnaps() {
        let mut d = KidnapDetector::new(HALF_FOV);
        // A bare wall: the corners go too.
        d.observe(&on(), counts(380, 200), 0.0);
        assert!(!d.observe(&on(), counts(14, 6), 0.0));
        // The wheels turned the camera past half its view.
        d.observe(&on(), counts(380, 200), 0.0);
        assert!(!d.observe(&on(), counts(380, 5), 0.6));
        // A spin past a poor view (a random world, 2.2 s into its run): 391, 317, 156
        // corners, then 126 with 7 of 73 matches: not as rich as the recent frames.
        let mut d = KidnapDetector::new(HALF_FOV);
        for c in [383, 391, 317] {
            d.observe(&on(), counts(c, 150), 0.165);
        }
        d.observe(&on(), counts(156, 73), 0.165);
        assert!(!d.observe(&on(), counts(126, 7), 0.165));
        // The VO was not tracking: the factory hall's bare floor (a few matches, or
        // many false ones of the moving highlight, none of them inliers).
        d.observe(&on(), counts(300, 15), 0.0);
        assert!(!d.observe(&on(), counts(300, 0), 0.0));
        d.observe(
            &on(),
            ViewCounts {
                corners: 257,
                matches: 98,
                inliers: 0,
            },
            0.0,
        );
        assert!(!d.observe(&on(), counts(257, 6), 0.0));
        // Off: never.
        let off = KidnapParams::default();
        d.observe(&off, counts(380, 200), 0.0);
        assert!(!d.observe(&off, counts(380, 0), 0.0));
    }
}
