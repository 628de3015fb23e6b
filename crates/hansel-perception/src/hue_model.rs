//! The hue model h* of the depth-gated line tracker (Eq. ema).
//!
//! h* starts as the median hue of the saturated pixels (S >= s_min, V >= v_min) of a
//! seed region at the bottom centre of the frame, and every later frame moves it by an
//! EMA towards that frame's seed median. Grey floor has no meaningful hue, so only
//! saturated pixels count, and a frame whose seed region holds fewer than
//! `seed_min_px` of them (the line is not under the robot) leaves h* unchanged. During
//! recovery the controller freezes h*. The median is taken over a 180-bin histogram
//! and is numpy's (the mean of the two middle values for an even count).

use hansel_core::RgbdFrame;

use crate::hsv::rgb_to_hsv_pixel;
use crate::params::PerceptionParams;

/// The online hue reference h* in OpenCV hue units (0..179).
#[derive(Clone, Debug)]
pub struct HueModel {
    h_ref: Option<f32>,
    hist: Vec<u32>,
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
            hist: vec![0; 180],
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
    /// when there are fewer than `seed_min_px`. `frame` must be validated.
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
            // Eq. ema
            self.h_ref = Some(match self.h_ref {
                None => med,
                Some(h) => (1.0 - p.hue_alpha) * h + p.hue_alpha * med,
            });
        }
    }
}
