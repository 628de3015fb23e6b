//! YOLOv8n inference at 640 and 320: tract, and onnxruntime with `--features ort`.
//!
//! The n-width models are not committed (12.8 MB each); make them with
//!     python3 scripts/make_yolov8_fixture.py --full
//! (target/yolo/yolov8n-random-{640,320}.onnx: the genuine YOLOv8n graph and cost,
//! seeded random weights). Without them the n-width cases are skipped with a notice
//! and only the committed 1/8-width fixtures, letterbox and decoding are measured.
//!     cargo bench -p hansel-detect --bench inference
//!     ORT_DYLIB_PATH=.../onnxruntime/capi/libonnxruntime.so.1.x \
//!         cargo bench -p hansel-detect --bench inference --features ort

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use hansel_detect::decode::{decode, nms, YoloOutput};
use hansel_detect::{anchor_count, BackendKind, Letterbox, YoloConfig, YoloDetector};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A 640 x 480 frame with some structure.
fn frame_rgb() -> Vec<u8> {
    (0..640 * 480 * 3)
        .map(|i: usize| ((i / 3 % 640) * 3 + (i / 1920) * 5 + i % 3 * 70) as u8)
        .collect()
}

fn backends() -> Vec<BackendKind> {
    let mut b = vec![BackendKind::Tract];
    if cfg!(feature = "ort") {
        if std::env::var_os("ORT_DYLIB_PATH").is_some() {
            b.push(BackendKind::Ort);
        } else {
            eprintln!("ort: ORT_DYLIB_PATH is not set, skipping onnxruntime");
        }
    }
    b
}

fn bench(c: &mut Criterion) {
    let rgb = frame_rgb();
    let mut g = c.benchmark_group("yolov8");
    g.sample_size(10).warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(5));
    let models = [
        ("n", 640, root().join("target/yolo/yolov8n-random-640.onnx")),
        ("n", 320, root().join("target/yolo/yolov8n-random-320.onnx")),
        (
            "w8",
            640,
            root().join("crates/hansel-detect/fixtures/yolov8-w8-640.onnx"),
        ),
        (
            "w8",
            320,
            root().join("crates/hansel-detect/fixtures/yolov8-w8-320.onnx"),
        ),
    ];
    for (width, size, path) in &models {
        if !path.exists() {
            eprintln!(
                "skipping {}: run `python3 scripts/make_yolov8_fixture.py --full` to make it",
                path.display()
            );
            continue;
        }
        for backend in backends() {
            let cfg = YoloConfig {
                backend,
                ..YoloConfig::default()
            };
            let mut det = match YoloDetector::load(path, cfg) {
                Ok(d) => d,
                Err(e) => {
                    eprintln!("skipping {} with {}: {e}", path.display(), backend.name());
                    continue;
                }
            };
            let mut out = Vec::new();
            g.bench_function(
                format!("{}/{width}/{size}/detect_640x480", backend.name()),
                |b| {
                    b.iter(|| {
                        det.detect_rgb(black_box(&rgb), 640, 480, &mut out).ok();
                        out.len()
                    })
                },
            );
        }
    }
    g.finish();

    // The pure parts at 640: letterbox a 640 x 480 frame; decode + NMS an output.
    let l = Letterbox::new(640, 480, 640, 640).unwrap();
    let mut input = vec![0.0; l.input_len()];
    c.bench_function("letterbox/640x480_to_640", |b| {
        b.iter(|| l.fill(black_box(&rgb), &mut input))
    });
    let n = anchor_count(640, 640);
    // Boxes spread over the input; class scores 0.1, except one anchor in 50 with 0.6
    // (168 candidates, a busy scene).
    let mut out = vec![0.1f32; 84 * n];
    for a in 0..n {
        out[a] = (a * 37 % 640) as f32;
        out[n + a] = (a * 91 % 640) as f32;
        out[2 * n + a] = 20.0 + (a % 7) as f32 * 10.0;
        out[3 * n + a] = 30.0 + (a % 5) as f32 * 10.0;
        if a % 50 == 0 {
            out[(4 + a % 80) * n + a] = 0.6;
        }
    }
    let o = YoloOutput::new(&out, &[1, 84, n], Some(n)).unwrap();
    let mut cand = Vec::new();
    c.bench_function("decode_nms/8400", |b| {
        b.iter(|| {
            cand.clear();
            decode(black_box(&o), 0.35, &mut cand);
            nms(&mut cand, 0.45, 300);
            cand.len()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
