//! The confirmation at a corner ahead (`confirm_corner_ahead`), on frames the simulator
//! renders: standing on the incoming segment 0.3-0.4 m before a 60 deg corner and facing
//! it, the near blob holds both arms, whose cut of the centroid row reads as a line
//! far off the heading; the corner cue passes it. Standing across a straight, or
//! where the line runs on into the far field, it does not.

use std::sync::Arc;

use hansel_control::{ControlParams, CueBuilder};
use hansel_core::{CameraMount, Intrinsics, Pose2, RgbdFrame, WheelCommand};
use hansel_perception::{LineSource, ObstacleReport, Perception, TrackerMode};
use hansel_sim::{builtin, Course, EpisodeConfig, FaultKind, Scene, Simulation};

/// An equilateral triangle (three 60 deg corners) of a 5 cm yellow line.
const COURSE: &str = r#"
name = "corner"
smooth = false
line_width_m = 0.05
line_rgb = [230, 200, 30]
points = [[0.0, 0.0], [2.0, 0.0], [1.0, 1.732]]
"#;

/// Frames of the course standing at `pose`.
fn sim_at(pose: Pose2) -> Simulation {
    let course = Course::from_toml("corner.toml", COURSE).unwrap();
    let scene = Arc::new(Scene::new(course, builtin::world("office").unwrap()).unwrap());
    let mut cfg = EpisodeConfig::new(1, FaultKind::None);
    cfg.start = Some(pose);
    Simulation::new(scene, cfg).unwrap()
}

/// The line cue of the last of four frames at `pose`, seen in recovery mode, after six
/// frames following on the first segment 1 m before the corner (the floor model warms
/// and h* is learned there).
fn cue_at(pose: Pose2, corner: bool) -> hansel_control::LineCue {
    let mut p = ControlParams::load("tuned").expect("the tuned profile");
    p.recovery.confirm_corner_ahead = corner;
    cue_with(pose, &p)
}

/// `cue_at` with the profile `p`.
fn cue_with(pose: Pose2, p: &ControlParams) -> hansel_control::LineCue {
    let (k, mount) = (Intrinsics::paper(), CameraMount::protocol());
    let p = p.clone().for_camera(&k);
    let mut per = Perception::new(p.perception.clone(), &k, &mount).unwrap();
    let mut cues = CueBuilder::new(&k, &mount, &p);
    let mut report = ObstacleReport::new();
    let mut frame = RgbdFrame::default();
    let mut last = None;
    for (pose, n, mode, following) in [
        (ALONG, 6, TrackerMode::Normal, true),
        (pose, 4, TrackerMode::Recovery, false),
    ] {
        let mut sim = sim_at(pose);
        for _ in 0..n {
            sim.render(&mut frame);
            sim.step(WheelCommand::STOP);
            let obs = per.process(&frame, mode, None, &mut report).unwrap();
            last = Some(cues.line(&obs, following));
        }
    }
    last.unwrap()
}

/// On the first segment, 1 m before the corner, facing it.
const ALONG: Pose2 = Pose2 {
    x: 1.0,
    y: 0.0,
    theta: 0.0,
};

#[test]
fn a_corner_just_ahead_passes_the_corner_cue_where_the_alignment_test_refuses_it() {
    // From 0.3 m (nearer, the blob is too small to confirm: the corner pivot's case)
    // to where the apex nears the near field's top row.
    for d in [0.3, 0.35, 0.4] {
        let c = cue_at(Pose2::new(2.0 - d, 0.0, 0.0), true);
        assert!(c.exit.is_some(), "{d} m: {c:?}");
        assert!(
            !c.confirming,
            "{d} m: the two arms read as one line along the heading"
        );
        assert!(c.confirming_corner, "{d} m: {c:?}");
    }
    let before = Pose2::new(2.0 - 0.4, 0.0, 0.0);
    // The option off: no corner cue.
    assert!(!cue_at(before, false).confirming_corner);
}

#[test]
fn across_a_straight_or_along_one_the_corner_cue_stays_off() {
    // Across the first segment, mid-way, 0.25-0.35 m before it: the blob leaves the
    // image by both sides.
    for y in [-0.25, -0.3, -0.35] {
        let c = cue_at(Pose2::new(1.0, y, std::f64::consts::FRAC_PI_2), true);
        assert_eq!(c.source, LineSource::Near, "{y}: {c:?}");
        assert!(!c.confirming && !c.confirming_corner, "{y}: {c:?}");
    }
    // Along it, 0.5 m and more before the corner: the line runs on into the far field,
    // and the alignment test alone judges it.
    for d in [0.5, 0.7, 1.0] {
        let c = cue_at(Pose2::new(2.0 - d, 0.0, 0.0), true);
        assert!(c.confirming && !c.confirming_corner, "{d} m: {c:?}");
    }
}

#[test]
fn the_incoming_arm_is_in_view_at_a_corner_ahead_and_not_where_a_line_crosses_obliquely() {
    for d in [0.3, 0.35, 0.4] {
        let c = cue_at(Pose2::new(2.0 - d, 0.0, 0.0), true);
        assert!(c.incoming_in_view, "{d} m: {c:?}");
    }
    // 0.2 m outside the second segment's middle, facing it 80 deg off its direction
    // (120 deg): as a forward search that drove on past a corner hidden in a worn
    // stretch sees the outgoing arm: the corner cue passes it (the blob runs from the
    // bottom row out by one side), the incoming test does not.
    let (mid, dir) = ([1.5, 0.866], 120.0_f64.to_radians());
    let out = dir - std::f64::consts::FRAC_PI_2;
    for (offset, angle) in [(0.2, 80.0), (0.2, 70.0)] {
        let pose = Pose2::new(
            mid[0] + offset * out.cos(),
            mid[1] + offset * out.sin(),
            dir + f64::to_radians(angle),
        );
        let c = cue_at(pose, true);
        assert_eq!(c.source, LineSource::Near, "{offset} {angle}: {c:?}");
        assert!(
            c.confirming_corner && !c.incoming_in_view,
            "{offset} {angle}: {c:?}"
        );
    }
}

#[test]
fn a_line_whose_painted_stretch_begins_ahead_is_approached_not_confirmed() {
    // On the first segment's extension beyond the corner at (2, 0), facing back along
    // it: the paint begins at the corner, ahead of the nearest floor the camera sees
    // (as beyond a worn stretch). Its fit passes under the robot; the paint does not.
    let mut p = ControlParams::load("tuned").unwrap();
    p.recovery.approach_max_m = 1.0;
    for d in [0.35, 0.45] {
        let c = cue_with(Pose2::new(2.0 + d, 0.0, std::f64::consts::PI), &p);
        assert_eq!(c.source, LineSource::Near, "{d} m: {c:?}");
        assert!(!c.confirming, "{d} m: {c:?}");
        let [x, _] = c.approach.unwrap_or_else(|| panic!("{d} m: {c:?}"));
        assert!(x > d - 0.05, "{d} m: drives to the paint, {x:.2} m ahead");
    }
    // On the segment itself, 1 m before the corner: confirmed, nothing to approach.
    let c = cue_with(ALONG, &p);
    assert!(c.confirming && c.approach.is_none(), "{c:?}");
}
