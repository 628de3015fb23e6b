//! `corner_radii_m`, the per-corner fillet radius of a course file: absent, every file
//! reads as before; given, each corner is rounded by its own radius (0 keeps it sharp
//! on a `smooth = false` course); bad values are refused with the field named.

use hansel_sim::{builtin, Course};

fn course(text: &str) -> Course {
    Course::from_toml("c.toml", text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

fn refused(text: &str, field: &str) -> String {
    match Course::from_toml("bad.toml", text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => {
            let e = e.to_string();
            assert!(e.contains(field), "{e}");
            e
        }
    }
}

#[test]
fn radii_equal_to_the_single_radius_give_the_same_line() {
    let oval = builtin::course("oval").unwrap();
    let same = course(
        "name = \"o\"\nsmooth = true\ncorner_radii_m = [0.8, 0.8, 0.8, 0.8]\npoints = [[-1.8, -0.8], [1.8, -0.8], [1.8, 0.8], [-1.8, 0.8]]\n",
    );
    assert_eq!(same.line.points, oval.line.points);
    let arrows = builtin::course("arrows").unwrap();
    let sharp = course(
        "name = \"a\"\nsmooth = false\ncorner_radii_m = [0, 0, 0, 0, 0, 0, 0.0]\npoints = [[0.0, 0.0], [2.4, 0.0], [2.4, 1.8], [1.6, 1.8], [1.2, 1.0], [0.8, 1.8], [0.0, 1.8]]\n",
    );
    assert_eq!(sharp.line.points, arrows.line.points);
    assert_eq!(sharp.sharp_corner_arcs(), arrows.sharp_corner_arcs());
}

#[test]
fn some_corners_rounded_some_sharp() {
    let c = course(
        "name = \"m\"\nsmooth = false\ncorner_radii_m = [0.5, 0.0, 0.5, 0.0]\npoints = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]\n",
    );
    let expected = 8.0 - 4.0 * 0.5 + 2.0 * std::f64::consts::FRAC_PI_2 * 0.5;
    assert!(
        (c.perimeter_m() - expected).abs() < 2e-3,
        "{}",
        c.perimeter_m()
    );
    // The rounded corners are arcs of 0.5 m about (0.5, 0.5) and (1.5, 1.5).
    for p in &c.line.points {
        for centre in [[0.5, 0.5], [1.5, 1.5]] {
            let inside = (p[0] - centre[0]) * (centre[0] - 1.0) > 0.0
                && (p[1] - centre[1]) * (centre[1] - 1.0) > 0.0;
            if inside {
                let r = (p[0] - centre[0]).hypot(p[1] - centre[1]);
                assert!((r - 0.5).abs() < 1e-9, "{p:?}: {r}");
            }
        }
    }
    // The sharp corners stay vertices of the line, and are the only sharp ones.
    assert!(c.line.points.contains(&[2.0, 0.0]) && c.line.points.contains(&[0.0, 2.0]));
    assert_eq!(c.sharp_corner_arcs().len(), 2);
}

#[test]
fn bad_radii_are_refused_with_the_field() {
    let pts = "points = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]\n";
    let e = refused(
        &format!("name = \"b\"\nsmooth = false\ncorner_radii_m = [0.5, 0.0]\n{pts}"),
        "corner_radii_m",
    );
    assert!(e.contains("2 radii for 4 points"), "{e}");
    refused(
        &format!("name = \"b\"\nsmooth = false\ncorner_radii_m = [0.5, -0.1, 0.0, 0.0]\n{pts}"),
        "corner_radii_m[1]",
    );
    refused(
        &format!("name = \"b\"\nsmooth = false\ncorner_radii_m = [0.5, 0.0, nan, 0.0]\n{pts}"),
        "corner_radii_m[2]",
    );
    refused(
        &format!("name = \"b\"\nsmooth = false\ncorner_radii_m = [0.5, 0.0, 0.0, 1e9]\n{pts}"),
        "corner_radii_m[3]",
    );
    let e = refused(
        &format!("name = \"b\"\nsmooth = true\ncorner_radii_m = [0.5, 0.0, 0.5, 0.5]\n{pts}"),
        "corner_radii_m[1]",
    );
    assert!(e.contains("smooth = false"), "{e}");
    refused(
        &format!("name = \"b\"\nsmooth = false\ncorner_radii_m = \"round\"\n{pts}"),
        "corner_radii_m",
    );
}
