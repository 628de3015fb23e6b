//! Colours of the generators: HSV on sRGB bytes (H in degrees [0, 360), S and V in
//! [0, 1], the usual hexcone model that OpenCV's `COLOR_RGB2HSV` also uses) and the
//! rules that keep a drawn scene solvable.

use hansel_core::rng::Rng;

use super::rules;

/// HSV of an sRGB colour: hue in degrees [0, 360) (0 for greys), saturation and value
/// in [0, 1].
pub fn hsv(rgb: [u8; 3]) -> [f64; 3] {
    let [r, g, b] = rgb.map(|c| c as f64 / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let d = max - min;
    let s = if max > 0.0 { d / max } else { 0.0 };
    let h = if d <= 0.0 {
        0.0
    } else if max == r {
        60.0 * ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    [h.rem_euclid(360.0), s, max]
}

/// sRGB bytes of an HSV colour (hue in degrees, any value; s, v clamped to [0, 1]).
pub fn from_hsv(h: f64, s: f64, v: f64) -> [u8; 3] {
    let (s, v) = (s.clamp(0.0, 1.0), v.clamp(0.0, 1.0));
    let h = h.rem_euclid(360.0) / 60.0;
    let c = v * s;
    let x = c * (1.0 - (h.rem_euclid(2.0) - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r, g, b].map(|u| ((u + m) * 255.0).round().clamp(0.0, 255.0) as u8)
}

/// Distance between two hues on the circle, degrees in [0, 180].
pub fn hue_distance_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// The line's colour rule: HSV saturation and value at least 0.6.
pub fn is_saturated_line(rgb: [u8; 3]) -> bool {
    let [_, s, v] = hsv(rgb);
    s >= rules::LINE_MIN_SATURATION && v >= rules::LINE_MIN_VALUE
}

/// The solvability rule between floor and line: the floor is not mistakable for the
/// line by colour when its HSV saturation is at most 0.3 (a grey, beige or pastel
/// floor beside a saturated line) or its hue is at least 45 deg from the line's.
pub fn floor_distinct_from_line(floor: [u8; 3], line: [u8; 3]) -> bool {
    let [hf, sf, _] = hsv(floor);
    let [hl, _, _] = hsv(line);
    sf <= rules::FLOOR_MAX_SATURATION || hue_distance_deg(hf, hl) >= rules::FLOOR_MIN_HUE_DIFF_DEG
}

/// A saturated line colour of any hue.
pub fn draw_line_colour(rng: &mut Rng) -> [u8; 3] {
    let hue = rng.range(0.0, 360.0);
    for _ in 0..64 {
        let c = from_hsv(hue, rng.range(0.62, 1.0), rng.range(0.62, 1.0));
        if is_saturated_line(c) {
            return c;
        }
    }
    from_hsv(hue, 1.0, 1.0)
}

/// Any colour: any hue, saturation and a value that is not black.
pub fn draw_any_colour(rng: &mut Rng) -> [u8; 3] {
    from_hsv(
        rng.range(0.0, 360.0),
        rng.range(0.0, 1.0),
        rng.range(0.2, 1.0),
    )
}
