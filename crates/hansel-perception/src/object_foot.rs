//! The foot of an object (hansel's addition to the paper's depth gate): floor-gated
//! pixels of the line's hue directly below pixels of that hue that stand *off* the
//! floor are the bottom of an object of the line's colour, not paint.
//!
//! Why: the floor gate (Eq. mask) keeps a pixel whose depth lies within
//! `floor_residual_m` of the floor plane. A box or cone of the line's own hue
//! (PROTOCOL.md section 7 draws them) stands on the floor, so its lowest 2 cm pass the
//! gate: a band of mask along its base. Where that band is the largest blob (the line
//! hidden or at the image's edge), or joins the line's blob, it is followed as the line,
//! its points go into the line memory, and the robot steers into the object. Paint lies
//! flat: going up an image column through paint, the paint ends at floor (or at the
//! near half's top), never at the same hue standing up. So the rule is stated in what
//! the camera measures, colour and depth, and holds for any object of the line's hue.
//!
//! What: the near half's rows from the top (farthest) down, starting as many rows
//! above it as `arm_height_m` spans there (and [`GAP_ROWS`] more); per column, a pixel of the colour mask that stands more than
//! `arm_height_m` above the floor plane (twice the gate's tolerance: depth noise makes
//! paint fail the gate, never by that much) arms the column; while armed, floor-gated
//! pixels below it are the object's foot and are cleared from the gated mask; colour
//! pixels between the two (the object's lowest centimetres above the gate) keep the
//! column as it is; [`GAP_ROWS`] rows in a row outside the colour mask (floor between
//! the object and paint nearer the camera) disarm it. A row's run of gated pixels that
//! holds a foot pixel is foot all along (and arms its columns): a cone's flanks are only
//! its lowest centimetres, whose own columns never rise high enough to arm. One pass, no allocation after the
//! first frame; the gated mask then goes on to Eq. mask's blur.

use hansel_core::is_valid_depth;

use crate::components::zero_prefix;

/// Rows outside the colour mask that end an object's column (the colour at its edge is
/// blended for a pixel or two), pixels.
pub const GAP_ROWS: u8 = 3;

/// Per-column state of the pass.
#[derive(Clone, Debug, Default)]
pub struct FootFilter {
    /// Rows left before the column disarms (0: disarmed).
    armed: Vec<u8>,
    /// Columns armed after the last row: while none is, a row costs only its colour
    /// mask's set stretches (the line), skipped to a word at a time.
    n_armed: usize,
}

impl FootFilter {
    pub fn new() -> FootFilter {
        FootFilter::default()
    }

    /// Starts a frame `width` columns wide.
    pub fn start(&mut self, width: usize) {
        self.armed.clear();
        self.armed.resize(width, 0);
        self.n_armed = 0;
    }

    /// One row, after the next farther one: `color` its colour mask, `gated` that mask
    /// with the floor gate (foot pixels cleared here), `depth_m` its depths and `plane`
    /// the floor plane on it (`FloorModel::plane_row`: a pixel's height above the floor
    /// is `z * (col[u] + row) + offset`). Returns the pixels cleared.
    pub fn row(
        &mut self,
        color: &[u8],
        gated: &mut [u8],
        depth_m: &[f32],
        plane: Option<(&[f32], f32, f32)>,
        arm_height_m: f32,
    ) -> usize {
        let Some((col, rc, off)) = plane else {
            return 0;
        };
        let stands = |u: usize| {
            let z = depth_m[u];
            is_valid_depth(z) && z * (col[u] + rc) + off > arm_height_m
        };
        if self.n_armed == 0 {
            // Nothing to clear: only what stands up arms its column.
            let mut u = 0;
            while u < color.len() {
                u += zero_prefix(&color[u..]);
                while u < color.len() && color[u] != 0 {
                    if gated[u] == 0 && stands(u) {
                        self.armed[u] = GAP_ROWS;
                        self.n_armed += 1;
                    }
                    u += 1;
                }
            }
            return 0;
        }
        // Armed columns mark their gated pixels (255 -> 1: foot) ...
        for (u, ((a, &c), g)) in self
            .armed
            .iter_mut()
            .zip(color)
            .zip(gated.iter_mut())
            .enumerate()
        {
            if c == 0 {
                *a = a.saturating_sub(1);
            } else if *g == 0 {
                if stands(u) {
                    *a = GAP_ROWS;
                }
            } else if *a > 0 {
                *g = 1;
            }
        }
        // ... and a run of gated pixels with a foot pixel in it is foot all along: a
        // cone's flanks are only its lowest centimetres, whose columns never arm.
        let mut cleared = 0;
        let mut u = 0;
        while u < gated.len() {
            if gated[u] == 0 {
                u += 1;
                continue;
            }
            let end = u + gated[u..].iter().take_while(|&&g| g != 0).count();
            if gated[u..end].contains(&1) {
                gated[u..end].fill(0);
                self.armed[u..end].fill(GAP_ROWS);
                cleared += end - u;
            }
            u = end;
        }
        self.n_armed = self.armed.iter().filter(|&&a| a > 0).count();
        cleared
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 40 x 30 near half: a slanted paint stripe on the floor, and an object standing
    /// in rows 10..20 of columns 25..35 (its hue, gated out) with its base band below
    /// (rows 20..24 of columns 22..38, gated in); then floor, then a paint patch nearer
    /// (rows 27..30) in the same columns.
    fn scene() -> (Vec<u8>, Vec<u8>) {
        let (w, h) = (40, 30);
        let mut color = vec![0u8; w * h];
        let mut gated = vec![0u8; w * h];
        for y in 0..h {
            let x0 = 5 + y / 3;
            for x in x0..x0 + 4 {
                color[y * w + x] = 255;
                gated[y * w + x] = 255;
            }
        }
        for y in (10..24).chain(27..30) {
            for x in 25..35 {
                color[y * w + x] = 255;
                gated[y * w + x] = if (10..20).contains(&y) { 0 } else { 255 };
            }
        }
        // The base band is wider than what stands above it (a cone's flanks).
        for y in 20..24 {
            for x in 22..38 {
                color[y * w + x] = 255;
                gated[y * w + x] = 255;
            }
        }
        (color, gated)
    }

    /// The pass with a plane under which a pixel's height is its depth value.
    fn run(color: &[u8], gated: &mut [u8], height: &[f32]) -> usize {
        let mut f = FootFilter::new();
        f.start(40);
        let col = [1.0f32; 40];
        let mut n = 0;
        for y in 0..30 {
            let r = y * 40..(y + 1) * 40;
            n += f.row(
                &color[r.clone()],
                &mut gated[r.clone()],
                &height[r],
                Some((&col, 0.0, 0.0)),
                0.04,
            );
        }
        n
    }

    #[test]
    fn the_base_band_goes_and_paint_stays() {
        let (color, before) = scene();
        let mut gated = before.clone();
        let cleared = run(&color, &mut gated, &vec![0.1; 40 * 30]);
        // The base band (4 rows x 16 columns, flanks included) is cleared, nothing else.
        assert_eq!(cleared, 64);
        for y in 0..30 {
            for x in 0..40 {
                let i = y * 40 + x;
                let foot = (20..24).contains(&y) && (22..38).contains(&x);
                assert_eq!(gated[i], if foot { 0 } else { before[i] }, "({x}, {y})");
            }
        }
    }

    #[test]
    fn without_depth_or_height_above_nothing_is_cleared() {
        // A sensor hole where the object stands: its pixels say nothing of height.
        let (color, before) = scene();
        let mut gated = before.clone();
        let mut depth = vec![0.1f32; 40 * 30];
        for d in depth[..20 * 40].iter_mut() {
            *d = f32::NAN;
        }
        assert_eq!(run(&color, &mut gated, &depth), 0);
        assert_eq!(gated, before);
        // Nor where what the gate refused stands lower than the arming height (paint
        // that depth noise took off the floor).
        let mut gated = before.clone();
        assert_eq!(run(&color, &mut gated, &vec![0.03; 40 * 30]), 0);
        assert_eq!(gated, before);
    }
}
