//! The `hansel` command line.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};

mod bench_cmd;
mod campaign_cmd;
mod detect_cmd;
mod gen_cmd;
mod plot;
mod ros2_cmd;
mod run_cmd;
mod sim_cmd;
mod vo_cmd;

#[derive(Parser)]
#[command(
    name = "hansel",
    version,
    about = "Self-healing line following for camera-only ground robots: simulate, run, evaluate"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// The headless simulator: render frames, drive courses, make datasets.
    #[command(subcommand)]
    Sim(SimCmd),
    /// The closed loop in the simulator: the controller drives the course. Writes
    /// events.jsonl, ticks.jsonl, groundtruth.txt and vo.txt (TUM), map.png and, with
    /// --frames, frames/ with the masks drawn over.
    Run {
        #[arg(long, default_value = "oval")]
        course: String,
        #[arg(long, default_value = "office")]
        world: String,
        /// Controller profile: paper, tuned, naive, or a profile file.
        #[arg(long, default_value = "tuned")]
        profile: String,
        /// Fault protocol: none, paper, gap, kidnap, obstacle.
        #[arg(long, default_value = "none")]
        fault: String,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
        /// Also write every camera frame with the masks drawn over.
        #[arg(long)]
        frames: bool,
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        detector: detect_cmd::RunDetectorArgs,
        /// Also write the episode as a rosbag2 MCAP file (camera, /cmd_vel, odometry,
        /// ground truth, TF, events) for Foxglove and `ros2 bag play`.
        #[arg(long)]
        record: Option<PathBuf>,
    },
    /// YOLOv8 ONNX detector on PNG images: one JSON object a line per image (path,
    /// width, height, boxes), and with --draw the images with their boxes.
    Detect(detect_cmd::DetectArgs),
    /// Visual odometry on image pairs.
    #[command(subcommand)]
    Vo(VoCmd),
    /// Runs the visual odometry over a TUM RGB-D sequence or a rosbag2 MCAP file:
    /// OUT/trajectory.txt (TUM), OUT/replay.json with ATE (Umeyama SE(3), as evo
    /// computes it) and RPE per metre when the sequence has groundtruth.txt, and
    /// OUT/trajectory.svg (top-down plot).
    Replay {
        #[arg(long, required_unless_present = "bag", conflicts_with = "bag")]
        tum: Option<PathBuf>,
        /// A rosbag2 MCAP file (its camera topics: --color, --depth, --info).
        #[arg(long)]
        bag: Option<PathBuf>,
        #[command(flatten)]
        topics: ros2_cmd::BagTopics,
        /// five_point (the paper's) or rgbd (hansel's).
        #[arg(long, default_value = "rgbd")]
        method: String,
        /// keyframe or frame_to_frame; default: the method's own (rgbd keyframe,
        /// five_point frame_to_frame as the paper).
        #[arg(long)]
        tracking: Option<String>,
        #[arg(long)]
        out: PathBuf,
    },
    /// A fault-injection campaign scored from ground truth (PROTOCOL.md sections 5
    /// and 6): OUT/episodes.jsonl (appended as episodes finish), OUT/results.json,
    /// OUT/report.md and OUT/report.html. With no options but --out: protocol paper,
    /// profile tuned, 120 episodes over the three courses and both worlds.
    Campaign(campaign_cmd::CampaignArgs),
    /// Rebuilds a campaign's results.json and reports from its episodes.jsonl alone;
    /// with --merge, merges the directories of a campaign's shards into --out.
    Report {
        dirs: Vec<PathBuf>,
        #[arg(long)]
        merge: bool,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Random courses and worlds, reproducible from a seed (PROTOCOL.md section 7):
    /// `hansel gen course --seed S [--family F] --out FILE`, `hansel gen world --seed S
    /// [--course FILE] --out FILE`.
    #[command(subcommand)]
    Gen(gen_cmd::GenCmd),
    /// Prints every parameter of a controller profile as TOML.
    Params {
        #[arg(long, default_value = "tuned")]
        profile: String,
    },
    /// Benchmarks: `hansel bench tick` times the controller's tick per stage.
    #[command(subcommand)]
    Bench(bench_cmd::BenchCmd),
    /// The controller as a ROS 2 node (pure Rust DDS): colour, depth and camera info
    /// in, geometry_msgs/Twist on /cmd_vel and the events as JSON out; a zero Twist
    /// when frames stop and on SIGINT/SIGTERM. See docs/robot.md.
    #[cfg(feature = "ros2")]
    Ros2(ros2_cmd::Ros2Args),
    /// rosbag2 MCAP tools: `hansel bag from-tum` writes a TUM RGB-D sequence as a bag.
    #[command(subcommand)]
    Bag(ros2_cmd::BagCmd),
}

#[derive(Subcommand)]
enum VoCmd {
    /// Relative pose of two images (paper's front end, five-point, radtan
    /// undistortion): JSON with the rotation angle, translation direction and inliers.
    TwoView {
        a: PathBuf,
        b: PathBuf,
        /// fx,fy,cx,cy in pixels.
        #[arg(long)]
        intrinsics: String,
        /// k1,k2,p1,p2 (radial-tangential).
        #[arg(long)]
        distortion: Option<String>,
    },
}

#[derive(Subcommand)]
pub enum SimCmd {
    /// Renders one RGB-D frame: OUT/rgb.png, OUT/depth.png (16-bit, 5000 per metre) and
    /// OUT/depth_vis.png (false colour, 0 to 4 m).
    Render {
        /// Course: oval, arrows, triangle, or a course file.
        #[arg(long, default_value = "oval")]
        course: String,
        /// World: office, factory_hall, or a world file.
        #[arg(long, default_value = "office")]
        world: String,
        /// Robot pose x,y,theta (metres, metres, degrees); default: the course's start.
        #[arg(long, allow_hyphen_values = true)]
        pose: Option<String>,
        /// Seed of the sensor noise.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Render without sensor noise.
        #[arg(long)]
        noiseless: bool,
        #[arg(long)]
        out: PathBuf,
    },
    /// Drives a course with a ground-truth pure-pursuit follower (a data tool, not the
    /// controller) and writes a TUM RGB-D sequence with groundtruth.txt, camera.json,
    /// truth.jsonl (ground truth per step), events.jsonl and map.png.
    Drive {
        #[arg(long, default_value = "oval")]
        course: String,
        #[arg(long, default_value = "office")]
        world: String,
        /// Simulated seconds to drive.
        #[arg(long, default_value_t = 20.0)]
        seconds: f64,
        /// Fault protocol: none, paper, gap, kidnap, obstacle.
        #[arg(long, default_value = "none")]
        fault: String,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Cruise speed of the follower, m/s.
        #[arg(long, default_value_t = 0.2)]
        speed: f64,
        /// Write every n-th frame only (the ground truth keeps every step).
        #[arg(long, default_value_t = 1)]
        every: u32,
        #[arg(long)]
        out: PathBuf,
    },
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Sim(c) => sim_cmd::run(c),
        Cmd::Run {
            course,
            world,
            profile,
            fault,
            seed,
            seconds,
            frames,
            out,
            detector,
            record,
        } => run_cmd::run(run_cmd::RunArgs {
            course: &course,
            world: &world,
            profile: &profile,
            fault: &fault,
            seed,
            seconds,
            frames,
            out: &out,
            detector: detector.build()?,
            record: record.as_deref(),
        }),
        Cmd::Detect(a) => detect_cmd::detect(&a),
        Cmd::Params { profile } => run_cmd::params(&profile),
        Cmd::Gen(c) => gen_cmd::run(c),
        Cmd::Campaign(a) => campaign_cmd::campaign(a),
        Cmd::Report { dirs, merge, out } => campaign_cmd::report(dirs, merge, out),
        Cmd::Vo(VoCmd::TwoView {
            a,
            b,
            intrinsics,
            distortion,
        }) => vo_cmd::two_view(&a, &b, &intrinsics, distortion.as_deref()),
        Cmd::Replay {
            tum,
            bag,
            topics,
            method,
            tracking,
            out,
        } => match (tum, bag) {
            (Some(tum), _) => vo_cmd::replay(&tum, &method, tracking.as_deref(), &out),
            (None, Some(bag)) => {
                vo_cmd::replay_bag(&bag, &topics, &method, tracking.as_deref(), &out)
            }
            (None, None) => anyhow::bail!("replay needs --tum DIR or --bag FILE"),
        },
        Cmd::Bench(c) => bench_cmd::run(c),
        #[cfg(feature = "ros2")]
        Cmd::Ros2(a) => ros2_cmd::ros2(a),
        Cmd::Bag(c) => ros2_cmd::bag(c),
    }
}
