//! The built-in courses and worlds, embedded at compile time from `courses/` and
//! `worlds/`, and the loader that takes a name or a path.

use std::path::Path;

use crate::course::Course;
use crate::world::World;
use crate::SimError;

pub const COURSES: [(&str, &str); 3] = [
    ("oval", include_str!("../../../courses/oval.toml")),
    ("arrows", include_str!("../../../courses/arrows.toml")),
    ("triangle", include_str!("../../../courses/triangle.toml")),
];

pub const WORLDS: [(&str, &str); 2] = [
    ("office", include_str!("../../../worlds/office.toml")),
    (
        "factory_hall",
        include_str!("../../../worlds/factory_hall.toml"),
    ),
];

fn names(list: &[(&str, &str)]) -> String {
    list.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
}

fn read(
    kind: &'static str,
    list: &[(&str, &str)],
    name_or_path: &str,
) -> Result<(String, String), SimError> {
    if let Some((n, text)) = list.iter().find(|(n, _)| *n == name_or_path) {
        return Ok((format!("{kind}s/{n}.toml (built in)"), (*text).to_owned()));
    }
    let p = Path::new(name_or_path);
    if p.is_file() {
        let text = std::fs::read_to_string(p).map_err(|e| SimError::Io {
            path: name_or_path.to_owned(),
            source: e,
        })?;
        return Ok((name_or_path.to_owned(), text));
    }
    Err(SimError::Unknown {
        kind,
        name: name_or_path.to_owned(),
        known: names(list),
    })
}

/// A course by built-in name (`oval`, `arrows`, `triangle`) or by file path.
pub fn course(name_or_path: &str) -> Result<Course, SimError> {
    let (file, text) = read("course", &COURSES, name_or_path)?;
    Course::from_toml(&file, &text)
}

/// A world by built-in name (`office`, `factory_hall`) or by file path.
pub fn world(name_or_path: &str) -> Result<World, SimError> {
    let (file, text) = read("world", &WORLDS, name_or_path)?;
    World::from_toml(&file, &text)
}

/// The scene of a course in a world.
pub fn scene(course_name: &str, world_name: &str) -> Result<crate::Scene, SimError> {
    crate::Scene::new(course(course_name)?, world(world_name)?)
}
