//! Small self-contained SVG figures for the reports (no fonts to fetch, no scripts):
//! a histogram, grouped bars and a top-down map in metres with equal axes.

use std::fmt::Write as _;

/// Escapes text for SVG and HTML.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn open(w: f64, h: f64, title: &str) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11"><rect width="{w}" height="{h}" fill="white"/><text x="{}" y="16" text-anchor="middle" font-size="13">{}</text>"#,
        w / 2.0,
        esc(title)
    );
    s
}

/// A histogram of `values` in bins of `bin` from 0, x label `xlabel`.
pub fn histogram(title: &str, xlabel: &str, values: &[f64], bin: f64) -> String {
    let (w, h, ml, mb, mt) = (420.0, 240.0, 40.0, 36.0, 26.0);
    let mut s = open(w, h, title);
    let max_v = values.iter().copied().fold(0.0f64, f64::max);
    let nbins = ((max_v / bin).floor() as usize + 1).clamp(1, 200);
    let mut counts = vec![0usize; nbins];
    for v in values.iter().filter(|v| v.is_finite() && **v >= 0.0) {
        counts[((v / bin) as usize).min(nbins - 1)] += 1;
    }
    let cmax = counts.iter().copied().max().unwrap_or(0).max(1);
    let (pw, ph) = (w - ml - 10.0, h - mt - mb);
    let bw = pw / nbins as f64;
    for (i, &c) in counts.iter().enumerate() {
        let bh = ph * c as f64 / cmax as f64;
        let _ = write!(
            s,
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="#4a7bd0"><title>{:.1}-{:.1} s: {c}</title></rect>"##,
            ml + i as f64 * bw,
            mt + ph - bh,
            (bw - 1.0).max(0.5),
            bh,
            i as f64 * bin,
            (i + 1) as f64 * bin
        );
    }
    axes(&mut s, ml, mt, pw, ph, cmax, nbins as f64 * bin, xlabel);
    s.push_str("</svg>");
    s
}

#[allow(clippy::too_many_arguments)]
fn axes(s: &mut String, ml: f64, mt: f64, pw: f64, ph: f64, ymax: usize, xmax: f64, xlabel: &str) {
    let _ = write!(
        s,
        r#"<line x1="{ml}" y1="{y0}" x2="{x1}" y2="{y0}" stroke="black"/><line x1="{ml}" y1="{mt}" x2="{ml}" y2="{y0}" stroke="black"/><text x="{}" y="{}" text-anchor="end">{ymax}</text><text x="{}" y="{}" text-anchor="end">0</text>"#,
        ml - 4.0,
        mt + 8.0,
        ml - 4.0,
        mt + ph,
        y0 = mt + ph,
        x1 = ml + pw,
    );
    if xmax > 0.0 {
        for k in 0..=4 {
            let x = xmax * k as f64 / 4.0;
            let _ = write!(
                s,
                r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{x:.1}</text>"#,
                ml + pw * k as f64 / 4.0,
                mt + ph + 13.0
            );
        }
    }
    let _ = write!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
        ml + pw / 2.0,
        mt + ph + 28.0,
        esc(xlabel)
    );
}

/// Labelled bars, one colour each.
pub fn bars(title: &str, items: &[(&str, usize, &str)]) -> String {
    let (w, h, ml, mb, mt) = (420.0, 240.0, 40.0, 36.0, 38.0);
    let mut s = open(w, h, title);
    let cmax = items.iter().map(|i| i.1).max().unwrap_or(0).max(1);
    let (pw, ph) = (w - ml - 10.0, h - mt - mb);
    let bw = pw / items.len().max(1) as f64;
    for (i, (label, c, colour)) in items.iter().enumerate() {
        let bh = ph * *c as f64 / cmax as f64;
        let x = ml + i as f64 * bw;
        let _ = write!(
            s,
            r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{colour}"/><text x="{:.1}" y="{:.1}" text-anchor="middle">{c}</text><text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="9">{}</text>"#,
            x + 4.0,
            mt + ph - bh,
            bw - 8.0,
            bh,
            x + bw / 2.0,
            mt + ph - bh - 3.0,
            x + bw / 2.0,
            mt + ph + 13.0,
            esc(label)
        );
    }
    axes(&mut s, ml, mt, pw, ph, cmax, 0.0, "");
    s.push_str("</svg>");
    s
}

/// What a top-down map draws.
#[derive(Default)]
pub struct MapLayers {
    /// Closed polylines (the course line).
    pub lines: Vec<Vec<[f64; 2]>>,
    /// Filled polygons (obstacle footprints), with a colour.
    pub polygons: Vec<(Vec<[f64; 2]>, String)>,
    /// Open paths: points, colour, width in px, opacity.
    pub paths: Vec<(Vec<[f64; 2]>, String, f64, f64)>,
    /// Dots: centre, radius in px, colour, hover text.
    pub dots: Vec<([f64; 2], f64, String, String)>,
}

/// A top-down map in metres (x right, y up), equal axes, fitted to the course lines
/// and polygons (paths that leave the frame are clipped).
pub fn map(title: &str, layers: &MapLayers) -> String {
    let (w, h, m) = (560.0, 460.0, 30.0);
    let mut s = open(w, h, title);
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    let fit = layers
        .lines
        .iter()
        .flatten()
        .chain(layers.polygons.iter().flat_map(|p| p.0.iter()));
    for p in fit {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    if !lo[0].is_finite() {
        (lo, hi) = ([-1.0, -1.0], [1.0, 1.0]);
    }
    let pad = 0.4;
    let span = ((hi[0] - lo[0]).max(hi[1] - lo[1]) + 2.0 * pad).max(1e-3);
    let scale = (w - 2.0 * m).min(h - m - 30.0) / span;
    let (cx, cy) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
    let px = |p: &[f64; 2]| {
        (
            w / 2.0 + (p[0] - cx) * scale,
            (h + 20.0) / 2.0 - (p[1] - cy) * scale,
        )
    };
    let pts = |v: &[[f64; 2]]| {
        let mut t = String::new();
        for p in v {
            let (x, y) = px(p);
            let _ = write!(t, "{x:.1},{y:.1} ");
        }
        t
    };
    let _ = write!(
        s,
        r#"<defs><clipPath id="c"><rect x="0" y="22" width="{w}" height="{}"/></clipPath></defs><g clip-path="url(#c)">"#,
        h - 22.0
    );
    for l in &layers.lines {
        let _ = write!(
            s,
            r##"<polygon points="{}" fill="none" stroke="#e6be1e" stroke-width="{:.1}"/>"##,
            pts(l),
            (0.05 * scale).max(2.0)
        );
    }
    for (p, colour) in &layers.polygons {
        let _ = write!(
            s,
            r#"<polygon points="{}" fill="{colour}" opacity="0.8"/>"#,
            pts(p)
        );
    }
    for (p, colour, width, opacity) in &layers.paths {
        let _ = write!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="{width}" opacity="{opacity}"/>"#,
            pts(p)
        );
    }
    for (c, r, colour, hover) in &layers.dots {
        let (x, y) = px(c);
        let _ = write!(
            s,
            r#"<circle cx="{x:.1}" cy="{y:.1}" r="{r}" fill="{colour}"><title>{}</title></circle>"#,
            esc(hover)
        );
    }
    // A 1 m scale bar.
    let _ = write!(
        s,
        r#"</g><line x1="{m}" y1="{y}" x2="{x2:.1}" y2="{y}" stroke="black" stroke-width="2"/><text x="{m}" y="{ty}">1 m</text>"#,
        y = h - 10.0,
        x2 = m + scale,
        ty = h - 14.0
    );
    s.push_str("</svg>");
    s
}
