//! Relocalisation against a map of keyframes (issue 16, beyond the paper).
//!
//! Beside the breadcrumbs, the robot keeps a small map of keyframes: every
//! `spacing_m` of travel (or `turn_deg` of turn) along the followed line, the last
//! frame's ORB descriptors with the 3D points their depth gives (camera frame), and the
//! robot's pose in the odometry's frame when it was taken. When the pose is lost (a
//! kidnap), the current view is matched against keyframes (Lowe's ratio test, as the
//! VO step) and PnP with MSAC on the keyframe's 3D points gives T_cur_kf, as the RGB-D
//! odometry does between two frames: the camera pose in the map's frame is then
//! T_map_kf T_kf_cur, and the robot's pose follows through the camera mount. Its
//! breadcrumbs and the heading the line ran at are usable again.
//!
//! Memory is bounded: `capacity` keyframes at most, the oldest dropped first (FIFO), a
//! keyframe at most `max_corners` points (32-byte descriptors and three f32 each).

use std::collections::VecDeque;

use hansel_core::nalgebra::{Vector2, Vector3};
use hansel_core::pose::wrap_angle;
use hansel_core::rng::Rng;
use hansel_core::{CameraMount, Pose2, Pose3};
use serde::{Deserialize, Serialize};

use crate::features::orb::Descriptor;
use crate::matching::{match_ratio, Match};
use crate::optim::Lm;
use crate::pnp::{self, PnpConfig};
use crate::vo::pose3;

/// `[relocalisation]` of a profile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RelocParams {
    /// Keep keyframes and relocalise when the pose is lost (false: neither).
    pub enabled: bool,
    /// A keyframe each time the robot has moved this far, metres...
    pub spacing_m: f64,
    /// ... or turned this far, degrees, since the last one.
    pub turn_deg: f64,
    /// The most keyframes kept (FIFO).
    pub capacity: usize,
    /// Keyframes tried per tick while the pose is lost, newest first in turn.
    pub tries_per_tick: usize,
    /// PnP inliers for a relocalisation to be taken.
    pub min_inliers: usize,
    /// Depth range of a keyframe's points, metres.
    pub depth_min_m: f64,
    pub depth_max_m: f64,
    /// PnP reprojection threshold, pixels.
    pub threshold_px: f64,
    /// Lowe's ratio.
    pub ratio: f32,
}

impl Default for RelocParams {
    fn default() -> Self {
        RelocParams {
            enabled: false,
            spacing_m: 0.25,
            turn_deg: 20.0,
            capacity: 120,
            tries_per_tick: 2,
            min_inliers: 30,
            depth_min_m: 0.2,
            depth_max_m: 5.0,
            threshold_px: 2.0,
            ratio: 0.8,
        }
    }
}

/// One keyframe: descriptors with their 3D points (camera frame) and the robot's pose.
#[derive(Clone, Debug)]
pub struct Keyframe {
    pub robot: Pose2,
    desc: Vec<Descriptor>,
    points: Vec<[f32; 3]>,
}

impl Keyframe {
    pub fn len(&self) -> usize {
        self.desc.len()
    }
    pub fn is_empty(&self) -> bool {
        self.desc.is_empty()
    }
}

/// A relocalisation: the robot's pose in the map's frame, and how it was found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Relocalised {
    pub robot: Pose2,
    /// Index of the keyframe (0 = the oldest kept).
    pub keyframe: usize,
    pub inliers: usize,
}

/// The keyframe map and the scratch of matching against it.
#[derive(Debug)]
pub struct KeyframeMap {
    p: RelocParams,
    mount: CameraMount,
    focal_px: f64,
    frames: VecDeque<Keyframe>,
    /// The next keyframe to try, counted back from the newest.
    next_try: usize,
    rng: Rng,
    lm: Lm,
    matches: Vec<Match>,
    pts: Vec<Vector3<f64>>,
    x: Vec<Vector2<f64>>,
    inlier: Vec<bool>,
}

impl KeyframeMap {
    /// `focal_px`: the camera's focal length (the PnP threshold is in pixels).
    pub fn new(p: RelocParams, mount: CameraMount, focal_px: f64, seed: u64) -> KeyframeMap {
        KeyframeMap {
            frames: VecDeque::with_capacity(p.capacity.min(4096)),
            p,
            mount,
            focal_px,
            next_try: 0,
            rng: Rng::derive(seed, 0x524C),
            lm: Lm::default(),
            matches: Vec::new(),
            pts: Vec::new(),
            x: Vec::new(),
            inlier: Vec::new(),
        }
    }

    pub fn params(&self) -> &RelocParams {
        &self.p
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    pub fn keyframes(&self) -> impl Iterator<Item = &Keyframe> {
        self.frames.iter()
    }

    /// Bytes the keyframes hold (descriptors and points).
    pub fn memory_bytes(&self) -> usize {
        self.frames
            .iter()
            .map(|k| k.desc.capacity() * 32 + k.points.capacity() * 12)
            .sum()
    }

    pub fn clear(&mut self) {
        self.frames.clear();
        self.next_try = 0;
    }

    /// Offers the last frame (`VisualOdometry::last_frame`) taken at `robot`: kept when
    /// the robot has moved `spacing_m` or turned `turn_deg` since the last keyframe.
    /// True when kept.
    pub fn offer(
        &mut self,
        robot: Pose2,
        (desc, norm, depth): (&[Descriptor], &[Vector2<f64>], &[f32]),
    ) -> bool {
        let p = &self.p;
        if !p.enabled || p.capacity == 0 {
            return false;
        }
        if let Some(last) = self.frames.back() {
            let moved = last.robot.distance_to(&robot) >= p.spacing_m;
            let turned =
                wrap_angle(robot.theta - last.robot.theta).abs() >= p.turn_deg.to_radians();
            if !(moved || turned) {
                return false;
            }
        }
        let in_range = |z: f32| (p.depth_min_m..=p.depth_max_m).contains(&(z as f64));
        // Too few points to relocalise against: not kept (nor the oldest dropped).
        if depth.iter().filter(|&&z| in_range(z)).count() < p.min_inliers {
            return false;
        }
        let mut kf = if self.frames.len() >= p.capacity {
            // Reuse the oldest keyframe's buffers.
            self.frames.pop_front().expect("full")
        } else {
            Keyframe {
                robot,
                desc: Vec::new(),
                points: Vec::new(),
            }
        };
        kf.robot = robot;
        kf.desc.clear();
        kf.points.clear();
        for ((d, x), &z) in desc.iter().zip(norm).zip(depth) {
            if in_range(z) {
                let z = z as f64;
                kf.desc.push(*d);
                kf.points
                    .push([(x.x * z) as f32, (x.y * z) as f32, z as f32]);
            }
        }
        self.frames.push_back(kf);
        true
    }

    /// Tries up to `tries_per_tick` keyframes, newest first and then further back on
    /// later calls, against the current frame's descriptors and normalised points.
    pub fn relocalise(
        &mut self,
        (desc, norm, _): (&[Descriptor], &[Vector2<f64>], &[f32]),
    ) -> Option<Relocalised> {
        let n = self.frames.len();
        if !self.p.enabled || n == 0 || desc.len() < self.p.min_inliers {
            return None;
        }
        for _ in 0..self.p.tries_per_tick.min(n) {
            let i = n - 1 - (self.next_try % n);
            self.next_try += 1;
            if let Some(r) = self.try_keyframe(i, desc, norm) {
                self.next_try = 0;
                return Some(r);
            }
        }
        None
    }

    fn try_keyframe(
        &mut self,
        i: usize,
        desc: &[Descriptor],
        norm: &[Vector2<f64>],
    ) -> Option<Relocalised> {
        let kf = &self.frames[i];
        match_ratio(&kf.desc, desc, self.p.ratio, &mut self.matches);
        if self.matches.len() < self.p.min_inliers {
            return None;
        }
        self.pts.clear();
        self.x.clear();
        for m in &self.matches {
            let [x, y, z] = kf.points[m.query as usize];
            self.pts.push(Vector3::new(x as f64, y as f64, z as f64));
            self.x.push(norm[m.train as usize]);
        }
        let cfg = PnpConfig {
            threshold: self.p.threshold_px / self.focal_px,
            confidence: 0.999,
            max_iters: 500,
        };
        let est = pnp::estimate(
            &self.pts,
            &self.x,
            &cfg,
            &mut self.rng,
            &mut self.lm,
            &mut self.inlier,
        )?;
        if est.inliers < self.p.min_inliers {
            return None;
        }
        // T_map_cur = T_map_kf T_kf_cur, the camera's; the robot's through the mount.
        let cur_from_kf: Pose3 = pose3(&est.r, &est.t);
        let cam = self
            .mount
            .camera_pose(&kf.robot)
            .compose(&cur_from_kf.inverse());
        let robot = self.mount.robot_pose(&cam);
        robot.is_finite().then_some(Relocalised {
            robot,
            keyframe: i,
            inliers: est.inliers,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_map_keeps_its_oldest_keyframe_when_a_frame_has_too_few_points() {
        let p = RelocParams {
            enabled: true,
            capacity: 2,
            min_inliers: 6,
            ..RelocParams::default()
        };
        let mut map = KeyframeMap::new(p, CameraMount::default(), 617.0, 1);
        let desc = [[1u64, 2, 3, 4]; 10];
        let norm = [Vector2::new(0.1, 0.0); 10];
        let (deep, none) = ([1.0f32; 10], [0.0f32; 10]);
        let at = |x: f64| Pose2::new(x, 0.0, 0.0);
        let view = |depth| (&desc[..], &norm[..], depth);
        assert!(map.offer(at(0.0), view(&deep[..])));
        assert!(map.offer(at(1.0), view(&deep[..])));
        // Full; a frame without depth is not kept, and the oldest stays.
        assert!(!map.offer(at(2.0), view(&none[..])));
        let kept: Vec<f64> = map.keyframes().map(|k| k.robot.x).collect();
        assert_eq!(kept, [0.0, 1.0]);
        // One with depth replaces the oldest (FIFO), in its buffers.
        assert!(map.offer(at(3.0), view(&deep[..])));
        let kept: Vec<f64> = map.keyframes().map(|k| k.robot.x).collect();
        assert_eq!(kept, [1.0, 3.0]);
        assert_eq!(map.keyframes().last().map(Keyframe::len), Some(10));
    }
}
