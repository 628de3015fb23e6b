//! Renders `N` frames (default 20) of a built-in scene, for instruction counts of the
//! renderer's steady state:
//!
//! valgrind --tool=callgrind target/release/examples/render_frames office 20
//!
//! The worlds are the bench's (`office`: oval course; `factory`: arrows course in the
//! factory hall), from the same pose. Comparing runs with two frame counts gives the
//! per-frame count (scene building and the first frame are common to both).

use hansel_core::{CameraMount, Intrinsics, RgbdFrame, Stamp};
use hansel_sim::builtin;
use hansel_sim::render::{Renderer, SensorModel, View};

fn main() {
    let mut args = std::env::args().skip(1);
    let world = args.next().unwrap_or_else(|| "office".into());
    let n: i64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(20);
    let (course, world) = match world.as_str() {
        "factory" | "factory_hall" => ("arrows", "factory_hall"),
        _ => ("oval", "office"),
    };
    let scene = builtin::scene(course, world).expect("built-in scene");
    let robot = scene.course.pose_at_arc(1.0);
    let cam = CameraMount::protocol().camera_pose(&robot);
    let sensor = SensorModel::protocol();
    let mut renderer = Renderer::new(Intrinsics::paper());
    let mut frame = RgbdFrame::default();
    let mut sum = 0u64;
    for k in 0..=n {
        let view = View {
            camera: &cam,
            stamp: Stamp::from_millis(50 * k),
            show_line: true,
            gap_arc_m: None,
            dynamic: &[],
            sensor: &sensor,
            noise_seed: 1,
        };
        renderer.render(&scene, &view, &mut frame);
        sum += frame.rgb.iter().map(|&b| b as u64).sum::<u64>();
    }
    println!("{course}/{world}: {n} frames, byte sum {sum}");
}
