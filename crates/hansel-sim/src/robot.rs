//! JetBot kinematics (PROTOCOL.md section 1): a differential drive whose wheels follow
//! their commands through a first-order motor lag, each with its own gain error, and
//! whose footprint collides with obstacles and walls. The body and drive are the
//! controller profile's `[robot]` table ([`RobotParams`]), so the simulated robot is
//! the one the controller believes it steers.
//!
//! The state is integrated in substeps of `substep_s` (400 Hz by default, finer than
//! the 200 Hz the issue asks for). Each substep is exact for its constant wheel speeds:
//! the lag uses its exact discretisation `v += (target - v) (1 - exp(-dt / tau))` and
//! the pose moves along the arc the two wheel speeds describe.

use hansel_core::rng::Rng;
use hansel_core::{Pose2, RobotParams, WheelCommand};

use crate::geometry::Rect;
use crate::scene::Prim;

/// The simulated JetBot: the body and drive the controller's profile describes
/// (`[robot]`, hansel-core's [`RobotParams`]), plus what only a simulator has.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JetBotParams {
    pub body: RobotParams,
    /// Half-width of the uniform per-wheel gain error drawn per episode (0.03 = +-3 %).
    pub gain_error: f64,
    /// Integration substep, s.
    pub substep_s: f64,
}

impl Default for JetBotParams {
    fn default() -> Self {
        JetBotParams::with_body(RobotParams::jetbot())
    }
}

impl JetBotParams {
    /// The protocol's gain error and substep on `body`.
    pub fn with_body(body: RobotParams) -> JetBotParams {
        JetBotParams {
            body,
            gain_error: 0.03,
            substep_s: 0.0025,
        }
    }
}

/// The robot's true state.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    pub params: JetBotParams,
    pub pose: Pose2,
    /// Current wheel surface speeds, m/s (left, right).
    pub wheel_mps: [f64; 2],
    /// Per-wheel gain (1 + error), drawn once per episode.
    pub gains: [f64; 2],
}

/// What a collision hit.
#[derive(Clone, Debug, PartialEq)]
pub struct Contact {
    /// Index into the static primitives, or `None` for a fault's dynamic obstacle.
    pub prim: Option<usize>,
    pub at: Pose2,
}

impl Robot {
    /// A robot at rest at `pose`, with wheel gains drawn from `rng`.
    pub fn new(params: JetBotParams, pose: Pose2, rng: &mut Rng) -> Robot {
        let g = params.gain_error;
        let gains = [1.0 + rng.range(-g, g), 1.0 + rng.range(-g, g)];
        Robot {
            params,
            pose,
            wheel_mps: [0.0, 0.0],
            gains,
        }
    }

    pub fn footprint(&self) -> Rect {
        Rect::footprint(&self.params.body, &self.pose)
    }

    /// Forward speed (m/s) and yaw rate (rad/s) of the current wheel speeds.
    pub fn twist(&self) -> (f64, f64) {
        let [l, r] = self.wheel_mps;
        ((l + r) / 2.0, (r - l) / self.params.body.wheel_separation_m)
    }

    /// Advances by `dt` seconds under `cmd`; stops at the first contact with any of
    /// `obstacles` (the pose stays where it was before the colliding substep).
    pub fn advance(
        &mut self,
        cmd: WheelCommand,
        dt: f64,
        statics: &[Prim],
        dynamic: &[Prim],
    ) -> Option<Contact> {
        let cmd = cmd.clipped(1.0);
        let p = self.params;
        let n = (dt / p.substep_s).round().max(1.0) as usize;
        let h = dt / n as f64;
        let alpha = 1.0 - (-h / p.body.motor_tau_s).exp();
        let target = [
            cmd.left * p.body.wheel_speed_mps * self.gains[0],
            cmd.right * p.body.wheel_speed_mps * self.gains[1],
        ];
        for _ in 0..n {
            for (w, t) in self.wheel_mps.iter_mut().zip(target) {
                *w += (t - *w) * alpha;
            }
            let before = self.pose;
            let (v, w) = self.twist();
            self.pose = integrate_arc(self.pose, v, w, h);
            if let Some(prim) = self.first_contact(statics, dynamic) {
                let at = self.pose;
                self.pose = before;
                self.wheel_mps = [0.0, 0.0];
                return Some(Contact { prim, at });
            }
        }
        None
    }

    /// Moves the robot instantly (a `kidnap` fault); wheel speeds are kept.
    pub fn teleport(&mut self, pose: Pose2) {
        self.pose = pose;
    }

    /// The first primitive whose footprint the robot's footprint overlaps.
    pub fn first_contact(&self, statics: &[Prim], dynamic: &[Prim]) -> Option<Option<usize>> {
        let fp = self.footprint();
        let body = &self.params.body;
        let reach = body.reach_m();
        let touches = |pr: &Prim| {
            // Broad phase on the primitive's bounds, then the exact footprint test.
            let (x, y) = (self.pose.x as f32, self.pose.y as f32);
            let r = reach as f32;
            if x + r < pr.lo[0] || x - r > pr.hi[0] || y + r < pr.lo[1] || y - r > pr.hi[1] {
                return false;
            }
            pr.footprint.overlaps_rect(&fp)
        };
        if let Some(i) = statics.iter().position(touches) {
            return Some(Some(i));
        }
        if dynamic.iter().any(touches) {
            return Some(None);
        }
        None
    }
}

/// Exact unicycle motion over `dt` at forward speed `v` and yaw rate `w`.
pub fn integrate_arc(p: Pose2, v: f64, w: f64, dt: f64) -> Pose2 {
    let dth = w * dt;
    if dth.abs() < 1e-9 {
        let (s, c) = p.theta.sin_cos();
        return Pose2::new(p.x + v * dt * c, p.y + v * dt * s, p.theta);
    }
    let r = v / w;
    let th1 = p.theta + dth;
    Pose2::new(
        p.x + r * (th1.sin() - p.theta.sin()),
        p.y - r * (th1.cos() - p.theta.cos()),
        hansel_core::pose::wrap_angle(th1),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ideal() -> JetBotParams {
        JetBotParams {
            gain_error: 0.0,
            ..JetBotParams::default()
        }
    }

    #[test]
    fn constant_wheel_speeds_drive_the_known_arc() {
        // Left 0.4, right 0.6 of 0.5 m/s: v = 0.25 m/s, w = 0.1 / 0.12 rad/s, radius 0.3 m.
        let mut rng = Rng::new(1);
        let mut r = Robot::new(ideal(), Pose2::IDENTITY, &mut rng);
        r.wheel_mps = [0.2, 0.3]; // already at speed: no lag transient
        let w = 0.1 / 0.12;
        let t_half = std::f64::consts::PI / w; // half a circle
        let cmd = WheelCommand::new(0.4, 0.6);
        let steps = (t_half / 0.05).round() as usize;
        for _ in 0..steps {
            r.advance(cmd, 0.05, &[], &[]);
        }
        let t = steps as f64 * 0.05;
        let radius = 0.25 / w;
        let th = w * t;
        let expect = Pose2::new(radius * th.sin(), radius * (1.0 - th.cos()), th);
        assert!(
            r.pose.distance_to(&expect) < 1e-9,
            "{:?} vs {expect:?}",
            r.pose
        );
    }

    #[test]
    fn motor_lag_reaches_63_percent_after_one_time_constant() {
        let mut rng = Rng::new(1);
        let mut r = Robot::new(ideal(), Pose2::IDENTITY, &mut rng);
        r.advance(WheelCommand::new(1.0, 1.0), 0.08, &[], &[]);
        let frac = r.wheel_mps[0] / 0.5;
        assert!((frac - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{frac}");
    }

    #[test]
    fn gains_stay_within_three_percent() {
        for s in 0..200 {
            let r = Robot::new(JetBotParams::default(), Pose2::IDENTITY, &mut Rng::new(s));
            assert!(r.gains.iter().all(|g| (g - 1.0).abs() <= 0.03));
        }
    }
}
