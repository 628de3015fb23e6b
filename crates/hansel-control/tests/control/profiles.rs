//! Hostile profiles: random mutations of the built-in ones, and random text, never
//! panic; whatever is accepted builds a controller within a bounded allocation; an
//! oversized file is refused without being read whole. The development profiles of
//! docs/results.md are `tuned` plus exactly their options.

use hansel_control::params::PROFILES;
use hansel_control::{ControlParams, Controller};
use hansel_core::{CameraMount, Intrinsics};
use hansel_test_support::alloc::count_bytes;
use hansel_test_support::hostile;
use proptest::prelude::*;

/// What refusing, or accepting and building, one profile may allocate, bytes.
const BUDGET: usize = 100 << 20;

/// Every number of the printed `tuned` table, one of them replaced by `value`.
fn mutated(k: usize, value: &str) -> String {
    let printed = ControlParams::load("tuned").unwrap().to_toml();
    let mut seen = 0;
    printed
        .lines()
        .map(|l| match l.split_once(" = ") {
            Some((key, v)) if v.starts_with(|c: char| c.is_ascii_digit() || c == '-') => {
                seen += 1;
                if seen - 1 == k {
                    format!("{key} = {value}")
                } else {
                    l.to_owned()
                }
            }
            _ => l.to_owned(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn mutated_profiles_never_panic_and_build_within_budget(k in 0usize..160, v in hostile::number()) {
        let text = mutated(k, &v);
        let (_, bytes) = count_bytes(|| {
            if let Ok(p) = ControlParams::from_toml("mutated.toml", &text) {
                // Accepted: a controller builds from it, or refuses it in turn.
                let _ = Controller::new(Intrinsics::paper(), CameraMount::protocol(), p);
            }
        });
        prop_assert!(bytes < BUDGET, "{bytes} bytes for\n{text}");
    }

    #[test]
    fn random_text_is_refused_without_a_panic(text in "[ -~\n]{0,300}") {
        let _ = ControlParams::from_toml("random.toml", &text);
    }
}

#[test]
fn the_built_in_profiles_survive_their_own_printing() {
    for (name, _) in PROFILES {
        let p = ControlParams::load(name).unwrap();
        assert_eq!(
            ControlParams::from_toml("printed", &p.to_toml()).unwrap(),
            p
        );
    }
}

#[test]
fn the_development_profiles_are_tuned_less_the_options_added_since() {
    // docs/results.md measures them under these names; they must load, and hold
    // `tuned`'s values everywhere but in the options added to it after them (newest
    // first: each is the next one less its options).
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/profiles/development");
    let load = |name: &str| ControlParams::load(&format!("{dir}/{name}.toml")).unwrap();
    let mut expect = ControlParams::load("tuned").unwrap();
    expect.profile = "gfr".into();
    expect.recovery.confirm_corner_ahead = false;
    expect.avoidance.warn_hold_without_line = false;
    expect.recovery.forward_search_m = 0.0;
    expect.recovery.approach_after_forward = false;
    expect.dead_reckoning.calibrate_from_line = false;
    expect.recovery.acquire_sweep_step_deg = 0.0;
    expect.avoidance.path_to_line_end = false;
    assert_eq!(load("gfr"), expect);
    expect.profile = "gf".into();
    expect.recovery.acquire_spin_fraction = 0.4;
    expect.perception.floor_prior_max_tilt_deg = 0.0;
    expect.dead_reckoning.max_disagreement_m = 0.0;
    expect.line_following.register_memory = false;
    expect.safety.obstacle_shadow_m = 0.0;
    assert_eq!(load("gf"), expect);
    expect.profile = "generalise".into();
    expect.perception.remove_object_feet = false;
    expect.perception.learn_line_width = false;
    assert_eq!(load("generalise"), expect);
    // `tuned` of the built-in courses, before the generalisation options.
    let defaults = ControlParams::default();
    expect.profile = "tuned-builtin".into();
    expect.perception.hue_seed = defaults.perception.hue_seed;
    expect.perception.hue_circular = false;
    expect.perception.far_delta_h = None;
    expect.line_following.method = defaults.line_following.method;
    expect.line_following.lookahead_m = defaults.line_following.lookahead_m;
    expect.line_following.curve_slowdown_m = defaults.line_following.curve_slowdown_m;
    expect.recovery.acquire_heading_limit_deg = 0.0;
    expect.safety.obstacle_memory_s = 0.0;
    assert_eq!(load("tuned-builtin"), expect);
}

#[test]
fn an_oversized_profile_is_refused_without_reading_it_whole() {
    let dir = std::env::temp_dir().join(format!("hansel-profile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("huge.toml");
    std::fs::write(&p, format!("# {}\n", "x".repeat(1022)).repeat(16 << 10)).unwrap();
    let (r, bytes) = count_bytes(|| ControlParams::load(&p.to_string_lossy()));
    let e = r.err().map(|e| e.to_string()).unwrap_or_default();
    assert!(e.contains("huge.toml") && e.contains("larger than"), "{e}");
    assert!(bytes < 8 << 20, "{bytes} bytes to refuse a 16 MB profile");
    // Out of range in a nested table: the field is named.
    let e = ControlParams::from_toml("x.toml", "[odometry]\nransac_max_iters = 1000000000\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("x.toml") && e.contains("ransac_max_iters"),
        "{e}"
    );
    let e = ControlParams::from_toml("x.toml", "[robot]\nwheel_separation_m = -1.0\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("x.toml") && e.contains("robot.wheel_separation_m"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
