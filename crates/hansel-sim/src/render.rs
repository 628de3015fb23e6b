//! The RGB-D renderer: one ray per pixel through a pinhole camera (PROTOCOL.md
//! section 1), cast against the floor plane and the scene's primitives.
//!
//! Rays are scaled so that their camera-z component is 1: the ray parameter `t` of a
//! hit is then its z-depth, which is what the depth image holds. Primitives are culled
//! per frame by their projected bounds, so most pixels test only the floor. Colour is
//! base colour x texture x light (+ the floor's specular highlight); the line's edges
//! are anti-aliased analytically from the distance field and the pixel's footprint on
//! the floor. Sensor noise is a counter-based hash of (seed, stamp, pixel), so a frame
//! is the same whatever renders it, in whatever order.

use hansel_core::rng::splitmix64;
use hansel_core::{Intrinsics, Pose3, RgbdFrame, Stamp, INVALID_DEPTH};

use crate::scene::{Material, Prim, Scene, Solid, CONE_BAND};
use crate::texture::{cell_hash, fast_floor, Level};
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
    gauss: Vec<f32>,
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

fn intersect(solid: &Solid, o: [f32; 3], d: [f32; 3], t_max: f32) -> Option<Hit> {
    match solid {
        Solid::Convex { planes } => {
            // Cyrus-Beck clipping of the ray against the half-spaces.
            let (mut t0, mut t1) = (NEAR, t_max);
            let mut face = usize::MAX;
            for (k, p) in planes.iter().enumerate() {
                let n = [p[0], p[1], p[2]];
                let denom = dot3(n, d);
                let num = p[3] - dot3(n, o);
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

impl Renderer {
    pub fn new(k: Intrinsics) -> Renderer {
        // Inverse normal CDF at 1024 quantiles: a Gaussian draw from 10 random bits.
        let gauss = (0..1024)
            .map(|i| inverse_normal_cdf((i as f64 + 0.5) / 1024.0) as f32)
            .collect();
        Renderer {
            k,
            gauss,
            cands: Vec::new(),
            row: Vec::new(),
            grid: Vec::new(),
            grid_row: Vec::new(),
            grid_w: 0,
            grid_h: 0,
            rgb_row: Vec::new(),
            z_row: Vec::new(),
        }
    }

    pub fn intrinsics(&self) -> &Intrinsics {
        &self.k
    }

    /// Renders `view` of `scene` into `out` (resized on first use only).
    pub fn render(&mut self, scene: &Scene, view: &View, out: &mut RgbdFrame) {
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
        let noisy_colour = sensor.colour_sigma > 0.0;
        let noisy_depth = sensor.depth_noise_per_m2 > 0.0;
        let drop_below = (sensor.dropout.clamp(0.0, 1.0) * 16384.0) as u64;
        let noisy = noisy_colour || noisy_depth || drop_below > 0;
        let inv_factor = 1.0 / sensor.depth_factor;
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
                    self.row.push((c.u0, c.u1, c.idx));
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
            if du[2] == 0.0 {
                // No roll: the floor's depth is the row's, the floor point advances
                // linearly and the footprint (mip level) is the row's.
                let t_row = if dz0 < -1e-9 {
                    -o[2] / dz0
                } else {
                    f32::INFINITY
                };
                if t_row.is_finite() {
                    let fp = t_row / fx / graze_sqrt;
                    let p0 = [o[0] + t_row * base[0], o[1] + t_row * base[1]];
                    let dp = [t_row * du[0], t_row * du[1]];
                    floor.shade_row(p0, dp, fp, &self.grid_row, &mut self.rgb_row);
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

            // Pass 2, the primitives in front of the floor.
            for &(u0, u1, idx) in &self.row {
                let pr = prim(idx);
                for u in u0 as usize..=u1 as usize {
                    let uf = u as f32;
                    let d = [
                        base[0] + uf * du[0],
                        base[1] + uf * du[1],
                        base[2] + uf * du[2],
                    ];
                    if let Some(hh) = intersect(&pr.solid, o, d, self.z_row[u]) {
                        let t = hh.t;
                        let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
                        let albedo = surface_albedo(scene, pr, p, hh.normal, t / fx / graze_sqrt);
                        let n = hh.normal;
                        let mut light = scene.ambient + scene.sun * dot3(n, scene.sun_dir).max(0.0);
                        for l in &scene.lamps {
                            light += l.diffuse(p, n);
                        }
                        self.z_row[u] = t;
                        self.rgb_row[3 * u..3 * u + 3].copy_from_slice(&[
                            albedo[0] * light,
                            albedo[1] * light,
                            albedo[2] * light,
                        ]);
                    }
                }
            }

            // Pass 3, the sensor: colour noise, depth range, noise, dropouts, quantisation.
            let pix_row = v * w;
            let out_rgb = &mut out.rgb[3 * pix_row..3 * (pix_row + w)];
            let out_z = &mut out.depth_m[pix_row..pix_row + w];
            for u in 0..w {
                let bits = if noisy {
                    splitmix64(frame_seed ^ (pix_row + u) as u64)
                } else {
                    0
                };
                for k in 0..3 {
                    let mut val = self.rgb_row[3 * u + k] * 255.0;
                    if noisy_colour {
                        val +=
                            sensor.colour_sigma * self.gauss[((bits >> (10 * k)) & 1023) as usize];
                    }
                    // Round half up without a libm call; `as` saturates below 0.
                    out_rgb[3 * u + k] = ((val + 0.5) as i32).clamp(0, 255) as u8;
                }
                let z = self.z_row[u];
                out_z[u] = if z >= sensor.min_range_m
                    && z <= sensor.max_range_m
                    && ((bits >> 40) & 16383) >= drop_below
                {
                    let zn = if noisy_depth {
                        z + sensor.depth_noise_per_m2
                            * z
                            * z
                            * self.gauss[((bits >> 30) & 1023) as usize]
                    } else {
                        z
                    };
                    // Quantised like a 16-bit sensor, with the same arithmetic as the
                    // TUM reader (units times 1/factor), so written frames read back
                    // bit for bit.
                    ((zn * sensor.depth_factor + 0.5) as u32) as f32 * inv_factor
                } else {
                    INVALID_DEPTH
                };
            }
        }
    }

    /// The floor's diffuse light and specular highlight on a coarse pixel grid: both
    /// vary slowly across the image, and per-pixel lamp sums would dominate the cost.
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

    /// A whole row whose floor point is `p0 + u * dp` with footprint `fp`.
    fn shade_row(
        &self,
        p0: [f32; 2],
        dp: [f32; 2],
        fp: f32,
        grid_row: &[[f32; 2]],
        out: &mut [f32],
    ) {
        let lvl = self.scene.floor_texture.level_for(fp);
        let inv_fp = 1.0 / fp;
        let mut tile = (i32::MIN, i32::MIN);
        let mut tv = 1.0;
        for (u, px) in out.chunks_exact_mut(3).enumerate() {
            let uf = u as f32;
            let p = [p0[0] + uf * dp[0], p0[1] + uf * dp[1]];
            // The tile changes every few hundred pixels at most: hash it once.
            let t = (
                fast_floor(p[0] * self.inv_tile),
                fast_floor(p[1] * self.inv_tile),
            );
            if t != tile {
                tile = t;
                tv = self.tile_var(t.0, t.1);
            }
            px.copy_from_slice(&self.shade(p, inv_fp, lvl, tv, grid_row, uf));
        }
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

/// Base colour of a primitive's surface at `p` (normal `n`), with its material.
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
            let zf = p[2] / level - (p[2] / level).floor();
            let along = tu / 1.0 - (tu / 1.0).floor();
            if zf < 0.08 {
                [0.90, 0.47, 0.08] // beam
            } else if along < 0.06 || n[2] > 0.7 {
                pr.rgb // upright, or the top
            } else {
                let bay = (tu / 0.33).floor() as i64;
                let shelf = (p[2] / level).floor() as i64;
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

/// Acklam's rational approximation of the inverse normal CDF (|error| < 1.2e-9).
#[allow(clippy::excessive_precision)] // the coefficients as published
fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383577518672690e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549671010366219,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let pl = 0.02425;
    if p < pl {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - pl {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -inverse_normal_cdf(1.0 - p)
    }
}
