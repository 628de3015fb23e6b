//! h* for a line of any colour seen anywhere in the near half: the circular hue
//! statistics keep a red line red, and the line search (`hue_seed = line_blob`) learns
//! the line's hue where the paper's bottom-centre seed region holds no line, passing
//! over a box of another colour and, by the floor gate, a box of the line's own colour.

use std::sync::Arc;

use hansel_core::{CameraMount, Intrinsics, Pose2, RgbdFrame};
use hansel_perception::acquisition::hue_modes;
use hansel_perception::hsv::rgb_to_hsv_pixel;
use hansel_perception::hue_model::{circular_ema, circular_median, hue_distance};
use hansel_perception::{HueSeed, ObstacleReport, Perception, PerceptionParams, TrackerMode};
use hansel_sim::{builtin, Course, EpisodeConfig, FaultKind, Scene, Simulation};

#[test]
fn hue_statistics_go_round_the_circle() {
    let mut h = [0u32; 180];
    for b in [177, 178, 179, 0, 1, 2, 3] {
        h[b] = 10;
    }
    let m = circular_median(&h).unwrap();
    assert!(!(1.0..=179.0).contains(&m), "{m}");
    // Away from the cut, the ordinary median (numpy's, on the bins).
    let mut y = [0u32; 180];
    y[24..=30].iter_mut().for_each(|c| *c = 5);
    assert_eq!(circular_median(&y), Some(27.0));
    assert_eq!(circular_median(&[0; 180]), None);
    assert!((circular_ema(175.0, 5.0, 0.5) - 0.0).abs() < 1e-4);
    assert!((circular_ema(20.0, 30.0, 0.1) - 21.0).abs() < 1e-4);
}

/// A red line with a blue box and a red box beside it.
const COURSE: &str = r#"
name = "red"
smooth = false
line_width_m = 0.04
line_rgb = [210, 30, 40]
points = [[0.0, 0.0], [3.0, 0.0], [3.0, 2.0], [0.0, 2.0]]
[[obstacle]]
kind = "box"
at = [1.0, 0.25]
size = [0.2, 0.2, 0.25]
rgb = [40, 70, 210]
[[obstacle]]
kind = "box"
at = [1.15, -0.22]
size = [0.15, 0.15, 0.2]
rgb = [210, 30, 40]
"#;

fn frames(pose: Pose2) -> Vec<RgbdFrame> {
    frames_on(pose, None, None)
}

/// A floor of another colour: its rgb, texture contrast and texture seed.
type Floor = ([u8; 3], f64, u64);

/// Six frames at `pose`, on the office floor or on `floor`, of the course with its line
/// of colour `line` (rgb, width; the red 4 cm line when `None`).
fn frames_on(pose: Pose2, floor: Option<Floor>, line: Option<([u8; 3], f64)>) -> Vec<RgbdFrame> {
    let text = match line {
        Some(([r, g, b], w)) => COURSE
            .replace(
                "line_rgb = [210, 30, 40]",
                &format!("line_rgb = [{r}, {g}, {b}]"),
            )
            .replace("line_width_m = 0.04", &format!("line_width_m = {w}")),
        None => COURSE.to_string(),
    };
    let course = Course::from_toml("red.toml", &text).unwrap();
    let mut world = builtin::world("office").unwrap();
    if let Some((rgb, contrast, seed)) = floor {
        world.spec.floor.rgb = rgb;
        world.spec.floor.texture_contrast = contrast;
        world.spec.texture_seed = seed;
    }
    frames_in(Scene::new(course, world).unwrap(), pose)
}

/// Six frames of `scene` at `pose`, the robot standing.
fn frames_in(scene: Scene, pose: Pose2) -> Vec<RgbdFrame> {
    let scene = Arc::new(scene);
    let mut cfg = EpisodeConfig::new(1, FaultKind::None);
    cfg.start = Some(pose);
    let mut sim = Simulation::new(scene, cfg).unwrap();
    (0..6)
        .map(|_| {
            let mut f = RgbdFrame::default();
            sim.render(&mut f);
            sim.step(hansel_core::WheelCommand::STOP);
            f
        })
        .collect()
}

fn learned(seed: HueSeed, fs: &[RgbdFrame]) -> Option<f32> {
    let p = PerceptionParams {
        hue_seed: seed,
        hue_circular: true,
        ..PerceptionParams::default()
    };
    let mut per = Perception::new(p, &Intrinsics::paper(), &CameraMount::protocol()).unwrap();
    let mut report = ObstacleReport::new();
    for f in fs {
        per.process(f, TrackerMode::Normal, None, &mut report)
            .unwrap();
    }
    per.tracker.hue_model().h_ref()
}

#[test]
fn the_line_search_learns_a_red_line_off_centre_past_two_boxes() {
    let red = rgb_to_hsv_pixel(210, 30, 40)[0] as f32;
    // Beside the line, turned towards it: the line crosses the view from the left, the
    // boxes stand ahead; nothing saturated in the bottom-centre seed region.
    let fs = frames(Pose2::new(0.5, 0.12, -15f64.to_radians()));
    assert_eq!(learned(HueSeed::BottomCentre, &fs), None);
    let h = learned(HueSeed::LineBlob, &fs).expect("the line search found no line");
    assert!(hue_distance(h, red) < 4.0, "h* {h}, the line's hue {red}");
}

#[test]
fn hue_modes_are_the_fullest_bands_apart() {
    let mut h = [0u32; 180];
    h[115..=125].iter_mut().for_each(|c| *c = 1000); // a blue floor
    h[12..=16].iter_mut().for_each(|c| *c = 300); // an orange line
    h[158] = 40; // magenta speckle
    h[162] = 40;
    let m = hue_modes(&h, 10.0, 50);
    assert_eq!(m[0], Some((120.0, 11_000)));
    let near = |i: usize, hue: f32, px: u32| {
        m[i].is_some_and(|(x, n)| hue_distance(x, hue) <= 2.0 && n == px)
    };
    assert!(near(1, 14.0, 1500) && near(2, 160.0, 80), "{m:?}");
    assert_eq!(m[3], None);
    assert_eq!(hue_modes(&[0; 180], 10.0, 1), [None; 4]);
    assert_eq!(hue_distance(178.0, 2.0), 4.0);
}

#[test]
fn the_line_search_splits_a_saturated_floor_from_the_line_by_hue() {
    // Floors whose saturation passes s_min everywhere: without the hue modes floor and
    // line are one blob, neither long nor narrow. A blue carpet, and a dark magenta one
    // with deep texture (the pieces of floor between its dark spots are long and narrow
    // too: only the floor mode's share of the view tells them from a line).
    let cases = [
        (([118, 122, 193], 0.7, 1), ([210, 30, 40], 0.04)),
        (([91, 45, 87], 0.779, 140553830), ([150, 201, 48], 0.073)),
    ];
    for (floor, line) in cases {
        let hue = rgb_to_hsv_pixel(line.0[0], line.0[1], line.0[2])[0] as f32;
        let [_, s, _] = rgb_to_hsv_pixel(floor.0[0], floor.0[1], floor.0[2]);
        assert!(s >= PerceptionParams::default().s_min, "{floor:?}: S {s}");
        for pose in [
            Pose2::new(0.5, 0.0, 0.0),
            Pose2::new(0.5, 0.12, -15f64.to_radians()),
        ] {
            let fs = frames_on(pose, Some(floor), Some(line));
            let h = learned(HueSeed::LineBlob, &fs).expect("the line search found no line");
            assert!(
                hue_distance(h, hue) < 4.0,
                "{floor:?} {pose:?}: h* {h}, line {hue}"
            );
        }
    }
}

#[test]
fn the_line_search_passes_over_a_saturated_floor_of_long_narrow_pieces() {
    // Generated pairs where the floor mode won the search before the floor cover rule
    // (random campaign 1001). Pair 45: a dark magenta carpet of deep texture, whose
    // pieces are long and narrow, and a wide yellow-green line, straight ahead at the
    // start: found. Pair 21: a bright magenta concrete floor, half of it not yet gated
    // in on the first frames, and the line curving out of view at the start: nothing
    // line-like in view of a robot standing there (in the closed loop the acquisition
    // turn brings it in), but never the floor. Pair 2 of random campaign 5005: a
    // streak of the beige floor 8 mm wide across its direction, but no painted line
    // is that thin (`acquire_min_width_m`). Pair 27 of 1001, at its start: a brown
    // floor, saturated but for a glossy highlight, beside a blue line; the floor's
    // piece between highlight and line won until the surface test (`surface_share`)
    // read the highlight's edge around it as the same brown. Pair 21 again, turned
    // 114 deg towards the box beside the line: a band of the magenta floor that the
    // gate passes there, bounded by the same magenta.
    use hansel_sim::gen::CourseFamily::{Mixed, Smooth};
    let cases = [
        (
            6239354856192196,
            Smooth,
            Pose2::new(-0.5691, -0.2474, 2.6255),
            true,
        ),
        (
            8696562099777518,
            Smooth,
            Pose2::new(0.902, 0.528, 114f64.to_radians()),
            false,
        ),
        (
            1446545771916458,
            Smooth,
            Pose2::new(0.9083, -1.3181, 3.0258),
            true,
        ),
        (
            8696562099777518,
            Smooth,
            Pose2::new(0.9032, 0.5262, 1.7030),
            false,
        ),
        (
            3086093505733578,
            Mixed,
            Pose2::new(-0.4433, 0.4488, 0.5870),
            true,
        ),
    ];
    for (seed, family, pose, in_view) in cases {
        let c = hansel_sim::gen::course::generate_course(seed, family).unwrap();
        let w = hansel_sim::gen::world::generate_world(seed, &c.course).unwrap();
        let [r, g, b] = c.file.line_rgb;
        let hue = rgb_to_hsv_pixel(r, g, b)[0] as f32;
        let fs = frames_in(w.scene(&c.course).unwrap(), pose);
        match learned(HueSeed::LineBlob, &fs) {
            Some(h) => assert!(hue_distance(h, hue) < 6.0, "{seed}: h* {h}, line {hue}"),
            None => assert!(!in_view, "{seed}: the line search found no line"),
        }
    }
}
