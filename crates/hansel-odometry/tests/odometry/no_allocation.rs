//! The steady state of the VO step allocates nothing of its own. The test binary's
//! counting allocator (hansel-test-support) counts every `alloc`, `alloc_zeroed` and
//! `realloc` this thread makes while a closure runs.
//!
//! - The front end (grey, GFTT, ORB, matching) allocates nothing after a warm-up.
//! - A whole step allocates nothing, five-point or RGB-D: their minimal solvers
//!   (`essential::nister`, `ap3p`) write into buffers on the stack.

use hansel_odometry::features::gftt::Gftt;
use hansel_odometry::features::orb::OrbExtractor;
use hansel_odometry::features::GrayImage;
use hansel_odometry::matching::match_ratio;
use hansel_odometry::{CameraMount, VisualOdometry, VoParams};
use hansel_test_support::alloc::count_allocations;

#[test]
fn steady_state_steps_allocate_nothing_of_their_own() {
    let Some(seq) = hansel_test_support::shared_data::tick_sequence("test skipped") else {
        return;
    };
    let frames: Vec<_> = (0..seq.len().min(30))
        .map(|i| seq.load(i).unwrap())
        .collect();

    // Front end: nothing at all once the buffers have their size.
    let (mut g, mut gftt, mut orb) = (GrayImage::default(), Gftt::new(), OrbExtractor::new());
    let (mut corners, mut kept, mut desc, mut prev, mut m) =
        (vec![], vec![], Vec::new(), Vec::new(), vec![]);
    let mut front = |f: &hansel_core::RgbdFrame| {
        g.set_from_rgb(f.width as usize, f.height as usize, &f.rgb);
        gftt.detect(&g, 500, 0.01, 7.0, &mut corners);
        std::mem::swap(&mut prev, &mut desc);
        orb.compute(&g, &corners, &mut kept, &mut desc);
        match_ratio(&prev, &desc, 0.75, &mut m);
        m.len()
    };
    for f in &frames[..3] {
        front(f);
    }
    // Vec capacities grow to the largest frame seen: warm up on all, then count.
    for f in &frames {
        front(f);
    }
    let (_, n) = count_allocations(|| frames.iter().map(&mut front).sum::<usize>());
    assert_eq!(n, 0, "front end allocated {n} times");

    for params in [VoParams::rgbd(), VoParams::five_point()] {
        let mut vo =
            VisualOdometry::new(seq.camera.intrinsics(), CameraMount::default(), params).unwrap();
        for f in &frames {
            vo.step(f).unwrap();
        }
        vo.reset();
        vo.step(&frames[0]).unwrap();
        let (updates, n) = count_allocations(|| {
            frames[1..]
                .iter()
                .filter(|f| vo.step(f).unwrap().is_update())
                .count()
        });
        let steps = frames.len() - 1;
        let per_step = n as f64 / steps as f64;
        let method = vo.params().method;
        println!("{method:?}: {steps} steps, {updates} updates, {n} allocations ({per_step:.1} per step)");
        assert_eq!(updates, steps);
        assert_eq!(n, 0, "{method:?} steps allocated");
    }
}
