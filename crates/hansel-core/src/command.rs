//! The command the controller sends to the motors each tick (paper Eq. wheel_cmd).

use serde::{Deserialize, Serialize};

/// Per-wheel command as a fraction of the motors' full surface speed, each in [-1, 1]
/// (PROTOCOL.md section 1: 1.0 is 0.5 m/s at the wheel's rim).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WheelCommand {
    pub left: f64,
    pub right: f64,
}

impl WheelCommand {
    pub const STOP: WheelCommand = WheelCommand {
        left: 0.0,
        right: 0.0,
    };

    pub fn new(left: f64, right: f64) -> WheelCommand {
        WheelCommand { left, right }
    }

    /// Clipped to [-limit, limit] per wheel; a non-finite value becomes 0 (stop that
    /// wheel), so the result is always safe to send.
    pub fn clipped(self, limit: f64) -> WheelCommand {
        let lim = if limit.is_finite() {
            limit.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let f = |v: f64| {
            if v.is_finite() {
                v.clamp(-lim, lim)
            } else {
                0.0
            }
        };
        WheelCommand {
            left: f(self.left),
            right: f(self.right),
        }
    }

    pub fn is_finite(&self) -> bool {
        self.left.is_finite() && self.right.is_finite()
    }

    pub fn within(&self, limit: f64) -> bool {
        self.is_finite() && self.left.abs() <= limit && self.right.abs() <= limit
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_is_always_safe() {
        let c = WheelCommand::new(f64::NAN, 3.0).clipped(1.0);
        assert_eq!(c, WheelCommand::new(0.0, 1.0));
        let c = WheelCommand::new(-0.4, 0.2).clipped(f64::INFINITY);
        assert_eq!(c, WheelCommand::STOP);
        assert!(WheelCommand::new(-0.9, 0.9).clipped(0.5).within(0.5));
    }
}
