//! Top-down maps: the course, the obstacles and world objects, and paths drawn on an
//! RGB raster (written as PNG by the caller). Anti-aliasing is not needed for a map.

use crate::geometry::{Shape2, P2};
use crate::scene::Scene;

/// An RGB raster with a metric frame: `px_per_m` pixels per metre, world y up.
pub struct MapCanvas {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
    origin: P2,
    px_per_m: f64,
}

impl MapCanvas {
    /// A white canvas covering the scene's course and objects with a margin.
    pub fn for_scene(scene: &Scene, px_per_m: f64) -> MapCanvas {
        let (mut lo, mut hi) = scene.course.bounds();
        for p in &scene.prims {
            lo = [lo[0].min(p.lo[0] as f64), lo[1].min(p.lo[1] as f64)];
            hi = [hi[0].max(p.hi[0] as f64), hi[1].max(p.hi[1] as f64)];
        }
        let m = 0.3;
        let origin = [lo[0] - m, lo[1] - m];
        let width = ((hi[0] - lo[0] + 2.0 * m) * px_per_m).ceil() as u32;
        let height = ((hi[1] - lo[1] + 2.0 * m) * px_per_m).ceil() as u32;
        let mut c = MapCanvas {
            width,
            height,
            rgb: vec![255; 3 * width as usize * height as usize],
            origin,
            px_per_m,
        };
        for p in &scene.prims {
            let col = match p.origin {
                crate::scene::Origin::World => [170, 170, 170],
                _ => [
                    (p.rgb[0] * 255.0) as u8,
                    (p.rgb[1] * 255.0) as u8,
                    (p.rgb[2] * 255.0) as u8,
                ],
            };
            c.fill_shape(&p.footprint, col);
        }
        let line = &scene.course.line.points;
        let lw = (scene.course.line_width_m * px_per_m / 2.0).max(1.0);
        for i in 0..line.len() {
            c.segment(
                line[i],
                line[(i + 1) % line.len()],
                lw,
                scene.course.line_rgb,
            );
        }
        c
    }

    fn to_px(&self, p: P2) -> (f64, f64) {
        (
            (p[0] - self.origin[0]) * self.px_per_m,
            self.height as f64 - (p[1] - self.origin[1]) * self.px_per_m,
        )
    }

    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.width && (y as u32) < self.height {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Fills a floor shape.
    pub fn fill_shape(&mut self, s: &Shape2, c: [u8; 3]) {
        let (lo, hi) = match s {
            Shape2::Rect(r) => {
                let cs = r.corners();
                cs.iter()
                    .fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| {
                        (
                            [lo[0].min(p[0]), lo[1].min(p[1])],
                            [hi[0].max(p[0]), hi[1].max(p[1])],
                        )
                    })
            }
            Shape2::Circle { centre, radius } => (
                [centre[0] - radius, centre[1] - radius],
                [centre[0] + radius, centre[1] + radius],
            ),
        };
        let (x0, y1) = self.to_px(lo);
        let (x1, y0) = self.to_px(hi);
        for y in y0.floor() as i64..=y1.ceil() as i64 {
            for x in x0.floor() as i64..=x1.ceil() as i64 {
                let p = [
                    self.origin[0] + (x as f64 + 0.5) / self.px_per_m,
                    self.origin[1] + (self.height as f64 - y as f64 - 0.5) / self.px_per_m,
                ];
                if s.distance_to(p) <= 0.0 {
                    self.put(x, y, c);
                }
            }
        }
    }

    /// A segment `half_px` pixels either side of its centre line.
    pub fn segment(&mut self, a: P2, b: P2, half_px: f64, c: [u8; 3]) {
        let (ax, ay) = self.to_px(a);
        let (bx, by) = self.to_px(b);
        let r = half_px.max(0.5);
        for y in (ay.min(by) - r).floor() as i64..=(ay.max(by) + r).ceil() as i64 {
            for x in (ax.min(bx) - r).floor() as i64..=(ax.max(bx) + r).ceil() as i64 {
                let (_, d2) =
                    crate::geometry::closest_on_segment([x as f64, y as f64], [ax, ay], [bx, by]);
                if d2 <= r * r {
                    self.put(x, y, c);
                }
            }
        }
    }

    /// A path as a polyline.
    pub fn path(&mut self, pts: &[P2], half_px: f64, c: [u8; 3]) {
        for w in pts.windows(2) {
            self.segment(w[0], w[1], half_px, c);
        }
    }

    /// A filled disc of `radius_px` pixels (markers: start, faults, breadcrumbs).
    pub fn dot(&mut self, p: P2, radius_px: f64, c: [u8; 3]) {
        self.segment(p, p, radius_px, c);
    }
}
