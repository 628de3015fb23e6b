//! `vo_step`: one VO step at 640 x 480 with 500 corners on tick-sequence frames, both
//! methods, and its stages. Frames 10 and 11 are stepped alternately, so every
//! measured step matches against a real previous frame.
//!
//! cargo bench -p hansel-odometry --bench vo_step

use criterion::{criterion_group, criterion_main, Criterion};
use hansel_core::shared_data;
use hansel_core::Intrinsics;
use hansel_odometry::features::gftt::Gftt;
use hansel_odometry::features::orb::OrbExtractor;
use hansel_odometry::features::GrayImage;
use hansel_odometry::matching::match_ratio;
use hansel_odometry::{CameraMount, VisualOdometry, VoParams};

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

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
