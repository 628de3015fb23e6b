//! A simulated episode as a rosbag2 MCAP recording, one [`Recorder::tick`] per control
//! tick, on the topics a robot running `hansel ros2` would have:
//!
//! | topic | type | what |
//! |---|---|---|
//! | `/camera/color/image_raw` | sensor_msgs/Image `rgb8` | the frame's colour |
//! | `/camera/depth/image_raw` | sensor_msgs/Image `32FC1` | its depth, metres (exact) |
//! | `/camera/color/camera_info` | sensor_msgs/CameraInfo | the intrinsics |
//! | `/cmd_vel` | geometry_msgs/Twist | the tick's wheel command |
//! | `/hansel/events` | std_msgs/String | each event as JSON |
//! | `/odom` | nav_msgs/Odometry | the controller's pose, world frame, child `base_link_estimate` |
//! | `/ground_truth` | nav_msgs/Odometry | the true pose, world frame, child `base_link` |
//! | `/tf` | tf2_msgs/TFMessage | `world -> base_link` (truth), `world -> base_link_estimate` |
//! | `/tf_static` | tf2_msgs/TFMessage | `base_link -> camera_color_optical_frame` (the mount), once |
//!
//! Every message is logged at the frame's stamp.

use std::path::Path;

use hansel_core::nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use hansel_core::{CameraMount, Intrinsics, Pose2, RgbdFrame, WheelCommand};
use serde::Serialize;

use crate::cdr::{
    CameraInfo, Header, Image, Odometry, Point, Pose, PoseWithCovariance, Quaternion, StringMsg,
    TfMessage, Transform, TransformStamped, TwistWithCovariance, Vector3,
};
use crate::error::Result;
use crate::mcap::{BagWriter, CAMERA_FRAME};
use crate::twist::WheelGeometry;
use crate::Topics;

pub const WORLD_FRAME: &str = "world";
pub const BASE_FRAME: &str = "base_link";
pub const ESTIMATE_FRAME: &str = "base_link_estimate";
pub const ODOM_TOPIC: &str = "/odom";
pub const GROUND_TRUTH_TOPIC: &str = "/ground_truth";
pub const TF_TOPIC: &str = "/tf";
pub const TF_STATIC_TOPIC: &str = "/tf_static";

/// Writes an episode as a bag.
pub struct Recorder {
    bag: BagWriter,
    topics: Topics,
    wheels: WheelGeometry,
    camera_in_base: Transform,
    ticks: u64,
}

impl Recorder {
    pub fn create(path: &Path, wheels: WheelGeometry, mount: &CameraMount) -> Result<Recorder> {
        let topics = Topics::default();
        let mut bag = BagWriter::create(path)?;
        // Every channel up front: a topic without messages (no events yet) is still in
        // the bag, as `ros2 bag record` keeps every topic it subscribed to.
        bag.add_channel::<Image>(&topics.color)?;
        bag.add_channel::<Image>(&topics.depth)?;
        bag.add_channel::<CameraInfo>(&topics.info)?;
        bag.add_channel::<crate::cdr::Twist>(&topics.cmd_vel)?;
        bag.add_channel::<StringMsg>(&topics.events)?;
        bag.add_channel::<Odometry>(ODOM_TOPIC)?;
        bag.add_channel::<Odometry>(GROUND_TRUTH_TOPIC)?;
        bag.add_channel::<TfMessage>(TF_TOPIC)?;
        bag.add_channel::<TfMessage>(TF_STATIC_TOPIC)?;
        Ok(Recorder {
            bag,
            topics,
            wheels,
            camera_in_base: camera_in_base(mount),
            ticks: 0,
        })
    }

    /// Records one tick: the frame the controller saw, the camera, the command it
    /// sent, its pose and the true pose (world frame) when the frame was taken, and
    /// the tick's events.
    pub fn tick<E: Serialize>(
        &mut self,
        frame: &RgbdFrame,
        camera: &Intrinsics,
        command: &WheelCommand,
        pose: &Pose2,
        truth: &Pose2,
        events: &[E],
    ) -> Result<()> {
        let t = frame.stamp;
        let cam = |s| Header::new(s, CAMERA_FRAME);
        let tp = self.topics.clone();
        if self.ticks == 0 {
            let tf = TfMessage {
                transforms: vec![TransformStamped {
                    header: Header::new(t, BASE_FRAME),
                    child_frame_id: CAMERA_FRAME.into(),
                    transform: self.camera_in_base,
                }],
            };
            self.bag.write(TF_STATIC_TOPIC, &tf, t)?;
        }
        self.ticks += 1;
        let (w, h) = (frame.width, frame.height);
        let colour = Image {
            header: cam(t),
            height: h,
            width: w,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 3 * w,
            data: frame.rgb.clone(),
        };
        self.bag.write(&tp.color, &colour, t)?;
        let depth = Image {
            header: cam(t),
            height: h,
            width: w,
            encoding: "32FC1".into(),
            is_bigendian: 0,
            step: 4 * w,
            data: frame.depth_m.iter().flat_map(|z| z.to_le_bytes()).collect(),
        };
        self.bag.write(&tp.depth, &depth, t)?;
        self.bag
            .write(&tp.info, &CameraInfo::pinhole(cam(t), camera), t)?;
        let twist = self.wheels.twist(command);
        self.bag.write(&tp.cmd_vel, &twist, t)?;
        for e in events {
            if let Ok(data) = serde_json::to_string(e) {
                self.bag.write(&tp.events, &StringMsg { data }, t)?;
            }
        }
        let odom = |child: &str, p: &Pose2, twist| Odometry {
            header: Header::new(t, WORLD_FRAME),
            child_frame_id: child.into(),
            pose: PoseWithCovariance {
                pose: pose_of(p),
                covariance: [0.0; 36],
            },
            twist: TwistWithCovariance {
                twist,
                covariance: [0.0; 36],
            },
        };
        // The estimate's twist is what was commanded; the truth's is not known here.
        self.bag
            .write(ODOM_TOPIC, &odom(ESTIMATE_FRAME, pose, twist), t)?;
        self.bag.write(
            GROUND_TRUTH_TOPIC,
            &odom(BASE_FRAME, truth, Default::default()),
            t,
        )?;
        let tf = |child: &str, p: &Pose2| TransformStamped {
            header: Header::new(t, WORLD_FRAME),
            child_frame_id: child.into(),
            transform: Transform {
                translation: Vector3 {
                    x: p.x,
                    y: p.y,
                    z: 0.0,
                },
                rotation: Quaternion::from_yaw(p.theta),
            },
        };
        let tfm = TfMessage {
            transforms: vec![tf(BASE_FRAME, truth), tf(ESTIMATE_FRAME, pose)],
        };
        self.bag.write(TF_TOPIC, &tfm, t)
    }

    /// Ticks recorded so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Writes the bag's summary and closes it.
    pub fn finish(self) -> Result<()> {
        self.bag.finish()
    }
}

fn pose_of(p: &Pose2) -> Pose {
    Pose {
        position: Point {
            x: p.x,
            y: p.y,
            z: 0.0,
        },
        orientation: Quaternion::from_yaw(p.theta),
    }
}

/// The optical frame (x right, y down, z along the axis) in the robot's (x forward,
/// y left, z up, on the floor below the axle's middle), for the mount.
pub fn camera_in_base(m: &CameraMount) -> Transform {
    // Columns: the optical axes in the base frame of a level camera ...
    let level = Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
    // ... pitched down about the base's y axis.
    let pitch = Rotation3::from_axis_angle(
        &hansel_core::nalgebra::Vector3::y_axis(),
        m.pitch_down_deg.to_radians(),
    );
    let r = pitch * Rotation3::from_matrix_unchecked(level);
    let q = UnitQuaternion::from_rotation_matrix(&r);
    Transform {
        translation: Vector3 {
            x: m.forward_m,
            y: 0.0,
            z: m.height_m,
        },
        rotation: Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hansel_core::nalgebra::Vector3 as V;

    #[test]
    fn the_optical_axis_looks_ahead_and_down() {
        let m = CameraMount::protocol();
        let t = camera_in_base(&m);
        let q = UnitQuaternion::from_quaternion(hansel_core::nalgebra::Quaternion::new(
            t.rotation.w,
            t.rotation.x,
            t.rotation.y,
            t.rotation.z,
        ));
        let z = q * V::z();
        let p = m.pitch_down_deg.to_radians();
        assert!((z - V::new(p.cos(), 0.0, -p.sin())).norm() < 1e-12, "{z}");
        // Image x (right) is the robot's -y.
        assert!((q * V::x() - V::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        assert_eq!(
            (t.translation.x, t.translation.z),
            (m.forward_m, m.height_m)
        );
    }
}
