//! `vo_step`: one VO step at 640 x 480 with 500 corners on tick-sequence frames, both
//! methods, and its stages. Frames 10 and 11 are stepped alternately, so every
//! measured step matches against a real previous frame.
//!
//! `five_point_solver`: the minimal five-point solver alone, our
//! `essential::nister::solve` (and with `--features kornia-parity` kornia-3d's
//! `essential_5pt` beside it), on the same 64 random problems per iteration (no shared
//! data needed).
//!
//! cargo bench -p hansel-odometry --bench vo_step [--features kornia-parity]

use criterion::{criterion_group, criterion_main, Criterion};
use hansel_core::nalgebra::{Rotation3, Unit, Vector2, Vector3};
use hansel_core::rng::Rng;
use hansel_core::Intrinsics;
use hansel_odometry::essential::nister::{self, EssentialCandidates};
use hansel_odometry::features::gftt::Gftt;
use hansel_odometry::features::orb::OrbExtractor;
use hansel_odometry::features::GrayImage;
use hansel_odometry::matching::match_ratio;
use hansel_odometry::{CameraMount, VisualOdometry, VoParams};
use hansel_test_support::shared_data;

fn bench(c: &mut Criterion) {
    let Some(seq) = shared_data::tick_sequence("benchmark skipped") else {
        return;
    };
    let (Ok(a), Ok(b)) = (seq.load(10), seq.load(11)) else {
        eprintln!("NOTICE: frames unreadable, benchmark skipped");
        return;
    };
    let k: Intrinsics = seq.camera.intrinsics();
    for (name, params) in [
        ("vo_step/five_point", VoParams::five_point()),
        ("vo_step/rgbd", VoParams::rgbd()),
    ] {
        let Ok(mut vo) = VisualOdometry::new(k, CameraMount::default(), params) else {
            return;
        };
        let _ = vo.step(&a);
        let mut flip = false;
        c.bench_function(name, |bch| {
            bch.iter(|| {
                flip = !flip;
                vo.step(if flip { &b } else { &a })
                    .map(|s| s.inliers)
                    .unwrap_or(0)
            })
        });
    }
    // Stages.
    let mut g = GrayImage::default();
    g.set_from_rgb(640, 480, &a.rgb);
    let mut g2 = GrayImage::default();
    g2.set_from_rgb(640, 480, &b.rgb);
    c.bench_function("stage/gray", |bch| {
        bch.iter(|| g2.set_from_rgb(640, 480, &b.rgb))
    });
    let mut gftt = Gftt::new();
    let mut corners = Vec::new();
    c.bench_function("stage/gftt_500", |bch| {
        bch.iter(|| gftt.detect(&g, 500, 0.01, 7.0, &mut corners))
    });
    let mut orb = OrbExtractor::new();
    let (mut kept, mut desc) = (Vec::new(), Vec::new());
    c.bench_function("stage/orb_compute", |bch| {
        bch.iter(|| orb.compute(&g, &corners, &mut kept, &mut desc))
    });
    let mut corners2 = Vec::new();
    gftt.detect(&g2, 500, 0.01, 7.0, &mut corners2);
    let (mut kept2, mut desc2) = (Vec::new(), Vec::new());
    orb.compute(&g2, &corners2, &mut kept2, &mut desc2);
    orb.compute(&g, &corners, &mut kept, &mut desc);
    let mut m = Vec::new();
    c.bench_function("stage/knn_ratio", |bch| {
        bch.iter(|| match_ratio(&desc, &desc2, 0.75, &mut m))
    });
}

/// Five correspondences of a random motion (rotation up to 30 deg, |t| 0.1-1 m,
/// points 1-8 m deep), normalised coordinates.
fn five_point_problem(rng: &mut Rng) -> ([Vector2<f64>; 5], [Vector2<f64>; 5]) {
    let mut unit = || Vector3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()).normalize();
    let (axis, dir) = (Unit::new_normalize(unit()), unit());
    let r = Rotation3::from_axis_angle(&axis, rng.range(0.0, 30f64.to_radians()));
    let t = dir * rng.range(0.1, 1.0);
    let (mut x1, mut x2) = ([Vector2::zeros(); 5], [Vector2::zeros(); 5]);
    let mut i = 0;
    while i < 5 {
        let z = rng.range(1.0, 8.0);
        let p = Vector3::new(rng.range(-0.6, 0.6) * z, rng.range(-0.45, 0.45) * z, z);
        let q = r * p + t;
        if q.z > 0.5 {
            x1[i] = Vector2::new(p.x / p.z, p.y / p.z);
            x2[i] = Vector2::new(q.x / q.z, q.y / q.z);
            i += 1;
        }
    }
    (x1, x2)
}

fn five_point_solver(c: &mut Criterion) {
    let mut rng = Rng::new(5);
    let problems: Vec<_> = (0..64).map(|_| five_point_problem(&mut rng)).collect();
    let mut g = c.benchmark_group("five_point_solver");
    #[cfg(feature = "kornia-parity")]
    {
        use kornia_algebra::Vec2F64;
        let kornia_problems: Vec<([Vec2F64; 5], [Vec2F64; 5])> = problems
            .iter()
            .map(|(a, b)| {
                (
                    a.map(|p| Vec2F64::new(p.x, p.y)),
                    b.map(|p| Vec2F64::new(p.x, p.y)),
                )
            })
            .collect();
        g.bench_function("kornia", |bch| {
            bch.iter(|| {
                kornia_problems
                    .iter()
                    .map(|(a, b)| kornia_3d::pose::essential_5pt(a, b).len())
                    .sum::<usize>()
            })
        });
    }
    let mut out = EssentialCandidates::new();
    g.bench_function("nister", |bch| {
        bch.iter(|| {
            problems
                .iter()
                .map(|(a, b)| {
                    nister::solve(a, b, &mut out);
                    out.len()
                })
                .sum::<usize>()
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench, five_point_solver
}
criterion_main!(benches);
