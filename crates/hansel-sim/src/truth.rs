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
            arc_m: near.arc_m,
            progress_m: progress,
            collision: false,
        }
    }

    /// Heading error against the line taken without its direction of travel, radians
    /// in [0, pi/2]: a robot facing back along the line still sees the line.
    pub fn axis_error_rad(&self) -> f64 {
        let e = self.heading_error_rad.abs();
        e.min(std::f64::consts::PI - e)
    }

    /// True when the robot faces against the course's direction of travel.
    pub fn reversed(&self) -> bool {
        self.heading_error_rad.abs() > std::f64::consts::FRAC_PI_2
    }

    /// PROTOCOL.md section 5: a confirmation counts when the optical axis meets the
    /// floor within 0.6 m of the line, the robot is within 0.25 m of it and its heading
    /// is within 60 deg of the line's direction. The line's direction is taken either
    /// way (a confirmation facing back along the line is a true sighting of the line);
    /// [`GroundTruth::reversed`] tells such cases apart for the report.
    pub fn agrees_with_reacquisition(&self) -> bool {
        self.axis_point_to_line_m <= 0.6
            && self.robot_to_line_m <= 0.25
            && self.axis_error_rad() <= 60f64.to_radians()
    }
}
