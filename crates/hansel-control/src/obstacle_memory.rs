//! Short-term obstacle memory and the motion guard (hansel's addition: the paper's P1
//! looks only at what the forward corridor shows now, and its Stage 1 spins and Stage 2
//! drives are not checked at all; PROTOCOL.md section 7 counts a collision in a
//! recovery spin or a Stage 2 move like any other).
//!
//! **Memory.** Each frame's depth, sampled every [`SAMPLE_STEP_PX`] pixels, is
//! back-projected through the camera mount into the robot frame: a point between
//! [`MIN_HEIGHT_M`] and [`MAX_HEIGHT_M`] above the floor marks its floor cell occupied
//! (in the controller's odometry frame, 1 cm cells), a point on the floor (within
//! [`FLOOR_BAND_M`]) marks its cell free. A cell counts as occupied for `memory_s`
//! after it was last seen so: a box the robot has passed, out of the camera's view
//! beside or behind it, is still known when the robot turns. A floor point does not
//! free a cell the same frame saw occupied (a box's lowest centimetre lies in its
//! face's cells). With a shadow (`with_shadow`), each occupied point also marks the
//! cells up to that far behind it along the viewing ray: the camera sees only a box's
//! near faces, and the side a spin sweeps is then known too.
//!
//! **Guard.** A command that turns in place or drives to a target (Stage 1, Stage 2,
//! the corner pivot, P1's pivot, the start search) is played forward for
//! [`HORIZON_S`] with the robot's wheels: if the footprint, grown by `margin_m`, would
//! then cover a remembered obstacle cell, the guard tries instead the opposite turn,
//! then backing off straight, and takes the first that covers no more obstacle than the
//! robot covers now; failing all, it stops. Following the line (P2) and P1's slow pass
//! keep their commands: the threat test decides there, and the line passes boxes
//! closer than any margin a guard could keep.

use hansel_core::{CameraMount, Intrinsics, Pose2, RgbdFrame, RobotParams, WheelCommand};

/// Pixels between depth samples (both directions).
pub const SAMPLE_STEP_PX: usize = 4;
/// A point this high above the floor or higher is an obstacle, metres.
pub const MIN_HEIGHT_M: f64 = 0.03;
/// Points above this (ceilings, lamps) are not, metres.
pub const MAX_HEIGHT_M: f64 = 1.2;
/// Points within this of the floor show the floor free, metres.
pub const FLOOR_BAND_M: f64 = 0.01;
/// Points farther than this from the robot are not kept, metres.
pub const RANGE_M: f64 = 2.0;
/// Shadows are cast only behind surfaces this near the camera, metres: what the guard
/// checks lies within a footprint and a third of a second of motion of the robot, and
/// whatever the robot comes that close to it sees again from nearer (the walls and
/// furniture beyond would only cost the tick).
pub const SHADOW_RANGE_M: f64 = 0.8;
/// Grid cell, metres.
pub const CELL_M: f64 = 0.01;
/// Cells per side of the grid (4 m); it moves with the robot.
const SIDE: usize = 400;
/// How far ahead a guarded command is played, seconds.
pub const HORIZON_S: f64 = 0.3;
/// Backing off: this wheel fraction, straight back.
pub const BACK_OFF: f64 = 0.15;
/// Backing off goes only over ground the robot has just driven forward over, and at
/// most this far back, metres (the footprint's length): the camera never sees behind
/// the robot, and a box it passed has left the memory after `obstacle_memory_s` (`gap`,
/// seed 2, episode 446: a Stage 2 whose turns the guard refused backed off 0.2 m over
/// five seconds into a box seen 12 s before).
pub const MAX_REVERSIBLE_M: f64 = 0.16;

/// The memory and its guard.
#[derive(Clone, Debug)]
pub struct ObstacleMemory {
    robot: RobotParams,
    /// Robot-frame rays of the sampled pixels (forward, left, up per metre of z-depth)
    /// and the camera's position in the robot frame.
    rays: Vec<[f32; 3]>,
    samples: Vec<usize>,
    cam: [f64; 3],
    /// The grid's south-west corner in the odometry frame.
    origin: [f64; 2],
    /// Tick of the last sighting as occupied (0: never or free since).
    seen: Vec<u32>,
    /// The grid's second buffer, for shifting it without allocating.
    spare: Vec<u32>,
    tick: u32,
    memory_ticks: u32,
    /// How far behind a seen surface an obstacle is assumed to extend, metres (0: the
    /// surface alone).
    shadow_m: f64,
    /// This frame's occupied points and their horizontal viewing directions (odometry
    /// frame), for the shadow pass.
    hits: Vec<[f64; 4]>,
    /// The tick each cell last cast its shadow (one cast a cell a frame, however many
    /// samples fall in it).
    cast: Vec<u32>,
    /// The pose of the last `observe` (`moved`).
    last_pose: Option<Pose2>,
    /// How far the robot may back off now, metres (`MAX_REVERSIBLE_M`).
    reversible_m: f64,
}

/// What the guard did to a command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Guarded {
    /// Clear: the command as planned.
    Clear,
    /// The planned turn was blocked: turning the other way.
    Reversed,
    /// Backing off straight.
    BackedOff,
    /// Everything was blocked: stopped.
    Stopped,
}

impl ObstacleMemory {
    /// A memory for camera `k` on `mount`, keeping sightings `memory_ticks` ticks.
    pub fn new(
        k: &Intrinsics,
        mount: &CameraMount,
        robot: RobotParams,
        memory_ticks: u32,
    ) -> ObstacleMemory {
        let rc = mount.robot_from_camera();
        let r = rc.rotation();
        let t = rc.translation();
        let (w, h) = (k.width as usize, k.height as usize);
        let mut rays = Vec::new();
        let mut samples = Vec::new();
        for v in (SAMPLE_STEP_PX / 2..h).step_by(SAMPLE_STEP_PX) {
            for u in (SAMPLE_STEP_PX / 2..w).step_by(SAMPLE_STEP_PX) {
                let c = hansel_core::nalgebra::Vector3::new(
                    (u as f64 + 0.5 - k.cx) / k.fx,
                    (v as f64 + 0.5 - k.cy) / k.fy,
                    1.0,
                );
                let d = r * c;
                rays.push([d.x as f32, d.y as f32, d.z as f32]);
                samples.push(v * w + u);
            }
        }
        ObstacleMemory {
            robot,
            rays,
            hits: Vec::with_capacity(samples.len()),
            samples,
            cam: [t.x, t.y, t.z],
            origin: [-(SIDE as f64) * CELL_M / 2.0; 2],
            seen: vec![0; SIDE * SIDE],
            spare: vec![0; SIDE * SIDE],
            tick: 0,
            memory_ticks: memory_ticks.max(1),
            shadow_m: 0.0,
            cast: Vec::new(),
            last_pose: None,
            reversible_m: 0.0,
        }
    }

    /// Takes the robot's move to `pose`: ground driven forward over may be backed over
    /// again, up to [`MAX_REVERSIBLE_M`]; backing uses it up.
    pub fn moved(&mut self, pose: &Pose2) {
        if let Some(last) = self.last_pose {
            let forward = last.inverse().compose(pose).x;
            if forward.is_finite() {
                self.reversible_m = (self.reversible_m + forward).clamp(0.0, MAX_REVERSIBLE_M);
            }
        }
        self.last_pose = Some(*pose);
    }

    /// Assumes every obstacle extends `shadow_m` behind the surface the camera sees
    /// (`safety.obstacle_shadow_m`): the camera sees a box's near faces only, and a
    /// spin beside the box sweeps its unseen side.
    pub fn with_shadow(mut self, shadow_m: f64) -> ObstacleMemory {
        self.shadow_m = shadow_m.max(0.0);
        if self.shadow_m > 0.0 {
            self.cast = vec![0; SIDE * SIDE];
        }
        self
    }

    /// Forgets everything (a new run, or a pose that no longer holds).
    pub fn clear(&mut self) {
        self.seen.iter_mut().for_each(|s| *s = 0);
        self.last_pose = None;
        self.reversible_m = 0.0;
    }

    fn cell(&self, p: [f64; 2]) -> Option<usize> {
        let i = ((p[0] - self.origin[0]) / CELL_M).floor();
        let j = ((p[1] - self.origin[1]) / CELL_M).floor();
        let n = SIDE as f64;
        (i >= 0.0 && j >= 0.0 && i < n && j < n).then(|| j as usize * SIDE + i as usize)
    }

    /// Keeps the grid centred on the robot: shifts its contents once the robot is a
    /// quarter of the grid from its centre.
    fn follow(&mut self, pose: &Pose2) {
        let half = SIDE as f64 * CELL_M / 2.0;
        let centre = [self.origin[0] + half, self.origin[1] + half];
        if (pose.x - centre[0]).abs() < half / 2.0 && (pose.y - centre[1]).abs() < half / 2.0 {
            return;
        }
        let di = ((pose.x - centre[0]) / CELL_M).round() as i64;
        let dj = ((pose.y - centre[1]) / CELL_M).round() as i64;
        let moved = &mut self.spare;
        for j in 0..SIDE as i64 {
            for i in 0..SIDE as i64 {
                let (si, sj) = (i + di, j + dj);
                moved[j as usize * SIDE + i as usize] =
                    if (0..SIDE as i64).contains(&si) && (0..SIDE as i64).contains(&sj) {
                        self.seen[sj as usize * SIDE + si as usize]
                    } else {
                        0
                    };
            }
        }
        std::mem::swap(&mut self.seen, &mut self.spare);
        self.origin[0] += di as f64 * CELL_M;
        self.origin[1] += dj as f64 * CELL_M;
    }

    /// Adds this frame's depth, seen from `pose` (odometry frame).
    pub fn observe(&mut self, frame: &RgbdFrame, pose: &Pose2) {
        self.tick = self.tick.wrapping_add(1).max(1);
        self.moved(pose);
        self.follow(pose);
        let (s, c) = pose.theta.sin_cos();
        for (&idx, ray) in self.samples.iter().zip(&self.rays) {
            let Some(&z) = frame.depth_m.get(idx) else {
                continue;
            };
            if !hansel_core::is_valid_depth(z) {
                continue;
            }
            let z = z as f64;
            let p = [
                self.cam[0] + z * ray[0] as f64,
                self.cam[1] + z * ray[1] as f64,
                self.cam[2] + z * ray[2] as f64,
            ];
            if p[0] * p[0] + p[1] * p[1] > RANGE_M * RANGE_M {
                continue;
            }
            let occupied = p[2] >= MIN_HEIGHT_M && p[2] <= MAX_HEIGHT_M;
            let floor = p[2].abs() <= FLOOR_BAND_M;
            if !(occupied || floor) {
                continue;
            }
            let world = [pose.x + c * p[0] - s * p[1], pose.y + s * p[0] + c * p[1]];
            if let Some(k) = self.cell(world) {
                // The floor frees a cell, but not one this frame saw occupied: a box's
                // lowest centimetre lies in the cells of its face and would clear them.
                if occupied {
                    self.seen[k] = self.tick;
                } else if self.seen[k] != self.tick {
                    self.seen[k] = 0;
                }
            }
            let (dx, dy) = (p[0] - self.cam[0], p[1] - self.cam[1]);
            if occupied
                && self.shadow_m > 0.0
                && dx * dx + dy * dy <= SHADOW_RANGE_M * SHADOW_RANGE_M
            {
                let n = dx.hypot(dy).max(1e-9);
                let (ux, uy) = (dx / n, dy / n);
                self.hits
                    .push([world[0], world[1], c * ux - s * uy, s * ux + c * uy]);
            }
        }
        // The shadows, after the frame's floor: behind a surface the camera sees no
        // floor to clear them with.
        let steps = (self.shadow_m / CELL_M).round() as usize;
        for i in 0..self.hits.len() {
            let [x, y, ux, uy] = self.hits[i];
            let Some(origin) = self.cell([x, y]) else {
                continue;
            };
            if self.cast[origin] == self.tick {
                continue;
            }
            self.cast[origin] = self.tick;
            for k in 1..=steps {
                let d = k as f64 * CELL_M;
                if let Some(cell) = self.cell([x + d * ux, y + d * uy]) {
                    self.seen[cell] = self.tick;
                }
            }
        }
        self.hits.clear();
    }

    fn occupied(&self, k: usize) -> bool {
        let s = self.seen[k];
        s != 0 && self.tick.wrapping_sub(s) < self.memory_ticks
    }

    /// Remembered obstacle cells under the footprint at `pose`, grown by `margin_m`.
    pub fn covered(&self, pose: &Pose2, margin_m: f64) -> usize {
        let (hl, hw) = (
            0.5 * self.robot.footprint_length_m + margin_m,
            0.5 * self.robot.footprint_width_m + margin_m,
        );
        let mut n = 0;
        self.occupied_within(pose, [-hl, hl], [-hw, hw], |_| n += 1);
        n
    }

    /// Whether a remembered obstacle cell lies within `radius_m` (a square of that
    /// half side) of `point`, robot frame at `pose` (forward, left; metres).
    pub fn near(&self, pose: &Pose2, point: [f64; 2], radius_m: f64) -> bool {
        let mut found = false;
        self.occupied_within(
            pose,
            [point[0] - radius_m, point[0] + radius_m],
            [point[1] - radius_m, point[1] + radius_m],
            |_| found = true,
        );
        found
    }

    /// Calls `f` with the robot-frame centre (forward, left; metres) of every
    /// remembered obstacle cell whose centre lies in the rectangle `x` by `y` of the
    /// robot frame at `pose`.
    pub fn occupied_within(
        &self,
        pose: &Pose2,
        x: [f64; 2],
        y: [f64; 2],
        mut f: impl FnMut([f64; 2]),
    ) {
        let (s, c) = pose.theta.sin_cos();
        // The rectangle's bounding box in the odometry frame, in cells.
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for (fx, fy) in [(x[0], y[0]), (x[0], y[1]), (x[1], y[0]), (x[1], y[1])] {
            let p = [pose.x + c * fx - s * fy, pose.y + s * fx + c * fy];
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let n = SIDE as f64;
        let range = |a: usize| {
            let i0 = ((lo[a] - self.origin[a]) / CELL_M).floor().clamp(0.0, n) as usize;
            let i1 = ((hi[a] - self.origin[a]) / CELL_M).ceil().clamp(0.0, n) as usize;
            i0..i1
        };
        for j in range(1) {
            for i in range(0) {
                if !self.occupied(j * SIDE + i) {
                    continue;
                }
                let (dx, dy) = (
                    self.origin[0] + (i as f64 + 0.5) * CELL_M - pose.x,
                    self.origin[1] + (j as f64 + 0.5) * CELL_M - pose.y,
                );
                let (fx, fy) = (c * dx + s * dy, -s * dx + c * dy);
                if (x[0]..=x[1]).contains(&fx) && (y[0]..=y[1]).contains(&fy) {
                    f([fx, fy]);
                }
            }
        }
    }

    /// The most obstacle cells `cmd` would put under the grown footprint over the
    /// horizon, at the command's steady wheel speeds, in steps that move no point of
    /// the footprint more than a cell.
    fn swept(&self, pose: &Pose2, cmd: &WheelCommand, margin_m: f64) -> usize {
        let (v, w) = self.robot.twist(cmd);
        let reach = self.robot.reach_m();
        let travel = (v.abs() + w.abs() * reach) * HORIZON_S;
        let steps = ((travel / CELL_M).ceil() as usize).clamp(3, 200);
        (1..=steps)
            .map(|k| {
                let t = HORIZON_S * k as f64 / steps as f64;
                let step = if w.abs() < 1e-9 {
                    Pose2::new(v * t, 0.0, 0.0)
                } else {
                    let r = v / w;
                    Pose2::new(r * (w * t).sin(), r * (1.0 - (w * t).cos()), w * t)
                };
                self.covered(&pose.compose(&step), margin_m)
            })
            .max()
            .unwrap_or(0)
    }

    /// The guard: `cmd` if it keeps clear of remembered obstacles, else the first of
    /// the opposite turn, backing off (over ground just driven forward, see
    /// [`MAX_REVERSIBLE_M`]) and stopping that covers no more than the robot covers now.
    pub fn guard(&self, pose: &Pose2, cmd: WheelCommand, margin_m: f64) -> (WheelCommand, Guarded) {
        let now = self.covered(pose, margin_m);
        // No more than now: a robot whose grown footprint already touches a cell (a
        // box it passes, a speck of depth noise that stays remembered) may still move
        // in any way that does not press further in; `<` would stop it for good.
        let clear = |c: &WheelCommand| self.swept(pose, c, margin_m) <= now;
        if clear(&cmd) {
            return (cmd, Guarded::Clear);
        }
        let opposite = WheelCommand::new(cmd.right, cmd.left);
        let turning = (cmd.right - cmd.left).abs() > 1e-6;
        if turning && clear(&opposite) {
            return (opposite, Guarded::Reversed);
        }
        let back = WheelCommand::new(-BACK_OFF, -BACK_OFF);
        if self.reversible_m > 0.0 && clear(&back) {
            return (back, Guarded::BackedOff);
        }
        (WheelCommand::STOP, Guarded::Stopped)
    }
}

/// A memory holding the square box of half side `half` at `at` (odometry frame), for
/// tests of what reads the memory.
#[cfg(test)]
pub(crate) fn memory_with_box(at: [f64; 2], half: f64) -> ObstacleMemory {
    let mut m = ObstacleMemory::new(
        &Intrinsics::paper(),
        &CameraMount::protocol(),
        RobotParams::jetbot(),
        100,
    );
    m.tick = 1;
    m.add_box(at, half);
    m
}

#[cfg(test)]
impl ObstacleMemory {
    /// Marks the square box of half side `half` at `at` seen this tick.
    pub(crate) fn add_box(&mut self, at: [f64; 2], half: f64) {
        let n = (2.0 * half / CELL_M).round() as usize;
        for a in 0..n {
            for b in 0..n {
                let p = [
                    at[0] - half + (a as f64 + 0.5) * CELL_M,
                    at[1] - half + (b as f64 + 0.5) * CELL_M,
                ];
                let k = self.cell(p).unwrap();
                self.seen[k] = self.tick;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spin_beside_a_box_is_turned_round_or_backed_off() {
        let spin_left = WheelCommand::new(-0.4, 0.4);
        // Nothing near: the spin stands.
        let m = memory_with_box([1.0, 1.0], 0.05);
        assert_eq!(m.guard(&Pose2::IDENTITY, spin_left, 0.01).1, Guarded::Clear);
        // A box just left of the front corner: turning left sweeps the front into it.
        let m = memory_with_box([0.08, 0.12], 0.03);
        assert_eq!(m.covered(&Pose2::IDENTITY, 0.01), 0);
        let (cmd, g) = m.guard(&Pose2::IDENTITY, spin_left, 0.01);
        assert_eq!(g, Guarded::Reversed, "{cmd:?}");
        // A box at the front right corner too: neither turn is clear; back off, over
        // ground just driven forward only, and no farther back than that.
        let mut m = memory_with_box([0.08, 0.12], 0.03);
        m.add_box([0.08, -0.12], 0.03);
        assert_eq!(
            m.guard(&Pose2::IDENTITY, spin_left, 0.01).1,
            Guarded::Stopped
        );
        m.moved(&Pose2::new(-0.05, 0.0, 0.0));
        m.moved(&Pose2::IDENTITY);
        let (cmd, g) = m.guard(&Pose2::IDENTITY, spin_left, 0.01);
        assert_eq!(g, Guarded::BackedOff, "{cmd:?}");
        assert!(cmd.left < 0.0 && cmd.right < 0.0);
        // Backed 5 cm: that ground is used up; a turn in place gives none back.
        m.moved(&Pose2::new(-0.05, 0.0, 0.0));
        m.moved(&Pose2::new(-0.05, 0.0, 1.0));
        assert_eq!(
            m.guard(&Pose2::IDENTITY, spin_left, 0.01).1,
            Guarded::Stopped
        );
        // A long drive forward lends at most MAX_REVERSIBLE_M.
        m.moved(&Pose2::new(-2.0, 0.0, 0.0));
        m.moved(&Pose2::new(0.0, 0.0, 0.0));
        assert_eq!(m.reversible_m, MAX_REVERSIBLE_M);
        // A speck under the robot's middle, where no motion takes the footprint off it:
        // any command that presses no further in still goes (it used to stop for good).
        let m = memory_with_box([0.0, 0.0], 0.005);
        let n = m.covered(&Pose2::IDENTITY, 0.01);
        assert!(n > 0);
        let ahead = WheelCommand::new(0.3, 0.3);
        assert_eq!(
            m.guard(&Pose2::IDENTITY, ahead, 0.01),
            (ahead, Guarded::Clear)
        );
        assert_eq!(m.guard(&Pose2::IDENTITY, spin_left, 0.01).1, Guarded::Clear);
    }

    /// A box face 0.45 m ahead, 0.2 m wide and 0.3 m tall, standing on the floor, seen
    /// from the protocol camera: the face's cells are remembered (its lowest centimetre,
    /// within the floor band, does not clear them); with a shadow the `shadow_m` behind
    /// them too, and nothing beyond.
    #[test]
    fn a_seen_face_casts_its_shadow_behind_it() {
        let k = Intrinsics::paper();
        let memory = |shadow_m: f64| {
            let mut m =
                ObstacleMemory::new(&k, &CameraMount::protocol(), RobotParams::jetbot(), 100)
                    .with_shadow(shadow_m);
            let mut frame = RgbdFrame::blank(k.width, k.height);
            for (&idx, ray) in m.samples.iter().zip(&m.rays) {
                // Robot-frame ray per metre of z-depth: where it meets the face.
                let z = (0.45 - m.cam[0]) / ray[0] as f64;
                let (y, h) = (m.cam[1] + z * ray[1] as f64, m.cam[2] + z * ray[2] as f64);
                if z > 0.0 && y.abs() <= 0.1 && (0.0..0.3).contains(&h) {
                    frame.depth_m[idx] = z as f32;
                }
            }
            m.observe(&frame, &Pose2::IDENTITY);
            m
        };
        let occupied_at = |m: &ObstacleMemory, x: f64| m.occupied(m.cell([x, 0.0]).unwrap());
        // The face's cells (its points fall either side of 0.45 by rounding).
        let face = |m: &ObstacleMemory| occupied_at(m, 0.445) || occupied_at(m, 0.455);
        let bare = memory(0.0);
        assert!(face(&bare));
        assert!(!occupied_at(&bare, 0.50));
        let shadowed = memory(0.08);
        assert!(face(&shadowed));
        assert!(occupied_at(&shadowed, 0.50) && occupied_at(&shadowed, 0.52));
        assert!(!occupied_at(&shadowed, 0.56));
        // A spin beside the box's unseen side (0.2 m right of the face's middle, 8 cm
        // behind the face, facing along the side) is clear of the face alone and
        // blocked by its shadow.
        let beside = Pose2::new(0.53, -0.2, std::f64::consts::FRAC_PI_2);
        let spin = WheelCommand::new(-0.4, 0.4);
        assert_eq!(bare.guard(&beside, spin, 0.01).1, Guarded::Clear);
        assert_ne!(shadowed.guard(&beside, spin, 0.01).1, Guarded::Clear);
    }

    #[test]
    fn sightings_expire_and_the_grid_follows_the_robot() {
        let mut m = memory_with_box([0.5, 0.0], 0.02);
        assert!(m.covered(&Pose2::new(0.5, 0.0, 0.0), 0.0) > 0);
        m.tick = 1 + 100;
        assert_eq!(m.covered(&Pose2::new(0.5, 0.0, 0.0), 0.0), 0);
        // Shifting keeps what is remembered where it is in the odometry frame.
        let mut m = memory_with_box([0.5, 0.0], 0.02);
        m.follow(&Pose2::new(1.5, 0.2, 0.0));
        assert!(m.covered(&Pose2::new(0.5, 0.0, 0.0), 0.0) > 0);
        assert_eq!(m.covered(&Pose2::new(0.3, 0.0, 0.0), 0.0), 0);
    }
}
