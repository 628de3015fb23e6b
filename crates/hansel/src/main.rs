//! The `hansel` command line.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};

mod sim_cmd;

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
    }
}
