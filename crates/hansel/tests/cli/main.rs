//! The command line's integration tests, in one binary: campaigns, random campaigns on
//! generated pairs, and the ROS 2 node and bags against their Python peers.

mod campaign;
#[path = "../../../hansel-ros2/tests/common/mod.rs"]
mod common;
mod gen_campaign;
mod ros2;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The binary under test.
fn hansel() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hansel"))
}

/// Runs `cmd`, which must succeed; its standard output.
fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().expect("hansel runs");
    assert!(
        out.status.success(),
        "{cmd:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn read(p: PathBuf) -> String {
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// `words` then `--out OUT`, as the arguments of a command.
fn with_out(words: &[&str], out: &Path) -> Vec<String> {
    words
        .iter()
        .map(|s| s.to_string())
        .chain([out.display().to_string()])
        .collect()
}
