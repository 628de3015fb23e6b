//! Wheel dead reckoning beside the visual odometry (hansel's addition, not the paper's).
//!
//! On the factory hall's glossy, featureless floor the VO gives no update for most of a
//! Stage 1 spin (too few corners, or the moving highlight's false matches rejected), so
//! its pose stands still while the robot turns: the heading checks of the recovery
//! then refuse the true line and Stage 2 drives to a breadcrumb from a wrong pose. The
//! controller knows the wheel commands it sent, and the profile's `[robot]` table
//! gives their meaning (the protocol's JetBot: a command is a fraction of 0.5 m/s wheel
//! surface speed, through a first-order motor lag of 0.08 s, on a 0.12 m wheel
//! separation). Integrated over the frame interval, that is the robot's motion up to
//! the wheels' gain error (3 %) and slip.
//!
//! The controller's pose is then its own: each tick adds the VO's motion when the VO
//! updated and agrees with the wheels on the turn (within `max_disagreement_deg` per
//! step) and, where `max_disagreement_m` is set, on the distance (within that per
//! step), and the wheels' motion otherwise. The distance test catches a VO that stands
//! still while the robot drives up to a box of one flat colour filling the view: its
//! matches sit on the box, the pose stalls, and what the obstacle memory then records
//! of the box lies ahead of where the box is (random seed 5005, pair 23: 0.25 m).
//!
//! **Calibration from the line** (`calibrate_from_line`). The wheels' gain error turns
//! the dead-reckoned heading while the robot drives straight: 3 % on one wheel and -3 %
//! on the other is a phantom turn of 0.5 rad per metre on the 0.12 m axle, 16 deg in
//! the first metre of a run on the factory hall's floor, where the VO gives nothing to
//! correct it, and the recovery's heading tests then refuse the true line. The line
//! memory is kept in the wheels' frame and registered to every frame's line points
//! (`line_memory.rs`): the rotation that registration applies is the wheels' heading
//! error over the tick, measured against paint that does not move. Driving forward
//! (each wheel's error then acts through their difference `d = g_right - g_left`, as a
//! turn of `d v / b` for speed `v` and separation `b`), a rotation `e` over a step of
//! `s` metres says `d` is off by `-e b / s`. The estimate moves toward it by the share
//! `s / S` of the distance `S` it has been measured over, capped at
//! [`CALIBRATION_SPAN_M`] (a running mean that keeps learning), within
//! [`MAX_DIFFERENTIAL`]. Steps that turn sharper than [`CALIBRATION_MAX_CURVATURE`]
//! are left out: there the wheels' common gain error (which a straight cannot show)
//! also turns the heading.

use hansel_core::pose::wrap_angle;
use hansel_core::{Pose2, RobotParams, WheelCommand};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeadReckoningParams {
    /// Use the wheels where the VO gives no update or disagrees (false: the paper's
    /// pose is the VO's alone).
    pub enabled: bool,
    /// The largest difference between the VO's and the wheels' turn in one step that
    /// still takes the VO's motion, degrees.
    pub max_disagreement_deg: f64,
    /// The largest distance between the VO's and the wheels' translation in one step
    /// that still takes the VO's motion, metres (0: not tested).
    pub max_disagreement_m: f64,
    /// Learn the wheels' gain difference from the line memory's registration while the
    /// line is followed (see the module note).
    pub calibrate_from_line: bool,
}

/// The calibration's running mean spans at most this distance driven, metres.
pub const CALIBRATION_SPAN_M: f64 = 2.0;
/// The largest gain difference the calibration believes (one wheel 5 % fast, the
/// other 5 % slow).
pub const MAX_DIFFERENTIAL: f64 = 0.1;
/// Steps turning sharper than this do not calibrate, 1/m (a 1 m radius).
pub const CALIBRATION_MAX_CURVATURE: f64 = 1.0;
/// Steps shorter than this do not calibrate, metres (4 mm in a 50 ms tick: 0.08 m/s).
pub const CALIBRATION_MIN_STEP_M: f64 = 0.004;

impl Default for DeadReckoningParams {
    fn default() -> Self {
        DeadReckoningParams {
            enabled: false,
            max_disagreement_deg: 8.0,
            max_disagreement_m: 0.0,
            calibrate_from_line: false,
        }
    }
}

/// The wheels' state and the motion they imply.
#[derive(Clone, Debug)]
pub struct WheelOdometry {
    robot: RobotParams,
    /// The lagged wheel speeds now, command units (left, right).
    speed: [f64; 2],
    /// The estimated gain difference, right less left (`calibrate`).
    differential: f64,
    /// The distance the estimate has been measured over, metres.
    calibrated_m: f64,
}

impl WheelOdometry {
    /// Wheels at rest on `robot`.
    pub fn new(robot: RobotParams) -> WheelOdometry {
        WheelOdometry {
            robot,
            speed: [0.0; 2],
            differential: 0.0,
            calibrated_m: 0.0,
        }
    }

    /// The estimated gain difference, right wheel's less left's (0.02: the right wheel
    /// runs 2 % faster than the left for the same command).
    pub fn differential(&self) -> f64 {
        self.differential
    }

    /// Takes the heading error `drift_rad` that the wheels' `step` (this tick's
    /// [`WheelOdometry::advance`]) made against the line, positive where they turned
    /// more to the left than the robot did (see the module note).
    pub fn calibrate(&mut self, step: &Pose2, drift_rad: f64) {
        let s = step.x;
        if !(s.is_finite() && drift_rad.is_finite())
            || s < CALIBRATION_MIN_STEP_M
            || step.theta.abs() > CALIBRATION_MAX_CURVATURE * s
        {
            return;
        }
        self.calibrated_m = (self.calibrated_m + s).min(CALIBRATION_SPAN_M);
        let b = self.robot.wheel_separation_m;
        self.differential = (self.differential - drift_rad * b / self.calibrated_m)
            .clamp(-MAX_DIFFERENTIAL, MAX_DIFFERENTIAL);
    }

    /// The robot's motion over `dt_s` in its own frame at the start (x forward, y left)
    /// while `command` drives the lagged wheels; advances the wheels' state. The lag
    /// is integrated exactly; the arc is taken at the interval's mean speeds.
    pub fn advance(&mut self, command: &WheelCommand, dt_s: f64) -> Pose2 {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Pose2::IDENTITY;
        }
        let tau = self.robot.motor_tau_s;
        let decay = (-dt_s / tau).exp();
        let mean = |w0: f64, c: f64| c + (w0 - c) * tau / dt_s * (1.0 - decay);
        let (l, r) = (
            mean(self.speed[0], command.left),
            mean(self.speed[1], command.right),
        );
        self.speed = [
            command.left + (self.speed[0] - command.left) * decay,
            command.right + (self.speed[1] - command.right) * decay,
        ];
        let half = 0.5 * self.differential;
        let (v, w) = self
            .robot
            .twist(&WheelCommand::new(l * (1.0 - half), r * (1.0 + half)));
        let dth = w * dt_s;
        // The chord of the arc: heading at the interval's middle.
        let d = v * dt_s;
        Pose2::new(
            d * (0.5 * dth).cos(),
            d * (0.5 * dth).sin(),
            wrap_angle(dth),
        )
    }

    pub fn reset(&mut self) {
        self.speed = [0.0; 2];
    }
}

/// The motion to add this tick: the VO's (`vo`, `None` without an update) when it
/// agrees with the wheels' turn, else the wheels'.
pub fn fuse(vo: Option<Pose2>, wheels: Pose2, p: &DeadReckoningParams) -> Pose2 {
    match vo {
        Some(m)
            if !p.enabled
                || (wrap_angle(m.theta - wheels.theta).abs()
                    <= p.max_disagreement_deg.to_radians()
                    && (p.max_disagreement_m <= 0.0
                        || (m.x - wheels.x).hypot(m.y - wheels.y) <= p.max_disagreement_m)) =>
        {
            m
        }
        Some(_) | None if p.enabled => wheels,
        _ => Pose2::IDENTITY,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_spin_command_reaches_the_protocols_turn_rate() {
        let mut w = WheelOdometry::new(RobotParams::jetbot());
        let cmd = WheelCommand::new(-0.4, 0.4);
        let mut theta = 0.0;
        for _ in 0..200 {
            let m = w.advance(&cmd, 0.05);
            assert!(m.x.abs() < 1e-12 && m.y.abs() < 1e-12);
            theta += m.theta;
        }
        // 10 s at 0.4 x 0.5 m/s x 2 / 0.12 m = 3.333 rad/s, less the lag's start
        // (tau x rate = 0.267 rad).
        let want = 10.0 * 0.4 * 0.5 * 2.0 / 0.12 - 0.08 * 0.4 * 0.5 * 2.0 / 0.12;
        assert!((theta - want).abs() < 1e-9, "{theta} vs {want}");
    }

    #[test]
    fn straight_driving_is_the_lagged_distance() {
        let mut w = WheelOdometry::new(RobotParams::jetbot());
        let cmd = WheelCommand::new(0.5, 0.5);
        let x: f64 = (0..100).map(|_| w.advance(&cmd, 0.05).x).sum();
        let want = 0.25 * (5.0 - 0.08 * (1.0 - (-5.0f64 / 0.08).exp()));
        assert!((x - want).abs() < 1e-9, "{x} vs {want}");
    }

    /// Fed the heading error its own model makes against a robot whose right wheel
    /// runs 4 % faster than its left, the calibration learns the difference driving
    /// straight and on a gentle curve, and the model's turn then matches the robot's;
    /// spins and sharp turns teach it nothing.
    #[test]
    fn the_calibration_learns_the_wheels_gain_difference() {
        let robot = RobotParams::jetbot();
        let gains = [0.99, 1.03];
        let mut w = WheelOdometry::new(robot);
        let mut truth = WheelOdometry::new(robot);
        let true_turn = |t: &mut WheelOdometry, c: &WheelCommand| {
            t.advance(
                &WheelCommand::new(c.left * gains[0], c.right * gains[1]),
                0.05,
            )
        };
        // A spin teaches nothing (its step does not drive forward).
        let spin = WheelCommand::new(-0.4, 0.4);
        for _ in 0..20 {
            let (m, t) = (w.advance(&spin, 0.05), true_turn(&mut truth, &spin));
            w.calibrate(&m, m.theta - t.theta);
        }
        assert_eq!(w.differential(), 0.0);
        for cmd in [WheelCommand::new(0.5, 0.5), WheelCommand::new(0.48, 0.52)] {
            for _ in 0..400 {
                let (m, t) = (w.advance(&cmd, 0.05), true_turn(&mut truth, &cmd));
                w.calibrate(&m, m.theta - t.theta);
            }
        }
        assert!(
            (w.differential() - 0.04).abs() < 0.002,
            "{}",
            w.differential()
        );
        let cmd = WheelCommand::new(0.5, 0.5);
        let (m, t) = (w.advance(&cmd, 0.05), true_turn(&mut truth, &cmd));
        // The common gain (1 % here) is not learned: within a few percent of the turn.
        assert!(
            (m.theta - t.theta).abs() < 0.05 * t.theta.abs(),
            "{m:?} {t:?}"
        );
        // Garbage is ignored, and the estimate stays within its bounds.
        w.calibrate(&m, f64::NAN);
        for _ in 0..100 {
            w.calibrate(&m, -1.0);
        }
        assert_eq!(w.differential(), MAX_DIFFERENTIAL);
    }

    #[test]
    fn the_vo_counts_when_it_agrees_with_the_wheels() {
        let on = DeadReckoningParams {
            enabled: true,
            ..Default::default()
        };
        let wheels = Pose2::new(0.0, 0.0, 0.15);
        let vo = Pose2::new(0.01, 0.0, 0.13);
        assert_eq!(fuse(Some(vo), wheels, &on), vo);
        // The VO saw no turn while the wheels spun 0.4 rad: the wheels.
        let still = Pose2::new(0.0, 0.0, 0.0);
        assert_eq!(fuse(Some(still), Pose2::new(0.0, 0.0, 0.4), &on).theta, 0.4);
        assert_eq!(fuse(None, wheels, &on), wheels);
        // A VO that stands still while the wheels drive 12 mm: taken while the distance
        // is not tested, refused once it is.
        let drive = Pose2::new(0.012, 0.0, 0.0);
        assert_eq!(fuse(Some(still), drive, &on), still);
        let strict = DeadReckoningParams {
            max_disagreement_m: 0.004,
            ..on.clone()
        };
        assert_eq!(fuse(Some(still), drive, &strict), drive);
        assert_eq!(
            fuse(Some(Pose2::new(0.010, 0.001, 0.0)), drive, &strict).x,
            0.010
        );
        // Off (the paper): the VO alone, and no motion without an update.
        let off = DeadReckoningParams::default();
        assert_eq!(fuse(Some(still), wheels, &off), still);
        assert_eq!(fuse(None, wheels, &off), Pose2::IDENTITY);
    }
}
