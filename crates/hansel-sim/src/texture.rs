//! Procedural textures, deterministic from the world's texture seed.
//!
//! A texture is a square tile of grey levels (128 = the material's own colour) with a
//! mip pyramid; the renderer picks the level whose texel matches the pixel's footprint
//! on the surface, which keeps distant floor from shimmering (shimmer would feed the
//! visual odometry false corners). Carpet tiles get fibre noise and blotches at every
//! scale (corners for VO at every distance, as PROTOCOL.md asks of the office); concrete
//! gets soft mottling and almost no fine structure (little for VO, as in a factory).

use hansel_core::rng::{splitmix64, Rng};

use crate::world::FloorMaterial;

/// A square, tiling texture with its mip pyramid; level 0 has `size` texels per side.
#[derive(Clone, Debug)]
pub struct Texture {
    levels: Vec<Level>,
}

/// One mip level: `n` x `n` texels (`n` a power of two) of `1 / inv_texel_m` metres.
#[derive(Clone, Debug)]
pub struct Level {
    n: usize,
    inv_texel_m: f32,
    data: Vec<u8>,
    /// For the floor's row sampler: at every texel (i, j) the four texels of its
    /// bilinear footprint, (i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1), one byte
    /// each, so that a sample is one load. Stored in 4 x 4 blocks of one cache line
    /// (see [`Level::quad_index`]), whatever direction a row of pixels crosses it.
    /// Empty unless built with [`Texture::with_quads`].
    quad: Vec<u32>,
    /// log2 of the blocks per side (`n / 4`).
    block_shift: u32,
}

impl Level {
    /// Bilinear sample between texel centres, tiling.
    #[inline(always)]
    pub fn sample(&self, x: f32, y: f32) -> f32 {
        let n = self.n;
        let mask = n - 1;
        let gx = x * self.inv_texel_m - 0.5;
        let gy = y * self.inv_texel_m - 0.5;
        let fx = fast_floor(gx);
        let fy = fast_floor(gy);
        let (ax, ay) = (gx - fx as f32, gy - fy as f32);
        let i0 = (fx as usize) & mask;
        let j0 = (fy as usize) & mask;
        let i1 = (i0 + 1) & mask;
        let j1 = (j0 + 1) & mask;
        let d = &self.data;
        let t = |i: usize, j: usize| d[j * n + i] as f32;
        let top = t(i0, j0) + (t(i1, j0) - t(i0, j0)) * ax;
        let bot = t(i0, j1) + (t(i1, j1) - t(i0, j1)) * ax;
        top + (bot - top) * ay
    }

    /// Texels per side (a power of two).
    #[inline(always)]
    pub fn size(&self) -> usize {
        self.n
    }

    /// Texels per metre.
    #[inline(always)]
    pub fn inv_texel_m(&self) -> f32 {
        self.inv_texel_m
    }

    /// Where texel (i, j) (both already wrapped to `0..n`) is stored in [`Level::quads`].
    #[inline(always)]
    pub fn quad_index(&self, i: u32, j: u32) -> u32 {
        (((j >> 2) << self.block_shift) + (i >> 2)) << 4 | (j & 3) << 2 | (i & 3)
    }

    /// The packed bilinear footprints (empty unless the texture has them).
    #[inline(always)]
    pub fn quads(&self) -> &[u32] {
        &self.quad
    }

    fn build_quads(&mut self) {
        let n = self.n;
        let mask = n - 1;
        let d = &self.data;
        let mut quad = vec![0u32; n * n];
        for j in 0..n {
            for i in 0..n {
                let (i1, j1) = ((i + 1) & mask, (j + 1) & mask);
                let q = d[j * n + i] as u32
                    | (d[j * n + i1] as u32) << 8
                    | (d[j1 * n + i] as u32) << 16
                    | (d[j1 * n + i1] as u32) << 24;
                quad[self.quad_index(i as u32, j as u32) as usize] = q;
            }
        }
        self.quad = quad;
    }
}

/// `floor` as an integer without a libm call (targets without SSE4.1 have no floor
/// instruction, and `f32::floor` then costs a function call per pixel).
#[inline(always)]
pub fn fast_floor(x: f32) -> i32 {
    let i = x as i32;
    i - (x < i as f32) as i32
}

/// 1.5 * 2^23: adding it rounds an f32 of magnitude below 2^22 to an integer.
const ROUND_MAGIC: f32 = 12_582_912.0;

/// `floor`, in f32 arithmetic only (add, subtract, compare: the compiler vectorises it
/// on baseline SSE2, which has neither a floor instruction nor a cheap saturating
/// float-to-int conversion). Exact for |x| < 2^22; finite but meaningless beyond.
#[inline(always)]
pub fn floor_f(x: f32) -> f32 {
    let r = (x + ROUND_MAGIC) - ROUND_MAGIC; // x rounded to nearest
    r - if r > x { 1.0 } else { 0.0 }
}

/// `x` rounded to the nearest integer (ties to even), as f32 and as i32, in f32
/// arithmetic and bit moves only. Exact for |x| < 2^22; arbitrary (never a panic)
/// beyond.
#[inline(always)]
pub fn round_fi(x: f32) -> (f32, i32) {
    let m = x + ROUND_MAGIC;
    (
        m - ROUND_MAGIC,
        m.to_bits() as i32 - ROUND_MAGIC.to_bits() as i32,
    )
}

/// [`fast_floor`] in f32 arithmetic and bit moves only (see [`floor_f`]): equal to it
/// for |x| < 2^22; an arbitrary value (never a panic) beyond.
#[inline(always)]
pub fn floor_i(x: f32) -> i32 {
    (floor_f(x) + ROUND_MAGIC).to_bits() as i32 - ROUND_MAGIC.to_bits() as i32
}

/// Texels per side of every texture at level 0.
const SIZE: usize = 1024;

impl Texture {
    /// Grey level (128 = neutral) at world position (x, y) for a footprint of `fp_m`.
    #[inline(always)]
    pub fn sample(&self, x: f32, y: f32, fp_m: f32) -> f32 {
        self.level_for(fp_m).sample(x, y)
    }

    /// The mip level whose texel best matches a footprint of `fp_m` metres.
    #[inline(always)]
    pub fn level_for(&self, fp_m: f32) -> &Level {
        let ratio = fp_m * self.levels[0].inv_texel_m;
        let lvl = if ratio < 1.5 {
            0
        } else if ratio < 3.0 {
            1
        } else if ratio < 6.0 {
            2
        } else {
            3
        };
        &self.levels[lvl.min(self.levels.len() - 1)]
    }

    fn from_level0(texel_m: f32, data: Vec<u8>) -> Texture {
        let mut levels = vec![(SIZE, data)];
        while levels.len() < 4 {
            let (n, prev) = &levels[levels.len() - 1];
            let n = *n;
            let m = n / 2;
            let mut next = vec![0u8; m * m];
            for j in 0..m {
                for i in 0..m {
                    let s = prev[2 * j * n + 2 * i] as u32
                        + prev[2 * j * n + 2 * i + 1] as u32
                        + prev[(2 * j + 1) * n + 2 * i] as u32
                        + prev[(2 * j + 1) * n + 2 * i + 1] as u32;
                    next[j * m + i] = ((s + 2) / 4) as u8;
                }
            }
            levels.push((m, next));
        }
        let levels = levels
            .into_iter()
            .enumerate()
            .map(|(k, (n, data))| Level {
                n,
                inv_texel_m: 1.0 / (texel_m * (1u32 << k) as f32),
                data,
                quad: Vec::new(),
                block_shift: (n / 4).trailing_zeros(),
            })
            .collect();
        Texture { levels }
    }

    /// Adds the packed bilinear footprints that [`Level::quads`] returns (4 bytes per
    /// texel more: only the floor, which the renderer samples row by row, needs them).
    pub fn with_quads(mut self) -> Texture {
        for l in &mut self.levels {
            l.build_quads();
        }
        self
    }
}

/// Smooth value noise on a periodic lattice of `cells` cells across the tile.
fn value_noise(rng: &mut Rng, cells: usize, out: &mut [f32], amp: f32) {
    let lattice: Vec<f32> = (0..cells * cells)
        .map(|_| rng.range(-1.0, 1.0) as f32)
        .collect();
    let step = cells as f32 / SIZE as f32;
    for j in 0..SIZE {
        let gy = j as f32 * step;
        let iy = gy.floor() as usize;
        let fy = gy - iy as f32;
        let fy = fy * fy * (3.0 - 2.0 * fy);
        let (y0, y1) = (iy % cells, (iy + 1) % cells);
        for i in 0..SIZE {
            let gx = i as f32 * step;
            let ix = gx.floor() as usize;
            let fx = gx - ix as f32;
            let fx = fx * fx * (3.0 - 2.0 * fx);
            let (x0, x1) = (ix % cells, (ix + 1) % cells);
            let a = lattice[y0 * cells + x0] * (1.0 - fx) + lattice[y0 * cells + x1] * fx;
            let b = lattice[y1 * cells + x0] * (1.0 - fx) + lattice[y1 * cells + x1] * fx;
            out[j * SIZE + i] += amp * (a * (1.0 - fy) + b * fy);
        }
    }
}

/// Hard-edged blotches (fleck, grit): axis-aligned squares of random size and tone.
fn blotches(rng: &mut Rng, count: usize, min_px: usize, max_px: usize, amp: f32, out: &mut [f32]) {
    for _ in 0..count {
        let s = min_px + rng.below((max_px - min_px + 1) as u64) as usize;
        let x0 = rng.below(SIZE as u64) as usize;
        let y0 = rng.below(SIZE as u64) as usize;
        let v = rng.range(-1.0, 1.0) as f32 * amp;
        for dy in 0..s {
            for dx in 0..s {
                out[((y0 + dy) % SIZE) * SIZE + (x0 + dx) % SIZE] += v;
            }
        }
    }
}

fn quantise(field: &[f32]) -> Vec<u8> {
    field
        .iter()
        .map(|v| (128.0 + 128.0 * v).round().clamp(1.0, 255.0) as u8)
        .collect()
}

/// The floor's detail texture for a material; `contrast` in [0, 1] scales it.
pub fn floor_texture(material: FloorMaterial, contrast: f32, seed: u64) -> Texture {
    let mut rng = Rng::derive(seed, 0xF100);
    let mut f = vec![0f32; SIZE * SIZE];
    let texel_m = 0.004;
    match material {
        FloorMaterial::CarpetTiles => {
            // Fibre: per-texel noise, lightly smoothed so that it survives the mip chain.
            let mut white: Vec<f32> = (0..SIZE * SIZE)
                .map(|_| rng.range(-1.0, 1.0) as f32)
                .collect();
            box3(&mut white);
            for (o, w) in f.iter_mut().zip(&white) {
                *o += 0.35 * contrast * w;
            }
            value_noise(&mut rng, 128, &mut f, 0.20 * contrast); // 3 cm blotches
            value_noise(&mut rng, 16, &mut f, 0.10 * contrast); // 25 cm shading
            blotches(&mut rng, 9000, 2, 6, 0.45 * contrast, &mut f); // flecks, 1-2.5 cm
        }
        FloorMaterial::Concrete => {
            value_noise(&mut rng, 8, &mut f, 0.45 * contrast); // 0.5 m mottling
            value_noise(&mut rng, 32, &mut f, 0.25 * contrast);
            let mut white: Vec<f32> = (0..SIZE * SIZE)
                .map(|_| rng.range(-1.0, 1.0) as f32)
                .collect();
            box3(&mut white);
            for (o, w) in f.iter_mut().zip(&white) {
                *o += 0.08 * contrast * w;
            }
            blotches(&mut rng, 300, 1, 3, 0.5 * contrast, &mut f); // rare pits
        }
    }
    Texture::from_level0(texel_m, quantise(&f)).with_quads()
}

/// A general-purpose surface texture for walls, boxes and shelves (8 mm texels).
pub fn surface_texture(seed: u64) -> Texture {
    let mut rng = Rng::derive(seed, 0x5EF);
    let mut f = vec![0f32; SIZE * SIZE];
    value_noise(&mut rng, 64, &mut f, 0.12);
    value_noise(&mut rng, 8, &mut f, 0.10);
    let mut white: Vec<f32> = (0..SIZE * SIZE)
        .map(|_| rng.range(-1.0, 1.0) as f32)
        .collect();
    box3(&mut white);
    for (o, w) in f.iter_mut().zip(&white) {
        *o += 0.10 * w;
    }
    // Posters, switches, marks: hard-edged rectangles with corners for VO.
    for _ in 0..120 {
        let w = 8 + rng.below(40) as usize;
        let h = 8 + rng.below(40) as usize;
        let x0 = rng.below(SIZE as u64) as usize;
        let y0 = rng.below(SIZE as u64) as usize;
        let v = rng.range(-0.5, 0.5) as f32;
        for dy in 0..h {
            for dx in 0..w {
                f[((y0 + dy) % SIZE) * SIZE + (x0 + dx) % SIZE] += v;
            }
        }
    }
    Texture::from_level0(0.008, quantise(&f))
}

/// In-place 3x3 box filter on the periodic tile.
fn box3(f: &mut [f32]) {
    let src = f.to_vec();
    for j in 0..SIZE {
        for i in 0..SIZE {
            let mut s = 0.0;
            for dj in [SIZE - 1, 0, 1] {
                for di in [SIZE - 1, 0, 1] {
                    s += src[((j + dj) % SIZE) * SIZE + (i + di) % SIZE];
                }
            }
            f[j * SIZE + i] = s / 9.0 * 2.0; // a box filter shrinks white noise: rescale
        }
    }
}

/// A stable pseudo-random value in [-1, 1) for an integer cell (tile colours, cargo).
#[inline]
pub fn cell_hash(seed: u64, i: i64, j: i64) -> f32 {
    let h = splitmix64(seed ^ splitmix64((i as u64) ^ (j as u64).rotate_left(32)));
    (h >> 40) as f32 / (1u64 << 23) as f32 - 1.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn textures_are_deterministic_and_office_has_more_detail() {
        let a = floor_texture(FloorMaterial::CarpetTiles, 0.5, 3);
        let b = floor_texture(FloorMaterial::CarpetTiles, 0.5, 3);
        assert_eq!(a.levels[0].data, b.levels[0].data);
        let c = floor_texture(FloorMaterial::Concrete, 0.5, 3);
        // Fine detail = mean absolute difference of horizontal neighbours.
        let detail = |t: &Texture| {
            let d = &t.levels[0].data;
            d.windows(2)
                .map(|w| (w[0] as i32 - w[1] as i32).abs() as f64)
                .sum::<f64>()
                / d.len() as f64
        };
        assert!(
            detail(&a) > 3.0 * detail(&c),
            "{} vs {}",
            detail(&a),
            detail(&c)
        );
    }
}
