//! Writes course and world files as TOML that the readers take back unchanged: every
//! number is printed in Rust's shortest round-trip form, so `parse(write(file))` holds
//! the same values bit for bit. Works for any [`CourseFile`] or [`WorldFile`], not
//! only generated ones (a `texture_seed` above 2^63 - 1 cannot be written in TOML,
//! whose integers are 64-bit signed; the generators stay far below).

use std::fmt::Write as _;

use crate::course::{CourseFile, ObstacleKind};
use crate::world::{BoxSpec, FloorMaterial, WorldFile};

/// A TOML float: shortest round-trip digits, always with a decimal point.
pub fn num(x: f64) -> String {
    if x.is_nan() {
        return "nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf".into() } else { "-inf".into() };
    }
    let s = format!("{x}");
    if s.contains('.') {
        s
    } else {
        format!("{s}.0")
    }
}

/// A TOML basic string, escaped.
pub fn string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if (c as u32) < 0x20 || c as u32 == 0x7f => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn rgb(c: [u8; 3]) -> String {
    format!("[{}, {}, {}]", c[0], c[1], c[2])
}

fn arr(v: &[f64]) -> String {
    format!(
        "[{}]",
        v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(", ")
    )
}

fn comments(out: &mut String, header: &[String]) {
    for line in header {
        for l in line.lines() {
            let _ = writeln!(out, "# {l}");
        }
    }
}

/// A course file's text; `header` lines become comments at the top.
pub fn course_toml(c: &CourseFile, header: &[String]) -> String {
    let mut s = String::new();
    comments(&mut s, header);
    let _ = writeln!(s, "name = {}", string(&c.name));
    let _ = writeln!(s, "closed = {}", c.closed);
    let _ = writeln!(s, "smooth = {}", c.smooth);
    if c.smooth || c.corner_radius_m.to_bits() != 0.3f64.to_bits() {
        let _ = writeln!(s, "corner_radius_m = {}", num(c.corner_radius_m));
    }
    if let Some(r) = &c.corner_radii_m {
        let _ = writeln!(s, "corner_radii_m = {}", arr(r));
    }
    let _ = writeln!(s, "line_width_m = {}", num(c.line_width_m));
    let _ = writeln!(s, "line_rgb = {}", rgb(c.line_rgb));
    s.push_str("points = [");
    for (i, p) in c.points.iter().enumerate() {
        if i % 4 == 0 {
            s.push_str("\n    ");
        } else {
            s.push(' ');
        }
        let _ = write!(s, "[{}, {}],", num(p[0]), num(p[1]));
    }
    s.push_str("\n]\n");
    let _ = writeln!(s, "start_arc_m = {}", num(c.start_arc_m));
    for o in &c.obstacles {
        s.push_str("\n[[obstacle]]\n");
        let kind = match o.kind {
            ObstacleKind::Box => "box",
            ObstacleKind::Cone => "cone",
        };
        let _ = writeln!(s, "kind = {}", string(kind));
        let _ = writeln!(s, "at = {}", arr(&o.at));
        let _ = writeln!(s, "size = {}", arr(&o.size));
        let _ = writeln!(s, "yaw_deg = {}", num(o.yaw_deg));
        if let Some(c) = o.rgb {
            let _ = writeln!(s, "rgb = {}", rgb(c));
        }
    }
    s
}

fn boxes(s: &mut String, table: &str, list: &[BoxSpec]) {
    for b in list {
        let _ = writeln!(s, "\n[[{table}]]");
        let _ = writeln!(s, "at = {}", arr(&b.at));
        let _ = writeln!(s, "size = {}", arr(&b.size));
        let _ = writeln!(s, "yaw_deg = {}", num(b.yaw_deg));
        let _ = writeln!(s, "rgb = {}", rgb(b.rgb));
    }
}

/// A world file's text; `header` lines become comments at the top.
pub fn world_toml(w: &WorldFile, header: &[String]) -> String {
    let mut s = String::new();
    comments(&mut s, header);
    let _ = writeln!(s, "name = {}", string(&w.name));
    let _ = writeln!(s, "texture_seed = {}", w.texture_seed);
    let f = &w.floor;
    s.push_str("\n[floor]\n");
    let material = match f.material {
        FloorMaterial::CarpetTiles => "carpet_tiles",
        FloorMaterial::Concrete => "concrete",
    };
    let _ = writeln!(s, "material = {}", string(material));
    let _ = writeln!(s, "rgb = {}", rgb(f.rgb));
    let _ = writeln!(s, "tile_m = {}", num(f.tile_m));
    let _ = writeln!(s, "texture_contrast = {}", num(f.texture_contrast));
    let _ = writeln!(s, "gloss = {}", num(f.gloss));
    let _ = writeln!(s, "shininess = {}", num(f.shininess));
    let l = &w.lighting;
    s.push_str("\n[lighting]\n");
    let _ = writeln!(s, "ambient = {}", num(l.ambient));
    let _ = writeln!(s, "sun_direction = {}", arr(&l.sun_direction));
    let _ = writeln!(s, "sun = {}", num(l.sun));
    for lamp in &l.lamps {
        s.push_str("\n[[lighting.lamp]]\n");
        let _ = writeln!(s, "at = {}", arr(&lamp.at));
        let _ = writeln!(s, "intensity = {}", num(lamp.intensity));
    }
    for wall in &w.walls {
        s.push_str("\n[[wall]]\n");
        let _ = writeln!(s, "from = {}", arr(&wall.from));
        let _ = writeln!(s, "to = {}", arr(&wall.to));
        let _ = writeln!(s, "height_m = {}", num(wall.height_m));
        let _ = writeln!(s, "thickness_m = {}", num(wall.thickness_m));
        let _ = writeln!(s, "rgb = {}", rgb(wall.rgb));
    }
    boxes(&mut s, "furniture", &w.furniture);
    boxes(&mut s, "shelving", &w.shelving);
    for p in &w.pillars {
        s.push_str("\n[[pillar]]\n");
        let _ = writeln!(s, "at = {}", arr(&p.at));
        let _ = writeln!(s, "radius_m = {}", num(p.radius_m));
        let _ = writeln!(s, "height_m = {}", num(p.height_m));
        let _ = writeln!(s, "rgb = {}", rgb(p.rgb));
    }
    boxes(&mut s, "ramp", &w.ramps);
    s
}
