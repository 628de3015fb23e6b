//! Line acquisition: h* learned from the most line-like blob on the floor (hansel's
//! addition; the paper seeds h* from a fixed region at the bottom centre of the frame,
//! which holds no line when the robot stands at a corner, on a tight curve or beside
//! the line).
//!
//! While h* is unknown (and no line colour was given), every frame's near half is
//! searched for the line without a hue band:
//! 1. the saturated pixels (S >= s_min, V >= v_min, any hue);
//! 2. the floor gate (nominal thresholds): a box or cone of any colour stands above the
//!    floor plane and drops out here, as the paper intends for the line's own hue;
//! 3. the hue histogram of what is left, and its modes (the most populated `delta_h`
//!    bands, up to `MAX_MODES`): a floor that is itself saturated (a blue carpet) is
//!    one mode and the line another, so the two are split by hue before their blobs
//!    are, instead of merging into one blob that is neither long nor narrow. A mode
//!    that holds more than `FLOOR_COVER` of the floor seen in the near half (its
//!    floor-gated pixels, saturated or not) is the floor's and is passed over: a line
//!    at most 8 cm wide covers about a quarter of the near half's floor seen from the
//!    protocol's mount (0.31 m across at the bottom row, 0.52 m at the middle one), a
//!    third when it crosses the view diagonally;
//! 4. for each mode, the pixels within `delta_h` of it, the median blur of Eq. mask,
//!    then 8-connected components of at least `near_min_area_px`;
//! 5. each blob's pixels on every 4th row are back-projected onto the floor and their
//!    spread measured (the principal axes of their second moments): a painted line is
//!    long (at least `acquire_min_length_m` along its major axis) and narrow (at most
//!    `acquire_max_width_m` across its own direction, row by row, the median over its
//!    rows: a curved line is narrow all along it, though its pixels spread wide across
//!    the major axis; but not thinner than `acquire_min_width_m`, a seam or a glint)
//!    and bounded by floor on both sides (at most half of its row runs
//!    end at the image's left or right edge: a sliver of saturated floor between the
//!    line and the frame's edge is long and narrow too, but the frame cuts it), and
//!    paint on the floor, not a piece of it (at most `SURFACE_SHARE` of the pixels
//!    around it have its hue and nearly its saturation: the floor beyond a glossy
//!    highlight's edge, or beside a band that the light or the floor gate lifts over
//!    `s_min`, is the same brown or magenta just under it), and the
//!    blob that is longest on the floor wins (a band of tinted floor that the light lifts
//!    over `s_min` may be as long as the line in view, but is wider than any painted
//!    line: ranked by elongation instead, a short streak of another hue beat the line);
//! 6. h* is the circular median hue of the winner's pixels.
//!
//! A stain, a coloured floor tile or a reflection is not long and narrow on the floor;
//! a box's base is not on it; the floor's own mode is one wide blob or many small ones. What the search cannot tell apart is a second painted line
//! of another colour, which the robot would then follow: give the colour
//! (`line_rgb`) where that can happen.

use hansel_core::{CameraMount, Intrinsics, RgbdFrame};

use crate::components::ConnectedComponents;
use crate::error::Result;
use crate::floor_model::FloorModel;
use crate::hsv::rgb_to_hsv_pixel;
use crate::hue_model::{circular_median, hue_distance};
use crate::median_blur::MedianBlur;
use crate::params::{PerceptionParams, TrackerMode};

/// What the search found: the winner's hue and its extent on the floor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Acquired {
    /// Circular median hue of the blob, OpenCV units.
    pub hue: f32,
    pub length_m: f64,
    pub width_m: f64,
    pub area_px: u32,
}

/// Hue modes tried per search: the floor, the line and two more (a second marking, a
/// coloured tile pattern). Each costs one blur and labelling of the near half.
pub const MAX_MODES: usize = 4;

/// The share of the floor seen in the near half (floor-gated pixels of any colour) above
/// which a hue mode is the floor's, not a line's.
pub const FLOOR_COVER: f64 = 0.5;

/// Pixels outside a blob at which its surroundings are read (`surface_share`): beyond
/// the median blur's reach and the antialiased edge of a painted line.
pub const BORDER_PX: usize = 4;

/// A surrounding pixel of the blob's hue is the same surface when its saturation is at
/// least this share of the blob's: a line is at least 0.62 saturated where the floor
/// shares its hue only below 0.3 (the generator's rule, PROTOCOL.md section 7), a
/// ratio under 0.49, while a patch of floor just over `s_min` has its surroundings
/// just under it.
pub const SURFACE_SAT_RATIO: f64 = 0.6;

/// Above this share of same-surface surroundings a blob is floor, not paint on it (a
/// line that touches an object of its own colour has that much of its border only
/// where the object is).
pub const SURFACE_SHARE: f64 = 0.4;

/// The search's buffers (the near half of a frame), sized at construction.
#[derive(Clone, Debug)]
pub struct LineSearch {
    width: usize,
    rows: usize,
    row0: usize,
    hue: Vec<u8>,
    sat: Vec<u8>,
    gated: Vec<u8>,
    band: Vec<u8>,
    blurred: Vec<u8>,
    blur: MedianBlur,
    cc: ConnectedComponents,
}

impl LineSearch {
    /// Buffers for the near half (rows `h/2..h`) of `k`'s frames.
    pub fn new(k: &Intrinsics) -> LineSearch {
        let (w, h) = (k.width as usize, k.height as usize);
        let row0 = h / 2;
        let n = w * (h - row0);
        LineSearch {
            width: w,
            rows: h - row0,
            row0,
            hue: vec![0; n],
            sat: vec![0; n],
            gated: vec![0; n],
            band: vec![0; n],
            blurred: vec![0; n],
            blur: MedianBlur::new(),
            cc: ConnectedComponents::new(),
        }
    }

    /// The most line-like floor blob of `frame`'s near half, if any. `floor` must have
    /// been updated on `frame`; `p` are the tracker's parameters (for this camera).
    pub fn search(
        &mut self,
        frame: &RgbdFrame,
        floor: &FloorModel,
        p: &PerceptionParams,
        k: &Intrinsics,
        mount: &CameraMount,
    ) -> Result<Option<Acquired>> {
        let (w, row0) = (self.width, self.row0);
        // 1. Saturated pixels of any hue, and their hues.
        let rgb = &frame.rgb[3 * w * row0..];
        for ((px, h), s) in rgb
            .chunks_exact(3)
            .zip(self.hue.iter_mut())
            .zip(self.sat.iter_mut())
        {
            let [hh, ss, vv] = rgb_to_hsv_pixel(px[0], px[1], px[2]);
            *h = hh;
            *s = if ss >= p.s_min && vv >= p.v_min {
                255
            } else {
                0
            };
        }
        // 2. The floor gate, and the floor's pixels whatever their colour (the floor
        // cover rule's whole: `band` is all set, `blurred` takes the gated copy).
        let gate = p.floor_gate_for(TrackerMode::Normal);
        self.band.fill(255);
        for (r, ((srow, grow), (brow, frow))) in self
            .sat
            .chunks_exact(w)
            .zip(self.gated.chunks_exact_mut(w))
            .zip(
                self.band
                    .chunks_exact(w)
                    .zip(self.blurred.chunks_exact_mut(w)),
            )
            .enumerate()
        {
            floor.gate_row(&frame.depth_m, row0 + r, gate, srow, grow);
            floor.gate_row(&frame.depth_m, row0 + r, gate, brow, frow);
        }
        let floor_seen = self.blurred.iter().filter(|&&b| b != 0).count();
        // 3. The hue modes of the gated pixels.
        let mut hist = [0u32; 180];
        for (&h, &g) in self.hue.iter().zip(&self.gated) {
            if g != 0 {
                hist[(h as usize).min(179)] += 1;
            }
        }
        let floor_px = (FLOOR_COVER * floor_seen as f64) as u32;
        let modes = hue_modes(&hist, p.delta_h, p.near_min_area_px);
        // 4.-5. Per mode, the longest narrow blob on the floor; the longest of all wins.
        let mut best: Option<Acquired> = None;
        for (mode, px) in modes.into_iter().flatten() {
            if px > floor_px {
                continue;
            }
            for ((b, &h), &g) in self.band.iter_mut().zip(&self.hue).zip(&self.gated) {
                *b = if g != 0 && hue_distance(h as f32, mode) <= p.delta_h {
                    255
                } else {
                    0
                };
            }
            self.blur.apply(
                &self.band,
                &mut self.blurred,
                w,
                self.rows,
                p.median_ksize as usize,
            )?;
            self.cc.label(&self.blurred, w, self.rows)?;
            let mut winner: Option<(f64, f64, u32, u32)> = None;
            for s in self.cc.stats() {
                if s.area_px < p.near_min_area_px {
                    continue;
                }
                let Some((length_m, _)) = self.floor_extent(s.label, k, mount) else {
                    continue;
                };
                let Some(width_m) = self.local_width_m(s.label, k, mount) else {
                    continue;
                };
                if length_m < p.acquire_min_length_m
                    || width_m > p.acquire_max_width_m
                    || width_m < p.acquire_min_width_m
                    || self.cut_by_frame(s.label)
                    || self.surface_share(s.label, mode, p.delta_h, frame) > SURFACE_SHARE
                {
                    continue;
                }
                if winner.is_none_or(|(l, ..)| length_m > l) {
                    winner = Some((length_m, width_m, s.area_px, s.label));
                }
            }
            let Some((length_m, width_m, area_px, label)) = winner else {
                continue;
            };
            if best.is_some_and(|b| b.length_m >= length_m) {
                continue;
            }
            // 6. Its hue.
            let mut blob_hist = [0u32; 180];
            let hue = &self.hue;
            self.cc.for_each_run(label, |y, x0, x1| {
                for &h in &hue[y * w + x0..y * w + x1] {
                    blob_hist[(h as usize).min(179)] += 1;
                }
            });
            if let Some(hue) = circular_median(&blob_hist) {
                best = Some(Acquired {
                    hue,
                    length_m,
                    width_m,
                    area_px,
                });
            }
        }
        Ok(best)
    }

    /// The share of blob `label`'s surroundings that is the same surface as the blob:
    /// pixels `BORDER_PX` outside it (beside each sampled row run, above and below
    /// every 4th pixel of it) that are not in its mode's mask, of a hue within
    /// 2 `delta_h` of `mode` and at least `SURFACE_SAT_RATIO` of the blob's median
    /// saturation. Paint differs from the floor around it; a patch of floor that the
    /// light, a highlight's edge or a floor gate's band lifts over `s_min` has the
    /// floor's hue and nearly its saturation beside it. 0 when nothing was sampled.
    fn surface_share(&self, label: u32, mode: f32, delta_h: f32, frame: &RgbdFrame) -> f64 {
        let (w, row0) = (self.width, self.row0);
        let h = frame.height as usize;
        let hsv_at = |x: usize, y: usize| {
            let i = 3 * (y * w + x);
            rgb_to_hsv_pixel(frame.rgb[i], frame.rgb[i + 1], frame.rgb[i + 2])
        };
        // The blob's median saturation (every 2nd row, every 4th pixel).
        let mut sat_hist = [0u32; 256];
        self.cc.for_each_run(label, |y, x0, x1| {
            if y % 2 == 0 {
                for x in (x0..x1).step_by(4) {
                    sat_hist[hsv_at(x, row0 + y)[1] as usize] += 1;
                }
            }
        });
        let total: u32 = sat_hist.iter().sum();
        let mut acc = 0u32;
        let Some(s_blob) = (0..256).find(|&s| {
            acc += sat_hist[s];
            2 * acc >= total
        }) else {
            return 0.0;
        };
        let s_floor = SURFACE_SAT_RATIO * s_blob as f64;
        let band = 2.0 * delta_h;
        let (mut same, mut seen) = (0u32, 0u32);
        let mut sample = |x: usize, y: usize| {
            // y is a frame row; pixels of the mode's mask are the blob's own kind.
            if y >= row0 && self.blurred[(y - row0) * w + x] != 0 {
                return;
            }
            let [hh, ss, _] = hsv_at(x, y);
            seen += 1;
            same += (hue_distance(hh as f32, mode) <= band && ss as f64 >= s_floor) as u32;
        };
        self.cc.for_each_run(label, |y, x0, x1| {
            if y % 2 != 0 {
                return;
            }
            let fy = row0 + y;
            if x0 >= BORDER_PX {
                sample(x0 - BORDER_PX, fy);
            }
            if x1 - 1 + BORDER_PX < w {
                sample(x1 - 1 + BORDER_PX, fy);
            }
            for x in (x0..x1).step_by(4) {
                if fy >= BORDER_PX {
                    sample(x, fy - BORDER_PX);
                }
                if fy + BORDER_PX < h {
                    sample(x, fy + BORDER_PX);
                }
            }
        });
        if seen == 0 {
            0.0
        } else {
            same as f64 / seen as f64
        }
    }

    /// Whether more than half of blob `label`'s row runs end at the left or right edge.
    fn cut_by_frame(&self, label: u32) -> bool {
        let (mut runs, mut cut) = (0u32, 0u32);
        let w = self.width;
        self.cc.for_each_run(label, |_, x0, x1| {
            runs += 1;
            cut += (x0 == 0 || x1 >= w) as u32;
        });
        2 * cut > runs
    }

    /// The median over blob `label`'s rows (every 4th) of its width on the floor across
    /// its own direction there: the row's pixels' lateral extent on the floor times the
    /// cosine of the angle, on the floor, from the previous sampled row's centre to this
    /// one's. A painted line is narrow everywhere along it, curved or not; a band of
    /// floor that its lighting lifts over the saturation floor runs across the view and
    /// is as wide as the view. `None` for fewer than 3 rows.
    fn local_width_m(&self, label: u32, k: &Intrinsics, mount: &CameraMount) -> Option<f64> {
        const ROWS: usize = 128;
        let mut widths = [0.0f64; ROWS];
        let mut n = 0usize;
        // The row being summed: (y, pixels, sum of x), and the last finished row's
        // centre on the floor.
        let mut row: Option<(usize, usize, usize)> = None;
        let mut prev: Option<[f64; 2]> = None;
        let row0 = self.row0;
        let mut finish = |(y, count, sum_x): (usize, usize, usize), prev: &mut Option<[f64; 2]>| {
            let v = (row0 + y) as f64 + 0.5;
            let u = sum_x as f64 / count as f64 + 0.5;
            let (Some(c), Some(a), Some(b)) = (
                mount.floor_point(k, u, v),
                mount.floor_point(k, u - 0.5, v),
                mount.floor_point(k, u + 0.5, v),
            ) else {
                return;
            };
            let cut_m = count as f64 * (a[1] - b[1]).abs();
            if let Some(p) = *prev {
                let (df, dl) = (c[0] - p[0], c[1] - p[1]);
                let cos = df.abs() / df.hypot(dl).max(1e-9);
                if n < ROWS {
                    widths[n] = cut_m * cos;
                    n += 1;
                }
            }
            *prev = Some(c);
        };
        self.cc.for_each_run(label, |y, x0, x1| {
            if y % 4 != 0 {
                return;
            }
            let px = x1 - x0;
            let sum = (x0 + x1 - 1) * px / 2;
            row = match row {
                Some((ry, c, s)) if ry == y => Some((ry, c + px, s + sum)),
                Some(done) => {
                    finish(done, &mut prev);
                    Some((y, px, sum))
                }
                None => Some((y, px, sum)),
            };
        });
        if let Some(done) = row {
            finish(done, &mut prev);
        }
        if n < 2 {
            return None;
        }
        let w = &mut widths[..n];
        w.sort_by(f64::total_cmp);
        Some(w[n / 2])
    }

    /// The extent of blob `label` on the floor: the spread of its pixels (every 4th row,
    /// every 2nd column, back-projected) along and across its major axis, as the side
    /// lengths of the rectangle with the same second moments (sqrt(12 lambda)).
    fn floor_extent(&self, label: u32, k: &Intrinsics, mount: &CameraMount) -> Option<(f64, f64)> {
        let (mut n, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let row0 = self.row0;
        self.cc.for_each_run(label, |y, x0, x1| {
            if y % 4 != 0 {
                return;
            }
            for u in (x0..x1).step_by(2) {
                if let Some([f, l]) = mount.floor_point(k, u as f64 + 0.5, (row0 + y) as f64 + 0.5)
                {
                    n += 1.0;
                    sx += f;
                    sy += l;
                    sxx += f * f;
                    syy += l * l;
                    sxy += f * l;
                }
            }
        });
        if n < 8.0 {
            return None;
        }
        let (mx, my) = (sx / n, sy / n);
        let (cxx, cyy, cxy) = (sxx / n - mx * mx, syy / n - my * my, sxy / n - mx * my);
        // Eigenvalues of the 2x2 covariance.
        let tr = cxx + cyy;
        let disc = ((cxx - cyy) * (cxx - cyy) + 4.0 * cxy * cxy).sqrt();
        let (l1, l2) = (0.5 * (tr + disc), (0.5 * (tr - disc)).max(0.0));
        Some(((12.0 * l1).sqrt(), (12.0 * l2).sqrt()))
    }
}

/// Up to `MAX_MODES` hue modes of `hist` (180 bins, OpenCV units), most populated first:
/// the `delta_h` band (circular) holding the most pixels gives the first mode (its mean
/// hue) and its pixel count, its pixels are taken out, and so on, as long as a band holds
/// `min_px`.
pub fn hue_modes(hist: &[u32; 180], delta_h: f32, min_px: u32) -> [Option<(f32, u32)>; MAX_MODES] {
    let r = delta_h.floor() as i32;
    let mut left = *hist;
    let bin = |c: usize, d: i32| (c as i32 + d).rem_euclid(180) as usize;
    let mut modes = [None; MAX_MODES];
    for mode in modes.iter_mut() {
        let band = |c: usize| -> u32 { (-r..=r).map(|d| left[bin(c, d)]).sum() };
        let c = (0..180usize).max_by_key(|&c| (band(c), std::cmp::Reverse(c)));
        let Some(c) = c.filter(|&c| band(c) >= min_px.max(1)) else {
            break;
        };
        // The band's mean hue (offsets from its centre), so that a flat top is read at
        // its middle.
        let n = band(c);
        let moment: f64 = (-r..=r).map(|d| d as f64 * left[bin(c, d)] as f64).sum();
        let mean = (c as f64 + moment / n as f64).round() as f32;
        *mode = Some((mean.rem_euclid(180.0), n));
        (-r..=r).for_each(|d| left[bin(c, d)] = 0);
    }
    modes
}
