//! `hansel gen course` and `hansel gen world`: random courses and worlds, reproducible
//! from a seed, written as ordinary course and world files (PROTOCOL.md section 7).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Subcommand;
use hansel_sim::builtin;
use hansel_sim::gen::{generate_course, generate_world, pair_seed, CourseFamily, FamilyChoice};

#[derive(Subcommand)]
pub enum GenCmd {
    /// Draws a course: a closed line of the family (smooth curves with radii down to
    /// 0.25 m, sharp-cornered polygons, or polygons with some corners rounded), any
    /// saturated colour and width 3-8 cm, and 2-4 boxes and cones near it. Prints what
    /// was written as JSON.
    Course {
        #[command(flatten)]
        seed: SeedArgs,
        /// smooth, polygon, mixed, or all (with --seed: the family drawn from the seed;
        /// with --pair: cycled as a random campaign cycles them).
        #[arg(long, default_value = "all")]
        family: String,
        #[arg(long)]
        out: PathBuf,
    },
    /// Draws a world (floor, light, walls, furniture) that fits a course: the course
    /// given with --course (a file or a built-in name), or else the course that `gen
    /// course` draws from the same --seed and --family. Prints what was written.
    World {
        #[command(flatten)]
        seed: SeedArgs,
        /// The course the world is for (file or built-in name).
        #[arg(long)]
        course: Option<String>,
        /// Without --course: the family of the course drawn from --seed.
        #[arg(long, default_value = "all")]
        family: String,
        #[arg(long)]
        out: PathBuf,
    },
}

/// `--seed S`, or `--gen-seed S --pair I`: pair I of a random campaign with generator
/// seed S (its seed `gen::pair_seed(S, I)`).
#[derive(clap::Args)]
pub struct SeedArgs {
    #[arg(long, required_unless_present = "pair", conflicts_with_all = ["gen_seed", "pair"])]
    seed: Option<u64>,
    /// With --pair: the generator seed of a random campaign.
    #[arg(long, requires = "pair")]
    gen_seed: Option<u64>,
    /// Pair I of the random campaign of --gen-seed (its files gen/course-I, world-I).
    #[arg(long, requires = "gen_seed")]
    pair: Option<usize>,
}

impl SeedArgs {
    /// The seed and the family of `choice`.
    fn resolve(&self, choice: FamilyChoice) -> Result<(u64, CourseFamily)> {
        match (self.seed, self.gen_seed, self.pair) {
            (Some(s), None, None) => Ok((s, choice.for_seed(s))),
            (None, Some(g), Some(i)) => Ok((pair_seed(g, i), choice.for_pair(i))),
            _ => anyhow::bail!("give --seed S, or --gen-seed S --pair I"),
        }
    }
}

fn family(s: &str) -> Result<FamilyChoice> {
    FamilyChoice::parse(s)
        .with_context(|| format!("--family {s:?}: expected smooth, polygon, mixed or all"))
}

fn write(out: &Path, text: &str) -> Result<()> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))
}

pub fn run(cmd: GenCmd) -> Result<()> {
    match cmd {
        GenCmd::Course {
            seed: sa,
            family: f,
            out,
        } => {
            let (seed, fam) = sa.resolve(family(&f)?)?;
            let g = generate_course(seed, fam)?;
            write(&out, &g.toml)?;
            println!(
                "{}",
                serde_json::json!({
                    "out": out, "kind": "course", "seed": seed, "family": fam.name(),
                    "name": g.file.name, "summary": g.summary,
                    "replay": format!("hansel gen course --seed {seed} --family {} --out FILE", fam.name()),
                })
            );
        }
        GenCmd::World {
            seed: sa,
            course,
            family: f,
            out,
        } => {
            let (seed, fam) = sa.resolve(family(&f)?)?;
            let (course, course_label) = match &course {
                Some(c) => (builtin::course(c)?, c.clone()),
                None => {
                    let g = generate_course(seed, fam)?;
                    let label = format!("generated: --seed {seed} --family {}", fam.name());
                    (g.course, label)
                }
            };
            let g = generate_world(seed, &course)?;
            // The course in this world builds a scene (every clearance holds).
            g.scene(&course)
                .context("the generated world does not fit the course")?;
            write(&out, &g.toml)?;
            println!(
                "{}",
                serde_json::json!({
                    "out": out, "kind": "world", "seed": seed, "course": course_label,
                    "course_name": course.name, "name": g.file.name, "summary": g.summary,
                })
            );
        }
    }
    Ok(())
}
