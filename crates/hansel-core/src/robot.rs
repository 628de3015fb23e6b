//! The robot's body and drive (PROTOCOL.md section 1: the JetBot): what the controller
//! needs to know about the machine it steers, and what the simulator builds its robot
//! from. One table, `[robot]` of a controller profile, so a robot with other wheels or
//! another footprint is a profile file, not new code.

use serde::{Deserialize, Serialize};

use crate::{CoreError, WheelCommand};

/// A differential-drive robot: wheel geometry, the motors' speed and lag, and the box
/// its body occupies on the floor (centred on the axle midpoint).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotParams {
    /// Distance between the wheels' contact points, metres (JetBot 0.12).
    pub wheel_separation_m: f64,
    /// Wheel radius, metres (JetBot 0.0325).
    pub wheel_radius_m: f64,
    /// Wheel surface speed at command 1.0, m/s (JetBot 0.5).
    pub wheel_speed_mps: f64,
    /// First-order motor lag time constant, seconds (JetBot 0.08).
    pub motor_tau_s: f64,
    /// Footprint along the heading, metres (JetBot 0.16).
    pub footprint_length_m: f64,
    /// Footprint across the heading, metres (JetBot 0.14).
    pub footprint_width_m: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        RobotParams::jetbot()
    }
}

impl RobotParams {
    /// The protocol's JetBot.
    pub const fn jetbot() -> RobotParams {
        RobotParams {
            wheel_separation_m: 0.12,
            wheel_radius_m: 0.0325,
            wheel_speed_mps: 0.5,
            motor_tau_s: 0.08,
            footprint_length_m: 0.16,
            footprint_width_m: 0.14,
        }
    }

    /// Half the footprint's width, metres.
    pub fn half_width_m(&self) -> f64 {
        self.footprint_width_m / 2.0
    }

    /// Half the footprint's diagonal: how far its corners reach from the axle as the
    /// robot turns in place, metres.
    pub fn reach_m(&self) -> f64 {
        0.5 * self.footprint_length_m.hypot(self.footprint_width_m)
    }

    /// Forward speed (m/s) and yaw rate (rad/s, positive to the left) of the steady
    /// wheel speeds that `command` asks for (Eq. wheel_cmd read backwards).
    pub fn twist(&self, command: &WheelCommand) -> (f64, f64) {
        let (l, r) = (command.left, command.right);
        (
            self.wheel_speed_mps * 0.5 * (l + r),
            self.wheel_speed_mps * (r - l) / self.wheel_separation_m,
        )
    }

    /// Curvature (1/m, positive to the left) of the arc that `command` drives, from
    /// the wheel fractions alone; infinite or NaN when it does not drive forward or
    /// back (the caller decides what a spin means).
    pub fn curvature(&self, command: &WheelCommand) -> f64 {
        let v = 0.5 * (command.left + command.right);
        let w = (command.right - command.left) / self.wheel_separation_m;
        w / v
    }

    /// Every field finite and within what a small ground robot can be; the message
    /// names the field.
    pub fn validate(&self) -> Result<(), CoreError> {
        let fields = [
            (
                "robot.wheel_separation_m",
                self.wheel_separation_m,
                0.01,
                5.0,
            ),
            ("robot.wheel_radius_m", self.wheel_radius_m, 0.001, 2.0),
            ("robot.wheel_speed_mps", self.wheel_speed_mps, 0.01, 20.0),
            ("robot.motor_tau_s", self.motor_tau_s, 0.0, 5.0),
            (
                "robot.footprint_length_m",
                self.footprint_length_m,
                0.01,
                10.0,
            ),
            (
                "robot.footprint_width_m",
                self.footprint_width_m,
                0.01,
                10.0,
            ),
        ];
        for (name, v, lo, hi) in fields {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(CoreError::Param(format!(
                    "{name} = {}: must be in [{lo}, {hi}]",
                    crate::Shown(v)
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_jetbots_twist_and_limits() {
        let r = RobotParams::jetbot();
        // Both wheels at 0.5: 0.25 m/s straight on.
        assert_eq!(r.twist(&WheelCommand::new(0.5, 0.5)), (0.25, 0.0));
        // Spin at 0.4: 0.4 x 0.5 x 2 / 0.12 = 3.33 rad/s to the left.
        let (v, w) = r.twist(&WheelCommand::new(-0.4, 0.4));
        assert_eq!(v, 0.0);
        assert!((w - 0.4 / 0.12).abs() < 1e-12);
        assert_eq!(r.half_width_m(), 0.07);
        r.validate().unwrap();
        let bad = RobotParams {
            wheel_separation_m: 0.0,
            ..r
        };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("robot.wheel_separation_m"), "{e}");
        let bad = RobotParams {
            motor_tau_s: f64::NAN,
            ..r
        };
        assert!(bad.validate().is_err());
    }
}
