//! Pose integration: camera motion chained into the camera pose, and the robot's
//! SE(2) pose on the floor through the camera mount.

pub mod integration;
