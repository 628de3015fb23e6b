//! `perception`: the whole perception stage (line tracker + obstacles) at 640 x 480 on
//! the tick-sequence frames, and its stages separately (the reference's split:
//! hsv+masks, floor model, components, obstacles). Skips with a notice where shared/ is
//! absent. Run: `cargo bench -p hansel-perception --bench perception`.

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use hansel_core::tum::TumSequence;
use hansel_core::RgbdFrame;
use hansel_perception::{ObstacleReport, Perception, PerceptionParams, TrackerMode};

fn frames() -> Option<(TumSequence, Vec<RgbdFrame>)> {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/tick-sequence");
    let seq = TumSequence::open(&d).ok()?;
    let frames = (0..seq.len())
        .map(|i| seq.load(i))
        .collect::<Result<Vec<_>, _>>()
        .ok()?;
    Some((seq, frames))
}

fn bench(c: &mut Criterion) {
    let Some((seq, frames)) = frames() else {
        eprintln!("NOTICE: shared/data/tick-sequence not found, benchmark skipped");
        return;
    };
    let k = seq.camera.intrinsics();
    let new =
        || Perception::new(PerceptionParams::default(), &k).expect("paper parameters are valid");
    let mut g = c.benchmark_group("perception");
    let mut per = new();
    let mut rep = ObstacleReport::new();
    let mut i = 0usize;
    g.bench_function("whole", |b| {
        b.iter(|| {
            let f = &frames[i % frames.len()];
            i += 1;
            per.process(f, TrackerMode::Normal, None, &mut rep)
                .map(|l| l.source)
        })
    });
    // Later stages need the earlier ones on the same frame, so the stages are timed as
    // cumulative prefixes; a stage's cost is the difference of consecutive prefixes.
    let mut per = new();
    let mut i = 0usize;
    g.bench_function("hsv_masks", |b| {
        b.iter(|| {
            let f = &frames[i % frames.len()];
            i += 1;
            per.tracker.hsv_masks(f, TrackerMode::Normal)
        })
    });
    let mut per = new();
    let mut i = 0usize;
    g.bench_function("hsv_masks+floor_model", |b| {
        b.iter(|| {
            let f = &frames[i % frames.len()];
            i += 1;
            per.tracker.hsv_masks(f, TrackerMode::Normal)?;
            per.tracker.floor_stage(f)
        })
    });
    let mut per = new();
    let mut i = 0usize;
    g.bench_function("hsv_masks+floor_model+components", |b| {
        b.iter(|| {
            let f = &frames[i % frames.len()];
            i += 1;
            per.tracker
                .process(f, TrackerMode::Normal)
                .map(|l| l.source)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
