//! The wheels' gain difference learned from the line (`dead_reckoning.calibrate_from_line`)
//! in the closed loop on the simulator: following the oval on the factory hall's bare
//! floor, where the VO tracks little and the pose is mostly the wheels', the estimate
//! comes within a percent of the simulated robot's own gain difference, and the
//! controller's heading drifts less than without it.

use std::sync::Arc;

use hansel_control::{ControlParams, Controller};
use hansel_core::pose::wrap_angle;
use hansel_core::{CameraMount, Intrinsics, RgbdFrame};
use hansel_sim::{builtin, EpisodeConfig, FaultKind, Simulation};

/// Follows for `seconds` with the tuned profile, calibration on or off; returns the
/// robot's true gain difference, the estimate, and the controller's heading error
/// against ground truth at the end (radians).
fn follow(seed: u64, calibrate: bool, seconds: f64) -> (f64, f64, f64) {
    let scene = Arc::new(builtin::scene("oval", "factory_hall").expect("built-in scene"));
    let mut sim = Simulation::new(scene, EpisodeConfig::new(seed, FaultKind::None)).unwrap();
    let mut p = ControlParams::load("tuned").unwrap();
    p.dead_reckoning.calibrate_from_line = calibrate;
    let mut ctl = Controller::new(Intrinsics::paper(), CameraMount::protocol(), p).unwrap();
    let start = sim.truth().robot;
    let mut frame = RgbdFrame::default();
    for _ in 0..(seconds / 0.05) as usize {
        sim.render(&mut frame);
        let out = ctl.tick(&frame);
        sim.step(out.command);
    }
    let g = sim.robot().gains;
    let truth_turn = wrap_angle(sim.truth().robot.theta - start.theta);
    let err = wrap_angle(ctl.pose().theta - truth_turn);
    (g[1] - g[0], ctl.wheel_gain_difference(), err)
}

#[test]
fn following_the_line_learns_the_wheels_gain_difference() {
    // The first episode seed whose wheels differ by at least 3 %.
    let seed = (1..200)
        .find(|&s| {
            let sim = Simulation::new(
                Arc::new(builtin::scene("oval", "factory_hall").unwrap()),
                EpisodeConfig::new(s, FaultKind::None),
            )
            .unwrap();
            let g = sim.robot().gains;
            (g[1] - g[0]).abs() >= 0.03
        })
        .expect("a seed with a 3 % gain difference");
    let (truth, learned, err_on) = follow(seed, true, 30.0);
    let (_, none, err_off) = follow(seed, false, 30.0);
    eprintln!(
        "seed {seed}: gain difference {truth:.4}, learned {learned:.4}; heading error {:.1} deg with, {:.1} without",
        err_on.to_degrees(),
        err_off.to_degrees()
    );
    assert_eq!(none, 0.0);
    assert!((learned - truth).abs() < 0.01, "{learned} vs {truth}");
    assert!(err_on.abs() < 0.5 * err_off.abs(), "{err_on} vs {err_off}");
}
