//! Criterion benchmark `render`: one 640 x 480 RGB-D frame, with sensor noise, in each
//! world, from a pose on the line (PROTOCOL.md's budget for it is 3 ms median).

use criterion::{criterion_group, criterion_main, Criterion};
use hansel_core::{CameraMount, Intrinsics, RgbdFrame, Stamp};
use hansel_sim::builtin;
use hansel_sim::render::{Renderer, SensorModel, View};

fn bench_render(c: &mut Criterion) {
    let mut group = c.benchmark_group("render");
    for (course, world) in [("oval", "office"), ("arrows", "factory_hall")] {
        let scene = builtin::scene(course, world).expect("built-in scene");
        let robot = scene.course.pose_at_arc(1.0);
        let cam = CameraMount::protocol().camera_pose(&robot);
        let sensor = SensorModel::protocol();
        let mut renderer = Renderer::new(Intrinsics::paper());
        let mut frame = RgbdFrame::default();
        let mut k = 0i64;
        group.bench_function(format!("{course}_{world}"), |b| {
            b.iter(|| {
                k += 1;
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
                frame.depth_m[0]
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_render);
criterion_main!(benches);
