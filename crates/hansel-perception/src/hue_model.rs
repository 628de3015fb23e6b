//! The hue model h* of the depth-gated line tracker (Eq. ema).
//!
//! h* starts as the median hue of the saturated pixels (S >= s_min, V >= v_min) of a
//! seed region at the bottom centre of the frame, and every later frame moves it by an
//! EMA towards that frame's seed median. Grey floor has no meaningful hue, so only
//! saturated pixels count, and a frame whose seed region holds fewer than
//! `seed_min_px` of them (the line is not under the robot) leaves h* unchanged. During
//! recovery the controller freezes h*. The median is taken over a 180-bin histogram
//! and is numpy's (the mean of the two middle values for an even count).
//!
//! Hue is an angle: with `hue_circular` (hansel's; the paper's and the reference's
//! arithmetic is linear, which is exact for their yellow line) the median is read around
//! the circle and the EMA moves along the shorter arc, so that a red line, whose hues
//! straddle 179/0, keeps an h* near 0 instead of one near 90 (cyan).

use hansel_core::RgbdFrame;

use crate::hsv::rgb_to_hsv_pixel;
use crate::params::PerceptionParams;

/// The median of a hue histogram (180 bins, OpenCV units) read around the circle: the
/// histogram is cut at the middle of its longest run of empty bins, so that a red line
/// whose hues straddle 179/0 has its median near 0, not near 90. `None` when empty.
pub fn circular_median(hist: &[u32; 180]) -> Option<f32> {
    let n: u32 = hist.iter().sum();
    if n == 0 {
        return None;
    }
    // The longest circular run of empty bins; the cut is its middle.
    let (mut best_len, mut best_start) = (0usize, 0usize);
    let mut run = 0usize;
    for i in 0..360 {
        if hist[i % 180] == 0 {
            run += 1;
            if run > best_len && run <= 180 {
                best_len = run;
                best_start = i + 1 - run;
            }
        } else {
            run = 0;
        }
    }
    let start = (best_start + best_len / 2) % 180;
    let (k1, k2) = ((n - 1) / 2, n / 2);
    let (mut a, mut b) = (None, None);
    let mut seen = 0u32;
    for j in 0..180 {
        let bin = (start + j) % 180;
        seen += hist[bin];
        // Unwrapped positions, so that the two middle values average across the cut.
        let pos = (start + j) as f32;
        if a.is_none() && seen > k1 {
            a = Some(pos);
        }
        if seen > k2 {
            b = Some(pos);
            break;
        }
    }
    Some((0.5 * (a? + b?)).rem_euclid(180.0))
}

/// The distance of two hues around the circle (OpenCV units, at most 90).
pub fn hue_distance(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(180.0);
    d.min(180.0 - d)
}

/// `h` moved towards `target` by `alpha` of their shortest hue difference (Eq. ema read
/// on the hue circle).
pub fn circular_ema(h: f32, target: f32, alpha: f32) -> f32 {
    let d = (target - h + 90.0).rem_euclid(180.0) - 90.0;
    (h + alpha * d).rem_euclid(180.0)
}

/// The online hue reference h* in OpenCV hue units (0..179).
#[derive(Clone, Debug)]
pub struct HueModel {
    h_ref: Option<f32>,
    hist: [u32; 180],
    last_seed_px: u32,
}

impl Default for HueModel {
    fn default() -> Self {
        HueModel::new()
    }
}

impl HueModel {
    pub fn new() -> HueModel {
        HueModel {
            h_ref: None,
            hist: [0; 180],
            last_seed_px: 0,
        }
    }

    /// The current h*, `None` before the seed region first held the line.
    pub fn h_ref(&self) -> Option<f32> {
        self.h_ref
    }

    /// Sets h* directly (for a controller that restores a saved model).
    pub fn set_h_ref(&mut self, h: Option<f32>) {
        self.h_ref = h.filter(|h| h.is_finite()).map(|h| h.rem_euclid(180.0));
    }

    /// Saturated pixels found in the seed region on the last update.
    pub fn last_seed_px(&self) -> u32 {
        self.last_seed_px
    }

    /// The median hue of the seed region's saturated pixels, with their count; `None`
    /// when there are fewer than `seed_min_px`. `frame` must be validated. With
    /// `hue_circular` the median is read around the hue circle ([`circular_median`]).
    pub fn seed_median(&mut self, frame: &RgbdFrame, p: &PerceptionParams) -> (Option<f32>, u32) {
        let (w, h) = (frame.width as usize, frame.height as usize);
        let y0 = h.saturating_sub(p.seed_rows as usize);
        let half = p.seed_half_width_px as usize;
        let x0 = (w / 2).saturating_sub(half);
        let x1 = (w / 2 + half).min(w);
        self.hist.iter_mut().for_each(|c| *c = 0);
        let mut n = 0u32;
        for y in y0..h {
            let row = &frame.rgb[3 * (y * w + x0)..3 * (y * w + x1)];
            for px in row.chunks_exact(3) {
                let [hh, s, v] = rgb_to_hsv_pixel(px[0], px[1], px[2]);
                if s >= p.s_min && v >= p.v_min {
                    self.hist[hh as usize] += 1;
                    n += 1;
                }
            }
        }
        self.last_seed_px = n;
        if n == 0 || n < p.seed_min_px {
            return (None, n);
        }
        if p.hue_circular {
            return (circular_median(&self.hist), n);
        }
        let (k1, k2) = ((n - 1) / 2, n / 2);
        let (mut a, mut b) = (None, None);
        let mut seen = 0u32;
        for (hue, &c) in self.hist.iter().enumerate() {
            seen += c;
            if a.is_none() && seen > k1 {
                a = Some(hue as f32);
            }
            if seen > k2 {
                b = Some(hue as f32);
                break;
            }
        }
        match (a, b) {
            (Some(a), Some(b)) => (Some(0.5 * (a + b)), n),
            _ => (None, n),
        }
    }

    /// One frame of Eq. ema: `h*_k = (1 - alpha) h*_{k-1} + alpha h_hat_k`, or the seed
    /// median itself on first sight. Does nothing when `frozen`.
    pub fn update(&mut self, frame: &RgbdFrame, p: &PerceptionParams, frozen: bool) {
        if frozen {
            return;
        }
        if let (Some(med), _) = self.seed_median(frame, p) {
            self.observe(med, p);
        }
    }

    /// Eq. ema towards an observed hue `h_hat` (on the hue circle with `hue_circular`),
    /// or `h_hat` itself on first sight.
    pub fn observe(&mut self, h_hat: f32, p: &PerceptionParams) {
        self.h_ref = Some(match self.h_ref {
            None => h_hat,
            Some(h) if p.hue_circular => circular_ema(h, h_hat, p.hue_alpha),
            // Eq. ema
            Some(h) => (1.0 - p.hue_alpha) * h + p.hue_alpha * h_hat,
        });
    }
}
