//! Small self-contained SVG plots (no network, no dependencies): top-down paths.

use std::fmt::Write as _;

/// One polyline of a plot.
pub struct Series<'a> {
    pub name: &'a str,
    pub colour: &'a str,
    pub points: Vec<[f64; 2]>,
}

/// A top-down plot of `series` with equal axes, `title` above, metres on the axes.
pub fn paths_svg(title: &str, series: &[Series]) -> String {
    let (w, h, m): (f64, f64, f64) = (640.0, 520.0, 50.0);
    let all = series.iter().flat_map(|s| s.points.iter());
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in all {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    if !lo[0].is_finite() {
        lo = [0.0, 0.0];
        hi = [1.0, 1.0];
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-3) * 1.1;
    let (cx, cy) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
    let s = (w - 2.0 * m).min(h - 2.0 * m) / span;
    let px = |p: &[f64; 2]| (w / 2.0 + (p[0] - cx) * s, h / 2.0 - (p[1] - cy) * s);
    let mut out = String::new();
    let _ = write!(
        out,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12"><rect width="100%" height="100%" fill="white"/><text x="{m}" y="24" font-size="14">{title}</text>"##
    );
    // A 0.5 m scale bar.
    let bar = 0.5 * s;
    let _ = write!(
        out,
        r##"<line x1="{m}" y1="{y}" x2="{x2}" y2="{y}" stroke="black" stroke-width="2"/><text x="{m}" y="{ty}">0.5 m</text>"##,
        y = h - 20.0,
        x2 = m + bar,
        ty = h - 26.0
    );
    for (i, se) in series.iter().enumerate() {
        let pts: Vec<String> = se
            .points
            .iter()
            .map(|p| {
                let (x, y) = px(p);
                format!("{x:.1},{y:.1}")
            })
            .collect();
        let _ = write!(
            out,
            r##"<polyline fill="none" stroke="{c}" stroke-width="1.5" points="{p}"/><rect x="{lx}" y="{ly}" width="12" height="3" fill="{c}"/><text x="{tx}" y="{ty}">{n}</text>"##,
            c = se.colour,
            p = pts.join(" "),
            lx = w - 170.0,
            ly = 40.0 + 16.0 * i as f64,
            tx = w - 152.0,
            ty = 45.0 + 16.0 * i as f64,
            n = se.name
        );
    }
    out.push_str("</svg>\n");
    out
}
