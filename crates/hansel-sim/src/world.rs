//! Worlds: the room a course is painted in (PROTOCOL.md section 2). A world is a TOML
//! file (schema in `docs/world-format.md`); the built-in `office` and `factory_hall` are
//! such files. World coordinates are the course's: floor z = 0, x right, y forward.

use serde::Deserialize;

use crate::geometry::{Rect, Shape2, P2};
use crate::SimError;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FloorMaterial {
    /// Matte carpet tiles: tile seams and fine fibre texture (many corners for VO).
    CarpetTiles,
    /// Glossy concrete: low-frequency mottling, little fine texture, specular highlights.
    Concrete,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorSpec {
    pub material: FloorMaterial,
    pub rgb: [u8; 3],
    /// Carpet tile size or concrete slab size, metres.
    #[serde(default = "default_tile")]
    pub tile_m: f64,
    /// Strength of the fine texture, 0 (none) to 1.
    pub texture_contrast: f64,
    /// Strength of the floor's specular highlight, 0 (matte) to 5.
    #[serde(default)]
    pub gloss: f64,
    /// Blinn-Phong exponent of the highlight.
    #[serde(default = "default_shininess")]
    pub shininess: f64,
}

fn default_tile() -> f64 {
    0.5
}
fn default_shininess() -> f64 {
    30.0
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LampSpec {
    /// Position, metres (z is the height).
    pub at: [f64; 3],
    pub intensity: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightingSpec {
    /// Light reaching every surface, as a fraction of full white.
    pub ambient: f64,
    /// Direction towards the distant light (normalised on load).
    pub sun_direction: [f64; 3],
    pub sun: f64,
    #[serde(default, rename = "lamp")]
    pub lamps: Vec<LampSpec>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    pub from: [f64; 2],
    pub to: [f64; 2],
    pub height_m: f64,
    #[serde(default = "default_thickness")]
    pub thickness_m: f64,
    pub rgb: [u8; 3],
}

fn default_thickness() -> f64 {
    0.1
}

/// A box-shaped object: desk, cabinet, crate, a shelving unit.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    pub at: [f64; 2],
    pub size: [f64; 3],
    #[serde(default)]
    pub yaw_deg: f64,
    pub rgb: [u8; 3],
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PillarSpec {
    pub at: [f64; 2],
    pub radius_m: f64,
    pub height_m: f64,
    pub rgb: [u8; 3],
}

/// A wedge: `size` = [length along the slope, width, top height]; it rises along its
/// local +x axis (rotated by `yaw_deg`).
pub type RampSpec = BoxSpec;

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldFile {
    pub name: String,
    /// Seed of the procedural textures (the episode seed does not change the room).
    #[serde(default)]
    pub texture_seed: u64,
    pub floor: FloorSpec,
    pub lighting: LightingSpec,
    #[serde(default, rename = "wall")]
    pub walls: Vec<WallSpec>,
    #[serde(default, rename = "furniture")]
    pub furniture: Vec<BoxSpec>,
    #[serde(default, rename = "shelving")]
    pub shelving: Vec<BoxSpec>,
    #[serde(default, rename = "pillar")]
    pub pillars: Vec<PillarSpec>,
    #[serde(default, rename = "ramp")]
    pub ramps: Vec<RampSpec>,
}

/// A validated world.
#[derive(Clone, Debug)]
pub struct World {
    pub name: String,
    pub file: String,
    pub spec: WorldFile,
    /// `lighting.sun_direction`, normalised.
    pub sun_dir: [f64; 3],
}

fn check(file: &str, field: &str, v: f64, lo: f64, hi: f64) -> Result<(), SimError> {
    if !v.is_finite() {
        return Err(SimError::file(
            file,
            field,
            format!("{v} is not a finite number"),
        ));
    }
    if v < lo || v > hi {
        return Err(SimError::file(
            file,
            field,
            format!("{} is outside [{lo}, {hi}]", hansel_core::Shown(v)),
        ));
    }
    Ok(())
}

/// What a world file may ask of the simulator: checked before anything is built from
/// it (the light map covers every object in 10 cm cells; each object is tested by
/// every ray).
pub mod limits {
    /// Largest |coordinate| of an object, metres.
    pub const MAX_COORD_M: f64 = 100.0;
    /// Objects of each kind (walls, furniture, shelving, pillars, ramps).
    pub const MAX_OBJECTS: usize = 256;
    pub const MAX_LAMPS: usize = 64;
}

fn check_p2(file: &str, field: &str, p: [f64; 2]) -> Result<(), SimError> {
    let m = limits::MAX_COORD_M;
    check(file, field, p[0], -m, m)?;
    check(file, field, p[1], -m, m)
}

fn check_count(file: &str, field: &str, n: usize, max: usize) -> Result<(), SimError> {
    if n <= max {
        Ok(())
    } else {
        Err(SimError::file(
            file,
            field,
            format!("{n} given: at most {max}"),
        ))
    }
}

fn check_box(file: &str, what: &str, i: usize, b: &BoxSpec) -> Result<(), SimError> {
    check_p2(file, &format!("{what}[{i}].at"), b.at)?;
    for v in b.size {
        check(file, &format!("{what}[{i}].size"), v, 1e-3, 100.0)?;
    }
    check(
        file,
        &format!("{what}[{i}].yaw_deg"),
        b.yaw_deg,
        -360.0,
        360.0,
    )
}

impl World {
    pub fn from_toml(file: &str, text: &str) -> Result<World, SimError> {
        let spec: WorldFile = toml::from_str(text).map_err(|e| SimError::Parse {
            file: file.to_owned(),
            message: e.to_string(),
        })?;
        let f = &spec.floor;
        check(file, "floor.tile_m", f.tile_m, 0.05, 10.0)?;
        check(file, "floor.texture_contrast", f.texture_contrast, 0.0, 1.0)?;
        check(file, "floor.gloss", f.gloss, 0.0, 5.0)?;
        check(file, "floor.shininess", f.shininess, 1.0, 1000.0)?;
        let l = &spec.lighting;
        check(file, "lighting.ambient", l.ambient, 0.0, 2.0)?;
        check(file, "lighting.sun", l.sun, 0.0, 2.0)?;
        let n = l.sun_direction.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(n.is_finite() && n > 1e-9) || l.sun_direction[2] <= 0.0 {
            return Err(SimError::file(
                file,
                "lighting.sun_direction",
                "must point upwards (z > 0) and not be zero",
            ));
        }
        check_count(file, "lighting.lamp", l.lamps.len(), limits::MAX_LAMPS)?;
        for (what, n) in [
            ("wall", spec.walls.len()),
            ("furniture", spec.furniture.len()),
            ("shelving", spec.shelving.len()),
            ("pillar", spec.pillars.len()),
            ("ramp", spec.ramps.len()),
        ] {
            check_count(file, what, n, limits::MAX_OBJECTS)?;
        }
        for (i, lamp) in l.lamps.iter().enumerate() {
            check(
                file,
                &format!("lighting.lamp[{i}].intensity"),
                lamp.intensity,
                0.0,
                10.0,
            )?;
            check(
                file,
                &format!("lighting.lamp[{i}].at"),
                lamp.at[2],
                0.3,
                50.0,
            )?;
            check_p2(
                file,
                &format!("lighting.lamp[{i}].at"),
                [lamp.at[0], lamp.at[1]],
            )?;
        }
        for (i, w) in spec.walls.iter().enumerate() {
            check_p2(file, &format!("wall[{i}].from"), w.from)?;
            check_p2(file, &format!("wall[{i}].to"), w.to)?;
            check(file, &format!("wall[{i}].height_m"), w.height_m, 0.05, 20.0)?;
            check(
                file,
                &format!("wall[{i}].thickness_m"),
                w.thickness_m,
                0.01,
                2.0,
            )?;
            if crate::geometry::dist(w.from, w.to) < 0.01 {
                return Err(SimError::file(
                    file,
                    format!("wall[{i}].to"),
                    "a wall needs two distinct ends",
                ));
            }
        }
        for (i, b) in spec.furniture.iter().enumerate() {
            check_box(file, "furniture", i, b)?;
        }
        for (i, b) in spec.shelving.iter().enumerate() {
            check_box(file, "shelving", i, b)?;
        }
        for (i, b) in spec.ramps.iter().enumerate() {
            check_box(file, "ramp", i, b)?;
        }
        for (i, p) in spec.pillars.iter().enumerate() {
            check_p2(file, &format!("pillar[{i}].at"), p.at)?;
            check(
                file,
                &format!("pillar[{i}].radius_m"),
                p.radius_m,
                0.01,
                5.0,
            )?;
            check(
                file,
                &format!("pillar[{i}].height_m"),
                p.height_m,
                0.05,
                50.0,
            )?;
        }
        let sun_dir = [
            l.sun_direction[0] / n,
            l.sun_direction[1] / n,
            l.sun_direction[2] / n,
        ];
        Ok(World {
            name: spec.name.clone(),
            file: file.to_owned(),
            spec,
            sun_dir,
        })
    }

    /// Every object's floor footprint with a name for messages, e.g. "wall[2]".
    pub fn footprints(&self) -> Vec<(String, Shape2)> {
        let mut out = Vec::new();
        for (i, w) in self.spec.walls.iter().enumerate() {
            out.push((format!("wall[{i}]"), Shape2::Rect(wall_rect(w))));
        }
        let boxes = [
            ("furniture", &self.spec.furniture),
            ("shelving", &self.spec.shelving),
            ("ramp", &self.spec.ramps),
        ];
        for (what, list) in boxes {
            for (i, b) in list.iter().enumerate() {
                out.push((format!("{what}[{i}]"), Shape2::Rect(box_rect(b))));
            }
        }
        for (i, p) in self.spec.pillars.iter().enumerate() {
            out.push((
                format!("pillar[{i}]"),
                Shape2::Circle {
                    centre: p.at,
                    radius: p.radius_m,
                },
            ));
        }
        out
    }
}

pub(crate) fn wall_rect(w: &WallSpec) -> Rect {
    let d = crate::geometry::sub(w.to, w.from);
    let len = crate::geometry::norm(d);
    Rect {
        centre: [(w.from[0] + w.to[0]) / 2.0, (w.from[1] + w.to[1]) / 2.0],
        half: [len / 2.0, w.thickness_m / 2.0],
        yaw: d[1].atan2(d[0]),
    }
}

pub(crate) fn box_rect(b: &BoxSpec) -> Rect {
    Rect {
        centre: b.at,
        half: [b.size[0] / 2.0, b.size[1] / 2.0],
        yaw: b.yaw_deg.to_radians(),
    }
}

/// Centre of a rectangle's footprint, for callers that need only a point.
pub fn centre_of(s: &Shape2) -> P2 {
    match s {
        Shape2::Rect(r) => r.centre,
        Shape2::Circle { centre, .. } => *centre,
    }
}
