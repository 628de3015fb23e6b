//! Letterbox: the frame scaled by one factor to fit the model's input, centred, the
//! rest padded with grey 114 (ultralytics' `LetterBox`), written straight into the
//! model's 1 x 3 x H x W float input (RGB, divided by 255).
//!
//! The geometry is one affine map per axis, `model = frame * scale + pad`, and the
//! pixels are sampled through that same map (bilinear, pixel centres at +0.5), so a
//! box mapped back with [`Letterbox::to_frame`] lands exactly where the model saw it.

use hansel_core::PixelBox;

use crate::error::{DetectError, Result};

/// The grey of the padding (ultralytics' value), in 0..255.
pub const PAD_VALUE: u8 = 114;

/// The map between frame pixels and model-input pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Letterbox {
    pub src_w: u32,
    pub src_h: u32,
    pub dst_w: u32,
    pub dst_h: u32,
    /// Model pixels per frame pixel (the same on both axes).
    pub scale: f32,
    /// Left and top padding in model pixels (whole pixels).
    pub pad_x: f32,
    pub pad_y: f32,
    /// The size of the scaled frame inside the input.
    pub inner_w: u32,
    pub inner_h: u32,
}

impl Letterbox {
    /// The letterbox of a `src_w x src_h` frame into a `dst_w x dst_h` input.
    pub fn new(src_w: u32, src_h: u32, dst_w: u32, dst_h: u32) -> Result<Letterbox> {
        if src_w == 0 || src_h == 0 || dst_w == 0 || dst_h == 0 {
            return Err(DetectError::Frame(format!(
                "cannot letterbox {src_w} x {src_h} into {dst_w} x {dst_h}"
            )));
        }
        let scale = (dst_w as f64 / src_w as f64).min(dst_h as f64 / src_h as f64);
        let inner_w = ((src_w as f64 * scale).round() as u32).clamp(1, dst_w);
        let inner_h = ((src_h as f64 * scale).round() as u32).clamp(1, dst_h);
        // ultralytics: round(d / 2 - 0.1), i.e. the odd pixel goes right and bottom.
        let pad_x = (((dst_w - inner_w) as f64 / 2.0) - 0.1).round().max(0.0) as f32;
        let pad_y = (((dst_h - inner_h) as f64 / 2.0) - 0.1).round().max(0.0) as f32;
        Ok(Letterbox {
            src_w,
            src_h,
            dst_w,
            dst_h,
            scale: scale as f32,
            pad_x,
            pad_y,
            inner_w,
            inner_h,
        })
    }

    /// A point in frame pixels to model pixels.
    pub fn point_to_model(&self, x: f32, y: f32) -> (f32, f32) {
        (x * self.scale + self.pad_x, y * self.scale + self.pad_y)
    }

    /// A point in model pixels to frame pixels.
    pub fn point_to_frame(&self, x: f32, y: f32) -> (f32, f32) {
        ((x - self.pad_x) / self.scale, (y - self.pad_y) / self.scale)
    }

    /// A box in frame pixels to model pixels.
    pub fn to_model(&self, b: PixelBox) -> PixelBox {
        let (x0, y0) = self.point_to_model(b.x0, b.y0);
        let (x1, y1) = self.point_to_model(b.x1, b.y1);
        PixelBox { x0, y0, x1, y1 }
    }

    /// A box in model pixels to frame pixels, not clipped.
    pub fn to_frame(&self, b: PixelBox) -> PixelBox {
        let (x0, y0) = self.point_to_frame(b.x0, b.y0);
        let (x1, y1) = self.point_to_frame(b.x1, b.y1);
        PixelBox { x0, y0, x1, y1 }
    }

    /// [`Letterbox::to_frame`], clipped to the frame.
    pub fn to_frame_clipped(&self, b: PixelBox) -> PixelBox {
        let f = self.to_frame(b);
        let (w, h) = (self.src_w as f32, self.src_h as f32);
        PixelBox {
            x0: f.x0.clamp(0.0, w),
            y0: f.y0.clamp(0.0, h),
            x1: f.x1.clamp(0.0, w),
            y1: f.y1.clamp(0.0, h),
        }
    }

    /// The number of floats of the model input (3 x H x W).
    pub fn input_len(&self) -> usize {
        3 * self.dst_w as usize * self.dst_h as usize
    }

    /// Writes the letterboxed frame `rgb` (row-major RGB8, `src_w x src_h`) into
    /// `out`, planar R, G, B of `dst_w x dst_h` floats in [0, 1].
    pub fn fill(&self, rgb: &[u8], out: &mut [f32]) -> Result<()> {
        let (sw, sh) = (self.src_w as usize, self.src_h as usize);
        if rgb.len() != 3 * sw * sh {
            return Err(DetectError::Frame(format!(
                "an RGB8 frame of {sw} x {sh} has {} bytes, got {}",
                3 * sw * sh,
                rgb.len()
            )));
        }
        if out.len() != self.input_len() {
            return Err(DetectError::Frame(format!(
                "the model input of 3 x {} x {} has {} floats, the buffer {}",
                self.dst_h,
                self.dst_w,
                self.input_len(),
                out.len()
            )));
        }
        let (dw, dh) = (self.dst_w as usize, self.dst_h as usize);
        let plane = dw * dh;
        let pad = PAD_VALUE as f32 / 255.0;
        out.fill(pad);
        let (px, py) = (self.pad_x as usize, self.pad_y as usize);
        let inv = 1.0 / self.scale;
        // Source coordinate of a model pixel centre, clamped to the frame's centres.
        let src = |m: usize, pad: usize, n: usize| -> (usize, usize, f32) {
            let s = ((m - pad) as f32 + 0.5) * inv - 0.5;
            let s = s.clamp(0.0, (n - 1) as f32);
            let i0 = s.floor() as usize;
            let i1 = (i0 + 1).min(n - 1);
            (i0, i1, s - i0 as f32)
        };
        let x_end = (px + self.inner_w as usize).min(dw);
        let y_end = (py + self.inner_h as usize).min(dh);
        for y in py..y_end {
            let (r0, r1, fy) = src(y, py, sh);
            let (row0, row1) = (
                &rgb[3 * r0 * sw..3 * (r0 + 1) * sw],
                &rgb[3 * r1 * sw..3 * (r1 + 1) * sw],
            );
            for x in px..x_end {
                let (c0, c1, fx) = src(x, px, sw);
                for c in 0..3 {
                    let a = row0[3 * c0 + c] as f32;
                    let b = row0[3 * c1 + c] as f32;
                    let d = row1[3 * c0 + c] as f32;
                    let e = row1[3 * c1 + c] as f32;
                    let top = a + (b - a) * fx;
                    let bot = d + (e - d) * fx;
                    out[c * plane + y * dw + x] = (top + (bot - top) * fy) / 255.0;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_640x480_frame_fills_the_width_and_is_padded_top_and_bottom() {
        let l = Letterbox::new(640, 480, 640, 640).unwrap();
        assert_eq!(
            (l.scale, l.pad_x, l.pad_y, l.inner_w, l.inner_h),
            (1.0, 0.0, 80.0, 640, 480)
        );
        let l = Letterbox::new(640, 480, 320, 320).unwrap();
        assert_eq!(
            (l.scale, l.pad_x, l.pad_y, l.inner_w, l.inner_h),
            (0.5, 0.0, 40.0, 320, 240)
        );
        // A tall frame pads left and right; an odd remainder goes right.
        let l = Letterbox::new(101, 200, 64, 64).unwrap();
        assert_eq!(
            (l.inner_w, l.inner_h, l.pad_x, l.pad_y),
            (32, 64, 16.0, 0.0)
        );
        let l = Letterbox::new(99, 200, 64, 64).unwrap();
        assert_eq!((l.inner_w, l.pad_x), (32, 16.0));
        assert!(Letterbox::new(0, 1, 64, 64).is_err());
    }

    #[test]
    fn boxes_round_trip_between_frame_and_model() {
        for (sw, sh, dw, dh) in [
            (640, 480, 640, 640),
            (640, 480, 320, 320),
            (333, 517, 480, 480),
            (1920, 1080, 640, 384),
        ] {
            let l = Letterbox::new(sw, sh, dw, dh).unwrap();
            for b in [
                PixelBox {
                    x0: 0.0,
                    y0: 0.0,
                    x1: sw as f32,
                    y1: sh as f32,
                },
                PixelBox {
                    x0: 12.25,
                    y0: 7.5,
                    x1: 100.75,
                    y1: 99.0,
                },
                PixelBox {
                    x0: -5.0,
                    y0: 3.0,
                    x1: 2.0 * sw as f32,
                    y1: 40.0,
                },
            ] {
                let back = l.to_frame(l.to_model(b));
                for (a, c) in [
                    (b.x0, back.x0),
                    (b.y0, back.y0),
                    (b.x1, back.x1),
                    (b.y1, back.y1),
                ] {
                    assert!(
                        (a - c).abs() <= 1e-6 * a.abs().max(1.0) * 4.0,
                        "{b:?} -> {back:?}"
                    );
                }
            }
            // The whole frame maps onto the inner rectangle.
            let full = l.to_model(PixelBox {
                x0: 0.0,
                y0: 0.0,
                x1: sw as f32,
                y1: sh as f32,
            });
            assert!((full.x0 - l.pad_x).abs() < 1e-3 && (full.y0 - l.pad_y).abs() < 1e-3);
            assert!(
                (full.x1 - l.pad_x - l.inner_w as f32).abs() <= 0.5 + 1e-3,
                "{full:?} {l:?}"
            );
            assert!(
                (full.y1 - l.pad_y - l.inner_h as f32).abs() <= 0.5 + 1e-3,
                "{full:?} {l:?}"
            );
            let clipped = l.to_frame_clipped(PixelBox {
                x0: -50.0,
                y0: -50.0,
                x1: 1e4,
                y1: 1e4,
            });
            assert_eq!(
                clipped,
                PixelBox {
                    x0: 0.0,
                    y0: 0.0,
                    x1: sw as f32,
                    y1: sh as f32
                }
            );
        }
    }

    #[test]
    fn fill_copies_an_unscaled_frame_and_pads_with_grey() {
        let (w, h) = (64u32, 32u32);
        let rgb: Vec<u8> = (0..3 * w * h).map(|i| (i * 7 % 251) as u8).collect();
        let l = Letterbox::new(w, h, 64, 64).unwrap();
        let mut out = vec![0.0; l.input_len()];
        l.fill(&rgb, &mut out).unwrap();
        let plane = 64 * 64;
        for y in 0..64usize {
            for x in 0..64usize {
                for c in 0..3usize {
                    let v = out[c * plane + y * 64 + x];
                    let want = if (16..48).contains(&y) {
                        rgb[3 * ((y - 16) * w as usize + x) + c] as f32 / 255.0
                    } else {
                        114.0 / 255.0
                    };
                    assert!((v - want).abs() < 1e-6, "({x}, {y}, {c}): {v} vs {want}");
                }
            }
        }
    }

    #[test]
    fn fill_halves_a_frame_by_averaging_pixel_pairs() {
        // A 2x downscale samples at the centre of each 2 x 2 block: their mean.
        let (w, h) = (8u32, 4u32);
        let rgb: Vec<u8> = (0..3 * w * h).map(|i| (i * 5 % 200) as u8).collect();
        let l = Letterbox::new(w, h, 4, 4).unwrap();
        assert_eq!((l.scale, l.pad_y), (0.5, 1.0));
        let mut out = vec![0.0; l.input_len()];
        l.fill(&rgb, &mut out).unwrap();
        let px = |x: usize, y: usize, c: usize| rgb[3 * (y * w as usize + x) + c] as f32;
        for y in 0..2 {
            for x in 0..4 {
                for c in 0..3 {
                    let m = (px(2 * x, 2 * y, c)
                        + px(2 * x + 1, 2 * y, c)
                        + px(2 * x, 2 * y + 1, c)
                        + px(2 * x + 1, 2 * y + 1, c))
                        / 4.0;
                    let v = out[c * 16 + (y + 1) * 4 + x] * 255.0;
                    assert!((v - m).abs() < 1e-3, "({x}, {y}, {c}): {v} vs {m}");
                }
            }
        }
    }

    #[test]
    fn fill_rejects_wrong_buffer_sizes() {
        let l = Letterbox::new(4, 4, 8, 8).unwrap();
        let mut out = vec![0.0; l.input_len()];
        let e = l.fill(&[0; 47], &mut out).unwrap_err().to_string();
        assert!(e.contains("48 bytes, got 47"), "{e}");
        assert!(l.fill(&[0; 48], &mut out[1..]).is_err());
    }
}
