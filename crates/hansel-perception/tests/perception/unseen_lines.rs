//! Lines and objects the built-in courses do not have (PROTOCOL.md section 7): a line
//! wider than the profile says, and an object of the line's own colour beside the
//! robot's path. Ground truth is the simulator's: the robot is driven along the line by
//! the simulator's follower, and the object's place is known.

use std::sync::Arc;

use hansel_core::{CameraMount, Intrinsics, RgbdFrame};
use hansel_perception::{LineSource, ObstacleReport, Perception, PerceptionParams, TrackerMode};
use hansel_sim::follower::PurePursuit;
use hansel_sim::scene::{Origin, Prim};
use hansel_sim::{
    builtin, EpisodeConfig, FaultKind, Renderer, Scene, SensorModel, Simulation, View,
};

const W: u32 = 640;
const H: u32 = 480;

/// The oval in the office with its line painted `width_m` wide, the robot on the line
/// at the start of a straight (where the heading holds for the next metre).
fn simulation(width_m: f64) -> (Arc<Scene>, Simulation) {
    let mut course = builtin::course("oval").expect("built-in course");
    course.line_width_m = width_m;
    let scene =
        Arc::new(Scene::new(course, builtin::world("office").expect("world")).expect("scene"));
    let c = &scene.course;
    let straight = (0..100)
        .map(|i| 0.1 * i as f64)
        .find(|&a| {
            let d = c.pose_at_arc(a + 1.0).theta - c.pose_at_arc(a).theta;
            hansel_core::pose::wrap_angle(d).abs() < 1e-3
        })
        .expect("the oval has straights");
    let mut cfg = EpisodeConfig::new(11, FaultKind::None);
    cfg.start = Some(c.pose_at_arc(straight));
    let sim = Simulation::new(scene.clone(), cfg).expect("episode");
    (scene, sim)
}

fn perception(p: PerceptionParams) -> Perception {
    Perception::new(p, &Intrinsics::paper(), &CameraMount::protocol()).expect("parameters")
}

#[test]
fn a_line_wider_than_the_profile_says_is_measured_and_confirms_along_the_heading() {
    let learn = PerceptionParams {
        learn_line_width: true,
        ..PerceptionParams::default()
    };
    let (scene, mut sim) = simulation(0.075);
    let (mut fixed, mut learning) = (perception(PerceptionParams::default()), perception(learn));
    let pp = PurePursuit::default();
    let mut frame = RgbdFrame::blank(W, H);
    let mut report = ObstacleReport::new();
    let (mut fixed_angles, mut learnt_angles) = (vec![], vec![]);
    for step in 0..40 {
        sim.render(&mut frame);
        let a = fixed
            .process(&frame, TrackerMode::Normal, None, &mut report)
            .unwrap();
        let b = learning
            .process(&frame, TrackerMode::Normal, None, &mut report)
            .unwrap();
        assert_eq!(b.source, LineSource::Near, "step {step}");
        if step >= 30 {
            fixed_angles.extend(a.near_line.and_then(|n| n.angle_deg));
            learnt_angles.extend(b.near_line.and_then(|n| n.angle_deg));
        }
        sim.step(pp.command(&scene.course, &sim.robot().pose, &sim.config().robot));
    }
    let width = learning.tracker.line_width_m();
    eprintln!("learnt width {width:.4} m; angles read with 5 cm {fixed_angles:?}, learnt {learnt_angles:?}");
    assert!((width - 0.075).abs() < 0.008, "learnt width {width}");
    assert_eq!(fixed.tracker.line_width_m(), 0.05);
    // The robot drives along the line: the learnt width reads it along the heading,
    // the profile's 5 cm reads it more than 40 deg off (the confirmation's 45 deg test
    // then refuses it at every heading).
    assert_eq!(learnt_angles.len(), 10);
    assert!(learnt_angles.iter().all(|&a| a < 20.0), "{learnt_angles:?}");
    assert!(fixed_angles.iter().all(|&a| a > 40.0), "{fixed_angles:?}");
}

#[test]
fn the_foot_of_a_cone_of_the_line_colour_is_not_taken_for_the_line() {
    let (scene, mut sim) = simulation(0.05);
    let pp = PurePursuit::default();
    let mut frame = RgbdFrame::blank(W, H);
    let mut report = ObstacleReport::new();
    let paper = PerceptionParams::default();
    let feet = PerceptionParams {
        remove_object_feet: true,
        ..PerceptionParams::default()
    };
    let (mut plain, mut rejecting) = (perception(paper), perception(feet));
    // Warm the floor model and h* on the line.
    for _ in 0..25 {
        sim.render(&mut frame);
        plain
            .process(&frame, TrackerMode::Normal, None, &mut report)
            .unwrap();
        rejecting
            .process(&frame, TrackerMode::Normal, None, &mut report)
            .unwrap();
        sim.step(pp.command(&scene.course, &sim.robot().pose, &sim.config().robot));
    }
    // A cone of the line's colour 0.45 m ahead and 0.16 m to the left (its base's edge
    // 6 cm beside the line), seen with the line and with the line hidden.
    let r = sim.robot().pose;
    let (s, c) = r.theta.sin_cos();
    let at = [r.x + 0.45 * c - 0.16 * s, r.y + 0.45 * s + 0.16 * c];
    let cone = [Prim::cone(
        at,
        0.1,
        0.25,
        scene.course.line_rgb,
        Origin::Dynamic,
    )];
    let cam = sim.camera_pose();
    let sensor = SensorModel::protocol();
    let mut renderer = Renderer::new(Intrinsics::paper());
    let mut view = View {
        camera: &cam,
        stamp: sim.time(),
        show_line: false,
        gap_arc_m: None,
        dynamic: &cone,
        sensor: &sensor,
        noise_seed: 3,
    };
    let left_of_centre = |o: &hansel_perception::LineObservation| {
        o.near.is_some_and(|b| b.centroid_px[0] < 0.4 * W as f64)
    };
    for k in 0..3 {
        view.noise_seed = k;
        renderer.render(&scene, &view, &mut frame);
        let a = plain
            .process(&frame, TrackerMode::Normal, None, &mut report)
            .unwrap();
        let b = rejecting
            .process(&frame, TrackerMode::Normal, None, &mut report)
            .unwrap();
        // The paper's gate keeps the cone's foot and takes it for the line, left of
        // the image centre where the cone stands.
        assert_eq!(a.source, LineSource::Near, "frame {k}: {:?}", a.near);
        assert!(left_of_centre(&a), "frame {k}: {:?}", a.near);
        // The foot test passes it over: no near line.
        assert_ne!(b.source, LineSource::Near, "frame {k}: {:?}", b.near);
    }
    // With the line shown beside the cone, the line is the near blob.
    view.show_line = true;
    renderer.render(&scene, &view, &mut frame);
    let b = rejecting
        .process(&frame, TrackerMode::Normal, None, &mut report)
        .unwrap();
    assert_eq!(b.source, LineSource::Near);
    let lateral = b
        .near_line
        .and_then(|n| n.floor)
        .map(|f| f.lateral_m)
        .unwrap();
    assert!(
        lateral.abs() < 0.03,
        "the line's floor fit {lateral} m beside the robot"
    );
}
