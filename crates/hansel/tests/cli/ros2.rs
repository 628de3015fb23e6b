//! hansel as a ROS 2 node, end to end with the real binary: `replay --bag` against
//! `replay --tum` on the same sequence, a `run --record` bag read back by the Python
//! libraries Foxglove's tooling is built on, and the live node against a Python Cyclone
//! DDS camera and motor driver on loopback.
//!
//! The sequence is `shared/data/tick-sequence` when present, else 3 s (60 frames) that
//! `hansel sim drive` makes. The Python checks need `$HANSEL_TEST_PYTHON`
//! (scripts/test.sh); without it they skip with a NOTICE, except under CI.

use crate::common;
use crate::{hansel, run_ok};

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hansel_core::tum::TumSequence;
use serde_json::Value;

/// The shared tick-sequence, or 60 simulated frames in `dir`.
fn sequence(dir: &Path) -> PathBuf {
    if let Some(d) =
        hansel_test_support::shared_data::data_dir("tick-sequence", "simulating 60 frames")
    {
        return d;
    }
    let out = dir.join("sim-seq");
    run_ok(
        hansel()
            .args(["sim", "drive", "--seconds", "3", "--out"])
            .arg(&out),
    );
    out
}

fn positions(p: &Path) -> Vec<[f64; 3]> {
    hansel_core::tum::read_groundtruth(p)
        .unwrap_or_else(|e| panic!("{e}"))
        .iter()
        .map(|(_, q)| {
            let t = q.translation();
            [t.x, t.y, t.z]
        })
        .collect()
}

#[test]
fn replay_of_a_bag_matches_replay_of_the_tum_sequence() {
    let dir = common::tmp_dir("replay-bag");
    let seq = sequence(&dir);
    let bag = dir.join("seq.mcap");
    run_ok(
        hansel()
            .args(["bag", "from-tum", "--tum"])
            .arg(&seq)
            .arg("--out")
            .arg(&bag),
    );
    run_ok(
        hansel()
            .args(["replay", "--method", "rgbd", "--tum"])
            .arg(&seq)
            .arg("--out")
            .arg(dir.join("tum")),
    );
    run_ok(
        hansel()
            .args(["replay", "--method", "rgbd", "--bag"])
            .arg(&bag)
            .arg("--out")
            .arg(dir.join("bag")),
    );
    let a = positions(&dir.join("tum/trajectory.txt"));
    let b = positions(&dir.join("bag/trajectory.txt"));
    let n = TumSequence::open(&seq).expect("sequence").len();
    assert_eq!(a.len(), n);
    assert_eq!(
        b.len(),
        a.len(),
        "poses: bag {} vs tum {}",
        b.len(),
        a.len()
    );
    let worst = a
        .iter()
        .zip(&b)
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max);
    eprintln!(
        "FIGURE replay --bag vs --tum ({}): {} poses each, largest position difference {:.3} mm",
        seq.display(),
        a.len(),
        worst * 1e3
    );
    assert!(worst <= 2e-3, "positions differ by {:.3} mm", worst * 1e3);
    // The bench's per-frame loop over the bag.
    let out = run_ok(
        hansel()
            .args(["bench", "tick", "--passes", "1", "--json", "--bag"])
            .arg(&bag),
    );
    let v: Value = serde_json::from_str(&out).expect("bench JSON");
    assert_eq!(v["frames"], n);
}

#[test]
fn a_recorded_episode_reads_back_in_the_python_libraries() {
    let Some(py) = common::python("a_recorded_episode_reads_back_in_the_python_libraries") else {
        return;
    };
    let dir = common::tmp_dir("record");
    let bag = dir.join("run.mcap");
    run_ok(
        hansel()
            .args([
                "run",
                "--course",
                "oval",
                "--world",
                "office",
                "--seconds",
                "1",
                "--out",
            ])
            .arg(dir.join("run"))
            .arg("--record")
            .arg(&bag),
    );
    let report = dir.join("read.json");
    common::run_py(
        &py,
        "bag_read.py",
        &[bag.as_os_str(), report.as_os_str()],
        Duration::from_secs(120),
    );
    let r = common::read_json(&report);
    assert_eq!(r["profile"], "ros2");
    let want = [
        ("/camera/color/image_raw", "sensor_msgs/msg/Image"),
        ("/camera/depth/image_raw", "sensor_msgs/msg/Image"),
        ("/camera/color/camera_info", "sensor_msgs/msg/CameraInfo"),
        ("/cmd_vel", "geometry_msgs/msg/Twist"),
        ("/odom", "nav_msgs/msg/Odometry"),
        ("/ground_truth", "nav_msgs/msg/Odometry"),
        ("/tf", "tf2_msgs/msg/TFMessage"),
        ("/tf_static", "tf2_msgs/msg/TFMessage"),
        ("/hansel/events", "std_msgs/msg/String"),
    ];
    let ticks: Vec<Value> = std::fs::read_to_string(dir.join("run/ticks.jsonl"))
        .expect("ticks")
        .lines()
        .map(|l| serde_json::from_str(l).expect("tick"))
        .collect();
    let events: Vec<Value> = std::fs::read_to_string(dir.join("run/events.jsonl"))
        .expect("events")
        .lines()
        .skip(1) // the episode line, not an event of a tick
        .map(|l| serde_json::from_str(l).expect("event"))
        .collect();
    assert_eq!(ticks.len(), 20);
    let mut total = 0;
    for (topic, schema) in want {
        let c = &r["channels"][topic];
        assert_eq!(c["schema"], schema, "{topic}");
        assert_eq!(c["schema_encoding"], "ros2msg", "{topic}");
        assert_eq!(c["message_encoding"], "cdr", "{topic}");
        let n = match topic {
            "/tf_static" => 1,
            "/hansel/events" => events.len(),
            _ => ticks.len(),
        };
        // A channel without messages is absent from both counts.
        let count = |v: &Value| v.as_u64().unwrap_or(0) as usize;
        assert_eq!(count(&r["counts"][topic]), n, "{topic}");
        assert_eq!(
            count(&r["statistics"]["channel_message_counts"][topic]),
            n,
            "{topic}"
        );
        total += n;
    }
    assert_eq!(r["statistics"]["message_count"], total);
    assert_eq!(
        r["mismatches"].as_array().map(Vec::len),
        Some(0),
        "{}",
        r["mismatches"]
    );
    // Decoded values against the run's own logs.
    let params = hansel_control::ControlParams::load("tuned").expect("profile");
    let wheels = hansel_ros2::WheelGeometry::of(&params);
    for (i, t) in ticks.iter().enumerate() {
        let cmd = hansel_core::WheelCommand::new(
            t["command"]["left"].as_f64().expect("left"),
            t["command"]["right"].as_f64().expect("right"),
        );
        let tw = wheels.twist(&cmd);
        let got = &r["values"]["/cmd_vel"][i]["msg"];
        assert_eq!(got["linear"]["x"].as_f64(), Some(tw.linear.x), "tick {i}");
        assert_eq!(got["angular"]["z"].as_f64(), Some(tw.angular.z), "tick {i}");
        let gt = &r["values"]["/ground_truth"][i]["msg"]["pose"]["pose"]["position"];
        assert_eq!(gt["x"], t["truth"]["robot"]["x"], "tick {i}");
        assert_eq!(gt["y"], t["truth"]["robot"]["y"], "tick {i}");
        let stamp_ns = (t["t_s"].as_f64().expect("t") * 1e9).round() as u64;
        assert_eq!(r["values"]["/cmd_vel"][i]["log_time"], stamp_ns, "tick {i}");
    }
    for (i, e) in events.iter().enumerate() {
        let data = r["values"]["/hansel/events"][i]["msg"]["data"]
            .as_str()
            .expect("data");
        assert_eq!(
            &serde_json::from_str::<Value>(data).expect("JSON"),
            e,
            "event {i}"
        );
    }
    for (topic, enc, step) in [
        ("/camera/color/image_raw", "rgb8", 1920),
        ("/camera/depth/image_raw", "32FC1", 2560),
    ] {
        for im in r["images"][topic].as_array().expect("images") {
            assert_eq!(im["encoding"], enc);
            assert_eq!(
                (im["width"].as_u64(), im["height"].as_u64()),
                (Some(640), Some(480))
            );
            assert_eq!(im["step"], step);
            assert_eq!(im["data_len"], step * 480);
        }
    }
    // And hansel reads its own recording.
    let out = run_ok(
        hansel()
            .args(["replay", "--bag"])
            .arg(&bag)
            .arg("--out")
            .arg(dir.join("replay")),
    );
    let v: Value = serde_json::from_str(&out).expect("replay JSON");
    assert_eq!(v["frames"], 20);
}

/// Cyclone DDS for the Python peer: loopback only, no multicast, the node found by
/// unicast discovery on 127.0.0.1.
const CYCLONE_LOOPBACK: &str = r#"<CycloneDDS><Domain Id="any"><General>
<Interfaces><NetworkInterface name="lo"/></Interfaces><AllowMulticast>false</AllowMulticast>
</General><Discovery><ParticipantIndex>auto</ParticipantIndex>
<MaxAutoParticipantIndex>30</MaxAutoParticipantIndex>
<Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>"#;

/// Writes the sequence as raw frames for peer.py: rgb8 and 16UC1 millimetres.
fn raw_frames(seq: &Path, dir: &Path) -> usize {
    let seq = TumSequence::open(seq).expect("sequence");
    std::fs::create_dir_all(dir).expect("dir");
    let k = seq.camera.intrinsics();
    let mut frames = Vec::new();
    for i in 0..seq.len() {
        let f = seq.load(i).expect("frame");
        let (rgb, depth) = (format!("{i:03}.rgb"), format!("{i:03}.depth"));
        std::fs::write(dir.join(&rgb), &f.rgb).expect("rgb");
        let mm: Vec<u8> = f
            .depth_m
            .iter()
            .flat_map(|&z| hansel_core::tum::metres_to_raw(z, 1000.0).to_le_bytes())
            .collect();
        std::fs::write(dir.join(&depth), mm).expect("depth");
        frames.push(serde_json::json!({"stamp_ns": f.stamp.0, "rgb": rgb, "depth": depth}));
    }
    let index = serde_json::json!({"width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy,
                                   "cx": k.cx, "cy": k.cy, "frames": frames});
    std::fs::write(dir.join("index.json"), index.to_string()).expect("index");
    seq.len()
}

fn wait_bounded(
    child: &mut std::process::Child,
    limit: Duration,
) -> Option<std::process::ExitStatus> {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        if let Ok(Some(s)) = child.try_wait() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

/// One run of the node against the peer. Panics on a functional failure (the peer or
/// the node failing, no watchdog stop, no zero Twist on SIGTERM, a non-zero exit);
/// returns the timing failure, if any, for the caller to retry once: on a 2-core
/// machine shared with other builds, CPU starvation delays frames, not logic.
fn live_attempt(py: &Path, dir: &Path, n: usize, attempt: u32) -> Option<String> {
    let cyclone = dir.join("cyclonedds.xml");
    // A domain of this run alone (ids 0-232 fit the port formula).
    let domain = (100 + (std::process::id() + attempt) % 100).to_string();
    let bin = std::env::var_os("HANSEL_ROS2_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_hansel")));
    let node_log = std::fs::File::create(dir.join("node.log")).expect("log");
    let mut node = Command::new(&bin)
        .args([
            "ros2",
            "--profile",
            "tuned",
            "--network",
            "127.0.0.1",
            "--domain-id",
            &domain,
        ])
        .stdout(Stdio::piped())
        .stderr(node_log)
        .spawn()
        .expect("hansel ros2 starts");
    let result = dir.join("peer.json");
    let _ = std::fs::remove_file(&result);
    let pid = node.id().to_string();
    let mut peer = Command::new(py)
        .arg(common::script("peer.py"))
        .args(["--domain", &domain, "--rate", "20", "--node-pid", &pid])
        .arg("--frames")
        .arg(dir.join("frames"))
        .arg("--out")
        .arg(&result)
        .env("CYCLONEDDS_URI", format!("file://{}", cyclone.display()))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("peer starts");
    let peer_status = wait_bounded(&mut peer, Duration::from_secs(120));
    let node_status = wait_bounded(&mut node, Duration::from_secs(10));
    if node_status.is_none() {
        let _ = node.kill();
    }
    if peer_status.is_none() {
        let _ = peer.kill();
    }
    let peer_out = peer.wait_with_output().expect("peer output");
    let node_out = node.wait_with_output().expect("node output");
    let log = std::fs::read_to_string(dir.join("node.log")).unwrap_or_default();
    let context = format!(
        "peer: {:?}\n{}\nnode: {:?}\n{log}",
        peer_status,
        String::from_utf8_lossy(&peer_out.stderr),
        node_status
    );
    assert!(peer_status.is_some_and(|s| s.success()), "{context}");
    assert!(
        node_status.is_some_and(|s| s.success()),
        "the node exits 0 on SIGTERM\n{context}"
    );
    let p = common::read_json(&result);
    let summary: Value = String::from_utf8_lossy(&node_out.stdout)
        .lines()
        .last()
        .and_then(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| panic!("no summary line\n{context}"));
    let t = |v: &Value| v["t"].as_f64().expect("t");
    let (t_first, t_last) = (
        p["t_first"].as_f64().expect("t"),
        p["t_last"].as_f64().expect("t"),
    );
    let twists = p["twists"].as_array().expect("twists");
    let during = twists
        .iter()
        .filter(|x| t(x) >= t_first && t(x) <= t_last + 0.1)
        .count();
    let after: Vec<&Value> = twists.iter().filter(|x| t(x) > t_last).collect();
    let stop = after
        .last()
        .unwrap_or_else(|| panic!("no Twist after the last frame\n{context}"));
    let stop_s = t(stop) - t_last;
    let stale_event = p["events"]
        .as_array()
        .expect("events")
        .iter()
        .any(|e| e["data"].as_str().is_some_and(|d| d.contains("\"stale\"")));
    let term = p["after_term"].as_array().expect("after_term");
    eprintln!(
        "FIGURE live node, attempt {attempt}, load average {}: {} Hz, {n} frames, {}: Twists \
         during the stream {during} of {n}, stop {:.1} ms after the last frame, node latency \
         median {} ms p95 {} ms max {} ms (in the session: median {} p95 {}), CPU share {} over \
         {} s, {} Twists after SIGTERM (all zero: {})",
        load_average(),
        p["rate_hz"],
        bin.display(),
        stop_s * 1e3,
        summary["latency_ms"]["median"],
        summary["latency_ms"]["p95"],
        summary["latency_ms"]["max"],
        summary["session_ms"]["median"],
        summary["session_ms"]["p95"],
        summary["cpu_share"],
        summary["wall_s"],
        term.len(),
        term.iter().all(|x| x["zero"] == true),
    );
    eprintln!("FIGURE node summary: {summary}");
    // Functional: every attempt.
    assert_eq!(
        stop["zero"], true,
        "the last Twist after the frames stopped is zero"
    );
    assert!(stale_event, "the watchdog's stale event\n{context}");
    assert!(
        !term.is_empty() && term.iter().all(|x| x["zero"] == true),
        "a zero Twist on SIGTERM: {term:?}"
    );
    assert!(summary["stale_stops"].as_u64() >= Some(1), "{summary}");
    // Timing.
    if during * 60 < 50 * n {
        return Some(format!("a Twist for {during} of {n} frames"));
    }
    if stop_s > 0.15 {
        return Some(format!("the stop came {stop_s:.3} s after the last frame"));
    }
    None
}

#[test]
fn the_live_node_drives_and_stops_for_a_cyclonedds_peer() {
    if !cfg!(feature = "ros2") {
        eprintln!("NOTICE: the live node test skipped: hansel built without feature ros2");
        return;
    }
    let Some(py) = common::python("the_live_node_drives_and_stops_for_a_cyclonedds_peer") else {
        return;
    };
    let dir = common::tmp_dir("live");
    let seq = sequence(&dir);
    let n = raw_frames(&seq, &dir.join("frames"));
    std::fs::File::create(dir.join("cyclonedds.xml"))
        .and_then(|mut f| f.write_all(CYCLONE_LOOPBACK.as_bytes()))
        .expect("cyclone config");
    if let Some(why) = live_attempt(&py, &dir, n, 1) {
        eprintln!("NOTICE: live attempt 1 missed its timing ({why}); once more");
        if let Some(why) = live_attempt(&py, &dir, n, 2) {
            panic!("{why} (twice)");
        }
    }
}
