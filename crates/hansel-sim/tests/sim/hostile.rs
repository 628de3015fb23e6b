//! Hostile course and world files: each is refused with a message that names the file
//! and the field, before anything that grows with it is allocated (asserted through
//! the bytes this thread allocates while parsing and building), and random
//! mutations of a good file never panic and stay within the same bound.

use hansel_sim::{builtin, Course, Scene, World};
use hansel_test_support::alloc::count_bytes;
use hansel_test_support::hostile;
use proptest::prelude::*;

/// What refusing (or accepting and building) one file may allocate, bytes.
const BUDGET: usize = 100 << 20;

fn refused_course(text: &str, field: &str) {
    let (r, bytes) = count_bytes(|| Course::from_toml("hostile.toml", text));
    let e = match r {
        Ok(_) => panic!("accepted:\n{}", &text[..text.len().min(400)]),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("hostile.toml") && e.contains(field),
        "{field}: {e}"
    );
    assert!(bytes < BUDGET, "{field}: {bytes} bytes to refuse it ({e})");
    // A hostile number is shown in exponent form, not as hundreds of digits.
    assert!(
        e.len() < 200,
        "{field}: a {}-character message: {e}",
        e.len()
    );
}

fn square(points: &str) -> String {
    format!("name = \"h\"\nsmooth = false\npoints = {points}\n")
}

#[test]
fn courses_far_away_huge_or_dense_are_refused_before_they_are_built() {
    // The cases: points at 1e7 m (13 GB before) and at 1e300 (never returned).
    for v in ["1e7", "1e300", "-1e5"] {
        refused_course(
            &square(&format!("[[0.0, 0.0], [{v}, 0.0], [{v}, {v}], [0.0, {v}]]")),
            "points[1][0]",
        );
    }
    // Within the coordinate range, but a floor too large to render, or too long.
    refused_course(
        &square("[[0.0, 0.0], [90.0, 0.0], [90.0, 90.0], [0.0, 90.0]]"),
        "points",
    );
    let zigzag: Vec<String> = (0..1500)
        .map(|i| format!("[{}, {}]", (i % 2) as f64 * 9.0, i as f64 * 0.009))
        .collect();
    refused_course(&square(&format!("[{}]", zigzag.join(", "))), "points");
    // Too many points.
    let many: Vec<String> = (0..3000)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / 3000.0;
            format!("[{}, {}]", a.cos(), a.sin())
        })
        .collect();
    refused_course(&square(&format!("[{}]", many.join(", "))), "points");
    // A fillet radius that would make millions of arc points, obstacles by the
    // thousand, a box the size of a hall.
    refused_course(
        "name = \"h\"\nsmooth = true\ncorner_radius_m = 1e9\npoints = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]\n",
        "corner_radius_m",
    );
    let boxes =
        "[[obstacle]]\nkind = \"box\"\nat = [1.0, -0.5]\nsize = [0.2, 0.2, 0.2]\n".repeat(100);
    refused_course(
        &format!(
            "{}{boxes}",
            square("[[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]")
        ),
        "obstacle",
    );
    refused_course(
        &format!(
            "{}[[obstacle]]\nkind = \"box\"\nat = [1.0, -0.5]\nsize = [1e6, 0.2, 0.2]\n",
            square("[[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]")
        ),
        "obstacle[0].size",
    );
}

#[test]
fn worlds_with_far_objects_or_thousands_of_them_are_refused() {
    let office = builtin::WORLDS[0].1;
    let refused = |extra: &str, field: &str| {
        let text = format!("{office}\n{extra}");
        let (r, bytes) = count_bytes(|| World::from_toml("hostile.toml", &text));
        let e = r.err().map(|e| e.to_string()).unwrap_or_default();
        assert!(
            e.contains("hostile.toml") && e.contains(field),
            "{field}: {e:?}"
        );
        assert!(bytes < BUDGET, "{field}: {bytes} bytes");
    };
    refused(
        "[[pillar]]\nat = [1e7, 0.0]\nradius_m = 0.2\nheight_m = 2.0\n",
        "pillar",
    );
    refused(
        &"[[pillar]]\nat = [3.0, 3.0]\nradius_m = 0.2\nheight_m = 2.0\n".repeat(300),
        "pillar",
    );
}

#[test]
fn an_oversized_file_is_refused_without_reading_it_whole() {
    let dir = std::env::temp_dir().join(format!("hansel-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("huge.toml");
    // 16 MB of comment: well-formed TOML, far past the 1 MiB limit.
    let line = format!("# {}\n", "x".repeat(1022));
    std::fs::write(&p, line.repeat(16 << 10)).unwrap();
    let path = p.to_string_lossy().to_string();
    let (r, bytes) = count_bytes(|| builtin::course(&path));
    let e = r.err().map(|e| e.to_string()).unwrap_or_default();
    assert!(e.contains("huge.toml") && e.contains("larger than"), "{e}");
    assert!(bytes < 8 << 20, "{bytes} bytes to refuse a 16 MB file");
    std::fs::remove_dir_all(&dir).ok();
}

/// The oval with the `k`-th number of its text replaced by `value`.
fn mutate(text: &str, k: usize, value: &str) -> String {
    let mut out = String::new();
    let mut seen = 0;
    let mut rest = text;
    while let Some(i) = rest.find(|c: char| c.is_ascii_digit()) {
        let (head, tail) = rest.split_at(i);
        // A number starts at a digit preceded by a non-identifier character.
        let prev = head.chars().last().or(out.chars().last());
        let end = tail
            .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
            .unwrap_or(tail.len());
        out.push_str(head);
        if prev.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            out.push_str(&tail[..end]);
        } else {
            if seen == k {
                out.push_str(value);
            } else {
                out.push_str(&tail[..end]);
            }
            seen += 1;
        }
        rest = &tail[end..];
    }
    out.push_str(rest);
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn mutated_courses_never_panic_and_stay_in_budget(k in 0usize..40, v in hostile::number()) {
        let text = mutate(builtin::COURSES[0].1, k, &v);
        let world = builtin::world("office").unwrap();
        let (_, bytes) = count_bytes(|| {
            if let Ok(c) = Course::from_toml("mutated.toml", &text) {
                // Accepted: the scene builds from it, or is refused in turn.
                let _ = Scene::new(c, world.clone());
            }
        });
        prop_assert!(bytes < BUDGET, "{bytes} bytes for {text}");
    }

    #[test]
    fn mutated_worlds_never_panic_and_stay_in_budget(k in 0usize..80, v in hostile::number()) {
        let text = mutate(builtin::WORLDS[1].1, k, &v);
        let course = builtin::course("oval").unwrap();
        let (_, bytes) = count_bytes(|| {
            if let Ok(w) = World::from_toml("mutated.toml", &text) {
                let _ = Scene::new(course.clone(), w);
            }
        });
        prop_assert!(bytes < BUDGET, "{bytes} bytes for {text}");
    }

    #[test]
    fn random_text_is_refused_without_a_panic(text in "[ -~\n]{0,400}") {
        let _ = Course::from_toml("random.toml", &text);
        let _ = World::from_toml("random.toml", &text);
    }
}
