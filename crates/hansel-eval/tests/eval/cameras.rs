//! The controller on cameras other than the protocol's 640 x 480: its pixel-valued
//! constants are stated for that camera and carried over by the focal length, so at
//! half and at double the resolution (and at 16:9) the robot follows the oval as well.

use std::sync::Arc;

use hansel_control::events::Event;
use hansel_control::ControlParams;
use hansel_core::Intrinsics;
use hansel_eval::{Episode, EpisodeSpec, LoggedEvent};
use hansel_sim::{builtin, EpisodeConfig, FaultKind};

/// Progress along the line (m), largest robot-to-line distance (m) and line losses over
/// `seconds` of fault-free following of the oval with camera `k`.
fn follow(k: Intrinsics, seconds: f64) -> (f64, f64, usize) {
    let scene = Arc::new(builtin::scene("oval", "office").unwrap());
    let spec = EpisodeSpec {
        course: "oval".into(),
        world: "office".into(),
        profile: "tuned".into(),
        fault: FaultKind::None,
        seed: 4,
    };
    let mut cfg = EpisodeConfig::new(spec.seed, spec.fault);
    cfg.intrinsics = k;
    let params = ControlParams::load("tuned").unwrap();
    let mut ep = Episode::with_config(scene, spec, params, cfg).unwrap();
    let (mut worst, mut lost) = (0.0f64, 0);
    let mut events = Vec::new();
    for _ in 0..(seconds / 0.05) as usize {
        events.clear();
        let rec = ep.tick(&mut events);
        worst = worst.max(rec.truth.robot_to_line_m);
        lost += events
            .iter()
            .filter(|e| matches!(e, LoggedEvent::Controller(Event::LineLost { .. })))
            .count();
    }
    (ep.sim.truth().progress_m, worst, lost)
}

#[test]
fn half_and_double_resolution_cameras_follow_the_oval() {
    // The protocol's 54.8 deg camera at 320 x 240, and at 1280 x 720 (16:9: the same
    // horizontal view, less of the floor near the robot).
    let small = Intrinsics::paper().scaled(0.5);
    let wide = Intrinsics {
        width: 1280,
        height: 720,
        fx: 1234.0,
        fy: 1234.0,
        cx: 640.0,
        cy: 360.0,
    };
    for (name, k) in [("320 x 240", small), ("1280 x 720", wide)] {
        let (progress, worst, lost) = follow(k, 16.0);
        eprintln!("{name}: {progress:.2} m, worst {worst:.3} m, {lost} losses");
        // 16 s at the profile's 0.25 m/s, less the start and the curves.
        assert!(progress > 3.2, "{name}: {progress:.2} m along the line");
        assert!(worst < 0.12, "{name}: {worst:.3} m off the line");
        assert_eq!(lost, 0, "{name}: the line was lost");
    }
}
