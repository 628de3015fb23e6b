//! Relocalisation against the keyframe map (relocalise.rs) on simulated frames: the
//! keyframes of a drive along the oval in the office, each with its true pose, then a
//! frame rendered near one of them, moved and turned; the pose found must be the true
//! one. Also what it cannot do: a view that overlaps no keyframe finds nothing.

use std::sync::Arc;

use hansel_core::pose::wrap_angle;
use hansel_core::{Intrinsics, Pose2, RgbdFrame};
use hansel_odometry::{CameraMount, KeyframeMap, RelocParams, VisualOdometry, VoParams};
use hansel_sim::follower::PurePursuit;
use hansel_sim::{builtin, EpisodeConfig, FaultKind, Simulation};

fn vo() -> VisualOdometry {
    VisualOdometry::new(
        Intrinsics::paper(),
        CameraMount::default(),
        VoParams::rgbd(),
    )
    .expect("valid VO")
}

fn params() -> RelocParams {
    RelocParams {
        enabled: true,
        ..RelocParams::default()
    }
}

/// Keyframes of 3 m driven along the oval in the office, at their true poses.
fn map() -> KeyframeMap {
    let scene = Arc::new(builtin::scene("oval", "office").unwrap());
    let mut sim = Simulation::new(scene.clone(), EpisodeConfig::new(5, FaultKind::None)).unwrap();
    let follower = PurePursuit {
        speed_mps: 0.2,
        ..PurePursuit::default()
    };
    let mut map = KeyframeMap::new(params(), CameraMount::default(), 617.0, 1);
    let mut vo = vo();
    let mut frame = RgbdFrame::default();
    while sim.truth().progress_m < 3.0 {
        sim.render(&mut frame);
        vo.step(&frame).unwrap();
        map.offer(sim.robot().pose, vo.last_frame());
        let cmd = follower.command(&scene.course, &sim.robot().pose, &sim.config().robot);
        sim.step(cmd);
    }
    map
}

/// The features of one frame rendered at `pose` (world), in a fresh VO.
fn view_at(pose: Pose2) -> VisualOdometry {
    let scene = Arc::new(builtin::scene("oval", "office").unwrap());
    let mut cfg = EpisodeConfig::new(5, FaultKind::None);
    cfg.start = Some(pose);
    let mut sim = Simulation::new(scene, cfg).unwrap();
    let mut frame = RgbdFrame::default();
    sim.render(&mut frame);
    let mut vo = vo();
    vo.step(&frame).unwrap();
    vo
}

/// Relocalises, trying every keyframe once at most.
fn relocalise(map: &mut KeyframeMap, vo: &VisualOdometry) -> Option<Pose2> {
    let n = map.len().div_ceil(map.params().tries_per_tick);
    (0..n).find_map(|_| map.relocalise(vo.last_frame()).map(|r| r.robot))
}

#[test]
fn a_view_near_a_keyframe_is_relocalised_to_its_true_pose() {
    let mut map = map();
    // 3 m at one keyframe per 0.25 m (or 20 deg), bounded memory.
    assert!((12..=20).contains(&map.len()), "{} keyframes", map.len());
    assert!(
        map.memory_bytes() < 20 * 400 * 44,
        "{} bytes",
        map.memory_bytes()
    );
    let kfs: Vec<Pose2> = map.keyframes().map(|k| k.robot).collect();
    let mut found = 0;
    for (i, kf) in kfs.iter().enumerate().step_by(3) {
        // 8 cm to the side and 12 deg round from where the keyframe was taken.
        let at = kf.compose(&Pose2::new(0.0, 0.08, 12f64.to_radians()));
        let Some(p) = relocalise(&mut map, &view_at(at)) else {
            continue;
        };
        found += 1;
        let (d, dth) = (
            p.distance_to(&at),
            wrap_angle(p.theta - at.theta).to_degrees(),
        );
        println!("keyframe {i}: found {d:.3} m, {dth:.2} deg off");
        assert!(
            d < 0.03 && dth.abs() < 1.5,
            "keyframe {i}: {d:.3} m, {dth:.2} deg off"
        );
    }
    let tried = kfs.len().div_ceil(3);
    println!("{found} of {tried} views found, {} keyframes", kfs.len());
    assert!(found * 4 >= tried * 3, "{found} of {tried} found");
}

#[test]
fn a_view_that_overlaps_no_keyframe_finds_nothing() {
    let mut map = map();
    let first = map.keyframes().next().unwrap().robot;
    // Facing back along the line, where no keyframe looked.
    let back = first.compose(&Pose2::new(0.0, 0.0, std::f64::consts::PI));
    assert_eq!(relocalise(&mut map, &view_at(back)), None);
}

/// How far from a keyframe a view is still found: views beside every other keyframe,
/// moved sideways and turned (docs/results.md). A minute in release:
/// `cargo test --release -p hansel-odometry --test odometry relocalisation_range --
/// --ignored --nocapture`.
#[test]
#[ignore]
fn relocalisation_range() {
    let mut map = map();
    let kfs: Vec<Pose2> = map.keyframes().map(|k| k.robot).collect();
    println!("| beside, m | turned, deg | found within 5 cm |");
    println!("|---|---|---|");
    for beside_m in [0.1, 0.2, 0.3, 0.45, 0.6] {
        for turn_deg in [0.0f64, 15.0, 30.0] {
            let tried: Vec<Pose2> = kfs
                .iter()
                .step_by(2)
                .map(|kf| kf.compose(&Pose2::new(0.0, beside_m, turn_deg.to_radians())))
                .collect();
            let found = tried
                .iter()
                .filter(|at| {
                    relocalise(&mut map, &view_at(**at)).is_some_and(|p| p.distance_to(at) < 0.05)
                })
                .count();
            println!("| {beside_m} | {turn_deg} | {found} of {} |", tried.len());
        }
    }
}
