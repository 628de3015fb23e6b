//! `hansel run`: the closed loop in the simulator, and `hansel params`.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use hansel_control::{ControlParams, Event};
use hansel_core::pngio;
use hansel_core::CONTROL_PERIOD;
use hansel_core::{Pose2, Pose3};
use hansel_eval::{Episode, EpisodeSpec, LoggedEvent, ScoredEpisode, ScoringRules};
use hansel_sim::map::MapCanvas;
use hansel_sim::{builtin, FaultKind, WorldEvent};

pub struct RunArgs<'a> {
    pub course: &'a str,
    pub world: &'a str,
    pub profile: &'a str,
    pub fault: &'a str,
    pub seed: u64,
    pub seconds: f64,
    pub frames: bool,
    pub out: &'a Path,
    /// The semantic channel (`--detector`), if any.
    pub detector: Option<crate::detect_cmd::RunDetector>,
    /// `--record FILE.mcap`: the episode as a rosbag2 bag.
    pub record: Option<&'a Path>,
}

fn pose3(p: &Pose2) -> Pose3 {
    use hansel_core::nalgebra::{UnitQuaternion, Vector3};
    Pose3::from_parts(
        Vector3::new(p.x, p.y, 0.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, p.theta),
    )
}

pub fn run(mut a: RunArgs) -> Result<()> {
    if !(a.seconds.is_finite() && a.seconds > 0.0 && a.seconds <= 3600.0) {
        bail!("--seconds {}: must be in (0, 3600]", a.seconds);
    }
    let fault = FaultKind::parse(a.fault).with_context(|| {
        format!(
            "--fault {:?}: expected none, paper, gap, kidnap or obstacle",
            a.fault
        )
    })?;
    let params = ControlParams::load(a.profile)?;
    let scene = Arc::new(builtin::scene(a.course, a.world)?);
    let spec = EpisodeSpec {
        course: a.course.to_owned(),
        world: a.world.to_owned(),
        profile: a.profile.to_owned(),
        fault,
        seed: a.seed,
    };
    let wheels = hansel_ros2::WheelGeometry::of(&params);
    // The campaign's episode loop, with its scoring, so `hansel run --seed` of a
    // campaign's episode prints the score the campaign recorded.
    let mut run = ScoredEpisode::new(scene.clone(), spec.clone(), params, ScoringRules::default())?;
    let mut bag = (a.record)
        .map(|p| hansel_ros2::Recorder::create(p, wheels, &run.episode.sim.config().mount))
        .transpose()?;
    fs::create_dir_all(a.out).with_context(|| format!("creating {}", a.out.display()))?;
    if a.frames {
        fs::create_dir_all(a.out.join("frames"))?;
    }
    let mut events_log = BufWriter::new(File::create(a.out.join("events.jsonl"))?);
    writeln!(
        events_log,
        "{}",
        serde_json::json!({"event": "episode", "spec": spec, "fault_plan": run.episode.sim.plan()})
    )?;
    events_log.flush()?;
    let mut truth_log = BufWriter::new(File::create(a.out.join("ticks.jsonl"))?);
    let period_s = CONTROL_PERIOD.as_secs();
    let steps = (a.seconds / period_s).round() as u64;
    let (mut gt_traj, mut vo_traj) = (Vec::new(), Vec::new());
    let mut marks: Vec<(Pose2, [u8; 3])> = Vec::new();
    let (mut err_sum, mut err_max, mut n) = (0.0f64, 0.0f64, 0usize);
    let (mut recoveries, mut collisions) = (0u32, 0u32);
    for _ in 0..steps {
        let rec = match &mut a.detector {
            Some(d) => run.tick_with(|f, c| d.before_tick(f, c)),
            None => run.tick(),
        };
        let events = run.events();
        if let Some(b) = &mut bag {
            let ep = &run.episode;
            b.tick(
                ep.frame(),
                &ep.sim.config().intrinsics,
                &rec.command,
                &rec.vo_world,
                &rec.truth.robot,
                events,
            )?;
        }
        writeln!(truth_log, "{}", serde_json::to_string(&rec)?)?;
        for e in events {
            writeln!(events_log, "{}", serde_json::to_string(e)?)?;
            let at = rec.truth.robot;
            match e {
                LoggedEvent::World(WorldEvent::FaultOnset { .. }) => {
                    marks.push((at, [220, 30, 30]))
                }
                LoggedEvent::World(WorldEvent::Collision { .. }) => {
                    collisions += 1;
                    marks.push((at, [0, 0, 0]));
                }
                LoggedEvent::Controller(Event::LineLost { .. }) => {
                    recoveries += 1;
                    marks.push((at, [250, 140, 0]));
                }
                LoggedEvent::Controller(Event::Reacquired { .. }) => {
                    marks.push((at, [200, 0, 200]))
                }
                _ => {}
            }
        }
        if !events.is_empty() {
            events_log.flush()?;
        }
        gt_traj.push((rec.t_s, pose3(&rec.truth.robot)));
        vo_traj.push((rec.t_s, pose3(&rec.vo_world)));
        err_sum += rec.truth.robot_to_line_m;
        err_max = err_max.max(rec.truth.robot_to_line_m);
        n += 1;
        if a.frames {
            write_overlay(
                &run.episode,
                &a.out.join(format!("frames/{:06}.png", n - 1)),
            )?;
        }
    }
    truth_log.flush()?;
    events_log.flush()?;
    if let Some(b) = bag {
        b.finish()?;
    }
    hansel_core::tum::write_trajectory(
        &a.out.join("groundtruth.txt"),
        "true robot pose (x, y, 0), world frame",
        &gt_traj,
    )?;
    hansel_core::tum::write_trajectory(
        &a.out.join("vo.txt"),
        "visual odometry robot pose, world frame (aligned at the start)",
        &vo_traj,
    )?;
    let mut map = MapCanvas::for_scene(&scene, 100.0);
    let path: Vec<[f64; 2]> = gt_traj
        .iter()
        .map(|(_, p)| [p.translation().x, p.translation().y])
        .collect();
    let vo: Vec<[f64; 2]> = vo_traj
        .iter()
        .map(|(_, p)| [p.translation().x, p.translation().y])
        .collect();
    map.path(&vo, 0.8, [255, 150, 40]);
    map.path(&path, 1.0, [30, 60, 220]);
    let ep = &run.episode;
    for c in ep.crumbs_world() {
        map.dot([c.x, c.y], 1.5, [20, 160, 40]);
    }
    for (p, c) in &marks {
        map.dot([p.x, p.y], 4.0, *c);
    }
    pngio::write_rgb8(&a.out.join("map.png"), map.width, map.height, &map.rgb)?;
    let t = ep.sim.truth();
    let secs = steps as f64 * period_s;
    println!(
        "{}",
        serde_json::json!({
            "out": a.out, "seconds": secs, "laps": t.progress_m / scene.course.perimeter_m(),
            "mean_speed_mps": t.progress_m / secs,
            "tracking_error_m": {"mean": err_sum / n.max(1) as f64, "max": err_max},
            "line_lost_events": recoveries, "collisions": collisions,
            "crumbs": ep.controller.line_map().len(),
            "score": (fault != FaultKind::None).then(|| run.score_at(secs)),
            "detector": a.detector.as_ref().map(|d| d.stats()),
        })
    );
    Ok(())
}

/// The camera frame with the tracker's near mask (green), far mask (blue) and the
/// reported obstacles (red boxes) drawn over.
fn write_overlay(ep: &Episode, path: &Path) -> Result<()> {
    let f = ep.frame();
    let t = &ep.controller.perception().tracker;
    let (w, h) = (f.width as usize, f.height as usize);
    let mut rgb = f.rgb.clone();
    let tint = |rgb: &mut [u8], i: usize, c: [u8; 3]| {
        for k in 0..3 {
            rgb[3 * i + k] = ((rgb[3 * i + k] as u16 + c[k] as u16) / 2) as u8;
        }
    };
    let near = t.near_mask();
    let off = t.near_row_offset();
    for (j, &m) in near.iter().enumerate() {
        if m != 0 {
            tint(&mut rgb, off * w + j, [0, 255, 0]);
        }
    }
    // The far field runs only on a frame whose near blob is too small; otherwise its
    // mask is an older frame's.
    let far_ran = ep
        .last_output()
        .is_some_and(|o| o.diagnostics.line_source != Some("near"));
    let far = t.far_mask();
    for (j, &m) in far.iter().enumerate() {
        if far_ran && m != 0 && j < w * h {
            tint(&mut rgb, j, [0, 80, 255]);
        }
    }
    pngio::write_rgb8(path, f.width, f.height, &rgb)?;
    Ok(())
}

pub fn params(profile: &str) -> Result<()> {
    let p = ControlParams::load(profile)?;
    print!("{}", p.to_toml());
    Ok(())
}
