//! The world generator: a room that fits a given course, drawn from a seed (see
//! [`super::rules`]).
//!
//! Floor: carpet tiles or concrete, of any colour the solvability rule allows
//! ([`colour::floor_distinct_from_line`]: saturation at most 0.3, or a hue at least
//! 45 deg from the line's), texture contrast, gloss and shininess over the ranges the
//! two built-in worlds span and beyond (glossy concrete up to gloss 2.5, twice the
//! factory hall's). Light: ambient 0.3 to 0.7, a sun from 35 to 85 deg of elevation,
//! 0 to 4 lamps. Four walls enclose the course's bounding box at 0.8 to 2.0 m from
//! the line; desks and cabinets, shelving, pillars and a ramp stand inside, each at
//! least 0.45 m from the line (the scene refuses less than 0.3), 0.2 m from the
//! course's obstacles and 0.1 m from each other (so that [`Scene::new`], which refuses
//! less than 0.5 m for walls and 0.3 m for other objects, accepts it; the tests and
//! `hansel gen world` build the scene to make sure).

use hansel_core::rng::{splitmix64, Rng};

use super::colour;
use super::course::shapes_near;
use super::rules;
use super::write::world_toml;
use crate::course::Course;
use crate::geometry::{Shape2, P2};
use crate::world::{
    BoxSpec, FloorMaterial, FloorSpec, LampSpec, LightingSpec, PillarSpec, WallSpec, World,
    WorldFile,
};
use crate::{Scene, SimError};

/// World draws tried before a seed is given up.
const MAX_ATTEMPTS: u32 = 200;
const GEN_OBJECT_CLEARANCE_M: f64 = rules::OBJECT_CLEARANCE_M + 0.01;
const GEN_WALL_CLEARANCE_M: f64 = rules::WALL_CLEARANCE_M + 0.01;
/// Gap between two world objects, metres.
const OBJECT_GAP_M: f64 = 0.1;

/// A generated world: the file (values as written), its text and the parsed world.
#[derive(Clone, Debug)]
pub struct GeneratedWorld {
    pub seed: u64,
    pub file: WorldFile,
    pub toml: String,
    pub world: World,
    pub summary: WorldSummary,
}

/// The draw's figures.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct WorldSummary {
    /// `carpet_tiles` or `concrete`: the world's kind in a campaign's figures.
    pub kind: String,
    pub floor_rgb: [u8; 3],
    /// HSV saturation of the floor and hue distance to the line's, degrees.
    pub floor_saturation: f64,
    pub floor_hue_distance_deg: f64,
    pub texture_contrast: f64,
    pub gloss: f64,
    pub ambient: f64,
    pub lamps: usize,
    /// Nearest wall to the line (footprint), metres.
    pub wall_clearance_m: f64,
    /// Nearest other object to the line (footprint), metres; none without objects.
    pub object_clearance_m: Option<f64>,
    pub furniture: usize,
    pub shelving: usize,
    pub pillars: usize,
    pub ramps: usize,
}

impl GeneratedWorld {
    /// The scene of `course` in this world (what a campaign runs in).
    pub fn scene(&self, course: &Course) -> Result<Scene, SimError> {
        Scene::new(course.clone(), self.world.clone())
    }
}

fn r4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}
fn r3(x: f64) -> f64 {
    (x * 1e3).round() / 1e3
}
fn r2(x: f64) -> f64 {
    (x * 1e2).round() / 1e2
}
fn r1(x: f64) -> f64 {
    (x * 10.0).round() / 10.0
}

/// The kind of a world in a campaign's figures: its floor material.
pub fn world_kind(w: &WorldFile) -> &'static str {
    match w.floor.material {
        FloorMaterial::CarpetTiles => "carpet_tiles",
        FloorMaterial::Concrete => "concrete",
    }
}

fn floor_colour(rng: &mut Rng, line: [u8; 3]) -> [u8; 3] {
    let [hl, _, _] = colour::hsv(line);
    for _ in 0..64 {
        let c = if rng.uniform() < 0.6 {
            colour::from_hsv(
                rng.range(0.0, 360.0),
                rng.range(0.0, 0.28),
                rng.range(0.3, 0.85),
            )
        } else {
            colour::from_hsv(
                hl + rng.sign() * rng.range(50.0, 180.0),
                rng.range(0.32, 0.75),
                rng.range(0.3, 0.85),
            )
        };
        if colour::floor_distinct_from_line(c, line) {
            return c;
        }
    }
    [128, 128, 128]
}

fn wall_colour(rng: &mut Rng) -> [u8; 3] {
    colour::from_hsv(
        rng.range(0.0, 360.0),
        rng.range(0.0, 0.4),
        rng.range(0.45, 0.9),
    )
}

/// The room: inner bounds (lo, hi) and the four walls around it.
fn walls(rng: &mut Rng, course: &Course) -> (P2, P2, Vec<WallSpec>, f64) {
    let (lo, hi) = course.bounds();
    let height = r2(rng.range(2.0, 4.0));
    let thickness = r3(rng.range(0.1, 0.25));
    let mut margin = || r2(GEN_WALL_CLEARANCE_M + thickness / 2.0 + rng.range(0.02, 1.2));
    // Wall centre lines: left, bottom, right, top.
    let (x0, y0) = (r4(lo[0] - margin()), r4(lo[1] - margin()));
    let (x1, y1) = (r4(hi[0] + margin()), r4(hi[1] + margin()));
    let corners = [[x0, y0], [x1, y0], [x1, y1], [x0, y1]];
    let walls = (0..4)
        .map(|k| WallSpec {
            from: corners[k],
            to: corners[(k + 1) % 4],
            height_m: height,
            thickness_m: thickness,
            rgb: wall_colour(rng),
        })
        .collect();
    let inset = thickness / 2.0;
    (
        [x0 + inset, y0 + inset],
        [x1 - inset, y1 - inset],
        walls,
        height,
    )
}

fn box_shape(b: &BoxSpec) -> Shape2 {
    Shape2::Rect(crate::world::box_rect(b))
}

/// True when `s` lies inside the room with a 5 cm margin.
fn inside(s: &Shape2, lo: P2, hi: P2) -> bool {
    let m = 0.05;
    let pts: Vec<P2> = match s {
        Shape2::Rect(r) => r.corners().to_vec(),
        Shape2::Circle { centre, radius } => vec![
            [centre[0] - radius, centre[1] - radius],
            [centre[0] + radius, centre[1] + radius],
        ],
    };
    pts.iter()
        .all(|p| p[0] >= lo[0] + m && p[0] <= hi[0] - m && p[1] >= lo[1] + m && p[1] <= hi[1] - m)
}

/// Objects placed so far, and the rules a new one must keep.
struct Placer<'a> {
    course: &'a Course,
    obstacles: Vec<Shape2>,
    placed: Vec<Shape2>,
    lo: P2,
    hi: P2,
}

impl Placer<'_> {
    fn fits(&self, s: &Shape2) -> bool {
        inside(s, self.lo, self.hi)
            && s.distance_to_polyline(&self.course.line) >= GEN_OBJECT_CLEARANCE_M
            && !self
                .obstacles
                .iter()
                .any(|o| shapes_near(o, s, rules::OBJECT_OBSTACLE_GAP_M))
            && !self.placed.iter().any(|o| shapes_near(o, s, OBJECT_GAP_M))
    }

    fn spot(&self, rng: &mut Rng) -> P2 {
        [
            r4(rng.range(self.lo[0], self.hi[0])),
            r4(rng.range(self.lo[1], self.hi[1])),
        ]
    }

    /// A box of `size` at a free spot, yaw 0 or 90 deg (or any, with `any_yaw`).
    fn place_box(
        &mut self,
        rng: &mut Rng,
        size: [f64; 3],
        any_yaw: bool,
        rgb: [u8; 3],
    ) -> Option<BoxSpec> {
        for _ in 0..80 {
            let yaw_deg = if any_yaw {
                r1(rng.range(0.0, 180.0))
            } else if rng.uniform() < 0.5 {
                0.0
            } else {
                90.0
            };
            let b = BoxSpec {
                at: self.spot(rng),
                size,
                yaw_deg,
                rgb,
            };
            let s = box_shape(&b);
            if self.fits(&s) {
                self.placed.push(s);
                return Some(b);
            }
        }
        None
    }
}

fn draw(seed: u64, course: &Course, rng: &mut Rng) -> WorldFile {
    let material = if rng.uniform() < 0.5 {
        FloorMaterial::CarpetTiles
    } else {
        FloorMaterial::Concrete
    };
    let floor = match material {
        FloorMaterial::CarpetTiles => FloorSpec {
            material,
            rgb: floor_colour(rng, course.line_rgb),
            tile_m: r2(rng.range(0.3, 0.8)),
            texture_contrast: r3(rng.range(0.1, 0.8)),
            gloss: if rng.uniform() < 0.7 {
                0.0
            } else {
                r3(rng.range(0.0, 0.4))
            },
            shininess: r1(rng.range(5.0, 60.0)),
        },
        FloorMaterial::Concrete => FloorSpec {
            material,
            rgb: floor_colour(rng, course.line_rgb),
            tile_m: r2(rng.range(1.0, 4.0)),
            texture_contrast: r3(rng.range(0.02, 0.35)),
            gloss: r3(rng.range(0.0, 2.5)),
            shininess: r1(rng.range(5.0, 60.0)),
        },
    };
    let (lo, hi, walls, height) = walls(rng, course);
    let ambient = r3(rng.range(rules::AMBIENT.0, rules::AMBIENT.1));
    let (az, el) = (
        rng.range(0.0, std::f64::consts::TAU),
        rng.range(35f64, 85.0).to_radians(),
    );
    let sun_direction = [
        r3(el.cos() * az.cos()),
        r3(el.cos() * az.sin()),
        r3(el.sin()),
    ];
    // Keep the floor's diffuse light within what the built-in worlds reach (about 1.3).
    let sun = r3(rng.range(0.1, 0.45).min((1.0 - ambient).max(0.1)));
    let n_lamps = rules::LAMPS.0 + rng.below((rules::LAMPS.1 - rules::LAMPS.0 + 1) as u64) as usize;
    let budget = (1.3 - ambient - sun * sun_direction[2]).max(0.1) / 0.6;
    let mut lamps: Vec<LampSpec> = (0..n_lamps)
        .map(|_| LampSpec {
            at: [
                r3(rng.range(lo[0], hi[0])),
                r3(rng.range(lo[1], hi[1])),
                r2(rng.range(2.4, 4.0)),
            ],
            intensity: rng.range(0.05, 0.45),
        })
        .collect();
    let total: f64 = lamps.iter().map(|l| l.intensity).sum();
    let k = if total > budget { budget / total } else { 1.0 };
    for l in lamps.iter_mut() {
        l.intensity = r3(l.intensity * k).max(0.01);
    }
    let mut placer = Placer {
        course,
        obstacles: course.obstacles.iter().map(|o| o.footprint()).collect(),
        placed: Vec::new(),
        lo,
        hi,
    };
    let mut furniture = Vec::new();
    for _ in 0..rng.below(5) {
        let size = [
            r3(rng.range(0.4, 1.4)),
            r3(rng.range(0.4, 0.9)),
            r3(rng.range(0.5, 1.2)),
        ];
        let any_yaw = rng.uniform() < 0.25;
        let rgb = colour::draw_any_colour(rng);
        if let Some(b) = placer.place_box(rng, size, any_yaw, rgb) {
            furniture.push(b);
        }
    }
    let mut shelving = Vec::new();
    for _ in 0..rng.below(3) {
        let size = [
            r3(rng.range(1.0, 3.0)),
            r3(rng.range(0.4, 0.7)),
            r3(rng.range(1.5, 2.4)),
        ];
        let rgb = colour::draw_any_colour(rng);
        if let Some(b) = placer.place_box(rng, size, false, rgb) {
            shelving.push(b);
        }
    }
    let mut pillars = Vec::new();
    for _ in 0..rng.below(4) {
        let radius_m = r3(rng.range(0.1, 0.25));
        let rgb = wall_colour(rng);
        for _ in 0..80 {
            let p = PillarSpec {
                at: placer.spot(rng),
                radius_m,
                height_m: height,
                rgb,
            };
            let s = Shape2::Circle {
                centre: p.at,
                radius: p.radius_m,
            };
            if placer.fits(&s) {
                placer.placed.push(s);
                pillars.push(p);
                break;
            }
        }
    }
    let mut ramps = Vec::new();
    if rng.uniform() < 0.3 {
        let size = [
            r3(rng.range(0.8, 1.4)),
            r3(rng.range(0.5, 0.9)),
            r3(rng.range(0.1, 0.25)),
        ];
        let rgb = colour::draw_any_colour(rng);
        if let Some(b) = placer.place_box(rng, size, true, rgb) {
            ramps.push(b);
        }
    }
    WorldFile {
        name: format!("gen-world-{seed}"),
        texture_seed: splitmix64(seed ^ 0x7465_7874) >> 33,
        floor,
        lighting: LightingSpec {
            ambient,
            sun_direction,
            sun,
            lamps,
        },
        walls,
        furniture,
        shelving,
        pillars,
        ramps,
    }
}

/// Draws the world for `course` from `seed`: the same arguments give the same file,
/// byte for byte. Its objects keep more than the clearances [`Scene::new`] demands;
/// [`GeneratedWorld::scene`] builds the scene (a few hundred milliseconds: textures).
pub fn generate_world(seed: u64, course: &Course) -> Result<GeneratedWorld, SimError> {
    let mut rng = Rng::derive(seed, 0x77_6F72_6C64);
    let name = format!("generated world (seed {seed})");
    let mut last_err = None;
    for _ in 0..MAX_ATTEMPTS {
        let file = draw(seed, course, &mut rng);
        let footprints: Vec<(bool, Shape2)> = file
            .walls
            .iter()
            .map(|w| (true, Shape2::Rect(crate::world::wall_rect(w))))
            .chain(
                file.furniture
                    .iter()
                    .chain(&file.shelving)
                    .chain(&file.ramps)
                    .map(|b| (false, box_shape(b))),
            )
            .chain(file.pillars.iter().map(|p| {
                (
                    false,
                    Shape2::Circle {
                        centre: p.at,
                        radius: p.radius_m,
                    },
                )
            }))
            .collect();
        let d = |s: &Shape2| s.distance_to_polyline(&course.line);
        let wall_clearance_m = footprints
            .iter()
            .filter(|(w, _)| *w)
            .map(|(_, s)| d(s))
            .fold(f64::INFINITY, f64::min);
        let object_clearance_m = footprints
            .iter()
            .filter(|(w, _)| !*w)
            .map(|(_, s)| d(s))
            .reduce(f64::min);
        // The scene's own rule (walls 0.5 m, other objects 0.3 m), kept with margin.
        if wall_clearance_m < GEN_WALL_CLEARANCE_M
            || object_clearance_m.is_some_and(|d| d < GEN_OBJECT_CLEARANCE_M)
        {
            continue;
        }
        let header = vec![format!(
            "Generated by `hansel gen world --seed {seed}` for course `{}` (PROTOCOL.md section 7).",
            course.name
        )];
        let toml = world_toml(&file, &header);
        let world = match World::from_toml(&name, &toml) {
            Ok(w) => w,
            Err(e) => {
                last_err = Some(e);
                continue;
            }
        };
        let [_, sf, _] = colour::hsv(file.floor.rgb);
        let summary = WorldSummary {
            kind: world_kind(&file).to_owned(),
            floor_rgb: file.floor.rgb,
            floor_saturation: sf,
            floor_hue_distance_deg: colour::hue_distance_deg(
                colour::hsv(file.floor.rgb)[0],
                colour::hsv(course.line_rgb)[0],
            ),
            texture_contrast: file.floor.texture_contrast,
            gloss: file.floor.gloss,
            ambient: file.lighting.ambient,
            lamps: file.lighting.lamps.len(),
            wall_clearance_m,
            object_clearance_m,
            furniture: file.furniture.len(),
            shelving: file.shelving.len(),
            pillars: file.pillars.len(),
            ramps: file.ramps.len(),
        };
        return Ok(GeneratedWorld {
            seed,
            file,
            toml,
            world,
            summary,
        });
    }
    Err(last_err.unwrap_or_else(|| {
        SimError::Param(format!(
            "no world found for seed {seed} around course `{}`",
            course.name
        ))
    }))
}
