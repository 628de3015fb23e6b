//! The steady state of the whole `Controller::tick` allocates nothing in its hot
//! buffers. A counting global allocator (this test binary's own; the binary holds this
//! one test, so no other thread allocates meanwhile) counts every `alloc`,
//! `alloc_zeroed` and `realloc` while armed, and a [`StageProbe`] attributes the count
//! to the stage of the tick that made it.
//!
//! Frames come from the simulator (always available): the oval in the office, driven
//! by the ground-truth follower, rendered before counting, 20 Hz stamps.
//!
//! Asserted after a warm-up: every stage (monitor, hsv+masks, floor model,
//! components, obstacles, VO, and Plan: decision layer, actuation) makes zero
//! allocations on every tick that emits no event (an event is a `Vec` push by design;
//! none is expected here, and the test checks that the plain following ticks are the
//! ones counted). The VO's minimal solvers (five-point and AP3P) write into buffers on
//! the stack.

use std::sync::Arc;

use hansel_control::{Behaviour, ControlParams, Controller, StageProbe, TickStage};
use hansel_core::CameraMount;
use hansel_core::{Intrinsics, RgbdFrame, Stamp};
use hansel_sim::follower::PurePursuit;
use hansel_sim::{builtin, EpisodeConfig, FaultKind, Simulation};
use hansel_test_support::alloc::{allocations_so_far, count_allocations};

const STAGES: usize = 7;

fn index(s: TickStage) -> usize {
    match s {
        TickStage::Monitor => 0,
        TickStage::HsvMasks => 1,
        TickStage::FloorModel => 2,
        TickStage::Components => 3,
        TickStage::Obstacles => 4,
        TickStage::Odometry => 5,
        TickStage::Plan => 6,
    }
}

/// Allocations per stage: the counter's value when each stage ends, minus the last.
struct AllocProbe {
    last: usize,
    per_stage: [usize; STAGES],
}

impl StageProbe for AllocProbe {
    fn stage_done(&mut self, stage: TickStage) {
        let now = allocations_so_far();
        self.per_stage[index(stage)] += now - self.last;
        self.last = now;
    }
}

#[test]
fn steady_state_ticks_allocate_only_in_the_vo_solver() {
    let scene = Arc::new(builtin::scene("oval", "office").expect("built-in scene"));
    let mut sim =
        Simulation::new(scene.clone(), EpisodeConfig::new(3, FaultKind::None)).expect("episode");
    let pp = PurePursuit::default();
    let mut frames = vec![];
    for _ in 0..70 {
        let mut f = RgbdFrame::blank(640, 480);
        sim.render(&mut f);
        frames.push(f);
        let cmd = pp.command(&scene.course, &sim.robot().pose, &sim.config().robot);
        sim.step(cmd);
    }
    for (i, f) in frames.iter_mut().enumerate() {
        f.stamp = Stamp::from_secs(0.05 * (i + 1) as f64);
    }
    let params = ControlParams::load("tuned").expect("tuned profile");
    let mut ctl =
        Controller::new(Intrinsics::paper(), CameraMount::default(), params).expect("controller");
    // Warm-up: the floor model's 20 frames, and every buffer at its working size.
    let warm = 30;
    for f in &frames[..warm] {
        ctl.tick(f);
    }
    let mut totals = [0usize; STAGES];
    let mut counted = 0usize;
    for f in &frames[warm..] {
        let mut probe = AllocProbe {
            last: 0,
            per_stage: [0; STAGES],
        };
        let (out, _) = count_allocations(|| ctl.tick_probed(f, &mut probe));
        // The output (its event Vec, empty here) is dropped outside the counted region.
        assert!(
            out.events.is_empty(),
            "plain following emits no event: {out:?}"
        );
        assert_eq!(out.behaviour, Behaviour::Follow, "{out:?}");
        counted += 1;
        for (t, n) in totals.iter_mut().zip(probe.per_stage) {
            *t += n;
        }
        assert_eq!(
            probe.per_stage, [0; STAGES],
            "allocations per stage [monitor, hsv, floor, components, obstacles, vo, plan]"
        );
    }
    eprintln!(
        "{counted} steady-state ticks; allocations per stage [monitor, hsv, floor, components, obstacles, vo, plan]: {totals:?}"
    );
}
