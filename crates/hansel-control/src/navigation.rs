//! Stage 2's drive to a breadcrumb: the proportional angle-then-distance controller of
//! Eq. (nav), `u_theta = K_{p,theta} (theta_tgt - theta)`, `u_d = K_{p,d} (d_tgt - d)`.
//!
//! Angle first: while the bearing to the target is off by more than `nav_align_deg`
//! the robot turns in place; then it drives with the forward command proportional to
//! the remaining distance (capped), still correcting its bearing.

use hansel_core::pose::wrap_angle;
use hansel_core::{Pose2, WheelCommand};

use crate::line_following::twist;
use crate::params::RecoveryParams;

/// The command toward `target` from `pose`, and the remaining distance.
pub fn drive_to(p: &RecoveryParams, pose: &Pose2, target: &Pose2) -> (WheelCommand, f64) {
    let (dx, dy) = (target.x - pose.x, target.y - pose.y);
    let d = dx.hypot(dy);
    let bearing_err = wrap_angle(dy.atan2(dx) - pose.theta);
    let u_theta = (p.kp_theta * bearing_err).clamp(-p.nav_turn_max, p.nav_turn_max);
    let cmd = if bearing_err.abs() > p.nav_align_deg.to_radians() {
        twist(0.0, u_theta, 1.0)
    } else {
        let u_d = (p.kp_d * d).min(p.nav_speed_max);
        twist(u_d, u_theta, 1.0)
    };
    (cmd, d)
}

/// The command that turns in place to `heading`, and the remaining heading error.
pub fn turn_to(p: &RecoveryParams, pose: &Pose2, heading: f64) -> (WheelCommand, f64) {
    let err = wrap_angle(heading - pose.theta);
    let u = (p.kp_theta * err).clamp(-p.nav_turn_max, p.nav_turn_max);
    // A floor on the rate so the turn finishes against motor dead bands.
    let u = if u.abs() < 0.08 {
        0.08 * err.signum()
    } else {
        u
    };
    (twist(0.0, u, 1.0), err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turns_first_then_drives() {
        let p = RecoveryParams::default();
        let pose = Pose2::new(0.0, 0.0, 0.0);
        // Target behind-left: turn left in place (right wheel forward).
        let (c, d) = drive_to(&p, &pose, &Pose2::new(-1.0, 1.0, 0.0));
        assert!((d - 2f64.sqrt()).abs() < 1e-12);
        assert!(c.right > 0.0 && c.left < 0.0 && (c.left + c.right).abs() < 1e-12);
        // Target straight ahead: drive forward, capped.
        let (c, _) = drive_to(&p, &pose, &Pose2::new(1.0, 0.0, 0.0));
        assert!(
            (c.left - p.nav_speed_max).abs() < 1e-12 && (c.right - p.nav_speed_max).abs() < 1e-12
        );
        // Near the target the forward command shrinks with the distance (u_d = K_pd d).
        let (c, _) = drive_to(&p, &pose, &Pose2::new(0.1, 0.0, 0.0));
        assert!((c.left - 0.15).abs() < 1e-12);
    }
}
