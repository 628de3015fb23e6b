//! Ground truth at every control step: what the scoring of PROTOCOL.md section 5 needs.

use hansel_core::pose::wrap_angle;
use hansel_core::{CameraMount, Pose2};
use serde::{Deserialize, Serialize};

use crate::course::Course;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// Simulated time, seconds.
    pub t_s: f64,
    pub robot: Pose2,
    /// Distance from the axle midpoint to the line's centre, metres.
    pub robot_to_line_m: f64,
    /// Distance from the optical axis's floor point to the line's centre, metres.
    pub axis_point_to_line_m: f64,
    /// Heading minus the line's direction at the nearest point, radians in (-pi, pi].
    pub heading_error_rad: f64,
    /// Heading minus the line's direction at the point nearest the optical axis's floor
    /// point, radians in (-pi, pi]. It differs from `heading_error_rad` at a sharp
    /// corner, where the robot stands on the incoming segment and looks at the
    /// outgoing one. (Absent from logs written before it existed: read as 0.)
    #[serde(default)]
    pub view_heading_error_rad: f64,
    /// Arc length of the nearest point on the line, metres in [0, perimeter).
    pub arc_m: f64,
    /// Signed distance driven along the line since the start (unwrapped), metres.
    pub progress_m: f64,
    /// True while the footprint touches an obstacle or a wall.
    pub collision: bool,
}

impl GroundTruth {
    /// Measures the robot at `robot` against `course`; `prev` carries the progress.
    pub fn measure(
        course: &Course,
        mount: &CameraMount,
        robot: Pose2,
        t_s: f64,
        prev: Option<&GroundTruth>,
    ) -> GroundTruth {
        let near = course.line.nearest([robot.x, robot.y]);
        let reach = mount.forward_m + mount.height_m / mount.pitch_down_deg.to_radians().tan();
        let (s, c) = robot.theta.sin_cos();
        let axis = [robot.x + c * reach, robot.y + s * reach];
        let axis_near = course.line.nearest(axis);
        let line_dir = near.tangent[1].atan2(near.tangent[0]);
        let view_dir = axis_near.tangent[1].atan2(axis_near.tangent[0]);
        let progress = match prev {
            None => 0.0,
            Some(p) => {
                let per = course.perimeter_m();
                let mut d = near.arc_m - p.arc_m;
                if d > per / 2.0 {
                    d -= per;
                } else if d < -per / 2.0 {
                    d += per;
                }
                p.progress_m + d
            }
        };
        GroundTruth {
            t_s,
            robot,
            robot_to_line_m: near.distance_m,
            axis_point_to_line_m: axis_near.distance_m,
            heading_error_rad: wrap_angle(robot.theta - line_dir),
            view_heading_error_rad: wrap_angle(robot.theta - view_dir),
            arc_m: near.arc_m,
            progress_m: progress,
            collision: false,
        }
    }

    /// Heading error against the line taken without its direction of travel, radians
    /// in [0, pi/2]: a robot facing back along the line still sees the line.
    pub fn axis_error_rad(&self) -> f64 {
        undirected(self.heading_error_rad)
    }

    /// [`GroundTruth::axis_error_rad`] against the line's direction where the camera
    /// looks (the point nearest the optical axis's floor point).
    pub fn view_axis_error_rad(&self) -> f64 {
        undirected(self.view_heading_error_rad)
    }

    /// True when the heading agrees with the line only where the camera looks, not
    /// at the robot: a confirmation on a sharp corner's outgoing segment.
    pub fn agrees_by_view_only(&self) -> bool {
        self.axis_error_rad() > REACQUIRE_MAX_HEADING_RAD
            && self.view_axis_error_rad() <= REACQUIRE_MAX_HEADING_RAD
    }

    /// True when the robot faces against the course's direction of travel (along the
    /// segment it looks at, when only that one agrees).
    pub fn reversed(&self) -> bool {
        let e = if self.agrees_by_view_only() {
            self.view_heading_error_rad
        } else {
            self.heading_error_rad
        };
        e.abs() > std::f64::consts::FRAC_PI_2
    }

    /// PROTOCOL.md section 5: a confirmation counts when the optical axis meets the
    /// floor within 0.6 m of the line, the robot is within 0.25 m of it and its heading
    /// is within 60 deg of the line's direction. The line's direction is taken either
    /// way (a confirmation facing back along the line is a true sighting of the line);
    /// [`GroundTruth::reversed`] tells such cases apart for the report. At a sharp
    /// corner the line has two directions: the one at the point nearest the robot and
    /// the one where the camera looks; the heading may agree with either
    /// ([`GroundTruth::agrees_by_view_only`] counts the second kind for the report).
    pub fn agrees_with_reacquisition(&self) -> bool {
        self.axis_point_to_line_m <= 0.6
            && self.robot_to_line_m <= 0.25
            && self.axis_error_rad().min(self.view_axis_error_rad()) <= REACQUIRE_MAX_HEADING_RAD
    }
}

/// PROTOCOL.md section 5: the largest heading error of a true reacquisition (60 deg).
pub const REACQUIRE_MAX_HEADING_RAD: f64 = std::f64::consts::FRAC_PI_3;

/// An angle's distance from the nearest direction of an undirected line, radians in
/// [0, pi/2].
fn undirected(e: f64) -> f64 {
    let e = e.abs();
    e.min(std::f64::consts::PI - e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin;

    fn at(x: f64, y: f64, theta_deg: f64) -> GroundTruth {
        let course = builtin::course("arrows").unwrap();
        let robot = Pose2::new(x, y, theta_deg.to_radians());
        GroundTruth::measure(&course, &CameraMount::protocol(), robot, 0.0, None)
    }

    #[test]
    fn a_corner_has_two_directions() {
        // The arrows' corner at (2.4, 0): in along +x, out along +y. On the incoming
        // segment 8 cm before the apex, facing the outgoing one.
        let t = at(2.32, 0.0, 90.0);
        assert!(t.robot_to_line_m < 0.01);
        assert!(t.axis_error_rad().to_degrees() > 85.0);
        assert!(t.view_axis_error_rad().to_degrees() < 1.0);
        assert!(t.agrees_with_reacquisition() && t.agrees_by_view_only() && !t.reversed());
        // Turned the other way there, off the course: the camera looks at bare floor
        // across the incoming segment, and neither direction agrees.
        let t = at(2.32, 0.0, -90.0);
        assert!(t.axis_point_to_line_m > 0.4 && !t.agrees_with_reacquisition());
        // Mid-segment both directions are the same.
        let t = at(1.5, 0.0, 10.0);
        assert!((t.heading_error_rad - t.view_heading_error_rad).abs() < 1e-12);
        assert!(t.agrees_with_reacquisition() && !t.agrees_by_view_only());
        // Across a segment, away from any corner: neither direction agrees.
        let t = at(1.5, 0.0, 80.0);
        assert!(
            !t.agrees_with_reacquisition() && !t.agrees_by_view_only(),
            "{t:?}"
        );
    }
}
