//! HSV space: OpenCV's 8-bit `cvtColor(RGB2HSV)` and `inRange`, bit for bit.
//!
//! OpenCV's `RGB2HSV_b` works in fixed point with `hsv_shift = 12`:
//! `V = max(R, G, B)`, `S = round(255 * (V - min) / V)` through the table
//! `sdiv[v] = round((255 << 12) / v)`, and H from the sector of the maximum through
//! `hdiv[d] = round((180 << 12) / (6 d))`, so that H lies in 0..179 (two degrees a unit).
//! The tables and the rounding below are OpenCV's, so the outputs are identical (the
//! parity tests compare against fixtures that OpenCV 5.1 wrote).
//!
//! The line tracker never needs the full HSV image: [`ColorMask`] fuses the conversion
//! with `inRange` and rejects a pixel as soon as its V or S fails its floor, before the
//! hue is computed, which is what makes the colour stage cheap on a grey floor.

const HSV_SHIFT: i32 = 12;
const HSV_ROUND: i32 = 1 << (HSV_SHIFT - 1);

// round(a / i) for a, i > 0 in integers; no ties occur for these numerators.
const fn div_table(numerator: i64) -> [i32; 256] {
    let mut t = [0i32; 256];
    let mut i = 1;
    while i < 256 {
        t[i] = ((2 * numerator + i as i64) / (2 * i as i64)) as i32;
        i += 1;
    }
    t
}

/// `sdiv_table` of OpenCV: round((255 << 12) / v).
static SDIV: [i32; 256] = div_table(255 << HSV_SHIFT);
/// `hdiv_table180` of OpenCV: round((180 << 12) / (6 d)) = round(122880 / d).
static HDIV: [i32; 256] = div_table((180 << HSV_SHIFT) / 6);

#[inline(always)]
fn sat(v: i32, diff: i32) -> i32 {
    (diff * SDIV[v as usize] + HSV_ROUND) >> HSV_SHIFT
}

#[inline(always)]
fn hue(r: i32, g: i32, b: i32, v: i32, diff: i32) -> i32 {
    let h = if v == r {
        g - b
    } else if v == g {
        b - r + 2 * diff
    } else {
        r - g + 4 * diff
    };
    let h = (h * HDIV[diff as usize] + HSV_ROUND) >> HSV_SHIFT;
    if h < 0 {
        h + 180
    } else {
        h
    }
}

/// One pixel of `cvtColor(COLOR_RGB2HSV)` for 8-bit input: `[H 0..179, S, V]`.
#[inline]
pub fn rgb_to_hsv_pixel(r: u8, g: u8, b: u8) -> [u8; 3] {
    let (r, g, b) = (r as i32, g as i32, b as i32);
    let v = r.max(g).max(b);
    let diff = v - r.min(g).min(b);
    [hue(r, g, b, v, diff) as u8, sat(v, diff) as u8, v as u8]
}

/// `cvtColor(COLOR_RGB2HSV)` of a packed RGB8 buffer into a packed HSV8 buffer of the
/// same length. Returns false (and writes nothing) when the lengths differ or are not a
/// multiple of 3.
pub fn rgb_to_hsv(rgb: &[u8], hsv: &mut [u8]) -> bool {
    if rgb.len() != hsv.len() || rgb.len() % 3 != 0 {
        return false;
    }
    for (s, d) in rgb.chunks_exact(3).zip(hsv.chunks_exact_mut(3)) {
        d.copy_from_slice(&rgb_to_hsv_pixel(s[0], s[1], s[2]));
    }
    true
}

/// An integer hue band `lo..=hi` in OpenCV units, which may wrap past 0/179 (`lo < 0` or
/// `hi > 179`), as the reference's `_hue_mask` allows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HueBand {
    pub lo: i32,
    pub hi: i32,
}

impl HueBand {
    /// The band `[ceil(centre - half), floor(centre + half)]` (explicit integer bounds, so
    /// no port depends on how OpenCV rounds scalar bounds).
    pub fn around(centre: f32, half_width: f32) -> HueBand {
        HueBand {
            lo: (centre - half_width).ceil() as i32,
            hi: (centre + half_width).floor() as i32,
        }
    }

    /// True when hue `h` (0..179) lies in the band, wrapping as `inRange` on the two
    /// halves of a wrapped band would.
    #[inline]
    pub fn contains(&self, h: i32) -> bool {
        if self.hi - self.lo >= 179 {
            return true;
        }
        (self.lo..=self.hi).contains(&h)
            || (self.lo < 0 && h >= self.lo + 180)
            || (self.hi > 179 && h <= self.hi - 180)
    }
}

/// `inRange(hsv, (lo, s_min, v_min), (hi, 255, 255))` on a packed HSV8 buffer, writing
/// 255 or 0 per pixel. Returns false on a length mismatch.
pub fn in_range(hsv: &[u8], band: HueBand, s_min: u8, v_min: u8, mask: &mut [u8]) -> bool {
    if hsv.len() != 3 * mask.len() {
        return false;
    }
    let lut = HueLut::new(band);
    for (p, m) in hsv.chunks_exact(3).zip(mask.iter_mut()) {
        *m = if lut.get(p[0] as i32) && p[1] >= s_min && p[2] >= v_min {
            255
        } else {
            0
        };
    }
    true
}

/// A 256-entry membership table for a hue band (index = H; entries 180.. are false).
#[derive(Clone, Copy)]
struct HueLut([bool; 256]);

impl HueLut {
    fn new(band: HueBand) -> HueLut {
        let mut t = [false; 256];
        for (h, e) in t.iter_mut().enumerate().take(180) {
            *e = band.contains(h as i32);
        }
        HueLut(t)
    }
    #[inline(always)]
    fn get(&self, h: i32) -> bool {
        self.0[(h as usize) & 255]
    }
}

/// The fused colour mask: `inRange(cvtColor(rgb, RGB2HSV), ...)` without the HSV image.
/// Identical to [`rgb_to_hsv`] followed by [`in_range`].
#[derive(Clone, Copy)]
pub struct ColorMask {
    lut: HueLut,
    /// `dmin[v]`: the least `max - min` with `S >= s_min` at this V (S grows with it),
    /// 256 (never) where `V < v_min`: both floors in one look-up.
    dmin: [u16; 256],
    /// A necessary condition for a pixel to pass, cheap to test on many pixels at once:
    /// `V >= v_min` and `max - min >= dfloor`, the least `dmin`. `None`: no pixel can
    /// pass at all.
    prefilter: Option<(u8, u8)>,
}

impl ColorMask {
    pub fn new(band: HueBand, s_min: u8, v_min: u8) -> ColorMask {
        let mut dmin = [256u16; 256];
        for (v, d) in dmin.iter_mut().enumerate().skip(v_min as usize) {
            if let Some(m) = (0..=v as i32).find(|&diff| sat(v as i32, diff) >= s_min as i32) {
                *d = m as u16;
            }
        }
        let dfloor = dmin.iter().copied().min().unwrap_or(256);
        ColorMask {
            lut: HueLut::new(band),
            dmin,
            prefilter: (dfloor <= 255).then_some((v_min, dfloor as u8)),
        }
    }

    /// True when the pixel passes the band and both floors.
    #[inline(always)]
    pub fn test(&self, r: u8, g: u8, b: u8) -> bool {
        let (r, g, b) = (r as i32, g as i32, b as i32);
        let v = r.max(g).max(b);
        let diff = v - r.min(g).min(b);
        if diff < self.dmin[v as usize] as i32 {
            return false;
        }
        self.lut.get(hue(r, g, b, v, diff))
    }

    /// Writes the mask (255 / 0) of a packed RGB8 buffer. Returns false on a length
    /// mismatch.
    ///
    /// Blocks of 16 pixels first take the vectorised necessary test (`prefilter`):
    /// a block in which no pixel has the value and the saturation spread to pass (grey
    /// floor, most of a frame) is written as zeros without computing a hue; the other
    /// blocks take the exact per-pixel test. The mask is the same either way.
    pub fn apply(&self, rgb: &[u8], mask: &mut [u8]) -> bool {
        if rgb.len() != 3 * mask.len() {
            return false;
        }
        let Some((v_min, dfloor)) = self.prefilter else {
            mask.fill(0);
            return true;
        };
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { self.apply_avx2(rgb, mask, v_min, dfloor) };
                return true;
            }
        }
        self.apply_impl(rgb, mask, v_min, dfloor);
        true
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn apply_avx2(&self, rgb: &[u8], mask: &mut [u8], v_min: u8, dfloor: u8) {
        self.apply_impl(rgb, mask, v_min, dfloor)
    }

    #[inline(always)]
    fn apply_impl(&self, rgb: &[u8], mask: &mut [u8], v_min: u8, dfloor: u8) {
        const B: usize = 16;
        let mut d = mask.chunks_exact_mut(B);
        let mut s = rgb.chunks_exact(3 * B);
        for (d, s) in (&mut d).zip(&mut s) {
            let s: &[u8; 3 * B] = s.try_into().unwrap();
            let mut any = 0u8;
            for i in 0..B {
                let (r, g, b) = (s[3 * i], s[3 * i + 1], s[3 * i + 2]);
                let v = r.max(g).max(b);
                let diff = v - r.min(g).min(b);
                any |= ((v >= v_min) & (diff >= dfloor)) as u8;
            }
            if any == 0 {
                d.fill(0);
                continue;
            }
            for (i, m) in d.iter_mut().enumerate() {
                *m = if self.test(s[3 * i], s[3 * i + 1], s[3 * i + 2]) {
                    255
                } else {
                    0
                };
            }
        }
        for (p, m) in s.remainder().chunks_exact(3).zip(d.into_remainder()) {
            *m = if self.test(p[0], p[1], p[2]) { 255 } else { 0 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primaries_and_greys_match_opencv() {
        // OpenCV: red (0, 255, 255), green (60, ...), blue (120, ...), grey S = 0, H = 0.
        assert_eq!(rgb_to_hsv_pixel(255, 0, 0), [0, 255, 255]);
        assert_eq!(rgb_to_hsv_pixel(0, 255, 0), [60, 255, 255]);
        assert_eq!(rgb_to_hsv_pixel(0, 0, 255), [120, 255, 255]);
        assert_eq!(rgb_to_hsv_pixel(128, 128, 128), [0, 0, 128]);
        assert_eq!(rgb_to_hsv_pixel(0, 0, 0), [0, 0, 0]);
        // The protocol's line colour (230, 190, 30): hue 24 in OpenCV units.
        assert_eq!(rgb_to_hsv_pixel(230, 190, 30)[0], 24);
    }

    #[test]
    fn wrapped_bands_cover_both_ends() {
        let b = HueBand { lo: -5, hi: 5 };
        assert!(b.contains(0) && b.contains(5) && b.contains(175) && b.contains(179));
        assert!(!b.contains(6) && !b.contains(174));
        let b = HueBand { lo: 170, hi: 185 };
        assert!(b.contains(179) && b.contains(5) && !b.contains(6) && !b.contains(169));
        assert_eq!(HueBand::around(25.0, 10.0), HueBand { lo: 15, hi: 35 });
        assert_eq!(HueBand::around(25.4, 10.0), HueBand { lo: 16, hi: 35 });
    }

    #[test]
    fn fused_mask_equals_conversion_then_in_range() {
        let mut rgb = Vec::new();
        for r in (0..256).step_by(5) {
            for g in (0..256).step_by(5) {
                for b in (0..256).step_by(5) {
                    rgb.extend_from_slice(&[r as u8, g as u8, b as u8]);
                }
            }
        }
        let n = rgb.len() / 3;
        let mut hsv = vec![0; rgb.len()];
        assert!(rgb_to_hsv(&rgb, &mut hsv));
        for band in [
            HueBand { lo: 15, hi: 35 },
            HueBand { lo: -8, hi: 12 },
            HueBand { lo: 170, hi: 190 },
        ] {
            let (mut a, mut b) = (vec![0; n], vec![0; n]);
            assert!(in_range(&hsv, band, 80, 60, &mut a));
            assert!(ColorMask::new(band, 80, 60).apply(&rgb, &mut b));
            assert_eq!(a, b, "{band:?}");
            assert!(a.contains(&255));
        }
    }
}
