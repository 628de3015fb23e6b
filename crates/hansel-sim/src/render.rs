//! The RGB-D renderer: one ray per pixel through a pinhole camera (PROTOCOL.md
//! section 1), cast against the floor plane and the scene's primitives.
//!
//! Rays are scaled so that their camera-z component is 1: the ray parameter `t` of a
//! hit is then its z-depth, which is what the depth image holds. Primitives are culled
//! per frame by their projected bounds, so most pixels test only the floor. Colour is
//! base colour x texture x light (+ the floor's specular highlight); the line's edges
//! are anti-aliased analytically from the distance field and the pixel's footprint on
//! the floor. Sensor noise is a pure function of (seed, stamp, row): each row draws
//! from its own generator seeded by a hash of the three (see `sensor_row`), so a
//! frame is the same whatever renders it, in whatever order, row by row or all at
//! once. A row's Gaussian draws (R, G, B colour noise, sigma 2 grey levels; depth
//! noise, sigma 1.5 mm z^2) are the sums, over sqrt 2, of two windows at random
//! offsets into one table of 32768 standard normal quantiles in shuffled order (built
//! once per process, see `noise_table`): contiguous, so the sensor pass vectorises
//! with no gathers. The 0.5 % dropouts are independent per pixel, drawn as geometric
//! gaps between them. Colour and depth are rounded to nearest (colour to a byte from
//! the bits of a rounding sum, depth to units of 1/5000 m).
//!
//! Cost (the budget is 3 ms a frame on one core): rows are shaded in passes over
//! plain per-row arrays that the compiler vectorises on baseline x86-64 and aarch64
//! (floors and roundings in f32 arithmetic, no libm calls and no saturating
//! conversions in the hot loops); only the texel fetch (one load of a packed bilinear
//! quad) and the paint's distance field are scalar, and the paint is sampled only
//! near the line's edges; wide primitives are clipped per row to the columns their
//! rays can meet.

use std::sync::OnceLock;

use hansel_core::rng::{splitmix64, Rng};
use hansel_core::{Intrinsics, Pose3, RgbdFrame, Stamp, INVALID_DEPTH};

use crate::scene::{Lamp, Material, Prim, Scene, Solid, CONE_BAND};
use crate::texture::{cell_hash, fast_floor, round_fi, Level};
use crate::world::FloorMaterial;

/// The depth and colour sensor model (PROTOCOL.md section 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorModel {
    /// Valid depth range, metres; outside it a pixel is invalid.
    pub min_range_m: f32,
    pub max_range_m: f32,
    /// Depth noise sigma = coeff * z^2 (coeff in 1/m: 1.5 mm at 1 m).
    pub depth_noise_per_m2: f32,
    /// Fraction of random depth dropouts.
    pub dropout: f32,
    /// Colour noise sigma, grey levels per channel.
    pub colour_sigma: f32,
    /// Depth quantisation, units per metre (the TUM layout's 5000).
    pub depth_factor: f32,
}

impl SensorModel {
    /// PROTOCOL.md section 1.
    pub fn protocol() -> SensorModel {
        SensorModel {
            min_range_m: 0.15,
            max_range_m: 8.0,
            depth_noise_per_m2: 0.0015,
            dropout: 0.005,
            colour_sigma: 2.0,
            depth_factor: 5000.0,
        }
    }

    /// The Orbbec Astra preset: the same, but nothing nearer than 0.6 m.
    pub fn astra() -> SensorModel {
        SensorModel {
            min_range_m: 0.6,
            ..SensorModel::protocol()
        }
    }

    /// No noise and no dropouts (ground-truth rendering for tests).
    pub fn noiseless() -> SensorModel {
        SensorModel {
            depth_noise_per_m2: 0.0,
            dropout: 0.0,
            colour_sigma: 0.0,
            ..SensorModel::protocol()
        }
    }
}

/// What one frame shows beyond the static scene.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    /// T_world_camera (OpenCV camera axes).
    pub camera: &'a Pose3,
    pub stamp: Stamp,
    /// False while a `paper` fault removes the line from the image.
    pub show_line: bool,
    /// A worn stretch of line, as an arc-length interval (may wrap past the start).
    pub gap_arc_m: Option<(f64, f64)>,
    /// Obstacles placed by faults.
    pub dynamic: &'a [Prim],
    pub sensor: &'a SensorModel,
    /// Seed of the sensor noise; the stamp makes every frame's noise its own.
    pub noise_seed: u64,
}

/// Renders frames; owns its scratch buffers so that steady-state rendering allocates
/// nothing (the caller owns the output frame).
#[derive(Clone, Debug)]
pub struct Renderer {
    k: Intrinsics,
    cands: Vec<Cand>,
    row: Vec<(u16, u16, u32)>,
    /// Light and highlight at every `GRID_STEP` pixels: (diffuse light, specular).
    grid: Vec<[f32; 2]>,
    grid_row: Vec<[f32; 2]>,
    grid_w: usize,
    grid_h: usize,
    /// One row of linear colour and z-depth before the sensor model.
    rgb_row: Vec<f32>,
    z_row: Vec<f32>,
    /// 0, 1, 2, ... as f32: the column of each pixel, for loops over plain slices.
    ufs: Vec<f32>,
    bufs: RowBufs,
    /// One primitive's hits along a row (pass 2).
    hits: PrimHits,
    /// The dropout's gap distribution, for the last sensor model's dropout rate.
    gaps: Option<DropoutGaps>,
}

/// Per-row scratch of the floor and sensor passes: one plain array per quantity, so
/// that each pass is a simple loop over slices that the compiler vectorises.
#[derive(Clone, Debug, Default)]
struct RowBufs {
    /// Index of the texel quad, then the quad itself (four grey levels).
    quad: Vec<u32>,
    /// Bilinear weights.
    ax: Vec<f32>,
    ay: Vec<f32>,
    /// Tile brightness, times 0.72 on a tile seam.
    tv: Vec<f32>,
    /// Paint coverage; all zero between rows (a row clears what it painted).
    cov: Vec<f32>,
    /// Diffuse light and highlight, from the light grid.
    light: Vec<f32>,
    spec: Vec<f32>,
}

impl RowBufs {
    fn resize(&mut self, w: usize) {
        self.quad.resize(w, 0);
        self.ax.resize(w, 0.0);
        self.ay.resize(w, 0.0);
        self.tv.resize(w, 0.0);
        self.cov.resize(w, 0.0);
        self.light.resize(w, 0.0);
        self.spec.resize(w, 0.0);
    }
}

/// A primitive's hits along one row, one plain array per quantity: pixel, point,
/// normal, albedo and light so far.
#[derive(Clone, Debug, Default)]
struct PrimHits {
    u: Vec<u32>,
    p: [Vec<f32>; 3],
    n: [Vec<f32>; 3],
    albedo: Vec<[f32; 3]>,
    light: Vec<f32>,
}

impl PrimHits {
    fn clear(&mut self) {
        self.u.clear();
        self.p
            .iter_mut()
            .chain(self.n.iter_mut())
            .for_each(Vec::clear);
        self.albedo.clear();
        self.light.clear();
    }

    #[inline(always)]
    fn push(&mut self, u: usize, p: [f32; 3], n: [f32; 3], albedo: [f32; 3], light: f32) {
        self.u.push(u as u32);
        for i in 0..3 {
            self.p[i].push(p[i]);
            self.n[i].push(n[i]);
        }
        self.albedo.push(albedo);
        self.light.push(light);
    }

    /// Adds `lamp`'s diffuse light ([`Lamp::diffuse`]'s arithmetic) to every hit.
    #[inline(always)]
    fn add_lamp(&mut self, lamp: &Lamp) {
        let m = self.light.len();
        let (px, py, pz) = (&self.p[0][..m], &self.p[1][..m], &self.p[2][..m]);
        let (nx, ny, nz) = (&self.n[0][..m], &self.n[1][..m], &self.n[2][..m]);
        for k in 0..m {
            self.light[k] += lamp.diffuse([px[k], py[k], pz[k]], [nx[k], ny[k], nz[k]]);
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Cand {
    u0: u16,
    u1: u16,
    v0: u16,
    v1: u16,
    /// Nearest z-depth of the primitive's bounds: rows whose floor is nearer skip it.
    zmin: f32,
    idx: u32,
}

/// Nearest hit distance along a ray, metres of z-depth.
const NEAR: f32 = 1e-3;

struct Hit {
    t: f32,
    normal: [f32; 3],
}

#[inline]
fn dot3(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Cyrus-Beck clipping of a ray against half-spaces, each given as (num, denom) =
/// (d - n . o, n . dir): the entry distance in [NEAR, t_max] and the plane entered,
/// None where the ray misses or starts inside.
#[inline(always)]
fn cyrus_beck(halfspaces: impl Iterator<Item = (f32, f32)>, t_max: f32) -> Option<(f32, usize)> {
    let (mut t0, mut t1) = (NEAR, t_max);
    let mut face = usize::MAX;
    for (k, (num, denom)) in halfspaces.enumerate() {
        if denom.abs() < 1e-12 {
            if num < 0.0 {
                return None;
            }
            continue;
        }
        let t = num / denom;
        if denom < 0.0 {
            if t > t0 {
                t0 = t;
                face = k;
            }
        } else if t < t1 {
            t1 = t;
        }
        if t0 > t1 {
            return None;
        }
    }
    if face == usize::MAX {
        return None; // the camera is inside
    }
    Some((t0, face))
}

/// The nearest hit of a ray with a solid within `t_max`. Per pixel of the primitives
/// that are not [`ConvexRow`]s: inlined into each target's build of the renderer.
#[inline(always)]
fn intersect(solid: &Solid, o: [f32; 3], d: [f32; 3], t_max: f32) -> Option<Hit> {
    match solid {
        Solid::Convex { planes } => {
            let (t0, face) = cyrus_beck(
                planes.iter().map(|p| {
                    let n = [p[0], p[1], p[2]];
                    (p[3] - dot3(n, o), dot3(n, d))
                }),
                t_max,
            )?;
            let p = planes[face];
            Some(Hit {
                t: t0,
                normal: [p[0], p[1], p[2]],
            })
        }
        Solid::Cylinder {
            centre,
            radius,
            height,
        } => {
            let w = [o[0] - centre[0], o[1] - centre[1]];
            let a = d[0] * d[0] + d[1] * d[1];
            let b = 2.0 * (w[0] * d[0] + w[1] * d[1]);
            let c = w[0] * w[0] + w[1] * w[1] - radius * radius;
            let disc = b * b - 4.0 * a * c;
            if a < 1e-12 || disc < 0.0 {
                return None;
            }
            let t = (-b - disc.sqrt()) / (2.0 * a);
            if t <= NEAR || t >= t_max {
                return None;
            }
            let z = o[2] + t * d[2];
            if z < 0.0 || z > *height {
                return None;
            }
            let px = w[0] + t * d[0];
            let py = w[1] + t * d[1];
            Some(Hit {
                t,
                normal: [px / radius, py / radius, 0.0],
            })
        }
        Solid::Cone {
            centre,
            radius,
            height,
        } => {
            let k2 = (radius / height) * (radius / height);
            let w = [o[0] - centre[0], o[1] - centre[1]];
            let q = height - o[2];
            let a = d[0] * d[0] + d[1] * d[1] - k2 * d[2] * d[2];
            let b = 2.0 * (w[0] * d[0] + w[1] * d[1] + k2 * q * d[2]);
            let c = w[0] * w[0] + w[1] * w[1] - k2 * q * q;
            let disc = b * b - 4.0 * a * c;
            if disc < 0.0 || a.abs() < 1e-12 {
                return None;
            }
            let s = disc.sqrt();
            let (r0, r1) = ((-b - s) / (2.0 * a), (-b + s) / (2.0 * a));
            let (r0, r1) = if r0 < r1 { (r0, r1) } else { (r1, r0) };
            for t in [r0, r1] {
                if t <= NEAR || t >= t_max {
                    continue;
                }
                let z = o[2] + t * d[2];
                if (0.0..=*height).contains(&z) {
                    let n = [w[0] + t * d[0], w[1] + t * d[1], k2 * (height - z)];
                    let l = dot3(n, n).sqrt().max(1e-9);
                    return Some(Hit {
                        t,
                        normal: [n[0] / l, n[1] / l, n[2] / l],
                    });
                }
            }
            None
        }
    }
}

/// Planes of a [`ConvexRow`] at most (boxes have 6, the shapes here no more than 10).
const ROW_PLANES: usize = 12;

/// [`intersect`] of a convex solid along one row of rays d(u) = base + u du from o:
/// each plane's n . d is linear in u and its n . o is the row's, so both are set up
/// once a row and a pixel costs one multiply-add and a division a plane.
struct ConvexRow {
    len: usize,
    /// Per plane: (d - n . o, n . base, n . du), and the normal.
    coef: [[f32; 3]; ROW_PLANES],
    normal: [[f32; 3]; ROW_PLANES],
}

impl ConvexRow {
    /// None for a solid with more than [`ROW_PLANES`] planes (the caller then uses
    /// [`intersect`]).
    fn new(planes: &[[f32; 4]], o: [f32; 3], base: [f32; 3], du: [f32; 3]) -> Option<ConvexRow> {
        if planes.len() > ROW_PLANES {
            return None;
        }
        let mut r = ConvexRow {
            len: planes.len(),
            coef: [[0.0; 3]; ROW_PLANES],
            normal: [[0.0; 3]; ROW_PLANES],
        };
        for (k, p) in planes.iter().enumerate() {
            let n = [p[0], p[1], p[2]];
            r.coef[k] = [p[3] - dot3(n, o), dot3(n, base), dot3(n, du)];
            r.normal[k] = n;
        }
        Some(r)
    }

    /// The entry hit of the ray of column `uf` nearer than `t_max` (Cyrus-Beck, as in
    /// [`intersect`]).
    #[inline]
    fn intersect(&self, uf: f32, t_max: f32) -> Option<Hit> {
        let (t0, face) = cyrus_beck(
            self.coef[..self.len]
                .iter()
                .map(|&[num, a, b]| (num, a + uf * b)),
            t_max,
        )?;
        Some(Hit {
            t: t0,
            normal: self.normal[face],
        })
    }
}

impl Renderer {
    pub fn new(k: Intrinsics) -> Renderer {
        let ufs = (0..k.width).map(|u| u as f32).collect();
        Renderer {
            k,
            cands: Vec::new(),
            row: Vec::new(),
            grid: Vec::new(),
            grid_row: Vec::new(),
            grid_w: 0,
            grid_h: 0,
            rgb_row: Vec::new(),
            z_row: Vec::new(),
            ufs,
            bufs: RowBufs::default(),
            hits: PrimHits::default(),
            gaps: None,
        }
    }

    pub fn intrinsics(&self) -> &Intrinsics {
        &self.k
    }

    /// Renders `view` of `scene` into `out` (resized on first use only).
    pub fn render(&mut self, scene: &Scene, view: &View, out: &mut RgbdFrame) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { self.render_avx2(scene, view, out) };
                return;
            }
        }
        self.render_impl(scene, view, out);
    }

    /// [`Renderer::render`] compiled for AVX2 (8 lanes where the baseline has 4).
    /// AVX2 without FMA: every operation rounds as in the baseline build, so the frames
    /// are the same bit for bit on every x86-64 CPU.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn render_avx2(&mut self, scene: &Scene, view: &View, out: &mut RgbdFrame) {
        self.render_impl(scene, view, out)
    }

    /// The renderer; its passes are inlined into it (so into each target's build).
    #[inline(always)]
    fn render_impl(&mut self, scene: &Scene, view: &View, out: &mut RgbdFrame) {
        let (w, h) = (self.k.width as usize, self.k.height as usize);
        if out.width as usize != w
            || out.height as usize != h
            || out.rgb.len() != 3 * w * h
            || out.depth_m.len() != w * h
        {
            *out = RgbdFrame::blank(w as u32, h as u32);
        }
        out.stamp = view.stamp;
        let rot = view.camera.rotation().to_rotation_matrix();
        let m = rot.matrix();
        let col = |j: usize| [m[(0, j)] as f32, m[(1, j)] as f32, m[(2, j)] as f32];
        let (xc, yc, zc) = (col(0), col(1), col(2));
        let t = view.camera.translation();
        let o = [t.x as f32, t.y as f32, t.z as f32];
        let (fx, fy, cx, cy) = (
            self.k.fx as f32,
            self.k.fy as f32,
            self.k.cx as f32,
            self.k.cy as f32,
        );
        // d(u, v) = base(v) + u * du: the ray of pixel (u, v) in world axes, camera z = 1.
        let du = [xc[0] / fx, xc[1] / fx, xc[2] / fx];
        let row_base = |v: f32| {
            let yv = (v - cy) / fy;
            [
                zc[0] + yv * yc[0] - cx * du[0],
                zc[1] + yv * yc[1] - cx * du[1],
                zc[2] + yv * yc[2] - cx * du[2],
            ]
        };

        self.cull(scene, view, o, [xc, yc, zc]);
        self.light_grid(scene, o, &row_base, du);
        let nstatic = scene.prims.len();
        let prim = |i: u32| -> &Prim {
            let i = i as usize;
            if i < nstatic {
                &scene.prims[i]
            } else {
                &view.dynamic[i - nstatic]
            }
        };

        let sensor = view.sensor;
        let frame_seed = splitmix64(view.noise_seed ^ splitmix64(view.stamp.0 as u64));
        let noisy =
            sensor.colour_sigma > 0.0 || sensor.depth_noise_per_m2 > 0.0 || sensor.dropout > 0.0;
        if sensor.dropout > 0.0 {
            if self.gaps.as_ref().map(|g| (g.p, g.surv.len())) != Some((sensor.dropout, w)) {
                self.gaps = Some(DropoutGaps::new(sensor.dropout, w));
            }
        } else {
            self.gaps = None;
        }
        let table = noise_table();
        let gap = view.gap_arc_m.map(|(a, b)| {
            (
                scene.course.line.wrap_arc(a) as f32,
                scene.course.line.wrap_arc(b) as f32,
            )
        });
        let floor = FloorShader::new(scene, view.show_line, gap);
        let gw = self.grid_w;
        self.rgb_row.resize(3 * w, 0.0);
        self.z_row.resize(w, 0.0);
        self.bufs.resize(w);

        for v in 0..h {
            let base = row_base(v as f32);
            // The floor's depth along this row (constant when the camera has no roll;
            // the larger end is a safe bound otherwise).
            let dz0 = base[2];
            let dz1 = base[2] + (w - 1) as f32 * du[2];
            let t_floor_far = if dz0 < 0.0 && dz1 < 0.0 {
                (-o[2] / dz0).max(-o[2] / dz1)
            } else {
                f32::INFINITY
            };
            self.row.clear();
            for c in &self.cands {
                if (c.v0 as usize) <= v && v <= c.v1 as usize && c.zmin < t_floor_far {
                    let pr = prim(c.idx);
                    // Wide bounds (walls, shelving) are narrowed to the pixels whose
                    // rays can meet the solid in front of the floor.
                    if c.u1 - c.u0 >= NARROW_MIN_PX {
                        if let Some((a, b)) = row_span(pr, o, base, du, t_floor_far, c.u0, c.u1) {
                            self.row.push((a, b, c.idx));
                        }
                    } else {
                        self.row.push((c.u0, c.u1, c.idx));
                    }
                }
            }
            // The floor footprint of a pixel in this row (for mip level and paint edges).
            let dmid = [
                base[0] + cx * du[0],
                base[1] + cx * du[1],
                base[2] + cx * du[2],
            ];
            let dlen = dot3(dmid, dmid).sqrt();
            let graze_sqrt = (-dmid[2] / dlen).max(0.05).sqrt();
            // This row's light and highlight, from the coarse grid.
            let gj = v as f32 / GRID_STEP_V as f32;
            let j0 = (gj as usize).min(self.grid_h - 2);
            let fj = gj - j0 as f32;
            for i in 0..gw {
                let a = self.grid[j0 * gw + i];
                let b = self.grid[(j0 + 1) * gw + i];
                self.grid_row[i] = [a[0] + (b[0] - a[0]) * fj, a[1] + (b[1] - a[1]) * fj];
            }

            // Pass 1, the floor under every pixel.
            // Without roll the floor's depth is the row's, the floor point advances
            // linearly and the footprint (mip level) is the row's. A roll too small to
            // change the depth across the row in f32 counts as none.
            let no_roll = du[2] == 0.0 || (du[2] * w as f32).abs() < 1e-7 * dz0.abs();
            if no_roll {
                let t_row = if dz0 < -1e-9 {
                    -o[2] / dz0
                } else {
                    f32::INFINITY
                };
                if t_row.is_finite() {
                    let fp = t_row / fx / graze_sqrt;
                    let p0 = [o[0] + t_row * base[0], o[1] + t_row * base[1]];
                    let dp = [t_row * du[0], t_row * du[1]];
                    floor.shade_row(
                        p0,
                        dp,
                        fp,
                        &self.grid_row,
                        &self.ufs,
                        &mut self.bufs,
                        &mut self.rgb_row,
                    );
                    self.z_row.fill(t_row);
                } else {
                    self.rgb_row.fill(0.0);
                    self.z_row.fill(f32::INFINITY);
                }
            } else {
                for u in 0..w {
                    let uf = u as f32;
                    let dz = base[2] + uf * du[2];
                    let t = if dz < -1e-9 {
                        -o[2] / dz
                    } else {
                        f32::INFINITY
                    };
                    self.z_row[u] = t;
                    if t.is_finite() {
                        let p = [
                            o[0] + t * (base[0] + uf * du[0]),
                            o[1] + t * (base[1] + uf * du[1]),
                        ];
                        let c = floor.shade_at(p, t / fx / graze_sqrt, &self.grid_row, uf);
                        self.rgb_row[3 * u..3 * u + 3].copy_from_slice(&c);
                    } else {
                        self.rgb_row[3 * u..3 * u + 3].fill(0.0);
                    }
                }
            }

            // Pass 2, the primitives in front of the floor: a primitive's hits along the
            // row first, then their lamp light lamp by lamp over all of them (a loop
            // over plain slices that vectorises; per pixel the sum runs in the same
            // order as lamp after lamp at the pixel), then the colours.
            for &(u0, u1, idx) in &self.row {
                let pr = prim(idx);
                let convex = match &pr.solid {
                    Solid::Convex { planes } => ConvexRow::new(planes, o, base, du),
                    _ => None,
                };
                let hits = &mut self.hits;
                hits.clear();
                for u in u0 as usize..=u1 as usize {
                    let uf = u as f32;
                    let d = [
                        base[0] + uf * du[0],
                        base[1] + uf * du[1],
                        base[2] + uf * du[2],
                    ];
                    let hit = match &convex {
                        Some(c) => c.intersect(uf, self.z_row[u]),
                        None => intersect(&pr.solid, o, d, self.z_row[u]),
                    };
                    if let Some(hh) = hit {
                        let t = hh.t;
                        let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
                        let albedo = surface_albedo(scene, pr, p, hh.normal, t / fx / graze_sqrt);
                        let n = hh.normal;
                        let light = scene.ambient + scene.sun * dot3(n, scene.sun_dir).max(0.0);
                        self.z_row[u] = t;
                        hits.push(u, p, n, albedo, light);
                    }
                }
                for l in &scene.lamps {
                    hits.add_lamp(l);
                }
                for (k, &u) in hits.u.iter().enumerate() {
                    let (a, light) = (hits.albedo[k], hits.light[k]);
                    let u = u as usize;
                    self.rgb_row[3 * u..3 * u + 3].copy_from_slice(&[
                        a[0] * light,
                        a[1] * light,
                        a[2] * light,
                    ]);
                }
            }

            // Pass 3, the sensor: colour noise, depth range, noise, dropouts, quantisation.
            let pix_row = v * w;
            let out_rgb = &mut out.rgb[3 * pix_row..3 * (pix_row + w)];
            let out_z = &mut out.depth_m[pix_row..pix_row + w];
            let noise = RowNoise {
                row_seed: splitmix64(frame_seed ^ (v as u64).wrapping_mul(0xA24B_AED4_963E_E407)),
                noisy,
                table,
                gaps: self.gaps.as_ref(),
            };
            sensor_row(sensor, &noise, &self.rgb_row, &self.z_row, out_rgb, out_z);
        }
    }

    /// The floor's diffuse light and specular highlight on a coarse pixel grid: both
    /// vary slowly across the image, and per-pixel lamp sums would dominate the cost.
    #[inline(always)]
    fn light_grid(
        &mut self,
        scene: &Scene,
        o: [f32; 3],
        row_base: &dyn Fn(f32) -> [f32; 3],
        du: [f32; 3],
    ) {
        let (w, h) = (self.k.width as usize, self.k.height as usize);
        self.grid_w = (w - 1) / GRID_STEP_U + 2;
        self.grid_h = (h - 1) / GRID_STEP_V + 2;
        self.grid.clear();
        self.grid_row.clear();
        self.grid_row.resize(self.grid_w, [0.0; 2]);
        for j in 0..self.grid_h {
            let base = row_base((j * GRID_STEP_V) as f32);
            for i in 0..self.grid_w {
                let uf = (i * GRID_STEP_U) as f32;
                let d = [
                    base[0] + uf * du[0],
                    base[1] + uf * du[1],
                    base[2] + uf * du[2],
                ];
                if d[2] >= -1e-9 {
                    self.grid.push([scene.ambient, 0.0]);
                    continue;
                }
                let t = -o[2] / d[2];
                let p = [o[0] + t * d[0], o[1] + t * d[1], 0.0];
                let light = scene.light.sample(p[0], p[1]);
                let spec = if scene.floor_gloss > 0.0 {
                    scene.floor_gloss * specular(scene, o, p)
                } else {
                    0.0
                };
                self.grid.push([light, spec]);
            }
        }
    }

    /// Screen-space bounds and nearest depth of every primitive in view.
    #[inline(never)]
    fn cull(&mut self, scene: &Scene, view: &View, o: [f32; 3], axes: [[f32; 3]; 3]) {
        self.cands.clear();
        let (w, h) = (self.k.width as f32, self.k.height as f32);
        let (fx, fy, cx, cy) = (
            self.k.fx as f32,
            self.k.fy as f32,
            self.k.cx as f32,
            self.k.cy as f32,
        );
        let all = scene.prims.iter().chain(view.dynamic.iter());
        for (idx, p) in all.enumerate() {
            // The box's corners in camera coordinates.
            let mut q = [[0f32; 3]; 8];
            for (c, qc) in q.iter_mut().enumerate() {
                let wpt = [
                    if c & 1 == 0 { p.lo[0] } else { p.hi[0] },
                    if c & 2 == 0 { p.lo[1] } else { p.hi[1] },
                    if c & 4 == 0 { p.lo[2] } else { p.hi[2] },
                ];
                let r = [wpt[0] - o[0], wpt[1] - o[1], wpt[2] - o[2]];
                *qc = [dot3(r, axes[0]), dot3(r, axes[1]), dot3(r, axes[2])];
            }
            if q.iter().all(|c| c[2] < CULL_NEAR) {
                continue;
            }
            let (mut umin, mut umax, mut vmin, mut vmax) = (
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::INFINITY,
                f32::NEG_INFINITY,
            );
            let mut zmin = f32::INFINITY;
            let mut add = |c: [f32; 3]| {
                let u = fx * c[0] / c[2] + cx;
                let v = fy * c[1] / c[2] + cy;
                umin = umin.min(u);
                umax = umax.max(u);
                vmin = vmin.min(v);
                vmax = vmax.max(v);
                zmin = zmin.min(c[2]);
            };
            for c in &q {
                if c[2] >= CULL_NEAR {
                    add(*c);
                }
            }
            // Edges that cross the near plane contribute their crossing point, so that
            // a box beside or around the camera gets its true (large) bounds.
            for a in 0..8usize {
                for bit in [1usize, 2, 4] {
                    let b = a | bit;
                    if b == a {
                        continue;
                    }
                    let (ca, cb) = (q[a], q[b]);
                    if (ca[2] < CULL_NEAR) != (cb[2] < CULL_NEAR) {
                        let s = (CULL_NEAR - ca[2]) / (cb[2] - ca[2]);
                        add([
                            ca[0] + s * (cb[0] - ca[0]),
                            ca[1] + s * (cb[1] - ca[1]),
                            CULL_NEAR,
                        ]);
                    }
                }
            }
            if umax < 0.0 || vmax < 0.0 || umin > w - 1.0 || vmin > h - 1.0 {
                continue;
            }
            let clampu = |x: f32| x.clamp(0.0, w - 1.0) as u16;
            let clampv = |x: f32| x.clamp(0.0, h - 1.0) as u16;
            self.cands.push(Cand {
                u0: clampu(umin.floor() - 1.0),
                u1: clampu(umax.ceil() + 1.0),
                v0: clampv(vmin.floor() - 1.0),
                v1: clampv(vmax.ceil() + 1.0),
                zmin: zmin.max(0.0),
                idx: idx as u32,
            });
        }
    }
}

/// Shades the floor: texture, carpet tiles or slab joints, the painted line with
/// anti-aliased edges, and the light grid's diffuse light and highlight.
struct FloorShader<'a> {
    scene: &'a Scene,
    show_line: bool,
    gap: Option<(f32, f32)>,
    inv_tile: f32,
    seam_w: f32,
    carpet: bool,
}

impl<'a> FloorShader<'a> {
    fn new(scene: &'a Scene, show_line: bool, gap: Option<(f32, f32)>) -> FloorShader<'a> {
        let inv_tile = 1.0 / scene.floor_tile_m;
        let carpet = scene.floor_material == FloorMaterial::CarpetTiles;
        FloorShader {
            scene,
            show_line,
            gap,
            inv_tile,
            seam_w: if carpet { 0.003 } else { 0.004 } * inv_tile,
            carpet,
        }
    }

    #[inline(always)]
    fn in_gap(&self, arc: f32) -> bool {
        match self.gap {
            None => false,
            Some((a, b)) if a <= b => arc >= a && arc <= b,
            Some((a, b)) => arc >= a || arc <= b,
        }
    }

    /// Per-tile brightness: carpet tiles vary and alternate their pile direction.
    #[inline(always)]
    fn tile_var(&self, ti: i32, tj: i32) -> f32 {
        let h = cell_hash(self.scene.texture_seed, ti as i64, tj as i64);
        if self.carpet {
            1.0 + 0.07 * h + if (ti + tj) & 1 == 0 { 0.03 } else { -0.03 }
        } else {
            1.0 + 0.03 * h
        }
    }

    /// Colour of the floor at `p` seen with footprint `fp` (metres), at pixel column
    /// `uf` (for the light grid).
    #[inline(always)]
    fn shade(
        &self,
        p: [f32; 2],
        inv_fp: f32,
        lvl: &Level,
        tile_var: f32,
        grid_row: &[[f32; 2]],
        uf: f32,
    ) -> [f32; 3] {
        let sc = self.scene;
        let tex = lvl.sample(p[0], p[1]) * (1.0 / 128.0);
        let (gu, gv) = (p[0] * self.inv_tile, p[1] * self.inv_tile);
        let seam = gu - (fast_floor(gu) as f32) < self.seam_w
            || gv - (fast_floor(gv) as f32) < self.seam_w;
        let shade = tex * tile_var * if seam { 0.72 } else { 1.0 };
        let mut cov = 0.0;
        if self.show_line && sc.paint.near(p[0], p[1]) {
            let (dist, arc) = sc.paint.sample(p[0], p[1]);
            cov = ((sc.paint_half_width_m - dist) * inv_fp + 0.5).clamp(0.0, 1.0);
            if cov > 0.0 && self.in_gap(arc) {
                cov = 0.0;
            }
        }
        let paint_shade = 1.0 + 0.25 * (tex - 1.0);
        let gi = uf * (1.0 / GRID_STEP_U as f32);
        let i0 = (gi as usize).min(grid_row.len() - 2);
        let fi = gi - i0 as f32;
        let (g0, g1) = (grid_row[i0], grid_row[i0 + 1]);
        let light = g0[0] + (g1[0] - g0[0]) * fi;
        let spec = g0[1] + (g1[1] - g0[1]) * fi;
        let fl = shade * (1.0 - cov);
        let pa = paint_shade * cov;
        [
            (sc.floor_rgb[0] * fl + sc.paint_rgb[0] * pa) * light + spec,
            (sc.floor_rgb[1] * fl + sc.paint_rgb[1] * pa) * light + 0.96 * spec,
            (sc.floor_rgb[2] * fl + sc.paint_rgb[2] * pa) * light + 0.88 * spec,
        ]
    }

    /// One pixel of a general (rolled) row.
    fn shade_at(&self, p: [f32; 2], fp: f32, grid_row: &[[f32; 2]], uf: f32) -> [f32; 3] {
        let lvl = self.scene.floor_texture.level_for(fp);
        let tv = self.tile_var(
            fast_floor(p[0] * self.inv_tile),
            fast_floor(p[1] * self.inv_tile),
        );
        self.shade(p, 1.0 / fp, lvl, tv, grid_row, uf)
    }

    /// A whole row whose floor point is `p0 + u * dp` with footprint `fp`, in passes
    /// over plain slices: the arithmetic of [`FloorShader::shade`], reordered so that
    /// all but the texel fetch and the paint vectorise. Inlined into each target's
    /// build of [`Renderer::render`].
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn shade_row(
        &self,
        p0: [f32; 2],
        dp: [f32; 2],
        fp: f32,
        grid_row: &[[f32; 2]],
        ufs: &[f32],
        b: &mut RowBufs,
        out: &mut [f32],
    ) {
        let sc = self.scene;
        let lvl = sc.floor_texture.level_for(fp);
        let inv_fp = 1.0 / fp;
        let n = ufs.len();
        let (quad, ax, ay) = (&mut b.quad[..n], &mut b.ax[..n], &mut b.ay[..n]);
        let (tv, cov) = (&mut b.tv[..n], &mut b.cov[..n]);
        let (light, spec) = (&mut b.light[..n], &mut b.spec[..n]);
        let out = &mut out[..3 * n];

        // a: the floor point's texel and bilinear weights.
        let mask = (lvl.size() - 1) as u32;
        let inv_texel = lvl.inv_texel_m();
        let (inv_tile, seam_w) = (self.inv_tile, self.seam_w);
        for u in 0..n {
            let uf = ufs[u];
            let p = [p0[0] + uf * dp[0], p0[1] + uf * dp[1]];
            let gx = p[0] * inv_texel - 0.5;
            let gy = p[1] * inv_texel - 0.5;
            // The texel below-left: floor(g) as round(g - 1/2) (exact: g - 1/2 has no
            // rounding error in range). At a tie, g an integer, round-half-even may
            // give floor(g) - 1 with weight 1: the same sample, bit for bit, as
            // weight 0 at floor(g) (the texels are small integers).
            let (rx, ix) = round_fi(gx - 0.5);
            let (ry, iy) = round_fi(gy - 0.5);
            ax[u] = gx - rx;
            ay[u] = gy - ry;
            quad[u] = lvl.quad_index(ix as u32 & mask, iy as u32 & mask);
        }

        // b: the texel fetch (one load).
        let quads = lvl.quads();
        for q in quad.iter_mut() {
            *q = quads[*q as usize];
        }
        // The tile's brightness and seams, by runs: the tile coordinates are
        // monotonic along the row (floors of rounded linear functions), so each
        // tile's pixels are one run, found by galloping search and hashed once.
        let tile_at = |u: usize| {
            let uf = ufs[u];
            let p = [p0[0] + uf * dp[0], p0[1] + uf * dp[1]];
            (fast_floor(p[0] * inv_tile), fast_floor(p[1] * inv_tile))
        };
        // On a seam where the fraction of a tile coordinate is below the seam's width:
        // 0 <= g - round(g) < w (the same test: w < 1/2). Within a run the fractions
        // are monotonic, so a run's seam pixels are at its ends, a pixel or two.
        let on_seam = |u: usize| {
            let uf = ufs[u];
            let p = [p0[0] + uf * dp[0], p0[1] + uf * dp[1]];
            let (gu, gv) = (p[0] * inv_tile, p[1] * inv_tile);
            let du = gu - round_fi(gu).0;
            let dv = gv - round_fi(gv).0;
            (du >= 0.0 && du < seam_w) || (dv >= 0.0 && dv < seam_w)
        };
        let mut u = 0;
        while u < n {
            let t = tile_at(u);
            // Invariant: tile_at(lo) == t; hi is past the run or n.
            let (mut lo, mut hi, mut stride) = (u, n, 1);
            while lo + stride < n {
                if tile_at(lo + stride) != t {
                    hi = lo + stride;
                    break;
                }
                lo += stride;
                stride *= 2;
            }
            while hi - lo > 1 {
                let mid = lo + (hi - lo) / 2;
                if tile_at(mid) == t {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let run = &mut tv[u..hi];
            let var = self.tile_var(t.0, t.1);
            run.fill(var);
            let mut first = u;
            while first < hi && on_seam(first) {
                tv[first] = var * 0.72;
                first += 1;
            }
            let mut last = hi;
            while last > first && on_seam(last - 1) {
                tv[last - 1] = var * 0.72;
                last -= 1;
            }
            u = hi;
        }

        // c: paint coverage. Runs shorter than the near-line map's cells whose first
        // point is far from the line are skipped whole; within the others, pixels
        // are skipped by the distance field's own bound: the (bilinear) field changes
        // by at most sqrt(2) per metre, and a pixel has paint only nearer than
        // `reach`, so a pixel at distance d rules out (d - reach) / (1.5 step) more.
        let mut painted = n..0;
        if self.show_line {
            let paint = &sc.paint;
            let hw = sc.paint_half_width_m;
            let reach = hw + 0.5 * fp + 1e-4;
            let solid = hw - 0.5 * fp - 1e-4;
            let step = (dp[0] * dp[0] + dp[1] * dp[1]).sqrt();
            let inv_step = 1.0 / (1.5 * step);
            let run = ((0.9 * paint.coarse_cell_m() / step) as usize).clamp(1, 64);
            let mut u0 = 0;
            while u0 < n {
                let u1 = (u0 + run).min(n);
                let uf = ufs[u0];
                if !paint.near_run(p0[0] + uf * dp[0], p0[1] + uf * dp[1]) {
                    u0 = u1;
                    continue;
                }
                let mut u = u0;
                while u < u1 {
                    let uf = ufs[u];
                    let p = [p0[0] + uf * dp[0], p0[1] + uf * dp[1]];
                    let (dist, arc) = paint.sample(p[0], p[1]);
                    if dist >= reach {
                        // `as` saturates: a zero step (never here) skips the run.
                        u += (((dist - reach) * inv_step) as usize).max(1);
                        continue;
                    }
                    if dist <= solid && self.gap.is_none() {
                        // Inside the paint by more than half a footprint: full cover
                        // here and for as many pixels as the bound allows.
                        let k = (((solid - dist) * inv_step) as usize).max(1);
                        let end = (u + k).min(u1);
                        cov[u..end].fill(1.0);
                        painted = painted.start.min(u)..painted.end.max(end);
                        u = end;
                        continue;
                    }
                    if paint.near(p[0], p[1]) {
                        let mut c = ((hw - dist) * inv_fp + 0.5).clamp(0.0, 1.0);
                        if c > 0.0 && self.in_gap(arc) {
                            c = 0.0;
                        }
                        cov[u] = c;
                        if c > 0.0 {
                            painted = painted.start.min(u)..painted.end.max(u + 1);
                        }
                    }
                    u += 1;
                }
                u0 = u1;
            }
        }

        // d: light and highlight, linear between the grid's columns.
        const FI: [f32; GRID_STEP_U] = {
            let mut f = [0.0; GRID_STEP_U];
            let mut k = 0;
            while k < GRID_STEP_U {
                f[k] = k as f32 * (1.0 / GRID_STEP_U as f32);
                k += 1;
            }
            f
        };
        for (i, (l, s)) in light
            .chunks_mut(GRID_STEP_U)
            .zip(spec.chunks_mut(GRID_STEP_U))
            .enumerate()
        {
            let (g0, g1) = (grid_row[i], grid_row[i + 1]);
            for ((l, s), &fi) in l.iter_mut().zip(s.iter_mut()).zip(&FI) {
                *l = g0[0] + (g1[0] - g0[0]) * fi;
                *s = g0[1] + (g1[1] - g0[1]) * fi;
            }
        }

        // e: bilinear texture, tile and seam, light; then again with the paint where
        // there is any (the same arithmetic: with no cover it gives the same bits).
        let (fr, pr) = (sc.floor_rgb, sc.paint_rgb);
        for u in 0..n {
            let tex = bilinear(quad[u], ax[u], ay[u]);
            let fl = tex * tv[u] * light[u];
            let sp = spec[u];
            out[3 * u] = fr[0] * fl + sp;
            out[3 * u + 1] = fr[1] * fl + 0.96 * sp;
            out[3 * u + 2] = fr[2] * fl + 0.88 * sp;
        }
        for u in painted.clone() {
            let tex = bilinear(quad[u], ax[u], ay[u]);
            let l = light[u];
            let c = cov[u];
            let paint_shade = 1.0 + 0.25 * (tex - 1.0);
            let fl = tex * tv[u] * l * (1.0 - c);
            let pa = paint_shade * l * c;
            let sp = spec[u];
            out[3 * u] = fr[0] * fl + pr[0] * pa + sp;
            out[3 * u + 1] = fr[1] * fl + pr[1] * pa + 0.96 * sp;
            out[3 * u + 2] = fr[2] * fl + pr[2] * pa + 0.88 * sp;
        }
        if !painted.is_empty() {
            cov[painted].fill(0.0);
        }
    }
}

/// The bilinear sample of a texel quad (see [`Level::quads`]) with weights (ax, ay),
/// over 128: [`Level::sample`]'s arithmetic.
#[inline(always)]
fn bilinear(q: u32, ax: f32, ay: f32) -> f32 {
    let t00 = (q & 255) as f32;
    let t10 = ((q >> 8) & 255) as f32;
    let t01 = ((q >> 16) & 255) as f32;
    let t11 = (q >> 24) as f32;
    let top = t00 + (t10 - t00) * ax;
    let bot = t01 + (t11 - t01) * ax;
    (top + (bot - top) * ay) * (1.0 / 128.0)
}

/// What the sensor pass of one row needs besides the sensor model.
struct RowNoise<'a> {
    /// Seed of this row's stream: a hash of (seed, stamp, row).
    row_seed: u64,
    /// False for a noiseless sensor: no draws at all.
    noisy: bool,
    /// The samples of [`noise_table`].
    table: &'a [f32],
    /// The dropout's gap distribution (see [`DropoutGaps`]); None without dropouts.
    gaps: Option<&'a DropoutGaps>,
}

/// Pass 3 of [`Renderer::render`], one row: colour noise, depth range, noise,
/// dropouts, quantisation, from the row's linear colour and z-depth into the frame's
/// bytes and metres. Inlined into each target's build of [`Renderer::render`].
///
/// The row's Gaussian draws are two random windows of the shuffled table of standard
/// normal quantiles, added element by element (over sqrt 2: unit variance): one pair
/// of windows for the colour (three draws a pixel, in the row's R, G, B order), one
/// for the depth. The draws are then contiguous, and every loop here vectorises. The
/// dropouts are the row's Bernoulli trials drawn as geometric gaps between them.
#[inline(always)]
fn sensor_row(
    sensor: &SensorModel,
    noise: &RowNoise,
    rgb_row: &[f32],
    z_row: &[f32],
    out_rgb: &mut [u8],
    out_z: &mut [f32],
) {
    let w = z_row.len();
    let table = noise.table;
    let mut rng = Rng::new(noise.row_seed);
    let cs = if noise.noisy {
        sensor.colour_sigma.max(0.0) * std::f32::consts::FRAC_1_SQRT_2
    } else {
        0.0
    };
    let (zmin, zmax) = (sensor.min_range_m, sensor.max_range_m);
    let coeff = if noise.noisy {
        sensor.depth_noise_per_m2.max(0.0) * std::f32::consts::FRAC_1_SQRT_2
    } else {
        0.0
    };
    let factor = sensor.depth_factor;
    let inv_factor = 1.0 / factor;
    // Rows wider than the table allows are done in chunks, each with its own windows
    // (a 640-pixel row is one chunk).
    for c0 in (0..w).step_by(NOISE_CHUNK_PX) {
        let c1 = (c0 + NOISE_CHUNK_PX).min(w);
        // Two windows at distinct offsets (the same offset twice would double the
        // noise instead of adding independent draws).
        let mut windows = |len: usize| {
            if !noise.noisy {
                return (&table[..len], &table[..len]);
            }
            let starts = (table.len() - len + 1) as u64;
            let a = rng.below(starts) as usize;
            let b = rng.below(starts - 1) as usize;
            let b = if b >= a { b + 1 } else { b };
            (&table[a..a + len], &table[b..b + len])
        };
        let (ca, cb) = windows(3 * (c1 - c0));
        let (za, zb) = windows(c1 - c0);
        // Colour: rounded to nearest and clamped to 0..=255 (NaN to 0); the byte is
        // the low byte of the rounding sum's bits.
        let (o_rgb, rgb) = (&mut out_rgb[3 * c0..3 * c1], &rgb_row[3 * c0..3 * c1]);
        for ((o8, &c), (&na, &nb)) in o_rgb.iter_mut().zip(rgb).zip(ca.iter().zip(cb)) {
            let y = c * 255.0 + (na + nb) * cs;
            let y = if y > 0.0 { y } else { 0.0 };
            let y = if y < 255.0 { y } else { 255.0 };
            *o8 = round_fi(y).1 as u8;
        }
        // Depth: range, noise (sigma = coeff z^2), quantisation.
        let (o_z, zs) = (&mut out_z[c0..c1], &z_row[c0..c1]);
        for ((oz, &z), (&na, &nb)) in o_z.iter_mut().zip(zs).zip(za.iter().zip(zb)) {
            let zn = z + coeff * z * z * (na + nb);
            let keep = z >= zmin && z <= zmax;
            // Quantised like a 16-bit sensor, with the same arithmetic as the TUM
            // reader (units times 1/factor), so written frames read back bit for bit.
            // The units are rounded in f32 (exact below 2^22; out-of-range lanes are
            // discarded below).
            let y = zn * factor;
            let y = if y > 0.0 { y } else { 0.0 };
            let y = if y < 4e6 { y } else { 4e6 };
            let q = round_fi(y).0 * inv_factor;
            *oz = if keep { q } else { INVALID_DEPTH };
        }
    }
    // Dropouts: independent per pixel with probability p, drawn as the gaps between
    // them (a handful a row).
    if let (true, Some(gaps)) = (noise.noisy, noise.gaps) {
        let mut u = 0;
        loop {
            u += gaps.draw(rng.next_u64());
            if u >= w {
                break;
            }
            out_z[u] = INVALID_DEPTH;
            u += 1;
        }
    }
}

/// Samples of the sensor noise's standard normal draws: the quantiles of N(0, 1) at
/// the midpoints (i + 1/2) / [`NOISE_TABLE_N`] (Acklam's inverse CDF, relative error
/// below 1.2e-9; tails at 4.0 sigma), rescaled to exactly unit variance and shuffled
/// with a fixed seed, so that any window of it is a sequence of independent draws
/// (up to the table's finiteness). Built once per process, in f64.
fn noise_table() -> &'static [f32] {
    static TABLE: OnceLock<Box<[f32]>> = OnceLock::new();
    TABLE.get_or_init(|| {
        let n = NOISE_TABLE_N;
        let q: Vec<f64> = (0..n)
            .map(|i| inverse_normal_cdf((i as f64 + 0.5) / n as f64))
            .collect();
        let rms = (q.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
        let mut t: Vec<f32> = q.iter().map(|x| (x / rms) as f32).collect();
        // Fisher-Yates with the project's own generator: the same table everywhere.
        let mut rng = Rng::new(0x005E_ED0F_D3A7);
        for i in (1..n).rev() {
            let j = rng.below(i as u64 + 1) as usize;
            t.swap(i, j);
        }
        t.into_boxed_slice()
    })
}

/// Entries of the noise table (128 KiB of f32; a row's windows are 3 x 640 and 640).
const NOISE_TABLE_N: usize = 1 << 15;

/// Pixels of a row that share one pair of windows: a wider row is done in chunks
/// (3 x 4096 colour draws leave the windows 20000 offsets to choose from).
const NOISE_CHUNK_PX: usize = 4096;

/// The distribution of the gap between two dropouts in a row: the number of kept
/// pixels before the next dropout is geometric, P(gap >= k) = (1 - p)^k.
#[derive(Clone, Debug, PartialEq)]
struct DropoutGaps {
    p: f32,
    /// surv[k - 1] = (1 - p)^k for k = 1..=width (by repeated products: the same bits
    /// everywhere); a gap of `width` or more ends the row.
    surv: Vec<f64>,
}

impl DropoutGaps {
    fn new(p: f32, width: usize) -> DropoutGaps {
        let keep = 1.0 - p.clamp(0.0, 1.0) as f64;
        let mut s = 1.0;
        let surv = (0..width)
            .map(|_| {
                s *= keep;
                s
            })
            .collect();
        DropoutGaps { p, surv }
    }

    /// A gap from 64 random bits: with U uniform in (0, 1], the number of k >= 1
    /// with (1 - p)^k >= U (at most the width).
    #[inline]
    fn draw(&self, bits: u64) -> usize {
        let u = ((bits >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64);
        self.surv.partition_point(|&s| s >= u)
    }
}

/// Columns narrower than this keep their culled bounds; wider ones are narrowed per
/// row by [`row_span`].
const NARROW_MIN_PX: u16 = 24;

/// The columns of `u0..=u1` whose rays (this row's, `base + u du` from `o`) can meet
/// `pr` at a depth in (NEAR, t_hi], as a range with a pixel's margin, or None. In the
/// plane of the row's rays, with coordinates (t, s = t u), the solid (its planes for a
/// box, its bounding box for a round solid) is a convex polygon, and u = s / t over it
/// is bounded by its vertices.
fn row_span(
    pr: &Prim,
    o: [f32; 3],
    base: [f32; 3],
    du: [f32; 3],
    t_hi: f32,
    u0: u16,
    u1: u16,
) -> Option<(u16, u16)> {
    let t_hi = (t_hi as f64).min(1e4);
    let tn = NEAR as f64;
    let (a0, a1) = (u0 as f64, u1 as f64);
    let mut poly = [[0f64; 2]; 16];
    let mut next = [[0f64; 2]; 16];
    poly[..4].copy_from_slice(&[
        [tn, tn * a0],
        [tn, tn * a1],
        [t_hi, t_hi * a1],
        [t_hi, t_hi * a0],
    ]);
    let mut len = 4;
    let bb;
    let planes: &[[f32; 4]] = match &pr.solid {
        Solid::Convex { planes } => planes,
        _ => {
            let (lo, hi) = (pr.lo, pr.hi);
            bb = [
                [1.0, 0.0, 0.0, hi[0]],
                [-1.0, 0.0, 0.0, -lo[0]],
                [0.0, 1.0, 0.0, hi[1]],
                [0.0, -1.0, 0.0, -lo[1]],
                [0.0, 0.0, 1.0, hi[2]],
                [0.0, 0.0, -1.0, -lo[2]],
            ];
            &bb
        }
    };
    let f = |x: [f32; 3]| [x[0] as f64, x[1] as f64, x[2] as f64];
    let (o, base, du) = (f(o), f(base), f(du));
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    for p in planes {
        if len + 1 > poly.len() {
            break; // cannot happen for the solids here; the polygon so far bounds
        }
        // n . (o + t base + s du) <= d  <=>  ka t + kb s <= kc.
        let nrm = f([p[0], p[1], p[2]]);
        let (ka, kb, kc) = (dot(nrm, base), dot(nrm, du), p[3] as f64 - dot(nrm, o));
        let val = |q: [f64; 2]| ka * q[0] + kb * q[1] - kc;
        let mut m = 0;
        for i in 0..len {
            let (c, d) = (poly[i], poly[(i + 1) % len]);
            let (fc, fd) = (val(c), val(d));
            if fc <= 0.0 {
                next[m] = c;
                m += 1;
            }
            if (fc <= 0.0) != (fd <= 0.0) {
                let r = fc / (fc - fd);
                next[m] = [c[0] + (d[0] - c[0]) * r, c[1] + (d[1] - c[1]) * r];
                m += 1;
            }
        }
        if m == 0 {
            return None;
        }
        std::mem::swap(&mut poly, &mut next);
        len = m;
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for q in &poly[..len] {
        let u = q[1] / q[0];
        lo = lo.min(u);
        hi = hi.max(u);
    }
    let lo = (lo.floor() - 1.0).max(a0);
    let hi = (hi.ceil() + 1.0).min(a1);
    if lo > hi {
        return None;
    }
    Some((lo as u16, hi as u16))
}

/// Acklam's rational approximation of the standard normal quantile, for p in (0, 1).
fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    const P_LOW: f64 = 0.024_25;
    if p < P_LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - P_LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// The near plane of culling, metres of z-depth.
const CULL_NEAR: f32 = 0.01;
/// Pixel spacing of the light grid.
const GRID_STEP_U: usize = 16;
const GRID_STEP_V: usize = 8;

/// The floor's Blinn-Phong highlight from every lamp, seen from `eye`.
#[inline]
fn specular(scene: &Scene, eye: [f32; 3], p: [f32; 3]) -> f32 {
    let v = [eye[0] - p[0], eye[1] - p[1], eye[2] - p[2]];
    let vl = 1.0 / dot3(v, v).sqrt();
    let v = [v[0] * vl, v[1] * vl, v[2] * vl];
    let mut s = 0.0;
    for lamp in &scene.lamps {
        let l = [lamp.at[0] - p[0], lamp.at[1] - p[1], lamp.at[2] - p[2]];
        let d2 = dot3(l, l);
        let ll = 1.0 / d2.sqrt();
        let hv = [l[0] * ll + v[0], l[1] * ll + v[1], l[2] * ll + v[2]];
        let nh = hv[2] / dot3(hv, hv).sqrt();
        s += lamp.intensity
            * lamp.falloff(d2)
            * scene.specular_lut[(nh.clamp(0.0, 1.0) * 1024.0) as usize];
    }
    s
}

/// Base colour of a primitive's surface at `p` (normal `n`), with its material. Per
/// pixel of every primitive: inlined, and floors without libm (see [`fast_floor`]).
#[inline(always)]
fn surface_albedo(scene: &Scene, pr: &Prim, p: [f32; 3], n: [f32; 3], fp: f32) -> [f32; 3] {
    let [cx, cy, c, s] = pr.frame;
    let (lx, ly) = (p[0] - cx, p[1] - cy);
    // Texture coordinates: along the face and up it, or the top's own x/y.
    let (tu, tv) = if n[2].abs() > 0.7 {
        (c * lx + s * ly, -s * lx + c * ly)
    } else {
        (-n[1] * lx + n[0] * ly, p[2])
    };
    match pr.material {
        Material::Textured(strength) => {
            let t = scene
                .surface_texture
                .sample(tu + 7.0 * cx, tv + 3.0 * cy, fp)
                / 128.0
                - 1.0;
            let f = 1.0 + strength * t;
            [pr.rgb[0] * f, pr.rgb[1] * f, pr.rgb[2] * f]
        }
        Material::ConeStripes => {
            let (lo, hi) = CONE_BAND;
            let hgt = pr.hi[2].max(1e-3);
            if p[2] >= lo * hgt && p[2] <= hi * hgt {
                [0.94, 0.94, 0.94]
            } else {
                pr.rgb
            }
        }
        Material::Shelving => {
            let level = 0.5;
            let zf = p[2] / level - fast_floor(p[2] / level) as f32;
            let along = tu / 1.0 - fast_floor(tu / 1.0) as f32;
            if zf < 0.08 {
                [0.90, 0.47, 0.08] // beam
            } else if along < 0.06 || n[2] > 0.7 {
                pr.rgb // upright, or the top
            } else {
                let bay = fast_floor(tu / 0.33) as i64;
                let shelf = fast_floor(p[2] / level) as i64;
                let hsh = cell_hash(scene.texture_seed ^ 0x5E1F, bay, shelf);
                let hb = (tu / 0.33 - bay as f32) < 0.05 || zf > 0.9;
                if hb {
                    [0.08, 0.08, 0.09] // gaps between cargo
                } else if hsh < -0.3 {
                    [0.62, 0.47, 0.30] // cardboard
                } else if hsh < 0.3 {
                    [0.82, 0.82, 0.78] // wrapped pallets
                } else {
                    [0.25, 0.35, 0.55]
                }
            }
        }
    }
}

// The AVX2 build exists on x86-64 only.
#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use std::sync::Arc;

    use hansel_core::{Intrinsics, RgbdFrame, WheelCommand};

    use super::{Renderer, View};
    use crate::{builtin, EpisodeConfig, FaultKind, Simulation};

    /// The AVX2 build must give the baseline build's frames bit for bit (no FMA, the same
    /// rounding everywhere), or results would depend on the CPU a campaign ran on.
    #[test]
    fn the_avx2_build_renders_the_baseline_frames_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            println!("test skipped: this CPU has no AVX2");
            return;
        }
        for (course, world) in [("triangle", "factory_hall"), ("arrows", "office")] {
            let scene = Arc::new(builtin::scene(course, world).unwrap());
            let mut sim =
                Simulation::new(scene.clone(), EpisodeConfig::new(9, FaultKind::None)).unwrap();
            let mut r = Renderer::new(Intrinsics::paper());
            let (mut a, mut b) = (RgbdFrame::default(), RgbdFrame::default());
            for i in 0..40 {
                let cam = sim.camera_pose();
                let view = View {
                    camera: &cam,
                    stamp: sim.time(),
                    show_line: true,
                    gap_arc_m: None,
                    dynamic: &[],
                    sensor: &sim.config().sensor,
                    noise_seed: 9,
                };
                r.render_impl(&scene, &view, &mut a);
                // SAFETY: the CPU supports AVX2 (checked above).
                unsafe { r.render_avx2(&scene, &view, &mut b) };
                assert_eq!(a.rgb, b.rgb, "{course}/{world} frame {i}: colour differs");
                let (za, zb): (Vec<u32>, Vec<u32>) = (
                    a.depth_m.iter().map(|z| z.to_bits()).collect(),
                    b.depth_m.iter().map(|z| z.to_bits()).collect(),
                );
                assert_eq!(za, zb, "{course}/{world} frame {i}: depth differs");
                // Drive a wide arc: floor, line, walls, shelving all come into view.
                sim.step(WheelCommand::new(0.2, 0.6));
            }
        }
    }
}
