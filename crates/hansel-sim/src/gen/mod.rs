//! Random courses and worlds, reproducible from a seed (issue 15, PROTOCOL.md
//! section 7): [`generate_course`] draws a course of a [`CourseFamily`] and
//! [`generate_world`] a room that fits a given course. Both are pure functions of their
//! arguments and return the file's text as well as the parsed result; the text is an
//! ordinary course or world file (`docs/course-format.md`, `docs/world-format.md`)
//! that `Course::from_toml` / `World::from_toml` read unchanged.
//!
//! Determinism: every draw comes from [`hansel_core::rng::Rng`] streams derived from the
//! seed, and every number is written rounded (coordinates to 0.1 mm, sizes to 1 mm,
//! angles to 0.1 deg, factors to 0.001), and every check is made on the rounded values
//! as the file states them, so the same seed gives the same bytes on every machine (a
//! last-bit difference in a platform's `sin` cannot survive the rounding, short of a
//! tie at the fifth decimal).
//!
//! What the generators promise is in [`rules`]; the tests measure it on the parsed
//! files with code of their own.

pub mod colour;
pub mod course;
pub mod world;
pub mod write;

pub use course::{generate_course, GeneratedCourse};
pub use world::{generate_world, GeneratedWorld};

use hansel_core::rng::splitmix64;
use serde::{Deserialize, Serialize};

/// The course families of PROTOCOL.md section 7.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CourseFamily {
    /// Closed smooth curves, radius of curvature down to 0.25 m.
    Smooth,
    /// Sharp-cornered polygons (`smooth = false`), convex or concave.
    Polygon,
    /// Polygons with some corners rounded (`corner_radii_m`) and some sharp.
    Mixed,
}

impl CourseFamily {
    pub const ALL: [CourseFamily; 3] = [
        CourseFamily::Smooth,
        CourseFamily::Polygon,
        CourseFamily::Mixed,
    ];

    pub fn name(self) -> &'static str {
        match self {
            CourseFamily::Smooth => "smooth",
            CourseFamily::Polygon => "polygon",
            CourseFamily::Mixed => "mixed",
        }
    }

    pub fn parse(s: &str) -> Option<CourseFamily> {
        CourseFamily::ALL.into_iter().find(|f| f.name() == s)
    }

    /// The family a seed draws when none is chosen (`--family all`).
    pub fn of_seed(seed: u64) -> CourseFamily {
        CourseFamily::ALL[(splitmix64(seed ^ 0x6661_6D69_6C79) % 3) as usize]
    }
}

/// A choice of families: one, or all three.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FamilyChoice {
    All,
    One(CourseFamily),
}

impl FamilyChoice {
    /// `all`, `smooth`, `polygon` or `mixed`.
    pub fn parse(s: &str) -> Option<FamilyChoice> {
        if s == "all" {
            Some(FamilyChoice::All)
        } else {
            CourseFamily::parse(s).map(FamilyChoice::One)
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            FamilyChoice::All => "all",
            FamilyChoice::One(f) => f.name(),
        }
    }

    /// The family of a single course drawn from `seed` (`hansel gen course`).
    pub fn for_seed(self, seed: u64) -> CourseFamily {
        match self {
            FamilyChoice::All => CourseFamily::of_seed(seed),
            FamilyChoice::One(f) => f,
        }
    }

    /// The family of pair `index` of a random campaign: cycled over all three, or the
    /// one chosen.
    pub fn for_pair(self, index: usize) -> CourseFamily {
        match self {
            FamilyChoice::All => CourseFamily::ALL[index % 3],
            FamilyChoice::One(f) => f,
        }
    }
}

/// The generator seed of pair `index` of a random campaign with generator seed
/// `gen_seed`: `splitmix64(splitmix64(gen_seed) ^ splitmix64(index + 1)) >> 11` (below
/// 2^53, so any JSON reader keeps it). Course and world of the pair are both drawn
/// from it, so `hansel gen course --seed P --family F` and `hansel gen world --seed P
/// --family F` rewrite the pair's files.
pub fn pair_seed(gen_seed: u64, index: usize) -> u64 {
    splitmix64(splitmix64(gen_seed) ^ splitmix64(index as u64 + 1)) >> 11
}

/// The bounds the generators promise (PROTOCOL.md section 7, issue 15). The
/// generators draw with a small margin inside them; tests measure them on the parsed
/// files.
pub mod rules {
    /// The line's bounding box fits in this (x by y), metres.
    pub const MAX_EXTENT_M: [f64; 2] = [5.0, 4.0];
    /// Smallest radius of curvature of a smooth line, and of a rounded corner, metres.
    pub const MIN_RADIUS_M: f64 = 0.25;
    /// A bend counts as tight below this radius, metres.
    pub const TIGHT_RADIUS_M: f64 = 0.4;
    /// Smallest angle between the two segments at a sharp corner (convex or
    /// concave), degrees: the line turns by at most 180 minus this.
    pub const MIN_CORNER_DEG: f64 = 60.0;
    /// Shortest straight of a polygon (between sharp corners) or of a mixed course
    /// (between a sharp corner or a fillet's end and the next), metres.
    pub const MIN_STRAIGHT_M: f64 = 0.4;
    /// Two parts of the line farther apart than [`SELF_GAP_ARC_M`] along it keep at
    /// least this distance, metres.
    pub const MIN_SELF_GAP_M: f64 = 0.5;
    pub const SELF_GAP_ARC_M: f64 = 1.2;
    /// Line width, metres.
    pub const LINE_WIDTH_M: (f64, f64) = (0.03, 0.08);
    /// Smallest HSV saturation and value of the line's colour (sRGB, 0..1).
    pub const LINE_MIN_SATURATION: f64 = 0.6;
    pub const LINE_MIN_VALUE: f64 = 0.6;
    /// Obstacles per course.
    pub const OBSTACLES: (usize, usize) = (2, 4);
    /// Distance from an obstacle's footprint to the line's centre, metres.
    pub const OBSTACLE_EDGE_M: (f64, f64) = (0.08, 0.20);
    /// Box sides, metres.
    pub const BOX_SIDE_M: (f64, f64) = (0.1, 0.3);
    /// Cone base diameter and height, metres.
    pub const CONE_BASE_M: (f64, f64) = (0.15, 0.25);
    pub const CONE_HEIGHT_M: (f64, f64) = (0.2, 0.35);
    /// Smallest gap between two obstacles' footprints, metres.
    pub const OBSTACLE_GAP_M: f64 = 0.05;
    /// The floor is not mistakable for the line by colour: its HSV saturation is at
    /// most this, or its hue is at least [`FLOOR_MIN_HUE_DIFF_DEG`] from the line's.
    pub const FLOOR_MAX_SATURATION: f64 = 0.3;
    pub const FLOOR_MIN_HUE_DIFF_DEG: f64 = 45.0;
    /// Ambient light.
    pub const AMBIENT: (f64, f64) = (0.3, 0.7);
    /// Lamps per world.
    pub const LAMPS: (usize, usize) = (0, 4);
    /// Walls keep this far from the line (footprint to line centre), metres.
    pub const WALL_CLEARANCE_M: f64 = 0.8;
    /// Furniture, shelving, pillars and ramps keep this far from the line, metres
    /// (the scene refuses less than 0.3).
    pub const OBJECT_CLEARANCE_M: f64 = 0.45;
    /// ... and this far from the course's obstacles, metres.
    pub const OBJECT_OBSTACLE_GAP_M: f64 = 0.2;
}
