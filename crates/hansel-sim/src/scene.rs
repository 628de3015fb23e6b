//! A scene: one course painted in one world, compiled for rendering and collision.
//!
//! Compiling does the per-world work once (textures, the painted line's distance field,
//! the floor's light map), so that rendering a frame costs only per-pixel lookups.
//! Scenes are immutable and shared (`Arc`) between the episodes of a campaign.

use crate::course::{Course, Obstacle};
use crate::geometry::{Shape2, P2};
use crate::texture::{self, fast_floor, Texture};
use crate::world::{self, FloorMaterial, World};
use crate::SimError;

/// How a surface is coloured beyond its base colour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Material {
    /// Base colour with the surface texture at the given strength.
    Textured(f32),
    /// Shelving: dark uprights, orange beams and cargo of many colours.
    Shelving,
    /// A traffic cone: base colour with a white reflective band.
    ConeStripes,
}

/// The solid geometry of a primitive.
#[derive(Clone, Debug, PartialEq)]
pub enum Solid {
    /// Intersection of half-spaces `n . p <= d` (`[nx, ny, nz, d]`, n of unit length).
    Convex { planes: Vec<[f32; 4]> },
    /// Vertical cylinder standing on the floor.
    Cylinder {
        centre: [f32; 2],
        radius: f32,
        height: f32,
    },
    /// Upright cone standing on the floor.
    Cone {
        centre: [f32; 2],
        radius: f32,
        height: f32,
    },
}

/// Where a primitive comes from: its footprint collides as that kind of object.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Origin {
    World,
    CourseObstacle(usize),
    /// Placed by a fault (PROTOCOL.md section 4, `obstacle`).
    Dynamic,
}

/// A renderable object.
#[derive(Clone, Debug, PartialEq)]
pub struct Prim {
    pub solid: Solid,
    pub rgb: [f32; 3],
    pub material: Material,
    /// World-space bounds, for screen-space culling.
    pub lo: [f32; 3],
    pub hi: [f32; 3],
    /// Local frame for texture coordinates: centre and yaw (cos, sin).
    pub frame: [f32; 4],
    pub origin: Origin,
    pub footprint: Shape2,
}

fn rgbf(c: [u8; 3]) -> [f32; 3] {
    [
        c[0] as f32 / 255.0,
        c[1] as f32 / 255.0,
        c[2] as f32 / 255.0,
    ]
}

impl Prim {
    /// An oriented box standing on the floor (`size` = x, y, z extents, metres).
    pub fn cuboid(
        centre: P2,
        size: [f64; 3],
        yaw: f64,
        rgb: [u8; 3],
        material: Material,
        origin: Origin,
    ) -> Prim {
        Prim::wedge_or_box(centre, size, yaw, rgb, material, origin, false)
    }

    /// A ramp: like a box, but its top rises from 0 at local -x to `size[2]` at +x.
    pub fn ramp(centre: P2, size: [f64; 3], yaw: f64, rgb: [u8; 3], origin: Origin) -> Prim {
        Prim::wedge_or_box(
            centre,
            size,
            yaw,
            rgb,
            Material::Textured(0.5),
            origin,
            true,
        )
    }

    fn wedge_or_box(
        centre: P2,
        size: [f64; 3],
        yaw: f64,
        rgb: [u8; 3],
        material: Material,
        origin: Origin,
        wedge: bool,
    ) -> Prim {
        let (s, c) = yaw.sin_cos();
        let (hx, hy, h) = (size[0] / 2.0, size[1] / 2.0, size[2]);
        let ex = [c, s];
        let ey = [-s, c];
        let dot = |a: [f64; 2], b: P2| a[0] * b[0] + a[1] * b[1];
        let mut planes = vec![
            [ex[0], ex[1], 0.0, dot(ex, centre) + hx],
            [-ex[0], -ex[1], 0.0, -dot(ex, centre) + hx],
            [ey[0], ey[1], 0.0, dot(ey, centre) + hy],
            [-ey[0], -ey[1], 0.0, -dot(ey, centre) + hy],
            [0.0, 0.0, -1.0, 0.0],
        ];
        if wedge {
            // z <= k (x_local + hx), k = h / (2 hx): the sloped top.
            let k = h / (2.0 * hx);
            let n = [-k * ex[0], -k * ex[1], 1.0];
            let d = k * (hx - dot(ex, centre));
            let l = (n[0] * n[0] + n[1] * n[1] + 1.0).sqrt();
            planes.push([n[0] / l, n[1] / l, n[2] / l, d / l]);
        } else {
            planes.push([0.0, 0.0, 1.0, h]);
        }
        let rect = crate::geometry::Rect {
            centre,
            half: [hx, hy],
            yaw,
        };
        let corners = rect.corners();
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for p in corners {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k] as f32);
                hi[k] = hi[k].max(p[k] as f32);
            }
        }
        lo[2] = 0.0;
        hi[2] = h as f32;
        Prim {
            solid: Solid::Convex {
                planes: planes
                    .into_iter()
                    .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32, p[3] as f32])
                    .collect(),
            },
            rgb: rgbf(rgb),
            material,
            lo,
            hi,
            frame: [centre[0] as f32, centre[1] as f32, c as f32, s as f32],
            origin,
            footprint: Shape2::Rect(rect),
        }
    }

    pub fn cylinder(centre: P2, radius: f64, height: f64, rgb: [u8; 3], origin: Origin) -> Prim {
        Prim::round(
            Solid::Cylinder {
                centre: [centre[0] as f32, centre[1] as f32],
                radius: radius as f32,
                height: height as f32,
            },
            centre,
            radius,
            height,
            rgb,
            Material::Textured(0.4),
            origin,
        )
    }

    pub fn cone(centre: P2, radius: f64, height: f64, rgb: [u8; 3], origin: Origin) -> Prim {
        Prim::round(
            Solid::Cone {
                centre: [centre[0] as f32, centre[1] as f32],
                radius: radius as f32,
                height: height as f32,
            },
            centre,
            radius,
            height,
            rgb,
            Material::ConeStripes,
            origin,
        )
    }

    fn round(
        solid: Solid,
        centre: P2,
        radius: f64,
        height: f64,
        rgb: [u8; 3],
        material: Material,
        origin: Origin,
    ) -> Prim {
        let (cx, cy, r) = (centre[0] as f32, centre[1] as f32, radius as f32);
        Prim {
            solid,
            rgb: rgbf(rgb),
            material,
            lo: [cx - r, cy - r, 0.0],
            hi: [cx + r, cy + r, height as f32],
            frame: [cx, cy, 1.0, 0.0],
            origin,
            footprint: Shape2::Circle { centre, radius },
        }
    }

    pub fn from_obstacle(o: &Obstacle, origin: Origin) -> Prim {
        match o {
            Obstacle::Box {
                centre,
                size_m,
                yaw,
                rgb,
            } => Prim::cuboid(
                *centre,
                *size_m,
                *yaw,
                *rgb,
                Material::Textured(0.35),
                origin,
            ),
            Obstacle::Cone {
                centre,
                base_diameter_m,
                height_m,
                rgb,
            } => Prim::cone(*centre, base_diameter_m / 2.0, *height_m, *rgb, origin),
        }
    }
}

/// The painted line as a distance field on a floor grid: distance from each cell
/// centre to the line's centre (capped), and the arc length of the nearest point.
#[derive(Clone, Debug)]
pub struct PaintField {
    pub origin: [f32; 2],
    pub cell_m: f32,
    inv_cell_m: f32,
    pub nx: usize,
    pub ny: usize,
    pub dist_m: Vec<f32>,
    pub arc_m: Vec<f32>,
    /// Coarse cells (`NEAR_CELL` fine cells a side) that hold any paint: most of the
    /// floor is far from the line and skips the fine field.
    near: Vec<bool>,
    near_nx: usize,
    /// `near` dilated by one coarse cell, with a border of one cell all round: false
    /// at a point means that nothing within one coarse cell of it is near the line.
    near_dilated: Vec<bool>,
    near_ny: usize,
}

/// Fine cells per side of a coarse cell of [`PaintField`]'s near-line map.
const NEAR_CELL: usize = 16;

/// Distances beyond this are stored as this (they only matter near the line).
const PAINT_CAP_M: f32 = 0.1;

impl PaintField {
    fn build(course: &Course, cell_m: f32) -> PaintField {
        let (lo, hi) = course.bounds();
        let margin = 0.25;
        let origin = [(lo[0] - margin) as f32, (lo[1] - margin) as f32];
        let nx = (((hi[0] - lo[0]) + 2.0 * margin) as f32 / cell_m).ceil() as usize + 1;
        let ny = (((hi[1] - lo[1]) + 2.0 * margin) as f32 / cell_m).ceil() as usize + 1;
        let mut dist = vec![PAINT_CAP_M; nx * ny];
        let mut arc = vec![0f32; nx * ny];
        let reach = PAINT_CAP_M as f64 + cell_m as f64;
        for (i, a, b) in course.line.segments() {
            let seg_len = course.line.cum[i + 1] - course.line.cum[i];
            let x0 = ((a[0].min(b[0]) - reach - origin[0] as f64) / cell_m as f64)
                .floor()
                .max(0.0) as usize;
            let x1 = (((a[0].max(b[0]) + reach - origin[0] as f64) / cell_m as f64).ceil()
                as usize)
                .min(nx - 1);
            let y0 = ((a[1].min(b[1]) - reach - origin[1] as f64) / cell_m as f64)
                .floor()
                .max(0.0) as usize;
            let y1 = (((a[1].max(b[1]) + reach - origin[1] as f64) / cell_m as f64).ceil()
                as usize)
                .min(ny - 1);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let p = [
                        origin[0] as f64 + x as f64 * cell_m as f64,
                        origin[1] as f64 + y as f64 * cell_m as f64,
                    ];
                    let (t, d2) = crate::geometry::closest_on_segment(p, a, b);
                    let d = d2.sqrt() as f32;
                    let k = y * nx + x;
                    if d < dist[k] {
                        dist[k] = d;
                        arc[k] = (course.line.cum[i] + t * seg_len) as f32;
                    }
                }
            }
        }
        let near_nx = nx / NEAR_CELL + 1;
        let near_ny = ny / NEAR_CELL + 1;
        let mut near = vec![false; near_nx * near_ny];
        for y in 0..ny {
            for x in 0..nx {
                if dist[y * nx + x] < PAINT_CAP_M {
                    near[(y / NEAR_CELL) * near_nx + x / NEAR_CELL] = true;
                }
            }
        }
        let (dx, dy) = (near_nx + 2, near_ny + 2);
        let mut near_dilated = vec![false; dx * dy];
        for y in 0..near_ny {
            for x in 0..near_nx {
                if near[y * near_nx + x] {
                    for yy in y..y + 3 {
                        for xx in x..x + 3 {
                            near_dilated[yy * dx + xx] = true;
                        }
                    }
                }
            }
        }
        PaintField {
            origin,
            cell_m,
            inv_cell_m: 1.0 / cell_m,
            nx,
            ny,
            dist_m: dist,
            arc_m: arc,
            near,
            near_nx,
            near_dilated,
            near_ny,
        }
    }

    /// Side of the coarse cells of the near-line map, metres.
    #[inline(always)]
    pub fn coarse_cell_m(&self) -> f32 {
        self.cell_m * NEAR_CELL as f32
    }

    /// False where every point within [`PaintField::coarse_cell_m`] of (x, y) is
    /// certainly not [`PaintField::near`] the line: a run of pixels shorter than that
    /// on the floor needs no paint if its first point is not `near_run`.
    #[inline(always)]
    pub fn near_run(&self, x: f32, y: f32) -> bool {
        let s = self.inv_cell_m * (1.0 / NEAR_CELL as f32);
        let cx = fast_floor((x - self.origin[0]) * s);
        let cy = fast_floor((y - self.origin[1]) * s);
        let (nx, ny) = (self.near_nx as i32, self.near_ny as i32);
        if cx < -1 || cy < -1 || cx > nx || cy > ny {
            return false;
        }
        self.near_dilated[((cy + 1) * (nx + 2) + cx + 1) as usize]
    }

    /// False where (x, y) is certainly farther than the cap from the line.
    #[inline(always)]
    pub fn near(&self, x: f32, y: f32) -> bool {
        let gx = (x - self.origin[0]) * self.inv_cell_m;
        let gy = (y - self.origin[1]) * self.inv_cell_m;
        if !(gx >= 0.0 && gy >= 0.0 && gx < self.nx as f32 && gy < self.ny as f32) {
            return false;
        }
        self.near[(gy as usize / NEAR_CELL) * self.near_nx + gx as usize / NEAR_CELL]
    }

    /// Distance to the line centre (bilinear) and the nearest arc length at (x, y).
    #[inline(always)]
    pub fn sample(&self, x: f32, y: f32) -> (f32, f32) {
        let gx = (x - self.origin[0]) * self.inv_cell_m;
        let gy = (y - self.origin[1]) * self.inv_cell_m;
        if !(gx >= 0.0 && gy >= 0.0 && gx < (self.nx - 1) as f32 && gy < (self.ny - 1) as f32) {
            return (PAINT_CAP_M, 0.0);
        }
        let ix = gx as usize;
        let iy = gy as usize;
        let fx = gx - ix as f32;
        let fy = gy - iy as f32;
        let k = iy * self.nx + ix;
        let d = &self.dist_m;
        let top = d[k] + (d[k + 1] - d[k]) * fx;
        let bot = d[k + self.nx] + (d[k + self.nx + 1] - d[k + self.nx]) * fx;
        let near = if fx < 0.5 { 0 } else { 1 } + if fy < 0.5 { 0 } else { self.nx };
        (top + (bot - top) * fy, self.arc_m[k + near])
    }
}

/// The floor's diffuse light (ambient + sun + lamps) on a coarse grid.
#[derive(Clone, Debug)]
pub struct LightMap {
    origin: [f32; 2],
    cell_m: f32,
    nx: usize,
    ny: usize,
    light: Vec<f32>,
}

impl LightMap {
    #[inline]
    pub fn sample(&self, x: f32, y: f32) -> f32 {
        let gx = ((x - self.origin[0]) / self.cell_m).clamp(0.0, (self.nx - 2) as f32);
        let gy = ((y - self.origin[1]) / self.cell_m).clamp(0.0, (self.ny - 2) as f32);
        let ix = gx as usize;
        let iy = gy as usize;
        let fx = gx - ix as f32;
        let fy = gy - iy as f32;
        let k = iy * self.nx + ix;
        let l = &self.light;
        let top = l[k] + (l[k + 1] - l[k]) * fx;
        let bot = l[k + self.nx] + (l[k + self.nx + 1] - l[k + self.nx]) * fx;
        top + (bot - top) * fy
    }
}

/// A lamp, with the falloff the light map and the highlight both use.
#[derive(Clone, Copy, Debug)]
pub struct Lamp {
    pub at: [f32; 3],
    pub intensity: f32,
}

impl Lamp {
    /// Diffuse light at `p` on a surface with normal `n`.
    #[inline]
    pub fn diffuse(&self, p: [f32; 3], n: [f32; 3]) -> f32 {
        let l = [self.at[0] - p[0], self.at[1] - p[1], self.at[2] - p[2]];
        let d2 = l[0] * l[0] + l[1] * l[1] + l[2] * l[2];
        let inv = 1.0 / d2.sqrt();
        let cos = (l[0] * n[0] + l[1] * n[1] + l[2] * n[2]) * inv;
        self.intensity * cos.max(0.0) * self.falloff(d2)
    }
    #[inline]
    pub fn falloff(&self, d2: f32) -> f32 {
        1.0 / (1.0 + d2 / 16.0)
    }
}

/// A course in a world, ready to render.
#[derive(Clone, Debug)]
pub struct Scene {
    pub course: Course,
    pub world: World,
    pub prims: Vec<Prim>,
    pub floor_rgb: [f32; 3],
    pub floor_material: FloorMaterial,
    pub floor_tile_m: f32,
    pub floor_gloss: f32,
    pub paint_rgb: [f32; 3],
    pub paint_half_width_m: f32,
    pub floor_texture: Texture,
    pub surface_texture: Texture,
    pub paint: PaintField,
    pub light: LightMap,
    pub ambient: f32,
    pub sun: f32,
    pub sun_dir: [f32; 3],
    pub lamps: Vec<Lamp>,
    /// (n . h)^shininess, tabulated over n . h in [0, 1].
    pub specular_lut: Vec<f32>,
    pub texture_seed: u64,
}

/// Smallest distance between the footprint of a world object and the course line:
/// walls keep PROTOCOL.md's 0.5 m, everything else keeps clear of the robot's path.
const WALL_CLEARANCE_M: f64 = 0.5;
const OBJECT_CLEARANCE_M: f64 = 0.3;

impl Scene {
    pub fn new(course: Course, world: World) -> Result<Scene, SimError> {
        let spec = &world.spec;
        // Every world object, with the clearance it must keep from the course's line.
        let mut world_objects: Vec<(String, Prim, f64)> = Vec::new();
        for (i, w) in spec.walls.iter().enumerate() {
            let r = world::wall_rect(w);
            let size = [2.0 * r.half[0], 2.0 * r.half[1], w.height_m];
            let p = Prim::cuboid(
                r.centre,
                size,
                r.yaw,
                w.rgb,
                Material::Textured(1.0),
                Origin::World,
            );
            world_objects.push((format!("wall[{i}]"), p, WALL_CLEARANCE_M));
        }
        let boxes = [
            ("furniture", &spec.furniture, Material::Textured(0.6)),
            ("shelving", &spec.shelving, Material::Shelving),
        ];
        for (what, list, material) in boxes {
            for (i, b) in list.iter().enumerate() {
                let p = Prim::cuboid(
                    b.at,
                    b.size,
                    b.yaw_deg.to_radians(),
                    b.rgb,
                    material,
                    Origin::World,
                );
                world_objects.push((format!("{what}[{i}]"), p, OBJECT_CLEARANCE_M));
            }
        }
        for (i, b) in spec.ramps.iter().enumerate() {
            let p = Prim::ramp(b.at, b.size, b.yaw_deg.to_radians(), b.rgb, Origin::World);
            world_objects.push((format!("ramp[{i}]"), p, OBJECT_CLEARANCE_M));
        }
        for (i, c) in spec.pillars.iter().enumerate() {
            let p = Prim::cylinder(c.at, c.radius_m, c.height_m, c.rgb, Origin::World);
            world_objects.push((format!("pillar[{i}]"), p, OBJECT_CLEARANCE_M));
        }
        let mut prims = Vec::with_capacity(world_objects.len() + course.obstacles.len());
        for (name, p, clearance) in world_objects {
            check_clearance(&world, &course, &name, &p.footprint, clearance)?;
            prims.push(p);
        }
        for (i, o) in course.obstacles.iter().enumerate() {
            prims.push(Prim::from_obstacle(o, Origin::CourseObstacle(i)));
        }
        let l = &spec.lighting;
        let lamps: Vec<Lamp> = l
            .lamps
            .iter()
            .map(|m| Lamp {
                at: [m.at[0] as f32, m.at[1] as f32, m.at[2] as f32],
                intensity: m.intensity as f32,
            })
            .collect();
        let sun_dir = [
            world.sun_dir[0] as f32,
            world.sun_dir[1] as f32,
            world.sun_dir[2] as f32,
        ];
        let light = light_map(
            &course,
            &prims,
            l.ambient as f32,
            l.sun as f32 * sun_dir[2],
            &lamps,
        );
        let shininess = spec.floor.shininess as f32;
        let specular_lut = (0..=1024)
            .map(|i| (i as f32 / 1024.0).powf(shininess))
            .collect();
        let seed = spec.texture_seed;
        Ok(Scene {
            floor_rgb: rgbf(spec.floor.rgb),
            floor_material: spec.floor.material,
            floor_tile_m: spec.floor.tile_m as f32,
            floor_gloss: spec.floor.gloss as f32,
            paint_rgb: rgbf(course.line_rgb),
            paint_half_width_m: course.line_width_m as f32 / 2.0,
            floor_texture: texture::floor_texture(
                spec.floor.material,
                spec.floor.texture_contrast as f32,
                seed,
            ),
            surface_texture: texture::surface_texture(seed),
            paint: PaintField::build(&course, 0.005),
            light,
            ambient: l.ambient as f32,
            sun: l.sun as f32,
            sun_dir,
            lamps,
            specular_lut,
            texture_seed: seed,
            prims,
            course,
            world,
        })
    }

    /// Every static footprint the robot can collide with, named for event logs.
    pub fn collision_shapes(&self) -> impl Iterator<Item = &Prim> {
        self.prims.iter()
    }
}

fn check_clearance(
    world: &World,
    course: &Course,
    what: &str,
    s: &Shape2,
    min: f64,
) -> Result<(), SimError> {
    let d = s.distance_to_polyline(&course.line);
    if d < min {
        return Err(SimError::file(
            &world.file,
            what,
            format!(
                "stands {d:.2} m from the line of course `{}`; it must keep at least {min} m",
                course.name
            ),
        ));
    }
    Ok(())
}

fn light_map(
    course: &Course,
    prims: &[Prim],
    ambient: f32,
    sun_floor: f32,
    lamps: &[Lamp],
) -> LightMap {
    let (mut lo, mut hi) = course.bounds();
    for p in prims {
        lo = [lo[0].min(p.lo[0] as f64), lo[1].min(p.lo[1] as f64)];
        hi = [hi[0].max(p.hi[0] as f64), hi[1].max(p.hi[1] as f64)];
    }
    let cell_m = 0.1f32;
    let origin = [lo[0] as f32 - 1.0, lo[1] as f32 - 1.0];
    let nx = ((hi[0] - lo[0]) as f32 / cell_m).ceil() as usize + 22;
    let ny = ((hi[1] - lo[1]) as f32 / cell_m).ceil() as usize + 22;
    let mut light = vec![0f32; nx * ny];
    for y in 0..ny {
        for x in 0..nx {
            let p = [
                origin[0] + x as f32 * cell_m,
                origin[1] + y as f32 * cell_m,
                0.0,
            ];
            light[y * nx + x] = ambient
                + sun_floor
                + lamps
                    .iter()
                    .map(|l| l.diffuse(p, [0.0, 0.0, 1.0]))
                    .sum::<f32>();
        }
    }
    LightMap {
        origin,
        cell_m,
        nx,
        ny,
        light,
    }
}

/// The cone's white reflective band, as fractions of its height.
pub(crate) const CONE_BAND: (f32, f32) = (0.45, 0.65);
