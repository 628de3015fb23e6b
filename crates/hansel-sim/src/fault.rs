//! Fault injection (PROTOCOL.md section 4): one fault per episode, its parameters drawn
//! from the episode seed, applied to the rendering (`paper`, `gap`, `obstacle`) or to
//! the robot (`kidnap`).
//!
//! Every episode starts on the line `LEAD_M` of arc before the place the fault is drawn
//! at, and the fault fires when the robot has both driven that far along the line and
//! followed it for at least `MIN_LEAD_S` (PROTOCOL.md: at least 3 s, so that the floor
//! model has warmed up). The drawn place is uniform along the course, so the start is
//! too, with one exception: a start within `CLEAR_AHEAD_M` before a sharp corner's apex
//! moves to just past the apex (the lead shrinks to at least 0.48 m). Started there,
//! aligned with the incoming segment, the camera's near field (0.2 to 0.45 m ahead)
//! sees no line at all, the hue model never seeds, and the episode measures a start
//! that no operator would choose rather than the fault.

use hansel_core::rng::Rng;
use hansel_core::Pose2;
use serde::{Deserialize, Serialize};

use crate::course::Course;

/// Arc length from the start to the fault's place, metres.
pub const LEAD_M: f64 = 1.0;
/// Line ahead of the start that must hold no sharp corner, metres.
pub const CLEAR_AHEAD_M: f64 = 0.5;
/// Least time of line following before the fault, seconds.
pub const MIN_LEAD_S: f64 = 3.0;

/// The four fault protocols, plus none.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    None,
    /// Visual loss: the line is removed from the image for a while.
    Paper,
    /// Worn marking: a stretch of line is missing for the whole episode.
    Gap,
    /// Pose displacement between two frames.
    Kidnap,
    /// A box appears on the line ahead.
    Obstacle,
}

impl FaultKind {
    pub fn parse(s: &str) -> Option<FaultKind> {
        Some(match s {
            "none" => FaultKind::None,
            "paper" => FaultKind::Paper,
            "gap" => FaultKind::Gap,
            "kidnap" => FaultKind::Kidnap,
            "obstacle" => FaultKind::Obstacle,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            FaultKind::None => "none",
            FaultKind::Paper => "paper",
            FaultKind::Gap => "gap",
            FaultKind::Kidnap => "kidnap",
            FaultKind::Obstacle => "obstacle",
        }
    }
}

/// A fault's drawn parameters: everything needed to replay it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FaultPlan {
    None,
    Paper {
        /// Arc length at which the line disappears, metres.
        onset_arc_m: f64,
        duration_s: f64,
    },
    Gap {
        /// The missing stretch starts at this arc length ...
        start_arc_m: f64,
        /// ... and is this long, metres.
        length_m: f64,
    },
    Kidnap {
        onset_arc_m: f64,
        /// Sideways displacement, metres (+ to the robot's left).
        lateral_m: f64,
        /// Heading change, degrees (+ counter-clockwise).
        heading_deg: f64,
    },
    Obstacle {
        onset_arc_m: f64,
        /// How far ahead along the line the box appears, metres.
        ahead_m: f64,
        stay_s: f64,
        /// Edge length of the cubic box, metres.
        size_m: f64,
    },
}

impl FaultPlan {
    /// Draws the fault of `kind` for `course` from `rng` (PROTOCOL.md section 4 ranges).
    pub fn draw(kind: FaultKind, course: &Course, rng: &mut Rng) -> FaultPlan {
        let perimeter = course.perimeter_m();
        let at = rng.range(0.0, perimeter);
        match kind {
            FaultKind::None => FaultPlan::None,
            FaultKind::Paper => FaultPlan::Paper {
                onset_arc_m: at,
                duration_s: rng.range(0.5, 3.0),
            },
            FaultKind::Gap => FaultPlan::Gap {
                start_arc_m: at,
                length_m: rng.range(0.3, 1.0),
            },
            FaultKind::Kidnap => {
                let lateral = rng.range(0.2, 0.8) * rng.sign();
                let heading = rng.range(30.0, 120.0) * rng.sign();
                FaultPlan::Kidnap {
                    onset_arc_m: at,
                    lateral_m: lateral,
                    heading_deg: heading,
                }
            }
            FaultKind::Obstacle => FaultPlan::Obstacle {
                onset_arc_m: at,
                ahead_m: rng.range(1.0, 1.8),
                stay_s: rng.range(2.0, 6.0),
                size_m: rng.range(0.2, 0.3),
            },
        }
    }

    pub fn kind(&self) -> FaultKind {
        match self {
            FaultPlan::None => FaultKind::None,
            FaultPlan::Paper { .. } => FaultKind::Paper,
            FaultPlan::Gap { .. } => FaultKind::Gap,
            FaultPlan::Kidnap { .. } => FaultKind::Kidnap,
            FaultPlan::Obstacle { .. } => FaultKind::Obstacle,
        }
    }

    /// The arc length the fault is drawn at (for `None`, the course's default start).
    pub fn place_arc_m(&self, course: &Course) -> f64 {
        match self {
            FaultPlan::None => course.start_arc_m + LEAD_M,
            FaultPlan::Paper { onset_arc_m, .. }
            | FaultPlan::Kidnap { onset_arc_m, .. }
            | FaultPlan::Obstacle { onset_arc_m, .. } => *onset_arc_m,
            FaultPlan::Gap { start_arc_m, .. } => *start_arc_m,
        }
    }

    /// Arc length from the start to the fault's place: `LEAD_M`, or less when that
    /// start would sit within `CLEAR_AHEAD_M` before a sharp corner (see the module
    /// note).
    pub fn lead_m(&self, course: &Course) -> f64 {
        let per = course.perimeter_m();
        let s0 = self.place_arc_m(course) - LEAD_M;
        let mut lead = LEAD_M;
        for c in course.sharp_corner_arcs() {
            let d = (c - s0).rem_euclid(per);
            if d > 0.0 && d <= CLEAR_AHEAD_M {
                lead = lead.min(LEAD_M - d - 0.02);
            }
        }
        lead
    }

    /// Where the episode starts: on the line, aligned with it, [`FaultPlan::lead_m`]
    /// before the fault.
    pub fn start_pose(&self, course: &Course) -> Pose2 {
        course.pose_at_arc(self.place_arc_m(course) - self.lead_m(course))
    }

    /// The worn stretch of a `gap` fault, as an arc interval.
    pub fn gap_arc_m(&self) -> Option<(f64, f64)> {
        match self {
            FaultPlan::Gap {
                start_arc_m,
                length_m,
            } => Some((*start_arc_m, start_arc_m + length_m)),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin;

    #[test]
    fn draws_are_in_protocol_ranges_and_reproducible() {
        let course = builtin::course("triangle").unwrap();
        for seed in 0..300 {
            for kind in [
                FaultKind::Paper,
                FaultKind::Gap,
                FaultKind::Kidnap,
                FaultKind::Obstacle,
            ] {
                let a = FaultPlan::draw(kind, &course, &mut Rng::new(seed));
                let b = FaultPlan::draw(kind, &course, &mut Rng::new(seed));
                assert_eq!(a, b);
                assert_eq!(a.kind(), kind);
                let p = a.place_arc_m(&course);
                assert!((0.0..course.perimeter_m()).contains(&p));
                match a {
                    FaultPlan::Paper { duration_s, .. } => {
                        assert!((0.5..3.0).contains(&duration_s))
                    }
                    FaultPlan::Gap { length_m, .. } => assert!((0.3..1.0).contains(&length_m)),
                    FaultPlan::Kidnap {
                        lateral_m,
                        heading_deg,
                        ..
                    } => {
                        assert!((0.2..0.8).contains(&lateral_m.abs()));
                        assert!((30.0..120.0).contains(&heading_deg.abs()));
                    }
                    FaultPlan::Obstacle {
                        ahead_m,
                        stay_s,
                        size_m,
                        ..
                    } => {
                        assert!((1.0..1.8).contains(&ahead_m));
                        assert!((2.0..6.0).contains(&stay_s));
                        assert!((0.2..0.3).contains(&size_m));
                    }
                    FaultPlan::None => unreachable!(),
                }
            }
        }
    }
}
